"""Independent distance oracles for the tests (no FCL, no coal): a sphere against the robot's convex hulls."""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy.spatial import ConvexHull


def hulls(robot) -> list[tuple[np.ndarray, np.ndarray, trimesh.Trimesh]]:
    """Per collision element: the half-spaces (A, b) of its convex hull (A x <= b inside) and the hull mesh."""
    out = []
    for e in robot.elements:
        assert e.inflation == 0.0  # the bundled robots: convex hulls / boxes without a swept radius
        h = ConvexHull(np.asarray(e.points, float))
        out.append((h.equations[:, :3], -h.equations[:, 3], trimesh.Trimesh(h.points, h.simplices)))
    return out


def sphere_clearance(robot, element_hulls, q, core: np.ndarray, radius: float, exact_below: float) -> float:
    """Clearance [m] between the robot at q and a sphere (centre ``core``, ``radius``): exact where it is
    below ``exact_below``; above it, a lower bound that is itself above ``exact_below`` (a supporting plane
    of the hull), which is all a margin test needs.  Inside a hull the plane bound is minus the depth."""
    objs = robot.collision_objects(q)
    seen: dict[str, int] = {}
    best = math.inf
    for e, (A, b, mesh) in zip(robot.elements, element_hulls):
        i = seen.get(e.link, 0)
        seen[e.link] = i + 1
        R, p = np.asarray(objs[e.link][i].getRotation()), np.asarray(objs[e.link][i].getTranslation())
        x = R.T @ (core - p)  # the sphere's centre in the element frame
        bound = float((A @ x - b).max())  # <= the distance outside, = minus the depth inside
        if bound - radius > exact_below or bound <= 0.0:
            d = bound
        else:
            _, dist, _ = trimesh.proximity.closest_point(mesh, x[None, :])
            d = float(dist[0])
        best = min(best, d - radius)
    return best
