"""Exchange formats: the ROS ``trajectory_msgs/JointTrajectory`` layout, and JSON / CSV files.

* :func:`to_joint_trajectory` samples a :class:`~splineopt.Trajectory` into a :class:`JointTrajectory`, a
  plain mirror of the ROS 2 message (``header``, ``joint_names``, ``points`` with ``positions``,
  ``velocities``, ``accelerations``, ``effort`` and ``time_from_start`` as ``sec`` / ``nanosec``).
  :meth:`JointTrajectory.to_dict` gives exactly the message's field layout, :meth:`JointTrajectory.to_ros`
  builds the real ROS 2 message when ``trajectory_msgs`` can be imported.
* :func:`save` / :func:`load` choose the format by the file suffix:

  ``.json``, a :class:`JointTrajectory`
      ``{"format": "splineopt/1", "kind": "trajectory_msgs/JointTrajectory", "msg": <to_dict()>}``; the
      ``msg`` member is the message as ROS 2 tools write it in JSON / YAML.
  ``.json``, a :class:`~splineopt.Trajectory`
      ``{"format": "splineopt/1", "kind": "splineopt/Trajectory", ...}`` with the plan inputs (engine,
      times, positions, v0, vn) and the modification history; :func:`load` re-plans and replays the
      modifications, which gives a bit-identical trajectory.
  ``.csv``, a :class:`JointTrajectory`
      header ``time_from_start,<name>.pos...,<name>.vel...,<name>.acc...`` (``<name>.eff`` columns too when
      the points carry efforts); ``time_from_start`` is written as an exact decimal number of seconds with
      nine fractional digits.  The message ``header`` (frame id, stamp) has no place in CSV and is dropped.

Round trips are exact: floats are written with ``repr`` (the shortest decimal string that reads back as the
same double) and times as integer nanoseconds, so a loaded object compares equal bit for bit.
"""

from __future__ import annotations

import csv
import json
import logging
import math
import numbers
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation, localcontext
from fractions import Fraction
from typing import Any

import numpy as np

from ._validation import as_float, as_float_array
from .errors import DomainError, FileFormatError, InputError, ROSUnavailableError, ShapeError
from .trajectory import Trajectory

__all__ = [
    "FORMAT",
    "Duration",
    "Time",
    "Header",
    "JointTrajectoryPoint",
    "JointTrajectory",
    "FileFormatError",
    "ROSUnavailableError",
    "to_joint_trajectory",
    "trajectory_to_dict",
    "trajectory_from_dict",
    "save",
    "load",
]

logger = logging.getLogger(__name__)

#: the version tag of the JSON files this module writes and reads
FORMAT = "splineopt/1"
_KIND_JT = "trajectory_msgs/JointTrajectory"
_KIND_TRAJ = "splineopt/Trajectory"

_NS_PER_S = 1_000_000_000
_INT32 = (-(2**31), 2**31 - 1)
#: the smallest sampling step accepted by :func:`to_joint_trajectory`: time_from_start resolves 1 ns
_MIN_DT = 1e-9
#: the most samples :func:`to_joint_trajectory` will produce (about 1.7 GB of float64 for 7 joints)
_MAX_SAMPLES = 10_000_000
_CSV_SUFFIX = {"positions": "pos", "velocities": "vel", "accelerations": "acc", "effort": "eff"}
_FIELDS = tuple(_CSV_SUFFIX)


# -- builtin_interfaces/Duration and Time ---------------------------------------------------------------
@dataclass(frozen=True)
class Duration:
    """``builtin_interfaces/Duration``: ``sec`` [s] (int32) plus ``nanosec`` [ns] (uint32, in [0, 10⁹)).

    The value is ``sec + nanosec * 1e-9`` seconds; a negative duration has a negative ``sec`` and a
    non-negative ``nanosec`` (-0.25 s is ``sec=-1, nanosec=750000000``), as in ROS 2.
    """

    sec: int = 0
    nanosec: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "sec", _check_int(f"{type(self).__name__}.sec", self.sec, *_INT32))
        object.__setattr__(self, "nanosec",
                           _check_int(f"{type(self).__name__}.nanosec", self.nanosec, 0, _NS_PER_S - 1))

    @classmethod
    def from_nanoseconds(cls, ns: int) -> Duration:
        """The duration of ``ns`` [ns] (an integer)."""
        sec, nanosec = divmod(_check_int("ns", ns, None, None), _NS_PER_S)
        return cls(sec, nanosec)

    @classmethod
    def from_seconds(cls, seconds: float) -> Duration:
        """The duration ``seconds`` [s] rounded to the nearest nanosecond (ties to even), exactly."""
        x = as_float("seconds", seconds)
        return cls.from_nanoseconds(round(Fraction(x) * _NS_PER_S))

    @property
    def nanoseconds(self) -> int:
        """The whole value in [ns] (an exact integer)."""
        return self.sec * _NS_PER_S + self.nanosec

    def to_seconds(self) -> float:
        """The value in [s] as a float (the nearest double to sec + nanosec / 10⁹)."""
        return float(Fraction(self.nanoseconds, _NS_PER_S))

    def to_dict(self) -> dict:
        return {"sec": self.sec, "nanosec": self.nanosec}


