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


def _has_second_derivative_bound(traj: Any) -> bool:
    """Whether ``traj.speed_bound`` takes ``nu=2`` (a bound of the second derivative; not part of
    :class:`~splineopt.geometry.protocol.TrajectoryLike`, so asked once)."""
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
    ``_reader``, ``_q`` and ``_speed``)."""

    #: whether a clear convex obstacle pair is measured by the compiled GJK with its certificate in one call
    #: (:meth:`_fast_pair`; False: coal measures it, :meth:`_fast_certify` certifies it; the tests compare them)
    FAST_PAIRS = True

    #: the compiled check of a reader's answer (:func:`._lever_kernels.state_flags`), loaded with the reader
    _flags: Any = None

    #: whether samples read the trajectory through its compiled reader when it has one (False: through
    #: ``traj(t)`` and ``traj.speed_bound`` only; the tests compare the two)
    USE_READER = True

    def _fast_setup(self) -> dict[str, Any] | None:
        """The arrays of the compiled sample bounds (:func:`._lever_kernels.prelude_kernel`), or None where
        they do not apply (no compiled loops, no static-regressor placement, no revolute joint): then
        :meth:`_bounds`, :meth:`_radii` and :meth:`_pair_speeds` answer one by one."""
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
            second=bool(SECOND_ORDER and cfg._all_revolute and _has_second_derivative_bound(self.traj)),
            elem_pts=[(_floats(pts).reshape(-1, 3), float(infl)) for pts, infl in eng._elem_points],
            piece_pts=[(_floats(pts).reshape(-1, 3), float(infl)) for pts, infl in eng._piece_points],
            kernel=k.prelude_kernel, jblk=_ints([i - 1 for i in cfg.joint_ids]), axes=_floats(cfg.axes),
            between=_floats(cfg.between), radius_rev=_floats(cfg.radius_rev), rho=_floats(cfg.sphere_radii),
            moves=_bools(cfg.moves), cols=_ints(cfg.cols), anc_rev=_floats(cfg.anc_rev),
            A=np.zeros((nr, 3)), out=np.zeros((n_el, dof)), drift=np.zeros((n_el, nr)), omega=np.zeros(nr),
            lb=np.zeros(n_pairs), L=np.zeros(n_pairs), **pieces, **pairs)

    def _fast_bounds(self, q: np.ndarray, t: float, h: float,
                     s: np.ndarray) -> tuple[list[float], np.ndarray, list[float]]:
        """:meth:`_bounds`, :meth:`_radii` and :meth:`_pair_speeds` of one sample in one compiled call (the
        same bounds; see :meth:`_fast_setup`).  Leaves the configuration radii ready for
        :meth:`ConfigRadii.normal_speed`, as :meth:`ConfigRadii.radii` does."""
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
                            drift, omega, lb, L)
        if not math.isfinite(total):
            if not np.all(np.isfinite(lb)):
                raise Unprovable(f"a bounding-sphere distance is not finite at t = {t!r} s")
            raise Unprovable("a speed bound of the robot's links is not finite")
        cfg._centres = centres
        cfg._last = (A, drift, float(h), omega, s[f["cols"]])
        return lb.tolist(), out, L.tolist()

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
        motion = self._motion() if f["second"] else None
        second = motion is not None
        qd, acc = motion if second else (s, s)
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
        # a member of the trajectory's type (not an attribute a wrapper forwards), reading this very object
        get = getattr(type(traj), "sampler", None)
        reader = get(traj, a, b) if callable(get) and self.USE_READER else None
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
        None when the shapes touch or overlap (then :meth:`_exact` measures the depth)."""
        f, eng, cfg = self._fast, self.eng, self.cfg
        e, p = divmod(k, eng.n_pieces)
        epts, einfl = f["elem_pts"][e]
        ppts, pinfl = f["piece_pts"][p]
        A, drift, h, omega, sc = cfg._last
        out = f["pair_out"]
        motion = self._motion() if f["second"] else None
        second = motion is not None
        qd, acc = motion if second else (s, s)
        flag = f["pair_kernel"](
            eng._oMf[eng._frames[e]].homogeneous, epts, einfl, eng._piece_pose[p](), ppts, pinfl, eng.element_centre,
            e, cfg._O, A, drift, h, omega, sc, R, f["cols"], f["moves"], f["rho"], f["prism"], s, float(self.V[p]),
            second, qd, acc, f["between"], out)
        if flag == 2:
            return None
        eng.queries += 1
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
