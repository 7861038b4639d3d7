"""Stable pose imagination (paper §III-A, method sheet §3).

The object, in its OBB frame, is dropped onto the ground from every orientation of a roll/pitch
grid (yaw 0), released with its OBB centre at ½‖OBB diagonal‖ + 5 cm.  A drop whose last 50 steps
moved the object by less than the thresholds yields a stable pose; stable poses that are equal
up to a yaw and an x-y translation are one (their *equivalence class*), and the first one found
in grid order represents it.

The pure functions (grid, settle test, equivalence, de-duplication) need no engine; only
:func:`drop` and :func:`imagine_stable_poses` run the physics.
"""

from __future__ import annotations

import functools
import math
import warnings
from collections import deque
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from .settings import StabilitySettings

__all__ = ["StablePose", "DropResult", "orientation_grid", "rotation_change", "is_settled",
           "equivalent", "deduplicate", "drop", "imagine_stable_poses", "roll_pitch", "euler_xyz"]

_EZ = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class DropResult:
    """Outcome of one drop.

    Attributes
    ----------
    grid_index : (int, int)
        Indices (i, j) of the initial roll α = i·Δ and pitch β = j·Δ.
    R_world_obb : (3, 3) float
        Final orientation of the OBB frame.
    com_position_m : (3,) float
        Final COM position.
    stable : bool
        Whether the stability test held over the window.
    steps : int
        Steps simulated.
    """

    grid_index: tuple[int, int]
    R_world_obb: np.ndarray
    com_position_m: np.ndarray
    stable: bool
    steps: int


@dataclass(frozen=True)
class StablePose:
    """A representative of one equivalence class of stable poses.

    Attributes
    ----------
    R_world_obb : (3, 3) float
        Resting orientation of the OBB frame, including the yaw it happened to land with.
    com_position_m : (3,) float
        Resting COM position (x, y are wherever the drop ended).
    grid_index : (int, int)
        The first drop that found it.
    n_drops : int
        Drops that ended in this class.
    """

    R_world_obb: np.ndarray
    com_position_m: np.ndarray
    grid_index: tuple[int, int]
    n_drops: int = 1

    @property
    def com_height_m(self) -> float:
        return float(self.com_position_m[2])

    @property
    def up_in_obb(self) -> np.ndarray:
        """World +z expressed in the OBB frame (yaw-invariant description of the pose)."""
        return self.R_world_obb[2].copy()

    @functools.cached_property
    def roll_pitch(self) -> tuple[float, float]:
        # Cached: every sitting trial asks for it, and the conversion goes through scipy.
        return roll_pitch(self.R_world_obb)


def euler_xyz(R: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) with R = Rz(yaw)·Ry(pitch)·Rx(roll) (pybullet / paper convention).

    At pitch ±π/2 roll and yaw are not separable; scipy then sets yaw to 0, which is what the
    paper's "yaw 0" parametrisation needs.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock: handled as documented
        return Rotation.from_matrix(R).as_euler("xyz")


def roll_pitch(R: np.ndarray) -> tuple[float, float]:
    a, b, _ = euler_xyz(R)
    return float(a), float(b)


def R_from_euler(roll: float, pitch: float, yaw: float = 0.0) -> np.ndarray:
    """R = Rz(yaw)·Ry(pitch)·Rx(roll)."""
    return Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix()


# ---------------------------------------------------------------------- pure functions
def orientation_grid(step_rad: float, *, fold_euler_symmetry: bool = False):
    """Initial (i, j, roll, pitch) of the drops: roll, pitch = 0, Δ, 2Δ, ... < 2π.

    With ``fold_euler_symmetry``, orientations with roll ≥ π whose twin (roll − π, π − pitch) is
    also on the grid are left out: R(α, β, 0) = Rz(π)·R(α − π, π − β, 0), the same orientation up
    to a yaw of π, hence the same drop up to a yaw.
    """
    n = int(round(2 * math.pi / step_rad))
    if n < 1 or abs(n * step_rad - 2 * math.pi) > 1e-6:
        raise ValueError(f"grid step {step_rad} does not divide 2π")
    out = []
    for i in range(n):
        for j in range(n):
            if fold_euler_symmetry and n % 2 == 0 and i >= n // 2:
                continue  # twin: (i - n/2, n/2 - j mod n), always on an even grid
            out.append((i, j, i * step_rad, j * step_rad))
    return out


