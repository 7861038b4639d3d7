"""Tune the decision thresholds on a labelled training set (paper §IV-C "Training").

The paper hand-tuned its sitting-model thresholds on 30 training chairs and set S_thr, N_thr,
s_thr "according to the value of S and N of the training examples".  Here that is automated:

1. every training object is simulated once (all poses, all trials: no pruning, so any
   threshold can be re-applied), keeping the raw per-trial records;
2. the affordance thresholds (J_thr, L_thr, H_min, H_max, P_thr) and the decision thresholds
   (S_thr, N_thr, s_thr) are searched on a grid, re-scoring the stored trials with the pure
   functions of :mod:`chair_imagination.affordance` (no new simulation);
3. the combination with the most training objects right (a chair must also get its functional
   pose right when its ground truth is known) wins; ties go to the combination closest to the
   paper's values.

The result is a settings file for ``classify`` / ``evaluate --settings``.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import affordance
from .._proc import safe_id
from ..agent import C_KEY, link_reference_axes
from ..settings import DEFAULT_PRESET, TRIAL_SKIPPING_SHORTCUTS, AffordanceSettings, DecisionSettings, Settings
from .metrics import pose_correct
from .results import read_results
from .run import evaluate

__all__ = ["ObjectTrials", "load_training_data", "object_trials", "candidate", "rescore", "calibrate_thresholds",
           "calibrate", "AFFORDANCE_GRID", "DECISION_GRID"]

#: Candidate values searched for the affordance thresholds (paper defaults included).
AFFORDANCE_GRID = {
    "J_thr": (1.5, 2.0, 2.5, 3.0),
    "L_thr": (0.3, 0.5, 0.7),
    "H_min_m": (0.1, 0.2, 0.3),
    "H_max_m": (1.0, 1.3),
    "P_thr": (3, 5, 8),
}
#: Candidate values of the decision thresholds; S_thr also tries the training objects' S values.
DECISION_GRID = {
    "S_thr": (0.5, 1.0, 2.0, 3.0, 5.0, 7.5, 10.0, 15.0, 20.0, 30.0),
    "N_thr": tuple(range(1, 21)) + (25, 30, 40, 55),
    "s_thr": (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0),
}


@dataclass
class ObjectTrials:
    """One training object's raw trials and what is known about it."""

    file: str
    label: str
    up_true: np.ndarray | None
    pose_up: list            # up_in_mesh_frame per stable pose
    pose_index: np.ndarray   # (t,) pose of each trial
    joint_positions: np.ndarray
    scored_axes: np.ndarray
    contact_counts: np.ndarray
    thigh_z: np.ndarray
    n_poses: int
    thigh_seat_depth: np.ndarray | None = None
    back_width: np.ndarray | None = None
    seat_width: np.ndarray | None = None
    seat_hole_radius: np.ndarray | None = None
    seat_hollow_depth: np.ndarray | None = None


def load_training_data(run_dir: Path) -> list[ObjectTrials]:
    """Pair each results line with its trial file; objects that failed are left out."""
    out = []
    for row in read_results(run_dir):
        o = object_trials(run_dir, row)
        if o is not None:
            out.append(o)
    return out


def object_trials(run_dir: Path, row: dict) -> ObjectTrials | None:
    """One result line's stored trials (``run_dir/trials/<id>.npz``), or None when the object
    failed or its trial file is missing."""
    if row.get("error"):
        return None
    path = Path(run_dir) / "trials" / (safe_id(row["file"]) + ".npz")
    if not path.exists():
        return None
    with np.load(path) as d:
        return ObjectTrials(
            file=row["file"], label=row["label"],
            up_true=np.asarray(row["up_true"]) if row.get("up_true") else None,
            pose_up=[p["up_in_mesh_frame"] for p in row["stable_poses"]],
            pose_index=d["pose_index"], joint_positions=d["joint_positions"], scored_axes=d["scored_axes"],
            contact_counts=d["contact_counts"], thigh_z=d["thigh_z"], n_poses=int(d["n_poses"]),
            thigh_seat_depth=d["thigh_seat_depth"] if "thigh_seat_depth" in d.files else None,
            back_width=d["back_width"] if "back_width" in d.files else None,
            seat_width=d["seat_width"] if "seat_width" in d.files else None,
            seat_hole_radius=d["seat_hole_radius"] if "seat_hole_radius" in d.files else None,
            seat_hollow_depth=d["seat_hollow_depth"] if "seat_hollow_depth" in d.files else None)


