"""The environment the benchmarks run in, against the one their figures were measured in.

A verdict depends on the versions of the engines and geometry libraries, so every benchmark
records which versions it ran with and whether they are those of ``benchmarks/constraints.txt``
(the exact versions behind the committed results).  Install them with::

    python -m pip install -e '.[dev]' -c benchmarks/constraints.txt

and rewrite the file from the current environment (after an upgrade, with new results) with::

    python benchmarks/environment.py --freeze
"""

from __future__ import annotations

import argparse
import re
import sys
from importlib.metadata import PackageNotFoundError, distribution, version
from pathlib import Path

HERE = Path(__file__).resolve().parent
CONSTRAINTS = HERE / "constraints.txt"
PROJECT = "chair-imagination"


def _norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def pinned(path: Path = CONSTRAINTS) -> dict[str, str]:
    """``{package: version}`` of a constraints file (``name==version`` lines)."""
    out = {}
    for line in path.read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if "==" in line:
            name, _, ver = line.partition("==")
            out[_norm(name)] = ver.strip()
    return out


def closure(root: str = PROJECT, extras: tuple[str, ...] = ("dev",)) -> dict[str, str]:
    """Installed versions of ``root``'s requirements (with ``extras``) and all of theirs."""
    seen: dict[str, str] = {}
    todo = [(root, set(extras))]
    while todo:
        name, want = todo.pop()
        try:
            dist = distribution(name)
        except PackageNotFoundError:
            continue
        key = _norm(dist.metadata["Name"])
        if key in seen and not want:
            continue
        seen[key] = dist.version
        for req in dist.requires or []:
            spec, _, marker = req.partition(";")
            m = re.match(r"\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*(\[([^\]]*)\])?", spec)
            if not m:
                continue
            extra = re.search(r"extra\s*==\s*['\"]([^'\"]+)['\"]", marker)
            if extra and extra.group(1) not in want:
                continue
            if marker and not extra and not _marker_holds(marker):
                continue
            sub = {e.strip() for e in (m.group(3) or "").split(",") if e.strip()}
            if _norm(m.group(1)) not in seen or sub:
                todo.append((m.group(1), sub))
    seen.pop(_norm(root), None)
    return dict(sorted(seen.items()))


def _marker_holds(marker: str) -> bool:
    try:
        from packaging.markers import Marker

        return Marker(marker).evaluate()
    except Exception:  # noqa: BLE001 - without packaging, keep the requirement
        return True


def check(path: Path = CONSTRAINTS) -> dict:
    """How the installed versions compare with the constraints file (JSON-ready)."""
    differs = {}
    for name, want in pinned(path).items():
        try:
            have = version(name)
        except PackageNotFoundError:
            have = None
        if have != want:
            differs[name] = {"pinned": want, "installed": have}
    return {"constraints": str(path.relative_to(HERE.parent)), "matches": not differs, "differs": differs}


def record() -> dict:
    """:func:`check`, with a warning on stderr when the environment is not the pinned one."""
    info = check()
    if not info["matches"]:
        shown = ", ".join(f"{k} {v['installed']} (pinned {v['pinned']})" for k, v in list(info["differs"].items())[:6])
        print(f"warning: not the environment of {info['constraints']}: {shown}; figures may differ",
              file=sys.stderr)
    return info


def freeze(path: Path = CONSTRAINTS) -> None:
    versions = closure()
    lines = [f"# Exact versions behind benchmarks/results/ (python {sys.version.split()[0]}).",
             "# Written by `python benchmarks/environment.py --freeze`; install with",
             "#   python -m pip install -e '.[dev]' -c benchmarks/constraints.txt"]
    lines += [f"{k}=={v}" for k, v in versions.items()]
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {len(versions)} pins to {path}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--freeze", action="store_true", help="Rewrite constraints.txt from this environment.")
    args = ap.parse_args()
    if args.freeze:
        freeze()
    else:
        import json

        print(json.dumps(check(), indent=1))
