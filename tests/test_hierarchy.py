"""Swept bounding spheres (splineopt.geometry.hierarchy) in check(): never a false certificate.

Oracles: dense sampling of splineopt.clearance on a fresh Scene of fresh obstacles (no cache shared with the
code under test) for obstacles, Bullet through pybullet for the self pairs; the certificates of check()
without spheres for agreement.
"""

from __future__ import annotations

import numpy as np
import pytest
from _oracles import bullet_self_clearance, fresh_dense_min

import splineopt as so
import splineopt.models as models
from splineopt.geometry.hierarchy import SweptSpheres

MARGIN = 0.02


def _pose(c):
    H = np.eye(4)
    H[:3, 3] = c
    return H


def _case(rng, robot, moving: bool):
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.6, 1.2, 7))])
    mid = 0.5 * (robot.lower + robot.upper)
    span = 0.4 * (robot.upper - robot.lower)
    q = mid + rng.uniform(-1, 1, (8, robot.dof)) * np.minimum(span, 1.2)
    traj = so.plan(t, q, engine="bspline")
    t_hit = float(rng.uniform(t[1], t[-2]))
    link = robot.collision_links[-1]
    u = rng.normal(0, 1, 3) * (np.array([1, 1, 0]) if robot.dof == 4 else 1)
    p = robot.fk(traj(t_hit))[link][:3, 3] + u / np.linalg.norm(u) * rng.uniform(0.0, 0.4)
    if robot.dof == 4:  # the planar arm sweeps its plane: half the balls float above it, some just clear
        p[2] += float(rng.choice([0.0, rng.uniform(0.1, 0.25)]))
    r = float(rng.uniform(0.05, 0.12))
    v = rng.normal(0, 0.15, 3) if moving else None

    def make():
        if v is None:
            return [so.Obstacle.sphere(r, pose=_pose(p), name="ball")]
        return [so.Obstacle.sphere(r, pose=lambda s: _pose(p + v * (float(s) - t_hit)),
                                   max_speed=float(np.linalg.norm(v)) + 1e-9, name="ball")]

    return traj, make


@pytest.mark.parametrize("name", ["planar4", "arm7"])
def test_swept_check_never_certifies_what_dense_sampling_violates(name):
    robot = models.robot(name)
    rng = np.random.default_rng(7 if name == "arm7" else 8)
    certified = violated = 0
    for trial in range(8):
        traj, make = _case(rng, robot, moving=trial % 2 == 1)
        tn = float(traj.times[-1])
        t_prep = float(rng.uniform(0, 1.0))
        sw = SweptSpheres(traj, robot, (t_prep, tn))
        a = float(rng.uniform(t_prep, tn / 2))
        rep = so.check(traj, robot, so.Scene(make()), margin=MARGIN, t_span=(a, tn), swept=sw, self_collision=False)
        plain = so.check(traj, robot, so.Scene(make()), margin=MARGIN, t_span=(a, tn), self_collision=False)
        dense, _ = fresh_dense_min(robot, make, traj, np.linspace(a, tn, 3001))
        if rep.certified:
            certified += 1
            assert dense >= MARGIN - 1e-9, (trial, dense)
        else:
            assert rep.conflicts or rep.uncovered
        violated += dense < MARGIN
        # the spheres only remove samples: the same verdict as the plain sweep here
        assert rep.certified == plain.certified, (trial, rep.reason, plain.reason)
        assert rep.evaluations <= plain.evaluations + 5
    assert certified and violated


def test_swept_check_sweeps_what_lies_outside_the_grid():
    """Spheres built on [t_p, t_n] only: a check from t_0 must still find a conflict before t_p."""
    robot = models.robot("planar4")
    t = np.linspace(0, 6, 7)
    q = np.linspace(-0.5, 0.5, 7)[:, None] * np.ones(robot.dof)
    traj = so.plan(t, q, engine="bspline")
    p = robot.fk(traj(0.5))["link4"][:3, 3]
    make = lambda: [so.Obstacle.sphere(0.05, pose=_pose(p), name="ball")]  # noqa: E731
    sw = SweptSpheres(traj, robot, (2.0, 6.0))
    rep = so.check(traj, robot, so.Scene(make()), margin=MARGIN, swept=sw)
    assert not rep.certified
    assert any(c.t_start <= 0.5 <= c.t_end for c in rep.conflicts)


def test_swept_spheres_of_another_trajectory_are_ignored():
    robot = models.robot("planar4")
    t = np.linspace(0, 6, 7)
    q = np.linspace(-0.5, 0.5, 7)[:, None] * np.ones(robot.dof)
    traj = so.plan(t, q, engine="bspline")
    other = so.plan(t, q + 0.3, engine="bspline")
    p = robot.fk(traj(3.0))["link4"][:3, 3]
    make = lambda: [so.Obstacle.sphere(0.05, pose=_pose(p), name="ball")]  # noqa: E731
    sw = SweptSpheres(other, robot, (0.0, 6.0))
    assert not sw.built_on(traj)
    rep = so.check(traj, robot, so.Scene(make()), margin=MARGIN, swept=sw)
    assert not rep.certified


