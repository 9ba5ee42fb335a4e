"""Compiled queries (numba) of the planner on the sweep driver's packed arrays (:mod:`._sweep_driver`): the
obstacle rows of its linearisation at a witness (:func:`link_rows_kernel`), the self pairs its self rows
measure (:func:`self_near_kernel`) and its probe of many times (:func:`probe_kernel`), which :mod:`.link_rows`
calls; the swept spheres' interval bounds against a scene (:func:`sphere_bounds_kernel`, for
:meth:`.hierarchy.SweptSpheres.obstacle_bounds`; with the stretches they leave unproved,
:func:`obstacle_spans_kernel`) and their construction (:func:`fill_kernel`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._gjk import gjk_distance, gjk_distance_warm, gjk_signed_warm, gjk_warm, gjk_work
from ._lever_kernels import between_ranges, radii_ranged
from ._placement import MOTION_COLUMNS as _MOTION_COLUMNS
from ._placement import motion_pose
from ._sample_loop import _element_pose
from ._sweep_driver import (
    _EINFL,
    _EOFF,
    _EPTS,
    _JAXIS,
    _JKIND,
    _LJBLK,
    _LOCAL,
    _PA,
    _PARENT,
    _PB,
    _PINFL,
    _PLACE,
    _POFF,
    _PPTS,
    _RSUM,
    _SPRSUM,
    _VIDX,
    FLOATS,
    INTS,
    _centres,
    fk_kernel,
    place_kernel,
)
from ._views import _f1, _f2, _f3

__all__ = ["fill_kernel", "link_rows_kernel", "probe_kernel", "self_near_kernel", "link_rows_many", "self_near_many",
           "piece_grid_kernel",
           "sphere_bounds_kernel", "NEAR_TOL", "warm_up"]


#: :func:`self_near_kernel` lists a pair whose compiled distance is below ``within + NEAR_TOL`` [m] (the
#: compiled GJK and coal agree to about 1e-10 m: a pair it leaves out is at least ``within`` apart for coal)
NEAR_TOL = 1e-6


@njit(cache=True)
def _local_axis(kind, axis, j, out):  # pragma: no cover
    """The joint's axis in its own frame (x, y, z or its tilted one)."""
    out[0] = 0.0
    out[1] = 0.0
    out[2] = 0.0
    k = kind[j] % 4
    if k == 3:
        out[0] = axis[j, 0]
        out[1] = axis[j, 1]
        out[2] = axis[j, 2]
    else:
        out[k] = 1.0


@njit(cache=True)
def _normal_gradient(j, p, n, oMi, parent, kind, vidx, axis, g):  # pragma: no cover
    """g (dof,) += J(p)^T n for the world point ``p`` fixed on joint ``j``'s body: per joint ``i`` on the path
    to the world, ``n . (a_i x (p - o_i))`` for a turn and ``n . a_i`` for a slide (world axis ``a_i``)."""
    ax = np.empty(3)
    while j > 0:
        _local_axis(kind, axis, j, ax)
        a0 = oMi[j, 0, 0] * ax[0] + oMi[j, 0, 1] * ax[1] + oMi[j, 0, 2] * ax[2]
        a1 = oMi[j, 1, 0] * ax[0] + oMi[j, 1, 1] * ax[1] + oMi[j, 1, 2] * ax[2]
        a2 = oMi[j, 2, 0] * ax[0] + oMi[j, 2, 1] * ax[1] + oMi[j, 2, 2] * ax[2]
        if kind[j] >= 4:
            g[vidx[j]] += n[0] * a0 + n[1] * a1 + n[2] * a2
        else:
            r0 = p[0] - oMi[j, 0, 3]
            r1 = p[1] - oMi[j, 1, 3]
            r2 = p[2] - oMi[j, 2, 3]
            # a x r, dotted with n
            g[vidx[j]] += n[0] * (a1 * r2 - a2 * r1) + n[1] * (a2 * r0 - a0 * r2) + n[2] * (a0 * r1 - a1 * r0)
        j = parent[j]


