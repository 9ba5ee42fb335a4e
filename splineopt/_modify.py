"""Local modification of a trajectory (paper section 3; math.md §2-§4).

Every method here is linear in the displacement m_i and changes the trajectory only on a bounded span
around t_i; the work per change is independent of the number of knots.  Data that depend only on the knot
times (B-spline correction weights, patch gain matrices) are cached in the trajectory's shared context.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any, NamedTuple

import numpy as np

from . import _trig
from ._algebraic import bspline_knot_hermite, hermite_weights
from ._bspline_corrections import CorrectionWeights, correction_weights
from ._pieces import PolyPatch, TrigPatch
from ._validation import as_float, as_float_array
from .errors import DomainError, InputError, MethodError, ShapeError
from .trajectory import Trajectory

__all__ = ["Correction", "METHODS", "CRITERIA", "modify", "correction"]

#: the modification methods of each engine, the default first
METHODS = {
    "bspline": ("optimal", "one-point", "three-point", "five-point"),
    "cubic": ("trig3", "trig4", "quintic", "recompute"),
    "trig3": ("local",),
    "trig4": ("local",),
}
CRITERIA = ("S", "minmax", "L2")


@dataclass(frozen=True)
class Correction:
    """A B-spline correction for knot ``knot`` per unit displacement (see :meth:`Trajectory.correction`).

    Attributes
    ----------
    indices : ndarray of int, shape (p,)
        Rows of ``control_points`` that move.
    weights : ndarray, shape (p,)
        Their displacement per unit m_i: d[indices] += weights[:, None] * m_i.
    knot_effects : ndarray, shape (n+1,)
        Change of the trajectory at every knot per unit m_i (exactly 1 at ``knot``).
    span : tuple of float
        The open interval [s] on which the curve changes.
    note : str
        What the correction keeps, or what it used instead of what was asked.
    """

    knot: int
    method: str
    criterion: str | None
    indices: np.ndarray
    weights: np.ndarray
    knot_effects: np.ndarray
    span: tuple[float, float]
    note: str


class ModificationRecord(NamedTuple):
    """One entry of :attr:`Trajectory.modifications` (immutable)."""

    knots: tuple[int, ...]
    displacements: np.ndarray  # (len(knots), dof) [rad]
    method: str
    changed_span: tuple[float, float]
    criterion: str = "S"
    window: int = 2
    t_now: float | None = None


# -- argument checks ------------------------------------------------------------------------------------
def _check_knots(traj: Trajectory, i: Any) -> list[int]:
    n = traj.n_segments
    if type(i) is int and 0 <= i <= n:
        return [i]
    scalar = isinstance(i, (numbers.Integral, np.integer)) and not isinstance(i, bool)
    items = [i] if scalar else i
    if isinstance(items, np.ndarray):
        items = items.tolist()
    if not isinstance(items, Sequence) or isinstance(items, str) or len(items) == 0:
        raise InputError(f"i must be a knot index or a non-empty sequence of them, got {i!r}")
    out = []
    for k in items:
        if isinstance(k, bool) or not isinstance(k, (numbers.Integral, np.integer)):
            raise InputError(f"i must hold integer knot indices, got {k!r} ({type(k).__name__})")
        if not 0 <= int(k) <= n:
            raise DomainError(f"i must be a knot index in 0..{n}, got {int(k)}")
        out.append(int(k))
    if len(set(out)) != len(out):
        raise InputError(f"i must not repeat a knot, got {out}")
    return out


def _check_displacements(traj: Trajectory, knots: list[int], m: Any) -> np.ndarray:
    if (type(m) is np.ndarray and m.dtype.char == "d" and m.shape == (traj.dof,) and len(knots) == 1
            and math.isfinite(m.dot(m))):
        return m.reshape(1, -1).copy()
    arr = as_float_array("m", m, ndim=(0, 1, 2))
    dof = traj.dof
    if arr.ndim == 0 and dof == 1:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1 and arr.shape == (dof,):
        arr = np.broadcast_to(arr, (len(knots), dof)) if len(knots) == 1 else arr
        if len(knots) > 1:
            raise ShapeError(f"m must have shape ({len(knots)}, {dof}) for {len(knots)} knots, got {arr.shape}")
        arr = arr.reshape(1, dof)
    if arr.shape != (len(knots), dof):
        want = f"({dof},)" if len(knots) == 1 else f"({len(knots)}, {dof})"
        raise ShapeError(f"m must have shape {want} (one displacement per joint [rad]), got {np.shape(m)}")
    return np.array(arr, dtype=float)


def _check_method(traj: Trajectory, method: str | None) -> str:
    valid = METHODS[traj.engine]
    if method is None:
        return valid[0]
    if method not in valid:
        raise MethodError(f"method must be one of {', '.join(map(repr, valid))} for engine "
                          f"{traj.engine!r}; got {method!r}")
    return method


def _check_common(traj: Trajectory, criterion: str, window: Any, t_now: Any) -> tuple[int, float | None]:
    if criterion not in CRITERIA:
        raise MethodError(f"criterion must be one of {', '.join(map(repr, CRITERIA))}; got {criterion!r}")
    if isinstance(window, bool) or not isinstance(window, (numbers.Integral, np.integer)) or window < 1:
        raise InputError(f"window must be an integer >= 1 (control points each side), got {window!r}")
    if t_now is not None:
        t_now = as_float("t_now", t_now)
        if not traj.times[0] <= t_now <= traj.times[-1]:
            raise DomainError(f"t_now must lie in [{traj.times[0]!r}, {traj.times[-1]!r}] s, got {t_now!r}")
    return int(window), t_now


def _check_not_past(traj: Trajectory, knots: list[int], t_now: float | None) -> None:
    if t_now is None:
        return
    for k in knots:
        if traj.times[k] <= t_now:
            raise DomainError(f"knot {k} at t = {traj.times[k]!r} s is not after t_now = {t_now!r} s: the "
                              "robot has already passed it")


# -- public entry points --------------------------------------------------------------------------------
def modify(traj: Trajectory, i: Any, m: Any, *, method: str | None, criterion: str, window: int,
           t_now: float | None) -> Trajectory:
    knots = _check_knots(traj, i)
    disp = _check_displacements(traj, knots, m)
    method = _check_method(traj, method)
    window, t_now = _check_common(traj, criterion, window, t_now)
    _check_not_past(traj, knots, t_now)
    if len(knots) > 1:
        order = np.argsort(knots)
        knots = [knots[j] for j in order]
        disp = disp[order]
    if traj.engine == "bspline":
        new, span = _modify_bspline(traj, knots, disp, method, criterion, window, t_now)
    elif method == "recompute":
        new, span = _recompute(traj, knots, disp, t_now)
    elif method == "quintic":
        new, span = _patch(traj, knots, disp, t_now, kind="quintic")
    else:
        m_order = traj._m if traj.engine != "cubic" else (3 if method == "trig3" else 4)
        new, span = _patch(traj, knots, disp, t_now, kind="trig", order=m_order)
    disp.setflags(write=False)
    new.changed_span = span
    new._plan_positions = traj._plan_positions
    new._history = (traj._history, ModificationRecord(tuple(knots), disp, method, span, criterion, window, t_now))
    new._pinned(span, t_now, traj)
    return new


def correction(traj: Trajectory, i: Any, *, method: str, criterion: str, window: int,
               t_now: float | None) -> Correction:
    if traj.engine != "bspline":
        raise MethodError(f"correction() exists for engine 'bspline' only, this one is {traj.engine!r}")
    if not isinstance(i, (numbers.Integral, np.integer)) or isinstance(i, bool):
        raise InputError(f"i must be a knot index (one integer: correction() takes one knot index), got {i!r}")
    (k,) = _check_knots(traj, i)
    method = _check_method(traj, method)
    window, t_now = _check_common(traj, criterion, window, t_now)
    _check_not_past(traj, [k], t_now)
    cw = _weights(traj, k, method, criterion, window, t_now)
    effects = np.zeros(traj.n_segments + 1)
    effects[cw.effect_knots] = cw.effects
    effects.setflags(write=False)
    return Correction(k, cw.method, cw.criterion, cw.rows, cw.weights, effects, cw.span, cw.note)


# -- B-spline corrections -------------------------------------------------------------------------------
def _min_row(traj: Trajectory, t_now: float | None) -> int:
    """The first control row whose basis function starts at or after t_now (keeps [t_0, t_now] intact)."""
    if t_now is None or t_now <= traj.times[0]:
        return 0
    return int(np.searchsorted(traj._ctx.tk, t_now, side="left"))


def _effective_min_row(traj: Trajectory, k: int, method: str, window: int, t_now: float | None) -> int:
    """The t_now row limit as it matters for knot k: 0 when the correction's rows all lie at or above it (then
    the weights are those without t_now, and one cache entry serves every such t_now)."""
    min_row = _min_row(traj, t_now)
    if k == 0 or k == traj.n_segments:
        lowest = 0 if k == 0 else k + 2
    else:
        lowest = {"one-point": k + 1, "three-point": k, "five-point": k - 1}.get(method, k + 1 - window)
    return 0 if min_row <= lowest else min_row


def _weights(traj: Trajectory, k: int, method: str, criterion: str, window: int,
             t_now: float | None) -> CorrectionWeights:
    min_row = _effective_min_row(traj, k, method, window, t_now)
    key = ("bspline", k, method, criterion if method == "optimal" else None,
           window if method == "optimal" else None, min_row)
    cache = traj._ctx.cache
    cw = cache.get(key)
    if cw is None:
        cw = correction_weights(traj._ctx.tk, k, method=method, criterion=criterion, window=window,
                                min_row=min_row)
        if cw.rows.size and int(cw.rows.min()) < min_row:
            raise MethodError(
                f"method {method!r} for knot {k} would move control row {int(cw.rows.min())}, whose support "
                f"starts before t_now = {t_now!r} s; use method='optimal', which shifts its window")
        cache[key] = cw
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


def _bspline_update(traj: Trajectory, k: int, method: str, criterion: str, window: int,
                    t_now: float | None) -> _BsplineUpdate:
    min_row = _effective_min_row(traj, k, method, window, t_now)
    optimal = method == "optimal"
    key = ("bspline-update", k, method, criterion if optimal else None, window if optimal else None, min_row)
    cache = traj._ctx.cache
    up = cache.get(key)
    if up is None:
        cw = _weights(traj, k, method, criterion, window, t_now)
        r_lo, r_hi = int(cw.rows[0]), int(cw.rows[-1]) + 1
        w = np.zeros(r_hi - r_lo)
        w[cw.rows - r_lo] = cw.weights
        n = traj.n_segments
        k_lo, k_hi = max(r_lo - 2, 0), min(r_hi - 1, n)  # row r enters the value and slope at knots r-2..r
        dd = np.zeros((k_hi - k_lo + 3, 1))
        dd[r_lo - k_lo : r_hi - k_lo, 0] = w
        dy, dv = bspline_knot_hermite(traj._ctx.tk, dd, k_lo, k_hi)
        dknot = np.stack([dy[:, 0], dv[:, 0]], axis=1)
        w.setflags(write=False)
        dknot.setflags(write=False)
        up = _BsplineUpdate(r_lo, w, k_lo, dknot, cw.span, cw.effect_knots, cw.effects)
        cache[key] = up
    return up


def _modify_bspline(traj: Trajectory, knots: list[int], disp: np.ndarray, method: str, criterion: str,
                    window: int, t_now: float | None) -> tuple[Trajectory, tuple[float, float]]:
    ups = [_bspline_update(traj, k, method, criterion, window, t_now) for k in knots]
    if len(ups) == 1:
        up = ups[0]
        a = disp[0]
        ctrl = (traj._ctrl[0], (traj._ctrl[1], (up.r_lo, up.w[:, None] * a)))
        coef = traj._coef.set_range(up.k_lo, traj._coef.rows(up.k_lo, up.k_lo + up.dknot.shape[0])
                                    + up.dknot[:, :, None] * a)
        return traj._derive(coef=coef, ctrl=ctrl), up.span
    # several knots: superpose the corrections with amplitudes x solving E x = m, E[s, r] = effect of
    # correction r at requested knot s, so that every requested knot is hit exactly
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
    dctrl = np.zeros((r_hi - r_lo, traj.dof))
    dknot = np.zeros((k_hi - k_lo, 2, traj.dof))
    for up, x in zip(ups, amp):
        dctrl[up.r_lo - r_lo : up.r_lo - r_lo + up.w.size] += up.w[:, None] * x
        dknot[up.k_lo - k_lo : up.k_lo - k_lo + up.dknot.shape[0]] += up.dknot[:, :, None] * x
    ctrl = (traj._ctrl[0], (traj._ctrl[1], (r_lo, dctrl)))
    coef = traj._coef.set_range(k_lo, traj._coef.rows(k_lo, k_hi) + dknot)
    span = (min(up.span[0] for up in ups), max(up.span[1] for up in ups))
    return traj._derive(coef=coef, ctrl=ctrl), span


# -- global recompute (baseline of paper 3.1) -----------------------------------------------------------
def _recompute(traj: Trajectory, knots: list[int], disp: np.ndarray,
               t_now: float | None) -> tuple[Trajectory, tuple[float, float]]:
    from .planning import plan

    if t_now is not None and t_now > traj.times[0]:
        raise MethodError("method 'recompute' re-solves the whole spline and cannot keep [t_0, t_now] intact; "
                          "use a local method ('trig3', 'trig4', 'quintic')")
    q = np.array(traj.positions)
    q[knots] += disp
    new = plan(traj.times, q, engine="cubic", v0=traj._v0, vn=traj._vn)
    return new, (float(traj.times[0]), float(traj.times[-1]))


# -- local patches (quintic of 3.1, combined cubic + trig of 3.2, trig "local") ------------------------
def _clusters(knots: list[int], n: int) -> list[tuple[int, int]]:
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


def _piece_data(traj: Trajectory, seg: int, at_right: bool, w: int) -> np.ndarray:
    """Derivatives 0..w-1 (w, dof) [SI] of segment ``seg``'s own piece at its left or right end."""
    if traj._patches is not None and traj._patches.count:
        patch = traj._patches.get(seg)
        if patch is not None:
            t = float(traj.times[seg + 1] if at_right else traj.times[seg])
            return np.stack([patch.eval_one(float(traj.times[seg]), traj._ctx.t_mid[seg], t, nu)
                             for nu in range(w)])
    M = traj._ctx.cache.get(("end", seg, at_right, w))
    if M is None:
        M = _end_matrix(traj, seg, at_right, w)
    if traj._m:
        return M @ traj._coef.row(seg)
    return M @ traj._coef.rows(seg, seg + 2).reshape(4, -1)