def _judge(robot, make, traj, spheres, ts, label):
    """Check ``traj`` with ``spheres`` against a fresh scene of ``make()`` and, when certified, assert the dense
    clearance at ``ts`` keeps the margin: ``(certified, dense minimum)``, or None when the trajectory leaves
    the joint limits (the oracle's clearance() needs them)."""
    qs = traj(ts)
    if np.any(qs < robot.lower) or np.any(qs > robot.upper):
        return None
    rep = so.check(traj, robot, so.Scene(make()), margin=MARGIN, swept=spheres, self_collision=False)
    dense, _ = fresh_dense_min(robot, make, traj, ts)
    if rep.certified:
        assert dense >= MARGIN - 1e-9, (label, dense)
    return bool(rep.certified), dense


@pytest.mark.parametrize("name", ["planar4", "arm7"])
def test_moved_spheres_certify_modified_trajectories_soundly(name):
    """Spheres of the base grown by the displacement bound, for modifications of 0.05-0.6 rad."""
    robot = models.robot(name)
    rng = np.random.default_rng(21 if name == "arm7" else 22)
    certified = 0
    for trial in range(24 if name == "planar4" else 14):
        traj, make = _case(rng, robot, moving=trial % 2 == 0)
        tn = float(traj.times[-1])
        sw = SweptSpheres(traj, robot, (0.0, tn))
        k = int(rng.integers(2, traj.n_segments - 1))
        m = rng.normal(0, 1, robot.dof) * float(rng.choice([0.05, 0.2, 0.6]))
        new = traj.modify(k, m, method="optimal")
        span = new.changed_span
        mv = sw.moved(new, span)
        assert mv.built_on(new) and not mv.built_on(traj)
        assert np.all(mv.displacement[sw.intervals(span[0], span[1])] >= 0)
        outside = np.flatnonzero((sw.edges[1:] < span[0]) | (sw.edges[:-1] > span[1]))
        assert np.all(mv.displacement[outside] == 0.0)
        judged = _judge(robot, make, new, mv, np.linspace(0, tn, 3001), trial)
        if judged is not None:
            certified += judged[0]
    assert certified


def _moved_reference(sw, base, new, span):
    """SweptSpheres.moved's displacement written out interval by interval from the module docstring: on each
    interval meeting ``span``, D_j = max |dq_j| at its ends + (v - u)^2 / 8 * A_j (A: both trajectories'
    second-derivative bounds over the run of intervals), inflated by 1e-12, times the radii at the strokes."""
    robot = sw.robot
    ks = [k for k in range(sw.mid.size) if sw.edges[k + 1] >= span[0] and sw.edges[k] <= span[1]]
    out = sw.displacement.copy()
    if not ks:
        return out
    ua, ub = sw.edges[ks[0]], sw.edges[ks[-1] + 1]
    acc = np.asarray(new.speed_bound(ua, ub, nu=2)) + np.asarray(base.speed_bound(ua, ub, nu=2))
    for k in ks:
        u, v = sw.edges[k], sw.edges[k + 1]
        D = np.maximum(np.abs(new(u) - base(u)), np.abs(new(v) - base(v))) + (v - u) ** 2 / 8.0 * acc
        D = D * (1.0 + 1e-12) + 1e-12
        R = robot.radii_base.copy()
        for p, j in enumerate(robot.slide_joints.tolist()):
            R = R + (sw.stroke[k, j] + D[j]) * robot.radii_slide[p]
        disp = R @ D
        out[k] = np.where(np.isfinite(disp), out[k] + disp, np.inf)
    return out


