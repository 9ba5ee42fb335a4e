"""Adversarial tests of the compiled fast paths: Sweep._fast_setup / _fast_bounds (one prelude_kernel call per
sweep sample), the compiled cubic Hermite speed bound (hermite_bound_kernel) and the planner probe that skips
times its swept spheres prove clear (Detection._probe / _proved_clear).

Oracles:

* the step-by-step numpy path of the same code (``config_radii.USE_COMPILED = False`` and
  ``hermite.use_compiled_bounds(False)``): the same ``certified``, the same conflicts (link, obstacle, kind);
* dense exact distances (the proximity engine's exact query of every element / piece pair and every self
  pair at 400-600 evenly spaced times): a certified span must keep ``dense clearance >= margin - 1e-9``;
* the plain probe (no swept spheres) for the skipping probe: the same violated times;
* dense evaluation of the trajectory and its stored knot velocities for the speed bound.

Robots: a URDF built to stress the static-regressor placement (elements on the base link and behind a fixed
joint, a continuous joint with an unaligned axis, an unaligned prismatic joint, a revolute joint after it, a
second branch), the bundled planar4 and arm7.  Scenes: spheres, boxes, cylinders, meshes and moving
obstacles; trajectories: cubic and B-spline, locally modified (quintic / trig3 / trig4 / recompute patches,
optimal / one-point / three-point B-spline corrections), spans on knots.  Seeded.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from test_sample_kernels import assert_fast_bounds_match

import splineopt as so
import splineopt.geometry.config_radii as config_radii
import splineopt.models as models
from splineopt.geometry.hierarchy import SweptSpheres
from splineopt.geometry.proximity import engine_for
from splineopt.geometry.sweep import Sweep
from splineopt.trajectory import hermite

pytest.importorskip("numba")

ODD_URDF = """<?xml version="1.0"?>
<robot name="odd">
  <link name="base">
    <collision><origin xyz="0 0 0.02"/><geometry><box size="0.2 0.2 0.04"/></geometry></collision>
  </link>
  <joint name="mount" type="fixed">
    <parent link="base"/><child link="post"/><origin xyz="0.05 0 0.1" rpy="0 0.2 0"/>
  </joint>
  <link name="post">
    <collision><origin xyz="0 0 0.05"/><geometry><cylinder radius="0.03" length="0.1"/></geometry></collision>
  </link>
  <joint name="c1" type="continuous">
    <parent link="post"/><child link="l1"/><origin xyz="0 0 0.12" rpy="0.1 0 0"/><axis xyz="0.6 0 0.8"/>
  </joint>
  <link name="l1">
    <collision><origin xyz="0.15 0 0" rpy="0 0.3 0"/><geometry><box size="0.3 0.05 0.04"/></geometry></collision>
  </link>
  <joint name="p1" type="prismatic">
    <parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/><axis xyz="0.8 0.6 0"/>
    <limit lower="-0.1" upper="0.25" velocity="1" effort="10"/>
  </joint>
  <link name="l2">
    <collision><origin xyz="0.05 0 0"/><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <joint name="r2" type="revolute">
    <parent link="l2"/><child link="l3"/><origin xyz="0.08 0 0" rpy="0.4 0 0.2"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" velocity="2" effort="10"/>
  </joint>
  <link name="l3">
    <collision><origin xyz="0.12 0 0"/><geometry><cylinder radius="0.025" length="0.24"/></geometry></collision>
  </link>
  <joint name="tipfix" type="fixed">
    <parent link="l3"/><child link="tip"/><origin xyz="0.26 0 0" rpy="0 0 0.5"/>
  </joint>
  <link name="tip">
    <collision><origin xyz="0.03 0 0"/><geometry><box size="0.06 0.03 0.03"/></geometry></collision>
  </link>
  <joint name="r3" type="revolute">
    <parent link="l1"/><child link="side"/><origin xyz="0.1 0.05 0"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" velocity="2" effort="10"/>
  </joint>
  <link name="side">
    <collision><origin xyz="0 0.08 0"/><geometry><box size="0.03 0.16 0.03"/></geometry></collision>
  </link>
