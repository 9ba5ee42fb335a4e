"""Applying B-spline corrections (paper §3.3, math.md §3–4) to :class:`~splineopt.splines.lineage.Pieces`.

A correction moves a few control points; the pieces are stored as Hermite knot data, so it is applied as
the matching change of the knot data on its span (:func:`splineopt.splines.algebraic.bspline_knot_hermite`
of the weights), cached per knot with the weights themselves.  Honouring ``t_now`` means moving only
control rows whose basis function starts at or after it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import MethodError
from ..splines.algebraic import bspline_knot_hermite
from ..splines.lineage import Lineage, Pieces
from . import bspline_compiled
from .bspline_batch import WeightTable, interior_knot_values, knot_frame, knot_hermite, weight_tables
from .bspline_common import Correction
from .bspline_compiled import Pending as _Pending
from .bspline_fixed import one_point_note
from .bspline_optimal import optimal_corrections
from .bspline_weights import correction_weights

__all__ = ["correct", "correction_for", "prepare", "unit_changes"]


def _min_row(ctx: Lineage, t_now: float | None) -> int:
    """The first control row whose basis function starts at or after t_now (keeps [t_0, t_now] intact)."""
    if t_now is None or t_now <= ctx.times[0]:
        return 0
    return int(np.searchsorted(ctx.tk, t_now, side="left"))


def _effective_min_row(ctx: Lineage, k: int, method: str, window: int, t_now: float | None) -> int:
    """The t_now row limit as it matters for knot k: 0 when the correction's rows all lie at or above it (then
    the weights are those without t_now, and one cache entry serves every such t_now)."""
    min_row = _min_row(ctx, t_now)
    if k == 0 or k == (ctx.times.shape[0] - 1):
        lowest = 0 if k == 0 else k + 2
    else:
        lowest = {"one-point": k + 1, "three-point": k, "five-point": k - 1}.get(method, k + 1 - window)
    return 0 if min_row <= lowest else min_row


def _offset(n: int, k: int, method: str, window: int, min_row: int) -> int | None:
    """How many rows the window of knot k is shrunk on the left by ``min_row`` (0: not at all), or None when
    no table can hold that correction (a fixed-row method cut by t_now, an end knot, no admissible row)."""
    if min_row == 0:
        return 0
    if method != "optimal" or k == 0 or k == n:
        return None
    off = min_row - (k + 1 - window)
    return off if 0 < off <= window + 1 else None


def _table_key(method: str, criterion: str, window: int, offset: int) -> tuple:
    optimal = method == "optimal"
    return ("bspline", method, criterion if optimal else None, window if optimal else None, offset)


class PreparedWeights:
    """A :class:`~.bspline_batch.WeightTable` in a lineage, with the per-knot objects built from it on
    first use (one list entry per knot: O(n) memory, no eviction)."""

    __slots__ = ("table", "method", "criterion", "window", "offset", "updates", "corrections", "has")

    def __init__(self, table: WeightTable, method: str, criterion: str, window: int, offset: int) -> None:
        self.table = table
        self.method = method
        self.criterion = criterion
        self.window = window
        self.offset = offset
        n1 = table.ok.shape[0]
        self.updates: list = [None] * n1
        self.corrections: list = [None] * n1
        #: the knots whose correction is here: the table's, and the few set by :func:`prepare` (their
        #: ``updates`` entry set, their ``corrections`` entry a Correction or one pending, built on first use)
        self.has = np.array(table.ok)


def _note(method: str, criterion: str, k: int, window: int, offset: int) -> str:
    """The note :mod:`.bspline_fixed` / :mod:`.bspline_optimal` give a correction at a generic knot."""
    if method == "one-point":
        return one_point_note(k)
    if method == "three-point":
        return ("eq. 16 (corrected, math.md §3): moves d_(i-1), d_i, d_(i+1) (rows i..i+2); q_(i±1) and q_(i±2) "
                "move as well")
    if method == "five-point":
        return "Theorem 1 (uniform knots): moves d_(i-2)..d_(i+2); q_(i±1), q_(i±2) kept, q_(i±3) move by 1/52"
    lo, hi = k + 1 - window + offset, k + 1 + window
    note = f"optimal ({criterion}) over rows {lo}..{hi} (d_{lo - 1}..d_{hi - 1})"
    if offset:
        why = ["d_-1 and d_0 are kept: start position and velocity"] if lo - offset < 2 else []
        why.append(f"rows below min_row={lo} are kept: curve before t_now")
        note += f"; window shrunk on the left to row {lo} ({', '.join(why)})"
    return note


def _prepared(ctx: Lineage, k: int, method: str, criterion: str, window: int,
              min_row: int) -> PreparedWeights | None:
    """The table that holds knot k's correction for this row limit, or None."""
    tables = ctx.tables
    if not tables:
        return None
    off = _offset(ctx.times.shape[0] - 1, k, method, window, min_row)
    if off is None:
        return None
    prep = tables.get(_table_key(method, criterion, window, off))
    return prep if prep is not None and prep.has[k] else None


