"""The sitting affordance model (paper §III-C, method sheet §6): pure functions, numpy only.

Given the agent's resultant configuration of a sitting trial, score it against the key sitting
configuration (joint score J, link rotation score L), read its sitting height H and contacts,
decide whether it is a *correct sitting*; then summarise each stable pose (N, H̄, J̄, L̄), pick the
candidate functional pose (largest N·H̄), compute its sitting quality S and decide chair or not.

Nothing here runs a simulation: every function can be checked with numbers worked out by hand.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .settings import AffordanceSettings, DecisionSettings

__all__ = ["TrialScore", "PoseScore", "joint_score", "link_score", "sitting_height", "contacts_ok",
           "score_trial", "pose_score", "select_candidate", "sitting_quality", "decide", "explain",
           "CONTACT_LINKS"]

#: Order of the contact counts in a trial record.
CONTACT_LINKS = ("head", "chest", "right_thigh", "left_thigh", "left_arm", "right_arm")


@dataclass(frozen=True)
class TrialScore:
    """Scores of one sitting trial.

    Attributes
    ----------
    J : float
        Joint angle score (rad, weighted).
    L : float
        Link rotation score (dimensionless).
    H_m : float
        Sitting height: mean world height of the thigh contacts (m); 0 without thigh contacts.
    contacts : tuple of 6 ints
        Contact points with the object per link, in ``CONTACT_LINKS`` order.
    correct : bool
        Whether the trial is a correct sitting.
    """

    J: float
    L: float
    H_m: float
    contacts: tuple[int, ...]
    correct: bool


@dataclass(frozen=True)
class PoseScore:
    """Summary of the sitting trials of one stable pose.

    Attributes
    ----------
    N : int
        Correct sittings.
    n_trials : int
        Trials run.
    H_mean_all_m : float
        Mean sitting height over all trials (0 for trials without thigh contact).
    H_mean_correct_m, J_mean, L_mean : float
        Means over the correct sittings (NaN when N = 0).
    inv_JL_sum : float
        Σ 1/(J·L) over the correct sittings (the reference's score).
    """

    N: int
    n_trials: int
    H_mean_all_m: float
    H_mean_correct_m: float
    J_mean: float
    L_mean: float
    inv_JL_sum: float


def joint_score(q_res: ArrayLike, q_key: ArrayLike, weights: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> float:
    """J = Σ w_i·|θ_res,i − θ_key,i|, with w_i tripled where θ_res,i − θ_key,i ∉ [lo_i, hi_i]."""
    d = np.asarray(q_res, float) - np.asarray(q_key, float)
    w = np.asarray(weights, float)
    outside = (d < np.asarray(lo, float)) | (d > np.asarray(hi, float))
    return float(np.sum(np.where(outside, 3.0 * w, w) * np.abs(d)))


def link_score(axes_res: ArrayLike, axes_ref: ArrayLike, weights: ArrayLike, threefold: float) -> float:
    """L = Σ w_k·(1 − z_res,k·z_key,k), with w_k tripled where the term exceeds ``threefold``.

    ``axes_res`` and ``axes_ref`` are (4, 3) unit vectors (pelvis, chest, right, left thigh).
    """
    terms = 1.0 - np.einsum("ij,ij->i", np.asarray(axes_res, float), np.asarray(axes_ref, float))
    w = np.asarray(weights, float)
    return float(np.sum(np.where(terms > threefold, 3.0 * w, w) * terms))


def sitting_height(right_thigh_z_m: float, left_thigh_z_m: float) -> float:
    """H: mean of the two thighs' mean contact heights; one thigh alone if only it touches; 0 if none."""
    vals = [z for z in (right_thigh_z_m, left_thigh_z_m) if z is not None and not math.isnan(z)]
    return float(np.mean(vals)) if vals else 0.0


def contacts_ok(counts: Sequence[int], rule: str, P_thr: int) -> bool:
    """The contact part of the correct-sitting test.

    ``counts`` = (head, chest, right thigh, left thigh, left arm, right arm) contact counts.
    "paper": (P_H + P_C)·P_LT·P_RT > 0 and P_H + P_C + P_LT + P_RT ≥ P_thr.
    "reference": P_LT·P_RT > 0 and the total with both upper arms ≥ P_thr.
    """
    head, chest, rt, lt, la, ra = (int(c) for c in counts)
    if rule == "paper":
        return (head + chest) * lt * rt > 0 and head + chest + lt + rt >= P_thr
    if rule == "reference":
        return lt * rt > 0 and head + chest + lt + rt + la + ra >= P_thr
    raise ValueError(f"unknown contact rule {rule!r}")


def seat_depth(thigh_seat_depth_m: Sequence[float | None]) -> float:
    """How far inside a seat both thighs rest: the smaller of the two thighs' depths (0 if none)."""
    vals = [d for d in thigh_seat_depth_m if d is not None and not math.isnan(d)]
    return float(min(vals)) if len(vals) == 2 else 0.0


def score_trial(joint_positions: ArrayLike, scored_axes: ArrayLike, contact_counts: Sequence[int],
                thigh_z_m: Sequence[float], s: AffordanceSettings, q_key: ArrayLike, axes_ref: ArrayLike,
                thigh_seat_depth_m: Sequence[float] = (math.inf, math.inf)) -> TrialScore:
    """Score one trial's resultant configuration against C_key.

    Parameters
    ----------
    joint_positions : (18,) float
        θ_res (rad).
    scored_axes : (4, 3) float
        World directions of the scored link axes (pelvis y, chest y, thigh x, thigh x).
    contact_counts : 6 ints
        See ``CONTACT_LINKS``.
    thigh_z_m : (float, float)
        Mean contact height of the right and left thigh (NaN where none), metres.
    q_key : (18,) float
        θ_key.
    axes_ref : (4, 3) float
        Reference link directions (see ``agent.link_reference_axes``).
    thigh_seat_depth_m : (float, float)
        How far inside the supporting top surface each thigh's contacts lie (m); checked against
        ``s.min_seat_depth_m`` when that is positive.
    """
    J = joint_score(joint_positions, q_key, s.joint_weights, s.joint_threefold_lo, s.joint_threefold_hi)
    L = link_score(scored_axes, axes_ref, s.link_weights, s.link_threefold)
    H = sitting_height(*thigh_z_m)
    counts = tuple(int(c) for c in contact_counts)
    correct = (J < s.J_thr and L < s.L_thr and s.H_min_m < H < s.H_max_m
               and contacts_ok(counts, s.contact_rule, s.P_thr)
               and (s.min_seat_depth_m <= 0 or seat_depth(thigh_seat_depth_m) >= s.min_seat_depth_m))
    return TrialScore(J=J, L=L, H_m=H, contacts=counts, correct=bool(correct))


def pose_score(scores: Iterable[TrialScore]) -> PoseScore:
    """Summarise the trials of one stable pose."""
    scores = list(scores)
    good = [t for t in scores if t.correct]
    n = len(good)
    h_all = float(np.mean([t.H_m for t in scores])) if scores else 0.0
    if n:
        h_ok = float(np.mean([t.H_m for t in good]))
        j_ok = float(np.mean([t.J for t in good]))
        l_ok = float(np.mean([t.L for t in good]))
        inv = float(sum(1.0 / max(t.J * t.L, 1e-12) for t in good))
    else:
        h_ok = j_ok = l_ok = float("nan")
        inv = 0.0
    return PoseScore(N=n, n_trials=len(scores), H_mean_all_m=h_all, H_mean_correct_m=h_ok,
                     J_mean=j_ok, L_mean=l_ok, inv_JL_sum=inv)


def ranking_value(p: PoseScore, height_mean: str) -> float:
    """N·H̄ of a pose, with H̄ over all trials or over the correct ones."""
    if p.N == 0:
        return 0.0
    h = p.H_mean_all_m if height_mean == "all_trials" else p.H_mean_correct_m
    return p.N * h


def select_candidate(pose_scores: Sequence[PoseScore | None], height_mean: str = "all_trials") -> int | None:
    """Index of the candidate functional pose: the largest N·H̄ among poses with N ≥ 1.

    Ties keep the earlier pose (discovery order).  ``None`` when no pose has a correct sitting.
    ``pose_scores`` may contain ``None`` for poses that were not evaluated.
    """
    best, best_val = None, -math.inf
    for k, p in enumerate(pose_scores):
        if p is None or p.N == 0:
            continue
        val = ranking_value(p, height_mean)
        if val > best_val:
            best, best_val = k, val
    return best


def sitting_quality(p: PoseScore | None, kind: str = "paper") -> float:
    """S_cand.  "paper": N·H̄²/(J̄·L̄) over the correct sittings; "reference": Σ 1/(J·L).  0 if N = 0."""
    if p is None or p.N == 0:
        return 0.0
    if kind == "paper":
        return float(p.N * p.H_mean_correct_m ** 2 / max(p.J_mean * p.L_mean, 1e-12))
    if kind == "reference":
        return float(p.inv_JL_sum)
    raise ValueError(f"unknown sitting quality {kind!r}")


def decide(S: float, N: int, d: DecisionSettings) -> bool:
    """Chair or not, from the candidate's sitting quality S and correct sittings N.

    "paper": ((S > S_thr) or (N ≥ N_thr)) and (S > s_thr·N).  "reference": N ≥ 1.
    """
    if N <= 0:
        return False
    if d.rule == "paper":
        return bool((S > d.S_thr or N >= d.N_thr) and S > d.s_thr * N)
    if d.rule == "reference":
        return True
    raise ValueError(f"unknown decision rule {d.rule!r}")


def explain(a: AffordanceSettings, d: DecisionSettings) -> list[str]:
    """The correct-sitting test, the candidate pose, S and the decision, as plain sentences
    with the thresholds of ``a`` and ``d`` (what a report prints next to its numbers)."""
    g = "{:g}".format
    contacts = {
        "paper": f"the head or chest and both thighs touch the object, with at least {a.P_thr} contact points "
                 "on head, chest and thighs together",
        "reference": f"both thighs touch the object, with at least {a.P_thr} contact points on head, chest, "
                     "thighs and upper arms together (no back contact needed)",
    }.get(a.contact_rule, a.contact_rule)
    sitting = (f"A trial is a correct sitting when the joint score J < {g(a.J_thr)} rad, the link score "
               f"L < {g(a.L_thr)}, the sitting height {g(a.H_min_m)} m < H < {g(a.H_max_m)} m, and {contacts}")
    if a.min_seat_depth_m > 0:
        sitting += f"; both thighs rest at least {g(a.min_seat_depth_m * 100)} cm inside the object's seat surface"
    if a.contact_margin_m > 0:
        sitting += f" (contact points counted within {g(a.contact_margin_m * 1000)} mm)"
    height = "correct sittings" if d.candidate_height_mean == "correct_trials" else "trials"
    candidate = (f"N counts a stable pose's correct sittings; the candidate functional pose is the one with "
                 f"the largest N·H̄ (H̄ the mean sitting height of its {height}).")
    quality = {"paper": "S = N·H̄²/(J̄·L̄) over the candidate's correct sittings (m²/rad)",
               "reference": "S = Σ 1/(J·L) over the candidate's correct sittings"}.get(d.quality, d.quality)
    rule = {"paper": f"It is a chair when N ≥ 1 and (S > {g(d.S_thr)} or N ≥ {d.N_thr}) and S > {g(d.s_thr)}·N.",
            "reference": "It is a chair when N ≥ 1."}.get(d.rule, d.rule)
    return [sitting + ".", candidate, f"Sitting quality {quality}.", rule]
