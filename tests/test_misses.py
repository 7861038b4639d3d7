"""benchmarks/misses.py: which test of the sitting model stands between a run's misses and a chair."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from chair_imagination._proc import safe_id
from chair_imagination.agent import C_KEY, link_reference_axes
from chair_imagination.settings import Settings

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import misses  # noqa: E402

UP = [0.0, 0.0, 1.0]
SIDE = [1.0, 0.0, 0.0]
KEY_AXES = link_reference_axes("key_configuration")
GOOD = [0, 3, 2, 2, 0, 0, 0, 0]     # chest and both thighs: P = 7
NO_BACK = [0, 0, 2, 2, 0, 0, 0, 0]  # both thighs, nothing behind the back


def _trials() -> dict:
    """Pose 0 (the upright): 3 sittings near C_key (one hip 0.9 rad off: J = 0.72; the pelvis
    tilted 0.7 rad: L = 1 − cos 0.7 = 0.235), 2 with no back contact, 1 with the pelvis tilted
    1.2 rad (L = 1 − cos 1.2 = 0.64 > 0.5), 1 with both faults, 3 fallen; pose 1: 2 fallen."""
    kinds = ["good"] * 3 + ["no_back"] * 2 + ["tilted"] + ["both"] + ["fallen"] * 5
    n = len(kinds)
    q = np.tile(C_KEY, (n, 1))
    axes = np.tile(KEY_AXES, (n, 1, 1))
    counts, z = [], []
    for i, k in enumerate(kinds):
        q[i, 13] += 1.5 if k == "fallen" else 0.9
        tilt = 1.2 if k in ("tilted", "both") else 0.7
        axes[i, 0] = [np.sin(tilt), 0.0, np.cos(tilt)]
        counts.append([0] * 8 if k == "fallen" else NO_BACK if k in ("no_back", "both") else GOOD)
        z.append([np.nan, np.nan] if k == "fallen" else [0.45, 0.45])
    return dict(pose_index=np.array([0] * 10 + [1] * 2), joint_positions=q, scored_axes=axes,
                contact_counts=np.array(counts), thigh_z=np.array(z), n_poses=2)


def _run(tmp_path: Path) -> Path:
    """A run folder as `evaluate` writes it: a chair called not a chair, a non-chair called not a
    chair (right), and a chair whose classification failed."""
    (tmp_path / "trials").mkdir()
    (tmp_path / "run.json").write_text(json.dumps({"settings": Settings().to_dict(), "versions": {}}))
    poses = [{"up_in_mesh_frame": UP, "status": "evaluated"}, {"up_in_mesh_frame": SIDE, "status": "evaluated"}]
    rows = []
    for name, label in (("a.obj", "chair"), ("b.obj", "non_chair")):
        np.savez(tmp_path / "trials" / f"{safe_id(name)}.npz", **_trials())
        rows.append({"file": name, "label": label, "category": "x", "up_true": UP, "stable_poses": poses,
                     "is_chair": False, "correct_sittings": 3, "sitting_quality": 2.5,
                     "candidate_pose_index": 0, "functional_pose": None})
    rows.append({"file": "c.obj", "label": "chair", "error": "c.obj: not a mesh"})
    (tmp_path / "results.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return tmp_path


def test_single_test_gains_count_the_trials_one_test_alone_keeps_from_sitting(tmp_path):
    from chair_imagination.evaluation.calibrate import object_trials

    run = _run(tmp_path)
    row = json.loads((run / "results.jsonl").read_text().splitlines()[0])
    n, N, gains = misses.single_test_gains(object_trials(run, row), Settings().affordance, 0)
    assert (n, N) == (10, 3)
    # the two without a back and the tilted one; the trial with both faults gains under neither
    assert gains["contacts"] == 2 and gains["L"] == 1
    assert sum(gains.values()) == 3
    assert misses.single_test_gains(object_trials(run, row), Settings().affordance, 1)[:2] == (2, 0)


def test_misses_lists_only_the_wrong_objects_with_their_upright_pose(tmp_path, capsys):
    run = _run(tmp_path)
    found = misses.misses(run)
    assert [m["file"] for m in found] == ["a.obj"]  # b is right; c failed and is no verdict
    up = found[0]["upright"]
    assert (up["pose"], up["deg"], up["N"], up["trials"]) == (0, 0.0, 3, 10)
    assert up["gains"] == {"L": 1, "contacts": 2}
    assert misses.nearest_pose([UP, SIDE], [0.1, 0.0, 1.0])[0] == 0
    assert misses.main([str(run), "--json", str(tmp_path / "m.json")]) == 0
    out = capsys.readouterr().out
    assert "1 wrong of 3" in out and "contacts +2" in out
    assert json.loads((tmp_path / "m.json").read_text())[0]["file"] == "a.obj"
    assert misses.main([str(tmp_path / "nothing")]) == 2
