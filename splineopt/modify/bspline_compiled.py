"""The B-spline correction tables and end-knot corrections of :func:`splineopt.modify.bspline.prepare` from one
compiled call each (:mod:`._correction_kernels`), where the numpy path of :mod:`.bspline_batch` and
:func:`.bspline_optimal.optimal_corrections` would make a few hundred small numpy calls.

The S-optimal corrections (``method="optimal"``, ``criterion="S"``) and the one-point ones go through the
kernel; the kernel settles what the numpy path settles, by the same vertices and the same exact dual
certificate, and reports the rest unsettled, which the numpy path (and its LP) then answers as before.  The
other methods and criteria keep the numpy path.  Off until :func:`use_compiled_corrections` loads the kernel
(:meth:`splineopt.trajectory.bspline.BSplineTrajectory.warm_up` does, as the planner's
:meth:`~splineopt.planner.Planner.prepare` and the certified check do before their clocks start), so that
``import splineopt`` and the spline engines never import numba.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._kernel_cache import load
from ..errors import MethodError
from . import bspline_optimal
from .bspline_batch import DUAL_TOL, GUESS_MIN_CANDIDATES, WeightTable, _rows_of, knot_hermite
from .bspline_common import INTERPOLATION_TOL, ZERO_WEIGHT_RTOL, Correction
from .bspline_fixed import end_rule, one_point_note

__all__ = ["use_compiled_corrections", "warm_up", "compiled", "knot_data", "tables", "corrections", "Pending"]

#: :mod:`._correction_kernels` once :func:`use_compiled_corrections` loaded it (None: the numpy path)
_kernels: Any = None
#: False after ``use_compiled_corrections(False)``: :func:`warm_up` then leaves the numpy path on
_wanted = True


def use_compiled_corrections(on: bool = True) -> bool:
    """Compute the S-optimal and one-point correction tables and the S-optimal end-knot corrections of
    :meth:`Trajectory.prepare_modifications` with the compiled kernel (loaded with numba and its disk cache);
    ``on=False`` returns to the numpy path (and :func:`warm_up` leaves it there until this is called with
    ``on=True``).  Returns whether it is on."""
    global _kernels, _wanted
    _wanted = bool(on)
    # (None where numba is not installed: the numpy path answers)
    _kernels = load("splineopt.modify._correction_kernels") if on else None
    return _kernels is not None


def warm_up() -> bool:
    """Load the kernel unless :func:`use_compiled_corrections` turned it off; returns whether it is on."""
    return _kernels is not None or (_wanted and use_compiled_corrections())


def compiled(method: str, criterion: str) -> bool:
    """Whether the kernel is loaded and computes the tables of this method and criterion."""
    return _kernels is not None and (method == "one-point" or (method == "optimal" and criterion == "S"))


def knot_data(tk: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`.bspline_batch.interior_knot_values` and :func:`.bspline_batch.knot_frame` of ``tk`` (the same
    numbers, bit for bit) from the kernel, or None when it is not loaded."""
    if _kernels is None:
        return None
    n = tk.shape[0] - 7
    V, frame = np.empty((n + 1, 3)), np.empty((7, n + 1))
    _kernels.knot_data_kernel(tk, V, frame)
    return V, frame


def _run(V: np.ndarray, frame: np.ndarray, n: int, knot: np.ndarray, lo: np.ndarray, hi: np.ndarray, k0: np.ndarray,
         K: np.ndarray, guess: np.ndarray, square: np.ndarray) -> tuple[np.ndarray, ...]:
    """One kernel call on the items; returns ``(W, E, DK, good, first, last)`` (see the kernel)."""
    B = knot.shape[0]
    P = int((hi - lo).max()) + 1
    Q = int(K.max())
    W, E, DK = np.empty((B, P)), np.empty((B, Q)), np.empty((B, P + 2, 2))
    good, first, last = np.empty(B, np.bool_), np.empty(B, np.int64), np.empty(B, np.int64)
    _kernels.s_items_kernel(V, frame, n, knot, lo, hi, k0, K, guess, square, DUAL_TOL, ZERO_WEIGHT_RTOL,
                            INTERPOLATION_TOL, W, E, DK, good, first, last)
    return W, E, DK, good, first, last


