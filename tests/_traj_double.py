"""A test double of the trajectory protocol used by :func:`splineopt.check` (wraps scipy's CubicSpline)."""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline


class CubicTraj:
    """Clamped-free cubic spline through ``positions`` (n+1, dof) at ``times`` (n+1,), natural ends.

    ``speed_bound`` is exact per piece: |qdot| of a cubic piece is largest at an end of the sub-interval or
    at the root of qddot (qddot is linear on a piece).  ``knots_affecting`` follows the protocol's rule for a
    cubic interpolating spline: knots i with t_{i-2} < t_end and t_{i+2} > t_start.
    """

    def __init__(self, times, positions, bc_type="natural"):
        self.times = np.asarray(times, float)
        pos = np.asarray(positions, float)
        self._spline = CubicSpline(self.times, pos, axis=0, bc_type=bc_type)
        self._d1 = self._spline.derivative(1)
        self.dof = pos.shape[1]
        self.duration = float(self.times[-1] - self.times[0])
        self.speed_bound_calls = 0

    def __call__(self, t, nu=0):
        t_arr = np.asarray(t, float)
        out = self._spline(t_arr, nu)
        return out

    def speed_bound(self, t_start, t_end):
        self.speed_bound_calls += 1
        a, b = float(t_start), float(t_end)
        c = self._spline.c  # (4, n, dof), highest power first, local variable s = t - x_i
        x = self.times
        i0 = max(int(np.searchsorted(x, a, side="right")) - 1, 0)
        i1 = min(int(np.searchsorted(x, b, side="left")) - 1, len(x) - 2)
        best = np.abs(self._d1(np.array([a, b]))).max(axis=0)
        for i in range(i0, max(i0, i1) + 1):
            lo, hi = max(a, x[i]) - x[i], min(b, x[i + 1]) - x[i]
            # qddot = 6 c0 s + 2 c1 = 0  ->  s* = -c1 / (3 c0)
            c0, c1, c2 = c[0, i], c[1, i], c[2, i]
            with np.errstate(divide="ignore", invalid="ignore"):
                s_star = np.where(c0 != 0, -c1 / (3 * c0), lo)
            s_star = np.clip(s_star, lo, hi)
            for s in (np.full(self.dof, lo), np.full(self.dof, hi), s_star):
                v = np.abs(3 * c0 * s**2 + 2 * c1 * s + c2)
                best = np.maximum(best, v)
        return best

    def knots_affecting(self, t_start, t_end):
        t = self.times
        n = len(t) - 1
        idx = np.arange(n + 1)
        lo = t[np.clip(idx - 2, 0, n)]
        hi = t[np.clip(idx + 2, 0, n)]
        ok = ((lo < t_end) | (idx - 2 < 0)) & ((hi > t_start) | (idx + 2 > n))
        return idx[ok]
