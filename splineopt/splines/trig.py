"""Math kernel of the trigonometric spline (paper sec. 2.2, eq. 5; math.md §1 and §2).

One segment of order ``m`` (3 gives C², 4 gives C³) lives on normalised time ``t`` in ``[0, θ]`` [rad], with
midpoint offset ``s = t − θ/2 ∈ [−h, h]``, ``h = θ/2``.  The function space is that of eq. 5 (math.md §1):

    span{1, cos ks, sin ks (k = 1..m−1), sin ms}   (in s; eq. 5's phase Σ τ_j / 2m = θ/2 absorbed).

**Half-angle basis.**  Coefficients are stored in a well-conditioned basis of that same space.  With

    w(s) = 4 sin²(s/2) = 2 (1 − cos s)   and   S(s) = sin s = 2 sin(s/2) cos(s/2),

a segment is

    y(s) = Σ_{j=0}^{m−1} c_j w^j + S · Σ_{j=0}^{m−1} d_j w^j,

and a coefficient vector has length ``2m``, laid out ``[c_0, …, c_{m−1}, d_0, …, d_{m−1}]`` (even part, then
odd part); arrays for many joints have shape ``(2m, dof)`` and for many segments ``(K, 2m, dof)``.
It spans the same space: ``cos ks = T_k(1 − w/2)`` is a polynomial of exact degree k in w and
``sin ks = S · U_{k−1}(1 − w/2)`` is S times one of exact degree k − 1 (Chebyshev polynomials T, U), so the
change of basis is triangular with non-zero diagonal, with dyadic-rational entries both ways (exact in
floating point).  Near s = 0, ``w^j = s^{2j} (1 + O(s²))`` and
``S w^j = s^{2j+1} (1 + O(s²))``: a Taylor-like basis whose coefficients stay of the size of the data and
whose evaluation has no cancellation (w is formed from sin(s/2), never as 1 − cos s).  The midpoint trig
basis ``cos ks, sin ks`` of math.md §1 is nearly linearly dependent for θ ≈ π/m (cond of its end-data map
1.1e5 at θ = π/4), which cost about 5 digits at the segment ends; in this basis the map's condition number
is 3.1e3 (m = 4) / 55 (m = 3) at θ = π/m and the end values are reproduced to a few ulp of the data.

Derivatives stay in closed form: ``dw/ds = 2S`` and ``dS/ds = cos s = 1 − w/2``, ``S² = w − w²/4``, so

    d/ds [P(w) + S R(w)] = (1 − w/2) R(w) + (2w − w²/2) R'(w) + S · 2 P'(w)

for polynomials P, R.  The ν-th derivative of every basis function is therefore ``P_ν(w) + S R_ν(w)`` with
dyadic-rational coefficients, tabulated exactly at import (``_DERIV``).

The end data of a segment are ``D0[r] = y^(r)(0)`` and ``D1[r] = y^(r)(θ)`` for ``r = 0..m−1``
(normalised-time derivatives, shape ``(m, dof)``), and ``w = [D0; D1]`` has shape ``(2m, dof)``.

Matrix builders are cached on ``(m, θ)`` and return read-only arrays.  The hot paths (:func:`evaluate`,
:func:`evaluate_one`) check only what is cheap; :func:`evaluate_one` checks nothing (internal real-time
path).  The jerk functional and the jerk-optimal knot data are in :mod:`.trig_jerk`, the guaranteed
bounds in :mod:`.trig_bounds`.
"""

from __future__ import annotations

import functools
import logging
import math
import warnings
from collections.abc import Callable, Iterator
from fractions import Fraction
from typing import Any

import numpy as np

from .._validation import as_float, as_float_array, check_nu
from ..errors import IllConditionedWarning, InputError, KnotError, ShapeError

__all__ = [
    "ORDERS",
    "MAX_NU",
    "COND_LIMIT",
    "THETA_WARN_LOW",
    "THETA_WARN_HIGH",
    "THETA_FLOOR",
    "THETA_CEIL",
    "transfer",
    "segment_coeffs",
    "spline_coeffs",
    "evaluate",
    "evaluate_one",
    "check_conditioning",
]

logger = logging.getLogger(__name__)

#: The spline orders supported: 3 (pos, vel, acc fixed at the knots, C²) and 4 (also jerk, C³).
ORDERS = (3, 4)

