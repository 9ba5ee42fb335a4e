"""Trajectories whose base pieces are cubic Hermite segments stored as knot data (value and velocity per
knot): the evaluation and bounds shared by the cubic and the B-spline engines."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..splines.algebraic import hermite_cubic_coefficients, hermite_weights
from ..splines.pieces import poly_abs_bound
from .base import BOUND_SAFETY, Trajectory

__all__ = ["HermiteTrajectory", "HermiteSampler", "use_compiled_bounds"]

#: the compiled bound (:mod:`splineopt.splines._bound_kernels`) once :func:`use_compiled_bounds` loaded it
_kernel = None
#: the compiled sample reader (:func:`splineopt.splines._bound_kernels.hermite_state_kernel`), loaded with it
_state_kernel = None
#: the compiled batch evaluation (:func:`splineopt.splines._bound_kernels.hermite_eval_kernel`), loaded with it
_eval_kernel = None
#: the compiled bound of many intervals (:func:`splineopt.splines._bound_kernels.hermite_bounds_kernel`)
_bounds_kernel = None
#: whether :meth:`HermiteTrajectory.warm_up` loads it (set by :func:`use_compiled_bounds`; False: the numpy
#: path answers until it is turned on again)
_wanted = True


def use_compiled_bounds(on: bool = True) -> bool:
    """Answer :meth:`Trajectory.speed_bound` of cubic Hermite pieces (orders 1 and 2, no patch in the range)
    with the compiled loop of :mod:`splineopt.splines._bound_kernels` (the same bound, loaded with numba and
    its disk cache); ``on=False`` returns to the numpy path.  :meth:`HermiteTrajectory.warm_up` turns it on,
    which the certified check and the planner call before their clocks start (``import splineopt`` and the
    spline engines never import numba otherwise); after ``on=False`` it stays off until turned on again.
    Returns whether it is on."""
    global _kernel, _state_kernel, _eval_kernel, _bounds_kernel, _wanted
    _wanted = bool(on)
    if not on:
        _kernel = _state_kernel = _eval_kernel = _bounds_kernel = None
        return False
    if _kernel is None:
        try:
            from .._kernel_cache import guard

            guard()
            from ..splines import _bound_kernels as k
        except ImportError:  # numba is not installed: the numpy path answers
            return False
        k.warm_up()
        _kernel, _state_kernel, _eval_kernel = k.hermite_bound_kernel, k.hermite_state_kernel, k.hermite_eval_kernel
        _bounds_kernel = k.hermite_bounds_kernel
    return True


class HermiteSampler:
    """The compiled reader of :meth:`HermiteTrajectory.sampler`: the knot data of base pieces ``k_lo..k_hi``
    (no patch or pin among them) and the kernel that evaluates them."""

    __slots__ = ("source", "times", "knots", "k_lo", "k_hi", "dof", "safety", "_kernel")

    def __init__(self, source: HermiteTrajectory, knots: np.ndarray, k_lo: int, k_hi: int, kernel: Any) -> None:
        self.source = source  # the trajectory it reads (a wrapper delegating to it is another trajectory)
        self.times, self.knots, self.k_lo, self.k_hi = source.times, knots, k_lo, k_hi
        self.dof = int(knots.shape[2])
        self.safety = BOUND_SAFETY  # the relative inflation of the bounds (that of Trajectory.speed_bound)
        self._kernel = kernel

    def state(self, t: float, sa: float, sb: float, ha: float, hb: float) -> np.ndarray | None:
        """(4, dof): q(t), q'(t), the bound of |q'| on [sa, sb] and of |q''| on [ha, hb] (those of
        :meth:`Trajectory.speed_bound`, intervals clipped to the trajectory's times); None when a piece
        needed lies outside the reader's or ``t`` is outside the times."""
        out = np.empty((4, self.dof))
        if self._kernel(self.times, self.knots, self.k_lo, self.k_hi, t, sa, sb, ha, hb, self.safety, out) != 1:
            return None
        return out


class HermiteTrajectory(Trajectory):
    """Base of the engines with cubic Hermite base pieces; ``_coef`` holds (n+1, 2, dof) knot data and
    ``_patches`` an optional layer of pieces that replace segments."""

    __slots__ = ()

    def _eval_one(self, k: int, t: float, nu: int) -> np.ndarray:
        patches = self._patches
        if patches is not None and patches.count:
            patch = patches.get(k)
            if patch is not None:
                return patch.eval_one(self.times[k], self._ctx.t_mid[k], t, nu)
        tl = self._ctx.tlist
        h = tl[k + 1] - tl[k]
        block = self._coef.rows(k, k + 2).reshape(4, -1)
        return block.T.dot(hermite_weights((t - tl[k]) / h, h, nu))

    #: the compiled batch evaluation reads the knot data of the pieces between the first and the last time
    #: asked: where that range is longer than this many pieces per time (plus EVAL_SPAN_PAD), the numpy path
    #: answers (a few times spread over a long trajectory)
    EVAL_SPAN_PER_TIME, EVAL_SPAN_PAD = 4, 64

    def _eval_batch(self, ts: np.ndarray, nu: int, bounds: tuple[float, float] | None = None) -> np.ndarray:
        kern = _eval_kernel
        if kern is not None and ts.dtype == np.float64 and ts.ndim == 1 and ts.size:
            out = self._eval_compiled(kern, ts, nu, bounds)
            if out is not None:
                return out
        return self._eval_numpy(ts, nu)

    def _eval_compiled(self, kern: Any, ts: np.ndarray, nu: int,
                       bounds: tuple[float, float] | None = None) -> np.ndarray | None:
        """:meth:`_eval_batch` by the compiled kernel on the base pieces (the same values: the same operations
        in the same order), the patched segments then as the numpy path gives them; None where the pieces
        between the first and the last time are too many (see :attr:`EVAL_SPAN_PER_TIME`).  ``bounds``: the
        smallest and largest of ``ts`` [s], when the caller has them."""
        times = self.times
        last = times.shape[0] - 2
        lo, hi = (float(ts.min()), float(ts.max())) if bounds is None else bounds
        k_lo = min(max(int(times.searchsorted(lo, "right")) - 1, 0), last)
        k_hi = min(max(int(times.searchsorted(hi, "right")) - 1, 0), last)
        if k_hi - k_lo > self.EVAL_SPAN_PER_TIME * ts.size + self.EVAL_SPAN_PAD:
            return None
        knots = self._coef.rows(k_lo, k_hi + 2)
        if knots.dtype != np.float64 or not knots.flags.c_contiguous:
            knots = np.ascontiguousarray(knots, dtype=np.float64)
        out = np.empty((ts.size, self.dof))
        if kern(times, knots, k_lo, np.ascontiguousarray(ts), nu, out) != 1:
            return None
        patches = self._patches
        if patches is not None and patches.count:
            seg = np.searchsorted(times, ts, side="right") - 1
            np.minimum(np.maximum(seg, 0, out=seg), last, out=seg)
            self._apply_patches(out, ts, seg, nu)
        return out

    def _eval_numpy(self, ts: np.ndarray, nu: int) -> np.ndarray:
        """:meth:`_eval_batch` by numpy."""
        seg = np.searchsorted(self.times, ts, side="right") - 1
        np.minimum(np.maximum(seg, 0, out=seg), self.times.shape[0] - 2, out=seg)
        tk = self.times[seg]
        h = self.times[seg + 1] - tk
        w = hermite_weights((ts - tk) / h, h, nu)  # (4, K)
        block = self._coef.take_window(seg, 2).reshape(seg.size, 4, self.dof)
        out = np.einsum("jk,kjd->kd", w, block)
        patches = self._patches
        if patches is not None and patches.count:
            self._apply_patches(out, ts, seg, nu)
        return out

    def _apply_patches(self, out: np.ndarray, ts: np.ndarray, seg: np.ndarray, nu: int) -> None:
        """Overwrite the rows of ``out`` whose segment ``seg`` is patched with the patch's values."""
        patches = self._patches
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

    def warm_up(self) -> bool:
        """Load the compiled cubic Hermite bound (:func:`use_compiled_bounds`); see :meth:`Trajectory.warm_up`."""
        return _kernel is not None or (_wanted and use_compiled_bounds())

    #: base pieces the sampler holds beyond those of its span, each side (steps reach past a span's ends)
    SAMPLER_PAD = 2

    def _at_knots(self, lo: int, hi: int) -> np.ndarray | None:
        """q at the knots lo..hi-1 (hi - lo, dof): the knot data's values (what evaluation at t_k gives, its
        weights there being exactly 1 and 0), or None where a patch or a pin lies there (evaluate)."""
        patches = self._patches
        if (patches is not None and patches.count) or self._pins is not None or not _reads_as_hermite(type(self)):
            return None
        return self._coef.rows(lo, hi)[:, 0]

    def _position_range(self, t_start: float, t_end: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Per joint, the smallest and the largest Bezier control point [rad] of the base pieces that evaluation
        at times in [t_start, t_end] [s] reads: a cubic piece lies in the convex hull of its control points (y_k,
        y_k + h v_k / 3, y_{k+1} - h v_{k+1} / 3, y_{k+1} on a piece of length h), so every position there lies
        between them up to the evaluation's rounding.  None where a patch or a pin lies in the range, the
        engine reads its pieces otherwise, or the interval is not ordered."""
        if not t_start <= t_end or not _reads_as_hermite(type(self)):
            return None
        k_lo, k_hi = self.segment_of(t_start), self.segment_of(t_end)
        patches = self._patches
        if patches is not None and patches.count and any(patches.get(k) is not None for k in range(k_lo, k_hi + 1)):
            return None
        if self._pins is not None and any(k_lo <= k <= k_hi + 1 for k in self._pins):
            return None
        data = self._coef.rows(k_lo, k_hi + 2)  # (pieces + 1, 2, dof): y_k, v_k
        y, v = data[:, 0], data[:, 1]
        hv = (self.times[k_lo + 1 : k_hi + 2] - self.times[k_lo : k_hi + 1])[:, None] / 3.0
        inner = np.concatenate([y[:-1] + hv * v[:-1], y[1:] - hv * v[1:]])
        return np.minimum(y.min(axis=0), inner.min(axis=0)), np.maximum(y.max(axis=0), inner.max(axis=0))

    def _change_values(self, k_lo: int, C: np.ndarray, ts: np.ndarray, nu: int) -> np.ndarray | None:
        """The ``nu``-th derivative at the times ``ts`` [s] (1-D, within [t_0, t_n]) of the cubic Hermite
        pieces on this trajectory's knot times whose knot data are ``C`` (rows, 2, K) at knots k_lo.. and
        zero at every other knot: (len(ts), K).  Zero outside the pieces next to those knots (their data are
        all zero there); by the compiled evaluation where it is loaded, else by numpy (the same weights)."""
        times = self.times
        n = times.shape[0] - 1
        rows, _, K = C.shape
        lo, hi = max(k_lo - 1, 0), min(k_lo + rows, n)  # the zero-data knots on each side (where they exist)
        data = np.zeros((hi - lo + 1, 2, K))
        data[k_lo - lo:k_lo - lo + rows] = C
        out = np.zeros((ts.size, K))
        inside = ((ts > times[lo]) & (ts < times[hi])).nonzero()[0]
        if not inside.size:
            return out
        t_in = np.ascontiguousarray(ts[inside])
        kern = _eval_kernel
        if kern is not None:
            got = np.empty((inside.size, K))
            if kern(times, data, lo, t_in, nu, got) == 1:
                out[inside] = got
                return out
        seg = np.minimum(times.searchsorted(t_in, side="right") - 1, n - 1)  # pieces lo .. hi - 1
        tk = times[seg]
        h = times[seg + 1] - tk
        w = hermite_weights((t_in - tk) / h, h, nu)  # (4, T)
        r = seg - lo
        out[inside] = (w[0][:, None] * data[r, 0] + w[1][:, None] * data[r, 1] + w[2][:, None] * data[r + 1, 0]
                       + w[3][:, None] * data[r + 1, 1])
        return out

    def sampler(self, t_start: float, t_end: float) -> HermiteSampler | None:
        """The compiled reader of the base pieces over [t_start, t_end] [s] and ``SAMPLER_PAD`` more each side
        (see :meth:`Trajectory.sampler`); None without the compiled bounds, where a patch or a pinned knot
        lies among them, or for a subclass that evaluates or bounds its pieces its own way.  Costs O(pieces
        held)."""
        kern = _state_kernel
        if kern is None or not (math.isfinite(t_start) and math.isfinite(t_end)) or not _reads_as_hermite(type(self)):
            return None
        last = self.times.shape[0] - 2
        k_lo = max(self.segment_of(min(t_start, t_end)) - self.SAMPLER_PAD, 0)
        k_hi = min(self.segment_of(max(t_start, t_end)) + self.SAMPLER_PAD, last)
        patches = self._patches
        if patches is not None and patches.count and any(patches.get(k) is not None for k in range(k_lo, k_hi + 1)):
            return None
        if self._pins is not None and any(k_lo <= k <= k_hi + 1 for k in self._pins):
            return None
        knots = self._coef.rows(k_lo, k_hi + 2)
        if knots.dtype != np.float64 or not knots.flags.c_contiguous:
            knots = np.ascontiguousarray(knots, dtype=np.float64)
        return HermiteSampler(self, knots, k_lo, k_hi, kern)

    def speed_bounds(self, edges: np.ndarray, nu: int = 1) -> np.ndarray:
        """:meth:`speed_bound` on every interval ``[edges[i], edges[i + 1]]`` [s] (increasing, finite): (n, dof),
        row ``i`` the value :meth:`speed_bound` gives there -- in one compiled call where no patch or pin
        lies on the trajectory, else one call per interval."""
        edges = np.asarray(edges, dtype=float)
        kern = _bounds_kernel
        patches = self._patches
        if (kern is None or not (nu == 1 or nu == 2) or self._pins is not None
                or (patches is not None and patches.count) or edges.ndim != 1 or edges.size < 2
                or not np.all(np.isfinite(edges)) or not np.all(edges[1:] >= edges[:-1])):
            return super().speed_bounds(edges, nu)
        times = self.times
        last = times.shape[0] - 2
        a = np.minimum(np.maximum(edges[:-1], times[0]), times[-1])
        b = np.minimum(np.maximum(edges[1:], times[0]), times[-1])
        ka = np.minimum(np.searchsorted(times, a, side="right") - 1, last)
        kb = np.minimum(np.searchsorted(times, b, side="right") - 1, last)
        if b.size and not (np.all(b >= a) and ka.min() >= 0):
            return super().speed_bounds(edges, nu)
        knots = self._coef.rows(0, times.shape[0])
        if knots.dtype != np.float64 or not knots.flags.c_contiguous:
            knots = np.ascontiguousarray(knots, dtype=np.float64)
        return kern(times, knots, ka.astype(np.int64), kb.astype(np.int64), a, b, nu, BOUND_SAFETY,
                    np.empty((a.size, self.dof)))

    def _bound(self, ka: int, kb: int, a: float, b: float, nu: int) -> np.ndarray:
        tl = self._ctx.tlist
        patches = self._patches
        if patches is not None and patches.count:
            found = [(k, patches.get(k)) for k in range(ka, kb + 1)]
            found = [(k, p) for k, p in found if p is not None]
        else:
            found = []
        knots = self._coef.rows(ka, kb + 2)
        if _kernel is not None and not found and (nu == 1 or nu == 2):
            return _kernel(self.times, knots, ka, kb, a, b, nu, BOUND_SAFETY, np.empty(knots.shape[2]))
        if nu == 1 and ka == kb and not found:
            return _cubic_speed_bound(knots, tl[ka + 1] - tl[ka], a - tl[ka], b - tl[ka])
        coef = hermite_cubic_coefficients(self.times[ka : kb + 2], knots[:, 0], knots[:, 1])
        segs = np.arange(ka, kb + 1)
        tls = self.times[segs]
        ua = np.maximum(a - tls, 0.0)
        ub = np.minimum(b, self.times[segs + 1]) - tls
        bound = poly_abs_bound(coef, ua, ub, nu)
        for k, patch in found:
            bound[k - ka] = patch.bound(tl[k], self._ctx.t_mid[k], max(a, tl[k]), min(b, tl[k + 1]), nu)
        return bound.max(axis=0)


def _cubic_speed_bound(knots: np.ndarray, h: float, ua: float, ub: float) -> np.ndarray:
    """max |y'(u)| over [ua, ub] for one cubic Hermite piece with knot data ``knots`` (2, 2, dof) and length
    ``h`` [s]: the ends and the vertex of the quadratic y', inflated by BOUND_SAFETY.  Plain floats: for a
    handful of joints this beats a dozen small numpy calls."""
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
        out.append(best * (1.0 + BOUND_SAFETY))
    return np.array(out)


def _reads_as_hermite(cls: type) -> bool:
    """Whether ``cls`` evaluates and bounds its pieces as :class:`HermiteTrajectory` does (what the sampler
    computes), no member of either path overridden."""
    return (cls.__call__ is Trajectory.__call__ and cls.speed_bound is Trajectory.speed_bound
            and cls.segment_of is Trajectory.segment_of and cls._eval_one is HermiteTrajectory._eval_one
            and cls._bound is HermiteTrajectory._bound)
