"""How a :class:`~splineopt.planner.Planner` finds what it must fix: the first check of an :meth:`avoid` call
(coarse in time, walking through conflicts in strides, its isolated unproved stretches checked again finely),
and the plain probes of single configurations.

:class:`Detection` is a mix-in of the Planner; it reads the planner's ``robot``, ``scene``, ``margin``,
``time_tol``, ``detect_tol``, ``self_collision``, ``self_margin``, ``_subscene`` and ``_clock``.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Callable

import numpy as np

from ..geometry import link_rows
from ..geometry.certify import check
from ..geometry.proximity import engine_for
from ..geometry.reports import CheckReport
from ..geometry.sweep import Sweep
from ..trajectory import Trajectory

__all__ = ["Detection", "CONFLICT_STRIDE", "CONFLICT_STRIDE_MAX"]

#: the checks of an avoid() call walk through conflicts in steps of at least this many detect_tol (their ends
#: are then located to that stride; the planner pads the intervals anyway) -- up to CONFLICT_STRIDE_MAX of them
#: where half the trajectory's mean knot interval is longer (a fix moves knots: an end located far better than
#: the knots are apart changes nothing)
CONFLICT_STRIDE, CONFLICT_STRIDE_MAX = 4.0, 8.0


class Detection:
    """The first check and the probes of the planner (see the module docstring)."""

    def _first_check(self, traj: Trajectory, need: list[Any], need_self: bool, t_now: float, tn: float,
                     deadline: float, swept: Any = None) -> CheckReport:
        """The check that finds the conflicts of ``traj`` on [t_now, tn] with the obstacles ``need`` (and
        the self pairs when ``need_self``): at the resolution ``detect_tol``, then the stretches it left
        uncovered again at ``time_tol``; it walks through conflicts in steps of at least
        ``CONFLICT_STRIDE * detect_tol`` (when ``detect_tol > time_tol``; else it is the plain check).  The
        combined report certifies exactly what the two sweeps proved (its samples are the union of theirs)."""
        kw = dict(margin=self.margin, self_collision=need_self, self_margin=self.self_margin)
        scene = self._subscene(need)
        coarse = max(self.detect_tol, self.time_tol)
        report = check(traj, self.robot, scene, t_span=(t_now, tn), time_tol=coarse, swept=swept,
                       conflict_step=self._stride(traj), time_budget=_remaining(deadline, self._clock), **kw)
        if coarse == self.time_tol or not report.uncovered or not report.complete:
            return report
        # a stretch next to a conflict is fixed with it; the others may be clear at the finer resolution
        near = [(c.t_start - 2.0 * coarse, c.t_end + 2.0 * coarse) for c in report.conflicts]
        alone = [(u, v) for u, v in report.uncovered if not any(a <= v and u <= b for a, b in near)]
        if not alone:
            return report
        parts = [check(traj, self.robot, scene, t_span=(u, v), time_tol=self.time_tol, swept=swept,
                       time_budget=_remaining(deadline, self._clock), **kw) for u, v in alone]
        return _combined(report, alone, parts)

    def _stride(self, traj: Trajectory) -> float | None:
        """The conflict stride of the planner's checks of ``traj`` [s] (a conflict is never certified, so its
        inside is walked at this step; None: the plain check): CONFLICT_STRIDE detect_tol, up to
        CONFLICT_STRIDE_MAX of them where half the mean knot interval is longer."""
        coarse = max(self.detect_tol, self.time_tol)
        if not coarse > self.time_tol:
            return None
        half_gap = 0.5 * (float(traj.times[-1]) - float(traj.times[0])) / max(traj.n_segments, 1)
        return min(CONFLICT_STRIDE_MAX, max(CONFLICT_STRIDE, half_gap / coarse)) * coarse

    @property
    def _check_kw(self) -> dict[str, Any]:
        return dict(self_collision=self.self_collision, self_margin=self.self_margin)

    def _violated_at(self, q: np.ndarray, t: float, own: bool = True) -> bool:
        """Whether configuration ``q`` at time ``t`` [s] is closer than the margin to an obstacle, or (with
        self-collision on, unless ``own`` is False) closer than ``self_margin`` between two checked links
        (plain, no certificate)."""
        eng = engine_for(self.robot, self.scene)
        lb = eng.set_state(self._within(q), float(t))  # one placement for the obstacles and the self pairs
        # only the pairs whose sphere bound is below the margin can violate it: exact queries for those
        for e, p in zip(*np.nonzero(lb < self.margin)):
            if eng.exact(int(e), int(p))[0] < self.margin:
                return True
        if not (self.self_collision and own):
            return False
        sp = eng.self_pairs
        for k in np.flatnonzero(sp.lower_bounds() < self.self_margin).tolist():
            if sp.exact(k)[0] < self.self_margin:
                return True
        return False

    def _probe(self, traj: Trajectory, ts: np.ndarray, swept: Any = None) -> list[float]:
        """The times among ``ts`` at which the obstacle margin is violated (plain samples, no certificate):
        every time in one compiled call where :func:`splineopt.geometry.link_rows.probe` applies; else, with
        the swept spheres of ``traj`` (:class:`~splineopt.geometry.hierarchy.SweptSpheres`), the times in grid
        intervals they prove clear of the margin are not sampled (none of them can violate it).

        The self pairs are not probed: a local change driven by the obstacles rarely brings two links
        together (on the bundled suites the self probe never found a violation the obstacle probe missed),
        and the certified re-check that follows a clear probe covers them."""
        ts = np.asarray(ts, dtype=float)
        qs = traj(ts)
        eng = engine_for(self.robot, self.scene)
        if ts.size:  # every time in one compiled call per pair kind (cheaper than the swept-sphere filter below)
            got = link_rows.probe(traj, self.robot, self.scene, eng, self._within(qs),
                                  ts, self.margin, None)
            if got is not None:  # the engine measures where the compiled probe cannot tell
                return [s for s, v, q in zip(ts.tolist(), got.tolist(), qs)
                        if v == 1 or (v == -1 and self._violated_at(q, s, own=False))]
        if swept is not None and swept.built_on(traj) and ts.size:
            # a configuration outside the joint limits is probed clipped into them (_violated_at), which the
            # spheres of the trajectory itself do not bound: those times are always probed
            inside = np.all((qs >= self.robot.lower) & (qs <= self.robot.upper), axis=1)
            keep = ~(self._proved_clear(swept, ts) & inside)
            ts, qs = ts[keep], qs[keep]
        if not ts.size:
            return []
        # the sphere bounds of every pair in one compiled call per time (Sweep.violates), as _violated_at
        sw = Sweep(traj, self.robot, self.scene, eng, self.margin, self.time_tol, self_collision=False)
        bad = []
        for s, q in zip(ts.tolist(), qs):
            hit = sw.violates(self._within(q), s)
            if hit is None:
                hit = self._violated_at(q, s, own=False)
            if hit:
                bad.append(s)
        return bad

    def _proved_clear(self, swept: Any, ts: np.ndarray) -> np.ndarray:
        """Which of the times ``ts`` [s] lie in a grid interval of ``swept`` whose bounds keep the obstacle
        margin -- a boolean mask."""
        edges = swept.edges
        inside = (ts >= edges[0]) & (ts <= edges[-1])
        ks = np.clip(np.searchsorted(edges, ts, side="right") - 1, 0, edges.size - 2)
        uk, inv = np.unique(ks, return_inverse=True)
        eng = engine_for(self.robot, self.scene)
        clear = swept.obstacle_bounds(eng, uk) >= self.margin
        return inside & clear[inv]

    def _within(self, q: np.ndarray) -> np.ndarray:
        """q clipped into the joint limits (a trajectory may graze them between knots by rounding)."""
        return np.minimum(np.maximum(q, self.robot.lower), self.robot.upper)

    @staticmethod
    def _outside_min(report: CheckReport, spans: list[tuple[float, float]]) -> float:
        """Smallest sampled clearance of the first check outside the changed spans (unchanged there): the
        samples at times ``t`` with ``t <= a`` or ``t >= b`` for every span ``(a, b)``; NaN if one of them is NaN,
        inf if there is none.  (A loop over the few samples: cheaper inside an event than numpy's masks.)"""
        best = math.inf
        for t, d in zip(report.sample_times.tolist(), report.sample_clearances.tolist()):
            for a, b in spans:
                if a < t < b:
                    break
            else:
                if not d >= best:
                    if d != d:
                        return d
                    best = d
        return best


def _remaining(deadline: float, clock: Callable[[], float]) -> float | None:
    """The budget left until ``deadline`` [s] on ``clock`` for a :func:`check` call (None: no deadline)."""
    if deadline == math.inf:
        return None
    return max(deadline - clock(), 1e-9)


def _combined(report: CheckReport, redone: list[tuple[float, float]], parts: list[CheckReport]) -> CheckReport:
    """``report`` with its uncovered stretches ``redone`` replaced by the finer checks ``parts`` of each."""
    conflicts = tuple(sorted(list(report.conflicts) + [c for p in parts for c in p.conflicts],
                             key=lambda c: (c.t_start, c.link, c.obstacle)))
    kept = [u for u in report.uncovered if u not in redone]
    uncovered = tuple(sorted(kept + [u for p in parts for u in p.uncovered]))
    complete = all(p.complete for p in parts)
    budget = any(p.budget_exceeded for p in parts)
    reasons = [p.reason for p in parts if p.reason is not None]
    if kept:
        reasons.insert(0, f"{len(kept)} stretch(es) next to a conflict could not be certified")
    if report.conflicts:
        reasons.insert(0, f"{len(report.conflicts)} conflict(s) with clearance below the margin {report.margin} m")
    certified = complete and not conflicts and not uncovered
    t = np.concatenate([report.sample_times] + [p.sample_times for p in parts])
    d = np.concatenate([report.sample_clearances] + [p.sample_clearances for p in parts])
    order = np.argsort(t, kind="stable")
    t, d = t[order], d[order]
    t.setflags(write=False)
    d.setflags(write=False)
    best = min([report] + parts, key=lambda r: r.min_clearance)
    return replace(
        report, certified=certified, conflicts=conflicts, uncovered=uncovered, complete=complete,
        budget_exceeded=budget, reason=None if certified else "; ".join(reasons) or "not certified",
        samples=report.samples + sum(p.samples for p in parts),
        evaluations=report.evaluations + sum(p.evaluations for p in parts),
        queries=report.queries + sum(p.queries for p in parts),
        min_clearance=best.min_clearance, min_clearance_time=best.min_clearance_time,
        min_self_clearance=min([report.min_self_clearance] + [p.min_self_clearance for p in parts]),
        compute_time=report.compute_time + sum(p.compute_time for p in parts),
        sample_times=t, sample_clearances=d)
