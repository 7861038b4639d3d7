"""Where the body is released: the paper's height above the object's top, or just clear of what
lies beneath it (``sitting.drop_height_rule = "clearance"``)."""

import math

import numpy as np
import pytest

from chair_imagination import sitting
from chair_imagination.agent import build_agent
from chair_imagination.settings import Settings, SettingsError
from chair_imagination.stability import StablePose
from chair_imagination.support import TopSurface
from shapes import box_object

# The 1.69 m body (scale 0.27) in C_pre, base at the origin facing +x: the pelvis sphere's bottom
# is 0.076 - 0.097 = -0.021 m, the thighs (radius 0.0594) lie at z = 0 from x = 0.065 to 0.389 m,
# the calves slope down to x = 0.726 m, z = -0.271 m (radius 0.054): the lowest point, -0.325 m
# (the forward kinematics' values, rounded to the millimetre).
THIGH_BOTTOM, FOOT_BOTTOM = -0.22 * 0.27, -0.271 - 0.20 * 0.27


def _surface(heights, cell_m=0.02, x0=-1.0, y0=-1.0):
    """A top surface over [x0, x0 + 2] x [y0, y0 + 2] m whose height is ``heights(x, y)``."""
    n = int(round(2.0 / cell_m)) + 1
    x = x0 + cell_m * np.arange(n)[:, None] + 0 * np.arange(n)[None, :]
    y = y0 + cell_m * np.arange(n)[None, :] + 0 * np.arange(n)[:, None]
    return TopSurface(x0, y0, cell_m, heights(x, y), np.ones((n, n)))


def _heights(surface, top_m, *, origin=(0.0, 0.0), yaw_count=1, position_count=1, clearance=0.05):
    s = Settings.preset("fast").replace(sitting={"drop_height_rule": "clearance", "drop_clearance_m": clearance,
                                                 "yaw_count": yaw_count, "position_count": position_count})
    agent = build_agent([0.5, 0.5, 0.9], s.agent)
    return sitting.clearance_base_heights_m(surface, agent, [origin] * yaw_count, top_m, 0.05, s.sitting)


def test_the_paper_and_every_preset_keep_the_release_above_the_top():
    assert Settings().sitting.drop_height_rule == "top"
    for name in ("fast", "faithful", "paper", "reference"):
        assert Settings.preset(name).sitting.drop_height_rule == "top"
    with pytest.raises(SettingsError):
        Settings().replace(sitting={"drop_height_rule": "low"})
    with pytest.raises(SettingsError):
        Settings().replace(sitting={"drop_clearance_m": -0.01})


def test_over_the_bare_floor_the_lowest_shape_is_the_clearance_above_it():
    h = _heights(_surface(lambda x, y: np.full(x.shape, np.nan)), top_m=2.0)
    assert h.shape == (1, 1)
    assert h[0, 0] == pytest.approx(-FOOT_BOTTOM + 0.05, abs=1e-3)


def test_on_a_seat_the_thighs_clear_it_and_the_calves_hang_in_front():
    # A seat 0.45 m high from x = -0.3 to 0.3 m under a body at the origin: the thighs (bottom
    # 0.0594 m below the base) are over it; the calves start at x = 0.44 m, over the floor.
    seat = _surface(lambda x, y: np.where(np.abs(x) <= 0.3, 0.45, np.nan))
    h = _heights(seat, top_m=0.9)
    assert h[0, 0] == pytest.approx(0.45 - THIGH_BOTTOM + 0.05, abs=1e-6)
    # Never higher than the paper's release, 0.15 m above the top: on a platform under the
    # whole body the calves would need 0.45 + 0.325 + 0.05 m.
    platform = _surface(lambda x, y: np.full(x.shape, 0.45))
    assert _heights(platform, top_m=0.45)[0, 0] == pytest.approx(0.60, abs=1e-9)


def test_a_tall_back_behind_the_body_lowers_nothing_it_does_not_overhang():
    # A back 0.9 m high from x = -0.5 to -0.3 m behind that seat: the reclined head reaches back
    # to x = -0.244 m, short of it even with the one-cell margin (-0.28 m), so the thighs still
    # decide, far below the paper's release at 0.9 + 0.15 m.
    chair = _surface(lambda x, y: np.where(np.abs(x) <= 0.3, 0.45, np.where((x >= -0.5) & (x < -0.3), 0.9, np.nan)))
    h = _heights(chair, top_m=0.9)
    assert h[0, 0] == pytest.approx(0.45 - THIGH_BOTTOM + 0.05, abs=1e-6)
    assert h[0, 0] < 0.9 + 0.15 - 0.4
    # Moved 0.1 m back, the body's head is over the back: it must clear the back's top.
    h_back = _heights(chair, top_m=0.9, origin=(-0.1, 0.0))
    head_bottom = 0.665 - 0.41 * 0.27
    assert h_back[0, 0] == pytest.approx(max(0.9 - head_bottom, 0.45 - THIGH_BOTTOM) + 0.05, abs=2e-3)


def test_the_yaw_turns_the_object_under_the_body():
    # A seat only at x > 0.5 m (pose frame): at yaw 0 the body's calves are over it; at yaw π
    # (the object turned half round) the seat is behind the body, under nothing.
    ledge = _surface(lambda x, y: np.where(x > 0.5, 0.3, np.nan))
    h = _heights(ledge, top_m=0.3, yaw_count=2)
    assert h[0, 0] == pytest.approx(min(0.3 + 0.15, 0.3 - FOOT_BOTTOM + 0.05), abs=1e-3)
    assert h[1, 0] == pytest.approx(-FOOT_BOTTOM + 0.05, abs=1e-3)


def test_the_trial_is_placed_at_the_given_release_height():
    obj = box_object([0.4, 0.45, 0.45])
    pose = StablePose(np.eye(3), np.array([0.0, 0.0, 0.225]), (0, 0))
    s = Settings.preset("fast").sitting
    _, _, base = sitting.trial_placement(obj, pose, sitting.TrialSpec(0, 0, 0), s)
    assert base[2] == pytest.approx(0.45 + 0.15)
    _, _, low = sitting.trial_placement(obj, pose, sitting.TrialSpec(0, 0, 0, base_height_m=0.52), s)
    assert low[2] == 0.52 and np.array_equal(low[:2], base[:2])


def test_a_box_seat_is_released_just_above_it():
    # End to end through imagine_functional_poses' placement: the trial specs carry the heights.
    obj = box_object([0.45, 0.5, 0.45])
    pose = StablePose(np.eye(3), np.array([0.0, 0.0, 0.225]), (0, 0))
    # The box has no back: the backless-pose shortcut would skip it before any trial is placed.
    s = Settings.preset("fast").replace(sitting={"drop_height_rule": "clearance", "futility_stop": True,
                                                 "skip_backless_poses": False})
    agent = build_agent(obj.extents_m, s.agent)
    seen = []

    class _Record:
        def run(self, specs):
            seen.extend(specs)
            raise RuntimeError("stop")

    with pytest.raises(RuntimeError, match="stop"):
        sitting.imagine_functional_poses(obj, [pose], agent, s, _Record())
    zs = np.array([t.base_height_m for t in seen])
    assert len(zs) == s.sitting.yaw_count and np.all(zs <= 0.45 + 0.15 + 1e-9)
    # the thighs over the seat decide wherever the calves hang over the floor
    assert math.isclose(float(zs.min()), 0.45 - THIGH_BOTTOM + 0.05, abs_tol=0.03)
