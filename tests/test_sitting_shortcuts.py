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
    s = Settings.preset("fast")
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
