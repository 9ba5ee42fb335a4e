"""CSV files of a :class:`~splineopt.io.JointTrajectory`: header
``time_from_start,<name>.pos...,<name>.vel...,<name>.acc...`` (``<name>.eff`` too when the points carry
efforts); ``time_from_start`` as an exact decimal number of seconds with nine fractional digits."""

from __future__ import annotations

import csv
import logging
import math
import os
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation, localcontext
from typing import Any

from ..errors import FileFormatError, InputError
from ..trajectory.joint_trajectory import (
    _INT32,
    _NS_PER_S,
    FIELDS,
    Duration,
    Header,
    JointTrajectory,
    JointTrajectoryPoint,
)

__all__ = ["write_csv", "read_csv"]

logger = logging.getLogger(__name__)

_CSV_SUFFIX = {"positions": "pos", "velocities": "vel", "accelerations": "acc", "effort": "eff"}


def write_csv(path: Any, jt: JointTrajectory) -> None:
    if jt.header != Header():
        logger.warning("%s: CSV has no place for the message header (frame_id %r, stamp %s); it is dropped",
                       os.fspath(path), jt.header.frame_id, jt.header.stamp)
    if not jt.points:
        fields = ["positions"]  # a header naming the joints, no rows
    else:
        fields = [f for f in FIELDS if getattr(jt, f).shape[1] > 0]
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


def read_csv(path: Any) -> JointTrajectory:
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
            if any(FIELDS.index(f) < FIELDS.index(g) for g in groups):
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
