"""Small geometry helpers of the furniture generator: boxes, cylinders, bars, tubes,
surfaces of revolution, and how parts are assembled (canonical frame, metres)."""

from __future__ import annotations

from typing import Sequence

import numpy as np
import trimesh

# Low tessellation keeps datasets small; thin legs do not need 32 sides.
_SECTIONS = 16

#: What a builder returns: the parts and the seat-top height (m; None without a seat).
Built = tuple[list[trimesh.Trimesh], float | None]

def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _coin(rng: np.random.Generator, p: float = 0.5) -> bool:
    return bool(rng.random() < p)


def _box(size_m: Sequence[float], center_m: Sequence[float]) -> trimesh.Trimesh:
    """Axis-aligned box with edge lengths ``size_m`` centred at ``center_m``."""
    transform = trimesh.transformations.translation_matrix(np.asarray(center_m, float))
    return trimesh.creation.box(extents=np.asarray(size_m, float), transform=transform)


def _box_from_bounds(lo_m: Sequence[float], hi_m: Sequence[float]) -> trimesh.Trimesh:
    lo = np.asarray(lo_m, float)
    hi = np.asarray(hi_m, float)
    return _box(hi - lo, (lo + hi) / 2.0)


def _cylinder(
    p0_m: Sequence[float], p1_m: Sequence[float], radius_m: float, sections: int = _SECTIONS
) -> trimesh.Trimesh:
    """Capped cylinder of ``radius_m`` whose axis runs from ``p0_m`` to ``p1_m``."""
    segment = np.array([p0_m, p1_m], dtype=float)
    return trimesh.creation.cylinder(radius=radius_m, segment=segment, sections=sections)


def _bar(
    p0_m: Sequence[float], p1_m: Sequence[float], width_m: float, thickness_m: float
) -> trimesh.Trimesh:
    """Rectangular bar from ``p0_m`` to ``p1_m``.

    The bar's long axis follows the segment; the minimal rotation from ``+x``
    is used, so for near-horizontal segments ``thickness_m`` stays roughly
    vertical (what a plank or a chair-base spoke looks like).
    """
    p0 = np.asarray(p0_m, float)
    p1 = np.asarray(p1_m, float)
    direction = p1 - p0
    length_m = float(np.linalg.norm(direction))
    bar = trimesh.creation.box(extents=[length_m, width_m, thickness_m])
    transform = trimesh.geometry.align_vectors([1.0, 0.0, 0.0], direction / length_m)
    transform[:3, 3] = (p0 + p1) / 2.0
    bar.apply_transform(transform)
    return bar


def _sphere(center_m: Sequence[float], radius_m: float) -> trimesh.Trimesh:
    sphere = trimesh.creation.icosphere(subdivisions=1, radius=radius_m)
    sphere.apply_translation(np.asarray(center_m, float))
    return sphere


def _ring(center_m: Sequence[float], major_radius_m: float, minor_radius_m: float) -> trimesh.Trimesh:
    """Horizontal torus (footrest ring, lamp-shade rim) centred at ``center_m``."""
    transform = trimesh.transformations.translation_matrix(np.asarray(center_m, float))
    return trimesh.creation.torus(
        major_radius_m, minor_radius_m, major_sections=32, minor_sections=8, transform=transform
    )


def _revolve(profile_rz_m: np.ndarray, sections: int = 32) -> trimesh.Trimesh:
    """Solid of revolution about ``+z`` from a closed ``(radius, z)`` profile.

    The profile must be counter-clockwise in the (r, z) half plane for the
    faces to point outwards.
    """
    return trimesh.creation.revolve(np.asarray(profile_rz_m, float), sections=sections)


