"""Hull fidelity benchmark: how much of a seat the collision hulls fill, before and after the
refinement (``preprocess.refine_hulls``), on labelled sets whose upright direction is known.

    python benchmarks/hull_fidelity.py [--sets dev,soup,messy-tune,messy-test] [--preset fast]
                                       [--workers 2] [--limit N]

For every object: the share of its footprint, seen from its true up direction, where some hull
stands more than 5 cm above the mesh (``fidelity.filled_share_along``: the probe of issue 12),
with the preset's decomposition as it is and with the refinement on; the hull counts and the
refinement's time.  Each object runs in its own process (a crash costs one row).  Results:
``benchmarks/results/hull-fidelity-<date>.md``.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import environment  # noqa: E402  - benchmarks/environment.py
sys.path.insert(0, str(HERE))


def one(task: dict, preset: str) -> dict:
    import trimesh

    from chair_imagination import Settings
    from chair_imagination.fidelity import filled_share_along
    from chair_imagination.io import load_mesh
    from chair_imagination.preprocess import prepare, refined_hulls

    mesh = load_mesh(task["path"])
    # One decomposition: "before" is the preset's hulls as it gives them, "after" the same hulls
    # refined, exactly as prepare() refines them when the setting is on.
    s = Settings.preset(preset).replace(preprocess={"refine_hulls": False, "cache": False}).preprocess
    obj = prepare(mesh, s, name=task["file"])
    up_obb = obj.R_obb_from_mesh @ np.asarray(task["up"], float)
    obb_mesh = trimesh.Trimesh(obj.vertices_obb_m, obj.faces, process=False)
    t0 = time.perf_counter()
    after, report, _ = refined_hulls(obb_mesh, list(obj.hulls), s, refine=True)
    refine_s = time.perf_counter() - t0
    out = {"file": task["file"], "label": task["label"], "category": task["category"], "refine_s": refine_s}
    for name, hulls, rep in (("before", obj.hulls, obj.info["hull_fidelity"]), ("after", after, report)):
        out[name] = {"share_5cm": filled_share_along(hulls, obj.vertices_obb_m, obj.faces, up_obb),
                     "n_hulls": len(hulls), "n_parts": obj.info["n_parts"], "report": rep}
    return out


def sets_from(names: list[str], dev: Path, messy: Path) -> list[tuple[str, Path]]:
    from accuracy import SOUP_N, SYNTH_SEED, split_view

    out = []
    for name in names:
        if name == "dev":
            out.append((name, dev))
        elif name == "soup":
            from chair_imagination.synthetic import generate_dataset

            soup = HERE / "data" / f"soup-{SYNTH_SEED}-{SOUP_N}"
            if not (soup / "labels.csv").exists():
                generate_dataset(soup, SOUP_N, SYNTH_SEED, soup="heavy")
            out.append((name, soup))
        elif name in ("messy-tune", "messy-test"):
            out.append((name, split_view(messy, name.split("-")[1])))
        else:
            sys.exit(f"unknown set {name!r}")
    return out


def main() -> None:
    from chair_imagination.evaluation import LocalExecutor

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sets", default="dev,soup,messy-tune,messy-test")
    ap.add_argument("--dev", type=Path, default=HERE.parent.parent / "shared" / "data" / "dev")
    ap.add_argument("--messy", type=Path, default=HERE / "data" / "messy")
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--limit", type=int, default=0)
    args = ap.parse_args()

    lines = []
    for set_name, path in sets_from([x for x in args.sets.split(",") if x], args.dev, args.messy):
        labels = path / "labels.csv"
        if not labels.exists():
            print(f"{labels}: not found, {set_name} skipped", file=sys.stderr)
            continue
        rows = list(csv.DictReader(labels.open()))
        if args.limit:
            rows = rows[:args.limit]
        tasks = [{"file": r["file"], "path": str(path / r["file"]), "label": r["label"],
                  "category": r.get("category", ""), "up": [float(r["up_x"]), float(r["up_y"]), float(r["up_z"])]}
                 for r in rows]
        results = []
        for task, res in LocalExecutor(workers=args.workers, timeout_s=1800).map(
                lambda t: one(t, args.preset), tasks, lambda t, why: {"file": t["file"], "error": why}):
            results.append(res)
            print(f"[{set_name} {len(results)}/{len(tasks)}] {task['file']}", file=sys.stderr)
        ok = [r for r in results if "error" not in r and "__error__" not in r]
        lines.append(summarise(set_name, ok, len(results) - len(ok)))
    day = dt.date.today().isoformat()
    out_md = HERE / "results" / f"hull-fidelity-{day}.md"
    if not out_md.exists():
        out_md.write_text(f"# Hull fidelity benchmark, {day}\n\n"
                          "Share of the footprint, seen from the true up direction, where the collision hulls stand "
                          "more than 5 cm above the mesh.\n")
    with out_md.open("a") as fh:
        env = environment.record()
        fh.write(f"\n## {args.preset} ({dt.datetime.now().isoformat(timespec='minutes')})\n"
                 f"`{' '.join(sys.argv)}`; environment "
                 f"{'as pinned in ' + env['constraints'] if env['matches'] else 'differs: ' + json.dumps(env['differs'])}\n\n"
                 "| set | objects | errors | mean before | mean after | p90 before | p90 after | > 20 % before | "
                 "> 20 % after | chairs > 20 % before | after | hulls before | after | refinement s (mean, max) |\n"
                 "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n" + "\n".join(lines) + "\n")
    print("\n".join(lines))


def summarise(name: str, rows: list[dict], n_err: int) -> str:
    b = np.array([r["before"]["share_5cm"] for r in rows])
    a = np.array([r["after"]["share_5cm"] for r in rows])
    chair = np.array([r["label"] == "chair" for r in rows])
    hb = np.mean([r["before"]["n_hulls"] for r in rows])
    ha = np.mean([r["after"]["n_hulls"] for r in rows])
    extra = np.array([r["refine_s"] for r in rows])
    return (f"| {name} | {len(rows)} | {n_err} | {b.mean():.3f} | {a.mean():.3f} | {np.percentile(b, 90):.3f} | "
            f"{np.percentile(a, 90):.3f} | {(b > 0.2).sum()} | {(a > 0.2).sum()} | {(b[chair] > 0.2).sum()} | "
            f"{(a[chair] > 0.2).sum()} | {hb:.1f} | {ha:.1f} | {extra.mean():.2f}, {extra.max():.2f} |")


if __name__ == "__main__":
    main()
