"""Load any supported mesh file into one metric triangle mesh, with clear errors.

Supported: OBJ, OFF, STL, PLY, GLB/GLTF (scenes are merged into one mesh, node transforms
applied).  Coordinates are read as the file stores them: no axis convention is applied (a .glb
is *not* converted from glTF's Y-up).  Units are metres unless ``units`` or ``scale`` say
otherwise.

Every problem with the input raises :class:`InputError`, whose message names the file and the
problem in one line; the command line prints it and exits with code 2.  Before a file reaches
trimesh's loaders it is checked for what those loaders get wrong or explain badly (see
docs/input-limits.md): archives and images with a mesh extension, a mesh format behind the
wrong extension, binary data in a text format, STL/PLY/OFF/GLB headers whose counts or lengths
disagree with the data (truncated files), OBJ face index 0, missing glTF buffer files and
compressed (Draco/meshopt) glTF geometry.  OFF is parsed here (strict counts); binary PLY whose
faces mix polygon sizes, which trimesh cannot read, is parsed here too.
"""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import re
import struct
import warnings
from pathlib import Path
from typing import Literal
from urllib.parse import unquote

import numpy as np
import trimesh

__all__ = ["InputError", "UNITS_M", "SUPPORTED_SUFFIXES", "MAX_FILE_BYTES", "MAX_FACES", "load_mesh", "validate_mesh",
           "as_single_mesh"]

#: Metres per unit.
UNITS_M: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}

SUPPORTED_SUFFIXES = (".obj", ".off", ".stl", ".ply", ".glb", ".gltf")

#: Largest file accepted (bytes); beyond it loading alone would take minutes and gigabytes.
MAX_FILE_BYTES = 1 << 30

#: Most faces accepted (counted from the file's header, or its face lines, before loading).
#: Loading takes about 0.8 KB of memory per face at its peak (docs/input-limits.md), so the limit
#: keeps a load under ~4 GiB; meshes above 100k faces are simplified before use anyway.
MAX_FACES = 5_000_000
_BYTES_PER_FACE = 800

_FORMAT = {".obj": "OBJ", ".off": "OFF", ".stl": "STL", ".ply": "PLY", ".glb": "GLB", ".gltf": "GLTF"}

_COMPRESSED_SUFFIXES = {".gz": "gzip-compressed", ".tgz": "gzip-compressed", ".zip": "a ZIP archive",
                        ".bz2": "bzip2-compressed", ".xz": "xz-compressed", ".7z": "a 7-Zip archive",
                        ".zst": "zstd-compressed", ".rar": "a RAR archive"}

# Leading bytes of files that are not meshes at all (or not a supported mesh format).
_MAGIC = (
    (b"\x1f\x8b", "a gzip-compressed file", "decompress it first (gunzip)"),
    (b"PK\x03\x04", "a ZIP archive", "extract the mesh from it first"),
    (b"PK\x05\x06", "an empty ZIP archive", "extract the mesh from it first"),
    (b"\xfd7zXZ\x00", "an xz-compressed file", "decompress it first (unxz)"),
    (b"7z\xbc\xaf\x27\x1c", "a 7-Zip archive", "extract the mesh from it first"),
    (b"Rar!\x1a\x07", "a RAR archive", "extract the mesh from it first"),
    (b"\x28\xb5\x2f\xfd", "a zstd-compressed file", "decompress it first (unzstd)"),
    (b"\x89PNG\r\n\x1a\n", "a PNG image", ""),
    (b"\xff\xd8\xff", "a JPEG image", ""),
    (b"GIF8", "a GIF image", ""),
    (b"%PDF-", "a PDF document", ""),
    (b"Kaydara FBX Binary", "an FBX file", "FBX is not supported: convert it to GLB or OBJ"),
    (b"BLENDER", "a Blender file", "export the model to GLB or OBJ from Blender"),
)

_PLY_TYPES = {"char": "b", "int8": "b", "uchar": "B", "uint8": "B", "short": "h", "int16": "h",
              "ushort": "H", "uint16": "H", "int": "i", "int32": "i", "uint": "I", "uint32": "I",
              "float": "f", "float32": "f", "double": "d", "float64": "d"}

# glTF extensions whose geometry trimesh cannot decode (it would load garbage or nothing).
_GLTF_UNREADABLE = {"KHR_draco_mesh_compression": "Draco mesh compression",
                    "EXT_meshopt_compression": "meshopt compression",
                    "KHR_meshopt_compression": "meshopt compression"}
_GLTF_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
_GLTF_COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}

_HEAD_BYTES = 1 << 16


def _a(fmt: str) -> str:
    """The article before a format's name as it is read out ("an OBJ", "an STL", "a PLY")."""
    return "an" if fmt[0] in "AEFHILMNORSX" else "a"


