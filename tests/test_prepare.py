"""Planner.prepare / add_obstacle / remove_obstacle and the certificates a Planner keeps between calls:
a prepared planner answers the same events as a cold one, certified, and never reuses a proof that a
moved obstacle or another trajectory invalidates.  Oracle: dense clearance on fresh scenes."""

from __future__ import annotations

import numpy as np
import pytest

import splineopt as so
from splineopt.demo import avoid as demo_avoid

MARGIN = 0.02


def _ball(robot, traj, t, name, lift=0.0):
    """A 5 cm ball at the tool at time ``t`` [s] (raised by ``lift`` [m]: off the planar arm's plane)."""
    H = np.eye(4)
    H[:3, 3] = robot.fk(traj(t))["tool"][:3, 3] + [0.0, 0.0, lift]
    return so.Obstacle.sphere(0.05, pose=H, name=name)


T_HIT = 4.0  # [s]: the tool passes here mid-motion (the demo's own obstacle stands there too)


def _dense_min(robot, traj, obstacles, t0, t1):
    """Oracle: clearance on a fresh scene of fresh copies of ``obstacles`` at 2001 samples."""
    fresh = so.Scene([so.Obstacle.sphere(0.05, pose=o.pose(), name=o.name) for o in obstacles])
    ts = np.linspace(t0, t1, 2001)
    return min(so.clearance(robot, fresh, np.clip(q, robot.lower, robot.upper)) for q in traj(ts))


@pytest.fixture(scope="module")
def setup():
    st = demo_avoid.setup("planar4")
    return st.robot, st.trajectory


def test_prepared_and_cold_planners_answer_the_same_event(setup):
    robot, traj = setup
    far = _ball(robot, traj, T_HIT, "far", lift=1.0)
    planner = so.Planner(robot, [far], margin=MARGIN)
    prep = planner.prepare(traj, t_now=1.0)
    assert prep["certified"] == ["far", "self"] and not prep["uncertified"] and prep["compute_time"] > 0
    hit = _ball(robot, traj, T_HIT, "hit")
    planner.add_obstacle(hit)
    warm = planner.avoid(traj, t_now=1.0)
    cold = so.Planner(robot, [far, hit], margin=MARGIN).avoid(traj, t_now=1.0)
    for res in (warm, cold):
        assert res.status is so.Status.MODIFIED and res.certified, res.reason
        assert _dense_min(robot, res.trajectory, [far, hit], 1.0, 10.0) >= MARGIN - 1e-9
    # the prepared planner's first check looked at the new obstacle only, without the self pairs
    assert warm.report.min_self_clearance == float("inf")
    assert cold.report.min_self_clearance < float("inf")


def test_prepare_sets_up_the_qp_workspaces_the_event_solves_in(setup):
    """prepare() sets up the QP solver's workspace for every knot-set size avoid() tries (and the band sizes
    on a densely knotted trajectory); the event
    after it then updates them (no set-up inside the timed call) and moves the knots a planner without them
    moves."""
    from splineopt.planner.bands import BAND_MIN_KNOTS, BAND_PAD, BAND_PROFILES
    from splineopt.planner.qp import OSQPBackend

    robot, traj = setup
    planner = so.Planner(robot, [], margin=MARGIN, qp=OSQPBackend())
    planner.prepare(traj, t_now=1.0)
    sizes = {traj.dof * k for k in range(1, planner.max_knots + 1)}
    assert np.diff(traj.times).min() * (BAND_MIN_KNOTS - 1) > 2 * BAND_PAD  # sparse: no band workspace
    assert set(planner._qp._spaces) == sizes and planner._qp.setups == len(sizes)
    hit = _ball(robot, traj, T_HIT, "hit")
    planner.add_obstacle(hit)
    warm = planner.avoid(traj, t_now=1.0)
    assert warm.status is so.Status.MODIFIED and warm.iterations >= 1
    assert planner._qp.setups == len(sizes)  # every QP of the event fitted a reserved workspace
    ts = np.linspace(0.0, 10.0, 101)  # knots every 0.1 s: bands
    dense = so.plan(ts, traj(ts), engine="bspline")
    banded = so.Planner(robot, [], margin=MARGIN, qp=OSQPBackend())
    banded.prepare(dense, t_now=1.0)
    assert set(banded._qp._spaces) == sizes | {dense.dof * nb for nb in BAND_PROFILES}
    cold = so.Planner(robot, [hit], margin=MARGIN).avoid(traj, t_now=1.0)
    # the same knots moved (by displacements a few per cent apart: OSQP's tolerance, from other starts)
    assert cold.status is so.Status.MODIFIED and cold.affected_knots == warm.affected_knots
    assert warm.certified and cold.certified

