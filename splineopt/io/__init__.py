"""Exchange formats: the ROS ``trajectory_msgs/JointTrajectory`` layout, and JSON / CSV files.

* :func:`to_joint_trajectory` samples a :class:`~splineopt.Trajectory` into a :class:`JointTrajectory`, a
  plain mirror of the ROS 2 message (``header``, ``joint_names``, ``points`` with ``positions``,
  ``velocities``, ``accelerations``, ``effort`` and ``time_from_start`` as ``sec`` / ``nanosec``).
  :meth:`JointTrajectory.to_dict` gives exactly the message's field layout, :meth:`JointTrajectory.to_ros`
  builds the real ROS 2 message when ``trajectory_msgs`` can be imported.
* :func:`from_joint_trajectory` goes the other way: a JointTrajectory (this layout, its dict, or a ROS 2
  message) into a Trajectory, joints matched by name, knots reduced within a tolerance
  (:mod:`splineopt.io.ros_import`).
* :func:`load_scene` / :func:`save_scene` read and write scene files (YAML / JSON,
  :mod:`splineopt.geometry.scene_file`).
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

import json
import os
from typing import Any

from .._validation import check_fields
from ..errors import FileFormatError, InputError, ROSUnavailableError
from ..trajectory import Trajectory
from ..trajectory.joint_trajectory import (
    Duration,
    Header,
    JointTrajectory,
    JointTrajectoryPoint,
    Time,
    _jt_from_dict,
)
from ..trajectory.sampling import to_joint_trajectory
from .csv_format import read_csv, write_csv
from .json_format import (
    FORMAT,
    KIND_JT,
    KIND_TRAJ,
    _check_header,
    _reject_constant,
    _write_json,
    trajectory_from_dict,
    trajectory_to_dict,
)
from .ros_import import Reduction, from_joint_trajectory, reduce_knots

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
    "from_joint_trajectory",
    "reduce_knots",
    "Reduction",
    "load_scene",
    "save_scene",
    "trajectory_to_dict",
    "trajectory_from_dict",
    "save",
    "load",
]


def __getattr__(name: str) -> Any:
    """Scene files (:mod:`splineopt.geometry.scene_file`), loaded on first use: they need the geometry."""
    if name in ("load_scene", "save_scene"):
        from ..geometry import scene_file

        return getattr(scene_file, name)
    raise AttributeError(f"module 'splineopt.io' has no attribute {name!r}")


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
            _write_json(path, {"format": FORMAT, "kind": KIND_JT, "msg": obj.to_dict()})
        else:
            write_csv(path, obj)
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
        return read_csv(path)
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh, parse_constant=_reject_constant)
    except (json.JSONDecodeError, UnicodeDecodeError, ValueError) as exc:
        raise FileFormatError(f"{where}: not a valid JSON file ({exc})") from exc
    kind = _check_header(data, where, None)["kind"]
    if kind == KIND_TRAJ:
        return trajectory_from_dict(data, where=where)
    check_fields(data, where, required={"format", "kind", "msg"}, optional=set())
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
