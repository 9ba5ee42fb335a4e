"""Trajectories whose base pieces are cubic Hermite segments stored as knot data (value and velocity per
knot): the evaluation and bounds shared by the cubic and the B-spline engines."""

from __future__ import annotations

import numpy as np

from ..splines.algebraic import hermite_cubic_coefficients, hermite_weights
from ..splines.pieces import poly_abs_bound
from .base import BOUND_SAFETY, Trajectory

__all__ = ["HermiteTrajectory", "use_compiled_bounds"]

#: the compiled bound (:mod:`splineopt.splines._bound_kernels`) once :func:`use_compiled_bounds` loaded it
_kernel = None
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
    global _kernel, _wanted
    _wanted = bool(on)
    if not on:
        _kernel = None
        return False
    if _kernel is None:
        try:
            from ..splines import _bound_kernels as k
        except ImportError:  # numba is not installed: the numpy path answers
            return False
        k.warm_up()
        _kernel = k.hermite_bound_kernel
    return True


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

    def _eval_batch(self, ts: np.ndarray, nu: int) -> np.ndarray:
        seg = np.searchsorted(self.times, ts, side="right") - 1
        np.clip(seg, 0, self.times.shape[0] - 2, out=seg)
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
        return out

    def warm_up(self) -> bool:
        """Load the compiled cubic Hermite bound (:func:`use_compiled_bounds`); see :meth:`Trajectory.warm_up`."""
        return _kernel is not None or (_wanted and use_compiled_bounds())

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
