"""Collision check of a trajectory with clearance certified between the samples.

Trajectory protocol
-------------------
:func:`check` reads ``traj`` through :class:`splineopt.geometry.protocol.TrajectoryLike` only: ``traj(t)``,
``times``, ``dof``, ``duration``, ``speed_bound(t_start, t_end)`` (a guaranteed bound of the joint speeds)
and ``knots_affecting(t_start, t_end)``.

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
unknown depth (a BVH mesh, see :mod:`splineopt.geometry.proximity`) always counts as a violation.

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
from typing import Any

import numpy as np

from .._validation import as_float
from ..errors import CollisionBackendError, DomainError, InputError, ShapeError
from .config_radii import warm
from .hierarchy import SweptSpheres
from .link_rows import link_rows, packed
from .obstacles import Scene, as_scene
from .protocol import PROTOCOL_MEMBERS, TrajectoryLike
from .proximity import engine_for
from .reports import CheckReport, Conflict
from .robot import Robot
from .sweep import Sweep, Unprovable

__all__ = ["check", "set_up", "CheckReport", "Conflict"]

logger = logging.getLogger(__name__)


def _check_traj(traj: Any, robot: Robot) -> None:
    for attr in PROTOCOL_MEMBERS:
        if not hasattr(traj, attr):
            raise InputError(
                f"traj must follow the trajectory protocol (splineopt.geometry.protocol.TrajectoryLike); it has "
                f"no attribute {attr!r}"
            )
    if not callable(traj):
        raise InputError("traj must be callable as traj(t, nu=0)")
    if int(traj.dof) != robot.dof:
        raise ShapeError(f"traj.dof = {traj.dof} does not match robot.dof = {robot.dof}")


def warm_traj(traj: Any) -> None:
    """Call the trajectory's optional ``warm_up()`` (:class:`~splineopt.geometry.protocol.TrajectoryLike`):
    it loads whatever compiled code its evaluation and bounds use, before a clock starts."""
    hook = getattr(traj, "warm_up", None)
    if callable(hook):
        hook()


def check(
    traj: TrajectoryLike,
    robot: Robot,
    scene: Scene,
    *,
    margin: float = 0.0,
    t_span: tuple[float, float] | None = None,
    time_tol: float = 1e-3,
    max_samples: int = 1_000_000,
    time_budget: float | None = None,
    hierarchy: bool = False,
    self_collision: bool = True,
    self_margin: float = 0.0,
    conflict_step: float | None = None,
    swept: SweptSpheres | None = None,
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
        Wall-clock budget [s].  The sweep looks at the clock before every evaluation -- the compiled driver
        (:mod:`splineopt.geometry.compiled_sweep`) between its runs: as many samples as a quarter of the
        budget left buys at the largest time per evaluation the engine has measured (before it has one, at 1 ms
        per evaluation; at least 16, at most 256) -- and stops when the budget is spent (``complete=False``,
        ``budget_exceeded=True``, not certified), so the call returns within the budget plus the cost of one
        evaluation (one FK and the distance queries of one sample, about 0.01–1 ms) or of one run of the
        driver (16 compiled samples, about 0.1 ms, or about a quarter of the budget left at the run's start --
        more where an evaluation takes longer than the 1 ms assumed before one is measured -- and the
        bisection of the conflict ends it meets: at most about log2(step / time_tol) exact samples per end)
        plus the set-up.  The first call in a process also loads the sweep's compiled loops
        (:func:`splineopt.geometry.config_radii.warm`, about 1.5 s; about 75 s the first time after an install,
        when numba compiles them) before the clock starts.
    hierarchy : bool
        Prove whole intervals first by swept bounding spheres (:meth:`splineopt.geometry.sweep.Sweep.cover`),
        sweeping sample by sample only where that is inconclusive.  The certificate means the same either
        way.  Off by default: on the bundled suites its per-interval cost in Python outweighs the samples it
        saves (measured 10-50 % slower with the robot's self pairs on); it pays only for long spans far from
        every obstacle.
    self_collision : bool
        Certify the robot's own link pairs too (:meth:`splineopt.Robot.self_pairs`: different links that are
        not an allowed pair), by the same argument with the relative speed of the two links.  Their
        conflicts have ``kind="self"``.
    self_margin : float
        Required clearance between the robot's own links [m], >= 0 (``margin`` is for obstacles).
    conflict_step : float, optional
        Smallest step [s] of the sweep inside a conflict (default ``time_tol``).  A larger one walks
        through conflicts faster; a conflict's end is then located to ``conflict_step`` instead of
        ``time_tol`` (the interval still encloses every sampled violation).  The certificate is unchanged: a
        conflict is never certified.
    swept : SweptSpheres, optional
        Swept bounding spheres of ``traj`` (:class:`splineopt.geometry.hierarchy.SweptSpheres`, built on
        this very trajectory object, or :meth:`~splineopt.geometry.hierarchy.SweptSpheres.moved` to it):
        the grid intervals they prove clear of the obstacles (or of the self pairs) need no sample; the
        others are swept as usual, the obstacle pairs and the self pairs each only where they are not
        proved.  The certificate means the same.  Ignored when built on another trajectory.

    Returns
    -------
    CheckReport
        FCL failures are reported with ``certified=False`` and a ``reason``, never raised.

    Raises
    ------
    DomainError
        ``time_tol`` below the float resolution of the times (the sweep could not advance).
    """
    warm()  # the sweep's compiled loops, loaded once per process before the clock starts
    warm_traj(traj)  # and the trajectory's own (its speed bound), if it has any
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
    stride = 0.0 if conflict_step is None else as_float("conflict_step", conflict_step, minimum=0.0)
    q0 = eng.queries + eng.self_pairs.queries
    reason = None
    use_swept = swept is not None and swept.built_on(traj)
    if use_swept:
        sweeps = _swept_sweeps(traj, robot, sc, eng, m, tol, deadline, bool(self_collision), sm, stride, swept,
                               a, b)
    else:
        sweeps = _plain_sweeps(traj, robot, sc, eng, m, tol, deadline, bool(self_collision), sm, stride,
                               bool(hierarchy), a, b)
    try:
        for sw, spans, best_t in sweeps:
            left = max_samples - sum(x[0].samples for x in sweeps)  # the cap is the check's, over its sweeps
            if spans is None:
                sw.cover(a, b, left, bool(hierarchy))
            else:
                sw.run_spans(spans, left, best_t)
            if sw.capped or sw.out_of_time:
                break
    except CollisionBackendError as exc:
        reason = f"collision backend failure: {exc}"
        logger.warning("check(): %s", reason)
    except Unprovable as exc:
        reason = str(exc)
        logger.warning("check(): %s", reason)
    sweep = _Merged([x[0] for x in sweeps])
    complete = reason is None and not sweep.capped and not sweep.out_of_time
    conflicts = tuple(sorted(sweep.conflicts, key=lambda c: (c.t_start, c.link, c.obstacle)))
    uncovered = tuple(sorted(sweep.uncovered))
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


