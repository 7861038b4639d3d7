"""Evaluate on a Ray cluster: the :class:`~chair_imagination.evaluation.LocalExecutor` protocol on Ray.

``RayExecutor(address, workers, timeout_s).map(fn, tasks, on_error)`` yields ``(task, result)``
in completion order, exactly once per task, like the local executor, so
:func:`chair_imagination.evaluation.evaluate` (which appends each result to ``results.jsonl`` the
moment it arrives) runs unchanged on one machine or on many::

    from chair_imagination.evaluation import evaluate
    from chair_imagination.evaluation.ray import RayExecutor

    evaluate("data/modelnet40", "/shared/out", Settings.preset("fast"),
             executor=RayExecutor("10.0.0.1:6379", timeout_s=1800))

Design
------
* **A pool of actors that live for the run.**  ``workers`` actors (one CPU each) are started
  and each evaluates one object at a time, in its own process, for many objects in a row: the
  imports (trimesh, scipy, pybullet, the decomposers) are paid once per worker, the physics
  worlds are kept between objects (``reuse_physics``: a
  :class:`~chair_imagination.physics.WorldPool`, for either engine; every stage starts with
  ``World.reset``, which the project already relies on for bitwise-reproducible trials in a
  reused world), and the
  decomposition cache is the folder named by ``CHAIR_IMAGINATION_CACHE`` (forwarded from the
  driver, or ``cache_dir``) or ``Settings.preprocess.cache_dir``; on a cluster make it a shared
  path.  Each actor is recycled after ``max_tasks_per_worker`` objects (bounded memory growth).
* **One object in flight per actor**, so the per-object clock starts when the object starts
  (not while it queues) and a hung object can be killed without losing queued ones.
* **Containment.**  A Python exception in ``fn`` leaves the actor alive and becomes
  ``on_error(task, "ExcType: message")``.  A worker process that dies (SIGSEGV in C code, the OOM
  killer, a lost node) becomes ``on_error(task, "worker died (...)")`` (after ``retries`` fresh
  attempts, default none), and an object past ``timeout_s`` has its actor killed and becomes
  ``on_error(task, "timed out after N s")``; either way a fresh actor takes the next object and
  the run goes on.
* **Exactly once.**  Every task is yielded once (a result that arrives for a task already
  reported, e.g. from an actor that was just killed, is dropped), so the caller's
  ``ResultStore`` never sees a duplicate; killing the driver kills its actors (they are owned by
  the driver's job) and a rerun resumes from ``results.jsonl``.
* **Determinism.**  Each object's verdict is a pure function of its file and settings; the
  executor only decides where and when it runs (``tests/test_ray.py`` checks the verdicts equal
  the local executor's).

With ``address=None`` a private local Ray is started with ``workers`` CPUs (and shut down at
the end of ``map``); an already initialised Ray (``ray.init`` by the caller) is used as it is.
``address`` is anything ``ray.init`` takes: ``HOST:PORT`` of a cluster's head (run the driver on
a cluster node), ``"auto"``, or ``ray://HOST:10001`` (Ray Client, driver off the cluster).
See docs/ray.md.
"""

from __future__ import annotations

import os
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Iterator

from .._proc import quiet_stdout

__all__ = ["RayExecutor"]

#: Environment variables forwarded from the driver to every worker (when set on the driver).
FORWARDED_ENV = ("CHAIR_IMAGINATION_CACHE",)


def _import_ray():
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - exercised only without the extra
        raise ImportError("the Ray executor needs the ray extra: python -m pip install -e '.[ray]'") from exc
    return ray


# ---------------------------------------------------------------------- the worker (actor)
class _Worker:
    """Lives for many objects: evaluates ``fn(task)`` in this (Ray worker) process."""

    def __init__(self, fn: Callable, env: dict, reuse_physics: bool):
        os.environ.update(env)
        quiet_stdout()  # C libraries print to fd 1 (pybullet, V-HACD); Ray would ship it to logs
        self._fn = fn
        from ..physics import WorldPool

        self._pool = WorldPool().activate() if reuse_physics else None
        import chair_imagination.pipeline  # noqa: F401  - warm the imports before the first clock starts

    def ready(self) -> dict:
        import socket

        return {"pid": os.getpid(), "host": socket.gethostname()}

    def run(self, task) -> Any:
        if self._pool is not None:
            self._pool.reclaim()
        _reset_peak_rss()
        return self._fn(task)

    def close(self) -> bool:
        """Disconnect the pooled worlds (and delete their files) before the actor is retired."""
        if self._pool is not None:
            self._pool.drain()
        return True


