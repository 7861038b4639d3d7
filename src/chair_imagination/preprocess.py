"""Preprocessing: OBB frame, convex decomposition for collision, mass properties.

Frames
------
``mesh``
    The input file's own axes, scaled to metres.
``obb``
    The minimum-volume oriented bounding box frame (trimesh ``oriented_bounds``): box centred
    at the origin, edges along the axes, extents increasing along x, y, z (longest on z).
    ``x_obb = R_obb_from_mesh @ x_mesh + t_obb_from_mesh``.

Everything downstream (drops, sitting trials) works on the object in the OBB frame; the verdict
maps poses back to the mesh frame.

Collision geometry
------------------
Real meshes are rarely watertight (multi-part CAD files, open scans), so the object is
represented, as in the paper, by a set of convex hulls:

1. Connected parts that are already (nearly) convex become their own hull exactly.
2. The rest goes to the configured decomposer: V-HACD (pybullet's bindings, the algorithm of
   the reference), CoACD, or a single convex hull.  Decomposers run in a forked child process
   with a time limit, so a crash in their C++ code becomes a clear error, not a dead process.
3. Results are cached on disk, keyed by the OBB-frame mesh and the decomposition settings.

Mass, centre of mass and inertia are integrated over the hulls at the configured density (the
reference does the same: meshlab on the V-HACD mesh), which is defined for every input.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import math
import logging
import multiprocessing
import os
import re
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from .io import InputError
from ._proc import atomic_write_bytes, die_with_parent, quiet_stdout
from .settings import PreprocessSettings

__all__ = ["PreparedObject", "prepare", "check_size", "obb_transform", "decompose", "mass_properties",
           "cache_dir", "DECOMPOSITION_VERSION"]

#: Bump when the decomposition code changes in a way that changes its output.
DECOMPOSITION_VERSION = 3

#: Largest number of near-convex parts kept as exact hulls; beyond it the whole mesh is decomposed.
_MAX_PART_HULLS = 48


@dataclass(frozen=True)
class PreparedObject:
    """An object ready for simulation, in its OBB frame.

    Attributes
    ----------
    name : str
        Label for messages (usually the file path).
    R_obb_from_mesh : (3, 3) float
        Rotation of the OBB transform.
    t_obb_from_mesh_m : (3,) float
        Translation of the OBB transform (metres).
    extents_m : (3,) float
        OBB extents, increasing (x smallest, z largest).
    vertices_obb_m, faces : arrays
        The (possibly simplified) visual mesh in the OBB frame.
    hulls : tuple of ((k, 3) float, (f, 3) int)
        Convex collision hulls in the OBB frame.
    mass_kg : float
    com_obb_m : (3,) float
        Centre of mass in the OBB frame.
    inertia_obb_kgm2 : (3, 3) float
        Inertia tensor about the COM, in OBB axes.
    info : dict
        Diagnostics: face counts, watertightness, simplification, decomposition method and
        time, cache hit.
    """

    name: str
    R_obb_from_mesh: np.ndarray
    t_obb_from_mesh_m: np.ndarray
    extents_m: np.ndarray
    vertices_obb_m: np.ndarray
    faces: np.ndarray
    hulls: tuple
    mass_kg: float
    com_obb_m: np.ndarray
    inertia_obb_kgm2: np.ndarray
    info: dict = field(default_factory=dict)

    @property
    def diagonal_m(self) -> float:
        """Length of the OBB diagonal."""
        return float(np.linalg.norm(self.extents_m))

    def hull_points_obb(self) -> np.ndarray:
        """All hull vertices stacked, (n, 3), OBB frame (for lowest/highest point queries)."""
        return np.vstack([v for v, _ in self.hulls])


# ---------------------------------------------------------------------- top level
def prepare(mesh: trimesh.Trimesh, settings: PreprocessSettings | None = None, *,
            name: str = "<mesh>", seed: int = 0) -> PreparedObject:
    """Run the whole preprocessing stage on a metric mesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Validated input mesh, metres, file frame (see :func:`chair_imagination.io.load_mesh`).
    settings : PreprocessSettings
    name : str
        Used in error messages and diagnostics.
    seed : int
        Seed for decomposers that take one.

    Raises
    ------
    InputError
        Implausible size, or a decomposition that failed or produced nothing usable.
    """
    s = settings or PreprocessSettings()
    n_faces_in = int(len(mesh.faces))
    check_size(mesh, s, name)

    # The frame first, on the whole mesh: then everything after it (simplification included)
    # sees the same numbers whatever the orientation of the input.
    T_obb_from_mesh, extents = obb_transform(mesh, canonical=s.canonical_frame)
    R = T_obb_from_mesh[:3, :3]
    t = T_obb_from_mesh[:3, 3]
    v_obb = mesh.vertices @ R.T + t
    if s.canonical_frame:
        # A turned input gives the same coordinates up to rounding noise; at 1 µm they are equal.
        v_obb = np.round(v_obb, 6) + 0.0
    obb_mesh = trimesh.Trimesh(v_obb, np.asarray(mesh.faces, dtype=np.int64), process=False)
    simplified = False
    if n_faces_in > s.simplify_above_faces:
        obb_mesh = simplify(obb_mesh, s.simplify_target_faces)
        simplified = True
    v_obb = np.asarray(obb_mesh.vertices, dtype=np.float64)
    faces = np.asarray(obb_mesh.faces, dtype=np.int64)

    t0 = time.perf_counter()
    all_hulls, method, cache_hit = decompose(obb_mesh, s, seed=seed, name=name)
    if not all_hulls:
        raise InputError(f"{name}: convex decomposition produced no hulls")
    hulls, merged = collision_hulls(all_hulls, s)
    hulls, fid, refine_hit = refined_hulls(obb_mesh, hulls, s, seed=seed, refine=s.refine_hulls)
    cache_hit = cache_hit and refine_hit
    decomposition_s = time.perf_counter() - t0

    watertight = bool(obb_mesh.is_watertight)
    mass, com, inertia, mass_from = _mass(obb_mesh, watertight, all_hulls, s, name)

    info = {
        "n_faces_input": n_faces_in,
        "n_faces_used": int(len(faces)),
        "simplified": simplified,
        "watertight": watertight,
        "n_parts": int(_n_components(obb_mesh)),
        "decomposition": method + ("+merged" if merged else ""),
        "n_hulls_decomposition": len(all_hulls),
        "n_hulls": len(hulls),
        "decomposition_s": round(decomposition_s, 4),
        "decomposition_cached": cache_hit,
        "mass_from": mass_from,
    }
    info["hull_fidelity"] = fid
    return PreparedObject(
        name=name, R_obb_from_mesh=R, t_obb_from_mesh_m=t, extents_m=np.asarray(extents, float),
        vertices_obb_m=v_obb, faces=faces, hulls=tuple(hulls), mass_kg=float(mass),
        com_obb_m=np.asarray(com, float), inertia_obb_kgm2=np.asarray(inertia, float), info=info,
    )


def check_size(mesh: trimesh.Trimesh, s: PreprocessSettings, name: str) -> None:
    """InputError, with the --scale or --units that would fix it, for a mesh implausibly small
    or large for furniture (``s.min_extent_m``, ``s.max_extent_m``)."""
    largest = float(np.ptp(mesh.vertices, axis=0).max())
    if largest < s.min_extent_m:
        factor = 10.0 ** round(math.log10(0.5 / max(largest, 1e-12)))
        raise InputError(
            f"{name}: implausibly small ({largest * 1000:.3g} mm across); if it is not meant to be "
            f"that small, pass --scale {factor:g} (or the --units its coordinates are in)")
    if largest > s.max_extent_m:
        hint = next((f"--units {u}" for u, f in (("cm", 0.01), ("in", 0.0254), ("mm", 0.001))
                     if s.min_extent_m * 5 <= largest * f <= s.max_extent_m / 2), "--scale")
        raise InputError(
            f"{name}: implausibly large ({largest:.4g} m across); if the file is not in metres, "
            f"pass {hint}")


def _mass(obb_mesh: trimesh.Trimesh, watertight: bool, all_hulls, s: PreprocessSettings, name: str):
    """(mass kg, COM (3,), inertia (3, 3), "mesh" or "hulls") in the OBB frame; InputError when
    they are degenerate."""
    if s.mass_source == "mesh_if_watertight" and watertight and obb_mesh.volume > 0:
        mass, com, inertia = _mesh_mass_properties(obb_mesh, s.density_kg_m3)
        # A closed surface that crosses itself can integrate to an inertia no body has.
        if _physical(mass, com, inertia):
            return mass, com, inertia, "mesh"
    # Before merging: merged hulls fill concavities (a vase's hollow), the mass should not.
    mass, com, inertia = mass_properties(all_hulls, s.density_kg_m3)
    if not _finite(mass, com, inertia):
        raise InputError(f"{name}: no volume (mass properties are degenerate)")
    return mass, com, inertia, "hulls"


def obb_transform(mesh: trimesh.Trimesh, *, canonical: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Minimum-volume OBB of a mesh (paper Fig. 3b).

    With ``canonical``, the box's axes, whose order among equal extents and whose signs
    trimesh leaves to the input's orientation, are fixed by the shape (:func:`canonical_axes`).

    Returns
    -------
    T_obb_from_mesh : (4, 4) float
        Homogeneous transform taking mesh coordinates into the OBB frame.
    extents_m : (3,) float
        Box extents in the OBB frame, sorted increasing (x ≤ y ≤ z).
    """
    if canonical:
        T, extents = min_volume_box(np.asarray(mesh.vertices, np.float64))
    else:
        T, extents = trimesh.bounds.oriented_bounds(mesh, ordered=True)
    T = np.asarray(T, dtype=np.float64)
    extents = np.asarray(extents, dtype=np.float64)
    # ordered=True promises increasing extents; enforce it (and det +1) so that the stable-pose
    # grid, the agent scale (middle extent) and L_sit (smallest) always mean the same thing.
    order = np.argsort(extents, kind="stable")
    if not np.array_equal(order, [0, 1, 2]):
        P = np.eye(3)[order]
        if np.linalg.det(P) < 0:
            P[0] *= -1
        T4 = np.eye(4)
        T4[:3, :3] = P
        T = T4 @ T
        extents = extents[order]
    if np.linalg.det(T[:3, :3]) < 0:
        T[0, :] *= -1
    if canonical:
        v = np.asarray(mesh.vertices) @ T[:3, :3].T + T[:3, 3]
        P = canonical_axes(v, np.asarray(mesh.faces), extents)
        T4 = np.eye(4)
        T4[:3, :3] = P
        T = T4 @ T
        extents = np.abs(P) @ extents
    return T, extents


