"""Planning of the algebraic engines: the clamped cubic spline (paper 2.1) and the interpolating cubic
B-spline (paper 2.3, eq. 7-9 with the end-condition factor 1/3 of math.md §3).

Both solves are tridiagonal, O(n) in time and memory, for all joints at once.  The B-spline is also
converted to local power-basis pieces (one per knot interval) for evaluation.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack


def _tridiag_solve(lower: np.ndarray, diag: np.ndarray, upper: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve a tridiagonal system for many right-hand sides (LAPACK gtsv, no pivoting issues here:
    every system solved in this module is strictly diagonally dominant)."""
    if diag.size == 1:
        return rhs / diag[0]
    _, _, _, x, info = lapack.dgtsv(lower, diag, upper, rhs, overwrite_dl=True, overwrite_d=True,
                                    overwrite_du=True, overwrite_b=False)
    if info != 0:  # pragma: no cover - impossible for diagonally dominant systems
        raise np.linalg.LinAlgError(f"tridiagonal solve failed (LAPACK info {info})")
    return x


def clamped_cubic_velocities(times: np.ndarray, q: np.ndarray, v0: np.ndarray, vn: np.ndarray) -> np.ndarray:
    """Knot velocities [rad/s] of the clamped cubic spline (C² at the interior knots, eq. 2-3).

    Parameters
    ----------
    times : ndarray, shape (n+1,)
        Knot times [s], strictly increasing.
    q : ndarray, shape (n+1, dof)
        Knot positions [rad].
    v0, vn : ndarray, shape (dof,)
        End velocities [rad/s].
    """
    h = np.diff(times)
    delta = np.diff(q, axis=0) / h[:, None]
    n = h.size
    v = np.empty_like(q)
    v[0] = v0
    v[-1] = vn
    if n == 1:
        return v
    # row i (knot 1..n-1): h_i v_{i-1} + 2 (h_{i-1} + h_i) v_i + h_{i-1} v_{i+1} = 3 (h_i D_{i-1} + h_{i-1} D_i)
    hl, hr = h[:-1], h[1:]
    rhs = 3.0 * (hr[:, None] * delta[:-1] + hl[:, None] * delta[1:])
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


def extended_knots(times: np.ndarray) -> np.ndarray:
    """The knot vector t' of Def. 2 as an array of length n+7: t_0 four times, t_1..t_{n-1}, t_n four times.

    Array index p holds the paper's t'_{p-1}; control-point row r (the paper's d_{r-1}) has its basis
    function supported on [tk[r], tk[r+4]].
    """
    return np.concatenate([np.repeat(times[0], 4), times[1:-1], np.repeat(times[-1], 4)])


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


def basis_power_coefficients(tk: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Power-basis form of the four cubic basis functions that live on each knot interval.

    Parameters
    ----------
    tk : ndarray, shape (n+7,)
        Extended knot vector (:func:`extended_knots`).
    segments : ndarray of int, shape (K,)
        Knot-interval indices k (interval [t_k, t_{k+1}]).

    Returns
    -------
    ndarray, shape (K, 4, 4)
        ``out[k, j, p]``: coefficient of u^p (u = t - t_k) of the basis function of control row k + j.
        A segment's pieces follow as ``einsum('kjp,kjd->kpd', out, d[k + j])``.
    """
    s = np.asarray(segments) + 3  # span index in tk: tk[s] = t_k
    K = s.shape[0]
    ts = tk[s][:, None]
    prev = np.zeros((K, 1, 4))
    prev[:, 0, 0] = 1.0
    for deg in range(1, 4):
        cur = np.zeros((K, deg + 1, 4))
        for j in range(deg + 1):
            i = s - deg + j  # basis index in tk terms
            if j >= 1:  # (t - tk[i]) / (tk[i+deg] - tk[i]) N_{i,deg-1}
                den = tk[i + deg] - tk[i]
                inv = np.where(den > 0, 1.0 / np.where(den > 0, den, 1.0), 0.0)[:, None]
                c = prev[:, j - 1]
                a = (ts - tk[i][:, None]) * inv
                cur[:, j] += a * c
                cur[:, j, 1:] += inv * c[:, :-1]
            if j <= deg - 1:  # (tk[i+deg+1] - t) / (tk[i+deg+1] - tk[i+1]) N_{i+1,deg-1}
                den = tk[i + deg + 1] - tk[i + 1]
                inv = np.where(den > 0, 1.0 / np.where(den > 0, den, 1.0), 0.0)[:, None]
                c = prev[:, j]
                a = (tk[i + deg + 1][:, None] - ts) * inv
                cur[:, j] += a * c
                cur[:, j, 1:] -= inv * c[:, :-1]
        prev = cur
    return prev


def bspline_segment_coefficients(tk: np.ndarray, d: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Power-basis coefficients (K, 4, dof) of the B-spline on the given knot intervals."""
    basis = basis_power_coefficients(tk, segments)
    rows = np.asarray(segments)[:, None] + np.arange(4)
    return np.einsum("kjp,kjd->kpd", basis, d[rows])
