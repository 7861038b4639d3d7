"""PyBullet implementation of :class:`~chair_imagination.physics.World`.

One :class:`BulletWorld` owns one DIRECT-mode client (its id from ``pybullet.connect``); every
call names it, so several worlds can live in one process and none touches global state.

Engine facts this layer takes care of (method sheet §2.4, §5; engine measurements):

* pybullet's base frame is the inertial frame.  Objects are built with their hull vertices in
  the principal frame at the COM, so the full inertia tensor is used (pybullet only takes a
  diagonal) and poses are converted back to the OBB frame on reading.
* Restitution and friction combine as products: the ground gets restitution 1 and friction 1,
  so the object's values are the effective object–ground ones; the agent has restitution 0.
* Velocity motors exist on every revolute joint by default; they are switched off for passive
  joints, and kept for the joints the reference keeps locked (``motors="reference"``).
* ``reset`` calls ``resetSimulation`` (shapes and bodies are rebuilt), which makes trials
  bitwise reproducible regardless of what ran before in the same process.
"""

from __future__ import annotations

import hashlib
import os
import tempfile

import numpy as np
from scipy.spatial.transform import Rotation

from . import Contacts, World, import_pybullet
from .. import agent as agent_mod

# pybullet prints "argv[0]=" to C stdout on connect; the command line keeps C stdout away from
# its own output (``cli._reserve_stdout``).
pybullet = import_pybullet()

__all__ = ["BulletWorld", "BulletRenderer", "vhacd"]


