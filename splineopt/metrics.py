"""Quality measures of a trajectory and of a modification (math.md §5).

Every measure works on a :class:`~splineopt.Trajectory` of any engine through its public evaluation
``traj(t, nu)`` only, vectorised over all pieces at once:

* **overshoot** of segment k = max(max y − max(q_k, q_{k+1}), min(q_k, q_{k+1}) − min y, 0), against the
  intended waypoints (after a modification: the new ones);
* **max |v|, |a|, |jerk|** over the closed pieces: each piece [t_k, t_{k+1}] is sampled including both of its
  ends, the right end one ulp inside the piece so that one-sided values at the knots (the jerk of a C² cubic
  jumps there) count;
* **dev** = max over the untouched knots k of |y(t_k) − q_k|;
* **∫ jerk² dt**, per piece by Gauss–Legendre quadrature whose order is doubled until two orders agree (a
  cubic piece has constant jerk and is exact at once, a quintic one at 3 points, a trigonometric one — a
  finite Fourier sum — converges super-exponentially);
* the **changed span** and the number of segments (and B-spline control points) a modification touched.

Angles are in [rad] and times in [s]; :meth:`TrajectoryMetrics.as_row` converts to degrees for tables.
"""

from __future__ import annotations

import csv
import math
import numbers
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ._validation import as_float, as_float_array, as_index
from .errors import DomainError, InputError, KnotError, ShapeError
from .trajectory import Trajectory

__all__ = [
    "DEFAULT_SAMPLES",
    "TrajectoryMetrics",
    "piece_extrema",
    "overshoot",
    "max_abs",
    "knot_deviation",
    "jerk_squared_per_segment",
    "jerk_squared_integral",
    "segments_in_span",
    "changed_segments",
    "control_points_moved",
    "compute_metrics",
    "metrics_table",
    "write_csv",
]

#: samples per closed piece for the extrema (before the parabolic refinement per piece and joint)
DEFAULT_SAMPLES = 32

#: parabolic refinement steps after the sampling, and the factor by which each step shrinks the spacing
REFINE_STEPS = 3
REFINE_SHRINK = 8.0

#: overshoot and dev smaller than this times (1 + max |q|) [rad] are rounding of the waypoints and count
#: as 0 (a spline evaluated at its own knot reproduces q_k only to a few ulps)
ROUNDING_RTOL = 1e-12

#: a piece counts as changed when y, y' or y'' moved by more than this times (1 + max |reference value|)
CHANGE_RTOL = 1e-12

#: relative agreement of two successive Gauss–Legendre orders at which ∫ jerk² of a piece is accepted
QUAD_RTOL = 1e-13

#: Gauss–Legendre orders tried for ∫ jerk²: 4, 8, ..., QUAD_MAX_POINTS
QUAD_MAX_POINTS = 256

#: bound on the points evaluated in one batch (keeps temporaries near 2**18 * dof floats)
_BATCH_POINTS = 1 << 18


# -- argument checks ------------------------------------------------------------------------------------
def _check_traj(traj: Any, name: str = "traj") -> Trajectory:
    if not isinstance(traj, Trajectory):
        raise InputError(f"{name} must be a splineopt.Trajectory, got {type(traj).__name__}")
    return traj


def _check_samples(samples: Any) -> int:
    if isinstance(samples, bool) or not isinstance(samples, (numbers.Integral, np.integer)) or samples < 3:
        raise InputError(f"samples_per_segment must be an integer >= 3, got {samples!r}")
    return int(samples)


def _check_nu(nu: Any) -> int:
    if isinstance(nu, bool) or not isinstance(nu, (numbers.Integral, np.integer)) or not 0 <= nu <= 3:
        raise InputError(f"nu must be a derivative order in 0..3, got {nu!r}")
    return int(nu)


def _check_waypoints(traj: Trajectory, waypoints: Any) -> np.ndarray:
    if waypoints is None:
        return np.asarray(traj.positions)
    q = as_float_array("waypoints", waypoints, ndim=(1, 2))
    if q.ndim == 1 and traj.dof == 1:
        q = q[:, None]
    want = (traj.times.shape[0], traj.dof)
    if q.shape != want:
        raise ShapeError(f"waypoints must have shape {want} (one row per knot [rad]), "
                         f"got {np.shape(waypoints)}")
    return q


