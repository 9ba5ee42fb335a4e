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

    hermite.use_compiled_bounds(False)  # a fresh start for the trajectory's kernel: warm_up() loads it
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
                    lower, speed = sw._fast_certify(k, d, res, R, s)
                    assert lower == pytest.approx(sw._certified(k, d, res), rel=1e-12, abs=1e-13), name
                    assert speed == pytest.approx(sw._normal_speed(k, d, res, R, s), rel=1e-12, abs=1e-13), name
                    assert lower <= d
                    checked += 1
    assert checked > 100
