"""Bad input to plan(), Trajectory evaluation, modify() and correction(): the exact exception type of the
splineopt tree and a message that names the argument and the expectation."""

from __future__ import annotations

import numpy as np
import pytest

import splineopt as so

T = np.array([0.0, 1.0, 2.5, 3.0, 4.2, 5.0, 6.1, 7.0])
Q = np.linspace(0.0, 1.0, 16).reshape(8, 2)
NAN, INF = float("nan"), float("inf")


def _t(**changes):
    t = T.copy()
    for k, v in changes.items():
        t[int(k[1:])] = v
    return t


# -- plan() -------------------------------------------------------------------------------------------
PLAN_CASES = [
    # id, kwargs, exception, message fragment
    ("decreasing", dict(times=_t(i2=0.5)), so.KnotError, r"strictly increasing.*decreasing"),
    ("duplicated", dict(times=_t(i2=1.0)), so.KnotError, r"strictly increasing.*duplicated"),
    ("gap 1e-12", dict(times=_t(i2=1.0 + 1e-12)), so.KnotError,
     r"times has an interval .* below the minimum"),
    ("nan in times", dict(times=_t(i3=NAN)), so.NonFiniteError, r"times must be finite"),
    ("inf in times", dict(times=_t(i7=INF)), so.NonFiniteError, r"times must be finite"),
    ("-inf in times", dict(times=_t(i0=-INF)), so.NonFiniteError, r"times must be finite"),
    ("nan in positions", dict(positions=np.where(np.arange(16).reshape(8, 2) == 5, NAN, Q)),
     so.NonFiniteError, r"positions must be finite"),
    ("inf in positions", dict(positions=np.where(np.arange(16).reshape(8, 2) == 0, INF, Q)),
     so.NonFiniteError, r"positions must be finite"),
    ("nan in v0", dict(v0=[0.0, NAN]), so.NonFiniteError, r"v0 must be finite"),
    ("inf in v0", dict(v0=[INF, 0.0]), so.NonFiniteError, r"v0 must be finite"),
    ("nan in vn", dict(vn=[NAN, 0.0]), so.NonFiniteError, r"vn must be finite"),
    ("inf in vn", dict(vn=[0.0, -INF]), so.NonFiniteError, r"vn must be finite"),
    ("one knot", dict(times=[0.0], positions=[[1.0, 2.0]]), so.KnotError, r"at least [23] knots"),
    ("no knot", dict(times=[], positions=np.zeros((0, 2))), so.KnotError, r"at least [23] knots"),
    ("2-D times", dict(times=T.reshape(2, 4)), so.ShapeError, r"times must be 1-D.*\(2, 4\)"),
    ("positions rows", dict(positions=Q[:-1]), so.ShapeError,
     r"times has shape \(8,\).*positions has shape \(7, 2\)"),
    ("positions 1-D rows", dict(positions=Q[:-2, 0]), so.ShapeError, r"\(8,\).*\(6,\)"),
    ("positions 3-D", dict(positions=Q[:, :, None]), so.ShapeError,
     r"positions must be 1-D or 2-D.*\(8, 2, 1\)"),
    ("positions no joint", dict(positions=np.zeros((8, 0))), so.ShapeError,
     r"positions .*at least one joint"),
    ("positions text", dict(positions="abc"), so.ShapeError, r"positions must be a numeric array"),
    ("v0 length", dict(v0=[1.0, 2.0, 3.0]), so.ShapeError, r"v0 must have shape \(2,\).*\(3,\)"),
    ("vn length", dict(vn=[1.0]), so.ShapeError, r"vn must have shape \(2,\).*\(1,\)"),
    ("vn 2-D", dict(vn=[[1.0, 2.0]]), so.ShapeError, r"vn must be .*\(1, 2\)"),
    ("v0 scalar for 2 joints", dict(v0=1.0), so.ShapeError, r"v0 must have shape \(2,\)"),
    ("unknown engine", dict(engine="quintic"), so.MethodError,
     r"engine must be one of 'bspline', 'cubic', 'trig3', 'trig4'; got 'quintic'"),
    ("engine case", dict(engine="BSpline"), so.MethodError, r"engine must be one of .*'BSpline'"),
]