@njit(cache=True)
def link_rows_kernel(q, F, I, lay, piece_c, Hp, elink, n_links, within, d_out, g_out):  # pragma: no cover
    """The obstacle rows at one configuration (:func:`_link_rows`, each pair's GJK started cold)."""
    return _link_rows(q, F, I, lay, piece_c, Hp, elink, n_links, within, d_out, g_out,
                      gjk_warm(lay[_RSUM, 1] * lay[_RSUM, 2]), gjk_work())


@njit(cache=True)
def _link_rows(q, F, I, lay, piece_c, Hp, elink, n_links, within, d_out, g_out, warm, S):  # pragma: no cover
    """The obstacle rows of the planner's linearisation at configuration ``q`` (as
    :meth:`ProximityEngine.link_proximities` and :meth:`Robot.point_jacobian_at` give them): per collision
    link whose bounding spheres come closer than ``within`` [m] to a piece, its smallest distance over its
    element / piece pairs (``d_out``, inf where the link is skipped) and ``g_out`` = the gradient of that
    distance in the joints (the robot witness point's Jacobian times the unit normal from the obstacle's
    witness point to the robot's).  Returns 1; 2 where the hulls of a pair needed touch or their depth is
    not found (its link's ``d_out`` is then -inf and its row left to the caller, who asks the engine for
    that link's depth); 0 where a value is not finite (the caller asks the engine for every link).
    Overlapping shapes give their signed distance d < 0 (:func:`._gjk.gjk_signed`) and a row.  ``warm``: the
    pairs' GJK warm-start records (:func:`._gjk.gjk_warm`, k = e * n_pieces + p), ``S`` the GJK's work array."""
    nj = lay[_PLACE, 1]
    oMi = np.empty((nj, 4, 4))
    G = np.empty((3, 4 * (nj - 1)))
    parent = _f1(I, lay, _PARENT)
    kind = _f1(I, lay, _JKIND)
    vidx = _f1(I, lay, _VIDX)
    axis = _f2(F, lay, _JAXIS)
    rsum = _f2(F, lay, _RSUM)
    n_el = rsum.shape[0]
    n_p = rsum.shape[1]
    centres = np.empty((n_el, 3))
    place_kernel(q, F, I, lay, oMi, G, centres)
    ljblk = _f1(I, lay, _LJBLK)
    local = _f3(F, lay, _LOCAL)
    epts = _f2(F, lay, _EPTS)
    e_off = _f1(I, lay, _EOFF)
    einfl = _f1(F, lay, _EINFL)
    ppts = _f2(F, lay, _PPTS)
    p_off = _f1(I, lay, _POFF)
    pinfl = _f1(F, lay, _PINFL)
    lb = np.empty(n_el * n_p)
    near = np.full(n_links, math.inf)
    for e in range(n_el):
        for p in range(n_p):
            dx = centres[e, 0] - piece_c[p, 0]
            dy = centres[e, 1] - piece_c[p, 1]
            dz = centres[e, 2] - piece_c[p, 2]
            v = math.sqrt(dx * dx + dy * dy + dz * dz) - rsum[e, p]
            if not abs(v) < math.inf:
                return 0
            lb[e * n_p + p] = v
            if v < near[elink[e]]:
                near[elink[e]] = v
    order = np.argsort(lb, kind="mergesort")
    He = np.empty((4, 4))
    w = np.empty(6)
    best_w = np.empty((n_links, 6))
    best_e = np.full(n_links, -1)
    best_h = np.zeros(n_links)
    for li in range(n_links):
        d_out[li] = math.inf
        for c in range(g_out.shape[1]):
            g_out[li, c] = 0.0
    partial = False
    for idx in range(n_el * n_p):
        k = order[idx]
        e = k // n_p
        p = k - e * n_p
        li = elink[e]
        if not near[li] < within or lb[k] >= d_out[li]:
            continue
        _element_pose(G, ljblk, local, e, He)
        dh = gjk_signed_warm(He, epts[e_off[e]:e_off[e + 1]], Hp[p], ppts[p_off[p]:p_off[p + 1]], w, S, warm[k])
        d = dh - einfl[e] - pinfl[p]
        # NaN: hulls touching, EPA not concluding or a value not finite -- the engine answers this link
        # (overlapping shapes give their signed distance d < 0 and a row like any other: the witness points
        # are the deepest points)
        if dh == dh and not abs(d) < math.inf:
            return 0
        if not (dh > 0.0 or dh < 0.0):
            d_out[li] = -math.inf
            best_e[li] = -1
            partial = True
            continue
        if d < d_out[li]:
            d_out[li] = d
            best_e[li] = e
            best_h[li] = dh
            for c in range(6):
                best_w[li, c] = w[c]
    pt = np.empty(3)
    n = np.empty(3)
    for li in range(n_links):
        e = best_e[li]
        if e < 0:
            continue
        dh = best_h[li]
        for c in range(3):
            n[c] = (best_w[li, c] - best_w[li, 3 + c]) / dh
            pt[c] = best_w[li, c] - einfl[e] * n[c]
        _normal_gradient(ljblk[e] + 1, pt, n, oMi, parent, kind, vidx, axis, g_out[li])
        for c in range(g_out.shape[1]):
            if not abs(g_out[li, c]) < math.inf:
                return 0
    return 2 if partial else 1


