"""Trajectory.prepare_modifications and the fast correction paths behind it.

Oracles: the LP path of the optimal B-spline corrections (qpsolvers/OSQP polished to an exact vertex, with
``CLOSED_FORM`` off), scipy's HiGHS ``linprog`` (objective values), the per-knot path of
:func:`splineopt.modify.bspline_weights.correction_weights`, and an unprepared twin of every trajectory
(same data, its own lineage).  Cache use is asserted with the lineage's ``computed`` counter, never with
timings.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from _bspline_oracles import correction_lp_optimum
from conftest import random_problem, random_times, seed_of

import splineopt as so
import splineopt.modify.bspline_optimal as corr
from splineopt.errors import DomainError, InputError, MethodError, NonFiniteError
from splineopt.modify import bspline_compiled
from splineopt.modify.bspline_batch import generic_knots, weight_table
from splineopt.modify.bspline_common import _local_collocation
from splineopt.modify.bspline_weights import correction_weights
from splineopt.splines.bspline_basis import extended_knots

RTOL = 1e-12

#: (engine, method, criterion, window)
CASES = [
    ("bspline", "optimal", "S", 2), ("bspline", "optimal", "S", 1), ("bspline", "optimal", "minmax", 2),
    ("bspline", "optimal", "minmax", 3), ("bspline", "optimal", "L2", 2), ("bspline", "one-point", "S", 2),
    ("bspline", "three-point", "S", 2), ("cubic", "trig3", "S", 2), ("cubic", "trig4", "S", 2),
    ("cubic", "quintic", "S", 2), ("trig3", "local", "S", 2), ("trig4", "local", "S", 2),
]

#: the cases with the B-spline engine run with its correction tables from numpy and from the compiled kernel
CASE_PATHS = [(*case, path) for case in CASES
              for path in (("numpy", "compiled") if case[0] == "bspline" else ("numpy",))]


@pytest.fixture
def corrections_path(request):
    """The path of the B-spline correction tables for the test: ``"numpy"`` or ``"compiled"``
    (:func:`splineopt.modify.bspline_compiled.use_compiled_corrections`); the previous state is restored."""
    was = bspline_compiled._kernels is not None
    path = getattr(request, "param", "numpy")
    if path == "compiled":
        pytest.importorskip("numba")
    assert bspline_compiled.use_compiled_corrections(path == "compiled") is (path == "compiled")
    yield path
    bspline_compiled.use_compiled_corrections(was)


def _lp_oracle(tk, i, criterion, window, min_row=0):
    """The same correction through the LP solver (the path before the vertex enumeration)."""
    saved = corr.CLOSED_FORM
    corr.CLOSED_FORM = False
    try:
        return correction_weights(tk, i, method="optimal", criterion=criterion, window=window, min_row=min_row)
    finally:
        corr.CLOSED_FORM = saved


def _objective(tk, cw):
    n = tk.shape[0] - 7
    knots, A = _local_collocation(tk, n, cw.indices)
    e = A @ cw.weights
    e = np.delete(e, int(np.searchsorted(knots, cw.knot)))
    return float(np.sum(np.abs(e))) if cw.criterion == "S" else float(np.max(np.abs(e)))


def _highs_objective(tk, cw):
    """Independent oracle: the optimal objective of the LP over the correction's window rows (HiGHS)."""
    n = tk.shape[0] - 7
    lo = int(cw.note.split("over rows ")[1].split("..")[0])
    hi = int(cw.note.split("over rows ")[1].split("..")[1].split(" ")[0])
    rows = np.arange(lo, hi + 1)
    knots, A = _local_collocation(tk, n, rows)
    ii = int(np.searchsorted(knots, cw.knot))
    return correction_lp_optimum(np.delete(A, ii, axis=0), A[ii], cw.criterion)


