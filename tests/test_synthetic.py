"""Tests for the procedural furniture generator (chair_imagination.synthetic)."""

from __future__ import annotations

import csv
import dataclasses
import hashlib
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


# ---------------------------------------------------------------------------
# Triangle soup (synthetic.soupify, make_object(..., soup=...), generate_dataset(..., soup=...))
# ---------------------------------------------------------------------------

# Chairs whose heavy soup the tests inspect: a frame chair, an upholstered club armchair (the
# armchair builder makes one for these seeds: 10 parts) and a sofa.
SOUP_CASES = [("four_legged", 1), ("armchair", 0), ("sofa", 2)]


def _top_z(mesh: trimesh.Trimesh, xy: np.ndarray) -> np.ndarray:
    """Height of the first surface a ray straight down through each (x, y) meets (nan: none)."""
    tri = mesh.vertices[mesh.faces]
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1])
    ok = np.abs(det) > 1e-14
    a, b, c, det = a[ok], b[ok], c[ok], det[ok]
    out = np.full(len(xy), np.nan)
    for k, (x, y) in enumerate(xy):
        l1 = ((b[:, 0] - x) * (c[:, 1] - y) - (c[:, 0] - x) * (b[:, 1] - y)) / det
        l2 = ((c[:, 0] - x) * (a[:, 1] - y) - (a[:, 0] - x) * (c[:, 1] - y)) / det
        l3 = 1.0 - l1 - l2
        hit = (l1 >= -1e-9) & (l2 >= -1e-9) & (l3 >= -1e-9)
        if hit.any():
            out[k] = (l1[hit] * a[hit, 2] + l2[hit] * b[hit, 2] + l3[hit] * c[hit, 2]).max()
    return out


