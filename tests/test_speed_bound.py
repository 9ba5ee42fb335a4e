"""Trajectory.speed_bound: a guaranteed bound of |q^(nu)| on any interval, and a tight one.

Oracle: dense evaluation (2001 points per interval) of the trajectory itself.  Intervals: inside one
segment, sweep-sized steps of 1-20 ms, and spans over 1-3 segments; every engine and every patch kind.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import splineopt as so
from splineopt.trajectory import hermite

#: the median ratio bound / dense maximum asserted for every engine (the polynomial engines' bound is the
#: exact maximum; the grid bounds of the trigonometric and quintic pieces are measured at about 1.01)
TIGHT_MEDIAN = 1.1
#: no single interval may be looser than this on the trigonometric engines (measured worst about 2.3)
TIGHT_MAX = 10.0


def _cases(rng):
    n = 10
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, n - 1))])
    q = rng.standard_normal((n, 3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.IllConditionedWarning)
        out = {e: so.plan(t, q, engine=e) for e in ("cubic", "bspline", "trig3", "trig4")}
        base = out["cubic"]
        for method in ("quintic", "trig3", "trig4"):
            out[f"cubic+{method}"] = base.modify(int(rng.integers(2, n - 2)), rng.normal(0, 0.3, 3), method=method)
        out["trig4+local"] = out["trig4"].modify([3, 6], rng.normal(0, 0.3, (2, 3)))
    return out


def _interval(rng, traj):
    t = traj.times
    kind = rng.integers(3)
    if kind == 0:
        k = int(rng.integers(traj.n_segments))
        a, b = np.sort(rng.uniform(t[k], t[k + 1], 2))
    elif kind == 1:
        a = rng.uniform(t[0], t[-1] - 0.02)
        b = a + rng.uniform(0.001, 0.02)
    else:
        k = int(rng.integers(traj.n_segments - 3))
        a = rng.uniform(t[k], t[k + 1])
        b = min(a + rng.uniform(1.0, 3.0), t[-1])
    return float(a), float(b)


@pytest.fixture(params=[True, False], ids=["compiled", "numpy"])
def hermite_path(request):
    """The cubic Hermite bound from numba's compiled loop or from the numpy path (restored afterwards)."""
    was = hermite._kernel is not None
    if request.param:
        pytest.importorskip("numba")
    hermite.use_compiled_bounds(request.param)
    yield request.param
    hermite.use_compiled_bounds(was)


def test_speed_bound_never_below_the_dense_maximum_and_tight(hermite_path):
    rng = np.random.default_rng(483)
    ratios: dict[str, list[float]] = {}
    for _ in range(12):
        for label, traj in _cases(rng).items():
            for _ in range(6):
                a, b = _interval(rng, traj)
                if rng.random() < 0.2:  # an interval ending exactly on a knot
                    b = float(traj.times[traj.segment_of(b)])
                    a = min(a, b)
                ts = np.linspace(a, b, 2001)
                for nu in (1, 2):
                    dense = np.abs(traj(ts, nu)).max(axis=0)
                    bound = traj.speed_bound(a, b, nu)
                    assert bound.shape == (3,)
                    assert np.all(bound >= dense), (label, a, b, nu, bound - dense)
                    ok = dense > 1e-9
                    ratios.setdefault(label, []).extend((bound[ok] / dense[ok]).tolist())
    for label, r in ratios.items():
        assert np.median(r) <= TIGHT_MEDIAN, (label, np.median(r))
        if label.startswith("trig") or "trig" in label:
            assert max(r) <= TIGHT_MAX, (label, max(r))


@pytest.mark.parametrize("m", [3, 4])
def test_interval_bound_on_single_segments_with_finite_differences(m):
    """The kernel bound itself, against a dense maximum, on random coefficients and sub-intervals of
    segments of every usable length (also nu = 0 and 3)."""
    from splineopt.splines import trig as _trig
    from splineopt.splines import trig_bounds

    rng = np.random.default_rng(7 + m)
    for _ in range(200):
        theta = rng.uniform(_trig.THETA_FLOOR[m] * 1.5, 3.0)
        h = theta / 2
        c = rng.standard_normal((1, 2 * m, 2)) * 10.0 ** rng.uniform(-3, 3)
        sa, sb = np.sort(rng.uniform(-h, h, 2))
        s = np.linspace(sa, sb, 2001)
        for nu in range(4):
            dense = np.abs(_trig.evaluate(m, np.broadcast_to(c, (s.size,) + c.shape[1:]), s, nu)).max(axis=0)
            bound = trig_bounds.interval_bound(m, c, np.array([sa]), np.array([sb]), nu)[0]
            assert np.all(bound >= dense)
            if nu == 3:  # first-order remainder (no 5th-derivative table): guaranteed, not asserted tight
                continue
            # the excess over the maximum is the interpolation remainder, at most (width/4)²/8 <= 0.07 times a
            # bound of |y^(nu+2)| (random coefficients: the ratio to the maximum itself can be large)
            width = sb - sa
            assert np.all(bound - dense <= (width / 4) ** 2 / 8 * trig_bounds.abs_bound(m, c[0], nu + 2) * 1.0001)