def _table_parts(ctx: Lineage, tab: WeightTable, k: int) -> tuple[int, np.ndarray, int, np.ndarray,
                                                                    tuple[float, float], np.ndarray, np.ndarray]:
    """Knot k's correction as its table holds it, in the order of :class:`_BsplineUpdate`: ``(r0, weights, k0,
    knot-data change, span, effect knots, effects)`` (rows r0.., knots k0..; the effect knots read-only)."""
    r0, r1, k0, k1 = tab.rows(k)
    a = int(tab.cut_lo[k])
    knots = np.arange(k0, k1)
    knots.setflags(write=False)
    return (r0, tab.w[k, a : a + r1 - r0], k0, tab.dknot[k, a : a + k1 - k0],
            (float(ctx.tk[r0]), float(ctx.tk[r1 + 3])), knots, tab.effects[k, a : a + k1 - k0])


def _correction_from(ctx: Lineage, prep: PreparedWeights, k: int) -> Correction:
    cw = prep.corrections[k]
    if type(cw) is _Pending:
        cw = prep.corrections[k] = cw.build(ctx)
    elif cw is None:
        r0, w, _, _, span, knots, effects = _table_parts(ctx, prep.table, k)
        rows = np.arange(r0, r0 + w.shape[0])
        rows.setflags(write=False)
        cw = Correction(knot=k, method=prep.method, criterion=prep.criterion if prep.method == "optimal" else None,
                        indices=rows, weights=w, effect_knots=knots, effects=effects, span=span,
                        note=_note(prep.method, prep.criterion, k, prep.window, prep.offset),
                        n_knots=ctx.times.shape[0])
        prep.corrections[k] = cw
    return cw


def correction_for(ctx: Lineage, k: int, method: str, criterion: str, window: int,
                   t_now: float | None) -> Correction:
    """The correction of knot k (from the lineage's prepared tables, else cached in the lineage per knot,
    method and effective row limit); raises MethodError when a fixed-row method would move a row whose
    support starts before ``t_now``."""
    return _correction_at(ctx, k, method, criterion, window, _effective_min_row(ctx, k, method, window, t_now),
                          t_now)


def _correction_at(ctx: Lineage, k: int, method: str, criterion: str, window: int, min_row: int,
                   t_now: float | None) -> Correction:
    prep = _prepared(ctx, k, method, criterion, window, min_row)
    if prep is not None:
        return _correction_from(ctx, prep, k)
    key = _correction_key(k, method, criterion, window, min_row)
    cw = _cached(ctx, key, k, method, criterion, window, min_row, t_now)
    if type(cw) is _Pending:
        cw = cw.build(ctx)
        ctx.cache.put(key, cw)
    return cw