@pytest.mark.parametrize("which", ["arm7", "slider"])
def test_moved_displacement_equals_the_per_interval_formula(which, tmp_path):
    """moved() grows exactly the intervals that meet the span (those touching it at an edge included, none
    other), by the docstring's bound computed interval by interval (to rounding: the bound is inflated by
    1e-12), for spans inside, across either end of and off the grid, a span ending on an edge, and a second
    move of moved spheres; a span that is not finite grows every interval to infinity."""
    from test_config_radii import RPR_URDF

    if which == "slider":
        p = tmp_path / "rpr.urdf"
        p.write_text(RPR_URDF)
        robot = so.Robot.from_urdf(p)
        t = np.linspace(0.0, 4.0, 7)
        rng = np.random.default_rng(5)
        q = np.column_stack([rng.uniform(-2.5, 2.5, 7), rng.uniform(-0.15, 0.35, 7), rng.uniform(-1.5, 1.5, 7)])
        traj = so.plan(t, q, engine="bspline")
        assert robot.slide_joints.size
    else:
        robot = models.robot("arm7")
        rng = np.random.default_rng(5)
        traj, _ = _case(rng, robot, moving=False)
    tn = float(traj.times[-1])
    sw = SweptSpheres(traj, robot, (0.1 * tn, 0.9 * tn))
    e = sw.edges
    new = traj.modify(3, rng.normal(0, 0.2, robot.dof), method="optimal")
    spans = [new.changed_span, (e[4], e[9]), (e[0] - 1.0, e[3]), (e[-4], e[-1] + 1.0), (e[6] + 1e-9, e[6] + 2e-9),
             (e[-1] + 0.5, e[-1] + 1.0), (e[0] - 1.0, e[0] - 0.5), (0.0, tn)]
    for span in spans:
        got = sw.moved(new, span).displacement
        want = _moved_reference(sw, traj, new, span)
        assert np.array_equal(got > 0, want > 0), span
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=0)
    # moved spheres moved again: the earlier growth is kept and the new one added
    once = sw.moved(new, new.changed_span)
    newer = new.modify(4, rng.normal(0, 0.1, robot.dof), method="optimal")
    twice = once.moved(newer, newer.changed_span)
    np.testing.assert_allclose(twice.displacement, _moved_reference(once, new, newer, newer.changed_span),
                               rtol=1e-13, atol=0)
    assert np.all(twice.displacement >= once.displacement)
    for bad in ((np.nan, 1.0), (0.0, np.inf)):
        assert np.all(sw.moved(new, bad).displacement == np.inf)
    assert np.all(sw.displacement == 0.0)  # the spheres moved from are left as they were


def test_moved_displacement_bounds_the_element_motion():
    """Every element point of the modified trajectory lies within the grown sphere radius of the base's
    sphere centre at the interval middle (sampled oracle on the element vertices)."""
    robot = models.robot("arm7")
    rng = np.random.default_rng(3)
    traj, _ = _case(rng, robot, moving=False)
    tn = float(traj.times[-1])
    sw = SweptSpheres(traj, robot, (0.0, tn))
    new = traj.modify(4, rng.normal(0, 0.3, robot.dof), method="optimal")
    mv = sw.moved(new, new.changed_span)
    worst = -np.inf
    for k in mv.intervals(*new.changed_span)[::3]:
        for t in np.linspace(sw.edges[k], sw.edges[k + 1], 7):
            robot.place(new(float(t)))
            for e, el in enumerate(robot.elements):
                M = robot.data.oMi[el.joint]
                pts = (el.points @ el.offset[:3, :3].T + el.offset[:3, 3]) @ M.rotation.T + M.translation
                d = np.linalg.norm(pts - mv.centres[k, e], axis=1).max() + el.inflation
                worst = max(worst, d - (mv.radius[k, e] + mv.displacement[k, e]))
    assert worst <= 1e-9


def test_swept_self_pairs_agree_with_bullet():
    """arm7 self pairs through the spheres: a certificate means Bullet finds no pair below the margin."""
    robot = models.robot("arm7")
    rng = np.random.default_rng(99)
    seen = 0
    for _ in range(6):
        traj, _ = _case(rng, robot, moving=False)
        tn = float(traj.times[-1])
        sw = SweptSpheres(traj, robot, (0.0, tn))
        rep = so.check(traj, robot, so.Scene([]), swept=sw, self_margin=0.01)
        plain = so.check(traj, robot, so.Scene([]), self_margin=0.01)
        assert rep.certified == plain.certified
        ts = np.linspace(0, tn, 301)
        d = bullet_self_clearance(robot, np.clip(traj(ts), robot.lower, robot.upper))
        if rep.certified:
            seen += 1
            assert d.min() >= 0.01 - 2e-3  # Bullet's margin-free hull distance, 1-2 mm of tolerance
    assert seen


