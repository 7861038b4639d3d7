"""Accuracy benchmark: a fixed synthetic set and the dev set, evaluated with one configuration.

    python benchmarks/accuracy.py [--preset fast] [--settings FILE.toml] [--engine pybullet]
                                  [--workers 2] [--synthetic-n 240] [--skip-dev] [--skip-synthetic]

The synthetic set is generated with a fixed seed (2026: 240 objects, 35 % chairs, every style
and class), so runs on different days compare.  Each evaluation goes to
``benchmarks/runs/<date>-<name>/`` (resumable: rerun the same command to continue after an
interruption) and its metrics are appended to ``benchmarks/results/accuracy-<date>.md``.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SYNTH_SEED = 2026


def main() -> None:
    from chair_imagination import Settings
    from chair_imagination.evaluate import evaluate
    from chair_imagination.report import summary_text
    from chair_imagination.synthetic import generate_dataset

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--settings", type=Path)
    ap.add_argument("--engine", default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--synthetic-n", type=int, default=240)
    ap.add_argument("--dev", type=Path, default=HERE.parent.parent / "shared" / "data" / "dev")
    ap.add_argument("--skip-dev", action="store_true")
    ap.add_argument("--skip-synthetic", action="store_true")
    ap.add_argument("--tag", default="", help="suffix of the run folders")
    args = ap.parse_args()

    s = Settings.from_toml(args.settings, base=args.preset) if args.settings else Settings.preset(args.preset)
    if args.engine:
        s = s.replace(engine=args.engine)
    day = dt.date.today().isoformat()
    name = f"{s.preset_name}-{s.engine}" + (f"-{args.tag}" if args.tag else "")
    sets = []
    if not args.skip_synthetic:
        synth = HERE / "data" / f"synthetic-{SYNTH_SEED}-{args.synthetic_n}"
        if not (synth / "labels.csv").exists():
            generate_dataset(synth, args.synthetic_n, SYNTH_SEED)
        sets.append(("synthetic", synth))
    if not args.skip_dev:
        if (args.dev / "labels.csv").exists():
            sets.append(("dev", args.dev))
        else:
            print(f"dev set not found at {args.dev}: skipped", file=sys.stderr)
    out_md = HERE / "results" / f"accuracy-{day}.md"
    out_md.parent.mkdir(parents=True, exist_ok=True)
    if not out_md.exists():
        out_md.write_text(f"# Accuracy benchmark, {day}\n")
    for set_name, path in sets:
        run_dir = HERE / "runs" / f"{day}-{set_name}-{name}"
        metrics = evaluate(path, run_dir, s, workers=args.workers, progress=True)
        text = summary_text(metrics)
        cats = metrics.get("by_category", {})
        wrong_cats = ", ".join(f"{k} {v['correct']}/{v['n']}" for k, v in cats.items() if v["correct"] < v["n"])
        with out_md.open("a") as fh:
            fh.write(f"\n## {set_name}: {name} ({dt.datetime.now().isoformat(timespec='minutes')})\n"
                     f"`{' '.join(sys.argv)}` → `{run_dir.relative_to(HERE.parent)}`\n\n```\n{text}\n```\n"
                     f"categories not all right: {wrong_cats or 'none'}\n")
        (run_dir / "benchmark.json").write_text(json.dumps({"set": set_name, "settings": name, "metrics": metrics},
                                                           indent=1))
        print(f"[{set_name}] {text}")


if __name__ == "__main__":
    main()
