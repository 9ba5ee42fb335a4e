"""Eq. 5 of the paper evaluated literally: an independent oracle for the trigonometric kernel's tests."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from splineopt._validation import as_float, as_float_array, check_nu
from splineopt.errors import ShapeError
from splineopt.splines.trig import _CHANGE, MAX_NU, _check_m, _check_theta, _dcos, _dsin


def paper_coeffs(m: int, theta: float, coeffs: Any) -> tuple[Any, np.ndarray, np.ndarray, Any]:
    """Convert half-angle-basis coefficients to the form of eq. 5 (math.md §1).

    First to the midpoint trig basis, ``y(s) = A0 + Σ_{k<m} (A_k cos ks + B_k sin ks) + B_m sin ms``, with
    the exact change of basis of the module docstring (``[A0, A_k, B_k] = X @ coeffs``, X dyadic), then
    ``y(t) = a0 + Σ_{k=1}^{m−1} (a_k cos kt + b_k sin kt) + a_m sin(m (t − θ/2))`` on ``t ∈ [0, θ]``, with
    ``a_k = A_k cos kh − B_k sin kh``, ``b_k = A_k sin kh + B_k cos kh``, ``a0 = A0``, ``a_m = B_m``.
    The paper form is itself ill-conditioned near θ = π/m (large coefficients that cancel).

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    theta : float
        Normalised segment length θ [rad].
    coeffs : array_like, shape (2m,) or (2m, dof)
        Half-angle-basis coefficients ``[c_0..c_{m−1}, d_0..d_{m−1}]``.

    Returns
    -------
    a0 : float or ndarray, shape (dof,)
    a, b : ndarray, shape (m−1,) or (m−1, dof)
    am : float or ndarray, shape (dof,)
    """
    m = _check_m(m)
    h = 0.5 * _check_theta(m, theta)
    c = as_float_array("coeffs", coeffs, ndim=(1, 2))
    if c.shape[0] != 2 * m:
        raise ShapeError(f"coeffs must have {2 * m} rows for m = {m}, got shape {c.shape}")
    mid = _CHANGE[m][0] @ c
    A, B = mid[1:m], mid[m : 2 * m - 1]
    k = np.arange(1, m, dtype=float).reshape((m - 1,) + (1,) * (c.ndim - 1))
    a = A * np.cos(k * h) - B * np.sin(k * h)
    b = A * np.sin(k * h) + B * np.cos(k * h)
    return mid[0], a, b, mid[2 * m - 1]


def paper_evaluate(m: int, theta: float, a0: Any, a: Any, b: Any, am: Any, t: Any, nu: int = 0) -> np.ndarray:
    """Evaluate eq. 5 (or its ``nu``-th derivative) directly at normalised times ``t`` in ``[0, θ]``.

    Uses ``d^ν/dt^ν cos(kt) = k^ν cos(kt + νπ/2)`` with the phase added in floating point — deliberately a
    different computation from :func:`evaluate`.  For tests and documentation only.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    theta : float
        Normalised segment length θ [rad].
    a0, a, b, am
        As returned by :func:`paper_coeffs`.
    t : array_like, shape (K,)
        Normalised times [rad].
    nu : int
        Derivative order, 0..4.

    Returns
    -------
    y : ndarray, shape (K, dof) or (K,)
    """
    m = _check_m(m)
    nu = check_nu(nu, MAX_NU)
    th = _check_theta(m, theta)
    tt = as_float_array("t", t, ndim=1)[:, None]
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    a0 = np.asarray(a0, dtype=float)
    ph = nu * math.pi / 2
    y = np.zeros((tt.shape[0],) + a0.shape)
    if nu == 0:
        y = y + a0
    for k in range(1, m):
        ck = (k**nu * np.cos(k * tt + ph)).reshape((-1,) + (1,) * a0.ndim)
        sk = (k**nu * np.sin(k * tt + ph)).reshape((-1,) + (1,) * a0.ndim)
        y = y + a[k - 1] * ck + b[k - 1] * sk
    sm = (m**nu * np.sin(m * (tt - th / 2) + ph)).reshape((-1,) + (1,) * a0.ndim)
    return y + np.asarray(am, dtype=float) * sm


def full_system_determinant(m: int, theta: float) -> float:
    """Determinant of the full 2m×2m constraint system of eq. 5 (phase θ/2 in the last term).

    Rows: ``y^(r)(0)`` for r = 0..m−1, then ``y^(r)(θ)``; columns: ``a0, a1, b1, …, a_{m−1}, b_{m−1}, a_m``.
    In this ordering the determinant is ``512 sin⁹(θ/2)`` for m = 3 and ``−9·2¹⁷ sin¹⁶(θ/2)`` for m = 4
    (math.md §1): singular only at θ = 2kπ.  (Any other ordering changes only the sign.)

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    theta : float
        Normalised segment length θ [rad] (any finite value).
    """
    m = _check_m(m)
    th = as_float("theta", theta)
    M = np.zeros((2 * m, 2 * m))
    for half, t in enumerate((0.0, th)):
        for r in range(m):
            row = M[half * m + r]
            row[0] = 1.0 if r == 0 else 0.0
            for k in range(1, m):
                ck, sk = math.cos(k * t), math.sin(k * t)
                row[2 * k - 1] = k**r * _dcos(r, ck, sk)
                row[2 * k] = k**r * _dsin(r, ck, sk)
            x = m * (t - th / 2)
            row[2 * m - 1] = m**r * _dsin(r, math.cos(x), math.sin(x))
    return float(np.linalg.det(M))