def test_the_default_solver_reserves_nothing_and_falls_back_on_first_use(setup):
    """The default active-set backend sets up no OSQP workspace in prepare(); a problem it hands to OSQP
    sets one up then (and is solved)."""
    from splineopt.planner.qp import ActiveSetBackend

    robot, traj = setup
    planner = so.Planner(robot, [], margin=MARGIN)
    assert isinstance(planner._qp, ActiveSetBackend)
    planner.prepare(traj, t_now=1.0)
    assert planner._qp.setups == 0 and not planner._qp._spaces
    P, q = np.eye(3) * [1.0, 0.0, 0.0], np.array([0.0, -1.0, 0.0])  # semidefinite: the kernel hands it on
    A = np.eye(3)
    status, x = planner._qp.solve(P, q, A, -np.ones(3), np.ones(3))
    assert planner._qp.setups == 1 and x is not None and abs(x[1] - 1.0) < 1e-4


def test_a_moved_obstacle_is_checked_anew(setup):
    robot, traj = setup
    ball = _ball(robot, traj, T_HIT, "ball", lift=1.0)
    planner = so.Planner(robot, [ball], margin=MARGIN)
    assert planner.prepare(traj, t_now=1.0)["certified"] == ["ball", "self"]
    assert planner.avoid(traj, t_now=1.0).status is so.Status.CLEAR
    planner.move_obstacle("ball", _ball(robot, traj, T_HIT, "x").pose())  # onto the path: version bumped
    res = planner.avoid(traj, t_now=1.0)
    assert res.status is not so.Status.CLEAR
    assert not res.certified or _dense_min(robot, res.trajectory, [ball], 1.0, 10.0) >= MARGIN - 1e-9


def test_the_returned_trajectory_keeps_its_certificate_and_removal_clears(setup):
    robot, traj = setup
    hit = _ball(robot, traj, T_HIT, "hit")
    planner = so.Planner(robot, [hit], margin=MARGIN)
    res = planner.avoid(traj, t_now=1.0)
    assert res.status is so.Status.MODIFIED
    again = planner.avoid(res.trajectory, t_now=2.0)  # a later t_now on the certified result
    assert again.status is so.Status.CLEAR and again.report.samples == 0
    other = so.Planner(robot, [hit], margin=MARGIN).avoid(res.trajectory, t_now=2.0)  # and a cold planner agrees
    assert other.status is so.Status.CLEAR and other.report.samples > 0
    planner.remove_obstacle("hit")
    assert planner.avoid(traj, t_now=1.0).status is so.Status.CLEAR
    with pytest.raises(so.InputError, match="name must be one of"):
        planner.remove_obstacle("hit")


def test_certificates_are_bounded_and_weak(setup):
    robot, traj = setup
    planner = so.Planner(robot, [], margin=MARGIN)
    planner.certificates.maxsize = 3
    trajs = [traj.modify(3, np.full(traj.dof, 1e-3 * k)) for k in range(1, 6)]
    for tr in trajs:
        planner.prepare(tr)
    assert len(planner.certificates) == 3
    key = planner.certificates.self_key(0.0, planner.time_tol)
    assert planner.certificates.covered(trajs[0], key, 0.0, 1.0) is None  # dropped (least recently used)
    assert planner.certificates.covered(trajs[-1], key, 0.0, 1.0) is not None


