"""Hull fidelity: how far the collision hulls stand out of the surface they stand for, and hulls
refined until they do not.

A body dropped onto an object touches its collision hulls, not its surface.  Where a
decomposition fills a concavity (the well of an armchair's seat between its arms and back, the
seat of a sofa, the space between a seat and a backrest), the body lands on a block instead of a
seat.  Volume-based decompositions (V-HACD) stop splitting once the filled volume is a small
share of the whole, which a seat well is; on triangle soup (real exports: many open, overlapping
parts) they can return one hull for a sofa.

The measure
-----------
Seen from a direction ``d`` (one of the frame's six axis directions: a stable pose of a box-like
object looks down one of them, approximately), the *top surface* of the mesh is, per cell of a
grid on the plane normal to ``d``, its largest coordinate along ``d`` (from dense surface
samples; open shells and soup are fine).  A hull's *excess* in a cell is its own top there
(exact: the hull's half-spaces) minus the mesh's top (the object's lowest point along ``d``
where the mesh has no surface in that column).  What a body landing from ``d`` meets is the
higher of the two.  Cells where some hull stands more than a tolerance above the mesh are
*filled*.

Refinement
----------
A hull with filled cells in some direction is split by an axis plane (candidates: the edges of
its filled region, where the concavity it bridges begins, and its middle) into the hulls of the
mesh samples on either side, recursively, for as long as a split removes a good part of the
filled area.  A split that does not help (a hull that covers an open shell from below, whose
excess is the shell's own thickness) is not made.  The merge that brings the hull count down
then refuses merges that would fill again.

Frames and units: the frame the vertices are given in (the OBB frame in the pipeline), metres.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import trimesh
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

__all__ = ["AXIS_DIRECTIONS", "TopMaps", "top_maps", "hull_excess", "filled_share", "refine_hulls",
           "Refinement", "FidelitySettings", "footprint_m2", "report", "measure", "filled_share_along"]

#: Bump when the refinement changes in a way that changes its output (cache entries).
REFINE_VERSION = 1

#: The six axis directions of the frame (for an OBB frame: the normals of its faces).
AXIS_DIRECTIONS = np.array([[0, 0, 1], [0, 0, -1], [0, 1, 0], [0, -1, 0], [1, 0, 0], [-1, 0, 0]], float)

# In-plane axes (u, v) of each axis direction (any right-handed choice works).
_UV = {(2, 1): (0, 1), (2, -1): (0, 1), (1, 1): (0, 2), (1, -1): (0, 2), (0, 1): (1, 2), (0, -1): (1, 2)}


@dataclass(frozen=True)
class FidelitySettings:
    """Numbers of the refinement.

    Attributes
    ----------
    tol_m : float
        A hull standing more than this above the mesh fills the cell (2 cm).
    cell_m : float
        Grid cell of the top maps.
    open_m : float
        Filled regions narrower than this are ignored (a binary opening): a thigh (12 cm thick)
        does not enter them (slat gaps, seams, the sloped edges of a hull).
    min_area_m2 : float
        A direction, and a hull in it, is refined only if its filled area is at least this (a
        10 cm square).
    keep_fraction : float
        A split is made only if its two hulls keep less than this fraction of the parent's
        filled area.
    max_depth : int
        Splits below one input hull at most.
    max_splits : int
        Splits in all.
    max_hulls : int
        The merge after the refinement aims at this many hulls.
    max_merge_tries : int
        Merges refused (they would fill) before the merge gives up above ``max_hulls``.
    point_spacing_m : float
        The refined hulls are hulls of surface samples thinned to one per cube of this edge.
    """

    tol_m: float = 0.02
    cell_m: float = 0.02
    open_m: float = 0.1
    min_area_m2: float = 0.01
    keep_fraction: float = 0.8
    max_depth: int = 8
    max_splits: int = 64
    max_hulls: int = 32
    max_merge_tries: int = 64
    point_spacing_m: float = 0.015


@dataclass(frozen=True)
class TopMaps:
    """The mesh's top surface seen from the six axis directions.

    Attributes
    ----------
    lo_m : (3,) float
        Lower corner of the grid (cells start there on every axis).
    cell_m : float
    tops : dict
        ``(axis, sign) -> (nu, nv) float``: the mesh's largest ``sign · x[axis]`` per cell of the
        in-plane axes ``_UV[(axis, sign)]``; the object's smallest value (its "floor" seen from
        that side) where the mesh has no surface in the column.
    floors : dict
        ``(axis, sign) -> float``: that floor.
    """

    lo_m: np.ndarray
    cell_m: float
    tops: dict
    floors: dict


def _surface_samples(vertices, faces, per_m2: float, seed: int, max_n: int) -> np.ndarray:
    m = trimesh.Trimesh(np.asarray(vertices, float), np.asarray(faces, np.int64), process=False)
    n = int(min(max_n, max(5_000, per_m2 * float(m.area))))
    pts, _ = trimesh.sample.sample_surface(m, n, seed=seed)
    return np.vstack([pts, m.vertices])


def top_maps(points_m: np.ndarray, cell_m: float = 0.02) -> TopMaps:
    """Top maps of a dense sample of a mesh's surface (n, 3)."""
    pts = np.asarray(points_m, float)
    lo = pts.min(axis=0) - cell_m
    hi = pts.max(axis=0) + cell_m
    shape = np.floor((hi - lo) / cell_m).astype(int) + 1
    cells = np.floor((pts - lo) / cell_m).astype(np.int64)
    tops, floors = {}, {}
    for (axis, sign), (u, v) in _UV.items():
        h = sign * pts[:, axis]
        flat = cells[:, u] * shape[v] + cells[:, v]
        top = np.full(shape[u] * shape[v], -np.inf)
        np.maximum.at(top, flat, h)
        floor = float(h.min())
        top[~np.isfinite(top)] = floor
        # A cell the sampling missed would read as a hole of the surface: take the highest of
        # each cell's 3 × 3 neighbours (edges move out by a cell, within the tolerance).
        tops[(axis, sign)] = ndimage.maximum_filter(top.reshape(shape[u], shape[v]), size=3, mode="nearest")
        floors[(axis, sign)] = floor
    return TopMaps(lo_m=lo, cell_m=float(cell_m), tops=tops, floors=floors)


