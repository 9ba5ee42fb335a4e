"""``splineopt avoid`` and ``splineopt check`` on user files (a robot, a scene file, a trajectory file).

::

    splineopt avoid --robot arm.urdf --srdf arm.srdf --scene scene.yaml --trajectory traj.json \\
        --t-now 0.5 --margin 0.02 --out result/
    splineopt check --robot arm7 --scene scene.yaml --trajectory traj.csv

``--robot`` is a bundled model (``arm7``, ``planar4``) or a URDF path.  The trajectory is any file
:func:`splineopt.io.load` reads: a saved Trajectory (``.json``) is used as it is; sampled points (a
JointTrajectory in ``.json`` or ``.csv``) become the B-spline through them with their end velocities.

``avoid`` writes into ``--out``: ``trajectory.json`` (the result, loadable by :func:`splineopt.io.load`),
``report.md``, ``report.json``, ``clearance.png`` and ``view.html`` (:mod:`splineopt.demo.view`).  Exit codes:
:data:`EXIT_CODES` (0 when the result is certified clear), 2 for bad input (a one-line message, no
traceback).  ``check`` prints the certificate; exit 0 certified, 1 not certified, 8 incomplete.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from .planner.status import Status

__all__ = ["EXIT_CODES", "add_parsers", "run_avoid", "run_check"]

logger = logging.getLogger(__name__)

#: exit status of ``splineopt avoid`` per planner status
EXIT_CODES = {Status.CLEAR: 0, Status.MODIFIED: 0, Status.INFEASIBLE: 3, Status.START_IN_COLLISION: 4,
              Status.GOAL_IN_COLLISION: 5, Status.BUDGET_EXCEEDED: 6, Status.SOLVER_FAILED: 7,
              Status.CHECK_FAILED: 8}
#: exit status for input that cannot be used (a missing or malformed file, a bad option)
EXIT_INPUT = 2
#: exit status of ``splineopt check`` when the trajectory is not certified clear / the check is incomplete
EXIT_NOT_CERTIFIED, EXIT_INCOMPLETE = 1, 8
#: samples of the dense clearance curve of ``clearance.png``
DENSE_SAMPLES = 400

_EXAMPLE = """example:
  splineopt {cmd} --robot arm.urdf --srdf arm.srdf --scene scene.yaml --trajectory traj.json \\
      --t-now 0.5 --margin 0.02{out}