@dataclass(frozen=True)
class Time(Duration):
    """``builtin_interfaces/Time`` (a time stamp): ``sec`` [s] and ``nanosec`` [ns] since the epoch."""


@dataclass(frozen=True)
class Header:
    """``std_msgs/Header``: a time ``stamp`` and a ``frame_id``."""

    stamp: Time = field(default_factory=Time)
    frame_id: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.stamp, Time):
            raise InputError(f"Header.stamp must be a splineopt.io.Time, got {type(self.stamp).__name__}")
        if not isinstance(self.frame_id, str):
            raise InputError(f"Header.frame_id must be a str, got {type(self.frame_id).__name__}")

    def to_dict(self) -> dict:
        return {"stamp": self.stamp.to_dict(), "frame_id": self.frame_id}


# -- trajectory_msgs ------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class JointTrajectoryPoint:
    """``trajectory_msgs/JointTrajectoryPoint``.

    Parameters
    ----------
    positions, velocities, accelerations, effort : array_like, shape (dof,) or (0,)
        Joint positions [rad], velocities [rad/s], accelerations [rad/s²] and efforts [N m]; each either
        empty or one entry per joint.  Stored as read-only float64 arrays; entries must be finite.
    time_from_start : Duration
        Time since the trajectory's start (its ``header.stamp``).

    Two points are equal when every array is equal element for element and the times are equal.
    """

    positions: Any = ()
    velocities: Any = ()
    accelerations: Any = ()
    effort: Any = ()
    time_from_start: Duration = field(default_factory=Duration)

    def __post_init__(self) -> None:
        for name in _FIELDS:
            value = getattr(self, name)
            try:
                arr = np.array(value, dtype=float)
            except (TypeError, ValueError):
                arr = None
            if arr is None or arr.ndim != 1 or not np.isfinite(arr).all():
                as_float_array(name, value, ndim=1)  # raises with the precise message
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if type(self.time_from_start) is not Duration:
            raise InputError("time_from_start must be a splineopt.io.Duration, got "
                             f"{type(self.time_from_start).__name__}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, JointTrajectoryPoint):
            return NotImplemented
        return self.time_from_start == other.time_from_start and all(
            np.array_equal(getattr(self, f), getattr(other, f)) for f in _FIELDS)

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict:
        out: dict[str, Any] = {f: getattr(self, f).tolist() for f in _FIELDS}
        out["time_from_start"] = self.time_from_start.to_dict()
        return out


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """``trajectory_msgs/JointTrajectory``: joint names and a sequence of points.

    Parameters
    ----------
    joint_names : sequence of str
        Distinct joint names, length dof (stored as a tuple).
    points : sequence of JointTrajectoryPoint
        Each field of each point holds either nothing or one value per joint (stored as a tuple).
    header : Header, optional

    Attributes
    ----------
    times : ndarray, shape (k,)
        ``time_from_start`` of every point [s].
    time_from_start_ns : ndarray of int64, shape (k,)
        The same in exact integer nanoseconds.
    positions, velocities, accelerations, effort : ndarray, shape (k, dof)
        Stacked point fields; shape (k, 0) when the points leave that field empty.

    The array views are built on first access and read-only.  Two trajectories are equal when names,
    header and every point are equal.
    """

    joint_names: Sequence[str]
    points: Sequence[JointTrajectoryPoint] = ()
    header: Header = field(default_factory=Header)

    def __post_init__(self) -> None:
        names = self.joint_names
        if isinstance(names, str) or not isinstance(names, Sequence) or not all(isinstance(n, str) for n in names):
            raise InputError(f"joint_names must be a sequence of str, got {names!r}")
        names = tuple(names)
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise InputError(f"joint_names must be distinct; repeated: {dup}")
        pts = self.points
        if not isinstance(pts, Sequence) or not all(isinstance(p, JointTrajectoryPoint) for p in pts):
            raise InputError("points must be a sequence of splineopt.io.JointTrajectoryPoint")
        pts = tuple(pts)
        dof = len(names)
        for k, p in enumerate(pts):
            for f in _FIELDS:
                size = getattr(p, f).shape[0]
                if size not in (0, dof):
                    raise ShapeError(f"points[{k}].{f} must have {dof} entries (one per joint in joint_names) "
                                     f"or none, got {size}")
        if not isinstance(self.header, Header):
            raise InputError(f"header must be a splineopt.io.Header, got {type(self.header).__name__}")
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "_views", {})  # array views, built on first access (read-only)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, JointTrajectory):
            return NotImplemented
        return (self.joint_names == other.joint_names and self.header == other.header
                and len(self.points) == len(other.points)
                and all(a == b for a, b in zip(self.points, other.points)))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        span = f", t=[0, {self.times[-1]:g}] s" if self.points else ""
        return f"JointTrajectory(joints={len(self.joint_names)}, points={len(self.points)}{span})"

    # -- array views -------------------------------------------------------------------------------------
    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @property
    def time_from_start_ns(self) -> np.ndarray:
        """``time_from_start`` of every point in exact integer [ns], shape (k,)."""
        return np.array([p.time_from_start.nanoseconds for p in self.points], dtype=np.int64)

    @property
    def times(self) -> np.ndarray:
        """``time_from_start`` of every point [s], shape (k,) (the nearest doubles)."""
        return np.array([p.time_from_start.to_seconds() for p in self.points], dtype=float)

    def _stack(self, name: str) -> np.ndarray:
        out = self._views.get(name)
        if out is None:
            sizes = {getattr(p, name).shape[0] for p in self.points}
            if len(sizes) > 1:
                raise ShapeError(f"{name} are given for some points and not for others: no (k, dof) array view")
            if not self.points or sizes == {0}:
                out = np.empty((len(self.points), self.dof if not self.points else 0))
            else:
                out = np.stack([getattr(p, name) for p in self.points])
            out.setflags(write=False)
            self._views[name] = out
        return out

    @property
    def positions(self) -> np.ndarray:
        """Joint positions [rad], shape (k, dof)."""
        return self._stack("positions")

    @property
    def velocities(self) -> np.ndarray:
        """Joint velocities [rad/s], shape (k, dof)."""
        return self._stack("velocities")

    @property
    def accelerations(self) -> np.ndarray:
        """Joint accelerations [rad/s²], shape (k, dof)."""
        return self._stack("accelerations")

    @property
    def effort(self) -> np.ndarray:
        """Joint efforts [N m] (or [N] for prismatic joints), shape (k, dof) or (k, 0)."""
        return self._stack("effort")

    # -- conversion --------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The message as nested dicts and lists, in exactly the ROS 2 field layout (JSON-ready)."""
        return {"header": self.header.to_dict(), "joint_names": list(self.joint_names),
                "points": [p.to_dict() for p in self.points]}

    @classmethod
    def from_dict(cls, data: Any, *, where: str = "JointTrajectory dict") -> JointTrajectory:
        """Read the layout of :meth:`to_dict`; missing fields take the ROS defaults (empty / zero).

        Raises
        ------
        FileFormatError
            An unknown field, a value of the wrong type, or sizes that do not fit (``where`` prefixes the
            message).
        """
        return _jt_from_dict(data, where)

    def to_ros(self) -> Any:
        """A ``trajectory_msgs.msg.JointTrajectory`` (ROS 2) with the same content.

        Raises
        ------
        ROSUnavailableError
            ``trajectory_msgs`` / ``builtin_interfaces`` cannot be imported (ROS 2 is not installed or its
            environment is not sourced).
        """
        try:
            from builtin_interfaces.msg import Duration as RosDuration
            from builtin_interfaces.msg import Time as RosTime
            from trajectory_msgs.msg import JointTrajectory as RosJointTrajectory
            from trajectory_msgs.msg import JointTrajectoryPoint as RosJointTrajectoryPoint
        except ImportError as exc:
            raise ROSUnavailableError(
                "JointTrajectory.to_ros() needs the ROS 2 Python packages trajectory_msgs and "
                "builtin_interfaces (source a ROS 2 installation, e.g. /opt/ros/<distro>/setup.bash); "
                f"import failed: {exc}") from exc
        msg = RosJointTrajectory()
        msg.header.stamp = RosTime(sec=self.header.stamp.sec, nanosec=self.header.stamp.nanosec)
        msg.header.frame_id = self.header.frame_id
        msg.joint_names = list(self.joint_names)
        msg.points = [
            RosJointTrajectoryPoint(
                positions=p.positions.tolist(), velocities=p.velocities.tolist(),
                accelerations=p.accelerations.tolist(), effort=p.effort.tolist(),
                time_from_start=RosDuration(sec=p.time_from_start.sec, nanosec=p.time_from_start.nanosec))
            for p in self.points
        ]
        return msg


