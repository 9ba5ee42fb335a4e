"""Quintic patch segments (paper 3.1): C² at every knot, with the free velocity and acceleration at the
interior knots minimising the integrated squared jerk."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["quintic_patch"]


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


def quintic_patch(h: np.ndarray, left: np.ndarray, inner: np.ndarray, right: np.ndarray) -> list[np.ndarray]:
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