exit codes: {codes}; 2 bad input"""


def add_parsers(sub: Any) -> None:
    """Add the ``avoid`` and ``check`` sub-commands to the sub-parsers ``sub`` of the main parser."""
    codes = ", ".join(f"{v} {k.name}" for k, v in EXIT_CODES.items())
    for cmd, text in (("avoid", "bend a trajectory around a scene's obstacles (certified)"),
                      ("check", "certify a trajectory's clearance to a scene's obstacles")):
        epilog = _EXAMPLE.format(cmd=cmd, out=" --out result/" if cmd == "avoid" else "",
                                 codes=codes if cmd == "avoid" else "0 certified, 1 not certified, 8 incomplete")
        p = sub.add_parser(cmd, help=text, description=text, epilog=epilog,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        p.add_argument("--robot", required=True, metavar="{arm7,planar4,PATH.urdf}",
                       help="a bundled robot or a URDF file")
        p.add_argument("--srdf", default=None, metavar="PATH", help="the URDF's SRDF (allowed collision pairs)")
        p.add_argument("--trajectory", required=True, metavar="FILE", help="trajectory file (.json or .csv)")
        p.add_argument("--scene", required=True, metavar="FILE", help="scene file (.yaml or .json)")
        p.add_argument("--t-now", type=float, default=None, metavar="T",
                       help="the robot is at time T [s]; only [T, t_n] is changed / checked (default t_0)")
        p.add_argument("--margin", type=float, default=0.02, metavar="M", help="clearance to keep [m] (0.02)")
        if cmd == "avoid":
            p.add_argument("--out", default="splineopt-avoid", metavar="DIR",
                           help="output directory (default ./splineopt-avoid)")
        verbosity = p.add_mutually_exclusive_group()
        verbosity.add_argument("-q", "--quiet", action="store_true", help="log warnings and errors only")
        verbosity.add_argument("-v", "--verbose", action="store_true", help="log debug messages too")


def _inputs(args: argparse.Namespace) -> tuple[Any, Any, Any, float]:
    from . import io, models
    from .errors import InputError, ModelError
    from .geometry.robot import Robot
    from .trajectory import Trajectory, plan

    name = args.robot
    if name in models.available()["robots"]:
        if args.srdf is not None:
            raise InputError(f"--srdf: the bundled robot {name!r} has its own SRDF")
        robot = models.robot(name)
    else:
        path = Path(name)
        if path.suffix.lower() != ".urdf":
            raise ModelError(f"--robot: expected one of {models.available()['robots']} or a .urdf file, got {name!r}")
        if not path.is_file():
            raise ModelError(f"--robot: no such URDF file {name!r}")
        if args.srdf is not None and not Path(args.srdf).is_file():
            raise ModelError(f"--srdf: no such file {args.srdf!r}")
        robot = Robot.from_urdf(path, srdf=args.srdf)
    if not Path(args.scene).is_file():
        raise InputError(f"--scene: no such file {args.scene!r}")
    scene = io.load_scene(args.scene)
    if not Path(args.trajectory).is_file():
        raise InputError(f"--trajectory: no such file {args.trajectory!r}")
    data = io.load(args.trajectory)
    if isinstance(data, Trajectory):
        traj = data
    else:  # sampled points: the B-spline through them
        v = data.velocities
        given = v.shape == data.positions.shape and v.size > 0
        traj = plan(data.times, data.positions, engine="bspline", v0=v[0] if given else None,
                    vn=v[-1] if given else None)
    if traj.dof != robot.dof:
        raise InputError(f"--trajectory: {traj.dof} joints, but the robot {robot.name!r} has {robot.dof}")
    t_now = float(traj.times[0]) if args.t_now is None else float(args.t_now)
    return robot, scene, traj, t_now


def run_check(args: argparse.Namespace) -> int:
    """``splineopt check``: print the certificate; return the exit status."""
    from .geometry.certify import check

    robot, scene, traj, t_now = _inputs(args)
    rep = check(traj, robot, scene, margin=args.margin, t_span=(t_now, float(traj.times[-1])))
    print(f"certified clear: {'yes' if rep.certified else 'no'} (margin {args.margin} m on "
          f"[{rep.t_span[0]:g}, {rep.t_span[1]:g}] s; {rep.samples} samples, {1e3 * rep.compute_time:.1f} ms)")
    print(f"min clearance at the samples: {1e3 * rep.min_clearance:.2f} mm at t = {rep.min_clearance_time:.4g} s")
    for c in rep.conflicts:
        print(f"conflict: {c.link} / {c.obstacle} on [{c.t_start:.4g}, {c.t_end:.4g}] s, "
              f"min {1e3 * c.min_distance:.2f} mm" + ("" if c.depth_known else " (in collision, depth unknown)"))
    for a, b in rep.uncovered:
        print(f"uncovered (not proved): [{a:.4g}, {b:.4g}] s")
    if rep.reason:
        print(f"reason: {rep.reason}")
    if rep.certified:
        return 0
    return EXIT_NOT_CERTIFIED if rep.complete else EXIT_INCOMPLETE


def run_avoid(args: argparse.Namespace) -> int:
    """``splineopt avoid``: write the outputs into ``--out``; return the exit status."""
    from . import io
    from .demo.view import write_view
    from .geometry.queries import clearance
    from .planner import avoid

    robot, scene, traj, t_now = _inputs(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    res = avoid(traj, robot, scene, margin=args.margin, t_now=t_now)
    io.save(out / "trajectory.json", res.trajectory)
    ts = np.linspace(t_now, float(traj.times[-1]), DENSE_SAMPLES)
    before = np.array([clearance(robot, scene, q, t=float(t)) for q, t in zip(traj(ts), ts)])
    after = np.array([clearance(robot, scene, q, t=float(t)) for q, t in zip(res.trajectory(ts), ts)])
    rep = {
        "status": res.status.name, "certified": bool(res.certified), "reason": res.reason,
        "exit_code": EXIT_CODES[res.status], "robot": robot.name, "margin_m": args.margin, "t_now_s": t_now,
        "modified_knots": list(res.modified_knots), "changed_span_s": res.changed_span,
        "dense_min_clearance_m": {"before": float(before.min()), "after": float(after.min())},
        "iterations": res.iterations, "timings_s": res.timings,
        "inputs": {"robot": args.robot, "srdf": args.srdf, "scene": args.scene, "trajectory": args.trajectory},
        "files": ["trajectory.json", "report.md", "report.json", "clearance.png", "view.html"],
    }
    _clearance_png(out / "clearance.png", ts, before, after, args.margin, res)
    write_view(out / "view.html", robot, scene, {"original": traj, "modified": res.trajectory},
               t_span=(t_now, float(traj.times[-1])), title=f"splineopt avoid: {res.status.name}")
    (out / "report.json").write_text(json.dumps(_plain(rep), indent=2, allow_nan=False), encoding="utf-8")
    (out / "report.md").write_text(_markdown(rep), encoding="utf-8")
    print(f"{res.status.name}, certified {'yes' if res.certified else 'no'}: clearance "
          f"{1e3 * before.min():.1f} -> {1e3 * after.min():.1f} mm (dense); wrote 5 files into {out}")
    if res.reason:
        print(f"reason: {res.reason}")
    return EXIT_CODES[res.status]


def _plain(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, (np.generic,)):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def _markdown(rep: dict) -> str:
    d = rep["dense_min_clearance_m"]
    rows = [("status", f"**{rep['status']}**"), ("certified clear on [t_now, t_n]", "yes" if rep["certified"] else
            "no"), ("exit code", rep["exit_code"]), ("robot", rep["robot"]), ("margin", f"{rep['margin_m']} m"),
            ("t_now", f"{rep['t_now_s']} s"), ("modified knots", rep["modified_knots"] or "none"),
            ("dense min clearance before", f"{1e3 * d['before']:.2f} mm"),
            ("dense min clearance after", f"{1e3 * d['after']:.2f} mm"),
            ("avoid() time", f"{1e3 * rep['timings_s']['total']:.1f} ms")]
    if rep["reason"]:
        rows.append(("reason", rep["reason"]))
    lines = ["# splineopt avoid", "", "| | |", "|---|---|"] + [f"| {a} | {b} |" for a, b in rows]
    lines += ["", "![clearance](clearance.png)", "", "Open [view.html](view.html) in a browser for the 3-D view.", ""]
    return "\n".join(lines)


def _clearance_png(path: Path, ts: np.ndarray, before: np.ndarray, after: np.ndarray, margin: float,
                   res: Any) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 3.6), dpi=110)
    ax = fig.subplots()
    ax.plot(ts, 1e3 * before, color="0.55", label="input")
    ax.plot(ts, 1e3 * after, color="tab:blue", label=f"result: {res.status.name}")
    ax.axhline(1e3 * margin, color="tab:red", linestyle="--", linewidth=1, label="margin")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("clearance [mm]")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
