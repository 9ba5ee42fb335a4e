"""Tests of splineopt.trajectory.retime: the limits at dense samples (toppra's constraints as the oracle)."""

from __future__ import annotations

import numpy as np
import pytest

import splineopt as so
from splineopt.errors import MethodError, ShapeError
from splineopt.trajectory.retime import retime_report


@pytest.mark.parametrize("seed, k, dof", [(483, 6, 7), (1, 15, 3), (2, 40, 6)])
def test_limits_hold_at_dense_samples(seed, k, dof):
    rng = np.random.default_rng(seed)
    q = np.cumsum(rng.normal(0.0, 0.5, (k, dof)), axis=0)
    vmax = rng.uniform(0.5, 2.0, dof)
    amax = rng.uniform(1.0, 6.0, dof)
    traj = so.retime(q, max_velocity=vmax, max_acceleration=amax)
    assert traj.engine == "bspline"
    np.testing.assert_allclose(traj(traj.times), q, atol=1e-9)  # through the waypoints
    ts = np.linspace(traj.times[0], traj.times[-1], 20001)
    v = np.abs(traj(ts, nu=1))
    a = np.abs(traj(ts, nu=2))
    assert np.all(v <= vmax * (1 + 1e-9))
    assert np.all(a <= amax * (1 + 1e-9))
    # not needlessly slow: some joint comes close to a limit
    assert max((v / vmax).max(), (a / amax).max()) > 0.95
    np.testing.assert_allclose(traj(np.array([ts[0], ts[-1]]), nu=1), 0.0, atol=1e-12)


def test_duration_against_toppra():
    """toppra's time-optimal duration on the same path is a lower bound; ours stays within 1.5 times it."""
    import toppra

    rng = np.random.default_rng(7)
    q = np.cumsum(rng.normal(0.0, 0.4, (10, 7)), axis=0)
    vmax, amax = np.full(7, 1.5), np.full(7, 4.0)
    rep = retime_report(q, max_velocity=vmax, max_acceleration=amax)
    # toppra directly, as the oracle of the optimal duration
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    path = toppra.SplineInterpolator(s, q, bc_type="clamped")
    algo = toppra.algorithm.TOPPRA([toppra.constraint.JointVelocityConstraint(np.stack([-vmax, vmax], 1)),
                                    toppra.constraint.JointAccelerationConstraint(np.stack([-amax, amax], 1))],
                                   path, parametrizer="ParametrizeSpline")
    t_opt = algo.compute_trajectory(0, 0).duration
    assert rep.optimal_duration == pytest.approx(t_opt, rel=0.02)
    assert t_opt * 0.98 <= rep.duration <= 1.5 * t_opt
    assert rep.velocity_ratio <= 1.0 and rep.acceleration_ratio <= 1.0


def test_bad_input():
    q = np.zeros((4, 2))
    q[:, 0] = [0, 1, 2, 3]
    with pytest.raises(ShapeError, match="max_velocity"):
        so.retime(q, max_velocity=[1.0, 1.0, 1.0], max_acceleration=1.0)
    with pytest.raises(ShapeError, match="max_acceleration"):
        so.retime(q, max_velocity=1.0, max_acceleration=-1.0)
    with pytest.raises(ShapeError, match="positions"):
        so.retime(np.zeros((5, 2)), max_velocity=1.0, max_acceleration=1.0)
    with pytest.raises(MethodError, match="engine"):
        so.retime(q, max_velocity=1.0, max_acceleration=1.0, engine="trig4")
    with pytest.raises(ValueError, match="positions"):
        so.retime([[0.0, np.nan], [1, 1], [2, 2]], max_velocity=1.0, max_acceleration=1.0)
