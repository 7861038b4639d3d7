"""How wide is what holds a sitting body's back?  The object's width at a back contact.

A backrest is a surface that a person leans on, not a post: a body that comes to rest with its
chest against a cart's corner pole is balanced, not supported, and no one would call that thing
a chair.  At the end of a trial the object's surface is sampled in a thin horizontal
slab at each back contact (head, chest, or an upper arm held from behind), and the width of the
piece of the object the contact rests on is measured there: a chair's backrest is tens of
centimetres wide, a pole a few.

Frames: world frame of the trial, metres.  The object's hull surfaces are sampled once in its
OBB frame (:func:`hull_surface_points`) and moved with the object's pose at the trial's end.
"""

from __future__ import annotations

import weakref

import numpy as np
import trimesh

__all__ = ["hull_surface_points", "support_width_m", "back_support_width_m"]

#: Surface sample spacing (m) and the most samples per object.
_SPACING_M = 0.01
_MAX_POINTS = 40000
_CACHE: dict = {}
#: Half the height of the cut through the object at a back contact (m).
_SLAB_M = 0.05


def _samples(obj) -> tuple[np.ndarray, np.ndarray]:
    """(points in the OBB frame, the same relative to the COM) of ``obj``'s hull surfaces, made
    once for the last object seen in this process (checked by identity)."""
    entry = _CACHE.get(id(obj))
    if entry is None or entry[0]() is not obj:
        mesh = trimesh.util.concatenate([trimesh.Trimesh(np.asarray(v, float), np.asarray(f), process=False)
                                         for v, f in obj.hulls])
        n = int(np.clip(mesh.area / _SPACING_M ** 2, 1000, _MAX_POINTS))
        pts, _ = trimesh.sample.sample_surface(mesh, n, seed=0)
        pts = np.asarray(pts, float)
        _CACHE.clear()
        entry = _CACHE[id(obj)] = (weakref.ref(obj), pts, pts - obj.com_obb_m)
    return entry[1], entry[2]


def hull_surface_points(obj) -> np.ndarray:
    """Points (n, 3) on the surfaces of ``obj``'s collision hulls, OBB frame, about one per
    square centimetre (at most 40 000), seeded: the same points on every call.  Cached for the
    last object seen in this process (checked by identity)."""
    return _samples(obj)[0]


def support_width_m(surface_m: np.ndarray, at_m, *, slab_m: float = _SLAB_M, reach_m: float = 0.3,
                    cell_m: float = 0.01, bridge_m: float = 0.08) -> float:
    """Width (m) of the part of the object that one contact point rests on, at its height.

    Parameters
    ----------
    surface_m : (n, 3) float
        Points on the object's surface (world).
    at_m : (3,) float
        The contact point (world).

    The object's points within ``slab_m`` of the contact's height and ``reach_m`` of it
    horizontally are rasterised from above (``cell_m``), pieces less than ``bridge_m`` apart (a
    chair's spindles or slats) are taken as one, and the width of the piece at (or nearest to) the
    contact is returned: its extent along its principal horizontal direction, so a backrest reads
    as wide whichever way the body faces it.  0 where nothing is there.
    """
    from scipy import ndimage

    d = np.asarray(surface_m, float) - np.asarray(at_m, float)
    near = (np.abs(d[:, 2]) < slab_m) & (np.hypot(d[:, 0], d[:, 1]) < reach_m)
    if not near.any():
        return 0.0
    n = int(np.ceil(reach_m / cell_m))
    ij = np.floor(d[near, :2] / cell_m).astype(np.int64) + n
    grid = np.zeros((2 * n + 1, 2 * n + 1), bool)
    grid[ij[:, 0], ij[:, 1]] = True
    # Pieces closer than bridge_m are one: label the raster grown by half of it (a closing would
    # not join the spindles of a one-cell-thin cross-section).
    r = int(round(0.5 * bridge_m / cell_m))
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    labels, _ = ndimage.label(ndimage.binary_dilation(grid, structure=xx * xx + yy * yy <= r * r))
    cells = np.argwhere(grid)
    # The piece whose cells come nearest to the contact (the centre cell).
    k = labels[tuple(cells[np.argmin(np.sum((cells - n) ** 2, axis=1))])]
    piece = cells[labels[grid] == k] * cell_m
    if len(piece) < 2:
        return float(cell_m)
    centred = piece - piece.mean(axis=0)
    axis = np.linalg.svd(centred, full_matrices=False)[2][0]
    along = centred @ axis
    return float(along.max() - along.min() + cell_m)


def back_support_width_m(obj, R_world_obb, com_world_m, back_points_m: np.ndarray) -> float:
    """The widest support at any of a trial's back contacts (m), with the object at
    (``R_world_obb``, ``com_world_m``) at the trial's end; NaN without back contacts."""
    pts = np.asarray(back_points_m, float).reshape(-1, 3)
    if not len(pts):
        return float("nan")
    R = np.asarray(R_world_obb, float)
    com = np.asarray(com_world_m, float)
    local = _samples(obj)[1]
    # Only the samples in the contacts' height slabs move to the world frame (most of the object
    # is elsewhere): the trial's end costs a fraction of a millisecond, not several.
    z = local @ R[2] + com[2]
    near = (z > pts[:, 2].min() - _SLAB_M) & (z < pts[:, 2].max() + _SLAB_M)
    surface = local[near] @ R.T + com
    # Points of one link a few millimetres apart rest on the same piece: one measurement each 2 cm.
    _, first = np.unique(np.floor(pts / 0.02).astype(np.int64), axis=0, return_index=True)
    return max(support_width_m(surface, p) for p in pts[np.sort(first)])