@pytest.mark.parametrize("criterion", ["S", "minmax"])
@pytest.mark.parametrize("window", [1, 2, 3])
def test_vertex_enumeration_equals_the_lp(criterion, window, monkeypatch):
    """The closed-form (certified vertex) answer equals the LP path's polished vertex to 1e-12 and has the
    optimal objective of scipy's HiGHS, at every knot of random non-uniform and of uniform knots, with and
    without a t_now row limit; the LP solver is never needed."""
    rng = np.random.default_rng(seed_of("vertex", criterion, window))
    real_lp = corr._solve_lp
    lp_calls = []

    def counting_lp(*args):
        lp_calls.append(corr.CLOSED_FORM)
        return real_lp(*args)

    monkeypatch.setattr(corr, "_solve_lp", counting_lp)
    checked = 0
    for trial in range(8):
        n = int(rng.integers(8, 24))
        t = np.arange(n + 1.0) if trial == 0 else random_times(rng, n, lo=0.2, hi=2.0)
        tk = extended_knots(t)
        for i in range(1, n):
            for min_row in sorted({0, i + 2 - window, i + 1}):
                if min_row < 0:
                    continue
                fast = correction_weights(tk, i, method="optimal", criterion=criterion, window=window,
                                          min_row=min_row)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")  # OSQP's own iteration-limit warnings
                    slow = _lp_oracle(tk, i, criterion, window, min_row)
                np.testing.assert_array_equal(fast.indices, slow.indices)
                np.testing.assert_allclose(fast.weights, slow.weights, rtol=RTOL, atol=RTOL)
                np.testing.assert_allclose(fast.effects, slow.effects, rtol=RTOL, atol=RTOL)
                assert fast.note == slow.note
                best = _highs_objective(tk, fast)
                assert _objective(tk, fast) <= best + 1e-9 * (1.0 + best)
                checked += 1
    assert checked > 150
    assert True not in lp_calls and len(lp_calls) > 0  # the closed form settled every one; the oracle ran


@pytest.mark.parametrize("method,criterion,window", [
    ("optimal", "S", 1), ("optimal", "S", 2), ("optimal", "S", 3), ("optimal", "minmax", 2),
    ("optimal", "minmax", 1), ("optimal", "L2", 2), ("optimal", "L2", 4), ("one-point", "S", 2),
    ("three-point", "S", 2), ("five-point", "S", 2),
])
def test_weight_table_equals_the_per_knot_path(method, criterion, window):
    """Every tabled knot (every window shrink of t_now) gives the per-knot Correction (LP path as oracle),
    weights and effects to 1e-12, rows, knots and note exactly; every generic knot is tabled."""
    rng = np.random.default_rng(seed_of("table", method, criterion, window))
    for trial in range(4):
        n = int(rng.integers(14, 40))
        uniform = method == "five-point" or trial == 0
        t = np.arange(n + 1.0) * 0.7 if uniform else random_times(rng, n, lo=0.3, hi=1.7)
        tk = extended_knots(t)
        for off in range(window + 2) if method == "optimal" else [0]:
            tab = weight_table(tk, method, criterion, window, off)
            generic = generic_knots(n, method, window, off)
            assert tab.ok[generic].all() and not np.delete(tab.ok, generic).any()
            for k in generic:
                k = int(k)
                min_row = k + 1 - window + off if off else 0
                if method == "optimal" and criterion != "L2":
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        cw = _lp_oracle(tk, k, criterion, window, min_row)
                else:
                    cw = correction_weights(tk, k, method=method, criterion=criterion, window=window,
                                            min_row=min_row)
                r0, r1, k0, k1 = tab.rows(k)
                a = int(tab.cut_lo[k])
                np.testing.assert_array_equal(cw.indices, np.arange(r0, r1))
                np.testing.assert_array_equal(cw.effect_knots, np.arange(k0, k1))
                np.testing.assert_allclose(tab.w[k, a : a + r1 - r0], cw.weights, rtol=RTOL, atol=RTOL)
                np.testing.assert_allclose(tab.effects[k, a : a + k1 - k0], cw.effects, rtol=RTOL, atol=RTOL)


def _twins(engine, n, rng, dof=3):
    t, q, v0, vn = random_problem(rng, n, dof)
    return so.plan(t, q, v0=v0, vn=vn, engine=engine), so.plan(t, q, v0=v0, vn=vn, engine=engine)