@njit(cache=True)
def probe_kernel(qs, F, I, lay, piece_c, Hp, m, out):  # pragma: no cover
    """Whether each configuration ``qs[i]`` is closer than the margin ``m`` [m] for the pairs of the packed
    arrays (obstacle pairs when ``lay`` holds pieces, with the pieces placed at ``piece_c[i]`` / ``Hp[i]``;
    else the self pairs): ``out[i]`` = 1 (a pair measured below ``m``, or two hulls overlap with ``m > 0``),
    0 (every pair whose sphere bound is below ``m`` measured at least ``m``), -1 (a value not finite, or
    shapes touching at ``m = 0``: the caller measures).  Plain samples, no certificate."""
    nj = lay[_PLACE, 1]
    oMi = np.empty((nj, 4, 4))
    G = np.empty((3, 4 * (nj - 1)))
    rsum = _f2(F, lay, _RSUM)
    n_el = rsum.shape[0]
    n_p = rsum.shape[1]
    ljblk = _f1(I, lay, _LJBLK)
    local = _f3(F, lay, _LOCAL)
    epts = _f2(F, lay, _EPTS)
    e_off = _f1(I, lay, _EOFF)
    einfl = _f1(F, lay, _EINFL)
    ppts = _f2(F, lay, _PPTS)
    p_off = _f1(I, lay, _POFF)
    pinfl = _f1(F, lay, _PINFL)
    pa = _f1(I, lay, _PA)
    pb = _f1(I, lay, _PB)
    sp_rsum = _f1(F, lay, _SPRSUM)
    centres = np.empty((n_el, 3))
    Ha = np.empty((4, 4))
    Hb = np.empty((4, 4))
    w = np.empty(6)
    for i in range(qs.shape[0]):
        place_kernel(qs[i], F, I, lay, oMi, G, centres)
        verdict = 0
        # obstacle pairs (e, p), then self pairs (pa, pb): n_p == 0 or pa empty leaves one kind
        n_pairs = n_el * n_p + pa.shape[0]
        for k in range(n_pairs):
            if k < n_el * n_p:
                e = k // n_p
                p = k - e * n_p
                dx = centres[e, 0] - piece_c[i, p, 0]
                dy = centres[e, 1] - piece_c[i, p, 1]
                dz = centres[e, 2] - piece_c[i, p, 2]
                low = math.sqrt(dx * dx + dy * dy + dz * dz) - rsum[e, p]
            else:
                j = k - n_el * n_p
                e = pa[j]
                p = pb[j]
                dx = centres[e, 0] - centres[p, 0]
                dy = centres[e, 1] - centres[p, 1]
                dz = centres[e, 2] - centres[p, 2]
                low = math.sqrt(dx * dx + dy * dy + dz * dz) - sp_rsum[j]
            if not abs(low) < math.inf:
                verdict = -1
                break
            if not low < m:
                continue
            _element_pose(G, ljblk, local, e, Ha)
            if k < n_el * n_p:
                dh = gjk_distance(Ha, epts[e_off[e]:e_off[e + 1]], Hp[i, p], ppts[p_off[p]:p_off[p + 1]], w)
                d = dh - einfl[e] - pinfl[p]
            else:
                _element_pose(G, ljblk, local, p, Hb)
                dh = gjk_distance(Ha, epts[e_off[e]:e_off[e + 1]], Hb, epts[e_off[p]:e_off[p + 1]], w)
                d = dh - einfl[e] - einfl[p]
            if dh > 0.0 and d > 0.0 and d < math.inf:
                if d < m:
                    verdict = 1
                    break
                continue
            if m > 0.0 and not dh > 0.0 and dh == dh:  # the hulls overlap: closer than any positive margin
                verdict = 1
                break
            if m > 0.0 and dh > 0.0 and d <= 0.0:  # the inflated shapes meet
                verdict = 1
                break
            verdict = -1
            break
        out[i] = verdict


