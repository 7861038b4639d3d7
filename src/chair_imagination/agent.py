"""The articulated human body: a parametric description, its scaling, URDF and kinematics.

The body follows the paper's description (9 links, 18 joints, forearms and feet trimmed) with the
dimensions, limits, damping and friction of the authors' agent (method sheet §4), written here
from that table.  It is described in a **y-up body frame** (x forward, y up along the spine, z to
the body's right) and placed in the world with base orientation Euler(π/2, 0, 0), which stands it
up facing +x.  All lengths of the unit body are multiplied by ``scale``; the unit body stands
6.2574 units tall.

Joint order (also the pybullet joint and child-link index)::

    0 root (fixed)   1-3 chest x/y/z   4-5 neck x/z   6-8 left shoulder z/y/x
    9-11 right shoulder z/y/x   12-14 right hip x, hip z, knee   15-17 left hip x, hip z, knee

``*_rotz`` joints flex in the sagittal plane (local z is lateral); ``*_rotx`` abduct/roll.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

import numpy as np
from scipy.spatial.transform import Rotation

from .settings import AgentSettings

__all__ = [
    "JOINT_NAMES", "LINK_NAMES", "LINKS", "JOINTS", "LinkSpec", "JointSpec",
    "C_PRE", "C_KEY", "HEAD", "CHEST", "ROOT", "RIGHT_THIGH", "LEFT_THIGH",
    "LEFT_UPPER_ARM", "RIGHT_UPPER_ARM", "SCORED_LINKS", "BASE_EULER", "collision_shapes",
    "AgentModel", "agent_scale", "build_agent", "forward_kinematics",
]


@dataclass(frozen=True)
class LinkSpec:
    """One link of the unit body.

    ``shape`` is "none", "sphere" or "capsule"; a capsule's axis is the link's y axis and
    ``length`` is its cylindrical part (caps excluded).  ``offset`` is the shape centre in the
    link frame.  Masses are those of the body at the reference scale (total 64 kg).
    """

    name: str
    mass_kg: float
    shape: str = "none"
    radius: float = 0.0
    length: float = 0.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class JointSpec:
    """A joint of the unit body: ``parent`` → ``child`` link, at ``origin`` in the parent frame."""

    name: str
    kind: str  # "fixed" or "revolute"
    parent: str
    child: str
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    lower: float = 0.0
    upper: float = 0.0
    damping: float = 0.0
    friction: float = 0.0
    effort: float = 100.0


_X, _Y, _Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)

#: Links in URDF order (helper links carry the extra degrees of freedom of 2- and 3-DOF joints).
LINKS: tuple[LinkSpec, ...] = (
    LinkSpec("base", 0.0001),
    LinkSpec("root", 18.0, "sphere", 0.36, offset=(0.0, 0.28, 0.0)),
    LinkSpec("chest_f1", 0.0),
    LinkSpec("chest_f2", 0.0),
    LinkSpec("chest", 18.0, "sphere", 0.44, offset=(0.0, 0.48, 0.0)),
    LinkSpec("neck_f1", 0.0),
    LinkSpec("neck", 2.0, "sphere", 0.41, offset=(0.0, 0.70, 0.0)),
    LinkSpec("left_shoulder_f1", 0.0),
    LinkSpec("left_shoulder_f2", 0.0),
    LinkSpec("left_shoulder", 3.0, "capsule", 0.18, 0.72, (0.0, -0.56, 0.0)),
    LinkSpec("right_shoulder_f1", 0.0),
    LinkSpec("right_shoulder_f2", 0.0),
    LinkSpec("right_shoulder", 3.0, "capsule", 0.18, 0.72, (0.0, -0.56, 0.0)),
    LinkSpec("right_hip_f1", 0.0),
    LinkSpec("right_hip", 7.0, "capsule", 0.22, 1.20, (0.0, -0.84, 0.0)),
    LinkSpec("right_knee", 3.0, "capsule", 0.20, 1.24, (0.0, -0.80, 0.0)),
    LinkSpec("left_hip_f1", 0.0),
    LinkSpec("left_hip", 7.0, "capsule", 0.22, 1.20, (0.0, -0.84, 0.0)),
    LinkSpec("left_knee", 3.0, "capsule", 0.20, 1.24, (0.0, -0.80, 0.0)),
)

_SH_L = (-0.0962, 0.974, -0.73244)
_SH_R = (-0.0962, 0.974, 0.73244)

#: Joints in the engine's index order.
JOINTS: tuple[JointSpec, ...] = (
    JointSpec("root", "fixed", "base", "root"),
    JointSpec("chest_rotx", "revolute", "root", "chest_f1", (0.0, 0.944604, 0.0), _X, -0.785, 0.785, 5, 1.0),
    JointSpec("chest_roty", "revolute", "chest_f1", "chest_f2", axis=_Y, lower=-0.523, upper=0.523, damping=5, friction=1.0),
    JointSpec("chest_rotz", "revolute", "chest_f2", "chest", axis=_Z, lower=-0.785, upper=0.785, damping=5, friction=1.0),
    JointSpec("neck_rotx", "revolute", "chest", "neck_f1", (0.0, 0.895576, 0.0), _X, -0.785, 0.785, 3, 1.0),
    JointSpec("neck_rotz", "revolute", "neck_f1", "neck", axis=_Z, lower=-0.523, upper=0.523, damping=3, friction=1.0),
    JointSpec("left_shoulder_rotz", "revolute", "chest", "left_shoulder_f1", _SH_L, _Z, -0.785, 3.14, 2, 0.5),
    JointSpec("left_shoulder_roty", "revolute", "left_shoulder_f1", "left_shoulder_f2", axis=_Y, lower=-0.785, upper=0.785, damping=2, friction=0.5),
    JointSpec("left_shoulder_rotx", "revolute", "left_shoulder_f2", "left_shoulder", axis=_X, lower=-1.57, upper=0.0, damping=2, friction=0.5),
    JointSpec("right_shoulder_rotz", "revolute", "chest", "right_shoulder_f1", _SH_R, _Z, -0.785, 3.14, 2, 0.5),
    JointSpec("right_shoulder_roty", "revolute", "right_shoulder_f1", "right_shoulder_f2", axis=_Y, lower=-0.785, upper=0.785, damping=2, friction=0.5),
    JointSpec("right_shoulder_rotx", "revolute", "right_shoulder_f2", "right_shoulder", axis=_X, lower=0.0, upper=1.57, damping=2, friction=0.5),
    JointSpec("right_hip_rotx", "revolute", "root", "right_hip_f1", (0.0, 0.0, 0.339548), _X, -0.523, 0.785, 5, 0.5, 1000),
    JointSpec("right_hip_rotz", "revolute", "right_hip_f1", "right_hip", axis=_Z, lower=-1.0, upper=2.09, damping=8, friction=0.5, effort=8000),
    JointSpec("right_knee", "revolute", "right_hip", "right_knee", (0.0, -1.686184, 0.0), _Z, -2.09, 0.0, 3, 1.0),
    JointSpec("left_hip_rotx", "revolute", "root", "left_hip_f1", (0.0, 0.0, -0.339548), _X, -0.785, 0.523, 5, 0.5, 1000),
    JointSpec("left_hip_rotz", "revolute", "left_hip_f1", "left_hip", axis=_Z, lower=-1.0, upper=2.09, damping=8, friction=0.5, effort=8000),
    JointSpec("left_knee", "revolute", "left_hip", "left_knee", (0.0, -1.686184, 0.0), _Z, -2.09, 0.0, 3, 1.0),
)

JOINT_NAMES: tuple[str, ...] = tuple(j.name for j in JOINTS)
#: Child link of each joint, i.e. the engine's link index k -> name.
LINK_NAMES: tuple[str, ...] = tuple(j.child for j in JOINTS)

# Link indices (= joint indices) of the links the affordance model looks at.
ROOT, CHEST, HEAD = 0, 3, 5
LEFT_UPPER_ARM, RIGHT_UPPER_ARM = 8, 11
RIGHT_THIGH, LEFT_THIGH = 13, 16
RIGHT_CALF, LEFT_CALF = 14, 17
#: Links of the link-rotation score, in the order of ``AffordanceSettings.link_weights``, with
#: the body axis compared for each (pelvis y, chest y, thighs x).
SCORED_LINKS: tuple[tuple[int, int], ...] = ((ROOT, 1), (CHEST, 1), (RIGHT_THIGH, 0), (LEFT_THIGH, 0))

#: Base orientation that stands the y-up body up, facing +x (pybullet Euler, rad).
BASE_EULER = (math.pi / 2, 0.0, 0.0)


def _config(**angles: float) -> np.ndarray:
    q = np.zeros(len(JOINTS))
    for name, value in angles.items():
        q[JOINT_NAMES.index(name)] = value
    return q


#: Pre-sitting configuration C_pre: thighs forward and horizontal, calves 45° below horizontal,
#: chest reclined by π/10 (chest_rotz is sagittal flexion).
C_PRE: np.ndarray = _config(chest_rotz=math.pi / 10, right_hip_rotz=math.pi / 2, left_hip_rotz=math.pi / 2,
                            right_knee=-math.pi / 4, left_knee=-math.pi / 4)
#: Key sitting configuration C_key: chest reclined 30°, thighs 15° below horizontal, knees 90°.
C_KEY: np.ndarray = _config(chest_rotz=math.pi / 6, right_hip_rotz=5 * math.pi / 12,
                            left_hip_rotz=5 * math.pi / 12, right_knee=-math.pi / 2, left_knee=-math.pi / 2)

#: Joints the reference keeps locked by velocity motors (chest roll/yaw, shoulder yaw/roll).
LOCKED_JOINTS: tuple[int, ...] = (2, 3, 7, 8, 10, 11)
#: Joint held by a weak position spring at 0 in the reference (chest flexion about x).
SPRUNG_JOINT: int = 1

#: Perching configuration: chest leaning 10° forward, thighs horizontal, knees 90° (how one
#: holds oneself on a stool; the backless-seat test drops it with ``motors="perch"``).
C_PERCH: np.ndarray = _config(chest_rotz=-math.pi / 18, right_hip_rotz=math.pi / 2, left_hip_rotz=math.pi / 2,
                              right_knee=-math.pi / 2, left_knee=-math.pi / 2)

#: The agent's joint modes (``add_agent(motors=...)``): "reference" locks ``LOCKED_JOINTS`` and
#: springs ``SPRUNG_JOINT``; "passive" frees every joint; "perch" locks every joint but the
#: knees (a body that holds its trunk and thighs, as a person perching on a stool does, while
#: its lower legs hang and find the floor).
MOTOR_MODES = ("reference", "passive", "perch")


def locked_joints(motors: str) -> tuple[int, ...]:
    """Joints an engine holds at their initial angle under ``motors`` (see ``MOTOR_MODES``)."""
    if motors == "reference":
        return LOCKED_JOINTS
    if motors == "passive":
        return ()
    if motors == "perch":
        return tuple(j for j, spec in enumerate(JOINTS) if spec.kind == "revolute" and j not in (RIGHT_CALF, LEFT_CALF))
    raise ValueError(f"unknown motors {motors!r} (choose {', '.join(MOTOR_MODES)})")


def agent_scale(extents_m, s: AgentSettings | None = None) -> float:
    """Body scale for an object with OBB extents ``extents_m`` (sorted or not).

    ``scale = scale_at_ref + (middle extent − scale_ref_extent_m) · scale_slope_per_m``, clipped
    to ``[scale_min, scale_max]`` (reference: 0.22 + (e_mid − 0.6)·0.4 in [1/8, 0.36]).
    """
    s = s or AgentSettings()
    if s.scaling == "fixed":
        return float(s.scale_at_ref)
    mid = float(np.sort(np.asarray(extents_m, float))[1])
    scale = s.scale_at_ref + (mid - s.scale_ref_extent_m) * s.scale_slope_per_m
    return float(np.clip(scale, s.scale_min, s.scale_max))


@dataclass(frozen=True)
class AgentModel:
    """The body at one scale, ready for an engine.

    Attributes
    ----------
    scale : float
        Length factor applied to the unit body.
    link_masses_kg : (19,) float
        Mass of each link in ``LINKS`` order.
    settings : AgentSettings
    """

    scale: float
    link_masses_kg: tuple[float, ...]
    settings: AgentSettings

    @property
    def total_mass_kg(self) -> float:
        return float(sum(self.link_masses_kg))

    def link_inertia(self, i: int) -> np.ndarray:
        """Principal moments (kg·m², link axes, about the shape centre) of link ``i`` of LINKS."""
        spec = LINKS[i]
        m = self.link_masses_kg[i]
        r = spec.radius * self.scale
        if spec.shape == "sphere":
            return np.full(3, 0.4 * m * r * r)
        if spec.shape == "capsule":
            return _capsule_inertia(m, r, spec.length * self.scale)
        # Helper links: a tiny isotropic inertia keeps every articulated inertia invertible.
        return np.full(3, 1e-6 if m > 0 else 0.0)

    @cached_property
    def urdf(self) -> str:
        """URDF text of the scaled body (y-up; place it with ``BASE_EULER``)."""
        return _urdf(self)

    @property
    def standing_height_m(self) -> float:
        """Height of the body's bounding box in the zero configuration."""
        return 6.2574 * self.scale

    @property
    def thigh_radius_m(self) -> float:
        """Radius of the thigh capsules (m)."""
        return self.scale * next(spec.radius for spec in LINKS if spec.name == "right_hip")

    @property
    def thigh_length_m(self) -> float:
        """Hip joint to knee joint (m)."""
        return self.scale * abs(next(j for j in JOINTS if j.name == "right_knee").origin[1])

    @property
    def standing_hip_height_m(self) -> float:
        """Height of the hip joints above the soles with the legs straight (m): the highest seat
        this body can sit down on without climbing onto it."""
        knee = next(j for j in JOINTS if j.name == "right_knee")
        calf = next(spec for spec in LINKS if spec.name == "right_knee")
        return self.scale * (abs(knee.origin[1]) + abs(calf.offset[1]) + calf.length / 2 + calf.radius)

    @property
    def hip_breadth_m(self) -> float:
        """Across the thighs at the hips, outer side to outer side (m): the seat a sitter needs."""
        hip = next(j for j in JOINTS if j.name == "left_hip_rotx")
        return 2.0 * (self.scale * abs(hip.origin[2]) + self.thigh_radius_m)

    @property
    def shoulder_width_m(self) -> float:
        """Across the upper arms at the shoulders (m): the room one sitter takes on a bench."""
        arm = next(spec for spec in LINKS if spec.name == "left_shoulder")
        return self.scale * 2.0 * (abs(_SH_L[2]) + arm.radius)

    @property
    def pelvis_floor_height_m(self) -> float:
        """Highest the base frame (hip level) can be while the pelvis sphere touches a floor.

        The pelvis is a sphere of radius r whose centre lies a distance d from the base frame,
        so a pelvis resting on the floor puts the base at most r + d above it (m).
        """
        root = next(spec for spec in LINKS if spec.name == "root")
        return self.scale * (root.radius + float(np.linalg.norm(root.offset)))


