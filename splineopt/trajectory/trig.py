"""The trigonometric engines (paper 2.2, eq. 5-6): jerk-optimal trigonometric splines of order 3 (C²,
``"trig3"``) and 4 (C³, ``"trig4"``), modified locally by re-solving the segments around a moved knot."""

from __future__ import annotations

import math

import numpy as np

from ..modify.patches import patch
from ..modify.patches import prepare as prepare_patches
from ..splines import trig as _trig
from ..splines.lineage import Lineage, Pieces
from ..splines.pvec import PVec
from ..splines.trig_bounds import interval_bound
from ..splines.trig_jerk import optimal_knot_data
from .base import BOUND_SAFETY, Trajectory

__all__ = ["TrigTrajectory"]


class TrigTrajectory(Trajectory):
    """A trajectory of the ``"trig3"`` / ``"trig4"`` engine (see :class:`~splineopt.trajectory.Trajectory`);
    ``_coef`` holds (n, 2m, dof) segment coefficients on normalised time s = c (t − t_mid)."""

    METHODS = ("local",)
    MIN_KNOTS = 2

    __slots__ = ("_m", "_scale")

    @classmethod
    def _planned(cls, times: np.ndarray, q: np.ndarray, v0: np.ndarray, vn: np.ndarray, *,
                 m: int) -> TrigTrajectory:
        """The jerk-optimal order-m trigonometric spline through ``q`` (n+1, dof) at validated ``times``."""
        n = times.size - 1
        c = n * math.pi / (m * float(times[-1] - times[0]))  # eq. 6
        thetas = c * np.diff(times)
        _trig.check_conditioning(m, thetas)
        dof = q.shape[1]
        d_first = np.zeros((m - 1, dof))
        d_last = np.zeros((m - 1, dof))
        d_first[0] = v0 / c
        d_last[0] = vn / c
        D = optimal_knot_data(m, thetas, q, d_first, d_last)
        coef = _trig.spline_coeffs(m, thetas, D)
        pieces = Pieces(Lineage(times), PVec(coef), None, m, c)
        return cls._make(engine=f"trig{m}", pieces=pieces, positions=q, v0=v0, vn=vn)

    def _init_engine(self, pieces: Pieces) -> None:
        self._m = pieces.m
        self._scale = pieces.scale

    def _copy_engine(self, obj: TrigTrajectory) -> None:
        obj._m = self._m
        obj._scale = self._scale

    def _eval_one(self, k: int, t: float, nu: int) -> np.ndarray:
        c = self._scale
        return _trig.evaluate_one(self._m, self._coef.row(k), c * (t - self._ctx.t_mid[k]), nu) * (c**nu)

    def _eval_batch(self, ts: np.ndarray, nu: int, bounds: tuple[float, float] | None = None) -> np.ndarray:
        seg = np.searchsorted(self.times, ts, side="right") - 1
        np.clip(seg, 0, self.times.shape[0] - 2, out=seg)
        c = self._scale
        s = c * (ts - self._ctx.t_mid[seg])
        table = self._coef._flat
        if table is not None:  # index the segment table directly: no (K, 2m, dof) gather
            out = _trig.evaluate(self._m, table, s, nu, seg=seg)
        else:
            out = _trig.evaluate(self._m, self._coef.take(seg), s, nu)
        out *= c**nu
        return out

    def _bound(self, ka: int, kb: int, a: float, b: float, nu: int) -> np.ndarray:
        c = self._scale
        lo = np.maximum(a, self.times[ka : kb + 1])
        hi = np.minimum(b, self.times[ka + 1 : kb + 2])
        tm = self._ctx.t_mid[ka : kb + 1]
        bound = interval_bound(self._m, self._coef.rows(ka, kb + 1), c * (lo - tm), c * (hi - tm), nu)
        return bound.max(axis=0) * ((c**nu) * (1.0 + BOUND_SAFETY))

    def _prepare(self, method, criterion, window, k_first):
        prepare_patches(self._pieces(), "trig", self._m, k_first=k_first)

    def _modified(self, knots, disp, method, criterion, window, t_now):
        pieces, span = patch(self._pieces(), knots, disp, t_now, kind="trig", order=self._m)
        return self._derive(pieces), span
