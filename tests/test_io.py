"""Exchange formats: ROS JointTrajectory sampling, JSON / CSV save and load, exact round trips.

Oracles: the trajectory's own evaluation ``traj(t, nu)`` at independently built sample times, exact decimal
arithmetic (``decimal``) for the nanosecond rounding, and bit-for-bit comparison (``tobytes``) after every
round trip.
"""

from __future__ import annotations

import json
import sys
import types
from decimal import ROUND_HALF_EVEN, Decimal

import numpy as np
import pytest

import splineopt as so
from splineopt import io
from splineopt.errors import DomainError, InputError, NonFiniteError, ShapeError

ENGINES = ("cubic", "bspline", "trig3", "trig4")
NS = 1_000_000_000


def _problem(seed: int, n: int = 10, dof: int = 3, t0: float = 0.3):
    rng = np.random.default_rng(seed)
    t = t0 + np.concatenate([[0.0], np.cumsum(rng.uniform(0.7, 1.3, n))])
    q = rng.normal(0.0, 1.0, (n + 1, dof))
    return t, q, rng.normal(0.0, 0.4, dof), rng.normal(0.0, 0.4, dof)


def _plan(engine: str, seed: int = 483, **kw):
    t, q, v0, vn = _problem(seed, **kw)
    return so.plan(t, q, engine=engine, v0=v0, vn=vn), q


def _oracle_ns(t0: float, t: float) -> int:
    """round((t - t0) * 1e9) in exact decimal arithmetic (a float converts to Decimal exactly)."""
    d = (Decimal(t) - Decimal(t0)) * NS
    return int(d.to_integral_value(rounding=ROUND_HALF_EVEN))


def _expected_samples(traj, dt: float, include_knots: bool) -> tuple[np.ndarray, list[int]]:
    """The documented sample set, built with plain Python: grid t0 + k dt below t_n, t_n, optionally the
    knots; one sample per nanosecond, preferring t_n, then a knot, then a grid time."""
    t0, tn = float(traj.times[0]), float(traj.times[-1])
    best: dict[int, tuple[int, float]] = {}

    def offer(t: float, prio: int) -> None:
        ns = _oracle_ns(t0, t)
        if ns not in best or prio > best[ns][0]:
            best[ns] = (prio, t)

    k = 0
    while t0 + k * dt < tn:
        offer(t0 + k * dt, 0)
        k += 1
    offer(tn, 2)
    if include_knots:
        for t in traj.times[:-1].tolist():
            offer(t, 1)
    keys = sorted(best)
    return np.array([best[ns][1] for ns in keys]), keys


def _same_bits(a, b) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


