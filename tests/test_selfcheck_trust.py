"""Randomised self-check of the clearance certificate: the adversarial families.

Sized by ``SPLINEOPT_SELFCHECK_N`` like tests/test_selfcheck.py (default 60): each family runs
``max(4, N // 10)`` seeded cases, so the default run stays small; a campaign of >= 1e5 checked oracle samples
is e.g. ``SPLINEOPT_SELFCHECK_N=1000 python -m pytest tests/test_selfcheck_trust.py -s`` (the module prints
the number of cases, certified answers, checked oracle samples and false certificates per family; with
``SPLINEOPT_SELFCHECK_OUT`` set to a path the counts are written there as JSON).  Every case has its own seed,
printed with a failure: ``family_case(seed)`` reproduces it.

Families
--------
(a) ``shared``: Scenes sharing Obstacle objects: a world Scene and a Planner over the same list, one side
    queried first (its distance engine is built), an obstacle moved through either side (``Scene.set_pose`` /
    ``Planner.move_obstacle``), then a query through either side (``Planner.avoid`` / ``check(world)``).
(b) ``sliders``: a revolute + prismatic arm with the slider outside its URDF range [0, 0.05] m, or with a
    ``<limit>`` that has no lower / upper (URDF default 0, 0), driven to 0 .. 2 m; plates and balls on the
    slide link's path.  Sometimes example-robot-data's Panda with its fingers at 0.5 .. 5 m.
(c) ``meshes``: planar4 and a two-link arm with an offset gripper box inside, partly inside, across and
    outside a watertight non-convex L-shaped solid (kept as a BVH, ``decompose="none"``).
(d) ``trig``: trig3 / trig4 trajectories (planar4 mostly, arm7 sometimes) with primitive obstacles near the
    path, through ``check()`` and ``avoid()``.

Oracle, for every ``certified=True`` answer: ``splineopt.clearance`` on a fresh Scene of fresh Obstacles over
>= 2001 samples of [t_now, t_n] of the answered trajectory (robots out of range: a twin with wide limits);
Bullet (pybullet, where installed) for sphere / box obstacles — the L solid is the union of two boxes, so
Bullet sees it as two boxes — on 201 samples plus 51 around the first oracle's minimum; trimesh's
point-in-mesh test on the link box corners for the L.  A false certificate: the fresh-scene minimum below
``margin - CERT_TOL``, Bullet below ``margin - BULLET_TOL``, or a link corner inside the solid.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import _oracles as O
import numpy as np
import pytest
import trimesh

import splineopt as so
from splineopt import models

try:
    import pybullet  # noqa: F401

    HAVE_BULLET = True
except ImportError:  # pragma: no cover
    HAVE_BULLET = False

N = int(os.environ.get("SPLINEOPT_SELFCHECK_N", "60"))
N_CASES = max(4, N // 10)
BASE_SEED = 20250609
#: samples of the fresh-scene oracle per certified answer (the brief: >= 2001)
ORACLE_SAMPLES = 2001
#: certificate promise clearance >= margin; 1 µm covers the round-off of the distance queries
CERT_TOL = 1e-6
#: Bullet's 1 mm collision margin on convex hulls, ~0.4 mm on boxes (measured in tests/_oracles.py's use)
BULLET_TOL = 1.5e-3
#: safety net of one avoid() call [s]
TIME_BUDGET = 5.0




ERD = O.erd_share()


# -- shared helpers --------------------------------------------------------------------------------------
def _pose(p, R=None) -> np.ndarray:
    H = np.eye(4)
    if R is not None:
        H[:3, :3] = R
    H[:3, 3] = p
    return H


def _yaw(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _make(spec):
    kind, size, H = spec
    if kind == "sphere":
        return so.Obstacle.sphere(size, pose=H, name="o")
    if kind == "box":
        return so.Obstacle.box(size, pose=H, name="o")
    if kind == "cylinder":
        return so.Obstacle.cylinder(size[0], size[1], pose=H, name="o")
    raise ValueError(kind)


def _fresh(specs, meshes=()):
    """A factory of fresh obstacles: primitives from specs, meshes as (mesh, pose) BVHs."""

    def make():
        out = []
        for i, s in enumerate(specs):
            o = _make(s)
            o.name = f"o{i}"
            out.append(o)
        for j, (mesh, H) in enumerate(meshes):
            out.append(so.Obstacle.from_trimesh(mesh, pose=H, decompose="none", name=f"m{j}"))
        return out

    return make


def _link_point(robot, q, link: str) -> np.ndarray:
    """World position of a link frame at q (any finite q: a separate pinocchio Data, no limit check)."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, np.asarray(q, float))
    return np.array(data.oMf[robot.model.getFrameId(link)].translation)


