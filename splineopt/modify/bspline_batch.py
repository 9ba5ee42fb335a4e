"""B-spline correction weights of many knots at once (paper §3.3, math.md §3–4), vectorised over knots.

:func:`weight_table` computes, for every *generic* interior knot (one whose correction rows and touched
knots stay clear of the repeated end knots), what :func:`.bspline_weights.correction_weights` computes one
knot at a time: the control-row weights, the effects on the touched knots, and the matching change of the
Hermite knot data (value and velocity at the touched knots).  Knots it cannot settle exactly (the few near
the ends, a vertex without an optimality certificate, a weight that rounds to zero) are flagged
``ok = False`` and left to the per-knot path.

The optimal corrections are solved without an LP solver (math.md §4, same LPs):

* **S** (min Σ|e_k| s.t. a·δ = 1): the optimum is attained at a vertex, where p − 1 of the q effects vanish
  (q = p + 1 at a generic knot: two effects remain).  The attainable effects are an affine subspace of
  codimension q + 1 − p, so each choice of the non-zero effects is a tiny system; the best one's zero set Z
  then gives ``[A_Z; a] δ = e_p`` (regular by the Schoenberg–Whitney condition: the touched knots are p + 2
  consecutive simple knots).
* **minmax** (min max|e_k| s.t. a·δ = 1): for every p-subset S of the other knots, the best level on S alone
  is ``z_S = 1 / ‖g_S‖₁`` with ``g_S = A_S⁻ᵀ a`` and ``δ_S = z_S A_S⁻¹ sign(g_S)`` (de la Vallée Poussin); the
  optimum is the largest ``z_S`` (its δ is feasible on the remaining knot).
* **L2**: the KKT system of :func:`.bspline_optimal._least_squares`, batched.

Every S / minmax answer must pass the same exact dual certificate as the LP path
(:func:`.bspline_optimal._certified_sum`, :func:`.bspline_optimal._certified_max`), else the knot goes to
the per-knot path (which solves the LP).  Imports numpy only (and the shared constants).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..splines.algebraic import knot_basis
from .bspline_common import INTERPOLATION_TOL, UNIFORM_RTOL, ZERO_WEIGHT_RTOL

__all__ = ["WeightTable", "weight_table", "weight_tables", "knot_values", "interior_knot_values", "knot_hermite",
           "knot_frame", "local_matrix", "normalised", "optimal_s", "optimal_s_padded", "solve_s", "solve_minmax",
           "solve_l2", "certify_s", "certify_minmax"]

#: Slack on the dual certificate (the value of :data:`.bspline_optimal.DUAL_TOL`, repeated to keep this
#: module free of the solver imports).
DUAL_TOL = 1e-9
#: Relative slack on the minmax feasibility |e_k| <= z (rounding only).
FEAS_RTOL = 1e-11
#: Knots per block of the batched solves, at most (bounds temporary memory) ...
BLOCK = 4096
#: ... and fewer for wide windows: about this many floats of systems per block (16 MB; the minmax reference
#: systems of one knot are q x p x p floats).
BLOCK_FLOATS = 2_000_000
#: :func:`optimal_s` tries its one likely vertex first from this many candidate vertices on (fewer: the
#: enumeration costs about what the guess and its certificate do)
GUESS_MIN_CANDIDATES = 7
#: :func:`solve_s` enumerates the p x p candidate systems directly up to about this many flops per knot
#: (windows up to 2: measured faster), else goes through the null space (measured faster from window 3).
DIRECT_FLOPS = 5_000


@dataclass(frozen=True)
class WeightTable:
    """The corrections of every generic knot for one (method, criterion, window, row offset).

    All arrays have one row per knot ``0..n``; rows of knots with ``ok[k] == False`` are meaningless.

    Attributes
    ----------
    ok : ndarray of bool, shape (n+1,)
        The knot's correction is in the table.
    r_lo : ndarray of int, shape (n+1,)
        First control row moved (row ``r`` is the paper's ``d_{r-1}``); rows ``r_lo .. r_lo + P - 1`` move.
    w : ndarray, shape (n+1, P)
        Weights of those rows per unit displacement [dimensionless], all non-zero where ``ok``.
    k_lo : ndarray of int, shape (n+1,)
        First knot touched; knots ``k_lo .. k_lo + K - 1`` may change.
    effects : ndarray, shape (n+1, K)
        Change of the curve at those knots per unit displacement [dimensionless]; exactly 1 at the knot.
    dknot : ndarray, shape (n+1, K, 2)
        Change of the Hermite knot data (value [rad per rad], velocity [1/s]) at those knots.
    cut_lo, cut_hi : ndarray of int, shape (n+1,)
        Weights that are exactly zero at the start / end of the row range (an optimum that leaves a row of
        the window unused): the correction proper is rows ``r_lo + cut_lo .. r_lo + P - 1 - cut_hi`` and
        knots ``k_lo + cut_lo .. k_lo + K - 1 - cut_hi``, as :func:`.bspline_common._finish` reports it.
    """

    ok: np.ndarray
    r_lo: np.ndarray
    w: np.ndarray
    k_lo: np.ndarray
    effects: np.ndarray
    dknot: np.ndarray
    cut_lo: np.ndarray
    cut_hi: np.ndarray
    k_first: int = 0

    def rows(self, k: int) -> tuple[int, int, int, int]:
        """(first row, last row + 1, first knot, last knot + 1) of knot k's correction proper."""
        a, b = int(self.cut_lo[k]), int(self.cut_hi[k])
        r0, k0 = int(self.r_lo[k]), int(self.k_lo[k])
        return r0 + a, r0 + self.w.shape[1] - b, k0 + a, k0 + self.effects.shape[1] - b


def knot_values(tk: np.ndarray, ks: np.ndarray) -> np.ndarray:
    """``N_{k+m}(t_k)``, m = 0, 1, 2, at interior knots ``ks`` (B,), shape (B, 3).

    The local Cox–de Boor recursion of :func:`splineopt.splines.bspline_basis._local_basis` at ``t = t_k``
    with the same floating-point operations in the same order, one knot per row.
    """
    u = tk[ks[:, None] + np.arange(8)]
    t = u[:, 3]
    b = [np.ones(ks.shape[0])]
    for p in range(1, 4):
        new = []
        for m in range(p + 1):
            j = 3 - p + m
            v = None
            if m >= 1:
                v = (t - u[:, j]) / (u[:, j + p] - u[:, j]) * b[m - 1]
            if m <= p - 1:
                x = (u[:, j + p + 1] - t) / (u[:, j + p + 1] - u[:, j + 1]) * b[m]
                v = x if v is None else v + x
            new.append(v)
        b = new
    return np.stack(b[:3], axis=1)


def interior_knot_values(tk: np.ndarray) -> np.ndarray:
    """:func:`knot_values` of every interior knot, in rows 1..n-1 of an (n+1, 3) array (rows 0 and n zero)."""
    n = tk.shape[0] - 7
    V = np.zeros((n + 1, 3))
    V[1:n] = knot_values(tk, np.arange(1, n))
    return V


def _solve(M: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched ``M x = rhs`` (…, p, p) x (…, p): the solutions and a mask of the trustworthy ones (finite,
    small residual: the test of :func:`.bspline_optimal._try_solve`).  A singular matrix in the batch only
    fails its own entry."""
    try:
        x = np.linalg.solve(M, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        flat_m = M.reshape(-1, *M.shape[-2:])
        flat_r = rhs.reshape(-1, rhs.shape[-1])
        x = np.full(flat_r.shape, np.nan)
        for j in range(flat_m.shape[0]):
            try:
                x[j] = np.linalg.solve(flat_m[j], flat_r[j])
            except np.linalg.LinAlgError:
                pass
        x = x.reshape(rhs.shape)
    with np.errstate(invalid="ignore", over="ignore"):
        fin = np.all(np.isfinite(x), axis=-1)
        xs = np.where(fin[..., None], x, 0.0)
        res = np.max(np.abs(np.einsum("...ij,...j->...i", M, xs) - rhs), axis=-1)
        scale = 1e-12 * (1.0 + np.max(np.abs(M), axis=(-2, -1)) * np.max(np.abs(xs), axis=-1))
    return x, fin & (res <= scale)


def solve_s(AK: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertex enumeration of min Σ|AK δ| s.t. a·δ = 1 for a batch: AK (B, q, p), a (B, p).

    The attainable effects e = AK δ (with a·δ = 1) form an affine subspace of codimension r = q + 1 - p,
    ``C e = g`` (C, g from the left null space of ``[AK; a]``); a vertex of the LP has r non-zero effects,
    so every r-subset of the q knots gives one candidate from an r x r system (r = 2 for the usual window),
    and the best one's zero set fixes δ by ``[AK_Z; a] δ = e_p``.

    Returns δ (B, p), the chosen zero sets (B, p − 1) and a mask of the knots where some candidate solved."""
    B, q, p = AK.shape
    r = q + 1 - p
    if math.comb(q, r) * p**3 <= DIRECT_FLOPS:
        return _solve_s_candidates(AK, a)
    G = np.concatenate([AK, a[:, None, :]], axis=1)  # (B, q+1, p)
    Vh = np.linalg.svd(np.swapaxes(G, 1, 2), full_matrices=True)[2]  # (B, q+1, q+1)
    Lm = Vh[:, p:, :]  # (B, r, q+1): Lm @ [e; 1] = 0 for every attainable e
    C, g = Lm[:, :, :q], -Lm[:, :, q]
    combos = np.array(list(itertools.combinations(range(q), r)), dtype=int).reshape(-1, r)
    Cc = np.swapaxes(C[:, :, combos], 1, 2)  # (B, n_combos, r, r)
    x, good = _solve(Cc, np.broadcast_to(g[:, None, :], Cc.shape[:3]).copy())
    with np.errstate(invalid="ignore", over="ignore"):
        obj = np.where(good, np.sum(np.abs(np.where(good[..., None], x, 0.0)), axis=-1), np.inf)
    best = np.argmin(obj, axis=1)
    rows = np.arange(B)
    nonzero = np.zeros((B, q), dtype=bool)
    nonzero[rows[:, None], combos[best]] = True
    zero = np.nonzero(~nonzero)[1].reshape(B, q - r)
    M = np.empty((B, p, p))
    M[:, : p - 1, :] = AK[rows[:, None], zero]
    M[:, p - 1, :] = a
    rhs = np.zeros((B, p))
    rhs[:, -1] = 1.0
    d, ok = _solve(M, rhs)
    return d, zero, ok & np.isfinite(obj[rows, best])


def optimal_s(AK: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """min Σ|AK δ| s.t. a·δ = 1 for a batch AK (B, q, p), a (B, p), each answer certified by
    :func:`certify_s`: δ (B, p) (ones where not certified) and the mask of the certified ones.

    The vertex whose two non-zero effects are the outermost knots (zero set = AK rows 1..p-1) is tried first
    and kept where the certificate proves it optimal (measured: the optimum at about 96 % of the knots of
    random knot vectors, window 2 and its shrunk windows); the others go through the full enumeration of
    :func:`solve_s`; with at most :data:`GUESS_MIN_CANDIDATES` - 1 candidates (the windows the ends shrink)
    the enumeration is as cheap and goes first.  A certified vertex is an optimum whichever way it was found;
    an optimum shared by several vertices (degenerate knots) may be given by another of them than the
    enumeration's first."""
    B, q, p = AK.shape
    d = np.ones((B, p))
    cert = np.zeros(B, dtype=bool)
    todo = np.arange(B)
    if q >= p >= 2 and B and math.comb(q, p - 1) >= GUESS_MIN_CANDIDATES:
        d, cert = _try_vertex(AK, a, np.broadcast_to(np.arange(1, p), (B, p - 1)))
        todo = np.flatnonzero(~cert)
    if todo.size:
        AKt, at = AK[todo], a[todo]
        de, ze, oke = solve_s(AKt, at)
        de = np.where(oke[:, None], de, 1.0)
        d[todo] = de
        cert[todo] = oke & certify_s(AKt, at, ze, de)
    return d, cert


def _try_vertex(AK: np.ndarray, a: np.ndarray, zero: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertex of min Σ|AK δ| s.t. a·δ = 1 whose zero effects are the rows ``zero`` (B, p − 1) of AK
    (B, q, p), for a batch: δ (B, p) (ones where its system is not trustworthy) and the mask of the vertices
    :func:`certify_s` proves optimal."""
    B, _, p = AK.shape
    S = np.empty((B, p, p))
    S[:, : p - 1, :] = AK[np.arange(B)[:, None], zero]
    S[:, p - 1, :] = a
    rhs = np.zeros((B, p))
    rhs[:, -1] = 1.0
    d, ok = _solve(S, rhs)
    d = np.where(ok[:, None], d, 1.0)
    return d, ok & certify_s(AK, a, zero, d)


def optimal_s_padded(AK: np.ndarray, a: np.ndarray, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`optimal_s` of problems of several sizes with one more other knot than rows, padded into one
    batch: AK (B, P + 1, P), a (B, P), problem b in the leading ``ps[b] + 1`` rows and ``ps[b]`` columns
    (zeros elsewhere).  Returns δ (B, P) (zeros outside each problem) and the mask of the certified ones.

    The padding becomes an identity block (its effects are its own row changes, zero at any optimum, so the
    padded problem has the same optimum); the likely vertex of :func:`optimal_s` (the outermost real knots'
    effects non-zero, the padding's zero) is tried on all at once and certified by :func:`certify_s`; the
    rest go through :func:`optimal_s` one size at a time, on the problems alone."""
    B, Q, P = AK.shape
    cols = np.arange(P)[None, :]
    pad = cols >= ps[:, None]
    M = AK.copy()
    bb, cc = np.nonzero(pad)
    M[bb, cc + 1, cc] = 1.0  # padded column c pairs with row c + 1 (the real rows are 0 .. p_b)
    r = np.arange(Q)[None, :]
    zero = np.nonzero(((r >= 1) & (r <= ps[:, None] - 1)) | (r >= ps[:, None] + 1))[1].reshape(B, P - 1)
    d, cert = _try_vertex(M, a, zero)
    d = np.where(pad, 0.0, d)
    for p in np.unique(ps[~cert]).tolist():
        sel = np.flatnonzero(~cert & (ps == p))
        d[sel, :p], cert[sel] = optimal_s(AK[sel, : p + 1, :p], a[sel, :p])
    return d, cert


def _solve_s_candidates(AK: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`solve_s` by one p x p system per (p − 1)-subset Z of zero effects, ``[A_Z; a] δ = e_p``
    (cheaper for one knot and small windows: no SVD)."""
    B, q, p = AK.shape
    combos = np.array(list(itertools.combinations(range(q), p - 1)), dtype=int).reshape(-1, p - 1)
    C = combos.shape[0]
    M = np.empty((B, C, p, p))
    M[:, :, : p - 1, :] = AK[:, combos, :]
    M[:, :, p - 1, :] = a[:, None, :]
    rhs = np.zeros((B, C, p))
    rhs[:, :, -1] = 1.0
    d, good = _solve(M, rhs)
    with np.errstate(invalid="ignore", over="ignore"):
        obj = np.sum(np.abs(np.einsum("bqp,bcp->bcq", AK, np.where(good[..., None], d, 0.0))), axis=-1)
    obj = np.where(good, obj, np.inf)
    best = np.argmin(obj, axis=1)
    rows = np.arange(B)
    return d[rows, best], combos[best], np.isfinite(obj[rows, best])


def solve_minmax(AK: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """min max|AK δ| s.t. a·δ = 1 by the reference sets of size p (de la Vallée Poussin) for a batch.

    Returns δ (B, p), the level z (B,), the active sets (B, p), their signs (B, p) and a mask of the knots
    where the chosen reference solved and is feasible on every knot."""
    B, q, p = AK.shape
    refs = np.array(list(itertools.combinations(range(q), p)), dtype=int).reshape(-1, p)
    R = refs.shape[0]
    AS = AK[:, refs, :]  # (B, R, p, p)
    g, good = _solve(np.swapaxes(AS, -1, -2), np.broadcast_to(a[:, None, :], (B, R, p)).copy())
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        level = np.where(good, 1.0 / np.sum(np.abs(np.where(good[..., None], g, 1.0)), axis=-1), -np.inf)
    best = np.argmax(level, axis=1)
    rows = np.arange(B)
    gb = g[rows, best]
    z = level[rows, best]
    sign = np.where(gb >= 0.0, 1.0, -1.0)
    d, ok = _solve(AS[rows, best], z[:, None] * sign)
    with np.errstate(invalid="ignore", over="ignore"):
        zmax = np.max(np.abs(np.einsum("bqp,bp->bq", AK, np.where(ok[:, None], d, 0.0))), axis=-1)
        ok &= np.isfinite(z) & (z > 0.0) & (zmax <= z * (1.0 + FEAS_RTOL) + 1e-15)
    full_sign = np.ones((B, q))
    full_sign[rows[:, None], refs[best]] = sign
    return d, refs[best], full_sign, ok


def solve_l2(AK: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """min ‖AK δ‖² s.t. a·δ = 1 by the KKT system (as :func:`.bspline_optimal._least_squares`), batched;
    returns δ (B, p) and the mask of the regular systems."""
    B, q, p = AK.shape
    K = np.zeros((B, p + 1, p + 1))
    K[:, :p, :p] = 2.0 * np.swapaxes(AK, 1, 2) @ AK
    K[:, :p, p] = a
    K[:, p, :p] = a
    rhs = np.zeros((B, p + 1))
    rhs[:, -1] = 1.0
    x, ok = _solve(K, rhs)
    return x[:, :p], ok


def certify_s(AK: np.ndarray, a: np.ndarray, zero: np.ndarray, d: np.ndarray) -> np.ndarray:
    """The exact optimality certificate of :func:`.bspline_optimal._certified_sum`, batched: δ (B, p) with
    zero set ``zero`` (B, p − 1) minimises Σ|AK δ| on a·δ = 1 iff |μ| <= 1 solves the dual system."""
    B, q, p = AK.shape
    rows = np.arange(B)[:, None]
    e = np.einsum("bqp,bp->bq", AK, d)
    rest = np.ones((B, q), dtype=bool)
    rest[rows, zero] = False
    g = np.einsum("bq,bqp->bp", np.where(rest, np.sign(e), 0.0), AK)
    M = np.empty((B, p, p))
    M[:, :, : p - 1] = np.swapaxes(AK[rows, zero], 1, 2)
    M[:, :, p - 1] = -a
    sol, ok = _solve(M, -g)
    with np.errstate(invalid="ignore"):
        mu = np.max(np.abs(np.where(ok[:, None], sol[:, :-1], np.inf)), axis=1, initial=0.0)
    return ok & (mu <= 1.0 + DUAL_TOL)


def certify_minmax(AK: np.ndarray, a: np.ndarray, act: np.ndarray, sign: np.ndarray) -> np.ndarray:
    """The certificate of :func:`.bspline_optimal._certified_max`, batched: weights w >= 0, Σ w = 1 and λ
    with Σ_{k in act} w_k sign_k AK_k = λ a."""
    B, q, p = AK.shape
    rows = np.arange(B)[:, None]
    M = np.zeros((B, p + 1, p + 1))
    M[:, :p, :p] = np.swapaxes(sign[rows, act][:, :, None] * AK[rows, act], 1, 2)
    M[:, :p, p] = -a
    M[:, p, :p] = 1.0
    rhs = np.zeros((B, p + 1))
    rhs[:, p] = 1.0
    sol, ok = _solve(M, rhs)
    with np.errstate(invalid="ignore"):
        wmin = np.min(np.where(ok[:, None], sol[:, :p], -np.inf), axis=1)
    return ok & (wmin >= -DUAL_TOL)


def local_matrix(V: np.ndarray, k0: np.ndarray, lo: np.ndarray, K: int, p: int) -> np.ndarray:
    """A (B, K, p): ``A[b, jj, col] = N_{lo_b+col}(t_{k0_b+jj})`` for the p rows ``lo_b ..`` and the K
    interior knots ``k0_b ..``, from the knot values ``V[j] = (N_j, N_{j+1}, N_{j+2})(t_j)`` (zero where the
    row is not one of the knot's three)."""
    j = k0[:, None] + np.arange(K)
    off = (lo[:, None] + np.arange(p))[:, None, :] - j[:, :, None]
    return np.where((off >= 0) & (off <= 2), V[j[:, :, None], np.clip(off, 0, 2)], 0.0)


def normalised(A: np.ndarray, a: np.ndarray, d: np.ndarray, good: np.ndarray, ii: int | np.ndarray
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`.bspline_common._finish` batched for row changes ``d`` (B, p) of the local problems ``A``
    (B, K, p), ``a = A[b, ii_b]`` (``ii`` one index or one per problem): zero weights dropped (allowed only
    as a run at either end, which keeps the rows contiguous: ``good`` is cleared otherwise), normalised to
    e_i = 1, effects.  Returns ``(d, e, good,
    first, last)``: the weights, the effects (e_i set to 1 exactly), the mask of the knots settled, and the
    first and last non-zero weight."""
    p = d.shape[1]
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        d = np.where(good[:, None], d, 1.0)
        amax = np.max(np.abs(d), axis=1)
        nz = np.abs(d) > ZERO_WEIGHT_RTOL * amax[:, None]
        first = np.argmax(nz, axis=1)
        last = p - 1 - np.argmax(nz[:, ::-1], axis=1)
        inside = (np.arange(p) >= first[:, None]) & (np.arange(p) <= last[:, None])
        good = good & np.all(nz == inside, axis=1)
        d = np.where(nz, d, 0.0)
        d = d / np.einsum("bp,bp->b", a, d)[:, None]
        e = np.einsum("bkp,bp->bk", A, d)
        at = (np.arange(e.shape[0]), ii)
        good &= np.all(np.isfinite(e), axis=1) & (np.abs(e[at] - 1.0) <= INTERPOLATION_TOL)
    e[at] = 1.0
    return d, e, good, first, last


def knot_frame(tk: np.ndarray) -> np.ndarray:
    """What :func:`knot_hermite` reads of the knots, for every knot ``k = 0..n`` at once, shape (7, n+1): the
    values and derivative weights of :func:`splineopt.splines.algebraic.knot_basis` at t_k and the
    denominators ``tk[k+4] - tk[k+1]``, ``tk[k+5] - tk[k+2]`` [s] of the derivative's control points."""
    k = np.arange(tk.shape[0] - 6)
    n0, n1, n2, wl, wr = knot_basis(tk[k + 1], tk[k + 2], tk[k + 3], tk[k + 4], tk[k + 5])
    return np.stack([n0, n1, n2, wl, wr, tk[k + 4] - tk[k + 1], tk[k + 5] - tk[k + 2]])


def knot_hermite(tk: np.ndarray, k_lo: np.ndarray, dd: np.ndarray, frame: np.ndarray | None = None) -> np.ndarray:
    """The knot-data change (value, velocity) at knots ``k_lo .. k_lo + K - 1`` of control-row changes
    ``dd`` (B, K + 2) on rows ``k_lo .. k_lo + K + 1``: :func:`splineopt.splines.algebraic.bspline_knot_hermite`
    per knot (same formulas), batched; shape (B, K, 2).  ``frame`` is :func:`knot_frame` of ``tk`` if the
    caller has it (the same numbers, gathered instead of computed)."""
    B, K2 = dd.shape
    K = K2 - 2
    k = k_lo[:, None] + np.arange(K)
    if frame is None:
        n0, n1, n2, wl, wr = knot_basis(tk[k + 1], tk[k + 2], tk[k + 3], tk[k + 4], tk[k + 5])
        den1 = tk[k + 4] - tk[k + 1]
        den2 = tk[k + 5] - tk[k + 2]
    else:
        n0, n1, n2, wl, wr, den1, den2 = frame[:, k]
    d0, d1, d2 = dd[:, :K], dd[:, 1 : K + 1], dd[:, 2:]
    y = n0 * d0 + n1 * d1 + n2 * d2
    p1 = np.divide(3.0 * (d1 - d0), den1, out=np.zeros_like(y), where=den1 > 0)
    p2 = np.divide(3.0 * (d2 - d1), den2, out=np.zeros_like(y), where=den2 > 0)
    v = wl * p1 + wr * p2
    return np.stack([y, v], axis=-1)


def _rows_of(method: str, window: int, offset: int) -> tuple[int, int]:
    """Row range (first, last) relative to the knot i: rows i + first .. i + last move."""
    if method == "one-point":
        return 1, 1
    if method == "three-point":
        return 0, 2
    if method == "five-point":
        return -1, 3
    return 1 - window + offset, 1 + window


def generic_knots(n: int, method: str, window: int, offset: int = 0) -> np.ndarray:
    """The knots whose correction rows r_lo..r_hi satisfy r_lo - 2 >= 1 and r_hi <= n - 1: every touched
    knot is a simple interior knot, so the local problem has the same shape at all of them."""
    first, last = _rows_of(method, window, offset)
    lo, hi = max(3 - first, 1), n - 1 - last
    return np.arange(lo, hi + 1) if hi >= lo else np.zeros(0, dtype=int)


def weight_table(tk: np.ndarray, method: str, criterion: str, window: int, offset: int = 0, *,
                 k_first: int = 0, values: np.ndarray | None = None,
                 frame: np.ndarray | None = None) -> WeightTable:
    """The corrections of every generic knot ``>= k_first`` (see the module docstring) at once; O(n) time
    and memory.

    ``offset`` (optimal only) raises the first admissible row by that many rows (the window shrunk on the
    left by ``t_now``: ``min_row = i + 1 - window + offset``).  ``tk`` is the validated extended knot
    vector [s]; ``values`` and ``frame`` are :func:`interior_knot_values` and :func:`knot_frame` of it, if the
    caller has them (tables of one knot vector share them).
    """
    return weight_tables(tk, method, criterion, window, (offset,), k_first=k_first, values=values,
                         frame=frame)[0]


def weight_tables(tk: np.ndarray, method: str, criterion: str, window: int, offsets: tuple[int, ...], *,
                  k_first: int = 0, values: np.ndarray | None = None,
                  frame: np.ndarray | None = None) -> list[WeightTable]:
    """:func:`weight_table` of each row offset in ``offsets``; the S-optimal vertices of all of them are found
    in one batch (:func:`optimal_s_padded`) where their knots fit one block."""
    n = tk.shape[0] - 7
    V = values
    jobs = []
    for offset in offsets:
        first, last = _rows_of(method, window, offset)
        p = last - first + 1
        K = p + 2
        ks_all = generic_knots(n, method, window, offset)
        ks_all = ks_all[ks_all >= k_first]
        blocks = []
        if ks_all.size and p >= 1:
            V = interior_knot_values(tk) if V is None else V
            block = max(1, min(BLOCK, BLOCK_FLOATS // ((p + 2) ** 3)))
            for s in range(0, ks_all.size, block):
                ks = ks_all[s : s + block]
                lo = ks + first
                ii = -first + 2  # index of knot i among the touched knots lo - 2 ..
                A = local_matrix(V, lo - 2, lo, K, p)
                blocks.append([ks, lo, ii, A, A[:, ii, :], np.delete(A, ii, axis=1), None])
        jobs.append((p, K, blocks))
    together = [(p, blk) for p, _, blocks in jobs for blk in blocks]
    if (method == "optimal" and criterion == "S" and len(together) > 1 and all(p >= 2 for p, _ in together)
            and sum(blk[0].size for _, blk in together) <= BLOCK):
        P = max(p for p, _ in together)
        sizes = [blk[0].size for _, blk in together]
        slices = [slice(a, a + m) for a, m in zip(np.cumsum([0, *sizes[:-1]]).tolist(), sizes)]
        B = sum(sizes)
        # the local matrices padded with zeros to P rows (a padded weight is zero: a cut at the end)
        A = np.zeros((B, P + 2, P))
        AK = np.zeros((B, P + 1, P))
        a = np.zeros((B, P))
        for (p, blk), sl in zip(together, slices):
            A[sl, : p + 2, :p], AK[sl, : p + 1, :p], a[sl, :p] = blk[3], blk[5], blk[4]
        ps = np.concatenate([np.full(m, p) for (p, _), m in zip(together, sizes)])
        ii = np.concatenate([np.full(m, blk[2]) for (_, blk), m in zip(together, sizes)])
        j0 = np.concatenate([blk[1] - 2 for _, blk in together])
        d, good = optimal_s_padded(AK, a, ps)
        w, e, good, first, last = normalised(A, a, d, good, ii)
        # the knot data of every correction in one call, its rows placed within the knots 0..n
        starts = np.minimum(j0, n - (P + 1))
        off = j0 - starts
        dd = np.zeros((B, P + 4))
        for (p, _), sl in zip(together, slices):
            dd[np.arange(sl.start, sl.stop)[:, None], off[sl, None] + 2 + np.arange(p)] = w[sl, :p]
        dk = knot_hermite(tk, starts, dd, frame)
        for (p, blk), sl in zip(together, slices):
            kn = dk[np.arange(sl.start, sl.stop)[:, None], off[sl, None] + np.arange(p + 2)[None, :]]
            blk[6] = (w[sl, :p], e[sl, : p + 2], good[sl], first[sl], last[sl], kn)
    return [_table(tk, V, method, criterion, p, K, blocks, k_first, frame) for p, K, blocks in jobs]


def _table(tk: np.ndarray, V: np.ndarray | None, method: str, criterion: str, p: int, K: int, blocks: list,
           k_first: int, frame: np.ndarray | None) -> WeightTable:
    """One :class:`WeightTable` from its blocks of local problems (normalised weights and knot data already
    found where the block has them: :func:`weight_tables`)."""
    N = tk.shape[0] - 6
    ok = np.zeros(N, dtype=bool)
    r_lo = np.zeros(N, dtype=int)
    W = np.zeros((N, p))
    k_lo = np.zeros(N, dtype=int)
    eff = np.zeros((N, K))
    dknot = np.zeros((N, K, 2))
    cut_lo = np.zeros(N, dtype=int)
    cut_hi = np.zeros(N, dtype=int)
    for ks, lo, ii, A, a, AK, done in blocks:
        j0 = lo - 2
        if done is None:  # (weight_tables gives the S-optimal blocks normalised, with their knot data)
            good = np.ones(ks.shape[0], dtype=bool)
            if method == "one-point":
                d = 1.0 / V[ks, 1:2]
            elif method == "three-point":
                c = V[ks, 1]
                k0 = -V[ks - 1, 2] / (V[ks - 1, 1] * c)
                lsum = 1.0 + V[ks - 1, 2] * V[ks, 0] / (V[ks - 1, 1] * c)
                k1 = -V[ks + 1, 0] / (V[ks + 1, 1] * c)
                lsum = lsum + V[ks + 1, 0] * V[ks, 2] / (V[ks + 1, 1] * c)
                d = np.stack([k0, lsum / c, k1], axis=1)
            elif method == "five-point":
                h = np.diff(tk[(ks - 1)[:, None] + np.arange(9)], axis=1)
                hm = np.mean(h, axis=1)
                good &= np.max(np.abs(h - hm[:, None]), axis=1) <= UNIFORM_RTOL * hm
                d = np.broadcast_to(np.array([3 / 26, -6 / 13, 45 / 26, -6 / 13, 3 / 26]), (ks.shape[0], 5))
            elif p == 1:
                d = 1.0 / a
            elif criterion == "L2":
                d, good = solve_l2(AK, a)
            elif criterion == "S":
                d, good = optimal_s(AK, a)
            else:
                d, act, sign, good = solve_minmax(AK, a)
                d = np.where(good[:, None], d, 1.0)
                good &= certify_minmax(AK, a, act, sign)
            d, e, good, f, last = normalised(A, a, d, good, ii)
            dd = np.zeros((ks.shape[0], K + 2))
            dd[:, 2 : p + 2] = d
            done = (d, e, good, f, last, knot_hermite(tk, j0, dd, frame))
        d, e, good, f, last, kn = done
        ok[ks], r_lo[ks], W[ks], k_lo[ks], cut_lo[ks], cut_hi[ks] = good, lo, d, j0, f, p - 1 - last
        eff[ks], dknot[ks] = e, kn
    for arr in (ok, r_lo, W, k_lo, eff, dknot, cut_lo, cut_hi):
        arr.setflags(write=False)
    return WeightTable(ok, r_lo, W, k_lo, eff, dknot, cut_lo, cut_hi, k_first)
