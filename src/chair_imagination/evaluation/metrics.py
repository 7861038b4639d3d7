"""Evaluation metrics over a labelled set (pure functions over result rows; scikit-learn).

A *result row* is a ``classify --json`` object plus ``label`` ("chair"/"non_chair"),
``category`` and, where known, ``up_true`` (the ground-truth up vector in the mesh frame).  Rows
with an ``error`` count as non-chair verdicts with sitting quality 0 (a careful user gets no
chair out of them) and are also reported separately.

Functional-pose scoring follows the paper (§IV): a pose is right iff 1 − v_pred·v_true ≤ 0.01;
a false positive is a non-chair called chair; a false negative is a chair called non-chair or
given a wrong functional pose.  That precision mostly repeats the classification's (a non-chair
called chair is a pose false positive whatever its pose), so the pose is also scored on its own:
over the chairs called chair, the share whose pose is right and the angle between the predicted
and the true up vector.  Shares carry 95 % Wilson intervals (a set may hold five chairs).
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["POSE_TOLERANCE", "SEAT_KINDS", "pose_correct", "pose_error_deg", "wilson_interval", "compute_metrics",
           "pose_metrics", "category_metrics", "seat_kind_metrics"]

#: The verdict's ``seat_kind`` values, in the order of the confusion matrix.
SEAT_KINDS = ("back", "backless", "none")

#: The paper's functional-pose criterion: 1 − v_pred·v_true ≤ 0.01 (about 8.1°).
POSE_TOLERANCE = 0.01


def pose_correct(up_pred: ArrayLike | None, up_true: ArrayLike | None, tol: float = POSE_TOLERANCE) -> bool:
    """Whether a predicted up vector (mesh frame) matches the ground truth by the paper's rule."""
    if up_pred is None or up_true is None:
        return False
    a = np.asarray(up_pred, float)
    b = np.asarray(up_true, float)
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    return bool(1.0 - float(a @ b) <= tol)


def pose_error_deg(up_pred: ArrayLike | None, up_true: ArrayLike | None) -> float | None:
    """Angle between a predicted and the true up vector (degrees), or None where one is missing."""
    if up_pred is None or up_true is None:
        return None
    a = np.asarray(up_pred, float)
    b = np.asarray(up_true, float)
    c = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> list[float] | None:
    """Wilson score interval [low, high] of a share ``successes / n`` (None when n = 0)."""
    if n <= 0:
        return None
    from scipy.stats import binomtest

    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return [float(ci.low), float(ci.high)]


def compute_metrics(rows: list[dict]) -> dict:
    """All metrics of an evaluation run (see module docstring).

    Returns a JSON-ready dict: counts, accuracy, precision, recall, F1, average precision,
    confusion matrix, per-category accuracy, functional-pose precision/recall, time statistics.
    """
    from sklearn.metrics import (accuracy_score, average_precision_score, confusion_matrix,
                                 f1_score, precision_recall_curve, precision_score, recall_score)

    rows = [r for r in rows if r.get("label") in ("chair", "non_chair")]
    n = len(rows)
    out: dict = {"n_objects": n, "n_errors": sum(1 for r in rows if r.get("error"))}
    if n == 0:
        return out
    y_true = np.array([r["label"] == "chair" for r in rows])
    y_pred = np.array([bool(r.get("is_chair")) and not r.get("error") for r in rows])
    score = np.array([float(r.get("sitting_quality") or 0.0) if not r.get("error") else 0.0 for r in rows])

    tp_c, fp_c, fn_c = (int((y_true & y_pred).sum()), int((~y_true & y_pred).sum()),
                        int((y_true & ~y_pred).sum()))
    out.update({
        "n_chairs": int(y_true.sum()), "n_non_chairs": int((~y_true).sum()),
        "operating_point": {"precision": tp_c / (tp_c + fp_c) if tp_c + fp_c else None,
                            "recall": tp_c / (tp_c + fn_c) if tp_c + fn_c else None},
        "accuracy": float(accuracy_score(y_true, y_pred)),
        "precision": float(precision_score(y_true, y_pred, zero_division=0)),
        "recall": float(recall_score(y_true, y_pred, zero_division=0)),
        "f1": float(f1_score(y_true, y_pred, zero_division=0)),
        "confusion": {"labels": ["non_chair", "chair"],
                      "matrix": confusion_matrix(y_true, y_pred, labels=[False, True]).tolist()},
    })
    if 0 < y_true.sum() < n:
        out["average_precision"] = float(average_precision_score(y_true, score))
        p, r, thr = precision_recall_curve(y_true, score)
        # Objects with S = 0 (no correct sitting) are never called chair: no threshold on S can
        # recall them, so the curve's point at threshold 0 is left out (it joins the curve to
        # recall 1 at the base rate with a vertical drop that no decision rule reaches).
        keep = np.r_[thr > 0, True]
        zero = score <= 0
        out["pr_curve"] = {"precision": p[keep].tolist(), "recall": r[keep].tolist(),
                           "thresholds": thr[thr > 0].tolist(),
                           "n_zero_score": int(zero.sum()), "chairs_zero_score": int((zero & y_true).sum())}
    else:
        out["average_precision"] = None

    out["pose"] = pose_metrics(rows, y_true, y_pred)
    tp, fp, fn = (out["pose"][k] for k in ("true_positives", "false_positives", "false_negatives"))
    n_right = int((y_true == y_pred).sum())
    out["intervals"] = {"confidence": 0.95, "method": "wilson",
                        "accuracy": wilson_interval(n_right, n),
                        "precision": wilson_interval(tp_c, tp_c + fp_c),
                        "recall": wilson_interval(tp_c, tp_c + fn_c),
                        "pose_precision": wilson_interval(tp, tp + fp),
                        "pose_recall": wilson_interval(tp, tp + fn)}

    out["by_category"] = category_metrics(rows, y_true, y_pred)
    out["misclassified"] = [{"file": r["file"], "label": r["label"], "category": r.get("category"),
                             "is_chair": bool(pr), "sitting_quality": s, "error": r.get("error")}
                            for r, t, pr, s in zip(rows, y_true, y_pred, score) if t != pr]

    kinds = seat_kind_metrics(rows)
    if kinds is not None:
        out["seat_kind"] = kinds

    times = np.array([float((r.get("timings_s") or {}).get("total", math.nan)) for r in rows])
    times = times[np.isfinite(times)]
    if len(times):
        out["time_s"] = {"median": float(np.median(times)), "p90": float(np.percentile(times, 90)),
                         "mean": float(times.mean()), "max": float(times.max()), "sum": float(times.sum())}
    return out


