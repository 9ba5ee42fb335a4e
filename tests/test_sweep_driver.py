"""The compiled sweep driver (splineopt.geometry._sweep_driver, used by Sweep.run through
splineopt.geometry.compiled_sweep): its forward kinematics against pinocchio, and whole checks against the
sample-by-sample Python loop (USE_DRIVER off) as the oracle -- the same samples, verdicts, conflicts and
clearances, under budgets, sample caps, moving obstacles and non-finite poses."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from _oracles import touching_box_pose
from test_robot import random_q

import splineopt as so
import splineopt.geometry.compiled_sweep as compiled_sweep
import splineopt.geometry.config_radii as config_radii
import splineopt.models as models
from splineopt.geometry.motion import ConstantVelocity
from splineopt.geometry.proximity import engine_for
from splineopt.geometry.sweep import Sweep

numba = pytest.importorskip("numba")
pin = pytest.importorskip("pinocchio")


@pytest.fixture(autouse=True)
def _driver_on():
    assert config_radii.warm()
    compiled_sweep.USE_DRIVER = True
    yield
    compiled_sweep.USE_DRIVER = True


def _driver_samples():
    """A counter of the samples the compiled driver takes (patches the kernel the sweep calls)."""
    from splineopt.geometry import _sweep_driver as drv

    count = {"n": 0, "depth": 0, "inside": 0, "closed": 0, "handed": 0}
    kernel = drv.drive_kernel

    def counted(st, *args):
        before = float(st[drv.SAMPLES])
        inside = bool(args[10][:, drv.OPEN].any())  # the open conflicts it was given (oc)
        code = kernel(st, *args)
        closed = int(st[drv.N_CC])  # the conflicts it closed itself
        inside = inside or closed > 0 or bool(args[10][:, drv.OPEN].any())  # ... or opened
        count["n"] += int(float(st[drv.SAMPLES]) - before)
        count["depth"] += code == drv.NEED_DEPTH
        count["inside"] += int(float(st[drv.SAMPLES]) - before) if inside else 0
        count["closed"] += closed
        count["handed"] += code == drv.SAMPLED
        return code

    return drv, kernel, counted, count


def test_fk_kernel_gives_pinocchios_static_regressor_for_every_joint_kind():
    """A tree of every supported joint kind (revolute about x, y, z and a tilted axis, continuous, prismatic
    along x, y, z and a tilted axis) with random joint placements: the kernel's placements equal pinocchio's
    static regressor of the 1 kg kinematic model to 1e-13 at random configurations."""
    from splineopt.geometry._sweep_driver import JOINT_KINDS, fk_kernel

    rng = np.random.default_rng(11)
    model = pin.Model()
    kinds = [pin.JointModelRX(), pin.JointModelRY(), pin.JointModelRZ(),
             pin.JointModelRevoluteUnaligned(*(np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5]))),
             pin.JointModelRUBZ(), pin.JointModelPX(), pin.JointModelPY(), pin.JointModelPZ(),
             pin.JointModelPrismaticUnaligned(*(np.array([0.3, 0.4, -1.0]) / np.linalg.norm([0.3, 0.4, -1.0])))]
    parent = 0
    for i, jm in enumerate(kinds):
        place = pin.SE3(pin.exp3(rng.normal(size=3)), rng.normal(size=3))
        jid = model.addJoint(parent if i != 5 else 2, jm, place, f"j{i}")  # joint 5 branches off joint 2
        model.appendBodyToJoint(jid, pin.Inertia.Zero(), pin.SE3.Identity())
        parent = jid
    kin = pin.Model(model)
    for i in range(len(kin.inertias)):
        kin.inertias[i] = pin.Inertia.Zero()
    kin.inertias[1] = pin.Inertia(1.0, np.zeros(3), np.eye(3))
    data = kin.createData()
    nj = model.njoints
    par = np.array([0] + [int(model.parents[j]) for j in range(1, nj)], np.int64)
    kind = np.array([0] + [JOINT_KINDS[model.joints[j].shortname()] for j in range(1, nj)], np.int64)
    vidx = np.array([0] + [model.joints[j].idx_v for j in range(1, nj)], np.int64)
    place = np.stack([np.eye(4)] + [model.jointPlacements[j].homogeneous for j in range(1, nj)])
    axis = np.zeros((nj, 3))
    for j, jm in zip((4, 9), kinds[3::5]):  # the two tilted axes, as built
        axis[j] = jm.axis
    oMi, G = np.zeros((nj, 4, 4)), np.zeros((3, 4 * (nj - 1)))
    for _ in range(20):
        v = rng.uniform(-3.0, 3.0, model.nv)
        qp = pin.neutral(model)
        for j in range(1, nj):
            jm = model.joints[j]
            if jm.nq == 2:
                qp[jm.idx_q], qp[jm.idx_q + 1] = math.cos(v[jm.idx_v]), math.sin(v[jm.idx_v])
            else:
                qp[jm.idx_q] = v[jm.idx_v]
        ref = pin.computeStaticRegressor(kin, data, qp)
        fk_kernel(v, par, kind, vidx, place, axis, oMi, G)
        assert np.allclose(G, ref, rtol=0.0, atol=1e-13), np.abs(G - ref).max()
        # a mutation: another angle on one joint is seen
        v[3] += 1e-6
        fk_kernel(v, par, kind, vidx, place, axis, oMi, G)
        assert not np.allclose(G, ref, rtol=0.0, atol=1e-9)


def _arm_case(rng, robot, n=6, moving=False, shape="box"):
    """A random motion and a scene maker: a box or sphere near the arm's reach, static (``moving`` False),
    moving by a pose function (True) or by a declared ConstantVelocity motion that also turns
    (``"declared"``)."""
    times = np.linspace(0.0, 4.0, n)
    qs = np.array([random_q(robot, rng) * 0.6 for _ in range(n)])
    traj = so.plan(times, qs)
    ts = np.linspace(0.0, 4.0, 41)
    # an obstacle near the reach of the arm at one time of the motion, so some checks conflict
    t_hit = float(rng.uniform(0.5, 3.5))
    robot.place(np.asarray(traj(t_hit), float))
    tip = np.asarray(robot.data.oMf[robot.element_frames[-1]].translation)
    centre = tip + rng.normal(size=3) * float(rng.uniform(0.05, 0.3))
    v = rng.normal(size=3) * 0.3
    del ts

    def pose(t):
        H = np.eye(4)
        H[:3, 3] = centre + v * (t - t_hit)
        return H

    w = rng.normal(size=3) * 0.8
    R0 = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    R0 *= np.sign(np.linalg.det(R0))

    def make():
        if moving == "declared":
            H0 = np.eye(4)
            H0[:3, :3], H0[:3, 3] = R0, centre
            kw = dict(pose=ConstantVelocity(H0, v, angular_velocity=w, t0=t_hit))
        elif moving:
            kw = dict(pose=pose, max_speed=float(np.linalg.norm(v)) + 1e-9)
        else:
            H = np.eye(4)
            H[:3, 3] = centre
            kw = dict(pose=H)
        if shape == "sphere":
            return so.Scene([so.Obstacle.sphere(0.06, name="ball", **kw)])
        return so.Scene([so.Obstacle.box([0.12, 0.08, 0.1], name="box", **kw)])

    return traj, make


def _both(traj, robot, make, **kw):
    """check() with the driver (counting its samples) and without it, each on a fresh scene."""
    drv, kernel, counted, count = _driver_samples()
    drv.drive_kernel = counted
    try:
        new = so.check(traj, robot, make(), **kw)
    finally:
        drv.drive_kernel = kernel
    compiled_sweep.USE_DRIVER = False
    try:
        old = so.check(traj, robot, make(), **kw)
    finally:
        compiled_sweep.USE_DRIVER = True
    _both.last = count
    return new, old, count["n"]


def _assert_same(new, old, label, atol=1e-6):
    """The same report to rounding: the driver's kinematics and pinocchio's differ in the last bits, and a
    bisected conflict end passes such differences on to the later samples (``atol`` [s] / [m]: 1e-3 of the
    time tolerance)."""
    assert new.certified == old.certified, (label, new.reason, old.reason)
    assert new.samples == old.samples, (label, new.samples, old.samples)
    assert np.allclose(new.sample_times, old.sample_times, rtol=0.0, atol=atol), label
    assert np.allclose(new.sample_clearances, old.sample_clearances, rtol=0.0, atol=atol), label
    assert sorted((c.kind, c.link, c.obstacle) for c in new.conflicts) == \
        sorted((c.kind, c.link, c.obstacle) for c in old.conflicts), label
    for a, b in zip(sorted(new.conflicts, key=lambda c: (c.t_start, c.link)),
                    sorted(old.conflicts, key=lambda c: (c.t_start, c.link))):
        assert abs(a.t_start - b.t_start) <= atol and abs(a.t_end - b.t_end) <= atol, label
        assert abs(a.min_distance - b.min_distance) <= atol, label
    assert abs(new.min_clearance - old.min_clearance) <= atol, label
    assert new.min_self_clearance == pytest.approx(old.min_self_clearance, abs=atol), label
    assert len(new.uncovered) == len(old.uncovered), label
    assert new.evaluations == old.evaluations, label
    assert new.outside_limits == pytest.approx(old.outside_limits, abs=atol), label


@pytest.mark.parametrize("name", ["arm7", "planar4"])
@pytest.mark.parametrize("moving", [False, True, "declared"])
def test_driver_takes_the_python_loops_samples_and_verdicts(name, moving):
    """Random motions against a box or a sphere near the arm (static, moving by a pose function, or a declared
    ConstantVelocity motion that turns too, which the driver places itself), with and without the self
    pairs, margins 0-40 mm: the driver's checks give the Python loop's samples (times and clearances to
    1e-6, see _assert_same), verdicts, conflicts, uncovered stretches and evaluations; the driver took most
    samples, measured overlapping pairs (the compiled EPA) and walked inside open conflicts, and both verdicts
    occur."""
    robot = models.robot(name)
    rng = np.random.default_rng({"arm7": 101, "planar4": 202}[name] + {False: 0, True: 1, "declared": 2}[moving])
    verdicts, driven, total, inside, deepest = set(), 0, 0, 0, math.inf
    for trial in range(10):
        traj, make = _arm_case(rng, robot, moving=moving, shape="sphere" if trial % 3 == 0 else "box")
        kw = dict(margin=float(rng.uniform(0.0, 0.04)), self_collision=bool(trial % 2),
                  self_margin=float(rng.uniform(0.0, 0.01)))
        if trial % 4 == 3:
            kw["t_span"] = (0.7, 3.1)
        new, old, n = _both(traj, robot, make, **kw)
        _assert_same(new, old, (name, moving, trial))
        driven += n
        total += new.samples
        inside += _both.last["inside"]
        deepest = min(deepest, new.min_clearance)
        verdicts.add(new.certified)
    assert verdicts == {True, False}
    assert driven > 0.3 * total, (driven, total)
    # the driver measured overlapping pairs and took samples inside open conflicts
    assert deepest < 0.0 and inside > 0, (deepest, inside)


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_driver_walks_conflicts_in_strides_with_distance_only_pairs_as_the_python_loop(name):
    """With a conflict stride (the planner's checks take one), the driver measures the pairs of a sample after a
    violation for their distance only where the stride replaces the step, and in the bisection samples of
    conflict ends (compiled_sweep.LAZY_CONFLICT_SAMPLES): its reports equal those of the driver certifying every
    pair and those of the Python loop -- samples, clearances, conflicts and their ends, evaluations -- over
    static and moving obstacles, and it took samples inside open conflicts and closed conflicts itself."""
    robot = models.robot(name)
    rng = np.random.default_rng({"arm7": 303, "planar4": 404}[name])
    inside, closed, conflicted = 0, 0, 0
    for trial in range(8):
        traj, make = _arm_case(rng, robot, moving=(False, "declared", True)[trial % 3],
                               shape="sphere" if trial % 2 else "box")
        kw = dict(margin=float(rng.uniform(0.01, 0.04)), conflict_step=float(rng.uniform(0.02, 0.12)),
                  time_tol=float(rng.uniform(0.002, 0.01)))
        new, old, _ = _both(traj, robot, make, **kw)
        _assert_same(new, old, (name, trial, "python"))
        inside += _both.last["inside"]
        closed += _both.last["closed"]
        compiled_sweep.LAZY_CONFLICT_SAMPLES = False
        try:
            full = so.check(traj, robot, make(), **kw)
        finally:
            compiled_sweep.LAZY_CONFLICT_SAMPLES = True
        _assert_same(new, full, (name, trial, "certified"))
        conflicted += bool(new.conflicts)
    assert conflicted >= 3 and inside > 10 and closed > 0, (conflicted, inside, closed)


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_driver_asks_coal_where_hulls_touch(name):
    """A robot at rest and a box whose face passes through a vertex of a link's hull (the hulls touch: GJK
    cannot tell a direction, EPA has no tetrahedron): the driver asks coal at every sample (NEED_DEPTH) and
    gives the Python loop's report."""
    robot = models.robot(name)
    q = np.clip(np.linspace(-0.5, 0.6, robot.dof), robot.lower, robot.upper)
    e = len(robot.elements) - 1
    H = touching_box_pose(robot, q, e)
    traj = so.plan([0.0, 1.0, 2.0], np.tile(q, (3, 1)))

    def make():
        return so.Scene([so.Obstacle.box([0.1, 0.02, 0.02], pose=H, name="box")])

    new, old, n = _both(traj, robot, make, margin=0.01, self_collision=False)
    _assert_same(new, old, name)
    assert not new.certified and new.min_clearance <= 1e-9
    assert _both.last["depth"] > 0 and n > 0


