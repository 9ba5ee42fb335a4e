"""Randomised self-checking: many random trajectories, modifications and scenes, every
result re-checked against an independent computation.

Sized by the environment variable ``SPLINEOPT_SELFCHECK_N`` (trajectory cases; a third as many scenes,
at least 4).  The default is small enough for the normal test run; set it large on demand, e.g.
``SPLINEOPT_SELFCHECK_N=5000 python -m pytest tests/test_selfcheck.py -s``.  With
``SPLINEOPT_SELFCHECK_OUT`` set (a path, or ``1`` for benchmarks/results/selfcheck.json) the counts and
failures are written as JSON too.  Every case has its own seed (printed with a failure), so any failure is
reproduced by ``trajectory_case(seed)`` / ``scene_case(seed)``.

Trajectory cases: a random engine, non-uniform knots (a random time scale), positions, end velocities; then
a chain of random modifications (random method, one to three knots, sometimes ``t_now``).  After the plan and
after every modification: interpolation of the requested knots, the effect on the other knots (unchanged
for patches; ``knot_effects`` x m for a single B-spline correction), continuity at every knot (C², and C³
for trig4 pieces), locality (bit for bit outside ``changed_span`` and before ``t_now``), end conditions.

Scene cases: planar4 mostly, arm7 sometimes; random static and moving obstacles near the path.  Every
``avoid()`` result that says CLEAR or MODIFIED is re-checked by a second collision path: the ``coal`` FCL
binding (not python-fcl), with its own forward kinematics call, on samples ten times denser than the
first check of the planner; the clearance must be at least ``margin - COAL_TOL``.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

import coal
import fcl
import numpy as np
import pinocchio as pin
import pytest
import trimesh
from conftest import deriv_scale, left_limit, right_limit

import splineopt as so
from splineopt import models

N = int(os.environ.get("SPLINEOPT_SELFCHECK_N", "60"))
N_SCENES = max(4, N // 3)
BASE_SEED = 20250601

#: tolerances, relative to the scale of the quantity (as in tests/test_modify.py)
HIT_RTOL = 1e-12
JUMP_RTOL = 1e-10
#: coal's GJK stops at its tolerance (set to 1e-9 below); a 1 µm allowance covers it
COAL_TOL = 1e-6
#: wall-clock budget of one avoid() call [s]: a safety net against slow infeasible cases
TIME_BUDGET = 5.0
MIN_KNOTS = {"cubic": 2, "trig3": 2, "trig4": 2, "bspline": 3}


# -- trajectories ---------------------------------------------------------------------------------------
def _times(rng, n, engine):
    scale = 10.0 ** rng.uniform(-1.0, 1.0)  # [s] per interval, on average
    lo, hi = (0.6, 1.4) if engine.startswith("trig") else (0.3, 2.0)  # trig: keep θ near π/m (math.md §1)
    return rng.uniform(-5.0, 5.0) + np.r_[0.0, np.cumsum(rng.uniform(lo, hi, n))] * scale, scale


def _samples(traj, per: int = 6) -> np.ndarray:
    t = traj.times
    u = np.linspace(0.0, 1.0, per + 2)[1:-1]
    return np.sort(np.r_[t, (t[:-1, None] + np.diff(t)[:, None] * u).ravel()])


def _continuity(traj, max_nu: int, knots) -> list[str]:
    bad = []
    for nu in range(max_nu + 1):
        tol = JUMP_RTOL * deriv_scale(traj, nu)
        for k in knots:
            jump = float(np.abs(left_limit(traj, k, nu) - right_limit(traj, k, nu)).max())
            if not jump <= tol:
                bad.append(f"jump of q^({nu}) at knot {k}: {jump:.3g} > {tol:.3g}")
    return bad


def _ends(traj, v0, vn, engine) -> list[str]:
    bad = []
    t0, tn = float(traj.times[0]), float(traj.times[-1])
    checks = [(1, t0, v0), (1, tn, vn)]
    if engine.startswith("trig"):
        zero = np.zeros_like(v0)
        checks += [(nu, t, zero) for nu in range(2, 3 if engine == "trig3" else 4) for t in (t0, tn)]
    for nu, t, want in checks:
        tol = JUMP_RTOL * max(deriv_scale(traj, nu), 1.0)
        err = float(np.abs(traj(t, nu) - want).max())
        if not err <= tol:
            bad.append(f"end condition q^({nu})({t:.6g}) off by {err:.3g} > {tol:.3g}")
    return bad


def _check_plan(traj, t, q, v0, vn, engine) -> list[str]:
    bad = []
    err = float(np.abs(traj(t) - q).max())
    if not err <= HIT_RTOL * max(np.abs(q).max(), 1.0) * 10:
        bad.append(f"plan misses its knots by {err:.3g}")
    n = t.size - 1
    bad += _continuity(traj, 3 if engine == "trig4" else 2, range(1, n))
    return bad + _ends(traj, v0, vn, engine)


def _check_modification(old, new, knots, m, method, t_now, v0, vn, criterion, window) -> list[str]:
    bad = []
    engine = old.engine
    t = old.times
    n = t.size - 1
    scale = max(float(np.abs(old(t)).max()), float(np.abs(m).max()), 1.0)
    # requested knots
    got = new(t[knots]) - old(t[knots])
    err = float(np.abs(got - m).max())
    if not err <= HIT_RTOL * scale * 10:
        bad.append(f"knots {knots} moved by {got.tolist()}, asked {m.tolist()} (error {err:.3g})")
    # the other knots
    others = np.setdiff1d(np.arange(n + 1), knots)
    if others.size:
        diff = new(t[others]) - old(t[others])
        if engine == "bspline" and len(knots) == 1:
            c = old.correction(int(knots[0]), method=method, criterion=criterion, window=window, t_now=t_now)
            want = np.multiply.outer(c.knot_effects[others], m[0])
        elif engine == "bspline" or method == "recompute":
            want = None  # several corrections superposed / a global re-solve: only the requested knots
        else:
            want = np.zeros_like(diff)
        if want is not None:
            err = float(np.abs(diff - want).max())
            if not err <= HIT_RTOL * scale * 10:
                bad.append(f"the other knots moved by up to {err:.3g} more than the correction says")
    # locality: bit for bit outside the changed span, and before t_now
    ta, tb = new.changed_span
    ts = _samples(old)
    out = ts[(ts < ta) | (ts > tb)]
    for nu in range(3):
        if out.size and not np.array_equal(new(out, nu), old(out, nu)):
            k = int(np.flatnonzero(np.any(new(out, nu) != old(out, nu), axis=1))[0])
            bad.append(f"q^({nu}) changed at t = {out[k]!r} outside changed_span ({ta!r}, {tb!r})")
    if t_now is not None:
        if ta < t_now:
            bad.append(f"changed_span starts at {ta!r} before t_now = {t_now!r}")
        past = ts[ts < t_now]
        if past.size and not np.array_equal(new(past), old(past)):
            bad.append("the trajectory changed before t_now")
    # continuity at every knot, C³ for trig4 pieces (a trig4 patch of the cubic engine spans t_(i-1)..t_(i+1))
    bad += _continuity(new, 2, range(1, n))
    if engine == "trig4":
        bad += _continuity(new, 3, range(1, n))
    elif method == "trig4":
        bad += _continuity(new, 3, sorted({j for k in knots for j in (k - 1, k, k + 1) if 1 <= j <= n - 1}))
    return bad + _ends(new, v0, vn, engine)


def trajectory_case(seed: int, counts: dict) -> list[str]:
    """One random trajectory and a chain of modifications; returns the failures found."""
    rng = np.random.default_rng(seed)
    engine = str(rng.choice(so.ENGINES))
    n = int(rng.integers(max(MIN_KNOTS[engine], 4), 26))
    dof = int(rng.integers(1, 8))
    t, scale = _times(rng, n, engine)
    q = rng.normal(0.0, 1.0, (n + 1, dof))
    v0, vn = rng.normal(0.0, 0.5, dof) / scale, rng.normal(0.0, 0.5, dof) / scale
    traj = so.plan(t, q, engine=engine, v0=v0, vn=vn)
    counts["plans"] += 1
    fails = [f"plan: {b}" for b in _check_plan(traj, t, q, v0, vn, engine)]
    cur = traj
    for step in range(int(rng.integers(1, 7))):
        method = str(rng.choice(so.METHODS[engine]))
        if method == "recompute" and rng.random() < 0.7:
            method = "trig3"
        k = int(rng.choice([1, 1, 1, 2, 3]))
        knots = sorted(int(x) for x in rng.choice(n + 1, size=min(k, n + 1), replace=False))
        m = rng.normal(0.0, 0.3, (len(knots), dof))
        criterion = str(rng.choice(so.CRITERIA))
        window = int(rng.integers(1, 4))
        t_now = None
        if rng.random() < 0.3 and knots[0] >= 2:
            t_now = float(rng.uniform(t[0], t[max(knots[0] - cur.reach(method, window) - 1, 0)]))
        try:
            new = cur.modify(knots if len(knots) > 1 else knots[0], m if len(knots) > 1 else m[0],
                             method=method, criterion=criterion, window=window, t_now=t_now)
        except (so.MethodError, so.DomainError) as exc:  # documented refusals (t_now, end rows, cancelling)
            counts["refused"] += 1
            counts.setdefault("refusal_reasons", {}).setdefault(type(exc).__name__, 0)
            counts["refusal_reasons"][type(exc).__name__] += 1
            continue
        counts["modifications"] += 1
        if engine == "bspline" and (knots[0] == 0 or knots[-1] == n):
            # documented (paper 3.3): an end knot moves d_-1 / d_(n+1), so the end velocity changes by
            # -3 m_0 / (t_1 - t_0) resp. +3 m_n / (t_n - t_(n-1)) (checked for a single knot)
            v0_new, vn_new = new(t[0], 1), new(t[-1], 1)
            if len(knots) == 1:
                want = (v0 - 3.0 * m[0] / (t[1] - t[0])) if knots[0] == 0 else (vn + 3.0 * m[0] / (t[-1] - t[-2]))
                got = v0_new if knots[0] == 0 else vn_new
                tol = JUMP_RTOL * max(deriv_scale(new, 1), 1.0)
                if not float(np.abs(got - want).max()) <= tol:
                    fails.append(f"seed {seed} step {step}: end knot {knots[0]} changed the end velocity to "
                                 f"{got.tolist()}, documented {want.tolist()}")
            v0 = v0_new if knots[0] == 0 else v0
            vn = vn_new if knots[-1] == n else vn
        bad = _check_modification(cur, new, knots, m, method, t_now, v0, vn, criterion, window)
        fails += [f"seed {seed} step {step} ({engine}, {method}, knots {knots}, t_now {t_now}): {b}" for b in bad]
        cur = new
    return fails


# -- scenes and the second collision path (coal) ----------------------------------------------------------
def _coal_geometry(e) -> object:
    g = e.geometry
    if isinstance(g, fcl.Box):
        return coal.Box(*np.asarray(g.side, float))
    if isinstance(g, fcl.Sphere):
        return coal.Sphere(float(g.radius))
    if isinstance(g, fcl.Cylinder):
        return coal.Cylinder(float(g.radius), float(g.lz))
    if isinstance(g, fcl.Capsule):
        return coal.Capsule(float(g.radius), float(g.lz))
    hull = trimesh.convex.convex_hull(np.asarray(e.points, float))  # the element's hull vertices
    return _coal_convex(hull)


def _coal_convex(mesh: trimesh.Trimesh) -> object:
    verts = coal.StdVec_Vec3s()
    for v in np.asarray(mesh.vertices, float):
        verts.append(v)
    tris = coal.StdVec_Triangle()
    for a, b, c in np.asarray(mesh.faces):
        tris.append(coal.Triangle(int(a), int(b), int(c)))
    return coal.Convex(verts, tris)


class CoalRobot:
    """The robot's collision elements as coal shapes, placed with a separate pinocchio Data."""

    def __init__(self, robot: so.Robot) -> None:
        self.robot = robot
        self.data = robot.model.createData()
        self.shapes = [_coal_geometry(e) for e in robot.elements]
        self.req = coal.DistanceRequest()
        self.req.enable_signed_distance = True
        self.req.gjk_tolerance = 1e-9

    def clearance(self, q: np.ndarray, obstacles: list, t: float) -> float:
        pin.forwardKinematics(self.robot.model, self.data, q)
        best = math.inf
        for e, shape in zip(self.robot.elements, self.shapes):
            H = self.data.oMi[e.joint].homogeneous @ e.offset
            Te = coal.Transform3s(H[:3, :3].copy(), H[:3, 3].copy())
            for ob_shape, pose in obstacles:
                P = pose(t)
                res = coal.DistanceResult()
                d = coal.distance(shape, Te, ob_shape, coal.Transform3s(P[:3, :3].copy(), P[:3, 3].copy()),
                                  self.req, res)
                best = min(best, d)
        return best


