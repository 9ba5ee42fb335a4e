"""Math kernel of the trigonometric spline (paper sec. 2.2, eq. 5; math.md §1 and §2).

One segment of order ``m`` (3 gives C², 4 gives C³) lives on normalised time ``t`` in ``[0, θ]`` [rad].
All functions here work in the *midpoint basis*: with ``s = t − θ/2`` and ``h = θ/2``,

    y(s) = A0 + Σ_{k=1}^{m−1} (A_k cos ks + B_k sin ks) + B_m sin ms,

which is eq. 5 with its phase ``Σ τ_j / 2m = θ/2`` absorbed (math.md §1).  A coefficient vector has length
``2m`` laid out as ``[A0, A1, …, A_{m−1}, B1, …, B_m]``; arrays for many joints have shape ``(2m, dof)`` and
for many segments ``(K, 2m, dof)``.  The end data of a segment are ``D0[r] = y^(r)(0)`` and
``D1[r] = y^(r)(θ)`` for ``r = 0..m−1`` (normalised-time derivatives, shape ``(m, dof)``), and
``w = [D0; D1]`` has shape ``(2m, dof)``.

Matrix builders are cached on ``(m, θ)`` and return read-only arrays.  The hot paths (:func:`evaluate`,
:func:`evaluate_one`) check only what is cheap; :func:`evaluate_one` checks nothing (internal real-time
path).  :func:`paper_coeffs` and :func:`paper_evaluate` evaluate eq. 5 literally and exist as an
independent check for tests and documentation only.
"""

from __future__ import annotations

import functools
import logging
import math
import warnings
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import scipy.linalg

from ._validation import as_float, as_float_array, check_nu
from .errors import IllConditionedWarning, InputError, KnotError, ShapeError, SolverError

__all__ = [
    "ORDERS",
    "MAX_NU",
    "COND_LIMIT",
    "THETA_WARN_LOW",
    "THETA_WARN_HIGH",
    "THETA_FLOOR",
    "THETA_CEIL",
    "GAIN_MAX_SEGMENTS",
    "transfer",
    "segment_coeffs",
    "spline_coeffs",
    "evaluate",
    "evaluate_one",
    "jerk_gram",
    "jerk_q",
    "optimal_knot_data",
    "gain_matrix",
    "paper_coeffs",
    "paper_evaluate",
    "full_system_determinant",
    "abs_bound",
    "check_conditioning",
]

logger = logging.getLogger(__name__)

#: The spline orders supported: 3 (pos, vel, acc fixed at the knots, C²) and 4 (also jerk, C³).
ORDERS = (3, 4)

#: Highest normalised derivative order :func:`evaluate` returns (snap).
MAX_NU = 4

# --- conditioning bounds ------------------------------------------------------------------------------
# Measured with cond(T) (2-norm) of the end-data -> coefficient map of :func:`transfer`; evaluating a segment
# loses about log10(cond(T)) digits, because its coefficients grow like |T| |w| and cancel.  cond(T) is
# symmetric about θ = π, cond(T)(θ) = cond(T)(2π − θ), and grows like θ⁻⁵ (m = 3) / θ⁻⁷ (m = 4) as θ → 0
# and likewise as θ → 2π where the system is singular (det ∝ sin⁹(θ/2) resp. sin¹⁶(θ/2)).  Measured:
#   m = 3: cond(T) = 532 at π/3, 1.1e6 at 0.2, 1e8 at 0.0803, 1e14 at 0.00507
#   m = 4: cond(T) = 1.1e5 at π/4, 4.4e6 at 0.5, 1e8 at 0.334, 1e14 at 0.0479
#: Warn when cond(T) exceeds this: more than 8 of the 16 digits are lost (1e-8 relative errors).
COND_LIMIT = 1e8
#: θ [rad] below which cond(T) > COND_LIMIT (measured crossing rounded up: the warning errs on the safe side).
THETA_WARN_LOW = {3: 0.081, 4: 0.335}
#: θ [rad] above which cond(T) > COND_LIMIT (the mirror image 2π − THETA_WARN_LOW).
THETA_WARN_HIGH = {m: 2.0 * math.pi - lo for m, lo in THETA_WARN_LOW.items()}
#: θ [rad] at or below which cond(T) ≥ 1e14 (fewer than 2 digits left): refused with KnotError.
THETA_FLOOR = {3: 0.005, 4: 0.047}
#: θ [rad] at or above which cond(T) ≥ 1e14 (2π − THETA_FLOOR): refused with KnotError.
THETA_CEIL = {m: 2.0 * math.pi - lo for m, lo in THETA_FLOOR.items()}

