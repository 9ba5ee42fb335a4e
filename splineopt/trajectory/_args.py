"""The arguments of :meth:`Trajectory.modify` and :meth:`Trajectory.correction`, validated at the public
boundary, and the record of one modification."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

from .._validation import as_float, as_float_array, as_index, is_integer
from ..errors import DomainError, InputError, MethodError, ShapeError
from ..modify import CRITERIA

__all__ = ["ModificationRecord", "check_knots", "check_displacements", "check_method", "check_common",
           "check_not_past"]


class ModificationRecord(NamedTuple):
    """One entry of :attr:`Trajectory.modifications` (immutable)."""

    knots: tuple[int, ...]
    displacements: np.ndarray  # (len(knots), dof) [rad]
    method: str
    changed_span: tuple[float, float]
    criterion: str = "S"
    window: int = 2
    t_now: float | None = None


def check_knots(n: int, i: Any) -> list[int]:
    """Knot index or indices ``i`` (0..n) as a list of distinct ints."""
    if type(i) is int and 0 <= i <= n:
        return [i]
    if type(i) is list and i and all(type(k) is int and 0 <= k <= n for k in i) and len(set(i)) == len(i):
        return list(i)  # distinct ints in range (the planner's knot sets)
    items = [i] if is_integer(i) else i
    if isinstance(items, np.ndarray):
        items = items.tolist()
    if not isinstance(items, Sequence) or isinstance(items, str) or len(items) == 0:
        raise InputError(f"i must be a knot index or a non-empty sequence of them, got {i!r}")
    out = []
    for k in items:
        if not is_integer(k):
            raise InputError(f"i must hold integer knot indices, got {k!r} ({type(k).__name__})")
        out.append(as_index("i", k, n))
    if len(set(out)) != len(out):
        raise InputError(f"i must not repeat a knot, got {out}")
    return out


def check_displacements(dof: int, knots: list[int], m: Any) -> np.ndarray:
    """Displacements ``m`` as a new (len(knots), dof) float array [rad]."""
    if (type(m) is np.ndarray and m.dtype.char == "d" and m.shape == (dof,) and len(knots) == 1
            and math.isfinite(m.dot(m))):
        return m.reshape(1, -1).copy()
    if (type(m) is np.ndarray and m.dtype.char == "d" and m.shape == (len(knots), dof)
            and math.isfinite(float(np.dot(m.ravel(), m.ravel())))):
        return m.copy()
    arr = as_float_array("m", m, ndim=(0, 1, 2))
    if arr.ndim == 0 and dof == 1:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1 and arr.shape == (dof,):
        arr = np.broadcast_to(arr, (len(knots), dof)) if len(knots) == 1 else arr
        if len(knots) > 1:
            raise ShapeError(f"m must have shape ({len(knots)}, {dof}) for {len(knots)} knots, got {arr.shape}")
        arr = arr.reshape(1, dof)
    if arr.shape != (len(knots), dof):
        want = f"({dof},)" if len(knots) == 1 else f"({len(knots)}, {dof})"
        raise ShapeError(f"m must have shape {want} (one displacement per joint [rad]), got {np.shape(m)}")
    return np.array(arr, dtype=float)


def check_method(engine: str, valid: tuple[str, ...], method: str | None) -> str:
    """``method`` if it is one of ``valid`` (the engine's methods), ``valid[0]`` for None."""
    if method is None:
        return valid[0]
    if method not in valid:
        raise MethodError(f"method must be one of {', '.join(map(repr, valid))} for engine "
                          f"{engine!r}; got {method!r}")
    return method


def check_common(times: np.ndarray, criterion: str, window: Any, t_now: Any) -> tuple[int, float | None]:
    """The criterion, ``window`` (int >= 1) and ``t_now`` (None or a time in [t_0, t_n] [s])."""
    if criterion not in CRITERIA:
        raise MethodError(f"criterion must be one of {', '.join(map(repr, CRITERIA))}; got {criterion!r}")
    if type(window) is not int or window < 1:
        if not is_integer(window) or window < 1:
            raise InputError(f"window must be an integer >= 1 (control points each side), got {window!r}")
        window = int(window)
    if t_now is not None:
        t_now = as_float("t_now", t_now)
        if not times[0] <= t_now <= times[-1]:
            raise DomainError(f"t_now must lie in [{times[0]!r}, {times[-1]!r}] s, got {t_now!r}")
    return window, t_now


def check_not_past(times: np.ndarray, knots: list[int], t_now: float | None) -> None:
    """Refuse knots at or before ``t_now``: the robot has passed them."""
    if t_now is None:
        return
    for k in knots:
        if times[k] <= t_now:
            raise DomainError(f"knot {k} at t = {times[k]!r} s is not after t_now = {t_now!r} s: the "
                              "robot has already passed it")


