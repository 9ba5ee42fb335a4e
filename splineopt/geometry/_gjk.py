"""Compiled GJK and EPA (numba): the signed distance of two convex vertex sets placed by rigid transforms, with
witness points.

Used by the sweep for the exact distance of a separated convex pair (:func:`._lever_kernels.pair_kernel`).  The
certificate never rests on it: the sweep's lower bound of a pair is the separating-plane bound along the
witness direction (exact arithmetic with the support functions), which holds for any direction; this distance
only ranks the pairs, reports the clearance at the sample and tells a violation of the margin.

The algorithm is Gilbert-Johnson-Keerthi on the Minkowski difference ``A - B`` of the placed hulls: the
simplex's point nearest the origin is found by projecting the origin onto the affine hull of every subset of
the simplex (at most 15) and keeping the nearest projection whose barycentric coordinates are all >= 0 (the
point of least norm of a polytope lies in the relative interior of one of its faces, where it is that face's
projection; :func:`._simplex.nearest_subset`).  It stops when the support point adds no progress
(relative ``GJK_REL``), repeats a simplex point, or after ``GJK_MAX_ITER`` iterations.  :func:`gjk_distance`
reports an overlap (the origin inside a tetrahedron, or a nearest point of norm below ``GJK_TINY`` times the
shapes' scale) without measuring it;
:func:`gjk_signed` measures the penetration depth from GJK's tetrahedron with the expanding polytope
algorithm (:func:`_epa`: the face of the polytope nearest the origin is pushed out by the support point
along its normal until that adds less than ``EPA_ABS`` + ``EPA_REL`` of the depth; the depth lies between the
nearest face's distance and the support value, since the polytope lies inside A - B), and leaves touching
hulls and an EPA that does not conclude to the caller (coal).  Checked against coal's EPA (to 1e-9 on random
boxes and hulls) and against the closed form of axis-aligned boxes (tests/test_epa.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._simplex import nearest_subset

__all__ = ["gjk_distance", "gjk_signed", "gjk_distance_into", "gjk_signed_into", "gjk_distance_warm",
           "gjk_signed_warm", "gjk_work", "gjk_warm", "WARM_LEN", "WORK_ROWS", "GJK_REL",
           "GJK_MAX_ITER", "EPA_ABS", "EPA_REL", "warm_up"]

#: stop when |v|^2 - v.w <= GJK_REL |v|^2 (the distance is then within about GJK_REL of its lower bound)
GJK_REL = 1e-12
#: iteration cap (a polytope pair ends sooner: a support point repeats)
GJK_MAX_ITER = 64
#: a nearest point below this times the shapes' scale counts as contact (reported as overlap)
GJK_TINY = 1e-12


#: the rows of a GJK work array (:func:`gjk_work`, shape (WORK_ROWS, 4)): the simplex's points of A - B
#: (rows 0-3, columns 0-2), their points of A (4-7) and of B (8-11), their barycentric coordinates (row 12),
#: the indices of their vertices of A (row 13) and of B (row 14)
_PA, _PB, _LAM, _IA, _IB, WORK_ROWS = 4, 8, 12, 13, 14, 15
#: a warm-start record's length (:func:`gjk_warm`): m <= 3 points of the last simplex, their A, then B indices,
#: then the sum of the absolute coordinates of both vertex sets (the part of :func:`_scale` that does not move)
#: and the vertex counts it was summed for (``1 + na + nb * 2**20``; 0: not summed yet)
WARM_LEN = 9
_W_SUM, _W_KEY = 7, 8


@njit(cache=True)
def gjk_work():  # pragma: no cover
    """A work array for :func:`gjk_signed_into` and :func:`gjk_distance_into` (reusable, any contents)."""
    return np.empty((WORK_ROWS, 4))


@njit(cache=True)
def gjk_warm(n):  # pragma: no cover
    """``n`` empty warm-start records (n, :data:`WARM_LEN`) of the ``*_warm`` GJKs, one per pair of vertex sets."""
    return np.zeros((n, WARM_LEN))


@njit(cache=True, inline="always")
def _support_index(H, pts, dx, dy, dz):  # pragma: no cover
    """The index of the point of ``pts`` (in the frame placed by ``H``) farthest along (dx, dy, dz) (the first
    of equal ones)."""
    lx = H[0, 0] * dx + H[1, 0] * dy + H[2, 0] * dz
    ly = H[0, 1] * dx + H[1, 1] * dy + H[2, 1] * dz
    lz = H[0, 2] * dx + H[1, 2] * dy + H[2, 2] * dz
    best = -math.inf
    bi = 0
    for i in range(pts.shape[0]):
        v = pts[i, 0] * lx + pts[i, 1] * ly + pts[i, 2] * lz
        if v > best:
            best = v
            bi = i
    return bi


@njit(cache=True, inline="always")
def _placed(H, pts, i):  # pragma: no cover
    """The world point of ``pts[i]`` (in the frame placed by ``H``)."""
    x, y, z = pts[i, 0], pts[i, 1], pts[i, 2]
    return (H[0, 0] * x + H[0, 1] * y + H[0, 2] * z + H[0, 3],
            H[1, 0] * x + H[1, 1] * y + H[1, 2] * z + H[1, 3],
            H[2, 0] * x + H[2, 1] * y + H[2, 2] * z + H[2, 3])


@njit(cache=True, inline="always")
def _support_point(H, pts, dx, dy, dz):  # pragma: no cover
    """The world point of ``pts`` farthest along (dx, dy, dz): :func:`_placed` of :func:`_support_index`."""
    return _placed(H, pts, _support_index(H, pts, dx, dy, dz))


@njit(cache=True, inline="always")
def _push(S, m, sax, say, saz, sbx, sby, sbz, ia, ib):  # pragma: no cover
    """Append the support pair (a, b) with its vertex indices to the simplex ``S[:m]`` unless its point a - b
    is there already: ``(repeat, m)``."""
    wx, wy, wz = sax - sbx, say - sby, saz - sbz
    for i in range(m):
        if S[i, 0] == wx and S[i, 1] == wy and S[i, 2] == wz:
            return True, m
    S[m, 0], S[m, 1], S[m, 2] = wx, wy, wz
    S[_PA + m, 0], S[_PA + m, 1], S[_PA + m, 2] = sax, say, saz
    S[_PB + m, 0], S[_PB + m, 1], S[_PB + m, 2] = sbx, sby, sbz
    S[_IA, m], S[_IB, m] = ia, ib
    return False, m + 1


@njit(cache=True, inline="always")
def _keep(S, lam, m, mask):  # pragma: no cover
    """Keep the simplex points of ``mask`` (compacted in place, in order, with their coordinates ``lam``) and
    return their nearest point, ``(k, x, y, z)`` with k the number kept."""
    k = 0
    for i in range(m):
        if mask & (1 << i):
            if k != i:
                for c in range(3):
                    S[k, c] = S[i, c]
                    S[_PA + k, c] = S[_PA + i, c]
                    S[_PB + k, c] = S[_PB + i, c]
                S[_IA, k], S[_IB, k] = S[_IA, i], S[_IB, i]
            lam[k] = lam[i]
            k += 1
    nx = ny = nz = 0.0
    for i in range(k):
        nx += lam[i] * S[i, 0]
        ny += lam[i] * S[i, 1]
        nz += lam[i] * S[i, 2]
    return k, nx, ny, nz


@njit(cache=True)
def _gjk(Ha, pa, Hb, pb, out, S, warm, above):  # pragma: no cover
    """GJK on conv(Ha . pa) - conv(Hb . pb): the distance (> 0) with the witness points in ``out``; -2.0 when
    the origin lies inside a tetrahedron of support points (left in rows 0-3 of the work array ``S`` (see
    :data:`WORK_ROWS`) with their points of A and B in rows 4-7 and 8-11: the hulls overlap); -1.0 when the
    hulls touch, a simplex degenerates or a value is not finite.

    ``warm``: a warm-start record (:data:`WARM_LEN` entries, or none: a cold start).  Holding the vertex
    indices of an earlier query's last simplex (of the same vertex sets), the simplex starts from those vertices
    at the present poses -- points of A - B, from which GJK converges as from any start, the same stopping rule
    deciding (a nearby pose: usually one support step).  An unusable record (indices out of range, a degenerate
    start) gives the cold start.  The record is left with this query's last simplex on a distance, else empty.
    It also keeps the vertex sets' sum of absolute coordinates (the part of the tolerances' scale that does not
    move), summed again when the vertex counts differ from those it was summed for.

    ``above`` [m]: where a support step shows the hulls at least that far apart -- ``v . w / |v|`` is a lower
    bound of their distance for any point ``v`` of A - B and its support point ``w`` along ``-v`` -- the query
    stops there and returns that bound (>= ``above``; no witness points; the record keeps the simplex so far)."""
    lam = S[_LAM]
    keep = warm.shape[0] >= WARM_LEN
    mw = 0
    if keep:
        if warm[0] >= 1.0 and warm[0] <= 3.0:
            mw = int(warm[0])
        warm[0] = 0.0  # emptied unless this query ends with a distance
        key = 1.0 + pa.shape[0] + pb.shape[0] * 1048576.0
        if warm[_W_KEY] != key:  # the vertex sets' part of the scale, summed once per record
            warm[_W_SUM] = _points_scale(pa) + _points_scale(pb)
            warm[_W_KEY] = key
        scale = (abs(Ha[0, 3]) + abs(Ha[1, 3]) + abs(Ha[2, 3]) + abs(Hb[0, 3]) + abs(Hb[1, 3]) + abs(Hb[2, 3])
                 + warm[_W_SUM])
    else:
        scale = _scale(Ha, pa, Hb, pb)
    if not scale < math.inf:  # NaN or infinite data
        return -1.0
    tiny = GJK_TINY * scale
    m = 0
    have = False  # whether lam describes v (False: v is the starting point, not a simplex point)
    vx = vy = vz = 0.0
    if mw > 0:
        na, nb = pa.shape[0], pb.shape[0]
        usable = True
        for i in range(mw):
            ia, ib = warm[1 + i], warm[4 + i]
            if not (ia >= 0.0 and ia < na and ib >= 0.0 and ib < nb):
                usable = False
        if usable:
            for i in range(mw):
                ia, ib = int(warm[1 + i]), int(warm[4 + i])
                sax, say, saz = _placed(Ha, pa, ia)
                sbx, sby, sbz = _placed(Hb, pb, ib)
                _, m = _push(S, m, sax, say, saz, sbx, sby, sbz, ia, ib)
            mask = nearest_subset(S, m, lam)
            if mask != 0:
                m, vx, vy, vz = _keep(S, lam, m, mask)
                have = vx * vx + vy * vy + vz * vz > tiny * tiny
            if not have:  # the cold start
                m = 0
                vx = vy = vz = 0.0
    if not have:
        ax0, ay0, az0 = _support_point(Ha, pa, 1.0, 0.0, 0.0)
        bx0, by0, bz0 = _support_point(Hb, pb, -1.0, 0.0, 0.0)
        vx, vy, vz = ax0 - bx0, ay0 - by0, az0 - bz0
    for _ in range(GJK_MAX_ITER):
        vv = vx * vx + vy * vy + vz * vz
        if not vv > tiny * tiny:
            return -1.0
        ia = _support_index(Ha, pa, -vx, -vy, -vz)
        ib = _support_index(Hb, pb, vx, vy, vz)
        sax, say, saz = _placed(Ha, pa, ia)
        sbx, sby, sbz = _placed(Hb, pb, ib)
        wx, wy, wz = sax - sbx, say - sby, saz - sbz
        vw = vx * wx + vy * wy + vz * wz
        if vw > 0.0 and vw * vw >= above * above * vv:  # at least ``above`` apart: the bound answers
            if keep and have:
                _record(warm, S, m)
            return vw / math.sqrt(vv)
        if have and vv - vw <= GJK_REL * vv:
            break
        repeat, m = _push(S, m, sax, say, saz, sbx, sby, sbz, ia, ib)
        if repeat and have:
            break
        mask = nearest_subset(S, m, lam)
        if mask == 0:
            return -1.0
        m, nx, ny, nz = _keep(S, lam, m, mask)  # the subset kept (compacted in place, in order)
        if m == 4:  # the origin inside the tetrahedron: overlap
            return -2.0
        nn = nx * nx + ny * ny + nz * nz
        if have and not nn < vv:  # no progress (rounding): v is as near as it gets
            break
        vx, vy, vz = nx, ny, nz
        have = True
    if not have:
        return -1.0
    ax = ay = az = bx = by = bz = 0.0
    for i in range(m):
        ax += lam[i] * S[_PA + i, 0]
        ay += lam[i] * S[_PA + i, 1]
        az += lam[i] * S[_PA + i, 2]
        bx += lam[i] * S[_PB + i, 0]
        by += lam[i] * S[_PB + i, 1]
        bz += lam[i] * S[_PB + i, 2]
    dx, dy, dz = ax - bx, ay - by, az - bz
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not (d > tiny and d < math.inf):
        return -1.0
    out[0], out[1], out[2] = ax, ay, az
    out[3], out[4], out[5] = bx, by, bz
    if keep:
        _record(warm, S, m)
    return d


@njit(cache=True, inline="always")
def _record(warm, S, m):  # pragma: no cover
    """Keep the ``m`` points of the simplex in the work array ``S`` as the warm-start record ``warm``."""
    warm[0] = m
    for i in range(m):
        warm[1 + i] = S[_IA, i]
        warm[4 + i] = S[_IB, i]


@njit(cache=True)
def _points_scale(pts):  # pragma: no cover
    """The sum of the absolute coordinates of a vertex set (its part of :func:`_scale`)."""
    acc = 0.0
    for i in range(pts.shape[0]):
        acc += abs(pts[i, 0]) + abs(pts[i, 1]) + abs(pts[i, 2])
    return acc


@njit(cache=True)
def _scale(Ha, pa, Hb, pb):  # pragma: no cover
    """A length scale of the pair (sum of absolute coordinates): the tolerances are relative to it."""
    scale = abs(Ha[0, 3]) + abs(Ha[1, 3]) + abs(Ha[2, 3]) + abs(Hb[0, 3]) + abs(Hb[1, 3]) + abs(Hb[2, 3])
    for i in range(pa.shape[0]):
        scale += abs(pa[i, 0]) + abs(pa[i, 1]) + abs(pa[i, 2])
    for i in range(pb.shape[0]):
        scale += abs(pb[i, 0]) + abs(pb[i, 1]) + abs(pb[i, 2])
    return scale


@njit(cache=True)
def gjk_distance_into(Ha, pa, Hb, pb, out, S):  # pragma: no cover
    """:func:`gjk_distance` with the work array ``S`` (:func:`gjk_work`) given."""
    return gjk_distance_warm(Ha, pa, Hb, pb, out, S, S[_IA, :0])


@njit(cache=True, inline="always")
def gjk_distance_above(Ha, pa, Hb, pb, out, S, warm, above):  # pragma: no cover
    """:func:`gjk_distance_warm` that stops as soon as it shows the hulls at least ``above`` [m] (> 0) apart: then
    it returns that lower bound of their distance (>= ``above``) and no witness points (see :func:`_gjk`)."""
    d = _gjk(Ha, pa, Hb, pb, out, S, warm, above)
    return d if d > 0.0 else -1.0


@njit(cache=True)
def gjk_distance_warm(Ha, pa, Hb, pb, out, S, warm):  # pragma: no cover
    """:func:`gjk_distance_into` started from the warm-start record ``warm`` of the pair (a row of
    :func:`gjk_warm`; see :func:`_gjk`), which it updates: the same distance to rounding."""
    return gjk_distance_above(Ha, pa, Hb, pb, out, S, warm, math.inf)


@njit(cache=True)
def gjk_distance(Ha, pa, Hb, pb, out):  # pragma: no cover
    """Distance of conv(Ha . pa) and conv(Hb . pb) (vertex sets (n, 3) in their frames, world poses (4, 4)):
    returns it with the witness points in ``out[0:3]`` (on A) and ``out[3:6]`` (on B), or -1.0 when the hulls
    touch or overlap (or a value is not finite): then nothing is measured."""
    return gjk_distance_into(Ha, pa, Hb, pb, out, gjk_work())


@njit(cache=True)
def gjk_signed_into(Ha, pa, Hb, pb, out, S):  # pragma: no cover
    """:func:`gjk_signed` with the work array ``S`` (:func:`gjk_work`) given."""
    return gjk_signed_warm(Ha, pa, Hb, pb, out, S, S[_IA, :0])


@njit(cache=True, inline="always")
def gjk_signed_above(Ha, pa, Hb, pb, out, S, warm, above):  # pragma: no cover
    """:func:`gjk_signed_warm` that stops as soon as it shows the hulls at least ``above`` [m] (> 0) apart: then
    it returns that lower bound of their distance (>= ``above``) and no witness points (see :func:`_gjk`); a
    distance below ``above``, an overlap or a contact come as from :func:`gjk_signed_warm`."""
    d = _gjk(Ha, pa, Hb, pb, out, S, warm, above)
    if d > 0.0:
        return d
    if d == -2.0:
        return _epa(Ha, pa, Hb, pb, S[0:4], S[_PA:_PA + 4], S[_PB:_PB + 4], _scale(Ha, pa, Hb, pb), out)
    return math.nan


@njit(cache=True)
def gjk_signed_warm(Ha, pa, Hb, pb, out, S, warm):  # pragma: no cover
    """:func:`gjk_signed_into` started from the warm-start record ``warm`` of the pair (a row of
    :func:`gjk_warm`; see :func:`_gjk`), which it updates: the same signed distance to rounding."""
    return gjk_signed_above(Ha, pa, Hb, pb, out, S, warm, math.inf)


@njit(cache=True)
def gjk_signed(Ha, pa, Hb, pb, out):  # pragma: no cover
    """Signed distance of conv(Ha . pa) and conv(Hb . pb): the distance (> 0) as :func:`gjk_distance`, or
    minus the penetration depth (< 0) by :func:`_epa` where the hulls overlap, with the witness points in
    ``out[0:3]`` (on A) and ``out[3:6]`` (on B) -- for an overlap the deepest points, A's minus B's being
    the translation of A's depth against the direction that separates it; NaN where the hulls touch, a value
    is not finite, or EPA does not converge (the caller asks coal)."""
    return gjk_signed_into(Ha, pa, Hb, pb, out, gjk_work())


#: EPA stops when the support value along the nearest face's normal exceeds that face's distance by at most
#: EPA_ABS + EPA_REL times it [m]; at most EPA_MAX_ITER expansions, EPA_MAX_FACES faces
EPA_ABS, EPA_REL, EPA_MAX_ITER, EPA_MAX_FACES = 1e-12, 1e-10, 96, 512


@njit(cache=True)
def _face(V, i, j, k, F, N, D, f):  # pragma: no cover
    """Face f = (i, j, k) of the polytope: its unit normal (right-handed from the winding) and the distance
    of its plane from the origin; False where it is degenerate."""
    ax, ay, az = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
    bx, by, bz = V[k, 0] - V[i, 0], V[k, 1] - V[i, 1], V[k, 2] - V[i, 2]
    nx, ny, nz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    nn = math.sqrt(nx * nx + ny * ny + nz * nz)
    if not nn > 0.0:
        return False
    nx, ny, nz = nx / nn, ny / nn, nz / nn
    F[f, 0], F[f, 1], F[f, 2] = i, j, k
    N[f, 0], N[f, 1], N[f, 2] = nx, ny, nz
    D[f] = nx * V[i, 0] + ny * V[i, 1] + nz * V[i, 2]
    return True


@njit(cache=True)
def _epa(Ha, pa, Hb, pb, W, PA, PB, scale, out):  # pragma: no cover
    """The expanding polytope algorithm from GJK's tetrahedron ``W`` (support points of A - B around the
    origin, their points of A and B in ``PA``, ``PB``): minus the penetration depth of the hulls (< 0), with
    the deepest points of A and B in ``out`` (A's minus B's: the nearest point of the boundary of A - B to
    the origin); NaN where a face degenerates, the origin is not strictly inside, or it does not converge."""
    nv = EPA_MAX_ITER + 4
    V = np.empty((nv, 3))
    VA = np.empty((nv, 3))
    VB = np.empty((nv, 3))
    F = np.empty((EPA_MAX_FACES, 3), np.int64)
    N = np.empty((EPA_MAX_FACES, 3))
    D = np.empty(EPA_MAX_FACES)
    alive = np.zeros(EPA_MAX_FACES, np.bool_)
    for i in range(4):
        for c in range(3):
            V[i, c], VA[i, c], VB[i, c] = W[i, c], PA[i, c], PB[i, c]
    tiny = GJK_TINY * scale
    # the tetrahedron's faces, each wound so that its normal points away from the opposite vertex
    nf = 0
    for f, (i, j, k, o) in enumerate(((0, 1, 2, 3), (0, 3, 1, 2), (0, 2, 3, 1), (1, 3, 2, 0))):
        if not _face(V, i, j, k, F, N, D, f):
            return math.nan
        if N[f, 0] * V[o, 0] + N[f, 1] * V[o, 1] + N[f, 2] * V[o, 2] > D[f]:
            if not _face(V, i, k, j, F, N, D, f):
                return math.nan
        alive[f] = True
        nf += 1
    n_v = 4
    edges = np.empty((3 * EPA_MAX_FACES, 2), np.int64)
    for _ in range(EPA_MAX_ITER):
        best = -1
        for f in range(nf):
            if alive[f] and (best < 0 or D[f] < D[best]):
                best = f
        if best < 0 or not D[best] > tiny:  # the origin on (or outside) the polytope's boundary
            return math.nan
        nx, ny, nz = N[best, 0], N[best, 1], N[best, 2]
        sax, say, saz = _support_point(Ha, pa, nx, ny, nz)
        sbx, sby, sbz = _support_point(Hb, pb, -nx, -ny, -nz)
        wx, wy, wz = sax - sbx, say - sby, saz - sbz
        h = nx * wx + ny * wy + nz * wz
        if not h < math.inf:
            return math.nan
        if h - D[best] <= EPA_ABS * scale + EPA_REL * D[best]:
            return _epa_answer(V, VA, VB, F, best, N, D, out)
        if n_v >= nv:
            return math.nan
        V[n_v, 0], V[n_v, 1], V[n_v, 2] = wx, wy, wz
        VA[n_v, 0], VA[n_v, 1], VA[n_v, 2] = sax, say, saz
        VB[n_v, 0], VB[n_v, 1], VB[n_v, 2] = sbx, sby, sbz
        # remove the faces the new point sees; their edges that only one of them holds are the horizon
        ne = 0
        for f in range(nf):
            if alive[f] and N[f, 0] * wx + N[f, 1] * wy + N[f, 2] * wz - D[f] > 0.0:
                alive[f] = False
                for r in range(3):
                    a, b = F[f, r], F[f, (r + 1) % 3]
                    shared = -1
                    for x in range(ne):
                        if edges[x, 0] == b and edges[x, 1] == a:
                            shared = x
                            break
                    if shared >= 0:  # the reverse edge: interior to the removed region
                        edges[shared, 0] = edges[ne - 1, 0]
                        edges[shared, 1] = edges[ne - 1, 1]
                        ne -= 1
                    else:
                        edges[ne, 0], edges[ne, 1] = a, b
                        ne += 1
        if nf + ne > EPA_MAX_FACES or ne < 3:
            return math.nan
        for x in range(ne):
            if not _face(V, edges[x, 0], edges[x, 1], n_v, F, N, D, nf):
                return math.nan
            if D[nf] < -tiny:  # rounding put the origin outside: give up
                return math.nan
            alive[nf] = True
            nf += 1
        n_v += 1
    return math.nan


@njit(cache=True)
def _epa_answer(V, VA, VB, F, f, N, D, out):  # pragma: no cover
    """The nearest boundary point of face f (the origin's projection D[f] N[f], in barycentric coordinates of
    the face) mapped to A and B."""
    i, j, k = F[f, 0], F[f, 1], F[f, 2]
    px, py, pz = D[f] * N[f, 0], D[f] * N[f, 1], D[f] * N[f, 2]
    ax, ay, az = V[j, 0] - V[i, 0], V[j, 1] - V[i, 1], V[j, 2] - V[i, 2]
    bx, by, bz = V[k, 0] - V[i, 0], V[k, 1] - V[i, 1], V[k, 2] - V[i, 2]
    cx, cy, cz = px - V[i, 0], py - V[i, 1], pz - V[i, 2]
    g00 = ax * ax + ay * ay + az * az
    g01 = ax * bx + ay * by + az * bz
    g11 = bx * bx + by * by + bz * bz
    r0 = cx * ax + cy * ay + cz * az
    r1 = cx * bx + cy * by + cz * bz
    det = g00 * g11 - g01 * g01
    if not det > 0.0:
        return math.nan
    mu1 = (r0 * g11 - r1 * g01) / det
    mu2 = (g00 * r1 - g01 * r0) / det
    mu0 = 1.0 - mu1 - mu2
    for c in range(3):
        out[c] = mu0 * VA[i, c] + mu1 * VA[j, c] + mu2 * VA[k, c]
        out[3 + c] = mu0 * VB[i, c] + mu1 * VB[j, c] + mu2 * VB[k, c]
    return -D[f]


def warm_up() -> None:
    """Compile (or load from the cache) the kernels on a tiny input."""
    pts = np.zeros((1, 3))
    H = np.eye(4)
    H2 = np.eye(4)
    H2[0, 3] = 1.0
    gjk_distance(H, pts, H2, pts.copy(), np.zeros(6))
    gjk_signed(H, pts, H2, pts.copy(), np.zeros(6))
    gjk_distance_into(H, pts, H2, pts.copy(), np.zeros(6), gjk_work())
    gjk_signed_into(H, pts, H2, pts.copy(), np.zeros(6), gjk_work())
    warm = gjk_warm(1)
    gjk_distance_warm(H, pts, H2, pts.copy(), np.zeros(6), gjk_work(), warm[0])
    gjk_signed_warm(H, pts, H2, pts.copy(), np.zeros(6), gjk_work(), warm[0])
