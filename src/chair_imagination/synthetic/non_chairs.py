"""Everyday non-chair objects: tables, beds, tubs, vessels, storage, lamps, monitors, boxes,
stools and benches without a back (canonical frame, metres)."""

from __future__ import annotations

import numpy as np
import trimesh

from .primitives import (
    _bar, _box, Built, _coin, _cylinder, _leg, _revolve, _ring, _rod, _sphere, _tilt_backwards, _tube,
    _u,
)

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
