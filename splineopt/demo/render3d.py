"""The avoidance demo's closest-approach figure: a headless 3-D render of the links' collision geometry
and the obstacle, before and after (a top view for the planar arm)."""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from ..geometry.queries import distances
from ..geometry.robot import Robot
from ..planner import AvoidResult
from ..trajectory import Trajectory
from .figures import NEW_COLOR, OLD_STYLE, new_figure
from .scenes import DemoSetup

logger = logging.getLogger(__name__)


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


def approach_figure(st: DemoSetup, res: AvoidResult, ts: np.ndarray, before: np.ndarray, after: np.ndarray,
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
        fig = new_figure(figsize=(12.0, 6.0))
        axes = fig.subplots(1, 2, sharex=True, sharey=True)
    else:
        fig = new_figure(figsize=(13.0, 6.6))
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

    handles = [Line2D([], [], **OLD_STYLE), Line2D([], [], color=NEW_COLOR, linewidth=1.6),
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
    for p, style in zip(paths, (OLD_STYLE, dict(color=NEW_COLOR, linewidth=1.6))):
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
    for p, style in zip(paths, (OLD_STYLE, dict(color=NEW_COLOR, linewidth=1.6))):
        ax.plot(p[:, 0], p[:, 1], zorder=4, **style)
    b = d["best"]
    w = np.vstack([b.point_robot, b.point_obstacle])
    ax.plot(w[:, 0], w[:, 1], "-o", color="black", linewidth=1.2, markersize=3, zorder=5)
    ax.set_aspect("equal")
    ax.grid(True, color="0.92")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