def _cached(ctx: Lineage, key: tuple, k: int, method: str, criterion: str, window: int, min_row: int,
            t_now: float | None) -> Correction | _Pending:
    """Knot k's correction under the row limit ``min_row`` from the lineage cache (``key``), else computed
    and cached: by the compiled kernel where it settles it (pending, its update cached too), else by the
    per-knot path; raises MethodError when a fixed-row method would move a row below ``min_row`` (the
    kernel answers only windows at or above it)."""
    cache = ctx.cache
    cw = cache.get(key)
    if cw is not None:
        return cw
    cw = _compiled_one(ctx, k, method, criterion, window, min_row)
    if type(cw) is _Pending:
        cache.put(_update_key(k, method, criterion, window, min_row), cw.up)
    else:
        if cw is None:
            ctx.computed += 1
            cw = correction_weights(ctx.tk, k, method=method, criterion=criterion, window=window,
                                    min_row=min_row)
        if cw.indices.size and int(cw.indices.min()) < min_row:
            raise MethodError(
                f"method {method!r} for knot {k} would move control row {int(cw.indices.min())}, whose support "
                f"starts before t_now = {t_now!r} s; use method='optimal', which shifts its window")
    cache.put(key, cw)
    return cw


@dataclass(frozen=True)
class _BsplineUpdate:
    """A cached correction ready to apply: dense weights over a contiguous row range and the matching change
    of the pieces' knot data (value and velocity at knots k_lo..), both per unit displacement."""

    r_lo: int
    w: np.ndarray  # (r_hi - r_lo,) control-row weights
    k_lo: int
    dknot: np.ndarray  # (K, 2) change of (y_k, v_k) at knots k_lo .. k_lo + K - 1
    span: tuple[float, float]
    effect_knots: np.ndarray
    effects: np.ndarray


def _bspline_update(ctx: Lineage, k: int, method: str, criterion: str, window: int,
                    t_now: float | None) -> _BsplineUpdate:
    return _update_at(ctx, k, method, criterion, window, _effective_min_row(ctx, k, method, window, t_now), t_now)


def _update_at(ctx: Lineage, k: int, method: str, criterion: str, window: int, min_row: int,
               t_now: float | None) -> _BsplineUpdate:
    prep = _prepared(ctx, k, method, criterion, window, min_row)
    if prep is not None:
        up = prep.updates[k]
        if up is None:  # from the table (the update needs no Correction object)
            up = prep.updates[k] = _BsplineUpdate(*_table_parts(ctx, prep.table, k))
        return up
    key = _update_key(k, method, criterion, window, min_row)
    cache = ctx.cache
    up = cache.get(key)
    if up is None:
        cw = _cached(ctx, _correction_key(k, method, criterion, window, min_row), k, method, criterion, window,
                     min_row, t_now)
        if type(cw) is _Pending:  # the kernel's update (cached again, should the cache have dropped it)
            cache.put(key, cw.up)
            return cw.up
        r_lo, w, k_lo, dd = _rows_of(ctx, cw)
        dy, dv = bspline_knot_hermite(ctx.tk, dd[:, None], k_lo, k_lo + dd.shape[0] - 3)
        up = _update(cw, r_lo, w, k_lo, np.stack([dy[:, 0], dv[:, 0]], axis=1))
        cache.put(key, up)
    return up


def _correction_key(k: int, method: str, criterion: str, window: int, min_row: int) -> tuple:
    """The lineage cache's key of knot k's Correction (criterion and window matter to "optimal" only)."""
    optimal = method == "optimal"
    return ("bspline", k, method, criterion if optimal else None, window if optimal else None, min_row)


def _update_key(k: int, method: str, criterion: str, window: int, min_row: int) -> tuple:
    """The lineage cache's key of knot k's :class:`_BsplineUpdate`."""
    return ("bspline-update", *_correction_key(k, method, criterion, window, min_row)[1:])


