"""Distances between the robot's own collision elements, for the certified check and the planner.

The pairs checked are :meth:`splineopt.Robot.self_pairs` (different links, not an allowed pair).  Each pair
gets the same three answers as an element / obstacle pair of :class:`splineopt.geometry.proximity.ProximityEngine`:
a bounding-sphere lower bound, an exact signed distance (closed form for sphere / capsule pairs, coal's
GJK / EPA for other convex pairs, FCL for BVH meshes -- with the inside test of
:mod:`splineopt.containment` where a mesh is involved) and a certified separating-plane lower bound.

Relative speed.  The distance of two bodies does not change under a motion common to both, so only the
joints that move one of them and not the other count: in the frame of their last common ancestor, every
point of element ``a`` moves at most ``sum_j s_j r_{j,a}`` over the joints ``j`` that move ``a`` but not
``b``, and likewise for ``b``.  :attr:`SelfPairs.exclusive_a` / ``exclusive_b`` (n_pairs, dof) hold those
joint masks.
"""

from __future__ import annotations

import math
from typing import Any

import coal
import fcl
import numpy as np

from ..errors import CollisionBackendError
from .kernels import CoalAnswer, closest_points_of_segments, core_segment

__all__ = ["SelfPairs"]


class SelfPairs:
    """The self-collision pairs of one robot, evaluated at the robot's current placement.

    Parameters
    ----------
    engine : ProximityEngine
        Supplies the placed robot (``set_state``), the coal shapes of the elements and the support
        functions.  Call ``engine.set_state(q, t)`` before :meth:`lower_bounds` / :meth:`exact`.
    """

    def __init__(self, engine: Any) -> None:
        self.engine = engine
        robot = engine.robot
        self.robot = robot
        # the pair tables are the robot's (every engine of the robot has the same pairs): built once per robot
        t = robot.__dict__.get("_self_pair_tables")
        if t is None or t["elements"] is not robot.elements or t["allowed"] is not robot.allowed_pairs:
            t = robot._self_pair_tables = _tables(robot, engine.element_radius)
        self.pairs, self.n, self.a, self.b = t["pairs"], t["n"], t["a"], t["b"]
        self.radius_sum, self.exclusive_a, self.exclusive_b = t["radius_sum"], t["exclusive_a"], t["exclusive_b"]
        self.link_a, self.link_b = t["link_a"], t["link_b"]
        self._closed, self._coal, self._depth, self._solid = t["closed"], t["coal"], t["depth"], t["solid"]
        self._fcl_request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=False)
        self._fcl_signed = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        self.queries = 0

    # ------------------------------------------------------------------------------------------------
    def lower_bounds(self) -> np.ndarray:
        """Bounding-sphere lower bounds (n_pairs,) [m] at the current placement."""
        c = self.engine.element_centre
        diff = c[self.a] - c[self.b]
        return np.sqrt(np.einsum("ij,ij->i", diff, diff)) - self.radius_sum

    def speeds(self, radii: np.ndarray, s: np.ndarray) -> np.ndarray:
        """Relative speed bounds (n_pairs,) [m/s] for element speed radii ``radii`` (n_elements, dof) and
        joint speed bounds ``s`` (dof,)."""
        ra = radii[self.a] * self.exclusive_a
        rb = radii[self.b] * self.exclusive_b
        return ra @ s + rb @ s

    def exact(self, k: int) -> tuple[float, bool, Any]:
        """Signed distance of pair ``k`` now: ``(distance, depth_known, answer)`` (see the module docstring);
        ``answer.nearest_points`` are (on element a, on element b) [m], world frame."""
        eng = self.engine
        a, b = self.pairs[k]
        self.queries += 1
        if self._closed[k]:
            return self._closed_form(a, b)
        if self._coal[k]:
            ans = self._coal_exact(k)
            if ans is not None:
                return ans
        robot = eng.robot
        oa, ob = robot.placed_object(a), robot.placed_object(b)
        try:
            res = fcl.DistanceResult()
            d = float(fcl.distance(oa, ob, self._fcl_request, res))
        except Exception as exc:  # python-fcl raises plain RuntimeErrors: wrap, never leak
            raise CollisionBackendError(f"FCL failed for links {self.names(k)}: {exc}") from exc
        if not math.isfinite(d):
            raise CollisionBackendError(f"FCL returned a non-finite self-distance ({d}) for links {self.names(k)}")
        if d <= 0.0 and not self._depth[k]:
            return 0.0, False, res
        if d > 0.0 and self._solid[k] and self._nested(a, b):
            return 0.0, False, res
        if d <= 0.0:
            res = fcl.DistanceResult()
            d = float(fcl.distance(oa, ob, self._fcl_signed, res))
        return d, True, res

    def near(self, within: float, pairs: list[int] | None = None
             ) -> list[tuple[int, float, bool, np.ndarray, np.ndarray, np.ndarray]]:
        """The pairs whose distance may be below ``within`` [m] at the current placement, with their exact
        answer: ``(pair, distance, depth_known, point on a, point on b, unit normal from b to a)``; only
        among ``pairs`` (indices, ascending) when given -- the caller's guarantee that the others are at least
        ``within`` apart."""
        out = []
        lb = self.lower_bounds()
        ks = np.nonzero(lb < within)[0].tolist()
        if pairs is not None:
            keep = set(pairs)
            ks = [k for k in ks if k in keep]
        for k in ks:
            d, known, res = self.exact(k)
            if d >= within:
                continue
            pa, pb = (np.array(x, dtype=float) for x in res.nearest_points)
            if isinstance(res, CoalAnswer):
                v = res.normal
            else:
                v = pa - pb if d > 0 else pb - pa
            nv = float(np.linalg.norm(v))
            if not known or not nv > 1e-12:
                a, b = self.pairs[k]
                v = self.engine.element_centre[a] - self.engine.element_centre[b]
                nv = float(np.linalg.norm(v))
            n = v / nv if nv > 0.0 else np.full(3, np.nan)
            out.append((k, d, known, pa, pb, n))
        return out

    def min_distance(self) -> tuple[float, int]:
        """The smallest exact distance over the pairs at the current placement and its pair (-1: none)."""
        lb = self.lower_bounds()
        best, arg = math.inf, -1
        for k in np.argsort(lb).tolist():
            if lb[k] >= best:
                break
            d = self.exact(k)[0]
            if d < best:
                best, arg = d, k
        return best, arg

    def certified_lower(self, k: int, d: float, res: Any) -> float:
        """A guaranteed lower bound of the distance of a separated pair [m] (separating-plane bound along the
        witness direction for convex pairs, ``d`` for closed-form and BVH pairs)."""
        if self._closed[k] or not self._coal[k] or d <= 0.0:
            return d
        pa, pb = res.nearest_points
        v = np.subtract(pa, pb)
        nv = math.sqrt(float(v @ v))
        if not nv > 0.0:
            return 0.0
        a, b = self.pairs[k]
        n = v / nv
        eng = self.engine
        return min(d, eng.element_support_min(a, n) - eng.element_support_max(b, n))

    def names(self, k: int) -> tuple[str, str]:
        """The two links of pair ``k``."""
        a, b = self.pairs[k]
        return self.robot.elements[a].link, self.robot.elements[b].link

    # ------------------------------------------------------------------------------------------------
    def _pose(self, e: int) -> tuple[np.ndarray, np.ndarray]:
        M = self.engine._oMf[self.engine._frames[e]]
        return np.asarray(M.rotation), np.asarray(M.translation)

    def _closed_form(self, a: int, b: int) -> tuple[float, bool, Any]:
        eng = self.engine
        Ra, ca = self._pose(a)
        Rb, cb = self._pose(b)
        a0, a1, ra = core_segment(eng._elem_fcl[a][0], Ra, ca)
        b0, b1, rb = core_segment(eng._elem_fcl[b][0], Rb, cb)
        pa, pb = closest_points_of_segments(a0, a1, b0, b1)
        v = np.subtract(pa, pb)
        length = float(np.linalg.norm(v))
        if length > 1e-15:
            n = v / length
        else:
            c = eng.element_centre[a] - eng.element_centre[b]
            nc = float(np.linalg.norm(c))
            n = c / nc if nc > 1e-15 else np.array([0.0, 0.0, 1.0])
        d = length - ra - rb
        return d, True, CoalAnswer(d, np.asarray(pa) - ra * n, np.asarray(pb) + rb * n, n)

    def _coal_exact(self, k: int) -> tuple[float, bool, Any] | None:
        """coal's answer for pair ``k`` (a new GJK solver per query, as the engine's); None if unusable."""
        eng = self.engine
        a, b = self.pairs[k]
        ga, gb = eng.coal_element(a), eng.coal_element(b)
        r = eng._coal_result
        try:
            r.clear()
            d = coal.distance(ga, eng.element_transform(a), gb, eng.element_transform(b), eng.coal_request, r)
            pa = r.getNearestPoint1()  # copies
            pb = r.getNearestPoint2()
            n = -r.normal  # a copy (r.normal is a view of the reused result)
        except Exception as exc:  # coal raises its own exception types: wrap, never leak
            raise CollisionBackendError(f"coal failed for links {self.names(k)}: {exc}") from exc
        return _usable(float(d), pa, pb, n)

    def _nested(self, a: int, b: int) -> bool:
        """Whether one element lies inside the other's mesh solid (surfaces apart)."""
        eng = self.engine
        Ra, ca = self._pose(a)
        Rb, cb = self._pose(b)
        for (Ro, co, solid), (Ri, ci, reps) in (
            ((Rb, cb, eng._elem_solid[b]), (Ra, ca, eng._elem_reps[a])),
            ((Ra, ca, eng._elem_solid[a]), (Rb, cb, eng._elem_reps[b])),
        ):
            if solid is None:
                continue
            for x in reps:
                if solid.contains(Ro.T @ (Ri @ x + ci - co)):
                    return True
        return False


