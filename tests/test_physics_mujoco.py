"""Tests of the MuJoCo world (chair_imagination.physics.mujoco)."""

from __future__ import annotations

import hashlib
import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("mujoco")

from scipy.spatial.transform import Rotation  # noqa: E402

from chair_imagination import agent as agent_mod  # noqa: E402
from chair_imagination.physics import make_world  # noqa: E402
from chair_imagination.physics.mujoco import MujocoWorld, restitution_to_dampratio  # noqa: E402
from chair_imagination.preprocess import PreparedObject  # noqa: E402
from shapes import box_object  # noqa: E402

DT = 1.0 / 240.0
BASE_QUAT = tuple(Rotation.from_euler("xyz", agent_mod.BASE_EULER).as_quat())


def block_chair(seat=0.45, back_height=0.45, density=300.0) -> PreparedObject:
    """A seat cube with a thin backrest slab at its -x edge: two hulls (OBB-ish frame, COM origin)."""
    from scipy.spatial import ConvexHull

    def block(lo, hi):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        return c, ConvexHull(c).simplices.astype(np.int64)

    h = seat / 2
    parts = [block([-h, -h, -h], [h, h, h]), block([-h, -h, h], [-h + 0.05, h, h + back_height])]
    masses, coms, inertias = [], [], []
    for v, _ in parts:
        ext = v.max(0) - v.min(0)
        m = density * float(np.prod(ext))
        masses.append(m)
        coms.append((v.max(0) + v.min(0)) / 2)
        inertias.append(m / 12.0 * np.diag([ext[1] ** 2 + ext[2] ** 2, ext[0] ** 2 + ext[2] ** 2,
                                            ext[0] ** 2 + ext[1] ** 2]))
    M = sum(masses)
    com = sum(m * c for m, c in zip(masses, coms)) / M
    I = sum(Ic + m * (np.dot(c - com, c - com) * np.eye(3) - np.outer(c - com, c - com))
            for m, c, Ic in zip(masses, coms, inertias))
    allv = np.vstack([v for v, _ in parts])
    return PreparedObject(name="block_chair", R_obb_from_mesh=np.eye(3), t_obb_from_mesh_m=np.zeros(3),
                          extents_m=allv.max(0) - allv.min(0), vertices_obb_m=allv, faces=parts[0][1],
                          hulls=tuple(parts), mass_kg=M, com_obb_m=com, inertia_obb_kgm2=I)


@pytest.fixture(scope="module")
def agent():
    return agent_mod.build_agent([0.4, 0.45, 0.9])


def new_world(**kw) -> MujocoWorld:
    w = MujocoWorld(**kw)
    w.reset(time_step_s=DT, gravity_mps2=10.0, solver_iterations=50)
    return w


def test_make_world_gives_mujoco():
    w = make_world("mujoco")
    assert isinstance(w, MujocoWorld) and w.engine == "mujoco"
    w.close()


@pytest.mark.parametrize("motors", ["reference", "passive"])
def test_link_frames_match_forward_kinematics(agent, motors):
    rng = np.random.default_rng(3)
    configs = [agent_mod.C_PRE, agent_mod.C_KEY,
               np.r_[0.0, rng.uniform(-0.4, 0.4, len(agent_mod.JOINTS) - 1)]]
    base = np.array([0.3, -0.2, 1.5])
    with new_world() as w:
        for q in configs:
            w.reset(time_step_s=DT, gravity_mps2=10.0, solver_iterations=50)
            w.add_ground()
            a = w.add_agent(agent, base_position_m=base, base_quaternion_xyzw=BASE_QUAT, joint_positions=q,
                            motors=motors)
            pos, rot = w.link_frames(a)
            fk_pos, fk_rot = agent_mod.forward_kinematics(q, scale=agent.scale, base_position=base)
            assert pos.shape == (18, 3) and rot.shape == (18, 3, 3)
            np.testing.assert_allclose(pos, fk_pos, atol=1e-9)
            np.testing.assert_allclose(rot, fk_rot, atol=1e-9)
            np.testing.assert_allclose(w.joint_positions(a), q, atol=1e-12)
            np.testing.assert_allclose(w.agent_base_position(a), base, atol=1e-12)
            # The collision shapes sit where the kinematics puts them.
            m, d = w.model, w.data
            for gid in range(m.ngeom):
                link = w._layout.agents[a]["geom_link"][gid]
                if link < 0:
                    continue
                name = agent_mod.JOINTS[link].child
                ls = next(s for s in agent_mod.LINKS if s.name == name)
                centre = fk_pos[link] + fk_rot[link] @ (np.asarray(ls.offset) * agent.scale)
                if ls.shape == "sphere":
                    np.testing.assert_allclose(d.geom_xpos[gid], centre, atol=1e-9)
                else:  # capsule segments lie on the link's y axis through the shape centre
                    off = d.geom_xpos[gid] - centre
                    axis = fk_rot[link][:, 1]
                    np.testing.assert_allclose(off - np.dot(off, axis) * axis, 0.0, atol=1e-9)
                    np.testing.assert_allclose(d.geom_xmat[gid].reshape(3, 3)[:, 2], axis * np.sign(
                        np.dot(d.geom_xmat[gid].reshape(3, 3)[:, 2], axis)), atol=1e-9)


