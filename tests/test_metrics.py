"""Tests of splineopt.metrics against independent computations.

Oracles: closed forms on a single Hermite cubic, scipy's CubicSpline (a PPoly whose extrema follow from the
roots of its derivatives), scipy.integrate.quad for ∫ jerk², dense sampling refined by
scipy.optimize.minimize_scalar for the trigonometric pieces, and the knot effects of math.md §3 on uniform
knots for dev.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize_scalar

import splineopt as so
from splineopt import metrics as M

RNG_SEED = 483


def _problem(n: int, dof: int, seed: int = RNG_SEED):
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.7, 1.3, n))])
    q = rng.normal(0.0, 1.0, (n + 1, dof))
    v0 = rng.normal(0.0, 0.5, dof)
    vn = rng.normal(0.0, 0.5, dof)
    return t, q, v0, vn


# -- a single cubic: closed forms ------------------------------------------------------------------------
def test_single_cubic_closed_forms():
    T = 2.0
    traj = so.plan([0.0, T], [0.0, 1.0], engine="cubic")  # y = 3 (t/T)² − 2 (t/T)³
    assert_allclose(M.max_abs(traj, 1), [1.5 / T], rtol=1e-14)  # at t = T/2
    assert_allclose(M.max_abs(traj, 2), [6.0 / T**2], rtol=1e-14)  # at both ends
    assert_allclose(M.max_abs(traj, 3), [12.0 / T**3], rtol=1e-14)
    assert_allclose(M.jerk_squared_integral(traj), [144.0 / T**5], rtol=1e-14)
    assert_allclose(M.overshoot(traj), [[0.0]], atol=0)


def test_single_cubic_overshoot_closed_form():
    # Hermite cubic on [0, 1] through q0 = 0, q1 = 1 with end slopes v0, v1:
    # y = (v0 + v1 − 2) t³ + (3 − 2 v0 − v1) t² + v0 t; extrema from numpy's roots of y' and y''
    def inside(roots):
        return [r.real for r in roots if abs(r.imag) < 1e-14 and 0 < r.real < 1]

    for v0, v1 in [(3.0, 0.0), (3.0, -3.0), (-2.0, 1.0), (4.0, 4.0)]:
        traj = so.plan([0.0, 1.0], [0.0, 1.0], engine="cubic", v0=[v0], vn=[v1])
        c = np.array([v0 + v1 - 2.0, 3.0 - 2.0 * v0 - v1, v0, 0.0])
        y = np.polyval(c, [0.0, 1.0] + inside(np.roots(np.polyder(c))))
        want = max(y.max() - 1.0, 0.0 - y.min(), 0.0)
        assert_allclose(M.overshoot(traj)[0, 0], want, rtol=1e-12, atol=1e-15)
        v = np.polyval(np.polyder(c), [0.0, 1.0] + inside(np.roots(np.polyder(c, 2))))
        assert_allclose(M.max_abs(traj, 1)[0], np.abs(v).max(), rtol=1e-13)
    # (3, -3) and (-2, 1) do overshoot: the test is not vacuous
    assert M.overshoot(so.plan([0.0, 1.0], [0.0, 1.0], engine="cubic", v0=[-2.0], vn=[1.0]))[0, 0] > 0.01


# -- cubic splines against scipy's PPoly ---------------------------------------------------------------
def _ppoly_extrema(pp, nu, t):
    """max and min of pp^(nu) per piece and joint from the roots of pp^(nu+1) (exact)."""
    d = pp.derivative(nu) if nu else pp
    dd = pp.derivative(nu + 1)
    n, dof = t.size - 1, pp.c.shape[2]
    hi, lo = np.empty((n, dof)), np.empty((n, dof))
    for k in range(n):
        for j in range(dof):
            c = dd.c[:, k, j]
            roots = np.roots(c) if np.any(c) else np.array([])
            u = [0.0, t[k + 1] - t[k]] + [r.real for r in roots
                                          if abs(r.imag) < 1e-12 and 0 < r.real < t[k + 1] - t[k]]
            vals = np.polyval(d.c[:, k, j], u)
            hi[k, j], lo[k, j] = vals.max(), vals.min()
    return hi, lo


@pytest.mark.parametrize("engine", ["cubic", "bspline"])
def test_cubic_spline_extrema_match_ppoly(engine):
    t, q, v0, vn = _problem(12, 3)
    traj = so.plan(t, q, engine=engine, v0=v0, vn=vn)
    cs = CubicSpline(t, q, bc_type=((1, v0), (1, vn)))
    for nu in range(4):
        hi, lo = M.piece_extrema(traj, nu)
        want_hi, want_lo = _ppoly_extrema(cs, nu, t)
        scale = np.abs(want_hi).max() + np.abs(want_lo).max()
        assert_allclose(hi, want_hi, rtol=0, atol=1e-12 * scale)
        assert_allclose(lo, want_lo, rtol=0, atol=1e-12 * scale)
    # overshoot from the same exact extrema
    hi, lo = _ppoly_extrema(cs, 0, t)
    want = np.maximum(np.maximum(hi - np.maximum(q[:-1], q[1:]), np.minimum(q[:-1], q[1:]) - lo), 0.0)
    want[want <= M.ROUNDING_RTOL * (1 + np.abs(q).max())] = 0.0
    assert_allclose(M.overshoot(traj), want, rtol=0, atol=1e-12)
    assert np.count_nonzero(want) > 0  # the data do overshoot somewhere


def test_one_sided_jerk_at_knots_counts():
    # the jerk of a C² cubic spline jumps at the knots; each piece's own constant jerk must count
    t, q, v0, vn = _problem(6, 1, seed=7)
    traj = so.plan(t, q, engine="cubic", v0=v0, vn=vn)
    cs = CubicSpline(t, q, bc_type=((1, v0), (1, vn)))
    per_piece = np.abs(6.0 * cs.c[0, :, 0])
    hi, lo = M.piece_extrema(traj, 3)
    assert_allclose(np.maximum(np.abs(hi), np.abs(lo))[:, 0], per_piece, rtol=1e-12)
    assert_allclose(M.max_abs(traj, 3), [per_piece.max()], rtol=1e-12)


# -- trigonometric pieces against a brute-force optimiser ---------------------------------------------
@pytest.mark.parametrize("engine", ["trig3", "trig4"])
def test_trig_extrema_match_optimiser(engine):
    t, q, v0, vn = _problem(6, 2, seed=11)
    traj = so.plan(t, q, engine=engine, v0=v0, vn=vn)
    for nu in range(4):
        hi, _ = M.piece_extrema(traj, nu)
        for k in range(t.size - 1):
            a, b = t[k], np.nextafter(t[k + 1], t[k])
            grid = np.linspace(a, b, 2001)
            vals = traj(grid, nu)
            for j in range(2):
                i0 = int(np.argmax(vals[:, j]))
                lo_, hi_ = grid[max(i0 - 1, 0)], grid[min(i0 + 1, grid.size - 1)]
                res = minimize_scalar(lambda x, nu=nu, j=j: -traj(x, nu)[j], bounds=(lo_, hi_),
                                      method="bounded", options={"xatol": 1e-12})
                want = max(vals[i0, j], -res.fun)
                assert hi[k, j] >= want - 1e-10 * (1 + abs(want))  # found at least the optimiser's max
                assert hi[k, j] <= want + 1e-10 * (1 + abs(want))  # and nothing above it


# -- ∫ jerk² against quad ---------------------------------------------------------------------------------
def _quad_jerk2(traj, a, b, j):
    val, _ = quad(lambda x: traj(x, 3)[j] ** 2, a, b, epsabs=0.0, epsrel=1e-13, limit=200)
    return val


def _modified_cases():
    t, q, v0, vn = _problem(8, 2, seed=21)
    m = np.array([0.4, -0.3])
    cubic = so.plan(t, q, engine="cubic", v0=v0, vn=vn)
    bspl = so.plan(t, q, engine="bspline", v0=v0, vn=vn)
    return {
        "trig3-engine": so.plan(t, q, engine="trig3", v0=v0, vn=vn),
        "trig4-engine": so.plan(t, q, engine="trig4", v0=v0, vn=vn),
        "cubic+trig3": cubic.modify(4, m, method="trig3"),
        "cubic+trig4": cubic.modify(4, m, method="trig4"),
        "quintic": cubic.modify(4, m, method="quintic"),
        "bspline-optimal": bspl.modify(4, m),
        "trig4-local": so.plan(t, q, engine="trig4", v0=v0, vn=vn).modify(4, m),
    }


@pytest.mark.parametrize("name", list(_modified_cases()))
def test_jerk_integral_matches_quad(name):
    traj = _modified_cases()[name]
    per = M.jerk_squared_per_segment(traj)
    t = traj.times
    for k in range(t.size - 1):
        # quad on the open piece: the integrand at the end points does not matter
        want = [_quad_jerk2(traj, t[k], t[k + 1], j) for j in range(traj.dof)]
        assert_allclose(per[k], want, rtol=1e-11)
    assert_allclose(M.jerk_squared_integral(traj), per.sum(axis=0), rtol=1e-15)
    span = (t[3], t[6])
    assert_allclose(M.jerk_squared_integral(traj, span=span), per[3:6].sum(axis=0), rtol=1e-15)


# -- dev, spans and touched segments on uniform knots (math.md §3 table) ----------------------------------
def _uniform_bspline(n=12, dof=2, seed=5):
    rng = np.random.default_rng(seed)
    t = np.arange(n + 1, dtype=float)
    q = rng.normal(0.0, 1.0, (n + 1, dof))
    return t, q, so.plan(t, q, engine="bspline")


@pytest.mark.parametrize("method, dev_per_unit, segs, rows", [
    ("one-point", 1 / 4, 4, 1),  # eq. 11: α_±1 = 1/4, curve changes on (t_{i−2}, t_{i+2})
    ("three-point", 1 / 16, 6, 3),  # eq. 16: α_±1 = 1/32, α_±2 = −1/16, on (t_{i−3}, t_{i+3})
    ("five-point", 1 / 52, 8, 5),  # Theorem 1: α_±3 = 1/52, on (t_{i−4}, t_{i+4})
])
def test_dev_span_and_touched_match_paper_corrections(method, dev_per_unit, segs, rows):
    t, q, base = _uniform_bspline()
    i = 6
    m = np.array([0.5, -0.2])
    new = base.modify(i, m, method=method)
    q_new = q.copy()
    q_new[i] += m
    met = M.compute_metrics(new, waypoints=q_new, modified=[i], reference=base)
    assert_allclose(met.deviation, dev_per_unit * np.abs(m), rtol=1e-12)
    assert met.segments_touched == segs
    assert met.control_points_moved == rows
    r = segs // 2
    assert met.measured_span == (t[i - r], t[i + r])
    assert met.changed_span == (t[i - r], t[i + r])
    # including knot i changes nothing (it hits q_new exactly); against the old waypoints it deviates by |m|
    assert_allclose(M.knot_deviation(new, q_new), dev_per_unit * np.abs(m), rtol=1e-12)
    assert_allclose(M.knot_deviation(new, q, modified=[]), np.abs(m), rtol=1e-12)


def test_patch_keeps_knots_and_touches_two_segments():
    t, q, v0, vn = _problem(10, 2, seed=9)
    base = so.plan(t, q, engine="cubic", v0=v0, vn=vn)
    m = np.array([0.3, 0.1])
    for method in ("trig3", "trig4", "quintic"):
        new = base.modify(5, m, method=method)
        q_new = q.copy()
        q_new[5] += m
        met = M.compute_metrics(new, waypoints=q_new, modified=[5], reference=base)
        assert_allclose(met.deviation, 0.0, atol=0)
        assert met.segments_touched == 2
        assert met.measured_span == (t[4], t[6])
        assert met.control_points_moved is None
        # the span maxima are over the two patched pieces only
        hi, lo = M.piece_extrema(new, 1)
        assert_allclose(met.span_max_velocity, np.maximum(np.abs(hi[4:6]), np.abs(lo[4:6])).max(axis=0))
    recomputed = base.modify(5, m, method="recompute")
    assert M.compute_metrics(recomputed, reference=base).segments_touched == 10


def test_compute_metrics_consistent_with_the_single_functions():
    t, q, v0, vn = _problem(7, 2, seed=13)
    traj = so.plan(t, q, engine="trig3", v0=v0, vn=vn)
    met = M.compute_metrics(traj)
    assert_allclose(met.max_velocity, M.max_abs(traj, 1))
    assert_allclose(met.max_acceleration, M.max_abs(traj, 2))
    assert_allclose(met.max_jerk, M.max_abs(traj, 3))
    assert_allclose(met.overshoot, M.overshoot(traj))
    assert_allclose(met.jerk_integral, M.jerk_squared_integral(traj))
    assert met.changed_span is None and met.measured_span is None and met.segments_touched is None
    row = met.as_row("trig3", angle_unit="deg")
    deg = 180.0 / math.pi
    assert_allclose(row["max |v| [deg/s]"], met.max_velocity.max() * deg)
    assert_allclose(row["∫j² [deg²/s⁵]"], met.jerk_integral.sum() * deg**2)
    assert row["method"] == "trig3"


# -- tables ---------------------------------------------------------------------------------------------
def test_markdown_table_and_csv(tmp_path):
    rows = [{"method": "a", "max |v| [rad/s]": 1.23456789, "span": (1.0, 2.5), "n": 3},
            {"method": "b", "max |v| [rad/s]": None, "note": "x|y"}]
    md = M.metrics_table(rows)
    lines = md.strip().splitlines()
    assert len(lines) == 4
    # every line has the same number of unescaped separators
    counts = {line.replace("\\|", "").count("|") for line in lines}
    assert counts == {6}
    assert "1.235" in lines[2] and "(1, 2.5)" in lines[2] and "–" in lines[3]
    path = M.write_csv(rows, tmp_path / "m.csv")
    with path.open(encoding="utf-8") as fh:
        back = list(csv.DictReader(fh))
    assert float(back[0]["max |v| [rad/s]"]) == 1.23456789
    assert back[0]["span"] == "1.0 2.5"
    assert back[1]["max |v| [rad/s]"] == "" and back[1]["note"] == "x|y"


# -- bad input --------------------------------------------------------------------------------------------
def test_bad_input():
    t, q, _, _ = _problem(5, 2)
    traj = so.plan(t, q, engine="cubic")
    with pytest.raises(so.InputError, match="traj must be a splineopt.Trajectory"):
        M.max_abs("not a trajectory", 1)
    with pytest.raises(so.ShapeError, match="waypoints must have shape"):
        M.overshoot(traj, np.zeros((5, 2)))
    with pytest.raises(so.InputError, match="samples_per_segment"):
        M.piece_extrema(traj, 1, samples_per_segment=2)
    with pytest.raises(so.InputError, match="nu must be"):
        M.piece_extrema(traj, 4)
    with pytest.raises(so.DomainError, match="t_start < t_end"):
        M.max_abs(traj, 1, span=(3.0, 1.0))
    with pytest.raises(so.DomainError, match="modified"):
        M.knot_deviation(traj, q, modified=[9])
    other = so.plan(t + 1.0, q, engine="cubic")
    with pytest.raises(so.KnotError, match="same knot times"):
        M.changed_segments(traj, other)
    with pytest.raises(so.InputError, match="angle_unit"):
        M.compute_metrics(traj).as_row("x", angle_unit="grad")
    with pytest.raises(so.InputError, match="rows must be"):
        M.metrics_table({"a": 1})
