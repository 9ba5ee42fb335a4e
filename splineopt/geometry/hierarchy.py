"""Swept bounding spheres of a trajectory over a time grid: whole intervals proved clear with array arithmetic.

For an interval ``I_k = [w_k - r_k, w_k + r_k]`` of the grid, every point of collision element ``e`` stays
within

    R_{k,e} = rho_e + r_k * v_{k,e}

of ``c_e(w_k)``, the element's bounding-sphere centre at the middle, where ``rho_e`` is the sphere's radius and
``v_{k,e}`` bounds the speed of that centre on ``I_k`` (the speed radii of the centre, lowered to the lever
arms at ``q(w_k)`` valid for ``r_k`` either side (:mod:`.config_radii`), times the trajectory's joint speed
bound on ``I_k``).  An obstacle piece with bounding sphere ``(c_p, rho_p)`` moving at most ``V_p`` [m/s]
stays within ``rho_p + V_p |t - tau|`` of ``c_p(tau)``.  So

    |c_e(w_k) - c_p(tau)| - R_{k,e} - rho_p - V_p (|w_k - tau| + r_k) >= margin

proves the pair clear on all of ``I_k``; self pairs likewise, with the relative speed of the two centres
(only the joints that move one of them count, :mod:`.self_collision`).

A trajectory that differs from the one the spheres were built on (a local modification) reuses them: on
``I_k`` each joint differs by at most ``D_{k,j} = max(|dq_j(u)|, |dq_j(v)|) + (v - u)^2 / 8 * A_j`` with
``dq`` the difference at the interval's ends and ``A_j`` a bound of the second derivatives of both
trajectories (the interpolation error of a function with a bounded second derivative), so every point of
``e`` is displaced by at most ``sum_j D_{k,j} r_{j,e}`` (configuration-independent speed radii at the strokes
reachable) and the radii grow by that much.  Where the two trajectories are equal by construction (outside
the changed span) the displacement is zero.

Everything here is a lower bound: a non-finite value proves nothing, and an interval not proved goes to the
sample-by-sample sweep of :mod:`.sweep`.
"""

from __future__ import annotations

import math
import weakref
from typing import Any

import numpy as np

from .compiled_sweep import _driver, motion_row
from .config_radii import ConfigRadii

__all__ = ["SweptSpheres", "GRID_STEP", "OBSTACLE_STEP"]

#: the grid's interval length [s]
GRID_STEP = 0.05
#: moving obstacles are placed on a grid of this step [s]; between its times their spheres grow with speed
OBSTACLE_STEP = 0.25


