"""The width of what holds a body's back: hand-built point clouds and objects."""

import numpy as np
import pytest

from chair_imagination import affordance, backrest
from chair_imagination.settings import AffordanceSettings, Settings
from shapes import box_object

AT = np.array([0.0, 0.0, 0.8])  # a chest contact 0.8 m up


def slab(y_lo, y_hi, x=-0.03, z=0.8, step=0.005):
    """Points of a vertical strip at depth x behind the contact, from y_lo to y_hi, z ± 10 cm."""
    ys = np.arange(y_lo, y_hi + 1e-9, step)
    zs = np.arange(z - 0.10, z + 0.10 + 1e-9, step)
    return np.array([[x, y, zz] for y in ys for zz in zs])


def test_a_plate_behind_the_contact_is_as_wide_as_the_plate():
    w = backrest.support_width_m(slab(-0.20, 0.20), AT)
    assert w == pytest.approx(0.40, abs=0.02)


def test_a_pole_is_a_few_centimetres_wide():
    w = backrest.support_width_m(slab(-0.02, 0.02), AT)
    assert w == pytest.approx(0.04, abs=0.015)


def test_spindles_a_few_centimetres_apart_make_one_backrest():
    spindles = np.vstack([slab(y - 0.01, y + 0.01) for y in np.arange(-0.18, 0.19, 0.06)])  # 4 cm gaps
    assert backrest.support_width_m(spindles, AT) == pytest.approx(0.38, abs=0.02)


def test_a_second_pole_far_to_the_side_does_not_widen_the_first():
    poles = np.vstack([slab(-0.02, 0.02), slab(0.23, 0.27)])  # 21 cm apart: more than the bridge
    assert backrest.support_width_m(poles, AT) == pytest.approx(0.04, abs=0.015)
    # the nearest piece counts when the contact is beside every piece
    assert backrest.support_width_m(slab(0.05, 0.25), AT) == pytest.approx(0.20, abs=0.015)


def test_only_the_piece_at_the_contacts_height_and_within_reach_counts():
    assert backrest.support_width_m(slab(-0.2, 0.2, x=-0.40), AT) == 0.0   # 40 cm away
    assert backrest.support_width_m(slab(-0.2, 0.2, z=1.2), AT) == 0.0     # 40 cm above
    assert backrest.support_width_m(np.zeros((0, 3)), AT) == 0.0
    # a plate at 45° to the body reads as wide as it is, whichever way it runs
    c, s_ = np.cos(np.pi / 4), np.sin(np.pi / 4)
    plate = slab(-0.2, 0.2, x=0.0)
    turned = np.column_stack([c * plate[:, 0] - s_ * plate[:, 1] - 0.03, s_ * plate[:, 0] + c * plate[:, 1],
                              plate[:, 2]])
    assert backrest.support_width_m(turned, AT) == pytest.approx(0.40, abs=0.03)
    # the 0.6 m of a sofa's back within reach of the contact
    assert backrest.support_width_m(slab(-1.0, 1.0), AT) == pytest.approx(0.60, abs=0.02)


def test_an_objects_hull_surface_behind_a_contact():
    # A 0.45 m wide board 5 cm thick standing upright, its front face at x = 0.025 (OBB frame =
    # world here); a contact 1 cm in front of that face, half-way up.
    board = box_object([0.05, 0.45, 0.9])
    pts = backrest.hull_surface_points(board)
    assert pts is backrest.hull_surface_points(board)  # cached for the object
    np.testing.assert_array_equal(pts, backrest.hull_surface_points(box_object([0.05, 0.45, 0.9])))
    assert np.all(np.abs(pts) <= [0.025 + 1e-9, 0.225 + 1e-9, 0.45 + 1e-9])
    R = np.eye(3)
    w = backrest.back_support_width_m(board, R, board.com_obb_m, [[0.035, 0.0, 0.0]])
    assert w == pytest.approx(0.45, abs=0.02)
    post = box_object([0.04, 0.04, 0.9])
    assert backrest.back_support_width_m(post, R, post.com_obb_m, [[0.03, 0.0, 0.0]]) == pytest.approx(
        0.057, abs=0.015)  # a 4 cm square post: its diagonal
    # the widest support over the contacts; none: NaN
    assert backrest.back_support_width_m(board, R, board.com_obb_m, [[0.035, 0.0, 0.0], [0.5, 0, 0]]
                                         ) == pytest.approx(0.45, abs=0.02)
    assert np.isnan(backrest.back_support_width_m(board, R, board.com_obb_m, np.zeros((0, 3))))


