"""Tests of splineopt.check: certification soundness, tunnelling, moving obstacles, conflicts, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from _traj_double import CubicTraj

import splineopt.models as models
from splineopt.errors import DomainError, InputError, ShapeError
from splineopt.geometry.certify import check
from splineopt.geometry.obstacles import Obstacle, Scene
from splineopt.geometry.proximity import engine_for

RNG_SEED = 483


def at(xyz):
    H = np.eye(4)
    H[:3, 3] = xyz
    return H


@pytest.fixture(scope="module")
def planar():
    return models.robot("planar4")


def planar_scene(rng, n=3):
    obs = []
    for i in range(n):
        r = rng.uniform(0.4, 1.3)
        phi = rng.uniform(-np.pi, np.pi)
        xyz = [r * np.cos(phi), r * np.sin(phi), 0.0]
        if i % 2:
            obs.append(Obstacle.sphere(rng.uniform(0.03, 0.12), pose=at(xyz), name=f"s{i}"))
        else:
            obs.append(Obstacle.box(rng.uniform(0.03, 0.2, 3), pose=at(xyz), name=f"b{i}"))
    return Scene(obs)


def random_traj(rng, robot, n_knots=6, duration=2.0):
    times = np.sort(np.concatenate([[0.0, duration], rng.uniform(0.1, duration - 0.1, n_knots - 2)]))
    base = rng.uniform(robot.lower * 0.5, robot.upper * 0.5)
    return CubicTraj(times, base + rng.uniform(-0.6, 0.6, (n_knots, robot.dof)))


def dense_clearance(traj, robot, scene, ts):
    """Brute force: every (element, piece) pair through FCL at every time (limits not enforced)."""
    eng = engine_for(robot, scene)
    out = []
    for t in ts:
        eng.set_state(np.asarray(traj(t), float), t)
        out.append(min(eng.exact(e, p)[0] for e in range(eng.n_elements) for p in range(eng.n_pieces)))
    return np.array(out)


def test_double_speed_bound_is_a_bound():
    rng = np.random.default_rng(RNG_SEED)
    tr = random_traj(rng, models.robot("planar4"))
    for _ in range(20):
        a, b = np.sort(rng.uniform(0, 2, 2))
        ts = np.linspace(a, b, 400)
        assert np.all(np.abs(tr(ts, 1)).max(axis=0) <= tr.speed_bound(a, b) + 1e-12)


def test_certification_is_sound_on_random_trajectories(planar):
    rng = np.random.default_rng(RNG_SEED)
    n_cert = n_conf = 0
    for _ in range(12):
        tr = random_traj(rng, planar)
        scene = planar_scene(rng)
        margin = float(rng.uniform(0.0, 0.05))
        rep = check(tr, planar, scene, margin=margin, time_tol=1e-3)
        ts = np.linspace(0, 2, 10 * rep.samples)
        d = dense_clearance(tr, planar, scene, ts)
        if rep.certified:
            n_cert += 1
            assert d.min() >= margin - 1e-9
            assert rep.min_clearance >= margin and not rep.conflicts and not rep.uncovered
        else:
            n_conf += bool(rep.conflicts)
            # every dense violation lies inside a reported conflict or an uncovered stretch
            bad = ts[d < margin - 1e-9]
            spans = [(c.t_start, c.t_end) for c in rep.conflicts] + list(rep.uncovered)
            for t in bad:
                assert any(lo - 1e-9 <= t <= hi + 1e-9 for lo, hi in spans), t
            for c in rep.conflicts:
                assert c.min_distance < margin or not c.depth_known
                np.testing.assert_array_equal(c.knots, tr.knots_affecting(c.t_start, c.t_end))
    assert n_cert >= 2 and n_conf >= 2  # both outcomes exercised


@pytest.mark.parametrize("hierarchy", [False, True])
def test_certified_span_with_moving_robot_and_far_obstacle(planar, hierarchy):
    tr = CubicTraj([0, 2, 4], [[0, 0, 0, 0], [1, 0.5, -0.5, 0.2], [0, 0, 0, 0]])  # longer than COARSE_MIN_SPAN
    rep = check(tr, planar, Scene([Obstacle.sphere(0.2, pose=at([3.0, 0, 0]))]), margin=0.5, hierarchy=hierarchy)
    assert rep.certified and rep.reason is None
    assert rep.min_clearance >= 0.5 and rep.queries >= 1
    if hierarchy:  # intervals proved by swept spheres, one exact sample for min_clearance
        assert rep.samples == 1 and rep.evaluations >= 2
    else:
        assert rep.samples >= 2


def test_tunnelling_thin_obstacle_is_caught(planar):
    # the arm sweeps joint 1 by 2 rad in 1 s; a 2 mm plate stands in its way at 1.1 rad
    tr = CubicTraj([0, 1], [[0, 0, 0, 0], [2.0, 0, 0, 0]], bc_type="clamped")
    c, s = np.cos(1.1), np.sin(1.1)
    plate = Obstacle.box([0.3, 0.002, 0.3], pose=np.array(
        [[c, -s, 0, 1.2 * c], [s, c, 0, 1.2 * s], [0, 0, 1, 0], [0, 0, 0, 1.0]]))
    scene = Scene([plate])
    coarse = np.linspace(0, 1, 11)
    assert dense_clearance(tr, planar, scene, coarse).min() > 0  # naive sampling misses it
    rep = check(tr, planar, scene, margin=0.0)
    assert not rep.certified and rep.conflicts
    t_hit = [c for c in rep.conflicts if c.obstacle == "box"]
    # the joint-1 angle q1(t) = 2 (3 t^2 - 2 t^3) reaches 1.1 rad at the root t_x below
    roots = np.roots([-4.0, 6.0, 0.0, -1.1])
    t_x = float(next(r.real for r in roots if abs(r.imag) < 1e-12 and 0 < r.real < 1))
    assert any(c.t_start <= t_x <= c.t_end for c in t_hit)


def test_moving_obstacle_conflict_at_right_time(planar):
    # the arm is still along x (tip at 1.5 m); a sphere (r = 0.1) comes down y at x = 1.0 with 1 m/s
    tr = CubicTraj([0, 1, 2], np.zeros((3, 4)))
    v = 1.0

    def pose(t):
        return at([1.0, 1.0 - v * t, 0.0])

    scene = Scene([Obstacle.sphere(0.1, pose=pose, max_speed=v)])
    rep = check(tr, planar, scene, margin=0.05, time_tol=1e-4)
    # the links are 0.06 m thick boxes (half width 0.03): distance = |1 - t| - 0.03 - 0.1 < 0.05
    t_in, t_out = 1.0 - 0.18, 1.0 + 0.18
    assert rep.conflicts
    lo = min(c.t_start for c in rep.conflicts)
    hi = max(c.t_end for c in rep.conflicts)
    assert t_in - 1e-4 - 1e-9 <= lo <= t_in + 1e-9
    assert t_out - 1e-9 <= hi <= t_out + 1e-4 + 1e-9


def test_already_in_collision_at_first_sample(planar):
    tr = CubicTraj([0, 1], np.zeros((2, 4)))
    rep = check(tr, planar, Scene([Obstacle.sphere(0.1, pose=at([0.5, 0.0, 0.0]))]))
    assert not rep.certified
    by_link = {c.link: c for c in rep.conflicts}
    for c in by_link.values():
        assert c.t_start == 0.0 and c.t_end == 1.0 and c.depth_known
    # the sphere centre lies on link2's axis (half width 0.03): depth 0.13; 0.05 m beyond link1's end
    assert by_link["link2"].min_distance == pytest.approx(-0.13, abs=1e-5)
    assert by_link["link1"].min_distance == pytest.approx(-0.05, abs=1e-5)


def test_depth_unknown_pair_is_a_conflict_whatever_the_margin(planar):
    tr = CubicTraj([0, 1], np.zeros((2, 4)))
    torus = models.obstacle("torus", pose=at([0.8, 0.3, 0.0]), decompose="none")
    rep = check(tr, planar, Scene([torus]), margin=0.0)
    assert rep.conflicts and not rep.conflicts[0].depth_known and rep.conflicts[0].min_distance == 0.0


def test_backend_failure_is_reported_not_raised(planar, monkeypatch):
    import coal
    import fcl

    from splineopt.geometry import gjk_pairs
    from splineopt.geometry.compiled_sample import CompiledSample

    # every distance backend fails: the compiled GJK declines (as it does on non-finite data), coal (asked
    # next for convex pairs) and FCL (the fallback) answer NaN
    monkeypatch.setattr(CompiledSample, "FAST_PAIRS", False)
    monkeypatch.setattr(gjk_pairs, "distance", lambda *a: None)
    monkeypatch.setattr(gjk_pairs, "exact", lambda *a: None)
    monkeypatch.setattr(fcl, "distance", lambda *a: float("nan"))
    monkeypatch.setattr(coal, "distance", lambda *a: float("nan"))
    tr = CubicTraj([0, 1], np.zeros((2, 4)))
    rep = check(tr, planar, Scene([Obstacle.sphere(0.1, pose=at([0.3, 0.3, 0]))]))
    assert not rep.certified and "collision backend failure" in rep.reason


def test_bad_input(planar):
    tr = CubicTraj([0, 1], np.zeros((2, 4)))
    scene = Scene([Obstacle.sphere(0.1, pose=at([3, 0, 0]))])
    with pytest.raises(DomainError, match="margin"):
        check(tr, planar, scene, margin=-1)
    with pytest.raises(DomainError, match="t_span"):
        check(tr, planar, scene, t_span=(0.5, 2.0))
    with pytest.raises(ShapeError, match="dof"):
        check(CubicTraj([0, 1], np.zeros((2, 3))), planar, scene)
    with pytest.raises(InputError, match="protocol"):
        check(lambda t: np.zeros(4), planar, scene)


def test_with_real_trajectories(planar):
    splineopt = pytest.importorskip("splineopt")
    if not hasattr(splineopt, "plan"):
        pytest.skip("splineopt.plan is not available yet")
    rng = np.random.default_rng(RNG_SEED)
    for engine in ("bspline", "cubic"):
        for _ in range(3):
            times = np.linspace(0, 2, 6)
            tr = splineopt.plan(times, rng.uniform(planar.lower * 0.7, planar.upper * 0.7, (6, 4)), engine=engine)
            scene = planar_scene(rng)
            rep = check(tr, planar, scene, margin=0.02)
            ts = np.linspace(0, 2, 10 * rep.samples)
            d = dense_clearance(tr, planar, scene, ts)
            if rep.certified:
                assert d.min() >= 0.02 - 1e-9
            else:
                spans = [(c.t_start, c.t_end) for c in rep.conflicts] + list(rep.uncovered)
                for t in ts[d < 0.02 - 1e-9]:
                    assert any(lo - 1e-9 <= t <= hi + 1e-9 for lo, hi in spans)


def test_configurations_outside_limits_are_flagged(planar):
    # joint 2 goes to 3 rad, beyond its 2.6 rad limit, around t = 1
    tr = CubicTraj([0, 1, 2], [[0, 0, 0, 0], [0, 3.0, 0, 0], [0, 0, 0, 0]])
    rep = check(tr, planar, Scene([Obstacle.sphere(0.05, pose=at([0.0, -3.0, 0]))]))
    assert rep.outside_limits
    for t in rep.outside_limits:
        assert tr(t)[1] > planar.upper[1]


def test_rotating_obstacle_certification_is_sound(planar):
    # a 0.6 m bar spinning at 2 rad/s about a vertical axis at (1.0, 0.45); the arm sways slowly below it
    omega = 2.0

    def pose(t):
        c, s = np.cos(omega * t), np.sin(omega * t)
        return np.array([[c, -s, 0, 1.0], [s, c, 0, 0.45], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    bar = Obstacle.box([0.6, 0.02, 0.02], pose=pose, max_speed=0.0, max_angular_speed=omega)
    scene = Scene([bar])
    tr = CubicTraj([0, 1, 2], [[0, 0, 0, 0], [0.2, -0.1, 0.1, 0], [0, 0, 0, 0]])
    rep = check(tr, planar, scene, margin=0.02, time_tol=1e-3)
    ts = np.linspace(0, 2, 10 * rep.samples)
    d = dense_clearance(tr, planar, scene, ts)
    assert (d < 0.02).any() and (d > 0.02).any()  # the bar sweeps in and out of the margin
    spans = [(c.t_start, c.t_end) for c in rep.conflicts] + list(rep.uncovered)
    for t in ts[d < 0.02 - 1e-9]:
        assert any(lo - 1e-9 <= t <= hi + 1e-9 for lo, hi in spans)
    # and outside the reported spans the dense clearance respects the margin
    inside = np.array([any(lo - 1e-9 <= t <= hi + 1e-9 for lo, hi in spans) for t in ts])
    assert np.all(d[~inside] >= 0.02 - 1e-9)


def test_degenerate_span_is_one_exact_sample(planar):
    tr = CubicTraj(np.array([0.0, 1.0, 2.0]), np.array([[0.0, 0.3, 0.2, 0.1], [0.5, 0.3, 0.2, 0.1],
                                                      [1.0, 0.3, 0.2, 0.1]]))
    q_end = np.asarray(tr(2.0), float)
    tool = planar.fk(q_end)["tool"][:3, 3]
    on = Scene([Obstacle.sphere(0.05, pose=at(tool), name="ball")])
    off = Scene([Obstacle.sphere(0.05, pose=at(tool + [0.0, 0.0, 1.0]), name="ball")])
    rep = check(tr, planar, off, margin=0.02, t_span=(2.0, 2.0))
    assert rep.certified and rep.samples == 1 and rep.t_span == (2.0, 2.0)
    rep = check(tr, planar, on, margin=0.02, t_span=(2.0, 2.0))
    assert not rep.certified and rep.conflicts and rep.conflicts[0].t_start == 2.0


def test_time_tol_below_the_float_resolution_is_refused(planar):
    big = 1e14
    tr = CubicTraj(np.array([big, big + 100.0]), np.zeros((2, 4)))
    with pytest.raises(DomainError, match="time_tol"):
        check(tr, planar, Scene([Obstacle.sphere(0.1, pose=at([5, 0, 0]))]), time_tol=1e-3)
    rep = check(tr, planar, Scene([Obstacle.sphere(0.1, pose=at([5, 0, 0]))]), time_tol=1.0)
    assert rep.certified


def _grazing(planar, margin, duration=100.0):
    """joint 1 sweeps around z while a ball on the z axis stays 10 um above the margin from link 1."""
    t = np.linspace(0.0, duration, 11)
    q = np.column_stack([np.linspace(-3.0, 3.0, 11), np.zeros((11, 3))])
    r = 0.1
    ball = Obstacle.sphere(r, pose=at([0.0, 0.0, 0.03 + margin + 1e-5 + r]), name="ball")
    return CubicTraj(t, q), Scene([ball])


def _grazing_in_plane(planar, margin, duration=100.0):
    """joint 1 sweeps the straight arm past a ball in its plane on the x axis; at t = duration / 2 the tip
    passes it 10 um above the margin."""
    from scipy.optimize import minimize_scalar

    from splineopt import clearance

    t = np.linspace(0.0, duration, 11)
    q = np.column_stack([np.linspace(-3.0, 3.0, 11), np.zeros((11, 3))])
    r = 0.1

    def closest(x):  # the smallest clearance over the pass of the straight arm, ball at (x, 0, 0)
        sc = Scene([Obstacle.sphere(r, pose=at([x, 0.0, 0.0]), name="ball")])
        f = lambda a: clearance(planar, sc, np.array([a, 0.0, 0.0, 0.0]))  # noqa: E731
        return minimize_scalar(f, bounds=(-0.5, 0.5), method="bounded", options={"xatol": 1e-10}).fun

    x = 10.0
    for _ in range(4):  # the clearance changes with x at a rate near 1 at the pass
        x += margin + 1e-5 - closest(x)
    ball = Obstacle.sphere(r, pose=at([x, 0.0, 0.0]), name="ball")
    return CubicTraj(t, q), Scene([ball])


def test_time_budget_is_kept_inside_the_sweep(planar):
    import time

    from _oracles import corotating_ball

    tr, _ = _grazing(planar, 0.02)
    crawl = Scene([corotating_ball(planar, lambda s: tr(s)[0], float(tr.speed_bound(0.0, 100.0)[0]), 0.02)])
    t0 = time.perf_counter()
    rep = check(tr, planar, crawl, margin=0.02, time_budget=0.01)
    elapsed = time.perf_counter() - t0
    assert not rep.certified and not rep.complete and rep.budget_exceeded
    assert "time_budget" in rep.reason
    assert elapsed < 1.0  # the unbudgeted sweep of this scene crawls at time_tol for 100 s
    tr, sc = _grazing(planar, 0.02)
    # joint 1 turns the arm about the ball's axis: the gap along that axis never shrinks, and the sweep
    # proves it (the plane's normal is parallel to the joint axis)
    rep = check(tr, planar, sc, margin=0.02, t_span=(0.0, 1.0))
    assert not rep.budget_exceeded and rep.complete and rep.certified
    # a ball in the plane that the arm's tip passes 10 um above the margin: grazing, not provable
    tr, sc = _grazing_in_plane(planar, 0.02)
    rep = check(tr, planar, sc, margin=0.02, t_span=(49.0, 51.0))
    assert not rep.budget_exceeded and rep.complete and rep.uncovered and not rep.certified
    assert rep.min_clearance >= 0.02
    with pytest.raises(DomainError):
        check(tr, planar, sc, margin=0.02, time_budget=0.0)


def test_shared_obstacle_moved_through_another_scene_is_seen(planar):
    tr = CubicTraj(np.array([0.0, 1.0, 2.0]), np.array([[-0.5, 0.3, 0.2, 0.1], [0.0, 0.3, 0.2, 0.1],
                                                      [0.5, 0.3, 0.2, 0.1]]))
    tool = planar.fk(np.asarray(tr(1.0), float))["tool"][:3, 3]
    ball = Obstacle.sphere(0.05, pose=at([3.0, 3.0, 3.0]), name="ball")
    world, mine = Scene([ball]), Scene([ball])
    assert check(tr, planar, mine, margin=0.02).certified
    world.set_pose("ball", at(tool))
    rep = check(tr, planar, mine, margin=0.02)
    assert not rep.certified and rep.conflicts
    fresh = Scene([Obstacle.sphere(0.05, pose=at(tool), name="ball")])
    assert rep.min_clearance == pytest.approx(check(tr, planar, fresh, margin=0.02).min_clearance)


def test_coarse_pass_stays_inside_a_span_whose_end_does_not_round_back(planar):
    """Edges a + (b - a) k / n can round past b; the pass must never evaluate outside [a, b] (this span and
    trajectory end came from a self-check case that did)."""
    tn = 6.4686442389576015
    tr = CubicTraj(np.linspace(0.0, tn, 8), 0.2 * np.sin(np.arange(32.0)).reshape(8, 4))
    for a in (0.0, 0.37, 1.1234567):
        rep = check(tr, planar, Scene([Obstacle.sphere(0.05, pose=at([0.3, 0.2, 0.0]))]), margin=0.01,
                    t_span=(a, tn), hierarchy=True)
        assert rep.complete and rep.t_span == (a, tn)
        assert np.all(rep.sample_times <= tn) and np.all(rep.sample_times >= a)


def test_coarse_pass_certificates_are_sound_on_random_trajectories(planar):
    """The coarse pass (hierarchy=True) on 4 s random trajectories: every certificate holds at dense samples,
    every dense violation lies in a conflict or an uncovered stretch."""
    rng = np.random.default_rng(RNG_SEED + 1)
    answers = []
    for _ in range(10):
        tr = random_traj(rng, planar, n_knots=8, duration=4.0)
        scene = planar_scene(rng, n=1)
        margin = float(rng.uniform(0.0, 0.05))
        rep = check(tr, planar, scene, margin=margin, hierarchy=True, self_collision=False)
        ts = np.linspace(0, 4, 4001)
        d = dense_clearance(tr, planar, scene, ts)
        answers.append(rep.certified)
        if rep.certified:
            assert d.min() >= margin - 1e-9
        else:
            spans = [(c.t_start, c.t_end) for c in rep.conflicts] + list(rep.uncovered)
            for t in ts[d < margin - 1e-9]:
                assert any(lo - 1e-9 <= t <= hi + 1e-9 for lo, hi in spans), t
    assert any(answers) and not all(answers)
