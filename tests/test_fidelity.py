"""Hull fidelity: the top maps, a hull's excess over the mesh, and the refinement, on shapes whose
answers can be worked out by hand."""

import numpy as np
import pytest
import trimesh

from chair_imagination import fidelity as F
from chair_imagination.preprocess import _hull


def _boxes(*bounds):
    return trimesh.util.concatenate([trimesh.creation.box(bounds=np.asarray(b, float)) for b in bounds])


def _armchair():
    """A box armchair 0.8 wide, 0.8 deep, 0.8 tall: base to 0.4 m, arms and back 0.1 m thick
    up to 0.8 m.  Its seat well, 0.6 wide and 0.7 deep, is open upwards."""
    return _boxes([[-0.4, -0.4, 0.0], [0.4, 0.4, 0.4]],      # base and seat
                  [[-0.4, -0.4, 0.4], [-0.3, 0.4, 0.8]],     # left arm
                  [[0.3, -0.4, 0.4], [0.4, 0.4, 0.8]],       # right arm
                  [[-0.3, 0.3, 0.4], [0.3, 0.4, 0.8]])       # back


def _one_hull(mesh):
    return [_hull(mesh.vertices)]


def _samples(mesh):
    return F._surface_samples(mesh.vertices, mesh.faces, 22_500.0, 0, 400_000)


def test_top_map_is_the_top_face_and_the_floor_where_nothing_is():
    two = _boxes([[0.0, 0.0, 0.0], [0.4, 0.2, 0.1]], [[0.6, 0.0, 0.0], [1.0, 0.2, 0.1]])
    maps = F.top_maps(_samples(two), cell_m=0.02)
    up = maps.tops[(2, 1)]
    x = maps.lo_m[0] + 0.02 * (np.arange(up.shape[0]) + 0.5)
    well_inside = (x > 0.05) & (x < 0.35)
    assert np.allclose(up[well_inside][:, 2:-2], 0.1, atol=1e-9)
    gap = (x > 0.45) & (x < 0.55)  # between the boxes, more than a cell from both
    assert maps.floors[(2, 1)] == pytest.approx(0.0) and np.all(up[gap] == 0.0)
    down = maps.tops[(2, -1)]  # seen from below: the bottom faces, at -z = 0
    assert np.allclose(down[well_inside][:, 2:-2], 0.0, atol=1e-9)


def test_a_hull_equal_to_its_box_has_no_excess():
    box = _boxes([[0.0, 0.0, 0.0], [0.4, 0.2, 0.1]])
    maps = F.top_maps(_samples(box))
    eq, verts = F._equations(np.asarray(box.vertices))
    assert F.hull_excess(eq, verts, maps, tol_m=0.02) == {}


def test_a_hull_over_a_seat_well_fills_it_from_above_by_its_area():
    chair = _armchair()
    maps = F.top_maps(_samples(chair), cell_m=0.02)
    eq, verts = F._equations(np.asarray(chair.vertices))
    ex = F.hull_excess(eq, verts, maps, tol_m=0.02)
    mask, _, _ = ex[(2, 1)]
    area = mask.sum() * 0.02 ** 2
    # The well is 0.6 × 0.7 m and 0.4 m deep; the map's 3 × 3 maximum moves its edges in by a cell.
    assert area == pytest.approx(0.56 * 0.66, rel=0.08)
    # The same hull seen from the side: the arms and the back close it there.
    assert (2, -1) not in ex  # from below: the base is flat
    share = F.filled_share(_one_hull(chair), maps, tol_m=0.05)
    # The footprint grows by a cell on each side too: about 0.86 m square.
    assert share[(2, 1)] == pytest.approx(0.37 / 0.86 ** 2, abs=0.04)


def test_refinement_empties_the_seat_well_with_a_few_hulls():
    chair = _armchair()
    r = F.refine_hulls(_one_hull(chair), chair.vertices, chair.faces)
    assert r.filled_before[(2, 1)] == pytest.approx(0.37, rel=0.1)
    assert sum(r.filled_after.values()) < 0.01
    assert 3 <= len(r.hulls) <= 8  # base, two arms, back (and perhaps a cut or two more)
    hulls = [_hull(p) for p in r.hulls]
    assert F.filled_share(hulls, r.maps, tol_m=0.05)[(2, 1)] < 0.02
    # Every point of the mesh is still inside some hull (the refinement covers what it split).
    pts = _samples(chair)[::50]
    inside = np.zeros(len(pts), bool)
    for v, _ in hulls:
        eq, _ = F._equations(v)
        inside |= np.all(pts @ eq[:, :3].T + eq[:, 3] <= 0.016, axis=1)
    assert inside.all()


def test_an_open_shell_is_not_shattered():
    """A seat panel without its bottom face: seen from below the hull stands a thickness below
    the visible surface, which no split can help; nothing is split."""
    panel = trimesh.creation.box(bounds=[[0.0, 0.0, 0.40], [0.45, 0.45, 0.45]])
    keep = panel.face_normals[:, 2] > -0.5  # drop the bottom
    shell = trimesh.Trimesh(panel.vertices, panel.faces[keep])
    r = F.refine_hulls(_one_hull(shell), shell.vertices, shell.faces)
    assert len(r.hulls) == 1


def test_nothing_to_refine_returns_the_hulls_unchanged():
    box = _boxes([[0.0, 0.0, 0.0], [0.4, 0.2, 0.1]])
    r = F.refine_hulls(_one_hull(box), box.vertices, box.faces)
    assert len(r.hulls) == 1 and r.filled_before == {} and r.filled_after == {}


def test_open_keeps_only_regions_a_thigh_fits():
    m = np.zeros((20, 20), bool)
    m[2:4, :] = True      # a 4 cm strip (2 cells of 2 cm): a seam
    m[8:16, 5:15] = True  # a 16 × 20 cm patch
    out = F._open({(2, 1): (m, 0, 0)}, 5)
    kept = out[(2, 1)][0]
    assert not kept[2:4].any()
    assert kept[8:16, 5:15].all() and kept.sum() == 80