#: Hull facets tried by :func:`min_volume_box` at most (the largest).
_MAX_BOX_CANDIDATES = 96


def min_volume_box(points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The smallest box with a face on a face of the points' convex hull (paper Fig. 3b).

    trimesh's ``oriented_bounds`` searches the same boxes but merges hull normals within 0.1
    rad of each other in spherical coordinates, whose buckets turn with the input: on an
    L-shaped sofa it returned boxes of 4.8 and 6.3 m³ for two turns of one mesh (the box is
    3.5 m³).  Here every distinct face normal is tried, each with its minimum-area rectangle.

    Returns ``T_box_from_points`` (4, 4), box centred at the origin, and the extents (3,).
    """
    from scipy.spatial import ConvexHull

    pts = np.asarray(points_m, np.float64)
    try:
        hull = ConvexHull(pts, qhull_options="Qt")
    except Exception:  # noqa: BLE001 - flat or degenerate points: trimesh handles them
        return trimesh.bounds.oriented_bounds(pts, ordered=True)
    hp = pts[hull.vertices]
    normals = hull.equations[:, :3]
    normals = normals * np.where(normals[:, [2]] < 0, -1.0, 1.0)  # n and -n: one candidate
    tri = pts[hull.simplices]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    # Faces of one hull facet (qhull triangulates it) share a normal: sum their areas.
    keys, first, inverse = np.unique(np.round(normals, 9), axis=0, return_index=True, return_inverse=True)
    facet_area = np.bincount(inverse.ravel(), weights=area, minlength=len(keys))
    # Smooth hulls have thousands of facets: the largest ones hold the box (an order that does
    # not depend on the input's orientation).
    pick = np.argsort(-facet_area, kind="stable")[:_MAX_BOX_CANDIDATES]
    best = (np.inf, None)
    for n in normals[first[pick]]:
        n = n / np.linalg.norm(n)
        a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        u = np.cross(n, a)
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        q = hp @ np.column_stack([u, v])
        h = hp @ n
        try:
            ring = q[ConvexHull(q, qhull_options="Qt").vertices]
        except Exception:  # noqa: BLE001 - degenerate projection
            continue
        edge = np.roll(ring, -1, axis=0) - ring
        norm = np.linalg.norm(edge, axis=1)
        edge = edge[norm > 1e-12] / norm[norm > 1e-12, None]
        perp = edge[:, ::-1] * [-1.0, 1.0]
        x, y = edge @ ring.T, perp @ ring.T
        ex = x.max(axis=1) - x.min(axis=1)
        ey = y.max(axis=1) - y.min(axis=1)
        k = int(np.argmin(ex * ey))
        vol = float(ex[k] * ey[k] * np.ptp(h))
        if vol < best[0] * (1.0 - 1e-9):
            e2 = edge[k, 0] * u + edge[k, 1] * v
            p2 = perp[k, 0] * u + perp[k, 1] * v
            best = (vol, np.vstack([e2, p2, n]))
    axes = best[1]
    if axes is None:
        return trimesh.bounds.oriented_bounds(pts, ordered=True)
    local = pts @ axes.T
    centre = 0.5 * (local.min(axis=0) + local.max(axis=0))
    T = np.eye(4)
    T[:3, :3] = axes
    T[:3, 3] = -centre
    if np.linalg.det(axes) < 0:
        T[0, :] *= -1
    return T, np.ptp(local, axis=0)


def canonical_axes(vertices_box_m: np.ndarray, faces: np.ndarray, extents_m: np.ndarray,
                   tie_rel: float = 1e-6) -> np.ndarray:
    """A signed permutation (3, 3), det +1, that fixes a box frame by the shape inside it.

    The axes stay sorted by extent; axes whose extents tie (within ``tie_rel``) are sorted by
    the surface's second moment along them.  Each axis points to the side where the surface's
    third moment (area-weighted, about the box centre) is positive, so that the frame follows
    the shape, not the input's orientation; to keep det +1, the axis whose moment is nearest 0
    (for a mirror-symmetric object, its symmetry axis: either sign gives the same shape) is
    flipped back when needed.
    """
    tri = np.asarray(vertices_box_m, float)[np.asarray(faces)]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    w = area / max(float(area.sum()), 1e-300)
    c = tri.mean(axis=1)
    m2 = w @ (c * c)
    e = np.asarray(extents_m, float)
    scale = max(float(e.max()), 1e-12)
    # Ties broken by m2 only where extents are equal within noise; otherwise the extent rules.
    key_e = np.where(np.abs(e[:, None] - e[None, :]) <= tie_rel * scale, 0.0, np.sign(e[:, None] - e[None, :]))
    key = key_e + 1e-3 * np.sign(m2[:, None] - m2[None, :]) * (key_e == 0)
    order = sorted(range(3), key=lambda i: sum(key[i, j] > 0 for j in range(3)))
    P = np.eye(3)[order]
    cp = c @ P.T
    m3 = w @ cp ** 3 / (np.maximum(e[order], 1e-12) ** 3)
    signs = np.where(m3 < 0, -1.0, 1.0)
    if np.prod(signs) * np.linalg.det(P) < 0:
        signs[int(np.argmin(np.abs(m3)))] *= -1
    return signs[:, None] * P


def simplify(mesh: trimesh.Trimesh, target_faces: int, min_part_faces: int = 200) -> trimesh.Trimesh:
    """Quadric decimation of a dense mesh to about ``target_faces`` faces.

    Each connected part (faces joined by shared edges) is decimated on its own, with a share of
    the budget proportional to its faces (at least ``min_part_faces``): decimating a whole
    multi-part mesh by 95 % or more breaks it into fragments (a 19-part chair became 177
    pieces), which defeats the per-part hulls.  Parts already within their share are kept as
    they are; when those alone hold more than ``target_faces`` faces (a triangle soup, a scan of
    thousands of fragments) they are decimated together, as one mesh.

    Parts are handled as index arrays, never as one ``Trimesh`` each: a million-face mesh of
    28,000 fragments took 50 s in ``mesh.split`` and ``concatenate`` alone, and a soup of a
    million separate triangles would make a million objects.
    """
    import fast_simplification

    f = np.asarray(mesh.faces, np.int64)
    v = np.asarray(mesh.vertices, np.float64)
    if len(f) == 0:
        return mesh
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(f))
    sizes = np.bincount(labels)
    budgets = np.maximum(min_part_faces, (target_faces * sizes / len(f)).astype(np.int64))
    big = np.flatnonzero(sizes > budgets)
    order = np.argsort(labels, kind="stable")
    starts = np.concatenate([[0], np.cumsum(sizes)])

    def decimate(faces: np.ndarray, budget: int) -> tuple[np.ndarray, np.ndarray]:
        used, inverse = np.unique(faces, return_inverse=True)
        pv, pf = v[used], inverse.reshape(-1, 3)
        if len(pf) <= budget:
            return pv, pf
        qv, qf = fast_simplification.simplify(pv, pf, target_reduction=1.0 - budget / len(pf))
        return (qv, qf) if len(qf) else (pv, pf)  # never lose a part to the decimator

    pieces = [decimate(f[order[starts[i]:starts[i + 1]]], int(budgets[i])) for i in big]
    small = ~np.isin(labels, big)
    if small.any():
        kept = f[small]
        # Many small parts together may still be far above the target: their share of it.
        share = (len(kept) if len(kept) <= target_faces
                 else max(min_part_faces, int(target_faces * len(kept) / len(f))))
        pieces.append(decimate(kept, share))
    offsets = np.cumsum([0] + [len(pv) for pv, _ in pieces])
    merged = trimesh.Trimesh(np.vstack([pv for pv, _ in pieces]),
                             np.vstack([pf + o for (_, pf), o in zip(pieces, offsets)]), process=False)
    return merged if len(merged.faces) else mesh


# ---------------------------------------------------------------------- decomposition
def decompose(mesh_obb: trimesh.Trimesh, s: PreprocessSettings, *, seed: int = 0,
              name: str = "<mesh>") -> tuple[list, str, bool]:
    """Convex collision hulls of a mesh (OBB frame), cached on disk.

    Returns
    -------
    hulls : list of ((k, 3) float, (f, 3) int)
    method : str
        What produced them, e.g. ``"parts+vhacd"``.
    cache_hit : bool
    """
    key = _cache_key(mesh_obb, s, seed)
    path = cache_dir(s) / f"{key}.npz"
    if s.cache and path.exists():
        try:
            return _read_hulls(path) + (True,)
        except Exception:  # a damaged cache entry is recomputed, never trusted
            pass

    hulls, method = _decompose_uncached(mesh_obb, s, seed=seed, name=name)
    if s.cache:
        _write_hulls(path, hulls, method)
    return hulls, method, False


def collision_hulls(hulls, s: PreprocessSettings):
    """The hulls the physics sees: the decomposition, merged down to ``s.max_hulls``."""
    if s.max_hulls > 0 and len(hulls) > s.max_hulls:
        return merge_hulls(hulls, s.max_hulls), True
    return list(hulls), False


def _decompose_uncached(mesh_obb, s: PreprocessSettings, *, seed: int, name: str):
    if s.decomposition == "convex_hull":
        return [_hull(mesh_obb.vertices)], "convex_hull"

    # Parts that are convex already are kept exactly; only the rest needs the decomposer.
    kept, rest = _split_convex_parts(mesh_obb)
    if rest is None:
        return kept, "parts"
    try:
        if s.decomposition == "vhacd":
            hulls = _isolated(_vhacd, rest.vertices, rest.faces, s, name=name, timeout_s=s.decomposition_timeout_s)
        elif s.decomposition == "coacd":
            hulls = _isolated(_coacd, rest.vertices, rest.faces, s, seed, name=name,
                              timeout_s=s.decomposition_timeout_s)
        else:  # pragma: no cover - guarded by Settings
            raise ValueError(s.decomposition)
    except _DecompositionTimeout:
        # Rare pathological inputs (a thin ring at a coarse resolution took V-HACD 300+ s):
        # one hull per remaining connected part is a coarser but usable collision model.
        logging.getLogger(__name__).warning("%s: decomposition timed out; using one hull per part", name)
        fallback = [_hull(p.vertices) for p in rest.split(only_watertight=False)]
        fallback = [h for h in fallback if h is not None] or [_hull(rest.vertices)]
        return kept + [h for h in fallback if h is not None], ("parts+" if kept else "") + "part_hulls_after_timeout"
    hulls = [h for h in (_hull(v) for v, _ in hulls) if h is not None]
    if not hulls:  # decomposer returned nothing usable: fall back to one hull of the rest
        h = _hull(rest.vertices)
        hulls = [h] if h is not None else []
    method = ("parts+" if kept else "") + s.decomposition
    return kept + hulls, method


def fidelity_settings(s: PreprocessSettings):
    """The refinement's numbers from the preprocessing settings."""
    from .fidelity import FidelitySettings

    return FidelitySettings(tol_m=s.refine_tol_m, open_m=s.refine_open_m, min_area_m2=s.refine_min_area_m2,
                            max_hulls=max(int(s.max_hulls), 1) if s.max_hulls > 0 else 10 ** 6)


def refined_hulls(mesh_obb, hulls, s: PreprocessSettings, *, seed: int = 0, refine: bool = True):
    """Collision hulls refined until they keep the mesh's surface (``refine``) and their fidelity
    report (``fidelity.report``), cached; without ``refine`` the hulls as given, measured.

    Returns the hulls, the report and whether it came from the cache.
    """
    from . import fidelity

    f = fidelity_settings(s)
    spec = {"refine": dataclasses.asdict(f) if refine else False, "version": fidelity.REFINE_VERSION,
            "n": len(hulls),
            "hulls": hashlib.sha256(b"".join(np.ascontiguousarray(v, "<f8").tobytes() for v, _ in hulls)).hexdigest()}
    if seed != 0:  # the refinement samples the surface with it (absent for 0: earlier entries stay valid)
        spec["seed"] = int(seed)
    key = hashlib.sha256((_cache_key(mesh_obb, s, seed) + json.dumps(spec, sort_keys=True)).encode()).hexdigest()[:32]
    path = cache_dir(s) / f"{key}-{'refined' if refine else 'measured'}.npz"
    if s.cache and path.exists():
        try:
            out, meta = _read_hulls(path)
            return (out if refine else list(hulls)), json.loads(meta), True
        except Exception:  # a damaged cache entry is recomputed, never trusted
            pass
    if refine:
        r = fidelity.refine_hulls(hulls, mesh_obb.vertices, mesh_obb.faces, f, seed=seed)
        out = [h for h in (_hull(p) for p in r.hulls) if h is not None] or list(hulls)
        report = fidelity.report(r)
    else:
        out = list(hulls)
        report = fidelity.measure(hulls, mesh_obb.vertices, mesh_obb.faces, f, seed=seed)
    if s.cache:
        _write_hulls(path, out if refine else [], json.dumps(report))
    return out, report, False


def merge_hulls(hulls, max_hulls: int):
    """Greedily merge hulls until at most ``max_hulls`` remain (:func:`greedy_box_merge`).

    Overlapping and touching neighbours go first, and the concavities between separate parts
    (the space under a seat, between a seat and a backrest) are filled last.  Collision cost
    grows with the number of hulls, and decomposers return up to a few hundred on real meshes.
    """
    out = []
    for pts in greedy_box_merge([v for v, _ in hulls], max_hulls):
        h = _hull(pts)
        if h is not None:
            out.append(h)
    return out


def greedy_box_merge(points, max_hulls: int, *, max_gap_m: float = math.inf, merge=None,
                     max_refusals: float = math.inf) -> list[np.ndarray]:
    """Merge point sets (each (n_k, 3), one per hull) two at a time down to ``max_hulls``.

    Each step takes the pair whose common bounding box adds the least volume to its two boxes
    (a vectorised O(n²) update of box volumes).  Pairs whose boxes lie more than ``max_gap_m``
    apart are never merged.  ``merge(i, j, stacked)``, when given, returns the merged points or
    None to refuse the pair; after ``max_refusals`` refusals, or when no pair is left, the
    merging stops above the cap.  Without it the union is the two sets stacked.  Returns the
    surviving point sets, in input order.
    """
    pts = [np.asarray(p, np.float64) for p in points]
    if len(pts) <= max_hulls:
        return pts
    lo = np.array([p.min(axis=0) for p in pts])
    hi = np.array([p.max(axis=0) for p in pts])
    alive = np.ones(len(pts), bool)

    def box_vol(a, b):
        return np.prod(np.maximum(b - a, 0.0), axis=-1)

    def too_far(row_lo, row_hi, lo_, hi_):
        return np.max(np.maximum(row_lo - hi_, lo_ - row_hi), axis=-1) > max_gap_m

    own = box_vol(lo, hi)
    cost = box_vol(np.minimum(lo[:, None], lo[None]), np.maximum(hi[:, None], hi[None])) - own[:, None] - own[None]
    np.fill_diagonal(cost, np.inf)
    if math.isfinite(max_gap_m):
        cost[too_far(lo[:, None], hi[:, None], lo[None], hi[None])] = np.inf
    refused = 0
    while alive.sum() > max_hulls and refused < max_refusals:
        k = int(np.argmin(cost))
        if not np.isfinite(cost.flat[k]):
            break
        i, j = np.unravel_index(k, cost.shape)
        stacked = np.vstack([pts[i], pts[j]])
        merged = stacked if merge is None else merge(i, j, stacked)
        if merged is None:
            cost[i, j] = cost[j, i] = np.inf
            refused += 1
            continue
        pts[i] = merged
        lo[i], hi[i] = merged.min(axis=0), merged.max(axis=0)
        own[i] = box_vol(lo[i], hi[i])
        alive[j] = False
        cost[j, :] = cost[:, j] = np.inf
        row = box_vol(np.minimum(lo[i], lo), np.maximum(hi[i], hi)) - own[i] - own
        row[~alive] = np.inf
        row[i] = np.inf
        if math.isfinite(max_gap_m):
            row[too_far(lo[i], hi[i], lo, hi)] = np.inf
        cost[i, :] = cost[:, i] = row
    return [pts[k] for k in np.flatnonzero(alive)]


def _volume(points: np.ndarray) -> float:
    from scipy.spatial import ConvexHull

    try:
        return float(ConvexHull(points, qhull_options="QbB Pp Qt").volume)
    except Exception:
        return 0.0


def _split_convex_parts(mesh_obb: trimesh.Trimesh, tol_abs_m: float = 0.01, tol_rel: float = 0.03):
    """Split off connected parts that are within tolerance of their own convex hull.

    A part counts as convex when no point of its hull surface lies farther than
    ``max(tol_abs_m, tol_rel · part size)`` from the part's surface.  Returns the kept hulls and
    the remaining mesh (or None when nothing remains).
    """
    # Count first: building a submesh per part costs ~2 ms each (31 s for a 15,900-part soup).
    if _n_components(mesh_obb) > 4 * _MAX_PART_HULLS:
        return [], mesh_obb
    parts = mesh_obb.split(only_watertight=False)
    kept, rest = [], []
    for part in parts:
        hull = _hull(part.vertices)
        if hull is None or len(part.faces) < 4:
            rest.append(part)
            continue
        hv, hf = hull
        hull_mesh = trimesh.Trimesh(hv, hf, process=False)
        size = float(np.ptp(hv, axis=0).max())
        tol = max(tol_abs_m, tol_rel * size)
        if _hull_gap(part, hull_mesh) <= tol:
            kept.append(hull)
        else:
            rest.append(part)
    if len(kept) > _MAX_PART_HULLS:
        return [], mesh_obb
    if not rest:
        return kept, None
    return kept, trimesh.util.concatenate(rest)


def _hull_gap(part: trimesh.Trimesh, hull: trimesh.Trimesh, n: int = 300) -> float:
    """Largest distance from the hull's surface to the part's surface (sampled, metres)."""
    rng_seed = 0
    hp, _ = trimesh.sample.sample_surface(hull, n, seed=rng_seed)
    pp, _ = trimesh.sample.sample_surface(part, 10 * n, seed=rng_seed)
    pp = np.vstack([pp, part.vertices])
    d, _ = cKDTree(pp).query(np.vstack([hp, hull.vertices]))
    return float(d.max())


#: Hulls thinner than this get their points offset to it: engines (MuJoCo's qhull) reject
#: nearly coplanar point sets, and a sub-millimetre slab is not a meaningful collision solid.
_MIN_HULL_THICKNESS_M = 0.002


def _hull(points) -> tuple[np.ndarray, np.ndarray] | None:
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) < 3:
        return None
    pts = _thicken(pts)
    try:
        h = trimesh.convex.convex_hull(pts, qhull_options="QbB Pp Qt")
    except Exception:
        return None
    if len(h.faces) < 4 or not (h.volume > 1e-12):
        return None
    return np.asarray(h.vertices, np.float64), np.asarray(h.faces, np.int64)


