"""report.html in a real headless browser (Debian's chromium): images load, one row per object,
errors first, sorting and the detail panel work, all from the file system.

The browser tests are skipped when chromium is not installed (``apt-get install chromium``);
nothing is downloaded.
"""

import json
import math
import os
import re
import shutil
import subprocess
import time
import urllib.request
from pathlib import Path

import pytest
from PIL import Image, ImageDraw

from chair_imagination.evaluation.metrics import compute_metrics
from chair_imagination.settings import Settings
from chair_imagination.evaluation.report import write_report

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--no-default-browser-check",
         "--hide-scrollbars", "--mute-audio"]


def _chromium() -> str:
    for p in (shutil.which("chromium"), "/usr/bin/chromium"):
        if p and os.access(p, os.X_OK):
            return p
    pytest.skip("Debian's chromium is not installed (apt-get install -y chromium): skipping the browser test")


def _png(path: Path, colour, size=(120, 90)):
    path.parent.mkdir(parents=True, exist_ok=True)
    img = Image.new("RGB", size, colour)
    ImageDraw.Draw(img).rectangle([10, 10, size[0] - 10, size[1] - 10], outline=(0, 0, 0), width=3)
    img.save(path)
    return path


def _gif(path: Path):
    frames = [Image.new("RGB", (60, 40), (20 * k, 80, 160)) for k in range(4)]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=80, loop=0)
    return path


def _row(file, label, is_chair, **kw):
    row = {"file": file, "path": f"/data/{file}", "label": label, "category": kw.pop("category", label),
           "is_chair": is_chair, "sitting_quality": kw.pop("S", 0.0), "correct_sittings": kw.pop("N", 0),
           "up_true": None, "functional_pose": None, "candidate_pose_index": 0,
           "stable_poses": [{"status": "evaluated", "correct_sittings": 3, "n_trials": 54, "n_drops": 9,
                             "mean_sitting_height_m": 0.45, "sitting_quality": 7.0, "top_height_m": 0.8}],
           "timings_s": {"total": kw.pop("t", 1.0)}}
    row.update(kw)
    return row


@pytest.fixture()
def report(tmp_path):
    """A run folder with 5 objects: renders as evaluate writes them (absolute paths), one
    render failure, one object that failed, one misclassified; a name that needs URL quoting."""
    out = tmp_path / "run dir"  # a space: links must be percent-encoded
    rows = []
    specs = [("chairs/a chair#1.obj", "chair", True, 12.0, 6, (40, 150, 60)),
             ("chairs/b.obj", "chair", False, 1.5, 1, (200, 60, 60)),  # misclassified
             ("tables/t.obj", "non_chair", False, 0.0, 0, (60, 60, 200))]
    for file, label, is_chair, S, N, colour in specs:
        folder = out / "renders" / "".join(c if c.isalnum() or c in "-_." else "_" for c in file)
        renders = [_png(folder / "functional_pose.png", colour), _png(folder / "stable_poses.png", colour, (200, 80)),
                   _gif(folder / "sitting.gif")]
        rows.append(_row(file, label, is_chair, S=S, N=N, renders=[str(p) for p in renders]))
    rows.append(_row("tables/u.obj", "non_chair", False, renders={"error": "RuntimeError: no display"}))
    rows.append({"file": "broken.obj", "path": "/data/broken.obj", "label": "chair", "category": "chair",
                 "error": "/data/broken.obj: no triangles", "error_kind": "input", "timings_s": {"total": 0.01}})
    # As a result line carries them: the run's settings (the report writes out their rule) and
    # a functional pose 10° off the truth.
    rows[0]["settings"] = Settings.preset("ci").to_dict()
    rows[0]["up_true"] = [0.0, 0.0, 1.0]
    rows[0]["functional_pose"] = {"up_in_mesh_frame": [0.0, math.sin(math.radians(10)), math.cos(math.radians(10))]}
    # ... its seat, and the seat kinds of the labels and of the verdicts.
    rows[0]["seats"] = [{"point_m": {"world": [0.2, 0.0, 0.45], "mesh": [0.1, 0.2, 0.45]},
                         "facing": {"world": [1.0, 0.0, 0.0], "mesh": [0.0, 1.0, 0.0]}, "seat_height_m": 0.45,
                         "seat_depth_m": 0.42, "seat_width_m": 0.5, "has_back": True, "n_sittings": 6}]
    for r, truth, found in zip(rows, ("back", "back", "none", "none"), ("back", "none", "none", "none")):
        r.update(seat_kind=truth, verdict_seat_kind=found)
    metrics = compute_metrics(rows)
    metrics.update(settings_preset="ci", engine="pybullet")
    page = write_report(rows, metrics, out)
    return page, rows