def _fillet_polyline(points_m: np.ndarray, bend_radius_m: float, n_arc: int = 6) -> np.ndarray:
    """Replace the interior corners of a 3D polyline by circular arcs.

    Bent steel tube (cantilever chairs) has rounded corners; the arc is
    clamped so that it never consumes more than half of an adjacent segment.
    """
    pts = np.asarray(points_m, float)
    out = [pts[0]]
    for i in range(1, len(pts) - 1):
        prev_pt, corner, next_pt = pts[i - 1], pts[i], pts[i + 1]
        a = corner - prev_pt
        b = next_pt - corner
        len_a, len_b = np.linalg.norm(a), np.linalg.norm(b)
        a /= len_a
        b /= len_b
        turn_rad = float(np.arccos(np.clip(a @ b, -1.0, 1.0)))
        if turn_rad < 1e-3:
            out.append(corner)
            continue
        tangent_m = bend_radius_m * np.tan(turn_rad / 2.0)
        tangent_m = min(tangent_m, 0.5 * len_a, 0.5 * len_b)
        radius_m = tangent_m / np.tan(turn_rad / 2.0)
        start = corner - a * tangent_m
        inward = b - (b @ a) * a
        inward /= np.linalg.norm(inward)
        center = start + inward * radius_m
        for k in range(n_arc + 1):
            psi = turn_rad * k / n_arc
            out.append(center + radius_m * (-inward * np.cos(psi) + a * np.sin(psi)))
    out.append(pts[-1])
    return np.asarray(out)


def _tube(points_m: np.ndarray, radius_m: float) -> list[trimesh.Trimesh]:
    """Round tube along a polyline: cylinders plus joint spheres to hide gaps."""
    pts = np.asarray(points_m, float)
    parts = []
    for p0, p1 in zip(pts[:-1], pts[1:]):
        if np.linalg.norm(p1 - p0) > 1e-6:
            parts.append(_cylinder(p0, p1, radius_m, sections=12))
    # Only sharp joints leave visible gaps between cylinder caps; filleted
    # arcs turn by a few degrees per step and need no filler.
    for prev_pt, joint, next_pt in zip(pts[:-2], pts[1:-1], pts[2:]):
        a, b = joint - prev_pt, next_pt - joint
        cos_turn = a @ b / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-12)
        if cos_turn < np.cos(np.deg2rad(20.0)):
            parts.append(_sphere(joint, radius_m))
    return parts


def _tilt_backwards(parts: list[trimesh.Trimesh], tilt_rad: float, pivot_m: Sequence[float]) -> None:
    """Rotate parts in place about the x axis through ``pivot_m``.

    A positive ``tilt_rad`` leans ``+z`` towards ``+y`` (backwards, since the
    front of a seat faces ``-y``).
    """
    transform = trimesh.transformations.rotation_matrix(-tilt_rad, [1.0, 0.0, 0.0], pivot_m)
    for part in parts:
        part.apply_transform(transform)


def _leg(
    x_m: float, y_m: float, z0_m: float, z1_m: float, size_m: float, round_leg: bool
) -> trimesh.Trimesh:
    """Vertical leg; ``size_m`` is the side of a square leg or a round leg's diameter."""
    if round_leg:
        return _cylinder((x_m, y_m, z0_m), (x_m, y_m, z1_m), size_m / 2.0)
    return _box((size_m, size_m, z1_m - z0_m), (x_m, y_m, (z0_m + z1_m) / 2.0))


def _rod(
    p0_m: Sequence[float], p1_m: Sequence[float], size_m: float, round_rod: bool
) -> trimesh.Trimesh:
    """Round or square rod (stretcher, splayed leg) between two points."""
    if round_rod:
        return _cylinder(p0_m, p1_m, size_m / 2.0)
    return _bar(p0_m, p1_m, size_m, size_m)


def _assemble(parts: list[trimesh.Trimesh]) -> tuple[trimesh.Trimesh, float]:
    """Concatenate parts and move them into the canonical frame.

    Returns
    -------
    mesh : trimesh.Trimesh
        Lowest vertex on ``z = 0``, bounding box centred in ``x``-``y``.
    z_shift_m : float
        Translation applied along ``z`` (to correct recorded seat heights).
    """
    merged = trimesh.util.concatenate(parts)
    # A bare Trimesh (no visuals/metadata) keeps every exporter's output
    # minimal and byte-deterministic.
    mesh = trimesh.Trimesh(
        vertices=np.asarray(merged.vertices, dtype=np.float64),
        faces=np.asarray(merged.faces, dtype=np.int64),
        process=False,
    )
    lo, hi = mesh.bounds
    shift = np.array([-(lo[0] + hi[0]) / 2.0, -(lo[1] + hi[1]) / 2.0, -lo[2]])
    mesh.apply_translation(shift)
    return mesh, float(shift[2])
