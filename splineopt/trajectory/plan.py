"""``plan()``: the front door that builds a :class:`~splineopt.trajectory.Trajectory` with any engine."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validation import check_positions, check_times, check_vector
from ..errors import MethodError
from .base import Trajectory
from .bspline import BSplineTrajectory
from .cubic import CubicTrajectory
from .trig import TrigTrajectory

__all__ = ["plan", "ENGINES", "ENGINE_TYPES", "METHODS", "MIN_KNOTS", "DEFAULT_METHOD"]

#: the engines :func:`plan` accepts
ENGINES = ("bspline", "cubic", "trig3", "trig4")
#: the trajectory type of each engine
ENGINE_TYPES: dict[str, type[Trajectory]] = {"bspline": BSplineTrajectory, "cubic": CubicTrajectory,
                                             "trig3": TrigTrajectory, "trig4": TrigTrajectory}
#: the modification methods of each engine, the default first
METHODS = {engine: cls.METHODS for engine, cls in ENGINE_TYPES.items()}
#: the default modification method of each engine
DEFAULT_METHOD = {engine: methods[0] for engine, methods in METHODS.items()}
#: the fewest knots each engine accepts: one interval, two for the B-spline (its corrections need an
#: interior knot and the end rows d_{-1}, d_0, d_n, d_{n+1} to be distinct)
MIN_KNOTS = {engine: cls.MIN_KNOTS for engine, cls in ENGINE_TYPES.items()}

def plan(times: Any, positions: Any, *, engine: str = "bspline", v0: Any = None, vn: Any = None) -> Trajectory:
    """Plan a trajectory through knots, for many joints at once.

    Parameters
    ----------
    times : array_like, shape (n+1,)
        Knot times [s], strictly increasing; every interval at least 1e-8 times the duration; at least 2
        knots (3 for ``"bspline"``).
    positions : array_like, shape (n+1,) or (n+1, dof)
        Joint positions at the knots [rad].
    engine : {"bspline", "cubic", "trig3", "trig4"}
        ``"cubic"``: clamped algebraic cubic spline (paper 2.1).  ``"bspline"``: interpolating cubic
        B-spline (paper 2.3, eq. 7-9; equal to the clamped cubic spline as a curve, but modified by moving
        control points).  ``"trig3"`` / ``"trig4"``: trigonometric splines of order 3 / 4 (paper 2.2, eq. 5-6)
        with the jerk-optimal knot derivatives; trig4 is C³.
    v0, vn : array_like, shape (dof,), optional
        Velocities at t_0 and t_n [rad/s]; default zero.  (The trig engines also fix the higher end
        derivatives to zero.)

    Returns
    -------
    Trajectory

    Raises
    ------
    KnotError
        Times not strictly increasing, an interval below the minimum, fewer than 2 knots.
    ShapeError, NonFiniteError
        Shapes that do not match, NaN or inf.
    MethodError
        Unknown engine.
    """
    if engine not in ENGINES:
        raise MethodError(f"engine must be one of {', '.join(map(repr, ENGINES))}; got {engine!r}")
    t = np.array(check_times(times, min_knots=MIN_KNOTS[engine], engine=engine))  # ours: frozen below
    q, _ = check_positions(positions, t.size)  # may be the caller's array: copied below
    dof = q.shape[1]
    v0 = check_vector("v0", v0, dof)
    vn = check_vector("vn", vn, dof)
    t.setflags(write=False)
    if engine == "cubic":
        return CubicTrajectory._planned(t, q, v0, vn)
    if engine == "bspline":
        return BSplineTrajectory._planned(t, q, v0, vn)
    return TrigTrajectory._planned(t, np.array(q), v0, vn, m=3 if engine == "trig3" else 4)