_ROBOTS: dict = {}


def _robot(name: str):
    if name not in _ROBOTS:
        r = models.robot(name)
        _ROBOTS[name] = (r, CoalRobot(r))
    return _ROBOTS[name]


def _anchor(name: str) -> str:
    return "tool" if name == "planar4" else "link7"


def _random_obstacle(rng, centre: np.ndarray, t_hit: float, k: int, planar: bool):
    """A random primitive near ``centre`` [m]: the splineopt Obstacle and its coal twin with a pose function."""
    kind = str(rng.choice(["sphere", "box", "cylinder"]))
    R = np.eye(3)
    if kind != "sphere":
        axis = rng.normal(size=3)
        R = trimesh.transformations.rotation_matrix(rng.uniform(0, np.pi), axis)[:3, :3]
    moving = rng.random() < 0.3
    vel = rng.normal(0.0, 0.03, 3) if moving else np.zeros(3)  # [m/s]
    if planar:
        vel[2] = 0.0

    centre = np.array(centre, dtype=float)

    def pose(t, centre=centre, vel=vel, R=R):
        H = np.eye(4)
        H[:3, :3] = R
        H[:3, 3] = centre + vel * (t - t_hit)
        return H

    motion = dict(max_speed=float(np.linalg.norm(vel)) * (1 + 1e-9)) if moving else {}
    p = pose if moving else pose(t_hit)
    if kind == "sphere":
        r = float(rng.uniform(0.03, 0.08))
        return so.Obstacle.sphere(r, pose=p, name=f"o{k}", **motion), (coal.Sphere(r), pose), r
    if kind == "box":
        s = rng.uniform(0.04, 0.12, 3)
        return so.Obstacle.box(s, pose=p, name=f"o{k}", **motion), (coal.Box(*s), pose), float(s.max()) / 2
    r, h = float(rng.uniform(0.03, 0.07)), float(rng.uniform(0.05, 0.2))
    return so.Obstacle.cylinder(r, h, pose=p, name=f"o{k}", **motion), (coal.Cylinder(r, h), pose), r