def _thicken(pts: np.ndarray) -> np.ndarray:
    """Give a (nearly) flat point set the minimum thickness along its thinnest direction."""
    centred = pts - pts.mean(axis=0)
    _, sv, vt = np.linalg.svd(centred, full_matrices=False)
    if len(sv) < 3:
        return pts
    n = vt[-1]
    d = centred @ n
    if np.ptp(d) >= _MIN_HULL_THICKNESS_M or sv[1] <= 1e-9:
        return pts
    half = 0.5 * _MIN_HULL_THICKNESS_M
    return np.vstack([pts + np.outer(half - d, n), pts + np.outer(-half - d, n)])


#: V-HACD 2's smallest accepted voxel count.
_VHACD_MIN_RESOLUTION = 10_000


def vhacd_voxels(extents_m, s: PreprocessSettings) -> int:
    """Voxel count given to V-HACD for a mesh whose bounding box has these extents (metres):
    ``s.vhacd_resolution``, reduced so that no voxel edge is below ``s.vhacd_min_voxel_m``."""
    n = int(s.vhacd_resolution)
    v = float(s.vhacd_min_voxel_m)
    if v > 0:
        box_m3 = float(np.prod(np.maximum(np.asarray(extents_m, float), v)))
        n = min(n, max(_VHACD_MIN_RESOLUTION, int(round(box_m3 / v ** 3))))
    return n