def _rows_of(ctx: Lineage, cw: Correction) -> tuple[int, np.ndarray, int, np.ndarray]:
    """A correction as dense rows: ``(r_lo, w, k_lo, dd)``, the weights of rows r_lo.. and the control-row
    change ``dd`` of rows k_lo .. k_hi + 2 (row r enters the value and slope at knots r-2..r)."""
    r_lo, r_hi = int(cw.indices[0]), int(cw.indices[-1]) + 1
    w = np.zeros(r_hi - r_lo)
    w[cw.indices - r_lo] = cw.weights
    k_lo, k_hi = max(r_lo - 2, 0), min(r_hi - 1, ctx.times.shape[0] - 1)
    dd = np.zeros(k_hi - k_lo + 3)
    dd[r_lo - k_lo : r_hi - k_lo] = w
    return r_lo, w, k_lo, dd


def _update(cw: Correction, r_lo: int, w: np.ndarray, k_lo: int, dknot: np.ndarray) -> _BsplineUpdate:
    w.setflags(write=False)
    dknot.setflags(write=False)
    return _BsplineUpdate(r_lo, w, k_lo, dknot, cw.span, cw.effect_knots, cw.effects)


def _updates_together(ctx: Lineage, todo: list[tuple[int, int]], method: str, criterion: str,
                      window: int, frame: np.ndarray) -> None:
    """The updates (:func:`_update_at`) of the ``(knot, row limit)`` pairs whose correction is cached and
    update is not, into the cache; their knot data from one batched call (:func:`.bspline_batch.knot_hermite`,
    the formulas of :func:`~splineopt.splines.algebraic.bspline_knot_hermite`), each correction's rows padded
    with zero rows to a common length (a knot whose three rows are zero gets exactly zero change)."""
    cache = ctx.cache
    n = ctx.times.shape[0] - 1
    entries = []
    for k, min_row in todo:
        key = _update_key(k, method, criterion, window, min_row)
        if cache.get(key) is not None or _prepared(ctx, k, method, criterion, window, min_row) is not None:
            continue
        cw = cache.get(_correction_key(k, method, criterion, window, min_row))
        if type(cw) is _Pending:
            cache.put(key, cw.up)
        elif cw is not None:
            entries.append((key, cw, *_rows_of(ctx, cw)))
    if not entries:
        return
    L = max(e[5].shape[0] for e in entries)  # rows s0 .. s0 + L - 1 give knots s0 .. s0 + L - 3 (L - 3 <= n)
    starts = np.zeros(len(entries), dtype=int)
    dd = np.zeros((len(entries), L))
    for b, (_, _, _, _, k_lo, d) in enumerate(entries):
        s0 = min(k_lo, n - (L - 3))  # first knot of the padded range (stays within 0..n)
        starts[b] = s0
        dd[b, k_lo - s0 : k_lo - s0 + d.shape[0]] = d
    dknot = knot_hermite(ctx.tk, starts, dd, frame)
    for b, (key, cw, r_lo, w, k_lo, d) in enumerate(entries):
        j = k_lo - starts[b]
        cache.put(key, _update(cw, r_lo, w, k_lo, dknot[b, j : j + d.shape[0] - 2].copy()))