# -- sampling a Trajectory ------------------------------------------------------------------------------
def to_joint_trajectory(traj: Trajectory, joint_names: Any = None, dt: float = 0.01, *,
                        include_knots: bool = False) -> JointTrajectory:
    """Sample a trajectory into the ROS ``JointTrajectory`` layout.

    Parameters
    ----------
    traj : Trajectory
    joint_names : sequence of str or Robot, optional
        One name per joint, or a :class:`splineopt.robot.Robot` (its ``joint_names`` are used).  Default
        ``"joint1"``, ..., ``"joint<dof>"``.
    dt : float
        Sampling step [s], at least 1e-9 (the resolution of ``time_from_start``).
    include_knots : bool
        Also sample at every knot time t_i.

    Returns
    -------
    JointTrajectory
        Points at t_0, t_0 + dt, t_0 + 2 dt, ... (the float ``t_0 + k * dt``) below t_n, then t_n itself
        (and, with ``include_knots``, every t_i), in increasing order.  ``positions`` [rad],
        ``velocities`` [rad/s] and ``accelerations`` [rad/s²] are ``traj(t, nu)`` for nu = 0, 1, 2 at those
        times; ``effort`` is empty.  ``time_from_start`` is t - t_0 **rounded to the nearest nanosecond**
        (exactly, ties to even), split into ``sec`` and ``nanosec`` in [0, 10⁹).  Where two sample times
        round to the same nanosecond only one is kept: t_n before a knot before a grid time.

    Raises
    ------
    InputError
        ``traj`` is not a Trajectory, ``joint_names`` is not a sequence of str.
    ShapeError
        ``joint_names`` does not hold one name per joint.
    NonFiniteError, DomainError
        ``dt`` NaN / inf, below 1e-9 s, or so small that more than 10⁷ samples would be made.
    """
    if not isinstance(traj, Trajectory):
        raise InputError(f"traj must be a splineopt.Trajectory, got {type(traj).__name__}")
    names = _joint_names(joint_names, traj.dof)
    dt = as_float("dt", dt)
    if not dt >= _MIN_DT:
        raise DomainError(f"dt must be >= {_MIN_DT:g} s (time_from_start resolves one nanosecond), got {dt!r}")
    if not isinstance(include_knots, (bool, np.bool_)):
        raise InputError(f"include_knots must be a bool, got {include_knots!r}")
    times = traj.times
    t0, tn = float(times[0]), float(times[-1])
    count = math.ceil((tn - t0) / dt) + 2  # one spare: the filter below cuts
    if count > _MAX_SAMPLES:
        raise DomainError(f"dt = {dt!r} s would give about {count} samples over {tn - t0!r} s, more than "
                          f"{_MAX_SAMPLES}; use a larger dt")
    grid = t0 + dt * np.arange(count, dtype=float)
    grid = grid[grid < tn]
    parts = [grid, np.array([tn])]
    prio = [np.zeros(grid.size), np.array([2.0])]
    if include_knots:
        parts.append(np.asarray(times[:-1], dtype=float))
        prio.append(np.ones(times.size - 1))
    ts_all, pr_all = np.concatenate(parts), np.concatenate(prio)
    ns_all = _ns_since(t0, ts_all)
    order = np.lexsort((-pr_all, ns_all))  # by nanosecond, the preferred sample first
    ns_sorted = ns_all[order]
    keep = order[np.concatenate(([True], ns_sorted[1:] != ns_sorted[:-1]))]
    ts, ns = ts_all[keep], ns_all[keep]
    q, v, a = traj(ts, 0), traj(ts, 1), traj(ts, 2)
    for arr in (q, v, a):
        arr.setflags(write=False)
    empty = np.empty(0)
    empty.setflags(write=False)
    sec, nanosec = np.divmod(ns, _NS_PER_S)
    pts = [_point_unchecked(q[k], v[k], a[k], empty, Duration(s, n))
           for k, s, n in zip(range(ts.size), sec.tolist(), nanosec.tolist())]
    return JointTrajectory(names, pts)


