"""The obstacle-avoidance demo, ``splineopt demo`` (issue 5, item 4).

A robot follows a trajectory through bundled joint-space waypoints.  At ``t_now`` an obstacle appears
across its path; :func:`splineopt.planner.avoid` bends the trajectory ahead of the robot locally, and the
demo writes into the output directory

``report.md``, ``report.json``
    status, timings per phase, clearance before and after, the knots moved and their displacements (norm
    per knot [rad], largest per joint [deg]), the changed span, whether the result is certified, and
    independent numbers computed here: dense-sampled clearance, the largest deviation per joint, and the
    largest change on [t_0, t_now) and outside the closed changed span (both must be exactly zero: the
    span is open and at its ends, where the new pieces start, the values agree to rounding only);
``joints_position.png``, ``joints_velocity.png``, ``joints_acceleration.png``
    one subplot per joint, before and after, in degrees, with the changed span shaded and t_now marked;
``joints_change.png``
    the change q_new - q_old of every joint and its first two derivatives (zero outside the changed span);
``clearance.png``
    clearance over time before and after (dense sampling with :func:`splineopt.proximity.clearance`), with
    the margin line;
``closest_approach.png``
    the robot at its closest approach to the obstacle, before and after: a headless 3-D render of the
    links' collision geometry and the obstacle (a top view for the planar arm).

The scenes (:data:`SCENES`) are deterministic: the obstacle is placed from the robot's forward kinematics
at the chosen time ``t_hit`` so that it cuts into the original motion by ``depth`` there, whatever the
waypoints.  Figures use matplotlib's Agg canvas without pyplot's global state.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from ._modify import METHODS
from ._validation import as_float
from .check import CheckReport
from .errors import MethodError, ModelError
from .models import robot as load_robot
from .obstacles import Obstacle, Scene
from .planner import AvoidResult, avoid
from .planning import plan
from .proximity import clearance, distances
from .robot import Robot
from .trajectory import Trajectory

__all__ = ["DemoScene", "SCENES", "DemoSetup", "AvoidDemoResult", "setup", "engine_for_method", "run",
           "FILES"]

logger = logging.getLogger(__name__)

#: the files :func:`run` writes
FILES = ("report.md", "report.json", "joints_position.png", "joints_velocity.png", "joints_acceleration.png",
         "joints_change.png", "clearance.png", "closest_approach.png", "view.html")


@dataclass(frozen=True)
class DemoScene:
    """A bundled demo scene.

    Attributes
    ----------
    robot : str
        Bundled robot name (:func:`splineopt.models.robot`).
    times : tuple of float, length n+1
        Knot times [s].
    waypoints : tuple of tuple of float, shape (n+1, dof)
        Joint positions at the knots [rad], inside the joint limits.
    t_now : float
        When the obstacle appears [s]; the trajectory on [t_0, t_now] is already executed.
    t_hit : float
        The time [s] at which the original motion cuts into the obstacle by ``depth``.
    anchor : str
        The link frame whose origin the obstacle is placed against at ``t_hit``.
    side : {"up", "radial"}
        Where the obstacle comes from: above the anchor's path, or outward from the base's z axis; the
        direction is made orthogonal to the anchor's velocity at ``t_hit``.
    shape : {"sphere", "cylinder"}
        The obstacle (a cylinder stands along the world z axis).
    radius : float
        [m].
    length : float
        Cylinder length [m] (unused for a sphere).
    depth : float
        How far the obstacle cuts into the robot at ``t_hit`` [m]: the clearance there is ``-depth``.
    view : {"3d", "top"}
        How the closest approach is drawn.
    """

    robot: str
    times: tuple[float, ...]
    waypoints: tuple[tuple[float, ...], ...]
    t_now: float
    t_hit: float
    anchor: str
    side: str
    shape: str
    radius: float
    length: float
    depth: float
    view: str


# The 7-joint arm sweeps its wrist from the right (-y) through the front (+x) to the left (+y) in 10 s,
# reaching out and down in the middle: joint 1 turns from -1.5 to 1.5 rad, the shoulder (2) and elbow (4)
# open and close again, the wrist joints vary a little.  Every value is inside the joint limits (joint 4
# must stay in [-3.07, -0.07] rad, joint 6 in [-0.02, 3.75] rad); peak speeds stay below a quarter of the
# velocity limits.
_ARM7_WAYPOINTS = (
    (-1.50, -0.30, 0.00, -2.20, 0.00, 1.90, 0.80),
    (-1.20, 0.00, 0.10, -2.00, 0.10, 2.00, 0.70),
    (-0.85, 0.30, 0.15, -1.75, 0.15, 2.05, 0.60),
    (-0.50, 0.50, 0.10, -1.50, 0.10, 2.00, 0.50),
    (-0.15, 0.60, 0.00, -1.35, 0.00, 1.95, 0.40),
    (0.20, 0.55, -0.10, -1.40, -0.10, 1.95, 0.40),
    (0.55, 0.40, -0.15, -1.60, -0.15, 2.00, 0.50),
    (0.90, 0.20, -0.15, -1.85, -0.15, 2.05, 0.60),
    (1.20, 0.00, -0.10, -2.05, -0.10, 2.05, 0.70),
    (1.40, -0.15, -0.05, -2.20, -0.05, 2.00, 0.80),
    (1.50, -0.30, 0.00, -2.30, 0.00, 1.95, 0.80),
)

# The planar arm sweeps from -90 deg to +57 deg about its base with the elbow bent and unbending, so that
# the tip can pull in (a straight arm cannot retract its tip radially).
_PLANAR4_WAYPOINTS = (
    (-1.60, 1.10, 0.70, 0.40),
    (-1.35, 1.00, 0.65, 0.35),
    (-1.05, 0.90, 0.60, 0.30),
    (-0.75, 0.80, 0.55, 0.25),
    (-0.45, 0.70, 0.50, 0.20),
    (-0.15, 0.55, 0.40, 0.10),
    (0.15, 0.40, 0.25, 0.00),
    (0.45, 0.20, 0.10, -0.10),
    (0.70, 0.00, -0.10, -0.20),
    (0.90, -0.20, -0.30, -0.30),
    (1.00, -0.35, -0.45, -0.40),
)

_TIMES = tuple(float(t) for t in range(11))

#: the bundled scenes by robot name
SCENES: dict[str, DemoScene] = {
    # a ball drops in above the wrist's path 1.5 s ahead: the arm ducks under it
    "arm7": DemoScene("arm7", _TIMES, _ARM7_WAYPOINTS, t_now=2.0, t_hit=3.5, anchor="link7", side="up",
                      shape="sphere", radius=0.10, length=0.0, depth=0.05, view="3d"),
    # a post appears just beyond the tip's arc 1.5 s ahead: the arm pulls its tip in
    "planar4": DemoScene("planar4", _TIMES, _PLANAR4_WAYPOINTS, t_now=2.0, t_hit=3.5, anchor="tool",
                         side="radial", shape="cylinder", radius=0.10, length=0.20, depth=0.05, view="top"),
}

#: samples of the dense clearance and deviation grids on [t_0, t_n]
DENSE_SAMPLES = 2001
#: bisection steps of the obstacle placement (the bracket shrinks to 2**-60 of its length)
_PLACEMENT_STEPS = 60


@dataclass
class DemoSetup:
    """A scene made concrete: the robot, the planned trajectory and the placed obstacle.

    Attributes
    ----------
    spec : DemoScene
    robot : Robot
    trajectory : Trajectory
        Through ``spec.waypoints`` with zero end velocities.
    obstacle : Obstacle
    scene : Scene
    centre : ndarray, shape (3,)
        The obstacle's centre [m] (world frame).
    mesh : trimesh.Trimesh
        The obstacle's surface in the world frame (for drawing).
    """

    spec: DemoScene
    robot: Robot
    trajectory: Trajectory
    obstacle: Obstacle
    scene: Scene
    centre: np.ndarray
    mesh: trimesh.Trimesh


@dataclass
class AvoidDemoResult:
    """What :func:`run` produced.

    Attributes
    ----------
    out : Path
    setup : DemoSetup
    result : AvoidResult
        The planner's answer (``result.trajectory`` is the avoided trajectory).
    report : dict
        The content of ``report.json``.
    files : list of Path
        Every file written.
    """

    out: Path
    setup: DemoSetup
    result: AvoidResult
    report: dict[str, Any]
    files: list[Path] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when the returned trajectory is certified clear."""
        return self.result.ok


