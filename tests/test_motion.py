"""Declared obstacle motions (:class:`splineopt.geometry.motion.ConstantVelocity`): the pose against an
independent rotation (scipy's rotation vectors), its speeds, bad input, pickling, and a check on it equal to
the check on a pose function giving the same poses."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import splineopt as so
import splineopt.models as models
from splineopt.errors import InputError, ModelError, ShapeError
from splineopt.geometry.motion import ConstantVelocity


def _pose(R, p):
    H = np.eye(4)
    H[:3, :3], H[:3, 3] = R, p
    return H


def test_pose_equals_the_exponential_of_the_angular_velocity():
    rng = np.random.default_rng(1)
    for _ in range(50):
        R0 = Rotation.random(random_state=rng).as_matrix()
        p0, v, w = rng.normal(size=3), rng.normal(size=3), rng.normal(size=3) * 2.0
        t0 = float(rng.uniform(-2, 2))
        m = ConstantVelocity(_pose(R0, p0), v, angular_velocity=w, t0=t0)
        for t in rng.uniform(-5, 5, 5):
            H = m(t)
            ref_R = Rotation.from_rotvec(w * (t - t0)).as_matrix() @ R0
            assert np.allclose(H[:3, :3], ref_R, rtol=0.0, atol=1e-13)
            assert np.allclose(H[:3, 3], p0 + v * (t - t0), rtol=0.0, atol=1e-13)
            assert np.array_equal(H[3], [0.0, 0.0, 0.0, 1.0])
            # finite differences of the pose give the declared velocities
            h = 1e-6
            dR = (m(t + h)[:3, :3] - m(t - h)[:3, :3]) / (2 * h)
            W = dR @ H[:3, :3].T
            assert np.allclose([W[2, 1], W[0, 2], W[1, 0]], w, atol=1e-6)
        assert m(t0)[:3, :3] == pytest.approx(R0, abs=0.0)
        assert m.speed == pytest.approx(np.linalg.norm(v), rel=1e-15)
        assert m.angular_speed == pytest.approx(np.linalg.norm(w), rel=1e-15)


def test_the_obstacle_takes_the_motions_speeds_and_refuses_smaller_ones():
    m = ConstantVelocity(np.eye(4), [0.3, 0.4, 0.0], angular_velocity=[0.0, 0.0, 2.0])
    o = so.Obstacle.box([0.1, 0.2, 0.3], pose=m)
    assert o.moving and o.motion is m
    assert o.max_speed == pytest.approx(0.5) and o.max_angular_speed == pytest.approx(2.0)
    assert so.Obstacle.sphere(0.1, pose=m, max_speed=1.0).max_speed == 1.0  # a larger bound is kept
    # a declared speed equal to the motion's up to rounding is taken as the motion's
    assert so.Obstacle.sphere(0.1, pose=m, max_speed=0.5 * (1 - 1e-15)).max_speed >= m.speed
    with pytest.raises(InputError, match="max_speed"):
        so.Obstacle.sphere(0.1, pose=m, max_speed=0.4)
    with pytest.raises(InputError, match="max_angular_speed"):
        so.Obstacle.sphere(0.1, pose=m, max_angular_speed=1.0)
    assert so.Obstacle.sphere(0.1, pose=lambda t: np.eye(4), max_speed=0.0).motion is None
    assert so.Obstacle.sphere(0.1).motion is None


def test_bad_input():
    with pytest.raises(ShapeError, match="velocity"):
        ConstantVelocity(np.eye(4), [1.0, 2.0])
    with pytest.raises(ShapeError, match="angular_velocity"):
        ConstantVelocity(np.eye(4), [1.0, 2.0, 3.0], angular_velocity=[[1.0, 2.0, 3.0]])
    with pytest.raises(ModelError, match="orthonormal"):
        ConstantVelocity(np.diag([2.0, 1.0, 1.0, 1.0]), [0.0, 0.0, 0.0])
    with pytest.raises(so.NonFiniteError):
        ConstantVelocity(np.eye(4), [np.nan, 0.0, 0.0])
    with pytest.raises(InputError, match="t0"):
        ConstantVelocity(np.eye(4), [0.0, 0.0, 0.0], t0=np.inf)
    H = np.eye(4)
    v = np.array([1.0, 0.0, 0.0])
    m = ConstantVelocity(H, v)
    H[0, 3] = 5.0
    v[0] = 7.0
    assert m(1.0)[0, 3] == 1.0  # the caller's arrays are copied, not kept


def test_pickles_and_obstacles_pickle():
    m = ConstantVelocity(_pose(Rotation.from_rotvec([0.1, 0.2, 0.3]).as_matrix(), [1, 2, 3]), [0.1, 0, 0],
                         angular_velocity=[0, 0.5, 0], t0=1.5)
    m2 = pickle.loads(pickle.dumps(m))
    for t in (0.0, 1.5, 4.0):
        assert np.array_equal(m(t), m2(t))
    o = pickle.loads(pickle.dumps(so.Obstacle.box([0.1, 0.1, 0.1], pose=m, name="crate")))
    assert isinstance(o.motion, ConstantVelocity) and np.array_equal(o.pose(3.0), m(3.0))


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_a_check_on_a_declared_motion_equals_one_on_the_same_pose_function(name):
    """Translations only, so that a closure gives the same poses bit for bit: the declared motion's check
    (placed by the compiled driver) and the pose function's (asked from Python) give the same report."""
    robot = models.robot(name)
    rng = np.random.default_rng(3)
    n_diff = certified = 0
    for trial in range(8):
        times = np.linspace(0.0, 4.0, 6)
        traj = so.plan(times, np.array([rng.uniform(robot.lower, robot.upper) * 0.6 for _ in times]))
        t_hit = float(rng.uniform(0.5, 3.5))
        robot.place(np.asarray(traj(t_hit), float))
        c0 = np.asarray(robot.data.oMf[robot.element_frames[-1]].translation) + rng.normal(size=3) * 0.15
        v = rng.normal(size=3) * 0.3
        R = Rotation.random(random_state=rng).as_matrix()

        def fn(t, R=R, c0=c0, v=v, t_hit=t_hit):
            return _pose(R, c0 + v * (t - t_hit))

        declared = ConstantVelocity(_pose(R, c0), v, t0=t_hit)
        for t in np.linspace(0.0, 4.0, 9):
            assert np.array_equal(declared(t), fn(t))
        reps = []
        for pose in (declared, fn):
            scene = so.Scene([so.Obstacle.box([0.12, 0.08, 0.1], pose=pose, max_speed=np.linalg.norm(v),
                                              name="box")])
            reps.append(so.check(traj, robot, scene, margin=0.02, self_collision=bool(trial % 2)))
        a, b = reps
        assert a.certified == b.certified and a.samples == b.samples
        assert np.array_equal(a.sample_times, b.sample_times)
        assert np.array_equal(a.sample_clearances, b.sample_clearances)
        assert [(c.link, c.t_start, c.t_end) for c in a.conflicts] == [(c.link, c.t_start, c.t_end)
                                                                       for c in b.conflicts]
        certified += a.certified
        n_diff += a.certified != b.certified
    assert 0 < certified < 8


