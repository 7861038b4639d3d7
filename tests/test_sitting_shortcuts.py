"""Shortcuts of the sitting stage: poses skipped from geometry alone, and trials stopped early."""

import numpy as np
import pytest

from chair_imagination import sitting
from chair_imagination.agent import build_agent
from chair_imagination.settings import Settings
from chair_imagination.stability import StablePose
from shapes import box_object


class _NoTrials:
    """A trial runner that records what it was asked to run and fails every trial."""

    def __init__(self):
        self.asked = 0

    def run(self, specs):
        self.asked += len(specs)
        raise RuntimeError("trials ran")


@pytest.mark.parametrize("width_m, skipped", [(0.06, True), (0.10, True), (0.40, False)])
def test_a_pose_whose_top_cannot_hold_a_thigh_is_skipped_before_any_trial(width_m, skipped):
    # A plank standing on its long edge: its top is a strip width_m wide at 0.45 m, in the window.
    obj = box_object([width_m, 1.2, 0.45])
    pose = StablePose(np.eye(3), np.array([0.0, 0.0, 0.225]), (0, 0))
    # The plank has no back: the backless-pose shortcut (tested below) would skip it whatever its width.
    s = Settings.preset("fast").replace(sitting={"skip_backless_poses": False})
    agent = build_agent(obj.extents_m, s.agent)
    assert agent.thigh_radius_m == pytest.approx(0.0594)
    runner = _NoTrials()
    if skipped:
        out = sitting.imagine_functional_poses(obj, [pose], agent, s, runner)
        assert out[0].status == "skipped_narrow" and runner.asked == 0
    else:  # 20 cm deep in its middle: a seat; its trials must run
        with pytest.raises(RuntimeError, match="trials ran"):
            sitting.imagine_functional_poses(obj, [pose], agent, s, runner)
        assert runner.asked > 0
    # without the shortcut the narrow top is tried too
    runner = _NoTrials()
    with pytest.raises(RuntimeError, match="trials ran"):
        sitting.imagine_functional_poses(obj, [pose], agent, s.replace(sitting={"skip_narrow_poses": False}), runner)


def test_a_trial_that_tumbles_off_a_post_stops_early_and_fails():
    pytest.importorskip("mujoco")
    from chair_imagination import affordance
    from chair_imagination import agent as agent_mod
    from chair_imagination.physics import make_world

    # The body dropped onto the 12 cm top of a 0.9 m post turns over and falls off it.
    obj = box_object([0.12, 0.12, 0.9])
    pose = StablePose(np.eye(3), np.array([0.0, 0.0, 0.45]), (0, 0))
    s = Settings.preset("fast")
    a = s.affordance
    agent = build_agent(obj.extents_m, s.agent)
    ref = agent_mod.link_reference_axes(a.link_reference)
    spec = sitting.TrialSpec(0, 0, 0, (0.0, 0.0))
    with make_world("mujoco") as w:
        t = sitting.run_trial(w, obj, pose, agent, spec, s)
        off = sitting.run_trial(w, obj, pose, agent, spec, s.replace(sitting={"tumbled_link_score": 0.0}))
        again = sitting.run_trial(w, obj, pose, agent, spec, s)
    L = affordance.link_score(t.scored_axes, ref, a.link_weights, a.link_threefold)
    assert t.end == "tumbled" and s.sitting.tumbled_after_steps <= t.steps < off.steps
    assert L > s.sitting.tumbled_link_score
    assert off.end != "tumbled"
    assert not affordance.score_trial(t.joint_positions, t.scored_axes, t.contact_counts, t.thigh_contact_z_m,
                                      a, agent_mod.C_KEY, ref, t.thigh_seat_depth_m).correct
    np.testing.assert_array_equal(t.joint_positions, again.joint_positions)
    assert t.steps == again.steps


