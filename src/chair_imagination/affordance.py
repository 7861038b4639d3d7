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
           "joint_scores", "link_scores", "sitting_heights", "contacts_ok_all", "seat_depths", "correct_sittings",
           "summarise_pose", "decide_all", "back_touched", "CONTACT_LINKS"]

#: Order of the contact counts in a trial record.  The last two are the upper-arm contacts that
#: push the body forward, from behind (records of the first six only read them as 0).
CONTACT_LINKS = ("head", "chest", "right_thigh", "left_thigh", "left_arm", "right_arm",
                 "left_arm_behind", "right_arm_behind")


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
    contacts : tuple of 8 ints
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


# ---------------------------------------------------------------------- trials, vectorised
# One implementation of every rule, over arrays of trials (the pipeline scores one pose's
# trials at a time, ``calibrate`` re-scores thousands); the scalar functions below call these
# with one row.


def joint_scores(q_res: ArrayLike, q_key: ArrayLike, weights: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> np.ndarray:
    """J (n,) of joint angles ``q_res`` (n, 18) rad: Σ w_i·|θ_res,i − θ_key,i|, with w_i tripled
    where θ_res,i − θ_key,i ∉ [lo_i, hi_i]."""
    d = np.asarray(q_res, float) - np.asarray(q_key, float)[None, :]
    w = np.asarray(weights, float)
    outside = (d < np.asarray(lo, float)) | (d > np.asarray(hi, float))
    return np.sum(np.where(outside, 3.0 * w, w) * np.abs(d), axis=1)


def link_scores(axes_res: ArrayLike, axes_ref: ArrayLike, weights: ArrayLike, threefold: float) -> np.ndarray:
    """L (n,) of scored link axes ``axes_res`` (n, 4, 3) (pelvis, chest, right, left thigh;
    unit vectors) against ``axes_ref`` (4, 3): Σ w_k·(1 − z_res,k·z_key,k), with w_k tripled
    where the term exceeds ``threefold``."""
    terms = 1.0 - np.einsum("tij,ij->ti", np.asarray(axes_res, float), np.asarray(axes_ref, float))
    w = np.asarray(weights, float)
    return np.sum(np.where(terms > threefold, 3.0 * w, w) * terms, axis=1)


def sitting_heights(thigh_z_m: ArrayLike) -> np.ndarray:
    """H (n,) m from the two thighs' mean contact heights (n, 2) (NaN where a thigh does not
    touch): their mean, the one thigh that touches, or 0."""
    z = np.asarray(thigh_z_m, float).reshape(-1, 2)
    have = ~np.isnan(z)
    both = (z[:, 0] + z[:, 1]) / 2.0
    one = np.where(have[:, 0], z[:, 0], np.where(have[:, 1], z[:, 1], 0.0))
    return np.where(have.all(axis=1), both, one)


def _count_columns(counts: ArrayLike) -> list[np.ndarray]:
    """The 8 columns of counts (n, 6) or (n, 8) in ``CONTACT_LINKS`` order (absent ones 0)."""
    c = np.asarray(counts, np.int64)
    c = c.reshape(-1, c.shape[-1] if c.ndim and c.shape[-1] in (6, 8) else 6)
    if c.shape[1] == 6:
        c = np.concatenate([c, np.zeros((len(c), 2), np.int64)], axis=1)
    return [c[:, k] for k in range(8)]


def contacts_ok_all(counts: ArrayLike, rule: str, P_thr: int) -> np.ndarray:
    """The contact part of the correct-sitting test for counts (n, 8) or (n, 6) in
    ``CONTACT_LINKS`` order.  "paper": (P_H + P_C)·P_LT·P_RT > 0 and P_H + P_C + P_LT + P_RT ≥
    P_thr.  "reference": P_LT·P_RT > 0 and the total with both upper arms ≥ P_thr.  "back": as
    "paper", with the upper arms' contacts that push the body forward (an arm against the
    backrest, where it meets the back before the chest) counted with the head and chest."""
    head, chest, rt, lt, la, ra, lab, rab = _count_columns(counts)
    if rule == "paper":
        return ((head + chest) * lt * rt > 0) & (head + chest + lt + rt >= P_thr)
    if rule == "reference":
        return (lt * rt > 0) & (head + chest + lt + rt + la + ra >= P_thr)
    if rule == "back":
        back = head + chest + lab + rab
        return (back * lt * rt > 0) & (back + lt + rt >= P_thr)
    raise ValueError(f"unknown contact rule {rule!r}")


def back_touched(counts: ArrayLike, rule: str) -> bool:
    """Whether the object touches the body's back under ``rule``: the head or chest, and with
    "back" also an upper arm pushed forward (one trial's counts, ``CONTACT_LINKS`` order)."""
    back = int(counts[0]) + int(counts[1])
    if rule == "back":
        back += sum(int(v) for v in counts[6:8])  # absent (0) in six-count records
    return back > 0


def seat_depths(thigh_seat_depth_m: ArrayLike) -> np.ndarray:
    """How far inside a seat both thighs rest (n,) m: the smaller of the two depths (n, 2), 0
    where a thigh's depth is unknown (NaN)."""
    d = np.asarray(thigh_seat_depth_m, float).reshape(-1, 2)
    known = ~np.isnan(d)
    return np.where(known.all(axis=1), np.min(np.where(known, d, 0.0), axis=1), 0.0)


def correct_sittings(J: np.ndarray, L: np.ndarray, H_m: np.ndarray, counts: ArrayLike, s: AffordanceSettings,
                     thigh_seat_depth_m: ArrayLike | None = None, back_width_m: ArrayLike | None = None,
                     seat_width_m: ArrayLike | None = None, seat_hole_radius_m: ArrayLike | None = None,
                     seat_hollow_depth_m: ArrayLike | None = None) -> np.ndarray:
    """Which trials (n,) are correct sittings: J < J_thr, L < L_thr, H_min < H < H_max, the
    contact rule, (when ``s.min_seat_depth_m`` > 0) both thighs that far inside the seat, and
    (when ``s.min_back_width_m`` > 0) the back held by something at least that wide (``back_width_m``
    (n,); NaN, no back contact, is left to the contact rule), and (when ``s.min_seat_width_m`` > 0)
    a seat at least that wide under the thighs (``seat_width_m`` (n,); NaN, no thigh contact or no
    facing, is left to the other tests), and (when ``s.max_high_seat_width_m`` > 0) above
    ``s.high_seat_height_m`` a seat no wider than that (the same ``seat_width_m``), and (when
    ``s.max_seat_hole_radius_m`` > 0) no hole at least that big in radius under the hips
    (``seat_hole_radius_m`` (n,); NaN, no thigh contact, is left to the other tests), and (when
    ``s.max_seat_hollow_depth_m`` > 0) no closed hollow at least that deep under a lid under the
    hips (``seat_hollow_depth_m`` (n,), the same way).  The "back" rule's arms count only at
    sitting heights within ``s.arm_back_height_m``.  When ``s.wide_back_m`` > 0, a head or chest
    contact on a piece at least that wide (``back_width_m``) and both thighs touching pass the
    contact test whatever the count."""
    H_m = np.asarray(H_m, float)
    contacts = contacts_ok_all(counts, s.contact_rule, s.P_thr)
    if s.contact_rule == "back":
        lo, hi = s.arm_back_height_m
        contacts = contacts_ok_all(counts, "paper", s.P_thr) | (contacts & (H_m > lo) & (H_m < hi))
    if s.wide_back_m > 0 and back_width_m is not None:
        wide = np.asarray(back_width_m, float).reshape(-1) >= s.wide_back_m  # NaN (no back contact): False
        contacts = contacts | (contacts_ok_all(counts, "paper", 0) & wide)  # the paper's back test, no count
    ok = (J < s.J_thr) & (L < s.L_thr) & (H_m > s.H_min_m) & (H_m < s.H_max_m) & contacts
    if s.min_seat_depth_m > 0 and thigh_seat_depth_m is not None:
        ok &= seat_depths(thigh_seat_depth_m) >= s.min_seat_depth_m
    if s.min_back_width_m > 0 and back_width_m is not None:
        ok &= ~(np.asarray(back_width_m, float).reshape(-1) < s.min_back_width_m)
    if s.min_seat_width_m > 0 and seat_width_m is not None:
        ok &= ~(np.asarray(seat_width_m, float).reshape(-1) < s.min_seat_width_m)
    if s.max_high_seat_width_m > 0 and seat_width_m is not None:
        wide = np.asarray(seat_width_m, float).reshape(-1) > s.max_high_seat_width_m
        ok &= ~(wide & (H_m > s.high_seat_height_m))
    if s.max_seat_hole_radius_m > 0 and seat_hole_radius_m is not None:
        ok &= ~(np.asarray(seat_hole_radius_m, float).reshape(-1) >= s.max_seat_hole_radius_m)
    if s.max_seat_hollow_depth_m > 0 and seat_hollow_depth_m is not None:
        ok &= ~(np.asarray(seat_hollow_depth_m, float).reshape(-1) >= s.max_seat_hollow_depth_m)
    return ok


def summarise_pose(J: np.ndarray, L: np.ndarray, H_m: np.ndarray, correct: np.ndarray) -> PoseScore:
    """N, H̄, J̄, L̄ and Σ 1/(J·L) of one pose's trials (arrays (n,))."""
    correct = np.asarray(correct, bool)
    n = int(correct.sum())
    h_all = float(np.mean(H_m)) if len(H_m) else 0.0
    if n:
        g_J, g_L = np.asarray(J)[correct], np.asarray(L)[correct]
        h_ok = float(np.mean(np.asarray(H_m)[correct]))
        j_ok = float(np.mean(g_J))
        l_ok = float(np.mean(g_L))
        # In trial order, as a Python sum: the same S whichever caller summarises.
        inv = float(sum(1.0 / max(j * l, 1e-12) for j, l in zip(g_J.tolist(), g_L.tolist())))
    else:
        h_ok = j_ok = l_ok = float("nan")
        inv = 0.0
    return PoseScore(N=n, n_trials=len(H_m), H_mean_all_m=h_all, H_mean_correct_m=h_ok,
                     J_mean=j_ok, L_mean=l_ok, inv_JL_sum=inv)


# ---------------------------------------------------------------------- one trial
def joint_score(q_res: ArrayLike, q_key: ArrayLike, weights: ArrayLike, lo: ArrayLike, hi: ArrayLike) -> float:
    """J of one trial (see :func:`joint_scores`)."""
    return float(joint_scores(np.asarray(q_res, float)[None, :], q_key, weights, lo, hi)[0])


def link_score(axes_res: ArrayLike, axes_ref: ArrayLike, weights: ArrayLike, threefold: float) -> float:
    """L of one trial; ``axes_res`` (4, 3) (see :func:`link_scores`, which it equals to the bit:
    the four terms are summed in the same order).  Written for one trial because the sitting
    loop's tumble check calls it every few steps."""
    terms = (1.0 - np.einsum("ij,ij->i", np.asarray(axes_res, float), np.asarray(axes_ref, float))).tolist()
    return float(sum((3.0 * w if t > threefold else w) * t for t, w in zip(terms, np.asarray(weights, float).tolist())))


def _float_or_nan(v) -> float:
    """A record's measure as a float, None (not measured) as NaN."""
    return math.nan if v is None else float(v)


def sitting_height(right_thigh_z_m: float | None, left_thigh_z_m: float | None) -> float:
    """H of one trial (see :func:`sitting_heights`; None counts as no contact)."""
    z = [_float_or_nan(v) for v in (right_thigh_z_m, left_thigh_z_m)]
    return float(sitting_heights([z])[0])


def contacts_ok(counts: Sequence[int], rule: str, P_thr: int) -> bool:
    """The contact test of one trial (see :func:`contacts_ok_all`)."""
    return bool(contacts_ok_all([list(counts)], rule, P_thr)[0])


def seat_depth(thigh_seat_depth_m: Sequence[float | None]) -> float:
    """Seat depth of one trial (see :func:`seat_depths`; None counts as unknown)."""
    d = [_float_or_nan(v) for v in thigh_seat_depth_m]
    return float(seat_depths([d])[0])


def score_trial(joint_positions: ArrayLike, scored_axes: ArrayLike, contact_counts: Sequence[int],
                thigh_z_m: Sequence[float], s: AffordanceSettings, q_key: ArrayLike, axes_ref: ArrayLike,
                thigh_seat_depth_m: Sequence[float] = (math.inf, math.inf),
                back_width_m: float = math.nan, seat_width_m: float = math.nan,
                seat_hole_radius_m: float = math.nan, seat_hollow_depth_m: float = math.nan) -> TrialScore:
    """Score one trial's resultant configuration against C_key.

    Parameters
    ----------
    joint_positions : (18,) float
        θ_res (rad).
    scored_axes : (4, 3) float
        World directions of the scored link axes (pelvis y, chest y, thigh x, thigh x).
    contact_counts : 8 (or 6) ints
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
    back_width_m : float
        The object's width behind the back contacts (m; NaN: none); checked against
        ``s.min_back_width_m`` when that is positive.
    seat_width_m : float
        The seat's width under the thighs (m; NaN: unknown); checked against
        ``s.min_seat_width_m`` and ``s.max_high_seat_width_m`` when they are positive.
    seat_hole_radius_m : float
        The radius of the hole under the hips (m; 0: none; NaN: unknown); checked against
        ``s.max_seat_hole_radius_m`` when that is positive.
    seat_hollow_depth_m : float
        The depth of the closed hollow under a lid under the hips (m; 0: none; NaN: unknown);
        checked against ``s.max_seat_hollow_depth_m`` when that is positive.
    """
    J = joint_score(joint_positions, q_key, s.joint_weights, s.joint_threefold_lo, s.joint_threefold_hi)
    L = link_score(scored_axes, axes_ref, s.link_weights, s.link_threefold)
    H = sitting_height(*thigh_z_m)
    counts = tuple(int(c) for c in contact_counts)
    depth = [_float_or_nan(v) for v in thigh_seat_depth_m]
    correct = correct_sittings(np.array([J]), np.array([L]), np.array([H]), [counts], s, [depth],
                               [_float_or_nan(back_width_m)], [_float_or_nan(seat_width_m)],
                               [_float_or_nan(seat_hole_radius_m)], [_float_or_nan(seat_hollow_depth_m)])[0]
    return TrialScore(J=J, L=L, H_m=H, contacts=counts, correct=bool(correct))


def pose_score(scores: Iterable[TrialScore]) -> PoseScore:
    """Summarise the trials of one stable pose (see :func:`summarise_pose`)."""
    scores = list(scores)
    return summarise_pose(np.array([t.J for t in scores], float), np.array([t.L for t in scores], float),
                          np.array([t.H_m for t in scores], float), np.array([t.correct for t in scores], bool))


def ranking_value(p: PoseScore, height_mean: str, height_power: float = 1.0) -> float:
    """N·H̄^p of a pose (m^p), with H̄ over all trials or over the correct ones."""
    if p.N == 0:
        return 0.0
    h = p.H_mean_all_m if height_mean == "all_trials" else p.H_mean_correct_m
    return p.N * h ** height_power


def select_candidate(pose_scores: Sequence[PoseScore | None], height_mean: str = "all_trials",
                     height_power: float = 1.0) -> int | None:
    """Index of the candidate functional pose: the largest N·H̄^p among poses with N ≥ 1 (the
    paper: p = 1).

    Ties keep the earlier pose (discovery order).  ``None`` when no pose has a correct sitting.
    ``pose_scores`` may contain ``None`` for poses that were not evaluated.
    """
    best, best_val = None, -math.inf
    for k, p in enumerate(pose_scores):
        if p is None or p.N == 0:
            continue
        val = ranking_value(p, height_mean, height_power)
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


def decide_all(S: ArrayLike, N: ArrayLike, rule: str, S_thr: ArrayLike, N_thr: ArrayLike,
               s_thr: ArrayLike, min_N_for_S: ArrayLike = 1) -> np.ndarray:
    """Chair or not for arrays of S and N under arrays of thresholds (numpy broadcasting; the
    threshold search of ``calibrate`` decides every object under every grid point at once).

    "paper": N ≥ 1 and ((S > S_thr and N ≥ min_N_for_S) or (N ≥ N_thr)) and (S > s_thr·N)
    (the paper's min_N_for_S is 1).  "reference": N ≥ 1.
    """
    S, N = np.asarray(S, float), np.asarray(N)
    if rule == "paper":
        by_quality = (S > np.asarray(S_thr)) & (N >= np.asarray(min_N_for_S))
        return (N > 0) & (by_quality | (N >= np.asarray(N_thr))) & (S > np.asarray(s_thr) * N)
    if rule == "reference":
        return np.broadcast_to(N > 0, np.broadcast_shapes(S.shape, N.shape, np.shape(S_thr), np.shape(N_thr),
                                                          np.shape(s_thr))).copy()
    raise ValueError(f"unknown decision rule {rule!r}")


def decide(S: float, N: int, d: DecisionSettings) -> bool:
    """Chair or not, from the candidate's sitting quality S and correct sittings N (see
    :func:`decide_all`)."""
    return bool(decide_all(S, N, d.rule, d.S_thr, d.N_thr, d.s_thr, d.min_N_for_S))


def explain(a: AffordanceSettings, d: DecisionSettings) -> list[str]:
    """The correct-sitting test, the candidate pose, S and the decision, as plain sentences
    with the thresholds of ``a`` and ``d`` (what a report prints next to its numbers)."""
    g = "{:g}".format
    contacts = {
        "paper": f"the head or chest and both thighs touch the object, with at least {a.P_thr} contact points "
                 "on head, chest and thighs together",
        "reference": f"both thighs touch the object, with at least {a.P_thr} contact points on head, chest, "
                     "thighs and upper arms together (no back contact needed)",
        "back": f"the head or chest and both thighs touch the object, with at least {a.P_thr} contact points "
                f"on head, chest and thighs together; on a seat {g(a.arm_back_height_m[0])}–"
                f"{g(a.arm_back_height_m[1])} m high, an upper arm that the object pushes forward (from "
                f"behind) counts as the back, its points with them",
    }.get(a.contact_rule, a.contact_rule)
    sitting = (f"A trial is a correct sitting when the joint score J < {g(a.J_thr)} rad, the link score "
               f"L < {g(a.L_thr)}, the sitting height {g(a.H_min_m)} m < H < {g(a.H_max_m)} m, and {contacts}")
    if a.wide_back_m > 0:
        sitting += (f" (with the head or chest against something at least {g(a.wide_back_m * 100)} cm wide, any "
                    "number of points)")
    if a.min_seat_depth_m > 0:
        sitting += f"; both thighs rest at least {g(a.min_seat_depth_m * 100)} cm inside the object's seat surface"
    if a.min_back_width_m > 0:
        sitting += f"; what holds the back is at least {g(a.min_back_width_m * 100)} cm wide (a backrest, not a post)"
    if a.min_seat_width_m > 0:
        sitting += (f"; the seat under the thighs is at least {g(a.min_seat_width_m * 100)} cm wide across the body "
                    "(the body's hips, not a post or a rim around a hole)")
    if a.max_high_seat_width_m > 0:
        sitting += (f"; above {g(a.high_seat_height_m)} m the seat under the thighs is at most "
                    f"{g(a.max_high_seat_width_m * 100)} cm wide (a stool for one, not a desk or a counter)")
    if a.max_seat_hole_radius_m > 0:
        sitting += (f"; the hips are not over a hole in the object (a bowl, a basin, an open box) "
                    f"{g(a.max_seat_hole_radius_m * 100)} cm or more in radius and {g(a.seat_hole_depth_m * 100)} cm deep")
    if a.max_seat_hollow_depth_m > 0:
        sitting += (f"; the hips do not rest on a lid {g(a.seat_lid_m[0] * 100)}–{g(a.seat_lid_m[1] * 100)} cm thick "
                    f"over a closed hollow {g(a.max_seat_hollow_depth_m * 100)} cm or more deep (a closed toilet, "
                    "a lidded box, a cabinet)")
    if a.contact_margin_m > 0:
        sitting += f" (contact points counted within {g(a.contact_margin_m * 1000)} mm)"
    height = "correct sittings" if d.candidate_height_mean == "correct_trials" else "trials"
    power = {1.0: "", 2.0: "²"}.get(float(d.candidate_height_power), f"^{g(d.candidate_height_power)}")
    candidate = (f"N counts a stable pose's correct sittings; the candidate functional pose is the one with "
                 f"the largest N·H̄{power} (H̄ the mean sitting height of its {height}).")
    quality = {"paper": "S = N·H̄²/(J̄·L̄) over the candidate's correct sittings (m²/rad)",
               "reference": "S = Σ 1/(J·L) over the candidate's correct sittings"}.get(d.quality, d.quality)
    by_s = f"S > {g(d.S_thr)}" + (f" with N ≥ {d.min_N_for_S}" if d.min_N_for_S > 1 else "")
    rule = {"paper": f"It is a chair when N ≥ 1 and ({by_s} or N ≥ {d.N_thr}) and S > {g(d.s_thr)}·N.",
            "reference": "It is a chair when N ≥ 1."}.get(d.rule, d.rule)
    return [sitting + ".", candidate, f"Sitting quality {quality}.", rule]