def _point_unchecked(positions: np.ndarray, velocities: np.ndarray, accelerations: np.ndarray,
                     effort: np.ndarray, time_from_start: Duration) -> JointTrajectoryPoint:
    """A point from read-only, finite, 1-D float64 arrays, without the checks (sampling hot path)."""
    p = object.__new__(JointTrajectoryPoint)
    for name, value in zip(_FIELDS, (positions, velocities, accelerations, effort)):
        object.__setattr__(p, name, value)
    object.__setattr__(p, "time_from_start", time_from_start)
    return p


def _joint_names(joint_names: Any, dof: int) -> tuple[str, ...]:
    if joint_names is None:
        return tuple(f"joint{j + 1}" for j in range(dof))
    robot_names = getattr(joint_names, "joint_names", None)
    if robot_names is not None and not isinstance(joint_names, (str, Sequence)):
        joint_names = robot_names
    if isinstance(joint_names, str) or not isinstance(joint_names, Sequence):
        raise InputError(f"joint_names must be a sequence of str or a Robot, got {type(joint_names).__name__}")
    if not all(isinstance(n, str) for n in joint_names):
        raise InputError(f"joint_names must hold str only, got {list(joint_names)!r}")
    if len(joint_names) != dof:
        raise ShapeError(f"joint_names must hold one name per joint: the trajectory has {dof} joints, got "
                         f"{len(joint_names)} names")
    return tuple(joint_names)