def _links(page: Path) -> list[str]:
    return re.findall(r"""(?:src|href)=['"]([^'"]+)['"]""", page.read_text())


def test_links_are_relative_and_survive_moving_the_folder(report, tmp_path):
    # No browser needed: every link is relative and names an existing file, also after the
    # run folder moved (the result lines still hold the old absolute paths).
    from urllib.parse import unquote

    page, rows = report
    for where in (page.parent, tmp_path / "moved"):
        if where != page.parent:
            shutil.move(str(page.parent), str(where))
            write_report(rows, compute_metrics(rows), where)
        links = _links(where / "report.html")
        data = json.loads(re.search(r'id="objects-data">(.*?)</script>', (where / "report.html").read_text(), re.S)
                          .group(1))
        links += [u for o in data for u in o["renders"]]
        assert len(links) >= 3 + 2 + 9
        for u in links:
            assert not re.match(r"^[a-z]+:", u) and not u.startswith("/"), u
            assert (where / unquote(u)).is_file(), u


def test_seat_count_and_kind_are_on_the_page(report):
    page, _ = report
    text = page.read_text()
    assert "<th data-type='num'>seats</th>" in text or ">seats<" in text
    assert "<h3>Seat kind</h3>" in text and "sittable (back or backless) precision" in text
    assert ">1 back<" in text  # the chair's row: one seat, with a back
    data = json.loads(re.search(r'id="objects-data">(.*?)</script>', text, re.S).group(1))
    first = next(o for o in data if o["file"] == "chairs/a chair#1.obj")
    assert first["seat_kind"] == "back" and first["seats"][0]["n_sittings"] == 6


def _run(args, timeout=90):
    return subprocess.run(args, capture_output=True, text=True, timeout=timeout)


def _dump_dom(chromium, url, profile):
    r = _run([chromium, *FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=10000", "--dump-dom", url])
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout


def _attrs(tag_html: str) -> dict:
    return dict(re.findall(r'([\w-]+)="([^"]*)"', tag_html))


@pytest.mark.browser
def test_report_opens_from_the_file_system(report, tmp_path):
    chromium = _chromium()
    page, rows = report
    text = page.read_text()
    assert "http://" not in text and "https://" not in text  # no external resources
    url = page.as_uri()

    dom = _dump_dom(chromium, url, tmp_path / "profile")
    body = _attrs(re.search(r"<body[^>]*>", dom).group(0))
    assert body.get("data-images-state") == "done", body
    # 3 thumbnails + PR curve + S-N plot + per-category plot, every one decoded (naturalWidth > 0).
    assert body["data-images-total"] == "6" and body["data-images-loaded"] == "6", body
    # The rule with the run's thresholds, and the pose error of the one object with a truth.
    assert "How an object is called chair" in dom and "(S &gt; 5 with N ≥ 2 or N ≥ 4) and S &gt; 0.1·N" in dom
    assert re.search(r'<td data-v="[0-9.e+-]+">10\.0</td>', dom)
    assert body["data-rows"] == str(len(rows))
    tbody = re.search(r'<table id="objects">.*?<tbody>(.*?)</tbody>', dom, re.S).group(1)
    classes = re.findall(r'<tr class="([^"]*)"', tbody)
    assert len(classes) == len(rows)
    assert classes[0].startswith("st-error") and classes[1].startswith("st-wrong")  # errors first
    assert '<div id="notice" role="alert"></div>' in dom  # no "images did not load" notice

    # Deep link to one object: the panel shows all its renders, loaded.
    dom = _dump_dom(chromium, url + "#obj=" + "chairs/a%20chair%231.obj", tmp_path / "profile")
    panel = _attrs(re.search(r'<aside id="detail"[^>]*>', dom).group(0))
    assert "hidden" not in panel and panel["data-file"] == "chairs/a chair#1.obj"
    assert panel["data-images-total"] == "3" and panel["data-images-loaded"] == "3", panel

    shot = tmp_path / "report.png"
    r = _run([chromium, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}", "--window-size=1280,1600",
              "--virtual-time-budget=10000", f"--screenshot={shot}", url + "#obj=tables%2Ft.obj"])
    assert r.returncode == 0 and shot.exists(), r.stderr[-2000:]
    img = Image.open(shot).convert("RGB")
    assert img.size == (1280, 1600)
    assert len(img.getcolors(1 << 20) or []) > 50  # a rendered page, not a blank one


# ---------------------------------------------------------------------- interaction (DevTools)
class _DevTools:
    """Just enough of the DevTools protocol: evaluate JS in a page and wait for its result."""

    def __init__(self, chromium, profile):
        from contextlib import ExitStack

        from websockets.sync.client import connect

        self._stack = ExitStack()
        self.proc = subprocess.Popen([chromium, *FLAGS, f"--user-data-dir={profile}", "--remote-debugging-port=0",
                                      "about:blank"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        self._stack.callback(self._stop)
        # With port 0 chromium picks a free port and writes it to DevToolsActivePort.
        active = Path(profile) / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while not (active.exists() and active.read_text().strip()):
            if time.monotonic() > deadline or self.proc.poll() is not None:
                self.close()
                pytest.fail("chromium did not open its DevTools port")
            time.sleep(0.05)
        port = int(active.read_text().split()[0])
        targets = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10))
        ws = next(t["webSocketDebuggerUrl"] for t in targets if t.get("type") == "page")
        self.ws = self._stack.enter_context(connect(ws, max_size=None, open_timeout=10))
        self._id = 0

    def _stop(self):
        self.proc.kill()
        self.proc.wait(10)

    def call(self, method, **params):
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv(timeout=30))
            if msg.get("id") == self._id:
                assert "error" not in msg, msg
                return msg["result"]

    def js(self, expression):
        r = self.call("Runtime.evaluate", expression=expression, awaitPromise=True, returnByValue=True)
        assert "exceptionDetails" not in r, r
        return r["result"].get("value")

    def wait(self, expression, timeout=20):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.js(expression):
                return
            time.sleep(0.1)
        raise AssertionError(f"timed out waiting for {expression}")

    def close(self):
        self._stack.close()


