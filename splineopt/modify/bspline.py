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
from .bspline_common import Correction
from .bspline_weights import correction_weights

__all__ = ["correct", "correction_for"]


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


def correction_for(ctx: Lineage, k: int, method: str, criterion: str, window: int,
                   t_now: float | None) -> Correction:
    """The correction of knot k (cached in the lineage per knot, method and effective row limit); raises
    MethodError when a fixed-row method would move a row whose support starts before ``t_now``."""
    min_row = _effective_min_row(ctx, k, method, window, t_now)
    key = ("bspline", k, method, criterion if method == "optimal" else None,
           window if method == "optimal" else None, min_row)
    cache = ctx.cache
    cw = cache.get(key)
    if cw is None:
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
    min_row = _effective_min_row(ctx, k, method, window, t_now)
    optimal = method == "optimal"
    key = ("bspline-update", k, method, criterion if optimal else None, window if optimal else None, min_row)
    cache = ctx.cache
    up = cache.get(key)
    if up is None:
        cw = correction_for(ctx, k, method, criterion, window, t_now)
        r_lo, r_hi = int(cw.indices[0]), int(cw.indices[-1]) + 1
        w = np.zeros(r_hi - r_lo)
        w[cw.indices - r_lo] = cw.weights
        n = (ctx.times.shape[0] - 1)
        k_lo, k_hi = max(r_lo - 2, 0), min(r_hi - 1, n)  # row r enters the value and slope at knots r-2..r
        dd = np.zeros((k_hi - k_lo + 3, 1))
        dd[r_lo - k_lo : r_hi - k_lo, 0] = w
        dy, dv = bspline_knot_hermite(ctx.tk, dd, k_lo, k_hi)
        dknot = np.stack([dy[:, 0], dv[:, 0]], axis=1)
        w.setflags(write=False)
        dknot.setflags(write=False)
        up = _BsplineUpdate(r_lo, w, k_lo, dknot, cw.span, cw.effect_knots, cw.effects)
        cache.put(key, up)
    return up


def correct(p: Pieces, knots: list[int], disp: np.ndarray, method: str, criterion: str, window: int,
            t_now: float | None) -> tuple[Pieces, tuple[int, np.ndarray], tuple[float, float]]:
    """Move the sorted distinct ``knots`` by ``disp`` (len(knots), dof) [rad] with B-spline corrections.

    Returns the new pieces (Hermite knot data changed on the corrections' span), the control-point change
    ``(r_lo, delta)`` (rows r_lo.. move by delta, shape (rows, dof)) and the open interval that changed.
    Several knots are hit exactly together: the corrections are superposed with amplitudes x solving
    E x = m, E[s, r] = effect of correction r at requested knot s.
    """
    ctx = p.ctx
    ups = [_bspline_update(ctx, k, method, criterion, window, t_now) for k in knots]
    if len(ups) == 1:
        up = ups[0]
        a = disp[0]
        coef = p.coef.set_range(up.k_lo, p.coef.rows(up.k_lo, up.k_lo + up.dknot.shape[0])
                                + up.dknot[:, :, None] * a)
        return Pieces(p.ctx, coef, p.patches, p.m, p.scale), (up.r_lo, up.w[:, None] * a), up.span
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
    amp = np.linalg.solve(E, disp)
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


