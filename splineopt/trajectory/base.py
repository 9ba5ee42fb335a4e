"""The trajectory value type: one API over every spline engine, many joints at once.

:class:`Trajectory` is the base of a small family, one subclass per kind of base piece: cubic Hermite
pieces with a patch layer (:class:`~.cubic.CubicTrajectory`), the same pieces driven by control points
(:class:`~.bspline.BSplineTrajectory`) and trigonometric segments (:class:`~.trig.TrigTrajectory`).
The base class owns validation, the domain, the pins of :meth:`Trajectory.modify` and the bookkeeping of a
modification; a subclass supplies evaluation, the bound of one run of segments and its modification
methods, which hand the work to the kernels of :mod:`splineopt.modify`.
"""

from __future__ import annotations

import math
import threading
import time
from bisect import bisect_left, bisect_right
from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np

from .._validation import as_float, as_float_array, check_nu
from ..errors import DomainError, MethodError, NonFiniteError
from ..splines.lineage import Lineage, Pieces
from . import _args
from ._args import ModificationRecord
from .joint_trajectory import sample

__all__ = ["Trajectory", "BOUND_SAFETY"]

#: relative inflation of :meth:`Trajectory.speed_bound` for the rounding of the bound and of an evaluation
BOUND_SAFETY = 1e-12

#: batch evaluation works through the points in chunks of this many (bounds temporary memory)
_CHUNK = 1 << 16


