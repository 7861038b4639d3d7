"""Functional pose imagination: the sitting trials (paper §III-B, method sheet §5).

For each stable pose (roll α_s, pitch β_s, COM height z_s) the object is turned to each of 18
yaws (R = Rz(γ)·R(α_s, β_s, 0)) with its OBB centre on the world z axis and its COM at z_s, and
the agent, in the pre-sitting configuration C_pre and facing +x, is dropped with its base 15 cm
above the object's top at x = 0, L_sit and 2·L_sit: 54 trials.  Each trial runs in a freshly
reset world, so its result depends on nothing but its own inputs (any order, any worker count).

This module runs trials and returns raw records (:class:`SittingTrial`); scoring is in
``affordance``.
"""

from __future__ import annotations

import math
import weakref
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.spatial.transform import Rotation

from ._proc import mp_context
from . import affordance, backrest, hollow, support
from . import agent as agent_mod
from .settings import Settings, SittingSettings
from .stability import R_from_euler, StablePose

__all__ = ["SittingTrial", "TrialSpec", "PoseOutcome", "trial_placement", "run_trial", "TrialRunner",
           "top_height_m", "imagine_functional_poses", "score_trials", "pose_seat_depth",
           "facing_in_pose_frame", "seat_window_m", "too_low"]

_CONTACT_LINK_IDS = (agent_mod.HEAD, agent_mod.CHEST, agent_mod.RIGHT_THIGH, agent_mod.LEFT_THIGH,
                     agent_mod.LEFT_UPPER_ARM, agent_mod.RIGHT_UPPER_ARM)
#: An upper-arm contact holds the body up from behind when the object pushes it within 60° of
#: the body's horizontal facing (a backrest reclined up to 60°, not an armrest or a table top).
_BACK_PUSH_COS = 0.5


@dataclass(frozen=True)
class TrialSpec:
    """Which trial: stable pose index, yaw index (γ = k·2π/yaw_count), drop position index.

    ``origin_xy`` is the drop origin at yaw 0 relative to the OBB centre (metres; (0, 0) is the
    paper's; see ``SittingSettings.drop_origin``).  ``base_height_m``: the agent's release height
    (world z of its base), None for the paper's (``drop_height_m`` above the object's top; see
    ``SittingSettings.drop_height_rule``).  ``posture``: "sit" (the paper's trial: C_pre
    with the agent's motors) or "perch" (C_perch, trunk and thighs held: the backless-seat test of
    :mod:`chair_imagination.seats`).
    """

    pose_index: int
    yaw_index: int
    position_index: int
    origin_xy: tuple = (0.0, 0.0)
    posture: str = "sit"
    base_height_m: float | None = None


