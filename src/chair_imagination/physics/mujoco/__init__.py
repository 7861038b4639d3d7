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

from .model import _quats_to_mats, restitution_to_dampratio  # noqa: F401  (tests read the first)
from .world import MujocoWorld

__all__ = ["MujocoWorld", "restitution_to_dampratio"]
