"""Fault injection into the collision-aware planner.

Faults go in through the planner's injected seams -- its QP backend (``Planner(qp=...)``) and its clock
(``Planner(clock=...)``) -- and, with ``monkeypatch``, into the OSQP module the default backend uses
(:mod:`splineopt.planner.qp`; the correction LPs reach OSQP through qpsolvers and are untouched), the
B-spline corrections' LP solver, python-fcl's and coal's ``distance``, the proximity engine's ``exact`` and
the planner's ``check``; every patched seam counts its calls and the test asserts it was hit.  Every
fault must end in a failure status (documented in :class:`splineopt.Status`) with the cause in ``reason``:
never an exception, never a certified or ``ok`` result, and the input trajectory stays bit-identical.
"""

from __future__ import annotations

import math
import time
import types

import coal
import fcl
import numpy as np
import osqp
import pytest

import splineopt as so
from splineopt.demo import avoid as demo_avoid
from splineopt.geometry import proximity as proximity_mod
from splineopt.modify import bspline_optimal as _bspline_corrections
from splineopt.planner import Planner, avoid
from splineopt.planner import detection as detection_mod
from splineopt.planner import qp as qp_mod
from splineopt.planner.qp import OSQPBackend

MARGIN = 0.02
FAILURES = (so.Status.INFEASIBLE, so.Status.SOLVER_FAILED, so.Status.CHECK_FAILED, so.Status.BUDGET_EXCEEDED)


@pytest.fixture
def scene():
    """A fresh planar-arm demo scene (fresh trajectory: no correction weights cached in its lineage)."""
    return demo_avoid.setup("planar4")


def _samples(traj) -> list[np.ndarray]:
    ts = np.linspace(float(traj.times[0]), float(traj.times[-1]), 1001)
    return [traj(ts, nu) for nu in range(3)] + [np.array(traj.times), np.array(traj.positions)]


def _run(st, **kw):
    """avoid() on the scene; asserts the result is a failure, not certified, and the input untouched.  The
    OSQP faults below reach the OSQP workspace the default backend falls back to only through an
    :class:`OSQPBackend` of its own: the default's active-set solver answers these problems itself."""
    before = _samples(st.trajectory)
    res = avoid(st.trajectory, st.robot, st.scene, margin=MARGIN, t_now=st.spec.t_now, **kw)
    assert res.status in FAILURES, (res.status, res.reason)
    assert not res.certified and not res.ok
    assert isinstance(res.reason, str) and res.reason
    for a, b in zip(before, _samples(st.trajectory)):
        np.testing.assert_array_equal(a, b)
    return res


def test_the_unfaulted_scene_is_modified(scene):
    """The baseline: without faults the same scene is fixed (so the faults below are what fails it)."""
    res = avoid(scene.trajectory, scene.robot, scene.scene, margin=MARGIN, t_now=scene.spec.t_now)
    assert res.status is so.Status.MODIFIED


# -- the QP solver -------------------------------------------------------------------------------------
def _fake_osqp(monkeypatch, *, status=None, x=None, solve_raises=None, setup_raises=None, update_raises=None):
    """Give splineopt.planner an ``osqp`` whose OSQP answers as told; returns the list of solve calls."""
    calls = []

    class FaultyOSQP(osqp.OSQP):
        def setup(self, *a, **k):
            if setup_raises is not None:
                raise setup_raises
            return super().setup(*a, **k)

        def update(self, *a, **k):
            if update_raises is not None:
                raise update_raises
            return super().update(*a, **k)

        def solve(self, *a, **k):
            calls.append(1)
            if solve_raises is not None:
                raise solve_raises
            real = super().solve(*a, **k)
            xr = np.array(real.x, dtype=float)
            info = types.SimpleNamespace(**{**vars(real.info), "status": status or real.info.status})
            return types.SimpleNamespace(**{**vars(real), "x": xr if x is None else x(xr), "info": info})

    # the backend asks the module for its default algebra too (once per process: maybe in this test)
    monkeypatch.setattr(qp_mod, "osqp", types.SimpleNamespace(OSQP=FaultyOSQP, default_algebra=osqp.default_algebra))
    return calls