# -- the scene -------------------------------------------------------------------------------------------
def engine_for_method(method: str | None) -> str:
    """The trajectory engine a modification method belongs to (``None``: the B-spline default)."""
    if method is None:
        return "bspline"
    for engine in ("bspline", "cubic", "trig3"):
        if method in METHODS[engine]:
            return engine
    known = sorted({m for ms in METHODS.values() for m in ms})
    raise MethodError(f"method must be one of {', '.join(map(repr, known))}, got {method!r}")


def _obstacle(spec: DemoScene, centre: np.ndarray) -> Obstacle:
    pose = np.eye(4)
    pose[:3, 3] = centre
    if spec.shape == "sphere":
        return Obstacle.sphere(spec.radius, pose=pose, name="ball")
    if spec.shape == "cylinder":
        return Obstacle.cylinder(spec.radius, spec.length, pose=pose, name="post")
    raise ModelError(f"shape must be 'sphere' or 'cylinder', got {spec.shape!r}")


def _obstacle_mesh(spec: DemoScene, centre: np.ndarray) -> trimesh.Trimesh:
    if spec.shape == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=spec.radius)
    else:
        mesh = trimesh.creation.cylinder(radius=spec.radius, height=spec.length, sections=64)
    mesh.apply_translation(centre)
    return mesh


def _placement_direction(robot: Robot, traj: Trajectory, spec: DemoScene) -> tuple[np.ndarray, np.ndarray]:
    """The anchor's position p [m] at t_hit and the unit direction n the obstacle is moved along."""
    q = traj(spec.t_hit)
    p = robot.fk(q)[spec.anchor][:3, 3]
    v = robot.point_jacobian(q, spec.anchor, np.zeros(3)) @ traj(spec.t_hit, 1)  # [m/s]
    if spec.side == "up":
        d = np.array([0.0, 0.0, 1.0])
    elif spec.side == "radial":
        d = np.array([p[0], p[1], 0.0])
    else:
        raise ModelError(f"side must be 'up' or 'radial', got {spec.side!r}")
    vv = float(v @ v)
    n = d - (d @ v) / vv * v if vv > 0 else d
    norm = float(np.linalg.norm(n))
    if norm == 0.0:
        raise ModelError(f"scene {spec.robot!r}: the placement direction is parallel to the anchor's "
                         "velocity")
    return p, n / norm