def build_agent(extents_m, s: AgentSettings | None = None) -> AgentModel:
    """The agent scaled to an object with OBB extents ``extents_m`` (method sheet §4.4)."""
    s = s or AgentSettings()
    scale = agent_scale(extents_m, s)
    factor = 1.0 if s.mass_scaling == "fixed" else (scale / s.scale_at_ref) ** 3
    masses = []
    for spec in LINKS:
        arm = spec.name in ("left_shoulder", "right_shoulder")
        masses.append(0.0 if (arm and not s.upper_arms) else spec.mass_kg * factor)
    return AgentModel(scale=scale, link_masses_kg=tuple(masses), settings=s)


def _capsule_inertia(m: float, r: float, h: float) -> np.ndarray:
    """Solid capsule (cylinder of length h + two hemispheres of radius r) with axis y."""
    if m <= 0:
        return np.zeros(3)
    v_cyl = math.pi * r * r * h
    v_sph = 4.0 / 3.0 * math.pi * r ** 3
    m_cyl = m * v_cyl / (v_cyl + v_sph)
    m_hs = 0.5 * (m - m_cyl)  # each hemisphere
    axial = m_cyl * r * r / 2 + 2 * m_hs * 2 * r * r / 5
    # Hemisphere about its own COM (3r/8 from the flat face), shifted to the capsule centre.
    d = h / 2 + 3 * r / 8
    hemi_own = 83.0 / 320.0 * m_hs * r * r
    transverse = m_cyl * (3 * r * r + h * h) / 12 + 2 * (hemi_own + m_hs * d * d)
    return np.array([transverse, axial, transverse])


