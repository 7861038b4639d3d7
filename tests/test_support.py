"""Top-surface height map and the support drop origin (pure geometry)."""

import numpy as np
import trimesh

from chair_imagination.support import support_origin, top_surface


def _box_tris(extents, center):
    b = trimesh.creation.box(extents)
    b.apply_translation(center)
    return b.vertices[b.faces]


def test_top_surface_of_a_box_is_its_top_face():
    ts = top_surface(_box_tris([0.4, 0.6, 0.45], [0, 0, 0.225]), cell_m=0.02)
    h = ts.height_m[np.isfinite(ts.height_m)]
    np.testing.assert_allclose(h, 0.45, atol=1e-9)
    assert np.isfinite(ts.height_m).sum() >= 0.9 * (0.4 / 0.02) * (0.6 / 0.02)


def _top_surface_one_by_one(tri, cell_m):
    """The rasteriser written plainly, a triangle at a time (the oracle of the vectorised one)."""
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    keep = (n[:, 2] > 1e-12) & (norm > 1e-15)
    tri, nz = tri[keep], n[keep, 2] / norm[keep]
    lo, hi = tri[:, :, :2].reshape(-1, 2).min(axis=0), tri[:, :, :2].reshape(-1, 2).max(axis=0)
    nx, ny = (int(np.ceil((hi[k] - lo[k]) / cell_m)) + 1 for k in (0, 1))
    height, normal = np.full((nx, ny), -np.inf), np.zeros((nx, ny))
    for (a, b, c), tz in zip(tri, nz):
        det = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1])
        if abs(det) < 1e-18:
            continue
        for i in range(nx):
            for j in range(ny):
                px, py = lo[0] + cell_m * i, lo[1] + cell_m * j
                l1 = ((b[1] - c[1]) * (px - c[0]) + (c[0] - b[0]) * (py - c[1])) / det
                l2 = ((c[1] - a[1]) * (px - c[0]) + (a[0] - c[0]) * (py - c[1])) / det
                l3 = 1.0 - l1 - l2
                z = l1 * a[2] + l2 * b[2] + l3 * c[2]
                if min(l1, l2, l3) >= -1e-9 and z > height[i, j]:
                    height[i, j], normal[i, j] = z, tz
    height[~np.isfinite(height)] = np.nan
    return height, normal


def test_top_surface_is_the_highest_triangle_per_cell_first_one_on_ties():
    rng = np.random.default_rng(1)
    for k in range(12):
        tri = rng.normal(size=(int(rng.integers(1, 12)), 3, 3)) * 0.1
        if k % 3 == 0:
            tri[:, :, 2] = 0.3  # coplanar tops: ties, kept by the first triangle
        if k % 3 == 1:
            tri = np.round(tri, 2)  # shared edges and vertices on cell centres
        down = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])[:, 2] < 0
        tri[down[:-1].nonzero()[0]] = tri[down[:-1].nonzero()[0]][:, ::-1]  # up but the last: both kinds
        ts = top_surface(tri, cell_m=0.02)
        height, normal = _top_surface_one_by_one(tri, 0.02)
        np.testing.assert_array_equal(ts.height_m, height)
        np.testing.assert_array_equal(ts.normal_z, normal)


def test_top_surface_of_triangles_between_cell_centres_is_empty():
    # Up-facing triangles too small to cover any cell centre: no height anywhere, no error.
    # The raster's first cell centre is the triangles' lowest x and y, which no vertex has.
    tri = np.array([[[0.0, 0.003, 0.5], [0.004, 0.0, 0.5], [0.004, 0.004, 0.5]]])
    ts = top_surface(tri, cell_m=0.02)
    assert not np.isfinite(ts.height_m).any()
    height, _ = _top_surface_one_by_one(tri, 0.02)
    np.testing.assert_array_equal(ts.height_m, height)


def test_origin_stays_at_centre_over_a_seat():
    ts = top_surface(_box_tris([0.5, 0.5, 0.45], [0, 0, 0.225]))
    np.testing.assert_array_equal(support_origin(ts, 0.1, 1.3), [0.0, 0.0])


def test_origin_moves_into_an_l_shaped_seat():
    # Two seat blocks forming an L around an empty corner at the origin.
    tris = np.concatenate([_box_tris([2.0, 0.7, 0.45], [0.4, -0.75, 0.225]),
                           _box_tris([0.7, 2.0, 0.45], [-0.75, 0.4, 0.225])])
    o = support_origin(top_surface(tris), 0.1, 1.3)
    assert np.hypot(*o) > 0.3
    # well inside one of the blocks (15 cm from its edges)
    in_a = abs(o[1] + 0.75) <= 0.35 - 0.15 + 0.02 and -0.6 <= o[0] <= 1.4
    in_b = abs(o[0] + 0.75) <= 0.35 - 0.15 + 0.02 and -0.6 <= o[1] <= 1.4
    assert in_a or in_b


def test_no_support_in_window_keeps_centre():
    ts = top_surface(_box_tris([0.4, 0.4, 1.8], [0, 0, 0.9]))  # a refrigerator: top at 1.8 m
    np.testing.assert_array_equal(support_origin(ts, 0.1, 1.3), [0.0, 0.0])
    assert not ts.supporting(0.1, 1.3).any()


