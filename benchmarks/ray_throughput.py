"""Throughput benchmark: objects per minute against workers, the local executor against Ray.

On one fixed, seeded synthetic set (``generate_dataset(n, seed)``: the default furniture mix), it
runs ``evaluate`` once per (executor, workers) pair, each into a fresh output folder with its own,
initially empty decomposition cache (every run pays preprocessing), and reports

* wall seconds of the run and objects per minute (what a user waits for),
* CPU seconds per object (user + system of the worker process and the processes it forks,
  measured around each object in the worker) and wall seconds per object in the worker,
* Ray's fixed costs (connecting / starting Ray, the first worker up),
* the machine's load average around the run (the machine is shared: compare within one run),
* agreement of the verdicts with the first run (they must be identical).

    python benchmarks/ray_throughput.py --n 8 --seed 0 --workers 1,2 --executors local,ray --preset ci
    python benchmarks/ray_throughput.py --address HEAD:6379 --workers 32,64 --executors ray --n 200

Results: ``benchmarks/results/ray-throughput-YYYY-MM-DD.md`` (+ ``.json``; a section is appended
when the file exists).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import environment  # noqa: E402  - benchmarks/environment.py
VERDICT_KEYS = ("is_chair", "correct_sittings", "sitting_quality", "functional_pose", "stable_poses")


class _Timed:
    """Wraps an executor: each result line gets the object's CPU seconds, measured in the worker."""

    def __init__(self, inner):
        self.inner = inner

    def map(self, fn, tasks, on_error):
        def timed(task):
            import resource
            import time as _t

            def cpu() -> float:
                a = resource.getrusage(resource.RUSAGE_SELF)
                b = resource.getrusage(resource.RUSAGE_CHILDREN)  # forked decompositions
                return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime

            c0, w0 = cpu(), _t.perf_counter()
            out = fn(task)
            if isinstance(out, dict):
                out["bench_cpu_s"] = round(cpu() - c0, 3)
                out["bench_wall_s"] = round(_t.perf_counter() - w0, 3)
            return out

        return self.inner.map(timed, tasks, on_error)


def run_one(dataset: Path, executor_name: str, workers: int, preset: str, work: Path, address: str | None,
            timeout_s: float) -> dict:
    from chair_imagination import Settings
    from chair_imagination.evaluation import LocalExecutor, evaluate, read_results

    tag = f"{executor_name}-{workers}"
    out, cache = work / f"out-{tag}", work / f"cache-{tag}"
    shutil.rmtree(out, ignore_errors=True)
    shutil.rmtree(cache, ignore_errors=True)
    os.environ["CHAIR_IMAGINATION_CACHE"] = str(cache)
    if executor_name == "local":
        ex = LocalExecutor(workers=workers, timeout_s=timeout_s)
    else:
        from chair_imagination.evaluation.ray import RayExecutor

        ex = RayExecutor(address, workers=workers, timeout_s=timeout_s)
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    metrics = evaluate(dataset, out, Settings.preset(preset), executor=_Timed(ex), save_trial_scores=False)
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()[0]
    rows = {r["file"]: r for r in read_results(out)}
    ok = [r for r in rows.values() if not r.get("error")]
    n = len(rows)
    return {
        "executor": executor_name, "workers": workers, "objects": n, "errors": metrics.get("n_errors", 0),
        "wall_s": round(wall, 2), "objects_per_min": round(60.0 * n / wall, 3),
        "cpu_s_per_object": round(sum(r["bench_cpu_s"] for r in ok) / max(1, len(ok)), 2),
        "worker_wall_s_per_object": round(sum(r["bench_wall_s"] for r in ok) / max(1, len(ok)), 2),
        "ray": getattr(ex, "stats", None) if executor_name == "ray" else None,
        "load_avg_1min": [round(load0, 2), round(load1, 2)],
        "verdicts": {f: {k: r.get(k) for k in VERDICT_KEYS} for f, r in rows.items()},
    }