def _place(robot: Robot, traj: Trajectory, spec: DemoScene) -> np.ndarray:
    """The obstacle centre c = p + s n with clearance(q(t_hit)) = -depth, s found by bisection.

    At s = 0 the obstacle is centred on the anchor (deep inside); s grows until the clearance exceeds
    -depth, then the bracket is bisected.  Every step is deterministic.
    """
    p, n = _placement_direction(robot, traj, spec)
    q = traj(spec.t_hit)

    def depth_at(s: float) -> float:
        return clearance(robot, Scene([_obstacle(spec, p + s * n)]), q) + spec.depth

    lo, hi = 0.0, spec.radius
    if depth_at(lo) >= 0.0:
        raise ModelError(f"scene {spec.robot!r}: an obstacle centred on {spec.anchor!r} does not cut "
                         f"{spec.depth} m into the robot; choose a larger radius")
    while depth_at(hi) < 0.0:
        lo, hi = hi, 2.0 * hi
        if hi > 100.0:
            raise ModelError(f"scene {spec.robot!r}: no placement found along {n.tolist()}")
    for _ in range(_PLACEMENT_STEPS):
        mid = 0.5 * (lo + hi)
        if depth_at(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return p + hi * n


def setup(robot: str = "arm7", *, method: str | None = None) -> DemoSetup:
    """Build the bundled scene of ``robot``: the robot, the planned trajectory and the placed obstacle.

    Parameters
    ----------
    robot : {"arm7", "planar4"}
    method : str, optional
        The modification method; it selects the trajectory engine (see :func:`engine_for_method`).
    """
    if robot not in SCENES:
        raise ModelError(f"robot must be one of the demo robots {tuple(SCENES)}, got {robot!r}")
    spec = SCENES[robot]
    rob = load_robot(spec.robot)
    q = np.array(spec.waypoints)
    if q.shape != (len(spec.times), rob.dof):
        raise ModelError(f"scene {robot!r}: waypoints have shape {q.shape}, expected "
                         f"({len(spec.times)}, {rob.dof})")
    if np.any(q < rob.lower) or np.any(q > rob.upper):
        raise ModelError(f"scene {robot!r}: a waypoint lies outside the joint limits")
    traj = plan(spec.times, q, engine=engine_for_method(method))
    centre = _place(rob, traj, spec)
    obstacle = _obstacle(spec, centre)
    return DemoSetup(spec, rob, traj, obstacle, Scene([obstacle]), centre, _obstacle_mesh(spec, centre))


# -- independent numbers -----------------------------------------------------------------------------------
def dense_clearance(robot: Robot, scene: Scene, traj: Trajectory, ts: np.ndarray, *,
                    label: str = "") -> np.ndarray:
    """Clearance [m] of ``traj`` at every time of ``ts`` (k,) with :func:`splineopt.proximity.clearance`."""
    out = np.empty(ts.size)
    qs = traj(ts)
    step = max(ts.size // 4, 1)
    for k, (t, q) in enumerate(zip(ts, qs)):
        out[k] = clearance(robot, scene, q, t=float(t))
        if label and (k + 1) % step == 0:
            logger.info("  clearance %s: %d / %d samples", label, k + 1, ts.size)
    return out


def _knot_rows(traj: Trajectory, res: AvoidResult) -> list[dict[str, Any]]:
    rows = []
    for k, m in zip(res.modified_knots, res.displacements):
        norm = float(np.linalg.norm(m))
        rows.append({"knot": int(k), "time_s": float(traj.times[k]), "displacement_rad": m.tolist(),
                     "norm_rad": norm, "norm_deg": math.degrees(norm)})
    return rows


def _knot_changes(old: Trajectory, new: Trajectory, knots: tuple[int, ...]) -> list[dict[str, Any]]:
    rows = []
    for k in knots:
        t = float(old.times[k])
        d = new(t) - old(t)
        rows.append({"knot": int(k), "time_s": t, "change_rad": d.tolist(),
                     "norm_rad": float(np.linalg.norm(d))})
    return rows


def _conflicts(report: CheckReport | None) -> list[dict[str, Any]]:
    if report is None:
        return []
    return [{"t_start_s": c.t_start, "t_end_s": c.t_end, "link": c.link, "obstacle": c.obstacle,
             "min_distance_m": c.min_distance} for c in report.conflicts]


def _build_report(st: DemoSetup, res: AvoidResult, *, method: str | None, criterion: str, margin: float,
                  ts: np.ndarray, before: np.ndarray, after: np.ndarray, wall: dict[str, float]) -> dict:
    spec, old, new = st.spec, st.trajectory, res.trajectory
    t_now, tn = spec.t_now, float(old.times[-1])
    live = ts >= t_now
    dq = new(ts) - old(ts)
    past = ts < t_now
    outside = past.copy()
    if res.changed_span is not None:
        a, b = res.changed_span
        outside |= (ts < a) | (ts > b)
    disp = res.displacements
    peaks = {key: {"before": np.degrees(np.abs(old(ts, nu)).max(axis=0)).tolist(),
                   "after": np.degrees(np.abs(new(ts, nu)).max(axis=0)).tolist()}
             for nu, key in ((1, "max_abs_velocity_deg_per_s"), (2, "max_abs_acceleration_deg_per_s2"))}
    i_b, i_a = int(np.argmin(np.where(live, before, np.inf))), int(np.argmin(np.where(live, after, np.inf)))
    return {
        "scene": {
            "robot": spec.robot, "dof": old.dof, "joint_names": list(st.robot.joint_names),
            "engine": old.engine, "method": method or "engine default", "criterion": criterion,
            "margin_m": margin, "t_now_s": t_now, "t_hit_s": spec.t_hit,
            "duration_s": tn - float(old.times[0]),
            "knot_times_s": old.times.tolist(), "waypoints_rad": np.array(spec.waypoints).tolist(),
            "obstacle": {"name": st.obstacle.name, "shape": spec.shape, "radius_m": spec.radius,
                         "length_m": spec.length, "centre_m": st.centre.tolist(),
                         "placed_against": spec.anchor, "side": spec.side, "depth_at_t_hit_m": spec.depth},
        },
        "status": res.status.name,
        "certified": bool(res.certified),
        "reason": res.reason,
        "iterations": res.iterations,
        "timings_ms": {k: 1e3 * v for k, v in res.timings.items()},
        "demo_timings_s": wall,
        "clearance_before": {
            "check_min_m": None if res.report is None else res.report.min_clearance,
            "dense_min_m": float(before[i_b]), "dense_min_time_s": float(ts[i_b]),
            "conflicts": _conflicts(res.report),
        },
        "clearance_after": {
            "avoid_min_m": res.min_clearance,
            "dense_min_m": float(after[i_a]), "dense_min_time_s": float(ts[i_a]),
        },
        "dense_samples": int(live.sum()),
        "knots_moved": _knot_rows(old, res),
        "affected_knots": [int(k) for k in res.affected_knots],
        "affected_knot_changes": _knot_changes(old, new, res.affected_knots),
        "max_displacement_per_joint_deg": (np.degrees(np.abs(disp).max(axis=0)).tolist() if disp.size
                                           else [0.0] * old.dof),
        "changed_span_s": None if res.changed_span is None else [float(x) for x in res.changed_span],
        "max_deviation_per_joint_deg": np.degrees(np.abs(dq).max(axis=0)).tolist(),
        "max_change_until_t_now_rad": float(np.abs(dq[past]).max()),
        "max_change_outside_span_rad": float(np.abs(dq[outside]).max()),
        "peaks": peaks,
    }


def _fmt(x: float | None, scale: float = 1.0, digits: int = 1) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x * scale:.{digits}f}"


def _markdown(rep: dict) -> str:
    sc, ob = rep["scene"], rep["scene"]["obstacle"]
    cb, ca = rep["clearance_before"], rep["clearance_after"]
    joints = sc["joint_names"]
    lines = [
        f"# splineopt demo: collision avoidance ({sc['robot']})", "",
        f"A {sc['dof']}-joint trajectory ({sc['engine']} engine, {len(sc['knot_times_s'])} waypoints over "
        f"{sc['duration_s']:g} s) is running when at t_now = {sc['t_now_s']:g} s a {ob['shape']} "
        f"(radius {ob['radius_m'] * 1e3:.0f} mm, centre {np.round(ob['centre_m'], 3).tolist()} m) appears "
        f"across its path: the original motion would cut {ob['depth_at_t_hit_m'] * 1e3:.0f} mm into it at "
        f"t = {sc['t_hit_s']:g} s.  `avoid()` (method {sc['method']}, criterion {sc['criterion']}, margin "
        f"{sc['margin_m'] * 1e3:g} mm) bends the trajectory ahead locally.", "",
        "## Result", "",
        "| | |", "|---|---|",
        f"| status | **{rep['status']}** |",
        f"| certified clear on [t_now, t_n] | {'yes' if rep['certified'] else 'no'} |",
    ]
    if rep["reason"]:
        lines.append(f"| reason | {rep['reason']} |")
    span = rep["changed_span_s"]
    moved = ", ".join("{} (t = {:g} s)".format(k["knot"], k["time_s"]) for k in rep["knots_moved"]) or "—"
    affected = ", ".join("{} ({:.2f}°)".format(k["knot"], math.degrees(k["norm_rad"]))
                         for k in rep["affected_knot_changes"]) or "—"
    span_txt = "—" if span is None else "({:.3f}, {:.3f}) s".format(*span)
    lines += [
        f"| QP iterations | {rep['iterations']} |",
        f"| knots moved | {moved} |",
        f"| knots whose value changed (‖change‖) | {affected} |",
        f"| changed span | {span_txt} |",
        f"| largest change on [t_0, t_now) | {rep['max_change_until_t_now_rad']:.3g} rad |",
        f"| largest change outside the changed span | {rep['max_change_outside_span_rad']:.3g} rad |",
        "", "## Clearance [mm] on [t_now, t_n]", "",
        "| | before | after |", "|---|---|---|",
        f"| certified check / avoid() (at its samples) | {_fmt(cb['check_min_m'], 1e3)} | "
        f"{_fmt(ca['avoid_min_m'], 1e3)} |",
        f"| dense sampling, {rep['dense_samples']} samples | {_fmt(cb['dense_min_m'], 1e3)} at "
        f"{cb['dense_min_time_s']:.3f} s | {_fmt(ca['dense_min_m'], 1e3)} at "
        f"{ca['dense_min_time_s']:.3f} s |",
        f"| margin | {sc['margin_m'] * 1e3:g} | {sc['margin_m'] * 1e3:g} |",
    ]
    if cb["conflicts"]:
        lines += ["", "Conflicts of the original trajectory:", "",
                  "| link | interval [s] | min distance [mm] |", "|---|---|---|"]
        row = "| {} | {:.3f} – {:.3f} | {:.1f} |"
        lines += [row.format(c["link"], c["t_start_s"], c["t_end_s"], c["min_distance_m"] * 1e3)
                  for c in cb["conflicts"]]
    lines += ["", "## Timings of avoid() [ms]", "", "| " + " | ".join(rep["timings_ms"]) + " |",
              "|" + "---|" * len(rep["timings_ms"]),
              "| " + " | ".join(f"{v:.2f}" for v in rep["timings_ms"].values()) + " |"]
    lines += ["", "## Displacements", "", "| knot | t [s] | ‖m‖ [rad] | ‖m‖ [deg] | "
              + " | ".join(f"{j} [deg]" for j in joints) + " |", "|" + "---|" * (4 + len(joints))]
    for k in rep["knots_moved"]:
        lines.append(f"| {k['knot']} | {k['time_s']:g} | {k['norm_rad']:.4f} | {k['norm_deg']:.2f} | "
                     + " | ".join(f"{math.degrees(x):.2f}" for x in k["displacement_rad"]) + " |")
    lines.append("| largest per joint |  |  |  | "
                 + " | ".join(f"{x:.2f}" for x in rep["max_displacement_per_joint_deg"]) + " |")
    lines.append("| largest trajectory deviation |  |  |  | "
                 + " | ".join(f"{x:.2f}" for x in rep["max_deviation_per_joint_deg"]) + " |")
    pk = rep["peaks"]
    lines += ["", "## Peaks over [t_0, t_n]", "", "| | " + " | ".join(joints) + " |",
              "|" + "---|" * (1 + len(joints))]
    for key, label in (("max_abs_velocity_deg_per_s", "max abs velocity [deg/s]"),
                       ("max_abs_acceleration_deg_per_s2", "max abs acceleration [deg/s²]")):
        for when in ("before", "after"):
            lines.append(f"| {label}, {when} | " + " | ".join(f"{x:.1f}" for x in pk[key][when]) + " |")
    lines += ["", "## Pictures", ""]
    lines += [f"![{name}]({name})" for name in FILES if name.endswith(".png")]
    return "\n".join(lines) + "\n"


# -- figures ---------------------------------------------------------------------------------------------
_OLD = dict(color="0.45", linestyle="--", linewidth=1.4)
_NEW_COLOR = "#1f6fb4"
_SPAN = dict(color="#f5b041", alpha=0.18, linewidth=0)
_NOW = dict(color="black", linestyle=":", linewidth=1.2)


def _figure(**kw: Any) -> Any:
    from matplotlib.figure import Figure

    return Figure(dpi=110, layout="constrained", **kw)


def _decorate(ax: Any, span: tuple[float, float] | None, t_now: float, times: np.ndarray) -> None:
    if span is not None:
        ax.axvspan(span[0], span[1], **_SPAN)
    ax.axvline(t_now, **_NOW)
    ax.set_xlim(times[0], times[-1])
    ax.set_xticks(times)
    ax.grid(True, color="0.92")


def _joint_figures(st: DemoSetup, res: AvoidResult, ts: np.ndarray, out: Path) -> list[Path]:
    old, new = st.trajectory, res.trajectory
    span, t_now, times = res.changed_span, st.spec.t_now, old.times
    names = st.robot.joint_names
    dof = old.dof
    ncols = 2
    nrows = (dof + ncols - 1) // ncols
    files = []
    quantities = (("position", "deg"), ("velocity", "deg/s"), ("acceleration", "deg/s²"))
    for nu, (qname, unit) in enumerate(quantities):
        fig = _figure(figsize=(11.0, 1.9 * nrows + 0.9))
        axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False).ravel()
        yo, yn = np.degrees(old(ts, nu)), np.degrees(new(ts, nu))
        for j in range(dof):
            ax = axes[j]
            _decorate(ax, span, t_now, times)
            ax.plot(ts, yo[:, j], label="before", **_OLD)
            ax.plot(ts, yn[:, j], label="after (avoid)", color=_NEW_COLOR, linewidth=1.6)
            if nu == 0:
                ax.plot(times, np.degrees(old.positions[:, j]), "o", color="0.3", markersize=3.5,
                        label="waypoints")
                ks = list(res.modified_knots)
                if ks:
                    ax.plot(times[ks], np.degrees(new(times[ks])[:, j]), "D", color="#c0392b", markersize=5,
                            label="moved knots")
            ax.set_ylabel(f"{names[j]} [{unit}]")
        for ax in axes[dof:]:
            ax.axis("off")
        for ax in axes[max(dof - ncols, 0):dof]:
            ax.set_xlabel("time [s]")
            ax.tick_params(labelbottom=True)
        handles, labels = axes[0].get_legend_handles_labels()
        from matplotlib.lines import Line2D
        from matplotlib.patches import Patch

        handles += [Patch(**{k: v for k, v in _SPAN.items() if k != "linewidth"}), Line2D([], [], **_NOW)]
        labels += ["changed span", f"t_now = {t_now:g} s"]
        if dof < nrows * ncols:
            axes[-1].legend(handles, labels, loc="center", fontsize=9, frameon=False)
        else:
            fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=9)
        fig.suptitle(f"Joint {qname} before and after avoid() ({st.spec.robot}, status {res.status.name})")
        path = out / f"joints_{qname}.png"
        fig.savefig(path)
        files.append(path)
    # the change itself
    fig = _figure(figsize=(11.0, 7.5))
    axes = fig.subplots(3, 1, sharex=True)
    colors = _joint_colors(dof)
    for nu, (qname, unit) in enumerate(quantities):
        ax = axes[nu]
        _decorate(ax, span, t_now, times)
        d = np.degrees(new(ts, nu) - old(ts, nu))
        for j in range(dof):
            ax.plot(ts, d[:, j], color=colors[j], linewidth=1.4, label=names[j])
        ax.axhline(0.0, color="0.6", linewidth=0.8)
        ax.set_ylabel(f"Δ {qname} [{unit}]")
    axes[0].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("Change of the trajectory (after − before): zero before t_now (dotted) and outside the "
                 "changed span (shaded)")
    path = out / "joints_change.png"
    fig.savefig(path)
    files.append(path)
    return files


