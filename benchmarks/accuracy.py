"""Accuracy benchmark: fixed synthetic sets, the dev set and the messy set, one configuration.

    python benchmarks/accuracy.py [--preset fast] [--settings FILE.toml] [--engine pybullet]
                                  [--workers 2] [--synthetic-n 240] [--seed 1]
                                  [--sets synthetic,soup,dev,messy-tune] [--tag T]

Sets: ``synthetic`` (generated with a fixed seed, 2026: 240 objects, 35 % chairs, every style
and class), ``soup`` (the same generator writing every object as triangle soup, ``--soup
heavy``, 80 objects), ``dev`` (``shared/data/dev``), ``messy-tune`` and ``messy-test`` (the two
halves of the messy set, ``benchmarks/messy``; build it first with
``benchmarks/messy/build.py``), ``messy2`` (a second real set from 18 other sources,
``benchmarks/messy2``; built by the same script), ``messy3`` (a third, from 23 more sources,
``benchmarks/messy3``), ``messy4`` (a fourth, from 49 more sources, ``benchmarks/messy4``) and
``messy5`` (a fifth, from 45 more sources, ``benchmarks/messy5``: tuning data from the start).
``messy4`` is for reporting: nothing is tuned on it.  (The messy set's test half was held out
until 2026-12-18, ``messy2`` until the second session of 2026-12-21 and ``messy3`` until the
fourth; the failures of all three have been studied since, so they are tuning data now.)
Runs on different days compare.  Each evaluation goes to
``benchmarks/runs/<date>-<name>/`` (resumable: rerun the same command to continue after an
interruption) and its metrics are appended to ``benchmarks/results/accuracy-<date>.md``.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import environment  # noqa: E402  - benchmarks/environment.py
SYNTH_SEED = 2026


#: Objects of the soup set (heavy soup is slow to decompose: a smaller set).
SOUP_N = 80


def split_view(messy: Path, split: str) -> Path:
    """A folder holding the rows of one half of the messy set (labels.csv; meshes linked)."""
    view = messy.parent / f"{messy.name}-{split}"
    view.mkdir(parents=True, exist_ok=True)
    link = view / "meshes"
    if not link.exists():
        link.symlink_to((messy / "meshes").resolve(), target_is_directory=True)
    with (messy / "labels.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    with (view / "labels.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
        w.writeheader()
        w.writerows(r for r in rows if r.get("split") == split)
    return view


def main() -> None:
    from chair_imagination import Settings
    from chair_imagination.evaluation import evaluate
    from chair_imagination.evaluation.report import summary_text
    from chair_imagination.synthetic import generate_dataset

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--settings", type=Path)
    ap.add_argument("--engine", default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--synthetic-n", type=int, default=240)
    ap.add_argument("--dev", type=Path, default=HERE.parent.parent / "shared" / "data" / "dev")
    ap.add_argument("--messy", type=Path, default=HERE / "data" / "messy")
    ap.add_argument("--messy2", type=Path, default=HERE / "data" / "messy2")
    ap.add_argument("--messy3", type=Path, default=HERE / "data" / "messy3")
    ap.add_argument("--messy4", type=Path, default=HERE / "data" / "messy4")
    ap.add_argument("--messy5", type=Path, default=HERE / "data" / "messy5")
    ap.add_argument("--sets", default="synthetic,dev",
                    help="comma-separated: synthetic, soup, dev, messy-tune, messy-test, messy2, messy3, messy4, messy5")
    ap.add_argument("--skip-dev", action="store_true", help="(same as leaving dev out of --sets)")
    ap.add_argument("--skip-synthetic", action="store_true", help="(same as leaving synthetic out of --sets)")
    ap.add_argument("--seed", type=int, default=None,
                    help="the settings' seed (the hull refinement's samples): a second seed shows which verdicts "
                         "the draw decides (docs/design.md); the run folders get -seed<N>")
    ap.add_argument("--tag", default="", help="suffix of the run folders")
    args = ap.parse_args()

    s = Settings.from_toml(args.settings, base=args.preset) if args.settings else Settings.preset(args.preset)
    if args.engine:
        s = s.replace(engine=args.engine)
    if args.seed is not None:
        s = s.replace(seed=args.seed)
    day = dt.date.today().isoformat()
    name = (f"{s.preset_name}-{s.engine}" + (f"-seed{s.seed}" if s.seed else "")
            + (f"-{args.tag}" if args.tag else ""))
    wanted = [x.strip() for x in args.sets.split(",") if x.strip()]
    wanted = [x for x in wanted if not (x == "dev" and args.skip_dev) and not (x == "synthetic" and args.skip_synthetic)]
    sets = []
    for set_name in wanted:
        if set_name == "synthetic":
            synth = HERE / "data" / f"synthetic-{SYNTH_SEED}-{args.synthetic_n}"
            if not (synth / "labels.csv").exists():
                generate_dataset(synth, args.synthetic_n, SYNTH_SEED)
            sets.append(("synthetic", synth))
        elif set_name == "soup":
            soup = HERE / "data" / f"soup-{SYNTH_SEED}-{SOUP_N}"
            if not (soup / "labels.csv").exists():
                generate_dataset(soup, SOUP_N, SYNTH_SEED, soup="heavy")
            sets.append(("soup", soup))
        elif set_name == "dev":
            if (args.dev / "labels.csv").exists():
                sets.append(("dev", args.dev))
            else:
                print(f"dev set not found at {args.dev}: skipped", file=sys.stderr)
        elif set_name in ("messy-tune", "messy-test"):
            if (args.messy / "labels.csv").exists():
                sets.append((set_name, split_view(args.messy, set_name.split("-")[1])))
            else:
                print(f"messy set not found at {args.messy} (build it with benchmarks/messy/build.py): "
                      f"{set_name} skipped", file=sys.stderr)
        elif set_name in ("messy2", "messy3", "messy4", "messy5"):
            where = getattr(args, set_name)
            if (where / "labels.csv").exists():
                sets.append((set_name, where))
            else:
                print(f"{set_name} set not found at {where} (build it as benchmarks/{set_name}/README.md says): "
                      "skipped", file=sys.stderr)
        else:
            sys.exit(f"unknown set {set_name!r}")
    env = environment.record()
    out_md = HERE / "results" / f"accuracy-{day}.md"
    out_md.parent.mkdir(parents=True, exist_ok=True)
    if not out_md.exists():
        out_md.write_text(f"# Accuracy benchmark, {day}\n")
    for set_name, path in sets:
        run_dir = HERE / "runs" / f"{day}-{set_name}-{name}"
        metrics = evaluate(path, run_dir, s, workers=args.workers, progress=True, render="failures",
                           run_info={"environment": env})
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