def test_swept_check_with_a_slider_never_certifies_what_dense_sampling_violates(tmp_path):
    """A revolute-prismatic-revolute arm (the slider's stroke enters the speed radii): spheres built on the
    trajectory and moved to a modification of it; dense oracle on fresh scenes."""
    from test_config_radii import RPR_URDF

    p = tmp_path / "rpr.urdf"
    p.write_text(RPR_URDF)
    robot = so.Robot.from_urdf(p)
    rng = np.random.default_rng(31)
    certified = violated = 0
    for trial in range(10):
        t = np.linspace(0.0, 4.0, 7)
        q = np.column_stack([rng.uniform(-2.5, 2.5, 7), rng.uniform(-0.15, 0.35, 7), rng.uniform(-1.5, 1.5, 7)])
        traj = so.plan(t, q, engine="bspline")
        t_hit = float(rng.uniform(1.0, 3.0))
        centre = robot.fk(traj(t_hit))["hand"][:3, 3] + rng.normal(0, 1, 3) * rng.uniform(0.0, 0.15)
        make = lambda c=centre: [so.Obstacle.sphere(0.05, pose=_pose(c), name="ball")]  # noqa: E731
        sw = SweptSpheres(traj, robot, (0.0, 4.0))
        new = traj.modify(3, rng.normal(0, 0.1, 3), method="optimal")
        for tr, spheres in ((traj, sw), (new, sw.moved(new, new.changed_span))):
            judged = _judge(robot, make, tr, spheres, np.linspace(0.0, 4.0, 2001), trial)
            if judged is not None:
                certified += judged[0]
                violated += judged[1] < MARGIN
    assert certified and violated


def test_interval_bounds_hold_at_dense_samples_and_moving_poses_are_asked_once():
    """SweptSpheres.obstacle_bounds on every grid interval is at most the clearance at 9 samples of it (fresh
    scene oracle), for a static box and for moving balls whose poses come from the absolute grid of
    OBSTACLE_STEP (kept within the intervals asked for); a second call (another check of the same event) asks
    the pose function nothing new, and a span further on only the times it adds.  self_bounds equals its
    formula."""
    from splineopt.geometry import hierarchy
    from splineopt.geometry.proximity import engine_for

    robot = models.robot("arm7")
    rng = np.random.default_rng(41)
    tested = 0
    for trial in range(4):
        traj, make = _case(rng, robot, moving=trial % 2 == 1)
        tn = float(traj.times[-1])
        asked: list[float] = []
        if trial % 2:
            (ball,) = make()
            fn = ball._pose_fn
            obstacles = [so.Obstacle.sphere(float(ball.radius), pose=lambda s, fn=fn, asked=asked: asked.append(s)
                                            or fn(s), max_speed=ball.max_speed, name="ball")]
        else:
            obstacles = [so.Obstacle.box([0.2, 0.1, 0.15], pose=_pose(rng.uniform(-0.3, 0.3, 3) + [0.3, 0.0, 0.4]),
                                         name="box")]
        scene = so.Scene(obstacles)
        eng = engine_for(robot, scene)
        sw = SweptSpheres(traj, robot, (0.0, tn))
        ks = sw.intervals(0.0, 0.6 * tn)
        asked.clear()
        lb = sw.obstacle_bounds(eng, ks)
        first = len(asked)
        again = sw.obstacle_bounds(eng, ks)
        assert np.array_equal(lb, again) and len(asked) == first
        if trial % 2:

            def taus(idx, sw=sw):  # the cells' middles, kept within the intervals asked for
                cells = np.unique(np.floor(sw.mid[idx] / hierarchy.OBSTACLE_STEP))
                lo, hi = sw.edges[idx[0]], sw.edges[idx[-1] + 1]
                return set(np.clip((cells + 0.5) * hierarchy.OBSTACLE_STEP, lo, hi).tolist())

            assert set(asked) == taus(ks) and len(asked) == first
            assert min(asked) >= sw.edges[ks[0]] and max(asked) <= sw.edges[ks[-1] + 1]
            more = sw.intervals(0.0, tn)
            sw.obstacle_bounds(eng, more)
            assert len(asked) == len(taus(ks) | taus(more)) and set(asked) == taus(ks) | taus(more)
        first_obstacle = obstacles[0]
        if trial % 2:
            def fresh(o=first_obstacle, fn=fn):
                return [so.Obstacle.sphere(float(o.radius), pose=fn, max_speed=o.max_speed, name="ball")]
        else:
            def fresh(o=first_obstacle):
                return [so.Obstacle.box([0.2, 0.1, 0.15], pose=o.pose(), name="box")]
        for j in range(0, ks.size, 4):
            k = int(ks[j])
            if not np.isfinite(lb[j]):
                continue
            ts = np.linspace(sw.edges[k], sw.edges[k + 1], 9)
            d, _ = fresh_dense_min(robot, fresh, traj, ts)
            assert lb[j] <= d + 1e-9, (trial, k, lb[j], d)
            tested += 1
        sp = eng.self_pairs
        _same_bounds(sw.self_bounds(sp, ks), _self_bounds_formula(sw, sp, ks))
    assert tested > 40