def _ns_since(t0: float, ts: np.ndarray) -> np.ndarray:
    """round((ts - t0) * 10⁹) computed exactly (nearest integer, ties to even), as int64.

    The float product is within about two units in its last place of the exact value, so it rounds
    correctly unless its fraction lies that close to one half; those few values are redone in exact
    rational arithmetic.
    """
    x = (ts - t0) * float(_NS_PER_S)
    ns = np.rint(x)
    doubt = np.abs(np.abs(x - ns) - 0.5) <= 4.0 * np.spacing(np.abs(x)) + 1e-300
    out = ns.astype(np.int64)
    for k in np.flatnonzero(doubt):
        out[k] = round((Fraction(float(ts[k])) - Fraction(t0)) * _NS_PER_S)
    return out


# -- Trajectory <-> dict --------------------------------------------------------------------------------
def trajectory_to_dict(traj: Trajectory) -> dict:
    """The JSON content for a trajectory: format tag, plan inputs and modification history.

    Layout: ``{"format", "kind", "engine", "times" (n+1,) [s], "positions" (n+1, dof) [rad], "v0", "vn"
    (dof,) [rad/s], "modifications": [{"knots", "displacements" (len(knots), dof) [rad], "method",
    "criterion", "window", "t_now" [s] or null, "changed_span" [s]}, ...]}`` (oldest modification first).
    """
    if not isinstance(traj, Trajectory):
        raise InputError(f"traj must be a splineopt.Trajectory, got {type(traj).__name__}")
    mods = []
    for rec in traj.modifications:
        mods.append({
            "knots": [int(k) for k in rec.knots],
            "displacements": np.asarray(rec.displacements, dtype=float).tolist(),
            "method": rec.method,
            "criterion": rec.criterion,
            "window": int(rec.window),
            "t_now": None if rec.t_now is None else float(rec.t_now),
            "changed_span": [float(rec.changed_span[0]), float(rec.changed_span[1])],
        })
    return {
        "format": FORMAT,
        "kind": _KIND_TRAJ,
        "engine": traj.engine,
        "times": traj.times.tolist(),
        "positions": np.asarray(traj._plan_positions, dtype=float).tolist(),  # the lineage's plan input
        "v0": np.asarray(traj._v0, dtype=float).tolist(),
        "vn": np.asarray(traj._vn, dtype=float).tolist(),
        "modifications": mods,
    }


def trajectory_from_dict(data: Any, *, where: str = "Trajectory dict") -> Trajectory:
    """Re-plan and replay the content written by :func:`trajectory_to_dict`: a bit-identical trajectory.

    Raises
    ------
    FileFormatError
        Wrong tag or fields, inputs that ``plan`` / ``modify`` reject, or a replayed modification whose
        changed span differs from the recorded one (a file edited or written by another version).
    """
    from .planning import plan

    d = _check_header(data, where, _KIND_TRAJ)
    _check_keys(d, where, required={"engine", "times", "positions", "v0", "vn", "modifications"},
                optional={"format", "kind"})
    engine = _str(d["engine"], f"{where}: engine")
    times = _floats(d["times"], f"{where}: times", ndim=1)
    positions = _floats(d["positions"], f"{where}: positions", ndim=2)
    v0 = _floats(d["v0"], f"{where}: v0", ndim=1)
    vn = _floats(d["vn"], f"{where}: vn", ndim=1)
    mods = d["modifications"]
    if not isinstance(mods, list):
        raise FileFormatError(f"{where}: modifications must be a list, got {type(mods).__name__}")
    try:
        traj = plan(times, positions, engine=engine, v0=v0, vn=vn)
    except InputError as exc:
        raise FileFormatError(f"{where}: the plan inputs are not accepted by plan(): {exc}") from exc
    for r, rec in enumerate(mods):
        loc = f"{where}: modifications[{r}]"
        if not isinstance(rec, dict):
            raise FileFormatError(f"{loc} must be an object, got {type(rec).__name__}")
        _check_keys(rec, loc, required={"knots", "displacements", "method"},
                    optional={"criterion", "window", "t_now", "changed_span"})
        knots = rec["knots"]
        if not isinstance(knots, list) or not knots or not all(_is_int(k) for k in knots):
            raise FileFormatError(f"{loc}.knots must be a non-empty list of integers, got {knots!r}")
        disp = _floats(rec["displacements"], f"{loc}.displacements", ndim=2)
        method = _str(rec["method"], f"{loc}.method")
        criterion = _str(rec.get("criterion", "S"), f"{loc}.criterion")
        window = rec.get("window", 2)
        if not _is_int(window):
            raise FileFormatError(f"{loc}.window must be an integer, got {window!r}")
        t_now = rec.get("t_now")
        if t_now is not None:
            t_now = float(_floats(t_now, f"{loc}.t_now", ndim=0))
        try:
            traj = traj.modify(list(knots), disp, method=method, criterion=criterion, window=window,
                               t_now=t_now)
        except InputError as exc:
            raise FileFormatError(f"{loc} cannot be replayed: {exc}") from exc
        if "changed_span" in rec:
            span = _floats(rec["changed_span"], f"{loc}.changed_span", ndim=1)
            if span.shape != (2,) or (float(span[0]), float(span[1])) != tuple(traj.changed_span):
                raise FileFormatError(
                    f"{loc}: replaying gives changed_span {traj.changed_span}, the file records "
                    f"{span.tolist()} (the file was edited or written by an incompatible version)")
    return traj


