"""Compiled placements (numba) of the sweep driver (:mod:`._sweep_driver`) and the planner's compiled queries
(:mod:`._query_kernels`): forward kinematics of a tree of one-dof joints in pinocchio's static-regressor layout
(:func:`fk_kernel`), the elements' bounding-sphere centres from it (:func:`_centres`), and the poses of declared
obstacle motions (:func:`motion_pose`, :func:`place_declared`, :func:`place_declared_many`)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["JOINT_KINDS", "MOTION_COLUMNS", "fk_kernel", "motion_pose", "place_declared", "place_declared_many",
           "warm_up"]

#: joint kinds of :func:`fk_kernel` (pinocchio's JointModel short names): revolute about x, y, z or an axis,
#: prismatic along x, y, z or an axis; continuous joints (RUB*) read their angle as the revolute ones do
JOINT_KINDS = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2, "JointModelRevoluteUnaligned": 3,
               "JointModelRUBX": 0, "JointModelRUBY": 1, "JointModelRUBZ": 2,
               "JointModelRevoluteUnboundedUnaligned": 3,
               "JointModelPX": 4, "JointModelPY": 5, "JointModelPZ": 6, "JointModelPrismaticUnaligned": 7}

#: the columns of a piece's row of the ``motion`` array: a flag (1: a declared motion), t0, R0 (row-major),
#: p0, v, the unit rotation axis, the angular speed, and the piece's bounding-sphere centre in its frame
MOTION_COLUMNS = 24


@njit(cache=True)
def _motion(kind, axis, x, M):  # pragma: no cover
    """M (4, 4): the joint's own transform at position ``x`` (pinocchio's conventions)."""
    for r in range(4):
        for c in range(4):
            M[r, c] = 1.0 if r == c else 0.0
    if kind <= 3:
        ca = math.cos(x)
        sa = math.sin(x)
        if kind == 0:
            M[1, 1] = ca
            M[1, 2] = -sa
            M[2, 1] = sa
            M[2, 2] = ca
        elif kind == 1:
            M[0, 0] = ca
            M[0, 2] = sa
            M[2, 0] = -sa
            M[2, 2] = ca
        elif kind == 2:
            M[0, 0] = ca
            M[0, 1] = -sa
            M[1, 0] = sa
            M[1, 1] = ca
        else:  # R = c I + (1 - c) a a^T + s [a]x
            u = 1.0 - ca
            a0, a1, a2 = axis[0], axis[1], axis[2]
            M[0, 0] = ca + u * a0 * a0
            M[0, 1] = u * a0 * a1 - sa * a2
            M[0, 2] = u * a0 * a2 + sa * a1
            M[1, 0] = u * a1 * a0 + sa * a2
            M[1, 1] = ca + u * a1 * a1
            M[1, 2] = u * a1 * a2 - sa * a0
            M[2, 0] = u * a2 * a0 - sa * a1
            M[2, 1] = u * a2 * a1 + sa * a0
            M[2, 2] = ca + u * a2 * a2
    elif kind == 4:
        M[0, 3] = x
    elif kind == 5:
        M[1, 3] = x
    elif kind == 6:
        M[2, 3] = x
    else:
        M[0, 3] = axis[0] * x
        M[1, 3] = axis[1] * x
        M[2, 3] = axis[2] * x


@njit(cache=True)
def _se3(X, Y, out):  # pragma: no cover
    """out = X . Y for rigid transforms (4, 4): R = R_X R_Y, p = p_X + R_X p_Y."""
    for r in range(3):
        for c in range(3):
            out[r, c] = X[r, 0] * Y[0, c] + X[r, 1] * Y[1, c] + X[r, 2] * Y[2, c]
        out[r, 3] = X[r, 3] + (X[r, 0] * Y[0, 3] + X[r, 1] * Y[1, 3] + X[r, 2] * Y[2, 3])
    out[3, 0] = 0.0
    out[3, 1] = 0.0
    out[3, 2] = 0.0
    out[3, 3] = 1.0


@njit(cache=True, inline="always")
def _joint_rotation(kind, axis, j, x):  # pragma: no cover
    """The rotation (row-major, 9 values) of :func:`_motion`'s transform at ``x`` for a revolute ``kind``
    (<= 3) about ``axis[j]``, with its operations."""
    ca = math.cos(x)
    sa = math.sin(x)
    if kind == 0:
        return 1.0, 0.0, 0.0, 0.0, ca, -sa, 0.0, sa, ca
    if kind == 1:
        return ca, 0.0, sa, 0.0, 1.0, 0.0, -sa, 0.0, ca
    if kind == 2:
        return ca, -sa, 0.0, sa, ca, 0.0, 0.0, 0.0, 1.0
    u = 1.0 - ca
    a0, a1, a2 = axis[j, 0], axis[j, 1], axis[j, 2]
    return (ca + u * a0 * a0, u * a0 * a1 - sa * a2, u * a0 * a2 + sa * a1,
            u * a1 * a0 + sa * a2, ca + u * a1 * a1, u * a1 * a2 - sa * a0,
            u * a2 * a0 - sa * a1, u * a2 * a1 + sa * a0, ca + u * a2 * a2)


@njit(cache=True, inline="always")
def fk_kernel(q, parent, kind, vidx, place, axis, oMi, G):  # pragma: no cover
    """Forward kinematics of a tree of one-dof joints into the static-regressor layout ``G`` (3, 4 (nj - 1)):
    per joint ``j >= 1`` the columns ``4 (j - 1) .. 4 j - 1`` hold the translation and the rotation of its world
    placement ``oMi[j] = oMi[parent[j]] . place[j] . M_j(q[vidx[j]])`` (joint 0 is the world).  The products
    are :func:`_se3`'s of :func:`_motion`'s matrices, each entry's operations in the same order (the joint
    transform's constant entries as constants), so the values are those of that composition bit for bit."""
    nj = parent.shape[0]
    for r in range(4):
        for c in range(4):
            oMi[0, r, c] = 1.0 if r == c else 0.0
    for j in range(1, nj):
        x = q[vidx[j]]
        k = kind[j]
        # M_j = [m (3, 3) | t]
        if k <= 3:
            m00, m01, m02, m10, m11, m12, m20, m21, m22 = _joint_rotation(k, axis, j, x)
            t0 = t1 = t2 = 0.0
        else:
            m00, m01, m02, m10, m11, m12, m20, m21, m22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
            t0 = t1 = t2 = 0.0
            if k == 4:
                t0 = x
            elif k == 5:
                t1 = x
            elif k == 6:
                t2 = x
            else:
                t0 = axis[j, 0] * x
                t1 = axis[j, 1] * x
                t2 = axis[j, 2] * x
        # L = place[j] . M_j
        l00 = place[j, 0, 0] * m00 + place[j, 0, 1] * m10 + place[j, 0, 2] * m20
        l01 = place[j, 0, 0] * m01 + place[j, 0, 1] * m11 + place[j, 0, 2] * m21
        l02 = place[j, 0, 0] * m02 + place[j, 0, 1] * m12 + place[j, 0, 2] * m22
        l03 = place[j, 0, 3] + (place[j, 0, 0] * t0 + place[j, 0, 1] * t1 + place[j, 0, 2] * t2)
        l10 = place[j, 1, 0] * m00 + place[j, 1, 1] * m10 + place[j, 1, 2] * m20
        l11 = place[j, 1, 0] * m01 + place[j, 1, 1] * m11 + place[j, 1, 2] * m21
        l12 = place[j, 1, 0] * m02 + place[j, 1, 1] * m12 + place[j, 1, 2] * m22
        l13 = place[j, 1, 3] + (place[j, 1, 0] * t0 + place[j, 1, 1] * t1 + place[j, 1, 2] * t2)
        l20 = place[j, 2, 0] * m00 + place[j, 2, 1] * m10 + place[j, 2, 2] * m20
        l21 = place[j, 2, 0] * m01 + place[j, 2, 1] * m11 + place[j, 2, 2] * m21
        l22 = place[j, 2, 0] * m02 + place[j, 2, 1] * m12 + place[j, 2, 2] * m22
        l23 = place[j, 2, 3] + (place[j, 2, 0] * t0 + place[j, 2, 1] * t1 + place[j, 2, 2] * t2)
        pj = parent[j]
        base = 4 * (j - 1)
        for r in range(3):
            p0, p1, p2, p3 = oMi[pj, r, 0], oMi[pj, r, 1], oMi[pj, r, 2], oMi[pj, r, 3]
            y0 = p0 * l00 + p1 * l10 + p2 * l20
            y1 = p0 * l01 + p1 * l11 + p2 * l21
            y2 = p0 * l02 + p1 * l12 + p2 * l22
            y3 = p3 + (p0 * l03 + p1 * l13 + p2 * l23)
            oMi[j, r, 0] = y0
            oMi[j, r, 1] = y1
            oMi[j, r, 2] = y2
            oMi[j, r, 3] = y3
            G[r, base] = y3
            G[r, base + 1] = y0
            G[r, base + 2] = y1
            G[r, base + 3] = y2
        oMi[j, 3, 0] = 0.0
        oMi[j, 3, 1] = 0.0
        oMi[j, 3, 2] = 0.0
        oMi[j, 3, 3] = 1.0


