"""Issue 7 in batches: a broken object, a crashed or hung worker costs only that object, and a
killed evaluation resumes without losing or duplicating anything.

Cheap objects only: toy-size (7 cm) synthetic furniture, whose stable poses all lie below the
sitting-height window, so the ci preset skips their sitting trials (under a second each), a
truncated STL, and a 30 cm L-shaped post (V-HACD decomposition; its poses are too narrow or too
low for sitting trials).
"""

from __future__ import annotations

import csv
import faulthandler
import json
import multiprocessing
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import trimesh

from chair_imagination.evaluation import run as evaluate_mod
from chair_imagination.evaluation import LocalExecutor
from chair_imagination.settings import Settings
from chair_imagination.synthetic import make_object

CI = Settings.preset("ci")
KILL_SEED = 20240607


# ---------------------------------------------------------------------- a cheap dataset
def toy(kind: str, seed: int, size_m: float = 0.07) -> trimesh.Trimesh:
    """A synthetic object scaled so that its largest extent is ``size_m`` (canonical z-up pose)."""
    mesh, _ = make_object(kind, np.random.default_rng(seed))
    mesh.apply_scale(size_m / mesh.extents.max())
    return mesh


def l_post(a=0.07, b=0.06, t=0.03, h=0.3) -> trimesh.Trimesh:
    """A closed L-section post: one non-convex part (V-HACD) that stands up in two poses."""
    poly = [(0, 0), (a, 0), (a, t), (t, t), (t, b), (0, b)]
    n = len(poly)
    v = [(x, y, 0.0) for x, y in poly] + [(x, y, h) for x, y in poly]
    caps = [(0, 2, 1), (0, 3, 2), (0, 4, 3), (0, 5, 4)]
    f = caps + [(i + n, j + n, k + n) for i, k, j in caps]
    for i in range(n):
        j = (i + 1) % n
        f += [(i, j, j + n), (i, j + n, i + n)]
    return trimesh.Trimesh(v, f, process=False)


#: (file, label, category, mesh builder).
OBJECTS = [
    ("meshes/post.off", "non_chair", "post", lambda: l_post()),
    ("meshes/chair.obj", "chair", "chair", lambda: toy("four_legged", 0)),
    ("meshes/armchair.ply", "chair", "chair", lambda: toy("armchair", 1)),
    ("meshes/table.stl", "non_chair", "table", lambda: toy("table", 2)),
    ("meshes/bowl.glb", "non_chair", "bowl", lambda: toy("bowl", 0)),
    ("meshes/broken.stl", "non_chair", "broken", None),  # a truncated binary STL
    ("meshes/cup.obj", "non_chair", "cup", lambda: toy("cup", 3)),
    ("meshes/stool.off", "non_chair", "stool", lambda: toy("stool", 4)),
    ("meshes/bench.ply", "chair", "chair", lambda: toy("bench_with_back", 5)),
    ("meshes/box.stl", "non_chair", "box", lambda: toy("box", 6)),
]