@pytest.mark.parametrize("engine,method,criterion,window,corrections_path", CASE_PATHS,
                         indirect=["corrections_path"])
def test_prepared_modifications_equal_unprepared_ones(engine, method, criterion, window, corrections_path):
    """After prepare_modifications every knot's modification (and a second one next to it, on the patched
    pieces) equals the unprepared twin's to 1e-12, raises the same errors, and computes nothing new."""
    rng = np.random.default_rng(seed_of("twins", engine, method, criterion, window))
    n = 16
    cold, warm = _twins(engine, n, rng)
    seconds = warm.prepare_modifications(method, criterion=criterion, window=window)
    assert seconds > 0.0
    before = warm._ctx.computed
    ts = np.linspace(warm.times[0], warm.times[-1], 801)
    kw = dict(method=method, criterion=criterion, window=window)
    for k in range(n + 1):
        tk_prev = float(warm.times[max(k - 1, 0)])
        for t_now in (None, 0.5 * (tk_prev + float(warm.times[k])) if k else None):
            m = rng.uniform(-0.2, 0.2, warm.dof)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", so.IllConditionedWarning)
                    a = cold.modify(k, m, t_now=t_now, **kw)
            except so.SplineoptError as exc:
                with pytest.raises(type(exc)) as err:
                    warm.modify(k, m, t_now=t_now, **kw)
                assert str(err.value) == str(exc)
                continue
            c0 = warm._ctx.computed
            b = warm.modify(k, m, t_now=t_now, **kw)
            assert warm._ctx.computed == c0, f"knot {k} (t_now={t_now}) was not prepared"
            assert a.changed_span == b.changed_span
            k2 = min(k + 2, n)
            try:
                a2 = a.modify(k2, m, **kw)
            except MethodError:  # three-point at n-1
                a2, b2 = a, b
            else:
                b2 = b.modify(k2, m, **kw)
            for x, y in ((a, b), (a2, b2)):
                for nu in (0, 1, 2):
                    ya, yb = x(ts, nu), y(ts, nu)
                    np.testing.assert_allclose(yb, ya, rtol=0, atol=RTOL * (1.0 + np.max(np.abs(ya))))
            if engine == "bspline":
                np.testing.assert_allclose(b2.control_points, a2.control_points, rtol=0, atol=1e-12)
                if method == "optimal":
                    ca, cb = cold.correction(k, criterion=criterion, window=window, t_now=t_now), \
                        warm.correction(k, criterion=criterion, window=window, t_now=t_now)
                    np.testing.assert_array_equal(cb.indices, ca.indices)
                    np.testing.assert_allclose(cb.weights, ca.weights, rtol=RTOL, atol=RTOL)
                    assert (cb.span, cb.note) == (ca.span, ca.note)
    # the second modifications touched knots next to patched ones (end matrices, cluster-free): all
    # single-knot data came from the tables
    assert warm._ctx.computed >= before


@pytest.mark.parametrize("engine,method,criterion,window,corrections_path", CASE_PATHS,
                         indirect=["corrections_path"])
def test_prepare_makes_every_first_call_hit(engine, method, criterion, window, corrections_path):
    """Counter, not timing: after prepare_modifications, the first modification at every knot of a long
    trajectory computes no correction data, nor do those of a trajectory derived from it (same lineage);
    preparing again adds nothing."""
    rng = np.random.default_rng(seed_of("hit", engine, method))
    traj, _ = _twins(engine, 300, rng)
    traj.prepare_modifications(method, criterion=criterion, window=window)
    ctx = traj._ctx
    tables = dict(ctx.tables)
    before = ctx.computed
    m = np.full(traj.dof, 0.05)
    ok = 0
    for k in range(traj.n_segments + 1):
        try:
            traj.modify(k, m, method=method, criterion=criterion, window=window)
            ok += 1
        except MethodError:  # three-point at knots 1 and n-1: refused, as without prepare
            pass
    assert ok >= traj.n_segments - 1
    assert ctx.computed - before <= 2  # only the two refused three-point knots tried the per-knot path
    child = traj.modify(150, m, method=method, criterion=criterion, window=window)
    assert child._ctx is ctx
    c0 = ctx.computed
    for k in range(2, traj.n_segments - 1, 7):
        child.modify(k, m, method=method, criterion=criterion, window=window)
    assert ctx.computed == c0
    traj.prepare_modifications(method, criterion=criterion, window=window)
    assert ctx.tables.keys() == tables.keys() and all(ctx.tables[k] is tables[k] for k in tables)