def _reset_peak_rss() -> None:
    """Linux >= 4.0: restart the peak-RSS counter, so ``peak_rss_mib`` is per object here too."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
    except OSError:  # not Linux, or not allowed: the value is then the worker's peak so far
        pass


# ---------------------------------------------------------------------- the driver side
@dataclass(eq=False)  # identity: slots are compared with `in` and index()
class _Slot:
    actor: Any
    state: str = "starting"  # starting | idle | busy | dead
    ready_ref: Any = None
    task_ref: Any = None
    task_index: int = -1
    started: float = 0.0
    created: float = field(default_factory=time.monotonic)
    done: int = 0


class RayExecutor:
    """Runs one task per object on a Ray cluster through a pool of long-lived actors.

    Parameters
    ----------
    address : str, optional
        Ray cluster to join (``HOST:PORT``, ``"auto"``, ``ray://HOST:10001``).  ``None`` starts a
        private local Ray with ``workers`` CPUs (unless Ray is already initialised here).
    workers : int, optional
        Actors (objects evaluated at once).  Default: the cluster's CPUs (at least 1), or
        ``os.cpu_count()`` for a local Ray.  Never more than the number of tasks.
    timeout_s : float
        Per-object time limit, from the moment the object starts on its worker.
    retries : int
        Fresh attempts of an object whose worker *died* (e.g. a preempted node) before it is
        reported; timeouts and Python errors are never retried.  Default 0 (like LocalExecutor).
    max_tasks_per_worker : int
        Objects an actor evaluates before it is replaced by a fresh one (0: never).
    reuse_physics : bool
        Keep physics worlds between objects in a worker (see :class:`~chair_imagination.physics.WorldPool`).
    cache_dir : str, optional
        Decomposition cache for the workers (sets ``CHAIR_IMAGINATION_CACHE`` on them).
        Default: the driver's ``CHAIR_IMAGINATION_CACHE`` if set.  ``Settings.preprocess.cache_dir``
        takes precedence over both.
    cpus_per_worker : float
        Ray CPUs reserved by each actor.
    startup_timeout_s : float
        Give up (RuntimeError) when no worker at all could be started for this long.
    init_kwargs : dict, optional
        Extra keyword arguments for ``ray.init`` (e.g. ``runtime_env``, ``namespace``).
    log_to_driver : bool
        Stream the workers' stderr to the driver's terminal (off: it stays in Ray's log files,
        and the command's own standard output stays clean).
    poll_s : float
        Longest wait between checks of the time limits.
    """

    def __init__(self, address: str | None = None, workers: int | None = None, timeout_s: float = 1800.0, *,
                 retries: int = 0, max_tasks_per_worker: int = 100, reuse_physics: bool = True,
                 cache_dir: str | os.PathLike | None = None, cpus_per_worker: float = 1.0,
                 startup_timeout_s: float = 600.0, init_kwargs: dict | None = None, log_to_driver: bool = False,
                 poll_s: float = 1.0):
        import importlib.util

        if importlib.util.find_spec("ray") is None:  # fail at construction, not mid-run
            raise ImportError("the Ray executor needs the ray extra: python -m pip install -e '.[ray]'")
        if workers is not None and int(workers) < 1:
            raise ValueError("workers must be at least 1")
        if timeout_s <= 0:
            raise ValueError("timeout_s must be positive")
        self.address = address
        self.workers = None if workers is None else int(workers)
        self.timeout_s = float(timeout_s)
        self.retries = max(0, int(retries))
        self.max_tasks_per_worker = max(0, int(max_tasks_per_worker))
        self.reuse_physics = bool(reuse_physics)
        self.cache_dir = None if cache_dir is None else str(cache_dir)
        self.cpus_per_worker = float(cpus_per_worker)
        self.startup_timeout_s = float(startup_timeout_s)
        self.init_kwargs = dict(init_kwargs or {})
        self.log_to_driver = bool(log_to_driver)
        self.poll_s = float(poll_s)
        #: After a ``map``: counts of what happened (for logs and the benchmark).
        self.stats: dict = {}

    # ------------------------------------------------------------------ connection
    def _connect(self, n_tasks: int) -> tuple[Any, bool, int]:
        """(ray module, whether this call started Ray, number of workers to use)."""
        ray = _import_ray()
        started = False
        if not ray.is_initialized():
            kw = {"log_to_driver": self.log_to_driver, "configure_logging": True, "logging_level": "warning",
                  **self.init_kwargs}
            if self.address is None:
                cpus = self.workers or os.cpu_count() or 1
                kw.setdefault("num_cpus", max(1, int(round(cpus * self.cpus_per_worker))))
                kw.setdefault("include_dashboard", False)
                # "local": a new private instance, never a cluster found via RAY_ADDRESS or /tmp/ray.
                ray.init(address="local", **kw)
            else:
                ray.init(address=self.address, **kw)
            started = True
        if self.workers is not None:
            n = self.workers
        else:
            cpus = float(ray.cluster_resources().get("CPU", 1.0))
            n = max(1, int(cpus // self.cpus_per_worker))
        return ray, started, max(1, min(n, n_tasks))

    def _env(self) -> dict:
        env = {k: os.environ[k] for k in FORWARDED_ENV if os.environ.get(k)}
        if self.cache_dir is not None:
            env["CHAIR_IMAGINATION_CACHE"] = self.cache_dir
        return env

    # ------------------------------------------------------------------ the protocol
    def map(self, fn: Callable, tasks: Iterable, on_error: Callable) -> Iterator:
        """Yield ``(task, result)`` for every task, in completion order, each exactly once."""
        tasks = list(tasks)
        if not tasks:
            return
        t_start = time.monotonic()
        ray, started_ray, n_workers = self._connect(len(tasks))
        run = _Run(self, ray, fn, tasks, on_error, n_workers, t_start)
        self.stats = run.stats
        try:
            for _ in range(n_workers):
                run.slots.append(run.start_slot())
            while run.pending or any(s.state == "busy" for s in run.slots):
                run.hand_out()
                out = [run.collect(ref) for ref in run.wait()]
                out += run.enforce_time_limits()
                run.check_startup()
                for pair in out:
                    if pair is not None:
                        yield pair
        finally:
            run.retire(run.slots)
            if started_ray:
                try:
                    ray.shutdown()
                except Exception:  # noqa: BLE001
                    pass


class _Run:
    """The driver's state during one :meth:`RayExecutor.map`: the actors' slots, the tasks
    pending, what each object reference stands for, and the counters of ``stats``."""

    def __init__(self, ex: RayExecutor, ray, fn: Callable, tasks: list, on_error: Callable, n_workers: int,
                 t_start: float):
        from ray import exceptions as rex

        self.ex, self.ray, self.rex = ex, ray, rex
        self.tasks, self.on_error, self.n_workers, self.t_start = tasks, on_error, n_workers, t_start
        self.stats = {"workers": n_workers, "done": 0, "errors": 0, "timeouts": 0, "worker_deaths": 0,
                      "retried": 0, "actors_started": 0, "recycled": 0,
                      "connect_s": round(time.monotonic() - t_start, 3), "first_worker_s": None}
        self.actor_cls = ray.remote(_Worker).options(num_cpus=ex.cpus_per_worker, max_restarts=0,
                                                     max_task_retries=0, max_concurrency=1)
        self.fn_ref = ray.put(fn)
        self.env = ex._env()
        self.pending: deque[int] = deque(range(len(tasks)))
        self.attempts = [0] * len(tasks)
        self.reported = [False] * len(tasks)
        self.slots: list[_Slot] = []
        self.by_ref: dict = {}  # ObjectRef -> slot (the ready or task ref it is waiting on)
        self.startup_failures = 0
        self.last_error = ""
        self.last_alive = time.monotonic()

    # -- actors
    def start_slot(self) -> _Slot:
        actor = self.actor_cls.remote(self.fn_ref, self.env, self.ex.reuse_physics)
        slot = _Slot(actor=actor)
        slot.ready_ref = actor.ready.remote()
        self.by_ref[slot.ready_ref] = slot
        self.stats["actors_started"] += 1
        return slot

    def retire(self, slots: list[_Slot]) -> None:
        """Kill these actors; idle ones first get a few seconds to clean up after themselves."""
        closing = []
        for slot in slots:
            for ref in (slot.ready_ref, slot.task_ref):
                if ref is not None:
                    self.by_ref.pop(ref, None)
            slot.ready_ref = slot.task_ref = None
            if slot.state == "idle":
                try:
                    closing.append(slot.actor.close.remote())
                except Exception:  # noqa: BLE001
                    pass
        if closing:
            try:
                self.ray.wait(closing, num_returns=len(closing), timeout=10)
            except Exception:  # noqa: BLE001
                pass
        for slot in slots:
            slot.state = "dead"
            try:
                self.ray.kill(slot.actor, no_restart=True)
            except Exception:  # noqa: BLE001 - already dead
                pass

    def replace(self, slot: _Slot) -> None:
        k = self.slots.index(slot)
        self.retire([slot])
        self.slots[k] = self.start_slot()

    def report(self, i: int, result) -> tuple | None:
        if self.reported[i]:  # never twice: the caller appends every pair it gets
            return None
        self.reported[i] = True
        return self.tasks[i], result

    # -- one turn of the loop
    def hand_out(self) -> None:
        """Give every idle actor the next pending task."""
        for slot in self.slots:
            if slot.state == "idle" and self.pending:
                i = self.pending.popleft()
                self.attempts[i] += 1
                slot.task_index, slot.started, slot.state = i, time.monotonic(), "busy"
                slot.task_ref = slot.actor.run.remote(self.tasks[i])
                self.by_ref[slot.task_ref] = slot

    def wait(self) -> list:
        """The references that are done: wait for the first (at most until the next deadline),
        then take whatever else is done too, without waiting."""
        now = time.monotonic()
        deadlines = [s.started + self.ex.timeout_s - now for s in self.slots if s.state == "busy"]
        wait_s = max(0.01, min([self.ex.poll_s] + deadlines))
        if not self.by_ref:
            return []
        ready, _ = self.ray.wait(list(self.by_ref), num_returns=1, timeout=wait_s)
        if ready and len(self.by_ref) > len(ready):
            more, _ = self.ray.wait([r for r in self.by_ref if r not in ready],
                                    num_returns=len(self.by_ref) - len(ready), timeout=0)
            ready = list(ready) + list(more)
        return list(ready)

    def collect(self, ref) -> tuple | None:
        """What a finished reference means: an actor came up (or failed to), or a task ended."""
        slot = self.by_ref.pop(ref, None)
        if slot is None:
            return None
        if slot.ready_ref is not None and ref == slot.ready_ref:
            self._actor_started(slot, ref)
            return None
        i = slot.task_index
        slot.task_ref = None
        pair = None
        try:
            result = self.ray.get(ref)
        except self.rex.RayTaskError as exc:  # fn raised: the worker is fine
            self.stats["errors"] += 1
            slot.state, slot.done = "idle", slot.done + 1
            cause = exc.cause if getattr(exc, "cause", None) is not None else exc
            pair = self.report(i, self.on_error(self.tasks[i], f"{type(cause).__name__}: {cause}"))
        except Exception as exc:  # noqa: BLE001 - the worker died / the task was lost
            self.stats["worker_deaths"] += 1
            self.replace(slot)
            if self.attempts[i] <= self.ex.retries:
                self.stats["retried"] += 1
                self.pending.appendleft(i)
            else:
                self.stats["errors"] += 1
                pair = self.report(i, self.on_error(self.tasks[i], f"worker died ({_short(exc)})"))
        else:
            self.stats["done"] += 1
            slot.state, slot.done = "idle", slot.done + 1
            pair = self.report(i, result)
        if slot in self.slots and slot.state == "idle" and self.ex.max_tasks_per_worker \
                and slot.done >= self.ex.max_tasks_per_worker and self.pending:
            self.stats["recycled"] += 1
            self.replace(slot)
        return pair

    def _actor_started(self, slot: _Slot, ref) -> None:
        slot.ready_ref = None
        try:
            self.ray.get(ref)
            slot.state = "idle"
            self.startup_failures = 0
            if self.stats["first_worker_s"] is None:
                self.stats["first_worker_s"] = round(time.monotonic() - self.t_start, 3)
        except Exception as exc:  # noqa: BLE001
            self.startup_failures += 1
            self.last_error = _short(exc)
            if self.startup_failures > 3 * self.n_workers:
                raise RuntimeError(f"Ray workers keep failing to start: {self.last_error}") from exc
            self.replace(slot)

    def enforce_time_limits(self) -> list:
        """Give up the tasks past their time limit (killing their actor, whatever it is stuck in)."""
        out = []
        now = time.monotonic()
        for slot in list(self.slots):
            if slot.state == "busy" and now - slot.started > self.ex.timeout_s:
                i = slot.task_index
                self.stats["timeouts"] += 1
                self.stats["errors"] += 1
                self.replace(slot)
                why = f"timed out after {self.ex.timeout_s:.0f} s"
                out.append(self.report(i, self.on_error(self.tasks[i], why)))
        return out

    def check_startup(self) -> None:
        """A cluster that never gives us a worker ends the run with a clear error."""
        now = time.monotonic()
        if any(s.state != "starting" for s in self.slots):
            self.last_alive = now
        elif now - self.last_alive > self.ex.startup_timeout_s:
            raise RuntimeError(f"no Ray worker could be started within {self.ex.startup_timeout_s:.0f} s "
                               f"(free CPUs on the cluster? {self.last_error})")


def _short(exc: BaseException, limit: int = 240) -> str:
    """One line about a Ray failure (Ray's messages run to many lines of advice)."""
    text = " ".join(str(exc).split())
    name = type(exc).__name__
    for marker in ("exit detail:", "Exit detail:"):
        k = text.find(marker)
        if k >= 0:
            text = text[k + len(marker):].strip()
            break
    k = text.find(" Some common causes")  # Ray's advice: a crash in C code, the OOM killer, ...
    if k >= 0:
        text = text[:k] + " (crashed, e.g. SIGSEGV, killed by the OOM killer, or its node was lost)"
    text = f"{name}: {text}" if text else name
    return text if len(text) <= limit else text[: limit - 3] + "..."