def _check_span(traj: Trajectory, span: Any) -> tuple[float, float]:
    try:
        ta, tb = span
    except (TypeError, ValueError) as exc:
        raise InputError(f"span must be a pair (t_start, t_end) [s], got {span!r}") from exc
    ta, tb = as_float("span[0]", ta), as_float("span[1]", tb)
    if not ta < tb:
        raise DomainError(f"span must satisfy t_start < t_end, got ({ta!r}, {tb!r})")
    return ta, tb


def _check_same_knots(traj: Trajectory, reference: Any) -> Trajectory:
    reference = _check_traj(reference, "reference")
    if reference.times.shape != traj.times.shape or not np.array_equal(reference.times, traj.times):
        raise KnotError("reference must have the same knot times as traj")
    if reference.dof != traj.dof:
        raise ShapeError(f"reference must have dof = {traj.dof} like traj, got {reference.dof}")
    return reference


# -- sampling of the closed pieces ---------------------------------------------------------------------
def _piece_grid(traj: Trajectory, segs: np.ndarray, samples: int) -> tuple[np.ndarray, np.ndarray]:
    """Sample times (len(segs), samples) [s] on the closed pieces, right end one ulp inside, and the steps."""
    a = traj.times[segs]
    b = traj.times[segs + 1]
    step = (b - a) / (samples - 1)
    grid = a[:, None] + step[:, None] * np.arange(samples)
    grid[:, -1] = np.nextafter(b, a)  # the piece's own one-sided value at t_{k+1}
    return grid, step


def _refine_max(traj: Trajectory, nu: int, grid: np.ndarray, step: np.ndarray, vals: np.ndarray,
                sign: float) -> np.ndarray:
    """Max over each piece of sign * y^(nu), per joint: the best sample refined by parabolic steps.

    The first step fits a parabola through the best sample and its neighbours (the first or last three
    samples when the best one is an end); each further step refits on a spacing ``REFINE_SHRINK`` times
    smaller around the previous vertex.  Exact where the quantity is at most quadratic (a cubic's velocity).
    """
    f = sign * vals  # (K, S, dof)
    K, S, dof = f.shape
    rows = np.arange(K)[:, None]
    cols = np.arange(dof)[None, :]
    diag = np.arange(dof)
    idx = np.argmax(f, axis=1)  # (K, dof)
    best = f[rows, idx, cols]
    lo = grid[:, :1]
    hi = grid[:, -1:]

    def at(times: np.ndarray) -> np.ndarray:  # sign * y^(nu)_j at times[k, j], shape (K, dof)
        v = traj(times.ravel(), nu).reshape(K, dof, dof)
        return sign * v[:, diag, diag]

    c = np.clip(idx, 1, S - 2)
    tc = grid[rows, c]
    fm, f0, fp = f[rows, c - 1, cols], f[rows, c, cols], f[rows, c + 1, cols]
    d = np.broadcast_to(step[:, None], (K, dof)).copy()
    for it in range(REFINE_STEPS):
        if it:
            d /= REFINE_SHRINK
            tc = np.clip(tc, lo + d, hi - d)
            fm, f0, fp = at(tc - d), at(tc), at(tc + d)
        curv = fm - 2.0 * f0 + fp
        with np.errstate(divide="ignore", invalid="ignore"):
            shift = np.where(curv < 0, 0.5 * (fm - fp) / np.where(curv < 0, curv, -1.0), 0.0)
        tc = np.clip(tc + np.clip(shift, -1.0, 1.0) * d, lo, hi)
        best = np.maximum(best, at(tc))
    return best


