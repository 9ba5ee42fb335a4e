"""End-to-end tests of the collision-aware planner, :func:`splineopt.planner.avoid` and
:class:`splineopt.planner.Planner`.

The oracle is independent of the library's collision path: forward kinematics straight from pinocchio
(a data object of its own), every collision element rebuilt as the convex hull of its bounding points in
python ``coal`` (a different FCL binding, with its GJK tolerance tightened to 1e-12), every obstacle rebuilt
in coal from the parameters the test chose.  It is sampled at ten times as many times as the library's own
certified check of the returned trajectory used, plus those sample times; :func:`splineopt.clearance`
(python-fcl) is evaluated at the same times as a second oracle.  Both must stay at or above the margin.
"""

from __future__ import annotations

import gc
import math

import coal
import numpy as np
import pinocchio as pin
import pytest
from conftest import left_limit, right_limit

import splineopt as so
from splineopt.demo import avoid as demo_avoid
from splineopt.planner import AvoidResult, Limits, Planner, avoid

MARGIN = 0.02
T_NOW = 2.0
#: "at or above the margin" for the oracles [m]: rounding only
ORACLE_TOL = 1e-9
#: the dense oracle samples this many times as many instants as the library's certified check
DENSITY = 10
#: continuity at the knots: jump of q^(nu) relative to max |q^(nu)| (true jumps are O(1))
JUMP_RTOL = 1e-10
#: coal's GJK stopping tolerance [m] (its default 1e-6 would blur the comparison)
GJK_TOL = 1e-12


# -- the independent oracle ------------------------------------------------------------------------------
def _hull(points: np.ndarray):
    pts = coal.StdVec_Vec3s()
    for p in np.asarray(points, float):
        pts.append(p)
    return coal.Convex.convexHull(pts, False, None)


def _pose(centre) -> np.ndarray:
    H = np.eye(4)
    H[:3, 3] = centre
    return H


class Oracle:
    """Clearance [m] of a robot against obstacles given as (coal geometry, pose(t) -> (4, 4)) pairs."""

    def __init__(self, robot: so.Robot, obstacles: list) -> None:
        assert robot.model.nq == robot.dof  # revolute joints only: q is pinocchio's configuration
        self.model = robot.model
        self.data = robot.model.createData()
        self.elements = []
        for e in robot.elements:
            assert e.inflation == 0.0 and e.kind in ("convex", "primitive")  # the hull is the shape
            self.elements.append((e.joint, pin.SE3(e.offset[:3, :3].copy(), e.offset[:3, 3].copy()),
                                  _hull(e.points)))
        self.obstacles = obstacles
        self.request = coal.DistanceRequest()
        self.request.gjk_tolerance = GJK_TOL
        self.request.enable_signed_distance = True

    def __call__(self, q: np.ndarray, t: float) -> float:
        pin.forwardKinematics(self.model, self.data, np.asarray(q, float))
        best = math.inf
        for geom_o, pose_fn in self.obstacles:
            H = pose_fn(t)
            To = coal.Transform3s(H[:3, :3].copy(), H[:3, 3].copy())
            for joint, offset, geom in self.elements:
                M = self.data.oMi[joint] * offset
                Te = coal.Transform3s(M.rotation.copy(), M.translation.copy())
                res = coal.DistanceResult()
                best = min(best, coal.distance(geom, Te, geom_o, To, self.request, res))
        return best


def sphere(radius, centre, name="ball"):
    H = _pose(centre)
    return so.Obstacle.sphere(radius, pose=H, name=name), (coal.Sphere(radius), lambda t, H=H: H)


def box(size, centre, name="crate"):
    H = _pose(centre)
    return so.Obstacle.box(size, pose=H, name=name), (coal.Box(*size), lambda t, H=H: H)


def cylinder(radius, length, centre, name="post"):
    H = _pose(centre)
    return so.Obstacle.cylinder(radius, length, pose=H, name=name), (coal.Cylinder(radius, length),
                                                                      lambda t, H=H: H)


class Case:
    """A robot, its trajectory, a scene and the oracle's view of the same scene."""

    def __init__(self, robot, traj, pairs, t_now=T_NOW, margin=MARGIN):
        self.robot, self.traj, self.t_now, self.margin = robot, traj, t_now, margin
        self.scene = so.Scene([p[0] for p in pairs])
        self.oracle = Oracle(robot, [p[1] for p in pairs])


def demo_case(name: str) -> Case:
    st = demo_avoid.setup(name)
    spec = st.spec
    if spec.shape == "sphere":
        pair = sphere(spec.radius, st.centre, name=st.obstacle.name)
    else:
        pair = cylinder(spec.radius, spec.length, st.centre, name=st.obstacle.name)
    return Case(st.robot, st.trajectory, [pair], t_now=spec.t_now)


def own_case(name: str) -> Case:
    """Scenes built here with obstacles placed from forward kinematics of the demo trajectories."""
    st = demo_avoid.setup("planar4" if name.startswith("planar4") else "arm7")
    rob, traj = st.robot, st.trajectory
    if name == "planar4-ball":  # a ball just beyond the tip at t = 5 s: the tip must pull in
        tip = rob.fk(traj(5.0))["tool"][:3, 3]
        pairs = [sphere(0.06, 1.05 * tip)]
    elif name == "arm7-crate":  # a crate on top of the wrist at t = 6 s: two knots move jointly
        wrist = rob.fk(traj(6.0))["link7"][:3, 3]
        pairs = [box([0.12, 0.12, 0.12], wrist + [0.0, 0.0, 0.06])]
    else:
        raise KeyError(name)
    return Case(rob, traj, pairs)


def dense_times(case: Case, res, final_report: so.CheckReport) -> np.ndarray:
    n = DENSITY * max(final_report.samples, res.report.samples if res.report is not None else 0)
    tn = float(case.traj.times[-1])
    return np.unique(np.concatenate([np.linspace(case.t_now, tn, n), final_report.sample_times]))


SCENES = ["arm7-demo", "planar4-demo", "planar4-ball", "arm7-crate"]
_CACHE: dict = {}


@pytest.fixture(params=SCENES)
def solved(request):
    """(case, result, final certified check of the returned trajectory), built once per scene."""
    name = request.param
    if name not in _CACHE:
        case = demo_case(name.split("-")[0]) if name.endswith("-demo") else own_case(name)
        res = avoid(case.traj, case.robot, case.scene, margin=case.margin, t_now=case.t_now)
        final = so.check(res.trajectory, case.robot, case.scene, margin=case.margin,
                         t_span=(case.t_now, float(case.traj.times[-1])))
        _CACHE[name] = (case, res, final)
    return _CACHE[name]


# -- the oracle itself -------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_oracle_agrees_with_the_library_at_random_configurations(name):
    """Guard against a vacuous oracle: coal and python-fcl agree on the distance of random configurations
    (python-fcl's GJK over-estimates by up to ~1e-3 relative plus 1e-5 m, see splineopt.proximity)."""
    rng = np.random.default_rng(7)
    case = demo_case(name)
    lo, hi = case.robot.lower, case.robot.upper
    agree = 0
    for _ in range(40):
        q = rng.uniform(lo, hi)
        d_lib = so.clearance(case.robot, case.scene, q)
        d_or = case.oracle(q, 0.0)
        assert d_or <= d_lib + 1e-12 + 1e-3 * abs(d_lib)  # GJK (both bindings) never under-estimates much
        assert abs(d_or - d_lib) <= 1e-5 + 1e-3 * abs(d_lib)
        agree += 1
    assert agree == 40


