"""Tests of splineopt.splines.bspline_basis and splineopt.modify (B-spline corrections).

Oracles: scipy.interpolate.BSpline (basis values, derivatives, the curve before/after a correction),
scipy.optimize.linprog with HiGHS (the S and minmax LPs built independently from BSpline.design_matrix),
a null-space least-squares solve (the L2 correction), and the exact fractions of math.md §3–4.
"""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
from _bspline_oracles import correction_lp_optimum
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline
from scipy.linalg import null_space
from scipy.optimize import linprog

import splineopt as so
import splineopt.modify.bspline_optimal as corr
from splineopt.errors import DomainError, InputError, KnotError, MethodError, ShapeError, SolverError
from splineopt.modify import Correction
from splineopt.modify.bspline_weights import correction_weights
from splineopt.splines.bspline_basis import basis_values, extended_knots, find_span, knot_collocation

ATOL = 1e-12  # exact fractions: the polish solves the vertex equations exactly, so only rounding remains
INTERP = 1e-13  # required |e_i - 1|


def random_times(rng, n, lo=0.1, hi=3.0):
    t0 = rng.uniform(-2, 2)
    return np.concatenate(([t0], t0 + np.cumsum(rng.uniform(lo, hi, n))))


def uniform_tk(n, h=1.0, t0=0.0):
    return extended_knots(t0 + h * np.arange(n + 1))


def design(tk):
    """Dense collocation matrix A[k, r] = N_r(t_k) from scipy (the independent oracle)."""
    t = tk[3:-3]
    return BSpline.design_matrix(t, tk, 3).toarray()


def effect_by_scipy(tk, cw, rng, dof=3):
    """Apply the correction to a random spline with a random m_i; return change at all knots / m_i."""
    n = tk.shape[0] - 7
    c = rng.normal(size=(n + 3, dof))
    m = rng.normal(size=dof) + np.array([1.5, -1.5, 2.0])[:dof]
    c_new = c.copy()
    c_new[cw.indices] += cw.weights[:, None] * m[None, :]
    t = tk[3:-3]
    old, new = BSpline(tk, c, 3), BSpline(tk, c_new, 3)
    return (new(t) - old(t)) / m[None, :], old, new


# --------------------------------------------------------------------------------------------------------
# basis
# --------------------------------------------------------------------------------------------------------


def test_extended_knots_layout():
    t = np.array([0.0, 0.5, 1.7, 2.0, 3.5])
    tk = extended_knots(t)
    np.testing.assert_array_equal(tk, [0, 0, 0, 0, 0.5, 1.7, 2.0, 3.5, 3.5, 3.5, 3.5])
    assert tk.shape == (t.size + 6,)


@pytest.mark.parametrize("bad, exc", [([0.0, 1.0], KnotError), ([0.0, 2.0, 1.0], KnotError),
                                      ([0.0, 1.0, np.nan], Exception), ([[0.0, 1.0, 2.0]], ShapeError)])
def test_extended_knots_rejects(bad, exc):
    with pytest.raises(exc, match="times"):
        extended_knots(bad)


def test_basis_values_match_scipy_all_derivatives():
    rng = np.random.default_rng(483)
    for _ in range(5):
        n = int(rng.integers(2, 9))
        tk = extended_knots(random_times(rng, n))
        for k in range(n):
            s = k + 3
            xs = np.concatenate(([tk[s], tk[s + 1]], rng.uniform(tk[s], tk[s + 1], 4)))
            for nu in range(4):
                for x in xs:
                    got = basis_values(tk, s, x, nu)
                    want = np.empty(4)
                    for m in range(4):
                        c = np.zeros(n + 3)
                        c[k + m] = 1.0
                        # basis_values evaluates the span's own piece, so at its right end it gives the
                        # left limit; scipy takes the next piece there (the 3rd derivative jumps), so ask
                        # scipy one ulp to the left
                        xx = x if x < tk[s + 1] else np.nextafter(x, -np.inf)
                        want[m] = BSpline(tk, c, 3)(xx, nu)
                    scale = max(1.0, np.max(np.abs(want)))
                    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)