#: Largest number of segments :func:`gain_matrix` builds a dense gain for (it is meant for small patches).
GAIN_MAX_SEGMENTS = 64

# Number of segments whose matrices are built at once in the batched paths; bounds temporary memory to
# about _CHUNK * (2m)² floats (4 MiB for m = 4) whatever N is.
_CHUNK = 8192

# Points per block in :func:`evaluate`: a block's basis values and gathered coefficients (8192 × 2m × dof
# floats, 3 MiB for m = 4, dof = 6) stay in cache; measured 2-3x faster than one pass over 1e6 points.
_EVAL_CHUNK = 8192

# Relative inflation of :func:`abs_bound`, covering the rounding of the bound itself and of an evaluation
# (at most ~2m + 2 roundings of terms no larger than the bound, so a few 1e-16; 1e-12 is generous).
_BOUND_SAFETY = 1e-12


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


# --- transfer matrix (math.md §1, midpoint split) --------------------------------------------------------


def _transfer_batch(m: int, thetas: np.ndarray) -> np.ndarray:
    """T for every θ in ``thetas`` (n,), shape (n, 2m, 2m); unchecked."""
    h = 0.5 * np.asarray(thetas, dtype=float)
    n = h.size
    E = np.zeros((n, m, m))
    O = np.zeros((n, m, m))
    E[:, 0, 0] = 1.0
    for k in range(1, m + 1):
        ck, sk = np.cos(k * h), np.sin(k * h)
        for r in range(m):
            if k < m:
                E[:, r, k] = k**r * _dcos(r, ck, sk)
            O[:, r, k - 1] = k**r * _dsin(r, ck, sk)
    Ei = np.linalg.inv(E)
    Oi = np.linalg.inv(O)
    sign = np.array([(-1.0) ** r for r in range(m)])  # P = diag((−1)^r)
    T = np.empty((n, 2 * m, 2 * m))
    # e = (D1 + P D0)/2, o = (D1 − P D0)/2; A = E⁻¹ e, B = O⁻¹ o.
    T[:, :m, :m] = 0.5 * Ei * sign
    T[:, :m, m:] = 0.5 * Ei
    T[:, m:, :m] = -0.5 * Oi * sign
    T[:, m:, m:] = 0.5 * Oi
    return T


@functools.lru_cache(maxsize=1024)
def _transfer_cached(m: int, theta: float) -> np.ndarray:
    return _readonly(_transfer_batch(m, np.array([theta]))[0])