def _end_matrix(traj: Trajectory, seg: int, at_right: bool, w: int) -> np.ndarray:
    """Matrix (w, p) mapping a base row of segment ``seg`` to its derivatives at one end, cached per segment
    (the context is shared by one engine's lineage, so the base kind and time scale are fixed)."""
    h = float(traj.times[seg + 1] - traj.times[seg])
    key = ("end", seg, at_right, w)
    cache = traj._ctx.cache
    M = cache.get(key)
    if M is None:
        if traj._m:
            m, c = traj._m, traj._scale
            s = 0.5 * c * h * (1.0 if at_right else -1.0)
            eye = np.eye(2 * m)[None]
            M = np.stack([_trig.evaluate(m, eye, np.array([s]), nu)[0] * c**nu for nu in range(w)])
        else:  # Hermite knot data (y_k, v_k, y_k+1, v_k+1)
            s = 1.0 if at_right else 0.0
            M = np.array([hermite_weights(s, h, nu) for nu in range(w)])
        M.setflags(write=False)
        cache[key] = M
    return M


def _patch_map(traj: Trajectory, kind: str, order: int, a: int, b: int) -> tuple[np.ndarray, float]:
    """The linear map L (N*P, nz) from the patch data z = [left (w), inner positions (N-1), right (w)] [SI]
    to the new pieces' coefficients, and the time scale c; depends on the knot times only, cached."""
    key = ("patch", kind, order, a, b)
    cache = traj._ctx.cache
    hit = cache.get(key)
    if hit is not None:
        return hit
    h = np.diff(traj.times[a : b + 1])
    N = b - a
    w = 3 if kind == "quintic" else order
    nz = 2 * w + N - 1
    eye = np.eye(nz)
    left, inner, right = eye[:w], eye[w : w + N - 1], eye[w + N - 1 :]
    c = 0.0
    if kind == "quintic":
        coefs = np.stack(_quintic_patch(h, left, inner, right))
    else:
        if traj.engine == "cubic":
            c = N * math.pi / (order * float(traj.times[b] - traj.times[a]))  # eq. 6 on the patch
        else:
            c = traj._scale
        thetas = c * h
        _trig.check_conditioning(order, thetas)
        coefs = np.stack(_trig_patch(order, tuple(thetas.tolist()), left, inner, right, c))
    L = coefs.reshape(N * coefs.shape[1], nz)
    L.setflags(write=False)
    cache[key] = (L, c)
    return L, c