def test_basis_values_partition_of_unity_and_derivative_by_finite_difference():
    rng = np.random.default_rng(7)
    tk = extended_knots(random_times(rng, 6))
    for s in range(3, 9):
        x = rng.uniform(tk[s], tk[s + 1])
        assert abs(basis_values(tk, s, x).sum() - 1.0) < 1e-15
        for nu in range(3):
            eps = 1e-6 * (tk[s + 1] - tk[s])
            fd = (basis_values(tk, s, x + eps, nu) - basis_values(tk, s, x - eps, nu)) / (2 * eps)
            np.testing.assert_allclose(basis_values(tk, s, x, nu + 1), fd, rtol=1e-6, atol=1e-6)


def test_knot_collocation_matches_design_matrix():
    rng = np.random.default_rng(11)
    for n in (2, 3, 7):
        tk = extended_knots(random_times(rng, n))
        dm = design(tk)
        for k in range(n + 1):
            rows, vals = knot_collocation(tk, k)
            line = np.zeros(n + 3)
            line[rows] = vals
            np.testing.assert_allclose(line, dm[k], rtol=0, atol=1e-15)
            want = [0] if k == 0 else [n + 2] if k == n else [k, k + 1, k + 2]
            np.testing.assert_array_equal(rows, want)


def test_find_span():
    tk = extended_knots([0.0, 1.0, 3.0, 4.0])
    assert [find_span(tk, x) for x in (-1.0, 0.0, 0.5, 1.0, 2.9, 3.0, 4.0, 5.0)] == [3, 3, 3, 4, 4, 5, 5, 5]


def test_basis_bad_arguments():
    tk = uniform_tk(4)
    with pytest.raises(DomainError, match="span"):
        basis_values(tk, 2, 0.0)
    with pytest.raises(DomainError, match="span"):
        basis_values(tk, 7, 0.0)
    with pytest.raises(InputError, match="span"):
        basis_values(tk, 3.0, 0.0)
    with pytest.raises(DomainError, match="nu"):
        basis_values(tk, 3, 0.0, 4)
    with pytest.raises(DomainError, match="k must"):
        knot_collocation(tk, 5)


# --------------------------------------------------------------------------------------------------------
# exact values on uniform knots (math.md §3–4)
# --------------------------------------------------------------------------------------------------------

UNIFORM = [(20, 1.0, 0.0), (14, 0.37, -3.1), (12, 2.5, 100.0)]


def effects_rel(cw):
    return {int(k) - cw.knot: float(e) for k, e in zip(cw.effect_knots, cw.effects, strict=True)}


def check_effects(cw, want):
    got = effects_rel(cw)
    assert set(got) == set(want) | {0}
    assert got[0] == 1.0
    for j, v in want.items():
        assert abs(got[j] - v) <= ATOL, (j, got[j], v)


@pytest.mark.parametrize("n, h, t0", UNIFORM)
def test_uniform_one_and_three_point(n, h, t0):
    tk = uniform_tk(n, h, t0)
    i = n // 2
    cw = correction_weights(tk, i, method="one-point")
    np.testing.assert_array_equal(cw.indices, [i + 1])
    np.testing.assert_allclose(cw.weights, [3 / 2], rtol=0, atol=ATOL)
    check_effects(cw, {-1: 1 / 4, 1: 1 / 4})
    assert cw.span == (tk[i + 1], tk[i + 5]) == (t0 + h * (i - 2), t0 + h * (i + 2))

    cw = correction_weights(tk, i, method="three-point")
    np.testing.assert_array_equal(cw.indices, [i, i + 1, i + 2])
    np.testing.assert_allclose(cw.weights, [-3 / 8, 27 / 16, -3 / 8], rtol=0, atol=ATOL)
    check_effects(cw, {-2: -1 / 16, -1: 1 / 32, 1: 1 / 32, 2: -1 / 16})
    assert np.isclose(cw.span[0], t0 + h * (i - 3)) and np.isclose(cw.span[1], t0 + h * (i + 3))


