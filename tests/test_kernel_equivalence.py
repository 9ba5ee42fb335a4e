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
    with pytest.raises(ValueError):
        SD._f2(F, lay, 2)
    with pytest.raises(ValueError):
        SD._f3(F, lay, 3)