def test_oracle_sphere_distance_is_analytic():
    """A sphere against one planar4 box link at a known pose: the exact distance is analytic."""
    rob = so.models.robot("planar4")
    q = np.zeros(4)  # every link along +x: link4's box spans x in [1.2, 1.5], |y|, |z| <= 0.03
    _, pair = sphere(0.1, [1.5 + 0.25, 0.0, 0.0])
    d = Oracle(rob, [pair])(q, 0.0)
    assert d == pytest.approx(0.15, abs=1e-9)
    _, pair = sphere(0.1, [1.3, 0.0, 0.5])
    assert Oracle(rob, [pair])(q, 0.0) == pytest.approx(0.5 - 0.03 - 0.1, abs=1e-9)


# -- end to end on the scenes ------------------------------------------------------------------------------
def test_scene_starts_in_conflict(solved):
    case, res, _ = solved
    assert res.report is not None and not res.report.certified
    assert res.report.conflicts
    # the oracle sees the conflict of the input too
    ts = np.linspace(case.t_now, float(case.traj.times[-1]), 801)
    assert min(case.oracle(q, t) for q, t in zip(case.traj(ts), ts)) < case.margin


def test_result_is_modified_and_certified(solved):
    case, res, final = solved
    assert res.status is so.Status.MODIFIED, res.reason
    assert res.certified and res.ok and res.reason is None
    assert final.certified, final.reason
    assert res.min_clearance >= case.margin
    assert res.iterations >= 1
    assert set(res.timings) == {"check", "linearise", "qp", "modify", "recheck", "total"}
    assert all(v >= 0.0 for v in res.timings.values())


def test_dense_independent_sampling_agrees(solved):
    case, res, final = solved
    ts = dense_times(case, res, final)
    assert ts.size >= DENSITY * final.samples
    qs = res.trajectory(ts)
    d_coal = np.array([case.oracle(q, t) for q, t in zip(qs, ts)])
    d_fcl = np.array([so.clearance(case.robot, case.scene, np.clip(q, case.robot.lower, case.robot.upper), t=t)
                      for q, t in zip(qs, ts)])
    k = int(np.argmin(d_coal))
    assert d_coal[k] >= case.margin - ORACLE_TOL, f"coal: clearance {d_coal[k]} m at t = {ts[k]} s"
    k = int(np.argmin(d_fcl))
    assert d_fcl[k] >= case.margin - ORACLE_TOL, f"fcl: clearance {d_fcl[k]} m at t = {ts[k]} s"
    # and the configurations stay within the joint limits (the planner enforces them by default)
    assert np.all(qs >= case.robot.lower - 1e-9) and np.all(qs <= case.robot.upper + 1e-9)


def test_identical_before_t_now_and_outside_the_changed_span(solved):
    case, res, _ = solved
    old, new = case.traj, res.trajectory
    t0, tn = float(old.times[0]), float(old.times[-1])
    ts = np.linspace(t0, tn, 4001)
    ta, tb = res.changed_span
    assert ta >= case.t_now and tb <= tn and ta < tb
    past = ts[ts < case.t_now]
    away = ts[(ts < ta) | (ts > tb)]
    assert past.size > 100
    for nu in range(3):
        np.testing.assert_array_equal(new(past, nu), old(past, nu))
        np.testing.assert_array_equal(new(away, nu), old(away, nu))
    # ...and the change is real inside the span
    inside = ts[(ts > ta) & (ts < tb)]
    assert np.abs(new(inside) - old(inside)).max() > 1e-4


def test_c2_at_every_knot(solved):
    _, res, _ = solved
    new = res.trajectory
    ts = np.linspace(float(new.times[0]), float(new.times[-1]), 4001)
    for nu in range(3):
        scale = float(np.abs(new(ts, nu)).max())
        for k in range(1, new.n_segments):
            jump = float(np.abs(left_limit(new, k, nu) - right_limit(new, k, nu)).max())
            assert jump <= JUMP_RTOL * scale, (k, nu, jump, scale)


def test_knots_outside_the_span_still_interpolated_exactly(solved):
    case, res, _ = solved
    old, new = case.traj, res.trajectory
    ta, tb = res.changed_span
    t = old.times
    outside = [k for k in range(t.size) if t[k] < ta or t[k] > tb]
    assert outside
    for k in outside:
        np.testing.assert_array_equal(new(float(t[k])), old(float(t[k])))
        if k > 0:  # from the piece on the left too
            np.testing.assert_array_equal(left_limit(new, k, 0), left_limit(old, k, 0))
    # the knots that are not modified and not reported affected keep their values too
    for k in range(t.size):
        if k not in res.modified_knots and k not in res.affected_knots:
            np.testing.assert_array_equal(new(float(t[k])), old(float(t[k])))


def test_displacements_are_the_knot_changes(solved):
    case, res, _ = solved
    old, new = case.traj, res.trajectory
    knots = list(res.modified_knots)
    assert knots and knots == sorted(set(knots))
    assert res.displacements.shape == (len(knots), old.dof)
    ta, tb = res.changed_span
    for k, m in zip(knots, res.displacements):
        t = float(old.times[k])
        assert case.t_now < t and ta < t < tb
        np.testing.assert_allclose(m, new(t) - old(t), rtol=0, atol=1e-15)
        np.testing.assert_allclose(left_limit(new, k, 0) - left_limit(old, k, 0), m, rtol=0, atol=1e-12)
        assert np.linalg.norm(m) > 0.0
    # affected knots: exactly those inside the open span whose value changed
    t = old.times
    want = [k for k in range(t.size) if ta < t[k] < tb and np.any(new(float(t[k])) != old(float(t[k])))]
    assert list(res.affected_knots) == want
    assert set(knots) <= set(want)


def test_the_result_is_immutable_and_its_derived_parts_are_kept(solved):
    """The displacements and affected knots are derived on first access (from the input kept as ``source``),
    read-only, the same object on every access; no attribute of the result can be set or deleted."""
    case, first, _ = solved
    res = avoid(case.traj, case.robot, case.scene, margin=case.margin, t_now=case.t_now)
    assert res._displacements is None and res._affected is None  # nothing derived inside avoid()
    d = res.displacements
    np.testing.assert_array_equal(d, first.displacements)
    assert d is res.displacements and not d.flags.writeable
    with pytest.raises(ValueError):
        d[0, 0] = 1.0
    assert res.affected_knots is res.affected_knots
    for name, value in (("status", so.Status.CLEAR), ("displacements", d), ("affected_knots", ()),
                        ("certified", False)):
        with pytest.raises(AttributeError, match="immutable"):
            setattr(res, name, value)
    with pytest.raises(AttributeError, match="immutable"):
        del res.trajectory
    assert "affected_knots=" in repr(res) and "MODIFIED" in repr(res)


def test_a_result_pickles_and_copies_with_its_lazy_parts(solved):
    """pickle and copy keep every attribute; a part not derived before is derived after, the same values."""
    import copy
    import pickle

    case, first, _ = solved
    res = avoid(case.traj, case.robot, case.scene, margin=case.margin, t_now=case.t_now)
    for other in (pickle.loads(pickle.dumps(res)), copy.copy(res), copy.deepcopy(res)):
        assert other.status is res.status and other.modified_knots == res.modified_knots
        assert other.changed_span == res.changed_span and other.timings == res.timings
        np.testing.assert_array_equal(other.displacements, first.displacements)
        assert other.affected_knots == first.affected_knots
        with pytest.raises(AttributeError, match="immutable"):
            other.status = so.Status.CLEAR


