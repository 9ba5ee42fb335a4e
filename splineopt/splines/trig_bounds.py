"""Guaranteed bounds of a trigonometric segment and its derivatives: global (:func:`abs_bound`) and on an
interval (:func:`interval_bound`, the one collision certification uses per sweep sample)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._validation import as_float_array, check_nu
from ..errors import ShapeError
from .trig import _CHANGE, _DERIV, MAX_NU, ORDERS, _check_m, _features, _readonly

__all__ = ["abs_bound", "interval_bound"]

# Relative inflation of the bounds, covering the rounding of the bound itself and of an evaluation (at most
# ~2m + 2 roundings of terms no larger than the bound, so a few 1e-16; 1e-12 is generous).
_BOUND_SAFETY = 1e-12
_EPS = float(np.finfo(float).eps)



#: grid points per interval of :func:`interval_bound`
_IGRID = 5


def _feature_max(m: int, H: np.ndarray, nu: int) -> np.ndarray:
    """Upper bounds of ``|w^k|`` and ``|S w^k|`` on ``|s| <= H`` (K,), in the feature order of
    :func:`_features` for ν, shape (K, 2m).  ``w = 4 sin²(s/2)`` grows with |s| on [0, π] and
    ``|S| = |sin s| <= sin(min(H, π/2))``."""
    Hc = np.minimum(H, math.pi)
    sh = np.sin(0.5 * Hc)
    wmax = 4.0 * sh * sh
    smax = np.sin(np.minimum(Hc, 0.5 * math.pi))
    even = nu % 2 == 0
    n_p = m if even else m + 1
    off_s, off_p = (m, 0) if even else (0, m - 1)
    pw = wmax[:, None] ** np.arange(n_p)
    out = np.empty((H.size, 2 * m))
    out[:, off_p : off_p + n_p] = pw
    out[:, off_s : off_s + 2 * m - n_p] = smax[:, None] * pw[:, : 2 * m - n_p]
    return out * (1.0 + _BOUND_SAFETY)  # the rounding of sin and of the powers


def _bound_tables(m: int) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """Per ν = 0..3: ``[D_ν; D_ρ]`` and ``[|D_ν|; |D_ρ|]`` stacked (4m, 2m), ρ = ν + 2 (ν + 1 for ν = 3) —
    the feature expansions :func:`interval_bound` needs, in one product."""
    out = []
    for nu in range(MAX_NU):
        rho = nu + 2 if nu + 2 <= MAX_NU else nu + 1
        A = np.vstack([_DERIV[m][nu], _DERIV[m][rho]])
        out.append((_readonly(A), _readonly(np.abs(A))))
    return tuple(out)


_BOUND_TABLES = {m: _bound_tables(m) for m in ORDERS}
_GRID01 = _readonly(np.linspace(0.0, 1.0, _IGRID))


def interval_bound(m: int, coeffs: np.ndarray, sa: np.ndarray, sb: np.ndarray, nu: int) -> np.ndarray:
    """Guaranteed upper bound of ``|y^(nu)(s)|`` over ``s`` in ``[sa_k, sb_k]`` for each segment k.

    The largest ``|y^(ν)|`` on a grid of ``_IGRID`` equally spaced points of the interval (spacing δ), plus
    ``M δ²/8`` with M a guaranteed bound of ``|y^(ν+2)|`` on the interval (between two grid points the
    error of linear interpolation is at most ``M δ²/8``, and the interpolant is bounded by the larger
    end value).  For ν = 3 (``ν + 2`` is not tabulated) the first-order form ``M δ/2`` with M a bound of
    ``|y^(4)|``.  M is the feature expansion ``y^(ρ) = Σ_k F_k(s) (D_ρ c)_k`` (``D_ρ`` = ``_DERIV[m][ρ]``,
    exact) bounded term by term with :func:`_feature_max` on ``|s| <= max(|sa|, |sb|)``, or the global
    bound of :func:`abs_bound` where that is smaller.  Rounding: the
    products ``D c`` are covered by ``4m·eps·|D| |c|``, the grid evaluation by ``16m·eps`` times the sum of
    the absolute terms, the result is inflated by a relative 1e-12, and the interval is widened by 4 ulp
    of its ends (the rounding of a caller's ``s = c (t − t_mid)``).  It never under-estimates, which
    collision certification relies on.  Unchecked (internal; the trajectory calls it per sweep sample).

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    coeffs : ndarray, shape (K, 2m, dof)
        Half-angle-basis coefficients.
    sa, sb : ndarray, shape (K,)
        Interval of each segment in midpoint offsets [rad], ``sa <= sb``, within the segment.
    nu : int
        Normalised derivative order, 0..3.

    Returns
    -------
    bound : ndarray, shape (K, dof)
    """
    K = coeffs.shape[0]
    p = 2 * m
    H = np.maximum(np.abs(sa), np.abs(sb))
    pad = (4.0 * _EPS) * H
    sa = sa - pad
    sb = sb + pad
    H = H + pad
    width = sb - sa
    x = sa[:, None] + width[:, None] * _GRID01
    x[:, -1] = sb
    F = _features(m, x.reshape(-1), nu).reshape(p, K, _IGRID).transpose(1, 2, 0)  # (K, G, 2m)
    A, Aabs = _BOUND_TABLES[m][nu]
    P = A @ coeffs  # (K, 4m, dof): D_ν c, then D_ρ c
    Pabs = Aabs @ np.abs(coeffs)
    vals = np.abs(F @ P[:, :p]).max(axis=1)
    Fmax = _feature_max(m, H, nu)[:, None, :]
    second = nu + 2 <= MAX_NU  # then ρ = ν + 2 has ν's parity, hence its feature layout
    Fmax_rho = Fmax if second else _feature_max(m, H, nu + 1)[:, None, :]
    rho_terms = np.abs(P[:, p:]) + (4 * m * _EPS) * Pabs[:, p:]
    M = (Fmax_rho @ rho_terms)[:, 0] * (1.0 + _BOUND_SAFETY)
    M = np.minimum(M, _global_bound(m, coeffs, nu + 2 if second else nu + 1))
    delta = width / (_IGRID - 1)
    step = 0.125 * delta * delta if second else 0.5 * delta
    terms = (Fmax @ Pabs[:, :p])[:, 0]
    return (vals + M * step[:, None]) * (1.0 + _BOUND_SAFETY) + (16 * m * _EPS) * terms


def abs_bound(m: int, coeffs: Any, nu: int = 0) -> np.ndarray:
    """Guaranteed upper bound of ``|y^(nu)(s)|`` for every s (a global bound; :func:`interval_bound` is the
    tight one on an interval).

    The coefficients are converted exactly (in exact arithmetic; X of the module docstring) to the
    midpoint trig form ``A0 + Σ_{k<m} (A_k cos ks + B_k sin ks) + B_m sin ms``; there
    ``|A_k cos(ks+φ) + B_k sin(ks+φ)| ≤ hypot(A_k, B_k)``, so
    ``|y^(ν)| ≤ δ_{ν0}|A0| + Σ_{k<m} k^ν hypot(A_k, B_k) + m^ν |B_m|``.  The rounding of the conversion is
    covered by adding ``4m·eps·(|X| |c|)`` weighted alike, and the result is inflated by a relative 1e-12
    for the rounding of the bound itself.  It never under-estimates.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    coeffs : array_like, shape (..., 2m, dof)
        Half-angle-basis coefficients (any leading batch shape).
    nu : int
        Normalised derivative order, 0..4.

    Returns
    -------
    bound : ndarray, shape (..., dof)
    """
    m = _check_m(m)
    nu = check_nu(nu, MAX_NU)
    c = as_float_array("coeffs", coeffs)
    if c.ndim < 2 or c.shape[-2] != 2 * m:
        raise ShapeError(f"coeffs must have shape (..., {2 * m}, dof) for m = {m}, got shape {c.shape}")
    return _global_bound(m, c, nu)


def _global_bound(m: int, c: np.ndarray, nu: int) -> np.ndarray:
    """:func:`abs_bound` unchecked."""
    X = _CHANGE[m][0]
    a = X @ c
    err = (4 * m * _EPS) * (np.abs(X) @ np.abs(c))  # ≥ |a − X c| (2m-term dot products, exact X)
    k = np.arange(1, m, dtype=float)[:, None] ** nu
    bound = (k * (np.hypot(a[..., 1:m, :], a[..., m : 2 * m - 1, :]) + err[..., 1:m, :]
                  + err[..., m : 2 * m - 1, :])).sum(axis=-2)  # fmt: skip
    bound += float(m**nu) * (np.abs(a[..., 2 * m - 1, :]) + err[..., 2 * m - 1, :])
    if nu == 0:
        bound += np.abs(a[..., 0, :]) + err[..., 0, :]
    return bound * (1.0 + _BOUND_SAFETY)