def test_self_bounds_of_moved_and_rebuilt_spheres_follow_their_own_arrays():
    """The self bounds kept per pair set follow each copy: a moved copy (same spheres, grown displacement)
    and a rebuilt one (its own spheres on the changed span) give their formula's value, and the original
    is unchanged by either."""
    from splineopt.geometry.proximity import engine_for

    robot = models.robot("arm7")
    rng = np.random.default_rng(42)
    traj, _ = _case(rng, robot, moving=False)
    tn = float(traj.times[-1])
    sp = engine_for(robot, so.Scene([])).self_pairs
    sw = SweptSpheres(traj, robot, (0.0, tn))
    ks = sw.intervals(0.0, tn)
    before = sw.self_bounds(sp, ks).copy()
    new = traj.modify(4, rng.normal(0, 0.3, robot.dof), method="optimal")

    for copy in (sw.moved(new, new.changed_span), sw.rebuilt(new, new.changed_span)):
        got = copy.self_bounds(sp, ks)
        _same_bounds(got, _self_bounds_formula(copy, sp, ks))
        assert np.max(np.abs(got - before)) > 1e-6  # the change shows
    assert np.array_equal(sw.self_bounds(sp, ks), before)
    _same_bounds(before, _self_bounds_formula(sw, sp, ks))


def _same_bounds(got, ref):
    """The self bounds equal the formula's: -inf at the same intervals, the rest to 1e-12 m (the compiled loop
    sums in its own order)."""
    assert np.array_equal(np.isneginf(got), np.isneginf(ref))
    fin = np.isfinite(ref)
    assert np.allclose(got[fin], ref[fin], rtol=0.0, atol=1e-12)


def _self_bounds_formula(sw, sp, ks):
    """Oracle: SweptSpheres.self_bounds by its formula, from the spheres' arrays directly."""
    C, Rc, s = sw.centres[ks], sw.centre_radii[ks], sw.s[ks]
    diff = C[:, sp.a] - C[:, sp.b]
    rel = (np.einsum("kpd,kd->kp", Rc[:, sp.a] * sp.exclusive_a[None], s)
           + np.einsum("kpd,kd->kp", Rc[:, sp.b] * sp.exclusive_b[None], s))
    ref = (np.sqrt(np.einsum("kpj,kpj->kp", diff, diff)) - sp.radius_sum[None, :] - rel * sw.half[ks][:, None]
           - sw.displacement[ks][:, sp.a] - sw.displacement[ks][:, sp.b]).min(axis=1)
    return np.where(np.isnan(ref), -np.inf, ref)


def test_compiled_interval_bounds_equal_the_numpy_expression():
    """SweptSpheres.obstacle_bounds by its compiled kernel and by its numpy expression (USE_COMPILED_BOUNDS
    off, the oracle) on static and moving scenes of several pieces, on built and on moved spheres, with a
    NaN centre and an infinite displacement: the same bounds to rounding, -inf exactly where the numpy one
    is, and no NaN."""
    from splineopt.geometry import hierarchy
    from splineopt.geometry.proximity import engine_for

    robot = models.robot("arm7")
    rng = np.random.default_rng(5)
    compared = 0
    for trial in range(6):
        traj, make = _case(rng, robot, moving=trial % 2 == 1)
        tn = float(traj.times[-1])
        extra = so.Obstacle.box([0.1, 0.2, 0.1], pose=_pose(rng.uniform(-0.4, 0.4, 3) + [0.3, 0.0, 0.5]), name="b2")
        scene = so.Scene(list(make()) + [extra])
        eng = engine_for(robot, scene)
        sw = SweptSpheres(traj, robot, (0.0, tn))
        ks = sw.intervals(0.1 * tn, 0.9 * tn)
        if trial == 4:
            sw.centres[ks[3], 2] = np.nan
        if trial == 5:
            sw.displacement[ks[7], 1] = np.inf
        try:
            hierarchy.USE_COMPILED_BOUNDS = True
            got = sw.obstacle_bounds(eng, ks)
            hierarchy.USE_COMPILED_BOUNDS = False
            ref = sw.obstacle_bounds(eng, ks)
        finally:
            hierarchy.USE_COMPILED_BOUNDS = True
        assert not np.any(np.isnan(got))
        assert np.array_equal(np.isneginf(got), np.isneginf(ref))
        fin = np.isfinite(ref)
        assert np.allclose(got[fin], ref[fin], rtol=0.0, atol=1e-12)
        compared += int(fin.sum())
        if trial == 4:
            assert np.isneginf(got[3])
    assert compared > 500


