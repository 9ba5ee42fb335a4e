"""JSON files: a :class:`~splineopt.io.JointTrajectory` as its message layout, a
:class:`~splineopt.Trajectory` as its plan inputs and modification history (re-planned and replayed on
reading, which gives a bit-identical trajectory)."""

from __future__ import annotations

import json
import os
from typing import Any

import numpy as np

from .._validation import check_fields, file_floats, file_str, is_integer
from ..errors import FileFormatError, InputError
from ..trajectory import Trajectory, plan

__all__ = ["FORMAT", "trajectory_to_dict", "trajectory_from_dict"]

#: the version tag of the JSON files this package writes and reads
FORMAT = "splineopt/1"
KIND_JT = "trajectory_msgs/JointTrajectory"
KIND_TRAJ = "splineopt/Trajectory"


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
        "kind": KIND_TRAJ,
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
    d = _check_header(data, where, KIND_TRAJ)
    check_fields(d, where, required={"engine", "times", "positions", "v0", "vn", "modifications"},
                optional={"format", "kind"})
    engine = file_str(d["engine"], f"{where}: engine")
    times = file_floats(d["times"], f"{where}: times", ndim=1)
    positions = file_floats(d["positions"], f"{where}: positions", ndim=2)
    v0 = file_floats(d["v0"], f"{where}: v0", ndim=1)
    vn = file_floats(d["vn"], f"{where}: vn", ndim=1)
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
        check_fields(rec, loc, required={"knots", "displacements", "method"},
                    optional={"criterion", "window", "t_now", "changed_span"})
        knots = rec["knots"]
        if not isinstance(knots, list) or not knots or not all(is_integer(k) for k in knots):
            raise FileFormatError(f"{loc}.knots must be a non-empty list of integers, got {knots!r}")
        disp = file_floats(rec["displacements"], f"{loc}.displacements", ndim=2)
        method = file_str(rec["method"], f"{loc}.method")
        criterion = file_str(rec.get("criterion", "S"), f"{loc}.criterion")
        window = rec.get("window", 2)
        if not is_integer(window):
            raise FileFormatError(f"{loc}.window must be an integer, got {window!r}")
        t_now = rec.get("t_now")
        if t_now is not None:
            t_now = float(file_floats(t_now, f"{loc}.t_now", ndim=0))
        try:
            traj = traj.modify(list(knots), disp, method=method, criterion=criterion, window=window,
                               t_now=t_now)
        except InputError as exc:
            raise FileFormatError(f"{loc} cannot be replayed: {exc}") from exc
        if "changed_span" in rec:
            span = file_floats(rec["changed_span"], f"{loc}.changed_span", ndim=1)
            if span.shape != (2,) or (float(span[0]), float(span[1])) != tuple(traj.changed_span):
                raise FileFormatError(
                    f"{loc}: replaying gives changed_span {traj.changed_span}, the file records "
                    f"{span.tolist()} (the file was edited or written by an incompatible version)")
    return traj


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
    allowed = (kind,) if kind else (KIND_JT, KIND_TRAJ)
    if got not in allowed:
        raise FileFormatError(f"{where}: kind must be {' or '.join(map(repr, allowed))}, got {got!r}")
    return data