def test_swept_sphere_grid_poses_of_a_declared_motion_are_the_obstacles_own():
    """The swept spheres' grid poses of a declared motion come from one compiled call; they are bit for bit
    the obstacle's own pose(t) (the oracle) at every grid time, turning or not; a motion whose pose
    overflows gets none (the obstacle is asked, and raises), a pose function none either."""
    from splineopt.errors import NonFiniteError
    from splineopt.geometry.hierarchy import _declared_grid, _grid_poses

    rng = np.random.default_rng(3)
    for w in ((0.0, 0.0, 0.0), tuple(rng.normal(size=3))):
        H0 = np.eye(4)
        H0[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
        H0[:3, 3] = rng.normal(size=3)
        ob = so.Obstacle.sphere(0.1, pose=ConstantVelocity(H0, rng.normal(size=3), angular_velocity=w, t0=0.7))
        taus = np.sort(rng.uniform(-3.0, 12.0, 40))
        got = _declared_grid(ob, taus)
        ref = np.stack([ob.pose(t) for t in taus])
        assert np.array_equal(got, ref)
        fn = ob.motion
        assert _declared_grid(so.Obstacle.sphere(0.1, pose=lambda t, fn=fn: fn(t), max_speed=10.0), taus) is None
    far = so.Obstacle.sphere(0.1, pose=ConstantVelocity(np.eye(4), [1e150, 0.0, 0.0]))
    assert _declared_grid(far, np.array([1.0, 1e160])) is None
    with pytest.raises(NonFiniteError):
        _grid_poses(far, np.array([1.0, 1e160]))
