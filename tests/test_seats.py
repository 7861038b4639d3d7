"""Seats, facing and seat kind: the pure functions with hand-made inputs, then the pipeline on
the bundled chair, a generated three-seat sofa and a bench, and the glTF scene."""

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from chair_imagination import agent as agent_mod
from chair_imagination import imagine, seats
from chair_imagination.evaluation.metrics import seat_kind_metrics
from chair_imagination.settings import Settings, SettingsError
from chair_imagination.support import TopSurface
from chair_imagination.verdict import Pose


def _flat(width_m: float, depth_m: float, height_m: float, cell_m: float = 0.01) -> TopSurface:
    """A level rectangle centred on the origin: x across ``depth_m``, y across ``width_m``."""
    nx, ny = int(round(depth_m / cell_m)) + 1, int(round(width_m / cell_m)) + 1
    return TopSurface(-depth_m / 2, -width_m / 2, cell_m, np.full((nx, ny), height_m), np.ones((nx, ny)))


# ---------------------------------------------------------------------- pure functions
def test_sittings_closer_than_a_sitter_share_a_seat():
    pts = np.array([[0.0, 0.0], [0.05, 0.1], [0.0, 0.6], [0.02, 0.55], [0.0, -0.7]])
    rank = np.array([1.0, 0.5, 2.0, 3.0, 4.0])
    labels = seats.cluster_sittings(pts, rank, spacing_m=0.49)
    # Best first (index 1), then the others in rank order as they start seats.
    assert labels.tolist() == [0, 0, 1, 1, 2]
    assert seats.cluster_sittings(np.zeros((0, 2)), np.zeros(0), 0.5).tolist() == []


def test_run_extent_measures_the_surface_from_a_point():
    s = _flat(width_m=1.8, depth_m=0.5, height_m=0.45)
    mask = seats.seat_mask(s, 0.45, 0.05, 0.04)
    back, ahead = seats.run_extent(mask, s, (0.1, 0.0), (1.0, 0.0))
    assert back == pytest.approx(0.35, abs=0.011) and ahead == pytest.approx(0.15, abs=0.011)
    right, left = seats.run_extent(mask, s, (0.0, 0.3), (0.0, 1.0))
    assert right == pytest.approx(1.2, abs=0.011) and left == pytest.approx(0.6, abs=0.011)
    assert seats.run_extent(mask, s, (2.0, 0.0), (1.0, 0.0)) == (0.0, 0.0)  # off the seat
    assert not seats.seat_mask(s, 0.70, 0.05, 0.04).any()  # not at that height


def test_seats_on_one_bench_share_its_width_and_face_the_best_sitting_s_way():
    s = _flat(width_m=1.8, depth_m=0.5, height_m=0.45)
    pts = np.array([[0.0, 0.0, 0.45], [0.02, 0.05, 0.45], [0.0, 0.6, 0.45], [0.0, -0.6, 0.45], [np.nan] * 3])
    facing = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [1.0, 0.0], [1.0, 0.0]])
    found = seats.find_seats(pts, facing, np.full(5, 0.45), np.array([True, True, True, False, True]),
                             rank=np.array([0.1, 0.2, 0.3, 0.4, 0.0]), spacing_m=0.49, surface=s)
    assert len(found) == 3  # the NaN row (no thigh contact) is left out
    first = found[0]
    assert first.n_sittings == 2 and first.facing_xy == (1.0, 0.0) and first.has_back
    assert first.point_m[:2] == pytest.approx((0.01, 0.025))
    assert first.depth_m == pytest.approx(0.5, abs=0.011)
    assert [f.width_m for f in found] == pytest.approx([0.6, 0.6, 0.6], abs=0.011)  # 1.8 m over 3
    assert not found[2].has_back


def test_probes_step_sideways_while_the_seat_goes_on():
    s = _flat(width_m=1.8, depth_m=0.5, height_m=0.45)
    mask = seats.seat_mask(s, 0.45, 0.05, 0.04)
    # Yaw 0: the body's side is the pose frame's +y.
    got = seats.probe_origins((0.0, 0.0), 0.0, (0.1, 0.0, 0.45), mask, s, spacing_m=0.54, per_side=3)
    assert got == [(0.0, 0.54), (0.0, -0.54)]  # 1.08 m is off a 1.8 m seat
    # Yaw 90°: the object turned by +90°, so the body's side is the pose frame's +x.
    turned = seats.probe_origins((0.0, 0.0), math.pi / 2, (0.0, 0.1, 0.45), mask, s, 0.2, 1)
    assert turned == [(0.2, 0.0), (-0.2, 0.0)]


