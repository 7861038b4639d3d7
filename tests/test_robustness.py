"""Issue 7: every real mesh ends in a verdict or a clear error.

A corpus of broken inputs, generated here, each with its expected outcome.  Inputs that cannot be
used must end through the real command line (``python -m chair_imagination.cli classify FILE``)
with exit code 2 and ONE line on stderr naming the file and the problem; usable-but-broken inputs
must load and validate quickly (``load_mesh``), and one of them, carrying most defects at once,
goes through the full pipeline to a verdict.  A 500k-face mesh is simplified in bounded time and
memory.  The loading-level CLI runs are cheap (~2 s each, mostly imports) and run two at a time.
"""

from __future__ import annotations

import concurrent.futures
import gzip
import io
import json
import os
import re
import struct
import subprocess
import sys
import threading
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import pytest
import trimesh

from chair_imagination.io import InputError, load_mesh
from chair_imagination.preprocess import prepare
from chair_imagination.settings import Settings
from chair_imagination.synthetic import make_object

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import fuzzcases as fc  # noqa: E402  (the subdivision is shared with the fuzz test and benchmark)

CLI = [sys.executable, "-m", "chair_imagination.cli", "classify"]
CI = Settings.preset("ci")


# ---------------------------------------------------------------------- building blocks
def _box(extents=(0.4, 0.5, 0.9)) -> trimesh.Trimesh:
    return trimesh.creation.box(extents)


def _bytes(mesh: trimesh.Trimesh, file_type: str, **kw) -> bytes:
    data = mesh.export(file_type=file_type, **kw)
    return data.encode() if isinstance(data, str) else bytes(data)


def _ascii_stl(mesh) -> bytes:
    return trimesh.exchange.stl.export_stl_ascii(mesh).encode()


def _ascii_ply(mesh) -> bytes:
    return trimesh.exchange.ply.export_ply(mesh, encoding="ascii")


def _glb(doc: dict, binary: bytes = b"") -> bytes:
    """A GLB container around a glTF JSON document and an optional binary chunk."""
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js
    if binary:
        binary += b"\0" * (-len(binary) % 4)
        body += struct.pack("<II", len(binary), 0x004E4942) + binary
    return b"glTF" + struct.pack("<II", 2, 12 + len(body)) + body


def _glb_parts(data: bytes) -> tuple[dict, bytes]:
    n = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20:20 + n])
    rest = data[20 + n:]
    return doc, rest[8:8 + struct.unpack_from("<I", rest)[0]] if rest else b""


def _obj(vertices, faces, extra: str = "") -> bytes:
    """OBJ text; ``faces`` are 1-based index lists (any polygon size)."""
    lines = [extra] if extra else []
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += ["f " + " ".join(str(i) for i in f) for f in faces]
    return ("\n".join(lines) + "\n").encode()


TETRA_V = [(0, 0, 0), (0.5, 0, 0), (0, 0.5, 0), (0, 0, 0.5)]
TETRA_F = [(1, 3, 2), (1, 2, 4), (1, 4, 3), (2, 3, 4)]
CUBE_V = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0, 0, 1), (1, 0, 1), (1, 1, 1), (0, 1, 1)]
CUBE_QUADS = [(1, 4, 3, 2), (5, 6, 7, 8), (1, 2, 6, 5), (2, 3, 7, 6), (3, 4, 8, 7), (4, 1, 5, 8)]


def _prism_ngon(n=7, r=0.3, h=0.5):
    """An n-sided prism written with two n-gon caps and quad sides (1-based faces)."""
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    v = [(r * np.cos(t), r * np.sin(t), 0.0) for t in a] + [(r * np.cos(t), r * np.sin(t), h) for t in a]
    faces = [tuple(range(n, 0, -1)), tuple(range(n + 1, 2 * n + 1))]
    faces += [(i + 1, (i + 1) % n + 1, (i + 1) % n + n + 1, i + n + 1) for i in range(n)]
    return v, faces


