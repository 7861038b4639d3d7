"""Pictures of one imagination: the functional pose, the stable poses, the sitting animation.

Everything here is headless: pybullet's software renderer (TinyRenderer, behind
:class:`~chair_imagination.physics.bullet.BulletRenderer`) in a private DIRECT-mode client (no
display, no GPU, no global pybullet connection), and Pillow for text and image files.  The agent's motion is not stored by the pipeline, so the trial shown
is *re-run* with :func:`chair_imagination.sitting.run_trial` and a recorder; trials are
deterministic, and the re-run is checked against the pipeline's record.

Frames and units: world z up, metres, floor at z = 0; in a sitting trial the agent faces +x, so
the three-quarter camera looks at the object from its front (+x) side.

Files written by :func:`render_imagination`:

``functional_pose.png``
    The object in its functional pose with the agent at rest in its best correct sitting (or,
    for a non-chair, the best attempt, marked as such), verdict, S and N.
``stable_poses.png``
    Contact sheet: every stable pose found, with its index, N (or status) and mean sitting height.
``sitting.gif``
    The same trial from the drop to rest (every ``gif_every_steps``-th physics step).
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from . import agent as agent_mod
from .sitting import TrialSpec, run_trial, trial_placement, trial_world

if TYPE_CHECKING:
    from .pipeline import Imagination

__all__ = ["render_imagination", "ShownTrial", "TrialRecording", "Frame", "choose_trial", "record_trial",
           "RenderOptions"]


# ---------------------------------------------------------------------- options
@dataclass(frozen=True)
class RenderOptions:
    """Sizes and camera of the renders (pixels, degrees).

    Attributes
    ----------
    still_size_px : (int, int)
        Width, height of the 3D view of ``functional_pose.png`` (text bands are added).
    tile_size_px : (int, int)
        Width, height of the 3D view of one stable pose in the contact sheet.
    sheet_columns : int
        Tiles per row of the contact sheet.
    gif_size_px : (int, int)
        Frame size of ``sitting.gif``.
    gif_every_steps : int
        One animation frame every this many physics steps (8 steps = 1/30 s at 240 Hz).
    gif_max_bytes : int
        The animation is thinned (every other frame dropped) until it fits.
    supersample : int
        Stills are rendered this many times larger and downsampled (anti-aliasing).
    azimuth_deg, elevation_deg : float
        Camera direction from the scene centre: azimuth from +x towards +y, elevation above the
        floor.  The agent faces +x, so a small azimuth shows its front and the object's seat.
    fov_deg : float
        Vertical field of view.
    """

    still_size_px: tuple[int, int] = (720, 480)
    tile_size_px: tuple[int, int] = (240, 180)
    sheet_columns: int = 4
    gif_size_px: tuple[int, int] = (360, 270)
    gif_every_steps: int = 8
    gif_max_bytes: int = 1_000_000
    supersample: int = 2
    azimuth_deg: float = 38.0
    elevation_deg: float = 24.0
    fov_deg: float = 32.0


# ---------------------------------------------------------------------- which trial to show
@dataclass(frozen=True)
class ShownTrial:
    """The sitting trial a render shows.

    Attributes
    ----------
    pose_index : int
        Stable pose (index into ``Imagination.poses`` and ``.outcomes``).
    trial_index : int
        Index into ``outcomes[pose_index].trials``.
    is_chair : bool
        The verdict; when False the trial is the *best attempt*.
    correct : bool
        Whether that trial is a correct sitting.
    """

    pose_index: int
    trial_index: int
    is_chair: bool
    correct: bool


def choose_trial(im) -> ShownTrial | None:
    """The trial to show for an :class:`~chair_imagination.pipeline.Imagination`.

    A chair: the candidate pose's best correct sitting (highest 1/(J·L), the verdict's
    ``best_trial``).  A non-chair whose candidate pose has correct sittings: the same (the
    candidate's lowest-J·L correct sitting; it did not pass the decision rule).  A non-chair with
    no correct sitting anywhere: the trial of lowest J·L over every evaluated pose.  ``None`` when
    no trial ran at all (no stable pose, or every pose skipped).
    """
    v = im.verdict
    cand = v.candidate_pose_index
    if cand is not None and im.outcomes[cand].best_trial is not None:
        o = im.outcomes[cand]
        return ShownTrial(cand, int(o.best_trial), bool(v.is_chair), True)
    best, best_jl = None, math.inf
    for o in im.outcomes:
        for i, sc in enumerate(o.trial_scores):
            jl = float(sc.J) * float(sc.L)
            if math.isfinite(jl) and jl < best_jl:
                best, best_jl = (o.index, i, bool(sc.correct)), jl
    if best is None:
        return None
    return ShownTrial(best[0], best[1], bool(v.is_chair), best[2])


# ---------------------------------------------------------------------- re-running a trial
@dataclass(frozen=True)
class Frame:
    """State of the world at one step: object pose and the agent's link frames (world, metres)."""

    step: int
    object_com_m: np.ndarray
    R_world_obb: np.ndarray
    link_positions_m: np.ndarray  # (18, 3)
    R_world_link: np.ndarray  # (18, 3, 3)


@dataclass(frozen=True)
class TrialRecording:
    """A re-run trial: its frames, its raw record and whether it matches the pipeline's.

    Attributes
    ----------
    frames : list of Frame
        Step 0 (the drop), every ``every_steps``-th step, and the last step.
    trial : SittingTrial
        The re-run's record.
    reproduced : bool
        Same number of steps and bitwise-equal final joint positions as the pipeline's record.
    """

    frames: list
    trial: object
    reproduced: bool


def _snapshot(world, body: int, who: int, step: int) -> Frame:
    com, R = world.object_pose(body)
    pos, rot = world.link_frames(who)
    return Frame(step, np.array(com, float), np.array(R, float), np.array(pos, float), np.array(rot, float))


def record_trial(im, pose_index: int, trial_index: int, every_steps: int = 8) -> TrialRecording:
    """Re-run one trial of ``im`` in a fresh world, keeping every ``every_steps``-th frame.

    The recorder only reads state, so the re-run follows the pipeline's trial exactly; a
    mismatch (a different engine build, a changed setting) is reported in ``reproduced``.  A
    trial whose record was copied from a symmetric twin (``twin_of``, yaw folding) is re-run at
    the yaw that was actually simulated.
    """
    stored = im.outcomes[pose_index].trials[trial_index]
    frames: list[Frame] = []
    ids: dict = {}

    def recorder(world, body, who, step):
        ids["body"], ids["who"] = body, who
        if step % every_steps == 0:
            frames.append(_snapshot(world, body, who, step))

    spec = stored.spec
    world = trial_world(im.settings)
    try:
        trial = run_trial(world, im.obj, im.poses[pose_index], im.agent, spec, im.settings,
                          recorder=recorder)
        # run_trial leaves the world as it ended: take the resting state if it was not sampled.
        if not frames or frames[-1].step != trial.steps:
            frames.append(_snapshot(world, ids["body"], ids["who"], trial.steps))
    finally:
        world.close()
    reproduced = (trial.steps == stored.steps
                  and np.array_equal(np.asarray(trial.joint_positions), np.asarray(stored.joint_positions)))
    return TrialRecording(frames, trial, bool(reproduced))


# ---------------------------------------------------------------------- meshes for the renderer
def _double_sided(vertices_m: np.ndarray, faces: np.ndarray):
    """Unshared, flat-shaded triangles, each also with reversed winding.

    TinyRenderer culls back faces and web meshes have inconsistent winding: drawing both sides
    keeps every part visible; unshared vertices with face normals give crisp edges.
    """
    tri = np.asarray(vertices_m, float)[np.asarray(faces, int)]  # (f, 3, 3)
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    keep = norm[:, 0] > 1e-14
    tri, n = tri[keep], n[keep] / norm[keep]
    back = tri[:, ::-1]
    tri = np.concatenate([tri, back])
    n = np.concatenate([n, -n])
    return tri, n


def _uv_sphere(radius: float, center, n_lon: int = 20, n_lat: int = 12):
    """Smooth sphere: (vertices, normals, faces)."""
    lat = np.linspace(0, math.pi, n_lat + 1)
    lon = np.linspace(0, 2 * math.pi, n_lon + 1)
    th, ph = np.meshgrid(lat, lon, indexing="ij")
    nrm = np.stack([np.sin(th) * np.cos(ph), np.cos(th), np.sin(th) * np.sin(ph)], -1).reshape(-1, 3)
    faces = []
    w = n_lon + 1
    for i in range(n_lat):
        for j in range(n_lon):
            a, b, c, d = i * w + j, i * w + j + 1, (i + 1) * w + j, (i + 1) * w + j + 1
            faces += [(a, c, b), (b, c, d)]
    return np.asarray(center) + radius * nrm, nrm, np.asarray(faces)


def _capsule(radius: float, length: float, center, n_lon: int = 20, n_cap: int = 6):
    """Smooth capsule along the local y axis (the link axis): (vertices, normals, faces)."""
    # Profile from the top pole down to the bottom pole: (angle from +y, y offset of the ring).
    rings = [(a, length / 2) for a in np.linspace(0, math.pi / 2, n_cap + 1)]
    rings += [(a, -length / 2) for a in np.linspace(math.pi / 2, math.pi, n_cap + 1)]
    lon = np.linspace(0, 2 * math.pi, n_lon + 1)
    verts, nrms = [], []
    for a, y0 in rings:
        for ph in lon:
            n = np.array([math.sin(a) * math.cos(ph), math.cos(a), math.sin(a) * math.sin(ph)])
            nrms.append(n)
            verts.append(n * radius + np.array([0.0, y0, 0.0]))
    faces = []
    w = n_lon + 1
    for i in range(len(rings) - 1):
        for j in range(n_lon):
            a, b, c, d = i * w + j, i * w + j + 1, (i + 1) * w + j, (i + 1) * w + j + 1
            faces += [(a, c, b), (b, c, d)]
    return np.asarray(center) + np.asarray(verts), np.asarray(nrms), np.asarray(faces)


# Colours (RGBA): warm wood for the object, a blue mannequin, a pale floor.
_OBJECT_RGBA = (0.80, 0.60, 0.38, 1.0)
_AGENT_RGBA = (0.22, 0.42, 0.78, 1.0)
_AGENT_HEAD_RGBA = (0.93, 0.76, 0.62, 1.0)
_AGENT_THIGH_RGBA = (0.16, 0.30, 0.60, 1.0)
_FLOOR_RGBA = ((0.90, 0.90, 0.89, 1.0), (0.80, 0.82, 0.85, 1.0))
_SKY_TOP, _SKY_BOTTOM = np.array([178, 198, 222]), np.array([238, 242, 247])
# TinyRenderer's lighting coefficients (the floor is shaded the same way).
_AMBIENT, _DIFFUSE = 0.5, 0.55


def _floor_tile_m(size_m: float) -> float:
    """A round tile size about a quarter of the object's size (the tiles give the scale)."""
    for t in (0.01, 0.02, 0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 5.0):
        if t >= size_m / 4:
            return t
    return 10.0


# ---------------------------------------------------------------------- the scene
@dataclass
class _Camera:
    eye: np.ndarray
    target: np.ndarray
    fov_deg: float
    near_m: float
    far_m: float
    fog_start_m: float
    fog_end_m: float


def _fit_camera(points_m: np.ndarray, aspect: float, opt: RenderOptions, margin: float = 0.06) -> _Camera:
    """A camera looking from (azimuth, elevation) that frames ``points_m`` with a margin.

    For a pinhole at distance D from the centre along d, a point with camera coordinates
    (x, y, z) (z towards the camera) is inside the frustum iff |x| ≤ (D − z)·tan(h/2) and
    |y| ≤ (D − z)·tan(v/2): the smallest such D is closed-form once the points are centred.
    """
    az, el = math.radians(opt.azimuth_deg), math.radians(opt.elevation_deg)
    d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.cross(-d, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, -d)
    P = np.asarray(points_m, float)
    center = 0.5 * (P.min(0) + P.max(0))
    for _ in range(2):  # centring in the image plane, then once more after the shift
        Q = P - center
        x, y = Q @ right, Q @ up
        center = center + right * 0.5 * (x.max() + x.min()) + up * 0.5 * (y.max() + y.min())
    Q = P - center
    x, y, z = Q @ right, Q @ up, Q @ d
    tan_v = math.tan(math.radians(opt.fov_deg) / 2) * (1 - margin)
    tan_h = tan_v * aspect
    D = float(np.max(z + np.maximum(np.abs(x) / tan_h, np.abs(y) / tan_v)))
    D = max(D, 1e-3)
    radius = float(np.linalg.norm(Q, axis=1).max())
    # The floor fades out from just behind the scene to two distances further back.
    return _Camera(eye=center + D * d, target=center, fov_deg=opt.fov_deg,
                   near_m=max(1e-3, 0.05 * D), far_m=D + 50 * max(radius, 0.1),
                   fog_start_m=D + radius, fog_end_m=D + radius + 2.0 * D)


class _Scene:
    """A private pybullet client holding the object's and the agent's visual shapes.

    TinyRenderer draws the object and the agent only; the floor is drawn here, per pixel, by
    intersecting each background pixel's ray with z = 0.  That is exact (both stand on the
    floor, so nothing of theirs is behind it) and much faster: TinyRenderer's cost is mostly the
    pixels it fills, and the floor fills most of them.  Its own shadow map covers a small fixed
    region and leaves artefacts, so shadows are drawn here too: every triangle of the object and
    of a coarse copy of the agent is projected onto the floor along the light (a planar shadow).
    Far floor fades into the sky (no visible edge, no checkerboard aliasing at the horizon).
    """

    def __init__(self):
        from .physics.bullet import BulletRenderer

        self.engine = BulletRenderer()
        self._floor_tile_m: float | None = None
        self._floor_cache = None
        self._object_bodies: list[int] = []
        self._agent_bodies: list[tuple[int, int]] = []  # (body, engine link index)
        # Shadow casters: triangles in the body's own frame, and the body's current pose.
        self._object_tris_local: np.ndarray | None = None
        self._object_pose = (np.zeros(3), np.eye(3))
        self._agent_tris_local: list[tuple[int, np.ndarray]] = []
        self._agent_frames = None

    def close(self) -> None:
        self.engine.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # -- building
    def _mesh_body(self, vertices, normals, faces, rgba, position=(0, 0, 0), specular=0.15) -> int:
        return self.engine.mesh_body(vertices, normals, faces, rgba, position, specular)

    def set_floor(self, tile_m: float) -> None:
        """Checkerboard floor at z = 0 with ``tile_m`` tiles aligned on the world axes."""
        self._floor_tile_m = float(tile_m)

    def add_object(self, obj, max_triangles: int = 20_000) -> None:
        """The object's visual mesh, vertices relative to its COM in the OBB frame.

        The body is then placed at (COM, R_world_obb), the world's object pose convention.
        Chunks keep each shape under pybullet's 131072-vertex limit.
        """
        V_local = np.asarray(obj.vertices_obb_m, float) - np.asarray(obj.com_obb_m, float)
        tri, n = _double_sided(V_local, obj.faces)
        for k in range(0, len(tri), max_triangles):
            t, nn = tri[k:k + max_triangles], n[k:k + max_triangles]
            V = t.reshape(-1, 3)
            N = np.repeat(nn, 3, axis=0)
            F = np.arange(len(V)).reshape(-1, 3)
            self._object_bodies.append(self._mesh_body(V, N, F, _OBJECT_RGBA))
        self._object_tris_local = V_local[np.asarray(obj.faces, int)]

    def add_agent(self, agent) -> None:
        """One body per shaped link; its visual mesh is in the link frame (offset, y-axis capsule)."""
        link_index = {name: k for k, name in enumerate(agent_mod.LINK_NAMES)}
        for spec in agent_mod.LINKS:
            if spec.shape == "none" or spec.name not in link_index:
                continue
            if spec.name in ("left_shoulder", "right_shoulder") and not agent.settings.upper_arms:
                continue
            center = np.asarray(spec.offset) * agent.scale
            r = spec.radius * agent.scale
            if spec.shape == "sphere":
                V, N, F = _uv_sphere(r, center)
                Vc, _, Fc = _uv_sphere(r, center, n_lon=10, n_lat=6)
            else:
                V, N, F = _capsule(r, spec.length * agent.scale, center)
                Vc, _, Fc = _capsule(r, spec.length * agent.scale, center, n_lon=10, n_cap=3)
            k = link_index[spec.name]
            rgba = (_AGENT_HEAD_RGBA if k == agent_mod.HEAD else
                    _AGENT_THIGH_RGBA if k in (agent_mod.RIGHT_THIGH, agent_mod.LEFT_THIGH) else _AGENT_RGBA)
            self._agent_bodies.append((self._mesh_body(V, N, F, rgba), k))
            self._agent_tris_local.append((k, Vc[Fc]))

    # -- posing
    def set_object(self, com_m, R_world_obb) -> None:
        for b in self._object_bodies:
            self.engine.set_pose(b, com_m, R_world_obb)
        self._object_pose = (np.asarray(com_m, float), np.asarray(R_world_obb, float))

    def set_agent(self, link_positions_m, R_world_link) -> None:
        for b, k in self._agent_bodies:
            self.engine.set_pose(b, link_positions_m[k], R_world_link[k])
        self._agent_frames = (np.asarray(link_positions_m, float), np.asarray(R_world_link, float))

    def _caster_triangles_world(self) -> np.ndarray:
        tris = []
        if self._object_tris_local is not None and self._object_bodies:
            com, R = self._object_pose
            tris.append(self._object_tris_local @ R.T + com)
        if self._agent_frames is not None:
            pos, rot = self._agent_frames
            for k, t in self._agent_tris_local:
                tris.append(t @ rot[k].T + pos[k])
        return np.concatenate(tris) if tris else np.zeros((0, 3, 3))

    # -- drawing
    def render(self, cam: _Camera, size_px: tuple[int, int], supersample: int = 1) -> Image.Image:
        """RGB image of the scene from ``cam``: sky gradient, floor with soft shadows and fog."""
        w, h = int(size_px[0]) * supersample, int(size_px[1]) * supersample
        light = _light_direction(cam)
        rgb, fg, M = self.engine.camera_image(cam.eye.tolist(), cam.target.tolist(), cam.fov_deg, cam.near_m,
                                              cam.far_m, w, h, light.tolist(), _AMBIENT, _DIFFUSE, 0.05)
        rgb = rgb.astype(np.float32)
        sky = (_SKY_TOP[None, :] + (_SKY_BOTTOM - _SKY_TOP)[None, :] * np.linspace(0, 1, h)[:, None])
        out = np.array(np.broadcast_to(sky[:, None, :], (h, w, 3)), dtype=np.float32)
        if self._floor_tile_m is not None:
            floor_rgb, on_floor, dist_m = self._floor(cam, w, h, light)
            shadow = self._shadow_mask(M, light, w, h, blur_px=1.5 * supersample)
            floor_rgb *= (1.0 - 0.38 * shadow)[:, :, None]
            fog = np.clip((dist_m - cam.fog_start_m) / max(cam.fog_end_m - cam.fog_start_m, 1e-9), 0.0, 1.0)
            fog = fog[:, :, None]
            blended = floor_rgb * (1 - fog) + out * fog
            out[on_floor] = blended[on_floor]
        out[fg] = rgb[fg]
        img = Image.fromarray(np.clip(out, 0, 255).astype(np.uint8))
        if supersample > 1:
            img = img.resize((int(size_px[0]), int(size_px[1])), Image.LANCZOS)
        return img

    def _floor(self, cam: _Camera, w: int, h: int, light: np.ndarray):
        """Colour (h, w, 3), hit mask and eye distance of the floor seen through each pixel.

        Cached per camera and size: the floor and the fog do not change between frames.
        """
        key = (tuple(cam.eye), tuple(cam.target), cam.fov_deg, w, h, self._floor_tile_m)
        if self._floor_cache is not None and self._floor_cache[0] == key:
            rgb, hit, dist = self._floor_cache[1]
            return rgb.copy(), hit, dist
        # Pinhole rays: forward + x_ndc·tan(h/2)·right + y_ndc·tan(v/2)·up (as computeViewMatrix).
        f = cam.target - cam.eye
        f = f / np.linalg.norm(f)
        r = np.cross(f, [0.0, 0.0, 1.0])
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        tan_v = math.tan(math.radians(cam.fov_deg) / 2)
        x = ((np.arange(w) + 0.5) / w * 2 - 1) * tan_v * (w / h)
        y = (1 - (np.arange(h) + 0.5) / h * 2) * tan_v
        d = f[None, None, :] + x[None, :, None] * r[None, None, :] + y[:, None, None] * u[None, None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -cam.eye[2] / d[..., 2]
        hit = (d[..., 2] < 0) & (t > 0)
        t = np.where(hit, t, 0.0)
        Px = cam.eye[0] + t * d[..., 0]
        Py = cam.eye[1] + t * d[..., 1]
        tile = self._floor_tile_m
        parity = (np.floor(Px / tile) + np.floor(Py / tile)).astype(np.int64) & 1
        colours = np.array([c[:3] for c in _FLOOR_RGBA], np.float32) * 255.0
        shade = _AMBIENT + _DIFFUSE * max(0.0, float(light[2] / np.linalg.norm(light)))
        rgb = colours[parity] * np.float32(min(shade, 1.0))
        dist = (t * np.linalg.norm(d, axis=-1)).astype(np.float32)
        self._floor_cache = (key, (rgb, hit, dist))
        return rgb.copy(), hit, dist

    def _shadow_mask(self, M: np.ndarray, light: np.ndarray, w: int, h: int, blur_px: float) -> np.ndarray:
        """(h, w) in [0, 1]: where the casters' planar shadow on z = 0 falls in the image."""
        from PIL import ImageFilter

        tris = self._caster_triangles_world()
        mask = Image.new("L", (w, h), 0)
        if len(tris) == 0:
            return np.zeros((h, w), np.float32)
        L = light / np.linalg.norm(light)
        P = tris.reshape(-1, 3)
        P = P - (np.maximum(P[:, 2], 0.0) / L[2])[:, None] * L  # slide along the light onto z = 0
        P[:, 2] = 0.0
        X = np.c_[P, np.ones(len(P))] @ M.T
        ok = X[:, 3] > 1e-6
        ndc = X[:, :2] / np.where(ok, X[:, 3], 1.0)[:, None]
        px = np.stack([(ndc[:, 0] + 1) * 0.5 * w, (1 - ndc[:, 1]) * 0.5 * h], -1).reshape(-1, 3, 2)
        ok = ok.reshape(-1, 3).all(1)
        # Skip slivers: projected triangles below a pixel add nothing the blur would show.
        e1, e2 = px[:, 1] - px[:, 0], px[:, 2] - px[:, 0]
        area = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        d = ImageDraw.Draw(mask)
        for t in px[ok & (area > 0.05)]:
            d.polygon([tuple(v) for v in t], fill=255)
        if blur_px > 0:
            mask = mask.filter(ImageFilter.GaussianBlur(blur_px))
        return np.asarray(mask, np.float32) / 255.0


def _light_direction(cam: _Camera) -> np.ndarray:
    """Towards the light: high above, turned 45° to the camera's left (shadows fall back and right)."""
    v = cam.eye - cam.target
    az = math.atan2(v[1], v[0]) - math.radians(45)
    el = math.radians(62)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


# ---------------------------------------------------------------------- geometry for framing
def _object_points(obj, com_m, R_world_obb, max_points: int = 3000) -> np.ndarray:
    V = np.asarray(obj.vertices_obb_m, float) - np.asarray(obj.com_obb_m)
    if len(V) > max_points:
        V = V[:: int(math.ceil(len(V) / max_points))]
    return V @ np.asarray(R_world_obb).T + np.asarray(com_m)


def _agent_points(agent, frame: Frame) -> np.ndarray:
    """Extreme points (±r along each axis of both ends) of the agent's shapes in one frame."""
    pts = []
    for k, name in enumerate(agent_mod.LINK_NAMES):
        spec = next(s for s in agent_mod.LINKS if s.name == name)
        if spec.shape == "none":
            continue
        R = frame.R_world_link[k]
        c = frame.link_positions_m[k] + R @ (np.asarray(spec.offset) * agent.scale)
        r = spec.radius * agent.scale
        half = 0.5 * spec.length * agent.scale * R[:, 1] if spec.shape == "capsule" else np.zeros(3)
        for e in (c - half, c + half):
            pts.extend(e + r * np.vstack([np.eye(3), -np.eye(3)]))
    return np.asarray(pts)


def _with_floor_patch(points_m: np.ndarray, pad_m: float) -> np.ndarray:
    """Add the floor's footprint under the points, so the view always shows where they stand."""
    lo, hi = points_m.min(0), points_m.max(0)
    corners = np.array([[lo[0] - pad_m, lo[1] - pad_m, 0], [hi[0] + pad_m, lo[1] - pad_m, 0],
                        [lo[0] - pad_m, hi[1] + pad_m, 0], [hi[0] + pad_m, hi[1] + pad_m, 0]])
    return np.vstack([points_m, corners])


# ---------------------------------------------------------------------- text
def _font(size: int, bold: bool = False):
    """DejaVu Sans from matplotlib's data (always installed with it); Pillow's default otherwise."""
    try:
        import matplotlib

        name = "DejaVuSans-Bold.ttf" if bold else "DejaVuSans.ttf"
        return ImageFont.truetype(str(Path(matplotlib.get_data_path()) / "fonts" / "ttf" / name), size)
    except Exception:  # noqa: BLE001
        return ImageFont.load_default(size)


def _fit_text(draw: ImageDraw.ImageDraw, text: str, font, width_px: int, keep_end: bool = False) -> str:
    """``text`` shortened with an ellipsis to fit ``width_px``.

    ``keep_end`` cuts from the left instead (the end of a path says most).
    """
    if draw.textlength(text, font=font) <= width_px:
        return text
    while len(text) > 1:
        text = text[1:] if keep_end else text[:-1]
        shown = "…" + text if keep_end else text.rstrip() + "…"
        if draw.textlength(shown, font=font) <= width_px:
            return shown
    return "…"


_GREEN, _RED, _GREY = (30, 120, 50), (180, 40, 40), (90, 90, 90)


def _fmt(x, spec: str = ".3g", none: str = "–") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return none
    return format(x, spec)


# ---------------------------------------------------------------------- the three pictures
def _headline(im, shown: ShownTrial | None, compact: bool = False) -> tuple[str, tuple]:
    """The verdict line and its colour (``compact`` for the small animation)."""
    v = im.verdict
    S, N = v.sitting_quality, v.correct_sittings
    sep = " · " if compact else "  ·  "
    scores = f"S = {S:.3g}{sep}N = {N}"
    if v.is_chair:
        return f"CHAIR{sep}{scores}", _GREEN
    if shown is None:
        return ("not a chair" if compact else f"not a chair — no sitting trial ran{sep}{scores}"), _RED
    return ("best attempt — not a chair" if compact else f"best attempt — not a chair{sep}{scores}"), _RED


def _trial_caption(im, shown: ShownTrial, rec: TrialRecording | None) -> list[str]:
    """Two caption lines: where the trial ran, and what its scores were."""
    o = im.outcomes[shown.pose_index]
    t = o.trials[shown.trial_index]
    sc = o.trial_scores[shown.trial_index]
    here = f" (N = {o.score.N}/{o.score.n_trials} here)" if o.score else ""
    end = {"steps": f"ran all {t.steps} steps", "settled": f"settled after {t.steps} steps",
           "fallen": f"fell to the floor (stopped after {t.steps} steps)",
           "tumbled": f"tumbled far from sitting (stopped after {t.steps} steps)"}.get(t.end, f"{t.end} after {t.steps} steps")
    yaw = f"yaw {math.degrees(t.yaw_rad):.0f}°"
    line1 = (f"stable pose #{shown.pose_index}{here}  ·  {yaw}  ·  "
             f"drop position {t.spec.position_index}  ·  {end}")
    if rec is not None and not rec.reproduced:
        line1 += "  ·  RE-RUN DIFFERS FROM THE PIPELINE"
    head, chest, r_thigh, l_thigh, l_arm, r_arm = (int(x) for x in sc.contacts)
    touching = [f"head {head}" if head else "", f"chest {chest}" if chest else "",
                f"thighs {r_thigh}+{l_thigh}" if r_thigh or l_thigh else "",
                f"arms {l_arm}+{r_arm}" if l_arm or r_arm else ""]
    touching = ", ".join(t for t in touching if t) or "none"
    line2 = (f"{'correct sitting' if sc.correct else 'not a correct sitting'}  ·  J = {sc.J:.3g}  ·  "
             f"L = {sc.L:.3g}  ·  H = {sc.H_m:.2f} m  ·  contact points: {touching}")
    return [line1, line2]


def _banner(img: Image.Image, title: str, colour, subtitle: str, footer: list[str], note: str = "") -> Image.Image:
    """The 3D view with a title band above (``note`` right-aligned) and a caption band below."""
    W, H = img.size
    top, line_h = 62, 17
    bottom = 8 + line_h * len(footer)
    out = Image.new("RGB", (W, H + top + bottom), (255, 255, 255))
    out.paste(img, (0, top))
    d = ImageDraw.Draw(out)
    d.rectangle([0, 0, W, 6], fill=colour)
    f_title, f_sub, f_foot = _font(24, bold=True), _font(13), _font(12)
    d.text((12, 10), _fit_text(d, title, f_title, W - 24), font=f_title, fill=colour)
    note_w = int(d.textlength(note, font=f_sub)) + 24 if note else 0
    d.text((12, 40), _fit_text(d, subtitle, f_sub, W - 24 - note_w, keep_end=True), font=f_sub, fill=_GREY)
    if note:
        d.text((W - note_w + 12, 40), note, font=f_sub, fill=_GREY)
    for i, line in enumerate(footer):
        d.text((12, H + top + 4 + i * line_h), _fit_text(d, line, f_foot, W - 24), font=f_foot, fill=(40, 40, 40))
    return out


def _add_floor_for(scene: _Scene, size_m: float) -> float:
    """Give ``scene`` a floor with tiles scaled to an object of ``size_m``; return the tile size."""
    tile = _floor_tile_m(size_m)
    scene.set_floor(tile)
    return tile


def _render_functional(im, shown: ShownTrial | None, rec: TrialRecording | None, path: Path,
                       opt: RenderOptions) -> None:
    obj = im.obj
    size = float(np.max(obj.extents_m))
    title, colour = _headline(im, shown)
    name = str(getattr(obj, "name", "") or im.verdict.file)
    with _Scene() as scene:
        scene.add_object(obj)
        if rec is not None:
            scene.add_agent(im.agent)
            last = rec.frames[-1]
            scene.set_object(last.object_com_m, last.R_world_obb)
            scene.set_agent(last.link_positions_m, last.R_world_link)
            pts = np.vstack([_object_points(obj, last.object_com_m, last.R_world_obb), _agent_points(im.agent, last)])
            kind = "functional pose" if shown.is_chair else "best attempt"
            subtitle = f"{kind}: {name}"
            footer = _trial_caption(im, shown, rec)
        else:
            # No trial: the object in its first stable pose (or as stored, on the floor).
            if im.poses:
                R, com, _ = trial_placement(obj, im.poses[0], TrialSpec(0, 0, 0), im.settings.sitting)
            else:
                R = np.eye(3)
                V = np.asarray(obj.vertices_obb_m) - obj.com_obb_m
                com = np.array([0.0, 0.0, -V[:, 2].min()])
            scene.set_object(com, R)
            pts = _object_points(obj, com, R)
            subtitle = name
            footer = ["no stable pose found" if not im.poses else "no stable pose was tall enough to sit on"]
        pts = _with_floor_patch(pts, 0.05 * size)
        tile = _add_floor_for(scene, size)
        cam = _fit_camera(pts, opt.still_size_px[0] / opt.still_size_px[1], opt)
        img = scene.render(cam, opt.still_size_px, supersample=opt.supersample)
    _banner(img, title, colour, subtitle, footer, note=f"floor tiles {tile * 100:g} cm").save(path, optimize=True)


def _pose_label(im, k: int, shown: ShownTrial | None) -> tuple[str, str, tuple]:
    """Two label lines and a colour for stable pose ``k``."""
    o = im.outcomes[k] if k < len(im.outcomes) else None
    pose = im.poses[k]
    cand = im.verdict.candidate_pose_index
    line1 = f"#{k}"
    colour = _GREY
    if o is None or o.status != "evaluated" or o.score is None:
        status = {"skipped_low": "skipped (too low)", "pruned": "pruned (cannot win)"}.get(getattr(o, "status", ""),
                                                                              getattr(o, "status", "not run"))
        line1 += f"  {status}"
    else:
        line1 += f"  N = {o.score.N}/{o.score.n_trials}"
        if k == cand:
            line1 += "  candidate"
            colour = _GREEN if im.verdict.is_chair else _RED
        elif shown is not None and k == shown.pose_index:
            line1 += "  best attempt"
            colour = _RED
        elif o.score.N:
            colour = (40, 40, 40)
    H = o.score.H_mean_correct_m if (o is not None and o.score is not None and o.score.N) else None
    drops = f"{pose.n_drops} drop{'s' if pose.n_drops != 1 else ''}"
    H_txt = f"mean H {H:.2f} m" if H is not None else "mean H –"
    line2 = f"{H_txt}  ·  top {o.top_height_m:.2f} m  ·  {drops}" if o else drops
    return line1, line2, colour


def _render_stable_poses(im, shown: ShownTrial | None, path: Path, opt: RenderOptions) -> None:
    obj = im.obj
    size = float(np.max(obj.extents_m))
    tw, th = opt.tile_size_px
    label_h = 38
    n = len(im.poses)
    cols = max(1, min(opt.sheet_columns, n))
    rows = max(1, math.ceil(n / cols))
    title_h, gap = 34, 4
    sheet_w = cols * tw + (cols - 1) * gap
    sheet = Image.new("RGB", (sheet_w, title_h + rows * (th + label_h + gap)), (255, 255, 255))
    d = ImageDraw.Draw(sheet)
    f_title, f1, f2 = _font(15, bold=True), _font(13, bold=True), _font(11)
    cand = im.verdict.candidate_pose_index
    head = f"{n} stable pose{'s' if n != 1 else ''}" + (f"  ·  candidate #{cand}" if cand is not None else "")
    name_w = sheet_w - 16 - int(d.textlength(head + "  ·  ", font=f_title))
    d.text((8, 8), head + "  ·  " + _fit_text(d, str(obj.name), f_title, name_w, keep_end=True), font=f_title,
           fill=(30, 30, 30))
    if n == 0:
        d.text((8, title_h + 8), "no drop came to rest: no stable pose", font=f1, fill=_RED)
        sheet.save(path, optimize=True)
        return
    # Each pose at the yaw of its best correct sitting (so seats face the camera), else yaw 0;
    # one camera for every tile, so heights compare across tiles.
    placements = []
    for k, pose in enumerate(im.poses):
        o = im.outcomes[k] if k < len(im.outcomes) else None
        yaw_index = o.trials[o.best_trial].spec.yaw_index if (o is not None and o.best_trial is not None) else 0
        R, com, _ = trial_placement(obj, pose, TrialSpec(k, yaw_index, 0), im.settings.sitting)
        placements.append((R, com))
    pts = np.vstack([_object_points(obj, com, R, max_points=800) for R, com in placements])
    pts = _with_floor_patch(pts, 0.05 * size)
    with _Scene() as scene:
        scene.add_object(obj)
        _add_floor_for(scene, size)
        cam = _fit_camera(pts, tw / th, opt, margin=0.04)
        # Many poses (fine drop grids): skip the anti-aliasing to keep the time bounded.
        ss = opt.supersample if n <= 12 else 1
        for k, (R, com) in enumerate(placements):
            scene.set_object(com, R)
            img = scene.render(cam, (tw, th), supersample=ss)
            x0, y0 = (k % cols) * (tw + gap), title_h + (k // cols) * (th + label_h + gap)
            sheet.paste(img, (x0, y0))
            line1, line2, colour = _pose_label(im, k, shown)
            if shown is not None and k == shown.pose_index:
                d.rectangle([x0 + 1, y0 + 1, x0 + tw - 2, y0 + th + label_h - 2], outline=colour, width=3)
            d.text((x0 + 8, y0 + th + 3), _fit_text(d, line1, f1, tw - 12), font=f1, fill=colour)
            d.text((x0 + 8, y0 + th + 21), _fit_text(d, line2, f2, tw - 12), font=f2, fill=_GREY)
    sheet.save(path, optimize=True)


def _render_gif(im, shown: ShownTrial, rec: TrialRecording, path: Path, opt: RenderOptions) -> None:
    obj = im.obj
    size = float(np.max(obj.extents_m))
    frames = rec.frames
    # One fixed camera over the whole motion (the drop starts above the object).
    sample = frames[:: max(1, len(frames) // 12)] + [frames[-1]]
    pts = np.vstack([np.vstack([_object_points(obj, f.object_com_m, f.R_world_obb, 500), _agent_points(im.agent, f)])
                     for f in sample])
    pts = _with_floor_patch(pts, 0.03 * size)
    W, H = opt.gif_size_px
    title, colour = _headline(im, shown, compact=True)
    dt_s = im.settings.sitting.time_step_s
    f_title, f_small = _font(14, bold=True), _font(12)
    band = 24
    images = []
    with _Scene() as scene:
        scene.add_object(obj)
        scene.add_agent(im.agent)
        _add_floor_for(scene, size)
        cam = _fit_camera(pts, W / H, opt)
        for f in frames:
            scene.set_object(f.object_com_m, f.R_world_obb)
            scene.set_agent(f.link_positions_m, f.R_world_link)
            view = scene.render(cam, (W, H), supersample=1)
            # The title band sits above the view, not over it (the drop starts at the top edge).
            img = Image.new("RGB", (W, H + band), (255, 255, 255))
            img.paste(view, (0, band))
            d = ImageDraw.Draw(img)
            d.rectangle([0, 0, W, 2], fill=colour)
            d.text((6, 4), _fit_text(d, title, f_title, W - 80), font=f_title, fill=colour)
            d.text((W - 68, 6), f"t {f.step * dt_s:5.2f} s", font=f_small, fill=(40, 40, 40))
            images.append(img)
    _save_gif(images, path, frame_ms=int(round(1000 * dt_s * opt.gif_every_steps)), max_bytes=opt.gif_max_bytes)


def _save_gif(images: list, path: Path, frame_ms: int, max_bytes: int) -> None:
    """An animated GIF with one shared palette, no dithering (small files), thinned to fit."""
    frame_ms = max(20, frame_ms)
    keep = list(images)
    while True:
        # A palette from the first, middle and last frames covers the whole motion's colours.
        ref = [keep[0], keep[len(keep) // 2], keep[-1]]
        W, H = keep[0].size
        mosaic = Image.new("RGB", (W * len(ref), H))
        for i, r in enumerate(ref):
            mosaic.paste(r, (i * W, 0))
        pal = mosaic.quantize(colors=96, method=Image.Quantize.MEDIANCUT)
        q = [f.quantize(palette=pal, dither=Image.Dither.NONE) for f in keep]
        durations = [frame_ms] * len(q)
        durations[0] = 400  # a beat at the drop
        durations[-1] = 2000  # and at rest
        q[0].save(path, save_all=True, append_images=q[1:], duration=durations, loop=0, optimize=False,
                  disposal=1)
        if path.stat().st_size <= max_bytes or len(keep) <= 2:
            return
        keep = keep[:-1:2] + [keep[-1]]
        frame_ms *= 2


# ---------------------------------------------------------------------- entry point
def render_imagination(im: "Imagination", out_dir: str | os.PathLike, options: RenderOptions | None = None) -> list[Path]:
    """Write the renders of one imagination into ``out_dir`` and return their paths.

    Parameters
    ----------
    im : Imagination
        ``imagine(..., keep=True)``'s result.
    out_dir : path-like
        Created if needed.
    options : RenderOptions, optional

    Returns
    -------
    list of Path
        ``functional_pose.png``, ``stable_poses.png`` and, when a trial ran, ``sitting.gif``.
        A trial re-run that does not reproduce the pipeline's record raises a warning (and the
        caption says so); the images still show the re-run.
    """
    opt = options or RenderOptions()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    shown = choose_trial(im)
    rec = None
    if shown is not None:
        rec = record_trial(im, shown.pose_index, shown.trial_index, every_steps=opt.gif_every_steps)
        if not rec.reproduced:
            warnings.warn(f"{im.verdict.file}: re-running trial {shown} did not reproduce the pipeline's "
                          "result; the renders show the re-run", RuntimeWarning, stacklevel=2)
    files = [out / "functional_pose.png", out / "stable_poses.png"]
    _render_functional(im, shown, rec, files[0], opt)
    _render_stable_poses(im, shown, files[1], opt)
    if rec is not None:
        files.append(out / "sitting.gif")
        _render_gif(im, shown, rec, files[2], opt)
    return files
