"""The avoidance demo's report: the content of ``report.json`` and its Markdown rendering."""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from ..geometry.reports import CheckReport
from ..planner import AvoidResult
from ..trajectory import Trajectory
from .scenes import DemoSetup

logger = logging.getLogger(__name__)

#: the files :func:`run` writes
FILES = ("report.md", "report.json", "joints_position.png", "joints_velocity.png", "joints_acceleration.png",
         "joints_change.png", "clearance.png", "closest_approach.png", "view.html")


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


def build_report(st: DemoSetup, res: AvoidResult, *, method: str | None, criterion: str, margin: float,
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


def markdown(rep: dict) -> str:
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