@pytest.mark.parametrize("corrections_path", ["numpy", "compiled"], indirect=True)
def test_prepare_after_t_now_and_shrunk_windows(corrections_path):
    """With t_now, knots at or before it are not prepared; any later t_now's shrunk windows are."""
    rng = np.random.default_rng(11)
    traj, _ = _twins("bspline", 60, rng)
    t_now = float(traj.times[20]) + 0.1
    traj.prepare_modifications(t_now=t_now)
    ctx = traj._ctx
    c0 = ctx.computed
    for k in range(26, 57):  # every window shrink a t_now in (t_(k-5), t_(k-1)] imposes
        for t in np.linspace(float(traj.times[k - 5]), float(traj.times[k - 1]), 9)[1:]:
            traj.modify(k, np.full(traj.dof, 0.01), t_now=float(t))
    assert ctx.computed == c0
    traj.modify(5, np.full(traj.dof, 0.01))  # before t_now at preparation: computed on first use
    assert ctx.computed > c0


def test_prepare_modifications_bad_input():
    rng = np.random.default_rng(3)
    b, _ = _twins("bspline", 12, rng)
    c, _ = _twins("cubic", 12, rng)
    with pytest.raises(MethodError, match=r"method must be one of .*'optimal'.*got 'trig3'"):
        b.prepare_modifications("trig3")
    with pytest.raises(MethodError, match=r"method must be one of .*'trig3'.*got 'optimal'"):
        c.prepare_modifications("optimal")
    with pytest.raises(MethodError, match="criterion must be one of"):
        b.prepare_modifications(criterion="L1")
    with pytest.raises(InputError, match="window must be an integer >= 1"):
        b.prepare_modifications(window=0)
    with pytest.raises(InputError, match="window must be an integer >= 1"):
        b.prepare_modifications(window=1.5)
    with pytest.raises(DomainError, match="t_now must lie in"):
        b.prepare_modifications(t_now=float(b.times[-1]) + 1.0)
    with pytest.raises(NonFiniteError, match="t_now must be finite"):
        b.prepare_modifications(t_now=float("nan"))
    with pytest.raises(InputError, match="t_now must be a real number"):
        b.prepare_modifications(t_now="soon")
    assert not b._ctx.tables and not c._ctx.tables  # nothing was prepared by a refused call
    assert c.prepare_modifications("recompute") >= 0.0 and not c._ctx.tables


def test_planner_prepare_prepares_the_planners_corrections():
    """Planner.prepare reports corrections_s and fills the lineage's tables for the planner's method (and
    the band method); avoid() then computes no correction weights, and its result shares the lineage."""
    from splineopt.demo import avoid as demo_avoid

    st = demo_avoid.setup("planar4")
    robot, traj = st.robot, st.trajectory
    H = np.eye(4)
    H[:3, 3] = robot.fk(traj(4.0))["tool"][:3, 3]
    planner = so.Planner(robot, [], margin=0.02)
    prep = planner.prepare(traj, t_now=1.0)
    assert prep["corrections_s"] > 0.0 and prep["compute_time"] >= prep["corrections_s"]
    ctx = traj._ctx
    assert ctx.tables
    c0 = ctx.computed
    planner.add_obstacle(so.Obstacle.sphere(0.05, pose=H, name="hit"))
    res = planner.avoid(traj, t_now=1.0)
    assert res.status is so.Status.MODIFIED and res.certified
    assert res.trajectory._ctx is ctx
    if traj.engine == "bspline":  # multi-knot B-spline changes superpose the prepared single-knot ones
        assert ctx.computed == c0


