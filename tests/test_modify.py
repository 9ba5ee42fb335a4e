"""Local modification through the public API: Trajectory.modify, correction, knots_affecting, speed_bound
(math.md §2-§4)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import (
    CONTINUITY,
    dense,
    deriv_scale,
    knot_jumps,
    left_limit,
    outside,
    random_problem,
    random_times,
    random_traj,
    right_limit,
    seed_of,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline, CubicSpline
from scipy.optimize import linprog

import splineopt as so

#: every (engine, method) pair
CASES = [(e, m) for e in so.ENGINES for m in so.METHODS[e]]
#: the pairs that work at every knot of a non-uniform trajectory (five-point needs uniform knots)
LOCAL_CASES = [(e, m) for e, m in CASES if m != "five-point"]
#: the modified knot is hit to this, relative to the data scale
HIT_RTOL = 1e-12
#: continuity at the knots: jump relative to the scale of the derivative (true jumps are O(1))
JUMP_RTOL = 1e-10
N = 12
DOF = 3


def _refuses(engine: str, method: str, i: int, n: int) -> bool:
    """Whether ``method`` documents a refusal at knot i of a non-uniform trajectory."""
    if engine != "bspline" or i in (0, n):
        return False
    if method == "three-point":
        return i in (1, n - 1)  # would move d_0 / d_n (end velocity)
    return method == "five-point"


def _hit_error(old, new, knots, m) -> float:
    """Largest |new(t_k) - old(t_k) - m_k| over the requested knots, from both sides of each knot."""
    t = old.times
    err = 0.0
    for k, mk in zip(knots, np.atleast_2d(m)):
        want = old(float(t[k])) + mk
        err = max(err, float(np.abs(new(float(t[k])) - want).max()))
        if k > 0:
            err = max(err, float(np.abs(left_limit(new, k, 0) - want).max()))
    return err


def _assert_local(old, new, ts=None):
    span = new.changed_span
    assert span is not None and old.times[0] <= span[0] < span[1] <= old.times[-1]
    ts = dense(old) if ts is None else ts
    out = outside(ts, span)
    for nu in range(4):
        assert np.array_equal(new(out, nu), old(out, nu)), f"nu={nu}: changed outside {span}"
    # the knot just after the span keeps its right piece
    after = old.times[(old.times >= span[1]) & (old.times < old.times[-1])]
    for tk in after[:1]:
        for nu in range(4):
            assert np.array_equal(new(float(tk), nu), old(float(tk), nu))
    return span


def _assert_ends_kept(old, new, knots, m, method):
    """At t_0 and t_n the new trajectory keeps the old end state (the B-spline corrections keep position and
    velocity, the patches every derivative they match); a modified end knot moves by m, and only the
    B-spline end correction may change the end velocity there (paper 3.3).  The global recompute keeps the
    end positions and velocities only."""
    n = old.times.size - 1
    disp = dict(zip(knots, np.atleast_2d(m)))
    if old.engine == "bspline" or method == "recompute":
        orders = (0, 1)
    else:
        orders = range(CONTINUITY[old.engine] + 1)
    for k in (0, n):
        tk = float(old.times[k])
        for nu in orders:
            want = old(tk, nu) + (disp[k] if nu == 0 and k in disp else 0.0)
            if k in disp and nu > 0 and old.engine == "bspline":
                continue
            np.testing.assert_allclose(new(tk, nu), want, rtol=0, atol=JUMP_RTOL * deriv_scale(old, nu),
                                       err_msg=f"end knot {k}, nu={nu}, modified knots {knots}")


def _continuity_orders(engine: str, method: str) -> tuple[int, int]:
    """(order everywhere, order at the knots a patch touches) after a modification."""
    base = CONTINUITY[engine]
    if engine == "cubic" and method == "trig4":
        return base, 3
    return base, base


# -- locality, hit, continuity ----------------------------------------------------------------------------
@pytest.mark.parametrize("engine,method", CASES)
def test_locality_hit_and_continuity(engine, method):
    rng = np.random.default_rng(seed_of(engine, method))
    traj, _ = random_traj(rng, engine, N, DOF)
    scale = max(1.0, np.abs(traj.positions).max())
    for i in (0, 1, 2, N // 2, N - 2, N - 1, N):
        m = rng.normal(0.0, 0.5, DOF)
        if _refuses(engine, method, i, N):
            with pytest.raises(so.MethodError, match="optimal"):
                traj.modify(i, m, method=method)
            continue
        new = traj.modify(i, m, method=method)
        span = _assert_local(traj, new)
        _assert_ends_kept(traj, new, [i], m, method)
        assert span[0] <= traj.times[i] <= span[1]
        assert not np.array_equal(new(dense(traj)), traj(dense(traj)))  # something did change
        assert _hit_error(traj, new, [i], m) <= HIT_RTOL * scale, (i, _hit_error(traj, new, [i], m))
        c_all, c_patch = _continuity_orders(engine, method)
        jumps = knot_jumps(new, 3)
        assert np.all(jumps[: c_all + 1] <= JUMP_RTOL), (i, jumps)
        if c_patch > c_all:
            for k in range(max(i - 1, 1), min(i + 1, N - 1) + 1):
                j3 = np.abs(left_limit(new, k, 3) - right_limit(new, k, 3)).max() / deriv_scale(new, 3)
                assert j3 <= JUMP_RTOL, (i, k, j3)
        rec = new.modifications[-1]
        assert rec.knots == (i,) and rec.method == method and rec.changed_span == span
        np.testing.assert_array_equal(rec.displacements, m[None, :])


@pytest.mark.parametrize("engine,method", [(e, m) for e, m in CASES if m in ("quintic", "trig3", "trig4",
                                                                            "local")])
def test_patches_meet_neighbours(engine, method):
    rng = np.random.default_rng(7)
    traj, _ = random_traj(rng, engine, N, DOF)
    order = 3 if method == "trig4" or engine == "trig4" else 2
    for i in (1, 5, N - 1):
        new = traj.modify(i, rng.normal(0.0, 0.5, DOF), method=method)
        assert new.changed_span == (traj.times[i - 1], traj.times[i + 1])
        for k in (i - 1, i + 1):
            for nu in range(order + 1):
                tol = JUMP_RTOL * deriv_scale(new, nu)
                # the patch's own end data equal the untouched neighbour's
                if 0 < k < N:
                    np.testing.assert_allclose(left_limit(new, k, nu), right_limit(new, k, nu), rtol=0,
                                               atol=tol)
                # and the untouched pieces are the old ones
                if k == i - 1 and k > 0:
                    np.testing.assert_array_equal(left_limit(new, k, nu), left_limit(traj, k, nu))
                if k == i + 1 and k < N:
                    np.testing.assert_array_equal(right_limit(new, k, nu), right_limit(traj, k, nu))


# -- the fractions of math.md §3-§4 on uniform knots ---------------------------------------------------
def _uniform_bspline(n=14, dof=2, h=0.7, seed=3):
    rng = np.random.default_rng(seed)
    t = 1.5 + h * np.arange(n + 1)
    return so.plan(t, rng.normal(size=(n + 1, dof)), engine="bspline")


THEOREM1 = {-2: 3 / 26, -1: -6 / 13, 0: 45 / 26, 1: -6 / 13, 2: 3 / 26}
FRACTIONS = [
    # method, criterion, window, {offset of control row from the paper's d_i: weight}, {knot offset: effect}
    ("one-point", "S", 2, {0: 3 / 2}, {1: 1 / 4}),
    ("three-point", "S", 2, {-1: -3 / 8, 0: 27 / 16, 1: -3 / 8}, {1: 1 / 32, 2: -1 / 16}),
    ("five-point", "S", 2, THEOREM1, {1: 0, 2: 0, 3: 1 / 52}),
    ("optimal", "S", 2, THEOREM1, {1: 0, 2: 0, 3: 1 / 52}),
    ("optimal", "S", 1, {-1: -3 / 7, 0: 12 / 7, 1: -3 / 7}, {1: 0, 2: -1 / 14}),
    ("optimal", "minmax", 1, {-1: -1 / 3, 0: 5 / 3, 1: -1 / 3}, {1: None, 2: None}),  # |α| = 1/18
    ("optimal", "minmax", 2, {-2: 3 / 35, -1: -3 / 7, 0: 12 / 7, 1: -3 / 7, 2: 3 / 35},
     {1: None, 2: None, 3: None}),  # |α| = 1/70
]


@pytest.mark.parametrize("method,criterion,window,weights,effects", FRACTIONS)
def test_uniform_fractions_from_correction(method, criterion, window, weights, effects):
    traj = _uniform_bspline()
    n = traj.times.size - 1
    i = 7
    c = traj.correction(i, method=method, criterion=criterion, window=window)
    # row r of control_points is the paper's d_{r-1}: d_{i+o} is row i+1+o
    want_rows = np.array(sorted(i + 1 + o for o in weights))
    want_w = np.array([weights[r - i - 1] for r in want_rows])
    np.testing.assert_array_equal(np.sort(c.indices), want_rows)
    order = np.argsort(c.indices)
    np.testing.assert_allclose(np.asarray(c.weights)[order], want_w, rtol=0, atol=1e-12)
    e = np.asarray(c.knot_effects)
    assert e.shape == (n + 1,)
    assert e[i] == 1.0
    minmax_level = 1 / 18 if window == 1 else 1 / 70
    reach = max(effects)
    for off in range(1, n):
        for k in (i - off, i + off):
            if not 0 <= k <= n:
                continue
            if off > reach:
                assert e[k] == 0.0, (k, e[k])
            elif effects[off] is None:  # minmax: every effect at the same level
                assert abs(abs(e[k]) - minmax_level) <= 1e-12, (k, e[k])
            else:
                assert abs(e[k] - effects[off]) <= 1e-12, (k, e[k])


@pytest.mark.parametrize("method,criterion,window", [f[:3] for f in FRACTIONS] + [("optimal", "L2", 2),
                                                                                   ("optimal", "L2", 1)])
def test_correction_matches_the_trajectory_change(method, criterion, window):
    """knot_effects and the control-point weights describe what modify() actually does, checked with an
    independent basis (scipy's BSpline on the same knot vector)."""
    traj = _uniform_bspline()
    i, m = 7, np.array([0.3, -0.8])
    c = traj.correction(i, method=method, criterion=criterion, window=window)
    new = traj.modify(i, m, method=method, criterion=criterion, window=window)
    d_old, d_new = traj.control_points, new.control_points
    want = np.array(d_old)
    want[c.indices] += np.multiply.outer(c.weights, m)
    np.testing.assert_allclose(d_new, want, rtol=0, atol=1e-14 * np.abs(want).max())
    changed = np.flatnonzero(np.any(d_new != d_old, axis=1))
    assert set(changed) <= set(np.asarray(c.indices).tolist())
    t = traj.times
    np.testing.assert_allclose(new(t) - traj(t), np.multiply.outer(c.knot_effects, m), rtol=0, atol=1e-13)
    # independent oracle: scipy's B-spline with the new control points
    ref = BSpline(traj.knot_vector, d_new, 3)
    ts = dense(traj, 10)
    np.testing.assert_allclose(new(ts), ref(ts), rtol=0, atol=1e-12 * np.abs(d_new).max())
    assert new.changed_span == pytest.approx(c.span, rel=0, abs=0)


# -- non-uniform knots: the optimal corrections ----------------------------------------------------------
def _collocation(traj):
    """A[k, r] = N_r(t_k) from scipy (an oracle independent of the library's basis code)."""
    return BSpline.design_matrix(traj.times, traj.knot_vector, 3).toarray()


def _lp_oracle(A, i, rows, criterion):
    """The optimum of math.md §4 over the control rows ``rows`` by scipy's linprog (HiGHS)."""
    a = A[i, rows]
    AK = np.delete(A[:, rows], i, axis=0)
    AK = AK[np.any(AK != 0, axis=1)]
    p, q = rows.size, AK.shape[0]
    if criterion == "S":
        c = np.concatenate([np.zeros(p), np.ones(q)])
        G = np.block([[AK, -np.eye(q)], [-AK, -np.eye(q)]])
        Aeq = np.concatenate([a, np.zeros(q)])[None]
    else:
        c = np.concatenate([np.zeros(p), [1.0]])
        G = np.block([[AK, -np.ones((q, 1))], [-AK, -np.ones((q, 1))]])
        Aeq = np.concatenate([a, [0.0]])[None]
    res = linprog(c, A_ub=G, b_ub=np.zeros(2 * q), A_eq=Aeq, b_eq=[1.0], bounds=(None, None), method="highs")
    assert res.status == 0
    return res.fun


def _window_rows(i, n, window):
    return np.arange(max(i + 1 - window, 2), min(i + 1 + window, n) + 1)


@pytest.mark.parametrize("criterion", ["S", "minmax", "L2"])
@pytest.mark.parametrize("window", [1, 2, 3])
def test_optimal_on_nonuniform_knots(criterion, window):
    rng = np.random.default_rng(11 + window)
    n = 13
    t = random_times(rng, n, lo=0.2, hi=2.5)
    q = rng.normal(size=(n + 1, 2))
    v0, vn = rng.normal(size=2), rng.normal(size=2)
    traj = so.plan(t, q, engine="bspline", v0=v0, vn=vn)
    A = _collocation(traj)
    for i in range(1, n):
        c = traj.correction(i, method="optimal", criterion=criterion, window=window)
        e = np.asarray(c.knot_effects)
        others = np.delete(e, i)
        rows = _window_rows(i, n, window)
        assert set(np.asarray(c.indices).tolist()) <= set(rows.tolist())
        # the claimed effects are those of the weights (scipy collocation)
        w = np.zeros(n + 3)
        w[c.indices] = c.weights
        np.testing.assert_allclose(A @ w, e, rtol=0, atol=1e-13)
        assert e[i] == 1.0
        if criterion == "L2":  # min |A_K w|^2 subject to a.w = 1: KKT solve in numpy
            a, AK = A[i, rows], np.delete(A[:, rows], i, axis=0)
            p = rows.size
            K = np.block([[2 * AK.T @ AK, a[:, None]], [a[None], np.zeros((1, 1))]])
            x = np.linalg.lstsq(K, np.concatenate([np.zeros(p), [1.0]]), rcond=None)[0][:p]
            best = float(np.sum((AK @ x) ** 2))
            assert float(np.sum(others**2)) <= best * (1 + 1e-9) + 1e-15, (i, np.sum(others**2), best)
        else:
            best = _lp_oracle(A, i, rows, criterion)
            got = float(np.abs(others).sum() if criterion == "S" else np.abs(others).max())
            assert got == pytest.approx(best, rel=1e-9, abs=1e-15), (i, got, best)
        # modify: exact hit, ends kept
        m = rng.normal(size=2)
        new = traj.modify(i, m, method="optimal", criterion=criterion, window=window)
        assert _hit_error(traj, new, [i], m) <= HIT_RTOL * np.abs(q).max()
        for tt in (t[0], t[-1]):
            for nu in (0, 1):
                np.testing.assert_allclose(new(tt, nu), traj(tt, nu), rtol=0,
                                           atol=1e-13 * deriv_scale(traj, nu))
        np.testing.assert_array_equal(new.control_points[[0, 1, n + 1, n + 2]],
                                      traj.control_points[[0, 1, n + 1, n + 2]])


def test_five_point_refuses_nonuniform_knots(rng):
    traj, _ = random_traj(rng, "bspline", 14, 2)
    for i in range(1, 14):
        with pytest.raises(so.MethodError, match="optimal"):
            traj.correction(i, method="five-point")
        with pytest.raises(so.MethodError, match="optimal"):
            traj.modify(i, [0.1, 0.2], method="five-point")
    # uniform knots, but too close to the ends for Theorem 1
    uni = _uniform_bspline(n=14)
    for i in (1, 2, 3, 11, 12, 13):
        with pytest.raises(so.MethodError, match="optimal"):
            uni.correction(i, method="five-point")
    uni.correction(4, method="five-point")
    uni.correction(10, method="five-point")


def test_s_optimal_never_worse_than_eq16(rng):
    for trial in range(5):
        traj, _ = random_traj(rng, "bspline", 12, 1)
        for i in range(2, 11):
            s = traj.correction(i, method="optimal", criterion="S", window=2)
            three = traj.correction(i, method="three-point")
            assert np.abs(s.knot_effects).sum() <= np.abs(three.knot_effects).sum() + 1e-12, (trial, i)


def test_correction_cached_and_independent_of_positions(rng):
    t, q, v0, vn = random_problem(rng, 10, 2)
    a = so.plan(t, q, engine="bspline", v0=v0, vn=vn)
    b = so.plan(t, -3 * q + 1, engine="bspline", v0=vn, vn=v0)
    for i in range(11):
        ca, cb = a.correction(i), b.correction(i)
        np.testing.assert_array_equal(ca.weights, cb.weights)
        np.testing.assert_array_equal(ca.knot_effects, cb.knot_effects)
        assert not ca.knot_effects.flags.writeable


def test_end_knots_move_the_end_control_point(rng):
    traj, _ = random_traj(rng, "bspline", 9, 2)
    n = 9
    for i, row in ((0, 0), (n, n + 2)):
        for method in ("optimal", "one-point", "three-point", "five-point"):
            c = traj.correction(i, method=method)
            np.testing.assert_array_equal(c.indices, [row])
            e = np.zeros(n + 1)
            e[i] = 1.0
            np.testing.assert_array_equal(c.knot_effects, e)


# -- online use: t_now --------------------------------------------------------------------------------
@pytest.mark.parametrize("engine,method", LOCAL_CASES)
def test_t_now_honoured_or_refused(engine, method):
    rng = np.random.default_rng(seed_of("t_now", engine, method))
    traj, _ = random_traj(rng, engine, N, DOF)
    t = traj.times
    scale = max(1.0, np.abs(traj.positions).max())
    i = 7
    # where each method can still act: the first knot time its change may touch
    first = {"one-point": i - 2, "three-point": i - 3, "recompute": 0}.get(method, i - 1)
    for lo_k, frac in ((i - 4, 0.5), (i - 3, 0.3), (i - 2, 0.6), (i - 1, 0.0), (i - 1, 0.5)):
        t_now = float(t[lo_k] + frac * (t[lo_k + 1] - t[lo_k]))
        m = rng.normal(0.0, 0.5, DOF)
        can = t_now <= t[first] and method != "recompute"
        if method == "optimal":
            can = t_now <= t[i - 1]  # shifts its window; row d_{i+1} starts at t_{i-1}
        if not can:
            with pytest.raises(so.MethodError):
                traj.modify(i, m, method=method, t_now=t_now)
            continue
        new = traj.modify(i, m, method=method, t_now=t_now)
        assert new.changed_span[0] >= t_now
        past = dense(traj)
        past = np.append(past[past < t_now], t_now)
        for nu in range(4):  # the closed interval [t_0, t_now], t_now on a knot too: bit for bit
            assert np.array_equal(new(past, nu), traj(past, nu)), (t_now, nu)
            assert np.array_equal(new(t_now, nu), traj(t_now, nu)), (t_now, nu)
        t_right = float(np.nextafter(t_now, np.inf))
        for nu in range(CONTINUITY[engine] + 1):  # continuous across t_now (from the right)
            np.testing.assert_allclose(new(t_right, nu), traj(t_now, nu), rtol=0,
                                       atol=JUMP_RTOL * deriv_scale(traj, nu))
        assert _hit_error(traj, new, [i], m) <= HIT_RTOL * scale
        assert np.all(knot_jumps(new, CONTINUITY[engine]) <= JUMP_RTOL)
        if engine == "bspline":
            c = traj.correction(i, method=method, t_now=t_now)
            assert np.all(c.knot_effects[t <= t_now] == 0.0)


@pytest.mark.parametrize("engine,method", LOCAL_CASES)
def test_t_now_on_a_knot_keeps_the_closed_past_bit_for_bit(engine, method):
    """t_now exactly on knot t_j: every derivative 0..3 at t_now and before is unchanged, by the scalar and
    the batch path and whatever else the batch holds, also after further changes, and the speed bound still
    covers the kept values at t_now."""
    rng = np.random.default_rng(seed_of("t_now-knot", engine, method))
    traj, _ = random_traj(rng, engine, N, DOF)
    t = traj.times
    if method == "recompute":
        pytest.skip("recompute refuses t_now > t_0 (test_recompute_refuses_t_now)")
    tried = 0
    for j in range(1, 4):
        t_now = float(t[j])
        # the nearest knot the method can move without touching [t_0, t_now] (test_t_now_honoured_or_refused)
        near = j + {"one-point": 2, "three-point": 3, "five-point": 4}.get(method, 1)
        new = traj.modify(near, rng.normal(0.0, 0.5, DOF), method=method, t_now=t_now)
        newer = new.modify(near + 2, rng.normal(0.0, 0.5, DOF), method=method, t_now=t_now)
        assert new.changed_span[0] == t_now or method in ("one-point", "three-point", "five-point")
        tried += 1
        past = dense(traj)
        past = np.append(past[past < t_now], t_now)
        mixed = np.concatenate([[t_now], past[::7], [t_now], dense(traj)[-5:]])
        keep = past[::7].size + 2
        for nu in range(4):
            for changed in (new, newer):
                assert np.array_equal(changed(past, nu), traj(past, nu)), (j, nu)
                assert np.array_equal(changed(mixed, nu)[:keep], traj(mixed, nu)[:keep]), (j, nu)
                assert np.array_equal(changed(t_now, nu), traj(t_now, nu)), (j, nu)
                assert np.all(changed.speed_bound(t_now, t_now + 1e-3, nu) >= np.abs(traj(t_now, nu)))
    assert tried


def test_recompute_refuses_t_now(rng):
    traj, _ = random_traj(rng, "cubic", 8, 2)
    with pytest.raises(so.MethodError, match="recompute"):
        traj.modify(5, [0.1, 0.1], method="recompute", t_now=float(traj.times[1]))


# -- several knots at once ------------------------------------------------------------------------------
@pytest.mark.parametrize("engine,method", LOCAL_CASES)
@pytest.mark.parametrize("offsets", [(0, 1), (0, 2), (0, 3), (0, 1, 2), (0, 2, 4), (-1, 0, 3)])
def test_multi_knot_hits_every_knot(engine, method, offsets):
    rng = np.random.default_rng(seed_of("multi", engine, method, offsets))
    traj, _ = random_traj(rng, engine, 14, DOF)
    base = 5
    knots = [base + o for o in offsets]
    m = rng.normal(0.0, 0.5, (len(knots), DOF))
    new = traj.modify(knots, m, method=method)
    scale = max(1.0, np.abs(traj.positions).max())
    assert _hit_error(traj, new, knots, m) <= HIT_RTOL * scale
    _assert_local(traj, new)
    _assert_ends_kept(traj, new, knots, m, method)
    c_all, _ = _continuity_orders(engine, method)
    assert np.all(knot_jumps(new, c_all) <= JUMP_RTOL)
    # the order of the knots in the call does not matter
    rev = traj.modify(knots[::-1], m[::-1], method=method)
    np.testing.assert_allclose(rev(dense(traj, 5)), new(dense(traj, 5)), rtol=0, atol=1e-13 * scale)


@pytest.mark.parametrize("engine", so.ENGINES)
def test_chained_modifications_keep_far_knots(engine):
    rng = np.random.default_rng(seed_of("chain", engine))
    n = 40
    traj, _ = random_traj(rng, engine, n, DOF)
    t = traj.times
    orig_vals = [traj(t, nu) for nu in range(3)]
    cur = traj
    spans = []
    scale = max(1.0, np.abs(traj.positions).max())
    for step in range(50):
        i = int(rng.integers(12, 29))
        m = rng.normal(0.0, 0.2, DOF)
        new = cur.modify(i, m)
        assert _hit_error(cur, new, [i], m) <= HIT_RTOL * scale, step
        spans.append(new.changed_span)
        cur = new
    assert len(cur.modifications) == 50
    far = [k for k in range(n + 1)
           if all(t[k] < a or (t[k] >= b and k < n) for a, b in spans)]
    assert len(far) >= 10
    for nu in range(3):
        np.testing.assert_array_equal(cur(t[far], nu), orig_vals[nu][far])
    assert np.all(knot_jumps(cur, CONTINUITY[engine]) <= JUMP_RTOL)


@pytest.mark.parametrize("method", ["trig3", "trig4", "quintic"])
def test_chained_cubic_patches_with_every_method(method):
    rng = np.random.default_rng(99)
    traj, _ = random_traj(rng, "cubic", 30, 2)
    cur = traj
    for _ in range(50):
        i = int(rng.integers(1, 30))
        m = rng.normal(0.0, 0.2, 2)
        new = cur.modify(i, m, method=method)
        assert _hit_error(cur, new, [i], m) <= HIT_RTOL * max(1.0, np.abs(traj.positions).max())
        _assert_local(cur, new)
        _assert_ends_kept(cur, new, [i], m, method)
        cur = new
    assert np.all(knot_jumps(cur, 2) <= JUMP_RTOL)


def test_recompute_equals_scipy(rng):
    t, q, v0, vn = random_problem(rng, 15, 4)
    traj = so.plan(t, q, engine="cubic", v0=v0, vn=vn)
    for knots in ([6], [0], [15], [2, 3, 9]):
        m = rng.normal(size=(len(knots), 4))
        new = traj.modify(knots, m, method="recompute")
        qn = q.copy()
        qn[knots] += m
        ref = CubicSpline(t, qn, bc_type=((1, v0), (1, vn)))
        ts = dense(traj, 15)
        for nu in range(4):
            want = ref(ts, nu)
            np.testing.assert_allclose(new(ts, nu), want, rtol=0, atol=1e-10 * np.abs(want).max())


# -- knots_affecting and speed_bound -----------------------------------------------------------------
@pytest.mark.parametrize("engine,method", LOCAL_CASES)
def test_knots_affecting_contains_every_affecting_knot(engine, method):
    rng = np.random.default_rng(seed_of("affect", engine, method))
    n = 14
    traj, _ = random_traj(rng, engine, n, 2)
    t = traj.times
    for a, b in ((t[5] + 0.3 * (t[6] - t[5]), t[7] + 0.1 * (t[8] - t[7])), (t[0], t[1]), (t[9], t[9] + 1e-3),
                 (t[3], t[8]), (t[12] + 0.5 * (t[13] - t[12]), t[14])):
        claimed = set(traj.knots_affecting(a, b, method=method).tolist())
        ts = np.linspace(a, b, 400)[1:-1]
        for k in range(n + 1):
            if _refuses(engine, method, k, n):
                continue
            new = traj.modify(k, rng.normal(size=2), method=method)
            if any(not np.array_equal(new(ts, nu), traj(ts, nu)) for nu in range(4)):
                assert k in claimed, (a, b, k, sorted(claimed))


SPEED_CASES = [(e, "planned") for e in so.ENGINES] + [
    (e, m) for e, m in CASES if m not in ("five-point", "recompute")]


@pytest.mark.parametrize("engine,label", SPEED_CASES)
def test_speed_bound_is_an_upper_bound(engine, label):
    rng = np.random.default_rng(seed_of("speed", engine, label))
    traj, _ = random_traj(rng, engine, 10, 3)
    if label != "planned":
        traj = traj.modify([3, 7], rng.normal(size=(2, 3)), method=label)
    rng = np.random.default_rng(17)
    t = traj.times
    intervals = [(t[0], t[-1]), (t[2], t[5]), (t[3] + 0.1, t[3] + 0.2), (t[6] - 0.3, t[8] + 0.05)]
    intervals += [tuple(np.sort(rng.uniform(t[0], t[-1], 2))) for _ in range(6)]
    for a, b in intervals:
        ts = np.linspace(a, b, 20001)
        for nu in (1, 2, 3):
            bound = traj.speed_bound(a, b, nu)
            assert bound.shape == (traj.dof,)
            sampled = np.abs(traj(ts, nu)).max(axis=0)
            assert np.all(bound >= sampled * (1 - 1e-12)), (a, b, nu, bound, sampled)
        if engine in ("cubic", "bspline") and label in ("planned", "optimal", "one-point", "three-point"):
            # exact on cubic pieces: the velocity is quadratic; dense sampling gets within O(dt²)
            v = traj.speed_bound(a, b, 1)
            np.testing.assert_allclose(v, np.abs(traj(ts, 1)).max(axis=0), rtol=1e-6)


# -- hypothesis properties ------------------------------------------------------------------------------
@st.composite
def _modifications(draw):
    engine, method = draw(st.sampled_from(LOCAL_CASES))
    n = draw(st.integers(4, 12))
    dof = draw(st.integers(1, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    h_scale = draw(st.floats(0.05, 20.0))
    t = (draw(st.floats(-5.0, 5.0)) + np.concatenate([[0.0], np.cumsum(rng.uniform(0.7, 1.4, n))])) * h_scale
    q = rng.normal(0.0, draw(st.floats(0.1, 5.0)), (n + 1, dof))
    knots = sorted(draw(st.sets(st.integers(0, n), min_size=1, max_size=3)))
    if any(_refuses(engine, method, k, n) for k in knots):
        knots = [k for k in knots if not _refuses(engine, method, k, n)] or [0]
    m = rng.normal(0.0, draw(st.floats(0.01, 2.0)), (len(knots), dof))
    return engine, method, t, q, knots, m


@settings(max_examples=60, deadline=None, derandomize=True)
@given(case=_modifications())
def test_property_modification_is_local_exact_and_smooth(case):
    engine, method, t, q, knots, m = case
    traj = so.plan(t, q, engine=engine)
    new = traj.modify(knots, m, method=method)
    scale = max(np.abs(q).max(), np.abs(m).max())
    _assert_local(traj, new)
    _assert_ends_kept(traj, new, knots, m, method)
    assert _hit_error(traj, new, knots, m) <= HIT_RTOL * scale, (_hit_error(traj, new, knots, m), scale)
    c_all, _ = _continuity_orders(engine, method)
    assert np.all(knot_jumps(new, c_all) <= JUMP_RTOL), knot_jumps(new, c_all)


@pytest.mark.parametrize("engine", so.ENGINES if hasattr(so, "ENGINES") else ("bspline", "cubic", "trig3", "trig4"))
def test_zero_displacements_give_the_trajectory_itself_where_the_engine_says_so(engine):
    """``MODIFY_ADDS`` (the planner takes the trajectory itself for U_0 = modify(knots, 0) where it is set):
    every method, knot set and t_now of such an engine gives the trajectory back value for value (positions,
    velocities, accelerations); the others do not (the trig engines re-solve their pieces, equal to rounding;
    the cubic engine's patches replace pieces by another curve through the same knots)."""
    from splineopt.trajectory import METHODS

    rng = np.random.default_rng(11)
    ts = np.cumsum(np.r_[0.0, rng.uniform(0.4, 1.2, 12)])
    tr = so.plan(ts, rng.normal(size=(13, 3)), engine=engine)
    s = np.linspace(ts[0], ts[-1], 1501)
    worst, tried = 0.0, 0
    for method in METHODS[engine]:
        for knots in ([5], [4, 6], [3, 4, 5], [2], [11]):
            for t_now in (None, float(ts[1]) + 0.1):
                try:
                    u = tr.modify(knots, np.zeros((len(knots), 3)), method=method, t_now=t_now)
                except so.MethodError:  # this knot set cannot keep t_now with this method
                    continue
                tried += 1
                worst = max(worst, max(float(np.abs(u(s, nu) - tr(s, nu)).max()) for nu in range(3)))
    assert tried >= 8
    if type(tr).MODIFY_ADDS:
        assert worst == 0.0
    else:
        assert worst > (1e-3 if engine == "cubic" else 0.0)


@pytest.mark.parametrize("engine", ("bspline", "cubic", "trig3", "trig4"))
def test_positions_at_the_knots_read_from_the_knot_data_equal_evaluation(engine):
    """Trajectory._at_knots (the planner's displaced knots read without evaluation): where an engine answers,
    the values equal evaluation at the knot times (the Hermite weights there are exactly 1 and 0), also after
    modifications and with t_now; None where a patch or a pin could give another value there."""
    rng = np.random.default_rng(3)
    ts = np.cumsum(np.r_[0.0, rng.uniform(0.3, 1.1, 14)])
    tr = so.plan(ts, rng.normal(size=(15, 4)), engine=engine)
    answered = 0
    for step in range(5):
        got = tr._at_knots(1, 14)
        if got is not None:
            answered += 1
            np.testing.assert_array_equal(got, tr(tr.times[1:14]))
        k = int(rng.integers(3, 12))
        t_now = None if step % 2 else float(ts[k - 2]) + 0.05
        tr = tr.modify(k, rng.normal(0.0, 0.2, 4), t_now=t_now)
    if engine == "bspline":
        assert answered >= 3


def test_knots_affecting_by_bisection_equals_the_searchsorted_rule():
    """Trajectory.knots_affecting (bisection on the knot list): the knots from the interval at or before
    t_start, less the reach, to the one at or after t_end, plus it -- numpy's searchsorted rule -- also for
    times exactly at knots and at the ends."""
    rng = np.random.default_rng(8)
    ts = np.cumsum(np.r_[0.0, rng.uniform(0.2, 1.0, 20)])
    tr = so.plan(ts, rng.normal(size=(21, 2)), engine="bspline")
    picks = np.concatenate([ts, rng.uniform(ts[0], ts[-1], 40)])
    for _ in range(300):
        a, b = np.sort(rng.choice(picks, 2))
        for method in ("optimal", "one-point", "five-point"):
            r = tr.reach(method)
            lo = int(ts.searchsorted(a, side="right")) - 1
            hi = int(ts.searchsorted(b, side="left"))
            want = np.arange(max(lo - r + 1, 0), min(hi + r - 1, tr.n_segments) + 1)
            np.testing.assert_array_equal(tr.knots_affecting(float(a), float(b), method=method), want)
