"""The maps of the local patches (paper 3.1, 3.2; math.md §2) of many knots at once, vectorised.

What :func:`.patches._patch_map`, :func:`.patches._fused_patch_map` and :func:`.patches._end_matrix`
compute one knot (segment) at a time, for every interior knot: the linear map L from the patch data
``z = [left (w), position, right (w)]`` [SI] to the coefficients of the two new segments, the time scale c
[rad/s] of a trigonometric patch, the fused map L2 from the stored base rows around the knot, and the end
matrices of every segment; and the maps of the patches over N > 2 segments (runs of nearby knots moved
together, :class:`RunTable`).  The formulas are those of :func:`.quintic.quintic_patch` and
:func:`.patches._trig_patch` (gain of :func:`splineopt.splines.trig_jerk.gain_matrix`).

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
from ..splines.trig_jerk import _gram_batch

__all__ = ["PatchTable", "patch_table", "RunTable", "run_table", "end_matrices", "segment_qt"]

#: Knots per block of the batched builds (bounds temporary memory).
BLOCK = 4096


@dataclass(frozen=True)
class PatchTable:
    """The one-knot patch maps of every interior knot ``1 <= k <= n-1`` for one (kind, order).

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
    fused : ndarray of bool, shape (n+1,)
        ``L2`` and ``lx`` hold the knot's fused map (``ok`` and ``2 <= k <= n-2``).
    k_first : int
        Knots before this one were not computed (``ok`` False there).
    """

    ok: np.ndarray
    L: np.ndarray
    c: np.ndarray
    L2: np.ndarray
    lx: np.ndarray
    fused: np.ndarray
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


def _quintic_L(h: np.ndarray) -> np.ndarray:
    """L (B, 6N, N+5) of the N-segment quintic patch (:func:`.quintic.quintic_patch`), h (B, N) [s]."""
    B, N = h.shape
    nz = N + 5
    eye = np.eye(nz)
    D = np.zeros((B, N + 1, 3, nz))
    D[:, 0] = eye[:3]
    D[:, N] = eye[N + 2 :]
    D[:, 1:N, 0] = eye[3 : N + 2]
    maps = [_quintic_maps(h[:, s]) for s in range(N)]
    nf = 2 * (N - 1)
    H = np.zeros((B, nf, nf))
    g = np.zeros((B, nf, nz))
    for s, (_, Q) in enumerate(maps):
        w_fixed = np.concatenate([D[:, s], D[:, s + 1]], axis=1)  # (B, 6, nz), unknown slots still zero
        free = []
        if s >= 1:
            free += [(1, 2 * (s - 1)), (2, 2 * (s - 1) + 1)]
        if s + 1 <= N - 1:
            free += [(4, 2 * s), (5, 2 * s + 1)]
        for li, gi in free:
            g[:, gi] += np.einsum("bj,bjz->bz", Q[:, li], w_fixed)
            for lj, gj in free:
                H[:, gi, gj] += Q[:, li, lj]
    x = np.linalg.solve(H, -g)
    D[:, 1:N, 1] = x[:, 0::2]
    D[:, 1:N, 2] = x[:, 1::2]
    out = [T @ np.concatenate([D[:, s], D[:, s + 1]], axis=1) for s, (T, _) in enumerate(maps)]
    return np.stack(out, axis=1).reshape(B, 6 * N, nz)


def _trig_L(m: int, thetas: np.ndarray, c: np.ndarray, QT: tuple | None = None) -> np.ndarray:
    """L (B, 2mN, 2m+N-1) of the N-segment trigonometric patch of order m (:func:`.patches._trig_patch`,
    gain of :func:`splineopt.splines.trig_jerk.gain_matrix`), thetas (B, N) [rad], c (B,) [rad/s].
    ``QT`` = (Q, T), each (B, N, 2m, 2m): the segments' jerk and transfer matrices if known already."""
    B, N = thetas.shape
    nz = 2 * m + N - 1
    eye = np.eye(nz)
    scale = c[:, None, None] ** -np.arange(m)[None, :, None]  # SI -> normalised derivatives
    dl = eye[None, :m] * scale
    dr = eye[None, m + N - 1 :] * scale
    inner = np.broadcast_to(eye[m : m + N - 1], (B, N - 1, nz))
    if QT is None:
        Q, T = _qt(m, thetas.reshape(-1))
        Q = Q.reshape(B, N, 2 * m, 2 * m)
        T = T.reshape(B, N, 2 * m, 2 * m)
    else:
        Q, T = QT
    size = (N + 1) * m
    Qt = np.zeros((B, size, size))
    for i in range(N):
        Qt[:, i * m : (i + 2) * m, i * m : (i + 2) * m] += Q[:, i]
    free = [i * m + r for i in range(1, N) for r in range(1, m)]
    fixed = list(range(m)) + [i * m for i in range(1, N)] + [N * m + r for r in range(m)]
    K = -np.linalg.solve(Qt[:, free][:, :, free], Qt[:, free][:, :, fixed])  # (B, (N-1)(m-1), 2m+N-1)
    z = np.concatenate([dl, inner, dr], axis=1)  # (B, 2m+N-1, nz)
    x = (K @ z).reshape(B, N - 1, m - 1, nz)
    mid = np.concatenate([inner[:, :, None], x], axis=2)  # (B, N-1, m, nz)
    D = np.concatenate([dl[:, None], mid, dr[:, None]], axis=1)  # (B, N+1, m, nz)
    out = [T[:, s, :, :m] @ D[:, s] + T[:, s, :, m:] @ D[:, s + 1] for s in range(N)]
    return np.stack(out, axis=1).reshape(B, 2 * m * N, nz)


