"""The forward sweep behind :func:`splineopt.check`: samples, coverage steps, conflicts, the coarse pass.

The argument is in the module docstring of :mod:`splineopt.geometry.certify`; this module holds its state
machine.  Pairs are numbered flat: element / obstacle-piece pairs first, then the robot's self pairs.
"""

from __future__ import annotations

import math
import time
from functools import cached_property
from typing import Any

import numpy as np

from ..errors import InputError
from .compiled_sample import CompiledSample, Unprovable
from .compiled_sweep import CompiledSweep, _Open
from .config_radii import ConfigRadii
from .obstacles import Scene
from .reports import Conflict
from .robot import Robot

__all__ = ["Sweep", "Unprovable", "COARSE_INTERVALS", "COARSE_STEP", "COARSE_DEPTH", "COARSE_MIN_SPAN"]


#: The coarse pass: at least COARSE_INTERVALS intervals of at most COARSE_STEP [s] on its first level, and
#: COARSE_DEPTH levels of halving below it.
COARSE_INTERVALS, COARSE_STEP, COARSE_DEPTH = 8, 0.5, 4
#: spans shorter than this [s] go to the sample-by-sample sweep directly (the coarse pass does not pay there)
COARSE_MIN_SPAN = 3.0


class Sweep(CompiledSample, CompiledSweep):
    """State of one forward sweep of :func:`check`."""

    def __init__(self, traj: Any, robot: Robot, scene: Scene, eng: Any, margin: float, tol: float,
                 deadline: float = math.inf, self_collision: bool = True, self_margin: float = 0.0,
                 conflict_step: float = 0.0, obstacles: bool = True) -> None:
        self.traj, self.robot, self.scene, self.eng = traj, robot, scene, eng
        # pairs are numbered flat: element / piece pairs first (row-major), then the self pairs
        self.sp = eng.self_pairs if self_collision else None
        self.n_obs = eng.n_elements * eng.n_pieces if obstacles else 0
        self.n_self = self.sp.n if self.sp is not None else 0
        self.self_m = self_margin
        self.m, self.tol = margin, tol
        self.conflict_step = conflict_step
        self.deadline = deadline
        self.out_of_time = False
        self.R = robot.radii_base
        # the bounding-sphere centre of element e lies within its sphere radius of every point of the
        # element's bounding set, so a revolute joint moving e adds that radius to the centre's speed radius
        self.sphere_rev = robot.element_radius_rev
        self.cfg = ConfigRadii.of(robot)
        self.V = eng.piece_speed
        self.elink = robot.element_link
        self.pobs = eng.piece_obstacle
        # the prismatic strokes enter the radii: (velocity index, D) with R(stroke) = R0 + sum stroke_v D;
        # the element links and piece obstacles as lists (the same for every sweep of the engine)
        lists = eng.__dict__.get("_sweep_lists")
        if lists is None or lists[0] is not robot:
            slides = [(int(v), robot.radii_slide[k]) for k, v in enumerate(robot.slide_joints)]
            lists = eng._sweep_lists = (robot, slides, [int(x) for x in robot.element_link],
                                        [int(x) for x in eng.piece_obstacle])
        _, self.slides, self.elink_list, self.pobs_list = lists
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
        self._at: tuple[float, float] = (math.nan, 0.0)
        self._motion_at: Any = None
        self._reader: Any = None
        # another sweep of the same check over the same trajectory, whose compiled reader this one takes where
        # it reads the same span (set by the check), and the span this one last read
        self._read_from: Sweep | None = None
        self._read_span: tuple[float, float] | None = None
        self._pending: Any = None  # a forward sample the compiled driver took and handed over (compiled_sweep)
        self._fast = self._fast_setup()
        self._loop = self._loop_setup()

    # what only the sample-by-sample path reads, made at its first use
    @cached_property
    def margins(self) -> list[float]:
        """The margin of every pair [m] (obstacle pairs first, then the self pairs)."""
        return [self.m] * self.n_obs + [self.self_m] * self.n_self

    @cached_property
    def margin_vec(self) -> np.ndarray:
        """:attr:`margins` as an array."""
        return np.array(self.margins)

    @cached_property
    def _zero_speed(self) -> np.ndarray:
        return np.zeros(self.robot.dof)

    # --------------------------------------------------------------------------------------------
    def _q(self, t: float) -> np.ndarray:
        q = np.asarray(self.traj(t), dtype=float).reshape(-1)
        # finite iff the sum is (a NaN or an infinity makes it NaN or infinite; finite positions of a robot
        # cannot overflow it)
        if q.shape != (self.robot.dof,) or not math.isfinite(q.sum()):
            raise InputError(f"traj({t}) must return {self.robot.dof} finite positions, got {q!r}")
        return q

    def _note_limits(self, q: np.ndarray, t: float) -> None:
        """List ``t`` in ``outside_limits`` (at most 100) when ``q`` is outside the joint limits."""
        if len(self.outside) < 100 and bool(((q < self.robot.lower) | (q > self.robot.upper)).any()):
            self.outside.append(t)

    def _speed(self, t: float, t_end: float) -> np.ndarray:
        s = np.asarray(self.traj.speed_bound(t, t_end), dtype=float).reshape(-1)
        # all finite and >= 0: the smallest is >= 0 (False for a NaN) and the sum is finite
        if s.shape != (self.robot.dof,) or not (s.min() >= 0.0 and math.isfinite(s.sum())):
            raise InputError(f"traj.speed_bound({t}, {t_end}) must return {self.robot.dof} finite values >= 0")
        return s

    def _radii(self, q: np.ndarray, h: float, s: np.ndarray) -> np.ndarray:
        """Speed radii (n_elements, dof) while the joints move at most ``s`` [rad/s] for ``h`` [s] from ``q``,
        the robot being placed at ``q``: the configuration-independent radii at the prismatic strokes
        ``|q_v| + s_v h`` actually reachable in that time (never the limits), each lowered to the lever arm
        measured at the placement (:mod:`splineopt.geometry.config_radii`)."""
        R = self.R
        for v, D in self.slides:
            R = R + (abs(float(q[v])) + float(s[v]) * h) * D
        return self.cfg.radii(self.eng.element_centre, R, h, s)

    def _pair_speeds(self, R: np.ndarray, s: np.ndarray) -> list[float]:
        """Speed bounds [m/s] of every pair (flat order) for element radii ``R`` and joint speeds ``s``."""
        if self.n_obs:
            L = ((R @ s)[:, None] + self.V[None, :]).ravel()
        else:
            L = np.zeros(0)
        if self.n_self:
            L = np.concatenate([L, self.sp.speeds(R, s)])
        if not np.all(np.isfinite(L)):
            raise Unprovable("a speed bound of the robot's links is not finite")
        return L.tolist()

    def _bounds(self, q: np.ndarray, t: float) -> list[float]:
        """Place robot and scene at (q, t); the bounding-sphere bounds of every pair (flat order)."""
        lb = self.eng.set_state(q, t)
        lbl = lb.ravel().tolist() if self.n_obs else []
        if self.n_self:
            lbl += self.sp.lower_bounds().tolist()
        if not math.isfinite(sum(lbl)):
            raise Unprovable(f"a bounding-sphere distance is not finite at t = {t!r} s")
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

    def _normal_speed(self, k: int, d: float, res: Any, R: np.ndarray, s: np.ndarray) -> float:
        """Speed bound [m/s] of the separating-plane gap of obstacle pair ``k`` over the step: the motion of
        the element's points along the plane's fixed normal (:meth:`ConfigRadii.normal_speed`) plus the
        piece's speed, when :meth:`ProximityEngine.certified_lower` measured the gap along the witness
        direction; else the pair's full speed bound."""
        eng = self.eng
        e, p = divmod(k, eng.n_pieces)
        full = float(R[e] @ s) + float(self.V[p])
        n = eng.plane_normal(e, p, d, res)
        if n is None:
            return full
        Ln = self.cfg.normal_speed(e, n, R, s) + float(self.V[p])
        if not math.isfinite(Ln):
            raise Unprovable("a speed bound of the robot's links is not finite")
        return min(Ln, full)

    def _key(self, k: int) -> tuple[int, int, int]:
        """The conflict key of pair ``k``: (0, link, obstacle) or (1, link a, link b)."""
        if k < self.n_obs:
            e, p = divmod(k, self.eng.n_pieces)
            return 0, self.elink_list[e], self.pobs_list[p]
        j = k - self.n_obs
        return 1, self.sp.link_a[j], self.sp.link_b[j]

    def _sample(self, t: float, h: float, span: tuple[float, float] | None):
        """Evaluate the sample at ``t`` for a proposed step ``h`` with the speed bound of the trajectory on
        ``span`` (None: no step, the exact clearance only).

        Pairs are visited in the order of their bounding-sphere bound.  A pair gets an exact query when its
        sphere bound could be the smallest distance at ``t`` or could cover less than the current step; a
        clear pair then gets its certified (separating-plane) distance when that could limit the step.
        Returns ``(best, violations, step, unproved)``: the exact clearance to the obstacles at ``t``;
        ``{key: (min distance, depth_known)}`` (see :meth:`_key`); the covered step; and whether some clear
        pair covers less than ``tol`` (so a floored step would be unproved for it).
        """
        tol = self.tol
        self._at = (t, h)
        q, s, outside = self._values(t, h, span)
        self.evaluations += 1
        if outside is None:
            self._note_limits(q, t)
        elif outside and len(self.outside) < 100:
            self.outside.append(t)
        fast_certify = None
        fast_pair = self.FAST_PAIRS
        if s is not None and self._loop is not None:
            got = self._fast_sample(q, t, h, s)
            if got[0] is not None:
                return got
            _, lbl, Rs, Ll = got
            fast_certify = self._fast["certify"]
        elif s is not None and self._fast is not None:
            lbl, Rs, Ll = self._fast_bounds(q, t, h, s)
            fast_certify = self._fast["certify"]
        elif s is not None:
            lbl = self._bounds(q, t)
            Rs = self._radii(q, h, s)
            Ll = self._pair_speeds(Rs, s)
        else:
            lbl = self._bounds(q, t)
            Rs = None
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
            pre = None  # (certified distance, gap speed, second-order cover) measured with the distance
            if kind == 0 and fast_certify is not None and fast_certify[k] and fast_pair:
                pre = self._fast_pair(k, Rs, s)
            if pre is not None:
                d, known, res = pre[0], True, None
            else:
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
                c2 = 0.0
                if pre is not None:
                    _, lower, Ln, c2 = pre
                    gap = max(lower - m, 0.0)
                elif kind == 0 and fast_certify is not None and fast_certify[k] and d > 0.0:
                    lower, Ln, c2 = self._fast_certify(k, d, res, Rs, s)
                    gap = max(lower - m, 0.0)
                else:
                    gap = max(self._certified(k, d, res) - m, 0.0)
                    Ln = self._normal_speed(k, d, res, Rs, s) if kind == 0 else L
                cover = gap / Ln if Ln > 0.0 else math.inf
                if c2 > cover:
                    cover = c2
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

    def violates(self, q: np.ndarray, t: float) -> bool | None:
        """Whether configuration ``q`` (within the joint limits) at time ``t`` [s] is closer than a pair's
        margin (plain, no certificate): the sphere bounds of every pair in one compiled call, then exact
        distances for the pairs they do not clear.  None where the compiled bounds do not apply or are not
        finite (ask :meth:`Planner._violated_at`)."""
        if self._fast is None:
            return None
        try:
            lb, _, _ = self._fast_prelude(q, t, 0.0, self._zero_speed)
        except Unprovable:
            return None
        margins = self.margins
        for k in np.flatnonzero(lb < self.margin_vec).tolist():
            if self._exact(k)[0] < margins[k]:
                return True
        return False

    def _pair_violates(self, key: tuple[int, int, int], t: float) -> tuple[bool, float, bool]:
        """Whether the pair group ``key`` (see :meth:`_key`) violates the margin at ``t`` (bisection)."""
        lbl = self._bounds(self._position(t), t)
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
        if not hierarchy or not b - a >= COARSE_MIN_SPAN:
            self.run(a, b, max_samples)
            return
        spans, best_t = self._coarse(a, b)
        if self.out_of_time:
            return
        self.run_spans(spans, max_samples, best_t)

    def run_spans(self, spans: list[tuple[float, float]], max_samples: int, best_t: float | None) -> None:
        """Sweep each of ``spans`` (the stretches a bound over whole intervals left open); when none needed a
        sample, one exact sample at ``best_t`` (where the proved bound came closest) gives min_clearance."""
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
        edges = [a + (b - a) * k / n0 for k in range(n0)] + [b]  # the last edge is b itself, not a rounding of it
        todo = [(edges[k], edges[k + 1], 0) for k in range(n0)]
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
            s = self._speed(u, v)
            lb = np.array(self._bounds(q, w))
            self.evaluations += 1
            v_c = np.array(self._pair_speeds(self._radii(q, r, s) + self.sphere_rev, s))
            bound = lb - v_c * r - self.margin_vec
            low = float(bound.min())
            if not math.isfinite(low):
                raise Unprovable(f"a coarse distance bound is not finite on [{u!r}, {v!r}] s")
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
        self._read(a, b)
        open_: dict[tuple[int, int], _Open] = {}
        t, t_prev = a, a
        guess = (b - a) / 8.0
        island: tuple[float, float, float] | None = None  # (lo, hi, centre): proved clear, ahead of t
        strided = False  # the last step was the conflict stride: the open conflicts reach the next sample
        drive = self._drive_setup()  # the compiled driver of the sweep (None: sample by sample)
        handed = False  # the driver handed the sweep back: this loop takes the next sample itself
        # ... starting with the forward sample at t (the driver took the centred one; its results may come
        # with it in self._pending)
        forward = False
        while True:
            self.t = t
            if t >= b and not open_ and self.samples > 0:
                return  # covered up to b (a stretch that was not is listed in uncovered)
            if time.perf_counter() > self.deadline:
                self.out_of_time = True
                for key, c in open_.items():
                    self._close(key, c, t)
                return
            if drive is not None and not handed and t < b:
                code, t, t_prev, guess, island, forward, strided = self._drive(
                    drive, t, t_prev, guess, island, a, b, max_samples, open_, strided)
                handed = code == 1  # HANDOVER (else: DONE, or YIELD to read the clock)
                continue
            last = t >= b
            if forward:
                forward = False
            elif island is not None and island[0] <= t:
                t_prev, t = island[2], max(t, island[1])
                island = None
                handed = False
                continue
            elif island is None and not open_ and not last and self.samples + 1 < max_samples:
                # centred sample (when the forward sample after it stays within max_samples): at t + g with
                # the speed bound over [t, t + 2 g]; a sample covers both
                # sides, so if it covers g the frontier moves by 2 g for one evaluation.  If it covers less
                # but is clear, its covered stretch is kept as an island that the forward sweep jumps over;
                # a violation there is discarded and found again by the forward sweep.
                g = min(guess, 0.5 * (b - t))
                if g > tol:
                    tc = t + g
                    best, viol, tau, _ = self._sample(tc, g, (t, t + 2.0 * g))
                    self.samples += 1
                    self.sample_t.append(tc)
                    self.sample_d.append(best)
                    if best < self.min_clear:
                        self.min_clear, self.min_time = best, tc
                    if not viol and tau >= g:
                        t_prev, t = tc, min(t + 2.0 * g, b)
                        guess = 1.5 * g
                        handed = False
                        continue
                    if not viol and tau > tol:
                        island = (tc - tau, min(tc + tau, b), tc)
                    guess = max(tau, tol)
            h = 0.0 if last else min(guess, b - t)
            cut = False  # the proposal shortened to reach the island
            if island is not None and not last:
                gap = max(island[0] - t, tol)
                if gap < h:
                    h, cut = gap, True
            if self._pending is not None:  # the driver took this sample and handed it over
                best, viol, step, unproved = self._pending
                self._pending = None
            else:
                best, viol, step, unproved = self._sample(t, h, (t, t + h) if h > 0 else None)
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
                self._close(key, c, t if strided else self._refine(key, c.t_last, t, start=False))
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
            # Inside a conflict the step may be raised to ``conflict_step``: the stretch then lies within the
            # open conflicts, which are closed at the next sample at the earliest (not refined back).
            strided = bool(open_) and step < self.conflict_step
            if strided:
                step = min(self.conflict_step, b - t)
            elif step < tol:
                step = min(tol, b - t)
                if unproved:
                    self._add_uncovered(t, t + step)
            t_next = min(t + step, b)
            if not t_next > t:
                raise Unprovable(f"the sweep cannot advance from t = {t!r} s by {step!r} s in floating point")
            t_prev, t = t, t_next
            # a proposal shortened to reach an island tells nothing of the scale of the steps: where the sample
            # covered it, the guess stays (from the island's side the walk goes on at that scale)
            grown = max(1.5 * step, tol)
            guess = max(grown, guess) if cut and step >= h else grown
            handed = False

    def _refine(self, key: tuple[int, int], lo: float, hi: float, *, start: bool) -> float:
        """Bisect the margin crossing of ``key`` in [lo, hi] to ``time_tol``; return the outer end (clear
        side).  When the budget is spent the bracket stays as it is (its outer end encloses the violation)."""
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