class SweptSpheres:
    """Swept bounding spheres of ``robot``'s collision elements along ``traj`` on a grid of ``t_span``.

    Parameters
    ----------
    traj : trajectory
        Anything following :class:`splineopt.geometry.protocol.TrajectoryLike`.
    robot : Robot
    t_span : (float, float)
        The span [s] the grid covers.
    step : float
        Largest interval length [s].
    """

    def __init__(self, traj: Any, robot: Any, t_span: tuple[float, float], step: float = GRID_STEP) -> None:
        a, b = float(t_span[0]), float(t_span[1])
        n = max(1, math.ceil((b - a) / step))
        edges = a + (b - a) * np.arange(n + 1) / n
        edges[-1] = b
        self.robot = robot
        self._traj = weakref.ref(traj)
        self.edges = edges
        self.mid = 0.5 * (edges[:-1] + edges[1:])
        self.half = 0.5 * (edges[1:] - edges[:-1])
        n_el = len(robot.elements)
        K, dof = n, robot.dof
        self.centres = np.zeros((K, n_el, 3))
        self.s = np.zeros((K, dof))
        self.centre_radii = np.zeros((K, n_el, dof))  # speed radii of the sphere centres on each interval
        self.stroke = np.zeros((K, dof))
        self.radius = np.zeros((K, n_el))
        self.displacement = np.zeros((K, n_el))  # of a modified trajectory's points from this one's
        self._cache: dict[int, Any] = {}  # derived arrays of the ones above (see _self_base)
        self._fill(traj, np.arange(K))

    def _fill(self, traj: Any, ks: np.ndarray) -> None:
        """Build the intervals ``ks`` from ``traj``: the placements and radii in one compiled call where
        :func:`_fill_tables` applies (:data:`USE_COMPILED_FILL`), else one interval after the other."""
        robot = self.robot
        dof = robot.dof
        edges = self.edges
        ks = np.asarray(ks, dtype=np.int64)
        qs = np.asarray(traj(self.mid[ks]), dtype=float).reshape(ks.size, dof)
        bounds = getattr(traj, "speed_bounds", None)
        if callable(bounds) and ks.size and np.all(np.diff(ks) == 1):  # consecutive intervals: one call
            S = np.asarray(bounds(edges[ks[0]:ks[-1] + 2]), dtype=float).reshape(ks.size, dof)
        else:
            S = np.array([np.asarray(traj.speed_bound(edges[k], edges[k + 1]), dtype=float).reshape(dof)
                          for k in ks.tolist()]).reshape(ks.size, dof)
        self.s[ks] = S
        self.stroke[ks] = np.abs(qs) + S * self.half[ks][:, None]
        self.displacement[ks] = 0.0
        finite = np.all(np.isfinite(qs), axis=1) & np.all(np.isfinite(S), axis=1)
        tables = _fill_tables(robot) if USE_COMPILED_FILL else None
        if tables is not None:
            ok = ks[finite]
            tables["kernel"](ok, qs[finite], S[finite], self.half[ok], *tables["args"], self.centres,
                             self.centre_radii)
            self.centres[ks[~finite]] = np.nan
        else:
            cfg = ConfigRadii.of(robot)
            for q, s, k, fin in zip(qs, S, ks.tolist(), finite.tolist()):
                if not fin:
                    self.centres[k] = np.nan
                    continue
                robot.place(q)
                robot.sphere_centres(self.centres[k])
                R = _radii_at(robot, self.stroke[k])
                self.centre_radii[k] = (cfg.radii(self.centres[k], R, float(self.half[k]), s)
                                        + robot.element_radius_rev)
        travel = np.einsum("ked,kd->ke", self.centre_radii[ks], self.s[ks]) * self.half[ks][:, None]
        self.radius[ks] = robot.sphere_radii[None, :] + travel

    # ------------------------------------------------------------------------------------------------
    def built_on(self, traj: Any) -> bool:
        """Whether these spheres are those of ``traj`` (the same object)."""
        return self._traj() is traj

    def _copy_for(self, new: Any, own: tuple[str, ...]) -> SweptSpheres:
        """A shallow copy attached to trajectory ``new``, with its own copies of the arrays named ``own``."""
        out = object.__new__(SweptSpheres)
        out.__dict__.update(self.__dict__)
        out._traj = weakref.ref(new)
        for name in own:
            setattr(out, name, getattr(self, name).copy())
        if set(own) - {"displacement"}:  # its own spheres: what was derived from the shared ones is not its
            out._cache = {}
        return out

    def moved(self, new: Any, span: tuple[float, float]) -> SweptSpheres:
        """The spheres of ``new``, a trajectory equal to this one outside ``span`` [s] (the caller's
        guarantee, e.g. a local modification's changed span): radii grown by the displacement bound of the
        module docstring on the intervals that meet ``span`` (on every interval where ``span`` is not
        finite)."""
        base = self._traj()
        out = self._copy_for(new, ("displacement",))
        lo, hi = float(span[0]), float(span[1])
        if base is None or not (math.isfinite(lo) and math.isfinite(hi)):
            out.displacement[:] = np.inf
            return out
        k0, k1 = self._run(lo, hi)
        if k1 <= k0:
            return out
        edges = self.edges
        te = edges[k0 : k1 + 1]
        diff = np.abs(np.asarray(new(te), dtype=float) - self._edge_values(base)[k0 : k1 + 1])
        ua, ub = float(edges[k0]), float(edges[k1])
        acc = (np.asarray(new.speed_bound(ua, ub, nu=2), dtype=float)
               + np.asarray(base.speed_bound(ua, ub, nu=2), dtype=float))
        width = 2.0 * self.half[k0:k1]
        D = np.maximum(diff[:-1], diff[1:]) + (width * width / 8.0)[:, None] * acc[None, :]
        D = D * (1.0 + 1e-12) + 1e-12
        robot = self.robot
        if robot.slide_joints.size:
            R = np.broadcast_to(robot.radii_base, (k1 - k0,) + robot.radii_base.shape).copy()
            for p, v in enumerate(robot.slide_joints.tolist()):
                R += (self.stroke[k0:k1, v] + D[:, v])[:, None, None] * robot.radii_slide[p][None]
            disp = np.einsum("ked,kd->ke", R, D)
        else:  # the radii do not depend on a stroke: one product
            disp = D @ robot.radii_base.T
        grown = out.displacement[k0:k1]
        out.displacement[k0:k1] = np.where(np.isfinite(disp), grown + disp, np.inf)
        return out

    def _edge_values(self, base: Any) -> np.ndarray:
        """The configurations (len(edges), dof) [rad] of ``base``, the trajectory these spheres are built on,
        at the grid's edges; evaluated once and kept (with a reference to ``base``: a copy attached to another
        trajectory evaluates its own)."""
        got = self.__dict__.get("_edges_q")
        if got is not None and got[0]() is base:
            return got[1]
        q = np.asarray(base(self.edges), dtype=float).reshape(self.edges.size, -1)
        q.setflags(write=False)
        self._edges_q = (weakref.ref(base), q)
        return q

    def rebuilt(self, new: Any, span: tuple[float, float]) -> SweptSpheres:
        """The spheres of ``new``, a trajectory equal to this one outside ``span`` [s] (the caller's
        guarantee): the intervals that meet ``span`` built anew from ``new``, the others kept."""
        out = self._copy_for(new, ("centres", "s", "centre_radii", "stroke", "radius", "displacement"))
        ks = self.intervals(float(span[0]), float(span[1]))
        if ks.size:
            out._fill(new, ks)
        return out

    # ------------------------------------------------------------------------------------------------
    def intervals(self, lo: float, hi: float) -> np.ndarray:
        """Indices of the grid intervals that meet [lo, hi] [s]."""
        return np.arange(*self._run(lo, hi))

    def _run(self, lo: float, hi: float) -> tuple[int, int]:
        """The grid intervals that meet [lo, hi] [s] (``edges[k + 1] >= lo`` and ``edges[k] <= hi``): one run
        ``k0 .. k1 - 1`` of them, as the edges ascend (none where an end is NaN)."""
        if lo != lo or hi != hi:
            return 0, 0
        edges = self.edges
        k0 = max(int(np.searchsorted(edges, lo, side="left")) - 1, 0)
        k1 = min(int(np.searchsorted(edges, hi, side="right")), edges.size - 1)
        return k0, max(k1, k0)

    def obstacle_bounds(self, eng: Any, ks: np.ndarray) -> np.ndarray:
        """Lower bounds (len(ks),) [m] of the distance between the robot and every piece of ``eng``'s scene
        on the intervals ``ks`` (-inf where nothing is proved)."""
        if eng.n_pieces == 0 or ks.size == 0:
            return np.full(ks.size, np.inf)
        mid, half = self.mid[ks], self.half[ks]
        K = ks.size
        kernel = _bounds_kernel()
        placed = _compiled_pieces(eng, mid, half) if kernel is not None else None
        if placed is not None:
            P, grow = placed
        else:
            P, grow = self._pieces(eng, mid, half)
        if kernel is not None:
            low = np.empty(K)
            kernel(np.ascontiguousarray(ks, dtype=np.int64), self.centres, self.radius, self.displacement, P,
                   np.arange(K), np.ascontiguousarray(eng.piece_radius, dtype=np.float64), grow, low)
            return low
        C = self.centres[ks]
        diff = C[:, :, None, :] - P[:, None, :, :]
        dist = np.sqrt(np.einsum("kepj,kepj->kep", diff, diff))
        lb = (dist - (self.radius[ks] + self.displacement[ks])[:, :, None] - eng.piece_radius[None, None, :]
              - grow[:, None, :])
        low = lb.reshape(K, -1).min(axis=1)
        return np.where(np.isnan(low), -np.inf, low)

    def obstacle_spans(self, eng: Any, a: float, b: float, m: float
                       ) -> tuple[list[tuple[float, float]], float | None] | None:
        """The stretches of [a, b] [s] whose grid intervals these spheres do not prove at least ``m`` [m] from
        ``eng``'s scene (merged, in time order, with whatever of [a, b] lies off the grid), and the middle of
        the proved interval with the smallest bound, kept within [a, b] (None: none proved) -- in one compiled
        call (:func:`._query_kernels.obstacle_spans_kernel`): the values :meth:`intervals`,
        :meth:`obstacle_bounds` and the check's stretches give.  None where that call does not apply (the
        compiled bounds off or not loaded, a moving obstacle that is not a declared motion, a pose that is not
        finite): ask those."""
        if not USE_FUSED_SPANS or _bounds_kernel() is None:
            return None
        tables = _piece_tables(eng)
        if tables is None:
            return None
        from ._query_kernels import obstacle_spans_kernel

        out = np.empty((self.mid.size + 2, 2))
        n, best_t, ok = obstacle_spans_kernel(self.edges, self.mid, self.half, float(a), float(b), float(m),
                                              self.centres, self.radius, self.displacement, *tables,
                                              np.ascontiguousarray(eng.piece_radius, dtype=np.float64),
                                              OBSTACLE_STEP, out)
        if not ok:
            return None
        return [(u, v) for u, v in out[:n].tolist()], (None if best_t != best_t else best_t)

    def _pieces(self, eng: Any, mid: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The pieces' centres (K, n_pieces, 3) and growths (K, n_pieces) [m] on the intervals of middles
        ``mid`` and half lengths ``half`` [s] (see :func:`._query_kernels.piece_grid_kernel`, which forms them in
        one compiled call where every moving obstacle is a declared motion)."""
        scene = eng.scene
        K = mid.size
        P = np.zeros((K, eng.n_pieces, 3))
        grow = np.zeros((K, eng.n_pieces))
        local = eng._piece_local
        for i, o in enumerate(scene.obstacles):
            pieces = (eng.piece_obstacle == i).nonzero()[0]
            if not o.moving:
                H = o.current_pose
                P[:, pieces] = (local[pieces] @ H[:3, :3].T + H[:3, 3])[None]
                continue
            # each interval is bounded from the pose at the middle of its cell of the absolute grid of step
            # OBSTACLE_STEP (so later checks of the same obstacle ask for the same times: see _grid_poses),
            # that time kept within the intervals asked for (a pose function may be defined on them only)
            cell = np.floor(mid / OBSTACLE_STEP)  # non-decreasing: the intervals come in time order
            first = np.empty(K, dtype=bool)
            first[:1] = True
            np.not_equal(cell[1:], cell[:-1], out=first[1:])
            used, at = cell[first], first.cumsum() - 1  # np.unique(cell, return_inverse=True) of sorted cells
            taus = np.minimum(np.maximum((used + 0.5) * OBSTACLE_STEP, float(mid[0] - half[0])),
                              float(mid[-1] + half[-1]))
            Hs = _declared_grid(o, taus)  # (u, 4, 4)
            if Hs is None:
                Hs = _grid_poses(o, taus)
            # piece centres at each pose used: R local + t, then each interval's from its cell's pose
            Pu = np.einsum("uab,pb->upa", Hs[:, :3, :3], local[pieces]) + Hs[:, None, :3, 3]
            P[:, pieces] = Pu[at]
            grow[:, pieces] = (np.abs(mid - taus[at]) + half)[:, None] * eng.piece_speed[pieces][None, :]
        return P, grow

    def self_bounds(self, sp: Any, ks: np.ndarray) -> np.ndarray:
        """Lower bounds (len(ks),) [m] of the distance between the robot's self pairs ``sp``
        (:class:`.self_collision.SelfPairs`) on the intervals ``ks`` (-inf where nothing is proved)."""
        if sp.n == 0 or ks.size == 0:
            return np.full(ks.size, np.inf)
        base = self._self_base(sp)[ks]
        disp = self.displacement[ks]
        lb = base - disp[:, sp.a] - disp[:, sp.b]
        low = lb.min(axis=1)
        return np.where(np.isnan(low), -np.inf, low)

    def _self_base(self, sp: Any) -> np.ndarray:
        """(K, n_pairs) [m]: the self pairs' bounds on every interval before the displacement of a modified
        trajectory, ``|c_a - c_b| - rho_a - rho_b - (relative speed) * half``; computed once per pair set
        per robot (the spheres' arrays it reads are never changed in place: :meth:`rebuilt` copies them)."""
        # the pairs, their radii and exclusive joints are the robot's (every engine of the robot has the same
        # pair set), so the bounds are kept per robot
        key = ("self", id(sp.engine.robot), sp.n)
        got = self._cache.get(key)
        if got is not None and got[0] is sp.engine.robot:
            return got[1]
        C = self.centres
        Rc, s = self.centre_radii, self.s
        kern = _self_base_kernel()
        if kern is not None:
            base = np.empty((C.shape[0], sp.n))
            kern(C, Rc, s, self.half, np.asarray(sp.a, np.int64), np.asarray(sp.b, np.int64), sp.exclusive_a,
                 sp.exclusive_b, np.asarray(sp.radius_sum, float), base)
        else:
            diff = C[:, sp.a] - C[:, sp.b]
            dist = np.sqrt(np.einsum("kpj,kpj->kp", diff, diff))
            rel = (np.einsum("kpd,kd->kp", Rc[:, sp.a] * sp.exclusive_a[None], s)
                   + np.einsum("kpd,kd->kp", Rc[:, sp.b] * sp.exclusive_b[None], s))
            base = dist - sp.radius_sum[None, :] - rel * self.half[:, None]
        self._cache[key] = (sp.engine.robot, base)
        return base


#: whether :meth:`SweptSpheres.obstacle_bounds` takes the compiled bound (False: its numpy expression; the
#: tests compare the two)
USE_COMPILED_BOUNDS = True
#: whether :meth:`SweptSpheres.obstacle_spans` answers in one compiled call (False: None, and the check asks
#: the intervals, their bounds and stretches one by one; the tests compare the two)
USE_FUSED_SPANS = True


def _bounds_kernel() -> Any:
    """The compiled interval bound (:func:`._query_kernels.sphere_bounds_kernel`), or None (numba missing, or
    turned off by :data:`USE_COMPILED_BOUNDS`)."""
    return _query_kernel("sphere_bounds_kernel") if USE_COMPILED_BOUNDS else None


#: whether :meth:`SweptSpheres._self_base` takes the compiled loop (False: its numpy expression; the tests
#: compare the two)
USE_COMPILED_SELF_BASE = True


def _self_base_kernel() -> Any:
    """The compiled self-pair bound (:func:`._query_kernels.self_base_kernel`), or None (numba missing, or
    turned off by :data:`USE_COMPILED_SELF_BASE`)."""
    return _query_kernel("self_base_kernel") if USE_COMPILED_SELF_BASE else None


def _query_kernel(name: str) -> Any:
    """The kernel ``name`` of :mod:`._query_kernels` (imported once, after the cache guard), or None where numba
    is not installed."""
    global _QUERY_KERNELS
    if _QUERY_KERNELS is None:
        try:
            from .._kernel_cache import guard

            guard()
            from . import _query_kernels
        except ImportError:
            return None
        _QUERY_KERNELS = _query_kernels
    return getattr(_QUERY_KERNELS, name)


_QUERY_KERNELS: Any = None  # splineopt.geometry._query_kernels once imported


def _piece_tables(eng: Any) -> tuple | None:
    """The arguments of :func:`._query_kernels.piece_grid_kernel` that describe ``eng``'s scene as it is now
    (``local``, ``pobs``, ``moving``, ``H0``, ``mot``, ``speed``), or None where the compiled driver is not
    loaded or a moving obstacle is not a declared motion."""
    drv = _driver()
    if drv is None:
        return None
    obstacles = eng.scene.obstacles
    n = len(obstacles)
    moving = np.zeros(n, dtype=np.int64)
    H0 = np.zeros((n, 4, 4))
    mot = np.zeros((n, drv.MOTION_COLUMNS))
    for i, o in enumerate(obstacles):
        if not o.moving:
            H0[i] = o.current_pose
            continue
        motion = getattr(o, "motion", None)
        if motion is None:
            return None
        moving[i] = 1
        motion_row(mot[i], motion)
    return (np.ascontiguousarray(eng._piece_local, dtype=np.float64),
            np.ascontiguousarray(eng.piece_obstacle, dtype=np.int64), moving, H0, mot,
            np.ascontiguousarray(eng.piece_speed, dtype=np.float64))


def _compiled_pieces(eng: Any, mid: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """:meth:`SweptSpheres._pieces` in one compiled call (:func:`._query_kernels.piece_grid_kernel`) where the
    scene's moving obstacles are all declared motions; None otherwise, or where a pose is not finite."""
    tables = _piece_tables(eng)
    if tables is None:
        return None
    from ._query_kernels import piece_grid_kernel

    P = np.empty((mid.size, eng.n_pieces, 3))
    grow = np.empty((mid.size, eng.n_pieces))
    if not piece_grid_kernel(mid, half, *tables, OBSTACLE_STEP, P, grow):
        return None
    return P, grow


#: the most grid poses kept per moving obstacle (then they are forgotten and asked again)
GRID_POSES_KEPT = 4096


def _grid_poses(obstacle: Any, taus: np.ndarray) -> np.ndarray:
    """The poses (len(taus), 4, 4) of a moving obstacle at the times ``taus`` [s] (grid-cell middles, or a
    span's end), each asked of the obstacle once (:meth:`Obstacle.pose` checks it) and kept on the obstacle:
    a pose function is a function of time (the planner's certificates of a moving obstacle already rest on
    that), so the checks of one event, and of later ones, share them."""
    kept = obstacle.__dict__.setdefault("_grid_poses", {})
    if len(kept) > GRID_POSES_KEPT:
        kept.clear()
    out = np.empty((taus.size, 4, 4))
    for i, tau in enumerate(taus.tolist()):
        H = kept.get(tau)
        if H is None:
            H = kept[tau] = obstacle.pose(tau)
        out[i] = H
    return out


def _declared_grid(obstacle: Any, taus: np.ndarray) -> np.ndarray | None:
    """The poses (len(taus), 4, 4) of an obstacle moving by a declared motion (:class:`.motion.ConstantVelocity`)
    at the times ``taus`` [s], in one compiled call (:func:`._placement.place_declared_many`, the
    floating-point operations of the motion's own ``__call__``); None for a pose function, without the
    compiled code, or where a value is not finite (then :func:`_grid_poses` asks the obstacle, which raises)."""
    motion = getattr(obstacle, "motion", None)
    if motion is None:
        return None
    drv = _driver()
    if drv is None:
        return None
    mot = np.zeros((1, drv.MOTION_COLUMNS))
    motion_row(mot[0], motion)
    Hp = np.zeros((taus.size, 1, 4, 4))
    if not drv.place_declared_many(np.ascontiguousarray(taus, dtype=np.float64), mot, Hp, np.zeros((taus.size, 1, 3))):
        return None
    return Hp[:, 0]


#: whether :meth:`SweptSpheres._fill` takes the compiled construction where it applies (False: the interval by
#: interval path through pinocchio; the tests compare the two)
USE_COMPILED_FILL = True
#: the largest difference [m] between the compiled and pinocchio's sphere centres, and the relative one of the
#: speed radii, that :func:`_fill_tables` accepts in its check at two configurations
FILL_CHECK_TOL = 1e-12


def _fill_tables(robot: Any) -> dict[str, Any] | None:
    """The kernel and arrays of the compiled :meth:`SweptSpheres._fill` for ``robot`` (kept on it), or None
    where it does not apply: numba missing, a prismatic joint (its radii depend on the stroke), no revolute
    joint, a joint the compiled kinematics does not model, or centres or radii that differ from the
    interval-by-interval path by more than :data:`FILL_CHECK_TOL` at two configurations."""
    got = getattr(robot, "_fill_tables", None)
    if got is not None and got[0] is robot:
        return got[1]
    tables = _build_fill_tables(robot)
    robot._fill_tables = (robot, tables)
    return tables


def _build_fill_tables(robot: Any) -> dict[str, Any] | None:
    from . import compiled_sweep, config_radii

    if config_radii._compiled() is None or len(robot.slide_joints) or robot._centre_map is None:
        return None
    cfg = ConfigRadii.of(robot)
    if not cfg.joint_ids:
        return None
    drv = compiled_sweep._driver()
    fk = compiled_sweep._fk_tables(robot, drv) if drv is not None else None
    if fk is None:
        return None
    from ._query_kernels import fill_kernel

    cjoint, clocal, C0 = compiled_sweep.centre_tables(robot)
    n_el = cjoint.shape[0]
    args = (fk["parent"], fk["jkind"], fk["vidx"], fk["place"], fk["jaxis"], cjoint, clocal, C0,
            np.array(cfg.joint_ids, dtype=np.int64), np.ascontiguousarray(cfg.axes, dtype=float),
            np.ascontiguousarray(robot.radii_base, dtype=float), np.ascontiguousarray(cfg.between, dtype=float),
            np.ascontiguousarray(cfg.radius_rev, dtype=float), np.ascontiguousarray(cfg.sphere_radii, dtype=float),
            np.ascontiguousarray(cfg.moves, dtype=np.bool_), np.ascontiguousarray(cfg.cols, dtype=np.int64),
            float(config_radii.ARM_SLACK), np.ascontiguousarray(robot.element_radius_rev, dtype=float))
    # the check: the compiled centres and radii against pinocchio's placement and ConfigRadii at two
    # configurations (inside the limits), with speeds and a half length of a sweep's size
    dof = robot.dof
    lo = np.where(np.isfinite(robot.lower), robot.lower, -3.0)
    hi = np.where(np.isfinite(robot.upper), robot.upper, 3.0)
    qs = np.stack([np.clip(np.zeros(dof), lo, hi), lo + (hi - lo) * np.linspace(0.2, 0.8, dof)])
    S = np.stack([np.full(dof, 0.5), np.linspace(0.3, 1.7, dof)])
    half = np.array([0.025, 0.05])
    centres = np.zeros((2, n_el, 3))
    radii = np.zeros((2, n_el, dof))
    fill_kernel(np.arange(2, dtype=np.int64), qs, S, half, *args, centres, radii)
    for i in range(2):
        robot.place(qs[i])
        ref_c = robot.sphere_centres(np.zeros((n_el, 3)))
        ref_r = cfg.radii(ref_c, robot.radii_base, float(half[i]), S[i]) + robot.element_radius_rev
        if not (np.all(np.abs(centres[i] - ref_c) <= FILL_CHECK_TOL)
                and np.all(np.abs(radii[i] - ref_r) <= FILL_CHECK_TOL * np.maximum(1.0, np.abs(ref_r)))):
            return None
    return dict(kernel=fill_kernel, args=args)


def _radii_at(robot: Any, stroke: np.ndarray) -> np.ndarray:
    """The configuration-independent speed radii (n_elements, dof) at prismatic strokes ``stroke`` [m]."""
    R = robot.radii_base
    for p, v in enumerate(robot.slide_joints.tolist()):
        R = R + float(stroke[v]) * robot.radii_slide[p]
    return R