#: Highest normalised derivative order :func:`evaluate` returns (snap).
MAX_NU = 4

# --- conditioning bounds ------------------------------------------------------------------------------
# Measured with cond(T) (2-norm) of the end-data -> coefficient map T of :func:`transfer`; evaluating a
# segment loses at most about log10(cond(T)) digits.  cond(T) grows like θ⁻⁵ (m = 3) / θ⁻⁷ (m = 4) as
# θ → 0 (largely the s^n scaling of the basis, which costs little accuracy) and likewise as θ → 2π, where
# the system itself is singular (det ∝ sin⁹(θ/2) resp. sin¹⁶(θ/2), any basis).  Measured:
#   m = 3: cond(T) = 55 at π/3; 1e8 at 0.0474 and 2π − 0.1376; 1e14 at 0.00299 and 2π − 0.00869
#   m = 4: cond(T) = 3.1e3 at π/4; 1e8 at 0.158 and 2π − 0.511; 1e14 at 0.0219 and 2π − 0.0736
# The low-end limits are stricter than these crossings: they also guard the jerk system Q_ff of
# :func:`splineopt.splines.trig_jerk.optimal_knot_data`, whose conditioning does not depend on the basis
# (the midpoint trig basis of math.md §1 crosses 1e8 at 0.0803 / 0.334 and 1e14 at 0.00507 / 0.0479).
#: Warn when cond(T) exceeds this: more than 8 of the 16 digits are lost (1e-8 relative errors).
COND_LIMIT = 1e8
#: θ [rad] below which the warning is given (the midpoint basis's crossing of COND_LIMIT, rounded up;
#: cond(T) there is 6.9e6 (m = 3) / 5.2e5 (m = 4), so the warning errs on the safe side).
THETA_WARN_LOW = {3: 0.081, 4: 0.335}
#: θ [rad] above which cond(T) > COND_LIMIT (measured crossing, rounded down: errs on the safe side).
THETA_WARN_HIGH = {3: 2.0 * math.pi - 0.138, 4: 2.0 * math.pi - 0.512}
#: θ [rad] at or below which θ is refused with KnotError (the midpoint basis's cond(T) ≥ 1e14; see above).
THETA_FLOOR = {3: 0.005, 4: 0.047}
#: θ [rad] at or above which cond(T) ≥ 1e14 (fewer than 2 digits left): refused with KnotError.
THETA_CEIL = {3: 2.0 * math.pi - 0.0086, 4: 2.0 * math.pi - 0.0736}

# Number of segments whose matrices are built at once in the batched paths; bounds temporary memory to
# about _CHUNK * (2m)² floats (4 MiB for m = 4) whatever N is.
_CHUNK = 8192

# Points per block in :func:`evaluate`: a block's basis values and gathered coefficients (8192 × 2m × dof
# floats, 3 MiB for m = 4, dof = 6) stay in cache; measured 2-3x faster than one pass over 1e6 points.
_EVAL_CHUNK = 8192


# --- argument checks ----------------------------------------------------------------------------------


def _check_m(m: Any) -> int:
    if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or int(m) not in ORDERS:
        raise InputError(f"m must be the spline order 3 or 4, got {m!r}")
    return int(m)


def _theta_error(m: int, theta: float, name: str) -> KnotError:
    return KnotError(
        f"{name} = {theta!r} is outside the usable range ({THETA_FLOOR[m]:g}, {THETA_CEIL[m]:.6g}) rad for "
        f"m = {m}: the segment system is singular at θ = 0 and θ = 2π and numerically singular close to them"
    )


def _check_theta(m: int, theta: Any, name: str = "theta") -> float:
    th = as_float(name, theta)
    if not THETA_FLOOR[m] < th < THETA_CEIL[m]:
        raise _theta_error(m, th, name)
    return th


def _check_thetas(m: int, thetas: Any, name: str = "thetas") -> np.ndarray:
    th = as_float_array(name, thetas, ndim=1)
    if th.size == 0:
        raise ShapeError(f"{name} must hold at least one segment length, got shape {th.shape}")
    bad = (th <= THETA_FLOOR[m]) | (th >= THETA_CEIL[m])
    if np.any(bad):
        i = int(np.argmax(bad))
        raise _theta_error(m, float(th[i]), f"{name}[{i}]")
    return th


