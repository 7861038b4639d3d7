"""Symmetries of an object about the vertical axis, for folding twin sitting trials.

In a sitting trial the object stands at yaw γ = k·Δγ (R = Rz(γ)·R0, OBB centre on the world z
axis) and the agent, which is left-right symmetric, drops facing +x at points on the x axis.
Two kinds of symmetry of the posed object Q = R0·O make trials twins:

* a rotation Rz(ψ) with Rz(ψ)·Q = Q and ψ = r·Δγ: trial k+r is trial k;
* a reflection across a vertical plane through the z axis with unit normal at angle φ: the
  world mirror y → −y (which maps the agent and its drop points onto themselves) takes the
  object at yaw γ to the object at yaw −γ − 2φ − π; with φ = m·Δγ/2 that is yaw index
  (−k − m − Y/2) mod Y, a mirror-image trial with the same scores.

Symmetry is tested on the collision hulls (what the physics sees): every hull vertex, moved by
the candidate symmetry, must lie within a tolerance of the union of the hulls.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull

__all__ = ["hull_halfspaces", "distance_to_hulls", "yaw_classes"]


def hull_halfspaces(hulls) -> list[np.ndarray]:
    """Face planes (n, d) with n·x + d ≤ 0 inside, one (f, 4) array per hull."""
    out = []
    for v in hulls:
        try:
            out.append(ConvexHull(np.asarray(v, float)).equations)
        except Exception:  # degenerate hull: it cannot vouch for any point
            continue
    return out


def distance_to_hulls(points: np.ndarray, halfspaces: list[np.ndarray]) -> np.ndarray:
    """Lower bound of each point's distance to the union of convex hulls (0 inside), metres."""
    best = np.full(len(points), np.inf)
    for eq in halfspaces:
        d = np.max(points @ eq[:, :3].T + eq[:, 3], axis=1)
        np.minimum(best, np.maximum(d, 0.0), out=best)
    return best


def yaw_classes(hulls_obb, R0: np.ndarray, yaw_count: int, tol_m: float) -> list[int]:
    """Representative yaw index of each of the ``yaw_count`` yaws (itself if no twin).

    Parameters
    ----------
    hulls_obb : sequence of (k, 3) arrays
        Hull vertices in the OBB frame (OBB centre at the origin).
    R0 : (3, 3)
        The pose's orientation at yaw 0 (R(α_s, β_s, 0)).
    yaw_count : int
        Y; even, so that the mirror's −π offset is on the grid.
    tol_m : float
        Symmetry tolerance.
    """
    Y = int(yaw_count)
    parent = list(range(Y))
    if Y < 2 or Y % 2:
        return parent
    pts_by_hull = [np.asarray(v, float) @ np.asarray(R0).T for v in hulls_obb]
    pts = np.vstack(pts_by_hull)
    halfspaces = hull_halfspaces(pts_by_hull)
    if not halfspaces:
        return parent

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    def union(a: int, b: int) -> None:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)

    def symmetric(moved: np.ndarray) -> bool:
        return bool(distance_to_hulls(moved, halfspaces).max() <= tol_m)

    step = 2 * np.pi / Y
    for r in range(1, Y):
        c, s = np.cos(r * step), np.sin(r * step)
        Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        if symmetric(pts @ Rz.T):
            for k in range(Y):
                union(k, (k + r) % Y)
    for m in range(Y):
        phi = m * step / 2
        n = np.array([np.cos(phi), np.sin(phi), 0.0])
        if symmetric(pts - 2.0 * np.outer(pts @ n, n)):
            for k in range(Y):
                union(k, (-k - m - Y // 2) % Y)
    return [find(k) for k in range(Y)]
