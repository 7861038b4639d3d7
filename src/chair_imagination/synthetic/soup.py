"""Triangle soup: any object rewritten the way real exporters write furniture (see the
package docstring)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import trimesh

from .primitives import _coin, _u

# ---------------------------------------------------------------------------
# Triangle soup: objects written the way real exporters write them
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Soup:
    """Knobs of :func:`soupify` (see :data:`SOUP_LEVELS` for the named levels).

    Lengths are metres for an object of furniture size; objects smaller than
    0.5 m (cups, doll chairs) get them scaled by ``max_extent / 0.5``.

    Attributes
    ----------
    delete_p : float
        Probability that a face group nobody sees is deleted (leaving the
        shell open).  Candidates are the undersides (a flat group whose
        normal points more than 30 degrees below the horizontal: cushion
        bottoms, seat-panel and table-top undersides, leg feet) and the
        hidden groups (every sample point of the group, pushed out along
        its normal by 1, 5, 10 or 15 mm, lands inside another convex part:
        cushion sides against the arms or each other, the back of a seat
        cushion against the back, leg tops inside the seat, the base under
        the cushions).  Everything else stays, in particular every visible
        face looking up or to the front (the seat, the backrest), and a
        part keeps whatever holds the object's bounding box.
    tile_m : float or None
        Face groups larger than this are cut further into tiles of about
        this size (separate pieces), as exporters split a surface by UV
        island or material; ``None`` keeps one piece per face group.
    target_faces : int
        Face count the subdivision brings the pieces to, before duplicates
        and additions (longest-edge bisection of the longest edges first,
        non-conforming: T-junctions; the edge length differs 0.7-1.5x
        between pieces, and ``unsubdivided_p`` of them keep their coarse
        triangles).
    unsubdivided_p : float
        Fraction of pieces left as they are.
    crack_m : (float, float)
        Every piece is moved inwards along its normals by this much
        (uniform), so neighbouring pieces share no vertex positions and stay
        separate after a loader merges duplicate vertices.
    gap_p, gap_m : float, (float, float)
        Fraction of parts shrunk by ``gap_m`` along each axis (anchored at
        the floor or the top and at sides on the bounding box, so the top
        surfaces and the envelope stay) and, half of them, shifted
        sideways by ``gap_m`` (only parts clear of the bounding box):
        small gaps between parts.
    duplicate_p, duplicate_offset_m, duplicate_zero_p, reverse_p : float
        Fraction of parts written twice (every piece), the largest offset of
        the copy (uniform in ``[0, duplicate_offset_m]``, a random direction
        that never leaves the bounding box), the share of copies with no
        offset at all (exactly coincident, as a double-sided face or a
        copy pasted in place: a loader that merges vertices makes them
        duplicate faces, and trimesh's ``split`` then sees no face
        adjacency across their edges, now shared by four faces, and reports
        each of their faces as a part of its own), and the share with
        reversed winding.  With ``duplicate_p > 0`` at least one part is
        duplicated, and with ``duplicate_zero_p > 0`` at least one copy is
        in place.
    piping_p : float
        Probability that the top edges of a box part with a top face larger
        than 0.04 m^2 (cushions, seat panels, arms, table tops) get piping:
        a 6-sided open tube of radius 3-6 mm along each edge, bulging at most
        1.5 mm out of the part, cut into 5-40 cm segments.
    trim_p : float
        Probability that such a top face gets a one-sided trim strip
        (1-3 cm wide) 0.3 mm above it along its front edge.
    buttons_p : float
        Probability that a front face of a box part (area > 0.05 m^2: back
        cushions, backrest panels) or the top of a cushion-like box (more
        than 6 cm thick) is tufted with 4-9 buttons (flattened spheres of
        radius 8-12 mm sunk so that they stand at most 2.1 mm proud).
    screws_p : float
        Probability that an underside larger than 0.02 m^2 gets four screws
        (closed 6-sided cylinders, radius 2.5 mm, 3 mm of which show).
    loose_n : int
        Tiny loose parts (screws, plugs: closed cylinders of radius
        1.5-4 mm, 5-20 mm long, in any direction) stuck at random points of
        the surface.
    """

    delete_p: float
    tile_m: float | None
    target_faces: int
    unsubdivided_p: float
    crack_m: tuple[float, float]
    gap_p: float
    gap_m: tuple[float, float]
    duplicate_p: float
    duplicate_offset_m: float
    duplicate_zero_p: float
    reverse_p: float
    piping_p: float
    trim_p: float
    buttons_p: float
    screws_p: float
    loose_n: int


#: Named soup levels for :func:`soupify`, :func:`make_object` and
#: :func:`generate_dataset`.  ``none`` leaves an object exactly as built.
SOUP_LEVELS: dict[str, Soup | None] = {
    "none": None,
    "mild": Soup(
        delete_p=0.5, tile_m=None, target_faces=6000, unsubdivided_p=0.4, crack_m=(2e-5, 2e-4),
        gap_p=0.25, gap_m=(0.001, 0.003), duplicate_p=0.1, duplicate_offset_m=0.001,
        duplicate_zero_p=0.4, reverse_p=0.5, piping_p=0.3, trim_p=0.2, buttons_p=0.2, screws_p=0.3,
        loose_n=2,
    ),
    "heavy": Soup(
        delete_p=0.9, tile_m=0.07, target_faces=40000, unsubdivided_p=0.1, crack_m=(2e-5, 3e-4),
        gap_p=0.6, gap_m=(0.001, 0.005), duplicate_p=0.35, duplicate_offset_m=0.002,
        duplicate_zero_p=0.3, reverse_p=0.5, piping_p=0.8, trim_p=0.5, buttons_p=0.6, screws_p=0.8,
        loose_n=8,
    ),
}

SOUP_LEVEL_NAMES: tuple[str, ...] = tuple(SOUP_LEVELS)


#: Coordinates that agree to this (m) lie on the same side of the envelope.
_TOL_M = 1e-6


def _soup_params(level: str | Soup | None) -> Soup | None:
    if level is None or isinstance(level, Soup):
        return level
    if level not in SOUP_LEVELS:
        raise ValueError(f"unknown soup level {level!r}; expected one of {SOUP_LEVEL_NAMES}")
    return SOUP_LEVELS[level]


def _face_normals(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals and areas of triangles ``f`` over vertices ``v``."""
    a = v[f[:, 1]] - v[f[:, 0]]
    b = v[f[:, 2]] - v[f[:, 0]]
    cross = np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
                      a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                      a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)
    norm = np.sqrt(np.einsum("ij,ij->i", cross, cross))
    return cross / np.maximum(norm, 1e-300)[:, None], norm / 2.0