@dataclass(frozen=True)
class SittingTrial:
    """Raw outcome of one sitting trial (world frame, metres, radians).

    Attributes
    ----------
    spec : TrialSpec
    yaw_rad : float
        Object yaw of the trial.
    joint_positions : (18,) float
        θ_res.
    scored_axes : (4, 3) float
        World directions of the pelvis y, chest y and both thigh x axes.
    contact_counts : tuple of 8 ints
        Agent–object contact points of head, chest, right thigh, left thigh, left and right upper
        arm, and of those on the left and right upper arm that push the body forward (from behind).
    thigh_contact_z_m : (float, float)
        Mean height of the right and left thigh's contact points (NaN where none).
    base_position_m : (3,) float
        The agent's base at the end.
    steps : int
        Steps simulated.
    end : str
        "steps" (ran the full length), "settled", "fallen" or "tumbled" (early stop).
    thigh_seat_depth_m : (float, float)
        For the right and left thigh, the mean over its contact points of how far inside the
        object's supporting top surface they lie (distance to its edge, in the pose frame, after
        following the object's own motion); NaN where the thigh has no contact.  0 on a rim or
        rail, half the seat's width in the middle of a seat.
    seat_point_m : (3,) float
        Mean of both thighs' contact points on the object, in the pose frame (the stable pose at
        yaw 0, OBB centre on the z axis, floor at z = 0; following the object's own motion);
        NaN without thigh contacts.  Where the body sat.
    facing_xy : (2,) float
        Horizontal unit direction from the hips to the knees at the end, in the pose frame: the
        way the body faces (NaN when the thighs are vertical).
    back_width_m : float
        The width of the piece of the object that the body's back contacts (head, chest, upper
        arms held from behind) rest on, at their height, the widest over those contacts
        (``backrest``): tens of centimetres on a backrest, a few on a pole.  NaN without back
        contacts.
    seat_width_m : float
        How wide the seat is under the body: the run of the pose's top surface at the height of
        ``seat_point_m`` through that point, across ``facing_xy`` (``support.seat_width_m``); 0
        over a hole, NaN without thigh contacts or facing.
    seat_hole_radius_m : float
        How big a hole in the object's own mesh (``support.pose_mesh_surface``, not the hulls,
        which close it) lies under ``seat_point_m``: at least ``affordance.seat_hole_depth_m``
        deep and enclosed by the object on every side, as a toilet's bowl, a basin or an open box
        (``support.seat_hole_radius_m``); 0 over a seat, NaN without thigh contacts.
    seat_hollow_depth_m : float
        How deep a closed hollow in the object's own mesh lies under ``seat_point_m``, under a lid
        ``affordance.seat_lid_m`` thick: a closed toilet's bowl, the inside of a lidded box
        (``hollow.seat_hollow_depth_m``); 0 over a seat, NaN without thigh contacts.
    """

    spec: TrialSpec
    yaw_rad: float
    joint_positions: np.ndarray
    scored_axes: np.ndarray
    contact_counts: tuple
    thigh_contact_z_m: tuple
    base_position_m: np.ndarray
    steps: int
    end: str
    thigh_seat_depth_m: tuple = (float("nan"), float("nan"))
    seat_point_m: tuple = (float("nan"),) * 3
    facing_xy: tuple = (float("nan"),) * 2
    back_width_m: float = float("nan")
    seat_width_m: float = float("nan")
    seat_hole_radius_m: float = float("nan")
    seat_hollow_depth_m: float = float("nan")


def yaw_of(yaw_index: int, s: SittingSettings) -> float:
    return 2.0 * math.pi * yaw_index / s.yaw_count


def top_height_m(obj, R_world_obb: np.ndarray, com_height_m: float) -> float:
    """Height of the object's highest hull point when its COM is at ``com_height_m``."""
    pts = (obj.hull_points_obb() - obj.com_obb_m) @ np.asarray(R_world_obb).T
    return float(com_height_m + pts[:, 2].max())


def sit_spacing_m(obj, s: SittingSettings) -> float:
    """L_sit: the spacing (m) of the drop positions along +x, a fraction of the smallest OBB extent."""
    return s.sit_offset_fraction * float(np.min(obj.extents_m))


def trial_placement(obj, pose: StablePose, spec: TrialSpec, s: SittingSettings):
    """Object orientation and COM position, and the agent's base position, of one trial.

    Returns
    -------
    R_world_obb : (3, 3) float
    com_position_m : (3,) float
        The OBB centre lies on the world z axis; the COM at the pose's resting height.
    agent_base_m : (3,) float
        (position_index·L_sit, 0, top + drop_height), or ``spec.base_height_m`` high.
    """
    roll, pitch = pose.roll_pitch
    gamma = yaw_of(spec.yaw_index, s)
    R = R_from_euler(roll, pitch, gamma)
    com_xy = (R @ obj.com_obb_m)[:2]
    com = np.array([com_xy[0], com_xy[1], pose.com_height_m])
    top = top_height_m(obj, R, pose.com_height_m)
    l_sit = sit_spacing_m(obj, s)
    z = top + s.drop_height_m if spec.base_height_m is None else float(spec.base_height_m)
    base = np.array([spec.position_index * l_sit, 0.0, z])
    ox, oy = spec.origin_xy
    if ox or oy:
        c, si = np.cos(gamma), np.sin(gamma)
        base[:2] += [c * ox - si * oy, si * ox + c * oy]
    return R, com, base


_BASE_QUAT = tuple(Rotation.from_euler("xyz", agent_mod.BASE_EULER).as_quat())

#: Spacing (m) of the points sampled along a body shape's axis for the release clearance.
_CLEARANCE_SAMPLE_M = 0.02