def test_driver_honours_time_budgets_and_sample_caps():
    """A tiny budget: not certified, budget_exceeded, back within the budget plus a few samples.  A sample
    cap: the Python loop's capped report (the same samples and reason) with the driver on."""
    robot = models.robot("arm7")
    rng = np.random.default_rng(5)
    traj, make = _arm_case(rng, robot, n=12)
    far = so.Scene([so.Obstacle.box([0.1, 0.1, 0.1], pose=np.array([[1, 0, 0, 4.0], [0, 1, 0, 0],
                                                                      [0, 0, 1, 0], [0, 0, 0, 1.0]]))])
    full = so.check(traj, robot, far, margin=0.01)
    assert full.certified and full.samples > 20
    for budget in (1e-5, 2e-4):
        t = time.perf_counter()
        rep = so.check(traj, robot, far, margin=0.01, time_budget=budget)
        took = time.perf_counter() - t
        assert not rep.certified and rep.budget_exceeded and not rep.complete
        assert took < budget + 0.01, took
    for cap in (3, 7, full.samples - 1):
        new, old, _ = _both(traj, robot, lambda: far, margin=0.01, max_samples=cap)
        assert not new.certified and "max_samples" in new.reason
        _assert_same(new, old, cap)
        assert new.samples <= cap


