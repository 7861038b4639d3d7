"""The interface every engine implements: :class:`World` (one engine instance, explicit) and the
:class:`Contacts` it reports.  Frames and units: see the package docstring."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

__all__ = ["World", "Contacts"]


@dataclass(frozen=True)
class Contacts:
    """Contact points between the agent and the object at one instant.

    Attributes
    ----------
    points_on_agent_m : dict[int, (k, 3) float]
        For each agent link index with contacts, the contact positions on the agent (world).
    push_on_agent : dict[int, (k, 3) float]
        The same contacts' unit normals, pointing the way the object pushes the agent (world).
    """

    points_on_agent_m: dict
    push_on_agent: dict = field(default_factory=dict)

    def count(self, link: int) -> int:
        pts = self.points_on_agent_m.get(link)
        return 0 if pts is None else int(len(pts))

    def points(self, link: int) -> np.ndarray:
        pts = self.points_on_agent_m.get(link)
        return np.zeros((0, 3)) if pts is None else pts

    def pushes(self, link: int) -> np.ndarray:
        n = self.push_on_agent.get(link)
        return np.zeros((0, 3)) if n is None else n


class World(ABC):
    """A physics world holding a ground plane, an object and optionally the agent."""

    engine: str = ""

    @abstractmethod
    def reset(self, *, time_step_s: float, gravity_mps2: float, solver_iterations: int) -> None:
        """Empty the world and set its global parameters (bitwise-fresh state)."""

    @abstractmethod
    def add_ground(self, *, lateral_friction: float = 1.0) -> int:
        """Add the infinite plane z = 0."""

    @abstractmethod
    def add_object(self, obj, *, com_position_m, R_world_obb, restitution: float,
                   lateral_friction: float, fixed: bool = False) -> int:
        """Add a :class:`~chair_imagination.preprocess.PreparedObject`.

        ``com_position_m`` places its centre of mass; ``R_world_obb`` orients its OBB frame.
        ``restitution`` is the effective coefficient against the ground.
        """

    @abstractmethod
    def add_agent(self, agent, *, base_position_m, base_quaternion_xyzw, joint_positions,
                  motors: str = "reference") -> int:
        """Add an :class:`~chair_imagination.agent.AgentModel` in configuration ``joint_positions``."""

    @abstractmethod
    def set_object_pose(self, body: int, *, com_position_m, R_world_obb) -> None:
        """Teleport an object and zero its velocity."""

    @abstractmethod
    def set_gravity(self, gravity_mps2_xyz) -> None:
        """Set the gravity vector (m/s², world)."""

    @abstractmethod
    def step(self, n: int = 1) -> None:
        """Advance the simulation by ``n`` steps."""

    @abstractmethod
    def object_pose(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """(COM position (3,), R_world_obb (3, 3)) of an object."""

    def step_poses(self, body: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Advance ``n`` steps and return the pose of object ``body`` after each of them.

        Returns COM positions (n, 3) in m and orientations R_world_obb (n, 3, 3): row k is
        what :meth:`object_pose` reads after step k + 1.  Engines that can record a trajectory
        in C override this (the drop loop is otherwise dominated by per-step Python calls).
        """
        n = int(n)
        pos = np.empty((n, 3))
        rot = np.empty((n, 3, 3))
        for k in range(n):
            self.step()
            pos[k], rot[k] = self.object_pose(body)
        return pos, rot

    @abstractmethod
    def velocity(self, body: int) -> tuple[np.ndarray, np.ndarray]:
        """(linear (3,), angular (3,)) velocity of a body's base."""

    def settle_speeds(self, agent: int, obj: int, joints) -> tuple[float, float, float, float]:
        """What a sitting trial's settle test reads, in one call: the speeds (m/s) of the agent's
        base and of the object's COM, the object's angular speed (rad/s), and the largest
        |rate| (rad/s) of the agent's ``joints`` (a tuple of indices into the 18 joints)."""
        v_agent, _ = self.velocity(agent)
        v_obj, w_obj = self.velocity(obj)
        qd = self.joint_velocities(agent)
        joints = np.asarray(joints, int)
        return (float(np.linalg.norm(v_agent)), float(np.linalg.norm(v_obj)), float(np.linalg.norm(w_obj)),
                float(np.max(np.abs(qd[joints]))) if joints.size else 0.0)

    @abstractmethod
    def agent_base_position(self, agent: int) -> np.ndarray:
        """World position (3,) of the agent's base frame."""

    @abstractmethod
    def joint_positions(self, agent: int) -> np.ndarray:
        """The agent's 18 joint positions (rad; the fixed root joint reads 0)."""

    @abstractmethod
    def joint_velocities(self, agent: int) -> np.ndarray:
        """The agent's 18 joint rates (rad/s)."""

    @abstractmethod
    def link_frames(self, agent: int) -> tuple[np.ndarray, np.ndarray]:
        """Positions (18, 3) and orientations (18, 3, 3) of the agent's links (world)."""

    def scored_axes(self, agent: int) -> np.ndarray:
        """World directions (4, 3) of the link axes the link score weighs (``agent.SCORED_LINKS``:
        pelvis y, chest y, right and left thigh x).  Engines may read them more cheaply."""
        from ..agent import SCORED_LINKS

        _, rot = self.link_frames(agent)
        return np.stack([rot[link][:, axis] for link, axis in SCORED_LINKS])

    @abstractmethod
    def contacts(self, agent: int, obj: int) -> Contacts:
        """Current contact points between the agent's links and the object."""

    @abstractmethod
    def touches_ground(self, body: int) -> bool:
        """Whether any link of ``body`` touches the ground plane."""

    @abstractmethod
    def _release(self) -> None:
        """Free the engine's resources (the client, model files)."""

    def close(self) -> None:
        """Release the engine, or hand the world back to the :class:`WorldPool` it was leased
        from (every stage begins with :meth:`reset`, so a handed-back world starts fresh)."""
        pool = getattr(self, "_leased_from", None)
        if pool is not None:
            pool._give_back(self)
        else:
            self._release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
