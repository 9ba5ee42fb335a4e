"""The nearest point of a GJK simplex to the origin (numba): the subset of up to four points of the Minkowski
difference whose projection of the origin lies in its own relative interior, with its barycentric coordinates
(:func:`nearest_subset`; used by :func:`._gjk._gjk`)."""

from __future__ import annotations

import math

from numba import njit

__all__ = ["nearest_subset"]


@njit(cache=True, inline="always")
def _vertex(W, i):  # pragma: no cover
    """The subset {i}: its squared norm (its projection is the point)."""
    x, y, z = 0.0 + 1.0 * W[i, 0], 0.0 + 1.0 * W[i, 1], 0.0 + 1.0 * W[i, 2]
    return x * x + y * y + z * z


@njit(cache=True, inline="always")
def _diff(W, i, j):  # pragma: no cover
    """The difference ``e = W[j] - W[i]`` of two points, ``e.e`` and ``-W[i].e``."""
    ex, ey, ez = W[j, 0] - W[i, 0], W[j, 1] - W[i, 1], W[j, 2] - W[i, 2]
    return ex, ey, ez, ex * ex + ey * ey + ez * ez, -(W[i, 0] * ex + W[i, 1] * ey + W[i, 2] * ez)


@njit(cache=True, inline="always")
def _edge(W, i, j, ex, ey, ez, den, r):  # pragma: no cover
    """The subset {i, j} (``e = W[j] - W[i]``, ``den = e.e``, ``r = -W[i].e``): (feasible, squared norm of the
    projection, its coordinates of i and j)."""
    if not den > 0.0:
        return False, 0.0, 0.0, 0.0
    mu = r / den
    l0 = 1.0 - mu
    if not (l0 >= 0.0 and mu >= 0.0):
        return False, 0.0, 0.0, 0.0
    vx = (0.0 + l0 * W[i, 0]) + mu * W[j, 0]
    vy = (0.0 + l0 * W[i, 1]) + mu * W[j, 1]
    vz = (0.0 + l0 * W[i, 2]) + mu * W[j, 2]
    return True, vx * vx + vy * vy + vz * vz, l0, mu


@njit(cache=True, inline="always")
def _triangle(W, i, j, k, g00, g01, g11, r0, r1):  # pragma: no cover
    """The subset {i, j, k} (with ``a = W[j] - W[i]``, ``b = W[k] - W[i]``: ``g00 = a.a``, ``g01 = a.b``,
    ``g11 = b.b``, ``r0 = -W[i].a``, ``r1 = -W[i].b``): (feasible, squared norm, coordinates of i, j, k)."""
    det = g00 * g11 - g01 * g01
    if not det > 1e-12 * g00 * g11:  # (nearly) collinear: a smaller subset answers
        return False, 0.0, 0.0, 0.0, 0.0
    mu0 = (r0 * g11 - r1 * g01) / det
    mu1 = (g00 * r1 - g01 * r0) / det
    l0 = 1.0 - mu0 - mu1
    if not (l0 >= 0.0 and mu0 >= 0.0 and mu1 >= 0.0):
        return False, 0.0, 0.0, 0.0, 0.0
    vx = ((0.0 + l0 * W[i, 0]) + mu0 * W[j, 0]) + mu1 * W[k, 0]
    vy = ((0.0 + l0 * W[i, 1]) + mu0 * W[j, 1]) + mu1 * W[k, 1]
    vz = ((0.0 + l0 * W[i, 2]) + mu0 * W[j, 2]) + mu1 * W[k, 2]
    return True, vx * vx + vy * vy + vz * vz, l0, mu0, mu1


@njit(cache=True, inline="always")
def _tetrahedron(W, ax, ay, az, bx, by, bz, cx, cy, cz, naa, nbb, ncc):  # pragma: no cover
    """The subset {0, 1, 2, 3} (``a, b, c = W[1..3] - W[0]``, ``naa = a.a`` ...): (feasible, squared norm,
    coordinates)."""
    y0x, y0y, y0z = W[0, 0], W[0, 1], W[0, 2]
    # solve [a b c] mu = -y0 by Cramer's rule
    det = ax * (by * cz - bz * cy) - bx * (ay * cz - az * cy) + cx * (ay * bz - az * by)
    scale = math.sqrt(naa) * math.sqrt(nbb) * math.sqrt(ncc)
    if not abs(det) > 1e-12 * scale:  # (nearly) flat: a smaller subset answers
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    px, py, pz = -y0x, -y0y, -y0z
    d0 = px * (by * cz - bz * cy) - bx * (py * cz - pz * cy) + cx * (py * bz - pz * by)
    d1 = ax * (py * cz - pz * cy) - px * (ay * cz - az * cy) + cx * (ay * pz - az * py)
    d2 = ax * (by * pz - bz * py) - bx * (ay * pz - az * py) + px * (ay * bz - az * by)
    mu0, mu1, mu2 = d0 / det, d1 / det, d2 / det
    l0 = 1.0 - mu0 - mu1 - mu2
    if not (l0 >= 0.0 and mu0 >= 0.0 and mu1 >= 0.0 and mu2 >= 0.0):
        return False, 0.0, 0.0, 0.0, 0.0, 0.0
    vx = (((0.0 + l0 * W[0, 0]) + mu0 * W[1, 0]) + mu1 * W[2, 0]) + mu2 * W[3, 0]
    vy = (((0.0 + l0 * W[0, 1]) + mu0 * W[1, 1]) + mu1 * W[2, 1]) + mu2 * W[3, 1]
    vz = (((0.0 + l0 * W[0, 2]) + mu0 * W[1, 2]) + mu1 * W[2, 2]) + mu2 * W[3, 2]
    return True, vx * vx + vy * vy + vz * vz, l0, mu0, mu1, mu2


