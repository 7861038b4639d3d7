"""Small prepared objects for tests that need an exact, hand-checkable geometry."""

import numpy as np
from scipy.spatial import ConvexHull

from chair_imagination.preprocess import PreparedObject


def box_object(extents=(0.2, 0.3, 0.4), density=600.0, com_offset=(0.0, 0.0, 0.0)) -> PreparedObject:
    """A box in its OBB frame, as one convex hull (optionally with an off-centre COM)."""
    ex = np.asarray(extents, float)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * ex / 2
    faces = ConvexHull(corners).simplices.astype(np.int64)
    m = density * float(np.prod(ex))
    I = m / 12.0 * np.diag([ex[1] ** 2 + ex[2] ** 2, ex[0] ** 2 + ex[2] ** 2, ex[0] ** 2 + ex[1] ** 2])
    return PreparedObject(name="box", R_obb_from_mesh=np.eye(3), t_obb_from_mesh_m=np.zeros(3), extents_m=ex,
                          vertices_obb_m=corners, faces=faces, hulls=((corners, faces),), mass_kg=m,
                          com_obb_m=np.asarray(com_offset, float), inertia_obb_kgm2=I)