def tables(tk: np.ndarray, method: str, window: int, offsets: tuple[int, ...], k_first: int, V: np.ndarray,
           frame: np.ndarray) -> list[WeightTable]:
    """:func:`.bspline_batch.weight_tables` of the S-optimal or one-point corrections (:func:`compiled`), every
    offset's table from one kernel call into stacked arrays (each table holds read-only views of its row of
    them); ``V`` and ``frame`` are the interior knot values and the knot frame of ``tk``."""
    n = tk.shape[0] - 7
    N, O = n + 1, len(offsets)
    shapes = [_rows_of(method, window, off) for off in offsets]
    ps = [last - first + 1 for first, last in shapes]
    P = max(ps)
    ok, r_lo, k_lo = np.zeros((O, N), bool), np.zeros((O, N), np.int64), np.zeros((O, N), np.int64)
    W, eff, dknot = np.zeros((O, N, P)), np.zeros((O, N, P + 2)), np.zeros((O, N, P + 2, 2))
    cut_lo, cut_hi = np.zeros((O, N), np.int64), np.zeros((O, N), np.int64)
    _kernels.tables_kernel(V, frame, n, method == "optimal", window, np.array(offsets, np.int64), k_first, DUAL_TOL,
                           ZERO_WEIGHT_RTOL, INTERPOLATION_TOL, ok, r_lo, W, k_lo, eff, dknot, cut_lo, cut_hi)
    for arr in (ok, r_lo, W, k_lo, eff, dknot, cut_lo, cut_hi):
        arr.setflags(write=False)
    return [WeightTable(ok[o], r_lo[o], W[o, :, :p], k_lo[o], eff[o, :, : p + 2], dknot[o, :, : p + 2], cut_lo[o],
                        cut_hi[o], k_first) for o, p in enumerate(ps)]


def _end(tk: np.ndarray, n: int, i: int, min_row: int, frame: np.ndarray) -> tuple | None:
    """The end-knot rule's correction of knot ``i = 0`` or ``n`` (:func:`.bspline_fixed._end_correction`: the
    row d_-1 or d_(n+1) by 1, only the knot itself moves) as the fields of :func:`corrections`; None where
    the row lies below ``min_row`` (the per-knot path raises)."""
    row = 0 if i == 0 else n + 2
    if row < min_row:
        return None
    one = np.ones(1)
    knots = np.array([i])
    # rows i .. i+2 change by (1, 0, 0) at the start, (0, 0, 1) at the end
    dknot = knot_hermite(tk, knots, np.array([[1.0, 0.0, 0.0] if i == 0 else [0.0, 0.0, 1.0]]), frame)[0]
    for x in (one, knots, dknot):
        x.setflags(write=False)
    return row, one, max(row - 2, 0), dknot, (float(tk[row]), float(tk[row + 4])), knots, one


