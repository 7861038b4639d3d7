"""Mesh input: formats, units, and clear one-line errors for bad files."""

import re

import numpy as np
import pytest
import trimesh

from chair_imagination.io import InputError, load_mesh


@pytest.fixture
def box():
    return trimesh.creation.box([0.4, 0.5, 0.9])


@pytest.mark.parametrize("ext", ["obj", "off", "stl", "ply", "glb"])
def test_formats_load_with_raw_coordinates(tmp_path, box, ext):
    moved = box.copy()
    moved.apply_translation([1.0, 2.0, 3.0])
    path = tmp_path / f"box.{ext}"
    moved.export(path)
    m = load_mesh(path)
    np.testing.assert_allclose(m.bounds, moved.bounds, atol=1e-5)  # no axis conversion (glb!)


def test_units_and_scale(tmp_path, box):
    path = tmp_path / "box_mm.stl"
    big = box.copy()
    big.apply_scale(1000.0)
    big.export(path)
    m = load_mesh(path, units="mm")
    np.testing.assert_allclose(np.sort(m.extents), [0.4, 0.5, 0.9], atol=1e-6)
    m = load_mesh(path, units="mm", scale=2.0)
    np.testing.assert_allclose(np.sort(m.extents), [0.8, 1.0, 1.8], atol=1e-6)


def test_glb_scene_with_several_nodes_is_merged(tmp_path):
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.creation.box([0.1, 0.1, 0.1]), node_name="a",
                       transform=trimesh.transformations.translation_matrix([1, 0, 0]))
    scene.add_geometry(trimesh.creation.box([0.1, 0.1, 0.1]), node_name="b",
                       transform=trimesh.transformations.translation_matrix([-1, 0, 0]))
    path = tmp_path / "scene.glb"
    scene.export(path)
    m = load_mesh(path)
    assert len(m.faces) == 24
    np.testing.assert_allclose(m.bounds[:, 0], [-1.05, 1.05], atol=1e-6)


def _write(tmp_path, name, content):
    p = tmp_path / name
    p.write_bytes(content if isinstance(content, bytes) else content.encode())
    return p


@pytest.mark.parametrize("name, content, words", [
    ("empty.obj", "", "file is empty"),
    ("noise.stl", bytes(range(256)) * 3, "cannot parse|no geometry"),
    ("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n", "no faces"),
    ("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 3 4\n", "NaN or infinite"),
    ("flat.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n", "flat"),
    ("model.xyz", "1 2 3\n", "unsupported file type"),
], ids=lambda v: v if isinstance(v, str) and len(v) < 20 else "")
def test_bad_files(tmp_path, name, content, words):
    path = _write(tmp_path, name, content)
    with pytest.raises(InputError) as err:
        load_mesh(path)
    msg = str(err.value)
    assert str(path) in msg and re.search(words, msg) and "\n" not in msg


def test_missing_and_directory(tmp_path):
    with pytest.raises(InputError, match="file not found"):
        load_mesh(tmp_path / "nope.obj")
    with pytest.raises(InputError, match="is a directory"):
        load_mesh(tmp_path)


@pytest.mark.parametrize("ext", ["ply", "stl", "glb"])
def test_one_wild_vertex_is_not_called_flat(tmp_path, ext):
    """Regression (fuzzing, 2026-12-17): a byte flip that set a float32 exponent (1.5e38) made
    a dev mesh 'flat (all faces lie in one plane)'; the message must point at the coordinates."""
    sphere = trimesh.creation.icosphere(3, radius=0.4)
    v = np.array(sphere.vertices)
    v[17, 1] = 1.5e38
    path = tmp_path / f"wild.{ext}"
    trimesh.Trimesh(v, sphere.faces, process=False).export(path)
    with pytest.raises(InputError, match=r"a few vertices lie far from the rest.*corrupt coordinates") as err:
        load_mesh(path)
    assert "flat" not in str(err.value)


def test_a_flat_sheet_is_still_flat(tmp_path):
    grid = trimesh.creation.box([1.0, 1.0, 0.0])
    path = tmp_path / "sheet.stl"
    grid.export(path)
    with pytest.raises(InputError, match=r"flat \(all faces lie in one plane\)"):
        load_mesh(path)
