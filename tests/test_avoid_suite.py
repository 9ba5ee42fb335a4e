"""Smoke test of ``benchmarks/avoid_suite.py``: two small scenes through every method (Drake's peer only when
pydrake is installed), the targets' PASS / MISS logic on synthetic figures, and Drake's model against
splineopt's distances (skipped without pydrake).

The clearance oracle is independent of FCL and of :func:`splineopt.check`: the obstacles are spheres and the
robots' collision elements are convex hulls of their points, so the distance of the sphere centre to each
posed hull minus the radius is the exact clearance (face planes give it inside the hull and as a lower bound
far away; trimesh's closest point gives it near the surface).  It is sampled ten times denser than the
first check's samples on [t_now, t_n].
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import asdict

import numpy as np
import pytest
from _oracles import hulls, load_avoid_suite, sphere_clearance
from scipy.interpolate import make_interp_spline

import splineopt as so

suite = load_avoid_suite()
bench = suite._bench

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
        assert set(rec["results"]) == set(suite.default_methods())
        for m, r in rec["results"].items():
            assert isinstance(r["success"], bool), m
            assert math.isfinite(r["latency_s"]) and r["latency_s"] > 0.0, m
            # each method started after _bench.settle(): at least one quiet window, at most its cap
            assert bench.SETTLE_WINDOW_S <= r["settle_s"] <= bench.SETTLE_MAX_S + 0.1, m
            if m == "drake" and rec["_objects"]["drake"] is None:
                continue  # no trajectory came back (its reason says why): no quality figures
            for key in ("dev_outside_rad", "dev_past_rad", "peak_v_ratio", "peak_a_ratio", "peak_j_ratio",
                        "mean_disp_rad"):
                assert math.isfinite(r[key]) and r[key] >= 0.0, (m, key)
        s = rec["results"]["splineopt"]
        assert set(s["timings_s"]) == {"check", "linearise", "qp", "modify", "recheck", "total"}
        assert set(s["event_timings_s"]) == set(suite.PHASES)
        assert s["event_first_check_s"] == s["event_timings_s"]["check"]
        knots = len(rec["scene"]["times"])
        assert s["prepare_ms_per_100_knots_linear"] == pytest.approx(1e5 * s["prepare_s"] / knots)
        assert s["prepare_ms_per_100_knots"] == pytest.approx(1e5 * s["prepare_s"] / max(knots, 100))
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


@pytest.mark.parametrize("method", ["global_opt", "drake"])
def test_global_optimisers_keep_the_past_and_the_end(records, method):
    if method not in suite.default_methods():
        pytest.skip("pydrake is not installed")
    for rec in records:
        b, tr = rec["_objects"]["built"], rec["_objects"][method]
        assert tr is not None, rec["results"][method]["reason"]
        spec, tn = b.spec, float(b.traj.times[-1])
        past = np.linspace(0.0, spec.t_now, 50)
        np.testing.assert_allclose(tr(past), b.traj(past), atol=1e-12)
        for nu in (0, 1):
            np.testing.assert_allclose(tr(tn, nu), b.traj(tn, nu), atol=1e-10)
        if rec["results"][method]["success"]:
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
        for m in suite.default_methods():
            row = summary[robot][m]
            assert row["scenes"] == 1
            assert row["success_rate"] in (0.0, 1.0)
            assert row["latency_median_ms"] == pytest.approx(1e3 * records[0 if robot == "arm7" else 1]
                                                             ["results"][m]["latency_s"])
    rows = {t["target"]: t for t in summary["arm7"]["targets"]}
    assert rows["global re-optimisation median / event median"]["value"] == pytest.approx(
        records[0]["results"]["global_opt"]["latency_s"] / records[0]["results"]["splineopt"]["event_latency_s"])
    assert len(summary["planar4"]["targets"]) == 4
    env = suite.environment()
    env["loadavg_after"] = env["loadavg_before"]
    md = suite.markdown(summary, env, 2, SEED, records)
    assert "| arm7 | splineopt | 1 |" in md and "| planar4 | global_opt | 1 |" in md
    assert "splineopt waited on " in md and " of 2 scenes" in md
    assert "event latency median <= 2 ms" in md and "| event: median (mean share) |" in md
    for line in suite.target_lines(summary):
        assert line in md and line.split()[0] in ("PASS", "MISS")


def test_per_scene_ratio_is_the_median_of_the_scenes_ratios(records):
    """The scene-by-scene form of a peer's ratio: the median over the scenes of peer / event and the count of
    scenes at the ratio the target asks, on records whose latencies are set by hand (a peer whose median falls
    in a gap of its times: the ratio of the medians and the per-scene one differ)."""
    base = records[0]
    rs = []
    for j, (peer, event) in enumerate([(0.030, 0.002), (0.031, 0.001), (0.070, 0.002), (0.090, 0.004),
                                       (0.100, 0.002)]):
        r = {"scene": dict(base["scene"], index=j), "results": {m: dict(v) for m, v in base["results"].items()}}
        r["results"]["splineopt"]["event_latency_s"] = event
        r["results"]["global_opt"]["latency_s"] = peer
        rs.append(r)
    per = suite.summarise(rs)["arm7"]
    ps = per["event_speedup_per_scene"]["global_opt"]
    ratios = [15.0, 31.0, 35.0, 22.5, 50.0]
    assert ps["median"] == pytest.approx(float(np.median(ratios)))
    assert (ps["scenes"], ps["at_least"], ps["reaching"]) == (5, 50.0, 1)
    assert per["event_speedup"]["global_opt"] == pytest.approx(70.0 / 2.0)  # the ratio of the medians: 35x
    row = {t["target"]: t for t in per["targets"]}["global re-optimisation median / event median"]
    assert "median of peer / event 31x, 1 of 5 scenes at least 50x" in row["note"]


def test_cli_rejects_no_scenes():
    with pytest.raises(SystemExit):
        suite.main(["--scenes", "0"])


# -- the targets' verdicts on synthetic figures ---------------------------------------------------------------
def _figures(event_ms, event_p95_ms, cold_ms, success, event_success=None, global_ms=None, global_success=None,
             drake_ms=None, sweep_ms=0.3, per100_ms=10.0):
    s = {"event_median_ms": event_ms, "event_p95_ms": event_p95_ms, "latency_median_ms": cold_ms,
         "latency_p95_ms": 2 * cold_ms, "success_rate": success,
         "event_success_rate": success if event_success is None else event_success,
         "event_first_check_median_ms": sweep_ms, "prepare_per_100_knots_median_ms": per100_ms,
         "prepare_per_100_knots_max_ms": per100_ms, "prepare_per_100_knots_linear_median_ms": per100_ms,
         "prepare_median_ms": 0.15 * per100_ms, "knots_median": 15.0, "scenes": 24}
    per = {"splineopt": s, "event_speedup": {}}
    if global_ms is not None:
        per["global_opt"] = {"success_rate": global_success, "latency_median_ms": global_ms}
        per["event_speedup"]["global_opt"] = global_ms / event_ms
    if drake_ms is not None:
        per["drake"] = {"latency_median_ms": drake_ms}
        per["event_speedup"]["drake"] = drake_ms / event_ms
    return per


def test_targets_pass_and_miss():
    summary = {"arm7": _figures(1.5, 9.0, 8.0, 0.98, global_ms=100.0, global_success=0.92, drake_ms=30.0),
               "planar4": _figures(2.5, 9.0, 8.0, 0.97, event_success=0.95)}
    got = suite.targets(summary)
    arm = {t["target"]: t["pass"] for t in got["arm7"]}
    assert arm["event latency median"] and arm["event latency p95"] and arm["cold latency median"]
    assert arm["success (lower of cold and event)"]
    assert arm["success (lower of cold and event) vs the global optimiser's"]
    assert arm["global re-optimisation median / event median"]  # 66.7x >= 50x
    assert not arm["Drake KinematicTrajectoryOptimization median / event median"]  # 20x < 25x
    assert arm["certified sweep against the new obstacle (event check) median"]
    assert arm["prepare() median per 100 knots (scaled linearly from the knots it has)"]
    slow_rows = suite.targets({"arm7": _figures(1.0, 2.0, 3.0, 1.0, per100_ms=30.0)})["arm7"]
    slow = {t["target"]: t["pass"] for t in slow_rows}
    assert not slow["prepare() median per 100 knots (scaled linearly from the knots it has)"]
    assert not arm["(earlier target) cold latency median"]  # 8 ms > 2 ms
    planar = {t["target"]: t["pass"] for t in got["planar4"]}
    assert not planar["event latency median"]  # 2.5 ms
    assert not planar["keeps its success rate of 96 % (lower of cold and event)"]  # the event's 95 % < 95.5 %
    # the earlier 96 % is 23 of 24 scenes rounded: 23 of 24 keeps it, 22 of 24 does not
    for n_ok, verdict in ((23, True), (22, False)):
        rows = suite.targets({"planar4": _figures(1.0, 2.0, 3.0, n_ok / 24)})["planar4"]
        assert rows[-1]["pass"] is verdict and f"{n_ok} of 24 scenes" in rows[-1]["note"]
    lines = suite.target_lines(got)
    assert len(lines) == len(got["arm7"]) + len(got["planar4"])
    assert "MISS arm7: Drake KinematicTrajectoryOptimization median / event median >= 25 x: 20 x" in lines


def test_targets_not_measured_are_misses():
    """Without the global optimiser or Drake their targets are MISS, marked as not measured."""
    summary = {"arm7": _figures(1.0, 2.0, 3.0, 1.0)}
    got = {t["target"]: t for t in suite.targets(summary)["arm7"]}
    for name in ("success (lower of cold and event) vs the global optimiser's",
                 "global re-optimisation median / event median",
                 "Drake KinematicTrajectoryOptimization median / event median"):
        assert got[name]["pass"] is None
    lines = suite.target_lines({"arm7": list(got.values())})
    assert ("MISS arm7: Drake KinematicTrajectoryOptimization median / event median >= 25 x: not measured "
            "(drake not installed or not run)") in lines
    assert sum(line.startswith("PASS") for line in lines) == 7


def test_greville_control_points_reproduce_a_linear_motion():
    """The moving obstacle's coordinates in Drake's program: a cubic B-spline through the Greville values of
    c0 + v (t - t_hit) is that line at every time."""
    from scipy.interpolate import BSpline

    rng = np.random.default_rng(5)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.5, 1.5, 11)])
    knots = np.r_[[t[0]] * 3, t, [t[-1]] * 3]
    c0, v, t_hit = rng.standard_normal(3), rng.standard_normal(3), 4.0
    g = suite.drake_peer.greville(knots)
    spl = BSpline(knots, c0[None, :] + v[None, :] * (g[:, None] - t_hit), 3)
    ts = np.linspace(t[0], t[-1], 101)
    np.testing.assert_allclose(spl(ts), c0 + v * (ts[:, None] - t_hit), atol=1e-12)


@pytest.mark.skipif(not suite.drake_peer.available(), reason="pydrake is not installed")
@pytest.mark.parametrize("robot, kind", [("arm7", ("static", "lot")), ("arm7", ("moving", "little")),
                                         ("planar4", ("moving", "lot"))])
def test_drake_model_measures_splineopt_distances(robot, kind):
    """Drake's plant of the robot (URDF with OBJ meshes, base welded) and the obstacle (moving ones on three
    prismatic joints) gives splineopt's clearance at sampled times, boxes and spheres, where it matters: within
    10 cm of the margin (the constraint's influence distance is 5 cm), to 50 um: Drake's distances between the
    arm's mesh hulls and a sphere were seen up to 6 um above splineopt's (which agree with the exact oracle of
    this file to 1e-9 m).  Far away Drake's box-box distance can be off by centimetres (seen: 0.815 m where the
    exact distance is 0.795 m), so there only both must be far."""
    near = suite.MARGIN + 0.1
    seen_near = 0
    for index, shapes in ((0, ("box",)), (1, ("sphere",))):
        spec = suite.make_scene(index, SEED, robot=robot, kind=kind, shapes=shapes)
        b = suite.build(spec)
        ob = {k: getattr(spec, k) for k in ("shape", "size", "rotation", "centre", "velocity", "t_hit", "motion")}
        model = suite.drake_peer.Model(so.models.path(f"{robot}.urdf"), list(b.robot.joint_names), ob)
        assert model.moving == (kind[0] == "moving")
        for t in np.r_[spec.t_now, np.linspace(spec.t_hit - 0.5, spec.t_hit + 0.5, 9)]:
            q = b.traj(t)
            c = np.array(spec.centre) + np.array(spec.velocity) * (t - spec.t_hit)
            d = model.clearance(q, c if model.moving else None)
            ref = so.clearance(b.robot, b.scene, q, t=float(t))
            if ref < near:
                seen_near += 1
                assert d == pytest.approx(ref, abs=5e-5), (robot, spec.shape, t)
            else:
                assert d > suite.MARGIN + suite.drake_peer.INFLUENCE_OFFSET, (robot, spec.shape, t, d, ref)
    assert seen_near >= 4


@pytest.mark.skipif(not suite.drake_peer.available(), reason="pydrake is not installed")
def test_drake_cap_kills_the_solver_process_and_the_next_scene_runs(monkeypatch):
    """A solve without an answer at the cap is a failure with no trajectory; the next scene gets a new solver
    process (and a robot converted before is not converted again there)."""
    spec = suite.make_scene(0, SEED, robot="arm7", kind=("static", "lot"), shapes=("sphere",))
    b = suite.build(spec)
    monkeypatch.setattr(suite.drake_peer, "TIME_CAP", 0.0)
    monkeypatch.setattr(suite.drake_peer, "CAP_GRACE", 0.0)  # no answer can be there after 0 s
    rec, tr = suite.run_drake(b)
    assert tr is None and not rec["success"] and rec["killed"] and "cap" in rec["reason"]
    monkeypatch.setattr(suite.drake_peer, "TIME_CAP", 60.0)
    monkeypatch.setattr(suite.drake_peer, "CAP_GRACE", 10.0)
    for robot in ("arm7", "planar4"):
        spec = suite.make_scene(1, SEED, robot=robot, kind=("static", "lot"), shapes=("sphere",))
        rec, tr = suite.run_drake(suite.build(spec))
        assert tr is not None and not rec["killed"] and rec["isolated"], rec["reason"]


def _spin(seconds: float) -> threading.Thread:
    """A thread that keeps one CPU busy for ``seconds`` [s] (an idle solver thread busy-waiting)."""
    def run() -> None:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            pass
    th = threading.Thread(target=run, daemon=True)
    th.start()
    return th


def test_settle_waits_for_a_busy_thread_of_the_process():
    th = _spin(0.15)
    waited = bench.settle()
    assert not th.is_alive()  # it returned only once the other thread had stopped
    assert waited < bench.SETTLE_MAX_S
    th.join()


def test_settle_returns_at_its_cap_beside_a_thread_that_stays_busy():
    th = _spin(1.0)
    waited = bench.settle(max_wait=0.1)
    assert 0.1 <= waited < 1.0 and th.is_alive()
    th.join()


def test_settle_on_a_quiet_process_watches_one_window(monkeypatch):
    th = _spin(0.05)
    th.join()  # nothing else of this process runs now
    sleeps = []
    real = time.sleep
    monkeypatch.setattr(bench.time, "sleep", lambda s: (sleeps.append(s), real(s)))
    bench.settle()
    assert sleeps == [bench.SETTLE_WINDOW_S]
