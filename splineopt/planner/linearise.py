"""Linearisation of the avoidance problem: the influence of a knot set (:class:`Influence`, the change affine
in the displacements) and the rows of the QP in the knot displacements (or profile coefficients) --
clearance to the obstacles and between the robot's links at witness samples, joint position, velocity and
acceleration limits at limit samples.

:class:`Linearisation` is a mix-in of :class:`splineopt.planner.Planner`; it reads the planner's ``robot``,
``scene``, ``margin``, ``buffer``, ``activation``, ``self_collision``, ``self_margin``, ``limits``,
``method``, ``criterion`` and ``window``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .._kernel_cache import load
from ..geometry.link_rows import link_rows, near_lists, packed, self_near_many
from ..geometry.proximity import engine_for
from ..trajectory import Trajectory

__all__ = ["Influence", "Linearisation", "LIMIT_SAFETY", "SELF_ACTIVATION", "linspace", "eye"]

#: link pairs within ``self_margin`` + this [m] (at most the planner's ``activation``) get a QP row: the
#: robot's own links are near each other all the time, and the certified re-check adds the witnesses of any
#: pair a step brings closer
SELF_ACTIVATION = 0.02


#: the QP keeps this far inside every limit (rad, rad/s, rad/s²) so that OSQP's tolerance (eps 1e-6 on
#: unit-scaled rows) cannot put a sample over it
LIMIT_SAFETY = 1e-5


#: the margin [rad] by which the Bezier control points of a candidate's pieces must lie inside the joint limits
#: for the position limits to hold without samples (far above the rounding of an evaluation, so that no
#: sample could then fall outside)
POSITION_GUARD = 1e-9


#: whether the QP's clearance and limit rows are formed by the compiled kernels of :mod:`._qp_rows` (False: by
#: the numpy expressions; the tests compare the two)
USE_COMPILED_ROWS = True


#: whether the linearisation takes the witnesses' rows, self-pair filters and the limit rows in one compiled call
#: (:func:`._qp_rows.witness_rows`; False: one call each, then the rows from their arrays; the tests compare
#: the two)
USE_FUSED_ROWS = True


def rows_kernels() -> Any:
    """The compiled QP rows (:mod:`._qp_rows`), loaded and warmed up once per process (the planner does it at
    construction, outside every call's clock), or None (numba missing, or :data:`USE_COMPILED_ROWS` off)."""
    return load("splineopt.planner._qp_rows") if USE_COMPILED_ROWS else None


_ARANGE: dict[int, np.ndarray] = {}


def linspace(start: Any, stop: Any, num: int) -> np.ndarray:
    """``np.linspace(start, stop, num)`` for float scalars or 1-D float arrays of ends, with numpy's arithmetic
    (the same values, bit for bit) and less of its overhead."""
    if num < 2:
        return np.linspace(start, stop, num)
    y = _ARANGE.get(num)
    if y is None:
        y = _ARANGE[num] = np.arange(float(num))
    div = num - 1
    if (type(start) is float or np.ndim(start) == 0) and (type(stop) is float or np.ndim(stop) == 0):
        delta = float(stop) - float(start)
        step = delta / div
        out = (y / div) * delta if step == 0 else y * step
        out = out + float(start)
        out[-1] = stop
        return out
    start, stop = np.asarray(start, dtype=float), np.asarray(stop, dtype=float)
    delta = stop - start
    step = delta / div
    col = y.reshape(-1, 1)
    out = (col / div) * delta if bool((step == 0).any()) else col * step
    out += start
    out[-1, ...] = stop
    return out


def _plain(a: Any) -> np.ndarray:
    """``a`` as a writable C-contiguous float array (itself where it is one): the one layout the compiled rows
    are compiled for."""
    a = np.ascontiguousarray(a, dtype=float)
    return a if a.flags.writeable else a.copy()


_EYES: dict[int, np.ndarray] = {}


def eye(n: int) -> np.ndarray:
    """The identity of size ``n`` (read-only, kept per size)."""
    got = _EYES.get(n)
    if got is None:
        got = _EYES[n] = np.eye(n)
        got.setflags(write=False)
    return got


class Influence:
    """The change of a trajectory ``base`` by a local modification of some knots, affine in the knot
    displacements M (k, dof) -- or in the coefficients of a displacement profile: q(s) = u0(s) + Σ_r φ_r(s)
    M_r, the same φ_r in every joint.  φ_r comes from the engine's unit change (its knot data evaluated once:
    :meth:`Trajectory._unit_change`) where it has one, else from the unit trajectories U_r (φ_r = U_r − u0,
    made by ``make_units`` when first needed).

    Attributes: ``u0`` (the trajectory at M = 0), ``k`` (the number of φ_r), ``span`` (the open interval
    [s] the modification changes)."""

    __slots__ = ("u0", "k", "span", "_base", "_change", "_make_units", "_units")

    def __init__(self, base: Trajectory, u0: Trajectory, k: int, span: tuple[float, float],
                 change: tuple[int, np.ndarray] | None = None, make_units: Any = None,
                 units: list[Trajectory] | None = None) -> None:
        self.u0, self.k, self.span = u0, k, span
        self._base, self._change, self._make_units, self._units = base, change, make_units, units

    @property
    def units(self) -> list[Trajectory]:
        """The unit trajectories U_r (made on first use where the engine's unit change answers)."""
        if self._units is None:
            self._units = self._make_units()
        return self._units

    def responses(self, groups: list[np.ndarray], nu: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """``(base, phi)`` per group of times: ``u0`` at them (T, dof) and φ (T, k), for the derivative
        ``nu``; ``u0`` and the unit change evaluated once at all the groups (the same values as group by
        group: every time is evaluated on its own)."""
        every = np.concatenate(groups) if len(groups) > 1 else groups[0]
        at = self.u0(every, nu)  # (T, dof)
        phi = None
        if self._change is not None:
            phi = self._base._change_values(*self._change, every, nu)
        if phi is None:  # the change of joint 0 of every unit trajectory (T, k)
            phi = np.empty((every.size, self.k))
            for r, U in enumerate(self.units):
                np.subtract(U(every, nu)[:, 0], at[:, 0], out=phi[:, r])
        out, lo = [], 0
        for ts in groups:
            hi = lo + ts.size
            out.append((at[lo:hi], phi[lo:hi]))
            lo = hi
        return out


class Linearisation:
    """The QP rows of the planner (see the module docstring)."""

    def _modify_kw(self, base: Trajectory, t_now: float, method: str | None = None) -> dict[str, Any]:
        """The keywords of the planner's modifications of ``base`` (``method`` None: the planner's)."""
        return dict(method=self.method if method is None else method, criterion=self.criterion,
                    window=self.window, t_now=t_now if t_now > base.times[0] else None)

    def _influence(self, base: Trajectory, knots: list[int], t_now: float, Phi: np.ndarray | None = None,
                   method: str | None = None) -> Influence:
        """The change of ``base`` by a modification of the sorted ``knots``: U_0 = base.modify(knots, 0)
        (``base`` itself where the engine's change is additive, :attr:`Trajectory.MODIFY_ADDS`) and the unit
        responses φ_r: knot r moved by one radian in every joint, or with a profile basis ``Phi`` (len(knots),
        nb) the knots moved by column r.  The change is affine, q(s) = U_0(s) + Σ_r φ_r(s) M_r with M the
        knot displacements or the profile coefficients.  An additive engine's unit change gives φ_r directly
        (:meth:`Trajectory._unit_change`: no unit trajectory is made); the others' φ_r = U_r − U_0."""
        dof = base.dof
        zero = np.zeros((len(knots), dof))
        kw = self._modify_kw(base, t_now, method)
        nb = len(knots) if Phi is None else Phi.shape[1]

        def units() -> list[Trajectory]:
            out = []
            for r in range(nb):
                if Phi is None:
                    e = zero.copy()
                    e[r] = 1.0
                else:
                    e = np.repeat(Phi[:, r : r + 1], dof, axis=1)
                out.append(base.modify(knots, e, **kw))
            return out

        if type(base).MODIFY_ADDS:  # zero displacements give the base itself (not a patch)
            change = base._unit_change(knots, **kw)
            if change is not None:
                k_lo, C, span = change
                if Phi is not None:  # the knots moved by the profile's columns
                    C = (C.reshape(-1, len(knots)) @ Phi).reshape(C.shape[0], 2, nb)
                return Influence(base, base, nb, span, change=(k_lo, C), make_units=units)
        u0 = base if type(base).MODIFY_ADDS else base.modify(knots, zero, **kw)
        us = units()
        span = us[0].changed_span
        for U in us[1:] + ([u0] if u0 is not base else []):
            span = (min(span[0], U.changed_span[0]), max(span[1], U.changed_span[1]))
        return Influence(base, u0, nb, span, units=us)

    @staticmethod
    def _unit_phi(infl: Influence, ts: np.ndarray, nu: int, memo: dict | None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`Influence.responses` at ``ts``, kept in ``memo`` (the responses of one SQP do not change
        between its steps)."""
        key = (nu, ts.tobytes())
        got = memo.get(key) if memo is not None else None
        if got is None:
            got = infl.responses([ts], nu)[0]
            if memo is not None:
                memo[key] = got
        return got

    @staticmethod
    def _unit_phi_many(infl: Influence, groups: list[np.ndarray], memo: dict) -> None:
        """:meth:`_unit_phi` (positions) of every group of times not yet in ``memo``, in one evaluation."""
        todo = list({ts.tobytes(): ts for ts in groups if (0, ts.tobytes()) not in memo}.values())
        if todo:
            for ts, got in zip(todo, infl.responses(todo, 0)):
                memo[(0, ts.tobytes())] = got

    def _constraints(self, cand: Trajectory, infl: Influence, M: np.ndarray, witnesses: list[float],
                     limit_times: np.ndarray, memo: dict | None = None, rho: float | None = None):
        """Rows of the linearised problem in x = vec(M_new) (k*dof): clearance at the witnesses, joint
        limits at ``limit_times``, and with ``rho`` [rad] the trust region's box rows ``M - rho <= x <= M +
        rho`` last; ``memo``: the unit responses' values kept between the steps of one SQP."""
        dof = cand.dof
        k = infl.k
        u0 = infl.u0
        rows: list[np.ndarray] = []
        lo: list[float] = []
        ws = np.asarray(witnesses, dtype=float)
        at_u0, phi = self._unit_phi(infl, ws, 0, memo)  # (W, dof), (W, k)
        qs = at_u0 if cand is u0 else cand(ws)
        mflat = M.ravel()
        need = self.margin + self.buffer
        eng = engine_for(self.robot, self.scene)
        reach = self.margin + self.activation
        fast = link_rows(cand, self.robot, self.scene, eng)
        within = self.self_margin + min(self.activation, SELF_ACTIVATION)
        Q = self._within(qs)
        kern = rows_kernels()
        fused = None
        if kern is not None and fast is not None and USE_FUSED_ROWS:
            fused = self._fused(kern, fast, cand, infl, M, Q, ws, phi, reach, need, within, eng, limit_times, memo,
                                rho)
        if fused is not None and len(fused) == 3:  # the whole linearisation in one compiled call
            return fused
        if fused is not None:  # its arrays: the rows below are formed from them
            arrays, near_many = fused
        else:  # the compiled rows and self-pair filters of every witness in one call each (None: one by one)
            arrays = fast.rows_arrays(Q, ws, reach) if fast is not None else None
            near_many = (self_near_many(cand, self.robot, self.scene, eng, Q, within) if self.self_collision
                         else None)
        if arrays is not None and bool((arrays[0] == 1).all()):
            # every link of every witness answered by the compiled rows: their rows in one product (witness by
            # witness, link by link), then the self rows
            _, D, GR = arrays
            if kern is not None:
                R, lo_c = kern.clearance_rows(D, GR, phi, reach, need, mflat)
            else:
                wj, li = np.nonzero((D > -np.inf) & (D < reach))
                R = (phi[wj][:, :, None] * GR[wj, li][:, None, :]).reshape(wj.size, k * dof)
                lo_c = need - D[wj, li] + R @ mflat
            rows.append(R)  # one block (the self rows below follow as single rows)
            lo.append(lo_c)
            if self.self_collision:
                # the witnesses with self pairs to measure (the compiled filter's empty lists have none)
                todo = range(ws.size) if near_many is None else [j for j, x in enumerate(near_many) if x != []]
                single: list[float] = []
                for j in todo:
                    if self._self_rows(Q[j], j, phi, eng, within, near_many, False, mflat, rows, single) is None:
                        return None, None, None
                if single:
                    lo.append(np.array(single))
            return self._stack(rows, np.concatenate(lo) if len(lo) > 1 else lo[0], k * dof, cand, infl, M,
                               limit_times, memo, rho)
        many = None if arrays is None else fast.answers(*arrays, reach)
        for j, s in enumerate(ws):
            q = Q[j]
            jac_ready = False
            if many is not None:
                got = many[j]
            else:
                got = fast.rows(q, float(s), reach) if fast is not None else None
            engine_links = None  # the links whose rows the engine gives (None: every link)
            if got is not None:  # the compiled rows: each near link's distance and its gradient in the joints
                for d, g in got[0]:
                    row = (phi[j][:, None] * g[None, :]).ravel()
                    rows.append(row)
                    lo.append(need - d + row @ mflat)
                engine_links = got[1]
            for p in (eng.link_proximities(q, float(s), within=reach, links=engine_links)
                      if engine_links is None or engine_links else ()):
                if p.distance >= reach:
                    continue
                n = p.normal
                if not np.all(np.isfinite(n)) or not np.all(np.isfinite(p.point_robot)):
                    return None, None, None
                if not jac_ready:  # once per witness configuration
                    self.robot.jacobians_at(q)
                    jac_ready = True
                J = self.robot.point_jacobian_at(self.robot.frame_id(p.link), p.point_robot)
                g = J.T @ n  # (dof,)
                row = (phi[j][:, None] * g[None, :]).ravel()
                rows.append(row)
                lo.append(need - p.distance + row @ mflat)
            if self.self_collision:
                # the robot is placed at q here unless link_proximities placed it
                placed = engine_links is None or bool(engine_links)
                if self._self_rows(q, j, phi, eng, within, near_many, placed, mflat, rows, lo, jac_ready) is None:
                    return None, None, None
        return self._stack(rows, np.array(lo), k * dof, cand, infl, M, limit_times, memo, rho)

    def _fused(self, kern: Any, fast: Any, cand: Trajectory, infl: Influence, M: np.ndarray, Q: np.ndarray,
               ws: np.ndarray, phi: np.ndarray, reach: float, need: float, within: float, eng: Any,
               limit_times: np.ndarray, memo: dict | None, rho: float | None = None) -> tuple | None:
        """:meth:`_constraints` by :func:`._qp_rows.witness_rows`: ``(A, lo, hi)`` where it formed every row,
        else ``(arrays, near_many)`` -- what :meth:`LinkRows.rows_arrays` and :func:`self_near_many` give, from
        the same call -- for the rows formed here; None where it does not apply (the pieces cannot be placed
        at the witnesses here, or the self pairs have no compiled filter)."""
        placed = fast.placements(ws)
        if placed is None:
            return None
        HP, PC = placed
        p = fast._p
        sp = eng.self_pairs
        dof = cand.dof
        T = ws.size
        if self.self_collision and sp.n:
            ps = packed(cand, self.robot, self.scene, eng, "self")
            if ps is None:
                return None
            Fs, Is, lays = ps["F"], ps["I"], ps["lay"]
            near = np.zeros((T, sp.n), np.int64)
        else:
            Fs, Is, lays = p["F"], p["I"], p["lay"]
            near = np.zeros((T, 0), np.int64)
        blocks = self._limit_inputs(cand, infl, limit_times, memo)
        D = np.zeros((T, fast._n_links))
        GR = np.zeros((T, fast._n_links, dof))
        codes = np.zeros(T, np.int64)
        counts = np.zeros(T, np.int64)
        mflat = M.ravel()
        code, A, lo, hi = kern.witness_rows(
            _plain(Q), p["F"], p["I"], p["lay"], PC, HP, fast._elink, fast._n_links, float(reach),
            Fs, Is, lays, float(within), _plain(phi), float(need), _plain(mflat), *blocks[0], *blocks[1], *blocks[2],
            LIMIT_SAFETY, 0.0 if rho is None else float(rho), rho is not None, D, GR, codes, near, counts)
        if code == 1:
            return A, lo, hi
        near_many = near_lists(near, counts) if near.shape[1] else None
        return (codes, D, GR), near_many

    def _limit_inputs(self, cand: Trajectory, infl: Influence, ts: np.ndarray, memo: dict | None) -> list[tuple]:
        """Per derivative 0, 1, 2 (positions, velocities, accelerations), what :func:`._qp_rows.limit_rows`
        reads -- the values at ``ts`` [s], the unit responses, the most a row can change in the trust region,
        the lower and the upper limit; a derivative without a finite limit gets no time (no row)."""
        dof = cand.dof
        u0 = infl.u0
        ts = np.asarray(ts, dtype=float)
        none = np.zeros(dof)
        limits = {0: (self.robot.lower, self.robot.upper) if self.limits.position else None,
                  1: None if self.limits.velocity is None else (-self.limits.velocity, self.limits.velocity),
                  2: None if self.limits.acceleration is None else (-self.limits.acceleration,
                                                                    self.limits.acceleration)}
        out = []
        for nu in (0, 1, 2):
            pair = limits[nu]
            if pair is None or not (np.isfinite(pair[0]) | np.isfinite(pair[1])).any():
                out.append((np.zeros((0, dof)), np.zeros((0, infl.k)), np.zeros(0), none, none))
                continue
            at_u0, phi = self._unit_phi(infl, ts, nu, memo)
            val = at_u0 if cand is u0 else cand(ts, nu)
            out.append((_plain(val), _plain(phi), self._reach(phi, nu, ts, memo), _plain(pair[0]),
                        _plain(pair[1])))
        return out

    def _reach(self, phi: np.ndarray, nu: int, ts: np.ndarray, memo: dict | None) -> np.ndarray:
        """The most a limit row of derivative ``nu`` at ``ts`` can change within the trust region (the same
        for every step of the SQP: kept in ``memo``)."""
        key = ("reach", nu, ts.tobytes())
        reach = memo.get(key) if memo is not None else None
        if reach is None:
            reach = self.trust_region * np.abs(phi).sum(axis=1)
            if memo is not None:
                memo[key] = reach
        return reach

    def _self_rows(self, q: np.ndarray, j: int, phi: np.ndarray, eng: Any, within: float, near_many: Any,
                   placed: bool, mflat: np.ndarray, rows: list, lo: list, jac_ready: bool = False) -> bool | None:
        """Append the self-pair rows of witness ``j`` (configuration ``q``) to ``rows`` / ``lo``: the pairs the
        compiled filter lists (``near_many[j]``; None: every pair) that are within ``within`` [m]; ``placed``:
        the robot is already placed at ``q``.  None where a pair's normal is not finite."""
        sp = eng.self_pairs
        only = near_many[j] if near_many is not None else None  # the pairs worth measuring (None: all)
        if only is not None and not only:
            return True
        if not placed:
            self.robot.place(q)
            self.robot.sphere_centres(eng.element_centre)
        for k_pair, d, _, pa, pb, n in sp.near(within, only):
            if not np.all(np.isfinite(n)):
                return None
            if not jac_ready:
                self.robot.jacobians_at(q)
                jac_ready = True
            la, lb = sp.names(k_pair)
            Ja = self.robot.point_jacobian_at(self.robot.frame_id(la), pa)
            Jb = self.robot.point_jacobian_at(self.robot.frame_id(lb), pb)
            g = (Ja - Jb).T @ n  # d distance / dq (dof,)
            if not np.linalg.norm(g) > 1e-9:  # the normal is one the joints cannot change
                continue
            row = (phi[j][:, None] * g[None, :]).ravel()
            rows.append(row)
            lo.append(self.self_margin + self.buffer - d + row @ mflat)
        return True

    def _stack(self, rows: list, lo_a: np.ndarray, nv: int, cand: Trajectory, infl: Influence, M: np.ndarray,
               limit_times: np.ndarray, memo: dict | None, rho: float | None = None):
        """The clearance rows ``rows`` (single rows, or blocks of rows) / their lower bounds ``lo_a`` with the
        joint-limit rows below them, and with ``rho`` the trust region's box rows last: ``(A, lo, hi)``."""
        if len(rows) == 1:
            A = rows[0].reshape(-1, nv)
        elif rows:
            A = np.concatenate([r.reshape(-1, nv) for r in rows])
        else:
            A = np.zeros((0, nv))
        hi_a = np.full(lo_a.size, np.inf)
        Al, ll, hl = self._limit_rows(cand, infl, M, limit_times, memo)
        if rho is None:
            return np.concatenate([A, Al]), np.concatenate([lo_a, ll]), np.concatenate([hi_a, hl])
        m = M.ravel()
        return (np.concatenate([A, Al, eye(nv)]), np.concatenate([lo_a, ll, m - rho]),
                np.concatenate([hi_a, hl, m + rho]))

    def _limit_rows(self, cand: Trajectory, infl: Influence, M: np.ndarray, ts: np.ndarray,
                    memo: dict | None = None):
        """The limit rows of :meth:`_limit_inputs`' derivatives, by the compiled kernel or by numpy: ``(A, lo,
        hi)``."""
        dof = cand.dof
        k = infl.k
        blocks, lows, highs = [], [], []
        mflat = M.ravel()
        kern = rows_kernels()
        for val, phi, reach, lo_j, hi_j in self._limit_inputs(cand, infl, ts, memo):
            if not val.shape[0]:
                continue
            if kern is not None:
                R, lows_j, highs_j = kern.limit_rows(val, phi, reach, lo_j, hi_j, mflat, LIMIT_SAFETY)
                if R.shape[0]:
                    blocks.append(R)
                    lows.append(lows_j)
                    highs.append(highs_j)
                continue
            # only rows that can become active within the trust region
            finite = np.isfinite(lo_j) | np.isfinite(hi_j)
            near_all = (val - reach[:, None] <= lo_j) | (val + reach[:, None] >= hi_j)
            for j in (finite & near_all.any(axis=0)).nonzero()[0].tolist():
                near = near_all[:, j]
                R = np.zeros((int(near.sum()), k * dof))
                R[:, j::dof] = phi[near]
                base = val[near, j] - R @ mflat
                blocks.append(R)
                lows.append(lo_j[j] + LIMIT_SAFETY - base)
                highs.append(hi_j[j] - LIMIT_SAFETY - base)
        if not blocks:
            return np.zeros((0, k * dof)), np.zeros(0), np.zeros(0)
        return np.concatenate(blocks), np.concatenate(lows), np.concatenate(highs)

    def _inside_positions(self, traj: Trajectory, lo_t: float, hi_t: float) -> bool:
        """Whether every position of ``traj`` on [lo_t, hi_t] [s] lies inside the joint limits by more than
        :data:`POSITION_GUARD` (from its pieces' data: :meth:`Trajectory._position_range`); False where that
        does not tell (then the samples decide)."""
        rng = traj._position_range(lo_t, hi_t)
        if rng is None:
            return False
        lower, upper = self.robot.lower, self.robot.upper
        return bool((rng[0] > lower + POSITION_GUARD).all() and (rng[1] < upper - POSITION_GUARD).all())

    @staticmethod
    def _limit_samples(traj: Trajectory, ts: np.ndarray, memo: dict | None) -> tuple[np.ndarray, np.ndarray]:
        """The knot edges of the span of ``ts`` [s] and the dense sample times of the position limits (``ts``
        and eight per knot interval), kept in ``memo`` (the SQP's trajectories share their knot times)."""
        key = ("limits", ts.tobytes())
        got = memo.get(key) if memo is not None else None
        if got is None:
            lo_t, hi_t = float(ts[0]), float(ts[-1])
            t = traj.times
            edges = np.concatenate([[lo_t], t[(t > lo_t) & (t < hi_t)], [hi_t]])
            got = (edges, np.concatenate([ts, linspace(edges[:-1], edges[1:], 9).ravel()]))
            if memo is not None:
                memo[key] = got
        return got

    def _limits_ok(self, traj: Trajectory, ts: np.ndarray, memo: dict | None = None) -> tuple[bool, list[float]]:
        """Whether ``traj`` keeps the limits on the span of ``ts`` [s], and the times to add to the limit
        rows of the next QP where it does not.

        Velocity and acceleration: the guaranteed bound of :meth:`Trajectory.speed_bound` on the span, and
        where that is above a limit on every knot interval of it (the exact maximum on cubic pieces), so the
        limits hold between the samples too.  Position: where the pieces' control points lie inside the limits
        (:meth:`_inside_positions`) every position does; else the samples ``ts`` and eight per knot interval of
        the span decide (the control points inside, those samples are inside too: the answer is the same).
        ``memo``: the SQP's (its trajectories share their knot times), which keeps the sample times.
        """
        lo_t, hi_t = float(ts[0]), float(ts[-1])
        extra: list[float] = []
        got = None  # the knot edges of the span and the dense sample times, made when first needed
        for nu, lim in ((1, self.limits.velocity), (2, self.limits.acceleration)):
            if lim is None:
                continue
            if not (traj.speed_bound(lo_t, hi_t, nu) > lim).any():  # the whole span within the limit
                continue
            got = got or self._limit_samples(traj, ts, memo)
            for u, v in zip(got[0][:-1], got[0][1:]):
                if (traj.speed_bound(u, v, nu) > lim).any():
                    grid = linspace(u, v, 33)
                    excess = (np.abs(traj(grid, nu)) - lim).max(axis=1)
                    extra.append(float(grid[int(np.argmax(excess))]))
        if self.limits.position and not self._inside_positions(traj, lo_t, hi_t):
            dense = (got or self._limit_samples(traj, ts, memo))[1]
            q = traj(dense)
            bad = (q < self.robot.lower) | (q > self.robot.upper)
            if bad.any():  # the first eight times outside, in time order
                extra += [float(x) for x in np.unique(dense[bad.any(axis=1)])[:8]]
        return not extra, extra
