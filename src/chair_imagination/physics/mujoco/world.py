"""The MuJoCo world at run time: requests recorded, the model compiled lazily (``_ModelBuilder``),
then stepped and read (see the package docstring)."""

from __future__ import annotations

import hashlib
import math

import mujoco
import numpy as np

from ... import agent as agent_mod
from ..world import Contacts, World
from .model import (_SCORED_AXES, _SCORED_ROWS, _agent_key, _axis_rot, _quat_wxyz, _quats_to_mats, _ModelBuilder)

__all__ = ["MujocoWorld"]


class MujocoWorld(_ModelBuilder, World):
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
        # The normal points from geom 1 to geom 2: it pushes the agent when the agent is geom 2.
        push = normal * np.where(hit1[sel], -1.0, 1.0)[:, None]
        out, out_push = {}, {}
        for k in np.unique(links):
            out[int(k)] = pts[links == k]
            out_push[int(k)] = push[links == k]
        return Contacts(out, out_push)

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
