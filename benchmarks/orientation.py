"""Orientation benchmark: does the verdict depend on how the input mesh happens to be turned?

Every chair of a labelled set and a seeded sample of its non-chairs, each turned by ``--rotations``
seeded uniformly random rotations (applied to the loaded mesh, as a user's file would come), is
classified with one configuration.  Reported: the share of objects that get one verdict in every
orientation, and the share of the chairs called a chair in every orientation whose functional
pose is the same in all of them once the rotation is undone (the world up axis in the original
file's frame within the paper's criterion, 1 − v·v' ≤ 0.01, of the first orientation's).

    python benchmarks/orientation.py [--dataset ../shared/data/dev] [--non-chairs 30]
                                     [--rotations 6] [--preset fast] [--workers 2] [--tag T]

Each (object, rotation) runs in its own process (``evaluate``'s executor: a crash costs one
result); results go to ``benchmarks/runs/<date>-orientation-<preset>[-tag]/results.jsonl``
(rerun to resume) and the summary is appended to ``benchmarks/results/orientation-<date>.md``.
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import json
import random
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import environment  # noqa: E402  - benchmarks/environment.py


def rotation(seed: int, k: int) -> np.ndarray:
    """The k-th test rotation of an object (R_new_from_file), seeded by the object and k."""
    from scipy.spatial.transform import Rotation

    return Rotation.random(random_state=np.random.default_rng([seed, k])).as_matrix()


def pick(rows: list[dict], n_non_chairs: int, seed: int) -> list[dict]:
    chairs = [r for r in rows if r["label"] == "chair"]
    others = [r for r in rows if r["label"] != "chair"]
    random.Random(seed).shuffle(others)
    return chairs + others[:n_non_chairs]


def run_one(task: dict, preset: str) -> dict:
    """Classify one object in one orientation; the functional pose's up axis is mapped back to
    the original file's frame."""
    import trimesh

    from chair_imagination import Settings, imagine
    from chair_imagination.io import load_mesh

    mesh = load_mesh(task["path"])
    R = np.asarray(task["R"])
    turned = trimesh.Trimesh(mesh.vertices @ R.T, mesh.faces, process=False)
    v = imagine(turned, Settings.preset(preset).replace(workers=1), name=task["key"])
    up = None
    if v.functional_pose is not None:
        up = (R.T @ np.asarray(v.functional_pose.up_in_mesh_frame)).tolist()
    return {"key": task["key"], "file": task["file"], "label": task["label"], "k": task["k"],
            "is_chair": v.is_chair, "N": v.correct_sittings, "S": v.sitting_quality, "up_file": up,
            "n_hulls": v.object.get("n_hulls"), "time_s": v.timings_s.get("total")}


def summarise(results: list[dict], n_rot: int) -> tuple[str, dict]:
    by = {}
    for r in results:
        by.setdefault(r["file"], []).append(r)
    lines, stable, complete = [], 0, 0
    chairs_all = pose_same = 0
    per_object = {}
    for f, rs in sorted(by.items()):
        rs = sorted(rs, key=lambda r: r["k"])
        if len(rs) < n_rot or any("error" in r for r in rs):
            per_object[f] = {"complete": False}
            continue
        complete += 1
        verdicts = [r["is_chair"] for r in rs]
        one = len(set(verdicts)) == 1
        stable += one
        same_pose = None
        if all(verdicts) and all(r["up_file"] for r in rs):
            chairs_all += 1
            u0 = np.asarray(rs[0]["up_file"])
            same_pose = all(1 - float(np.dot(u0, r["up_file"])) <= 0.01 for r in rs)
            pose_same += same_pose
        per_object[f] = {"label": rs[0]["label"], "one_verdict": one, "same_pose": same_pose,
                         "N": [r["N"] for r in rs], "is_chair": verdicts}
        if not one or same_pose is False:
            lines.append(f"| {f} | {rs[0]['label']} | {' '.join('C' if x else '-' for x in verdicts)} | "
                         f"{' '.join(str(r['N']) for r in rs)} | {same_pose} |")
    summary = {"objects": complete, "one_verdict": stable, "share_one_verdict": stable / max(1, complete),
               "chairs_every_orientation": chairs_all, "same_pose": pose_same,
               "share_same_pose": pose_same / max(1, chairs_all), "per_object": per_object}
    text = (f"objects {complete}: one verdict in all {n_rot} orientations {stable} "
            f"({summary['share_one_verdict']:.3f}); chairs called chair in every orientation {chairs_all}, "
            f"same functional pose {pose_same} ({summary['share_same_pose']:.3f})")
    table = ("| object | label | verdicts | N | same pose |\n|---|---|---|---|---|\n" + "\n".join(lines)
             if lines else "every object: one verdict, one pose")
    return text + "\n\n" + table, summary


