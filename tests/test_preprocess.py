"""Preprocessing: the V-HACD voxel budget and the decomposition of a small hollow object."""

import time

import numpy as np
import pytest
import trimesh

from chair_imagination.preprocess import decompose, vhacd_voxels
from chair_imagination.settings import PreprocessSettings


@pytest.mark.parametrize("extents, floor, expected", [
    ((0.5, 0.6, 0.9), 0.01, 100_000),     # a chair: 0.27 m³ of box holds 270,000 1-cm voxels
    ((0.3, 0.3, 0.5), 0.01, 45_000),      # a stool: 45,000
    ((0.1, 0.1, 0.3), 0.01, 10_000),      # a bottle: 3,000, raised to V-HACD's minimum
    ((0.0, 0.4, 0.4), 0.01, 10_000),      # a flat sheet counts one voxel thick
    ((0.1, 0.1, 0.3), 0.0, 100_000),      # no floor: the full budget whatever the size
    ((0.3, 0.3, 0.5), 0.005, 100_000),    # a 5 mm floor: 360,000 > budget
])
def test_voxel_budget_has_a_floor_on_voxel_size(extents, floor, expected):
    s = PreprocessSettings(vhacd_resolution=100_000, vhacd_min_voxel_m=floor)
    assert vhacd_voxels(extents, s) == expected


def test_small_hollow_object_is_decomposed_with_the_floor(tmp_path):
    pytest.importorskip("pybullet")
    cup = trimesh.creation.annulus(r_min=0.035, r_max=0.04, height=0.1, sections=24)
    full = PreprocessSettings(cache_dir=str(tmp_path))
    floored = PreprocessSettings(cache_dir=str(tmp_path), vhacd_min_voxel_m=0.01)
    hulls_full, method_full, _ = decompose(cup, full)
    hulls_floor, method_floor, hit = decompose(cup, floored)
    assert not hit  # its own cache entry, not the full-budget one
    assert method_full == method_floor == "vhacd"
    for hulls in (hulls_full, hulls_floor):
        pts = np.vstack([v for v, _ in hulls])
        # Hollow: no hull reaches the axis of the tube, and together they span the whole tube.
        assert len(hulls) >= 4
        assert np.all(np.ptp(pts, axis=0) > [0.07, 0.07, 0.09])
        for v, _ in hulls:
            assert np.min(np.linalg.norm(v[:, :2], axis=1)) > 0.005 or np.ptp(v[:, 0]) < 0.06
    assert decompose(cup, floored)[2]  # and it is cached


def _turned(mesh, k):
    from scipy.spatial.transform import Rotation

    R = Rotation.random(random_state=k).as_matrix()
    return trimesh.Trimesh(mesh.vertices @ R.T, mesh.faces, process=False)


def test_canonical_frame_gives_a_turned_mesh_the_same_coordinates():
    from chair_imagination.preprocess import obb_transform
    from chair_imagination.synthetic import make_object

    mesh, _ = make_object("armchair", np.random.default_rng(3))
    got = []
    for k in range(4):
        m = _turned(mesh, k)
        T, extents = obb_transform(m, canonical=True)
        got.append((np.round(m.vertices @ T[:3, :3].T + T[:3, 3], 6), extents))
        assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
        assert np.all(np.diff(extents) >= 0)
    for v, e in got[1:]:
        assert np.array_equal(v, got[0][0])
        assert np.allclose(e, got[0][1], atol=1e-9)


def test_min_volume_box_of_an_l_shaped_sofa_is_its_own_box():
    """trimesh's search merges hull normals within 0.1 rad, and missed this box in most turns."""
    from chair_imagination.preprocess import min_volume_box

    sofa = trimesh.util.concatenate([trimesh.creation.box(bounds=[[0, 0, 0], [2.0, 0.9, 0.9]]),
                                     trimesh.creation.box(bounds=[[0, 0.9, 0], [0.9, 2.0, 0.9]])])
    for k in range(5):
        T, extents = min_volume_box(_turned(sofa, k).vertices)
        assert np.prod(extents) == pytest.approx(2.0 * 2.0 * 0.9, rel=1e-6)


def test_a_soup_of_many_parts_goes_to_the_decomposer_without_splitting_it():
    from chair_imagination.preprocess import _MAX_PART_HULLS, _split_convex_parts

    cubes = [trimesh.creation.box(extents=[0.01, 0.01, 0.01]) for _ in range(4 * _MAX_PART_HULLS + 1)]
    for i, c in enumerate(cubes):
        c.apply_translation([0.02 * i, 0.0, 0.0])
    soup = trimesh.util.concatenate(cubes)
    kept, rest = _split_convex_parts(soup)
    assert kept == [] and rest is soup


