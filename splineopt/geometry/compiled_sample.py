"""The compiled path of a sweep sample (:class:`CompiledSample`, a mix-in of :class:`.sweep.Sweep`): one call of
:mod:`._lever_kernels` for the bounds of every pair, and one per clear convex pair for its certified distance,
gap speed and second-order step.

Each gives the bounds of the step-by-step numpy path of :class:`.sweep.Sweep` (``_bounds``, ``_radii``,
``_pair_speeds``, ``_certified``, ``_normal_speed``; the tests compare them); the second-order step is this
path's own (see :func:`._lever_kernels.certify_kernel` for the argument).  Where the compiled loops are not
available (numba missing, ``config_radii.USE_COMPILED`` off) or do not apply, the sweep takes the numpy path.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import InputError
from . import config_radii

__all__ = ["CompiledSample", "Unprovable", "SECOND_ORDER"]


class Unprovable(Exception):
    """The sweep met a value its proof cannot use (a non-finite bound): the span is not certified."""


#: Whether a clear convex pair's certified step may also come from the second-order bound of its gap (the
#: joint velocities at the sample and an acceleration bound of the step; robots of revolute joints and
#: trajectories with a second-derivative bound, see :meth:`Sweep._fast_certify`); False: first order only
SECOND_ORDER = True


#: the trajectory types of this package whose speed_bound takes ``nu=2`` (asked once per type)
_SECOND_BOUND_TYPES: dict[type, bool] = {}


def _has_second_derivative_bound(traj: Any) -> bool:
    """Whether ``traj.speed_bound`` takes ``nu=2`` (a bound of the second derivative; not part of
    :class:`~splineopt.geometry.protocol.TrajectoryLike`, so asked: once per type for this package's own
    trajectory types, once per sweep for others)."""
    kind = type(traj)
    own = kind.__module__.startswith("splineopt.trajectory")
    if own and kind in _SECOND_BOUND_TYPES:
        return _SECOND_BOUND_TYPES[kind]
    got = _asks_second(traj)
    if own:
        _SECOND_BOUND_TYPES[kind] = got
    return got


def _asks_second(traj: Any) -> bool:
    try:
        t0 = float(traj.times[0])
        got = np.asarray(traj.speed_bound(t0, t0, nu=2), dtype=float)
    except (TypeError, ValueError):
        return False
    return got.shape == (int(traj.dof),)


def _floats(x: Any) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.float64)


def _ints(x: Any) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.int64)


def _bools(x: Any) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=np.bool_)


class CompiledSample:
    """The compiled sample bounds of a :class:`.sweep.Sweep` (which supplies ``traj``, ``robot``, ``eng``,
    ``cfg``, ``sp``, ``n_obs``, ``n_self``, ``R``, ``slides``, ``V``, ``m``, ``t``, ``_at``, ``_motion_at``,
    ``_reader``, ``_read_from``, ``_read_span``, ``_q`` and ``_speed``)."""

    #: whether a clear convex obstacle pair is measured by the compiled GJK with its certificate in one call
    #: (:meth:`_fast_pair`; False: coal measures it, :meth:`_fast_certify` certifies it; the tests compare them)
    FAST_PAIRS = True

    #: whether an obstacle sweep of clear-convex pairs runs its pair loop compiled (:meth:`_fast_sample`;
    #: False: :meth:`Sweep._sample` loops in Python over the same compiled pair measure; the tests compare them)
    USE_LOOP = True

    #: the compiled check of a reader's answer (:func:`._lever_kernels.state_flags`), loaded with the reader
    _flags: Any = None

    #: whether samples read the trajectory through its compiled reader when it has one (False: through
    #: ``traj(t)`` and ``traj.speed_bound`` only; the tests compare the two)
    USE_READER = True

    def _fast_setup(self) -> dict[str, Any] | None:
        """The arrays of the compiled sample bounds (:func:`._lever_kernels.prelude_kernel`), or None where
        they do not apply (no compiled loops, no static-regressor placement, no revolute joint): then
        :meth:`_bounds`, :meth:`_radii` and :meth:`_pair_speeds` answer one by one.  They depend on the robot
        and the scene only, so the engine keeps them for its later sweeps (with the work buffers: sweeps of
        one engine run one at a time); whether the second-order step applies is the trajectory's."""
        key = ("fast", self.n_obs, self.n_self, config_radii.USE_COMPILED)
        cache = self._arrays_cache()
        if key not in cache:
            cache[key] = self._fast_arrays()
        arrays = cache[key]
        if arrays is None:
            return None
        second = bool(SECOND_ORDER and self.cfg._all_revolute and _has_second_derivative_bound(self.traj))
        got = cache.get(key + (second,))
        if got is None:  # the arrays with the trajectory's flag, kept for both values of the flag
            got = cache[key + (second,)] = dict(arrays, second=second)
        return got

    def _arrays_cache(self) -> dict[Any, Any]:
        """Where this sweep's compiled arrays are kept: on the distance engine, or on the robot for a sweep of
        the self pairs alone (its arrays are the robot's, the same for every scene)."""
        if self.n_obs:
            return self.eng._sweep_arrays
        got = self.robot.__dict__.get("_self_sweep_arrays")
        if got is None:
            got = self.robot._self_sweep_arrays = {}
        return got

    def _fast_arrays(self) -> dict[str, Any] | None:
        """What :meth:`_fast_setup` keeps (see there)."""
        k = config_radii._compiled()
        robot, cfg, eng = self.robot, self.cfg, self.eng
        if k is None or robot._centre_map is None or not cfg.joint_ids:
            return None
        n_el, dof = robot.radii_base.shape
        nr = len(cfg.joint_ids)
        if self.n_obs:
            # the engine's own arrays, read at every call (a point cloud updates them in place)
            for x in (eng.piece_centre, eng.radius_sum, eng.piece_speed, eng.element_centre):
                if x.dtype != np.float64 or not x.flags.c_contiguous:
                    return None
            if eng.radius_sum.shape != (n_el, eng.n_pieces):
                return None
            pieces: dict[str, Any] = dict(piece_c=None, rsum=None, V=None)
        else:
            pieces = dict(piece_c=np.zeros((0, 3)), rsum=np.zeros((n_el, 0)), V=np.zeros(0))
        sp = self.sp
        if self.n_self:
            pairs = dict(sp_a=_ints(sp.a), sp_b=_ints(sp.b), sp_rsum=_floats(sp.radius_sum),
                         ex_a=_bools(sp.exclusive_a), ex_b=_bools(sp.exclusive_b))
        else:
            pairs = dict(sp_a=_ints([]), sp_b=_ints([]), sp_rsum=np.zeros(0),
                         ex_a=np.zeros((0, dof), np.bool_), ex_b=np.zeros((0, dof), np.bool_))
        n_pairs = self.n_obs + self.n_self
        # obstacle pairs whose certified distance and gap speed come from certify_kernel: convex vertex sets
        # on both sides (no closed form, cylinder or point cloud)
        certify = [bool(eng._convex_rows[e][p] and not eng._exact_rows[e][p] and eng._clouds[p] is None
                        and eng._elem_cyl[e] is None and eng._piece_cyl[p] is None)
                   for e in range(n_el) for p in range(eng.n_pieces)] if self.n_obs else []
        return dict(
            certify=certify, certify_kernel=k.certify_kernel, pair_kernel=k.pair_kernel, prism=_ints(cfg.prismatic),
            pair_out=np.zeros(6),
            elem_pts=eng._elem_vertex_sets,
            piece_pts=[(_floats(pts).reshape(-1, 3), float(infl)) for pts, infl in eng._piece_points],
            kernel=k.prelude_kernel, jblk=_ints([i - 1 for i in cfg.joint_ids]), axes=_floats(cfg.axes),
            between=_floats(cfg.between), kr=k.between_ranges(_floats(cfg.between)),
            radius_rev=_floats(cfg.radius_rev), rho=_floats(cfg.sphere_radii), moves=_bools(cfg.moves),
            cols=_ints(cfg.cols), anc_rev=_floats(cfg.anc_rev),
            A=np.zeros((nr, 3)), out=np.zeros((n_el, dof)), drift=np.zeros((n_el, nr)), omega=np.zeros(nr),
            lb=np.zeros(n_pairs), L=np.zeros(n_pairs), **pieces, **pairs)

    def _fast_bounds(self, q: np.ndarray, t: float, h: float,
                     s: np.ndarray) -> tuple[list[float], np.ndarray, list[float]]:
        """:meth:`_bounds`, :meth:`_radii` and :meth:`_pair_speeds` of one sample in one compiled call (the
        same bounds; see :meth:`_fast_setup`).  Leaves the configuration radii ready for
        :meth:`ConfigRadii.normal_speed`, as :meth:`ConfigRadii.radii` does."""
        lb, out, L = self._fast_prelude(q, t, h, s)
        return lb.tolist(), out, L.tolist()

    def _fast_prelude(self, q: np.ndarray, t: float, h: float,
                      s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_fast_bounds` as arrays (the kernel's own buffers, valid until the next sample)."""
        f = self._fast
        eng, robot, cfg = self.eng, self.robot, self.cfg
        robot.place(q)
        centres = robot.sphere_centres(eng.element_centre)
        eng._update_pieces(t)
        R = self.R
        for v, D in self.slides:
            R = R + (abs(float(q[v])) + float(s[v]) * h) * D
        G = robot._regressor
        if not G.flags.c_contiguous:
            G = np.ascontiguousarray(G)
        out, A, drift, omega, lb, L = f["out"], f["A"], f["drift"], f["omega"], f["lb"], f["L"]
        if self.n_obs:
            piece_c, rsum, V = eng.piece_centre, eng.radius_sum, eng.piece_speed
        else:
            piece_c, rsum, V = f["piece_c"], f["rsum"], f["V"]
        total = f["kernel"](G, f["jblk"], f["axes"], centres, piece_c, rsum, V, f["sp_a"], f["sp_b"],
                            f["sp_rsum"], f["ex_a"], f["ex_b"], R, s, float(h), f["between"], f["radius_rev"],
                            f["rho"], f["moves"], f["cols"], f["anc_rev"], config_radii.ARM_SLACK, cfg._O, A, out,
                            drift, omega, lb, L, f["kr"])
        if not math.isfinite(total):
            if not np.all(np.isfinite(lb)):
                raise Unprovable(f"a bounding-sphere distance is not finite at t = {t!r} s")
            raise Unprovable("a speed bound of the robot's links is not finite")
        cfg._centres = centres
        cfg._last = (A, drift, float(h), omega, s[f["cols"]])
        return lb, out, L

    # -- the compiled pair loop (sweeps of clear-convex pairs only) -----------------------------------
    def _loop_setup(self) -> dict[str, Any] | None:
        """The arrays of :func:`._sample_loop.obstacle_loop_kernel` (a sweep of obstacle pairs only) or
        :func:`._sample_loop.self_loop_kernel` (of self pairs only), or None where neither applies: a sweep of
        both kinds, a pair that is not one of two convex vertex sets, no compiled sample bounds (then
        :meth:`Sweep._sample` loops in Python).  The element poses they form from the static regressor are
        compared with pinocchio's frame placements at the first sample (:meth:`_loop_pose_check`); a
        mismatch turns the loop off for the sweep."""
        self._loop_checked = False
        f = self._fast
        if f is None or not (self.FAST_PAIRS and self.USE_LOOP):
            return None
        if self.n_obs and not self.n_self and all(f["certify"]):
            kind = "obstacles"
        elif self.n_self and not self.n_obs and all(self._self_convex()):
            kind = "self"
        else:
            return None
        key = ("loop", kind, self.n_obs, self.n_self)
        cache = self._arrays_cache()
        if key not in cache:
            cache[key] = self._loop_arrays(kind)
        return cache[key]

    def _self_convex(self) -> list[bool]:
        """Per self pair: whether both elements are convex vertex sets (no closed-form pair, cylinder or mesh);
        kept per robot with the pair tables it reads (the robot's, shared by its engines)."""
        sp, eng, els = self.sp, self.eng, self.robot.elements
        cache = self.robot.__dict__.setdefault("_self_convex", {})
        got = cache.get(id(sp._coal))
        if got is not None and got[0] is sp._coal and got[1] is sp._closed and got[2] is sp._solid:
            return got[3]
        out = [bool(sp._coal[k] and not sp._closed[k] and not sp._solid[k] and els[a].kind != "mesh"
                    and els[b].kind != "mesh" and eng._elem_cyl[a] is None and eng._elem_cyl[b] is None)
               for k, (a, b) in enumerate(sp.pairs)]
        cache[id(sp._coal)] = (sp._coal, sp._closed, sp._solid, out)
        return out

    def _loop_arrays(self, kind: str) -> dict[str, Any] | None:
        """What :meth:`_loop_setup` keeps on the engine (robot and scene only; see there)."""
        f = self._fast
        try:
            from .._kernel_cache import guard

            guard()
            from . import _sample_loop
        except ImportError:  # numba missing (the compiled sample bounds would be off too)
            return None
        eng, robot = self.eng, self.robot
        # the elements' part is the robot's (the same for every scene): built once per robot
        got = robot.__dict__.get("_loop_elements")
        if got is None or got[0] is not robot.elements:
            frames = [robot.model.frames[int(fr)] for fr in eng._frames]
            e_sizes = [pts.shape[0] for pts, _ in f["elem_pts"]]
            part = dict(jblk=_ints([int(fr.parentJoint) - 1 for fr in frames]),
                        local=_floats(np.stack([fr.placement.homogeneous for fr in frames])),
                        epts=_floats(np.concatenate([pts for pts, _ in f["elem_pts"]])),
                        e_off=_ints(np.cumsum([0] + e_sizes)), einfl=_floats([infl for _, infl in f["elem_pts"]]))
            got = robot._loop_elements = (robot.elements, part)
        n = self.n_obs + self.n_self
        out = dict(
            kind=kind, poses=_sample_loop.element_poses_kernel, **got[1],
            dist=np.zeros(n), state=np.zeros(n, np.int64), res=np.zeros(5), given=np.zeros(n, np.int64),
            given_d=np.zeros(n))
        if kind == "self":
            out.update(kernel=_sample_loop.self_loop_kernel, pa=_ints(self.sp.a), pb=_ints(self.sp.b))
            return out
        p_sizes = [pts.shape[0] for pts, _ in f["piece_pts"]]
        out.update(kernel=_sample_loop.obstacle_loop_kernel,
                   ppts=_floats(np.concatenate([pts for pts, _ in f["piece_pts"]])),
                   p_off=_ints(np.cumsum([0] + p_sizes)), pinfl=_floats([infl for _, infl in f["piece_pts"]]),
                   Hp=np.zeros((eng.n_pieces, 4, 4)))
        return out

    def _loop_pose_check(self, lp: dict[str, Any], G: np.ndarray) -> bool:
        """Whether the element poses formed from the regressor ``G`` equal pinocchio's frame placements now
        (to 1e-12 m and 1e-12 in the rotations), checked once per sweep."""
        eng = self.eng
        got = lp["poses"](G, lp["jblk"], lp["local"], np.zeros((len(eng._frames), 4, 4)))
        ref = np.stack([eng._oMf[int(fr)].homogeneous for fr in eng._frames])
        self._loop_checked = True
        return bool(np.all(np.abs(got - ref) <= 1e-12))

    def _fast_sample(self, q: np.ndarray, t: float, h: float, s: np.ndarray) -> tuple[Any, ...]:
        """One sample with step ``h`` and speed bound ``s`` by the compiled bounds and the compiled pair loop:
        ``(best, violations, step, unproved)`` as :meth:`Sweep._sample` returns them, or ``(None, lb, R, L)``
        (the sample's bounds as lists) where the loop could not finish it (a pair touches or overlaps: the
        Python loop measures it with coal)."""
        lp = self._loop
        f, eng, cfg = self._fast, self.eng, self.cfg
        lb, R, L = self._fast_prelude(q, t, h, s)
        G = self.robot._regressor
        if not G.flags.c_contiguous:
            G = np.ascontiguousarray(G)
        if not self._loop_checked and not self._loop_pose_check(lp, G):
            self._loop = None
            return None, lb.tolist(), R, L.tolist()
        dist, state, res, given, given_d = lp["dist"], lp["state"], lp["res"], lp["given"], lp["given_d"]
        own = lp["kind"] == "self"
        if own:
            args = (lb, L, self.self_m, float(h), self.tol, G, lp["jblk"], lp["local"], lp["epts"], lp["e_off"],
                    lp["einfl"], lp["pa"], lp["pb"], given, given_d, dist, state, res)
        else:
            Hp = lp["Hp"]
            for p, pose in enumerate(eng._piece_pose):
                Hp[p] = pose()
            A, drift, hh, omega, sc = cfg._last
            second, qd, acc = self._second_args(s)
            args = (lb, L, self.m, hh, self.tol, G, lp["jblk"], lp["local"], lp["epts"], lp["e_off"], lp["einfl"], Hp,
                    lp["ppts"], lp["p_off"], lp["pinfl"], eng.element_centre, cfg._O, A, drift, omega, sc, R,
                    f["cols"], f["moves"], f["rho"], f["prism"], s, self.V, second, qd, acc, f["between"], given,
                    given_d, dist, state, res)
        kernel = lp["kernel"]
        asked: list[int] = []
        try:
            while True:
                code = kernel(*args)
                if code != 3 or len(asked) >= len(given):
                    break
                # a pair touches or overlaps: coal measures it (with its depth), and the loop goes on from there
                k = int(res[4])
                d, known, _ = self._exact(k)
                given[k] = 1 if known else 2
                given_d[k] = d
                asked.append(k)
        finally:  # the arrays are the engine's: the next sample starts with nothing given
            for k in asked:
                given[k] = 0
        if code == 0 or code == 3:
            return None, lb.tolist(), R, L.tolist()
        if code < 0:
            raise Unprovable(f"a separating-plane bound or a speed bound is not finite at t = {t!r} s")
        if own:
            self.sp.queries += int(res[3])
            if res[0] < self.min_self:
                self.min_self = float(res[0])
        else:
            eng.queries += int(res[3])
        viol: dict[tuple[int, int, int], tuple[float, bool]] = {}
        for k in np.flatnonzero(state >= 2).tolist():
            key = self._key(k)
            d, kn = float(dist[k]), bool(state[k] == 2)
            old = viol.get(key)
            viol[key] = (d, kn) if old is None else (min(old[0], d), old[1] and kn)
        return (math.inf if own else float(res[0])), viol, float(res[1]), bool(res[2])

    def _fast_certify(self, k: int, d: float, res: Any, R: np.ndarray,
                      s: np.ndarray) -> tuple[float, float, float]:
        """:meth:`_certified` and :meth:`_normal_speed` of clear obstacle pair ``k`` (one that
        ``_fast["certify"]`` lists, ``d > 0``) in one compiled call, at the placement and step of the last
        :meth:`_fast_bounds`: ``(certified distance [m], speed bound of its gap [m/s], second-order cover
        [s])``.  The cover (0 where it does not apply) is the largest ``u <= h`` for which the gap stays at
        least the margin on ``[t - u, t + u]`` by the second-order bound of :func:`._lever_kernels.certify_kernel`
        (the joint velocities at the sample, their acceleration bound on ``[t - h, t + h]``)."""
        f, eng, cfg = self._fast, self.eng, self.cfg
        e, p = divmod(k, eng.n_pieces)
        pr, po = res.nearest_points
        epts, einfl = f["elem_pts"][e]
        ppts, pinfl = f["piece_pts"][p]
        A, drift, h, omega, sc = cfg._last
        out = f["pair_out"]
        second, qd, acc = self._second_args(s)
        flag = f["certify_kernel"](
            np.asarray(pr, dtype=float), np.asarray(po, dtype=float), float(d), eng._oMf[eng._frames[e]].homogeneous,
            epts, einfl, eng._piece_pose[p](), ppts, pinfl, eng.element_centre, e, cfg._O, A, drift, h, omega, sc, R,
            f["cols"], f["moves"], f["rho"], f["prism"], s, float(self.V[p]), second, qd, acc, f["between"], out)
        if flag < 0:
            raise Unprovable(f"a separating-plane bound or a speed bound is not finite at t = {self.t!r} s")
        lower, speed = float(out[0]), float(out[1])
        return lower, speed, self._second_cover(lower, h, out, second)

    def _read(self, a: float, b: float) -> None:
        """Take the trajectory's compiled reader of [a, b] (its optional ``sampler``; see
        :meth:`splineopt.Trajectory.sampler`) for the samples of a sweep over it, or none."""
        traj = self.traj
        if self._read_span == (a, b) and self._reader is not None:
            return  # this sweep's reader of [a, b] (stateless, reading this very trajectory)
        src = self._read_from
        if src is not None and src._read_span == (a, b) and src.traj is traj and src._reader is not None:
            reader = src._reader  # the reader the other sweep of the check took over [a, b] (stateless)
        else:
            # a member of the trajectory's type (not an attribute a wrapper forwards), reading this very object
            get = getattr(type(traj), "sampler", None)
            reader = get(traj, a, b) if callable(get) and self.USE_READER else None
        self._read_span = (a, b)
        self._reader = reader if reader is not None and getattr(reader, "source", None) is traj else None
        if self._reader is not None and self._flags is None:
            k = config_radii._compiled()
            if k is None:
                self._reader = None
            else:
                self._flags = k.state_flags

    def _values(self, t: float, h: float, span: tuple[float, float] | None
                ) -> tuple[np.ndarray, np.ndarray | None, bool | None]:
        """q(t), the speed bound on ``span`` (None without a span) of the sample at ``t`` with step ``h`` [s],
        and whether q is outside the joint limits (None: not looked at), checked as :meth:`_q` and
        :meth:`_speed` check them (the same errors).  With the trajectory's compiled reader one call also
        leaves the joint velocities at ``t`` and the acceleration bound on ``[t - h, t + h]`` for
        :meth:`_motion`; without it (or where it cannot answer) the trajectory is asked."""
        reader = self._reader
        if reader is not None:
            sa, sb = span if span is not None else (t, t)
            out = reader.state(t, sa, sb, t - h, t + h)
            if out is not None:
                flags = self._flags(out, self.robot.lower, self.robot.upper)
                q = out[0]
                if span is not None and flags & 2:
                    raise InputError(f"traj.speed_bound({sa}, {sb}) must return {self.robot.dof} finite values >= 0")
                if flags & 1:
                    raise InputError(f"traj({t}) must return {self.robot.dof} finite positions, got {q!r}")
                self._motion_at = ((t, h), (out[1], out[3]) if h > 0.0 and not flags & 4 else None)
                return q, (out[2] if span is not None else None), bool(flags & 8)
        s = self._speed(*span) if span is not None else None
        return self._q(t), s, None

    def _position(self, t: float) -> np.ndarray:
        """q(t), checked as :meth:`_q` checks it (by the compiled reader when there is one)."""
        reader = self._reader
        if reader is not None:
            out = reader.state(t, t, t, t, t)
            if out is not None:
                if not math.isfinite(out[0].sum()):
                    raise InputError(f"traj({t}) must return {self.robot.dof} finite positions, got {out[0]!r}")
                return out[0]
        return self._q(t)

    def _fast_pair(self, k: int, R: np.ndarray, s: np.ndarray) -> tuple[float, float, float, float] | None:
        """Obstacle pair ``k`` (one that ``_fast["certify"]`` lists) measured and certified in one compiled
        call (:func:`._lever_kernels.pair_kernel`: GJK for the distance, then :meth:`_fast_certify`'s bounds
        on its witness points), at the placement and step of the last :meth:`_fast_bounds`:
        ``(distance [m], certified distance [m], speed bound of its gap [m/s], second-order cover [s])``, or
        None when the shapes touch or the hulls overlap (then :meth:`_exact` measures the depth); hulls apart
        whose inflations overlap give their exact negative distance (nothing certified: ``(d, d, inf, 0)``)."""
        f, eng, cfg = self._fast, self.eng, self.cfg
        e, p = divmod(k, eng.n_pieces)
        epts, einfl = f["elem_pts"][e]
        ppts, pinfl = f["piece_pts"][p]
        A, drift, h, omega, sc = cfg._last
        out = f["pair_out"]
        second, qd, acc = self._second_args(s)
        flag = f["pair_kernel"](
            eng._oMf[eng._frames[e]].homogeneous, epts, einfl, eng._piece_pose[p](), ppts, pinfl, eng.element_centre,
            e, cfg._O, A, drift, h, omega, sc, R, f["cols"], f["moves"], f["rho"], f["prism"], s, float(self.V[p]),
            second, qd, acc, f["between"], out)
        if flag == 2:
            return None
        eng.queries += 1
        if flag == 3:
            return float(out[5]), float(out[5]), math.inf, 0.0
        if flag < 0:
            raise Unprovable(f"a separating-plane bound or a speed bound is not finite at t = {self.t!r} s")
        lower, speed = float(out[0]), float(out[1])
        return float(out[5]), lower, speed, self._second_cover(lower, h, out, second)

    def _second_cover(self, lower: float, h: float, out: np.ndarray, second: bool) -> float:
        """The second-order cover [s] of a pair whose certified distance is ``lower`` (see :meth:`_fast_certify`;
        0 where it does not apply)."""
        cover = 0.0
        gap = lower - self.m
        if second and gap > 0.0 and h > 0.0:
            B = float(out[4])
            cover = h
            for rate in (float(out[2]), float(out[3])):  # forward and backward in time
                den = rate + math.sqrt(rate * rate + 2.0 * B * gap)
                if den > 0.0:
                    cover = min(cover, 2.0 * gap / den)
        return cover

    def _second_args(self, s: np.ndarray) -> tuple[bool, np.ndarray, np.ndarray]:
        """``(second, qd, acc)`` for the compiled pair certificate: whether the second-order step applies at
        the current sample, with the joint velocities and acceleration bound of :meth:`_motion` (or ``s``
        twice, unused, where it does not)."""
        motion = self._motion() if self._fast["second"] else None
        if motion is None:
            return False, s, s
        return True, motion[0], motion[1]

    def _motion(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The joint velocities at the current sample and a bound of the accelerations on its step
        ``[t - h, t + h]`` (computed once per sample), or None where they are not finite (first order only)."""
        got = self._motion_at
        if got is not None and got[0] == self._at:
            return got[1]
        t, h = self._at
        if not (math.isfinite(t) and h > 0.0):  # no sample under way: first order only
            return None
        times = self.traj.times
        qd = np.asarray(self.traj(t, 1), dtype=float).reshape(-1)
        acc = np.asarray(self.traj.speed_bound(max(t - h, float(times[0])), min(t + h, float(times[-1])), nu=2),
                         dtype=float).reshape(-1)
        dof = self.robot.dof
        ok = (qd.shape == (dof,) and acc.shape == (dof,) and math.isfinite(qd.sum())
              and acc.min() >= 0.0 and math.isfinite(acc.sum()))
        motion = (qd, acc) if ok else None
        self._motion_at = (self._at, motion)
        return motion
