"""Chairs of seven styles, and chair-like hard negatives that do not afford sitting
(canonical frame: +z up, front at -y, metres)."""

from __future__ import annotations

from typing import Sequence

import numpy as np
import trimesh

from .primitives import (
    _bar, _box, _box_from_bounds, Built, _coin, _cylinder, _fillet_polyline, _leg, _ring, _rod,
    _tilt_backwards, _tube, _u,
)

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

    parts += _seat_parts(rng, seat, width_m, depth_m, seat_t, seat_top_m, x_leg, y_leg)
    if stretcher_z_m is None:
        stretcher_z_m = [_u(rng, 0.10, 0.25)] if _coin(rng) or seat == "none" else []
    parts += _leg_braces(rng, legs, corners, stretcher_z_m, leg_size, round_legs, footrest)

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
        parts += _frame_arms(rng, width_m, depth_m, seat_top_m, seat_bottom, tilt_rad, post_size, round_legs)
    return parts, seat_top_m


def _seat_parts(rng, seat: str, width_m, depth_m, seat_t, seat_top_m, x_leg, y_leg) -> list[trimesh.Trimesh]:
    """A frame chair's seat: a panel (with an apron, 60 %), a perimeter of rails, or nothing."""
    parts = []
    seat_bottom = seat_top_m - seat_t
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
    return parts


def _leg_braces(rng, legs, corners: dict, stretcher_z_m, leg_size, round_legs, footrest: bool) -> list[trimesh.Trimesh]:
    """Stretchers between neighbouring legs at the heights ``stretcher_z_m``, and a footrest
    (a ring or four bars) for bar chairs."""
    parts = []
    stretcher_size = leg_size * 0.6
    pairs = [("fl", "rl"), ("fr", "rr"), ("rl", "rr"), ("fl", "fr")]
    for z in stretcher_z_m:
        for a, b in pairs:
            if a in legs and b in legs:
                (xa, ya), (xb, yb) = corners[a], corners[b]
                parts.append(_rod((xa, ya, z), (xb, yb, z), stretcher_size, round_legs))
    if footrest:
        z_foot = _u(rng, 0.25, 0.35)
        x_leg, y_leg = corners["rr"]
        if _coin(rng):
            # A ring through all four leg centres.
            parts.append(_ring((0.0, 0.0, z_foot), float(np.hypot(x_leg, y_leg)), _u(rng, 0.008, 0.012)))
        else:
            bar_d = _u(rng, 0.018, 0.028)
            for a, b in pairs:
                (xa, ya), (xb, yb) = corners[a], corners[b]
                parts.append(_cylinder((xa, ya, z_foot), (xb, yb, z_foot), bar_d / 2.0))
    return parts


def _frame_arms(rng, width_m, depth_m, seat_top_m, seat_bottom, tilt_rad, post_size, round_legs) -> list[trimesh.Trimesh]:
    """Two armrests: a front post and a rail back to the (tilted) back posts, each side."""
    parts = []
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
    return parts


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
    shrunk = {"four_legged": _build_four_legged, "armchair": _build_armchair, "office_chair": _build_office_chair,
              "cantilever": _build_cantilever}
    parts, seat_top = shrunk[source](rng)
    target_m = _u(rng, 0.04, 0.08)
    scale = target_m / seat_top
    # Uniform scale about the origin keeps the feet on z = 0.
    for part in parts:
        part.apply_scale(scale)
    return parts, target_m
