"""The whole method on one object: preprocess → stable poses → sitting trials → verdict."""

from __future__ import annotations

import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Literal, Union, overload

import numpy as np
import trimesh

from . import affordance
from ._version import __version__
from .agent import build_agent
from .io import UNITS_M, InputError, as_single_mesh, load_mesh, validate_mesh
from .physics import make_world
from .preprocess import prepare
from .settings import DEFAULT_PRESET, Settings
from .seats import imagine_seat_kind, imagine_seats, seat_record
from .sitting import TrialRunner, imagine_functional_poses
from .stability import R_from_euler, imagine_stable_poses
from .verdict import Pose, StablePoseReport, Verdict, pose_in_mesh_frame

__all__ = ["imagine", "versions", "Imagination", "export_upright", "UPRIGHT_SUFFIXES"]

#: Formats :func:`export_upright` writes (trimesh's exporters).
UPRIGHT_SUFFIXES = (".glb", ".obj", ".ply", ".stl")


def versions(engine: str = "pybullet") -> dict:
    """Versions of everything that can change a verdict."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"chair_imagination": __version__, "python": platform.python_version(),
           "numpy": np.__version__, "trimesh": trimesh.__version__}
    for pkg in ("scipy", "pybullet", "coacd", "mujoco"):
        if pkg == "mujoco" and engine != "mujoco":
            continue
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            pass
    out["engine"] = engine
    return out


@dataclass(frozen=True)
class Imagination:
    """Everything computed for one object, for renders and diagnostics (``imagine(keep=True)``).

    Attributes
    ----------
    verdict : Verdict
        What ``imagine`` returns without ``keep``.
    obj : PreparedObject
        The preprocessed object (OBB frame, hulls, mass properties).
    mesh : trimesh.Trimesh
        The input mesh as loaded (metres, file frame).
    poses : list of StablePose
        Its distinct stable poses, in discovery order.
    drops : list
        Every drop of the stability stage.
    agent : AgentModel
        The body, sized for this object.
    outcomes : list of PoseOutcome
        The sitting trials and scores of every stable pose.
    settings : Settings
        The settings it was computed with.
    seats : list of Seat
        A chair's seats in the pose frame of its functional pose (``verdict.seats`` reports them).
    probes : list
        A chair's probe trials beside its best sitting, as (SittingTrial, TrialScore), or the
        perch trials of the backless-seat test (SittingTrial).
    """

    verdict: Verdict
    obj: Any
    mesh: trimesh.Trimesh
    poses: list
    drops: list
    agent: Any
    outcomes: list
    settings: Settings
    seats: list = ()
    probes: list = ()


MeshInput = Union[str, os.PathLike, trimesh.Trimesh, trimesh.Scene]


@overload
def imagine(mesh_or_path: MeshInput, settings: Settings | None = None, *, units: str = "m", scale: float = 1.0,
            name: str | None = None, keep: Literal[False] = False,
            progress: Callable[[str, int, int], None] | None = None) -> Verdict: ...


@overload
def imagine(mesh_or_path: MeshInput, settings: Settings | None = None, *, units: str = "m", scale: float = 1.0,
            name: str | None = None, keep: Literal[True],
            progress: Callable[[str, int, int], None] | None = None) -> Imagination: ...


def imagine(mesh_or_path: MeshInput, settings: Settings | None = None,
            *, units: str = "m", scale: float = 1.0, name: str | None = None, keep: bool = False,
            progress: Callable[[str, int, int], None] | None = None) -> Verdict | Imagination:
    """Decide whether an object is a chair by imagining sitting on it.

    Parameters
    ----------
    mesh_or_path : str, path-like, trimesh.Trimesh or trimesh.Scene
        A mesh file (OBJ, OFF, STL, PLY, GLB/GLTF), a mesh or a scene (its geometry with
        every node's transform applied), in any orientation.
    settings : Settings, optional
        Defaults to ``Settings.preset("fast")``, the recommended configuration; pass
        ``Settings()`` for the paper's protocol and values.
    units, scale :
        Unit of the file's coordinates ("m", "cm", "mm", "in") and an extra factor.
    name : str, optional
        Label used in the verdict and messages (defaults to the path).
    keep : bool
        Return an :class:`Imagination` (with the verdict as ``.verdict``) instead of the verdict.
    progress : callable, optional
        Called as ``progress(stage, done, total)`` as the stages advance.

    Returns
    -------
    Verdict (or Imagination with ``keep=True``)

    Raises
    ------
    InputError
        The mesh cannot be used (the message names the file and the problem).
    """
    s = settings or Settings.preset(DEFAULT_PRESET)
    t_start = time.perf_counter()
    label, mesh = _input_mesh(mesh_or_path, units, scale, name)
    obj = prepare(mesh, s.preprocess, name=label, seed=s.seed)
    t_pre = time.perf_counter()

    world = make_world(s.engine)
    try:
        if progress:
            progress("stable poses", 0, 1)
        poses, drops = imagine_stable_poses(world, obj, s.stability, seed=s.seed)
        if progress:
            progress("stable poses", 1, 1)
        t_stable = time.perf_counter()
        agent = build_agent(obj.extents_m, s.agent)
        if s.workers > 1:
            world.close()
        runner = TrialRunner(obj, poses, agent, s)
        try:
            outcomes = imagine_functional_poses(obj, poses, agent, s, runner, progress=progress)
            t_func = time.perf_counter()
            decision = _decision(outcomes, s)
            found_seats, probes, perch = [], [], None
            if decision.is_chair:
                found_seats, probes = imagine_seats(obj, poses[decision.cand], outcomes[decision.cand], agent, s,
                                                    runner)
            elif s.seats.perch_yaws > 0:
                found_seats, perch_pose, perch_yaw, probes = imagine_seat_kind(obj, poses, agent, s, runner)
                perch = (perch_pose, perch_yaw) if found_seats else None
        finally:
            runner.close()
    finally:
        world.close()
    t_seats = time.perf_counter()

    verdict = _verdict(label, obj, poses, drops, agent, outcomes, s, decision, found_seats, perch, len(probes),
                       timings={"preprocess": t_pre - t_start, "stable": t_stable - t_pre,
                                "functional": t_func - t_stable, "seats": t_seats - t_func,
                                "total": t_seats - t_start})
    if keep:
        return Imagination(obj=obj, poses=poses, drops=drops, agent=agent, outcomes=outcomes,
                           verdict=verdict, settings=s, mesh=mesh, seats=found_seats, probes=probes)
    return verdict


def _input_mesh(mesh_or_path: MeshInput, units: str, scale: float, name: str | None) -> tuple[str, trimesh.Trimesh]:
    """(label, mesh in metres) of what ``imagine`` was handed; InputError when it cannot be used."""
    if isinstance(mesh_or_path, (str, os.PathLike)):
        return name or str(mesh_or_path), load_mesh(mesh_or_path, units=units, scale=scale)
    if not isinstance(mesh_or_path, (trimesh.Trimesh, trimesh.Scene)):
        raise InputError(f"{name or mesh_or_path!r}: expected a file path, a trimesh.Trimesh or a trimesh.Scene")
    label = name or "<mesh>"
    if isinstance(mesh_or_path, trimesh.Trimesh):
        mesh = mesh_or_path.copy()
    elif not mesh_or_path.geometry:
        raise InputError(f"{label}: the scene holds no geometry")
    else:  # flattened as a scene file is: every node's transform applied, only triangles kept
        mesh = as_single_mesh(mesh_or_path, label, "scene")
    if units != "m" or scale != 1.0:
        mesh.apply_scale(UNITS_M[units] * scale)
    validate_mesh(mesh, label)
    return label, mesh


@dataclass(frozen=True)
class _Decision:
    cand: int | None
    cand_score: affordance.PoseScore | None
    S: float
    N: int
    is_chair: bool


def _decision(outcomes, s: Settings) -> _Decision:
    """The candidate pose, S_cand, N_cand and the decision (paper §III-C)."""
    scores = [o.score for o in outcomes]
    cand = affordance.select_candidate(scores, s.decision.candidate_height_mean, s.decision.candidate_height_power)
    cand_score = scores[cand] if cand is not None else None
    S = affordance.sitting_quality(cand_score, s.decision.quality)
    N = cand_score.N if cand_score is not None else 0
    return _Decision(cand, cand_score, float(S), int(N), bool(affordance.decide(S, N, s.decision)))


def _verdict(label, obj, poses, drops, agent, outcomes, s: Settings, decision: _Decision, found_seats: list,
             perch: tuple | None, n_probes: int, timings) -> Verdict:
    cand, S, N, is_chair = decision.cand, decision.S, decision.N, decision.is_chair

    reports = []
    for p, o in zip(poses, outcomes):
        ps = o.score
        in_mesh = pose_in_mesh_frame(p.R_world_obb, p.com_height_m, obj)
        reports.append(StablePoseReport(
            rotation_world_from_mesh=in_mesh.rotation_world_from_mesh, up_in_mesh_frame=in_mesh.up_in_mesh_frame,
            com_height_m=round(p.com_height_m, 6), top_height_m=round(o.top_height_m, 6), n_drops=p.n_drops,
            status=o.status, correct_sittings=ps.N if ps else (0 if o.status.startswith("skipped") else None),
            n_trials=ps.n_trials if ps else 0,
            mean_sitting_height_m=(ps.H_mean_correct_m if ps and ps.N else None),
            mean_joint_score=(ps.J_mean if ps and ps.N else None),
            mean_link_score=(ps.L_mean if ps and ps.N else None),
            sitting_quality=(affordance.sitting_quality(ps, s.decision.quality) if ps else None)))

    best_trial = None
    functional = None
    seat_pose, seat_yaw = None, 0.0  # the world frame the seats are given in
    if cand is not None:
        o = outcomes[cand]
        t = o.trials[o.best_trial]
        sc = o.trial_scores[o.best_trial]
        best_trial = {"pose_index": cand, "yaw_rad": round(t.yaw_rad, 9),
                      "position_index": t.spec.position_index, "J": sc.J, "L": sc.L, "H_m": sc.H_m,
                      "contacts": dict(zip(affordance.CONTACT_LINKS, sc.contacts)), "steps": t.steps,
                      "end": t.end}
        if is_chair:  # the orientation the agent sat best in
            functional = _turned(poses[cand], t.yaw_rad, obj)
            seat_pose, seat_yaw = functional, t.yaw_rad
    if perch is not None:  # a backless seat: the frame of its best perch
        k, seat_yaw = perch
        seat_pose = _turned(poses[k], seat_yaw, obj)
    seat_records = [seat_record(seat, seat_yaw, seat_pose) for seat in found_seats] if seat_pose else []
    seat_kind = "back" if is_chair else ("backless" if seat_records else "none")

    n_steps = [t.steps for o in outcomes for t in o.trials]
    trials = {"per_pose": s.sitting.yaw_count * s.sitting.position_count, "run": len(n_steps),
              "mean_steps": float(np.mean(n_steps)) if n_steps else 0.0,
              "seat_trials": int(n_probes),
              "drops": len(drops), "stable_drops": int(sum(d.stable for d in drops)),
              "mean_drop_steps": float(np.mean([d.steps for d in drops])) if drops else 0.0}
    warnings = []
    if not poses:
        warnings.append("no drop came to rest: the object has no stable pose")
    return Verdict(
        file=label, is_chair=bool(is_chair), sitting_quality=float(S), correct_sittings=int(N),
        functional_pose=functional, candidate_pose_index=cand, best_trial=best_trial, stable_poses=reports,
        object={"extents_m": np.round(obj.extents_m, 6).tolist(), "mass_kg": round(obj.mass_kg, 6),
                "com_obb_m": np.round(obj.com_obb_m, 6).tolist(), **obj.info},
        agent={"scale": round(agent.scale, 6), "standing_height_m": round(agent.standing_height_m, 4),
               "mass_kg": round(agent.total_mass_kg, 4)},
        trials=trials, timings_s={k: round(v, 4) for k, v in timings.items()},
        settings=s.to_dict(), versions=versions(s.engine), seed=s.seed, warnings=warnings,
        sittable=seat_kind != "none", seat_kind=seat_kind, seat_pose=seat_pose, seats=seat_records)


def _turned(pose, yaw_rad: float, obj) -> Pose:
    """The input mesh's pose in the world of a stable pose turned by ``yaw_rad`` about z."""
    roll, pitch = pose.roll_pitch
    return pose_in_mesh_frame(R_from_euler(roll, pitch, yaw_rad), pose.com_height_m, obj)


def default_example() -> Path:
    """The example mesh bundled with the package."""
    return Path(__file__).parent / "data" / "example_chair.obj"


def export_upright(im: Imagination, path: str | os.PathLike) -> Path | None:
    """Write ``im``'s mesh turned into its functional pose (see :meth:`Pose.apply
    <chair_imagination.verdict.Pose.apply>`) to ``path`` (.glb, .obj, .ply or .stl), atomically.

    Returns the path, or None for an object with no functional pose (not a chair).  Raises
    OSError when the file cannot be written.
    """
    from ._proc import atomic_write_bytes

    path = Path(path)
    if path.suffix.lower() not in UPRIGHT_SUFFIXES:
        raise ValueError(f"{path}: an upright mesh is written as {', '.join(UPRIGHT_SUFFIXES)}")
    pose = im.verdict.functional_pose
    if pose is None:
        return None
    upright = pose.apply(im.mesh)
    return atomic_write_bytes(path, upright.export(file_type=path.suffix.lower().lstrip(".")))