def main() -> None:
    from chair_imagination.evaluation import LocalExecutor

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--dataset", type=Path, default=HERE.parent.parent / "shared" / "data" / "dev")
    ap.add_argument("--non-chairs", type=int, default=30)
    ap.add_argument("--rotations", type=int, default=6)
    ap.add_argument("--preset", default="fast")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=2026, help="seed of the non-chair sample and the rotations")
    ap.add_argument("--timeout", type=float, default=900.0)
    ap.add_argument("--tag", default="")
    args = ap.parse_args()

    labels = args.dataset / "labels.csv"
    if not labels.exists():
        sys.exit(f"{labels}: not found")
    rows = pick(list(csv.DictReader(labels.open())), args.non_chairs, args.seed)
    tasks = []
    for i, r in enumerate(rows):
        obj_seed = args.seed * 1000 + i
        for k in range(args.rotations):
            tasks.append({"key": f"{r['file']}#{k}", "file": r["file"], "label": r["label"], "k": k,
                          "path": str(args.dataset / r["file"]), "R": rotation(obj_seed, k).tolist()})
    day = dt.date.today().isoformat()
    run_dir = HERE / "runs" / (f"{day}-orientation-{args.preset}" + (f"-{args.tag}" if args.tag else ""))
    run_dir.mkdir(parents=True, exist_ok=True)
    store = run_dir / "results.jsonl"
    done = {}
    if store.exists():
        for line in store.read_text().splitlines():
            try:
                d = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut by a kill: its task runs again
            done[d["key"]] = d
    todo = [t for t in tasks if t["key"] not in done]
    print(f"{len(tasks)} tasks, {len(todo)} to run -> {run_dir}", file=sys.stderr)

    def failed(task, why):
        return {"key": task["key"], "file": task["file"], "label": task["label"], "k": task["k"], "error": why}

    ex = LocalExecutor(workers=args.workers, timeout_s=args.timeout)
    with store.open("a") as fh:
        for n, (task, result) in enumerate(ex.map(lambda t: run_one(t, args.preset), todo, failed), 1):
            if isinstance(result, dict) and "__error__" in result:
                result = failed(task, result["__error__"])
            fh.write(json.dumps(result) + "\n")
            fh.flush()
            done[task["key"]] = result
            print(f"[{n}/{len(todo)}] {task['key']} {'error' if 'error' in result else result['is_chair']}",
                  file=sys.stderr)
    text, summary = summarise([done[t["key"]] for t in tasks if t["key"] in done], args.rotations)
    summary["environment"] = environment.record()
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=1))
    out_md = HERE / "results" / f"orientation-{day}.md"
    if not out_md.exists():
        out_md.write_text(f"# Orientation benchmark, {day}\n")
    with out_md.open("a") as fh:
        fh.write(f"\n## {args.preset}{' ' + args.tag if args.tag else ''} "
                 f"({dt.datetime.now().isoformat(timespec='minutes')})\n`{' '.join(sys.argv)}`\n\n{text}\n")
    print(text)


if __name__ == "__main__":
    main()