@njit(cache=True, inline="always")
def nearest_subset(W, m, lam):  # pragma: no cover
    """The subset mask of ``W[:m]`` (m <= 4) whose projection of the origin is the simplex's nearest point;
    its barycentric coordinates into ``lam[:4]`` (by position in W, 0 outside the subset).  Returns 0 if
    none.

    Every subset is tried, in the order of its mask (the first of equally near ones is kept), and kept where
    its projection's coordinates are all >= 0; the projection onto a subset's affine hull is solved from the
    differences to its first point (the normal equations; Cramer's rule for four points), and a subset whose
    system is (nearly) singular is skipped (a smaller one answers).  The differences and their products are
    formed once per pair and shared by the subsets holding it."""
    if m < 1:
        return 0
    best = math.inf
    best_mask = 0
    b0 = b1 = b2 = b3 = 0.0
    # mask 1: {0}
    nn = _vertex(W, 0)
    if nn < best:
        best, best_mask, b0, b1, b2, b3 = nn, 1, 1.0, 0.0, 0.0, 0.0
    if m >= 2:
        e01x, e01y, e01z, n01, r01 = _diff(W, 0, 1)
        nn = _vertex(W, 1)  # mask 2
        if nn < best:
            best, best_mask, b0, b1, b2, b3 = nn, 2, 0.0, 1.0, 0.0, 0.0
        ok, nn, l0, l1 = _edge(W, 0, 1, e01x, e01y, e01z, n01, r01)  # mask 3
        if ok and nn < best:
            best, best_mask, b0, b1, b2, b3 = nn, 3, l0, l1, 0.0, 0.0
        if m >= 3:
            e02x, e02y, e02z, n02, r02 = _diff(W, 0, 2)
            e12x, e12y, e12z, n12, r12 = _diff(W, 1, 2)
            nn = _vertex(W, 2)  # mask 4
            if nn < best:
                best, best_mask, b0, b1, b2, b3 = nn, 4, 0.0, 0.0, 1.0, 0.0
            ok, nn, l0, l1 = _edge(W, 0, 2, e02x, e02y, e02z, n02, r02)  # mask 5
            if ok and nn < best:
                best, best_mask, b0, b1, b2, b3 = nn, 5, l0, 0.0, l1, 0.0
            ok, nn, l0, l1 = _edge(W, 1, 2, e12x, e12y, e12z, n12, r12)  # mask 6
            if ok and nn < best:
                best, best_mask, b0, b1, b2, b3 = nn, 6, 0.0, l0, l1, 0.0
            g = e01x * e02x + e01y * e02y + e01z * e02z
            ok, nn, l0, l1, l2 = _triangle(W, 0, 1, 2, n01, g, n02, r01, r02)  # mask 7
            if ok and nn < best:
                best, best_mask, b0, b1, b2, b3 = nn, 7, l0, l1, l2, 0.0
            if m >= 4:
                e03x, e03y, e03z, n03, r03 = _diff(W, 0, 3)
                e13x, e13y, e13z, n13, r13 = _diff(W, 1, 3)
                e23x, e23y, e23z, n23, r23 = _diff(W, 2, 3)
                nn = _vertex(W, 3)  # mask 8
                if nn < best:
                    best, best_mask, b0, b1, b2, b3 = nn, 8, 0.0, 0.0, 0.0, 1.0
                ok, nn, l0, l1 = _edge(W, 0, 3, e03x, e03y, e03z, n03, r03)  # mask 9
                if ok and nn < best:
                    best, best_mask, b0, b1, b2, b3 = nn, 9, l0, 0.0, 0.0, l1
                ok, nn, l0, l1 = _edge(W, 1, 3, e13x, e13y, e13z, n13, r13)  # mask 10
                if ok and nn < best:
                    best, best_mask, b0, b1, b2, b3 = nn, 10, 0.0, l0, 0.0, l1
                g = e01x * e03x + e01y * e03y + e01z * e03z
                ok, nn, l0, l1, l2 = _triangle(W, 0, 1, 3, n01, g, n03, r01, r03)  # mask 11
                if ok and nn < best:
                    best, best_mask, b0, b1, b2, b3 = nn, 11, l0, l1, 0.0, l2
                ok, nn, l0, l1 = _edge(W, 2, 3, e23x, e23y, e23z, n23, r23)  # mask 12
                if ok and nn < best:
                    best, best_mask, b0, b1, b2, b3 = nn, 12, 0.0, 0.0, l0, l1
                g = e02x * e03x + e02y * e03y + e02z * e03z
                ok, nn, l0, l1, l2 = _triangle(W, 0, 2, 3, n02, g, n03, r02, r03)  # mask 13
                if ok and nn < best:
                    best, best_mask, b0, b1, b2, b3 = nn, 13, l0, 0.0, l1, l2
                g = e12x * e13x + e12y * e13y + e12z * e13z
                ok, nn, l0, l1, l2 = _triangle(W, 1, 2, 3, n12, g, n13, r12, r13)  # mask 14
                if ok and nn < best:
                    best, best_mask, b0, b1, b2, b3 = nn, 14, 0.0, l0, l1, l2
                ok, nn, l0, l1, l2, l3 = _tetrahedron(W, e01x, e01y, e01z, e02x, e02y, e02z, e03x, e03y, e03z,
                                                      n01, n02, n03)  # mask 15
                if ok and nn < best:
                    best, best_mask, b0, b1, b2, b3 = nn, 15, l0, l1, l2, l3
    lam[0] = b0
    lam[1] = b1
    lam[2] = b2
    lam[3] = b3
    return best_mask
