"""The cubic engine (paper 2.1): a clamped algebraic cubic spline, modified by patches that replace the
segments around a moved knot (quintic, paper 3.1; trigonometric, 3.2) or by the global recompute."""

from __future__ import annotations

import numpy as np

from ..modify.patches import patch
from ..modify.patches import prepare as prepare_patches
from ..modify.recompute import recompute
from ..splines.algebraic import clamped_cubic_velocities
from ..splines.lineage import Lineage, Pieces
from ..splines.pvec import PObj, PVec
from .hermite import HermiteTrajectory

__all__ = ["CubicTrajectory"]


class CubicTrajectory(HermiteTrajectory):
    """A trajectory of the ``"cubic"`` engine (see :class:`~splineopt.trajectory.Trajectory`)."""

    METHODS = ("trig3", "trig4", "quintic", "recompute")
    MIN_KNOTS = 2

    __slots__ = ()

    @classmethod
    def _planned(cls, times: np.ndarray, q: np.ndarray, v0: np.ndarray, vn: np.ndarray) -> CubicTrajectory:
        """The clamped cubic spline through ``q`` (n+1, dof) at validated, read-only ``times``."""
        knots = np.empty((times.size, 2, q.shape[1]))  # Hermite knot data (value, velocity) of the pieces
        knots[:, 0] = q
        clamped_cubic_velocities(times, knots[:, 0], v0, vn, out=knots[:, 1])
        return cls._from_knot_data(times, knots, v0, vn)

    @classmethod
    def _from_knot_data(cls, times: np.ndarray, knots: np.ndarray, v0: np.ndarray,
                        vn: np.ndarray) -> CubicTrajectory:
        """A planned trajectory (a new lineage) on Hermite knot data ``knots`` (n+1, 2, dof), kept."""
        pieces = Pieces(Lineage(times), PVec(knots), PObj(times.size - 1), 0, 0.0)
        return cls._make(engine="cubic", pieces=pieces, positions=knots[:, 0], v0=v0, vn=vn)

    def reach(self, method: str | None = None, window: int = 2) -> int:
        return self.n_segments if method == "recompute" else 1

    def _prepare(self, method, criterion, window, k_first):
        if method == "quintic":
            prepare_patches(self._pieces(), "quintic", k_first=k_first)
        elif method != "recompute":
            prepare_patches(self._pieces(), "trig", 3 if method == "trig3" else 4, k_first=k_first)

    def _modified(self, knots, disp, method, criterion, window, t_now):
        if method == "recompute":
            data = recompute(self.times, np.array(self.positions), knots, disp, self._v0, self._vn, t_now)
            new = type(self)._from_knot_data(self.times, data, self._v0, self._vn)
            return new, (float(self.times[0]), float(self.times[-1]))
        if method == "quintic":
            pieces, span = patch(self._pieces(), knots, disp, t_now, kind="quintic")
        else:
            pieces, span = patch(self._pieces(), knots, disp, t_now, kind="trig", order=3 if method == "trig3" else 4)
        return self._derive(pieces), span
