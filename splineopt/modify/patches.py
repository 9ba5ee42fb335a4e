"""Local patches (paper 3.1 and 3.2, math.md §2) as kernels on :class:`~splineopt.splines.lineage.Pieces`.

A patch for knot i replaces the pieces on [t_(i-1), t_(i+1)] (a cluster of nearby knots: one run of
segments) by new pieces that match the unchanged neighbours' data at both ends (derivatives 0..w-1) and
pass through the new positions: quintic segments (paper 3.1, C²), or jerk-optimal trigonometric segments
of order 3 / 4 (paper 3.2 on cubic pieces; the trig engines' "local" method).  On pieces with a patch layer
(the cubic engine) the new pieces go into the layer; otherwise they overwrite the base segments.

The maps from the neighbours' data to the new coefficients depend on the knot times only and are cached
in the lineage; every change is linear in the displacement and costs O(1).
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import IllConditionedWarning, KnotError, MethodError
from ..splines.algebraic import hermite_weights
from ..splines.lineage import Pieces
from ..splines.pieces import PolyPatch, TrigPatch
from ..splines.trig import check_conditioning, spline_coeffs
from ..splines.trig import evaluate as trig_evaluate
from ..splines.trig_jerk import gain_matrix
from .patch_batch import end_matrices, patch_table, run_table, segment_qt
from .quintic import quintic_patch

__all__ = ["patch", "clusters", "prepare", "RUN_SEGMENTS"]

#: The patches over several segments :func:`prepare` computes too: N = 3 (two adjacent knots moved together)
#: and N = 4 (three adjacent knots, or two with one between) -- what the planner's two- and three-knot
#: attempts on nearby knots use.  Longer runs are computed on first use.
RUN_SEGMENTS = (3, 4)


def clusters(knots: list[int], n: int) -> list[tuple[int, int]]:
    """Group sorted knots whose patches would touch (gap <= 2) into runs; return (a, b) knot ranges of the
    patches: segments a..b-1 are replaced, knots a and b keep their data."""
    if len(knots) == 1:
        k = knots[0]
        return [(k - 1 if k > 0 else 0, k + 1 if k < n else n)]
    runs: list[list[int]] = [[knots[0]]]
    for k in knots[1:]:
        if k - runs[-1][-1] <= 2:
            runs[-1].append(k)
        else:
            runs.append([k])
    return [(max(r[0] - 1, 0), min(r[-1] + 1, n)) for r in runs]


def _piece_data(p: Pieces, seg: int, at_right: bool, w: int) -> np.ndarray:
    """Derivatives 0..w-1 (w, dof) [SI] of segment ``seg``'s own piece at its left or right end."""
    if p.patches is not None and p.patches.count:
        patch = p.patches.get(seg)
        if patch is not None:
            t = float(p.ctx.times[seg + 1] if at_right else p.ctx.times[seg])
            return np.stack([patch.eval_one(float(p.ctx.times[seg]), p.ctx.t_mid[seg], t, nu)
                             for nu in range(w)])
    M = p.ctx.cache.get(("end", seg, at_right, w))
    if M is None:
        M = _end_matrix(p, seg, at_right, w)
    if p.m:
        return M @ p.coef.row(seg)
    return M @ p.coef.rows(seg, seg + 2).reshape(4, -1)


def _end_matrix(p: Pieces, seg: int, at_right: bool, w: int) -> np.ndarray:
    """Matrix (w, p) mapping a base row of segment ``seg`` to its derivatives at one end, cached per segment
    (the context is shared by one engine's lineage, so the base kind and time scale are fixed)."""
    h = float(p.ctx.times[seg + 1] - p.ctx.times[seg])
    key = ("end", seg, at_right, w)
    cache = p.ctx.cache
    M = cache.get(key)
    if M is None:
        tab = p.ctx.tables.get(("end", at_right, w))
        if tab is not None:
            return tab[seg]
        p.ctx.computed += 1
        if p.m:
            m, c = p.m, p.scale
            s = 0.5 * c * h * (1.0 if at_right else -1.0)
            eye = np.eye(2 * m)[None]
            M = np.stack([trig_evaluate(m, eye, np.array([s]), nu)[0] * c**nu for nu in range(w)])
        else:  # Hermite knot data (y_k, v_k, y_k+1, v_k+1)
            s = 1.0 if at_right else 0.0
            M = np.array([hermite_weights(s, h, nu) for nu in range(w)])
        M.setflags(write=False)
        cache.put(key, M)
    return M