def scene_case(seed: int, counts: dict) -> list[str]:
    """One random scene and avoid(); a CLEAR / MODIFIED answer is re-checked with coal."""
    rng = np.random.default_rng(seed)
    name = "planar4" if rng.random() < 0.8 else "arm7"
    robot, twin = _robot(name)
    n = int(rng.integers(6, 12))
    t = np.r_[0.0, np.cumsum(rng.uniform(0.6, 1.4, n))]
    span = robot.upper - robot.lower
    lo, hi = robot.lower + 0.1 * span, robot.upper - 0.1 * span
    q = np.empty((n + 1, robot.dof))
    q[0] = rng.uniform(robot.lower + 0.3 * span, robot.upper - 0.3 * span)
    for k in range(1, n + 1):
        q[k] = np.clip(q[k - 1] + rng.normal(0.0, 0.15, robot.dof), lo, hi)
    engine, method = [("bspline", "optimal"), ("cubic", "trig3"), ("cubic", "trig4"), ("cubic", "quintic"),
                      ("trig3", "local")][int(rng.choice(5, p=[0.5, 0.15, 0.1, 0.1, 0.15]))]
    traj = so.plan(t, q, engine=engine)
    t_now = 0.0 if rng.random() < 0.5 else float(rng.uniform(t[0], t[n // 2]))
    t_hit = float(rng.uniform(t_now + 0.5, t[-1] - 0.5))
    q_hit = np.clip(traj(t_hit), robot.lower, robot.upper)
    p_hit = robot.fk(q_hit)[_anchor(name)][:3, 3]
    v_hit = robot.point_jacobian(q_hit, _anchor(name), np.zeros(3)) @ traj(t_hit, 1)
    v_hit = v_hit / max(float(np.linalg.norm(v_hit)), 1e-12)
    planar = name == "planar4"
    obstacles, twins = [], []
    q_ends = [np.clip(traj(t_now), robot.lower, robot.upper), q[-1]]
    for k in range(int(rng.integers(1, 4))):
        for _attempt in range(20):
            d = rng.normal(size=3)
            if planar:
                d[2] = 0.0
            d /= np.linalg.norm(d)
            if k == 0:  # across the anchor's path at t_hit, its surface within -3 .. +1 cm of the anchor
                d = d - (d @ v_hit) * v_hit
                d *= 1.0 if d @ p_hit >= 0.0 else -1.0  # outwards, away from the base: not on the link
                d /= np.linalg.norm(d)
                ob, tw, size = _random_obstacle(rng, p_hit, t_hit, k, planar)
                centre = p_hit + d * (size + rng.uniform(-0.03, 0.01))
            else:  # anywhere in reach
                centre = d * rng.uniform(0.3, 1.4) + (0.0 if planar else np.array([0.0, 0.0, 0.4]))
            ob, tw, _ = _random_obstacle(rng, centre, t_hit, k, planar)
            # mostly keep the fixed ends clear (START/GOAL_IN_COLLISION are exercised in test_bad_input.py)
            if _attempt == 19 or min(so.clearance(robot, so.Scene([ob]), qe, t=te)
                                      for qe, te in zip(q_ends, (t_now, t[-1]))) > 0.05:
                break
        obstacles.append(ob)
        twins.append(tw)
    margin = float(rng.uniform(0.0, 0.03))
    kw = dict(method=method, t_now=t_now, margin=margin)
    if engine == "bspline":
        kw.update(criterion=str(rng.choice(so.CRITERIA)), window=int(rng.integers(1, 4)))
    res = so.avoid(traj, robot, so.Scene(obstacles), time_budget=TIME_BUDGET, **kw)
    counts["scenes"] += 1
    counts["statuses"][res.status.value] = counts["statuses"].get(res.status.value, 0) + 1
    counts.setdefault("robots", {}).setdefault(name, 0)
    counts["robots"][name] += 1
    fails = []
    tag = f"scene seed {seed} ({name}, {engine}/{method}, t_now {t_now:.4g}, margin {margin:.4g})"
    out = res.trajectory
    if res.status is so.Status.CLEAR and out is not traj:
        fails.append(f"{tag}: CLEAR returned another trajectory")
    past = np.linspace(t[0], t_now, 50)[:-1] if t_now > t[0] else np.zeros(0)
    if past.size and not np.array_equal(out(past), traj(past)):
        fails.append(f"{tag}: {res.status.value} changed the trajectory before t_now")
    if not res.ok:
        return fails
    if not res.certified:
        fails.append(f"{tag}: {res.status.value} without a certificate")
    samples = 10 * max(res.report.samples if res.report is not None else 0, 100)
    ts = np.unique(np.r_[np.linspace(t_now, t[-1], samples), t[t >= t_now]])
    qs = out(ts)
    worst, t_worst = math.inf, math.nan
    for s, qq in zip(ts, qs):
        d = twin.clearance(qq, twins, float(s))
        if d < worst:
            worst, t_worst = d, float(s)
    counts["verified_samples"] += int(ts.size)
    counts["min_excess"] = min(counts.get("min_excess", math.inf), worst - margin)
    if not worst >= margin - COAL_TOL:
        fails.append(f"{tag}: {res.status.value} but coal finds clearance {worst:.6g} m < margin {margin:.4g} m "
                     f"at t = {t_worst:.6g} s")
    return fails


# -- the run ----------------------------------------------------------------------------------------------
def _write(counts: dict, failures: list[str]) -> None:
    target = os.environ.get("SPLINEOPT_SELFCHECK_OUT")
    if not target:
        return
    path = Path(target) if target not in ("1", "true", "yes") else (
        Path(__file__).resolve().parent.parent / "benchmarks" / "results" / "selfcheck.json")
    path.parent.mkdir(parents=True, exist_ok=True)
    data = dict(counts, failures=failures, n=N, n_scenes=N_SCENES, base_seed=BASE_SEED)
    path.write_text(json.dumps(data, indent=2, default=float) + "\n")


@pytest.fixture(scope="module")
def report():
    counts = dict(plans=0, modifications=0, refused=0, scenes=0, statuses={}, verified_samples=0)
    yield counts
    counts["failures"] = len(counts.get("failure_list", []))
    failures = counts.pop("failure_list", [])
    print(f"\nselfcheck: {counts['plans']} trajectories, {counts['modifications']} modifications checked "
          f"({counts['refused']} refused as documented), {counts['scenes']} scenes {counts['statuses']}, "
          f"{counts['verified_samples']} coal-verified samples; {len(failures)} failures")
    _write(counts, failures)


def test_random_trajectories_and_modifications(report):
    t0 = time.perf_counter()
    fails = []
    for c in range(N):
        fails += trajectory_case(BASE_SEED + c, report)
    report.setdefault("failure_list", []).extend(fails)
    report["trajectory_seconds"] = time.perf_counter() - t0
    assert not fails, "\n".join(fails[:20])


def test_random_scenes_avoid_rechecked_with_coal(report):
    t0 = time.perf_counter()
    fails = []
    for c in range(N_SCENES):
        fails += scene_case(BASE_SEED + 10_000_000 + c, report)
    report.setdefault("failure_list", []).extend(fails)
    report["scene_seconds"] = time.perf_counter() - t0
    assert not fails, "\n".join(fails[:20])
