"""Every tunable number of the method, in one typed settings object.

The defaults are the paper's values (``docs/method.md`` of the shared docs
gathers them); where the paper is silent, the authors' reference code's
effective behaviour is the default.  Every place where the paper and the
reference code disagree is a named *variant* (a ``Literal`` string setting),
so both can be run and compared on data.

Settings are frozen dataclasses grouped by pipeline stage.  They round-trip
through plain dicts and TOML::

    s = Settings()                          # the paper
    s = Settings.preset("fast")             # the fast mode (same protocol, shortcuts on)
    s = s.replace(decision={"S_thr": 4.0})  # a modified copy
    s = Settings.from_toml("my.toml")       # partial files override the defaults
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Literal, get_args, get_origin, get_type_hints

import tomli_w

from ._proc import to_jsonable

__all__ = [
    "PreprocessSettings",
    "StabilitySettings",
    "AgentSettings",
    "SittingSettings",
    "AffordanceSettings",
    "DecisionSettings",
    "SeatSettings",
    "Settings",
    "SettingsError",
    "PRESETS",
    "DEFAULT_PRESET",
    "TRIAL_SKIPPING_SHORTCUTS",
]


class SettingsError(ValueError):
    """A settings file or override names an unknown key or holds a bad value."""


def _positive(v) -> bool:
    return v > 0


def _non_negative(v) -> bool:
    return v >= 0


def _at_least_one(v) -> bool:
    return v >= 1


def _unit_interval(v) -> bool:
    return 0 <= v <= 1


def _whole_turn(v) -> bool:
    """A grid step that divides 2π into a whole number of steps (the orientation grid)."""
    return 0 < v <= math.pi and abs(2 * math.pi / v - round(2 * math.pi / v)) < 1e-6


_RULES = {  # check -> what the message says a value must be
    _positive: "be > 0", _non_negative: "be >= 0", _at_least_one: "be >= 1", _unit_interval: "lie in [0, 1]",
    _whole_turn: "divide 2π into a whole number of steps (e.g. π/10)",
}

#: Value ranges, checked whenever a settings object is built (scikit-learn's parameter
#: constraints, here).  Types are checked when a file or an override is read (``_coerce``).
_RANGES: dict[str, dict[str, object]] = {
    "preprocess": {
        **dict.fromkeys(("density_kg_m3", "coacd_threshold", "coacd_preprocess_resolution", "coacd_resolution",
                         "coacd_mcts_iterations", "coacd_mcts_depth", "coacd_mcts_nodes", "vhacd_resolution",
                         "decomposition_timeout_s", "refine_tol_m", "refine_open_m", "refine_min_area_m2",
                         "simplify_above_faces", "simplify_target_faces", "min_extent_m", "max_extent_m"), _positive),
        "max_hull_vertices": _at_least_one, "max_hulls": _non_negative, "vhacd_min_voxel_m": _non_negative,
    },
    "stability": {
        "grid_step_rad": _whole_turn,
        **dict.fromkeys(("time_step_s", "pos_threshold_m", "rot_threshold_frobenius", "rot_threshold_rad",
                         "equiv_threshold_frobenius", "equiv_threshold_rad", "equiv_z_threshold_m",
                         "equiv_axis_threshold", "gravity_mps2"), _positive),
        **dict.fromkeys(("max_steps", "window_steps", "solver_iterations"), _at_least_one),
        **dict.fromkeys(("drop_clearance_m", "lateral_friction", "gravity_noise_mps2", "rest_poses"), _non_negative),
        "restitution": _unit_interval,
    },
    "agent": {
        **dict.fromkeys(("scale_at_ref", "scale_ref_extent_m", "scale_min", "scale_max", "mass_kg"), _positive),
        "lateral_friction": _non_negative, "restitution": _unit_interval,
    },
    "sitting": {
        **dict.fromkeys(("yaw_count", "position_count", "steps", "solver_iterations", "settle_window_steps"),
                        _at_least_one),
        **dict.fromkeys(("time_step_s", "gravity_mps2", "settle_base_speed_mps", "settle_joint_speed_rad_s",
                         "seat_depth_cell_m", "support_cell_m"), _positive),
        "check_every_steps": _at_least_one, "seat_gap_bridge_m": _non_negative,
        **dict.fromkeys(("tumbled_link_score", "sit_offset_fraction", "drop_height_m", "drop_clearance_m", "backrest_rise_m", "backrest_seat_ahead_m",
                         "back_rise_m", "back_reach_m",
                         "backrest_max_height_m", "backrest_front_within_m",
                         "object_lateral_friction", "fallen_pelvis_margin_m", "tumbled_after_steps"), _non_negative),
    },
    "affordance": {
        **dict.fromkeys(("J_thr", "L_thr"), _positive),
        **dict.fromkeys(("link_threefold", "H_min_m", "P_thr", "contact_margin_m", "min_seat_depth_m", "min_back_width_m",
                         "wide_back_m",
                         "min_seat_width_m", "max_seat_hole_radius_m", "max_seat_hollow_depth_m",
                         "max_high_seat_width_m"), _non_negative),
        **dict.fromkeys(("seat_height_tolerance_m", "seat_hole_depth_m", "seat_hollow_reach_m", "high_seat_height_m"),
                        _positive),
    },
    "decision": {"S_thr": _non_negative, "N_thr": _at_least_one, "s_thr": _non_negative,
                 "candidate_height_power": _positive, "min_N_for_S": _at_least_one},
    "seats": {**dict.fromkeys(("probes_per_side", "perch_yaws", "perch_poses"), _non_negative),
              **dict.fromkeys(("probe_spacing", "seat_spacing", "height_tolerance_m", "perch_max_tilt_rad"), _positive),
              "perch_min": _at_least_one, "perch_overhang": _unit_interval},
}

#: (section, field, length) of the per-joint and per-link vectors.
_LENGTHS = (("affordance", "joint_weights", 18), ("affordance", "joint_threefold_lo", 18),
            ("affordance", "joint_threefold_hi", 18), ("affordance", "link_weights", 4))

#: (section, smaller, larger): pairs of bounds that must be ordered.
_ORDERED = (("preprocess", "min_extent_m", "max_extent_m"), ("agent", "scale_min", "scale_max"),
            ("affordance", "H_min_m", "H_max_m"), ("stability", "window_steps", "max_steps"),
            ("preprocess", "simplify_target_faces", "simplify_above_faces"))


def _check_ranges(section: str, obj) -> None:
    """Raise :class:`SettingsError` naming the first value out of its range."""
    for name, rule in _RANGES.get(section, {}).items():
        value = getattr(obj, name, None)
        if value is None or isinstance(value, bool):
            continue
        try:
            ok = rule(value)
        except TypeError:
            continue  # a wrong type: reported by _coerce where it was read
        if not ok:
            raise SettingsError(f"{section}.{name} must {_RULES[rule]}, not {value!r}")
    for sec, name, n in _LENGTHS:
        if sec == section and len(getattr(obj, name)) != n:
            raise SettingsError(f"{section}.{name} must have {n} values, not {len(getattr(obj, name))}")
    for sec, lo, hi in _ORDERED:
        if sec == section and not getattr(obj, lo) <= getattr(obj, hi):
            raise SettingsError(f"{section}.{lo} ({getattr(obj, lo)!r}) must not exceed {section}.{hi} "
                                f"({getattr(obj, hi)!r})")


@dataclass(frozen=True)
class PreprocessSettings:
    """Mesh preparation: OBB frame, convex decomposition, mass properties.

    Attributes
    ----------
    density_kg_m3 : float
        Uniform density used for mass, centre of mass and inertia (paper: 600, "comparable to wood").
    decomposition : {"vhacd", "coacd", "convex_hull"}
        Decomposer for the parts of the mesh that are not convex already (convex connected parts
        always become their own hull): V-HACD 2 through ``pybullet.vhacd`` (the reference's
        algorithm; default), CoACD, or one convex hull of those parts.
    coacd_threshold : float
        CoACD concavity threshold (its own default 0.05; lower gives more hulls).
    coacd_preprocess_mode : {"auto", "on", "off"}
        CoACD's manifold pre-processing; "auto" runs it only on non-manifold input.
    coacd_preprocess_resolution : int
        Voxel resolution of that pre-processing.
    coacd_resolution : int
        Surface sampling resolution of CoACD's cost function.
    coacd_mcts_iterations, coacd_mcts_depth, coacd_mcts_nodes : int
        CoACD's Monte-Carlo tree search budget (its defaults: 150, 3, 20).
    coacd_max_hulls : int
        Merge hulls down to at most this many (-1: no limit).
    max_hull_vertices : int
        Vertices per hull at most (the reference's V-HACD used 32).
    max_hulls : int
        Greedily merge hulls (least added volume first) down to at most this many; 0: no cap.
        Collision cost grows with the hull count; V-HACD returns up to ~130 hulls on dev meshes.
    decomposition_timeout_s : float
        Time limit of the decomposer (it runs in a child process); past it, each remaining
        connected part becomes one convex hull (a coarser collision model) and a warning is logged.
    vhacd_resolution : int
        Voxel count when ``decomposition = "vhacd"`` (the reference passed 1e6; 1e5 keeps the
        seat/back concavities of furniture at a tenth of the time).
    vhacd_min_voxel_m : float
        Smallest V-HACD voxel edge (0: no floor).  V-HACD spreads ``vhacd_resolution`` voxels over
        the bounding box whatever its size, so a 20 cm bottle gets 4 mm voxels and 100+ hulls
        that are then merged down to ``max_hulls``; with a floor, small objects get fewer voxels
        (at least 10,000), objects above about 0.1 m³ of bounding box are unaffected.  ``fast``:
        1 cm (dev set: 17 of 144 objects get other hulls, every verdict, N and S unchanged,
        preprocessing 23 % cheaper).
    canonical_frame : bool
        Fix the OBB frame by the shape: trimesh returns the box's axes with signs (and, among
        equal extents, an order) that depend on how the input happens to be turned, and the drop
        grid, the sitting yaws and the decomposition's voxels all follow that frame.  With this
        on, each axis points to the side of the surface's positive third moment and ties are
        ordered by the second moment (``preprocess.canonical_axes``), and the OBB-frame
        coordinates are rounded to 1 µm: a turned copy of a mesh gives the same numbers.  Off in
        the paper; on in ``faithful`` and ``fast``.
    refine_hulls : bool
        Split the collision hulls that fill concavities a body could enter, and merge back only
        what does not fill (``chair_imagination.fidelity``): seen from each of the six OBB
        directions, no hull may stand more than ``refine_tol_m`` above the mesh's top surface
        over a region at least ``refine_open_m`` wide and ``refine_min_area_m2`` in area.
        V-HACD stops splitting once the volume it fills is a small share of the whole, which
        the well of an armchair's seat or a sofa's seat is; on triangle soup it can return one
        hull for a sofa.  The mass properties still come from the decomposition.  Off in the
        paper; on in ``faithful`` and ``fast``.
    refine_tol_m : float
        Height a hull may stand above the mesh (2 cm).
    refine_open_m : float
        Filled regions narrower than this are ignored (10 cm: a thigh does not enter them).
    refine_min_area_m2 : float
        Filled area (per direction, and per hull) below which nothing is refined.
    mass_source : {"hulls", "mesh_if_watertight"}
        Where mass properties come from.  "hulls" integrates the convex hulls, as the reference
        does (meshlab on the V-HACD mesh); it works for every mesh, watertight or not.
        "mesh_if_watertight" uses the input surface when it is closed and falls back to the hulls.
    simplify_above_faces : int
        Meshes with more faces are simplified (quadric decimation) before decomposition.
    simplify_target_faces : int
        Face count to simplify to.
    min_extent_m, max_extent_m : float
        Plausible size range of the largest extent after unit conversion; outside it the input
        is rejected with a message suggesting ``--units`` / ``--scale``.
    cache : bool
        Keep decompositions on disk, keyed by mesh content and these settings.
    cache_dir : str
        Cache folder; "" means ``$CHAIR_IMAGINATION_CACHE`` or ``~/.cache/chair-imagination``.
    """

    def __post_init__(self) -> None:
        _check_ranges("preprocess", self)

    density_kg_m3: float = 600.0
    decomposition: Literal["vhacd", "coacd", "convex_hull"] = "vhacd"
    coacd_threshold: float = 0.05
    coacd_preprocess_mode: Literal["auto", "on", "off"] = "auto"
    coacd_preprocess_resolution: int = 50
    coacd_resolution: int = 2000
    coacd_mcts_iterations: int = 150
    coacd_mcts_depth: int = 3
    coacd_mcts_nodes: int = 20
    coacd_max_hulls: int = -1
    max_hull_vertices: int = 32
    max_hulls: int = 32
    vhacd_resolution: int = 100_000
    vhacd_min_voxel_m: float = 0.0
    decomposition_timeout_s: float = 120.0
    canonical_frame: bool = False
    refine_hulls: bool = False
    refine_tol_m: float = 0.02
    refine_open_m: float = 0.10
    refine_min_area_m2: float = 0.01
    mass_source: Literal["hulls", "mesh_if_watertight"] = "hulls"
    simplify_above_faces: int = 100_000
    simplify_target_faces: int = 20_000
    min_extent_m: float = 0.02
    max_extent_m: float = 10.0
    cache: bool = True
    cache_dir: str = ""


@dataclass(frozen=True)
class StabilitySettings:
    """Stable pose imagination: the drops (method sheet §3, paper §III-A).

    Attributes
    ----------
    grid_step_rad : float
        Roll/pitch increment of the drop orientations over [0, 2π) (paper π/10; reference 2π/15).
    drop_clearance_m : float
        The OBB centre is released at ½‖OBB diagonal‖ plus this height (paper: 5 cm).
    time_step_s : float
        Physics step (1/240 s in paper and code).
    max_steps : int
        Steps per drop (paper 1000; reference 1200).
    window_steps : int
        Stability window at the end of a drop (paper: last 50 steps).
    pos_threshold_m : float
        Sum of COM displacements over the window at most this (reference 0.01 m).
    rot_threshold_frobenius : float
        Sum of ‖R_i − R_{i−1}‖_F over the window at most this, when ``rotation_metric`` is
        "frobenius" (default 0.01·√2, the Frobenius size of a 0.01 rad rotation).
    rot_threshold_rad : float
        Sum of rotation angles over the window at most this, when ``rotation_metric`` is
        "angle" (reference 0.01 rad).
    rotation_metric : {"frobenius", "angle"}
        How a change of orientation is measured: the paper's Frobenius norm or the reference's
        rotation angle.  Paper: the choice does not change results.
    equivalence : {"up_vector", "paper", "reference"}
        When two stable poses are one (equal up to yaw and x-y translation).
        "paper": ‖R(α,β,0) − R(α',β',0)‖_F < ``equiv_threshold_frobenius`` and
        |z − z'| < ``equiv_z_threshold_m``, with (α, β) the Euler roll and pitch.
        "reference": relative rotation angle < ``equiv_threshold_rad``, or a relative rotation
        about the vertical (1 − |a_z| < ``equiv_axis_threshold``) with |Δz| below the z threshold.
        "up_vector" (default): the world up axes expressed in the body frame differ by less than
        ``equiv_threshold_rad`` and |Δz| is below the z threshold.  It is the paper's criterion
        ("equal roll, pitch and height") without its Euler-angle singularity: at pitch ±π/2
        (an object lying on its smallest OBB face, common for tables and boards) roll and yaw
        are mixed, so the paper's test keeps the same pose once per landing yaw.  Measured: 6
        instead of 35 poses for a dev-set table (m_90a1cd61ef), 9 instead of 17 for a chair
        (m_1f6f0ff568), the same classes otherwise; every extra class costs 54 sitting trials.
    equiv_threshold_frobenius : float
        Rotation threshold of the "paper" test (0.05·√2: the size of a 0.05 rad rotation).
    equiv_threshold_rad : float
        Rotation threshold of the "reference" and "up_vector" tests (reference 0.05 rad).
    equiv_z_threshold_m : float
        Threshold on the COM height difference (reference 0.05 m).
    equiv_axis_threshold : float
        Vertical-axis tolerance of the "reference" equivalence (0.05).
    restitution : float
        Effective coefficient of restitution object–ground (paper 0.1; the reference's
        effective value is 0 because pybullet multiplies the plane's 0 with the object's 0.1).
    lateral_friction : float
        Effective Coulomb friction object–ground (1.0 in the reference).
    gravity_mps2 : float
        Gravity magnitude (paper and code: 10).
    gravity_noise_mps2 : float
        Reference-only random horizontal gravity (0..this in +x and +y, redrawn every step);
        0 disables it (the paper has none).  When on, it is drawn from the seeded generator.
    solver_iterations : int
        Constraint solver iterations per step (pybullet default 50).
    early_stop : bool
        Stop a drop once the stability test holds over a running window of ``window_steps``
        (a shortcut of the fast mode; the faithful mode always runs ``max_steps``).
    rest_poses : int
        Also set the object down at rest (1 mm above the floor) in its ``rest_poses`` most likely
        quasi-static resting orientations (the faces of its convex hull over which the centre of
        mass lies) and let it settle, after the grid's drops.  The drops start ½ diagonal + 5 cm
        up, and the impact can topple a light, tall object out of a pose it keeps when set down
        (a sled-base chair on thin runners: all 400 drops end on its back); the same settle test
        decides.  0: only the grid (the paper); ``faithful`` and ``fast``: 8.
    fold_euler_symmetry : bool
        Skip the grid orientations (α, β) with α ≥ π whose twin (α − π, π − β) equals them up
        to a yaw of π, and so drops to the same pose up to yaw (fast mode).
    """

    def __post_init__(self) -> None:
        _check_ranges("stability", self)

    grid_step_rad: float = math.pi / 10
    drop_clearance_m: float = 0.05
    time_step_s: float = 1.0 / 240.0
    max_steps: int = 1000
    window_steps: int = 50
    pos_threshold_m: float = 0.01
    rot_threshold_frobenius: float = 0.01 * math.sqrt(2.0)
    rot_threshold_rad: float = 0.01
    rotation_metric: Literal["frobenius", "angle"] = "frobenius"
    equivalence: Literal["up_vector", "paper", "reference"] = "up_vector"
    equiv_threshold_frobenius: float = 0.05 * math.sqrt(2.0)
    equiv_threshold_rad: float = 0.05
    equiv_z_threshold_m: float = 0.05
    equiv_axis_threshold: float = 0.05
    restitution: float = 0.1
    lateral_friction: float = 1.0
    gravity_mps2: float = 10.0
    gravity_noise_mps2: float = 0.0
    solver_iterations: int = 50
    early_stop: bool = False
    rest_poses: int = 0
    fold_euler_symmetry: bool = False


@dataclass(frozen=True)
class AgentSettings:
    """The articulated human body and its scaling to the object (method sheet §4).

    Attributes
    ----------
    scaling : {"object", "fixed"}
        "object" (paper and reference): the body is scaled linearly with the object's middle OBB
        extent (below).  "fixed": the body has scale ``scale_at_ref`` whatever the object (for
        metric inputs, a person's size does not depend on the furniture).
    scale_at_ref : float
        Body scale (1 = the unit body of 6.26 m standing height) for an object whose middle
        OBB extent is ``scale_ref_extent_m`` (reference: 0.22, i.e. 1.38 m tall); the scale of
        every object with ``scaling = "fixed"``.
    scale_ref_extent_m : float
        Reference middle extent (0.60 m).
    scale_slope_per_m : float
        Change of scale per metre of middle extent (0.4).
    scale_min, scale_max : float
        Clip of the scale (1/8 and 0.36: 0.78 m to 2.25 m tall).
    mass_kg : float
        Total body mass at ``scale_at_ref``, split over the links as in the reference (64 kg).
    mass_scaling : {"fixed", "cubic"}
        "fixed": the same mass at every scale (reference: pybullet's globalScaling does not
        scale mass).  "cubic": mass ∝ scale³ relative to ``scale_at_ref`` (a body of constant
        density, one reading of the paper's "we scale the agent's size").
    upper_arms : bool
        Keep the two upper-arm links (reference and the paper's 9-link count: yes).
    motors : {"reference", "passive"}
        "reference": chest roll/yaw and the shoulders stay locked by velocity motors and chest
        flexion has a weak position spring, as in the authors' code; "passive": every joint
        moves freely under its limits, damping and friction.
    lateral_friction : float
        Friction coefficient of every agent link (1.0).
    restitution : float
        Agent restitution (paper e_human = 0).
    """

    def __post_init__(self) -> None:
        _check_ranges("agent", self)

    scaling: Literal["object", "fixed"] = "object"
    scale_at_ref: float = 0.22
    scale_ref_extent_m: float = 0.60
    scale_slope_per_m: float = 0.4
    scale_min: float = 0.125
    scale_max: float = 0.36
    mass_kg: float = 64.0
    mass_scaling: Literal["fixed", "cubic"] = "fixed"
    upper_arms: bool = True
    motors: Literal["reference", "passive"] = "reference"
    lateral_friction: float = 1.0
    restitution: float = 0.0


@dataclass(frozen=True)
class SittingSettings:
    """Functional pose imagination: the sitting trials (method sheet §5, paper §III-B).

    Attributes
    ----------
    yaw_count : int
        Object yaws per stable pose (18: Δγ = π/9).
    position_count : int
        Drop positions along +x per yaw (3: 0, L_sit, 2·L_sit).
    sit_offset_fraction : float
        L_sit as a fraction of the smallest OBB extent (0.1).
    drop_height_m : float
        The agent's base is released this far above the object's top (15 cm, not scaled).
    drop_height_rule : {"top", "clearance"}
        "top" (paper): the base at ``drop_height_m`` above the object's highest point, wherever
        the body is.  "clearance": as low as the body's shapes (in the pre-sitting
        configuration) clear the object's top surface beneath them by ``drop_clearance_m``,
        and never higher than "top": a body is lowered onto a seat in front of a tall back, not
        dropped from above the back.  It places the trials of the functional-pose search; the
        probes for a chair's other seats (``seats``) keep the paper's release.
    drop_clearance_m : float
        Gap between the body's lowest shape and the top surface beneath it under "clearance".
    drop_origin : {"obb_centre", "support", "backrest"}
        Where the three drop positions start (at yaw 0, before turning with the object).
        "obb_centre" (paper): the OBB centre.  "support": the OBB centre when it is over an
        upward-facing surface in the sitting-height window (every ordinary chair: the paper's
        trials), else the nearest point at mid-depth of such a surface (80 % of its deepest
        point's distance from the edge), so that objects whose centre is over empty space
        (corner sofas, L-shaped benches) are sat on at all.  "backrest": per yaw, the point of
        the seat nearest the "support" origin where a body facing that way has a backrest
        behind it (the top surface rises ``backrest_rise_m`` between ``backrest_gap_m`` behind
        it) and seat ``backrest_seat_ahead_m`` in front of it, as a person picks where to sit;
        the "support" origin for the yaws where no such point exists (a long sofa, a corner
        sofa, an armchair whose OBB centre is off the seat).
    backrest_rise_m : float
        "backrest" origins: how far above the seat the surface behind must rise (25 cm: a
        backrest, not an armrest, which rises 15-25 cm).
    backrest_gap_m : (float, float)
        "backrest" origins: the rise lies this far behind the drop point, not closer (the
        pelvis needs the room) and not farther (10 to 25 cm).
    backrest_max_height_m : float
        "backrest" origins: only seats up to this height (0: any in the sitting-height window).
    backrest_front_within_m : float
        "backrest" origins: only seat points whose front edge (the surface drops 20 cm or
        ends) lies within this distance ahead, and 30° to either side (0: no limit).
    backrest_seat_ahead_m : float
        "backrest" origins: the seat goes on at least this far in front of the drop point.
    steps : int
        Steps per trial (reference 500; the paper gives none).
    time_step_s : float
        Physics step (1/240 s).
    gravity_mps2 : float
        Gravity magnitude (10).
    solver_iterations : int
        Constraint solver iterations (pybullet default 50).
    object_dynamic : bool
        The object may move under the agent (reference: yes).
    object_lateral_friction : float
        Object friction in the trials (1.0).
    early_stop : bool
        End a trial once the agent has settled, has clearly fallen to the floor or has tumbled
        far from any sitting (fast mode).
    settle_window_steps : int
        Early stop: the trial counts as settled when the agent's base, the object and the joints
        weighed by the joint score stayed below the tolerances below for this many steps.
    settle_base_speed_mps, settle_joint_speed_rad_s : float
        Speed tolerances of that test (linear speeds; angular speeds and joint rates).
    fallen_pelvis_margin_m : float
        Early stop: the trial has failed once the agent lies on the floor: its base (hip level)
        less than this above the height at which the pelvis sphere rests on the floor
        (``AgentModel.pelvis_floor_height_m``: 0.17 m for the 1.69 m body), the agent touching
        the floor and no thigh touching the object.
    tumbled_link_score : float
        Early stop: the trial has failed once, ``tumbled_after_steps`` or more into it, the link
        score L exceeds this (10·L_thr: pelvis, chest and thighs turned on average about 65° or
        more from sitting; the body has tipped over or lies across the object).  Measured on 6,624
        traced trials of 44 dev objects: after step 100, L stayed ≤ 1.2 in every trial that ended
        a correct sitting and ≤ 3.0 in every one that came near one; stopping at L > 5 saves 44 %
        of the simulated steps.  0 turns the test off.
    tumbled_after_steps : int
        The first step at which the tumbled test applies (after the drop and the landing).
    check_every_steps : int
        With ``early_stop``, how often (steps) the settle, fallen and tumbled tests are read (4).
    seat_depth_cell_m : float
        Cell of the top-surface raster that measures how deep inside a seat the thighs rest
        (``AffordanceSettings.min_seat_depth_m``, ``skip_narrow_poses``; 0.01 m).
    support_cell_m : float
        Cell of the top-surface raster that decides unsupported poses and drop origins (0.02 m).
    seat_gap_bridge_m : float
        Gaps in a seat surface up to this width (between a bench's slats, between the hulls of
        a decomposed seat) count as seat when measuring seat depth (0.04 m).
    skip_low_poses : bool
        Skip stable poses whose top is below ``AffordanceSettings.H_min``: no thigh contact can
        then lie inside the sitting-height window, so N = 0 there by construction.
    prune_poses : bool
        Skip stable poses that cannot beat the candidate's N·H̄^p even if every remaining trial
        were a correct sitting at the pose's top height (exact: the verdict cannot change).
    skip_unsupported_poses : bool
        Skip stable poses whose top surface (what a body dropped from above lands on) has no part
        in the sitting-height window with a slope within 60° of horizontal: the thighs of a
        correct sitting need support there (fast mode).
    skip_narrow_poses : bool
        Skip stable poses whose supporting top surface in the sitting-height window (gaps up to
        4 cm bridged, as for the seat depth) is nowhere as deep, from its edge, as the agent's
        thigh is thick in radius (5.9 cm for the 1.69 m body): rims, rails and edges that
        cannot hold a thigh's cross-section (fast mode; on the dev set every pose whose trials
        came near a sitting had a seat at least 9.8 cm deep).
    skip_backless_poses : bool
        Skip stable poses where the top surface nowhere rises ``back_rise_m`` above a seat cell
        (as for ``skip_narrow_poses``) within ``back_reach_m`` of it: a correct sitting needs the
        head, chest or an upper arm against the object, and nothing near the seat could touch
        them (fast mode).
    back_rise_m : float
        ``skip_backless_poses``: the rise that could hold a back (0.10 m: half the least rise,
        0.20 m within 25 cm, of any pose whose trials came near a sitting on the tuning sets;
        the chest of the pre-sitting body is 0.28 m above its seat).
    back_reach_m : float
        ``skip_backless_poses``: how far from the seat cell that rise may be, along each axis of
        the pose's raster (0.60 m: about as far behind the pelvis as the chest and head reach
        when the body reclines as far as a correct sitting's link score allows, about 75°).
    futility_stop : bool
        Run a pose's trials in chunks of one trial per yaw (chunk c: yaw y at drop position
        (y + c) mod 3) and stop after a chunk if no trial so far came close to a sitting (both
        thighs and the back on the object, H in the window, J < 2·J_thr, L < 2·L_thr).  Fast
        mode.  Measured offline on stored full trials: 60 % of the trials saved and no correct
        sitting lost on 48 synthetic objects (train1, MuJoCo).
    """

    def __post_init__(self) -> None:
        _check_ranges("sitting", self)

    yaw_count: int = 18
    position_count: int = 3
    sit_offset_fraction: float = 0.1
    drop_height_m: float = 0.15
    drop_height_rule: Literal["top", "clearance"] = "top"
    drop_clearance_m: float = 0.05
    drop_origin: Literal["obb_centre", "support", "backrest"] = "obb_centre"
    backrest_rise_m: float = 0.25
    backrest_gap_m: tuple[float, ...] = (0.10, 0.25)
    backrest_seat_ahead_m: float = 0.10
    backrest_max_height_m: float = 0.0
    backrest_front_within_m: float = 0.0
    steps: int = 500
    time_step_s: float = 1.0 / 240.0
    gravity_mps2: float = 10.0
    solver_iterations: int = 50
    object_dynamic: bool = True
    object_lateral_friction: float = 1.0
    early_stop: bool = False
    settle_window_steps: int = 48
    settle_base_speed_mps: float = 0.01
    settle_joint_speed_rad_s: float = 0.05
    fallen_pelvis_margin_m: float = 0.02
    tumbled_link_score: float = 5.0
    tumbled_after_steps: int = 100
    check_every_steps: int = 4
    seat_depth_cell_m: float = 0.01
    support_cell_m: float = 0.02
    seat_gap_bridge_m: float = 0.04
    skip_low_poses: bool = False
    prune_poses: bool = False
    skip_unsupported_poses: bool = False
    skip_narrow_poses: bool = False
    skip_backless_poses: bool = False
    back_rise_m: float = 0.10
    back_reach_m: float = 0.60
    futility_stop: bool = False


@dataclass(frozen=True)
class AffordanceSettings:
    """The sitting affordance model: scores and the correct-sitting test (sheet §6, paper §III-C).

    Joint vectors follow the agent's 18-joint order (``agent.JOINT_NAMES``); index 0 is the
    fixed root joint.

    Attributes
    ----------
    joint_weights : tuple of 18 floats
        w_J of the joint score J.
    joint_threefold_lo, joint_threefold_hi : tuple of 18 floats
        w_J triples where θ_res − θ_key falls outside [lo, hi] (±inf: never).
    link_weights : tuple of 4 floats
        w_L for pelvis, chest, right thigh, left thigh.
    link_threefold : float
        w_L triples where a link term 1 − z_res·z_key exceeds this (1 − cos π/4).
    link_reference : {"key_configuration", "reference"}
        Reference directions of the link score.  "key_configuration" (paper): the link axes of
        the agent in C_key facing +x (thigh 15° below horizontal).  "reference": the code's fixed
        world directions (pelvis up, chest 30° reclined, thigh exactly horizontal).
    J_thr, L_thr : float
        Correct sitting needs J < J_thr and L < L_thr (2.0 and 0.5).
    H_min_m, H_max_m : float
        Sitting height window, absolute world height of the thigh contacts (0.1 m, 1.3 m).  The
        presets with the fixed-size body use its standing hip height as H_max_m (0.89 m): the
        highest seat it can sit down on without climbing (the paper's 1.3 m is about the hip
        height of its largest body).
    P_thr : int
        At least this many contact points (5).
    min_seat_depth_m : float
        When positive, a correct sitting also needs both thighs to rest at least this far inside
        the object's supporting top surface (the region of its top in the sitting-height window
        with a slope within 60°): on a seat, not on a rim or a rail (a table on its side, the
        edge of an open box, a frame without a seat panel).  0 (the paper): not checked.
    contact_margin_m : float
        Contact points count up to this distance from the object (they act only when touching).
        pybullet's contact manifold, which the paper's P_thr = 5 was set with, keeps points a
        few millimetres apart; MuJoCo reports only touching points, so a thigh resting on a
        sloped or domed cushion shows one point where pybullet shows two to four.  MuJoCo only
        (pybullet keeps its own manifold).  0 (the paper): the engine's touching contacts.
    contact_rule : {"paper", "reference", "back"}
        "paper": (P_H + P_C)·P_LT·P_RT > 0 and P_H + P_C + P_LT + P_RT ≥ P_thr (back support
        required).  "reference": both thighs touch and P ≥ P_thr with the upper arms counted in P
        (the code's effective rule: no back contact needed).  "back": as "paper", with the upper
        arms' contact points that push the body forward (within 60° of its horizontal facing)
        counted as back support and in P: the body's arms hang beside and a little behind its
        chest, so on an upright backrest they meet it first and hold the chest off it.  The
        arms stand in for the back only in trials whose sitting height lies within
        ``arm_back_height_m``; elsewhere "back" is "paper".
    min_back_width_m : float
        When positive, a correct sitting also needs its back held by something at least this wide
        (m): the width of the piece of the object at the head, chest or upper-arm contacts, at
        their height (``backrest``), the widest of them.  A backrest, not a cart's corner pole
        that the body happens to balance against.  0 (the paper): not checked.
    wide_back_m : float
        When positive, a sitting whose head or chest rests on a piece of the object at least this
        wide (m; measured as for ``min_back_width_m``) passes the contact test with both thighs
        touching, whatever the number of contact points.  The count P ≥ P_thr keeps out a body
        balanced on a few points, and its 5 was set with pybullet's contact manifolds (up to four
        points per touching pair); MuJoCo gives a thigh on a cushion one point, so a body on a
        sofa, held by a backrest wider than its shoulders, can show three or four.  The width says what
        the count stands for.  0 (the paper): not used; ``faithful`` and ``fast``: 0.6, the
        widest the measurement reads (a piece spanning its whole ±0.3 m window).
    min_seat_width_m : float
        When positive, a correct sitting also needs a seat at least this wide (m) under it: at the
        trial's end, the run of the object's top surface at the thighs' contact height (within
        ``seat_height_tolerance_m``, gaps up to ``sitting.seat_gap_bridge_m`` bridged) through
        their mean contact point, across the way the body faces (``support.seat_width_m``).  The
        1.69 m body's hips, outer thigh to outer thigh, are 0.30 m across
        (``AgentModel.hip_breadth_m``): a seat, not the top of a post or the rim around a hole
        under the hips.  0 (the paper): not checked.
    seat_height_tolerance_m : float
        How far (m) above or below the thighs the surface measured by ``min_seat_width_m`` and
        ``max_high_seat_width_m`` may lie.
    max_high_seat_width_m : float
        When positive, a sitting higher than ``high_seat_height_m`` is not correct on a seat wider
        than this (m; the seat under the thighs as ``min_seat_width_m`` measures it).  Up there the
        body's feet hang clear of the floor (its knees are 0.44 m above its soles), and what is
        built for sitting at that height is a stool for one: a bar, counter or drafting chair.
        A top wider than one sitter at that height is a desk, a counter or a table.  0 (the
        paper): not checked; ``faithful`` and ``fast``: 0.65 (the 1.69 m body's shoulders are
        0.49 m across).
    high_seat_height_m : float
        The sitting height (m, exclusive) above which ``max_high_seat_width_m`` applies (0.70).
    max_seat_hole_radius_m : float
        When positive, a sitting is not correct when its hips hang over a hole in the object at
        least this big in radius (m): at the trial's end, under the thighs' mean contact point,
        a region of the object's own mesh (not its hulls, which close it) at least
        ``seat_hole_depth_m`` lower than the thighs, or with nothing under it, that the object
        encloses on every side (``support.seat_hole_radius_m``).  A body on a toilet's ring, a
        basin's rim or the walls of an open box sits on a rim, not a seat; the gaps between a
        bench's boards and the space in front of a seat open to the outside and never count.
        0 (the paper): not checked; ``faithful`` and ``fast``: 0.05 (a hole 10 cm across, wider
        than the buttocks bridge).
    seat_hole_depth_m : float
        How far (m) below the thighs a hole measured by ``max_seat_hole_radius_m`` starts (0.10).
    max_seat_hollow_depth_m : float
        When positive, a sitting is not correct when its hips rest on a lid over a closed hollow
        at least this deep (m): at the trial's end, down the object's own mesh under the thighs'
        mean contact point, a plate ``seat_lid_m`` thick over a gap that the object's walls close
        on every side within ``seat_hollow_reach_m`` (``hollow.seat_hollow_depth_m``).  A closed
        toilet's lid over its bowl, a lidded box, a cabinet's top: containers, not seats.  0 (the
        paper): not checked; ``faithful`` and ``fast``: 0.12 (deeper than the upholstery under a
        seat's top panel).
    seat_lid_m : (float, float)
        How thick (m) the top under the thighs must be, at least and at most, to be a lid for
        ``max_seat_hollow_depth_m``: a toilet's lid, a box's or a cabinet's top (1–5 cm; in
        ``faithful`` and ``fast`` from 1 mm, a lid modelled as a thin plate), not a cushion
        (thicker) nor a face drawn twice (on itself).
    seat_hollow_reach_m : float
        How far (m) from the middle of the gap under a lid the object's walls must close it.
    arm_back_height_m : (float, float)
        The sitting heights (m, exclusive) at which the "back" rule counts arms pushed forward as
        back support: a seat at knee height, from a short adult's (0.35 m; ``faithful`` and
        ``fast`` from a low sofa's, 0.32 m) to the highest seat the backrest drop origins take
        (0.65 m).  An arm held from behind while the body lies on a low cart or platform, or
        perches on a counter or a trolley, is not sitting on a chair.
    """

    def __post_init__(self) -> None:
        _check_ranges("affordance", self)
        for name, what in (("arm_back_height_m", "heights"), ("seat_lid_m", "thicknesses")):
            lo_hi = tuple(getattr(self, name))
            if len(lo_hi) != 2 or not 0.0 <= lo_hi[0] < lo_hi[1]:
                raise ValueError(f"affordance.{name} must be two {what} 0 <= low < high (m), "
                                 f"got {getattr(self, name)!r}")

    joint_weights: tuple[float, ...] = (
        0.0, 0.5, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        0.0, 0.0, 0.0, 0.5, 0.8, 0.5, 0.5, 0.8, 0.5,
    )
    joint_threefold_lo: tuple[float, ...] = (
        -math.inf, -math.pi / 4, -math.inf, -math.pi / 6, -math.inf, -math.inf,
        -math.inf, -math.inf, -math.inf, -math.inf, -math.inf, -math.inf,
        -math.pi / 6, -math.pi / 4, -math.pi / 6, -math.pi / 6, -math.pi / 4, -math.pi / 6,
    )
    joint_threefold_hi: tuple[float, ...] = (
        math.inf, math.pi / 4, math.inf, math.pi / 6, math.inf, math.inf,
        math.inf, math.inf, math.inf, math.inf, math.inf, math.inf,
        math.pi / 6, math.pi / 3, math.pi / 3, math.pi / 6, math.pi / 3, math.pi / 3,
    )
    link_weights: tuple[float, ...] = (1.0, 1.0, 0.5, 0.5)
    link_threefold: float = 1.0 - math.cos(math.pi / 4)
    link_reference: Literal["key_configuration", "reference"] = "key_configuration"
    J_thr: float = 2.0
    L_thr: float = 0.5
    H_min_m: float = 0.1
    H_max_m: float = 1.3
    P_thr: int = 5
    contact_rule: Literal["paper", "reference", "back"] = "paper"
    arm_back_height_m: tuple[float, ...] = (0.35, 0.65)
    contact_margin_m: float = 0.0
    min_seat_depth_m: float = 0.0
    min_back_width_m: float = 0.0
    wide_back_m: float = 0.0
    min_seat_width_m: float = 0.0
    seat_height_tolerance_m: float = 0.05
    max_high_seat_width_m: float = 0.0
    high_seat_height_m: float = 0.70
    max_seat_hole_radius_m: float = 0.0
    seat_hole_depth_m: float = 0.10
    max_seat_hollow_depth_m: float = 0.0
    seat_lid_m: tuple[float, ...] = (0.01, 0.05)
    seat_hollow_reach_m: float = 0.5


@dataclass(frozen=True)
class DecisionSettings:
    """Candidate pose, sitting quality and the chair decision (sheet §6.5-6.6, paper eq. 7).

    Attributes
    ----------
    candidate_height_mean : {"all_trials", "correct_trials"}
        H̄ used to rank stable poses by N·H̄: over the 54 trials (paper; a trial without thigh
        contacts counts 0) or over the correct sittings (reference; ``faithful`` and ``fast``:
        a failed trial's contact height says where it ended, not how well one sits there).
    candidate_height_power : float
        p in the ranking N·H̄^p: 1 (the paper), or 2 (``faithful`` and ``fast``), the weight that
        the sitting quality S = N·H̄²/(J̄·L̄) gives the height, without its posture term (on one
        or two sittings J̄·L̄ is as much luck as posture).  An armchair on its back, or a corner
        sofa on the end of one wing, is sat on about as often as upright, on a seat 8-17 cm
        lower; a linear H̄ can rank it first.
    quality : {"paper", "reference"}
        S_cand = N·H̄²/(J̄·L̄) over the correct sittings (paper), or Σ 1/(J·L) (reference).
    rule : {"paper", "reference"}
        "paper": chair iff ((S > S_thr and N ≥ min_N_for_S) or (N ≥ N_thr)) and (S > s_thr·N).
        "reference": chair iff N ≥ 1.
    S_thr : float
        m²/rad (5).
    N_thr : int
        (4).
    s_thr : float
        m²/rad per correct sitting (0.1).
    min_N_for_S : int
        The fewest correct sittings with which S > S_thr alone, below N_thr, makes a chair: 1 (the
        paper: any), or 2 (``faithful`` and ``fast``).  With one sitting S is H²/(J·L) of a
        single trial: one near-perfect landing in 54, which says as much about luck as about the
        object.
    """

    def __post_init__(self) -> None:
        _check_ranges("decision", self)

    candidate_height_mean: Literal["all_trials", "correct_trials"] = "all_trials"
    candidate_height_power: float = 1.0
    quality: Literal["paper", "reference"] = "paper"
    rule: Literal["paper", "reference"] = "paper"
    S_thr: float = 5.0
    N_thr: int = 4
    s_thr: float = 0.1
    min_N_for_S: int = 1


@dataclass(frozen=True)
class SeatSettings:
    """Where to sit: the seats of a chair's functional pose (not part of the paper; they never
    change the decision, N or S).

    Attributes
    ----------
    probes_per_side : int
        Extra sitting trials on the functional pose, to each side of the best sitting, one
        sitter's room apart, while the seat continues there (a sofa's other places: the
        paper's drops all land near the OBB centre).  0 (paper): seats come from the 54 trials
        only.
    probe_spacing : float
        Distance between probes, in shoulder widths of the body (1.1).
    seat_spacing : float
        Seats lie at least this many shoulder widths apart (one sitter's room, 1.0): a correct
        sitting nearer than that to a better one sat on the same seat.
    height_tolerance_m : float
        A seat's surface: the top surface within this height of where the thighs rest (m),
        for its depth and width and for where probes may land (0.05).
    perch_yaws : int
        The backless-seat test (``seat_kind``), for objects that are not chairs: the body,
        held rigid in C_perch (chest upright, thighs level, knees bent), is dropped on the seat
        surface of a stable pose from this many yaws, its knees past the edge ahead.  0 (paper):
        not run, and an object that is not a chair has ``seat_kind`` "none".
    perch_min : int
        Perches needed in one stable pose for a backless seat (2).
    perch_poses : int
        Stable poses tried, likeliest first (most drops), among those with a seat surface in
        the sitting-height window at least a thigh's radius deep (3).
    perch_max_tilt_rad : float
        A perch keeps the pelvis within this angle of upright (π/6).
    perch_overhang : float
        Share of the thigh past the seat's edge where the seat is deeper than a thigh (0.3).
    """

    def __post_init__(self) -> None:
        _check_ranges("seats", self)

    probes_per_side: int = 0
    probe_spacing: float = 1.1
    seat_spacing: float = 1.0
    height_tolerance_m: float = 0.05
    perch_yaws: int = 0
    perch_min: int = 2
    perch_poses: int = 3
    perch_max_tilt_rad: float = math.pi / 6
    perch_overhang: float = 0.3


_SECTIONS = ("preprocess", "stability", "agent", "sitting", "affordance", "decision", "seats")

#: Preset names, in the order of ``Settings.preset``'s documentation.
PRESETS = ("fast", "faithful", "paper", "paper-fast", "reference", "ci")

#: The preset the commands, ``imagine()`` and ``evaluate()`` run when none is given
#: (``Settings()`` itself is the paper).
DEFAULT_PRESET = "fast"

#: Model choices that differ from the paper, each measured on synthetic training data and on
#: the dev set (numbers in docs/design.md): a fixed-size agent (metric inputs: a person's size
#: does not depend on the furniture), the seat-depth condition (thighs on a seat, not on a rail),
#: drops over the seat where the OBB centre is over empty space (corner sofas), the candidate
#: ranked by the height of its correct sittings only (not of where failed trials ended), an upper
#: arm held from behind counted as back support on a seat at knee height, no seat above the body's
#: hips (it cannot sit down on a desk, counter or trolley top higher than that without climbing),
#: a back held by something at least 15 cm wide (a backrest, not a post), no hips over a hole in the
#: object 10 cm or more across (a toilet's bowl, a basin, an open box: the hulls close it, the mesh
#: does not), no hips on a lid over a closed hollow 12 cm or more deep (a closed toilet, a lidded box,
#: a cabinet: the hulls make them solid blocks, the mesh shows the hollow), no seat above 0.70 m
#: wider than 0.65 m (a seat built that high is a stool for one; a wider top is a desk or a
#: counter), and the MuJoCo engine.
#: They change results, not just speed.
MODEL_IMPROVEMENTS: dict[str, dict] = {
    "engine": "mujoco",
    "preprocess": {"canonical_frame": True, "refine_hulls": True},
    "stability": {"rest_poses": 8},
    "agent": {"scaling": "fixed", "scale_at_ref": 0.27},
    "sitting": {"drop_origin": "backrest", "backrest_max_height_m": 0.65, "backrest_front_within_m": 0.7},
    # H_max_m: the fixed-size body's standing hip height (AgentModel.standing_hip_height_m at
    # scale 0.27); the paper's 1.3 m is about that of its largest body (scale 0.36).
    # arm_back_height_m from 0.32 m: low sofas' seats (0.32-0.35 m), above the low carts and
    # platforms (0.18-0.31 m) that the window keeps out.  max_high_seat_width_m: the widest seat
    # that chairs were sat on above 0.70 m was 0.60 m (an office chair), the narrowest desk 0.69 m.
    # seat_lid_m from 1 mm: a toilet's lid modelled 2 mm thick is a lid; no chair's seat changed.
    # wide_back_m 0.6: sofas held by a full-width backrest with one MuJoCo point per thigh (P = 3-4)
    # sit; 6 more chairs on each seed of the tuning sets, against a sofa or armchair on its back
    # (both seeds) and a desk and a table on their sides (seed 1).
    "affordance": {"min_seat_depth_m": 0.01, "contact_rule": "back", "H_max_m": 0.89, "min_back_width_m": 0.15,
                   "max_seat_hole_radius_m": 0.05, "max_seat_hollow_depth_m": 0.12, "arm_back_height_m": (0.32, 0.65),
                   "max_high_seat_width_m": 0.65, "seat_lid_m": (0.001, 0.05), "wide_back_m": 0.6},
    # candidate_height_power 2: the height weighted as S weighs it; an armchair on its back and a
    # corner sofa on its end, sat on as often as upright on seats 8-17 cm lower, no longer rank first.
    # min_N_for_S 2: a toilet and a bed were chairs on S alone with one correct sitting; no chair of
    # any run was ever called one with one.
    "decision": {"candidate_height_mean": "correct_trials", "candidate_height_power": 2.0, "min_N_for_S": 2},
}

#: Shortcuts that leave the protocol's answer unchanged (exactly, or in measured agreement).
SHORTCUTS: dict[str, dict] = {
    "preprocess": {"vhacd_min_voxel_m": 0.01},
    "stability": {"early_stop": True, "fold_euler_symmetry": True, "solver_iterations": 20},
    "sitting": {"early_stop": True, "skip_low_poses": True, "prune_poses": True, "solver_iterations": 20,
                "skip_unsupported_poses": True, "skip_narrow_poses": True, "skip_backless_poses": True,
                "futility_stop": True},
}


#: Outputs beyond the paper's that cost extra trials but never change its answer: probes for a
#: chair's other seats.  (The backless-seat test, ``seats.perch_yaws``, is off in every preset:
#: measured on dev, a perching body stays on most flat tops at sitting height, cabinets and
#: tables as well as stools; docs/design.md.)
SEAT_SEARCH: dict[str, dict] = {"seats": {"probes_per_side": 3}}


#: The sitting shortcuts that leave poses or trials unsimulated (``calibrate`` re-scores every
#: trial of every pose, so it turns them all off).
TRIAL_SKIPPING_SHORTCUTS = ("skip_low_poses", "prune_poses", "skip_unsupported_poses", "skip_narrow_poses",
                            "skip_backless_poses", "futility_stop")


def _merge(*parts: dict) -> dict:
    """Merge preset fragments section by section (later fragments win)."""
    out: dict = {}
    for part in parts:
        for key, value in part.items():
            if isinstance(value, dict):
                out[key] = {**out.get(key, {}), **value}
            else:
                out[key] = value
    return out


@dataclass(frozen=True)
class Settings:
    """All settings of one run.

    Attributes
    ----------
    engine : {"pybullet", "mujoco"}
        Physics engine (see ``chair_imagination.physics``).
    seed : int
        Seed of every random choice (decomposition, optional gravity noise).
    workers : int
        Processes for the sitting trials of one object (1: in-process).  Results do not
        depend on it.
    preset_name : str
        Name of the preset these settings started from (recorded in outputs; in dicts and TOML
        files it is the key ``preset``, which selects the starting point when read back).
    """

    engine: Literal["pybullet", "mujoco"] = "pybullet"
    seed: int = 0
    workers: int = 1
    preset_name: str = "paper"
    preprocess: PreprocessSettings = field(default_factory=PreprocessSettings)
    stability: StabilitySettings = field(default_factory=StabilitySettings)
    agent: AgentSettings = field(default_factory=AgentSettings)
    sitting: SittingSettings = field(default_factory=SittingSettings)
    affordance: AffordanceSettings = field(default_factory=AffordanceSettings)
    decision: DecisionSettings = field(default_factory=DecisionSettings)
    seats: SeatSettings = field(default_factory=SeatSettings)

    def __post_init__(self) -> None:
        if self.engine not in ("pybullet", "mujoco"):
            raise SettingsError(f"engine must be 'pybullet' or 'mujoco', not {self.engine!r}")
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise SettingsError(f"workers must be an integer >= 1, not {self.workers!r}")

    # ------------------------------------------------------------------ construction
    @classmethod
    def preset(cls, name: str) -> "Settings":
        """Named starting points (see ``PRESETS``).

        ``"paper"``
            The paper's protocol and values: ``Settings()`` (see
            ``StabilitySettings.equivalence`` for the one place where a measured improvement is
            the default field value).
        ``"reference"``
            The authors' code's effective behaviour: 15×15 grid, 1200 drop steps, angle metric,
            its equivalence test, zero effective restitution, gravity noise, its contact rule,
            quality and decision rule.
        ``"faithful"``
            The paper's full protocol (its grids and fixed step counts, no shortcuts) with the
            model choices measured to be better (``MODEL_IMPROVEMENTS``).
        ``"fast"`` (what ``classify`` and ``imagine`` run by default)
            ``faithful`` with the measured shortcuts (``SHORTCUTS``): early stops, folding of
            symmetric grid orientations, skipping poses that cannot give a correct sitting,
            exact pruning, the futility stop, 20 solver iterations.
        ``"paper-fast"``
            ``paper`` with the shortcuts (to measure the shortcuts on the paper's model).
        ``"ci"``
            ``fast`` with a coarse drop grid (π/4) and decomposition, and every pose tried
            (``skip_backless_poses`` off), for quick tests; not for results.
        """
        base = cls()
        if name == "paper":
            return base
        if name == "reference":
            return base.replace(
                preset_name="reference",
                stability=dict(
                    grid_step_rad=2 * math.pi / 15, max_steps=1200, rotation_metric="angle",
                    equivalence="reference", restitution=0.0, gravity_noise_mps2=0.5,
                ),
                affordance=dict(contact_rule="reference", link_reference="reference"),
                decision=dict(candidate_height_mean="correct_trials", quality="reference",
                              rule="reference"),
            )
        if name == "faithful":
            return base.replace(preset_name="faithful", **_merge(MODEL_IMPROVEMENTS, SEAT_SEARCH))
        if name == "fast":
            return base.replace(preset_name="fast", **_merge(MODEL_IMPROVEMENTS, SHORTCUTS, SEAT_SEARCH))
        if name == "paper-fast":
            return base.replace(preset_name="paper-fast", **_merge(SHORTCUTS))
        if name == "ci":
            return cls.preset("fast").replace(
                preset_name="ci",
                preprocess=dict(vhacd_resolution=50_000),
                stability=dict(grid_step_rad=math.pi / 4),
                # The tests' small blocks have nothing to lean on: every pose is tried, so that
                # their determinism and executor tests still run sitting trials.
                sitting=dict(skip_backless_poses=False),
            )
        raise SettingsError(f"unknown preset {name!r} (choose {', '.join(PRESETS)})")

    def replace(self, **changes: Any) -> "Settings":
        """A copy with top-level fields or whole/partial sections replaced.

        Sections may be given as dicts of the fields to change, e.g.
        ``s.replace(decision={"S_thr": 4.0}, workers=2)``.
        """
        kwargs: dict[str, Any] = {}
        for key, value in changes.items():
            if key in _SECTIONS:
                current = getattr(self, key)
                if isinstance(value, dict):
                    value = _section_from_dict(type(current), value, base=current, where=key)
                elif not isinstance(value, type(current)):
                    raise SettingsError(f"section {key!r} must be a dict or {type(current).__name__}")
                kwargs[key] = value
            elif key in {f.name for f in fields(self)}:
                kwargs[key] = _coerce(key, value, _hints(type(self))[key])
            else:
                raise SettingsError(f"unknown setting {key!r}")
        return dataclasses.replace(self, **kwargs)

    @classmethod
    def from_dict(cls, data: dict[str, Any], base: str | None = None) -> "Settings":
        """Settings from a (possibly partial) nested dict.

        A ``preset`` key, if present, selects the starting point (else ``base``, else the
        paper); the other keys override it.
        """
        data = dict(data)
        name = data.pop("preset", None) or base
        start = cls.preset(str(name)) if name else cls()
        return start.replace(**data)

    @classmethod
    def from_record(cls, data: dict[str, Any]) -> "Settings":
        """The settings an output recorded (``to_dict`` of a run): every value it holds, and the
        paper's for a field it lacks.  A field missing from a complete record is a setting added
        since, and a new setting is off in the paper (not what today's preset of that name does).
        """
        data = dict(data)
        name = data.pop("preset", None)
        start = cls() if name is None else cls().replace(preset_name=str(name))
        return start.replace(**data)

    @classmethod
    def from_toml(cls, path: str | Path, base: str | None = None) -> "Settings":
        """Read a (possibly partial) settings file.  Raises ``SettingsError`` naming the file."""
        path = Path(path)
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise SettingsError(f"{path}: settings file not found") from None
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise SettingsError(f"{path}: not a valid TOML file ({exc})") from None
        try:
            return cls.from_dict(data, base=base)
        except SettingsError as exc:
            raise SettingsError(f"{path}: {exc}") from None

    # ------------------------------------------------------------------ output
    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (JSON-friendly: infinities become the strings "inf"/"-inf")."""
        d = dataclasses.asdict(self)
        d = {"preset": d.pop("preset_name"), **d}
        return to_jsonable(d, inf="string")

    def to_toml(self, path: str | Path | None = None) -> str:
        """TOML text of all values; written to ``path`` when given."""
        text = tomli_w.dumps(self.to_dict())
        if path is not None:
            Path(path).write_text(text)
        return text


# ---------------------------------------------------------------------- helpers
def _hints(cls: type) -> dict[str, Any]:
    return get_type_hints(cls)


#: Settings that no longer exist, with what to write instead (files written before the change).
_REPLACED = {
    "sitting.fold_symmetric_yaws": "removed on 2026-12-17 (no preset used it): delete the line",
    "sitting.symmetry_tolerance_m": "removed on 2026-12-17 with sitting.fold_symmetric_yaws: delete the line",
    "sitting.fallen_pelvis_height_m": "replaced by sitting.fallen_pelvis_margin_m, a margin above the height at "
                                      "which the agent's pelvis rests on the floor (default 0.02 m)",
}


def _section_from_dict(cls: type, data: dict[str, Any], *, base: Any, where: str) -> Any:
    hints = _hints(cls)
    kwargs = {}
    for key, value in data.items():
        if key not in hints:
            if f"{where}.{key}" in _REPLACED:
                raise SettingsError(f"setting {where}.{key} is gone: {_REPLACED[f'{where}.{key}']}")
            raise SettingsError(f"unknown setting {where}.{key}")
        kwargs[key] = _coerce(f"{where}.{key}", value, hints[key])
    return dataclasses.replace(base, **kwargs)


def _coerce(name: str, value: Any, hint: Any) -> Any:
    origin = get_origin(hint)
    if origin is Literal:
        choices = get_args(hint)
        if value not in choices:
            raise SettingsError(f"{name} must be one of {', '.join(map(repr, choices))}, not {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise SettingsError(f"{name} must be a list of numbers")
        return tuple(_to_float(name, v) for v in value)
    if hint is bool:
        if not isinstance(value, bool):
            raise SettingsError(f"{name} must be true or false, not {value!r}")
        return value
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SettingsError(f"{name} must be an integer, not {value!r}")
        return value
    if hint is float:
        return _to_float(name, value)
    if hint is str:
        if not isinstance(value, str):
            raise SettingsError(f"{name} must be a string, not {value!r}")
        return value
    return value


def _to_float(name: str, value: Any) -> float:
    if isinstance(value, str) and value in ("inf", "-inf", "+inf"):
        return float(value)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SettingsError(f"{name} must be a number, not {value!r}")
    return float(value)
