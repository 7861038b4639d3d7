"""Procedural furniture generator for benchmarking the chair classifier.

Builds labelled, multi-part triangle meshes of chairs, chair-like hard
negatives and everyday non-chair objects, and writes them as a dataset of
mesh files plus a ``labels.csv``.

Frames and units
----------------
All lengths are metres.  Every object is first built in its *canonical frame*:

* ``+z`` is up and the object stands in its normal use pose on the floor
  plane ``z = 0`` (its lowest vertex is exactly at ``z = 0``);
* the axis-aligned bounding box is centred on the origin in ``x`` and ``y``;
* ``x`` is the object's width (left-right) and ``y`` its depth.  For seats,
  the side a person sits down from (the "front") faces ``-y`` and the
  backrest is at ``+y``.

:func:`generate_dataset` then applies a uniformly random rotation
``R_file_from_canonical`` to each mesh before writing it, so that
``v_file = R_file_from_canonical @ v_canonical``.  The CSV records the world
up direction expressed in file coordinates, ``u = R_file_from_canonical @
[0, 0, 1]``; rotating the file by ``R_file_from_canonical^-1`` puts ``u``
back on ``+z``.

Meshes are concatenations of overlapping primitive parts (boxes, cylinders,
tori, surfaces of revolution).  They are deliberately *not* boolean-unioned
and therefore not watertight, like most real CAD/web meshes.

Triangle soup
-------------
Real exported furniture (SketchUp, 3ds, Blender, game and web assets) is
messier still: hundreds to thousands of disconnected, open, overlapping
pieces.  :func:`soupify` rewrites any object that way (``make_object(kind,
rng, soup="heavy")``, ``generate_dataset(..., soup="heavy",
soup_fraction=0.5)``, ``chair-imagination synth OUT --soup heavy``): parts cut
into open face groups and tiles, hidden faces and undersides deleted, small
gaps, duplicated shells (0-2 mm apart, some reversed), piping, trims,
buttons and screws, and a face count raised by subdivision (``mild``:
6 000-15 000 faces in tens to hundreds of pieces; ``heavy``: 40 000-85 000
faces in hundreds to thousands of pieces; under a second per object).  The
label, the bounding box (within 2 mm) and the surfaces seen from above and
from the front (the seat, the backrest) stay.  Soup datasets add a ``soup``
column to ``labels.csv``; the default (no soup) writes exactly the files of
earlier versions.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

__all__ = [
    "CHAIR_STYLES",
    "NON_CHAIR_CLASSES",
    "CSV_COLUMNS",
    "SUPPORTED_FORMATS",
    "SOUP_COLUMN",
    "SOUP_LEVELS",
    "SOUP_LEVEL_NAMES",
    "Soup",
    "make_parts",
    "make_object",
    "soupify",
    "generate_dataset",
]

CHAIR_STYLES: tuple[str, ...] = (
    "four_legged",
    "armchair",
    "office_chair",
    "cantilever",
    "sofa",
    "bench_with_back",
    "bar_chair",
)

NON_CHAIR_CLASSES: tuple[str, ...] = (
    "table",
    "desk",
    "coffee_table",
    "bed",
    "bathtub",
    "cup",
    "bowl",
    "bottle",
    "bookcase",
    "cabinet",
    "tv_stand",
    "floor_lamp",
    "monitor",
    "box",
    "stool",
    "backless_bench",
    # Hard negatives: look like chairs but do not afford sitting.
    "chair_no_seat",
    "chair_two_legs",
    "chair_too_high",
    "chair_too_small",
)

CSV_COLUMNS: tuple[str, ...] = (
    "file",
    "label",
    "seat_kind",
    "category",
    "style",
    "toy",
    "up_x",
    "up_y",
    "up_z",
    "height_m",
    "n_faces",
    "seed",
)

#: Extra last column of ``labels.csv`` (the soup level of each object), written
#: only by datasets that ask for soup, so default datasets keep their bytes.
SOUP_COLUMN = "soup"

SUPPORTED_FORMATS: tuple[str, ...] = ("obj", "ply", "stl", "glb", "off")

# kind -> (label, seat_kind, category)
_KIND_META: dict[str, tuple[str, str, str]] = {
    "four_legged": ("chair", "back", "chair"),
    "armchair": ("chair", "back", "armchair"),
    "office_chair": ("chair", "back", "office_chair"),
    "cantilever": ("chair", "back", "chair"),
    "sofa": ("chair", "back", "sofa"),
    "bench_with_back": ("chair", "back", "bench"),
    "bar_chair": ("chair", "back", "bar_chair"),
    "table": ("non_chair", "none", "table"),
    "desk": ("non_chair", "none", "desk"),
    "coffee_table": ("non_chair", "none", "coffee_table"),
    "bed": ("non_chair", "none", "bed"),
    "bathtub": ("non_chair", "none", "bathtub"),
    "cup": ("non_chair", "none", "cup"),
    "bowl": ("non_chair", "none", "bowl"),
    "bottle": ("non_chair", "none", "bottle"),
    "bookcase": ("non_chair", "none", "bookcase"),
    "cabinet": ("non_chair", "none", "cabinet"),
    "tv_stand": ("non_chair", "none", "tv_stand"),
    "floor_lamp": ("non_chair", "none", "floor_lamp"),
    "monitor": ("non_chair", "none", "monitor"),
    "box": ("non_chair", "none", "box"),
    "stool": ("non_chair", "backless", "stool"),
    "backless_bench": ("non_chair", "backless", "backless_bench"),
    "chair_no_seat": ("non_chair", "none", "chair_like"),
    "chair_two_legs": ("non_chair", "none", "chair_like"),
    "chair_too_high": ("non_chair", "none", "chair_like"),
    "chair_too_small": ("non_chair", "none", "chair_like"),
}

# Low tessellation keeps datasets small; thin legs do not need 32 sides.
_SECTIONS = 16


# ---------------------------------------------------------------------------
# Small geometry helpers (all coordinates in the canonical frame, metres)
# ---------------------------------------------------------------------------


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


# ---------------------------------------------------------------------------
# Chair building blocks
# ---------------------------------------------------------------------------


def _backrest_parts(
    rng: np.random.Generator,
    *,
    width_m: float,
    y_pivot_m: float,
    z_pivot_m: float,
    z_bottom_m: float,
    rise_m: float,
    tilt_rad: float,
    post_size_m: float,
    round_posts: bool,
) -> list[trimesh.Trimesh]:
    """Two posts plus a panel, vertical slats or horizontal rails.

    Built upright with the posts' rear faces on ``y = y_pivot_m`` and then
    tilted about the x axis through ``(0, y_pivot_m, z_pivot_m)``, so the top
    ends ``rise_m`` (vertically) above ``z_pivot_m``.  The posts start at
    ``z_bottom_m`` below the pivot so they overlap the seat, like real joints.
    """
    length_m = rise_m / np.cos(tilt_rad)
    z_top = z_pivot_m + length_m
    x_post = width_m / 2.0 - post_size_m / 2.0
    y_post = y_pivot_m - post_size_m / 2.0
    parts = [
        _leg(sx * x_post, y_post, z_bottom_m, z_top, post_size_m, round_posts) for sx in (-1.0, 1.0)
    ]
    inner_w = 2.0 * x_post
    style = str(rng.choice(["panel", "slats", "rails"]))
    if style == "panel":
        panel_h = max(0.12, _u(rng, 0.4, 1.0) * (length_m - 0.03))
        panel_t = _u(rng, 0.012, 0.03)
        z_hi = z_top - _u(rng, 0.0, 0.02)
        parts.append(_box((inner_w, panel_t, panel_h), (0.0, y_post, z_hi - panel_h / 2.0)))
    elif style == "slats":
        top_h = _u(rng, 0.05, 0.09)
        low_h = _u(rng, 0.03, 0.05)
        rail_t = _u(rng, 0.015, 0.025)
        z_low = z_pivot_m + _u(rng, 0.06, 0.12)
        parts.append(_box((inner_w, rail_t, top_h), (0.0, y_post, z_top - top_h / 2.0)))
        parts.append(_box((inner_w, rail_t, low_h), (0.0, y_post, z_low)))
        n_slats = int(rng.integers(3, 7))
        slat_w = _u(rng, 0.02, 0.045)
        span = z_top - top_h / 2.0 - z_low
        for x in np.linspace(-x_post, x_post, n_slats + 2)[1:-1]:
            parts.append(_box((slat_w, rail_t * 0.8, span), (x, y_post, z_low + span / 2.0)))
    else:
        n_rails = int(rng.integers(2, 5))
        rail_h = _u(rng, 0.04, 0.08)
        rail_t = _u(rng, 0.015, 0.025)
        z_lo = z_pivot_m + max(0.08, 0.25 * length_m)
        for z in np.linspace(z_lo, z_top - rail_h / 2.0, n_rails):
            parts.append(_box((inner_w, rail_t, rail_h), (0.0, y_post, z)))
    _tilt_backwards(parts, tilt_rad, (0.0, y_pivot_m, z_pivot_m))
    return parts


_ALL_LEGS = ("fl", "fr", "rl", "rr")


def _frame_chair(
    rng: np.random.Generator,
    *,
    seat_top_m: float,
    legs: Sequence[str] = _ALL_LEGS,
    seat: str = "panel",
    arms: bool = False,
    footrest: bool = False,
    width_m: float | None = None,
    depth_m: float | None = None,
    rise_m: float | None = None,
    stretcher_z_m: Sequence[float] | None = None,
) -> tuple[list[trimesh.Trimesh], float]:
    """Wooden/metal frame chair: legs, optional apron and stretchers, seat, back.

    Parameters
    ----------
    seat_top_m : float
        Height of the top of the seat surface above the floor, metres.
    legs : sequence of {'fl', 'fr', 'rl', 'rr'}
        Which legs exist (front/rear, left/right); hard negatives drop some.
    seat : {'panel', 'frame', 'none'}
        Solid seat panel, a perimeter frame with an open hole, or nothing.
    arms, footrest : bool
        Add armrests / a footrest (ring or bars) for bar chairs.

    Returns
    -------
    parts : list of trimesh.Trimesh
        Parts in the canonical chair frame (front towards ``-y``).
    seat_top_m : float
        Seat height as built (before the final floor alignment).
    """
    width_m = _u(rng, 0.40, 0.60) if width_m is None else width_m
    depth_m = _u(rng, 0.38, 0.55) if depth_m is None else depth_m
    rise_m = _u(rng, 0.30, 0.58) if rise_m is None else rise_m
    tilt_rad = np.deg2rad(_u(rng, 0.0, 20.0))
    seat_t = _u(rng, 0.02, 0.05)
    round_legs = _coin(rng)
    leg_size = _u(rng, 0.025, 0.045)
    inset = _u(rng, 0.0, 0.03)
    seat_bottom = seat_top_m - seat_t
    x_leg = width_m / 2.0 - inset - leg_size / 2.0
    y_leg = depth_m / 2.0 - inset - leg_size / 2.0
    corners = {
        "fl": (-x_leg, -y_leg),
        "fr": (x_leg, -y_leg),
        "rl": (-x_leg, y_leg),
        "rr": (x_leg, y_leg),
    }
    parts: list[trimesh.Trimesh] = []

    # Legs poke into the seat by a few mm: overlapping parts, as in CAD files.
    leg_top = seat_bottom + 0.5 * seat_t if seat == "panel" else seat_top_m - 0.005
    for name in legs:
        x, y = corners[name]
        parts.append(_leg(x, y, 0.0, leg_top, leg_size, round_legs))

    if seat == "panel":
        parts.append(_box((width_m, depth_m, seat_t), (0.0, 0.0, seat_top_m - seat_t / 2.0)))
        if _coin(rng, 0.6):
            apron_h = _u(rng, 0.04, 0.07)
            apron_t = 0.02
            z = seat_bottom - apron_h / 2.0
            parts.append(_box((2 * x_leg, apron_t, apron_h), (0.0, -y_leg, z)))
            parts.append(_box((2 * x_leg, apron_t, apron_h), (0.0, y_leg, z)))
            parts.append(_box((apron_t, 2 * y_leg, apron_h), (-x_leg, 0.0, z)))
            parts.append(_box((apron_t, 2 * y_leg, apron_h), (x_leg, 0.0, z)))
    elif seat == "frame":
        # Thin rails only: the opening is far larger than a pelvis can bridge.
        rail_w = _u(rng, 0.018, 0.03)
        rail_h = _u(rng, 0.03, 0.05)
        z = seat_top_m - rail_h / 2.0
        parts.append(_box((width_m, rail_w, rail_h), (0.0, -depth_m / 2 + rail_w / 2, z)))
        parts.append(_box((width_m, rail_w, rail_h), (0.0, depth_m / 2 - rail_w / 2, z)))
        parts.append(_box((rail_w, depth_m, rail_h), (-width_m / 2 + rail_w / 2, 0.0, z)))
        parts.append(_box((rail_w, depth_m, rail_h), (width_m / 2 - rail_w / 2, 0.0, z)))

    if stretcher_z_m is None:
        stretcher_z_m = [_u(rng, 0.10, 0.25)] if _coin(rng) or seat == "none" else []
    stretcher_size = leg_size * 0.6
    pairs = [("fl", "rl"), ("fr", "rr"), ("rl", "rr"), ("fl", "fr")]
    for z in stretcher_z_m:
        for a, b in pairs:
            if a in legs and b in legs:
                (xa, ya), (xb, yb) = corners[a], corners[b]
                parts.append(_rod((xa, ya, z), (xb, yb, z), stretcher_size, round_legs))

    if footrest:
        z_foot = _u(rng, 0.25, 0.35)
        if _coin(rng):
            # A ring through all four leg centres.
            parts.append(_ring((0.0, 0.0, z_foot), float(np.hypot(x_leg, y_leg)), _u(rng, 0.008, 0.012)))
        else:
            bar_d = _u(rng, 0.018, 0.028)
            for a, b in pairs:
                (xa, ya), (xb, yb) = corners[a], corners[b]
                parts.append(_cylinder((xa, ya, z_foot), (xb, yb, z_foot), bar_d / 2.0))

    post_size = leg_size * _u(rng, 0.7, 1.0)
    parts += _backrest_parts(
        rng,
        width_m=2.0 * x_leg + leg_size,
        y_pivot_m=y_leg + leg_size / 2.0,
        z_pivot_m=seat_top_m,
        z_bottom_m=seat_bottom - 0.02,
        rise_m=rise_m,
        tilt_rad=tilt_rad,
        post_size_m=post_size,
        round_posts=round_legs,
    )

    if arms:
        arm_z = seat_top_m + _u(rng, 0.18, 0.26)
        arm_w = _u(rng, 0.04, 0.07)
        arm_t = _u(rng, 0.02, 0.03)
        y_post = -depth_m / 2.0 + _u(rng, 0.03, 0.07)
        # The rail runs back until it meets the (tilted) back posts.
        y_rail_back = depth_m / 2.0 + (arm_z - seat_top_m) * np.tan(tilt_rad)
        y_rail_front = y_post - 0.04
        for sx in (-1.0, 1.0):
            x = sx * (width_m / 2.0 - arm_w / 2.0)
            parts.append(_leg(x, y_post, seat_bottom, arm_z, post_size, round_legs))
            parts.append(_box((arm_w, y_rail_back - y_rail_front, arm_t),
                              (x, (y_rail_back + y_rail_front) / 2.0, arm_z)))
    return parts, seat_top_m


def _upholstered(
    rng: np.random.Generator,
    *,
    seat_width_m: float,
    n_cushions: int,
    arm_width_m: float,
    seat_top_m: float,
) -> tuple[list[trimesh.Trimesh], float]:
    """Sofa / club armchair: feet, base, arm blocks, back frame, cushions.

    ``seat_width_m`` is the sitting width between the arms; the seat depth
    (front edge to back cushions) is drawn in 0.45-0.55 m.
    """
    seat_depth = _u(rng, 0.45, 0.55)
    back_frame_t = _u(rng, 0.12, 0.22)
    back_cushion_t = _u(rng, 0.10, 0.16)
    cushion_t = _u(rng, 0.10, 0.16)
    foot_h = _u(rng, 0.03, 0.10)
    rise = _u(rng, 0.32, 0.55)
    tilt_rad = np.deg2rad(_u(rng, 5.0, 20.0))
    arm_top = seat_top_m + _u(rng, 0.15, 0.25)
    depth = seat_depth + back_cushion_t + back_frame_t
    total_w = seat_width_m + 2.0 * arm_width_m
    y_front, y_back = -depth / 2.0, depth / 2.0
    y_frame_front = y_back - back_frame_t
    seat_base_z = seat_top_m - cushion_t
    back_top = seat_top_m + rise

    parts: list[trimesh.Trimesh] = []
    n_feet_x = 3 if total_w > 1.8 else 2
    round_feet = _coin(rng)
    foot_size = _u(rng, 0.04, 0.07)
    for x in np.linspace(-total_w / 2 + 0.06, total_w / 2 - 0.06, n_feet_x):
        for y in (y_front + 0.06, y_back - 0.06):
            parts.append(_leg(float(x), y, 0.0, foot_h + 0.01, foot_size, round_feet))
    parts.append(_box_from_bounds((-seat_width_m / 2, y_front, foot_h), (seat_width_m / 2, y_frame_front, seat_base_z)))
    for sx in (-1.0, 1.0):
        x_in, x_out = sx * seat_width_m / 2.0, sx * total_w / 2.0
        parts.append(_box_from_bounds((min(x_in, x_out), y_front, foot_h), (max(x_in, x_out), y_back, arm_top)))
    parts.append(_box_from_bounds((-total_w / 2, y_frame_front, foot_h), (total_w / 2, y_back, back_top)))

    gap = 0.01
    cushion_w = seat_width_m / n_cushions
    for k in range(n_cushions):
        x_c = -seat_width_m / 2.0 + cushion_w * (k + 0.5)
        parts.append(
            _box((cushion_w - gap, y_frame_front - y_front - gap, cushion_t + 0.01),
                 (x_c, (y_front + y_frame_front) / 2.0, seat_base_z + (cushion_t + 0.01) / 2.0 - 0.005))
        )
        # Back cushion resting on the seat cushion and leaning into the
        # frame; the tilt is capped so its top stays buried in the frame
        # instead of poking out of the back.
        z_lo = seat_top_m - 0.03
        cushion_len = back_top - 0.02 - z_lo
        cushion_tilt = min(tilt_rad, float(np.arcsin(0.8 * back_frame_t / cushion_len)))
        back_cushion = _box((cushion_w - gap, back_cushion_t, cushion_len),
                            (x_c, y_frame_front - back_cushion_t / 2.0, z_lo + cushion_len / 2.0))
        _tilt_backwards([back_cushion], cushion_tilt, (0.0, y_frame_front, z_lo))
        parts.append(back_cushion)
    return parts, seat_top_m


# ---------------------------------------------------------------------------
# Chair styles
# ---------------------------------------------------------------------------

Built = tuple[list[trimesh.Trimesh], float | None]


def _build_four_legged(rng: np.random.Generator) -> Built:
    return _frame_chair(rng, seat_top_m=_u(rng, 0.40, 0.52))


def _build_armchair(rng: np.random.Generator) -> Built:
    if _coin(rng):
        return _frame_chair(rng, seat_top_m=_u(rng, 0.40, 0.50), arms=True, width_m=_u(rng, 0.48, 0.60))
    return _upholstered(
        rng,
        seat_width_m=_u(rng, 0.46, 0.60),
        n_cushions=1,
        arm_width_m=_u(rng, 0.10, 0.20),
        seat_top_m=_u(rng, 0.40, 0.48),
    )


def _build_office_chair(rng: np.random.Generator) -> Built:
    seat_top = _u(rng, 0.42, 0.52)
    seat_w = _u(rng, 0.44, 0.56)
    seat_d = _u(rng, 0.42, 0.50)
    seat_t = _u(rng, 0.06, 0.10)
    seat_bottom = seat_top - seat_t
    arm_len = _u(rng, 0.28, 0.34)
    wheel_r = _u(rng, 0.022, 0.030)
    wheel_w = _u(rng, 0.018, 0.025)
    arm_end_z = 2.0 * wheel_r + _u(rng, 0.015, 0.03)
    spoke_w = _u(rng, 0.03, 0.05)
    spoke_h = _u(rng, 0.025, 0.04)
    hub_z = arm_end_z + _u(rng, 0.01, 0.03)
    phase = _u(rng, 0.0, 2.0 * np.pi / 5.0)
    parts: list[trimesh.Trimesh] = []

    hub_r = _u(rng, 0.035, 0.05)
    parts.append(_cylinder((0, 0, hub_z - spoke_h / 2 - 0.01), (0, 0, hub_z + spoke_h / 2 + 0.02), hub_r))
    for k in range(5):
        angle = phase + 2.0 * np.pi * k / 5.0
        radial = np.array([np.cos(angle), np.sin(angle), 0.0])
        end = radial * arm_len + np.array([0.0, 0.0, arm_end_z])
        parts.append(_bar((0.0, 0.0, hub_z), end, spoke_w, spoke_h))
        wheel_center = radial * (arm_len + 0.01) + np.array([0.0, 0.0, wheel_r])
        axle = np.array([-radial[1], radial[0], 0.0])
        parts.append(_cylinder(wheel_center - axle * wheel_w / 2, wheel_center + axle * wheel_w / 2, wheel_r))
        stem_top = radial * arm_len + np.array([0.0, 0.0, arm_end_z])
        parts.append(_cylinder(wheel_center, stem_top, 0.007, sections=8))

    mech_h = _u(rng, 0.04, 0.06)
    mech_bottom = seat_bottom - mech_h
    col_r = _u(rng, 0.022, 0.032)
    outer_top = mech_bottom - _u(rng, 0.05, 0.12)
    parts.append(_cylinder((0, 0, hub_z), (0, 0, outer_top), col_r))
    parts.append(_cylinder((0, 0, outer_top - 0.03), (0, 0, mech_bottom + 0.005), col_r * 0.6))
    parts.append(_box((_u(rng, 0.16, 0.22), _u(rng, 0.18, 0.25), mech_h), (0, 0, mech_bottom + mech_h / 2)))

    if _coin(rng):
        parts.append(_box((seat_w, seat_d, seat_t), (0, 0, seat_bottom + seat_t / 2)))
    else:
        # Rounded seat: a unit-diameter disc scaled to an ellipse.
        disc = trimesh.creation.cylinder(radius=0.5, height=seat_t, sections=32)
        disc.apply_transform(np.diag([seat_w, seat_d, 1.0, 1.0]))
        disc.apply_translation((0, 0, seat_bottom + seat_t / 2))
        parts.append(disc)

    # Backrest on a spine that leaves the mechanism at the back.
    rise = _u(rng, 0.35, 0.58)
    tilt_rad = np.deg2rad(_u(rng, 0.0, 20.0))
    back_w = _u(rng, 0.38, 0.50)
    back_t = _u(rng, 0.03, 0.06)
    back_gap = _u(rng, 0.06, 0.15)
    spine_w = _u(rng, 0.05, 0.07)
    spine_t = _u(rng, 0.015, 0.025)
    y_back = seat_d / 2.0 + _u(rng, 0.0, 0.04)
    y_spine = y_back + back_t + spine_t / 2.0 - 0.005
    z_c = mech_bottom + mech_h / 2.0
    height_above_pivot = (seat_top + rise - z_c) / np.cos(tilt_rad)
    z_top = z_c + height_above_pivot
    z_panel_lo = seat_top + back_gap
    back_parts = [
        _box((back_w, back_t, z_top - z_panel_lo), (0, y_back + back_t / 2, (z_top + z_panel_lo) / 2)),
        _box((spine_w, spine_t, z_panel_lo + 0.1 - (z_c - 0.015)),
             (0, y_spine, (z_panel_lo + 0.1 + z_c - 0.015) / 2)),
    ]
    _tilt_backwards(back_parts, tilt_rad, (0.0, y_spine, z_c))
    parts += back_parts
    parts.append(_bar((0.0, 0.05, z_c), (0.0, y_spine, z_c), spine_w, spine_t))

    if _coin(rng, 0.6):
        arm_z = seat_top + _u(rng, 0.18, 0.25)
        pad_w = _u(rng, 0.06, 0.08)
        pad_l = _u(rng, 0.22, 0.28)
        x_arm = seat_w / 2.0 + _u(rng, 0.01, 0.03)
        for sx in (-1.0, 1.0):
            z_bar = seat_bottom - 0.012
            parts.append(_bar((sx * 0.07, 0.0, z_bar), (sx * x_arm, 0.0, z_bar), 0.04, 0.012))
            parts.append(_box((0.025, 0.04, arm_z - z_bar), (sx * x_arm, 0.0, (arm_z + z_bar) / 2)))
            parts.append(_box((pad_w, pad_l, 0.025), (sx * x_arm, -0.02, arm_z)))
    return parts, seat_top


def _build_cantilever(rng: np.random.Generator) -> Built:
    seat_top = _u(rng, 0.42, 0.48)
    width = _u(rng, 0.42, 0.52)
    depth = _u(rng, 0.40, 0.48)
    seat_t = _u(rng, 0.015, 0.05)
    tube_r = _u(rng, 0.009, 0.013)
    bend_r = _u(rng, 0.03, 0.07)
    rise = _u(rng, 0.32, 0.55)
    tilt_rad = np.deg2rad(_u(rng, 3.0, 20.0))
    x_frame = width / 2.0 - _u(rng, 0.0, 0.03)
    z_frame = seat_top - seat_t - tube_r
    y_front = -depth / 2.0 + _u(rng, 0.02, 0.06)
    y_rear = depth / 2.0 - _u(rng, 0.01, 0.04)
    post_len = (seat_top + rise - z_frame) / np.cos(tilt_rad)
    y_top = y_rear + post_len * np.sin(tilt_rad)
    z_top = z_frame + post_len * np.cos(tilt_rad)
    sled = _coin(rng, 0.4)
    y_floor_rear = y_rear + _u(rng, -0.02, 0.06)

    parts: list[trimesh.Trimesh] = []
    for sx in (-1.0, 1.0):
        x = sx * x_frame
        if sled:
            # Closed rectangle per side (runner, front riser, seat rail,
            # rear riser) with the back post continuing upwards.
            path = [(x, y_top, z_top), (x, y_rear, z_frame), (x, y_front, z_frame),
                    (x, y_front, tube_r), (x, y_rear, tube_r)]
            parts += _tube(_fillet_polyline(np.array(path), bend_r), tube_r)
            parts += _tube(np.array([(x, y_rear, tube_r), (x, y_rear, z_frame)]), tube_r)
        else:
            # Classic S/C cantilever: floor runner, single front riser,
            # seat rail running back, then the back post.
            path = [(x, y_floor_rear, tube_r), (x, y_front, tube_r), (x, y_front, z_frame),
                    (x, y_rear, z_frame), (x, y_top, z_top)]
            parts += _tube(_fillet_polyline(np.array(path), bend_r), tube_r)
    y_cross_floor = y_rear if sled else y_floor_rear
    parts.append(_cylinder((-x_frame, y_cross_floor, tube_r), (x_frame, y_cross_floor, tube_r), tube_r, 12))
    parts.append(_cylinder((-x_frame, y_front + 0.06, z_frame), (x_frame, y_front + 0.06, z_frame), tube_r, 12))
    parts.append(_box((width, depth, seat_t), (0.0, 0.0, seat_top - seat_t / 2.0)))

    panel_h = min(_u(rng, 0.15, 0.35), post_len - seat_t - 0.05)
    panel_t = _u(rng, 0.012, 0.025)
    z_panel_hi = z_frame + post_len - _u(rng, 0.0, 0.02)
    panel = _box((2 * x_frame + 2 * tube_r, panel_t, panel_h), (0.0, y_rear, z_panel_hi - panel_h / 2.0))
    _tilt_backwards([panel], tilt_rad, (0.0, y_rear, z_frame))
    parts.append(panel)
    return parts, seat_top


def _build_sofa(rng: np.random.Generator) -> Built:
    arm_w = _u(rng, 0.10, 0.20)
    seat_w = _u(rng, 1.20, 2.20 - 2 * arm_w)
    return _upholstered(
        rng,
        seat_width_m=seat_w,
        n_cushions=int(rng.integers(2, 4)),
        arm_width_m=arm_w,
        seat_top_m=_u(rng, 0.40, 0.45),
    )


def _build_bench_with_back(rng: np.random.Generator) -> Built:
    width = _u(rng, 1.2, 2.0)
    depth = _u(rng, 0.38, 0.50)
    seat_top = _u(rng, 0.42, 0.48)
    seat_t = _u(rng, 0.025, 0.045)
    seat_bottom = seat_top - seat_t
    rise = _u(rng, 0.30, 0.55)
    tilt_rad = np.deg2rad(_u(rng, 5.0, 20.0))
    leg_w = _u(rng, 0.04, 0.07)
    overhang = _u(rng, 0.05, 0.15)
    parts: list[trimesh.Trimesh] = []

    n_slats = int(rng.integers(1, 6))
    gap = 0.01 if n_slats > 1 else 0.0
    slat_d = (depth - gap * (n_slats - 1)) / n_slats
    for k in range(n_slats):
        y = -depth / 2.0 + slat_d / 2.0 + k * (slat_d + gap)
        parts.append(_box((width, slat_d, seat_t), (0.0, y, seat_top - seat_t / 2.0)))

    n_frames = 3 if width > 1.6 else 2
    xs = np.linspace(-width / 2 + overhang, width / 2 - overhang, n_frames)
    y_front_leg = -depth / 2.0 + leg_w / 2.0 + 0.02
    y_rear_leg = depth / 2.0 - leg_w / 2.0 - 0.01
    rail_h = _u(rng, 0.05, 0.08)
    low_rail = _coin(rng)
    for x in xs:
        x = float(x)
        parts.append(_leg(x, y_front_leg, 0.0, seat_bottom + 0.005, leg_w, False))
        parts.append(_leg(x, y_rear_leg, 0.0, seat_bottom + 0.005, leg_w, False))
        parts.append(_box((leg_w * 0.8, depth - 0.02, rail_h), (x, 0.0, seat_bottom - rail_h / 2.0)))
        if low_rail:
            parts.append(_box((leg_w * 0.6, y_rear_leg - y_front_leg, 0.04), (x, 0.0, _u(rng, 0.08, 0.15))))

    length = rise / np.cos(tilt_rad)
    y_pivot = y_rear_leg + leg_w / 2.0
    back_parts = [
        _leg(float(x), y_rear_leg, seat_bottom - 0.02, seat_top + length, leg_w * 0.8, False) for x in xs
    ]
    n_back = int(rng.integers(2, 5))
    board_h = _u(rng, 0.06, 0.12)
    board_t = 0.02
    for z in np.linspace(seat_top + 0.12, seat_top + length - board_h / 2.0, n_back):
        back_parts.append(_box((width, board_t, board_h), (0.0, y_rear_leg - leg_w * 0.4 - board_t / 2.0, z)))
    _tilt_backwards(back_parts, tilt_rad, (0.0, y_pivot, seat_top))
    parts += back_parts
    return parts, seat_top


def _build_bar_chair(rng: np.random.Generator) -> Built:
    seat_top = _u(rng, 0.65, 0.80)
    if _coin(rng):
        return _frame_chair(
            rng,
            seat_top_m=seat_top,
            footrest=True,
            width_m=_u(rng, 0.40, 0.46),
            depth_m=_u(rng, 0.38, 0.45),
            rise_m=_u(rng, 0.30, 0.45),
            stretcher_z_m=[],
        )
    # Pedestal bar chair: disc base, column, footrest ring, seat, back.
    base_r = _u(rng, 0.20, 0.25)
    seat_t = _u(rng, 0.04, 0.08)
    seat_bottom = seat_top - seat_t
    col_r = _u(rng, 0.025, 0.04)
    parts = [
        _cylinder((0, 0, 0), (0, 0, _u(rng, 0.015, 0.03)), base_r, 32),
        _cylinder((0, 0, 0.01), (0, 0, seat_bottom + 0.005), col_r),
    ]
    z_foot = _u(rng, 0.25, 0.35)
    ring_r = _u(rng, 0.16, 0.20)
    parts.append(_ring((0, 0, z_foot), ring_r, _u(rng, 0.008, 0.012)))
    for k in range(3):
        a = 2 * np.pi * k / 3 + 0.3
        parts.append(_cylinder((0, 0, z_foot), (ring_r * np.cos(a), ring_r * np.sin(a), z_foot), 0.008, 8))
    if _coin(rng):
        seat_r = _u(rng, 0.20, 0.23)
        parts.append(_cylinder((0, 0, seat_bottom), (0, 0, seat_top), seat_r, 32))
        back_w, y_pivot = 1.1 * seat_r, 0.8 * seat_r
    else:
        seat_w, seat_d = _u(rng, 0.40, 0.46), _u(rng, 0.38, 0.45)
        parts.append(_box((seat_w, seat_d, seat_t), (0, 0, seat_top - seat_t / 2)))
        back_w, y_pivot = seat_w, seat_d / 2.0
    parts += _backrest_parts(
        rng,
        width_m=back_w,
        y_pivot_m=y_pivot,
        z_pivot_m=seat_top,
        z_bottom_m=seat_bottom,
        rise_m=_u(rng, 0.30, 0.45),
        tilt_rad=np.deg2rad(_u(rng, 0.0, 20.0)),
        post_size_m=_u(rng, 0.02, 0.035),
        round_posts=_coin(rng),
    )
    return parts, seat_top


# ---------------------------------------------------------------------------
# Hard negatives (chair-like, no sitting affordance)
# ---------------------------------------------------------------------------


def _build_chair_no_seat(rng: np.random.Generator) -> Built:
    seat = "frame" if _coin(rng) else "none"
    parts, seat_top = _frame_chair(rng, seat_top_m=_u(rng, 0.42, 0.50), seat=seat, width_m=_u(rng, 0.45, 0.60),
                                   depth_m=_u(rng, 0.42, 0.55))
    return parts, seat_top


def _build_chair_two_legs(rng: np.random.Generator) -> Built:
    # Both legs on the same lateral side: the centre of mass lies well
    # outside the support line, so the chair falls over sideways.
    legs = ("fl", "rl") if _coin(rng) else ("fr", "rr")
    return _frame_chair(rng, seat_top_m=_u(rng, 0.40, 0.52), legs=legs)


def _build_chair_too_high(rng: np.random.Generator) -> Built:
    seat_top = _u(rng, 1.4, 1.8)
    n_levels = int(rng.integers(1, 4))
    levels = sorted(_u(rng, 0.15, seat_top - 0.3) for _ in range(n_levels))
    return _frame_chair(rng, seat_top_m=seat_top, stretcher_z_m=levels)


def _build_chair_too_small(rng: np.random.Generator) -> Built:
    source = str(rng.choice(["four_legged", "armchair", "office_chair", "cantilever"]))
    parts, seat_top = _CHAIR_BUILDERS[source](rng)
    target_m = _u(rng, 0.04, 0.08)
    scale = target_m / seat_top
    # Uniform scale about the origin keeps the feet on z = 0.
    for part in parts:
        part.apply_scale(scale)
    return parts, target_m


# ---------------------------------------------------------------------------
# Non-chair classes
# ---------------------------------------------------------------------------


def _table_like(
    rng: np.random.Generator,
    *,
    top_z_range: tuple[float, float],
    width_range: tuple[float, float],
    depth_range: tuple[float, float],
    radius_range: tuple[float, float],
    allow_shelf: bool,
) -> list[trimesh.Trimesh]:
    top_z = _u(rng, *top_z_range)
    top_t = _u(rng, 0.02, 0.05)
    under_z = top_z - top_t
    parts: list[trimesh.Trimesh] = []
    round_legs = _coin(rng)
    leg_size = _u(rng, 0.04, 0.08)
    if _coin(rng, 0.7):
        width, depth = _u(rng, *width_range), _u(rng, *depth_range)
        parts.append(_box((width, depth, top_t), (0, 0, top_z - top_t / 2)))
        inset = _u(rng, 0.03, 0.10)
        x_leg, y_leg = width / 2 - inset, depth / 2 - inset
        for sx in (-1, 1):
            for sy in (-1, 1):
                parts.append(_leg(sx * x_leg, sy * y_leg, 0.0, under_z + 0.005, leg_size, round_legs))
        if _coin(rng, 0.6):
            apron_h = _u(rng, 0.06, 0.10)
            z = under_z - apron_h / 2
            parts.append(_box((2 * x_leg, 0.02, apron_h), (0, -y_leg, z)))
            parts.append(_box((2 * x_leg, 0.02, apron_h), (0, y_leg, z)))
            parts.append(_box((0.02, 2 * y_leg, apron_h), (-x_leg, 0, z)))
            parts.append(_box((0.02, 2 * y_leg, apron_h), (x_leg, 0, z)))
        if allow_shelf and _coin(rng):
            shelf_z = _u(rng, 0.08, 0.15)
            parts.append(_box((2 * x_leg, 2 * y_leg, 0.018), (0, 0, shelf_z)))
    else:
        radius = _u(rng, *radius_range)
        parts.append(_cylinder((0, 0, under_z), (0, 0, top_z), radius, 48))
        if _coin(rng):
            col_r = _u(rng, 0.03, 0.06)
            parts.append(_cylinder((0, 0, 0.01), (0, 0, under_z + 0.005), col_r))
            if _coin(rng):
                parts.append(_cylinder((0, 0, 0), (0, 0, 0.03), _u(rng, 0.22, 0.32), 32))
            else:
                foot_len = _u(rng, 0.25, 0.35)
                for k in range(4):
                    a = np.pi / 4 + k * np.pi / 2
                    parts.append(_bar((0, 0, 0.02), (foot_len * np.cos(a), foot_len * np.sin(a), 0.02), 0.05, 0.04))
        else:
            n_legs = int(rng.integers(3, 5))
            for k in range(n_legs):
                a = 2 * np.pi * k / n_legs
                r = 0.65 * radius
                parts.append(_leg(r * np.cos(a), r * np.sin(a), 0.0, under_z + 0.005, leg_size, round_legs))
    return parts


def _build_table(rng: np.random.Generator) -> Built:
    return _table_like(rng, top_z_range=(0.70, 0.78), width_range=(0.8, 1.8), depth_range=(0.6, 1.0),
                       radius_range=(0.4, 0.6), allow_shelf=False), None


def _build_coffee_table(rng: np.random.Generator) -> Built:
    return _table_like(rng, top_z_range=(0.35, 0.50), width_range=(0.8, 1.3), depth_range=(0.45, 0.7),
                       radius_range=(0.3, 0.5), allow_shelf=True), None


def _build_desk(rng: np.random.Generator) -> Built:
    top_z = _u(rng, 0.72, 0.76)
    top_t = _u(rng, 0.02, 0.04)
    width, depth = _u(rng, 1.0, 1.6), _u(rng, 0.55, 0.8)
    under_z = top_z - top_t
    parts = [_box((width, depth, top_t), (0, 0, top_z - top_t / 2))]
    side = 1.0 if _coin(rng) else -1.0
    block_w = _u(rng, 0.35, 0.45)
    block_x = side * (width / 2 - block_w / 2 - 0.01)
    block_d = depth - 0.05
    parts.append(_box((block_w, block_d, under_z), (block_x, 0.02, under_z / 2)))
    # Drawer fronts stand proud of the carcass by a few mm, facing -y.
    n_drawers = int(rng.integers(2, 5))
    drawer_h = (under_z - 0.05) / n_drawers
    y_face = 0.02 - block_d / 2
    for k in range(n_drawers):
        z = 0.05 + drawer_h * (k + 0.5)
        parts.append(_box((block_w - 0.02, 0.02, drawer_h - 0.01), (block_x, y_face - 0.009, z)))
        parts.append(_cylinder((block_x - 0.05, y_face - 0.03, z + drawer_h * 0.25),
                               (block_x + 0.05, y_face - 0.03, z + drawer_h * 0.25), 0.006, 8))
    other_x = -side * (width / 2 - 0.04)
    if _coin(rng):
        leg_size = _u(rng, 0.04, 0.06)
        round_legs = _coin(rng)
        for y in (-depth / 2 + 0.05, depth / 2 - 0.05):
            parts.append(_leg(other_x, y, 0.0, under_z + 0.005, leg_size, round_legs))
    else:
        parts.append(_box((0.025, depth - 0.02, under_z), (other_x, 0, under_z / 2)))
    if _coin(rng):
        # Modesty panel between the drawer block and the far side.
        x_block_inner = block_x - side * block_w / 2
        panel_h = _u(rng, 0.2, 0.4)
        parts.append(_box((abs(x_block_inner - other_x), 0.015, panel_h),
                          ((x_block_inner + other_x) / 2, depth / 2 - 0.04, under_z - panel_h / 2 + 0.005)))
    return parts, None


def _build_bed(rng: np.random.Generator) -> Built:
    width, length = _u(rng, 0.9, 1.8), _u(rng, 1.9, 2.1)
    mattress_top = _u(rng, 0.40, 0.60)
    mattress_t = _u(rng, 0.15, 0.28)
    frame_top = mattress_top - mattress_t
    leg_h = _u(rng, 0.04, min(0.20, frame_top - 0.08))
    head_top = _u(rng, 0.85, 1.10)
    head_t = _u(rng, 0.04, 0.10)
    # Length runs along y with the headboard at +y.
    parts: list[trimesh.Trimesh] = []
    round_legs = _coin(rng)
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(_leg(sx * (width / 2 - 0.05), sy * (length / 2 - 0.05), 0.0, leg_h + 0.01, 0.06, round_legs))
    parts.append(_box((width, length, frame_top - leg_h), (0, 0, (frame_top + leg_h) / 2)))
    parts.append(_box((width - 0.04, length - 0.04, mattress_t + 0.01), (0, 0, mattress_top - (mattress_t + 0.01) / 2)))
    parts.append(_box((width + 0.04, head_t, head_top), (0, length / 2 + head_t / 2 - 0.01, head_top / 2)))
    if _coin(rng):
        foot_top = mattress_top + _u(rng, -0.05, 0.15)
        parts.append(_box((width + 0.04, head_t * 0.8, foot_top), (0, -length / 2 - head_t * 0.4 + 0.01, foot_top / 2)))
    n_pillows = 2 if width > 1.3 else 1
    pillow_w = (width - 0.1) / n_pillows - 0.03
    for k in range(n_pillows):
        x = -width / 2 + 0.05 + (k + 0.5) * (width - 0.1) / n_pillows
        parts.append(_box((pillow_w, _u(rng, 0.3, 0.45), _u(rng, 0.08, 0.13)),
                          (x, length / 2 - 0.3, mattress_top + 0.04)))
    if _coin(rng):
        parts.append(_box((width - 0.02, length * _u(rng, 0.4, 0.6), 0.03),
                          (0, -length * 0.2, mattress_top + 0.01)))
    return parts, None


def _build_bathtub(rng: np.random.Generator) -> Built:
    length, width = _u(rng, 1.5, 1.8), _u(rng, 0.70, 0.85)
    tub_h = _u(rng, 0.48, 0.58)
    wall_t = _u(rng, 0.05, 0.08)
    floor_t = _u(rng, 0.04, 0.06)
    parts: list[trimesh.Trimesh] = []
    z0 = 0.0
    if _coin(rng, 0.35):
        # Claw-foot tub standing on four small feet.
        foot_r = _u(rng, 0.035, 0.05)
        z0 = 2 * foot_r - 0.01
        for sx in (-1, 1):
            for sy in (-1, 1):
                parts.append(_sphere((sx * (length / 2 - 0.2), sy * (width / 2 - 0.15), foot_r), foot_r))
    z1 = z0 + tub_h
    inner_w = width - 2 * wall_t
    parts.append(_box((length, wall_t, tub_h), (0, -(width - wall_t) / 2, (z0 + z1) / 2)))
    parts.append(_box((length, wall_t, tub_h), (0, (width - wall_t) / 2, (z0 + z1) / 2)))
    parts.append(_box((wall_t, inner_w, tub_h), (-(length - wall_t) / 2, 0, (z0 + z1) / 2)))
    parts.append(_box((wall_t, inner_w, tub_h), ((length - wall_t) / 2, 0, (z0 + z1) / 2)))
    parts.append(_box((length - 2 * wall_t + 0.01, inner_w + 0.01, floor_t), (0, 0, z0 + floor_t / 2)))
    if _coin(rng):
        lip = 0.02
        parts.append(_box((length + 2 * lip, lip * 2, 0.02), (0, -(width / 2), z1 - 0.01)))
        parts.append(_box((length + 2 * lip, lip * 2, 0.02), (0, width / 2, z1 - 0.01)))
    # A tap at one end: real tubs carry fittings that break the box symmetry.
    parts.append(_cylinder((length / 2 - wall_t / 2, 0, z1 - 0.01), (length / 2 - wall_t / 2, 0, z1 + 0.12), 0.012))
    parts.append(_cylinder((length / 2 - wall_t / 2, 0, z1 + 0.11), (length / 2 - wall_t - 0.1, 0, z1 + 0.11), 0.01))
    return parts, None


def _build_cup(rng: np.random.Generator) -> Built:
    height = _u(rng, 0.08, 0.12)
    r_out = _u(rng, 0.035, 0.045)
    wall_t = _u(rng, 0.003, 0.005)
    bottom_t = _u(rng, 0.005, 0.008)
    r_in = r_out - wall_t
    wall = trimesh.creation.annulus(r_min=r_in, r_max=r_out, height=height, sections=32)
    wall.apply_translation((0, 0, height / 2))
    parts = [wall, _cylinder((0, 0, 0), (0, 0, bottom_t), r_in + wall_t / 2, 32)]
    handle_r = _u(rng, 0.02, 0.028)
    handle_tube = _u(rng, 0.004, 0.006)
    zc = height * _u(rng, 0.45, 0.6)
    angles = np.linspace(-np.pi / 2, np.pi / 2, 9)
    # Semicircle in the x-z plane whose ends sink slightly into the wall.
    pts = np.stack([r_out - 0.004 + handle_r * np.cos(angles), np.zeros_like(angles),
                    zc + handle_r * np.sin(angles)], axis=1)
    parts += _tube(pts, handle_tube)
    return parts, None


def _build_bowl(rng: np.random.Generator) -> Built:
    radius = _u(rng, 0.06, 0.12)
    height = _u(rng, 0.05, 0.10)
    wall_t = _u(rng, 0.003, 0.006)
    foot_r = radius * _u(rng, 0.35, 0.5)
    foot_h = _u(rng, 0.005, 0.01)
    s = np.linspace(0.0, 1.0, 10)
    outer = np.stack([foot_r + (radius - foot_r) * np.sin(s * np.pi / 2),
                      foot_h + (height - foot_h) * (1 - np.cos(s * np.pi / 2))], axis=1)
    inner_base = foot_h + wall_t
    inner = np.stack([(radius - wall_t) * np.sin(s * np.pi / 2),
                      inner_base + (height - inner_base) * (1 - np.cos(s * np.pi / 2))], axis=1)[::-1]
    # Counter-clockwise (r, z) loop: floor, foot, outer wall, rim, inner wall.
    profile = np.vstack([[[0.0, 0.0], [foot_r, 0.0]], outer, inner, [[0.0, 0.0]]])
    return [_revolve(profile)], None


def _build_bottle(rng: np.random.Generator) -> Built:
    height = _u(rng, 0.20, 0.33)
    radius = _u(rng, 0.03, 0.045)
    body_h = height * _u(rng, 0.55, 0.65)
    shoulder_h = height * _u(rng, 0.10, 0.15)
    neck_r = _u(rng, 0.010, 0.015)
    cap_h = _u(rng, 0.015, 0.025)
    neck_top = height - cap_h + 0.005
    s = np.linspace(0.0, 1.0, 8)[1:]
    shoulder = np.stack([neck_r + (radius - neck_r) * np.cos(s * np.pi / 2),
                         body_h + shoulder_h * s], axis=1)
    profile = np.vstack([[[0.0, 0.0], [radius, 0.0], [radius, body_h]], shoulder,
                         [[neck_r, neck_top], [0.0, neck_top], [0.0, 0.0]]])
    parts = [_revolve(profile), _cylinder((0, 0, height - cap_h), (0, 0, height), neck_r + 0.002)]
    return parts, None


def _build_bookcase(rng: np.random.Generator) -> Built:
    height, width, depth = _u(rng, 1.2, 2.0), _u(rng, 0.6, 1.2), _u(rng, 0.25, 0.40)
    panel_t = _u(rng, 0.016, 0.025)
    plinth_h = _u(rng, 0.0, 0.08)
    parts = [
        _box((panel_t, depth, height), (-(width - panel_t) / 2, 0, height / 2)),
        _box((panel_t, depth, height), ((width - panel_t) / 2, 0, height / 2)),
        _box((width, depth, panel_t), (0, 0, height - panel_t / 2)),
        _box((width - 2 * panel_t, depth, panel_t), (0, 0, plinth_h + panel_t / 2)),
        _box((width - 0.01, 0.006, height - 0.01), (0, depth / 2 - 0.003, height / 2)),
    ]
    if plinth_h > 0.01:
        parts.append(_box((width - 2 * panel_t, 0.02, plinth_h), (0, -depth / 2 + 0.03, plinth_h / 2)))
    inner_w = width - 2 * panel_t
    spacing = _u(rng, 0.25, 0.40)
    n_shelves = max(1, int((height - plinth_h - panel_t) / spacing) - 1)
    shelf_zs = np.linspace(plinth_h + panel_t, height - panel_t, n_shelves + 2)[1:-1]
    for z in shelf_zs:
        parts.append(_box((inner_w, depth - 0.01, panel_t), (0, -0.005, float(z))))
    if _coin(rng, 0.6):
        # Books: boxes standing on some shelves.
        levels = np.concatenate([[plinth_h + panel_t], shelf_zs + panel_t / 2])
        tops = np.concatenate([shelf_zs - panel_t / 2, [height - panel_t]])
        for z_lo, z_hi in zip(levels, tops):
            if not _coin(rng, 0.6):
                continue
            x = -inner_w / 2 + 0.01
            while True:
                book_w = _u(rng, 0.015, 0.05)
                if x + book_w > inner_w / 2 - 0.01 or _coin(rng, 0.04):
                    break
                book_h = min(_u(rng, 0.15, 0.30), z_hi - z_lo - 0.01)
                book_d = _u(rng, 0.14, depth - 0.04)
                parts.append(_box((book_w, book_d, book_h), (x + book_w / 2, -depth / 2 + book_d / 2 + 0.02,
                                                              z_lo + book_h / 2)))
                x += book_w + 0.001
    return parts, None


def _build_cabinet(rng: np.random.Generator) -> Built:
    height, width, depth = _u(rng, 0.8, 1.9), _u(rng, 0.5, 1.0), _u(rng, 0.4, 0.6)
    plinth_h = _u(rng, 0.03, 0.1)
    door_t = 0.018
    parts = [
        _box((width - 0.04, depth - 0.06, plinth_h), (0, 0.02, plinth_h / 2)),
        _box((width, depth, height - plinth_h), (0, 0, (height + plinth_h) / 2)),
    ]
    n_doors = 1 if width < 0.6 else 2
    door_w = (width - 0.006 * (n_doors + 1)) / n_doors
    z_door_lo = plinth_h + 0.003
    z_door_hi = height - 0.003
    if _coin(rng, 0.4) and height > 1.0:
        drawer_h = _u(rng, 0.15, 0.22)
        parts.append(_box((width - 0.006, door_t, drawer_h - 0.006),
                          (0, -depth / 2 - door_t / 2 + 0.001, height - drawer_h / 2)))
        parts.append(_cylinder((-0.06, -depth / 2 - door_t - 0.02, height - drawer_h / 2),
                               (0.06, -depth / 2 - door_t - 0.02, height - drawer_h / 2), 0.006, 8))
        z_door_hi = height - drawer_h - 0.003
    for k in range(n_doors):
        x = -width / 2 + 0.006 + door_w / 2 + k * (door_w + 0.006)
        parts.append(_box((door_w, door_t, z_door_hi - z_door_lo),
                          (x, -depth / 2 - door_t / 2 + 0.001, (z_door_lo + z_door_hi) / 2)))
        # Handle near the inner edge of each door.
        x_handle = x + (door_w / 2 - 0.04) * (1 if k == 0 and n_doors == 2 else -1)
        z_handle = min(z_door_hi - 0.1, plinth_h + 0.9)
        parts.append(_box((0.012, 0.02, 0.12), (x_handle, -depth / 2 - door_t - 0.009, z_handle)))
    return parts, None


def _build_tv_stand(rng: np.random.Generator) -> Built:
    height, width, depth = _u(rng, 0.40, 0.60), _u(rng, 1.2, 1.8), _u(rng, 0.35, 0.45)
    panel_t = _u(rng, 0.016, 0.025)
    foot_h = _u(rng, 0.03, 0.10)
    parts: list[trimesh.Trimesh] = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(_leg(sx * (width / 2 - 0.05), sy * (depth / 2 - 0.05), 0.0, foot_h + 0.005, 0.04, True))
    parts.append(_box((width, depth, panel_t), (0, 0, height - panel_t / 2)))
    parts.append(_box((width, depth, panel_t), (0, 0, foot_h + panel_t / 2)))
    inner_h = height - foot_h - 2 * panel_t
    z_mid = foot_h + panel_t + inner_h / 2
    parts.append(_box((panel_t, depth, inner_h + 0.002), (-(width - panel_t) / 2, 0, z_mid)))
    parts.append(_box((panel_t, depth, inner_h + 0.002), ((width - panel_t) / 2, 0, z_mid)))
    parts.append(_box((width - 2 * panel_t, 0.006, inner_h), (0, depth / 2 - 0.003, z_mid)))
    n_bays = int(rng.integers(2, 5))
    bay_w = (width - 2 * panel_t) / n_bays
    for k in range(1, n_bays):
        x = -width / 2 + panel_t + k * bay_w
        parts.append(_box((panel_t, depth - 0.01, inner_h), (x, 0.005, z_mid)))
    for k in range(n_bays):
        if _coin(rng, 0.35):
            x = -width / 2 + panel_t + (k + 0.5) * bay_w
            parts.append(_box((bay_w - 0.006, 0.018, inner_h - 0.006), (x, -depth / 2 - 0.008, z_mid)))
    return parts, None


def _build_floor_lamp(rng: np.random.Generator) -> Built:
    base_r, base_t = _u(rng, 0.12, 0.18), _u(rng, 0.02, 0.04)
    pole_r = _u(rng, 0.008, 0.015)
    shade_h = _u(rng, 0.20, 0.30)
    shade_bot_r, shade_top_r = _u(rng, 0.15, 0.25), _u(rng, 0.09, 0.15)
    shade_top = _u(rng, 1.5, 1.9)
    shade_bot = shade_top - shade_h
    shell_t = 0.003
    parts = [
        _cylinder((0, 0, 0), (0, 0, base_t), base_r, 32),
        _cylinder((0, 0, base_t - 0.005), (0, 0, shade_bot + 0.6 * shade_h), pole_r),
        _sphere((0, 0, shade_bot + 0.55 * shade_h), 0.03),
    ]
    # Open conical shade: a thin shell, so the profile is a narrow loop.
    profile = np.array([[shade_bot_r - shell_t, shade_bot], [shade_bot_r, shade_bot],
                        [shade_top_r, shade_top], [shade_top_r - shell_t, shade_top],
                        [shade_bot_r - shell_t, shade_bot]])
    parts.append(_revolve(profile, sections=32))
    z_spoke = shade_top - 0.01
    for k in range(3):
        a = 2 * np.pi * k / 3
        end = (shade_top_r * np.cos(a), shade_top_r * np.sin(a), z_spoke)
        parts.append(_cylinder((0, 0, shade_bot + 0.6 * shade_h - 0.01), end, 0.003, 6))
    return parts, None


def _build_monitor(rng: np.random.Generator) -> Built:
    screen_w, screen_h = _u(rng, 0.50, 0.72), _u(rng, 0.30, 0.42)
    screen_t = _u(rng, 0.012, 0.03)
    screen_lo = _u(rng, 0.06, 0.14)
    tilt_rad = np.deg2rad(_u(rng, 0.0, 12.0))
    neck_w, neck_t = _u(rng, 0.04, 0.07), _u(rng, 0.02, 0.03)
    parts: list[trimesh.Trimesh] = []
    if _coin(rng):
        parts.append(_box((_u(rng, 0.20, 0.26), _u(rng, 0.15, 0.20), _u(rng, 0.01, 0.02)), (0, 0.02, 0.0075)))
    else:
        parts.append(_cylinder((0, 0.02, 0), (0, 0.02, 0.012), _u(rng, 0.09, 0.12), 32))
    y_screen_back = 0.0
    z_screen_mid = screen_lo + screen_h / 2
    parts.append(_box((neck_w, neck_t, z_screen_mid), (0, y_screen_back + 0.02, z_screen_mid / 2 + 0.005)))
    screen = [
        _box((screen_w, screen_t, screen_h), (0, y_screen_back - screen_t / 2, z_screen_mid)),
        _box((screen_w * 0.5, 0.03, screen_h * 0.5), (0, y_screen_back + 0.01, z_screen_mid)),
    ]
    _tilt_backwards(screen, tilt_rad, (0, y_screen_back, z_screen_mid))
    parts += screen
    return parts, None


def _build_box(rng: np.random.Generator) -> Built:
    sx, sy, sz = _u(rng, 0.2, 0.6), _u(rng, 0.15, 0.5), _u(rng, 0.15, 0.5)
    wall_t = _u(rng, 0.003, 0.006)
    parts = [
        _box((sx, sy, wall_t), (0, 0, wall_t / 2)),
        _box((sx, wall_t, sz), (0, -(sy - wall_t) / 2, sz / 2)),
        _box((sx, wall_t, sz), (0, (sy - wall_t) / 2, sz / 2)),
        _box((wall_t, sy, sz), (-(sx - wall_t) / 2, 0, sz / 2)),
        _box((wall_t, sy, sz), ((sx - wall_t) / 2, 0, sz / 2)),
    ]
    if _coin(rng):
        # Closed: lid flaps plus a tape strip along the seam.
        parts.append(_box((sx, sy, wall_t), (0, 0, sz - wall_t / 2)))
        parts.append(_box((0.05, sy + 0.002, 0.001), (0, 0, sz + 0.0005)))
    else:
        # Open: the four flaps fold outwards about the top edges.
        for axis, sign in (("y", -1), ("y", 1), ("x", -1), ("x", 1)):
            if not _coin(rng, 0.8):
                continue
            open_rad = np.deg2rad(_u(rng, 20.0, 120.0))
            if axis == "y":
                flap_len = sy / 2
                flap = _box((sx, wall_t, flap_len), (0, sign * (sy - wall_t) / 2, sz + flap_len / 2))
                hinge = (0, sign * sy / 2, sz)
                # R_x(-a) leans +z towards +y, so the -y flap needs +a.
                rot = trimesh.transformations.rotation_matrix(-sign * open_rad, [1, 0, 0], hinge)
            else:
                flap_len = sx / 2
                flap = _box((wall_t, sy, flap_len), (sign * (sx - wall_t) / 2, 0, sz + flap_len / 2))
                hinge = (sign * sx / 2, 0, sz)
                rot = trimesh.transformations.rotation_matrix(sign * open_rad, [0, 1, 0], hinge)
            flap.apply_transform(rot)
            parts.append(flap)
    return parts, None


def _build_stool(rng: np.random.Generator) -> Built:
    seat_top = _u(rng, 0.45, 0.75)
    seat_t = _u(rng, 0.03, 0.05)
    round_legs = _coin(rng)
    leg_size = _u(rng, 0.025, 0.045)
    splay = _u(rng, 0.0, 0.06)
    parts: list[trimesh.Trimesh] = []
    if _coin(rng):
        radius = _u(rng, 0.15, 0.20)
        parts.append(_cylinder((0, 0, seat_top - seat_t), (0, 0, seat_top), radius, 32))
        leg_r = 0.7 * radius
    else:
        side = _u(rng, 0.30, 0.40)
        parts.append(_box((side, side, seat_t), (0, 0, seat_top - seat_t / 2)))
        leg_r = 0.6 * side
    n_legs = int(rng.integers(3, 5))
    phase = np.pi / 4 if n_legs == 4 else 0.0
    for k in range(n_legs):
        a = phase + 2 * np.pi * k / n_legs
        d = np.array([np.cos(a), np.sin(a), 0.0])
        top = d * leg_r + np.array([0, 0, seat_top - seat_t + 0.005])
        foot = d * (leg_r + splay) + np.array([0, 0, 0.0])
        parts.append(_rod(top, foot, leg_size, round_legs))
    if seat_top > 0.6 or _coin(rng, 0.3):
        # Footrest/stretcher ring at a fraction of the leg height.
        frac = _u(rng, 0.3, 0.45)
        ring_r = leg_r + splay * (1 - frac)
        parts.append(_ring((0, 0, frac * (seat_top - seat_t)), ring_r, _u(rng, 0.007, 0.012)))
    return parts, seat_top


def _build_backless_bench(rng: np.random.Generator) -> Built:
    width, depth = _u(rng, 1.0, 1.8), _u(rng, 0.30, 0.45)
    seat_top = _u(rng, 0.42, 0.48)
    seat_t = _u(rng, 0.03, 0.06)
    parts: list[trimesh.Trimesh] = []
    n_slats = int(rng.integers(1, 5))
    gap = 0.012 if n_slats > 1 else 0.0
    slat_d = (depth - gap * (n_slats - 1)) / n_slats
    for k in range(n_slats):
        y = -depth / 2 + slat_d / 2 + k * (slat_d + gap)
        parts.append(_box((width, slat_d, seat_t), (0, y, seat_top - seat_t / 2)))
    overhang = _u(rng, 0.04, 0.15)
    x_end = width / 2 - overhang
    if _coin(rng):
        for sx in (-1, 1):
            parts.append(_box((_u(rng, 0.03, 0.06), depth - 0.04, seat_top - seat_t + 0.005),
                              (sx * x_end, 0, (seat_top - seat_t + 0.005) / 2)))
    else:
        leg_size = _u(rng, 0.04, 0.06)
        round_legs = _coin(rng)
        for sx in (-1, 1):
            for sy in (-1, 1):
                parts.append(_leg(sx * x_end, sy * (depth / 2 - 0.04), 0.0, seat_top - seat_t + 0.005,
                                  leg_size, round_legs))
        z_stretcher = _u(rng, 0.1, 0.2)
        for sy in (-1, 1):
            parts.append(_box((2 * x_end, 0.03, 0.04), (0, sy * (depth / 2 - 0.04), z_stretcher)))
    return parts, seat_top


_CHAIR_BUILDERS: dict[str, Callable[[np.random.Generator], Built]] = {
    "four_legged": _build_four_legged,
    "armchair": _build_armchair,
    "office_chair": _build_office_chair,
    "cantilever": _build_cantilever,
    "sofa": _build_sofa,
    "bench_with_back": _build_bench_with_back,
    "bar_chair": _build_bar_chair,
}

_BUILDERS: dict[str, Callable[[np.random.Generator], Built]] = {
    **_CHAIR_BUILDERS,
    "table": _build_table,
    "desk": _build_desk,
    "coffee_table": _build_coffee_table,
    "bed": _build_bed,
    "bathtub": _build_bathtub,
    "cup": _build_cup,
    "bowl": _build_bowl,
    "bottle": _build_bottle,
    "bookcase": _build_bookcase,
    "cabinet": _build_cabinet,
    "tv_stand": _build_tv_stand,
    "floor_lamp": _build_floor_lamp,
    "monitor": _build_monitor,
    "box": _build_box,
    "stool": _build_stool,
    "backless_bench": _build_backless_bench,
    "chair_no_seat": _build_chair_no_seat,
    "chair_two_legs": _build_chair_two_legs,
    "chair_too_high": _build_chair_too_high,
    "chair_too_small": _build_chair_too_small,
}

assert set(_BUILDERS) == set(CHAIR_STYLES) | set(NON_CHAIR_CLASSES) == set(_KIND_META)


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
    tol = 1e-6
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
    tol = 1e-6

    # 1. Face groups; which may go.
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

    # 2. Gaps: shrink and shift some parts (vertices only; topology unchanged).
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

    # 3. Pieces (one per face group), subdivided, tiled and cracked, as flat arrays:
    #    vertices v, faces f, and for each face its piece; no vertex is shared by two pieces.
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

    # 4. Duplicated shells: every piece of some parts, once more (at least one part, and at
    #    least one copy exactly in place, when the level duplicates at all).
    v_parts, f_parts, p_parts = [v], [f], [piece]
    duplicate = rng.random(len(parts)) < params.duplicate_p
    in_place = rng.random(len(parts)) < params.duplicate_zero_p
    if params.duplicate_p > 0 and not duplicate.any():
        duplicate[rng.integers(len(parts))] = True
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

    # 5. Additions; loose parts sit at random surface points, stuck in or sticking out.
    anchors = v[rng.integers(len(v), size=params.loose_n)]
    for av, af in _soup_additions(quads, unders, anchors, params, rng, scale, env_lo, env_hi):
        f_parts.append(af + sum(len(x) for x in v_parts))
        v_parts.append(av)
        p_parts.append(np.full(len(af), n_pieces))
        n_pieces += 1
    v = np.vstack(v_parts)
    f = np.vstack(f_parts)
    piece = np.concatenate(p_parts)

    # Exporters write pieces in no meaningful order: shuffle them, vertices with them.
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


# ---------------------------------------------------------------------------
# Public API
# ---------------------------------------------------------------------------


def make_parts(kind: str, rng: np.random.Generator) -> tuple[list[trimesh.Trimesh], float | None]:
    """The primitive parts of one object, before :func:`make_object` merges them.

    Returns the parts (boxes, cylinders, ... in the canonical frame, not yet
    moved onto the floor) and the seat height as built (None without a
    seat).  ``make_object(kind, rng)`` is these parts concatenated and
    aligned; the same ``rng`` state gives the same parts.
    """
    if kind not in _BUILDERS:
        raise ValueError(f"unknown kind {kind!r}; expected one of {sorted(_BUILDERS)}")
    return _BUILDERS[kind](rng)


def make_object(
    kind: str,
    rng: np.random.Generator,
    soup: str | Soup | None = "none",
    soup_rng: np.random.Generator | None = None,
) -> tuple[trimesh.Trimesh, dict]:
    """Build one object of a chair style or non-chair class.

    Parameters
    ----------
    kind : str
        One of :data:`CHAIR_STYLES` or :data:`NON_CHAIR_CLASSES`.
    rng : numpy.random.Generator
        Source of all randomness (proportions, part variants).
    soup : str or Soup
        ``"none"`` (default: the clean object, exactly as before), or a
        level of :data:`SOUP_LEVELS` (``"mild"``, ``"heavy"``) or a
        :class:`Soup`: the same object written as a triangle soup by
        :func:`soupify` (same label, bounding box within 2 mm, the seat
        surface where it was).
    soup_rng : numpy.random.Generator, optional
        Randomness of the soup; default ``rng`` (drawn after the shape, so
        the soup object is the clean object of the same ``rng`` state,
        rewritten).

    Returns
    -------
    mesh : trimesh.Trimesh
        Multi-part triangle mesh in the canonical frame: metres, ``+z`` up,
        normal use pose, lowest vertex on ``z = 0``, bounding box centred in
        ``x``-``y``; seats face ``-y``.  Parts overlap and are not unioned.
    info : dict
        ``label`` ('chair' | 'non_chair'), ``seat_kind`` ('back' |
        'backless' | 'none'), ``category``, ``style`` (= ``kind``), ``toy``
        (always False), ``height_m`` (bounding-box height along ``+z``,
        metres), ``seat_height_m`` (top of the nominal seat surface above
        the floor in metres, or None when the object has no seat),
        ``n_faces`` and ``soup`` (the level's name, or ``"custom"`` for a
        :class:`Soup`).
    """
    params = _soup_params(soup)
    parts, seat_top_m = make_parts(kind, rng)
    if params is not None:
        parts = [soupify(parts, rng if soup_rng is None else soup_rng, params)]
    mesh, z_shift_m = _assemble(parts)
    _check_valid(mesh, kind)
    label, seat_kind, category = _KIND_META[kind]
    info = {
        "label": label,
        "seat_kind": seat_kind,
        "category": category,
        "style": kind,
        "toy": False,
        "height_m": float(mesh.extents[2]),
        "seat_height_m": None if seat_top_m is None else float(seat_top_m + z_shift_m),
        "n_faces": int(len(mesh.faces)),
        "soup": "none" if params is None else soup if isinstance(soup, str) else "custom",
    }
    return mesh, info


def _check_valid(mesh: trimesh.Trimesh, kind: str) -> None:
    if not np.all(np.isfinite(mesh.vertices)):
        raise RuntimeError(f"{kind}: non-finite vertices")
    if len(mesh.faces) < 12:
        raise RuntimeError(f"{kind}: only {len(mesh.faces)} faces")
    if np.any(mesh.extents <= 0.0):
        raise RuntimeError(f"{kind}: degenerate extents {mesh.extents}")


def _dataset_kinds(n: int, chair_fraction: float, rng: np.random.Generator) -> list[str]:
    """Balanced, shuffled list of kinds: round-robin within each label."""
    n_chairs = int(np.floor(n * chair_fraction + 0.5))
    n_chairs = min(max(n_chairs, 0), n)
    # A random starting offset so that small datasets do not always miss the
    # same trailing classes.
    chair_offset = int(rng.integers(len(CHAIR_STYLES)))
    other_offset = int(rng.integers(len(NON_CHAIR_CLASSES)))
    kinds = [CHAIR_STYLES[(chair_offset + i) % len(CHAIR_STYLES)] for i in range(n_chairs)]
    kinds += [NON_CHAIR_CLASSES[(other_offset + j) % len(NON_CHAIR_CLASSES)] for j in range(n - n_chairs)]
    order = rng.permutation(n)
    return [kinds[k] for k in order]


def _export_bytes(mesh: trimesh.Trimesh, file_type: str) -> bytes:
    # trimesh's glTF exporter writes node-free raw coordinates (no Y-up
    # conversion), so the round trip through trimesh.load is the identity;
    # tests/test_synthetic.py guards that assumption.
    data = mesh.export(file_type=file_type)
    if isinstance(data, str):
        data = data.encode("utf-8")
    return bytes(data)


def _fmt(x: float) -> str:
    return f"{x:.9f}"


def generate_dataset(
    out_dir: str | Path,
    n: int,
    seed: int,
    chair_fraction: float = 0.35,
    formats: Sequence[str] = ("obj", "ply", "stl", "glb", "off"),
    soup: str = "none",
    soup_fraction: float = 1.0,
) -> list[dict]:
    """Write a labelled, randomly rotated synthetic furniture dataset.

    Parameters
    ----------
    out_dir : str or Path
        Output directory; meshes go to ``out_dir/meshes/<id>.<ext>`` and the
        labels to ``out_dir/labels.csv``.
    n : int
        Number of objects.
    seed : int
        Non-negative dataset seed.  Same seed -> byte-identical files.
        Object ``i`` uses the object seed ``seed * 100003 + i``:
        ``numpy.random.SeedSequence(object_seed).spawn(2)`` gives the shape
        stream (passed to :func:`make_object` via ``default_rng``) and the
        pose stream (``Rotation.random(random_state=default_rng(...))``).
        The shuffled order of kinds comes from ``default_rng(seed)``.
    chair_fraction : float
        Fraction of chairs (rounded to the nearest count); chairs cycle over
        :data:`CHAIR_STYLES`, the rest over :data:`NON_CHAIR_CLASSES`.
    formats : sequence of str
        File formats assigned round-robin by object index (subset of
        :data:`SUPPORTED_FORMATS`).
    soup : str
        ``"none"`` (default): every object clean, and the files are exactly
        those of earlier versions.  ``"mild"`` or ``"heavy"``: objects are
        written as triangle soup (:func:`soupify`) at that level, and
        ``labels.csv`` gets a last column :data:`SOUP_COLUMN` with each
        object's level (``none`` for the clean ones).  A soup object is the
        clean object of the same seed rewritten: its soup randomness is a
        third stream, ``SeedSequence(object_seed).spawn(3)[2]``, so shapes
        and rotations stay those of the clean set.
    soup_fraction : float
        With a soup level, the fraction of objects written as soup (default
        all), rounded per label (chairs and non-chairs alike); which ones is
        drawn from ``default_rng([seed, 5017])``.

    Returns
    -------
    list of dict
        One dict per object with the :data:`CSV_COLUMNS` keys (and
        :data:`SOUP_COLUMN` with a soup level).  ``up_x``,
        ``up_y``, ``up_z`` are the world up direction in file coordinates,
        ``u = R_file_from_canonical @ [0, 0, 1]`` with ``v_file =
        R_file_from_canonical @ v_canonical``; ``height_m`` is the object's
        extent along ``u`` in metres.  Floats are rounded to the 9 decimals
        written to the CSV.
    """
    if n < 0:
        raise ValueError("n must be non-negative")
    if seed < 0:
        raise ValueError("seed must be non-negative")
    if not 0.0 <= chair_fraction <= 1.0:
        raise ValueError("chair_fraction must be in [0, 1]")
    if not isinstance(soup, str) or soup not in SOUP_LEVELS:
        raise ValueError(f"soup must be one of {SOUP_LEVEL_NAMES}, got {soup!r}")
    if not 0.0 <= soup_fraction <= 1.0:
        raise ValueError("soup_fraction must be in [0, 1]")
    formats = tuple(str(f).lower().lstrip(".") for f in formats)
    if not formats or any(f not in SUPPORTED_FORMATS for f in formats):
        raise ValueError(f"formats must be a non-empty subset of {SUPPORTED_FORMATS}, got {formats}")

    out_dir = Path(out_dir)
    mesh_dir = out_dir / "meshes"
    mesh_dir.mkdir(parents=True, exist_ok=True)
    kinds = _dataset_kinds(n, chair_fraction, np.random.default_rng(seed))
    id_digits = max(4, len(str(max(n - 1, 0))))
    with_soup = soup != "none"
    soup_of = ["none"] * n
    if with_soup:
        # Its own stream: the kinds, shapes and poses stay those of the clean set.
        pick_rng = np.random.default_rng([seed, 5017])
        for label in ("chair", "non_chair"):
            members = [i for i, kind in enumerate(kinds) if _KIND_META[kind][0] == label]
            n_soup = int(np.floor(len(members) * soup_fraction + 0.5))
            for k in pick_rng.permutation(len(members))[:n_soup]:
                soup_of[members[k]] = soup
    columns = CSV_COLUMNS + ((SOUP_COLUMN,) if with_soup else ())

    rows: list[dict] = []
    for index, kind in enumerate(kinds):
        object_seed = seed * 100003 + index
        # Independent streams for shape and pose, so changing one builder's
        # random draws never changes the rotation of the object.
        # (spawn(3) begins with the same two children as spawn(2).)
        shape_ss, pose_ss, soup_ss = np.random.SeedSequence(object_seed).spawn(3)
        mesh, info = make_object(kind, np.random.default_rng(shape_ss), soup=soup_of[index],
                                 soup_rng=np.random.default_rng(soup_ss))
        R_file_from_canonical = Rotation.random(random_state=np.random.default_rng(pose_ss)).as_matrix()
        vertices_file = mesh.vertices @ R_file_from_canonical.T
        mesh_file = trimesh.Trimesh(vertices=vertices_file, faces=mesh.faces, process=False)
        up_file = R_file_from_canonical @ np.array([0.0, 0.0, 1.0])

        ext = formats[index % len(formats)]
        rel_path = f"meshes/s_{index:0{id_digits}d}_{kind}.{ext}"
        (out_dir / rel_path).write_bytes(_export_bytes(mesh_file, ext))

        rows.append(
            {
                "file": rel_path,
                "label": info["label"],
                "seat_kind": info["seat_kind"],
                "category": info["category"],
                "style": info["style"],
                "toy": False,
                "up_x": float(_fmt(up_file[0])),
                "up_y": float(_fmt(up_file[1])),
                "up_z": float(_fmt(up_file[2])),
                "height_m": float(_fmt(info["height_m"])),
                "n_faces": info["n_faces"],
                "seed": object_seed,
            }
        )
        if with_soup:
            rows[-1][SOUP_COLUMN] = soup_of[index]

    with open(out_dir / "labels.csv", "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(columns)
        for row in rows:
            writer.writerow(
                [
                    row["file"],
                    row["label"],
                    row["seat_kind"],
                    row["category"],
                    row["style"],
                    "true" if row["toy"] else "false",
                    _fmt(row["up_x"]),
                    _fmt(row["up_y"]),
                    _fmt(row["up_z"]),
                    _fmt(row["height_m"]),
                    str(row["n_faces"]),
                    str(row["seed"]),
                ]
                + ([row[SOUP_COLUMN]] if with_soup else [])
            )
    return rows