def _readonly(arr: np.ndarray) -> np.ndarray:
    arr.setflags(write=False)
    return arr


# --- derivatives of cos ks and sin ks -------------------------------------------------------------------
# d^ν/ds^ν cos(ks) = k^ν cos(ks + νπ/2) and d^ν/ds^ν sin(ks) = k^ν sin(ks + νπ/2).  The phase shift is applied
# exactly with the quarter-turn rotation instead of adding νπ/2 in floating point.


def _dcos(nu: int, c: Any, s: Any) -> Any:
    """cos(x + νπ/2) from c = cos x, s = sin x."""
    q = nu % 4
    return c if q == 0 else -s if q == 1 else -c if q == 2 else s


def _dsin(nu: int, c: Any, s: Any) -> Any:
    """sin(x + νπ/2) from c = cos x, s = sin x."""
    q = nu % 4
    return s if q == 0 else c if q == 1 else -s if q == 2 else -c


# --- the half-angle basis: exact tables ----------------------------------------------------------------
# A function P(w) + S R(w) is held as a pair of Fraction lists (ascending powers of w).


def _poly_deriv(P: list[Fraction], R: list[Fraction]) -> tuple[list[Fraction], list[Fraction]]:
    """d/ds of P(w) + S R(w): even part (1 − w/2) R + (2w − w²/2) R', odd part 2 P' (module docstring)."""
    even = [Fraction(0)] * (len(R) + 2)
    for k, r in enumerate(R):
        even[k] += r  # (1 − w/2) R
        even[k + 1] -= r / 2
        if k:  # (2w − w²/2) k r w^(k−1)
            even[k] += 2 * k * r
            even[k + 1] -= Fraction(k, 2) * r
    odd = [2 * k * p for k, p in enumerate(P)][1:]
    return even, odd


def _deriv_tables(m: int) -> tuple[np.ndarray, ...]:
    """Per ν = 0..MAX_NU, the (2m, 2m) matrix mapping the features of :func:`_features` to the ν-th
    derivatives of the 2m basis functions (exact: dyadic rationals of modest size)."""
    funcs = [([Fraction(0)] * j + [Fraction(1)], []) for j in range(m)]
    funcs += [([], [Fraction(0)] * j + [Fraction(1)]) for j in range(m)]
    tables = []
    for nu in range(MAX_NU + 1):
        # ν even: features [w^0..w^{m−1}, S w^0..S w^{m−1}]; ν odd: [S w^0..S w^{m−2}, w^0..w^m].
        n_s = m if nu % 2 == 0 else m - 1  # number of S-features ...
        off_s, off_p = (m, 0) if nu % 2 == 0 else (0, m - 1)  # ... and where each kind starts
        tab = np.zeros((2 * m, 2 * m))
        for j, (P, R) in enumerate(funcs):
            for k, p in enumerate(P):
                if p:
                    tab[off_p + k, j] = float(p)
            for k, r in enumerate(R):
                if r:
                    if k >= n_s:  # cannot happen (degree bookkeeping of the module docstring)
                        raise RuntimeError("half-angle derivative table overflow")
                    tab[off_s + k, j] = float(r)
        tables.append(_readonly(tab))
        funcs = [_poly_deriv(P, R) for P, R in funcs]
    return tuple(tables)


def _cheb_in_w(m: int) -> tuple[list[list[Fraction]], list[list[Fraction]]]:
    """cos ks = T_k(x) and sin ks / sin s = U_{k−1}(x) as polynomials in w (x = cos s = 1 − w/2), k = 0..m."""

    def times_x(p: list[Fraction]) -> list[Fraction]:  # (1 − w/2) p
        out = p + [Fraction(0)]
        for k, v in enumerate(p):
            out[k + 1] -= v / 2
        return out

    def comb(a: list[Fraction], b: list[Fraction]) -> list[Fraction]:  # 2 a − b
        n = max(len(a), len(b))
        a, b = a + [Fraction(0)] * (n - len(a)), b + [Fraction(0)] * (n - len(b))
        return [2 * u - v for u, v in zip(a, b, strict=True)]

    T = [[Fraction(1)], [Fraction(1), Fraction(-1, 2)]]
    U = [[Fraction(1)], [Fraction(2), Fraction(-1)]]
    while len(T) <= m:
        T.append(comb(times_x(T[-1]), T[-2]))
        U.append(comb(times_x(U[-1]), U[-2]))
    return T, U