def _fmt(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def _urdf(model: AgentModel) -> str:
    k = model.scale
    s = model.settings
    lines = ['<?xml version="1.0"?>', '<robot name="chair_imagination_agent">']
    for i, spec in enumerate(LINKS):
        arm = spec.name in ("left_shoulder", "right_shoulder")
        has_shape = spec.shape != "none" and not (arm and not s.upper_arms)
        m = model.link_masses_kg[i]
        I = model.link_inertia(i)
        offset = np.asarray(spec.offset) * k
        lines.append(f'  <link name="{spec.name}">')
        lines.append("    <inertial>")
        lines.append(f'      <origin xyz="{_fmt(offset)}" rpy="0 0 0"/>')
        lines.append(f'      <mass value="{m:.9g}"/>')
        lines.append(f'      <inertia ixx="{I[0]:.9g}" ixy="0" ixz="0" iyy="{I[1]:.9g}" iyz="0" izz="{I[2]:.9g}"/>')
        lines.append("    </inertial>")
        if has_shape:
            lines.append("    <collision>")
            if spec.shape == "sphere":
                lines.append(f'      <origin xyz="{_fmt(offset)}" rpy="0 0 0"/>')
                lines.append(f'      <geometry><sphere radius="{spec.radius * k:.9g}"/></geometry>')
            else:
                # URDF capsules lie along z; turn them onto the link's y axis.
                lines.append(f'      <origin xyz="{_fmt(offset)}" rpy="{-math.pi / 2:.9g} 0 0"/>')
                lines.append(f'      <geometry><capsule radius="{spec.radius * k:.9g}" length="{spec.length * k:.9g}"/></geometry>')
            lines.append("    </collision>")
        lines.append("  </link>")
    for j in JOINTS:
        lines.append(f'  <joint name="{j.name}" type="{j.kind}">')
        lines.append(f'    <parent link="{j.parent}"/>')
        lines.append(f'    <child link="{j.child}"/>')
        lines.append(f'    <origin xyz="{_fmt(np.asarray(j.origin) * k)}" rpy="0 0 0"/>')
        if j.kind == "revolute":
            lines.append(f'    <axis xyz="{_fmt(j.axis)}"/>')
            lines.append(f'    <limit lower="{j.lower:.9g}" upper="{j.upper:.9g}" effort="{j.effort:.9g}" velocity="0.5"/>')
            lines.append(f'    <dynamics damping="{j.damping:.9g}" friction="{j.friction:.9g}"/>')
        lines.append("  </joint>")
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------- kinematics
def forward_kinematics(q, *, scale: float = 1.0, base_position=(0.0, 0.0, 0.0),
                       base_euler=BASE_EULER) -> tuple[np.ndarray, np.ndarray]:
    """World frames of every joint's child link for joint vector ``q`` (18,).

    Returns
    -------
    positions : (18, 3) float
        Link frame origins, metres, world frame.
    R_world_link : (18, 3, 3) float
        Link orientations (columns: link x, y, z axes in world coordinates).
    """
    q = np.asarray(q, float)
    R_base = Rotation.from_euler("xyz", base_euler).as_matrix()
    frames = {"base": (np.asarray(base_position, float), R_base)}
    pos = np.zeros((len(JOINTS), 3))
    rot = np.zeros((len(JOINTS), 3, 3))
    for idx, j in enumerate(JOINTS):
        p_parent, R_parent = frames[j.parent]
        p = p_parent + R_parent @ (np.asarray(j.origin) * scale)
        R = R_parent
        if j.kind == "revolute":
            R = R_parent @ Rotation.from_rotvec(np.asarray(j.axis) * q[idx]).as_matrix()
        frames[j.child] = (p, R)
        pos[idx], rot[idx] = p, R
    return pos, rot


def link_reference_axes(kind: str = "key_configuration") -> np.ndarray:
    """Reference directions (4, 3) of the scored links (pelvis, chest, right/left thigh).

    ``"key_configuration"``: the scored axes of the agent in C_key facing +x (paper).
    ``"reference"``: the fixed world directions of the authors' code (pelvis up, chest 30°
    reclined, thighs horizontal).  Read-only and computed once per kind: every sitting trial
    asks for it (forward kinematics of C_key costs about 0.5 ms).
    """
    return _link_reference_axes(kind)


@lru_cache(maxsize=None)
def _link_reference_axes(kind: str) -> np.ndarray:
    axes = _compute_link_reference_axes(kind)
    axes.setflags(write=False)
    return axes


def _compute_link_reference_axes(kind: str) -> np.ndarray:
    if kind == "reference":
        up = np.array([0.0, 0.0, 1.0])
        chest = np.array([-0.5, 0.0, math.sqrt(3) / 2])
        return np.stack([up, chest, up, up])
    if kind != "key_configuration":
        raise ValueError(kind)
    _, rot = forward_kinematics(C_KEY)
    return np.stack([rot[link][:, axis] for link, axis in SCORED_LINKS])


def collision_shapes(q, *, scale: float, base_position=(0.0, 0.0, 0.0), base_euler=BASE_EULER,
                     upper_arms: bool = True) -> list[tuple[np.ndarray, np.ndarray | None, float]]:
    """Every collision shape for joint vector ``q``, world frame: (centre (3,) m, half axis (3,) m
    of a capsule or None for a sphere, radius m), in ``LINKS`` order."""
    pos, rot = forward_kinematics(q, scale=scale, base_position=base_position, base_euler=base_euler)
    link_of = {j.child: i for i, j in enumerate(JOINTS)}
    shapes = []
    for spec in LINKS:
        if spec.shape == "none" or spec.name not in link_of:
            continue
        if not upper_arms and spec.name in ("left_shoulder", "right_shoulder"):
            continue
        i = link_of[spec.name]
        c = pos[i] + rot[i] @ (np.asarray(spec.offset) * scale)
        half = 0.5 * spec.length * scale * rot[i][:, 1] if spec.shape == "capsule" else None
        shapes.append((c, half, spec.radius * scale))
    return shapes


def shape_points(q, *, scale: float, base_position=(0.0, 0.0, 0.0), base_euler=BASE_EULER,
                 upper_arms: bool = True) -> np.ndarray:
    """Extreme points of every collision shape (for bounding-height queries), world frame."""
    pts = []
    for c, half, r in collision_shapes(q, scale=scale, base_position=base_position, base_euler=base_euler,
                                       upper_arms=upper_arms):
        for e in ([c] if half is None else [c - half, c + half]):
            pts.extend([e + d * r for d in np.vstack([np.eye(3), -np.eye(3)])])
    return np.asarray(pts)