def _random_primitive(rng, centre, planar: bool, allow_cylinder: bool = True, gap=(-0.04, 0.03)):
    """A random sphere / box (plates of 2 mm included) / cylinder whose surface lies ``gap`` [m] (uniform)
    beyond ``centre`` in a random direction (negative: overlapping it)."""
    kinds = ["sphere", "box", "cylinder"] if allow_cylinder else ["sphere", "box"]
    kind = str(rng.choice(kinds))
    R = np.eye(3) if kind == "sphere" else trimesh.transformations.rotation_matrix(
        rng.uniform(0, np.pi), rng.normal(size=3))[:3, :3]
    if kind == "sphere":
        size, ext = float(rng.uniform(0.02, 0.07)), None
        ext = size
    elif kind == "box":
        size = rng.uniform(0.002, 0.12, 3)  # plates of 2 mm included
        ext = float(size.max()) / 2
    else:
        size = (float(rng.uniform(0.02, 0.06)), float(rng.uniform(0.05, 0.2)))
        ext = size[0]
    d = rng.normal(size=3)
    if planar:
        d[2] = 0.0
    d /= np.linalg.norm(d)
    c = np.asarray(centre, float) + d * (ext + rng.uniform(*gap))
    return (kind, size, _pose(c, R))


def _oracle(counts, fam, robot, traj, t_a, t_b, specs, margin, meshes=(), l_boxes=(), l_solids=(),
            box_robot=False):
    """Re-check a certified answer; returns a list of failure strings (empty: the certificate holds)."""
    ts = np.unique(np.r_[np.linspace(t_a, t_b, ORACLE_SAMPLES), traj.times[(traj.times >= t_a) & (traj.times <= t_b)]])
    dmin, tmin = O.fresh_dense_min(robot, _fresh(specs, meshes), traj, ts)
    counts[fam]["oracle_samples"] += int(ts.size)
    bad = []
    if not dmin >= margin - CERT_TOL:
        bad.append(f"fresh-scene minimum {dmin * 1e3:.3f} mm at t = {tmin:.4f} s < margin {margin * 1e3:.2f} mm")
    bullet_specs = [s for s in specs if s[0] in ("sphere", "box")] + list(l_boxes)
    if HAVE_BULLET and bullet_specs:
        tb = np.r_[np.linspace(t_a, t_b, 201), np.clip(np.linspace(tmin - 0.05, tmin + 0.05, 51), t_a, t_b)]
        b = O.Bullet(robot, bullet_specs)
        try:
            db = b.clearance(traj(tb))
        finally:
            b.close()
        counts[fam]["oracle_samples"] += int(tb.size)
        k = int(np.argmin(db))
        if not db[k] >= margin - BULLET_TOL:
            bad.append(f"Bullet minimum {db[k] * 1e3:.3f} mm at t = {tb[k]:.4f} s < margin - {BULLET_TOL * 1e3} mm")
    if l_solids and box_robot:
        tc = np.linspace(t_a, t_b, 201)
        corners = O.box_corners(O.element_poses(robot, traj(tc)), O.element_boxes(robot)).reshape(-1, 3)
        counts[fam]["oracle_samples"] += int(tc.size)
        for mesh, H in l_solids:
            local = (corners - H[:3, 3]) @ H[:3, :3]
            if mesh.contains(local).any():
                bad.append("a link corner is inside the L solid (trimesh point-in-mesh)")
    return bad