def test_moving_obstacle_is_asked_its_pose_at_every_sample_of_the_driver():
    """The driver asks a moving obstacle its pose at each sample time (never an interpolation): every sample
    time of a check is among the times the pose function was called with."""
    robot = models.robot("arm7")
    rng = np.random.default_rng(8)
    traj, _ = _arm_case(rng, robot)
    asked = []

    def pose(t):
        asked.append(float(t))
        H = np.eye(4)
        H[:3, 3] = [0.4 + 0.1 * t, 0.2, 0.5]
        return H

    scene = so.Scene([so.Obstacle.sphere(0.05, pose=pose, max_speed=0.1 + 1e-9, name="ball")])
    drv, kernel, counted, count = _driver_samples()
    drv.drive_kernel = counted
    try:
        rep = so.check(traj, robot, scene, margin=0.01, self_collision=False)
    finally:
        drv.drive_kernel = kernel
    assert count["n"] > 0
    got = set(asked)
    assert all(t in got for t in rep.sample_times)


@pytest.mark.parametrize("where", ["nan", "raise", "overflow"])
def test_a_moving_pose_that_fails_mid_span_is_never_certified_on_the_driver(where):
    """A pose that turns NaN (or raises) after t = 2 s, or a declared motion whose position overflows to inf
    after t = 1.8 s: the driver's check is not certified or raises what the Python loop raises -- never a
    certificate."""
    robot = models.robot("arm7")
    rng = np.random.default_rng(9)
    traj, _ = _arm_case(rng, robot)

    def pose(t):
        H = np.eye(4)
        H[:3, 3] = [2.0, 0.0, 0.5]
        if t > 2.0:
            if where == "raise":
                raise RuntimeError("tracker lost")
            H[0, 3] = math.nan
        return H

    def make():
        if where == "overflow":
            H0 = np.eye(4)
            H0[:3, 3] = [2.0, 0.0, 0.5]
            return so.Scene([so.Obstacle.sphere(0.05, pose=ConstantVelocity(H0, [1e308, 0.0, 0.0], t0=0.2),
                                                name="ball")])
        return so.Scene([so.Obstacle.sphere(0.05, pose=pose, max_speed=0.1, name="ball")])

    outcomes = []
    for use in (True, False):
        compiled_sweep.USE_DRIVER = use
        try:
            rep = so.check(traj, robot, make(), margin=0.01, self_collision=False)
            outcomes.append(("report", rep.certified))
        except Exception as exc:  # noqa: BLE001 - the same exception type on both paths is the point
            outcomes.append(("raised", type(exc).__name__))
    compiled_sweep.USE_DRIVER = True
    assert outcomes[0] == outcomes[1], outcomes
    assert outcomes[0] != ("report", True)