@lru_cache(maxsize=None)
def _body_underside(scale: float, upper_arms: bool) -> tuple[np.ndarray, np.ndarray]:
    """Points under the body's shapes in the pre-sitting configuration, base at the origin,
    facing +x: horizontal offsets (k, 2) m and the height (k,) m of the shape's bottom there
    (axis point minus radius, over a cross of the radius around each axis point).  Read-only,
    computed once per body."""
    ring = np.array([[0.0, 0.0], [1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    xy, z = [], []
    for c, half, r in agent_mod.collision_shapes(agent_mod.C_PRE, scale=scale, upper_arms=upper_arms):
        if half is None:
            axis = c[None, :]
        else:
            n = max(2, int(math.ceil(2 * np.linalg.norm(half) / _CLEARANCE_SAMPLE_M)) + 1)
            axis = c + np.linspace(-1.0, 1.0, n)[:, None] * half
        for a in axis:
            xy.append(a[:2] + r * ring)
            z.append(np.full(len(ring), a[2] - r))
    got = (np.concatenate(xy), np.concatenate(z))
    for v in got:
        v.setflags(write=False)
    return got


def clearance_base_heights_m(surface, agent, origins_xy, top_m: float, l_sit_m: float,
                             s: SittingSettings) -> np.ndarray:
    """Release heights (yaw_count, position_count) of the agent's base under
    ``drop_height_rule = "clearance"``: the lowest at which every sampled point of the body's
    underside in the pre-sitting configuration is ``drop_clearance_m`` above the top surface
    beneath it (the highest cell within one cell, the floor where no hull is), and at most the
    paper's ``top_m + drop_height_m``.

    ``surface`` is the pose's top surface (pose frame, yaw removed), ``origins_xy`` the drop
    origin of each yaw (pose frame, metres), ``l_sit_m`` the spacing of the drop positions.
    """
    from scipy.ndimage import maximum_filter

    off_xy, low_z = _body_underside(float(agent.scale), bool(agent.settings.upper_arms))
    h = np.where(np.isfinite(surface.height_m), surface.height_m, 0.0)
    h = np.maximum(maximum_filter(h, size=3, mode="constant", cval=0.0), 0.0)
    cap = top_m + s.drop_height_m
    out = np.empty((s.yaw_count, s.position_count))
    for y in range(s.yaw_count):
        g = yaw_of(y, s)
        c, si = math.cos(g), math.sin(g)
        for p in range(s.position_count):
            w = off_xy + np.array([p * l_sit_m, 0.0])  # world frame, relative to the OBB centre's axis
            # The object is turned by the yaw in the world: undo it to read the pose-frame raster.
            q = np.column_stack([c * w[:, 0] + si * w[:, 1], -si * w[:, 0] + c * w[:, 1]]) + np.asarray(origins_xy[y])
            under = support.lookup(surface, h, q)
            need = float(np.max(np.where(np.isfinite(under), under, 0.0) - low_z)) + s.drop_clearance_m
            out[y, p] = round(min(cap, need), 9)
    return out


def run_trial(world, obj, pose: StablePose, agent, spec: TrialSpec, settings: Settings,
              recorder=None) -> SittingTrial:
    """Run one sitting trial in ``world`` (reset here) and return its raw record.

    ``recorder``, if given, is called as ``recorder(world, object_id, agent_id, step)`` after
    every step (used to render animations).

    Early stop (``sitting.early_stop``): the trial ends once the pelvis, the object and every
    joint that the joint score weighs have been still for ``settle_window_steps``, or once the
    agent lies on the floor (the pelvis within ``fallen_pelvis_margin_m`` of resting on it,
    touching the ground, no thigh on the object), or once it has tumbled (link score above
    ``tumbled_link_score`` from ``tumbled_after_steps`` on), from where no correct sitting follows.
    Unweighted joints (neck, shoulders) may swing on for long after the body is at rest and are
    not waited for.
    """
    s = settings.sitting
    s_agent = settings.agent
    R, com, base = trial_placement(obj, pose, spec, s)
    world.reset(time_step_s=s.time_step_s, gravity_mps2=s.gravity_mps2, solver_iterations=s.solver_iterations)
    world.add_ground(lateral_friction=1.0)
    body = world.add_object(obj, com_position_m=com, R_world_obb=R, restitution=settings.stability.restitution,
                            lateral_friction=s.object_lateral_friction, fixed=not s.object_dynamic)
    perch = spec.posture == "perch"
    who = world.add_agent(agent, base_position_m=base, base_quaternion_xyzw=_BASE_QUAT,
                          joint_positions=agent_mod.C_PERCH if perch else agent_mod.C_PRE,
                          motors="perch" if perch else s_agent.motors)
    if recorder is not None:
        recorder(world, body, who, 0)
    steps, end = _simulate(world, body, who, agent, settings, recorder)
    return _record(world, body, who, obj, pose, spec, settings, steps, end)


def _simulate(world, body: int, who: int, agent, settings: Settings, recorder) -> tuple[int, str]:
    """Step a trial to its end: (steps simulated, how it ended; see ``SittingTrial.end``)."""
    s = settings.sitting
    a = settings.affordance
    watched = tuple(int(j) for j in np.flatnonzero(np.asarray(a.joint_weights) > 0))
    calm = 0
    steps = 0
    check = int(s.check_every_steps)
    total = int(s.steps)
    fallen_z = agent.pelvis_floor_height_m + s.fallen_pelvis_margin_m
    tumbled_L = float(s.tumbled_link_score)
    axes_ref = agent_mod.link_reference_axes(a.link_reference) if tumbled_L > 0 else None
    while steps < total:
        # Without a recorder, step between checks in one call (the engine loops in C).
        n = 1 if recorder is not None else (min(check, total - steps) if s.early_stop else total - steps)
        world.step(n)
        steps += n
        if recorder is not None:
            recorder(world, body, who, steps)
        if not s.early_stop or steps % check:
            continue
        base_pos = world.agent_base_position(who)
        if base_pos[2] < fallen_z and world.touches_ground(who):
            c = world.contacts(who, body)
            if c.count(agent_mod.RIGHT_THIGH) == 0 and c.count(agent_mod.LEFT_THIGH) == 0:
                return steps, "fallen"
        if tumbled_L > 0 and steps >= s.tumbled_after_steps and affordance.link_score(
                world.scored_axes(who), axes_ref, a.link_weights, a.link_threefold) > tumbled_L:
            return steps, "tumbled"
        v_agent, v_obj, w_obj, qd_max = world.settle_speeds(who, body, watched)
        quiet = (v_agent < s.settle_base_speed_mps and v_obj < s.settle_base_speed_mps
                 and w_obj < s.settle_joint_speed_rad_s and qd_max < s.settle_joint_speed_rad_s)
        calm = calm + check if quiet else 0
        if calm >= s.settle_window_steps:
            return steps, "settled"
    return steps, "steps"


def _record(world, body: int, who: int, obj, pose: StablePose, spec: TrialSpec, settings: Settings, steps: int,
            end: str) -> SittingTrial:
    """The raw record of a trial's end state (only reads the world)."""
    s = settings.sitting
    q = world.joint_positions(who)
    com_end, R_end = world.object_pose(body)
    axes = world.scored_axes(who)
    contacts = world.contacts(who, body)
    pos, _ = world.link_frames(who)
    forward = _forward_world(pos)
    arms = (agent_mod.LEFT_UPPER_ARM, agent_mod.RIGHT_UPPER_ARM)
    from_behind = [contacts.pushes(k) @ forward >= _BACK_PUSH_COS for k in arms]
    counts = tuple(contacts.count(k) for k in _CONTACT_LINK_IDS) + tuple(int(np.sum(b)) for b in from_behind)
    back_pts = np.vstack([contacts.points(agent_mod.HEAD), contacts.points(agent_mod.CHEST)]
                         + [contacts.points(k)[b] for k, b in zip(arms, from_behind)])
    back_width = backrest.back_support_width_m(obj, R_end, com_end, back_pts)
    thigh_z = tuple(float(contacts.points(k)[:, 2].mean()) if contacts.count(k) else float("nan")
                    for k in (agent_mod.RIGHT_THIGH, agent_mod.LEFT_THIGH))
    surface, depth = pose_seat_depth(obj, pose, spec.pose_index, settings)
    seat_depth, on_seat = [], []
    for k in (agent_mod.RIGHT_THIGH, agent_mod.LEFT_THIGH):
        pts = contacts.points(k)
        if not len(pts):
            seat_depth.append(float("nan"))
            continue
        local = support.to_pose_frame(pts, obj, R_end, com_end, pose)
        on_seat.append(local)
        d = support.lookup(surface, depth, local[:, :2])
        seat_depth.append(float(np.nanmean(np.where(np.isfinite(d), d, 0.0))))
    seat_point = (tuple(float(v) for v in np.concatenate(on_seat).mean(axis=0)) if on_seat
                  else (float("nan"),) * 3)
    facing = _facing(pos, R_end, pose)
    a = settings.affordance
    seat_width = support.seat_width_m(surface, seat_point, facing, a.seat_height_tolerance_m, s.seat_gap_bridge_m)
    seat_hole = (support.seat_hole_radius_m(pose_mesh_surface(obj, pose, spec.pose_index, settings), seat_point,
                                            a.seat_hole_depth_m)
                 if on_seat else float("nan"))  # the mesh is rasterised only for poses where thighs land
    seat_hollow = (hollow.seat_hollow_depth_m(pose_hollow_mesh(obj, pose, spec.pose_index), seat_point, a.seat_lid_m,
                                              a.seat_hollow_reach_m) if on_seat else float("nan"))
    return SittingTrial(spec=spec, yaw_rad=yaw_of(spec.yaw_index, s), joint_positions=q, scored_axes=axes,
                        contact_counts=counts, thigh_contact_z_m=thigh_z,
                        base_position_m=world.agent_base_position(who), steps=steps, end=end,
                        thigh_seat_depth_m=tuple(seat_depth), seat_point_m=seat_point, facing_xy=facing,
                        back_width_m=back_width, seat_width_m=seat_width, seat_hole_radius_m=seat_hole,
                        seat_hollow_depth_m=seat_hollow)


def _hips_to_knees(link_pos_world: np.ndarray) -> np.ndarray:
    """The mean thigh direction (3,), world, unnormalised, from the agent's link positions.

    A link's frame sits at its joint: the thighs' at the hips, the calves' at the knees."""
    pos = link_pos_world
    return (pos[agent_mod.RIGHT_CALF] + pos[agent_mod.LEFT_CALF]
            - pos[agent_mod.RIGHT_THIGH] - pos[agent_mod.LEFT_THIGH]) / 2.0


def _forward_world(link_pos_world: np.ndarray) -> np.ndarray:
    """The body's horizontal facing (3,), world, unit (zero when its thighs stand upright)."""
    d = _hips_to_knees(link_pos_world) * np.array([1.0, 1.0, 0.0])
    n = float(np.linalg.norm(d))
    return d / n if n > 1e-6 else np.zeros(3)


def _facing(link_pos_world: np.ndarray, R_end, pose) -> tuple:
    """``SittingTrial.facing_xy`` of a trial's end state: hips to knees, in the pose frame."""
    thigh_w = _hips_to_knees(link_pos_world)
    roll, pitch = pose.roll_pitch
    d = R_from_euler(roll, pitch, 0.0) @ (np.asarray(R_end).T @ thigh_w)
    n = float(np.hypot(d[0], d[1]))
    return (float(d[0] / n), float(d[1] / n)) if n > 1e-6 else (float("nan"),) * 2


_SURFACES: dict = {}


def facing_in_pose_frame(yaw_rad) -> np.ndarray:
    """The body's facing (..., 2) in the pose frame of a trial at object yaw ``yaw_rad`` (scalar or
    array): it faces world +x and the object is turned by γ, so in the pose frame Rz(-γ)·x.  Its
    left side is the facing turned by +90°: (sin γ, cos γ)."""
    g = np.asarray(yaw_rad, float)
    return np.stack([np.cos(g), -np.sin(g)], axis=-1)


def pose_seat_depth(obj, pose: StablePose, pose_index: int, settings: Settings):
    """(TopSurface, seat depth map) of a pose over the sitting-height window (H_min..H_max with
    the top slack), on ``sitting.seat_depth_cell_m`` cells: what the seat-depth test, the
    skip-narrow shortcut and the seats read.  Cached per object (checked by identity)."""
    s = settings.sitting
    lo_m, hi_m = seat_window_m(settings.affordance)
    cache = _surface_cache(obj)
    key = (pose_index, pose.grid_index, round(pose.com_height_m, 9), lo_m, hi_m, s.seat_depth_cell_m,
           s.seat_gap_bridge_m)
    got = cache.get(key)
    if got is None:
        surface = support.pose_surface(obj, pose, cell_m=s.seat_depth_cell_m)
        got = cache[key] = (surface, support.seat_depth_map(surface, lo_m, hi_m, bridge_m=s.seat_gap_bridge_m))
    return got


def pose_mesh_surface(obj, pose: StablePose, pose_index: int, settings: Settings):
    """The mesh's own top surface in a pose (``support.pose_mesh_surface`` on
    ``sitting.seat_depth_cell_m`` cells), cached with :func:`pose_seat_depth`'s surfaces."""
    cache = _surface_cache(obj)
    key = ("mesh", pose_index, pose.grid_index, round(pose.com_height_m, 9), settings.sitting.seat_depth_cell_m)
    got = cache.get(key)
    if got is None:
        got = cache[key] = support.pose_mesh_surface(obj, pose, cell_m=settings.sitting.seat_depth_cell_m)
    return got


def pose_hollow_mesh(obj, pose: StablePose, pose_index: int):
    """The mesh in a pose for line queries (``hollow.pose_mesh``), cached with the surfaces.

    Only the latest pose's is kept: it holds every face with its bounds (about 120 bytes a
    face), and a worker runs one pose's trials after another's."""
    cache = _surface_cache(obj)
    key = ("lines", pose_index, pose.grid_index, round(pose.com_height_m, 9))
    got = cache.get(key)
    if got is None:
        for old in [k for k in cache if k[0] == "lines"]:
            del cache[old]
        got = cache[key] = hollow.pose_mesh(obj, pose)
    return got


def _surface_cache(obj) -> dict:
    """The surfaces computed for ``obj`` in this process (one object at a time: a new object
    drops the previous one's; checked by identity)."""
    entry = _SURFACES.get(id(obj))
    if entry is None or entry[0]() is not obj:
        _SURFACES.clear()
        entry = _SURFACES[id(obj)] = (weakref.ref(obj), {})
    return entry[1]


# ---------------------------------------------------------------------- running many trials
_WORKER: dict = {}


def trial_world(settings: Settings):
    """A world for sitting trials (the engine, with the contact margin the scores count)."""
    from .physics import make_world

    return make_world(settings.engine, contact_margin_m=settings.affordance.contact_margin_m)


def _worker_init(obj, poses, agent, settings: Settings) -> None:
    _WORKER.clear()
    _WORKER.update(world=trial_world(settings), obj=obj, poses=poses, agent=agent, settings=settings)


def _worker_run(spec: TrialSpec) -> SittingTrial:
    w = _WORKER
    return run_trial(w["world"], w["obj"], w["poses"][spec.pose_index], w["agent"], spec, w["settings"])


class TrialRunner:
    """Runs batches of trials of one object, in this process or in a pool of processes.

    Each process owns one physics world (one client).  Results are returned in the order of the
    specs and do not depend on the number of workers.
    """

    def __init__(self, obj, poses, agent, settings: Settings, workers: int | None = None):
        self.workers = max(1, int(settings.workers if workers is None else workers))
        self._args = (obj, poses, agent, settings)
        self._pool = None
        if self.workers == 1:
            _worker_init(*self._args)
            self._local = dict(_WORKER)
            _WORKER.clear()

    def run(self, specs: list[TrialSpec]) -> list[SittingTrial]:
        if self.workers == 1:
            w = self._local
            return [run_trial(w["world"], w["obj"], w["poses"][sp.pose_index], w["agent"], sp, w["settings"])
                    for sp in specs]
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=mp_context(),
                                             initializer=_worker_init, initargs=self._args)
        chunk = max(1, len(specs) // (4 * self.workers))
        return list(self._pool.map(_worker_run, specs, chunksize=chunk))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
        if self.workers == 1 and self._local.get("world") is not None:
            self._local["world"].close()
            self._local = {}

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()



# ---------------------------------------------------------------------- the stage
#: Thigh contacts can sit slightly above the object's top (contact margins, rounding): bound slack.
_TOP_SLACK_M = 0.02


def seat_window_m(a) -> tuple[float, float]:
    """The heights (m) a seat's top surface may have: the sitting-height window H_min..H_max of
    ``a`` (AffordanceSettings), widened by the top slack."""
    return a.H_min_m - _TOP_SLACK_M, a.H_max_m + _TOP_SLACK_M


def too_low(top_m: float, a) -> bool:
    """Whether a pose whose top is at ``top_m`` cannot hold a sitting (even with the slack)."""
    return top_m + _TOP_SLACK_M <= a.H_min_m


@dataclass(frozen=True)
class PoseOutcome:
    """The sitting stage's result for one stable pose.

    Attributes
    ----------
    index : int
        Index of the stable pose.
    status : str
        "evaluated"; "skipped_low" (top below H_min: no correct sitting possible); "pruned"
        (could not beat the candidate even if every trial were correct); "skipped_unsupported"
        (no upward-facing surface in the sitting-height window); "skipped_narrow" (that surface
        is nowhere deeper than a thigh's radius); "skipped_backless" (nothing rises near the
        seat to hold a back: ``skip_backless_poses``); "abandoned" (futility stop:
        no trial of the first drop position(s) came close to a sitting; partial scores kept).
    top_height_m : float
        Height of the object's top in this pose.
    score : PoseScore or None
        None unless evaluated.
    trials, trial_scores : tuples
        Raw records and their scores (empty unless evaluated).
    best_trial : int or None
        Index into ``trials`` of the correct sitting with the highest 1/(J·L).
    """

    index: int
    status: str
    top_height_m: float
    score: affordance.PoseScore | None = None
    trials: tuple = ()
    trial_scores: tuple = ()
    best_trial: int | None = None


def _backrest_origins(surface, default: tuple, agent, s: SittingSettings, a) -> list[tuple]:
    """Per yaw, the drop origin (pose frame, yaw 0) on the seat with a backrest behind the body
    (``support.backrest_origins``); ``default`` where there is none."""
    facings = facing_in_pose_frame(2.0 * np.pi * np.arange(s.yaw_count) / s.yaw_count)
    found = support.backrest_origins(
        surface, *seat_window_m(a), facings, np.asarray(default),
        min_depth_m=agent.thigh_radius_m, rise_m=s.backrest_rise_m, gap_m=tuple(s.backrest_gap_m),
        ahead_m=s.backrest_seat_ahead_m, bridge_m=s.seat_gap_bridge_m,
        max_height_m=s.backrest_max_height_m, front_within_m=s.backrest_front_within_m)
    return [default if o is None else (round(float(o[0]), 9), round(float(o[1]), 9)) for o in found]


def _near_sitting(sc: affordance.TrialScore, a) -> bool:
    """A loose version of the correct-sitting test: the agent came to rest sitting-like on it."""
    rt, lt = sc.contacts[2:4]
    return (rt > 0 and lt > 0 and affordance.back_touched(sc.contacts, a.contact_rule)
            and a.H_min_m < sc.H_m < a.H_max_m and sc.L < 2 * a.L_thr and sc.J < 2 * a.J_thr)


def _bound(top_m: float, n_trials: int, height_power: float = 1.0) -> float:
    """Upper bound of N·H̄^p for a pose whose top is at ``top_m``: H ≤ top (+ slack), N ≤ n_trials."""
    return n_trials * (top_m + _TOP_SLACK_M) ** height_power


def score_trials(trials, settings: Settings) -> list[affordance.TrialScore]:
    """The scores of raw trial records (``affordance.score_trial`` against C_key)."""
    a = settings.affordance
    axes_ref = agent_mod.link_reference_axes(a.link_reference)
    return [affordance.score_trial(t.joint_positions, t.scored_axes, t.contact_counts, t.thigh_contact_z_m, a,
                                   agent_mod.C_KEY, axes_ref, t.thigh_seat_depth_m, t.back_width_m,
                                   t.seat_width_m, t.seat_hole_radius_m, t.seat_hollow_depth_m) for t in trials]


def imagine_functional_poses(obj, poses, agent, settings: Settings, runner: TrialRunner,
                             progress=None) -> list[PoseOutcome]:
    """Run and score the sitting trials of every stable pose (with the configured shortcuts).

    Poses are visited in discovery order, or, when ``prune_poses`` is on, by decreasing upper
    bound of N·H̄^p; a pose is skipped only when that bound is strictly below the best one found,
    so the candidate, N_cand and S_cand are exactly those of the full protocol.  Decisions are
    taken between whole poses, so results do not depend on the number of workers.
    """
    s = settings.sitting
    a = settings.affordance
    n_trials = s.yaw_count * s.position_count
    height_mean, power = settings.decision.candidate_height_mean, settings.decision.candidate_height_power
    tops = [top_height_m(obj, p.R_world_obb, p.com_height_m) for p in poses]
    order = list(range(len(poses)))
    if s.prune_poses:
        order.sort(key=lambda k: -_bound(tops[k], n_trials, power))
    outcomes: list[PoseOutcome | None] = [None] * len(poses)
    best_val = 0.0
    for done, k in enumerate(order):
        if progress:
            progress("sitting trials (stable poses)", done, len(order))
        if s.skip_low_poses and too_low(tops[k], a):
            outcomes[k] = PoseOutcome(k, "skipped_low", tops[k])
            continue
        if s.prune_poses and best_val > 0 and _bound(tops[k], n_trials, power) < best_val:
            outcomes[k] = PoseOutcome(k, "pruned", tops[k])
            continue
        # The support test and the drop origin read the same raster: build it once per pose.
        surface = (support.pose_surface(obj, poses[k], cell_m=s.support_cell_m)
                   if (s.skip_unsupported_poses or s.skip_backless_poses or s.drop_origin != "obb_centre"
                       or s.drop_height_rule != "top")
                   else None)
        if s.skip_unsupported_poses and not surface.supporting(*seat_window_m(a)).any():
            outcomes[k] = PoseOutcome(k, "skipped_unsupported", tops[k])
            continue
        if s.skip_narrow_poses:
            _, depth = pose_seat_depth(obj, poses[k], k, settings)
            if float(depth.max(initial=0.0)) < agent.thigh_radius_m:
                outcomes[k] = PoseOutcome(k, "skipped_narrow", tops[k])
                continue
        if s.skip_backless_poses and support.back_rise_m(
                surface, *seat_window_m(a), min_depth_m=agent.thigh_radius_m, reach_m=s.back_reach_m,
                bridge_m=s.seat_gap_bridge_m) < s.back_rise_m:
            outcomes[k] = PoseOutcome(k, "skipped_backless", tops[k])
            continue
        origin = (0.0, 0.0)
        if s.drop_origin != "obb_centre":
            o = support.support_origin(surface, *seat_window_m(a), bridge_m=s.seat_gap_bridge_m)
            origin = (round(float(o[0]), 9), round(float(o[1]), 9))
        origins = [origin] * s.yaw_count
        if s.drop_origin == "backrest":
            origins = _backrest_origins(surface, origin, agent, s, a)
        heights = None
        if s.drop_height_rule == "clearance":
            heights = clearance_base_heights_m(surface, agent, origins, tops[k], sit_spacing_m(obj, s), s)
        trials, scores = [], []
        status = "evaluated"
        # Chunks of one trial per yaw, cycling the drop position with the yaw (chunk c runs yaw
        # y at position (y + c) mod P), so each chunk samples every yaw and every position; the
        # futility stop decides between whole chunks: the same decision for any worker count.
        for j in range(s.position_count):
            chunk = [TrialSpec(k, y, (y + j) % s.position_count, origins[y],
                               base_height_m=None if heights is None else float(heights[y, (y + j) % s.position_count]))
                     for y in range(s.yaw_count)]
            got = runner.run(chunk)
            trials += got
            scores += score_trials(got, settings)
            if (s.futility_stop and j + 1 < s.position_count
                    and not any(_near_sitting(sc, a) for sc in scores)):
                status = "abandoned"
                break
        # Report trials in the canonical (yaw, position) order whatever the chunking.
        order_idx = sorted(range(len(trials)), key=lambda i: (trials[i].spec.yaw_index, trials[i].spec.position_index))
        trials = [trials[i] for i in order_idx]
        scores = [scores[i] for i in order_idx]
        ps = affordance.pose_score(scores)
        best = None
        for i, sc in enumerate(scores):
            if sc.correct and (best is None or sc.J * sc.L < scores[best].J * scores[best].L):
                best = i
        outcomes[k] = PoseOutcome(k, status, tops[k], ps, tuple(trials), tuple(scores), best)
        best_val = max(best_val, affordance.ranking_value(ps, height_mean, power))
    if progress:
        progress("sitting trials (stable poses)", len(order), len(order))
    return outcomes  # type: ignore[return-value]