def _patches(part: trimesh.Trimesh) -> list[np.ndarray]:
    """Face groups of a primitive: faces joined across edges bent by < 35 degrees.

    A box gives its 6 sides, a cylinder its two caps and its wall, a sphere
    one group.
    """
    n = len(part.faces)
    adjacency = part.face_adjacency
    if len(adjacency):
        smooth = adjacency[part.face_adjacency_angles < np.deg2rad(35.0)]
    else:
        smooth = np.zeros((0, 2), dtype=np.int64)
    labels = trimesh.graph.connected_component_labels(smooth, node_count=n)
    order = np.argsort(labels, kind="stable")
    cuts = np.flatnonzero(np.diff(labels[order])) + 1
    return np.split(order, cuts)


def _halfspaces(part: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray] | None:
    """(normals, offsets) of a convex part (inside: ``n . p <= d``), else None."""
    v, f = part.vertices.view(np.ndarray), part.faces.view(np.ndarray)
    if len(f) > 400:
        return None
    normals, area = _face_normals(v, f)
    size = float(np.ptp(v, axis=0).max())
    # Closed (the area-weighted normals cancel) and every vertex behind every face.
    if np.linalg.norm((normals * area[:, None]).sum(axis=0)) > 1e-6 * size**2:
        return None
    offsets = np.einsum("ij,ij->i", normals, v[f[:, 0]])
    if np.any(v @ normals.T > offsets + 1e-7 * size):
        return None
    return normals, offsets


def _covered(points: np.ndarray, normals: np.ndarray, own: int, hulls, boxes, eps_m) -> bool:
    """True when every point, pushed out along its normal by one of ``eps_m``, is inside another part."""
    pushed = points[None, :, :] + eps_m[:, None, None] * normals[None, :, :]  # (eps, point, 3)
    flat = pushed.reshape(-1, 3)
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    candidates = np.flatnonzero(np.all((boxes[:, 0] <= hi + 1e-9) & (lo - 1e-9 <= boxes[:, 1]), axis=1))
    hit = np.zeros(len(flat), dtype=bool)
    for j in candidates:
        if j == own or hulls[j] is None:
            continue
        n_j, d_j = hulls[j]
        hit |= np.all(flat @ n_j.T <= d_j + 1e-9, axis=1)
    return bool(hit.reshape(len(eps_m), -1).any(axis=0).all())


