"""Re-deciding a finished run from its stored trials (``chair-imagination rescore``)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from chair_imagination._proc import safe_id
from chair_imagination.agent import C_KEY, link_reference_axes
from chair_imagination.evaluation.calibrate import candidate, object_trials
from chair_imagination.evaluation.rescore import rescore_run, simulation_changes
from chair_imagination.io import InputError
from chair_imagination.settings import Settings

UP = [0.0, 0.0, 1.0]
KEY_AXES = link_reference_axes("key_configuration")


def _trials(n_good: int, n_bad: int = 10) -> dict:
    """n_good sittings near C_key on pose 0 (one hip 0.9 rad off: J = 0.8·0.9 = 0.72; the pelvis
    tilted 0.7 rad: L = 1 − cos 0.7 = 0.235), n_bad fallen trials."""
    q = np.tile(C_KEY, (n_good + n_bad, 1))
    q[:n_good, 13] += 0.9
    q[n_good:, 14] += 1.5
    axes = np.tile(KEY_AXES, (n_good + n_bad, 1, 1))
    axes[:n_good, 0] = [np.sin(0.7), 0.0, np.cos(0.7)]
    counts = np.array([[0, 3, 2, 2, 0, 0, 0, 0]] * n_good + [[0] * 8] * n_bad)
    z = np.array([[0.45, 0.45]] * n_good + [[np.nan, np.nan]] * n_bad)
    return dict(pose_index=np.zeros(n_good + n_bad, int), joint_positions=q, scored_axes=axes,
                contact_counts=counts, thigh_z=z, n_poses=1)


def _run(tmp_path, settings: Settings):
    """A run folder as `evaluate` writes it: a chair with 3 correct sittings, a non-chair with 1,
    a chair whose classification failed and a non-chair without a trial file."""
    (tmp_path / "trials").mkdir()
    (tmp_path / "run.json").write_text(json.dumps({"settings": settings.to_dict(), "versions": {}}))
    pose = [{"up_in_mesh_frame": UP}]
    rows = []
    for name, label, n_good in (("a.obj", "chair", 3), ("b.obj", "non_chair", 1)):
        np.savez(tmp_path / "trials" / f"{safe_id(name)}.npz", **_trials(n_good))
        row = {"file": name, "label": label, "category": "x", "up_true": UP, "stable_poses": pose}
        cand, N, S = candidate(object_trials(tmp_path, row), settings.affordance, settings.decision)
        rows.append({**row, "is_chair": False, "correct_sittings": N, "sitting_quality": S,
                     "candidate_pose_index": cand, "functional_pose": None})
    rows.append({"file": "c.obj", "label": "chair", "error": "c.obj: not a mesh"})
    rows.append({"file": "d.obj", "label": "non_chair", "is_chair": False, "correct_sittings": 0,
                 "sitting_quality": 0.0, "stable_poses": pose, "up_true": None, "functional_pose": None})
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return tmp_path


@pytest.fixture()
def run_dir(tmp_path):
    return _run(tmp_path, Settings())


def test_rescoring_with_the_runs_settings_changes_nothing(run_dir):
    out = rescore_run(run_dir, Settings())
    assert out["n_objects"] == 4 and out["n_rescored"] == 2 and out["run_reproduced"] == 2
    assert out["changes"] == [] and out["settings_changed"] == {} and not out["approximate"]
    assert out["metrics"]["run"]["accuracy"] == out["metrics"]["variant"]["accuracy"] == 0.5


def test_a_lower_count_threshold_calls_the_rare_sitter_a_chair(run_dir):
    # The chair has N = 3 < N_thr = 4 and S = 3·0.45²/(0.72·0.235) = 3.59 < S_thr = 5; with
    # N_thr = 3 it is a chair, in the right pose; the non-chair's single sitting (S 1.20) stays
    # below both thresholds.
    out = rescore_run(run_dir, Settings().replace(decision={"N_thr": 3}))
    assert out["settings_changed"] == {"decision.N_thr": [4, 3]}
    assert [c["file"] for c in out["changes"]] == ["a.obj"]
    a = out["changes"][0]
    assert a["is_chair"] == [False, True] and a["correct_sittings"] == [3, 3] and a["pose_right"] == [True, True]
    assert a["sitting_quality"] == pytest.approx([3.59, 3.59], abs=0.01)
    m0, m1 = out["metrics"]["run"], out["metrics"]["variant"]
    assert (m0["accuracy"], m1["accuracy"]) == (0.5, 0.75)  # the failed chair is wrong in both
    assert m1["pose"]["true_positives"] == 1 and m1["pose"]["false_positives"] == 0


def test_a_stricter_contact_test_removes_sittings_and_a_looser_rule_adds_chairs(run_dir):
    # 3 chest + 2 + 2 thigh points: P = 7, so P_thr 8 rejects every sitting.
    out = rescore_run(run_dir, Settings().replace(affordance={"P_thr": 8}))
    by = {c["file"]: c for c in out["changes"]}
    assert by["a.obj"]["correct_sittings"] == [3, 0] and by["b.obj"]["correct_sittings"] == [1, 0]
    assert by["a.obj"]["candidate_pose_index"] == [0, None] and by["b.obj"]["is_chair"] == [False, False]
    # "A chair if N >= 1" calls both chairs: the non-chair is a false positive.
    out = rescore_run(run_dir, Settings().replace(decision={"rule": "reference"}))
    assert sorted(c["file"] for c in out["changes"]) == ["a.obj", "b.obj"]
    pose = out["metrics"]["variant"]["pose"]
    assert (pose["true_positives"], pose["false_positives"]) == (1, 1)


def test_a_damaged_trial_file_keeps_its_stored_line(run_dir):
    (run_dir / "trials" / f"{safe_id('b.obj')}.npz").write_bytes(b"not a zip")
    out = rescore_run(run_dir, Settings().replace(decision={"N_thr": 3}))
    assert out["n_rescored"] == 1 and [c["file"] for c in out["changes"]] == ["a.obj"]


def test_settings_that_change_the_simulation_are_refused(run_dir):
    base = Settings()
    assert simulation_changes(base, base.replace(affordance={"J_thr": 1.0}, decision={"S_thr": 2.0})) == []
    assert simulation_changes(base, base.replace(workers=2)) == []
    assert simulation_changes(base, base.replace(seed=1, affordance={"contact_margin_m": 0.01})) == \
        ["affordance.contact_margin_m", "seed"]
    with pytest.raises(InputError, match=r"sitting\.steps changes the simulation"):
        rescore_run(run_dir, base.replace(sitting={"steps": 100}))
    with pytest.raises(InputError, match="run.json"):
        rescore_run(run_dir / "nothing", base)


def _cli(*args):
    # A subprocess, as a user runs it: the command guards its standard output at the fd level.
    return subprocess.run([sys.executable, "-m", "chair_imagination", "rescore", *args], capture_output=True,
                          text=True, timeout=120)


def test_the_command_prints_the_change_and_refuses_bad_input(run_dir):
    res = _cli(str(run_dir), "--set", "decision.N_thr=3")
    assert res.returncode == 0, res.stderr
    assert "decision.N_thr 4 -> 3" in res.stdout and "a.obj (chair, x): N 3 -> 3" in res.stdout
    assert "non-chair -> chair  pose right -> right" in res.stdout
    res = _cli(str(run_dir), "--set", "decision.N_thr=3", "--json")
    assert res.returncode == 0 and json.loads(res.stdout)["metrics"]["variant"]["accuracy"] == 0.75
    toml = run_dir / "n3.toml"
    toml.write_text("[decision]\nN_thr = 3\n")  # no preset key: the run's preset (paper) underneath
    res = _cli(str(run_dir), "--settings", str(toml), "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["settings_changed"] == {"decision.N_thr": [4, 3]}
    res = _cli(str(run_dir), "--set", "N_thr=3")
    assert res.returncode == 2 and "SECTION.NAME=VALUE" in res.stderr and not res.stdout
    res = _cli(str(run_dir), "--set", "agent.scale_at_ref=0.3")
    assert res.returncode == 2 and "agent.scale_at_ref" in res.stderr and "Traceback" not in res.stderr
