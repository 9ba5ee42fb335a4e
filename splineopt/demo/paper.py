"""The illustrative example of the paper's section 4, reproduced with every engine and every method.

One joint passes q = [120, 60, 80, 120, 0] deg at t = [0, 2, 5, 8, 10] s with v_0 = v_4 = 0.  The demo

(a) plans it with every engine and plots position, velocity and acceleration (engines overlaid), with a
    metrics table (math.md §5);
(b) moves the third knot (index 2): the small change q_2 := 90 deg and the large change q_2 := 130 deg, and
    draws the paper's figures 1-6 — the B-spline corrections (one-point eq. 11 for the small change, the
    three-point eq. 16 for the large one, and the optimal corrections of math.md §4) against the combined
    cubic + trig3 and cubic + trig4 patches of section 3.2 — with a metrics table of every method.

The library works in radians; the demo converts the paper's degrees on the way in and plots and tabulates
in degrees.  Figures are drawn with matplotlib's Agg canvas (headless; pyplot's global state is not used).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import MethodError
from ..metrics import compute_metrics, metrics_table, write_csv
from ..trajectory import ENGINES, Trajectory, plan

__all__ = ["PAPER_TIMES", "PAPER_POSITIONS_DEG", "CHANGES_DEG", "KNOT", "DemoResult", "run"]

logger = logging.getLogger(__name__)

#: knot times of the example [s]
PAPER_TIMES = (0.0, 2.0, 5.0, 8.0, 10.0)
#: positions of the example [deg]
PAPER_POSITIONS_DEG = (120.0, 60.0, 80.0, 120.0, 0.0)
#: the modified knot (the paper's "third knot", q_2)
KNOT = 2
#: new value of q_2 [deg] for the small and the large change
CHANGES_DEG = {"small": 90.0, "large": 130.0}

#: columns of the markdown tables (the CSV files hold every column)
TABLE_COLUMNS = (
    "method", "overshoot [deg]", "max |v| [deg/s]", "max |a| [deg/s²]", "max |j| [deg/s³]",
    "span max |v| [deg/s]", "span max |a| [deg/s²]", "dev [deg]", "∫j² [deg²/s⁵]", "changed span [s]",
    "segments touched", "control points moved", "note",
)

_QUANTITIES = (("position", "position [deg]"), ("velocity", "velocity [deg/s]"),
               ("acceleration", "acceleration [deg/s²]"))

#: samples of the plotted curves over [0, 10] s
_PLOT_SAMPLES = 1001
#: curves closer than this [rad, rad/s, rad/s²] on the plot grid are drawn as one
_COINCIDE_ATOL = 1e-9


@dataclass
class DemoResult:
    """What :func:`run` produced.

    Attributes
    ----------
    out : Path
        The output directory.
    tables : dict of str to str
        Markdown tables by name: ``"engines"``, ``"small"``, ``"large"``.
    rows : dict of str to list of dict
        The table rows (full precision) by the same names.
    files : list of Path
        Every file written (PNG figures, ``*.md``, ``*.csv``).
    """

    out: Path
    tables: dict[str, str] = field(default_factory=dict)
    rows: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)


def _paper_data() -> tuple[np.ndarray, np.ndarray]:
    return np.array(PAPER_TIMES), np.radians(np.array(PAPER_POSITIONS_DEG))[:, None]


# -- the modifications of part (b) ----------------------------------------------------------------------
#: (label, engine of the base trajectory, method, criterion) in table order
_METHODS: tuple[tuple[str, str, str, str], ...] = (
    ("global recompute (cubic)", "cubic", "recompute", "S"),
    ("quintic patch", "cubic", "quintic", "S"),
    ("cubic + trig3", "cubic", "trig3", "S"),
    ("cubic + trig4", "cubic", "trig4", "S"),
    ("B-spline one-point (eq. 11)", "bspline", "one-point", "S"),
    ("B-spline three-point (eq. 16)", "bspline", "three-point", "S"),
    ("B-spline optimal S", "bspline", "optimal", "S"),
    ("B-spline optimal minmax", "bspline", "optimal", "minmax"),
    ("B-spline optimal L2", "bspline", "optimal", "L2"),
    ("B-spline five-point (Theorem 1)", "bspline", "five-point", "S"),
)


def _modifications(bases: dict[str, Trajectory], q_new: np.ndarray) -> tuple[dict, list[dict[str, Any]]]:
    """Apply every method; return the trajectories by label and the table rows."""
    q_old = bases["cubic"].positions
    disp = q_new[KNOT] - q_old[KNOT]
    trajs: dict[str, Trajectory] = {}
    rows = []
    for label, engine, method, criterion in _METHODS:
        base = bases[engine]
        try:
            new = base.modify(KNOT, disp, method=method, criterion=criterion)
        except MethodError as exc:
            if method != "five-point":
                raise
            # Theorem 1 holds for 4 <= i <= n-4 only; the 5-knot example has none such knot
            logger.info("%s: not applicable: %s", label, exc)
            rows.append({"method": label, "note": f"not applicable: needs 4 <= i <= n-4, here i = {KNOT}, "
                                                  f"n = {base.n_segments} (library: {exc})"})
            continue
        trajs[label] = new
        note = ""
        if engine == "bspline":
            corr = base.correction(KNOT, method=method, criterion=criterion)
            w = ", ".join(f"{x:.4g}" for x in corr.weights)
            note = f"weights ({w}) on control rows {corr.indices.tolist()}"
        met = compute_metrics(new, waypoints=q_new, modified=[KNOT], reference=base)
        rows.append(met.as_row(label, angle_unit="deg", note=note))
        logger.info("%s: done", label)
    return trajs, rows


# -- figures --------------------------------------------------------------------------------------------
_STYLES = {
    "original": dict(color="0.55", linestyle=":", linewidth=1.6),
    "bspline": dict(color="tab:blue", linestyle="-", linewidth=1.8),
    "cubic": dict(color="tab:orange", linestyle="--", linewidth=1.8),
    "trig3": dict(color="tab:green", linestyle="-", linewidth=1.6),
    "trig4": dict(color="tab:red", linestyle="-.", linewidth=1.6),
    "cubic + trig3": dict(color="tab:green", linestyle="-", linewidth=1.8),
    "cubic + trig4": dict(color="tab:red", linestyle="--", linewidth=1.8),
    "paper": dict(color="tab:blue", linestyle="-", linewidth=2.0),
    "B-spline optimal S": dict(color="tab:purple", linestyle="-.", linewidth=1.5),
    "B-spline optimal minmax": dict(color="tab:brown", linestyle=(0, (5, 2, 1, 2, 1, 2)), linewidth=1.5),
    "B-spline optimal L2": dict(color="tab:olive", linestyle=(0, (1, 1)), linewidth=1.8),
}


def _merge_coinciding(curves: Sequence[tuple[str, Trajectory, dict]]) -> list[tuple[str, Trajectory, dict]]:
    """Merge curves that coincide (to rounding, in y, y' and y'') into one legend entry "a = b = c"."""
    t = np.linspace(PAPER_TIMES[0], PAPER_TIMES[-1], _PLOT_SAMPLES)
    merged: list[list[Any]] = []
    for label, traj, style in curves:
        for entry in merged:
            other = entry[1]
            if all(np.allclose(traj(t, nu), other(t, nu), rtol=0.0, atol=_COINCIDE_ATOL) for nu in range(3)):
                entry[0].append(label)
                break
        else:
            merged.append([[label], traj, style])
    out = []
    for labels, traj, style in merged:
        if len(labels) == 1:
            out.append((labels[0], traj, style))
            continue
        common = "B-spline optimal " if all(lab.startswith("B-spline optimal ") for lab in labels) else ""
        names = [lab[len(common):] for lab in labels]
        out.append((common + " = ".join(names) + " (coincide)", traj, style))
    return out


def new_figure(curves: Sequence[tuple[str, Trajectory, dict]], nu: int, ylabel: str, title: str,
            path: Path, waypoints: np.ndarray | None) -> Path:
    from matplotlib.figure import Figure  # imported here: matplotlib is needed by the demo only

    t = np.linspace(PAPER_TIMES[0], PAPER_TIMES[-1], _PLOT_SAMPLES)
    fig = Figure(figsize=(10.0, 4.8), dpi=110, layout="constrained")
    ax = fig.add_subplot()
    for label, traj, style in curves:
        ax.plot(t, np.degrees(traj(t, nu)[:, 0]), label=label, **style)
    if waypoints is not None:
        ax.plot(PAPER_TIMES, np.degrees(waypoints[:, 0]), "ko", markersize=5, label="waypoints", zorder=5)
    for tk in PAPER_TIMES:
        ax.axvline(tk, color="0.85", linewidth=0.8, zorder=0)
    ax.axhline(0.0, color="0.7", linewidth=0.8, zorder=0)
    ax.set_xlim(PAPER_TIMES[0], PAPER_TIMES[-1])
    ax.set_xticks(PAPER_TIMES)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, axis="y", color="0.92")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.savefig(path)
    logger.info("wrote %s", path)
    return path


