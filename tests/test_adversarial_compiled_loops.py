"""Adversarial tests of the compiled pair loops of a sweep sample (``_sample_loop.obstacle_loop_kernel`` /
``self_loop_kernel`` with ``_lever_kernels.pair_kernel`` and ``_gjk.gjk_distance``), the compiled GJK answer of
``ProximityEngine.exact`` (``gjk_pairs``), the compiled trajectory reader (``HermiteTrajectory.sampler``), the
split obstacle / self sweeps of a plain check (``certify.SPLIT_SWEEPS``) and the grid-pose interval bounds of
moving obstacles.

Oracles:

* the old Python paths of the same check (``CompiledSample.USE_LOOP / FAST_PAIRS / USE_READER`` off,
  ``SPLIT_SWEEPS`` off, ``config_radii.USE_COMPILED`` off, ``hermite.use_compiled_bounds(False)``): the same
  ``certified`` and the same conflicting pairs;
* dense exact distances measured *without* the compiled GJK (a fresh scene of fresh obstacles, a fresh engine
  whose GJK rows are off, so coal / FCL answer; self pairs by ``SelfPairs.exact``, which never uses the compiled
  GJK) at 400-600 times: a certified span keeps ``dense >= margin - 1e-9`` (scaled with the robot) and a margin
  above the dense minimum (so above the true minimum) is never certified.

The robot ("boxy") has only convex vertex-set elements (boxes and one sphere, no cylinder), so the compiled
pair loop takes both the obstacle sweep and the self sweep; variants have a prismatic or a continuous joint,
and every length can be scaled (1e-4 to 1e2).  Obstacles are boxes, convex meshes (icosphere, tetrahedron,
a flat box 1e-7 thick), a box whose vertex list repeats its corners and holds interior points, rotated poses,
moving obstacles (straight lines at their declared speed bound, oscillations, spinning bars).  Seeded.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

import splineopt as so
import splineopt.geometry.certify as certify
import splineopt.geometry.compiled_sweep as compiled_sweep
import splineopt.geometry.config_radii as config_radii
from splineopt.geometry.compiled_sample import CompiledSample
from splineopt.geometry.proximity import engine_for
from splineopt.geometry.sweep import Sweep
from splineopt.trajectory import hermite

pytest.importorskip("numba")


def test_the_package_under_test_is_this_worktrees():
    import pathlib

    assert pathlib.Path(so.__file__).resolve().parents[1] == pathlib.Path(__file__).resolve().parents[1]


def _urdf(s: float = 1.0, joint2: str = "revolute", sphere: bool = True) -> str:
    f = lambda *v: " ".join(repr(float(x) * s) for x in v)  # noqa: E731
    if joint2 == "prismatic":
        j2 = (f'<joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/><origin xyz="{f(0.3, 0, 0)}"/>'
              f'<axis xyz="0.8 0.6 0"/><limit lower="{-0.1 * s!r}" upper="{0.2 * s!r}" velocity="1" effort="1"/>'
              f'</joint>')
    else:
        j2 = (f'<joint name="j2" type="{joint2}"><parent link="l1"/><child link="l2"/><origin xyz="{f(0.3, 0, 0)}" '
              f'rpy="0.3 0 0.1"/><axis xyz="0 0.6 0.8"/><limit lower="-2.5" upper="2.5" velocity="2" effort="1"/>'
              f'</joint>')
    ball = (f'<collision><origin xyz="{f(0.22, 0, 0)}"/><geometry><sphere radius="{0.03 * s!r}"/></geometry>'
            f'</collision>') if sphere else ""
    return f"""<?xml version="1.0"?>
<robot name="boxy">
  <link name="base"><collision><origin xyz="{f(0, 0, 0.02)}"/><geometry><box size="{f(0.2, 0.2, 0.04)}"/></geometry>
  </collision></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="{f(0, 0, 0.1)}" rpy="0 0.2 0"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
  <link name="l1"><collision><origin xyz="{f(0.15, 0, 0)}" rpy="0 0.3 0"/><geometry><box size="{f(0.3, 0.05, 0.04)}"/>
  </geometry></collision></link>
  {j2}
  <link name="l2"><collision><origin xyz="{f(0.1, 0, 0)}" rpy="0.2 0 0.4"/><geometry><box size="{f(0.2, 0.04, 0.04)}"/>
  </geometry></collision></link>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/><origin xyz="{f(0.2, 0, 0)}" rpy="0.4 0 0.2"/>
    <axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" velocity="2" effort="1"/></joint>
  <link name="l3"><collision><origin xyz="{f(0.1, 0, 0)}"/><geometry><box size="{f(0.2, 0.03, 0.03)}"/></geometry>
  </collision>{ball}</link>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/><origin xyz="{f(0.25, 0, 0)}" rpy="0 0 0.5"/>
    <axis xyz="1 0 0"/><limit lower="-2" upper="2" velocity="2" effort="1"/></joint>
  <link name="l4"><collision><origin xyz="{f(0.05, 0, 0)}"/><geometry><box size="{f(0.1, 0.06, 0.02)}"/></geometry>
  </collision></link>