def _patch_map(p: Pieces, kind: str, order: int, a: int, b: int) -> tuple[np.ndarray, float]:
    """The linear map L (N*P, nz) from the patch data z = [left (w), inner positions (N-1), right (w)] [SI]
    to the new pieces' coefficients, and the time scale c; depends on the knot times only, cached."""
    key = ("patch", kind, order, a, b)
    cache = p.ctx.cache
    hit = cache.get(key)
    if hit is not None:
        return hit
    tables = p.ctx.tables
    if tables:
        if b - a == 2:
            tab = tables.get(("patch", kind, order))
            if tab is not None and tab.ok[a + 1]:
                return tab.L[a + 1], float(tab.c[a + 1])
        else:
            run = tables.get(("patch-run", kind, order, b - a))
            if run is not None and a < run.ok.shape[0] and run.ok[a]:
                return run.L[a], float(run.c[a])
    p.ctx.computed += 1
    h = np.diff(p.ctx.times[a : b + 1])
    N = b - a
    w = 3 if kind == "quintic" else order
    nz = 2 * w + N - 1
    eye = np.eye(nz)
    left, inner, right = eye[:w], eye[w : w + N - 1], eye[w + N - 1 :]
    c = 0.0
    if kind == "quintic":
        coefs = np.stack(quintic_patch(h, left, inner, right))
    else:
        if p.m == 0:  # a trig patch on Hermite pieces: its own time scale, eq. 6 on the patch
            c = N * math.pi / (order * float(p.ctx.times[b] - p.ctx.times[a]))
        else:
            c = p.scale
        thetas = c * h
        check_conditioning(order, thetas)
        coefs = np.stack(_trig_patch(order, tuple(thetas.tolist()), left, inner, right, c))
    L = coefs.reshape(N * coefs.shape[1], nz)
    L.setflags(write=False)
    cache.put(key, (L, c))
    return L, c


def _patch_interior(p: Pieces, k: int, x: np.ndarray, t_now: float | None, kind: str,
                    order: int) -> tuple[Pieces, tuple[float, float]]:
    """The common case of :func:`patch` — one interior knot — with as little overhead as possible."""
    tl = p.ctx.tlist
    a, b = k - 1, k + 1
    if t_now is not None and tl[a] < t_now:
        return patch(p, [k], x[None], t_now, kind=kind, order=order)  # raises with the full message
    L, c = _patch_map(p, kind, order, a, b)
    patches = p.patches
    if patches is None or not patches.count or all(patches.get(s) is None for s in range(k - 2, k + 2)):
        # the neighbours are base pieces: one cached map from their stored rows to the new pieces
        L2, lx = _fused_patch_map(p, kind, order, k, L)
        block = p.coef.rows(k - 2, k + (3 if p.m == 0 else 2))
        coefs = (L2 @ block.reshape(L2.shape[1], -1) + lx * x).reshape(2, -1, p.coef.row_shape[-1])
    else:
        w = 3 if kind == "quintic" else order
        z = np.concatenate((_piece_data(p, a - 1, True, w), _piece_data(p, k, False, 1) + x,
                            _piece_data(p, b, False, w)))
        coefs = (L @ z).reshape(2, -1, p.coef.row_shape[-1])
    coefs.setflags(write=False)
    if p.patches is None:  # the base data themselves are rewritten
        return Pieces(p.ctx, p.coef.set_range(a, coefs), p.patches, p.m, p.scale), (tl[a], tl[b])
    if kind == "quintic":
        objs = (PolyPatch(coefs[0]), PolyPatch(coefs[1]))
    else:
        objs = (TrigPatch(order, c, coefs[0]), TrigPatch(order, c, coefs[1]))
    return Pieces(p.ctx, p.coef, p.patches.set_range(a, objs), p.m, p.scale), (tl[a], tl[b])


