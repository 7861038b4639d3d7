"""Evaluate the method on a labelled set: resumable, crash-contained, parallel.

Dataset: a folder with ``labels.csv`` (columns ``file``, ``label`` = chair | non_chair, and
optionally ``category``, ``seat_kind``, ``up_x, up_y, up_z``; ``file`` relative to the folder
or absolute).

Output folder::

    results.jsonl   one line per object: the classify --json object + label, category, up_true
                    (an object that failed has "error"); append-only, flushed line by line
    run.json        settings and versions of the run (a rerun must use the same settings)
    metrics.json    compute_metrics() of all lines
    trials/         per-object trial scores (.npz) for ``calibrate``
    renders/<id>/   per-object renders (``render="failures"``: of every misclassified object;
                    ``"all"``: of every object)
    pr_curve.png, per_category.png, report.html

A rerun into the same folder skips the objects already there and never duplicates a line; a
half-written last line (a killed run) is dropped and redone.  Each object runs in its own forked
process with a time limit, so a crash (even in the physics engine's C code) or a hang costs only
that object.
"""

from __future__ import annotations

import datetime as dt
import json
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any, Callable

from .._proc import atomic_write_text, mp_context, safe_id
from ..io import InputError
from ..settings import DEFAULT_PRESET, Settings
from .dataset import DatasetRow, read_labels
from .executors import LocalExecutor
from .metrics import compute_metrics
from .results import ResultStore, save_trials

__all__ = ["evaluate", "evaluate_one", "RENDER_MODES"]


# ---------------------------------------------------------------------- one object
#: Which objects ``evaluate`` renders: none, the misclassified ones, or all.
RENDER_MODES = ("none", "failures", "all")


def evaluate_one(row: DatasetRow, settings: Settings, trials_dir: str | None = None,
                 render_dir: str | None = None, render: str = "all", upright_dir: str | None = None) -> dict:
    """Classify one labelled object and return its result line (never raises for bad input).

    With ``trials_dir``, the per-trial scores go to ``trials_dir/<id>.npz``; with ``render_dir``,
    the renders of :func:`chair_imagination.render.render_imagination` go to
    ``render_dir/<id>/`` and the line lists them under ``renders``: for every object
    (``render="all"``) or only where the verdict is not the label (``"failures"``); with
    ``upright_dir``, an object called chair is written in its functional pose to
    ``upright_dir/<id>.glb`` (the line's ``upright``).
    """
    from ..pipeline import imagine

    base = _base_row(row)
    t0 = time.perf_counter()
    try:
        keep = trials_dir is not None or render_dir is not None or upright_dir is not None
        im = imagine(row.path, settings, name=row.path, keep=keep)
    except InputError as exc:
        return {**base, "error": str(exc), "error_kind": "input", "timings_s": {"total": time.perf_counter() - t0}}
    except Exception as exc:  # noqa: BLE001 - one object's failure is recorded, the run goes on
        tb = traceback.format_exc(limit=3).strip().splitlines()[-1]
        return {**base, "error": f"{row.path}: internal error: {type(exc).__name__}: {exc}", "error_kind": "internal",
                "error_detail": tb, "timings_s": {"total": time.perf_counter() - t0}}
    renders = upright = None
    if keep:
        if trials_dir is not None:
            save_trials(im, Path(trials_dir) / (safe_id(row.file) + ".npz"))
        wrong = im.verdict.is_chair != (row.label == "chair")
        if render_dir is not None and (render == "all" or (render == "failures" and wrong)):
            renders = _render(im, Path(render_dir) / safe_id(row.file))
        if upright_dir is not None:
            upright = _upright(im, Path(upright_dir) / (safe_id(row.file) + ".glb"))
        verdict = im.verdict
    else:
        verdict = im
    out = verdict.to_dict()
    # The labels' columns keep their names in a result line; the verdict's seat kind moves aside.
    out["verdict_seat_kind"] = out.pop("seat_kind")
    out.update(base)
    out["peak_rss_mib"] = _peak_rss_mib()
    if renders is not None:
        out["renders"] = renders
    if upright is not None:
        out["upright"] = upright
    return out


def _upright(im, path: Path) -> str | dict | None:
    """``upright/<id>.glb`` (relative to the run folder), None for a non-chair, or the error."""
    from ..pipeline import export_upright

    try:
        written = export_upright(im, path)
    except OSError as exc:  # a full disk never costs the verdict
        return {"error": f"{path}: {exc.strerror or exc}"}
    return None if written is None else f"{path.parent.name}/{path.name}"