def _vhacd(vertices, faces, s: PreprocessSettings):
    from .physics.bullet import vhacd

    voxels = vhacd_voxels(np.ptp(np.asarray(vertices, float), axis=0), s)
    with tempfile.TemporaryDirectory(prefix="chair-vhacd-") as d:
        src, dst, log = (os.path.join(d, n) for n in ("in.obj", "out.obj", "log.txt"))
        trimesh.Trimesh(vertices, faces, process=False).export(src)
        vhacd(src, dst, log, resolution=voxels, max_vertices_per_hull=s.max_hull_vertices)
        return _read_obj_objects(dst)


def _coacd(vertices, faces, s: PreprocessSettings, seed: int):
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(
        coacd.Mesh(np.asarray(vertices, np.float64), np.asarray(faces, np.int32)),
        threshold=s.coacd_threshold, max_convex_hull=s.coacd_max_hulls,
        preprocess_mode=s.coacd_preprocess_mode,
        preprocess_resolution=s.coacd_preprocess_resolution, resolution=s.coacd_resolution,
        mcts_nodes=s.coacd_mcts_nodes, mcts_iterations=s.coacd_mcts_iterations,
        mcts_max_depth=s.coacd_mcts_depth, max_ch_vertex=s.max_hull_vertices, decimate=True,
        seed=seed)
    return [(np.asarray(v), np.asarray(f)) for v, f in parts]


