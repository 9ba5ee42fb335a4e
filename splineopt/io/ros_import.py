"""Trajectories from other planners: a ``trajectory_msgs/JointTrajectory`` turned into a :class:`Trajectory`.

Accepted inputs (duck typing, nothing else is read):

- :class:`splineopt.io.JointTrajectory`;
- its dict layout: ``{"joint_names": [...], "points": [{"positions": [...], "velocities": [...] (optional),
  "time_from_start": {"sec": s, "nanosec": ns}}, ...]}`` (``time_from_start`` may also be a number [s]);
- any object with ``joint_names`` and ``points`` whose points have ``positions`` and ``time_from_start``
  with ``sec`` / ``nanosec`` (a ROS 2 message) -- ``velocities`` is read where present.

Knot reduction (``tol``): a planner's output has a point every 10-100 ms, far more knots than the motion
needs.  :func:`reduce_knots` starts from the two end points and inserts, in every knot interval whose input
points deviate more than ``tol`` from the current fit, its worst point, until every input point is within
``tol``; the end velocities are kept.  The result interpolates a subset of the input points exactly.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._validation import as_float
from ..errors import DomainError, InputError, NonFiniteError, ShapeError
from ..trajectory import ENGINES, MIN_KNOTS, Trajectory, plan

__all__ = ["from_joint_trajectory", "reduce_knots", "Reduction"]

logger = logging.getLogger(__name__)

#: the most rounds of insertion in :func:`reduce_knots` (each at least doubles nothing: it inserts one point
#: per offending interval, so the count is about log2 of the knots needed, far below this)
_MAX_ROUNDS = 200


@dataclass(frozen=True)
class Reduction:
    """Result of :func:`reduce_knots`.

    Attributes
    ----------
    trajectory : Trajectory
    kept : ndarray of int
        Indices of the input points that are knots.
    max_deviation : float
        Largest ``|q(t_k) - q_k|`` over every input point and joint [rad].
    """

    trajectory: Trajectory
    kept: np.ndarray
    max_deviation: float


def _get(obj: Any, name: str, where: str) -> Any:
    if isinstance(obj, Mapping):
        if name not in obj:
            raise InputError(f"{where} has no {name!r}")
        return obj[name]
    if not hasattr(obj, name):
        raise InputError(f"{where} has no attribute {name!r}")
    return getattr(obj, name)


def _seconds(tfs: Any, where: str) -> float:
    if isinstance(tfs, (int, float, np.floating, np.integer)) and not isinstance(tfs, bool):
        t = float(tfs)
    else:
        sec, nanosec = _get(tfs, "sec", where), _get(tfs, "nanosec", where)
        try:
            t = float(int(sec)) + float(int(nanosec)) * 1e-9
        except (TypeError, ValueError) as exc:
            raise InputError(f"{where}: sec and nanosec must be integers, got {sec!r}, {nanosec!r}") from exc
    if not math.isfinite(t):
        raise NonFiniteError(f"{where} must be finite, got {t}")
    return t


def _names(raw: Any, what: str) -> tuple[str, ...]:
    """Distinct joint names from a sequence of str, or a specific error naming ``what``."""
    if isinstance(raw, str) or not isinstance(raw, Sequence) or not all(isinstance(n, str) for n in raw):
        raise InputError(f"{what} must be a sequence of str, got {raw!r}")
    names = tuple(raw)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"{what} must be distinct; repeated: {dup}")
    return names


def _read(jt: Any) -> tuple[tuple[str, ...], np.ndarray, np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(names, times (k,), positions (k, dof), first / last velocities or None) of any accepted input."""
    names = _names(_get(jt, "joint_names", "jt"), "jt.joint_names")
    points = list(_get(jt, "points", "jt"))
    if len(points) < 2:
        raise ShapeError(f"jt must hold at least 2 points, got {len(points)}")
    dof = len(names)
    times, pos, vel = [], [], []
    for k, p in enumerate(points):
        where = f"jt.points[{k}]"
        q = np.asarray(_get(p, "positions", where), dtype=float).reshape(-1)
        if q.shape != (dof,):
            raise ShapeError(f"{where}.positions must have {dof} entries (one per joint name), got {q.shape[0]}")
        if not np.all(np.isfinite(q)):
            raise NonFiniteError(f"{where}.positions must be finite, got {q.tolist()}")
        pos.append(q)
        v = p.get("velocities", ()) if isinstance(p, Mapping) else getattr(p, "velocities", ())
        v = np.asarray(v, dtype=float).reshape(-1)
        if v.size not in (0, dof):
            raise ShapeError(f"{where}.velocities must have {dof} entries or none, got {v.size}")
        if v.size and not np.all(np.isfinite(v)):
            raise NonFiniteError(f"{where}.velocities must be finite, got {v.tolist()}")
        vel.append(v if v.size else None)
        times.append(_seconds(_get(p, "time_from_start", where), f"{where}.time_from_start"))
    t = np.array(times)
    bad = np.nonzero(np.diff(t) <= 0.0)[0]
    if bad.size:
        k = int(bad[0]) + 1
        raise DomainError(f"jt.points[{k}].time_from_start = {t[k]!r} s must be later than that of point "
                          f"{k - 1} ({t[k - 1]!r} s): times must increase strictly")
    return names, t, np.array(pos), vel[0], vel[-1]


