"""The optimal B-spline correction (math.md §4): over a window of admissible control rows, minimise the
effects on the other knots by their sum (an LP), maximum (an LP) or sum of squares (closed form).

The LPs are first solved exactly without a solver, by enumerating their vertices
(:mod:`.bspline_batch`: a few dozen p x p systems) and checking the winner with the exact dual certificate;
only when that fails (or :data:`CLOSED_FORM` is False) do they go through :func:`qpsolvers.solve_problem`
(OSQP by default), whose answer is then polished to an exact vertex.  qpsolvers and the solver backend are
imported on the first LP, not with the package; the module attribute ``qpsolvers`` resolves to the qpsolvers
module (the seam the fault-injection tests patch).
"""

from __future__ import annotations

import itertools
import logging
import math
from typing import Any

import numpy as np

from ..errors import MethodError, SolverError
from . import bspline_batch
from .bspline_common import Correction, _finish, _freeze, _local_collocation

__all__ = ["optimal_correction", "optimal_corrections"]

logger = logging.getLogger(__name__)


def _qpsolvers() -> Any:
    """The qpsolvers module, imported on first use (it imports its solver backends)."""
    import qpsolvers

    return qpsolvers


def __getattr__(name: str) -> Any:
    if name == "qpsolvers":
        return _qpsolvers()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def check_solver(solver: str) -> None:
    """Raise MethodError unless ``solver`` is one of ``qpsolvers.available_solvers``."""
    available = _qpsolvers().available_solvers
    if solver not in available:
        raise MethodError(f"solver must be one of qpsolvers.available_solvers = {list(available)}; got {solver!r}")

#: Solve the S / minmax LPs by vertex enumeration first (exact, certified, no solver); False sends every LP
#: to the solver (the oracle of the tests, and the seam of the fault-injection tests).
CLOSED_FORM = True
#: Most vertex candidates the enumeration tries per knot (C(q, p-1) for S, C(q, p) for minmax; 15 and 6
#: for window 2); beyond it the LP solver is used.
CLOSED_FORM_MAX_CANDIDATES = 5000

#: Relative slack when comparing the polished vertex's objective with the solver's.  The LP solver is run to
#: ``LP_EPS`` and the objective is a sum of at most a dozen effects, so 1e-6 leaves ample room above the
#: solver's error while still rejecting a wrong vertex (different vertices differ by ~1e-2 relative).
POLISH_OBJ_RTOL = 1e-6
#: Relative slack on the minmax feasibility ``|e_k| <= z`` of a polished vertex (rounding only: a degenerate
#: vertex has further effects exactly at ``z``).
POLISH_FEAS_RTOL = 1e-11
#: Slack on the dual certificate of a polished vertex (``|mu| <= 1``, ``w >= 0``): rounding of a p x p solve.
DUAL_TOL = 1e-9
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


#: Extra settings passed to a solver, by name (others run with their defaults); built on the first LP.
_SOLVER_SETTINGS: dict[str, dict[str, Any]] = {}
#: Setting changes tried, in order, when a solver stops without an optimal answer.  OSQP's adaptive step
#: occasionally stalls on these small degenerate LPs (2 of ~2600 random cases hit the iteration limit);
#: a fixed step or no over-relaxation then converges.
_SOLVER_RETRIES: dict[str, list[dict[str, Any]]] = {"osqp": [{"adaptive_rho": False}, {"alpha": 1.0}]}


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


def _csc(m: np.ndarray) -> Any:
    """Dense to CSC through the raw constructor (about 4x cheaper than ``csc_matrix(dense)`` here)."""
    from scipy import sparse

    nz = m.T != 0.0  # column-major pattern
    row_idx = np.nonzero(nz)[1].astype(np.int32)
    indptr = np.concatenate(([0], np.cumsum(nz.sum(axis=1)))).astype(np.int32)
    return sparse.csc_matrix((m.T[nz], row_idx, indptr), shape=m.shape)


