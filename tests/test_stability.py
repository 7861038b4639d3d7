"""Pure parts of stable pose imagination: grid, rotation metrics, settle and equivalence tests."""

import math

import numpy as np
import pytest

from chair_imagination import stability as st
from chair_imagination.settings import StabilitySettings

S = StabilitySettings()


def test_paper_grid_has_400_orientations_of_18_degrees():
    grid = st.orientation_grid(math.pi / 10)
    assert len(grid) == 400
    rolls = sorted({g[2] for g in grid})
    assert rolls[1] - rolls[0] == pytest.approx(math.pi / 10)
    assert max(rolls) < 2 * math.pi


def test_euler_folding_keeps_one_of_each_twin():
    full = st.orientation_grid(math.pi / 10)
    folded = st.orientation_grid(math.pi / 10, fold_euler_symmetry=True)
    assert len(folded) == 200
    kept = {(i, j) for i, j, _, _ in folded}
    for i, j, a, b in full:
        if (i, j) in kept:
            continue
        # its twin (α − π, π − β) is kept and is the same orientation up to a yaw of π
        twin = (i - 10, (10 - j) % 20)
        assert twin in kept
        R = st.R_from_euler(a, b)
        R_twin = st.R_from_euler(a - math.pi, math.pi - b)
        np.testing.assert_allclose(R, st.R_from_euler(0, 0, math.pi) @ R_twin, atol=1e-12)


def test_rotation_change_metrics():
    R0 = np.eye(3)
    R1 = st.R_from_euler(0.0, 0.0, 0.1)
    assert st.rotation_change(R0, R1, "angle") == pytest.approx(0.1)
    # Frobenius size of a rotation by θ: 2√2 sin(θ/2)
    assert st.rotation_change(R0, R1, "frobenius") == pytest.approx(2 * math.sqrt(2) * math.sin(0.05))


def test_settle_test():
    n = S.window_steps + 1
    still_p = np.zeros((n, 3))
    still_R = np.repeat(np.eye(3)[None], n, axis=0)
    assert st.is_settled(still_p, still_R, S)
    creeping = still_p.copy()
    creeping[:, 0] = np.linspace(0, 0.02, n)  # 2 cm over the window > 1 cm
    assert not st.is_settled(creeping, still_R, S)
    turning = np.array([st.R_from_euler(0, 0, a) for a in np.linspace(0, 0.02, n)])  # 0.02 rad > 0.01
    assert not st.is_settled(still_p, turning, S)


def test_equivalence_up_to_yaw_and_height():
    R = st.R_from_euler(0.3, 0.2, 0.0)
    yawed = st.R_from_euler(0, 0, 1.3) @ R
    tilted = st.R_from_euler(0.3 + 0.2, 0.2, 0.0)
    for kind in ("paper", "reference", "up_vector"):
        s = StabilitySettings(equivalence=kind)
        assert st.equivalent(R, 0.4, yawed, 0.41, s), kind
        assert not st.equivalent(R, 0.4, yawed, 0.50, s), kind  # 10 cm higher
        assert not st.equivalent(R, 0.4, tilted, 0.40, s), kind


def test_paper_equivalence_is_singular_at_pitch_90():
    # Lying with the body x axis vertical (pitch π/2): two yaws of the same pose.
    R = st.R_from_euler(0.0, math.pi / 2 - 1e-9, 0.0)
    yawed = st.R_from_euler(0, 0, 1.0) @ R
    assert not st.equivalent(R, 0.2, yawed, 0.2, StabilitySettings(equivalence="paper"))
    assert st.equivalent(R, 0.2, yawed, 0.2, StabilitySettings(equivalence="up_vector"))
    assert st.equivalent(R, 0.2, yawed, 0.2, StabilitySettings(equivalence="reference"))


def test_deduplicate_keeps_first_in_grid_order_and_counts():
    R = st.R_from_euler(0.0, 0.0, 0.0)
    drops = [
        st.DropResult((0, 0), R, np.array([0, 0, 0.4]), True, 1000),
        st.DropResult((0, 1), st.R_from_euler(0, 0, 2.0) @ R, np.array([1, 0, 0.4]), True, 1000),
        st.DropResult((0, 2), st.R_from_euler(math.pi / 2, 0, 0), np.array([0, 0, 0.2]), True, 1000),
        st.DropResult((0, 3), R, np.array([0, 0, 0.4]), False, 1000),  # not stable: ignored
    ]
    poses = st.deduplicate(drops, S)
    assert [p.grid_index for p in poses] == [(0, 0), (0, 2)]
    assert [p.n_drops for p in poses] == [2, 1]
    np.testing.assert_allclose(poses[0].up_in_obb, [0, 0, 1])