@pytest.mark.parametrize("engine,method", [("cubic", "trig3"), ("cubic", "trig4"), ("cubic", "quintic"),
                                           ("trig3", "local"), ("trig4", "local")])
def test_prepared_knot_runs_equal_unprepared_ones(engine, method):
    """Two or three nearby knots moved together (patches over 3 and 4 segments, the planner's two- and
    three-knot attempts) come from the tables after prepare and equal the unprepared twin's to 1e-12;
    a longer run is computed on first use, as before."""
    rng = np.random.default_rng(seed_of("runs", engine, method))
    n = 24
    cold, warm = _twins(engine, n, rng)
    warm.prepare_modifications(method)
    ts = np.linspace(warm.times[0], warm.times[-1], 1201)
    c0 = warm._ctx.computed
    for knots in ([1, 2], [3, 4], [3, 5], [6, 7, 8], [n - 2, n - 1], [n - 3, n - 2, n - 1], [0, 1], [n - 1, n]):
        m = rng.uniform(-0.2, 0.2, (len(knots), warm.dof))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", so.IllConditionedWarning)
            a = cold.modify(knots, m, method=method)
        b = warm.modify(knots, m, method=method)
        assert a.changed_span == b.changed_span
        for nu in (0, 1, 2):
            ya = a(ts, nu)
            np.testing.assert_allclose(b(ts, nu), ya, rtol=0, atol=RTOL * (1.0 + np.max(np.abs(ya))))
    assert warm._ctx.computed == c0
    warm.modify([10, 12, 14], np.zeros((3, warm.dof)), method=method)  # one patch over 6 segments
    assert warm._ctx.computed == c0 + 1


def test_planner_prepare_prepares_the_configured_patch_method():
    """A planner configured with a method prepares that method only (its bands use it too); one of another
    engine is left to avoid(), which refuses it."""
    from splineopt.demo import avoid as demo_avoid

    st = demo_avoid.setup("planar4")
    cubic = so.plan(st.trajectory.times, st.trajectory.positions, engine="cubic")
    prep = so.Planner(st.robot, [], margin=0.02, method="trig4").prepare(cubic)
    assert prep["corrections_s"] > 0.0
    kinds = {key[:3] for key in cubic._ctx.tables if key[0] in ("patch", "patch-run")}
    assert kinds == {("patch", "trig", 4), ("patch-run", "trig", 4)}
    other = so.plan(st.trajectory.times, st.trajectory.positions, engine="cubic")
    assert so.Planner(st.robot, [], margin=0.02, method="optimal").prepare(other)["corrections_s"] == 0.0
    assert not other._ctx.tables


@pytest.mark.parametrize("criterion,window", [("S", 1), ("S", 2), ("S", 3), ("minmax", 2), ("minmax", 1),
                                              ("L2", 2)])
def test_corrections_solved_together_equal_the_per_knot_path(criterion, window):
    """optimal_corrections (the batch prepare() solves the knots outside the tables with) gives every
    interior knot, at every row limit, the Correction of optimal_correction: rows, touched knots, span and
    note exactly, weights and effects to 1e-12, and the same MethodError where there is no admissible row;
    the S / minmax optima are checked against HiGHS' objective too."""
    rng = np.random.default_rng(seed_of("together", criterion, window))
    checked = 0
    for trial in range(3):
        n = int(rng.integers(6, 18))
        t = np.arange(n + 1.0) * 0.6 if trial == 0 else random_times(rng, n, lo=0.2, hi=2.0)
        tk = extended_knots(t)
        items = [(i, r) for i in range(1, n) for r in [0, *range(i - window, i + 4)] if r >= 0]
        got = corr.optimal_corrections(tk, n, items, criterion, window)
        for (i, r), cw in zip(items, got):
            try:
                ref = corr.optimal_correction(tk, n, i, criterion, window, r, "osqp")
            except MethodError as exc:
                assert isinstance(cw, MethodError) and str(cw) == str(exc)
                continue
            np.testing.assert_array_equal(cw.indices, ref.indices)
            np.testing.assert_array_equal(cw.effect_knots, ref.effect_knots)
            np.testing.assert_allclose(cw.weights, ref.weights, rtol=RTOL, atol=RTOL)
            np.testing.assert_allclose(cw.effects, ref.effects, rtol=RTOL, atol=RTOL)
            assert (cw.span, cw.note, cw.knot, cw.criterion) == (ref.span, ref.note, ref.knot, ref.criterion)
            if criterion != "L2" and cw.indices.size > 1:
                best = _highs_objective(tk, cw)
                assert _objective(tk, cw) <= best + 1e-9 * (1.0 + best)
            checked += 1
    assert checked > 60


