"""Is a seat a lid over a hollow?  What the object's own mesh shows under a sitting body.

A body sits on a toilet's closed lid, a lidded box or a cabinet's top as it sits on a chair's
seat: the collision hulls make each a solid block, and the paper's test has nothing that tells
them apart.  The object's own mesh does.  Under the lid, a plate a few centimetres thick, lies a
hollow (the bowl, the inside of the box or cabinet) that the object's walls close on every side.
Under a chair's seat board the space opens between its legs; a cushion is thicker than a lid,
and a seat of one face or of duplicated faces has no underside to tell.

The mesh is taken as it is, soup included: a vertical line through the seat point crosses its
faces at heights, whichever way they are wound, and horizontal lines from inside the hollow
either meet a face or leave the object.

Frames: the pose frame of :mod:`chair_imagination.support` (the stable pose at yaw 0, OBB centre
on the z axis, floor at z = 0); metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .support import plan_barycentric, plan_det, pose_mesh_triangles

__all__ = ["PoseMesh", "pose_mesh", "vertical_crossings_m", "horizontal_reach_m", "seat_hollow_depth_m"]

#: How far (m) above or below the seat point (the thighs' mean contact point, on the hulls) the
#: mesh's top must lie for the point to be on it: where a body can reach, the refined hulls stand
#: at most ``preprocess.refine_tol_m`` (2 cm) above the mesh.
_TOP_WITHIN_M = 0.05

#: Horizontal directions that must all meet the mesh from inside a hollow for it to be closed.
_DIRECTIONS = 16

#: How wide (m) a hollow must be across, in every direction, to be one: the space inside a leg
#: or a post under the seat is closed too, but it is the inside of a solid part.
_MIN_ACROSS_M = 0.10


@dataclass(frozen=True)
class PoseMesh:
    """An object's mesh in a stable pose, ready for line queries.

    Attributes
    ----------
    triangles_m : (t, 3, 3) float
        Every face, pose frame.
    lo_m, hi_m : (t, 3) float
        Each face's bounding box.
    """

    triangles_m: np.ndarray
    lo_m: np.ndarray
    hi_m: np.ndarray

    @classmethod
    def from_triangles(cls, triangles_m: np.ndarray) -> "PoseMesh":
        tri = np.asarray(triangles_m, float).reshape(-1, 3, 3)
        return cls(tri, tri.min(axis=1), tri.max(axis=1))


def pose_mesh(obj, pose) -> PoseMesh:
    """``obj``'s own mesh (not its hulls) in a stable pose, in the pose frame."""
    return PoseMesh.from_triangles(pose_mesh_triangles(obj, pose))


def vertical_crossings_m(mesh: PoseMesh, x_m: float, y_m: float) -> np.ndarray:
    """Heights (k,) m, highest first, at which the vertical line through (x, y) crosses a face.

    Faces seen edge-on (vertical walls) are not crossed; a point on a shared edge counts once per
    face that holds it."""
    lo, hi = mesh.lo_m, mesh.hi_m
    near = np.flatnonzero((lo[:, 0] <= x_m) & (hi[:, 0] >= x_m) & (lo[:, 1] <= y_m) & (hi[:, 1] >= y_m))
    t = mesh.triangles_m[near]
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = (t[:, k].T for k in range(3))
    det = plan_det(ax, ay, bx, by, cx, cy)
    flat = np.abs(det) > 1e-14
    l1, l2, l3 = plan_barycentric(ax, ay, bx, by, cx, cy, np.where(flat, det, 1.0), x_m, y_m)
    inside = flat & (l1 >= 0) & (l2 >= 0) & (l3 >= 0)
    z = (l1 * az + l2 * bz + l3 * cz)[inside]
    return np.sort(z)[::-1]


def horizontal_reach_m(mesh: PoseMesh, origin_m, max_m: float, directions: int = _DIRECTIONS) -> np.ndarray:
    """Distance (m) from ``origin_m`` (3,) to the first face along each of ``directions`` evenly
    spaced horizontal rays (d,), the first at +x; inf where none lies within ``max_m``.

    (Möller–Trumbore over the faces that could be met: one query per trial does not pay for
    building a spatial tree of a large mesh.)"""
    o = np.asarray(origin_m, float).reshape(3)
    lo, hi = mesh.lo_m, mesh.hi_m
    near = np.flatnonzero((lo[:, 2] <= o[2]) & (hi[:, 2] >= o[2])
                          & (lo[:, 0] <= o[0] + max_m) & (hi[:, 0] >= o[0] - max_m)
                          & (lo[:, 1] <= o[1] + max_m) & (hi[:, 1] >= o[1] - max_m))
    out = np.full(directions, np.inf)
    if not len(near):
        return out
    t = mesh.triangles_m[near]
    e1, e2, s = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0], o - t[:, 0]
    q = np.cross(s, e1)
    angle = 2.0 * np.pi * np.arange(directions) / directions
    for k, d in enumerate(np.stack([np.cos(angle), np.sin(angle), np.zeros(directions)], axis=1)):
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        ok = np.abs(det) > 1e-15
        inv = 1.0 / np.where(ok, det, 1.0)
        u = np.einsum("ij,ij->i", s, p) * inv
        v = (q @ d) * inv
        dist = np.einsum("ij,ij->i", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (dist > 1e-9) & (dist <= max_m)
        if hit.any():
            out[k] = dist[hit].min()
    return out


def seat_hollow_depth_m(mesh: PoseMesh, point_m, lid_m: tuple[float, float], reach_m: float) -> float:
    """How deep a closed hollow lies under a lid at a sitting body's seat point (pose frame).

    Down the vertical line through ``point_m`` (3,): the mesh's top there (within 5 cm of the
    point), the lowest face within ``lid_m[1]`` below it (the lid's underside, at least
    ``lid_m[0]`` below the top: duplicated faces are not a lid), and the next face below that
    (the hollow's floor).  The hollow is closed when every one of 16 horizontal rays from the
    middle of the gap meets the mesh within ``reach_m``, and it is a hollow, not the inside of a
    leg or a post, when it is at least 10 cm across in each of their 8 directions.

    Returns the gap's height (m) for a closed hollow under a lid; 0 when the point is not on the
    mesh's top, the top is not a lid, nothing lies under it, the space under it opens to the
    outside or is narrower than that; NaN when the point is unknown.
    """
    p = np.asarray(point_m, float).reshape(-1)
    if not np.isfinite(p[:3]).all():
        return float("nan")
    z = vertical_crossings_m(mesh, p[0], p[1])
    z = z[z <= p[2] + _TOP_WITHIN_M]
    if not len(z) or z[0] < p[2] - _TOP_WITHIN_M:
        return 0.0
    lid = z[z > z[0] - lid_m[1]]
    underside = float(lid.min())
    if z[0] - underside < lid_m[0]:
        return 0.0
    below = z[z < underside]
    if not len(below):
        return 0.0
    floor = float(below[0])
    reach = horizontal_reach_m(mesh, (p[0], p[1], 0.5 * (underside + floor)), reach_m)
    half = _DIRECTIONS // 2
    if not np.isfinite(reach).all() or np.min(reach[:half] + reach[half:]) < _MIN_ACROSS_M:
        return 0.0
    return underside - floor