def corrections(tk: np.ndarray, n: int, items: list[tuple[int, int]], method: str, window: int, V: np.ndarray,
                frame: np.ndarray, solver: str = "osqp") -> list[Any]:
    """The corrections of the ``(knot, row limit)`` items by ``method`` (:func:`compiled`; S for "optimal").

    Per item: a tuple ``(r_lo, w, k_lo, dknot, span, effect_knots, effects)`` where the kernel (or the end-knot
    rule) settled it -- the weights of rows r_lo.., the change (value, velocity) of the Hermite knot data at
    knots ``k_lo = max(r_lo - 2, 0) .. min(r_hi, n)`` per unit displacement, the span and the effects on the
    touched knots (the fields of the correction, read-only; its note is the per-knot path's); a
    :class:`Correction` where the numpy path of :func:`.bspline_optimal.optimal_corrections` answered (a
    vertex the kernel did not certify, a zero weight, a window too wide to enumerate); the MethodError the
    per-knot path raises where no row is admissible; or None for an item left to the per-knot path (a
    one-point or end row below the row limit: it raises).  The end knots get the end-knot rule, the interior
    knots of "optimal" the S-optimal correction, those of "one-point" eq. 11."""
    out: list[Any] = [None] * len(items)
    shape: list[Any] = [None] * len(items)
    run: list[int] = []
    rest: list[int] = []
    optimal = method == "optimal"
    enumerable: dict[tuple[int, int], bool] = {}
    for j, (i, min_row) in enumerate(items):
        if i == 0 or i == n:
            out[j] = _end(tk, n, i, min_row, frame)
            continue
        if not optimal:  # one-point: row i + 1
            if i + 1 >= min_row:
                k0 = max(1, i - 1)
                shape[j] = (i + 1, i + 1, k0, min(n - 1, i + 1) - k0 + 1, False)
                run.append(j)
            continue
        # the admissible rows of bspline_optimal._window (which words the error where there is none)
        lo, hi = max(i + 1 - window, 2, min_row), min(i + 1 + window, n)
        if lo > hi or hi < i or lo > i + 2:
            try:
                bspline_optimal._window(tk, n, i, window, min_row)
            except MethodError as exc:
                out[j] = exc
            continue
        k0 = max(1, lo - 2)
        p, K = hi - lo + 1, min(n - 1, hi) - k0 + 1
        for key in ((p, p), (K - 1, p)):
            if key not in enumerable:
                enumerable[key] = bspline_optimal._enumerable(key[0], key[1], "S")
        square = K - 1 == p and enumerable[(p, p)]
        if p == 1 or square or (K - 1 > p - 1 and enumerable[(K - 1, p)]):
            shape[j] = (lo, hi, k0, K, square)
            run.append(j)
        else:
            rest.append(j)
    if run:
        knot = np.array([items[j][0] for j in run], np.int64)
        lo, hi, k0, K = (np.array([shape[j][m] for j in run], np.int64) for m in range(4))
        square = np.array([shape[j][4] for j in run], np.bool_)
        q = K - 1
        guess = np.zeros(len(run), np.bool_)
        for pp, qq in set(zip((hi - lo + 1).tolist(), q.tolist())):
            if qq >= pp >= 2 and math.comb(qq, pp - 1) >= GUESS_MIN_CANDIDATES:
                guess |= (hi - lo + 1 == pp) & (q == qq)
        W, E, DK, good, first, last = _run(V, frame, n, knot, lo, hi, k0, K, guess, square)
        for x in (W, E, DK):  # the corrections hold read-only views of them
            x.setflags(write=False)
        settled = (good & (first == 0) & (last == hi - lo)).tolist()
        for b, j in enumerate(run):
            if not settled[b]:
                if optimal:
                    rest.append(j)
                continue
            lb, hb, kb, Kb, _ = shape[j]
            knots = np.arange(kb, kb + Kb)
            knots.setflags(write=False)
            out[j] = (lb, W[b, : hb - lb + 1], max(lb - 2, 0), DK[b, : min(hb, n) - max(lb - 2, 0) + 1],
                      (float(tk[lb]), float(tk[hb + 4])), knots, E[b, :Kb])
    if rest:
        rest.sort()
        for j, cw in zip(rest, bspline_optimal.optimal_corrections(tk, n, [items[j] for j in rest], "S", window,
                                                                   solver, values=V)):
            out[j] = cw
    return out


class Pending:
    """A correction :func:`splineopt.modify.bspline.prepare` (or a first modification) settled with the kernel
    and keeps as its update ``up`` (a :class:`splineopt.modify.bspline._BsplineUpdate`): the
    :class:`Correction` (its note worded as the per-knot path words it) is built on first use."""

    __slots__ = ("k", "min_row", "method", "criterion", "window", "up")

    def __init__(self, k: int, min_row: int, method: str, criterion: str | None, window: int,
                 up: Any) -> None:
        self.k, self.min_row, self.method, self.criterion = k, min_row, method, criterion
        self.window, self.up = window, up

    def build(self, ctx: Any) -> Correction:
        k, up, tk = self.k, self.up, ctx.tk
        n = ctx.times.shape[0] - 1
        if k == 0 or k == n:
            note = end_rule(tk, n, k)[1]
        elif self.method == "one-point":
            note = one_point_note(k)
        else:
            rows, notes = bspline_optimal._window(tk, n, k, self.window, self.min_row)
            note = bspline_optimal._note(self.criterion, rows, notes)
        rows = np.arange(up.r_lo, up.r_lo + up.w.shape[0])
        rows.setflags(write=False)
        return Correction(knot=k, method=self.method, criterion=self.criterion, indices=rows, weights=up.w,
                          effect_knots=up.effect_knots, effects=up.effects, span=up.span, note=note, n_knots=n + 1)
