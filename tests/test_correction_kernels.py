"""The compiled B-spline correction tables and end-knot corrections (splineopt.modify.bspline_compiled).

Oracles: the numpy path of :mod:`splineopt.modify.bspline_batch` and
:func:`splineopt.modify.bspline_optimal.optimal_corrections` (itself tested against the LP solver and HiGHS in
test_prepare_modifications.py), the LP path with ``CLOSED_FORM`` off, and the scalar formulas of
:func:`splineopt.splines.algebraic.bspline_knot_hermite`.  The prepare() paths with the kernel on and off are
both run by test_prepare_modifications.py (its ``corrections_path`` fixture).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from conftest import random_problem, random_times, seed_of

import splineopt as so
import splineopt.modify.bspline_optimal as corr
from splineopt.modify import bspline_batch as batch
from splineopt.modify import bspline_compiled as compiled
from splineopt.modify.bspline_weights import correction_weights
from splineopt.splines.algebraic import bspline_knot_hermite
from splineopt.splines.bspline_basis import extended_knots

pytest.importorskip("numba")

RTOL = 1e-12


@pytest.fixture
def kernel():
    """The kernel loaded for the test, the previous state restored after it."""
    was = compiled._kernels is not None
    assert compiled.use_compiled_corrections(True)
    yield
    compiled.use_compiled_corrections(was)


def _knots(rng, n, uniform):
    return extended_knots(np.arange(n + 1.0) * 0.6 if uniform else random_times(rng, n, lo=0.2, hi=1.8))


def _close(a, b):
    np.testing.assert_allclose(a, b, rtol=RTOL, atol=RTOL * (1.0 + float(np.max(np.abs(b), initial=0.0))))


def test_knot_data_are_those_of_numpy_bit_for_bit(kernel):
    """Interior knot values and knot frame equal the numpy functions' exactly, on intervals from 5e-8 s to 200 s."""
    rng = np.random.default_rng(seed_of("knot-data"))
    for _ in range(60):
        n = int(rng.integers(2, 40))
        scale = 10.0 ** float(rng.integers(-6, 3))
        h = rng.uniform(0.05, 2.0, n) * scale
        t = rng.uniform(-5.0, 5.0) * scale + np.concatenate([[0.0], np.cumsum(h)])
        tk = extended_knots(t)
        V, frame = compiled.knot_data(tk)
        np.testing.assert_array_equal(V, batch.interior_knot_values(tk))
        np.testing.assert_array_equal(frame, batch.knot_frame(tk))


@pytest.mark.parametrize("method,window", [("optimal", 1), ("optimal", 2), ("optimal", 3), ("optimal", 4),
                                           ("one-point", 2)])
def test_tables_equal_the_numpy_tables(kernel, method, window):
    """Every table (each row offset a later t_now may impose, from a first knot) marks the same knots
    settled and holds their rows, cuts, weights, effects and knot-data changes as numpy's (to 1e-12), on
    uniform and random knots."""
    rng = np.random.default_rng(seed_of("tables", method, window))
    settled = 0
    for trial in range(12):
        n = int(rng.integers(4, 40))
        tk = _knots(rng, n, uniform=trial % 4 == 0)
        V, frame = batch.interior_knot_values(tk), batch.knot_frame(tk)
        offsets = tuple(range(window + 2)) if method == "optimal" else (0,)
        k_first = int(rng.integers(0, 4))
        ref = batch.weight_tables(tk, method, "S", window, offsets, k_first=k_first, values=V, frame=frame)
        got = compiled.tables(tk, method, window, offsets, k_first, V, frame)
        assert len(got) == len(ref)
        for a, b in zip(got, ref):
            np.testing.assert_array_equal(a.ok, b.ok)
            ok = b.ok
            settled += int(ok.sum())
            assert a.k_first == b.k_first and a.w.shape == b.w.shape and a.dknot.shape == b.dknot.shape
            for name in ("r_lo", "k_lo", "cut_lo", "cut_hi"):
                np.testing.assert_array_equal(getattr(a, name)[ok], getattr(b, name)[ok])
            for name in ("w", "effects", "dknot"):
                _close(getattr(a, name)[ok], getattr(b, name)[ok])
            assert not any(x.flags.writeable for x in (a.ok, a.w, a.effects, a.dknot))
    assert settled > 100


def _fields(got):
    """``(indices, weights, effect_knots, effects, span, dknot)`` of an entry of compiled.corrections(): a tuple
    the kernel settled (dknot from it) or a Correction of the numpy path (dknot None)."""
    if isinstance(got, tuple):
        r_lo, w, k_lo, dknot, span, knots, effects = got
        assert k_lo == max(r_lo - 2, 0)
        assert not any(x.flags.writeable for x in (w, dknot, knots, effects))
        return np.arange(r_lo, r_lo + w.shape[0]), w, knots, effects, span, dknot
    return got.indices, got.weights, got.effect_knots, got.effects, got.span, None