def set_up(traj: TrajectoryLike, robot: Robot, scene: Scene) -> bool:
    """Build what :func:`check` of ``traj`` against ``scene`` sets up before its first sample and keeps on the
    scene: the distance engine of (robot, scene) and the compiled sweep's arrays of its obstacle pairs and
    of the robot's self pairs, with those of the planner's compiled queries on them (its linearisation's
    rows, its probe).  They depend on the robot and the scene only (``traj`` is the kind of trajectory the
    sweeps will read), so a later check or planner call on the scene starts without that set-up; nothing
    is measured or certified here.  Returns False where the distance engine could not be built (the
    check then reports the failure)."""
    warm()
    warm_traj(traj)
    sc = as_scene(scene)
    try:
        eng = engine_for(robot, sc)
        if len(sc):
            t0 = float(traj.times[0])
            sw = Sweep(traj, robot, sc, eng, 0.0, 1e-3, self_collision=False)  # its sample and loop arrays
            sw._read(t0, float(traj.times[-1]))
            d = sw._drive_setup()
            if d is not None:  # the driver's static piece poses
                sw._place_static(d, t0)
            rows = link_rows(traj, robot, sc, eng)  # (on the obstacle pairs' packed arrays, which it builds)
            if rows is not None:  # and those of the linearisation's rows
                rows._static_poses(t0)
        if eng.self_pairs.n:
            packed(traj, robot, sc, eng, "self")
    except CollisionBackendError as exc:
        logger.info("set_up(): %s", exc)
        return False
    return True