</robot>
"""


@pytest.fixture(scope="module")
def odd(tmp_path_factory):
    p = tmp_path_factory.mktemp("adv") / "odd.urdf"
    p.write_text(ODD_URDF)
    return so.Robot.from_urdf(p)


@pytest.fixture(scope="module")
def robots(odd):
    return {"odd": odd, "planar4": models.robot("planar4"), "arm7": models.robot("arm7")}


@pytest.fixture(autouse=True)
def _restore_paths():
    """Every test starts and ends with both compiled paths on."""
    assert config_radii.warm()
    hermite.use_compiled_bounds(True)
    yield
    config_radii.USE_COMPILED = True
    hermite.use_compiled_bounds(True)


def _set_compiled(on: bool) -> None:
    config_radii.USE_COMPILED = on
    hermite.use_compiled_bounds(on)


def _box(robot):
    """Sampling box of the joints: the limits, or +-8 rad for a continuous joint (beyond one turn)."""
    return (np.where(np.isfinite(robot.lower), robot.lower, -8.0), np.where(np.isfinite(robot.upper), robot.upper, 8.0))


def _at(xyz):
    H = np.eye(4)
    H[:3, 3] = xyz
    return H


def _oscillating(c, v, speed):
    """A pose moving at most ``speed`` [m/s] (0.99 of it) along the unit ``v`` around ``c``."""
    return lambda t: _at(c + v * (0.99 * speed) * math.sin(t))


def _random_scene(rng, reach: float, z: tuple[float, float]):
    import trimesh

    obs = []
    for k in range(3):
        d, ph = rng.uniform(0.25, reach), rng.uniform(-np.pi, np.pi)
        c = np.array([d * np.cos(ph), d * np.sin(ph), rng.uniform(*z)])
        kind = int(rng.integers(5))
        if kind == 0:
            obs.append(so.Obstacle.sphere(rng.uniform(0.03, 0.1), pose=_at(c), name=f"o{k}"))
        elif kind == 1:
            obs.append(so.Obstacle.box(rng.uniform(0.03, 0.15, 3), pose=_at(c), name=f"o{k}"))
        elif kind == 2:
            obs.append(so.Obstacle.cylinder(rng.uniform(0.02, 0.06), rng.uniform(0.05, 0.3), pose=_at(c), name=f"o{k}"))
        elif kind == 3:
            mesh = trimesh.creation.icosphere(subdivisions=1, radius=float(rng.uniform(0.04, 0.1)))
            obs.append(so.Obstacle.from_trimesh(mesh, pose=_at(c), name=f"o{k}"))
        else:
            v = rng.normal(size=3)
            v /= np.linalg.norm(v)
            speed = float(rng.uniform(0.05, 0.5))
            obs.append(so.Obstacle.box(rng.uniform(0.03, 0.1, 3), pose=_oscillating(c, v, speed), max_speed=speed,
                                       name=f"o{k}"))
    return so.Scene(obs)


def _random_traj(rng, robot, n=6):
    lo, hi = _box(robot)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 0.7, n - 1))])
    q = np.clip(rng.uniform(lo, hi) + rng.uniform(-0.7, 0.7, (n, robot.dof)), lo, hi)
    engine = str(rng.choice(["cubic", "bspline"]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = so.plan(times, q, engine=engine)
        mods = int(rng.integers(3))
        methods = ["quintic", "trig3", "trig4", "recompute"] if engine == "cubic" else ["optimal", "one-point",
                                                                                         "three-point"]
        method = str(rng.choice(methods))
        for i in rng.choice(np.arange(2, n - 2), size=min(mods, n - 4), replace=False).tolist():
            traj = traj.modify(int(i), rng.normal(0.0, 0.2, robot.dof), method=method)
    return traj, times


def _dense(traj, robot, scene, span, n, self_pairs):
    """The exact clearance to the obstacles and between the checked links at n times of ``span``."""
    eng = engine_for(robot, scene)
    ts = np.linspace(span[0], span[1], n)
    obs, own = [], []
    for t, q in zip(ts, traj(ts)):
        eng.set_state(np.asarray(q, float), float(t))
        obs.append(min(eng.exact(e, p)[0] for e in range(eng.n_elements) for p in range(eng.n_pieces)))
        if self_pairs:
            sp = eng.self_pairs
            own.append(min([sp.exact(k)[0] for k in range(sp.n)] or [math.inf]))
    return np.array(obs), np.array(own or [math.inf])


def _keys(rep):
    return sorted((c.kind, c.link, c.obstacle) for c in rep.conflicts)


# ------------------------------------------------------------------------------------------------------
def test_odd_robot_takes_the_compiled_sample_path_with_the_step_by_step_bounds(odd):
    """The static-regressor placement holds on the odd robot (base-link and fixed-joint elements, continuous
    unaligned axis, unaligned slider, a branch), so the sweep takes the compiled path; its bounds equal the
    step-by-step ones at configurations past one turn of the continuous joint and at negative strokes."""
    rng = np.random.default_rng(9001)
    scene = so.Scene([so.Obstacle.box([0.2, 0.1, 0.3], pose=_at([0.4, 0.1, 0.2]), name="box"),
                      so.Obstacle.sphere(0.05, pose=_oscillating(np.array([0.0, 0.4, 0.3]), np.array([1.0, 0, 0]),
                                                                 0.4), max_speed=0.4, name="ball")])
    traj = so.plan([0.0, 1.0, 2.0], np.zeros((3, odd.dof)))
    eng = engine_for(odd, scene)
    lo, hi = _box(odd)
    for self_on in (True, False):
        sw = Sweep(traj, odd, scene, eng, 0.01, 1e-3, self_collision=self_on)
        assert sw._fast is not None and odd._centre_map is not None and odd._centre_map[1] is not None
        for _ in range(30):
            q = rng.uniform(lo, hi)
            t, h = float(rng.uniform(0.0, 2.0)), float(rng.choice([0.0, 1e-3, 0.05, 0.3]))
            s = rng.uniform(0.0, 3.0, odd.dof)
            assert_fast_bounds_match(sw, q, t, h, s, rng, "odd")

@pytest.mark.parametrize("name, trials, seed", [("odd", 14, 11), ("planar4", 10, 12), ("arm7", 6, 13)])
def test_compiled_and_step_by_step_checks_agree_and_dense_samples_confirm(robots, name, trials, seed):
    """check() with both compiled paths on and off: the same verdict and the same conflicting pairs on random
    modified trajectories, scenes with every obstacle kind (moving ones too), spans on knots or inside
    segments, with and without the coarse pass and the self pairs; a certified span keeps the margin at
    dense samples.  Both verdicts must occur."""
    robot = robots[name]
    rng = np.random.default_rng(seed)
    spatial = name == "arm7"
    verdicts = set()
    for _ in range(trials):
        traj, times = _random_traj(rng, robot)
        scene = _random_scene(rng, 0.8 if spatial else 0.6, (0.0, 0.8) if spatial else (-0.05, 0.4))
        margin = float(rng.uniform(0.0, 0.03))
        if rng.random() < 0.5:
            ka, kb = sorted(rng.choice(times.size, 2, replace=False).tolist())
            span = (float(times[ka]), float(times[kb]))
        else:
            span = (float(rng.uniform(0.0, times[2])), float(rng.uniform(times[3], times[-1])))
        kw = dict(margin=margin, t_span=span, self_collision=bool(rng.integers(2)), hierarchy=bool(rng.integers(2)))
        _set_compiled(True)
        fast = so.check(traj, robot, scene, **kw)
        _set_compiled(False)
        ref = so.check(traj, robot, scene, **kw)
        _set_compiled(True)
        assert fast.certified == ref.certified, (name, kw, fast.reason, ref.reason)
        assert _keys(fast) == _keys(ref), (name, kw)
        assert bool(fast.uncovered) == bool(ref.uncovered)
        verdicts.add(fast.certified)
        if fast.certified:
            obs, own = _dense(traj, robot, scene, span, 500, kw["self_collision"])
            assert obs.min() >= margin - 1e-9, (name, kw, obs.min())
            assert own.min() >= -1e-9, (name, kw, own.min())
            assert fast.min_clearance >= margin
    assert verdicts == {True, False}


@pytest.mark.parametrize("bad", [math.nan, math.inf])
@pytest.mark.parametrize("compiled", [True, False])
@pytest.mark.parametrize("hierarchy", [False, True])
def test_non_finite_moving_pose_is_refused_with_its_reason_on_both_paths(odd, bad, compiled, hierarchy):
    """A moving obstacle whose pose turns non-finite on the last quarter of the span (the sweep samples
    there: it always samples the span's end) is never certified: check raises NonFiniteError naming it."""
    def pose(t):
        H = _at([0.5, 0.0, 0.3])
        if t >= 1.5:
            H[2, 3] = bad
        return H

    traj = so.plan([0.0, 1.0, 2.0], np.zeros((3, odd.dof)))
    scene = so.Scene([so.Obstacle.sphere(0.05, pose=pose, max_speed=0.1, name="flaky")])
    _set_compiled(compiled)
    with pytest.raises(so.NonFiniteError, match="flaky"):
        so.check(traj, odd, scene, margin=0.01, t_span=(0.0, 2.0), hierarchy=hierarchy)


def test_speed_bound_non_finite_from_a_trajectory_is_refused_on_both_paths(odd):
    """A trajectory whose speed bound is NaN on the span (a duck-typed wrapper) is not certified: InputError
    naming speed_bound, on the compiled and on the step-by-step path."""
    base = so.plan([0.0, 1.0, 2.0], np.zeros((3, odd.dof)))

    class NanSpeed:
        times, dof = base.times, base.dof

        def __getattr__(self, name):
            return getattr(base, name)

        def __call__(self, t, nu=0):
            return base(t, nu)

        def speed_bound(self, a, b, nu=1):
            out = np.array(base.speed_bound(a, b, nu))
            if b > 1.0:
                out[2] = np.nan
            return out

        def knots_affecting(self, a, b):
            return base.knots_affecting(a, b)

    scene = so.Scene([so.Obstacle.sphere(0.05, pose=_at([0.6, 0.0, 0.3]), name="ball")])
    for compiled in (True, False):
        _set_compiled(compiled)
        with pytest.raises(so.InputError, match="speed_bound"):
            so.check(NanSpeed(), odd, scene, margin=0.01, t_span=(0.0, 2.0))


# ------------------------------------------------------------------------------------------------------
def test_probe_with_swept_spheres_finds_the_plain_probe_violations(robots):
    """Planner._probe with the swept spheres of the trajectory (built, and moved onto a local modification)
    returns the same violated times as the plain probe, with moving obstacles and self pairs; it skips some
    times and some times violate (the test exercises both)."""
    rng = np.random.default_rng(31337)
    skipped = violated = 0
    for name in ("odd", "arm7"):
        robot = robots[name]
        lo, hi = _box(robot)
        for _ in range(10):
            times = np.linspace(0.0, 3.0, 6)
            q = np.clip(rng.uniform(lo, hi) + rng.uniform(-0.7, 0.7, (6, robot.dof)), lo, hi)
            base = so.plan(times, q, engine=str(rng.choice(["cubic", "bspline"])))
            obs = []
            for k in range(4):
                d, ph = rng.uniform(0.2, 0.7), rng.uniform(-np.pi, np.pi)
                c = np.array([d * np.cos(ph), d * np.sin(ph), rng.uniform(-0.1, 0.6)])
                if k % 2:
                    v = rng.normal(size=3)
                    v /= np.linalg.norm(v)
                    speed = float(rng.uniform(0.05, 0.6))
                    obs.append(so.Obstacle.sphere(rng.uniform(0.03, 0.1), pose=_oscillating(c, v, speed),
                                                  max_speed=speed, name=f"o{k}"))
                else:
                    obs.append(so.Obstacle.box(rng.uniform(0.03, 0.15, 3), pose=_at(c), name=f"o{k}"))
            scene = so.Scene(obs)
            planner = so.Planner(robot, scene, margin=float(rng.uniform(0.0, 0.05)),
                                 self_collision=bool(rng.integers(2)), self_margin=float(rng.uniform(0.0, 0.02)))
            sw = SweptSpheres(base, robot, (0.0, 3.0))
            cand = base.modify(int(rng.integers(2, 4)), rng.normal(0.0, 0.3, robot.dof))
            for traj, swept in ((base, sw), (cand, sw.moved(cand, cand.changed_span))):
                ts = np.concatenate([np.sort(rng.uniform(0.0, 3.0, 150)), sw.edges[::5]])
                got = planner._probe(traj, ts, swept)
                want = planner._probe(traj, ts)
                assert sorted(got) == sorted(want), (name, sorted(set(want) - set(got))[:5])
                skipped += int(planner._proved_clear(swept, ts).sum())
                violated += len(want)
    assert skipped > 100 and violated > 100


def test_probe_with_swept_spheres_agrees_beyond_the_joint_limits():
    """planar4 resting at q = (0, 2.9, 0, 0), joint2 beyond its upper limit 2.6 (a candidate may leave the
    limits: the planner checks them after the obstacles); a 2 cm ball where link4 is at the clipped
    configuration (0, 2.6, 0, 0).  The plain probe reports all 21 times (the clipped configuration is 5 cm
    inside the ball); the probe with swept spheres reports none (the real configuration is 0.22 m clear)."""
    robot = models.robot("planar4")  # (the skipping probe keeps every time outside the limits)
    ball = so.Obstacle.sphere(0.02, pose=_at([-0.3215, 0.464, 0.0]), name="ball")
    traj = so.plan([0.0, 1.0, 2.0], np.array([[0.0, 2.9, 0.0, 0.0]] * 3))
    planner = so.Planner(robot, so.Scene([ball]), margin=0.02, self_collision=False)
    ts = np.linspace(0.0, 2.0, 21)
    plain = planner._probe(traj, ts)
    assert len(plain) == 21  # the plain probe: every time violates (at the clipped configuration)
    assert planner._probe(traj, ts, SweptSpheres(traj, robot, (0.0, 2.0))) == plain


# ------------------------------------------------------------------------------------------------------
def test_compiled_speed_bound_on_knot_touching_spans_agrees_and_bounds(robots):
    """speed_bound (nu = 1, 2) on spans that start, end or collapse on knots, whole segments and runs of
    segments, on cubic and B-spline trajectories, planned and modified (optimal correction, patches):
    compiled and numpy paths agree to rounding and bound dense samples."""
    rng = np.random.default_rng(2718)
    checked = 0
    for _ in range(6):
        traj, times = _random_traj(rng, robots["planar4"], n=8)
        for _ in range(25):
            k = int(rng.integers(0, times.size - 1))
            j = int(rng.integers(k, times.size))
            kind = int(rng.integers(4))
            if kind == 0:
                a = b = float(times[k])
            elif kind == 1:
                a, b = float(times[k]), float(times[j])
            elif kind == 2:
                a, b = float(times[k]), float(rng.uniform(times[k], times[-1]))
            else:
                a, b = float(rng.uniform(times[0], times[j])), float(times[j])
            for nu in (1, 2):
                hermite.use_compiled_bounds(True)
                fast = traj.speed_bound(a, b, nu)
                hermite.use_compiled_bounds(False)
                ref = traj.speed_bound(a, b, nu)
                hermite.use_compiled_bounds(True)
                assert np.all(np.abs(fast - ref) <= 1e-11 * (np.abs(ref) + 1e-300)), (a, b, nu, fast, ref)
                dense = np.abs(traj(np.linspace(a, b, 301), nu)).max(axis=0)
                assert np.all(fast >= dense), (a, b, nu, fast - dense)
                checked += 1
    assert checked == 6 * 25 * 2


def test_compiled_hermite_bound_propagates_nan_of_an_earlier_piece():
    """Three pieces on [0, 3], the position of knot 1 NaN (pieces 0 and 1 NaN), piece 2 finite: the numpy
    path gives NaN on [0.2, 2.7]; the kernel gives 0.0."""
    from splineopt.splines._bound_kernels import hermite_bound_kernel

    knots = np.zeros((4, 2, 1))
    knots[1, 0, 0] = np.nan
    for nu in (1, 2):
        out = hermite_bound_kernel(np.array([0.0, 1.0, 2.0, 3.0]), knots, 0, 2, 0.2, 2.7, nu, 1e-12, np.zeros(1))
        assert np.isnan(out[0]), (nu, out)


def test_compiled_speed_bound_is_never_a_finite_underestimate():
    """plan(arange(8), zeros((8, 1)), engine='bspline').modify(3, [1.79e308], method='three-point'): the knot
    data stay finite (velocity 1.51e308 at t = 2), pieces 1-3 overflow to NaN coefficients.  On [1, 5] the
    numpy path gives NaN, the compiled one 3.36e307 < |q'(2)|.  A bound must be NaN/inf or at least the
    speed at the knot."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        base = so.plan(np.arange(8.0), np.zeros((8, 1)), engine="bspline")
        traj = base.modify(3, [1.79e308], method="three-point")
        v2 = abs(float(np.asarray(traj(2.0, 1)).reshape(-1)[0]))
        assert math.isfinite(v2) and v2 > 1e308
        hermite.use_compiled_bounds(False)
        ref = traj.speed_bound(1.0, 5.0)
        hermite.use_compiled_bounds(True)
        fast = traj.speed_bound(1.0, 5.0)
    assert np.isnan(ref[0])
    assert not (math.isfinite(fast[0]) and fast[0] < v2), (fast, v2)
