"""Time parameterisation of timeless waypoints (:func:`retime`), with toppra for the time-optimal reference.

A geometric path (waypoints from a sampling planner, say) has no times.  :func:`retime`

1. parameterises the waypoints by cumulative joint-space chord length ``s`` and gives toppra (TOPP-RA,
   Pham & Pham 2018) that path as a cubic spline with joint velocity and acceleration constraints; toppra
   returns the time-optimal parameterisation of that path, whose duration is reported as ``optimal_duration``;
2. takes the times at which toppra's solution passes the waypoints as knot times of a splineopt trajectory
   through the same waypoints (:func:`splineopt.plan`, zero end velocities);
3. stretches, knot interval by knot interval, the intervals where the trajectory exceeds a limit, until
   every limit holds, with a last uniform time scaling if the iteration did not get there.

The limits are checked exactly, not by sampling: on every knot interval a cubic trajectory has a linear
acceleration (largest at an end of the interval) and a quadratic velocity (largest at an end or where the
acceleration is zero), so these points are evaluated.  The trajectory differs from toppra's curve (it is
the cubic spline through the waypoints in its own times), so its duration is at least toppra's.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_float_array
from ..errors import MethodError, ShapeError, SolverError
from .base import Trajectory
from .plan import plan

__all__ = ["retime", "retime_report", "RetimeResult", "toppra_duration", "limit_ratio"]

logger = logging.getLogger(__name__)

#: the limits the trajectory is fitted to are the given ones times this factor, so that rounding never
#: puts a sample above them
LIMIT_SAFETY = 1.0 - 1e-6
#: at most this many rounds of per-interval stretching before the uniform scaling
MAX_ROUNDS = 60
#: engines whose pieces are cubic polynomials between the knots (the exact limit test applies)
CUBIC_ENGINES = ("bspline", "cubic")


@dataclass(frozen=True)
class RetimeResult:
    """What :func:`retime` did, besides the trajectory (:func:`retime_report`).

    Attributes
    ----------
    trajectory : Trajectory
    duration : float
        Its duration [s].
    optimal_duration : float
        toppra's time-optimal duration on the same path (the chord-length cubic spline) [s].
    rounds : int
        Stretching rounds used.
    velocity_ratio, acceleration_ratio : float
        ``max |qdot| / max_velocity`` and ``max |qddot| / max_acceleration`` over joints and time (<= 1).
    compute_time : float
        Wall-clock time [s].
    """

    trajectory: Trajectory
    duration: float
    optimal_duration: float
    rounds: int
    velocity_ratio: float
    acceleration_ratio: float
    compute_time: float


def _limits(name: str, value: Any, dof: int) -> np.ndarray:
    a = as_float_array(name, value, ndim=(0, 1))
    a = np.broadcast_to(a, (dof,)).astype(float) if a.ndim == 0 or a.shape == (1,) else a
    if a.shape != (dof,):
        raise ShapeError(f"{name} must be a number or have shape ({dof},), one entry per joint, got {a.shape}")
    if np.any(a <= 0.0):
        raise ShapeError(f"{name} must be positive, got {a.tolist()}")
    return a


def _chord(q: np.ndarray) -> np.ndarray:
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(q, axis=0), axis=1))])
    return s


def toppra_duration(positions: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> tuple[float, np.ndarray]:
    """toppra's time-optimal duration [s] of the chord-length cubic spline path through ``positions`` (k, dof)
    with ``|qdot_j| <= vmax_j``, ``|qddot_j| <= amax_j``, and the times [s] at which it passes the waypoints."""
    import toppra
    import toppra.algorithm
    import toppra.constraint

    toppra.setup_logging("WARNING")
    s = _chord(positions)
    path = toppra.SplineInterpolator(s, positions, bc_type="clamped")
    pc_vel = toppra.constraint.JointVelocityConstraint(np.stack([-vmax, vmax], axis=1))
    pc_acc = toppra.constraint.JointAccelerationConstraint(np.stack([-amax, amax], axis=1))
    gridpoints = np.unique(np.concatenate([s, np.linspace(0.0, s[-1], 400)]))
    algo = toppra.algorithm.TOPPRA([pc_vel, pc_acc], path, gridpoints=gridpoints, parametrizer="ParametrizeSpline")
    jnt = algo.compute_trajectory(0.0, 0.0)
    if jnt is None:
        raise SolverError("toppra found no parameterisation of the path (infeasible limits?)", "infeasible")
    sd = algo.problem_data.sd_vec  # path speed at the grid points
    grid = algo.problem_data.gridpoints
    # time along the grid: dt = 2 ds / (sd_i + sd_{i+1}) (constant path acceleration between grid points)
    dt = 2.0 * np.diff(grid) / np.maximum(sd[:-1] + sd[1:], 1e-300)
    tg = np.concatenate([[0.0], np.cumsum(dt)])
    return float(jnt.duration), np.interp(s, grid, tg)


def limit_ratio(traj: Trajectory, vmax: np.ndarray, amax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per knot interval (n,): the largest ``|qdot_j| / vmax_j`` and ``|qddot_j| / amax_j``, exact for the
    cubic engines (see the module docstring)."""
    t = np.asarray(traj.times, dtype=float)
    n = len(t) - 1
    eps = 1e-12 * max(1.0, float(t[-1] - t[0]))
    left, right = t[:-1], t[1:]
    a_lo = traj(np.minimum(left + eps, right), nu=2)  # (n, dof), one-sided at each interval's ends
    a_hi = traj(np.maximum(right - eps, left), nu=2)
    v_lo = traj(left, nu=1)
    v_hi = traj(right, nu=1)
    acc = np.maximum(np.abs(a_lo), np.abs(a_hi)) / amax
    vel = np.maximum(np.abs(v_lo), np.abs(v_hi))
    cross = (a_lo * a_hi) < 0.0  # qddot changes sign: qdot has an interior extremum there
    if np.any(cross):
        k, j = np.nonzero(cross)
        frac = a_lo[k, j] / (a_lo[k, j] - a_hi[k, j])
        ts = left[k] + frac * (right[k] - left[k])
        vs = np.abs(traj(ts, nu=1)[np.arange(len(k)), j])
        np.maximum.at(vel, (k, j), vs)
    vel = vel / vmax
    return vel.max(axis=1).reshape(n), acc.max(axis=1).reshape(n)


