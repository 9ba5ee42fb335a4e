"""Tests of the trigonometric-spline kernel (splineopt.splines.trig / trig_jerk / trig_bounds) against oracles.

Oracles: the full 2m×2m system of eq. 5 solved directly, eq. 5 evaluated literally (paper_evaluate), finite
differences, scipy.integrate.quad, Gauss-Legendre quadrature + scipy.optimize.minimize, a dense solve of the
normal equations, the closed-form determinants and jerk Gram matrix of math.md §1, and an exact (rational)
expansion of the half-angle basis in the midpoint trig basis.
"""

from __future__ import annotations

import math
import warnings
from fractions import Fraction

import _trig_oracles as oracle
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad
from scipy.optimize import minimize

from splineopt.errors import (
    DomainError,
    IllConditionedWarning,
    InputError,
    KnotError,
    NonFiniteError,
    ShapeError,
)
from splineopt.splines import trig as tr
from splineopt.splines import trig_bounds, trig_jerk

EPS = np.finfo(float).eps
ORDERS = (3, 4)


# --- helpers (independent of the module's formulas) -----------------------------------------------------


def full_system(m: int, theta: float, last: str = "phase") -> np.ndarray:
    """The 2m×2m constraint matrix of eq. 5, columns a0, a1..a_{m−1}, b1..b_{m−1}, a_m, phase added in
    floating point; ``last`` = "phase" (eq. 5), "sin" (sin mt) or "cos" (cos mt)."""
    rows = []
    for t in (0.0, theta):
        for r in range(m):
            ph = r * math.pi / 2
            row = [1.0 if r == 0 else 0.0]
            row += [k**r * math.cos(k * t + ph) for k in range(1, m)]
            row += [k**r * math.sin(k * t + ph) for k in range(1, m)]
            if last == "phase":
                row.append(m**r * math.sin(m * (t - theta / 2) + ph))
            elif last == "sin":
                row.append(m**r * math.sin(m * t + ph))
            else:
                row.append(m**r * math.cos(m * t + ph))
            rows.append(row)
    return np.array(rows)