def test_seat_record_gives_both_frames():
    seat = seats.Seat(point_m=(0.1, 0.0, 0.45), facing_xy=(0.0, 1.0), height_m=0.45, depth_m=0.4, width_m=0.5,
                      has_back=True, n_sittings=3)
    # Mesh frame: the file's axes turned by 90° about z and shifted up by 0.2 m.
    R = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    pose = Pose(rotation_world_from_mesh=R.tolist(), translation_world_from_mesh_m=[0.0, 0.0, 0.2],
                up_in_mesh_frame=[0.0, 0.0, 1.0], com_height_m=0.3)
    rec = seats.seat_record(seat, -math.pi / 2, pose)  # the yaw turns facing +y onto +x
    assert rec["facing"]["world"] == pytest.approx([1.0, 0.0, 0.0], abs=1e-9)
    assert rec["point_m"]["world"] == pytest.approx([0.0, -0.1, 0.45], abs=1e-9)
    assert rec["point_m"]["mesh"] == pytest.approx(R.T @ (np.array([0.0, -0.1, 0.45]) - [0, 0, 0.2]), abs=1e-9)
    assert rec["facing"]["mesh"] == pytest.approx([0.0, -1.0, 0.0], abs=1e-9)
    assert rec["n_sittings"] == 3 and rec["has_back"] is True


def _perch(counts, z, pelvis_up, end="settled"):
    axes = np.zeros((4, 3))
    axes[0] = pelvis_up
    return SimpleNamespace(contact_counts=counts, thigh_contact_z_m=z, scored_axes=axes, end=end)


def test_a_perch_needs_both_thighs_at_sitting_height_and_an_upright_pelvis():
    up, tilted = [0.0, 0.0, 1.0], [math.sin(0.6), 0.0, math.cos(0.6)]
    ok = lambda t: seats.perched(t, 0.1, 1.3, math.pi / 6)  # noqa: E731
    assert ok(_perch((0, 0, 2, 3, 0, 0), (0.45, 0.46), up))
    assert not ok(_perch((0, 0, 2, 0, 0, 0), (0.45, math.nan), up))  # one thigh
    assert not ok(_perch((0, 0, 2, 3, 0, 0), (0.05, 0.05), up))  # on the floor
    assert not ok(_perch((0, 0, 2, 3, 0, 0), (0.45, 0.46), tilted))  # 34° off upright
    assert not ok(_perch((0, 0, 2, 3, 0, 0), (0.45, 0.46), up, end="fallen"))


def test_perch_motors_lock_all_but_the_knees():
    locked = agent_mod.locked_joints("perch")
    assert agent_mod.RIGHT_CALF not in locked and agent_mod.LEFT_CALF not in locked
    assert len(locked) == sum(j.kind == "revolute" for j in agent_mod.JOINTS) - 2
    assert agent_mod.locked_joints("reference") == agent_mod.LOCKED_JOINTS
    with pytest.raises(ValueError, match="perch"):
        agent_mod.locked_joints("stiff")


def test_seat_kind_metrics_by_hand():
    rows = [{"seat_kind": "back", "verdict_seat_kind": "back"},
            {"seat_kind": "back", "verdict_seat_kind": "none"},
            {"seat_kind": "backless", "verdict_seat_kind": "backless"},
            {"seat_kind": "none", "verdict_seat_kind": "backless"},
            {"seat_kind": "none", "verdict_seat_kind": "none"},
            {"seat_kind": "none", "error": "x: broken", "verdict_seat_kind": "back"},
            {"seat_kind": ""}]
    m = seat_kind_metrics(rows)
    assert m["n"] == 6 and m["labels"] == ["back", "backless", "none"]
    assert m["matrix"] == [[1, 0, 1], [0, 1, 0], [0, 1, 2]]
    assert m["accuracy"] == pytest.approx(4 / 6)
    assert m["per_kind"]["backless"] == {"precision": 0.5, "recall": 1.0, "n": 1}
    assert m["sittable"] == {"precision": pytest.approx(2 / 3), "recall": pytest.approx(2 / 3)}
    assert seat_kind_metrics([{"seat_kind": ""}]) is None


