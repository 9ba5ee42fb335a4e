"""Collision avoidance on a declared scene suite: splineopt's local ``Planner.avoid`` side by side with three
global peers.

The suite (:func:`make_suite`) is a list of seeded scenes, each reproducible from ``(seed, index)`` alone:

* robot: the 7-joint arm (``arm7``, convex links) for 60 % of the scenes, the planar arm (``planar4``) for
  the rest;
* trajectory: the bspline engine through 10-20 knots over 8-12 s (intervals jittered by +-30 %), smooth
  random waypoints (a few low-frequency sinusoids per joint about the middle of the joint range), zero end
  velocities; the dense-sampled trajectory stays inside the joint limits;
* obstacle: one sphere or box, static or moving at constant velocity (a pose callable with its declared
  ``max_speed`` [m/s]); it is placed from forward kinematics at a random time ``t_hit`` against the origin of
  a distal link, along a random direction orthogonal to that point's velocity (in the plane for the planar
  arm), so that the clearance at ``t_hit`` is ``margin - depth`` with ``depth`` "a little" (5-15 mm inside
  the margin) or "a lot" (30-60 mm); the four combinations static / moving x little / a lot cycle;
* ``t_now`` random in the first quarter; ``t_hit`` at least 1 s after ``t_now`` and 1 s before the end;
  a scene is redrawn (same random stream) unless the robot keeps the margin on [t_0, t_now] and near the
  goal, and the deepest cut on [t_now, t_n] is at most 25 mm deeper than declared.

Each scene runs through these methods in this process:

(a) **splineopt** -- a new :class:`splineopt.Planner` per scene, ``planner.avoid(traj, t_now=...)`` timed
    (cold: the first call; warm: the same call again on the same planner); success = ``certified``; and the
    real-time **event**: a planner without obstacles prepared on the trajectory (``planner.prepare(traj)``,
    not timed in the latency), ``add_obstacle``, then ``avoid()`` timed (its ``timings["check"]`` is the
    certified sweep of [t_now, t_n] against the one new obstacle);
(b) **global recompute** -- the knots splineopt moved, moved by the same displacements, every other knot at
    its planned position; ``scipy.interpolate.make_interp_spline(k=3)`` clamped (zero end velocities)
    through all knots, then a full :func:`splineopt.check` on [t_now, t_n]; both timed; success =
    certified.  (It also changes the already executed part [t_0, t_now]: reported as ``dev_past``.)
(c) **global re-optimisation** (TrajOpt / Drake kinematic trajectory optimisation style) -- every B-spline
    control point (same knot vector as splineopt's bspline engine) is a casadi ``Opti`` variable except those
    whose support starts before t_now and the last two (end position and velocity); IPOPT minimises
    ||d - d0||^2 subject to the clearance linearised at witness samples every ``WITNESS_STEP`` s on
    [t_now, t_n] (distance and normal from :func:`splineopt.distances`, point Jacobians from the robot; the
    pairs within ``margin + ACTIVATION`` get a half-space constraint asking for ``margin + BUFFER``, the
    planner's defaults), joint position limits on the control points (sufficient by the convex hull
    property) and a box trust region; an outer SQP loop re-linearises at the new solution (adding the
    conflict times the check found) for up to ``SQP_ROUNDS`` rounds; success = the spline is certified by
    :func:`splineopt.check` on [t_now, t_n].
(d) **Drake** (only with pydrake, the ``[drake]`` extra; otherwise skipped with a printed note) --
    ``KinematicTrajectoryOptimization`` on the same B-spline basis and free set as (c), SNOPT,
    ``MinimumDistanceLowerBoundConstraint`` (margin + ``BUFFER``) at 100 sample times on [t_now, t_n], a
    moving obstacle where it is at each sample time (:mod:`drake_peer` has the details); latency = the
    ``Solve`` call alone (building plant, scene graph and program and the certifying check are reported
    apart); a per-scene cap on the solve (``drake_peer.TIME_CAP``); success = certified as for (c) and the
    solve within the cap.

Figures per method and robot: success rate, latency median / p95 / max (splineopt: event and cold), the
phase split of avoid() (``AvoidResult.timings``: check, linearise, qp, modify, recheck; event and cold), the
largest deviation from the original outside splineopt's changed span (dense samples on [t_0, t_n]) and on
[t_0, t_now], peak |v|, |a|, |jerk| on [t_now, t_n] against the original (ratio), and the mean displacement
of the knots that moved.  Targets (:func:`targets`, printed PASS / MISS), 7-joint arm: event median <= 2 ms,
event p95 <= 10 ms, cold median <= 10 ms, success >= 97 % and >= the global optimiser's, global
re-optimisation median / event median >= 50x, Drake median / event median >= 25x, the event's certified
sweep against the new obstacle <= 0.5 ms median, ``prepare()`` <= 20 ms per 100 knots; planar arm: the same
latency targets and success >= 96 %.

Usage::

    python benchmarks/avoid_suite.py [--quick] [--scenes N] [--seed S] [--out DIR] [--no-drake]
                                     [--workers N | --scheduler ADDRESS]

``--workers N`` runs the scenes on a Dask ``LocalCluster`` of N processes (loopback only), ``--scheduler
tcp://host:8786`` on an existing Dask cluster (:mod:`splineopt.distributed`); the statuses and figures are
those of the sequential run, timings aside (each worker process is warmed up by its own first scene).

Writes ``avoid_suite.json`` (every scene's parameters and per-method results) and ``avoid_suite.md`` into
``benchmarks/results/`` (git-ignored) and prints the markdown tables.
"""

from __future__ import annotations

import argparse
import inspect
import json
import logging
import math
import os
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import casadi
import numpy as np
from scipy.interpolate import BSpline, make_interp_spline

import splineopt as so
from splineopt import Obstacle, Planner, Scene, check, clearance, distances, models, plan
from splineopt.geometry.motion import ConstantVelocity

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _bench  # noqa: E402  (the benchmarks' shared helper, next to this script)
import drake_peer  # noqa: E402  (the Drake peer; pydrake is the optional [drake] extra)

logger = logging.getLogger("avoid_suite")

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

#: required clearance [m] for every method
MARGIN = 0.02
#: scenes index % 5 in these slots use the 7-joint arm (60 %), the others the planar arm
ARM7_SLOTS = (0, 2, 4)
DEFAULT_SCENES = 60
QUICK_SCENES = 10
DEFAULT_SEED = 2024
#: depth classes [m] inside the margin at t_hit: uniform in these ranges
DEPTHS = {"little": (0.005, 0.015), "lot": (0.030, 0.060)}
#: the four scene kinds, cycled per robot
KINDS = (("static", "little"), ("static", "lot"), ("moving", "little"), ("moving", "lot"))
#: link frames an obstacle is placed against
ANCHORS = {"arm7": ("link5", "link6", "link7"), "planar4": ("link3", "link4", "tool")}
#: fraction of each joint's half range the random motion may use
MOTION_SHARE = {"arm7": 0.45, "planar4": 0.55}
#: distance [rad] the dense-sampled trajectory keeps from the joint limits
LIMIT_GAP = 0.05
#: grid step [s] of the dense samples (deviation, peaks, scene validation)
DENSE_STEP = 5e-3
#: extra clearance [m] the robot keeps at t_now and on the last second (so start / goal are not in conflict)
END_GAP = 0.01
#: a scene's deepest cut may exceed its declared depth by this much [m]
EXTRA_DEPTH = 0.025
#: moving obstacles: speed range [m/s]
SPEEDS = (0.02, 0.08)
MAX_DRAWS = 200

# -- the global re-optimisation --------------------------------------------------------------------------
#: witness sample step [s] of the linearised clearance constraints
WITNESS_STEP = 0.02
#: pairs within margin + ACTIVATION [m] get a constraint (the planner's default)
ACTIVATION = 0.05
#: the linearised constraints ask for margin + BUFFER [m] (the planner's default, read from it)
BUFFER = inspect.signature(Planner).parameters["buffer"].default
#: box trust region on the change of a control point per SQP round [rad]
TRUST_REGION = 0.6
SQP_ROUNDS = 5
IPOPT_OPTIONS = {"print_time": False, "record_time": True, "ipopt.print_level": 0, "ipopt.sb": "yes",
                 "ipopt.max_iter": 500}

METHODS = ("splineopt", "recompute", "global_opt", "drake")
#: Drake's MinimumDistanceLowerBoundConstraint asks for margin + BUFFER, as the casadi peer's rows do
DRAKE_BOUND = MARGIN + BUFFER

# -- targets (issue 11, "Real time") ---------------------------------------------------------------------
#: the planar arm keeps its success rate, the earlier 96 %: that figure is 23 of 24 scenes (95.8 %) rounded, so
#: the rate is compared as a rounded percentage (>= 95.5 %)
PLANAR_SUCCESS = 0.955
#: the 7-joint arm's success rate target
ARM7_SUCCESS = 0.97
#: idle time [s] before the obstacle's arrival in the idle variant of the event (reported, not a target)
IDLE_S = 0.01
#: prepare() per 100 knots [ms]
PREPARE_MS_PER_100_KNOTS = 20.0


def default_methods() -> tuple[str, ...]:
    """Every method whose dependencies are installed (Drake only with pydrake)."""
    return METHODS if drake_peer.available() else tuple(m for m in METHODS if m != "drake")

# -- the dense variant -------------------------------------------------------------------------------------
#: knot spacings [s] of the dense variant: each scene's trajectory re-planned through its own curve
DENSE_SPACINGS = (0.1, 0.05, 0.02)
#: dense targets: success within this many points of the sparse suite, median within this factor of it
DENSE_SUCCESS_POINTS = 3.0
DENSE_MEDIAN_FACTOR = 3.0


