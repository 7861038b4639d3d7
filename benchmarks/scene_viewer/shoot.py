"""A screenshot of an exported scene (``classify --export-scene``) in a real glTF viewer:
three.js's GLTFLoader in headless Chromium, served from localhost (no network).

    python benchmarks/scene_viewer/shoot.py SCENE.glb OUT.png [--size 1000x700]

three.js comes from npm (``THREE_VERSION``, installed once into ``.cache/`` here); Chromium is
Debian's ``chromium``.  Exits 1 when the page reports an error or Chromium writes no image.
"""

from __future__ import annotations

import argparse
import functools
import http.server
import shutil
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

HERE = Path(__file__).resolve().parent
THREE_VERSION = "0.171.0"


def three_dir() -> Path:
    cache = HERE / ".cache" / f"three-{THREE_VERSION}"
    pkg = cache / "node_modules" / "three"
    if not (pkg / "build" / "three.module.js").exists():
        cache.mkdir(parents=True, exist_ok=True)
        subprocess.run(["npm", "install", "--no-audit", "--no-fund", "--prefix", str(cache), f"three@{THREE_VERSION}"],
                       check=True)
    return pkg


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:  # the page's requests are not news
        pass


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--size", default="1000x700")
    args = ap.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        print("chromium not found (apt-get install chromium)", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        site = Path(tmp)
        shutil.copy(HERE / "viewer.html", site / "viewer.html")
        shutil.copy(args.scene, site / "scene.glb")
        (site / "three").symlink_to(three_dir())
        handler = functools.partial(_Quiet, directory=str(site))
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=server.serve_forever, daemon=True).start()
        url = f"http://127.0.0.1:{server.server_address[1]}/viewer.html?glb=scene.glb"
        w, h = args.size.split("x")
        args.out.parent.mkdir(parents=True, exist_ok=True)
        out = args.out.resolve()
        out.unlink(missing_ok=True)
        cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu-sandbox", "--use-angle=swiftshader",
               "--enable-unsafe-swiftshader", "--hide-scrollbars", f"--window-size={w},{h}",
               "--virtual-time-budget=15000", f"--screenshot={out}", url]
        try:
            subprocess.run(cmd, check=False, capture_output=True, timeout=120)
        finally:
            server.shutdown()
    if not out.exists():
        print(f"{out}: chromium wrote no screenshot", file=sys.stderr)
        return 1
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
