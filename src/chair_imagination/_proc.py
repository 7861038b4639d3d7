"""Process plumbing shared by every stage: isolated children, quiet C libraries, safe files.

Nothing here knows about chairs.  Each rule is written once: how a worker is forked, how it
dies with its parent, how a C library's prints are kept off the terminal, how a file is
replaced without a reader ever seeing half of it, how results become JSON.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing
import os
import sys
from pathlib import Path
from typing import Any, Iterator

import numpy as np

__all__ = ["mp_context", "die_with_parent", "silence_fd", "quiet_stdout", "atomic_write_bytes",
           "atomic_write_text", "to_jsonable", "safe_id"]


def mp_context(prefer_fork: bool = True) -> multiprocessing.context.BaseContext:
    """The multiprocessing context of every worker: fork where the platform has it (a worker
    starts with the parent's imports and objects, in milliseconds), else spawn."""
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if prefer_fork and "fork" in methods else "spawn")


def die_with_parent() -> None:
    """Linux: have the kernel kill this process when its parent dies, however the parent dies
    (no orphaned decomposers or trial workers after a SIGKILL)."""
    try:
        import ctypes
        import signal

        ctypes.CDLL(None).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except Exception:  # pragma: no cover - not Linux: orphans finish their one task and exit
        pass


def quiet_stdout() -> None:
    """Point this process's fd 1 at /dev/null for good: C libraries (pybullet, V-HACD) print
    there, and a worker's prints would end up in the parent's terminal or in Ray's logs."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, 1)
        os.close(devnull)
    except OSError:  # pragma: no cover - no fd 1 to redirect
        pass


@contextlib.contextmanager
def silence_fd(fd: int = 2) -> Iterator[None]:
    """Send file descriptor ``fd`` to /dev/null for the length of the block (a C library's
    banner at import); a no-op where ``fd`` is not a real descriptor (a test runner's capture)."""
    stream = {1: sys.stdout, 2: sys.stderr}.get(fd)
    try:
        if stream is not None:
            stream.flush()
        saved = os.dup(fd)
    except (OSError, ValueError, AttributeError):
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to a temporary file next to ``path``, then rename it over ``path``: a
    reader, or a run killed mid-write, never sees a half-written file."""
    import tempfile

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def to_jsonable(obj: Any, inf: str = "null") -> Any:
    """A JSON-ready copy of ``obj``: numpy scalars and arrays become Python numbers and lists,
    tuples lists.  Non-finite floats become None (``inf="null"``, results: JSON has no NaN) or
    the strings "inf" / "-inf" (``inf="string"``, settings: ±inf is a real threshold there and
    must survive a round trip; NaN is never a setting)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v, inf) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v, inf) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist(), inf)
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        if math.isfinite(v):
            return v
        if inf == "string" and math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return None
    return obj


def safe_id(file: str) -> str:
    """A file-system-safe name for a dataset entry (its renders' and trials' folder names)."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in file)
