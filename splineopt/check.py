"""Collision check of a trajectory with clearance certified between the samples.

Trajectory protocol
-------------------
:func:`check` relies only on these members of ``traj`` (duck typing):

``traj(t, nu=0)``
    scalar ``t`` [s] -> positions of shape ``(dof,)`` [rad] / [m] (``nu`` = derivative order);
``traj.times``
    knot times, shape ``(n+1,)`` [s]; ``traj.dof``; ``traj.duration`` [s];
``traj.speed_bound(t_start, t_end)``
    shape ``(dof,)``: a guaranteed upper bound of ``|qdot_j(t)|`` on ``[t_start, t_end]`` [rad/s];
``traj.knots_affecting(t_start, t_end)``
    integer array of the knot indices whose modification (with the trajectory's default method) can change
    the trajectory somewhere on that interval.

Certification
-------------
For collision element ``e`` (on link ``l``) and obstacle piece ``o`` every point of ``e`` moves at most
``L_eo = sum_j s_j r_{j,e} + v_o`` [m/s] on an interval, where ``s = traj.speed_bound`` over the interval,
``r_{j,e}`` are the robot's speed radii (:attr:`splineopt.Robot.element_radii`) and
``v_o = max_speed + max_angular_speed * radius`` the obstacle's declared bound.  Distances are 1-Lipschitz in
the relative displacement, so a sample at ``t`` with distance ``d >= margin`` proves the distance stays
``>= margin`` on ``[t, t + (d - margin) / L_eo]``.  :func:`check` sweeps forward: at each sample it proposes a
step ``h`` (1.5 times the previous one), takes the speed bound over ``[t, t + h]`` and shrinks the step to
the smallest such coverage over all pairs (a bound over ``[t, t + h]`` holds on any part of it).  Outside
conflicts it first tries a centred sample at ``t + g`` with the bound over ``[t, t + 2 g]``: a sample covers
both sides, so when it covers ``g`` the frontier moves by ``2 g`` for one evaluation.  Pairs whose
bounding-sphere distance already covers the proposed step need no FCL query.  ``certified=True`` means the
union of the covered steps is the whole ``t_span`` and no sample violates the margin: no point of the robot
comes closer than ``margin`` to any obstacle anywhere in ``t_span``, not only at the samples.

When the coverage step falls below ``time_tol`` (the trajectory grazes the margin or is inside a conflict)
the sweep advances by ``time_tol`` without proof for the pairs that are clear; such stretches are listed in
``CheckReport.uncovered`` and make the report not certified.  In every case each time at which the
clearance is below the margin lies in a conflict or in an uncovered stretch.  A violating pair stays in violation for at
least ``(margin - d) / L_eo``, which sets the step inside a conflict.  Conflict ends are refined by
bisection to ``time_tol`` (the reported interval encloses the sampled violations).  A pair in collision with
unknown depth (a BVH mesh, see :mod:`splineopt.proximity`) always counts as a violation.

Distances used for the proof are certified lower bounds: the bounding-sphere bound, closed-form
sphere / capsule distances, or a separating-plane bound along the witness direction of the distance query
(coal's for convex pairs, FCL's otherwise).  Pairs with a BVH mesh (non-convex) use FCL's per-triangle value;
a body inside the solid such a mesh bounds is in collision with unknown depth (see
:mod:`splineopt.containment`).

What a certificate assumes
--------------------------
``certified=True`` is a proof, under exactly these assumptions, that every point of every collision element
stays at least ``margin`` from every obstacle piece at every time of ``t_span``:

- geometry: the robot's collision elements and the obstacles' pieces as built (convex hulls of meshes in
  ``"convex"`` mode, fitted capsules in ``"capsule"`` mode, BVH surfaces plus their winding-number inside in
  ``"mesh"`` mode); the distances of the backends are exact up to their tolerance only where a plane bound
  cannot be formed (BVH pairs);
- motion: ``traj.speed_bound`` is a true bound of the joint speeds; obstacles move no faster than their
  declared ``max_speed`` / ``max_angular_speed``; static obstacles keep their pose during the call;
- joints: any finite configuration -- the speed radii are evaluated at the prismatic strokes the trajectory
  can reach over each step (``|q_j| + s_j h``), so joint limits are not assumed (configurations outside
  them are listed in ``outside_limits`` for information);
- numbers: every value entering the proof is finite; a non-finite bound, a backend failure, ``max_samples``
  or ``time_budget`` ends the sweep with ``complete=False`` and no certificate;
- time resolution: a step that would be shorter than ``time_tol`` is not taken as proof; such stretches are
  ``uncovered`` (not certified).  ``time_tol`` must be at least four times the float resolution of the
  times, so every step is representable.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ._validation import as_float
from .errors import CollisionBackendError, DomainError, InputError, ShapeError
from .obstacles import Scene
from .proximity import as_scene, engine_for
from .robot import Robot

__all__ = ["check", "CheckReport", "Conflict"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class Conflict:
    """A time interval in which one link comes closer than the margin to one obstacle or to another link.

    Attributes
    ----------
    t_start, t_end : float
        The interval [s]; each end is within ``time_tol`` of the true crossing of the margin, on the outside.
    link : str
    obstacle : str
        The obstacle's name; for ``kind="self"`` the other link.
    min_distance : float
        The smallest distance sampled in the interval [m] (negative: penetration depth; 0.0 with
        ``depth_known=False``: in collision, depth unknown).
    knots : ndarray of int
        The knot indices whose modification can change the trajectory on the interval.
    depth_known : bool
        False if some sample found the pair in collision with unknown depth.
    t_min : float
        Time of ``min_distance`` [s].
    kind : str
        ``"obstacle"`` or ``"self"`` (two links of the robot, see :mod:`splineopt.self_collision`).
    """

    t_start: float
    t_end: float
    link: str
    obstacle: str
    min_distance: float
    knots: np.ndarray = field(repr=False)
    depth_known: bool = True
    t_min: float = float("nan")
    kind: str = "obstacle"


@dataclass(frozen=True)
class CheckReport:
    """Result of :func:`check`.

    Attributes
    ----------
    certified : bool
        True iff the clearance is proved ``>= margin`` on the whole ``t_span``.
    min_clearance : float
        The smallest clearance to the obstacles at the samples [m] (exact at every sample).
    min_clearance_time : float
        Where it occurred [s].
    conflicts : tuple of Conflict
        Sorted by ``t_start``.
    uncovered : tuple of (float, float)
        Stretches [s] the certification could not cover (steps below ``time_tol``); with the conflicts they
        hold every time at which the clearance is below the margin.
    samples : int
        Samples of the forward sweep.
    evaluations : int
        Configurations evaluated in total (samples plus bisection steps).
    queries : int
        FCL distance calls.
    outside_limits : tuple of float
        Sample times at which the configuration was outside the joint limits (at most 100 listed).
    margin : float
        [m].
    t_span : (float, float)
        [s].
    reason : str or None
        Why the report is not certified, in words (None when certified).
    compute_time : float
        Wall-clock time of the check [s].
    sample_times, sample_clearances : ndarray
        The sweep's samples [s] and the exact clearance at each [m] (bisection steps not included).
    complete : bool
        False when the sweep did not reach the end of ``t_span`` (a collision-backend failure, a
        non-finite bound, ``max_samples`` or ``time_budget``): then nothing after the stop is known,
        conflicts included.
    budget_exceeded : bool
        True when the sweep stopped because ``time_budget`` was spent.
    min_self_clearance : float
        The smallest distance between two checked links of the robot at the samples [m] (``inf`` when
        ``self_collision=False`` or no pair was evaluated exactly).
    """

    certified: bool
    min_clearance: float
    min_clearance_time: float
    conflicts: tuple[Conflict, ...]
    uncovered: tuple[tuple[float, float], ...]
    samples: int
    evaluations: int
    queries: int
    outside_limits: tuple[float, ...]
    margin: float
    t_span: tuple[float, float]
    reason: str | None
    compute_time: float
    sample_times: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    sample_clearances: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    complete: bool = True
    budget_exceeded: bool = False
    min_self_clearance: float = math.inf


class _Open:
    __slots__ = ("t_start", "t_last", "min_d", "t_min", "known")

    def __init__(self, t_start: float, t: float, d: float, known: bool) -> None:
        self.t_start, self.t_last, self.min_d, self.t_min, self.known = t_start, t, d, t, known


def _check_traj(traj: Any, robot: Robot) -> None:
    for attr in ("times", "dof", "duration", "speed_bound", "knots_affecting"):
        if not hasattr(traj, attr):
            raise InputError(
                f"traj must follow the trajectory protocol (see splineopt.check); it has no attribute {attr!r}"
            )
    if not callable(traj):
        raise InputError("traj must be callable as traj(t, nu=0)")
    if int(traj.dof) != robot.dof:
        raise ShapeError(f"traj.dof = {traj.dof} does not match robot.dof = {robot.dof}")


def check(
    traj: Any,
    robot: Robot,
    scene: Scene,
    *,
    margin: float = 0.0,
    t_span: tuple[float, float] | None = None,
    time_tol: float = 1e-3,
    max_samples: int = 1_000_000,
    time_budget: float | None = None,
    hierarchy: bool = True,
    self_collision: bool = True,
    self_margin: float = 0.0,
) -> CheckReport:
    """Check a trajectory against a scene; certify the clearance between the samples.

    Parameters
    ----------
    traj : trajectory
        Anything following the protocol in the module docstring.
    robot : Robot
    scene : Scene
        (an Obstacle or a list of obstacles is accepted too).
    margin : float
        Required clearance [m], >= 0.
    t_span : (float, float), optional
        The time interval to check [s]; default: the whole trajectory.
    time_tol : float
        Time resolution [s] of conflict ends and the smallest step of the sweep.
    max_samples : int
        Safety cap on the sweep; when reached the report is not certified.  Without it the sweep takes at
        most ``2 ceil((t_end - t_start) / time_tol) + 2`` samples (every forward sample but the last advances
        by at least ``time_tol``; at most one centred sample precedes each).
    time_budget : float, optional
        Wall-clock budget [s].  The sweep looks at the clock before every evaluation and stops when the
        budget is spent (``complete=False``, ``budget_exceeded=True``, not certified), so the call returns
        within the budget plus the cost of one evaluation (one FK and the distance queries of one sample,
        about 0.1–1 ms) plus the set-up.
    hierarchy : bool
        Prove whole intervals first by swept bounding spheres (see ``_Sweep._coarse``), sweeping sample by
        sample only where that is inconclusive.  The certificate means the same either way; False gives
        the plain sweep (more samples, a denser ``sample_times``).
    self_collision : bool
        Certify the robot's own link pairs too (:meth:`splineopt.Robot.self_pairs`: different links that are
        not an allowed pair), by the same argument with the relative speed of the two links.  Their
        conflicts have ``kind="self"``.
    self_margin : float
        Required clearance between the robot's own links [m], >= 0 (``margin`` is for obstacles).

    Returns
    -------
    CheckReport
        FCL failures are reported with ``certified=False`` and a ``reason``, never raised.

    Raises
    ------
    DomainError
        ``time_tol`` below the float resolution of the times (the sweep could not advance).
    """
    t_wall = time.perf_counter()
    _check_traj(traj, robot)
    sc = as_scene(scene)
    m = as_float("margin", margin, minimum=0.0)
    tol = as_float("time_tol", time_tol, minimum=0.0, allow_equal=False)
    times = np.asarray(traj.times, float)
    t0, t1 = float(times[0]), float(times[-1])
    if t_span is None:
        a, b = t0, t1
    else:
        try:
            a, b = (float(x) for x in t_span)
        except (TypeError, ValueError) as exc:
            raise InputError(f"t_span must be a pair (t_start, t_end) [s], got {t_span!r}") from exc
        if not (math.isfinite(a) and math.isfinite(b)) or not a <= b:
            raise DomainError(f"t_span must be finite with t_start <= t_end, got {t_span!r}")
        span_tol = 1e-12 * max(1.0, abs(t0), abs(t1))
        if a < t0 - span_tol or b > t1 + span_tol:
            raise DomainError(f"t_span {t_span!r} must lie within the trajectory's times [{t0}, {t1}]")
        a, b = max(a, t0), min(b, t1)
    resolution = float(np.spacing(max(abs(a), abs(b))))
    if tol < 4.0 * resolution:
        raise DomainError(
            f"time_tol = {tol!r} s must be at least 4 times the float resolution {resolution:.3g} s of the "
            f"times near {max(abs(a), abs(b)):.6g} s (the sweep steps by time_tol)"
        )
    deadline = math.inf
    if time_budget is not None:
        deadline = t_wall + as_float("time_budget", time_budget, minimum=0.0, allow_equal=False)
    eng = engine_for(robot, sc)
    if len(sc) == 0 and (not self_collision or eng.self_pairs.n == 0):
        return CheckReport(True, math.inf, a, (), (), 0, 0, 0, (), m, (a, b), None,
                           time.perf_counter() - t_wall)
    sm = as_float("self_margin", self_margin, minimum=0.0)
    sweep = _Sweep(traj, robot, sc, eng, m, tol, deadline, bool(self_collision), sm)
    q0 = eng.queries + eng.self_pairs.queries
    reason = None
    try:
        sweep.cover(a, b, max_samples, bool(hierarchy))
    except CollisionBackendError as exc:
        reason = f"collision backend failure: {exc}"
        logger.warning("check(): %s", reason)
    except _Unprovable as exc:
        reason = str(exc)
        logger.warning("check(): %s", reason)
    complete = reason is None and not sweep.capped and not sweep.out_of_time
    conflicts = tuple(sorted(sweep.conflicts, key=lambda c: (c.t_start, c.link, c.obstacle)))
    uncovered = tuple(sweep.uncovered)
    if reason is None:
        if conflicts:
            n_self = sum(c.kind == "self" for c in conflicts)
            reason = f"{len(conflicts)} conflict(s) with clearance below the margin {m} m"
            if n_self:
                reason += f" ({n_self} between the robot's own links)"
        elif uncovered:
            total = sum(h - lo for lo, h in uncovered)
            reason = (
                f"{len(uncovered)} stretch(es), {total:.3g} s in total, could not be certified: the clearance "
                f"comes within the time tolerance of the margin"
            )
        stop = None
        if sweep.capped:
            stop = f"the sweep stopped after max_samples = {max_samples} samples at t = {sweep.t:.6g} s"
        elif sweep.out_of_time:
            stop = f"time_budget = {time_budget} s spent; the sweep stopped at t = {sweep.t:.6g} s"
        if stop is not None:
            reason = stop if reason is None else f"{reason}; {stop}"
    return CheckReport(
        certified=reason is None,
        min_clearance=float(sweep.min_clear),
        min_clearance_time=float(sweep.min_time),
        conflicts=conflicts,
        uncovered=uncovered,
        samples=sweep.samples,
        evaluations=sweep.evaluations,
        queries=eng.queries + eng.self_pairs.queries - q0,
        outside_limits=tuple(sweep.outside),
        margin=m,
        t_span=(a, b),
        reason=reason,
        compute_time=time.perf_counter() - t_wall,
        sample_times=_frozen(sweep.sample_t),
        sample_clearances=_frozen(sweep.sample_d),
        complete=complete,
        budget_exceeded=sweep.out_of_time,
        min_self_clearance=float(sweep.min_self),
    )


#: The coarse pass: at least COARSE_INTERVALS intervals of at most COARSE_STEP [s] on its first level, and
#: COARSE_DEPTH levels of halving below it.
COARSE_INTERVALS, COARSE_STEP, COARSE_DEPTH = 8, 0.5, 4


class _Unprovable(Exception):
    """The sweep met a value its proof cannot use (a non-finite bound): the span is not certified."""


def _frozen(values: list[float]) -> np.ndarray:
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


class _Sweep:
    """State of one forward sweep of :func:`check`."""

    def __init__(self, traj: Any, robot: Robot, scene: Scene, eng: Any, margin: float, tol: float,
                 deadline: float = math.inf, self_collision: bool = True, self_margin: float = 0.0) -> None:
        self.traj, self.robot, self.scene, self.eng = traj, robot, scene, eng
        # pairs are numbered flat: element / piece pairs first (row-major), then the self pairs
        self.sp = eng.self_pairs if self_collision else None
        self.n_obs = eng.n_elements * eng.n_pieces
        self.n_self = self.sp.n if self.sp is not None else 0
        self.self_m = self_margin
        self.margins = [margin] * self.n_obs + [self_margin] * self.n_self
        self.margin_vec = np.array(self.margins)
        self.m, self.tol = margin, tol
        self.deadline = deadline
        self.out_of_time = False
        self.R = robot.radii_base
        # the prismatic strokes enter the radii: (velocity index, D) with R(stroke) = R0 + sum stroke_v D
        self.slides = [(int(v), robot.radii_slide[k]) for k, v in enumerate(robot.slide_joints)]
        # the bounding-sphere centre of element e lies within its sphere radius of every point of the
        # element's bounding set, so a revolute joint moving e adds that radius to the centre's speed radius
        self.sphere_rev = robot.element_radius_rev
        self.V = eng.piece_speed
        self.elink = robot.element_link
        self.pobs = eng.piece_obstacle
        self.elink_list = [int(x) for x in robot.element_link]
        self.pobs_list = [int(x) for x in eng.piece_obstacle]
        self.conflicts: list[Conflict] = []
        self._last_of: dict[tuple[int, int], Conflict] = {}
        self.uncovered: list[tuple[float, float]] = []
        self.outside: list[float] = []
        self.samples = self.evaluations = 0
        self.sample_t: list[float] = []
        self.sample_d: list[float] = []
        self.min_clear, self.min_time = math.inf, math.nan
        self.min_self = math.inf
        self.capped = False
        self.t = math.nan

    # --------------------------------------------------------------------------------------------
    def _q(self, t: float) -> np.ndarray:
        q = np.asarray(self.traj(t), dtype=float).reshape(-1)
        if q.shape != (self.robot.dof,) or not np.all(np.isfinite(q)):
            raise InputError(f"traj({t}) must return {self.robot.dof} finite positions, got {q!r}")
        return q

    def _note_limits(self, q: np.ndarray, t: float) -> None:
        """List ``t`` in ``outside_limits`` (at most 100) when ``q`` is outside the joint limits."""
        if len(self.outside) < 100 and bool(((q < self.robot.lower) | (q > self.robot.upper)).any()):
            self.outside.append(t)

    def _speed(self, t: float, h: float) -> np.ndarray:
        s = np.asarray(self.traj.speed_bound(t, t + h), dtype=float).reshape(-1)
        if s.shape != (self.robot.dof,) or not np.all(np.isfinite(s)) or np.any(s < 0):
            raise InputError(f"traj.speed_bound({t}, {t + h}) must return {self.robot.dof} finite values >= 0")
        return s

    def _radii(self, q: np.ndarray, h: float, s: np.ndarray) -> np.ndarray:
        """Speed radii (n_elements, dof) while the joints move at most ``s`` [rad/s] for ``h`` [s] from ``q``:
        at the prismatic strokes ``|q_v| + s_v h`` actually reachable in that time (never the limits)."""
        R = self.R
        for v, D in self.slides:
            R = R + (abs(float(q[v])) + float(s[v]) * h) * D
        return R

    def _pair_speeds(self, R: np.ndarray, s: np.ndarray) -> list[float]:
        """Speed bounds [m/s] of every pair (flat order) for element radii ``R`` and joint speeds ``s``."""
        v_el = R @ s
        L = (v_el[:, None] + self.V[None, :]).ravel()
        if self.n_self:
            L = np.concatenate([L, self.sp.speeds(R, s)])
        if not np.all(np.isfinite(L)):
            raise _Unprovable("a speed bound of the robot's links is not finite")
        return L.tolist()

    def _bounds(self, q: np.ndarray, t: float) -> list[float]:
        """Place robot and scene at (q, t); the bounding-sphere bounds of every pair (flat order)."""
        lb = self.eng.set_state(q, t)
        lbl = lb.ravel().tolist()
        if self.n_self:
            lbl += self.sp.lower_bounds().tolist()
        if not math.isfinite(sum(lbl)):
            raise _Unprovable(f"a bounding-sphere distance is not finite at t = {t!r} s")
        return lbl

    def _exact(self, k: int) -> tuple[float, bool, Any]:
        if k < self.n_obs:
            return self.eng.exact(*divmod(k, self.eng.n_pieces))
        return self.sp.exact(k - self.n_obs)

    def _certified(self, k: int, d: float, res: Any) -> float:
        if k < self.n_obs:
            e, p = divmod(k, self.eng.n_pieces)
            return self.eng.certified_lower(e, p, d, res)
        return self.sp.certified_lower(k - self.n_obs, d, res)

    def _key(self, k: int) -> tuple[int, int, int]:
        """The conflict key of pair ``k``: (0, link, obstacle) or (1, link a, link b)."""
        if k < self.n_obs:
            e, p = divmod(k, self.eng.n_pieces)
            return 0, self.elink_list[e], self.pobs_list[p]
        j = k - self.n_obs
        return 1, self.sp.link_a[j], self.sp.link_b[j]

    def _sample(self, t: float, h: float, s: np.ndarray | None):
        """Evaluate the sample at ``t`` for a proposed step ``h`` with speed bound ``s``.

        Pairs are visited in the order of their bounding-sphere bound.  A pair gets an exact query when its
        sphere bound could be the smallest distance at ``t`` or could cover less than the current step; a
        clear pair then gets its certified (separating-plane) distance when that could limit the step.
        Returns ``(best, violations, step, unproved)``: the exact clearance to the obstacles at ``t``;
        ``{key: (min distance, depth_known)}`` (see :meth:`_key`); the covered step; and whether some clear
        pair covers less than ``tol`` (so a floored step would be unproved for it).
        """
        tol = self.tol
        q = self._q(t)
        self.evaluations += 1
        self._note_limits(q, t)
        lbl = self._bounds(q, t)
        if s is not None:
            Ll = self._pair_speeds(self._radii(q, h, s), s)
        else:
            Ll = [0.0] * len(lbl)
        order = sorted(range(len(lbl)), key=lbl.__getitem__)
        tau = h
        best = [math.inf, math.inf]  # the exact clearance at t: to the obstacles, between the links
        viol: dict[tuple[int, int, int], tuple[float, bool]] = {}
        unproved = False
        covers: dict[int, float] = {}
        bad: set[int] = set()
        margins = self.margins
        n_obs = self.n_obs
        for k in order:
            low = lbl[k]
            L = Ll[k]
            m = margins[k]
            kind = 0 if k < n_obs else 1
            if low >= best[kind] and low - m >= tau * L:
                continue
            d, known, res = self._exact(k)
            if d < best[kind]:
                best[kind] = d
            if d < m or not known:
                bad.add(k)
                key = self._key(k)
                old = viol.get(key)
                viol[key] = (d, known) if old is None else (min(old[0], d), old[1] and known)
                if L > 0.0:  # the violation persists at least this long
                    tau = min(tau, (m - (d if known else 0.0)) / L)
                continue
            if L > 0.0 and low - m < tau * L:  # the sphere bound does not cover the step: certify
                cover = max(self._certified(k, d, res) - m, 0.0) / L
                covers[k] = cover
                if cover < tau:
                    tau = cover
        if best[1] < self.min_self:
            self.min_self = best[1]
        if tau < tol:  # would a floored step be unproved for a clear pair?
            for k in range(len(lbl)):
                if k in bad:
                    continue
                cover = covers.get(k)
                if cover is None:
                    cover = (lbl[k] - margins[k]) / Ll[k] if Ll[k] > 0.0 else math.inf
                if cover < tol:
                    unproved = True
                    break
        return best[0], viol, tau, unproved

    def _pair_violates(self, key: tuple[int, int, int], t: float) -> tuple[bool, float, bool]:
        """Whether the pair group ``key`` (see :meth:`_key`) violates the margin at ``t`` (bisection)."""
        lbl = self._bounds(self._q(t), t)
        self.evaluations += 1
        if key[0] == 0:
            npc = self.eng.n_pieces
            ks = [e * npc + p for e in np.nonzero(self.elink == key[1])[0].tolist()
                  for p in np.nonzero(self.pobs == key[2])[0].tolist()]
        else:
            ks = [self.n_obs + j for j in range(self.n_self)
                  if self.sp.link_a[j] == key[1] and self.sp.link_b[j] == key[2]]
        m = self.m if key[0] == 0 else self.self_m
        best, known = math.inf, True
        for k in ks:
            if lbl[k] >= m and lbl[k] >= best:
                continue
            dd, kn, _ = self._exact(k)
            if dd < best or not kn:
                best = min(best, dd)
                known = known and kn
        return (best < m or not known), best, known

    # --------------------------------------------------------------------------------------------
    def cover(self, a: float, b: float, max_samples: int, hierarchy: bool) -> None:
        """Certify [a, b]: whole intervals by swept bounding spheres first (:meth:`_coarse`), then the
        forward sweep (:meth:`run`) on the stretches that stay inconclusive."""
        if not hierarchy or not b > a:
            self.run(a, b, max_samples)
            return
        spans, best_t = self._coarse(a, b)
        if self.out_of_time:
            return
        for u, v in spans:
            self.run(u, v, max_samples - self.samples)
            if self.capped or self.out_of_time:
                return
        if self.samples == 0 and best_t is not None:
            # every interval was proved by the coarse pass: one exact sample where it came closest gives
            # min_clearance (no violation is possible there)
            best, _, _, _ = self._sample(best_t, 0.0, None)
            self.samples += 1
            self.sample_t.append(best_t)
            self.sample_d.append(best)
            self.min_clear, self.min_time = best, best_t

    def _coarse(self, a: float, b: float) -> tuple[list[tuple[float, float]], float | None]:
        """Interval bounds of a time hierarchy over [a, b].

        For an interval of half length ``r`` around ``w`` with joint speed bound ``s``, every element's
        bounding-sphere centre stays within ``v_c r`` of its place at ``w`` (``v_c``: the speed bound of the
        centre, the element radii plus the sphere radius per revolute joint that moves it, at the strokes
        reachable from ``q(w)``), and every obstacle piece within ``V r``.  So ``lb(w) - (v_c + V) r``, with
        ``lb`` the bounding-sphere bound at ``w``, bounds the distance on the whole interval; where it is
        ``>= margin`` for every pair the interval is proved.  Others are halved while the bound at their
        middle clears the margin, down to ``COARSE_DEPTH`` levels; the rest are returned (merged) for the
        exact sweep, with the middle time of the smallest bound among the proved intervals.
        """
        n0 = max(COARSE_INTERVALS, math.ceil((b - a) / COARSE_STEP))
        todo = [(a + (b - a) * k / n0, a + (b - a) * (k + 1) / n0, 0) for k in range(n0)]
        todo.reverse()
        exact: list[tuple[float, float]] = []
        best_lb, best_t = math.inf, None
        while todo:
            if time.perf_counter() > self.deadline:
                self.out_of_time = True
                return [], None
            u, v, depth = todo.pop()
            w, r = 0.5 * (u + v), 0.5 * (v - u)
            q = self._q(w)
            self._note_limits(q, w)
            s = self._speed(u, v - u)
            lb = np.array(self._bounds(q, w))
            self.evaluations += 1
            v_c = np.array(self._pair_speeds(self._radii(q, r, s) + self.sphere_rev, s))
            bound = lb - v_c * r - self.margin_vec
            low = float(bound.min())
            if not math.isfinite(low):
                raise _Unprovable(f"a coarse distance bound is not finite on [{u!r}, {v!r}] s")
            if low >= 0.0:
                if low < best_lb:
                    best_lb, best_t = low, w
                continue
            if depth < COARSE_DEPTH and float((lb - self.margin_vec).min()) > 0.0 and r > self.tol:
                todo.append((w, v, depth + 1))
                todo.append((u, w, depth + 1))
                continue
            if exact and exact[-1][1] == u:
                exact[-1] = (exact[-1][0], v)
            else:
                exact.append((u, v))
        return exact, best_t

    def run(self, a: float, b: float, max_samples: int) -> None:
        tol = self.tol
        open_: dict[tuple[int, int], _Open] = {}
        t, t_prev = a, a
        guess = (b - a) / 8.0
        island: tuple[float, float, float] | None = None  # (lo, hi, centre): proved clear, ahead of t
        while True:
            self.t = t
            if t >= b and not open_ and self.samples > 0:
                return  # covered up to b (a stretch that was not is listed in uncovered)
            if time.perf_counter() > self.deadline:
                self.out_of_time = True
                for key, c in open_.items():
                    self._close(key, c, t)
                return
            last = t >= b
            if island is not None and island[0] <= t:
                t_prev, t = island[2], max(t, island[1])
                island = None
                continue
            if island is None and not open_ and not last and self.samples < max_samples:
                # centred sample: at t + g with the speed bound over [t, t + 2 g]; a sample covers both
                # sides, so if it covers g the frontier moves by 2 g for one evaluation.  If it covers less
                # but is clear, its covered stretch is kept as an island that the forward sweep jumps over;
                # a violation there is discarded and found again by the forward sweep.
                g = min(guess, 0.5 * (b - t))
                if g > tol:
                    tc = t + g
                    best, viol, tau, _ = self._sample(tc, g, self._speed(t, 2.0 * g))
                    self.samples += 1
                    self.sample_t.append(tc)
                    self.sample_d.append(best)
                    if best < self.min_clear:
                        self.min_clear, self.min_time = best, tc
                    if not viol and tau >= g:
                        t_prev, t = tc, min(t + 2.0 * g, b)
                        guess = 1.5 * g
                        continue
                    if not viol and tau > tol:
                        island = (tc - tau, min(tc + tau, b), tc)
                    guess = max(tau, tol)
            h = 0.0 if last else min(guess, b - t)
            if island is not None and not last:
                h = min(h, max(island[0] - t, tol))
            s = self._speed(t, h) if h > 0 else None
            best, viol, step, unproved = self._sample(t, h, s)
            self.samples += 1
            self.sample_t.append(t)
            self.sample_d.append(best)
            if best < self.min_clear:
                self.min_clear, self.min_time = best, t
            # open and extend conflicts
            for key, (dd, kn) in viol.items():
                c = open_.get(key)
                if c is None:
                    start = t if t == a else self._refine(key, t_prev, t, start=True)
                    c = open_[key] = _Open(start, t, dd, kn)
                c.t_last = t
                c.known = c.known and kn
                if dd < c.min_d:
                    c.min_d, c.t_min = dd, t
            for key in [k for k in open_ if k not in viol]:
                c = open_.pop(key)
                self._close(key, c, self._refine(key, c.t_last, t, start=False))
            if last:
                for key, c in open_.items():
                    self._close(key, c, b)
                return
            if self.samples >= max_samples:
                self.capped = True
                for key, c in open_.items():
                    self._close(key, c, t)
                return
            # the step: the proposal h, shrunk to the smallest coverage over the pairs (a speed bound over
            # [t, t + h] holds on any part of it).  Below tol the sweep advances by tol; that stretch is
            # unproved for the clear pairs that cover less (a violating pair is inside its conflict anyway).
            if step < tol:
                step = min(tol, b - t)
                if unproved:
                    self._add_uncovered(t, t + step)
            t_next = min(t + step, b)
            if not t_next > t:
                raise _Unprovable(f"the sweep cannot advance from t = {t!r} s by {step!r} s in floating point")
            t_prev, t = t, t_next
            guess = max(1.5 * step, tol)

    def _refine(self, key: tuple[int, int], lo: float, hi: float, *, start: bool) -> float:
        """Bisect the margin crossing of ``key`` in [lo, hi]; return the outer end (clear side).  When the
        budget is spent the bracket stays as it is (its outer end encloses the violation)."""
        while hi - lo > self.tol and time.perf_counter() <= self.deadline:
            mid = 0.5 * (lo + hi)
            bad, _, _ = self._pair_violates(key, mid)
            if bad == start:
                hi = mid
            else:
                lo = mid
        return lo if start else hi

    def _close(self, key: tuple[int, int, int], c: _Open, t_end: float) -> None:
        link = self.robot.collision_links[key[1]]
        kind = "obstacle" if key[0] == 0 else "self"
        obstacle = self.scene.names[key[2]] if key[0] == 0 else self.robot.collision_links[key[2]]
        prev = self._last_of.get(key)
        if prev is not None and c.t_start - prev.t_end <= self.tol:  # merge with the pair's previous one
            self.conflicts.remove(prev)
            lo = prev.t_start
            if prev.min_distance < c.min_d:
                c.min_d, c.t_min = prev.min_distance, prev.t_min
            c.known = c.known and prev.depth_known
        else:
            lo = c.t_start
        knots = np.asarray(self.traj.knots_affecting(lo, t_end), dtype=int)
        conflict = Conflict(lo, t_end, link, obstacle, c.min_d, knots, c.known, c.t_min, kind)
        self.conflicts.append(conflict)
        self._last_of[key] = conflict

    def _add_uncovered(self, lo: float, hi: float) -> None:
        if self.uncovered and abs(self.uncovered[-1][1] - lo) <= 1e-12 * max(1.0, abs(lo)):
            self.uncovered[-1] = (self.uncovered[-1][0], hi)
        else:
            self.uncovered.append((lo, hi))