def test_a_result_given_its_parts_takes_them_and_one_without_a_source_is_refused(solved):
    case, res, _ = solved
    dof = res.trajectory.dof
    given = AvoidResult(res.status, res.trajectory, res.modified_knots, np.ones((1, dof)), 0.1, True, 1, {},
                        affected_knots=[7])
    assert given.affected_knots == (7,) and np.array_equal(given.displacements, np.ones((1, dof)))
    assert not given.displacements.flags.writeable
    with pytest.raises(so.InputError, match="source"):
        AvoidResult(res.status, res.trajectory, res.modified_knots, None, 0.1, True, 1, {})
    again = AvoidResult(res.status, res.trajectory, res.modified_knots, None, 0.1, True, 1, {},
                        changed_span=res.changed_span, affected_knots=None, source=case.traj)
    np.testing.assert_array_equal(again.displacements, res.displacements)
    assert again.affected_knots == res.affected_knots


def test_input_trajectory_is_left_intact(solved):
    case, res, _ = solved
    assert res.trajectory is not case.traj
    # the planned positions are still interpolated by the input
    np.testing.assert_array_equal(case.traj(case.traj.times), case.traj.positions)
    assert case.traj.changed_span is None


# -- statuses ----------------------------------------------------------------------------------------------
def _planar4():
    st = demo_avoid.setup("planar4")
    return st.robot, st.trajectory


def _arm7():
    st = demo_avoid.setup("arm7")
    return st.robot, st.trajectory


def _samples(traj):
    ts = np.linspace(float(traj.times[0]), float(traj.times[-1]), 2001)
    return [traj(ts, nu) for nu in range(3)]


@pytest.mark.parametrize("which, link, radius", [("planar4", "link2", 0.25), ("arm7", "link5", 0.35)])
def test_engulfing_obstacle_is_infeasible_with_a_reason(which, link, radius):
    rob, traj = _planar4() if which == "planar4" else _arm7()
    centre = rob.fk(traj(5.5))[link][:3, 3]
    ob, pair = sphere(radius, centre, name="blob")
    oracle = Oracle(rob, [pair])
    # the blob swallows the path over several seconds but leaves both ends clear
    assert oracle(traj(T_NOW), T_NOW) > MARGIN and oracle(traj(10.0), 10.0) > MARGIN
    ts = np.linspace(T_NOW, 10.0, 161)
    inside = ts[[oracle(q, t) < 0.0 for q, t in zip(traj(ts), ts)]]
    assert inside.max() - inside.min() >= 2.0
    before = _samples(traj)
    res = avoid(traj, rob, so.Scene([ob]), margin=MARGIN, t_now=T_NOW)
    assert res.status is so.Status.INFEASIBLE
    assert isinstance(res.reason, str) and len(res.reason) > 10
    assert not res.certified and not res.ok
    for a, b in zip(before, _samples(traj)):
        np.testing.assert_array_equal(a, b)


def test_tight_limits_are_infeasible_with_a_reason():
    st = demo_avoid.setup("planar4")
    traj = st.trajectory
    ts = np.linspace(0.0, 10.0, 2001)
    lim = Limits(velocity=1.0001 * np.abs(traj(ts, 1)).max(axis=0),
                 acceleration=1.0001 * np.abs(traj(ts, 2)).max(axis=0))
    res = avoid(traj, st.robot, st.scene, margin=MARGIN, t_now=st.spec.t_now, limits=lim)
    assert res.status is so.Status.INFEASIBLE
    assert "infeasible" in res.reason
    assert not res.certified


def test_limits_that_leave_room_are_respected():
    st = demo_avoid.setup("planar4")
    traj = st.trajectory
    ts = np.linspace(0.0, 10.0, 2001)
    vmax = 1.5 * np.abs(traj(ts, 1)).max(axis=0)
    amax = 3.0 * np.abs(traj(ts, 2)).max(axis=0)
    res = avoid(traj, st.robot, st.scene, margin=MARGIN, t_now=st.spec.t_now,
                limits=Limits(velocity=vmax, acceleration=amax))
    assert res.status is so.Status.MODIFIED, res.reason
    a, b = res.changed_span
    tt = np.linspace(a, b, 4001)
    assert np.all(np.abs(res.trajectory(tt, 1)) <= vmax * (1 + 1e-6))
    assert np.all(np.abs(res.trajectory(tt, 2)) <= amax * (1 + 1e-6))


@pytest.mark.parametrize("at, status", [(T_NOW, so.Status.START_IN_COLLISION), (10.0, so.Status.GOAL_IN_COLLISION)])
def test_fixed_ends_in_collision(at, status):
    rob, traj = _planar4()
    tip = rob.fk(traj(at))["tool"][:3, 3]
    ob, pair = sphere(0.05, tip)
    assert Oracle(rob, [pair])(traj(at), at) < 0.0
    res = avoid(traj, rob, so.Scene([ob]), margin=MARGIN, t_now=T_NOW)
    assert res.status is status
    assert res.reason and not res.certified
    assert res.trajectory is traj
    assert res.modified_knots == () and res.displacements.shape == (0, 4)


def test_start_in_collision_at_a_later_t_now():
    rob, traj = _planar4()
    t_now = 3.25
    ob, _ = sphere(0.05, rob.fk(traj(t_now))["tool"][:3, 3])
    res = avoid(traj, rob, so.Scene([ob]), margin=MARGIN, t_now=t_now)
    assert res.status is so.Status.START_IN_COLLISION


@pytest.mark.parametrize("in_collision", [False, True])
def test_t_now_at_the_end_is_the_goal_point(in_collision):
    """avoid(t_now=t_n): the remainder is the single goal configuration, checked exactly."""
    rob, traj = _planar4()
    tn = float(traj.times[-1])
    tip = rob.fk(traj(tn))["tool"][:3, 3]
    ob, pair = sphere(0.05, tip if in_collision else tip + [0.0, 0.0, 1.0])
    assert (Oracle(rob, [pair])(traj(tn), tn) < MARGIN) == in_collision
    res = avoid(traj, rob, so.Scene([ob]), margin=MARGIN, t_now=tn)
    assert res.trajectory is traj
    if in_collision:
        assert res.status is so.Status.START_IN_COLLISION and not res.certified
    else:
        assert res.status is so.Status.CLEAR and res.certified


def test_budget_is_kept_on_a_grazing_trajectory():
    """A 100 s trajectory 10 um above the margin: the unbudgeted first sweep crawls for seconds."""
    import time

    from _oracles import corotating_ball

    rob, _ = _planar4()
    t = np.linspace(0.0, 100.0, 11)
    traj = so.plan(t, np.column_stack([np.linspace(-3.0, 3.0, 11), np.zeros((11, 3))]))
    ob = corotating_ball(rob, lambda s: traj(s)[0], float(traj.speed_bound(0.0, 100.0)[0]), MARGIN)
    t0 = time.perf_counter()
    res = Planner(rob, so.Scene([ob]), margin=MARGIN).avoid(traj, t_now=0.0, time_budget=0.01)
    assert time.perf_counter() - t0 < 1.0
    assert res.status is so.Status.BUDGET_EXCEEDED and not res.certified and res.trajectory is traj
    assert "time_budget" in res.reason


def test_default_budget_bounds_a_call_that_names_none():
    """A ball that turns with the arm 10 um above the margin for 100 s (an unbudgeted first sweep crawls
    for far longer than the budget): without a time_budget the call ends within DEFAULT_TIME_BUDGET, not
    certified."""
    import time

    from _oracles import corotating_ball

    from splineopt.planner import DEFAULT_TIME_BUDGET

    rob, _ = _planar4()
    t = np.linspace(0.0, 100.0, 11)
    traj = so.plan(t, np.column_stack([np.linspace(-3.0, 3.0, 11), np.zeros((11, 3))]))
    ob = corotating_ball(rob, lambda s: traj(s)[0], float(traj.speed_bound(0.0, 100.0)[0]), MARGIN)
    t0 = time.perf_counter()
    res = Planner(rob, so.Scene([ob]), margin=MARGIN).avoid(traj, t_now=0.0)
    elapsed = time.perf_counter() - t0
    assert res.status is so.Status.BUDGET_EXCEEDED and not res.certified
    assert DEFAULT_TIME_BUDGET <= elapsed < 2.0 * DEFAULT_TIME_BUDGET