@pytest.mark.parametrize("engine", so.ENGINES)
@pytest.mark.parametrize("case_id,kwargs,exc,match", PLAN_CASES, ids=[c[0] for c in PLAN_CASES])
def test_plan_bad_input(engine, case_id, kwargs, exc, match):
    args = dict(times=T, positions=Q, engine=engine)
    args.update(kwargs)
    with pytest.raises(exc, match=match) as info:
        so.plan(args.pop("times"), args.pop("positions"), **args)
    assert type(info.value) is exc
    assert isinstance(info.value, so.SplineoptError) and isinstance(info.value, ValueError)


# -- evaluation -------------------------------------------------------------------------------------------
EVAL_CASES = [
    ("nu -1", dict(nu=-1), so.DomainError, r"nu must be a derivative order in 0\.\.3, got -1"),
    ("nu 4", dict(nu=4), so.DomainError, r"nu must be a derivative order in 0\.\.3, got 4"),
    ("nu float", dict(nu=1.0), so.InputError, r"nu must be an integer"),
    ("nu bool", dict(nu=True), so.InputError, r"nu must be an integer"),
    ("nu str", dict(nu="1"), so.InputError, r"nu must be an integer"),
    ("nu None", dict(nu=None), so.InputError, r"nu must be an integer"),
    ("before start", dict(t=-1e-9), so.DomainError, r"t must lie in the trajectory's domain .*got -1e-09"),
    ("after end", dict(t=7.0 + 1e-9), so.DomainError, r"t must lie in the trajectory's domain"),
    ("far after end", dict(t=1e9), so.DomainError, r"no extrapolation"),
    ("array outside", dict(t=[1.0, 2.0, 8.5]), so.DomainError, r"domain .*got 8\.5"),
    ("array before", dict(t=np.array([-3.0, 2.0])), so.DomainError, r"domain .*got -3\.0"),
    ("nan scalar", dict(t=NAN), so.NonFiniteError, r"t must be finite"),
    ("nan in array", dict(t=[1.0, NAN]), so.NonFiniteError, r"t must be finite"),
    ("inf scalar", dict(t=INF), so.NonFiniteError, r"t must be finite"),
    ("2-D t", dict(t=[[1.0, 2.0]]), so.ShapeError, r"t must be 1-D"),
    ("text t", dict(t="one"), so.InputError, r"t must be a real number"),
]


@pytest.mark.parametrize("engine", so.ENGINES)
@pytest.mark.parametrize("case_id,kwargs,exc,match", EVAL_CASES, ids=[c[0] for c in EVAL_CASES])
def test_evaluation_bad_input(engine, case_id, kwargs, exc, match):
    traj = so.plan(T, Q, engine=engine)
    args = dict(t=1.5, nu=0)
    args.update(kwargs)
    with pytest.raises(exc, match=match) as info:
        traj(args["t"], args["nu"])
    assert type(info.value) is exc