def test_the_back_width_condition_of_a_correct_sitting():
    n = 4
    J, L, H = np.full(n, 0.5), np.full(n, 0.1), np.full(n, 0.45)
    counts = [(0, 2, 3, 3, 0, 0, 0, 0)] * n
    width = [0.40, 0.05, np.nan, 0.12]
    paper = AffordanceSettings()
    assert affordance.correct_sittings(J, L, H, counts, paper, None, width).all()  # 0: not checked
    wide = AffordanceSettings(min_back_width_m=0.12)
    assert affordance.correct_sittings(J, L, H, counts, wide, None, width).tolist() == [True, False, True, True]
    assert affordance.correct_sittings(J, L, H, counts, wide).all()  # records without widths
    with pytest.raises(ValueError, match="min_back_width_m"):
        AffordanceSettings(min_back_width_m=-0.1)


def test_a_back_held_by_a_wide_piece_needs_no_contact_count():
    # Head 1 and one point per thigh: P = 3 < 5, as a body on a sofa shows in MuJoCo.
    n = 6
    J, L, H = np.full(n, 0.5), np.full(n, 0.1), np.full(n, 0.45)
    counts = [(1, 0, 1, 1, 0, 0, 0, 0)] * 3 + [(0, 0, 1, 1, 1, 1, 1, 1), (1, 0, 1, 0, 0, 0, 0, 0),
                                               (0, 2, 3, 3, 0, 0, 0, 0)]
    width = [0.61, 0.59, np.nan, 0.61, 0.61, 0.30]
    paper = AffordanceSettings()
    assert affordance.correct_sittings(J, L, H, counts, paper, None, width).tolist() == [False] * 5 + [True]
    wide = AffordanceSettings(wide_back_m=0.6)
    # a 0.61 m backrest: sits; 0.59 m or no back contact (NaN): counted as before; only the arms
    # against the back, or one thigh on the seat: not a sitting; P = 8 passes by the count
    assert affordance.correct_sittings(J, L, H, counts, wide, None, width).tolist() == [
        True, False, False, False, False, True]
    assert affordance.correct_sittings(J, L, H, counts, wide).tolist() == [False] * 5 + [True]  # no widths
    assert Settings().affordance.wide_back_m == 0.0
    assert Settings.preset("fast").affordance.wide_back_m == 0.6
    assert "at least 60 cm wide" in " ".join(affordance.explain(wide, Settings().decision))
    with pytest.raises(ValueError, match="wide_back_m"):
        AffordanceSettings(wide_back_m=-0.1)


def test_a_trial_on_a_block_chair_records_its_backrests_width():
    pytest.importorskip("mujoco")
    from chair_imagination import sitting
    from chair_imagination.agent import build_agent
    from chair_imagination.physics import make_world
    from chair_imagination.settings import Settings
    from chair_imagination.stability import StablePose
    from test_physics_mujoco import block_chair

    # A 0.45 m seat cube with a 0.45 m wide backrest slab at its -x edge; the body, facing +x,
    # sits with its back to it.
    obj = block_chair()
    s = Settings.preset("fast")
    pose = StablePose(np.eye(3), np.array([0.0, 0.0, 0.225 + float(obj.com_obb_m[2])]), (0, 0))
    agent = build_agent(obj.extents_m, s.agent)
    with make_world("mujoco") as w:
        t = sitting.run_trial(w, obj, pose, agent, sitting.TrialSpec(0, 0, 0, (0.0, 0.0)), s)
    back = t.contact_counts[0] + t.contact_counts[1] + t.contact_counts[6] + t.contact_counts[7]
    assert back > 0
    assert t.back_width_m == pytest.approx(0.45, abs=0.03)