def _usable(d: float, pa: np.ndarray, pb: np.ndarray, n: np.ndarray) -> tuple[float, bool, Any] | None:
    """``(d, True, CoalAnswer)`` for a usable coal answer; None for a non-finite distance, witness point or
    normal, or witness points not ``|d|`` apart (FCL answers instead)."""
    a0, a1, a2 = pa.tolist()
    b0, b1, b2 = pb.tolist()
    x, y, z = a0 - b0, a1 - b1, a2 - b2
    u, v, w = n.tolist()
    gap = math.sqrt(x * x + y * y + z * z)
    if not (math.isfinite(d) and math.isfinite(gap) and math.isfinite(u * u + v * v + w * w)
            and abs(gap - abs(d)) <= 1e-6 + 1e-4 * abs(d)):
        return None
    return d, True, CoalAnswer(d, pa, pb, n)


def _tables(robot: Any, radii: np.ndarray) -> dict[str, Any]:
    """The self-pair tables of ``robot`` (read-only for every :class:`SelfPairs` of the robot): the pairs,
    their element indices, radius sums and exclusive joint masks, links and pair kinds."""
    pairs = robot.self_pairs()
    n = len(pairs)
    a = np.array([x for x, _ in pairs], dtype=int)
    b = np.array([y for _, y in pairs], dtype=int)
    moved = robot.element_moved_by
    kinds = [type(x.geometry).__name__ for x in robot.elements]
    closed = {"Sphere", "Capsule"}
    coalable = {"Box", "Sphere", "Capsule", "Cylinder", "Convex"}
    out = dict(
        elements=robot.elements, allowed=robot.allowed_pairs, pairs=pairs, n=n, a=a, b=b,
        radius_sum=radii[a] + radii[b] if n else np.zeros(0),
        exclusive_a=moved[a] & ~moved[b] if n else np.zeros((0, robot.dof), bool),
        exclusive_b=moved[b] & ~moved[a] if n else np.zeros((0, robot.dof), bool),
        link_a=[int(robot.element_link[x]) for x in a], link_b=[int(robot.element_link[y]) for y in b],
        closed=[kinds[x] in closed and kinds[y] in closed for x, y in pairs],
        coal=[kinds[x] in coalable and kinds[y] in coalable for x, y in pairs],
        depth=[robot.elements[x].depth_known and robot.elements[y].depth_known for x, y in pairs],
        solid=[robot.elements[x].solid is not None or robot.elements[y].solid is not None for x, y in pairs])
    return out
