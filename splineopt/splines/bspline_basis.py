"""Local evaluation of the cubic B-spline basis on the clamped knot vector (math.md §3, paper eq. 7–9).

Conventions shared with the B-spline trajectory engine:

* knots ``t_0 < ... < t_n`` (``n >= 2``);
* extended knot vector ``tk`` of length ``n + 7``:
  ``[t_0, t_0, t_0, t_0, t_1, ..., t_{n-1}, t_n, t_n, t_n, t_n]``, so ``tk[j + 3] = t_j`` and array index
  ``p`` of ``tk`` is the paper's ``t'_{p-1}``;
* control points: ``n + 3`` rows, row ``r`` is the paper's ``d_{r-1}``; its basis function ``N_r`` is
  supported on ``[tk[r], tk[r + 4]]``;
* segment ``k = [t_k, t_{k+1}]`` is the knot span ``s = k + 3`` of ``tk`` (``tk[s] <= t < tk[s + 1]``) and
  uses rows ``s - 3 .. s = k .. k + 3``.

Everything here touches at most the eight knots ``tk[s - 3 .. s + 4]`` around a span, so a call costs O(1)
in ``n``.  These are internal helpers: :func:`basis_values` and :func:`knot_collocation` check only their
integer arguments (cheaply); the knot vector is validated once, by :func:`extended_knots`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validation import as_int, check_nu, check_times

__all__ = ["DEGREE", "extended_knots", "find_span", "basis_values", "knot_collocation"]

#: Degree of the B-spline (cubic).
DEGREE = 3

#: Fewest knots ``t_0 .. t_n`` the B-spline engine accepts (``n >= 2``).
MIN_KNOTS = 3


def extended_knots(times: Any) -> np.ndarray:
    """Return the clamped cubic knot vector of the knot times (math.md §3).

    Parameters
    ----------
    times : array_like, shape (n+1,)
        Knot times ``t_0 < t_1 < ... < t_n`` [s], ``n >= 2``.

    Returns
    -------
    tk : ndarray, shape (n+7,)
        ``[t_0, t_0, t_0, t_0, t_1, ..., t_{n-1}, t_n, t_n, t_n, t_n]`` [s].

    Raises
    ------
    KnotError
        Fewer than 3 knots, times not strictly increasing, or an interval below the documented minimum.
    ShapeError, NonFiniteError
        ``times`` is not a finite 1-D array.
    """
    return knot_vector(check_times(times, min_knots=MIN_KNOTS, engine="bspline"))


def knot_vector(times: np.ndarray) -> np.ndarray:
    """:func:`extended_knots` of already validated times (unchecked).

    Array index p holds the paper's t'_{p-1}; control-point row r (the paper's d_{r-1}) has its basis
    function supported on [tk[r], tk[r+4]].
    """
    return np.concatenate([np.repeat(times[0], 4), times[1:-1], np.repeat(times[-1], 4)])


def find_span(tk: np.ndarray, t: float) -> int:
    """Return the knot span ``s`` (index into ``tk``) whose polynomial piece is used at time ``t``.

    ``s = k + 3`` for ``t`` in segment ``k = [t_k, t_{k+1})``; times before ``t_0`` use the first segment,
    times at or after ``t_n`` the last one (so ``t_n`` is evaluated as a left limit).  O(log n).

    Parameters
    ----------
    tk : ndarray, shape (n+7,)
        Extended knot vector from :func:`extended_knots` [s].
    t : float
        Time [s].

    Returns
    -------
    int
        Span index in ``3 .. n+2``.
    """
    n = tk.shape[0] - 7
    # searchsorted over the distinct knots t_0..t_n = tk[3:n+4]
    k = int(np.searchsorted(tk[3 : n + 4], t, side="right")) - 1
    k = min(max(k, 0), n - 1)
    return k + 3


def basis_values(tk: np.ndarray, span: int, t: float, nu: int = 0) -> np.ndarray:
    """Values (or derivatives) of the four cubic basis functions that are non-zero on a knot span.

    Local Cox–de Boor recursion (eq. 7): ``N_{j,0}`` is the indicator of ``[tk[j], tk[j+1])`` and
    ``N_{j,p} = w_{j,p} N_{j,p-1} + (1 - w_{j+1,p}) N_{j+1,p-1}`` with
    ``w_{j,p}(t) = (t - tk[j]) / (tk[j+p] - tk[j])``.  The ``nu``-th derivative uses
    ``N'_{j,p} = p (N_{j,p-1} / (tk[j+p] - tk[j]) - N_{j+1,p-1} / (tk[j+p+1] - tk[j+1]))`` applied ``nu``
    times to the coefficients, then the degree ``3 - nu`` values.  Only the 8 knots ``tk[span-3 .. span+4]``
    are read; every denominator met is ``>= tk[span+1] - tk[span] > 0``.

    Parameters
    ----------
    tk : ndarray, shape (n+7,)
        Extended knot vector from :func:`extended_knots` [s].
    span : int
        Knot-span index into ``tk``, ``3 <= span <= n+2``; segment ``k`` is ``span = k + 3``.
    t : float
        Time [s], normally in ``[tk[span], tk[span+1]]``; the polynomial piece of that span is evaluated (so
        at the right end of the span this is the left limit, and outside it an extrapolation).
    nu : int, optional
        Derivative order, 0..3.

    Returns
    -------
    ndarray, shape (4,)
        ``d^nu N_r / dt^nu (t)`` [1/s^nu] for rows ``r = span-3, ..., span`` (segment ``k`` uses rows
        ``k .. k+3``).

    Raises
    ------
    InputError, DomainError
        ``span`` or ``nu`` is not an integer in range.
    """
    n = tk.shape[0] - 7
    s = as_int("span", span, lo=3, hi=n + 2)
    nu = check_nu(nu, DEGREE)
    return _local_basis(tk[s - 3 : s + 5].tolist(), float(t), nu)


def _local_basis(u: list[float], t: float, nu: int) -> np.ndarray:
    """Unchecked core of :func:`basis_values` on the 8 local knots ``u = tk[span-3 .. span+4]``.

    Local index ``3`` is the span, so ``u[j - span + 3] = tk[j]``.
    """
    q = DEGREE - nu
    # Values of the q+1 degree-q functions N_{s-q..s, q}(t) (triangular recursion).
    b = [1.0]
    for p in range(1, q + 1):
        new = [0.0] * (p + 1)
        for m in range(p + 1):
            j = 3 - p + m  # local index of N_{j,p}
            v = 0.0
            if m >= 1:  # term with N_{j,p-1} = b[m-1]
                v += (t - u[j]) / (u[j + p] - u[j]) * b[m - 1]
            if m <= p - 1:  # term with N_{j+1,p-1} = b[m]
                v += (u[j + p + 1] - t) / (u[j + p + 1] - u[j + 1]) * b[m]
            new[m] = v
        b = new
    if nu == 0:
        return np.array(b)
    # Coefficients of the 4 cubic functions on the local degree-p basis: start with the identity and
    # differentiate nu times; c[:, m] multiplies N_{s-p+m, p}.
    c = np.eye(DEGREE + 1)
    for p in range(DEGREE, q, -1):
        d = np.empty((DEGREE + 1, p))
        for m in range(p):
            j = 3 - p + 1 + m  # local index of the degree-(p-1) function N_{j,p-1}
            d[:, m] = p * (c[:, m + 1] - c[:, m]) / (u[j + p] - u[j])
        c = d
    return c @ np.array(b)


def _knot_values(tk: np.ndarray, n: int, k: int) -> tuple[int, list[float]]:
    """Unchecked: first non-zero row at knot ``t_k`` and the values ``N_r(t_k)`` (1 or 3 of them)."""
    if k == 0:
        return 0, [1.0]
    if k == n:
        return n + 2, [1.0]
    # t_k is the left end of segment k (span k+3, rows k..k+3); N_{k+3}(t_k) = 0 there.
    u = tk[k : k + 8].tolist()
    return k, _local_basis(u, u[3], 0)[:3].tolist()


def knot_collocation(tk: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Non-zero basis values ``N_r(t_k)`` at knot ``t_k`` (one row of the collocation matrix, math.md §4).

    Parameters
    ----------
    tk : ndarray, shape (n+7,)
        Extended knot vector from :func:`extended_knots` [s].
    k : int
        Knot index, ``0 <= k <= n``.

    Returns
    -------
    rows : ndarray of int, shape (1,) or (3,)
        Control rows whose basis function is non-zero at ``t_k``: ``[0]`` at ``t_0``, ``[n+2]`` at ``t_n``,
        ``[k, k+1, k+2]`` at interior knots.
    values : ndarray of float, shape like ``rows``
        ``N_r(t_k)`` (they sum to 1).
    """
    n = tk.shape[0] - 7
    k = as_int("k", k, lo=0, hi=n)
    r0, vals = _knot_values(tk, n, k)
    return np.arange(r0, r0 + len(vals)), np.array(vals)