def test_simplify_many_parts_is_vectorised_and_keeps_small_parts():
    """Regression (fuzzing, 2026-12-17): a million-face copy of a dev table with 27,730 parts
    spent 50 s in ``mesh.split``/``concatenate`` before any decimation.  30,000 separate boxes
    (360k faces) must now simplify in seconds, to about the target, and a small part next to a
    dense one is kept exactly while the dense one takes the budget."""
    from chair_imagination.preprocess import simplify

    box = trimesh.creation.box([0.01] * 3)
    i = np.arange(30_000)
    centres = 0.02 * np.stack([i % 100, i // 100 % 100, i // 10_000], axis=1)
    soup = trimesh.Trimesh((box.vertices[None] + centres[:, None]).reshape(-1, 3),
                           (box.faces[None] + 8 * i[:, None, None]).reshape(-1, 3), process=False)
    t0 = time.perf_counter()
    out = simplify(soup, 20_000)
    assert time.perf_counter() - t0 < 10
    assert 10_000 <= len(out.faces) <= 22_000

    sphere = trimesh.creation.icosphere(6)                      # 81,920 faces
    box = trimesh.creation.box([0.1] * 3).apply_translation([3, 0, 0])
    out = simplify(trimesh.util.concatenate([sphere, box]), 5_000)
    parts = sorted(out.split(only_watertight=False), key=lambda p: len(p.faces))
    assert len(parts) == 2 and len(parts[0].faces) == 12 and np.allclose(parts[0].bounds, box.bounds)
    assert 2_000 <= len(parts[1].faces) <= 5_500


def test_refined_hulls_are_cached_per_seed(tmp_path):
    """The refinement samples the mesh's surface with the seed, so another seed must not reuse
    the cached hulls of the first (a verdict would depend on what the cache held)."""
    from chair_imagination.preprocess import _hull, refined_hulls

    s = PreprocessSettings(cache_dir=str(tmp_path))
    mesh = trimesh.util.concatenate([trimesh.creation.box(bounds=b) for b in (
        [[-0.4, -0.4, 0.0], [0.4, 0.4, 0.4]], [[-0.4, -0.4, 0.4], [-0.3, 0.4, 0.8]],
        [[0.3, -0.4, 0.4], [0.4, 0.4, 0.8]], [[-0.3, 0.3, 0.4], [0.3, 0.4, 0.8]])])
    hulls = [_hull(mesh.vertices)]
    first = refined_hulls(mesh, hulls, s, seed=0)
    assert not first[2] and refined_hulls(mesh, hulls, s, seed=0)[2]
    other = refined_hulls(mesh, hulls, s, seed=1)
    assert not other[2]  # computed with its own samples, not read from seed 0's entry
    assert refined_hulls(mesh, hulls, s, seed=1)[2]


def test_a_closed_surface_with_no_physical_inertia_takes_the_hulls_mass():
    """``mass_source = "mesh_if_watertight"``: a closed surface that crosses itself (here a cube
    with a turned-inside-out bar above it, a positive volume) integrates to an inertia with
    negative principal moments, which no engine accepts; the hulls' mass is used instead, as
    for an open mesh.  A plain cube keeps its own."""
    from chair_imagination.preprocess import _mass

    cube = trimesh.creation.box((1.0, 1.0, 1.0))
    bar = trimesh.creation.box((3.0, 0.3, 0.3))
    bar.apply_translation((0.0, 0.0, 2.0))
    bar.invert()
    crossed = trimesh.util.concatenate([cube, bar])
    assert crossed.is_watertight and crossed.volume == pytest.approx(0.73)
    assert np.linalg.eigvalsh(crossed.mass_properties.inertia).min() < 0
    s = PreprocessSettings(mass_source="mesh_if_watertight", density_kg_m3=600.0)
    hulls = [(cube.vertices, cube.faces)]
    mass, com, inertia, source = _mass(crossed, True, hulls, s, "crossed")
    assert source == "hulls" and mass == pytest.approx(600.0) and np.allclose(com, 0.0)
    assert np.allclose(inertia, np.eye(3) * 600.0 / 6.0)
    mass, _, _, source = _mass(cube, True, hulls, s, "cube")
    assert source == "mesh" and mass == pytest.approx(600.0)
