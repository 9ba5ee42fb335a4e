"""The rows of the planner's linearised QP from its arrays, compiled (numba): the clearance rows of the
witnesses and the limit rows of the limit times (:mod:`.linearise` describes both; these are its numpy
expressions written out, the same rows in the same order)."""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["clearance_rows", "limit_rows", "warm_up"]


@njit(cache=True)
def clearance_rows(D: np.ndarray, GR: np.ndarray, phi: np.ndarray, reach: float, need: float,
                   mflat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    """The rows of every (witness w, link l) pair with -inf < D[w, l] < ``reach`` [m], witness by witness and
    link by link: row[r * dof + j] = phi[w, r] GR[w, l, j] (the gradient of the clearance in the knot
    displacements x = vec(M)) and its lower bound ``need - D[w, l] + row . mflat``.  Returns (rows, lo)."""
    W, L = D.shape
    dof = GR.shape[2]
    k = phi.shape[1]
    n = 0
    for w in range(W):
        for li in range(L):
            if -np.inf < D[w, li] < reach:
                n += 1
    R = np.empty((n, k * dof))
    lo = np.empty(n)
    i = 0
    for w in range(W):
        for li in range(L):
            d = D[w, li]
            if not -np.inf < d < reach:
                continue
            s = 0.0
            for r in range(k):
                p = phi[w, r]
                for j in range(dof):
                    v = p * GR[w, li, j]
                    R[i, r * dof + j] = v
                    s += v * mflat[r * dof + j]
            lo[i] = need - d + s
            i += 1
    return R, lo


@njit(cache=True)
def limit_rows(val: np.ndarray, phi: np.ndarray, reach: np.ndarray, lower: np.ndarray, upper: np.ndarray,
               mflat: np.ndarray, safety: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover
    """The limit rows of one derivative: for each joint j with a finite limit, joint by joint, and each time
    t where the row can become active within the trust region (``val[t, j] - reach[t] <= lower[j]`` or
    ``val[t, j] + reach[t] >= upper[j]``), time by time: row[r * dof + j] = phi[t, r], base = val[t, j] -
    row . mflat, bounds ``lower[j] + safety - base`` and ``upper[j] - safety - base``.  Returns
    (rows, lo, hi)."""
    T, dof = val.shape
    k = phi.shape[1]
    n = 0
    for j in range(dof):
        if not (np.isfinite(lower[j]) or np.isfinite(upper[j])):
            continue
        for t in range(T):
            if val[t, j] - reach[t] <= lower[j] or val[t, j] + reach[t] >= upper[j]:
                n += 1
    R = np.zeros((n, k * dof))
    lo = np.empty(n)
    hi = np.empty(n)
    i = 0
    for j in range(dof):
        if not (np.isfinite(lower[j]) or np.isfinite(upper[j])):
            continue
        for t in range(T):
            if not (val[t, j] - reach[t] <= lower[j] or val[t, j] + reach[t] >= upper[j]):
                continue
            s = 0.0
            for r in range(k):
                R[i, r * dof + j] = phi[t, r]
                s += phi[t, r] * mflat[r * dof + j]
            base = val[t, j] - s
            lo[i] = lower[j] + safety - base
            hi[i] = upper[j] - safety - base
            i += 1
    return R, lo, hi


def warm_up() -> None:
    """Compile the kernels for the planner's argument types (numba's on-disk cache makes later processes load
    them)."""
    D = np.array([[0.01, np.inf]])
    GR = np.ones((1, 2, 2))
    phi = np.ones((1, 1))
    m = np.zeros(2)
    clearance_rows(D, GR, phi, 0.07, 0.025, m)
    limit_rows(np.zeros((1, 2)), phi, np.ones(1), -np.ones(2), np.ones(2), m, 1e-9)
