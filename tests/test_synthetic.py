"""Tests for the procedural furniture generator (chair_imagination.synthetic)."""

from __future__ import annotations

import csv
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from chair_imagination import synthetic
from chair_imagination.synthetic import (
    CHAIR_STYLES,
    CSV_COLUMNS,
    NON_CHAIR_CLASSES,
    generate_dataset,
    make_object,
)

ALL_KINDS = CHAIR_STYLES + NON_CHAIR_CLASSES
HARD_NEGATIVES = ("chair_no_seat", "chair_two_legs", "chair_too_high", "chair_too_small")

# Plausible overall heights (bounding box along +z), metres.
HEIGHT_RANGE_M = {
    "four_legged": (0.68, 1.15),
    "armchair": (0.68, 1.15),
    "office_chair": (0.70, 1.15),
    "cantilever": (0.70, 1.15),
    "sofa": (0.70, 1.05),
    "bench_with_back": (0.70, 1.10),
    "bar_chair": (0.95, 1.40),
    "table": (0.70, 0.78),
    "desk": (0.70, 0.78),
    "coffee_table": (0.35, 0.50),
    "bed": (0.80, 1.10),
    "bathtub": (0.45, 0.80),
    "cup": (0.08, 0.12),
    "bowl": (0.04, 0.12),
    "bottle": (0.18, 0.40),
    "bookcase": (1.20, 2.00),
    "cabinet": (0.80, 2.00),
    "tv_stand": (0.40, 0.65),
    "floor_lamp": (1.40, 2.00),
    "monitor": (0.35, 0.60),
    "box": (0.12, 1.00),
    "stool": (0.45, 0.78),
    "backless_bench": (0.40, 0.50),
    "chair_no_seat": (0.68, 1.15),
    "chair_two_legs": (0.68, 1.15),
    "chair_too_high": (1.70, 2.45),
    "chair_too_small": (0.05, 0.20),
}

SEAT_RANGE_M = {
    "four_legged": (0.38, 0.55),
    "armchair": (0.38, 0.55),
    "office_chair": (0.38, 0.55),
    "cantilever": (0.38, 0.55),
    "sofa": (0.40, 0.45),
    "bench_with_back": (0.38, 0.55),
    "bar_chair": (0.65, 0.80),
    "chair_too_high": (1.40, 1.80),
    "chair_too_small": (0.04, 0.08),
}