def _joint_colors(n: int) -> list[Any]:
    from matplotlib import colormaps

    cmap = colormaps["tab10"]
    return [cmap(j % 10) for j in range(n)]


def _clearance_figure(st: DemoSetup, res: AvoidResult, ts: np.ndarray, before: np.ndarray, after: np.ndarray,
                      margin: float, out: Path) -> Path:
    t_now, times = st.spec.t_now, st.trajectory.times
    live = ts >= t_now
    fig = _figure(figsize=(11.0, 4.6))
    ax = fig.subplots()
    _decorate(ax, res.changed_span, t_now, times)
    ax.axvspan(times[0], t_now, color="0.93", linewidth=0, zorder=0)
    ax.text(0.5 * (times[0] + t_now), 0.97, "executed\n(no obstacle yet)", transform=ax.get_xaxis_transform(),
            ha="center", va="top", fontsize=9, color="0.4")
    b, a, t = before[live] * 1e3, after[live] * 1e3, ts[live]
    ax.plot(t, b, label="before", **_OLD)
    ax.plot(t, a, label=f"after: {res.status.name}, certified {'yes' if res.certified else 'no'}",
            color=_NEW_COLOR, linewidth=1.8)
    ax.fill_between(t, b, margin * 1e3, where=b < margin * 1e3, color="#e74c3c", alpha=0.25, linewidth=0,
                    label="closer than the margin (before)")
    ax.axhline(margin * 1e3, color="#27ae60", linestyle="-.", linewidth=1.3,
               label=f"margin {margin * 1e3:g} mm")
    ax.axhline(0.0, color="0.3", linewidth=0.8)
    for y, c, lab, off in ((b, "0.3", "before", (10, -4)), (a, _NEW_COLOR, "after", (-10, 10))):
        i = int(np.argmin(y))
        ax.plot(t[i], y[i], "o", color=c, markersize=5)
        ax.annotate(f"min {y[i]:.1f} mm ({lab})", (t[i], y[i]), textcoords="offset points", xytext=off,
                    fontsize=9, color=c, ha="left" if off[0] > 0 else "right",
                    bbox=dict(boxstyle="round,pad=0.2", facecolor="white", edgecolor="none", alpha=0.8))
    low = min(float(b.min()), float(a.min()), 0.0)
    top = max(150.0, 4.0 * margin * 1e3, 3.0 * abs(low))
    ax.set_ylim(low - 0.12 * (top - low), min(top, max(float(a.max()), float(b.max())) + 10.0))
    from matplotlib.patches import Patch

    handles, labels = ax.get_legend_handles_labels()
    if res.changed_span is not None:
        handles.append(Patch(color=_SPAN["color"], alpha=_SPAN["alpha"]))
        labels.append("changed span")
    ax.legend(handles, labels, loc="upper right", fontsize=9)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("clearance robot – obstacle [mm]")
    ax.set_title(f"Clearance before and after avoid() ({st.spec.robot}; {live.sum()} samples on "
                 f"[t_now, t_n], splineopt.proximity.clearance)")
    path = out / "clearance.png"
    fig.savefig(path)
    return path