def test_compiled_self_bounds_equal_the_numpy_expression():
    """SweptSpheres.self_bounds by its compiled loop and by its numpy expression (USE_COMPILED_SELF_BASE off,
    the oracle), on built and on moved spheres, with a NaN centre and an infinite centre radius: the same
    bounds to 1e-12 m, -inf exactly where the numpy one is."""
    from splineopt.geometry import hierarchy
    from splineopt.geometry.proximity import engine_for

    compared = 0
    for name in ("arm7", "planar4"):
        robot = models.robot(name)
        sp = engine_for(robot, so.Scene([])).self_pairs
        assert sp.n > 0
        rng = np.random.default_rng(9)
        for trial in range(4):
            traj, _ = _case(rng, robot, moving=False)
            tn = float(traj.times[-1])
            got = []
            for on in (True, False):
                sw = SweptSpheres(traj, robot, (0.0, tn))
                if trial == 1:
                    sw.centres[3, int(sp.a[0])] = np.nan
                if trial == 2:
                    sw.centre_radii[5, int(sp.b[-1])] = np.inf
                if trial == 3:
                    sw = sw.moved(traj, (0.2 * tn, 0.6 * tn))
                hierarchy.USE_COMPILED_SELF_BASE = on
                try:
                    got.append(sw.self_bounds(sp, np.arange(sw.edges.size - 1)))
                finally:
                    hierarchy.USE_COMPILED_SELF_BASE = True
            fast, ref = got
            assert np.array_equal(np.isneginf(fast), np.isneginf(ref)) and not np.isnan(fast).any()
            fin = np.isfinite(ref)
            assert np.allclose(fast[fin], ref[fin], rtol=0.0, atol=1e-12)
            compared += int(fin.sum())
            if trial in (1, 2):
                assert np.isneginf(ref).any()
    assert compared > 100


def test_compiled_piece_grid_equals_the_numpy_placement():
    """The obstacle pieces' centres and growths on the swept spheres' intervals in one compiled call
    (hierarchy._compiled_pieces: a static box and declared motions that turn, over spans of several obstacle
    cells) equal the numpy placement from the obstacles' own poses (SweptSpheres._pieces, the oracle) to
    1e-12 m; a scene with a pose function is left to numpy."""
    from scipy.spatial.transform import Rotation

    from splineopt.geometry import hierarchy
    from splineopt.geometry.motion import ConstantVelocity
    from splineopt.geometry.proximity import engine_for

    robot = models.robot("arm7")
    rng = np.random.default_rng(8)
    compared = 0
    for trial in range(8):
        traj, _ = _case(rng, robot, moving=False)
        tn = float(traj.times[-1])
        obstacles = [so.Obstacle.box([0.1, 0.2, 0.1], pose=_pose(rng.uniform(-0.4, 0.4, 3) + [0.3, 0.0, 0.5]),
                                     name="static")]
        for j in range(2):
            H = np.eye(4)
            H[:3, :3] = Rotation.random(random_state=rng).as_matrix()
            H[:3, 3] = rng.uniform(-0.5, 0.5, 3)
            motion = ConstantVelocity(H, rng.normal(0.0, 0.2, 3), angular_velocity=rng.normal(0.0, 0.5, 3),
                                      t0=float(rng.uniform(0.0, tn)))
            obstacles.append(so.Obstacle.box([0.1, 0.1, 0.2], pose=motion, name="mover") if j == 0
                             else so.Obstacle.sphere(0.08, pose=motion, name="ball"))
        scene = so.Scene(obstacles[: 1 + trial % 3])
        eng = engine_for(robot, scene)
        sw = SweptSpheres(traj, robot, (0.0, tn))
        a, b = np.sort(rng.uniform(0.0, tn, 2))
        ks = sw.intervals(float(a), float(b))
        got = hierarchy._compiled_pieces(eng, sw.mid[ks], sw.half[ks])
        ref = sw._pieces(eng, sw.mid[ks], sw.half[ks])
        assert got is not None
        assert np.allclose(got[0], ref[0], rtol=0.0, atol=1e-12)
        assert np.allclose(got[1], ref[1], rtol=0.0, atol=1e-12)
        compared += got[0].size
    assert compared > 1000
    fn = so.Scene([so.Obstacle.sphere(0.1, pose=lambda t: _pose([0.3, 0.0, 0.5 + 0.01 * float(t)]), max_speed=0.02,
                                      name="f")])
    assert hierarchy._compiled_pieces(engine_for(robot, fn), sw.mid[ks], sw.half[ks]) is None


def test_unproved_stretches_are_the_merged_unproved_intervals():
    """certify._spans (runs of unproved grid intervals found with numpy) equals the plain construction (the
    oracle: every unproved interval clipped to [a, b], the parts of [a, b] outside the grid, touching
    stretches merged), for random proof masks and spans reaching past the grid on either side."""
    from splineopt.geometry.certify import _spans

    robot = models.robot("planar4")
    rng = np.random.default_rng(9)
    traj, _ = _case(rng, robot, moving=False)
    tn = float(traj.times[-1])
    sw = SweptSpheres(traj, robot, (0.2 * tn, 0.8 * tn))
    for trial in range(200):
        a, b = np.sort(rng.uniform(0.0, tn, 2))
        ks = sw.intervals(a, b)
        proved = rng.random(ks.size) < rng.uniform(0.0, 1.0)
        ref, todo = [], []
        lo, hi = float(sw.edges[0]), float(sw.edges[-1])
        if a < lo:
            todo.append((a, min(b, lo)))
        todo += [(max(float(sw.edges[k]), a), min(float(sw.edges[k + 1]), b))
                 for k, ok in zip(ks.tolist(), proved.tolist()) if not ok]
        if b > hi:
            todo.append((max(a, hi), b))
        for u, v in todo:
            if ref and ref[-1][1] >= u:
                ref[-1] = (ref[-1][0], max(ref[-1][1], v))
            else:
                ref.append((u, v))
        assert _spans(sw, ks, proved, float(a), float(b)) == ref, trial