def retime(positions: Any, *, max_velocity: Any, max_acceleration: Any, engine: str = "bspline") -> Trajectory:
    """A trajectory through timeless waypoints within joint velocity and acceleration limits.

    Parameters
    ----------
    positions : array_like, shape (k, dof)
        Waypoints [rad] / [m], k >= 3 (consecutive equal waypoints are dropped).
    max_velocity : float or array_like, shape (dof,)
        Joint speed limits [rad/s] (> 0).
    max_acceleration : float or array_like, shape (dof,)
        Joint acceleration limits [rad/s^2] (> 0).
    engine : {"bspline", "cubic"}
        The spline engine of the result (cubic pieces: the limits are verified exactly).

    Returns
    -------
    Trajectory
        Starts at t = 0 at rest and ends at rest; ``|qdot_j(t)| <= max_velocity_j`` and
        ``|qddot_j(t)| <= max_acceleration_j`` at every t.

    Raises
    ------
    ShapeError, NonFiniteError
        Waypoints or limits of the wrong shape, non-positive limits, NaN.
    MethodError
        An engine other than the cubic ones.
    SolverError
        toppra found no parameterisation.

    See Also
    --------
    retime_report : the same, with toppra's optimal duration and the limit ratios.
    """
    return retime_report(positions, max_velocity=max_velocity, max_acceleration=max_acceleration,
                         engine=engine).trajectory


def retime_report(positions: Any, *, max_velocity: Any, max_acceleration: Any,
                  engine: str = "bspline") -> RetimeResult:
    """:func:`retime` with its :class:`RetimeResult` (toppra's optimal duration, ratios, rounds)."""
    t_wall = time.perf_counter()
    if engine not in CUBIC_ENGINES:
        raise MethodError(f"engine must be one of {CUBIC_ENGINES} (cubic pieces), got {engine!r}")
    q = as_float_array("positions", positions, ndim=2)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(q, axis=0), axis=1) > 0.0])
    q = q[keep]
    if q.shape[0] < 3:
        raise ShapeError(f"positions must hold at least 3 distinct consecutive waypoints (k, dof), got {q.shape[0]}")
    dof = q.shape[1]
    vmax = _limits("max_velocity", max_velocity, dof)
    amax = _limits("max_acceleration", max_acceleration, dof)
    t_opt, t_knots = toppra_duration(q, vmax, amax)
    h = np.diff(t_knots)
    h = np.maximum(h, 1e-3 * h.max())  # knots where toppra passes at rest still get an interval
    vlim, alim = vmax * LIMIT_SAFETY, amax * LIMIT_SAFETY
    rounds = 0
    for _ in range(MAX_ROUNDS):
        rounds += 1
        traj = plan(np.concatenate([[0.0], np.cumsum(h)]), q, engine=engine)
        rv, ra = limit_ratio(traj, vlim, alim)
        r = np.maximum(rv, np.sqrt(ra))
        if r.max() <= 1.0:
            break
        # stretch the offending intervals and, a little, their neighbours (a spline's bump spreads)
        grow = np.maximum(r, 1.0)
        grow = np.maximum(grow, np.maximum(np.r_[1.0, grow[:-1]], np.r_[grow[1:], 1.0]) ** 0.5)
        h = h * grow ** 0.7
    else:
        traj = plan(np.concatenate([[0.0], np.cumsum(h)]), q, engine=engine)
        rv, ra = limit_ratio(traj, vlim, alim)
        lam = float(max(1.0, rv.max(), math.sqrt(ra.max()))) * (1.0 + 1e-9)
        h = h * lam
        traj = plan(np.concatenate([[0.0], np.cumsum(h)]), q, engine=engine)
        rv, ra = limit_ratio(traj, vlim, alim)
        logger.info("retime: per-interval stretching did not converge in %d rounds; uniform scale %.4f",
                    MAX_ROUNDS, lam)
    rv, ra = limit_ratio(traj, vmax, amax)
    if not (rv.max() <= 1.0 and ra.max() <= 1.0):  # uniform scaling makes this unreachable up to rounding
        raise SolverError(f"retime could not meet the limits (ratios {rv.max():.6g}, {ra.max():.6g})", "limits")
    return RetimeResult(traj, float(traj.duration), t_opt, rounds, float(rv.max()), float(ra.max()),
                        time.perf_counter() - t_wall)