def test_empty_scene_is_clear():
    rob, traj = _planar4()
    for scene in (so.Scene([]), []):
        res = avoid(traj, rob, scene, margin=MARGIN, t_now=T_NOW)
        assert res.status is so.Status.CLEAR and res.ok and res.certified
        assert res.trajectory is traj
        assert res.modified_knots == () and res.displacements.shape == (0, 4)
        assert res.reason is None and res.changed_span is None


def test_already_clear_is_returned_unchanged():
    rob, traj = _arm7()
    ob, pair = sphere(0.1, [2.0, 2.0, 2.0])
    oracle = Oracle(rob, [pair])
    ts = np.linspace(T_NOW, 10.0, 501)
    assert min(oracle(q, t) for q, t in zip(traj(ts), ts)) > MARGIN
    res = avoid(traj, rob, so.Scene([ob]), margin=MARGIN, t_now=T_NOW)
    assert res.status is so.Status.CLEAR and res.certified
    assert res.trajectory is traj
    assert res.modified_knots == () and res.iterations == 0
    assert res.min_clearance >= MARGIN


# -- a moving obstacle -------------------------------------------------------------------------------------
T_CROSS = 5.0
V_CROSS = 1.0  # [m/s]


def _moving_case():
    """An upright cylinder sliding head-on along the planar arm's tip path: at T_CROSS its axis passes
    through the tip (so the tip is inside it then), before and after it is far along the path."""
    rob, traj = _planar4()
    q = traj(T_CROSS)
    tip = rob.fk(q)["tool"][:3, 3]
    vel = rob.point_jacobian(q, "tool", np.zeros(3)) @ traj(T_CROSS, 1)
    u = -vel / np.linalg.norm(vel)

    def pose_fn(t):
        return _pose(tip + u * V_CROSS * (float(t) - T_CROSS))

    ob = so.Obstacle.cylinder(0.06, 0.2, pose=pose_fn, max_speed=V_CROSS, name="slider")
    return Case(rob, traj, [(ob, (coal.Cylinder(0.06, 0.2), pose_fn))])


def test_moving_obstacle_is_avoided_where_it_crosses():
    case = _moving_case()
    tn = float(case.traj.times[-1])
    # at the analytic crossing the tip is on the cylinder's axis: penetration
    assert case.oracle(case.traj(T_CROSS), T_CROSS) < -0.05
    # the same obstacle frozen at its pose of T_NOW is nowhere near the path: the conflict comes from motion
    frozen = so.Obstacle.cylinder(0.06, 0.2, pose=case.scene.obstacles[0].pose(T_NOW), name="frozen")
    assert so.check(case.traj, case.robot, so.Scene([frozen]), margin=MARGIN, t_span=(T_NOW, tn)).certified
    # the first check locates the conflict ends to detect_tol (default 10 ms); with detect_tol = time_tol
    # (1 ms) to the resolution of every check
    ts = np.arange(T_NOW, tn, 1e-3)
    bad = ts[[case.oracle(q, t) < MARGIN for q, t in zip(case.traj(ts), ts)]]
    for detect_tol, slack in ((1e-3, 2e-3), (None, 2e-2)):
        opts = {} if detect_tol is None else {"detect_tol": detect_tol}
        res = avoid(case.traj, case.robot, case.scene, margin=MARGIN, t_now=case.t_now, **opts)
        rep = res.report
        assert rep.conflicts
        assert any(c.t_start <= T_CROSS <= c.t_end for c in rep.conflicts)
        # the oracle's violation set of the input (1 ms grid) lies within the reported conflicts and vice versa
        lo, hi = min(c.t_start for c in rep.conflicts), max(c.t_end for c in rep.conflicts)
        assert lo <= bad.min() and bad.max() <= hi
        assert bad.min() - lo <= slack and hi - bad.max() <= slack
        assert hi - lo < 1.0
    # avoided, around the crossing, and the oracle with the moving pose agrees
    assert res.status is so.Status.MODIFIED, res.reason
    a, b = res.changed_span
    assert a < T_CROSS < b
    final = so.check(res.trajectory, case.robot, case.scene, margin=MARGIN, t_span=(T_NOW, tn))
    assert final.certified
    dense = dense_times(case, res, final)
    d = np.array([case.oracle(q, t) for q, t in zip(res.trajectory(dense), dense)])
    assert d.min() >= MARGIN - ORACLE_TOL, (d.min(), dense[int(np.argmin(d))])


