"""The B-spline engine (paper 2.3, eq. 7-9): the interpolating cubic B-spline, modified by moving control
points (paper 3.3, math.md §3-4).

As a curve it equals the clamped cubic spline, so its pieces are stored as the same Hermite knot data; the
control points are solved only when asked for, and a modification changes the pieces by cached linear
maps of the control-point change and only logs that change.
"""

from __future__ import annotations

import numpy as np

from .._validation import is_integer
from ..errors import InputError
from ..modify import bspline_compiled
from ..modify.bspline import correct, correction_for, unit_changes
from ..modify.bspline import prepare as prepare_weights
from ..modify.bspline_common import Correction
from ..modify.bspline_weights import BSPLINE_METHODS
from ..splines.algebraic import bspline_control_points, clamped_cubic_velocities
from ..splines.bspline_basis import MIN_KNOTS, knot_vector
from ..splines.lineage import Lineage, Pieces
from ..splines.pvec import PVec
from . import _args
from .base import _lock
from .hermite import HermiteTrajectory

__all__ = ["BSplineTrajectory"]


class BSplineTrajectory(HermiteTrajectory):
    """A trajectory of the ``"bspline"`` engine (see :class:`~splineopt.trajectory.Trajectory`)."""

    METHODS = BSPLINE_METHODS
    MIN_KNOTS = MIN_KNOTS
    MODIFY_ADDS = True  # every method moves control points by weights times the displacements

    # (base, log): base control points (a PVec, or None before they are first solved) and a linked log
    # (older, (r_lo, delta)) of the changes made since
    __slots__ = ("_ctrl",)

    @classmethod
    def _planned(cls, times: np.ndarray, q: np.ndarray, v0: np.ndarray, vn: np.ndarray) -> BSplineTrajectory:
        """The interpolating B-spline through ``q`` (n+1, dof) at validated, read-only ``times``."""
        knots = np.empty((times.size, 2, q.shape[1]))  # the clamped cubic spline's Hermite knot data
        knots[:, 0] = q
        clamped_cubic_velocities(times, knots[:, 0], v0, vn, out=knots[:, 1])
        tk = knot_vector(times)
        tk.setflags(write=False)
        pieces = Pieces(Lineage(times, tk), PVec(knots), None, 0, 0.0)
        return cls._make(engine="bspline", pieces=pieces, positions=knots[:, 0], v0=v0, vn=vn)

    def _init_engine(self, pieces: Pieces) -> None:
        self._ctrl = (None, ())

    def _copy_engine(self, obj: BSplineTrajectory) -> None:
        obj._ctrl = self._ctrl

    @property
    def control_points(self) -> np.ndarray:
        """B-spline control points, shape (n+3, dof); row 0 is the paper's d_{-1}."""
        base, log = self._ctrl
        if base is None or log:
            with _lock(self._ctx):
                base, log = self._ctrl
                if base is None:  # eq. 7-9 on the plan data
                    base = PVec(bspline_control_points(self.times, self._plan_positions, self._v0, self._vn))
                if log:  # replay the changes logged since the last materialisation
                    steps = []
                    while log:
                        log, step = log
                        steps.append(step)
                    d = np.array(base.to_array())
                    for r_lo, delta in reversed(steps):
                        d[r_lo : r_lo + delta.shape[0]] += delta
                    base = PVec(d)
                self._ctrl = (base, ())
        return base.to_array()

    @property
    def knot_vector(self) -> np.ndarray:
        """The knot vector t' of Def. 2, shape (n+7,) [s] (read-only)."""
        return self._ctx.tk

    def reach(self, method: str | None = None, window: int = 2) -> int:
        method = method or self.METHODS[0]
        return {"one-point": 2, "three-point": 3, "five-point": 4}.get(method, 2 + int(window))

    def _modified(self, knots, disp, method, criterion, window, t_now):
        pieces, (r_lo, delta), span = correct(self._pieces(), knots, disp, method, criterion, window, t_now)
        new = self._derive(pieces)
        new._ctrl = (self._ctrl[0], (self._ctrl[1], (r_lo, delta)))
        return new, span

    def _unit_change(self, knots: list[int], *, method: str | None = None, criterion: str = "S", window: int = 2,
                     t_now: float | None = None) -> tuple[int, np.ndarray, tuple[float, float]] | None:
        """What :meth:`modify` of the sorted distinct ``knots`` adds to the Hermite knot data per unit
        displacement of each (:func:`splineopt.modify.bspline.unit_changes`): ``(k_lo, C, span)``, with the
        argument checks of :meth:`modify` (the same errors)."""
        knots = _args.check_knots(self.n_segments, knots)
        if knots != sorted(knots):
            raise InputError(f"knots must be sorted for a unit change, got {knots}")
        method = _args.check_method(self.engine, self.METHODS, method)
        window, t_now = _args.check_common(self.times, criterion, window, t_now)
        _args.check_not_past(self.times, knots, t_now)
        return unit_changes(self._ctx, knots, method, criterion, window, t_now)

    def warm_up(self) -> bool:
        """Load the compiled cubic Hermite bound and the compiled correction tables
        (:func:`splineopt.modify.bspline_compiled.use_compiled_corrections`); see :meth:`Trajectory.warm_up`."""
        bounds = super().warm_up()
        bspline_compiled.warm_up()
        return bounds

    def _prepare(self, method, criterion, window, k_first):
        prepare_weights(self._ctx, method, criterion, window, k_first)

    def correction(self, i: int, *, method: str = "optimal", criterion: str = "S", window: int = 2,
                   t_now: float | None = None) -> Correction:
        if not is_integer(i):
            raise InputError(
                f"i must be a knot index (one integer: correction() takes one knot index), got {i!r}")
        (k,) = _args.check_knots(self.n_segments, i)
        method = _args.check_method(self.engine, self.METHODS, method)
        window, t_now = _args.check_common(self.times, criterion, window, t_now)
        _args.check_not_past(self.times, [k], t_now)
        return correction_for(self._ctx, k, method, criterion, window, t_now)

    correction.__doc__ = HermiteTrajectory.correction.__doc__
