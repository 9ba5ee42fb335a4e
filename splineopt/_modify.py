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
from typing import Any

import numpy as np

from . import _trig
from ._algebraic import basis_power_coefficients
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


@dataclass(frozen=True)
class ModificationRecord:
    """One entry of :attr:`Trajectory.modifications`."""

    knots: tuple[int, ...]
    displacements: np.ndarray  # (len(knots), dof) [rad]
    method: str
    changed_span: tuple[float, float]


# -- argument checks ------------------------------------------------------------------------------------
def _check_knots(traj: Trajectory, i: Any) -> list[int]:
    n = traj.n_segments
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
    new._history = (traj._history, ModificationRecord(tuple(knots), disp, method, span))
    return new


def correction(traj: Trajectory, i: Any, *, method: str, criterion: str, window: int,
               t_now: float | None) -> Correction:
    if traj.engine != "bspline":
        raise MethodError(f"correction() exists for engine 'bspline' only, this one is {traj.engine!r}")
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


def _weights(traj: Trajectory, k: int, method: str, criterion: str, window: int,
             t_now: float | None) -> CorrectionWeights:
    min_row = _min_row(traj, t_now)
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


def _segment_basis(traj: Trajectory, lo: int, hi: int) -> np.ndarray:
    """Power-basis form of the basis functions on segments lo..hi-1, cached per segment range."""
    key = ("basis", lo, hi)
    cache = traj._ctx.cache
    basis = cache.get(key)
    if basis is None:
        basis = basis_power_coefficients(traj._ctx.tk, np.arange(lo, hi))
        basis.setflags(write=False)
        cache[key] = basis
    return basis


def _modify_bspline(traj: Trajectory, knots: list[int], disp: np.ndarray, method: str, criterion: str,
                    window: int, t_now: float | None) -> tuple[Trajectory, tuple[float, float]]:
    cws = [_weights(traj, k, method, criterion, window, t_now) for k in knots]
    if len(cws) > 1:
        # superpose the corrections with amplitudes x solving E x = m, E[s, r] = effect of correction r at
        # knot s, so that every requested knot is hit exactly (a joint solve where windows overlap)
        pos = {k: s for s, k in enumerate(knots)}
        E = np.eye(len(knots))
        for r, cw in enumerate(cws):
            for kk, e in zip(cw.effect_knots, cw.effects):
                s = pos.get(int(kk))
                if s is not None:
                    E[s, r] = e
        if np.linalg.cond(E) > 1e8:
            raise MethodError(f"the corrections for knots {knots} cancel each other (joint system singular); "
                              "modify fewer or farther-apart knots, or use a larger window")
        amp = np.linalg.solve(E, disp)
    else:
        amp = disp
    rows_all = np.unique(np.concatenate([cw.rows for cw in cws]))
    lo_r, hi_r = int(rows_all[0]), int(rows_all[-1]) + 1
    block = traj._ctrl.rows(lo_r, hi_r).copy()
    for cw, a in zip(cws, amp):
        block[cw.rows - lo_r] += cw.weights[:, None] * a[None, :]
    ctrl = traj._ctrl.set_range(lo_r, block)
    n = traj.n_segments
    s_lo, s_hi = max(lo_r - 3, 0), min(hi_r - 1, n - 1) + 1  # row r lives on segments r-3..r
    basis = _segment_basis(traj, s_lo, s_hi)
    d = ctrl.rows(s_lo, s_hi + 3)
    rows = np.arange(s_hi - s_lo)[:, None] + np.arange(4)
    coef = np.einsum("kjp,kjd->kpd", basis, d[rows])
    new = traj._derive(coef=traj._coef.set_range(s_lo, coef), ctrl=ctrl)
    tk = traj._ctx.tk
    return new, (float(tk[lo_r]), float(tk[hi_r - 1 + 4]))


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
    runs: list[list[int]] = [[knots[0]]]
    for k in knots[1:]:
        if k - runs[-1][-1] <= 2:
            runs[-1].append(k)
        else:
            runs.append([k])
    return [(max(r[0] - 1, 0), min(r[-1] + 1, n)) for r in runs]


def _knot_data(traj: Trajectory, k: int, side: str, order: int) -> np.ndarray:
    """Derivatives 0..order-1 (order, dof) [SI] at knot k, from the piece on ``side`` ('left' or 'right')."""
    n = traj.n_segments
    seg = k - 1 if side == "left" else k
    seg = min(max(seg, 0), n - 1)
    t = float(traj.times[k])
    return np.stack([traj._eval_one(seg, t, nu) for nu in range(order)])


def _patch(traj: Trajectory, knots: list[int], disp: np.ndarray, t_now: float | None, *, kind: str,
           order: int = 3) -> tuple[Trajectory, tuple[float, float]]:
    n = traj.n_segments
    times = traj.times
    width = 3 if kind == "quintic" else order
    disp_of = dict(zip(knots, disp))
    new_coef = traj._coef
    patches, patched = traj._patches, traj._patched
    spans = []
    for a, b in _clusters(knots, n):
        if t_now is not None and times[a] < t_now:
            raise MethodError(
                f"the patch for knot(s) {[k for k in knots if a <= k <= b]} starts at knot {a} "
                f"(t = {times[a]!r} s), before t_now = {t_now!r} s; the local patches need t_{{i-1}} >= t_now")
        left = _knot_data(traj, a, "left" if a > 0 else "right", width)
        right = _knot_data(traj, b, "right" if b < n else "left", width)
        if a in disp_of:
            left[0] += disp_of[a]
        if b in disp_of:
            right[0] += disp_of[b]
        inner = np.stack([traj._eval_one(k, float(times[k]), 0) + disp_of.get(k, 0.0) for k in range(a + 1, b)]) \
            if b - a > 1 else np.zeros((0, traj.dof))
        h = np.diff(times[a : b + 1])
        if kind == "quintic":
            coefs = _quintic_patch(h, left, inner, right)
            objs = [PolyPatch(c) for c in coefs]
        else:
            if traj.engine == "cubic":
                c = (b - a) * math.pi / (order * float(times[b] - times[a]))  # eq. 6 on the patch
            else:
                c = traj._scale
            coefs = _trig_patch(order, tuple((c * h).tolist()), left, inner, right, c)
            if traj.engine == "cubic":
                objs = [TrigPatch(order, c, co) for co in coefs]
            else:
                objs = None
        for co in coefs:
            co.setflags(write=False)
        if objs is None:
            new_coef = new_coef.set_range(a, np.stack(coefs))
        else:
            patches = patches.set_items(list(range(a, b)), objs)
            patched = patched.set_range(a, np.ones(b - a, dtype=bool))
        spans.append((float(times[a]), float(times[b])))
    span = (min(s[0] for s in spans), max(s[1] for s in spans))
    if traj.engine == "cubic":
        return traj._derive(patches=patches, patched=patched), span
    return traj._derive(coef=new_coef), span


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
