"""Compiled loops (numba) of :mod:`splineopt.geometry.config_radii`: the lever arms of one placement and the
motion bound along a fixed direction.

They compute exactly the bounds of the numpy reference in :class:`~splineopt.geometry.config_radii.ConfigRadii`
(the squared arm from the differences themselves, not from their expanded products: the same value up to
rounding, both covered by ``ARM_SLACK``); a NaN anywhere propagates to the result as there.  Imported
lazily, on the first sweep: numba's compilation is cached on disk (``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from . import _gjk
from ._gjk import gjk_signed_above, gjk_signed_warm, gjk_work

__all__ = ["radii_kernel", "radii_ranged", "between_ranges", "normal_kernel", "prelude_kernel", "certify_kernel",
           "pair_kernel", "state_flags"]


@njit(cache=True, inline="always")
def radii_kernel(centres, O, A, R, s, h, between, radius_rev, rho, moves, cols, slack, out, drift):  # pragma: no cover
    return radii_ranged(centres, O, A, R, s, h, between, radius_rev, rho, moves, cols, slack, out, drift,
                        np.zeros((0, 0, 2), np.int64))


@njit(cache=True)
def between_ranges(between):  # pragma: no cover
    """Per element ``e`` and column ``c`` the range [lo, hi) of the joints ``k`` with ``between[e, c, k] != 0``
    (0, 0 where there is none), (n_el, nr, 2): :func:`radii_ranged` visits only those."""
    n_el, nr, dof = between.shape
    kr = np.zeros((n_el, nr, 2), np.int64)
    for e in range(n_el):
        for c in range(nr):
            lo = dof
            hi = 0
            for k in range(dof):
                if between[e, c, k] != 0.0:
                    if k < lo:
                        lo = k
                    hi = k + 1
            if lo < hi:
                kr[e, c, 0] = lo
                kr[e, c, 1] = hi
    return kr


@njit(cache=True, inline="always")
def radii_ranged(centres, O, A, R, s, h, between, radius_rev, rho, moves, cols, slack, out, drift,
                 kr):  # pragma: no cover
    """:func:`radii_kernel` visiting for each element and column only the joints in ``kr``
    (:func:`between_ranges`; an empty ``kr``: every joint) -- the same terms in the same order, so the same
    values bit for bit."""
    n_el, dof = R.shape
    nr = O.shape[0]
    ranged = kr.shape[0] == n_el and kr.shape[1] == nr
    for e in range(n_el):
        for j in range(dof):
            out[e, j] = R[e, j]
    for e in range(n_el):
        for c in range(nr):
            acc = 0.0
            lo, hi = (kr[e, c, 0], kr[e, c, 1]) if ranged else (0, dof)
            for k in range(lo, hi):
                b = between[e, c, k]
                if b != 0.0:
                    acc += b * (R[e, k] + radius_rev[e, k]) * s[k]
            dr = acc * h
            drift[e, c] = dr
            if not moves[e, c]:
                continue
            rx = centres[e, 0] - O[c, 0]
            ry = centres[e, 1] - O[c, 1]
            rz = centres[e, 2] - O[c, 2]
            al = rx * A[c, 0] + ry * A[c, 1] + rz * A[c, 2]
            sq = rx * rx + ry * ry + rz * rz - al * al
            if sq < 0.0:
                sq = 0.0
            arm = math.sqrt(sq + slack) + rho[e] + dr
            j = cols[c]
            if arm != arm:
                out[e, j] = arm
            elif arm < out[e, j]:
                out[e, j] = arm
    return out


@njit(cache=True, inline="always")
def _normal_speed(n0, n1, n2, cx, cy, cz, O, A, drift_e, h, omega, sc, R_e, cols, moves_e, rho):  # pragma: no cover
    """:func:`normal_kernel` along (n0, n1, n2) for the element of centre (cx, cy, cz), the caps of the
    columns' levers ``R_e[cols[c]]``."""
    nr = O.shape[0]
    total = 0.0
    for c in range(nr):
        if not moves_e[c]:
            continue
        ax, ay, az = A[c, 0], A[c, 1], A[c, 2]
        wx = n1 * az - n2 * ay
        wy = n2 * ax - n0 * az
        wz = n0 * ay - n1 * ax
        rx = cx - O[c, 0]
        ry = cy - O[c, 1]
        rz = cz - O[c, 2]
        wn = math.sqrt(wx * wx + wy * wy + wz * wz)
        D = math.sqrt(rx * rx + ry * ry + rz * rz)
        dr = drift_e[c]
        om = omega[c]
        lever = (abs(rx * wx + ry * wy + rz * wz) + rho * min(1.0, wn + om * h)
                 + h * (om + sc[c]) * (D + dr) + dr + h * D * om)
        Rc = R_e[cols[c]]
        if Rc < lever:
            lever = Rc
        total += sc[c] * lever
    return total