def test_joints_count_limits_and_motors(agent):
    with new_world() as w:
        w.add_ground()
        a = w.add_agent(agent, base_position_m=[0, 0, 1], base_quaternion_xyzw=BASE_QUAT,
                        joint_positions=agent_mod.C_PRE, motors="passive")
        assert w.joint_positions(a).shape == (18,) and w.joint_velocities(a).shape == (18,)
        assert w.joint_positions(a)[0] == 0.0
        m = w.model
        assert m.njnt == 1 + 17 and m.nu == 0  # free joint + every revolute joint
        for j, js in enumerate(agent_mod.JOINTS[1:], start=1):
            jid = m.joint(f"a{a}_{js.name}").id
            np.testing.assert_allclose(m.jnt_range[jid], [js.lower, js.upper])
            assert m.jnt_limited[jid]
            assert m.dof_damping[m.jnt_dofadr[jid]] == pytest.approx(js.damping)

    with new_world() as w:
        w.add_ground()
        q0 = agent_mod.C_PRE.copy()
        a = w.add_agent(agent, base_position_m=[0, 0, 0.6], base_quaternion_xyzw=BASE_QUAT, joint_positions=q0,
                        motors="reference")
        np.testing.assert_array_equal(w.joint_positions(a), q0)  # compiles the model
        m = w.model
        assert m.njnt == 1 + 17 - len(agent_mod.LOCKED_JOINTS)
        assert m.nu == 1 and m.actuator_forcerange[0, 1] == pytest.approx(1.0)
        w.step(240)
        q = w.joint_positions(a)
        # Locked joints keep their initial value exactly (chest_rotz stays at π/10), others move.
        np.testing.assert_array_equal(q[list(agent_mod.LOCKED_JOINTS)], q0[list(agent_mod.LOCKED_JOINTS)])
        assert np.all(w.joint_velocities(a)[list(agent_mod.LOCKED_JOINTS)] == 0.0)
        assert np.abs(q - q0).max() > 0.05
        for j, js in enumerate(agent_mod.JOINTS):
            if js.kind == "revolute":
                assert js.lower - 0.05 <= q[j] <= js.upper + 0.05


@pytest.mark.parametrize("com_offset", [(0.0, 0.0, 0.0), (0.03, -0.02, 0.05)])
def test_box_drop_comes_to_rest_flat(com_offset):
    obj = box_object(com_offset=com_offset)
    R0 = Rotation.from_euler("xyz", [0.35, 0.25, 0.0]).as_matrix()
    with new_world() as w:
        w.add_ground()
        b = w.add_object(obj, com_position_m=[0.0, 0.0, 0.5], R_world_obb=R0, restitution=0.1,
                         lateral_friction=1.0)
        w.step(720)
        p, R = w.object_pose(b)
        v, om = w.velocity(b)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert abs(R[2, 2]) > 0.9999  # the long axis is vertical: it rests on a 0.2 x 0.3 face
    # COM height = distance from the COM to the resting face.
    expected = 0.2 + np.sign(R[2, 2]) * com_offset[2]  # bottom face at OBB z = ∓0.2
    lowest = float((((obj.hulls[0][0] - obj.com_obb_m) @ R.T)[:, 2] + p[2]).min())
    assert abs(lowest) < 0.002
    assert p[2] == pytest.approx(expected, abs=0.003)
    assert np.linalg.norm(v) < 1e-3 and np.linalg.norm(om) < 1e-2