def prepare(ctx: Lineage, method: str, criterion: str, window: int, k_first: int = 0) -> None:
    """Compute the corrections of knots ``k_first .. n`` for every row limit a later ``t_now`` may impose:
    the tables of :func:`.bspline_batch.weight_tables` (every generic knot, vectorised) and the few the tables
    leave out (the ends, the knots near them, uncertified vertices), into the cache; the optimal corrections
    of those few are solved together (:func:`.bspline_optimal.optimal_corrections`).  Where the compiled
    kernel is loaded (:func:`.bspline_compiled.compiled`: S-optimal and one-point) the tables and those few
    come from it, the few into the tables' slots (their updates, and their corrections built on first use),
    and only what it does not settle takes the numpy steps.  Knots whose method
    raises :class:`MethodError` (five-point off uniform knots, say) are skipped: modifying them raises as
    before.  O(n) time; tables already in the lineage are kept."""
    n = ctx.times.shape[0] - 1
    offsets = range(window + 2) if method == "optimal" else range(1)
    todo: list[tuple[int, int]] = []  # (knot, row limit) of the per-knot corrections
    shrunk: list[tuple[PreparedWeights, int]] = []  # shrunk windows that are those without t_now
    missing = [off for off in offsets
               if (got := ctx.tables.get(_table_key(method, criterion, window, off))) is None
               or got.table.k_first > k_first]
    if missing:  # the tables still to build, together (one batch of vertices for the S-optimal ones)
        values, frame = _knot_data(ctx)  # shared with the per-knot batches below
        if bspline_compiled.compiled(method, criterion):
            built = bspline_compiled.tables(ctx.tk, method, window, tuple(missing), k_first, values, frame)
        else:
            built = weight_tables(ctx.tk, method, criterion, window, tuple(missing), k_first=k_first,
                                  values=values, frame=frame)
        for off, table in zip(missing, built):
            ctx.tables[_table_key(method, criterion, window, off)] = PreparedWeights(table, method, criterion,
                                                                                     window, off)
    slots: list[tuple[PreparedWeights, int, tuple[int, int]]] = []  # (table, knot, pair) a pair can fill
    for off in offsets:
        prep = ctx.tables[_table_key(method, criterion, window, off)]
        for k in (np.flatnonzero(~prep.has[k_first:]) + k_first).tolist():
            if off == 0:
                min_row = 0
            else:
                min_row = k + 1 - window + off
                if k == 0 or k == n or min_row <= 0 or _offset(n, k, method, window, min_row) != off:
                    continue
            if off and min_row <= max(k + 1 - window, 2):
                # rows below row 2 are inadmissible anyway: the correction (and its note) without t_now
                shrunk.append((prep, k))
                item = (k, 0)
            else:
                item = (k, min_row)
            todo.append(item)
            slots.append((prep, k, item))
    if not todo:  # (every shrunk window is in todo too)
        return
    todo = list(dict.fromkeys(todo))
    values, frame = _knot_data(ctx)
    if bspline_compiled.compiled(method, criterion):
        todo = _fill_slots(ctx, todo, slots, method, criterion, window, values, frame)
        shrunk = [(prep, k) for prep, k in shrunk if not prep.has[k]]
    elif method == "optimal":
        _solve_together(ctx, todo, criterion, window, values)
    for k, min_row in todo:  # the rest one by one (end knots, fixed methods: closed forms)
        try:
            _correction_at(ctx, k, method, criterion, window, min_row, None)
        except MethodError:
            pass
    _updates_together(ctx, todo, method, criterion, window, frame)
    for prep, k in shrunk:
        try:
            prep.updates[k] = _update_at(ctx, k, method, criterion, window, 0, None)
            prep.corrections[k] = _correction_at(ctx, k, method, criterion, window, 0, None)
        except MethodError:
            continue
        prep.has[k] = True


def _knot_data(ctx: Lineage) -> tuple[np.ndarray, np.ndarray]:
    """The lineage's interior knot values and knot frame (:func:`.bspline_batch.interior_knot_values`,
    :func:`.bspline_batch.knot_frame`), computed once and kept with its tables (they depend on the knots)."""
    data = ctx.tables.get("bspline-knot-data")
    if data is None:
        data = bspline_compiled.knot_data(ctx.tk) or (interior_knot_values(ctx.tk), knot_frame(ctx.tk))
        ctx.tables["bspline-knot-data"] = data
    return data


def _solve_together(ctx: Lineage, todo: list[tuple[int, int]], criterion: str, window: int,
                    values: np.ndarray) -> None:
    """The optimal corrections of the interior ``(knot, row limit)`` pairs not yet cached, solved together,
    into the cache (the keys :func:`_correction_at` reads); a pair whose correction raises is left to the
    per-knot path (which raises it again)."""
    cache = ctx.cache
    n = ctx.times.shape[0] - 1
    items = [(k, r) for k, r in todo if 0 < k < n
             and cache.get(_correction_key(k, "optimal", criterion, window, r)) is None]
    if len(items) < 2 or not _local_knots_ok(ctx, items, window):
        return  # (knots not strictly increasing: the per-knot path reports them)
    for (k, r), cw in zip(items, optimal_corrections(ctx.tk, n, items, criterion, window, values=values)):
        if isinstance(cw, Correction):
            ctx.computed += 1
            cache.put(_correction_key(k, "optimal", criterion, window, r), cw)