THEOREM1 = [3 / 26, -6 / 13, 45 / 26, -6 / 13, 3 / 26]
THEOREM1_EFFECTS = {-3: 1 / 52, -2: 0.0, -1: 0.0, 1: 0.0, 2: 0.0, 3: 1 / 52}


@pytest.mark.parametrize("n, h, t0", UNIFORM)
def test_uniform_five_point_and_optimal(n, h, t0):
    tk = uniform_tk(n, h, t0)
    i = n // 2
    for method in ("five-point", "optimal"):
        cw = correction_weights(tk, i, method=method, criterion="S", window=2)
        np.testing.assert_array_equal(cw.indices, np.arange(i - 1, i + 4))
        np.testing.assert_allclose(cw.weights, THEOREM1, rtol=0, atol=ATOL)
        check_effects(cw, THEOREM1_EFFECTS)

    cw = correction_weights(tk, i, method="optimal", criterion="minmax", window=2)
    np.testing.assert_allclose(cw.weights, [3 / 35, -3 / 7, 12 / 7, -3 / 7, 3 / 35], rtol=0, atol=ATOL)
    e = effects_rel(cw)
    for j in (-3, -2, -1, 1, 2, 3):
        assert abs(abs(e[j]) - 1 / 70) <= ATOL

    cw = correction_weights(tk, i, method="optimal", criterion="S", window=1)
    np.testing.assert_array_equal(cw.indices, [i, i + 1, i + 2])
    np.testing.assert_allclose(cw.weights, [-3 / 7, 12 / 7, -3 / 7], rtol=0, atol=ATOL)
    check_effects(cw, {-2: -1 / 14, -1: 0.0, 1: 0.0, 2: -1 / 14})

    cw = correction_weights(tk, i, method="optimal", criterion="minmax", window=1)
    np.testing.assert_allclose(cw.weights, [-1 / 3, 5 / 3, -1 / 3], rtol=0, atol=ATOL)
    e = effects_rel(cw)
    for j in (-2, -1, 1, 2):
        assert abs(abs(e[j]) - 1 / 18) <= ATOL


@pytest.mark.parametrize("window, s_opt", [(1, 1 / 7), (2, 1 / 26)])
def test_uniform_S_optimum_is_unique_so_theorem1_is_honest(window, s_opt):
    """On uniform knots the S-LP's optimal face is one point (checked with HiGHS): no tie is broken."""
    n, i = 16, 8
    tk = uniform_tk(n)
    A = design(tk)
    W = np.arange(i + 1 - window, i + 2 + window)
    K = [k for k in range(n + 1) if k != i and np.any(A[k, W] != 0)]
    AK, a = A[np.ix_(K, W)], A[i, W]
    p, q = W.size, len(K)
    # x = [delta, s]
    G = np.block([[AK, -np.eye(q)], [-AK, -np.eye(q)]])
    Aeq = np.concatenate((a, np.zeros(q)))[None]
    c = np.concatenate((np.zeros(p), np.ones(q)))
    res = linprog(c, A_ub=G, b_ub=np.zeros(2 * q), A_eq=Aeq, b_eq=[1.0], bounds=(None, None), method="highs")
    assert res.status == 0 and abs(res.fun - s_opt) < 1e-12
    # optimal face: objective <= optimum (+ rounding); min and max of every delta_j over it coincide
    G2 = np.vstack((G, c))
    h2 = np.concatenate((np.zeros(2 * q), [s_opt * (1 + 1e-12)]))
    for j in range(p):
        e = np.zeros(p + q)
        e[j] = 1.0
        lo = linprog(e, A_ub=G2, b_ub=h2, A_eq=Aeq, b_eq=[1.0], bounds=(None, None), method="highs")
        hi = linprog(-e, A_ub=G2, b_ub=h2, A_eq=Aeq, b_eq=[1.0], bounds=(None, None), method="highs")
        assert lo.status == 0 and hi.status == 0
        assert -hi.fun - lo.fun < 1e-8