def rotation_change(R_prev: np.ndarray, R: np.ndarray, metric: str) -> float:
    """Size of the change between two orientations: Frobenius ‖R − R_prev‖ or the angle (rad)."""
    if metric == "frobenius":
        return float(np.linalg.norm(R - R_prev))
    c = (np.trace(R_prev.T @ R) - 1.0) / 2.0
    return float(math.acos(min(1.0, max(-1.0, c))))


def is_settled(positions_m: np.ndarray, rotations: np.ndarray, s: StabilitySettings) -> bool:
    """The paper's stability test over a window of consecutive poses.

    Parameters
    ----------
    positions_m : (w + 1, 3) float
        COM positions at consecutive steps.
    rotations : (w + 1, 3, 3) float
        Orientations at the same steps.
    """
    dp, dr = _increments(np.asarray(positions_m, float), np.asarray(rotations, float), s.rotation_metric)
    return _calm_sums(dp, dr, s)


def equivalent(R_a: np.ndarray, z_a: float, R_b: np.ndarray, z_b: float, s: StabilitySettings) -> bool:
    """Whether two stable poses are one up to yaw and x-y translation (see ``equivalence``)."""
    dz = abs(z_a - z_b)
    if s.equivalence == "paper":
        Ra = R_from_euler(*roll_pitch(R_a))
        Rb = R_from_euler(*roll_pitch(R_b))
        return bool(np.linalg.norm(Ra - Rb) < s.equiv_threshold_frobenius and dz < s.equiv_z_threshold_m)
    if s.equivalence == "up_vector":
        c = float(np.clip(np.dot(R_a[2], R_b[2]), -1.0, 1.0))
        return bool(math.acos(c) < s.equiv_threshold_rad and dz < s.equiv_z_threshold_m)
    # reference: relative rotation small, or about the (near) vertical at (near) equal height
    R_diff = R_a @ R_b.T
    rotvec = Rotation.from_matrix(R_diff).as_rotvec()
    angle = float(np.linalg.norm(rotvec))
    if angle < s.equiv_threshold_rad:
        return True
    axis_z = abs(rotvec[2]) / angle
    return bool(1.0 - axis_z < s.equiv_axis_threshold and dz < s.equiv_z_threshold_m)


def deduplicate(drops: list[DropResult], s: StabilitySettings) -> list[StablePose]:
    """Equivalence classes of the stable drops, in order of discovery (grid order)."""
    poses: list[StablePose] = []
    counts: list[int] = []
    for d in drops:
        if not d.stable:
            continue
        for k, p in enumerate(poses):
            if equivalent(p.R_world_obb, p.com_height_m, d.R_world_obb, float(d.com_position_m[2]), s):
                counts[k] += 1
                break
        else:
            poses.append(StablePose(d.R_world_obb, d.com_position_m, d.grid_index))
            counts.append(1)
    return [StablePose(p.R_world_obb, p.com_position_m, p.grid_index, n) for p, n in zip(poses, counts)]


def release_position(obj, R_world_obb: np.ndarray, clearance_m: float) -> np.ndarray:
    """COM position that puts the OBB centre at ½‖diagonal‖ + clearance above the origin.

    The OBB centre (not the COM) is placed, so no orientation starts inside the ground.
    """
    height = 0.5 * obj.diagonal_m + clearance_m
    return np.asarray(R_world_obb) @ obj.com_obb_m + np.array([0.0, 0.0, height])


# ---------------------------------------------------------------------- simulation
def drop(world, body: int, obj, roll: float, pitch: float, s: StabilitySettings,
         grid_index=(0, 0), rng: np.random.Generator | None = None) -> DropResult:
    """Drop the object ``body`` (already in ``world``) from orientation R(roll, pitch, 0)."""
    R0 = R_from_euler(roll, pitch, 0.0)
    world.set_object_pose(body, com_position_m=release_position(obj, R0, s.drop_clearance_m), R_world_obb=R0)
    return _run_drop(world, body, s, grid_index, rng)


