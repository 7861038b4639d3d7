"""Yaw twins from vertical-axis symmetries of the collision hulls."""

import numpy as np
import trimesh

from chair_imagination.symmetry import distance_to_hulls, hull_halfspaces, yaw_classes


def _box_hull(extents, center=(0, 0, 0)):
    b = trimesh.creation.box(extents)
    b.apply_translation(center)
    return b.vertices


def test_distance_to_hulls():
    hs = hull_halfspaces([_box_hull([1, 1, 1])])
    d = distance_to_hulls(np.array([[0, 0, 0], [0.5, 0, 0], [1.0, 0, 0]]), hs)
    np.testing.assert_allclose(d, [0.0, 0.0, 0.5], atol=1e-12)


def test_square_table_has_eight_fold_classes():
    # A square slab on four symmetric legs: C4 is off the 20° grid, but C2 and the mirrors are on it.
    hulls = [_box_hull([1.0, 1.0, 0.04], (0, 0, 0.7))] + [
        _box_hull([0.05, 0.05, 0.7], (x, y, 0.35)) for x in (-0.45, 0.45) for y in (-0.45, 0.45)]
    reps = yaw_classes(hulls, np.eye(3), 18, 0.005)
    # C2 pairs k with k+9; the mirrors (normals at 0° and 90°, 45° and 135° are off-grid... )
    # fold further: every class holds the twins of both.
    assert reps[9] == 0 and len(set(reps)) < 9
    for k in range(18):
        assert reps[k] == reps[(k + 9) % 18]
        assert reps[k] == reps[(-k - 9) % 18]  # mirror with normal along x (m = 0)


def test_asymmetric_object_has_no_twins():
    hulls = [_box_hull([1.0, 0.6, 0.1], (0, 0, 0.4)), _box_hull([0.1, 0.6, 0.8], (0.45, 0, 0.8)),
             _box_hull([0.3, 0.1, 0.3], (-0.2, 0.25, 0.2))]
    assert yaw_classes(hulls, np.eye(3), 18, 0.005) == list(range(18))


def test_left_right_symmetric_chair_mirrors_only():
    # seat, backrest at -x, legs: symmetric across the xz plane (normal along y), nothing else.
    hulls = [_box_hull([0.5, 0.5, 0.05], (0, 0, 0.45)), _box_hull([0.05, 0.5, 0.5], (-0.25, 0, 0.75))] + [
        _box_hull([0.04, 0.04, 0.45], (x, y, 0.225)) for x in (-0.22, 0.22) for y in (-0.22, 0.22)]
    reps = yaw_classes(hulls, np.eye(3), 18, 0.005)
    # normal at 90° is m = 9: yaw k twins with (-k - 9 - 9) mod 18 = -k mod 18
    for k in range(18):
        assert reps[k] == reps[(-k) % 18]
    assert len(set(reps)) == 10  # 0 and 9 are their own mirror images