def _element_meshes(robot: Robot) -> list[tuple[np.ndarray, np.ndarray]]:
    """Vertices (in the geometry frame) and triangles of every collision element's drawn surface: the
    convex hull of its bounding points, swept by its inflation radius (spheres, capsules)."""
    ball = trimesh.creation.icosphere(subdivisions=2, radius=1.0).vertices
    out = []
    for e in robot.elements:
        pts = np.asarray(e.points, float)
        if e.inflation > 0:
            pts = (pts[:, None, :] + e.inflation * ball[None, :, :]).reshape(-1, 3)
        hull = ConvexHull(pts)
        out.append((pts[hull.vertices], _reindex(hull)))
    return out


def _reindex(hull: ConvexHull) -> np.ndarray:
    lookup = {int(v): i for i, v in enumerate(hull.vertices)}
    return np.vectorize(lookup.__getitem__)(hull.simplices)


def _posed_links(robot: Robot, meshes: list, q: np.ndarray) -> list[tuple[str, np.ndarray, np.ndarray]]:
    """(link, world vertices, triangles) of every element at ``q``."""
    objs = robot.collision_objects(q)
    seen: dict[str, int] = {}
    out = []
    for e, (v, f) in zip(robot.elements, meshes):
        k = seen.get(e.link, 0)
        seen[e.link] = k + 1
        o = objs[e.link][k]
        R, p = np.asarray(o.getRotation()), np.asarray(o.getTranslation())
        out.append((e.link, v @ R.T + p, f))
    return out