def test_prepare_on_a_returned_trajectory_rebuilds_only_the_changed_span(setup):
    """The swept spheres of a trajectory avoid() returned are those of its input with the changed span built
    anew: placements counted (no timing); the rebuilt intervals are exactly the fresh ones there, and a second
    event on the returned trajectory is answered with them, certified."""
    from splineopt.geometry.hierarchy import SweptSpheres

    robot, traj = setup
    planner = so.Planner(robot, [], margin=MARGIN)
    planner.prepare(traj, t_now=1.0)
    planner.add_obstacle(_ball(robot, traj, T_HIT, "hit"))
    res = planner.avoid(traj, t_now=1.0)
    assert res.status is so.Status.MODIFIED and res.certified
    n_grid = planner.certificates.swept(traj)[0].mid.size
    before = robot.placements
    out = planner.prepare(res.trajectory, t_now=1.0)
    placed = robot.placements - before
    sw, span = planner.certificates.swept(res.trajectory)
    assert span is None and sw.built_on(res.trajectory)
    a, b = res.changed_span
    rebuilt = sw.intervals(a, b).size
    assert rebuilt < n_grid
    assert placed <= rebuilt + 5  # the rebuilt intervals only (and no check: the certificates cover it)
    assert out["certified"] == ["hit", "self"]
    fresh = SweptSpheres(res.trajectory, robot, (1.0, float(traj.times[-1])))
    assert np.allclose(sw.centres, fresh.centres, atol=1e-12) and np.allclose(sw.radius, fresh.radius, atol=1e-12)
    # a second obstacle on the returned trajectory: its first check proves the far intervals with the kept
    # spheres (fewer evaluations than a cold planner's, which has none); whatever is certified holds
    late = _ball(robot, res.trajectory, 8.0, "late")
    planner.add_obstacle(late)
    res2 = planner.avoid(res.trajectory, t_now=2.0)
    cold = so.Planner(robot, [late], margin=MARGIN, self_collision=False).avoid(res.trajectory, t_now=2.0)
    assert res2.report.conflicts and res2.report.evaluations < cold.report.evaluations
    for r in (res2, cold):
        if r.certified:
            assert _dense_min(robot, r.trajectory, list(planner.scene.obstacles), 2.0, 10.0) >= MARGIN - 1e-9


def test_the_probe_skips_only_times_the_swept_spheres_prove_clear(setup):
    """The planner's probe with the swept spheres of the trajectory finds exactly the violating times of
    the plain probe, while sampling fewer times (the ones whose grid interval is proved clear are skipped)."""
    robot, traj = setup
    planner = so.Planner(robot, [], margin=MARGIN)
    planner.prepare(traj, t_now=1.0)
    planner.add_obstacle(_ball(robot, traj, T_HIT, "hit"))
    kept = planner.certificates.swept(traj)
    assert kept is not None and kept[1] is None
    swept = kept[0]
    assert swept.built_on(traj)
    ts = np.linspace(1.0, 9.0, 161)
    plain = planner._probe(traj, ts)
    fast = planner._probe(traj, ts, swept)
    assert plain and fast == plain  # the ball is hit: violations exist, found at the same times
    skipped = planner._proved_clear(swept, ts)
    assert 0 < skipped.sum() < ts.size
    assert not set(ts[skipped].tolist()) & set(plain)
    # a trajectory the spheres were not built on: no time is skipped
    other = traj.modify(3, np.full(traj.dof, 0.01))
    assert planner._probe(other, ts, swept) == planner._probe(other, ts)


