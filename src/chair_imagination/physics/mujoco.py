"""MuJoCo implementation of :class:`~chair_imagination.physics.World`.

MuJoCo simulates a *compiled* model, so a :class:`MujocoWorld` records what ``add_ground``,
``add_object`` and ``add_agent`` ask for and compiles the model (``mujoco.MjSpec``) the first
time it is stepped or read; compiled models are cached per world, keyed by everything but the
initial poses, so the trials of a pose compile once and every later ``reset`` is an
``mj_resetData``.  Semantics follow :class:`~chair_imagination.physics.bullet.BulletWorld`:

* an object is one body in the OBB frame moved to its COM (``qpos`` = COM, R_world_obb), full
  inertia, one mesh geom per convex hull; ``fixed=True`` makes a mocap body;
* the agent is one body per physical link, the helper links of 2- and 3-DOF joints folded into
  extra hinges; the reference's locked joints are removed and folded into the body frames, its
  sprung joint is a force-limited position actuator;
* friction as pybullet's pair products (explicit object–ground pairs, priorities against the
  agent), sliding friction only, an elliptic cone against static creep;
* restitution through the contact damping ratio, interpolated in a table measured here;
* each thigh is ``thigh_segments`` capsules whose union is the thigh, so a line contact gives as
  many points as pybullet's manifold;
* bitwise-deterministic: models compile at a canonical pose and a reset world starts from the
  state of a fresh one.

Why each of these, with the measurements: docs/design.md, "The MuJoCo world".
"""

from __future__ import annotations

import hashlib
import math

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from . import Contacts, World
from .. import agent as agent_mod

__all__ = ["MujocoWorld", "restitution_to_dampratio"]

#: Contact time constant (s) of every contact (MuJoCo's default; ≥ 2 time steps at 240 Hz).
CONTACT_TIMECONST_S = 0.02
#: Friction-to-normal impedance ratio with the elliptic cone (stiff static friction, no creep).
IMPRATIO = 10.0
#: Sprung joint servo (see the module docstring): gain, damping, force limit.
SPRING_KP = 120.0
SPRING_KV = 5.0
SPRING_FORCE_NM = 1.0

# Collision bits: dynamic contact iff (contype_a & conaffinity_b) or (contype_b & conaffinity_a).
# ground–agent and object–agent collide, agent–agent and object–ground do not (the latter are
# explicit pairs), object–object do.
_GROUND_BITS = (1, 4)
_OBJECT_BITS = (2, 6)
_AGENT_BITS = (4, 3)



#: Measured restitution of MuJoCo's soft contact (default solimp, time constant 0.02 s, 240 Hz)
#: against its damping ratio: a box dropped flat from 0.05, 0.3 and 1 m (impact 1–4.5 m/s), mean
#: rebound/impact speed.  Lower ratios (stiffer springs) are unstable at this time step.
_DAMPRATIO_TABLE = ((0.2, 0.546), (0.3, 0.413), (0.5, 0.258), (0.59, 0.216), (0.7, 0.177),
                    (1.0, 0.110), (1.1, 0.096), (1.5, 0.059), (2.0, 0.037))
#: Damping ratio used for restitution 0 (the measured rebound is then 0.04; pybullet's
#: "inelastic" contact rebounds by 0.02–0.04 in the same test).
INELASTIC_DAMPRATIO = 2.0


def restitution_to_dampratio(e: float) -> float:
    """Contact damping ratio ζ (``solref[1]``) that gives a coefficient of restitution ``e``.

    Interpolated (log e, linear ζ) in :data:`_DAMPRATIO_TABLE`; clipped to the table's range
    (e ≥ 0.55 → ζ = 0.2), e ≤ 0 → :data:`INELASTIC_DAMPRATIO`.
    """
    e = float(e)
    if e <= 0.0:
        return INELASTIC_DAMPRATIO
    z = np.array([t[0] for t in _DAMPRATIO_TABLE])
    le = np.log([t[1] for t in _DAMPRATIO_TABLE])
    x = math.log(e)
    # np.interp needs increasing x: log e decreases along the table.
    return float(np.interp(x, le[::-1], z[::-1], left=z[-1], right=z[0]))


def _set_damping(joint, value: float) -> None:
    """Linear joint damping (MuJoCo 4 takes a 3-vector of polynomial coefficients, 3.x a scalar)."""
    try:
        joint.damping = [value, 0.0, 0.0]
    except TypeError:
        joint.damping = value


def _multiccd_options(opt) -> None:
    """Multi-point convex collisions (several contacts per face contact): default since MuJoCo 4
    (a disable flag), an enable flag before.  One point per pair would make every thigh count
    as one contact point."""
    enable = getattr(mujoco.mjtEnableBit, "mjENBL_MULTICCD", None)
    if enable is not None:
        opt.enableflags |= int(enable)
    disable = getattr(mujoco.mjtDisableBit, "mjDSBL_MULTICCD", None)
    if disable is not None:
        opt.disableflags &= ~int(disable)