def _shade(rgb: np.ndarray, normals: np.ndarray, alpha: float) -> np.ndarray:
    light = np.array([-0.4, -0.5, 0.77])
    light /= np.linalg.norm(light)
    k = 0.5 + 0.5 * np.clip(normals @ light, 0.0, 1.0)
    cols = np.clip(rgb[None, :] * k[:, None] + 0.12 * (1 - k[:, None]), 0.0, 1.0)
    return np.hstack([cols, np.full((len(cols), 1), alpha)])


def _triangles(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    tri = v[f]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    # outward: away from the body's centroid
    flip = np.einsum("ij,ij->i", nrm, tri.mean(axis=1) - v.mean(axis=0)) < 0
    nrm[flip] *= -1
    return tri, nrm


_LINK_RGB = (np.array([0.62, 0.71, 0.82]), np.array([0.80, 0.83, 0.88]))
_HIT_RGB = np.array([0.95, 0.55, 0.15])
_OBST_RGB = np.array([0.85, 0.20, 0.20])


def _approach_data(st: DemoSetup, traj: Trajectory, t: float, margin: float) -> dict[str, Any]:
    q = traj(t)
    prox = distances(st.robot, st.scene, q, t=t)
    best = min(prox, key=lambda p: p.distance)
    return {"q": q, "t": t, "prox": prox, "best": best, "margin": margin,
            "close": {p.link for p in prox if p.distance < margin}}


def _approach_figure(st: DemoSetup, res: AvoidResult, ts: np.ndarray, before: np.ndarray, after: np.ndarray,
                     margin: float, out: Path) -> Path:
    live = ts >= st.spec.t_now
    panels = []
    for label, traj, c in (("before", st.trajectory, before), ("after", res.trajectory, after)):
        i = int(np.argmin(np.where(live, c, np.inf)))
        panels.append((label, traj, _approach_data(st, traj, float(ts[i]), margin)))
    path_t = ts[live]
    anchor = st.spec.anchor
    paths = [np.array([st.robot.fk(q)[anchor][:3, 3] for q in traj(path_t[::4])]) for _, traj, _ in panels]
    meshes = _element_meshes(st.robot)
    if st.spec.view == "top":
        fig = _figure(figsize=(12.0, 6.0))
        axes = fig.subplots(1, 2, sharex=True, sharey=True)
    else:
        fig = _figure(figsize=(13.0, 6.6))
        axes = [fig.add_subplot(1, 2, k + 1, projection="3d") for k in range(2)]
    posed = [_posed_links(st.robot, meshes, d["q"]) for _, _, d in panels]
    allpts = np.vstack([v for p in posed for _, v, _ in p] + [st.mesh.vertices] + paths)
    for ax, (label, _, d), links, pth in zip(axes, panels, posed, paths):
        title = (f"{label}: closest approach at t = {d['t']:.2f} s\n"
                 f"clearance {d['best'].distance * 1e3:.1f} mm "
                 f"({d['best'].link}; margin {margin * 1e3:g} mm)")
        if st.spec.view == "top":
            _draw_top(ax, links, d, st, pth, paths)
        else:
            _draw_3d(ax, links, d, st, pth, paths, allpts)
        ax.set_title(title, fontsize=11)
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Line2D([], [], **_OLD), Line2D([], [], color=_NEW_COLOR, linewidth=1.6),
               Patch(color=_HIT_RGB), Patch(color=_OBST_RGB, alpha=0.55),
               Line2D([], [], color="black", marker="o", markersize=3, linewidth=1.2)]
    labels = [f"path of {anchor} on [t_now, t_n], before", "… after", "link closer than the margin",
              f"obstacle ({st.spec.shape})", "closest points"]
    if st.spec.view == "top":
        handles.append(Line2D([], [], color="black", linewidth=0.8))
        labels.append("obstacle + margin")
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), fontsize=9, frameon=False)
    fig.suptitle(f"{st.spec.robot}: the robot at its closest approach to the obstacle, "
                 "before and after avoid()")
    path = out / "closest_approach.png"
    fig.savefig(path)
    return path


