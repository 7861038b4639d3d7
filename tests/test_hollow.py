"""A lid over a closed hollow (hollow.py), on boxes built by hand: the depths are read off the
boxes' own heights."""

import math

import numpy as np
import pytest
import trimesh

from chair_imagination.hollow import PoseMesh, horizontal_reach_m, seat_hollow_depth_m, vertical_crossings_m

LID = (0.01, 0.05)


def _box_mesh(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2))


def _box(lo, hi) -> np.ndarray:
    return _box_mesh(lo, hi).triangles


def _container(lid_thickness_m=0.02, open_front=False, floor_top_m=0.05) -> list:
    """A 0.40 m square container 0.40 m high with 2 cm walls and a floor slab, and a lid on top
    (a closed toilet's bowl or a lidded box, reduced to boxes)."""
    parts = [_box((-0.2, -0.2, 0.0), (0.2, 0.2, floor_top_m)),  # floor slab
             _box((-0.2, -0.2, 0.0), (-0.18, 0.2, 0.40)),  # back wall
             _box((-0.2, -0.2, 0.0), (0.2, -0.18, 0.40)), _box((-0.2, 0.18, 0.0), (0.2, 0.2, 0.40))]
    if not open_front:
        parts.append(_box((0.18, -0.2, 0.0), (0.2, 0.2, 0.40)))
    parts.append(_box((-0.2, -0.2, 0.40), (0.2, 0.2, 0.40 + lid_thickness_m)))
    return parts


def _mesh(parts) -> PoseMesh:
    return PoseMesh.from_triangles(np.concatenate(parts))


def test_a_closed_lid_over_a_closed_hollow_measures_the_gap_under_it():
    box = _mesh(_container())
    # Down the middle: the lid's top and underside, the floor slab's top and bottom.
    assert vertical_crossings_m(box, 0.01, 0.02) == pytest.approx([0.42, 0.40, 0.05, 0.0])
    # From the hollow's middle every ray meets a wall's inner face, 0.18 m away along the axes.
    reach = horizontal_reach_m(box, (0.0, 0.0, 0.225), 0.5)
    assert np.isfinite(reach).all() and reach[0] == pytest.approx(0.18) and reach[4] == pytest.approx(0.18)
    assert seat_hollow_depth_m(box, (0.01, 0.02, 0.43), LID, 0.5) == pytest.approx(0.35)  # 0.40 - 0.05
    # Walls farther than the reach do not close it.
    assert seat_hollow_depth_m(box, (0.01, 0.02, 0.43), LID, 0.1) == 0.0


@pytest.mark.parametrize("case", ["open front", "cushion", "face drawn twice", "no floor", "a post", "off the top"])
def test_what_is_not_a_lid_over_a_closed_hollow(case):
    if case == "open front":  # the space under a seat opens to the outside
        parts, point = _container(open_front=True), (0.0, 0.0, 0.42)
    elif case == "cushion":  # 8 cm from the top to the next face: thicker than a lid
        parts, point = _container(lid_thickness_m=0.08), (0.0, 0.0, 0.48)
    elif case == "face drawn twice":  # a one-sided top and its copy 2 mm lower
        top = _box((-0.2, -0.2, 0.40), (0.2, 0.2, 0.42))
        parts = _container()[:-1] + [top[top[:, :, 2].min(axis=1) > 0.419],
                                      top[top[:, :, 2].min(axis=1) > 0.419] - [0.0, 0.0, 0.002]]
        point = (0.0, 0.0, 0.42)
    elif case == "no floor":  # a chair's seat board on legs: nothing under it
        parts = [_box((-0.2, -0.2, 0.42), (0.2, 0.2, 0.45))] + [
            _box((sx * 0.2 - 0.02, sy * 0.2 - 0.02, 0.0), (sx * 0.2 + 0.02, sy * 0.2 + 0.02, 0.42))
            for sx in (-1, 1) for sy in (-1, 1)]
        point = (0.0, 0.0, 0.45)
    elif case == "a post":  # a stool's top on a closed 6 cm post: its inside is closed but not a hollow
        parts = [_box((-0.2, -0.2, 0.42), (0.2, 0.2, 0.45)), _box((-0.03, -0.03, 0.0), (0.03, 0.03, 0.42))]
        point = (0.0, 0.0, 0.45)
    else:  # the thighs 10 cm above the lid: not sitting on it
        parts, point = _container(), (0.0, 0.0, 0.52)
    assert seat_hollow_depth_m(_mesh(parts), point, LID, 0.5) == 0.0


def test_an_unknown_seat_point_is_unknown():
    assert math.isnan(seat_hollow_depth_m(_mesh(_container()), (np.nan,) * 3, LID, 0.5))