def segment_qt(times: np.ndarray, m: int, scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Jerk and transfer matrices (n, 2m, 2m) of every segment of a trigonometric base at time scale
    ``scale`` [rad/s] (its patches reuse them: their segments are the base's), from the same kernels as
    :func:`splineopt.splines.trig_jerk.gain_matrix` and :func:`splineopt.splines.trig.spline_coeffs`."""
    thetas = scale * np.diff(times)
    ok = (thetas >= THETA_WARN_LOW[m]) & (thetas <= THETA_WARN_HIGH[m])
    return _qt(m, np.where(ok, thetas, math.pi / m))


def _qt(m: int, thetas: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(Q, T) of :func:`splineopt.splines.trig_jerk._q_batch` and :func:`splineopt.splines.trig._transfer_batch`
    for every θ (n,) [rad], the same operations with the transfer matrices built once."""
    T = _transfer_batch(m, thetas)
    Q = np.swapaxes(T, 1, 2) @ _gram_batch(m, thetas) @ T
    return 0.5 * (Q + np.swapaxes(Q, 1, 2)), T


def _maps(times: np.ndarray, kind: str, order: int, m_base: int, scale: float,
          a: np.ndarray, N: int, seg_qt: tuple | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """L (B, N*P, nz), c (B,) and the well-conditioned mask of the patches over segments a .. a+N-1
    (``seg_qt``: :func:`segment_qt` of a trigonometric base of this order)."""
    h = np.diff(times[a[:, None] + np.arange(N + 1)], axis=1)
    B = a.shape[0]
    good = np.ones(B, dtype=bool)
    if kind == "quintic":
        return _quintic_L(h), np.zeros(B), good
    if m_base == 0:  # a trig patch on Hermite pieces: its own time scale, eq. 6 on the patch
        c = N * math.pi / (order * (times[a + N] - times[a]))
    else:
        c = np.full(B, scale)
    thetas = c[:, None] * h
    good &= np.all((thetas >= THETA_WARN_LOW[order]) & (thetas <= THETA_WARN_HIGH[order]), axis=1)
    QT = None
    if m_base and seg_qt is not None:
        segs = a[:, None] + np.arange(N)
        QT = (seg_qt[0][segs], seg_qt[1][segs])
    return _trig_L(order, np.where(good[:, None], thetas, math.pi / order), c, QT), c, good


@dataclass(frozen=True)
class RunTable:
    """The maps of the patches over N >= 3 segments (a run of knots moved together) for every first
    segment ``a``: ``L[a]`` (N*P, 2w+N-1) and ``c[a]`` [rad/s] as :func:`.patches._patch_map` returns them
    for the knot range (a, a+N); ``ok[a]`` False where the patch is ill-conditioned or was not computed."""

    ok: np.ndarray
    L: np.ndarray
    c: np.ndarray
    k_first: int = 0


def run_table(times: np.ndarray, kind: str, order: int, m_base: int, scale: float, N: int, *,
              k_first: int = 0, seg_qt: tuple | None = None) -> RunTable:
    """:class:`RunTable` of the N-segment patches whose first moved knot is ``>= k_first``; O(n)."""
    n = times.shape[0] - 1
    w = 3 if kind == "quintic" else order
    P = 6 if kind == "quintic" else 2 * order
    na = max(n - N + 1, 0)
    ok = np.zeros(na, dtype=bool)
    L = np.zeros((na, N * P, 2 * w + N - 1))
    c_all = np.zeros(na)
    a_all = np.arange(max(k_first - 1, 0), na)
    for s0 in range(0, a_all.shape[0], BLOCK):
        a = a_all[s0 : s0 + BLOCK]
        Lb, c, good = _maps(times, kind, order, m_base, scale, a, N, seg_qt)
        ok[a] = good & np.all(np.isfinite(Lb), axis=(1, 2))
        L[a] = Lb
        c_all[a] = c
    for arr in (ok, L, c_all):
        arr.setflags(write=False)
    return RunTable(ok, L, c_all, k_first)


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
                k_first: int = 0, seg_qt: tuple | None = None) -> PatchTable:
    """The one-knot patch maps of every interior knot ``max(1, k_first) <= k <= n-1`` (the fused maps of
    ``2 <= k <= n-2``: the others have no base neighbours on both sides) at once; O(n).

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
    fused = np.zeros(N, dtype=bool)
    ks_all = np.arange(max(1, k_first), n)
    for s0 in range(0, ks_all.shape[0], BLOCK):
        ks = ks_all[s0 : s0 + BLOCK]
        B = ks.shape[0]
        Lb, c, good = _maps(times, kind, order, m_base, scale, ks - 1, 2, seg_qt)
        S = np.zeros((B, nz, R))
        left, right = np.clip(ks - 2, 0, n - 1), np.clip(ks + 1, 0, n - 1)  # (clipped: no fused map at 1, n-1)
        if m_base == 0:  # rows: (y, v) of knots k-2 .. k+2
            S[:, :w, 0:4] = end_matrices(times, 0, 0.0, left, True, w)
            S[:, w, 4] = 1.0
            S[:, w + 1 :, 6:10] = end_matrices(times, 0, 0.0, right, False, w)
        else:  # rows: segments k-2 .. k+1, 2m coefficients each
            r = 2 * m_base
            S[:, :w, 0:r] = end_matrices(times, m_base, scale, left, True, w)
            S[:, w, 2 * r : 3 * r] = end_matrices(times, m_base, scale, ks, False, 1)[:, 0]
            S[:, w + 1 :, 3 * r : 4 * r] = end_matrices(times, m_base, scale, right, False, w)
        good &= np.all(np.isfinite(Lb), axis=(1, 2))
        ok[ks] = good
        fused[ks] = good & (ks >= 2) & (ks <= n - 2)
        L[ks] = Lb
        c_all[ks] = c
        L2[ks] = Lb @ S
    lx = L[:, :, w : w + 1].copy()
    for arr in (ok, L, c_all, L2, lx, fused):
        arr.setflags(write=False)
    return PatchTable(ok, L, c_all, L2, lx, fused, k_first)