@njit(cache=True, inline="always")
def _centres(G, cjoint, clocal, C0, out):  # pragma: no cover
    """The elements' bounding-sphere centres (n_el, 3): ``p_j + R_j c`` of their joint, ``C0`` if fixed."""
    for e in range(out.shape[0]):
        j = cjoint[e]
        if j < 0:
            out[e, 0] = C0[e, 0]
            out[e, 1] = C0[e, 1]
            out[e, 2] = C0[e, 2]
            continue
        b = 4 * j
        c0, c1, c2 = clocal[e, 0], clocal[e, 1], clocal[e, 2]
        for x in range(3):
            out[e, x] = G[x, b] + G[x, b + 1] * c0 + G[x, b + 2] * c1 + G[x, b + 3] * c2 + C0[e, x]


@njit(cache=True)
def motion_pose(m, t, H):  # pragma: no cover
    """H (4, 4): the pose at ``t`` [s] of the declared motion ``m`` (a row of the ``motion`` array), with the
    floating-point operations of :meth:`splineopt.geometry.motion.ConstantVelocity.__call__`."""
    tau = t - m[1]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = m[2], m[3], m[4], m[5], m[6], m[7], m[8], m[9], m[10]
    if m[20] > 0.0:
        kx, ky, kz = m[17], m[18], m[19]
        th = m[20] * tau
        s = math.sin(th)
        c = 1.0 - math.cos(th)
        e00, e01, e02 = (1.0 - c) + c * kx * kx, c * kx * ky - s * kz, c * kx * kz + s * ky
        e10, e11, e12 = c * ky * kx + s * kz, (1.0 - c) + c * ky * ky, c * ky * kz - s * kx
        e20, e21, e22 = c * kz * kx - s * ky, c * kz * ky + s * kx, (1.0 - c) + c * kz * kz
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = (
            e00 * r00 + e01 * r10 + e02 * r20, e00 * r01 + e01 * r11 + e02 * r21, e00 * r02 + e01 * r12 + e02 * r22,
            e10 * r00 + e11 * r10 + e12 * r20, e10 * r01 + e11 * r11 + e12 * r21, e10 * r02 + e11 * r12 + e12 * r22,
            e20 * r00 + e21 * r10 + e22 * r20, e20 * r01 + e21 * r11 + e22 * r21, e20 * r02 + e21 * r12 + e22 * r22)
    H[0, 0], H[0, 1], H[0, 2], H[0, 3] = r00, r01, r02, m[11] + m[14] * tau
    H[1, 0], H[1, 1], H[1, 2], H[1, 3] = r10, r11, r12, m[12] + m[15] * tau
    H[2, 0], H[2, 1], H[2, 2], H[2, 3] = r20, r21, r22, m[13] + m[16] * tau
    H[3, 0], H[3, 1], H[3, 2], H[3, 3] = 0.0, 0.0, 0.0, 1.0