def test_seat_settings_are_validated_and_the_paper_runs_no_extra_trials():
    assert Settings().seats.probes_per_side == 0 and Settings().seats.perch_yaws == 0
    assert Settings.preset("fast").seats.probes_per_side > 0
    assert Settings.preset("fast").seats.perch_yaws == 0  # measured: it cannot tell a stool from a cabinet
    with pytest.raises(SettingsError, match="seats.perch_overhang"):
        Settings().replace(seats={"perch_overhang": 1.5})


# ---------------------------------------------------------------------- the pipeline
@pytest.fixture(scope="module")
def chair():
    from chair_imagination.pipeline import default_example

    return imagine(default_example(), Settings.preset("ci"), keep=True)


def test_the_bundled_chair_has_one_seat_facing_plus_x(chair):
    v = chair.verdict
    assert v.is_chair and v.seat_kind == "back" and v.sittable
    assert len(v.seats) == 1
    seat = v.seats[0]
    assert seat["facing"]["world"][0] > 0.95 and seat["has_back"]
    assert 0.3 < seat["seat_height_m"] < 0.6 and seat["n_sittings"] >= 1
    assert 0.2 < seat["seat_width_m"] < 0.8 and 0.2 < seat["seat_depth_m"] < 0.8
    # The world point is on the seat: over the object, at the sitting height.
    assert abs(seat["point_m"]["world"][2] - seat["seat_height_m"]) < 0.05
    # Mesh and world frames agree through the functional pose.
    T = v.functional_pose.matrix
    p = T[:3, :3] @ seat["point_m"]["mesh"] + T[:3, 3]
    assert p == pytest.approx(seat["point_m"]["world"], abs=1e-5)
    assert json.loads(v.to_json())["seats"] == v.seats


def test_a_three_seat_sofa_has_at_least_two_seats():
    from chair_imagination.synthetic import chairs

    parts, _ = chairs._upholstered(np.random.default_rng(3), seat_width_m=1.8, n_cushions=3, arm_width_m=0.15,
                                   seat_top_m=0.43)
    v = imagine(trimesh.util.concatenate(parts), Settings.preset("ci"), name="sofa")
    assert v.is_chair and len(v.seats) >= 2, v.seats
    ys = sorted(s["point_m"]["world"][1] for s in v.seats)
    assert min(np.diff(ys)) > 0.4  # a sitter's room apart, side by side along the sofa
    assert all(s["facing"]["world"][0] > 0.9 for s in v.seats)


def test_a_backless_bench_is_sittable_but_not_a_chair():
    from chair_imagination.synthetic import make_object

    mesh, _ = make_object("backless_bench", np.random.default_rng(1))
    v = imagine(mesh, Settings.preset("ci").replace(seats={"perch_yaws": 6}), name="bench")
    assert not v.is_chair and v.seat_kind == "backless" and v.sittable, v.summary()
    assert v.seats and not v.seats[0]["has_back"]
    assert v.seat_pose is not None and v.functional_pose is None
    assert v.trials["seat_trials"] > 0


def test_the_scene_reloads_with_the_body_and_a_marker_per_seat(chair, tmp_path):
    from chair_imagination.render.gltf import export_scene

    path = export_scene(chair, tmp_path / "scene.glb")
    scene = trimesh.load(path)
    names = set(scene.graph.nodes_geometry)
    assert {"object", "body_root", "body_chest", "body_neck", "body_right_hip", "seat_1", "seat_1_facing"} <= names
    lo, hi = scene.bounds
    assert abs(lo[1]) < 0.02  # y-up in glTF: the floor at y = 0
    h = chair.verdict.seats[0]["seat_height_m"]
    assert hi[1] > h + 0.3  # the seated body's head above the seat
    with pytest.raises(ValueError, match=".glb"):
        export_scene(chair, tmp_path / "scene.obj")


# ---------------------------------------------------------------------- the seat under a trial's body
def _ring(outer_m: float, inner_m: float, height_m: float, cell_m: float = 0.01) -> TopSurface:
    """A level square ring centred on the origin (a toilet seat, the rim of a box): the surface
    ``outer_m`` across with an ``inner_m`` hole whose floor lies 0.3 m lower."""
    n = int(round(outer_m / cell_m)) + 1
    x = -outer_m / 2 + cell_m * np.arange(n)
    hole = (np.abs(x)[:, None] < inner_m / 2) & (np.abs(x)[None, :] < inner_m / 2)
    return TopSurface(-outer_m / 2, -outer_m / 2, cell_m, np.where(hole, height_m - 0.3, height_m), np.ones((n, n)))