def _read_csv(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as handle:
        return list(csv.DictReader(handle))


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> tuple[Path, list[dict]]:
    out_dir = tmp_path_factory.mktemp("synth")
    rows = generate_dataset(out_dir, n=40, seed=3)
    return out_dir, rows


def test_kind_lists():
    assert len(CHAIR_STYLES) >= 7
    assert len(NON_CHAIR_CLASSES) >= 16
    assert not set(CHAIR_STYLES) & set(NON_CHAIR_CLASSES)
    assert len(set(ALL_KINDS)) == len(ALL_KINDS)


@pytest.mark.parametrize("kind", ALL_KINDS)
def test_every_kind_builds_a_valid_plausible_mesh(kind):
    for seed in range(4):
        mesh, info = make_object(kind, np.random.default_rng(seed))
        assert isinstance(mesh, trimesh.Trimesh)
        assert np.all(np.isfinite(mesh.vertices))
        assert len(mesh.faces) >= 12
        assert np.all(mesh.extents > 0.0)
        assert np.all(mesh.area_faces > 0.0), "degenerate triangles"
        assert mesh.faces.max() < len(mesh.vertices)

        # Canonical frame: on the floor, centred in x-y.
        lo, hi = mesh.bounds
        assert lo[2] == pytest.approx(0.0, abs=1e-9)
        assert (lo[:2] + hi[:2]) == pytest.approx([0.0, 0.0], abs=1e-9)

        assert info["style"] == kind
        assert info["toy"] is False
        assert info["n_faces"] == len(mesh.faces)
        assert info["height_m"] == pytest.approx(mesh.extents[2])
        h_lo, h_hi = HEIGHT_RANGE_M[kind]
        assert h_lo <= info["height_m"] <= h_hi, (kind, seed, info["height_m"])

        if kind in CHAIR_STYLES:
            assert info["label"] == "chair"
            assert info["seat_kind"] == "back"
        else:
            assert info["label"] == "non_chair"
            if kind in HARD_NEGATIVES:
                assert info["category"] == "chair_like"
                assert info["seat_kind"] == "none"
            elif kind in ("stool", "backless_bench"):
                assert info["seat_kind"] == "backless"
            else:
                assert info["seat_kind"] == "none"

        if kind in SEAT_RANGE_M:
            s_lo, s_hi = SEAT_RANGE_M[kind]
            assert s_lo <= info["seat_height_m"] <= s_hi, (kind, seed, info["seat_height_m"])
            # The backrest rises 0.3-0.6 m above the seat (only approximately
            # for scaled doll chairs, so skip those).
            if kind not in ("chair_too_small",):
                assert 0.28 <= info["height_m"] - info["seat_height_m"] <= 0.62


def test_seat_widths_are_realistic():
    for seed in range(5):
        for kind in ("sofa", "bench_with_back"):
            mesh, _ = make_object(kind, np.random.default_rng(seed))
            assert 1.2 <= mesh.extents[0] <= 2.3, (kind, mesh.extents)
        for kind in ("four_legged", "cantilever", "bar_chair"):
            mesh, _ = make_object(kind, np.random.default_rng(seed))
            assert 0.38 <= mesh.extents[0] <= 0.75, (kind, mesh.extents)
            assert 0.38 <= mesh.extents[1] <= 0.95, (kind, mesh.extents)


def test_office_chair_base_reaches_beyond_seat():
    mesh, _ = make_object("office_chair", np.random.default_rng(0))
    # Castors at the end of a ~0.3 m star base touch the floor.
    low = mesh.vertices[mesh.vertices[:, 2] < 0.01]
    assert np.linalg.norm(low[:, :2], axis=1).max() > 0.25


def test_make_object_is_deterministic_and_rng_driven():
    m1, i1 = make_object("armchair", np.random.default_rng(11))
    m2, i2 = make_object("armchair", np.random.default_rng(11))
    assert np.array_equal(m1.vertices, m2.vertices)
    assert np.array_equal(m1.faces, m2.faces)
    assert i1 == i2
    m3, _ = make_object("armchair", np.random.default_rng(12))
    assert m3.vertices.shape != m1.vertices.shape or not np.allclose(m3.vertices, m1.vertices)


def test_unknown_kind_raises():
    with pytest.raises(ValueError):
        make_object("throne", np.random.default_rng(0))


def test_dataset_is_deterministic(tmp_path):
    generate_dataset(tmp_path / "a", n=12, seed=5)
    generate_dataset(tmp_path / "b", n=12, seed=5)
    generate_dataset(tmp_path / "c", n=12, seed=6)
    csv_a = (tmp_path / "a" / "labels.csv").read_bytes()
    assert csv_a == (tmp_path / "b" / "labels.csv").read_bytes()
    assert csv_a != (tmp_path / "c" / "labels.csv").read_bytes()
    files = sorted((tmp_path / "a" / "meshes").iterdir())
    assert len(files) == 12
    for path in files:
        twin = tmp_path / "b" / "meshes" / path.name
        assert path.read_bytes() == twin.read_bytes(), path.name


def test_csv_layout_and_returned_rows(dataset):
    out_dir, rows = dataset
    with open(out_dir / "labels.csv", newline="", encoding="utf-8") as handle:
        header = next(csv.reader(handle))
    assert tuple(header) == CSV_COLUMNS
    csv_rows = _read_csv(out_dir / "labels.csv")
    assert len(csv_rows) == len(rows) == 40
    nine_decimals = re.compile(r"^-?\d+\.\d{9}$")
    for index, (row, written) in enumerate(zip(rows, csv_rows)):
        assert set(row) == set(CSV_COLUMNS)
        assert written["toy"] == "false"
        assert (out_dir / written["file"]).is_file()
        assert re.fullmatch(rf"meshes/s_{index:04d}_{written['style']}\.\w+", written["file"])
        assert int(written["seed"]) == 3 * 100003 + index
        for key in ("up_x", "up_y", "up_z", "height_m"):
            assert nine_decimals.match(written[key]), (key, written[key])
            assert float(written[key]) == row[key]
        for key in ("file", "label", "seat_kind", "category", "style"):
            assert written[key] == row[key]
        assert int(written["n_faces"]) == row["n_faces"]
        u = np.array([row["up_x"], row["up_y"], row["up_z"]])
        assert np.linalg.norm(u) == pytest.approx(1.0, abs=1e-8)


def test_up_vector_convention_on_written_files(dataset):
    out_dir, rows = dataset
    for row in rows:
        mesh = trimesh.load(out_dir / row["file"], force="mesh")
        assert len(mesh.faces) == row["n_faces"]
        u = np.array([row["up_x"], row["up_y"], row["up_z"]])
        height_along_up = mesh.vertices @ u
        # Floor at zero height, top at height_m.
        assert height_along_up.min() == pytest.approx(0.0, abs=1e-3), row["file"]
        assert height_along_up.max() - height_along_up.min() == pytest.approx(row["height_m"], abs=1e-3)

        # Any rotation taking u to +z stands the object upright again.
        R_up_from_file, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [u])
        upright = R_up_from_file.apply(mesh.vertices)
        assert upright[:, 2].min() == pytest.approx(0.0, abs=1e-3)
        assert np.ptp(upright[:, 2]) == pytest.approx(row["height_m"], abs=1e-3)