def _equations(points: np.ndarray):
    try:
        h = ConvexHull(points, qhull_options="Qt Pp")
    except (QhullError, ValueError):
        return None, None
    return h.equations, points[h.vertices]


def hull_excess(equations: np.ndarray, vertices: np.ndarray, maps: TopMaps, tol_m: float,
                within: dict | None = None):
    """Filled cells of one convex hull, per direction.

    Parameters
    ----------
    equations : (k, 4) float
        The hull's half-spaces ``n·x + c ≤ 0`` (scipy/qhull, unit outward normals).
    vertices : (m, 3) float
        Its vertices (for its bounds).
    within : dict, optional
        A previous result for a hull that contains this one: only its cells can be filled here
        (a contained hull is nowhere higher and has a smaller footprint), so only they are
        evaluated.

    Returns
    -------
    dict ``(axis, sign) -> (mask (nu, nv) bool, i0, j0)``: cells of the hull's footprint box
    (starting at grid cell (i0, j0)) where the hull's top stands more than ``tol_m`` above the
    mesh's; only directions with at least one such cell.
    """
    out = {}
    c = maps.cell_m
    lo_v, hi_v = vertices.min(axis=0), vertices.max(axis=0)
    n, off = equations[:, :3], equations[:, 3]
    for key, (u, v) in _UV.items():
        axis, sign = key
        top = maps.tops[key]
        i0 = max(int(np.floor((lo_v[u] - maps.lo_m[u]) / c)), 0)
        i1 = min(int(np.floor((hi_v[u] - maps.lo_m[u]) / c)) + 1, top.shape[0])
        j0 = max(int(np.floor((lo_v[v] - maps.lo_m[v]) / c)), 0)
        j1 = min(int(np.floor((hi_v[v] - maps.lo_m[v]) / c)) + 1, top.shape[1])
        if i1 <= i0 or j1 <= j0:
            continue
        shape = (i1 - i0, j1 - j0)
        if within is not None:
            if key not in within:
                continue
            mask0, a0, b0 = within[key]
            ii, jj = np.nonzero(mask0)
            ii, jj = ii + a0, jj + b0
            box = (ii >= i0) & (ii < i1) & (jj >= j0) & (jj < j1)
            ii, jj = ii[box], jj[box]
            if not len(ii):
                continue
        else:
            ii, jj = np.meshgrid(np.arange(i0, i1), np.arange(j0, j1), indexing="ij")
            ii, jj = ii.ravel(), jj.ravel()
        pu = maps.lo_m[u] + c * (ii + 0.5)
        pv = maps.lo_m[v] + c * (jj + 0.5)
        # In the column through (pu, pv) the hull spans h ∈ [h_lo, h_hi], h = sign · x[axis]:
        # each half-space n_u·u + n_v·v + n_h·h + c ≤ 0 (n_h = sign · n_axis) bounds h.
        nh = sign * n[:, axis]
        rest = off[None, :] + pu[:, None] * n[None, :, u] + pv[:, None] * n[None, :, v]
        up, down, flat = nh > 1e-12, nh < -1e-12, np.abs(nh) <= 1e-12
        h_hi = np.min(-rest[:, up] / nh[up], axis=1, initial=np.inf)
        h_lo = np.max(-rest[:, down] / nh[down], axis=1, initial=-np.inf)
        inside = h_hi >= h_lo
        if flat.any():
            inside &= np.all(rest[:, flat] <= 1e-9, axis=1)
        filled = inside & (h_hi - top[ii, jj] > tol_m)
        if filled.any():
            mask = np.zeros(shape, bool)
            mask[ii[filled] - i0, jj[filled] - j0] = True
            out[key] = (mask, i0, j0)
    return out