def _render(im, folder: Path) -> list[str] | dict:
    """The renders of one object, made in a forked process of their own where the platform
    forks: a crash in the renderer's C code (seen once, an abort in a worker that was rendering)
    then costs the pictures, not the verdict."""
    if mp_context().get_start_method() != "fork":  # spawn would have to pickle the imagination
        return _render_here(im, folder)
    ((_, result),) = LocalExecutor(workers=1).map(lambda f: _render_here(im, f), [folder],
                                                   on_error=lambda _, why: {"error": f"render: {why}"})
    return result


def _render_here(im, folder: Path) -> list[str] | dict:
    try:
        from ..render import render_imagination

        # Relative to the output folder (renders/<id>/...), so a run folder can be moved.
        root = folder.parent.parent
        return [str(Path(p).resolve().relative_to(root.resolve())) for p in render_imagination(im, folder)]
    except Exception as exc:  # noqa: BLE001 - a failed render never costs the verdict
        return {"error": f"{type(exc).__name__}: {exc}"}


def _peak_rss_mib() -> float | None:
    """Peak resident memory of this (worker) process so far, MiB."""
    try:
        import resource

        return round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)  # KiB on Linux
    except Exception:  # pragma: no cover - not on every platform
        return None


# ---------------------------------------------------------------------- the run
def evaluate(dataset: str | os.PathLike, out_dir: str | os.PathLike, settings: Settings | None = None, *,
             workers: int = 1, timeout_s: float = 1800.0, executor: Any = None, save_trial_scores: bool = True,
             render: bool | str = False, progress: bool = False, limit: int | None = None,
             notify: Callable[[str], None] | None = None, run_info: dict | None = None,
             export_upright: bool = False) -> dict:
    """Evaluate every object of ``dataset`` into ``out_dir`` (resumable); return the metrics.

    ``notify`` receives the messages a user should read before and after the run (files of
    labels.csv that do not exist, how many objects a resumed folder already holds).  Only one
    run at a time may write into ``out_dir``: a second one raises :class:`InputError`.
    ``render``: one of :data:`RENDER_MODES` (True is "all", False "none").  ``export_upright``:
    every object called chair is also written in its functional pose, ``OUT/upright/<id>.glb``.
    ``metrics.json`` gets a ``run`` entry (dataset, times, preset, seed, workers, versions),
    updated by ``run_info`` (e.g. a benchmark's environment check).
    """

    started = dt.datetime.now(dt.timezone.utc)
    t0 = time.perf_counter()
    from .. import pipeline  # noqa: F401 - loaded before forking, so every worker runs the same code

    s = settings or Settings.preset(DEFAULT_PRESET)
    say = notify or (lambda message: None)
    mode = {True: "all", False: "none"}.get(render, render) if isinstance(render, bool) else str(render)
    if mode not in RENDER_MODES:
        raise InputError(f"render must be one of {', '.join(RENDER_MODES)}, not {render!r}")
    rows = read_labels(dataset)
    if limit is not None:
        rows = rows[:limit]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with _RunLock(out):
        _check_run(out, s)
        store = ResultStore(out / "results.jsonl")
        missing = [r for r in rows if r.file not in store and not os.path.isfile(r.path)]
        if missing:
            names = ", ".join(r.file for r in missing[:5]) + (", ..." if len(missing) > 5 else "")
            say(f"{len(missing)} of {len(rows)} files listed in labels.csv do not exist (recorded as errors): {names}")
            for r in missing:
                store.add({**_base_row(r), "error": f"{r.path}: no such file (listed in labels.csv)",
                           "error_kind": "input"})
        todo = [r for r in rows if r.file not in store]
        n_done = len(rows) - len(todo) - len(missing)
        if n_done and not todo:
            say(f"{n_done}/{len(rows)} already done in {out}: nothing to run (metrics and report rewritten)")
        elif n_done:
            say(f"{n_done}/{len(rows)} already done in {out}: running the other {len(todo)}")
        trials_dir = str(out / "trials") if save_trial_scores else None
        render_dir = str(out / "renders") if mode != "none" else None
        upright_dir = str(out / "upright") if export_upright else None
        # Parallelism is across objects here; each object runs its trials in its own process.
        s_obj = s.replace(workers=1)
        ex = executor or LocalExecutor(workers=workers, timeout_s=timeout_s)

        def run(row: DatasetRow) -> dict:
            return evaluate_one(row, s_obj, trials_dir, render_dir, mode, upright_dir)

        def failed(row: DatasetRow, why: str) -> dict:
            return {**_base_row(row), "error": f"{row.path}: {why}", "error_kind": "crash"}

        bar = _progress(len(rows), len(rows) - len(todo)) if progress else None
        try:
            for row, result in ex.map(run, todo, failed):
                if isinstance(result, dict) and "__error__" in result:
                    result = failed(row, result["__error__"])
                store.add(result)
                if bar:
                    bar.advance(row, result)
        finally:
            if bar:
                bar.close()
        wanted = {r.file for r in rows}
        results = [store.rows[f] for f in (r.file for r in rows) if f in store.rows and f in wanted]
        metrics = compute_metrics(results)
        metrics["settings_preset"] = s.preset_name
        metrics["engine"] = s.engine
        metrics["run"] = _run_meta(dataset, out, s, ex, workers, timeout_s, started, time.perf_counter() - t0,
                                   n_run=len(todo), n_resumed=n_done)
        metrics["run"].update(run_info or {})
        atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=1))
        try:
            from .report import write_report

            write_report(results, metrics, out, s)
        except Exception as exc:  # noqa: BLE001 - plots must never lose the results
            (out / "report_error.txt").write_text(f"{type(exc).__name__}: {exc}\n")
    return metrics