# -- files ----------------------------------------------------------------------------------------------
def save(path: str | os.PathLike, obj: JointTrajectory | Trajectory) -> None:
    """Write a :class:`JointTrajectory` (``.json`` or ``.csv``) or a Trajectory (``.json``) to ``path``.

    See the module docstring for the layouts.  An existing file is overwritten.

    Raises
    ------
    InputError
        An unknown suffix, an object of another type, or a Trajectory to be written as CSV.
    ShapeError
        CSV of points whose fields are given for some points and not others.
    """
    suffix = _suffix(path)
    if isinstance(obj, Trajectory):
        if suffix == ".csv":
            raise InputError(f"{os.fspath(path)}: a Trajectory is saved as .json (plan inputs and history); to "
                             "write samples as CSV use save(path, to_joint_trajectory(traj, dt=...))")
        _write_json(path, trajectory_to_dict(obj))
    elif isinstance(obj, JointTrajectory):
        if suffix == ".json":
            _write_json(path, {"format": FORMAT, "kind": _KIND_JT, "msg": obj.to_dict()})
        else:
            _write_csv(path, obj)
    else:
        raise InputError(f"obj must be a splineopt.io.JointTrajectory or a splineopt.Trajectory, got "
                         f"{type(obj).__name__}")


def load(path: str | os.PathLike) -> JointTrajectory | Trajectory:
    """Read a file written by :func:`save`: ``.csv`` gives a JointTrajectory; ``.json`` what was saved.

    Raises
    ------
    InputError
        An unknown suffix.
    FileFormatError
        The file is not one of ours, is malformed, or has an unsupported ``format`` version (the message
        names the path).
    OSError
        The file cannot be read.
    """
    suffix = _suffix(path)
    where = os.fspath(path)
    if suffix == ".csv":
        return _read_csv(path)
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh, parse_constant=_reject_constant)
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError) as exc:
        raise FileFormatError(f"{where}: not a valid JSON file ({exc})") from exc
    kind = _check_header(data, where, None)["kind"]
    if kind == _KIND_TRAJ:
        return trajectory_from_dict(data, where=where)
    _check_keys(data, where, required={"format", "kind", "msg"}, optional=set())
    return _jt_from_dict(data["msg"], f"{where}: msg")


def _suffix(path: Any) -> str:
    try:
        p = os.fspath(path)
    except TypeError as exc:
        raise InputError(f"path must be a str or os.PathLike, got {type(path).__name__}") from exc
    suffix = os.path.splitext(os.fsdecode(p))[1].lower()
    if suffix not in (".json", ".csv"):
        raise InputError(f"path {os.fsdecode(p)!r} must end in .json or .csv (the format is chosen by the "
                         f"suffix), got {suffix!r}")
    return suffix


def _reject_constant(name: str) -> None:
    raise ValueError(f"{name} is not a finite number")


def _write_json(path: Any, data: dict) -> None:
    try:
        text = json.dumps(data, allow_nan=False)  # floats via repr: exact round trips
    except ValueError as exc:  # pragma: no cover - every stored array is validated finite
        raise InputError(f"{os.fspath(path)}: cannot write NaN or inf to JSON") from exc
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
        fh.write("\n")


