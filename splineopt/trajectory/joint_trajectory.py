"""The ROS ``trajectory_msgs/JointTrajectory`` layout, and sampling a trajectory into it.

:func:`sample` (public as :func:`splineopt.io.to_joint_trajectory`) samples a :class:`~splineopt.Trajectory`
into a :class:`JointTrajectory`, a plain mirror of the ROS 2 message (``header``, ``joint_names``,
``points`` with ``positions``, ``velocities``, ``accelerations``, ``effort`` and ``time_from_start`` as
``sec`` / ``nanosec``).  :meth:`JointTrajectory.to_dict` gives exactly the message's field layout,
:meth:`JointTrajectory.from_dict` reads it back, :meth:`JointTrajectory.to_ros` builds the real ROS 2
message when ``trajectory_msgs`` can be imported.  Files are written and read by :mod:`splineopt.io`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from .._validation import as_bool, as_float, as_float_array, as_int, check_fields, file_floats, file_str, short_repr
from ..errors import DomainError, FileFormatError, InputError, ROSUnavailableError, ShapeError

__all__ = ["Duration", "Time", "Header", "JointTrajectoryPoint", "JointTrajectory", "sample"]

_NS_PER_S = 1_000_000_000
_INT32 = (-(2**31), 2**31 - 1)
#: the smallest sampling step accepted by :func:`sample`: time_from_start resolves 1 ns
_MIN_DT = 1e-9
#: the most samples :func:`sample` will produce (about 1.7 GB of float64 for 7 joints)
_MAX_SAMPLES = 10_000_000
#: the per-joint fields of a point, in message order
FIELDS = ("positions", "velocities", "accelerations", "effort")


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
        object.__setattr__(self, "sec", as_int(f"{type(self).__name__}.sec", self.sec, lo=_INT32[0], hi=_INT32[1]))
        object.__setattr__(self, "nanosec",
                           as_int(f"{type(self).__name__}.nanosec", self.nanosec, lo=0, hi=_NS_PER_S - 1))

    @classmethod
    def from_nanoseconds(cls, ns: int) -> Duration:
        """The duration of ``ns`` [ns] (an integer)."""
        sec, nanosec = divmod(as_int("ns", ns), _NS_PER_S)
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
        for name in FIELDS:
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
            np.array_equal(getattr(self, f), getattr(other, f)) for f in FIELDS)

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict:
        out: dict[str, Any] = {f: getattr(self, f).tolist() for f in FIELDS}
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
            for f in FIELDS:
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
def sample(traj: Any, joint_names: Any = None, dt: float = 0.01, *,
           include_knots: bool = False, t_start: float | None = None) -> JointTrajectory:
    """Sample a trajectory into the ROS ``JointTrajectory`` layout.

    Parameters
    ----------
    traj : Trajectory
    joint_names : sequence of str or Robot, optional
        One name per joint, or a :class:`splineopt.Robot` (its ``joint_names`` are used).  Default
        ``"joint1"``, ..., ``"joint<dof>"``.
    dt : float
        Sampling step [s], at least 1e-9 (the resolution of ``time_from_start``).
    include_knots : bool
        Also sample at every knot time t_i.
    t_start : float, optional
        Emit only [t_start, t_n] [s] (to replace the rest of a running trajectory): the grid starts at
        ``t_start`` and ``time_from_start`` counts from it (stamp the message with the time that corresponds
        to ``t_start``).  Default t_0.

    Returns
    -------
    JointTrajectory
        Points at t_s, t_s + dt, t_s + 2 dt, ... (the float ``t_s + k * dt``, t_s = ``t_start`` or t_0) below
        t_n, then t_n itself (and, with ``include_knots``, every t_i after t_s), in increasing order.
        ``positions`` [rad], ``velocities`` [rad/s] and ``accelerations`` [rad/s²] are ``traj(t, nu)`` for
        nu = 0, 1, 2 at those times; ``effort`` is empty.  ``time_from_start`` is t - t_s **rounded to the
        nearest nanosecond** (exactly, ties to even), split into ``sec`` and ``nanosec`` in [0, 10⁹).  Where
        two sample times round to the same nanosecond only one is kept: t_n before a knot before a grid
        time.

    Raises
    ------
    InputError
        ``joint_names`` is not a sequence of str.
    ShapeError
        ``joint_names`` does not hold one name per joint.
    NonFiniteError, DomainError
        ``dt`` NaN / inf, below 1e-9 s, or so small that more than 10⁷ samples would be made; ``t_start``
        outside [t_0, t_n].
    """
    names = _joint_names(joint_names, traj.dof)
    dt = as_float("dt", dt)
    if not dt >= _MIN_DT:
        raise DomainError(f"dt must be >= {_MIN_DT:g} s (time_from_start resolves one nanosecond), got {dt!r}")
    as_bool("include_knots", include_knots)
    times = traj.times
    t0, tn = float(times[0]), float(times[-1])
    if t_start is not None:
        ts_ = as_float("t_start", t_start)
        if not t0 <= ts_ <= tn:
            raise DomainError(f"t_start must lie in the trajectory's domain [{t0!r}, {tn!r}] s, got {ts_!r}")
        t0 = ts_
        times = np.concatenate([[t0], times[times > t0]])
    count = math.ceil((tn - t0) / dt) + 2  # one spare: the filter below cuts
    if count > _MAX_SAMPLES:
        raise DomainError(f"dt = {dt!r} s would give about {count} samples over {tn - t0!r} s, more than "
                          f"{_MAX_SAMPLES}; use a larger dt")
    grid = t0 + dt * np.arange(count, dtype=float)
    grid = grid[grid < tn]
    parts = [grid, np.array([tn])]
    prio = [np.zeros(grid.size), np.array([2.0])]
    if include_knots and times.size > 1:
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
    for name, value in zip(FIELDS, (positions, velocities, accelerations, effort)):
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


def _duration_from(x: Any, loc: str, cls: type) -> Duration:
    if not isinstance(x, dict):
        raise FileFormatError(f"{loc} must be an object with sec and nanosec, got {short_repr(x)}")
    check_fields(x, loc, required=set(), optional={"sec", "nanosec"})
    try:
        return cls(x.get("sec", 0), x.get("nanosec", 0))
    except InputError as exc:
        raise FileFormatError(f"{loc}: {exc}") from exc


def _jt_from_dict(data: Any, where: str) -> JointTrajectory:
    if not isinstance(data, dict):
        raise FileFormatError(f"{where}: a JointTrajectory must be an object, got {type(data).__name__}")
    check_fields(data, where, required=set(), optional={"header", "joint_names", "points"})
    hd = data.get("header", {})
    if not isinstance(hd, dict):
        raise FileFormatError(f"{where}: header must be an object, got {short_repr(hd)}")
    check_fields(hd, f"{where}: header", required=set(), optional={"stamp", "frame_id"})
    header = Header(_duration_from(hd.get("stamp", {}), f"{where}: header.stamp", Time),
                    file_str(hd.get("frame_id", ""), f"{where}: header.frame_id"))
    names = data.get("joint_names", [])
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        raise FileFormatError(f"{where}: joint_names must be a list of strings, got {short_repr(names)}")
    raw = data.get("points", [])
    if not isinstance(raw, list):
        raise FileFormatError(f"{where}: points must be a list, got {short_repr(raw)}")
    pts = []
    for k, p in enumerate(raw):
        loc = f"{where}: points[{k}]"
        if not isinstance(p, dict):
            raise FileFormatError(f"{loc} must be an object, got {short_repr(p)}")
        check_fields(p, loc, required=set(), optional=set(FIELDS) | {"time_from_start"})
        vals = [file_floats(p.get(f, []), f"{loc}.{f}", ndim=1) for f in FIELDS]
        for arr in vals:
            arr.setflags(write=False)
        tfs = _duration_from(p.get("time_from_start", {}), f"{loc}.time_from_start", Duration)
        pts.append(_point_unchecked(*vals, tfs))
    try:
        return JointTrajectory(names, pts, header)
    except InputError as exc:
        raise FileFormatError(f"{where}: {exc}") from exc