def _draw_3d(ax: Any, links: list, d: dict, st: DemoSetup, pth: np.ndarray, paths: list[np.ndarray],
             allpts: np.ndarray) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    tris, cols = [], []
    for k, (link, v, f) in enumerate(links):
        tri, nrm = _triangles(v, f)
        rgb = _HIT_RGB if link in d["close"] else _LINK_RGB[k % 2]
        tris.append(tri)
        cols.append(_shade(rgb, nrm, 1.0))
    tri, nrm = _triangles(np.asarray(st.mesh.vertices), np.asarray(st.mesh.faces))
    tris.append(tri)
    cols.append(_shade(_OBST_RGB, nrm, 0.55))
    ax.computed_zorder = False
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    half = 0.5 * float((hi - lo).max()) * 1.02
    mid = 0.5 * (lo + hi)
    mid[2] = max(mid[2], half)  # keep the floor z = 0 at the bottom of the box
    fx = np.array([mid[0] - half, mid[0] + half])
    fy = np.array([mid[1] - half, mid[1] + half])
    floor = Poly3DCollection([[(fx[0], fy[0], 0), (fx[1], fy[0], 0), (fx[1], fy[1], 0), (fx[0], fy[1], 0)]],
                             facecolor=(0.9, 0.9, 0.88, 1.0), edgecolor="0.8", zorder=0)
    ax.add_collection3d(floor)
    coll = Poly3DCollection(np.vstack(tris), facecolors=np.vstack(cols), edgecolors="none", zorder=1)
    ax.add_collection3d(coll)
    for p, style in zip(paths, (_OLD, dict(color=_NEW_COLOR, linewidth=1.6))):
        ax.plot(p[:, 0], p[:, 1], p[:, 2], zorder=3, **style)
    b = d["best"]
    w = np.vstack([b.point_robot, b.point_obstacle])
    ax.plot(w[:, 0], w[:, 1], w[:, 2], "-", color="black", linewidth=1.5, zorder=4)
    ax.scatter(w[:, 0], w[:, 1], w[:, 2], color="black", s=10, zorder=4, depthshade=False)
    ax.set_xlim(*fx)
    ax.set_ylim(*fy)
    ax.set_zlim(mid[2] - half, mid[2] + half)
    ax.set_box_aspect((1, 1, 1))
    # look from the side, across the direction from the base to the obstacle
    c = st.centre
    ax.view_init(elev=24, azim=math.degrees(math.atan2(c[1], c[0])) - 60.0)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.tick_params(labelsize=8)


def _draw_top(ax: Any, links: list, d: dict, st: DemoSetup, pth: np.ndarray, paths: list[np.ndarray]) -> None:
    from matplotlib.patches import Circle, Polygon

    for k, (link, v, _) in enumerate(links):
        xy = v[:, :2]
        hull = ConvexHull(xy)
        rgb = _HIT_RGB if link in d["close"] else _LINK_RGB[k % 2] * 0.9
        ax.add_patch(Polygon(xy[hull.vertices], closed=True, facecolor=rgb, edgecolor="0.25", linewidth=0.8,
                             zorder=2))
    for joint in ("link1", "link2", "link3", "link4"):
        if joint in st.robot.link_names:
            p = st.robot.fk(d["q"])[joint][:2, 3]
            ax.plot(*p, "o", color="0.2", markersize=4, zorder=3)
    c = st.centre[:2]
    ax.add_patch(Circle(c, st.spec.radius, facecolor=(*_OBST_RGB, 0.45), edgecolor=_OBST_RGB, zorder=1))
    ax.add_patch(Circle(c, st.spec.radius + d["margin"], fill=False, zorder=1))
    for p, style in zip(paths, (_OLD, dict(color=_NEW_COLOR, linewidth=1.6))):
        ax.plot(p[:, 0], p[:, 1], zorder=4, **style)
    b = d["best"]
    w = np.vstack([b.point_robot, b.point_obstacle])
    ax.plot(w[:, 0], w[:, 1], "-o", color="black", linewidth=1.2, markersize=3, zorder=5)
    ax.set_aspect("equal")
    ax.grid(True, color="0.92")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


