"""How a :class:`~chair_imagination.physics.mujoco.MujocoWorld`'s requests (ground, objects,
agents) become a compiled ``mujoco.MjModel``, and the constants and conversions both share.

Semantics and the reasons behind them: the package docstring and docs/design.md, "The MuJoCo
world".
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ... import agent as agent_mod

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


def _rotation_rows(x, y, z, w) -> tuple:
    """The rows of the rotation matrix of the quaternion (x, y, z, w), taken as it is (no
    normalisation), in scipy's ``as_matrix`` operation order: floats for one quaternion, arrays
    (n,) for many."""
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return ((x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw)),
            (2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw)),
            (2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2))


def _quats_to_mats(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of quaternions (n, 4) in MuJoCo's (w, x, y, z) order,
    normalised first (as ``mju_quat2Mat``).  Vectorised: the drop loop converts every recorded
    step.  Written out rather than through ``scipy.spatial.transform.Rotation``, whose per-call
    overhead was most of the cost for a drop chunk's few dozen quaternions, with scipy's own operation
    order so that the matrices are the same to the last bit (tests check it)."""
    q = np.asarray(quat_wxyz, float).reshape(-1, 4)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    norm = np.sqrt(x * x + y * y + z * z + w * w)
    m = np.empty((len(q), 3, 3))
    for i, row in enumerate(_rotation_rows(x / norm, y / norm, z / norm, w / norm)):
        for j, entry in enumerate(row):
            m[:, i, j] = entry
    return m


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, float).reshape(9))
    return q


def _axis_rot(axis, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` rad about a unit ``axis`` (3,).

    ``Rotation.from_rotvec(axis * angle).as_matrix()`` written out with scipy's own steps (the
    quaternion of the rotation vector, its series below 1e-3 rad, no renormalisation), so the
    matrices are the same to the bit (tests check it): every trial's end state reads the link
    frames through this, and scipy's per-call overhead was most of the cost."""
    rx, ry, rz = (float(v) * angle for v in np.asarray(axis, float))
    a = math.sqrt(rx * rx + ry * ry + rz * rz)
    if a <= 1e-3:
        a2 = a * a
        scale = 0.5 - a2 / 48 + a2 * a2 / 3840
    else:
        scale = math.sin(a / 2) / a
    return np.array(_rotation_rows(rx * scale, ry * scale, rz * scale, math.cos(a / 2)))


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


class _ModelBuilder:
    """The model-building half of :class:`MujocoWorld` (it reads the world's requests and
    options: ``_opts``, ``_ground``, ``_objects``, ``_agents``, ``_order``, ``joint_friction``,
    ``capsule_segments``, ``contact_margin_m``, ``elliptic_cone``)."""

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