# --------------------------------------------------------------------------------------------------------
# non-uniform knots: effects against scipy, optimality against HiGHS
# --------------------------------------------------------------------------------------------------------


def valid_methods(n, i):
    out = [("one-point", None, 2)]
    if 2 <= i <= n - 2:
        out.append(("three-point", None, 2))
    for crit in ("S", "minmax", "L2"):
        for w in (1, 2, 3):
            out.append(("optimal", crit, w))
    return out


def check_against_scipy(tk, cw, rng):
    n = tk.shape[0] - 7
    i = cw.knot
    change, old, new = effect_by_scipy(tk, cw, rng)
    # the displaced knot is interpolated: change is exactly m_i (per unit: 1) for every joint
    assert np.max(np.abs(change[i] - 1.0)) <= INTERP
    # reported effects equal the real change; other knots do not move
    full = np.zeros(n + 1)
    full[cw.effect_knots] = cw.effects
    np.testing.assert_allclose(change, np.repeat(full[:, None], change.shape[1], axis=1), rtol=0, atol=1e-12)
    # the curve is unchanged outside the reported span
    xs = np.linspace(tk[0], tk[-1], 801)
    # (the span is open; at a domain end inside its closure, i.e. knot 0 or n moved, the curve changes)
    out = ((xs <= cw.span[0]) & (xs > tk[0])) | ((xs >= cw.span[1]) & (xs < tk[-1]))
    assert np.max(np.abs(new(xs[out]) - old(xs[out])), initial=0.0) <= 1e-12
    # end velocities are kept unless the end knot itself moved
    for end in (0, n):
        if i != end:
            assert np.max(np.abs(new(tk[3 + end], 1) - old(tk[3 + end], 1))) <= 1e-10


def test_every_method_interpolates_on_random_knots():
    rng = np.random.default_rng(2024)
    for _ in range(6):
        n = int(rng.integers(4, 12))
        tk = extended_knots(random_times(rng, n))
        for i in range(n + 1):
            for method, crit, w in valid_methods(n, i):
                cw = correction_weights(tk, i, method=method, criterion=crit or "S", window=w)
                assert isinstance(cw, Correction)
                assert cw.method == method and cw.criterion == crit
                check_against_scipy(tk, cw, rng)
                if method == "optimal" and 0 < i < n:
                    assert not set(cw.indices.tolist()) & {0, 1, n + 1, n + 2}


def lp_oracle(tk, i, rows, criterion):
    """The S / minmax LP over ``rows`` built from scipy's design matrix, solved by HiGHS."""
    A = design(tk)
    K = [k for k in range(A.shape[0]) if k != i and np.any(A[k, rows] != 0)]
    return correction_lp_optimum(A[np.ix_(K, rows)], A[i, rows], criterion)


def others(cw):
    return cw.effects[cw.effect_knots != cw.knot]


@pytest.mark.parametrize("criterion, objective", [("S", lambda e: np.sum(np.abs(e))),
                                                  ("minmax", lambda e: np.max(np.abs(e)))])
def test_lp_criteria_match_highs_and_beat_eq16(criterion, objective):
    rng = np.random.default_rng(99)
    for _ in range(8):
        n = int(rng.integers(6, 14))
        tk = extended_knots(random_times(rng, n, 0.05, 4.0))
        for i in range(2, n - 1):
            for window in (1, 2, 3):
                cw = correction_weights(tk, i, method="optimal", criterion=criterion, window=window)
                want_rows = np.arange(max(2, i + 1 - window), min(n, i + 1 + window) + 1)
                got = objective(others(cw))
                oracle = lp_oracle(tk, i, want_rows, criterion)
                assert abs(got - oracle) <= 1e-9 * max(1.0, oracle), (i, window, got, oracle)
                if 2 <= i <= n - 2:
                    three = correction_weights(tk, i, method="three-point")
                    assert got <= objective(others(three)) + 1e-12
                one = correction_weights(tk, i, method="one-point")
                assert got <= objective(others(one)) + 1e-12


