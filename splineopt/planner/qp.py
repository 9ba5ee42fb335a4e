"""The planner's QP backends: a dense dual active-set solver for its small problems (the default), and a
persistent, warm-started OSQP workspace (the active-set solver's fallback, or a backend of its own)."""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import osqp
import scipy.sparse as sp

from .._kernel_cache import load

__all__ = ["QPBackend", "OSQPBackend", "ActiveSetBackend"]


class QPBackend(Protocol):
    """What the planner needs of a QP solver (inject another one through ``Planner(qp=...)``)."""

    def solve(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, lo: np.ndarray,
              hi: np.ndarray) -> tuple[str, np.ndarray | None]:
        """min ½xᵀPx + qᵀx s.t. lo ≤ Ax ≤ hi: ``(status words, x or None)``; never raises."""
        ...

    # optional: ``reserve(sizes)`` sets up whatever the solver keeps per number of variables, ahead of the
    # first problem of each size (called by Planner.prepare when present)


class OSQPBackend:
    """A persistent OSQP workspace for problems min ½xᵀPx + qᵀx s.t. l ≤ Ax ≤ u, P and A dense.

    One workspace per number of variables (a planner alternates between knot sets of one, two and three
    knots), each with a fixed sparsity pattern (the upper triangle of P, all of A with ``cap`` rows): a new
    problem of a size seen before is a numeric update of its set-up solver, warm-started from that
    workspace's previous solution; more rows than its capacity set it up again with twice the rows (at least
    ``MIN_ROWS``).  OSQP is called directly (not through qpsolvers) because the persistent, warm-started
    workspace is the point here.
    """

    #: the smallest row capacity of a workspace (a QP has the trust-region box rows plus the witness rows)
    MIN_ROWS = 64

    # polishing off: its "not needed" note goes to stdout whatever verbose says, and the certified re-check,
    # not the QP's last digits, decides
    SETTINGS = dict(verbose=False, eps_abs=1e-6, eps_rel=1e-6, max_iter=4000, polishing=False,
                    warm_starting=True)

    def __init__(self) -> None:
        self._prob: Any = None
        self._prow = self._pcol = np.zeros(0, dtype=int)
        self._nv = 0
        self._cap = 0
        self._spaces: dict[int, tuple[Any, np.ndarray, np.ndarray, int]] = {}  # nv -> (prob, prow, pcol, cap)
        self.setups = 0

    def solve(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, lo: np.ndarray,
              hi: np.ndarray) -> tuple[str, np.ndarray | None]:
        bad, A, lo, hi = _scaled(P, A, lo, hi)
        if bad:
            return bad, None
        nv, nc = A.shape[1], A.shape[0]
        if nv != self._nv and nv in self._spaces:
            self._prob, self._prow, self._pcol, self._cap = self._spaces[nv]
            self._nv = nv
        if self._prob is None or nv != self._nv or nc > self._cap:
            try:
                self._setup(nv, max(2 * nc, self.MIN_ROWS))
            except Exception as exc:  # OSQP raises ValueError and friends on set-up
                self._prob = None
                self._spaces.pop(nv, None)
                return f"solver set-up failed: {exc}", None
        Ap = np.zeros((self._cap, nv))
        Ap[:nc] = A
        lp = np.full(self._cap, -np.inf)
        up = np.full(self._cap, np.inf)
        lp[:nc], up[:nc] = lo, hi
        try:
            self._prob.update(Px=P[self._prow, self._pcol], q=q, Ax=Ap.ravel(order="F"), l=lp, u=up)
            res = self._prob.solve(raise_error=False)
        except Exception as exc:  # OSQP raises ValueError and friends on bad data
            return f"solver exception: {exc}", None
        status = str(res.info.status)
        x = res.x
        # an inaccurate answer is still a candidate: the certified re-check, not the QP, decides
        usable = status in ("solved", "solved inaccurate", "maximum iterations reached")
        if not usable or x is None:
            return status, None
        if not np.isfinite(x).all():
            return f"{status} with a non-finite solution", None
        return status, np.array(x)

    def reserve(self, sizes: Any) -> None:
        """Set up a workspace (``MIN_ROWS`` rows) for each number of variables in ``sizes`` that has none yet,
        ahead of the first problem of that size (:meth:`Planner.prepare` calls it for the sizes its knot sets
        take).  A solve then starts with a numeric update instead of a set-up."""
        for nv in sizes:
            nv = int(nv)
            if nv > 0 and nv not in self._spaces:
                self._setup(nv, self.MIN_ROWS)

    def _setup(self, nv: int, cap: int) -> None:
        P = sp.csc_matrix(np.triu(np.ones((nv, nv))))
        self._pcol = np.repeat(np.arange(nv), np.diff(P.indptr))
        self._prow = P.indices.copy()
        dense = np.ones((cap, nv))
        A = sp.csc_matrix(dense)
        prob = osqp.OSQP(algebra=_algebra())
        prob.setup(P, np.zeros(nv), A, np.full(cap, -np.inf), np.full(cap, np.inf), **self.SETTINGS)
        self._prob, self._nv, self._cap = prob, nv, cap
        self._spaces[nv] = (prob, self._prow, self._pcol, cap)
        self.setups += 1


