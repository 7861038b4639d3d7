"""Load any supported mesh file into one metric triangle mesh, with clear errors.

Supported: OBJ, OFF, STL, PLY, GLB/GLTF (scenes are merged into one mesh, node transforms
applied).  Coordinates are read as the file stores them: no axis convention is applied (a .glb
is *not* converted from glTF's Y-up).  Units are metres unless ``units`` or ``scale`` say
otherwise.

Every problem with the input raises :class:`InputError`, whose message names the file and the
problem in one line; the command line prints it and exits with code 2.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
from pathlib import Path
from typing import Literal

import numpy as np
import trimesh

__all__ = ["InputError", "UNITS_M", "SUPPORTED_SUFFIXES", "load_mesh", "validate_mesh", "mesh_from_arrays"]

#: Metres per unit.
UNITS_M: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}

SUPPORTED_SUFFIXES = (".obj", ".off", ".stl", ".ply", ".glb", ".gltf")

#: Largest file accepted (bytes); beyond it loading alone would take minutes and gigabytes.
MAX_FILE_BYTES = 1 << 30


class InputError(ValueError):
    """The input mesh cannot be used.  ``str(err)`` is a one-line message naming the file."""


def load_mesh(
    path: str | os.PathLike,
    *,
    units: Literal["m", "cm", "mm", "in"] = "m",
    scale: float = 1.0,
) -> trimesh.Trimesh:
    """Read a mesh file and return one triangle mesh in metres.

    Parameters
    ----------
    path : path-like
        Mesh file (.obj, .off, .stl, .ply, .glb, .gltf).
    units : {"m", "cm", "mm", "in"}
        Unit of the file's coordinates.
    scale : float
        Extra uniform factor applied after the unit conversion.

    Returns
    -------
    trimesh.Trimesh
        Vertices in metres, in the file's own axes (scaled by ``UNITS_M[units] * scale``).

    Raises
    ------
    InputError
        Missing, empty, unreadable, unsupported or degenerate input.
    """
    p = Path(path)
    name = str(path)
    if units not in UNITS_M:
        raise InputError(f"{name}: unknown unit {units!r} (use m, cm, mm or in)")
    if not np.isfinite(scale) or scale <= 0:
        raise InputError(f"{name}: --scale must be a positive number, not {scale}")
    if not p.exists():
        raise InputError(f"{name}: file not found")
    if p.is_dir():
        raise InputError(f"{name}: is a directory, not a mesh file")
    suffix = p.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise InputError(
            f"{name}: unsupported file type {suffix or '(none)'!r} "
            f"(supported: {', '.join(s[1:] for s in SUPPORTED_SUFFIXES)})"
        )
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise InputError(f"{name}: cannot read ({exc.strerror})") from None
    if size == 0:
        raise InputError(f"{name}: file is empty")
    if size > MAX_FILE_BYTES:
        raise InputError(f"{name}: file is {size / 2**30:.1f} GiB, above the 1 GiB limit")
    if not os.access(p, os.R_OK):
        raise InputError(f"{name}: cannot read (permission denied)")

    loaded = _read(p, suffix, name)
    mesh = _as_single_mesh(loaded, name)
    factor = UNITS_M[units] * float(scale)
    if factor != 1.0:
        mesh.apply_scale(factor)
    validate_mesh(mesh, name)
    return mesh


def mesh_from_arrays(vertices, faces, name: str = "<array>") -> trimesh.Trimesh:
    """Build and validate a mesh from (n, 3) vertices in metres and (m, 3) triangle indices."""
    try:
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces, dtype=np.int64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: vertices/faces are not numeric arrays ({exc})") from None
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise InputError(f"{name}: need (n, 3) vertices and (m, 3) triangles, got {v.shape} and {f.shape}")
    if len(f) and (f.min() < 0 or f.max() >= len(v)):
        raise InputError(f"{name}: face indices out of range")
    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False)
    validate_mesh(mesh, name)
    return mesh


def validate_mesh(mesh: trimesh.Trimesh, name: str) -> None:
    """Raise :class:`InputError` unless ``mesh`` is usable: finite, with faces and a volume.

    "Volume" here means a non-degenerate extent along all three axes of its bounding box, since
    most real meshes are open surfaces whose enclosed volume is not defined.
    """
    v = np.asarray(mesh.vertices)
    if len(v) == 0:
        raise InputError(f"{name}: no vertices")
    if not np.all(np.isfinite(v)):
        bad = int((~np.isfinite(v)).any(axis=1).sum())
        raise InputError(f"{name}: {bad} vertices have NaN or infinite coordinates")
    if len(mesh.faces) == 0:
        raise InputError(f"{name}: no faces (a point cloud or a line drawing is not a surface)")
    areas = mesh.area_faces
    if not np.any(areas > 0):
        raise InputError(f"{name}: every face is degenerate (zero area)")
    used = v[np.unique(mesh.faces[areas > 0])]
    extent = used.max(axis=0) - used.min(axis=0)
    largest = float(extent.max())
    if largest <= 0:
        raise InputError(f"{name}: all vertices coincide")
    # Rank of the centred vertex cloud: a plane or a line has no volume to stand on.
    centred = used - used.mean(axis=0)
    singular = np.linalg.svd(centred[:: max(1, len(centred) // 20000)], compute_uv=False)
    if singular[-1] <= 1e-9 * singular[0]:
        raise InputError(f"{name}: flat (all faces lie in one plane): no volume")


# ---------------------------------------------------------------------- internals
def _read(p: Path, suffix: str, name: str):
    # trimesh logs warnings (and some loaders print) for recoverable problems; we report
    # problems ourselves, so keep the user's terminal clean.
    log = logging.getLogger("trimesh")
    old_level = log.level
    log.setLevel(logging.ERROR)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            return trimesh.load(str(p), file_type=suffix[1:], process=False)
    except (MemoryError, RecursionError):
        raise InputError(f"{name}: too large or too deeply nested to load") from None
    except Exception as exc:  # loaders raise anything from KeyError to struct.error
        detail = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise InputError(f"{name}: cannot parse as {suffix[1:].upper()} ({detail})") from None
    finally:
        log.setLevel(old_level)


def _as_single_mesh(loaded, name: str) -> trimesh.Trimesh:
    if isinstance(loaded, trimesh.Scene):
        if len(loaded.geometry) == 0:
            raise InputError(f"{name}: the file holds no geometry")
        # dump() applies every node's transform; point clouds and paths are dropped.
        parts = [g for g in loaded.dump(concatenate=False) if isinstance(g, trimesh.Trimesh)]
        parts = [g for g in parts if len(g.faces) > 0]
        if not parts:
            raise InputError(f"{name}: the scene holds no triangle faces")
        mesh = parts[0] if len(parts) == 1 else trimesh.util.concatenate(parts)
    elif isinstance(loaded, trimesh.Trimesh):
        mesh = loaded
    elif isinstance(loaded, (list, tuple)):
        parts = [g for g in loaded if isinstance(g, trimesh.Trimesh) and len(g.faces) > 0]
        if not parts:
            raise InputError(f"{name}: no triangle faces in the file")
        mesh = trimesh.util.concatenate(parts)
    else:
        kind = type(loaded).__name__
        raise InputError(f"{name}: holds a {kind}, not a triangle mesh (no faces)")
    # A fresh, plain mesh: no visuals, merged duplicate vertices (STL stores none shared).
    mesh = trimesh.Trimesh(vertices=np.asarray(mesh.vertices, dtype=np.float64),
                           faces=np.asarray(mesh.faces, dtype=np.int64), process=False)
    if len(mesh.faces) and len(mesh.vertices):
        if mesh.faces.max() >= len(mesh.vertices) or mesh.faces.min() < 0:
            raise InputError(f"{name}: face indices out of range")
        if np.all(np.isfinite(mesh.vertices)):
            mesh.merge_vertices()
    return mesh