def test_osqp_primal_infeasible(scene, monkeypatch):
    calls = _fake_osqp(monkeypatch, status="primal infeasible", x=lambda x: np.full_like(x, np.nan))
    res = _run(scene, qp=OSQPBackend())
    assert calls
    assert res.status is so.Status.INFEASIBLE
    assert "primal infeasible" in res.reason


def test_osqp_inaccurate_without_a_solution(scene, monkeypatch):
    _fake_osqp(monkeypatch, status="solved inaccurate", x=lambda x: np.full_like(x, np.nan))
    res = _run(scene, qp=OSQPBackend())
    assert res.status is so.Status.SOLVER_FAILED
    assert "solved inaccurate" in res.reason


def test_osqp_inaccurate_and_useless(scene, monkeypatch):
    """Inaccurate answers that never help (x = 0: no change): the re-check never certifies, and the reason
    must still carry the solver's words."""
    calls = _fake_osqp(monkeypatch, status="solved inaccurate", x=lambda x: np.zeros_like(x))
    res = _run(scene, qp=OSQPBackend())
    assert calls
    assert res.status in (so.Status.INFEASIBLE, so.Status.SOLVER_FAILED)
    assert "inaccurate" in res.reason


def test_osqp_inaccurate_but_good_is_only_accepted_when_certified(scene, monkeypatch):
    """An inaccurate label on the true answer: the certified re-check decides, so the result is either
    certified by an independent check() or a failure."""
    _fake_osqp(monkeypatch, status="solved inaccurate")
    st = scene
    res = avoid(st.trajectory, st.robot, st.scene, margin=MARGIN, t_now=st.spec.t_now,
                qp=OSQPBackend())
    if res.ok:
        rep = so.check(res.trajectory, st.robot, st.scene, margin=MARGIN, t_span=(st.spec.t_now, 10.0))
        assert rep.certified
    else:
        assert res.status in FAILURES and not res.certified


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_osqp_non_finite_solution(scene, monkeypatch, bad):
    _fake_osqp(monkeypatch, status="solved", x=lambda x: np.full_like(x, bad))
    res = _run(scene, qp=OSQPBackend())
    assert res.status is so.Status.SOLVER_FAILED
    assert "OSQP" in res.reason
    # "OSQP: solved" alone would not say what went wrong
    assert "finite" in res.reason.lower() or "nan" in res.reason.lower(), res.reason


def test_osqp_solve_raises(scene, monkeypatch):
    _fake_osqp(monkeypatch, solve_raises=RuntimeError("osqp exploded"))
    res = _run(scene, qp=OSQPBackend())
    assert res.status is so.Status.SOLVER_FAILED
    assert "osqp exploded" in res.reason


def test_osqp_update_raises(scene, monkeypatch):
    _fake_osqp(monkeypatch, update_raises=ValueError("update rejected the data"))
    res = _run(scene, qp=OSQPBackend())
    assert res.status is so.Status.SOLVER_FAILED
    assert "update rejected the data" in res.reason


def test_osqp_setup_raises(scene, monkeypatch):
    _fake_osqp(monkeypatch, setup_raises=ValueError("setup rejected the problem"))
    res = _run(scene, qp=OSQPBackend())
    assert res.status is so.Status.SOLVER_FAILED
    assert "setup rejected the problem" in res.reason


def _fake_active_set(monkeypatch, answer):
    """Give the default backend an active-set kernel whose every call ``answer()``s; returns its calls."""
    from splineopt.planner import _dense_qp

    calls = []

    def qp_kernel(*a):
        calls.append(1)
        return answer()

    fake = types.SimpleNamespace(SOLVED=_dense_qp.SOLVED, INFEASIBLE=_dense_qp.INFEASIBLE,
                                 UNDECIDED=_dense_qp.UNDECIDED, UNUSABLE=_dense_qp.UNUSABLE, qp_kernel=qp_kernel)
    monkeypatch.setattr(qp_mod, "_KERNEL", fake)
    return calls


def test_active_set_undecided_falls_back_to_a_faulty_osqp(scene, monkeypatch):
    """The default backend's active-set solver undecided on every problem hands each to its OSQP workspace;
    an OSQP that raises there ends the call as SOLVER_FAILED in OSQP's words."""
    from splineopt.planner import _dense_qp

    kernel_calls = _fake_active_set(monkeypatch, lambda: (_dense_qp.UNDECIDED, 0))
    osqp_calls = _fake_osqp(monkeypatch, solve_raises=RuntimeError("osqp exploded"))
    res = _run(scene)
    assert kernel_calls and osqp_calls
    assert res.status is so.Status.SOLVER_FAILED
    assert "osqp exploded" in res.reason