@njit(cache=True)
def self_near_kernel(q, F, I, lay, within, near):  # pragma: no cover
    """The self pairs near at one configuration (:func:`_self_near`, each pair's GJK started cold)."""
    return _self_near(q, F, I, lay, within, near, gjk_warm(lay[_PA, 1]), gjk_work())


@njit(cache=True)
def _self_near(q, F, I, lay, within, near, warm, S):  # pragma: no cover
    """Which self pairs of the packed arrays may come closer than ``within`` [m] at configuration ``q``:
    ``near[j]`` = 1 where pair ``j``'s bounding spheres and then its hulls (compiled GJK, inflations taken
    off) are closer than ``within + NEAR_TOL``, or where they touch or overlap (nothing is measured then);
    0 where it is proved at least that far apart.  Returns the number of pairs listed, or -1 where a value is
    not finite (the caller measures every pair).  ``warm``: the pairs' GJK warm-start records
    (:func:`._gjk.gjk_warm`), ``S`` the GJK's work array."""
    nj = lay[_PLACE, 1]
    oMi = np.empty((nj, 4, 4))
    G = np.empty((3, 4 * (nj - 1)))
    n_el = lay[_RSUM, 1]
    centres = np.empty((n_el, 3))
    place_kernel(q, F, I, lay, oMi, G, centres)
    ljblk = _f1(I, lay, _LJBLK)
    local = _f3(F, lay, _LOCAL)
    epts = _f2(F, lay, _EPTS)
    e_off = _f1(I, lay, _EOFF)
    einfl = _f1(F, lay, _EINFL)
    pa = _f1(I, lay, _PA)
    pb = _f1(I, lay, _PB)
    sp_rsum = _f1(F, lay, _SPRSUM)
    Ha = np.empty((4, 4))
    Hb = np.empty((4, 4))
    w = np.empty(6)
    reach = within + NEAR_TOL
    count = 0
    for j in range(pa.shape[0]):
        a = pa[j]
        b = pb[j]
        dx = centres[a, 0] - centres[b, 0]
        dy = centres[a, 1] - centres[b, 1]
        dz = centres[a, 2] - centres[b, 2]
        low = math.sqrt(dx * dx + dy * dy + dz * dz) - sp_rsum[j]
        if not abs(low) < math.inf:
            return -1
        near[j] = 0
        if not low < reach:
            continue
        _element_pose(G, ljblk, local, a, Ha)
        _element_pose(G, ljblk, local, b, Hb)
        dh = gjk_distance_warm(Ha, epts[e_off[a]:e_off[a + 1]], Hb, epts[e_off[b]:e_off[b + 1]], w, S, warm[j])
        d = dh - einfl[a] - einfl[b]
        if dh > 0.0 and not abs(d) < math.inf:
            return -1
        if dh > 0.0 and d >= reach:
            continue
        near[j] = 1
        count += 1
    return count


