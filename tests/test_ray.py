"""The Ray executor against a real (single-node, 127.0.0.1) Ray cluster.

One Ray head is started for the module (``ray start --head --block`` in its own process group,
private temp dir) and stopped in the fixture's teardown by signalling that process, never with a
bare ``ray stop`` (which stops every Ray on the machine).  The objects are the cheapest synthetic
kinds under the ci preset (bowls, whose stable poses are all below the sitting-height window, a
bottle and a monitor, which run a few sitting trials): about 25 CPU-seconds per evaluation.
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from chair_imagination.evaluation import LocalExecutor, evaluate, read_results  # noqa: E402
from chair_imagination.evaluation.ray import RayExecutor, _short  # noqa: E402
from chair_imagination.physics import World, WorldPool  # noqa: E402
from chair_imagination.settings import Settings  # noqa: E402
from chair_imagination.synthetic import generate_dataset  # noqa: E402

pytestmark = pytest.mark.ray

#: The verdict: what must not depend on the executor.
VERDICT_KEYS = ("is_chair", "correct_sittings", "sitting_quality", "functional_pose", "candidate_pose_index",
                "best_trial", "stable_poses", "trials")


# ---------------------------------------------------------------------- fixtures
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ray_cli() -> list[str]:
    beside = Path(sys.executable).with_name("ray")
    if beside.exists():
        return [str(beside)]
    found = shutil.which("ray")
    if found:
        return [found]
    pytest.skip("the ray command is not installed")


@pytest.fixture(scope="module")
def ray_head():
    """Address of a private Ray head on 127.0.0.1 with 2 CPUs."""
    port = _free_port()
    tmp = tempfile.mkdtemp(prefix="ray-t-")  # short: Ray's socket paths must fit in 107 bytes
    # The driver's side of the same choice is made in conftest.py, before Ray is imported.
    env = dict(os.environ, RAY_AUTH_MODE="disabled", RAY_USAGE_STATS_ENABLED="0")
    log = open(os.path.join(tmp, "head.log"), "w")
    cmd = _ray_cli() + ["start", "--head", "--node-ip-address=127.0.0.1", "--num-cpus=2", f"--port={port}",
                        f"--temp-dir={tmp}", "--include-dashboard=false", "--disable-usage-stats", "--block"]
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 180
        while "Ray runtime started" not in Path(log.name).read_text():
            if proc.poll() is not None or time.monotonic() > deadline:
                pytest.fail("ray start failed:\n" + Path(log.name).read_text()[-3000:])
            time.sleep(0.5)
        yield f"127.0.0.1:{port}"
    finally:
        if ray.is_initialized():
            ray.shutdown()
        proc.terminate()  # `ray start --block` drains the node and stops what it started
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # anything of that head still in its process group
        except (ProcessLookupError, PermissionError):
            pass
        proc.wait(10)
        log.close()
        shutil.rmtree(tmp, ignore_errors=True)


@pytest.fixture(scope="module")
def cheap_set(tmp_path_factory) -> Path:
    """labels CSV of 4 cheap synthetic objects (2 bowls, a bottle, a monitor), seeded."""
    d = tmp_path_factory.mktemp("synth")
    rows = generate_dataset(d, 60, 1, chair_fraction=0.0)
    by_kind: dict[str, list[dict]] = {}
    for r in rows:
        by_kind.setdefault(r["style"], []).append(r)
    chosen = by_kind["bowl"][:2] + by_kind["bottle"][1:2] + by_kind["monitor"][:1]
    assert len(chosen) == 4
    path = d / "cheap.csv"
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=["file", "label", "category", "seat_kind", "up_x", "up_y", "up_z"])
        w.writeheader()
        for r in chosen:
            w.writerow({k: r[k] for k in w.fieldnames})
    return path


def _subset(labels: Path, n: int, out: Path) -> Path:
    lines = labels.read_text().splitlines()
    out.write_text("\n".join(lines[: n + 1]) + "\n")
    return out


class _Interrupted(Exception):
    pass


class _StopAfter:
    """An executor that dies (like ^C) after the first ``n`` results reached the caller."""

    def __init__(self, inner, n: int):
        self.inner, self.n = inner, n

    def map(self, fn, tasks, on_error):
        gen = self.inner.map(fn, tasks, on_error)
        try:
            for k, pair in enumerate(gen):
                yield pair
                if k + 1 >= self.n:
                    raise _Interrupted
        finally:
            gen.close()  # what a dying driver does to its actors: they go with it


class _Crashing:
    """Runs the real per-object function, except that ``victim`` segfaults in C code."""

    def __init__(self, inner, victim: str):
        self.inner, self.victim = inner, victim

    def map(self, fn, tasks, on_error):
        victim = self.victim

        def crashy(task):
            if task.file == victim:
                import ctypes

                ctypes.string_at(0)  # SIGSEGV in C
            return fn(task)

        return self.inner.map(crashy, tasks, on_error)


def _lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines() if line.strip()]


# ---------------------------------------------------------------------- tests
def test_ray_verdicts_equal_local_and_resume(ray_head, cheap_set, tmp_path, monkeypatch):
    s = Settings.preset("ci")
    # Separate, initially empty decomposition caches: both executors compute everything.
    monkeypatch.setenv("CHAIR_IMAGINATION_CACHE", str(tmp_path / "cache-local"))
    evaluate(cheap_set, tmp_path / "local", s, workers=2, timeout_s=600, save_trial_scores=False,
             executor=LocalExecutor(workers=2, timeout_s=600))
    local = {r["file"]: r for r in read_results(tmp_path / "local")}

    monkeypatch.setenv("CHAIR_IMAGINATION_CACHE", str(tmp_path / "cache-ray"))
    out = tmp_path / "ray"
    # A run killed after 2 results ...
    with pytest.raises(_Interrupted):
        evaluate(cheap_set, out, s, save_trial_scores=False,
                 executor=_StopAfter(RayExecutor(ray_head, workers=2, timeout_s=600), 2))
    assert len(_lines(out)) == 2
    # ... and rerun into the same folder: only the rest is evaluated, nothing is duplicated.
    ex = RayExecutor(ray_head, workers=2, timeout_s=600)
    metrics = evaluate(cheap_set, out, s, save_trial_scores=False, executor=ex)
    assert ex.stats["done"] == 2 and ex.stats["errors"] == 0
    lines = _lines(out)
    assert len(lines) == 4 and len({r["file"] for r in lines}) == 4
    assert metrics["n_objects"] == 4 and metrics["n_errors"] == 0
    assert (tmp_path / "cache-ray").is_dir() and any((tmp_path / "cache-ray").iterdir())

    remote = {r["file"]: r for r in lines}
    assert set(remote) == set(local)
    for f, r in remote.items():
        assert not r.get("error") and not local[f].get("error"), (r.get("error"), local[f].get("error"))
        for key in VERDICT_KEYS:
            assert r.get(key) == local[f].get(key), (f, key)
    # The cheap set does run sitting trials (not only skipped poses).
    assert any(p["n_trials"] > 0 for r in remote.values() for p in r["stable_poses"])


def test_ray_crash_is_recorded_and_run_goes_on(ray_head, cheap_set, tmp_path):
    labels = _subset(cheap_set, 2, cheap_set.parent / "two.csv")  # the two bowls (paths relative to it)
    files = [row["file"] for row in csv.DictReader(labels.open())]
    out = tmp_path / "out"
    evaluate(labels, out, Settings.preset("ci"), save_trial_scores=False,
             executor=_Crashing(RayExecutor(ray_head, workers=1, timeout_s=600), files[0]))
    rows = {r["file"]: r for r in _lines(out)}
    assert set(rows) == set(files)
    crashed = rows[files[0]]
    assert crashed["error_kind"] == "crash" and "worker died" in crashed["error"], crashed
    assert crashed["label"] == "non_chair"
    assert not rows[files[1]].get("error") and rows[files[1]]["is_chair"] is False  # the next worker did it


def _make_probe():
    """A task function defined in a closure: cloudpickle ships it by value (tests/ is not importable there)."""

    def probe(task):
        import ctypes
        import os
        import time

        kind, _, arg = task.partition(":")
        if kind == "segv":
            ctypes.string_at(0)  # SIGSEGV in C
        if kind == "raise":
            raise ValueError("boom")
        if kind == "hang":
            while True:  # busy in Python, never returns
                pass
        if kind == "sleep":
            time.sleep(float(arg))
        return {"task": task, "pid": os.getpid()}

    return probe


def test_ray_executor_contains_failures_and_streams(ray_head):
    tasks = ["ok:1", "hang:", "raise:", "segv:", "ok:2", "sleep:1", "ok:3"]
    ex = RayExecutor(ray_head, workers=2, timeout_s=5, max_tasks_per_worker=2)
    seen, arrived = [], {}
    for task, result in ex.map(_make_probe(), tasks, lambda t, why: {"task": t, "error": why}):
        arrived[task] = time.monotonic()
        seen.append((task, result))
    got = dict(seen)
    assert sorted(t for t, _ in seen) == sorted(tasks)  # each exactly once
    assert got["raise:"]["error"] == "ValueError: boom"
    assert got["hang:"]["error"] == "timed out after 5 s"
    assert got["segv:"]["error"].startswith("worker died"), got["segv:"]
    assert all("error" not in got[t] for t in ("ok:1", "ok:2", "ok:3", "sleep:1"))
    # Streamed: the first result reached the caller long before the hung object was given up.
    assert arrived["hang:"] - arrived["ok:1"] > 2.0
    st = ex.stats
    assert st["timeouts"] == 1 and st["worker_deaths"] == 1 and st["errors"] == 3 and st["done"] == 4
    assert st["actors_started"] >= 2 + st["timeouts"] + st["worker_deaths"]


def _make_world_probe():
    def probe(task):
        import os

        from chair_imagination.physics import make_world

        w = make_world("pybullet")
        w.close()
        w2 = make_world("pybullet")
        w2.close()
        return {"pid": os.getpid(), "client_kept": w2 is w}

    return probe


def test_ray_executor_local_instance_keeps_workers():
    """No address: a private local Ray, one long-lived worker for both objects, shut down after."""
    if ray.is_initialized():
        ray.shutdown()
    ex = RayExecutor(workers=1, timeout_s=120)
    seen = dict(ex.map(_make_world_probe(), ["a", "b"], lambda t, why: {"error": why}))
    assert not ray.is_initialized()  # it stopped the Ray it started
    assert seen["a"].get("error") is None and seen["b"].get("error") is None, seen
    assert seen["a"]["pid"] == seen["b"]["pid"]  # the same worker process, kept between objects
    assert seen["a"]["client_kept"] and seen["b"]["client_kept"]  # the physics client is reused
    assert ex.stats["actors_started"] == 1 and ex.stats["first_worker_s"] is not None


def test_world_pool_hands_each_world_to_one_user():
    made, released = [], []

    class FakeWorld:
        close = World.close  # the real hand-back logic

        def __init__(self, *key):
            self.key = key
            made.append(self)

        def _release(self):
            released.append(self)

    pool = WorldPool(refresh_every=3, factory=FakeWorld)
    a, b = pool.lease("mujoco", 0.0), pool.lease("mujoco", 0.0)
    assert a is not b and len(made) == 2
    a.close()
    a.close()  # double close (the pipeline does that with workers > 1): still one free entry
    assert pool.free[("mujoco", 0.0)] == [a] and not released  # handed back, not released
    assert pool.lease("pybullet", 0.0) is not a  # another engine: another world
    c = pool.lease("mujoco", 0.0)
    assert c is a and len(made) == 3
    pool.reclaim()  # b, c and the pybullet world were never closed: free again for the next object
    assert not pool.leased and sum(len(v) for v in pool.free.values()) == 3
    pool.reclaim()
    pool.reclaim()  # every 3 objects the worlds are really released (their files deleted)
    assert sorted(map(id, released)) == sorted(map(id, made)) and not pool.free
    d = pool.lease("mujoco", 0.0)
    assert d not in made[:3] and len(made) == 4


def test_make_world_leases_from_the_active_pool_for_either_engine():
    from chair_imagination.physics import make_world

    pool = WorldPool().activate()
    try:
        for engine in ("pybullet", "mujoco"):
            w = make_world(engine)
            w.close()
            assert make_world(engine) is w  # handed back, then leased again
            w.close()
    finally:
        pool.deactivate()
    fresh = make_world("mujoco")
    assert getattr(fresh, "_leased_from", None) is None  # no pool: a new world, really released
    fresh.close()


def test_short_error_text():
    class ActorDiedError(Exception):
        pass

    exc = ActorDiedError("The actor died. Worker exit detail: Worker unexpectedly exits with a connection error "
                         "code 2. End of file. Some common causes include: (1) the process was killed by the OOM")
    text = _short(exc)
    assert text.startswith("ActorDiedError: Worker unexpectedly exits") and "Some common" not in text
    assert len(_short(ValueError("x" * 1000))) <= 240
