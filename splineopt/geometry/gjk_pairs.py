"""The compiled GJK (:mod:`._gjk`) as the first answer of :meth:`ProximityEngine.exact` for separated convex
pairs: vertex sets of at most ``MAX_POINTS`` points on both sides (boxes, spheres and capsules as their points
plus inflation, convex meshes as their points; no cylinder, no non-convex mesh, no point cloud).

The signed distance of the inflated shapes is the hulls' signed distance (:func:`._gjk.gjk_signed`: GJK, and
EPA's penetration depth where the hulls overlap) minus both inflations, and the witness points are moved
along the witness direction by the inflations (the signed distance to a ball-inflated convex set is the
signed distance to the set minus the radius).  Where the hulls touch or EPA does not conclude nothing is
answered here: coal measures the depth (and FCL answers where coal's answer is unusable), as before.  The
answer has :class:`.kernels.CoalAnswer`'s shape and conventions (the normal points from the obstacle to the
robot).  Nothing here certifies: a clearance certificate is the separating-plane bound of
:meth:`ProximityEngine.certified_lower`, which holds for any direction.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import config_radii
from .kernels import CoalAnswer

__all__ = ["rows", "exact", "distance", "MAX_POINTS"]

#: the compiled GJK answers first only where both vertex sets have at most this many points: its support
#: function visits every point, coal's climbs the hull, and on the example-robot-data Panda's links (100-150
#: points) coal was measured faster (a clearance query 39 against 71 us with it first)
MAX_POINTS = 64


def rows(eng: Any, gjk_kind: int) -> list[list[bool]] | None:
    """Per pair of ``eng``: whether the compiled GJK answers it first (None without numba)."""
    k = config_radii._compiled()
    if k is None:
        return None
    from . import _gjk

    eng._gjk_kernel = _gjk.gjk_signed
    eng._gjk_out = np.zeros(6)
    eng._gjk_elem = [(np.ascontiguousarray(pts, dtype=np.float64).reshape(-1, 3), float(infl))
                     for pts, infl in eng._elem_points]
    eng._gjk_piece = [(np.ascontiguousarray(pts, dtype=np.float64).reshape(-1, 3), float(infl))
                      for pts, infl in eng._piece_points]
    small_e = [pts.shape[0] <= MAX_POINTS for pts, _ in eng._gjk_elem]
    small_p = [pts.shape[0] <= MAX_POINTS for pts, _ in eng._gjk_piece]
    return [[kind == gjk_kind and convex and small_e[e] and small_p[p] and eng._elem_cyl[e] is None
             and eng._piece_cyl[p] is None for p, (kind, convex) in enumerate(zip(kinds, conv))]
            for e, (kinds, conv) in enumerate(zip(eng._kind_rows, eng._convex_rows))]


def distance(eng: Any, e: int, p: int) -> float | None:
    """The signed distance [m] of pair ``(e, p)`` now (negative where the shapes overlap), or None (the
    shapes or the hulls touching, EPA not concluding, a value not finite)."""
    epts, einfl = eng._gjk_elem[e]
    ppts, pinfl = eng._gjk_piece[p]
    dh = eng._gjk_kernel(eng._oMf[eng._frames[e]].homogeneous, epts, eng._piece_obs[p].current_pose, ppts,
                         eng._gjk_out)
    if not (dh > 0.0 or dh < 0.0):
        return None
    d = dh - einfl - pinfl
    if not (d != 0.0 and abs(d) < math.inf):
        return None
    eng.queries += 1
    eng.gjk_queries += 1
    return d


def exact(eng: Any, e: int, p: int) -> tuple[float, bool, CoalAnswer] | None:
    """:meth:`ProximityEngine.exact`'s answer for pair ``(e, p)``, or None (see :func:`distance`)."""
    d = distance(eng, e, p)
    if d is None:
        return None
    w = eng._gjk_out
    a, b = w[:3], w[3:]
    n = (a - b) / (d + eng._gjk_elem[e][1] + eng._gjk_piece[p][1])
    return d, True, CoalAnswer(d, a - eng._gjk_elem[e][1] * n, b + eng._gjk_piece[p][1] * n, n)