def end_values(m: int, theta: float, coeffs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(D0, D1) of a segment by tr.evaluate at s = ∓θ/2, shape (m, dof) each."""
    h = theta / 2
    c2 = np.stack([coeffs, coeffs])
    s = np.array([-h, h])
    vals = np.stack([tr.evaluate(m, c2, s, nu) for nu in range(m)])  # (m, 2, dof)
    return vals[:, 0], vals[:, 1]


def eval_sum_bound(m: int, coeffs: np.ndarray, nu: int, h: float = math.pi) -> np.ndarray:
    """Σ_j |c_j| max_{|s| ≤ h} |φ_j^(ν)(s)|: the size of the terms summed when evaluating, per joint (dof,).
    The maxima are sampled (491 points), from the identity coefficients through tr.evaluate."""
    s = np.linspace(-h, h, 491)
    eye = np.broadcast_to(np.eye(2 * m), (s.size, 2 * m, 2 * m))
    return np.abs(coeffs).T @ np.abs(tr.evaluate(m, eye, s, nu)).max(axis=0)


def midpoint_transfer(m: int, theta: float) -> np.ndarray:
    """The end-data map of the midpoint trig basis [1, cos ks (k < m), sin ks (k ≤ m)] used before the change
    of basis (math.md §1), by a dense solve with phases added in floating point; for conditioning
    comparisons."""
    h = theta / 2
    rows = []
    for s in (-h, h):
        for r in range(m):
            ph = r * math.pi / 2
            rows.append([1.0 if r == 0 else 0.0] + [k**r * math.cos(k * s + ph) for k in range(1, m)]
                        + [k**r * math.sin(k * s + ph) for k in range(1, m + 1)])  # fmt: skip
    return np.linalg.inv(np.array(rows))


def midpoint_gram(m: int, theta: float) -> np.ndarray:
    """Closed-form jerk Gram matrix of the midpoint trig basis (math.md §1, S_kl and C_kl)."""
    h = theta / 2
    G = np.zeros((2 * m, 2 * m))
    for k in range(1, m + 1):
        for l in range(1, m + 1):
            d = h if k == l else math.sin((k - l) * h) / (k - l)
            e = math.sin((k + l) * h) / (k + l)
            if k < m and l < m:
                G[k, l] = k**3 * l**3 * (d - e)
            G[m - 1 + k, m - 1 + l] = k**3 * l**3 * (d + e)
    return G


def trig_fit(m: int, coeffs: np.ndarray) -> np.ndarray:
    """Midpoint trig coefficients [A0, A_k, B_k] of a segment by least squares on samples of tr.evaluate over a
    full period (an independent conversion; the trig basis is orthogonal there)."""
    s = np.linspace(-math.pi, math.pi, 64, endpoint=False)
    basis = np.column_stack([np.ones_like(s)] + [np.cos(k * s) for k in range(1, m)]
                            + [np.sin(k * s) for k in range(1, m + 1)])  # fmt: skip
    vals = tr.evaluate(m, np.broadcast_to(coeffs, (s.size,) + coeffs.shape), s)
    return np.linalg.lstsq(basis, vals, rcond=None)[0]


def gauss_jerk(m: int, thetas: np.ndarray, D: np.ndarray, n_nodes: int = 24) -> float:
    """Σ_seg ∫ (y''')² dt by Gauss-Legendre on each segment (exact to rounding for these trig polynomials),
    summed over joints; built from segment_coeffs + evaluate, not from jerk_gram / jerk_q."""
    x, w = np.polynomial.legendre.leggauss(n_nodes)
    total = 0.0
    for i, th in enumerate(thetas):
        c = tr.segment_coeffs(m, th, D[i], D[i + 1])
        s = x * th / 2
        j = tr.evaluate(m, np.broadcast_to(c, (s.size,) + c.shape), s, 3)
        total += float(np.sum(w[:, None] * j**2) * th / 2)
    return total


def dense_optimum(m: int, thetas: np.ndarray, D: np.ndarray) -> np.ndarray:
    """Free unknowns by a dense solve of the normal equations assembled from jerk_q (second oracle)."""
    n = thetas.size
    size = (n + 1) * m
    Qt = np.zeros((size, size))
    for i, th in enumerate(thetas):
        Qt[i * m : (i + 2) * m, i * m : (i + 2) * m] += trig_jerk.jerk_q(m, th)
    free = [i * m + r for i in range(1, n) for r in range(1, m)]
    fixed = [j for j in range(size) if j not in free]
    flat = D.reshape(size, -1)
    return -np.linalg.solve(Qt[np.ix_(free, free)], Qt[np.ix_(free, fixed)] @ flat[fixed])


def random_problem(rng: np.random.Generator, m: int, n: int, dof: int, lo: float = 0.6, hi: float = 1.4):
    thetas = rng.uniform(lo, hi, n)
    y = rng.normal(size=(n + 1, dof))
    return thetas, y, rng.normal(size=(m - 1, dof)), rng.normal(size=(m - 1, dof))


# --- transfer / segment_coeffs -------------------------------------------------------------------------


@pytest.mark.parametrize("m", ORDERS)
def test_constraints_reproduced(m):
    """segment_coeffs then evaluate reproduces D0 and D1, for random θ ∈ (0.2, 2.5)."""
    rng = np.random.default_rng(483 + m)
    for theta in rng.uniform(0.2, 2.5, 40):
        D0, D1 = rng.normal(size=(m, 3)), rng.normal(size=(m, 3))
        c = tr.segment_coeffs(m, theta, D0, D1)
        E0, E1 = end_values(m, theta, c)
        for nu in range(m):
            # relative to the size of the terms summed (this is what rounding can reach) ...
            scale = eval_sum_bound(m, c, nu, theta / 2)
            np.testing.assert_array_less(np.abs(E0[nu] - D0[nu]), 1e-14 * scale)
            np.testing.assert_array_less(np.abs(E1[nu] - D1[nu]), 1e-14 * scale)
        # ... and relative to the data, within the forward bound eps·cond(T)
        cond = np.linalg.cond(tr.transfer(m, theta))
        tol = 16 * EPS * cond * max(np.abs(D0).max(), np.abs(D1).max())
        np.testing.assert_allclose(E0, D0, rtol=0, atol=tol)
        np.testing.assert_allclose(E1, D1, rtol=0, atol=tol)


@pytest.mark.parametrize("m", ORDERS)
def test_constraints_to_rounding_for_working_theta(m):
    """θ ∈ [0.3, 1.5] (around π/m): end values to ≤ 2e-14 of the data scale, derivatives to ≤ 1e-11 of it and
    to ≤ 1e-13 of the derivative's own size on the segment (the old trig basis: 1.2e-10 and 3.9e-9 for m = 4)."""
    rng = np.random.default_rng(7 + m)
    for theta in np.r_[0.3, 1.5, math.pi / m, rng.uniform(0.3, 1.5, 60)]:
        scale = rng.choice([1e-3, 1.0, 1e3])
        D0, D1 = scale * rng.normal(size=(m, 3)), scale * rng.normal(size=(m, 3))
        c = tr.segment_coeffs(m, theta, D0, D1)
        E0, E1 = end_values(m, theta, c)
        data = max(np.abs(D0).max(), np.abs(D1).max())
        s = np.linspace(-theta / 2, theta / 2, 101)
        for r in range(m):
            err = max(np.abs(E0[r] - D0[r]).max(), np.abs(E1[r] - D1[r]).max())
            assert err <= (2e-14 if r == 0 else 1e-11) * data, (theta, r)
            own = np.abs(tr.evaluate(m, np.broadcast_to(c, (s.size,) + c.shape), s, r)).max()
            assert err <= 1e-13 * max(data, own), (theta, r)


@pytest.mark.parametrize("m", ORDERS)
def test_new_basis_better_conditioned_than_midpoint_trig_basis(m):
    """cond of the end-data map, half-angle basis vs the midpoint trig basis of math.md §1 (built here)."""
    nominal = math.pi / m
    c_new, c_old = np.linalg.cond(tr.transfer(m, nominal)), np.linalg.cond(midpoint_transfer(m, nominal))
    assert c_old == pytest.approx({3: 532, 4: 1.08e5}[m], rel=0.01)  # the documented old figures
    assert c_new == pytest.approx({3: 55.2, 4: 3.11e3}[m], rel=0.01)  # and the new ones
    for theta in np.linspace(0.3, 1.5, 13):
        assert np.linalg.cond(tr.transfer(m, theta)) < np.linalg.cond(midpoint_transfer(m, theta))


@pytest.mark.parametrize("m", ORDERS)
def test_spline_interpolates_13_random_knots_to_1e13(m):
    """A 13-knot jerk-optimal spline (uniform and random θ) passes through every knot to ≤ 1e-13 relative."""
    rng = np.random.default_rng(17 + m)
    for thetas in (np.full(12, math.pi / m), rng.uniform(0.6, 1.4, 12) * math.pi / m):
        y = 10.0 * rng.normal(size=(13, 6))
        D = trig_jerk.optimal_knot_data(m, thetas, y, rng.normal(size=(m - 1, 6)), rng.normal(size=(m - 1, 6)))
        C = tr.spline_coeffs(m, thetas, D)
        left = tr.evaluate(m, C, -thetas / 2)
        right = tr.evaluate(m, C, thetas / 2)
        scale = np.abs(y).max()
        np.testing.assert_allclose(left, y[:-1], rtol=0, atol=1e-13 * scale)
        np.testing.assert_allclose(right, y[1:], rtol=0, atol=1e-13 * scale)


@pytest.mark.parametrize("m", ORDERS)
def test_transfer_agrees_with_full_system_of_eq5(m):
    """Midpoint split == the full 2m×2m system of eq. 5 solved directly, then converted with paper_coeffs."""
    rng = np.random.default_rng(11 * m)
    for theta in (0.7, math.pi / m, 1.9, 3.0):
        w = rng.normal(size=(2 * m, 2))
        full = np.linalg.solve(full_system(m, theta), w)  # rows a0, a1.., b1.., a_m
        a0, a, b, am = oracle.paper_coeffs(m, theta, tr.transfer(m, theta) @ w)
        np.testing.assert_allclose(a0, full[0], atol=1e-11)
        np.testing.assert_allclose(a, full[1:m], atol=1e-11)
        np.testing.assert_allclose(b, full[m : 2 * m - 1], atol=1e-11)
        np.testing.assert_allclose(am, full[2 * m - 1], atol=1e-11)


def test_transfer_cached_and_read_only():
    T = tr.transfer(3, 1.0)
    assert tr.transfer(3, 1.0) is T
    assert not T.flags.writeable
    with pytest.raises(ValueError):
        T[0, 0] = 1.0
    assert not trig_jerk.jerk_gram(4, 0.8).flags.writeable
    assert not trig_jerk.jerk_q(4, 0.8).flags.writeable


def test_segment_coeffs_1d_and_spline_coeffs_match():
    rng = np.random.default_rng(5)
    m, theta = 3, 1.1
    D0, D1 = rng.normal(size=m), rng.normal(size=m)
    c1 = tr.segment_coeffs(m, theta, D0, D1)
    assert c1.shape == (2 * m,)
    np.testing.assert_allclose(c1, tr.segment_coeffs(m, theta, D0[:, None], D1[:, None])[:, 0], atol=0)
    thetas = rng.uniform(0.5, 1.5, 6)
    D = rng.normal(size=(7, 4, 2))
    C = tr.spline_coeffs(4, thetas, D)
    for i in range(6):
        ref = tr.segment_coeffs(4, thetas[i], D[i], D[i + 1])
        np.testing.assert_allclose(C[i], ref, rtol=0, atol=8 * EPS * np.abs(ref).max())


# --- the half-angle basis ---------------------------------------------------------------------------------


def exact_midpoint_coeffs(m: int) -> list[list[Fraction]]:
    """Columns j: [A0, A_k (k < m), B_k (k ≤ m)] of w^j (j < m) and sin s · w^j, w = 2 − 2 cos s, by the
    binomial theorem and cos^n = 2^−n Σ_i C(n, i) cos((n − 2i) s), in exact arithmetic."""
    def cos_power_series(j):  # (2 − 2 cos)^j as {k: coefficient of cos ks}
        out = {}
        for n in range(j + 1):
            f = Fraction(math.comb(j, n) * 2**j * (-1) ** n, 2**n)
            for i in range(n + 1):
                k = abs(n - 2 * i)
                out[k] = out.get(k, Fraction(0)) + f * math.comb(n, i)
        return out

    cols = []
    for j in range(m):
        col = [Fraction(0)] * (2 * m)
        for k, v in cos_power_series(j).items():
            col[k] += v
        cols.append(col)
    for j in range(m):
        col = [Fraction(0)] * (2 * m)
        for k, v in cos_power_series(j).items():  # sin s cos ks = (sin (k+1)s − sin (k−1)s) / 2
            col[m + k] += v / 2
            if k >= 2:
                col[m + k - 2] -= v / 2
            elif k == 0:
                col[m] += v / 2  # sin s · 1 = sin s: (sin s − sin(−s)) / 2
        cols.append(col)
    return cols


@pytest.mark.parametrize("m", ORDERS)
def test_half_angle_basis_spans_the_same_space_exactly(m):
    X, Y = tr._CHANGE[m]  # midpoint trig coefficients a = X c; c = Y a
    cols = exact_midpoint_coeffs(m)
    exact = np.array([[float(cols[j][i]) for j in range(2 * m)] for i in range(2 * m)])
    assert all(float(v) == v for col in cols for v in col)  # dyadic: exact in floating point
    np.testing.assert_array_equal(X, exact)
    np.testing.assert_array_equal(X @ Y, np.eye(2 * m))  # a bijection between the two bases, exactly
    np.testing.assert_array_equal(Y @ X, np.eye(2 * m))
    # Y's columns, evaluated in the new basis, are 1, cos ks, sin ks (numpy's cos/sin as the oracle)
    s = np.linspace(-math.pi, math.pi, 201)
    vals = tr.evaluate(m, np.broadcast_to(Y, (s.size, 2 * m, 2 * m)), s)
    ref = np.column_stack([np.ones_like(s)] + [np.cos(k * s) for k in range(1, m)]
                          + [np.sin(k * s) for k in range(1, m + 1)])  # fmt: skip
    np.testing.assert_allclose(vals, ref, rtol=0, atol=1e-13)
    # and the basis behaves like s^n near 0: f(s) / s^n → 1
    x = np.array([1e-4])
    f = tr.evaluate(m, np.eye(2 * m)[None], x)[0]
    powers = np.r_[2 * np.arange(m), 2 * np.arange(m) + 1]
    np.testing.assert_allclose(f / x[0] ** powers, 1.0, rtol=1e-6)


@pytest.mark.parametrize("m", ORDERS)
def test_jerk_gram_equals_transformed_closed_form(m):
    """G (half-angle basis, quadrature) == Xᵀ G_mid X with G_mid the closed form of math.md §1, to the
    rounding of that product."""
    X = tr._CHANGE[m][0]
    for theta in (0.4, math.pi / m, 2.0, 4.5):
        Gm = midpoint_gram(m, theta)
        ref = X.T @ Gm @ X
        tol = 64 * EPS * (np.abs(X).T @ np.abs(Gm) @ np.abs(X)) + 1e-14 * np.abs(ref).max()
        np.testing.assert_array_less(np.abs(trig_jerk.jerk_gram(m, theta) - ref), tol)


# --- evaluation -----------------------------------------------------------------------------------------


@pytest.mark.parametrize("m", ORDERS)
def test_evaluate_matches_paper_form(m):
    """evaluate (midpoint basis, exact quarter-turns) vs eq. 5 literally (paper_evaluate)."""
    rng = np.random.default_rng(21 + m)
    for theta in (0.5, math.pi / m, 2.2):
        c = rng.normal(size=(2 * m, 3))
        t = rng.uniform(0, theta, 50)
        a0, a, b, am = oracle.paper_coeffs(m, theta, c)
        for nu in range(tr.MAX_NU + 1):
            got = tr.evaluate(m, np.broadcast_to(c, (50, 2 * m, 3)), t - theta / 2, nu)
            ref = oracle.paper_evaluate(m, theta, a0, a, b, am, t, nu)
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13 * eval_sum_bound(m, c, nu).max())


@pytest.mark.parametrize("m", ORDERS)
def test_evaluate_derivatives_match_finite_differences(m):
    rng = np.random.default_rng(31 + m)
    c = rng.normal(size=(2 * m, 2))
    s = rng.uniform(-0.8, 0.8, 30)
    cc = np.broadcast_to(c, (30, 2 * m, 2))
    step = 1e-5
    for nu in range(1, tr.MAX_NU + 1):
        fd = (tr.evaluate(m, cc, s + step, nu - 1) - tr.evaluate(m, cc, s - step, nu - 1)) / (2 * step)
        # central difference error ≲ step²/6 · max|y^(ν+2)| plus rounding eps·|y|/step
        # (|y^(ν+2)| ≤ m^(ν−2) max|y^(4)| over a period for ν + 2 > 4: Bernstein's inequality, degree m)
        top = eval_sum_bound(m, c, min(nu + 2, 4)).max() * m ** max(nu - 2, 0)
        tol = step**2 * top + 1e3 * EPS / step * eval_sum_bound(m, c, nu).max()
        np.testing.assert_allclose(tr.evaluate(m, cc, s, nu), fd, rtol=0, atol=tol)


@pytest.mark.parametrize("m", ORDERS)
def test_evaluate_one_and_seg_path_agree_with_evaluate(m):
    rng = np.random.default_rng(41 + m)
    C = rng.normal(size=(5, 2 * m, 3))
    seg = rng.integers(0, 5, 20000)  # more than one evaluation block
    s = rng.uniform(-1, 1, seg.size)
    for nu in range(tr.MAX_NU + 1):
        ref = tr.evaluate(m, C[seg], s, nu)
        np.testing.assert_array_equal(tr.evaluate(m, C, s, nu, seg=seg), ref)
        for j in range(0, seg.size, 4001):
            np.testing.assert_allclose(
                tr.evaluate_one(m, C[seg[j]], float(s[j]), nu), ref[j], rtol=0, atol=1e-12 * m**nu * 10
            )


def test_evaluate_bad_inputs():
    c = np.zeros((3, 6, 2))
    with pytest.raises(InputError, match="m must be"):
        tr.evaluate(5, c, np.zeros(3))
    with pytest.raises(ShapeError, match=r"coeffs must have shape \(K, 8, dof\)"):
        tr.evaluate(4, c, np.zeros(3))
    with pytest.raises(ShapeError, match="one row per point"):
        tr.evaluate(3, c, np.zeros(4))
    with pytest.raises(DomainError, match="nu must be"):
        tr.evaluate(3, c, np.zeros(3), 5)
    with pytest.raises(ShapeError, match="seg must be an integer"):
        tr.evaluate(3, c, np.zeros(3), 0, seg=np.zeros(3))


# --- determinant ----------------------------------------------------------------------------------------


def test_full_system_determinant_formulas():
    for theta in np.linspace(0.3, 6.0, 12):
        sh = math.sin(theta / 2)
        assert oracle.full_system_determinant(3, theta) == pytest.approx(512 * sh**9, rel=1e-9)
        assert oracle.full_system_determinant(4, theta) == pytest.approx(-9 * 2**17 * sh**16, rel=1e-9)
        # the test helper (phase added in floating point) agrees, up to the column order's sign
        for m in ORDERS:
            assert abs(np.linalg.det(full_system(m, theta))) == pytest.approx(
                abs(oracle.full_system_determinant(m, theta)), rel=1e-9
            )
    for m in ORDERS:  # singular at 2π
        assert abs(oracle.full_system_determinant(m, 2 * math.pi)) < 1e-9


@pytest.mark.parametrize("m", ORDERS)
def test_dropping_the_phase_makes_uniform_theta_singular(m):
    """math.md §1: with sin(mt) as the last term the system is singular at θ = π/m; eq. 5's phase fixes it."""
    ref = abs(oracle.full_system_determinant(m, math.pi / m))  # 1 for m = 3, 0.25 for m = 4
    assert ref > 0.1
    assert abs(np.linalg.det(full_system(m, math.pi / m))) == pytest.approx(ref, rel=1e-9)
    assert abs(np.linalg.det(full_system(m, math.pi / m, last="sin"))) < 1e-9 * ref
    # cos(mt) instead is singular at θ = 2π/m but not at π/m
    assert abs(np.linalg.det(full_system(m, 2 * math.pi / m, last="cos"))) < 1e-9 * ref
    assert abs(np.linalg.det(full_system(m, math.pi / m, last="cos"))) > 0.1 * ref


# --- jerk functional ------------------------------------------------------------------------------------


@pytest.mark.parametrize("m", ORDERS)
def test_jerk_gram_matches_quadrature(m):
    rng = np.random.default_rng(51 + m)
    for theta in (0.4, math.pi / m, 2.0, 4.5):
        G = trig_jerk.jerk_gram(m, theta)
        np.testing.assert_array_equal(G, G.T)
        assert np.linalg.eigvalsh(G).min() > -1e-12 * np.abs(G).max()
        c = rng.normal(size=2 * m)
        c1 = c[None, :, None]

        def jerk2(t, c1=c1, theta=theta):
            return float(tr.evaluate(m, c1, np.array([t - theta / 2]), 3)[0, 0] ** 2)

        ref, _ = quad(jerk2, 0.0, theta, epsabs=0, epsrel=1e-13, limit=200)
        assert c @ G @ c == pytest.approx(ref, rel=1e-11)


@pytest.mark.parametrize("m", ORDERS)
def test_jerk_q_in_end_data_space(m):
    rng = np.random.default_rng(61 + m)
    theta = 1.3
    w = rng.normal(size=2 * m)
    Q = trig_jerk.jerk_q(m, theta)
    c = tr.transfer(m, theta) @ w
    c1 = c[None, :, None]
    ref, _ = quad(lambda t: float(tr.evaluate(m, c1, np.array([t - theta / 2]), 3)[0, 0] ** 2),
                  0.0, theta, epsabs=0, epsrel=1e-13)  # fmt: skip
    assert w @ Q @ w == pytest.approx(ref, rel=1e-10)
    # constants have zero jerk: Q annihilates w = (1, 0, …, 1, 0, …)
    e = np.zeros(2 * m)
    e[0] = e[m] = 1.0
    np.testing.assert_allclose(Q @ e, 0.0, atol=1e-10 * np.abs(Q).max())


# --- jerk-optimal knot data -----------------------------------------------------------------------------


@pytest.mark.parametrize("m", ORDERS)
def test_optimal_knot_data_vs_minimize_and_dense(m):
    rng = np.random.default_rng(71 + m)
    n = 4
    thetas, y, Df, Dl = random_problem(rng, m, n, dof=1)
    D = trig_jerk.optimal_knot_data(m, thetas, y, Df, Dl)
    assert D.shape == (n + 1, m, 1)
    np.testing.assert_array_equal(D[:, 0], y)
    np.testing.assert_array_equal(D[0, 1:], Df)
    np.testing.assert_array_equal(D[n, 1:], Dl)

    x_opt = D[1:n, 1:, 0].reshape(-1)

    def objective(x):
        Dx = D.copy()
        Dx[1:n, 1:, 0] = x.reshape(n - 1, m - 1)
        return gauss_jerk(m, thetas, Dx)

    j_opt = objective(x_opt)
    res = minimize(objective, np.zeros_like(x_opt), method="BFGS", options={"gtol": 1e-11, "maxiter": 2000})
    # the closed form is at least as good as the optimiser, and the optimiser gets (almost) there
    assert j_opt <= res.fun * (1 + 1e-12)
    assert res.fun <= j_opt * (1 + 1e-8)
    if m == 3:  # well-conditioned: the minimisers agree too (m = 4 is flat, cond(Q_ff) ~ 1e4)
        np.testing.assert_allclose(res.x, x_opt, atol=1e-5)
    # any perturbation increases the independent quadrature objective
    for _ in range(5):
        assert objective(x_opt + 1e-3 * rng.normal(size=x_opt.size)) > j_opt
    # second oracle: dense solve of the same normal equations
    np.testing.assert_allclose(dense_optimum(m, thetas, D).reshape(-1), x_opt, rtol=0, atol=1e-10)


@pytest.mark.parametrize("m", ORDERS)
def test_optimal_spline_is_c_m_minus_1_at_interior_knots(m):
    rng = np.random.default_rng(81 + m)
    thetas, y, Df, Dl = random_problem(rng, m, 6, dof=3)
    D = trig_jerk.optimal_knot_data(m, thetas, y, Df, Dl)
    C = tr.spline_coeffs(m, thetas, D)
    for i in range(1, 6):
        left = np.stack([tr.evaluate(m, C[i - 1][None], np.array([thetas[i - 1] / 2]), nu)[0] for nu in range(m)])
        right = np.stack([tr.evaluate(m, C[i][None], np.array([-thetas[i] / 2]), nu)[0] for nu in range(m)])
        np.testing.assert_allclose(left, right, rtol=0, atol=1e-12)  # (the old trig basis: 7e-12 here)
        np.testing.assert_allclose(left, D[i], rtol=0, atol=1e-12)


@pytest.mark.parametrize("m", ORDERS)
def test_gain_matrix_agrees_with_optimal_knot_data(m):
    rng = np.random.default_rng(91 + m)
    for n in (2, 3):
        thetas, y, Df, Dl = random_problem(rng, m, n, dof=2, lo=0.5, hi=1.6)  # unequal intervals
        D = trig_jerk.optimal_knot_data(m, thetas, y, Df, Dl)
        K = trig_jerk.gain_matrix(m, tuple(thetas))
        assert K.shape == ((n - 1) * (m - 1), 2 * m + n - 1)
        assert not K.flags.writeable
        assert trig_jerk.gain_matrix(m, tuple(thetas)) is K
        z = np.concatenate([D[0], y[1:n], D[n]])
        np.testing.assert_allclose(K @ z, D[1:n, 1:].reshape(-1, 2), rtol=0, atol=1e-11)


def test_gain_matrix_bad_inputs():
    with pytest.raises(ShapeError, match="2..64"):
        trig_jerk.gain_matrix(3, (1.0,))
    with pytest.raises(KnotError, match="outside the usable range"):
        trig_jerk.gain_matrix(3, (1.0, -1.0))


@pytest.mark.parametrize("m", ORDERS)
def test_single_segment_has_no_unknowns(m):
    rng = np.random.default_rng(101)
    y = rng.normal(size=(2, 2))
    Df, Dl = rng.normal(size=(m - 1, 2)), rng.normal(size=(m - 1, 2))
    D = trig_jerk.optimal_knot_data(m, [1.0], y, Df, Dl)
    np.testing.assert_array_equal(D[:, 0], y)
    np.testing.assert_array_equal(D[0, 1:], Df)
    np.testing.assert_array_equal(D[1, 1:], Dl)


@pytest.mark.parametrize("m", ORDERS)
def test_banded_solve_is_independent_of_chunking(m, monkeypatch):
    rng = np.random.default_rng(111 + m)
    thetas, y, Df, Dl = random_problem(rng, m, 40, dof=2)
    thetas[::3] = 1.0  # repeated values within a chunk
    ref = trig_jerk.optimal_knot_data(m, thetas, y, Df, Dl)
    np.testing.assert_allclose(dense_optimum(m, thetas, ref), ref[1:40, 1:].reshape(-1, 2), rtol=0, atol=1e-10)
    for chunk in (1, 2, 7):
        monkeypatch.setattr(tr, "_CHUNK", chunk)
        np.testing.assert_allclose(trig_jerk.optimal_knot_data(m, thetas, y, Df, Dl), ref, rtol=0, atol=1e-12)
        per_segment = np.stack([tr.segment_coeffs(m, t, ref[i], ref[i + 1]) for i, t in enumerate(thetas)])
        np.testing.assert_allclose(tr.spline_coeffs(m, thetas, ref), per_segment, rtol=0,
                                   atol=8 * EPS * np.abs(per_segment).max())  # fmt: skip


@pytest.mark.parametrize("m", ORDERS)
def test_banded_solve_large_n(m):
    """N = 1e5 completes (a dense Q_ff would need 10^11 entries); each interior knot is then locally optimal."""
    rng = np.random.default_rng(121 + m)
    n = 100_000
    thetas = np.full(n, math.pi / m)
    thetas[n // 2 :] = rng.uniform(0.8, 1.2, n - n // 2) * math.pi / m
    y = np.cumsum(rng.normal(size=(n + 1, 2)), axis=0) * 0.01
    zero = np.zeros((m - 1, 2))
    D = trig_jerk.optimal_knot_data(m, thetas, y, zero, zero)
    assert D.shape == (n + 1, m, 2)
    assert np.all(np.isfinite(D))
    # global optimum => every knot's derivatives are optimal given its neighbours' data
    for i in (1, 2, 8191, 8192, 8193, n // 2, n - 1):
        K = trig_jerk.gain_matrix(m, (thetas[i - 1], thetas[i]))
        z = np.concatenate([D[i - 1], y[i : i + 1], D[i + 1]])
        np.testing.assert_allclose(K @ z, D[i, 1:], rtol=0, atol=1e-10)


def test_optimal_knot_data_bad_inputs():
    th = [1.0, 1.0]
    y = np.zeros((3, 2))
    e = np.zeros((2, 2))
    with pytest.raises(ShapeError, match=r"y must have shape \(N\+1, dof\) = \(3, dof\)"):
        trig_jerk.optimal_knot_data(3, th, np.zeros((4, 2)), e, e)
    with pytest.raises(ShapeError, match="D_first must have shape"):
        trig_jerk.optimal_knot_data(3, th, y, np.zeros((3, 2)), e)
    with pytest.raises(ShapeError, match="D_last must have shape"):
        trig_jerk.optimal_knot_data(3, th, y, e, np.zeros((2, 3)))
    with pytest.raises(NonFiniteError, match="y must be finite"):
        trig_jerk.optimal_knot_data(3, th, np.full((3, 2), np.nan), e, e)
    with pytest.raises(KnotError, match=r"thetas\[1\]"):
        trig_jerk.optimal_knot_data(3, [1.0, 7.0], y, e, e)
    with pytest.raises(ShapeError, match="at least one segment"):
        trig_jerk.optimal_knot_data(3, [], y[:1], e, e)


# --- bounds ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("m", ORDERS)
def test_abs_bound_never_underestimates(m):
    rng = np.random.default_rng(131 + m)
    for theta in (0.5, math.pi / m, 2.5):
        C = rng.normal(size=(4, 2 * m, 3)) * rng.uniform(0.1, 10, (4, 2 * m, 1))
        s = np.linspace(-theta / 2, theta / 2, 2001)
        for nu in range(tr.MAX_NU + 1):
            bound = trig_bounds.abs_bound(m, C, nu)
            assert bound.shape == (4, 3)
            for k in range(4):
                vals = tr.evaluate(m, np.broadcast_to(C[k], (s.size, 2 * m, 3)), s, nu)
                assert np.all(np.abs(vals).max(axis=0) <= bound[k])
            # no looser than Σ|A_k|k^ν + |B_k|k^ν (+|A0|) in the midpoint trig form (independent fit)
            for k in range(4):
                a = np.abs(trig_fit(m, C[k]))
                w = np.r_[1.0 if nu == 0 else 0.0, np.arange(1, m) ** nu, np.arange(1, m + 1) ** nu]
                assert np.all(bound[k] <= (w @ a) * (1 + 1e-9) + 1e-12 * np.abs(C[k]).max())


def test_abs_bound_is_attained_by_a_single_term():
    m, theta = 3, math.pi  # h = π/2: sin s reaches its maximum at the segment end
    c = np.zeros((6, 1))
    c[3, 0] = -2.0  # d_0, the coefficient of sin s
    s = np.linspace(-theta / 2, theta / 2, 1001)
    top = np.abs(tr.evaluate(m, np.broadcast_to(c, (s.size, 6, 1)), s)).max()
    assert top == pytest.approx(2.0, rel=1e-12)
    assert trig_bounds.abs_bound(m, c)[0] == pytest.approx(top, rel=1e-11)
    assert trig_bounds.abs_bound(m, c)[0] >= top


@settings(max_examples=60, deadline=None, derandomize=True)
@given(
    m=st.sampled_from(ORDERS),
    theta=st.floats(0.5, 2.5),
    seed=st.integers(0, 2**32 - 1),
    scale=st.floats(1e-3, 1e3),
)
def test_property_constraints_hold(m, theta, seed, scale):
    rng = np.random.default_rng(seed)
    D0, D1 = scale * rng.normal(size=(m, 2)), scale * rng.normal(size=(m, 2))
    c = tr.segment_coeffs(m, theta, D0, D1)
    E0, E1 = end_values(m, theta, c)
    tol = 16 * EPS * np.linalg.cond(tr.transfer(m, theta)) * max(np.abs(D0).max(), np.abs(D1).max())
    np.testing.assert_allclose(E0, D0, rtol=0, atol=tol)
    np.testing.assert_allclose(E1, D1, rtol=0, atol=tol)
    s = rng.uniform(-theta / 2, theta / 2, 200)
    for nu in range(m + 1):
        vals = tr.evaluate(m, np.broadcast_to(c, (200, 2 * m, 2)), s, nu)
        assert np.all(np.abs(vals) <= trig_bounds.abs_bound(m, c, nu))


# --- conditioning ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("m", ORDERS)
def test_condition_growth_rates(m):
    """cond(T) grows like θ⁻⁵ (m = 3) and θ⁻⁷ (m = 4) as θ → 0 and as θ → 2π, in both bases (the old trig
    basis symmetrically about π)."""
    th = np.array([0.02, 0.04, 0.08]) if m == 3 else np.array([0.08, 0.12, 0.18])
    for ends in (th, 2 * math.pi - th):
        conds = [np.linalg.cond(tr._transfer_batch(m, np.array([t]))[0]) for t in ends]
        slope = np.polyfit(np.log(th), np.log(conds), 1)[0]
        assert slope == pytest.approx(-(2 * m - 1), abs=0.25)
    for t in th:
        old = np.linalg.cond(midpoint_transfer(m, t))
        assert np.linalg.cond(midpoint_transfer(m, 2 * math.pi - t)) == pytest.approx(old, rel=1e-3)
        assert np.linalg.cond(tr._transfer_batch(m, np.array([t]))[0]) < old


@pytest.mark.parametrize("m", ORDERS)
def test_conditioning_constants_match_measurements(m):
    def cond(t):
        return np.linalg.cond(tr._transfer_batch(m, np.array([t]))[0])

    def cond_old(t):
        return np.linalg.cond(midpoint_transfer(m, t))

    lo, hi = tr.THETA_WARN_LOW[m], tr.THETA_WARN_HIGH[m]
    # low end: the old basis's crossing, kept; the new basis is well inside the limit there (safe side)
    assert cond_old(lo) <= tr.COND_LIMIT < cond_old(0.95 * lo)
    assert cond(lo) <= 0.1 * tr.COND_LIMIT
    # high end: the new basis's own crossing (stricter than the old mirror image 2π − lo)
    assert cond(hi) <= tr.COND_LIMIT < cond(2 * math.pi - 0.95 * (2 * math.pi - hi))
    assert hi < 2 * math.pi - lo
    floor, ceil = tr.THETA_FLOOR[m], tr.THETA_CEIL[m]
    assert cond_old(floor) >= 1e14 > cond_old(1.05 * floor)
    assert cond(floor) < 1e14
    assert cond(ceil) >= 1e14 > cond(2 * math.pi - 1.05 * (2 * math.pi - ceil))


@pytest.mark.parametrize("m", ORDERS)
def test_check_conditioning_warns_and_raises(m):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tr.check_conditioning(m, np.full(5, math.pi / m))
        tr.check_conditioning(m, [tr.THETA_WARN_LOW[m] * 1.01, 3.0, tr.THETA_WARN_HIGH[m] * 0.999])
    small = 0.5 * (tr.THETA_FLOOR[m] + tr.THETA_WARN_LOW[m])
    with pytest.warns(IllConditionedWarning, match=rf"thetas span \[{small:.4g}, 1\] rad"):
        tr.check_conditioning(m, [1.0, small, 1.0])
    with pytest.warns(IllConditionedWarning, match="outside the well-conditioned range"):
        tr.check_conditioning(m, [1.0, 2 * math.pi - tr.THETA_WARN_LOW[m] / 2])
    for bad in (0.0, -1.0, 2 * math.pi, 7.0, tr.THETA_CEIL[m], tr.THETA_FLOOR[m]):
        with pytest.raises(KnotError, match="outside the usable range"):
            tr.check_conditioning(m, [1.0, bad])
    with pytest.raises(NonFiniteError):
        tr.check_conditioning(m, [1.0, np.nan])
    with pytest.raises(KnotError):
        tr.transfer(m, 2 * math.pi)


def test_bad_order_and_theta():
    with pytest.raises(InputError, match="m must be the spline order 3 or 4"):
        tr.transfer(2, 1.0)
    with pytest.raises(InputError, match="m must be"):
        trig_jerk.jerk_gram(True, 1.0)
    with pytest.raises(NonFiniteError, match="theta must be finite"):
        trig_jerk.jerk_q(3, float("inf"))
    with pytest.raises(ShapeError, match=r"D0 must have shape \(3,\) or \(3, dof\)"):
        tr.segment_coeffs(3, 1.0, np.zeros(4), np.zeros(3))
    with pytest.raises(ShapeError, match="same shape"):
        tr.segment_coeffs(3, 1.0, np.zeros((3, 2)), np.zeros((3, 1)))
    with pytest.raises(ShapeError, match=r"coeffs must have shape \(\.\.\., 6, dof\)"):
        trig_bounds.abs_bound(3, np.zeros(6))