@njit(cache=True)
def normal_kernel(n, centre, O, A, drift_e, h, omega, sc, R_cols, moves_e, rho):  # pragma: no cover
    """The speed bound of an element's points along the unit direction ``n`` from the revolute columns
    (:meth:`ConfigRadii.normal_speed`): per moving column ``c`` the lever along ``n`` capped by ``R_cols[c]``,
    times ``sc[c]``, summed."""
    return _normal_speed(n[0], n[1], n[2], centre[0], centre[1], centre[2], O, A, drift_e, h, omega, sc, R_cols,
                         np.arange(O.shape[0]), moves_e, rho)


@njit(cache=True, inline="always")
def prelude_kernel(G, jblk, axes, centres, piece_c, rsum, V, sp_a, sp_b, sp_rsum, ex_a, ex_b, R, s, h, between,
                   radius_rev, rho, moves, cols, anc_rev, slack, O, A, out, drift, omega, lb, L,
                   kr):  # pragma: no cover
    """One sweep sample's bounds from the static regressor ``G`` (3, 4 njoints) of the placement: the joint
    origins ``O`` and world axes ``A`` of the revolute columns, the lever-arm radii ``out`` and ``drift`` (as
    :func:`radii_kernel`), ``omega`` (the speeds of the revolute joints above each column), and per pair in
    the sweep's flat order (element / piece pairs row-major, then the self pairs) the bounding-sphere bound
    ``lb`` [m] and the speed bound ``L`` [m/s].  ``kr``: :func:`between_ranges` of ``between`` (or empty).
    Returns the sum of ``lb`` and ``L`` (finite iff all are)."""
    nr = O.shape[0]
    dof = s.shape[0]
    for c in range(nr):
        base = 4 * jblk[c]
        for x in range(3):
            O[c, x] = G[x, base]
            A[c, x] = G[x, base + 1] * axes[c, 0] + G[x, base + 2] * axes[c, 1] + G[x, base + 3] * axes[c, 2]
        acc = 0.0
        for k in range(dof):
            acc += anc_rev[c, k] * s[k]
        omega[c] = acc
    radii_ranged(centres, O, A, R, s, h, between, radius_rev, rho, moves, cols, slack, out, drift, kr)
    n_el = centres.shape[0]
    n_p = piece_c.shape[0]
    total = 0.0
    i = 0
    for e in range(n_el):
        se = 0.0
        for k in range(dof):
            se += out[e, k] * s[k]
        for p in range(n_p):
            dx = centres[e, 0] - piece_c[p, 0]
            dy = centres[e, 1] - piece_c[p, 1]
            dz = centres[e, 2] - piece_c[p, 2]
            lb[i] = math.sqrt(dx * dx + dy * dy + dz * dz) - rsum[e, p]
            L[i] = se + V[p]
            total += lb[i] + L[i]
            i += 1
    for j in range(sp_a.shape[0]):
        a = sp_a[j]
        b = sp_b[j]
        dx = centres[a, 0] - centres[b, 0]
        dy = centres[a, 1] - centres[b, 1]
        dz = centres[a, 2] - centres[b, 2]
        lb[i] = math.sqrt(dx * dx + dy * dy + dz * dz) - sp_rsum[j]
        acc = 0.0
        for k in range(dof):
            if ex_a[j, k]:
                acc += out[a, k] * s[k]
            if ex_b[j, k]:
                acc += out[b, k] * s[k]
        L[i] = acc
        total += lb[i] + L[i]
        i += 1
    return total