# -- modify() -----------------------------------------------------------------------------------------------
M = [0.1, -0.1]
MODIFY_CASES = [
    # id, kwargs, exception, message fragment
    ("knot -1", dict(i=-1), so.DomainError, r"i must be a knot index in 0\.\.7, got -1"),
    ("knot n+1", dict(i=8), so.DomainError, r"i must be a knot index in 0\.\.7, got 8"),
    ("knot in list out of range", dict(i=[2, 9], m=[M, M]), so.DomainError, r"0\.\.7, got 9"),
    ("knot float", dict(i=2.0), so.InputError, r"i must be a knot index"),
    ("knot bool", dict(i=True), so.InputError, r"i must be a knot index"),
    ("knot bool in list", dict(i=[2, False], m=[M, M]), so.InputError, r"i must hold integer knot indices"),
    ("knot str", dict(i="2"), so.InputError, r"i must be a knot index"),
    ("knot None", dict(i=None), so.InputError, r"i must be a knot index"),
    ("knot empty", dict(i=[]), so.InputError, r"non-empty"),
    ("knot repeated", dict(i=[3, 3], m=[M, M]), so.InputError, r"must not repeat"),
    ("m too short", dict(m=[0.1]), so.ShapeError, r"m must have shape \(2,\).*got \(1,\)"),
    ("m too long", dict(m=[0.1, 0.2, 0.3]), so.ShapeError, r"m must have shape \(2,\).*got \(3,\)"),
    ("m scalar", dict(m=0.1), so.ShapeError, r"m must have shape \(2,\).*got \(\)"),
    ("m for two knots", dict(i=[2, 5], m=M), so.ShapeError, r"m must have shape \(2, 2\)"),
    ("m rows", dict(i=[2, 5], m=[M]), so.ShapeError, r"m must have shape \(2, 2\).*got \(1, 2\)"),
    ("m 3-D", dict(m=np.zeros((1, 1, 2))), so.ShapeError, r"m must be"),
    ("m nan", dict(m=[NAN, 0.0]), so.NonFiniteError, r"m must be finite"),
    ("m inf", dict(m=[0.0, INF]), so.NonFiniteError, r"m must be finite"),
    ("m nan ndarray", dict(m=np.array([0.0, NAN])), so.NonFiniteError, r"m must be finite"),
    ("m -inf ndarray 2 knots", dict(i=[2, 4], m=np.array([M, [-INF, 0.0]])), so.NonFiniteError,
     r"m must be finite"),
    ("m text", dict(m="ab"), so.ShapeError, r"m must be a numeric array"),
    ("criterion", dict(criterion="L1"), so.MethodError,
     r"criterion must be one of 'S', 'minmax', 'L2'; got 'L1'"),
    ("window 0", dict(window=0), so.InputError, r"window must be an integer >= 1"),
    ("window -2", dict(window=-2), so.InputError, r"window must be an integer >= 1"),
    ("window float", dict(window=1.5), so.InputError, r"window must be an integer"),
    ("window bool", dict(window=True), so.InputError, r"window must be an integer"),
    ("t_now before start", dict(t_now=-0.5), so.DomainError, r"t_now must lie in \["),
    ("t_now after end", dict(t_now=7.5), so.DomainError, r"t_now must lie in \["),
    ("t_now nan", dict(t_now=NAN), so.NonFiniteError, r"t_now must be finite"),
    ("t_now text", dict(t_now="now"), so.InputError, r"t_now must be a real number"),
    ("t_now at the knot", dict(i=3, t_now=3.0), so.DomainError, r"knot 3 .*not after t_now"),
    ("t_now past the knot", dict(i=3, t_now=3.5), so.DomainError, r"knot 3 .*already passed"),
    ("t_now past one of the knots", dict(i=[2, 6], m=[M, M], t_now=2.6), so.DomainError, r"knot 2"),
]


@pytest.mark.parametrize("engine", so.ENGINES)
@pytest.mark.parametrize("case_id,kwargs,exc,match", MODIFY_CASES, ids=[c[0] for c in MODIFY_CASES])
def test_modify_bad_input(engine, case_id, kwargs, exc, match):
    traj = so.plan(T, Q, engine=engine)
    args = dict(i=4, m=M)
    args.update(kwargs)
    with pytest.raises(exc, match=match) as info:
        traj.modify(args.pop("i"), args.pop("m"), **args)
    assert type(info.value) is exc


@pytest.mark.parametrize("engine", so.ENGINES)
@pytest.mark.parametrize("method", ["bogus", "optimal", "one-point", "trig3", "quintic", "local",
                                    "recompute"])
def test_modify_unknown_method_lists_the_valid(engine, method):
    traj = so.plan(T, Q, engine=engine)
    if method in so.METHODS[engine]:
        return  # valid here
    valid = ", ".join(repr(m) for m in so.METHODS[engine])
    with pytest.raises(so.MethodError, match=f"method must be one of {valid} for engine '{engine}'"):
        traj.modify(3, M, method=method)


@pytest.mark.parametrize("method", ["one-point", "three-point"])
def test_modify_method_that_cannot_keep_t_now(method):
    traj = so.plan(T, Q, engine="bspline")
    # knot 5's one-/three-point corrections change the curve from t_3 / t_2 on
    with pytest.raises(so.MethodError, match=r"t_now"):
        traj.modify(5, M, method=method, t_now=4.0)