def _spans(swept: SweptSpheres, ks: np.ndarray, proved: np.ndarray, a: float, b: float
           ) -> list[tuple[float, float]]:
    """The stretches of [a, b] that the intervals ``ks`` do not prove: those not ``proved`` and whatever of
    [a, b] lies outside the grid (merged, in time order)."""
    edges = swept.edges
    lo, hi = float(edges[0]), float(edges[-1])
    todo: list[tuple[float, float]] = []
    if a < lo:
        todo.append((a, min(b, lo)))
    bad = ks[~proved]
    if bad.size:  # runs of consecutive intervals, each one stretch (their edges are shared)
        cut = (bad[1:] != bad[:-1] + 1).nonzero()[0]
        firsts = np.concatenate([bad[:1], bad[cut + 1]]).tolist()
        lasts = np.concatenate([bad[cut], bad[-1:]]).tolist()
        todo += [(max(float(edges[u]), a), min(float(edges[v + 1]), b)) for u, v in zip(firsts, lasts)]
    if b > hi:
        todo.append((max(a, hi), b))
    out: list[tuple[float, float]] = []
    for u, v in todo:
        if out and out[-1][1] >= u:
            out[-1] = (out[-1][0], max(out[-1][1], v))
        else:
            out.append((u, v))
    return out


def _plain_sweeps(traj, robot, sc, eng, m, tol, deadline, self_collision, sm, stride, together, a, b):
    """The sweeps of a check of [a, b] [s] without swept spheres: ``[(Sweep, None, None)]`` -- one over every
    pair, or, unless ``together`` (a coarse pass asked for) and where the obstacle pairs alone can take the
    compiled pair loop (:meth:`Sweep._loop_setup`), one over the obstacle pairs and one over the self pairs
    (each then steps by its own pairs' covers) -- on a span shorter than ``SPLIT_MIN_SPAN`` only where the
    compiled driver takes both sweeps of it (:meth:`Sweep.driven`)."""
    if together or not (len(sc) and self_collision and eng.self_pairs.n and SPLIT_SWEEPS):
        return [(Sweep(traj, robot, sc, eng, m, tol, deadline, self_collision, sm, stride), None, None)]
    obstacles = Sweep(traj, robot, sc, eng, m, tol, deadline, False, sm, stride)
    if obstacles._loop is None:
        return [(Sweep(traj, robot, sc, eng, m, tol, deadline, self_collision, sm, stride), None, None)]
    own = Sweep(traj, robot, sc, eng, m, tol, deadline, True, sm, stride, obstacles=False)
    own._read_from = obstacles  # both sweep [a, b]: one compiled reader
    if b - a < SPLIT_MIN_SPAN and not (obstacles.driven(a, b) and own.driven(a, b)):
        return [(Sweep(traj, robot, sc, eng, m, tol, deadline, self_collision, sm, stride), None, None)]
    return [(obstacles, None, None), (own, None, None)]


#: whether a check without swept spheres sweeps the obstacle pairs and the self pairs separately where the
#: obstacle pairs can take the compiled pair loop (see _plain_sweeps); False: one sweep over every pair
SPLIT_SWEEPS = True
#: spans shorter than this [s] are swept once over every pair unless the compiled driver takes them: two sweeps
#: sample by sample do not pay there, two driven ones do (measured 2.1-3.0x faster than one sample-by-sample sweep
#: over every pair on 0.05-0.45 s spans of the bundled arm: benchmarks/check_split.py)
SPLIT_MIN_SPAN = 0.5