@njit(cache=True)
def certify_kernel(pr, po, d, He, epts, einfl, Hp, ppts, pinfl, centres, e, O, A, drift, h, omega, sc, R, cols,
                   moves, rho, prism, s, Vp, second, qd, acc, between, out):  # pragma: no cover
    """A clear convex pair's certified distance and the speed of its gap, from one exact answer (``d`` [m],
    witness points ``pr`` on the element and ``po`` on the piece): with ``n`` the unit direction ``po -> pr``,
    ``out[0] = min(d, min_{x in element} n.x - max_{y in piece} n.y)`` (the separating-plane bound of
    :meth:`ProximityEngine.certified_lower`; vertex sets ``epts``, ``ppts`` in their frames, whose world
    poses are ``He`` and ``Hp`` (4, 4), plus inflation) and ``out[1]`` the bound of the gap's speed along ``n``
    (:meth:`ConfigRadii.normal_speed` plus the piece's speed ``Vp``, at most the pair's full speed bound).
    Returns 1, or 0 when the witness points coincide (no normal: ``out = (0, full speed)``), or -1 when a
    value is not finite (the caller's proof then fails).

    With ``second`` (every joint revolute), also the terms of the second-order bound of the gap along ``n``
    over the step, ``gap(t + u) >= gap(t) - L |u| - B u^2 / 2`` for ``|u| <= h``: ``out[2]`` and ``out[3]``,
    the rates ``L`` forward and backward in time -- the largest speed of the element's vertices towards
    (forward) and away from (backward) the plane at the sample, from the joint velocities ``qd`` [rad/s]
    there (a rigid motion's velocity is affine in the point, so over the hull it is extreme at a vertex; the
    inflation adds ``inflation * |omega|``), plus the piece's speed -- and ``out[4] = B`` [m/s^2], a bound of
    every point's acceleration over the step::

        |x''| <= sum_j A_j r_j + s_j (2 Omega_j D_j + s_j r_j + sum_{k between j and e} s_k r_k)

    (``A_j`` = ``acc`` [rad/s^2] and ``s_j`` the joint bounds of the step, ``r`` the lever-arm radii ``R``,
    ``Omega_j`` = ``omega`` the speeds of the joints above ``j``, ``D_j`` the distance bound of the element's
    points to ``j``'s origin over the step: from ``x' = sum_j q'_j a_j x (x - o_j)``, ``|a_j'| <= Omega_j``
    and ``|x' - o_j'| <= Omega_j D_j + s_j r_j + sum_k s_k r_k``).  All three are inflated by a relative
    1e-9 for rounding."""
    return _certify(pr[0] - po[0], pr[1] - po[1], pr[2] - po[2], d, He, epts, einfl, Hp, ppts, pinfl, centres, e, O, A,
                    drift, h, omega, sc, R, cols, moves, rho, prism, s, Vp, (second, 0.0, math.inf), qd, acc,
                    between, out)