# -- sampling -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("include_knots", [False, True])
def test_samples_equal_trajectory_evaluation(engine, include_knots):
    traj, _ = _plan(engine, seed=11)
    dt = 0.037
    jt = io.to_joint_trajectory(traj, dt=dt, include_knots=include_knots)
    ts, ns = _expected_samples(traj, dt, include_knots)
    assert len(jt.points) == ts.size
    assert jt.time_from_start_ns.tolist() == ns
    assert _same_bits(jt.positions, traj(ts, 0))
    assert _same_bits(jt.velocities, traj(ts, 1))
    assert _same_bits(jt.accelerations, traj(ts, 2))
    assert jt.effort.shape == (ts.size, 0)
    assert ts[0] == traj.times[0] and ts[-1] == traj.times[-1]
    assert np.all(np.diff(jt.time_from_start_ns) > 0)
    # the scalar evaluation path agrees to rounding (it is a different code path, so not bit for bit)
    for k in (0, ts.size // 2, ts.size - 1):
        for nu, arr in ((0, jt.positions), (1, jt.velocities), (2, jt.accelerations)):
            scale = max(1.0, float(np.abs(arr).max()))
            np.testing.assert_allclose(arr[k], traj(float(ts[k]), nu), rtol=0, atol=1e-12 * scale)
    if include_knots:
        assert set(_oracle_ns(traj.times[0], t) for t in traj.times.tolist()) <= set(ns)


def test_default_and_given_joint_names():
    traj, _ = _plan("cubic", dof=3)
    assert io.to_joint_trajectory(traj).joint_names == ("joint1", "joint2", "joint3")
    assert io.to_joint_trajectory(traj, ["a", "b", "c"]).joint_names == ("a", "b", "c")
    robot_like = types.SimpleNamespace(joint_names=("shoulder", "elbow", "wrist"), dof=3)
    assert io.to_joint_trajectory(traj, robot_like, 0.1).joint_names == ("shoulder", "elbow", "wrist")


def test_time_from_start_around_second_boundaries():
    t0 = 0.3  # not a dyadic number: the differences t - t0 are inexact floats
    rel = [0.0, 0.4, 0.9999999996, 1.5, 1.9999999994, 2.5, 3.0000000006, 3.5, 3.9999999999995, 4.6]
    times = np.array([t0 + r for r in rel])
    traj = so.plan(times, np.sin(np.arange(len(rel)))[:, None] * [1.0, -0.5], engine="cubic")
    jt = io.to_joint_trajectory(traj, dt=0.1, include_knots=True)
    ts, ns = _expected_samples(traj, 0.1, True)
    assert jt.time_from_start_ns.tolist() == ns
    for p, t in zip(jt.points, ts.tolist()):
        d = p.time_from_start
        assert type(d.sec) is int and type(d.nanosec) is int
        assert 0 <= d.nanosec < NS
        assert d.sec * NS + d.nanosec == _oracle_ns(t0, t)
    by_ns = {p.time_from_start.nanoseconds: p.time_from_start for p in jt.points}
    # 0.9999999996 s rounds up into the next second; 1.9999999994 s is 1 s + 999999999 ns; 3.0000000006 s
    # is 3 s + 1 ns; 3.9999999999995 s rounds to exactly 4 s (a carry into sec)
    assert (by_ns[NS].sec, by_ns[NS].nanosec) == (1, 0)
    assert (by_ns[2 * NS - 1].sec, by_ns[2 * NS - 1].nanosec) == (1, 999_999_999)
    assert (by_ns[3 * NS + 1].sec, by_ns[3 * NS + 1].nanosec) == (3, 1)
    assert (by_ns[4 * NS].sec, by_ns[4 * NS].nanosec) == (4, 0)
    # the knot at 0.9999999996 s and the grid time 0.3 + 10 * 0.1 share a nanosecond: the knot is kept
    k = jt.time_from_start_ns.tolist().index(NS)
    assert _same_bits(jt.positions[k], traj(times[2:3])[0])


def test_nanosecond_ties_round_to_even():
    # 2**-10 s = 976562.5 ns exactly: dyadic steps make exact ties, which go to the even nanosecond
    dt = 2.0**-10
    traj = so.plan([0.0, 0.5, 1.0], [[0.0], [1.0], [0.0]], engine="bspline")
    jt = io.to_joint_trajectory(traj, dt=dt)
    got = jt.time_from_start_ns.tolist()
    assert got[1] == 976_562 and got[3] == 2_929_688  # 976562.5 -> even below, 2929687.5 -> even above
    assert got == [_oracle_ns(0.0, k * dt) for k in range(len(got))]
    assert len(got) == 1025  # 0, dt, ..., 1024 dt = t_n (the grid's last point is t_n itself: one sample)


def test_near_tie_knot_times_round_exactly():
    # knot times whose offset from t_0 lies within a few ulps of k + 1/2 ns: naive float rounding of
    # (t - t0) * 1e9 gets many of them wrong; time_from_start must match exact decimal rounding
    t0 = 0.0709297482015403
    rng = np.random.default_rng(483)
    knots, naive_wrong = [t0], 0
    for j in range(1, 121):
        t = t0 + (0.25 * j * NS + int(rng.integers(0, 1000)) + 0.5) / NS
        t = float(np.nextafter(t, np.inf if j % 2 else -np.inf))
        naive_wrong += int(np.rint((t - t0) * 1e9)) != _oracle_ns(t0, t)
        knots.append(t)
    assert naive_wrong >= 5  # the test exercises the hard cases
    traj = so.plan(knots, np.cos(np.arange(len(knots)))[:, None], engine="cubic")
    jt = io.to_joint_trajectory(traj, dt=1.0, include_knots=True)
    got = set(jt.time_from_start_ns.tolist())
    assert all(_oracle_ns(t0, t) in got for t in knots)
    assert jt.time_from_start_ns.tolist() == _expected_samples(traj, 1.0, True)[1]


def test_duration_from_seconds_matches_decimal():
    rng = np.random.default_rng(483)
    xs = np.concatenate([rng.uniform(-5, 5, 200), rng.uniform(0, 1e-8, 50), [-0.25, 2.0**-10, 1.5e-9]])
    for x in xs.tolist():
        d = io.Duration.from_seconds(x)
        assert d.nanoseconds == _oracle_ns(0.0, x)
        assert 0 <= d.nanosec < NS
    assert io.Duration.from_seconds(-0.25) == io.Duration(-1, 750_000_000)
    assert io.Duration(2, 5).to_seconds() == 2.000000005


# -- JointTrajectory round trips ------------------------------------------------------------------------
def _awkward_jt() -> io.JointTrajectory:
    """Values that stress float printing: subnormals, -0.0, thirds, huge magnitudes; efforts; a header."""
    rng = np.random.default_rng(7)
    specials = [5e-324, -0.0, 1.0 / 3.0, -2.2250738585072014e-308, 1.7976931348623157e308, 0.1 + 0.2]
    pts = []
    for k in range(12):
        vals = rng.normal(0.0, 10.0 ** rng.integers(-12, 12), (4, 3))
        vals.flat[k % vals.size] = specials[k % len(specials)]
        pts.append(io.JointTrajectoryPoint(vals[0], vals[1], vals[2], vals[3],
                                           io.Duration(k // 3, int(rng.integers(0, NS)))))
    return io.JointTrajectory(["base", "shoulder,left", 'elbow "x"'], pts,
                              io.Header(io.Time(1_700_000_000, 123), "world"))


def _check_jt_equal(a: io.JointTrajectory, b: io.JointTrajectory, *, header: bool = True) -> None:
    assert a.joint_names == b.joint_names
    assert a.time_from_start_ns.tolist() == b.time_from_start_ns.tolist()
    for f in ("positions", "velocities", "accelerations", "effort"):
        assert _same_bits(getattr(a, f), getattr(b, f)), f
    if header:
        assert a.header == b.header
        assert a == b


def test_joint_trajectory_json_round_trip(tmp_path):
    jt = _awkward_jt()
    io.save(tmp_path / "jt.json", jt)
    _check_jt_equal(io.load(tmp_path / "jt.json"), jt)
    assert io.JointTrajectory.from_dict(json.loads(json.dumps(jt.to_dict()))) == jt


def test_joint_trajectory_csv_round_trip(tmp_path):
    jt = _awkward_jt()
    io.save(str(tmp_path / "jt.csv"), jt)
    back = io.load(str(tmp_path / "jt.csv"))
    _check_jt_equal(back, jt, header=False)
    assert back.header == io.Header()  # CSV holds no header
    lines = (tmp_path / "jt.csv").read_text().splitlines()
    assert lines[0].startswith('time_from_start,base.pos,"shoulder,left.pos"')


@pytest.mark.parametrize("engine", ENGINES)
def test_sampled_trajectory_round_trips_json_and_csv(tmp_path, engine):
    traj, _ = _plan(engine, seed=3, dof=2)
    jt = io.to_joint_trajectory(traj, ["j_a", "j_b"], dt=0.013, include_knots=True)
    for name in ("s.json", "s.csv"):
        io.save(tmp_path / name, jt)
        _check_jt_equal(io.load(tmp_path / name), jt)
    first = (tmp_path / "s.csv").read_text().splitlines()[0]
    assert first == "time_from_start,j_a.pos,j_b.pos,j_a.vel,j_b.vel,j_a.acc,j_b.acc"


def test_to_dict_has_the_ros_message_layout():
    traj, _ = _plan("trig3", dof=2)
    d = io.to_joint_trajectory(traj, dt=0.5).to_dict()
    # field names of trajectory_msgs/JointTrajectory, JointTrajectoryPoint and builtin_interfaces (ROS 2)
    assert set(d) == {"header", "joint_names", "points"}
    assert set(d["header"]) == {"stamp", "frame_id"} and set(d["header"]["stamp"]) == {"sec", "nanosec"}
    assert set(d["points"][0]) == {"positions", "velocities", "accelerations", "effort", "time_from_start"}
    assert set(d["points"][0]["time_from_start"]) == {"sec", "nanosec"}
    json.dumps(d)  # plain JSON types only
    # a message written by ROS tools may leave fields out: they default to empty / zero
    m = io.JointTrajectory.from_dict({"joint_names": ["a"], "points": [{"positions": [1.5]}]})
    assert m.points[0].time_from_start == io.Duration(0, 0) and m.velocities.shape == (1, 0)


def test_empty_joint_trajectory_round_trips(tmp_path):
    jt = io.JointTrajectory(["a", "b"], [])
    for name in ("e.json", "e.csv"):
        io.save(tmp_path / name, jt)
        back = io.load(tmp_path / name)
        assert back == jt and back.positions.shape == (0, 2)


# -- Trajectory round trips -----------------------------------------------------------------------------
MODIFICATIONS = {
    "cubic": [dict(i=4, method="trig3"), dict(i=[2, 7], method="trig4"), dict(i=5, method="quintic"),
              dict(i=0, method="trig3"), dict(i=3, method="recompute"), dict(i=8, method="trig3", t_now=4.0)],
    "bspline": [dict(i=4), dict(i=6, criterion="minmax", window=3), dict(i=2, criterion="L2"),
                dict(i=5, method="three-point"), dict(i=[3, 8]), dict(i=8, t_now=3.5),
                dict(i=10, method="one-point")],
    # Theorem 1's five-point correction needs uniformly spaced knots
    "bspline-uniform": [dict(i=5, method="five-point"), dict(i=2), dict(i=6, method="five-point", t_now=0.9)],
    "trig3": [dict(i=4), dict(i=[1, 6]), dict(i=10), dict(i=8, t_now=5.0)],
    "trig4": [dict(i=3), dict(i=[5, 9]), dict(i=0), dict(i=7, t_now=5.0)],
}


def _modified(case: str):
    engine = case.split("-")[0]
    traj, q = _plan(engine, seed=29, n=10, dof=3)
    if case.endswith("uniform"):
        traj = so.plan(np.linspace(0.0, 5.0, 11), q, engine=engine)
    rng = np.random.default_rng(31)
    for kw in MODIFICATIONS[case]:
        kw = dict(kw)
        i = kw.pop("i")
        m = rng.normal(0.0, 0.2, (len(i), 3) if isinstance(i, list) else 3)
        traj = traj.modify(i, m, **kw)
    return traj, q


def _check_traj_identical(a, b) -> None:
    assert (a.engine, a.dof, a.changed_span) == (b.engine, b.dof, b.changed_span)
    assert _same_bits(a.times, b.times)
    u = np.linspace(0.0, 1.0, 23)[:-1]
    ts = np.concatenate([(a.times[:-1, None] + np.diff(a.times)[:, None] * u).ravel(), a.times])
    for nu in range(4):
        assert _same_bits(a(ts, nu), b(ts, nu)), nu
    assert _same_bits(a.positions, b.positions)
    if a.engine == "bspline":
        assert _same_bits(a.control_points, b.control_points)
    ra, rb = a.modifications, b.modifications
    assert len(ra) == len(rb)
    for x, y in zip(ra, rb):
        assert (x.knots, x.method, x.criterion, x.window, x.t_now, x.changed_span) == \
            (y.knots, y.method, y.criterion, y.window, y.t_now, y.changed_span)
        assert _same_bits(x.displacements, y.displacements)


@pytest.mark.parametrize("engine", ENGINES)
def test_planned_trajectory_json_round_trip(tmp_path, engine):
    traj, _ = _plan(engine, seed=5)
    io.save(tmp_path / "p.json", traj)
    back = io.load(tmp_path / "p.json")
    assert isinstance(back, so.Trajectory)
    _check_traj_identical(back, traj)
    assert json.loads((tmp_path / "p.json").read_text())["format"] == "splineopt/1"


@pytest.mark.parametrize("case", list(MODIFICATIONS))
def test_modified_trajectory_json_round_trip(tmp_path, case):
    traj, q = _modified(case)
    assert len(traj.modifications) == len(MODIFICATIONS[case])
    io.save(tmp_path / "m.json", traj)
    back = io.load(tmp_path / "m.json")
    _check_traj_identical(back, traj)
    # the loaded lineage goes on exactly like the original
    k = traj.n_segments - 1
    m = np.full(traj.dof, 0.05)
    _check_traj_identical(back.modify(k, m), traj.modify(k, m))


def test_edited_trajectory_file_is_detected(tmp_path):
    traj, q = _modified("bspline")
    data = io.trajectory_to_dict(traj)
    data["modifications"][1]["window"] = 2  # recorded as 3: the replay gives a different span
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(data))
    with pytest.raises(io.FileFormatError, match=r"edited\.json.*modifications\[1\].*changed_span"):
        io.load(path)


def test_trajectory_as_csv_is_refused(tmp_path):
    traj, _ = _plan("cubic")
    with pytest.raises(InputError, match=r"\.json.*to_joint_trajectory"):
        io.save(tmp_path / "t.csv", traj)


# -- ROS --------------------------------------------------------------------------------------------------
def test_to_ros_without_ros_raises_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "trajectory_msgs", None)  # importing it raises ImportError
    monkeypatch.setitem(sys.modules, "trajectory_msgs.msg", None)
    jt = io.to_joint_trajectory(_plan("cubic")[0], dt=0.5)
    with pytest.raises(io.ROSUnavailableError, match="trajectory_msgs"):
        jt.to_ros()
    with pytest.raises(ImportError):
        jt.to_ros()


def test_to_ros_fills_the_message(monkeypatch):
    class Msg:
        def __init__(self, **kw):
            self.__dict__.update(kw)

    class RosJT(Msg):
        def __init__(self):
            super().__init__(header=Msg(stamp=None, frame_id=""), joint_names=[], points=[])

    bi, tm = types.ModuleType("builtin_interfaces.msg"), types.ModuleType("trajectory_msgs.msg")
    bi.Duration, bi.Time = type("Duration", (Msg,), {}), type("Time", (Msg,), {})
    tm.JointTrajectory, tm.JointTrajectoryPoint = RosJT, type("JointTrajectoryPoint", (Msg,), {})
    for name, mod in (("builtin_interfaces", types.ModuleType("builtin_interfaces")),
                      ("builtin_interfaces.msg", bi), ("trajectory_msgs", types.ModuleType("trajectory_msgs")),
                      ("trajectory_msgs.msg", tm)):
        monkeypatch.setitem(sys.modules, name, mod)
    jt = _awkward_jt()
    msg = jt.to_ros()
    assert msg.joint_names == list(jt.joint_names) and msg.header.frame_id == "world"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (1_700_000_000, 123)
    assert len(msg.points) == len(jt.points)
    for p, q in zip(msg.points, jt.points):
        assert p.positions == q.positions.tolist() and p.effort == q.effort.tolist()
        assert (p.time_from_start.sec, p.time_from_start.nanosec) == (q.time_from_start.sec,
                                                                      q.time_from_start.nanosec)


# -- bad input ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("dt, exc, match", [
    (0.0, DomainError, "dt must be >= 1e-09"), (-0.1, DomainError, "dt"), (float("nan"), NonFiniteError, "dt"),
    (float("inf"), NonFiniteError, "dt"), (1e-10, DomainError, "nanosecond"), (1e-9, DomainError, "samples"),
])
def test_bad_dt(dt, exc, match):
    traj, _ = _plan("cubic")
    with pytest.raises(exc, match=match):
        io.to_joint_trajectory(traj, dt=dt)


