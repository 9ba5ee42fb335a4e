"""The planner's default QP backend (:class:`splineopt.planner.qp.ActiveSetBackend`): a dense dual active-set
solver checked against OSQP run to tight tolerances with polishing, and against the KKT conditions (the
multipliers of its active rows found independently by non-negative least squares)."""

from __future__ import annotations

import numpy as np
import osqp
import pytest
import scipy.sparse as sp
from scipy.optimize import nnls

import splineopt as so
from splineopt.demo import avoid as demo_avoid
from splineopt.planner import Planner
from splineopt.planner import qp as qp_mod
from splineopt.planner.qp import ActiveSetBackend, OSQPBackend


def _reference(P, q, A, lo, hi):
    """OSQP to 1e-10 with polishing: ``(status, x)``."""
    ref = osqp.OSQP()
    ref.setup(sp.csc_matrix(np.triu(P)), q, sp.csc_matrix(A), lo, hi, verbose=False, eps_abs=1e-10,
              eps_rel=1e-10, eps_prim_inf=1e-9, max_iter=400000, polishing=True)
    r = ref.solve(raise_error=False)
    return str(r.info.status), r.x


def _kkt_residual(P, q, A, lo, hi, x, active_tol=1e-7):
    """Stationarity residual ‖Px + q - Σ λᵢ nᵢ‖ with λ ≥ 0 on the rows active at x (n the inward normal of
    the active side), found by NNLS, relative to ‖Px + q‖ + 1."""
    g = P @ x + q
    normals = []
    scale = np.linalg.norm(A, axis=1)
    s = A @ x
    for i in range(A.shape[0]):
        if np.isfinite(lo[i]) and s[i] - lo[i] <= active_tol * scale[i]:
            normals.append(A[i] / scale[i])
        if np.isfinite(hi[i]) and hi[i] - s[i] <= active_tol * scale[i]:
            normals.append(-A[i] / scale[i])
    if not normals:
        return np.linalg.norm(g) / (np.linalg.norm(g) + 1.0)
    N = np.array(normals).T
    _, res = nnls(N, g)
    return res / (np.linalg.norm(g) + 1.0)


def _problem(rng, nv, nc, feasible=True, planner_like=False):
    if planner_like:  # the planner's objective: a Kronecker product of a Gram matrix and joint weights
        k = nv // 7
        Phi = rng.normal(size=(20, k))
        G = Phi.T @ Phi / 20
        G += 1e-9 * np.trace(G) * np.eye(k)
        P = 2.0 * np.kron(G, np.diag(rng.uniform(0.5, 2.0, 7)))
        q = np.zeros(nv)
    else:
        B = rng.normal(size=(nv, nv))
        P = B @ B.T + 0.05 * np.eye(nv)
        q = rng.normal(size=nv)
    A = rng.normal(size=(nc, nv)) * rng.uniform(0.01, 10.0, size=(nc, 1))
    if feasible:
        x0 = rng.uniform(-0.5, 0.5, nv)
        lo = A @ x0 - np.abs(rng.normal(size=nc)) * rng.choice([0.0, 1.0], size=nc, p=[0.2, 0.8])
        hi = np.where(rng.random(nc) < 0.3, A @ x0 + np.abs(rng.normal(size=nc)), np.inf)
    else:
        lo = rng.normal(size=nc) + 2.0
        hi = np.full(nc, np.inf)
    M = rng.uniform(-0.2, 0.2, nv)  # a trust region around a current point, as the planner adds
    A = np.vstack([A, np.eye(nv)])
    lo = np.concatenate([lo, M - 1.0])
    hi = np.concatenate([hi, M + 1.0])
    return P, q, A, lo, hi


@pytest.mark.parametrize("planner_like", [False, True])
def test_answers_equal_osqp_and_satisfy_kkt(planner_like):
    rng = np.random.default_rng(5 if planner_like else 4)
    backend = ActiveSetBackend()
    seen = {"solved": 0, "primal infeasible": 0}
    for trial in range(300):
        nv = int(rng.choice([7, 14, 21]))
        P, q, A, lo, hi = _problem(rng, nv, int(rng.integers(3, 120)), feasible=rng.random() < 0.75,
                                   planner_like=planner_like)
        copies = [a.copy() for a in (P, q, A, lo, hi)]
        status, x = backend.solve(P, q, A, lo, hi)
        for a, b in zip(copies, (P, q, A, lo, hi)):
            np.testing.assert_array_equal(a, b)  # nothing the caller passes is modified
        ref_status, ref = _reference(P, q, A, lo, hi)
        assert status in seen, status
        seen[status] += 1
        if status == "primal infeasible":
            assert ref_status == "primal infeasible", trial
            continue
        assert ref_status == "solved", (trial, ref_status)
        scale = np.linalg.norm(A, axis=1)
        assert np.all(A @ x >= lo - 1e-8 * scale) and np.all(A @ x <= hi + 1e-8 * scale), trial
        f, fr = 0.5 * x @ P @ x + q @ x, 0.5 * ref @ P @ ref + q @ ref
        assert f <= fr + 1e-7 * (1.0 + abs(fr)), (trial, f, fr)
        assert _kkt_residual(P, q, A, lo, hi, x) <= 1e-6, trial
    assert seen["solved"] > 150 and seen["primal infeasible"] > 20
    assert backend.fallbacks == 0


