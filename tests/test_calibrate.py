"""Threshold calibration by re-scoring stored trials (no simulation)."""

import numpy as np

from chair_imagination.agent import C_KEY, link_reference_axes
from chair_imagination.evaluation.calibrate import ObjectTrials, calibrate_thresholds, rescore
from chair_imagination.settings import Settings

KEY_AXES = link_reference_axes("key_configuration")


def _object(label, n_good, n_bad=20, J_extra=0.6, up=(0.0, 0.0, 1.0)):
    """n_good near-key sittings with back and thigh contacts on pose 0, n_bad fallen trials."""
    q_good = np.tile(C_KEY, (n_good, 1))
    q_good[:, 13] += J_extra  # hip flexion off by J_extra: J = 0.8·J_extra per hip
    q_bad = np.tile(C_KEY, (n_bad, 1))
    q_bad[:, 14] += 1.5       # knees straight: J large
    q = np.vstack([q_good, q_bad])
    axes = np.tile(KEY_AXES, (len(q), 1, 1))
    counts = np.array([[0, 3, 2, 2, 0, 0]] * n_good + [[0, 0, 0, 0, 0, 0]] * n_bad)
    z = np.array([[0.45, 0.45]] * n_good + [[np.nan, np.nan]] * n_bad)
    return ObjectTrials(file=f"{label}{n_good}", label=label, up_true=np.array(up), pose_up=[list(up)],
                        pose_index=np.zeros(len(q), int), joint_positions=q, scored_axes=axes,
                        contact_counts=counts, thigh_z=z, n_poses=1)


def test_rescore_counts_correct_sittings():
    o = _object("chair", 3)
    N, S, ok = rescore(o, Settings().affordance)
    assert N == 3 and ok
    # S = N H̄² / (J̄ L̄): J̄ = 0.48 per trial, L̄ = 0 (exactly C_key axes) -> guarded, large
    assert S > 100


def test_calibration_lowers_N_thr_when_training_chairs_sit_rarely():
    base = Settings()
    # Chairs with 3 correct sittings of poor quality (S below 5, N below 4): the paper's values
    # call them non-chairs; a non-chair with one poor sitting must stay a non-chair.
    objs = [_object("chair", 3, J_extra=1.2) for _ in range(4)] + [_object("non_chair", 1, J_extra=1.2)]
    for o in objs:
        o.scored_axes = o.scored_axes.copy()
        o.scored_axes[:, 0] = [np.sin(0.5), 0, np.cos(0.5)]  # pelvis tilted: L = 1 - cos 0.5 = 0.12
    tuned, report = calibrate_thresholds(objs, base)
    assert report["right_before"] == 1
    assert report["right_after"] == 5
    assert tuned.decision.N_thr <= 3


def test_saved_trials_keep_every_contact_count_and_objects_without_trials(tmp_path):
    """A trial's eight contact counts, its back width and its seat measures survive the trial file; an object whose
    poses were all skipped (no trials) still writes one."""
    from types import SimpleNamespace

    from chair_imagination.affordance import CONTACT_LINKS
    from chair_imagination.evaluation.results import save_trials

    t = SimpleNamespace(joint_positions=np.zeros(18), scored_axes=np.tile(KEY_AXES, (1, 1)),
                        contact_counts=(0, 0, 2, 2, 1, 0, 1, 0), thigh_contact_z_m=(0.45, 0.45),
                        thigh_seat_depth_m=(0.1, 0.1), back_width_m=0.37, seat_width_m=0.42,
                        seat_hole_radius_m=0.12, seat_hollow_depth_m=0.21)
    for name, trials in (("one", (t,)), ("none", ())):
        im = SimpleNamespace(outcomes=[SimpleNamespace(index=0, trials=trials, status="evaluated",
                                                       top_height_m=0.9)])
        save_trials(im, tmp_path / f"{name}.npz")
        with np.load(tmp_path / f"{name}.npz") as d:
            assert d["contact_counts"].shape == (len(trials), len(CONTACT_LINKS))
            assert d["back_width"].shape == d["seat_width"].shape == d["seat_hole_radius"].shape == (len(trials),)
            assert d["seat_hollow_depth"].shape == (len(trials),)
            if trials:
                assert tuple(d["contact_counts"][0]) == t.contact_counts
                assert d["back_width"][0] == 0.37
                assert d["seat_width"][0] == 0.42
                assert d["seat_hole_radius"][0] == 0.12
                assert d["seat_hollow_depth"][0] == 0.21
