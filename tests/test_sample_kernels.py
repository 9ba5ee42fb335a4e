"""The sweep's compiled sample bounds (splineopt.geometry.sweep.Sweep._fast_bounds, one numba call for the
sphere bounds, configuration radii and pair speed bounds of a sample).

Oracle: the step-by-step numpy path of the same sweep (_bounds, _radii, _pair_speeds) on the same states.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _oracles import touching_box_pose
from test_config_radii import _robots
from test_robot import random_q

import splineopt as so
import splineopt.geometry.config_radii as config_radii
import splineopt.models as models


def test_compiled_sample_bounds_equal_the_step_by_step_ones(tmp_path):
    """The sweep's compiled sample bounds (Sweep._fast_bounds) give the sphere bounds, radii and pair speeds of
    _bounds, _radii and _pair_speeds, and leave ConfigRadii ready for the same normal_speed, on robots with
    prismatic joints and self pairs, against a static and a moving obstacle."""
    from splineopt.geometry.proximity import engine_for
    from splineopt.geometry.sweep import Sweep

    pytest.importorskip("numba")
    assert config_radii.warm()
    rng = np.random.default_rng(4242)
    for name, robot in _robots(tmp_path):
        box = so.Obstacle.box([0.2, 0.3, 0.1], pose=np.eye(4), name="box")
        mover = so.Obstacle.sphere(0.05, pose=_moving_pose, max_speed=0.3, name="ball")
        scene = so.Scene([box, mover])
        traj = so.plan([0.0, 1.0, 2.0], np.array([random_q(robot, rng) for _ in range(3)]))
        eng = engine_for(robot, scene)
        for self_on in (True, False):
            sw = Sweep(traj, robot, scene, eng, 0.02, 1e-3, self_collision=self_on)
            assert sw._fast is not None, name
            for _ in range(15):
                t = float(rng.uniform(0.0, 2.0))
                q = random_q(robot, rng)
                h = float(rng.choice([0.0, 0.004, 0.05]))
                s = rng.uniform(0.0, 2.0, robot.dof)
                assert_fast_bounds_match(sw, q, t, h, s, rng, name)

def assert_fast_bounds_match(sw, q, t, h, s, rng, label=""):
    """Sweep ``sw``'s compiled sample bounds at (q, t, h, s) equal its step-by-step ones (the sphere bounds,
    radii and pair speeds, and the normal speeds ConfigRadii then gives along a random direction)."""
    lb_ref = sw._bounds(q, t)
    R_ref = sw._radii(q, h, s).copy()
    L_ref = sw._pair_speeds(R_ref, s)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    elements = range(len(sw.robot.elements))
    ns_ref = [sw.cfg.normal_speed(e, n, R_ref, s) for e in elements]
    lb, R, L = sw._fast_bounds(q, t, h, s)
    assert len(lb) == len(lb_ref) == sw.n_obs + sw.n_self
    assert np.allclose(lb, lb_ref, rtol=1e-13, atol=1e-14), label
    assert np.allclose(R, R_ref, rtol=1e-13, atol=1e-14), label
    assert np.allclose(L, L_ref, rtol=1e-13, atol=1e-14), label
    ns = [sw.cfg.normal_speed(e, n, R, s) for e in elements]
    assert np.allclose(ns, ns_ref, rtol=1e-13, atol=1e-14), label


def _moving_pose(t: float) -> np.ndarray:
    H = np.eye(4)
    H[:3, 3] = [0.3 + 0.1 * t, -0.2, 0.25]
    return H


def test_compiled_sample_bounds_refuse_non_finite_values():
    from splineopt.geometry.proximity import engine_for
    from splineopt.geometry.sweep import Sweep, Unprovable

    pytest.importorskip("numba")
    assert config_radii.warm()
    robot = models.robot("arm7")
    scene = so.Scene([so.Obstacle.box([0.2, 0.3, 0.1], pose=np.eye(4), name="box")])
    traj = so.plan([0.0, 1.0, 2.0], np.zeros((3, robot.dof)))
    sw = Sweep(traj, robot, scene, engine_for(robot, scene), 0.02, 1e-3)
    s = np.full(robot.dof, 1.0)
    s[3] = np.inf
    with pytest.raises(Unprovable):
        sw._fast_bounds(np.zeros(robot.dof), 0.5, 0.01, s)


def _signatures():
    from splineopt.geometry import _gjk, _lever_kernels, _sample_loop
    from splineopt.splines import _bound_kernels

    out = {}
    for mod in (_lever_kernels, _bound_kernels, _gjk, _sample_loop):
        for name in mod.__all__:
            fn = getattr(mod, name)
            if hasattr(fn, "signatures"):
                out[f"{mod.__name__}.{name}"] = set(map(str, fn.signatures))
    return out


def test_no_kernel_compiles_after_warm_up(tmp_path):
    """warm() and a trajectory's warm_up() compile (or load) every type signature the check and the planner
    use: a check afterwards never compiles again (which would cost about a second inside a timed call)."""
    pytest.importorskip("numba")
    from splineopt.trajectory import hermite

    hermite._kernel = None  # a fresh start for the trajectory's kernel: warm_up() loads it
    assert config_radii.warm()
    assert so.plan([0.0, 1.0, 2.0], np.zeros((3, 2)), engine="bspline").warm_up()
    before = _signatures()
    assert all(before.values())
    rng = np.random.default_rng(99)
    for _, robot in _robots(tmp_path):
        box = so.Obstacle.box([0.2, 0.3, 0.1], pose=np.eye(4), name="box")
        mover = so.Obstacle.sphere(0.05, pose=_moving_pose, max_speed=0.3, name="ball")
        qs = np.array([random_q(robot, rng) for _ in range(12)])
        traj = so.plan(np.linspace(0.0, 3.0, 12), qs, engine="bspline")  # knot data over two storage blocks
        for scene in (so.Scene([box]), so.Scene([box, mover])):
            so.check(traj, robot, scene, margin=0.02, time_tol=0.01)
            so.check(traj.modify(4, np.full(robot.dof, 0.01), method="optimal"), robot, scene, margin=0.02,
                     time_tol=0.01)
    after = _signatures()
    assert after == before, {k: after[k] - before[k] for k in after if after[k] != before[k]}


def test_compiled_pair_certificate_equals_the_engine_one(tmp_path):
    """Sweep._fast_certify (one compiled call) gives the certified distance of
    ProximityEngine.certified_lower and the gap speed of Sweep._normal_speed for clear convex pairs, on every
    test robot, against boxes, spheres and convex meshes, static and moving."""
    from splineopt.geometry.proximity import engine_for
    from splineopt.geometry.sweep import Sweep

    pytest.importorskip("numba")
    assert config_radii.warm()
    rng = np.random.default_rng(777)
    hull = rng.normal(size=(20, 3)) * [0.1, 0.05, 0.08]
    checked = 0
    for name, robot in _robots(tmp_path):
        obstacles = [so.Obstacle.box([0.2, 0.3, 0.1], pose=np.eye(4), name="box"),
                     so.Obstacle.sphere(0.05, pose=_moving_pose, max_speed=0.3, name="ball"),
                     so.Obstacle.convex(hull, pose=np.eye(4), name="hull") if hasattr(so.Obstacle, "convex")
                     else so.Obstacle.box([0.1, 0.1, 0.1], pose=np.eye(4), name="cube")]
        for obstacle in obstacles:
            scene = so.Scene([obstacle])
            traj = so.plan([0.0, 1.0, 2.0], np.array([random_q(robot, rng) for _ in range(3)]))
            eng = engine_for(robot, scene)
            sw = Sweep(traj, robot, scene, eng, 0.02, 1e-3, self_collision=False)
            assert sw._fast is not None
            for _ in range(20):
                t = float(rng.uniform(0.0, 2.0))
                H = obstacle.pose(t)
                H[:3, 3] += rng.normal(size=3) * 0.3  # move the robot's placement, not the obstacle, below
                q = random_q(robot, rng)
                h = float(rng.choice([0.004, 0.05]))
                s = rng.uniform(0.0, 2.0, robot.dof)
                _, R, _ = sw._fast_bounds(q, t, h, s)
                for k in range(sw.n_obs):
                    if not sw._fast["certify"][k]:
                        continue
                    d, known, res = sw._exact(k)
                    if not (known and d > 0.0):
                        continue
                    lower, speed, _ = sw._fast_certify(k, d, res, R, s)
                    assert lower == pytest.approx(sw._certified(k, d, res), rel=1e-12, abs=1e-13), name
                    assert speed == pytest.approx(sw._normal_speed(k, d, res, R, s), rel=1e-12, abs=1e-13), name
                    assert lower <= d
                    checked += 1
    assert checked > 100


def test_second_order_gap_bound_holds_over_the_step(tmp_path):
    """The second-order bound of a clear convex pair's gap along its fixed normal n (certify_kernel with
    ``second``): gap_n(t + u) >= lower - L u - B u^2 / 2 for 0 <= u <= h and with the backward rate for
    -h <= u <= 0, where gap_n is min n.x over the element minus max n.y over the piece, placed by the
    trajectory itself at t + u (oracle: exact support functions at 81 times of the step); and the cover the
    sweep takes from it keeps the margin.  Revolute robots (arm7, planar4), B-spline trajectories
    up to about 2 rad/s, static and moving obstacles, steps up to 0.3 s."""
    from splineopt.geometry.proximity import engine_for
    from splineopt.geometry.sweep import Sweep

    pytest.importorskip("numba")
    assert config_radii.warm()
    rng = np.random.default_rng(2468)
    checked = tight = 0
    ratios: list[float] = []
    for name, robot in _robots(tmp_path):
        if not config_radii.ConfigRadii.of(robot)._all_revolute:
            continue  # a prismatic joint (the RPR arm, the Panda's fingers): first order only
        for trial in range(8):
            # slow trajectories (4 s) and fast ones (knots 0.15 s apart: large accelerations, where the
            # second-order term matters)
            times = np.linspace(0.0, 4.0, 9) if trial < 4 else np.linspace(0.0, 1.2, 9)
            traj = so.plan(times, np.array([random_q(robot, rng) for _ in times]) * 0.6, engine="bspline")
            traj.warm_up()
            moving = trial % 2 == 1
            obstacle = (so.Obstacle.sphere(0.05, pose=_moving_pose, max_speed=0.3, name="ball") if moving
                        else so.Obstacle.box([0.2, 0.3, 0.1], pose=np.eye(4), name="box"))
            scene = so.Scene([obstacle])
            eng = engine_for(robot, scene)
            sw = Sweep(traj, robot, scene, eng, 0.0, 1e-3, self_collision=False)
            assert sw._fast is not None and sw._fast["second"], name
            for _ in range(6):
                h = float(rng.choice([0.005, 0.03, 0.1, 0.3])) * float(times[-1]) / 4.0
                t = float(rng.uniform(h, float(times[-1]) - h))
                s = sw._speed(t - h, t + h)
                q = sw._q(t)
                sw._at = (t, h)
                for k in range(sw.n_obs):
                    if not sw._fast["certify"][k]:
                        continue
                    _, R, _ = sw._fast_bounds(q, t, h, s)  # placed at t (the oracle below moves it)
                    d, known, res = sw._exact(k)
                    if not (known and d > 0.0):
                        continue
                    lower, _, cover = sw._fast_certify(k, d, res, R, s)
                    fwd, bwd, B = (float(x) for x in sw._fast["pair_out"][2:5])
                    pr, po = res.nearest_points
                    n = (np.asarray(pr) - np.asarray(po)) / np.linalg.norm(np.asarray(pr) - np.asarray(po))
                    e, p = divmod(k, eng.n_pieces)
                    # B bounds the acceleration of every point of the element over the step: central second
                    # differences of the placed vertices
                    pts = sw._fast["elem_pts"][e][0]
                    frame = eng._frames[e]
                    du = h / 64.0
                    X = []
                    for u in np.arange(-h, h + 0.5 * du, du):
                        robot.place(traj(t + u))
                        M = robot.data.oMf[frame]
                        X.append(pts @ M.rotation.T + M.translation)
                    X = np.array(X)
                    acc_fd = np.linalg.norm(X[2:] - 2.0 * X[1:-1] + X[:-2], axis=2) / (du * du)
                    assert acc_fd.max() <= B * (1.0 + 1e-3) + 1e-6, (name, t, h, acc_fd.max(), B)
                    ratios.append(acc_fd.max() / B)
                    for u in np.linspace(-h, h, 81):
                        eng.set_state(traj(t + u), t + u)
                        gap_n = eng._plane_gap(e, p, n)
                        rate = fwd if u >= 0 else bwd
                        bound = lower - rate * abs(u) - 0.5 * B * u * u
                        assert gap_n >= bound - 1e-12, (name, t, h, u, gap_n, bound)
                        if abs(u) > 0.5 * h and gap_n - bound < 0.25 * (lower - bound + 1e-300):
                            tight += 1
                    assert 0.0 <= cover <= h
                    if cover > 0.0:
                        assert lower - max(fwd, bwd) * cover - 0.5 * B * cover * cover >= sw.m - 1e-15
                    checked += 1
    assert checked > 50
    assert tight > 0  # the bound is not vacuous: somewhere it is within a quarter of its slack
    assert max(ratios) > 0.5  # and B is close to the largest acceleration somewhere (measured 0.995)


def test_compiled_pair_measure_equals_coal_and_its_certificate_the_engine_one(tmp_path):
    """Sweep._fast_pair (GJK and the certificate in one compiled call) gives coal's distance of every clear
    convex pair (ProximityEngine.exact) and the certified distance, gap speed and second-order cover of
    Sweep._fast_certify on coal's witness points, on every test robot, against boxes, spheres and convex
    meshes, static and moving; where the shapes overlap (a ball reaching into a link, hulls overlapping: the
    compiled EPA's depth) it gives coal's negative distance; where it measures nothing (the hulls touch)
    coal answers, and never for a pair coal finds clear by more than 1e-9 m."""
    from splineopt.geometry.proximity import engine_for
    from splineopt.geometry.sweep import Sweep

    pytest.importorskip("numba")
    trimesh = pytest.importorskip("trimesh")
    assert config_radii.warm()
    rng = np.random.default_rng(778)
    hull = rng.normal(size=(20, 3)) * [0.1, 0.05, 0.08]
    measured = refused = overlapping = 0
    for name, robot in _robots(tmp_path):
        obstacles = [so.Obstacle.box([0.2, 0.3, 0.1], pose=np.eye(4), name="box"),
                     so.Obstacle.sphere(0.05, pose=_moving_pose, max_speed=0.3, name="ball"),
                     so.Obstacle.from_trimesh(trimesh.convex.convex_hull(hull), pose=np.eye(4), name="hull")]
        for obstacle in obstacles:
            scene = so.Scene([obstacle])
            traj = so.plan([0.0, 1.0, 2.0], np.array([random_q(robot, rng) for _ in range(3)]), engine="bspline")
            eng = engine_for(robot, scene)
            sw = Sweep(traj, robot, scene, eng, 0.02, 1e-3, self_collision=False)
            sw._read(0.0, 2.0)
            for _ in range(25):
                t = float(rng.uniform(0.2, 1.8))
                h = float(rng.choice([0.004, 0.05]))
                sw._at = (t, h)
                q, s, _ = sw._values(t, h, (t, t + h))
                q = random_q(robot, rng)  # any placement: the bounds hold for the speeds s whatever q is
                _, R, _ = sw._fast_bounds(q, t, h, s)
                for k in range(sw.n_obs):
                    if not sw._fast["certify"][k]:
                        continue
                    d, known, res = sw._exact(k)
                    got = sw._fast_pair(k, R, s)
                    if got is None:
                        assert not (known and d > 1e-9), (name, d)
                        refused += 1
                        continue
                    dist, lower, speed, cover = got
                    if dist < 0.0:
                        e, p = divmod(k, eng.n_pieces)
                        coal_d = eng._coal_exact(e, p)[0]  # coal itself, not the engine's first answer
                        assert known and dist == pytest.approx(coal_d, rel=1e-8, abs=1e-9), name
                        overlapping += 1
                        continue
                    assert known and d > 0.0
                    assert dist == pytest.approx(d, rel=1e-9, abs=1e-10), name
                    ref_lower, ref_speed, ref_cover = sw._fast_certify(k, d, res, R, s)
                    # the same bounds along witness directions that agree to the solvers' tolerance
                    assert lower == pytest.approx(ref_lower, rel=1e-6, abs=1e-9), name
                    assert speed == pytest.approx(ref_speed, rel=1e-6, abs=1e-9), name
                    assert cover == pytest.approx(ref_cover, rel=1e-5, abs=1e-9), name
                    assert lower <= dist
                    measured += 1
    assert measured > 200 and overlapping > 50, (measured, refused, overlapping)


def test_compiled_pair_loop_takes_the_python_loops_decisions(tmp_path):
    """Sweep._fast_sample (the pair loop of an obstacle sweep compiled) and the Python loop of Sweep._sample
    over the same compiled pair measure: the same clearance, violations, step and unproved flag at random
    samples of every test robot against boxes, spheres and convex meshes, static and moving, pairs that touch
    or overlap included (the loop asks coal for their depth and goes on)."""
    from splineopt.geometry.proximity import engine_for
    from splineopt.geometry.sweep import Sweep

    pytest.importorskip("numba")
    trimesh = pytest.importorskip("trimesh")
    assert config_radii.warm()
    rng = np.random.default_rng(780)
    hull = rng.normal(size=(20, 3)) * [0.1, 0.05, 0.08]
    answered = handed_back = violating = overlapping = 0
    robots_used: set[str] = set()
    for name, robot in _robots(tmp_path):
        away = np.eye(4)  # off the base link, within the arms' reach
        away[:3, 3] = [0.35, 0.15, 0.05 if name == "planar4" else 0.45]
        obstacles = [so.Obstacle.box([0.2, 0.3, 0.1], pose=away, name="box"),
                     so.Obstacle.sphere(0.05, pose=_moving_pose, max_speed=0.3, name="ball"),
                     so.Obstacle.from_trimesh(trimesh.convex.convex_hull(hull), pose=away, name="hull")]
        for scene in (so.Scene(obstacles[:1]), so.Scene(obstacles[1:])):
            traj = so.plan([0.0, 1.0, 2.0], np.array([random_q(robot, rng) for _ in range(3)]), engine="bspline")
            eng = engine_for(robot, scene)
            sw = Sweep(traj, robot, scene, eng, 0.02, 1e-3, self_collision=False)
            if sw._loop is None:  # an element that is not a convex vertex set (a cylinder, a mesh)
                assert not all(sw._fast["certify"]), name
                continue
            robots_used.add(name)
            sw._read(0.0, 2.0)
            for _ in range(40):
                t = float(rng.uniform(0.2, 1.8))
                h = float(rng.choice([0.004, 0.05, 0.3]))
                span = (t, t + h)
                loop = sw._loop
                fast = sw._sample(t, h, span)
                sw._loop = None
                try:
                    ref = sw._sample(t, h, span)
                finally:
                    sw._loop = loop
                best, viol, tau, unproved = ref
                q, s, _ = sw._values(t, h, span)
                sw._at = (t, h)
                got = sw._fast_sample(q, t, h, s)
                if got[0] is None:  # a pair coal finds clear where GJK saw contact: the Python loop certifies it
                    handed_back += 1
                    continue
                answered += 1
                violating += bool(viol)
                overlapping += any(not kn or d <= 1e-9 for d, kn in viol.values())  # measured by coal
                assert fast[0] == pytest.approx(best, rel=1e-12, abs=1e-13), name
                assert fast[2] == pytest.approx(tau, rel=1e-9, abs=1e-13), name
                assert fast[3] == unproved
                assert fast[1].keys() == viol.keys()
                for key, (d, kn) in viol.items():
                    assert kn and fast[1][key][0] == pytest.approx(d, rel=1e-12, abs=1e-13)
    assert len(robots_used) >= 2 and answered > 150 and violating >= 5 and overlapping >= 5 and handed_back < 5, (
        robots_used, answered, violating, overlapping, handed_back)

def test_compiled_self_pair_loop_takes_the_python_loops_decisions(tmp_path):
    """The compiled pair loop of a sweep over the robot's own pairs (_sample_loop.self_loop_kernel) and the
    Python loop over coal's answers: the same clearance between the links, violations, step and unproved
    flag at random samples of the robots whose pairs are all convex vertex sets, pairs that touch or overlap
    included (measured by coal inside the loop)."""
    from splineopt.geometry.proximity import engine_for
    from splineopt.geometry.sweep import Sweep

    pytest.importorskip("numba")
    assert config_radii.warm()
    rng = np.random.default_rng(782)
    answered = handed_back = violating = overlapping = 0
    robots_used: set[str] = set()
    for name, robot in _robots(tmp_path):
        traj = so.plan([0.0, 1.0, 2.0], np.array([random_q(robot, rng) for _ in range(3)]), engine="bspline")
        eng = engine_for(robot, so.Scene([]))
        sw = Sweep(traj, robot, so.Scene([]), eng, 0.02, 1e-3, self_collision=True, self_margin=0.03,
                   obstacles=False)
        if sw._loop is None:
            assert not all(sw._self_convex()), name
            continue
        robots_used.add(name)
        sw._read(0.0, 2.0)
        for _ in range(60):
            t = float(rng.uniform(0.2, 1.8))
            h = float(rng.choice([0.004, 0.05, 0.3]))
            span = (t, t + h)
            loop = sw._loop
            before = sw.min_self
            fast = sw._sample(t, h, span)
            fast_self = sw.min_self
            sw._loop, sw.min_self = None, before
            try:
                ref = sw._sample(t, h, span)
            finally:
                sw._loop = loop
            ref_self = sw.min_self
            _, viol, tau, unproved = ref
            q, s, _ = sw._values(t, h, span)
            sw._at = (t, h)
            sw.min_self = before
            got = sw._fast_sample(q, t, h, s)
            if got[0] is None:  # a pair coal finds clear where GJK saw contact: the Python loop certifies it
                handed_back += 1
                continue
            answered += 1
            violating += bool(viol)
            overlapping += any(not kn or d <= 1e-9 for d, kn in viol.values())
            assert fast[0] == ref[0] == math.inf
            assert fast_self == pytest.approx(ref_self, rel=1e-9, abs=1e-10), name
            assert fast[2] == pytest.approx(tau, rel=1e-6, abs=1e-12), name
            assert fast[3] == unproved
            assert fast[1].keys() == viol.keys()
            for key, (d, kn) in viol.items():
                assert kn and fast[1][key][0] == pytest.approx(d, rel=1e-9, abs=1e-10)
    assert len(robots_used) >= 2 and answered > 60 and violating >= 3 and overlapping >= 3 and handed_back < 5, (
        robots_used, answered, violating, overlapping, handed_back)

def test_gjk_distance_equals_coal_on_random_hulls():
    """The compiled GJK of the sweep against coal (tolerance 1e-12) on random placed hulls, boxes and single
    points: the same distance, witness points that distance apart and on their shapes' hulls; overlap
    reported only where coal finds no clearance."""
    pytest.importorskip("numba")
    coal = pytest.importorskip("coal")
    from scipy.spatial import ConvexHull
    from scipy.spatial.transform import Rotation

    from splineopt.geometry._gjk import gjk_distance

    rng = np.random.default_rng(5)

    def hull(n):
        p = rng.normal(size=(n, 3)) * rng.uniform(0.02, 0.3, 3)
        return p[ConvexHull(p).vertices]

    def convex(p):
        verts = coal.StdVec_Vec3s()
        for x in p:
            verts.append(x)
        tris = coal.StdVec_Triangle()
        for f in ConvexHull(p).simplices:
            tris.append(coal.Triangle(*map(int, f)))
        return coal.Convex(verts, tris)

    def placed():
        H = np.eye(4)
        H[:3, :3] = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
        H[:3, 3] = rng.normal(size=3) * 0.3
        return H

    box = np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.05, 0.05) for z in (-0.2, 0.2)])
    separated = overlap = 0
    for trial in range(1500):
        A = hull(int(rng.integers(4, 60)))
        B = box if trial % 5 == 0 else hull(int(rng.integers(4, 30)))
        point = trial % 7 == 0
        if point:
            B = B[:1]
        Ha, Hb = placed(), placed()
        out = np.zeros(6)
        d = gjk_distance(Ha, A, Hb, B, out)
        req = coal.DistanceRequest()
        req.gjk_tolerance = 1e-12
        res = coal.DistanceResult()
        if point:
            gb, tb = coal.Sphere(1e-300), coal.Transform3s(np.eye(3), Hb[:3, :3] @ B[0] + Hb[:3, 3])
        else:
            gb, tb = convex(B), coal.Transform3s(Hb[:3, :3], Hb[:3, 3])
        dc = coal.distance(convex(A), coal.Transform3s(Ha[:3, :3], Ha[:3, 3]), gb, tb, req, res)
        if d < 0.0:
            assert dc <= 1e-9, (trial, dc)
            overlap += 1
            continue
        separated += 1
        assert d == pytest.approx(dc, rel=1e-10, abs=1e-12), trial
        pa, pb = out[:3], out[3:]
        assert np.linalg.norm(pa - pb) == pytest.approx(d, rel=1e-12)
        n = (pa - pb) / d  # the witness direction separates: A lies beyond pa along n, B before pb
        wa = A @ Ha[:3, :3].T + Ha[:3, 3]
        wb = B @ Hb[:3, :3].T + Hb[:3, 3]
        assert (wa @ n).min() >= pa @ n - 1e-9 and (wb @ n).max() <= pb @ n + 1e-9, trial
    assert separated > 800 and overlap > 100, (separated, overlap)
    assert gjk_distance(np.eye(4), np.full((2, 3), np.nan), np.eye(4), box, np.zeros(6)) == -1.0

# -- the trajectory's compiled reader (Trajectory.sampler) ------------------------------------------------
def _reader_cases(rng):
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.2, 1.2, 13))])
    q = rng.normal(size=(t.size, 3))
    b = so.plan(t, q, engine="bspline")
    c = so.plan(t, q, engine="cubic")
    return t, {"bspline": b, "cubic": c, "bspline modified": b.modify([5, 6], rng.normal(0, 0.2, (2, 3)))}


def test_trajectory_reader_gives_the_trajectory_values_and_bounds():
    """HermiteTrajectory.sampler(a, b).state(t, sa, sb, ha, hb): q(t) and q'(t) as the trajectory evaluates
    them (to rounding), speed_bound on [sa, sb] and its second derivative's on [ha, hb] bit for bit (ends
    beyond the times clipped as speed_bound clips them); None exactly where a piece needed lies outside the
    pieces it holds (its span and SAMPLER_PAD more each side)."""
    pytest.importorskip("numba")
    from splineopt.trajectory import hermite

    assert hermite.use_compiled_bounds(True)
    rng = np.random.default_rng(77)
    t, cases = _reader_cases(rng)
    outside = inside = 0
    for name, traj in cases.items():
        for _ in range(60):
            a, b = np.sort(rng.uniform(t[0], t[-1], 2))
            reader = traj.sampler(a, b)
            assert reader is not None and reader.source is traj, name
            held = (float(t[reader.k_lo]), float(t[reader.k_hi + 1]))
            for _ in range(20):
                x = float(rng.uniform(a, b))
                h = float(rng.choice([0.0, 1e-3, 0.05, 0.8, 3.0]))
                sa, sb = x - float(rng.choice([0.0, h])), x + h
                out = reader.state(x, sa, sb, x - h, x + h)
                needs = (max(min(sa, x - h), t[0]), min(max(sb, x + h), t[-1]))
                if out is None:
                    outside += 1
                    assert needs[0] < held[0] or needs[1] > held[1] or (needs[1] == held[1] and held[1] < t[-1]), name
                    continue
                inside += 1
                # the same four products summed in another order: rounding of the terms (knot data of O(1))
                assert np.allclose(out[0], traj(x), rtol=0.0, atol=1e-14), name
                assert np.allclose(out[1], traj(x, 1), rtol=0.0, atol=1e-13), name
                assert np.array_equal(out[2], traj.speed_bound(sa, sb)), name
                assert np.array_equal(out[3], traj.speed_bound(max(x - h, t[0]), min(x + h, t[-1]), nu=2)), name
            assert reader.state(float(t[-1]) + 1.0, a, b, a, b) is None
            assert reader.state(math.nan, a, b, a, b) is None
    assert inside > 1000 and outside > 20, (inside, outside)


def test_trajectory_reader_is_refused_where_it_would_not_read_the_trajectory():
    """No reader over a patched segment, a pinned knot, a trigonometric trajectory, a subclass that bounds its
    pieces its own way, or without the compiled bounds; a wrapper that forwards ``sampler`` to the trajectory
    it wraps gets none from the sweep (the reader would read the wrapped trajectory, not the wrapper)."""
    pytest.importorskip("numba")
    from splineopt.geometry.proximity import engine_for
    from splineopt.geometry.sweep import Sweep
    from splineopt.trajectory import hermite

    assert hermite.use_compiled_bounds(True)
    rng = np.random.default_rng(78)
    t, cases = _reader_cases(rng)
    cubic = cases["cubic"]
    patched = cubic.modify(6, rng.normal(0, 0.2, 3), method="quintic")
    assert patched.sampler(t[6], t[7]) is None and patched.sampler(t[0], t[1]) is not None
    trig = so.plan(t, rng.normal(size=(t.size, 3)), engine="trig3")
    assert trig.sampler(t[0], t[-1]) is None
    pinned = None
    for k in range(3, 10):
        got = cases["bspline"].modify(k, rng.normal(0, 0.2, 3), method="optimal", t_now=float(t[k - 2]))
        if got._pins:
            pinned = got
            break
    assert pinned is not None
    kp = next(iter(pinned._pins))
    assert pinned.sampler(t[kp], t[kp]) is None and pinned.sampler(t[kp] - 1e-3, t[kp] - 1e-3) is None
    far = [k for k in range(t.size - 1) if abs(k - kp) > 4]
    assert pinned.sampler(t[far[-1]], t[far[-1] + 1]) is not None

    class Slower(type(cases["bspline"])):
        __slots__ = ()

        def speed_bound(self, t_start, t_end, nu=1):
            return 2.0 * super().speed_bound(t_start, t_end, nu)

    sub = Slower.__new__(Slower)
    for slot in ("times", "engine", "dof", "changed_span", "_ctx", "_coef", "_patches", "_pins"):
        setattr(sub, slot, getattr(cases["bspline"], slot))
    assert sub.sampler(t[0], t[-1]) is None

    robot = models.robot("planar4")
    base = so.plan(t, np.zeros((t.size, robot.dof)), engine="bspline")

    class Forwarding:
        def __init__(self, inner):
            self._inner = inner

        def __getattr__(self, name):
            return getattr(self._inner, name)

        def __call__(self, x, nu=0):
            return self._inner(x, nu)

    scene = so.Scene([so.Obstacle.sphere(0.05, pose=np.eye(4), name="ball")])
    eng = engine_for(robot, scene)
    for tr, has in ((base, True), (Forwarding(base), False)):
        sw = Sweep(tr, robot, scene, eng, 0.01, 1e-3)
        sw._read(float(t[1]), float(t[4]))
        assert (sw._reader is not None) is has
    hermite.use_compiled_bounds(False)
    try:
        assert base.sampler(t[0], t[-1]) is None
    finally:
        hermite.use_compiled_bounds(True)


def _arm_case(rng, robot, modified=False):
    """A random B-spline trajectory of ``robot`` on [0, 4] s (9 knots; two knots moved by the optimal
    correction when ``modified``) and a box somewhere in its reach."""
    t = np.linspace(0.0, 4.0, 9)
    traj = so.plan(t, np.array([random_q(robot, rng) * 0.5 for _ in t]), engine="bspline")
    if modified:
        traj = traj.modify([3, 4], rng.normal(0, 0.1, (2, robot.dof)), method="optimal")
    pose = np.eye(4)
    pose[:3, 3] = rng.uniform([0.2, -0.4, 0.1], [0.6, 0.4, 0.7])
    return traj, so.Obstacle.box([0.15, 0.2, 0.1], pose=pose, name="box")


def test_checks_with_and_without_the_trajectory_reader_and_compiled_pairs_agree():
    """check() reading the trajectory through its compiled reader and measuring clear convex pairs by the
    compiled GJK in the compiled pair loop, and through traj(t) / speed_bound and coal in the Python loop:
    the same verdict, conflicts and samples (as many, to 10 %; the values agree to rounding and to the
    solvers' tolerance) on random trajectories against static and moving obstacles, with and without the
    self pairs."""
    pytest.importorskip("numba")
    from splineopt.geometry import certify
    from splineopt.geometry.compiled_sample import CompiledSample

    rng = np.random.default_rng(79)
    robot = models.robot("arm7")
    verdicts = set()
    for trial in range(8):
        traj, box = _arm_case(rng, robot, modified=bool(trial % 2))
        obstacles = [box]
        if trial % 3 == 0:
            obstacles.append(so.Obstacle.sphere(0.08, pose=_moving_pose, max_speed=0.3, name="ball"))
        scene = so.Scene(obstacles)
        kw = dict(margin=0.02, t_span=(0.3, 3.7), self_collision=bool(trial % 2))
        reports = []
        for on in (True, False):
            CompiledSample.USE_READER = CompiledSample.FAST_PAIRS = CompiledSample.USE_LOOP = on
            certify.SPLIT_SWEEPS = False  # one sweep over every pair both ways: the samples compare
            try:
                reports.append(so.check(traj, robot, scene, **kw))
            finally:
                CompiledSample.USE_READER = CompiledSample.FAST_PAIRS = CompiledSample.USE_LOOP = True
                certify.SPLIT_SWEEPS = True
        fast, ref = reports
        assert fast.certified == ref.certified and fast.reason == ref.reason
        keys = [[(c.link, c.obstacle, c.kind) for c in rep.conflicts] for rep in (fast, ref)]
        assert keys[0] == keys[1]
        for c, r in zip(fast.conflicts, ref.conflicts):
            assert abs(c.t_start - r.t_start) <= 2e-3 and abs(c.t_end - r.t_end) <= 2e-3
        # positions equal to rounding and two GJK solvers (coal's tolerance) give distances apart by up to
        # about 1e-9 m; each step depends on the previous ones, so the sample times drift apart along the sweep
        # (seen up to 7e-4 s after 160 samples), but the sweeps take as many samples and find the same minimum
        assert abs(fast.samples - ref.samples) <= max(2, 0.1 * ref.samples), (fast.samples, ref.samples)
        assert fast.min_clearance == pytest.approx(ref.min_clearance, abs=1e-4)
        verdicts.add(fast.certified)
    assert verdicts == {True, False}


def test_checks_with_the_obstacle_and_self_pairs_swept_apart_agree_with_one_sweep():
    """check() without swept spheres sweeps the obstacle pairs (compiled pair loop) and the self pairs apart
    (certify.SPLIT_SWEEPS) or together: the same verdict and conflicts on random arm7 trajectories, the
    margins kept where certified."""
    pytest.importorskip("numba")
    from splineopt.geometry import certify

    rng = np.random.default_rng(81)
    robot = models.robot("arm7")
    verdicts = set()
    for _ in range(8):
        traj, box = _arm_case(rng, robot)
        scene = so.Scene([box])
        kw = dict(margin=0.02, t_span=(0.3, 3.7), self_collision=True, self_margin=0.005)
        reports = []
        for split in (True, False):
            certify.SPLIT_SWEEPS = split
            try:
                reports.append(so.check(traj, robot, scene, **kw))
            finally:
                certify.SPLIT_SWEEPS = True
        apart, together = reports
        assert apart.certified == together.certified and apart.complete and together.complete
        assert [(c.link, c.obstacle, c.kind) for c in apart.conflicts] == [
            (c.link, c.obstacle, c.kind) for c in together.conflicts]
        for rep in reports:  # the smallest clearance at each sweep's own samples
            assert math.isfinite(rep.min_clearance) and (rep.min_clearance >= kw["margin"]) == rep.certified
        # the links' clearance is the smallest at each sweep's own samples (other samples each way)
        for rep in reports:
            assert math.isfinite(rep.min_self_clearance)
            if rep.certified:
                assert rep.min_self_clearance >= kw["self_margin"]
        verdicts.add(apart.certified)
    assert verdicts == {True, False}


def test_short_spans_are_swept_apart_only_where_the_driver_takes_them(monkeypatch):
    """On a span shorter than certify.SPLIT_MIN_SPAN, check() sweeps the obstacle and self pairs apart where
    the compiled driver takes both sweeps (two driven sweeps beat one sample-by-sample sweep over every
    pair), with the verdict and conflicts of one sweep over every pair; with the driver off, or not taking
    the self pairs' sweep, the span keeps one sweep."""
    pytest.importorskip("numba")
    from splineopt.geometry import certify, compiled_sweep

    made = []
    plain = certify._plain_sweeps

    def spy(*args):
        out = plain(*args)
        made.append(len(out))
        return out

    monkeypatch.setattr(certify, "_plain_sweeps", spy)
    driven = compiled_sweep.CompiledSweep.driven

    def obstacles_only(sw, a, b):  # the driver takes the obstacle pairs' sweep only
        return driven(sw, a, b) and sw.n_obs > 0

    rng = np.random.default_rng(83)
    robot = models.robot("arm7")
    verdicts = set()
    for _ in range(8):
        traj, box = _arm_case(rng, robot)
        scene = so.Scene([box])
        for u in np.linspace(0.3, 3.4, 8):
            kw = dict(margin=0.02, t_span=(float(u), float(u) + 0.3), self_collision=True, self_margin=0.005)
            assert kw["t_span"][1] - kw["t_span"][0] < certify.SPLIT_MIN_SPAN
            made.clear()
            apart = so.check(traj, robot, scene, **kw)
            assert made == [2]
            monkeypatch.setattr(certify, "SPLIT_SWEEPS", False)
            together = so.check(traj, robot, scene, **kw)
            monkeypatch.setattr(certify, "SPLIT_SWEEPS", True)
            assert apart.certified == together.certified and apart.complete and together.complete
            assert [(c.link, c.obstacle, c.kind) for c in apart.conflicts] == [
                (c.link, c.obstacle, c.kind) for c in together.conflicts]
            if apart.certified:
                assert apart.min_clearance >= kw["margin"] and apart.min_self_clearance >= kw["self_margin"]
            monkeypatch.setattr(compiled_sweep, "USE_DRIVER", False)
            made.clear()
            alone = so.check(traj, robot, scene, **kw)
            monkeypatch.setattr(compiled_sweep, "USE_DRIVER", True)
            assert made == [1] and alone.certified == apart.certified
            monkeypatch.setattr(compiled_sweep.CompiledSweep, "driven", obstacles_only)
            made.clear()
            alone = so.check(traj, robot, scene, **kw)
            monkeypatch.setattr(compiled_sweep.CompiledSweep, "driven", driven)
            assert made == [1] and alone.certified == apart.certified
            verdicts.add(apart.certified)
    assert verdicts == {True, False}


def test_compiled_pair_loop_leaves_nothing_given_when_a_backend_fails(monkeypatch):
    """A backend failure while the compiled loop has coal measure a pair it hands back (hulls that touch: two
    boxes whose faces pass through a vertex of two links' hulls) propagates (check() reports it) and leaves
    the loop's shared arrays as they were: the next sample gives nothing.  A ball over several links makes
    the sample violate (its depths are the compiled EPA's)."""
    from splineopt.errors import CollisionBackendError
    from splineopt.geometry.proximity import engine_for
    from splineopt.geometry.sweep import Sweep

    pytest.importorskip("numba")
    robot = models.robot("arm7")
    q = 0.5 * (robot.lower + robot.upper)
    H = np.eye(4)
    H[:3, 3] = robot.fk(q)[robot.collision_links[-1]][:3, 3]  # on the last link: it overlaps
    obstacles = [so.Obstacle.sphere(0.25, pose=H, name="ball")]  # over several links
    for e in (1, 3):  # a thin box touching the hull of element e at its vertex of largest z
        Hb = touching_box_pose(robot, q, e, axis=2, half=0.005)
        obstacles.append(so.Obstacle.box([0.004, 0.004, 0.01], pose=Hb, name=f"touch{e}"))
    scene = so.Scene(obstacles)
    traj = so.plan([0.0, 1.0, 2.0], np.tile(q, (3, 1)), engine="bspline")
    sw = Sweep(traj, robot, scene, engine_for(robot, scene), 0.02, 1e-3, self_collision=False)
    assert sw._loop is not None
    sw._read(0.0, 2.0)
    real, calls = sw._exact, []

    def broken(k):  # the first overlapping pair is measured, the second fails
        calls.append(k)
        if len(calls) > 1:
            raise CollisionBackendError("coal exploded")
        return real(k)

    monkeypatch.setattr(sw, "_exact", broken)
    with pytest.raises(CollisionBackendError):
        sw._sample(1.0, 0.05, (1.0, 1.05))
    assert len(calls) == 2 and not sw._loop["given"].any()
    monkeypatch.undo()
    best, viol, _, _ = sw._sample(1.0, 0.05, (1.0, 1.05))
    assert viol and best < 0.0


def test_compiled_batch_evaluation_equals_the_numpy_path():
    """HermiteTrajectory's batch evaluation by the compiled kernel gives bit for bit the numpy path's values
    (the oracle: hermite_weights and einsum), for both Hermite engines, every derivative order, plain and
    modified trajectories (B-spline corrections, cubic trig / quintic patches), times at the knots included;
    a few times spread over a long trajectory take the numpy path (no O(n) copy of the knot data)."""
    from splineopt.trajectory import hermite

    rng = np.random.default_rng(17)
    compared = patched = 0
    for trial in range(48):
        n = int(rng.integers(4, 40))
        times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 1.0, n - 1))])
        engine = ("cubic", "bspline")[trial % 2]
        traj = so.plan(times, rng.normal(size=(n, 3)), engine=engine)
        assert traj.warm_up() and hermite._eval_kernel is not None
        if trial % 3:
            method = {"cubic": ("trig3", "quintic"), "bspline": ("one-point", "optimal")}[engine][trial % 3 - 1]
            traj = traj.modify([int(rng.integers(1, n - 1))], rng.normal(size=(1, 3)) * 0.1, method=method)
            patched += traj._patches is not None and traj._patches.count > 0
        for nu in range(4):
            ts = np.sort(rng.uniform(times[0], times[-1], int(rng.integers(1, 60))))
            if trial % 4 == 0:
                ts = np.sort(np.concatenate([ts, times]))
            got = traj._eval_compiled(hermite._eval_kernel, ts, nu)
            assert got is not None
            ref = traj._eval_numpy(ts, nu)
            assert np.array_equal(got, ref), (trial, nu, np.abs(got - ref).max())
            compared += got.size
    assert compared > 5000 and patched > 5
    long = so.plan(np.linspace(0.0, 100.0, 2001), rng.normal(size=(2001, 2)))
    long.warm_up()
    assert long._eval_compiled(hermite._eval_kernel, np.array([1.0, 99.0]), 0) is None
    assert np.array_equal(long(np.array([1.0, 99.0])), long._eval_numpy(np.array([1.0, 99.0]), 0))