def _read_obj_objects(path: str) -> list[tuple[np.ndarray, np.ndarray]]:
    """Read the hulls of a multi-object OBJ (one ``o`` block per hull, global vertex indices)."""
    verts: list[list[float]] = []
    objects: list[list[list[int]]] = []
    with open(path) as fh:
        for line in fh:
            if line.startswith("o "):
                objects.append([])
            elif line.startswith("v "):
                verts.append([float(x) for x in line.split()[1:4]])
            elif line.startswith("f "):
                if not objects:
                    objects.append([])
                objects[-1].append([int(tok.split("/")[0]) - 1 for tok in line.split()[1:4]])
    v = np.asarray(verts, dtype=np.float64).reshape(-1, 3)
    out = []
    for faces in objects:
        if not faces:
            continue
        f = np.asarray(faces, dtype=np.int64)
        used = np.unique(f)
        out.append((v[used], np.searchsorted(used, f)))
    return out


class _DecompositionTimeout(InputError):
    """The decomposer ran past its time limit."""


def _isolated(fn, *args, name: str, timeout_s: float = 600.0):
    """Run ``fn(*args)`` in a forked child; C++ crashes and hangs become InputError.

    Decomposers print to the process's stdout from C++; the child's stdout goes to /dev/null.
    """
    ctx = multiprocessing.get_context("fork")
    recv, send = ctx.Pipe(duplex=False)

    def child():
        try:
            die_with_parent()
            quiet_stdout()
            send.send(("ok", fn(*args)))
        except BaseException as exc:  # noqa: BLE001 - reported to the parent
            send.send(("error", f"{type(exc).__name__}: {exc}"))
        finally:
            send.close()

    proc = ctx.Process(target=child, daemon=True)
    proc.start()
    send.close()
    try:
        if not recv.poll(timeout_s):
            proc.kill()
            raise _DecompositionTimeout(f"{name}: convex decomposition did not finish within {timeout_s:.0f} s")
        try:
            status, payload = recv.recv()
        except EOFError:
            proc.join(5)
            raise InputError(
                f"{name}: convex decomposition crashed (exit code {proc.exitcode}); "
                f"try --settings with preprocess.decomposition = \"convex_hull\" or \"coacd\"") from None
    finally:
        recv.close()
        proc.join(5)
        if proc.is_alive():
            proc.kill()
    if status != "ok":
        raise InputError(f"{name}: convex decomposition failed ({payload})")
    return payload