@njit(cache=True, inline="always")
def _certify(v0, v1, v2, d, He, epts, einfl, Hp, ppts, pinfl, centres, e, O, A, drift, h, omega, sc, R, cols, moves,
             rho, prism, s, Vp, order2, qd, acc, between, out):  # pragma: no cover
    """:func:`certify_kernel` from ``v = pr - po`` (inlined into its callers: a call would pay a reference
    count increment and decrement per array argument, more than the work of the function; a call with more
    than 30 arguments cannot be inlined).  ``order2 = (second, m, below)``: with ``below`` finite, the
    second-order terms are computed only where the first-order cover ``max(out[0] - m, 0) / out[1]`` [s]
    (margin ``m`` [m]) is below ``below`` [s]; else ``out[2] = -1.0`` says they were not (a cover that long
    needs no second-order term to lengthen it)."""
    second, m, second_below = order2
    full = Vp
    for k in range(s.shape[0]):
        full += R[e, k] * s[k]
    nv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if not nv > 0.0:
        out[0] = 0.0
        out[1] = full
        return 0 if nv == 0.0 else -1
    n0 = v0 / nv
    n1 = v1 / nv
    n2 = v2 / nv
    # the element's lowest point along n, the piece's highest
    m0 = He[0, 0] * n0 + He[1, 0] * n1 + He[2, 0] * n2
    m1 = He[0, 1] * n0 + He[1, 1] * n1 + He[2, 1] * n2
    m2 = He[0, 2] * n0 + He[1, 2] * n1 + He[2, 2] * n2
    lo = math.inf
    for i in range(epts.shape[0]):
        x = epts[i, 0] * m0 + epts[i, 1] * m1 + epts[i, 2] * m2
        if not x >= lo:  # NaN propagates
            lo = x
    u0 = Hp[0, 0] * n0 + Hp[1, 0] * n1 + Hp[2, 0] * n2
    u1 = Hp[0, 1] * n0 + Hp[1, 1] * n1 + Hp[2, 1] * n2
    u2 = Hp[0, 2] * n0 + Hp[1, 2] * n1 + Hp[2, 2] * n2
    hi = -math.inf
    for i in range(ppts.shape[0]):
        y = ppts[i, 0] * u0 + ppts[i, 1] * u1 + ppts[i, 2] * u2
        if not y <= hi:
            hi = y
    e_low = (n0 * He[0, 3] + n1 * He[1, 3] + n2 * He[2, 3]) + lo - einfl
    p_high = (n0 * Hp[0, 3] + n1 * Hp[1, 3] + n2 * Hp[2, 3]) + hi + pinfl
    gap = e_low - p_high
    speed = _normal_speed(n0, n1, n2, centres[e, 0], centres[e, 1], centres[e, 2], O, A, drift[e], h, omega, sc, R[e],
                          cols, moves[e], rho[e]) + Vp
    for i in range(prism.shape[0]):
        speed += s[prism[i]] * R[e, prism[i]]
    out[0] = d if d <= gap else gap
    out[1] = speed if speed <= full else full
    if not (abs(out[0]) < math.inf and abs(out[1]) < math.inf and abs(full) < math.inf):
        return -1
    if second and second_below < math.inf:
        gap1 = out[0] - m
        if gap1 < 0.0:
            gap1 = 0.0
        cover1 = gap1 / out[1] if out[1] > 0.0 else math.inf
        if cover1 >= second_below:
            out[2] = -1.0
            return 1
    if second:
        nr = O.shape[0]
        # the speed of a point x along n: sum over the moving columns of q'_c n . (a_c x (x - o_c)) =
        # sum_c q'_c (x - o_c) . w_c with w_c = n x a_c, which is affine in x: x . u - beta with
        # u = sum_c q'_c w_c and beta = sum_c q'_c o_c . w_c; with x = R p + t of a vertex p in the element's
        # frame, p . (R^T u) + (t . u - beta).  (Grouped so, its rounding differs from the per-column sum by
        # a few ulps of the terms, far inside the relative 1e-9 and absolute 1e-12 the rates are raised by.)
        u0 = 0.0
        u1 = 0.0
        u2 = 0.0
        beta = 0.0
        for c in range(nr):
            if moves[e, c]:
                w0 = n1 * A[c, 2] - n2 * A[c, 1]
                w1 = n2 * A[c, 0] - n0 * A[c, 2]
                w2 = n0 * A[c, 1] - n1 * A[c, 0]
                qc = qd[cols[c]]
                u0 += qc * w0
                u1 += qc * w1
                u2 += qc * w2
                beta += qc * (O[c, 0] * w0 + O[c, 1] * w1 + O[c, 2] * w2)
        r0 = He[0, 0] * u0 + He[1, 0] * u1 + He[2, 0] * u2
        r1 = He[0, 1] * u0 + He[1, 1] * u1 + He[2, 1] * u2
        r2 = He[0, 2] * u0 + He[1, 2] * u1 + He[2, 2] * u2
        off = (He[0, 3] * u0 + He[1, 3] * u1 + He[2, 3] * u2) - beta
        vmin = math.inf
        vmax = -math.inf
        for i in range(epts.shape[0]):
            vn = (epts[i, 0] * r0 + epts[i, 1] * r1 + epts[i, 2] * r2) + off
            if not vn >= vmin:
                vmin = vn
            if not vn <= vmax:
                vmax = vn
        om = 0.0
        B = 0.0
        for c in range(nr):
            if not moves[e, c]:
                continue
            j = cols[c]
            om += abs(qd[j])
            rx = centres[e, 0] - O[c, 0]
            ry = centres[e, 1] - O[c, 1]
            rz = centres[e, 2] - O[c, 2]
            D = math.sqrt(rx * rx + ry * ry + rz * rz) + rho[e] + drift[e, c]
            inner = s[j] * R[e, j]
            for k in range(s.shape[0]):
                if between[e, c, k] != 0.0:
                    inner += s[k] * R[e, k]
            B += acc[j] * R[e, j] + s[j] * (2.0 * omega[c] * D + inner)
        fwd = (-vmin if -vmin > 0.0 else 0.0) + einfl * om + Vp
        bwd = (vmax if vmax > 0.0 else 0.0) + einfl * om + Vp
        out[2] = fwd * (1.0 + 1e-9) + 1e-12
        out[3] = bwd * (1.0 + 1e-9) + 1e-12
        out[4] = B * (1.0 + 1e-9) + 1e-12
        if not (out[2] < math.inf and out[3] < math.inf and out[4] < math.inf):  # also NaN
            return -1
    return 1