class BulletWorld(World):
    """A pybullet world with an explicit client."""

    engine = "pybullet"

    def __init__(self) -> None:
        self._cid = pybullet.connect(pybullet.DIRECT)
        self._objects: dict[int, tuple[np.ndarray, np.ndarray]] = {}  # body -> (V_obb_principal)
        self._ground = -1
        self._urdf_dir = tempfile.mkdtemp(prefix="chair-agent-")
        self._urdf_files: dict[str, str] = {}

    # ------------------------------------------------------------------ world
    def reset(self, *, time_step_s: float, gravity_mps2: float, solver_iterations: int) -> None:
        cid = self._cid
        pybullet.resetSimulation(physicsClientId=cid)
        pybullet.setPhysicsEngineParameter(fixedTimeStep=time_step_s, numSolverIterations=int(solver_iterations),
                                           physicsClientId=cid)
        pybullet.setGravity(0.0, 0.0, -float(gravity_mps2), physicsClientId=cid)
        self._objects.clear()
        self._ground = -1

    def set_gravity(self, gravity_mps2_xyz) -> None:
        g = [float(x) for x in gravity_mps2_xyz]
        pybullet.setGravity(g[0], g[1], g[2], physicsClientId=self._cid)

    def add_ground(self, *, lateral_friction: float = 1.0) -> int:
        cid = self._cid
        shape = pybullet.createCollisionShape(pybullet.GEOM_PLANE, physicsClientId=cid)
        body = pybullet.createMultiBody(0.0, shape, physicsClientId=cid)
        pybullet.changeDynamics(body, -1, lateralFriction=float(lateral_friction), restitution=1.0,
                                physicsClientId=cid)
        self._ground = body
        return body

    def add_object(self, obj, *, com_position_m, R_world_obb, restitution: float,
                   lateral_friction: float, fixed: bool = False) -> int:
        cid = self._cid
        V = _principal_axes(obj.inertia_obb_kgm2)
        moments = np.clip(np.diag(V.T @ obj.inertia_obb_kgm2 @ V), 1e-9, None)
        # A multi-object OBJ becomes a compound of convex hulls in pybullet (one per "o" block);
        # createCollisionShapeArray cannot take vertex lists.
        shape = pybullet.createCollisionShape(pybullet.GEOM_MESH, fileName=self._hull_file(obj, V),
                                              physicsClientId=cid)
        if shape < 0:
            raise RuntimeError("pybullet could not build the object's collision shape")
        R_world_principal = np.asarray(R_world_obb) @ V
        body = pybullet.createMultiBody(
            baseMass=0.0 if fixed else float(obj.mass_kg), baseCollisionShapeIndex=shape,
            basePosition=[float(x) for x in com_position_m],
            baseOrientation=_quat_from_matrix(R_world_principal), physicsClientId=cid)
        kwargs = {}
        if not fixed:
            kwargs["localInertiaDiagonal"] = moments.tolist()
            kwargs["mass"] = float(obj.mass_kg)
        pybullet.changeDynamics(body, -1, lateralFriction=float(lateral_friction),
                                restitution=float(restitution), physicsClientId=cid, **kwargs)
        self._objects[body] = V
        return body

    def set_object_pose(self, body: int, *, com_position_m, R_world_obb) -> None:
        cid = self._cid
        R_world_principal = np.asarray(R_world_obb) @ self._objects[body]
        pybullet.resetBasePositionAndOrientation(body, [float(x) for x in com_position_m],
                                                 _quat_from_matrix(R_world_principal), physicsClientId=cid)
        pybullet.resetBaseVelocity(body, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], physicsClientId=cid)

    def add_agent(self, agent, *, base_position_m, base_quaternion_xyzw, joint_positions,
                  motors: str = "reference") -> int:
        cid = self._cid
        path = self._urdf_path(agent)
        body = pybullet.loadURDF(path, basePosition=[float(x) for x in base_position_m],
                                 baseOrientation=[float(x) for x in base_quaternion_xyzw],
                                 flags=pybullet.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        s = agent.settings
        for link in range(-1, pybullet.getNumJoints(body, physicsClientId=cid)):
            pybullet.changeDynamics(body, link, lateralFriction=float(s.lateral_friction),
                                    restitution=float(s.restitution), physicsClientId=cid)
        q = np.asarray(joint_positions, float)
        for j in range(1, len(agent_mod.JOINTS)):
            pybullet.resetJointState(body, j, float(q[j]), 0.0, physicsClientId=cid)
        locked = set(agent_mod.locked_joints(motors))
        for j in range(1, len(agent_mod.JOINTS)):
            if j in locked:
                continue  # keep pybullet's default velocity motor: the joint stays put
            if motors == "reference" and j == agent_mod.SPRUNG_JOINT:
                pybullet.setJointMotorControl2(body, j, pybullet.POSITION_CONTROL, targetPosition=0.0,
                                               force=1.0, physicsClientId=cid)
            else:
                pybullet.setJointMotorControl2(body, j, pybullet.VELOCITY_CONTROL, targetVelocity=0.0,
                                               force=0.0, physicsClientId=cid)
        return body

    def step(self, n: int = 1) -> None:
        cid = self._cid
        stepper = pybullet.stepSimulation
        for _ in range(int(n)):
            stepper(physicsClientId=cid)

    # ------------------------------------------------------------------ reads
    def object_pose(self, body: int):
        pos, quat = pybullet.getBasePositionAndOrientation(body, physicsClientId=self._cid)
        R_world_principal = np.asarray(pybullet.getMatrixFromQuaternion(quat)).reshape(3, 3)
        V = self._objects[body]
        return np.asarray(pos), R_world_principal @ V.T

    def velocity(self, body: int):
        lin, ang = pybullet.getBaseVelocity(body, physicsClientId=self._cid)
        return np.asarray(lin), np.asarray(ang)

    def agent_base_position(self, agent: int) -> np.ndarray:
        # The base link's inertial frame sits at its link frame (no offset in the URDF).
        pos, _ = pybullet.getBasePositionAndOrientation(agent, physicsClientId=self._cid)
        return np.asarray(pos)

    def joint_positions(self, agent: int) -> np.ndarray:
        states = pybullet.getJointStates(agent, range(len(agent_mod.JOINTS)), physicsClientId=self._cid)
        return np.array([s[0] for s in states])

    def joint_velocities(self, agent: int) -> np.ndarray:
        states = pybullet.getJointStates(agent, range(len(agent_mod.JOINTS)), physicsClientId=self._cid)
        return np.array([s[1] for s in states])

    def link_frames(self, agent: int):
        states = pybullet.getLinkStates(agent, range(len(agent_mod.JOINTS)), physicsClientId=self._cid)
        pos = np.array([s[4] for s in states])
        rot = np.array([np.reshape(pybullet.getMatrixFromQuaternion(s[5]), (3, 3)) for s in states])
        return pos, rot

    def contacts(self, agent: int, obj: int) -> Contacts:
        pts = pybullet.getContactPoints(bodyA=obj, bodyB=agent, physicsClientId=self._cid)
        by_link: dict[int, list] = {}
        push: dict[int, list] = {}
        for c in pts:
            by_link.setdefault(int(c[4]), []).append(c[6])  # linkIndexB, positionOnB
            # contactNormalOnB points from the agent (B) towards the object (A).
            push.setdefault(int(c[4]), []).append([-c[7][0], -c[7][1], -c[7][2]])
        return Contacts({k: np.asarray(v, float) for k, v in by_link.items()},
                        {k: np.asarray(v, float) for k, v in push.items()})

    def touches_ground(self, body: int) -> bool:
        if self._ground < 0:
            return False
        return len(pybullet.getContactPoints(bodyA=self._ground, bodyB=body, physicsClientId=self._cid)) > 0

    def _release(self) -> None:
        self._cid = _disconnect(self._cid)
        for path in self._urdf_files.values():
            try:
                os.remove(path)
            except OSError:
                pass
        try:
            os.rmdir(self._urdf_dir)
        except OSError:
            pass
        self._urdf_files.clear()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    # ------------------------------------------------------------------ helpers
    def _hull_file(self, obj, V: np.ndarray) -> str:
        """OBJ file of the hulls in the principal frame at the COM (written once per object)."""
        local = [(np.asarray(verts) - obj.com_obb_m) @ V for verts, _ in obj.hulls]
        faces = [np.asarray(f) for _, f in obj.hulls]
        h = hashlib.sha1()
        for v, f in zip(local, faces):
            h.update(np.ascontiguousarray(v).tobytes())
            h.update(np.ascontiguousarray(f).tobytes())
        key = h.hexdigest()[:16]
        path = self._urdf_files.get(key)
        if path is None:
            path = os.path.join(self._urdf_dir, f"hulls_{key}.obj")
            lines, offset = [], 1
            for k, (v, f) in enumerate(zip(local, faces)):
                lines.append(f"o hull{k}")
                lines.extend(f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in v)
                lines.extend(f"f {a + offset} {b + offset} {c + offset}" for a, b, c in f)
                offset += len(v)
            with open(path, "w") as fh:
                fh.write("\n".join(lines) + "\n")
            self._urdf_files[key] = path
        return path

    def _urdf_path(self, agent) -> str:
        text = agent.urdf
        key = hashlib.sha1(text.encode()).hexdigest()[:16]
        path = self._urdf_files.get(key)
        if path is None:
            path = os.path.join(self._urdf_dir, f"agent_{key}.urdf")
            with open(path, "w") as fh:
                fh.write(text)
            self._urdf_files[key] = path
        return path


def _principal_axes(inertia: np.ndarray) -> np.ndarray:
    """Rotation V (columns: principal axes in the OBB frame), det +1, deterministic signs."""
    w, V = np.linalg.eigh(0.5 * (inertia + inertia.T))
    # Fix each axis' sign so the largest component is positive: same input, same frame.
    for k in range(3):
        i = int(np.argmax(np.abs(V[:, k])))
        if V[i, k] < 0:
            V[:, k] *= -1
    if np.linalg.det(V) < 0:
        V[:, 2] *= -1
    return V


def _quat_from_matrix(R: np.ndarray) -> list[float]:
    from scipy.spatial.transform import Rotation

    return [float(x) for x in Rotation.from_matrix(R).as_quat()]


class BulletRenderer:
    """Visual shapes in a private DIRECT client, drawn by pybullet's software renderer
    (TinyRenderer): headless, no display, no GPU.  Only what ``render`` needs: static mesh
    bodies, their poses, and a camera image."""

    def __init__(self) -> None:
        self._cid = pybullet.connect(pybullet.DIRECT)

    def mesh_body(self, vertices, normals, faces, rgba, position=(0.0, 0.0, 0.0), specular: float = 0.15) -> int:
        """A massless body with one visual mesh (vertices (n, 3) m and normals (n, 3) in its
        frame, faces (m, 3)); returns its id."""
        vs = pybullet.createVisualShape(pybullet.GEOM_MESH, vertices=np.asarray(vertices).tolist(),
                                        normals=np.asarray(normals).tolist(),
                                        indices=np.asarray(faces, int).ravel().tolist(), rgbaColor=list(rgba),
                                        specularColor=[specular] * 3, physicsClientId=self._cid)
        if vs < 0:
            raise RuntimeError("pybullet could not build a visual shape")
        return pybullet.createMultiBody(baseMass=0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vs,
                                        basePosition=list(position), physicsClientId=self._cid)

    def set_pose(self, body: int, position_m, R_world_body) -> None:
        q = Rotation.from_matrix(np.asarray(R_world_body, float)).as_quat().tolist()
        pybullet.resetBasePositionAndOrientation(body, [float(x) for x in position_m], q, physicsClientId=self._cid)

    def camera_image(self, eye, target, fov_deg: float, near_m: float, far_m: float, width: int, height: int,
                     light_direction, ambient: float, diffuse: float, specular: float):
        """(rgb (h, w, 3) uint8, foreground (h, w) bool, M (4, 4)): the image, where a body was
        drawn, and the projection·view matrix (world → clip space) of the camera."""
        view = pybullet.computeViewMatrix(list(eye), list(target), [0, 0, 1], physicsClientId=self._cid)
        proj = pybullet.computeProjectionMatrixFOV(fov_deg, width / height, near_m, far_m, physicsClientId=self._cid)
        _, _, rgba, _, seg = pybullet.getCameraImage(
            width, height, view, proj, renderer=pybullet.ER_TINY_RENDERER, shadow=0,
            lightDirection=list(light_direction), lightAmbientCoeff=ambient, lightDiffuseCoeff=diffuse,
            lightSpecularCoeff=specular, physicsClientId=self._cid)
        rgb = np.reshape(np.asarray(rgba, dtype=np.uint8), (height, width, 4))[:, :, :3]
        fg = np.reshape(np.asarray(seg), (height, width)) >= 0
        # OpenGL matrices, column-major.
        M = np.reshape(proj, (4, 4)).T @ np.reshape(view, (4, 4)).T
        return rgb, fg, M

    def close(self) -> None:
        self._cid = _disconnect(self._cid)


def _disconnect(cid: int) -> int:
    """Disconnect pybullet client ``cid`` if it is still connected; returns -1 (no client)."""
    if cid >= 0:
        try:
            pybullet.disconnect(physicsClientId=cid)
        except pybullet.error:  # already gone
            pass
    return -1


def vhacd(src_obj: str, dst_obj: str, log: str, *, resolution: int, max_vertices_per_hull: int) -> None:
    """pybullet's V-HACD 2: the convex parts of the mesh in ``src_obj``, written to ``dst_obj``."""
    pybullet.vhacd(src_obj, dst_obj, log, resolution=int(resolution), concavity=0.0025,
                   maxNumVerticesPerCH=int(max_vertices_per_hull), minVolumePerCH=0.0001)
