"""Collision-aware local modification: ``avoid()`` and the real-time :class:`Planner`.

The algorithm (a sequential QP over knot displacements):

1. :func:`splineopt.check` finds the conflicts on [t_now, t_n] with certified clearance between samples.
2. For each conflict interval the candidate knots are those whose correction span meets it, nearest first;
   one knot is tried, then two and three jointly when fewer cannot fix it.
3. The change of the trajectory is affine in the displacements M (k knots × dof) for every method:
   q_M(s) = q_0(s) + Σ_r φ_r(s) M_r, with φ_r the correction's influence (the same for every joint).  At
   witness samples s the clearance is linearised, d + nᵀ J (q_M(s) − q_M⁰(s)) ≥ margin + buffer, with the
   witness normal n and the point Jacobian J of the closest link point; joint position, velocity and
   acceleration limits at samples of the changed span are linear in M as well; a box trust region bounds
   the step.  A QP (:mod:`splineopt.planner.qp`) minimises the weighted ‖M‖² subject to them.
4. The chosen engine applies M locally (:meth:`Trajectory.modify`); the changed span is re-checked with
   certification; new violations become witnesses of the next iteration.

Outside the changed spans the trajectory is bit-for-bit the input, so the first check's certificate holds
there; inside them the re-check certifies.  Nothing on [t_0, t_now] ever changes.

Thread safety: a :class:`Planner` owns its QP solver's workspace and caches and must not be shared between
threads; the collision objects of one Robot/Scene pair are shared, so give each thread its own Robot and
Scene objects.
"""

from __future__ import annotations

import logging
import math
import numbers
import time
from typing import Any, Callable

import numpy as np

from .._validation import as_bool, as_float, as_float_array
from ..errors import CollisionBackendError, DomainError, InputError, MethodError, ShapeError, SolverError
from ..geometry.certify import check
from ..geometry.config_radii import warm
from ..geometry.obstacles import as_scene
from ..geometry.reports import CheckReport
from ..geometry.robot import Robot
from ..trajectory import CRITERIA, METHODS, Trajectory
from .bands import BAND_MIN_KNOTS, BAND_PAD, BAND_PROFILES, band_method, bump_basis
from .certificates import Certificates
from .detection import Detection, _remaining
from .gc_pause import call_paused
from .linearise import Linearisation, linspace, rows_kernels
from .qp import ActiveSetBackend, QPBackend
from .results import Attempt, AvoidResult, Limits, check_limits, displacements_at
from .scene_keeping import SceneKeeping
from .status import Status

__all__ = ["avoid", "Planner", "DEFAULT_TIME_BUDGET"]

logger = logging.getLogger(__name__)