def _swept_sweeps(traj, robot, sc, eng, m, tol, deadline, self_collision, sm, stride, swept, a, b):
    """The sweeps of a check with swept spheres: ``[(Sweep, spans, best_t)]`` -- the obstacle pairs on the
    stretches the spheres do not prove clear of the obstacles, the self pairs on those they do not prove
    clear of each other."""
    out = []
    if len(sc):
        spans, best_t = _obstacle_stretches(swept, eng, a, b, m)
        out.append((Sweep(traj, robot, sc, eng, m, tol, deadline, False, sm, stride), spans, best_t))
    if self_collision and eng.self_pairs.n:
        ks = swept.intervals(a, b)
        proved = swept.self_bounds(eng.self_pairs, ks) >= sm
        out.append((Sweep(traj, robot, sc, eng, m, tol, deadline, True, sm, stride, obstacles=False),
                    _spans(swept, ks, proved, a, b), None))
    return out


def _obstacle_stretches(swept: SweptSpheres, eng: Any, a: float, b: float, m: float
                        ) -> tuple[list[tuple[float, float]], float | None]:
    """The stretches of [a, b] [s] that ``swept`` does not prove at least ``m`` [m] from ``eng``'s scene, and the
    time [s] of the smallest proved bound (None: none proved): in one compiled call where
    :meth:`SweptSpheres.obstacle_spans` applies, else from the intervals and their bounds (the same values)."""
    fused = swept.obstacle_spans(eng, a, b, m)
    if fused is not None:
        return fused
    ks = swept.intervals(a, b)
    lb = swept.obstacle_bounds(eng, ks)
    proved = lb >= m
    best_t = None
    if proved.any():
        j = int(np.argmin(np.where(proved, lb, np.inf)))
        best_t = min(max(float(swept.mid[ks[j]]), a), b)
    return _spans(swept, ks, proved, a, b), best_t


class _Merged:
    """The findings of the sweeps of one check, read as one sweep's (the first sweep's samples and
    clearances are those to the obstacles when it has obstacle pairs)."""

    def __init__(self, sweeps: list[Sweep]) -> None:
        self.conflicts = [c for sw in sweeps for c in sw.conflicts]
        self.uncovered = [u for sw in sweeps for u in sw.uncovered]
        self.outside = sorted(t for sw in sweeps for t in sw.outside)[:100]
        self.samples = sum(sw.samples for sw in sweeps)
        self.evaluations = sum(sw.evaluations for sw in sweeps)
        self.capped = any(sw.capped for sw in sweeps)
        self.out_of_time = any(sw.out_of_time for sw in sweeps)
        stopped = [sw for sw in sweeps if sw.capped or sw.out_of_time]
        self.t = stopped[0].t if stopped else sweeps[-1].t
        obs = [sw for sw in sweeps if sw.n_obs]
        best = min(obs, key=lambda sw: sw.min_clear) if obs else sweeps[0]
        self.min_clear, self.min_time = (best.min_clear, best.min_time) if obs else (math.inf, math.nan)
        self.min_self = min(sw.min_self for sw in sweeps)
        if len(obs) == 1:
            self.sample_t, self.sample_d = obs[0].sample_t, obs[0].sample_d
        elif obs:
            t = [x for sw in obs for x in sw.sample_t]
            d = [x for sw in obs for x in sw.sample_d]
            order = sorted(range(len(t)), key=t.__getitem__)
            self.sample_t, self.sample_d = [t[i] for i in order], [d[i] for i in order]
        else:
            self.sample_t = [x for sw in sweeps for x in sw.sample_t]
            self.sample_d = [x for sw in sweeps for x in sw.sample_d]


def _frozen(values: list[float]) -> np.ndarray:
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