@njit(cache=True)
def link_rows_many(Q, F, I, lay, PC, HP, elink, n_links, within, D, GR, codes):  # pragma: no cover
    """:func:`link_rows_kernel` at every configuration ``Q[i]`` with the pieces placed at ``PC[i]`` / ``HP[i]``:
    its distances into ``D[i]``, gradients into ``GR[i]`` and return code into ``codes[i]`` (one call for
    all the witnesses of a linearisation; each pair's GJK starts from its simplex at the witness before)."""
    warm = gjk_warm(lay[_RSUM, 1] * lay[_RSUM, 2])
    S = gjk_work()
    for i in range(Q.shape[0]):
        codes[i] = _link_rows(Q[i], F, I, lay, PC[i], HP[i], elink, n_links, within, D[i], GR[i], warm, S)


@njit(cache=True)
def self_near_many(Q, F, I, lay, within, NEAR, counts):  # pragma: no cover
    """:func:`self_near_kernel` at every configuration ``Q[i]``: its flags into ``NEAR[i]``, its count into
    ``counts[i]`` (each pair's GJK starts from its simplex at the configuration before)."""
    warm = gjk_warm(lay[_PA, 1])
    S = gjk_work()
    for i in range(Q.shape[0]):
        counts[i] = _self_near(Q[i], F, I, lay, within, NEAR[i], warm, S)


@njit(cache=True)
def sphere_bounds_kernel(ks, centres, radius, displacement, P, at, piece_r, grow, low):  # pragma: no cover
    """``low[i]`` = min over elements e and pieces p of ``|centres[k, e] - P[at[i], p]| - radius[k, e] -
    displacement[k, e] - piece_r[p] - grow[i, p]`` with ``k = ks[i]``: the swept spheres' bound of interval
    ``k`` against pieces placed at ``P[at[i]]`` (n_pieces, 3); -inf where a value is NaN (nothing is
    proved), as the numpy expression it replaces."""
    n_el = centres.shape[1]
    n_p = P.shape[1]
    for i in range(ks.shape[0]):
        k = ks[i]
        u = at[i]
        best = math.inf
        nan = False
        for e in range(n_el):
            cx, cy, cz = centres[k, e, 0], centres[k, e, 1], centres[k, e, 2]
            r = radius[k, e] + displacement[k, e]
            for p in range(n_p):
                dx = cx - P[u, p, 0]
                dy = cy - P[u, p, 1]
                dz = cz - P[u, p, 2]
                v = math.sqrt(dx * dx + dy * dy + dz * dz) - r - piece_r[p] - grow[i, p]
                if v != v:
                    nan = True
                elif v < best:
                    best = v
        low[i] = -math.inf if nan else best