@pytest.mark.browser
def test_sorting_and_detail_panel(report, tmp_path):
    chromium = _chromium()
    pytest.importorskip("websockets")
    page, rows = report
    dt = _DevTools(chromium, tmp_path / "profile")
    try:
        dt.call("Page.navigate", url=page.as_uri())
        dt.wait("document.readyState === 'complete' && document.body.dataset.imagesState === 'done'")
        files = "Array.from(document.querySelectorAll('#objects tbody tr .file')).map(e => e.textContent)"
        assert dt.js(files)[0] == "broken.obj"
        col_S = "Array.from(document.querySelectorAll('#objects thead th')).findIndex(t => t.textContent === 'S')"
        click_S = f"document.querySelectorAll('#objects thead th')[{col_S}].click()"
        dt.js(click_S)
        assert dt.js(files) == ["tables/t.obj", "tables/u.obj", "chairs/b.obj", "chairs/a chair#1.obj",
                                "broken.obj"]  # ascending S, the failed object (no S) last
        dt.js(click_S)
        assert dt.js(files)[:2] == ["chairs/a chair#1.obj", "chairs/b.obj"]  # descending
        # Clicking a row opens its renders; a failed render says why.
        dt.js("document.querySelector('#objects tbody tr').click()")
        dt.wait("!document.getElementById('detail').hidden && "
                "document.getElementById('detail').dataset.imagesState === 'done'")
        assert dt.js("document.getElementById('detail').dataset.file") == "chairs/a chair#1.obj"
        assert dt.js("document.getElementById('detail').dataset.imagesLoaded") == "3"
        assert dt.js("Array.from(document.querySelectorAll('#detail img')).every(i => i.naturalWidth > 0)")
        detail = dt.js("document.getElementById('detail').textContent")
        assert "seat 1" in detail and "0.5 m wide" in detail and "seat kind" in detail, detail
        dt.js("Array.from(document.querySelectorAll('#objects tbody tr'))"
              ".find(r => r.textContent.includes('tables/u.obj')).click()")
        dt.wait("document.getElementById('detail').dataset.file === 'tables/u.obj'")
        assert "render failed: RuntimeError: no display" in dt.js("document.getElementById('detail').textContent")
        dt.js("document.dispatchEvent(new KeyboardEvent('keydown', {key: 'Escape'}))")
        assert dt.js("document.getElementById('detail').hidden")
    finally:
        dt.close()