def _basis_change(m: int) -> tuple[np.ndarray, np.ndarray]:
    """(X, Y): midpoint-trig coefficients ``a = X @ c`` of half-angle coefficients ``c``, and ``c = Y @ a``.

    The midpoint basis g = [1, cos s..cos (m−1)s, sin s..sin ms] is g = M f in the half-angle basis f, so
    ``aᵀ g = (Mᵀ a)ᵀ f``: ``Y = Mᵀ`` and ``X = M⁻ᵀ``; M is triangular with dyadic entries, inverted exactly.
    """
    T, U = _cheb_in_w(m)
    M = [[Fraction(0)] * (2 * m) for _ in range(2 * m)]
    for k in range(m):  # cos ks (k = 0 is the constant)
        for j, v in enumerate(T[k]):
            M[k][j] = v
    for k in range(1, m + 1):  # sin ks = S U_{k−1}(w)
        for j, v in enumerate(U[k - 1]):
            M[m - 1 + k][m + j] = v
    # exact inverse by Gauss-Jordan over the rationals (2m ≤ 8)
    n = 2 * m
    A = [row[:] + [Fraction(int(i == j)) for j in range(n)] for i, row in enumerate(M)]
    for col in range(n):
        piv = next(r for r in range(col, n) if A[r][col] != 0)
        A[col], A[piv] = A[piv], A[col]
        inv = 1 / A[col][col]
        A[col] = [v * inv for v in A[col]]
        for r in range(n):
            if r != col and A[r][col] != 0:
                f = A[r][col]
                A[r] = [u - f * v for u, v in zip(A[r], A[col], strict=True)]
    Minv = np.array([[float(v) for v in row[n:]] for row in A])
    return _readonly(Minv.T.copy()), _readonly(np.array([[float(v) for v in row] for row in M]).T.copy())


#: Per m: derivative tables of the half-angle basis, ``_DERIV[m][nu]`` (2m, 2m).
_DERIV = {m: _deriv_tables(m) for m in ORDERS}
#: Per m and ν: for each basis function, its non-zero table terms ``(feature row, coefficient)``.
_TERMS = {
    m: tuple(
        tuple(tuple((int(k), float(t[k, i])) for k in np.flatnonzero(t[:, i])) for i in range(2 * m))
        for t in _DERIV[m]
    )
    for m in ORDERS
}
#: Per m: ``(X, Y)`` of :func:`_basis_change` (midpoint trig coefficients a = X c; c = Y a).
_CHANGE = {m: _basis_change(m) for m in ORDERS}


def _features(m: int, x: np.ndarray, nu: int) -> np.ndarray:
    """Features ``w^k``, ``S w^k`` at offsets ``x`` (n,) as rows, shape (2m, n), in the order that
    :func:`_deriv_tables` uses for ν (ν even: ``[w^0..w^{m−1}, S w^0..S w^{m−1}]``, ν odd:
    ``[S w^0..S w^{m−2}, w^0..w^m]``)."""
    half = 0.5 * x
    sh = np.sin(half)
    w = 4.0 * sh * sh  # = 2 (1 − cos x) without cancellation
    F = np.empty((2 * m, x.size))
    even = nu % 2 == 0
    n_p = m if even else m + 1
    off_s, off_p = (m, 0) if even else (0, m - 1)
    F[off_p] = 1.0
    for k in range(1, n_p):
        np.multiply(F[off_p + k - 1], w, out=F[off_p + k])
    np.multiply(2.0 * sh, np.cos(half), out=F[off_s])  # S = sin x
    for k in range(1, 2 * m - n_p):
        np.multiply(F[off_s + k - 1], w, out=F[off_s + k])
    return F


def _basis_rows(m: int, x: np.ndarray, nu: int) -> np.ndarray:
    """ν-th derivatives of the 2m basis functions at offsets ``x`` (n,) as rows, shape (2m, n).

    Sums the non-zero table terms elementwise (rather than a BLAS product), so every point's value is
    computed the same way whatever the batch it comes in (batch-independent rounding).
    """
    F = _features(m, x, nu)
    out = np.empty_like(F)
    for i, terms in enumerate(_TERMS[m][nu]):
        if not terms:  # the constant, differentiated
            out[i] = 0.0
            continue
        k0, v0 = terms[0]
        np.multiply(F[k0], v0, out=out[i])
        for k, v in terms[1:]:
            out[i] += v * F[k]
    return out