def test_limit_violation_of_a_clear_candidate_is_not_a_check_failure(monkeypatch):
    """A candidate clear of the obstacles (its probe samples) that leaves the kinematic limits (OSQP's 1e-6
    accuracy against the 1e-9 tolerance of the limit test is enough for that) is no failed check: the
    planner tests the limits before the certified re-check, iterates on, and reports INFEASIBLE naming the
    limits, never CHECK_FAILED ("the re-check could not certify").  Here every candidate is reported
    outside the limits."""
    st = demo_avoid.setup("planar4")
    calls = []

    def never_within(self, traj, ts, memo=None):
        calls.append(ts.size)
        return False, [float(ts[ts.size // 2])]

    monkeypatch.setattr(Planner, "_limits_ok", never_within)
    res = avoid(st.trajectory, st.robot, st.scene, margin=MARGIN, t_now=st.spec.t_now)
    assert calls, "the limit test was never reached"
    assert not res.certified
    assert res.status is so.Status.INFEASIBLE, (res.status, res.reason)
    assert "limit" in res.reason


def _rows_one_by_one(monkeypatch, constraints, *args):
    """``constraints(*args)`` (the planner's linearisation) with the compiled kernels called one by one instead of
    the fused call (``USE_FUSED_ROWS`` off for that call only)."""
    import splineopt.planner.linearise as lin

    monkeypatch.setattr(lin, "USE_FUSED_ROWS", False)
    try:
        return constraints(*args)
    finally:
        monkeypatch.setattr(lin, "USE_FUSED_ROWS", True)


def test_planner_weights_are_a_read_only_copy_and_their_diagonal_follows_a_new_array():
    """The planner keeps a read-only copy of ``weights`` (the caller's array stays writable and unchanged), and
    the diagonal matrix its QP objective reads is that of the array it holds now."""
    st = demo_avoid.setup("planar4")
    w = np.linspace(1.0, 2.0, st.robot.dof)
    planner = Planner(st.robot, st.scene, margin=MARGIN, weights=w)
    assert w.flags.writeable and planner.weights is not w
    with pytest.raises(ValueError):
        planner.weights[0] = 5.0
    assert np.array_equal(planner._weight_diag(), np.diag(w))
    planner.weights = np.full(st.robot.dof, 3.0)
    assert np.array_equal(planner._weight_diag(), 3.0 * np.eye(st.robot.dof))


def test_fused_rows_hand_back_their_arrays_where_self_pairs_are_near(monkeypatch):
    """Where self pairs are near a witness (the self-pair activation raised to 0.3 m), the fused call hands
    its arrays back and the rows formed from them equal those of the kernels called one by one, bit for bit;
    the answers of the two paths are the same."""
    import splineopt.planner.linearise as lin

    monkeypatch.setattr(lin, "SELF_ACTIVATION", 0.3)
    st = demo_avoid.setup("arm7")
    real, fused_real = Planner._constraints, lin.Linearisation._fused
    handed = []

    def fused(self, *args):
        out = fused_real(self, *args)
        handed.append(out is not None and len(out) == 2)
        return out

    def both(self, cand, infl, M, witnesses, limit_times, memo=None, rho=None):
        got = real(self, cand, infl, M, witnesses, limit_times, memo, rho)
        sep = _rows_one_by_one(monkeypatch, real, self, cand, infl, M, witnesses, limit_times, memo, rho)
        for a, r in zip(got, sep):
            assert (a is None and r is None) or (a.shape == r.shape and np.array_equal(a, r))
        return got

    monkeypatch.setattr(lin.Linearisation, "_fused", fused)
    monkeypatch.setattr(Planner, "_constraints", both)
    res = Planner(st.robot, st.scene, margin=MARGIN, activation=0.3).avoid(st.trajectory, t_now=st.spec.t_now)
    assert any(handed), "no witness had a self pair near"
    monkeypatch.setattr(lin, "USE_FUSED_ROWS", False)
    ref = Planner(st.robot, st.scene, margin=MARGIN, activation=0.3).avoid(st.trajectory, t_now=st.spec.t_now)
    assert res.status is ref.status and res.min_clearance == ref.min_clearance


def test_position_limits_from_the_control_points_answer_as_the_samples(monkeypatch):
    """Planner._limits_ok decides the position limits from the candidate's control points where they lie
    inside the limits; its answer (ok, the times to add) is the one of the samples alone, on candidates well
    inside the limits, grazing them and crossing them (the arm's limits moved towards its trajectory)."""
    from splineopt.planner import linearise

    st = demo_avoid.setup("arm7")
    traj, robot = st.trajectory, st.robot
    t0, tn = float(traj.times[0]), float(traj.times[-1])
    rng = np.random.default_rng(12)
    saved = robot.lower.copy(), robot.upper.copy()
    shortcuts = 0
    try:
        for trial in range(60):
            k = int(rng.integers(1, traj.n_segments))
            cand = traj.modify(k, rng.normal(0.0, 0.2, traj.dof))
            lo_t, hi_t = sorted(rng.uniform(t0, tn, 2))
            ts = np.linspace(lo_t, hi_t, 17)
            q = cand(np.linspace(lo_t, hi_t, 400))
            # limits at the trajectory's own extremes, pushed in or out by up to 0.05 rad (some cross)
            robot.lower = q.min(axis=0) - rng.uniform(-0.05, 0.05, traj.dof)
            robot.upper = q.max(axis=0) + rng.uniform(-0.05, 0.05, traj.dof)
            if trial % 4 == 0:  # far inside
                robot.lower, robot.upper = q.min(axis=0) - 1.0, q.max(axis=0) + 1.0
            planner = Planner(robot, st.scene, margin=MARGIN)
            got = planner._limits_ok(cand, ts, {})
            shortcuts += planner._inside_positions(cand, lo_t, hi_t)
            with monkeypatch.context() as mp:
                mp.setattr(linearise.Linearisation, "_inside_positions", lambda *a: False)
                want = planner._limits_ok(cand, ts, {})
            assert got == want, (trial, got, want)
    finally:
        robot.lower, robot.upper = saved
    assert shortcuts >= 15  # the far-inside trials at least


# -- Planner reuse -----------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_planner_reuse_with_a_moved_obstacle(name):
    st = demo_avoid.setup(name)
    spec = st.spec
    from splineopt.planner.qp import OSQPBackend

    planner = Planner(st.robot, st.scene, margin=MARGIN, qp=OSQPBackend())  # the workspace under test
    r1 = planner.avoid(st.trajectory, t_now=spec.t_now)
    assert r1.status is so.Status.MODIFIED, r1.reason
    setups = planner._qp.setups
    assert setups >= 1
    new_centre = st.centre + np.array([0.0, 0.0, 0.01]) if name == "arm7" else 1.01 * st.centre
    planner.move_obstacle(st.obstacle.name, _pose(new_centre))
    r2 = planner.avoid(st.trajectory, t_now=spec.t_now)
    assert r2.status is so.Status.MODIFIED, r2.reason
    assert len(r2.modified_knots) == len(r1.modified_knots)  # same-size QPs
    assert planner._qp.setups == setups  # the workspace was updated, not set up again
    assert planner.calls == 2
    assert not np.array_equal(r1.displacements, r2.displacements)
    # the second answer is certified against the moved obstacle, by the oracle too
    pair = (sphere(spec.radius, new_centre)[1] if spec.shape == "sphere"
            else cylinder(spec.radius, spec.length, new_centre)[1])
    oracle = Oracle(st.robot, [pair])
    ts = np.linspace(spec.t_now, 10.0, 2001)
    d = [oracle(q, t) for q, t in zip(r2.trajectory(ts), ts)]
    assert min(d) >= MARGIN - ORACLE_TOL


# -- budget ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("budget", [1e-9, 1e-6])
def test_tiny_time_budget(budget):
    st = demo_avoid.setup("arm7")
    res = avoid(st.trajectory, st.robot, st.scene, margin=MARGIN, t_now=st.spec.t_now, time_budget=budget)
    assert res.status is so.Status.BUDGET_EXCEEDED
    assert res.reason and "budget" in res.reason
    if res.certified:
        final = so.check(res.trajectory, st.robot, st.scene, margin=MARGIN, t_span=(st.spec.t_now, 10.0))
        assert final.certified
    else:
        assert res.trajectory is st.trajectory


# -- bad input ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small():
    st = demo_avoid.setup("planar4")
    return st.robot, st.trajectory, st.scene


def _traj3():
    return so.plan([0.0, 1.0, 2.0, 3.0], np.zeros((4, 3)))


BAD = [
    # (label, kwargs overriding the call, exception type, message fragments)
    ("joint counts differ", dict(traj="traj3"), so.ShapeError, ["3", "4"]),
    ("negative margin", dict(margin=-0.01), so.InputError, ["margin"]),
    ("NaN margin", dict(margin=float("nan")), so.InputError, ["margin"]),
    ("inf margin", dict(margin=float("inf")), so.InputError, ["margin"]),
    ("velocity limit shape", dict(limits=Limits(velocity=np.ones(3))), so.ShapeError, ["limits.velocity", "(4,)"]),
    ("velocity limit 2-D", dict(limits=Limits(velocity=np.ones((2, 4)))), so.InputError, ["limits.velocity"]),
    ("negative velocity limit", dict(limits=Limits(velocity=-np.ones(4))), so.DomainError, ["limits.velocity"]),
    ("zero acceleration limit", dict(limits=Limits(acceleration=np.zeros(4))), so.DomainError,
     ["limits.acceleration"]),
    ("NaN velocity limit", dict(limits=Limits(velocity=np.array([1.0, np.nan, 1.0, 1.0]))), so.NonFiniteError,
     ["limits.velocity"]),
    ("NaN acceleration limit", dict(limits=Limits(acceleration=np.full(4, np.nan))), so.NonFiniteError,
     ["limits.acceleration"]),
    ("limits not a Limits", dict(limits={"velocity": 1.0}), so.InputError, ["limits"]),
    ("NaN budget", dict(time_budget=float("nan")), so.InputError, ["time_budget"]),
    ("negative budget", dict(time_budget=-1.0), so.InputError, ["time_budget"]),
    ("zero budget", dict(time_budget=0.0), so.InputError, ["time_budget"]),
    ("t_now before t_0", dict(t_now=-0.5), so.DomainError, ["t_now", "-0.5"]),
    ("t_now after t_n", dict(t_now=10.5), so.DomainError, ["t_now", "10.5"]),
    ("NaN t_now", dict(t_now=float("nan")), so.InputError, ["t_now"]),
    ("robot not a Robot", dict(robot="robot"), so.InputError, ["robot"]),
    ("traj not a Trajectory", dict(traj="array"), so.InputError, ["traj"]),
    ("scene not obstacles", dict(scene=42), so.InputError, ["scene"]),
    ("pause_gc not a bool", dict(pause_gc="yes"), so.InputError, ["pause_gc", "'yes'"]),
]


@pytest.mark.parametrize("label, over, exc, fragments", BAD, ids=[b[0] for b in BAD])
def test_bad_input(small, label, over, exc, fragments):
    robot, traj, scene = small
    kw = dict(traj=traj, robot=robot, scene=scene, margin=MARGIN, t_now=T_NOW)
    kw.update(over)
    if kw["traj"] == "traj3":
        kw["traj"] = _traj3()
    elif kw["traj"] == "array":
        kw["traj"] = np.zeros((4, 4))
    args = (kw.pop("traj"), kw.pop("robot"), kw.pop("scene"))
    with pytest.raises(exc) as info:
        avoid(*args, **kw)
    msg = str(info.value)
    for frag in fragments:
        assert frag in msg, (label, msg)


def test_bad_input_through_the_planner(small):
    robot, traj, scene = small
    with pytest.raises(so.InputError, match="margin"):
        Planner(robot, scene, margin=-1.0)
    planner = Planner(robot, scene, margin=MARGIN)
    with pytest.raises(so.ShapeError, match="3 joints but the robot has 4"):
        planner.avoid(_traj3())
    with pytest.raises(so.DomainError, match="t_now"):
        planner.avoid(traj, t_now=11.0)
    with pytest.raises(so.InputError, match="time_budget"):
        planner.avoid(traj, time_budget=float("nan"))
    with pytest.raises(so.InputError, match="name"):
        planner.move_obstacle("no such obstacle", np.eye(4))
    with pytest.raises(so.NonFiniteError):
        planner.move_obstacle(scene.names[0], np.full((4, 4), np.nan))
    assert planner.calls <= 3


@pytest.mark.parametrize("pause", [True, False])
def test_the_collector_is_paused_inside_avoid_only(small, monkeypatch, pause):
    """pause_gc: the cyclic collector is off while avoid() runs (seen from inside the call) and on again after
    it; the answer is the same either way."""
    robot, traj, scene = small
    seen = []
    first_check = Planner._first_check

    def spy(self, *args, **kwargs):
        seen.append(gc.isenabled())
        return first_check(self, *args, **kwargs)

    monkeypatch.setattr(Planner, "_first_check", spy)
    assert gc.isenabled()
    res = Planner(robot, scene, margin=MARGIN, pause_gc=pause).avoid(traj, t_now=T_NOW)
    assert seen == [not pause]
    assert gc.isenabled()
    monkeypatch.setattr(Planner, "_first_check", first_check)
    other = Planner(robot, scene, margin=MARGIN, pause_gc=not pause).avoid(traj, t_now=T_NOW)
    assert res.status is other.status is so.Status.MODIFIED
    assert res.modified_knots == other.modified_knots
    assert np.array_equal(res.displacements, other.displacements)


@pytest.mark.parametrize("pause", [True, False])
def test_no_collection_runs_before_a_paused_avoid_returns(small, monkeypatch, pause):
    """pause_gc: the collection the call's allocations are due runs after avoid() has returned (at the caller's
    next allocation), not inside it -- neither while the planner works nor on the way out; without the pause
    collections run inside the call.  A low threshold makes a collection due many times over in one call."""
    robot, traj, scene = small
    planner = Planner(robot, scene, margin=MARGIN, pause_gc=pause)
    planner.prepare(traj, t_now=T_NOW)
    log = []
    at_start = []
    inner = Planner._avoid

    def spy(self, *args):
        at_start.append(len(log))  # the collections before the planner's work starts (the call's own set-up)
        return inner(self, *args)

    def note(phase, info):
        if phase == "start":
            log.append(info["generation"])

    monkeypatch.setattr(Planner, "_avoid", spy)
    old = gc.get_threshold()
    gc.callbacks.append(note)
    try:
        gc.set_threshold(20, 10, 10)
        res = planner.avoid(traj, t_now=T_NOW)
        inside = len(log) - at_start[0]  # (reading the count allocates no tracked object)
        gc.set_threshold(*old)
    finally:
        gc.set_threshold(*old)
        gc.callbacks.remove(note)
    assert res.status is so.Status.MODIFIED
    if pause:
        assert inside == 0
    else:
        assert inside > 0


def test_the_collector_is_enabled_again_when_avoid_raises(small, monkeypatch):
    robot, traj, scene = small

    def boom(self, *args, **kwargs):
        assert not gc.isenabled()
        raise RuntimeError("boom")

    monkeypatch.setattr(Planner, "_first_check", boom)
    with pytest.raises(RuntimeError, match="boom"):
        Planner(robot, scene, margin=MARGIN).avoid(traj, t_now=T_NOW)
    assert gc.isenabled()


def test_a_collector_the_caller_disabled_stays_disabled(small):
    robot, traj, scene = small
    gc.disable()
    try:
        res = Planner(robot, scene, margin=MARGIN).avoid(traj, t_now=T_NOW)
        assert not gc.isenabled()
    finally:
        gc.enable()
    assert res.status is so.Status.MODIFIED


def test_limits_hold_between_the_samples():
    """Velocity and acceleration limits are judged by guaranteed bounds on every knot interval of the changed
    span: a dense oracle (20001 samples) finds no excess, for limits just above the input's peaks."""
    st = demo_avoid.setup("planar4")
    traj = st.trajectory
    ts = np.linspace(0.0, 10.0, 2001)
    for fv, fa in ((1.2, 2.0), (1.05, 1.5)):
        vmax = fv * np.abs(traj(ts, 1)).max(axis=0)
        amax = fa * np.abs(traj(ts, 2)).max(axis=0)
        res = avoid(traj, st.robot, st.scene, margin=MARGIN, t_now=st.spec.t_now,
                    limits=Limits(velocity=vmax, acceleration=amax))
        if not res.certified:
            assert res.status is so.Status.INFEASIBLE
            continue
        a, b = res.changed_span
        tt = np.linspace(a, b, 20001)
        assert np.all(np.abs(res.trajectory(tt, 1)) <= vmax * (1 + 1e-9))
        assert np.all(np.abs(res.trajectory(tt, 2)) <= amax * (1 + 1e-9))


def test_qp_backend_keeps_one_workspace_per_size():
    """Alternating problem sizes (knot sets of one and two knots) reuse their own set-up workspaces, and
    every answer equals a fresh backend's (to OSQP's tolerance); more rows than a workspace holds set that
    size up again."""
    from splineopt.planner.qp import OSQPBackend

    rng = np.random.default_rng(31)

    def problem(nv, nc):
        A = rng.normal(size=(nc, nv))
        return 2.0 * np.eye(nv), rng.normal(size=nv), A, -np.abs(rng.normal(size=nc)) - 0.1, np.full(nc, np.inf)

    backend = OSQPBackend()
    sizes = [(7, 20), (14, 30), (7, 25), (14, 10), (7, 20)]
    for nv, nc in sizes:
        P, q, A, lo, hi = problem(nv, nc)
        status, x = backend.solve(P, q, A, lo, hi)
        ref_status, ref = OSQPBackend().solve(P, q, A, lo, hi)
        assert status == ref_status == "solved"
        assert np.allclose(x, ref, atol=1e-4)
        assert np.all(A @ x >= lo - 1e-4)
    assert backend.setups == 2
    P, q, A, lo, hi = problem(7, 3 * OSQPBackend.MIN_ROWS)
    assert backend.solve(P, q, A, lo, hi)[0] == "solved"
    assert backend.setups == 3


def test_a_larger_knot_set_starts_from_the_violations_the_smaller_one_found(monkeypatch):
    """When one knot cannot fix a conflict, the next knot set of the same interval gets the violated times
    the first attempt found as witnesses from its first QP on (scene 56 of the avoid suite: one knot turns
    infeasible, two or three fix it), and the answer is certified."""
    from _oracles import load_avoid_suite

    from splineopt.planner.core import Planner as _Planner

    suite = load_avoid_suite()
    b = suite.build(suite.make_scene(56))
    planner = so.Planner(b.robot, so.Scene([]), margin=suite.MARGIN)
    planner.prepare(b.traj, t_now=b.spec.t_now)
    for o in b.scene.obstacles:
        planner.add_obstacle(o)
    calls = []
    real = _Planner._sqp

    def spy(self, base, knots, interval, *args, learned=None, **kw):
        calls.append((list(knots), list(learned or [])))
        return real(self, base, knots, interval, *args, learned=learned, **kw)

    monkeypatch.setattr(_Planner, "_sqp", spy)
    res = planner.avoid(b.traj, t_now=b.spec.t_now)
    assert res.status is so.Status.MODIFIED and res.certified, res.reason
    assert len(calls) >= 2 and calls[0] == (calls[0][0], [])
    assert len(calls[1][0]) > len(calls[0][0]) and calls[1][1]  # more knots, started from learned times
    lo, hi = b.spec.t_now, float(b.traj.times[-1])
    assert all(lo <= t <= hi for t in calls[1][1])


def test_the_planners_linspace_is_numpys_bit_for_bit():
    """splineopt.planner.linearise.linspace (the grids of the SQP and the limit checks) against np.linspace:
    scalar and array ends, zero and denormal steps, one to 60 points."""
    from splineopt.planner.linearise import linspace

    rng = np.random.default_rng(5)
    for _ in range(3000):
        a = rng.uniform(-10, 10)
        b = a + rng.choice([0.0, rng.uniform(0, 10), 1e-300, 5e-324])
        n = int(rng.integers(1, 60))
        assert np.array_equal(linspace(a, b, n), np.linspace(a, b, n))
        s = np.sort(rng.uniform(0, 10, int(rng.integers(1, 8)) + 1))
        if rng.random() < 0.3:
            s[1] = s[0]
        assert np.array_equal(linspace(s[:-1], s[1:], n), np.linspace(s[:-1], s[1:], n))


def test_unit_responses_evaluated_together_are_those_evaluated_apart():
    """The SQP's unit responses at the witnesses and the limit times come from one evaluation per trajectory
    (Linearisation._unit_phi_many): bit for bit those of one evaluation per group of times."""
    st = demo_avoid.setup("arm7")
    traj = st.trajectory
    pl = Planner(st.robot, st.scene, margin=0.02)
    knots = [3, 4]
    lo, hi = float(traj.times[2]), float(traj.times[6])
    groups = [np.linspace(lo, hi, 9), np.linspace(lo, hi, 21)[::-1].copy(), np.array([0.5 * (lo + hi)])]
    infl = pl._influence(traj, knots, 0.0)
    for use_change in (True, False):  # the engine's unit change, and the unit trajectories
        if not use_change:
            infl._change = None
        together: dict = {}
        pl._unit_phi_many(infl, groups, together)
        for ts in groups:
            base, phi = together[(0, ts.tobytes())]
            apart_base, apart_phi = pl._unit_phi(infl, ts, 0, None)
            np.testing.assert_array_equal(base, apart_base)
            np.testing.assert_array_equal(phi, apart_phi)
            assert phi.shape == (ts.size, 2) and np.abs(phi).max() > 0.0


@pytest.mark.parametrize("engine", ["bspline", "cubic", "trig3"])
def test_the_unit_responses_are_those_of_the_modified_trajectories(engine):
    """The planner's unit responses φ_r (Planner._influence) against the modified trajectories themselves:
    base.modify(knots, M) − base.modify(knots, 0) equals Σ_r φ_r M_r (every joint alike) to rounding, for
    positions, velocities and accelerations, one to three knots, with and without t_now and a displacement
    profile; the B-spline engine answers from its unit change (no unit trajectory made), the others from
    their unit trajectories."""
    from splineopt.planner.bands import bump_basis

    rng = np.random.default_rng(5)
    ts_k = np.cumsum(np.r_[0.0, rng.uniform(0.3, 0.9, 16)])
    st = demo_avoid.setup("planar4")
    traj = so.plan(ts_k, rng.normal(size=(17, st.robot.dof)), engine=engine)
    pl = Planner(st.robot, so.Scene([]), margin=0.02)
    import splineopt.trajectory.hermite as hermite

    checked = 0
    traj.warm_up()  # the compiled evaluation of the unit change, and (below) its numpy path
    compiled = hermite._eval_kernel
    for knots, t_now, nb in (([7], 0.0, None), ([5, 6], 0.0, None), ([8, 9, 10], float(ts_k[5]) + 0.05, None),
                             ([4, 5, 6, 7, 8], 0.0, 3), ([11], float(ts_k[8]) + 0.1, None)):
        Phi = None if nb is None else bump_basis(traj.times[knots], nb)
        method = "optimal" if engine == "bspline" else None
        pl.method = method
        try:
            infl = pl._influence(traj, knots, t_now, Phi)
        except so.MethodError:
            continue
        if engine == "bspline":
            assert infl._change is not None and infl._units is None
        kw = dict(method=method, criterion=pl.criterion, window=pl.window, t_now=t_now if t_now > 0 else None)
        M = rng.normal(0.0, 0.3, (infl.k, traj.dof))
        moved = traj.modify(knots, M if Phi is None else Phi @ M, **kw)
        zero = traj.modify(knots, np.zeros((len(knots), traj.dof)), **kw)
        s = np.linspace(max(infl.span[0], t_now) - 0.3, infl.span[1] + 0.3, 301)  # and a little outside
        s = s[(s >= traj.times[0]) & (s <= traj.times[-1])]
        for nu in (0, 1, 2):
            want = moved(s, nu) - zero(s, nu)
            scale = max(1.0, float(np.abs(want).max()))
            for kern in (compiled, None):
                hermite._eval_kernel = kern
                try:
                    at, phi = infl.responses([s], nu)[0]
                finally:
                    hermite._eval_kernel = compiled
                np.testing.assert_allclose(at, zero(s, nu), rtol=0, atol=1e-12)
                assert np.abs(phi @ M - want).max() <= 1e-12 * scale
        if engine == "bspline":
            assert infl._units is None  # answered by the unit change alone
        assert moved.changed_span[0] >= infl.span[0] - 1e-12 and moved.changed_span[1] <= infl.span[1] + 1e-12
        checked += 1
    assert checked >= 4


def test_the_conflict_stride_follows_the_knot_spacing():
    """The planner's checks walk conflicts at CONFLICT_STRIDE detect_tol, up to CONFLICT_STRIDE_MAX of them
    where half the mean knot interval is longer; none (the plain check) where detect_tol is time_tol."""
    from splineopt.planner import detection

    st = demo_avoid.setup("arm7")
    pl = Planner(st.robot, st.scene, margin=0.02)
    tol = pl.detect_tol
    sparse = so.plan(np.linspace(0.0, 10.0, 11), np.zeros((11, st.robot.dof)))
    dense = so.plan(np.linspace(0.0, 10.0, 501), np.zeros((501, st.robot.dof)))
    middle = so.plan(np.linspace(0.0, 10.0, 101), np.zeros((101, st.robot.dof)))
    assert pl._stride(sparse) == pytest.approx(detection.CONFLICT_STRIDE_MAX * tol)
    assert pl._stride(dense) == pytest.approx(detection.CONFLICT_STRIDE * tol)
    assert pl._stride(middle) == pytest.approx(0.05)  # half of 0.1 s, between the two
    plain = Planner(st.robot, st.scene, margin=0.02, detect_tol=pl.time_tol)
    assert plain._stride(sparse) is None


def test_compiled_qp_rows_equal_the_numpy_rows():
    """The QP's clearance and limit rows from the compiled kernels (:mod:`splineopt.planner._qp_rows`) against
    the numpy expressions of :mod:`splineopt.planner.linearise`, on random arrays: infinite and below-reach
    distances, NaN and infinite limits, non-zero displacements.  The rows are the same products (equal bit
    for bit); the bounds sum the same terms in another order (equal to rounding)."""
    import splineopt.planner.linearise as lin

    kern = lin.rows_kernels()
    assert kern is not None
    rng = np.random.default_rng(8)
    for _ in range(300):
        W, L, dof, k = (int(rng.integers(1, n)) for n in (12, 9, 8, 4))
        D = rng.uniform(-0.02, 0.12, (W, L))
        D[rng.random((W, L)) < 0.2] = np.inf
        D[rng.random((W, L)) < 0.05] = -np.inf
        GR, phi, m = rng.normal(size=(W, L, dof)), rng.normal(size=(W, k)), rng.normal(size=k * dof)
        reach, need = 0.07, 0.025
        R, lo = kern.clearance_rows(D, GR, phi, reach, need, m)
        wj, li = np.nonzero((D > -np.inf) & (D < reach))
        R0 = (phi[wj][:, :, None] * GR[wj, li][:, None, :]).reshape(wj.size, k * dof)
        assert np.array_equal(R, R0)
        np.testing.assert_allclose(lo, need - D[wj, li] + R0 @ m, rtol=1e-12, atol=1e-12)
        T = int(rng.integers(1, 30))
        val, phl = rng.normal(size=(T, dof)), rng.normal(size=(T, k))
        val[rng.random((T, dof)) < 0.05] = np.nan
        lower, upper = -rng.uniform(0.5, 2.0, dof), rng.uniform(0.5, 2.0, dof)
        lower[rng.random(dof) < 0.3] = -np.inf
        upper[rng.random(dof) < 0.3] = np.inf
        r = 0.6 * np.abs(phl).sum(axis=1)
        Rl, ll, hl = kern.limit_rows(val, phl, r, lower, upper, m, lin.LIMIT_SAFETY)
        near_all = (val - r[:, None] <= lower) | (val + r[:, None] >= upper)
        finite = np.isfinite(lower) | np.isfinite(upper)
        blocks, lows, highs = [], [], []
        for j in (finite & near_all.any(axis=0)).nonzero()[0]:
            near = near_all[:, j]
            B = np.zeros((int(near.sum()), k * dof))
            B[:, j::dof] = phl[near]
            base = val[near, j] - B @ m
            blocks.append(B)
            lows.append(lower[j] + lin.LIMIT_SAFETY - base)
            highs.append(upper[j] - lin.LIMIT_SAFETY - base)
        if blocks:
            assert np.array_equal(Rl, np.concatenate(blocks))
            np.testing.assert_allclose(ll, np.concatenate(lows), rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(hl, np.concatenate(highs), rtol=1e-12, atol=1e-12)
        else:
            assert Rl.shape == (0, k * dof) and ll.size == hl.size == 0


@pytest.mark.parametrize("scene", [0, 4, 24, 44])
def test_the_planners_qp_rows_compiled_or_not_are_the_same(scene, monkeypatch):
    """Every QP of an arm event (avoid suite scenes, one with a moving obstacle and two that need several
    steps or knot sets) and of a planar event with velocity and acceleration limits: the rows the compiled
    kernels form equal the numpy ones (bit for bit at the first step, to rounding after), and those of the
    fused call (:func:`splineopt.planner._qp_rows.witness_rows`) equal the kernels' called one by one, bit
    for bit."""
    from _oracles import load_avoid_suite

    import splineopt.planner.linearise as lin

    suite = load_avoid_suite()
    b = suite.build(suite.make_scene(scene))
    st = demo_avoid.setup("planar4")
    tn = float(st.trajectory.times[-1])
    peak_v = st.trajectory.speed_bound(st.spec.t_now, tn, 1)
    peak_a = st.trajectory.speed_bound(st.spec.t_now, tn, 2)
    # limits just above the trajectory's own peaks: some limit rows within the trust region
    cases = [(b.robot, b.traj, b.scene, b.spec.t_now, None),
             (st.robot, st.trajectory, st.scene, st.spec.t_now,
              Limits(velocity=1.1 * peak_v + 1e-3, acceleration=1.1 * peak_a + 1e-3))]
    real = Planner._constraints
    seen = []

    def both(self, cand, infl, M, witnesses, limit_times, memo=None, rho=None):
        got = real(self, cand, infl, M, witnesses, limit_times, memo, rho)
        # the fused call (witness_rows) forms the same rows as the kernels called one by one, bit for bit
        sep = _rows_one_by_one(monkeypatch, real, self, cand, infl, M, witnesses, limit_times, memo, rho)
        for a, r in zip(got, sep):
            assert a.shape == r.shape and np.array_equal(a, r)
        monkeypatch.setattr(lin, "USE_COMPILED_ROWS", False)
        try:
            ref = real(self, cand, infl, M, witnesses, limit_times, memo, rho)
        finally:
            monkeypatch.setattr(lin, "USE_COMPILED_ROWS", True)
        exact = not M.any()
        for a, r in zip(got, ref):
            assert a.shape == r.shape
            if exact:
                assert np.array_equal(a, r)
            else:
                np.testing.assert_allclose(a, r, rtol=1e-12, atol=1e-12)
        seen.append((got[0].shape[0], exact))
        return got

    monkeypatch.setattr(Planner, "_constraints", both)
    from splineopt.planner import _qp_rows

    limit_kernel, limit_rows_seen = _qp_rows.limit_rows, []

    def counted(*args):
        out = limit_kernel(*args)
        limit_rows_seen.append(out[0].shape[0])
        return out

    monkeypatch.setattr(_qp_rows, "limit_rows", counted)
    for robot, traj, sc, t_now, limits in cases:
        planner = Planner(robot, so.Scene([]), margin=MARGIN, limits=limits)
        planner.prepare(traj, t_now=t_now)
        for o in sc.obstacles:
            planner.add_obstacle(o)
        res = planner.avoid(traj, t_now=t_now)
        assert res.status in (so.Status.MODIFIED, so.Status.INFEASIBLE), res.reason
    assert seen and all(n > 0 for n, _ in seen)
    assert any(limit_rows_seen), "no limit rows formed"


def test_outside_min_is_the_masked_minimum_of_the_first_check_samples():
    """The planner's clearance outside the changed spans equals numpy's masked minimum of the first check's
    samples (t <= a or t >= b for every span), inf with no sample outside, NaN when a kept sample is NaN."""
    from types import SimpleNamespace

    from splineopt.planner.detection import Detection

    def reference(t, d, spans):
        keep = np.ones(t.size, dtype=bool)
        for a, b in spans:
            keep &= (t <= a) | (t >= b)
        return float(d[keep].min()) if keep.any() else math.inf

    rng = np.random.default_rng(4)
    for trial in range(200):
        t = np.sort(rng.uniform(0.0, 10.0, int(rng.integers(0, 40))))
        d = rng.uniform(-0.05, 0.5, t.size)
        if trial % 7 == 3 and t.size:
            d[int(rng.integers(0, t.size))] = np.nan
        spans = [tuple(sorted(rng.uniform(0.0, 10.0, 2))) for _ in range(int(rng.integers(0, 3)))]
        if trial % 5 == 1 and t.size:  # a span ending exactly on a sample keeps that sample
            spans.append((float(t[0]), float(t[-1])))
        report = SimpleNamespace(sample_times=t, sample_clearances=d)
        got, want = Detection._outside_min(report, spans), reference(t, d, spans)
        assert got == want or (math.isnan(got) and math.isnan(want)), (trial, got, want)
