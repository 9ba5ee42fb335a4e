"""Compiled loop (numba) of the S-optimal B-spline corrections of many local problems at once (math.md §4).

One call settles a batch of *items*: knot ``i``, its admissible control rows ``lo..hi`` and the interior knots
``k0 .. k0 + K - 1`` those rows touch.  Per item it computes what :mod:`.bspline_batch` and
:func:`.bspline_optimal.optimal_corrections` compute with numpy, the same steps in the same order:

* the local collocation matrix from the interior knot values (``A[jj, c] = N_{lo+c}(t_{k0+jj})``), the row
  ``a`` of knot i and the others ``AK`` (q = K - 1 rows);
* the optimal row changes δ of min Σ|AK δ| s.t. a·δ = 1: ``1 / a`` for one row; the Hölder vertex of
  :func:`.bspline_optimal._square_s` when AK is square; else the likely vertex (the outermost effects non-zero)
  first, then every vertex (each (p − 1)-subset Z of zero effects, ``[AK_Z; a] δ = e_p``, in the order of
  :func:`itertools.combinations`) and the smallest objective;
* the exact dual certificate of :func:`.bspline_batch.certify_s` (|μ| <= 1 + ``dual_tol``): an item whose
  vertex it does not prove optimal is reported unsettled (the caller's numpy/LP path answers it);
* the normalisation of :func:`.bspline_batch.normalised` (zero weights dropped as a run at either end only,
  e_i = 1) and the change of the Hermite knot data (:func:`.bspline_batch.knot_hermite`, from the knot
  frame) at the knots ``max(lo - 2, 0) .. min(hi, n)``.

Every small system is solved by Gaussian elimination with partial pivoting and trusted as
:func:`.bspline_batch._solve` trusts LAPACK's answer: finite, residual <= 1e-12 (1 + max|M| max|x|).  Imported
lazily (:func:`splineopt.modify.bspline_compiled.use_compiled_corrections`), never by ``import splineopt``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["s_items_kernel", "tables_kernel", "knot_data_kernel", "warm_up"]


@njit(cache=True)
def _solve(M, rhs, m, x, work):  # pragma: no cover
    """Solve ``M[:m, :m] x = rhs[:m]`` into ``x[:m]`` (partial pivoting on a copy in ``work``); returns
    whether the answer is trustworthy (finite, small residual); ``x`` is NaN where the matrix is singular."""
    for r in range(m):
        for c in range(m):
            work[r, c] = M[r, c]
        work[r, m] = rhs[r]
    for c in range(m):
        piv = c
        big = abs(work[c, c])
        for r in range(c + 1, m):
            v = abs(work[r, c])
            if v > big:
                big = v
                piv = r
        if big == 0.0 or not math.isfinite(big):
            for r in range(m):
                x[r] = np.nan
            return False
        if piv != c:
            for cc in range(m + 1):
                tmp = work[c, cc]
                work[c, cc] = work[piv, cc]
                work[piv, cc] = tmp
        inv = work[c, c]
        for r in range(c + 1, m):
            f = work[r, c] / inv
            if f != 0.0:
                for cc in range(c + 1, m + 1):
                    work[r, cc] -= f * work[c, cc]
    for r in range(m - 1, -1, -1):
        s = work[r, m]
        for cc in range(r + 1, m):
            s -= work[r, cc] * x[cc]
        x[r] = s / work[r, r]
    mmax = 0.0
    xmax = 0.0
    for r in range(m):
        if not math.isfinite(x[r]):
            return False
        xmax = max(xmax, abs(x[r]))
    res = 0.0
    for r in range(m):
        s = 0.0
        for c in range(m):
            s += M[r, c] * x[c]
            mmax = max(mmax, abs(M[r, c]))
        res = max(res, abs(s - rhs[r]))
    return res <= 1e-12 * (1.0 + mmax * xmax)


@njit(cache=True)
def _vertex(AK, a, q, p, zero, d, M, rhs, work):  # pragma: no cover
    """The vertex of min Σ|AK δ| s.t. a·δ = 1 whose zero effects are the rows ``zero[:p-1]`` of AK, into
    ``d``; returns whether its system solved."""
    for r in range(p - 1):
        for c in range(p):
            M[r, c] = AK[zero[r], c]
        rhs[r] = 0.0
    for c in range(p):
        M[p - 1, c] = a[c]
    rhs[p - 1] = 1.0
    return _solve(M, rhs, p, d, work)


@njit(cache=True)
def _objective(AK, q, p, d):  # pragma: no cover
    s = 0.0
    for k in range(q):
        e = 0.0
        for c in range(p):
            e += AK[k, c] * d[c]
        s += abs(e)
    return s


@njit(cache=True)
def _certified(AK, a, q, p, zero, d, dual_tol, M, rhs, sol, work, inz):  # pragma: no cover
    """The dual certificate of :func:`.bspline_batch.certify_s`: δ with zero set ``zero[:p-1]`` is optimal
    iff the multipliers μ of ``Σ_Z μ_k AK_k - λ a = -Σ_{k not in Z} sign(e_k) AK_k`` have |μ| <= 1."""
    for k in range(q):
        inz[k] = True
    for r in range(p - 1):
        inz[zero[r]] = False
    for c in range(p):
        rhs[c] = 0.0
    for k in range(q):
        if inz[k]:
            e = 0.0
            for c in range(p):
                e += AK[k, c] * d[c]
            sg = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
            if sg != 0.0:
                for c in range(p):
                    rhs[c] -= sg * AK[k, c]
    for c in range(p):
        for r in range(p - 1):
            M[c, r] = AK[zero[r], c]
        M[c, p - 1] = -a[c]
    if not _solve(M, rhs, p, sol, work):
        return False
    mu = 0.0
    for r in range(p - 1):
        mu = max(mu, abs(sol[r]))
    return mu <= 1.0 + dual_tol


@njit(cache=True)
def _optimal(AK, a, q, p, guess, square, dual_tol, d, zero, best_zero, cand, M, rhs, sol, work, inz
             ):  # pragma: no cover
    """The certified S-optimal δ of one local problem into ``d[:p]``; returns whether it is certified."""
    if p == 1:
        d[0] = 1.0 / a[0]
        return True
    if q <= p - 1:
        return False
    if square:  # q == p: the Hölder vertex, e = e_k / c_k at the largest |c_k| of c = AK^-T a (the last of equal)
        for r in range(p):
            for c in range(p):
                M[r, c] = AK[c, r]
            rhs[r] = a[r]
        if not _solve(M, rhs, p, sol, work):
            return False
        kbest = -1
        mag = -1.0
        for k in range(p):
            if abs(sol[k]) >= mag:
                mag = abs(sol[k])
                kbest = k
        if not mag > 0.0:
            return False
        for r in range(p):
            for c in range(p):
                M[r, c] = AK[r, c]
            rhs[r] = 0.0
        rhs[kbest] = 1.0 / sol[kbest]
        if not _solve(M, rhs, p, d, work):
            return False
        j = 0
        for k in range(p):
            if k != kbest:
                zero[j] = k
                j += 1
        return _certified(AK, a, q, p, zero, d, dual_tol, M, rhs, sol, work, inz)
    if guess:  # the outermost effects non-zero: zero set = rows 1 .. p-1 of AK
        for r in range(p - 1):
            zero[r] = r + 1
        if _vertex(AK, a, q, p, zero, d, M, rhs, work):
            if _certified(AK, a, q, p, zero, d, dual_tol, M, rhs, sol, work, inz):
                return True
    # every vertex, in the order of itertools.combinations(range(q), p - 1); the first smallest objective
    m = p - 1
    for r in range(m):
        zero[r] = r
    best = np.inf
    found = False
    while True:
        if _vertex(AK, a, q, p, zero, cand, M, rhs, work):
            obj = _objective(AK, q, p, cand)
            if obj < best:
                best = obj
                found = True
                for c in range(p):
                    d[c] = cand[c]
                for r in range(m):
                    best_zero[r] = zero[r]
        # the next combination
        r = m - 1
        while r >= 0 and zero[r] == r + q - m:
            r -= 1
        if r < 0:
            break
        zero[r] += 1
        for j in range(r + 1, m):
            zero[j] = zero[j - 1] + 1
    if not found or not math.isfinite(best):
        return False
    for r in range(m):
        zero[r] = best_zero[r]
    return _certified(AK, a, q, p, zero, d, dual_tol, M, rhs, sol, work, inz)


@njit(cache=True)
def _settle(V, frame, n, i, lo, hi, k0, kk, guess, square, dual_tol, zero_rtol, interp_tol, w_out, e_out, dk_out,
            A, AK, a, d, cand, M, rhs, sol, work, zero, best_zero, inz, dd):  # pragma: no cover
    """One item of :func:`s_items_kernel` into the rows ``w_out``, ``e_out``, ``dk_out``; returns ``(settled,
    first, last)``."""
    p = hi - lo + 1
    q = kk - 1
    ii = i - k0
    for jj in range(kk):
        j = k0 + jj
        for c in range(p):
            off = lo + c - j
            A[jj, c] = V[j, off] if 0 <= off <= 2 else 0.0
    r = 0
    for jj in range(kk):
        if jj == ii:
            for c in range(p):
                a[c] = A[jj, c]
        else:
            for c in range(p):
                AK[r, c] = A[jj, c]
            r += 1
    for c in range(w_out.shape[0]):
        w_out[c] = 0.0
    for c in range(e_out.shape[0]):
        e_out[c] = 0.0
    ok = _optimal(AK, a, q, p, guess, square, dual_tol, d, zero, best_zero, cand, M, rhs, sol, work, inz)
    if not ok:
        for c in range(p):
            d[c] = 1.0
    # normalised: zero weights only as a run at either end, e_i = 1
    amax = 0.0
    for c in range(p):
        amax = max(amax, abs(d[c]))
    f = -1
    lst = -1
    for c in range(p):
        if abs(d[c]) > zero_rtol * amax:
            if f < 0:
                f = c
            lst = c
    if f < 0:
        f = 0
        lst = p - 1
        ok = False
    for c in range(p):
        nz = abs(d[c]) > zero_rtol * amax
        if nz != (f <= c <= lst):
            ok = False
        if not nz:
            d[c] = 0.0
    s = 0.0
    for c in range(p):
        s += a[c] * d[c]
    for c in range(p):
        d[c] = d[c] / s
        w_out[c] = d[c]
    for jj in range(kk):
        e = 0.0
        for c in range(p):
            e += A[jj, c] * d[c]
        e_out[jj] = e
        if not math.isfinite(e):
            ok = False
    if not abs(e_out[ii] - 1.0) <= interp_tol:
        ok = False
    e_out[ii] = 1.0
    # the knot data's change at knots u0 .. u1 from the row changes of rows u0 .. u1 + 2
    u0 = max(lo - 2, 0)
    u1 = min(hi, n)
    for r in range(u1 - u0 + 3):
        row = u0 + r
        dd[r] = d[row - lo] if lo <= row <= hi else 0.0
    for r in range(dk_out.shape[0]):
        dk_out[r, 0] = 0.0
        dk_out[r, 1] = 0.0
    for r in range(u1 - u0 + 1):
        k = u0 + r
        d0 = dd[r]
        d1 = dd[r + 1]
        d2 = dd[r + 2]
        y = frame[0, k] * d0 + frame[1, k] * d1 + frame[2, k] * d2
        p1 = 3.0 * (d1 - d0) / frame[5, k] if frame[5, k] > 0.0 else 0.0
        p2 = 3.0 * (d2 - d1) / frame[6, k] if frame[6, k] > 0.0 else 0.0
        dk_out[r, 0] = y
        dk_out[r, 1] = frame[3, k] * p1 + frame[4, k] * p2
    return ok, f, lst


@njit(cache=True)
def _scratch(P, Q):  # pragma: no cover
    return (np.zeros((Q, P)), np.zeros((Q, P)), np.zeros(P), np.zeros(P), np.zeros(P), np.zeros((P, P)), np.zeros(P),
            np.zeros(P), np.zeros((P, P + 1)), np.zeros(P, np.int64), np.zeros(P, np.int64), np.zeros(Q, np.bool_),
            np.zeros(P + 4))


@njit(cache=True)
def s_items_kernel(V, frame, n, knot, lo, hi, k0, K, guess, square, dual_tol, zero_rtol, interp_tol,
                   W, E, DK, good, first, last):  # pragma: no cover
    """The S-optimal corrections of the items ``b``: knot ``knot[b]``, rows ``lo[b]..hi[b]``, touched interior
    knots ``k0[b] .. k0[b] + K[b] - 1``; ``guess[b]``: try the likely vertex first; ``square[b]``: AK is
    square (the Hölder vertex).  ``V`` (n+1, 3) is :func:`.bspline_batch.interior_knot_values`, ``frame``
    (7, n+1) :func:`.bspline_batch.knot_frame`.

    Writes per item: ``W[b, :p]`` the normalised weights of rows lo.. (zeros where dropped), ``E[b, :K]`` the
    effects on the touched knots (exactly 1 at the knot), ``DK[b, :m]`` the change (value, velocity) of the
    Hermite knot data at knots ``max(lo - 2, 0) .. min(hi, n)``, ``good[b]`` whether the vertex is certified
    and normalised, ``first[b]``/``last[b]`` the first and last non-zero weight."""
    A, AK, a, d, cand, M, rhs, sol, work, zero, best_zero, inz, dd = _scratch(W.shape[1], E.shape[1])
    for b in range(knot.shape[0]):
        ok, f, lst = _settle(V, frame, n, knot[b], lo[b], hi[b], k0[b], K[b], guess[b], square[b], dual_tol,
                             zero_rtol, interp_tol, W[b], E[b], DK[b], A, AK, a, d, cand, M, rhs, sol, work, zero,
                             best_zero, inz, dd)
        good[b] = ok
        first[b] = f
        last[b] = lst


@njit(cache=True)
def tables_kernel(V, frame, n, optimal, window, offsets, k_first, dual_tol, zero_rtol, interp_tol,
                  ok, r_lo, W, k_lo, eff, dknot, cut_lo, cut_hi):  # pragma: no cover
    """The weight tables (:class:`.bspline_batch.WeightTable`) of every row offset ``offsets[o]`` into row
    ``o`` of the stacked arrays (zeros where a knot is not generic): the S-optimal corrections of window
    ``window`` (``optimal``) or the one-point ones, at every generic knot ``>= k_first`` (the knots of
    :func:`.bspline_batch.generic_knots`), the likely vertex tried first."""
    P = W.shape[2]
    A, AK, a, d, cand, M, rhs, sol, work, zero, best_zero, inz, dd = _scratch(P, eff.shape[2])
    for o in range(offsets.shape[0]):
        first = 1 - window + offsets[o] if optimal else 1
        last = 1 + window if optimal else 1
        p = last - first + 1
        for k in range(max(max(3 - first, 1), k_first), n - last):
            lo = k + first
            good, f, lst = _settle(V, frame, n, k, lo, k + last, lo - 2, p + 2, True, False, dual_tol, zero_rtol,
                                   interp_tol, W[o, k], eff[o, k], dknot[o, k], A, AK, a, d, cand, M, rhs, sol,
                                   work, zero, best_zero, inz, dd)
            ok[o, k] = good
            r_lo[o, k] = lo
            k_lo[o, k] = lo - 2
            cut_lo[o, k] = f
            cut_hi[o, k] = p - 1 - lst


@njit(cache=True)
def knot_data_kernel(tk, V, frame):  # pragma: no cover
    """:func:`.bspline_batch.interior_knot_values` into ``V`` (n+1, 3) and :func:`.bspline_batch.knot_frame`
    into ``frame`` (7, n+1) of the extended knot vector ``tk`` (n+7,), by the same floating-point operations in
    the same order (the local Cox-de Boor recursion at t = t_k; :func:`splineopt.splines.algebraic.knot_basis`)."""
    n = tk.shape[0] - 7
    b = np.zeros(4)
    new = np.zeros(4)
    u = np.zeros(8)
    for c in range(3):
        V[0, c] = 0.0
        V[n, c] = 0.0
    for k in range(1, n):
        for j in range(8):
            u[j] = tk[k + j]
        t = u[3]
        b[0] = 1.0
        for p in range(1, 4):
            for m in range(p + 1):
                j = 3 - p + m
                v = 0.0
                if m >= 1:
                    v = (t - u[j]) / (u[j + p] - u[j]) * b[m - 1]
                if m <= p - 1:
                    x = (u[j + p + 1] - t) / (u[j + p + 1] - u[j + 1]) * b[m]
                    v = x if m == 0 else v + x
                new[m] = v
            for m in range(p + 1):
                b[m] = new[m]
        for c in range(3):
            V[k, c] = b[c]
    big = np.finfo(np.float64).max
    for k in range(n + 1):
        a_, b_, c_, e_, f_ = tk[k + 1], tk[k + 2], tk[k + 3], tk[k + 4], tk[k + 5]
        eb = e_ - b_
        n0 = 0.0
        n2 = 0.0
        wl = 1.0
        if e_ > c_:
            n0 = ((e_ - c_) * (e_ - c_)) / (eb * (e_ - a_))
        if c_ > b_:
            n2 = ((c_ - b_) * (c_ - b_)) / ((f_ - b_) * eb)
        if e_ > b_:
            wl = (e_ - c_) / eb
        if math.isnan(n0):
            n0 = 0.0
        elif math.isinf(n0):
            n0 = big if n0 > 0 else -big
        if math.isnan(n2):
            n2 = 0.0
        elif math.isinf(n2):
            n2 = big if n2 > 0 else -big
        frame[0, k] = n0
        frame[1, k] = 1.0 - n0 - n2
        frame[2, k] = n2
        frame[3, k] = wl
        frame[4, k] = 1.0 - wl
        frame[5, k] = tk[k + 4] - tk[k + 1]
        frame[6, k] = tk[k + 5] - tk[k + 2]


def warm_up() -> None:
    """Compile (or load from the cache) the kernel on a tiny input, with read-only and writable knot data."""
    for writable in (False, True):
        V = np.zeros((4, 3))
        V[1:3] = (1 / 6, 2 / 3, 1 / 6)
        frame = np.ones((7, 4))
        for x in (V, frame):
            x.setflags(write=writable)
        one = np.ones(1, np.int64)
        tk = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 3.0, 3.0, 3.0])
        tk.setflags(write=writable)
        knot_data_kernel(tk, np.zeros((4, 3)), np.zeros((7, 4)))
        s_items_kernel(V, frame, 3, one, 2 * one, 2 * one, one, 2 * one, np.ones(1, np.bool_), np.zeros(1, np.bool_),
                       1e-9, 1e-14, 1e-13, np.zeros((1, 1)), np.zeros((1, 2)), np.zeros((1, 3, 2)),
                       np.zeros(1, np.bool_), np.zeros(1, np.int64), np.zeros(1, np.int64))
        i2 = np.zeros((1, 4), np.int64)
        tables_kernel(V, frame, 3, True, 1, np.zeros(1, np.int64), 0, 1e-9, 1e-14, 1e-13, np.zeros((1, 4), np.bool_),
                      i2, np.zeros((1, 4, 3)), i2.copy(), np.zeros((1, 4, 5)), np.zeros((1, 4, 5, 2)), i2.copy(),
                      i2.copy())