def pose_metrics(rows: list[dict], y_true: np.ndarray, y_pred: np.ndarray) -> dict:
    """Functional pose the paper's way (rows whose ground-truth up vector is known count), and
    on its own over the chairs called chair (see module docstring)."""
    tp = fp = fn = 0
    wrong_pose = []
    for r, t, pr in zip(rows, y_true, y_pred):
        if t and r.get("up_true") is None:
            continue
        if pr and not t:
            fp += 1
        elif t and pr:
            fpose = r.get("functional_pose") or {}
            if pose_correct(fpose.get("up_in_mesh_frame"), r["up_true"]):
                tp += 1
            else:
                fn += 1
                wrong_pose.append(r["file"])
        elif t and not pr:
            fn += 1
    called = [((r.get("functional_pose") or {}).get("up_in_mesh_frame"), r["up_true"])
              for r, t, pr in zip(rows, y_true, y_pred) if t and pr and r.get("up_true") is not None]
    right = sum(pose_correct(up, truth) for up, truth in called)
    # A chair called chair without a pose (none in a verdict) counts as 180° off.
    errors = [e if e is not None else 180.0 for e in (pose_error_deg(up, truth) for up, truth in called)]
    return {"true_positives": tp, "false_positives": fp, "false_negatives": fn,
                   "precision": tp / (tp + fp) if tp + fp else None,
                   "recall": tp / (tp + fn) if tp + fn else None,
                   "wrong_pose": wrong_pose,
                   "over_called_chairs": {
                       "n": len(called), "right": right, "share": right / len(called) if called else None,
                       "interval": wilson_interval(right, len(called)),
                       "median_error_deg": float(np.median(errors)) if errors else None,
                       "max_error_deg": float(np.max(errors)) if errors else None}}


def category_metrics(rows: list[dict], y_true: np.ndarray, y_pred: np.ndarray) -> dict:
    """Per category: n, right, called chair, chairs, label ("mixed" when it holds both), accuracy."""
    by_cat: dict = defaultdict(lambda: {"n": 0, "correct": 0, "called_chair": 0, "n_chairs": 0, "label": None})
    for r, t, pr in zip(rows, y_true, y_pred):
        c = by_cat[r.get("category") or "?"]
        c["n"] += 1
        c["correct"] += int(t == pr)
        c["called_chair"] += int(pr)
        c["n_chairs"] += int(t)
        # "mixed": a category holding both labels (its n_chairs says how many are chairs).
        c["label"] = r["label"] if c["label"] in (None, r["label"]) else "mixed"
    return {k: {**v, "accuracy": v["correct"] / v["n"]} for k, v in sorted(by_cat.items())}


def seat_kind_metrics(rows: list[dict]) -> dict | None:
    """Seat kind (back / backless / none) against the labels' ``seat_kind``, over the rows that
    have one (an error counts as "none"): confusion matrix (rows: truth, columns: verdict, in
    ``SEAT_KINDS`` order), accuracy, per-kind precision and recall, and the "sittable" (back
    or backless) precision and recall.  None when no row is labelled."""
    from sklearn.metrics import confusion_matrix, precision_recall_fscore_support

    have = [r for r in rows if r.get("seat_kind") in SEAT_KINDS]
    if not have:
        return None
    truth = [r["seat_kind"] for r in have]
    pred = [("none" if r.get("error") else r.get("verdict_seat_kind", "none")) for r in have]
    m = confusion_matrix(truth, pred, labels=list(SEAT_KINDS))
    p, rc, _, support = precision_recall_fscore_support(truth, pred, labels=list(SEAT_KINDS), zero_division=0)
    t_sit = np.array([k != "none" for k in truth])
    p_sit = np.array([k != "none" for k in pred])
    tp = int((t_sit & p_sit).sum())
    return {"labels": list(SEAT_KINDS), "matrix": m.tolist(), "n": len(have),
            "accuracy": float(np.trace(m) / m.sum()),
            "per_kind": {k: {"precision": float(p[i]), "recall": float(rc[i]), "n": int(support[i])}
                         for i, k in enumerate(SEAT_KINDS)},
            "sittable": {"precision": tp / int(p_sit.sum()) if p_sit.any() else None,
                         "recall": tp / int(t_sit.sum()) if t_sit.any() else None}}
