"""The spline engines through the public API: plan(), Trajectory evaluation and attributes."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import CONTINUITY, deriv_scale, knot_jumps, left_limit, random_problem, random_traj, right_limit
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import CubicSpline, make_interp_spline

import splineopt as so

ENGINES = so.ENGINES
#: relative agreement with scipy required (relative to the scale of each derivative)
SCIPY_RTOL = 1e-10
#: knot interpolation, relative to the data scale.  Cubic pieces: a banded solve, rounding only.  Trig pieces
#: lose about log10(cond(T)) digits (math.md §1: cond(T) grows like θ^-5 / θ^-7); on the intervals drawn here
#: (θ in [0.47, 1.1] rad) cond(T) is about 1e3 for m = 3 and 1e5 .. 1e7 for m = 4.
INTERP_RTOL = {"cubic": 1e-13, "bspline": 1e-13, "trig3": 1e-12, "trig4": 1e-10}
#: continuity at the knots: jump relative to the scale of the derivative (true jumps are O(1))
JUMP_RTOL = 1e-10


# -- agreement with scipy ---------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ["cubic", "bspline"])
@pytest.mark.parametrize("dof", [1, 7])
@pytest.mark.parametrize("seed", range(4))
def test_equals_scipy_clamped_cubic(engine, dof, seed):
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(2, 30))
    t = np.sort(rng.uniform(-5.0, 20.0, n + 1))
    t = t[0] + np.concatenate([[0.0], np.cumsum(rng.uniform(0.05, 3.0, n))])  # strongly non-uniform
    q = rng.normal(0.0, 2.0, (n + 1, dof))
    v0, vn = rng.normal(0.0, 1.5, dof), rng.normal(0.0, 1.5, dof)
    traj = so.plan(t, q, engine=engine, v0=v0, vn=vn)
    ref = CubicSpline(t, q, bc_type=((1, v0), (1, vn)))
    ts = np.concatenate([t, rng.uniform(t[0], t[-1], 500)])
    for nu in range(4):
        want = ref(ts, nu)
        scale = max(np.abs(want).max(), 1.0)
        np.testing.assert_allclose(traj(ts, nu), want, rtol=0, atol=SCIPY_RTOL * scale, err_msg=f"nu={nu}")


def test_bspline_control_points_and_knot_vector_equal_scipy(rng):
    n, dof = 15, 4
    t, q, v0, vn = random_problem(rng, n, dof)
    traj = so.plan(t, q, engine="bspline", v0=v0, vn=vn)
    ref = make_interp_spline(t, q, k=3, bc_type=([(1, v0)], [(1, vn)]))
    d = traj.control_points
    tk = traj.knot_vector
    assert d.shape == (n + 3, dof)
    assert tk.shape == (n + 7,)
    np.testing.assert_array_equal(tk[:4], np.full(4, t[0]))
    np.testing.assert_array_equal(tk[-4:], np.full(4, t[-1]))
    np.testing.assert_array_equal(tk[3:-3], t)
    np.testing.assert_array_equal(tk, ref.t)
    np.testing.assert_allclose(d, ref.c, rtol=0, atol=1e-12 * np.abs(ref.c).max())
    np.testing.assert_allclose(d[0], q[0], rtol=0, atol=1e-14 * np.abs(q).max())  # d_{-1} = q_0
    # math.md §3 end condition with the 1/3 fix: d_0 = q_0 + v_0 (t_1 - t_0) / 3
    np.testing.assert_allclose(d[1], q[0] + v0 * (t[1] - t[0]) / 3, rtol=0, atol=1e-12 * np.abs(q).max())
    np.testing.assert_allclose(d[-2], q[-1] - vn * (t[-1] - t[-2]) / 3, rtol=0, atol=1e-12 * np.abs(q).max())


@pytest.mark.parametrize("engine", ["cubic", "trig3", "trig4"])
def test_control_points_only_for_bspline(engine, rng):
    t, q, _, _ = random_problem(rng, 5, 2)
    traj = so.plan(t, q, engine=engine)
    with pytest.raises(so.MethodError, match="bspline"):
        _ = traj.control_points
    with pytest.raises(so.MethodError, match="bspline"):
        _ = traj.knot_vector


# -- interpolation, continuity, end conditions --------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("dof", [1, 7])
def test_interpolates_every_knot(engine, dof, rng):
    t, q, v0, vn = random_problem(rng, 17, dof)
    traj = so.plan(t, q, engine=engine, v0=v0, vn=vn)
    scale = max(1.0, np.abs(q).max())
    np.testing.assert_allclose(traj(t), q, rtol=0, atol=INTERP_RTOL[engine] * scale)
    for k in range(t.size):
        np.testing.assert_allclose(traj(t[k]), q[k], rtol=0, atol=INTERP_RTOL[engine] * scale)
        if k > 0:  # the left piece interpolates too
            np.testing.assert_allclose(left_limit(traj, k, 0), q[k], rtol=0, atol=INTERP_RTOL[engine] * scale)
    np.testing.assert_allclose(traj.positions, q, rtol=0, atol=INTERP_RTOL[engine] * scale)


@pytest.mark.parametrize("engine", ENGINES)
def test_continuity_at_interior_knots(engine, rng):
    t, q, v0, vn = random_problem(rng, 20, 7)
    traj = so.plan(t, q, engine=engine, v0=v0, vn=vn)
    c = CONTINUITY[engine]
    jumps = knot_jumps(traj, 3)
    assert np.all(jumps[: c + 1] <= JUMP_RTOL), (engine, jumps)
    if c < 3:  # the next derivative does jump (the check can tell a jump from none)
        assert jumps[c + 1] > 1e-3, (engine, jumps)


@pytest.mark.parametrize("engine", ENGINES)
def test_end_velocities_honoured(engine, rng):
    t, q, v0, vn = random_problem(rng, 9, 5)
    traj = so.plan(t, q, engine=engine, v0=v0, vn=vn)
    tol = JUMP_RTOL * deriv_scale(traj, 1)
    np.testing.assert_allclose(traj(t[0], 1), v0, rtol=0, atol=tol)
    np.testing.assert_allclose(traj(t[-1], 1), vn, rtol=0, atol=tol)
    if engine.startswith("trig"):  # the trig engines fix the higher end derivatives to zero
        m = int(engine[-1])
        for nu in range(2, m):
            tol = JUMP_RTOL * deriv_scale(traj, nu)
            np.testing.assert_allclose(traj(t[0], nu), 0.0, rtol=0, atol=tol)
            np.testing.assert_allclose(traj(t[-1], nu), 0.0, rtol=0, atol=tol)


@pytest.mark.parametrize("engine", ENGINES)
def test_default_end_velocities_are_zero(engine, rng):
    t, q, _, _ = random_problem(rng, 6, 2)
    traj = so.plan(t, q, engine=engine)
    tol = JUMP_RTOL * deriv_scale(traj, 1)
    np.testing.assert_allclose(traj(t[[0, -1]], 1), 0.0, rtol=0, atol=tol)


def _overshoot(traj, q):
    """math.md §5: max over segments of how far the curve leaves the range of its two knots [rad]."""
    worst = 0.0
    for k in range(q.shape[0] - 1):
        y = traj(np.linspace(traj.times[k], traj.times[k + 1], 2001))[:, 0]
        hi, lo = max(q[k, 0], q[k + 1, 0]), min(q[k, 0], q[k + 1, 0])
        worst = max(worst, y.max() - hi, lo - y.min(), 0.0)
    return worst


def test_trig_overshoots_more_than_cubic_on_paper_example():
    # paper section 4: q = [120, 60, 80, 120, 0] deg at t = [0, 2, 5, 8, 10] s, v0 = vn = 0 (remark of 2.2)
    t = np.array([0.0, 2.0, 5.0, 8.0, 10.0])
    q = np.deg2rad([120.0, 60.0, 80.0, 120.0, 0.0])[:, None]
    over = {e: _overshoot(so.plan(t, q, engine=e), q) for e in ENGINES}
    assert over["bspline"] == pytest.approx(over["cubic"], rel=1e-9)
    assert over["cubic"] > 0.0
    assert over["trig3"] > over["cubic"]
    assert over["trig4"] > over["cubic"]


# -- evaluation API ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_scalar_and_batch_agree_and_shapes(engine, rng):
    t, q, v0, vn = random_problem(rng, 11, 4)
    traj = so.plan(t, q, engine=engine, v0=v0, vn=vn)
    ts = np.concatenate([t, rng.uniform(t[0], t[-1], 200)])
    for nu in range(4):
        batch = traj(ts, nu)
        assert batch.shape == (ts.size, 4)
        one = np.stack([traj(float(x), nu) for x in ts])
        assert traj(float(ts[3]), nu).shape == (4,)
        np.testing.assert_allclose(batch, one, rtol=0, atol=1e-13 * deriv_scale(traj, nu))
        # numpy scalars and python ints are scalars too
        assert traj(np.float64(ts[5]), nu).shape == (4,)
    assert traj(ts.tolist()).shape == (ts.size, 4)
    assert traj(np.empty(0)).shape == (0, 4)
    assert traj(ts[:1]).shape == (1, 4)


@pytest.mark.parametrize("engine", ENGINES)
def test_batch_larger_than_one_chunk(engine, rng):
    t, q, _, _ = random_problem(rng, 8, 2)
    traj = so.plan(t, q, engine=engine)
    ts = rng.uniform(t[0], t[-1], 70000)  # more than one evaluation chunk
    idx = rng.integers(0, ts.size, 50)
    got = traj(ts, 2)
    want = np.stack([traj(float(ts[j]), 2) for j in idx])
    np.testing.assert_allclose(got[idx], want, rtol=0, atol=1e-13 * deriv_scale(traj, 2))


@pytest.mark.parametrize("engine", ENGINES)
def test_one_dimensional_positions_give_dof_one(engine, rng):
    t, q, _, _ = random_problem(rng, 7, 1)
    traj = so.plan(t, q[:, 0], engine=engine, v0=0.3, vn=-0.2)
    assert traj.dof == 1
    assert traj(t[2]).shape == (1,)
    assert traj(t).shape == (t.size, 1)
    assert traj.positions.shape == (t.size, 1)
    tol = JUMP_RTOL * deriv_scale(traj, 1)
    np.testing.assert_allclose(traj(t[[0, -1]], 1)[:, 0], [0.3, -0.2], rtol=0, atol=tol)


@pytest.mark.parametrize("engine", ENGINES)
def test_attributes(engine, rng):
    t, q, _, _ = random_problem(rng, 6, 3)
    traj = so.plan(t, q, engine=engine)
    assert traj.engine == engine
    assert traj.dof == 3
    assert traj.duration == pytest.approx(t[-1] - t[0], rel=1e-15)
    np.testing.assert_array_equal(traj.times, t)
    assert traj.changed_span is None
    assert traj.modifications == ()


@pytest.mark.parametrize("engine", ENGINES)
def test_derivatives_match_finite_differences(engine, rng):
    t, q, v0, vn = random_problem(rng, 7, 2)
    traj = so.plan(t, q, engine=engine, v0=v0, vn=vn)
    # interior points away from the knots; central differences with step h have error O(h^2)
    seg = rng.integers(0, t.size - 1, 30)
    ts = t[seg] + rng.uniform(0.2, 0.8, 30) * np.diff(t)[seg]
    h = 1e-4
    for nu in range(1, 4):
        fd = (traj(ts + h, nu - 1) - traj(ts - h, nu - 1)) / (2 * h)
        np.testing.assert_allclose(traj(ts, nu), fd, rtol=0, atol=1e-5 * deriv_scale(traj, nu))


@pytest.mark.parametrize("engine", ENGINES)
def test_outside_domain_raises(engine, rng):
    t, q, _, _ = random_problem(rng, 5, 2)
    traj = so.plan(t, q, engine=engine)
    eps = 1e-9 * traj.duration
    for bad in (t[0] - eps, t[-1] + eps, t[0] - 100.0, t[-1] + 1e6):
        with pytest.raises(so.DomainError, match="domain"):
            traj(bad)
        with pytest.raises(so.DomainError, match="domain"):
            traj(np.array([t[1], bad]))
    # the closed ends are in the domain
    assert traj(t[0]).shape == (2,) and traj(t[-1]).shape == (2,)


# -- immutability -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
def test_arrays_are_read_only(engine, rng):
    t, q, _, _ = random_problem(rng, 6, 3)
    traj = so.plan(t, q, engine=engine)
    arrays = [traj.times, traj.positions]
    if engine == "bspline":
        arrays += [traj.control_points, traj.knot_vector]
    for a in arrays:
        assert not a.flags.writeable
        with pytest.raises(ValueError):
            a[0] = 99.0
    # the caller's input arrays are not captured: changing them does not change the trajectory
    before = traj(t)
    t_in, q_in = t.copy(), q.copy()
    traj2 = so.plan(t_in, q_in, engine=engine)
    q_in[:] = 0.0
    np.testing.assert_array_equal(traj2(t), before)


@pytest.mark.parametrize("engine", ENGINES)
def test_modify_leaves_original_untouched(engine, rng):
    t, q, _, _ = random_problem(rng, 10, 3)
    traj = so.plan(t, q, engine=engine)
    ts = np.sort(np.concatenate([t, rng.uniform(t[0], t[-1], 400)]))
    before = [traj(ts, nu) for nu in range(4)]
    pos_before = np.array(traj.positions)
    ctrl_before = np.array(traj.control_points) if engine == "bspline" else None
    for method in so.METHODS[engine]:
        if method == "five-point":
            continue  # refuses non-uniform knots (tested in test_modify.py)
        new = traj.modify(4, rng.normal(size=3), method=method)
        assert new is not traj
    for nu in range(4):
        np.testing.assert_array_equal(traj(ts, nu), before[nu])
    np.testing.assert_array_equal(traj.positions, pos_before)
    if engine == "bspline":
        np.testing.assert_array_equal(traj.control_points, ctrl_before)
    assert traj.changed_span is None and traj.modifications == ()


# -- hypothesis properties --------------------------------------------------------------------------------
@st.composite
def _problems(draw):
    n = draw(st.integers(2, 12))
    dof = draw(st.integers(1, 3))
    seed = draw(st.integers(0, 2**32 - 1))
    ratio = draw(st.floats(1.0, 2.0))
    rng = np.random.default_rng(seed)
    h_scale = draw(st.floats(0.01, 100.0))
    h = rng.uniform(1.0, ratio, n) * h_scale
    t0 = draw(st.floats(-10.0, 10.0)) * h_scale
    t = t0 + np.concatenate([[0.0], np.cumsum(h)])
    q = rng.normal(0.0, draw(st.floats(0.01, 10.0)), (n + 1, dof))
    return t, q


@pytest.mark.parametrize("engine", ENGINES)
@settings(max_examples=25, deadline=None, derandomize=True)
@given(problem=_problems())
def test_property_interpolation_and_continuity(engine, problem):
    t, q = problem
    traj = so.plan(t, q, engine=engine)
    scale = np.abs(q).max()
    np.testing.assert_allclose(traj(t), q, rtol=0, atol=INTERP_RTOL[engine] * scale)
    c = CONTINUITY[engine]
    for nu in range(c + 1):
        sc = deriv_scale(traj, nu)
        for k in range(1, t.size - 1):
            jump = np.abs(left_limit(traj, k, nu) - right_limit(traj, k, nu)).max()
            assert jump <= JUMP_RTOL * sc, (nu, k, jump, sc)


def test_bspline_pieces_agree_with_their_control_points():
    """The B-spline's pieces come from the clamped solve; its eq. 7-9 control points (solved lazily) give the
    same knot velocities and, through scipy's BSpline, the same curve."""
    from _bspline_oracles import bspline_knot_velocities
    from scipy.interpolate import BSpline

    rng = np.random.default_rng(11)
    for n in (2, 3, 7, 40):
        t = np.cumsum(rng.uniform(0.2, 2.0, n + 1))
        q = rng.normal(size=(n + 1, 3))
        traj = so.plan(t, q, engine="bspline", v0=rng.normal(size=3), vn=rng.normal(size=3))
        d = traj.control_points
        scale = np.abs(q).max() / (t[-1] - t[0])
        v = bspline_knot_velocities(traj.knot_vector, d)
        assert np.allclose(v, traj(t, 1), rtol=0, atol=1e-11 * scale * n)
        xs = np.linspace(t[0], t[-1], 301)
        assert np.allclose(BSpline(traj.knot_vector, d, 3)(xs), traj(xs), rtol=0, atol=1e-12 * np.abs(q).max() * n)