# ---------------------------------------------------------------------- mass properties
def mass_properties(hulls, density_kg_m3: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, COM and inertia about the COM of a union of convex hulls (overlaps count twice).

    Parameters
    ----------
    hulls : sequence of ((k, 3) float, (f, 3) int)
        Closed convex hulls, metres, any frame.
    density_kg_m3 : float

    Returns
    -------
    mass_kg : float
    com_m : (3,) float
        In the hulls' frame.
    inertia_kgm2 : (3, 3) float
        About the COM, in the hulls' axes.
    """
    mass = 0.0
    first = np.zeros(3)
    second = np.zeros((3, 3))  # Σ (I_i about origin)
    for v, f in hulls:
        m = trimesh.Trimesh(v, f, process=False)
        m.fix_normals()  # outward winding: volume integrals need it
        props = m.mass_properties
        vol = float(props.volume)
        if not vol > 0:
            continue
        mi = vol * density_kg_m3
        ci = np.asarray(props.center_mass)
        Ii = np.asarray(props.inertia) * density_kg_m3  # trimesh: unit density, about its COM
        mass += mi
        first += mi * ci
        second += Ii + mi * (np.dot(ci, ci) * np.eye(3) - np.outer(ci, ci))
    if mass <= 0:
        return 0.0, np.full(3, np.nan), np.full((3, 3), np.nan)
    com = first / mass
    inertia = second - mass * (np.dot(com, com) * np.eye(3) - np.outer(com, com))
    return mass, com, 0.5 * (inertia + inertia.T)


def _finite(mass_kg: float, com_m: np.ndarray, inertia_kgm2: np.ndarray) -> bool:
    """Positive mass, a finite centre and a finite inertia."""
    return bool(mass_kg > 0 and np.all(np.isfinite(com_m)) and np.all(np.isfinite(inertia_kgm2)))


def _physical(mass_kg: float, com_m: np.ndarray, inertia_kgm2: np.ndarray) -> bool:
    """Whether mass properties belong to a rigid body: :func:`_finite`, and a symmetric inertia
    whose principal moments are positive and obey the triangle inequality."""
    if not _finite(mass_kg, com_m, inertia_kgm2):
        return False
    moments = np.linalg.eigvalsh(0.5 * (inertia_kgm2 + inertia_kgm2.T))
    scale = float(np.abs(moments).max())
    return bool(moments[0] > 1e-9 * scale and moments[0] + moments[1] >= moments[2] * (1.0 - 1e-9))


def _mesh_mass_properties(mesh, density):
    props = mesh.mass_properties
    vol = float(props.volume)
    return vol * density, np.asarray(props.center_mass), np.asarray(props.inertia) * density


# ---------------------------------------------------------------------- cache
def cache_dir(s: PreprocessSettings) -> Path:
    """Folder of the decomposition cache (created on demand)."""
    if s.cache_dir:
        d = Path(s.cache_dir)
    elif os.environ.get("CHAIR_IMAGINATION_CACHE"):
        d = Path(os.environ["CHAIR_IMAGINATION_CACHE"])
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        d = Path(base) / "chair-imagination"
    return d


#: Names of the cache's own files: decompositions (``<key>.npz``), refined or measured hulls
#: (``<key>-refined.npz``, ``<key>-measured.npz``) and the temporary files of a killed write
#: (``.<entry>.<random>.tmp``; ``tmp<random>.tmp`` before 2026-12-17).
_ENTRY = r"[0-9a-f]{32}(?:-refined|-measured)?\.npz"
_CACHE_ENTRY = re.compile(rf"^(?:{_ENTRY}|\.{_ENTRY}\.\w+\.tmp|tmp\w*\.tmp)$")


def cache_entries(folder: Path) -> list[Path]:
    """The decomposition cache's own files in ``folder`` (nothing else a user keeps there)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    return sorted(f for f in folder.iterdir() if _CACHE_ENTRY.match(f.name) and f.is_file())


def _cache_key(mesh_obb, s: PreprocessSettings, seed: int) -> str:
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(np.round(mesh_obb.vertices, 9), dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(mesh_obb.faces, dtype="<i8").tobytes())
    relevant = {k: getattr(s, k) for k in (
        "decomposition", "coacd_threshold", "coacd_preprocess_mode", "coacd_preprocess_resolution",
        "coacd_resolution", "coacd_mcts_iterations", "coacd_mcts_depth", "coacd_mcts_nodes",
        "coacd_max_hulls", "max_hull_vertices", "vhacd_resolution")}
    if s.vhacd_min_voxel_m > 0:  # absent when off, so that earlier cache entries stay valid
        relevant["vhacd_min_voxel_m"] = s.vhacd_min_voxel_m
    relevant["seed"] = seed if s.decomposition == "coacd" else 0
    relevant["version"] = DECOMPOSITION_VERSION
    h.update(json.dumps(relevant, sort_keys=True).encode())
    return h.hexdigest()[:32]


def _write_hulls(path: Path, hulls, method: str) -> None:
    arrays = {"method": np.array(method)}
    for i, (v, f) in enumerate(hulls):
        arrays[f"v{i}"] = v
        arrays[f"f{i}"] = f
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    try:
        atomic_write_bytes(path, buf.getvalue())  # a killed run never leaves a truncated entry
    except OSError:
        logging.getLogger(__name__).warning("could not write decomposition cache %s", path)


def _read_hulls(path: Path):
    with np.load(path, allow_pickle=False) as data:
        n = sum(1 for k in data.files if k.startswith("v"))
        hulls = [(data[f"v{i}"], data[f"f{i}"]) for i in range(n)]
        return hulls, str(data["method"])


def _n_components(mesh) -> int:
    try:
        return int(trimesh.graph.connected_components(mesh.face_adjacency, nodes=np.arange(len(mesh.faces)),
                                                       min_len=1).__len__())
    except Exception:
        return -1