def test_driver_does_not_apply_to_prismatic_robots_or_patched_windows(tmp_path):
    """No driver on a robot with a prismatic joint (its radii grow with the stroke) or where the reader cannot
    read the span (a patch among the pieces): the sweep runs sample by sample there."""
    from test_config_radii import RPR_URDF

    p = tmp_path / "rpr.urdf"
    p.write_text(RPR_URDF)
    rpr = so.Robot.from_urdf(p)
    arm = models.robot("arm7")
    rng = np.random.default_rng(3)
    box = so.Scene([so.Obstacle.box([0.1, 0.1, 0.1], pose=np.eye(4))])
    traj = so.plan(np.linspace(0.0, 2.0, 4), np.array([random_q(rpr, rng) for _ in range(4)]))
    sw = Sweep(traj, rpr, box, engine_for(rpr, box), 0.01, 1e-3, self_collision=False)
    sw._read(0.0, 2.0)
    assert sw.slides and sw._drive_setup() is None
    traj = so.plan(np.linspace(0.0, 2.0, 6), np.array([random_q(arm, rng) * 0.5 for _ in range(6)]), engine="cubic")
    sw = Sweep(traj, arm, box, engine_for(arm, box), 0.01, 1e-3, self_collision=False)
    sw._read(0.0, 2.0)
    assert sw._drive_setup() is not None
    patched = traj.modify(2, np.full(arm.dof, 0.05), method="trig3")
    sw = Sweep(patched, arm, box, engine_for(arm, box), 0.01, 1e-3, self_collision=False)
    sw._read(0.0, 2.0)
    assert sw._reader is None and sw._drive_setup() is None


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_link_rows_equal_the_engines_proximities_and_pinocchios_jacobians(name):
    """The linearisation's compiled obstacle rows (splineopt.geometry.link_rows) at random configurations
    near a box or a sphere (static, moving by a pose function, or a declared turning motion): the same links,
    distances (1e-12 m) and gradients J(p)^T n (1e-10) as ProximityEngine.link_proximities with
    Robot.point_jacobian_at; rows of overlapping shapes (the depth by the compiled EPA) also equal coal's
    depth and its normal's gradient; a link whose pair touches is left to the engine (its index returned,
    the engine's distance there 0), the other links' rows still given."""
    from splineopt.geometry.link_rows import link_rows

    robot = models.robot(name)
    rng = np.random.default_rng(21)
    seen = deep = 0
    for trial in range(45):
        traj, make = _arm_case(rng, robot, moving=(False, True, "declared")[trial % 3],
                               shape="sphere" if trial % 4 else "box")
        scene = make()
        eng = engine_for(robot, scene)
        fast = link_rows(traj, robot, scene, eng)
        assert fast is not None
        for t in rng.uniform(0.0, 4.0, 6):
            q = np.clip(np.asarray(traj(t), float), robot.lower, robot.upper)
            within = float(rng.uniform(0.02, 0.3))
            got = fast.rows(q, float(t), within)
            assert got is not None
            rows, engine_links = got
            ref = [p for p in eng.link_proximities(q, float(t), within=within) if p.distance < within]
            names = [robot.collision_links[li] for li in engine_links]
            for li, name in zip(engine_links, names):
                p = eng.link_proximities(q, float(t), links=[li])[0]
                assert p.link == name and p.distance <= 1e-12, (trial, t, p)
            ref = [p for p in ref if p.link not in names]
            assert len(rows) == len(ref), (trial, t)
            eng._fast_rows = False  # coal answers every pair: the independent oracle of the depths
            by_coal = {p.link: p for p in eng.link_proximities(q, float(t))}
            eng._fast_rows = None
            robot.jacobians_at(q)
            for (d, g), p in zip(rows, ref):
                assert abs(d - p.distance) <= 1e-12
                J = robot.point_jacobian_at(robot.frame_id(p.link), p.point_robot)
                assert np.allclose(g, J.T @ p.normal, rtol=0.0, atol=1e-10)
                seen += 1
                if d < 0.0:
                    c = by_coal[p.link]
                    assert d == pytest.approx(c.distance, abs=1e-8), (trial, t, p.link)
                    Jc = robot.point_jacobian_at(robot.frame_id(c.link), c.point_robot)
                    assert np.allclose(g, Jc.T @ c.normal, rtol=0.0, atol=1e-6), (trial, t, p.link)
                    deep += 1
    assert seen > 20 and deep > 0, (seen, deep)
    # a box whose face passes through a vertex of a link's hull: the hulls touch, and that link is left to
    # the engine (coal: distance 0); the batch call answers as the one-by-one calls
    q = np.clip(np.linspace(-0.5, 0.6, robot.dof), robot.lower, robot.upper)
    e = len(robot.elements) - 1
    H = touching_box_pose(robot, q, e)
    scene = so.Scene([so.Obstacle.box([0.1, 0.02, 0.02], pose=H, name="box")])
    eng = engine_for(robot, scene)
    rows, engine_links = link_rows(so.plan([0.0, 1.0, 2.0], [q, q, q]), robot, scene, eng).rows(q, 0.0, 0.3)
    li = robot.collision_links.index(robot.elements[e].link)
    assert li in engine_links
    others = [p for p in eng.link_proximities(q, 0.0, within=0.3) if p.distance < 0.3 and p.link
              not in {robot.collision_links[k] for k in engine_links}]
    assert len(rows) == len(others)
    p = eng.link_proximities(q, 0.0, links=[li])[0]
    assert abs(p.distance) <= 1e-9, p
    batch = link_rows(so.plan([0.0, 1.0, 2.0], [q, q, q]), robot, scene, eng).rows_many(q[None], np.zeros(1), 0.3)
    assert batch[0][1] == engine_links and len(batch[0][0]) == len(rows)


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_batched_link_rows_and_self_filters_equal_the_one_by_one_calls(name):
    """LinkRows.rows_many and link_rows.self_near_many (one compiled call for all the witnesses of a
    linearisation, each pair's GJK started from its simplex at the witness before) give what LinkRows.rows
    and self_near give witness by witness from cold starts (the oracle) -- the same links, pairs and rows,
    distances and gradients to rounding (1e-12) -- for static obstacles, pose functions and declared
    turning motions, and the planner's rows are the same with the batch calls as without."""
    import splineopt.geometry.link_rows as lr
    import splineopt.planner.linearise as lin
    from splineopt.planner import Planner

    robot = models.robot(name)
    rng = np.random.default_rng(23)
    compared = 0
    for trial in range(18):
        traj, make = _arm_case(rng, robot, moving=(False, True, "declared")[trial % 3],
                               shape="sphere" if trial % 2 else "box")
        scene = make()
        eng = engine_for(robot, scene)
        fast = lr.link_rows(traj, robot, scene, eng)
        ts = np.sort(rng.uniform(0.0, 4.0, 9))
        Q = np.clip(traj(ts), robot.lower, robot.upper)
        within = float(rng.uniform(0.02, 0.3))
        many = fast.rows_many(Q, ts, within)
        near_many = lr.self_near_many(traj, robot, scene, eng, Q, 0.02)
        for j, t in enumerate(ts):
            one = fast.rows(Q[j], float(t), within)
            assert (many[j] is None) == (one is None)
            if one is not None:
                assert many[j][1] == one[1] and len(many[j][0]) == len(one[0])
                for (d1, g1), (d2, g2) in zip(many[j][0], one[0]):
                    assert abs(d1 - d2) <= 1e-12 * max(1.0, abs(d2))
                    assert np.allclose(g1, g2, rtol=1e-9, atol=1e-12)
                    compared += 1
            assert near_many[j] == lr.self_near(traj, robot, scene, eng, Q[j], 0.02)
        # the planner's linearisation with and without the batch calls
        pl = Planner(robot, scene, margin=0.02)
        knots = [2, 3]
        infl = pl._influence(traj, knots, 0.0)
        u0 = infl.u0
        M = np.zeros((2, robot.dof))
        lt = np.linspace(0.5, 3.5, 9)
        for M in (np.zeros((2, robot.dof)), rng.normal(0.0, 0.05, (2, robot.dof))):
            A1, lo1, hi1 = pl._constraints(u0, infl, M, list(ts), lt)
            old_many = lin.self_near_many
            try:  # the one-by-one calls (the batch calls answering None)
                fast.rows_many = lambda *a: None
                fast.rows_arrays = lambda *a: None
                lin.self_near_many = lambda *a: None
                A2, lo2, hi2 = pl._constraints(u0, infl, M, list(ts), lt)
            finally:
                del fast.rows_many, fast.rows_arrays
                lin.self_near_many = old_many
            # the same rows to rounding (the batch path lists the obstacle rows of every witness before the
            # self rows): each row of one matched to a distinct row of the other
            assert A1.shape == A2.shape and np.array_equal(hi1, hi2)
            free = np.ones(A2.shape[0], dtype=bool)
            for r in range(A1.shape[0]):
                err = np.abs(A2 - A1[r]).max(axis=1) + np.abs(lo2 - lo1[r])
                err[~free] = np.inf
                best = int(np.argmin(err))
                assert err[best] <= 1e-9, (r, err[best])
                free[best] = False
    assert compared > 30, compared


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_compiled_probe_finds_the_violations_of_the_plain_probe(name):
    """The planner's probe in one compiled call (splineopt.geometry.link_rows.probe) at 60 times of random
    motions near a box or a sphere (static, a pose function or a declared turning motion), margins 0-60 mm,
    with and without the self pairs: the same violating times as Planner._violated_at time by time (the
    oracle), and the compiled path answers."""
    import splineopt.geometry.link_rows as lr
    from splineopt.planner import Planner

    robot = models.robot(name)
    rng = np.random.default_rng(31)
    hits = clear = 0
    for trial in range(16):
        traj, make = _arm_case(rng, robot, moving=(False, True, "declared")[trial % 3],
                               shape="sphere" if trial % 4 else "box")
        scene = make()
        margin = 0.0 if trial % 5 == 0 else float(rng.uniform(0.0, 0.06))
        pl = Planner(robot, scene, margin=margin, self_collision=bool(trial % 4 < 2),
                     self_margin=float(rng.uniform(0.0, 0.01)))
        ts = np.sort(rng.uniform(0.0, 4.0, 60))
        eng = engine_for(robot, scene)
        qs = np.clip(traj(ts), robot.lower, robot.upper)
        got = lr.probe(traj, robot, scene, eng, qs, ts, pl.margin, pl.self_margin if pl.self_collision else None)
        assert got is not None
        bad = pl._probe(traj, ts)
        ref = [float(t) for t, q in zip(ts, traj(ts)) if pl._violated_at(q, float(t), own=False)]
        assert bad == ref, (trial, len(bad), len(ref))  # the planner's probe asks the obstacles only
        if pl.self_collision:  # the compiled probe of both kinds: the self margin too
            both = [float(t) for t, q in zip(ts, traj(ts)) if pl._violated_at(q, float(t))]
            said = [float(t) for t, v, q in zip(ts, got.tolist(), traj(ts))
                    if v == 1 or (v == -1 and pl._violated_at(q, float(t)))]  # -1: the engine measures
            assert said == both, trial
        hits += len(ref)
        clear += len(ts) - len(ref)
    assert hits > 20 and clear > 20, (hits, clear)


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_compiled_self_near_lists_every_pair_coal_finds_within_reach(name):
    """The linearisation's compiled self-pair filter (splineopt.geometry.link_rows.self_near) at random
    configurations (some folded so that links come close) and thresholds 0-80 mm: every pair whose exact
    distance (SelfPairs.exact: coal / closed form, the oracle) is below the threshold is listed, the pairs it
    lists hold all of SelfPairs.near's answers unchanged, and it proves some pairs apart that the sphere
    bounds alone do not."""
    import splineopt.geometry.link_rows as lr

    robot = models.robot(name)
    scene = so.Scene([])
    eng = engine_for(robot, scene)
    sp = eng.self_pairs
    rng = np.random.default_rng(7)
    traj = so.plan([0.0, 1.0, 2.0], [random_q(robot, rng) * 0.5 for _ in range(3)])
    listed = pruned = 0
    for trial in range(120):
        q = random_q(robot, rng) * (1.0 if trial % 2 else 0.4)
        within = float(rng.choice([0.0, 0.005, 0.02, 0.08]))
        only = lr.self_near(traj, robot, scene, eng, q, within)
        assert only is not None
        eng.set_state(q, 0.0)
        lb = sp.lower_bounds()
        exact = {k: sp.exact(k)[0] for k in range(sp.n)}
        must = {k for k, d in exact.items() if d < within}
        assert must <= set(only), (trial, must, only)
        full = sp.near(within)
        part = sp.near(within, only)
        assert [x[0] for x in full] == [x[0] for x in part]
        for a, b in zip(full, part):
            assert a[1] == b[1] and np.array_equal(a[3], b[3]) and np.array_equal(a[5], b[5])
        listed += len(only)
        pruned += int(np.sum(lb < within)) - len(only)
    assert pruned > 20, pruned
    assert name != "arm7" or listed > 0, listed