def test_active_set_kernel_raises(scene, monkeypatch):
    def boom():
        raise RuntimeError("active-set kernel exploded")

    calls = _fake_active_set(monkeypatch, boom)
    res = _run(scene)
    assert calls
    assert res.status is so.Status.SOLVER_FAILED
    assert "active-set kernel exploded" in res.reason


@pytest.mark.parametrize("answer, status, words", [
    (("primal infeasible", None), so.Status.INFEASIBLE, "primal infeasible"),
    (("dual infeasible", None), so.Status.INFEASIBLE, "dual infeasible"),
    (("solved inaccurate", None), so.Status.SOLVER_FAILED, "solved inaccurate"),
    (("maximum iterations reached", None), so.Status.SOLVER_FAILED, "maximum iterations reached"),
    (("unsolved", None), so.Status.SOLVER_FAILED, "unsolved"),
])
def test_qp_backend_answers(scene, answer, status, words):
    calls = []

    class Backend:
        def solve(self, *a):
            calls.append(1)
            return answer

    res = _run(scene, qp=Backend())
    assert calls
    assert res.status is status
    assert words in res.reason


def test_qp_backend_raises(scene):
    calls = []

    class Backend:
        def solve(self, *a):
            calls.append(1)
            raise RuntimeError("qp backend exploded")

    res = _run(scene, qp=Backend())
    assert calls
    assert res.status is so.Status.SOLVER_FAILED
    assert "qp backend exploded" in res.reason


def test_correction_lp_solver_fails(scene, monkeypatch):
    """The optimal B-spline correction solves an LP through qpsolvers; its failure inside avoid() is a
    solver failure too (avoid's docstring: never raises for solver failures)."""

    calls = []

    def boom(*a, **k):
        calls.append(1)
        raise RuntimeError("lp exploded")

    monkeypatch.setattr(_bspline_corrections, "CLOSED_FORM", False)  # else no LP solver is called at all
    monkeypatch.setattr(_bspline_corrections.qpsolvers, "solve_problem", boom)
    res = _run(scene)
    assert calls
    assert res.status is so.Status.SOLVER_FAILED
    assert "lp exploded" in res.reason


# -- the collision backend -----------------------------------------------------------------------------
def _fault_fcl(monkeypatch, mode, after=None):
    """Patch the distance backends: python-fcl's distance gives a 'nan' distance, 'nan-witness' points, or
    raises ('raise'); coal raises or answers NaN, so that the engine falls back to the faulty FCL; the
    compiled GJK asked before them declines.  With ``after`` a dict {"armed": bool}, the faults are active
    only once armed."""
    real = fcl.distance
    real_coal = coal.distance

    def faulty_coal(*args):
        if after is not None and not after["armed"]:
            return real_coal(*args)
        if mode == "raise":
            raise RuntimeError("fcl exploded (coal too)")
        return math.nan

    monkeypatch.setattr(coal, "distance", faulty_coal)

    def faulty(o1, o2, request, result):
        if after is not None and not after["armed"]:
            return real(o1, o2, request, result)
        if mode == "raise":
            raise RuntimeError("fcl exploded")
        d = real(o1, o2, request, result)
        if mode == "nan":
            return math.nan
        result.nearest_points = [np.full(3, np.nan), np.full(3, np.nan)]
        return d

    monkeypatch.setattr(fcl, "distance", faulty)
    # the compiled GJK (asked before coal for separated convex pairs) declines once armed, as it does on
    # non-finite data, so the faulty backends answer
    from splineopt.geometry import gjk_pairs
    from splineopt.geometry.compiled_sample import CompiledSample

    real_exact, real_distance = gjk_pairs.exact, gjk_pairs.distance
    monkeypatch.setattr(gjk_pairs, "exact", lambda *a: real_exact(*a) if after is not None and not after["armed"]
                        else None)
    monkeypatch.setattr(gjk_pairs, "distance", lambda *a: real_distance(*a) if after is not None
                        and not after["armed"] else None)
    if after is None:
        monkeypatch.setattr(CompiledSample, "FAST_PAIRS", False)
    else:  # the sweeps' compiled pair measure declines once armed: their pairs go to the faulty backends
        real_pair = CompiledSample._fast_pair
        monkeypatch.setattr(CompiledSample, "_fast_pair", lambda self, *a: real_pair(self, *a)
                            if not after["armed"] else None)
        monkeypatch.setattr(CompiledSample, "USE_LOOP", False)


