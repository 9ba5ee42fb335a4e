"""The rows of the planner's linearised QP from its arrays, compiled (numba): the clearance rows of the
witnesses and the limit rows of the limit times (:mod:`.linearise` describes both; these are its numpy
expressions written out, the same rows in the same order)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..geometry._gjk import gjk_warm, gjk_work
from ..geometry._query_kernels import _link_rows, _self_near
from ..geometry._sweep_driver import _PA, _RSUM

__all__ = ["clearance_rows", "limit_rows", "witness_rows", "warm_up"]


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


@njit(cache=True)
def witness_rows(Q, F, I, lay, PC, HP, elink, n_links, reach, Fs, Is, lays, within, phi, need, mflat, val0, phi0,
                 reach0, lower0, upper0, val1, phi1, reach1, lower1, upper1, val2, phi2, reach2, lower2, upper2,
                 safety, rho, trust, D, GR, codes, NEAR, counts):  # pragma: no cover
    """The planner's linearisation in one call: the obstacle rows of every witness configuration ``Q[i]``
    (:func:`splineopt.geometry._query_kernels.link_rows_many`, pieces placed at ``PC[i]`` / ``HP[i]``, into
    ``D``, ``GR``, ``codes``), the self pairs near each (:func:`~splineopt.geometry._query_kernels.self_near_many`
    with the self pairs' arrays ``Fs``, ``Is``, ``lays``, into ``NEAR``, ``counts``; ``NEAR`` with no column:
    none checked), and where every link of every witness is answered there and no self pair is near any
    witness, the rows themselves: :func:`clearance_rows`, then :func:`limit_rows` of the positions, velocities
    and accelerations (``val*`` with no row: that derivative has no limit), and with ``trust`` the trust
    region's box rows (the identity, bounds ``mflat - rho`` and ``mflat + rho``), stacked in that order (the
    clearance rows' upper bounds inf).  Returns ``(1, A, lo, hi)``; ``(0, ...)`` with empty arrays where the
    caller forms the rows from the filled arrays."""
    W = Q.shape[0]
    dof = Q.shape[1]
    warm = gjk_warm(lay[_RSUM, 1] * lay[_RSUM, 2])
    S = gjk_work()
    ready = True
    for i in range(W):
        codes[i] = _link_rows(Q[i], F, I, lay, PC[i], HP[i], elink, n_links, reach, D[i], GR[i], warm, S)
        if codes[i] != 1:
            ready = False
    if NEAR.shape[1]:
        warm_s = gjk_warm(lays[_PA, 1])
        S_s = gjk_work()
        for i in range(W):
            counts[i] = _self_near(Q[i], Fs, Is, lays, within, NEAR[i], warm_s, S_s)
            if counts[i] != 0:
                ready = False
    nv = phi.shape[1] * dof
    if not ready:
        return 0, np.zeros((0, nv)), np.zeros(0), np.zeros(0)
    Rc, lo_c = clearance_rows(D, GR, phi, reach, need, mflat)
    R0, l0, h0 = limit_rows(val0, phi0, reach0, lower0, upper0, mflat, safety)
    R1, l1, h1 = limit_rows(val1, phi1, reach1, lower1, upper1, mflat, safety)
    R2, l2, h2 = limit_rows(val2, phi2, reach2, lower2, upper2, mflat, safety)
    n_c = Rc.shape[0]
    n = n_c + R0.shape[0] + R1.shape[0] + R2.shape[0] + (nv if trust else 0)
    A = np.empty((n, nv))
    lo = np.empty(n)
    hi = np.empty(n)
    A[:n_c] = Rc
    lo[:n_c] = lo_c
    hi[:n_c] = np.inf
    at = n_c
    for R, lb, ub in ((R0, l0, h0), (R1, l1, h1), (R2, l2, h2)):
        m = R.shape[0]
        A[at:at + m] = R
        lo[at:at + m] = lb
        hi[at:at + m] = ub
        at += m
    if trust:
        A[at:] = 0.0
        for i in range(nv):
            A[at + i, i] = 1.0
            lo[at + i] = mflat[i] - rho
            hi[at + i] = mflat[i] + rho
    return 1, A, lo, hi


def warm_up() -> None:
    """Compile the kernels for the planner's argument types (numba's on-disk cache makes later processes load
    them)."""
    D = np.array([[0.01, np.inf]])
    GR = np.ones((1, 2, 2))
    phi = np.ones((1, 1))
    m = np.zeros(2)
    clearance_rows(D, GR, phi, 0.07, 0.025, m)
    limit_rows(np.zeros((1, 2)), phi, np.ones(1), -np.ones(2), np.ones(2), m, 1e-9)
    from ..geometry._sweep_driver import FLOATS, INTS

    lay = np.zeros((len(FLOATS) + len(INTS), 4), np.int64)
    F, I_ = np.zeros(16), np.zeros(0, np.int64)
    z2, z1 = np.zeros((0, 2)), np.zeros(0)
    witness_rows(np.zeros((0, 2)), F, I_, lay, np.zeros((0, 0, 3)), np.zeros((0, 0, 4, 4)), np.zeros(0, np.int64), 0,
                 0.07, F, I_, lay, 0.02, np.zeros((0, 1)), 0.025, m, z2, np.zeros((0, 1)), z1, np.zeros(2),
                 np.zeros(2), z2, np.zeros((0, 1)), z1, np.zeros(2), np.zeros(2), z2, np.zeros((0, 1)), z1,
                 np.zeros(2), np.zeros(2), 1e-5, 0.6, True, np.zeros((0, 1)), np.zeros((0, 1, 2)),
                 np.zeros(0, np.int64), np.zeros((0, 1), np.int64), np.zeros(0, np.int64))