@njit(cache=True)
def place_declared(t, mot, Hp, piece_c):  # pragma: no cover
    """Place every piece of a declared motion at ``t`` [s] (its pose in ``Hp``, its bounding-sphere centre
    in ``piece_c``, as :meth:`DistanceEngine._update_pieces` forms it); False where a value is not finite
    (the Python placement then raises its error)."""
    for p in range(mot.shape[0]):
        m = mot[p]
        if m[0] == 0.0:
            continue
        H = Hp[p]
        motion_pose(m, t, H)
        x, y, z = m[21], m[22], m[23]  # finite: a value of H not finite makes its row's centre not finite
        for r in range(3):
            piece_c[p, r] = H[r, 0] * x + H[r, 1] * y + H[r, 2] * z + H[r, 3]
            if not abs(piece_c[p, r]) < math.inf:
                return False
    return True


@njit(cache=True)
def place_declared_many(ts, mot, Hp, pc):  # pragma: no cover
    """:func:`place_declared` at every time ``ts[i]`` into ``Hp[i]``, ``pc[i]``; False where one is not finite."""
    for i in range(ts.shape[0]):
        if not place_declared(ts[i], mot, Hp[i], pc[i]):
            return False
    return True


def warm_up() -> None:
    """Compile (or load from the cache) the kernels with their callers' argument types."""
    oMi = np.zeros((2, 4, 4))
    G = np.zeros((3, 4))
    place = np.stack([np.eye(4), np.eye(4)])
    fk_kernel(np.zeros(1), np.array([0, 0]), np.array([0, 2]), np.array([0, 0]), place, np.zeros((2, 3)), oMi, G)
    _centres(G, np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)))
    mot = np.zeros((1, MOTION_COLUMNS))
    mot[0, 0] = 1.0
    place_declared_many(np.zeros(1), mot, np.zeros((1, 1, 4, 4)), np.zeros((1, 1, 3)))
    place_declared(0.0, mot, np.zeros((1, 4, 4)), np.zeros((1, 3)))