def _seat_with_back(rise_m: float, seat_m=(0.5, 0.5, 0.45), back_thick_m=0.05):
    """A block seat (top at 0.45 m) with a slab along its rear edge rising ``rise_m`` above it,
    in a centred OBB frame, as two convex hulls (nothing is simulated)."""
    from scipy.spatial import ConvexHull

    from chair_imagination.preprocess import PreparedObject

    sx, sy, sz = seat_m
    height = sz + rise_m
    def block(x0, x1, z0, z1):
        c = np.array([[x, y, z] for x in (x0, x1) for y in (-sy / 2, sy / 2) for z in (z0, z1)], float)
        c[:, 2] -= height / 2
        return c, ConvexHull(c).simplices.astype(np.int64)
    seat = block(-sx / 2, sx / 2, 0.0, sz)
    back = block(-sx / 2, -sx / 2 + back_thick_m, sz, height)
    verts = np.vstack([seat[0], back[0]])
    faces = np.vstack([seat[1], back[1] + len(seat[0])])
    obj = PreparedObject(name="seat", R_obb_from_mesh=np.eye(3), t_obb_from_mesh_m=np.zeros(3),
                         extents_m=np.array([sx, sy, height]), vertices_obb_m=verts, faces=faces,
                         hulls=(seat, back), mass_kg=60.0, com_obb_m=np.zeros(3),
                         inertia_obb_kgm2=np.diag([2.0, 2.0, 2.0]))
    return obj, StablePose(np.eye(3), np.array([0.0, 0.0, height / 2]), (0, 0))


def test_the_rise_above_a_seat_is_read_within_the_reach():
    from chair_imagination import support

    obj, pose = _seat_with_back(0.30)
    surface = support.pose_surface(obj, pose, cell_m=0.02)
    kw = dict(min_depth_m=0.0594, bridge_m=0.04)
    # The slab's top is 0.30 m above the seat, 5 cm behind the deep seat's first cells.
    assert support.back_rise_m(surface, 0.08, 0.91, reach_m=0.6, **kw) == pytest.approx(0.30, abs=1e-6)
    # The seat cells at least a thigh's radius inside the seat lie 6 cm or more from the slab:
    # within 3 cm of them everything is seat, 0 m above it.
    assert support.back_rise_m(surface, 0.08, 0.91, reach_m=0.03, **kw) == pytest.approx(0.0, abs=1e-6)
    # No seat in a window above the seat's top.
    assert support.back_rise_m(surface, 0.5, 0.91, reach_m=0.6, **kw) == float("-inf")


@pytest.mark.parametrize("rise_m, skipped", [(0.0, True), (0.05, True), (0.30, False)])
def test_a_pose_with_nothing_near_the_seat_to_hold_a_back_is_skipped_before_any_trial(rise_m, skipped):
    obj, pose = _seat_with_back(rise_m) if rise_m > 0 else (box_object([0.5, 0.5, 0.45]), StablePose(
        np.eye(3), np.array([0.0, 0.0, 0.225]), (0, 0)))
    s = Settings.preset("fast")
    assert s.sitting.skip_backless_poses and s.sitting.back_rise_m == pytest.approx(0.10)
    agent = build_agent(obj.extents_m, s.agent)
    runner = _NoTrials()
    if skipped:  # a stool, or a seat with a 5 cm lip at its back
        out = sitting.imagine_functional_poses(obj, [pose], agent, s, runner)
        assert out[0].status == "skipped_backless" and runner.asked == 0 and out[0].trials == ()
    else:  # a back 30 cm above the seat: its trials run
        with pytest.raises(RuntimeError, match="trials ran"):
            sitting.imagine_functional_poses(obj, [pose], agent, s, runner)
    # the paper's protocol tries every pose
    runner = _NoTrials()
    with pytest.raises(RuntimeError, match="trials ran"):
        sitting.imagine_functional_poses(obj, [pose], agent, s.replace(sitting={"skip_backless_poses": False}),
                                         runner)