def _solve_lp(c: np.ndarray, G: np.ndarray, h: np.ndarray, Aeq: np.ndarray, beq: np.ndarray, solver: str,
              what: str) -> np.ndarray:
    """min c.x s.t. G x <= h, Aeq x = beq through qpsolvers; raise SolverError unless solved."""
    nx = c.shape[0]
    # Sparse matrices: OSQP wants them and qpsolvers would otherwise convert (and warn) on every call.
    from scipy import sparse

    qpsolvers = _qpsolvers()
    problem = qpsolvers.Problem(sparse.csc_matrix((nx, nx)), c, _csc(G), h, _csc(Aeq), beq)
    if solver == "osqp" and solver not in _SOLVER_SETTINGS:
        _SOLVER_SETTINGS[solver] = _osqp_settings()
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
    if "maximum iterations" in status:
        # a first-order solver can stall on a degenerate LP; an exact simplex answers it (then polished)
        x = _solve_lp_exact(c, G, h, Aeq, beq)
        if x is not None:
            logger.info("%s: solver %r stopped at its iteration limit; solved by scipy's HiGHS instead",
                        what, solver)
            return x
    raise SolverError(
        f"{what}: solver {solver!r} did not find an optimal solution (status: {status})", status=status
    )


def _solve_lp_exact(c: np.ndarray, G: np.ndarray, h: np.ndarray, Aeq: np.ndarray,
                    beq: np.ndarray) -> np.ndarray | None:
    """The same LP with scipy's HiGHS (dual simplex), free variables; None unless it reports optimal."""
    from scipy.optimize import linprog

    res = linprog(c, A_ub=G, b_ub=h, A_eq=Aeq, b_eq=beq, bounds=(None, None), method="highs")
    if res.status != 0 or res.x is None or not np.all(np.isfinite(res.x)):
        return None
    return np.asarray(res.x, dtype=float)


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


def _enumerated(AK: np.ndarray, a: np.ndarray, criterion: str) -> tuple[np.ndarray, np.ndarray]:
    """The S / minmax LP's optimal vertex by enumeration (:mod:`.bspline_batch`) for a batch AK (B, q, p),
    a (B, p): δ (B, p) and the mask of the certified ones."""
    if criterion == "S":
        return bspline_batch.optimal_s(AK, a)
    d, act, sign, ok = bspline_batch.solve_minmax(AK, a)
    return d, ok & bspline_batch.certify_minmax(AK, a, act, sign)


def _closed_form(AK: np.ndarray, a: np.ndarray, criterion: str) -> np.ndarray | None:
    """The certified optimal vertex of the S / minmax LP by enumeration (:mod:`.bspline_batch`), or None
    (enumeration off or too large, no candidate certified)."""
    if not _enumerable(AK.shape[0], AK.shape[1], criterion):
        return None
    d, ok = _enumerated(AK[None], a[None], criterion)
    return d[0] if bool(ok[0]) else None


def _window(tk: np.ndarray, n: int, i: int, window: int, min_row: int) -> tuple[np.ndarray, list[str]]:
    """The admissible rows of knot ``i``'s optimal correction and the notes on how the window was shrunk;
    raises MethodError when no admissible row reaches t_i."""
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
    return np.arange(lo, hi + 1), notes


def _note(criterion: str, rows: np.ndarray, notes: list[str]) -> str:
    lo, hi = int(rows[0]), int(rows[-1])
    return "; ".join([f"optimal ({criterion}) over rows {lo}..{hi} (d_{lo - 1}..d_{hi - 1})", *notes])


def _enumerable(q: int, p: int, criterion: str) -> bool:
    """The S / minmax LP of this shape (q other knots, p rows) goes to the vertex enumeration first."""
    return (criterion != "L2" and p > 1 and q > p - 1 and CLOSED_FORM
            and math.comb(q, p - 1 if criterion == "S" else p) <= CLOSED_FORM_MAX_CANDIDATES)


def _delta(AK: np.ndarray, a: np.ndarray, i: int, criterion: str, solver: str, notes: list[str],
           enumerate_first: bool = True) -> np.ndarray:
    """The optimal row changes (before :func:`._finish`) of one knot's local problem; appends to ``notes``."""
    p, q = a.shape[0], AK.shape[0]
    if p == 1:
        return np.array([1.0 / a[0]])
    if q <= p - 1:  # every other effect can be cancelled: the unique zero-effect correction is optimal
        B = np.vstack((AK, a))
        rhs = np.zeros(q + 1)
        rhs[-1] = 1.0
        return np.linalg.lstsq(B, rhs, rcond=None)[0]
    if criterion == "L2":
        return _least_squares(AK, a)
    if enumerate_first and (delta := _closed_form(AK, a, criterion)) is not None:
        return delta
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
    return delta