@pytest.mark.parametrize("engine", so.ENGINES)
def test_plan_neither_freezes_nor_aliases_the_callers_arrays(engine):
    t = np.linspace(0.0, 2.0, 6)
    q = np.random.default_rng(3).normal(size=(6, 2))
    traj = so.plan(t, q, engine=engine)
    assert t.flags.writeable and q.flags.writeable
    before = traj(np.linspace(0.0, 2.0, 50))
    q += 1.0
    t[1] = 0.05
    assert np.array_equal(traj(np.linspace(0.0, 2.0, 50)), before)


# -- the position range of the pieces' control points --------------------------------------------------
@pytest.mark.parametrize("engine", ["cubic", "bspline"])
def test_position_range_is_the_bernstein_hull_of_the_pieces_read(engine):
    """Trajectory._position_range(a, b) is, per joint, the smallest and largest Bernstein coefficient of the
    cubic pieces that evaluation on [a, b] reads -- the same as scipy's BPoly.from_derivatives of the knot
    data -- and bounds every evaluation there; modified trajectories too (their knot data changed)."""
    from scipy.interpolate import BPoly

    rng = np.random.default_rng(71 if engine == "cubic" else 72)
    for trial in range(30):
        traj, _ = random_traj(rng, engine, n=int(rng.integers(3, 14)), dof=3)
        if trial % 3 == 1:
            k = int(rng.integers(1, traj.n_segments))
            traj = traj.modify(k, rng.normal(0.0, 0.3, 3), method=traj.METHODS[0] if engine == "bspline"
                               else "recompute")
        t = traj.times
        a, b = np.sort(rng.uniform(t[0], t[-1], 2))
        if trial % 5 == 2:  # ends on knots
            a, b = float(t[1]), float(t[-2])
        got = traj._position_range(float(a), float(b))
        if got is None:  # only where the trajectory has a patch or a pin in the range
            assert traj._patches is not None or traj._pins is not None
            continue
        lo, hi = got
        k_lo, k_hi = traj.segment_of(a), traj.segment_of(b)
        y = traj(t[k_lo:k_hi + 2])
        v = traj(t[k_lo:k_hi + 2], 1)
        bp = BPoly.from_derivatives(t[k_lo:k_hi + 2], np.stack([y, v], axis=1))
        coef = bp.c[:, : k_hi - k_lo + 1]  # (4, pieces, dof)
        scale = 1.0 + np.abs(coef).max()
        np.testing.assert_allclose(lo, coef.min(axis=(0, 1)), rtol=0, atol=1e-12 * scale)
        np.testing.assert_allclose(hi, coef.max(axis=(0, 1)), rtol=0, atol=1e-12 * scale)
        ts = np.linspace(a, b, 801)
        q = traj(ts)
        assert (q >= lo - 1e-12 * scale).all() and (q <= hi + 1e-12 * scale).all()


def test_position_range_none_for_other_readers_and_reversed_spans():
    rng = np.random.default_rng(73)
    traj, _ = random_traj(rng, "trig3", n=6, dof=2)
    assert traj._position_range(float(traj.times[0]), float(traj.times[-1])) is None
    cub, _ = random_traj(rng, "cubic", n=6, dof=2)
    assert cub._position_range(float(cub.times[3]), float(cub.times[1])) is None
    assert cub._position_range(float("nan"), 1.0) is None
    # a change pinned at t_now (a knot) answers that knot from its source: the range does not tell there
    t_now = float(cub.times[2])
    assert cub.modify(3, [0.2, -0.1], method="trig3", t_now=t_now)._position_range(t_now, t_now + 0.1) is None
    bsp, _ = random_traj(rng, "bspline", n=8, dof=2)
    moved = bsp.modify(5, [0.1, 0.1])
    assert moved._position_range(float(bsp.times[1]), float(bsp.times[3])) is not None
    moved._pins = {2: bsp}
    assert moved._position_range(float(bsp.times[1]), float(bsp.times[3])) is None
    assert moved._position_range(float(bsp.times[4]), float(bsp.times[6])) is not None
