"""A dense dual active-set QP solver (numba) for the planner's small problems.

Solves min ½xᵀPx + qᵀx subject to cᵢᵀx ≥ bᵢ (i = 1..m) for a symmetric positive definite P (n ≤ a few
dozen variables) with the dual method of Goldfarb and Idnani (Math. Programming 27, 1983): it starts at the
unconstrained minimum and adds the most violated constraint at each step, dropping those whose multiplier
would turn negative, so that the iterate is always the exact minimum over its active set.  The active set's
QR factorisation in the metric of P is recomputed at each step (cheap at these sizes, and free of the
round-off an updated factorisation accumulates).

Answers (the first element of :func:`solve_kernel`'s result):

- ``SOLVED``: x is optimal, every constraint holds to ``tol`` and the multipliers are non-negative;
- ``INFEASIBLE``: a Farkas certificate was found and checked: multipliers y ≥ 0 with ‖Σ yᵢcᵢ‖ small and
  Σ yᵢbᵢ clearly positive, so no x satisfies the constraints;
- ``UNDECIDED``: P is not numerically positive definite, the iteration cap was reached, or an infeasibility
  certificate was too weak to trust; the caller solves the problem another way.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["SOLVED", "INFEASIBLE", "UNDECIDED", "UNUSABLE", "qp_kernel", "solve_kernel", "warm_up"]

#: answers; UNUSABLE: non-finite data or a zero row that cannot hold (the caller words it)
SOLVED, INFEASIBLE, UNDECIDED, UNUSABLE = 0, 1, 2, 3


@njit(cache=True)
def _cholesky_inverse_factor(P: np.ndarray, J: np.ndarray) -> bool:
    """J = L⁻ᵀ for P = LLᵀ (so JᵀPJ = I, P⁻¹ = JJᵀ); False where P is not numerically positive definite."""
    n = P.shape[0]
    L = np.zeros((n, n))
    scale = 0.0
    for i in range(n):
        scale = max(scale, abs(P[i, i]))
    for j in range(n):
        s = P[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 1e-14 * scale:
            return False
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = P[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    # J = L^{-T}: solve Lᵀ J = I column by column (J upper triangular)
    for c in range(n):
        for i in range(n - 1, -1, -1):
            s = 1.0 if i == c else 0.0
            for k in range(i + 1, n):
                s -= L[k, i] * J[k, c]
            J[i, c] = s / L[i, i]
    return True


@njit(cache=True)
def _directions(J: np.ndarray, C: np.ndarray, active: np.ndarray, na: int, p: int, z: np.ndarray,
                r: np.ndarray, D: np.ndarray, R: np.ndarray, V: np.ndarray, d: np.ndarray) -> float:
    """The primal step direction z = J Q₂Q₂ᵀ Jᵀcₚ and the dual one r = R⁻¹Q₁ᵀJᵀcₚ, where Jᵀ C_active = Q₁R
    (Householder QR of the active normals in the metric of P); returns cₚᵀP⁻¹cₚ = ‖Jᵀcₚ‖²."""
    n = J.shape[0]
    dd = 0.0
    for i in range(n):  # d = Jᵀ c_p
        s = 0.0
        for k in range(n):
            s += J[k, i] * C[p, k]
        d[i] = s
        dd += s * s
    for a in range(na):  # D = Jᵀ C_active (n, na)
        row = active[a]
        for i in range(n):
            s = 0.0
            for k in range(n):
                s += J[k, i] * C[row, k]
            D[i, a] = s
    # Householder QR of D, applying the reflections to d as they are formed (so d becomes Qᵀd)
    for a in range(na):
        norm = 0.0
        for i in range(a, n):
            norm += D[i, a] * D[i, a]
        norm = math.sqrt(norm)
        alpha = -norm if D[a, a] >= 0.0 else norm
        for i in range(n):
            V[i, a] = 0.0
        for i in range(a, n):
            V[i, a] = D[i, a]
        V[a, a] -= alpha
        vv = 0.0
        for i in range(a, n):
            vv += V[i, a] * V[i, a]
        if vv > 0.0:
            for c in range(a, na):
                s = 0.0
                for i in range(a, n):
                    s += V[i, a] * D[i, c]
                f = 2.0 * s / vv
                for i in range(a, n):
                    D[i, c] -= f * V[i, a]
            s = 0.0
            for i in range(a, n):
                s += V[i, a] * d[i]
            f = 2.0 * s / vv
            for i in range(a, n):
                d[i] -= f * V[i, a]
        for c in range(na):
            R[a, c] = D[a, c] if c >= a else 0.0
    # r = R⁻¹ (Qᵀd)[:na]
    for a in range(na - 1, -1, -1):
        s = d[a]
        for c in range(a + 1, na):
            s -= R[a, c] * r[c]
        r[a] = s / R[a, a]
    # z = J Q [0; (Qᵀd)[na:]]: undo the reflections on the trailing part
    w = np.zeros(n)
    for i in range(na, n):
        w[i] = d[i]
    for a in range(na - 1, -1, -1):
        vv = 0.0
        s = 0.0
        for i in range(a, n):
            vv += V[i, a] * V[i, a]
            s += V[i, a] * w[i]
        if vv > 0.0:
            f = 2.0 * s / vv
            for i in range(a, n):
                w[i] -= f * V[i, a]
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += J[i, k] * w[k]
        z[i] = s
    return dd


@njit(cache=True)
def solve_kernel(P: np.ndarray, q: np.ndarray, C: np.ndarray, b: np.ndarray, tol: float, max_iter: int,
                 xbound: float, x: np.ndarray) -> tuple[int, int]:
    """min ½xᵀPx + qᵀx s.t. C x ≥ b (rows of C of unit norm); writes x; returns ``(answer, iterations)``.

    ``tol``: the violation a constraint may keep in a SOLVED answer; ``xbound``: a bound of ‖x‖ over the
    feasible set (``inf`` if none is known), which an infeasibility certificate needs unless exact."""
    n = P.shape[0]
    m = C.shape[0]
    J = np.zeros((n, n))
    if not _cholesky_inverse_factor(P, J):
        return UNDECIDED, 0
    # unconstrained minimum x = -P⁻¹q = -J Jᵀ q
    t = np.zeros(n)
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += J[k, i] * q[k]
        t[i] = s
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += J[i, k] * t[k]
        x[i] = -s
    active = np.zeros(n, dtype=np.int64)
    u = np.zeros(n + 1)
    na = 0
    z, r = np.zeros(n), np.zeros(n)
    D, R, V, d = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)), np.zeros(n)
    is_active = np.zeros(m, dtype=np.bool_)
    it = 0
    while True:
        # the most violated constraint
        p = -1
        worst = -tol
        for i in range(m):
            if is_active[i]:
                continue
            s = -b[i]
            for k in range(n):
                s += C[i, k] * x[k]
            if s < worst:
                worst, p = s, i
        if p < 0:
            return SOLVED, it
        s_p = worst
        u_p = 0.0
        while True:
            it += 1
            if it > max_iter:
                return UNDECIDED, it
            dd = _directions(J, C, active, na, p, z, r, D, R, V, d)
            # partial step: the first active multiplier to reach zero
            t1 = math.inf
            drop = -1
            for a in range(na):
                if r[a] > 1e-10 and u[a] / r[a] < t1:
                    t1, drop = u[a] / r[a], a
            zc = 0.0
            for k in range(n):
                zc += z[k] * C[p, k]
            # full step (c_p becomes active) unless c_p lies in the active normals' span (relative test)
            t2 = -s_p / zc if zc > 1e-10 * dd else math.inf
            step = min(t1, t2)
            if step == math.inf:
                return _infeasible(C, b, active, na, p, r, tol, xbound), it
            if t2 < math.inf:
                for k in range(n):
                    x[k] += step * z[k]
                s_p += step * zc
            for a in range(na):
                u[a] -= step * r[a]
            u_p += step
            if step == t2:  # c_p joins the active set
                active[na] = p
                u[na] = u_p
                na += 1
                is_active[p] = True
                break
            # drop the blocking constraint and go on with the same c_p
            is_active[active[drop]] = False
            for a in range(drop, na - 1):
                active[a] = active[a + 1]
                u[a] = u[a + 1]
            na -= 1


@njit(cache=True)
def _infeasible(C: np.ndarray, b: np.ndarray, active: np.ndarray, na: int, p: int, r: np.ndarray,
                tol: float, xbound: float) -> int:
    """Check the Farkas certificate y = (max(-r, 0) on the active set, 1 on c_p): every x with C x ≥ b - tol
    has Σ yᵢcᵢᵀx ≥ Σ yᵢbᵢ - tol Σ yᵢ, while |Σ yᵢcᵢᵀx| ≤ ‖Σ yᵢcᵢ‖ ‖x‖; so where the first exceeds
    ‖Σ yᵢcᵢ‖ ``xbound`` no x with ‖x‖ ≤ ``xbound`` satisfies the constraints even relaxed by ``tol``."""
    n = C.shape[1]
    res = np.zeros(n)
    yb = b[p]
    ysum = 1.0
    for k in range(n):
        res[k] = C[p, k]
    for a in range(na):
        y = -r[a]
        if y < 0.0:
            y = 0.0
        ysum += y
        yb += y * b[active[a]]
        for k in range(n):
            res[k] += y * C[active[a], k]
    rn = 0.0
    for k in range(n):
        rn += res[k] * res[k]
    rn = math.sqrt(rn)
    slack = yb - tol * ysum
    if slack > 0.0 and (rn == 0.0 or slack > rn * xbound):
        return INFEASIBLE
    return UNDECIDED


@njit(cache=True)
def qp_kernel(P: np.ndarray, q: np.ndarray, A: np.ndarray, lo: np.ndarray, hi: np.ndarray, tol: float,
              x: np.ndarray) -> tuple[int, int]:
    """min ½xᵀPx + qᵀx s.t. lo ≤ Ax ≤ hi (infinite sides absent): every row scaled to unit norm, zero rows
    dropped where they hold, each finite side one constraint of :func:`solve_kernel`, and a bound of ‖x‖
    from the rows of one non-zero entry with both sides finite (a box).  Writes x; returns
    ``(answer, iterations)``."""
    n = P.shape[0]
    m = A.shape[0]
    for i in range(n):
        if not math.isfinite(q[i]):
            return UNUSABLE, 0
        for k in range(n):
            if not math.isfinite(P[i, k]):
                return UNUSABLE, 0
    C = np.empty((2 * m, n))
    b = np.empty(2 * m)
    box = np.full(n, math.inf)
    nc = 0
    for i in range(m):
        norm = 0.0
        nz = 0
        last = 0
        for k in range(n):
            v = A[i, k]
            if not math.isfinite(v):
                return UNUSABLE, 0
            norm += v * v
            if v != 0.0:
                nz += 1
                last = k
        norm = math.sqrt(norm)
        if math.isnan(lo[i]) or math.isnan(hi[i]):
            return UNUSABLE, 0
        if norm <= 1e-12:
            if lo[i] > 1e-12 or hi[i] < -1e-12:
                return UNUSABLE, 0
            continue
        a, c = lo[i] / norm, hi[i] / norm
        if a > -math.inf:
            for k in range(n):
                C[nc, k] = A[i, k] / norm
            b[nc] = a
            nc += 1
        if c < math.inf:
            for k in range(n):
                C[nc, k] = -A[i, k] / norm
            b[nc] = -c
            nc += 1
        if nz == 1 and a > -math.inf and c < math.inf:
            reach = max(abs(a), abs(c))
            if reach < box[last]:
                box[last] = reach
    xbound = 0.0
    for k in range(n):
        xbound += box[k] * box[k]
    xbound = math.sqrt(xbound)
    return solve_kernel(P, q, C[:nc], b[:nc], tol, 10 * (nc + n) + 100, xbound, x)


def warm_up() -> None:
    """Compile the kernel (numba's on-disk cache makes later processes load it)."""
    P = np.eye(2)
    C = np.array([[1.0, 0.0], [0.0, 1.0]])
    x = np.zeros(2)
    qp_kernel(P, np.zeros(2), C, np.array([1.0, -1.0]), np.array([2.0, np.inf]), 1e-9, x)
