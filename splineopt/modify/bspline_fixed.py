"""The fixed-formula B-spline corrections: eq. 11 ("one-point"), eq. 16 corrected ("three-point"),
Theorem 1 ("five-point", uniform knots) and the end-knot rule of paper §3.3."""

from __future__ import annotations

import numpy as np

from ..errors import MethodError
from .bspline_common import UNIFORM_RTOL, _finish, _require_min_row, _value


def end_rule(tk: np.ndarray, n: int, i: int) -> tuple[int, str]:
    """The row the end-knot rule moves for knot ``i = 0`` or ``n`` and the correction's note."""
    if i == 0:
        h = float(tk[4] - tk[3])
        return 0, ("end knot 0: moves d_-1 (row 0) by m_0; only q_0 moves, but the start velocity changes by "
                   f"-3 m_0 / (t_1 - t_0) = {-3.0 / h:.6g} m_0 [1/s] (paper 3.3)")
    h = float(tk[n + 3] - tk[n + 2])
    return n + 2, (f"end knot n={n}: moves d_{n + 1} (row {n + 2}) by m_n; only q_n moves, but the end velocity "
                   f"changes by +3 m_n / (t_n - t_(n-1)) = {3.0 / h:.6g} m_n [1/s] (paper 3.3)")


def one_point_note(i: int) -> str:
    """The note of the one-point correction (eq. 11) of interior knot ``i``."""
    return f"eq. 11: moves d_{i} (row {i + 1}) only; the neighbouring knots q_(i-1), q_(i+1) move as well"


def _end_correction(tk: np.ndarray, n: int, i: int, method: str, criterion: str | None, min_row: int):
    row, note = end_rule(tk, n, i)
    if row < min_row:
        raise MethodError(
            f"knot {i} cannot be corrected with min_row={min_row}: the only row that moves it is row {row}, "
            f"which lies before t_now"
        )
    return _finish(tk, n, i, method, criterion, np.array([row]), np.array([1.0]), note)


def _one_point(tk, n, i, min_row):
    row = i + 1
    _require_min_row([row], min_row, i, "one-point", "")
    w = 1.0 / _value(tk, i, row)
    return _finish(tk, n, i, "one-point", None, np.array([row]), np.array([w]), one_point_note(i))


def _three_point(tk, n, i, min_row):
    if i == 1 or i == n - 1:
        row = 1 if i == 1 else n + 1
        raise MethodError(
            f"method 'three-point' at knot {i} would move control row {row} (d_{row - 1}), which changes the "
            f"{'start' if i == 1 else 'end'} velocity; use method='optimal' (it excludes d_0 and d_n)"
        )
    rows = [i, i + 1, i + 2]
    _require_min_row(rows, min_row, i, "three-point", " Use method='optimal', which honours min_row.")
    c = _value(tk, i, i + 1)  # N_i(t_i) in paper indices
    kappa = []
    lsum = 1.0
    for side in (-1, +1):
        r = i + 1 + side  # paper d_{i±1}
        n_mid_side = _value(tk, i + side, i + 1)  # N_i(t_{i±1})
        n_side_side = _value(tk, i + side, r)  # N_{i±1}(t_{i±1})
        n_side_mid = _value(tk, i, r)  # N_{i±1}(t_i)  (math.md §3 correction of eq. 15)
        kappa.append(-n_mid_side / (n_side_side * c))  # eq. 13
        lsum += n_mid_side * n_side_mid / (n_side_side * c)  # l_i of eq. 16
    weights = np.array([kappa[0], lsum / c, kappa[1]])
    note = (
        "eq. 16 (corrected, math.md §3): moves d_(i-1), d_i, d_(i+1) (rows i..i+2); q_(i±1) and q_(i±2) move "
        "as well"
    )
    return _finish(tk, n, i, "three-point", None, np.array(rows), weights, note)


def _five_point(tk, n, i, min_row):
    if not 4 <= i <= n - 4:
        raise MethodError(
            f"method 'five-point' (Theorem 1) is exact only for 4 <= i <= n-4 (n={n}), got knot {i}: "
            f"near the ends the repeated knots change the basis values; use method='optimal'"
        )
    h = np.diff(tk[i - 1 : i + 8])  # intervals of t_{i-4} .. t_{i+4}
    hm = float(np.mean(h))
    dev = float(np.max(np.abs(h - hm)))
    if dev > UNIFORM_RTOL * hm:
        raise MethodError(
            f"method 'five-point' (Theorem 1) needs uniformly spaced knots t_{i - 4}..t_{i + 4}; their "
            f"intervals differ by up to {dev / hm:.3g} of the mean (tolerance {UNIFORM_RTOL:g}), so q_i "
            f"would be missed; use method='optimal'"
        )
    rows = list(range(i - 1, i + 4))
    _require_min_row(rows, min_row, i, "five-point", " Use method='optimal', which honours min_row.")
    weights = np.array([3 / 26, -6 / 13, 45 / 26, -6 / 13, 3 / 26])
    note = "Theorem 1 (uniform knots): moves d_(i-2)..d_(i+2); q_(i±1), q_(i±2) kept, q_(i±3) move by 1/52"
    return _finish(tk, n, i, "five-point", None, np.array(rows), weights, note)