def test_l2_matches_null_space_least_squares():
    rng = np.random.default_rng(5)
    for _ in range(8):
        n = int(rng.integers(5, 12))
        tk = extended_knots(random_times(rng, n, 0.05, 4.0))
        A = design(tk)
        for i in range(1, n):
            cw = correction_weights(tk, i, method="optimal", criterion="L2", window=2)
            rows = cw.indices
            K = [k for k in range(n + 1) if k != i and np.any(A[k, rows] != 0)]
            AK, a = A[np.ix_(K, rows)], A[i, rows]
            d0 = a / (a @ a)
            Z = null_space(a[None])
            if Z.shape[1]:
                y = np.linalg.lstsq(AK @ Z, -AK @ d0, rcond=None)[0]
                d_ref = d0 + Z @ y
            else:
                d_ref = d0
            np.testing.assert_allclose(cw.weights, d_ref, rtol=0, atol=1e-10)
            # and no feasible perturbation lowers the objective
            f = np.sum((AK @ cw.weights) ** 2)
            for _ in range(5):
                if Z.shape[1]:
                    d = cw.weights + Z @ rng.normal(scale=1e-3, size=Z.shape[1])
                    assert np.sum((AK @ d) ** 2) >= f - 1e-15


# --------------------------------------------------------------------------------------------------------
# where the fixed methods refuse, ends, min_row
# --------------------------------------------------------------------------------------------------------


def test_five_point_refuses_non_uniform_and_near_ends():
    t = np.arange(15.0)
    t[9] += 1e-6
    tk = extended_knots(t)
    with pytest.raises(MethodError, match="uniformly spaced.*optimal"):
        correction_weights(tk, 7, method="five-point")
    cw = correction_weights(tk, 3, method="optimal")  # the optimal method works there
    assert cw.effects[cw.effect_knots == 3][0] == 1.0
    tk = uniform_tk(14)
    for i in (1, 2, 3, 11, 12, 13):
        with pytest.raises(MethodError, match=r"4 <= i <= n-4.*optimal"):
            correction_weights(tk, i, method="five-point")
    correction_weights(tk, 4, method="five-point")
    correction_weights(tk, 10, method="five-point")


def test_five_point_accepts_rounding_level_uniformity():
    t = 0.1 * np.arange(13)  # not exactly uniform in binary
    cw = correction_weights(extended_knots(t), 6, method="five-point")
    np.testing.assert_allclose(cw.weights, THEOREM1, rtol=0, atol=ATOL)


def test_three_point_refuses_next_to_ends():
    tk = uniform_tk(8)
    for i, row in ((1, 1), (7, 9)):
        with pytest.raises(MethodError, match=rf"row {row} .*velocity.*optimal"):
            correction_weights(tk, i, method="three-point")


@pytest.mark.parametrize("method", ["one-point", "three-point", "five-point", "optimal"])
def test_end_knots(method):
    rng = np.random.default_rng(3)
    t = random_times(rng, 9)
    tk = extended_knots(t)
    n = 9
    for i, row, dv in ((0, 0, -3 / (t[1] - t[0])), (n, n + 2, 3 / (t[n] - t[n - 1]))):
        cw = correction_weights(tk, i, method=method)
        np.testing.assert_array_equal(cw.indices, [row])
        np.testing.assert_array_equal(cw.weights, [1.0])
        np.testing.assert_array_equal(cw.effect_knots, [i])
        assert "velocity" in cw.note
        change, old, new = effect_by_scipy(tk, cw, rng, dof=1)
        assert np.max(np.abs(change[i] - 1.0)) <= INTERP
        assert np.max(np.abs(np.delete(change, i, axis=0))) == 0.0
        m = (new(t[i]) - old(t[i]))[0]
        np.testing.assert_allclose(new(t[i], 1) - old(t[i], 1), dv * m, rtol=1e-12)


