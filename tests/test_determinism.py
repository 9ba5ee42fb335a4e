"""Determinism and concurrency.

The same inputs give bit-identical outputs across runs: planning, modification, the collision check and
avoid(), each rebuilt from scratch (fresh robot, scene and trajectory objects) for the second run.  Two
:class:`splineopt.planner.Planner` s, each with its own Robot and Scene (the documented requirement), run
a sequence of calls in two threads at the same time and give exactly what the same sequences give when run
one after the other.
"""

from __future__ import annotations

import sys
import threading

import numpy as np
import pytest

import splineopt as so
from splineopt.demo import avoid as demo_avoid
from splineopt.planner import Planner, avoid

MARGIN = 0.02
#: obstacle offsets [m] applied between the calls of a Planner sequence (move_obstacle)
MOVES = (np.zeros(3), np.array([0.0, 0.0, 0.01]), np.array([0.01, 0.0, 0.0]), np.array([0.0, -0.01, 0.005]))


def _ts(traj, n=1501):
    return np.linspace(float(traj.times[0]), float(traj.times[-1]), n)


def _traj_fingerprint(traj) -> list[np.ndarray]:
    ts = _ts(traj)
    return [traj(ts, nu) for nu in range(4)] + [np.array(traj.positions)]


def _same_arrays(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def _result_fingerprint(res) -> tuple:
    return (res.status, res.modified_knots, res.displacements.tobytes(), res.displacements.shape,
            res.min_clearance, res.certified, res.iterations, res.reason, res.changed_span, res.affected_knots,
            [a.tobytes() for a in _traj_fingerprint(res.trajectory)])


def _report_fingerprint(rep) -> tuple:
    conflicts = tuple((c.t_start, c.t_end, c.link, c.obstacle, c.min_distance, tuple(c.knots), c.depth_known,
                       c.t_min) for c in rep.conflicts)
    return (rep.certified, rep.min_clearance, rep.min_clearance_time, conflicts, rep.uncovered, rep.samples,
            rep.evaluations, rep.queries, rep.outside_limits, rep.reason, rep.sample_times.tobytes(),
            rep.sample_clearances.tobytes())


# -- runs -----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", so.ENGINES)
def test_plan_is_bit_identical(engine):
    def run():
        rng = np.random.default_rng(11)
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.6, 1.4, 12))])
        q = rng.normal(0.0, 1.0, (13, 3))
        return so.plan(t, q, engine=engine)

    _same_arrays(_traj_fingerprint(run()), _traj_fingerprint(run()))


@pytest.mark.parametrize("engine, method", [(e, m) for e in so.ENGINES for m in so.METHODS[e] if m != "five-point"])
def test_modify_is_bit_identical(engine, method):
    def run():
        rng = np.random.default_rng(12)
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.6, 1.4, 12))])
        q = rng.normal(0.0, 1.0, (13, 3))
        traj = so.plan(t, q, engine=engine)
        new = traj.modify(6, rng.normal(0.0, 0.2, 3), method=method)
        return new.modify([4, 8], rng.normal(0.0, 0.2, (2, 3)), method=method)

    a, b = run(), run()
    assert a.changed_span == b.changed_span
    _same_arrays(_traj_fingerprint(a), _traj_fingerprint(b))


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_check_is_bit_identical(name):
    def run():
        st = demo_avoid.setup(name)
        return so.check(st.trajectory, st.robot, st.scene, margin=MARGIN)

    a, b = run(), run()
    assert not a.certified and a.conflicts  # a scene with something to find
    assert _report_fingerprint(a) == _report_fingerprint(b)


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_avoid_is_bit_identical(name):
    def run():
        st = demo_avoid.setup(name)
        return avoid(st.trajectory, st.robot, st.scene, margin=MARGIN, t_now=st.spec.t_now)

    a, b = run(), run()
    assert a.status is so.Status.MODIFIED
    assert _result_fingerprint(a) == _result_fingerprint(b)


def test_avoid_on_the_same_objects_twice_is_bit_identical():
    """Caches kept by the robot, scene, proximity engine and trajectory lineage change nothing."""
    st = demo_avoid.setup("arm7")
    a = avoid(st.trajectory, st.robot, st.scene, margin=MARGIN, t_now=st.spec.t_now)
    b = avoid(st.trajectory, st.robot, st.scene, margin=MARGIN, t_now=st.spec.t_now)
    assert _result_fingerprint(a) == _result_fingerprint(b)


# -- Planner sequences and threads ---------------------------------------------------------------------
def _sequence(name: str, traj=None, barrier: threading.Barrier | None = None) -> list[tuple]:
    """A Planner on its own Robot and Scene: one avoid() per obstacle offset in MOVES."""
    st = demo_avoid.setup(name)
    traj = st.trajectory if traj is None else traj
    planner = Planner(st.robot, st.scene, margin=MARGIN)
    out = []
    if barrier is not None:
        barrier.wait()
    for dx in MOVES:
        H = np.eye(4)
        H[:3, 3] = st.centre + dx
        planner.move_obstacle(st.obstacle.name, H)
        res = planner.avoid(traj, t_now=st.spec.t_now)
        out.append(_result_fingerprint(res))
    return out


def test_planner_sequence_is_bit_identical():
    a, b = _sequence("arm7"), _sequence("arm7")
    assert [r[0] for r in a].count(so.Status.MODIFIED) >= 2
    assert a == b


def _threaded(names: list[str], shared_traj: dict | None = None) -> list[list[tuple]]:
    results: list = [None] * len(names)
    errors: list = []
    barrier = threading.Barrier(len(names))

    def work(i: int, name: str) -> None:
        try:
            traj = None if shared_traj is None else shared_traj[name]
            results[i] = _sequence(name, traj, barrier)
        except BaseException as exc:  # reported below, with the thread's traceback
            errors.append(exc)
            barrier.abort()

    old = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)  # interleave the threads as finely as Python allows
    try:
        threads = [threading.Thread(target=work, args=(i, n)) for i, n in enumerate(names)]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=120.0)
    finally:
        sys.setswitchinterval(old)
    assert not errors, errors
    assert all(r is not None for r in results)
    return results


@pytest.mark.parametrize("names", [["arm7", "arm7"], ["arm7", "planar4"]])
def test_two_planners_in_two_threads(names):
    sequential = [_sequence(n) for n in names]
    concurrent = _threaded(names)
    for s, c in zip(sequential, concurrent):
        assert s == c


def test_two_threads_sharing_one_input_trajectory():
    """A Trajectory is an immutable value: two threads may plan from the same one (its lazily filled
    caches -- correction weights, positions, knot list -- must not be corrupted by the race)."""
    st = demo_avoid.setup("arm7")
    shared = {"arm7": st.trajectory}
    sequential = _sequence("arm7", demo_avoid.setup("arm7").trajectory)
    concurrent = _threaded(["arm7", "arm7"], shared)
    assert concurrent[0] == sequential
    assert concurrent[1] == sequential