def test_files_equal_rotated_canonical_meshes(dataset):
    """v_file = R @ v_canonical, read back exactly (up to float32) in every format."""
    out_dir, rows = dataset
    seen_ext = set()
    for row in rows[:10]:
        shape_ss, pose_ss = np.random.SeedSequence(row["seed"]).spawn(2)
        canonical, _ = make_object(row["style"], np.random.default_rng(shape_ss))
        R_file_from_canonical = Rotation.random(random_state=np.random.default_rng(pose_ss)).as_matrix()
        assert R_file_from_canonical[:, 2] == pytest.approx([row["up_x"], row["up_y"], row["up_z"]], abs=1e-8)
        expected = canonical.vertices @ R_file_from_canonical.T

        loaded = trimesh.load(out_dir / row["file"], force="mesh")
        # Loaders may merge duplicate vertices, so compare as point sets.
        d_loaded, _ = cKDTree(expected).query(loaded.vertices)
        d_expected, _ = cKDTree(loaded.vertices).query(expected)
        assert d_loaded.max() < 1e-5, row["file"]
        assert d_expected.max() < 1e-5, row["file"]
        seen_ext.add(Path(row["file"]).suffix)
    assert seen_ext == {".obj", ".ply", ".stl", ".glb", ".off"}


def test_glb_round_trip_has_no_axis_conversion(tmp_path):
    # An asymmetric, off-origin mesh would reveal a Y-up swap or a node
    # transform applied by trimesh's glTF exporter/loader.
    mesh = trimesh.creation.box(extents=[0.1, 0.2, 0.3])
    mesh.apply_translation([1.0, 2.0, 3.0])
    path = tmp_path / "probe.glb"
    path.write_bytes(synthetic._export_bytes(mesh, "glb"))
    loaded = trimesh.load(path, force="mesh")
    assert loaded.bounds == pytest.approx(mesh.bounds, abs=1e-6)
    d, _ = cKDTree(mesh.vertices).query(loaded.vertices)
    assert d.max() < 1e-6


def test_class_balance(tmp_path):
    n = 60
    rows = generate_dataset(tmp_path, n=n, seed=1, chair_fraction=0.35, formats=("ply",))
    labels = Counter(r["label"] for r in rows)
    assert labels["chair"] == round(0.35 * n)
    chair_styles = Counter(r["style"] for r in rows if r["label"] == "chair")
    assert set(chair_styles) == set(CHAIR_STYLES)
    assert max(chair_styles.values()) - min(chair_styles.values()) <= 1
    other = Counter(r["style"] for r in rows if r["label"] == "non_chair")
    assert set(other) == set(NON_CHAIR_CLASSES)
    assert max(other.values()) - min(other.values()) <= 1
    # Chairs are shuffled in, not all at the start.
    first_half = [r["label"] for r in rows[: n // 2]]
    assert 0 < first_half.count("chair") < n // 2


@pytest.mark.parametrize("fraction, expected", [(0.0, 0), (1.0, 5)])
def test_class_balance_extremes(tmp_path, fraction, expected):
    rows = generate_dataset(tmp_path, n=5, seed=2, chair_fraction=fraction, formats=("off",))
    assert sum(r["label"] == "chair" for r in rows) == expected


def test_formats_round_robin(tmp_path, dataset):
    _, default_rows = dataset
    default_formats = ("obj", "ply", "stl", "glb", "off")
    for index, row in enumerate(default_rows):
        assert row["file"].endswith("." + default_formats[index % 5])

    formats = ("glb", "obj", "stl")
    rows = generate_dataset(tmp_path, n=7, seed=9, formats=formats)
    assert [Path(r["file"]).suffix[1:] for r in rows] == [formats[i % 3] for i in range(7)]
    for row in rows:
        assert (tmp_path / row["file"]).is_file()


def test_invalid_arguments(tmp_path):
    with pytest.raises(ValueError):
        generate_dataset(tmp_path, n=3, seed=0, formats=("fbx",))
    with pytest.raises(ValueError):
        generate_dataset(tmp_path, n=3, seed=0, chair_fraction=1.5)