class Planner(SceneKeeping, Detection, Linearisation):
    """A real-time collision-avoidance planner for one robot and scene.

    Keeps what can be kept between calls: the correction weights (in each trajectory lineage), the
    influence functions of the knots it modified, and its QP solver's set-up workspaces across calls.

    Parameters
    ----------
    robot : Robot
    scene : Scene
        (an Obstacle or a list of obstacles is accepted.)
    margin : float
        Required clearance [m], >= 0.
    method, criterion, window
        The local modification to apply (see :meth:`Trajectory.modify`); ``method=None`` takes the
        engine's default, ``"optimal"`` for B-splines.
    limits : Limits, optional
        Velocity / acceleration limits to respect (and joint position limits unless disabled).
    max_knots : int
        Knot sets of 1 .. max_knots nearest knots are tried in turn; a conflict spanning more knots than that
        gets one more try with as many knots as it spans plus two (at most 12).
    max_iterations : int
        Most QP iterations per knot set.
    trust_region : float
        Largest change of a displacement per iteration [rad].
    buffer : float
        Extra clearance [m] the linearised constraints ask for beyond ``margin`` (absorbs curvature; the
        default 5 mm also lengthens the certified steps of the re-checks: on the bundled suite it needs
        about a quarter fewer samples than 3 mm at the same success rate).
    activation : float
        Pairs within ``margin + activation`` [m] of the obstacle at a witness sample get a constraint.
    witness_samples : int
        Samples per conflict interval for the first linearisation.
    weights : array_like, shape (dof,), optional
        Per-joint weights of the objective (default ones).  The QP minimises the weighted mean squared
        change of the trajectory over the changed span, Σ_j w_j mean_s Δq_j(s)², a weighted ‖M‖² whose
        metric is the corrections' influence (it counts the effect on neighbouring knots too).
    time_tol : float
        Time resolution of the checks [s].
    detect_tol : float
        Time resolution [s] of the first check of an :meth:`avoid` call, the one that finds the conflicts:
        their ends are located to it, and the stretches it cannot certify at this resolution are checked
        again at ``time_tol`` (so the certificate is the same as at ``time_tol``; the conflict intervals
        may be up to ``detect_tol`` wider).  Values below ``time_tol`` act as ``time_tol``.
    self_collision : bool
        Certify (and keep) the clearance between the robot's own links too (see :func:`splineopt.check`).
    self_margin : float
        Required clearance between the robot's own links [m], >= 0.
    clock : callable, optional
        The wall clock [s] the budget and the timings are read from (default ``time.perf_counter``).
    qp : QPBackend, optional
        The QP solver (default: :class:`~splineopt.planner.qp.ActiveSetBackend`, a dense active-set solver with
        a persistent, warm-started OSQP workspace as its fallback).
    pause_gc : bool
        Pause Python's cyclic garbage collector during :meth:`avoid` (:mod:`~splineopt.planner.gc_pause`): the
        collection its allocations are due runs at the caller's next allocation, never inside the answer.
        A collector already disabled stays so; other threads' collections wait for the call too.
    """

    def __init__(self, robot: Robot, scene: Any, *, margin: float = 0.02, method: str | None = None,
                 criterion: str = "S", window: int = 2, limits: Limits | None = None, max_knots: int = 3,
                 max_iterations: int = 8, trust_region: float = 0.6, buffer: float = 0.005,
                 activation: float = 0.05, witness_samples: int = 9, weights: Any = None,
                 time_tol: float = 1e-3, detect_tol: float = 0.01, self_collision: bool = True,
                 self_margin: float = 0.0,
                 clock: Callable[[], float] | None = None, qp: QPBackend | None = None,
                 pause_gc: bool = True) -> None:
        if not isinstance(robot, Robot):
            raise InputError(f"robot must be a splineopt.Robot, got {type(robot).__name__}")
        self.robot = robot
        self.scene = as_scene(scene)
        self.margin = as_float("margin", margin, minimum=0.0)
        if method is not None and method not in _ALL_METHODS:
            raise MethodError(f"method must be one of {', '.join(map(repr, _ALL_METHODS))} or None (the "
                              f"engine's default); got {method!r}")
        if criterion not in CRITERIA:
            raise MethodError(f"criterion must be one of {', '.join(map(repr, CRITERIA))}; got {criterion!r}")
        self.method = method
        self.criterion = criterion
        self.window = _positive_int("window", window)
        self.limits = check_limits(limits, robot.dof)
        self.max_knots = _positive_int("max_knots", max_knots)
        self.max_iterations = _positive_int("max_iterations", max_iterations)
        self.trust_region = as_float("trust_region", trust_region, minimum=0.0, allow_equal=False)
        self.buffer = as_float("buffer", buffer, minimum=0.0)
        self.activation = as_float("activation", activation, minimum=0.0)
        self.witness_samples = _positive_int("witness_samples", witness_samples)
        self.time_tol = as_float("time_tol", time_tol, minimum=0.0, allow_equal=False)
        self.detect_tol = as_float("detect_tol", detect_tol, minimum=0.0, allow_equal=False)
        self.self_collision = bool(self_collision)
        self.pause_gc = as_bool("pause_gc", pause_gc)
        self.self_margin = as_float("self_margin", self_margin, minimum=0.0)
        w = np.ones(robot.dof) if weights is None else as_float_array("weights", weights, ndim=1)
        if w.shape != (robot.dof,) or np.any(w <= 0):
            raise ShapeError(f"weights must have shape ({robot.dof},) with positive entries, got {w}")
        self.weights = np.array(w, dtype=float)  # a copy, read-only: its diagonal matrix is kept (_weight_diag)
        self.weights.setflags(write=False)
        self._qp: QPBackend = ActiveSetBackend() if qp is None else qp
        self._clock: Callable[[], float] = time.perf_counter if clock is None else clock
        self.certificates = Certificates()
        warm()  # the sweep's compiled loops, once per process: never inside a call's time budget
        rows_kernels()  # and the QP rows'
        self._subscenes: dict[tuple[int, ...], Any] = {}
        self._seen: Any = None  # (a weak reference to) the last trajectory prepared or answered
        self.calls = 0

    # -- the main entry -------------------------------------------------------------------------------
    def avoid(self, traj: Trajectory, *, t_now: float = 0.0, time_budget: float | None = None) -> AvoidResult:
        """Bend ``traj`` locally so that it keeps ``margin`` from the scene on [t_now, t_n].

        Parameters
        ----------
        traj : Trajectory
        t_now : float
            The robot is at ``t_now`` [s]; [t_0, t_now] is never changed.
        time_budget : float, optional
            Wall-clock budget [s] (default :data:`DEFAULT_TIME_BUDGET`; ``math.inf`` for none).  Every phase
            watches it (the certified checks before every evaluation); when spent, the input trajectory
            is returned, not certified, with ``BUDGET_EXCEEDED``.  The call returns within the budget plus
            the cost of the step under way (one QP, one modification, one run of a check's compiled driver:
            about 1-10 ms, or about a quarter of the budget left at that run's start, see :func:`check`).
        """
        return call_paused(self.pause_gc, self._avoid, traj, t_now, time_budget)

    def _avoid(self, traj: Trajectory, t_now: float, time_budget: float | None) -> AvoidResult:
        if isinstance(traj, Trajectory):
            traj.warm_up()  # the compiled speed bound, once per process: never inside the time budget
        t_wall = self._clock()
        self.calls += 1
        timings = dict(check=0.0, linearise=0.0, qp=0.0, modify=0.0, recheck=0.0, total=0.0)
        if not isinstance(traj, Trajectory):
            raise InputError(f"traj must be a splineopt.Trajectory, got {type(traj).__name__}")
        if traj.dof != self.robot.dof:
            raise ShapeError(f"traj has {traj.dof} joints but the robot has {self.robot.dof}")
        if self.method is not None and self.method not in METHODS[traj.engine]:
            raise MethodError(f"method {self.method!r} does not apply to a {traj.engine!r} trajectory; use one of "
                              f"{', '.join(map(repr, METHODS[traj.engine]))} or None")
        t_now = as_float("t_now", t_now)
        self._saw(traj)
        t0, tn = float(traj.times[0]), float(traj.times[-1])
        if not t0 <= t_now <= tn:
            raise DomainError(f"t_now must lie in the trajectory's domain [{t0!r}, {tn!r}] s, got {t_now!r}")
        if time_budget is None:
            time_budget = DEFAULT_TIME_BUDGET
        if isinstance(time_budget, (int, float)) and time_budget == math.inf:
            deadline = math.inf
        else:
            deadline = t_wall + as_float("time_budget", time_budget, minimum=0.0, allow_equal=False)
        dof = traj.dof
        empty = np.zeros((0, dof))

        def result(status: Status, tr: Trajectory, knots: list[int], M: np.ndarray | None, certified: bool,
                   clearance: float, iterations: int, reason: str | None, span=None,
                   report: CheckReport | None = None) -> AvoidResult:
            """The answer; ``M`` None: the displacements of ``knots`` from ``traj`` to ``tr`` (derived, with the
            affected knots, when the caller first asks: :class:`AvoidResult`)."""
            timings["total"] = self._clock() - t_wall
            return AvoidResult(status, tr, tuple(knots), M, clearance, certified, iterations, dict(timings),
                               reason, span, None, report, source=traj)

        def run() -> AvoidResult:
            if len(self.scene) == 0 and not self.self_collision:
                return result(Status.CLEAR, traj, [], empty, True, math.inf, 0, None)

            tc = self._clock()
            need, need_self, kept = self._uncovered(traj, t_now, tn)
            spans: list[tuple[float, float]] = []
            lineage = self._swept_of(traj)

            def swept_for(tr: Trajectory, extra: tuple[float, float] | None = None) -> Any:
                """Swept spheres for ``tr``, which equals ``traj`` outside ``spans`` and ``extra``."""
                if lineage is None:
                    return None
                sw, span0 = lineage
                hull = _hull([span0] + spans + [extra])
                return sw if hull is None else sw.moved(tr, hull)

            report = self._first_check(traj, need, need_self, t_now, tn, deadline, swept_for(traj))
            timings["check"] += self._clock() - tc
            if report.certified:
                clear = min(report.min_clearance, kept)
                for o in need:
                    self.certificates.add(traj, self._obstacle_key(o), t_now, tn, report.min_clearance)
                if need_self:
                    self.certificates.add(traj, self.certificates.self_key(self.self_margin, self.time_tol),
                                          t_now, tn, report.min_self_clearance)
                return result(Status.CLEAR, traj, [], empty, True, clear, 0, None, report=report)
            if report.budget_exceeded:
                return result(Status.BUDGET_EXCEEDED, traj, [], empty, False, report.min_clearance, 0,
                              report.reason, report=report)
            if not report.complete:  # the sweep stopped early: nothing after the stop is known
                return result(Status.CHECK_FAILED, traj, [], empty, False, report.min_clearance, 0,
                              report.reason or "the check did not cover [t_now, t_n]", report=report)
            intervals = [(c.t_start, c.t_end) for c in report.conflicts] + list(report.uncovered)
            if not intervals:
                return result(Status.CHECK_FAILED, traj, [], empty, False, report.min_clearance, 0,
                              report.reason or "the check could not certify the trajectory", report=report)
            # the fixed ends
            if min(a for a, _ in intervals) <= t_now + self.time_tol and self._violated_at(traj(t_now), t_now):
                return result(Status.START_IN_COLLISION, traj, [], empty, False, report.min_clearance, 0,
                              f"the robot is closer than the margin {self.margin} m at t_now = {t_now} s",
                              report=report)
            if max(b for _, b in intervals) >= tn - self.time_tol and self._violated_at(traj(tn), tn):
                return result(Status.GOAL_IN_COLLISION, traj, [], empty, False, report.min_clearance, 0,
                              f"the goal configuration q(t_n) is closer than the margin {self.margin} m",
                              report=report)

            cur = traj
            knots_all: dict[int, np.ndarray] = {}
            rechecks: list[CheckReport] = []
            iterations = 0
            for a, b in sorted(_merge(intervals, max(self.detect_tol, self.time_tol))):
                if self._clock() > deadline:
                    break
                if spans and spans[-1][1] > a:  # an earlier group's change reached here: is it still in conflict?
                    tc = self._clock()
                    pre = check(cur, self.robot, self.scene, margin=self.margin, t_span=(max(a, t_now), min(b, tn)),
                                time_tol=self.time_tol, time_budget=_remaining(deadline, self._clock),
                                swept=swept_for(cur), conflict_step=self._stride(cur), **self._check_kw)
                    timings["recheck"] += self._clock() - tc
                    if pre.certified:
                        continue
                attempt = self._fix(cur, (a, b), t_now, timings, deadline)
                iterations += attempt.iterations
                if not attempt.certified:
                    status = attempt.status or Status.INFEASIBLE
                    if status is Status.INFEASIBLE and self._clock() > deadline:
                        status = Status.BUDGET_EXCEEDED
                    # out of budget, the best certified state is the input (a partial fix is not certified)
                    best = traj if status is Status.BUDGET_EXCEEDED else attempt.traj
                    k_out = [] if best is traj else sorted(set(knots_all) | set(attempt.knots))
                    M_out = displacements_at(traj, best, k_out)
                    span = _hull(spans + ([best.changed_span] if best is attempt.traj and best.changed_span else []))
                    return result(status, best, k_out, M_out, False, report.min_clearance, iterations,
                                  attempt.reason, span, report)
                cur = attempt.traj
                for k in attempt.knots:
                    knots_all[k] = np.zeros(dof)
                spans.append(attempt.traj.changed_span)
                rechecks.append(attempt.report)
            else:
                k_out = sorted(knots_all)
                span = _hull(spans)
                clearance = min([r.min_clearance for r in rechecks] + [self._outside_min(report, spans), kept])
                self._certify_all(cur, t_now, tn, clearance)
                if lineage is not None:  # a later prepare(cur) rebuilds only the changed spans
                    self.certificates.set_swept(cur, lineage[0], _hull([lineage[1]] + spans))
                return result(Status.MODIFIED, cur, k_out, None, True, clearance, iterations, None, span, report)
            # the budget ran out between groups: the partial fix is not certified everywhere, so the best
            # certified state is the input
            return result(Status.BUDGET_EXCEEDED, traj, [], empty, False, report.min_clearance, iterations,
                          "time_budget spent before every conflict was fixed", None, report)


        try:
            return run()
        except CollisionBackendError as exc:  # a query outside check() failed: a status, never an exception
            return result(Status.CHECK_FAILED, traj, [], empty, False, math.nan, 0,
                          f"collision backend failure: {exc}")

    # -- internals ------------------------------------------------------------------------------------
    def _weight_diag(self) -> np.ndarray:
        """diag(weights) (dof, dof), kept while ``weights`` is the same (read-only) array."""
        got = self.__dict__.get("_wdiag")
        if got is None or got[0] is not self.weights:
            got = self._wdiag = (self.weights, np.diag(self.weights))
        return got[1]

    def _candidates(self, traj: Trajectory, interval: tuple[float, float], t_now: float) -> list[int]:
        n = traj.n_segments
        a, b = interval
        mid = 0.5 * (a + b)
        ks = [int(k) for k in traj.knots_affecting(a, b, method=self.method, window=self.window)
              if 1 <= k <= n - 1 and traj.times[k] > t_now]
        ks.sort(key=lambda k: (abs(float(traj.times[k]) - mid), k))
        return ks

    def _fix(self, base: Trajectory, interval: tuple[float, float], t_now: float, timings: dict,
             deadline: float) -> Attempt:
        cands = self._candidates(base, interval, t_now)
        if not cands:
            return Attempt(base, [], np.zeros((0, base.dof)), None, False,
                            f"no knot after t_now = {t_now} s can change the trajectory on "
                            f"[{interval[0]:.4g}, {interval[1]:.4g}] s", 0)
        last: Attempt | None = None
        total_it = 0
        learned: list[float] = []  # violated times found by the attempts so far: witnesses of the next ones
        # densely knotted: one band of knots moved along a smooth displacement profile with few parameters,
        # as wide as the conflict (plus padding), before the small knot sets
        band = self._band(base, interval, t_now)
        for nb in BAND_PROFILES if len(band) >= BAND_MIN_KNOTS else ():
            if nb > len(band) or self._clock() > deadline:
                break
            Phi = bump_basis(base.times[band], nb)
            try:
                att = self._sqp(base, band, interval, t_now, timings, deadline, Phi, band_method(base),
                                learned=learned)
            except MethodError as exc:
                att = Attempt(base, band, np.zeros((len(band), base.dof)), None, False, str(exc), 0)
            except SolverError as exc:
                att = Attempt(base, band, np.zeros((len(band), base.dof)), None, False,
                               f"correction LP failed: {exc} (status {exc.status})", 0, Status.SOLVER_FAILED)
            total_it += att.iterations
            att.iterations = total_it
            if att.certified or att.status is Status.SOLVER_FAILED or self._clock() > deadline:
                return att
            last = att
        sizes = list(range(1, min(self.max_knots, len(cands)) + 1))
        # a conflict longer than a few knot intervals needs about as many knots as it spans (densely
        # knotted trajectories): one more, wider attempt after the small ones
        inside = int(np.count_nonzero((base.times >= interval[0]) & (base.times <= interval[1])))
        wide = min(len(cands), inside + 2, _WIDEST)
        if wide > sizes[-1]:
            sizes.append(wide)
        for nk in sizes:
            knots = sorted(cands[:nk])
            try:
                att = self._sqp(base, knots, interval, t_now, timings, deadline,
                                learned=learned)
            except MethodError as exc:  # this knot set cannot respect t_now with this method
                att = Attempt(base, knots, np.zeros((nk, base.dof)), None, False, str(exc), 0)
            except SolverError as exc:  # a correction's LP was not solved
                att = Attempt(base, knots, np.zeros((nk, base.dof)), None, False,
                               f"correction LP failed: {exc} (status {exc.status})", 0, Status.SOLVER_FAILED)
            total_it += att.iterations
            att.iterations = total_it
            if att.certified or att.status is Status.SOLVER_FAILED or self._clock() > deadline:
                return att
            last = att
        return last

    def _band(self, base: Trajectory, interval: tuple[float, float], t_now: float) -> list[int]:
        """The knots of the band for a conflict on ``interval``: every interior knot within the interval
        widened by half its length and at least ``BAND_PAD`` [s] each side, whose band-method correction
        stays after ``t_now``."""
        a, b = interval
        pad = max(0.5 * (b - a), BAND_PAD)
        t = base.times
        reach = base.reach(band_method(base))
        n = base.n_segments
        return [k for k in range(1, n) if a - pad <= t[k] <= b + pad and t[max(k - reach, 0)] >= t_now]

    def _sqp(self, base: Trajectory, knots: list[int], interval: tuple[float, float], t_now: float,
             timings: dict, deadline: float, Phi: np.ndarray | None = None, method: str | None = None,
             learned: list[float] | None = None) -> Attempt:
        """Sequential QP over the displacements of ``knots`` -- or, with a profile basis ``Phi``
        (len(knots), nb), over the nb profile coefficients per joint (knot displacements ``Phi @ M``).

        ``learned``: witness times [s] that earlier attempts on the same interval found violated; they join
        the initial witnesses (where this attempt can change the trajectory), and the times this attempt
        finds are appended to it."""
        if learned is None:
            learned = []
        dof = base.dof
        k = len(knots) if Phi is None else Phi.shape[1]
        tm = self._clock()
        kw = self._modify_kw(base, t_now, method)
        infl = self._influence(base, knots, t_now, Phi, method)
        u0 = infl.u0
        timings["modify"] += self._clock() - tm
        lo_t, hi_t = max(infl.span[0], t_now), infl.span[1]
        a, b = interval
        pad = 0.25 * (b - a) + self.time_tol
        witnesses = linspace(max(a - pad, lo_t), min(b + pad, hi_t), self.witness_samples).tolist()
        witnesses.extend(t for t in learned if lo_t <= t <= hi_t)
        limit_times = linspace(lo_t, hi_t, 4 * k + 13)
        probe_times = linspace(lo_t, hi_t, 4 * self.witness_samples + 1)
        # objective: the mean squared change of the trajectory over the changed span, weighted per joint,
        # Σ_j w_j mean_s (Σ_r φ_r(s) M_rj)² = vec(M)ᵀ (G ⊗ diag(w)) vec(M); a small ridge keeps it definite
        memo: dict = {}  # the unit responses at the witnesses and limit times, for every step of this SQP
        self._unit_phi_many(infl, [np.asarray(witnesses, dtype=float), limit_times], memo)
        phi_l = self._unit_phi(infl, limit_times, 0, memo)[1]
        G = phi_l.T @ phi_l / limit_times.size
        G.flat[:: k + 1] += 1e-9 * max(G.trace(), 1e-12)
        # P = 2 (G ⊗ diag(w)): the Kronecker product's entries G_ab w_i on the diagonal of each block
        P = 2.0 * (G[:, None, :, None] * self._weight_diag()[None, :, None, :]).reshape(k * dof, k * dof)
        M = np.zeros((k, dof))
        cand = u0
        rho = self.trust_region
        reason = "no certified fix within the iteration cap"
        qp_note = ""  # the solver's words when its last answer was not a clean "solved"
        for it in range(1, self.max_iterations + 1):
            if self._clock() > deadline:
                return Attempt(cand, knots, M, None, False, "time_budget spent", it - 1)
            tl = self._clock()
            # the rows with the trust region as box rows on x around the current M
            A, lo, hi = self._constraints(cand, infl, M, witnesses, limit_times, memo, rho)
            timings["linearise"] += self._clock() - tl
            if A is None:
                return Attempt(cand, knots, M, None, False,
                                "a pair is in collision with unknown depth and no usable normal", it)
            nv = k * dof
            tq = self._clock()
            try:
                status, x = self._qp.solve(P, np.zeros(nv), A, lo, hi)
            except Exception as exc:  # never let a solver failure escape as an exception
                status, x = f"solver exception: {exc}", None
            timings["qp"] += self._clock() - tq
            if x is None:
                if "infeasible" in status and "non-finite" not in status:
                    return Attempt(cand, knots, M, None, False,
                                    f"the linearised QP is {status} for knots {knots} (limits, trust region "
                                    f"{rho:.3g} rad)", it)
                return Attempt(cand, knots, M, None, False, f"OSQP: {status}", it, Status.SOLVER_FAILED)
            if status != "solved":
                qp_note = f"; last QP: OSQP {status}"
            else:
                qp_note = ""
            M = x.reshape(k, dof)
            tm = self._clock()
            cand = base.modify(knots, M if Phi is None else Phi @ M, **kw)
            timings["modify"] += self._clock() - tm
            # a cheap probe first: where plain samples of the changed span already violate the margin, the
            # certified re-check would only confirm it; those samples become witnesses of the next step
            tc = self._clock()
            # the probe and the re-check of a candidate take no swept spheres: grown by the displacement
            # bound over the changed span, which is where the obstacle is, they prove little there, and
            # their set-up costs more than the samples they save (arm events: median 8.1 -> 7.2 ms)
            bad = self._probe(cand, probe_times) if it > 1 else []
            timings["recheck"] += self._clock() - tc
            if bad:
                witnesses.extend(bad)
                learned.extend(bad)
                reason = "the probe samples of the changed span still violate the margin"
                continue
            # the limits next (samples, cheap): a candidate outside them is not certified at all
            ok, worst = self._limits_ok(cand, limit_times, memo)
            if not ok:
                reason = "clear of the obstacles at the probe samples, but the limits are violated"
                # the limit rows stay in the next QP, linearised at the new candidate, with rows where the
                # limits were exceeded
                limit_times = np.unique(np.concatenate([limit_times, worst]))
                continue
            tc = self._clock()
            rep = check(cand, self.robot, self.scene, margin=self.margin,
                        t_span=(max(min(cand.changed_span[0], a), t_now), max(cand.changed_span[1], b)),
                        time_tol=self.time_tol, time_budget=_remaining(deadline, self._clock),
                        conflict_step=self._stride(cand), **self._check_kw)
            timings["recheck"] += self._clock() - tc
            if rep.budget_exceeded:
                return Attempt(cand, knots, M, None, False, "time_budget spent", it)
            if rep.certified:
                return Attempt(cand, knots, M, rep, True, None, it)
            new = [c.t_min if math.isfinite(c.t_min) else 0.5 * (c.t_start + c.t_end) for c in rep.conflicts]
            new += [0.5 * (u + v) for u, v in rep.uncovered]
            for c in rep.conflicts:
                new += [c.t_start, c.t_end]
            witnesses.extend(t for t in new if lo_t <= t <= hi_t)
            learned.extend(new)
            if not rep.conflicts and not rep.uncovered:
                reason = rep.reason or "the re-check could not certify the changed span"
                return Attempt(cand, knots, M, rep, False, reason, it, Status.CHECK_FAILED)
        return Attempt(cand, knots, M, None, False,
                        f"{reason} after {self.max_iterations} iterations for knots {knots}{qp_note}",
                        self.max_iterations)