class Trajectory:
    """A joint-space trajectory q(t) made of spline pieces between knots t_0 < ... < t_n.

    Create one with :func:`splineopt.plan`; change it with :meth:`modify`.  Call it to evaluate:
    ``traj(t)`` gives positions [rad], ``traj(t, nu)`` the nu-th time derivative ([rad/s], [rad/s²],
    [rad/s³] for nu = 1, 2, 3).  A scalar ``t`` gives shape (dof,), a 1-D array of k times gives (k, dof).

    Times outside [t_0, t_n] raise :class:`splineopt.DomainError` (no extrapolation).  At an interior knot
    the piece on the right is used (one-sided from the right; the last knot uses the last piece), except
    at a knot pinned by :meth:`modify` with ``t_now`` (see there).

    A trajectory is immutable: :meth:`modify` returns a new one and leaves this one exactly as it was,
    sharing every untouched coefficient (persistent storage), in time independent of the number of knots.

    Thread safety: trajectories may be evaluated, bounded and modified from several threads at once.
    Nothing observable changes after creation; the few values built on first use (``positions``, the
    B-spline ``control_points``, the lineage's knot list) are built under the lineage's lock, and the
    lineage's cache of correction data tolerates concurrent use (two threads may compute the same entry).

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

    #: the modification methods of the engine, its default first
    METHODS: ClassVar[tuple[str, ...]] = ()
    #: the fewest knots the engine accepts
    MIN_KNOTS: ClassVar[int] = 2
    #: whether :meth:`modify` adds to the trajectory a change linear in the displacements with every method,
    #: so that zero displacements give the trajectory itself, value for value (False: a method may replace
    #: pieces by another curve through the same knots, as the cubic engine's patches do)
    MODIFY_ADDS: ClassVar[bool] = False

    __slots__ = ("times", "engine", "dof", "changed_span", "_ctx", "_coef", "_patches", "_p", "_positions",
                 "_plan_positions", "_v0", "_vn", "_history", "_pins", "__weakref__")

    def __init__(self) -> None:  # pragma: no cover - instances come from plan() and modify()
        raise TypeError("create trajectories with splineopt.plan(); modify them with Trajectory.modify()")

    @classmethod
    def _make(cls, *, engine: str, pieces: Pieces, positions: np.ndarray, v0: np.ndarray,
              vn: np.ndarray) -> Trajectory:
        """A planned trajectory of this type (used by :func:`splineopt.plan`)."""
        obj = object.__new__(cls)
        obj.times = pieces.ctx.times
        obj.engine = engine
        obj.dof = pieces.coef.row_shape[-1]
        obj.changed_span = None
        obj._ctx = pieces.ctx
        obj._coef = pieces.coef
        obj._patches = pieces.patches
        obj._p = pieces
        positions.setflags(write=False)
        obj._positions = positions
        obj._plan_positions = positions
        obj._v0 = v0
        obj._vn = vn
        obj._history = ()
        obj._pins = None
        obj._init_engine(pieces)
        return obj

    def _init_engine(self, pieces: Pieces) -> None:
        """Set the subclass's own fields from the pieces."""

    def _pieces(self) -> Pieces:
        """This trajectory's pieces, as the kernels of :mod:`splineopt.modify` take them."""
        return self._p

    def _derive(self, pieces: Pieces) -> Trajectory:
        """A new trajectory of the same type sharing this one's data except for ``pieces``."""
        obj = object.__new__(type(self))
        obj.times = self.times
        obj.engine = self.engine
        obj.dof = self.dof
        obj.changed_span = None
        obj._ctx = self._ctx
        obj._coef = pieces.coef
        obj._patches = pieces.patches
        obj._p = pieces
        obj._positions = None
        obj._plan_positions = self._plan_positions
        obj._v0 = self._v0
        obj._vn = self._vn
        obj._history = self._history
        obj._pins = self._pins
        self._copy_engine(obj)
        return obj

    def _copy_engine(self, obj: Trajectory) -> None:
        """Copy the subclass's own fields into ``obj`` (a derived trajectory)."""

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
        p = self._positions
        if p is None:
            with _lock(self._ctx):
                if self._positions is None:
                    q = self(self.times)
                    q.setflags(write=False)
                    self._positions = q
                p = self._positions
        return p

    @property
    def control_points(self) -> np.ndarray:
        """B-spline control points, shape (n+3, dof); row 0 is the paper's d_{-1} (bspline engine only)."""
        raise MethodError(f"control_points exist for engine 'bspline' only, this one is {self.engine!r}")

    @property
    def knot_vector(self) -> np.ndarray:
        """The knot vector t' of Def. 2, shape (n+7,) [s] (bspline engine only, read-only)."""
        raise MethodError(f"knot_vector exists for engine 'bspline' only, this one is {self.engine!r}")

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
        tl = self._ctx.tlist
        k = bisect_right(tl, float(t)) - 1
        return min(max(k, 0), len(tl) - 2)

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
            if self._pins is not None and tf == tl[k] and k in self._pins:
                return self._pins[k]._eval_one(k, tf, nu)
            return self._eval_one(k, tf, nu)
        if type(t) is np.ndarray and t.dtype == np.float64 and t.ndim == 1 and t.size:
            # a float array in the domain (NaN fails the comparison): no conversion, one min and one max (the
            # times array, not the lazily built list: this runs under the lineage's lock too)
            times = self.times
            lo, hi = float(t.min()), float(t.max())
            if times[0] <= lo and hi <= times[-1]:
                if t.size <= _CHUNK:
                    return self._eval_pinned(t, nu, (lo, hi))
        if np.ndim(t) == 0:
            tf = as_float("t", t)
            if not self.times[0] <= tf <= self.times[-1]:
                raise DomainError(self._range_message(tf, tf))
            return self(tf, nu)
        ts = as_float_array("t", t, ndim=1)
        if ts.size == 0:
            return np.empty((0, self.dof))
        lo, hi = float(ts.min()), float(ts.max())
        if lo < self.times[0] or hi > self.times[-1]:
            raise DomainError(self._range_message(lo, hi))
        if ts.size <= _CHUNK:
            return self._eval_pinned(ts, nu)
        out = np.empty((ts.size, self.dof))
        for a in range(0, ts.size, _CHUNK):
            out[a : a + _CHUNK] = self._eval_pinned(ts[a : a + _CHUNK], nu)
        return out

    def _range_message(self, lo: float, hi: float) -> str:
        bad = lo if lo < self.times[0] else hi
        return (f"t must lie in the trajectory's domain [{self.times[0]!r}, {self.times[-1]!r}] s "
                f"(no extrapolation); got {bad!r}")

    def _eval_one(self, k: int, t: float, nu: int) -> np.ndarray:
        """Unchecked scalar evaluation on segment k (pins not applied)."""
        raise NotImplementedError

    def _eval_batch(self, ts: np.ndarray, nu: int, bounds: tuple[float, float] | None = None) -> np.ndarray:
        """Unchecked batch evaluation of in-range times (pins not applied); ``bounds``: their smallest and
        largest [s] when the caller has them."""
        raise NotImplementedError

    def _eval_pinned(self, ts: np.ndarray, nu: int, bounds: tuple[float, float] | None = None) -> np.ndarray:
        """Batch evaluation with the pinned knots answered by the trajectory each pin came from (``bounds``: as
        for :meth:`_eval_batch`)."""
        out = self._eval_batch(ts, nu, bounds)
        if self._pins is not None:
            for k, source in self._pins.items():
                hit = ts == self.times[k]
                if hit.any():
                    out[hit] = source._eval_pinned(ts, nu)[hit]
        return out

    # -- bounds and locality (used by collision certification and the planner) -----------------------
    def speed_bound(self, t_start: float, t_end: float, nu: int = 1) -> np.ndarray:
        """A guaranteed upper bound of |q^(nu)_j(t)| over t in [t_start, t_end] (its part in the domain; an
        interval wholly outside the domain: the nearest end), shape (dof,).

        The true maximum on cubic pieces (inflated by a relative 1e-12 for rounding); on trigonometric and
        quintic pieces the largest value on a 5-point grid of the sub-interval plus a guaranteed bound of
        the interpolation error (:func:`splineopt.splines.trig_bounds.interval_bound`,
        :func:`splineopt.splines.pieces.poly_abs_bound`), typically within a few per cent of the maximum.
        Units [rad/s] for nu = 1.  Cost O(number of segments in the interval).
        """
        tl = self._ctx.tlist
        t_start, t_end = float(t_start), float(t_end)
        if not (math.isfinite(t_start) and math.isfinite(t_end)):
            raise NonFiniteError(f"t_start and t_end must be finite [s], got ({t_start}, {t_end})")
        # the part of the interval in the domain (an interval wholly outside it: the nearest end)
        a = min(max(t_start, tl[0]), tl[-1])
        b = min(max(t_end, tl[0]), tl[-1])
        if b < a:
            a, b = b, a
        last = len(tl) - 2
        ka = min(bisect_right(tl, a) - 1, last)
        kb = min(bisect_right(tl, b) - 1, last)
        bound = self._bound(ka, kb, a, b, nu)
        if self._pins is not None:
            for k, source in self._pins.items():
                if ka <= k <= kb and a <= tl[k] <= b:
                    at = np.maximum(np.abs(source(tl[k], nu)), np.abs(source(np.array([tl[k]]), nu)[0]))
                    bound = np.maximum(bound, at * (1.0 + BOUND_SAFETY))
        return bound

    def speed_bounds(self, edges: np.ndarray, nu: int = 1) -> np.ndarray:
        """:meth:`speed_bound` on every interval ``[edges[i], edges[i + 1]]`` [s]: (len(edges) - 1, dof)."""
        edges = np.asarray(edges, dtype=float).reshape(-1)
        out = np.empty((max(edges.size - 1, 0), self.dof))
        for i in range(out.shape[0]):
            out[i] = self.speed_bound(edges[i], edges[i + 1], nu)
        return out

    def _bound(self, ka: int, kb: int, a: float, b: float, nu: int) -> np.ndarray:
        """Guaranteed bound of |q^(nu)| on [a, b] within segments ka..kb, shape (dof,) (pins not applied)."""
        raise NotImplementedError

    def warm_up(self) -> bool:
        """Load the compiled code :meth:`speed_bound` uses, if this engine has any (once per process; the
        certified check and the planner call it before their clocks start).  Returns whether it is in use."""
        return False

    def sampler(self, t_start: float, t_end: float) -> Any:
        """A compiled reader of this trajectory near [t_start, t_end] [s] for the certified sweep, or None
        (this engine has none, or a piece there is not one it reads): an object whose ``state(t, sa, sb, ha,
        hb)`` returns an array (4, dof) -- q(t), q'(t), :meth:`speed_bound` on [sa, sb] and its second
        derivative's on [ha, hb] -- or None where it cannot answer (then ask the trajectory itself).  It
        reads the trajectory as it is now; a later modification makes a new trajectory, not a new state of
        this one."""
        return None

    def reach(self, method: str | None = None, window: int = 2) -> int:
        """How many knot intervals each side of t_i a modification of knot i changes (the correction span)."""
        return 1

    def knots_affecting(self, t_start: float, t_end: float, *, method: str | None = None,
                        window: int = 2) -> np.ndarray:
        """Knot indices whose modification (by ``method``, default: the engine's) can change the trajectory
        somewhere in the open interval (t_start, t_end) [s]."""
        t_start, t_end = as_float("t_start", t_start), as_float("t_end", t_end)
        r = self.reach(method, window)
        n = self.n_segments
        tl = self._ctx.tlist
        lo = bisect_right(tl, t_start) - 1  # t_lo <= t_start
        hi = bisect_left(tl, t_end)  # t_hi >= t_end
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
            ``t_now`` (a knot), the values at that instant are kept ("pinned": answered by the trajectory
            they come from) and the new pieces apply for t > t_now; the third derivative (and, by
            rounding, lower ones in the last bits) then jumps at t_now.

        Returns
        -------
        Trajectory
            With ``changed_span`` set to the open interval that changed.
        """
        knots = _args.check_knots(self.n_segments, i)
        disp = _args.check_displacements(self.dof, knots, m)
        method = _args.check_method(self.engine, self.METHODS, method)
        window, t_now = _args.check_common(self.times, criterion, window, t_now)
        _args.check_not_past(self.times, knots, t_now)
        if len(knots) > 1:
            order = sorted(range(len(knots)), key=knots.__getitem__)
            if order != list(range(len(knots))):
                knots = [knots[j] for j in order]
                disp = disp[order]
        new, span = self._modified(knots, disp, method, criterion, window, t_now)
        disp.setflags(write=False)
        new.changed_span = span
        new._plan_positions = self._plan_positions
        record = ModificationRecord(tuple(knots), disp, method, span, criterion, window, t_now)
        new._history = (self._history, record)
        new._pin(span, t_now, self)
        return new

    def _at_knots(self, lo: int, hi: int) -> np.ndarray | None:
        """q at the knots lo..hi-1 without evaluation where the engine stores it (None: evaluate)."""
        return None

    def _position_range(self, t_start: float, t_end: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Per joint, a lower and an upper bound [rad] of every position the trajectory gives at times in
        [t_start, t_end] [s], from its pieces' data without evaluation, or None where the engine has none
        (evaluate instead)."""
        return None

    def _unit_change(self, knots: list[int], *, method: str | None = None, criterion: str = "S", window: int = 2,
                     t_now: float | None = None) -> Any:
        """The change :meth:`modify` of ``knots`` makes per unit displacement of each, as knot data an
        engine can evaluate (:meth:`_change_values`), or None where the engine has none (its change is not
        a sum of fixed pieces: ask :meth:`modify`)."""
        return None

    def _change_values(self, k_lo: int, C: np.ndarray, ts: np.ndarray, nu: int) -> np.ndarray | None:
        """The values of a :meth:`_unit_change` at ``ts`` (see the engines that have one), or None."""
        return None

    def prepare_modifications(self, method: str | None = None, *, criterion: str = "S", window: int = 2,
                              t_now: float | None = None) -> float:
        """Compute and keep what the first :meth:`modify` at each knot would compute: the correction weights
        or patch maps of every knot after ``t_now``, for one method, all at once (vectorised, O(n)).

        Afterwards the first modification of any prepared knot by ``method`` costs what a repeated one does.
        The data depend on the knot times only, so they live in the trajectory's lineage: every trajectory
        :meth:`modify` makes from this one (and from those) uses them too; a second call with the same
        arguments returns at once.  Single-knot modifications are prepared, the end knots too; several knots
        moved together use the single-knot data on the B-spline engine, and the patch over their cluster of
        segments on the others, prepared for clusters of 3 and 4 segments (two or three nearby knots:
        :data:`splineopt.modify.patches.RUN_SEGMENTS`) and computed on first use for longer ones.  With
        ``method="optimal"`` the windows shrunk by any later ``t_now`` are prepared too.  Knots where the
        method is not defined (``"five-point"`` off uniform knots, say) or a patch is ill-conditioned are
        left out: modifying them raises or warns as before.  Memory: about 0.1–0.8 kB per knot for the B-spline
        corrections, 5–11 kB per knot for the patch maps (held as long as the lineage lives).

        Parameters
        ----------
        method : str, optional
            One of the engine's methods (:data:`splineopt.trajectory.METHODS`); None takes the engine's
            default.  ``"recompute"`` needs nothing (a global solve).
        criterion : {"S", "minmax", "L2"}, optional
            For ``method="optimal"`` (checked for every method, as in :meth:`modify`).
        window : int, optional
            Half-width of the row window of ``method="optimal"`` [control points each side], >= 1.
        t_now : float, optional
            Time [s] in [t_0, t_n] the robot has reached: knots at or before it are not prepared.

        Returns
        -------
        float
            The time the preparation took [s] (wall clock).

        Raises
        ------
        MethodError
            ``method`` is not one of the engine's, or ``criterion`` unknown.
        InputError, DomainError
            ``window`` not an integer >= 1; ``t_now`` not a finite time in [t_0, t_n].
        """
        t0 = time.perf_counter()
        method = _args.check_method(self.engine, self.METHODS, method)
        window, t_now = _args.check_common(self.times, criterion, window, t_now)
        k_first = 0 if t_now is None else int(np.searchsorted(self.times, t_now, side="right"))
        self._prepare(method, criterion, window, k_first)
        return time.perf_counter() - t0

    def _prepare(self, method: str, criterion: str, window: int, k_first: int) -> None:
        """The engine's part of :meth:`prepare_modifications` (validated arguments)."""

    def _modified(self, knots: list[int], disp: np.ndarray, method: str, criterion: str, window: int,
                  t_now: float | None) -> tuple[Trajectory, tuple[float, float]]:
        """The engine's modification (validated, sorted arguments): the new trajectory and changed span."""
        raise NotImplementedError

    def _pin(self, span: tuple[float, float], t_now: float | None, parent: Trajectory) -> None:
        """Set the pinned knots of this trajectory, just derived from ``parent`` by a change on the open
        interval ``span``.

        When the change starts exactly at ``t_now`` (then a knot t_k), the new pieces would give slightly
        different values at t_k itself (and a different third derivative); evaluation at exactly t_k is
        instead answered by ``parent`` (by the trajectory the pin came from, if ``parent`` pins t_k too),
        so that [t_0, t_now] stays bit-for-bit as it was, batch by batch.  Pins inside the closed span of a
        later change are dropped.  A pin keeps its source trajectory alive; there is at most one per knot.
        """
        lo, hi = span
        if parent._pins is None and lo != t_now:  # the common case: nothing pinned, nothing to pin
            return
        tl = self._ctx.tlist
        old = parent._pins or {}
        pins = {k: v for k, v in old.items() if not lo <= tl[k] <= hi}
        if t_now is not None and lo == t_now:
            k = bisect_right(tl, t_now) - 1
            pins[k] = old.get(k, parent)
        self._pins = pins or None

    def to_joint_trajectory(self, joint_names: Any = None, dt: float = 0.01, *, include_knots: bool = False,
                            t_start: float | None = None):
        """Sample into the ROS ``trajectory_msgs/JointTrajectory`` layout (:func:`splineopt.io.to_joint_trajectory`).

        ``dt`` [s] is the sampling step; t_n is always included, every knot too with ``include_knots``; with
        ``t_start`` [s] only [t_start, t_n], timed from ``t_start``.
        """
        return sample(self, joint_names=joint_names, dt=dt, include_knots=include_knots, t_start=t_start)

    def correction(self, i: int, *, method: str = "optimal", criterion: str = "S", window: int = 2,
                   t_now: float | None = None):
        """The B-spline correction for knot ``i`` per unit displacement (bspline engine only).

        Returns a :class:`splineopt.Correction` with the control-point ``indices`` (rows of
        :attr:`control_points`), their ``weights``, ``knot_effects`` (n+1,) — the change at every knot per
        unit m_i, 1 at i — and the changed ``span`` [s].  Weights depend on the knot times only and are
        cached per knot.
        """
        raise MethodError(f"correction() exists for engine 'bspline' only, this one is {self.engine!r}")


def _lock(ctx: Lineage) -> threading.Lock:
    """The lineage's lock, which guards the values built on first use."""
    return ctx.lock