def _area(excess: dict, cell_m: float) -> float:
    return float(sum(int(m.sum()) for m, _, _ in excess.values())) * cell_m * cell_m


def filled_share(hulls, maps: TopMaps, tol_m: float = 0.05) -> dict:
    """Share of the mesh's footprint, per direction, where some hull stands more than ``tol_m``
    above the mesh: ``(axis, sign) -> share`` (footprint: cells where the mesh has surface)."""
    fills = {k: np.zeros(t.shape, bool) for k, t in maps.tops.items()}
    for v, _ in hulls:
        eq, verts = _equations(np.asarray(v, float))
        if eq is None:
            continue
        for k, (mask, i0, j0) in hull_excess(eq, verts, maps, tol_m).items():
            fills[k][i0:i0 + mask.shape[0], j0:j0 + mask.shape[1]] |= mask
    out = {}
    for k, t in maps.tops.items():
        foot = t > maps.floors[k] + 1e-9
        out[k] = float((fills[k] & foot).sum() / max(1, foot.sum()))
    return out


# ---------------------------------------------------------------------- refinement
def _voxel_downsample(points: np.ndarray, spacing_m: float) -> np.ndarray:
    """One point per cube of ``spacing_m`` (the first in the given order): deterministic."""
    key = np.floor((points - points.min(axis=0)) / spacing_m).astype(np.int64)
    # One integer per cube (row-major over the cube grid): np.unique on rows sorts far slower.
    size = key.max(axis=0) + 1
    _, first = np.unique((key[:, 0] * size[1] + key[:, 1]) * size[2] + key[:, 2], return_index=True)
    return points[np.sort(first)]


def _subsample(points: np.ndarray, n: int) -> np.ndarray:
    if len(points) <= n:
        return points
    return points[np.linspace(0, len(points) - 1, n).astype(np.int64)]


def _window_sum(m: np.ndarray, k: int) -> np.ndarray:
    """For each cell, how many cells of the k × k window starting there are set (integral image)."""
    c = np.pad(np.cumsum(np.cumsum(m, axis=0, dtype=np.int32), axis=1), ((1, 0), (1, 0)))
    return c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]


