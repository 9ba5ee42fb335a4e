"""Tests of splineopt.io.ros_import: JointTrajectory / dict / message input, joint reordering, knot reduction,
bad input naming the point index."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import splineopt as so
from splineopt.io import JointTrajectory, from_joint_trajectory, reduce_knots

RNG_SEED = 483


def _traj():
    t = np.array([0.0, 1.0, 2.5, 3.5, 5.0])
    q = np.array([[0.0, 0.5, -0.2], [0.4, 0.1, 0.3], [0.9, -0.3, 0.1], [0.5, 0.2, -0.4], [0.1, 0.0, 0.2]])
    return so.plan(t, q, engine="bspline")


def _as_dict(jt: JointTrajectory) -> dict:
    return {"joint_names": list(jt.joint_names),
            "points": [{"positions": list(p.positions), "velocities": list(p.velocities),
                        "time_from_start": {"sec": p.time_from_start.sec, "nanosec": p.time_from_start.nanosec}}
                       for p in jt.points]}


def _as_message(d: dict):
    pts = [SimpleNamespace(positions=p["positions"], velocities=p["velocities"],
                           time_from_start=SimpleNamespace(**p["time_from_start"])) for p in d["points"]]
    return SimpleNamespace(joint_names=d["joint_names"], points=pts)


def test_permuted_joint_trajectory_round_trips():
    tr = _traj()
    jt = tr.to_joint_trajectory(["a", "b", "c"], dt=0.05)
    perm = [2, 0, 1]
    d = _as_dict(jt)
    d["joint_names"] = [d["joint_names"][j] for j in perm]
    for p in d["points"]:
        p["positions"] = [p["positions"][j] for j in perm]
        p["velocities"] = [p["velocities"][j] for j in perm]
    for src in (d, _as_message(d)):
        back = from_joint_trajectory(src, joint_names=["a", "b", "c"])
        ts = np.asarray(jt.times)
        np.testing.assert_allclose(back(ts), jt.positions, atol=1e-12)  # knots: exact at every point
        dense = np.linspace(0.0, 5.0, 1001)
        np.testing.assert_allclose(back(dense), tr(dense), atol=2e-6)  # and the same curve between them
        again = back.to_joint_trajectory(["a", "b", "c"], dt=0.05)
        np.testing.assert_allclose(again.positions, jt.positions, atol=1e-12)
    same = from_joint_trajectory(jt)  # the project's own class, in its own order
    np.testing.assert_allclose(same(np.asarray(jt.times)), jt.positions, atol=1e-12)


def test_knot_reduction_stays_within_tol_with_few_knots():
    tr = _traj()
    jt = tr.to_joint_trajectory(dt=0.01)  # 501 points
    for tol in (1e-2, 1e-3, 1e-4):
        red = reduce_knots(jt.times, jt.positions, tol, v0=tr(0.0, 1), vn=tr(5.0, 1))
        dev = np.abs(red.trajectory(np.asarray(jt.times)) - jt.positions).max()
        assert dev <= tol and red.max_deviation == pytest.approx(dev)
        assert len(red.kept) < len(jt.points) / 5
        back = from_joint_trajectory(jt, tol=tol)
        assert np.abs(back(np.asarray(jt.times)) - jt.positions).max() <= tol
    assert len(reduce_knots(jt.times, jt.positions, 1e-2).kept) <= len(reduce_knots(jt.times, jt.positions,
                                                                                     1e-4).kept)


@pytest.mark.parametrize("mutate, exc, match", [
    (lambda d: d["joint_names"].__setitem__(1, "a"), so.InputError, r"distinct; repeated: \['a'\]"),
    (lambda d: d["points"][3]["positions"].pop(), so.ShapeError, r"points\[3\]\.positions must have 3"),
    (lambda d: d["points"][2]["positions"].__setitem__(0, float("nan")), so.NonFiniteError, r"points\[2\]"),
    (lambda d: d["points"][4]["time_from_start"].__setitem__("sec", 0), so.DomainError,
     r"points\[4\]\.time_from_start .* must be later than that of point 3"),
    (lambda d: d["points"][1].pop("time_from_start"), so.InputError, r"points\[1\] has no 'time_from_start'"),
])
def test_bad_input_names_the_point(mutate, exc, match):
    jt = _traj().to_joint_trajectory(["a", "b", "c"], dt=0.5)
    d = _as_dict(jt)
    mutate(d)
    with pytest.raises(exc, match=match):
        from_joint_trajectory(d)


def test_unknown_or_missing_joint_names():
    jt = _traj().to_joint_trajectory(["a", "b", "c"], dt=0.5)
    with pytest.raises(so.InputError, match=r"unknown: \['x'\], missing: \['c'\]"):
        from_joint_trajectory(jt, joint_names=["a", "b", "x"])
    with pytest.raises(so.InputError, match="distinct"):
        from_joint_trajectory(jt, joint_names=["a", "a", "b"])
    with pytest.raises(so.InputError, match="tol"):
        from_joint_trajectory(jt, tol=0.0)


def test_to_joint_trajectory_from_t_start_replaces_the_rest():
    tr = _traj()
    jt = tr.to_joint_trajectory(["a", "b", "c"], dt=0.1, t_start=2.25, include_knots=True)
    ts = 2.25 + np.asarray(jt.times)
    assert jt.times[0] == 0.0 and ts[-1] == pytest.approx(5.0)
    # time_from_start is rounded to the nanosecond: positions agree to that times the speed
    np.testing.assert_allclose(jt.positions, tr(ts), atol=1e-8)
    assert np.isclose(ts, 2.5, atol=1e-9).any() and not np.isclose(ts, 1.0, atol=1e-9).any()  # knots after t_start
    back = from_joint_trajectory(jt, joint_names=["a", "b", "c"])
    np.testing.assert_allclose(back(np.asarray(jt.times)), jt.positions, atol=1e-12)
    with pytest.raises(so.DomainError, match="t_start"):
        tr.to_joint_trajectory(dt=0.1, t_start=6.0)