def test_seat_width_is_the_run_across_the_body_through_its_seat_point():
    from chair_imagination.support import seat_width_m

    s = _flat(width_m=0.44, depth_m=0.40, height_m=0.45)  # y across, x along the depth
    # Facing +x: across is y, the full 0.44 m; facing +y: across is x, the 0.40 m depth.
    assert seat_width_m(s, (0.0, 0.0, 0.45), (1.0, 0.0), 0.05, 0.04) == pytest.approx(0.44, abs=0.011)
    assert seat_width_m(s, (0.05, 0.0, 0.46), (0.0, 1.0), 0.05, 0.04) == pytest.approx(0.40, abs=0.011)
    # Off centre, the run to either side still adds up to the whole width.
    assert seat_width_m(s, (0.0, 0.15, 0.45), (1.0, 0.0), 0.05, 0.04) == pytest.approx(0.44, abs=0.011)
    # Thighs at another height: not this surface.  Unknown point or facing: NaN.
    assert seat_width_m(s, (0.0, 0.0, 0.70), (1.0, 0.0), 0.05, 0.04) == 0.0
    assert math.isnan(seat_width_m(s, (np.nan,) * 3, (1.0, 0.0), 0.05, 0.04))
    assert math.isnan(seat_width_m(s, (0.0, 0.0, 0.45), (np.nan, np.nan), 0.05, 0.04))


def test_seat_width_over_a_hole_is_zero_and_a_post_is_narrow():
    from chair_imagination.support import seat_width_m

    ring = _ring(outer_m=0.40, inner_m=0.24, height_m=0.42)
    assert seat_width_m(ring, (0.0, 0.0, 0.42), (1.0, 0.0), 0.05, 0.04) == 0.0  # hips over the hole
    # On the front of the ring, across the body: its whole 0.40 m.
    assert seat_width_m(ring, (0.16, 0.0, 0.42), (1.0, 0.0), 0.05, 0.04) == pytest.approx(0.40, abs=0.011)
    post = _flat(width_m=0.20, depth_m=0.20, height_m=0.55)  # the top of a pedestal
    assert seat_width_m(post, (0.0, 0.0, 0.55), (1.0, 0.0), 0.05, 0.04) == pytest.approx(0.20, abs=0.011)


@pytest.mark.parametrize("limit, value, record, values, rejected_value", [
    # A seat 0.30 m wide passes the 0.30 m limit (not narrower), 0.20 m fails.
    ("min_seat_width_m", 0.30, "seat_width_m", (0.45, 0.30, 0.20), 0.20),
    # A hole as big as the 0.05 m limit rejects, a smaller one does not.
    ("max_seat_hole_radius_m", 0.05, "seat_hole_radius_m", (0.0, 0.049, 0.05), 0.12),
    # A hollow as deep as the 0.10 m limit rejects, a shallower one does not.
    ("max_seat_hollow_depth_m", 0.10, "seat_hollow_depth_m", (0.0, 0.099, 0.10), 0.35),
])
def test_a_seat_geometry_limit_rejects_only_when_set(limit, value, record, values, rejected_value):
    from chair_imagination.affordance import correct_sittings, score_trial
    from chair_imagination.agent import C_KEY, link_reference_axes
    from chair_imagination.settings import AffordanceSettings

    J, L, H = np.full(4, 0.5), np.full(4, 0.1), np.full(4, 0.45)
    counts = [(1, 1, 2, 2, 0, 0)] * 4
    measured = np.array([*values, np.nan])
    assert correct_sittings(J, L, H, counts, AffordanceSettings(), **{record: measured}).all()
    on = AffordanceSettings(**{limit: value})
    # The third fails; unknown (NaN) is left to the other tests.
    assert correct_sittings(J, L, H, counts, on, **{record: measured}).tolist() == [True, True, False, True]
    assert correct_sittings(J, L, H, counts, on).all()  # records without the measure
    axes = link_reference_axes("key_configuration")
    one = dict(joint_positions=C_KEY, scored_axes=axes, contact_counts=(1, 1, 2, 2, 0, 0), thigh_z_m=(0.45, 0.45),
               s=on, q_key=C_KEY, axes_ref=axes)
    assert score_trial(**one, **{record: values[0]}).correct and not score_trial(**one, **{record: rejected_value}).correct
    with pytest.raises(ValueError, match=limit):
        AffordanceSettings(**{limit: -0.1})