def _compiled_one(ctx: Lineage, k: int, method: str, criterion: str, window: int,
                  min_row: int) -> _Pending | Correction | None:
    """Knot k's correction under the row limit ``min_row`` from the compiled kernel
    (:func:`.bspline_compiled.corrections`), when it is loaded and takes the method: pending (its update
    ready, its Correction built on first use) where the kernel settled it, a Correction where the numpy path
    answered, None where neither did (the per-knot path answers, or raises)."""
    if not bspline_compiled.compiled(method, criterion) or not _local_knots_ok(ctx, [(k, min_row)], window):
        return None
    values, frame = _knot_data(ctx)
    got = bspline_compiled.corrections(ctx.tk, ctx.times.shape[0] - 1, [(k, min_row)], method, window, values,
                                       frame)[0]
    if type(got) is tuple:
        ctx.computed += 1
        return _Pending(k, min_row, method, criterion if method == "optimal" else None, window,
                        _BsplineUpdate(*got))
    if isinstance(got, Correction):
        ctx.computed += 1
        return got
    return None


def _local_knots_ok(ctx: Lineage, items: list[tuple[int, int]], window: int) -> bool:
    """The knots every item's correction may read are finite and strictly increasing (at once where all the
    lineage's knots are: checked once and kept with its tables)."""
    every = ctx.tables.get("bspline-knots-ok")
    if every is None:
        t = ctx.times
        every = ctx.tables["bspline-knots-ok"] = bool(np.all(np.isfinite(t)) and np.all(np.diff(t) > 0))
    if every:
        return True
    n = ctx.times.shape[0] - 1
    lo, hi = max(min(k for k, _ in items) - window - 3, 0), min(max(k for k, _ in items) + window + 3, n)
    local = ctx.tk[lo + 3 : hi + 4]
    return bool(np.all(np.isfinite(local)) and np.all(np.diff(local) > 0))


def _fill_slots(ctx: Lineage, todo: list[tuple[int, int]], slots: list[tuple[PreparedWeights, int, tuple[int, int]]],
                method: str, criterion: str, window: int, values: np.ndarray,
                frame: np.ndarray) -> list[tuple[int, int]]:
    """The ``(knot, row limit)`` pairs of ``todo`` by the compiled kernel
    (:func:`.bspline_compiled.corrections`): each settled one fills its table slots ``(prepared table,
    knot)`` with its update and a pending correction (built on first use), the numpy path's answers go
    into the cache; returns the pairs left to the per-knot steps (those not settled)."""
    if not _local_knots_ok(ctx, todo, window):
        return todo  # the per-knot path reports the knots
    n = ctx.times.shape[0] - 1
    crit = criterion if method == "optimal" else None
    done: dict[tuple[int, int], tuple[_BsplineUpdate, _Pending]] = {}
    left = []
    cache = ctx.cache
    for item, got in zip(todo, bspline_compiled.corrections(ctx.tk, n, todo, method, window, values, frame)):
        if type(got) is tuple:
            ctx.computed += 1
            up = _BsplineUpdate(*got)
            done[item] = (up, _Pending(item[0], item[1], method, crit, window, up))
            continue
        if isinstance(got, Correction):
            ctx.computed += 1
            cache.put(_correction_key(item[0], method, criterion, window, item[1]), got)
        left.append(item)
    for prep, k, item in slots:
        got = done.get(item)
        if got is not None:
            prep.updates[k], prep.corrections[k] = got
            prep.has[k] = True
    return left


