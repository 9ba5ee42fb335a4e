"""Compiled loop (numba) of the cubic Hermite speed bound: :meth:`Trajectory.speed_bound` of the cubic and
B-spline engines on a run of base pieces (no patch among them), for the first and second derivatives.

It computes the bound of :func:`splineopt.splines.pieces.poly_abs_bound` on the power-basis coefficients of
:func:`splineopt.splines.algebraic.hermite_cubic_coefficients`, the same formulas in the same order: the exact
maximum of ``|y'|`` (ends and vertex) or ``|y''|`` (ends), inflated by a relative ``BOUND_SAFETY`` plus
``16 eps`` times the sum of the absolute terms for rounding.  Imported lazily
(:func:`splineopt.trajectory.hermite.use_compiled_bounds`), never by ``import splineopt``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["hermite_bound_kernel", "hermite_state_kernel", "hermite_eval_kernel", "warm_up"]

_EPS16 = 16.0 * float(np.finfo(float).eps)


@njit(cache=True)
def _bound_into(times, knots, koff, ka, kb, a, b, nu, safety, out):  # pragma: no cover
    """The bound of :func:`hermite_bound_kernel` with ``knots[r]`` the data of knot ``koff + r``."""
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
        r = k - koff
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


@njit(cache=True)
def hermite_bound_kernel(times, knots, ka, kb, a, b, nu, safety, out):  # pragma: no cover
    """max over the pieces ka..kb of the bound of |y^(nu)| (nu = 1 or 2) on [a, b] into ``out`` (dof,);
    ``knots`` (kb - ka + 2, 2, dof) are the knot values and velocities of knots ka..kb+1."""
    return _bound_into(times, knots, ka, ka, kb, a, b, nu, safety, out)


@njit(cache=True)
def hermite_bounds_kernel(times, knots, ka, kb, a, b, nu, safety, out):  # pragma: no cover
    """:func:`hermite_bound_kernel` on many intervals: row ``i`` of ``out`` (n, dof) bounds the pieces
    ``ka[i]..kb[i]`` on ``[a[i], b[i]]``; ``knots`` holds the data of knots 0.. on, covering every piece
    named (the same operations as one call per interval, so the same values)."""
    for i in range(out.shape[0]):
        _bound_into(times, knots, 0, ka[i], kb[i], a[i], b[i], nu, safety, out[i])
    return out


@njit(cache=True)
def _segment(times, t):  # pragma: no cover
    """bisect_right(times, t) - 1, at most the last segment (``t`` within the times)."""
    lo = 0
    hi = times.shape[0]
    while lo < hi:
        mid = (lo + hi) // 2
        if t < times[mid]:
            hi = mid
        else:
            lo = mid + 1
    k = lo - 1
    last = times.shape[0] - 2
    return k if k < last else last


@njit(cache=True)
def _range(times, t_start, t_end):  # pragma: no cover
    """The clipped interval [a, b] and its segments ka..kb, as :meth:`Trajectory.speed_bound` forms them."""
    a = t_start if t_start > times[0] else times[0]
    b = t_end if t_end < times[-1] else times[-1]
    if b < a:
        a, b = b, a
    return a, b, _segment(times, a), _segment(times, b)


@njit(cache=True)
def hermite_state_kernel(times, knots, k_lo, k_hi, t, sa, sb, ha, hb, safety, out):  # pragma: no cover
    """The sweep's trajectory values at one sample, for base pieces k_lo..k_hi (``knots``: the data of knots
    k_lo..k_hi+1, no patch or pin among them): ``out[0]`` = q(t), ``out[1]`` = q'(t), ``out[2]`` the bound
    of |q'| on [sa, sb] and ``out[3]`` that of |q''| on [ha, hb] (as :meth:`Trajectory.speed_bound`, the
    same bound as :func:`hermite_bound_kernel`).  Returns 1, or 0 (``out`` unset) when ``t`` is outside
    [t_0, t_n] or not finite, or a piece needed lies outside k_lo..k_hi: the caller then asks the trajectory.

    The values are those of the trajectory's own evaluation (the Hermite weights of
    :func:`splineopt.splines.algebraic.hermite_weights` summed in order; equal to its dot product up to
    rounding)."""
    if not (times[0] <= t <= times[-1]):  # also NaN
        return 0
    if not (abs(sa) < math.inf and abs(sb) < math.inf and abs(ha) < math.inf and abs(hb) < math.inf):
        return 0
    k = _segment(times, t)
    a1, b1, ka1, kb1 = _range(times, sa, sb)
    a2, b2, ka2, kb2 = _range(times, ha, hb)
    if k < k_lo or k > k_hi or ka1 < k_lo or kb1 > k_hi or ka2 < k_lo or kb2 > k_hi:
        return 0
    tk = times[k]
    h = times[k + 1] - tk
    s = (t - tk) / h
    s2 = s * s
    s3 = s2 * s
    w0 = 2.0 * s3 - 3.0 * s2 + 1.0
    w1 = (s3 - 2.0 * s2 + s) * h
    w2 = 3.0 * s2 - 2.0 * s3
    w3 = (s3 - s2) * h
    d0 = (6.0 * s2 - 6.0 * s) / h
    d1 = 3.0 * s2 - 4.0 * s + 1.0
    d2 = (6.0 * s - 6.0 * s2) / h
    d3 = 3.0 * s2 - 2.0 * s
    r = k - k_lo
    dof = out.shape[1]
    for j in range(dof):
        y0 = knots[r, 0, j]
        v0 = knots[r, 1, j]
        y1 = knots[r + 1, 0, j]
        v1 = knots[r + 1, 1, j]
        out[0, j] = w0 * y0 + w1 * v0 + w2 * y1 + w3 * v1
        out[1, j] = d0 * y0 + d1 * v0 + d2 * y1 + d3 * v1
    _bound_into(times, knots, k_lo, ka1, kb1, a1, b1, 1, safety, out[2])
    _bound_into(times, knots, k_lo, ka2, kb2, a2, b2, 2, safety, out[3])
    return 1


@njit(cache=True)
def hermite_eval_kernel(times, knots, k_lo, ts, nu, out):  # pragma: no cover
    """The nu-th derivative (nu = 0..3) of the cubic Hermite base pieces at every time ``ts[i]`` (within
    [t_0, t_n]) into ``out[i]`` (``knots``: the data of knots k_lo.. on, covering every piece needed): the
    weights of :func:`splineopt.splines.algebraic.hermite_weights`, formed with the same operations, summed
    in order -- the values of :meth:`HermiteTrajectory._eval_batch`'s numpy path.  Returns 1, or 0 (``out``
    unfinished) where a piece lies outside ``knots``."""
    m = knots.shape[0]
    dof = out.shape[1]
    for i in range(ts.shape[0]):
        t = ts[i]
        k = _segment(times, t)
        if k < 0:
            k = 0
        r = k - k_lo
        if r < 0 or r + 1 >= m:
            return 0
        tk = times[k]
        h = times[k + 1] - tk
        s = (t - tk) / h
        if nu == 0:
            s2 = s * s
            s3 = s2 * s
            w0, w1, w2, w3 = 2.0 * s3 - 3.0 * s2 + 1.0, (s3 - 2.0 * s2 + s) * h, 3.0 * s2 - 2.0 * s3, (s3 - s2) * h
        elif nu == 1:
            s2 = s * s
            w0, w1 = (6.0 * s2 - 6.0 * s) / h, 3.0 * s2 - 4.0 * s + 1.0
            w2, w3 = (6.0 * s - 6.0 * s2) / h, 3.0 * s2 - 2.0 * s
        elif nu == 2:
            w0, w1 = (12.0 * s - 6.0) / (h * h), (6.0 * s - 4.0) / h
            w2, w3 = (6.0 - 12.0 * s) / (h * h), (6.0 * s - 2.0) / h
        else:
            w0 = 12.0 / (h * h * h) + 0.0 * s
            w1 = 6.0 / (h * h) + 0.0 * s
            w2, w3 = -w0, w1
        for j in range(dof):
            out[i, j] = w0 * knots[r, 0, j] + w1 * knots[r, 1, j] + w2 * knots[r + 1, 0, j] + w3 * knots[r + 1, 1, j]
    return 1


def warm_up() -> None:
    """Compile (or load from the cache) the kernel on tiny inputs: with read-only and with writable times and
    knot data (a trajectory's arrays are read-only; a knot range over two storage blocks is a new array)."""
    for writable in (False, True):
        times, knots = np.array([0.0, 1.0]), np.zeros((2, 2, 1))
        for x in (times, knots):
            x.setflags(write=writable)
        for y in (knots, np.zeros((2, 2, 1))):
            hermite_bound_kernel(times, y, 0, 0, 0.0, 1.0, 1, 1e-12, np.zeros(1))
            hermite_bounds_kernel(times, y, np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros(1), np.ones(1), 1,
                                  1e-12, np.zeros((1, 1)))
            hermite_state_kernel(times, y, 0, 0, 0.5, 0.0, 1.0, 0.0, 1.0, 1e-12, np.zeros((4, 1)))
            hermite_eval_kernel(times, y, 0, np.array([0.5]), 0, np.zeros((1, 1)))