def _open(excess: dict, cells: int) -> dict:
    """Keep the filled regions at least ``cells`` wide (a body part fits there): a binary
    opening of each mask with a square, by integral images."""
    if cells <= 1:
        return excess
    out = {}
    for key, (mask, i0, j0) in excess.items():
        if mask.shape[0] < cells or mask.shape[1] < cells:
            continue
        full = _window_sum(mask, cells) == cells * cells  # erosion, anchored at the window corner
        if not full.any():
            continue
        m = _window_sum(np.pad(full, cells - 1), cells) > 0  # dilation back
        out[key] = (m & mask, i0, j0)
    return out


def _restrict(excess: dict, allowed: dict) -> dict:
    """The cells of ``excess`` that ``allowed`` (same layout or larger) also marks."""
    out = {}
    for key, (mask, i0, j0) in excess.items():
        if key not in allowed:
            continue
        am, a0, b0 = allowed[key]
        sub = np.zeros_like(mask)
        ia, ja = i0 - a0, j0 - b0
        ii = slice(max(ia, 0), min(ia + mask.shape[0], am.shape[0]))
        jj = slice(max(ja, 0), min(ja + mask.shape[1], am.shape[1]))
        if ii.start < ii.stop and jj.start < jj.stop:
            sub[ii.start - ia:ii.stop - ia, jj.start - ja:jj.stop - ja] = am[ii, jj]
        m = mask & sub
        if m.any():
            out[key] = (m, i0, j0)
    return out


def _badness(points: np.ndarray, maps: TopMaps, s: FidelitySettings, within: dict):
    """Filled area (m²) of the hull of ``points`` on the cells of ``within``, counting regions
    at least ``s.open_m`` wide; and those cells, and the hull's vertices (None if degenerate)."""
    eq, verts = _equations(points)
    if eq is None:
        return 0.0, {}, None
    ex = _open(hull_excess(eq, verts, maps, s.tol_m, within), _open_cells(s, maps))
    return _area(ex, maps.cell_m), ex, verts


def _open_cells(s: FidelitySettings, maps: TopMaps) -> int:
    return max(1, int(round(s.open_m / maps.cell_m)))


def _candidate_cuts(points: np.ndarray, excess: dict, maps: TopMaps) -> list[tuple[int, tuple]]:
    """Cuts to try, each an axis and one or two planes across it: a plane at each edge of
    each filled region (where the bridged concavity begins), both edges at once (a U-shaped
    surround, arms and back around a seat well, needs two cuts before either helps), and the
    middle of the longest extent."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    longest = int(np.argmax(hi - lo))
    cuts = [(longest, (float(0.5 * (lo[longest] + hi[longest])),))]
    c = maps.cell_m
    for (axis, sign), (mask, i0, j0) in excess.items():
        u, v = _UV[(axis, sign)]
        ii, jj = np.nonzero(mask)
        for ax, idx, start in ((u, ii, i0), (v, jj, j0)):
            e0 = float(maps.lo_m[ax] + c * (start + idx.min()))
            e1 = float(maps.lo_m[ax] + c * (start + idx.max() + 1))
            cuts += [(ax, (e0,)), (ax, (e1,)), (ax, (e0, e1))]
    keep, seen = [], set()
    for ax, xs in cuts:  # planes near the points' bounds split off nothing
        span = hi[ax] - lo[ax]
        xs = tuple(x for x in xs if lo[ax] + 0.03 * span < x < hi[ax] - 0.03 * span)
        key = (ax, tuple(round(x, 3) for x in xs))
        if xs and key not in seen:
            seen.add(key)
            keep.append((ax, xs))
    return keep


def _pieces(points: np.ndarray, ax: int, xs: tuple) -> list[np.ndarray]:
    """``points`` cut by the planes ``x[ax] = xs`` (sorted), empty pieces dropped."""
    idx = np.searchsorted(np.sort(np.asarray(xs)), points[:, ax])
    return [points[idx == k] for k in range(len(xs) + 1) if np.any(idx == k)]


def _refine(points: np.ndarray, maps: TopMaps, s: FidelitySettings, within: dict, depth: int,
            budget: list) -> list[np.ndarray]:
    bad, excess, verts = _badness(points, maps, s, within)
    if verts is None:
        return []
    if bad < s.min_area_m2 or depth >= s.max_depth or budget[0] <= 0 or len(points) < 16:
        return [verts]
    probe = _subsample(points, 250)
    best = None
    for ax, xs in _candidate_cuts(points, excess, maps):
        pieces = _pieces(probe, ax, xs)
        if len(pieces) < 2 or min(len(p) for p in pieces) < 4:
            continue
        cost = sum(_badness(p, maps, s, excess)[0] for p in pieces)
        if best is None or cost < best[0]:
            best = (cost, ax, xs)
    if best is None or best[0] >= s.keep_fraction * bad:
        return [verts]
    _, ax, xs = best
    pieces = _pieces(points, ax, xs)
    budget[0] -= len(pieces) - 1
    return [h for p in pieces for h in _refine(p, maps, s, excess, depth + 1, budget)]


@dataclass(frozen=True)
class Refinement:
    """What :func:`refine_hulls` did.

    Attributes
    ----------
    hulls : list of (m, 3) float
        Vertex sets of the collision hulls (take their convex hulls).
    n_split : int
        Input hulls that were split.
    filled_before, filled_after : dict
        ``(axis, sign) -> m²``: area filled by regions at least ``open_m`` wide, per direction,
        before and after.
    maps : TopMaps
    """

    hulls: list
    n_split: int
    filled_before: dict
    filled_after: dict
    maps: TopMaps


def _union_fill(per_hull: list[dict], maps: TopMaps, s: FidelitySettings) -> dict:
    """Union of the hulls' filled cells per direction, opened: ``key -> (mask, 0, 0)``."""
    full = {k: np.zeros(t.shape, bool) for k, t in maps.tops.items()}
    for ex in per_hull:
        for k, (mask, i0, j0) in ex.items():
            full[k][i0:i0 + mask.shape[0], j0:j0 + mask.shape[1]] |= mask
    return _open({k: (m, 0, 0) for k, m in full.items() if m.any()}, _open_cells(s, maps))