# ============================================================================================================
# scenes
# ============================================================================================================
@dataclass
class SceneSpec:
    """One declared scene (every number needed to rebuild it; angles [rad], lengths [m], times [s])."""

    index: int
    seed: int
    robot: str
    motion: str  # "static" | "moving"
    depth_class: str  # "little" | "lot"
    times: list[float]
    waypoints: list[list[float]]
    t_now: float
    t_hit: float
    anchor: str
    direction: list[float]
    shape: str  # "sphere" | "box"
    size: list[float]  # sphere: [radius]; box: edge lengths
    rotation: list[list[float]]
    depth: float  # inside the margin at t_hit: clearance(t_hit) = MARGIN - depth
    centre: list[float]  # at t_hit
    velocity: list[float]  # obstacle velocity [m/s] (zeros when static)
    max_speed: float
    draws: int  # how many draws the scene took
    min_clearance_dense: float = math.nan  # deepest point of the original on [t_now, t_n], DENSE_STEP grid
    min_clearance_time: float = math.nan


@dataclass
class Built:
    spec: SceneSpec
    robot: so.Robot
    traj: so.Trajectory
    scene: Scene


_ROBOTS: dict[str, so.Robot] = {}


def get_robot(name: str) -> so.Robot:
    if name not in _ROBOTS:
        _ROBOTS[name] = models.robot(name)
    return _ROBOTS[name]


def _pose(R: np.ndarray, c: np.ndarray) -> np.ndarray:
    H = np.eye(4)
    H[:3, :3] = R
    H[:3, 3] = c
    return H


#: moving obstacles as plain pose functions (``--pose-functions``) instead of declared
#: :class:`~splineopt.geometry.motion.ConstantVelocity` motions: the same poses, bit for bit, asked from Python
#: at every sample
POSE_FUNCTIONS = False


def make_obstacle(spec: SceneSpec) -> Obstacle:
    """The scene's obstacle: at ``spec.centre`` at ``t_hit``, moving with ``spec.velocity`` if moving (a
    declared constant-velocity motion, or with :data:`POSE_FUNCTIONS` a closure giving the same poses)."""
    R = np.array(spec.rotation)
    c0 = np.array(spec.centre)
    v = np.array(spec.velocity)
    if spec.motion == "moving":
        t_hit = spec.t_hit
        if POSE_FUNCTIONS:
            def pose(t: float) -> np.ndarray:
                return _pose(R, c0 + v * (t - t_hit))
        else:
            pose = ConstantVelocity(_pose(R, c0), v, t0=t_hit)

        motion: dict[str, Any] = {"pose": pose, "max_speed": spec.max_speed}
    else:
        motion = {"pose": _pose(R, c0)}
    if spec.shape == "sphere":
        return Obstacle.sphere(spec.size[0], name="obstacle", **motion)
    return Obstacle.box(spec.size, name="obstacle", **motion)


def _random_rotation(rng: np.random.Generator, planar: bool) -> np.ndarray:
    if planar:  # about z only: the box keeps faces parallel to the plane of motion
        a = rng.uniform(-math.pi, math.pi)
        c, s = math.cos(a), math.sin(a)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    Q, Rr = np.linalg.qr(rng.standard_normal((3, 3)))
    Q = Q * np.sign(np.diag(Rr))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


def _random_trajectory(rng: np.random.Generator, robot: so.Robot, name: str):
    """Knot times and waypoints of a smooth random motion inside the joint limits (or None)."""
    n_knots = int(rng.integers(10, 21))
    duration = rng.uniform(8.0, 12.0)
    h = rng.uniform(0.7, 1.3, n_knots - 1)
    times = np.concatenate([[0.0], np.cumsum(h / h.sum() * duration)])
    times[-1] = round(duration, 6)
    lo, hi = robot.lower, robot.upper
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    amp = MOTION_SHARE[name] * half
    q = np.empty((n_knots, robot.dof))
    for j in range(robot.dof):
        w = rng.uniform(0.15, 0.6, 3) * 2 * math.pi / duration * 4  # 0.6 .. 2.4 periods over the run
        ph = rng.uniform(0, 2 * math.pi, 3)
        a = rng.dirichlet(np.ones(3)) * amp[j] * rng.uniform(0.4, 1.0)
        wave = (a[:, None] * np.sin(w[:, None] * times + ph[:, None])).sum(axis=0)
        q[:, j] = mid[j] + rng.uniform(-0.3, 0.3) * half[j] + wave
    traj = plan(times, q, engine="bspline")
    ts = np.arange(0.0, times[-1], DENSE_STEP)
    qs = traj(ts)
    if np.any(qs < lo + LIMIT_GAP) or np.any(qs > hi - LIMIT_GAP):
        return None
    return times, q, traj