def _basis(m: int, x: np.ndarray, nu: int) -> np.ndarray:
    """Values of the ν-th derivatives of the 2m basis functions at offsets ``x`` (n,), shape (n, 2m)."""
    return _basis_rows(m, x, nu).T


# --- transfer matrix (math.md §1, midpoint split, half-angle basis) --------------------------------------


def _transfer_batch(m: int, thetas: np.ndarray) -> np.ndarray:
    """T for every θ in ``thetas`` (n,), shape (n, 2m, 2m); unchecked."""
    h = 0.5 * np.asarray(thetas, dtype=float)
    n = h.size
    # Even basis functions satisfy f^(r)(−h) = (−1)^r f^(r)(h), odd ones f^(r)(−h) = −(−1)^r f^(r)(h), so
    # with e, o as in transfer()'s docstring: E c = e, O d = o with E[r, j] = (w^j)^(r)(h) and
    # O[r, j] = (S w^j)^(r)(h).
    F = np.stack([_basis(m, h, r) for r in range(m)], axis=1)  # (n, m, 2m)
    Ei = np.linalg.inv(F[:, :, :m])
    Oi = np.linalg.inv(F[:, :, m:])
    sign = np.array([(-1.0) ** r for r in range(m)])  # P = diag((−1)^r)
    T = np.empty((n, 2 * m, 2 * m))
    # e = (D1 + P D0)/2, o = (D1 − P D0)/2; c = E⁻¹ e, d = O⁻¹ o.
    T[:, :m, :m] = 0.5 * Ei * sign
    T[:, :m, m:] = 0.5 * Ei
    T[:, m:, :m] = -0.5 * Oi * sign
    T[:, m:, m:] = 0.5 * Oi
    return T


@functools.lru_cache(maxsize=1024)
def _transfer_cached(m: int, theta: float) -> np.ndarray:
    return _readonly(_transfer_batch(m, np.array([theta]))[0])


def transfer(m: int, theta: float) -> np.ndarray:
    """Matrix mapping a segment's end data to its half-angle-basis coefficients (math.md §1, eq. 5).

    Built with the midpoint split: with ``e_r = (D1[r] + (−1)^r D0[r]) / 2`` and
    ``o_r = (D1[r] − (−1)^r D0[r]) / 2`` the even coefficients solve ``E c = e`` and the odd ones
    ``O d = o``, two m×m systems in the half-angle basis (module docstring), ``E[r, j] = (w^j)^(r)(h)``,
    ``O[r, j] = (S w^j)^(r)(h)``, instead of the full 2m×2m system of eq. 5.  cond(T) = 55 (m = 3) and
    3.1e3 (m = 4) at θ = π/m, against 532 and 1.1e5 for the midpoint trig basis.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    theta : float
        Normalised segment length θ [rad], in ``(THETA_FLOOR[m], THETA_CEIL[m])``.

    Returns
    -------
    T : ndarray, shape (2m, 2m), read-only
        ``coeffs = T @ w`` with ``w = [D0; D1]`` and coefficients ``[c_0..c_{m−1}, d_0..d_{m−1}]``.

    Raises
    ------
    InputError
        ``m`` is not 3 or 4.
    KnotError
        ``theta`` is outside the usable range.
    """
    m = _check_m(m)
    return _transfer_cached(m, _check_theta(m, theta))


def _check_end_data(m: int, name: str, value: Any) -> np.ndarray:
    arr = as_float_array(name, value, ndim=(1, 2))
    if arr.shape[0] != m:
        raise ShapeError(f"{name} must have shape ({m},) or ({m}, dof) for m = {m}, got shape {arr.shape}")
    return arr