def test_seat_depth_separates_a_seat_from_a_rail():
    from chair_imagination.support import lookup, seat_depth_map

    tris = np.concatenate([_box_tris([0.4, 0.4, 0.45], [0, 0, 0.225]),        # a 40 cm seat
                           _box_tris([0.04, 1.0, 0.5], [1.0, 0, 0.25])])      # a 4 cm rail
    ts = top_surface(tris, cell_m=0.01)
    depth = seat_depth_map(ts, 0.1, 1.3)
    seat_middle, seat_edge, rail = lookup(ts, depth, np.array([[0.0, 0.0], [0.19, 0.0], [1.0, 0.0]]))
    assert 0.18 <= seat_middle <= 0.21
    assert seat_edge <= 0.02 and rail <= 0.021


def test_seat_depth_of_a_trial_needs_both_thighs():
    from chair_imagination.affordance import seat_depth

    assert seat_depth((0.05, 0.08)) == 0.05
    assert seat_depth((0.05, float("nan"))) == 0.0


def test_seat_depth_bridges_the_gaps_between_slats():
    from chair_imagination.support import lookup, seat_depth_map

    slats = np.concatenate([_box_tris([0.5, 0.06, 0.45], [0, y, 0.225]) for y in np.arange(-0.2, 0.21, 0.08)])
    ts = top_surface(slats, cell_m=0.01)
    middle = lookup(ts, seat_depth_map(ts, 0.1, 1.3), np.array([[0.0, 0.0]]))[0]
    assert middle >= 0.15  # the slatted seat counts as one seat, not as rails


def _chair_tris():
    """A block chair: seat 0.5 × 0.5 m at 0.45 m, centred on the origin; back 0.1 m thick on
    the -x side, up to 0.9 m.  A body facing +x sits with the back behind it."""
    return np.concatenate([_box_tris([0.5, 0.5, 0.45], [0.0, 0.0, 0.225]),
                           _box_tris([0.1, 0.5, 0.45], [-0.2, 0.0, 0.675])])


def _origins(tris, facings, default=(0.0, 0.0)):
    from chair_imagination.support import backrest_origins

    return backrest_origins(top_surface(tris), 0.1, 1.3, np.asarray(facings, float), np.asarray(default),
                            min_depth_m=0.06, rise_m=0.25, gap_m=(0.10, 0.25), ahead_m=0.10)


def test_backrest_origin_is_in_front_of_the_back_for_a_body_facing_away_from_it():
    facing_front, facing_back, facing_side = _origins(_chair_tris(), [[1, 0], [-1, 0], [0, 1]])
    assert facing_back is None and facing_side is None  # no back behind a body facing so
    # The back's front face is at x = -0.15: the point is 10-25 cm in front of it, on the seat.
    assert -0.15 + 0.10 - 0.02 <= facing_front[0] <= -0.15 + 0.25 + 0.02
    assert abs(facing_front[1]) <= 0.2
    # Of the points that qualify, the one nearest the default origin, here the OBB centre
    # itself, exactly (not the centre of its raster cell): an ordinary chair keeps the paper's
    # trials.
    np.testing.assert_array_equal(facing_front, [0.0, 0.0])


def test_backrest_origins_of_a_long_sofa_stay_near_the_default_along_its_length():
    sofa = np.concatenate([_box_tris([0.6, 2.0, 0.45], [0.0, 0.0, 0.225]),
                           _box_tris([0.15, 2.0, 0.45], [-0.225, 0.0, 0.675])])
    o, = _origins(sofa, [[1, 0]], default=(0.3, 0.7))
    assert abs(o[1] - 0.7) <= 0.03  # where along the seat the default was
    assert -0.15 + 0.10 - 0.02 <= o[0] <= -0.15 + 0.25 + 0.02


def test_no_seat_no_backrest_origin():
    table = _box_tris([0.8, 0.8, 0.05], [0.0, 0.0, 1.7])  # a shelf board above the window
    assert _origins(table, [[1, 0], [0, 1]]) == [None, None]


def _limited_origins(tris, facings, **limits):
    from chair_imagination.support import backrest_origins

    return backrest_origins(top_surface(tris), 0.1, 1.3, np.asarray(facings, float), np.zeros(2),
                            min_depth_m=0.06, rise_m=0.25, gap_m=(0.10, 0.25), ahead_m=0.10, **limits)


def test_backrest_limits_keep_a_chair_and_drop_a_bed_and_a_counter():
    limits = {"max_height_m": 0.65, "front_within_m": 0.7}
    chair, = _limited_origins(_chair_tris(), [[1, 0]], **limits)
    np.testing.assert_array_equal(chair, [0.0, 0.0])  # the seat's front is 25 cm ahead
    # A bed 2 m long at 0.5 m before a headboard: a back, but no front edge for the calves.
    bed = np.concatenate([_box_tris([2.0, 1.4, 0.5], [0.0, 0.0, 0.25]),
                          _box_tris([0.08, 1.4, 1.0], [-1.04, 0.0, 0.5])])
    assert _limited_origins(bed, [[1, 0]])[0] is not None  # without limits it qualifies
    assert _limited_origins(bed, [[1, 0]], **limits) == [None]
    # Turned 30° towards the bed's side by the headboard, the side edge is near ahead, but 30°
    # to the other side the mattress goes on along the bed.
    diagonal = np.array([np.cos(np.pi / 6), -np.sin(np.pi / 6)])
    assert _limited_origins(bed, [diagonal])[0] is not None
    assert _limited_origins(bed, [diagonal], **limits) == [None]
    # A counter at 0.9 m, 0.6 m deep, before a splashback 0.4 m high.
    counter = np.concatenate([_box_tris([0.6, 1.2, 0.9], [0.0, 0.0, 0.45]),
                              _box_tris([0.05, 1.2, 1.3], [-0.325, 0.0, 0.65])])
    assert _limited_origins(counter, [[1, 0]])[0] is not None
    assert _limited_origins(counter, [[1, 0]], **limits) == [None]