def _same_as(got, ref):
    """Assert an entry of compiled.corrections() is the per-knot path's Correction ``ref`` (rows, effect knots and
    span exactly, weights and effects to RTOL); returns its ``(indices, weights, dknot)``."""
    indices, weights, knots, effects, span, dknot = _fields(got)
    assert span == ref.span
    np.testing.assert_array_equal(indices, ref.indices)
    np.testing.assert_array_equal(knots, ref.effect_knots)
    _close(weights, ref.weights)
    _close(effects, ref.effects)
    return indices, weights, dknot


@pytest.mark.parametrize("kind", ["decades", "tiny-and-unit", "near-uniform"])
def test_tables_equal_the_numpy_tables_on_extreme_spacings(kernel, kind):
    """Spacings over four decades, 1 ms intervals among 1 s ones, and intervals uniform to 1e-9 (where vertices
    nearly tie): the same settled knots as numpy's tables and the same weights, effects and knot-data changes
    (to 1e-12 relative), for windows 1-3 and every row offset."""
    rng = np.random.default_rng(seed_of("extreme", kind))
    settled = 0
    for _ in range(8):
        n = int(rng.integers(6, 30))
        if kind == "decades":
            h = 10.0 ** rng.uniform(-3.0, 1.0, n)
        elif kind == "tiny-and-unit":
            h = np.where(rng.random(n) < 0.3, 1e-3, 1.0)
        else:
            h = 0.5 * (1.0 + 1e-9 * rng.normal(size=n))
        tk = extended_knots(np.concatenate([[0.0], np.cumsum(h)]))
        V, frame = batch.interior_knot_values(tk), batch.knot_frame(tk)
        for window in (1, 2, 3):
            offsets = tuple(range(window + 2))
            ref = batch.weight_tables(tk, "optimal", "S", window, offsets, values=V, frame=frame)
            for a, b in zip(compiled.tables(tk, "optimal", window, offsets, 0, V, frame), ref):
                np.testing.assert_array_equal(a.ok, b.ok)
                ok = b.ok
                settled += int(ok.sum())
                for name in ("r_lo", "cut_lo", "cut_hi"):
                    np.testing.assert_array_equal(getattr(a, name)[ok], getattr(b, name)[ok])
                for name in ("w", "effects", "dknot"):
                    x, y = getattr(a, name)[ok], getattr(b, name)[ok]
                    np.testing.assert_allclose(x, y, rtol=RTOL, atol=RTOL * (1.0 + np.abs(y)).max(initial=1.0))
    assert settled > 300


def _scalar_dknot(tk, n, indices, weights):
    """Oracle: the knot-data change (value, velocity) of a correction at knots max(r_lo - 2, 0) .. min(r_hi, n),
    by the scalar formulas of bspline_knot_hermite."""
    r_lo, r_hi = int(indices[0]), int(indices[-1]) + 1
    k_lo, k_hi = max(r_lo - 2, 0), min(r_hi - 1, n)
    dd = np.zeros(k_hi - k_lo + 3)
    dd[r_lo - k_lo : r_hi - k_lo] = weights
    dy, dv = bspline_knot_hermite(tk, dd[:, None], k_lo, k_hi)
    return np.stack([dy[:, 0], dv[:, 0]], axis=1)


def _items(n, window):
    """Every (knot, row limit) a t_now can give a knot, the ends' shrunk windows among them."""
    out = []
    for k in range(0, n + 1):
        for r in [0, *range(max(k + 1 - window, 1), k + 4)]:
            out.append((k, r))
    return list(dict.fromkeys(out))