def test_min_row_is_honoured():
    rng = np.random.default_rng(17)
    tk = extended_knots(random_times(rng, 12))
    n = 12
    for i in range(3, n):
        for min_row in (i - 1, i, i + 1, i + 2):
            if min_row > n:  # rows n+1, n+2 are never admissible: nothing left
                with pytest.raises(MethodError, match=f"knot {i} cannot be corrected with min_row={min_row}"):
                    correction_weights(tk, i, method="optimal", min_row=min_row)
                continue
            for crit in ("S", "minmax", "L2"):
                cw = correction_weights(tk, i, method="optimal", criterion=crit, window=2, min_row=min_row)
                assert cw.indices.min() >= min_row
                if min_row > i - 1:
                    assert "min_row" in cw.note
                change, old, new = effect_by_scipy(tk, cw, rng)
                assert np.max(np.abs(change[i] - 1.0)) <= INTERP
                xs = np.linspace(tk[0], tk[min_row], 200)
                assert np.max(np.abs(new(xs) - old(xs))) <= 1e-12
        with pytest.raises(MethodError, match=rf"knot {i} .*min_row={i + 3}"):
            correction_weights(tk, i, method="optimal", min_row=i + 3)
        with pytest.raises(MethodError, match="min_row"):
            correction_weights(tk, i, method="one-point", min_row=i + 2)
    with pytest.raises(MethodError, match="min_row"):
        correction_weights(tk, 0, method="optimal", min_row=1)


def test_window_shrunk_near_ends_is_noted():
    tk = uniform_tk(10)
    cw = correction_weights(tk, 1, method="optimal", window=3)
    assert cw.indices.min() >= 2 and "shrunk on the left" in cw.note and "d_0" in cw.note
    cw = correction_weights(tk, 9, method="optimal", window=3)
    assert cw.indices.max() <= 10 and "shrunk on the right" in cw.note
    cw = correction_weights(tk, 5, method="optimal", window=2)
    assert "shrunk" not in cw.note


def test_smallest_knot_vector():
    tk = extended_knots([0.0, 0.7, 2.0])  # n = 2: only row 2 is admissible at knot 1
    for crit in ("S", "minmax", "L2"):
        cw = correction_weights(tk, 1, method="optimal", criterion=crit)
        np.testing.assert_array_equal(cw.indices, [2])
        np.testing.assert_array_equal(cw.effect_knots, [1])
        check_against_scipy(tk, cw, np.random.default_rng(0))


def test_results_are_read_only():
    cw = correction_weights(uniform_tk(10), 5, method="optimal")
    for arr in (cw.indices, cw.weights, cw.effect_knots, cw.effects):
        with pytest.raises(ValueError):
            arr[0] = 0
    with pytest.raises(AttributeError):
        cw.knot = 3


# --------------------------------------------------------------------------------------------------------
# solver failures and the polish fallback
# --------------------------------------------------------------------------------------------------------


class _Info:
    status = "primal infeasible"


def test_solver_not_found_raises_solver_error(monkeypatch):
    monkeypatch.setattr(corr, "CLOSED_FORM", False)  # the exact vertex enumeration would need no solver

    def fake(problem, solver, **kwargs):
        sol = qpsolvers.Solution(problem)
        sol.found = False
        sol.x = np.full(problem.q.shape, np.nan)
        sol.extras = {"info": _Info()}
        return sol

    monkeypatch.setattr(qpsolvers, "solve_problem", fake)
    with pytest.raises(SolverError, match="primal infeasible") as err:
        correction_weights(uniform_tk(10), 5, method="optimal", criterion="minmax")
    assert err.value.status == "primal infeasible"