def test_driver_is_refused_when_its_placements_differ_from_pinocchios():
    """The driver's joint tables checked against pinocchio once per robot: tables with one joint placement
    moved by 1e-9 m give no driver (the sweep then runs sample by sample), the true ones do."""
    from splineopt.geometry import _sweep_driver as drv
    from splineopt.geometry.compiled_sweep import _element_poses_match, _fk_tables

    robot = models.robot("arm7")
    fk = _fk_tables(robot, drv)
    assert fk is not None
    box = so.Scene([so.Obstacle.box([0.1, 0.1, 0.1], pose=np.eye(4))])
    traj = so.plan(np.linspace(0.0, 2.0, 4), np.zeros((4, robot.dof)))
    sw = Sweep(traj, robot, box, engine_for(robot, box), 0.01, 1e-3, self_collision=False)
    assert _element_poses_match(robot, drv, fk, sw._loop)
    bad = dict(fk, place=fk["place"].copy())
    bad["place"][3, 0, 3] += 1e-9
    assert not _element_poses_match(robot, drv, bad, sw._loop)


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_driver_on_self_collisions_takes_the_python_loops_samples(name):
    """Motions over the whole joint ranges, so that the robot's own links cross: the self sweep's driver
    (coal's depth for every overlapping self pair, conflicts walked inside) gives the Python loop's report;
    self conflicts occur and the driver asked coal for self pairs."""
    from splineopt.geometry import _sweep_driver as drv

    robot = models.robot(name)
    rng = np.random.default_rng({"arm7": 7, "planar4": 8}[name])
    far = np.eye(4)
    far[0, 3] = 5.0
    seen = {"self_conflicts": 0, "self_depth": 0}
    kernel = drv.drive_kernel

    def counted(st, *args):
        code = kernel(st, *args)
        seen["self_depth"] += int(st[drv.KIND] == 1.0 and code == drv.NEED_DEPTH)
        return code

    for trial in range(6):
        traj = so.plan(np.linspace(0.0, 4.0, 6), np.array([random_q(robot, rng) for _ in range(6)]))
        kw = dict(margin=0.01, self_collision=True, self_margin=float(rng.choice([0.0, 0.005])))
        drv.drive_kernel = counted
        try:
            new = so.check(traj, robot, so.Scene([so.Obstacle.box([0.1, 0.1, 0.1], pose=far)]), **kw)
        finally:
            drv.drive_kernel = kernel
        compiled_sweep.USE_DRIVER = False
        try:
            old = so.check(traj, robot, so.Scene([so.Obstacle.box([0.1, 0.1, 0.1], pose=far)]), **kw)
        finally:
            compiled_sweep.USE_DRIVER = True
        _assert_same(new, old, (name, trial))
        seen["self_conflicts"] += sum(c.kind == "self" for c in new.conflicts)
    assert seen["self_conflicts"] > 0 and seen["self_depth"] > 0, seen


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_driver_opens_and_closes_conflicts_as_the_python_loop_does(name):
    """The driver opening and closing conflicts itself (KERNEL_OPENS, their ends bisected by its exact
    samples) against the same sweeps with those samples handed back to the Python loop (KERNEL_OPENS off) and
    against the Python loop alone (USE_DRIVER off): the same reports (samples, conflicts and their ends,
    evaluations), with and without a conflict stride, static, moving and declared obstacles, the self pairs;
    the driver closed conflicts itself and handed none of them back where it could bisect."""
    robot = models.robot(name)
    rng = np.random.default_rng({"arm7": 61, "planar4": 62}[name])
    closed = handed = conflicts = 0
    for trial in range(9):
        moving = (False, True, "declared")[trial % 3]
        traj, make = _arm_case(rng, robot, moving=moving, shape="sphere" if trial % 2 else "box")
        kw = dict(margin=float(rng.uniform(0.01, 0.05)), self_collision=bool(trial % 2), time_tol=1e-3)
        if trial % 4 == 1:
            kw["conflict_step"] = 0.04
        new, old, _ = _both(traj, robot, make, **kw)
        count = _both.last
        _assert_same(new, old, (name, trial))
        compiled_sweep.KERNEL_OPENS = False
        try:
            handed_back, _, _ = _both(traj, robot, make, **kw)
        finally:
            compiled_sweep.KERNEL_OPENS = True
        _assert_same(handed_back, old, (name, trial, "handed back"))
        if moving is not True:  # a pose function is the Python loop's: its bisection samples too
            closed += count["closed"]
            handed += count["handed"]
        conflicts += len(new.conflicts)
    assert conflicts > 0 and closed > 0, (conflicts, closed)
    assert handed <= closed // 4, (handed, closed)


