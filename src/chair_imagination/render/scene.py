"""The render options, the camera, and the headless scene: the object and the body as visual
meshes in :class:`~chair_imagination.physics.bullet.BulletRenderer`, with the floor, shadows
and fog drawn here (world z up, metres)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh
from PIL import Image, ImageDraw

from .. import agent as agent_mod
from .replay import Frame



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


#: Seat markers: a disc on the seat and an arrow the way a sitter faces.
SEAT_RGBA = (0.90, 0.20, 0.25, 1.0)


def seat_marker(point_m, facing, size_m: float) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """A disc lying on the seat at ``point_m`` and an arrow from it along ``facing`` (world)."""
    p = np.asarray(point_m, float)
    f = np.asarray(facing, float)
    f = f / max(np.linalg.norm(f), 1e-12)
    disc = trimesh.creation.cylinder(radius=0.25 * size_m, height=0.01 * size_m + 0.004, sections=32)
    disc.apply_translation(p + [0.0, 0.0, 0.01])
    shaft_len, head_len = 0.55 * size_m, 0.2 * size_m
    shaft = trimesh.creation.cylinder(radius=0.03 * size_m, height=shaft_len, sections=12)
    shaft.apply_translation([0.0, 0.0, shaft_len / 2])
    head = trimesh.creation.cone(radius=0.08 * size_m, height=head_len, sections=16)
    head.apply_translation([0.0, 0.0, shaft_len])
    arrow = trimesh.util.concatenate([shaft, head])
    # The arrow is built along +z: turn it onto the facing, lift it a little above the disc.
    R = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], f)
    arrow.apply_transform(R)
    arrow.apply_translation(p + [0.0, 0.0, 0.03 * size_m + 0.01])
    return disc, arrow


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
        from ..physics.bullet import BulletRenderer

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

    def add_seat_markers(self, seats: list, size_m: float) -> None:
        """A marker (disc and facing arrow, world frame) per seat of a verdict's ``seats``."""
        for seat in seats:
            for part in seat_marker(seat["point_m"]["world"], seat["facing"]["world"], size_m):
                self._mesh_body(part.vertices, part.vertex_normals, part.faces, SEAT_RGBA)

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