class InputError(ValueError):
    """The input mesh cannot be used.  ``str(err)`` is a one-line message naming the file."""

    def __init__(self, message: str):
        # One line, always: loaders' messages (and file names) can carry line breaks.
        super().__init__(re.sub(r"\s*[\r\n\v\f\x85\u2028\u2029]+\s*", " ", str(message)).strip())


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
        Missing, empty, unreadable, unsupported, truncated, corrupt or degenerate input.
    """
    p = Path(path)
    name = str(path)
    scale = _check_units_and_scale(units, scale, name)
    suffix, size, head = _check_file(p, name)

    # Loaders warn (numpy RuntimeWarnings, trimesh log records) about what we report ourselves:
    # keep stderr to the one line the command line prints.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        _sniff(head, size, suffix, name)
        loaded = _read(p, suffix, name, size, head)
        mesh = as_single_mesh(loaded, name, _FORMAT[suffix])
        if suffix != ".obj" and suffix != ".off":
            _check_float32_precision(mesh, name)
        factor = UNITS_M[units] * float(scale)
        if factor != 1.0:
            mesh.apply_scale(factor)
        validate_mesh(mesh, name)
    return mesh


def _check_units_and_scale(units: str, scale, name: str) -> float:
    """The scale as a float; InputError for an unknown unit or a scale that is not positive."""
    if units not in UNITS_M:
        raise InputError(f"{name}: unknown unit {units!r} (use m, cm, mm or in)")
    try:
        scale = float(scale)
    except (TypeError, ValueError):
        raise InputError(f"{name}: --scale must be a positive number, not {scale!r}") from None
    if not np.isfinite(scale) or scale <= 0:
        raise InputError(f"{name}: --scale must be a positive number, not {scale}")
    return scale


def _check_file(p: Path, name: str) -> tuple[str, int, bytes]:
    """(suffix, size in bytes, first bytes) of a readable, non-empty mesh file of a supported
    type, or InputError saying why not."""
    try:
        exists = p.exists()
    except OSError as exc:  # e.g. a name too long for the file system
        raise InputError(f"{name}: cannot access ({exc.strerror or exc})") from None
    if not exists:
        if p.is_symlink():
            raise InputError(f"{name}: file not found (a broken symbolic link to {os.readlink(p)})")
        raise InputError(f"{name}: file not found")
    if p.is_dir():
        raise InputError(f"{name}: is a directory, not a mesh file")
    suffix = p.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        supported = ", ".join(s[1:] for s in SUPPORTED_SUFFIXES)
        if suffix in _COMPRESSED_SUFFIXES:
            raise InputError(f"{name}: unsupported file type {suffix!r}: the file is "
                             f"{_COMPRESSED_SUFFIXES[suffix]}; extract the mesh first (supported: {supported})")
        raise InputError(f"{name}: unsupported file type {suffix or '(none)'!r} (supported: {supported})")
    if not p.is_file():
        raise InputError(f"{name}: not a regular file (a pipe, socket or device); pass a mesh file")
    try:
        size = p.stat().st_size
    except OSError as exc:
        raise InputError(f"{name}: cannot read ({exc.strerror})") from None
    if size == 0:
        raise InputError(f"{name}: file is empty")
    if size > MAX_FILE_BYTES:
        raise InputError(f"{name}: file is {size / 2**30:.1f} GiB, above the 1 GiB limit "
                         f"(simplify or split the mesh first)")
    if not os.access(p, os.R_OK):
        raise InputError(f"{name}: cannot read (permission denied)")
    try:
        with p.open("rb") as fh:
            head = fh.read(_HEAD_BYTES)
    except OSError as exc:
        raise InputError(f"{name}: cannot read ({exc.strerror or exc})") from None
    return suffix, size, head


def validate_mesh(mesh: trimesh.Trimesh, name: str) -> None:
    """Raise :class:`InputError` unless ``mesh`` is usable: finite, with faces and a volume.

    "Volume" here means a non-degenerate extent along all three axes of its bounding box, since
    most real meshes are open surfaces whose enclosed volume is not defined.
    """
    v = np.asarray(mesh.vertices)
    f = np.asarray(mesh.faces)
    if v.ndim != 2 or (len(v) and v.shape[1] != 3):
        raise InputError(f"{name}: vertices must have 3 coordinates, found shape {v.shape}")
    if len(v) == 0:
        if len(f) == 0:
            raise InputError(f"{name}: no vertices and no faces (nothing to load)")
        raise InputError(f"{name}: no vertices")
    if not np.all(np.isfinite(v)):
        bad = int((~np.isfinite(v)).any(axis=1).sum())
        raise InputError(f"{name}: {bad} vertices have NaN or infinite coordinates")
    if len(f) == 0:
        raise InputError(f"{name}: no faces (a point cloud or a line drawing is not a surface)")
    if f.ndim != 2 or f.shape[1] != 3:
        raise InputError(f"{name}: faces must be triangles, found shape {f.shape}")
    if f.min() < 0 or f.max() >= len(v):
        raise InputError(f"{name}: face indices out of range (the mesh has {len(v)} vertices)")
    with np.errstate(all="ignore"):
        areas = mesh.area_faces
        if not np.all(np.isfinite(areas)):
            raise InputError(f"{name}: coordinates too large to compute with (up to "
                             f"{np.abs(v).max():.3g}); check the units")
        if not np.any(areas > 0):
            raise InputError(f"{name}: every face is degenerate (zero area)")
        used = v[np.unique(f[areas > 0])]
        extent = used.max(axis=0) - used.min(axis=0)
        largest = float(extent.max())
        if largest <= 0:
            raise InputError(f"{name}: all vertices coincide")
        # Rank of the centred vertex cloud: a plane or a line has no volume to stand on.
        centred = used - used.mean(axis=0)
        try:
            singular = np.linalg.svd(centred[:: max(1, len(centred) // 20000)], compute_uv=False)
        except np.linalg.LinAlgError:
            raise InputError(f"{name}: degenerate geometry (its extent cannot be computed)") from None
    if not singular[-1] > 1e-9 * singular[0]:
        # A few wild vertices (a flipped exponent byte: 1e38) also make the cloud look flat to
        # the rank test, since the object's own thickness is then below its rounding; say so.
        lo, hi = np.percentile(used, [1, 99], axis=0)
        core = float((hi - lo).max())
        if core > 0 and largest > 1e3 * core:
            raise InputError(f"{name}: a few vertices lie far from the rest (the mesh is {largest:.3g} across, "
                             f"but 98% of its vertices lie within {core:.3g}): corrupt coordinates?")
        raise InputError(f"{name}: flat (all faces lie in one plane): no volume")


def _check_float32_precision(mesh: trimesh.Trimesh, name: str) -> None:
    """Binary formats store 32-bit floats: far from the origin they cannot resolve a small object.

    (Georeferenced scans are the usual case.)  Rejected when the float32 spacing at the largest
    coordinate exceeds 1% of the object's size; meshes whose coordinates are not float32 values
    (read from doubles) are left alone.
    """
    v = np.asarray(mesh.vertices)
    if not len(v) or not np.all(np.isfinite(v)):
        return
    far = float(np.abs(v).max())
    size = float(np.ptp(v, axis=0).max())
    spacing = float(np.spacing(np.float32(far)))
    if size > 0 and spacing > 0.01 * size and np.array_equal(v, v.astype(np.float32).astype(np.float64)):
        raise InputError(f"{name}: coordinates are up to {far:.4g} units from the origin but the object is "
                         f"only {size:.3g} across: the file's 32-bit floats resolve just {spacing:.2g} there, "
                         f"so the shape is lost; re-export it centred near the origin")


def _check_face_count(n_faces: int, name: str) -> None:
    if n_faces > MAX_FACES:
        raise InputError(f"{name}: {n_faces:,} faces, above the limit of {MAX_FACES:,} (loading would need about "
                         f"{n_faces * _BYTES_PER_FACE / 2**30:.0f} GiB of memory); simplify the mesh first, e.g. "
                         f"with Blender's Decimate modifier or MeshLab's quadric edge collapse")


# ---------------------------------------------------------------------- sniffing
def _sniff(head: bytes, size: int, suffix: str, name: str) -> None:
    """Reject files whose content is not what their extension says."""
    fmt = _FORMAT[suffix]
    for magic, what, advice in _MAGIC:
        if head.startswith(magic):
            raise InputError(f"{name}: cannot parse as {fmt}: the file is {what}, not a mesh file"
                             + (f"; {advice}" if advice else ""))
    if re.match(rb"BZh[1-9]1AY&SY", head):
        raise InputError(f"{name}: cannot parse as {fmt}: the file is a bzip2-compressed file, not a mesh "
                         f"file; decompress it first (bunzip2)")
    lead = head.lstrip()[:512].lower()
    if lead.startswith((b"<!doctype html", b"<html", b"<?xml", b"<head", b"<body")):
        what = "an HTML page (a failed download?)" if b"html" in lead[:64] else "an XML file (COLLADA .dae?)"
        raise InputError(f"{name}: cannot parse as {fmt}: the file is {what}, not a mesh file")
    actual = _detect_format(head, size)
    if actual is not None and actual != suffix:
        raise InputError(f"{name}: cannot parse as {fmt}: the content is {_a(_FORMAT[actual])} {_FORMAT[actual]} "
                         f"file; rename it to {Path(name).stem}{actual}")
    if suffix in (".obj", ".off", ".gltf") and b"\0" in head and not head.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise InputError(f"{name}: cannot parse as {fmt}: the file holds binary data, but {fmt} is a text "
                         f"format (corrupt, or not {_a(fmt)} {fmt} file)")


def _detect_format(head: bytes, size: int) -> str | None:
    """The mesh format the content unmistakably is, or None."""
    if head.startswith(b"glTF"):
        return ".glb"
    if re.match(rb"ply[ \t]*\r?\n", head):
        return ".ply"
    if re.match(rb"(?:ST)?C?N?OFF(?:[ \t]*\r?\n|[ \t]+\d)", head):
        return ".off"
    lead = head.lstrip()
    if lead.startswith(b"{") and b'"asset"' in head:
        return ".gltf"
    if lead[:5].lower() == b"solid" and b"facet" in head and b"\0" not in head:
        return ".stl"
    if size > 84 and b"\0" in head[:84 + 50] and len(head) >= 84:
        n = struct.unpack_from("<I", head, 80)[0]
        if n > 0 and 84 + 50 * n == size:
            return ".stl"
    return None


# ---------------------------------------------------------------------- reading
def _read(p: Path, suffix: str, name: str, size: int, head: bytes):
    fmt = _FORMAT[suffix]
    source = str(p)
    # trimesh logs (and some loaders print) for recoverable problems; we report problems
    # ourselves, so keep the user's terminal clean.
    log = logging.getLogger("trimesh")
    old_level = log.level
    log.setLevel(logging.CRITICAL + 1)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            if suffix == ".off":
                return _read_off(p.read_bytes(), name)
            if suffix == ".stl":
                _check_stl(p, size, head, name)
            elif suffix == ".ply":
                data = p.read_bytes()
                header = _ply_header(data, name)
                cleaned = _clean_ply_header(data, header)
                if cleaned is not data:
                    data, header = cleaned, _ply_header(cleaned, name)
                if header["format"] == "ascii":
                    _check_ply_ascii(data, header, name)
                n_faces = next(e["count"] for e in header["elements"] if e["name"] == "face")
                if header["format"] == "ascii" or len(data) - header["offset"] >= 13 * n_faces:
                    _check_face_count(n_faces, name)  # (a binary file too short for them is truncated)
                try:
                    return trimesh.load(io.BytesIO(data), file_type="ply", process=False)
                except (MemoryError, RecursionError):
                    raise
                except Exception:  # noqa: BLE001 - binary: e.g. faces that mix polygon sizes
                    if header["format"] == "ascii":
                        raise
                    return _read_ply_binary(data, header, name)
            elif suffix == ".obj":
                data = p.read_bytes()
                _check_face_count(data.count(b"\nf ") + data.startswith(b"f "), name)
                fixed = _check_obj(data, name)
                if fixed is not None:
                    resolver = trimesh.resolvers.FilePathResolver(source)
                    return trimesh.load(io.BytesIO(fixed), file_type="obj", process=False, resolver=resolver)
            elif suffix in (".glb", ".gltf"):
                _check_gltf(p, suffix, size, head, name)
            return trimesh.load(source, file_type=suffix[1:], process=False)
    except InputError:
        raise
    except (MemoryError, RecursionError):
        raise InputError(f"{name}: too large or too deeply nested to load") from None
    except Exception as exc:  # loaders raise anything from KeyError to struct.error
        raise InputError(f"{name}: cannot parse as {fmt}: {_explain(exc, fmt)}") from None
    finally:
        log.setLevel(old_level)


def _explain(exc: BaseException, fmt: str) -> str:
    """A reader's exception as a plain reason (the raw message kept in brackets when useful)."""
    text = str(exc).strip()
    raw = (text.splitlines()[0] if text else "")[:120]
    if re.search(r"unmatched data|could not convert string|invalid literal for int|non-numeric", text):
        return "a vertex or face line holds something that is not a number (corrupt or truncated file)"
    m = re.search(r"index (-?\d+) is out of bounds for axis \d+ with size (\d+)", text)
    if m:
        return f"a face refers to a vertex that does not exist (the file has {m.group(2)} vertices)"
    if re.search(r"cannot reshape array|unexpected length|not expected length|buffer is smaller|"
                 r"too short|truncated", text, re.I):
        return f"the data do not match the sizes the file declares (truncated or corrupt {fmt} file)"
    if isinstance(exc, json.JSONDecodeError) or re.search(r"Unterminated string|Expecting .* delimiter|"
                                                          r"Expecting value|Extra data", text):
        return f"its JSON is not valid (truncated or corrupt file; {raw})"
    if isinstance(exc, UnicodeDecodeError):
        return "the text is in an unknown encoding (not UTF-8 or UTF-16)"
    kind = type(exc).__name__
    return f"malformed or truncated {fmt} file ({kind}{': ' + raw if raw else ''})"