@njit(cache=True)
def piece_grid_kernel(mid, half, local, pobs, moving, H0, mot, speed, step, P, grow):  # pragma: no cover
    """The obstacle pieces' centres ``P`` (K, n_pieces, 3) and growths ``grow`` (K, n_pieces) [m] for the
    swept-sphere intervals of middles ``mid`` and half lengths ``half`` [s] (in time order), as
    :meth:`.hierarchy.SweptSpheres.obstacle_bounds` forms them: a static obstacle ``i`` (``moving[i]`` 0) at
    its pose ``H0[i]``, a declared motion (``moving[i]`` 1, its row ``mot[i]``, :func:`._placement.motion_pose`)
    at the middle of each interval's cell of the absolute grid of ``step`` [s], that time kept within the
    intervals, the pieces growing with their ``speed`` [m/s] over the time from it.  ``local``: the pieces'
    centres in their obstacle's frame, ``pobs`` their obstacle.  False where a pose is not finite (the caller
    asks the obstacle, which raises)."""
    K = mid.shape[0]
    n_p = local.shape[0]
    H = np.empty((4, 4))
    if K == 0:
        return True
    lo_t = mid[0] - half[0]
    hi_t = mid[K - 1] + half[K - 1]
    for i in range(moving.shape[0]):
        tau = 0.0
        prev = math.nan
        if moving[i] == 0:
            for r in range(4):
                for c in range(4):
                    H[r, c] = H0[i, r, c]
        for k in range(K):
            if moving[i] != 0:
                cell = math.floor(mid[k] / step)
                if k == 0 or cell != prev:
                    prev = cell
                    tau = (cell + 0.5) * step
                    tau = tau if tau > lo_t else lo_t
                    tau = tau if tau < hi_t else hi_t
                    motion_pose(mot[i], tau, H)
                    for r in range(3):
                        for c in range(4):
                            if not abs(H[r, c]) < math.inf:
                                return False
            for p in range(n_p):
                if pobs[p] != i:
                    continue
                x, y, z = local[p, 0], local[p, 1], local[p, 2]
                for r in range(3):
                    P[k, p, r] = H[r, 0] * x + H[r, 1] * y + H[r, 2] * z + H[r, 3]
                grow[k, p] = (abs(mid[k] - tau) + half[k]) * speed[p] if moving[i] != 0 else 0.0
    return True


@njit(cache=True)
def fill_kernel(ks, qs, S, half, parent, jkind, vidx, place, jaxis, cjoint, clocal, C0, jid, axes, R, between,
                radius_rev, rho, moves, cols, slack, rev_add, centres, centre_radii):  # pragma: no cover
    """The swept spheres' intervals ``ks[i]`` (see :meth:`.hierarchy.SweptSpheres._fill`) at the configurations
    ``qs[i]`` and joint speed bounds ``S[i]`` (finite), half lengths ``half[i]`` [s]: the elements'
    bounding-sphere centres into ``centres[ks[i]]`` (the placement of :func:`._placement.fk_kernel`) and
    the speed radii of the centres into ``centre_radii[ks[i]]``: :func:`._lever_kernels.radii_kernel` at the
    configuration-independent radii ``R`` (a robot without slides), plus ``rev_add``, as
    :meth:`.config_radii.ConfigRadii.radii` forms them from the joints ``jid`` with local axes ``axes``."""
    nj = parent.shape[0]
    nr = jid.shape[0]
    oMi = np.empty((nj, 4, 4))
    G = np.empty((3, 4 * (nj - 1)))
    O = np.empty((nr, 3))
    A = np.empty((nr, 3))
    out = np.empty(R.shape)
    drift = np.empty((R.shape[0], nr))
    kr = between_ranges(between)  # the joints the radii visit (the same values as every joint)
    for i in range(ks.shape[0]):
        k = ks[i]
        fk_kernel(qs[i], parent, jkind, vidx, place, jaxis, oMi, G)
        _centres(G, cjoint, clocal, C0, centres[k])
        for c in range(nr):
            j = jid[c]
            for x in range(3):
                O[c, x] = oMi[j, x, 3]
                A[c, x] = oMi[j, x, 0] * axes[c, 0] + oMi[j, x, 1] * axes[c, 1] + oMi[j, x, 2] * axes[c, 2]
        radii_ranged(centres[k], O, A, R, S[i], half[i], between, radius_rev, rho, moves, cols, slack, out, drift,
                     kr)
        for e in range(R.shape[0]):
            for d in range(R.shape[1]):
                centre_radii[k, e, d] = out[e, d] + rev_add[e, d]


@njit(cache=True, inline="always")
def _merge_span(out, cnt, u, v):  # pragma: no cover
    """Append [u, v] to the first ``cnt`` rows of ``out``, merged with the last one where they meet."""
    if cnt > 0 and out[cnt - 1, 1] >= u:
        out[cnt - 1, 1] = max(out[cnt - 1, 1], v)
        return cnt
    out[cnt, 0] = u
    out[cnt, 1] = v
    return cnt + 1


