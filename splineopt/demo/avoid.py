"""The obstacle-avoidance demo, ``splineopt demo``.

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
    clearance over time before and after (dense sampling with :func:`splineopt.clearance`), with
    the margin line;
``closest_approach.png``
    the robot at its closest approach to the obstacle, before and after: a headless 3-D render of the
    links' collision geometry and the obstacle (a top view for the planar arm);
``view.html``
    a self-contained 3-D view in the browser of the robot along the original and the modified trajectory
    (:mod:`splineopt.demo.view`).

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

from .._validation import as_float
from ..errors import ModelError
from ..planner import AvoidResult, avoid
from .figures import clearance_figure, joint_figures
from .render3d import approach_figure
from .report import FILES, build_report, markdown
from .scenes import DENSE_SAMPLES, SCENES, DemoScene, DemoSetup, dense_clearance, engine_for_method, setup
from .view import write_view

__all__ = ["DemoScene", "SCENES", "DemoSetup", "AvoidDemoResult", "setup", "engine_for_method", "run",
           "FILES", "dense_clearance"]

logger = logging.getLogger(__name__)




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
    files = joint_figures(st, res, ts, out)
    files.append(clearance_figure(st, res, ts, before, after, margin, out))
    files.append(approach_figure(st, res, ts, before, after, margin, out))
    files.append(Path(write_view(out / "view.html", st.robot, st.scene,
                                 {"original": st.trajectory, "modified": res.trajectory}, title=f"{robot} demo")))
    wall["figures"] = time.perf_counter() - tc

    logger.info("[5/5] writing the report")
    wall["total"] = time.perf_counter() - t_start
    rep = build_report(st, res, method=method, criterion=criterion, margin=margin, ts=ts, before=before,
                        after=after, wall=wall)
    rep["files"] = [p.name for p in files] + ["report.md", "report.json"]
    md_path, json_path = out / "report.md", out / "report.json"
    md_path.write_text(markdown(rep), encoding="utf-8")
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