def as_single_mesh(loaded, name: str, fmt: str = "mesh") -> trimesh.Trimesh:
    if isinstance(loaded, trimesh.Scene):
        if len(loaded.geometry) == 0:
            raise InputError(f"{name}: no mesh data found in the file (is it really {_a(fmt)} {fmt} file?)")
        # dump() applies every node's transform; point clouds and paths are dropped.
        parts = [g for g in loaded.dump(concatenate=False) if isinstance(g, trimesh.Trimesh)]
        parts = [g for g in parts if len(g.faces) > 0]
        if not parts:
            raise InputError(f"{name}: the scene holds no triangle faces (only points or lines)")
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
        what = {"PointCloud": "only vertices", "Path3D": "only lines", "Path2D": "only 2D lines"}.get(kind, f"a {kind}")
        raise InputError(f"{name}: no faces: the file holds {what}, not a triangle surface")
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    if v.ndim != 2 or (len(v) and v.shape[1] != 3):
        raise InputError(f"{name}: vertices must have 3 coordinates (x y z), found {v.shape[-1]}")
    if f.size == 0:
        f = f.reshape(0, 3)
    if len(f) and len(v) and (f.max() >= len(v) or f.min() < 0):
        raise InputError(f"{name}: face indices out of range (the file has {len(v)} vertices)")
    finite = np.isfinite(v).all(axis=1)
    if not finite.all() and len(f) and finite[f].all():
        # Only vertices no face uses are broken (junk some exporters write): drop them.
        keep = np.flatnonzero(finite)
        remap = np.full(len(v), -1, dtype=np.int64)
        remap[keep] = np.arange(len(keep))
        v, f = v[keep], remap[f]
    # A fresh, plain mesh: no visuals, merged duplicate vertices (STL stores none shared).
    mesh = trimesh.Trimesh(vertices=v, faces=f, process=False)
    if len(mesh.faces) and len(mesh.vertices) and np.all(np.isfinite(mesh.vertices)):
        mesh.merge_vertices()
    return mesh