def _seat_points(clean: trimesh.Trimesh, seat_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Grid points where a ray down meets the clean seat, 8 mm or more from any other part's edge."""
    gx, gy = np.meshgrid(np.linspace(-0.45, 0.45, 13) * clean.extents[0],
                         np.linspace(-0.45, 0.45, 13) * clean.extents[1])
    xy = np.c_[gx.ravel(), gy.ravel()]
    z = _top_z(clean, xy)
    for d in ((0.008, 0.0), (-0.008, 0.0), (0.0, 0.008), (0.0, -0.008)):
        z = np.where(np.abs(_top_z(clean, xy + d) - z) < 1e-4, z, np.nan)
    # Cushions stand up to 5 mm proud of the nominal seat height.
    seat = np.abs(z - seat_m) < 0.01
    return xy[seat], z[seat]


def _n_pieces(mesh: trimesh.Trimesh) -> int:
    """Connected parts as ``mesh.split()`` finds them (faces joined across shared edges), fast."""
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    return int(labels.max()) + 1


def _merged(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The mesh as the loader (chair_imagination.io) hands it on: duplicate vertices merged."""
    out = trimesh.Trimesh(vertices=mesh.vertices.copy(), faces=mesh.faces.copy(), process=False)
    out.merge_vertices()
    return out


@pytest.mark.parametrize("kind, seed", SOUP_CASES)
def test_heavy_soup_is_a_soup_of_the_same_chair(kind, seed):
    clean, clean_info = make_object(kind, np.random.default_rng(seed))
    soup, info = make_object(kind, np.random.default_rng(seed), soup="heavy")

    # Same object: label, metadata, envelope and seat.
    for key in ("label", "seat_kind", "category", "style"):
        assert info[key] == clean_info[key]
    assert info["soup"] == "heavy" and clean_info["soup"] == "none"
    assert info["n_faces"] == len(soup.faces)
    assert np.abs(soup.bounds - clean.bounds).max() < 0.005
    assert soup.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
    assert info["seat_height_m"] == pytest.approx(clean_info["seat_height_m"], abs=0.002)

    # Triangle soup: tens of thousands of faces in hundreds of pieces, open and duplicated.
    assert 20_000 <= len(soup.faces) <= 120_000
    assert np.all(soup.area_faces > 0.0)
    assert not soup.is_watertight
    assert _n_pieces(soup) >= 200
    loaded = _merged(soup)
    assert _n_pieces(loaded) >= 200
    assert not loaded.is_watertight
    edges, counts = np.unique(loaded.edges_sorted, axis=0, return_counts=True)
    assert np.sum(counts == 1) > 100, "open shells have boundary edges"
    _, face_counts = np.unique(np.sort(loaded.faces, axis=1), axis=0, return_counts=True)
    assert np.sum(face_counts > 1) > 50, "duplicated shells give duplicate faces"

    # The seat is still there: rays straight down meet it where they meet the clean seat.
    xy, z_clean = _seat_points(clean, clean_info["seat_height_m"])
    assert len(xy) >= 15
    z_soup = _top_z(soup, xy)
    assert np.all(np.isfinite(z_soup))
    assert np.abs(z_soup - z_clean).max() < 0.005


def test_soup_levels_and_knobs():
    clean, _ = make_object("sofa", np.random.default_rng(4))
    mild, mild_info = make_object("sofa", np.random.default_rng(4), soup="mild")
    heavy, _ = make_object("sofa", np.random.default_rng(4), soup="heavy")
    assert mild_info["soup"] == "mild"
    assert len(clean.faces) < len(mild.faces) < len(heavy.faces)
    n_parts = [_n_pieces(m) for m in (clean, mild, heavy)]
    assert n_parts[0] < n_parts[1] < n_parts[2]
    for mesh in (mild, heavy):
        assert np.abs(mesh.bounds - clean.bounds).max() < 0.005

    # "none" changes nothing and draws nothing from the generator.
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    a, _ = make_object("armchair", rng_a)
    b, info = make_object("armchair", rng_b, soup="none")
    assert info["soup"] == "none"
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert rng_a.random() == rng_b.random()

    # soupify on parts or on an assembled mesh, with named knobs.
    parts, _ = synthetic.make_parts("four_legged", np.random.default_rng(0))
    knobs = dataclasses.replace(synthetic.SOUP_LEVELS["mild"], target_faces=3000, duplicate_p=0.0,
                                duplicate_zero_p=0.0, delete_p=1.0)
    from_parts = synthetic.soupify(parts, np.random.default_rng(1), knobs)
    from_mesh = synthetic.soupify(trimesh.util.concatenate(parts), np.random.default_rng(1), knobs)
    assert np.array_equal(from_parts.faces, from_mesh.faces)
    assert np.allclose(from_parts.vertices, from_mesh.vertices)
    _, counts = np.unique(np.sort(_merged(from_parts).faces, axis=1), axis=0, return_counts=True)
    assert counts.max() == 1, "no duplicates without duplicate_p"
    # With delete_p = 1 every underside goes: the seat panel's bottom face (looking down, at the
    # panel's bottom, inside its footprint) is there in the clean chair and gone in the soup.
    panel = max((p for p in parts if len(p.faces) == 12), key=lambda p: p.extents[0] * p.extents[1])
    (x0, y0, z0), (x1, y1, _) = panel.bounds

    def seat_bottom_faces(mesh):
        c, n = mesh.triangles_center, mesh.face_normals
        inside = (c[:, 0] > x0 + 0.05) & (c[:, 0] < x1 - 0.05) & (c[:, 1] > y0 + 0.05) & (c[:, 1] < y1 - 0.05)
        return int(np.sum(inside & (np.abs(c[:, 2] - z0) < 0.001) & (n[:, 2] < -0.99)))

    assert seat_bottom_faces(trimesh.util.concatenate(parts)) > 0
    assert seat_bottom_faces(from_parts) == 0

    with pytest.raises(ValueError):
        make_object("sofa", np.random.default_rng(0), soup="extreme")


def test_soup_is_deterministic():
    a, _ = make_object("armchair", np.random.default_rng(3), soup="heavy")
    b, _ = make_object("armchair", np.random.default_rng(3), soup="heavy")
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    c, _ = make_object("armchair", np.random.default_rng(3), soup="heavy", soup_rng=np.random.default_rng(1))
    assert c.vertices.shape != a.vertices.shape or not np.array_equal(c.vertices, a.vertices)


def test_soup_dataset(tmp_path):
    generate_dataset(tmp_path / "a", n=6, seed=4, soup="mild", soup_fraction=0.5)
    rows = generate_dataset(tmp_path / "b", n=6, seed=4, soup="mild", soup_fraction=0.5)
    clean_rows = generate_dataset(tmp_path / "clean", n=6, seed=4)

    header = (tmp_path / "b" / "labels.csv").read_text().splitlines()[0].split(",")
    assert tuple(header) == CSV_COLUMNS + (synthetic.SOUP_COLUMN,)
    written = _read_csv(tmp_path / "b" / "labels.csv")
    assert [r["soup"] for r in written] == [r["soup"] for r in rows]
    # Half of each label (rounded half up): 2 chairs -> 1, 4 non-chairs -> 2.
    assert Counter(r["soup"] for r in rows) == {"mild": 3, "none": 3}
    assert Counter((r["label"], r["soup"]) for r in rows)[("chair", "mild")] == 1

    assert (tmp_path / "a" / "labels.csv").read_bytes() == (tmp_path / "b" / "labels.csv").read_bytes()
    for row, clean_row in zip(rows, clean_rows):
        path = tmp_path / "b" / row["file"]
        assert path.read_bytes() == (tmp_path / "a" / row["file"]).read_bytes()
        # Same objects and rotations as the clean set; the clean ones byte for byte.
        for key in ("file", "label", "style", "up_x", "up_y", "up_z", "seed"):
            assert row[key] == clean_row[key]
        assert row["height_m"] == pytest.approx(clean_row["height_m"], abs=0.005)
        if row["soup"] == "none":
            assert path.read_bytes() == (tmp_path / "clean" / row["file"]).read_bytes()
        else:
            assert row["n_faces"] > 10 * clean_row["n_faces"]
            assert len(trimesh.load(path, force="mesh").faces) == row["n_faces"]

    with pytest.raises(ValueError):
        generate_dataset(tmp_path / "c", n=2, seed=0, soup="heavy", soup_fraction=1.5)
    with pytest.raises(ValueError):
        generate_dataset(tmp_path / "c", n=2, seed=0, soup="soupy")


# sha256 of labels.csv of generate_dataset(n=6, seed=11), and of the canonical vertices (rounded
# to 1e-9 m) and faces of make_object(kind, default_rng(seed)) for the kinds and seeds below, as
# written before the soup options existed.  If they change, existing benchmark sets change.
DEFAULT_CSV_SHA256 = "7112a10e6678399495e0d2f28352c66ffd1ad5360c31f4053e9a62fae9bb0d71"
DEFAULT_ARRAYS_SHA256 = "4753beeb1b6e42841a38a03be23263ccbc95c806421914a66969b773a14aaae5"


def test_default_dataset_is_unchanged(tmp_path):
    rows = generate_dataset(tmp_path / "a", n=6, seed=11)
    generate_dataset(tmp_path / "b", n=6, seed=11, soup="none", soup_fraction=0.7)
    assert all(set(r) == set(CSV_COLUMNS) for r in rows)
    csv_bytes = (tmp_path / "a" / "labels.csv").read_bytes()
    assert csv_bytes == (tmp_path / "b" / "labels.csv").read_bytes()
    assert hashlib.sha256(csv_bytes).hexdigest() == DEFAULT_CSV_SHA256
    for path in (tmp_path / "a" / "meshes").iterdir():
        assert path.read_bytes() == (tmp_path / "b" / "meshes" / path.name).read_bytes()

    digest = hashlib.sha256()
    for kind in ("four_legged", "armchair", "sofa", "office_chair", "bookcase", "cup"):
        for seed in range(2):
            mesh, _ = make_object(kind, np.random.default_rng(seed))
            digest.update(np.round(mesh.vertices, 9).astype("<f8").tobytes())
            digest.update(np.asarray(mesh.faces, dtype="<i8").tobytes())
    assert digest.hexdigest() == DEFAULT_ARRAYS_SHA256


def test_synth_command_soup_options(tmp_path):
    import subprocess
    import sys

    def synth(*args):
        return subprocess.run([sys.executable, "-m", "chair_imagination.cli", "synth", *args],
                              capture_output=True, text=True, timeout=120)

    run = synth(str(tmp_path / "s"), "--n", "3", "--seed", "0", "--soup", "mild", "--soup-fraction", "0.5")
    assert run.returncode == 0, run.stderr
    assert "as mild soup" in run.stdout
    written = _read_csv(tmp_path / "s" / "labels.csv")
    assert [r["soup"] for r in written].count("mild") == 2  # 1 chair -> 1, 2 non-chairs -> 1

    # Refused before anything is written (in process: the check comes first).
    from typer.testing import CliRunner

    from chair_imagination.cli import app

    result = CliRunner().invoke(app, ["synth", str(tmp_path / "t"), "--n", "2", "--soup-fraction", "0.5"])
    assert result.exit_code == 2
    assert "--soup-fraction needs --soup" in result.output
    assert not (tmp_path / "t").exists()