def test_restitution_mapping_bounces_about_right():
    assert restitution_to_dampratio(0.0) >= restitution_to_dampratio(0.05) >= restitution_to_dampratio(0.1)
    assert restitution_to_dampratio(0.1) > restitution_to_dampratio(0.3) > restitution_to_dampratio(0.9) > 0.0
    obj = box_object()
    rebound = {}
    for e in (0.0, 0.1, 0.4):
        with new_world() as w:
            w.add_ground()
            b = w.add_object(obj, com_position_m=[0, 0, 0.5], R_world_obb=np.eye(3), restitution=e,
                             lateral_friction=1.0)
            vz = []
            for _ in range(150):
                w.step()
                vz.append(w.velocity(b)[0][2])
            vz = np.array(vz)
            k = int(np.argmin(vz))
            rebound[e] = -vz[k:].max() / vz[k]
    assert rebound[0.0] < 0.06
    assert 0.05 < rebound[0.1] < 0.15
    assert 0.3 < rebound[0.4] < 0.5


def test_agent_dropped_on_floor_lies_down(agent):
    with new_world() as w:
        g = w.add_ground()
        a = w.add_agent(agent, base_position_m=[0, 0, 0.5], base_quaternion_xyzw=BASE_QUAT,
                        joint_positions=agent_mod.C_PRE, motors="reference")
        w.step(720)
        base = w.agent_base_position(a)
        pos, rot = w.link_frames(a)
        assert w.touches_ground(a)
        assert g != a
    radius = agent_mod.LINKS[1].radius * agent.scale
    assert base[2] < 3 * radius  # pelvis on the floor
    assert abs(rot[agent_mod.ROOT][2, 1]) < 0.7  # spine not upright


def test_object_pose_round_trip():
    obj = box_object(com_offset=(0.01, 0.02, -0.03))
    R1 = Rotation.from_euler("xyz", [0.3, -1.1, 2.0]).as_matrix()
    p1 = np.array([0.4, -0.3, 1.2])
    with new_world() as w:
        w.add_ground()
        b = w.add_object(obj, com_position_m=[0, 0, 1], R_world_obb=np.eye(3), restitution=0.1,
                         lateral_friction=1.0)
        w.set_object_pose(b, com_position_m=p1, R_world_obb=R1)  # before the model exists
        p, R = w.object_pose(b)
        np.testing.assert_allclose(p, p1, atol=1e-12)
        np.testing.assert_allclose(R, R1, atol=1e-12)
        w.step(30)
        assert np.linalg.norm(w.velocity(b)[0]) > 0.5
        R2 = Rotation.from_euler("xyz", [-0.2, 0.4, -2.5]).as_matrix()
        w.set_object_pose(b, com_position_m=p1, R_world_obb=R2)  # teleport zeroes velocity
        p, R = w.object_pose(b)
        np.testing.assert_allclose(p, p1, atol=1e-12)
        np.testing.assert_allclose(R, R2, atol=1e-12)
        v, om = w.velocity(b)
        assert np.all(v == 0) and np.all(om == 0)
        # A fixed object stays put and can be moved too.
        f = w.add_object(obj, com_position_m=[2, 0, 0.2], R_world_obb=np.eye(3), restitution=0.0,
                         lateral_friction=1.0, fixed=True)
        w.step(10)
        np.testing.assert_allclose(w.object_pose(f)[0], [2, 0, 0.2], atol=1e-12)
        w.set_object_pose(f, com_position_m=[3, 0, 0.2], R_world_obb=R1)
        np.testing.assert_allclose(w.object_pose(f)[1], R1, atol=1e-12)
        # Adding a body after stepping keeps the other body's state.
        assert w.object_pose(b)[0][2] < p1[2]


