"""Where to sit: the distinct seats of a functional pose, found from its correct sittings.

A correct sitting leaves the thighs on the object; where they rest (``SittingTrial.seat_point_m``)
and the way the body faces (``facing_xy``, hips to knees) are recorded in the *pose frame*: the
stable pose at yaw 0, its OBB centre on the z axis, the floor at z = 0.  Sittings close to one
another are one seat.  The paper's drops all land near the OBB centre, so a sofa's other places
are found by probing: more trials to the side of the best sitting, one sitter's room apart.

Seats are reported in the world frame of the functional pose (the pose frame turned by the best
sitting's yaw: a sitter there faces +x) and in the input mesh's frame (metres, file axes).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from . import support
from .support import run_extent, seat_mask
from .affordance import back_touched
from .sitting import (TrialSpec, facing_in_pose_frame, pose_seat_depth, score_trials, seat_window_m, too_low,
                      top_height_m, yaw_of)
from .stability import R_from_euler

__all__ = ["Seat", "cluster_sittings", "seat_mask", "run_extent", "find_seats", "probe_origins", "seat_record"]


@dataclass(frozen=True)
class Seat:
    """One place to sit, in the pose frame.

    Attributes
    ----------
    point_m : (3,) float
        Mean of its sittings' thigh contact points: on the seat surface.
    facing_xy : (2,) float
        Unit horizontal direction a sitter faces (that of its best sitting).
    height_m : float
        Mean sitting height H of its sittings.
    depth_m, width_m : float
        Extent of the seat surface through ``point_m`` along ``facing_xy`` and across it (a
        bench's width shared equally by the seats on it); 0 where the surface is not mapped.
    has_back : bool
        Whether most of its sittings lean on the object (head or chest contact).
    n_sittings : int
        Correct sittings that found it.
    """

    point_m: tuple
    facing_xy: tuple
    height_m: float
    depth_m: float
    width_m: float
    has_back: bool
    n_sittings: int


def cluster_sittings(points_xy: np.ndarray, rank: np.ndarray, spacing_m: float) -> np.ndarray:
    """Group sittings (n, 2) m into seats at least ``spacing_m`` apart (one sitter's room):
    in order of ``rank`` (n,) (lower first; ties by index), a sitting farther than ``spacing_m``
    from every seat found so far starts a new seat, any other joins the nearest one.  Returns
    labels (n,) int: seat 0 is the best sitting's, then in the order they were found."""
    pts = np.asarray(points_xy, float).reshape(-1, 2)
    rank = np.asarray(rank, float)
    order = sorted(range(len(pts)), key=lambda i: (float(rank[i]), i))
    centres: list[np.ndarray] = []
    labels = np.zeros(len(pts), int)
    for i in order:
        d = [float(np.hypot(*(pts[i] - c))) for c in centres]
        if not d or min(d) > spacing_m:
            centres.append(pts[i])
            labels[i] = len(centres) - 1
        else:
            labels[i] = int(np.argmin(d))
    return labels


def find_seats(points_m: np.ndarray, facings_xy: np.ndarray, heights_m: np.ndarray, leans: np.ndarray,
               rank: np.ndarray, spacing_m: float, surface: support.TopSurface | None = None,
               tolerance_m: float = 0.05, bridge_m: float = 0.04) -> list[Seat]:
    """The seats of one pose from its correct sittings.

    Parameters
    ----------
    points_m : (n, 3) float
        Seat points of the sittings (pose frame); rows with NaN are left out.
    facings_xy : (n, 2) float
        Their facings (pose frame).
    heights_m : (n,) float
        Their sitting heights H.
    leans : (n,) bool
        Whether each leans on the object (head or chest contact).
    rank : (n,) float
        Lower is better (J·L): the best sitting's seat comes first (the functional pose's), and
        each seat's best member gives its facing.
    spacing_m : float
        See :func:`cluster_sittings`.
    surface : TopSurface, optional
        The pose's top surface, for each seat's depth and width.
    """
    pts = np.asarray(points_m, float).reshape(-1, 3)
    fac = np.asarray(facings_xy, float).reshape(-1, 2)
    keep = np.flatnonzero(np.isfinite(pts).all(axis=1))
    if not len(keep):
        return []
    rank = np.asarray(rank, float)
    labels = cluster_sittings(pts[keep, :2], rank[keep], spacing_m)
    seats, spans = [], []
    for g in range(int(labels.max()) + 1):
        members = keep[labels == g]
        with_facing = [m for m in members if np.isfinite(fac[m]).all()]
        best = min(with_facing or list(members), key=lambda m: (rank[m], m))
        f = fac[best] if np.isfinite(fac[best]).all() else np.array([1.0, 0.0])
        point = pts[members].mean(axis=0)
        height = float(np.mean(np.asarray(heights_m, float)[members]))
        depth, span = 0.0, (0.0, 0.0)
        if surface is not None:
            mask = seat_mask(surface, height, tolerance_m, bridge_m)
            depth = float(sum(run_extent(mask, surface, point[:2], f)))
            span = run_extent(mask, surface, point[:2], (-f[1], f[0]))
        spans.append(span)
        seats.append(Seat(point_m=tuple(float(v) for v in point), facing_xy=(float(f[0]), float(f[1])),
                          height_m=height, depth_m=depth, width_m=float(sum(span)),
                          has_back=bool(np.mean(np.asarray(leans, bool)[members]) > 0.5),
                          n_sittings=int(len(members))))
    return _share_widths(seats, spans, tolerance_m)


def _share_widths(seats: list[Seat], spans: list[tuple[float, float]], tolerance_m: float) -> list[Seat]:
    """Seats side by side on one surface share it: each gets its run across (``spans``: how far
    the surface reaches to its right and left) over the number of seats on that run."""
    out = []
    for s, (right, left) in zip(seats, spans):
        f = np.asarray(s.facing_xy)
        lateral = np.array([-f[1], f[0]])
        p = np.asarray(s.point_m[:2])
        on_run = 0
        for o in seats:
            rel = np.asarray(o.point_m[:2]) - p
            if (abs(float(rel @ f)) <= s.depth_m / 2.0 + 1e-9 and -right - 1e-9 <= float(rel @ lateral) <= left + 1e-9
                    and abs(o.height_m - s.height_m) <= tolerance_m):
                on_run += 1
        out.append(replace(s, width_m=s.width_m / max(on_run, 1)))
    return out


def probe_origins(origin_xy, yaw_rad: float, seat_point_m, mask: np.ndarray, surface: support.TopSurface,
                  spacing_m: float, per_side: int) -> list[tuple[float, float]]:
    """Drop origins (pose frame, as ``TrialSpec.origin_xy``) one ``spacing_m`` after another to
    either side of a sitting dropped from ``origin_xy`` at object yaw ``yaw_rad`` whose thighs
    rested at ``seat_point_m``, as long as the seat (``mask``) continues there: nearest first,
    alternating sides, at most ``per_side`` each."""
    f = facing_in_pose_frame(yaw_rad)
    lateral = np.array([-f[1], f[0]])  # the body's left side
    o = np.asarray(origin_xy, float)
    p = np.asarray(seat_point_m, float)[:2]
    sides: list[list[tuple[float, float]]] = [[], []]
    for si, sign in enumerate((1.0, -1.0)):
        for k in range(1, per_side + 1):
            shift = sign * k * spacing_m * lateral
            if not support.lookup(surface, mask, (p + shift)[None, :])[0] > 0.5:
                break
            sides[si].append((round(float(o[0] + shift[0]), 9), round(float(o[1] + shift[1]), 9)))
    out = []
    for k in range(per_side):
        out += [side[k] for side in sides if k < len(side)]
    return out


def seat_record(seat: Seat, yaw_rad: float, pose) -> dict:
    """A seat as the verdict reports it: point and facing in the world frame of the functional
    pose (the pose frame turned by ``yaw_rad``) and in the mesh frame of ``pose`` (a
    :class:`~chair_imagination.verdict.Pose`: metres, file axes)."""
    Rz = R_from_euler(0.0, 0.0, yaw_rad)
    p_world = Rz @ np.asarray(seat.point_m, float)
    f_world = Rz @ np.array([seat.facing_xy[0], seat.facing_xy[1], 0.0])
    R = np.asarray(pose.rotation_world_from_mesh, float)
    t = np.asarray(pose.translation_world_from_mesh_m, float)
    r = lambda a: np.round(np.asarray(a, float), 6).tolist()  # noqa: E731
    return {"point_m": {"world": r(p_world), "mesh": r(R.T @ (p_world - t))},
            "facing": {"world": r(f_world), "mesh": r(R.T @ f_world)},
            "seat_height_m": round(seat.height_m, 6), "seat_depth_m": round(seat.depth_m, 6),
            "seat_width_m": round(seat.width_m, 6), "has_back": seat.has_back, "n_sittings": seat.n_sittings}


def imagine_seats(obj, pose, outcome, agent, settings, runner) -> tuple[list[Seat], list]:
    """The seats of a chair's functional pose: probe beside its best sitting (``probes_per_side``
    more trials each side) and group every correct sitting, those of the pose's own trials and of
    the probes.

    Parameters
    ----------
    obj, pose, agent :
        The prepared object, the candidate stable pose and the body.
    outcome : PoseOutcome
        The candidate pose's trials and scores (``best_trial`` set).
    runner : TrialRunner
        Runs the probes.

    Returns
    -------
    seats : list of Seat
        The functional pose's seat (that of the best sitting) first.
    probes : list of (SittingTrial, TrialScore)
        The probe trials run.
    """
    st = settings.seats
    width = agent.shoulder_width_m
    best = outcome.trials[outcome.best_trial]
    surface, _ = pose_seat_depth(obj, pose, best.spec.pose_index, settings)
    bridge = settings.sitting.seat_gap_bridge_m
    probes: list = []
    if st.probes_per_side > 0 and np.isfinite(best.seat_point_m).all():
        mask = seat_mask(surface, outcome.trial_scores[outcome.best_trial].H_m, st.height_tolerance_m, bridge)
        origins = probe_origins(best.spec.origin_xy, best.yaw_rad, best.seat_point_m, mask, surface,
                                st.probe_spacing * width, st.probes_per_side)
        specs = [TrialSpec(best.spec.pose_index, best.spec.yaw_index, best.spec.position_index, o) for o in origins]
        got = runner.run(specs) if specs else []
        probes = list(zip(got, score_trials(got, settings)))
    rows = [(t, sc) for t, sc in zip(outcome.trials, outcome.trial_scores) if sc.correct]
    rows += [(t, sc) for t, sc in probes if sc.correct]
    # The best sitting ranks first whatever the probes found: its seat is the functional pose's.
    rank = np.array([-np.inf if t is best else sc.J * sc.L for t, sc in rows])
    seats = find_seats(np.array([t.seat_point_m for t, _ in rows]), np.array([t.facing_xy for t, _ in rows]),
                       np.array([sc.H_m for _, sc in rows]),
                       np.array([back_touched(sc.contacts, settings.affordance.contact_rule) for _, sc in rows]), rank,
                       st.seat_spacing * width, surface, st.height_tolerance_m, bridge)
    return seats, probes


def perched(trial, h_min_m: float, h_max_m: float, max_tilt_rad: float) -> bool:
    """Whether a perch trial (``TrialSpec.posture == "perch"``) ended sitting: both thighs on the
    object at a height in (h_min, h_max), the pelvis within ``max_tilt_rad`` of upright, not
    fallen.  (The feet are not asked to reach the floor: the body's lower legs are short of it
    from an ordinary seat.)"""
    c = trial.contact_counts
    z = np.asarray(trial.thigh_contact_z_m, float)
    if not (c[2] > 0 and c[3] > 0 and np.isfinite(z).all()) or trial.end == "fallen":
        return False
    pelvis_up_z = float(np.asarray(trial.scored_axes, float)[0, 2])
    return bool(h_min_m < float(z.mean()) < h_max_m and pelvis_up_z >= np.cos(max_tilt_rad))


def perch_origins(surface: support.TopSurface, lo_m: float, hi_m: float, yaws_rad, agent, overhang: float,
                  bridge_m: float) -> list[tuple[float, float]]:
    """Drop origins (pose frame) of perch trials, one per object yaw: over the seat (the support
    origin), moved ahead along the body's facing until the knees are ``overhang`` of a thigh past
    the edge where the seat is deeper than that (the lower legs must hang free)."""
    ok = support.bridged(surface.supporting(lo_m, hi_m), surface.cell_m, bridge_m)
    centre = support.support_origin(surface, lo_m, hi_m, bridge_m=bridge_m)
    reach = (1.0 - overhang) * agent.thigh_length_m
    out = []
    for g in yaws_rad:
        f = facing_in_pose_frame(g)
        _, ahead = run_extent(ok, surface, centre, f)
        o = centre + max(0.0, ahead - reach) * f
        out.append((round(float(o[0]), 9), round(float(o[1]), 9)))
    return out


def imagine_seat_kind(obj, poses, agent, settings, runner) -> tuple[list[Seat], int | None, float, list]:
    """The backless-seat test for an object that is not a chair (see ``SeatSettings.perch_yaws``).

    Returns
    -------
    seats : list of Seat
        Its backless seats (pose frame of ``pose_index``), empty when no pose held ``perch_min``
        perches.
    pose_index : int or None
        The stable pose they are on.
    yaw_rad : float
        The yaw of its best perch (the world frame the seats are reported in).
    trials : list of SittingTrial
        Every perch trial run.
    """
    st, a, s = settings.seats, settings.affordance, settings.sitting
    lo, hi = seat_window_m(a)
    yaw_idx = sorted({int(round(i * s.yaw_count / st.perch_yaws)) % s.yaw_count for i in range(st.perch_yaws)})
    order = sorted(range(len(poses)), key=lambda k: (-poses[k].n_drops, k))
    tried, ran = 0, []
    for k in order:
        if tried >= st.perch_poses:
            break
        if too_low(top_height_m(obj, poses[k].R_world_obb, poses[k].com_height_m), a):
            continue
        surface, depth = pose_seat_depth(obj, poses[k], k, settings)
        if float(depth.max(initial=0.0)) < agent.thigh_radius_m:
            continue
        tried += 1
        origins = perch_origins(surface, lo, hi, [yaw_of(y, s) for y in yaw_idx], agent, st.perch_overhang,
                                s.seat_gap_bridge_m)
        got = runner.run([TrialSpec(k, y, 0, o, "perch") for y, o in zip(yaw_idx, origins)])
        ran += got
        good = [t for t in got if perched(t, a.H_min_m, a.H_max_m, st.perch_max_tilt_rad)]
        if len(good) < st.perch_min:
            continue
        tilt = np.array([1.0 - float(np.asarray(t.scored_axes)[0, 2]) for t in good])
        best = good[int(np.argmin(tilt))]
        heights = np.array([float(np.mean(t.thigh_contact_z_m)) for t in good])
        seats = find_seats(np.array([t.seat_point_m for t in good]), np.array([t.facing_xy for t in good]), heights,
                           np.array([back_touched(t.contact_counts, a.contact_rule) for t in good]), tilt,
                           st.seat_spacing * agent.shoulder_width_m, surface, st.height_tolerance_m,
                           s.seat_gap_bridge_m)
        return seats, k, best.yaw_rad, ran
    return [], None, 0.0, ran