def avoid(traj: Trajectory, robot: Robot, scene: Any, *, margin: float = 0.02, method: str | None = "optimal",
          criterion: str = "S", window: int = 2, t_now: float = 0.0, limits: Limits | None = None,
          time_budget: float | None = None, **options: Any) -> AvoidResult:
    """Modify ``traj`` locally so that ``robot`` keeps ``margin`` [m] from ``scene`` on [t_now, t_n].

    A one-shot :class:`Planner` (see it for ``options``); for repeated calls keep a Planner, which keeps
    its caches and warm-started solver.  ``method=None`` takes the trajectory engine's default method;
    ``"optimal"`` applies to B-spline trajectories (plan with ``engine="bspline"``).

    Returns
    -------
    AvoidResult
        Never raises for solver or collision-backend failures: they become statuses.

    Raises
    ------
    InputError
        Bad arguments (joint counts that differ, a negative or NaN margin, budget or limits, t_now outside
        the trajectory).
    """
    if not isinstance(traj, Trajectory):
        raise InputError(f"traj must be a splineopt.Trajectory, got {type(traj).__name__}")
    if method is not None and traj.engine != "bspline" and method == "optimal":
        method = None
    planner = Planner(robot, scene, margin=margin, method=method, criterion=criterion, window=window,
                      limits=limits, **options)
    return planner.avoid(traj, t_now=t_now, time_budget=time_budget)


# -- helpers ---------------------------------------------------------------------------------------------
#: the wall-clock budget [s] of an avoid() call that names none: about ten times a typical certified answer
#: on the bundled arms, so an infeasible scene answers in bounded time
DEFAULT_TIME_BUDGET = 2.0


#: the most knots one conflict is given when it spans many knot intervals
_WIDEST = 12


#: every modification method of every engine (the trajectory's engine decides which apply)
_ALL_METHODS = tuple(dict.fromkeys(m for ms in METHODS.values() for m in ms))


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)) or value < 1:
        raise InputError(f"{name} must be an integer >= 1, got {value!r}")
    return int(value)


def _merge(intervals: list[tuple[float, float]], tol: float) -> list[tuple[float, float]]:
    out: list[list[float]] = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1] + tol:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def _hull(spans: list[tuple[float, float]]) -> tuple[float, float] | None:
    spans = [s for s in spans if s is not None]
    if not spans:
        return None
    return (min(s[0] for s in spans), max(s[1] for s in spans))