def filled_share_along(hulls, vertices, faces, up, *, tol_m: float = 0.05, cell_m: float = 0.02,
                       seed: int = 0) -> float:
    """Share of the mesh's footprint seen from ``up`` (any direction, the frame of the vertices)
    where some hull stands more than ``tol_m`` above the mesh: the probe of a known upright
    direction (a labelled set's ground truth), 30 × 30 cells for a 60 cm chair."""
    z = np.asarray(up, float) / np.linalg.norm(up)
    a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(a, z)
    x /= np.linalg.norm(x)
    R = np.vstack([x, np.cross(z, x), z])  # rows: the upright frame's axes
    v = np.asarray(vertices, float) @ R.T
    maps = top_maps(_surface_samples(v, faces, 9.0 / cell_m ** 2, seed, 400_000), cell_m)
    return filled_share([(np.asarray(h, float) @ R.T, f) for h, f in hulls], maps, tol_m)[(2, 1)]


def footprint_m2(maps: TopMaps) -> dict:
    """Area (m²) of the mesh's footprint seen from each direction (cells with surface)."""
    return {k: float((t > maps.floors[k] + 1e-9).sum()) * maps.cell_m ** 2 for k, t in maps.tops.items()}


def report(r: Refinement) -> dict:
    """The fidelity figures of a refinement, as plain numbers for the verdict.

    ``filled_share``: the largest, over the six directions, share of the footprint where some
    hull stands more than ``tol_m`` above the mesh over a region at least ``open_m`` wide;
    ``filled_m2``: that area summed over the directions; ``_before``: the same for the hulls as
    the decomposition gave them; ``n_split``: hulls split.
    """
    foot = footprint_m2(r.maps)

    def share(filled):
        return max([v / foot[k] for k, v in filled.items() if foot.get(k, 0) > 0] or [0.0])

    return {"filled_share": round(share(r.filled_after), 4), "filled_m2": round(sum(r.filled_after.values()), 4),
            "filled_share_before": round(share(r.filled_before), 4),
            "filled_m2_before": round(sum(r.filled_before.values()), 4), "n_split": int(r.n_split)}