def _fill_both(traj, robot, span, ks=None):
    """SweptSpheres of ``traj`` built by the compiled fill and by the interval-by-interval path (the oracle)."""
    from splineopt.geometry import hierarchy

    try:
        hierarchy.USE_COMPILED_FILL = True
        got = SweptSpheres(traj, robot, span)
        hierarchy.USE_COMPILED_FILL = False
        ref = SweptSpheres(traj, robot, span)
    finally:
        hierarchy.USE_COMPILED_FILL = True
    return got, ref


def _assert_same_spheres(got, ref):
    for name in ("s", "stroke", "displacement"):
        assert np.array_equal(getattr(got, name), getattr(ref, name), equal_nan=True), name
    for name in ("centres", "centre_radii", "radius"):
        a, b = getattr(got, name), getattr(ref, name)
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        fin = ~np.isnan(b)
        assert np.allclose(a[fin], b[fin], rtol=1e-12, atol=1e-12), (name, np.abs(a[fin] - b[fin]).max())


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_compiled_fill_equals_the_interval_by_interval_construction(name):
    """SweptSpheres built by the compiled fill (one call for every interval) and by pinocchio's placement and
    ConfigRadii interval by interval (USE_COMPILED_FILL off, the oracle): the same joint speed bounds and
    strokes bit for bit, the same centres and radii to rounding; also on rebuilt spans, on a trajectory
    whose modification carries pins, and with a NaN position."""
    from splineopt.geometry import hierarchy

    robot = models.robot(name)
    assert hierarchy._fill_tables(robot) is not None  # the compiled fill applies to these robots
    rng = np.random.default_rng(17)
    for _ in range(4):
        traj, _ = _case(rng, robot, moving=False)
        tn = float(traj.times[-1])
        got, ref = _fill_both(traj, robot, (0.3, tn))
        _assert_same_spheres(got, ref)
        new = traj.modify(4, rng.normal(0, 0.2, robot.dof), t_now=float(traj.times[2]))
        try:
            hierarchy.USE_COMPILED_FILL = True
            a = got.rebuilt(new, new.changed_span)
            hierarchy.USE_COMPILED_FILL = False
            b = ref.rebuilt(new, new.changed_span)
        finally:
            hierarchy.USE_COMPILED_FILL = True
        _assert_same_spheres(a, b)
        assert not np.array_equal(a.centres, got.centres)  # the changed span was built anew
    # a position that is not finite: that interval's centres are NaN either way (nothing proved there)
    traj, _ = _case(rng, robot, moving=False)

    class Poisoned:
        times = traj.times

        def __call__(self, t, nu=0):
            q = np.array(traj(t, nu), dtype=float)
            q[np.atleast_1d(np.asarray(t) > 2.0)] = np.nan
            return q

        def speed_bound(self, a, b, nu=1):
            return traj.speed_bound(a, b, nu)

    got, ref = _fill_both(Poisoned(), robot, (0.0, 4.0))
    assert np.isnan(got.centres[-1]).all()
    _assert_same_spheres(got, ref)


def test_compiled_fill_does_not_apply_to_a_slider(tmp_path):
    """A prismatic joint's stroke enters the radii: the swept spheres of such a robot are built interval by
    interval."""
    from test_config_radii import RPR_URDF

    from splineopt.geometry import hierarchy

    p = tmp_path / "rpr.urdf"
    p.write_text(RPR_URDF)
    robot = so.Robot.from_urdf(p)
    assert hierarchy._fill_tables(robot) is None
    assert hierarchy._fill_tables(models.robot("arm7")) is not None