def _sitting_trial(w: MujocoWorld, agent, obj, yaw: float, dx: float = 0.0, seat=0.45):
    """The agent dropped onto the block chair's seat (facing +x, the chair's front)."""
    R = Rotation.from_euler("z", yaw).as_matrix()
    w.reset(time_step_s=DT, gravity_mps2=10.0, solver_iterations=50)
    w.add_ground()
    com = R @ obj.com_obb_m + [0.0, 0.0, seat / 2]
    b = w.add_object(obj, com_position_m=com, R_world_obb=R, restitution=0.0, lateral_friction=1.0)
    a = w.add_agent(agent, base_position_m=[dx - 0.06, 0, seat + 0.15], base_quaternion_xyzw=BASE_QUAT,
                    joint_positions=agent_mod.C_PRE)
    for _ in range(50):
        w.step(4)
        w.velocity(a), w.joint_velocities(a), w.contacts(a, b)
    pos, rot = w.link_frames(a)
    c = w.contacts(a, b)
    pts = np.vstack([c.points(k) for k in sorted(c.points_on_agent_m)] or [np.zeros((0, 3))])
    return (w.joint_positions(a), w.joint_velocities(a), pos, rot, w.object_pose(b)[0], w.object_pose(b)[1],
            w.velocity(b)[0], pts, np.array(sorted(c.points_on_agent_m)))


def test_sitting_on_a_box_contacts_and_determinism(agent):
    obj = block_chair()
    w = new_world()
    other = _sitting_trial(w, agent, obj, 0.2, dx=-0.03)  # compiles the model the others reuse
    first = _sitting_trial(w, agent, obj, 0.0)
    again = _sitting_trial(w, agent, obj, 0.0)
    fresh = _sitting_trial(new_world(), agent, obj, 0.0)
    for x, y, z in zip(first, again, fresh):
        np.testing.assert_array_equal(x, y)  # bitwise, whatever ran (or compiled the model) before
        np.testing.assert_array_equal(x, z)
    assert any(not np.array_equal(x, y) for x, y in zip(first, other))
    links = set(first[-1].tolist())
    assert {agent_mod.RIGHT_THIGH, agent_mod.LEFT_THIGH} <= links  # the thighs are on the box top
    assert links <= {0, 3, 5, 8, 11, 13, 14, 16, 17}
    c_pts = first[-2]
    assert np.all(c_pts[:, 2] > 0.45 - 0.01)  # on the seat or the backrest


def test_determinism_across_processes():
    script = textwrap.dedent("""
        import hashlib, numpy as np, sys
        sys.path.insert(0, %r)
        from test_physics_mujoco import _sitting_trial, block_chair, new_world
        from chair_imagination import agent as agent_mod
        out = _sitting_trial(new_world(), agent_mod.build_agent([0.4, 0.45, 0.9]), block_chair(), 0.0)
        h = hashlib.sha1()
        for x in out:
            h.update(np.ascontiguousarray(x).tobytes())
        print(h.hexdigest())
    """ % str(__import__("pathlib").Path(__file__).parent))
    digests = {subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                              check=True).stdout.strip() for _ in range(2)}
    assert len(digests) == 1
    h = hashlib.sha1()
    for x in _sitting_trial(new_world(), agent_mod.build_agent([0.4, 0.45, 0.9]),
                            block_chair(), 0.0):
        h.update(np.ascontiguousarray(x).tobytes())
    assert digests == {h.hexdigest()}


def test_agent_without_upper_arms_keeps_every_frame():
    from chair_imagination.settings import AgentSettings

    agent = agent_mod.build_agent([0.4, 0.45, 0.9], AgentSettings(upper_arms=False, mass_scaling="cubic"))
    q = np.r_[0.0, np.random.default_rng(5).uniform(-0.3, 0.3, 17)]
    with new_world() as w:
        w.add_ground()
        a = w.add_agent(agent, base_position_m=[0, 0, 1], base_quaternion_xyzw=BASE_QUAT, joint_positions=q,
                        motors="passive")
        pos, rot = w.link_frames(a)
        fk_pos, fk_rot = agent_mod.forward_kinematics(q, scale=agent.scale, base_position=[0, 0, 1])
        np.testing.assert_allclose(pos, fk_pos, atol=1e-9)
        np.testing.assert_allclose(rot, fk_rot, atol=1e-9)
        w.step(50)
        q1 = w.joint_positions(a)
        np.testing.assert_array_equal(q1[6:12], q[6:12])  # no arm bodies: the arm joints keep their value
        assert np.all(np.isfinite(q1))