@njit(cache=True)
def pair_kernel(He, epts, einfl, Hp, ppts, pinfl, centres, e, O, A, drift, h, omega, sc, R, cols, moves, rho, prism,
                s, Vp, second, qd, acc, between, out):  # pragma: no cover
    """A separated convex pair measured and certified in one call: the distance ``d`` of the element (vertex
    set ``epts`` placed by ``He``, inflated by ``einfl``) and the piece (``ppts``, ``Hp``, ``pinfl``) by
    :func:`._gjk.gjk_signed` into ``out[5]``, then :func:`certify_kernel` on its witness points into
    ``out[0:5]``; returns certify_kernel's flag, or 3 when the shapes overlap: then ``out[5]`` = ``d`` < 0
    is their signed distance, the hulls' signed distance (minus the penetration depth by EPA where the hulls
    overlap) minus both inflations -- a convex set inflated by a ball: the signed distance to it is the
    signed distance to the set minus the radius -- and nothing is certified; or 2 when the shapes touch or
    EPA does not conclude (nothing measured: the caller asks coal)."""
    return pair_into(He, epts, einfl, Hp, ppts, pinfl, centres, e, O, A, drift, h, omega, sc, R, cols, moves, rho,
                     prism, s, Vp, second, qd, acc, between, out, gjk_work(), np.empty(6), np.empty(0),
                     (0.0, math.inf))


@njit(cache=True, inline="always")
def pair_gap(He, epts, einfl, Hp, ppts, pinfl, out, S, w, warm, above):  # pragma: no cover
    """The measuring half of :func:`pair_into`: the signed distance of the pair into ``out[5]`` and flag 1 (clear:
    the GJK's witness points in ``w``, its distance between the hulls returned through ``out[4]``), 3
    (overlap) or 2 (touch, or EPA without an answer), as :func:`pair_kernel` gives them; nothing certified.
    With ``above`` [m] finite: where the GJK shows the pair at least ``above`` apart (inflations included)
    first, that lower bound in place of the distance, flag 1, no witness points (:func:`._gjk.gjk_signed_above`)."""
    if above < math.inf:
        dh = gjk_signed_above(He, epts, Hp, ppts, w, S, warm, above + einfl + pinfl)
    else:
        dh = gjk_signed_warm(He, epts, Hp, ppts, w, S, warm)
    if dh < 0.0:
        d = dh - einfl - pinfl
        if not d > -math.inf:
            return 2
        out[5] = d
        return 3
    if not dh > 0.0:
        return 2
    d = dh - einfl - pinfl
    if not d > 0.0:
        if not (d < 0.0 and d > -math.inf):
            return 2
        out[5] = d
        return 3
    out[4] = dh
    out[5] = d
    return 1


@njit(cache=True, inline="always")
def pair_into(He, epts, einfl, Hp, ppts, pinfl, centres, e, O, A, drift, h, omega, sc, R, cols, moves, rho, prism, s,
              Vp, second, qd, acc, between, out, S, w, warm, lazy):  # pragma: no cover
    """:func:`pair_kernel` with the work arrays given: ``S`` of the GJK (:func:`._gjk.gjk_work`), ``w`` (6)
    for its witness points, ``warm`` the pair's GJK warm-start record (:func:`._gjk.gjk_warm`; empty: a cold
    start); ``lazy`` as :func:`_certify` takes it (``(0.0, math.inf)``: the second-order terms always)."""
    flag = pair_gap(He, epts, einfl, Hp, ppts, pinfl, out, S, w, warm, math.inf)
    if flag != 1:
        return flag
    return pair_cover(He, epts, einfl, Hp, ppts, pinfl, centres, e, O, A, drift, h, omega, sc, R, cols, moves, rho,
                      prism, s, Vp, second, qd, acc, between, out, w, lazy)


@njit(cache=True, inline="always")
def pair_cover(He, epts, einfl, Hp, ppts, pinfl, centres, e, O, A, drift, h, omega, sc, R, cols, moves, rho, prism, s,
               Vp, second, qd, acc, between, out, w, lazy):  # pragma: no cover
    """The certifying half of :func:`pair_into`, after :func:`pair_gap` (without a threshold) gave flag 1: the
    separating-plane bound along its witness points ``w`` (the hulls' distance ``out[4]``, the pair's
    ``out[5]``) into ``out[0:5]``; returns :func:`_certify`'s flag, ``out[5]`` kept."""
    dh = out[4]
    d = out[5]
    n0 = (w[0] - w[3]) / dh
    n1 = (w[1] - w[4]) / dh
    n2 = (w[2] - w[5]) / dh
    # the witness points moved out by the inflations, pr on the element and po on the piece
    v0 = (w[0] - einfl * n0) - (w[3] + pinfl * n0)
    v1 = (w[1] - einfl * n1) - (w[4] + pinfl * n1)
    v2 = (w[2] - einfl * n2) - (w[5] + pinfl * n2)
    flag = _certify(v0, v1, v2, d, He, epts, einfl, Hp, ppts, pinfl, centres, e, O, A, drift, h, omega, sc, R, cols,
                    moves, rho, prism, s, Vp, (second, lazy[0], lazy[1]), qd, acc, between, out)
    out[5] = d
    return flag