def measure(hulls, vertices, faces, s: FidelitySettings | None = None, *, seed: int = 0) -> dict:
    """:func:`report` of hulls left as they are (no refinement)."""
    s = s or FidelitySettings()
    r = refine_hulls(hulls, vertices, faces, replace(s, max_splits=0, max_hulls=10 ** 6), seed=seed)
    return report(r)


def refine_hulls(hulls, vertices, faces, s: FidelitySettings | None = None, *, seed: int = 0,
                 samples_per_m2: float = 22_500.0, max_samples: int = 400_000) -> Refinement:
    """Split the hulls that fill concavities of the mesh (see the module docstring), then merge
    back what can be merged without filling, down to ``s.max_hulls`` where possible.

    Parameters
    ----------
    hulls : sequence of ((k, 3) float, (f, 3) int)
        Convex hulls of the mesh (e.g. V-HACD's), same frame as the mesh.
    vertices, faces : the mesh.
    """
    s = s or FidelitySettings()
    dense = _surface_samples(vertices, faces, samples_per_m2, seed, max_samples)
    maps = top_maps(dense, s.cell_m)
    pts = _voxel_downsample(dense, s.point_spacing_m)
    eqs = [_equations(np.asarray(v, float)) for v, _ in hulls]
    per_hull = [hull_excess(eq, verts, maps, s.tol_m) if eq is not None else {} for eq, verts in eqs]
    union = _union_fill(per_hull, maps, s)
    before = {k: _area({k: v}, maps.cell_m) for k, v in union.items()}
    flagged = {k: v for k, v in union.items() if before[k] >= s.min_area_m2}
    if not flagged:
        return Refinement([verts for _, verts in eqs if verts is not None], 0, before, dict(before), maps)
    out, n_split = [], 0
    budget = [s.max_splits]
    for (eq, verts), ex in zip(eqs, per_hull):
        if eq is None:
            continue
        mine_ex = _restrict(ex, flagged)
        if _area(mine_ex, maps.cell_m) < s.min_area_m2:
            out.append(verts)
            continue
        # The mesh this hull stands for: the samples inside it (1 cm margin: voxel-based
        # decompositions cut slightly inside the surface).
        inside = np.all(pts @ eq[:, :3].T + eq[:, 3] <= 0.01, axis=1)
        mine = pts[inside]
        if len(mine) < 16:
            out.append(verts)
            continue
        parts = _refine(mine, maps, s, mine_ex, 0, budget)
        n_split += len(parts) > 1
        out.extend(parts)
    out = _merge_keeping_surface(out, s.max_hulls, maps, s, flagged)
    after_hulls = [_equations(p) for p in out]
    union_after = _union_fill([hull_excess(eq, v, maps, s.tol_m) for eq, v in after_hulls if eq is not None],
                              maps, s)
    after = {k: _area({k: v}, maps.cell_m) for k, v in union_after.items()}
    return Refinement(out, n_split, before, after, maps)


def _merge_keeping_surface(points: list[np.ndarray], max_hulls: int, maps: TopMaps, s: FidelitySettings,
                           protected: dict) -> list[np.ndarray]:
    """Greedily merge hulls (``preprocess.greedy_box_merge``: least added bounding-box volume
    first) down to ``max_hulls``, skipping merges that fill more of the ``protected`` cells than
    their two parts did, and pairs farther apart than the tolerance (they would bridge air).
    Stops, above the cap if need be, once ``s.max_merge_tries`` merges were refused: the surface
    matters more than the cap."""
    from .preprocess import greedy_box_merge

    pts = [np.asarray(p, float) for p in points]
    if len(pts) <= max_hulls:
        return pts
    bad = [_badness(p, maps, s, protected)[0] for p in pts]

    def merge(i, j, stacked):
        b, _, verts = _badness(stacked, maps, s, protected)
        if verts is None or b > bad[i] + bad[j] + 0.2 * s.min_area_m2:
            return None
        bad[i] = b
        return verts

    return greedy_box_merge(pts, max_hulls, max_gap_m=s.tol_m, merge=merge, max_refusals=s.max_merge_tries)
