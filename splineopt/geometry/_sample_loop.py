"""Compiled pair loop (numba) of a sweep sample against the obstacles: the loop of
:meth:`splineopt.geometry.sweep.Sweep._sample` for a sweep whose pairs are all clear-convex pairs
(:meth:`.compiled_sample.CompiledSample._fast_loop_setup`), run in one call after the sample's bounds
(:func:`._lever_kernels.prelude_kernel`).

It visits the pairs in the order of their bounding-sphere bound and takes the same decisions as the Python
loop: a pair is measured when its bound could be the sample's smallest distance or could cover less than the
current step; a measured pair below the margin is a violation (the step shrinks to what the violation
persists); a clear one is certified by :func:`._lever_kernels.pair_into` (GJK, the separating-plane bound,
the first- and second-order covers).  Element poses come from the placement's static regressor (joint
placements) and each element frame's fixed placement in its joint.  A pair whose inflated shapes touch or
overlap stops the loop (code 0): the caller redoes the sample on the Python path, where coal measures depth.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._gjk import gjk_distance_above, gjk_distance_warm, gjk_warm, gjk_work
from ._lever_kernels import pair_cover, pair_gap

__all__ = ["obstacle_loop_kernel", "self_loop_kernel", "loop_work", "loop_work_with", "element_poses_kernel",
           "warm_up"]


@njit(cache=True, inline="always")
def _element_pose(G, jblk, local, e, He):  # pragma: no cover
    """He (4, 4) = (joint placement from G) . local[e]; ``jblk[e] < 0``: the element is fixed to the base."""
    b = jblk[e]
    if b < 0:
        for r in range(4):
            for c in range(4):
                He[r, c] = local[e, r, c]
        return
    base = 4 * b
    for r in range(3):
        for c in range(4):
            acc = G[r, base + 1] * local[e, 0, c] + G[r, base + 2] * local[e, 1, c] + G[r, base + 3] * local[e, 2, c]
            if c == 3:
                acc += G[r, base]
            He[r, c] = acc
    He[3, 0] = 0.0
    He[3, 1] = 0.0
    He[3, 2] = 0.0
    He[3, 3] = 1.0


@njit(cache=True)
def element_poses_kernel(G, jblk, local, out):  # pragma: no cover
    """Every element's world pose (n_el, 4, 4) into ``out`` (for the set-up's check against pinocchio)."""
    He = np.empty((4, 4))
    for e in range(out.shape[0]):
        _element_pose(G, jblk, local, e, He)
        for r in range(4):
            for c in range(4):
                out[e, r, c] = He[r, c]
    return out


@njit(cache=True)
def _second_cover(lower, m, h, rate_f, rate_b, B, second):  # pragma: no cover
    """The second-order cover [s] of :meth:`CompiledSample._second_cover`."""
    cover = 0.0
    gap = lower - m
    if second and gap > 0.0 and h > 0.0:
        cover = h
        for rate in (rate_f, rate_b):
            den = rate + math.sqrt(rate * rate + 2.0 * B * gap)
            if den > 0.0:
                c = 2.0 * gap / den
                if c < cover:
                    cover = c
    return cover


@njit(cache=True)
def _violation(k, d, known, m, Lk, tau, state):  # pragma: no cover
    """Pair ``k`` below the margin ``m`` at distance ``d`` (depth ``known`` or not): its state (2 or 3) and the
    step shrunk to what the violation persists at the pair's speed bound ``Lk``, as the Python loop does."""
    state[k] = 2 if known else 3
    if Lk > 0.0:
        t = (m - (d if known else 0.0)) / Lk
        if t < tau:
            return t
    return tau


@njit(cache=True, inline="always")
def _finish(lb, L, m, tol, state, covers, best, tau, measured, res):  # pragma: no cover
    """``res = (best, tau, unproved, measured)`` of a loop: unproved when the step is below ``tol`` and some
    pair not in violation covers less than ``tol`` (its certified cover, else its sphere bound's)."""
    unproved = 0.0
    if tau < tol:
        for k in range(lb.shape[0]):
            if state[k] >= 2:
                continue
            cover = covers[k]
            if cover != cover:
                cover = (lb[k] - m) / L[k] if L[k] > 0.0 else math.inf
            if cover < tol:
                unproved = 1.0
                break
    res[0] = best
    res[1] = tau
    res[2] = unproved
    res[3] = measured


@njit(cache=True)
def loop_work(n_pairs):  # pragma: no cover
    """The work arrays of :func:`obstacle_loop` and :func:`self_loop` for ``n_pairs`` pairs (reusable), as one
    tuple: the GJK's (:func:`._gjk.gjk_work`), two poses (2, 4, 4), floats (n_pairs + 12), the pairs' order
    (n_pairs) and each pair's GJK warm-start record (:func:`._gjk.gjk_warm`, empty here: the loops of the
    samples that share these arrays start each pair's GJK from its last simplex)."""
    return loop_work_with(n_pairs, gjk_warm(n_pairs))


