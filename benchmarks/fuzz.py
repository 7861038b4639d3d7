"""Fuzz benchmark: >= 1,000 corrupted copies of the dev meshes through the command line, and the
memory ceiling of ``classify`` on dense meshes.

    PYTHONPATH=src python benchmarks/fuzz.py --dataset ../shared/data/dev --n 1000 [--memory]

Corruptions, and what counts as a correct outcome, are ``benchmarks/fuzzcases.py`` (shared with
``tests/test_fuzz.py``).  Every case goes as follows, one process at a time:

1. **load**: a child process runs ``load_mesh`` on the file (exit 2 on ``InputError``);
2. if it does not load (or anything else happens): the command line ``classify FILE --json
   --preset ci`` must exit 2 with one line naming the file;
3. if it loads: a seeded sample (``--full-fraction``) and every million-face copy run the whole
   command line (exit 0 or 2); the others run ``load_mesh`` + ``prepare`` (ci preset: the
   simplification, unit checks and convex decomposition) in a child, exit 0 or 2.

Children are forked from this process after it has imported the package (a "zygote"), which
saves the ~2.5 s of imports per run that would otherwise make 1,000 cases take an hour; the
command line itself is ``chair_imagination.cli.app`` with the same arguments, in a fresh
process group, with its own stdout/stderr files, a time limit (killed beyond it), wall time and
peak RSS from ``os.wait4``.  A forked child starts with this process's resident pages, so its
peak RSS is at least the zygote's (reported).  ``--fresh`` runs ``python -m chair_imagination.cli``
instead (exact, slow).  The memory section always uses fresh processes.

Results: ``benchmarks/results/fuzz-YYYY-MM-DD.{md,json}``.
"""

from __future__ import annotations

import argparse
import collections
import csv
import datetime as dt
import json
import os
import resource
import signal
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import environment  # noqa: E402  - benchmarks/environment.py
import fuzzcases as fc  # noqa: E402

ARGS = ("--json", "--preset", "ci")