def test_the_lid_thickness_must_be_an_ordered_pair():
    from chair_imagination.settings import AffordanceSettings

    with pytest.raises(ValueError, match="seat_lid_m"):
        AffordanceSettings(seat_lid_m=(0.05, 0.01))
    with pytest.raises(ValueError, match="seat_hollow_reach_m"):
        AffordanceSettings(seat_hollow_reach_m=0.0)


def test_a_lidded_box_with_a_back_is_sat_on_but_not_a_chair():
    """End to end (the ``ci`` preset): a lidded box 0.44 m high with a block behind it, a closed
    toilet reduced to boxes.  The body sits on its lid, and each trial records the hollow under
    it: the lid's underside at 0.42 m over the floor slab's top at 0.05 m, 0.37 m.  With the
    rule it is not a chair; without it, it is."""
    from chair_imagination import Settings, imagine

    boxes = [((-0.22, -0.22, 0.0), (0.22, 0.22, 0.05)),  # floor slab
             ((-0.22, -0.22, 0.0), (-0.20, 0.22, 0.42)), ((0.20, -0.22, 0.0), (0.22, 0.22, 0.42)),  # walls
             ((-0.22, -0.22, 0.0), (0.22, -0.20, 0.42)), ((-0.22, 0.20, 0.0), (0.22, 0.22, 0.42)),
             ((-0.22, -0.22, 0.42), (0.22, 0.22, 0.44)),  # the lid
             ((-0.28, -0.22, 0.0), (-0.22, 0.22, 0.85))]  # the tank behind it
    mesh = trimesh.util.concatenate([_box_mesh(lo, hi) for lo, hi in boxes])
    ci = Settings.preset("ci").replace(workers=1)
    assert ci.affordance.max_seat_hollow_depth_m == 0.12
    on = imagine(mesh, ci, name="lidded box", keep=True)
    off = imagine(mesh, ci.replace(affordance={"max_seat_hollow_depth_m": 0.0}), name="lidded box", keep=True)
    upright = [o for o in on.outcomes if abs(o.top_height_m - 0.85) < 0.03]  # the tank's top highest
    on_lid = [t.seat_hollow_depth_m for o in upright for t in o.trials if abs(t.seat_point_m[2] - 0.44) < 0.03]
    assert on_lid and np.median(on_lid) == pytest.approx(0.37, abs=0.005)
    assert off.verdict.is_chair and not on.verdict.is_chair


def test_only_the_latest_poses_mesh_is_kept_for_line_queries():
    """The per-pose mesh for the line queries (every face with its bounds) is kept for the pose
    in use only; going back to a pose builds the same mesh again."""
    from scipy.spatial.transform import Rotation

    from chair_imagination import Settings, sitting
    from chair_imagination.preprocess import prepare
    from chair_imagination.stability import StablePose

    tri = np.concatenate(_container())
    mesh = trimesh.Trimesh(tri.reshape(-1, 3), np.arange(len(tri) * 3).reshape(-1, 3))
    obj = prepare(mesh, Settings.preset("ci").preprocess, name="container")
    poses = [StablePose(Rotation.from_euler("x", a, degrees=True).as_matrix(), np.array([0.0, 0.0, 0.3]), (k, 0))
             for k, a in enumerate((0.0, 90.0))]
    first = sitting.pose_hollow_mesh(obj, poses[0], 0)
    sitting.pose_hollow_mesh(obj, poses[1], 1)
    kept = [k for k in sitting._surface_cache(obj) if k[0] == "lines"]
    assert len(kept) == 1 and kept[0][1] == 1
    again = sitting.pose_hollow_mesh(obj, poses[0], 0)
    assert again is not first
    assert np.array_equal(again.triangles_m, first.triangles_m)


def test_fast_takes_a_thin_plate_for_a_lid_but_not_a_face_drawn_on_itself():
    """``faithful`` and ``fast`` take a top 1 mm thick or more for a lid (a toilet's lid modelled
    as a 2 mm plate); a one-sided top and its copy on the same plane (a face drawn twice) is
    still no lid."""
    from chair_imagination import Settings

    lid = Settings.preset("fast").affordance.seat_lid_m
    assert lid == (0.001, 0.05) and Settings.preset("faithful").affordance.seat_lid_m == lid
    top = _box((-0.2, -0.2, 0.40), (0.2, 0.2, 0.42))
    face = top[top[:, :, 2].min(axis=1) > 0.419]
    plate = _container()[:-1] + [face, face - [0.0, 0.0, 0.002]]
    assert seat_hollow_depth_m(_mesh(plate), (0.0, 0.0, 0.42), lid, 0.5) == pytest.approx(0.418 - 0.05)
    assert seat_hollow_depth_m(_mesh(plate), (0.0, 0.0, 0.42), LID, 0.5) == 0.0  # the default, 1 cm
    twice = _container()[:-1] + [face, face[:, ::-1]]
    assert seat_hollow_depth_m(_mesh(twice), (0.0, 0.0, 0.42), lid, 0.5) == 0.0