def test_solver_non_finite_and_exception(monkeypatch):
    monkeypatch.setattr(corr, "CLOSED_FORM", False)

    def nan_x(problem, solver, **kwargs):
        sol = qpsolvers.Solution(problem)
        sol.found = True
        sol.x = np.full(problem.q.shape, np.inf)
        return sol

    monkeypatch.setattr(qpsolvers, "solve_problem", nan_x)
    with pytest.raises(SolverError, match="did not find") as err:
        correction_weights(uniform_tk(10), 5, method="optimal", criterion="S")
    assert isinstance(err.value.status, str)

    def boom(problem, solver, **kwargs):
        raise RuntimeError("backend exploded")

    monkeypatch.setattr(qpsolvers, "solve_problem", boom)
    with pytest.raises(SolverError, match="backend exploded") as err:
        correction_weights(uniform_tk(10), 5, method="optimal", criterion="S")
    assert err.value.status == "RuntimeError"


def test_polish_fallback_still_interpolates(monkeypatch):
    monkeypatch.setattr(corr, "CLOSED_FORM", False)  # the LP path and its polish
    monkeypatch.setattr(corr, "_try_solve", lambda B, rhs: None)
    rng = np.random.default_rng(8)
    tk = extended_knots(random_times(rng, 10))
    for crit in ("S", "minmax"):
        cw = correction_weights(tk, 5, method="optimal", criterion=crit)
        assert "polish" in cw.note
        check_against_scipy(tk, cw, rng)


def test_polish_recovers_vertex_from_inaccurate_solver(monkeypatch):
    """A solver answer off by 1e-7 is polished to the exact Theorem 1 vertex."""
    monkeypatch.setattr(corr, "CLOSED_FORM", False)
    real = qpsolvers.solve_problem

    def noisy(problem, solver, **kwargs):
        sol = real(problem, solver, **kwargs)
        sol.x = sol.x + 1e-7 * np.random.default_rng(1).normal(size=sol.x.shape)
        return sol

    monkeypatch.setattr(qpsolvers, "solve_problem", noisy)
    cw = correction_weights(uniform_tk(12), 6, method="optimal", criterion="S")
    np.testing.assert_allclose(cw.weights, THEOREM1, rtol=0, atol=ATOL)
    assert "polish" not in cw.note


# --------------------------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------------------------


def test_bad_input():
    tk = uniform_tk(8)
    with pytest.raises(InputError, match="i must be an integer"):
        correction_weights(tk, 2.0, method="optimal")
    with pytest.raises(DomainError, match=r"i must be a knot index in 0\.\.8"):
        correction_weights(tk, 9, method="optimal")
    with pytest.raises(DomainError, match="i must"):
        correction_weights(tk, -1, method="optimal")
    with pytest.raises(MethodError, match="'optimal', 'one-point', 'three-point', 'five-point'"):
        correction_weights(tk, 3, method="two-point")
    with pytest.raises(MethodError, match="'S', 'minmax', 'L2'"):
        correction_weights(tk, 3, method="optimal", criterion="L1")
    with pytest.raises(DomainError, match="window must be >= 1"):
        correction_weights(tk, 3, method="optimal", window=0)
    with pytest.raises(InputError, match="window must be an integer"):
        correction_weights(tk, 3, method="optimal", window=1.5)
    with pytest.raises(DomainError, match="min_row"):
        correction_weights(tk, 3, method="optimal", min_row=-1)
    with pytest.raises(MethodError, match=r"qpsolvers.available_solvers.*'osqp'"):
        correction_weights(tk, 3, method="optimal", solver="no-such-solver")
    with pytest.raises(ShapeError, match="tk"):
        correction_weights(tk[:8], 1, method="optimal")
    with pytest.raises(KnotError, match="tk must repeat"):
        correction_weights(tk[1:], 1, method="optimal")
    bad = tk.copy()
    bad[6] = bad[5]
    with pytest.raises(KnotError, match="strictly increasing"):
        correction_weights(bad, 3, method="optimal")