@pytest.mark.parametrize("name", ["planar4", "arm7"])
def test_the_compiled_probe_answers_as_the_plain_one(name):
    """Sweep.violates (the probe's compiled sphere bounds, then exact distances) says what
    Planner._violated_at says -- margin to the obstacles, self margin between the links -- at random
    configurations near a box and a ball, static and moving, with the self pairs on and off; both answers
    occur."""
    import splineopt.models as models
    from splineopt.geometry.proximity import engine_for
    from splineopt.geometry.sweep import Sweep

    robot = models.robot(name)
    rng = np.random.default_rng(17)
    seen = set()
    for trial in range(6):
        qs = rng.uniform(robot.lower, robot.upper, (40, robot.dof))
        tip = robot.fk(qs[0])["tool" if "tool" in robot.fk(qs[0]) else robot.collision_links[-1]][:3, 3]
        H = np.eye(4)
        H[:3, 3] = tip + rng.normal(0, 0.05, 3)
        moving = so.Obstacle.sphere(0.06, pose=lambda t, H=H: H + np.pad(np.full((3, 1), 0.05 * t), ((0, 1), (3, 0))),
                                    max_speed=0.1, name="ball")
        box = so.Obstacle.box([0.1, 0.2, 0.1], pose=H, name="box")
        planner = so.Planner(robot, [box, moving] if trial % 2 else [box], margin=0.03,
                             self_collision=bool(trial % 3), self_margin=0.01)
        sw = Sweep(cases_traj(robot), robot, planner.scene, engine_for(robot, planner.scene), planner.margin, 1e-3,
                   self_collision=planner.self_collision, self_margin=planner.self_margin)
        for q in qs:
            t = float(rng.uniform(0.0, 2.0))
            got = sw.violates(q, t)
            assert got is not None
            assert got == planner._violated_at(q, t), (name, trial)
            seen.add(got)
    assert seen == {True, False}


def cases_traj(robot):
    return so.plan([0.0, 1.0, 2.0], np.zeros((3, robot.dof)), engine="bspline")


def test_add_obstacle_sets_up_the_new_scene_and_changes_no_answer(setup, monkeypatch):
    """After prepare(), add_obstacle() builds the new scene's distance engine and compiled arrays (and those of
    the new obstacle's sub-scene when others are there); the event then answers exactly as a planner whose
    scene changes set nothing up."""
    import splineopt.planner.scene_keeping as keeping

    robot, traj = setup
    far = _ball(robot, traj, T_HIT, "far", lift=1.0)

    def event(set_up: bool):
        planner = so.Planner(robot, [far], margin=MARGIN)
        planner.prepare(traj, t_now=1.0)
        if not set_up:
            monkeypatch.setattr(keeping, "set_up", lambda *a: True)
        hit = _ball(robot, traj, T_HIT, "hit")
        planner.add_obstacle(hit)
        monkeypatch.undo()
        built = [sc._cache.get(robot) for sc in (planner.scene, planner._subscene([hit]))]
        return planner, built, planner.avoid(traj, t_now=1.0)

    planner, built, with_set_up = event(True)
    assert all(eng is not None for eng in built)  # the scene's and the sub-scene's engines, built before avoid()
    arrays = built[0]._sweep_arrays
    assert arrays.get(("packed", "obstacles")) is not None and arrays.get("link_rows")
    _, built_not, without = event(False)
    assert all(eng is None for eng in built_not)
    assert with_set_up.status is without.status is so.Status.MODIFIED and with_set_up.certified
    assert with_set_up.modified_knots == without.modified_knots
    ts = np.linspace(1.0, 10.0, 501)
    assert np.array_equal(with_set_up.trajectory(ts), without.trajectory(ts))
    assert with_set_up.min_clearance == without.min_clearance


def test_scene_changes_before_any_trajectory_set_nothing_up(setup):
    robot, traj = setup
    planner = so.Planner(robot, [], margin=MARGIN)
    planner.add_obstacle(_ball(robot, traj, T_HIT, "hit"))
    assert planner.scene._cache.get(robot) is None
    planner.avoid(traj, t_now=1.0)  # now the planner has seen a trajectory: the next change sets up
    planner.move_obstacle("hit", np.eye(4))
    planner.set_scene([_ball(robot, traj, T_HIT, "other")])
    assert planner.scene._cache.get(robot) is not None