# ---------------------------------------------------------------------- OBJ
def _check_obj(data: bytes, name: str) -> bytes | None:
    """Checks trimesh's OBJ reader lacks; returns repaired bytes or None when nothing needed repair.

    Repaired (trimesh would read nothing or garbage): UTF-16 text, classic Mac OS line ends
    (CR only), tabs as separators, indented lines.
    """
    original = data
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        try:
            data = data.decode("utf-16").encode("utf-8")
        except UnicodeDecodeError:
            raise InputError(f"{name}: cannot parse as OBJ: the UTF-16 text is corrupt") from None
    if b"\n" not in data and b"\r" in data:
        data = data.replace(b"\r", b"\n")  # classic Mac OS line ends: one line otherwise
    if b"\t" in data:
        data = data.replace(b"\t", b" ")  # tabs are blanks in OBJ; trimesh wants spaces
    if data.startswith(b" ") or b"\n " in data:
        data = re.sub(rb"(?m)^ +", b"", data)  # indented lines
    if re.search(rb"(?m)^v +-?\d+,\d+ +-?\d+,\d", data[:1 << 16]):
        raise InputError(f"{name}: cannot parse as OBJ: the numbers use decimal commas (like 0,5); OBJ needs "
                         f"decimal points (re-export with a '.' decimal separator)")
    fixed = data if data is not original else None
    line = _find_face_index_zero(data)
    if line is not None:
        raise InputError(f"{name}: cannot parse as OBJ: line {line} has the face index 0, but OBJ vertex "
                         f"indices start at 1 (corrupt file)")
    return fixed