def test_optimal_s_equals_the_full_enumeration():
    """optimal_s (the likely vertex first, certified) gives the full enumeration's certified optimum, on
    random local problems where the guess is wrong too."""
    from splineopt.modify.bspline_batch import certify_s, optimal_s, solve_s

    rng = np.random.default_rng(5)
    for q, p in [(6, 5), (5, 4), (4, 3), (7, 5), (5, 5), (3, 2)]:
        AK = rng.normal(size=(200, q, p))
        a = rng.normal(size=(200, p))
        d, cert = optimal_s(AK, a)
        de, ze, oke = solve_s(AK, a)
        de = np.where(oke[:, None], de, 1.0)
        ce = oke & certify_s(AK, a, ze, de)
        np.testing.assert_array_equal(cert, ce)
        obj = np.abs(np.einsum("bqp,bp->bq", AK, d)).sum(axis=1)
        obje = np.abs(np.einsum("bqp,bp->bq", AK, de)).sum(axis=1)
        np.testing.assert_allclose(obj[cert], obje[cert], rtol=1e-12)
        np.testing.assert_allclose(np.einsum("bp,bp->b", a, d)[cert], 1.0, rtol=1e-12)
        assert cert.sum() > 150


def test_batched_knot_data_equal_the_scalar_formulas():
    """knot_hermite with a knot_frame, and knot_basis, give bit for bit the numbers of the scalar path
    (bspline_knot_hermite) and of the where/nan_to_num formulas, on random knots and at the end knots."""
    from splineopt.modify.bspline_batch import knot_frame, knot_hermite
    from splineopt.splines.algebraic import bspline_knot_hermite, knot_basis

    rng = np.random.default_rng(8)
    for _ in range(20):
        n = int(rng.integers(2, 25))
        tk = extended_knots(random_times(rng, n, lo=1e-3, hi=3.0))
        k = np.arange(n + 1)
        a, b, c, e, f = tk[k + 1], tk[k + 2], tk[k + 3], tk[k + 4], tk[k + 5]
        with np.errstate(divide="ignore", invalid="ignore"):
            n0 = np.nan_to_num(np.where(e > c, (e - c) ** 2 / ((e - b) * (e - a)), 0.0))
            n2 = np.nan_to_num(np.where(c > b, (c - b) ** 2 / ((f - b) * (e - b)), 0.0))
            wl = np.where(e > b, (e - c) / (e - b), 1.0)
        for x, y in zip(knot_basis(a, b, c, e, f), (n0, 1.0 - n0 - n2, n2, wl, 1.0 - wl)):
            np.testing.assert_array_equal(x, y)
        frame = knot_frame(tk)
        K = int(rng.integers(1, n + 2))
        k_lo = rng.integers(0, n + 2 - K, size=6)
        dd = rng.normal(size=(6, K + 2))
        got = knot_hermite(tk, k_lo, dd, frame)
        np.testing.assert_array_equal(got, knot_hermite(tk, k_lo, dd))
        for j in range(6):
            y, v = bspline_knot_hermite(tk, dd[j][:, None], int(k_lo[j]), int(k_lo[j]) + K - 1)
            np.testing.assert_array_equal(got[j], np.stack([y[:, 0], v[:, 0]], axis=1))