@njit(cache=True)
def obstacle_spans_kernel(edges, mid, half, a, b, m, centres, radius, displacement, local, pobs, moving, H0, mot,
                          speed, piece_r, step, out):  # pragma: no cover
    """The stretches of [a, b] [s] that the swept spheres (grid ``edges``, ``mid``, ``half``; ``centres``,
    ``radius``, ``displacement``) do not prove at least ``m`` [m] from the scene's pieces, and the middle of the
    proved interval of the smallest bound: :func:`.certify._swept_sweeps`' obstacle part in one call -- the
    intervals meeting [a, b] (:meth:`.hierarchy.SweptSpheres.intervals`), their pieces
    (:func:`piece_grid_kernel`, the arguments ``local`` .. ``speed``, ``step`` of it), their bounds
    (:func:`sphere_bounds_kernel`, ``piece_r``), the unproved runs merged with whatever of [a, b] lies off the
    grid (:func:`.certify._spans`), the same values in the same order.  The stretches go to ``out`` (at least
    K + 2 rows); returns (their count, the time [s] (NaN: no interval proved), False where a piece pose is not
    finite: nothing written)."""
    n = edges.shape[0] - 1
    k0 = 0
    while k0 < n and not edges[k0 + 1] >= a:  # the intervals meeting [a, b] are k0 .. k1 - 1 (edges ascend)
        k0 += 1
    k1 = k0
    while k1 < n and edges[k1] <= b:
        k1 += 1
    K = k1 - k0
    n_p = local.shape[0]
    low = np.full(K, math.inf)
    if n_p > 0 and K > 0:
        P = np.empty((K, n_p, 3))
        grow = np.empty((K, n_p))
        if not piece_grid_kernel(np.ascontiguousarray(mid[k0:k1]), np.ascontiguousarray(half[k0:k1]), local, pobs,
                                 moving, H0, mot, speed, step, P, grow):
            return 0, math.nan, False
        sphere_bounds_kernel(np.arange(k0, k1), centres, radius, displacement, P, np.arange(K), piece_r, grow, low)
    best_j = -1
    for i in range(K):  # the first smallest bound among the proved intervals
        if low[i] >= m and (best_j < 0 or low[i] < low[best_j]):
            best_j = i
    best_t = math.nan
    if best_j >= 0:
        best_t = min(max(mid[k0 + best_j], a), b)
    lo, hi = edges[0], edges[n]
    cnt = 0
    if a < lo:
        cnt = _merge_span(out, cnt, a, min(b, lo))
    i = 0
    while i < K:
        if low[i] >= m:
            i += 1
            continue
        j = i
        while j + 1 < K and not low[j + 1] >= m:
            j += 1
        cnt = _merge_span(out, cnt, max(edges[k0 + i], a), min(edges[k0 + j + 1], b))
        i = j + 1
    if b > hi:
        cnt = _merge_span(out, cnt, max(a, hi), b)
    return cnt, best_t, True