def segment_coeffs(m: int, theta: float, D0: Any, D1: Any) -> np.ndarray:
    """Coefficients of the segment with end data ``D0`` at ``t = 0`` and ``D1`` at ``t = θ``.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    theta : float
        Normalised segment length θ [rad].
    D0, D1 : array_like, shape (m, dof) or (m,)
        ``y^(r)(0)`` and ``y^(r)(θ)`` for ``r = 0..m−1``, normalised-time derivatives.

    Returns
    -------
    coeffs : ndarray, shape (2m, dof) or (2m,)
        Half-angle-basis coefficients ``[c_0..c_{m−1}, d_0..d_{m−1}]`` (1-D when ``D0`` and ``D1`` are).
    """
    m = _check_m(m)
    T = transfer(m, theta)
    d0 = _check_end_data(m, "D0", D0)
    d1 = _check_end_data(m, "D1", D1)
    if d0.shape != d1.shape:
        raise ShapeError(f"D0 and D1 must have the same shape, got {d0.shape} and {d1.shape}")
    return T[:, :m] @ d0 + T[:, m:] @ d1


def _chunks(
    m: int, thetas: np.ndarray, builder: Callable[[int, np.ndarray], np.ndarray]
) -> Iterator[tuple[int, int, np.ndarray]]:
    """Yield ``(start, stop, mats)`` with ``mats[j]`` = builder's matrix for ``thetas[start + j]``.

    Each distinct θ of a chunk is built once (uniform knots give a single build per chunk).
    """
    for start in range(0, thetas.size, _CHUNK):
        stop = min(start + _CHUNK, thetas.size)
        uniq, inv = np.unique(thetas[start:stop], return_inverse=True)
        yield start, stop, builder(m, uniq)[inv.reshape(-1)]


def spline_coeffs(m: int, thetas: Any, D: Any) -> np.ndarray:
    """Coefficients of every segment of a spline from its knot data, vectorised.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    thetas : array_like, shape (N,)
        Normalised segment lengths θ_i [rad].
    D : array_like, shape (N+1, m, dof)
        Knot data ``D[i, r] = y^(r)`` at knot i (normalised-time derivatives), e.g. from
        :func:`optimal_knot_data`.

    Returns
    -------
    coeffs : ndarray, shape (N, 2m, dof)
        Segment i's coefficients (segment i joins knots i and i+1).
    """
    m = _check_m(m)
    th = _check_thetas(m, thetas)
    d = as_float_array("D", D, ndim=3)
    if d.shape[:2] != (th.size + 1, m):
        raise ShapeError(
            f"D must have shape (N+1, m, dof) = ({th.size + 1}, {m}, dof) for thetas of shape {th.shape}, "
            f"got shape {d.shape}"
        )
    out = np.empty((th.size, 2 * m, d.shape[2]))
    for a, b, T in _chunks(m, th, _transfer_batch):
        out[a:b] = T[:, :, :m] @ d[a:b] + T[:, :, m:] @ d[a + 1 : b + 1]
    return out


# --- evaluation -----------------------------------------------------------------------------------------


def evaluate(m: int, coeffs: Any, s: Any, nu: int = 0, *, seg: Any = None) -> np.ndarray:
    """Evaluate the ``nu``-th normalised derivative of segments at midpoint offsets, vectorised.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    coeffs : ndarray, shape (K, 2m, dof), or (N, 2m, dof) with ``seg``
        Half-angle-basis coefficients, one segment per point (or a table of segments indexed by ``seg``).
    s : ndarray, shape (K,)
        Offsets ``s = t − θ/2`` from each segment's midpoint [rad].
    nu : int
        Derivative order in normalised time, 0..4.
    seg : ndarray of int, shape (K,), optional
        Segment index of each point into ``coeffs``; saves gathering a (K, 2m, dof) coefficient array.

    Returns
    -------
    y : ndarray, shape (K, dof)
        ``y^(nu)(s)``.  Multiply by ``c**nu`` (c the time scale of eq. 6 [rad/s]) for SI derivatives.

    Notes
    -----
    Costs one ``sin`` and one ``cos`` of s/2 per point, the 2m features ``w^k``, ``S w^k`` (powers by
    repeated multiplication), a (2m × 2m) table product for the derivative order and 2m multiply-adds per
    point and joint.  Points are processed in blocks of ``_EVAL_CHUNK`` so the temporaries stay in
    cache (about 0.1 s for 1e6 points, m = 4, 6 joints, with or without ``seg``).  Coefficients are not
    checked for finiteness and ``seg`` is not range-checked beyond numpy's indexing (hot path).
    """
    m = _check_m(m)
    nu = check_nu(nu, MAX_NU)
    c = np.asarray(coeffs, dtype=float)
    x = np.asarray(s, dtype=float)
    if c.ndim != 3 or c.shape[1] != 2 * m:
        raise ShapeError(f"coeffs must have shape (K, {2 * m}, dof) for m = {m}, got shape {c.shape}")
    if x.ndim != 1:
        raise ShapeError(f"s must be 1-D, got shape {x.shape}")
    idx = None
    if seg is None:
        if c.shape[0] != x.size:
            raise ShapeError(f"coeffs and s must have one row per point, got shapes {c.shape} and {x.shape}")
    else:
        idx = np.asarray(seg)
        if idx.shape != x.shape or not np.issubdtype(idx.dtype, np.integer):
            raise ShapeError(f"seg must be an integer array of the shape of s {x.shape}, got {idx.shape}")

    out = np.empty((x.size, c.shape[2]))
    for a in range(0, x.size, _EVAL_CHUNK):
        b = min(a + _EVAL_CHUNK, x.size)
        phi = _basis(m, x[a:b], nu)[:, None, :]
        out[a:b] = (phi @ (c[a:b] if idx is None else c[idx[a:b]]))[:, 0]
    return out