def test_teleported_drop_equals_a_fresh_drop():
    obj = box_object(com_offset=(0.02, 0.0, -0.04))
    R_a = Rotation.from_euler("xyz", [0.6, 0.3, 0.0]).as_matrix()
    R_b = Rotation.from_euler("xyz", [-0.4, 1.2, 0.0]).as_matrix()

    def drop(w, b, R):
        w.set_object_pose(b, com_position_m=[0, 0, 0.6], R_world_obb=R)
        track = []
        for _ in range(300):
            w.step()
            track.append(np.concatenate([w.object_pose(b)[0], w.object_pose(b)[1].ravel()]))
        return np.array(track)

    def world():
        w = new_world()
        w.add_ground()
        return w, w.add_object(obj, com_position_m=[0, 0, 0.6], R_world_obb=np.eye(3), restitution=0.1,
                               lateral_friction=1.0)

    w, b = world()
    drop(w, b, R_a)
    after_a = drop(w, b, R_b)
    w2, b2 = world()
    np.testing.assert_array_equal(after_a, drop(w2, b2, R_b))


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_step_poses_records_the_same_trajectory_as_single_steps(engine):
    obj = block_chair()
    R0 = Rotation.from_euler("xyz", [0.4, 1.1, 0.0]).as_matrix()

    def fresh():
        w = make_world(engine)
        w.reset(time_step_s=DT, gravity_mps2=10.0, solver_iterations=20)
        w.add_ground()
        b = w.add_object(obj, com_position_m=[0, 0, 0.8], R_world_obb=R0, restitution=0.0, lateral_friction=0.5)
        return w, b

    w, b = fresh()
    ref = []
    for _ in range(130):
        w.step()
        ref.append(w.object_pose(b))
    w.step()  # one step more: the recorded run must leave the same state (warm start included)
    after_ref = w.object_pose(b)
    w.close()

    w, b = fresh()
    pos, rot = [], []
    for n in (1, 24, 105):  # chunks, as the drop loop records them
        p, r = w.step_poses(b, n)
        assert p.shape == (n, 3) and r.shape == (n, 3, 3)
        pos.append(p)
        rot.append(r)
    pos, rot = np.concatenate(pos), np.concatenate(rot)
    w.step()
    after = w.object_pose(b)
    w.close()
    assert np.array_equal(pos, np.array([p for p, _ in ref]))  # same simulation, bit for bit
    assert np.abs(rot - np.array([r for _, r in ref])).max() < 1e-12  # quaternion → matrix in numpy
    assert np.array_equal(after[0], after_ref[0])


def test_vectorised_quaternion_to_matrix_matches_mujoco():
    import mujoco

    from chair_imagination.physics.mujoco import _quats_to_mats

    q = np.random.default_rng(3).normal(size=(200, 4))
    q[0] = (1.0, 0.0, 0.0, 0.0)
    q[1] = (2.0, 0.0, 0.0, 0.0)  # not normalised
    want = []
    for row in q:
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, row / np.linalg.norm(row))
        want.append(R.reshape(3, 3))
    got = _quats_to_mats(q)
    assert np.abs(got - np.array(want)).max() < 1e-14
    assert np.abs(np.einsum("nij,nkj->nik", got, got) - np.eye(3)).max() < 1e-14


def test_quaternion_to_matrix_is_scipys_to_the_bit():
    # The settle test sums per-step changes of these matrices: the same bits as the scipy
    # conversion used before keep every recorded verdict reproducible.
    from scipy.spatial.transform import Rotation

    from chair_imagination.physics.mujoco import _quats_to_mats

    q = np.random.default_rng(4).normal(size=(5000, 4))
    q[:100] *= 1e-3
    assert np.array_equal(_quats_to_mats(q), Rotation.from_quat(q, scalar_first=True).as_matrix())


def test_joint_rotation_is_scipys_to_the_bit():
    # Every trial's recorded link frames go through it; the same bits as scipy keep recorded
    # verdicts reproducible.
    from scipy.spatial.transform import Rotation

    from chair_imagination import agent as agent_mod
    from chair_imagination.physics.mujoco.model import _axis_rot

    rng = np.random.default_rng(6)
    angles = np.concatenate([rng.uniform(-4.0, 4.0, 300), rng.uniform(-2e-3, 2e-3, 100), [0.0, 1e-3, -1e-3]])
    for axis in {tuple(j.axis) for j in agent_mod.JOINTS} | {(0.6, 0.0, 0.8)}:
        for a in angles:
            want = Rotation.from_rotvec(np.asarray(axis, float) * a).as_matrix()
            assert np.array_equal(_axis_rot(axis, float(a)), want), (axis, a)
            assert np.array_equal(_axis_rot(axis, np.float64(a)), want), (axis, a)