@pytest.mark.parametrize("flag", ["yes", 1, None])
def test_include_knots_must_be_a_bool(flag):
    traj, _ = _plan("cubic")
    with pytest.raises(InputError, match=r"include_knots must be a bool \(True or False\), got"):
        io.to_joint_trajectory(traj, dt=0.1, include_knots=flag)
    assert io.to_joint_trajectory(traj, dt=0.1, include_knots=np.bool_(True)).points


def test_bad_joint_names():
    traj, _ = _plan("cubic", dof=3)
    with pytest.raises(ShapeError, match="3 joints, got 2 names"):
        io.to_joint_trajectory(traj, ["a", "b"])
    with pytest.raises(ShapeError, match="3 joints, got 4 names"):
        io.to_joint_trajectory(traj, types.SimpleNamespace(joint_names=("a", "b", "c", "d")))
    with pytest.raises(InputError, match="joint_names"):
        io.to_joint_trajectory(traj, "abc")
    with pytest.raises(InputError, match="joint_names"):
        io.to_joint_trajectory(traj, ["a", 2, "c"])
    with pytest.raises(InputError, match="distinct"):
        io.to_joint_trajectory(traj, ["a", "b", "a"])
    with pytest.raises(InputError, match="traj must be a splineopt.Trajectory"):
        io.to_joint_trajectory(np.zeros(3))