@pytest.mark.parametrize("window", [1, 2, 3])
def test_end_corrections_equal_the_numpy_path_and_the_lp(kernel, window):
    """The corrections solved together: numpy's Correction (rows, knots and span exactly; weights and effects
    to 1e-12) or the per-knot path's at the end knots, the same MethodError where no row is admissible, the
    LP's answer with ``CLOSED_FORM`` off, and a knot-data change equal to the scalar formulas'."""
    rng = np.random.default_rng(seed_of("end", window))
    compared = from_kernel = 0
    for trial in range(6):
        n = int(rng.integers(4, 18))
        tk = _knots(rng, n, uniform=trial == 0)
        V, frame = batch.interior_knot_values(tk), batch.knot_frame(tk)
        items = _items(n, window)
        inner = [it for it in items if 0 < it[0] < n]
        ref = dict(zip(inner, corr.optimal_corrections(tk, n, inner, "S", window, values=V)))
        got = compiled.corrections(tk, n, items, "optimal", window, V, frame)
        for (k, min_row), g in zip(items, got):
            if k in (0, n):  # the end-knot rule: what the per-knot path gives, or left to it where it raises
                try:
                    r = correction_weights(tk, k, method="optimal", window=window, min_row=min_row)
                except so.MethodError:
                    assert g is None
                    continue
            else:
                r = ref[(k, min_row)]
            if isinstance(r, so.MethodError):
                assert isinstance(g, so.MethodError) and str(g) == str(r)
                continue
            indices, weights, dknot = _same_as(g, r)
            compared += 1
            if trial < 2 and 0 < k < n:
                corr.CLOSED_FORM = False
                try:
                    with warnings.catch_warnings():
                        warnings.simplefilter("ignore")
                        lp = correction_weights(tk, k, method="optimal", criterion="S", window=window,
                                                min_row=min_row)
                finally:
                    corr.CLOSED_FORM = True
                _close(weights, lp.weights)
            if dknot is None:
                continue
            from_kernel += 1
            _close(dknot, _scalar_dknot(tk, n, indices, weights))
    assert compared > 50 and from_kernel > 0.8 * compared


def test_one_point_corrections_equal_the_per_knot_path(kernel):
    """One-point (eq. 11) and the end-knot rule at every knot: the per-knot path's correction (rows, knots,
    span exactly; weights and effects to 1e-12) and the scalar formulas' knot-data change; a row limit above
    the moved row is left to the per-knot path (which raises)."""
    rng = np.random.default_rng(seed_of("one-point"))
    for trial in range(8):
        n = int(rng.integers(3, 25))
        tk = _knots(rng, n, uniform=trial == 0)
        V, frame = batch.interior_knot_values(tk), batch.knot_frame(tk)
        items = [(k, 0) for k in range(n + 1)] + [(k, k + 2) for k in range(n + 1)]
        for (k, min_row), g in zip(items, compiled.corrections(tk, n, items, "one-point", 2, V, frame)):
            try:
                r = correction_weights(tk, k, method="one-point", min_row=min_row)
            except so.MethodError:
                assert g is None
                continue
            indices, weights, dknot = _same_as(g, r)
            _close(dknot, _scalar_dknot(tk, n, indices, weights))


@pytest.mark.parametrize("method", ["optimal", "one-point"])
def test_prepared_corrections_are_the_per_knot_ones(kernel, method):
    """After prepare_modifications (with t_now), correction() at every later knot and under the row limit of
    every later t_now up to the knot before it is the per-knot path's Correction: rows, knots, span and note
    exactly, weights and effects to 1e-12, computing nothing; the same MethodError where it raises."""
    rng = np.random.default_rng(seed_of("prepared", method))
    t, q, v0, vn = random_problem(rng, 14, 2)
    traj = so.plan(t, q, v0=v0, vn=vn, engine="bspline")
    traj.prepare_modifications(method, t_now=float(t[1]) + 0.05)
    checked = 0
    for k in range(2, 15):  # every row limit a t_now in (t_(k-5), t_(k-1)] imposes (those prepare() covers)
        for t_now in (None, *np.linspace(float(t[max(k - 5, 0)]), float(t[k - 1]), 9)[1:].tolist()):
            if t_now is not None and t_now <= float(t[1]) + 0.05:
                continue
            min_row = 0 if t_now is None else int(np.searchsorted(traj.knot_vector, t_now, side="left"))
            try:
                ref = correction_weights(traj.knot_vector, k, method=method, min_row=min_row)
            except so.MethodError as exc:
                with pytest.raises(so.MethodError) as err:
                    traj.correction(k, method=method, t_now=t_now)
                assert str(err.value).split(" (")[0] == str(exc).split(" (")[0]
                continue
            c0 = traj._ctx.computed
            got = traj.correction(k, method=method, t_now=t_now)
            assert traj._ctx.computed == c0, f"knot {k}, t_now {t_now}: not prepared"
            assert (got.knot, got.method, got.criterion, got.span, got.note, got.n_knots) == \
                (ref.knot, ref.method, ref.criterion, ref.span, ref.note, ref.n_knots)
            np.testing.assert_array_equal(got.indices, ref.indices)
            np.testing.assert_array_equal(got.effect_knots, ref.effect_knots)
            _close(got.weights, ref.weights)
            _close(got.effects, ref.effects)
            checked += 1
    assert checked >= 40