def _write_table(result: DemoResult, name: str, title: str, rows: list[dict[str, Any]]) -> None:
    md = f"### {title}\n\n" + metrics_table(rows, columns=TABLE_COLUMNS)
    result.tables[name] = md
    result.rows[name] = rows
    md_path = result.out / f"table_{name}.md"
    md_path.write_text(md, encoding="utf-8")
    result.files += [md_path, write_csv(rows, result.out / f"table_{name}.csv")]


def run(out: str | Path = "splineopt-out") -> DemoResult:
    """Reproduce the paper's section 4 into the directory ``out`` (created if needed).

    Writes ``engines_{position,velocity,acceleration}.png``, ``fig1..fig6_*.png`` (figures 1-3: the small
    change q_2 := 90 deg, 4-6: the large change q_2 := 130 deg), and ``table_{engines,small,large}.{md,csv}``.

    Returns
    -------
    DemoResult
    """
    result = DemoResult(out=Path(out))
    result.out.mkdir(parents=True, exist_ok=True)
    t, q = _paper_data()

    # (a) every engine
    logger.info("planning the example with every engine")
    planned = {e: plan(t, q, engine=e, v0=[0.0], vn=[0.0]) for e in ENGINES}
    rows = [compute_metrics(tr).as_row(e, angle_unit="deg") for e, tr in planned.items()]
    _write_table(result, "engines", "Section 4 example, every engine (v0 = vn = 0)", rows)
    curves = _merge_coinciding([(e, planned[e], _STYLES[e]) for e in ENGINES])
    for nu, (qname, ylabel) in enumerate(_QUANTITIES):
        path = result.out / f"engines_{qname}.png"
        result.files.append(new_figure(curves, nu, ylabel, f"Section 4 example: {qname} of every engine", path,
                                    q if nu == 0 else None))

    # (b) the small and the large change of q_2
    bases = {"cubic": planned["cubic"], "bspline": planned["bspline"]}
    fig_no = 1
    for name, new_deg in CHANGES_DEG.items():
        logger.info("%s change: q_%d := %g deg", name, KNOT, new_deg)
        q_new = np.array(q)
        q_new[KNOT] = math.radians(new_deg)
        trajs, rows = _modifications(bases, q_new)
        _write_table(result, name, f"{name.capitalize()} change q_{KNOT} := {new_deg:g} deg "
                                   "(dev over the untouched knots; span values over the changed span)", rows)
        paper_label = "B-spline one-point (eq. 11)" if name == "small" else "B-spline three-point (eq. 16)"
        curves = [("original (cubic = B-spline)", planned["cubic"], _STYLES["original"]),
                  (paper_label, trajs[paper_label], _STYLES["paper"]),
                  ("cubic + trig3", trajs["cubic + trig3"], _STYLES["cubic + trig3"]),
                  ("cubic + trig4", trajs["cubic + trig4"], _STYLES["cubic + trig4"])]
        curves += [(lab, trajs[lab], _STYLES[lab]) for lab in
                   ("B-spline optimal S", "B-spline optimal minmax", "B-spline optimal L2")]
        curves = _merge_coinciding(curves)
        for nu, (qname, ylabel) in enumerate(_QUANTITIES):
            title = f"Fig. {fig_no}: {qname}, {name} change q$_{KNOT}$ := {new_deg:g}°"
            path = result.out / f"fig{fig_no}_{name}_{qname}.png"
            result.files.append(new_figure(curves, nu, ylabel, title, path, q_new if nu == 0 else None))
            fig_no += 1
    logger.info("wrote %d files into %s", len(result.files), result.out)
    return result