@pytest.mark.parametrize("mode, words", [("nan", "non-finite"), ("nan-witness", ""), ("raise", "fcl exploded")])
def test_check_reports_backend_faults(scene, monkeypatch, mode, words):
    """check() is documented never to raise for FCL failures: certified=False and a reason."""
    _fault_fcl(monkeypatch, mode)
    rep = so.check(scene.trajectory, scene.robot, scene.scene, margin=MARGIN, t_span=(scene.spec.t_now, 10.0))
    assert not rep.certified
    assert rep.reason and words in rep.reason


@pytest.mark.parametrize("mode", ["nan", "nan-witness", "raise"])
def test_avoid_with_backend_faults(scene, monkeypatch, mode):
    _fault_fcl(monkeypatch, mode)
    res = _run(scene)
    assert res.status in (so.Status.CHECK_FAILED, so.Status.INFEASIBLE)


def test_avoid_with_an_engine_failure(scene, monkeypatch):
    def exact(self, e, p):
        raise so.CollisionBackendError("injected backend failure")

    monkeypatch.setattr(proximity_mod.ProximityEngine, "exact", exact)
    res = _run(scene)
    assert res.status is so.Status.CHECK_FAILED
    assert "injected backend failure" in res.reason


@pytest.mark.parametrize("mode", ["nan", "nan-witness", "raise"])
def test_backend_fault_after_the_first_check(scene, monkeypatch, mode):
    """The backend fails only once the first check is done: during the end tests, the linearisation and
    the re-checks.  Still a failure status, never an exception."""
    armed = {"armed": False}
    real_check = detection_mod.check  # the first check of avoid() (splineopt.planner.detection)

    def check_then_arm(*a, **k):
        rep = real_check(*a, **k)
        armed["armed"] = True
        return rep

    monkeypatch.setattr(detection_mod, "check", check_then_arm)
    _fault_fcl(monkeypatch, mode, after=armed)
    res = _run(scene)
    assert armed["armed"]
    assert res.status in (so.Status.CHECK_FAILED, so.Status.INFEASIBLE)


# -- the time budget -----------------------------------------------------------------------------------
class _Clock:
    """The planner's injected clock (``clock=_Clock().perf_counter``): real time until ``expire()``, then a
    day later; counts its reads."""

    def __init__(self) -> None:
        self.offset = 0.0
        self.reads = 0

    def perf_counter(self) -> float:
        self.reads += 1
        return time.perf_counter() + self.offset

    def expire(self) -> None:
        self.offset = 86400.0


def test_budget_expires_after_the_first_qp(scene, monkeypatch):
    clock = _Clock()
    real = OSQPBackend()

    class Backend:
        def solve(self, *a):
            out = real.solve(*a)
            clock.expire()
            return out

    st = scene
    before = _samples(st.trajectory)
    res = avoid(st.trajectory, st.robot, st.scene, margin=MARGIN, t_now=st.spec.t_now, time_budget=10.0,
                clock=clock.perf_counter, qp=Backend())
    assert clock.offset > 0.0  # the backend was called: the clock expired
    for a, b in zip(before, _samples(st.trajectory)):
        np.testing.assert_array_equal(a, b)
    if res.status is so.Status.MODIFIED:  # the first QP answer was already certified: that is allowed
        assert res.certified
        return
    assert res.status is so.Status.BUDGET_EXCEEDED, (res.status, res.reason)
    assert "budget" in res.reason
    if res.certified:
        rep = so.check(res.trajectory, st.robot, st.scene, margin=MARGIN, t_span=(st.spec.t_now, 10.0))
        assert rep.certified
    else:
        assert res.trajectory is st.trajectory


