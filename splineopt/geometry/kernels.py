"""Small geometric kernels shared by the distance engines: closed-form segment distances, support functions,
the coal answer type, representative points of bodies."""

from __future__ import annotations

import math
from typing import Any

import fcl
import numpy as np
from scipy.spatial import ConvexHull, QhullError

__all__ = ["core_segment", "closest_points_of_segments", "CoalAnswer", "representatives", "cylinder_axis",
           "support", "enclosing_facets"]


def core_segment(geom: Any, R: np.ndarray, c: np.ndarray) -> tuple[list, list, float]:
    """The core segment (end points, world frame) and radius of an fcl Sphere or Capsule (axis z)."""
    r = float(geom.radius)
    if isinstance(geom, fcl.Sphere):
        p = np.asarray(c, dtype=float).tolist()
        return p, p, r
    half = 0.5 * float(geom.lz)
    axis = np.asarray(R, dtype=float)[:, 2] * half
    c = np.asarray(c, dtype=float)
    return (c - axis).tolist(), (c + axis).tolist(), r


def closest_points_of_segments(p1: list, q1: list, p2: list, q2: list) -> tuple[list, list]:
    """Closest points of segments [p1, q1] and [p2, q2] (3-D, plain floats; Ericson, Real-Time Collision
    Detection, sec. 5.1.9, written out for degenerate segments too)."""
    d1 = [b - a for a, b in zip(p1, q1)]
    d2 = [b - a for a, b in zip(p2, q2)]
    r = [a - b for a, b in zip(p1, p2)]
    a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
    e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
    f = d2[0] * r[0] + d2[1] * r[1] + d2[2] * r[2]
    tiny = 1e-30
    if a <= tiny and e <= tiny:
        s = t = 0.0
    elif a <= tiny:
        s, t = 0.0, min(max(f / e, 0.0), 1.0)
    else:
        c = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2]
        if e <= tiny:
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        else:
            b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
            denom = a * e - b * b
            s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 0.0 else 0.0
            t = (b * s + f) / e
            if t < 0.0:
                s, t = min(max(-c / a, 0.0), 1.0), 0.0
            elif t > 1.0:
                s, t = min(max((b - c) / a, 0.0), 1.0), 1.0
    return [x + s * k for x, k in zip(p1, d1)], [x + t * k for x, k in zip(p2, d2)]


class CoalAnswer:
    """A distance answer from coal in the shape of ``fcl.DistanceResult`` (``nearest_points``) plus the normal.

    ``nearest_points = (on the robot, on the obstacle)`` [m], world frame; ``normal`` (3,) points from the
    obstacle to the robot (the :attr:`Proximity.normal` convention).
    """

    __slots__ = ("nearest_points", "normal", "min_distance")

    def __init__(self, d: float, pr: np.ndarray, po: np.ndarray, normal: np.ndarray) -> None:
        self.min_distance = d
        self.nearest_points = (pr, po)
        self.normal = normal


def representatives(solid: Any, points: np.ndarray) -> np.ndarray:
    """Points of a body, one per connected component, in its own frame: a mesh solid's component vertices,
    else the centroid of the bounding set's points (inside a convex shape, which is connected)."""
    if solid is not None:
        return solid.representatives
    return np.asarray(points, dtype=float).reshape(-1, 3).mean(axis=0, keepdims=True)


def cylinder_axis(geom: Any) -> tuple[float, float] | None:
    """``(radius, half length)`` [m] of an ``fcl.Cylinder`` (exact support in the plane bound), else None."""
    if isinstance(geom, fcl.Cylinder):
        return float(geom.radius), 0.5 * float(geom.lz)
    return None


def support(n_local: np.ndarray, pts: np.ndarray, infl: float, cyl: tuple[float, float] | None) -> float:
    """``max_{x in shape} n.x`` for a unit ``n_local`` (3,) in the shape frame [m] (vertex set + inflation)."""
    if cyl is not None:  # a z-axis cylinder: exact, tighter than its capsule bounding set
        r, h = cyl
        nz = float(n_local[2])
        return h * abs(nz) + r * math.sqrt(max(1.0 - nz * nz, 0.0))
    return float((pts @ n_local).max()) + infl


def _dop_directions() -> np.ndarray:
    """The 26 unit directions of the 26-DOP: axes, edge diagonals and corner diagonals (26, 3)."""
    dirs = [np.array(v, dtype=float) for v in np.ndindex(3, 3, 3) if v != (1, 1, 1)]
    D = np.array(dirs) - 1.0
    return D / np.linalg.norm(D, axis=1, keepdims=True)


DOP26 = _dop_directions()


def enclosing_facets(geom: Any, points: np.ndarray, inflation: float) -> tuple[np.ndarray, np.ndarray] | None:
    """Half-spaces ``A x <= b`` (unit rows of ``A`` (F, 3), ``b`` (F,)) [m], in the shape's frame, of a convex
    polytope that contains the fcl shape ``geom``; None when there is none to give (a BVH mesh).

    The 26 directions of :data:`DOP26` (axes, edge and corner diagonals) with the shape's exact support
    along each (boxes, spheres, capsules, cylinders in closed form; convex hulls over the vertex set
    ``points``), plus, for a convex hull, its facets (Qhull's, pushed out by the largest excess of a vertex
    over them, so that every vertex is inside).  ``inflation`` is added to every offset.
    """
    D = DOP26
    if isinstance(geom, fcl.Box):
        h = 0.5 * np.abs(np.asarray(geom.side, dtype=float))
        return D.copy(), np.abs(D) @ h + float(inflation)
    if isinstance(geom, fcl.Sphere):
        return D.copy(), np.full(len(D), float(geom.radius) + float(inflation))
    if isinstance(geom, fcl.Capsule):
        return D.copy(), float(geom.radius) + 0.5 * float(geom.lz) * np.abs(D[:, 2]) + float(inflation)
    if isinstance(geom, fcl.Cylinder):
        nz = np.abs(D[:, 2])
        return D.copy(), (float(geom.radius) * np.sqrt(np.maximum(1.0 - nz * nz, 0.0)) + 0.5 * float(geom.lz) * nz
                          + float(inflation))
    if not isinstance(geom, fcl.Convex):
        return None
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    A, b = D, (pts @ D.T).max(axis=0)
    try:
        eq = ConvexHull(pts).equations
    except (QhullError, ValueError):  # a flat or degenerate vertex set: the 26 directions alone
        eq = None
    if eq is not None:
        norm = np.linalg.norm(eq[:, :3], axis=1)
        Ah = eq[:, :3] / norm[:, None]
        bh = -eq[:, 3] / norm
        bh = bh + max(float((pts @ Ah.T - bh).max()), 0.0)
        A, b = np.vstack([A, Ah]), np.concatenate([b, bh])
    return np.ascontiguousarray(A), b + float(inflation)