def _patch_samples(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Face centroids and vertices pulled 15 % towards their face centroid, with face normals."""
    normals, _ = _face_normals(v, f)
    tri = v[f]
    centroid = tri.mean(axis=1)
    corners = 0.85 * tri + 0.15 * centroid[:, None, :]
    points = np.concatenate([centroid, corners.reshape(-1, 3)])
    point_normals = np.concatenate([normals, np.repeat(normals, 3, axis=0)])
    return points, point_normals


def _anchored_scale(v: np.ndarray, lo: np.ndarray, hi: np.ndarray, env_lo: np.ndarray,
                    env_hi: np.ndarray, amount_m: np.ndarray) -> np.ndarray:
    """Shrink vertices ``v`` (a part with bounds lo..hi) by ``amount_m`` per axis.

    Sides on the envelope stay put, and in z the top stays unless the part
    stands on the floor (then the bottom stays); a part on both envelope
    sides of an axis is not shrunk along it.
    """
    out = v.copy()
    tol = _TOL_M
    for axis in range(3):
        extent = hi[axis] - lo[axis]
        g = amount_m[axis]
        if g <= 0.0 or extent < 4.0 * g:
            continue
        on_lo = lo[axis] <= env_lo[axis] + tol
        on_hi = hi[axis] >= env_hi[axis] - tol
        if on_lo and on_hi:
            continue
        if axis == 2:
            anchor = lo[axis] if on_lo else hi[axis]
        else:
            anchor = lo[axis] if on_lo else hi[axis] if on_hi else (lo[axis] + hi[axis]) / 2.0
        out[:, axis] = anchor + (v[:, axis] - anchor) * (extent - g) / extent
    return out


def _bisect(v: np.ndarray, f: np.ndarray, piece: np.ndarray, weight: np.ndarray, target_faces: int):
    """Longest-edge bisection of the longest (weighted) edges until ``target_faces`` faces.

    Each pass splits the faces whose weighted longest edge is within a
    factor 1.4 of the longest, as many as the budget allows.  Faces of weight
    0 are never split.  Non-conforming (a neighbour that does not split the
    same edge keeps a T-junction), as in exported meshes; an edge split by
    both neighbours gets one shared midpoint.
    """
    big = np.int64(1) << 31
    table_keys = np.zeros(0, dtype=np.int64)
    table_mids = np.zeros(0, dtype=np.int64)
    for _ in range(200):
        budget = target_faces - len(f)
        if budget <= 0:
            break
        tri = v[f]
        edges = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2)
        k = edges.argmax(axis=1)
        key = edges[np.arange(len(f)), k] * weight
        top = float(key.max())
        if top <= 0.0:
            break
        idx = np.flatnonzero(key > top / 1.4)
        if len(idx) > budget:
            idx = idx[np.argsort(-key[idx], kind="stable")[:budget]]
        split = np.zeros(len(f), dtype=bool)
        split[idx] = True
        idx = np.flatnonzero(split)
        kk = k[idx]
        a = f[idx, kk]
        b = f[idx, (kk + 1) % 3]
        c = f[idx, (kk + 2) % 3]
        key_ab = np.minimum(a, b) * big + np.maximum(a, b)
        uniq, inverse = np.unique(key_ab, return_inverse=True)
        pos = np.minimum(np.searchsorted(table_keys, uniq), max(len(table_keys) - 1, 0))
        known = (table_keys[pos] == uniq) if len(table_keys) else np.zeros(len(uniq), dtype=bool)
        mid_of = np.empty(len(uniq), dtype=np.int64)
        mid_of[known] = table_mids[pos[known]]
        fresh = uniq[~known]
        mid_of[~known] = len(v) + np.arange(len(fresh))
        v = np.vstack([v, (v[fresh // big] + v[fresh % big]) / 2.0])
        table_keys = np.concatenate([table_keys, fresh])
        table_mids = np.concatenate([table_mids, mid_of[~known]])
        sort = np.argsort(table_keys, kind="stable")
        table_keys, table_mids = table_keys[sort], table_mids[sort]
        m = mid_of[inverse.reshape(-1)]
        keep = ~split
        f = np.vstack([f[keep], np.stack([a, m, c], axis=1), np.stack([m, b, c], axis=1)])
        piece = np.concatenate([piece[keep], piece[idx], piece[idx]])
        weight = np.concatenate([weight[keep], weight[idx], weight[idx]])
    return v, f, piece


def _unshare(v: np.ndarray, f: np.ndarray, piece: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Give every piece its own copies of the vertices it shares with other pieces."""
    corner_piece = np.repeat(piece, 3).astype(np.int64)
    key = corner_piece * len(v) + f.reshape(-1)
    uniq, inverse = np.unique(key, return_inverse=True)
    return v[uniq % len(v)], inverse.reshape(-1, 3)


def _tile_labels(v: np.ndarray, f: np.ndarray, tile_m: float, rng: np.random.Generator) -> np.ndarray:
    """Tile index of each face of one piece: cuts about ``tile_m`` apart along its two main directions."""
    centroid = (v[f[:, 0]] + v[f[:, 1]] + v[f[:, 2]]) / 3.0
    centred = centroid - centroid.mean(axis=0)
    _, _, vt = np.linalg.svd(centred[:: max(1, len(centred) // 200)], full_matrices=False)
    uv = centred @ vt[:2].T
    span = np.ptp(uv, axis=0)
    counts = np.maximum(1, np.round(span / tile_m)).astype(int)
    cell = np.zeros(len(f), dtype=np.int64)
    for axis in range(2):
        # Uneven cuts: each tile 0.6-1.4x the mean size.
        w = rng.uniform(0.6, 1.4, counts[axis])
        cuts = uv[:, axis].min() + np.cumsum(w / w.sum())[:-1] * span[axis]
        cell = cell * counts[axis] + np.searchsorted(cuts, uv[:, axis])
    return np.unique(cell, return_inverse=True)[1].reshape(-1)


def _vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Area-weighted vertex normals (unit)."""
    normals, area = _face_normals(v, f)
    weighted = np.repeat(normals * area[:, None], 3, axis=0)
    corners = f.reshape(-1)
    vn = np.stack([np.bincount(corners, weighted[:, k], minlength=len(v)) for k in range(3)], axis=1)
    return vn / np.maximum(np.linalg.norm(vn, axis=1), 1e-300)[:, None]


def _open_tube(p0: np.ndarray, p1: np.ndarray, radius_m: float, sections: int = 6) -> tuple:
    """Side wall of a cylinder from ``p0`` to ``p1`` (no caps), faces outwards."""
    axis = p1 - p0
    axis = axis / np.linalg.norm(axis)
    helper = np.array([0.0, 0.0, 1.0]) if abs(axis[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    ang = 2.0 * np.pi * np.arange(sections) / sections
    ring = radius_m * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
    v = np.vstack([p0 + ring, p1 + ring])
    i = np.arange(sections)
    j = (i + 1) % sections
    f = np.vstack([np.stack([i, j, sections + j], axis=1), np.stack([i, sections + j, sections + i], axis=1)])
    # Orient outwards: the first face's normal must point away from the axis.
    n, _ = _face_normals(v, f[:1])
    if (v[f[0]].mean(axis=0) - p0) @ n[0] < 0:
        f = f[:, ::-1]
    return v, np.ascontiguousarray(f, dtype=np.int64)


def _quad_facet(v: np.ndarray, f: np.ndarray) -> np.ndarray | None:
    """The 4 corners (in order around) of a planar rectangular face group, else None."""
    corners = v[np.unique(f.reshape(-1))]
    if len(corners) != 4:
        return None
    c = corners.mean(axis=0)
    normals, _ = _face_normals(v, f)
    n = normals[0]
    e1 = corners[0] - c
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    ang = np.arctan2((corners - c) @ e2, (corners - c) @ e1)
    return corners[np.argsort(ang)]


def _soup_additions(quads: list[tuple[np.ndarray, np.ndarray, float, float]], unders: list,
                    anchors: np.ndarray, params: Soup, rng: np.random.Generator, scale: float,
                    env_lo: np.ndarray, env_hi: np.ndarray) -> list[tuple]:
    """Piping, trims, buttons, screws and loose parts (each its own piece)."""
    out: list[tuple] = []
    for corners, normal, thickness, area in quads:
        centre = corners.mean(axis=0)
        looks_up = normal[2] > 0.7
        looks_front = normal[1] < -0.5
        if looks_up and area > 0.04 * scale**2 and _coin(rng, params.piping_p):
            radius = _u(rng, 0.003, 0.006) * scale
            bulge = min(0.4 * radius, 0.0015 * scale)
            for k in range(4):
                a, b = corners[k], corners[(k + 1) % 4]
                along = b - a
                length = float(np.linalg.norm(along))
                along /= length
                out_dir = np.cross(along, normal)
                if out_dir @ ((a + b) / 2.0 - centre) < 0:
                    out_dir = -out_dir
                shift = -(radius - bulge) * (out_dir + normal)
                s = 0.0
                while s < length - 1e-6:
                    seg = min(length - s, _u(rng, 0.05, 0.40) * scale)
                    seam = min(_u(rng, 0.0005, 0.002) * scale, 0.25 * seg)
                    p0 = a + along * s + shift
                    p1 = a + along * (s + seg - seam) + shift
                    out.append(_open_tube(p0, p1, radius))
                    s += seg
        if looks_up and area > 0.04 * scale**2 and _coin(rng, params.trim_p):
            # The edge facing most to the front (-y).
            mids = [(corners[k] + corners[(k + 1) % 4]) / 2.0 for k in range(4)]
            k = int(np.argmin([m[1] for m in mids]))
            a, b = corners[k], corners[(k + 1) % 4]
            inward = centre - (a + b) / 2.0
            inward /= np.linalg.norm(inward)
            width = _u(rng, 0.01, 0.03) * scale
            lift = 0.0003 * scale
            quad = np.array([a, b, b + inward * width, a + inward * width]) + normal * lift
            faces = np.array([[0, 1, 2], [0, 2, 3]])
            n, _ = _face_normals(quad, faces[:1])
            if n[0] @ normal < 0:
                faces = faces[:, ::-1]
            out.append((quad, np.ascontiguousarray(faces, dtype=np.int64)))
        tufted = (looks_front and area > 0.05 * scale**2) or (looks_up and thickness > 0.06 * scale)
        if tufted and _coin(rng, params.buttons_p):
            e1 = corners[1] - corners[0]
            e2 = corners[3] - corners[0]
            n1 = 2 + int(np.linalg.norm(e1) > 0.45 * scale)
            n2 = 2 + int(np.linalg.norm(e2) > 0.45 * scale)
            radius = _u(rng, 0.008, 0.012) * scale
            flat = 0.35
            for s1 in (np.arange(n1) + 1.0) / (n1 + 1):
                for s2 in (np.arange(n2) + 1.0) / (n2 + 1):
                    bv = np.asarray(_UNIT_BUTTON.vertices, dtype=np.float64) * radius
                    bv = bv + (flat - 1.0) * np.outer(bv @ normal, normal)
                    at = corners[0] + s1 * e1 + s2 * e2 - normal * 0.5 * flat * radius
                    out.append((bv + at, np.asarray(_UNIT_BUTTON.faces, dtype=np.int64)))
    screw = _UNIT_SCREW
    for corners, normal, area in unders:
        if area <= 0.02 * scale**2 or not _coin(rng, params.screws_p):
            continue
        centre = corners.mean(axis=0)
        radius = 0.0025 * scale
        for c in corners:
            at = c + (centre - c) * min(0.5, 0.03 * scale / max(np.linalg.norm(centre - c), 1e-9))
            p0, p1 = at + normal * 0.003 * scale, at - normal * 0.012 * scale
            out.append(_cylinder_arrays(screw, p0, p1, radius))
    for p0 in anchors:
        radius = _u(rng, 0.0015, 0.004) * scale
        length = _u(rng, 0.005, 0.02) * scale
        d = rng.normal(size=3)
        p1 = p0 + d / np.linalg.norm(d) * length
        out.append(_cylinder_arrays(screw, p0, p1, radius))

    # Everything stays inside the object's bounding box (pushed back in, or dropped).
    kept = []
    for v, f in out:
        lo, hi = v.min(axis=0), v.max(axis=0)
        shift = np.maximum(env_lo - lo, 0.0) - np.maximum(hi - env_hi, 0.0)
        if np.all(hi - lo <= env_hi - env_lo):
            kept.append((v + shift, f))
    return kept


_UNIT_SCREW = trimesh.creation.cylinder(radius=1.0, height=1.0, sections=6)
_UNIT_BUTTON = trimesh.creation.icosphere(subdivisions=1, radius=1.0)


def _cylinder_arrays(unit: trimesh.Trimesh, p0: np.ndarray, p1: np.ndarray, radius_m: float) -> tuple:
    """A unit cylinder (radius 1, height 1, centred, along z) placed from ``p0`` to ``p1``."""
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    transform = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], axis / length)
    v = np.asarray(unit.vertices, dtype=np.float64) * [radius_m, radius_m, length]
    v = v @ transform[:3, :3].T + (p0 + p1) / 2.0
    return v, np.asarray(unit.faces, dtype=np.int64)


def soupify(
    mesh_or_parts: trimesh.Trimesh | Sequence[trimesh.Trimesh],
    rng: np.random.Generator,
    level: str | Soup | None = "heavy",
) -> trimesh.Trimesh:
    """Rewrite an object as exporters write furniture: a triangle soup.

    The input is the list of primitive parts a builder makes (or a mesh,
    split into its connected components), in the canonical frame (``+z``
    up, front towards ``-y``).  In order, with the knobs of ``level`` (a
    name in :data:`SOUP_LEVELS` or a :class:`Soup`):

    1. every part is cut into its face groups (a box into 6 open sides, a
       cylinder into 2 caps and a wall), and hidden groups and undersides
       are deleted (shells left open; never the faces seen from above or
       from the front, nor what holds the bounding box);
    2. some parts are shrunk and shifted by a few mm (gaps between parts);
    3. the pieces are subdivided to raise the face count, large ones cut
       into tiles, and each piece is moved inwards by a fraction of a mm so
       that no two pieces share a vertex, even after merging;
    4. some parts are written twice, offset by 0-2 mm, some with reversed
       winding;
    5. piping and trim strips, buttons, screws and tiny loose parts are
       added.

    The bounding box stays within 2 mm of the input's and the top surfaces
    (seat, backrest front) within 2.1 mm of where they were (0.3 mm, except
    under buttons, piping and offset duplicates).  Deterministic: the same
    input and ``rng`` state give the same mesh.  ``level`` ``"none"`` (or
    None) returns the input concatenated, unchanged, and draws nothing from
    ``rng``.

    Returns
    -------
    trimesh.Trimesh
        A bare mesh (``process=False``) in the input's frame (not moved back
        onto the floor: :func:`make_object` does that).
    """
    params = _soup_params(level)
    if isinstance(mesh_or_parts, trimesh.Trimesh):
        parts = list(mesh_or_parts.split(only_watertight=False)) if params is not None else [mesh_or_parts]
    else:
        parts = list(mesh_or_parts)
    if not parts:
        raise ValueError("soupify needs at least one part")
    if params is None:
        merged = trimesh.util.concatenate(parts)
        return trimesh.Trimesh(vertices=np.asarray(merged.vertices, dtype=np.float64),
                               faces=np.asarray(merged.faces, dtype=np.int64), process=False)

    parts = [trimesh.Trimesh(vertices=np.asarray(p.vertices, dtype=np.float64),
                             faces=np.asarray(p.faces, dtype=np.int64), process=False) for p in parts]
    boxes = np.array([p.bounds for p in parts])
    env_lo, env_hi = boxes[:, 0].min(axis=0), boxes[:, 1].max(axis=0)
    scale = float(min(1.0, np.max(env_hi - env_lo) / 0.5))
    hulls = [_halfspaces(p) for p in parts]
    eps_m = np.array([0.001, 0.005, 0.010, 0.015]) * scale

    env = (env_lo, env_hi)
    groups, quads, unders = _face_groups(parts, hulls, boxes, env, eps_m, params, rng)
    moved = _open_gaps(parts, boxes, env, scale, params, rng)
    v, f, piece, part_of = _pieces(parts, groups, moved, scale, params, rng)
    v_parts, f_parts, p_parts, n_pieces = _duplicate_shells(v, f, piece, part_of, boxes, env, scale, params, rng)
    # 5. Additions; loose parts sit at random surface points, stuck in or sticking out.
    anchors = v[rng.integers(len(v), size=params.loose_n)]
    for av, af in _soup_additions(quads, unders, anchors, params, rng, scale, env_lo, env_hi):
        f_parts.append(af + sum(len(x) for x in v_parts))
        v_parts.append(av)
        p_parts.append(np.full(len(af), n_pieces))
        n_pieces += 1
    return _shuffled(np.vstack(v_parts), np.vstack(f_parts), np.concatenate(p_parts), n_pieces, rng)


def _face_groups(parts, hulls, boxes, env, eps_m, params, rng):
    """Step 1: each part's face groups, less those that may go (covered by another part or
    facing down); the quads (and those underneath) where buttons and trims may go."""
    env_lo, env_hi = env
    tol = _TOL_M
    groups: list[tuple[int, np.ndarray]] = []
    quads: list[tuple] = []
    unders: list[tuple] = []
    for i, part in enumerate(parts):
        v, f = part.vertices.view(np.ndarray), part.faces.view(np.ndarray)
        patches = _patches(part)
        delete = []
        for patch in patches:
            normals, area = _face_normals(v, f[patch])
            n = (normals * area[:, None]).sum(axis=0)
            # A group that wraps around (a cylinder's wall) faces no direction in particular.
            flat = np.linalg.norm(n) > 0.5 * area.sum()
            n /= max(np.linalg.norm(n), 1e-300)
            points, point_normals = _patch_samples(v, f[patch])
            covered = _covered(points, point_normals, i, hulls, boxes, eps_m)
            underside = flat and n[2] < -0.5
            deletable = covered or underside
            delete.append(deletable and _coin(rng, params.delete_p))
            quad = _quad_facet(v, f[patch]) if len(patch) == 2 else None
            if quad is not None and not covered:
                if underside:
                    unders.append((quad, n, float(area.sum())))
                else:
                    thickness = float(np.ptp(v @ n))
                    quads.append((quad, n, thickness, float(area.sum())))
        delete = np.array(delete)
        if delete.all():
            delete[int(np.argmax([len(p) for p in patches]))] = False
        kept = [p for p, d in zip(patches, delete) if not d]
        # The part must still reach every side of the envelope it reached.
        kv = v[np.unique(f[np.concatenate(kept)].reshape(-1))]
        lo, hi = boxes[i]
        touch_lo, touch_hi = lo <= env_lo + tol, hi >= env_hi - tol
        if np.any(touch_lo & (kv.min(axis=0) > lo + tol)) or np.any(touch_hi & (kv.max(axis=0) < hi - tol)):
            kept = patches
        groups += [(i, p) for p in kept]

    return groups, quads, unders


def _open_gaps(parts, boxes, env, scale, params, rng) -> list[np.ndarray]:
    """Step 2, gaps: shrink and shift some parts (vertices only; topology unchanged)."""
    env_lo, env_hi = env
    tol = _TOL_M
    moved = []
    for i, part in enumerate(parts):
        v = part.vertices.view(np.ndarray).copy()
        if _coin(rng, params.gap_p):
            lo, hi = boxes[i]
            amount = rng.uniform(*params.gap_m, size=3) * scale
            v = _anchored_scale(v, lo, hi, env_lo, env_hi, amount)
            if _coin(rng):
                axis = int(rng.integers(2))
                step = _u(rng, *params.gap_m) * scale * (1.0 if _coin(rng) else -1.0)
                clear = lo[axis] > env_lo[axis] + tol and hi[axis] < env_hi[axis] - tol
                if clear and lo[axis] + step > env_lo[axis] + tol and hi[axis] + step < env_hi[axis] - tol:
                    v[:, axis] += step
        moved.append(v)

    return moved


def _pieces(parts, groups, moved, scale, params, rng):
    """Step 3: one piece per face group, subdivided, tiled and cracked, as flat arrays: vertices
    v, faces f, each face's piece, each piece's part; no vertex is shared by two pieces."""
    vs, fs, pid, weights = [], [], [], []
    offset = 0
    for k, (i, patch) in enumerate(groups):
        f = parts[i].faces.view(np.ndarray)[patch]
        used, local = np.unique(f.reshape(-1), return_inverse=True)
        vs.append(moved[i][used])
        fs.append(local.reshape(-1, 3) + offset)
        pid.append(np.full(len(f), k))
        offset += len(used)
    for k in range(len(groups)):
        weight = 0.0 if _coin(rng, params.unsubdivided_p) else 1.0 / _u(rng, 0.7, 1.5)
        weights.append(np.full(len(pid[k]), weight))
    v, f, piece = _bisect(np.vstack(vs), np.vstack(fs), np.concatenate(pid), np.concatenate(weights),
                          params.target_faces)
    part_of = np.array([i for i, _ in groups], dtype=np.int64)
    if params.tile_m is not None:
        order = np.argsort(piece, kind="stable")
        starts = np.searchsorted(piece[order], np.arange(len(groups) + 1))
        new_piece = np.empty_like(piece)
        new_part: list[int] = []
        for k in range(len(groups)):
            faces_k = order[starts[k]:starts[k + 1]]
            fk = f[faces_k]
            vk = v[np.unique(fk.reshape(-1))]
            if np.ptp(vk, axis=0).max() > 1.5 * params.tile_m * scale:
                labels = _tile_labels(v, fk, params.tile_m * scale, rng)
            else:
                labels = np.zeros(len(faces_k), dtype=np.int64)
            new_piece[faces_k] = len(new_part) + labels
            new_part += [int(part_of[k])] * (int(labels.max()) + 1)
        piece, part_of = new_piece, np.array(new_part, dtype=np.int64)
        v, f = _unshare(v, f, piece)
    n_pieces = len(part_of)
    vertex_piece = np.zeros(len(v), dtype=np.int64)
    vertex_piece[f.reshape(-1)] = np.repeat(piece, 3)
    depth = rng.uniform(*params.crack_m, size=n_pieces) * scale
    v = v - depth[vertex_piece][:, None] * _vertex_normals(v, f)
    return v, f, piece, part_of


def _duplicate_shells(v, f, piece, part_of, boxes, env, scale, params, rng):
    """Step 4: every piece of some parts once more (at least one part, and at least one copy
    exactly in place, when the level duplicates at all).  Returns the lists of vertex, face and
    piece arrays so far and the number of pieces."""
    env_lo, env_hi = env
    tol = _TOL_M
    n_pieces = len(part_of)
    n_parts = len(boxes)
    v_parts, f_parts, p_parts = [v], [f], [piece]
    duplicate = rng.random(n_parts) < params.duplicate_p
    in_place = rng.random(n_parts) < params.duplicate_zero_p
    if params.duplicate_p > 0 and not duplicate.any():
        duplicate[rng.integers(n_parts)] = True
    if params.duplicate_zero_p > 0 and not (duplicate & in_place).any():
        in_place[rng.choice(np.flatnonzero(duplicate))] = True
    for i in np.flatnonzero(duplicate):
        if in_place[i]:
            shift = np.zeros(3)
        else:
            d = rng.normal(size=3)
            shift = d / np.linalg.norm(d) * _u(rng, 0.0, params.duplicate_offset_m) * scale
        lo, hi = boxes[i]
        on_lo, on_hi = lo <= env_lo + tol, hi >= env_hi - tol
        shift = np.where(on_lo & (shift < 0) | on_hi & (shift > 0), -shift, shift)
        shift = np.where(on_lo & on_hi, 0.0, shift)
        reverse = _coin(rng, params.reverse_p)
        own = np.flatnonzero(part_of[piece] == i)
        if not len(own):
            continue
        used, local = np.unique(f[own].reshape(-1), return_inverse=True)
        copy_f = local.reshape(-1, 3) + sum(len(x) for x in v_parts)
        v_parts.append(v[used] + shift)
        f_parts.append(copy_f[:, ::-1] if reverse else copy_f)
        pieces_i, copy_piece = np.unique(piece[own], return_inverse=True)
        p_parts.append(n_pieces + copy_piece.reshape(-1))
        n_pieces += len(pieces_i)

    return v_parts, f_parts, p_parts, n_pieces


def _shuffled(v, f, piece, n_pieces, rng) -> trimesh.Trimesh:
    """Exporters write pieces in no meaningful order: shuffle them, vertices with them."""
    rank = rng.permutation(n_pieces)[piece]
    faces_order = np.argsort(rank, kind="stable")
    f = f[faces_order]
    used, inverse = np.unique(f.reshape(-1), return_inverse=True)
    first_use = np.full(len(used), len(f) * 3)
    np.minimum.at(first_use, inverse.reshape(-1), np.arange(len(f) * 3))
    vertex_order = np.argsort(first_use, kind="stable")
    new_index = np.empty(len(used), dtype=np.int64)
    new_index[vertex_order] = np.arange(len(used))
    f = new_index[inverse.reshape(-1, 3)]
    v = v[used][vertex_order]
    return trimesh.Trimesh(vertices=v, faces=np.ascontiguousarray(f, dtype=np.int64), process=False)
