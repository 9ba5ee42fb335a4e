"""Persistent row arrays (splineopt.splines.pvec) against a plain numpy oracle."""

from __future__ import annotations

import numpy as np
import pytest

from splineopt.splines.pvec import PObj, PVec

SIZES = [1, 63, 64, 65, 4096, 4097, 300000]


def _random_update(rng, pv, oracle, kind):
    n = oracle.shape[0]
    if kind == "range":
        start = int(rng.integers(0, n))
        length = int(rng.integers(1, min(n - start, 200) + 1))
        vals = rng.normal(size=(length,) + oracle.shape[1:])
        new = pv.set_range(start, vals)
        ref = oracle.copy()
        ref[start : start + length] = vals
    else:
        k = int(rng.integers(1, min(n, 50) + 1))
        idx = rng.choice(n, size=k, replace=False)
        vals = rng.normal(size=(k,) + oracle.shape[1:])
        new = pv.set_rows(idx, vals)
        ref = oracle.copy()
        ref[idx] = vals
    return new, ref


def _check_equal(pv, ref, rng):
    n = ref.shape[0]
    assert len(pv) == n
    np.testing.assert_array_equal(pv.to_array(), ref)
    for k in set(rng.integers(0, n, 20).tolist()) | {0, n - 1}:
        np.testing.assert_array_equal(pv.row(k), ref[k])
    idx = rng.integers(0, n, (3, 7))
    np.testing.assert_array_equal(pv.take(idx), ref[idx])
    few = rng.integers(0, n, 3)  # the leaf-by-leaf gather path
    np.testing.assert_array_equal(pv.take(few), ref[few])
    a = int(rng.integers(0, n))
    b = int(rng.integers(a + 1, n + 1))
    np.testing.assert_array_equal(pv.rows(a, b), ref[a:b])
    np.testing.assert_array_equal(pv.rows(0, n), ref)


@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("row_shape", [(), (3,), (4, 2)])
def test_pvec_against_numpy(n, row_shape):
    rng = np.random.default_rng(n * 10 + len(row_shape))
    base = rng.normal(size=(n,) + row_shape)
    oracle = base.copy()
    pv = PVec(base)
    assert pv.row_shape == row_shape
    versions = [(pv, oracle)]
    steps = 12 if n < 300000 else 4
    for s in range(steps):
        parent, parent_ref = versions[int(rng.integers(0, len(versions)))]  # branch from any old version
        new, ref = _random_update(rng, parent, parent_ref, "range" if s % 2 else "rows")
        versions.append((new, ref))
        _check_equal(new, ref, rng)
    for v, ref in versions:  # every old version still reads as it was
        _check_equal(v, ref, rng)
    np.testing.assert_array_equal(base, oracle)  # the input array was not written to


@pytest.mark.parametrize("n", SIZES)
def test_pvec_reads_before_and_after_flattening(n):
    rng = np.random.default_rng(n)
    ref = rng.normal(size=(n, 2))
    pv = PVec(ref.copy()).set_rows([n - 1], ref[-1:] + 1.0)
    ref2 = ref.copy()
    ref2[-1] += 1.0
    # read through the trie first (no flat copy yet), then flatten, then again
    np.testing.assert_array_equal(pv.row(n - 1), ref2[n - 1])
    np.testing.assert_array_equal(pv.take(np.array([0, n - 1])), ref2[[0, n - 1]])
    np.testing.assert_array_equal(pv.rows(max(n - 70, 0), n), ref2[max(n - 70, 0) :])
    flat = pv.to_array()
    np.testing.assert_array_equal(flat, ref2)
    assert pv.to_array() is flat
    np.testing.assert_array_equal(pv.row(0), ref2[0])


@pytest.mark.parametrize("n", [1, 64, 65, 4097])
def test_pvec_read_only(n):
    pv = PVec(np.arange(2.0 * n).reshape(n, 2))
    with pytest.raises(ValueError):
        pv.to_array()[0] = 5.0
    new = pv.set_range(0, np.array([[7.0, 8.0]]))
    with pytest.raises(ValueError):
        new.row(0)[0] = 1.0  # through the trie
    with pytest.raises(ValueError):
        new.to_array()[0] = 5.0
    np.testing.assert_array_equal(pv.row(0), [0.0, 1.0])
    np.testing.assert_array_equal(new.row(0), [7.0, 8.0])


def test_pvec_set_range_full_and_across_leaves():
    rng = np.random.default_rng(4)
    n = 4097
    ref = rng.normal(size=n)
    pv = PVec(ref.copy())
    vals = rng.normal(size=n)
    np.testing.assert_array_equal(pv.set_range(0, vals).to_array(), vals)
    for start, length in ((60, 10), (63, 2), (64, 64), (4030, 67), (4096, 1), (0, 4096)):
        v = rng.normal(size=length)
        out = ref.copy()
        out[start : start + length] = v
        np.testing.assert_array_equal(pv.set_range(start, v).to_array(), out)
    np.testing.assert_array_equal(pv.to_array(), ref)


def test_pvec_bool_and_int_rows():
    pv = PVec(np.zeros(130, dtype=bool))
    new = pv.set_range(60, np.ones(10, dtype=bool))
    ref = np.zeros(130, dtype=bool)
    ref[60:70] = True
    np.testing.assert_array_equal(new.to_array(), ref)
    np.testing.assert_array_equal(new.take(np.array([59, 60, 69, 70])), [False, True, True, False])
    assert not pv.to_array().any()


@pytest.mark.parametrize("n", SIZES)
def test_pobj_against_dict(n):
    rng = np.random.default_rng(7 + n)
    po = PObj(n)
    assert po.count == 0 and po.items() == []
    assert po.get(n - 1) is None
    ref: dict[int, object] = {}
    versions = [(po, dict(ref))]
    for step in range(15):
        k = int(rng.integers(1, min(n, 30) + 1))
        idx = rng.choice(n, size=k, replace=False).tolist()
        vals = [None if rng.random() < 0.3 else ("obj", step, j) for j in idx]
        parent, pref = versions[int(rng.integers(0, len(versions)))]
        new = parent.set_items(idx, vals)
        nref = dict(pref)
        for j, v in zip(idx, vals):
            if v is None:
                nref.pop(j, None)
            else:
                nref[j] = v
        versions.append((new, nref))
    for v, ref in versions:
        assert v.count == len(ref)
        assert v.items() == sorted(ref.items())
        for j in list(ref)[:20]:
            assert v.get(j) == ref[j]
        for j in rng.integers(0, n, 10).tolist():
            assert v.get(j) == ref.get(j)


def test_pobj_count_when_overwriting_and_clearing():
    po = PObj(200)
    a = po.set_items([3, 150], ["x", "y"])
    b = a.set_items([3, 150, 199], ["z", None, "w"])
    c = b.set_items([3, 199], [None, None])
    assert (a.count, b.count, c.count) == (2, 2, 0)
    assert a.items() == [(3, "x"), (150, "y")]
    assert b.items() == [(3, "z"), (199, "w")]
    assert c.items() == []
    assert po.count == 0
