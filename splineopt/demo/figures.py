"""The avoidance demo's 2-D figures (joints before and after, the change, clearance over time), drawn on
matplotlib's Agg canvas without pyplot's global state."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from ..planner import AvoidResult
from .scenes import DemoSetup

logger = logging.getLogger(__name__)


# -- figures ---------------------------------------------------------------------------------------------
OLD_STYLE = dict(color="0.45", linestyle="--", linewidth=1.4)
NEW_COLOR = "#1f6fb4"
_SPAN = dict(color="#f5b041", alpha=0.18, linewidth=0)
_NOW = dict(color="black", linestyle=":", linewidth=1.2)


def new_figure(**kw: Any) -> Any:
    from matplotlib.figure import Figure

    return Figure(dpi=110, layout="constrained", **kw)


def _decorate(ax: Any, span: tuple[float, float] | None, t_now: float, times: np.ndarray) -> None:
    if span is not None:
        ax.axvspan(span[0], span[1], **_SPAN)
    ax.axvline(t_now, **_NOW)
    ax.set_xlim(times[0], times[-1])
    ax.set_xticks(times)
    ax.grid(True, color="0.92")


def joint_figures(st: DemoSetup, res: AvoidResult, ts: np.ndarray, out: Path) -> list[Path]:
    old, new = st.trajectory, res.trajectory
    span, t_now, times = res.changed_span, st.spec.t_now, old.times
    names = st.robot.joint_names
    dof = old.dof
    ncols = 2
    nrows = (dof + ncols - 1) // ncols
    files = []
    quantities = (("position", "deg"), ("velocity", "deg/s"), ("acceleration", "deg/s²"))
    for nu, (qname, unit) in enumerate(quantities):
        fig = new_figure(figsize=(11.0, 1.9 * nrows + 0.9))
        axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False).ravel()
        yo, yn = np.degrees(old(ts, nu)), np.degrees(new(ts, nu))
        for j in range(dof):
            ax = axes[j]
            _decorate(ax, span, t_now, times)
            ax.plot(ts, yo[:, j], label="before", **OLD_STYLE)
            ax.plot(ts, yn[:, j], label="after (avoid)", color=NEW_COLOR, linewidth=1.6)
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
    fig = new_figure(figsize=(11.0, 7.5))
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


def clearance_figure(st: DemoSetup, res: AvoidResult, ts: np.ndarray, before: np.ndarray, after: np.ndarray,
                      margin: float, out: Path) -> Path:
    t_now, times = st.spec.t_now, st.trajectory.times
    live = ts >= t_now
    fig = new_figure(figsize=(11.0, 4.6))
    ax = fig.subplots()
    _decorate(ax, res.changed_span, t_now, times)
    ax.axvspan(times[0], t_now, color="0.93", linewidth=0, zorder=0)
    ax.text(0.5 * (times[0] + t_now), 0.97, "executed\n(no obstacle yet)", transform=ax.get_xaxis_transform(),
            ha="center", va="top", fontsize=9, color="0.4")
    b, a, t = before[live] * 1e3, after[live] * 1e3, ts[live]
    ax.plot(t, b, label="before", **OLD_STYLE)
    ax.plot(t, a, label=f"after: {res.status.name}, certified {'yes' if res.certified else 'no'}",
            color=NEW_COLOR, linewidth=1.8)
    ax.fill_between(t, b, margin * 1e3, where=b < margin * 1e3, color="#e74c3c", alpha=0.25, linewidth=0,
                    label="closer than the margin (before)")
    ax.axhline(margin * 1e3, color="#27ae60", linestyle="-.", linewidth=1.3,
               label=f"margin {margin * 1e3:g} mm")
    ax.axhline(0.0, color="0.3", linewidth=0.8)
    for y, c, lab, off in ((b, "0.3", "before", (10, -4)), (a, NEW_COLOR, "after", (-10, 10))):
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
                 f"[t_now, t_n], splineopt.clearance)")
    path = out / "clearance.png"
    fig.savefig(path)
    return path