def write_report(runs: list[dict], args, dataset_info: dict) -> Path:
    day = dt.date.today().isoformat()
    md = HERE / "results" / f"ray-throughput-{day}.md"
    md.parent.mkdir(parents=True, exist_ok=True)
    base = runs[0]
    lines = [f"## ray throughput, {dt.datetime.now().isoformat(timespec='minutes')}", "",
             f"Set: `generate_dataset(n={args.n}, seed={args.seed})` ({dataset_info['kinds']}); preset "
             f"`{args.preset}`; machine: {os.cpu_count()} cores, {platform.platform()}, Python "
             f"{platform.python_version()}; {'Ray at ' + args.address if args.address else 'local Ray per run'}. "
             "Each run: fresh output folder and empty decomposition cache.", "",
             "| executor | workers | objects | errors | wall s | objects/min | CPU s/object | worker wall s/object "
             "| Ray start s (connect / first worker) | load avg before→after | verdicts = first run |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in runs:
        same = all(r["verdicts"].get(f) == v for f, v in base["verdicts"].items())
        st = r["ray"] or {}
        ray_cell = f"{st.get('connect_s', 0):.1f} / {st.get('first_worker_s') or 0:.1f}" if r["ray"] else "-"
        lines.append(f"| {r['executor']} | {r['workers']} | {r['objects']} | {r['errors']} | {r['wall_s']:.0f} | "
                     f"{r['objects_per_min']:.2f} | {r['cpu_s_per_object']:.1f} | {r['worker_wall_s_per_object']:.1f} | "
                     f"{ray_cell} | {r['load_avg_1min'][0]:.1f}→{r['load_avg_1min'][1]:.1f} | "
                     f"{'yes' if same else 'NO'} |")
    lines.append("")
    text = "\n".join(lines) + "\n"
    if md.exists():
        text = md.read_text() + "\n" + text
    else:
        text = "# Ray throughput\n\nProduced by `benchmarks/ray_throughput.py`; see docs/ray.md.\n\n" + text
    md.write_text(text)
    js = md.with_suffix(".json")
    prev = json.loads(js.read_text()) if js.exists() else []
    prev.append({"args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}, "dataset": dataset_info,
                 "environment": environment.record(),
                 "runs": [{k: v for k, v in r.items() if k != "verdicts"} for r in runs]})
    js.write_text(json.dumps(prev, indent=1))
    return md


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=8)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--executors", default="local,ray")
    ap.add_argument("--preset", default="ci")
    ap.add_argument("--address", default=None, help="Ray cluster (default: a local Ray per run)")
    ap.add_argument("--timeout", type=float, default=1800.0)
    ap.add_argument("--work", type=Path, default=None, help="scratch folder (default: a temp dir)")
    args = ap.parse_args(argv)

    from chair_imagination.synthetic import generate_dataset

    work = args.work or Path(tempfile.mkdtemp(prefix="ray-bench-"))
    dataset = work / "set"
    rows = generate_dataset(dataset, args.n, args.seed)
    kinds: dict[str, int] = {}
    for r in rows:
        kinds[r["style"]] = kinds.get(r["style"], 0) + 1
    info = {"n": args.n, "seed": args.seed, "kinds": ", ".join(f"{k} {v}" for k, v in sorted(kinds.items()))}
    runs = []
    # Workers outer, executors inner: the two executors run back to back at each size (the load
    # of a shared machine drifts).
    for w in (int(x) for x in args.workers.split(",")):
        for name in args.executors.split(","):
            r = run_one(dataset, name.strip(), w, args.preset, work, args.address, args.timeout)
            runs.append(r)
            print(json.dumps({k: v for k, v in r.items() if k != "verdicts"}), flush=True)
    md = write_report(runs, args, info)
    print(f"wrote {md}")
    if args.work is None:
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
