"""Control-point corrections that move one knot of a cubic B-spline (paper §3.3, math.md §3–4).

Moving knot ``i`` by ``m_i`` (every joint at once) is done by moving a few control rows:
``d[rows] += weights[:, None] * m_i[None, :]``.  The weights depend only on the knot vector, never on
``m_i``, so they are computed once per knot and cached by the engine; a modification is then O(1).

Methods (row ``r`` is the paper's ``d_{r-1}``; see :mod:`splineopt._bspline_basis` for the conventions):

``"one-point"``
    Eq. 11: row ``i+1`` moves by ``1 / N_{i+1}(t_i)``.  Moves ``q_{i±1}`` (1/4 on uniform knots).
``"three-point"``
    Eq. 16 with the corrections of math.md §3: rows ``i, i+1, i+2``.  Moves ``q_{i±1}`` and ``q_{i±2}``
    (1/32 and -1/16 on uniform knots).
``"five-point"``
    Theorem 1 (uniform knots only): rows ``i-1 .. i+3`` by ``3/26, -6/13, 45/26, -6/13, 3/26``; moves only
    ``q_{i±3}`` (by 1/52).
``"optimal"``
    math.md §4: over a window of admissible rows, minimise the effects on the other knots: ``"S"``
    (sum of absolute values, an LP), ``"minmax"`` (largest absolute value, an LP) or ``"L2"`` (sum of
    squares, a QP solved in closed form).  The LPs go through :func:`qpsolvers.solve_problem` and are then
    polished to an exact vertex.

End knots (paper §3.3): ``i = 0`` moves ``d_{-1}`` (row 0) by ``m_0`` and ``i = n`` moves ``d_{n+1}``
(row ``n+2``) by ``m_n``, whatever the method; only that knot moves, and the end velocity changes.
"""

from __future__ import annotations

import itertools
import logging
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
import qpsolvers
from scipy import sparse

from ._bspline_basis import _knot_values
from ._validation import as_float_array, as_index
from .errors import DomainError, InputError, KnotError, MethodError, ShapeError, SolverError, SplineoptError

__all__ = ["CorrectionWeights", "correction_weights", "METHODS", "CRITERIA"]

logger = logging.getLogger(__name__)

#: Valid values of ``method``.
METHODS = ("one-point", "three-point", "five-point", "optimal")
#: Valid values of ``criterion`` (used by ``method="optimal"``).
CRITERIA = ("S", "minmax", "L2")

#: Relative tolerance on the knot intervals for Theorem 1 to count as exact: the intervals of
#: ``t_{i-4} .. t_{i+4}`` may differ from their mean by this fraction (a few hundred ulps of the interval).
UNIFORM_RTOL = 1e-12
#: Largest accepted ``|e_i - 1|`` after normalisation; anything larger is an internal error.
INTERPOLATION_TOL = 1e-13
#: Relative slack when comparing the polished vertex's objective with the solver's.  The LP solver is run to
#: ``LP_EPS`` and the objective is a sum of at most a dozen effects, so 1e-6 leaves ample room above the
#: solver's error while still rejecting a wrong vertex (different vertices differ by ~1e-2 relative).
POLISH_OBJ_RTOL = 1e-6
#: Relative slack on the minmax feasibility ``|e_k| <= z`` of a polished vertex (rounding only: a degenerate
#: vertex has further effects exactly at ``z``).
POLISH_FEAS_RTOL = 1e-11
#: Slack on the dual certificate of a polished vertex (``|mu| <= 1``, ``w >= 0``): rounding of a p x p solve.
DUAL_TOL = 1e-9
#: Weights below this fraction of the largest weight are treated as exact zeros (the row is not moved).
ZERO_WEIGHT_RTOL = 1e-14
#: Absolute/relative stopping tolerance asked of the LP solver (OSQP's ``eps_abs``/``eps_rel``).
LP_EPS = 1e-9