def _place(robot: so.Robot, q: np.ndarray, t: float, p: np.ndarray, n: np.ndarray, shape: str,
           size: np.ndarray, R: np.ndarray, target: float) -> np.ndarray | None:
    """Centre c = p + s n with clearance(q) = target (bisection on s), or None."""
    ob = (Obstacle.sphere(size[0], pose=_pose(R, p), name="probe") if shape == "sphere"
          else Obstacle.box(size, pose=_pose(R, p), name="probe"))
    sc = Scene([ob])

    def f(s: float) -> float:
        sc.set_pose("probe", _pose(R, p + s * n))
        return clearance(robot, sc, q, t=t) - target

    lo, hi = 0.0, 0.1
    if f(lo) >= 0.0:
        return None
    while f(hi) < 0.0:
        lo, hi = hi, 2.0 * hi
        if hi > 10.0:
            return None
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        if f(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return p + hi * n


def make_scene(index: int, seed: int = DEFAULT_SEED, *, robot: str | None = None, kind: tuple | None = None,
               shapes: tuple[str, ...] = ("sphere", "box")) -> SceneSpec:
    """Scene ``index`` of the suite with ``seed`` (deterministic: depends on (seed, index) only)."""
    rng = np.random.default_rng([seed, index])
    name = robot or _robot_of(index)
    if kind is None:
        # the k-th scene of this robot takes the k-th kind in the cycle
        same = sum(1 for i in range(index) if _robot_of(i) == name) if robot is None else index
        kind = KINDS[same % len(KINDS)]
    motion, depth_class = kind
    rob = get_robot(name)
    planar = name == "planar4"
    for draw in range(1, MAX_DRAWS + 1):
        made = _random_trajectory(rng, rob, name)
        if made is None:
            continue
        times, q, traj = made
        tn = float(times[-1])
        t_now = rng.uniform(0.0, 0.25 * tn)
        if t_now + 2.0 > tn - 1.0:
            continue
        t_hit = rng.uniform(t_now + 1.0, tn - 1.0)
        anchor = ANCHORS[name][int(rng.integers(len(ANCHORS[name])))]
        qh = traj(t_hit)
        p = rob.fk(qh)[anchor][:3, 3]
        vel = rob.point_jacobian(qh, anchor, np.zeros(3), frame="world") @ traj(t_hit, 1)
        d = rng.standard_normal(3)
        if planar:
            d[2] = 0.0
            vel = vel.copy()
            vel[2] = 0.0
        vv = float(vel @ vel)
        if vv > 1e-12:
            d = d - (d @ vel) / vv * vel
        if np.linalg.norm(d) < 1e-6:
            continue
        n = d / np.linalg.norm(d)
        shape = shapes[int(rng.integers(len(shapes)))]
        size = (np.array([rng.uniform(0.04, 0.10)]) if shape == "sphere"
                else rng.uniform(0.06, 0.16, 3) if not planar else np.array([*rng.uniform(0.06, 0.16, 2), 0.3]))
        R = _random_rotation(rng, planar)
        depth = rng.uniform(*DEPTHS[depth_class])
        if motion == "moving":
            u = rng.standard_normal(3)
            if planar:
                u[2] = 0.0
            v = u / np.linalg.norm(u) * rng.uniform(*SPEEDS)
        else:
            v = np.zeros(3)
        centre = _place(rob, qh, t_hit, p, n, shape, size, R, MARGIN - depth)
        if centre is None:
            continue
        spec = SceneSpec(index, seed, name, motion, depth_class, times.tolist(), q.tolist(), float(t_now),
                         float(t_hit), anchor, n.tolist(), shape, size.tolist(), R.tolist(), float(depth),
                         centre.tolist(), v.tolist(), float(np.linalg.norm(v)), draw)
        if _validate(spec, rob, traj):
            return spec
    raise RuntimeError(f"scene {index}: no valid draw in {MAX_DRAWS}")


def _robot_of(index: int) -> str:
    """Scenes 0, 2, 4 of every five use the 7-joint arm, 1 and 3 the planar arm."""
    return "arm7" if index % 5 in ARM7_SLOTS else "planar4"


def _validate(spec: SceneSpec, robot: so.Robot, traj: so.Trajectory) -> bool:
    """Keep the margin (+ END_GAP) on [t_0, t_now] and on the last second; the deepest cut on [t_now, t_n]
    is at most EXTRA_DEPTH deeper than declared.  Stores the deepest cut in ``spec``."""
    sc = Scene([make_obstacle(spec)])
    tn = float(traj.times[-1])
    ts = np.append(np.arange(0.0, tn, 2 * DENSE_STEP), tn)
    qs = traj(ts)
    d = np.array([clearance(robot, sc, q, t=float(t)) for t, q in zip(ts, qs)])
    past = ts <= spec.t_now
    end = ts >= tn - 1.0
    if d[past].min() < MARGIN + END_GAP or d[end].min() < MARGIN + END_GAP:
        return False
    live = ~past
    k = int(np.argmin(np.where(live, d, np.inf)))
    if d[k] < MARGIN - spec.depth - EXTRA_DEPTH:
        return False
    spec.min_clearance_dense, spec.min_clearance_time = float(d[k]), float(ts[k])
    return True


def make_suite(n_scenes: int = DEFAULT_SCENES, seed: int = DEFAULT_SEED, **kw: Any) -> list[SceneSpec]:
    """The declared suite: scenes 0 .. n_scenes-1 of ``seed``."""
    return [make_scene(i, seed, **kw) for i in range(n_scenes)]


def build(spec: SceneSpec, spacing: float | None = None) -> Built:
    """The scene's robot, trajectory and obstacle; with ``spacing`` [s] the trajectory is the dense variant
    (:func:`densify`)."""
    rob = get_robot(spec.robot)
    traj = plan(spec.times, spec.waypoints, engine="bspline")
    if spacing is not None:
        traj = densify(traj, spacing)
    return Built(spec, rob, traj, Scene([make_obstacle(spec)]))


def densify(traj: so.Trajectory, spacing: float) -> so.Trajectory:
    """The same curve re-planned (bspline) through its own values at knots ``spacing`` [s] apart (the last
    interval adjusted), with its own end velocities: the trajectory another planner would hand over."""
    t0, tn = float(traj.times[0]), float(traj.times[-1])
    n = max(int(round((tn - t0) / spacing)), 2)
    ts = np.linspace(t0, tn, n + 1)
    return plan(ts, traj(ts), engine="bspline", v0=traj(t0, 1), vn=traj(tn, 1))


# ============================================================================================================
# a scipy BSpline in check()'s trajectory protocol
# ============================================================================================================
class SplineTrajectory:
    """A scipy :class:`~scipy.interpolate.BSpline` (cubic, vector valued) wrapped for :func:`splineopt.check`.

    ``speed_bound(t0, t1)`` is guaranteed: the derivative is a quadratic B-spline whose value lies in the
    convex hull of the control points active on the interval, so their largest |c_j| bounds |q'_j|.
    ``knots_affecting`` returns every knot (a global rebuild changes everything).
    """

    def __init__(self, spline: BSpline, times: np.ndarray) -> None:
        self.spline = spline
        self.times = np.asarray(times, float)
        self.dof = int(np.asarray(spline.c).shape[1])
        self.duration = float(self.times[-1] - self.times[0])
        self._d = spline.derivative(1)
        self._dt = np.asarray(self._d.t)
        self._dc = np.abs(np.asarray(self._d.c))
        self._derivs = {0: spline, 1: self._d}

    def __call__(self, t: Any, nu: int = 0) -> np.ndarray:
        s = self._derivs.get(nu)
        if s is None:
            s = self._derivs[nu] = self.spline.derivative(nu)
        return np.asarray(s(t))

    def speed_bound(self, t0: float, t1: float) -> np.ndarray:
        a, b = (t0, t1) if t0 <= t1 else (t1, t0)
        k = 2
        tt = self._dt
        last = tt.size - k - 2
        ia = min(max(int(np.searchsorted(tt, a, side="right")) - 1, k), last)
        ib = min(max(int(np.searchsorted(tt, b, side="right")) - 1, k), last)
        return self._dc[ia - k: ib + 1].max(axis=0)

    def knots_affecting(self, t0: float, t1: float) -> np.ndarray:
        return np.arange(self.times.size)


# ============================================================================================================
# the methods
# ============================================================================================================
def dense_grid(t0: float, t1: float) -> np.ndarray:
    n = max(int(math.ceil((t1 - t0) / DENSE_STEP)), 1)
    return np.linspace(t0, t1, n + 1)


def quality(orig: Any, new: Any, spec: SceneSpec, span: tuple[float, float] | None) -> dict[str, float]:
    """Deviation and smoothness figures of ``new`` against ``orig`` on dense samples."""
    times = np.asarray(orig.times)
    t0, tn = float(times[0]), float(times[-1])
    ts = dense_grid(t0, tn)
    dq = np.abs(new(ts) - orig(ts))
    past = ts <= spec.t_now
    outside = np.ones(ts.size, bool) if span is None else (ts <= span[0]) | (ts >= span[1])
    live = ~past
    out = {"dev_outside_rad": float(dq[outside].max()) if outside.any() else 0.0,
           "dev_past_rad": float(dq[past].max()) if past.any() else 0.0,
           "dev_max_rad": float(dq.max()),
           "jump_v_t_now": float(np.abs(new(spec.t_now, 1) - orig(spec.t_now, 1)).max())}
    for nu, key in ((1, "v"), (2, "a"), (3, "j")):
        po = float(np.abs(orig(ts[live], nu)).max())
        pn = float(np.abs(new(ts[live], nu)).max())
        out[f"peak_{key}_ratio"] = pn / po if po > 0 else math.inf
    kt = times[1:-1]
    kt = kt[kt > spec.t_now]
    disp = np.linalg.norm(new(kt) - orig(kt), axis=1) if kt.size else np.zeros(0)
    moved = disp[disp > 1e-9]
    out["mean_disp_rad"] = float(moved.mean()) if moved.size else 0.0
    out["knots_moved"] = int(moved.size)
    return out


def run_splineopt(b: Built) -> tuple[dict[str, Any], so.AvoidResult]:
    """(a): a new Planner, avoid() timed cold and warm."""
    spec = b.spec
    planner = Planner(b.robot, b.scene, margin=MARGIN)
    c = time.process_time()
    t = time.perf_counter()
    res = planner.avoid(b.traj, t_now=spec.t_now)
    cold = time.perf_counter() - t
    cold_cpu = time.process_time() - c
    t = time.perf_counter()
    res2 = planner.avoid(b.traj, t_now=spec.t_now)
    warm = time.perf_counter() - t
    rec: dict[str, Any] = {
        "success": bool(res.certified), "status": res.status.name, "reason": res.reason,
        "latency_s": cold, "latency_cpu_s": cold_cpu, "latency_warm_s": warm,
        "warm_same_status": res2.status is res.status,
        "timings_s": dict(res.timings), "timings_warm_s": dict(res2.timings), "iterations": res.iterations,
        "modified_knots": list(res.modified_knots), "displacements_rad": np.asarray(res.displacements).tolist(),
        "changed_span_s": None if res.changed_span is None else list(res.changed_span),
        "min_clearance_m": res.min_clearance,
        "check_samples": None if res.report is None else res.report.samples,
    }
    # the real-time event: a planner prepared on the trajectory (self-collision certificate kept), then the
    # obstacle appears (add_obstacle) and avoid() answers
    ev = Planner(b.robot, Scene([]), margin=MARGIN)
    t = time.perf_counter()
    prep = ev.prepare(b.traj, t_now=spec.t_now)
    rec["prepare_s"] = time.perf_counter() - t
    # its parts: the correction weights, the swept spheres, the rest (the self pairs' certificate, the QP set-up)
    rec["prepare_parts_s"] = {"corrections": prep["corrections_s"], "swept": prep["swept_s"],
                              "rest": prep["compute_time"] - prep["corrections_s"] - prep["swept_s"]}
    rec["knots"] = int(len(b.traj.times))
    # the target is 20 ms per 100 knots: a trajectory of fewer knots is counted as 100 (its fixed cost is not
    # scaled up); the plain linear scaling is kept too
    rec["prepare_ms_per_100_knots"] = 1e3 * rec["prepare_s"] * 100.0 / max(rec["knots"], 100)
    rec["prepare_ms_per_100_knots_linear"] = 1e3 * rec["prepare_s"] * 100.0 / rec["knots"]
    # a new obstacle object, as a sensor would give: nothing the cold run kept on its obstacle is reused
    obstacle = make_obstacle(spec)
    t = time.perf_counter()
    ev.add_obstacle(obstacle)  # the scene change: builds the new scene's distance engine and arrays
    rec["add_obstacle_s"] = time.perf_counter() - t
    t = time.perf_counter()
    res_ev = ev.avoid(b.traj, t_now=spec.t_now)
    rec["event_latency_s"] = time.perf_counter() - t
    # from the obstacle's arrival to the answer: the scene change and the event
    rec["appear_to_answer_s"] = rec["add_obstacle_s"] + rec["event_latency_s"]
    rec["event_success"] = bool(res_ev.certified)
    rec["event_status"] = res_ev.status.name
    rec["event_first_check_s"] = res_ev.timings["check"]
    rec["event_timings_s"] = dict(res_ev.timings)
    # the same event after the planner sat idle (IDLE_S [s] of sleep between prepare() and the obstacle's
    # arrival, as in a control loop, where prepare() ran long before): not a target, the machine's cold state
    idle = Planner(b.robot, Scene([]), margin=MARGIN)
    idle.prepare(b.traj, t_now=spec.t_now)
    obstacle = make_obstacle(spec)
    time.sleep(IDLE_S)
    idle.add_obstacle(obstacle)
    t = time.perf_counter()
    res_idle = idle.avoid(b.traj, t_now=spec.t_now)
    rec["idle_event_latency_s"] = time.perf_counter() - t
    rec["idle_event_same_status"] = res_idle.status is res_ev.status
    rec.update(quality(b.traj, res.trajectory, spec, res.changed_span))
    return rec, res


def run_recompute(b: Built, res: so.AvoidResult) -> tuple[dict[str, Any], SplineTrajectory | None]:
    """(b): the same knots moved by the same displacements, a scipy rebuild through all knots, a check."""
    spec = b.spec
    times = np.asarray(b.traj.times)
    tn = float(times[-1])
    q = np.array(spec.waypoints)
    knots = list(res.modified_knots)
    if knots:
        q[knots] += np.asarray(res.displacements)
    zero = np.zeros(b.traj.dof)
    c = time.process_time()
    t = time.perf_counter()
    spl = make_interp_spline(times, q, k=3, bc_type=([(1, zero)], [(1, zero)]))
    tr = SplineTrajectory(spl, times)
    t_build = time.perf_counter() - t
    t = time.perf_counter()
    rep = check(tr, b.robot, b.scene, margin=MARGIN, t_span=(spec.t_now, tn))
    t_check = time.perf_counter() - t
    cpu = time.process_time() - c
    rec: dict[str, Any] = {"success": bool(rep.certified), "latency_s": t_build + t_check, "latency_cpu_s": cpu,
                           "build_s": t_build,
                           "check_s": t_check, "min_clearance_m": rep.min_clearance, "reason": rep.reason}
    rec.update(quality(b.traj, tr, spec, res.changed_span))
    return rec, tr


def _witness_rows(b: Built, spl: BSpline, ts: np.ndarray, free: np.ndarray, d_fixed_part: np.ndarray):
    """Linearised clearance rows A x >= lb in x = vec(D[free]) (row-major, control point by joint)."""
    rob, dof = b.robot, b.traj.dof
    Bm = BSpline.design_matrix(ts, spl.t, 3).toarray()  # (S, n+3)
    qs = Bm @ np.asarray(spl.c)
    fixed_q = Bm[:, ~free] @ d_fixed_part  # the fixed control points' share of q(s)
    Bf = Bm[:, free]
    rows, lbs = [], []
    for i, s in enumerate(ts):
        qi = np.clip(qs[i], rob.lower, rob.upper)
        for p in distances(rob, b.scene, qi, t=float(s)):
            if p.distance >= MARGIN + ACTIVATION:
                continue
            if not (np.all(np.isfinite(p.normal)) and np.all(np.isfinite(p.point_robot))):
                continue
            J = rob.point_jacobian(qi, p.link, p.point_robot, frame="world")
            g = J.T @ p.normal  # (dof,)
            rows.append(np.outer(Bf[i], g).ravel())
            # d + gᵀ (q(x) - q_i) >= margin + buffer, q(x) = Bf x + fixed_q
            lbs.append(MARGIN + BUFFER - p.distance + g @ qs[i] - g @ fixed_q[i])
    if not rows:
        return np.zeros((0, int(free.sum()) * dof)), np.zeros(0)
    return np.array(rows), np.array(lbs)


def run_global_opt(b: Built, horizon: float | None = None) -> tuple[dict[str, Any], SplineTrajectory | None]:
    """(c): every free control point a casadi variable, IPOPT, an outer SQP loop, a full check per round.

    With ``horizon`` [s] (long trajectories: the receding-horizon form a global optimiser is run in) only the
    control points whose support lies in [t_now, t_now + horizon] are free and the witnesses cover that
    window; success is still the certified check of the whole [t_now, t_n]."""
    spec = b.spec
    traj, rob = b.traj, b.robot
    dof = traj.dof
    tk = np.asarray(traj.knot_vector)
    d0 = np.array(traj.control_points)
    nc = d0.shape[0]
    times = np.asarray(traj.times)
    tn = float(times[-1])
    free = tk[:nc] >= spec.t_now  # support [tk_r, tk_{r+4}] starts at or after t_now
    free[-2:] = False  # end position and velocity
    t_win = tn if horizon is None else min(tn, spec.t_now + horizon)
    if horizon is not None:
        free &= tk[4 : nc + 4] <= t_win
    nf = int(free.sum())
    x0 = d0[free].ravel()
    lo = np.minimum(np.tile(rob.lower, nf), x0)
    hi = np.maximum(np.tile(rob.upper, nf), x0)
    d_fixed = d0[~free]
    grid = np.append(np.arange(spec.t_now, t_win, WITNESS_STEP), t_win)
    extra: list[float] = []
    x = x0.copy()
    timing = {"linearise": 0.0, "solve": 0.0, "ipopt": 0.0, "build": 0.0, "check": 0.0}
    c_all = time.process_time()
    t_all = time.perf_counter()
    success, reason, rounds, rep, tr = False, "no round", 0, None, None
    ipopt_status = None
    for it in range(1, SQP_ROUNDS + 1):
        rounds = it
        d = d0.copy()
        d[free] = x.reshape(nf, dof)
        spl_cur = BSpline(tk, d, 3)
        t = time.perf_counter()
        ts = np.unique(np.concatenate([grid, np.clip(extra, spec.t_now, t_win)]))
        A, lb = _witness_rows(b, spl_cur, ts, free, d_fixed)
        timing["linearise"] += time.perf_counter() - t
        t = time.perf_counter()
        opti = casadi.Opti()
        X = opti.variable(nf * dof)
        opti.minimize(casadi.sumsqr(X - x0))
        if A.shape[0]:
            opti.subject_to(casadi.DM(A) @ X >= casadi.DM(lb))
        opti.subject_to(opti.bounded(casadi.DM(np.maximum(lo, x - TRUST_REGION)), X,
                                     casadi.DM(np.minimum(hi, x + TRUST_REGION))))
        opti.set_initial(X, x)
        opti.solver("ipopt", IPOPT_OPTIONS)
        try:
            sol = opti.solve()
            x_new = np.asarray(sol.value(X), float).ravel()
            stats = sol.stats()
        except RuntimeError as exc:  # IPOPT did not converge: keep its last iterate as the candidate
            stats = opti.stats()
            x_new = np.asarray(opti.debug.value(X), float).ravel()
            reason = f"IPOPT: {stats.get('return_status', exc)}"
        timing["solve"] += time.perf_counter() - t
        timing["ipopt"] += float(stats.get("t_wall_total", 0.0))
        ipopt_status = stats.get("return_status")
        if not np.all(np.isfinite(x_new)):
            reason = f"IPOPT returned non-finite values ({ipopt_status})"
            break
        x = x_new
        t = time.perf_counter()
        d = d0.copy()
        d[free] = x.reshape(nf, dof)
        tr = SplineTrajectory(BSpline(tk, d, 3), times)
        timing["build"] += time.perf_counter() - t
        t = time.perf_counter()
        rep = check(tr, rob, b.scene, margin=MARGIN, t_span=(spec.t_now, tn))
        timing["check"] += time.perf_counter() - t
        if rep.certified:
            success, reason = True, None
            break
        reason = rep.reason
        for c in rep.conflicts:
            extra += [c.t_start, c.t_end] + ([c.t_min] if math.isfinite(c.t_min) else [])
        extra += [0.5 * (u + v) for u, v in rep.uncovered]
    latency = time.perf_counter() - t_all
    cpu = time.process_time() - c_all
    rec: dict[str, Any] = {"success": success, "latency_s": latency, "latency_cpu_s": cpu, "rounds": rounds,
                           "timings_s": timing,
                           "reason": reason, "ipopt_status": ipopt_status, "variables": nf * dof,
                           "min_clearance_m": None if rep is None else rep.min_clearance}
    if tr is not None:
        rec.update(quality(traj, tr, spec, None))
    return rec, tr


def run_drake(b: Built) -> tuple[dict[str, Any], SplineTrajectory | None]:
    """(d): Drake's KinematicTrajectoryOptimization (:mod:`drake_peer`), its control points as a scipy
    B-spline, a full check on [t_now, t_n].  ``latency_s`` is the ``Solve`` call alone; ``build_s`` the plant,
    scene graph and program; success = certified and the solve within :data:`drake_peer.TIME_CAP`."""
    spec = b.spec
    tk = np.asarray(b.traj.knot_vector)
    tn = float(np.asarray(b.traj.times)[-1])
    obstacle = {k: getattr(spec, k) for k in ("shape", "size", "rotation", "centre", "velocity", "t_hit", "motion")}
    c = time.process_time()
    t = time.perf_counter()
    try:
        out = drake_peer.solve_capped(urdf=models.path(f"{spec.robot}.urdf"), joint_names=list(b.robot.joint_names),
                               lower=b.robot.lower, upper=b.robot.upper, knots=tk,
                               control_points=np.asarray(b.traj.control_points), t_now=spec.t_now,
                               obstacle=obstacle, bound=DRAKE_BOUND, samples=drake_peer.SAMPLES,
                               time_cap=drake_peer.TIME_CAP)
    except RuntimeError as exc:  # a geometry pair or an option pydrake rejects: a failure, not a crash
        return {"success": False, "latency_s": time.perf_counter() - t, "latency_cpu_s": time.process_time() - c,
                "reason": f"drake: {exc}".splitlines()[0]}, None
    rec: dict[str, Any] = {k: v for k, v in out.items() if k != "control_points"}
    # CPU: the Solve call's process time in the process that ran it (a child, see drake_peer.solve_capped)
    rec.update({"latency_s": out["solve_s"], "latency_cpu_s": out["solve_cpu_s"],
                "build_s": out["model_s"] + out["program_s"],
                "bound_m": DRAKE_BOUND, "time_cap_s": drake_peer.TIME_CAP, "samples": drake_peer.SAMPLES})
    if out["killed"]:
        rec.update({"success": False, "reason": f"drake: no answer within the {drake_peer.TIME_CAP:g} s cap "
                                                f"(solver process killed)"})
        return rec, None
    if not out["finite"]:
        rec.update({"success": False, "reason": f"drake: non-finite solution ({out['solution_result']})"})
        return rec, None
    tr = SplineTrajectory(BSpline(tk, out["control_points"], 3), b.traj.times)
    t = time.perf_counter()
    rep = check(tr, b.robot, b.scene, margin=MARGIN, t_span=(spec.t_now, tn))
    rec["check_s"] = time.perf_counter() - t
    rec["total_s"] = rec["build_s"] + out["solve_s"] + rec["check_s"]
    rec["min_clearance_m"] = rep.min_clearance
    rec["success"] = bool(rep.certified) and not out["time_capped"]
    rec["reason"] = (f"drake: solve {out['solve_s']:.1f} s over the cap" if out["time_capped"] and rep.certified
                     else rep.reason)
    rec.update(quality(b.traj, tr, spec, None))
    return rec, tr


def _on_quiet(run: Callable[..., tuple[dict[str, Any], Any]], *args: Any) -> tuple[dict[str, Any], Any]:
    """``run(*args)`` (a method: its record and its answer) started on a quiet process -- no earlier method's
    idle worker threads still spinning (:func:`_bench.settle`) -- with the time waited [s] in its record."""
    waited = _bench.settle()
    rec, out = run(*args)
    rec["settle_s"] = waited
    return rec, out


def run_scene(spec: SceneSpec, *, methods: tuple[str, ...] | None = None) -> dict[str, Any]:
    """Every method on one scene (default :func:`default_methods`); returns the scene record with a result
    per method (and the objects under ``"_objects"``, dropped before writing JSON)."""
    if methods is None:
        methods = default_methods()
    b = build(spec)
    out: dict[str, Any] = {"scene": asdict(spec), "results": {}, "_objects": {"built": b}}
    rec, res = _on_quiet(run_splineopt, b)
    out["results"]["splineopt"] = rec
    out["_objects"]["splineopt"] = res
    if "recompute" in methods:
        rec_b, tr_b = _on_quiet(run_recompute, b, res)
        # the deviation outside the span is measured against splineopt's span for both global methods
        out["results"]["recompute"] = rec_b
        out["_objects"]["recompute"] = tr_b
    if "global_opt" in methods:
        rec_c, tr_c = _on_quiet(run_global_opt, b)
        if tr_c is not None and res.changed_span is not None:
            rec_c.update({k: v for k, v in quality(b.traj, tr_c, spec, res.changed_span).items()
                          if k == "dev_outside_rad"})
        out["results"]["global_opt"] = rec_c
        out["_objects"]["global_opt"] = tr_c
    if "drake" in methods:
        rec_d, tr_d = _on_quiet(run_drake, b)
        if tr_d is not None and res.changed_span is not None:
            rec_d["dev_outside_rad"] = quality(b.traj, tr_d, spec, res.changed_span)["dev_outside_rad"]
        out["results"]["drake"] = rec_d
        out["_objects"]["drake"] = tr_d
    return out


# ============================================================================================================
# summary
# ============================================================================================================
def _pct(xs: list[float], p: float) -> float:
    """Percentile ``p`` of the finite values of ``xs`` (NaN: not measured, e.g. a killed Drake solve's CPU)."""
    xs = [x for x in xs if x is not None and not math.isnan(x)]
    return float(np.percentile(xs, p)) if xs else math.nan


def failure_class(rec: dict[str, Any]) -> str:
    """``conflict`` (a sample below the margin), ``uncovered`` (clear at every sample but not certified
    between them), or the splineopt status / solver words otherwise."""
    reason = rec.get("reason") or ""
    if "conflict(s)" in reason:
        return "conflict"
    if "could not be certified" in reason:
        return "uncovered"
    if rec.get("status"):
        return rec["status"]
    return reason.split(":")[0] or "unknown"


def summarise(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Figures per robot and method, the splineopt phase breakdown, and the targets (7-joint arm)."""
    summary: dict[str, Any] = {}
    for robot in sorted({r["scene"]["robot"] for r in records}):
        rs = [r for r in records if r["scene"]["robot"] == robot]
        per: dict[str, Any] = {}
        for m in METHODS:
            got = [r["results"][m] for r in rs if m in r["results"]]
            if not got:
                continue
            ok = [g for g in got if g["success"]]
            lat = [g["latency_s"] for g in got]
            fails = [failure_class(g) for g in got if not g["success"]]
            row = {"scenes": len(got), "success_rate": len(ok) / len(got),
                   "failures": {c: fails.count(c) for c in sorted(set(fails))},
                   "latency_median_ms": 1e3 * _pct(lat, 50), "latency_p95_ms": 1e3 * _pct(lat, 95),
                   "latency_max_ms": 1e3 * max(lat),
                   "cpu_median_ms": 1e3 * _pct([g["latency_cpu_s"] for g in got], 50),
                   "cpu_p95_ms": 1e3 * _pct([g["latency_cpu_s"] for g in got], 95)}
            for key in ("dev_outside_rad", "dev_past_rad"):
                vals = [g[key] for g in ok if key in g]
                row[key + "_max"] = max(vals) if vals else math.nan
                row[key + "_median"] = _pct(vals, 50)
            for key in ("peak_v_ratio", "peak_a_ratio", "peak_j_ratio", "mean_disp_rad"):
                vals = [g[key] for g in ok if key in g]
                row[key + "_median"] = _pct(vals, 50)
                row[key + "_max"] = max(vals) if vals else math.nan
            if m == "splineopt":
                ev = [g["event_latency_s"] for g in got]
                per100 = [g["prepare_ms_per_100_knots"] for g in got if "prepare_ms_per_100_knots" in g]
                row.update({"event_median_ms": 1e3 * _pct(ev, 50), "event_p95_ms": 1e3 * _pct(ev, 95),
                            "event_max_ms": 1e3 * max(ev),
                            "idle_event_median_ms": 1e3 * _pct([g["idle_event_latency_s"] for g in got
                                                                if "idle_event_latency_s" in g], 50),
                            "idle_event_same_status": int(sum(g.get("idle_event_same_status", False) for g in got)),
                            "event_success_rate": float(np.mean([g["event_success"] for g in got])),
                            "add_obstacle_median_ms": 1e3 * _pct([g["add_obstacle_s"] for g in got], 50),
                            "appear_to_answer_median_ms": 1e3 * _pct([g["appear_to_answer_s"] for g in got], 50),
                            "appear_to_answer_p95_ms": 1e3 * _pct([g["appear_to_answer_s"] for g in got], 95),
                            "event_first_check_median_ms": 1e3 * _pct([g["event_first_check_s"] for g in got], 50),
                            "event_first_check_p95_ms": 1e3 * _pct([g["event_first_check_s"] for g in got], 95),
                            "prepare_median_ms": 1e3 * _pct([g["prepare_s"] for g in got], 50),
                            "prepare_max_ms": 1e3 * max(g["prepare_s"] for g in got),
                            "prepare_parts_median_ms": {
                                part: 1e3 * _pct([g["prepare_parts_s"][part] for g in got
                                                  if "prepare_parts_s" in g], 50)
                                for part in ("corrections", "swept", "rest")},
                            "prepare_per_100_knots_median_ms": _pct(per100, 50),
                            "prepare_per_100_knots_max_ms": max(per100) if per100 else math.nan,
                            "prepare_per_100_knots_linear_median_ms": _pct(
                                [g["prepare_ms_per_100_knots_linear"] for g in got
                                 if "prepare_ms_per_100_knots_linear" in g], 50),
                            "knots_median": _pct([g["knots"] for g in got if "knots" in g], 50)})
                evt = [g["event_timings_s"] for g in got if "event_timings_s" in g]
                if evt:
                    row["event_phase_median_ms"] = _phase_medians(evt)
                    row["event_phase_mean_share"] = _phase_shares(evt)
                warm = [g["latency_warm_s"] for g in got]
                row.update({"warm_median_ms": 1e3 * _pct(warm, 50), "warm_p95_ms": 1e3 * _pct(warm, 95),
                            "warm_max_ms": 1e3 * max(warm)})
                row["phase_median_ms"] = _phase_medians([g["timings_s"] for g in got])
                row["phase_mean_share"] = _phase_shares([g["timings_s"] for g in got])
                row["statuses"] = {s: sum(g["status"] == s for g in got) for s in sorted({g["status"] for g in got})}
            if m == "global_opt":
                row["ipopt_median_ms"] = 1e3 * _pct([g["timings_s"]["ipopt"] for g in got], 50)
                row["rounds_median"] = _pct([g["rounds"] for g in got], 50)
            if m == "drake":
                ran = [g for g in got if "solve_s" in g]
                row["solvers"] = sorted({g["solver"] for g in ran})
                row["solution_results"] = {k: sum(g["solution_result"] == k for g in ran)
                                           for k in sorted({g["solution_result"] for g in ran})}
                row["time_capped"] = sum(bool(g.get("time_capped")) for g in ran)
                row["build_median_ms"] = 1e3 * _pct([g["build_s"] for g in ran], 50)
                tot = [g["total_s"] for g in ran if "total_s" in g]
                row["total_median_ms"] = 1e3 * _pct(tot, 50)
                row["total_p95_ms"] = 1e3 * _pct(tot, 95)
            per[m] = row
        if "splineopt" in per:
            ev_med = per["splineopt"]["event_median_ms"]
            per["event_speedup"] = {m: per[m]["latency_median_ms"] / ev_med for m in ("global_opt", "drake")
                                    if m in per}
            # the same comparison scene by scene (a peer's median can fall in a gap of its times, where a few
            # percent on the middle scenes move it a lot): the median over the scenes of peer / event, and how
            # many scenes reach the ratio the target asks of the medians
            per["event_speedup_per_scene"] = {}
            for m in ("global_opt", "drake"):
                pairs = [r["results"][m]["latency_s"] / r["results"]["splineopt"]["event_latency_s"] for r in rs
                         if m in r["results"] and "event_latency_s" in r["results"]["splineopt"]
                         and r["results"][m].get("latency_s") is not None]
                if pairs:
                    need = 50.0 if m == "global_opt" else 25.0
                    per["event_speedup_per_scene"][m] = {"median": _pct(pairs, 50), "scenes": len(pairs),
                                                         "at_least": need,
                                                         "reaching": int(sum(x >= need for x in pairs))}
        if "global_opt" in per:
            ratios = [r["results"]["global_opt"]["latency_s"] / r["results"]["splineopt"]["latency_s"] for r in rs
                      if "global_opt" in r["results"]]
            cpu_ratios = [r["results"]["global_opt"]["latency_cpu_s"] / r["results"]["splineopt"]["latency_cpu_s"]
                          for r in rs if "global_opt" in r["results"]]
            per["speedup"] = {"cpu_per_scene_median": _pct(cpu_ratios, 50),
                              "cpu_ratio_of_medians": per["global_opt"]["cpu_median_ms"]
                              / per["splineopt"]["cpu_median_ms"],
                              "ratio_of_medians": per["global_opt"]["latency_median_ms"]
                              / per["splineopt"]["latency_median_ms"],
                              "per_scene_median": _pct(ratios, 50), "per_scene_min": min(ratios),
                              "ipopt_only_ratio_of_medians": per["global_opt"]["ipopt_median_ms"]
                              / per["splineopt"]["latency_median_ms"]}
        kinds = {}
        for motion, depth in KINDS:
            sub = [r for r in rs if r["scene"]["motion"] == motion and r["scene"]["depth_class"] == depth]
            if sub:
                kinds[f"{motion}/{depth}"] = {
                    m: {"scenes": len(sub), "success": sum(r["results"][m]["success"] for r in sub),
                        "latency_median_ms": 1e3 * _pct([r["results"][m]["latency_s"] for r in sub], 50)}
                    for m in METHODS if all(m in r["results"] for r in sub)}
        per["by_kind"] = kinds
        per["by_shape"] = {
            shape: {m: {"scenes": len(sub), "success": sum(r["results"][m]["success"] for r in sub)}
                    for m in METHODS if all(m in r["results"] for r in sub)}
            for shape in ("sphere", "box")
            for sub in [[r for r in rs if r["scene"]["shape"] == shape]] if sub}
        summary[robot] = per
    for robot, rows in targets(summary).items():  # per robot: the summary's keys stay the robots
        summary[robot]["targets"] = rows
    return summary


def _phase_medians(timings: list[dict[str, float]]) -> dict[str, float]:
    """Median [ms] of each of avoid()'s phases (and the total) over the scenes."""
    return {p: 1e3 * _pct([t[p] for t in timings], 50) for p in PHASES}


def _phase_shares(timings: list[dict[str, float]]) -> dict[str, float]:
    """Mean over the scenes of each phase's share of that scene's total."""
    return {p: float(np.mean([t[p] / t["total"] if t["total"] > 0 else 0.0 for t in timings])) for p in PHASES[:-1]}


#: avoid()'s phases (AvoidResult.timings)
PHASES = ("check", "linearise", "qp", "modify", "recheck", "total")


def _target(name: str, value: float | None, op: str, limit: float, unit: str, note: str = "") -> dict[str, Any]:
    """One target row; ``pass`` is None when ``value`` was not measured (shown as MISS, not measured)."""
    ok = None if value is None or (isinstance(value, float) and math.isnan(value)) else (
        value <= limit if op == "<=" else value >= limit)
    return {"target": name, "value": value, "op": op, "limit": limit, "unit": unit, "pass": ok, "note": note}


def _per_scene_note(ps: dict[str, Any] | None) -> str:
    """The scene-by-scene form of a peer's ratio (see :func:`summarise`), as a note of its target row."""
    if not ps:
        return ""
    return (f"scene by scene: median of peer / event {_f(ps['median'])}x, {ps['reaching']} of {ps['scenes']} "
            f"scenes at least {_f(ps['at_least'])}x")


def targets(summary: dict[str, Any]) -> dict[str, list[dict[str, Any]]]:
    """The targets of issue 11 per robot from the per-robot figures of :func:`summarise`.

    7-joint arm: event median <= 2 ms, event p95 <= 10 ms, cold median <= 10 ms, success >= 97 % and >= the
    global optimiser's (the lower of the cold and event rates), global re-optimisation median / event median
    >= 50x, Drake median / event median >= 25x, the event's certified sweep against the new obstacle
    (``timings["check"]``) median <= 0.5 ms, ``prepare()`` median <= 20 ms per 100 knots (a trajectory of fewer
    knots counted as 100); and the earlier cold targets (median <= 2 ms, p95 <= 10 ms).  Planar arm: the same
    latency targets and success >= 96 % (as a rounded figure: 23 of 24 scenes keep it)."""
    out: dict[str, list[dict[str, Any]]] = {}
    for robot in ("arm7", "planar4"):
        per = summary.get(robot)
        if not per or "splineopt" not in per:
            continue
        s = per["splineopt"]
        rows = [_target("event latency median", s["event_median_ms"], "<=", 2.0, "ms"),
                _target("event latency p95", s["event_p95_ms"], "<=", 10.0, "ms"),
                _target("cold latency median", s["latency_median_ms"], "<=", 10.0, "ms")]
        success = min(s["success_rate"], s["event_success_rate"])
        ok = int(round(success * s.get("scenes", 0)))
        if robot == "arm7":
            g, d = per.get("global_opt"), per.get("drake")
            rows += [
                _target("success (lower of cold and event)", 100 * success, ">=", 100 * ARM7_SUCCESS, "%",
                        f"{ok} of {s.get('scenes', 0)} scenes"),
                _target("success (lower of cold and event) vs the global optimiser's",
                        100 * success if g else None, ">=", 100 * g["success_rate"] if g else math.nan, "%",
                        "" if g else "global optimiser not run"),
                _target("global re-optimisation median / event median",
                        per["event_speedup"].get("global_opt"), ">=", 50.0, "x",
                        _per_scene_note(per.get("event_speedup_per_scene", {}).get("global_opt")) if g
                        else "global optimiser not run"),
                _target("Drake KinematicTrajectoryOptimization median / event median",
                        per["event_speedup"].get("drake"), ">=", 25.0, "x",
                        _per_scene_note(per.get("event_speedup_per_scene", {}).get("drake")) if d
                        else "drake not installed or not run"),
                _target("certified sweep against the new obstacle (event check) median",
                        s["event_first_check_median_ms"], "<=", 0.5, "ms"),
                _target("prepare() median per 100 knots (scaled linearly from the knots it has)",
                        s.get("prepare_per_100_knots_linear_median_ms", math.nan), "<=",
                        PREPARE_MS_PER_100_KNOTS, "ms",
                        f"{_f(s['knots_median'])} knots median, prepare() median {_f(s['prepare_median_ms'])} ms; "
                        f"counting fewer knots as 100: median {_f(s['prepare_per_100_knots_median_ms'])} ms; "
                        f"--dense measures 100-500 knots"),
                _target("(earlier target) cold latency median", s["latency_median_ms"], "<=", 2.0, "ms"),
                _target("(earlier target) cold latency p95", s["latency_p95_ms"], "<=", 10.0, "ms")]
        else:
            rows.append(_target("keeps its success rate of 96 % (lower of cold and event)", 100 * success, ">=",
                                100 * PLANAR_SUCCESS, "%", f"{ok} of {s['scenes']} scenes; 96 % was 23 of 24"))
        out[robot] = rows
    return out


def target_lines(tg: dict[str, Any]) -> list[str]:
    """``PASS`` / ``MISS`` lines, one per target: of ``{robot: rows}`` (:func:`targets`) or of a summary."""
    tg = {robot: v["targets"] if isinstance(v, dict) else v for robot, v in tg.items()
          if not isinstance(v, dict) or "targets" in v}
    lines = []
    for robot, rows in tg.items():
        for t in rows:
            verdict = "PASS" if t["pass"] else "MISS"
            shown = "not measured" if t["pass"] is None else f"{_f(t['value'])} {t['unit']}"
            note = f" ({t['note']})" if t["note"] else ""
            lines.append(f"{verdict} {robot}: {t['target']} {t['op']} {_f(t['limit'])} {t['unit']}: {shown}{note}")
    return lines


def _f(x: float, fmt: str = ".3g") -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, fmt)


def _ratio(row: dict[str, Any], key: str) -> str:
    return f"{_f(row[f'peak_{key}_ratio_median'], '.4g')} / {_f(row[f'peak_{key}_ratio_max'], '.4g')}"


def _settled(records: list[dict[str, Any]] | None) -> str:
    """How often a method had to wait for another thread of the process to go idle before it started."""
    if not records:
        return "no records"
    parts = []
    for m in METHODS:
        waits = [r["results"][m]["settle_s"] for r in records if "settle_s" in r["results"].get(m, {})]
        if waits:
            busy = [w for w in waits if w > 1.5 * _bench.SETTLE_WINDOW_S]
            parts.append(f"{m} waited on {len(busy)} of {len(waits)} scenes"
                         + (f" (median {_f(1e3 * float(np.median(busy)))} ms)" if busy else ""))
    return "; ".join(parts) or "no waits recorded"


def markdown(summary: dict[str, Any], env: dict[str, Any], n_scenes: int, seed: int,
             records: list[dict[str, Any]] | None = None) -> str:
    drake_line = (f"drake {env['drake']} ({env['drake_solver']}; {drake_peer.SAMPLES} minimum-distance samples, "
                  f"bound {DRAKE_BOUND} m, cap {drake_peer.TIME_CAP:g} s per solve)" if env.get("drake")
                  else "drake not installed (peer skipped)")
    lines = [f"# avoid() suite: {n_scenes} scenes, seed {seed}", "",
             f"margin {MARGIN} m; {env['cpus']} CPUs, load average before {env['loadavg_before'][0]:.2f}, after "
             f"{env['loadavg_after'][0]:.2f}; commit {env['commit'][:10]}; casadi {env['casadi']}, "
             f"scipy {env['scipy']}; {drake_line}", "",
             "Latency: splineopt = first avoid() call of a new Planner (cold; warm = the same call again), "
             "event = avoid() of a planner prepared on the trajectory after add_obstacle(); recompute = "
             "scipy rebuild + full check; global_opt = all SQP rounds (linearise + IPOPT + check); drake = the "
             "Solve() call of KinematicTrajectoryOptimization alone (plant, scene graph, program and the "
             "certifying check not included: see 'drake build+solve+check'); wall clock, "
             "CPU = process time of the same call.  Dev outside = max |Δq| [rad] outside splineopt's changed "
             "span on [t_0, t_n] (median / max over the successes); past = on [t_0, t_now].  "
             "Peak ratios new / original (on [t_now, t_n], successes only): median / max over the scenes; "
             "mean disp = median over the scenes of the mean |Δq(t_k)| of the knots that moved [rad].  "
             "Success = certified by splineopt.check on [t_now, t_n] for every method.  "
             "Each method starts on a quiet process (_bench.settle: no earlier method's idle threads still "
             f"busy-waiting); {_settled(records)}.", ""]
    lines += ["## Latency side by side", "", "| robot | method | n | success | median ms | p95 ms | max ms |",
              "|---|---|---|---|---|---|---|"]
    for robot in ("arm7", "planar4"):
        per = summary.get(robot)
        if not per or "splineopt" not in per:
            continue
        s = per["splineopt"]
        rows = [("splineopt event (prepared)", s["scenes"], s["event_success_rate"], s["event_median_ms"],
                 s["event_p95_ms"], s["event_max_ms"]),
                ("splineopt cold", s["scenes"], s["success_rate"], s["latency_median_ms"], s["latency_p95_ms"],
                 s["latency_max_ms"])]
        for m in METHODS[1:]:
            if m in per:
                r = per[m]
                rows.append((m, r["scenes"], r["success_rate"], r["latency_median_ms"], r["latency_p95_ms"],
                             r["latency_max_ms"]))
        if "drake" in per and not math.isnan(per["drake"]["total_median_ms"]):
            r = per["drake"]
            rows.append(("drake build+solve+check", r["scenes"], r["success_rate"], r["total_median_ms"],
                         r["total_p95_ms"], math.nan))
        for name, n, rate, med, p95, mx in rows:
            lines.append(f"| {robot} | {name} | {n} | {100 * rate:.0f} % | {_f(med)} | {_f(p95)} | {_f(mx)} |")
    lines += ["", "## Quality", ""]
    head = ("| robot | method | n | success | median ms | p95 ms | max ms | CPU median ms | dev outside | "
            "dev past max | peak v | peak a | peak jerk | mean disp |")
    lines += [head, "|" + "---|" * 14]
    for robot in ("arm7", "planar4"):
        per = summary.get(robot)
        if not per:
            continue
        for m in METHODS:
            r = per.get(m)
            if not r:
                continue
            lines.append(
                f"| {robot} | {m} | {r['scenes']} | {100 * r['success_rate']:.0f} % | {_f(r['latency_median_ms'])} | "
                f"{_f(r['latency_p95_ms'])} | {_f(r['latency_max_ms'])} | {_f(r['cpu_median_ms'])} | "
                f"{_f(r['dev_outside_rad_median'])} / {_f(r['dev_outside_rad_max'])} | "
                f"{_f(r['dev_past_rad_max'])} | {_ratio(r, 'v')} | {_ratio(r, 'a')} | {_ratio(r, 'j')} | "
                f"{_f(r['mean_disp_rad_median'])} |")
    lines.append("")
    for robot in ("arm7", "planar4"):
        per = summary.get(robot)
        if not per or "splineopt" not in per:
            continue
        s = per["splineopt"]
        lines.append(f"**{robot}** failures by kind: "
                     + "; ".join(f"{m} {per[m]['failures'] or 'none'}" for m in METHODS if m in per) + ".  ")
        lines.append("Success by obstacle shape: " + "; ".join(
            f"{shape}: " + ", ".join(f"{m} {c['success']}/{c['scenes']}" for m, c in row.items())
            for shape, row in per["by_shape"].items()) + ".  ")
        lines.append(f"splineopt event (prepared planner, obstacle added, then avoid()): median "
                     f"{_f(s['event_median_ms'])} ms, p95 {_f(s['event_p95_ms'])} ms, max {_f(s['event_max_ms'])} ms, "
                     f"success {100 * s['event_success_rate']:.0f} %; add_obstacle() before it (the scene's set-up) "
                     f"median {_f(s['add_obstacle_median_ms'])} ms, so from the obstacle's arrival to the answer "
                     f"median {_f(s['appear_to_answer_median_ms'])} ms, p95 {_f(s['appear_to_answer_p95_ms'])} ms; "
                     f"its first check (the sweep against the new "
                     f"obstacle) median {_f(s['event_first_check_median_ms'])} ms, p95 "
                     f"{_f(s['event_first_check_p95_ms'])} ms; the same event after {IDLE_S * 1e3:g} ms of idle before "
                     f"the obstacle's arrival (not a target) median {_f(s['idle_event_median_ms'])} ms (the same "
                     f"status on {s['idle_event_same_status']} of {s['scenes']}); prepare() median "
                     f"{_f(s['prepare_median_ms'])} ms (medians of its parts: corrections "
                     f"{_f(s['prepare_parts_median_ms']['corrections'])} ms, swept spheres "
                     f"{_f(s['prepare_parts_median_ms']['swept'])} ms, the rest "
                     f"{_f(s['prepare_parts_median_ms']['rest'])} ms), "
                     f"max {_f(s['prepare_max_ms'])} ms ({_f(s['knots_median'])} knots median; per 100 knots "
                     f"median {_f(s['prepare_per_100_knots_median_ms'])} ms counting fewer knots as 100, "
                     f"{_f(s.get('prepare_per_100_knots_linear_median_ms', math.nan))} ms scaled linearly).  ")
        lines.append(f"splineopt warm call: median {_f(s['warm_median_ms'])} ms, p95 "
                     f"{_f(s['warm_p95_ms'])} ms; statuses {s['statuses']}.")
        if "drake" in per:
            d = per["drake"]
            lines.append(f"Drake: solver {', '.join(d['solvers']) or '—'}; results {d['solution_results']}; "
                         f"{d['time_capped']} solve(s) over the {drake_peer.TIME_CAP:g} s cap; building plant, "
                         f"scene graph and program median {_f(d['build_median_ms'])} ms (not in its latency).")
        if "speedup" in per:
            sp = per["speedup"]
            lines.append(f"Cold speed-up over global_opt: {_f(sp['ratio_of_medians'])}x (ratio of medians), "
                         f"per-scene median {_f(sp['per_scene_median'])}x, min {_f(sp['per_scene_min'])}x; in CPU "
                         f"time {_f(sp['cpu_ratio_of_medians'])}x; IPOPT time alone "
                         f"/ splineopt: {_f(sp['ipopt_only_ratio_of_medians'])}x; global_opt median "
                         f"{_f(per['global_opt']['rounds_median'])} SQP rounds.")
        if per.get("event_speedup"):
            lines.append("Median / splineopt event median: "
                         + ", ".join(f"{m} {_f(v)}x" for m, v in per["event_speedup"].items()) + ".")
        lines += ["", "| phase | " + " | ".join(PHASES) + " |", "|---|" + "---|" * len(PHASES)]
        for label, med, share in (("event", s.get("event_phase_median_ms"), s.get("event_phase_mean_share")),
                                  ("cold", s["phase_median_ms"], s["phase_mean_share"])):
            if med is None:
                continue
            cells = [f"{_f(med[p])} ms" + (f" ({100 * share[p]:.0f} %)" if p in share else "") for p in PHASES]
            lines.append(f"| {label}: median (mean share) | " + " | ".join(cells) + " |")
        methods = [m for m in METHODS if any(m in row for row in per["by_kind"].values())]
        lines += ["", "| kind | " + " | ".join(f"{m} ok / n (median ms)" for m in methods) + " |",
                  "|---|" + "---|" * len(methods)]
        for kind, row in per["by_kind"].items():
            cells = [f"{row[m]['success']} / {row[m]['scenes']} ({_f(row[m]['latency_median_ms'])})"
                     if m in row else "—" for m in methods]
            lines.append(f"| {kind} | " + " | ".join(cells) + " |")
        lines.append("")
    tg = target_lines(summary)
    if tg:
        lines += ["## Targets (issue 11)", "", "```"] + tg + ["```", ""]
    return "\n".join(lines)


def environment() -> dict[str, Any]:
    env = _bench.environment(casadi=casadi.__version__, drake=drake_peer.version(),
                             drake_solver=drake_peer.solver_name() if drake_peer.available() else None)
    env["loadavg_before"] = env.pop("loadavg")
    return env


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items() if not k.startswith("_")}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def warm_up(seed: int, methods: tuple[str, ...] | None = None) -> None:
    """One scene per robot through every method, not recorded (imports, IPOPT, OSQP, FCL and Drake set-up)."""
    for robot in ("arm7", "planar4"):
        run_scene(make_scene(10_000, seed, robot=robot, kind=("static", "lot")), methods=methods)