def test_bad_messages():
    with pytest.raises(ShapeError, match=r"points\[1\]\.velocities must have 2 entries"):
        io.JointTrajectory(["a", "b"], [io.JointTrajectoryPoint([1.0, 2.0]),
                                        io.JointTrajectoryPoint([1.0, 2.0], [1.0])])
    with pytest.raises(NonFiniteError, match="positions"):
        io.JointTrajectoryPoint([np.nan])
    with pytest.raises(InputError, match="time_from_start must be a splineopt.io.Duration"):
        io.JointTrajectoryPoint([1.0], time_from_start=1.5)
    with pytest.raises(DomainError, match="nanosec"):
        io.Duration(0, NS)
    with pytest.raises(InputError, match="sec must be an integer"):
        io.Duration(1.0, 0)
    mixed = io.JointTrajectory(["a"], [io.JointTrajectoryPoint([1.0], [2.0]), io.JointTrajectoryPoint([1.0])])
    with pytest.raises(ShapeError, match="velocities are given for some points"):
        _ = mixed.velocities


@pytest.mark.parametrize("name", ["x.yaml", "x", "x.json.gz"])
def test_unknown_suffix(tmp_path, name):
    jt = io.JointTrajectory(["a"], [])
    with pytest.raises(InputError, match=r"must end in \.json or \.csv"):
        io.save(tmp_path / name, jt)
    with pytest.raises(InputError, match=name.replace(".", r"\.")):
        io.load(tmp_path / name)