def _patch_interior(traj: Trajectory, k: int, x: np.ndarray, t_now: float | None, kind: str,
                    order: int) -> tuple[Trajectory, tuple[float, float]]:
    """The common case of :func:`_patch` — one interior knot — with as little overhead as possible."""
    tl = traj._ctx.tlist
    a, b = k - 1, k + 1
    if t_now is not None and tl[a] < t_now:
        return _patch(traj, [k], x[None], t_now, kind=kind, order=order)  # raises with the full message
    L, c = _patch_map(traj, kind, order, a, b)
    patches = traj._patches
    if patches is None or not patches.count or all(patches.get(s) is None for s in range(k - 2, k + 2)):
        # the neighbours are base pieces: one cached map from their stored rows to the new pieces
        L2, lx = _fused_patch_map(traj, kind, order, k, L)
        block = traj._coef.rows(k - 2, k + (3 if traj._m == 0 else 2))
        coefs = (L2 @ block.reshape(L2.shape[1], -1) + lx * x).reshape(2, -1, traj.dof)
    else:
        w = 3 if kind == "quintic" else order
        z = np.concatenate((_piece_data(traj, a - 1, True, w), _piece_data(traj, k, False, 1) + x,
                            _piece_data(traj, b, False, w)))
        coefs = (L @ z).reshape(2, -1, traj.dof)
    coefs.setflags(write=False)
    if traj.engine != "cubic":
        return traj._derive(coef=traj._coef.set_range(a, coefs)), (tl[a], tl[b])
    if kind == "quintic":
        objs = (PolyPatch(coefs[0]), PolyPatch(coefs[1]))
    else:
        objs = (TrigPatch(order, c, coefs[0]), TrigPatch(order, c, coefs[1]))
    return traj._derive(patches=traj._patches.set_range(a, objs)), (tl[a], tl[b])