def _scene_line(rec: dict[str, Any]) -> str:
    spec, r = rec["scene"], rec["results"]
    return (f"scene {spec['index']:3d} {spec['robot']:7s} {spec['motion']}/{spec['depth_class']:6s} "
            + (f"event: {'ok' if r['splineopt']['event_success'] else '--'} "
               f"{1e3 * r['splineopt']['event_latency_s']:6.2f} ms  " if "event_latency_s" in r.get("splineopt", {})
               else "")
            + "  ".join(f"{m}: {'ok' if r[m]['success'] else '--'} {1e3 * r[m]['latency_s']:8.1f} ms" for m in r))


def scene_job(job: tuple[dict[str, Any], tuple[str, ...]]) -> dict[str, Any]:
    """One scene on a worker: :func:`run_scene` without the objects (only the JSON record travels back).
    The scene travels as ``asdict(spec)``: plain data, which a worker unpickles without this script."""
    spec, methods = job
    rec = run_scene(SceneSpec(**spec), methods=methods)
    rec.pop("_objects")
    return rec


def run_suite(n_scenes: int, seed: int, *, progress: Callable[[str], None] | None = None,
              warm: bool = True, workers: int | None = None, scheduler: str | None = None,
              methods: tuple[str, ...] | None = None) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """Every scene through ``methods`` (default :func:`default_methods`): in this process, or on a Dask cluster
    (``workers`` / ``scheduler``; the records then carry no ``"_objects"``)."""
    if methods is None:
        methods = default_methods()
    env = environment()
    specs = make_suite(n_scenes, seed)
    if workers is not None or scheduler is not None:
        from splineopt.distributed import map_jobs

        env["cluster"] = scheduler or f"LocalCluster({workers} processes)"
        records = map_jobs(scene_job, [(asdict(spec), methods) for spec in specs], workers=workers, scheduler=scheduler,
                           by_value=[sys.modules[__name__], _bench, drake_peer],
                           progress=None if progress is None else lambda i, n, rec: progress(
                               f"[{i}/{n}] " + _scene_line(rec)))
        env["loadavg_after"] = os.getloadavg()
        return records, env
    if warm:
        warm_up(seed, methods)
    records = []
    for spec in specs:
        rec = run_scene(spec, methods=methods)
        records.append(rec)
        if progress is not None:
            progress(_scene_line(rec))
    env["loadavg_after"] = os.getloadavg()
    return records, env