# ---------------------------------------------------------------------- small rotations
#: Rows and columns of xmat that hold the scored link axes (agent.SCORED_LINKS).
_SCORED_ROWS = np.arange(len(agent_mod.SCORED_LINKS))
_SCORED_AXES = np.array([axis for _, axis in agent_mod.SCORED_LINKS], np.int64)


def _quats_to_mats(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of quaternions (n, 4) in MuJoCo's (w, x, y, z) order,
    normalised first (as ``mju_quat2Mat``).  Vectorised: the drop loop converts every recorded
    step."""
    return Rotation.from_quat(quat_wxyz, scalar_first=True).as_matrix()


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, float).reshape(9))
    return q


def _axis_rot(axis, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` rad about a unit ``axis`` (3,)."""
    return Rotation.from_rotvec(np.asarray(axis, float) * angle).as_matrix()


def _combine_inertia(parts):
    """Mass, COM and inertia about the COM of rigidly joined parts [(m, c (3,), I (3, 3))]."""
    M = sum(m for m, _, _ in parts)
    com = sum(m * np.asarray(c, float) for m, c, _ in parts) / M
    I = np.zeros((3, 3))
    for m, c, Ic in parts:
        d = np.asarray(c, float) - com
        I += Ic + m * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    return M, com, I


# ---------------------------------------------------------------------- the agent's layout
def _agent_groups():
    """Physical links and, for each, the chain of joints from its physical parent.

    Returns a list of (link index in LINKS, parent group index or -1, [joint indices]) in
    topological order; the root group (the ``root`` link, fixed to ``base``) comes first.
    """
    link_index = {spec.name: i for i, spec in enumerate(agent_mod.LINKS)}
    parent_joint = {j.child: k for k, j in enumerate(agent_mod.JOINTS)}

    def helper(name):
        spec = agent_mod.LINKS[link_index[name]]
        return spec.shape == "none" and spec.mass_kg == 0.0

    groups = []
    group_of_link = {}
    for k, j in enumerate(agent_mod.JOINTS):
        child = j.child
        if helper(child):
            continue
        chain = [k]
        up = j.parent
        while helper(up):
            kk = parent_joint[up]
            chain.insert(0, kk)
            up = agent_mod.JOINTS[kk].parent
        if k == 0:
            parent = -1
        else:
            parent = group_of_link[up]
        for kk in chain[1:]:
            if any(agent_mod.JOINTS[kk].origin):
                raise ValueError("helper-joint chains with offsets are not supported")
        group_of_link[child] = len(groups)
        groups.append((link_index[child], parent, chain))
    return groups


_GROUPS = _agent_groups()


def _agent_key(agent, motors: str, q: np.ndarray, joint_friction: bool):
    s = agent.settings
    locked = agent_mod.locked_joints(motors)
    return ("agent", float(agent.scale), tuple(float(m) for m in agent.link_masses_kg),
            bool(s.upper_arms), float(s.lateral_friction), float(s.restitution), motors,
            tuple(float(q[j]) for j in locked), bool(joint_friction))


# ---------------------------------------------------------------------- the world
class _Layout:
    """Where each handle's state lives in a compiled model."""

    def __init__(self):
        self.ground_geom = -1
        self.objects = {}   # handle -> dict(body, qadr, vadr, mocap)
        self.agents = {}    # handle -> dict(...)


class MujocoWorld(World):
    """A MuJoCo world (one model and data at a time, compiled lazily)."""

    engine = "mujoco"

    def __init__(self, *, joint_friction: bool = False, thigh_segments: int = 2,
                 elliptic_cone: bool = True, contact_margin_m: float = 0.0) -> None:
        self.joint_friction = bool(joint_friction)
        self.elliptic_cone = bool(elliptic_cone)
        #: Agent contacts are reported up to this distance (they act only when touching: MuJoCo's
        #: margin with an equal gap), as pybullet's manifold reports points a little apart.
        self.contact_margin_m = float(contact_margin_m)
        n = max(1, int(thigh_segments))
        #: Collision capsules per link (agent link index -> count); the union is the link's capsule.
        self.capsule_segments = {agent_mod.RIGHT_THIGH: n, agent_mod.LEFT_THIGH: n}
        self._cache: dict = {}
        self._rollout = None  # mujoco.rollout.Rollout, made on first use
        self._opts = dict(time_step_s=1.0 / 240.0, gravity=(0.0, 0.0, -10.0), iterations=50)
        self._clear()

    def _clear(self) -> None:
        self._ground = None          # (handle, friction)
        self._objects: dict = {}     # handle -> request dict
        self._agents: dict = {}      # handle -> request dict
        self._order: list = []       # handles in creation order
        self._next = 0
        self.model = None
        self.data = None
        self._layout = None
        self._kin_time = None

    # ------------------------------------------------------------------ world
    def reset(self, *, time_step_s: float, gravity_mps2: float, solver_iterations: int) -> None:
        self._clear()
        self._opts = dict(time_step_s=float(time_step_s), gravity=(0.0, 0.0, -float(gravity_mps2)),
                          iterations=int(solver_iterations))

    def set_gravity(self, gravity_mps2_xyz) -> None:
        g = tuple(float(x) for x in gravity_mps2_xyz)
        self._opts["gravity"] = g
        if self.model is not None:
            self.model.opt.gravity[:] = g

    def add_ground(self, *, lateral_friction: float = 1.0) -> int:
        h = self._new_handle()
        self._ground = (h, float(lateral_friction))
        self._invalidate()
        return h

    def add_object(self, obj, *, com_position_m, R_world_obb, restitution: float,
                   lateral_friction: float, fixed: bool = False) -> int:
        h = self._new_handle()
        self._objects[h] = dict(obj=obj, hash=self._object_hash(obj), fixed=bool(fixed),
                                restitution=float(restitution), friction=float(lateral_friction),
                                pos=np.array(com_position_m, float), R=np.array(R_world_obb, float))
        self._invalidate()
        return h

    def add_agent(self, agent, *, base_position_m, base_quaternion_xyzw, joint_positions,
                  motors: str = "reference") -> int:
        agent_mod.locked_joints(motors)  # raises ValueError naming the modes
        h = self._new_handle()
        x, y, z, w = (float(v) for v in base_quaternion_xyzw)
        q = np.array(joint_positions, float)
        if q.shape != (len(agent_mod.JOINTS),):
            raise ValueError(f"joint_positions must have {len(agent_mod.JOINTS)} entries")
        self._agents[h] = dict(agent=agent, motors=motors, q=q,
                               pos=np.array(base_position_m, float),
                               quat=np.array([w, x, y, z]) / math.sqrt(w * w + x * x + y * y + z * z))
        self._invalidate()
        return h

    def set_object_pose(self, body: int, *, com_position_m, R_world_obb) -> None:
        req = self._objects[body]
        pos = np.array(com_position_m, float)
        R = np.array(R_world_obb, float)
        if self.data is None:
            req["pos"], req["R"] = pos, R
            return
        o = self._layout.objects[body]
        d = self.data
        if o["mocap"] >= 0:
            d.mocap_pos[o["mocap"]] = pos
            d.mocap_quat[o["mocap"]] = _quat_wxyz(R)
        else:
            d.qpos[o["qadr"]:o["qadr"] + 3] = pos
            d.qpos[o["qadr"] + 3:o["qadr"] + 7] = _quat_wxyz(R)
            d.qvel[o["vadr"]:o["vadr"] + 6] = 0.0
        # The solver's warm start is the only other state a step carries over: clear it, so a
        # teleported drop runs exactly as in a fresh world (drops do not influence one another).
        d.qacc_warmstart[:] = 0.0
        self._kin_time = None

    def step(self, n: int = 1) -> None:
        self._ensure()
        n = int(n)
        if n > 0:
            mujoco.mj_step(self.model, self.data, nstep=n)
            self._kin_time = None

    def step_poses(self, body: int, n: int):
        """:meth:`World.step_poses` through ``mujoco.rollout``: the steps and the recording run
        in C.  Bitwise the same trajectory as ``n`` calls of ``step`` (the rollout starts from
        the data's full physics state and warm start, and leaves the data at its last step,
        warm start included: measured on a dev chair's drop)."""
        self._ensure()
        o = self._layout.objects[body]
        n = int(n)
        if o["mocap"] >= 0 or n <= 0:
            return super().step_poses(body, n)
        from mujoco import rollout

        m, d = self.model, self.data
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        nstate = mujoco.mj_stateSize(m, spec)
        state0 = np.empty((1, nstate))
        mujoco.mj_getState(m, d, state0[0], spec)
        if self._rollout is None:
            self._rollout = rollout.Rollout(nthread=0)
        # Shapes are right by construction: skip the wrapper's checks and tiling (a drop makes
        # about ten of these calls, and the checks cost more than the 24 steps they record).
        states = np.empty((1, n, nstate))
        self._rollout.rollout([m], [d], state0, skip_checks=True, nstep=n,
                              control_spec=mujoco.mjtState.mjSTATE_CTRL.value,
                              initial_warmstart=d.qacc_warmstart.reshape(1, -1).copy(), state=states,
                              sensordata=np.empty((1, n, m.nsensordata)))
        self._kin_time = None
        # The full physics state starts with the time, then qpos (mjtState's bit order).
        q = states[0, :, 1 + o["qadr"]:1 + o["qadr"] + 7]
        return q[:, :3].copy(), _quats_to_mats(q[:, 3:7])

    # ------------------------------------------------------------------ reads
    def object_pose(self, body: int):
        self._ensure()
        o = self._layout.objects[body]
        d = self.data
        if o["mocap"] >= 0:
            pos = d.mocap_pos[o["mocap"]].copy()
            quat = d.mocap_quat[o["mocap"]]
        else:
            pos = d.qpos[o["qadr"]:o["qadr"] + 3].copy()
            quat = d.qpos[o["qadr"] + 3:o["qadr"] + 7]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, quat / np.linalg.norm(quat))
        return pos, R.reshape(3, 3)

    def velocity(self, body: int):
        self._ensure()
        rec = self._layout.objects.get(body) or self._layout.agents.get(body)
        if rec is None:
            raise KeyError(f"no body {body}")
        if rec.get("mocap", -1) >= 0:
            return np.zeros(3), np.zeros(3)
        d = self.data
        v = d.qvel[rec["vadr"]:rec["vadr"] + 6]
        quat = d.qpos[rec["qadr"] + 3:rec["qadr"] + 7]
        w_world = np.zeros(3)
        mujoco.mju_rotVecQuat(w_world, v[3:6], quat / np.linalg.norm(quat))  # local -> world
        return v[:3].copy(), w_world

    def settle_speeds(self, agent: int, obj: int, joints):
        # One read of qvel (the per-step check of every sitting trial).  A free joint's angular
        # velocity is in the body frame; its norm is the world-frame angular speed.
        self._ensure()
        a = self._layout.agents[agent]
        o = self._layout.objects[obj]
        qvel = self.data.qvel
        # The qvel addresses of the watched joints depend only on this agent's layout (locked
        # joints have none: they read rate 0).
        key = joints if isinstance(joints, tuple) else tuple(int(j) for j in joints)
        idx = a.setdefault("_settle_idx", {}).get(key)
        if idx is None:
            vadr = dict(zip((int(j) for j in a["hinge_joints"]), (int(v) for v in a["hinge_vadr"])))
            idx = np.array([vadr[j] for j in key if j in vadr], int)
            a["_settle_idx"][key] = idx
        v_a = qvel[a["vadr"]:a["vadr"] + 3]
        if o["mocap"] >= 0:
            v_o = w_o = 0.0
        else:
            v = qvel[o["vadr"]:o["vadr"] + 6]
            v_o = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
            w_o = math.sqrt(v[3] * v[3] + v[4] * v[4] + v[5] * v[5])
        q = float(np.abs(qvel[idx]).max()) if idx.size else 0.0
        return math.sqrt(v_a[0] * v_a[0] + v_a[1] * v_a[1] + v_a[2] * v_a[2]), v_o, w_o, q

    def agent_base_position(self, agent: int) -> np.ndarray:
        self._ensure()
        a = self._layout.agents[agent]
        return self.data.qpos[a["qadr"]:a["qadr"] + 3].copy()

    def joint_positions(self, agent: int) -> np.ndarray:
        self._ensure()
        a = self._layout.agents[agent]
        q = a["q_const"].copy()
        q[a["hinge_joints"]] = self.data.qpos[a["hinge_qadr"]]
        return q

    def joint_velocities(self, agent: int) -> np.ndarray:
        self._ensure()
        a = self._layout.agents[agent]
        qd = np.zeros(len(agent_mod.JOINTS))
        qd[a["hinge_joints"]] = self.data.qvel[a["hinge_vadr"]]
        return qd

    def link_frames(self, agent: int):
        self._kinematics()
        a = self._layout.agents[agent]
        d = self.data
        q = self.joint_positions(agent)
        n = len(agent_mod.JOINTS)
        pos = np.zeros((n, 3))
        rot = np.zeros((n, 3, 3))
        k_scale = a["scale"]
        frames = {}  # group index -> (position, rotation) of its link
        for gi, (body, parent, chain) in enumerate(a["groups"]):
            if parent < 0:  # the root: joint 0 (fixed) is the base frame itself
                frames[gi] = (d.xpos[body].copy(), d.xmat[body].reshape(3, 3).copy())
                pos[0], rot[0] = frames[gi]
                continue
            p_par, R = frames[parent]
            p = p_par + R @ (np.asarray(agent_mod.JOINTS[chain[0]].origin, float) * k_scale)
            for j in chain:
                R = R @ _axis_rot(agent_mod.JOINTS[j].axis, q[j])
                pos[j], rot[j] = p, R
            if body >= 0:  # MuJoCo's own frame for the body's link
                pos[chain[-1]] = d.xpos[body]
                rot[chain[-1]] = d.xmat[body].reshape(3, 3)
            frames[gi] = (pos[chain[-1]].copy(), rot[chain[-1]].copy())
        return pos, rot

    def scored_axes(self, agent: int) -> np.ndarray:
        # Each scored link is the last link of its body's joint chain, so its frame is MuJoCo's
        # body frame: four columns of xmat instead of the whole chain of link_frames.
        self._kinematics()
        bodies = self._layout.agents[agent]["scored_bodies"]
        return self.data.xmat[bodies].reshape(-1, 3, 3)[_SCORED_ROWS, :, _SCORED_AXES]

    def contacts(self, agent: int, obj: int) -> Contacts:
        self._ensure()
        d = self.data
        ncon = d.ncon
        if ncon == 0:
            return Contacts({})
        a = self._layout.agents[agent]
        if obj not in self._layout.objects:
            raise KeyError(f"no object {obj}")
        con = d.contact
        geom = con.geom[:ncon]
        owner = self._geom_owner
        link = a["geom_link"]
        g1, g2 = geom[:, 0], geom[:, 1]
        hit1 = (owner[g1] == agent) & (owner[g2] == obj)
        hit2 = (owner[g2] == agent) & (owner[g1] == obj)
        hit = hit1 | hit2
        if self.contact_margin_m > 0:
            # Within the margin only: multi-point convex collision adds the corners of a face
            # contact at their own distances, which can exceed it.
            hit &= con.dist[:ncon] <= self.contact_margin_m
        sel = np.nonzero(hit)[0]
        if sel.size == 0:
            return Contacts({})
        posc = con.pos[:ncon][sel]
        normal = con.frame[:ncon][sel, :3]
        dist = con.dist[:ncon][sel]
        # The point on geom 1 is pos - dist/2·n, on geom 2 pos + dist/2·n (n: from 1 to 2).
        sign = np.where(hit1[sel], -0.5, 0.5)
        pts = posc + (sign * dist)[:, None] * normal
        links = np.where(hit1[sel], link[g1[sel]], link[g2[sel]])
        out = {}
        for k in np.unique(links):
            out[int(k)] = pts[links == k]
        return Contacts(out)

    def touches_ground(self, body: int) -> bool:
        self._ensure()
        if self._ground is None:
            return False
        d = self.data
        ncon = d.ncon
        if ncon == 0:
            return False
        geom = d.contact.geom[:ncon]
        gg = self._layout.ground_geom
        owner = self._geom_owner
        return bool(np.any(((geom[:, 0] == gg) & (owner[geom[:, 1]] == body))
                           | ((geom[:, 1] == gg) & (owner[geom[:, 0]] == body))))

    def _release(self) -> None:
        self._clear()
        self._cache.clear()
        if self._rollout is not None:
            self._rollout.close()
            self._rollout = None

    # ------------------------------------------------------------------ internals
    def _new_handle(self) -> int:
        h = self._next
        self._next += 1
        self._order.append(h)
        return h

    def _object_hash(self, obj) -> str:
        h = hashlib.sha1()
        for v, f in obj.hulls:
            h.update(np.ascontiguousarray(v, float).tobytes())
            h.update(np.ascontiguousarray(f, np.int64).tobytes())
        h.update(np.float64(obj.mass_kg).tobytes())
        h.update(np.ascontiguousarray(obj.com_obb_m, float).tobytes())
        h.update(np.ascontiguousarray(obj.inertia_obb_kgm2, float).tobytes())
        return h.hexdigest()

    def _invalidate(self) -> None:
        """A body was added: recompile at the next access, keeping the current state."""
        if self.data is None:
            return
        # Carry the simulated state of the existing bodies over into their requests.
        for h, req in self._objects.items():
            o = self._layout.objects.get(h)
            if o is None:
                continue
            req["pos"], req["R"] = self.object_pose(h)
            if o["mocap"] < 0:
                req["qvel"] = self.data.qvel[o["vadr"]:o["vadr"] + 6].copy()
        for h, req in self._agents.items():
            a = self._layout.agents.get(h)
            if a is None:
                continue
            d = self.data
            req["pos"] = d.qpos[a["qadr"]:a["qadr"] + 3].copy()
            req["quat"] = d.qpos[a["qadr"] + 3:a["qadr"] + 7].copy()
            req["q"] = self.joint_positions(h)
            req["qvel_state"] = (d.qvel[a["vadr"]:a["vadr"] + 6].copy(), self.joint_velocities(h))
        self.model = None
        self.data = None
        self._layout = None

    def _key(self):
        o = self._opts
        parts = [("opt", o["time_step_s"], o["iterations"], bool(self.joint_friction), self.elliptic_cone,
                  tuple(sorted(self.capsule_segments.items())))]
        for h in self._order:
            if self._ground is not None and h == self._ground[0]:
                parts.append(("ground", self._ground[1]))
            elif h in self._objects:
                r = self._objects[h]
                parts.append(("object", r["hash"], r["fixed"], r["restitution"], r["friction"]))
            elif h in self._agents:
                r = self._agents[h]
                parts.append(_agent_key(r["agent"], r["motors"], r["q"], self.joint_friction))
        return tuple(parts)

    def _ensure(self) -> None:
        if self.data is not None:
            return
        key = self._key()
        hit = self._cache.get(key)
        if hit is None:
            model, layout, owner = self._compile()
            data = mujoco.MjData(model)
            if len(self._cache) >= 8:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = (model, data, layout, owner)
        else:
            model, data, layout, owner = hit
            mujoco.mj_resetData(model, data)
        model.opt.gravity[:] = self._opts["gravity"]
        self.model, self.data, self._layout, self._geom_owner = model, data, layout, owner
        self._write_initial_state()
        self._kin_time = None

    def _write_initial_state(self) -> None:
        d = self.data
        for h, req in self._objects.items():
            o = self._layout.objects[h]
            quat = _quat_wxyz(req["R"])
            if o["mocap"] >= 0:
                d.mocap_pos[o["mocap"]] = req["pos"]
                d.mocap_quat[o["mocap"]] = quat
            else:
                d.qpos[o["qadr"]:o["qadr"] + 3] = req["pos"]
                d.qpos[o["qadr"] + 3:o["qadr"] + 7] = quat
                if "qvel" in req:
                    d.qvel[o["vadr"]:o["vadr"] + 6] = req.pop("qvel")
        for h, req in self._agents.items():
            a = self._layout.agents[h]
            d.qpos[a["qadr"]:a["qadr"] + 3] = req["pos"]
            d.qpos[a["qadr"] + 3:a["qadr"] + 7] = req["quat"]
            d.qpos[a["hinge_qadr"]] = req["q"][a["hinge_joints"]]
            state = req.pop("qvel_state", None)
            if state is not None:
                d.qvel[a["vadr"]:a["vadr"] + 6] = state[0]
                d.qvel[a["hinge_vadr"]] = state[1][a["hinge_joints"]]

    def _kinematics(self) -> None:
        self._ensure()
        if self._kin_time is None:
            # Only kinematic quantities are overwritten; mj_step recomputes them from qpos, so
            # this does not change the simulation.
            mujoco.mj_kinematics(self.model, self.data)
            self._kin_time = self.data.time

    # ------------------------------------------------------------------ model building
    def _compile(self):
        # Bodies are compiled at a canonical pose (origin, identity), never at their initial
        # pose: the compiler evaluates quantities at qpos0 (body/dof invweight0, which scale the
        # constraint regularisation, and stat.meaninertia, which scales the solver tolerance),
        # so a model compiled for one trial would otherwise differ in the last bits from one
        # compiled for another, and a cached model would make results depend on which trial ran
        # first (measured: workers=1 vs 2 gave different trials).
        spec = self._new_spec()
        agent_friction = [float(r["agent"].settings.lateral_friction) for r in self._agents.values()]
        mu_agent = agent_friction[-1] if agent_friction else 1.0
        agent_restitution = ([float(r["agent"].settings.restitution) for r in self._agents.values()] or [0.0])[-1]
        layout = _Layout()
        owner_names = {}  # geom name -> handle
        pairs = []
        link_of_geom = {}  # geom name -> agent link index
        wb = spec.worldbody

        ground_name = None
        mu_ground = 1.0
        if self._ground is not None:
            gh, mu_ground = self._ground
            ground_name = "ground"
            g = wb.add_geom(name=ground_name, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0])
            g.contype, g.conaffinity = _GROUND_BITS
            g.condim = 3
            g.priority = 1  # agent–ground uses the ground's (pairwise) values
            g.friction = [mu_ground * mu_agent, 0.005, 0.0001]
            g.solref = [CONTACT_TIMECONST_S, restitution_to_dampratio(agent_restitution)]
            owner_names[ground_name] = gh

        for h in self._order:
            if h in self._objects:
                self._build_object(spec, h, self._objects[h], mu_agent, agent_restitution, owner_names,
                                   pairs, ground_name, mu_ground)
            elif h in self._agents:
                self._build_agent(spec, h, self._agents[h], owner_names, link_of_geom)

        for g1, g2, mu, zeta in pairs:
            p = spec.add_pair(geomname1=g1, geomname2=g2)
            p.condim = 3
            p.friction = [mu, mu, 0.005, 0.0001, 0.0001]
            p.solref = [CONTACT_TIMECONST_S, zeta]

        model = spec.compile()
        layout, owner = self._index(model, layout, owner_names, link_of_geom, ground_name)
        return model, layout, owner

    def _new_spec(self):
        """An empty model with this world's options (solver, cone, integrator, time step)."""
        o = self._opts
        spec = mujoco.MjSpec()
        spec.modelname = "chair_imagination"
        opt = spec.option
        opt.timestep = o["time_step_s"]
        opt.gravity = list(o["gravity"])
        opt.iterations = max(1, o["iterations"])
        opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
        if self.elliptic_cone:
            opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
            opt.impratio = IMPRATIO
        else:
            opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
        opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
        _multiccd_options(opt)
        spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        spec.compiler.autolimits = True
        spec.compiler.degree = False  # joint ranges in radians
        return spec

    def _index(self, model, layout, owner_names, link_of_geom, ground_name):
        """Where each handle's state and geoms live in the compiled model: (layout, geom owners)."""
        owner = np.full(model.ngeom, -1, np.int64)
        agent_link = np.full(model.ngeom, -1, np.int64)
        for name, h in owner_names.items():
            gid = model.geom(name).id
            owner[gid] = h
            if name in link_of_geom:
                agent_link[gid] = link_of_geom[name]
        if ground_name is not None:
            layout.ground_geom = model.geom(ground_name).id
        for h, req in self._objects.items():
            b = model.body(f"obj{h}")
            rec = dict(body=b.id, mocap=int(model.body_mocapid[b.id]), qadr=-1, vadr=-1)
            if rec["mocap"] < 0:
                jid = model.body_jntadr[b.id]
                rec["qadr"], rec["vadr"] = int(model.jnt_qposadr[jid]), int(model.jnt_dofadr[jid])
            layout.objects[h] = rec
        for h, req in self._agents.items():
            layout.agents[h] = self._agent_layout(model, h, req, agent_link)
        return layout, owner

    def _build_object(self, spec, h, req, mu_agent, agent_restitution, owner_names, pairs, ground_name,
                      mu_ground):
        obj = req["obj"]
        # Canonical placement: the real pose goes into qpos (see ``_compile``).
        body = spec.worldbody.add_body(name=f"obj{h}", pos=[0.0, 0.0, 0.0], quat=[1.0, 0.0, 0.0, 0.0])
        if req["fixed"]:
            body.mocap = True
        else:
            body.add_freejoint(name=f"obj{h}_free")
            body.explicitinertial = True
            body.mass = float(obj.mass_kg)
            body.ipos = [0.0, 0.0, 0.0]
            I = 0.5 * (obj.inertia_obb_kgm2 + obj.inertia_obb_kgm2.T)
            body.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
        zeta = restitution_to_dampratio(req["restitution"])
        com = np.asarray(obj.com_obb_m, float)
        for k, (verts, faces) in enumerate(obj.hulls):
            mname = f"obj{h}_hull{k}"
            spec.add_mesh(name=mname, uservert=(np.asarray(verts, float) - com).ravel().tolist(),
                          userface=np.asarray(faces, np.int32).ravel().tolist())
            gname = f"obj{h}_g{k}"
            g = body.add_geom(name=gname, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mname)
            g.contype, g.conaffinity = _OBJECT_BITS
            g.condim = 3
            g.priority = 2  # object–agent uses the object's (pairwise) values
            g.friction = [req["friction"] * mu_agent, 0.005, 0.0001]
            # object–agent: pybullet's product of the two restitutions
            g.solref = [CONTACT_TIMECONST_S, restitution_to_dampratio(req["restitution"] * agent_restitution)]
            g.mass = 0.0
            owner_names[gname] = h
            if ground_name is not None:
                pairs.append((gname, ground_name, req["friction"] * mu_ground, zeta))

    def _build_agent(self, spec, h, req, owner_names, link_of_geom):
        agent = req["agent"]
        s = agent.settings
        k = float(agent.scale)
        locked = set(agent_mod.locked_joints(req["motors"]))
        bodies = []  # MuJoCo body spec per group (None if skipped)
        for li, parent, chain in _GROUPS:
            lspec = agent_mod.LINKS[li]
            m = float(agent.link_masses_kg[li])
            has_shape = lspec.shape != "none" and m > 0 and not (
                lspec.name in ("left_shoulder", "right_shoulder") and not s.upper_arms)
            if parent >= 0 and m <= 0 and not has_shape:
                bodies.append(None)  # massless, shapeless leaf (e.g. upper arms off): no body
                continue
            offset = np.asarray(lspec.offset, float) * k
            I_link = np.diag(agent.link_inertia(li))
            if parent < 0:
                # root + the base link merged: the free body's frame is the base frame.
                base = agent_mod.LINKS[0]
                mass, com, I = _combine_inertia([(m, offset, I_link),
                                                 (float(agent.link_masses_kg[0]), np.zeros(3), np.zeros((3, 3)))])
                if base.mass_kg <= 0 and m <= 0:
                    mass, com, I = 1e-6, np.zeros(3), np.eye(3) * 1e-9
                b = spec.worldbody.add_body(name=f"a{h}_{lspec.name}", pos=[0.0, 0.0, 0.0],
                                            quat=[1.0, 0.0, 0.0, 0.0])
                b.add_freejoint(name=f"a{h}_free")
            else:
                b = self._add_link_body(spec, bodies[parent], h, lspec, chain, req, locked, k)
                mass, com, I = m, offset, I_link
                if mass <= 0:
                    mass, com, I = 1e-6, np.zeros(3), np.eye(3) * 1e-9
            b.explicitinertial = True
            b.mass = float(mass)
            b.ipos = [float(x) for x in com]
            b.fullinertia = [I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]]
            if has_shape:
                self._add_link_geoms(b, h, lspec, chain, offset, k, s, owner_names, link_of_geom)
            bodies.append(b)

    def _add_link_body(self, spec, parent_body, h, lspec, chain, req, locked, k: float):
        """The body of one link below the root: its joint chain's locked joints folded into the
        body frame (constant rotations), the others hinges; the reference's spring actuator."""
        q = req["q"]
        origin = np.asarray(agent_mod.JOINTS[chain[0]].origin, float) * k
        M = np.eye(3)
        hinges = []  # [joint index, axis]
        for j in chain:
            js = agent_mod.JOINTS[j]
            if js.kind != "revolute":
                continue
            if j in locked:
                C = _axis_rot(js.axis, float(q[j]))
                M = M @ C
                hinges = [[jj, C.T @ ax] for jj, ax in hinges]
            else:
                hinges.append([j, np.asarray(js.axis, float)])
        b = parent_body.add_body(name=f"a{h}_{lspec.name}", pos=origin.tolist(), quat=_quat_wxyz(M).tolist())
        for j, ax in hinges:
            js = agent_mod.JOINTS[j]
            jt = b.add_joint(name=f"a{h}_{js.name}", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[float(x) for x in ax])
            jt.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            jt.range = [js.lower, js.upper]
            _set_damping(jt, float(js.damping))
            if self.joint_friction:
                jt.frictionloss = float(js.friction)
            if req["motors"] == "reference" and j == agent_mod.SPRUNG_JOINT:
                act = spec.add_actuator(name=f"a{h}_spring_{js.name}", target=jt.name,
                                        trntype=mujoco.mjtTrn.mjTRN_JOINT)
                act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
                act.gainprm = [SPRING_KP] + [0.0] * 9
                act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
                act.biasprm = [0.0, -SPRING_KP, -SPRING_KV] + [0.0] * 7
                act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
                act.forcerange = [-SPRING_FORCE_NM, SPRING_FORCE_NM]
                act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        return b

    def _add_link_geoms(self, b, h, lspec, chain, offset, k: float, s, owner_names, link_of_geom) -> None:
        """A link's collision shapes: its sphere, or its capsule as ``capsule_segments`` pieces."""
        r = lspec.radius * k
        if lspec.shape == "sphere":
            shapes = [dict(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[r, 0, 0], pos=offset.tolist())]
        else:
            # A capsule is the union of n equal, overlapping capsules along its axis.
            n = self.capsule_segments.get(chain[-1], 1)
            L = lspec.length * k
            shapes = []
            for i in range(n):
                y0 = offset[1] - 0.5 * L + i * L / n
                shapes.append(dict(type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[r, 0.5 * L / n, 0],
                                   fromto=[offset[0], y0, offset[2], offset[0], y0 + L / n, offset[2]]))
        for i, shape in enumerate(shapes):
            gname = f"a{h}_{lspec.name}_geom{i}"
            g = b.add_geom(name=gname, **shape)
            g.contype, g.conaffinity = _AGENT_BITS
            g.condim = 3
            g.priority = 0
            if self.contact_margin_m > 0:
                g.margin = g.gap = self.contact_margin_m
            g.friction = [float(s.lateral_friction), 0.005, 0.0001]
            g.solref = [CONTACT_TIMECONST_S, restitution_to_dampratio(s.restitution)]
            g.mass = 0.0
            owner_names[gname] = h
            link_of_geom[gname] = chain[-1]

    def _agent_layout(self, model, h, req, agent_link):
        q0 = req["q"].copy()
        free = model.joint(f"a{h}_free").id
        rec = dict(qadr=int(model.jnt_qposadr[free]), vadr=int(model.jnt_dofadr[free]),
                   geom_link=agent_link, q_const=np.zeros(len(agent_mod.JOINTS)))
        hinge_joints, hinge_qadr, hinge_vadr = [], [], []
        rec["scale"] = float(req["agent"].scale)
        groups = []
        body_ids = []
        for li, parent, chain in _GROUPS:
            name = f"a{h}_{agent_mod.LINKS[li].name}"
            try:
                bid = model.body(name).id
            except KeyError:
                bid = -1
            body_ids.append(bid)
            groups.append((bid, parent, chain))
            for j in chain:
                if agent_mod.JOINTS[j].kind != "revolute":
                    continue
                try:
                    jid = model.joint(f"a{h}_{agent_mod.JOINTS[j].name}").id
                except KeyError:
                    rec["q_const"][j] = q0[j]  # locked or absent: keeps its initial value
                    continue
                hinge_joints.append(j)
                hinge_qadr.append(int(model.jnt_qposadr[jid]))
                hinge_vadr.append(int(model.jnt_dofadr[jid]))
        rec["hinge_joints"] = np.array(hinge_joints, np.int64)
        rec["hinge_qadr"] = np.array(hinge_qadr, np.int64)
        rec["hinge_vadr"] = np.array(hinge_vadr, np.int64)
        rec["groups"] = groups
        # Every scored link (pelvis, chest, thighs) is a physical link, the last of its chain.
        last = {chain[-1]: bid for bid, _, chain in groups if bid >= 0}
        rec["scored_bodies"] = np.array([last[link] for link, _ in agent_mod.SCORED_LINKS], np.int64)
        return rec