def correct(p: Pieces, knots: list[int], disp: np.ndarray, method: str, criterion: str, window: int,
            t_now: float | None) -> tuple[Pieces, tuple[int, np.ndarray], tuple[float, float]]:
    """Move the sorted distinct ``knots`` by ``disp`` (len(knots), dof) [rad] with B-spline corrections.

    Returns the new pieces (Hermite knot data changed on the corrections' span), the control-point change
    ``(r_lo, delta)`` (rows r_lo.. move by delta, shape (rows, dof)) and the open interval that changed.
    Several knots are hit exactly together: the corrections are superposed with amplitudes x solving
    E x = m, E[s, r] = effect of correction r at requested knot s.
    """
    ctx = p.ctx
    if len(knots) == 1:
        up = _bspline_update(ctx, knots[0], method, criterion, window, t_now)
        a = disp[0]
        coef = p.coef.set_range(up.k_lo, p.coef.rows(up.k_lo, up.k_lo + up.dknot.shape[0])
                                + up.dknot[:, :, None] * a)
        return Pieces(p.ctx, coef, p.patches, p.m, p.scale), (up.r_lo, up.w[:, None] * a), up.span
    if len(knots) >= _SUPERPOSE_MIN:
        return _correct_superposed(p, knots, disp, method, criterion, window, t_now)
    ups = [_bspline_update(ctx, k, method, criterion, window, t_now) for k in knots]
    amp = np.linalg.solve(_effects(knots, ups), disp)
    r_lo = min(up.r_lo for up in ups)
    r_hi = max(up.r_lo + up.w.size for up in ups)
    k_lo = min(up.k_lo for up in ups)
    k_hi = max(up.k_lo + up.dknot.shape[0] for up in ups)
    dctrl = np.zeros((r_hi - r_lo, p.coef.row_shape[-1]))
    dknot = np.zeros((k_hi - k_lo, 2, p.coef.row_shape[-1]))
    for up, x in zip(ups, amp):
        dctrl[up.r_lo - r_lo : up.r_lo - r_lo + up.w.size] += up.w[:, None] * x
        dknot[up.k_lo - k_lo : up.k_lo - k_lo + up.dknot.shape[0]] += up.dknot[:, :, None] * x
    coef = p.coef.set_range(k_lo, p.coef.rows(k_lo, k_hi) + dknot)
    span = (min(up.span[0] for up in ups), max(up.span[1] for up in ups))
    return Pieces(p.ctx, coef, p.patches, p.m, p.scale), (r_lo, dctrl), span




def _effects(knots: list[int], ups: list[_BsplineUpdate]) -> np.ndarray:
    """E (K, K): the effect of knot r's correction at requested knot s (identity on the diagonal); raises
    MethodError where the corrections cancel each other."""
    pos = {k: s for s, k in enumerate(knots)}
    E = np.eye(len(knots))
    for r, up in enumerate(ups):
        for kk, e in zip(up.effect_knots, up.effects):
            s = pos.get(int(kk))
            if s is not None:
                E[s, r] = e
    if np.linalg.cond(E) > 1e8:
        raise MethodError(f"the corrections for knots {knots} cancel each other (joint system singular); "
                          "modify fewer or farther-apart knots, or use a larger window")
    return E


#: knot sets at least this large are superposed through a kept dense map (every set of several knots: a
#: planner moves one set many times, and the map spares each move the joint system's set-up and condition check)
_SUPERPOSE_MIN = 2


@dataclass(frozen=True)
class _Superposed:
    """The corrections of one knot set as dense maps: amplitudes ``E⁻¹ m``, then control rows ``W x`` and knot
    data ``D x`` (per unit amplitude of each knot's correction)."""

    E_inv: np.ndarray  # (K, K) inverse of the effect matrix E (checked well conditioned: cond <= 1e8)
    W: np.ndarray  # (rows, K) control-row weights, rows r_lo ..
    D: np.ndarray  # (knots, 2, K) change of (y_k, v_k), knots k_lo ..
    C: np.ndarray  # (knots, 2, K) the same per unit displacement of each requested knot: D E⁻¹
    r_lo: int
    k_lo: int
    span: tuple[float, float]