def run_dense(specs: list[SceneSpec], *, progress: Callable[[str], None] | None = None,
              with_global: bool = True) -> list[dict[str, Any]]:
    """splineopt (and the global re-optimisation) on the dense variant of every scene at every spacing."""
    out = []
    for spec in specs:
        for spacing in DENSE_SPACINGS:
            b = build(spec, spacing)
            rec, res = _on_quiet(run_splineopt, b)
            row: dict[str, Any] = {"index": spec.index, "robot": spec.robot, "spacing_s": spacing,
                                   "knots": int(b.traj.n_segments + 1), "splineopt": rec,
                                   "budget_s": so.planner.DEFAULT_TIME_BUDGET}
            if with_global:
                row["global_opt"], _ = _on_quiet(run_global_opt, b)
            out.append(row)
            if progress is not None:
                g = row.get("global_opt")
                progress(f"dense {spacing:.2f} s scene {spec.index:3d} {spec.robot:7s} splineopt: "
                         f"{'ok' if rec['success'] else '--'} {1e3 * rec['latency_s']:8.1f} ms ({rec['status']})"
                         + (f"  global_opt: {'ok' if g['success'] else '--'} {1e3 * g['latency_s']:8.1f} ms"
                            if g else ""))
    return out


def summarise_dense(dense: list[dict[str, Any]], summary: dict[str, Any]) -> dict[str, Any]:
    """Per robot and spacing: success, latency, changed span, budget use; the targets of the dense variant
    against the sparse suite's figures in ``summary``."""
    out: dict[str, Any] = {}
    for robot in sorted({d["robot"] for d in dense}):
        sparse = summary.get(robot, {}).get("splineopt")
        rows = {}
        for spacing in DENSE_SPACINGS:
            ds = [d for d in dense if d["robot"] == robot and d["spacing_s"] == spacing]
            if not ds:
                continue
            so_ = [d["splineopt"] for d in ds]
            lat = [r["latency_s"] for r in so_]
            spans = [r["changed_span_s"][1] - r["changed_span_s"][0] for r in so_
                     if r["success"] and r["changed_span_s"]]
            row = {"scenes": len(ds), "knots_median": _pct([d["knots"] for d in ds], 50),
                   "success_rate": float(np.mean([r["success"] for r in so_])),
                   "latency_median_ms": 1e3 * _pct(lat, 50), "latency_p95_ms": 1e3 * _pct(lat, 95),
                   "latency_max_ms": 1e3 * max(lat),
                   "span_median_s": _pct(spans, 50), "span_max_s": max(spans) if spans else math.nan,
                   "worst_budget_use": max(r["latency_s"] / d["budget_s"] for r, d in zip(so_, ds)),
                   "prepare_median_ms": 1e3 * _pct([r["prepare_s"] for r in so_], 50),
                   "prepare_per_100_knots_median_ms": _pct([r["prepare_ms_per_100_knots"] for r in so_], 50),
                   "prepare_per_100_knots_max_ms": max(r["prepare_ms_per_100_knots"] for r in so_),
                   "statuses": {st: sum(r["status"] == st for r in so_) for st in sorted({r["status"] for r in so_})}}
            if all("global_opt" in d for d in ds):
                row["global_success_rate"] = float(np.mean([d["global_opt"]["success"] for d in ds]))
                row["global_median_ms"] = 1e3 * _pct([d["global_opt"]["latency_s"] for d in ds], 50)
            if sparse:
                row["targets"] = {
                    "success_within_3_points": {
                        "value": row["success_rate"], "sparse": sparse["success_rate"],
                        "pass": 100 * (sparse["success_rate"] - row["success_rate"]) <= DENSE_SUCCESS_POINTS},
                    "median_le_3x_sparse": {
                        "value_ms": row["latency_median_ms"], "sparse_ms": sparse["latency_median_ms"],
                        "pass": row["latency_median_ms"] <= DENSE_MEDIAN_FACTOR * sparse["latency_median_ms"]},
                    "within_2x_budget": {"value": row["worst_budget_use"], "pass": row["worst_budget_use"] <= 2.0},
                    "prepare_le_20ms_per_100_knots": {
                        "median_ms": row["prepare_per_100_knots_median_ms"],
                        "max_ms": row["prepare_per_100_knots_max_ms"],
                        "pass": row["prepare_per_100_knots_median_ms"] <= PREPARE_MS_PER_100_KNOTS}}
                if "global_success_rate" in row:
                    row["targets"]["success_ge_global"] = {
                        "value": row["success_rate"], "global": row["global_success_rate"],
                        "pass": row["success_rate"] >= row["global_success_rate"]}
            rows[f"{spacing:g}"] = row
        out[robot] = rows
    return out