_ALGEBRA: str | None = None


def _algebra() -> str:
    """OSQP's default linear-algebra backend (its environment variable, else the first that imports), looked
    up once per process: OSQP itself tries to import every backend again at each set-up."""
    global _ALGEBRA
    if _ALGEBRA is None:
        _ALGEBRA = osqp.default_algebra()
    return _ALGEBRA


def _scaled(P: np.ndarray, A: np.ndarray, lo: np.ndarray, hi: np.ndarray
            ) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    """Every row of ``lo ≤ Ax ≤ hi`` scaled to unit norm (both solvers converge faster and judge their
    tolerances alike on well-scaled rows); a zero row is dropped where it holds.  Returns ``(words, A, lo,
    hi)`` with ``words`` non-empty where the problem is already decided (infeasible) or unusable."""
    norms = np.sqrt(np.add.reduce(A * A, axis=1))  # np.linalg.norm(A, axis=1), its operations
    zero = norms <= 1e-12
    if (zero & ((lo > 1e-12) | (hi < -1e-12))).any():
        return "primal infeasible (a constraint no variable can change)", A, lo, hi
    keep = ~zero
    A, lo, hi = A[keep] / norms[keep, None], lo[keep] / norms[keep], hi[keep] / norms[keep]
    if not (np.isfinite(P).all() and np.isfinite(A).all() and not np.isnan(lo).any()
            and not np.isnan(hi).any()):
        return "non-finite problem data", A, lo, hi
    return "", A, lo, hi


class ActiveSetBackend(OSQPBackend):
    """The planner's default QP backend: a dense dual active-set solve (Goldfarb-Idnani,
    :mod:`._dense_qp`) of min ½xᵀPx + qᵀx s.t. lo ≤ Ax ≤ hi, exact to ``TOL`` on the scaled rows, and the
    OSQP workspace of :class:`OSQPBackend` where it cannot conclude (P not numerically definite, its
    iteration cap, an infeasibility certificate too weak to trust).

    The planner's QPs have 7-21 variables and 10-130 rows: there an active-set step is a few microseconds and
    a problem takes tens of them, where OSQP's iterations to 1e-6 take about half a millisecond.  "primal
    infeasible" is answered only with a checked Farkas certificate (see :func:`._dense_qp._infeasible`)."""

    #: the violation [units of x] a constraint (scaled to a unit row) may keep in a solved answer
    TOL = 1e-9

    def __init__(self) -> None:
        super().__init__()
        self.fallbacks = 0  # problems handed to OSQP
        self._kernel = _active_set_kernel()  # compiled (or loaded from numba's cache) here, not in a solve

    def reserve(self, sizes: Any) -> None:
        """Nothing ahead of time while the active-set kernel answers (OSQP, its fallback, took none of the
        benchmark suites' event QPs: a fallback sets its workspace up on first use, about 0.5 ms); without
        numba OSQP answers every problem and its workspaces are set up as :meth:`OSQPBackend.reserve` does."""
        if self._kernel is None:
            super().reserve(sizes)

    def solve(self, P: np.ndarray, q: np.ndarray, A: np.ndarray, lo: np.ndarray,
              hi: np.ndarray) -> tuple[str, np.ndarray | None]:
        if self._kernel is None:  # numba is not installed: OSQP answers
            return super().solve(P, q, A, lo, hi)
        qp_kernel = self._kernel.qp_kernel
        P, q, A = np.asarray(P, dtype=float), np.asarray(q, dtype=float), np.asarray(A, dtype=float)
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        nv = q.shape[0] if q.ndim == 1 else -1
        if not (P.shape == (nv, nv) and A.ndim == 2 and A.shape[1] == nv and lo.shape == hi.shape == A.shape[:1]):
            return super().solve(P, q, A, lo, hi)
        x = np.zeros(nv)
        code, _ = qp_kernel(P, q, A, lo, hi, self.TOL, x)
        if code == self._kernel.SOLVED and np.isfinite(x).all():
            return "solved", x
        if code == self._kernel.INFEASIBLE:
            return "primal infeasible", None
        if code != self._kernel.UNUSABLE:
            self.fallbacks += 1
        return super().solve(P, q, A, lo, hi)  # UNUSABLE data: OSQPBackend words it


_KERNEL: Any = None  # the active-set module once asked for (False: numba is missing)


def _active_set_kernel() -> Any:
    """The compiled active-set module (:mod:`._dense_qp`), warmed up once per process, or None without
    numba."""
    global _KERNEL
    if _KERNEL is None:
        _KERNEL = load("splineopt.planner._dense_qp") or False
    return _KERNEL or None