# ---------------------------------------------------------------------- forked runs
def forked(fn, folder: Path, timeout: float) -> fc.Outcome:
    """Run ``fn()`` (returns an exit code, or raises SystemExit) in a forked child."""
    out_p, err_p = folder / "stdout", folder / "stderr"
    sys.stdout.flush()
    sys.stderr.flush()
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # the child: never returns
        code = 1
        try:
            os.setpgid(0, 0)
            for fd, p in ((1, out_p), (2, err_p)):
                h = os.open(p, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                os.dup2(h, fd)
                os.close(h)
            code = fn()
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except BaseException:  # noqa: BLE001 - reported as a traceback, exit 1, like Python
            traceback.print_exc()
            code = 1
        finally:
            try:
                sys.stdout.flush()
                sys.stderr.flush()
            finally:
                os._exit(code)
    killed = False
    while True:
        wpid, status, usage = os.wait4(pid, os.WNOHANG)
        if wpid:
            break
        if time.perf_counter() - t0 > timeout:
            killed = True
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            _, status, usage = os.wait4(pid, 0)
            break
        time.sleep(0.01)
    seconds = time.perf_counter() - t0
    code = None if killed else os.waitstatus_to_exitcode(status)
    return fc.Outcome(code, out_p.read_text(errors="replace"), err_p.read_text(errors="replace"), seconds,
                      usage.ru_maxrss / 1024)


def _load_only(path: Path):
    from chair_imagination.io import InputError, load_mesh

    try:
        load_mesh(path)
    except InputError as exc:
        sys.stderr.write(f"{exc}\n")
        return 2
    return 0


def _load_and_prepare(path: Path):
    from chair_imagination.io import InputError, load_mesh
    from chair_imagination.preprocess import prepare
    from chair_imagination.settings import Settings

    try:
        prepare(load_mesh(path), Settings.preset("ci").preprocess, name=str(path))
    except InputError as exc:
        sys.stderr.write(f"chair-imagination: {exc}\n")
        return 2
    return 0


def _cli(path: Path):
    from chair_imagination import cli

    cli.app(args=["classify", str(path), *ARGS], prog_name="chair-imagination")
    return 0


def run_case(case: fc.FuzzCase, folder: Path, full: bool, timeout: float, fresh: bool) -> dict:
    path = folder / f"{case.id}{case.suffix}"
    path.write_bytes(case.data)
    size = len(case.data)
    try:
        load = forked(lambda: _load_only(path), folder, timeout)
        loads = load.code == 0
        if not loads or full or case.kind == "million_faces":
            route = "cli"
            out = fc.run_classify(path, *ARGS, timeout=timeout) if fresh else forked(lambda: _cli(path), folder, timeout)
        else:
            route = "prepare"
            out = forked(lambda: _load_and_prepare(path), folder, timeout)
        bad = fc.problems(out, path, timeout, verdict=route == "cli")
        if not loads and out.code != 2:
            bad.append(f"load_mesh rejected it (exit {load.code}), the command line exited {out.code}")
    finally:
        path.unlink(missing_ok=True)
    last = out.stderr.strip().splitlines()[-1:] or [""]
    return dict(id=case.id, kind=case.kind, source=case.source.name, format=case.suffix[1:], bytes=size,
                detail=case.detail, loads=loads, load_s=round(load.seconds, 3), route=route, code=out.code,
                seconds=round(out.seconds, 3), peak_rss_mb=round(out.peak_rss_mb, 1), problems=bad,
                message=last[0].replace(str(path), "FILE")[:300])


# ---------------------------------------------------------------------- memory
def memory_runs(dataset: Path, folder: Path) -> list[dict]:
    """Peak RSS of fresh ``classify`` runs on a dev chair subdivided to 2M, ~4.99M and 5.1M faces."""
    import trimesh

    from chair_imagination.io import MAX_FACES

    rows = list(csv.DictReader((dataset / "labels.csv").open()))
    src = next(dataset / r["file"] for r in rows if r["label"] == "chair" and r["file"].endswith(".ply"))
    v, f = fc.load_arrays(src.read_bytes(), ".ply")
    results = []
    for n_faces, preset in ((2_000_000, "ci"), (2_000_000, "fast"), (MAX_FACES - 10_000, "ci"), (MAX_FACES + 100_000, "ci")):
        v2, f2 = fc.subdivide_to(v, f, n_faces)
        path = folder / f"dense_{len(f2)}.ply"
        trimesh.Trimesh(v2, f2, process=False).export(path)
        del v2, f2
        out = fc.run_classify(path, "--json", "--preset", preset, timeout=900)
        info = {}
        if out.code == 0:
            obj = json.loads(out.stdout).get("object", {})
            info = {k: obj.get(k) for k in ("n_faces_input", "n_faces_used", "simplified", "n_parts")}
        results.append(dict(source=src.name, faces=n_faces if out.code != 0 else info.get("n_faces_input"),
                            file_mb=round(path.stat().st_size / 2**20, 1), preset=preset, code=out.code,
                            seconds=round(out.seconds, 1), peak_rss_mb=round(out.peak_rss_mb), object=info,
                            message=out.stderr.strip().replace(str(path), "FILE")[-300:],
                            problems=fc.problems(out, path, 900)))
        print(results[-1], flush=True)
        path.unlink()
    return results


# ---------------------------------------------------------------------- report
def table(results: list[dict]) -> str:
    by = collections.defaultdict(list)
    for r in results:
        by[r["kind"]].append(r)
    lines = ["| kind | cases | formats | load fails | via CLI | via load+prepare | exit 0 | exit 2 | other | "
             "max s | max peak RSS MB |", "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for kind in fc.KINDS + ("all",):
        rs = results if kind == "all" else by.get(kind, [])
        if not rs:
            continue
        fmts = collections.Counter(r["format"] for r in rs)
        lines.append(
            f"| {kind} | {len(rs)} | {', '.join(f'{k} {v}' for k, v in sorted(fmts.items()))} | "
            f"{sum(not r['loads'] for r in rs)} | {sum(r['route'] == 'cli' for r in rs)} | "
            f"{sum(r['route'] == 'prepare' for r in rs)} | {sum(r['code'] == 0 for r in rs)} | "
            f"{sum(r['code'] == 2 for r in rs)} | {sum(r['code'] not in (0, 2) for r in rs)} | "
            f"{max(r['seconds'] for r in rs):.1f} | {max(r['peak_rss_mb'] for r in rs):.0f} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--dataset", type=Path, default=HERE.parent.parent / "shared" / "data" / "dev")
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--n-million", type=int, default=8)
    ap.add_argument("--full-fraction", type=float, default=0.1,
                    help="share of loadable cases (other than million-face copies) run through the whole CLI")
    ap.add_argument("--seed", type=int, default=20261217)
    ap.add_argument("--timeout", type=float, default=fc.TIME_LIMIT_S)
    ap.add_argument("--fresh", action="store_true", help="a fresh python -m process per CLI run (slow)")
    ap.add_argument("--memory", action="store_true", help="also measure peak RSS on 2M / ~5M-face meshes")
    ap.add_argument("--out", type=Path, default=HERE / "results" / f"fuzz-{dt.date.today().isoformat()}")
    a = ap.parse_args()

    import chair_imagination.cli  # noqa: F401 - the zygote: children start with it imported
    import chair_imagination.pipeline  # noqa: F401
    import chair_imagination.preprocess  # noqa: F401 - also in the zygote

    work = Path(tempfile.mkdtemp(prefix="fuzz-"))
    os.environ["CHAIR_IMAGINATION_CACHE"] = str(work / "cache")  # never the user's cache
    zygote_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    sources = sorted((a.dataset / "meshes").iterdir())
    rng = np.random.default_rng(a.seed + 1)
    t_start = time.perf_counter()
    results = []
    for i, (kind, src, seed) in enumerate(fc.plan(sources, a.n, a.seed, a.n_million)):
        case = fc.make_case(kind, src, seed, case_id=f"{i:04d}-{kind}")
        full = bool(rng.random() < a.full_fraction)
        r = run_case(case, work, full, a.timeout, a.fresh)
        results.append(r)
        if r["problems"] or i % 50 == 0:
            print(f"[{i}/{a.n} {time.perf_counter() - t_start:.0f}s] {r['id']} {r['source']} {r['route']} "
                  f"exit {r['code']} {r['seconds']:.1f}s {r['peak_rss_mb']:.0f}MB {r['problems']} {r['message'][:120]}",
                  flush=True)
    fuzz_s = time.perf_counter() - t_start
    mem = memory_runs(a.dataset, work) if a.memory else []

    bad = [r for r in results if r["problems"]]
    a.out.parent.mkdir(parents=True, exist_ok=True)
    meta = dict(date=dt.date.today().isoformat(), n=len(results), seed=a.seed, n_million=a.n_million,
                full_fraction=a.full_fraction, timeout_s=a.timeout, fresh=a.fresh, zygote_rss_mb=round(zygote_mb),
                fuzz_wall_s=round(fuzz_s), dataset=str(a.dataset), n_sources=len(sources),
                machine=f"{os.cpu_count()} cores, "
                        f"{os.sysconf('SC_PAGE_SIZE') * os.sysconf('SC_PHYS_PAGES') / 2**30:.0f} GiB")
    meta["environment"] = environment.record()
    a.out.with_suffix(".json").write_text(json.dumps(dict(meta=meta, cases=results, memory=mem), indent=1))
    md = [f"# Fuzz benchmark {meta['date']}", "",
          f"{len(results)} cases (seed {a.seed}) from the {len(sources)} dev meshes, {meta['machine']}, "
          f"{fuzz_s / 60:.0f} min of fuzzing, one process at a time; time limit {a.timeout:.0f} s per run. "
          f"Command line: `classify FILE --json --preset ci`, "
          + ("a fresh `python -m chair_imagination.cli` per run." if a.fresh else
             f"forked from a process with the package imported (zygote peak RSS {zygote_mb:.0f} MB, "
             f"which every forked child's figure includes)."),
          "", "Every case is loaded first (`load_mesh` in a child). Cases that do not load went through the "
          "command line (must exit 2, one line naming the file). Of those that load, every million-face copy and "
          f"a seeded {a.full_fraction:.0%} sample went through the whole command line (exit 0 or 2); the rest "
          "through `load_mesh` + `prepare` (ci preset) in a child (exit 0, or 2 on InputError).", "",
          table(results), "", f"Cases with a problem (traceback, exit other than 0/2, more than one stderr line, "
          f"no file name, over the time limit): **{len(bad)}**.", ""]
    for r in bad[:30]:
        md.append(f"* {r['id']} ({r['source']}, {r['detail']}): {'; '.join(r['problems'])}: `{r['message'][:200]}`")
    msgs = collections.Counter(r["message"].split(": ", 2)[-1][:70] for r in results if r["code"] == 2)
    md += ["", "Most common exit-2 messages (file name cut):", ""]
    md += [f"* {n} × `{m}`" for m, n in msgs.most_common(12)]
    if mem:
        md += ["", "## Memory ceiling", "",
               "Fresh `python -m chair_imagination.cli classify FILE --json --preset P` on a dev chair "
               f"({mem[0]['source']}) subdivided to the face count (binary PLY); peak RSS from `os.wait4` "
               "(the process and its waited-for children).", "",
               "| faces | file MB | preset | exit | s | peak RSS MB | faces used | note |",
               "|---:|---:|---|---:|---:|---:|---:|---|"]
        for m in mem:
            md.append(f"| {m['faces']:,} | {m['file_mb']} | {m['preset']} | {m['code']} | {m['seconds']} | "
                      f"{m['peak_rss_mb']} | {m['object'].get('n_faces_used', '')} | {m['message'][:160]} |")
    a.out.with_suffix(".md").write_text("\n".join(md) + "\n")
    print("\n".join(md))


if __name__ == "__main__":
    main()