@njit(cache=True)
def loop_work_with(n_pairs, warm):  # pragma: no cover
    """:func:`loop_work` with the pairs' GJK warm-start records ``warm`` (n_pairs, :data:`._gjk.WARM_LEN`)
    given (the caller keeps them between its calls)."""
    return gjk_work(), np.empty((2, 4, 4)), np.empty(n_pairs + 12), np.empty(n_pairs, np.int64), warm


@njit(cache=True, inline="always")
def _sort_order(lb, order):  # pragma: no cover
    """``order[:n]`` = the indices of ``lb`` sorted by value, stably (equal values in index order, NaN last):
    numpy's ``argsort(lb, kind="mergesort")``, by insertion for a few pairs."""
    n = lb.shape[0]
    if n > 32:
        order[:n] = np.argsort(lb, kind="mergesort")
        return
    for i in range(n):
        x = lb[i]
        j = i
        if x == x:
            while j > 0:
                y = lb[order[j - 1]]
                if x < y or y != y:  # (a NaN before it: x goes first)
                    order[j] = order[j - 1]
                    j -= 1
                else:
                    break
        order[j] = i


@njit(cache=True)
def obstacle_loop_kernel(lb, L, m, h, tol, G, jblk, local, epts, e_off, einfl, Hp, ppts, p_off, pinfl, centres, O, A,
                         drift, omega, sc, R, cols, moves, rho, prism, s, V, second, qd, acc, between,
                         given, given_d, dist, state, res):  # pragma: no cover
    """The pair loop of one sample (see the module docstring).  Pairs ``k = e * n_pieces + p``.

    ``given[k]``: 0, or the caller measured pair ``k`` (coal, with depth) as ``given_d[k]``: 1 with its depth
    known, 2 unknown.  Writes ``dist[k]`` (the distance, NaN where not measured) and ``state[k]`` (0 not
    measured, 1 clear, 2 below the margin ``m``, 3 in contact with unknown depth), and ``res = (best, tau,
    unproved, measured, ask)``: the smallest distance, the covered step (at most ``h``), 1.0 if some clear
    pair covers less than ``tol``, the number of pairs measured here, and the pair to measure.  Returns 1;
    3 when pair ``res[4]``'s inflated shapes touch or overlap (measure it, give it, call again); 0 when a
    given pair is clear (the Python loop certifies it from coal's witness points); -1 when a bound is not
    finite (the proof fails)."""
    return obstacle_loop(lb, L, m, h, tol, G, (jblk, local, epts, e_off, einfl), (Hp, ppts, p_off, pinfl, V), centres,
                         O, A, drift, omega, sc, R, (cols, moves, rho, prism, between), s, (second, qd, acc), given,
                         given_d, dist, state, res, loop_work(lb.shape[0]), 0.0)


