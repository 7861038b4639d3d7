"""The imagined sitting as a glTF scene: the object as it rested in the shown trial, the body's
links as the simulation's primitives (coloured as in the renders) and a marker with a facing
arrow per seat.  World frame of the simulation: z up, the floor at z = 0, metres; for a chair
the functional pose (a sitter on seat 1 faces +x).  glTF itself is y-up: trimesh's exporter
writes the scene as it is, so the root node turns z-up into y-up for viewers."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import trimesh

from .. import agent as agent_mod
from ..sitting import TrialSpec, trial_placement
from .replay import choose_trial, record_trial
from .scene import _AGENT_HEAD_RGBA, _AGENT_RGBA, _AGENT_THIGH_RGBA, _OBJECT_RGBA, SEAT_RGBA, seat_marker

if TYPE_CHECKING:
    from ..pipeline import Imagination

__all__ = ["imagined_scene", "export_scene"]

#: glTF is y-up; the simulation is z-up.
_Z_UP_TO_Y_UP = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0], [0, -1.0, 0, 0], [0, 0, 0, 1.0]])


def _material(rgba) -> trimesh.visual.TextureVisuals:
    mat = trimesh.visual.material.PBRMaterial(baseColorFactor=[int(round(255 * c)) for c in rgba],
                                              metallicFactor=0.0, roughnessFactor=0.8, doubleSided=True)
    return trimesh.visual.TextureVisuals(material=mat)


def _painted(mesh: trimesh.Trimesh, rgba) -> trimesh.Trimesh:
    mesh.visual = _material(rgba)
    return mesh


def _link_shape(spec, scale: float) -> trimesh.Trimesh:
    """One link's primitive in its link frame (capsules along the link's y axis, as simulated)."""
    r = spec.radius * scale
    if spec.shape == "sphere":
        m = trimesh.creation.icosphere(subdivisions=2, radius=r)
    else:
        m = trimesh.creation.capsule(height=spec.length * scale, radius=r, count=[16, 8])
        m.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))  # z axis -> y axis
    m.apply_translation(np.asarray(spec.offset, float) * scale)
    return m


def _obb_pose(obj, T_world_mesh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R_world_obb, COM in the world) of the object placed by a mesh → world transform.

    x_obb = R_obb_from_mesh · x_mesh + t_obb_from_mesh, so x_world = R_wm · x_mesh + t_wm =
    R_wm · R_obb_from_mesh^T · (x_obb − t_obb_from_mesh) + t_wm."""
    R_wm, t_wm = T_world_mesh[:3, :3], T_world_mesh[:3, 3]
    R = R_wm @ obj.R_obb_from_mesh.T
    com = R @ (np.asarray(obj.com_obb_m, float) - obj.t_obb_from_mesh_m) + t_wm
    return R, com


def imagined_scene(im: "Imagination") -> trimesh.Scene:
    """The scene of ``im`` (see module docstring).

    Nodes: ``object``; ``body_<link>`` for every shaped link of the body when a trial ran (the
    chair's best sitting, or a non-chair's best attempt, re-run to its last step); ``seat_<k>``
    and ``seat_<k>_facing`` for each seat of the verdict.  Raises ValueError when the object has
    no stable pose to show.
    """
    v = im.verdict
    # A backless seat's frame is its perch, not the paper's trials: the object alone, posed so.
    shown = choose_trial(im) if v.seat_kind != "backless" else None
    scene = trimesh.Scene(base_frame="world")
    obj = im.obj
    V_local = np.asarray(obj.vertices_obb_m, float) - np.asarray(obj.com_obb_m, float)
    last = None
    if v.seat_kind == "backless" and v.seat_pose is not None:
        R, com = _obb_pose(obj, v.seat_pose.matrix)
    elif shown is not None:
        rec = record_trial(im, shown.pose_index, shown.trial_index)
        last = rec.frames[-1]
        com, R = last.object_com_m, last.R_world_obb
    elif im.poses:
        R, com, _ = trial_placement(obj, im.poses[0], TrialSpec(0, 0, 0), im.settings.sitting)
    else:
        raise ValueError(f"{v.file}: no stable pose: nothing to stand on the floor")
    root = "z_up"
    scene.graph.update(frame_to=root, frame_from="world", matrix=_Z_UP_TO_Y_UP)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, com
    body = trimesh.Trimesh(V_local, np.asarray(obj.faces), process=False)
    scene.add_geometry(_painted(body, _OBJECT_RGBA), node_name="object", geom_name="object",
                       parent_node_name=root, transform=T)
    if last is not None:
        link_index = {name: k for k, name in enumerate(agent_mod.LINK_NAMES)}
        agent = im.agent
        for spec in agent_mod.LINKS:
            if spec.shape == "none" or spec.name not in link_index:
                continue
            if spec.name in ("left_shoulder", "right_shoulder") and not agent.settings.upper_arms:
                continue
            k = link_index[spec.name]
            rgba = (_AGENT_HEAD_RGBA if k == agent_mod.HEAD else
                    _AGENT_THIGH_RGBA if k in (agent_mod.RIGHT_THIGH, agent_mod.LEFT_THIGH) else _AGENT_RGBA)
            Tl = np.eye(4)
            Tl[:3, :3], Tl[:3, 3] = last.R_world_link[k], last.link_positions_m[k]
            scene.add_geometry(_painted(_link_shape(spec, agent.scale), rgba), node_name=f"body_{spec.name}",
                               geom_name=f"body_{spec.name}", parent_node_name=root, transform=Tl)
    size = im.agent.shoulder_width_m
    for i, seat in enumerate(v.seats, start=1):
        disc, arrow = seat_marker(seat["point_m"]["world"], seat["facing"]["world"], size)
        scene.add_geometry(_painted(disc, SEAT_RGBA), node_name=f"seat_{i}", geom_name=f"seat_{i}",
                           parent_node_name=root)
        scene.add_geometry(_painted(arrow, SEAT_RGBA), node_name=f"seat_{i}_facing", geom_name=f"seat_{i}_facing",
                           parent_node_name=root)
    return scene


def export_scene(im: "Imagination", path: str | os.PathLike) -> Path:
    """Write :func:`imagined_scene` to ``path`` (.glb), atomically; returns the path."""
    from .._proc import atomic_write_bytes

    path = Path(path)
    if path.suffix.lower() != ".glb":
        raise ValueError(f"{path}: a scene is written as .glb")
    return atomic_write_bytes(path, imagined_scene(im).export(file_type="glb"))