def _ply_binary_mixed_polygons() -> bytes:
    """Binary PLY whose faces mix triangles and quads (valid PLY; trimesh cannot read it)."""
    head = ("ply\nformat binary_little_endian 1.0\nelement vertex 5\nproperty float x\nproperty float y\n"
            "property float z\nelement face 5\nproperty list uchar int vertex_indices\nend_header\n").encode()
    v = np.array([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0.5, 0.5, 1)], "<f4").tobytes()
    faces = [(0, 3, 2, 1), (0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)]
    f = b"".join(struct.pack("<B", len(x)) + struct.pack(f"<{len(x)}i", *x) for x in faces)
    return head + v + f


def _scene_glb() -> bytes:
    scene = trimesh.Scene()
    scene.add_geometry(_box((0.4, 0.4, 0.05)), node_name="seat",
                       transform=trimesh.transformations.translation_matrix([0, 0, 0.45]))
    for i, (x, y) in enumerate([(-0.18, -0.18), (0.18, -0.18), (-0.18, 0.18), (0.18, 0.18)]):
        scene.add_geometry(_box((0.04, 0.04, 0.45)), node_name=f"leg{i}",
                           transform=trimesh.transformations.translation_matrix([x, y, 0.225]))
    return _bytes(scene, "glb")


def _many_parts(n=300) -> trimesh.Trimesh:
    cubes = [trimesh.creation.box([0.02, 0.02, 0.02]).apply_translation([(i % 20) * 0.05, (i // 20) * 0.05, 0])
             for i in range(n)]
    return trimesh.util.concatenate(cubes)


def _chair(scale=1.0) -> trimesh.Trimesh:
    m, _ = make_object("four_legged", np.random.default_rng(0))
    m.apply_scale(scale)
    return m


def _with(data: bytes, old: bytes, new: bytes) -> bytes:
    assert old in data, old
    return data.replace(old, new, 1)


def _truncate(data: bytes, frac: float) -> bytes:
    return data[:int(len(data) * frac)]


def _zip(name: str, data: bytes) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr(name, data)
    return buf.getvalue()


RANDOM = np.random.default_rng(7).bytes(4096)
PLY_HEAD = ("ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
            "element face 2\nproperty list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n")


# ---------------------------------------------------------------------- the corpus
@dataclass(frozen=True)
class Case:
    id: str
    name: str                       # file name in the corpus folder
    make: Callable[[Path], None] | bytes | None   # bytes to write, or a function of the path
    outcome: str                    # "error": exit 2, one line; "ok": loads and validates
    pattern: str = ""               # regex the one-line message must match
    stage: str = "load"             # where the error comes from: "load" (load_mesh) or "prepare"
    check: Callable | None = None   # extra check on the loaded mesh for "ok" cases


def _mkdir(p: Path) -> None:
    p.mkdir()


def _fifo(p: Path) -> None:
    os.mkfifo(p)


def _sparse_2gib(p: Path) -> None:
    with p.open("wb") as fh:
        fh.truncate(2 * 2**30)


def _sparse_stl_6m_faces(p: Path) -> None:
    """A binary STL whose header and size agree on 6 million triangles (sparse: no disk used)."""
    n = 6_000_000
    with p.open("wb") as fh:
        fh.write(b"\0" * 80 + struct.pack("<I", n))
        fh.truncate(84 + 50 * n)


def _broken_link(p: Path) -> None:
    p.symlink_to(p.parent / "nowhere" / "x.obj")


def _gltf_missing_buffer(p: Path) -> None:
    doc, binary = _glb_parts(_bytes(_box(), "glb"))
    doc["buffers"][0]["uri"] = "box_data.bin"
    p.write_text(json.dumps(doc))


def _draco_glb() -> bytes:
    doc, binary = _glb_parts(_bytes(_box(), "glb"))
    doc["extensionsUsed"] = doc["extensionsRequired"] = ["KHR_draco_mesh_compression"]
    prim = doc["meshes"][0]["primitives"][0]
    prim["extensions"] = {"KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}}
    for acc in doc["accessors"]:
        acc.pop("bufferView", None)  # Draco: the accessors carry no data of their own
    return _glb(doc, binary)


def _glb_with(edit) -> bytes:
    doc, binary = _glb_parts(_bytes(_box(), "glb"))
    edit(doc)
    return _glb(doc, binary)


BOX_OBJ = _bytes(_box(), "obj")
BOX_OFF = _bytes(_box(), "off")
BOX_STL = _bytes(_box(), "stl")
BOX_PLY = _bytes(_box(), "ply")
BOX_GLB = _bytes(_box(), "glb")

CASES: list[Case] = [
    # -- the file itself
    Case("missing_file", "nope.obj", None, "error", r"file not found"),
    Case("directory", "folder.obj", _mkdir, "error", r"is a directory"),
    Case("empty_file", "empty.obj", b"", "error", r"file is empty"),
    Case("unsupported_extension", "model.xyz", b"1 2 3\n", "error", r"unsupported file type '\.xyz'"),
    Case("compressed_extension", "model.obj.gz", gzip.compress(BOX_OBJ), "error",
         r"unsupported file type '\.gz'.*extract the mesh first"),
    Case("fifo_not_regular", "pipe.obj", _fifo, "error", r"not a regular file"),
    Case("broken_symlink", "link.obj", _broken_link, "error", r"file not found \(a broken symbolic link"),
    Case("above_1GiB", "huge.stl", _sparse_2gib, "error", r"2\.0 GiB, above the 1 GiB limit"),
    Case("above_5M_faces", "dense.stl", _sparse_stl_6m_faces, "error",
         r"6,000,000 faces, above the limit of 5,000,000 .*simplify the mesh first"),
    # -- not a mesh, or another format
    *[Case(f"random_bytes_{ext}", f"noise.{ext}", RANDOM, "error", rf"cannot parse as {ext.upper()}")
      for ext in ("obj", "off", "stl", "ply", "glb", "gltf")],
    Case("gzip_renamed_obj", "gz.obj", gzip.compress(BOX_OBJ), "error", r"gzip-compressed file.*decompress"),
    Case("zip_renamed_obj", "zip.obj", _zip("box.obj", BOX_OBJ), "error", r"ZIP archive.*extract"),
    Case("html_renamed_obj", "download.obj", b"<!DOCTYPE html><html><body>404</body></html>", "error",
         r"HTML page"),
    Case("png_renamed_stl", "image.stl", b"\x89PNG\r\n\x1a\n" + RANDOM[:200], "error", r"PNG image"),
    Case("ply_renamed_obj", "really_ply.obj", BOX_PLY, "error", r"content is a PLY file; rename it to really_ply\.ply"),
    Case("glb_renamed_stl", "really_glb.stl", BOX_GLB, "error", r"content is a GLB file; rename"),
    Case("binary_in_obj", "nul.obj", b"v 0 0 0\x00\x01\x02\nf 1 2 3\n", "error", r"binary data, but OBJ is a text"),
    # -- geometry that is not a solid
    Case("nan_coordinates", "nan.obj", _obj([(0, 0, 0), (float("nan"), 0, 0), (0, 1, 0), (0, 0, 1)], TETRA_F),
         "error", r"1 vertices have NaN or infinite"),
    Case("inf_coordinates_off", "inf.off", b"OFF\n4 4 0\n0 0 0\ninf 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n"
         b"3 1 2 3\n", "error", r"NaN or infinite"),
    Case("overflowing_coordinates", "big.obj", _obj([(0, 0, 0), (1e200, 0, 0), (0, 1e200, 0), (0, 0, 1e200)], TETRA_F),
         "error", r"coordinates too large"),
    Case("vertices_without_faces_obj", "points.obj", _obj(TETRA_V, []), "error", r"no faces"),
    Case("vertices_without_faces_ply", "points.ply", _bytes(trimesh.PointCloud(TETRA_V), "ply"), "error", r"no faces"),
    Case("lines_only_obj", "lines.obj", _obj(TETRA_V, []) + b"l 1 2\nl 2 3\n", "error", r"no faces"),
    Case("one_triangle", "tri.obj", _obj(TETRA_V[:3], [(1, 2, 3)]), "error", r"flat"),
    Case("flat_sheet", "sheet.stl", _bytes(trimesh.Trimesh([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (0.5, 0.5, 0)],
                                                           [(0, 1, 4), (1, 2, 4), (2, 3, 4), (3, 0, 4)]), "stl"),
         "error", r"flat \(all faces lie in one plane\)"),
    Case("all_faces_degenerate", "degenerate.obj", _obj([(0, 0, 0), (1, 0, 0), (2, 0, 0), (0, 1, 0)],
                                                        [(1, 2, 3), (1, 1, 4)]), "error", r"every face is degenerate"),
    Case("2d_vertices", "flatland.obj", b"v 0 0\nv 1 0\nv 0 1\nf 1 2 3\n", "error", r"vertices must have 3 coordinates"),
    # -- units
    Case("millimetres", "chair_mm.stl", _bytes(_chair(1000.0), "stl"), "error",
         r"implausibly large .*--units mm", stage="prepare"),
    Case("1000x_too_small", "chair_tiny.ply", _bytes(_chair(0.001), "ply"), "error",
         r"implausibly small .*(--units|--scale)", stage="prepare"),
    # -- truncated files
    Case("truncated_obj", "cut.obj", _truncate(BOX_OBJ, 0.3), "error", r"no faces"),
    Case("truncated_off", "cut.off", _truncate(BOX_OFF, 0.7), "error", r"declares 8 vertices and 12 faces.*truncated"),
    Case("truncated_stl_binary", "cut.stl", _truncate(BOX_STL, 0.9), "error", r"declares 12 triangles.*truncated"),
    Case("truncated_stl_ascii", "cut_ascii.stl", _truncate(_ascii_stl(_box()), 0.8), "error", r"no closing 'endsolid'"),
    Case("truncated_ply_binary", "cut.ply", _truncate(BOX_PLY, 0.8), "error", r"binary data end inside face"),
    Case("truncated_ply_ascii", "cut_ascii.ply", _truncate(_ascii_ply(_box()), 0.85), "error",
         r"declares 8 vertices, 12 faces .*truncated"),
    Case("truncated_ply_header", "cut_header.ply", _truncate(BOX_PLY, 0.1), "error", r"no end_header"),
    Case("truncated_glb", "cut.glb", _truncate(BOX_GLB, 0.9), "error", r"binary chunk declares .*truncated"),
    Case("truncated_glb_json", "cut_json.glb", _truncate(BOX_GLB, 0.3), "error", r"JSON chunk declares .*truncated"),
    # -- headers that lie
    Case("ply_binary_count_lies", "lie.ply", _with(BOX_PLY, b"element face 12", b"element face 1200"), "error",
         r"header's counts are wrong"),
    Case("ply_ascii_count_lies", "lie_ascii.ply", _with(_ascii_ply(_box()), b"element vertex 8", b"element vertex 800"),
         "error", r"declares 800 vertices, 12 faces"),
    Case("ply_ascii_fewer_than_data", "lie_fewer.ply", _with(_ascii_ply(_box()), b"element face 12", b"element face 3"),
         "error", r"more data lines than its header declares"),
    Case("stl_count_lies", "lie.stl", BOX_STL[:80] + struct.pack("<I", 1200) + BOX_STL[84:], "error",
         r"declares 1200 triangles"),
    Case("off_count_lies", "lie.off", _with(BOX_OFF, b"8 12", b"80 120"), "error", r"declares 80 vertices and 120 faces"),
    Case("off_bad_header", "bad.off", b"OFX\n" + BOX_OFF.split(b"\n", 1)[1], "error", r"bad header 'OFX'"),
    Case("off_bad_counts", "badcounts.off", b"OFF\na b c\n0 0 0\n", "error", r"counts line"),
    Case("ply_unknown_property_type", "quux.ply", _with(BOX_PLY, b"property float x", b"property quux x"), "error",
         r"unknown property type"),
    Case("ply_no_xyz", "noxyz.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nend_header\n1 2\n", "error",
         r"no vertex element with x, y, z"),
    Case("ply_tristrips", "strips.ply", b"ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
         b"property float z\nelement tristrips 1\nproperty list int int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n"
         b"0 0 1\n6 0 1 2 3 0 1\n", "error", r"no faces.*triangle strips are not supported"),
    Case("stl_facet_with_4_vertices", "quadfacet.stl", b"solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\n"
         b"vertex 0 1 0\nvertex 0 0 1\nendloop\nendfacet\nendsolid x\n", "error", r"each facet needs exactly 3"),
    Case("stl_binary_zero_triangles", "zero.stl", b"\0" * 84, "error", r"0 triangles"),
    # -- indices
    Case("obj_index_out_of_range", "oob.obj", _obj(TETRA_V, TETRA_F[:3] + [(2, 3, 9)]), "error",
         r"face refers to a vertex that does not exist \(the file has 4 vertices\)"),
    Case("obj_negative_index_out_of_range", "negoob.obj", _obj(TETRA_V, TETRA_F[:3] + [(-1, -2, -30)]), "error",
         r"does not exist"),
    Case("obj_index_zero", "zero.obj", _obj(TETRA_V, [(0, 1, 2)] + TETRA_F), "error", r"face index 0.*start at 1"),
    Case("off_index_out_of_range", "oob.off", b"OFF\n4 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 1 9\n", "error",
         r"refers to vertex 9, but the file has 4 vertices"),
    Case("ply_index_out_of_range", "oob.ply", (PLY_HEAD + "3 0 1 2\n3 0 1 99\n").encode(), "error",
         r"face indices out of range"),
    Case("obj_decimal_commas", "euro.obj", BOX_OBJ.replace(b".", b","), "error", r"decimal commas"),
    Case("obj_non_numeric", "letters.obj", b"v 0 0 abc\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "error", r"not a number"),
    # -- glTF
    Case("georeferenced_float32", "utm.ply", _bytes(_box().apply_translation([5e5, 4e6, 300.0]), "ply"), "error",
         r"from the origin.*32-bit floats.*re-export"),
    Case("glb_no_meshes", "empty_scene.glb", _glb({"asset": {"version": "2.0"}, "nodes": [{"name": "empty"}],
                                                   "scenes": [{"nodes": [0]}], "scene": 0}), "error",
         r"holds no meshes"),
    Case("glb_points_only", "points.glb", _bytes(trimesh.Scene(trimesh.PointCloud(TETRA_V)), "glb"), "error",
         r"no triangle faces"),
    Case("glb_version_1", "v1.glb", b"glTF" + struct.pack("<IIII", 1, 40, 20, 0) + b"{}" + b" " * 18, "error",
         r"version 1 is not supported"),
    Case("glb_bad_json", "badjson.glb", b"glTF" + struct.pack("<IIII", 2, 40, 20, 0x4E4F534A) + b"{not json at all!!!}",
         "error", r"JSON is not valid"),
    Case("glb_accessor_out_of_range", "accessor.glb", _glb_with(lambda d: d["accessors"][1].update(count=3000)), "error",
         r"accessor 1 .* reads past the end"),
    Case("glb_node_refers_to_missing_mesh", "badnode.glb",
         _glb_with(lambda d: d.update(nodes=[{"mesh": 5}], scenes=[{"nodes": [0]}])), "error",
         r"node 0 refers to mesh 5"),
    Case("glb_draco_compressed", "draco.glb", _draco_glb(), "error", r"Draco mesh compression"),
    Case("gltf_missing_buffer_file", "external.gltf", _gltf_missing_buffer, "error",
         r"buffer file 'box_data\.bin', which is missing"),
    Case("gltf_not_json", "text.gltf", b"this is not json\n", "error", r"not a glTF JSON file"),
    # -- usable despite defects (must load and validate, quickly)
    Case("degenerate_faces_mixed_in", "some_degenerate.obj",
         _obj(TETRA_V + [(2, 0, 0)], TETRA_F + [(1, 1, 2), (2, 5, 2), (1, 2, 5)]), "ok",
         check=lambda m: len(m.faces) == 7),
    Case("inverted_normals", "inside_out.stl", _bytes(trimesh.Trimesh(_box().vertices, _box().faces[:, ::-1]), "stl"),
         "ok", check=lambda m: m.volume < 0),
    Case("duplicated_faces", "twice.ply", _bytes(trimesh.Trimesh(_box().vertices, np.vstack([_box().faces] * 2),
                                                                 process=False), "ply"), "ok",
         check=lambda m: len(m.faces) == 24),
    Case("obj_mtllib_missing", "materials.obj", b"mtllib missing.mtl\nusemtl wood\n" + BOX_OBJ, "ok",
         check=lambda m: len(m.faces) == 12),
    Case("many_disconnected_parts", "parts.obj", _bytes(_many_parts(), "obj"), "ok",
         check=lambda m: len(m.split(only_watertight=False)) == 300),
    Case("glb_multi_node_scene", "scene.glb", _scene_glb(), "ok",
         check=lambda m: len(m.faces) == 60 and np.allclose(m.extents, [0.4, 0.4, 0.475], atol=1e-6)),
    Case("obj_quads_and_ngons", "ngons.obj", _obj(*_prism_ngon()), "ok",
         check=lambda m: len(m.faces) == 2 * 5 + 2 * 7 and m.is_watertight),
    Case("off_quads", "quads.off", b"OFF\n8 6 0\n" + "".join(f"{x} {y} {z}\n" for x, y, z in CUBE_V).encode()
         + "".join("4 " + " ".join(str(i - 1) for i in q) + "\n" for q in CUBE_QUADS).encode(), "ok",
         check=lambda m: len(m.faces) == 12 and m.is_watertight),
    Case("ply_binary_mixed_polygons", "mixed.ply", _ply_binary_mixed_polygons(), "ok",
         check=lambda m: len(m.faces) == 6 and m.is_watertight),
    Case("obj_crlf_bom_utf16", "windows.obj", BOX_OBJ.decode().replace("\n", "\r\n").encode("utf-16"), "ok",
         check=lambda m: len(m.faces) == 12),
    Case("obj_old_mac_line_ends", "mac.obj", BOX_OBJ.replace(b"\n", b"\r"), "ok", check=lambda m: len(m.faces) == 12),
    Case("unused_nan_vertex", "junk_vertex.obj", _obj(TETRA_V + [(float("nan"), 0, 0)], TETRA_F), "ok",
         check=lambda m: len(m.vertices) == 4),
    Case("off_without_keyword", "nokeyword.off", BOX_OFF.split(b"\n", 1)[1], "ok", check=lambda m: len(m.faces) == 12),
    Case("stl_binary_header_says_solid", "solid_binary.stl", b"solid " + BOX_STL[6:], "ok",
         check=lambda m: len(m.faces) == 12),
    Case("uppercase_extension", "BOX.OBJ", BOX_OBJ, "ok", check=lambda m: len(m.faces) == 12),
    Case("obj_tabs_and_indented_lines", "tabs.obj", b"\n".join(b"  " + ln.replace(b" ", b"\t")
                                                               for ln in BOX_OBJ.splitlines()), "ok",
         check=lambda m: len(m.faces) == 12),
    Case("ply_blank_header_line", "blank.ply", _with(_ascii_ply(_box()), b"format ascii 1.0\n", b"format ascii 1.0\n\n"),
         "ok", check=lambda m: len(m.faces) == 12),
    Case("gltf_embedded_buffer", "embedded.gltf", trimesh.exchange.gltf.export_gltf(_box(), embed_buffers=True)["model.gltf"],
         "ok", check=lambda m: len(m.faces) == 12),
    Case("georeferenced_offset_text", "utm.obj", _bytes(_box().apply_translation([5e5, 4e6, 300.0]), "obj", digits=10),
         "ok", check=lambda m: np.allclose(m.extents, [0.4, 0.5, 0.9], atol=1e-3)),
]

ERRORS = [c for c in CASES if c.outcome == "error"]
USABLE = [c for c in CASES if c.outcome == "ok"]


def _materialise(case: Case, folder: Path) -> Path:
    path = folder / case.name
    if isinstance(case.make, bytes):
        path.write_bytes(case.make)
    elif case.make is not None:
        case.make(path)
    return path


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("corpus")
    paths = {}
    for case in CASES:
        sub = folder / case.id  # one folder per case: names stay readable, nothing collides
        sub.mkdir()
        paths[case.id] = _materialise(case, sub)
    return paths


def _classify(path: Path, *args: str, timeout: float = 120) -> tuple[int, str, str, float]:
    t0 = time.perf_counter()
    run = subprocess.run(CLI + [str(path), *args], capture_output=True, text=True, timeout=timeout)
    return run.returncode, run.stdout, run.stderr, time.perf_counter() - t0


@pytest.fixture(scope="module")
def cli_results(corpus) -> dict[str, tuple]:
    """The real command line on every error case, two at a time (each run is mostly imports)."""
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        futures = {c.id: pool.submit(_classify, corpus[c.id], "--preset", "ci") for c in ERRORS}
        return {k: f.result() for k, f in futures.items()}


def test_corpus_is_large_enough():
    assert len(ERRORS) >= 15 and len(USABLE) >= 8 and len({c.id for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", ERRORS, ids=[c.id for c in ERRORS])
def test_unusable_input_ends_in_one_clear_line_and_exit_2(case, corpus, cli_results):
    path = corpus[case.id]
    code, out, err, seconds = cli_results[case.id]
    lines = err.strip().splitlines()
    assert code == 2, f"exit {code}: {err}"
    assert out == "", out
    assert "Traceback" not in err
    assert len(lines) == 1, err
    assert str(path) in lines[0], lines[0]
    assert re.search(case.pattern, lines[0]), lines[0]
    assert seconds < 60


@pytest.mark.parametrize("case", ERRORS, ids=[c.id for c in ERRORS])
def test_unusable_input_raises_input_error_in_process(case, corpus):
    """The same outcome from the library: InputError at the stage that owns the check."""
    path = corpus[case.id]
    t0 = time.perf_counter()
    if case.stage == "load":
        with pytest.raises(InputError) as err:
            load_mesh(path)
    else:
        mesh = load_mesh(path)
        with pytest.raises(InputError) as err:
            prepare(mesh, CI.preprocess, name=str(path))
    msg = str(err.value)
    assert "\n" not in msg and str(path) in msg and re.search(case.pattern, msg), msg
    assert time.perf_counter() - t0 < 10


@pytest.mark.parametrize("case", USABLE, ids=[c.id for c in USABLE])
def test_usable_input_loads_and_validates_quickly(case, corpus):
    t0 = time.perf_counter()
    mesh = load_mesh(corpus[case.id])
    assert time.perf_counter() - t0 < 5
    assert mesh.vertices.shape[1] == 3 and len(mesh.faces) > 0 and np.isfinite(mesh.vertices).all()
    assert case.check is None or case.check(mesh), case.id


def test_units_advice_is_right(corpus):
    """The millimetre file, read with --units mm, is a plausible chair."""
    mesh = load_mesh(corpus["millimetres"], units="mm")
    assert 0.5 < mesh.extents.max() < 2.0


def test_unreadable_file(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("running as root: root reads a file without read permission, so this cannot be tested")
    path = tmp_path / "secret.obj"
    path.write_bytes(BOX_OBJ)
    path.chmod(0)
    code, out, err, _ = _classify(path)
    assert code == 2 and len(err.strip().splitlines()) == 1 and "permission denied" in err


# ---------------------------------------------------------------------- full pipeline runs
def _broken_but_usable_obj() -> bytes:
    """A toy-size (7 cm) table carrying most usable defects at once.

    Quads and an n-gon, degenerate faces mixed with good ones, duplicated faces, one part with
    inverted normals, a missing material library, an unused NaN vertex, 60 loose bolts (more
    disconnected parts than are kept as exact hulls), CRLF line ends.  Small enough that no stable
    pose reaches the sitting-height window, so the run is cheap.
    """
    s = 0.07 / 1.0
    verts: list[tuple] = []
    faces: list[tuple] = []

    def add_box(lo, hi, flip=False):
        base = len(verts)
        (x0, y0, z0), (x1, y1, z1) = lo, hi
        for x, y, z in CUBE_V:
            verts.append(((x0, x1)[x] * s, (y0, y1)[y] * s, (z0, z1)[z] * s))
        for q in CUBE_QUADS:
            q = q[::-1] if flip else q
            faces.append(tuple(base + i for i in q))

    add_box((-0.5, -0.3, 0.55), (0.5, 0.3, 0.6))                     # table top (quads)
    for i, (x, y) in enumerate([(-0.45, -0.25), (0.4, -0.25), (-0.45, 0.2), (0.4, 0.2)]):
        add_box((x, y, 0.0), (x + 0.05, y + 0.05, 0.55), flip=(i == 0))  # legs, one inside out
    pv, pf = _prism_ngon(n=7, r=0.08 * s, h=0.1 * s)                  # a vase with n-gon caps
    base = len(verts)
    verts += [(x, y, z + 0.6 * s) for x, y, z in pv]
    faces += [tuple(base + i for i in f) for f in pf]
    for k in range(60):                                                # loose bolts
        cx, cy = -0.45 + 0.015 * k, 0.28
        add_box((cx, cy, 0.6), (cx + 0.008, cy + 0.008, 0.61))
    faces += faces[:6]                                                 # duplicated faces
    faces += [(1, 1, 2), (3, 4, 3)]                                    # degenerate faces
    verts.append((float("nan"), 0.0, 0.0))                             # unused junk vertex
    text = "mtllib no_such_file.mtl\nusemtl oak\n"
    text += "".join(f"v {x:.7f} {y:.7f} {z:.7f}\n" for x, y, z in verts)
    text += "".join("f " + " ".join(str(i) for i in f) + "\n" for f in faces)
    return text.replace("\n", "\r\n").encode()


def test_broken_but_usable_file_gets_a_verdict(tmp_path):
    path = tmp_path / "broken_but_usable.obj"
    path.write_bytes(_broken_but_usable_obj())
    mesh = load_mesh(path)
    assert len(mesh.split(only_watertight=False)) >= 66
    code, out, err, seconds = _classify(path, "--json", "--preset", "ci", timeout=300)
    assert code == 0, err
    verdict = json.loads(out)
    assert verdict["file"] == str(path) and verdict["is_chair"] in (True, False)
    assert verdict["stable_poses"] and verdict["object"]["n_parts"] >= 60
    assert "Traceback" not in err


def _dense_bowl(min_faces=500_000) -> trimesh.Trimesh:
    """A toy-size (7 cm) bowl subdivided to >= ``min_faces`` faces, with scan-like noise."""
    m, _ = make_object("bowl", np.random.default_rng(0))
    m.apply_scale(0.07 / m.extents.max())
    v, f = fc.subdivide_to(m.vertices, m.faces, min_faces)
    v = v + np.random.default_rng(1).normal(scale=1e-5, size=v.shape)
    return trimesh.Trimesh(v, f, process=False)


#: Bounds for the 500k-face run, about 3x what it measures on a 2-core machine (about 12 s and
#: 0.5 GiB; docs/input-limits.md has the measurements).
DENSE_MAX_S = 60.0
DENSE_MAX_RSS_MB = 1536


def test_dense_mesh_is_simplified_in_bounded_time_and_memory(tmp_path):
    path = tmp_path / "dense_bowl.stl"
    _dense_bowl().export(path)
    out_file, err_file = tmp_path / "out.json", tmp_path / "err.txt"
    t0 = time.perf_counter()
    with out_file.open("w") as out, err_file.open("w") as err:
        proc = subprocess.Popen(CLI + [str(path), "--json", "--preset", "ci"], stdout=out, stderr=err)
        watchdog = threading.Timer(5 * DENSE_MAX_S, proc.kill)  # never a hang, even if the bound fails
        watchdog.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)  # usage covers the run and its waited-for children
        finally:
            watchdog.cancel()
    proc.returncode = os.waitstatus_to_exitcode(status)
    seconds = time.perf_counter() - t0
    peak_mb = usage.ru_maxrss / 1024  # Linux: kilobytes
    print(f"\n500k-face mesh: {seconds:.1f} s, peak RSS {peak_mb:.0f} MB")
    assert proc.returncode == 0, err_file.read_text()
    verdict = json.loads(out_file.read_text())
    info = verdict["object"]
    assert info["simplified"] and info["n_faces_input"] >= 500_000 and info["n_faces_used"] <= 25_000
    assert seconds < DENSE_MAX_S, f"{seconds:.1f} s"
    assert peak_mb < DENSE_MAX_RSS_MB, f"{peak_mb:.0f} MB"
