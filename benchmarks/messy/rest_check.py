"""Is each object's labelled upright a pose it can rest in?  A data check for built sets.

    python benchmarks/messy/rest_check.py benchmarks/data/messy3 [more sets] [--chairs] [--min-deg 8.1]

For every object the mesh is put down on a floor in its labelled upright (undoing the file's
rotation with its ``up_*`` label) and tipped quasi-statically until it rests: while the centre of
mass lies outside the support polygon (the convex hull's points within 0.1 mm of the floor), it
turns about the support edge it lies beyond until another point of the hull touches.  A rigid
body on a flat floor touches it only with its convex hull, so this is statics, not a model of
the object.  It prints the objects that turn by more than ``--min-deg`` and by how much.

The centre of mass is the solid's where the mesh encloses a volume (and it lies inside the
bounding box), and otherwise the centroid of its surface: on an open mesh whose thin parts carry
much of the area (a spindle back) that can sit centimetres away from the real one and flag an
object that does stand.  A flagged object
is a question for its renders, not an answer.  The default threshold is the functional-pose
tolerance (1 − cos 8.1° = 0.01): a chair that tips further rests in a pose the metric would not
accept as its labelled one.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError
from scipy.spatial.transform import Rotation

TOUCH_M = 1e-4


def _axis_rotation(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    return Rotation.from_rotvec(np.asarray(axis, float) * angle_rad).as_matrix()


def settle(points_m: np.ndarray, com_m: np.ndarray, max_tips: int = 50) -> tuple[np.ndarray, int]:
    """(R, contacts): the rotation that tips a body of convex-hull points ``points_m`` (n, 3) and
    centre of mass ``com_m`` (3,), +z up, onto the pose it rests in, and its number of floor
    contacts there (-1 if it had not come to rest after ``max_tips`` tips)."""
    P = np.asarray(points_m, float)
    c = np.asarray(com_m, float)
    R = np.eye(3)
    for _ in range(max_tips):
        Q = P @ R.T
        q = R @ c
        floor = Q[:, 2].min()
        Q[:, 2] -= floor
        q = q - np.array([0.0, 0.0, floor])
        S = Q[Q[:, 2] < TOUCH_M, :2]
        xy = q[:2]
        if len(S) >= 3:
            try:
                hull = ConvexHull(S)
                beyond = hull.equations[:, :2] @ xy + hull.equations[:, 2]
                if beyond.max() <= 0:
                    return R, len(S)
                a, b = S[hull.simplices[int(np.argmax(beyond))]]
            except QhullError:  # the contacts lie on a line
                d = S - S.mean(axis=0)
                t = d @ np.linalg.svd(d)[2][0]
                a, b = S[np.argmin(t)], S[np.argmax(t)]
        elif len(S) == 2:
            a, b = S
        else:
            a = b = S[0]
        # The pivot: the point of the support edge (or the single contact) nearest the COM.
        ab = b - a
        L = float(np.linalg.norm(ab))
        pivot = a + np.clip((xy - a) @ ab / L, 0.0, L) * ab / L if L > 1e-12 else a
        out = xy - pivot
        out = out / max(float(np.linalg.norm(out)), 1e-12)
        axis = np.array([-out[1], out[0], 0.0])
        rel = Q - np.array([pivot[0], pivot[1], 0.0])
        d = rel[:, :2] @ out
        lift = (d > 1e-9) & (rel[:, 2] > TOUCH_M)
        angle = float(np.arctan2(rel[lift, 2], d[lift]).min()) if lift.any() else np.pi / 2
        T = _axis_rotation(axis, angle)
        if (T @ np.array([out[0], out[1], 0.0]))[2] > 0:  # turn so that the COM's side goes down
            T = _axis_rotation(axis, -angle)
        R = T @ R
    return R, -1


def centre_of_mass(mesh: trimesh.Trimesh) -> np.ndarray:
    """The solid's centre of mass where the mesh encloses a volume, else (or where that lands
    outside the bounding box: shells wound against each other) the centroid of its surface."""
    if mesh.is_volume and mesh.volume > 0:
        com = np.asarray(mesh.center_mass, float)
        lo, hi = mesh.bounds
        if np.all(com >= lo) and np.all(com <= hi):
            return com
    return mesh.triangles_center.T @ mesh.area_faces / mesh.area


def tip_angle_deg(mesh: trimesh.Trimesh, up_in_file: np.ndarray) -> tuple[float, int]:
    """How far (degrees) ``mesh``, put down with ``up_in_file`` up, turns before it rests."""
    align, _ = Rotation.align_vectors([[0.0, 0.0, 1.0]], [np.asarray(up_in_file, float)])
    A = align.as_matrix()
    m = trimesh.Trimesh(np.asarray(mesh.vertices) @ A.T, mesh.faces, process=False)
    R, contacts = settle(m.convex_hull.vertices, centre_of_mass(m))
    return float(np.degrees(Rotation.from_matrix(R).magnitude())), contacts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("sets", nargs="+", type=Path, help="built set folders (labels.csv, meshes/)")
    ap.add_argument("--chairs", action="store_true", help="only objects labelled chair")
    ap.add_argument("--min-deg", type=float, default=8.1)
    args = ap.parse_args(argv)
    for folder in args.sets:
        for row in csv.DictReader((folder / "labels.csv").open()):
            if args.chairs and row["label"] != "chair":
                continue
            mesh = trimesh.load(folder / row["file"], force="mesh")
            up = np.array([float(row[k]) for k in ("up_x", "up_y", "up_z")])
            deg, contacts = tip_angle_deg(mesh, up)
            if deg > args.min_deg:
                rest = f"rests on {contacts} hull points" if contacts > 0 else "no rest found"
                print(f"{folder.name}/{row['file']}  {row['label']:9s} {row['category']:14s} "
                      f"tips {deg:5.1f} deg, {rest}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