@njit(cache=True, inline="always")
def obstacle_loop(lb, L, m, h, tol, G, elems, pieces, centres, O, A, drift, omega, sc, R, levers, s, motion, given,
                  given_d, dist, state, res, work, lazy_below):  # pragma: no cover
    """:func:`obstacle_loop_kernel` with its arrays grouped -- ``elems = (jblk, local, epts, e_off, einfl)``,
    ``pieces = (Hp, ppts, p_off, pinfl, V)``, ``levers = (cols, moves, rho, prism, between)``, ``motion =
    (second, qd, acc)`` -- and the work arrays of :func:`loop_work` given (inlined into its callers: a call
    would pay a reference count increment and decrement per array argument).

    ``lazy_below`` [s]: once a pair of the sample is below the margin and the step is below ``lazy_below``
    (with ``h`` = 0: from the first pair on), the pairs after it are measured for their distance only (the
    caller's step is then ``lazy_below`` whatever their covers: the conflict stride; or it takes no step: a
    bisection sample); 0.0: never.  The smallest distance, the violations and their distances are the same
    either way.  A pair below the margin is never certified (its cover is not used)."""
    jblk, local, epts, e_off, einfl = elems
    Hp, ppts, p_off, pinfl, V = pieces
    cols, moves, rho, prism, between = levers
    second, qd, acc = motion
    S, H, fw, order, warm = work[0], work[1], work[2], work[3], work[4]
    n_pairs = lb.shape[0]
    n_p = Hp.shape[0]
    for k in range(n_pairs):
        dist[k] = math.nan
        state[k] = 0
    _sort_order(lb, order)
    covers = fw[:n_pairs]
    for k in range(n_pairs):
        covers[k] = math.nan
    w = fw[n_pairs:n_pairs + 6]
    out = fw[n_pairs + 6:n_pairs + 12]
    He = H[0]
    tau = h
    best = math.inf
    measured = 0
    seen = h <= 0.0  # (a pair below the margin, or no step: covers past lazy_below change nothing)
    for idx in range(n_pairs):
        k = order[idx]
        low = lb[k]
        Lk = L[k]
        if low >= best and low - m >= tau * Lk:
            continue
        if given[k] != 0:
            d = given_d[k]
            dist[k] = d
            if d < best:
                best = d
            if d < m or given[k] == 2:
                tau = _violation(k, d, given[k] == 1, m, Lk, tau, state)
                seen = True
                continue
            return 0
        e = k // n_p
        p = k - e * n_p
        _element_pose(G, jblk, local, e, He)
        # a pair whose sphere bound covers the step is measured for the sample's clearance only: its distance
        # (or a lower bound of it at least the clearance so far and the margin: then it changes neither), not
        # its certified bound; the others' second-order terms only where the first-order cover is below the
        # step and the time tolerance (where it is not, they cannot change the step or the verdict)
        need = Lk > 0.0 and low - m < tau * Lk and not (seen and tau < lazy_below)  # (tau changes only after)
        xe = epts[e_off[e]:e_off[e + 1]]
        xp = ppts[p_off[p]:p_off[p + 1]]
        flag = pair_gap(He, xe, einfl[e], Hp[p], xp, pinfl[p], out, S, w, warm[k],
                        math.inf if need else (best if best > m else m))
        if need and flag == 1 and out[5] >= m:  # clear: certified (a pair below the margin is a violation)
            flag = pair_cover(He, xe, einfl[e], Hp[p], xp, pinfl[p], centres, e, O, A, drift, h, omega, sc, R, cols,
                              moves, rho, prism, s, V[p], second, qd, acc, between, out, w,
                              (m, tau if tau > tol else tol))
        if flag == 2:
            res[4] = k
            return 3
        if flag < 0:
            return -1
        measured += 1
        d = out[5]
        dist[k] = d
        if d < best:
            best = d
        if d < m:  # (flag 3, the inflations overlapping: d < 0 exact, see pair_kernel)
            tau = _violation(k, d, True, m, Lk, tau, state)
            seen = True
            continue
        state[k] = 1
        if need:
            gap = out[0] - m
            if gap < 0.0:
                gap = 0.0
            Ln = out[1]
            cover = gap / Ln if Ln > 0.0 else math.inf
            if out[2] >= 0.0:  # (-1.0: the second-order terms were not needed, see _certify)
                c2 = _second_cover(out[0], m, h, out[2], out[3], out[4], second)
                if c2 > cover:
                    cover = c2
            covers[k] = cover
            if cover < tau:
                tau = cover
    _finish(lb, L, m, tol, state, covers, best, tau, measured, res)
    return 1


@njit(cache=True)
def _support_min(H, pts, n0, n1, n2):  # pragma: no cover
    """min over the placed points of n . x (the vertex set ``pts`` in the frame placed by ``H``)."""
    m0 = H[0, 0] * n0 + H[1, 0] * n1 + H[2, 0] * n2
    m1 = H[0, 1] * n0 + H[1, 1] * n1 + H[2, 1] * n2
    m2 = H[0, 2] * n0 + H[1, 2] * n1 + H[2, 2] * n2
    lo = math.inf
    for i in range(pts.shape[0]):
        x = pts[i, 0] * m0 + pts[i, 1] * m1 + pts[i, 2] * m2
        if not x >= lo:  # NaN propagates
            lo = x
    return (n0 * H[0, 3] + n1 * H[1, 3] + n2 * H[2, 3]) + lo


@njit(cache=True)
def self_loop_kernel(lb, L, m, h, tol, G, jblk, local, epts, e_off, einfl, pa, pb, given, given_d, dist, state,
                     res):  # pragma: no cover
    """The pair loop of one sample of a sweep over the robot's own pairs (``pa[k]``, ``pb[k]``: the elements
    of pair ``k``, each a convex vertex set): as :func:`obstacle_loop_kernel` (the same ``given``, outputs and
    return codes), with the self margin ``m``, a clear pair certified by the separating-plane bound of
    :meth:`SelfPairs.certified_lower` along the GJK witness direction (both elements placed), covering
    ``(bound - m) / L[k]`` with ``L[k]`` the pair's relative speed bound."""
    return self_loop(lb, L, m, h, tol, G, jblk, local, epts, e_off, einfl, pa, pb, given, given_d, dist, state, res,
                     loop_work(lb.shape[0]))