@pytest.mark.parametrize("upper_arms", [True, False])
def test_scored_axes_are_the_link_frames_axes(upper_arms):
    from chair_imagination.physics import World
    from chair_imagination.settings import AgentSettings

    agent = agent_mod.build_agent([0.4, 0.45, 0.9], AgentSettings(upper_arms=upper_arms))
    obj = block_chair()
    with new_world() as w:
        w.add_ground()
        b = w.add_object(obj, com_position_m=obj.com_obb_m + [0.0, 0.0, 0.225], R_world_obb=np.eye(3),
                         restitution=0.0, lateral_friction=1.0)
        a = w.add_agent(agent, base_position_m=[0.3, 0.1, 0.8], base_quaternion_xyzw=BASE_QUAT,
                        joint_positions=agent_mod.C_PRE)
        for _ in range(4):
            w.step(37)
            fast = w.scored_axes(a)
            generic = World.scored_axes(w, a)  # the engine-independent definition
            np.testing.assert_allclose(fast, generic, atol=1e-12)
            np.testing.assert_allclose(np.linalg.norm(fast, axis=1), 1.0, atol=1e-9)
        assert b != a


def test_contact_margin_counts_near_points_without_changing_the_motion(agent):
    """With a margin, contacts a few millimetres apart are reported but do not act: about the
    same motion (the convex collider rounds differently with a margin: the knees end 1.4°
    apart after 200 steps here), at least as many points, none farther than the margin."""
    obj = block_chair()
    plain = _sitting_trial(new_world(), agent, obj, 0.0)
    near = _sitting_trial(MujocoWorld(contact_margin_m=0.005), agent, obj, 0.0)
    np.testing.assert_allclose(near[0], plain[0], atol=0.05)  # joint angles (rad)
    np.testing.assert_allclose(near[2], plain[2], atol=0.01)  # link positions (m)
    assert len(near[-2]) >= len(plain[-2])
    assert len(near[-2]) > 0
    w = MujocoWorld(contact_margin_m=0.005)
    _sitting_trial(w, agent, obj, 0.0)
    d = w.data
    dist = d.contact.dist[:d.ncon]
    assert np.any((dist > 0) & (dist <= 0.005))  # a point near, not touching, is there


@pytest.mark.parametrize("engine", ["mujoco", "pybullet"])
def test_contact_pushes_point_from_the_object_into_the_agent(agent, engine):
    """Each contact's push is a unit normal along which the object pushes the agent: up under
    the thighs on the seat, forward (+x, the way the body faces) from the backrest at -x."""
    pytest.importorskip(engine)
    obj = block_chair()
    w = make_world(engine)
    w.reset(time_step_s=DT, gravity_mps2=10.0, solver_iterations=50)
    w.add_ground()
    b = w.add_object(obj, com_position_m=obj.com_obb_m + [0.0, 0.0, 0.225], R_world_obb=np.eye(3),
                     restitution=0.0, lateral_friction=1.0)
    a = w.add_agent(agent, base_position_m=[-0.06, 0, 0.6], base_quaternion_xyzw=BASE_QUAT,
                    joint_positions=agent_mod.C_PRE)
    w.step(400)
    c = w.contacts(a, b)
    for k in (agent_mod.RIGHT_THIGH, agent_mod.LEFT_THIGH):
        assert c.count(k) > 0 and c.pushes(k).shape == c.points(k).shape
        np.testing.assert_allclose(np.linalg.norm(c.pushes(k), axis=1), 1.0, atol=1e-6)
        on_seat = c.points(k)[:, 2] < 0.46
        assert on_seat.any() and np.all(c.pushes(k)[on_seat, 2] > 0.9)
    pts = np.vstack([c.points(k) for k in c.points_on_agent_m])
    push = np.vstack([c.pushes(k) for k in c.points_on_agent_m])
    at_back = pts[:, 0] < -0.225 + 0.05 + 0.005   # the backrest's front face is at x = -0.175
    at_back &= pts[:, 2] > 0.47
    assert at_back.any()
    assert np.all(push[at_back, 0] > 0.9)