# -- the demo ------------------------------------------------------------------------------------------------
def run(out: str | Path = "splineopt-out/demo", *, robot: str = "arm7", method: str | None = None,
        margin: float = 0.02, criterion: str = "S") -> AvoidDemoResult:
    """Run the avoidance demo and write its report and pictures into ``out`` (created if needed).

    Parameters
    ----------
    out : str or Path
        Output directory.
    robot : {"arm7", "planar4"}
        The bundled scene (:data:`SCENES`).
    method : str, optional
        Modification method passed to :func:`splineopt.planner.avoid`; it also picks the trajectory
        engine (:func:`engine_for_method`).  Default: the B-spline engine's ``"optimal"``.
    margin : float
        Clearance to keep from the obstacle [m], >= 0.
    criterion : {"S", "minmax", "L2"}
        Objective of the optimal B-spline correction.

    Returns
    -------
    AvoidDemoResult
        ``ok`` says whether the avoided trajectory is certified clear; a failure status is reported
        (and logged as a warning), not raised.

    Raises
    ------
    ModelError, MethodError, DomainError
        Unknown robot or method, a negative or non-finite margin.
    """
    t_start = time.perf_counter()
    margin = as_float("margin", margin, minimum=0.0)
    engine_for_method(method)
    if robot not in SCENES:
        raise ModelError(f"robot must be one of the demo robots {tuple(SCENES)}, got {robot!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    wall: dict[str, float] = {}

    logger.info("[1/5] %s: planning through %d waypoints and placing the obstacle", robot,
                len(SCENES[robot].times))
    tc = time.perf_counter()
    st = setup(robot, method=method)
    wall["setup"] = time.perf_counter() - tc
    spec = st.spec
    logger.info("      %s of radius %.3f m at %s m, cutting %.0f mm into the path at t = %g s",
                spec.shape, spec.radius, np.round(st.centre, 3).tolist(), spec.depth * 1e3, spec.t_hit)

    logger.info("[2/5] avoid(): obstacle appears at t_now = %g s, margin %g m", spec.t_now, margin)
    tc = time.perf_counter()
    res = avoid(st.trajectory, st.robot, st.scene, margin=margin, method=method, criterion=criterion,
                t_now=spec.t_now)
    wall["avoid"] = time.perf_counter() - tc
    logger.info("      %s, certified %s, knots %s, %d QP iterations, %.1f ms", res.status.name, res.certified,
                list(res.modified_knots), res.iterations, 1e3 * res.timings["total"])
    if not res.ok:
        logger.warning("avoid() returned %s: %s", res.status.name, res.reason)

    logger.info("[3/5] dense clearance sampling before and after")
    tc = time.perf_counter()
    t0, tn = float(st.trajectory.times[0]), float(st.trajectory.times[-1])
    ts = np.linspace(t0, tn, DENSE_SAMPLES)
    live = ts >= spec.t_now
    before = np.full(ts.size, np.nan)
    after = np.full(ts.size, np.nan)
    before[live] = dense_clearance(st.robot, st.scene, st.trajectory, ts[live], label="before")
    after[live] = dense_clearance(st.robot, st.scene, res.trajectory, ts[live], label="after")
    wall["dense_clearance"] = time.perf_counter() - tc

    logger.info("[4/5] drawing")
    tc = time.perf_counter()
    files = _joint_figures(st, res, ts, out)
    files.append(_clearance_figure(st, res, ts, before, after, margin, out))
    files.append(_approach_figure(st, res, ts, before, after, margin, out))
    from .view import write_view  # the browser view (splineopt.view)

    files.append(Path(write_view(out / "view.html", st.robot, st.scene,
                                 {"original": st.trajectory, "modified": res.trajectory}, title=f"{robot} demo")))
    wall["figures"] = time.perf_counter() - tc

    logger.info("[5/5] writing the report")
    wall["total"] = time.perf_counter() - t_start
    rep = _build_report(st, res, method=method, criterion=criterion, margin=margin, ts=ts, before=before,
                        after=after, wall=wall)
    rep["files"] = [p.name for p in files] + ["report.md", "report.json"]
    md_path, json_path = out / "report.md", out / "report.json"
    md_path.write_text(_markdown(rep), encoding="utf-8")
    json_path.write_text(json.dumps(_plain(rep), indent=2, allow_nan=False), encoding="utf-8")
    files += [md_path, json_path]
    logger.info("%s: %s (certified %s), clearance %.1f -> %.1f mm; wrote %d files into %s in %.1f s", robot,
                res.status.name, "yes" if res.certified else "no",
                1e3 * rep["clearance_before"]["dense_min_m"],
                1e3 * rep["clearance_after"]["dense_min_m"], len(files), out, wall["total"])
    return AvoidDemoResult(out, st, res, rep, files)


def _plain(x: Any) -> Any:
    """``x`` with numpy scalars and arrays as Python values and non-finite floats as None (JSON null)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_plain(v) for v in (x.tolist() if isinstance(x, np.ndarray) else x)]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
