"""The sweep's compiled sample bounds (splineopt.geometry.sweep.Sweep._fast_bounds, one numba call for the
sphere bounds, configuration radii and pair speed bounds of a sample).

Oracle: the step-by-step numpy path of the same sweep (_bounds, _radii, _pair_speeds) on the same states.
"""

from __future__ import annotations

import numpy as np
import pytest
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
    from splineopt.geometry import _lever_kernels
    from splineopt.splines import _bound_kernels

    out = {}
    for mod in (_lever_kernels, _bound_kernels):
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
                s = sw._speed(t - h, 2.0 * h)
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
