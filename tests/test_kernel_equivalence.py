"""The compiled kernels' fast forms against their plain forms, bit for bit: the forward kinematics against
the composition of the joint transforms (:func:`_placement._motion`, :func:`_placement._se3`), the layout
views of the sweep driver against numpy's reshape."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("numba")


def _random_tree(rng, kinds):
    """A tree of one-dof joints of the given kinds (joint 0 the world), random placements and axes."""
    nj = len(kinds) + 1
    parent = np.array([0] + [max(0, j - 1 - (j % 3 == 0)) for j in range(1, nj)], np.int64)
    kind = np.array([0] + list(kinds), np.int64)
    vidx = np.array([0] + list(rng.permutation(nj - 1)), np.int64)
    place = np.zeros((nj, 4, 4))
    place[0] = np.eye(4)
    for j in range(1, nj):
        Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        place[j, :3, :3] = Q
        place[j, :3, 3] = rng.normal(size=3)
        place[j, 3, 3] = 1.0
    place[2, :3, :3] = np.eye(3)  # exact zeros and ones too
    axis = rng.normal(size=(nj, 3))
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    return parent, kind, vidx, place, axis


def _reference_fk(q, parent, kind, vidx, place, axis):
    from splineopt.geometry import _placement as P

    nj = parent.shape[0]
    oMi = np.zeros((nj, 4, 4))
    oMi[0] = np.eye(4)
    M, L = np.empty((4, 4)), np.empty((4, 4))
    for j in range(1, nj):
        P._motion(kind[j], axis[j], q[vidx[j]], M)
        P._se3(place[j], M, L)
        P._se3(oMi[parent[j]], L, oMi[j])
    return oMi


def test_fk_kernel_equals_the_composition_of_joint_transforms_bit_for_bit():
    """Every joint kind (revolute about x, y, z, an axis; prismatic along x, y, z, an axis) in a branching
    tree: the kernel's placements and static regressor are the composed transforms' bit for bit, also at
    angles of 0, pi and non-finite positions (NaN where the composition has NaN)."""
    from splineopt.geometry._placement import fk_kernel

    rng = np.random.default_rng(5)
    kinds = [0, 1, 2, 3, 4, 5, 6, 7, 2, 3, 0, 6]
    parent, kind, vidx, place, axis = _random_tree(rng, kinds)
    nj = parent.shape[0]
    oMi, G = np.zeros((nj, 4, 4)), np.zeros((3, 4 * (nj - 1)))
    qs = [rng.uniform(-4.0, 4.0, nj - 1) for _ in range(30)] + [np.zeros(nj - 1), np.full(nj - 1, np.pi),
                                                               np.full(nj - 1, -0.0)]
    bad = rng.uniform(-1.0, 1.0, nj - 1)
    bad[3] = np.nan
    qs.append(bad)
    for q in qs:
        fk_kernel(q, parent, kind, vidx, place, axis, oMi, G)
        ref = _reference_fk(q, parent, kind, vidx, place, axis)
        assert oMi.tobytes() == ref.tobytes()
        for j in range(1, nj):
            b = 4 * (j - 1)
            assert G[:, b].tobytes() == ref[j, :3, 3].copy().tobytes()
            assert G[:, b + 1:b + 4].copy().tobytes() == ref[j, :3, :3].copy().tobytes()


def test_layout_views_equal_numpys_reshape_and_refuse_a_table_that_does_not_fit():
    """The driver's views of its packed buffers (:func:`_sweep_driver._f2`, :func:`_f3`) are numpy's
    reshapes of the same slices (and views: writes go to the buffer); a table entry beyond the buffer
    raises."""
    from splineopt.geometry import _sweep_driver as SD

    F = np.arange(40.0)
    lay = np.array([[3, 4, 5, 0], [2, 2, 3, 6], [30, 4, 5, 0], [38, 2, 2, 1], [0, 0, 5, 0]], np.int64)
    a = SD._f2(F, lay, 0)
    assert a.shape == (4, 5) and np.array_equal(a, F[3:23].reshape(4, 5)) and a.flags.c_contiguous
    b = SD._f3(F, lay, 1)
    assert b.shape == (2, 3, 6) and np.array_equal(b, F[2:38].reshape(2, 3, 6)) and b.flags.c_contiguous
    assert SD._f2(F, lay, 4).shape == (0, 5)
    I = np.arange(12, dtype=np.int64)
    assert np.array_equal(SD._f2(I, np.array([[1, 2, 5, 0]], np.int64), 0), I[1:11].reshape(2, 5))
    # the reshape the views fall back to without numba's array internals: the same views
    assert np.array_equal(SD._reshaped(F[3:23], (4, 5)), a) and np.array_equal(SD._reshaped(F[2:38], (2, 3, 6)), b)
    with pytest.raises(ValueError):
        SD._f2(F, lay, 2)
    with pytest.raises(ValueError):
        SD._f3(F, lay, 3)


# the GJK of the plain form: every subset of the simplex enumerated by its mask (index arrays, a fresh
# coordinate array per call), the support points through arrays -- the oracle of the unrolled one

def _plain_gjk():
    import math

    from numba import njit

    from splineopt.geometry import _gjk as K

    @njit
    def support(H, pts, dx, dy, dz, out, row):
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

    @njit
    def nearest(W, m, lam):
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
                if not det > 1e-12 * g00 * g11:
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
                det = ax * (by * cz - bz * cy) - bx * (ay * cz - az * cy) + cx * (ay * bz - az * by)
                scale = (math.sqrt(ax * ax + ay * ay + az * az) * math.sqrt(bx * bx + by * by + bz * bz)
                         * math.sqrt(cx * cx + cy * cy + cz * cz))
                if not abs(det) > 1e-12 * scale:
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

    @njit
    def gjk(Ha, pa, Hb, pb, out, W, PA, PB):
        sa = np.empty((1, 3))
        sb = np.empty((1, 3))
        lam = np.zeros(4)
        support(Ha, pa, 1.0, 0.0, 0.0, sa, 0)
        support(Hb, pb, -1.0, 0.0, 0.0, sb, 0)
        vx, vy, vz = sa[0, 0] - sb[0, 0], sa[0, 1] - sb[0, 1], sa[0, 2] - sb[0, 2]
        scale = K._scale(Ha, pa, Hb, pb)
        if not scale < math.inf:
            return -1.0
        tiny = K.GJK_TINY * scale
        m = 0
        have = False
        for _ in range(K.GJK_MAX_ITER):
            vv = vx * vx + vy * vy + vz * vz
            if not vv > tiny * tiny:
                return -1.0
            support(Ha, pa, -vx, -vy, -vz, sa, 0)
            support(Hb, pb, vx, vy, vz, sb, 0)
            wx, wy, wz = sa[0, 0] - sb[0, 0], sa[0, 1] - sb[0, 1], sa[0, 2] - sb[0, 2]
            if have and vv - (vx * wx + vy * wy + vz * wz) <= K.GJK_REL * vv:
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
            mask = nearest(W, m, lam)
            if mask == 0:
                return -1.0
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
            if m == 4:
                return -2.0
            nn = nx * nx + ny * ny + nz * nz
            if have and not nn < vv:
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

    @njit
    def signed(Ha, pa, Hb, pb, out):
        W = np.empty((4, 3))
        PA = np.empty((4, 3))
        PB = np.empty((4, 3))
        d = gjk(Ha, pa, Hb, pb, out, W, PA, PB)
        if d > 0.0:
            return d
        if d == -2.0:
            return K._epa(Ha, pa, Hb, pb, W, PA, PB, K._scale(Ha, pa, Hb, pb), out)
        return math.nan

    @njit
    def distance(Ha, pa, Hb, pb, out):
        W = np.empty((4, 3))
        PA = np.empty((4, 3))
        PB = np.empty((4, 3))
        d = gjk(Ha, pa, Hb, pb, out, W, PA, PB)
        return d if d > 0.0 else -1.0

    return signed, distance


def _rotation(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q * np.sign(np.linalg.det(Q))


def _pairs(rng):
    """Hull pairs of every kind GJK meets: random clouds apart and overlapping, axis-aligned boxes (ties of
    support points, faces parallel), touching boxes, points, segments, flat sets, a non-finite vertex."""
    box = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])
    for i in range(600):
        kind = i % 8
        Ha, Hb = np.eye(4), np.eye(4)
        if kind == 0:  # random clouds, random poses
            pa = rng.normal(size=(rng.integers(1, 60), 3)) * rng.uniform(0.01, 1.0)
            pb = rng.normal(size=(rng.integers(1, 60), 3)) * rng.uniform(0.01, 1.0)
            Ha[:3, :3], Hb[:3, :3] = _rotation(rng), _rotation(rng)
            Ha[:3, 3], Hb[:3, 3] = rng.normal(size=3), rng.normal(size=3) * 2.0
        elif kind in (1, 2):  # axis-aligned boxes, apart on a grid or overlapping
            pa, pb = box * rng.integers(1, 4, 3), box * rng.integers(1, 4, 3) * 0.5
            Hb[:3, 3] = rng.integers(-6, 7, 3) * (1.0 if kind == 1 else 0.25)
        elif kind == 3:  # touching boxes
            pa, pb = box.copy(), box.copy()
            Hb[:3, 3] = [2.0, rng.integers(-2, 3) * 0.5, 0.0]
        elif kind == 4:  # points and segments
            pa = rng.normal(size=(rng.integers(1, 3), 3))
            pb = rng.normal(size=(rng.integers(1, 3), 3))
            Hb[:3, 3] = rng.normal(size=3)
        elif kind == 5:  # flat sets (a square and a triangle in planes)
            pa = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]])
            pb = np.array([[0.0, 0, 0], [1, 0, 0], [0, 0, 1]]) + rng.integers(-2, 3, 3) * 0.5
        elif kind == 6:  # a box and a rotated cloud near it
            pa = box.copy()
            pb = rng.normal(size=(20, 3)) * 0.3
            Hb[:3, :3] = _rotation(rng)
            Hb[:3, 3] = rng.normal(size=3) * 1.5
        else:  # a non-finite or huge vertex
            pa = rng.normal(size=(10, 3))
            pa[rng.integers(10), rng.integers(3)] = [np.nan, np.inf, 1e308][i % 3]
            pb = rng.normal(size=(10, 3))
            Hb[:3, 3] = [3.0, 0.0, 0.0]
        yield Ha, np.ascontiguousarray(pa, dtype=float), Hb, np.ascontiguousarray(pb, dtype=float)


def test_gjk_equals_the_plain_subset_enumeration_bit_for_bit():
    """The compiled GJK (the subsets unrolled, their shared products formed once, work arrays reused)
    returns the distances, depths and witness points of the plain enumeration bit for bit, on hulls apart,
    touching, overlapping (EPA), degenerate and non-finite."""
    from splineopt.geometry import _gjk as K

    signed, distance = _plain_gjk()
    rng = np.random.default_rng(17)
    S = K.gjk_work()
    n_sep = n_ovl = 0
    for Ha, pa, Hb, pb in _pairs(rng):
        d = K.gjk_signed(Ha, pa, Hb, pb, np.zeros(6))
        n_sep += d > 0.0
        n_ovl += d < 0.0
        for fast, plain, kernel in ((K.gjk_signed, signed, K.gjk_signed_into),
                                    (K.gjk_distance, distance, K.gjk_distance_into)):
            o1, o2, o3 = np.zeros(6), np.zeros(6), np.zeros(6)
            d1, d2 = fast(Ha, pa, Hb, pb, o1), plain(Ha, pa, Hb, pb, o2)
            d3 = kernel(Ha, pa, Hb, pb, o3, S)  # the work array reused from call to call
            assert np.array(d1).tobytes() == np.array(d2).tobytes() == np.array(d3).tobytes()
            assert o1.tobytes() == o2.tobytes() == o3.tobytes()
    assert n_sep > 100 and n_ovl > 50


def test_warm_started_gjk_gives_the_cold_answer():
    """GJK started from a warm-start record (the last simplex's vertex indices of an earlier query of the same
    vertex sets) gives the cold start's answer whatever the record holds -- the simplex of the pair at a
    nearby pose (the sweep's case, where it saves iterations), at an unrelated pose, indices out of range,
    too many points or NaN: hulls apart get the same distance to 1e-12 of the shapes' scale, with witness
    points that realise it, and leave a record of at most three in-range vertices; overlapping ones get a
    depth (the same to 1e-9 where both starts find one: EPA's tolerance) or NaN, "not concluded, the caller
    asks coal", which the degenerate overlaps of aligned boxes give from one start or the other (the depths
    against coal: tests/test_epa.py); touching and non-finite ones give no distance, and an empty record."""
    from splineopt.geometry import _gjk as K

    rng = np.random.default_rng(29)
    S = K.gjk_work()
    n_sep = 0
    for Ha, pa, Hb, pb in _pairs(rng):
        scale = 1.0 + np.abs(pa).sum() + np.abs(pb).sum() + np.abs(Ha[:3, 3]).sum() + np.abs(Hb[:3, 3]).sum()
        if not np.isfinite(scale):
            scale = 1.0
        near_b = Hb.copy()
        near_b[:3, 3] += rng.normal(size=3) * 1e-3
        w = rng.normal(size=3) * 0.01  # a small turn (Rodrigues)
        th = float(np.linalg.norm(w))
        Kx = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]) / th
        near_b[:3, :3] = (np.eye(3) + np.sin(th) * Kx + (1.0 - np.cos(th)) * Kx @ Kx) @ Hb[:3, :3]
        far_b = Hb.copy()
        far_b[:3, 3] = rng.normal(size=3) * 3.0
        records = []
        for Hs in (near_b, far_b):
            rec = np.zeros(K.WARM_LEN)
            K.gjk_distance_warm(Ha, pa, Hs, pb, np.zeros(6), S, rec)
            records.append(rec)
        pad = [0.0] * (K.WARM_LEN - 7)  # the record's scale entries: not summed yet
        records.append(np.array([3.0, 0, pa.shape[0], 1, 0, 0, pb.shape[0] + 5] + pad))  # indices out of range
        records.append(np.array([4.0, 0, 0, 0, 0, 0, 0] + pad))  # more points than a separated simplex has
        records.append(np.array([np.nan, 0, 0, 0, 0, 0, 0] + pad))
        # a record summed for other vertex counts (another pair's): summed again for these
        records.append(np.array([0.0] * 7 + [1e6, 1.0 + pa.shape[0] + 1 + (pb.shape[0] + 2) * 2.0 ** 20]))
        for fast, warm in ((K.gjk_signed, K.gjk_signed_warm), (K.gjk_distance, K.gjk_distance_warm)):
            o1 = np.zeros(6)
            d1 = fast(Ha, pa, Hb, pb, o1)
            for rec in records:
                r = rec.copy()
                o2 = np.zeros(6)
                d2 = warm(Ha, pa, Hb, pb, o2, S, r)
                assert (d1 > 0.0) == (d2 > 0.0), (d1, d2)
                if not d1 > 0.0:  # overlapping, touching or not finite: no distance, an empty record
                    assert r[0] == 0.0 and not d2 > 0.0
                    if d1 < 0.0 and d2 < 0.0:
                        assert abs(d1 - d2) <= 1e-9 * scale, (d1, d2)
                    continue
                assert abs(d1 - d2) <= 1e-12 * scale, (d1, d2)
                if d1 > 0.0:  # the witness points realise the distance
                    assert abs(np.linalg.norm(o2[:3] - o2[3:]) - d2) <= 1e-12 * scale
                    m = int(r[0])
                    assert 1 <= m <= 3
                    assert np.all((r[1:1 + m] >= 0) & (r[1:1 + m] < pa.shape[0]))
                    assert np.all((r[4:4 + m] >= 0) & (r[4:4 + m] < pb.shape[0]))
                    # the vertex sets' part of the tolerances' scale, kept with the counts it was summed for
                    assert r[8] == 1.0 + pa.shape[0] + pb.shape[0] * 2.0 ** 20
                    assert r[7] == pytest.approx(np.abs(pa).sum() + np.abs(pb).sum(), rel=1e-12)
                    n_sep += 1
    assert n_sep > 300


def test_radii_over_the_joint_ranges_equal_the_full_loop_bit_for_bit():
    """The sweep's lever radii visiting only the joints between each column and element (radii_ranged with
    between_ranges) are radii_kernel's over every joint, bit for bit, radii and drifts: on random sparse
    and dense ``between`` tables (a serial chain's triangles, random 0/1 and real entries, a NaN entry, an
    empty row), with and without the ranges."""
    from splineopt.geometry._lever_kernels import between_ranges, radii_kernel, radii_ranged

    rng = np.random.default_rng(41)
    for trial in range(60):
        n_el, nr, dof = int(rng.integers(1, 9)), int(rng.integers(1, 8)), int(rng.integers(1, 9))
        kind = trial % 4
        if kind == 0:  # a serial chain: the joints after the column up to the element's
            between = np.zeros((n_el, nr, dof))
            for e in range(n_el):
                for c in range(nr):
                    between[e, c, c + 1:min(e + 1, dof)] = 1.0
        elif kind == 1:
            between = (rng.random((n_el, nr, dof)) < 0.3).astype(float)
        elif kind == 2:
            between = rng.normal(size=(n_el, nr, dof)) * (rng.random((n_el, nr, dof)) < 0.5)
        else:
            between = rng.normal(size=(n_el, nr, dof))
            between[rng.integers(n_el), rng.integers(nr), rng.integers(dof)] = np.nan
            between[0, 0, :] = 0.0
        kr = between_ranges(between)
        for e in range(n_el):
            for c in range(nr):
                nz = np.nonzero(between[e, c] != 0.0)[0]
                assert tuple(kr[e, c]) == ((int(nz[0]), int(nz[-1]) + 1) if nz.size else (0, 0))
        args = (rng.normal(size=(n_el, 3)), rng.normal(size=(nr, 3)), rng.normal(size=(nr, 3)),
                rng.uniform(0.0, 0.5, (n_el, dof)), rng.uniform(0.0, 2.0, dof), float(rng.uniform(0.0, 0.1)),
                between, rng.uniform(0.0, 0.1, (n_el, dof)), rng.uniform(0.0, 0.1, n_el),
                rng.random((n_el, nr)) < 0.7, rng.integers(0, dof, nr), 1e-12)
        outs = []
        for ranged in (None, kr, np.zeros((0, 0, 2), np.int64)):
            out, drift = np.zeros((n_el, dof)), np.zeros((n_el, nr))
            if ranged is None:
                radii_kernel(*args, out, drift)
            else:
                radii_ranged(*args, out, drift, ranged)
            outs.append((out.tobytes(), drift.tobytes()))
        assert outs[0] == outs[1] == outs[2]


def test_pair_order_is_the_stable_argsort_with_nan_last():
    """The pair loops' order of the bounding-sphere bounds (insertion for up to 32 pairs, argsort beyond) is
    numpy's stable argsort: ties in index order, NaN last."""
    from splineopt.geometry._sample_loop import _sort_order

    rng = np.random.default_rng(3)
    for n in (0, 1, 2, 5, 8, 16, 32, 33, 80):
        for _ in range(20):
            lb = rng.integers(-3, 4, n).astype(float)  # many ties
            lb[rng.random(n) < 0.15] = np.nan
            lb[rng.random(n) < 0.1] = -0.0
            order = np.full(n, -1, np.int64)
            _sort_order(lb, order)
            assert np.array_equal(order, np.argsort(lb, kind="mergesort"))