def _trial_arrays(o: ObjectTrials, a: AffordanceSettings, axes_ref: np.ndarray):
    """J, L, H (the threshold-free scores) and the contact counts of every trial of an object."""
    J = affordance.joint_scores(o.joint_positions, C_KEY, a.joint_weights, a.joint_threefold_lo, a.joint_threefold_hi)
    L = affordance.link_scores(o.scored_axes, axes_ref, a.link_weights, a.link_threefold)
    H = affordance.sitting_heights(o.thigh_z)
    return J, L, H, o.contact_counts


def correct_trials(o: ObjectTrials, a: AffordanceSettings, arrays) -> np.ndarray:
    """Which of an object's trials (t,) are correct sittings under ``a``, from its ``arrays``
    (:func:`_trial_arrays`) and the seat and back measures stored with the trials."""
    J, L, H, c = arrays
    return affordance.correct_sittings(J, L, H, c, a, o.thigh_seat_depth, o.back_width, o.seat_width,
                                       o.seat_hole_radius, o.seat_hollow_depth)


def candidate(o: ObjectTrials, a: AffordanceSettings, d: DecisionSettings | None = None,
              axes_ref=None, arrays=None) -> tuple[int | None, int, float]:
    """(candidate pose index or None, N_cand, S_cand) of an object under affordance settings ``a``
    and the candidate ranking and sitting quality of ``d`` (default: the paper's), by the
    pipeline's rules (:mod:`chair_imagination.affordance`) over the stored trials."""
    d = DecisionSettings() if d is None else d
    axes_ref = link_reference_axes(a.link_reference) if axes_ref is None else axes_ref
    arrays = arrays if arrays is not None else _trial_arrays(o, a, axes_ref)
    J, L, H, _ = arrays
    correct = correct_trials(o, a, arrays)
    scores = []
    for k in range(o.n_poses):
        m = o.pose_index == k
        scores.append(affordance.summarise_pose(J[m], L[m], H[m], correct[m]) if m.any() else None)
    cand = affordance.select_candidate(scores, d.candidate_height_mean, d.candidate_height_power)
    if cand is None:
        return None, 0, 0.0
    p = scores[cand]
    return cand, p.N, affordance.sitting_quality(p, d.quality)


def rescore(o: ObjectTrials, a: AffordanceSettings, d: DecisionSettings | None = None, axes_ref=None, arrays=None):
    """(N_cand, S_cand, pose_ok) of an object under ``a`` and ``d`` (see :func:`candidate`)."""
    cand, N, S = candidate(o, a, d, axes_ref, arrays)
    if cand is None:
        return 0, 0.0, False
    ok = o.up_true is None or pose_correct(o.pose_up[cand], o.up_true)
    return N, S, ok