def _correct_superposed(p: Pieces, knots: list[int], disp: np.ndarray, method: str, criterion: str, window: int,
                        t_now: float | None) -> tuple[Pieces, tuple[int, np.ndarray], tuple[float, float]]:
    """:func:`correct` for several knots: their dense maps (:func:`_superposed`), then three small products
    (the amplitudes by the kept inverse of E: no solve per call)."""
    sup = _superposed(p.ctx, knots, method, criterion, window, t_now)
    amp = sup.E_inv @ disp
    dctrl = sup.W @ amp
    dknot = (sup.D.reshape(-1, len(knots)) @ amp).reshape(sup.D.shape[0], 2, -1)
    coef = p.coef.set_range(sup.k_lo, p.coef.rows(sup.k_lo, sup.k_lo + sup.D.shape[0]) + dknot)
    return Pieces(p.ctx, coef, p.patches, p.m, p.scale), (sup.r_lo, dctrl), sup.span


def _superposed(ctx: Lineage, knots: list[int], method: str, criterion: str, window: int,
                t_now: float | None) -> _Superposed:
    """The dense maps of the knot set ``knots`` (sorted, distinct), built once and kept in the lineage's
    :attr:`~splineopt.splines.lineage.Lineage.bands` (a planner moves one knot set many times: its unit
    responses and every candidate).  A fixed method's corrections are first prepared in one vectorised pass
    (:func:`prepare`) from the set's first knot on."""
    key = ("bspline-superposed", tuple(knots), method, criterion, window, t_now)
    sup = ctx.bands.get(key)
    if sup is None:
        if method != "optimal":
            # the fixed corrections of every knot from the band's first on, vectorised (about 1 ms for 250
            # knots, where one by one 80 knots took 10 ms); kept in the lineage's tables, as prepare() does
            prepare(ctx, method, criterion, window, k_first=knots[0])
        ups = [_bspline_update(ctx, k, method, criterion, window, t_now) for k in knots]
        K = len(knots)
        E = _effects(knots, ups)
        r_lo = min(up.r_lo for up in ups)
        r_hi = max(up.r_lo + up.w.size for up in ups)
        k_lo = min(up.k_lo for up in ups)
        k_hi = max(up.k_lo + up.dknot.shape[0] for up in ups)
        W = np.zeros((r_hi - r_lo, K))
        D = np.zeros((k_hi - k_lo, 2, K))
        for r, up in enumerate(ups):
            W[up.r_lo - r_lo : up.r_lo - r_lo + up.w.size, r] = up.w
            D[up.k_lo - k_lo : up.k_lo - k_lo + up.dknot.shape[0], :, r] = up.dknot
        E_inv = np.linalg.solve(E, np.eye(K))
        C = (D.reshape(-1, K) @ E_inv).reshape(D.shape)  # the amplitudes of a unit request r: column r of E⁻¹
        for a in (E_inv, W, D, C):
            a.setflags(write=False)
        span = (min(up.span[0] for up in ups), max(up.span[1] for up in ups))
        sup = ctx.bands.put(key, _Superposed(E_inv, W, D, C, r_lo, k_lo, span))
    return sup


def unit_changes(ctx: Lineage, knots: list[int], method: str, criterion: str, window: int,
                 t_now: float | None) -> tuple[int, np.ndarray, tuple[float, float]]:
    """What :func:`correct` adds to the Hermite knot data when requested knot r of the sorted distinct
    ``knots`` moves by one radian in every joint and the others stay: ``(k_lo, C, span)`` with ``C`` (rows,
    2, len(knots)) the change of (y_k, v_k) at knots k_lo.. for each r (the same in every joint), and the
    open interval that changes.  A change by ``disp`` (len(knots), dof) adds ``C @ disp`` there."""
    if len(knots) == 1:
        up = _bspline_update(ctx, knots[0], method, criterion, window, t_now)
        return up.k_lo, up.dknot[:, :, None], up.span
    sup = _superposed(ctx, knots, method, criterion, window, t_now)
    return sup.k_lo, sup.C, sup.span