def test_budget_expires_after_the_first_check(scene, monkeypatch):
    clock = _Clock()
    real_check = detection_mod.check  # the first check of avoid()

    def check_then_expire(*a, **k):
        rep = real_check(*a, **k)
        clock.expire()
        return rep

    monkeypatch.setattr(detection_mod, "check", check_then_expire)
    res = _run(scene, time_budget=10.0, clock=clock.perf_counter)
    assert clock.offset > 0.0  # the check seam was hit
    assert res.status is so.Status.BUDGET_EXCEEDED
    assert res.trajectory is scene.trajectory
    assert res.iterations == 0


def _back_and_forth():
    """The planar demo there and back (20 s, 21 knots) with a ball near the tip at 4 s and at 16 s: two
    conflicts whose fixes do not overlap."""
    spec = demo_avoid.SCENES["planar4"]
    rob = so.models.robot("planar4")
    w = np.array(spec.waypoints)
    q = np.vstack([w, w[-2::-1]])
    traj = so.plan(np.arange(21.0), q)
    obs = []
    for t in (4.0, 16.0):
        H = np.eye(4)
        H[:3, 3] = 1.05 * rob.fk(traj(t))["tool"][:3, 3]
        obs.append(so.Obstacle.sphere(0.06, pose=H, name=f"ball{int(t)}"))
    return rob, traj, so.Scene(obs)


def test_budget_expires_between_two_fixes(monkeypatch):
    rob, traj, sc = _back_and_forth()
    groups = []
    real_fix = Planner._fix
    clock = _Clock()

    def fix_then_expire(self, *a):
        att = real_fix(self, *a)
        groups.append(att.certified)
        if att.certified:
            clock.expire()
        return att

    baseline = avoid(traj, rob, sc, margin=MARGIN, t_now=2.0)
    assert baseline.status is so.Status.MODIFIED, baseline.reason
    monkeypatch.setattr(Planner, "_fix", fix_then_expire)
    before = _samples(traj)
    res = avoid(traj, rob, sc, margin=MARGIN, t_now=2.0, time_budget=10.0, clock=clock.perf_counter)
    assert groups == [True]  # the first conflict was fixed, then the budget ran out
    assert res.status is so.Status.BUDGET_EXCEEDED
    for a, b in zip(before, _samples(traj)):
        np.testing.assert_array_equal(a, b)
    # honest: the returned trajectory is certified iff check() certifies it; the documented contract is
    # "the best certified trajectory found so far (the input if none)"
    rep = so.check(res.trajectory, rob, sc, margin=MARGIN, t_span=(2.0, 20.0))
    assert res.certified == rep.certified
    assert res.certified or res.trajectory is traj, "a partly fixed, uncertified trajectory was returned"


def test_a_check_that_stops_early_never_leads_to_modified(scene, monkeypatch):
    """The first check finds a conflict, then the backend fails once before the end of the span: the rest of
    the trajectory is unknown, so avoid() must not fix the conflict it saw and report the result clear (the
    re-checks of the changed span would pass: the backend works again)."""
    real = proximity_mod.ProximityEngine.exact
    calls = {"n": 0, "limit": math.inf}

    def exact_then_fail(self, e, p):  # one failure, late in the first sweep; fine again afterwards
        calls["n"] += 1
        if calls["n"] == calls["limit"] + 1:
            raise so.CollisionBackendError("injected failure late in the sweep")
        return real(self, e, p)

    monkeypatch.setattr(proximity_mod.ProximityEngine, "exact", exact_then_fail)
    # the queries of avoid()'s own first check, unfaulted (a plain check of the span counts others)
    first = detection_mod.Detection._first_check
    seen: list = []

    def counted(self, *args, **kwargs):
        n0 = calls["n"]
        report = first(self, *args, **kwargs)
        seen.append((calls["n"] - n0, report))
        return report

    monkeypatch.setattr(detection_mod.Detection, "_first_check", counted)
    avoid(scene.trajectory, scene.robot, scene.scene, margin=MARGIN, t_now=scene.spec.t_now)
    n_first, full = seen[0]
    assert full.complete and full.conflicts
    calls["n"], calls["limit"] = 0, int(0.8 * n_first)  # fail after the conflict, before the first check's end
    seen.clear()
    res = _run(scene)
    rep = seen[0][1]
    assert calls["n"] > calls["limit"], "the failure was not injected"
    assert not rep.complete and not rep.certified and rep.conflicts
    assert res.status is so.Status.CHECK_FAILED and not res.certified
    assert "injected failure" in res.reason