def calibrate_thresholds(objects: list[ObjectTrials], base: Settings,
                         affordance_grid: dict | None = None, decision_grid: dict | None = None):
    """Search the grids; return (best Settings, report dict)."""
    ag = AFFORDANCE_GRID if affordance_grid is None else affordance_grid
    dg = DECISION_GRID if decision_grid is None else decision_grid
    a0, d0 = base.affordance, base.decision
    axes_ref = link_reference_axes(a0.link_reference)
    labels = np.array([o.label == "chair" for o in objects])
    base_arrays = [_trial_arrays(o, a0, axes_ref) for o in objects]  # J, L, H do not depend on thresholds

    def distance(params: dict) -> float:
        return sum(abs(float(v) - float(getattr(a0, k))) / (abs(float(getattr(a0, k))) + 1.0)
                   for k, v in params.items())

    best = None
    for values in itertools.product(*ag.values()):
        a = AffordanceSettings(**{**_fields(a0), **dict(zip(ag, values))})
        per = [rescore(o, a, d0, axes_ref, arr) for o, arr in zip(objects, base_arrays)]
        N = np.array([p[0] for p in per])
        S = np.array([p[1] for p in per])
        pose_ok = np.array([p[2] for p in per])
        s_values = np.array(sorted(set(dg["S_thr"]) | {float(x) for x in S if x > 0}))
        n_values = np.array(dg["N_thr"])
        r_values = np.array(dg["s_thr"])
        # All decision thresholds at once: axes (S_thr, N_thr, s_thr, object).
        chair = affordance.decide_all(S[None, None, None, :], N[None, None, None, :], d0.rule,
                                      s_values[:, None, None, None], n_values[None, :, None, None],
                                      r_values[None, None, :, None], d0.min_N_for_S)
        right = np.where(labels, chair & pose_ok, ~chair)
        n_right = right.sum(axis=-1)
        # Among the best, the closest to the base values (relative distance, summed).
        def rel(v, ref):
            return np.abs(v - float(ref)) / (abs(float(ref)) + 1.0)

        dist = (distance(dict(zip(ag, values)))
                + rel(s_values, d0.S_thr)[:, None, None] + rel(n_values, d0.N_thr)[None, :, None]
                + rel(r_values, d0.s_thr)[None, None, :])
        top = n_right.max()
        masked = np.where(n_right == top, dist, np.inf)
        idx = np.unravel_index(int(np.argmin(masked)), masked.shape)
        params = {**dict(zip(ag, values)), "S_thr": float(s_values[idx[0]]), "N_thr": int(n_values[idx[1]]),
                  "s_thr": float(r_values[idx[2]])}
        key = (int(top), -float(masked[idx]))
        if best is None or key > best[0]:
            best = (key, params, right[idx])
    (n_right, _), params, right = best
    tuned = base.replace(affordance={k: params[k] for k in ag}, decision={k: params[k] for k in dg})
    before = _score(objects, base, labels, axes_ref, base_arrays)
    report = {"n_objects": len(objects), "n_chairs": int(labels.sum()), "right_before": before,
              "right_after": n_right, "accuracy_after": n_right / max(len(objects), 1), "params": params,
              "wrong_after": [o.file for o, r in zip(objects, right) if not r]}
    return tuned, report


def _score(objects, s: Settings, labels, axes_ref, arrays) -> int:
    right = 0
    for o, lab, arr in zip(objects, labels, arrays):
        N, S, ok = rescore(o, s.affordance, s.decision, axes_ref, arr)
        chair = affordance.decide(S, N, s.decision)
        right += int((chair and ok) if lab else not chair)
    return right


def _fields(dc) -> dict:
    return {k: getattr(dc, k) for k in dc.__dataclass_fields__}


def calibrate(trainset, out_settings: Path, base: Settings | None = None, *, work_dir: Path | None = None,
              workers: int = 1, progress: bool = False) -> dict:
    """Simulate the training set once, tune the thresholds, write ``out_settings`` (TOML)."""
    base = base or Settings.preset(DEFAULT_PRESET)
    # Every pose and trial is needed to re-score under other thresholds: no pruning shortcuts.
    sim = base.replace(sitting=dict.fromkeys(TRIAL_SKIPPING_SHORTCUTS, False))
    work = Path(work_dir) if work_dir else Path(str(out_settings) + ".work")
    evaluate(trainset, work, sim, workers=workers, progress=progress, save_trial_scores=True)
    objects = load_training_data(work)
    tuned, report = calibrate_thresholds(objects, base)
    tuned = tuned.replace(preset_name=base.preset_name)
    Path(out_settings).write_text(
        f"# calibrated by chair-imagination calibrate on {trainset}\n"
        f"# {report['right_after']}/{report['n_objects']} training objects right "
        f"(before: {report['right_before']})\n" + tuned.to_toml())
    (work / "calibration.json").write_text(json.dumps(report, indent=1))
    return report
