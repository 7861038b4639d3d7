"""Evaluation metrics and the report's words, checked with numbers worked out by hand."""

from __future__ import annotations

import math

import pytest

from chair_imagination.affordance import explain
from chair_imagination.evaluation.metrics import compute_metrics, pose_error_deg, wilson_interval
from chair_imagination.evaluation.report import summary_text
from chair_imagination.settings import Settings


def test_wilson_interval_by_hand():
    # 18 of 20, z = 1.959964: centre (0.9 + z²/40)/(1 + z²/20) = 0.835550, half-width
    # z·sqrt(0.9·0.1/20 + z²/1600)/(1 + z²/20) = 0.136584.
    lo, hi = wilson_interval(18, 20)
    assert lo == pytest.approx(0.835550 - 0.136584, abs=2e-6) and hi == pytest.approx(0.835550 + 0.136584, abs=2e-6)
    # 0 of 5: [0, z²/(5 + z²)] = [0, 0.434482].
    assert wilson_interval(0, 5) == pytest.approx([0.0, 0.434482], abs=2e-6)
    assert wilson_interval(0, 0) is None


def test_pose_error_in_degrees():
    assert pose_error_deg([0, 0, 1], [0, 1, 1]) == pytest.approx(45.0)
    assert pose_error_deg([0, 0, 2], [0, 0, 1]) == 0.0
    assert pose_error_deg([0, 0, -1], [0, 0, 1]) == pytest.approx(180.0)
    assert pose_error_deg(None, [0, 0, 1]) is None


def _row(file, label, is_chair, S, N, up=None, category=""):
    return {"file": file, "label": label, "category": category, "is_chair": is_chair, "sitting_quality": S,
            "correct_sittings": N, "up_true": [0.0, 0.0, 1.0],
            "functional_pose": {"up_in_mesh_frame": up} if up is not None else None}


def test_metrics_score_the_pose_on_its_own_and_leave_out_the_zero_score_tie():
    tilt = [0.0, math.sin(math.radians(20)), math.cos(math.radians(20))]  # 20°: a wrong pose (> 8.1°)
    rows = [
        _row("a", "chair", True, 20.0, 8, [0, 0, 1], "chair"),
        _row("b", "chair", True, 10.0, 5, tilt, "chair"),
        _row("c", "chair", False, 0.0, 0, None, "bench"),     # a chair with S = 0
        _row("d", "non_chair", True, 6.0, 4, [0, 0, 1], "toilet"),
        _row("e", "non_chair", False, 0.0, 0, None, "bench"),
        _row("f", "non_chair", False, 0.0, 0, None, "box"),
    ]
    m = compute_metrics(rows)
    # Classification: TP a, b; FP d; FN c.
    assert m["operating_point"] == {"precision": 2 / 3, "recall": 2 / 3}
    assert m["intervals"]["accuracy"] == wilson_interval(4, 6)
    assert m["intervals"]["precision"] == wilson_interval(2, 3)
    # The paper's pose scoring: TP a; FP d; FN b (wrong pose) and c.
    assert (m["pose"]["true_positives"], m["pose"]["false_positives"], m["pose"]["false_negatives"]) == (1, 1, 2)
    assert m["intervals"]["pose_recall"] == wilson_interval(1, 3)
    # The pose alone: of the two chairs called chair, one is right; errors 0° and 20°.
    oc = m["pose"]["over_called_chairs"]
    assert (oc["n"], oc["right"], oc["share"]) == (2, 1, 0.5)
    assert oc["median_error_deg"] == pytest.approx(10.0) and oc["max_error_deg"] == pytest.approx(20.0)
    # PR curve: thresholds S = 6, 10, 20 only (S = 0 cannot be thresholded into recall); it ends
    # at recall 2/3, and says one chair has S = 0.
    pr = m["pr_curve"]
    assert pr["thresholds"] == [6.0, 10.0, 20.0]
    assert max(pr["recall"]) == pytest.approx(2 / 3) and pr["chairs_zero_score"] == 1 and pr["n_zero_score"] == 3
    # Categories: "bench" holds a chair and a non-chair.
    bench = m["by_category"]["bench"]
    assert bench["label"] == "mixed" and bench["n_chairs"] == 1 and bench["n"] == 2


def test_summary_text_words():
    rows = [_row("s_0001_box.ply", "chair", False, 0.0, 0), _row("x.obj", "non_chair", False, 0.0, 0, None, "box")]
    text = summary_text(compute_metrics(rows))
    assert text.startswith("objects: 2 (1 chair), errors: 0")
    assert "misclassified: s_0001_box.ply (called non-chair)" in text


def test_the_rule_is_written_with_the_settings_thresholds():
    s = Settings()
    lines = explain(s.affordance, s.decision)
    assert lines[0] == ("A trial is a correct sitting when the joint score J < 2 rad, the link score L < 0.5, the "
                        "sitting height 0.1 m < H < 1.3 m, and the head or chest and both thighs touch the object, "
                        "with at least 5 contact points on head, chest and thighs together.")
    assert lines[-1] == "It is a chair when N ≥ 1 and (S > 5 or N ≥ 4) and S > 0.1·N."
    t = s.replace(decision={"S_thr": 7.5, "N_thr": 6}, affordance={"min_seat_depth_m": 0.02, "min_back_width_m": 0.15})
    lines = explain(t.affordance, t.decision)
    assert lines[-1] == "It is a chair when N ≥ 1 and (S > 7.5 or N ≥ 6) and S > 0.1·N."
    assert "at least 2 cm inside" in lines[0]
    assert "what holds the back is at least 15 cm wide" in lines[0]
    assert "wide" not in explain(s.affordance, s.decision)[0]
    r = Settings.preset("reference")
    assert explain(r.affordance, r.decision)[-1] == "It is a chair when N ≥ 1."
