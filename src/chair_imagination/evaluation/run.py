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

import csv
import json
import multiprocessing
import os
import time
import traceback
from dataclasses import dataclass
from multiprocessing.connection import wait
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Iterator

import numpy as np

from .mesh import InputError
from .metrics import compute_metrics
from .settings import DEFAULT_PRESET, Settings

if TYPE_CHECKING:
    from .pipeline import Imagination

__all__ = ["DatasetRow", "read_labels", "evaluate", "read_results", "ResultStore", "LocalExecutor",
           "evaluate_one", "RENDER_MODES"]


@dataclass(frozen=True)
class DatasetRow:
    """One labelled object: ``file`` as written in labels.csv, ``path`` resolved."""

    file: str
    path: str
    label: str
    category: str = ""
    seat_kind: str = ""
    up_true: tuple | None = None


def read_labels(dataset: str | os.PathLike) -> list[DatasetRow]:
    """Rows of ``DATASET/labels.csv`` (or of a labels CSV given directly)."""
    d = Path(dataset)
    csv_path = d / "labels.csv" if d.is_dir() else d
    if not csv_path.exists():
        raise InputError(f"{dataset}: no labels.csv found")
    base = csv_path.parent
    rows = []
    with csv_path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        missing = {"file", "label"} - set(reader.fieldnames or [])
        if missing:
            raise InputError(f"{csv_path}: missing column(s) {', '.join(sorted(missing))}")
        for i, r in enumerate(reader, start=2):
            label = (r.get("label") or "").strip()
            if label not in ("chair", "non_chair"):
                raise InputError(f"{csv_path}:{i}: label must be chair or non_chair, not {label!r}")
            f = (r.get("file") or "").strip()
            path = f if os.path.isabs(f) else str(base / f)
            up = None
            if all((r.get(k) or "").strip() for k in ("up_x", "up_y", "up_z")):
                try:
                    up = tuple(float(r[k]) for k in ("up_x", "up_y", "up_z"))
                except ValueError:
                    raise InputError(f"{csv_path}:{i}: up_x/up_y/up_z must be numbers") from None
            rows.append(DatasetRow(f, path, label, (r.get("category") or "").strip(),
                                   (r.get("seat_kind") or "").strip(), up))
    files = [r.file for r in rows]
    if len(set(files)) != len(files):
        raise InputError(f"{csv_path}: duplicate file entries")
    return rows


# ---------------------------------------------------------------------- one object
#: Which objects ``evaluate`` renders: none, the misclassified ones, or all.
RENDER_MODES = ("none", "failures", "all")


def evaluate_one(row: DatasetRow, settings: Settings, trials_dir: str | None = None,
                 render_dir: str | None = None, render: str = "all") -> dict:
    """Classify one labelled object and return its result line (never raises for bad input).

    With ``trials_dir``, the per-trial scores go to ``trials_dir/<id>.npz``; with ``render_dir``,
    the renders of :func:`chair_imagination.render.render_imagination` go to
    ``render_dir/<id>/`` and the line lists them under ``renders``: for every object
    (``render="all"``) or only where the verdict is not the label (``"failures"``).
    """
    from .pipeline import imagine

    base = _base_row(row)
    t0 = time.perf_counter()
    try:
        im = imagine(row.path, settings, name=row.path, keep=trials_dir is not None or render_dir is not None)
    except InputError as exc:
        return {**base, "error": str(exc), "error_kind": "input", "timings_s": {"total": time.perf_counter() - t0}}
    except Exception as exc:  # noqa: BLE001 - one object's failure is recorded, the run goes on
        tb = traceback.format_exc(limit=3).strip().splitlines()[-1]
        return {**base, "error": f"{row.path}: internal error: {type(exc).__name__}: {exc}", "error_kind": "internal",
                "error_detail": tb, "timings_s": {"total": time.perf_counter() - t0}}
    renders = None
    if trials_dir is not None or render_dir is not None:
        if trials_dir is not None:
            save_trials(im, Path(trials_dir) / (_safe_id(row.file) + ".npz"))
        wrong = im.verdict.is_chair != (row.label == "chair")
        if render_dir is not None and (render == "all" or (render == "failures" and wrong)):
            renders = _render(im, Path(render_dir) / _safe_id(row.file))
        verdict = im.verdict
    else:
        verdict = im
    out = verdict.to_dict()
    out.update(base)
    out["peak_rss_mib"] = _peak_rss_mib()
    if renders is not None:
        out["renders"] = renders
    return out


