"""The verdict: decision, functional pose in the input mesh's own frame, and the evidence.

World frame of every pose reported: z up, the floor at z = 0, and, for the functional pose, the
orientation in which the agent sat best: **a person sitting on the object faces +x**.

A mesh point maps to the world as ``x_world_m = R · (f · x_file) + t`` where ``R`` is
``rotation_world_from_mesh``, ``t`` is ``translation_world_from_mesh_m`` and ``f`` the unit
factor (``units`` × ``scale``) applied when loading.  ``up_in_mesh_frame`` is the world +z axis
expressed in the file's coordinates (the third row of ``R``): the ground truth the paper scores.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ._proc import to_jsonable

if TYPE_CHECKING:
    import trimesh

    from .preprocess import PreparedObject

__all__ = ["Pose", "StablePoseReport", "Verdict", "pose_in_mesh_frame"]


@dataclass(frozen=True)
class Pose:
    """A pose of the whole input mesh in the world (see module docstring)."""

    rotation_world_from_mesh: list
    translation_world_from_mesh_m: list
    up_in_mesh_frame: list
    com_height_m: float

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) homogeneous transform, mesh (metres, file axes) → world."""
        T = np.eye(4)
        T[:3, :3] = np.asarray(self.rotation_world_from_mesh, float)
        T[:3, 3] = np.asarray(self.translation_world_from_mesh_m, float)
        return T

    def apply(self, mesh: "trimesh.Trimesh", on_floor: bool = True) -> "trimesh.Trimesh":
        """A copy of ``mesh`` (metres, file axes, as :func:`~chair_imagination.io.load_mesh`
        returns it) turned into this pose: world z up, and for the functional pose a sitter
        facing +x.  The OBB centre stays on the world z axis (x = y = 0).  ``on_floor``: shift
        along z so that the mesh's lowest point is exactly on z = 0 (the simulation rests the
        collision hulls, which may lie a few millimetres off the mesh)."""
        out = mesh.copy()
        out.apply_transform(self.matrix)
        if on_floor and len(out.vertices):
            out.apply_translation([0.0, 0.0, -float(out.vertices[:, 2].min())])
        return out


@dataclass(frozen=True)
class StablePoseReport:
    """One stable pose and what the sitting trials found on it."""

    rotation_world_from_mesh: list
    up_in_mesh_frame: list
    com_height_m: float
    top_height_m: float
    n_drops: int
    status: str
    correct_sittings: int | None
    n_trials: int
    mean_sitting_height_m: float | None
    mean_joint_score: float | None
    mean_link_score: float | None
    sitting_quality: float | None


@dataclass(frozen=True)
class Verdict:
    """Result of :func:`chair_imagination.imagine`; ``to_json()`` is the ``classify --json`` output.

    ``sitting_quality`` is S_cand (0 when no pose had a correct sitting) and ``correct_sittings``
    N_cand.  ``functional_pose`` is set only when the object is judged a chair;
    ``candidate_pose_index`` names the best stable pose in every case (the best attempt).
    ``seat_kind`` is "back" for a chair, "backless" for an object that is not a chair by the
    paper's rule but holds a perching body (a stool, bench, ottoman; ``seats.perch_yaws``), else
    "none"; ``sittable`` is ``seat_kind != "none"``.  ``seats`` (the functional pose's own
    first): per seat ``point_m`` and ``facing`` (each as ``{"world": [x, y, z], "mesh": [x, y,
    z]}``: the world frame of ``seat_pose``, and the input mesh's axes in metres),
    ``seat_height_m``, ``seat_depth_m``, ``seat_width_m``, ``has_back`` and ``n_sittings`` (see
    :mod:`chair_imagination.seats`).  ``seat_pose`` is the functional pose for a chair, the
    perching pose (a sitter on seat 1 facing +x) for a backless seat.
    """

    file: str
    is_chair: bool
    sitting_quality: float
    correct_sittings: int
    functional_pose: Pose | None
    candidate_pose_index: int | None
    best_trial: dict | None
    stable_poses: list
    object: dict
    agent: dict
    trials: dict
    timings_s: dict
    settings: dict
    versions: dict
    seed: int
    warnings: list = field(default_factory=list)
    sittable: bool = False
    seat_kind: str = "none"
    seat_pose: Pose | None = None
    seats: list = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return to_jsonable(asdict(self))

    def to_json(self, **kwargs) -> str:
        return json.dumps(self.to_dict(), **kwargs)

    def summary(self) -> str:
        """A few human-readable lines."""
        lines = [f"{self.file}: {'CHAIR' if self.is_chair else 'not a chair'}",
                 f"  sitting quality S = {self.sitting_quality:.3g}, correct sittings N = {self.correct_sittings}"
                 f" (of {self.trials.get('per_pose', 0)} trials in the best pose)",
                 f"  stable poses: {len(self.stable_poses)}"]
        if self.functional_pose is not None:
            up = ", ".join(f"{u:+.3f}" for u in self.functional_pose.up_in_mesh_frame)
            lines.append(f"  functional pose: up = ({up}) in the mesh frame, COM at "
                         f"{self.functional_pose.com_height_m:.3f} m; a sitter faces +x")
        elif self.candidate_pose_index is not None:
            lines.append(f"  best attempt: stable pose {self.candidate_pose_index}")
        if self.seat_kind == "backless":
            lines.append("  a backless seat: it holds a perching body (not a chair by the paper's rule)")
        for k, seat in enumerate(self.seats):
            x, y, z = seat["point_m"]["world"]
            fx, fy, _ = seat["facing"]["world"]
            lines.append(f"  seat {k + 1}: at ({x:+.2f}, {y:+.2f}, {z:.2f}) m facing ({fx:+.2f}, {fy:+.2f}), "
                         f"{seat['seat_width_m']:.2f} m wide, {seat['seat_depth_m']:.2f} m deep, "
                         f"{'with' if seat['has_back'] else 'no'} back, {seat['n_sittings']} sittings")
        t = self.timings_s
        lines.append(f"  time: {t.get('total', 0):.2f} s (preprocess {t.get('preprocess', 0):.2f}, "
                     f"stable {t.get('stable', 0):.2f}, functional {t.get('functional', 0):.2f})")
        lines.extend(f"  warning: {w}" for w in self.warnings)
        return "\n".join(lines)


def pose_in_mesh_frame(R_world_obb: np.ndarray, com_height_m: float, obj: "PreparedObject") -> Pose:
    """Express a world pose of the OBB frame as a pose of the input mesh.

    The object is placed with its OBB centre on the world z axis and its COM at ``com_height_m``.
    """
    R_world_mesh = np.asarray(R_world_obb) @ obj.R_obb_from_mesh
    Rc = np.asarray(R_world_obb) @ obj.com_obb_m
    t = np.asarray(R_world_obb) @ obj.t_obb_from_mesh_m + np.array([0.0, 0.0, com_height_m - Rc[2]])
    up = R_world_mesh[2] / np.linalg.norm(R_world_mesh[2])
    return Pose(rotation_world_from_mesh=_r(R_world_mesh), translation_world_from_mesh_m=_r(t),
                up_in_mesh_frame=_r(up), com_height_m=round(float(com_height_m), 6))


def _r(a, digits: int = 9) -> list:
    return np.round(np.asarray(a, float), digits).tolist()


