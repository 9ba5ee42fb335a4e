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
projection).  It stops when the support point adds no progress (relative ``GJK_REL``), repeats a simplex
point, or after ``GJK_MAX_ITER`` iterations.  :func:`gjk_distance` reports an overlap (the origin inside a
tetrahedron, or a nearest point of norm below ``GJK_TINY`` times the shapes' scale) without measuring it;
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

__all__ = ["gjk_distance", "gjk_signed", "GJK_REL", "GJK_MAX_ITER", "EPA_ABS", "EPA_REL", "warm_up"]

#: stop when |v|^2 - v.w <= GJK_REL |v|^2 (the distance is then within about GJK_REL of its lower bound)
GJK_REL = 1e-12
#: iteration cap (a polytope pair ends sooner: a support point repeats)
GJK_MAX_ITER = 64
#: a nearest point below this times the shapes' scale counts as contact (reported as overlap)
GJK_TINY = 1e-12


@njit(cache=True)
def _support(H, pts, dx, dy, dz, out, row):  # pragma: no cover
    """The world point of ``pts`` (in the frame placed by ``H``) farthest along (dx, dy, dz), into out[row]."""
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
    x, y, z = pts[bi, 0], pts[bi, 1], pts[bi, 2]
    out[row, 0] = H[0, 0] * x + H[0, 1] * y + H[0, 2] * z + H[0, 3]
    out[row, 1] = H[1, 0] * x + H[1, 1] * y + H[1, 2] * z + H[1, 3]
    out[row, 2] = H[2, 0] * x + H[2, 1] * y + H[2, 2] * z + H[2, 3]


@njit(cache=True)
def _nearest(W, m, lam):  # pragma: no cover
    """The subset mask of ``W[:m]`` whose projection of the origin is the simplex's nearest point; its
    barycentric coordinates into ``lam`` (by position in W, 0 outside the subset).  Returns 0 if none."""
    best = math.inf
    best_mask = 0
    ids = np.empty(4, np.int64)
    lt = np.empty(4)
    for mask in range(1, 1 << m):
        s = 0
        for i in range(m):
            if mask & (1 << i):
                ids[s] = i
                s += 1
        i0 = ids[0]
        y0x, y0y, y0z = W[i0, 0], W[i0, 1], W[i0, 2]
        if s == 1:
            lt[0] = 1.0
        elif s == 2:
            i1 = ids[1]
            ex, ey, ez = W[i1, 0] - y0x, W[i1, 1] - y0y, W[i1, 2] - y0z
            den = ex * ex + ey * ey + ez * ez
            if not den > 0.0:
                continue
            mu = -(y0x * ex + y0y * ey + y0z * ez) / den
            lt[0] = 1.0 - mu
            lt[1] = mu
        elif s == 3:
            i1, i2 = ids[1], ids[2]
            ax, ay, az = W[i1, 0] - y0x, W[i1, 1] - y0y, W[i1, 2] - y0z
            bx, by, bz = W[i2, 0] - y0x, W[i2, 1] - y0y, W[i2, 2] - y0z
            g00 = ax * ax + ay * ay + az * az
            g01 = ax * bx + ay * by + az * bz
            g11 = bx * bx + by * by + bz * bz
            det = g00 * g11 - g01 * g01
            if not det > 1e-12 * g00 * g11:  # (nearly) collinear: a smaller subset answers
                continue
            r0 = -(y0x * ax + y0y * ay + y0z * az)
            r1 = -(y0x * bx + y0y * by + y0z * bz)
            mu0 = (r0 * g11 - r1 * g01) / det
            mu1 = (g00 * r1 - g01 * r0) / det
            lt[0] = 1.0 - mu0 - mu1
            lt[1] = mu0
            lt[2] = mu1
        else:
            i1, i2, i3 = ids[1], ids[2], ids[3]
            ax, ay, az = W[i1, 0] - y0x, W[i1, 1] - y0y, W[i1, 2] - y0z
            bx, by, bz = W[i2, 0] - y0x, W[i2, 1] - y0y, W[i2, 2] - y0z
            cx, cy, cz = W[i3, 0] - y0x, W[i3, 1] - y0y, W[i3, 2] - y0z
            # solve [a b c] mu = -y0 by Cramer's rule
            det = ax * (by * cz - bz * cy) - bx * (ay * cz - az * cy) + cx * (ay * bz - az * by)
            scale = (math.sqrt(ax * ax + ay * ay + az * az) * math.sqrt(bx * bx + by * by + bz * bz)
                     * math.sqrt(cx * cx + cy * cy + cz * cz))
            if not abs(det) > 1e-12 * scale:  # (nearly) flat: a smaller subset answers
                continue
            px, py, pz = -y0x, -y0y, -y0z
            d0 = px * (by * cz - bz * cy) - bx * (py * cz - pz * cy) + cx * (py * bz - pz * by)
            d1 = ax * (py * cz - pz * cy) - px * (ay * cz - az * cy) + cx * (ay * pz - az * py)
            d2 = ax * (by * pz - bz * py) - bx * (ay * pz - az * py) + px * (ay * bz - az * by)
            mu0, mu1, mu2 = d0 / det, d1 / det, d2 / det
            lt[0] = 1.0 - mu0 - mu1 - mu2
            lt[1] = mu0
            lt[2] = mu1
            lt[3] = mu2
        ok = True
        for r in range(s):
            if not lt[r] >= 0.0:
                ok = False
        if not ok:
            continue
        vx = vy = vz = 0.0
        for r in range(s):
            i = ids[r]
            vx += lt[r] * W[i, 0]
            vy += lt[r] * W[i, 1]
            vz += lt[r] * W[i, 2]
        nn = vx * vx + vy * vy + vz * vz
        if nn < best:
            best = nn
            best_mask = mask
            for i in range(4):
                lam[i] = 0.0
            for r in range(s):
                lam[ids[r]] = lt[r]
    return best_mask


@njit(cache=True)
def _gjk(Ha, pa, Hb, pb, out, W, PA, PB):  # pragma: no cover
    """GJK on conv(Ha . pa) - conv(Hb . pb): the distance (> 0) with the witness points in ``out``; -2.0 when
    the origin lies inside a tetrahedron of support points (left in ``W`` with their points of A and B in
    ``PA``, ``PB``: the hulls overlap); -1.0 when the hulls touch, a simplex degenerates or a value is not
    finite."""
    sa = np.empty((1, 3))
    sb = np.empty((1, 3))
    lam = np.zeros(4)
    _support(Ha, pa, 1.0, 0.0, 0.0, sa, 0)
    _support(Hb, pb, -1.0, 0.0, 0.0, sb, 0)
    vx, vy, vz = sa[0, 0] - sb[0, 0], sa[0, 1] - sb[0, 1], sa[0, 2] - sb[0, 2]
    scale = _scale(Ha, pa, Hb, pb)
    if not scale < math.inf:  # NaN or infinite data
        return -1.0
    tiny = GJK_TINY * scale
    m = 0
    have = False  # whether lam describes v (False: v is the starting point, not a simplex point)
    for _ in range(GJK_MAX_ITER):
        vv = vx * vx + vy * vy + vz * vz
        if not vv > tiny * tiny:
            return -1.0
        _support(Ha, pa, -vx, -vy, -vz, sa, 0)
        _support(Hb, pb, vx, vy, vz, sb, 0)
        wx, wy, wz = sa[0, 0] - sb[0, 0], sa[0, 1] - sb[0, 1], sa[0, 2] - sb[0, 2]
        if have and vv - (vx * wx + vy * wy + vz * wz) <= GJK_REL * vv:
            break
        repeat = False
        for i in range(m):
            if W[i, 0] == wx and W[i, 1] == wy and W[i, 2] == wz:
                repeat = True
        if repeat and have:
            break
        if not repeat:
            W[m, 0], W[m, 1], W[m, 2] = wx, wy, wz
            PA[m, 0], PA[m, 1], PA[m, 2] = sa[0, 0], sa[0, 1], sa[0, 2]
            PB[m, 0], PB[m, 1], PB[m, 2] = sb[0, 0], sb[0, 1], sb[0, 2]
            m += 1
        mask = _nearest(W, m, lam)
        if mask == 0:
            return -1.0
        # keep the subset (compacted in place, in order)
        k = 0
        for i in range(m):
            if mask & (1 << i):
                if k != i:
                    for c in range(3):
                        W[k, c] = W[i, c]
                        PA[k, c] = PA[i, c]
                        PB[k, c] = PB[i, c]
                lam[k] = lam[i]
                k += 1
        m = k
        nx = ny = nz = 0.0
        for i in range(m):
            nx += lam[i] * W[i, 0]
            ny += lam[i] * W[i, 1]
            nz += lam[i] * W[i, 2]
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
        ax += lam[i] * PA[i, 0]
        ay += lam[i] * PA[i, 1]
        az += lam[i] * PA[i, 2]
        bx += lam[i] * PB[i, 0]
        by += lam[i] * PB[i, 1]
        bz += lam[i] * PB[i, 2]
    dx, dy, dz = ax - bx, ay - by, az - bz
    d = math.sqrt(dx * dx + dy * dy + dz * dz)
    if not (d > tiny and d < math.inf):
        return -1.0
    out[0], out[1], out[2] = ax, ay, az
    out[3], out[4], out[5] = bx, by, bz
    return d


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
def gjk_distance(Ha, pa, Hb, pb, out):  # pragma: no cover
    """Distance of conv(Ha . pa) and conv(Hb . pb) (vertex sets (n, 3) in their frames, world poses (4, 4)):
    returns it with the witness points in ``out[0:3]`` (on A) and ``out[3:6]`` (on B), or -1.0 when the hulls
    touch or overlap (or a value is not finite): then nothing is measured."""
    W = np.empty((4, 3))
    PA = np.empty((4, 3))
    PB = np.empty((4, 3))
    d = _gjk(Ha, pa, Hb, pb, out, W, PA, PB)
    return d if d > 0.0 else -1.0


@njit(cache=True)
def gjk_signed(Ha, pa, Hb, pb, out):  # pragma: no cover
    """Signed distance of conv(Ha . pa) and conv(Hb . pb): the distance (> 0) as :func:`gjk_distance`, or
    minus the penetration depth (< 0) by :func:`_epa` where the hulls overlap, with the witness points in
    ``out[0:3]`` (on A) and ``out[3:6]`` (on B) -- for an overlap the deepest points, A's minus B's being
    the translation of A's depth against the direction that separates it; NaN where the hulls touch, a value
    is not finite, or EPA does not converge (the caller asks coal)."""
    W = np.empty((4, 3))
    PA = np.empty((4, 3))
    PB = np.empty((4, 3))
    d = _gjk(Ha, pa, Hb, pb, out, W, PA, PB)
    if d > 0.0:
        return d
    if d == -2.0:
        return _epa(Ha, pa, Hb, pb, W, PA, PB, _scale(Ha, pa, Hb, pb), out)
    return math.nan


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
    sa = np.empty((1, 3))
    sb = np.empty((1, 3))
    for _ in range(EPA_MAX_ITER):
        best = -1
        for f in range(nf):
            if alive[f] and (best < 0 or D[f] < D[best]):
                best = f
        if best < 0 or not D[best] > tiny:  # the origin on (or outside) the polytope's boundary
            return math.nan
        nx, ny, nz = N[best, 0], N[best, 1], N[best, 2]
        _support(Ha, pa, nx, ny, nz, sa, 0)
        _support(Hb, pb, -nx, -ny, -nz, sb, 0)
        wx, wy, wz = sa[0, 0] - sb[0, 0], sa[0, 1] - sb[0, 1], sa[0, 2] - sb[0, 2]
        h = nx * wx + ny * wy + nz * wz
        if not h < math.inf:
            return math.nan
        if h - D[best] <= EPA_ABS * scale + EPA_REL * D[best]:
            return _epa_answer(V, VA, VB, F, best, N, D, out)
        if n_v >= nv:
            return math.nan
        V[n_v, 0], V[n_v, 1], V[n_v, 2] = wx, wy, wz
        VA[n_v, 0], VA[n_v, 1], VA[n_v, 2] = sa[0, 0], sa[0, 1], sa[0, 2]
        VB[n_v, 0], VB[n_v, 1], VB[n_v, 2] = sb[0, 0], sb[0, 1], sb[0, 2]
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
    """Compile (or load from the cache) the kernel on a tiny input."""
    pts = np.zeros((1, 3))
    H = np.eye(4)
    H2 = np.eye(4)
    H2[0, 3] = 1.0
    gjk_distance(H, pts, H2, pts.copy(), np.zeros(6))
    gjk_signed(H, pts, H2, pts.copy(), np.zeros(6))