def _render(im, folder: Path) -> list[str] | dict:
    try:
        from .render import render_imagination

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


def save_trials(im: "Imagination", path: Path) -> None:
    """Per-trial raw scores of every evaluated pose (for re-scoring under other thresholds)."""
    pose_idx, q, axes, counts, thigh_z, depth = [], [], [], [], [], []
    for o in im.outcomes:
        for t in o.trials:
            pose_idx.append(o.index)
            q.append(t.joint_positions)
            axes.append(t.scored_axes)
            counts.append(t.contact_counts)
            thigh_z.append(t.thigh_contact_z_m)
            depth.append(t.thigh_seat_depth_m)
    status = np.array([o.status for o in im.outcomes])
    tops = np.array([o.top_height_m for o in im.outcomes])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, pose_index=np.array(pose_idx, int), joint_positions=np.array(q).reshape(-1, 18),
                        scored_axes=np.array(axes).reshape(-1, 4, 3), contact_counts=np.array(counts).reshape(-1, 6),
                        thigh_z=np.array(thigh_z).reshape(-1, 2), thigh_seat_depth=np.array(depth).reshape(-1, 2),
                        pose_status=status, top_height_m=tops,
                        n_poses=len(im.outcomes))
    os.replace(tmp, path)


def _safe_id(file: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in file)


# ---------------------------------------------------------------------- results on disk
class ResultStore:
    """Append-only ``results.jsonl`` that survives being killed at any moment."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.rows: dict[str, dict] = {}
        self._recover()

    def _recover(self) -> None:
        if not self.path.exists():
            return
        raw = self.path.read_bytes()
        good, dirty = [], False
        for line in raw.split(b"\n"):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                key = row["file"]
            except (ValueError, KeyError, TypeError):
                dirty = True  # a half-written line from a killed run: redo that object
                continue
            if key in self.rows:
                dirty = True
                continue
            self.rows[key] = row
            good.append(line)
        if dirty or (raw and not raw.endswith(b"\n")):
            tmp = self.path.with_suffix(".jsonl.tmp")
            tmp.write_bytes(b"".join(l + b"\n" for l in good))
            os.replace(tmp, self.path)

    def __contains__(self, file: str) -> bool:
        return file in self.rows

    def add(self, row: dict) -> None:
        if row["file"] in self.rows:
            return
        line = json.dumps(row, allow_nan=False, default=_json_default)
        with self.path.open("a") as fh:
            fh.write(line + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self.rows[row["file"]] = json.loads(line)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)


def read_results(out_dir: str | os.PathLike) -> list[dict]:
    return list(ResultStore(Path(out_dir) / "results.jsonl").rows.values())


# ---------------------------------------------------------------------- executors
class LocalExecutor:
    """Runs tasks in forked processes, at most ``workers`` at a time, each with a time limit.

    One process per object: a crash or hang is contained to that object and a fresh process
    takes the next one.  Yields (task, result) in completion order.
    """

    def __init__(self, workers: int = 1, timeout_s: float = 1800.0):
        self.workers = max(1, int(workers))
        self.timeout_s = float(timeout_s)
        self.ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods()
                                               else "spawn")

    def map(self, fn: Callable, tasks: Iterable, on_error: Callable) -> Iterator:
        pending = list(tasks)[::-1]
        running: dict = {}  # reader connection -> (task, process, started)
        while pending or running:
            while pending and len(running) < self.workers:
                task = pending.pop()
                recv, send = self.ctx.Pipe(duplex=False)
                # Not a daemon: the object's own stages may fork (isolated decomposition, trials).
                proc = self.ctx.Process(target=_child, args=(fn, task, send), daemon=False)
                proc.start()
                send.close()
                running[recv] = (task, proc, time.monotonic())
            ready = wait(list(running) + [p.sentinel for _, p, _ in running.values()], timeout=1.0)
            now = time.monotonic()
            for conn in list(running):
                task, proc, started = running[conn]
                result = None
                if conn in ready or proc.sentinel in ready:
                    try:
                        if conn.poll():
                            result = conn.recv()
                    except (EOFError, OSError):
                        result = None
                    if result is None:
                        proc.join(5)
                        code = proc.exitcode
                        result = on_error(task, _death(code))
                elif now - started > self.timeout_s:
                    proc.kill()
                    result = on_error(task, f"timed out after {self.timeout_s:.0f} s")
                else:
                    continue
                conn.close()
                proc.join(5)
                if proc.is_alive():
                    proc.kill()
                del running[conn]
                yield task, result


def _death(code: int | None) -> str:
    """'worker died of SIGSEGV (exit code -11)' and the like."""
    if not code:
        return "worker exited without a result"
    if code < 0:
        import signal

        try:
            return f"worker died of {signal.Signals(-code).name} (exit code {code})"
        except ValueError:
            pass
    return f"worker died (exit code {code})"


def _die_with_parent() -> None:
    """Linux: have the kernel kill this worker if the evaluating process dies (e.g. SIGKILL)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL(None).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except Exception:  # not Linux: orphans finish their one object and exit
        pass