</robot>
"""


_ROBOTS: dict = {}


def _robot(tmp_path_factory, s: float = 1.0, joint2: str = "revolute", sphere: bool = True) -> so.Robot:
    key = (s, joint2, sphere)
    if key not in _ROBOTS:
        p = tmp_path_factory.mktemp("boxy") / "boxy.urdf"
        p.write_text(_urdf(s, joint2, sphere))
        _ROBOTS[key] = so.Robot.from_urdf(p)
    return _ROBOTS[key]


@pytest.fixture(autouse=True)
def _restore_paths():
    """Every test starts and ends with every new path on."""
    assert config_radii.warm()
    _paths(True)
    yield
    _paths(True)


def _paths(on: bool, **only: bool) -> None:
    """All new paths on/off, or (``only``) set single switches: loop, pairs, reader, split, compiled, drive."""
    sw = dict(loop=on, pairs=on, reader=on, split=on, compiled=on, drive=on)
    sw.update(only)
    compiled_sweep.USE_DRIVER = sw["drive"]
    CompiledSample.USE_LOOP = sw["loop"]
    CompiledSample.FAST_PAIRS = sw["pairs"]
    CompiledSample.USE_READER = sw["reader"]
    certify.SPLIT_SWEEPS = sw["split"]
    config_radii.USE_COMPILED = sw["compiled"]
    hermite.use_compiled_bounds(sw["compiled"])


def _at(xyz, rot=None):
    H = np.eye(4)
    if rot is not None:
        H[:3, :3] = rot
    H[:3, 3] = xyz
    return H


def _rot(rng):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _dup_box(size, **kw):
    """A box obstacle whose vertex list repeats every corner three times and adds interior points."""
    import fcl

    size = np.asarray(size, float)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * size / 2
    pts = np.vstack([corners, corners[::-1], corners, 0.3 * corners, np.zeros((2, 3))])
    return so.Obstacle([fcl.Box(*size)], [pts], [0.0], kind="convex", depth_known=True, **kw)


def _obstacle_factory(rng, s: float, reach: float, kinds=(0, 1, 2, 3, 4, 5, 6, 7)):
    """A function building a fresh copy of one random obstacle (scale ``s``) each call."""
    import trimesh

    d, ph = rng.uniform(0.25, reach), rng.uniform(-np.pi, np.pi)
    c = np.array([d * np.cos(ph), d * np.sin(ph), rng.uniform(0.0, 0.5)]) * s
    R = _rot(rng)
    kind = int(rng.choice(kinds))
    size = rng.uniform(0.03, 0.15, 3) * s
    r = float(rng.uniform(0.03, 0.1)) * s
    v = rng.normal(size=3)
    v /= np.linalg.norm(v)
    speed = float(rng.uniform(0.05, 0.6)) * s
    w = float(rng.uniform(0.5, 3.0))

    def make(name):
        pose = _at(c, R)
        if kind == 0:
            return so.Obstacle.box(size, pose=pose, name=name)
        if kind == 1:
            return so.Obstacle.from_trimesh(trimesh.creation.icosphere(subdivisions=1, radius=r), pose=pose, name=name)
        if kind == 2:  # a tetrahedron (4 vertices)
            mesh = trimesh.Trimesh(vertices=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]) * r,
                                   faces=[[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
            return so.Obstacle.from_trimesh(mesh, pose=pose, name=name)
        if kind == 3:  # a flat box (nearly a square: 8 vertices, 1e-7 s thick)
            return so.Obstacle.box([size[0], size[1], 1e-7 * s], pose=pose, name=name)
        if kind == 4:
            return _dup_box(size, pose=pose, name=name)
        if kind == 5:  # oscillating, rotated box; declared bound = 0.99 of nothing: exactly its top speed
            return so.Obstacle.box(size, pose=lambda t: _at(c + v * (speed / w) * math.sin(w * t), R),
                                   max_speed=speed, name=name)
        if kind == 7:  # spinning about an axis through its origin at exactly its declared angular speed
            ax = v

            def spin(t):
                a = w * t
                K = np.array([[0, -ax[2], ax[1]], [ax[2], 0, -ax[0]], [-ax[1], ax[0], 0]])
                return _at(c, (np.eye(3) + math.sin(a) * K + (1 - math.cos(a)) * K @ K) @ R)

            return so.Obstacle.box(size * [3.0, 0.5, 0.5], pose=spin, max_speed=0.0, max_angular_speed=w, name=name)
        # straight line at exactly its declared speed
        return so.Obstacle.from_trimesh(trimesh.creation.icosphere(subdivisions=0, radius=r),
                                        pose=lambda t: _at(c + v * speed * (t - 1.0), R), max_speed=speed, name=name)

    return make


def _scene_factory(rng, s: float, n: int = 3, reach: float = 0.7, kinds=(0, 1, 2, 3, 4, 5, 6, 7)):
    makers = [_obstacle_factory(rng, s, reach, kinds) for _ in range(n)]
    return lambda: so.Scene([m(f"o{k}") for k, m in enumerate(makers)])


def _box(robot):
    return (np.where(np.isfinite(robot.lower), robot.lower, -8.0), np.where(np.isfinite(robot.upper), robot.upper, 8.0))


def _random_traj(rng, robot, n=6, spread=0.7):
    lo, hi = _box(robot)
    times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 0.7, n - 1))])
    scale = (hi - lo) / 6.0
    q = np.clip(rng.uniform(lo, hi) + rng.uniform(-spread, spread, (n, robot.dof)) * scale, lo, hi)
    engine = str(rng.choice(["cubic", "bspline"]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        traj = so.plan(times, q, engine=engine)
        methods = ["quintic", "trig3", "trig4", "recompute"] if engine == "cubic" else ["optimal", "one-point",
                                                                                         "three-point"]
        method = str(rng.choice(methods))
        for i in rng.choice(np.arange(2, n - 2), size=int(rng.integers(0, 3)), replace=False).tolist():
            traj = traj.modify(int(i), rng.normal(0.0, 0.2, robot.dof) * scale, method=method)
    return traj, times


def _random_span(rng, times):
    if rng.random() < 0.5:
        ka, kb = sorted(rng.choice(times.size, 2, replace=False).tolist())
        return float(times[ka]), float(times[kb])
    return float(rng.uniform(0.0, times[2])), float(rng.uniform(times[3], times[-1]))


def _oracle(traj, robot, make_scene, span, n, self_pairs: bool):
    """Dense exact distances (coal / FCL, never the compiled GJK) at n times of ``span``: (obstacles, self)."""
    scene = make_scene()
    eng = engine_for(robot, scene)
    eng._fast_rows = False  # the compiled GJK off: coal answers
    ts = np.linspace(span[0], span[1], n)
    obs, own = [], []
    for t, q in zip(ts, traj(ts)):
        eng.set_state(np.asarray(q, float), float(t))
        if eng.n_pieces:
            obs.append(min(eng.exact(e, p)[0] for e in range(eng.n_elements) for p in range(eng.n_pieces)))
        if self_pairs:
            sp = eng.self_pairs
            own.append(min([sp.exact(k)[0] for k in range(sp.n)] or [math.inf]))
    return np.array(obs or [math.inf]), np.array(own or [math.inf])


def _keys(rep):
    return sorted((c.kind, c.link, c.obstacle) for c in rep.conflicts)


def _run(traj, robot, make_scene, **kw):
    """check() on a fresh scene (nothing cached on the obstacles by an earlier check)."""
    return so.check(traj, robot, make_scene(), **kw)


def _new_and_old(traj, robot, make_scene, **kw):
    """:func:`_run` with every new path on, then with every one off (left on afterwards)."""
    _paths(True)
    new = _run(traj, robot, make_scene, **kw)
    _paths(False)
    try:
        old = _run(traj, robot, make_scene, **kw)
    finally:
        _paths(True)
    return new, old


def _loop_kinds(traj, robot, scene, margin, self_margin=0.0):
    """Which compiled loops the sweeps of a plain check take: (obstacle sweep, self sweep)."""
    eng = engine_for(robot, scene)
    a = Sweep(traj, robot, scene, eng, margin, 1e-3, self_collision=False)._loop
    b = Sweep(traj, robot, scene, eng, margin, 1e-3, self_collision=True, self_margin=self_margin,
              obstacles=False)._loop
    return (a and a["kind"]), (b and b["kind"])


# ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("s, joint2, trials, seed", [(1.0, "revolute", 20, 101), (1e-4, "revolute", 10, 102),
                                                     (1e2, "revolute", 10, 103), (1.0, "prismatic", 10, 104),
                                                     (1.0, "continuous", 10, 105)])
def test_new_and_old_paths_agree_and_certificates_hold_at_dense_samples(tmp_path_factory, s, joint2, trials, seed):
    """Random modified cubic / B-spline trajectories, scenes of rotated boxes, convex meshes (4 to 42
    vertices, a flat one), a box with repeated and interior vertices, moving obstacles at their declared speed
    bound; random spans (on knots or inside segments), self pairs with ``self_margin > 0``, with and without
    the swept spheres.  Every new path on gives the verdict and the conflicts of every new path off (or
    certifies where the old first-order steps leave a stretch uncovered, without conflicts); a
    certified span keeps both margins at 500 dense samples measured without the compiled GJK.  The compiled
    loops really run (checked on the revolute robot), and both verdicts occur."""
    robot = _robot(tmp_path_factory, s, joint2)
    rng = np.random.default_rng(seed)
    verdicts = set()
    for trial in range(trials):
        traj, times = _random_traj(rng, robot)
        make = _scene_factory(rng, s)
        margin = float(rng.uniform(0.0, 0.03)) * s
        self_margin = float(rng.choice([0.0, rng.uniform(0.0, 0.02)])) * s
        span = _random_span(rng, times)
        kw = dict(margin=margin, t_span=span, self_collision=bool(rng.random() < 0.7), self_margin=self_margin,
                  hierarchy=bool(rng.random() < 0.3))
        if trial == 0 and joint2 == "revolute":
            assert _loop_kinds(traj, robot, make(), margin, self_margin) == ("obstacles", "self")
        new, old = _new_and_old(traj, robot, make, **kw)
        if new.certified != old.certified:
            # the one disagreement the paths explain: the compiled path's second-order cover certifies a close
            # approach the old first-order steps leave uncovered (within time_tol); never a conflict it misses
            assert new.certified and not old.conflicts and old.uncovered, (trial, kw, new.reason, old.reason)
        assert _keys(new) == _keys(old), (trial, kw)
        verdicts.add(new.certified)
        if new.certified:
            obs, own = _oracle(traj, robot, make, span, 500, kw["self_collision"])
            assert obs.min() >= margin - 1e-9 * s, (trial, kw, obs.min())
            assert own.min() >= self_margin - 1e-9 * s, (trial, kw, own.min())
            assert new.min_clearance >= margin
    assert verdicts == {True, False}


@pytest.mark.parametrize("switch", ["loop", "pairs", "reader", "split", "drive"])
def test_each_new_path_alone_gives_the_old_verdict(tmp_path_factory, switch):
    """One switch at a time (the loop, the compiled pair measure, the trajectory reader, the split sweeps):
    the same verdict, conflicts and (for the loop, which takes the Python loop's decisions) the same number
    of samples as with every path on (the loop on sweeps of one kind: obstacle pairs alone or self pairs
    alone; with it off a plain check sweeps both kinds together, so its samples differ)."""
    robot = _robot(tmp_path_factory)
    rng = np.random.default_rng({"loop": 7, "pairs": 8, "reader": 9, "split": 10, "drive": 11}[switch])
    verdicts = set()
    for trial in range(8):
        traj, times = _random_traj(rng, robot)
        own = switch == "loop" and trial % 2 == 1  # the loop: sweeps of one kind (self pairs alone: no obstacle)
        make = _scene_factory(rng, 1.0, n=0 if own else 3, reach=0.5 if own else 0.7)
        kw = dict(margin=float(rng.uniform(0.0, 0.03)), t_span=_random_span(rng, times),
                  self_collision=own or (switch != "loop" and bool(rng.integers(2))),
                  self_margin=float(rng.uniform(0.0, 0.01)) if own else float(rng.uniform(0.0, 0.01)))
        _paths(True)
        new = _run(traj, robot, make, **kw)
        _paths(True, **{switch: False})
        old = _run(traj, robot, make, **kw)
        _paths(True)
        assert new.certified == old.certified, (switch, trial, kw, new.reason, old.reason)
        assert _keys(new) == _keys(old), (switch, trial)
        if switch == "loop":
            assert new.samples == old.samples, (trial, new.samples, old.samples)
        verdicts.add(new.certified)
    assert verdicts == {True, False}


@pytest.mark.parametrize("s", [1e-4, 1.0, 1e2])
def test_a_margin_just_above_the_dense_minimum_is_never_certified(tmp_path_factory, s):
    """The margin set 1e-9 * s and 1e-6 * s above the smallest of 600 dense obstacle distances (so above the
    true minimum over the span): never certified, by the new paths and the old.  Robot without self pairs
    checked; the obstacle sweep takes the compiled loop."""
    robot = _robot(tmp_path_factory, s)
    rng = np.random.default_rng(int(7 + math.log10(s)))
    done = 0
    while done < 4:
        traj, times = _random_traj(rng, robot)
        make = _scene_factory(rng, s, n=2, reach=0.6)
        span = _random_span(rng, times)
        obs, _ = _oracle(traj, robot, make, span, 600, False)
        dmin = float(obs.min())
        if not dmin > 1e-3 * s:  # wants a clear trajectory whose closest approach is the margin
            continue
        done += 1
        assert _loop_kinds(traj, robot, make(), dmin)[0] == "obstacles"
        for delta in (1e-9 * s, 1e-6 * s):
            for on in (True, False):
                _paths(on)
                rep = _run(traj, robot, make, margin=dmin + delta, t_span=span, self_collision=False)
                assert not rep.certified, (s, span, dmin, delta, on)
        _paths(True)
        rep = _run(traj, robot, make, margin=0.5 * dmin, t_span=span, self_collision=False)
        assert rep.certified, (s, span, dmin, rep.reason)  # half the closest approach: the proof has room


@pytest.mark.parametrize("s", [1e-4, 1.0, 1e2])
def test_a_self_margin_just_above_the_dense_self_minimum_is_never_certified(tmp_path_factory, s):
    """Empty scene (the self sweep alone, compiled self loop): the self margin 1e-9 * s and 1e-6 * s above the
    smallest of 600 dense self-pair distances is never certified; at half of it, certified."""
    robot = _robot(tmp_path_factory, s)
    rng = np.random.default_rng(int(17 + math.log10(s)))
    empty = lambda: so.Scene([])  # noqa: E731
    done = 0
    while done < 3:
        traj, times = _random_traj(rng, robot, spread=1.5)
        span = _random_span(rng, times)
        _, own = _oracle(traj, robot, empty, span, 600, True)
        dmin = float(own.min())
        if not dmin > 1e-3 * s:
            continue
        done += 1
        assert _loop_kinds(traj, robot, empty(), 0.0, dmin)[1] == "self"
        for delta in (1e-9 * s, 1e-6 * s):
            for on in (True, False):
                _paths(on)
                rep = so.check(traj, robot, empty(), self_margin=dmin + delta, t_span=span)
                assert not rep.certified, (s, span, dmin, delta, on)
        _paths(True)
        rep = so.check(traj, robot, empty(), self_margin=0.5 * dmin, t_span=span)
        assert rep.certified, (s, span, dmin, rep.reason)


# ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("s", [1e-4, 1.0, 1e2])
@pytest.mark.parametrize("which", ["box", "dup", "flat", "sphere_el"])
def test_parallel_faces_at_the_margin_decide_exactly(tmp_path_factory, s, which):
    """A resting robot; an obstacle whose face is parallel to an element face (non-unique witnesses) at gap
    ``g``: margin ``g - 1e-7 s`` is certified, ``g + 1e-9 s`` and ``g + 1e-7 s`` are not (new and old
    paths alike).  ``which``: a box obstacle on the l3 box, the same with repeated/interior vertices, a flat
    (1e-7 s thick) square, and a box face tangent to the one-point sphere element."""
    robot = _robot(tmp_path_factory, s)
    q = np.array([0.4, -0.3, 0.6, 0.2])
    robot.place(q)
    eng0 = engine_for(robot, so.Scene([so.Obstacle.box([s, s, s], pose=_at([50 * s, 0, 0]))]))
    eng0.set_state(q, 0.0)
    e = 4 if which == "sphere_el" else 3  # elements: base, l1, l2, l3 box, l3 sphere, l4
    He = eng0._oMf[eng0._frames[e]].homogeneous.copy()
    g = 0.02 * s
    # l3 box is 0.2 x 0.03 x 0.03 (half height 0.015 s along its local z); the sphere's radius is 0.03 s
    off = (0.03 if which == "sphere_el" else 0.015) * s + g
    thick = 1e-7 * s if which == "flat" else 0.04 * s
    centre = He[:3, :3] @ np.array([0.0, 0.0, off + thick / 2]) + He[:3, 3]
    pose = _at(centre, He[:3, :3])
    size = [0.1 * s, 0.1 * s, thick]

    def make():
        if which == "dup":
            o = _dup_box(size, pose=pose, name="par")
        elif which == "flat":  # a square 1e-7 s thick (its 8 vertices nearly coplanar)
            o = so.Obstacle.box(size, pose=pose, name="par")
        else:
            o = so.Obstacle.box(size, pose=pose, name="par")
        return so.Scene([o])

    traj = so.plan([0.0, 1.0, 2.0], np.array([q, q, q]))
    obs, _ = _oracle(traj, robot, make, (0.0, 2.0), 5, False)
    assert abs(obs.min() - g) <= 1e-9 * s, (obs.min(), g)
    assert _loop_kinds(traj, robot, make(), g)[0] == "obstacles"
    for on in (True, False):
        _paths(on)
        assert _run(traj, robot, make, margin=g - 1e-7 * s, self_collision=False).certified, on
        for delta in (1e-9 * s, 1e-7 * s):
            rep = _run(traj, robot, make, margin=g + delta, self_collision=False)
            assert not rep.certified and rep.conflicts, (on, delta)


@pytest.mark.parametrize("speed", [0.5, 3.0, 20.0])
def test_fast_obstacle_at_its_declared_speed_passing_between_samples(tmp_path_factory, speed):
    """A resting robot; a box flying on a straight line at exactly its declared max_speed, its closest
    approach to the l4 box (at t = 1.0137 s, off any knot or span midpoint) ``1e-6`` below / above the
    margin.  Below: never certified (new and old paths); above: if certified, the dense oracle agrees (and
    the verdicts of the new and old paths are equal)."""
    robot = _robot(tmp_path_factory)
    q = np.array([-0.5, 0.7, -0.4, 0.9])
    eng0 = engine_for(robot, so.Scene([so.Obstacle.box([1, 1, 1], pose=_at([50, 0, 0]))]))
    eng0.set_state(q, 0.0)
    He = eng0._oMf[eng0._frames[5]].homogeneous.copy()
    t0 = 1.0137
    g = 0.03
    # l4 box 0.1 x 0.06 x 0.02: its +z face at 0.01; the flyer (0.04 cube, same orientation) moves along local x
    centre = He[:3, :3] @ np.array([0.0, 0.0, 0.01 + g + 0.02]) + He[:3, 3]
    ux = He[:3, 0]

    def make():
        return so.Scene([so.Obstacle.box([0.04, 0.04, 0.04], pose=lambda t: _at(centre + ux * speed * (t - t0),
                                                                                He[:3, :3]),
                                         max_speed=speed, name="flyer")])

    traj = so.plan([0.0, 1.0, 2.0], np.array([q, q, q]))
    obs, _ = _oracle(traj, robot, make, (t0 - 1e-3, t0 + 1e-3), 3, False)
    assert abs(obs[1] - g) < 1e-9
    for on in (True, False):
        _paths(on)
        rep = _run(traj, robot, make, margin=g + 1e-6, self_collision=False)
        assert not rep.certified, (speed, on)
    verdicts = []
    for on in (True, False):
        _paths(on)
        verdicts.append(_run(traj, robot, make, margin=g - 1e-6, self_collision=False).certified)
    assert verdicts[0] == verdicts[1]
    if verdicts[0]:
        obs, _ = _oracle(traj, robot, make, (0.0, 2.0), 600, False)
        assert obs.min() >= g - 1e-6 - 1e-9


# ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("where", ["translation", "rotation", "inf"])
@pytest.mark.parametrize("on", [True, False])
def test_non_finite_obstacle_pose_on_the_loop_path_is_never_certified(tmp_path_factory, where, on):
    """A convex moving obstacle whose pose turns NaN (translation or rotation entry) or inf from t = 1.5 s on
    a sweep the compiled loop takes: check raises a splineopt error or reports not certified; never
    certified."""
    robot = _robot(tmp_path_factory)

    def pose(t):
        H = _at([0.5, 0.1, 0.3])
        if t >= 1.5:
            if where == "translation":
                H[2, 3] = math.nan
            elif where == "rotation":
                H[0, 1] = math.nan
            else:
                H[1, 3] = math.inf
        return H

    scene = so.Scene([so.Obstacle.box([0.05, 0.05, 0.05], pose=pose, max_speed=0.1, name="flaky")])
    traj = so.plan([0.0, 1.0, 2.0], np.zeros((3, robot.dof)))
    _paths(on)
    for self_collision in (False, True):
        try:
            rep = so.check(traj, robot, scene, margin=0.01, t_span=(0.0, 2.0), self_collision=self_collision)
        except so.SplineoptError:
            continue
        assert not rep.certified, (where, on, self_collision)


@pytest.mark.parametrize("on", [True, False])
def test_non_finite_trajectory_is_never_certified(tmp_path_factory, on):
    """Trajectories with a NaN / inf knot position or velocity (the reader reads them): a splineopt error or
    not certified, on the obstacle loop and the self loop, new and old paths."""
    robot = _robot(tmp_path_factory)
    scene = so.Scene([so.Obstacle.box([0.05, 0.05, 0.05], pose=_at([0.6, 0.1, 0.3]), name="b")])
    _paths(on)
    outcomes = 0
    for bad in (math.nan, math.inf):
        for build in range(3):
            q = np.zeros((5, robot.dof))
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    if build == 0:
                        q[2, 1] = bad
                        traj = so.plan(np.arange(5.0), q)
                    elif build == 1:
                        traj = so.plan(np.arange(5.0), q).modify(2, [0.0, bad, 0.0, 0.0])
                    else:
                        traj = so.plan(np.arange(5.0), q, engine="bspline").modify(2, [0.0, 0.0, bad, 0.0],
                                                                                   method="one-point")
            except so.SplineoptError:
                outcomes += 1
                continue
            for kw in (dict(self_collision=False), dict(self_collision=True), dict(self_collision=True,
                                                                                   hierarchy=True)):
                try:
                    rep = so.check(traj, robot, scene, margin=0.01, t_span=(1.0, 3.0), **kw)
                except so.SplineoptError:
                    outcomes += 1
                    continue
                outcomes += 1
                assert not rep.certified, (bad, build, kw)
    assert outcomes >= 6


def test_tiny_time_budget_is_a_status_not_a_certificate(tmp_path_factory):
    """A time budget of 1e-6 s on a long span the compiled loops take: not certified (out of time) with a
    reason, new and old paths alike; with a generous budget the same check is certified."""
    robot = _robot(tmp_path_factory)
    scene = lambda: so.Scene([so.Obstacle.box([0.1, 0.1, 0.1], pose=_at([0.9, 0.9, 0.9]), name="far")])  # noqa
    rng = np.random.default_rng(5)
    traj, times = _random_traj(rng, robot, n=8)
    for on in (True, False):
        _paths(on)
        rep = _run(traj, robot, scene, margin=0.01, time_budget=1e-6, self_margin=0.001)
        assert not rep.certified and rep.reason, on
        assert _run(traj, robot, scene, margin=0.01, time_budget=60.0, self_collision=False).certified, on


# ------------------------------------------------------------------------------------------------------
def test_self_sweep_certificates_hold_on_wide_motions_with_self_margin(tmp_path_factory):
    """Wide random motions of the boxy robot (self pairs come close), empty and non-empty scenes, self margins
    up to 2 cm, with and without the split sweeps: every path gives the same verdict and self conflicts; a
    certified span keeps ``self_margin`` at 500 dense samples of ``robot.self_pairs()``."""
    robot = _robot(tmp_path_factory)
    rng = np.random.default_rng(777)
    verdicts = set()
    for trial in range(10):
        traj, times = _random_traj(rng, robot, spread=2.0)
        make = _scene_factory(rng, 1.0, n=int(rng.integers(0, 3)), kinds=(0, 1, 4, 5))
        sm = float(rng.uniform(0.0, 0.02))
        span = _random_span(rng, times)
        kw = dict(margin=0.005, t_span=span, self_margin=sm)
        got = []
        for on, split in ((True, True), (True, False), (False, False)):
            _paths(on, split=split)
            got.append(_run(traj, robot, make, **kw))
        _paths(True)
        assert len({r.certified for r in got}) == 1, (trial, [r.reason for r in got])
        own_keys = {tuple(k for k in _keys(r) if k[0] != "obstacle") for r in got}
        assert len(own_keys) == 1, (trial, [_keys(r) for r in got])
        verdicts.add(got[0].certified)
        if got[0].certified:
            obs, own = _oracle(traj, robot, make, span, 500, True)
            assert own.min() >= sm - 1e-9, (trial, own.min(), sm)
            assert obs.min() >= 0.005 - 1e-9, (trial, obs.min())
    assert verdicts == {True, False}


def test_reused_moving_obstacle_grid_poses_across_spans_and_scenes(tmp_path_factory):
    """One moving obstacle object checked with the swept spheres on several spans (different starts, so its
    cached absolute-grid poses are shared between them) and then in a second scene: each answer equals the
    answer on a fresh copy of the obstacle, and certified spans hold at dense samples."""
    robot = _robot(tmp_path_factory)
    rng = np.random.default_rng(4040)
    c = np.array([0.35, 0.25, 0.25])
    v = np.array([0.0, -0.6, 0.8])

    def fresh():
        return so.Obstacle.box([0.06, 0.06, 0.06], pose=lambda t: _at(c + 0.25 * v * math.sin(1.7 * t)),
                               max_speed=0.25 * 1.7, name="mover")

    shared = fresh()
    traj, times = _random_traj(rng, robot, n=7)
    still = so.Obstacle.box([0.05, 0.05, 0.05], pose=_at([-0.4, 0.3, 0.2]), name="still")
    seen = set()
    for k in range(8):
        span = _random_span(rng, times)
        margin = float(rng.uniform(0.0, 0.3))
        extra = [still] if k % 2 else []
        scenes = so.Scene(extra + [shared]), so.Scene(extra + [fresh()])
        a = so.check(traj, robot, scenes[0], margin=margin, t_span=span, hierarchy=True, self_collision=False)
        b = so.check(traj, robot, scenes[1], margin=margin, t_span=span, hierarchy=True, self_collision=False)
        assert a.certified == b.certified and _keys(a) == _keys(b), (k, span)
        seen.add(a.certified)
        if a.certified:
            make = lambda extra=extra: so.Scene(extra + [fresh()])  # noqa: E731
            obs, _ = _oracle(traj, robot, make, span, 400, False)
            assert obs.min() >= margin - 1e-9, (k, span, obs.min())
    assert seen == {True, False}


def test_moved_static_obstacle_is_seen_by_the_loop_of_a_reused_scene(tmp_path_factory):
    """One scene checked, then its static obstacle moved (set_pose) into the path and back: each answer of the
    reused scene (the engine keeps the loop's arrays) equals the answer on a fresh scene at that pose, and the
    moved-in one is not certified."""
    robot = _robot(tmp_path_factory)
    rng = np.random.default_rng(99)
    traj, times = _random_traj(rng, robot, n=6)
    q = traj(float(times[2]))
    eng0 = engine_for(robot, so.Scene([so.Obstacle.box([1, 1, 1], pose=_at([50, 0, 0]))]))
    eng0.set_state(np.asarray(q, float), float(times[2]))
    hit = eng0._oMf[eng0._frames[5]].homogeneous[:3, 3].copy()  # the l4 box's centre at a knot
    far, R = _at([0.9, -0.9, 0.9]), _rot(rng)
    ob = so.Obstacle.box([0.05, 0.05, 0.05], pose=far, name="mover")
    scene = so.Scene([ob])
    got = []
    for H in (far, _at(hit, R), far, _at(hit + [0.0, 0.0, 0.04], R)):
        ob.set_pose(H)
        for self_collision in (False, True):
            a = so.check(traj, robot, scene, margin=0.01, self_collision=self_collision)
            b = so.check(traj, robot, so.Scene([so.Obstacle.box([0.05, 0.05, 0.05], pose=H, name="mover")]),
                         margin=0.01, self_collision=self_collision)
            assert a.certified == b.certified and _keys(a) == _keys(b)
            got.append(a.certified)
    assert got[2] is False and got[3] is False and got[0] is True and got[4] is True


def test_probe_with_swept_spheres_on_the_loop_robot_finds_the_plain_probe_violations(tmp_path_factory):
    """Planner._probe (Sweep.violates, compiled bounds) with the swept spheres of the trajectory returns the
    plain probe's violated times on the boxy robot: rotated convex obstacles, moving ones, self margins."""
    from splineopt.geometry.hierarchy import SweptSpheres

    robot = _robot(tmp_path_factory)
    rng = np.random.default_rng(2024)
    violated = 0
    for _ in range(8):
        times = np.linspace(0.0, 3.0, 6)
        lo, hi = _box(robot)
        q = np.clip(rng.uniform(lo, hi) + rng.uniform(-0.7, 0.7, (6, robot.dof)), lo, hi)
        traj = so.plan(times, q, engine=str(rng.choice(["cubic", "bspline"])))
        planner = so.Planner(robot, _scene_factory(rng, 1.0, n=4, reach=0.5)(), margin=float(rng.uniform(0.0, 0.05)),
                             self_collision=bool(rng.integers(2)), self_margin=float(rng.uniform(0.0, 0.02)))
        ts = np.sort(rng.uniform(0.0, 3.0, 120))
        want = planner._probe(traj, ts)
        assert sorted(planner._probe(traj, ts, SweptSpheres(traj, robot, (0.0, 3.0)))) == sorted(want)
        violated += len(want)
    assert violated > 50


@pytest.mark.parametrize("s", [1e-4, 1.0, 1e2])
def test_hair_gaps_at_margin_zero(tmp_path_factory, s):
    """A resting robot and a box face parallel to the l3 box face at gaps 1e-6 s and 1e-9 s (margin 0), and
    the same face 1e-9 s / 1e-6 s inside: the inside ones are never certified; the verdicts of the new and
    old paths are equal, and a certificate has a positive gap along the face normal (computed here; coal's
    distance rounds gaps this small to 0)."""
    robot = _robot(tmp_path_factory, s)
    q = np.array([0.4, -0.3, 0.6, 0.2])
    eng0 = engine_for(robot, so.Scene([so.Obstacle.box([s, s, s], pose=_at([50 * s, 0, 0]))]))
    eng0.set_state(q, 0.0)
    He = eng0._oMf[eng0._frames[3]].homogeneous.copy()
    traj = so.plan([0.0, 1.0, 2.0], np.array([q, q, q]))
    for g in (1e-6 * s, 1e-9 * s, -1e-9 * s, -1e-6 * s):
        centre = He[:3, :3] @ np.array([0.02 * s, 0.0, 0.015 * s + g + 0.02 * s]) + He[:3, 3]
        make = lambda: so.Scene([so.Obstacle.box([0.1 * s, 0.1 * s, 0.04 * s], pose=_at(centre, He[:3, :3]),  # noqa
                                                 name="hair")])
        verdicts = []
        for on in (True, False):
            _paths(on)
            verdicts.append(_run(traj, robot, make, margin=0.0, self_collision=False).certified)
        _paths(True)
        assert verdicts[0] == verdicts[1], (g, verdicts)
        if g < 0:
            assert not verdicts[0], g
        elif verdicts[0]:  # coal rounds gaps this small to 0: the oracle is the plane along the face normal
            n = He[:3, 2]
            el = robot.elements[3].points @ He[:3, :3].T + He[:3, 3]
            corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * [0.05, 0.05, 0.02]
            ob = corners * s @ He[:3, :3].T + centre
            assert (ob @ n).min() - (el @ n).max() > 0.0, g


def test_swept_sphere_bounds_ask_a_moving_obstacle_only_inside_the_span(tmp_path_factory):
    """A track known on [0, 3.05] s (its pose function raises ValueError outside), the trajectory on
    [0.2, 3.05] s: check with the trajectory's swept spheres answers as the plain check does (certified), and
    the planner probe with them as the plain probe (no violation)."""
    from splineopt.geometry.hierarchy import SweptSpheres

    robot = _robot(tmp_path_factory)
    end = 3.05

    def track(t):
        if not 0.0 <= t <= end:
            raise ValueError(f"no track at t = {t}")
        return _at([0.5, 0.1 + 0.1 * t, 0.3])

    traj = so.plan([0.2, 1.6, end], np.zeros((3, robot.dof)))
    scene = so.Scene([so.Obstacle.box([0.05, 0.05, 0.05], pose=track, max_speed=0.1, name="track")])
    assert so.check(traj, robot, scene, margin=0.01).certified
    planner = so.Planner(robot, scene, margin=0.01)
    ts = np.linspace(0.2, end, 50)
    assert planner._probe(traj, ts) == []
    sw = SweptSpheres(traj, robot, (0.2, end))
    assert planner._probe(traj, ts, sw) == []
    assert so.check(traj, robot, scene, margin=0.01, swept=sw).certified


def test_split_sweeps_honour_max_samples(tmp_path_factory):
    """planar motion of the boxy robot on [0, 3] s, one far box, margin 5 mm, self margin 1 mm: the check
    certifies with S samples (obstacle sweep + self sweep); with max_samples = S - 1 (and S // 2 + 1) the cap
    is reached, so the report must not be certified or have at most the cap (the check's cap, over both
    sweeps)."""
    robot = _robot(tmp_path_factory)
    traj = so.plan([0.0, 1.0, 2.0, 3.0], np.array([[0.0, 0.0, 0.0, 0.0], [0.8, -0.6, 0.9, 0.5],
                                                  [1.6, 0.4, -0.8, -0.5], [2.2, 0.0, 0.3, 0.0]]))
    scene = lambda: so.Scene([so.Obstacle.box([0.1, 0.1, 0.1], pose=_at([0.0, 0.0, 1.2]), name="far")])  # noqa
    kw = dict(margin=0.005, self_margin=0.001)
    full = _run(traj, robot, scene, **kw)
    assert full.certified and full.samples >= 4
    for cap in (full.samples - 1, full.samples // 2 + 1):
        _paths(True, split=False)
        joint = _run(traj, robot, scene, max_samples=cap, **kw)
        _paths(True)
        rep = _run(traj, robot, scene, max_samples=cap, **kw)
        assert not joint.certified or joint.samples <= cap
        assert not rep.certified or rep.samples <= cap, (cap, rep.samples)
        # two sweeps take more samples than one (each steps by its own pairs): a cap the joint sweep fits in
        # may stop the split ones, never the other way round
        assert rep.certified <= joint.certified, (cap, rep.samples, joint.samples)


def test_a_non_convex_mesh_obstacle_keeps_the_loop_off_and_the_answers(tmp_path_factory):
    """A non-convex BVH mesh (two separated boxes in one mesh) next to convex boxes: the obstacle sweep does not
    take the compiled loop (a pair is not two vertex sets); new and old paths agree, certificates hold at
    dense samples; both verdicts occur."""
    import trimesh

    robot = _robot(tmp_path_factory)
    rng = np.random.default_rng(31)
    verdicts = set()
    for trial in range(6):
        traj, times = _random_traj(rng, robot)
        conv = _scene_factory(rng, 1.0, n=2, kinds=(0, 4, 5))
        c = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(0.0, 0.4)])
        R = _rot(rng)

        def make(conv=conv, c=c, R=R):
            two = trimesh.util.concatenate([trimesh.creation.box(extents=(0.06, 0.06, 0.06)),
                                            trimesh.creation.box(extents=(0.06, 0.06, 0.06),
                                                                 transform=_at([0.2, 0.0, 0.0]))])
            return so.Scene(list(conv().obstacles) + [so.Obstacle.from_trimesh(two, pose=_at(c, R), name="bvh",
                                                                                decompose="none")])

        assert make().obstacles[-1].kind == "mesh"
        margin = float(rng.uniform(0.0, 0.03))
        assert _loop_kinds(traj, robot, make(), margin)[0] is None
        span = _random_span(rng, times)
        kw = dict(margin=margin, t_span=span, self_collision=bool(rng.integers(2)))
        new, old = _new_and_old(traj, robot, make, **kw)
        assert new.certified == old.certified and _keys(new) == _keys(old), (trial, new.reason, old.reason)
        verdicts.add(new.certified)
        if new.certified:
            obs, _ = _oracle(traj, robot, make, span, 400, False)
            assert obs.min() >= margin - 1e-9, (trial, obs.min())
    assert verdicts == {True, False}


def test_planner_avoid_certificates_on_the_loop_robot_hold_at_dense_samples(tmp_path_factory):
    """Planner.avoid (its probes through Sweep.violates, its checks through the compiled loops and the reader)
    bending random trajectories of the boxy robot around a small rotated box (static, or moving on a line at
    its declared speed) put on the path of l3 / l4 at a random time: every certified result keeps the margin
    and the self margin at 600 dense samples measured without the compiled GJK; most events are modified."""
    robot = _robot(tmp_path_factory)
    rng = np.random.default_rng(12)
    modified = 0
    for trial in range(14):
        times = np.linspace(0.0, 3.0, 7)
        lo, hi = _box(robot)
        q = np.clip(rng.uniform(lo, hi) * 0.5 + np.cumsum(rng.uniform(-0.4, 0.4, (7, robot.dof)), axis=0), lo, hi)
        traj = so.plan(times, q)
        tm = float(rng.uniform(1.0, 2.0))
        eng0 = engine_for(robot, so.Scene([so.Obstacle.box([1, 1, 1], pose=_at([50, 0, 0]))]))
        eng0.set_state(np.asarray(traj(tm), float), tm)
        c = eng0._oMf[eng0._frames[int(rng.choice([3, 4, 5]))]].homogeneous[:3, 3] + rng.normal(0.0, 0.03, 3)
        R, moving = _rot(rng), bool(rng.random() < 0.4)
        v = rng.normal(size=3)
        v /= np.linalg.norm(v)
        speed = float(rng.uniform(0.02, 0.2))

        def make(c=c, R=R, moving=moving, v=v, speed=speed, tm=tm):
            if moving:
                return so.Scene([so.Obstacle.box([0.03] * 3, pose=lambda t: _at(c + v * speed * (t - tm), R),
                                                 max_speed=speed, name="ob")])
            return so.Scene([so.Obstacle.box([0.03] * 3, pose=_at(c, R), name="ob")])

        margin, sm = float(rng.uniform(0.0, 0.02)), float(rng.uniform(0.0, 0.01))
        res = so.Planner(robot, make(), margin=margin, self_collision=True, self_margin=sm).avoid(traj, time_budget=5.0)
        if res.certified:
            modified += res.status.name == "MODIFIED"
            obs, own = _oracle(res.trajectory, robot, make, (0.0, 3.0), 600, True)
            assert obs.min() >= margin - 1e-9, (trial, obs.min(), margin)
            assert own.min() >= sm - 1e-9, (trial, own.min(), sm)
    assert modified >= 6


@pytest.mark.parametrize("s", [1.0, 1e-4])
def test_trig_trajectories_agree_and_certificates_hold(tmp_path_factory, s):
    """trig3 / trig4 trajectories (no compiled reader; their own speed bounds), planned and modified, on the
    loop robot at two scales: new and old paths give the same verdict and conflicts (or the new certifies an
    uncovered stretch), and certificates hold at 400 dense samples."""
    robot = _robot(tmp_path_factory, s)
    rng = np.random.default_rng(5 if s == 1.0 else 6)
    lo, hi = _box(robot)
    verdicts = set()
    for trial in range(12):
        times = np.concatenate([[0.0], np.cumsum(rng.uniform(0.3, 0.7, 5))])
        q = np.clip(rng.uniform(lo, hi) + rng.uniform(-0.7, 0.7, (6, robot.dof)) * (hi - lo) / 6, lo, hi)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            traj = so.plan(times, q, engine=str(rng.choice(["trig3", "trig4"])))
            if rng.random() < 0.5:
                traj = traj.modify(int(rng.integers(2, 4)), rng.normal(0.0, 0.2, robot.dof) * (hi - lo) / 6)
        make = _scene_factory(rng, s)
        margin, sm = float(rng.uniform(0.0, 0.03)) * s, float(rng.uniform(0.0, 0.02)) * s
        span = _random_span(rng, times)
        kw = dict(margin=margin, t_span=span, self_collision=bool(rng.random() < 0.7), self_margin=sm,
                  hierarchy=bool(rng.random() < 0.3))
        new, old = _new_and_old(traj, robot, make, **kw)
        if new.certified != old.certified:
            assert new.certified and not old.conflicts and old.uncovered, (trial, new.reason, old.reason)
        assert _keys(new) == _keys(old), trial
        verdicts.add(new.certified)
        if new.certified:
            obs, own = _oracle(traj, robot, make, span, 400, kw["self_collision"])
            assert obs.min() >= margin - 1e-9 * s and own.min() >= sm - 1e-9 * s, (trial, obs.min(), own.min())
    assert verdicts == {True, False}