def _fused_patch_map(traj: Trajectory, kind: str, order: int, k: int,
                     L: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For a one-knot patch at k over base neighbours: L2 mapping the stored rows around k (knot data of
    knots k-2..k+2 for polynomial bases, segment rows k-2..k+1 for trigonometric ones) to the new pieces,
    and the column lx (N*P, 1) of the knot's own displacement; cached per knot (times only)."""
    key = ("fused", kind, order, k)
    cache = traj._ctx.cache
    hit = cache.get(key)
    if hit is not None:
        return hit
    w = 3 if kind == "quintic" else order
    if traj._m == 0:  # rows: (y, v) of knots k-2 .. k+2 -> 10 rows
        S = np.zeros((2 * w + 1, 10))
        S[:w, 0:4] = _end_matrix(traj, k - 2, True, w)
        S[w, 4] = 1.0  # y_k
        S[w + 1 :, 6:10] = _end_matrix(traj, k + 1, False, w)
    else:  # rows: segments k-2 .. k+1, 2m coefficients each
        p = 2 * traj._m
        S = np.zeros((2 * w + 1, 4 * p))
        S[:w, 0:p] = _end_matrix(traj, k - 2, True, w)
        S[w, 2 * p : 3 * p] = _end_matrix(traj, k, False, 1)[0]
        S[w + 1 :, 3 * p : 4 * p] = _end_matrix(traj, k + 1, False, w)
    L2 = L @ S
    lx = L[:, w : w + 1].copy()
    L2.setflags(write=False)
    lx.setflags(write=False)
    cache[key] = (L2, lx)
    return L2, lx


def _patch(traj: Trajectory, knots: list[int], disp: np.ndarray, t_now: float | None, *, kind: str,
           order: int = 3) -> tuple[Trajectory, tuple[float, float]]:
    n = traj.n_segments
    if len(knots) == 1 and 2 <= knots[0] <= n - 2 and (t_now is None or traj.times[knots[0] - 1] >= t_now):
        return _patch_interior(traj, knots[0], disp[0], t_now, kind, order)
    times = traj.times
    w = 3 if kind == "quintic" else order
    disp_of = dict(zip(knots, disp))
    tl = traj._ctx.tlist
    new_coef = traj._coef
    patches = traj._patches
    lo_span, hi_span = math.inf, -math.inf
    for a, b in _clusters(knots, n):
        if t_now is not None and tl[a] < t_now:
            raise MethodError(
                f"the patch for knot(s) {[k for k in knots if a <= k <= b]} starts at knot {a} "
                f"(t = {times[a]!r} s), before t_now = {t_now!r} s; the local patches need t_(i-1) >= t_now")
        L, c = _patch_map(traj, kind, order, a, b)
        N = b - a
        parts = [_piece_data(traj, a - 1, True, w) if a > 0 else _piece_data(traj, 0, False, w)]
        parts += [_piece_data(traj, k, False, 1) for k in range(a + 1, b)]
        parts.append(_piece_data(traj, b, False, w) if b < n else _piece_data(traj, n - 1, True, w))
        z = np.concatenate(parts)
        for k, x in disp_of.items():
            if a <= k <= b:
                z[0 if k == a else (w + N - 1 if k == b else w + k - a - 1)] += x
        coefs = (L @ z).reshape(N, -1, traj.dof)
        coefs.setflags(write=False)
        if traj.engine != "cubic":
            new_coef = new_coef.set_range(a, coefs)
        else:
            if kind == "quintic":
                objs = [PolyPatch(co) for co in coefs]
            else:
                objs = [TrigPatch(order, c, co) for co in coefs]
            patches = patches.set_range(a, objs)
        lo_span, hi_span = min(lo_span, tl[a]), max(hi_span, tl[b])
    if traj.engine == "cubic":
        return traj._derive(patches=patches), (lo_span, hi_span)
    return traj._derive(coef=new_coef), (lo_span, hi_span)


def _trig_patch(m: int, thetas: tuple, left: np.ndarray, inner: np.ndarray, right: np.ndarray,
                c: float) -> list[np.ndarray]:
    """Jerk-optimal order-m trig segments through ``inner`` with full end data ``left``/``right`` [SI]."""
    scale = c ** -np.arange(m)[:, None]  # SI -> normalised derivatives
    dl, dr = left * scale, right * scale
    N = len(thetas)
    if N > 1:
        K = _trig.gain_matrix(m, thetas)
        z = np.concatenate([dl, inner, dr], axis=0)
        x = (K @ z).reshape(N - 1, m - 1, -1)
        D = np.concatenate([dl[None], np.concatenate([inner[:, None, :], x], axis=1), dr[None]], axis=0)
    else:
        D = np.stack([dl, dr])
    return list(_trig.spline_coeffs(m, np.asarray(thetas), D))


@lru_cache(maxsize=4096)
def _quintic_maps(h: float) -> tuple[np.ndarray, np.ndarray]:
    """For a quintic on [0, h]: T (6, 6) end data (p, v, a at 0; p, v, a at h) -> ascending coefficients, and
    Q = Tᵀ G T (6, 6) with G the Gram matrix of ∫_0^h (y''')² dt in the coefficients."""
    V = np.zeros((6, 6))
    for nu in range(3):
        V[nu, nu] = math.factorial(nu)
        for p in range(nu, 6):
            V[3 + nu, p] = math.perm(p, nu) * h ** (p - nu)
    T = np.linalg.inv(V)
    G = np.zeros((6, 6))
    for p in range(3, 6):
        for r in range(3, 6):
            e = p + r - 5
            G[p, r] = math.perm(p, 3) * math.perm(r, 3) * h**e / e
    Q = T.T @ G @ T
    T.setflags(write=False)
    Q.setflags(write=False)
    return T, Q


def _quintic_patch(h: np.ndarray, left: np.ndarray, inner: np.ndarray, right: np.ndarray) -> list[np.ndarray]:
    """Quintic segments (paper 3.1), C² at every knot, with the free velocity and acceleration at the
    interior knots chosen to minimise ∫ jerk² (a small dense solve; patches span a few segments)."""
    N = h.size
    dof = left.shape[1]
    D = np.zeros((N + 1, 3, dof))
    D[0], D[N] = left, right
    D[1:N, 0] = inner
    if N > 1:
        # unknowns: (v, a) at knots 1..N-1; assemble the quadratic form and solve the normal equations
        nf = 2 * (N - 1)
        H = np.zeros((nf, nf))
        g = np.zeros((nf, dof))
        for s in range(N):
            _, Q = _quintic_maps(float(h[s]))
            w_fixed = np.concatenate([D[s], D[s + 1]])  # (6, dof) with unknown slots still zero
            free = []  # (local index in 0..5, global unknown index)
            if s >= 1:
                free += [(1, 2 * (s - 1)), (2, 2 * (s - 1) + 1)]
            if s + 1 <= N - 1:
                free += [(4, 2 * s), (5, 2 * s + 1)]
            for li, gi in free:
                g[gi] += Q[li] @ w_fixed
                for lj, gj in free:
                    H[gi, gj] += Q[li, lj]
        x = np.linalg.solve(H, -g)
        D[1:N, 1] = x[0::2]
        D[1:N, 2] = x[1::2]
    out = []
    for s in range(N):
        T, _ = _quintic_maps(float(h[s]))
        out.append(T @ np.concatenate([D[s], D[s + 1]]))
    return out