def _child(fn, task, send) -> None:
    _die_with_parent()
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)  # C libraries print: keep the parent's terminal clean
        send.send(fn(task))
    except BaseException as exc:  # noqa: BLE001
        try:
            send.send({"__error__": f"{type(exc).__name__}: {exc}"})
        except Exception:
            pass
    finally:
        send.close()


# ---------------------------------------------------------------------- the run
def evaluate(dataset: str | os.PathLike, out_dir: str | os.PathLike, settings: Settings | None = None, *,
             workers: int = 1, timeout_s: float = 1800.0, executor: Any = None, save_trial_scores: bool = True,
             render: bool | str = False, progress: bool = False, limit: int | None = None,
             notify: Callable[[str], None] | None = None, run_info: dict | None = None) -> dict:
    """Evaluate every object of ``dataset`` into ``out_dir`` (resumable); return the metrics.

    ``notify`` receives the messages a user should read before and after the run (files of
    labels.csv that do not exist, how many objects a resumed folder already holds).  Only one
    run at a time may write into ``out_dir``: a second one raises :class:`InputError`.
    ``render``: one of :data:`RENDER_MODES` (True is "all", False "none").
    ``metrics.json`` gets a ``run`` entry (dataset, times, preset, seed, workers, versions),
    updated by ``run_info`` (e.g. a benchmark's environment check).
    """
    import datetime as dt

    started = dt.datetime.now(dt.timezone.utc)
    t0 = time.perf_counter()
    from . import pipeline  # noqa: F401 - loaded before forking, so every worker runs the same code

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
        # Parallelism is across objects here; each object runs its trials in its own process.
        s_obj = s.replace(workers=1)
        ex = executor or LocalExecutor(workers=workers, timeout_s=timeout_s)

        def run(row: DatasetRow) -> dict:
            return evaluate_one(row, s_obj, trials_dir, render_dir, mode)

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
        _atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=1))
        try:
            from .report import write_report

            write_report(results, metrics, out)
        except Exception as exc:  # noqa: BLE001 - plots must never lose the results
            (out / "report_error.txt").write_text(f"{type(exc).__name__}: {exc}\n")
    return metrics


def _run_meta(dataset, out: Path, s: Settings, ex, workers: int, timeout_s: float, started, wall_s: float,
              n_run: int, n_resumed: int) -> dict:
    """What the report and a reader of metrics.json need to know about how the run was made."""
    import datetime as dt
    import sys

    from .pipeline import versions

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


def _atomic_write_text(path: Path, text: str) -> None:
    """Write then rename: a reader (or a killed run) never sees half a file."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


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
    from .pipeline import versions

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
    _atomic_write_text(meta, json.dumps(mine, indent=1))


class _progress:
    """A rich progress bar on stderr (silent when stderr is not a terminal)."""

    def __init__(self, total: int, done: int):
        import sys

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
