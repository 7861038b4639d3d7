"""The messy sets' builder and data check (benchmarks/messy): hand-made cases."""

import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks" / "messy"))
import build  # noqa: E402
import rest_check  # noqa: E402


def test_an_up_direction_is_turned_onto_z_by_the_smallest_rotation():
    M = build.up_matrix("1 0 0")  # +x up: a quarter turn about -y, which leaves y alone
    assert np.allclose(M @ [1, 0, 0], [0, 0, 1])
    assert np.allclose(M @ [0, 1, 0], [0, 1, 0])
    assert np.allclose(build.up_matrix("0 0 -2"), np.diag([1, -1, -1]))
    u = np.array([-0.427533, -0.013822, 0.903894])
    M = build.up_matrix(" ".join(map(str, u)))
    assert np.allclose(M @ (u / np.linalg.norm(u)), [0, 0, 1])
    assert np.allclose(M @ M.T, np.eye(3)) and np.isclose(np.linalg.det(M), 1.0)
    assert np.allclose(build.up_matrix("+y"), [[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # the names as before
    for bad in ("1 2", "a b c", "0 0 0", "up"):
        with pytest.raises(build.ManifestError, match="up_axis"):
            build.up_matrix(bad)


def _leaning_block():
    """A 1 m cube with one bottom edge lifted: it leans on its other bottom edge, 0.2 m of rise
    over 1 m, and tips back onto its face (atan 0.2 = 11.3°)."""
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    R = trimesh.transformations.rotation_matrix(np.arctan(0.2), [0, 1, 0])
    return box.apply_transform(R)


def test_a_block_put_down_leaning_tips_back_onto_its_face():
    deg, contacts = rest_check.tip_angle_deg(_leaning_block(), [0.0, 0.0, 1.0])
    assert deg == pytest.approx(np.degrees(np.arctan(0.2)), abs=1e-6)
    assert contacts == 4


def test_a_block_on_its_face_does_not_tip():
    deg, contacts = rest_check.tip_angle_deg(trimesh.creation.box(extents=(1.0, 0.5, 2.0)), [0.0, 0.0, 1.0])
    assert deg == pytest.approx(0.0, abs=1e-9) and contacts == 4


def test_the_centre_of_mass_of_a_box_right_side_out_or_inside_out():
    box = trimesh.creation.box(extents=(1.0, 2.0, 3.0))
    box.apply_translation([5.0, 0.0, 1.5])
    assert np.allclose(rest_check.centre_of_mass(box), [5.0, 0.0, 1.5])
    inside_out = trimesh.Trimesh(box.vertices, box.faces[:, ::-1], process=False)
    assert np.allclose(rest_check.centre_of_mass(inside_out), [5.0, 0.0, 1.5])