def piece_extrema(traj: Trajectory, nu: int = 0, *,
                  samples_per_segment: int = DEFAULT_SAMPLES) -> tuple[np.ndarray, np.ndarray]:
    """Maximum and minimum of the nu-th derivative on every closed piece.

    Parameters
    ----------
    traj : Trajectory
    nu : int
        Derivative order 0..3 (position [rad], velocity [rad/s], acceleration [rad/s²], jerk [rad/s³]).
    samples_per_segment : int
        Samples per piece, both ends included (the right end one ulp inside the piece, so one-sided values at
        the knots count); the best sample is then refined by ``REFINE_STEPS`` parabolic steps (exact for a
        quantity that is at most quadratic on the piece).

    Returns
    -------
    hi, lo : ndarray, shape (n, dof)
        Per piece and joint, the largest and the smallest value found.
    """
    traj = _check_traj(traj)
    nu = _check_nu(nu)
    samples = _check_samples(samples_per_segment)
    n, dof = traj.n_segments, traj.dof
    hi = np.empty((n, dof))
    lo = np.empty((n, dof))
    chunk = max(1, _BATCH_POINTS // samples)
    for s0 in range(0, n, chunk):
        segs = np.arange(s0, min(s0 + chunk, n))
        grid, step = _piece_grid(traj, segs, samples)
        vals = traj(grid.ravel(), nu).reshape(segs.size, samples, dof)
        hi[segs] = _refine_max(traj, nu, grid, step, vals, 1.0)
        lo[segs] = -_refine_max(traj, nu, grid, step, vals, -1.0)
    return hi, lo


def _rounding(q: np.ndarray) -> float:
    return ROUNDING_RTOL * (1.0 + float(np.max(np.abs(q))))


def overshoot(traj: Trajectory, waypoints: Any = None, *,
              samples_per_segment: int = DEFAULT_SAMPLES) -> np.ndarray:
    """Overshoot of every segment against the waypoints (math.md §5), shape (n, dof) [rad].

    overshoot_k = max(max y − max(q_k, q_{k+1}), min(q_k, q_{k+1}) − min y, 0) over the closed piece k.

    Parameters
    ----------
    waypoints : array_like, shape (n+1, dof), optional
        The intended positions [rad]; default ``traj.positions`` (for a B-spline correction pass the new
        waypoints, since its positions also show the effect on the neighbouring knots).
    """
    traj = _check_traj(traj)
    q = _check_waypoints(traj, waypoints)
    hi, lo = piece_extrema(traj, 0, samples_per_segment=samples_per_segment)
    top = np.maximum(q[:-1], q[1:])
    bottom = np.minimum(q[:-1], q[1:])
    out = np.maximum(np.maximum(hi - top, bottom - lo), 0.0)
    out[out <= _rounding(q)] = 0.0
    return out


def segments_in_span(traj: Trajectory, span: Any) -> np.ndarray:
    """Indices of the segments [t_k, t_{k+1}] that overlap the open interval ``span`` = (t_a, t_b) [s]."""
    traj = _check_traj(traj)
    ta, tb = _check_span(traj, span)
    t = traj.times
    return np.flatnonzero((t[:-1] < tb) & (t[1:] > ta))


def max_abs(traj: Trajectory, nu: int, *, span: Any = None,
            samples_per_segment: int = DEFAULT_SAMPLES) -> np.ndarray:
    """max |y^(nu)| per joint over the closed pieces, shape (dof,) ([rad/s^nu]).

    Parameters
    ----------
    nu : int
        1 velocity, 2 acceleration, 3 jerk (0: position).
    span : (float, float), optional
        Only the pieces overlapping this open interval [s] (e.g. a modification's ``changed_span``).
    """
    hi, lo = piece_extrema(traj, nu, samples_per_segment=samples_per_segment)
    per = np.maximum(np.abs(hi), np.abs(lo))
    if span is not None:
        segs = segments_in_span(traj, span)
        if segs.size == 0:
            return np.zeros(traj.dof)
        per = per[segs]
    return per.max(axis=0)


def _check_modified(traj: Trajectory, modified: Iterable[Any]) -> list[int]:
    try:
        items = list(modified)
    except TypeError as exc:
        raise InputError(f"modified must be an iterable of knot indices, got {modified!r}") from exc
    return [as_index("modified", k, traj.n_segments) for k in items]


def knot_deviation(traj: Trajectory, waypoints: Any, modified: Iterable[int] = ()) -> np.ndarray:
    """dev per joint = max over the untouched knots k of |y(t_k) − q_k| (math.md §5), shape (dof,) [rad].

    Parameters
    ----------
    waypoints : array_like, shape (n+1, dof)
        The intended positions [rad] (after a modification: the new ones).
    modified : iterable of int
        Knots that were modified; they are left out.  Deviations within rounding of the waypoints are 0.
    """
    traj = _check_traj(traj)
    q = _check_waypoints(traj, waypoints)
    keep = np.ones(traj.times.shape[0], dtype=bool)
    keep[_check_modified(traj, modified)] = False
    if not keep.any():
        return np.zeros(traj.dof)
    err = np.abs(traj(traj.times[keep]) - q[keep]).max(axis=0)
    err[err <= _rounding(q)] = 0.0
    return err


# -- ∫ jerk² by Gauss–Legendre quadrature ---------------------------------------------------------------
@lru_cache(maxsize=16)
def _gauss_legendre(points: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(points)
    x.setflags(write=False)
    w.setflags(write=False)
    return x, w


def _gl_jerk2(traj: Trajectory, segs: np.ndarray, points: int) -> np.ndarray:
    """Gauss–Legendre rule with ``points`` nodes for ∫ jerk² on each piece in segs, shape (len, dof)."""
    x, w = _gauss_legendre(points)
    out = np.empty((segs.size, traj.dof))
    chunk = max(1, _BATCH_POINTS // points)
    for s0 in range(0, segs.size, chunk):
        sl = segs[s0 : s0 + chunk]
        a, b = traj.times[sl], traj.times[sl + 1]
        half = 0.5 * (b - a)
        nodes = (0.5 * (a + b))[:, None] + half[:, None] * x  # interior points: each lies in its own piece
        jerk = traj(nodes.ravel(), 3).reshape(sl.size, points, traj.dof)
        out[s0 : s0 + sl.size] = half[:, None] * np.einsum("p,kpd->kd", w, jerk * jerk)
    return out


def jerk_squared_per_segment(traj: Trajectory) -> np.ndarray:
    """∫ (y''')² dt over every piece, shape (n, dof) [rad²/s⁵].

    Gauss–Legendre quadrature per piece, starting at 4 nodes (exact for pieces up to degree 5, i.e. cubic
    and quintic ones) and doubling the order on the pieces where two successive orders differ by more than
    ``QUAD_RTOL`` relative (trigonometric pieces, whose jerk is a finite Fourier sum).
    """
    traj = _check_traj(traj)
    n, dof = traj.n_segments, traj.dof
    result = np.empty((n, dof))
    active = np.arange(n)
    points = 4
    prev = _gl_jerk2(traj, active, points)
    while active.size:
        if 2 * points > QUAD_MAX_POINTS:
            raise InputError(  # pragma: no cover - a smooth spline piece never needs this many
                f"∫ jerk² did not converge with {points} Gauss–Legendre points on {active.size} pieces")
        points *= 2
        cur = _gl_jerk2(traj, active, points)
        err = np.abs(cur - prev).max(axis=1)
        ok = err <= QUAD_RTOL * np.abs(cur).max(axis=1)
        result[active[ok]] = cur[ok]
        active, prev = active[~ok], cur[~ok]
    return result


def jerk_squared_integral(traj: Trajectory, *, span: Any = None) -> np.ndarray:
    """∫ (y''')² dt per joint over the trajectory (or the pieces overlapping ``span``), shape (dof,)
    [rad²/s⁵]."""
    per = jerk_squared_per_segment(traj)
    if span is not None:
        per = per[segments_in_span(traj, span)]
    return per.sum(axis=0)


# -- what a modification changed ------------------------------------------------------------------------
def changed_segments(traj: Trajectory, reference: Trajectory, *,
                     samples_per_segment: int = DEFAULT_SAMPLES) -> np.ndarray:
    """Indices of the pieces on which ``traj`` differs from ``reference`` (measured, not claimed).

    A piece counts as changed when y, y' or y'' at one of its samples moved by more than ``CHANGE_RTOL`` times
    (1 + the largest |value| of that derivative in the reference).
    """
    traj = _check_traj(traj)
    reference = _check_same_knots(traj, reference)
    samples = _check_samples(samples_per_segment)
    n = traj.n_segments
    changed = np.zeros(n, dtype=bool)
    chunk = max(1, _BATCH_POINTS // samples)
    for s0 in range(0, n, chunk):
        segs = np.arange(s0, min(s0 + chunk, n))
        grid, _ = _piece_grid(traj, segs, samples)
        ts = grid.ravel()
        for nu in range(3):
            ref = reference(ts, nu)
            diff = np.abs(traj(ts, nu) - ref).reshape(segs.size, -1).max(axis=1)
            changed[segs] |= diff > CHANGE_RTOL * (1.0 + float(np.max(np.abs(ref))))
    return np.flatnonzero(changed)


def control_points_moved(traj: Trajectory, reference: Trajectory) -> int:
    """How many B-spline control points differ between ``traj`` and ``reference`` (bspline engine only)."""
    traj = _check_traj(traj)
    reference = _check_same_knots(traj, reference)
    return int(np.count_nonzero(np.any(traj.control_points != reference.control_points, axis=1)))


# -- everything at once -------------------------------------------------------------------------------
_DEG = 180.0 / math.pi


@dataclass(frozen=True)
class TrajectoryMetrics:
    """The math.md §5 measures of one trajectory (angles [rad], times [s]).

    Attributes
    ----------
    overshoot : ndarray, shape (n, dof)
        Overshoot of every segment against the intended waypoints [rad].
    max_velocity, max_acceleration, max_jerk : ndarray, shape (dof,)
        max |v| [rad/s], |a| [rad/s²], |jerk| [rad/s³] over the whole trajectory.
    span_max_velocity, span_max_acceleration, span_max_jerk : ndarray, shape (dof,), or None
        The same on the pieces overlapping ``changed_span`` (None without one).
    deviation : ndarray, shape (dof,)
        dev: max over the untouched knots of |y(t_k) − q_k| [rad].
    jerk_integral : ndarray, shape (dof,)
        ∫ jerk² dt over the whole trajectory [rad²/s⁵].
    changed_span : tuple of float or None
        The open interval [s] the library says the modification changed (``traj.changed_span``).
    measured_span : tuple of float or None
        The union of the pieces that really differ from the reference [s] (None without a reference, or
        when nothing changed).
    segments_touched : int or None
        Pieces that differ from the reference (or, without one, that overlap ``changed_span``).
    control_points_moved : int or None
        B-spline control points that differ from the reference (bspline engine with a reference only).
    """

    overshoot: np.ndarray
    max_velocity: np.ndarray
    max_acceleration: np.ndarray
    max_jerk: np.ndarray
    span_max_velocity: np.ndarray | None
    span_max_acceleration: np.ndarray | None
    span_max_jerk: np.ndarray | None
    deviation: np.ndarray
    jerk_integral: np.ndarray
    changed_span: tuple[float, float] | None
    measured_span: tuple[float, float] | None
    segments_touched: int | None
    control_points_moved: int | None

    def as_row(self, label: str, *, angle_unit: str = "rad", **extra: Any) -> dict[str, Any]:
        """One table row: maxima over the joints, ∫ jerk² summed over the joints.

        Parameters
        ----------
        label : str
            Goes into the first column, ``"method"``.
        angle_unit : {"rad", "deg"}
            Unit of the angle-valued columns (named in the column headers).
        **extra
            Further columns appended as given (a note, say).
        """
        if angle_unit not in ("rad", "deg"):
            raise InputError(f"angle_unit must be 'rad' or 'deg', got {angle_unit!r}")
        f = _DEG if angle_unit == "deg" else 1.0
        u = angle_unit

        def mx(a: np.ndarray | None) -> float | None:
            return None if a is None else float(np.max(a)) * f

        row: dict[str, Any] = {
            "method": label,
            f"overshoot [{u}]": mx(self.overshoot),
            f"max |v| [{u}/s]": mx(self.max_velocity),
            f"max |a| [{u}/s²]": mx(self.max_acceleration),
            f"max |j| [{u}/s³]": mx(self.max_jerk),
            f"span max |v| [{u}/s]": mx(self.span_max_velocity),
            f"span max |a| [{u}/s²]": mx(self.span_max_acceleration),
            f"span max |j| [{u}/s³]": mx(self.span_max_jerk),
            f"dev [{u}]": mx(self.deviation),
            f"∫j² [{u}²/s⁵]": float(np.sum(self.jerk_integral)) * f * f,
            "changed span [s]": self.changed_span,
            "segments touched": self.segments_touched,
            "control points moved": self.control_points_moved,
        }
        row.update(extra)
        return row


def compute_metrics(traj: Trajectory, *, waypoints: Any = None, modified: Iterable[int] = (),
                    reference: Trajectory | None = None,
                    samples_per_segment: int = DEFAULT_SAMPLES) -> TrajectoryMetrics:
    """All the math.md §5 measures of ``traj``.

    Parameters
    ----------
    traj : Trajectory
    waypoints : array_like, shape (n+1, dof), optional
        Intended positions [rad] (the new ones after a modification); default ``traj.positions``.
    modified : iterable of int
        Knots that were modified (left out of dev).
    reference : Trajectory, optional
        The trajectory before the modification (same knots): gives the measured span, the segments and
        the control points touched.
    samples_per_segment : int
        Samples per closed piece for the extrema (see :func:`piece_extrema`).

    Returns
    -------
    TrajectoryMetrics
    """
    traj = _check_traj(traj)
    q = _check_waypoints(traj, waypoints)
    kw = {"samples_per_segment": samples_per_segment}
    ext = {}
    for nu in (1, 2, 3):
        hi, lo = piece_extrema(traj, nu, **kw)
        ext[nu] = np.maximum(np.abs(hi), np.abs(lo))
    span = traj.changed_span
    span_segs = segments_in_span(traj, span) if span is not None else None

    def over_span(nu: int) -> np.ndarray | None:
        if span_segs is None:
            return None
        return ext[nu][span_segs].max(axis=0) if span_segs.size else np.zeros(traj.dof)

    measured = None
    touched = None if span_segs is None else int(span_segs.size)
    moved = None
    if reference is not None:
        segs = changed_segments(traj, reference, **kw)
        touched = int(segs.size)
        if segs.size:
            measured = (float(traj.times[segs[0]]), float(traj.times[segs[-1] + 1]))
        if traj.engine == "bspline" and reference.engine == "bspline":
            moved = control_points_moved(traj, reference)
    return TrajectoryMetrics(
        overshoot=overshoot(traj, q, **kw),
        max_velocity=ext[1].max(axis=0),
        max_acceleration=ext[2].max(axis=0),
        max_jerk=ext[3].max(axis=0),
        span_max_velocity=over_span(1),
        span_max_acceleration=over_span(2),
        span_max_jerk=over_span(3),
        deviation=knot_deviation(traj, q, modified),
        jerk_integral=jerk_squared_per_segment(traj).sum(axis=0),
        changed_span=span,
        measured_span=measured,
        segments_touched=touched,
        control_points_moved=moved,
    )


# -- tables ---------------------------------------------------------------------------------------------
def _columns(rows: Sequence[Mapping[str, Any]], columns: Sequence[str] | None) -> list[str]:
    if isinstance(rows, Mapping) or not all(isinstance(r, Mapping) for r in rows):
        raise InputError("rows must be a sequence of mappings (column name -> value)")
    if columns is not None:
        return list(columns)
    out: list[str] = []
    for r in rows:
        for c in r:
            if c not in out:
                out.append(c)
    return out


def _fmt(value: Any) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, (numbers.Integral, np.integer)):
        return str(int(value))
    if isinstance(value, (numbers.Real, np.floating)):
        v = float(value)
        return "0" if v == 0.0 else f"{v:.4g}"
    if isinstance(value, tuple):
        return "(" + ", ".join(_fmt(v) for v in value) + ")"
    return str(value)


def metrics_table(rows: Sequence[Mapping[str, Any]], *, columns: Sequence[str] | None = None) -> str:
    """A markdown table of rows (e.g. from :meth:`TrajectoryMetrics.as_row`).

    Columns are the union of the rows' keys in order of first appearance (or ``columns``); a missing value
    or ``None`` prints as "–", floats with 4 significant digits.
    """
    cols = _columns(rows, columns)
    def cell(text: str) -> str:  # a literal "|" (as in "max |v|") would end the cell
        return text.replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(cell(c) for c in cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for r in rows:
        cells = [cell(_fmt(r.get(c))) for c in cols]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _csv_value(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, tuple):
        return " ".join(repr(float(v)) for v in value)
    if isinstance(value, (np.floating, float)):
        return repr(float(value))
    return value


def write_csv(rows: Sequence[Mapping[str, Any]], path: str | Path, *,
              columns: Sequence[str] | None = None) -> Path:
    """Write rows as CSV (full precision; spans as "t_a t_b"; None as empty) and return the path."""
    cols = _columns(rows, columns)
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as fh:
        writer = csv.writer(fh)
        writer.writerow(cols)
        for r in rows:
            writer.writerow([_csv_value(r.get(c)) for c in cols])
    return path
