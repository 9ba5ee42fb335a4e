"""The maps of the one-knot local patches (paper 3.1, 3.2; math.md §2) of many knots at once, vectorised.

What :func:`.patches._patch_map`, :func:`.patches._fused_patch_map` and :func:`.patches._end_matrix`
compute one knot (segment) at a time, for every interior knot: the linear map L from the patch data
``z = [left (w), position, right (w)]`` [SI] to the coefficients of the two new segments, the time scale c
[rad/s] of a trigonometric patch, the fused map L2 from the stored base rows around the knot, and the end
matrices of every segment.  The formulas are those of :func:`.quintic.quintic_patch` and
:func:`.patches._trig_patch` (gain of :func:`splineopt.splines.trig_jerk.gain_matrix`) with N = 2 segments.

Knots whose trigonometric patch would be ill-conditioned (:func:`splineopt.splines.trig.check_conditioning`
would warn or refuse) are flagged ``ok = False``: the per-knot path then warns or raises as before.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..splines.algebraic import hermite_weights
from ..splines.trig import THETA_WARN_HIGH, THETA_WARN_LOW, _transfer_batch
from ..splines.trig import evaluate as trig_evaluate
from ..splines.trig_jerk import _q_batch

__all__ = ["PatchTable", "patch_table", "end_matrices"]

#: Knots per block of the batched builds (bounds temporary memory).
BLOCK = 4096


@dataclass(frozen=True)
class PatchTable:
    """The one-knot patch maps of every interior knot ``2 <= k <= n-2`` for one (kind, order).

    Attributes
    ----------
    ok : ndarray of bool, shape (n+1,)
        The knot's maps are in the table.
    L : ndarray, shape (n+1, 2P, 2w+1)
        Patch data -> new coefficients of segments k-1 and k (P per segment; w = 3 for quintic patches, the
        order for trigonometric ones).
    c : ndarray, shape (n+1,)
        Time scale of the new trigonometric segments [rad/s] (0 for quintic patches).
    L2 : ndarray, shape (n+1, 2P, R)
        Stored base rows around knot k -> new coefficients (the fused map; R = 10 knot-data rows of knots
        k-2..k+2 for Hermite bases, 4 x 2m segment rows k-2..k+1 for trigonometric ones).
    lx : ndarray, shape (n+1, 2P, 1)
        The column of the knot's own displacement.
    k_first : int
        Knots before this one were not computed (``ok`` False there).
    """

    ok: np.ndarray
    L: np.ndarray
    c: np.ndarray
    L2: np.ndarray
    lx: np.ndarray
    k_first: int = 0


def _quintic_maps(h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`.quintic._quintic_maps` for every h (B,) [s]: T (B, 6, 6) and Q (B, 6, 6)."""
    B = h.shape[0]
    V = np.zeros((B, 6, 6))
    for nu in range(3):
        V[:, nu, nu] = math.factorial(nu)
        for p in range(nu, 6):
            V[:, 3 + nu, p] = math.perm(p, nu) * h ** (p - nu)
    T = np.linalg.inv(V)
    G = np.zeros((B, 6, 6))
    for p in range(3, 6):
        for r in range(3, 6):
            e = p + r - 5
            G[:, p, r] = math.perm(p, 3) * math.perm(r, 3) * h**e / e
    Q = np.swapaxes(T, 1, 2) @ G @ T
    return T, Q


def _quintic_L(h1: np.ndarray, h2: np.ndarray) -> np.ndarray:
    """L (B, 12, 7) of the two-segment quintic patch (:func:`.quintic.quintic_patch`, N = 2)."""
    B = h1.shape[0]
    nz = 7
    eye = np.eye(nz)
    D = np.zeros((B, 3, 3, nz))
    D[:, 0] = eye[:3]
    D[:, 2] = eye[4:7]
    D[:, 1, 0] = eye[3]
    (T0, Q0), (T1, Q1) = _quintic_maps(h1), _quintic_maps(h2)
    H = np.zeros((B, 2, 2))
    g = np.zeros((B, 2, nz))
    for Q, s, free in ((Q0, 0, ((4, 0), (5, 1))), (Q1, 1, ((1, 0), (2, 1)))):
        w_fixed = np.concatenate([D[:, s], D[:, s + 1]], axis=1)  # (B, 6, nz)
        for li, gi in free:
            g[:, gi] += np.einsum("bj,bjz->bz", Q[:, li], w_fixed)
            for lj, gj in free:
                H[:, gi, gj] += Q[:, li, lj]
    x = np.linalg.solve(H, -g)
    D[:, 1, 1] = x[:, 0]
    D[:, 1, 2] = x[:, 1]
    out = [T @ np.concatenate([D[:, s], D[:, s + 1]], axis=1) for s, T in ((0, T0), (1, T1))]
    return np.stack(out, axis=1).reshape(B, 12, nz)


