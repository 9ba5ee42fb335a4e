"""Control-point corrections that move one knot of a cubic B-spline (paper §3.3, math.md §3–4): the front
door :func:`correction_weights`.

Moving knot ``i`` by ``m_i`` (every joint at once) is done by moving a few control rows:
``d[rows] += weights[:, None] * m_i[None, :]``.  The weights depend only on the knot vector, never on
``m_i``, so they are computed once per knot and cached by the engine; a modification is then O(1).

Methods (row ``r`` is the paper's ``d_{r-1}``; see :mod:`splineopt.splines.bspline_basis` for the conventions):

``"one-point"``
    Eq. 11: row ``i+1`` moves by ``1 / N_{i+1}(t_i)``.  Moves ``q_{i±1}`` (1/4 on uniform knots).
``"three-point"``
    Eq. 16 with the corrections of math.md §3: rows ``i, i+1, i+2``.  Moves ``q_{i±1}`` and ``q_{i±2}``
    (1/32 and -1/16 on uniform knots).
``"five-point"``
    Theorem 1 (uniform knots only): rows ``i-1 .. i+3`` by ``3/26, -6/13, 45/26, -6/13, 3/26``; moves only
    ``q_{i±3}`` (by 1/52).
``"optimal"``
    math.md §4: over a window of admissible rows, minimise the effects on the other knots: ``"S"``
    (sum of absolute values, an LP), ``"minmax"`` (largest absolute value, an LP) or ``"L2"`` (sum of
    squares, a QP solved in closed form).  The LPs are solved exactly by vertex enumeration with a dual
    certificate, else through :func:`qpsolvers.solve_problem` and then polished to an exact vertex.

End knots (paper §3.3): ``i = 0`` moves ``d_{-1}`` (row 0) by ``m_0`` and ``i = n`` moves ``d_{n+1}``
(row ``n+2``) by ``m_n``, whatever the method; only that knot moves, and the end velocity changes.
"""

from __future__ import annotations

from typing import Any

from .._validation import as_index, as_int
from ..errors import MethodError
from .bspline_common import CRITERIA, Correction, _check_local_knots, _check_tk
from .bspline_fixed import _end_correction, _five_point, _one_point, _three_point
from .bspline_optimal import check_solver, optimal_correction

__all__ = ["correction_weights", "BSPLINE_METHODS"]

#: Valid values of ``method`` (the B-spline engine's modification methods, its default first).
BSPLINE_METHODS = ("optimal", "one-point", "three-point", "five-point")

def correction_weights(
    tk: Any,
    i: Any,
    *,
    method: str,
    criterion: str = "S",
    window: int = 2,
    min_row: int = 0,
    solver: str = "osqp",
) -> Correction:
    """Control-row weights that move knot ``i`` of a cubic B-spline by a unit displacement.

    The new control points are ``d[rows] += weights[:, None] * m_i[None, :]``; the curve then passes through
    ``q_i + m_i`` (``e_i = 1`` to rounding, |e_i - 1| <= 1e-13) and changes only on ``span``.

    Parameters
    ----------
    tk : ndarray, shape (n+7,)
        Extended knot vector from :func:`splineopt.splines.bspline_basis.extended_knots` [s], ``n >= 2``.
    i : int
        Knot to move, ``0 <= i <= n``.
    method : {"one-point", "three-point", "five-point", "optimal"}
        Eq. 11, eq. 16 (corrected), Theorem 1 (uniform knots, ``4 <= i <= n-4``) or the optimal correction
        of math.md §4.  At ``i = 0`` / ``i = n`` every method moves ``d_{-1}`` / ``d_{n+1}`` (paper 3.3).
    criterion : {"S", "minmax", "L2"}, optional
        For ``method="optimal"``: minimise the sum, the maximum or the sum of squares of the effects on the
        other knots.  Ignored (but checked) for the other methods.
    window : int, optional
        Half-width of the row window of ``"optimal"``: rows ``i+1-window .. i+1+window`` (paper
        ``d_{i-window} .. d_{i+window}``), intersected with the admissible rows ``2..n`` and ``>= min_row``.
    min_row : int, optional
        Smallest control row that may move (online use: the first row whose support starts at or after
        ``t_now``, so the curve on ``[t_0, t_now]`` is unchanged).  Methods with fixed rows raise
        :class:`MethodError` if they would move a row below it.
    solver : str, optional
        qpsolvers backend for the LPs of ``"S"`` and ``"minmax"`` when their exact vertex enumeration
        does not apply (see :mod:`.bspline_optimal`); must be in ``qpsolvers.available_solvers`` (checked
        here for any other value than the default ``"osqp"``).

    Returns
    -------
    Correction
        Read-only arrays; see the class.

    Raises
    ------
    InputError, DomainError
        ``i``, ``window`` or ``min_row`` not an integer or out of range.
    MethodError
        Unknown method, criterion or solver; or a method that is not valid at this knot (three-point at
        ``i = 1, n-1``; five-point off uniform knots or near the ends; rows below ``min_row``; no admissible
        row for ``"optimal"``).
    ShapeError, KnotError
        ``tk`` is not a clamped knot vector with strictly increasing knots near ``i``.
    SolverError
        The LP solver did not report an optimal solution; ``status`` holds its words.
    """
    tk = _check_tk(tk)
    n = tk.shape[0] - 7
    i = as_index("i", i, n)
    if method not in BSPLINE_METHODS:
        raise MethodError(f"method must be one of {', '.join(map(repr, BSPLINE_METHODS))}; got {method!r}")
    if criterion not in CRITERIA:
        raise MethodError(f"criterion must be one of {', '.join(map(repr, CRITERIA))}; got {criterion!r}")
    window = as_int("window", window, lo=1)
    min_row = as_int("min_row", min_row, lo=0)
    if method == "optimal" and criterion != "L2" and solver != "osqp":
        check_solver(solver)  # the default needs no check (nor the import) unless an LP is solved
    _check_local_knots(tk, n, i, window)
    crit = criterion if method == "optimal" else None
    if i == 0 or i == n:
        return _end_correction(tk, n, i, method, crit, min_row)
    if method == "one-point":
        return _one_point(tk, n, i, min_row)
    if method == "three-point":
        return _three_point(tk, n, i, min_row)
    if method == "five-point":
        return _five_point(tk, n, i, min_row)
    return optimal_correction(tk, n, i, criterion, window, min_row, solver)
