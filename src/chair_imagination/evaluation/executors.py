"""Running one task per object in its own process: a crash (even in the physics engine's C
code) or a hang costs only that object.  :class:`LocalExecutor` forks on this machine;
:class:`chair_imagination.evaluation.ray.RayExecutor` has the same ``map`` on a Ray cluster."""

from __future__ import annotations

import time
from multiprocessing.connection import wait
from typing import Callable, Iterable, Iterator

from .._proc import die_with_parent, mp_context, quiet_stdout

__all__ = ["LocalExecutor"]


class LocalExecutor:
    """Runs tasks in forked processes, at most ``workers`` at a time, each with a time limit.

    One process per object: a crash or hang is contained to that object and a fresh process
    takes the next one.  Yields (task, result) in completion order.
    """

    def __init__(self, workers: int = 1, timeout_s: float = 1800.0):
        self.workers = max(1, int(workers))
        self.timeout_s = float(timeout_s)
        self.ctx = mp_context()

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


def _child(fn, task, send) -> None:
    die_with_parent()
    try:
        quiet_stdout()
        send.send(fn(task))
    except BaseException as exc:  # noqa: BLE001
        try:
            send.send({"__error__": f"{type(exc).__name__}: {exc}"})
        except Exception:
            pass
    finally:
        send.close()
