"""``plan()``: the front door that builds a :class:`~splineopt.trajectory.Trajectory` with any engine."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import _trig
from ._algebraic import (
    clamped_cubic_velocities,
    extended_knots,
)
from ._pvec import PObj, PVec
from ._validation import check_positions, check_times, check_vector
from .errors import MethodError
from .trajectory import ENGINES, Trajectory, _Context

__all__ = ["plan"]

#: the fewest knots each engine accepts: one interval, two for the B-spline (its corrections need an
#: interior knot and the end rows d_{-1}, d_0, d_n, d_{n+1} to be distinct)
MIN_KNOTS = {"cubic": 2, "trig3": 2, "trig4": 2, "bspline": 3}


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
    q, _ = check_positions(positions, t.size)  # may be the caller's array: copied into our own below
    dof = q.shape[1]
    v0 = check_vector("v0", v0, dof)
    vn = check_vector("vn", vn, dof)
    t.setflags(write=False)
    ctx = _Context(times=t, t_mid=0.5 * (t[:-1] + t[1:]))
    ctx.t_mid.setflags(write=False)
    if engine in ("cubic", "bspline"):
        knots = np.empty((t.size, 2, dof))  # Hermite knot data (value, velocity) of the pieces
        knots[:, 0] = q
        q = knots[:, 0]
        clamped_cubic_velocities(t, q, v0, vn, out=knots[:, 1])
    if engine == "cubic":
        return Trajectory._make(ctx=ctx, engine=engine, coef=PVec(knots), patches=PObj(t.size - 1),
                                positions=q, v0=v0, vn=vn)
    if engine == "bspline":
        tk = extended_knots(t)
        tk.setflags(write=False)
        ctx.tk = tk
        # The interpolating B-spline with the end conditions of math.md §3 is the clamped cubic spline
        # (the same curve): its pieces' knot data come from the clamped solve, and its control points (eq.
        # 7-9) are solved only when asked for (Trajectory.control_points) -- modifications need only the
        # knot vector, since they change the pieces by cached linear maps of the control-point changes.
        return Trajectory._make(ctx=ctx, engine=engine, coef=PVec(knots), ctrl=(None, ()), positions=q,
                                v0=v0, vn=vn)
    q = np.array(q)
    m = 3 if engine == "trig3" else 4
    coef, scale = trig_spline(t, q, v0, vn, m)
    return Trajectory._make(ctx=ctx, engine=engine, coef=PVec(coef), m=m, scale=scale, positions=q,
                            v0=v0, vn=vn)


def trig_spline(t: np.ndarray, q: np.ndarray, v0: np.ndarray, vn: np.ndarray, m: int) -> tuple[np.ndarray, float]:
    """Coefficients (n, 2m, dof) and time scale c [rad/s] of the jerk-optimal order-m trig spline."""
    n = t.size - 1
    c = n * math.pi / (m * float(t[-1] - t[0]))  # eq. 6
    thetas = c * np.diff(t)
    _trig.check_conditioning(m, thetas)
    dof = q.shape[1]
    d_first = np.zeros((m - 1, dof))
    d_last = np.zeros((m - 1, dof))
    d_first[0] = v0 / c
    d_last[0] = vn / c
    D = _trig.optimal_knot_data(m, thetas, q, d_first, d_last)
    return _trig.spline_coeffs(m, thetas, D), c