def markdown_dense(dsum: dict[str, Any]) -> str:
    lines = ["## Dense variant (the same scenes re-planned through their own curve at the given knot spacing)", "",
             "| robot | spacing s | knots (median) | success | global_opt success | median ms | p95 ms | max ms | "
             "changed span median / max s | worst call / budget | statuses |", "|" + "---|" * 11]
    targets = []
    for robot, rows in dsum.items():
        for spacing, r in rows.items():
            lines.append(
                f"| {robot} | {spacing} | {_f(r['knots_median'])} | {100 * r['success_rate']:.0f} % | "
                f"{_f(100 * r.get('global_success_rate', math.nan), '.0f')} % | {_f(r['latency_median_ms'])} | "
                f"{_f(r['latency_p95_ms'])} | {_f(r['latency_max_ms'])} | {_f(r['span_median_s'])} / "
                f"{_f(r['span_max_s'])} | {_f(r['worst_budget_use'])} | {r['statuses']} |")
            for name, t in r.get("targets", {}).items():
                pct = name.startswith("success")  # rates shown in percent
                shown = ", ".join(f"{k} {_f(100 * v if pct else v)}" for k, v in t.items() if k != "pass")
                targets.append(f"| {robot} {spacing} s | {name} | {shown} | {'PASS' if t['pass'] else 'MISS'} |")
    lines += ["", "| scenes | target | measured | |", "|---|---|---|---|"] + targets + [""]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help=f"{QUICK_SCENES} scenes")
    ap.add_argument("--scenes", type=int, default=None, help=f"number of scenes (default {DEFAULT_SCENES})")
    ap.add_argument("--seed", type=int, default=DEFAULT_SEED)
    ap.add_argument("--out", type=Path, default=RESULTS)
    ap.add_argument("--dense", action="store_true",
                    help=f"also the dense variant (knots every {', '.join(map(str, DENSE_SPACINGS))} s)")
    ap.add_argument("--dense-no-global", action="store_true", help="dense variant without the global peer")
    ap.add_argument("--no-drake", action="store_true", help="skip the Drake peer even when pydrake is installed")
    ap.add_argument("--pose-functions", action="store_true",
                    help="moving obstacles as Python pose functions, not declared ConstantVelocity motions")
    ap.add_argument("--drake-samples", type=int, default=drake_peer.SAMPLES, metavar="N",
                    help=f"minimum-distance sample times of the Drake peer (default {drake_peer.SAMPLES})")
    where = ap.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, metavar="N",
                       help="run the scenes on a Dask LocalCluster of N processes (127.0.0.1)")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run the scenes on the Dask cluster of this scheduler (tcp://host:8786)")
    args = ap.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        ap.error("--workers must be >= 1")
    if args.pose_functions and (args.workers is not None or args.scheduler is not None):
        ap.error("--pose-functions runs in this process only (not with --workers or --scheduler)")
    global POSE_FUNCTIONS
    POSE_FUNCTIONS = args.pose_functions
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    logging.getLogger("splineopt.distributed").setLevel(logging.INFO)
    n = args.scenes if args.scenes is not None else (QUICK_SCENES if args.quick else DEFAULT_SCENES)
    if n < 1:
        ap.error("--scenes must be >= 1")
    if args.drake_samples < 2:
        ap.error("--drake-samples must be >= 2")
    drake_peer.SAMPLES = args.drake_samples
    methods = tuple(m for m in default_methods() if not (args.no_drake and m == "drake"))
    if not drake_peer.available():
        print("note: pydrake is not installed (pip install -e \".[drake]\"): the Drake peer is skipped", flush=True)
    elif "drake" in methods:
        print(f"Drake peer: pydrake {drake_peer.version()}, solver {drake_peer.solver_name()}, "
              f"{drake_peer.SAMPLES} samples, cap {drake_peer.TIME_CAP:g} s per solve", flush=True)
    t0 = time.perf_counter()
    records, env = run_suite(n, args.seed, progress=lambda s: print(s, flush=True), workers=args.workers,
                             scheduler=args.scheduler, methods=methods)
    summary = summarise(records)
    md = markdown(summary, env, n, args.seed, records)
    dense: list[dict[str, Any]] = []
    if args.dense:
        dense = run_dense(make_suite(n, args.seed),
                          progress=lambda s: print(s, flush=True), with_global=not args.dense_no_global)
        summary["dense"] = summarise_dense(dense, summary)
        md += "\n" + markdown_dense(summary["dense"])
    args.out.mkdir(parents=True, exist_ok=True)
    payload = {"environment": env, "seed": args.seed, "scenes": n, "margin_m": MARGIN,
               "settings": {"witness_step_s": WITNESS_STEP, "activation_m": ACTIVATION, "buffer_m": BUFFER,
                            "trust_region_rad": TRUST_REGION, "sqp_rounds": SQP_ROUNDS, "dense_step_s": DENSE_STEP,
                            "methods": list(methods), "pose_functions": POSE_FUNCTIONS,
                            "drake": {"samples": drake_peer.SAMPLES, "bound_m": DRAKE_BOUND,
                                      "influence_offset_m": drake_peer.INFLUENCE_OFFSET,
                                      "time_cap_s": drake_peer.TIME_CAP, "snopt_options": drake_peer.SNOPT_OPTIONS}},
               "summary": summary, "records": records, "dense": dense, "wall_s": time.perf_counter() - t0}
    (args.out / "avoid_suite.json").write_text(json.dumps(_jsonable(payload), indent=1), encoding="utf-8")
    (args.out / "avoid_suite.md").write_text(md + "\n", encoding="utf-8")
    print()
    print(md)
    print(f"wrote {args.out / 'avoid_suite.json'} and {args.out / 'avoid_suite.md'} "
          f"({time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
