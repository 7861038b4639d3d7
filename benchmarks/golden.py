"""A golden file of a run's verdicts, and the check that a later run gives the same ones.

    python benchmarks/golden.py write RUN_DIR [--out benchmarks/results/golden-dev-fast.json]
    python benchmarks/golden.py check RUN_DIR [--golden benchmarks/results/golden-dev-fast.json]

A refactoring that must not change the model stores the dev set's results of the default preset
before its first move (``chair-imagination evaluate ../shared/data/dev --out RUN_DIR``) and
checks the run after its last: every object's ``is_chair``, ``correct_sittings``,
``sitting_quality``, candidate pose and functional pose must be identical, bit for bit.
``check`` prints every difference and exits 1 if there is one.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT = HERE / "results" / "golden-dev-fast.json"
KEYS = ("is_chair", "correct_sittings", "sitting_quality", "candidate_pose_index", "functional_pose", "error")


def extract(run_dir: Path) -> dict:
    """``{file: {key: value}}`` of the verdict keys of a run's ``results.jsonl``."""
    rows = {}
    for line in (run_dir / "results.jsonl").read_text().splitlines():
        if line.strip():
            r = json.loads(line)
            rows[r["file"]] = {k: r.get(k) for k in KEYS}
    meta = json.loads((run_dir / "run.json").read_text()) if (run_dir / "run.json").exists() else {}
    return {"objects": dict(sorted(rows.items())), "versions": meta.get("versions"),
            "preset": (meta.get("settings") or {}).get("preset")}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=("write", "check"))
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--golden", "--out", dest="golden", type=Path, default=DEFAULT)
    ap.add_argument("--commit", default="", help="(write) the commit the run was made at")
    args = ap.parse_args()
    now = extract(args.run_dir)
    if args.mode == "write":
        now["commit"] = args.commit
        args.golden.parent.mkdir(parents=True, exist_ok=True)
        args.golden.write_text(json.dumps(now, indent=1, sort_keys=True) + "\n")
        print(f"wrote {len(now['objects'])} objects to {args.golden}")
        return 0
    gold = json.loads(args.golden.read_text())
    g, n = gold["objects"], now["objects"]
    missing = sorted(set(g) - set(n))
    extra = sorted(set(n) - set(g))
    diffs = [(f, k, g[f].get(k), n[f].get(k)) for f in sorted(set(g) & set(n)) for k in KEYS
             if g[f].get(k) != n[f].get(k)]
    for f, k, a, b in diffs:
        print(f"DIFF {f} {k}: {json.dumps(a)} -> {json.dumps(b)}")
    for f in missing:
        print(f"MISSING {f}")
    for f in extra:
        print(f"EXTRA {f}")
    same = len(set(g) & set(n)) - len({f for f, *_ in diffs})
    print(f"{same} of {len(g)} objects identical on {', '.join(KEYS)} "
          f"(golden at {gold.get('commit') or '?'}, {len(diffs)} differences, {len(missing)} missing, "
          f"{len(extra)} extra)")
    return 1 if diffs or missing or extra else 0


if __name__ == "__main__":
    sys.exit(main())