def test_the_bodys_hips_are_thirty_centimetres_across():
    """Outer thigh to outer thigh of the 1.69 m body: twice (hip joint offset + thigh radius)."""
    agent = agent_mod.build_agent((0.5, 0.5, 0.9), Settings.preset("fast").agent)
    hip = next(j for j in agent_mod.JOINTS if j.name == "right_hip_rotx")
    expected = 2 * 0.27 * (abs(hip.origin[2]) + 0.22)
    assert agent.hip_breadth_m == pytest.approx(expected, rel=1e-12)
    assert agent.hip_breadth_m == pytest.approx(0.302, abs=0.001)


def test_the_mesh_surface_keeps_the_hole_the_hull_closes_whichever_way_faces_are_wound():
    """A toilet: a ring 0.40 m across on a bowl 0.25 m lower.  The convex hull's top is a solid
    disc, the mesh's own top keeps the hole (one-sided faces wound downwards give the same
    surface), and the hips over it hang over a hole as big as the ring's 0.12 m inner radius."""
    from chair_imagination.support import pose_mesh_surface, pose_surface, seat_hole_radius_m, seat_width_m

    ring = trimesh.creation.annulus(r_min=0.12, r_max=0.20, height=0.04)  # centred: z in [-0.02, 0.02]
    bowl = trimesh.creation.cylinder(radius=0.20, height=0.02)
    bowl.apply_translation((0.0, 0.0, -0.25))
    toilet = trimesh.util.concatenate([ring, bowl])
    hull = toilet.convex_hull
    pose = SimpleNamespace(roll_pitch=(0.0, 0.0), com_height_m=0.42)  # the origin 0.42 m up
    obj = SimpleNamespace(vertices_obb_m=toilet.vertices, faces=toilet.faces, com_obb_m=np.zeros(3),
                          hulls=((hull.vertices, hull.faces),))
    flipped = SimpleNamespace(**{**vars(obj), "faces": toilet.faces[:, ::-1]})
    on_mesh = pose_mesh_surface(obj, pose, cell_m=0.01)
    on_hull = pose_surface(obj, pose, cell_m=0.01)
    hips, facing = (0.0, 0.0, 0.44), (1.0, 0.0)
    assert seat_width_m(on_hull, hips, facing, 0.05, 0.04) == pytest.approx(0.40, abs=0.021)
    assert seat_width_m(on_mesh, hips, facing, 0.05, 0.04) == 0.0
    np.testing.assert_array_equal(pose_mesh_surface(flipped, pose, cell_m=0.01).height_m, on_mesh.height_m)
    assert seat_hole_radius_m(on_mesh, hips, 0.10) == pytest.approx(0.12, abs=0.011)
    assert seat_hole_radius_m(on_hull, hips, 0.10) == 0.0  # the hull closes it
    assert seat_hole_radius_m(on_mesh, (0.16, 0.0, 0.44), 0.10) == 0.0  # on the ring
    assert seat_hole_radius_m(on_mesh, hips, 0.30) == 0.0  # the bowl is 0.25 m deep
    assert math.isnan(seat_hole_radius_m(on_mesh, (np.nan,) * 3, 0.10))


def test_a_hole_that_opens_to_the_outside_is_not_a_hole_under_the_hips():
    """Two seat boards 0.20 m apart, on the floor plan: the gap between them, and the space in
    front of them, run off the object's edge."""
    from chair_imagination.support import TopSurface, seat_hole_radius_m

    h = np.full((60, 40), 0.45)  # 0.60 m along x, 0.40 m across, 1 cm cells
    h[20:40, :] = np.nan  # the gap, from side to side
    boards = TopSurface(0.0, 0.0, 0.01, h, np.ones_like(h))
    assert seat_hole_radius_m(boards, (0.30, 0.20, 0.47), 0.10) == 0.0
    assert seat_hole_radius_m(boards, (0.70, 0.20, 0.47), 0.10) == 0.0  # off the map: in front
    h[20:40, 0] = h[20:40, -1] = 0.45  # close its ends: a 0.20 m x 0.38 m hole
    assert seat_hole_radius_m(TopSurface(0.0, 0.0, 0.01, h, np.ones_like(h)), (0.30, 0.20, 0.47), 0.10) == \
        pytest.approx(0.10, abs=0.011)


def test_the_hole_depth_must_be_positive():
    from chair_imagination.settings import AffordanceSettings

    with pytest.raises(ValueError, match="seat_hole_depth_m"):
        AffordanceSettings(seat_hole_depth_m=0.0)