def test_moved_static_obstacle_beside_a_declared_motion_is_seen_by_every_later_sweep(monkeypatch):
    """A scene of a declared constant-velocity box far away and a static box, checked by the driver, the
    static box moved into the path (set_pose), checked again, moved back: every sweep on the reused scene
    (the driver's piece poses are placed once per pose version and shared by its sweeps) answers as a fresh
    scene at that pose."""
    robot = models.robot("arm7")
    rng = np.random.default_rng(7)
    traj, _ = _arm_case(rng, robot)
    robot.place(np.asarray(traj(2.0), float))
    hit = np.eye(4)
    hit[:3, 3] = np.asarray(robot.data.oMf[robot.element_frames[-1]].translation)
    far = np.eye(4)
    far[:3, 3] = [3.0, 3.0, 3.0]

    def drifting():
        start = np.eye(4)
        start[:3, 3] = [-3.0, 3.0, 3.0]
        return so.Obstacle.box([0.04, 0.04, 0.04], pose=ConstantVelocity(start, [0.0, 0.0, 0.01]), name="drift")

    runs = []
    drive = compiled_sweep.CompiledSweep._drive
    monkeypatch.setattr(compiled_sweep.CompiledSweep, "_drive",
                        lambda self, *a, **k: runs.append(1) or drive(self, *a, **k))
    still = so.Obstacle.box([0.08, 0.08, 0.08], pose=far, name="still")
    scene = so.Scene([drifting(), still])
    got = []
    for H in (far, hit, hit, far):
        still.set_pose(H)
        for span in ((0.0, 4.0), (1.0, 3.0)):
            a = so.check(traj, robot, scene, margin=0.01, t_span=span, self_collision=False)
            b = so.check(traj, robot, so.Scene([drifting(), so.Obstacle.box([0.08, 0.08, 0.08], pose=H,
                                                                            name="still")]),
                         margin=0.01, t_span=span, self_collision=False)
            assert a.certified == b.certified, (H[:3, 3], span)
            assert ([(c.t_start, c.t_end, c.link, c.obstacle, c.min_distance) for c in a.conflicts]
                    == [(c.t_start, c.t_end, c.link, c.obstacle, c.min_distance) for c in b.conflicts])
            assert a.min_clearance == b.min_clearance
            got.append(a.certified)
    assert runs  # the driver swept them
    assert got[0] and got[1] and not got[2] and not got[5] and got[6] and got[7]


