"""Compiled loop (numba) of the cubic Hermite speed bound: :meth:`Trajectory.speed_bound` of the cubic and
B-spline engines on a run of base pieces (no patch among them), for the first and second derivatives.

It computes the bound of :func:`splineopt.splines.pieces.poly_abs_bound` on the power-basis coefficients of
:func:`splineopt.splines.algebraic.hermite_cubic_coefficients`, the same formulas in the same order: the exact
maximum of ``|y'|`` (ends and vertex) or ``|y''|`` (ends), inflated by a relative ``BOUND_SAFETY`` plus
``16 eps`` times the sum of the absolute terms for rounding.  Imported lazily
(:func:`splineopt.trajectory.hermite.use_compiled_bounds`), never by ``import splineopt``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["hermite_bound_kernel", "warm_up"]

_EPS16 = 16.0 * float(np.finfo(float).eps)


@njit(cache=True)
def hermite_bound_kernel(times, knots, ka, kb, a, b, nu, safety, out):  # pragma: no cover
    """max over the pieces ka..kb of the bound of |y^(nu)| (nu = 1 or 2) on [a, b] into ``out`` (dof,);
    ``knots`` (kb - ka + 2, 2, dof) are the knot values and velocities of knots ka..kb+1."""
    dof = out.shape[0]
    for j in range(dof):
        out[j] = 0.0
    for k in range(ka, kb + 1):
        tk = times[k]
        t1 = times[k + 1]
        h = t1 - tk
        ua = a - tk
        if ua < 0.0:
            ua = 0.0
        ub = (b if b < t1 else t1) - tk
        umax = abs(ua) if abs(ua) > abs(ub) else abs(ub)
        r = k - ka
        for j in range(dof):
            y0 = knots[r, 0, j]
            v0 = knots[r, 1, j]
            y1 = knots[r + 1, 0, j]
            v1 = knots[r + 1, 1, j]
            delta = (y1 - y0) / h
            c1 = v0
            c2 = (3.0 * delta - 2.0 * v0 - v1) / h
            c3 = (v0 + v1 - 2.0 * delta) / (h * h)
            if nu == 1:
                fa = abs(c1 + 2.0 * ua * c2 + 3.0 * (ua * ua) * c3)
                fb = abs(c1 + 2.0 * ub * c2 + 3.0 * (ub * ub) * c3)
                top = fa if fa > fb else fb
                qa = 3.0 * c3
                qb = 2.0 * c2
                if qa != 0.0:
                    uv = -qb / (2.0 * qa)
                    if uv < ua:
                        uv = ua
                    if uv > ub:
                        uv = ub
                    fv = abs(c1 + qb * uv + qa * uv * uv)
                    if fv > top:
                        top = fv
                sumb = abs(c1) + 2.0 * abs(c2) * umax + 3.0 * abs(c3) * (umax * umax)
            else:
                fa = abs(2.0 * c2 + 6.0 * ua * c3)
                fb = abs(2.0 * c2 + 6.0 * ub * c3)
                top = fa if fa > fb else fb
                sumb = 2.0 * abs(c2) + 6.0 * abs(c3) * umax
            val = top * (1.0 + safety) + _EPS16 * sumb
            cur = out[j]
            if cur == cur and not val <= cur:  # a NaN, once in, stays (and a new one gets in)
                out[j] = val
    return out


def warm_up() -> None:
    """Compile (or load from the cache) the kernel on tiny inputs: with read-only and with writable times and
    knot data (a trajectory's arrays are read-only; a knot range over two storage blocks is a new array)."""
    for writable in (False, True):
        times, knots = np.array([0.0, 1.0]), np.zeros((2, 2, 1))
        for x in (times, knots):
            x.setflags(write=writable)
        for y in (knots, np.zeros((2, 2, 1))):
            hermite_bound_kernel(times, y, 0, 0, 0.0, 1.0, 1, 1e-12, np.zeros(1))
