"""The articulated human body: structure, limits, configurations, scaling, URDF."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from chair_imagination import agent as A
from chair_imagination.settings import AgentSettings


def test_nine_links_eighteen_joints():
    physical = [l for l in A.LINKS if l.shape != "none"]
    assert len(physical) == 9
    assert len(A.JOINTS) == 18 and A.JOINTS[0].kind == "fixed"
    assert sum(j.kind == "revolute" for j in A.JOINTS) == 17
    assert A.LINK_NAMES[A.HEAD] == "neck" and A.LINK_NAMES[A.CHEST] == "chest"
    assert A.LINK_NAMES[A.RIGHT_THIGH] == "right_hip" and A.LINK_NAMES[A.LEFT_THIGH] == "left_hip"
    assert A.LINK_NAMES[A.LEFT_UPPER_ARM] == "left_shoulder"


def test_limits_contain_both_configurations():
    for q in (A.C_PRE, A.C_KEY):
        for j, qi in zip(A.JOINTS[1:], q[1:]):
            assert j.lower - 1e-9 <= qi <= j.upper + 1e-9, j.name


def test_total_mass_fixed_at_every_scale_by_default():
    small = A.build_agent([0.05, 0.1, 0.2])
    large = A.build_agent([1.0, 2.0, 3.0])
    assert small.scale == pytest.approx(0.125) and large.scale == pytest.approx(0.36)
    assert small.total_mass_kg == pytest.approx(64.0001) == large.total_mass_kg
    cubic = A.build_agent([1.0, 2.0, 3.0], AgentSettings(mass_scaling="cubic"))
    assert cubic.total_mass_kg == pytest.approx(64.0001 * (0.36 / 0.22) ** 3, rel=1e-6)


@pytest.mark.parametrize("mid, scale", [(0.6, 0.22), (0.4, 0.14), (0.85, 0.32), (0.1, 0.125), (1.5, 0.36)])
def test_scale_formula(mid, scale):
    assert A.agent_scale([0.1, mid, 3.0]) == pytest.approx(scale)


def test_standing_height_and_presit_extent():
    pts = A.shape_points(np.zeros(18), scale=1.0)
    assert np.ptp(pts[:, 2]) == pytest.approx(6.2574, abs=2e-3)  # method sheet: 6.2574 units
    pts = A.shape_points(A.C_PRE, scale=1.0)
    assert pts[:, 2].max() == pytest.approx(2.872, abs=1e-3)


def test_standing_hip_height_is_hip_joints_above_the_soles():
    pos, _ = A.forward_kinematics(np.zeros(18))
    pts = A.shape_points(np.zeros(18), scale=1.0)
    unit = pos[A.RIGHT_THIGH][2] - pts[:, 2].min()  # the thigh's frame sits at the hip joint
    assert unit == pytest.approx(1.686184 + 0.80 + 0.62 + 0.20)  # thigh, calf offset, half length, radius
    body = A.build_agent([0.5, 0.5, 0.9], AgentSettings(scaling="fixed", scale_at_ref=0.27))
    assert body.standing_hip_height_m == pytest.approx(0.27 * unit)


def test_presets_sit_no_higher_than_their_fixed_bodys_hips():
    from chair_imagination import Settings

    for name in ("fast", "faithful"):
        s = Settings.preset(name)
        body = A.build_agent([0.5, 0.5, 0.9], s.agent)
        assert s.agent.scaling == "fixed"
        assert s.affordance.H_max_m == pytest.approx(body.standing_hip_height_m, abs=0.005)
    assert Settings().affordance.H_max_m == 1.3  # the paper's


def test_presit_thighs_forward_and_horizontal():
    _, rot = A.forward_kinematics(A.C_PRE)
    thigh_dir = -rot[A.RIGHT_THIGH][:, 1]  # the thigh hangs along its -y axis
    np.testing.assert_allclose(thigh_dir, [1, 0, 0], atol=1e-9)
    calf_dir = -rot[A.RIGHT_CALF][:, 1]
    np.testing.assert_allclose(calf_dir, [math.sqrt(0.5), 0, -math.sqrt(0.5)], atol=1e-9)


def test_urdf_is_scaled_and_complete():
    m = A.build_agent([0.5, 0.6, 0.9])
    root = ET.fromstring(m.urdf)
    assert len(root.findall("link")) == len(A.LINKS)
    joints = root.findall("joint")
    assert [j.get("name") for j in joints] == list(A.JOINT_NAMES)
    sphere = root.find("link[@name='chest']/collision/geometry/sphere")
    assert float(sphere.get("radius")) == pytest.approx(0.44 * 0.22)
    knee = root.find("joint[@name='left_knee']/limit")
    assert float(knee.get("lower")) == pytest.approx(-2.09)
    no_arms = A.build_agent([0.5, 0.6, 0.9], AgentSettings(upper_arms=False))
    assert no_arms.urdf.count("<capsule") == 4


def test_capsule_inertia_limits():
    # a capsule of zero length is a sphere
    np.testing.assert_allclose(A._capsule_inertia(2.0, 0.5, 0.0), 0.4 * 2.0 * 0.25 * np.ones(3))


def test_pelvis_floor_height_and_thigh_radius_follow_the_body_scale():
    from chair_imagination.agent import AgentModel
    from chair_imagination.settings import AgentSettings

    for scale in (0.2, 0.27):
        m = AgentModel(scale=scale, link_masses_kg=(1.0,) * 18, settings=AgentSettings())
        # pelvis sphere radius 0.36 and its centre 0.28 from the base frame (unit body)
        assert abs(m.pelvis_floor_height_m - scale * (0.36 + 0.28)) < 1e-12
        assert abs(m.thigh_radius_m - scale * 0.22) < 1e-12
