"""Jerk functional of the trigonometric spline and its jerk-optimal knot derivatives (paper sec. 2.2;
math.md §1 and §2): Gram matrices, the banded solve of :func:`optimal_knot_data` and the small-patch gain
matrix of :func:`gain_matrix`."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from .._validation import as_float_array
from ..errors import ShapeError, SolverError
from .trig import (
    _basis_rows,
    _check_m,
    _check_theta,
    _check_thetas,
    _chunks,
    _readonly,
    _transfer_batch,
)

__all__ = ["jerk_gram", "jerk_q", "optimal_knot_data", "gain_matrix", "GAIN_MAX_SEGMENTS"]

#: Largest number of segments :func:`gain_matrix` builds a dense gain for (it is meant for small patches).
GAIN_MAX_SEGMENTS = 64

# --- jerk functional (math.md §1) -----------------------------------------------------------------------

# Gauss-Legendre nodes for the Gram matrix.  The integrand (y''')² is a trigonometric polynomial of degree
# ≤ 2m ≤ 8 in s on [−h, h], h < π, i.e. frequencies ≤ 8π on the reference interval [−1, 1]; 32 nodes
# integrate cos(ωx) there to 3e-15 absolute for every ω ≤ 8π (measured; the error falls super-
# geometrically with the node count), so the rule is exact to rounding.  Every entry of G integrates an
# even function (a product of two even or two odd jerks), so only the 16 positive nodes are used, with
# doubled weights: the same rule at half the cost.
_GAUSS_NODES = 32
_gx, _gw = np.polynomial.legendre.leggauss(_GAUSS_NODES)
_GAUSS_X, _GAUSS_W = _gx[_gx > 0], 2.0 * _gw[_gx > 0]


def _gram_batch(m: int, thetas: np.ndarray) -> np.ndarray:
    """G for every θ in ``thetas`` (n,), shape (n, 2m, 2m); unchecked."""
    h = 0.5 * np.asarray(thetas, dtype=float)
    n = h.size
    phi = _basis_rows(m, (h[:, None] * _GAUSS_X).reshape(-1), 3).reshape(2 * m, n, _GAUSS_X.size)
    wphi = phi * (h[:, None] * _GAUSS_W)
    G = np.zeros((n, 2 * m, 2 * m))
    # The jerk of an even basis function is odd and vice versa: the even-odd blocks vanish exactly.  Sums over
    # the nodes in a fixed order (batch-independent rounding, like _basis_rows).
    for lo in (0, m):
        for i in range(lo, lo + m):
            for j in range(i, lo + m):
                acc = wphi[i, :, 0] * phi[j, :, 0]
                for q in range(1, _GAUSS_X.size):
                    acc += wphi[i, :, q] * phi[j, :, q]
                G[:, i, j] = G[:, j, i] = acc
    return G


def _q_batch(m: int, thetas: np.ndarray) -> np.ndarray:
    T = _transfer_batch(m, thetas)
    Q = np.swapaxes(T, 1, 2) @ _gram_batch(m, thetas) @ T
    return 0.5 * (Q + np.swapaxes(Q, 1, 2))


@functools.lru_cache(maxsize=1024)
def _gram_cached(m: int, theta: float) -> np.ndarray:
    return _readonly(_gram_batch(m, np.array([theta]))[0])


@functools.lru_cache(maxsize=1024)
def _q_cached(m: int, theta: float) -> np.ndarray:
    return _readonly(_q_batch(m, np.array([theta]))[0])


def jerk_gram(m: int, theta: float) -> np.ndarray:
    """Gram matrix of the squared jerk in half-angle coefficient space (math.md §1).

    ``∫_0^θ (y'''(t))² dt = cᵀ G c`` for each joint's coefficient vector ``c`` (normalised time; multiply by
    ``c_time⁵`` for SI, eq. 6).  Even (``c_j``) and odd (``d_j``) parts are orthogonal, so G is
    block-diagonal; the ``c_0`` row is zero.  Computed by 32-point Gauss-Legendre quadrature of the basis
    jerks, exact to rounding for these trigonometric polynomials (see ``_GAUSS_NODES``).  Mathematically
    ``G = Xᵀ G_mid X`` with ``G_mid`` the closed form of math.md §1 and ``a = X c`` the midpoint trig
    coefficients, but computed without that product's cancellation.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    theta : float
        Normalised segment length θ [rad].

    Returns
    -------
    G : ndarray, shape (2m, 2m), read-only, symmetric positive semi-definite
    """
    m = _check_m(m)
    return _gram_cached(m, _check_theta(m, theta))


def jerk_q(m: int, theta: float) -> np.ndarray:
    """Squared-jerk matrix in end-data space: ``∫_0^θ (y''')² dt = wᵀ Q w`` per joint, ``Q = Tᵀ G T``.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    theta : float
        Normalised segment length θ [rad].

    Returns
    -------
    Q : ndarray, shape (2m, 2m), read-only, symmetric positive semi-definite
        Acts on ``w = [D0; D1]``.
    """
    m = _check_m(m)
    return _q_cached(m, _check_theta(m, theta))


# --- jerk-optimal knot derivatives (paper sec. 2.2, math.md §1) ------------------------------------------


def optimal_knot_data(m: int, thetas: Any, y: Any, D_first: Any, D_last: Any) -> np.ndarray:
    """Jerk-optimal knot derivatives of a trigonometric spline through given positions.

    The "optimisation procedure" of paper sec. 2.2 (math.md §1): with all positions and the derivatives of
    order 1..m−1 at the first and last knot fixed, the derivatives of order 1..m−1 at the interior knots
    minimise ``Σ_i ∫ (y''')² dt`` over all segments, in closed form ``x* = −Q_ff⁻¹ Q_fz z``.  ``Q_ff`` is
    block-tridiagonal with (m−1)×(m−1) blocks and SPD; it is solved banded (Cholesky,
    :func:`scipy.linalg.solveh_banded`) for all joints at once in O(N) time and memory.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    thetas : array_like, shape (N,)
        Normalised segment lengths θ_i [rad], N ≥ 1.
    y : array_like, shape (N+1, dof)
        Knot positions [rad].
    D_first, D_last : array_like, shape (m−1, dof)
        Fixed derivatives of order 1..m−1 at the first and last knot, normalised time (divide SI
        derivatives by ``c**r``, c of eq. 6 [rad/s]).

    Returns
    -------
    D : ndarray, shape (N+1, m, dof)
        Full knot data, ``D[i, r] = y^(r)`` at knot i; ``D[:, 0] = y``, ``D[0, 1:] = D_first``,
        ``D[N, 1:] = D_last``.  With N = 1 there are no free unknowns.

    Raises
    ------
    SolverError
        ``Q_ff`` is not numerically positive definite (only for θ in the range flagged by
        :func:`check_conditioning`).
    """
    m = _check_m(m)
    th = _check_thetas(m, thetas)
    n = th.size
    q = as_float_array("y", y, ndim=2)
    if q.shape[0] != n + 1:
        raise ShapeError(f"y must have shape (N+1, dof) = ({n + 1}, dof) for thetas of shape {th.shape}, "
                         f"got shape {q.shape}")  # fmt: skip
    dof = q.shape[1]
    ends = []
    for name, value in (("D_first", D_first), ("D_last", D_last)):
        v = as_float_array(name, value, ndim=2)
        if v.shape != (m - 1, dof):
            raise ShapeError(f"{name} must have shape (m−1, dof) = ({m - 1}, {dof}), got shape {v.shape}")
        ends.append(v)
    D = np.zeros((n + 1, m, dof))
    D[:, 0] = q
    D[0, 1:] = ends[0]
    D[n, 1:] = ends[1]
    if n == 1:
        return D
    b = m - 1  # block size: unknowns per interior knot
    nb = n - 1  # interior knots
    u = 2 * b - 1  # upper bandwidth of Q_ff
    ab = np.zeros((u + 1, nb, b))  # upper band storage, ab[u + i − j, j]; column j = p·b + c ↔ [p, c]
    rhs = np.zeros((nb, b, dof))
    for a, z, Q in _chunks(m, th, _q_batch):
        # Segment i (a ≤ i < z) joins knots i and i+1; its unknowns are knot i (block i−1, Q rows 1..m−1)
        # and knot i+1 (block i, Q rows m+1..2m−1).  Free entries of D are still zero here, so Q @ w is
        # the fixed part's gradient Q_fz z.
        w = np.concatenate([D[a:z], D[a + 1 : z + 1]], axis=1)
        g = Q @ w
        lo, hi = max(a, 1), z  # segments whose left knot is interior (i ≥ 1)
        if hi > lo:
            rhs[lo - 1 : hi - 1] -= g[lo - a : hi - a, 1:m]
            blk = Q[lo - a : hi - a, 1:m, 1:m]
            for r in range(b):
                for c in range(r, b):
                    ab[u + r - c, lo - 1 : hi - 1, c] += blk[:, r, c]
        lo, hi = a, min(z, n - 1)  # segments whose right knot is interior (i ≤ N − 2)
        if hi > lo:
            rhs[lo:hi] -= g[: hi - lo, m + 1 :]
            blk = Q[: hi - lo, m + 1 :, m + 1 :]
            for r in range(b):
                for c in range(r, b):
                    ab[u + r - c, lo:hi, c] += blk[:, r, c]
        lo, hi = max(a, 1), min(z, n - 1)  # segments with both knots interior: off-diagonal block
        if hi > lo:
            off = Q[lo - a : hi - a, 1:m, m + 1 :]  # rows knot i (block i−1), cols knot i+1 (block i)
            for r in range(b):
                for c in range(b):
                    ab[u + r - c - b, lo:hi, c] = off[:, r, c]
    try:
        from scipy.linalg import solveh_banded  # deferred to the first plan

        x = solveh_banded(ab.reshape(u + 1, nb * b), rhs.reshape(nb * b, dof), lower=False,
                                       check_finite=False)  # fmt: skip
    except np.linalg.LinAlgError as exc:
        raise SolverError(
            f"the jerk system Q_ff is not numerically positive definite (thetas in [{th.min():.3g}, "
            f"{th.max():.3g}] rad; see check_conditioning)",
            status="not positive definite",
        ) from exc
    D[1:n, 1:] = x.reshape(nb, b, dof)
    return D


@functools.lru_cache(maxsize=256)
def _gain_cached(m: int, thetas: tuple[float, ...]) -> np.ndarray:
    n = len(thetas)
    size = (n + 1) * m
    Qt = np.zeros((size, size))
    for i, th in enumerate(thetas):
        Qt[i * m : (i + 2) * m, i * m : (i + 2) * m] += _q_cached(m, th)
    free = [i * m + r for i in range(1, n) for r in range(1, m)]
    fixed = list(range(m)) + [i * m for i in range(1, n)] + [n * m + r for r in range(m)]
    K = -np.linalg.solve(Qt[np.ix_(free, free)], Qt[np.ix_(free, fixed)])
    return _readonly(K)


def gain_matrix(m: int, thetas: tuple[float, ...]) -> np.ndarray:
    """Gain of the jerk-optimal interior knot derivatives of a small patch: ``x* = K @ z`` (math.md §2).

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    thetas : tuple of float, length N, 2 ≤ N ≤ GAIN_MAX_SEGMENTS
        Normalised lengths θ_i [rad] of the patch's segments (N = 2 for the sec. 3.2 patch).

    Returns
    -------
    K : ndarray, shape ((N−1)(m−1), 2m + N − 1), read-only
        Columns act on ``z = [y_0, y'_0, …, y_0^(m−1), y_1, …, y_{N−1}, y_N, y'_N, …, y_N^(m−1)]``: the full
        data at the first knot, the interior positions, the full data at the last knot (normalised-time
        derivatives).  Rows give ``x = [y'_1, …, y_1^(m−1), y'_2, …, y_{N−1}^(m−1)]``, knot by knot.
        Equals what :func:`optimal_knot_data` returns for the same data.
    """
    m = _check_m(m)
    th = _check_thetas(m, thetas)
    if not 2 <= th.size <= GAIN_MAX_SEGMENTS:
        raise ShapeError(f"thetas must hold 2..{GAIN_MAX_SEGMENTS} segment lengths, got {th.size}")
    return _gain_cached(m, tuple(float(v) for v in th))