def _run_meta(dataset, out: Path, s: Settings, ex, workers: int, timeout_s: float, started, wall_s: float,
              n_run: int, n_resumed: int) -> dict:
    """What the report and a reader of metrics.json need to know about how the run was made."""

    from ..pipeline import versions

    return {
        "dataset": str(Path(dataset).resolve()), "out": str(out.resolve()),
        "started_utc": started.isoformat(timespec="seconds"),
        "finished_utc": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "wall_s": round(wall_s, 2), "objects_run": n_run, "objects_resumed": n_resumed,
        "preset": s.preset_name, "engine": s.engine, "seed": s.seed,
        "workers": getattr(ex, "workers", workers), "executor": type(ex).__name__, "timeout_s": timeout_s,
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]) if sys.argv and sys.argv[0] else None,
        "versions": versions(s.engine),
    }


def _base_row(row: DatasetRow) -> dict:
    """The keys every result line starts with (the labelled row as given)."""
    return {"file": row.file, "path": row.path, "label": row.label, "category": row.category,
            "seat_kind": row.seat_kind, "up_true": list(row.up_true) if row.up_true else None}


class _RunLock:
    """An exclusive lock on a run folder for the length of one ``evaluate``.

    ``flock`` on ``OUT/.lock``: the kernel drops it when the holder dies, however it dies, so a
    killed run never leaves a stale lock behind.  The file holds the holder's pid, for the
    message.
    """

    def __init__(self, out: Path):
        self.path = out / ".lock"
        self.fh = None

    def __enter__(self) -> "_RunLock":
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock (one run per folder is then the user's to keep)
            return self
        fh = open(self.path, "a+")
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "?"
            fh.close()
            raise InputError(f"{self.path.parent}: another evaluate (pid {holder}) is writing into this folder; "
                             "wait for it to finish or use another --out") from None
        fh.seek(0)
        fh.truncate()
        fh.write(f"{os.getpid()}\n")
        fh.flush()
        self.fh = fh
        return self

    def __exit__(self, *exc) -> None:
        if self.fh is not None:
            import fcntl

            fcntl.flock(self.fh.fileno(), fcntl.LOCK_UN)
            self.fh.close()


def _check_run(out: Path, s: Settings) -> None:
    from ..pipeline import versions

    meta = out / "run.json"
    mine = {"settings": s.replace(workers=1).to_dict(), "versions": versions(s.engine)}
    if meta.exists():
        try:
            theirs = json.loads(meta.read_text())
        except ValueError:
            theirs = None
        if theirs and theirs.get("settings") != mine["settings"]:
            raise InputError(f"{out}: holds results of other settings; evaluate into a new --out folder")
        return
    atomic_write_text(meta, json.dumps(mine, indent=1))


class _progress:
    """A rich progress bar on stderr (silent when stderr is not a terminal)."""

    def __init__(self, total: int, done: int):

        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

        self.console = Console(file=sys.stderr)
        self.p = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                          TimeRemainingColumn(), console=self.console, disable=not sys.stderr.isatty())
        self.p.start()
        self.task = self.p.add_task("evaluating", total=total, completed=done)

    def advance(self, row, result) -> None:
        verdict = "error" if result.get("error") else ("chair" if result.get("is_chair") else "not chair")
        self.p.update(self.task, advance=1, description=f"{Path(row.file).name[:28]:28s} {verdict:9s}")

    def close(self) -> None:
        self.p.stop()