def _find_face_index_zero(data: bytes, chunk: int = 1 << 24) -> int | None:
    """Line number (1-based) of the first ``f`` line with a vertex index 0, or None.

    Vectorised over chunks of the file: a '0' that starts a token (after a blank) and ends the
    vertex index (before a blank, '/' or the line end), on a line that starts with ``f``.
    """
    if not any(t in data for t in (b" 0 ", b" 0/", b" 0\n", b" 0\r", b"\t0")) and not data.endswith(b" 0"):
        return None  # the common case, found at memchr speed
    a = np.frombuffer(data, dtype=np.uint8)
    n = len(a)
    lines_before, last_newline = 0, -1
    for lo in range(0, n, chunk):
        hi = min(n, lo + chunk)
        cur = a[lo:hi]
        prev = np.empty_like(cur)
        prev[0] = a[lo - 1] if lo else 10
        prev[1:] = cur[:-1]
        nxt = np.empty_like(cur)
        nxt[-1] = a[hi] if hi < n else 10
        nxt[:-1] = cur[1:]
        hit = (cur == 48) & ((prev == 32) | (prev == 9))
        hit &= (nxt == 32) | (nxt == 9) | (nxt == 47) | (nxt == 10) | (nxt == 13)
        newlines = np.flatnonzero(cur == 10)
        cand = np.flatnonzero(hit)
        if len(cand):
            k = np.searchsorted(newlines, cand)
            after = newlines[np.maximum(k - 1, 0)] + 1 + lo if len(newlines) else np.zeros_like(k)
            starts = np.where(k > 0, after, last_newline + 1)
            second = a[np.minimum(starts + 1, n - 1)]
            is_face = (a[starts] == ord("f")) & ((second == 32) | (second == 9))
            if is_face.any():
                return lines_before + int(k[np.argmax(is_face)]) + 1
        lines_before += len(newlines)
        if len(newlines):
            last_newline = lo + int(newlines[-1])
    return None


# ---------------------------------------------------------------------- OFF
def _read_off(data: bytes, name: str) -> trimesh.Trimesh:
    """OFF with strict counts (trimesh's reader ignores missing and extra lines)."""
    try:
        text = trimesh.util.decode_text(data)
    except Exception:  # noqa: BLE001
        raise InputError(f"{name}: cannot parse as OFF: the text is in an unknown encoding") from None
    if "#" in text:
        lines = [ln for ln in (raw.split("#", 1)[0].strip() for raw in text.splitlines()) if ln]
    else:
        lines = [ln for ln in (raw.strip() for raw in text.splitlines()) if ln]
    if not lines:
        raise InputError(f"{name}: cannot parse as OFF: no data (only comments or blank lines)")
    first = lines[0].split()
    keyword = first[0]
    if re.fullmatch(r"(?:ST)?C?N?OFF", keyword):
        counts = first[1:] or (lines[1].split() if len(lines) > 1 else [])
        start = 1 if first[1:] else 2
    elif re.fullmatch(r"(?:ST)?C?N?(?:4|n)OFF", keyword):
        raise InputError(f"{name}: cannot parse as OFF: {keyword} (4- or n-dimensional) is not supported")
    elif re.fullmatch(r"\d+", keyword):
        counts, start = first, 1  # the header keyword is optional (Geomview)
    else:
        raise InputError(f"{name}: cannot parse as OFF: bad header {keyword[:40]!r} (the first line must be "
                         f"OFF, COFF, NOFF or STOFF)")
    try:
        nv, nf = int(counts[0]), int(counts[1])
    except (IndexError, ValueError):
        raise InputError(f"{name}: cannot parse as OFF: the counts line must be 'vertices faces edges', "
                         f"found {' '.join(counts)[:40]!r}") from None
    if nv < 0 or nf < 0:
        raise InputError(f"{name}: cannot parse as OFF: negative counts in the header ({nv} vertices, {nf} faces)")
    have = len(lines) - start
    if have < nv + nf:
        raise InputError(f"{name}: cannot parse as OFF: the header declares {nv} vertices and {nf} faces, "
                         f"but the file has only {have} data lines (truncated, or the header is wrong)")
    if have > nv + nf:
        raise InputError(f"{name}: cannot parse as OFF: the file has {have - nv - nf} more data lines than "
                         f"its header declares ({nv} vertices, {nf} faces): the header is wrong")
    _check_face_count(nf, name)
    v = _off_vertices(lines[start:start + nv], name)
    faces = _off_faces(lines[start + nv:start + nv + nf], name)
    if len(faces) and (faces.min() < 0 or faces.max() >= nv):
        bad = int(faces.max()) if faces.max() >= nv else int(faces.min())
        raise InputError(f"{name}: cannot parse as OFF: a face refers to vertex {bad}, but the file has "
                         f"{nv} vertices (indices start at 0)")
    return trimesh.Trimesh(vertices=v, faces=faces, process=False)


