"""Inside tests for triangle meshes kept as BVH surfaces.

A BVH mesh is a surface to a distance query: a body entirely inside a closed mesh touches no triangle and
gets a positive distance (to the surface).  :class:`MeshSolid` decides whether a point lies inside the solid
a mesh bounds, by the generalised winding number (the sum of the signed solid angles of the triangles seen
from the point, divided by 4π): 1 inside and 0 outside a closed, consistently oriented surface, with the
sign following the orientation.  A point counts as inside when ``|w| >= 0.5`` -- for a watertight mesh that
is exact up to rounding, and for an imperfect one (small holes, flipped faces) it is the usual robust
reading; an open sheet (a plate, a bent strip) never reaches 0.5 and has no inside.  A winding number that
cannot be computed (NaN: the point on a triangle's plane through its edge) counts as inside.

Two bodies whose surfaces do not intersect are either nested or apart, and a connected body is inside a
solid iff any one of its points is.  So one point per connected component of a body decides its
containment (:func:`component_points`).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["MeshSolid", "winding_numbers", "component_points"]

#: A point is inside a mesh when the absolute winding number reaches this value (see the module docstring).
INSIDE_WINDING = 0.5


def winding_numbers(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Generalised winding numbers of ``points`` (k, 3) with respect to ``triangles`` (F, 3, 3) [m].

    Each triangle contributes its signed solid angle ``Ω`` (Van Oosterom and Strackee's formula
    ``tan(Ω / 2) = a.(b x c) / (|a||b||c| + (a.b)|c| + (a.c)|b| + (b.c)|a|)`` with ``a, b, c`` the corners
    relative to the point); the result is ``Σ Ω / 4π`` per point, shape (k,).
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    out = np.empty(len(pts))
    for i, p in enumerate(pts):
        d = triangles - p  # (F, 3, 3)
        a, b, c = d[:, 0], d[:, 1], d[:, 2]
        la, lb, lc = (np.sqrt(np.einsum("ij,ij->i", x, x)) for x in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", a, c) * lb
               + np.einsum("ij,ij->i", b, c) * la)
        out[i] = float(np.arctan2(det, den).sum()) / (2.0 * math.pi)
    return out


def component_points(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """One vertex of every connected component (by shared vertices) of a triangle mesh, shape (c, 3)."""
    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    n = len(v)
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    used = np.unique(f)
    first: dict[int, int] = {}
    for k in used.tolist():
        first.setdefault(int(label[k]), k)
    return v[sorted(first.values())]


class MeshSolid:
    """The solid bounded by a triangle mesh, for inside tests in the mesh's own frame.

    Parameters
    ----------
    vertices : array_like, shape (m, 3)
        [m], in the mesh frame.
    faces : array_like, shape (F, 3)
        Vertex indices.

    Attributes
    ----------
    representatives : ndarray, shape (c, 3)
        One vertex per connected component (see :func:`component_points`), mesh frame [m].
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        v = np.asarray(vertices, dtype=float).reshape(-1, 3)
        f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        self.triangles = np.ascontiguousarray(v[f])
        used = v[np.unique(f)]
        self.lower, self.upper = used.min(axis=0), used.max(axis=0)
        self.representatives = component_points(v, f)

    def contains(self, p: np.ndarray) -> bool:
        """Whether the point ``p`` (3,) [m], mesh frame, lies inside the solid (NaN: inside)."""
        if np.any(p < self.lower) or np.any(p > self.upper):
            return False
        w = float(winding_numbers(p, self.triangles)[0])
        return not abs(w) < INSIDE_WINDING  # NaN counts as inside