def _write_csv(path: Any, jt: JointTrajectory) -> None:
    if jt.header != Header():
        logger.warning("%s: CSV has no place for the message header (frame_id %r, stamp %s); it is dropped",
                       os.fspath(path), jt.header.frame_id, jt.header.stamp)
    if not jt.points:
        fields = ["positions"]  # a header naming the joints, no rows
    else:
        fields = [f for f in _FIELDS if getattr(jt, f).shape[1] > 0]
        if not fields and jt.dof:
            raise InputError(f"{os.fspath(path)}: the points hold no positions, velocities, accelerations or "
                             "efforts, so a CSV header could not name the joints")
    arrays = [getattr(jt, f).tolist() for f in fields]
    header = ["time_from_start"] + [f"{n}.{_CSV_SUFFIX[f]}" for f in fields for n in jt.joint_names]
    with open(path, "w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        for k, p in enumerate(jt.points):
            row = [_ns_text(p.time_from_start.nanoseconds)]
            for arr in arrays:
                row.extend(repr(x) for x in arr[k])
            w.writerow(row)


def _ns_text(ns: int) -> str:
    """Exact decimal seconds with nine fractional digits: -250000000 -> '-0.250000000'."""
    sign = "-" if ns < 0 else ""
    sec, nanosec = divmod(abs(ns), _NS_PER_S)
    return f"{sign}{sec}.{nanosec:09d}"


def _read_csv(path: Any) -> JointTrajectory:
    where = os.fspath(path)
    try:
        with open(path, encoding="utf-8", newline="") as fh:
            rows = [r for r in csv.reader(fh) if r]
    except (UnicodeDecodeError, csv.Error) as exc:
        raise FileFormatError(f"{where}: not a readable CSV file ({exc})") from exc
    if not rows:
        raise FileFormatError(f"{where}: empty file; expected the header 'time_from_start,<joint>.pos,...'")
    header = rows[0]
    if header[0].strip() != "time_from_start":
        raise FileFormatError(f"{where}: the first column must be 'time_from_start', got {header[0]!r} (not a "
                              "JointTrajectory CSV)")
    groups: dict[str, list[str]] = {}
    by_suffix = {s: f for f, s in _CSV_SUFFIX.items()}
    order = []
    for c, col in enumerate(header[1:], start=2):
        name, dot, suf = col.rpartition(".")
        if not dot or not name or suf not in by_suffix:
            raise FileFormatError(f"{where}: column {c} {col!r} is not '<joint>.pos', '.vel', '.acc' or '.eff'")
        f = by_suffix[suf]
        if f not in groups:
            if any(_FIELDS.index(f) < _FIELDS.index(g) for g in groups):
                raise FileFormatError(f"{where}: column {c} {col!r}: the columns must come as .pos, .vel, .acc, "
                                      ".eff groups in this order")
            groups[f] = []
            order.append(f)
        elif order[-1] != f:
            raise FileFormatError(f"{where}: column {c} {col!r}: the {suf} columns must be contiguous")
        groups[f].append(name)
    names = groups[order[0]] if order else []
    for f in order:
        if groups[f] != names:
            raise FileFormatError(f"{where}: the .{_CSV_SUFFIX[f]} columns name joints {groups[f]}, the "
                                  f".{_CSV_SUFFIX[order[0]]} columns {names}: they must be the same, in order")
    if len(set(names)) != len(names):
        raise FileFormatError(f"{where}: joint names repeat in the header: {names}")
    dof = len(names)
    pts = []
    for line, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise FileFormatError(f"{where}: line {line} has {len(row)} fields, the header {len(header)}")
        ns = _parse_ns(row[0], f"{where}: line {line}, time_from_start")
        vals = {}
        for g, f in enumerate(order):
            cells = row[1 + g * dof : 1 + (g + 1) * dof]
            try:
                vals[f] = [float(x) for x in cells]
            except ValueError as exc:
                raise FileFormatError(f"{where}: line {line}: {f} must be numbers ({exc})") from exc
            if not all(math.isfinite(x) for x in vals[f]):
                raise FileFormatError(f"{where}: line {line}: {f} must be finite, got {cells}")
        try:
            pts.append(JointTrajectoryPoint(**vals, time_from_start=Duration.from_nanoseconds(ns)))
        except InputError as exc:
            raise FileFormatError(f"{where}: line {line}: {exc}") from exc
    return JointTrajectory(names, pts)


def _parse_ns(text: str, loc: str) -> int:
    """Decimal seconds -> integer nanoseconds, exactly (rounded to the nearest, ties to even)."""
    try:
        with localcontext() as ctx:
            ctx.prec = 80
            d = Decimal(text.strip())
            if not d.is_finite():
                raise InvalidOperation
            ns = int((d * _NS_PER_S).to_integral_value(rounding=ROUND_HALF_EVEN))
    except (InvalidOperation, ValueError) as exc:
        raise FileFormatError(f"{loc} must be a decimal number of seconds, got {text!r}") from exc
    if not _INT32[0] * _NS_PER_S <= ns <= _INT32[1] * _NS_PER_S + _NS_PER_S - 1:
        raise FileFormatError(f"{loc} = {text!r} s does not fit a Duration (int32 seconds)")
    return ns


# -- dict parsing helpers -------------------------------------------------------------------------------
def _check_header(data: Any, where: str, kind: str | None) -> dict:
    if not isinstance(data, dict):
        raise FileFormatError(f"{where}: not a splineopt file (expected a JSON object, got "
                              f"{type(data).__name__})")
    fmt = data.get("format")
    if fmt is None:
        raise FileFormatError(f"{where}: not a splineopt file (no 'format' member; expected {FORMAT!r})")
    if fmt != FORMAT:
        raise FileFormatError(f"{where}: format {fmt!r} is not supported (this version reads {FORMAT!r})")
    got = data.get("kind")
    allowed = (kind,) if kind else (_KIND_JT, _KIND_TRAJ)
    if got not in allowed:
        raise FileFormatError(f"{where}: kind must be {' or '.join(map(repr, allowed))}, got {got!r}")
    return data


def _check_keys(d: dict, where: str, *, required: set, optional: set) -> None:
    missing = sorted(required - d.keys())
    if missing:
        raise FileFormatError(f"{where}: missing field(s) {missing}")
    unknown = sorted(d.keys() - required - optional)
    if unknown:
        raise FileFormatError(f"{where}: unknown field(s) {unknown}")


def _is_int(x: Any) -> bool:
    return isinstance(x, (numbers.Integral, np.integer)) and not isinstance(x, bool)


def _check_int(name: str, x: Any, lo: int | None, hi: int | None) -> int:
    if type(x) is int and (lo is None or x >= lo) and (hi is None or x <= hi):
        return x
    if not _is_int(x):
        raise InputError(f"{name} must be an integer, got {x!r} ({type(x).__name__})")
    x = int(x)
    if (lo is not None and x < lo) or (hi is not None and x > hi):
        raise DomainError(f"{name} must lie in [{lo}, {hi}], got {x}")
    return x


def _str(x: Any, loc: str) -> str:
    if not isinstance(x, str):
        raise FileFormatError(f"{loc} must be a string, got {x!r}")
    return x


def _floats(x: Any, loc: str, *, ndim: int) -> np.ndarray:
    """A JSON number / list / list of lists as a float array of ``ndim`` dimensions, strictly typed."""

    def ok(v: Any, depth: int) -> bool:
        if depth == 0:
            return isinstance(v, (int, float)) and not isinstance(v, bool)
        if depth == 1:
            return type(v) is list and all(type(e) is float or (type(e) is int) for e in v)
        return type(v) is list and all(ok(e, depth - 1) for e in v)

    if not ok(x, ndim):
        kind = "a number" if ndim == 0 else ("a list of numbers" if ndim == 1 else "a list of lists of numbers")
        raise FileFormatError(f"{loc} must be {kind}, got {_short(x)}")
    try:
        arr = np.array(x, dtype=float)
        if arr.ndim == ndim and np.isfinite(arr).all():
            return arr
        return as_float_array(loc, x, ndim=ndim)  # raises with the precise message
    except (ValueError, OverflowError) as exc:  # ragged rows, integers beyond float range, inf
        raise FileFormatError(f"{loc}: {exc}") from exc


def _short(x: Any) -> str:
    r = repr(x)
    return r if len(r) <= 60 else r[:57] + "..."


def _duration_from(x: Any, loc: str, cls: type) -> Duration:
    if not isinstance(x, dict):
        raise FileFormatError(f"{loc} must be an object with sec and nanosec, got {_short(x)}")
    _check_keys(x, loc, required=set(), optional={"sec", "nanosec"})
    try:
        return cls(x.get("sec", 0), x.get("nanosec", 0))
    except InputError as exc:
        raise FileFormatError(f"{loc}: {exc}") from exc


def _jt_from_dict(data: Any, where: str) -> JointTrajectory:
    if not isinstance(data, dict):
        raise FileFormatError(f"{where}: a JointTrajectory must be an object, got {type(data).__name__}")
    _check_keys(data, where, required=set(), optional={"header", "joint_names", "points"})
    hd = data.get("header", {})
    if not isinstance(hd, dict):
        raise FileFormatError(f"{where}: header must be an object, got {_short(hd)}")
    _check_keys(hd, f"{where}: header", required=set(), optional={"stamp", "frame_id"})
    header = Header(_duration_from(hd.get("stamp", {}), f"{where}: header.stamp", Time),
                    _str(hd.get("frame_id", ""), f"{where}: header.frame_id"))
    names = data.get("joint_names", [])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise FileFormatError(f"{where}: joint_names must be a list of strings, got {_short(names)}")
    raw = data.get("points", [])
    if not isinstance(raw, list):
        raise FileFormatError(f"{where}: points must be a list, got {_short(raw)}")
    pts = []
    for k, p in enumerate(raw):
        loc = f"{where}: points[{k}]"
        if not isinstance(p, dict):
            raise FileFormatError(f"{loc} must be an object, got {_short(p)}")
        _check_keys(p, loc, required=set(), optional=set(_FIELDS) | {"time_from_start"})
        vals = [_floats(p.get(f, []), f"{loc}.{f}", ndim=1) for f in _FIELDS]
        for arr in vals:
            arr.setflags(write=False)
        tfs = _duration_from(p.get("time_from_start", {}), f"{loc}.time_from_start", Duration)
        pts.append(_point_unchecked(*vals, tfs))
    try:
        return JointTrajectory(names, pts, header)
    except InputError as exc:
        raise FileFormatError(f"{where}: {exc}") from exc


# -- scene files: implemented in splineopt.scene_file, re-exported here ----------------------------------
from .scene_file import load_scene, save_scene  # noqa: E402, F401
