"""The shared parts of the B-spline corrections (paper §3.3, math.md §3–4): the :class:`Correction` result,
the knot-vector checks, and the local collocation that turns control-row weights into effects on knots.

Row ``r`` is the paper's ``d_{r-1}``; see :mod:`splineopt.splines.bspline_basis` for the conventions.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_float_array
from ..errors import KnotError, MethodError, ShapeError, SplineoptError
from ..splines.bspline_basis import _knot_values

__all__ = ["Correction", "CRITERIA", "INTERPOLATION_TOL", "ZERO_WEIGHT_RTOL", "UNIFORM_RTOL"]

#: Valid values of ``criterion`` (the objective of ``method="optimal"``; math.md §4).
CRITERIA = ("S", "minmax", "L2")

#: Relative tolerance on the knot intervals for Theorem 1 to count as exact: the intervals of
#: ``t_{i-4} .. t_{i+4}`` may differ from their mean by this fraction (a few hundred ulps of the interval).
UNIFORM_RTOL = 1e-12
#: Largest accepted ``|e_i - 1|`` after normalisation; anything larger is an internal error.
INTERPOLATION_TOL = 1e-13
#: Weights below this fraction of the largest weight are treated as exact zeros (the row is not moved).
ZERO_WEIGHT_RTOL = 1e-14


@dataclass(frozen=True)
class Correction:
    """A B-spline correction for knot ``knot`` per unit displacement: which control rows move, by how much,
    and what that does to the other knots.

    Attributes
    ----------
    knot : int
        The displaced knot ``i``.
    method : str
        ``"one-point"``, ``"three-point"``, ``"five-point"`` or ``"optimal"``.
    criterion : str or None
        ``"S"``, ``"minmax"`` or ``"L2"`` for ``method="optimal"``, else None.
    indices : ndarray of int, shape (p,)
        Control rows moved, ascending (rows of ``Trajectory.control_points``; row ``r`` is the paper's
        ``d_{r-1}``).
    weights : ndarray of float, shape (p,)
        Displacement of each row per unit ``m_i`` [dimensionless]: ``d[indices] += weights[:, None] * m_i``.
    effect_knots : ndarray of int, shape (q,)
        Knots whose position may change (every knot where a moved row's basis function is non-zero),
        ascending; includes ``knot``.
    effects : ndarray of float, shape (q,)
        Change of the curve at those knots per unit ``m_i`` [dimensionless]; exactly 1.0 at ``knot``.
    span : tuple of float
        Open time interval ``(tk[indices.min()], tk[indices.max() + 4])`` [s] outside which the curve is
        unchanged.
    note : str
        What is kept and what was used instead (end velocity changes, window shrunk, ...).
    n_knots : int
        Number of knots n+1 of the spline.

    All arrays are read-only.
    """

    knot: int
    method: str
    criterion: str | None
    indices: np.ndarray
    weights: np.ndarray
    effect_knots: np.ndarray
    effects: np.ndarray
    span: tuple[float, float]
    note: str
    n_knots: int

    @property
    def knot_effects(self) -> np.ndarray:
        """The change at every knot per unit m_i, shape (n+1,), exactly 1 at ``knot`` (read-only)."""
        out = np.zeros(self.n_knots)
        out[self.effect_knots] = self.effects
        out.setflags(write=False)
        return out


def _check_tk(tk: Any) -> np.ndarray:
    """Check the clamped knot vector with O(1) work on ndarray input (ends only; the rest is local)."""
    if not (isinstance(tk, np.ndarray) and tk.dtype == np.float64 and tk.ndim == 1):
        tk = as_float_array("tk", tk, ndim=1)
    if tk.shape[0] < 9:
        raise ShapeError(
            f"tk must be an extended knot vector of length n+7 with n >= 2 (at least 9 entries), "
            f"got shape {tk.shape}"
        )
    if not (tk[0] == tk[1] == tk[2] == tk[3] and tk[-1] == tk[-2] == tk[-3] == tk[-4]):
        raise KnotError("tk must repeat its first and last knot 4 times (use extended_knots(times))")
    return tk


def _check_local_knots(tk: np.ndarray, n: int, i: int, window: int) -> None:
    """Finite, strictly increasing distinct knots around ``i`` (every knot the correction can read)."""
    reach = max(window, 2) + 3
    lo, hi = max(0, i - reach), min(n, i + reach)
    local = tk[lo + 3 : hi + 4]
    if not np.all(np.isfinite(local)) or np.any(np.diff(local) <= 0):
        raise KnotError(
            f"tk: the knots t_{lo}..t_{hi} around knot {i} must be finite and strictly increasing"
        )


def _local_collocation(tk: np.ndarray, n: int, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knots where some of ``rows`` has a non-zero basis function, and ``A[knots, rows]`` (dense, small)."""
    col = {int(r): j for j, r in enumerate(rows)}
    knots = []
    lines = []
    for k in range(max(0, int(rows[0]) - 2), min(n, int(rows[-1])) + 1):
        r0, vals = _knot_values(tk, n, k)
        line = [0.0] * len(col)
        hit = False
        for m, v in enumerate(vals):
            j = col.get(r0 + m)
            if j is not None:
                line[j] = v
                hit = True
        if hit:
            knots.append(k)
            lines.append(line)
    return np.array(knots, dtype=int), np.array(lines)


def _freeze(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


def _finish(
    tk: np.ndarray,
    n: int,
    i: int,
    method: str,
    criterion: str | None,
    rows: np.ndarray,
    delta: np.ndarray,
    note: str,
    local: tuple[np.ndarray, np.ndarray] | None = None,
) -> Correction:
    """Drop zero weights, normalise so that ``e_i = 1`` exactly to rounding, and compute the effects.

    ``local`` is ``_local_collocation(tk, n, rows)`` if the caller has it already.
    """
    rows = np.asarray(rows, dtype=int)
    delta = np.asarray(delta, dtype=float)
    keep = np.abs(delta) > ZERO_WEIGHT_RTOL * np.max(np.abs(delta))
    if not np.all(keep):
        rows, delta, local = rows[keep], delta[keep], None
    knots, a = local if local is not None else _local_collocation(tk, n, rows)
    ii = int(np.searchsorted(knots, i))
    if ii >= knots.shape[0] or knots[ii] != i:
        raise SplineoptError(f"internal error: correction rows {rows.tolist()} do not reach knot {i}")
    delta = delta / (a[ii] @ delta)
    effects = a @ delta
    if not (np.all(np.isfinite(effects)) and abs(effects[ii] - 1.0) <= INTERPOLATION_TOL):
        raise SplineoptError(
            f"internal error: correction at knot {i} gives e_i = {effects[ii]!r} instead of 1 "
            f"(method {method!r})"
        )
    effects[ii] = 1.0
    span = (float(tk[rows[0]]), float(tk[rows[-1] + 4]))
    return Correction(
        knot=i,
        method=method,
        criterion=criterion,
        indices=_freeze(rows),
        weights=_freeze(delta),
        effect_knots=_freeze(knots),
        effects=_freeze(effects),
        span=span,
        note=note,
        n_knots=n + 1,
    )


def _value(tk: np.ndarray, k: int, r: int) -> float:
    """``N_r(t_k)`` (zero when row r is not among the non-zero rows at t_k)."""
    r0, vals = _knot_values(tk, tk.shape[0] - 7, k)
    return vals[r - r0] if 0 <= r - r0 < len(vals) else 0.0


def _require_min_row(rows: range | list[int], min_row: int, i: int, method: str, why: str) -> None:
    low = min(rows)
    if low < min_row:
        raise MethodError(
            f"method {method!r} for knot {i} would move control row {low} (d_{low - 1}), below "
            f"min_row={min_row}: that changes the curve before t_now.{why}"
        )