def write_dataset(folder: Path, objects=OBJECTS, labels: str = "labels.csv") -> list[str]:
    (folder / "meshes").mkdir(parents=True, exist_ok=True)
    for file, _, _, build in objects:
        if build is None:
            data = trimesh.creation.box([0.05, 0.05, 0.05]).export(file_type="stl")
            (folder / file).write_bytes(data[: len(data) // 2])
        else:
            build().export(folder / file)
    write_labels(folder / labels, objects)
    return [o[0] for o in objects]


def write_labels(path: Path, objects) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["file", "label", "category", "up_x", "up_y", "up_z"])
        for file, label, category, _ in objects:
            w.writerow([file, label, category, 0, 0, 1])


def evaluate_cmd(labels: Path, out: Path, workers: int = 2) -> list[str]:
    return [sys.executable, "-m", "chair_imagination.cli", "evaluate", str(labels), "--out", str(out),
            "--preset", "ci", "--workers", str(workers)]


def run_evaluate(labels: Path, out: Path, workers: int = 2, env=None, expect: int = 3) -> subprocess.CompletedProcess:
    """Run ``evaluate``; OBJECTS hold a truncated STL, so the run ends with exit 3 (finished, one
    object without a verdict)."""
    run = subprocess.run(evaluate_cmd(labels, out, workers), capture_output=True, text=True, timeout=600, env=env)
    assert run.returncode == expect, run.stderr
    return run


def result_lines(out: Path) -> list[dict]:
    """Every line of results.jsonl, parsed (fails on a corrupt line)."""
    text = (out / "results.jsonl").read_text()
    assert text.endswith("\n")
    return [json.loads(line) for line in text.splitlines()]


def _measured(key: str) -> bool:
    """Keys that measure the run (time, memory) rather than the object."""
    return key in ("timings_s", "time_s") or "rss" in key


def comparable(row: dict) -> dict:
    """A result line without what legitimately differs between runs (timings, memory, cache flags)."""
    row = {k: v for k, v in json.loads(json.dumps(row)).items() if not _measured(k)}
    for k in ("decomposition_s", "decomposition_cached"):
        (row.get("object") or {}).pop(k, None)
    return row


def comparable_metrics(metrics: dict) -> dict:
    """Metrics without the run's own record (times, paths, how many objects ran this time)."""
    return {k: v for k, v in metrics.items() if not _measured(k) and k != "run"}


# ---------------------------------------------------------------------- containment
def _fake_task(kind: str):
    if kind.startswith("ok"):
        return {"value": kind}
    if kind == "segfault":
        faulthandler.disable()  # pytest's faulthandler would print a dump first
        os.kill(os.getpid(), signal.SIGSEGV)
    if kind == "abort":
        faulthandler.disable()
        os.abort()
    if kind == "exit_3":
        os._exit(3)
    if kind == "exit_0_silent":
        os._exit(0)
    if kind == "raise":
        raise RuntimeError("boom")
    if kind == "hang":
        time.sleep(3600)
    if kind == "big":
        return {"blob": "x" * 5_000_000}  # far larger than a pipe buffer
    raise AssertionError(kind)


def _died(message: str, sig: signal.Signals) -> bool:
    """A worker-death message naming the signal (by number, as now, or by name)."""
    return "worker died" in message and (f"exit code {-sig}" in message or sig.name in message)


def test_local_executor_contains_crashes_hangs_and_exceptions():
    tasks = ["ok_1", "segfault", "ok_2", "abort", "exit_3", "exit_0_silent", "raise", "hang", "big", "ok_3"]
    t0 = time.monotonic()
    got = dict(LocalExecutor(workers=2, timeout_s=3).map(_fake_task, tasks, on_error=lambda t, why: {"error": why}))
    seconds = time.monotonic() - t0
    assert sorted(got) == sorted(tasks)
    assert all(got[t] == {"value": t} for t in ("ok_1", "ok_2", "ok_3"))
    assert _died(got["segfault"]["error"], signal.SIGSEGV)
    assert _died(got["abort"]["error"], signal.SIGABRT)
    assert re.fullmatch(r"worker died \(exit code 3\)", got["exit_3"]["error"])
    assert got["exit_0_silent"] == {"error": "worker exited without a result"}
    assert got["raise"] == {"__error__": "RuntimeError: boom"}
    assert re.fullmatch(r"timed out after 3(\.0)? s", got["hang"]["error"])
    assert len(got["big"]["blob"]) == 5_000_000
    assert seconds < 20
    assert not multiprocessing.active_children()


def test_evaluate_records_bad_input_crash_and_timeout_and_goes_on(tmp_path, monkeypatch):
    objects = [
        ("meshes/chair.obj", "chair", "chair", lambda: toy("four_legged", 0)),
        ("meshes/broken.stl", "non_chair", "broken", None),
        ("meshes/segfault.obj", "non_chair", "crash", lambda: toy("table", 2)),
        ("meshes/hang.obj", "non_chair", "hang", lambda: toy("table", 3)),
        ("meshes/table.stl", "non_chair", "table", lambda: toy("table", 2)),
    ]
    write_dataset(tmp_path / "data", objects)
    real = evaluate_mod.evaluate_one

    def patched(row, settings, *args):
        if row.file.endswith("segfault.obj"):  # what a crash in the physics engine's C code looks like
            faulthandler.disable()
            os.kill(os.getpid(), signal.SIGSEGV)
        if row.file.endswith("hang.obj"):
            time.sleep(3600)
        return real(row, settings, *args)

    monkeypatch.setattr(evaluate_mod, "evaluate_one", patched)
    out = tmp_path / "out"
    metrics = evaluate_mod.evaluate(tmp_path / "data", out, CI, workers=2, timeout_s=10)
    rows = {r["file"]: r for r in result_lines(out)}
    assert sorted(rows) == sorted(o[0] for o in objects)
    broken = rows["meshes/broken.stl"]
    assert broken["error_kind"] == "input" and "cannot parse as STL" in broken["error"]
    assert str(tmp_path / "data" / "meshes" / "broken.stl") in broken["error"]
    assert rows["meshes/segfault.obj"]["error_kind"] == "crash"
    assert _died(rows["meshes/segfault.obj"]["error"], signal.SIGSEGV)
    assert re.search(r"timed out after 10(\.0)? s$", rows["meshes/hang.obj"]["error"])
    for f in ("meshes/chair.obj", "meshes/table.stl"):
        assert "error" not in rows[f] and rows[f]["is_chair"] in (True, False)
    assert metrics["n_objects"] == 5 and metrics["n_errors"] == 3
    assert json.loads((out / "metrics.json").read_text())["n_errors"] == 3


# ---------------------------------------------------------------------- nothing lost
def _count_lines(path: Path) -> int:
    try:
        return path.read_bytes().count(b"\n")
    except FileNotFoundError:
        return 0


def _session_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
        return True
    except ProcessLookupError:
        return False


def test_killed_evaluation_resumes_with_every_object_exactly_once(tmp_path):
    files = write_dataset(tmp_path / "data")
    labels = tmp_path / "data" / "labels.csv"

    # The reference: one uninterrupted run.
    full = tmp_path / "full"
    run_evaluate(labels, full)
    reference = json.loads((full / "metrics.json").read_text())

    # The same, killed at a random (seeded) point of its progress: as soon as k results are on
    # disk.  A point in the output rather than a delay: how long objects take depends on the
    # machine (and on the cache the first run filled), how many are left after k lines does not.
    part = tmp_path / "part"
    results = part / "results.jsonl"
    kill_after = random.Random(KILL_SEED).randint(1, len(files) // 2)
    log = (tmp_path / "killed.log").open("w")
    proc = subprocess.Popen(evaluate_cmd(labels, part), stdout=log, stderr=log, start_new_session=True)
    deadline = time.monotonic() + 300
    while _count_lines(results) < kill_after:
        assert proc.poll() is None, "the run ended before the kill"
        assert time.monotonic() < deadline, f"fewer than {kill_after} results within 300 s"
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    lines_at_kill = _count_lines(results)
    # Its workers die with it (PR_SET_PDEATHSIG): nothing of the killed run keeps running.
    deadline = time.monotonic() + 30
    while _session_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    orphans = _session_alive(proc.pid)
    if orphans:
        os.killpg(proc.pid, signal.SIGKILL)
    assert not orphans, "processes of the killed run were still alive 30 s after the kill"
    # A kill can land in the middle of a write: leave half a line of a pending object behind too.
    done = {json.loads(line)["file"] for line in results.read_text().splitlines()}
    pending = [f for f in files if f not in done]
    assert pending, "every object was done at the kill"
    with results.open("a") as fh:
        fh.write('{"file": "%s", "is_chair": fal' % pending[0])

    rerun = run_evaluate(labels, part)
    rows = result_lines(part)
    got = [r["file"] for r in rows]
    resumed = json.loads((part / "metrics.json").read_text())
    print(f"\nkilled after result {kill_after}, with {lines_at_kill} of {len(files)} lines written "
          f"(+ half a line for {pending[0]}); rerun: exit {rerun.returncode}, {len(rows)} lines, "
          f"{len(set(got))} distinct files, errors: {[r['file'] for r in rows if 'error' in r]}; "
          f"metrics equal: {comparable_metrics(resumed) == comparable_metrics(reference)}")
    assert sorted(got) == sorted(files) and len(got) == len(set(got))
    assert comparable_metrics(resumed) == comparable_metrics(reference)
    by_file = {r["file"]: comparable(r) for r in result_lines(full)}
    assert {r["file"]: comparable(r) for r in rows} == by_file
    broken = by_file["meshes/broken.stl"]
    assert broken["error_kind"] == "input" and "truncated" in broken["error"]
    assert reference["n_objects"] == len(files) and reference["n_errors"] == 1


# ---------------------------------------------------------------------- one run per folder
def test_second_evaluate_into_a_busy_folder_is_refused_and_corrupts_nothing(tmp_path):
    # Twice the objects, one worker: the first run is still busy when the second one starts.
    objects = [(f"{Path(f).parent}/{k}{Path(f).name}", *rest) for k in "ab" for f, *rest in OBJECTS]
    files = write_dataset(tmp_path / "data", objects)
    labels = tmp_path / "data" / "labels.csv"
    out = tmp_path / "out"
    first = subprocess.Popen(evaluate_cmd(labels, out, workers=1), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True)
    deadline = time.monotonic() + 300
    while _count_lines(out / "results.jsonl") < 1:
        assert first.poll() is None, "the first run ended before its first result"
        assert time.monotonic() < deadline
        time.sleep(0.01)
    second = subprocess.run(evaluate_cmd(labels, out, workers=1), capture_output=True, text=True, timeout=300)
    running_when_refused = first.poll() is None
    first_out, first_err = first.communicate(timeout=600)
    print(f"\nsecond run: exit {second.returncode}, stderr {second.stderr.strip()!r}; first run still "
          f"running when refused: {running_when_refused}; first run: exit {first.returncode}")
    assert running_when_refused, "the first run finished before the second could be refused"
    assert second.returncode == 2
    assert second.stderr.count("\n") == 1 and f"pid {first.pid}" in second.stderr and str(out) in second.stderr
    assert first.returncode == 3, first_err  # the truncated STLs have no verdict
    rows = result_lines(out)
    assert sorted(r["file"] for r in rows) == sorted(files)
    assert json.loads((out / "metrics.json").read_text())["n_objects"] == len(files)
    # The lock is gone with its holder: a third run goes in, finds everything done.
    third = run_evaluate(labels, out, workers=1)
    assert f"{len(files)}/{len(files)} already done" in third.stderr
    assert result_lines(out) == rows


def test_files_missing_on_disk_are_reported_before_the_run(tmp_path):
    objects = [OBJECTS[1], ("meshes/gone.obj", "chair", "chair", None), OBJECTS[3]]
    write_dataset(tmp_path / "data", [o for o in objects if o[0] != "meshes/gone.obj"])
    write_labels(tmp_path / "data" / "labels.csv", objects)
    run = run_evaluate(tmp_path / "data" / "labels.csv", tmp_path / "out", workers=1)
    first_line = run.stderr.strip().splitlines()[0]
    assert first_line.startswith("1 of 3 files listed in labels.csv do not exist") and "meshes/gone.obj" in first_line
    rows = {r["file"]: r for r in result_lines(tmp_path / "out")}
    assert rows["meshes/gone.obj"]["error_kind"] == "input" and "no such file" in rows["meshes/gone.obj"]["error"]
    assert "error" not in rows[OBJECTS[1][0]] and "error" not in rows[OBJECTS[3][0]]
    assert "1 of 3 objects got no verdict" in run.stderr


def test_evaluate_renders_the_misclassified_objects_by_default_mode(tmp_path):
    # Toy-size furniture is never sat on: the toy chair is misclassified, the toy table is not.
    objects = [OBJECTS[1], OBJECTS[3]]
    write_dataset(tmp_path / "data", objects)
    metrics = evaluate_mod.evaluate(tmp_path / "data", tmp_path / "out", CI, render="failures")
    rows = {r["file"]: r for r in result_lines(tmp_path / "out")}
    chair, table = rows[OBJECTS[1][0]], rows[OBJECTS[3][0]]
    assert chair["is_chair"] is False and table["is_chair"] is False
    assert "renders" not in table and not (tmp_path / "out" / "renders" / "meshes_table.stl").exists()
    assert any(p.endswith("functional_pose.png") for p in chair["renders"])
    assert all((tmp_path / "out" / p).is_file() for p in chair["renders"])
    assert metrics["run"]["preset"] == "ci" and metrics["run"]["objects_run"] == 2
    try:
        evaluate_mod.evaluate(tmp_path / "data", tmp_path / "out", CI, render="some")
    except evaluate_mod.InputError as exc:
        assert "render must be one of none, failures, all" in str(exc)
    else:
        raise AssertionError("a bad render mode was accepted")


def test_a_crash_while_rendering_costs_the_pictures_not_the_verdict(tmp_path, monkeypatch):
    import chair_imagination.render as render_mod

    def crash(im, folder):
        faulthandler.disable()  # no traceback dump on the test's stderr
        os.abort()

    monkeypatch.setattr(render_mod, "render_imagination", crash)  # the forked workers inherit it
    write_dataset(tmp_path / "data", [OBJECTS[1]])
    evaluate_mod.evaluate(tmp_path / "data", tmp_path / "out", CI, render="failures")
    (row,) = result_lines(tmp_path / "out")
    assert row["is_chair"] is False and not row.get("error")
    assert _died(row["renders"]["error"], signal.SIGABRT) and row["renders"]["error"].startswith("render: ")


def test_evaluate_exports_every_chair_upright(tmp_path):
    import shutil

    from chair_imagination.pipeline import default_example

    (tmp_path / "data" / "meshes").mkdir(parents=True)
    shutil.copy(default_example(), tmp_path / "data" / "meshes" / "chair.obj")
    objects = [("meshes/chair.obj", "chair", "chair", None), OBJECTS[3]]
    write_dataset(tmp_path / "data", [OBJECTS[3]])
    write_labels(tmp_path / "data" / "labels.csv", objects)
    evaluate_mod.evaluate(tmp_path / "data", tmp_path / "out", CI, export_upright=True, render="none")
    rows = {r["file"]: r for r in result_lines(tmp_path / "out")}
    assert rows["meshes/chair.obj"]["is_chair"] and rows["meshes/chair.obj"]["upright"] == "upright/meshes_chair.obj.glb"
    mesh = trimesh.load(tmp_path / "out" / rows["meshes/chair.obj"]["upright"], force="mesh")
    assert abs(mesh.bounds[0, 2]) < 1e-6 and mesh.extents[2] > 0.5  # standing on the floor, seat and back up
    assert "upright" not in rows[OBJECTS[3][0]]  # not a chair: nothing written