@njit(cache=True)
def state_flags(state, lower, upper):  # pragma: no cover
    """What a sweep sample must know of a trajectory reader's answer ``state`` (4, dof) -- q, q', the speed
    bound, the acceleration bound -- as bits: 1 a position is not finite, 2 a speed bound is not finite and
    >= 0, 4 a velocity or acceleration bound is not (finite, >= 0), 8 a finite position lies outside
    [lower, upper]."""
    flags = 0
    for j in range(state.shape[1]):
        x = state[0, j]
        if not abs(x) < math.inf:
            flags |= 1
        elif x < lower[j] or x > upper[j]:
            flags |= 8
        sj = state[2, j]
        if not (sj >= 0.0 and sj < math.inf):
            flags |= 2
        if not (abs(state[1, j]) < math.inf and state[3, j] >= 0.0 and state[3, j] < math.inf):
            flags |= 4
    return flags


def warm_up() -> None:
    """Compile (or load from the cache) the kernels on tiny inputs."""
    z3 = np.zeros((1, 3))
    z = np.zeros((1, 1))
    radii_kernel(z3, z3, z3, z, np.zeros(1), 0.0, np.zeros((1, 1, 1)), z, np.zeros(1), np.ones((1, 1), np.bool_),
                 np.zeros(1, np.int64), 0.0, np.zeros((1, 1)), np.zeros((1, 1)))
    radii_ranged(z3, z3, z3, z, np.zeros(1), 0.0, np.zeros((1, 1, 1)), z, np.zeros(1), np.ones((1, 1), np.bool_),
                 np.zeros(1, np.int64), 0.0, np.zeros((1, 1)), np.zeros((1, 1)),
                 between_ranges(np.zeros((1, 1, 1))))
    normal_kernel(np.zeros(3), np.zeros(3), z3, z3, np.zeros(1), 0.0, np.zeros(1), np.zeros(1), np.zeros(1),
                  np.ones(1, np.bool_), 0.0)
    i1 = np.zeros(1, np.int64)
    eye = np.eye(4)
    certify_kernel(np.ones(3), np.zeros(3), 1.0, eye, z3, 0.0, eye.copy(), z3.copy(), 0.0,
                   z3.copy(), 0, z3.copy(), z3.copy(), z, 0.0, np.zeros(1), np.zeros(1), z, i1,
                   np.ones((1, 1), np.bool_), np.zeros(1), i1[:0], np.zeros(1), 0.0, True, np.zeros(1), np.zeros(1),
                   np.zeros((1, 1, 1)), np.zeros(5))
    state_flags(np.zeros((4, 1)), np.zeros(1), np.ones(1))
    _gjk.warm_up()
    far = eye.copy()
    far[0, 3] = 1.0
    pair_kernel(eye, z3.copy(), 0.0, far, z3.copy(), 0.0, z3.copy(), 0, z3.copy(), z3.copy(), z, 0.0, np.zeros(1),
                np.zeros(1), z, i1, np.ones((1, 1), np.bool_), np.zeros(1), i1[:0], np.zeros(1), 0.0, True,
                np.zeros(1), np.zeros(1), np.zeros((1, 1, 1)), np.zeros(6))
    prelude_kernel(np.zeros((3, 4)), i1, z3, z3.copy(), z3.copy(), z, np.zeros(1), i1, i1, np.zeros(1),
                   np.zeros((1, 1), np.bool_), np.zeros((1, 1), np.bool_), z, np.zeros(1), 0.0, np.zeros((1, 1, 1)),
                   z, np.zeros(1), np.ones((1, 1), np.bool_), i1, z, 0.0, np.zeros((1, 3)), np.zeros((1, 3)),
                   np.zeros((1, 1)), np.zeros((1, 1)), np.zeros(1), np.zeros(2), np.zeros(2),
                   between_ranges(np.zeros((1, 1, 1))))