def test_gjk_stopped_above_a_threshold_gives_the_distance_or_a_lower_bound_above_it():
    """gjk_signed_above / gjk_distance_above (the sweep's pairs measured for a sample's clearance only) on the
    hull pairs of every kind: below the threshold the same distance as the plain GJK, at or above it a value
    between the threshold and the distance (a lower bound, never above the distance); overlaps and contacts as
    the plain GJK reports them; and the record it leaves starts a later query that gives the distance."""
    from numba import njit

    from splineopt.geometry import _gjk as K

    @njit
    def signed_above(Ha, pa, Hb, pb, out, S, warm, above):
        return K.gjk_signed_above(Ha, pa, Hb, pb, out, S, warm, above)

    @njit
    def distance_above(Ha, pa, Hb, pb, out, S, warm, above):
        return K.gjk_distance_above(Ha, pa, Hb, pb, out, S, warm, above)

    rng = np.random.default_rng(42)
    S = K.gjk_work()
    stopped = exact = 0
    for Ha, pa, Hb, pb in _pairs(rng):
        scale = 1.0 + np.abs(pa).sum() + np.abs(pb).sum() + np.abs(Ha[:3, 3]).sum() + np.abs(Hb[:3, 3]).sum()
        if not np.isfinite(scale):
            scale = 1.0
        d = K.gjk_signed(Ha, pa, Hb, pb, np.zeros(6))
        d_plain = K.gjk_distance(Ha, pa, Hb, pb, np.zeros(6))
        for fraction in (0.3, 0.9, 0.999, 1.001, 1.5):
            above = fraction * d if d > 0.0 else 0.5
            for fn, ref in ((signed_above, d), (distance_above, d_plain)):
                rec = np.zeros(K.WARM_LEN)
                got = fn(Ha, pa, Hb, pb, np.zeros(6), S, rec, above)
                if not ref > 0.0:  # overlap, contact, not finite: as the plain GJK says
                    assert not got > 0.0
                    if ref < 0.0:
                        assert got == pytest.approx(ref, rel=1e-9, abs=1e-9 * scale)
                    continue
                if got >= above:  # stopped, or the distance itself at or above the threshold
                    assert got <= ref + 1e-12 * scale, (got, ref, above)
                    stopped += got < ref - 1e-12 * scale
                else:
                    assert got == pytest.approx(ref, abs=1e-12 * scale), (got, ref, above)
                    exact += 1
                again = K.gjk_signed_warm(Ha, pa, Hb, pb, np.zeros(6), S, rec)  # from the record it left
                assert again == pytest.approx(d, abs=1e-12 * scale)
    assert stopped > 100 and exact > 100, (stopped, exact)
