"""Speed benchmark: the faithful mode against the fast mode(s) on the same objects, in one run.

For each mode it runs ``evaluate`` on the same objects (each mode with its own, initially empty
decomposition cache, so preprocessing is paid by every mode) and reports per-stage seconds per
object, wall seconds per object with the given number of workers, the ratio to the baseline mode,
the peak memory per worker process, and the agreement of verdicts and functional poses with the
baseline.  The machine is shared and noisy: compare modes by the ratios measured in the same run.

    python benchmarks/speed.py --dataset ../shared/data/dev --n 24 --workers 2 \
        --modes paper,fast [--engines pybullet,mujoco]

Results: ``benchmarks/results/speed-YYYY-MM-DD.{md,json}`` (appends a section when the file exists).
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import os
import random
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import environment  # noqa: E402  - benchmarks/environment.py


def pick_objects(dataset: Path, n: int, seed: int, first: bool = False) -> Path:
    """A stratified subset (all chairs up to n/3, the rest non-chairs), or the first ``n`` rows
    (``first``), as a temporary labels.csv."""
    rows = list(csv.DictReader((dataset / "labels.csv").open()))
    if first:
        chosen = rows[:n]
    else:
        rng = random.Random(seed)
        chairs = [r for r in rows if r["label"] == "chair"]
        others = [r for r in rows if r["label"] != "chair"]
        rng.shuffle(chairs)
        rng.shuffle(others)
        k = min(len(chairs), max(1, n // 3))
        chosen = chairs[:k] + others[: n - k]
        rng.shuffle(chosen)
    tmp = Path(tempfile.mkdtemp(prefix="speed-set-"))
    with (tmp / "labels.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()))
        w.writeheader()
        for r in chosen:
            r = dict(r)
            if not os.path.isabs(r["file"]):
                r["file"] = str((dataset / r["file"]).resolve())
            w.writerow(r)
    return tmp


def mode_settings(mode: str, engine: str):
    """A mode is a preset name or a settings TOML file (its name stem labels the mode)."""
    from chair_imagination import Settings

    s = Settings.from_toml(mode) if mode.endswith(".toml") else Settings.preset(mode)
    return s.replace(engine=engine)


def run_mode(subset: Path, preset: str, engine: str, workers: int, work: Path) -> dict:
    from chair_imagination.evaluation import evaluate, read_results

    label = Path(preset).stem
    out = work / f"{label}-{engine}"
    cache = work / f"cache-{label}-{engine}"
    shutil.rmtree(out, ignore_errors=True)
    shutil.rmtree(cache, ignore_errors=True)
    os.environ["CHAIR_IMAGINATION_CACHE"] = str(cache)
    s = mode_settings(preset, engine)
    t0 = time.perf_counter()
    metrics = evaluate(subset, out, s, workers=workers, save_trial_scores=False)
    wall = time.perf_counter() - t0
    rows = {r["file"]: r for r in read_results(out)}
    return {"preset": label, "engine": engine, "wall_s": wall, "rows": rows, "metrics": metrics}


def summarise(run: dict, n: int) -> dict:
    rows = [r for r in run["rows"].values() if not r.get("error")]
    stage = {k: float(np.mean([r["timings_s"][k] for r in rows])) for k in ("preprocess", "stable", "functional", "total")}
    rss = [r.get("peak_rss_mib") for r in rows if r.get("peak_rss_mib")]
    m = run["metrics"]
    return {"mode": f"{run['preset']}/{run['engine']}", "objects": n, "errors": m.get("n_errors", 0),
            "wall_s_per_object": run["wall_s"] / n, "cpu_s_per_object": stage["total"],
            "median_s_per_object": float(np.median([r["timings_s"]["total"] for r in rows])) if rows else None,
            "stage_s": stage, "peak_rss_mib": max(rss) if rss else None,
            "accuracy": m.get("accuracy"), "pose_precision": (m.get("pose") or {}).get("precision"),
            "pose_recall": (m.get("pose") or {}).get("recall")}


def agreement(base: dict, other: dict) -> dict:
    from chair_imagination.evaluation.metrics import pose_correct

    same_verdict = same_pose = chairs = 0
    differ = []
    for f, b in base["rows"].items():
        o = other["rows"].get(f)
        if o is None or b.get("error") or o.get("error"):
            continue
        if bool(b["is_chair"]) == bool(o["is_chair"]):
            same_verdict += 1
        else:
            differ.append(Path(f).name)
        if b["is_chair"] and o["is_chair"]:
            chairs += 1
            same_pose += pose_correct(o["functional_pose"]["up_in_mesh_frame"], b["functional_pose"]["up_in_mesh_frame"])
    n = len(base["rows"])
    return {"verdict_agreement": same_verdict / n if n else None, "verdicts_differ": differ,
            "pose_agreement": same_pose / chairs if chairs else None, "both_chair": chairs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", type=Path, default=HERE.parent.parent / "shared" / "data" / "dev")
    ap.add_argument("--n", type=int, default=24)
    ap.add_argument("--first", action="store_true", help="the first N rows of labels.csv, not a stratified sample")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--modes", default="paper,fast", help="presets or settings .toml files; the first is the baseline")
    ap.add_argument("--engines", default="pybullet")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    args = ap.parse_args()
    if not (args.dataset / "labels.csv").exists():
        sys.exit(f"no labels.csv in {args.dataset}")
    subset = pick_objects(args.dataset, args.n, args.seed, first=args.first)
    n = sum(1 for _ in csv.DictReader((subset / "labels.csv").open()))
    work = Path(tempfile.mkdtemp(prefix="speed-runs-"))
    runs = []
    for engine in args.engines.split(","):
        for preset in args.modes.split(","):
            print(f"running {preset}/{engine} on {n} objects with {args.workers} workers ...", flush=True)
            runs.append(run_mode(subset, preset, engine, args.workers, work))
    base = runs[0]
    table = []
    for r in runs:
        row = summarise(r, n)
        row["speedup_vs_baseline"] = base["wall_s"] / r["wall_s"]
        row.update(agreement(base, r))
        table.append(row)
    from chair_imagination.pipeline import versions

    day = dt.date.today().isoformat()
    args.out.mkdir(parents=True, exist_ok=True)
    record = {"date": day, "dataset": str(args.dataset), "n": n, "workers": args.workers, "seed": args.seed,
              "versions": versions(), "environment": environment.record(), "command": " ".join(sys.argv),
              "table": table}
    jpath = args.out / f"speed-{day}.json"
    history = json.loads(jpath.read_text()) if jpath.exists() else []
    history.append(record)
    jpath.write_text(json.dumps(history, indent=1))
    lines = [f"\n## {dt.datetime.now().isoformat(timespec='minutes')}: {n} objects of {args.dataset.name}, "
             f"{args.workers} workers", f"`{record['command']}`", "",
             "| mode | s/object (wall, workers) | CPU s/object | preprocess | stable | functional | speed-up | "
             "verdict agreement | pose agreement | accuracy | pose P / R | peak MiB/worker |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for t in table:
        st = t["stage_s"]
        fmt = lambda x, f="{:.2f}": "n/a" if x is None else f.format(x)  # noqa: E731
        lines.append(f"| {t['mode']} | {fmt(t['wall_s_per_object'])} | {fmt(t['cpu_s_per_object'])} | "
                     f"{fmt(st['preprocess'])} | {fmt(st['stable'])} | {fmt(st['functional'])} | "
                     f"{fmt(t['speedup_vs_baseline'], '{:.1f}x')} | {fmt(t['verdict_agreement'], '{:.3f}')} | "
                     f"{fmt(t['pose_agreement'], '{:.3f}')} | {fmt(t['accuracy'], '{:.3f}')} | "
                     f"{fmt(t['pose_precision'])} / {fmt(t['pose_recall'])} | {fmt(t['peak_rss_mib'], '{:.0f}')} |")
        if t["verdicts_differ"]:
            lines.append(f"|  | verdicts differ from the baseline on: {', '.join(t['verdicts_differ'])} |||||||||||")
    mpath = args.out / f"speed-{day}.md"
    if not mpath.exists():
        mpath.write_text(f"# Speed benchmark, {day}\n")
    with mpath.open("a") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