def test_compiled_hermite_bound_agrees_with_the_numpy_path(hermite_path):
    """Both paths give the same bound (to a few ulp of the absolute terms) on one and several segments, on
    planned and on locally modified (pinned) cubic and B-spline trajectories, for nu = 1, 2; nu = 0 and 3 and
    patched segments always take the numpy path."""
    pytest.importorskip("numba")
    rng = np.random.default_rng(5150)
    for _ in range(10):
        cases = _cases(rng)
        trajs = [cases["cubic"], cases["bspline"], cases["cubic+quintic"],
                 cases["bspline"].modify([3, 4], rng.normal(0, 0.3, (2, 3)), method="optimal")]
        for traj in trajs:
            for _ in range(20):
                a, b = _interval(rng, traj)
                for nu in (0, 1, 2, 3):
                    hermite.use_compiled_bounds(True)
                    fast = traj.speed_bound(a, b, nu)
                    hermite.use_compiled_bounds(False)
                    ref = traj.speed_bound(a, b, nu)
                    scale = np.abs(ref) + 1e-300
                    assert np.all(np.abs(fast - ref) <= 1e-11 * scale), (nu, a, b, fast - ref)
                    assert np.all(fast >= np.abs(traj(np.linspace(a, b, 201), nu)).max(axis=0))
    hermite.use_compiled_bounds(hermite_path)


def test_compiled_hermite_bound_propagates_nan():
    pytest.importorskip("numba")
    from splineopt.splines._bound_kernels import hermite_bound_kernel

    knots = np.zeros((2, 2, 2))
    knots[1, 0, 1] = np.nan
    out = hermite_bound_kernel(np.array([0.0, 1.0]), knots, 0, 0, 0.2, 0.7, 1, 1e-12, np.zeros(2))
    assert out[0] == 0.0 and np.isnan(out[1])


def test_compiled_bound_switched_off_stays_off_through_a_check():
    """use_compiled_bounds(False) holds until it is turned on again: a check's warm_up() does not undo it."""
    pytest.importorskip("numba")
    import splineopt.models as models

    robot = models.robot("planar4")
    traj = so.plan(np.linspace(0, 2, 5), np.zeros((5, robot.dof)), engine="bspline")
    try:
        hermite.use_compiled_bounds(False)
        so.check(traj, robot, so.Scene([]), margin=0.01)
        assert hermite._kernel is None and not traj.warm_up()
        hermite.use_compiled_bounds(True)
        assert traj.warm_up() and hermite._kernel is not None
    finally:
        hermite.use_compiled_bounds(True)


def test_speed_bounds_of_many_intervals_equal_speed_bound_on_each(hermite_path):
    """Trajectory.speed_bounds(edges) row by row bit for bit the speed_bound of each interval, on every engine
    and patch kind, with pins (a modification from t_now at a knot), grids reaching past the domain's ends and
    empty intervals, for the first and the second derivative."""
    rng = np.random.default_rng(41)
    cases = _cases(rng)
    b = cases["bspline"]
    cases["bspline+pinned"] = b.modify(5, rng.normal(0, 0.3, 3), t_now=float(b.times[3]))
    compared = 0
    for name, traj in cases.items():
        t0, tn = float(traj.times[0]), float(traj.times[-1])
        grids = [np.linspace(t0, tn, 171), np.sort(rng.uniform(t0, tn, 40)), np.array([t0, t0, 0.5 * tn, tn]),
                 np.linspace(t0 - 0.5, tn + 0.5, 23), np.array([tn, tn + 1.0])]
        for edges in grids:
            for nu in (1, 2):
                got = traj.speed_bounds(edges, nu)
                ref = np.array([traj.speed_bound(edges[i], edges[i + 1], nu) for i in range(edges.size - 1)])
                assert got.shape == ref.shape
                assert np.array_equal(got, ref), (name, nu)
                compared += got.shape[0]
    assert compared > 3000