def _random_arm_traj(rng, robot, n_lo=5, n_hi=9, engine="cubic", step=0.15):
    n = int(rng.integers(n_lo, n_hi))
    t = np.r_[0.0, np.cumsum(rng.uniform(0.6, 1.4, n))]
    span = robot.upper - robot.lower
    lo, hi = robot.lower + 0.1 * span, robot.upper - 0.1 * span
    q = np.empty((n + 1, robot.dof))
    q[0] = rng.uniform(robot.lower + 0.3 * span, robot.upper - 0.3 * span)
    for k in range(1, n + 1):
        q[k] = np.clip(q[k - 1] + rng.normal(0.0, step, robot.dof), lo, hi)
    return so.plan(t, q, engine=engine)


_ROBOTS: dict = {}


def _robot(name):
    if name not in _ROBOTS:
        _ROBOTS[name] = models.robot(name)
    return _ROBOTS[name]


def _anchor(name):
    return "tool" if name == "planar4" else "link7"


def _record(counts, fam, tag, certified, bad, other=()):
    """Count a case; ``bad``: the oracle's objections to a certificate, ``other``: other broken invariants."""
    counts[fam]["cases"] += 1
    if certified:
        counts[fam]["certified"] += 1
    if bad:
        counts[fam]["false_certificates"] += 1
    if other:
        counts[fam]["other_failures"] += 1
    return [f"{tag}: {b}" for b in list(bad) + list(other)]