def _osqp_settings() -> dict[str, Any]:
    settings: dict[str, Any] = {"eps_abs": LP_EPS, "eps_rel": LP_EPS, "max_iter": 20000}
    try:
        import osqp

        major = int(str(osqp.__version__).split(".")[0])
    except (ImportError, ValueError, AttributeError):
        major = 0
    if major >= 1:  # OSQP 1.x renamed "polish" and warns unless raise_error is given
        settings.update(polishing=True, raise_error=False)
    else:
        settings.update(polish=True)
    return settings


#: Extra settings passed to a solver, by name (others run with their defaults).
_SOLVER_SETTINGS: dict[str, dict[str, Any]] = {"osqp": _osqp_settings()}
#: Setting changes tried, in order, when a solver stops without an optimal answer.  OSQP's adaptive step
#: occasionally stalls on these small degenerate LPs (2 of ~2600 random cases hit the iteration limit);
#: a fixed step or no over-relaxation then converges.
_SOLVER_RETRIES: dict[str, list[dict[str, Any]]] = {"osqp": [{"adaptive_rho": False}, {"alpha": 1.0}]}


@dataclass(frozen=True)
class CorrectionWeights:
    """Control-row displacements per unit knot displacement, and their effect on the other knots.

    Attributes
    ----------
    knot : int
        The displaced knot ``i``.
    method : str
        ``"one-point"``, ``"three-point"``, ``"five-point"`` or ``"optimal"``.
    criterion : str or None
        ``"S"``, ``"minmax"`` or ``"L2"`` for ``method="optimal"``, else None.
    rows : ndarray of int, shape (p,)
        Control rows moved, ascending (row ``r`` is the paper's ``d_{r-1}``).
    weights : ndarray of float, shape (p,)
        Displacement of each row per unit ``m_i`` [dimensionless]: ``d[rows] += weights[:, None] * m_i``.
    effect_knots : ndarray of int, shape (q,)
        Knots whose position may change (every knot where a moved row's basis function is non-zero),
        ascending; includes ``knot``.
    effects : ndarray of float, shape (q,)
        Change of the curve at those knots per unit ``m_i`` [dimensionless]; exactly 1.0 at ``knot``.
    span : tuple of float
        Open time interval ``(tk[rows.min()], tk[rows.max() + 4])`` [s] outside which the curve is unchanged.
    note : str
        What is kept and what was used instead (end velocity changes, window shrunk, ...).
    """

    knot: int
    method: str
    criterion: str | None
    rows: np.ndarray
    weights: np.ndarray
    effect_knots: np.ndarray
    effects: np.ndarray
    span: tuple[float, float]
    note: str


# ----------------------------------------------------------------------------------------------------------
# validation
# ----------------------------------------------------------------------------------------------------------


def _check_tk(tk: Any) -> np.ndarray:
    """Check the clamped knot vector with O(1) work on ndarray input (ends only; the rest is local)."""
    if not (isinstance(tk, np.ndarray) and tk.dtype == np.float64 and tk.ndim == 1):
        tk = as_float_array("tk", tk, ndim=1)
    if tk.shape[0] < 9:
        raise ShapeError(
            f"tk must be an extended knot vector of length n+7 with n >= 2 (at least 9 entries), "
            f"got shape {tk.shape}"
        )
    if not (tk[0] == tk[1] == tk[2] == tk[3] and tk[-1] == tk[-2] == tk[-3] == tk[-4]):
        raise KnotError("tk must repeat its first and last knot 4 times (use extended_knots(times))")
    return tk


def _check_local_knots(tk: np.ndarray, n: int, i: int, window: int) -> None:
    """Finite, strictly increasing distinct knots around ``i`` (every knot the correction can read)."""
    reach = max(window, 2) + 3
    lo, hi = max(0, i - reach), min(n, i + reach)
    local = tk[lo + 3 : hi + 4]
    if not np.all(np.isfinite(local)) or np.any(np.diff(local) <= 0):
        raise KnotError(
            f"tk: the knots t_{lo}..t_{hi} around knot {i} must be finite and strictly increasing"
        )