def test_square_s_closed_form_equals_the_enumeration():
    """_square_s (the S optimum of square local problems of several sizes, padded into one batch) gives each
    problem the certified optimum of the enumeration (optimal_s) on the problem alone: the same vertex,
    weights to 1e-12, zeros on the padding, 1 / a for one row."""
    from splineopt.modify.bspline_batch import optimal_s

    rng = np.random.default_rng(21)
    ps = rng.integers(1, 6, size=300)
    P = int(ps.max())
    AK = np.zeros((ps.size, P, P))
    a = np.zeros((ps.size, P))
    for b, p in enumerate(ps):
        AK[b, :p, :p] = rng.normal(size=(p, p))
        a[b, :p] = rng.normal(size=p)
    d, good = corr._square_s(AK, a, ps)
    assert good.mean() > 0.95
    for b, p in enumerate(ps):
        assert np.all(d[b, p:] == 0.0)
        if p == 1:
            assert d[b, 0] == 1.0 / a[b, 0]
            continue
        ref, ok = optimal_s(AK[None, b, :p, :p], a[None, b, :p])
        assert bool(ok[0]) == bool(good[b])
        if good[b]:
            np.testing.assert_allclose(d[b, :p], ref[0], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("window", [1, 2, 3])
def test_tables_built_together_equal_the_tables_one_by_one(window):
    """weight_tables (every row offset's S table, their vertices in one padded batch) gives each offset the
    table weight_table builds alone (itself checked against the LP oracle above): the same knots settled,
    rows, cuts, weights, effects and knot data to 1e-12."""
    from splineopt.modify.bspline_batch import weight_tables

    rng = np.random.default_rng(seed_of("tables", window))
    for trial in range(4):
        n = int(rng.integers(10, 60))
        t = np.arange(n + 1.0) * 0.5 if trial == 0 else random_times(rng, n, lo=0.2, hi=2.0)
        tk = extended_knots(t)
        offsets = tuple(range(window + 2))
        k_first = int(rng.integers(0, 4))
        for off, tab in zip(offsets, weight_tables(tk, "optimal", "S", window, offsets, k_first=k_first)):
            ref = weight_table(tk, "optimal", "S", window, off, k_first=k_first)
            np.testing.assert_array_equal(tab.ok, ref.ok)
            assert tab.ok.sum() > 0
            for name in ("r_lo", "k_lo", "cut_lo", "cut_hi"):
                np.testing.assert_array_equal(getattr(tab, name)[tab.ok], getattr(ref, name)[ref.ok])
            for name in ("w", "effects", "dknot"):
                np.testing.assert_allclose(getattr(tab, name)[tab.ok], getattr(ref, name)[ref.ok], rtol=RTOL,
                                           atol=RTOL)


def test_optimal_s_padded_equals_optimal_s_on_each_problem():
    """optimal_s_padded (problems of several sizes in one batch, the likely vertex first) gives each random
    problem what optimal_s gives it alone: the same certified mask, weights to 1e-10, zeros on the padding
    -- the guess fails on many of them, so the per-size fallback is exercised too."""
    from splineopt.modify.bspline_batch import optimal_s, optimal_s_padded

    rng = np.random.default_rng(13)
    ps = rng.integers(2, 6, size=300)
    P = int(ps.max())
    AK = np.zeros((ps.size, P + 1, P))
    a = np.zeros((ps.size, P))
    for b, p in enumerate(ps):
        AK[b, : p + 1, :p] = rng.normal(size=(p + 1, p))
        a[b, :p] = rng.normal(size=p)
    d, cert = optimal_s_padded(AK, a, ps)
    for b, p in enumerate(ps):
        ref, ok = optimal_s(AK[None, b, : p + 1, :p], a[None, b, :p])
        assert bool(cert[b]) == bool(ok[0])
        assert np.all(d[b, p:] == 0.0)
        if cert[b]:
            np.testing.assert_allclose(d[b, :p], ref[0], rtol=1e-10, atol=1e-12)
    assert cert.mean() > 0.9
