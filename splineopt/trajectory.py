"""The trajectory value: one API over every spline engine, many joints at once.

A :class:`Trajectory` is immutable.  Its per-segment data live in persistent arrays
(:mod:`splineopt._pvec`), so :meth:`Trajectory.modify` returns a new trajectory in time independent of the
number of knots while the original stays exactly as it was, sharing every untouched coefficient.
"""

from __future__ import annotations

import logging
import math
from bisect import bisect_right
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _trig
from ._algebraic import bspline_control_points, hermite_cubic_coefficients, hermite_weights
from ._pieces import poly_abs_bound
from ._pvec import PObj, PVec
from ._validation import as_float, as_float_array, check_nu
from .errors import DomainError, MethodError, NonFiniteError

__all__ = ["Trajectory", "ENGINES"]

logger = logging.getLogger(__name__)

#: the engines :func:`splineopt.plan` accepts
ENGINES = ("bspline", "cubic", "trig3", "trig4")

#: relative inflation of speed_bound for the rounding of the bound and of an evaluation (a few ulp)
_BOUND_SAFETY = 1e-12

#: batch evaluation works through the points in chunks of this many (bounds temporary memory)
_CHUNK = 1 << 16


@dataclass
class _Context:
    """Data shared by a planned trajectory and every trajectory derived from it by modification.

    Everything here depends on the knot times only (never on positions), so it stays valid along the
    lineage: the B-spline knot vector and the caches of correction weights and patch gain matrices.
    """

    times: np.ndarray
    t_mid: np.ndarray
    tk: np.ndarray | None = None
    cache: dict = field(default_factory=dict)
    _tlist: list | None = None

    @property
    def tlist(self) -> list:
        """The knot times as a Python list: bisect on it beats numpy for one point (built on first use)."""
        if self._tlist is None:
            self._tlist = self.times.tolist()
        return self._tlist