def transfer(m: int, theta: float) -> np.ndarray:
    """Matrix mapping a segment's end data to its midpoint-basis coefficients (math.md §1, eq. 5).

    Built with the midpoint split: with ``e_r = (D1[r] + (−1)^r D0[r]) / 2`` and
    ``o_r = (D1[r] − (−1)^r D0[r]) / 2`` the even coefficients solve ``E A = e`` and the odd ones
    ``O B = o``, two m×m systems, instead of the full 2m×2m system of eq. 5.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    theta : float
        Normalised segment length θ [rad], in ``(THETA_FLOOR[m], THETA_CEIL[m])``.

    Returns
    -------
    T : ndarray, shape (2m, 2m), read-only
        ``coeffs = T @ w`` with ``w = [D0; D1]`` and coefficients ``[A0, A1..A_{m−1}, B1..B_m]``.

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
        Midpoint-basis coefficients ``[A0, A1..A_{m−1}, B1..B_m]`` (1-D when ``D0`` and ``D1`` are).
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
        Midpoint-basis coefficients, one segment per point (or a table of segments indexed by ``seg``).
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
    Costs one ``cos`` and one ``sin`` per point (higher harmonics by angle addition) and 2m multiply-adds
    per point and joint.  Points are processed in blocks of ``_EVAL_CHUNK`` so the temporaries stay in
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


def _basis(m: int, x: np.ndarray, nu: int) -> np.ndarray:
    """Values of the ν-th derivatives of the 2m basis functions at offsets ``x`` (n,), shape (n, 2m)."""
    phi = np.empty((x.size, 2 * m))
    phi[:, 0] = 1.0 if nu == 0 else 0.0
    c1, s1 = np.cos(x), np.sin(x)
    ck, sk = c1, s1
    for k in range(1, m + 1):
        if k > 1:
            # cos(kx), sin(kx) by angle addition: the error grows by about 1 ulp per step (k ≤ 4).
            ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
        scale = float(k**nu)
        if k < m:
            phi[:, k] = scale * _dcos(nu, ck, sk)
        phi[:, m - 1 + k] = scale * _dsin(nu, ck, sk)
    return phi


# Scalar fast path tables, per m and ν: (factor of A0, sign·k^ν of A_1..A_{m−1}, sign·k^ν of B_1..B_m,
# whether ν is odd — then the A-terms use sin and the B-terms cos).
_ONE_TABLE: dict[int, list[tuple[Any, ...]]] = {}
for _m in ORDERS:
    _ONE_TABLE[_m] = []
    for _nu in range(MAX_NU + 1):
        _q = _nu % 4
        _sa = 1.0 if _q in (0, 3) else -1.0
        _sb = 1.0 if _q in (0, 1) else -1.0
        _ONE_TABLE[_m].append(
            (1.0 if _nu == 0 else 0.0,)
            + tuple(_sa * k**_nu for k in range(1, _m))
            + tuple(_sb * k**_nu for k in range(1, _m + 1))
            + (_nu % 2 == 1,)
        )


def evaluate_one(m: int, coeffs: np.ndarray, s: float, nu: int = 0) -> np.ndarray:
    """Evaluate one point of one segment: the unchecked scalar fast path (about 1.5 µs).

    Parameters
    ----------
    m : int
        Spline order, 3 or 4 (not checked).
    coeffs : ndarray, shape (2m, dof)
        Midpoint-basis coefficients of the segment (not checked).
    s : float
        Offset from the segment midpoint [rad].
    nu : int
        Normalised derivative order, 0..4 (not checked).

    Returns
    -------
    y : ndarray, shape (dof,)
        ``y^(nu)(s)``.
    """
    cos, sin = math.cos, math.sin
    if m == 4:
        f0, a1, a2, a3, b1, b2, b3, b4, odd = _ONE_TABLE[4][nu]
        c1, s1, c2, s2, c3, s3 = cos(s), sin(s), cos(2.0 * s), sin(2.0 * s), cos(3.0 * s), sin(3.0 * s)
        if odd:
            phi = (f0, a1 * s1, a2 * s2, a3 * s3, b1 * c1, b2 * c2, b3 * c3, b4 * cos(4.0 * s))
        else:
            phi = (f0, a1 * c1, a2 * c2, a3 * c3, b1 * s1, b2 * s2, b3 * s3, b4 * sin(4.0 * s))
    else:
        f0, a1, a2, b1, b2, b3, odd = _ONE_TABLE[3][nu]
        c1, s1, c2, s2 = cos(s), sin(s), cos(2.0 * s), sin(2.0 * s)
        if odd:
            phi = (f0, a1 * s1, a2 * s2, b1 * c1, b2 * c2, b3 * cos(3.0 * s))
        else:
            phi = (f0, a1 * c1, a2 * c2, b1 * s1, b2 * s2, b3 * sin(3.0 * s))
    return np.array(phi).dot(coeffs)


# --- jerk functional (math.md §1) -----------------------------------------------------------------------


def _sinc_sum(h: np.ndarray, k: int, l: int, sign: float) -> np.ndarray:
    """sin((k−l)h)/(k−l) + sign·sin((k+l)h)/(k+l), with the k = l limit h."""
    first = h if k == l else np.sin((k - l) * h) / (k - l)
    return first + sign * np.sin((k + l) * h) / (k + l)


def _gram_batch(m: int, thetas: np.ndarray) -> np.ndarray:
    """G for every θ in ``thetas`` (n,), shape (n, 2m, 2m); unchecked."""
    h = 0.5 * np.asarray(thetas, dtype=float)
    G = np.zeros((h.size, 2 * m, 2 * m))
    # y''' = Σ_k k³ (A_k sin ks − B_k cos ks); over [−h, h]: ∫ sin ks sin ls = S_kl, ∫ cos ks cos ls = C_kl,
    # ∫ sin ks cos ls = 0.
    for k in range(1, m + 1):
        for l in range(k, m + 1):
            w = float(k**3 * l**3)
            if l < m:
                G[:, k, l] = G[:, l, k] = w * _sinc_sum(h, k, l, -1.0)
            G[:, m - 1 + k, m - 1 + l] = G[:, m - 1 + l, m - 1 + k] = w * _sinc_sum(h, k, l, 1.0)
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
    """Gram matrix of the squared jerk in coefficient space, in closed form (math.md §1).

    ``∫_0^θ (y'''(t))² dt = cᵀ G c`` for each joint's coefficient vector ``c`` (normalised time; multiply by
    ``c_time⁵`` for SI, eq. 6).  Even (A) and odd (B) parts are orthogonal, so G is block-diagonal with
    ``G[A_k, A_l] = k³l³ S_kl`` and ``G[B_k, B_l] = k³l³ C_kl``; the A0 row is zero.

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
        x = scipy.linalg.solveh_banded(ab.reshape(u + 1, nb * b), rhs.reshape(nb * b, dof), lower=False,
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


# --- eq. 5 literally (independent check) ---------------------------------------------------------------


def paper_coeffs(m: int, theta: float, coeffs: Any) -> tuple[Any, np.ndarray, np.ndarray, Any]:
    """Convert midpoint-basis coefficients to the form of eq. 5 (math.md §1).

    ``y(t) = a0 + Σ_{k=1}^{m−1} (a_k cos kt + b_k sin kt) + a_m sin(m (t − θ/2))`` on ``t ∈ [0, θ]``, with
    ``a_k = A_k cos kh − B_k sin kh``, ``b_k = A_k sin kh + B_k cos kh``, ``a0 = A0``, ``a_m = B_m``.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    theta : float
        Normalised segment length θ [rad].
    coeffs : array_like, shape (2m,) or (2m, dof)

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
    A, B = c[1:m], c[m : 2 * m - 1]
    k = np.arange(1, m, dtype=float).reshape((m - 1,) + (1,) * (c.ndim - 1))
    a = A * np.cos(k * h) - B * np.sin(k * h)
    b = A * np.sin(k * h) + B * np.cos(k * h)
    return c[0], a, b, c[2 * m - 1]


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


# --- bounds and conditioning ----------------------------------------------------------------------------


def abs_bound(m: int, coeffs: Any, nu: int = 0) -> np.ndarray:
    """Guaranteed upper bound of ``|y^(nu)(s)|`` over the whole segment (any s, in fact).

    ``|A_k cos(ks+φ) + B_k sin(ks+φ)| ≤ hypot(A_k, B_k)``, so
    ``|y^(ν)| ≤ δ_{ν0}|A0| + Σ_{k<m} k^ν hypot(A_k, B_k) + m^ν |B_m|``, inflated by a relative 1e-12 to cover
    rounding.  It never under-estimates, which collision certification relies on.

    Parameters
    ----------
    m : int
        Spline order, 3 or 4.
    coeffs : array_like, shape (..., 2m, dof)
        Midpoint-basis coefficients (any leading batch shape).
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
    k = np.arange(1, m, dtype=float)[:, None] ** nu
    bound = (k * np.hypot(c[..., 1:m, :], c[..., m : 2 * m - 1, :])).sum(axis=-2)
    bound += float(m**nu) * np.abs(c[..., 2 * m - 1, :])
    if nu == 0:
        bound += np.abs(c[..., 0, :])
    return bound * (1.0 + _BOUND_SAFETY)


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