def test_a_conflict_stride_locates_both_conflict_ends_to_it():
    """With ``conflict_step`` coarser than ``time_tol`` each conflict of a pair encloses the same pair's
    conflicts of the fine check (time_tol alone) that it overlaps, and its ends lie within one stride (plus
    time_tol) of theirs: the start bisected to time_tol, the end at the first clear sample after a stride."""
    robot = models.robot("arm7")
    rng = np.random.default_rng(77)
    stride, tol, compared = 0.04, 1e-3, 0
    for trial in range(8):
        traj, make = _arm_case(rng, robot, shape="box")
        kw = dict(margin=0.03, self_collision=False, time_tol=tol)
        fine = so.check(traj, robot, make(), **kw)
        coarse = so.check(traj, robot, make(), conflict_step=stride, **kw)
        assert coarse.certified == fine.certified
        for c in coarse.conflicts:
            same = [f for f in fine.conflicts if (f.link, f.obstacle) == (c.link, c.obstacle)
                    and f.t_start <= c.t_end and c.t_start <= f.t_end]
            assert same, (trial, c)
            lo, hi = min(f.t_start for f in same), max(f.t_end for f in same)
            assert c.t_start <= lo + tol and c.t_end >= hi - tol, (trial, c, lo, hi)
            assert lo - c.t_start <= stride + tol and c.t_end - hi <= stride + tol, (trial, c, lo, hi)
            compared += 1
    assert compared >= 3, compared