# --------------------------------------------------------------------------------------------------------
# property test
# --------------------------------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    intervals=st.lists(st.floats(0.02, 5.0), min_size=2, max_size=14),
    data=st.data(),
)
def test_property_random_knot_vectors(intervals, data):
    t = np.concatenate(([0.0], np.cumsum(intervals)))
    tk = extended_knots(t)
    n = t.size - 1
    i = data.draw(st.integers(0, n), label="i")
    crit = data.draw(st.sampled_from(["S", "minmax", "L2"]), label="criterion")
    window = data.draw(st.integers(1, 4), label="window")
    min_row = data.draw(st.integers(0, i + 1), label="min_row") if 0 < i < n else 0
    try:
        cw = correction_weights(tk, i, method="optimal", criterion=crit, window=window, min_row=min_row)
    except MethodError as exc:  # only legitimate when no admissible row reaches knot i
        assert "no admissible control row" in str(exc)
        assert max(2, min_row, i + 1 - window) > min(n, i + 2)
        return
    assert cw.indices.min() >= min_row
    assert np.all(np.diff(cw.indices) > 0) and np.all(np.diff(cw.effect_knots) > 0)
    if 0 < i < n:
        assert cw.indices.min() >= 2 and cw.indices.max() <= n
    assert cw.span == (tk[cw.indices.min()], tk[cw.indices.max() + 4])
    check_against_scipy(tk, cw, np.random.default_rng(i))


def test_lp_at_osqp_iteration_limit_is_solved_exactly():
    """A degenerate S-LP on which OSQP stops at its iteration limit (with every retry): the exact simplex
    fallback answers it, and the correction still interpolates and matches scipy."""
    t = np.concatenate(([0.0], np.cumsum([1, 1, 1, 1, 1, 1, 0.125, 1, 0.15625, 1, 3, 5.0])))
    tk = extended_knots(t)
    cw = correction_weights(tk, 9, method="optimal", criterion="S", window=1)
    assert cw.effects[cw.effect_knots == 9][0] == 1.0
    check_against_scipy(tk, cw, np.random.default_rng(9))


def test_band_superposition_equals_the_knot_by_knot_one(monkeypatch):
    """Knot sets of 4 or more (a planner's bands) go through kept dense maps: the same trajectory as the
    superposition knot by knot (to 1e-13), the same changed span, for every B-spline method, with and without
    t_now; the maps kept are bounded."""
    import splineopt.modify.bspline as bmod
    from splineopt.splines.lineage import BAND_CACHE_ENTRIES

    rng = np.random.default_rng(17)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.05, 0.15, 199)])
    q = np.cumsum(rng.normal(size=(200, 3)) * 0.02, axis=0)
    base = so.plan(t, q, engine="bspline")
    ts = np.linspace(t[0], t[-1], 2001)
    cases = []
    for trial in range(30):
        lo = int(rng.integers(5, 150))
        knots = sorted(set(int(k) for k in rng.integers(lo, lo + 40, int(rng.integers(4, 30)))))
        if len(knots) < 4:
            continue
        method = ["one-point", "three-point", "optimal"][trial % 3]
        t_now = float(t[knots[0] - 3]) if trial % 2 else None
        cases.append((knots, rng.normal(0.0, 0.05, (len(knots), 3)), method, t_now))
    got = []
    for knots, disp, method, t_now in cases:
        try:
            got.append(base.modify(knots, disp, method=method, t_now=t_now))
        except MethodError as exc:
            got.append(exc)
    assert len(base._ctx.bands) <= BAND_CACHE_ENTRIES
    monkeypatch.setattr(bmod, "_SUPERPOSE_MIN", 10**9)
    compared = 0
    for (knots, disp, method, t_now), new in zip(cases, got):
        try:
            ref = base.modify(knots, disp, method=method, t_now=t_now)
        except MethodError as exc:
            assert isinstance(new, MethodError) and str(new) == str(exc)
            continue
        assert new.changed_span == ref.changed_span
        for nu in range(3):
            np.testing.assert_allclose(new(ts, nu), ref(ts, nu), rtol=0.0, atol=1e-13 * 10 ** nu)
        np.testing.assert_allclose(new.control_points, ref.control_points, rtol=0.0, atol=1e-13)
        compared += 1
    assert compared > 15