def _run_drop(world, body: int, s: StabilitySettings, grid_index, rng) -> DropResult:
    """Simulate the object from where it was placed until the settle test decides."""
    if s.gravity_noise_mps2 > 0:
        return _drop_stepwise(world, body, s, grid_index, rng)
    w = int(s.window_steps)
    n = int(s.max_steps)
    if not s.early_stop:
        # Only the last w + 1 poses enter the test: run the rest in one call.
        world.step(max(0, n - w - 1))
        pos, rot = world.step_poses(body, min(n, w + 1))
        dp, dr = _increments(pos, rot, s.rotation_metric)
        stable = len(dp) == w and _calm_sums(dp, dr, s)
        return DropResult(grid_index, rot[-1], pos[-1], stable, n)
    # Early stop: the test runs every 4 steps once a full window exists.  The poses are recorded
    # in chunks (in C where the engine can), and the test is evaluated at every checkpoint of a
    # chunk; a drop that settles inside a chunk ends at that checkpoint, exactly as if it had
    # been checked step by step (the few steps simulated past it are discarded).
    pos_all = np.empty((n, 3))
    rot_all = np.empty((n, 3, 3))
    dp_all = np.zeros(n)  # dp_all[k]: change from step k to step k + 1 (step 0 = release)
    dr_all = np.zeros(n)
    done = 0
    while done < n:
        k = min(_DROP_CHUNK_STEPS, n - done)
        pos, rot = world.step_poses(body, k)
        pos_all[done:done + k], rot_all[done:done + k] = pos, rot
        if done > 0:  # increments need the previous pose: the release pose has none
            pos, rot = pos_all[done - 1:done + k], rot_all[done - 1:done + k]
        dp, dr = _increments(pos, rot, s.rotation_metric)
        first = done if done > 0 else 1  # step index (1-based) of the first increment here
        dp_all[first - 1:first - 1 + len(dp)] = dp
        dr_all[first - 1:first - 1 + len(dr)] = dr
        done += k
        # Checkpoints: steps t (1-based) with t % 4 == 0 and a full window (t - 1 >= w increments).
        lo = max(done - k + 1, w + 1)
        for t in range(lo + (-lo) % 4, done + 1, 4):
            if _calm_sums(dp_all[t - 1 - w:t - 1], dr_all[t - 1 - w:t - 1], s):
                return DropResult(grid_index, rot_all[t - 1], pos_all[t - 1], True, t)
    stable = n - 1 >= w and _calm_sums(dp_all[n - 1 - w:n - 1], dr_all[n - 1 - w:n - 1], s)
    return DropResult(grid_index, rot_all[n - 1], pos_all[n - 1], bool(stable), n)


#: Steps recorded per call in an early-stopping drop: larger chunks mean fewer calls but more
#: steps simulated past the settling checkpoint (half a chunk per drop on average).
_DROP_CHUNK_STEPS = 48


def _increments(pos: np.ndarray, rot: np.ndarray, metric: str) -> tuple[np.ndarray, np.ndarray]:
    """Per-step changes of consecutive poses: position (m) and rotation (see rotation_change)."""
    d_pos = np.diff(pos, axis=0)
    dp = np.sqrt(np.einsum("ij,ij->i", d_pos, d_pos))
    if metric == "frobenius":
        d = np.diff(rot, axis=0).reshape(len(rot) - 1, 9)
        dr = np.sqrt(np.einsum("ij,ij->i", d, d))
    else:
        c = (np.einsum("kij,kij->k", rot[:-1], rot[1:]) - 1.0) / 2.0
        dr = np.arccos(np.clip(c, -1.0, 1.0))
    return dp, dr


def _rot_limit(s: StabilitySettings) -> float:
    return s.rot_threshold_frobenius if s.rotation_metric == "frobenius" else s.rot_threshold_rad


def _calm_sums(dp: np.ndarray, dr: np.ndarray, s: StabilitySettings) -> bool:
    """The settle test on per-step changes given as arrays (the recorded drops)."""
    return bool(dp.sum() <= s.pos_threshold_m and dr.sum() <= _rot_limit(s))