class Trajectory:
    """A joint-space trajectory q(t) made of spline pieces between knots t_0 < ... < t_n.

    Create one with :func:`splineopt.plan`; change it with :meth:`modify`.  Call it to evaluate:
    ``traj(t)`` gives positions [rad], ``traj(t, nu)`` the nu-th time derivative ([rad/s], [rad/s²],
    [rad/s³] for nu = 1, 2, 3).  A scalar ``t`` gives shape (dof,), a 1-D array of k times gives (k, dof).

    Times outside [t_0, t_n] raise :class:`splineopt.DomainError` (no extrapolation).  At an interior knot
    the piece on the right is used (one-sided from the right; the last knot uses the last piece).

    Attributes
    ----------
    times : ndarray, shape (n+1,)
        Knot times [s] (read-only).
    engine : str
        ``"cubic"``, ``"bspline"``, ``"trig3"`` or ``"trig4"``.
    dof : int
        Number of joints.
    changed_span : tuple of float or None
        For a trajectory returned by :meth:`modify`: the open interval (ta, tb) [s] outside which it equals
        the trajectory it was made from, coefficient for coefficient.  ``None`` for a planned trajectory.
    """

    __slots__ = (
        "times", "engine", "dof", "changed_span", "_ctx", "_coef", "_m", "_scale", "_patches",
        "_ctrl", "_positions", "_plan_positions", "_v0", "_vn", "_history", "_pins",
    )

    def __init__(self) -> None:  # pragma: no cover - instances come from plan() and modify()
        raise TypeError("create trajectories with splineopt.plan(); modify them with Trajectory.modify()")

    @classmethod
    def _make(cls, *, ctx: _Context, engine: str, coef: PVec, m: int = 0, scale: float = 0.0,
              patches: PObj | None = None, ctrl: tuple | None = None,
              positions: np.ndarray | None = None, v0: np.ndarray, vn: np.ndarray,
              changed_span: tuple[float, float] | None = None, history: tuple = ()) -> Trajectory:
        obj = object.__new__(cls)
        obj.times = ctx.times
        obj.engine = engine
        obj.dof = coef.row_shape[-1]
        obj.changed_span = changed_span
        obj._ctx = ctx
        obj._coef = coef
        obj._m = m
        obj._scale = scale
        obj._patches = patches
        obj._ctrl = ctrl
        if positions is not None:
            positions.setflags(write=False)
        obj._positions = positions
        obj._plan_positions = positions
        obj._v0 = v0
        obj._vn = vn
        obj._history = history
        obj._pins = None
        return obj

    def _derive(self, *, coef: PVec | None = None, ctrl: tuple | None = None,
                patches: PObj | None = None) -> Trajectory:
        """A new trajectory sharing this one's data except for the given arrays (used by modifications)."""
        obj = object.__new__(Trajectory)
        obj.times = self.times
        obj.engine = self.engine
        obj.dof = self.dof
        obj.changed_span = None
        obj._ctx = self._ctx
        obj._coef = self._coef if coef is None else coef
        obj._m = self._m
        obj._scale = self._scale
        obj._patches = self._patches if patches is None else patches
        obj._ctrl = self._ctrl if ctrl is None else ctrl
        obj._positions = None
        obj._plan_positions = self._plan_positions
        obj._v0 = self._v0
        obj._vn = self._vn
        obj._history = self._history
        obj._pins = self._pins
        return obj

    # -- basic attributes ------------------------------------------------------------------------------
    @property
    def n_segments(self) -> int:
        """Number of knot intervals n."""
        return self.times.shape[0] - 1

    @property
    def duration(self) -> float:
        """t_n - t_0 [s]."""
        return float(self.times[-1] - self.times[0])

    @property
    def positions(self) -> np.ndarray:
        """The trajectory's value at every knot, shape (n+1, dof) [rad] (read-only).

        For a planned trajectory these are the planned positions; after a B-spline correction they also show
        the (small) effect on the neighbouring knots.
        """
        if self._positions is None:
            p = self(self.times)
            p.setflags(write=False)
            self._positions = p
        return self._positions

    @property
    def control_points(self) -> np.ndarray:
        """B-spline control points, shape (n+3, dof); row 0 is the paper's d_{-1} (bspline engine only)."""
        if self._ctrl is None:
            raise MethodError(f"control_points exist for engine 'bspline' only, this one is {self.engine!r}")
        base, log = self._ctrl
        if base is None:  # not solved at planning time (see planning.plan): eq. 7-9 on the plan data
            base = PVec(bspline_control_points(self.times, self._plan_positions, self._v0, self._vn))
            if not log:
                self._ctrl = (base, ())
        if log:
            # replay the corrections made since the last materialisation (modify() only logs them, so a
            # change costs O(1) whether or not anybody reads the control points)
            steps = []
            while log:
                log, step = log
                steps.append(step)
            d = np.array(base.to_array())
            for r_lo, delta in reversed(steps):
                d[r_lo : r_lo + delta.shape[0]] += delta
            base = PVec(d)
            self._ctrl = (base, ())
        return base.to_array()

    @property
    def knot_vector(self) -> np.ndarray:
        """The knot vector t' of Def. 2, shape (n+7,) [s] (bspline engine only, read-only)."""
        if self._ctx.tk is None:
            raise MethodError(f"knot_vector exists for engine 'bspline' only, this one is {self.engine!r}")
        return self._ctx.tk

    @property
    def modifications(self) -> tuple:
        """The :class:`~splineopt.ModificationRecord` s that made this trajectory from the planned one,
        oldest first."""
        out = []
        node = self._history
        while node:
            node, record = node
            out.append(record)
        return tuple(reversed(out))

    def __repr__(self) -> str:
        extra = f", changed_span={self.changed_span}" if self.changed_span is not None else ""
        return (f"Trajectory(engine={self.engine!r}, knots={self.times.shape[0]}, dof={self.dof}, "
                f"t=[{self.times[0]:g}, {self.times[-1]:g}] s{extra})")

    # -- evaluation ------------------------------------------------------------------------------------
    def segment_of(self, t: float) -> int:
        """Index k of the knot interval [t_k, t_{k+1}] used to evaluate time ``t`` [s]."""
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        return min(max(k, 0), self.times.shape[0] - 2)

    def __call__(self, t: Any, nu: int = 0) -> np.ndarray:
        if type(nu) is not int or not 0 <= nu <= 3:
            nu = check_nu(nu)
        if isinstance(t, (float, int, np.floating, np.integer)) and not isinstance(t, bool):
            tl = self._ctx.tlist
            tf = float(t)
            if not tl[0] <= tf <= tl[-1]:
                if not math.isfinite(tf):
                    raise NonFiniteError(f"t must be finite, got {tf}")
                raise DomainError(self._range_message(tf, tf))
            k = bisect_right(tl, tf) - 1
            if k >= len(tl) - 1:
                k = len(tl) - 2
            return self._eval_one(k, tf, nu)
        if np.ndim(t) == 0:
            tf = as_float("t", t)
            if not self.times[0] <= tf <= self.times[-1]:
                raise DomainError(self._range_message(tf, tf))
            return self._eval_one(self.segment_of(tf), tf, nu)
        ts = as_float_array("t", t, ndim=1)
        if ts.size == 0:
            return np.empty((0, self.dof))
        lo, hi = float(ts.min()), float(ts.max())
        if lo < self.times[0] or hi > self.times[-1]:
            raise DomainError(self._range_message(lo, hi))
        if ts.size <= _CHUNK:
            return self._eval_batch(ts, nu)
        out = np.empty((ts.size, self.dof))
        for a in range(0, ts.size, _CHUNK):
            out[a : a + _CHUNK] = self._eval_batch(ts[a : a + _CHUNK], nu)
        return out

    def _range_message(self, lo: float, hi: float) -> str:
        bad = lo if lo < self.times[0] else hi
        return (f"t must lie in the trajectory's domain [{self.times[0]!r}, {self.times[-1]!r}] s "
                f"(no extrapolation); got {bad!r}")

    def _eval_one(self, k: int, t: float, nu: int) -> np.ndarray:
        """Unchecked scalar evaluation on segment k."""
        if self._pins is not None and t == self._ctx.tlist[k] and k in self._pins:
            return self._pins[k]._eval_one(k, t, nu)
        if self._patches is not None and self._patches.count:
            patch = self._patches.get(k)
            if patch is not None:
                return patch.eval_one(self.times[k], self._ctx.t_mid[k], t, nu)
        if self._m:
            c = self._scale
            return _trig.evaluate_one(self._m, self._coef.row(k), c * (t - self._ctx.t_mid[k]), nu) * (c**nu)
        tl = self._ctx.tlist
        h = tl[k + 1] - tl[k]
        block = self._coef.rows(k, k + 2).reshape(4, -1)
        return block.T.dot(hermite_weights((t - tl[k]) / h, h, nu))

    def _eval_batch(self, ts: np.ndarray, nu: int) -> np.ndarray:
        """Unchecked batch evaluation of in-range times."""
        seg = np.searchsorted(self.times, ts, side="right") - 1
        np.clip(seg, 0, self.times.shape[0] - 2, out=seg)
        if self._m:
            c = self._scale
            s = c * (ts - self._ctx.t_mid[seg])
            table = self._coef._flat
            if table is not None:  # index the segment table directly: no (K, 2m, dof) gather
                out = _trig.evaluate(self._m, table, s, nu, seg=seg)
            else:
                out = _trig.evaluate(self._m, self._coef.take(seg), s, nu)
            out *= c**nu
        else:
            tk = self.times[seg]
            h = self.times[seg + 1] - tk
            w = hermite_weights((ts - tk) / h, h, nu)  # (4, K)
            block = self._coef.take_window(seg, 2).reshape(seg.size, 4, self.dof)
            out = np.einsum("jk,kjd->kd", w, block)
        patches = self._patches
        if patches is not None and patches.count:
            useg = np.unique(seg)
            if useg.size <= patches.count:
                found = [(int(k), patches.get(int(k))) for k in useg]
            else:
                found = patches.items()
            for k, patch in found:
                if patch is None:
                    continue
                sel = np.flatnonzero(seg == k)
                if sel.size:
                    out[sel] = patch.eval(self.times[k], self._ctx.t_mid[k], ts[sel], nu)
        if self._pins is not None:
            for k, parent in self._pins.items():
                hit = ts == self.times[k]
                if hit.any():
                    out[hit] = parent._eval_batch(ts, nu)[hit]
        return out

    def _pinned(self, span: tuple[float, float], t_now: float | None, parent: Trajectory) -> None:
        """Set the pinned knots of this trajectory, just derived from ``parent`` by a change on the open
        interval ``span``.

        When the change starts exactly at ``t_now`` (then a knot t_k), the new pieces would give slightly
        different values at t_k itself (and a different third derivative); instead, evaluation at exactly
        t_k is delegated to ``parent`` (to the trajectory the pin came from, if ``parent`` pins t_k too),
        so that the closed interval [t_0, t_now] stays bit-for-bit as it was, batch by batch.  Pins inside
        the closed span of a later change are dropped.  A pin keeps its source trajectory alive; there is
        at most one pin per knot.
        """
        lo, hi = span
        tl = self._ctx.tlist
        old = parent._pins or {}
        pins = {k: v for k, v in old.items() if not lo <= tl[k] <= hi}
        if t_now is not None and lo == t_now:
            k = bisect_right(tl, t_now) - 1
            pins[k] = old.get(k, parent)
        self._pins = pins or None

    # -- bounds and locality (used by collision certification and the planner) -----------------------
    def speed_bound(self, t_start: float, t_end: float, nu: int = 1) -> np.ndarray:
        """A guaranteed upper bound of |q^(nu)_j(t)| over t in [t_start, t_end], shape (dof,).

        The true maximum on cubic pieces (inflated by a relative 1e-12 for rounding); on trigonometric and
        quintic pieces the largest value on a 5-point grid of the sub-interval plus a guaranteed bound of
        the interpolation error (:func:`splineopt._trig.interval_bound`,
        :func:`splineopt._pieces.poly_abs_bound`), typically within a few per cent of the maximum.  Units
        [rad/s] for nu = 1.  Cost O(number of segments in the interval).
        """
        tl = self._ctx.tlist
        t_start, t_end = float(t_start), float(t_end)
        if not (math.isfinite(t_start) and math.isfinite(t_end)):
            raise NonFiniteError(f"t_start and t_end must be finite [s], got ({t_start}, {t_end})")
        a = max(t_start, tl[0])
        b = min(t_end, tl[-1])
        if b < a:
            a, b = b, a
        last = len(tl) - 2
        ka = min(bisect_right(tl, a) - 1, last)
        kb = min(bisect_right(tl, b) - 1, last)
        patches = self._patches
        if patches is not None and patches.count:
            found = [(k, patches.get(k)) for k in range(ka, kb + 1)]
            found = [(k, p) for k, p in found if p is not None]
        else:
            found = []
        if self._m:
            c = self._scale
            lo = np.maximum(a, self.times[ka : kb + 1])
            hi = np.minimum(b, self.times[ka + 1 : kb + 2])
            tm = self._ctx.t_mid[ka : kb + 1]
            bound = _trig.interval_bound(self._m, self._coef.rows(ka, kb + 1), c * (lo - tm), c * (hi - tm), nu)
            bound *= (c**nu) * (1.0 + _BOUND_SAFETY)
        else:
            knots = self._coef.rows(ka, kb + 2)
            if nu == 1 and ka == kb and not found and self._pins is None:
                return _cubic_speed_bound(knots, tl[ka + 1] - tl[ka], a - tl[ka], b - tl[ka])
            coef = hermite_cubic_coefficients(self.times[ka : kb + 2], knots[:, 0], knots[:, 1])
            segs = np.arange(ka, kb + 1)
            tls = self.times[segs]
            ua = np.maximum(a - tls, 0.0)
            ub = np.minimum(b, self.times[segs + 1]) - tls
            bound = poly_abs_bound(coef, ua, ub, nu)
        for k, patch in found:
            bound[k - ka] = patch.bound(tl[k], self._ctx.t_mid[k], max(a, tl[k]), min(b, tl[k + 1]), nu)
        if self._pins is not None:
            for k, parent in self._pins.items():
                if ka <= k <= kb and a <= tl[k] <= b:
                    at = parent._eval_batch(np.array([tl[k]]), nu)[0]
                    pinned = np.maximum(np.abs(parent._eval_one(k, tl[k], nu)), np.abs(at)) * (1.0 + _BOUND_SAFETY)
                    bound[k - ka] = np.maximum(bound[k - ka], pinned)
        return bound.max(axis=0)

    def reach(self, method: str | None = None, window: int = 2) -> int:
        """How many knot intervals each side of t_i a modification of knot i changes (the correction span)."""
        method = method or _DEFAULT_METHOD[self.engine]
        if self.engine == "bspline":
            return {"one-point": 2, "three-point": 3, "five-point": 4}.get(method, 2 + int(window))
        if method == "recompute":
            return self.n_segments
        return 1

    def knots_affecting(self, t_start: float, t_end: float, *, method: str | None = None,
                        window: int = 2) -> np.ndarray:
        """Knot indices whose modification (by ``method``, default: the engine's) can change the trajectory
        somewhere in the open interval (t_start, t_end) [s]."""
        t_start, t_end = as_float("t_start", t_start), as_float("t_end", t_end)
        r = self.reach(method, window)
        n = self.n_segments
        lo = int(np.searchsorted(self.times, t_start, side="right")) - 1  # t_lo <= t_start
        hi = int(np.searchsorted(self.times, t_end, side="left"))  # t_hi >= t_end
        return np.arange(max(lo - r + 1, 0), min(hi + r - 1, n) + 1)

    # -- modification ----------------------------------------------------------------------------------
    def modify(self, i: int | Sequence[int], m: Any, *, method: str | None = None, criterion: str = "S",
               window: int = 2, t_now: float | None = None) -> Trajectory:
        """A new trajectory whose knot ``i`` moved by ``m`` [rad], changed only near t_i.

        Parameters
        ----------
        i : int or sequence of int
            Knot index (0..n) or several distinct indices.
        m : array_like, shape (dof,) or (len(i), dof)
            Displacement of each knot [rad] (paper eq. 10: q_i_new = q_i_old + m_i).
        method : str, optional
            cubic: ``"trig3"`` (default), ``"trig4"``, ``"quintic"``, ``"recompute"``; bspline:
            ``"optimal"`` (default), ``"one-point"``, ``"three-point"``, ``"five-point"``; trig3 / trig4:
            ``"local"`` (default).
        criterion : {"S", "minmax", "L2"}
            Objective of the ``"optimal"`` B-spline correction (math.md §4).
        window : int
            Control points on each side of d_i that the ``"optimal"`` correction may move.
        t_now : float, optional
            The robot is already at ``t_now`` [s]: the trajectory on the closed interval [t_0, t_now] stays
            exactly as it was, bit for bit, for every derivative.  When the change starts exactly at
            ``t_now`` (a knot), the values at that instant are kept ("pinned") and the new pieces apply for
            t > t_now; derivatives of order 3 (and, by rounding, lower ones in the last bits) then jump at
            t_now.

        Returns
        -------
        Trajectory
            With ``changed_span`` set to the open interval that changed.
        """
        return _modify_impl().modify(self, i, m, method=method, criterion=criterion, window=window, t_now=t_now)

    def to_joint_trajectory(self, joint_names: Any = None, dt: float = 0.01, *, include_knots: bool = False):
        """Sample into the ROS ``trajectory_msgs/JointTrajectory`` layout (:func:`splineopt.io.to_joint_trajectory`).

        ``dt`` [s] is the sampling step; t_n is always included, every knot too with ``include_knots``.
        """
        from .io import to_joint_trajectory

        return to_joint_trajectory(self, joint_names=joint_names, dt=dt, include_knots=include_knots)

    def correction(self, i: int, *, method: str = "optimal", criterion: str = "S", window: int = 2,
                   t_now: float | None = None):
        """The B-spline correction for knot ``i`` per unit displacement (bspline engine only).

        Returns a :class:`splineopt.Correction` with the control-point ``indices`` (rows of
        :attr:`control_points`), their ``weights``, ``knot_effects`` (n+1,) — the change at every knot per
        unit m_i, 1 at i — and the changed ``span`` [s].  Weights depend on the knot times only and are
        cached per knot.
        """
        return _modify_impl().correction(self, i, method=method, criterion=criterion, window=window, t_now=t_now)