def _fused_patch_map(p: Pieces, kind: str, order: int, k: int,
                     L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For a one-knot patch at k over base neighbours: L2 mapping the stored rows around k (knot data of
    knots k-2..k+2 for polynomial bases, segment rows k-2..k+1 for trigonometric ones) to the new pieces,
    and the column lx (N*P, 1) of the knot's own displacement; cached per knot (times only)."""
    key = ("fused", kind, order, k)
    cache = p.ctx.cache
    hit = cache.get(key)
    if hit is not None:
        return hit
    tab = p.ctx.tables.get(("patch", kind, order))
    if tab is not None and tab.fused[k]:
        return tab.L2[k], tab.lx[k]
    p.ctx.computed += 1
    w = 3 if kind == "quintic" else order
    if p.m == 0:  # rows: (y, v) of knots k-2 .. k+2 -> 10 rows
        S = np.zeros((2 * w + 1, 10))
        S[:w, 0:4] = _end_matrix(p, k - 2, True, w)
        S[w, 4] = 1.0  # y_k
        S[w + 1 :, 6:10] = _end_matrix(p, k + 1, False, w)
    else:  # rows: segments k-2 .. k+1, 2m coefficients each
        r = 2 * p.m
        S = np.zeros((2 * w + 1, 4 * r))
        S[:w, 0:r] = _end_matrix(p, k - 2, True, w)
        S[w, 2 * r : 3 * r] = _end_matrix(p, k, False, 1)[0]
        S[w + 1 :, 3 * r : 4 * r] = _end_matrix(p, k + 1, False, w)
    L2 = L @ S
    lx = L[:, w : w + 1].copy()
    L2.setflags(write=False)
    lx.setflags(write=False)
    cache.put(key, (L2, lx))
    return L2, lx


def patch(p: Pieces, knots: list[int], disp: np.ndarray, t_now: float | None, *, kind: str,
          order: int = 3) -> tuple[Pieces, tuple[float, float]]:
    """Patch the pieces around the sorted distinct ``knots`` moved by ``disp`` (len(knots), dof) [rad].

    ``kind`` is ``"quintic"`` or ``"trig"`` (of ``order`` 3 or 4).  Returns the new pieces and the open
    interval that changed.  Raises MethodError when a patch would start before ``t_now``.
    """
    n = len(p.ctx.tlist) - 1
    if len(knots) == 1 and 2 <= knots[0] <= n - 2 and (t_now is None or p.ctx.times[knots[0] - 1] >= t_now):
        return _patch_interior(p, knots[0], disp[0], t_now, kind, order)
    times = p.ctx.times
    w = 3 if kind == "quintic" else order
    disp_of = dict(zip(knots, disp))
    tl = p.ctx.tlist
    new_coef = p.coef
    patches = p.patches
    lo_span, hi_span = math.inf, -math.inf
    for a, b in clusters(knots, n):
        if t_now is not None and tl[a] < t_now:
            raise MethodError(
                f"the patch for knot(s) {[k for k in knots if a <= k <= b]} starts at knot {a} "
                f"(t = {times[a]!r} s), before t_now = {t_now!r} s; the local patches need t_(i-1) >= t_now")
        L, c = _patch_map(p, kind, order, a, b)
        N = b - a
        parts = [_piece_data(p, a - 1, True, w) if a > 0 else _piece_data(p, 0, False, w)]
        parts += [_piece_data(p, k, False, 1) for k in range(a + 1, b)]
        parts.append(_piece_data(p, b, False, w) if b < n else _piece_data(p, n - 1, True, w))
        z = np.concatenate(parts)
        for k, x in disp_of.items():
            if a <= k <= b:
                z[0 if k == a else (w + N - 1 if k == b else w + k - a - 1)] += x
        coefs = (L @ z).reshape(N, -1, p.coef.row_shape[-1])
        coefs.setflags(write=False)
        if p.patches is None:  # the base data themselves are rewritten
            new_coef = new_coef.set_range(a, coefs)
        else:
            if kind == "quintic":
                objs = [PolyPatch(co) for co in coefs]
            else:
                objs = [TrigPatch(order, c, co) for co in coefs]
            patches = patches.set_range(a, objs)
        lo_span, hi_span = min(lo_span, tl[a]), max(hi_span, tl[b])
    if p.patches is not None:
        return Pieces(p.ctx, p.coef, patches, p.m, p.scale), (lo_span, hi_span)
    return Pieces(p.ctx, new_coef, p.patches, p.m, p.scale), (lo_span, hi_span)


def prepare(p: Pieces, kind: str, order: int = 3, k_first: int = 0) -> None:
    """Compute the maps of the one-knot patches of knots ``k_first .. n`` at once (:mod:`.patch_batch`:
    the patch maps and fused maps of every interior knot, the end matrices of every segment, the maps of
    the patches over :data:`RUN_SEGMENTS` segments) into the lineage's tables, and those of the end knots 0
    and n into its cache.  Knots whose patch would be ill-conditioned are left out, so that their first
    modification warns (or raises) as before.  O(n); tables already in the lineage are kept."""
    ctx = p.ctx
    n = ctx.times.shape[0] - 1
    w = 3 if kind == "quintic" else order
    segs = np.arange(n)
    for at_right in (False, True):
        for ww in sorted({1, w}):
            key = ("end", at_right, ww)
            if key not in ctx.tables:
                M = end_matrices(ctx.times, p.m, p.scale, segs, at_right, ww)
                M.setflags(write=False)
                ctx.tables[key] = M
    seg_qt = None
    if kind == "trig" and p.m == order:  # the patch segments are the base's: their matrices once each
        seg_qt = segment_qt(ctx.times, order, p.scale)
    key = ("patch", kind, order)
    tab = ctx.tables.get(key)
    if tab is None or tab.k_first > k_first:
        tab = ctx.tables[key] = patch_table(ctx.times, kind, order, p.m, p.scale, k_first=k_first, seg_qt=seg_qt)
    for N in RUN_SEGMENTS:
        key = ("patch-run", kind, order, N)
        run = ctx.tables.get(key)
        if run is None or run.k_first > k_first:
            ctx.tables[key] = run_table(ctx.times, kind, order, p.m, p.scale, N, k_first=k_first, seg_qt=seg_qt)
    for k in sorted({0, n}):
        if k < k_first:
            continue
        try:
            with warnings.catch_warnings():  # an ill-conditioned patch is left to warn at its modification
                warnings.simplefilter("error", IllConditionedWarning)
                _patch_map(p, kind, order, k - 1 if k > 0 else 0, k + 1 if k < n else n)
        except (KnotError, IllConditionedWarning):
            continue


def _trig_patch(m: int, thetas: tuple, left: np.ndarray, inner: np.ndarray, right: np.ndarray,
                c: float) -> list[np.ndarray]:
    """Jerk-optimal order-m trig segments through ``inner`` with full end data ``left``/``right`` [SI]."""
    scale = c ** -np.arange(m)[:, None]  # SI -> normalised derivatives
    dl, dr = left * scale, right * scale
    N = len(thetas)
    if N > 1:
        K = gain_matrix(m, thetas)
        z = np.concatenate([dl, inner, dr], axis=0)
        x = (K @ z).reshape(N - 1, m - 1, -1)
        D = np.concatenate([dl[None], np.concatenate([inner[:, None, :], x], axis=1), dr[None]], axis=0)
    else:
        D = np.stack([dl, dr])
    return list(spline_coeffs(m, np.asarray(thetas), D))