def warm_up() -> None:
    """Compile (or load from the cache) both kernels with the argument types of their callers."""
    lay = np.zeros((len(FLOATS) + len(INTS), 4), np.int64)
    lay[_PLACE, 1:] = (1, 4, 4)
    F, I_ = np.zeros(16), np.zeros(0, np.int64)
    link_rows_kernel(np.zeros(1), F, I_, lay, np.zeros((0, 3)), np.zeros((0, 4, 4)), np.zeros(0, np.int64), 0, 0.0,
                     np.zeros(0), np.zeros((0, 1)))
    probe_kernel(np.zeros((0, 1)), F, I_, lay, np.zeros((0, 0, 3)), np.zeros((0, 0, 4, 4)), 0.0,
                 np.zeros(0, np.int64))
    self_near_kernel(np.zeros(1), F, I_, lay, 0.0, np.zeros(0, np.int64))
    link_rows_many(np.zeros((0, 1)), F, I_, lay, np.zeros((0, 0, 3)), np.zeros((0, 0, 4, 4)), np.zeros(0, np.int64), 0,
                   0.0, np.zeros((0, 0)), np.zeros((0, 0, 1)), np.zeros(0, np.int64))
    self_near_many(np.zeros((0, 1)), F, I_, lay, 0.0, np.zeros((0, 0), np.int64), np.zeros(0, np.int64))
    fill_kernel(np.zeros(0, np.int64), np.zeros((0, 1)), np.zeros((0, 1)), np.zeros(0), np.zeros(2, np.int64),
                np.zeros(2, np.int64), np.zeros(2, np.int64), np.zeros((2, 4, 4)), np.zeros((2, 3)),
                np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3)),
                np.zeros((0, 1)), np.zeros((0, 0, 1)), np.zeros((0, 1)), np.zeros(0), np.zeros((0, 0), np.bool_),
                np.zeros(0, np.int64), 0.0, np.zeros((0, 1)), np.zeros((1, 0, 3)), np.zeros((1, 0, 1)))
    piece_grid_kernel(np.zeros(1), np.zeros(1), np.zeros((1, 3)), np.zeros(1, np.int64), np.zeros(1, np.int64),
                      np.zeros((1, 4, 4)), np.zeros((1, _MOTION_COLUMNS)), np.zeros(1), 0.25, np.zeros((1, 1, 3)),
                      np.zeros((1, 1)))
    sphere_bounds_kernel(np.zeros(0, np.int64), np.zeros((0, 0, 3)), np.zeros((0, 0)), np.zeros((0, 0)),
                         np.zeros((0, 0, 3)), np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 0)), np.zeros(0))
    obstacle_spans_kernel(np.zeros(2), np.zeros(1), np.zeros(1), 0.0, 1.0, 0.0, np.zeros((1, 1, 3)), np.zeros((1, 1)),
                          np.zeros((1, 1)), np.zeros((1, 3)), np.zeros(1, np.int64), np.zeros(1, np.int64),
                          np.zeros((1, 4, 4)), np.zeros((1, _MOTION_COLUMNS)), np.zeros(1), np.zeros(1), 0.25,
                          np.zeros((3, 2)))


@njit(cache=True)
def self_base_kernel(C, Rc, s, half, a, b, exa, exb, radius_sum, out):  # pragma: no cover
    """The self pairs' interval bounds of :meth:`.hierarchy.SweptSpheres._self_base` into ``out`` (K, n_pairs)
    [m]: ``|c_a - c_b| - (rho_a + rho_b) - (Σ_d Rc_ad x_ad s_d + Σ_d Rc_bd x_bd s_d) half`` per interval k and pair
    p (centres ``C`` (K, n_el, 3) [m], centre speed radii ``Rc`` (K, n_el, dof) [m/rad], joint speed bounds ``s``
    (K, dof) [rad/s], half lengths ``half`` (K,) [s], the pairs' elements ``a``/``b``, their exclusive joints
    ``exa``/``exb`` (n_pairs, dof) and radius sums); NaN where a number it reads is (as the numpy expression)."""
    K = C.shape[0]
    P = a.shape[0]
    dof = s.shape[1]
    for k in range(K):
        for p in range(P):
            ea = a[p]
            eb = b[p]
            dx = C[k, ea, 0] - C[k, eb, 0]
            dy = C[k, ea, 1] - C[k, eb, 1]
            dz = C[k, ea, 2] - C[k, eb, 2]
            ra = 0.0
            rb = 0.0
            for d in range(dof):  # (a product with every joint's flag: an infinite radius there gives NaN)
                ra += (Rc[k, ea, d] * (1.0 if exa[p, d] else 0.0)) * s[k, d]
                rb += (Rc[k, eb, d] * (1.0 if exb[p, d] else 0.0)) * s[k, d]
            out[k, p] = math.sqrt(dx * dx + dy * dy + dz * dz) - radius_sum[p] - (ra + rb) * half[k]