def _cubic_speed_bound(knots: np.ndarray, h: float, ua: float, ub: float) -> np.ndarray:
    """max |y'(u)| over [ua, ub] for one cubic Hermite piece with knot data ``knots`` (2, 2, dof) and length
    ``h`` [s]: the ends and the vertex of the quadratic y'.  Plain floats: for a handful of joints this beats
    a dozen small numpy calls."""
    (y0, v0), (y1, v1) = knots.tolist()
    out = []
    for a0, b0, a1, b1 in zip(y0, v0, y1, v1):
        delta = (a1 - a0) / h
        c2 = (3.0 * delta - 2.0 * b0 - b1) / h
        c3 = (b0 + b1 - 2.0 * delta) / (h * h)
        best = max(abs(b0 + ua * (2.0 * c2 + 3.0 * ua * c3)), abs(b0 + ub * (2.0 * c2 + 3.0 * ub * c3)))
        if c3 != 0.0:
            uv = -c2 / (3.0 * c3)
            if ua < uv < ub:
                best = max(best, abs(b0 + uv * (2.0 * c2 + 3.0 * uv * c3)))
        out.append(best * (1.0 + _BOUND_SAFETY))
    return np.array(out)


_MODIFY_MODULE: Any = None


def _modify_impl():
    """The modification module (imported on first use: it imports this one), kept once imported."""
    global _MODIFY_MODULE
    if _MODIFY_MODULE is None:
        from . import _modify

        _MODIFY_MODULE = _modify
    return _MODIFY_MODULE


_DEFAULT_METHOD = {"cubic": "trig3", "bspline": "optimal", "trig3": "local", "trig4": "local"}