def test_uncertified_vertices_go_to_the_numpy_path(kernel, monkeypatch):
    """With a dual certificate nothing can pass, the kernel settles only the one-row problems (no vertex to
    certify): the tables mark every other knot unsettled and the end corrections come from the numpy path;
    a prepared trajectory's modifications still equal an unprepared twin's."""
    monkeypatch.setattr(compiled, "DUAL_TOL", -2.0)
    rng = np.random.default_rng(seed_of("uncertified"))
    tk = _knots(rng, 20, uniform=False)
    V, frame = batch.interior_knot_values(tk), batch.knot_frame(tk)
    for tab in compiled.tables(tk, "optimal", 2, (0, 1, 2, 3), 0, V, frame):
        assert not tab.ok.any()
    items = [it for it in _items(20, 2) if 0 < it[0] < 20]
    for g, r in zip(compiled.corrections(tk, 20, items, "optimal", 2, V, frame),
                    corr.optimal_corrections(tk, 20, items, "S", 2, values=V)):
        if isinstance(r, so.MethodError):
            continue
        indices, weights, _, _, _, dknot = _fields(g)
        if indices.size > 1:
            assert dknot is None
        _close(weights, r.weights)
    t, q, v0, vn = random_problem(rng, 16, 3)
    warm, cold = so.plan(t, q, v0=v0, vn=vn, engine="bspline"), so.plan(t, q, v0=v0, vn=vn, engine="bspline")
    warm.prepare_modifications("optimal", t_now=float(t[2]) + 0.01)
    ts = np.linspace(t[0], t[-1], 401)
    t_now = float(t[2]) + 0.01
    compared = 0
    for k in range(3, 17):
        m = rng.uniform(-0.2, 0.2, 3)
        try:
            a = cold.modify(k, m, t_now=t_now)
        except so.MethodError as exc:  # no admissible row after t_now: refused alike
            with pytest.raises(so.MethodError, match=str(exc)[:40]):
                warm.modify(k, m, t_now=t_now)
            continue
        _close(warm.modify(k, m, t_now=t_now)(ts), a(ts))
        compared += 1
    assert compared >= 10


def test_turned_off_stays_off_after_warm_up():
    """use_compiled_corrections(False) is not undone by a trajectory's warm_up (the numpy path stays)."""
    was = compiled._kernels is not None
    try:
        assert compiled.use_compiled_corrections(False) is False
        rng = np.random.default_rng(5)
        t, q, v0, vn = random_problem(rng, 8, 2)
        so.plan(t, q, v0=v0, vn=vn, engine="bspline").warm_up()
        assert not compiled.compiled("optimal", "S")
        assert compiled.knot_data(extended_knots(t)) is None
        assert compiled.use_compiled_corrections(True) and compiled.compiled("optimal", "S")
        assert compiled.compiled("one-point", "minmax") and not compiled.compiled("optimal", "minmax")
        assert not compiled.compiled("three-point", "S")
    finally:
        compiled.use_compiled_corrections(was)


@pytest.mark.parametrize("method", ["optimal", "one-point"])
def test_unprepared_modifications_equal_the_numpy_path(method):
    """Without prepare_modifications the first modification (and correction()) of each knot, under several
    t_now, comes from the kernel and equals the numpy per-knot path's on a twin (positions, velocities and
    accelerations to 1e-12; the Correction's rows, span and note exactly), raising the same errors."""
    was = compiled._kernels is not None
    rng = np.random.default_rng(seed_of("unprepared", method))
    t, q, v0, vn = random_problem(rng, 12, 3)
    fast, slow = (so.plan(t, q, v0=v0, vn=vn, engine="bspline") for _ in range(2))
    ts = np.linspace(t[0], t[-1], 601)
    compared = 0
    try:
        for k in range(0, 13):
            for t_now in (None, float(t[max(k - 3, 0)]) + 0.1, float(t[max(k - 1, 0)]) + 0.05):
                m = rng.uniform(-0.2, 0.2, 3)
                results = []
                for traj, on in ((fast, True), (slow, False)):
                    compiled.use_compiled_corrections(on)
                    try:
                        results.append((traj.modify(k, m, method=method, t_now=t_now),
                                        traj.correction(k, method=method, t_now=t_now) if k else None))
                    except so.SplineoptError as exc:
                        results.append(exc)
                a, b = results
                if isinstance(b, Exception):
                    assert type(a) is type(b) and str(a) == str(b)
                    continue
                for nu in (0, 1, 2):
                    ya, yb = a[0](ts, nu), b[0](ts, nu)
                    np.testing.assert_allclose(ya, yb, rtol=0, atol=RTOL * (1.0 + np.max(np.abs(yb))))
                if k:
                    assert (a[1].span, a[1].note) == (b[1].span, b[1].note)
                    np.testing.assert_array_equal(a[1].indices, b[1].indices)
                    _close(a[1].weights, b[1].weights)
                compared += 1
    finally:
        compiled.use_compiled_corrections(was)
    assert compared >= 20