def evaluate_one(m: int, coeffs: np.ndarray, s: float, nu: int = 0) -> np.ndarray:
    """Evaluate one point of one segment: the unchecked scalar fast path (about 1.5 µs).

    Parameters
    ----------
    m : int
        Spline order, 3 or 4 (not checked).
    coeffs : ndarray, shape (2m, dof)
        Half-angle-basis coefficients of the segment (not checked).
    s : float
        Offset from the segment midpoint [rad].
    nu : int
        Normalised derivative order, 0..4 (not checked).

    Returns
    -------
    y : ndarray, shape (dof,)
        ``y^(nu)(s)``.
    """
    sh = math.sin(0.5 * s)
    w = 4.0 * sh * sh
    S = 2.0 * sh * math.cos(0.5 * s)
    w2 = w * w
    if m == 4:
        w3 = w2 * w
        if nu == 0:  # the features are the basis itself
            return np.array((1.0, w, w2, w3, S, S * w, S * w2, S * w3)).dot(coeffs)
        if nu % 2 == 0:
            f = (1.0, w, w2, w3, S, S * w, S * w2, S * w3)
        else:
            f = (S, S * w, S * w2, 1.0, w, w2, w3, w3 * w)
    else:
        if nu == 0:
            return np.array((1.0, w, w2, S, S * w, S * w2)).dot(coeffs)
        if nu % 2 == 0:
            f = (1.0, w, w2, S, S * w, S * w2)
        else:
            f = (S, S * w, 1.0, w, w2, w2 * w)
    return np.array(f).dot(_DERIV[m][nu]).dot(coeffs)


def check_conditioning(m: int, thetas: Any) -> None:
    """Warn when segment lengths lie where the segment system is ill-conditioned; refuse singular ones.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    thetas : array_like, shape (N,)
        Normalised segment lengths θ_i [rad].

    Warns
    -----
    IllConditionedWarning
        Some θ is below ``THETA_WARN_LOW[m]`` or above ``THETA_WARN_HIGH[m]`` (cond(T) > ``COND_LIMIT``,
        i.e. evaluations lose more than 8 digits).  Keep θ near π/m (eq. 6 with equal intervals).

    Raises
    ------
    KnotError
        Some θ is ≤ ``THETA_FLOOR[m]`` or ≥ ``THETA_CEIL[m]`` (numerically singular; exactly singular at 0
        and 2π).
    """
    m = _check_m(m)
    th = _check_thetas(m, thetas)
    lo, hi = float(th.min()), float(th.max())
    if lo < THETA_WARN_LOW[m] or hi > THETA_WARN_HIGH[m]:
        msg = (
            f"thetas span [{lo:.4g}, {hi:.4g}] rad, outside the well-conditioned range "
            f"[{THETA_WARN_LOW[m]:g}, {THETA_WARN_HIGH[m]:g}] rad for m = {m} (cond > {COND_LIMIT:g}); "
            f"results may lose accuracy — keep θ near π/m = {math.pi / m:.4g}"
        )
        logger.debug(msg)
        warnings.warn(msg, IllConditionedWarning, stacklevel=2)
