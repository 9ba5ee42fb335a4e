"""Argument checks shared by the public entry points.

Each helper raises an exception of :mod:`splineopt.errors` whose message names the argument and what was
expected.  The real-time paths call the unchecked internals directly.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .errors import (
    DomainError,
    FileFormatError,
    InputError,
    KnotError,
    NonFiniteError,
    ShapeError,
    TimeResolutionError,
)

#: The smallest knot interval accepted, relative to the trajectory duration.  Below it the banded systems
#: lose more than about 8 of their 16 digits (their conditioning grows like the squared ratio of intervals).
MIN_RELATIVE_INTERVAL = 1e-8
#: the fewest float spacings (at the largest |time|) a knot interval must span (see :func:`check_times`)
MIN_STEPS_PER_INTERVAL = 1e6


def as_float_array(name: str, value: Any, *, ndim: int | tuple[int, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float64 array with every entry finite.

    Raises
    ------
    ShapeError
        ``value`` is not numeric or has the wrong number of dimensions.
    NonFiniteError
        ``value`` contains NaN or infinity.
    """
    if np.iscomplexobj(value):
        raise ShapeError(f"{name} must be real-valued, got a complex array (its imaginary part would be lost)")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be a numeric array, got {type(value).__name__}") from exc
    if ndim is not None:
        allowed = (ndim,) if isinstance(ndim, int) else ndim
        if arr.ndim not in allowed:
            want = " or ".join(f"{d}-D" for d in allowed)
            raise ShapeError(f"{name} must be {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))
        where = tuple(int(x) for x in bad[0]) if bad.size else ()
        raise NonFiniteError(f"{name} must be finite (no NaN or inf); first bad entry at index {where}")
    return arr


def as_float(name: str, value: Any, *, minimum: float | None = None, allow_equal: bool = True) -> float:
    """Return ``value`` as a finite float, optionally bounded below."""
    if type(value) is float and -math.inf < value < math.inf and (
            minimum is None or value > minimum or (allow_equal and value == minimum)):
        return value  # the common case, decided as below without the checks of other types
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InputError(f"{name} must be a real number, got {type(value).__name__}") from exc
        if arr.shape != ():
            raise ShapeError(f"{name} must be a scalar, got shape {arr.shape}")
        value = float(arr)
    x = float(value)
    if not np.isfinite(x):
        raise NonFiniteError(f"{name} must be finite, got {x}")
    if minimum is not None and (x < minimum or (not allow_equal and x == minimum)):
        rel = ">=" if allow_equal else ">"
        raise DomainError(f"{name} must be {rel} {minimum}, got {x}")
    return x


def as_bool(name: str, value: Any) -> bool:
    """Return ``value`` (a bool or a numpy bool) as a bool; anything else is an InputError naming ``name``."""
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} must be a bool (True or False), got {value!r}")
    return bool(value)


def is_integer(value: Any) -> bool:
    """True for Python and numpy integers, False for bool and everything else."""
    if type(value) is int:
        return True
    return isinstance(value, (numbers.Integral, np.integer)) and not isinstance(value, bool)


def as_int(name: str, value: Any, *, lo: int | None = None, hi: int | None = None, what: str = "an integer") -> int:
    """Return ``value`` as an int in ``lo..hi`` (either end optional).

    Raises :class:`~splineopt.errors.InputError` naming ``name`` for a non-integer (bool included) and
    :class:`~splineopt.errors.DomainError` for one out of range.  The one integer validator of the package.
    """
    if type(value) is int and (lo is None or value >= lo) and (hi is None or value <= hi):
        return value
    if not is_integer(value):
        raise InputError(f"{name} must be {what}, got {value!r} ({type(value).__name__})")
    v = int(value)
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        if hi is None:
            expected = f">= {lo}"
        elif lo is None:
            expected = f"<= {hi}"
        else:
            expected = f"in {lo}..{hi}"
        raise DomainError(f"{name} must be {expected}, got {v}")
    return v


def as_index(name: str, value: Any, n: int) -> int:
    """Return ``value`` as an integer knot index in ``0..n`` (inclusive)."""
    if type(value) is int and 0 <= value <= n:
        return value
    if not is_integer(value):
        raise InputError(f"{name} must be an integer knot index, got {value!r} ({type(value).__name__})")
    i = int(value)
    if not 0 <= i <= n:
        raise DomainError(f"{name} must be a knot index in 0..{n}, got {i}")
    return i