@njit(cache=True, inline="always")
def self_loop(lb, L, m, h, tol, G, jblk, local, epts, e_off, einfl, pa, pb, given, given_d, dist, state, res,
              work):  # pragma: no cover
    """:func:`self_loop_kernel` with the work arrays of :func:`loop_work` given (inlined into its callers)."""
    S, H, fw, order, warm = work[0], work[1], work[2], work[3], work[4]
    n_pairs = lb.shape[0]
    for k in range(n_pairs):
        dist[k] = math.nan
        state[k] = 0
    _sort_order(lb, order)
    covers = fw[:n_pairs]
    for k in range(n_pairs):
        covers[k] = math.nan
    w = fw[n_pairs:n_pairs + 6]
    Ha = H[0]
    Hb = H[1]
    tau = h
    best = math.inf
    measured = 0
    for idx in range(n_pairs):
        k = order[idx]
        low = lb[k]
        Lk = L[k]
        if low >= best and low - m >= tau * Lk:
            continue
        if given[k] != 0:
            d = given_d[k]
            dist[k] = d
            if d < best:
                best = d
            if d < m or given[k] == 2:
                tau = _violation(k, d, given[k] == 1, m, Lk, tau, state)
                continue
            return 0
        a = pa[k]
        b = pb[k]
        _element_pose(G, jblk, local, a, Ha)
        _element_pose(G, jblk, local, b, Hb)
        xa = epts[e_off[a]:e_off[a + 1]]
        xb = epts[e_off[b]:e_off[b + 1]]
        need = Lk > 0.0 and low - m < tau * Lk
        if need or not best < math.inf:
            dh = gjk_distance_warm(Ha, xa, Hb, xb, w, S, warm[k])
        else:  # measured for the sample's clearance only: a lower bound at least that and the margin will do
            dh = gjk_distance_above(Ha, xa, Hb, xb, w, S, warm[k], (best if best > m else m) + einfl[a] + einfl[b])
        d = dh - einfl[a] - einfl[b]
        if not (dh > 0.0 and d > 0.0):
            res[4] = k
            return 3
        measured += 1
        dist[k] = d
        if d < best:
            best = d
        if d < m:
            tau = _violation(k, d, True, m, Lk, tau, state)
            continue
        state[k] = 1
        if need:
            n0 = (w[0] - w[3]) / dh
            n1 = (w[1] - w[4]) / dh
            n2 = (w[2] - w[5]) / dh
            plane = (_support_min(Ha, xa, n0, n1, n2) - einfl[a]) + (_support_min(Hb, xb, -n0, -n1, -n2) - einfl[b])
            if not abs(plane) < math.inf:
                return -1
            lower = d if d <= plane else plane
            gap = lower - m
            if gap < 0.0:
                gap = 0.0
            cover = gap / Lk
            covers[k] = cover
            if cover < tau:
                tau = cover
    _finish(lb, L, m, tol, state, covers, best, tau, measured, res)
    return 1


def warm_up() -> None:
    """Compile (or load from the cache) the kernels on tiny inputs, with the argument types of a sweep."""
    eye = np.eye(4)
    z3 = np.zeros((1, 3))
    z = np.zeros((1, 1))
    i1 = np.zeros(1, np.int64)
    G = np.zeros((3, 4))
    local = eye.reshape(1, 4, 4).copy()
    element_poses_kernel(G, i1, local, np.zeros((1, 4, 4)))
    loop_work(1)
    loop_work_with(1, gjk_warm(1))
    Hp = eye.reshape(1, 4, 4).copy()
    Hp[0, 0, 3] = 1.0
    obstacle_loop_kernel(np.zeros(1), np.zeros(1), 0.0, 0.0, 1e-3, G, i1, local, z3.copy(), np.array([0, 1]),
                         np.zeros(1), Hp, z3.copy(), np.array([0, 1]), np.zeros(1), z3.copy(), z3.copy(), z3.copy(),
                         z, np.zeros(1), np.zeros(1), z, i1, np.ones((1, 1), np.bool_), np.zeros(1), i1[:0],
                         np.zeros(1), np.zeros(1), True, np.zeros(1), np.zeros(1), np.zeros((1, 1, 1)),
                         np.zeros(1, np.int64), np.zeros(1), np.zeros(1), np.zeros(1, np.int64), np.zeros(5))
    two = np.zeros((2, 3))
    two[1, 0] = 1.0
    self_loop_kernel(np.zeros(1), np.zeros(1), 0.0, 0.0, 1e-3, G, np.array([-1, -1]), np.stack([eye, eye]), two,
                     np.array([0, 1, 2]), np.zeros(2), np.array([0]), np.array([1]), np.zeros(1, np.int64),
                     np.zeros(1), np.zeros(1), np.zeros(1, np.int64), np.zeros(5))