def _reference_drop(world, body, obj, roll, pitch, s):
    """The drop as the paper states it, one step and one pose read at a time."""
    from collections import deque

    R0 = st.R_from_euler(roll, pitch, 0.0)
    world.set_object_pose(body, com_position_m=st.release_position(obj, R0, s.drop_clearance_m), R_world_obb=R0)
    inc, prev = deque(maxlen=s.window_steps), None
    for step in range(1, s.max_steps + 1):
        world.step()
        p, R = world.object_pose(body)
        if prev is not None:
            inc.append((float(np.linalg.norm(p - prev[0])), st.rotation_change(prev[1], R, s.rotation_metric)))
        prev = (p, R)
        if s.early_stop and step % 4 == 0 and len(inc) == s.window_steps and st._calm(inc, s):
            return True, step, p
    return len(inc) == s.window_steps and st._calm(inc, s), s.max_steps, p


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
@pytest.mark.parametrize("early_stop", [True, False])
def test_recorded_drop_equals_the_step_by_step_drop(engine, early_stop):
    pytest.importorskip(engine if engine == "mujoco" else "pybullet")
    from test_physics_mujoco import block_chair

    from chair_imagination.physics import make_world

    s = StabilitySettings(early_stop=early_stop, solver_iterations=20, max_steps=600 if early_stop else 300)
    obj = block_chair()
    w = make_world(engine)
    w.reset(time_step_s=s.time_step_s, gravity_mps2=s.gravity_mps2, solver_iterations=s.solver_iterations)
    w.add_ground()
    body = w.add_object(obj, com_position_m=[0, 0, 1.0], R_world_obb=np.eye(3), restitution=s.restitution,
                        lateral_friction=s.lateral_friction)
    for roll, pitch in [(0.0, 0.0), (0.6, 1.3), (2.2, 0.3), (math.pi, 0.5)]:
        want = _reference_drop(w, body, obj, roll, pitch, s)
        got = st.drop(w, body, obj, roll, pitch, s)
        assert (got.stable, got.steps) == want[:2]
        assert np.array_equal(got.com_position_m, want[2])
    w.close()


def test_resting_orientations_of_a_box_are_its_six_faces_largest_first():
    from shapes import box_object

    obj = box_object(extents=(0.2, 0.3, 0.4))
    rest = st.resting_orientations(obj, 8)
    assert len(rest) == 6
    heights = sorted(round(z, 6) for _, z in rest)
    assert heights == [0.1, 0.1, 0.15, 0.15, 0.2, 0.2]  # the COM above each face: half an extent
    R0, z0 = rest[0]
    assert z0 == pytest.approx(0.1)  # the most likely: on a 0.3 × 0.4 face, x vertical
    assert abs(R0[2, 0]) == pytest.approx(1.0)
    assert st.resting_orientations(obj, 0) == []


def test_an_object_set_down_at_rest_stays_in_its_pose():
    pytest.importorskip("mujoco")
    from shapes import box_object

    from chair_imagination.physics import make_world

    s = StabilitySettings(early_stop=True, solver_iterations=20)
    obj = box_object(extents=(0.2, 0.3, 0.4))
    w = make_world("mujoco")
    w.reset(time_step_s=s.time_step_s, gravity_mps2=s.gravity_mps2, solver_iterations=s.solver_iterations)
    w.add_ground()
    body = w.add_object(obj, com_position_m=[0, 0, 1.0], R_world_obb=np.eye(3), restitution=s.restitution,
                        lateral_friction=s.lateral_friction)
    for R, z in st.resting_orientations(obj, 6):
        d = st.settle_from_rest(w, body, R, z, s, (-1, 0))
        assert d.stable and d.grid_index == (-1, 0)
        assert d.R_world_obb[2] @ R[2] > 0.999  # the same up axis: it did not tip
        assert d.com_position_m[2] == pytest.approx(z, abs=0.005)
    w.close()
