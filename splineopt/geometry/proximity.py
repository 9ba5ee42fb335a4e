"""The distance engine between a robot's collision elements and a scene's obstacle pieces (coal and
python-fcl), cached per (robot, scene) by the scene.

Every pair (collision element, obstacle piece) first gets a cheap lower bound from bounding spheres
(``|c_e - c_o| - r_e - r_o``); exact queries are made in the order of these bounds and stop as soon as the
bound exceeds the best distance found, so far-away pairs cost no query.  The minimum queries
(:meth:`ProximityEngine.clearance`, :meth:`ProximityEngine.min_over`) also bound the element's sphere
against a polytope around each convex piece of a static scene (its 26-DOP and hull facets,
:meth:`ProximityEngine.tight_bounds`), which rules out most penetrating and near pairs too; the certified
sweep uses the sphere bounds only.  Either way the minimum is that of all pairs, to the backend's tolerance.

Backends:

- sphere / capsule pairs: closed form (the distance of the core segments minus the radii), signed;
- other convex pairs (boxes, cylinders, convex hulls): ``coal``'s GJK / EPA on equal shapes
  (:func:`coal_geometry`, tolerance ``COAL_GJK_TOLERANCE``), signed; one ``coal.distance`` per query (a
  fresh solver, so that an answer never depends on the queries before it).  python-fcl 0.7's GJK can over-estimate
  such distances (by up to 40 % in some poses), so it only answers where coal's answer is unusable
  (non-finite, or witness points not ``|d|`` apart; counted in ``ProximityEngine.coal_fallbacks``);
  with ``coal_primary = False`` FCL answers first and coal replaces every answer that fails the
  consistency tests of :meth:`ProximityEngine._consistent` (tolerance ``FCL_ABS_TOL + FCL_REL_TOL d``);
- pairs with a BVH mesh: python-fcl.  A BVH gives no penetration depth: an overlapping pair is reported
  with ``distance = 0.0`` and ``depth_known = False`` ("in collision, depth unknown", the true signed
  distance is <= 0), and :func:`splineopt.check` treats it as a violation whatever the margin.  A BVH is a
  surface, so a separated answer is followed by an inside test (:mod:`splineopt.geometry.containment`): a
  body inside the solid a mesh bounds (or a mesh inside a robot link kept as a mesh) is in collision with
  depth unknown.

:func:`splineopt.check` certifies with a separating-plane lower bound along the answer's witness direction
(:meth:`ProximityEngine.certified_lower`), never with a GJK number as it is.  Answers with a NaN distance or
witness point raise :class:`splineopt.CollisionBackendError` and are never used.  The broadphase method of
:func:`splineopt.clearance` reports FCL's values without the inside test.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from typing import Any

import coal
import fcl
import numpy as np
from scipy.spatial import ConvexHull

from ..errors import CollisionBackendError, InputError
from . import gjk_pairs, pointcloud
from .kernels import (
    CoalAnswer,
    closest_points_of_segments,
    core_segment,
    cylinder_axis,
    enclosing_facets,
    representatives,
    support,
)
from .obstacles import Scene
from .robot import Robot
from .self_collision import SelfPairs

logger = logging.getLogger(__name__)

__all__ = ["Proximity", "ProximityEngine", "engine_for", "coal_geometry"]


@dataclass(frozen=True)
class Proximity:
    """The closest pair between one robot link and one obstacle, in the world frame.

    Attributes
    ----------
    link : str
        The robot link.
    obstacle : str
        The obstacle's name.
    distance : float
        Signed distance [m]: > 0 apart, < 0 penetration depth (when ``depth_known``).  For a penetrating
        pair with ``depth_known = False`` it is 0.0, an upper bound of the unknown signed distance.
    point_robot, point_obstacle : ndarray, shape (3,)
        Witness points on the link and on the obstacle [m].
    normal : ndarray, shape (3,)
        Unit vector along which moving the link away from the obstacle increases the distance.
    depth_known : bool
        False for a penetration whose depth FCL cannot compute (a BVH mesh is involved).
    """

    link: str
    obstacle: str
    distance: float
    point_robot: np.ndarray = field(repr=False)
    point_obstacle: np.ndarray = field(repr=False)
    normal: np.ndarray = field(repr=False)
    depth_known: bool = True

    @property
    def in_collision(self) -> bool:
        """Whether the link touches or penetrates the obstacle."""
        return self.distance <= 0.0

#: Shapes with a coal equivalent (:func:`coal_geometry`); BVH meshes stay with FCL.
_COAL_KINDS = frozenset({"Box", "Sphere", "Capsule", "Cylinder", "Convex"})
#: An FCL GJK answer ``d`` [m] is accepted when its witness points are ``d`` apart and the separating-plane
#: bound is not below ``d``, both within ``FCL_ABS_TOL + FCL_REL_TOL * d`` [m] (see the module docstring).
FCL_ABS_TOL, FCL_REL_TOL = 1e-6, 1e-4
#: coal's GJK / EPA tolerance (coal's default is 1e-6).
COAL_GJK_TOLERANCE = 1e-9
#: Whether coal is the primary backend of convex pairs FCL solves by GJK (see the module docstring).
COAL_PRIMARY = True
#: The kinds of an element / piece pair: coal's GJK / EPA (FCL as fallback), closed form, point cloud, FCL only.
_GJK, _CLOSED, _CLOUD, _FCL = 0, 1, 2, 3
#: min_over tightens the sphere bounds of the remaining candidates by the pieces' facets (see
#: :meth:`ProximityEngine.tight_bounds`) when more than this many are left after the first exact query.
TIGHTEN_ABOVE = 1


def coal_geometry(geom: Any, points: np.ndarray, inflation: float) -> Any:
    """The coal shape equal to the python-fcl shape ``geom``; None for a BVH mesh (FCL only).

    Primitives get the same dimensions (``fcl.Box.side``, ``radius``, ``lz``: coal uses the same full-length
    convention for cylinders and capsules); an ``fcl.Convex`` becomes the convex hull of ``points`` (m, 3)
    [m], the hull vertices it was built from (``inflation`` is then 0).
    """
    if isinstance(geom, fcl.Box):
        return coal.Box(*(float(s) for s in geom.side))
    if isinstance(geom, fcl.Sphere):
        return coal.Sphere(float(geom.radius))
    if isinstance(geom, fcl.Capsule):
        return coal.Capsule(float(geom.radius), float(geom.lz))
    if isinstance(geom, fcl.Cylinder):
        return coal.Cylinder(float(geom.radius), float(geom.lz))
    if isinstance(geom, fcl.Convex):
        if inflation != 0.0:
            raise CollisionBackendError(f"a convex hull with inflation {inflation} has no coal equivalent")
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        hull = ConvexHull(pts)
        verts = coal.StdVec_Vec3s()
        for x in pts:
            verts.append(x)
        tris = coal.StdVec_Triangle()
        for (a, b, c), eq in zip(hull.simplices, hull.equations):
            if np.cross(pts[b] - pts[a], pts[c] - pts[a]) @ eq[:3] < 0.0:  # outward orientation
                b, c = c, b
            tris.append(coal.Triangle(int(a), int(b), int(c)))
        return coal.Convex(verts, tris)
    return None


def _robot_rows(robot: Robot) -> dict[str, Any]:
    """The per-element data every :class:`ProximityEngine` of ``robot`` reads (kinds, vertex sets, cylinder
    axes, FCL shapes, solids), built once per robot and kept on it: a robot's elements never change after it
    is built, so an engine for a new scene only adds its pieces.  Read-only for the engines."""
    rows = robot.__dict__.get("_engine_rows")
    if rows is None or rows["elements"] is not robot.elements:
        els = robot.elements
        rows = robot._engine_rows = dict(
            elements=els, depth=np.array([e.depth_known for e in els], dtype=bool),
            kind=[type(x.geometry).__name__ for x in els], convex=[x.kind != "mesh" for x in els],
            points=[(np.ascontiguousarray(x.points), x.inflation) for x in els],
            # the same as float64 vertex arrays (n, 3) with float inflations: the compiled paths' copies
            vertex_sets=[(np.ascontiguousarray(x.points, dtype=np.float64).reshape(-1, 3), float(x.inflation))
                         for x in els],
            cyl=[cylinder_axis(x.geometry) for x in els],
            fcl=[(x.geometry, np.asarray(x.points, float), x.inflation) for x in els],
            coal=[type(x.geometry).__name__ in _COAL_KINDS for x in els], solid=[x.solid for x in els])
    return rows


class ProximityEngine:
    """Cached per (robot, scene) distance machinery; the unchecked hot path of the public queries.

    Parameters
    ----------
    robot : Robot
    scene : Scene
    """

    def __init__(self, robot: Robot, scene: Scene) -> None:
        self.robot, self.scene = robot, scene
        # unsigned first: FCL solves sphere / capsule / box pairs in closed form there, while its signed
        # query always runs GJK/EPA (errors up to ~1e-4 m); the signed query is only made for a
        # depth-known pair that the unsigned one finds in collision
        self.request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=False)
        self.signed_request = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
        pieces = []  # (obstacle index, fcl object, local centre, radius, depth_known)
        for i, o in enumerate(scene.obstacles):
            for k, obj in enumerate(o.objects):
                pieces.append((i, obj, o.piece_centres[k], float(o.piece_radii[k]), o.depth_known))
        self.piece_obstacle = np.array([p[0] for p in pieces], dtype=int)
        self.piece_objects = [p[1] for p in pieces]
        self._piece_local = np.array([p[2] for p in pieces]).reshape(-1, 3)
        self.piece_radius = np.array([p[3] for p in pieces])
        self.piece_centre = np.zeros((len(pieces), 3))
        self.n_elements = len(robot.elements)
        self.n_pieces = len(pieces)
        self.element_radius = robot.sphere_radii
        self.element_centre = np.zeros((self.n_elements, 3))
        rp = _robot_rows(robot)  # the robot's own per-element data, shared by every engine of the robot
        elem_depth = rp["depth"]
        piece_depth = np.array([p[4] for p in pieces], dtype=bool)
        self.depth_known = elem_depth[:, None] & piece_depth[None, :]
        self.radius_sum = self.element_radius[:, None] + self.piece_radius[None, :]
        self._radius_sum_rows = self.radius_sum.tolist()  # the fast clearance path's sphere check
        self.piece_speed = np.array([scene.obstacles[i].speed_bound for i in self.piece_obstacle])
        self._depth_rows = self.depth_known.tolist()
        # closed-form pairs in FCL's unsigned query, and convex pairs (plane bound applies)
        closed = {"Sphere", "Capsule"}
        e_kind = rp["kind"]
        p_kind = [type(o.pieces[k]).__name__ for o in scene.obstacles for k in range(len(o.pieces))]
        self._exact_rows = [[a in closed and b in closed for b in p_kind] for a in e_kind]
        e_convex = rp["convex"]
        p_convex = [o.kind != "mesh" for o in scene.obstacles for _ in o.pieces]
        self._convex_rows = [[a and b for b in p_convex] for a in e_convex]
        self._piece_points = [
            (np.ascontiguousarray(o.piece_points[k]), o.piece_inflations[k])
            for o in scene.obstacles
            for k in range(len(o.pieces))
        ]
        self._piece_pose = [(lambda o=o: o.current_pose) for o in scene.obstacles for _ in o.pieces]
        self._elem_points = rp["points"]
        self._elem_vertex_sets = rp["vertex_sets"]
        self._frames = robot.element_frames
        self._oMf = robot.data.oMf
        self._robot_objects = robot._objects
        self._placed = [False] * self.n_elements
        # coal: the second opinion (or the primary answer, see ``coal_primary``) for convex pairs that FCL
        # solves by GJK; shapes are built on first use, transforms at query time
        self._elem_cyl = rp["cyl"]
        self._piece_cyl = [cylinder_axis(g) for o in scene.obstacles for g in o.pieces]
        self._elem_fcl = rp["fcl"]
        self._piece_fcl = [(g, o.piece_points[k], o.piece_inflations[k]) for o in scene.obstacles
                           for k, g in enumerate(o.pieces)]
        # the robot's coal shapes are the robot's: every engine (one per scene) shares them
        if getattr(robot, "coal_shapes", None) is None or len(robot.coal_shapes) != self.n_elements:
            robot.coal_shapes = [None] * self.n_elements
        self._coal_elem: list[Any] = robot.coal_shapes
        self._coal_piece: list[Any] = [None] * len(pieces)
        # (pose array, coal.Transform3s, coal shape) per piece, rebuilt when the pose array is replaced
        self._coal_piece_tf: list[Any] = [None] * len(pieces)
        self._piece_obs = [scene.obstacles[i] for i in self.piece_obstacle]
        e_coal = rp["coal"]
        p_coal = [type(g).__name__ in _COAL_KINDS for o in scene.obstacles for g in o.pieces]
        self._gjk_rows = [[a and b and not c for b, c in zip(p_coal, row)] for a, row in zip(e_coal, self._exact_rows)]
        self.coal_request = coal.DistanceRequest()
        self.coal_request.gjk_tolerance = COAL_GJK_TOLERANCE
        self.coal_request.epa_tolerance = COAL_GJK_TOLERANCE
        # one dispatch per pair for exact(): point cloud, else closed form, else coal (GJK), else FCL
        p_cloud = [getattr(o, "cloud", None) is not None for o in scene.obstacles for _ in o.pieces]
        self._kind_rows = [
            [_CLOUD if c else _CLOSED if x else _GJK if g else _FCL for c, x, g in zip(p_cloud, xr, gr)]
            for xr, gr in zip(self._exact_rows, self._gjk_rows)]
        # coal queries: one result object, cleared before each query (its numbers are copied out), and the
        # elements' coal transforms, built once per robot placement (Robot.placements)
        self._coal_result = coal.DistanceResult()
        self._elem_tf: list[Any] = [None] * self.n_elements
        self._elem_tf_at = [-1] * self.n_elements
        # facets of the convex pieces for the tighter bounds of min_over (tight_bounds), built on first use
        self._facets: Any = None
        self._facets_epoch = 0
        self._tight_at = -1
        self._tight_epoch = -1
        self._tight: np.ndarray | None = None
        self._placed_at = [-1] * self.n_elements
        self.coal_primary = COAL_PRIMARY
        self.queries = 0
        self.coal_queries = 0
        self.gjk_queries = 0  # answered by the compiled GJK (splineopt.geometry.gjk_pairs)
        self._fast_rows: Any = None  # per pair: whether it answers first (built on first use; False: never)
        self.second_opinions = 0
        self.coal_fallbacks = 0
        # inside tests of BVH meshes (see splineopt.containment): the solids, and one point per connected
        # component of every element / piece in its own frame
        self._elem_solid = rp["solid"]
        self._piece_solid = [o.solids[k] for o in scene.obstacles for k in range(len(o.pieces))]
        reps = getattr(robot, "_element_reps", None)  # the robot's own: every engine of the robot shares them
        if reps is None or len(reps) != self.n_elements:
            reps = robot._element_reps = [representatives(x.solid, x.points) for x in robot.elements]
        self._elem_reps = reps
        self._piece_reps = [representatives(o.solids[k], o.piece_points[k]) for o in scene.obstacles
                            for k in range(len(o.pieces))]
        self._solid_rows = [[a is not None or b is not None for b in self._piece_solid] for a in self._elem_solid]
        self.containment_tests = 0
        self._self_pairs: SelfPairs | None = None
        # the arrays of the sweeps' compiled paths (robot and scene only), kept for later sweeps
        self._sweep_arrays: dict[Any, Any] = {}
        self._link_elements: list[np.ndarray] | None = None  # element indices per collision link
        self._link_element_lists: list[list[int]] = []  # the same, as lists
        # point-cloud pieces (splineopt.geometry.pointcloud answers their pairs); their frame counters
        self._clouds = [getattr(o, "cloud", None) for o in scene.obstacles for _ in o.pieces]
        self._cloud_frames = [None if c is None else c.frame for c in self._clouds]
        self._has_clouds = any(c is not None for c in self._clouds)
        self._versions: tuple[int, ...] = ()
        self._piece_obstacle_list = self.piece_obstacle.tolist()
        self._piece_local_list = self._piece_local.tolist()
        self._update_pieces(0.0, force=True)

    def _update_pieces(self, t: float, force: bool = False) -> None:
        """Place the pieces at time ``t``: moving obstacles always, static ones when their
        :attr:`Obstacle.version` changed since the last placement (whoever moved them)."""
        scene = self.scene
        if scene.moving:
            scene.place(t)
        elif not force:
            versions = scene.versions()
            if versions == self._versions:
                return
        self._versions = scene.versions()
        self._facets_epoch += 1
        if self._has_clouds:
            pointcloud.refresh(self)  # new points (Scene.set_points) change a cloud's bounding sphere
        obstacles, centre = scene.obstacles, self.piece_centre
        for k, (i, (x, y, z)) in enumerate(zip(self._piece_obstacle_list, self._piece_local_list)):
            (a, b, c, u), (d, e, f, v), (g, h, j, w), _ = obstacles[i].current_pose.tolist()
            centre[k] = (a * x + b * y + c * z + u, d * x + e * y + f * z + v, g * x + h * y + j * z + w)

    def set_state(self, q: np.ndarray, t: float) -> np.ndarray:
        """Place robot (q, unchecked) and scene (t); return the sphere lower bounds (n_elements, n_pieces)."""
        self.robot.place(q)
        self.robot.sphere_centres(self.element_centre)
        self._update_pieces(t)
        diff = self.element_centre[:, None, :] - self.piece_centre[None, :, :]
        return np.sqrt(np.einsum("ijk,ijk->ij", diff, diff)) - self.radius_sum

    def exact(self, e: int, p: int) -> tuple[float, bool, Any]:
        """Exact distance of element ``e`` and piece ``p`` at the current state.

        Returns ``(distance, depth_known, answer)`` with ``answer`` an ``fcl.DistanceResult`` or, when coal
        answered, a :class:`CoalAnswer` (both carry ``nearest_points``); see the module docstring for
        unknown depth and for when coal answers.  Point-cloud pieces: :func:`splineopt.geometry.pointcloud.exact`.
        """
        kind = self._kind_rows[e][p]
        if kind == _GJK:
            if self.coal_primary:
                if self._gjk_first(e, p):
                    ans = gjk_pairs.exact(self, e, p)
                    if ans is not None:
                        return ans
                ans = self._coal_exact(e, p)
                if ans is not None:
                    return ans
                return self._fcl_exact(e, p, False)  # coal's answer was unusable: FCL's, as it is
            return self._fcl_exact(e, p, True)
        if kind == _CLOSED:
            return self._closed_form(e, p)
        if kind == _CLOUD:
            return pointcloud.exact(self, e, p, self._clouds[p])
        return self._fcl_exact(e, p, False)

    def _gjk_first(self, e: int, p: int) -> bool:
        """Whether the compiled GJK answers pair ``(e, p)`` first (:mod:`.gjk_pairs`; its rows built on first use)."""
        fast = self._fast_rows
        if fast is None:
            fast = self._fast_rows = gjk_pairs.rows(self, _GJK) or False
        return bool(fast) and fast[e][p]

    def _fcl_exact(self, e: int, p: int, gjk: bool) -> tuple[float, bool, Any]:
        """FCL's answer for pair ``(e, p)``; ``gjk``: a convex pair whose answer coal checks (second opinion)."""
        robot = self.robot
        if self._placed_at[e] != robot.placements:
            robot.placed_object(e)
            self._placed_at[e] = robot.placements
        try:
            res = fcl.DistanceResult()
            d = fcl.distance(self._robot_objects[e], self.piece_objects[p], self.request, res)
            self.queries += 1
            if d <= 0.0:
                if not self._depth_rows[e][p]:
                    return 0.0, False, res
                if gjk:  # FCL's EPA depth is approximate: coal's is the answer
                    self.second_opinions += 1
                    ans = self._coal_exact(e, p)
                    if ans is not None:
                        return ans
                res = fcl.DistanceResult()
                d = fcl.distance(self._robot_objects[e], self.piece_objects[p], self.signed_request, res)
                self.queries += 1
            elif self._solid_rows[e][p] and self._nested(e, p):
                return 0.0, False, res
        except Exception as exc:  # python-fcl raises plain RuntimeErrors and friends: wrap, never leak
            raise CollisionBackendError(
                f"FCL failed for link {self.robot.elements[e].link!r} and obstacle "
                f"{self.scene.names[self.piece_obstacle[p]]!r}: {exc}") from exc
        if not math.isfinite(d):
            raise CollisionBackendError(
                f"FCL returned a non-finite distance ({d}) for link {self.robot.elements[e].link!r} and "
                f"obstacle {self.scene.names[self.piece_obstacle[p]]!r}"
            )
        d = float(d)
        if gjk and d > 0.0 and not self._consistent(e, p, d, res):
            self.second_opinions += 1
            ans = self._coal_exact(e, p)
            if ans is not None:
                return ans
        return d, True, res

    def _nested(self, e: int, p: int) -> bool:
        """Whether element ``e`` lies inside the solid of mesh piece ``p`` or the other way round, for a pair
        whose surfaces are apart (one point per connected component decides, see splineopt.containment)."""
        self.containment_tests += 1
        M = self._oMf[self._frames[e]]
        Re, ce = np.asarray(M.rotation), np.asarray(M.translation)
        H = self._piece_pose[p]()
        Rp, cp = H[:3, :3], H[:3, 3]
        solid = self._piece_solid[p]
        if solid is not None:
            for x in self._elem_reps[e]:
                if solid.contains(Rp.T @ (Re @ x + ce - cp)):
                    return True
        solid = self._elem_solid[e]
        if solid is not None:
            for x in self._piece_reps[p]:
                if solid.contains(Re.T @ (Rp @ x + cp - ce)):
                    return True
        return False

    def _consistent(self, e: int, p: int, d: float, res: Any) -> bool:
        """Whether FCL's GJK answer ``d > 0`` [m] of a convex pair is self-consistent.

        Consistent means: the witness points are ``d`` apart and the separating-plane bound along their
        direction is not below ``d``, both within ``FCL_ABS_TOL + FCL_REL_TOL * d``.  A GJK that stopped
        early or drifted (python-fcl 0.7, see the module docstring) fails one of the two.
        """
        pr, po = res.nearest_points
        v = np.subtract(pr, po)
        w = math.sqrt(float(v @ v))
        tol = FCL_ABS_TOL + FCL_REL_TOL * d
        if not (abs(w - d) <= tol and w > 0.0):  # also catches NaN witness points
            return False
        return self._plane_gap(e, p, v / w) >= d - tol

    def _plane_gap(self, e: int, p: int, n: np.ndarray) -> float:
        """``min_{x in element} n.x - max_{y in piece} n.y`` [m] for a unit ``n`` (3,): a distance lower bound.

        Evaluated with exact support functions (vertex sets plus inflation; cylinders in closed form).
        """
        H = self._piece_pose[p]()
        pts_o, infl_o = self._piece_points[p]
        hi = float(n @ H[:3, 3]) + support(n @ H[:3, :3], pts_o, infl_o, self._piece_cyl[p])
        return self.element_support_min(e, n) - hi

    def element_support_min(self, e: int, n: np.ndarray) -> float:
        """``min_{x in element e} n.x`` [m] at the current placement, for a unit ``n`` (3,)."""
        M = self._oMf[self._frames[e]]
        pts_e, infl_e = self._elem_points[e]
        return float(n @ M.translation) - support(-(n @ M.rotation), pts_e, infl_e, self._elem_cyl[e])

    def element_support_max(self, e: int, n: np.ndarray) -> float:
        """``max_{x in element e} n.x`` [m] at the current placement, for a unit ``n`` (3,)."""
        M = self._oMf[self._frames[e]]
        pts_e, infl_e = self._elem_points[e]
        return float(n @ M.translation) + support(n @ M.rotation, pts_e, infl_e, self._elem_cyl[e])

    def coal_element(self, e: int) -> Any:
        """The coal shape of element ``e`` (built on first use)."""
        ge = self._coal_elem[e]
        if ge is None:
            ge = self._coal_elem[e] = coal_geometry(*self._elem_fcl[e])
        return ge

    @property
    def self_pairs(self) -> SelfPairs:
        """The robot's self-collision pairs on this engine's placement (built on first use)."""
        sp = self._self_pairs
        if sp is None:
            sp = self._self_pairs = SelfPairs(self)
        return sp

    def _closed_form(self, e: int, p: int) -> tuple[float, bool, Any]:
        """Signed distance of a sphere/capsule pair in closed form: the distance of the two core segments
        (points for spheres) minus both radii, with witness points and normal (never FCL's query: its signed
        answer for a penetrating sphere-capsule pair was measured positive)."""
        M = self._oMf[self._frames[e]]
        a0, a1, ra = core_segment(self._elem_fcl[e][0], M.rotation, M.translation)
        H = self._piece_pose[p]()
        b0, b1, rb = core_segment(self._piece_fcl[p][0], H[:3, :3], H[:3, 3])
        pa, pb = closest_points_of_segments(a0, a1, b0, b1)
        v = [x - y for x, y in zip(pa, pb)]
        length = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        self.queries += 1
        if length > 1e-15:
            n = [x / length for x in v]
        else:  # the core segments meet: any unit direction normal to them separates as well as another
            c = self.element_centre[e] - self.piece_centre[p]
            nc = float(np.linalg.norm(c))
            n = (c / nc).tolist() if nc > 1e-15 else [0.0, 0.0, 1.0]
        d = length - ra - rb
        pr = np.array([x - ra * k for x, k in zip(pa, n)])
        po = np.array([x + rb * k for x, k in zip(pb, n)])
        return d, True, CoalAnswer(d, pr, po, np.array(n))

    def _coal_exact(self, e: int, p: int, answer: bool = True) -> Any:
        """coal's signed distance of convex pair ``(e, p)`` now: ``(d, True, CoalAnswer)`` (with ``answer``
        False the distance alone), None if unusable.

        Unusable: a non-finite distance, witness point or normal, or witness points not ``|d|`` apart
        (counted in ``coal_fallbacks``; the caller then uses FCL's answer).

        Every query runs ``coal.distance`` (a new GJK solver each time): coal's reusable ``ComputeDistance``
        functors -- what ``pinocchio.computeDistance`` runs -- keep solver state between calls, and their
        answers then depend on the earlier queries (by up to the GJK tolerance, seen 1.3e-9 m for a convex
        link and a cylinder).
        """
        H = self._piece_obs[p].current_pose
        cached = self._coal_piece_tf[p]
        if cached is None or cached[0] is not H:  # poses are replaced, never mutated: identity tells
            gp = self._coal_piece[p]
            if gp is None:
                gp = self._coal_piece[p] = coal_geometry(*self._piece_fcl[p])
            cached = self._coal_piece_tf[p] = (H, coal.Transform3s(H[:3, :3], H[:3, 3]), gp)
        ge = self._coal_elem[e]
        if ge is None:
            ge = self.coal_element(e)
        if self._elem_tf_at[e] == self.robot.placements:
            tf = self._elem_tf[e]
        else:
            tf = self.element_transform(e)
        r = self._coal_result
        try:
            r.clear()
            d = coal.distance(ge, tf, cached[2], cached[1], self.coal_request, r)
            pr = r.getNearestPoint1()  # copies
            po = r.getNearestPoint2()
            n = -r.normal  # a copy (r.normal is a view of the reused result)
        except Exception as exc:  # coal raises its own exception types: wrap, never leak
            raise CollisionBackendError(
                f"coal failed for link {self.robot.elements[e].link!r} and obstacle "
                f"{self.scene.names[self.piece_obstacle[p]]!r}: {exc}") from exc
        self.queries += 1
        self.coal_queries += 1
        d = float(d)
        a0, a1, a2 = pr.tolist()
        b0, b1, b2 = po.tolist()
        x, y, z = a0 - b0, a1 - b1, a2 - b2  # plain floats: overflow gives inf quietly, no numpy warning
        a, b, c = n.tolist()
        gap = math.sqrt(x * x + y * y + z * z)
        # x - x == 0.0: finite (NaN and inf fail)
        if not (d - d == 0.0 and gap - gap == 0.0 and a * a + b * b + c * c < math.inf
                and abs(gap - abs(d)) <= FCL_ABS_TOL + FCL_REL_TOL * abs(d)):
            # seen for a sphere centred on a box face (NaN witness points): FCL answers instead
            self.coal_fallbacks += 1
            logger.debug("coal answer unusable (d=%s, witness gap %s): FCL answers", d, gap)
            return None
        return (d, True, CoalAnswer(d, pr, po, n)) if answer else d

    def element_transform(self, e: int) -> Any:
        """The ``coal.Transform3s`` of element ``e`` at the robot's current placement (built once per placement)."""
        at = self.robot.placements
        if self._elem_tf_at[e] != at:
            self._elem_tf[e] = coal.Transform3s(self._oMf[self._frames[e]])
            self._elem_tf_at[e] = at
        return self._elem_tf[e]

    def certified_lower(self, e: int, p: int, d: float, res: Any) -> float:
        """A guaranteed lower bound of the distance of a separated convex pair [m].

        A GJK answer (FCL's or coal's) may over-estimate a distance by its tolerance.  A separating-plane
        bound is exact arithmetic: with ``n`` the unit direction of the witness points (obstacle to robot),
        ``min_{x in robot} n.x - max_{y in obstacle} n.y`` bounds the distance below, evaluated with the
        support functions of the shapes (vertex sets plus inflation, cylinders in closed form).  Pairs FCL
        solves in closed form (spheres and capsules) return ``d``; BVH pieces (non-convex) return ``d`` too
        (no plane bound exists).  Point-cloud pieces: :func:`splineopt.geometry.pointcloud.certified_lower`.
        """
        cloud = self._clouds[p]
        if cloud is not None:
            return pointcloud.certified_lower(self, e, p, d, res, cloud)
        if self._exact_rows[e][p] or not self._convex_rows[e][p] or d <= 0.0:
            return d
        n = self._witness_normal(res)
        return 0.0 if n is None else min(d, self._plane_gap(e, p, n))

    def plane_normal(self, e: int, p: int, d: float, res: Any) -> np.ndarray | None:
        """The unit normal (3,) along which :meth:`certified_lower` bounds the gap of pair ``(e, p)`` from
        the :meth:`exact` answer ``(d, res)``; None where it does not use a plane (closed form, BVH or
        point-cloud pieces, contact, degenerate witness points)."""
        if self._clouds[p] is not None or self._exact_rows[e][p] or not self._convex_rows[e][p] or d <= 0.0:
            return None
        return self._witness_normal(res)

    @staticmethod
    def _witness_normal(res: Any) -> np.ndarray | None:
        """The unit direction from the obstacle's witness point to the robot's, None if they coincide."""
        pr, po = res.nearest_points
        v = np.subtract(pr, po)
        nv = math.sqrt(float(v @ v))
        return v / nv if nv > 0.0 else None

    def proximity(self, e: int, p: int, d: float, known: bool, res: Any) -> Proximity:
        """Build the :class:`Proximity` of a pair from an :meth:`exact` answer (validating witnesses)."""
        link = self.robot.elements[e].link
        obstacle = self.scene.names[self.piece_obstacle[p]]
        if known and isinstance(res, CoalAnswer):  # the common case, in plain floats
            pr, po = res.nearest_points
            a, b, c = res.normal.tolist()
            nv = math.sqrt(a * a + b * b + c * c)
            if (nv >= 1e-9 * max(1.0, abs(d)) and nv >= 1e-12 and nv < math.inf
                    and math.isfinite(sum(pr.tolist()) + sum(po.tolist()))):
                return Proximity(link, obstacle, d, np.array(pr, dtype=float), np.array(po, dtype=float),
                                 np.array([a / nv, b / nv, c / nv]), known)
        pr, po = (np.array(x, dtype=float) for x in res.nearest_points)
        if not (np.all(np.isfinite(pr)) and np.all(np.isfinite(po))):
            raise CollisionBackendError(
                f"FCL returned non-finite witness points for link {link!r} and obstacle {obstacle!r}"
            )
        v = pr - po if d > 0 else po - pr
        if isinstance(res, CoalAnswer):  # coal's normal is defined at contact and in penetration too
            v = res.normal
        nv = float(np.linalg.norm(v))
        if not known or nv < 1e-9 * max(1.0, abs(d)) or nv < 1e-12:
            v = self.element_centre[e] - self.piece_centre[p]
            nv = float(np.linalg.norm(v))
        if nv == 0.0 or not np.isfinite(nv):
            raise CollisionBackendError(f"no separation direction for link {link!r} and obstacle {obstacle!r}")
        return Proximity(link, obstacle, d, pr, po, v / nv, known)

    # ------------------------------------------------------------------------------------------------
    def link_proximities(self, q: np.ndarray, t: float, within: float = math.inf,
                         links: list[int] | None = None) -> list[Proximity]:
        """The closest pair of every collision link at (q, t) (unchecked); with ``within`` [m] only the links
        whose bounding spheres come closer than that (the others cannot be within it); with ``links`` only
        those collision links (indices into ``robot.collision_links``)."""
        lb = self.set_state(q, t)
        out: list[Proximity] = []
        if self.n_pieces == 0:
            return out
        groups = self._link_elements
        if groups is None:
            link_of = self.robot.element_link
            groups = self._link_elements = [np.nonzero(link_of == li)[0]
                                            for li in range(len(self.robot.collision_links))]
            self._link_element_lists = [g.tolist() for g in groups]
        near = lb.min(axis=1).tolist()  # per element, over the pieces
        pick = range(len(groups)) if links is None else links
        for li in pick:
            elems, listed = groups[li], self._link_element_lists[li]
            if not listed:
                continue
            if within < math.inf and all(near[e] >= within for e in listed):  # (a NaN bound is not)
                continue
            d, e, p, known, res = self.min_over(lb, elems)
            out.append(self.proximity(e, p, d, known, res))
        return out

    def min_over(self, lb: np.ndarray, elements: np.ndarray | None = None) -> tuple[float, int, int, bool, Any]:
        """Smallest exact distance over the pairs of ``elements`` (all if None), pruned by ``lb``.

        ``lb``: lower bounds of the current state (:meth:`set_state`).  Pairs are asked in the order of their
        bound, from the smallest, until the bound reaches the best distance found; after the first answer
        the remaining candidates' bounds are raised to :meth:`tight_bounds` where that is larger (when more
        than ``TIGHTEN_ABOVE`` remain), which skips more of them.  Both bounds are lower bounds of the exact
        distance, so the minimum is the same (to the backend's tolerance) as with every pair asked.
        """
        sub = lb if elements is None else lb[elements]
        flat = sub.ravel()
        if flat.size == 0:
            return math.inf, -1, -1, True, None
        ncol = sub.shape[1]
        first = int(flat.argmin())
        if not flat[first] < math.inf:  # NaN or infinite bounds: every pair in the order of its bound
            return self._min_over_all(flat, ncol, elements)
        i, p = divmod(first, ncol)
        e = i if elements is None else int(elements[i])
        best, known, res = self.exact(e, p)
        arg = (e, p, known, res)
        cand = (flat < best).nonzero()[0]
        if cand.size > TIGHTEN_ABOVE:
            tight = self.tight_bounds()
            if tight is not None:
                bound = np.maximum(flat, (tight if elements is None else tight[elements]).ravel())
                cand = (bound < best).nonzero()[0]
            else:
                bound = flat
            todo = sorted(zip(bound[cand].tolist(), cand.tolist()))
        else:
            todo = zip(flat[cand].tolist(), cand.tolist())
        for low, k in todo:
            if low >= best:
                break
            if k == first:
                continue
            i, p = divmod(k, ncol)
            e = i if elements is None else int(elements[i])
            d, known, res = self.exact(e, p)
            if d < best or (d == best and not known):
                best, arg = d, (e, p, known, res)
        return best, arg[0], arg[1], arg[2], arg[3]

    def clearance(self, q: np.ndarray, t: float) -> float:
        """The smallest exact distance over every pair at ``(q, t)`` (unchecked): :func:`splineopt.clearance`.

        Places robot and scene as :meth:`set_state` does, then bounds every pair by the larger of its two
        cheap lower bounds -- the bounding spheres' and :meth:`tight_bounds` (where a piece has facets) -- and
        asks pairs in the order of their bound until the bound reaches the best distance found.  Every bound is a lower
        bound of the exact distance, so the result is the minimum over all pairs (to the backend's
        tolerance), as :meth:`min_over` gives.
        """
        robot = self.robot
        robot.place(q)
        robot.sphere_centres(self.element_centre)
        self._update_pieces(t)
        if self.n_pieces == 0 or self.n_elements == 0:
            return math.inf
        tight = self.tight_bounds()
        ncol = self.n_pieces
        if tight is None or not self._facets["all"]:
            diff = self.element_centre[:, None, :] - self.piece_centre[None, :, :]
            lb = np.sqrt(np.einsum("ijk,ijk->ij", diff, diff))
            lb -= self.radius_sum
            bound = lb if tight is None else np.maximum(lb, tight)
            spheres = None
        else:  # every piece has facets: their bound orders the pairs, the spheres' is checked per candidate
            bound = tight
            spheres = ()  # filled when a candidate is met
        bl = bound.ravel().tolist()  # plain floats beat numpy calls at this size
        total = sum(bl)
        if not total - total == 0.0:  # a NaN or infinite bound: every pair in the order of its bound
            return self._min_over_all(bound.ravel(), ncol, None)[0]
        first = bl.index(min(bl))
        best = self._distance(*divmod(first, ncol))
        todo = sorted([(v, k) for k, v in enumerate(bl) if v < best and k != first])
        for low, k in todo:
            if low >= best:
                break
            e, p = divmod(k, ncol)
            if spheres is not None:
                if not spheres:
                    spheres = (self.element_centre.tolist(), self.piece_centre.tolist(), self._radius_sum_rows)
                (x, y, z), (u, v, w) = spheres[0][e], spheres[1][p]
                if math.sqrt((x - u) ** 2 + (y - v) ** 2 + (z - w) ** 2) - spheres[2][e][p] >= best:
                    continue
            d = self._distance(e, p)
            if d < best:
                best = d
        return best

    def _distance(self, e: int, p: int) -> float:
        """The distance of :meth:`exact` alone: coal pairs as in :meth:`_coal_exact` (the same query and the
        same checks) without building the answer object."""
        if self._kind_rows[e][p] != _GJK or not self.coal_primary:
            return self.exact(e, p)[0]
        if self._gjk_first(e, p):
            d = gjk_pairs.distance(self, e, p)
            if d is not None:
                return d
        d = self._coal_exact(e, p, False)
        if d is None:
            return self._fcl_exact(e, p, False)[0]  # coal's answer was unusable: FCL's, as it is
        return d

    def _min_over_all(self, flat: np.ndarray, ncol: int, elements: np.ndarray | None
                      ) -> tuple[float, int, int, bool, Any]:
        best, arg = np.inf, (-1, -1, True, None)
        for k in np.argsort(flat).tolist():
            if flat[k] >= best:
                break
            i, p = divmod(k, ncol)
            e = i if elements is None else int(elements[i])
            d, known, res = self.exact(e, p)
            if d < best or (d == best and not known):
                best, arg = d, (e, p, known, res)
        return best, arg[0], arg[1], arg[2], arg[3]

    def tight_bounds(self) -> np.ndarray | None:
        """Lower bounds (n_elements, n_pieces) [m] of the exact distances at the current state, -inf where
        none is known; None when no piece has facets or the scene moves.

        For element ``e`` (inside its bounding sphere, centre ``c``, radius ``r``) and a convex piece inside
        the polytope ``{x : a_i.x <= b_i}`` (:func:`splineopt.geometry.kernels.enclosing_facets`),
        ``max_i (a_i.c - b_i) - r`` bounds the signed distance below: the polytope's signed distance to ``c``
        is at least its largest facet excess, a ball's signed distance is its centre's minus the radius,
        and a smaller body is farther (or less deep).  Tighter than the sphere-sphere bound where a piece is
        large or flat, and for penetrating pairs.  The facets carry a margin of 1e-12 m (times the scale)
        for rounding.
        """
        at = self.robot.placements
        epoch = self._facets_epoch
        if self._tight_at == at and self._tight_epoch == epoch:
            return self._tight
        if self.scene.moving:  # facets placed anew at every time: measured slower than the queries saved
            return None
        fac = self._facets
        if fac is None:
            fac = self._facets = self._facet_setup()
        if not fac["cols"]:
            return None
        if fac["epoch"] != epoch:
            self._place_facets(fac)
        S = self.element_centre @ self._facet_AT
        S -= self._facet_rb  # b_i + r_e
        starts = self._facet_starts
        T = S.max(axis=1, keepdims=True) if starts is None else np.maximum.reduceat(S, starts, axis=1)
        if not fac["all"]:
            tight = np.full((self.n_elements, self.n_pieces), -np.inf)
            tight[:, fac["cols"]] = T
            T = tight
        self._tight, self._tight_at, self._tight_epoch = T, at, epoch
        return T

    def _facet_setup(self) -> dict:
        """The local facets of the convex (coal) pieces; world facets follow in :meth:`_place_facets`."""
        local, cols = [], []
        for p in range(self.n_pieces):
            if self._clouds[p] is not None or type(self._piece_fcl[p][0]).__name__ not in _COAL_KINDS:
                continue
            f = enclosing_facets(*self._piece_fcl[p])
            if f is not None:
                local.append(f)
                cols.append(p)
        starts = np.cumsum([0] + [len(f[1]) for f in local[:-1]]).astype(np.intp)
        fac = {"local": local, "cols": cols, "starts": starts, "split": len(cols) > 1,
               "all": cols == list(range(self.n_pieces)), "epoch": -1, "AT": None, "b": None}
        return fac

    def _place_facets(self, fac: dict) -> None:
        """World facets of the pieces whose pose changed (identity of the pose array), written in place."""
        if fac["AT"] is None:
            n_f = sum(len(f[1]) for f in fac["local"])
            fac["AT"], fac["b"] = np.zeros((3, n_f)), np.zeros(n_f)
            fac["rb"] = np.zeros((self.n_elements, n_f))
            fac["placed"] = [None] * len(fac["cols"])
            self._facet_AT, self._facet_rb = fac["AT"], fac["rb"]
            self._facet_starts = fac["starts"] if fac["split"] else None
        placed, AT, bb, rb = fac["placed"], fac["AT"], fac["b"], fac["rb"]
        r = self.element_radius[:, None]
        for j, ((A, b), p, lo) in enumerate(zip(fac["local"], fac["cols"], fac["starts"].tolist())):
            H = self._piece_obs[p].current_pose
            if placed[j] is H:
                continue
            R, t = H[:3, :3], H[:3, 3]
            hi = lo + len(b)
            Aw = A @ R.T
            bw = b + Aw @ t
            bw += 1e-12 * (1.0 + float(np.abs(t).max()) + float(np.abs(b).max()))  # rounding
            AT[:, lo:hi] = Aw.T
            bb[lo:hi] = bw
            rb[:, lo:hi] = r + bw
            placed[j] = H
        fac["epoch"] = self._facets_epoch


def engine_for(robot: Robot, scene: Scene) -> ProximityEngine:
    """The :class:`ProximityEngine` of ``(robot, scene)``, kept by the scene (:meth:`Scene.cached`)."""
    if not isinstance(robot, Robot):
        raise InputError(f"robot must be a splineopt.Robot, got {type(robot).__name__}")
    return scene.cached(robot, lambda: ProximityEngine(robot, scene))
