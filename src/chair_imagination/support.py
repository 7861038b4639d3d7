"""Where could a body dropped from above come to sit?  A height map of an object's top surface.

Seen from above, a body dropped onto the object lands on its *top surface*: at each point of the
floor plan, the highest point of the collision hulls there.  This module rasterises that surface
from the hulls (the upper boundary of a convex hull is made of its upward-facing faces) and marks
the cells where it could carry a seated body: a surface height in the sitting-height window and
a slope within 60° of horizontal.  The same raster of the object's own mesh shows what the hulls
close: a hole under a sitting body's hips (a toilet's bowl, a basin).

Frames: the *pose frame* is the world frame of a sitting trial at yaw 0: the object turned to
R0 = R(α_s, β_s, 0), its OBB centre on the z axis, its COM at the pose's resting height; metres.
A trial at yaw γ sees the same surface turned by Rz(γ) about the z axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .stability import R_from_euler

__all__ = ["TopSurface", "top_surface", "support_origin", "backrest_origins", "back_rise_m", "pose_triangles", "pose_surface",
           "pose_mesh_triangles", "pose_mesh_surface", "to_pose_frame", "seat_depth_map", "bridged", "seat_mask",
           "run_extent", "seat_width_m", "seat_hole_radius_m", "lookup", "plan_det", "plan_barycentric"]


@dataclass(frozen=True)
class TopSurface:
    """The rasterised top surface.

    Attributes
    ----------
    x0, y0 : float
        World position of the centre of cell (0, 0).
    cell_m : float
        Cell size.
    height_m : (nx, ny) float
        Height of the top surface (NaN where no hull is above the floor plan cell).
    normal_z : (nx, ny) float
        z component of the unit normal of the face that forms the top there.
    """

    x0: float
    y0: float
    cell_m: float
    height_m: np.ndarray
    normal_z: np.ndarray

    def centres(self) -> tuple[np.ndarray, np.ndarray]:
        nx, ny = self.height_m.shape
        return (self.x0 + self.cell_m * np.arange(nx)[:, None] + 0 * np.arange(ny)[None, :],
                self.y0 + self.cell_m * np.arange(ny)[None, :] + 0 * np.arange(nx)[:, None])

    def supporting(self, lo_m: float, hi_m: float, min_normal_z: float = 0.5) -> np.ndarray:
        """Cells whose top could carry a seated body: height in [lo, hi], slope ≤ 60°."""
        h = self.height_m
        with np.errstate(invalid="ignore"):
            return np.isfinite(h) & (h >= lo_m) & (h <= hi_m) & (self.normal_z >= min_normal_z)


def top_surface(triangles_world: np.ndarray, cell_m: float = 0.02) -> TopSurface:
    """Rasterise the top surface of convex hulls given as world triangles (t, 3, 3).

    Only triangles facing up (normal z > 0) can form the top; each is scan-converted onto the
    cell centres it covers, keeping the highest.
    """
    tri = np.asarray(triangles_world, float).reshape(-1, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    keep = (n[:, 2] > 1e-12) & (norm > 1e-15)
    tri, nz = tri[keep], (n[keep, 2] / norm[keep])
    if not len(tri):
        return TopSurface(0.0, 0.0, cell_m, np.full((1, 1), np.nan), np.zeros((1, 1)))
    lo = tri[:, :, :2].reshape(-1, 2).min(axis=0)
    hi = tri[:, :, :2].reshape(-1, 2).max(axis=0)
    nx = int(np.ceil((hi[0] - lo[0]) / cell_m)) + 1
    ny = int(np.ceil((hi[1] - lo[1]) / cell_m)) + 1
    height = np.full((nx, ny), -np.inf)
    normal = np.zeros((nx, ny))
    # Every triangle is scan-converted onto the cell centres of its bounding box at once (in
    # chunks of a bounded number of cells); per cell the highest point wins, and among equal
    # heights the first triangle (the order a one-by-one rasteriser would keep).
    x, y = tri[:, :, 0], tri[:, :, 1]
    i0 = np.maximum(np.floor((x.min(axis=1) - lo[0]) / cell_m).astype(np.int64), 0)
    i1 = np.minimum(np.ceil((x.max(axis=1) - lo[0]) / cell_m).astype(np.int64), nx - 1)
    j0 = np.maximum(np.floor((y.min(axis=1) - lo[1]) / cell_m).astype(np.int64), 0)
    j1 = np.minimum(np.ceil((y.max(axis=1) - lo[1]) / cell_m).astype(np.int64), ny - 1)
    (ax, ay, az), (bx, by, bz), (cx, cy, cz) = (tri[:, k].T for k in range(3))
    det = plan_det(ax, ay, bx, by, cx, cy)
    ni, nj = i1 - i0 + 1, j1 - j0 + 1
    cells = np.where((ni > 0) & (nj > 0) & (np.abs(det) >= 1e-18), ni * nj, 0)
    won = []
    for part in _chunks(cells, _RASTER_CHUNK_CELLS):
        n = cells[part]
        t = np.repeat(part, n)
        r = np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n)
        ii = i0[t] + r // nj[t]
        jj = j0[t] + r % nj[t]
        px = lo[0] + cell_m * ii
        py = lo[1] + cell_m * jj
        l1, l2, l3 = plan_barycentric(ax[t], ay[t], bx[t], by[t], cx[t], cy[t], det[t], px, py)
        z = l1 * az[t] + l2 * bz[t] + l3 * cz[t]
        keep = (l1 >= -1e-9) & (l2 >= -1e-9) & (l3 >= -1e-9) & (z > -np.inf)
        won.append((ii[keep] * ny + jj[keep], z[keep], t[keep]))
    if won:
        c, z, t = (np.concatenate(v) for v in zip(*won))
        order = np.lexsort((t, -z, c))
        c, z, t = c[order], z[order], t[order]
        first = np.ones(len(c), bool)  # the first of each cell's run (none where nothing covers a cell)
        first[1:] = c[1:] != c[:-1]
        height.reshape(-1)[c[first]] = z[first]
        normal.reshape(-1)[c[first]] = nz[t[first]]
    height[~np.isfinite(height)] = np.nan
    return TopSurface(float(lo[0]), float(lo[1]), cell_m, height, normal)


def plan_det(ax, ay, bx, by, cx, cy):
    """Twice the signed floor-plan (x-y) area of triangles with corners a, b, c (arrays (n,))."""
    return (by - cy) * (ax - cx) + (cx - bx) * (ay - cy)


def plan_barycentric(ax, ay, bx, by, cx, cy, det, px, py) -> tuple:
    """Barycentric weights (l1, l2, l3) of floor-plan points (px, py) in triangles with corners
    a, b, c, given their :func:`plan_det` (nonzero); all arrays (n,) or broadcastable.  A point
    lies over a triangle where all three are >= 0, at height l1·az + l2·bz + l3·cz."""
    l1 = ((by - cy) * (px - cx) + (cx - bx) * (py - cy)) / det
    l2 = ((cy - ay) * (px - cx) + (ax - cx) * (py - cy)) / det
    return l1, l2, 1.0 - l1 - l2


#: Cells rasterised per chunk in :func:`top_surface` (bounds its memory to a few tens of MB).
_RASTER_CHUNK_CELLS = 1 << 16


def _chunks(sizes: np.ndarray, limit: int) -> list[np.ndarray]:
    """Consecutive index ranges of ``sizes`` whose sums stay within ``limit`` (an element larger
    than the limit is a chunk of its own)."""
    out, start, total = [], 0, 0
    for k, v in enumerate(sizes.tolist()):
        if total and total + v > limit:
            out.append(np.arange(start, k))
            start, total = k, 0
        total += v
    if start < len(sizes):
        out.append(np.arange(start, len(sizes)))
    return out


def support_origin(surface: TopSurface, lo_m: float, hi_m: float, depth_fraction: float = 0.8,
                   bridge_m: float = 0.04) -> np.ndarray:
    """The point nearest the z axis (x-y) along the middle of a seat-like top surface.

    "Along the middle": at least ``depth_fraction`` of the deepest point's distance from the edge
    of the supporting region (the mid-depth of a seat, where the paper's origin lies for an
    ordinary chair), so that a body lands in the seat rather than on its edge.  Returns (0, 0)
    when the z axis itself is over a supporting cell (ordinary chairs: the paper's origin) or
    when nothing supports.  ``bridge_m``: see :func:`seat_depth_map`.
    """
    ok = surface.supporting(lo_m, hi_m)
    if not ok.any():
        return np.zeros(2)
    i0 = int(round(-surface.x0 / surface.cell_m))
    j0 = int(round(-surface.y0 / surface.cell_m))
    if 0 <= i0 < ok.shape[0] and 0 <= j0 < ok.shape[1] and ok[i0, j0]:
        return np.zeros(2)
    depth = seat_depth_map(surface, lo_m, hi_m, bridge_m)
    good = depth >= depth_fraction * float(depth.max())
    X, Y = surface.centres()
    d2 = np.where(good, X * X + Y * Y, np.inf)
    i, j = np.unravel_index(int(np.argmin(d2)), d2.shape)
    return np.array([X[i, j], Y[i, j]])


#: How far the surface falls at a seat's front edge (the calves hang over it).
_FRONT_DROP_M = 0.2
#: The front edge is looked for straight ahead and this far to either side.
_FRONT_CONE_RAD = np.pi / 6

#: How far to either side a "backrest" origin looks for room (half a wide seat).
_HALF_SEAT_M = 0.3


def backrest_origins(surface: TopSurface, lo_m: float, hi_m: float, facings: np.ndarray, default_xy,
                     *, min_depth_m: float, rise_m: float, gap_m: tuple, ahead_m: float,
                     bridge_m: float = 0.04, max_height_m: float = 0.0, front_within_m: float = 0.0) -> list:
    """Per facing direction, where on the seat a body facing that way has a backrest behind it.

    A person about to sit picks a spot on the seat with the back behind them.  For a body facing
    ``f`` (unit, x-y, pose frame), a seat cell ``p`` qualifies when its surface supports (height
    in [lo, hi], slope within 60°, at least ``min_depth_m`` from the seat's edge), the surface
    behind it rises by ``rise_m`` or more somewhere between ``gap_m[0]`` and ``gap_m[1]`` behind
    it (and not closer: the pelvis needs the room), and the seat goes on ``ahead_m`` in front of
    it (the thighs rest on it).  With ``max_height_m`` > 0 only seats up to that height qualify,
    and with ``front_within_m`` > 0 only those whose front edge (the surface drops 20 cm, or
    ends) lies within that distance ahead and 30° to either side: a seat at knee height whose
    front the calves hang over, not a bed before its headboard (facing along it, or turned a
    little towards its side) or a counter before its splashback.  Of the cells that qualify,
    those with the most room to either side (the seat's width across ``f``, at least 80 % of
    the best: between the arms, not beside one), and of those the one nearest ``default_xy``.

    Parameters
    ----------
    facings : (k, 2) float
        Unit facing directions of the body in the pose frame.
    default_xy : (2,) float
        The origin used otherwise (the nearest qualifying cell keeps ordinary chairs' trials
        close to it).

    Returns
    -------
    list of k (2,) float arrays, or None where no cell qualifies.
    """
    h = np.where(np.isfinite(surface.height_m), surface.height_m, -np.inf)
    seat = _seat_cells(surface, lo_m, hi_m, min_depth_m, bridge_m)
    if max_height_m > 0:
        seat &= h <= max_height_m
    out = []
    if not seat.any():
        return [None] * len(facings)
    X, Y = surface.centres()
    c = surface.cell_m
    nx, ny = h.shape
    ii, jj = np.nonzero(seat)
    d2_default = (X[ii, jj] - default_xy[0]) ** 2 + (Y[ii, jj] - default_xy[1]) ** 2
    i_d = int(np.rint((default_xy[0] - surface.x0) / c))
    j_d = int(np.rint((default_xy[1] - surface.y0) / c))
    own = np.flatnonzero((ii == i_d) & (jj == j_d))
    at_default = int(own[0]) if len(own) else None  # index of the default's own cell among the seat cells
    base_h = h[ii, jj]

    def look(grid, f, dists, fill, sel=slice(None)):
        """``grid`` at the seat cells ``sel`` shifted by each of ``dists`` along ``f`` (``fill``
        off the map): (len(dists), cells), all distances in one pass."""
        d = np.asarray(dists, float)[:, None]
        a = ii[sel] + np.rint(f[0] * d / c).astype(int)
        b = jj[sel] + np.rint(f[1] * d / c).astype(int)
        ok = (a >= 0) & (a < nx) & (b >= 0) & (b < ny)
        v = np.full(a.shape, fill, dtype=grid.dtype)
        v[ok] = grid[a[ok], b[ok]]
        return v

    behind_steps = np.arange(c, gap_m[1] + 1e-9, c)
    side_steps = np.arange(c, _HALF_SEAT_M + 1e-9, c)
    ahead_steps = np.arange(c, ahead_m + 1e-9, c)
    edge_steps = np.arange(ahead_m + c, front_within_m + 1e-9, c)
    for f in np.asarray(facings, float):
        rises = look(h, -f, behind_steps, -np.inf) >= base_h + rise_m
        near = rises[behind_steps < gap_m[0]].any(axis=0)  # a rise this close: no room for the pelvis
        back = rises[behind_steps >= gap_m[0]].any(axis=0)
        level = np.abs(look(h, f, ahead_steps, -np.inf) - base_h) < 0.03
        front = (look(seat, f, ahead_steps, False) | level).all(axis=0)
        good = back & ~near & front
        if front_within_m > 0:
            # Straight ahead and 30° to either side: the edge runs across the body's front (a
            # body turned towards a bed's side by its headboard sees the side on one ray only).
            for turn in (-_FRONT_CONE_RAD, 0.0, _FRONT_CONE_RAD):
                cos, sin = np.cos(turn), np.sin(turn)
                ray = np.array([f[0] * cos - f[1] * sin, f[0] * sin + f[1] * cos])
                g = np.flatnonzero(good)
                good[g] = (look(h, ray, edge_steps, -np.inf, g) <= base_h[g] - _FRONT_DROP_M).any(axis=0)
        if not good.any():
            out.append(None)
            continue
        # Room to either side of the qualifying cells: seat cells across f, up to half a seat's
        # width.
        side = np.array([-f[1], f[0]])
        g = np.flatnonzero(good)
        room = np.full(len(g), np.inf)
        for sgn in (-1.0, 1.0):
            free = np.logical_and.accumulate(look(seat, sgn * side, side_steps, False, g), axis=0)
            n_free = free.sum(axis=0)
            room = np.minimum(room, np.where(n_free > 0, side_steps[np.maximum(n_free - 1, 0)], 0.0))
        good[g] = room >= 0.8 * float(room.max())
        if at_default is not None and good[at_default]:
            # The default's own cell qualifies: keep the default itself, not its cell's centre
            # (an ordinary chair keeps the paper's trials exactly).
            out.append(np.asarray(default_xy, float).copy())
            continue
        k = int(np.argmin(np.where(good, d2_default, np.inf)))
        out.append(np.array([X[ii[k], jj[k]], Y[ii[k], jj[k]]]))
    return out


def back_rise_m(surface: TopSurface, lo_m: float, hi_m: float, *, min_depth_m: float, reach_m: float,
                bridge_m: float = 0.04) -> float:
    """How far the top surface rises above a seat within ``reach_m`` of it, at most (m).

    Seat cells are those that could carry a seated body (height in [lo, hi], slope within 60°)
    at least ``min_depth_m`` from their region's edge (gaps up to ``bridge_m`` bridged).  For each,
    the highest cell at most ``reach_m`` from it along both raster axes (a square, which holds
    the disc of that radius: a rise is never missed, one up to √2·reach away may be counted),
    minus its own height; the largest of these.  What touches a sitter's head, chest or upper
    arms rises above the seat near it: a small value means nothing there can hold a back.
    −inf when no cell is a seat.
    """
    from scipy.ndimage import maximum_filter

    seat = _seat_cells(surface, lo_m, hi_m, min_depth_m, bridge_m)
    if not seat.any():
        return float("-inf")
    h = np.where(np.isfinite(surface.height_m), surface.height_m, -np.inf)
    r = int(np.ceil(reach_m / surface.cell_m - 1e-9))
    # A square window is separable (two 1-D passes); a disc is not, and is far slower.
    highest = maximum_filter(h, size=2 * r + 1, mode="constant", cval=-np.inf)
    return float(np.max(highest[seat] - h[seat]))


def _obb_to_pose_frame(points_obb: np.ndarray, obj, R0: np.ndarray, com_height_m: float) -> np.ndarray:
    """Points (n, 3) of the OBB frame in the pose frame of R0 with the COM at ``com_height_m``."""
    out = np.asarray(points_obb, float) @ R0.T
    out[:, 2] += com_height_m - float((R0 @ obj.com_obb_m)[2])
    return out


def pose_triangles(obj, R0: np.ndarray, com_height_m: float) -> np.ndarray:
    """Every hull face (t, 3, 3) in the pose frame (see module docstring)."""
    R0 = np.asarray(R0)
    out = [_obb_to_pose_frame(v, obj, R0, com_height_m)[np.asarray(f)] for v, f in obj.hulls]
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


def pose_surface(obj, pose, cell_m: float = 0.02) -> TopSurface:
    """Top surface of ``obj`` in a stable pose (yaw removed), in the pose frame."""
    roll, pitch = pose.roll_pitch
    return top_surface(pose_triangles(obj, R_from_euler(roll, pitch, 0.0), pose.com_height_m), cell_m)


def pose_mesh_triangles(obj, pose) -> np.ndarray:
    """Every face (t, 3, 3) of ``obj``'s own mesh (not its hulls) in a stable pose, pose frame."""
    roll, pitch = pose.roll_pitch
    return _obb_to_pose_frame(obj.vertices_obb_m, obj, R_from_euler(roll, pitch, 0.0),
                              pose.com_height_m)[np.asarray(obj.faces)]


def pose_mesh_surface(obj, pose, cell_m: float = 0.01) -> TopSurface:
    """Top surface of ``obj``'s own mesh (not its hulls) in a stable pose, in the pose frame.

    Every face counts whichever way it is wound: exported meshes are often one-sided soup whose
    seat faces may point down, and a hole the hulls close (a toilet's bowl, a basin) must show.
    """
    tri = pose_mesh_triangles(obj, pose)
    n_z = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 2]
    tri[n_z < 0] = tri[n_z < 0][:, ::-1]
    return top_surface(tri, cell_m)


def to_pose_frame(points_world: np.ndarray, obj, R_world_obb: np.ndarray, com_world_m: np.ndarray,
                  pose) -> np.ndarray:
    """Points given in a trial's world frame, with the object at (R_world_obb, COM), expressed in
    the pose frame of ``pose``: follows the object if it moved or turned during the trial."""
    p = np.asarray(points_world, float).reshape(-1, 3)
    p_obb = (p - np.asarray(com_world_m)) @ np.asarray(R_world_obb) + obj.com_obb_m
    roll, pitch = pose.roll_pitch
    return _obb_to_pose_frame(p_obb, obj, R_from_euler(roll, pitch, 0.0), pose.com_height_m)


def _seat_cells(surface: TopSurface, lo_m: float, hi_m: float, min_depth_m: float, bridge_m: float) -> np.ndarray:
    """Cells (nx, ny) that could carry a seated body (``TopSurface.supporting``) at least
    ``min_depth_m`` inside their seat (:func:`seat_depth_map`, gaps up to ``bridge_m`` bridged)."""
    return surface.supporting(lo_m, hi_m) & (seat_depth_map(surface, lo_m, hi_m, bridge_m) >= min_depth_m)


def seat_depth_map(surface: TopSurface, lo_m: float, hi_m: float, bridge_m: float = 0.04) -> np.ndarray:
    """Distance (m) from each supporting cell to the edge of its supporting region (0 elsewhere).

    A seat 40 cm wide is 20 cm deep at its middle; the 4 cm top of a rail is 2 cm deep.  Gaps up
    to ``bridge_m`` (between the slats of a bench, the hulls of a decomposed seat) are closed
    first: a thigh bridges them.
    """
    from scipy.ndimage import distance_transform_edt

    ok = bridged(surface.supporting(lo_m, hi_m), surface.cell_m, bridge_m)
    # The raster includes the cells on a face's boundary, one more than its width: an edge cell
    # (distance 1) is at depth 0, a 4 cm rail on 1 cm cells (5 cells) at most 2 cm.
    edt = distance_transform_edt(np.pad(ok, 1))[1:-1, 1:-1]
    return np.where(ok, np.maximum(edt - 1.0, 0.0), 0.0) * surface.cell_m


def bridged(mask: np.ndarray, cell_m: float, bridge_m: float) -> np.ndarray:
    """``mask`` (nx, ny) bool with gaps up to ``bridge_m`` closed (a disk's morphological closing)."""
    from scipy.ndimage import binary_closing

    r = int(round(0.5 * bridge_m / cell_m))
    if r <= 0:
        return np.asarray(mask, bool)
    yy, xx = np.mgrid[-r:r + 1, -r:r + 1]
    disk = xx * xx + yy * yy <= r * r
    return binary_closing(np.pad(mask, r + 1), structure=disk)[r + 1:-r - 1, r + 1:-r - 1]


def seat_mask(surface: TopSurface, height_m: float, tolerance_m: float, bridge_m: float) -> np.ndarray:
    """Cells (nx, ny) of the top surface that carry a body at ``height_m`` (within
    ``tolerance_m``, slope ≤ 60°), with gaps up to ``bridge_m`` closed."""
    ok = surface.supporting(height_m - tolerance_m, height_m + tolerance_m)
    return bridged(ok, surface.cell_m, bridge_m)


def run_extent(mask: np.ndarray, surface: TopSurface, point_xy, direction_xy) -> tuple[float, float]:
    """How far (m) the masked surface continues from ``point_xy`` backwards and forwards along
    the unit ``direction_xy`` (half-cell steps; (0, 0) when the point is off the mask)."""
    p = np.asarray(point_xy, float)[:2]
    d = np.asarray(direction_xy, float)[:2]
    step = surface.cell_m / 2.0
    reach = float(np.hypot(*mask.shape)) * surface.cell_m
    out = []
    for sign in (-1.0, 1.0):
        t = np.arange(0.0, reach, step)
        inside = lookup(surface, mask, p[None, :] + sign * t[:, None] * d[None, :])
        off = np.flatnonzero(~(inside > 0.5))
        out.append(0.0 if len(off) and off[0] == 0 else float(t[off[0] - 1] if len(off) else t[-1]))
    return out[0], out[1]


def seat_width_m(surface: TopSurface, point_m, facing_xy, tolerance_m: float, bridge_m: float) -> float:
    """How wide (m) the seat is under a sitting body: the run of the top surface at the height of
    ``point_m`` (within ``tolerance_m``, gaps up to ``bridge_m`` closed) through ``point_m``
    across the unit ``facing_xy``, to the body's right plus left (pose frame).  0 when the point
    is over no such surface (a hole under the hips); NaN when the point or facing is unknown."""
    p = np.asarray(point_m, float).reshape(-1)
    f = np.asarray(facing_xy, float).reshape(-1)[:2]
    if not (np.isfinite(p[:3]).all() and np.isfinite(f).all()):
        return float("nan")
    mask = seat_mask(surface, float(p[2]), tolerance_m, bridge_m)
    return float(sum(run_extent(mask, surface, p[:2], (-f[1], f[0]))))


def seat_hole_radius_m(surface: TopSurface, point_m, depth_m: float) -> float:
    """How big a hole in the object lies under a sitting body: the radius (m) of the largest
    disc that fits inside the region under ``point_m`` (pose frame) where the top surface lies at
    least ``depth_m`` below the point or is missing, when the object encloses that region on
    every side (a toilet's bowl inside its ring, a basin inside its rim, an open box); 0 when the
    point is over the surface or the region opens to the outside (in front of a seat, the gaps
    between a bench's boards); NaN when the point is unknown."""
    from scipy.ndimage import distance_transform_edt, label

    p = np.asarray(point_m, float).reshape(-1)
    if not np.isfinite(p[:3]).all():
        return float("nan")
    with np.errstate(invalid="ignore"):
        deep = ~(surface.height_m >= p[2] - depth_m)  # NaN: nothing there, deep
    if not lookup(surface, deep, p[:2])[0] > 0.5:  # over the surface, or off the map (in front of it)
        return 0.0
    # A ring of deep cells around the map joins every region that reaches its edge into one.
    parts, _ = label(np.pad(deep, 1, constant_values=True))
    at = lookup(surface, parts[1:-1, 1:-1], p[:2])[0]
    if at == parts[0, 0]:
        return 0.0
    return float(distance_transform_edt(parts == at).max() * surface.cell_m)


def lookup(surface: TopSurface, values: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """``values`` (a per-cell map of ``surface``) at points ``xy`` (n, 2); NaN off the map."""
    xy = np.asarray(xy, float).reshape(-1, 2)
    i = np.rint((xy[:, 0] - surface.x0) / surface.cell_m).astype(int)
    j = np.rint((xy[:, 1] - surface.y0) / surface.cell_m).astype(int)
    inside = (i >= 0) & (i < values.shape[0]) & (j >= 0) & (j < values.shape[1])
    out = np.full(len(xy), np.nan)
    out[inside] = values[i[inside], j[inside]]
    return out