def test_save_other_objects_refused(tmp_path):
    with pytest.raises(InputError, match="obj must be"):
        io.save(tmp_path / "x.json", {"joint_names": []})


@pytest.mark.parametrize("text, match", [
    ("{not json", "not a valid JSON"),
    ('[1, 2]', "not a splineopt file"),
    ('{"joint_names": []}', "no 'format' member"),
    ('{"format": "splineopt/2", "kind": "splineopt/Trajectory"}', "'splineopt/2' is not supported"),
    ('{"format": "splineopt/1", "kind": "robot"}', "kind must be"),
    ('{"format": "splineopt/1", "kind": "trajectory_msgs/JointTrajectory", "msg": {"joint_names": ["a"], '
     '"points": [{"positions": [NaN]}]}}', "not a valid JSON"),
    ('{"format": "splineopt/1", "kind": "trajectory_msgs/JointTrajectory", "msg": {"joint_names": ["a"], '
     '"points": [{"positions": ["1.0"]}]}}', r"points\[0\]\.positions must be a list of numbers"),
    ('{"format": "splineopt/1", "kind": "trajectory_msgs/JointTrajectory", "msg": {"joint_names": ["a"], '
     '"points": [{"position": [1.0]}]}}', r"unknown field\(s\) \['position'\]"),
    ('{"format": "splineopt/1", "kind": "trajectory_msgs/JointTrajectory", "msg": {"joint_names": ["a"], '
     '"points": [{"positions": [1.0], "time_from_start": {"sec": 0, "nanosec": -1}}]}}', "nanosec"),
    ('{"format": "splineopt/1", "kind": "trajectory_msgs/JointTrajectory", "msg": {"joint_names": ["a"], '
     '"points": [{"positions": [1.0, 2.0]}]}}', "must have 1 entries"),
    ('{"format": "splineopt/1", "kind": "splineopt/Trajectory", "engine": "cubic", "times": [0, 1], '
     '"positions": [[0], [1]], "v0": [0], "vn": [0]}', r"missing field\(s\) \['modifications'\]"),
    ('{"format": "splineopt/1", "kind": "splineopt/Trajectory", "engine": "cubic", "times": [1, 0], '
     '"positions": [[0], [1]], "v0": [0], "vn": [0], "modifications": []}', "not accepted by plan"),
    ('{"format": "splineopt/1", "kind": "splineopt/Trajectory", "engine": "cubic", "times": [0, 1, 2], '
     '"positions": [[0], [1], [0]], "v0": [0], "vn": [0], "modifications": [{"knots": [1], '
     '"displacements": [[0.1]], "method": "optimal"}]}', r"modifications\[0\] cannot be replayed"),
])
def test_malformed_json(tmp_path, text, match):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(io.FileFormatError, match=match) as info:
        io.load(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, InputError)


@pytest.mark.parametrize("text, match", [
    ("", "empty file"),
    ("t,a.pos\n0.0,1.0\n", "first column must be 'time_from_start'"),
    ("time_from_start,a.position\n", r"column 2 'a\.position'"),
    ("time_from_start,a.vel,a.pos\n", "in this order"),
    ("time_from_start,a.pos,b.pos,a.vel\n", "must be the same"),
    ("time_from_start,a.pos,a.pos\n", "repeat"),
    ("time_from_start,a.pos\n0.0,1.0,2.0\n", "line 2 has 3 fields"),
    ("time_from_start,a.pos\n0.0,x\n", "line 2: positions must be numbers"),
    ("time_from_start,a.pos\n0.0,nan\n", "must be finite"),
    ("time_from_start,a.pos\nsoon,1.0\n", "time_from_start must be a decimal number"),
    ("time_from_start,a.pos\n1e12,1.0\n", "does not fit"),
])
def test_malformed_csv(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(io.FileFormatError, match=match) as info:
        io.load(path)
    assert str(path) in str(info.value)
