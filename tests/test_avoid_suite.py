"""Smoke test of ``benchmarks/avoid_suite.py``: two small scenes through all three methods.

The clearance oracle is independent of FCL and of :func:`splineopt.check`: the obstacles are spheres and the
robots' collision elements are convex hulls of their points, so the distance of the sphere centre to each
posed hull minus the radius is the exact clearance (face planes give it inside the hull and as a lower bound
far away; trimesh's closest point gives it near the surface).  It is sampled ten times denser than the
first check's samples on [t_now, t_n].
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np
import pytest
from _oracles import hulls, load_avoid_suite, sphere_clearance
from scipy.interpolate import make_interp_spline

suite = load_avoid_suite()

#: the two scenes: (index, robot, kind) with spheres only (the oracle's shape)
SMOKE = ((0, "arm7", ("static", "lot")), (1, "planar4", ("moving", "little")))
SEED = 7
#: the oracle samples this many times more densely than the first check
DENSER = 10


@pytest.fixture(scope="module")
def records():
    out = []
    for index, robot, kind in SMOKE:
        spec = suite.make_scene(index, SEED, robot=robot, kind=kind, shapes=("sphere",))
        out.append(suite.run_scene(spec))
    return out


# -- the oracle ------------------------------------------------------------------------------------------
def oracle_clearance(robot, spec, traj, ts):
    """Exact clearance [m] where it is below margin + 5 cm, else a lower bound above it, at each time."""
    element_hulls = hulls(robot)
    c0, v, radius = np.array(spec.centre), np.array(spec.velocity), spec.size[0]
    return np.array([sphere_clearance(robot, element_hulls, traj(float(t)), c0 + v * (t - spec.t_hit), radius,
                                      suite.MARGIN + 0.05) for t in ts])


def test_scenes_are_reproducible_and_distinct():
    a = suite.make_scene(3, SEED)
    b = suite.make_scene(3, SEED)
    c = suite.make_scene(4, SEED)
    assert asdict(a) == asdict(b)
    assert asdict(a) != asdict(c)
    assert suite.make_scene(3, SEED + 1).times != a.times


def test_scene_is_placed_as_declared(records):
    """Clearance at t_hit is margin - depth (oracle), the robot keeps the margin at t_now, and the
    trajectory has 10-20 knots inside the joint limits."""
    for rec in records:
        b = rec["_objects"]["built"]
        spec = b.spec
        assert 10 <= len(spec.times) <= 20
        lo, hi = suite.DEPTHS[spec.depth_class]
        assert lo <= spec.depth <= hi
        d_hit = oracle_clearance(b.robot, spec, b.traj, np.array([spec.t_hit]))[0]
        assert d_hit == pytest.approx(suite.MARGIN - spec.depth, abs=2e-6)
        assert oracle_clearance(b.robot, spec, b.traj, np.array([spec.t_now]))[0] >= suite.MARGIN
        q = b.traj(suite.dense_grid(0.0, b.traj.times[-1]))
        assert np.all(q >= b.robot.lower) and np.all(q <= b.robot.upper)
        if spec.motion == "moving":
            H0, H1 = b.scene.obstacles[0].pose(spec.t_hit), b.scene.obstacles[0].pose(spec.t_hit + 2.0)
            assert np.linalg.norm(H1[:3, 3] - H0[:3, 3]) == pytest.approx(2.0 * spec.max_speed, rel=1e-12)
            assert b.scene.obstacles[0].max_speed == spec.max_speed > 0.0


# -- results ---------------------------------------------------------------------------------------------
def test_result_structure(records):
    for rec in records:
        assert set(rec["results"]) == set(suite.METHODS)
        for m, r in rec["results"].items():
            assert isinstance(r["success"], bool), m
            assert math.isfinite(r["latency_s"]) and r["latency_s"] > 0.0, m
            for key in ("dev_outside_rad", "dev_past_rad", "peak_v_ratio", "peak_a_ratio", "peak_j_ratio",
                        "mean_disp_rad"):
                assert math.isfinite(r[key]) and r[key] >= 0.0, (m, key)
        s = rec["results"]["splineopt"]
        assert set(s["timings_s"]) == {"check", "linearise", "qp", "modify", "recheck", "total"}
        assert all(0.0 <= v <= s["timings_s"]["total"] for v in s["timings_s"].values())
        assert s["timings_s"]["total"] <= s["latency_s"]
        g = rec["results"]["global_opt"]
        assert 1 <= g["rounds"] <= suite.SQP_ROUNDS
        assert 0.0 < g["timings_s"]["ipopt"] <= g["timings_s"]["solve"] <= g["latency_s"]
        r = rec["results"]["recompute"]
        assert r["latency_s"] == pytest.approx(r["build_s"] + r["check_s"], rel=1e-12)


def test_splineopt_is_certified_and_a_denser_oracle_agrees(records):
    for rec in records:
        b, res = rec["_objects"]["built"], rec["_objects"]["splineopt"]
        spec = b.spec
        assert res.certified, res.reason
        tn = float(b.traj.times[-1])
        n = DENSER * res.report.samples
        ts = np.linspace(spec.t_now, tn, n)
        d = oracle_clearance(b.robot, spec, res.trajectory, ts)
        assert d.min() >= suite.MARGIN - 1e-9, (spec.robot, float(d.min()), float(ts[np.argmin(d)]))
        # and the original really was in conflict at t_hit
        assert oracle_clearance(b.robot, spec, b.traj, np.array([spec.t_hit]))[0] < suite.MARGIN
        # local: bit-for-bit the original outside the changed span and on [t_0, t_now]
        assert rec["results"]["splineopt"]["dev_outside_rad"] == 0.0
        assert rec["results"]["splineopt"]["dev_past_rad"] == 0.0


def test_recompute_moves_the_same_knots_by_the_same_displacements(records):
    for rec in records:
        b, res, tr = rec["_objects"]["built"], rec["_objects"]["splineopt"], rec["_objects"]["recompute"]
        q = np.array(b.spec.waypoints)
        q[list(res.modified_knots)] += res.displacements
        np.testing.assert_allclose(tr(b.traj.times), q, atol=1e-12)
        np.testing.assert_allclose(tr(b.traj.times[[0, -1]], 1), 0.0, atol=1e-12)
        # splineopt's values at its modified knots are the same targets
        np.testing.assert_allclose(res.trajectory(b.traj.times[list(res.modified_knots)]),
                                   q[list(res.modified_knots)], atol=1e-12)


def test_global_optimiser_keeps_the_past_and_the_end(records):
    for rec in records:
        b, tr = rec["_objects"]["built"], rec["_objects"]["global_opt"]
        spec, tn = b.spec, float(b.traj.times[-1])
        past = np.linspace(0.0, spec.t_now, 50)
        np.testing.assert_allclose(tr(past), b.traj(past), atol=1e-12)
        for nu in (0, 1):
            np.testing.assert_allclose(tr(tn, nu), b.traj(tn, nu), atol=1e-10)
        if rec["results"]["global_opt"]["success"]:
            ts = np.linspace(spec.t_now, tn, 400)
            assert oracle_clearance(b.robot, spec, tr, ts).min() >= suite.MARGIN - 1e-9


def test_spline_wrapper_speed_bound_is_a_bound():
    rng = np.random.default_rng(11)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.5, 1.5, 12)])
    spl = make_interp_spline(t, rng.standard_normal((t.size, 3)), k=3, bc_type="clamped")
    w = suite.SplineTrajectory(spl, t)
    assert w.dof == 3 and w.duration == pytest.approx(t[-1])
    np.testing.assert_array_equal(w.knots_affecting(1.0, 2.0), np.arange(t.size))
    for _ in range(200):
        a, b = np.sort(rng.uniform(t[0], t[-1], 2))
        ts = np.linspace(a, b, 200)
        assert np.all(np.abs(spl(ts, 1)).max(axis=0) <= w.speed_bound(a, b) + 1e-12)
        x = rng.uniform(t[0], t[-1])
        # the wrapper evaluates the derivative spline, scipy differentiates on the fly: rounding only
        np.testing.assert_allclose(w(x, 2), spl(x, 2), rtol=1e-12, atol=1e-12)


def test_summary_and_table(records):
    summary = suite.summarise(records)
    for robot in ("arm7", "planar4"):
        for m in suite.METHODS:
            row = summary[robot][m]
            assert row["scenes"] == 1
            assert row["success_rate"] in (0.0, 1.0)
            assert row["latency_median_ms"] == pytest.approx(1e3 * records[0 if robot == "arm7" else 1]
                                                             ["results"][m]["latency_s"])
    assert summary["targets_arm7"]["speedup_ge_50x"]["value"] > 0.0
    env = suite.environment()
    env["loadavg_after"] = env["loadavg_before"]
    md = suite.markdown(summary, env, 2, SEED)
    assert "| arm7 | splineopt | 1 |" in md and "| planar4 | global_opt | 1 |" in md
    assert "avoid() median <= 2 ms" in md


def test_cli_rejects_no_scenes():
    with pytest.raises(SystemExit):
        suite.main(["--scenes", "0"])