def _drop_stepwise(world, body: int, s: StabilitySettings, grid_index, rng) -> DropResult:
    """The drop with gravity noise (the reference's): gravity changes before every step."""
    w = int(s.window_steps)
    n = int(s.max_steps)
    increments: deque = deque(maxlen=w)
    prev = None
    p = R = None
    for step in range(1, n + 1):
        gx, gy = rng.random(2) * s.gravity_noise_mps2
        world.set_gravity((gx, gy, -s.gravity_mps2))
        world.step()
        if s.early_stop or step >= n - w:
            p, R = world.object_pose(body)
            if prev is not None:
                increments.append((float(np.linalg.norm(p - prev[0])),
                                   rotation_change(prev[1], R, s.rotation_metric)))
            prev = (p, R)
            if s.early_stop and step % 4 == 0 and len(increments) == w and _calm(increments, s):
                return DropResult(grid_index, R, p, True, step)
    stable = len(increments) == w and _calm(increments, s)
    return DropResult(grid_index, R, p, stable, n)


def _calm(increments, s: StabilitySettings) -> bool:
    """The settle test on (position, rotation) change pairs, summed in order (stepwise drops)."""
    dp = sum(d for d, _ in increments)
    dr = sum(r for _, r in increments)
    return dp <= s.pos_threshold_m and dr <= _rot_limit(s)


def imagine_stable_poses(world, obj, s: StabilitySettings, *, seed: int = 0):
    """Run every drop of the grid and return (stable poses, drop results).

    ``world`` is reset here and holds the ground and the object; each drop teleports the object
    and zeroes its velocity, so drops do not influence one another.
    """
    world.reset(time_step_s=s.time_step_s, gravity_mps2=s.gravity_mps2, solver_iterations=s.solver_iterations)
    world.add_ground(lateral_friction=1.0)
    R0 = np.eye(3)
    body = world.add_object(obj, com_position_m=release_position(obj, R0, s.drop_clearance_m), R_world_obb=R0,
                            restitution=s.restitution, lateral_friction=s.lateral_friction)
    rng = np.random.default_rng(seed)
    drops = []
    for i, j, roll, pitch in orientation_grid(s.grid_step_rad, fold_euler_symmetry=s.fold_euler_symmetry):
        drops.append(drop(world, body, obj, roll, pitch, s, (i, j), rng))
    for k, (R, z) in enumerate(resting_orientations(obj, s.rest_poses)):
        drops.append(settle_from_rest(world, body, R, z, s, (-1, k), rng))
    return deduplicate(drops, s), drops


def resting_orientations(obj, n: int) -> list[tuple[np.ndarray, float]]:
    """The ``n`` most likely quasi-static resting orientations of an object, largest first.

    An object rests quasi-statically on a face of its convex hull over which its centre of mass
    lies (trimesh ``poses.compute_stable_poses`` on the hull of the collision hulls, with the
    COM; likelihood: the solid angle of the face's basin).  Returns (R_world_obb, COM height m).
    """
    if n <= 0:
        return []
    hull = trimesh.convex.convex_hull(obj.hull_points_obb())
    with warnings.catch_warnings():
        # Sliver faces of the hull give 0/0 in trimesh's basin areas; their poses get weight 0.
        warnings.simplefilter("ignore", RuntimeWarning)
        transforms, probs = trimesh.poses.compute_stable_poses(hull, center_mass=obj.com_obb_m, sigma=0.0,
                                                               n_samples=1, threshold=0.0)
    out = []
    for T in list(transforms)[:n]:
        T = np.asarray(T, float)
        out.append((T[:3, :3], float((T[:3, :3] @ obj.com_obb_m + T[:3, 3])[2])))
    return out


def settle_from_rest(world, body: int, R_world_obb: np.ndarray, com_height_m: float, s: StabilitySettings,
                     grid_index=(-1, 0), rng: np.random.Generator | None = None) -> DropResult:
    """Place the object at rest on the floor (1 mm above it) in an orientation and let it settle.

    The drops of the grid start ½ diagonal + 5 cm up: the impact can topple a light, tall object
    (a sled-base chair on thin runners, a chair on casters) out of a pose it would keep if set
    down, so that no drop ends in it.  The same settle test decides.
    """
    com = np.array([0.0, 0.0, com_height_m + _REST_CLEARANCE_M])
    world.set_object_pose(body, com_position_m=com, R_world_obb=R_world_obb)
    return _run_drop(world, body, s, grid_index, rng)


#: Gap between the floor and an object set down at rest (no initial contact impulse).
_REST_CLEARANCE_M = 0.001