def test_modify_patch_that_cannot_keep_t_now():
    traj = so.plan(T, Q, engine="cubic")
    with pytest.raises(so.MethodError, match=r"t_now"):
        traj.modify(4, M, method="trig3", t_now=3.5)  # the patch would start at t_3 = 3.0 < t_now
    with pytest.raises(so.MethodError, match=r"recompute.*t_now|t_now.*recompute|t_0, t_now"):
        traj.modify(4, M, method="recompute", t_now=0.5)


def test_optimal_without_admissible_row_refuses():
    traj = so.plan(T, Q, engine="bspline")
    # t_now in (t_3, t_4): no control row that moves q_4 starts at or after t_now
    with pytest.raises(so.MethodError, match=r"knot 4 cannot be corrected"):
        traj.modify(4, M, t_now=3.5)


# -- correction() ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ["cubic", "trig3", "trig4"])
def test_correction_only_for_bspline(engine):
    traj = so.plan(T, Q, engine=engine)
    with pytest.raises(so.MethodError, match=rf"bspline.*'{engine}'"):
        traj.correction(3)


CORRECTION_CASES = [
    ("method", dict(method="bogus"), so.MethodError,
     r"method must be one of 'optimal', 'one-point', 'three-point', 'five-point'"),
    ("criterion", dict(criterion="max"), so.MethodError, r"criterion must be one of"),
    ("window 0", dict(window=0), so.InputError, r"window must be an integer >= 1"),
    ("knot range", dict(i=8), so.DomainError, r"0\.\.7, got 8"),
    ("knot float", dict(i=3.0), so.InputError, r"i must be a knot index"),
    ("several knots", dict(i=[2, 3]), so.InputError, r"\bi\b.*one knot|one knot index"),
    ("t_now past", dict(t_now=3.5), so.DomainError, r"knot 3 .*not after t_now"),
]


@pytest.mark.parametrize("case_id,kwargs,exc,match", CORRECTION_CASES, ids=[c[0] for c in CORRECTION_CASES])
def test_correction_bad_input(case_id, kwargs, exc, match):
    traj = so.plan(T, Q, engine="bspline")
    args = dict(i=3)
    args.update(kwargs)
    with pytest.raises(so.SplineoptError) as info:  # a bare ValueError/TypeError would leak past the tree
        traj.correction(args.pop("i"), **args)
    assert info.match(match)
    assert type(info.value) is exc


# -- the smallest trajectories each engine accepts can be modified ---------------------------------------
@pytest.mark.parametrize("engine", so.ENGINES)
def test_minimum_knot_trajectory_can_be_modified(engine):
    from splineopt.trajectory import MIN_KNOTS

    k = MIN_KNOTS[engine]
    traj = so.plan(np.linspace(0.0, 1.5, k), np.arange(1.0, k + 1.0)[:, None], engine=engine)
    for i in range(k):
        new = traj.modify(i, [0.5])
        assert abs(new(float(traj.times[i]))[0] - (traj(float(traj.times[i]))[0] + 0.5)) <= 1e-12


@pytest.mark.parametrize("engine", ["cubic", "bspline", "trig3", "trig4"])
def test_plan_refuses_times_coarser_than_their_float_spacing(engine):
    # near 1e14 s the float spacing is 1/64 s: 0.5 s intervals hold only 32 representable instants
    with pytest.raises(so.TimeResolutionError, match=r"times: knot spacing 0\.5 s .* float spacing 0\.0156 s"):
        so.plan(1e14 + 0.5 * np.arange(6), np.zeros(6), engine=engine)
    assert issubclass(so.TimeResolutionError, so.KnotError) and issubclass(so.TimeResolutionError, ValueError)
    # the same intervals near 0, and long enough intervals near 1e14, are accepted
    so.plan(0.5 * np.arange(6), np.zeros(6), engine=engine)
    traj = so.plan(1e14 + 2e4 * np.arange(6), np.arange(6.0), engine=engine)
    assert traj(1e14 + 2e4) == pytest.approx(1.0, abs=1e-9)