def _order(names: tuple[str, ...], joint_names: Any) -> np.ndarray:
    """Column order that puts the input's ``names`` in the order of ``joint_names`` (default: as given)."""
    if joint_names is None:
        return np.arange(len(names))
    if hasattr(joint_names, "joint_names") and not isinstance(joint_names, Sequence):
        joint_names = joint_names.joint_names  # a Robot
    want = _names(joint_names, "joint_names")
    unknown = [n for n in want if n not in names]
    missing = [n for n in names if n not in want]
    if unknown or missing:
        raise InputError(f"joint_names must name the trajectory's joints {list(names)}; unknown: {unknown}, "
                         f"missing: {missing}")
    return np.array([names.index(n) for n in want])


def reduce_knots(times: Any, positions: Any, tol: float, *, engine: str = "bspline", v0: Any = None,
                 vn: Any = None) -> Reduction:
    """As few knots as the insertion rule of the module docstring needs for ``tol`` [rad].

    Parameters
    ----------
    times : array_like, shape (k,)
        Strictly increasing [s].
    positions : array_like, shape (k, dof)
        [rad].
    tol : float
        Largest deviation allowed at every input point [rad], > 0.
    engine, v0, vn
        As in :func:`splineopt.plan` (end velocities [rad/s]; default zero).

    Returns
    -------
    Reduction
    """
    t = np.asarray(times, dtype=float)
    q = np.asarray(positions, dtype=float)
    if q.ndim == 1:
        q = q[:, None]
    tol = as_float("tol", tol, minimum=0.0, allow_equal=False)
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {ENGINES}, got {engine!r}")
    n = len(t)
    kept = np.unique(np.round(np.linspace(0, n - 1, min(MIN_KNOTS[engine], n))).astype(int))
    for _ in range(_MAX_ROUNDS):
        traj = plan(t[kept], q[kept], engine=engine, v0=v0, vn=vn)
        dev = np.abs(traj(t) - q).max(axis=1)
        if dev.max() <= tol:
            return Reduction(traj, kept, float(dev.max()))
        new = []
        for lo, hi in zip(kept[:-1], kept[1:]):
            if hi - lo > 1:
                inner = np.arange(lo + 1, hi)
                worst = inner[int(np.argmax(dev[inner]))]
                if dev[worst] > tol:
                    new.append(worst)
        if not new:  # every input point is a knot: exact
            return Reduction(traj, kept, float(dev.max()))
        kept = np.unique(np.r_[kept, new])
    traj = plan(t[kept], q[kept], engine=engine, v0=v0, vn=vn)
    return Reduction(traj, kept, float(np.abs(traj(t) - q).max()))


def from_joint_trajectory(jt: Any, *, joint_names: Any = None, engine: str = "bspline",
                          tol: float | None = None) -> Trajectory:
    """A :class:`Trajectory` through the points of a JointTrajectory (any layout of the module docstring).

    Parameters
    ----------
    jt : JointTrajectory, dict or message
    joint_names : sequence of str or Robot, optional
        The joint order of the result: the input's columns are reordered to it (every name must appear in
        the input, and no other).  Default: the input's order.
    engine : str
        The spline engine (:func:`splineopt.plan`).
    tol : float, optional
        Reduce the knots (:func:`reduce_knots`) while staying within ``tol`` [rad] of every input point; the
        deviation reached is logged (INFO).  Default: every point is a knot.

    Returns
    -------
    Trajectory
        Times are ``time_from_start`` [s]; end velocities from the first / last point's ``velocities``
        where given, else zero.

    Raises
    ------
    InputError, ShapeError, NonFiniteError, DomainError
        Duplicate or unknown joint names, ragged points, NaN, non-increasing times -- the message names the
        point index.
    """
    names, t, q, v_first, v_last = _read(jt)
    cols = _order(names, joint_names)
    q = q[:, cols]
    v0 = None if v_first is None else v_first[cols]
    vn = None if v_last is None else v_last[cols]
    if tol is None:
        return plan(t, q, engine=engine, v0=v0, vn=vn)
    red = reduce_knots(t, q, tol, engine=engine, v0=v0, vn=vn)
    logger.info("from_joint_trajectory: %d of %d points kept as knots, max deviation %.3g rad (tol %.3g)",
                len(red.kept), len(t), red.max_deviation, tol)
    return red.trajectory
