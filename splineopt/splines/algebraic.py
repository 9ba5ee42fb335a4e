"""Planning of the algebraic engines: the clamped cubic spline (paper 2.1) and the interpolating cubic
B-spline (paper 2.3, eq. 7-9 with the end-condition factor 1/3 of math.md §3).

Both solves are tridiagonal, O(n) in time and memory, for all joints at once.  The pieces of both engines
are cubic Hermite pieces stored as knot data (value and velocity at every knot, :func:`hermite_weights`);
the B-spline's knot data follow from its control points (:func:`bspline_knot_hermite`), which is how its
corrections change the pieces.
"""

from __future__ import annotations

from typing import Any

import numpy as np

_DGTSV: Any = None


def _dgtsv() -> Any:
    """LAPACK's dgtsv; scipy.linalg is imported on the first plan, not with the package."""
    global _DGTSV
    if _DGTSV is None:
        from scipy.linalg import lapack

        _DGTSV = lapack.dgtsv
    return _DGTSV


def _tridiag_solve(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve a tridiagonal system for many right-hand sides (LAPACK gtsv, no pivoting issues here:
    every system solved in this module is strictly diagonally dominant).  All arguments are overwritten
    (pass ``rhs`` in Fortran order to spare LAPACK a copy)."""
    if diag.size == 1:
        return rhs / diag[0]
    _, _, _, x, info = _dgtsv()(lower, diag, upper, rhs, overwrite_dl=True, overwrite_d=True,
                                    overwrite_du=True, overwrite_b=True)
    if info != 0:  # pragma: no cover - impossible for diagonally dominant systems
        raise np.linalg.LinAlgError(f"tridiagonal solve failed (LAPACK info {info})")
    return x


def clamped_cubic_velocities(times: np.ndarray, q: np.ndarray, v0: np.ndarray, vn: np.ndarray,
                             out: np.ndarray | None = None) -> np.ndarray:
    """Knot velocities [rad/s] of the clamped cubic spline (C² at the interior knots, eq. 2-3).

    Parameters
    ----------
    times : ndarray, shape (n+1,)
        Knot times [s], strictly increasing.
    q : ndarray, shape (n+1, dof)
        Knot positions [rad].
    v0, vn : ndarray, shape (dof,)
        End velocities [rad/s].
    out : ndarray, shape (n+1, dof), optional
        Where to write the result (a strided view is fine).
    """
    h = np.diff(times)
    delta = np.diff(q, axis=0)
    delta /= h[:, None]
    n = h.size
    v = np.empty_like(q) if out is None else out
    v[0] = v0
    v[-1] = vn
    if n == 1:
        return v
    # row i (knot 1..n-1): h_i v_{i-1} + 2 (h_{i-1} + h_i) v_i + h_{i-1} v_{i+1} = 3 (h_i D_{i-1} + h_{i-1} D_i)
    hl, hr = h[:-1], h[1:]
    rhs = np.empty((n - 1, q.shape[1]), order="F")  # LAPACK's layout: no copy inside gtsv
    np.multiply(delta[:-1], hr[:, None], out=rhs)
    delta[1:] *= hl[:, None]
    rhs += delta[1:]
    rhs *= 3.0
    rhs[0] -= hr[0] * v0
    rhs[-1] -= hl[-1] * vn
    diag = 2.0 * (hl + hr)
    v[1:-1] = _tridiag_solve(hr[1:].copy(), diag, hl[:-1].copy(), rhs)
    return v


def hermite_cubic_coefficients(times: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Ascending power-basis coefficients (n, 4, dof) of the cubic Hermite pieces in u = t - t_k."""
    h = np.diff(times)[:, None]
    delta = np.diff(q, axis=0) / h
    coef = np.empty((h.shape[0], 4, q.shape[1]))
    coef[:, 0] = q[:-1]
    coef[:, 1] = v[:-1]
    coef[:, 2] = (3.0 * delta - 2.0 * v[:-1] - v[1:]) / h
    coef[:, 3] = (v[:-1] + v[1:] - 2.0 * delta) / (h * h)
    return coef


def hermite_weights(s, h, nu: int):
    """Weights of (y_k, v_k, y_{k+1}, v_{k+1}) in the nu-th time derivative of the cubic Hermite piece at
    normalised position s = (t - t_k) / h, h = t_{k+1} - t_k [s].  Scalar s gives a tuple of 4, an array
    s of shape (K,) an array (4, K).  At s = 0 the value weights are exactly (1, 0, 0, 0).
    """
    if nu == 0:
        s2 = s * s
        s3 = s2 * s
        w = (2.0 * s3 - 3.0 * s2 + 1.0, (s3 - 2.0 * s2 + s) * h, 3.0 * s2 - 2.0 * s3, (s3 - s2) * h)
    elif nu == 1:
        s2 = s * s
        w = ((6.0 * s2 - 6.0 * s) / h, 3.0 * s2 - 4.0 * s + 1.0, (6.0 * s - 6.0 * s2) / h, 3.0 * s2 - 2.0 * s)
    elif nu == 2:
        w = ((12.0 * s - 6.0) / (h * h), (6.0 * s - 4.0) / h, (6.0 - 12.0 * s) / (h * h), (6.0 * s - 2.0) / h)
    else:
        a = 12.0 / (h * h * h) + 0.0 * s
        b = 6.0 / (h * h) + 0.0 * s
        w = (a, b, -a, b)
    if np.ndim(s):  # every weight is an array of s's shape (h a scalar or of that shape)
        return np.array(w)
    return w


def bspline_control_points(times: np.ndarray, q: np.ndarray, v0: np.ndarray, vn: np.ndarray) -> np.ndarray:
    """Control points (n+3, dof) of the interpolating cubic B-spline, eq. 7-9 with c_1, c_2 of math.md §3.

    Row 0 is d_{-1} = q_0, row n+2 is d_{n+1} = q_n; rows 1 and n+1 (d_0, d_n) carry the end velocities:
    c_1 = q_0 + v_0 (t_1 - t_0) / 3 and c_2 = q_n + v_n (t_{n-1} - t_n) / 3.
    """
    n = times.size - 1
    dt = np.zeros(n + 2)  # dt[j + 1] = Δt_j for j = -1..n, zero outside 0..n-1 (eq. 7)
    dt[1:-1] = np.diff(times)
    d = np.empty((n + 3, q.shape[1]))
    d[0] = q[0]
    d[-1] = q[-1]
    d[1] = q[0] + v0 * dt[1] / 3.0
    d[-2] = q[-1] - vn * dt[n] / 3.0
    if n >= 2:
        j = np.arange(n)  # i = 0..n-1
        big = dt[j] + dt[j + 1] + dt[j + 2]  # Δ_i
        alpha = dt[j + 1] ** 2 * big  # α_i
        i = np.arange(n - 1)  # i = 0..n-2
        dti, dti1 = dt[i + 1], dt[i + 2]
        beta = dti1 * (dti + dt[i]) * big[i + 1] + dti * (dti1 + dt[i + 3]) * big[i]  # β_i (eq. 8)
        gamma = (dti1 + dti) * big[i] * big[i + 1]  # γ_i (eq. 8)
        # row for knot k = 1..n-1: α_k d_{k-1} + β_{k-1} d_k + α_{k-1} d_{k+1} = γ_{k-1} q_k  (eq. 9)
        k = np.arange(1, n)
        lo = alpha[k] / gamma
        up = alpha[k - 1] / gamma
        dia = beta / gamma
        rhs = q[1:-1].copy()
        rhs[0] -= lo[0] * d[1]
        rhs[-1] -= up[-1] * d[-2]
        d[2:-2] = _tridiag_solve(lo[1:].copy(), dia.copy(), up[:-1].copy(), rhs)
    return d


def knot_basis(a: np.ndarray, b: np.ndarray, c: np.ndarray, e: np.ndarray, f: np.ndarray):
    """The cubic B-spline basis at a simple knot t_k and its derivative's weights, from the knots
    ``a, b, c, e, f`` = t_{k-2}, t_{k-1}, t_k, t_{k+1}, t_{k+2} [s] (arrays of one shape).

    Returns ``(n0, n1, n2, wl, wr)``: the values of rows k, k+1, k+2 (Cox-de Boor at a knot:
    N_k = (e-c)^2/((e-b)(e-a)), N_{k+2} = (c-b)^2/((f-b)(e-b)), N_{k+1} the rest of one) and the weights of the
    derivative's rows k+1, k+2 ((e-c)/(e-b) and its complement); a zero-length interval gives 0 (or weight 1).
    """
    shape = np.broadcast_shapes(np.shape(a), np.shape(b), np.shape(c), np.shape(e), np.shape(f))
    eb = e - b
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        n0 = np.divide((e - c) ** 2, eb * (e - a), out=np.zeros(shape), where=e > c)
        n2 = np.divide((c - b) ** 2, (f - b) * eb, out=np.zeros(shape), where=c > b)
        wl = np.divide(e - c, eb, out=np.ones(shape), where=e > b)
    if not (np.isfinite(n0).all() and np.isfinite(n2).all()):  # intervals below ~1e-154 s overflow
        n0, n2 = np.nan_to_num(n0), np.nan_to_num(n2)
    return n0, 1.0 - n0 - n2, n2, wl, 1.0 - wl


def bspline_knot_hermite(tk: np.ndarray, d: np.ndarray, k_lo: int, k_hi: int) -> tuple[np.ndarray, np.ndarray]:
    """Value and first derivative of the cubic B-spline at knots k_lo..k_hi (inclusive), from its control
    points; O(k_hi - k_lo), touching only the local knots and control rows.

    At a simple knot t_k only rows k, k+1, k+2 of the cubic basis are non-zero (values from Cox-de Boor), and
    the derivative is the quadratic B-spline with control points P_r = 3 (d_r - d_{r-1}) / (tk[r+3] - tk[r]),
    of which rows k+1 and k+2 are non-zero at t_k with weights (t_{k+1} - t_k) / (t_{k+1} - t_{k-1}) and
    (t_k - t_{k-1}) / (t_{k+1} - t_{k-1}).

    Parameters
    ----------
    tk : ndarray, shape (n+7,)
        Extended knot vector.
    d : ndarray, shape (k_hi - k_lo + 3, dof)
        Control rows k_lo .. k_hi + 2.

    Returns
    -------
    y, v : ndarray, shape (k_hi - k_lo + 1, dof)
        Values [rad] and derivatives [rad/s] at the knots.
    """
    k = np.arange(k_lo, k_hi + 1)
    a, b, c, e = tk[k + 1], tk[k + 2], tk[k + 3], tk[k + 4]  # t_{k-2}, t_{k-1}, t_k, t_{k+1}
    f = tk[k + 5]  # t_{k+2}
    n0, n1, n2, wl, wr = knot_basis(a, b, c, e, f)
    j = k - k_lo
    y = n0[:, None] * d[j] + n1[:, None] * d[j + 1] + n2[:, None] * d[j + 2]
    # derivative control points of rows k+1 and k+2
    den1 = (tk[k + 4] - tk[k + 1])[:, None]
    den2 = (tk[k + 5] - tk[k + 2])[:, None]
    p1 = np.divide(3.0 * (d[j + 1] - d[j]), den1, out=np.zeros_like(y), where=den1 > 0)
    p2 = np.divide(3.0 * (d[j + 2] - d[j + 1]), den2, out=np.zeros_like(y), where=den2 > 0)
    v = wl[:, None] * p1 + wr[:, None] * p2
    return y, v