def _trig_L(m: int, thetas: np.ndarray, c: np.ndarray) -> np.ndarray:
    """L (B, 4m, 2m+1) of the two-segment trigonometric patch of order m (:func:`.patches._trig_patch`,
    gain of :func:`splineopt.splines.trig_jerk.gain_matrix`), thetas (B, 2) [rad], c (B,) [rad/s]."""
    B = thetas.shape[0]
    nz = 2 * m + 1
    eye = np.eye(nz)
    scale = c[:, None, None] ** -np.arange(m)[None, :, None]  # SI -> normalised derivatives
    dl = eye[None, :m] * scale
    dr = eye[None, m + 1 :] * scale
    inner = np.broadcast_to(eye[m], (B, nz))
    Q = _q_batch(m, thetas.reshape(-1)).reshape(B, 2, 2 * m, 2 * m)
    Qt = np.zeros((B, 3 * m, 3 * m))
    Qt[:, : 2 * m, : 2 * m] += Q[:, 0]
    Qt[:, m:, m:] += Q[:, 1]
    free = [m + r for r in range(1, m)]
    fixed = list(range(m)) + [m] + [2 * m + r for r in range(m)]
    K = -np.linalg.solve(Qt[:, free][:, :, free], Qt[:, free][:, :, fixed])  # (B, m-1, 2m+1)
    z = np.concatenate([dl, inner[:, None], dr], axis=1)  # (B, 2m+1, nz)
    x = K @ z  # (B, m-1, nz)
    D = np.stack([dl, np.concatenate([inner[:, None], x], axis=1), dr], axis=1)  # (B, 3, m, nz)
    T = _transfer_batch(m, thetas.reshape(-1)).reshape(B, 2, 2 * m, 2 * m)
    out = [T[:, s, :, :m] @ D[:, s] + T[:, s, :, m:] @ D[:, s + 1] for s in range(2)]
    return np.stack(out, axis=1).reshape(B, 4 * m, nz)


def end_matrices(times: np.ndarray, m_base: int, scale: float, segs: np.ndarray, at_right: bool,
                 w: int) -> np.ndarray:
    """:func:`.patches._end_matrix` of segments ``segs`` (B,): the maps (B, w, P) from a segment's base row
    to its derivatives 0..w-1 [SI] at its left or right end (Hermite knot data for ``m_base == 0``, else
    order-m_base trigonometric coefficients at time scale ``scale`` [rad/s])."""
    h = times[segs + 1] - times[segs]
    if m_base:
        m, c = m_base, scale
        s = 0.5 * c * h * (1.0 if at_right else -1.0)
        eye = np.eye(2 * m)[None]
        zero = np.zeros(segs.shape[0], dtype=int)
        return np.stack([trig_evaluate(m, eye, s, nu, seg=zero) * c**nu for nu in range(w)], axis=1)
    s = 1.0 if at_right else 0.0
    return np.stack([np.stack(np.broadcast_arrays(*hermite_weights(s, h, nu)), axis=-1) for nu in range(w)],
                    axis=1)


def patch_table(times: np.ndarray, kind: str, order: int, m_base: int, scale: float, *,
                k_first: int = 0) -> PatchTable:
    """The one-knot patch maps of every interior knot ``max(2, k_first) <= k <= n-2`` at once; O(n).

    ``kind`` is ``"quintic"`` or ``"trig"`` (of ``order`` 3 or 4); ``m_base``/``scale`` describe the base
    pieces (0 for Hermite knot data, else the trigonometric order and its time scale [rad/s]).
    """
    n = times.shape[0] - 1
    w = 3 if kind == "quintic" else order
    nz = 2 * w + 1
    P = 6 if kind == "quintic" else 2 * order
    R = 10 if m_base == 0 else 8 * m_base
    N = n + 1
    ok = np.zeros(N, dtype=bool)
    L = np.zeros((N, 2 * P, nz))
    c_all = np.zeros(N)
    L2 = np.zeros((N, 2 * P, R))
    ks_all = np.arange(max(2, k_first), n - 1)
    for s0 in range(0, ks_all.shape[0], BLOCK):
        ks = ks_all[s0 : s0 + BLOCK]
        B = ks.shape[0]
        h1 = times[ks] - times[ks - 1]
        h2 = times[ks + 1] - times[ks]
        good = np.ones(B, dtype=bool)
        if kind == "quintic":
            Lb = _quintic_L(h1, h2)
            c = np.zeros(B)
        else:
            if m_base == 0:  # a trig patch on Hermite pieces: its own time scale, eq. 6 on the patch
                c = 2 * math.pi / (order * (times[ks + 1] - times[ks - 1]))
            else:
                c = np.full(B, scale)
            thetas = np.stack([c * h1, c * h2], axis=1)
            good &= np.all((thetas >= THETA_WARN_LOW[order]) & (thetas <= THETA_WARN_HIGH[order]), axis=1)
            Lb = _trig_L(order, np.where(good[:, None], thetas, math.pi / order), c)
        S = np.zeros((B, nz, R))
        if m_base == 0:  # rows: (y, v) of knots k-2 .. k+2
            S[:, :w, 0:4] = end_matrices(times, 0, 0.0, ks - 2, True, w)
            S[:, w, 4] = 1.0
            S[:, w + 1 :, 6:10] = end_matrices(times, 0, 0.0, ks + 1, False, w)
        else:  # rows: segments k-2 .. k+1, 2m coefficients each
            r = 2 * m_base
            S[:, :w, 0:r] = end_matrices(times, m_base, scale, ks - 2, True, w)
            S[:, w, 2 * r : 3 * r] = end_matrices(times, m_base, scale, ks, False, 1)[:, 0]
            S[:, w + 1 :, 3 * r : 4 * r] = end_matrices(times, m_base, scale, ks + 1, False, w)
        good &= np.all(np.isfinite(Lb), axis=(1, 2))
        ok[ks] = good
        L[ks] = Lb
        c_all[ks] = c
        L2[ks] = Lb @ S
    lx = L[:, :, w : w + 1].copy()
    for arr in (ok, L, c_all, L2, lx):
        arr.setflags(write=False)
    return PatchTable(ok, L, c_all, L2, lx, k_first)