# -- (a) Scenes sharing Obstacles ------------------------------------------------------------------------
def shared_case(seed: int, counts) -> list[str]:
    rng = np.random.default_rng(seed)
    name = "planar4" if rng.random() < 0.75 else "arm7"
    robot = _robot(name)
    planar = name == "planar4"
    traj = _random_arm_traj(rng, robot)
    t = traj.times
    tn = float(t[-1])
    t_now = 0.0 if rng.random() < 0.5 else float(rng.uniform(t[0], t[len(t) // 3]))
    margin = float(rng.uniform(0.0, 0.03))
    n_obs = int(rng.integers(1, 3))
    far = [_pose([4.0 + 0.5 * i, 4.0, 0.0 if planar else 1.0]) for i in range(n_obs)]
    specs = [("sphere", 0.05, H) if rng.random() < 0.5 else ("box", [0.08, 0.08, 0.08], H) for H in far]
    obs = _fresh(specs)()  # named o0, o1, ...: the objects both Scenes share
    world = so.Scene(obs)
    planner = so.Planner(robot, obs, margin=margin)
    # first queries through both sides: both distance engines are built with the old poses
    assert planner.avoid(traj, t_now=t_now).certified
    assert so.check(traj, robot, world, margin=margin).certified
    # move obstacle 0 onto the path (and sometimes obstacle 1 near it), through either side
    t_hit = float(rng.uniform(t_now + 0.3, tn - 0.3))
    p_hit = robot.fk(traj(t_hit))[_anchor(name)][:3, 3]
    mover = str(rng.choice(["world", "planner"]))
    for i in range(n_obs if rng.random() < 0.5 else 1):
        d = rng.normal(size=3) * ([1, 1, 0] if planar else 1)
        d /= np.linalg.norm(d)
        # obstacle 0 on or near the anchor's path (its centre 0 .. 15 cm off it), obstacle 1 anywhere near
        c = p_hit + d * (rng.uniform(0.0, 0.15) if i == 0 else rng.uniform(0.0, 0.5))
        H = _pose(c)
        (world.set_pose if mover == "world" else planner.move_obstacle)(f"o{i}", H)
        specs[i] = (specs[i][0], specs[i][1], H)
    query = str(rng.choice(["planner.avoid", "check(world)"]))
    tag = f"shared seed {seed} ({name}, moved via {mover}, queried via {query}, margin {margin:.4g})"
    if query == "planner.avoid":
        res = planner.avoid(traj, t_now=t_now, time_budget=TIME_BUDGET)
        cert, out = res.certified, res.trajectory
    else:
        rep = so.check(traj, robot, world, margin=margin, t_span=(t_now, tn) if t_now < tn else None)
        cert, out = rep.certified, traj
    bad = _oracle(counts, "shared", robot, out, t_now, tn, specs, margin) if cert else []
    return _record(counts, "shared", tag, cert, bad)


# -- (b) sliders out of range and unbounded ----------------------------------------------------------------
RP_URDF = """<?xml version="1.0"?>
<robot name="rp">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="arm"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" velocity="2.0" effort="10"/>
  </joint>
  <link name="arm">
    <collision><origin xyz="0.15 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="j2" type="prismatic">
    <parent link="arm"/><child link="slide"/><origin xyz="0.3 0 0"/><axis xyz="1 0 0"/>
    LIMIT
  </joint>
  <link name="slide">
    <collision><origin xyz="0.05 0 0"/><geometry><box size="0.1 0.04 0.04"/></geometry></collision>
  </link>
</robot>
"""
SLIDER_LIMITS = {
    "out_of_range": '<limit lower="0" upper="0.05" velocity="1.0" effort="10"/>',
    "unbounded": '<limit velocity="1.0" effort="10"/>',
}


@pytest.fixture(scope="module")
def slider_robots(tmp_path_factory):
    d = tmp_path_factory.mktemp("sliders")
    out = {}
    wide = '<limit lower="-10" upper="10" velocity="1" effort="10"/>'
    for key, lim in list(SLIDER_LIMITS.items()) + [("wide", wide)]:
        p = d / f"rp_{key}.urdf"
        p.write_text(RP_URDF.replace("LIMIT", lim))
        out[key] = so.Robot.from_urdf(p)
    if ERD is not None:
        src = ERD / "example-robot-data" / "robots" / "panda_description" / "urdf" / "panda.urdf"
        text = src.read_text()
        (d / "panda_wide.urdf").write_text(text.replace('lower="0.0" upper="0.04"', 'lower="-10" upper="10"'))
        out["panda"] = so.Robot.from_urdf(src, package_dirs=[ERD])
        out["panda_wide"] = so.Robot.from_urdf(d / "panda_wide.urdf", package_dirs=[ERD])
    return out


def slider_case(seed: int, counts, robots) -> list[str]:
    rng = np.random.default_rng(seed)
    if "panda" in robots and rng.random() < 0.2:
        return _panda_case(seed, rng, counts, robots)
    kind = str(rng.choice(list(SLIDER_LIMITS)))
    robot, wide = robots[kind], robots["wide"]
    n = int(rng.integers(3, 7))
    t = np.r_[0.0, np.cumsum(rng.uniform(0.6, 1.4, n))]
    q1 = np.zeros(n + 1) + rng.uniform(-1, 1) if rng.random() < 0.3 else rng.uniform(-1, 1) + np.cumsum(
        rng.normal(0, 0.4, n + 1))
    q2 = rng.uniform(0.0, 2.0) + (np.zeros(n + 1) if rng.random() < 0.5 else np.cumsum(rng.normal(0, 0.3, n + 1)))
    q2 = np.clip(q2, 0.0, 2.0)
    traj = so.plan(t, np.column_stack([q1, q2]))
    tn = float(t[-1])
    t_hit = float(rng.uniform(0.2, tn - 0.2))
    p_hit = _link_point(robot, traj(t_hit), "slide") + _yaw(float(traj(t_hit)[0])) @ [0.05, 0.0, 0.0]
    specs = [_random_primitive(rng, p_hit, planar=True, allow_cylinder=False, gap=(-0.03, 0.08))]
    margin = float(rng.uniform(0.0, 0.02))
    rep = so.check(traj, robot, so.Scene(_fresh(specs)()), margin=margin)
    tag = f"slider seed {seed} ({kind}, slider {q2.min():.3g}..{q2.max():.3g} m, margin {margin:.4g})"
    other = []
    if not rep.certified and not rep.reason:
        other.append("not certified without a reason")
    if math.isnan(rep.min_clearance) or not np.all(np.isfinite(robot.element_radii)):
        other.append("NaN min_clearance or non-finite speed radii (item 3)")
    bad = _oracle(counts, "sliders", wide, traj, 0.0, tn, specs, margin) if rep.certified else []
    return _record(counts, "sliders", tag, rep.certified, bad, other)


def _panda_case(seed, rng, counts, robots):
    robot, wide = robots["panda"], robots["panda_wide"]
    f = float(rng.uniform(0.5, 5.0))
    mid = 0.5 * (robot.lower + robot.upper)
    q0 = mid.copy()
    q0[:7] += rng.uniform(-0.3, 0.3, 7) * (robot.upper - robot.lower)[:7]
    q1 = q0.copy()
    q1[:7] += rng.uniform(-0.2, 0.2, 7) * (robot.upper - robot.lower)[:7]
    q0[7:], q1[7:] = f, f
    traj = so.plan(np.linspace(0.0, 4.0, 5), np.linspace(q0, q1, 5))
    p_hit = _link_point(robot, traj(float(rng.uniform(0.5, 3.5))), "panda_leftfinger")
    specs = [_random_primitive(rng, p_hit, planar=False, allow_cylinder=False)]
    margin = float(rng.uniform(0.0, 0.02))
    rep = so.check(traj, robot, so.Scene(_fresh(specs)()), margin=margin)
    tag = f"slider seed {seed} (panda, fingers at {f:.3g} m, margin {margin:.4g})"
    bad = _oracle(counts, "sliders", wide, traj, 0.0, 4.0, specs, margin) if rep.certified else []
    return _record(counts, "sliders", tag, rep.certified, bad)


# -- (c) robots inside / partly inside watertight non-convex meshes ---------------------------------------
GAP_URDF = O.GAP_URDF


@pytest.fixture(scope="module")
def gap_robot(tmp_path_factory):
    p = tmp_path_factory.mktemp("gap") / "gap.urdf"
    p.write_text(GAP_URDF)
    return so.Robot.from_urdf(p)


def mesh_case(seed: int, counts, gap) -> list[str]:
    rng = np.random.default_rng(seed)
    use_gap = rng.random() < 0.35
    robot = gap if use_gap else _robot("planar4")
    n = int(rng.integers(3, 6))
    t = np.r_[0.0, np.cumsum(rng.uniform(0.6, 1.4, n))]
    q = rng.uniform(-0.3, 0.3, robot.dof) + np.cumsum(rng.normal(0, 0.05, (n + 1, robot.dof)), axis=0)
    traj = so.plan(t, q)
    tn = float(t[-1])
    # the L in its own frame: [0, a1] x [0, b1] u [0, a2] x [b1, b2], z in [-h, h], placed as one of
    #   engulf: a big L whose first arm holds the whole reach of the robot (entirely inside all the time),
    #   pocket: (two-link arm) a small L around the offset gripper box only (partly inside, no surface crossing),
    #   across / outside / far: a link point at mid-time on, 5-40 cm or 0.4-1 m outside the first arm's face
    where = str(rng.choice(["engulf", "pocket", "across", "outside", "far"] if use_gap else
                           ["engulf", "across", "outside", "far"]))
    yaw = float(rng.uniform(-np.pi, np.pi))
    h = rng.uniform(0.1, 0.5)
    if where == "engulf":
        reach = 1.6 if not use_gap else 1.25
        a1, b1 = 2 * reach + rng.uniform(0.1, 1.0), 2 * reach + rng.uniform(0.1, 1.0)
    elif where == "pocket":
        a1, b1 = rng.uniform(0.45, 0.6), rng.uniform(0.3, 0.45)
    else:
        a1, b1 = rng.uniform(0.6, 1.6), rng.uniform(0.4, 1.2)
    a2, b2 = rng.uniform(0.2, 0.8) * a1, b1 + rng.uniform(0.3, 1.0)
    mesh = O.l_prism(0.0, a1, a2, 0.0, b1, b2, -h, h)
    assert mesh.is_watertight and not mesh.is_convex
    if where == "engulf":
        p, local = np.zeros(3), [a1 / 2, b1 / 2, 0.0]  # the base at the first arm's centre
    else:
        tm = tn / 2
        if where == "pocket":  # the centre of the gripper box at mid-time
            p = O.element_poses(robot, traj(tm)[None])[0, -1, :3, 3]
            local = [a1 / 2, b1 / 2, 0.0]
        else:
            p = _link_point(robot, traj(tm), str(rng.choice(robot.collision_links[-2:])))
            off = {"across": rng.uniform(-0.1, 0.1), "outside": -rng.uniform(0.05, 0.4),
                   "far": -rng.uniform(0.4, 1.0)}[where]
            local = [off, b1 / 2, 0.0]
    H = _pose(p - _yaw(yaw) @ np.asarray(local), _yaw(yaw))
    # the same solid as two boxes (for Bullet): [0, a1] x [0, b1] and [0, a2] x [b1, b2]
    l_boxes = [("box", [a1, b1, 2 * h], H @ _pose([a1 / 2, b1 / 2, 0.0])),
               ("box", [a2, b2 - b1, 2 * h], H @ _pose([a2 / 2, (b1 + b2) / 2, 0.0]))]
    margin = float(rng.uniform(0.0, 0.02))
    scene = so.Scene(_fresh([], [(mesh, H)])())
    via = str(rng.choice(["check", "avoid"]))
    if via == "check":
        rep = so.check(traj, robot, scene, margin=margin)
        cert, out = rep.certified, traj
    else:
        res = so.avoid(traj, robot, scene, margin=margin, t_now=0.0, time_budget=TIME_BUDGET)
        cert, out = res.certified, res.trajectory
    tag = f"mesh seed {seed} ({robot.name}, {where}, via {via}, margin {margin:.4g})"
    bad = (_oracle(counts, "meshes", robot, out, 0.0, tn, [], margin, meshes=[(mesh, H)], l_boxes=l_boxes,
                   l_solids=[(mesh, H)], box_robot=True) if cert else [])
    return _record(counts, "meshes", tag, cert, bad)


# -- (d) trigonometric engines with obstacles ------------------------------------------------------------
def trig_case(seed: int, counts) -> list[str]:
    rng = np.random.default_rng(seed)
    name = "planar4" if rng.random() < 0.8 else "arm7"
    robot = _robot(name)
    planar = name == "planar4"
    engine = str(rng.choice(["trig3", "trig4"]))
    traj = _random_arm_traj(rng, robot, 4, 8, engine=engine)
    t = traj.times
    tn = float(t[-1])
    t_now = 0.0 if rng.random() < 0.5 else float(rng.uniform(t[0], t[len(t) // 3]))
    t_hit = float(rng.uniform(t_now + 0.3, tn - 0.3))
    p_hit = robot.fk(traj(t_hit))[_anchor(name)][:3, 3]
    specs = [_random_primitive(rng, p_hit, planar, gap=(-0.03, 0.12))]
    for _ in range(int(rng.integers(0, 2))):
        specs.append(_random_primitive(rng, rng.normal(0, 0.6, 3) * ([1, 1, 0] if planar else 1), planar))
    margin = float(rng.uniform(0.0, 0.03))
    via = "avoid" if rng.random() < 0.3 else "check"  # avoid() on trig engines costs seconds: fewer of them
    if via == "check":
        rep = so.check(traj, robot, so.Scene(_fresh(specs)()), margin=margin,
                       t_span=(t_now, tn) if t_now < tn else None)
        cert, out = rep.certified, traj
    else:
        res = so.avoid(traj, robot, so.Scene(_fresh(specs)()), margin=margin, method=None, t_now=t_now,
                       time_budget=2.0)
        cert, out = res.certified, res.trajectory
    tag = f"trig seed {seed} ({name}, {engine}, via {via}, t_now {t_now:.4g}, margin {margin:.4g})"
    bad = _oracle(counts, "trig", robot, out, t_now, tn, specs, margin) if cert else []
    return _record(counts, "trig", tag, cert, bad)


# -- (e) self-collision ------------------------------------------------------------------------------------
def self_case(seed: int, counts) -> list[str]:
    """A random planar4 fold or arm7 motion (random amplitudes, some through self-collision), with or
    without an obstacle; every self certificate re-checked by Bullet on the robot's self pairs."""
    rng = np.random.default_rng(seed)
    name = "planar4" if rng.random() < 0.6 else "arm7"
    robot = _robot(name)
    if name == "planar4":
        n = int(rng.integers(6, 12))
        t = np.r_[0.0, np.cumsum(rng.uniform(0.5, 1.2, n))]
        centre, width = float(rng.uniform(t[1], t[-2])), float(rng.uniform(0.5, 1.5))
        bump = np.exp(-(((t - centre) / width) ** 2))
        q = np.zeros((n + 1, 4))
        q[:, 0] = np.linspace(-0.5, 0.5, n + 1)
        q[:, 1:] = rng.uniform(0.5, 2.5, 3) * bump[:, None]
        traj = so.plan(t, np.clip(q, robot.lower, robot.upper), engine="bspline")
    else:
        traj = _random_arm_traj(rng, robot, 4, 8, engine="bspline", step=0.6)
    tn = float(traj.times[-1])
    self_margin = float(rng.uniform(0.0, 0.01))
    rep = so.check(traj, robot, so.Scene([]), margin=0.0, self_margin=self_margin,
                   hierarchy=bool(rng.random() < 0.7))
    tag = f"self seed {seed} ({name}, self_margin {self_margin:.4g})"
    bad = []
    if rep.certified and HAVE_BULLET:
        ts = np.linspace(0.0, tn, ORACLE_SAMPLES)
        d = O.bullet_self_clearance(robot, traj(ts))
        counts["self"]["oracle_samples"] += int(ts.size)
        k = int(np.argmin(d))
        if not d[k] >= self_margin - BULLET_TOL:
            bad.append(f"Bullet self distance {d[k] * 1e3:.3f} mm at t = {ts[k]:.4f} s < self_margin")
    return _record(counts, "self", tag, rep.certified, bad)


# -- the run ----------------------------------------------------------------------------------------------
FAMILIES = ("shared", "sliders", "meshes", "trig", "self")


@pytest.fixture(scope="module")
def counts():
    c = {f: dict(cases=0, certified=0, oracle_samples=0, false_certificates=0, other_failures=0, seconds=0.0)
         for f in FAMILIES}
    yield c
    total = sum(v["oracle_samples"] for v in c.values())
    false = sum(v["false_certificates"] for v in c.values())
    lines = [f"  {f}: {v['cases']} cases, {v['certified']} certified, {v['oracle_samples']} oracle samples, "
             f"{v['false_certificates']} false certificates, {v['other_failures']} other failures, "
             f"{v['seconds']:.1f} s" for f, v in c.items()]
    print(f"\nselfcheck_trust (N = {N}, {N_CASES} cases per family, bullet {HAVE_BULLET}):\n" + "\n".join(lines)
          + f"\n  total: {total} checked oracle samples, {false} false certificates")
    target = os.environ.get("SPLINEOPT_SELFCHECK_OUT")
    if target and target not in ("1", "true", "yes"):
        p = Path(target)
        p = p.with_name(p.stem + "_trust" + (p.suffix or ".json"))
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(dict(c, n=N, n_cases=N_CASES, base_seed=BASE_SEED, total_samples=total,
                                     false_certificates=false), indent=2) + "\n")


def _run(counts, fam, fn, offset, *args):
    t0 = time.perf_counter()
    fails = []
    for c in range(N_CASES):
        fails += fn(BASE_SEED + offset + c, counts, *args)
    counts[fam]["seconds"] += time.perf_counter() - t0
    assert not fails, f"{len(fails)} failures (false certificates first named by the oracle):\n" + "\n".join(fails[:20])


def test_family_shared_obstacles(counts):
    _run(counts, "shared", shared_case, 0)


def test_family_sliders(counts, slider_robots):
    _run(counts, "sliders", slider_case, 1_000_000, slider_robots)


def test_family_meshes(counts, gap_robot):
    _run(counts, "meshes", mesh_case, 2_000_000, gap_robot)


def test_family_trig_engines(counts):
    _run(counts, "trig", trig_case, 3_000_000)


def test_family_self_collision(counts):
    _run(counts, "self", self_case, 4_000_000)