def test_degenerate_rows():
    """Duplicated rows, equality rows (lo = hi), opposite rows and zero rows that hold."""
    rng = np.random.default_rng(8)
    backend = ActiveSetBackend()
    for trial in range(100):
        nv = 7
        P, q, A, lo, hi = _problem(rng, nv, 12)
        A = np.vstack([A, A[:3], -A[3:5], np.zeros((1, nv))])
        lo = np.concatenate([lo, lo[:3], -hi[3:5], [-1.0]])
        hi = np.concatenate([hi, hi[:3], -lo[3:5], [1.0]])
        e = A[0] @ rng.uniform(-0.2, 0.2, nv)  # an equality row through a point of the trust region
        A = np.vstack([A, A[0]])
        lo, hi = np.concatenate([lo, [e]]), np.concatenate([hi, [e]])
        status, x = backend.solve(P, q, A, lo, hi)
        ref_status, ref = _reference(P, q, A, lo, hi)
        if ref_status == "solved":
            assert status == "solved", trial
            assert abs(A[-1] @ x - e) <= 1e-8 * np.linalg.norm(A[-1])
            f, fr = 0.5 * x @ P @ x + q @ x, 0.5 * ref @ P @ ref + q @ ref
            assert f <= fr + 1e-7 * (1.0 + abs(fr))
        else:
            assert status != "solved" or ref_status != "primal infeasible", trial


def test_a_zero_row_that_cannot_hold_and_non_finite_data():
    backend = ActiveSetBackend()
    P, q = np.eye(2), np.zeros(2)
    status, x = backend.solve(P, q, np.array([[0.0, 0.0]]), np.array([1.0]), np.array([np.inf]))
    assert x is None and "primal infeasible" in status
    status, x = backend.solve(P, q, np.array([[1.0, np.nan]]), np.array([1.0]), np.array([np.inf]))
    assert x is None and "non-finite" in status
    status, x = backend.solve(P, q, np.array([[1.0, 0.0]]), np.array([np.nan]), np.array([np.inf]))
    assert x is None and "non-finite" in status
    assert backend.fallbacks == 0


def test_a_non_definite_objective_goes_to_osqp():
    """P with a zero eigenvalue: the active-set solver cannot factor it, OSQP answers (a bounded LP-like
    problem: the box decides)."""
    backend = ActiveSetBackend()
    P = np.diag([1.0, 0.0])
    status, x = backend.solve(P, np.array([0.0, 1.0]), np.eye(2), np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    assert backend.fallbacks == 1
    assert status == "solved" and abs(x[1] + 1.0) <= 1e-3


def test_the_iteration_cap_goes_to_osqp(monkeypatch):
    """An undecided kernel (its iteration cap) hands the problem to the OSQP workspace, whose answer is
    returned."""
    backend = ActiveSetBackend()
    kernel = backend._kernel

    class Undecided:
        SOLVED, INFEASIBLE, UNDECIDED, UNUSABLE = kernel.SOLVED, kernel.INFEASIBLE, kernel.UNDECIDED, \
            kernel.UNUSABLE

        @staticmethod
        def qp_kernel(*a):
            return kernel.UNDECIDED, 10**6

    backend._kernel = Undecided
    rng = np.random.default_rng(2)
    P, q, A, lo, hi = _problem(rng, 7, 20)
    status, x = backend.solve(P, q, A, lo, hi)
    assert backend.fallbacks == 1 and backend.setups == 1
    ref_status, ref = OSQPBackend().solve(P, q, A, lo, hi)
    assert status == ref_status and np.allclose(x, ref)


def test_without_numba_osqp_answers(monkeypatch):
    monkeypatch.setattr(qp_mod, "_KERNEL", False)
    backend = ActiveSetBackend()
    assert backend._kernel is None
    rng = np.random.default_rng(3)
    P, q, A, lo, hi = _problem(rng, 7, 20)
    status, x = backend.solve(P, q, A, lo, hi)
    assert status == "solved" and backend.setups == 1


def test_the_planners_own_problems():
    """Every QP a planner solves on the demo scenes of both arms: the active-set answer is feasible and no
    worse than OSQP's polished one (the status the same), and both planners certify."""
    problems = []

    class Recording(ActiveSetBackend):
        def solve(self, *a):
            problems.append([np.array(x, copy=True) for x in a])
            return super().solve(*a)

    for name in ("arm7", "planar4"):
        st = demo_avoid.setup(name)
        res = Planner(st.robot, st.scene, margin=0.02, qp=Recording()).avoid(st.trajectory, t_now=st.spec.t_now)
        assert res.status is so.Status.MODIFIED and res.certified
    assert len(problems) >= 2
    backend = ActiveSetBackend()
    for P, q, A, lo, hi in problems:
        status, x = backend.solve(P, q, A, lo, hi)
        ref_status, ref = _reference(P, q, A, lo, hi)
        assert status == ref_status
        if status == "solved":
            scale = np.linalg.norm(A, axis=1)
            assert np.all(A @ x >= lo - 1e-8 * scale) and np.all(A @ x <= hi + 1e-8 * scale)
            assert 0.5 * x @ P @ x <= 0.5 * ref @ P @ ref + 1e-7 * (1.0 + 0.5 * ref @ P @ ref)