def _check_int(name: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise InputError(f"{name} must be an integer, got {value!r} ({type(value).__name__})")
    v = int(value)
    if v < minimum:
        raise DomainError(f"{name} must be >= {minimum}, got {v}")
    return v


# ----------------------------------------------------------------------------------------------------------
# helpers
# ----------------------------------------------------------------------------------------------------------


def _local_collocation(tk: np.ndarray, n: int, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Knots where some of ``rows`` has a non-zero basis function, and ``A[knots, rows]`` (dense, small)."""
    col = {int(r): j for j, r in enumerate(rows)}
    knots = []
    lines = []
    for k in range(max(0, int(rows[0]) - 2), min(n, int(rows[-1])) + 1):
        r0, vals = _knot_values(tk, n, k)
        line = [0.0] * len(col)
        hit = False
        for m, v in enumerate(vals):
            j = col.get(r0 + m)
            if j is not None:
                line[j] = v
                hit = True
        if hit:
            knots.append(k)
            lines.append(line)
    return np.array(knots, dtype=int), np.array(lines)


def _freeze(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.setflags(write=False)
    return a


def _finish(
    tk: np.ndarray,
    n: int,
    i: int,
    method: str,
    criterion: str | None,
    rows: np.ndarray,
    delta: np.ndarray,
    note: str,
    local: tuple[np.ndarray, np.ndarray] | None = None,
) -> CorrectionWeights:
    """Drop zero weights, normalise so that ``e_i = 1`` exactly to rounding, and compute the effects.

    ``local`` is ``_local_collocation(tk, n, rows)`` if the caller has it already.
    """
    rows = np.asarray(rows, dtype=int)
    delta = np.asarray(delta, dtype=float)
    keep = np.abs(delta) > ZERO_WEIGHT_RTOL * np.max(np.abs(delta))
    if not np.all(keep):
        rows, delta, local = rows[keep], delta[keep], None
    knots, a = local if local is not None else _local_collocation(tk, n, rows)
    ii = int(np.searchsorted(knots, i))
    if ii >= knots.shape[0] or knots[ii] != i:
        raise SplineoptError(f"internal error: correction rows {rows.tolist()} do not reach knot {i}")
    delta = delta / (a[ii] @ delta)
    effects = a @ delta
    if not (np.all(np.isfinite(effects)) and abs(effects[ii] - 1.0) <= INTERPOLATION_TOL):
        raise SplineoptError(
            f"internal error: correction at knot {i} gives e_i = {effects[ii]!r} instead of 1 "
            f"(method {method!r})"
        )
    effects[ii] = 1.0
    span = (float(tk[rows[0]]), float(tk[rows[-1] + 4]))
    return CorrectionWeights(
        knot=i,
        method=method,
        criterion=criterion,
        rows=_freeze(rows),
        weights=_freeze(delta),
        effect_knots=_freeze(knots),
        effects=_freeze(effects),
        span=span,
        note=note,
    )


def _value(tk: np.ndarray, k: int, r: int) -> float:
    """``N_r(t_k)`` (zero when row r is not among the non-zero rows at t_k)."""
    r0, vals = _knot_values(tk, tk.shape[0] - 7, k)
    return vals[r - r0] if 0 <= r - r0 < len(vals) else 0.0


def _require_min_row(rows: range | list[int], min_row: int, i: int, method: str, why: str) -> None:
    low = min(rows)
    if low < min_row:
        raise MethodError(
            f"method {method!r} for knot {i} would move control row {low} (d_{low - 1}), below "
            f"min_row={min_row}: that changes the curve before t_now.{why}"
        )


# ----------------------------------------------------------------------------------------------------------
# the fixed formulas
# ----------------------------------------------------------------------------------------------------------


def _end_correction(tk: np.ndarray, n: int, i: int, method: str, criterion: str | None, min_row: int):
    if i == 0:
        row = 0
        h = float(tk[4] - tk[3])
        note = (
            "end knot 0: moves d_-1 (row 0) by m_0; only q_0 moves, but the start velocity changes by "
            f"-3 m_0 / (t_1 - t_0) = {-3.0 / h:.6g} m_0 [1/s] (paper 3.3)"
        )
    else:
        row = n + 2
        h = float(tk[n + 3] - tk[n + 2])
        note = (
            f"end knot n={n}: moves d_{n + 1} (row {n + 2}) by m_n; only q_n moves, but the end velocity "
            f"changes by +3 m_n / (t_n - t_(n-1)) = {3.0 / h:.6g} m_n [1/s] (paper 3.3)"
        )
    if row < min_row:
        raise MethodError(
            f"knot {i} cannot be corrected with min_row={min_row}: the only row that moves it is row {row}, "
            f"which lies before t_now"
        )
    return _finish(tk, n, i, method, criterion, np.array([row]), np.array([1.0]), note)


def _one_point(tk, n, i, min_row):
    row = i + 1
    _require_min_row([row], min_row, i, "one-point", "")
    w = 1.0 / _value(tk, i, row)
    note = f"eq. 11: moves d_{i} (row {row}) only; the neighbouring knots q_(i-1), q_(i+1) move as well"
    return _finish(tk, n, i, "one-point", None, np.array([row]), np.array([w]), note)


def _three_point(tk, n, i, min_row):
    if i == 1 or i == n - 1:
        row = 1 if i == 1 else n + 1
        raise MethodError(
            f"method 'three-point' at knot {i} would move control row {row} (d_{row - 1}), which changes the "
            f"{'start' if i == 1 else 'end'} velocity; use method='optimal' (it excludes d_0 and d_n)"
        )
    rows = [i, i + 1, i + 2]
    _require_min_row(rows, min_row, i, "three-point", " Use method='optimal', which honours min_row.")
    c = _value(tk, i, i + 1)  # N_i(t_i) in paper indices
    kappa = []
    lsum = 1.0
    for side in (-1, +1):
        r = i + 1 + side  # paper d_{i±1}
        n_mid_side = _value(tk, i + side, i + 1)  # N_i(t_{i±1})
        n_side_side = _value(tk, i + side, r)  # N_{i±1}(t_{i±1})
        n_side_mid = _value(tk, i, r)  # N_{i±1}(t_i)  (math.md §3 correction of eq. 15)
        kappa.append(-n_mid_side / (n_side_side * c))  # eq. 13
        lsum += n_mid_side * n_side_mid / (n_side_side * c)  # l_i of eq. 16
    weights = np.array([kappa[0], lsum / c, kappa[1]])
    note = (
        "eq. 16 (corrected, math.md §3): moves d_(i-1), d_i, d_(i+1) (rows i..i+2); q_(i±1) and q_(i±2) move "
        "as well"
    )
    return _finish(tk, n, i, "three-point", None, np.array(rows), weights, note)


def _five_point(tk, n, i, min_row):
    if not 4 <= i <= n - 4:
        raise MethodError(
            f"method 'five-point' (Theorem 1) is exact only for 4 <= i <= n-4 (n={n}), got knot {i}: "
            f"near the ends the repeated knots change the basis values; use method='optimal'"
        )
    h = np.diff(tk[i - 1 : i + 8])  # intervals of t_{i-4} .. t_{i+4}
    hm = float(np.mean(h))
    dev = float(np.max(np.abs(h - hm)))
    if dev > UNIFORM_RTOL * hm:
        raise MethodError(
            f"method 'five-point' (Theorem 1) needs uniformly spaced knots t_{i - 4}..t_{i + 4}; their "
            f"intervals differ by up to {dev / hm:.3g} of the mean (tolerance {UNIFORM_RTOL:g}), so q_i "
            f"would be missed; use method='optimal'"
        )
    rows = list(range(i - 1, i + 4))
    _require_min_row(rows, min_row, i, "five-point", " Use method='optimal', which honours min_row.")
    weights = np.array([3 / 26, -6 / 13, 45 / 26, -6 / 13, 3 / 26])
    note = "Theorem 1 (uniform knots): moves d_(i-2)..d_(i+2); q_(i±1), q_(i±2) kept, q_(i±3) move by 1/52"
    return _finish(tk, n, i, "five-point", None, np.array(rows), weights, note)


# ----------------------------------------------------------------------------------------------------------
# the optimal corrections (math.md §4)
# ----------------------------------------------------------------------------------------------------------


def _solver_status(solution: Any) -> str:
    extras = getattr(solution, "extras", None) or {}
    info = extras.get("info") if isinstance(extras, dict) else None
    for obj in (info, extras):
        if obj is None:
            continue
        status = getattr(obj, "status", None)
        if status is None and isinstance(obj, dict):
            status = obj.get("status")
        if status is not None:
            return str(status)
    return f"found={getattr(solution, 'found', None)}"


def _csc(m: np.ndarray) -> sparse.csc_matrix:
    """Dense to CSC through the raw constructor (about 4x cheaper than ``csc_matrix(dense)`` here)."""
    nz = m.T != 0.0  # column-major pattern
    row_idx = np.nonzero(nz)[1].astype(np.int32)
    indptr = np.concatenate(([0], np.cumsum(nz.sum(axis=1)))).astype(np.int32)
    return sparse.csc_matrix((m.T[nz], row_idx, indptr), shape=m.shape)


def _solve_lp(c: np.ndarray, G: np.ndarray, h: np.ndarray, Aeq: np.ndarray, beq: np.ndarray, solver: str,
              what: str) -> np.ndarray:
    """min c.x s.t. G x <= h, Aeq x = beq through qpsolvers; raise SolverError unless solved."""
    nx = c.shape[0]
    # Sparse matrices: OSQP wants them and qpsolvers would otherwise convert (and warn) on every call.
    problem = qpsolvers.Problem(sparse.csc_matrix((nx, nx)), c, _csc(G), h, _csc(Aeq), beq)
    base = _SOLVER_SETTINGS.get(solver, {})
    status = "unknown"
    for extra in [{}, *_SOLVER_RETRIES.get(solver, [])]:
        try:
            solution = qpsolvers.solve_problem(problem, solver=solver, **{**base, **extra})
        except Exception as exc:  # a backend failure is wrapped, never leaked
            raise SolverError(f"{what}: solver {solver!r} failed: {exc}", status=type(exc).__name__) from exc
        x = getattr(solution, "x", None)
        if getattr(solution, "found", False) and x is not None and np.all(np.isfinite(x)):
            return np.asarray(x, dtype=float)
        status = _solver_status(solution)
        logger.debug("%s: solver %r stopped with status %r (settings %r)", what, solver, status, extra)
    raise SolverError(
        f"{what}: solver {solver!r} did not find an optimal solution (status: {status})", status=status
    )


def _project(a: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """Closest point to ``delta`` on the hyperplane ``a . delta = 1``."""
    return delta + a * (1.0 - a @ delta) / (a @ a)


def _try_solve(B: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    try:
        x = np.linalg.solve(B, rhs)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(x)):
        return None
    if np.max(np.abs(B @ x - rhs)) > 1e-12 * (1.0 + np.max(np.abs(B)) * np.max(np.abs(x))):
        return None
    return x


def _certified_sum(AK: np.ndarray, a: np.ndarray, zero: list[int], d: np.ndarray) -> bool:
    """Exact optimality certificate of an S-LP vertex (subgradient / dual condition).

    ``d`` minimises ``sum|AK d|`` on ``a.d = 1`` iff some ``mu`` with ``|mu_k| <= 1`` and ``lam`` satisfy
    ``sum_{k not in Z} sign(e_k) AK_k + sum_{k in Z} mu_k AK_k = lam a`` (Z: the zero set); p equations,
    p unknowns.
    """
    e = AK @ d
    rest = np.ones(AK.shape[0], dtype=bool)
    rest[zero] = False
    g = np.sign(e[rest]) @ AK[rest]
    sol = _try_solve(np.column_stack((AK[zero].T, -a)), -g)
    return sol is not None and float(np.max(np.abs(sol[:-1]), initial=0.0)) <= 1.0 + DUAL_TOL


def _certified_max(AK: np.ndarray, a: np.ndarray, act: list[int], sign: np.ndarray) -> bool:
    """Exact optimality certificate of a minmax-LP vertex: weights ``w >= 0``, ``sum w = 1`` and ``lam``
    with ``sum_{k in S} w_k sign_k AK_k = lam a`` (S: the p active knots)."""
    p = a.shape[0]
    M = np.zeros((p + 1, p + 1))
    M[:p, :p] = (sign[act, None] * AK[act]).T
    M[:p, p] = -a
    M[p, :p] = 1.0
    rhs = np.zeros(p + 1)
    rhs[p] = 1.0
    sol = _try_solve(M, rhs)
    return sol is not None and float(np.min(sol[:p])) >= -DUAL_TOL


def _polish_sum(AK: np.ndarray, a: np.ndarray, d_hat: np.ndarray) -> tuple[np.ndarray, bool]:
    """Exact vertex of min sum|AK d| s.t. a.d = 1 near the solver's answer ``d_hat`` (projected).

    A vertex of this LP has ``p - 1`` zero effects.  The zero set is read from the solver's smallest
    ``|e_k|``; nearby zero sets (among the ``p + 1`` smallest, in order of how small the solver had them)
    are tried next.  The first vertex with an exact optimality certificate is returned; failing that, the
    first one whose objective is no worse than the solver's (to ``POLISH_OBJ_RTOL``).
    """
    p, q = a.shape[0], AK.shape[0]
    e_hat = AK @ d_hat
    obj_hat = float(np.sum(np.abs(e_hat)))
    tol = POLISH_OBJ_RTOL * (1.0 + obj_hat)
    order = np.argsort(np.abs(e_hat), kind="stable")
    pool = order[: min(q, p + 1)].tolist()

    def candidates():
        first = tuple(pool[: p - 1])
        yield first
        rest = [z for z in itertools.combinations(pool, p - 1) if z != first]
        yield from sorted(rest, key=lambda z: float(np.sum(np.abs(e_hat[list(z)]))))

    rhs = np.zeros(p)
    rhs[-1] = 1.0
    second = None
    for z in candidates():
        z = list(z)
        d = _try_solve(np.vstack((AK[z], a)), rhs)
        if d is None or float(np.sum(np.abs(AK @ d))) > obj_hat + tol:
            continue
        if _certified_sum(AK, a, z, d):
            return d, True
        if second is None:
            second = d
    return (second, True) if second is not None else (d_hat, False)


def _polish_max(AK: np.ndarray, a: np.ndarray, d_hat: np.ndarray) -> tuple[np.ndarray, bool]:
    """Exact vertex of min max|AK d| s.t. a.d = 1 near the solver's answer ``d_hat`` (projected).

    A vertex has ``p`` effects at ``±z`` (set and signs read from the solver's largest ``|e_k|``); nearby
    active sets among the ``p + 1`` largest are tried next.  As for :func:`_polish_sum`, a certified
    vertex is preferred, then one no worse than the solver's answer.
    """
    p, q = a.shape[0], AK.shape[0]
    e_hat = AK @ d_hat
    obj_hat = float(np.max(np.abs(e_hat)))
    tol = POLISH_OBJ_RTOL * (1.0 + obj_hat)
    sign = np.where(e_hat >= 0.0, 1.0, -1.0)
    order = np.argsort(-np.abs(e_hat), kind="stable")
    pool = order[: min(q, p + 1)].tolist()

    def candidates():
        first = tuple(pool[:p])
        yield first
        rest = [s for s in itertools.combinations(pool, p) if s != first]
        yield from sorted(rest, key=lambda s: -float(np.sum(np.abs(e_hat[list(s)]))))

    rhs = np.zeros(p + 1)
    rhs[-1] = 1.0
    second = None
    for act in candidates():
        act = list(act)
        B = np.zeros((p + 1, p + 1))
        B[:p, :p] = sign[act, None] * AK[act]
        B[:p, p] = -1.0
        B[p, :p] = a
        x = _try_solve(B, rhs)
        if x is None:
            continue
        d, z = x[:p], x[p]
        zmax = float(np.max(np.abs(AK @ d)))
        if not (z >= 0.0 and zmax <= z * (1.0 + POLISH_FEAS_RTOL) + 1e-15 and zmax <= obj_hat + tol):
            continue
        if _certified_max(AK, a, act, sign):
            return d, True
        if second is None:
            second = d
    return (second, True) if second is not None else (d_hat, False)


def _least_squares(AK: np.ndarray, a: np.ndarray) -> np.ndarray:
    """min ||AK d||^2 s.t. a.d = 1: solve the KKT system [[2 AK^T AK, a], [a^T, 0]] [d; lam] = [0; 1]."""
    p = a.shape[0]
    K = np.zeros((p + 1, p + 1))
    K[:p, :p] = 2.0 * AK.T @ AK
    K[:p, p] = a
    K[p, :p] = a
    rhs = np.zeros(p + 1)
    rhs[-1] = 1.0
    x = _try_solve(K, rhs)
    if x is None:  # singular KKT (effects that can be cancelled in several ways): minimum-norm solution
        x = np.linalg.lstsq(K, rhs, rcond=None)[0]
    return x[:p]


def _optimal(tk, n, i, criterion, window, min_row, solver):
    centre = i + 1  # paper d_i
    lo_want, hi_want = centre - window, centre + window
    lo, hi = max(lo_want, 2, min_row), min(hi_want, n)
    notes = []
    if lo > lo_want:
        why = []
        if lo_want < 2:
            why.append("d_-1 and d_0 are kept: start position and velocity")
        if min_row > max(lo_want, 2):
            why.append(f"rows below min_row={min_row} are kept: curve before t_now")
        notes.append(f"window shrunk on the left to row {lo} ({', '.join(why)})")
    if hi < hi_want:
        notes.append(
            f"window shrunk on the right to row {hi} (d_{n} and d_{n + 1} are kept: end velocity, position)"
        )
    if lo > hi or hi < i or lo > i + 2:
        raise MethodError(
            f"knot {i} cannot be corrected with min_row={min_row} (t_now <= tk[{min_row}] = "
            f"{float(tk[min(min_row, n + 6)]):.6g} s) and window={window}: no admissible control row "
            f"(rows 2..{n}, >= min_row, within the window {lo_want}..{hi_want}) has a basis function that is "
            f"non-zero at t_{i}"
        )
    rows = np.arange(lo, hi + 1)
    knots, A = _local_collocation(tk, n, rows)
    ii = int(np.searchsorted(knots, i))
    a = A[ii]
    AK = np.delete(A, ii, axis=0)
    p, q = rows.shape[0], AK.shape[0]
    base = f"optimal ({criterion}) over rows {lo}..{hi} (d_{lo - 1}..d_{hi - 1})"
    if p == 1:
        delta = np.array([1.0 / a[0]])
    elif q <= p - 1:  # every other effect can be cancelled: the unique zero-effect correction is optimal
        B = np.vstack((AK, a))
        rhs = np.zeros(q + 1)
        rhs[-1] = 1.0
        delta = np.linalg.lstsq(B, rhs, rcond=None)[0]
    elif criterion == "L2":
        delta = _least_squares(AK, a)
    else:
        eye = np.eye(q)
        what = f"{criterion}-optimal correction of knot {i}"
        if criterion == "S":  # x = [d (p), s (q)]: min sum s, AK d - s <= 0, -AK d - s <= 0, a.d = 1
            c = np.concatenate((np.zeros(p), np.ones(q)))
            G = np.block([[AK, -eye], [-AK, -eye]])
            Aeq = np.concatenate((a, np.zeros(q)))[None, :]
        else:  # x = [d (p), z]: min z, AK d - z <= 0, -AK d - z <= 0, a.d = 1
            c = np.concatenate((np.zeros(p), [1.0]))
            ones = np.ones((q, 1))
            G = np.block([[AK, -ones], [-AK, -ones]])
            Aeq = np.concatenate((a, [0.0]))[None, :]
        x = _solve_lp(c, G, np.zeros(2 * q), Aeq, np.ones(1), solver, what)
        d_hat = _project(a, x[:p])
        polish = _polish_sum if criterion == "S" else _polish_max
        delta, ok = polish(AK, a, d_hat)
        if not ok:
            logger.warning("%s: polishing to an exact vertex failed; using the solver's answer", what)
            notes.append("polish to an exact vertex failed: solver's answer projected onto e_i = 1")
    note = "; ".join([base, *notes])
    return _finish(tk, n, i, "optimal", criterion, rows, delta, note, (knots, A))


# ----------------------------------------------------------------------------------------------------------
# front door
# ----------------------------------------------------------------------------------------------------------


def correction_weights(
    tk: Any,
    i: Any,
    *,
    method: str,
    criterion: str = "S",
    window: int = 2,
    min_row: int = 0,
    solver: str = "osqp",
) -> CorrectionWeights:
    """Control-row weights that move knot ``i`` of a cubic B-spline by a unit displacement.

    The new control points are ``d[rows] += weights[:, None] * m_i[None, :]``; the curve then passes through
    ``q_i + m_i`` (``e_i = 1`` to rounding, |e_i - 1| <= 1e-13) and changes only on ``span``.

    Parameters
    ----------
    tk : ndarray, shape (n+7,)
        Extended knot vector from :func:`splineopt._bspline_basis.extended_knots` [s], ``n >= 2``.
    i : int
        Knot to move, ``0 <= i <= n``.
    method : {"one-point", "three-point", "five-point", "optimal"}
        Eq. 11, eq. 16 (corrected), Theorem 1 (uniform knots, ``4 <= i <= n-4``) or the optimal correction
        of math.md §4.  At ``i = 0`` / ``i = n`` every method moves ``d_{-1}`` / ``d_{n+1}`` (paper 3.3).
    criterion : {"S", "minmax", "L2"}, optional
        For ``method="optimal"``: minimise the sum, the maximum or the sum of squares of the effects on the
        other knots.  Ignored (but checked) for the other methods.
    window : int, optional
        Half-width of the row window of ``"optimal"``: rows ``i+1-window .. i+1+window`` (paper
        ``d_{i-window} .. d_{i+window}``), intersected with the admissible rows ``2..n`` and ``>= min_row``.
    min_row : int, optional
        Smallest control row that may move (online use: the first row whose support starts at or after
        ``t_now``, so the curve on ``[t_0, t_now]`` is unchanged).  Methods with fixed rows raise
        :class:`MethodError` if they would move a row below it.
    solver : str, optional
        qpsolvers backend for the LPs of ``"S"`` and ``"minmax"``; must be in
        ``qpsolvers.available_solvers``.

    Returns
    -------
    CorrectionWeights
        Read-only arrays; see the class.

    Raises
    ------
    InputError, DomainError
        ``i``, ``window`` or ``min_row`` not an integer or out of range.
    MethodError
        Unknown method, criterion or solver; or a method that is not valid at this knot (three-point at
        ``i = 1, n-1``; five-point off uniform knots or near the ends; rows below ``min_row``; no admissible
        row for ``"optimal"``).
    ShapeError, KnotError
        ``tk`` is not a clamped knot vector with strictly increasing knots near ``i``.
    SolverError
        The LP solver did not report an optimal solution; ``status`` holds its words.
    """
    tk = _check_tk(tk)
    n = tk.shape[0] - 7
    i = as_index("i", i, n)
    if method not in METHODS:
        raise MethodError(f"method must be one of {', '.join(map(repr, METHODS))}; got {method!r}")
    if criterion not in CRITERIA:
        raise MethodError(f"criterion must be one of {', '.join(map(repr, CRITERIA))}; got {criterion!r}")
    window = _check_int("window", window, 1)
    min_row = _check_int("min_row", min_row, 0)
    if solver not in qpsolvers.available_solvers:
        raise MethodError(
            f"solver must be one of qpsolvers.available_solvers = {list(qpsolvers.available_solvers)}; "
            f"got {solver!r}"
        )
    _check_local_knots(tk, n, i, window)
    crit = criterion if method == "optimal" else None
    if i == 0 or i == n:
        return _end_correction(tk, n, i, method, crit, min_row)
    if method == "one-point":
        return _one_point(tk, n, i, min_row)
    if method == "three-point":
        return _three_point(tk, n, i, min_row)
    if method == "five-point":
        return _five_point(tk, n, i, min_row)
    return _optimal(tk, n, i, criterion, window, min_row, solver)