def check_times(times: Any, *, min_knots: int, engine: str) -> np.ndarray:
    """Validate knot times: 1-D, finite, strictly increasing, intervals above the documented minimum.

    Every interval must also span at least ``MIN_STEPS_PER_INTERVAL`` float spacings at the largest |t|
    (:class:`~splineopt.errors.TimeResolutionError` otherwise), so that each interval holds at least a
    million representable instants: sampling, a collision sweep's steps and the local times ``t − t_k`` of
    the evaluation then resolve an interval to 1e-6 of its length, whatever the absolute time.  (Near
    t = 1e14 s the spacing is 1/64 s, so intervals must be at least 15 625 s long; subtract times[0].)
    """
    t = as_float_array("times", times, ndim=1)
    if t.size < min_knots:
        raise KnotError(
            f"times must hold at least {min_knots} knots for engine {engine!r}, got {t.size}"
        )
    h = np.diff(t)
    if np.any(h <= 0):
        k = int(np.argmax(h <= 0))
        kind = "duplicated" if h[k] == 0 else "decreasing"
        raise KnotError(
            f"times must be strictly increasing; times[{k}] = {t[k]!r} and times[{k + 1}] = {t[k + 1]!r} "
            f"are {kind}"
        )
    span = t[-1] - t[0]
    hmin = float(h.min())
    if hmin < MIN_RELATIVE_INTERVAL * span:
        k = int(np.argmin(h))
        raise KnotError(
            f"times has an interval of {hmin:.3g} s between knots {k} and {k + 1}, below the minimum "
            f"{MIN_RELATIVE_INTERVAL:g} x duration = {MIN_RELATIVE_INTERVAL * span:.3g} s"
        )
    tmax = max(abs(float(t[0])), abs(float(t[-1])))
    spacing = math.ulp(tmax)
    if hmin < MIN_STEPS_PER_INTERVAL * spacing:
        k = int(np.argmin(h))
        raise TimeResolutionError(
            f"times: knot spacing {hmin:.3g} s (between knots {k} and {k + 1}) is below "
            f"{MIN_STEPS_PER_INTERVAL:.0e} x the float spacing {spacing:.3g} s at t = {tmax:.3g} s; shift the "
            f"times towards 0 (e.g. subtract times[0]) or use longer intervals"
        )
    return t


def check_positions(positions: Any, n_knots: int) -> tuple[np.ndarray, bool]:
    """Validate positions of shape (n+1,) or (n+1, dof); return them 2-D (possibly a view of the input: copy
    before keeping them) and whether the input was 1-D."""
    q = as_float_array("positions", positions, ndim=(1, 2))
    scalar = q.ndim == 1
    if scalar:
        q = q[:, None]
    if q.shape[0] != n_knots:
        raise ShapeError(
            f"positions must have one row per knot: times has shape ({n_knots},), "
            f"positions has shape {np.shape(positions)}"
        )
    if q.shape[1] < 1:
        raise ShapeError(f"positions must have at least one joint column, got shape {q.shape}")
    return q, scalar


def check_vector(name: str, value: Any, dof: int, default: float = 0.0) -> np.ndarray:
    """Validate a per-joint vector of length ``dof`` (a scalar is accepted when ``dof == 1``)."""
    if value is None:
        return np.full(dof, default)
    v = as_float_array(name, value, ndim=(0, 1))
    if v.ndim == 0:
        if dof != 1:
            raise ShapeError(f"{name} must have shape ({dof},), one entry per joint, got a scalar")
        v = v[None]
    if v.shape != (dof,):
        raise ShapeError(f"{name} must have shape ({dof},), one entry per joint, got shape {v.shape}")
    return v.copy()


def check_nu(nu: Any, max_nu: int = 3) -> int:
    """Validate a derivative order."""
    if not is_integer(nu):
        raise InputError(f"nu must be an integer derivative order in 0..{max_nu}, got {nu!r}")
    nu = int(nu)
    if not 0 <= nu <= max_nu:
        raise DomainError(f"nu must be a derivative order in 0..{max_nu}, got {nu}")
    return nu


# -- members of files read back (JSON objects, CSV cells) -----------------------------------------------
def check_fields(d: dict, where: str, *, required: set, optional: set) -> None:
    """Raise FileFormatError naming ``where`` for missing or unknown members of ``d``."""
    missing = sorted(required - d.keys())
    if missing:
        raise FileFormatError(f"{where}: missing field(s) {missing}")
    unknown = sorted(d.keys() - required - optional)
    if unknown:
        raise FileFormatError(f"{where}: unknown field(s) {unknown}")


def file_str(x: Any, loc: str) -> str:
    """``x`` if it is a string (read from a file), else FileFormatError naming ``loc``."""
    if not isinstance(x, str):
        raise FileFormatError(f"{loc} must be a string, got {x!r}")
    return x


def file_floats(x: Any, loc: str, *, ndim: int) -> np.ndarray:
    """A JSON number / list / list of lists as a float array of ``ndim`` dimensions, strictly typed."""

    def ok(v: Any, depth: int) -> bool:
        if depth == 0:
            return isinstance(v, (int, float)) and not isinstance(v, bool)
        if depth == 1:
            return type(v) is list and all(type(e) is float or (type(e) is int) for e in v)
        return type(v) is list and all(ok(e, depth - 1) for e in v)

    if not ok(x, ndim):
        kind = "a number" if ndim == 0 else ("a list of numbers" if ndim == 1 else "a list of lists of numbers")
        raise FileFormatError(f"{loc} must be {kind}, got {short_repr(x)}")
    try:
        arr = np.array(x, dtype=float)
        if arr.ndim == ndim and np.isfinite(arr).all():
            return arr
        return as_float_array(loc, x, ndim=ndim)  # raises with the precise message
    except (ValueError, OverflowError) as exc:  # ragged rows, integers beyond float range, inf
        raise FileFormatError(f"{loc}: {exc}") from exc


def short_repr(x: Any) -> str:
    """repr(x), cut to 60 characters."""
    r = repr(x)
    return r if len(r) <= 60 else r[:57] + "..."