def _local_problem(tk: np.ndarray, n: int, i: int, rows: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The knots the rows reach, their collocation matrix A, its row a at knot i and the others AK."""
    knots, A = _local_collocation(tk, n, rows)
    ii = int(np.searchsorted(knots, i))
    return knots, A, A[ii], np.delete(A, ii, axis=0)


def optimal_correction(tk: np.ndarray, n: int, i: int, criterion: str, window: int, min_row: int,
                       solver: str) -> Correction:
    """The optimal correction of knot ``i`` (validated arguments; see :func:`.bspline_weights.correction_weights`)."""
    rows, notes = _window(tk, n, i, window, min_row)
    knots, A, a, AK = _local_problem(tk, n, i, rows)
    delta = _delta(AK, a, i, criterion, solver, notes)
    return _finish(tk, n, i, "optimal", criterion, rows, delta, _note(criterion, rows, notes), (knots, A))


def optimal_corrections(tk: np.ndarray, n: int, items: list[tuple[int, int]], criterion: str, window: int,
                        solver: str = "osqp", values: np.ndarray | None = None) -> list[Correction | MethodError]:
    """:func:`optimal_correction` of many interior knots ``items = [(i, min_row), ...]`` (validated
    arguments, strictly increasing knots), vectorised over the knots whose local problems have one shape
    (rows and touched knots): their collocation matrices from the interior knot values (the floating-point
    operations of :func:`._local_collocation`), the certified vertex enumeration or least squares, and the
    normalisation of :func:`._finish`, one batched call each.  The S problems with as many other touched knots
    as rows (the windows the ends shrink) go together whatever their size (:func:`_square_s`).  A knot the
    batch does not settle (no certified vertex, a zero weight, a cancelled window) goes through the steps of
    :func:`optimal_correction`.  Returns, per item, its Correction or the MethodError
    :func:`optimal_correction` raises.  ``values`` is :func:`.bspline_batch.interior_knot_values` of ``tk``
    if the caller has it."""
    V = bspline_batch.interior_knot_values(tk) if values is None else values
    out: list[Correction | MethodError | None] = [None] * len(items)
    windows: list = [None] * len(items)
    groups: dict[tuple, list[int]] = {}
    for j, (i, min_row) in enumerate(items):
        try:
            rows, notes = _window(tk, n, i, window, min_row)
        except MethodError as exc:
            out[j] = exc
            continue
        windows[j] = (rows, notes)
        lo, hi = int(rows[0]), int(rows[-1])
        k0 = max(1, lo - 2)  # admissible rows (2..n) vanish at the end knots: only interior knots are touched
        p, K = hi - lo + 1, min(n - 1, hi) - k0 + 1
        square = criterion == "S" and K - 1 == p and _enumerable(p, p, criterion)
        groups.setdefault(("square",) if square else (p, K), []).append(j)
    for key, js in groups.items():
        B = len(js)
        lo = np.array([int(windows[j][0][0]) for j in js])
        hi = np.array([int(windows[j][0][-1]) for j in js])
        k0 = np.maximum(lo - 2, 1)
        ps, Ks = hi - lo + 1, np.minimum(n - 1, hi) - k0 + 1
        p, K = int(ps.max()), int(Ks.max())
        ii = np.array([items[j][0] for j in js]) - k0
        at = np.arange(B)
        square = key[0] == "square"
        if square:  # padded to the largest: zero rows and columns outside each problem
            Vp = np.concatenate([V, np.zeros((K, 3))])
            A = bspline_batch.local_matrix(Vp, k0, lo, K, p)
            outside = (np.arange(K)[None, :, None] >= Ks[:, None, None]) | (np.arange(p)[None, None, :]
                                                                              >= ps[:, None, None])
            A[outside] = 0.0
        else:
            A = bspline_batch.local_matrix(V, k0, lo, K, p)
        a = A[at, ii]
        AK = A[np.arange(K)[None, :] != ii[:, None]].reshape(B, K - 1, p)
        # whether the batch enumerated the vertices (else the per-knot path enumerates what the batch left)
        tried = not square and criterion != "L2" and _enumerable(K - 1, p, criterion)
        if square:
            d, good = _square_s(AK, a, ps)
        elif p == 1:
            d, good = 1.0 / a, np.ones(B, dtype=bool)
        elif K - 1 <= p - 1:  # every other effect can be cancelled: one by one (least squares)
            d, good = np.ones((B, p)), np.zeros(B, dtype=bool)
        elif criterion == "L2":
            d, good = bspline_batch.solve_l2(AK, a)
        elif tried:
            d, good = _enumerated(AK, a, criterion)
        else:
            d, good = np.ones((B, p)), np.zeros(B, dtype=bool)
        w, e, settled, first, last = bspline_batch.normalised(A, a, d, good, ii)
        settled &= (first == 0) & (last == ps - 1)
        for b, j in enumerate(js):
            i = items[j][0]
            rows, notes = windows[j]
            pb, Kb = int(ps[b]), int(Ks[b])
            knots = np.arange(k0[b], k0[b] + Kb)
            if settled[b]:
                out[j] = Correction(knot=i, method="optimal", criterion=criterion, indices=_freeze(rows),
                                    weights=_freeze(w[b, :pb]), effect_knots=_freeze(knots),
                                    effects=_freeze(e[b, :Kb]), span=(float(tk[rows[0]]), float(tk[rows[-1] + 4])),
                                    note=_note(criterion, rows, notes), n_knots=n + 1)
                continue
            Ab = A[b, :Kb, :pb]
            ab, AKb = Ab[ii[b]], np.delete(Ab, ii[b], axis=0)
            delta = d[b, :pb] if good[b] else _delta(AKb, ab, i, criterion, solver, notes, enumerate_first=not tried)
            out[j] = _finish(tk, n, i, "optimal", criterion, rows, delta, _note(criterion, rows, notes), (knots, Ab))
    return out  # type: ignore[return-value]


def _square_s(AK: np.ndarray, a: np.ndarray, ps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The S-optimal row changes of local problems with as many other knots as rows (AK square), padded to
    one size: AK (B, P, P), a (B, P), each problem in its leading ``ps[b]`` rows and columns (zeros
    elsewhere).  Returns δ (B, P) (zeros outside each problem) and the mask of the certified ones.

    With AK square the attainable effects e = AK δ (a·δ = 1) are the hyperplane c·e = 1, ``c = AK⁻ᵀ a``;
    Σ|e| >= 1 / max|c_k| there (Hölder), with equality at e = e_k / c_k for the largest |c_k| (of equal ones
    the last, which the enumeration of :func:`.bspline_batch.solve_s` meets first).  The padding
    is an identity block (its effects are its row changes: zero at the optimum), so every problem solves in
    one batched call; each answer passes :func:`.bspline_batch.certify_s`.  A one-row problem is 1 / a."""
    B, P, _ = AK.shape
    pad = np.arange(P)[None, :] >= ps[:, None]
    M = AK.copy()
    M[:, np.arange(P), np.arange(P)] += pad  # identity on the padded block
    c, okc = bspline_batch._solve(np.swapaxes(M, 1, 2), a)
    mag = np.where(pad | ~okc[:, None], -1.0, np.abs(np.where(okc[:, None], c, 0.0)))
    k = P - 1 - np.argmax(mag[:, ::-1], axis=1)
    at = np.arange(B)
    e = np.zeros((B, P))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        e[at, k] = 1.0 / c[at, k]
    d, okd = bspline_batch._solve(M, e)
    good = okc & okd & (mag[at, k] > 0.0)
    one = ps == 1
    d[one] = 0.0
    d[one, 0] = 1.0 / a[one, 0]
    good |= one
    d = np.where(good[:, None], d, 1.0)
    zero = np.sort(np.where(np.arange(P)[None, :] == k[:, None], P, np.arange(P)[None, :]), axis=1)[:, : P - 1]
    good &= one | bspline_batch.certify_s(M, a, zero, d)
    return d, good