def test_fused_obstacle_spans_equal_the_step_by_step_ones():
    """SweptSpheres.obstacle_spans (one compiled call) against the intervals, their bounds and the check's
    stretches asked one by one (hierarchy.USE_FUSED_SPANS off, the path the check takes without it): the same
    stretches and the same time of the smallest proved bound, bit for bit -- on static scenes and declared
    motions, on built and on moved spheres, for spans inside the grid, reaching past either end and off it,
    margins that prove all, some or none of the intervals, a NaN centre and an infinite displacement; a scene
    with a pose function is not fused (None)."""
    from splineopt.geometry import certify, hierarchy
    from splineopt.geometry.motion import ConstantVelocity
    from splineopt.geometry.proximity import engine_for

    robot = models.robot("arm7")
    rng = np.random.default_rng(11)
    kinds = set()
    for trial in range(10):
        traj, make = _case(rng, robot, moving=False)
        tn = float(traj.times[-1])
        obstacles = [so.Obstacle.box([0.1, 0.2, 0.1], pose=_pose(rng.uniform(-0.4, 0.4, 3) + [0.3, 0.0, 0.5]),
                                     name="static")]
        if trial % 2:
            H = _pose(rng.uniform(-0.5, 0.5, 3))
            motion = ConstantVelocity(H, rng.normal(0.0, 0.2, 3), angular_velocity=rng.normal(0.0, 0.5, 3),
                                      t0=float(rng.uniform(0.0, tn)))
            obstacles.append(so.Obstacle.sphere(0.08, pose=motion, name="ball"))
        scene = so.Scene(obstacles)
        eng = engine_for(robot, scene)
        lo_g, hi_g = 0.15 * tn, 0.85 * tn
        sw = SweptSpheres(traj, robot, (lo_g, hi_g))
        if trial == 3:
            sw = sw.moved(traj, (0.3 * tn, 0.5 * tn))
        ks_all = sw.intervals(lo_g, hi_g)
        if trial == 6:
            sw.centres[ks_all[5], 1] = np.nan
        if trial == 7:
            sw.displacement[ks_all[9], 2] = np.inf
        lb_all = sw.obstacle_bounds(eng, ks_all)
        fin = lb_all[np.isfinite(lb_all)]
        margins = [-1.0, 10.0] + ([float(np.quantile(fin, 0.3)), float(np.quantile(fin, 0.7))] if fin.size else [])
        spans = [(lo_g, hi_g), (0.0, tn), (0.3 * tn, 0.6 * tn), (0.0, 0.4 * tn), (0.7 * tn, tn), (0.0, 0.1 * tn),
                 (0.9 * tn, tn), (float(sw.edges[4]), float(sw.edges[9]))]
        for a, b in spans:
            for m in margins:
                got = sw.obstacle_spans(eng, a, b, m)
                assert got is not None
                try:
                    hierarchy.USE_FUSED_SPANS = False
                    want = certify._obstacle_stretches(sw, eng, a, b, m)
                finally:
                    hierarchy.USE_FUSED_SPANS = True
                assert got == want
                ks = sw.intervals(a, b)
                proved = sw.obstacle_bounds(eng, ks) >= m
                kinds.add((bool(proved.all()) if ks.size else None, bool(proved.any()) if ks.size else None))
        try:
            hierarchy.USE_FUSED_SPANS = False
            assert sw.obstacle_spans(eng, lo_g, hi_g, 0.0) is None
        finally:
            hierarchy.USE_FUSED_SPANS = True
    assert {(True, True), (False, True), (False, False), (None, None)} <= kinds
    # a pose function is not a declared motion: not fused
    traj, _ = _case(rng, robot, moving=False)
    tn = float(traj.times[-1])
    scene = so.Scene([so.Obstacle.sphere(0.08, pose=lambda t: _pose([0.4, 0.0, 0.4 + 0.01 * t]),
                                        max_speed=0.011, name="f")])
    sw = SweptSpheres(traj, robot, (0.0, tn))
    assert sw.obstacle_spans(engine_for(robot, scene), 0.0, tn, 0.0) is None


@pytest.mark.parametrize("fused", [True, False])
def test_the_checks_with_and_without_the_fused_spans_are_the_same(fused):
    """check() with swept spheres gives the same report fused or not (samples, conflicts, clearances)."""
    from splineopt.geometry import hierarchy

    robot = models.robot("arm7")
    rng = np.random.default_rng(21)
    for trial in range(4):
        traj, make = _case(rng, robot, moving=trial % 2 == 1)
        scene = so.Scene(list(make()))
        tn = float(traj.times[-1])
        sw = SweptSpheres(traj, robot, (0.0, tn))
        ref = so.check(traj, robot, scene, margin=0.02, swept=sw, self_collision=False)
        try:
            hierarchy.USE_FUSED_SPANS = fused
            got = so.check(traj, robot, scene, margin=0.02, swept=sw, self_collision=False)
        finally:
            hierarchy.USE_FUSED_SPANS = True
        assert got.certified == ref.certified and got.samples == ref.samples
        assert [(c.t_start, c.t_end, c.min_distance) for c in got.conflicts] == \
            [(c.t_start, c.t_end, c.min_distance) for c in ref.conflicts]
        assert np.array_equal(got.sample_times, ref.sample_times)
        assert np.array_equal(got.sample_clearances, ref.sample_clearances)