def _numbers(lines: list[str]) -> np.ndarray:
    """All whitespace-separated numbers of ``lines``, fast (stops early at a non-number)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return np.fromstring(" ".join(lines), dtype=np.float64, sep=" ")


def _off_vertices(lines: list[str], name: str) -> np.ndarray:
    nv = len(lines)
    if nv == 0:
        return np.zeros((0, 3))
    width = len(lines[0].split())
    flat = _numbers(lines)
    if width >= 3 and flat.size == nv * width:  # fast path: every line x y z [colour/normal...]
        return flat.reshape(nv, width)[:, :3].copy()
    try:
        v = np.array([ln.split()[:3] for ln in lines], dtype=np.float64)
    except ValueError:
        v = None
    if v is None or v.shape != (nv, 3):
        raise InputError(f"{name}: cannot parse as OFF: a vertex line is not 3 numbers (x y z)")
    return v


def _off_faces(lines: list[str], name: str) -> np.ndarray:
    nf = len(lines)
    if nf == 0:
        return np.zeros((0, 3), dtype=np.int64)
    first = lines[0].split()
    width = len(first)
    flat = _numbers(lines)
    if flat.size == nf * width and width >= 4:  # fast path: one polygon size, maybe colour columns
        arr = flat.reshape(nf, width)
        k = arr[:, 0]
        if np.all(k == k[0]) and 3 <= k[0] <= width - 1:
            idx = arr[:, 1:int(k[0]) + 1]
            if np.all(idx == np.round(idx)):
                return np.asarray(trimesh.geometry.triangulate_quads(idx.astype(np.int64)), dtype=np.int64)
    polys = []
    try:
        for i, ln in enumerate(lines):
            r = ln.split()
            k = int(r[0])
            if k < 3 or len(r) < k + 1:
                raise InputError(f"{name}: cannot parse as OFF: face {i} declares {k} vertices but lists "
                                 f"{len(r) - 1} (a face needs at least 3)")
            polys.append([int(t) for t in r[1:k + 1]])
    except InputError:
        raise
    except ValueError:
        raise InputError(f"{name}: cannot parse as OFF: a face line holds something that is not an "
                         f"integer index") from None
    return np.asarray(trimesh.geometry.triangulate_quads(polys), dtype=np.int64).reshape(-1, 3)


# ---------------------------------------------------------------------- STL
def _check_stl(p: Path, size: int, head: bytes, name: str) -> None:
    n = struct.unpack_from("<I", head, 80)[0] if len(head) >= 84 else None
    if n is not None and size == 84 + 50 * n:
        if n == 0:
            raise InputError(f"{name}: cannot parse as STL: a binary STL with 0 triangles (no faces)")
        _check_face_count(n, name)
        return  # consistent binary STL
    is_text = head.lstrip()[:5].lower() == b"solid" and b"\0" not in head
    if not is_text:
        if n is None:
            raise InputError(f"{name}: cannot parse as STL: {size} bytes is too short for a binary STL and "
                             f"it is not ASCII STL (truncated or corrupt)")
        raise InputError(f"{name}: cannot parse as STL: not ASCII STL, and as binary STL its header declares "
                         f"{n} triangles ({84 + 50 * n} bytes) but the file has {size} bytes (truncated, "
                         f"or corrupt)")
    data = p.read_bytes()
    if b"endfacet" not in data:
        data = data.lower()  # keywords in capitals
    if b"endsolid" not in data[-4096:]:
        raise InputError(f"{name}: cannot parse as STL: the ASCII STL has no closing 'endsolid' line "
                         f"(truncated file)")
    facets = data.count(b"endfacet")
    if facets == 0:
        raise InputError(f"{name}: cannot parse as STL: the ASCII STL holds no facets (no faces)")
    _check_face_count(facets, name)
    vertices = data.count(b"vertex")
    if vertices != 3 * facets:
        raise InputError(f"{name}: cannot parse as STL: {facets} facets with {vertices} vertices; each facet "
                         f"needs exactly 3 (corrupt file)")


# ---------------------------------------------------------------------- PLY
def _ply_header(data: bytes, name: str) -> dict:
    """Parse and check a PLY header: format, elements and their properties, data offset."""
    m = re.search(rb"end_header[ \t]*(?:\r\n|\n|\r|\Z)", data[:1 << 20])
    if not data.startswith(b"ply"):
        raise InputError(f"{name}: cannot parse as PLY: not a PLY file (the first line must be 'ply')")
    if m is None:
        raise InputError(f"{name}: cannot parse as PLY: the header has no end_header line (truncated, or not "
                         f"a PLY file)")
    text = data[:m.start()].decode("ascii", errors="replace")
    fmt = None
    elements: list[dict] = []
    for ln, raw in enumerate(text.splitlines()[1:], start=2):
        t = raw.split()
        if not t or t[0] in ("comment", "obj_info"):
            continue
        if t[0] == "format":
            if len(t) < 2 or t[1] not in ("ascii", "binary_little_endian", "binary_big_endian"):
                raise InputError(f"{name}: cannot parse as PLY: unknown format {' '.join(t[1:2])!r} on header "
                                 f"line {ln} (ascii, binary_little_endian or binary_big_endian)")
            fmt = t[1]
        elif t[0] == "element":
            if len(t) != 3 or not re.fullmatch(r"\d+", t[2]):
                raise InputError(f"{name}: cannot parse as PLY: header line {ln} must be 'element NAME COUNT', "
                                 f"found {raw.strip()[:60]!r}")
            elements.append({"name": t[1], "count": int(t[2]), "props": []})
        elif t[0] == "property":
            if not elements:
                raise InputError(f"{name}: cannot parse as PLY: a property before any element (header line {ln})")
            if len(t) == 5 and t[1] == "list" and t[2] in _PLY_TYPES and t[3] in _PLY_TYPES \
                    and _PLY_TYPES[t[2]] in "bBhHiI":
                elements[-1]["props"].append((t[4], t[3], t[2]))
            elif len(t) == 3 and t[1] in _PLY_TYPES:
                elements[-1]["props"].append((t[2], t[1], None))
            else:
                raise InputError(f"{name}: cannot parse as PLY: unknown property type on header line {ln}: "
                                 f"{raw.strip()[:60]!r}")
    if fmt is None:
        raise InputError(f"{name}: cannot parse as PLY: the header has no format line")
    by_name = {e["name"]: e for e in elements}
    vertex = by_name.get("vertex")
    if vertex is None or not {"x", "y", "z"} <= {p[0] for p in vertex["props"]}:
        raise InputError(f"{name}: cannot parse as PLY: no vertex element with x, y, z properties in the header")
    face = by_name.get("face")
    if face is None or not any(p[2] is not None for p in face["props"]) or face["count"] == 0:
        others = ", ".join(e["name"] for e in elements if e["name"] != "vertex") or "none"
        hint = " (triangle strips are not supported)" if "tristrips" in by_name else ""
        raise InputError(f"{name}: no faces (a point cloud is not a surface): the PLY file declares "
                         f"{vertex['count']} vertices and no face list (other elements: {others}){hint}")
    return {"format": fmt, "elements": elements, "offset": m.end()}


def _clean_ply_header(data: bytes, header: dict) -> bytes:
    """Drop blank lines from the header (trimesh's reader fails on them); the data stay as they are."""
    head = data[:header["offset"]]
    lines = head.splitlines(keepends=True)
    kept = [ln for ln in lines if ln.strip()]
    if len(kept) == len(lines):
        return data
    return b"".join(kept) + data[header["offset"]:]


def _ply_counts(header: dict) -> str:
    plural = {"vertex": "vertices", "face": "faces"}
    return ", ".join(f"{e['count']} {plural.get(e['name'], e['name'] + ' elements')}" for e in header["elements"])


def _check_ply_ascii(data: bytes, header: dict, name: str) -> None:
    body = data[header["offset"]:]
    declared = sum(e["count"] for e in header["elements"])
    stripped = body.strip()
    n = stripped.count(b"\n") + 1 if stripped else 0
    if n != declared:  # maybe blank lines in between: count exactly
        n = sum(1 for line in body.splitlines() if line.strip())
    if n < declared:
        raise InputError(f"{name}: cannot parse as PLY: the header declares {_ply_counts(header)} ({declared} "
                         f"lines) but the file has {n} data lines (truncated, or the header is wrong)")
    if n > declared:
        raise InputError(f"{name}: cannot parse as PLY: the file has {n - declared} more data lines than its "
                         f"header declares ({_ply_counts(header)}): the header is wrong")


def _read_ply_binary(data: bytes, header: dict, name: str) -> trimesh.Trimesh:
    """Exact binary PLY reader for what trimesh refuses (faces mixing polygon sizes) or misreads."""
    e = "<" if header["format"] == "binary_little_endian" else ">"
    pos, end = header["offset"], len(data)
    vertices, polys = None, None

    def short(el, i):
        return InputError(f"{name}: cannot parse as PLY: the binary data end inside {el} #{i}, but the header "
                          f"declares {_ply_counts(header)} (truncated, or the header's counts are wrong)")

    for el in header["elements"]:
        props, count = el["props"], el["count"]
        if all(lt is None for _, _, lt in props):
            try:
                dt = np.dtype([(pn, e + _PLY_TYPES[pt]) for pn, pt, _ in props])
            except ValueError:
                raise InputError(f"{name}: cannot parse as PLY: repeated property names in element "
                                 f"{el['name']!r}") from None
            need = count * dt.itemsize
            if pos + need > end:
                raise short(el["name"], (end - pos) // max(dt.itemsize, 1))
            arr = np.frombuffer(data, dtype=dt, count=count, offset=pos)
            pos += need
            if el["name"] == "vertex":
                vertices = np.column_stack([arr["x"], arr["y"], arr["z"]]).astype(np.float64)
            continue
        steps = []
        for pn, pt, lt in props:
            if lt is None:
                steps.append((False, struct.calcsize(e + _PLY_TYPES[pt]), None, None))
            else:
                cs = struct.Struct(e + _PLY_TYPES[lt])
                steps.append((True, cs, _PLY_TYPES[pt], pn in ("vertex_indices", "vertex_index")))
        want = el["name"] == "face"
        out = []
        for i in range(count):
            for is_list, a, code, keep in steps:
                if not is_list:
                    pos += a
                    continue
                if pos + a.size > end:
                    raise short(el["name"], i)
                k = a.unpack_from(data, pos)[0]
                pos += a.size
                nbytes = k * struct.calcsize(e + code)
                if k < 0 or pos + nbytes > end:
                    raise short(el["name"], i)
                if want and keep:
                    out.append(struct.unpack_from(f"{e}{k}{code}", data, pos))
                pos += nbytes
            if pos > end:
                raise short(el["name"], i)
        if want:
            polys = out
    if pos != end:
        raise InputError(f"{name}: cannot parse as PLY: {end - pos} bytes follow the data the header declares "
                         f"({_ply_counts(header)}): the header's counts are wrong or the file is corrupt")
    if any(len(f) < 3 for f in polys or []):
        raise InputError(f"{name}: cannot parse as PLY: a face has fewer than 3 vertices")
    faces = np.asarray(trimesh.geometry.triangulate_quads(polys or []), dtype=np.int64).reshape(-1, 3)
    return trimesh.Trimesh(vertices=vertices if vertices is not None else np.zeros((0, 3)), faces=faces,
                           process=False)


# ---------------------------------------------------------------------- glTF
def _check_gltf(p: Path, suffix: str, size: int, head: bytes, name: str) -> None:
    fmt = _FORMAT[suffix]
    bin_len = None
    if suffix == ".glb":
        if not head.startswith(b"glTF"):
            hint = "; it looks like JSON: rename it to .gltf" if head.lstrip().startswith(b"{") else ""
            raise InputError(f"{name}: cannot parse as GLB: not a binary glTF file (no 'glTF' signature){hint}")
        if size < 20:
            raise InputError(f"{name}: cannot parse as GLB: {size} bytes is too short (truncated file)")
        version, _length, json_len, json_type = struct.unpack_from("<IIII", head, 4)
        if version != 2:
            raise InputError(f"{name}: cannot parse as GLB: glTF version {version} is not supported (only 2)")
        if json_type != 0x4E4F534A:
            raise InputError(f"{name}: cannot parse as GLB: the first chunk is not JSON (corrupt file)")
        if 20 + json_len > size:
            raise InputError(f"{name}: cannot parse as GLB: the JSON chunk declares {json_len} bytes but the file "
                             f"ends after {size - 20} (truncated file)")
        with p.open("rb") as fh:
            fh.seek(20)
            raw = fh.read(json_len)
            chunk = fh.read(8)
        if len(chunk) == 8:
            blen, btype = struct.unpack("<II", chunk)
            if btype == 0x004E4942:
                if 28 + json_len + blen > size:
                    raise InputError(f"{name}: cannot parse as GLB: the binary chunk declares {blen} bytes but "
                                     f"the file ends after {size - 28 - json_len} (truncated file)")
                bin_len = blen
    else:
        raw = p.read_bytes()
        if not raw.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(b"{"):
            raise InputError(f"{name}: cannot parse as GLTF: not a glTF JSON file (it does not start with '{{')")
    try:
        doc = json.loads(raw.decode("utf-8-sig"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"{name}: cannot parse as {fmt}: its JSON is not valid (truncated or corrupt; "
                         f"{str(exc)[:80]})") from None
    try:
        _check_gltf_doc(doc, p, fmt, bin_len, name)
    except InputError:
        raise
    except (TypeError, KeyError, AttributeError, ValueError, IndexError) as exc:
        raise InputError(f"{name}: cannot parse as {fmt}: malformed glTF structure "
                         f"({type(exc).__name__}: {str(exc)[:80]})") from None


def _check_gltf_doc(doc, p: Path, fmt: str, bin_len, name: str) -> None:
    bad = f"{name}: cannot parse as {fmt}"
    if not isinstance(doc, dict):
        raise InputError(f"{bad}: not a glTF document (the JSON is not an object)")
    version = str((doc.get("asset") or {}).get("version", "2.0"))
    if not version.startswith("2"):
        raise InputError(f"{bad}: glTF version {version} is not supported (only 2.x)")
    exts = set(doc.get("extensionsRequired") or []) | set(doc.get("extensionsUsed") or [])
    unreadable = sorted(x for x in exts if x in _GLTF_UNREADABLE)
    if unreadable:
        raise InputError(f"{bad}: the geometry uses {_GLTF_UNREADABLE[unreadable[0]]} ({unreadable[0]}), which "
                         f"cannot be read; re-export the model without mesh compression")
    meshes = doc.get("meshes") or []
    if not meshes:
        raise InputError(f"{name}: the file holds no meshes (a glTF scene without geometry)")
    buffers = doc.get("buffers") or []
    sizes = []
    for i, b in enumerate(buffers):
        declared = int(b.get("byteLength", 0))
        uri = b.get("uri")
        if uri is None:
            if bin_len is None or bin_len < declared:
                raise InputError(f"{bad}: buffer {i} ({declared} bytes) has no data (no or a too short binary "
                                 f"chunk: truncated file)")
        elif not str(uri).startswith("data:"):
            target = p.parent / unquote(str(uri))
            if not target.is_file():
                raise InputError(f"{bad}: it references the buffer file {uri!r}, which is missing (keep it "
                                 f"next to {p.name})")
            if target.stat().st_size < declared:
                raise InputError(f"{bad}: the buffer file {uri!r} is shorter than its declared {declared} bytes "
                                 f"(truncated)")
        sizes.append(declared)
    views = doc.get("bufferViews") or []
    for i, bv in enumerate(views):
        b = int(bv["buffer"])
        if not 0 <= b < len(sizes) or int(bv.get("byteOffset", 0)) + int(bv["byteLength"]) > sizes[b]:
            raise InputError(f"{bad}: buffer view {i} lies outside its buffer (corrupt file)")
    for i, acc in enumerate(doc.get("accessors") or []):
        if "bufferView" not in acc:
            continue
        v = int(acc["bufferView"])
        if not 0 <= v < len(views):
            raise InputError(f"{bad}: accessor {i} refers to a missing buffer view (corrupt file)")
        elem = _GLTF_COMPONENTS[acc["type"]] * _GLTF_COMPONENT_BYTES[int(acc["componentType"])]
        count = int(acc["count"])
        stride = int(views[v].get("byteStride") or elem)
        need = int(acc.get("byteOffset", 0)) + (count - 1) * stride + elem if count > 0 else 0
        if need > int(views[v]["byteLength"]):
            raise InputError(f"{bad}: accessor {i} ({count} items) reads past the end of its data (corrupt "
                             f"file, or its counts are wrong)")
    accessors = doc.get("accessors") or []
    n_faces = 0
    for m, mesh in enumerate(meshes):
        for prim in mesh.get("primitives") or []:
            refs = list((prim.get("attributes") or {}).values()) + ([prim["indices"]] if "indices" in prim else [])
            if any(not 0 <= int(r) < len(accessors) for r in refs):
                raise InputError(f"{bad}: mesh {m} refers to vertex data that does not exist (corrupt file)")
            if prim.get("mode", 4) in (4, 5, 6):
                corners = prim["indices"] if "indices" in prim else (prim.get("attributes") or {}).get("POSITION")
                if corners is not None:
                    n_faces += int(accessors[int(corners)].get("count", 0)) // 3
    _check_face_count(n_faces, name)  # (instanced nodes aside)
    nodes = doc.get("nodes") or []
    for i, node in enumerate(nodes):
        if "mesh" in node and not 0 <= int(node["mesh"]) < len(meshes):
            raise InputError(f"{bad}: node {i} refers to mesh {node['mesh']}, which does not exist (corrupt file)")
        if any(not 0 <= int(c) < len(nodes) for c in node.get("children") or []):
            raise InputError(f"{bad}: node {i} has a child that does not exist (corrupt file)")
    for scene in doc.get("scenes") or []:
        if any(not 0 <= int(n) < len(nodes) for n in scene.get("nodes") or []):
            raise InputError(f"{bad}: a scene refers to a node that does not exist (corrupt file)")
