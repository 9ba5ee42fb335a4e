"""The obstacle rows of the planner's linearisation in one compiled call per witness
(:func:`._sweep_driver.link_rows_kernel`): each collision link's smallest distance to the obstacles and its
gradient in the joints, as :meth:`ProximityEngine.link_proximities` and :meth:`Robot.point_jacobian_at` give
them, on the robot / scene arrays of the sweep's compiled driver.

It applies where the driver's obstacle sweep does (every pair two convex vertex sets, a robot of one-dof
joints whose placements :func:`._sweep_driver.fk_kernel` gives); a witness where a pair touches or overlaps
(the depth is coal's) or a value is not finite is answered by the engine, as before.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from . import compiled_sweep
from .sweep import Sweep

__all__ = ["LinkRows", "link_rows", "USE_LINK_ROWS"]

#: whether the linearisation asks :class:`LinkRows` first (False: the engine only; the tests compare them)
USE_LINK_ROWS = True


class LinkRows:
    """The compiled obstacle rows of one (robot, scene) engine (:func:`link_rows` builds it)."""

    def __init__(self, eng: Any, packed: dict[str, Any], kernel: Any) -> None:
        self.eng = eng
        self.robot = eng.robot
        self._p = packed
        self._kernel = kernel
        self._elink = np.ascontiguousarray(self.robot.element_link, dtype=np.int64)
        self._n_links = len(self.robot.collision_links)
        self._d = np.zeros(self._n_links)
        self._g = np.zeros((self._n_links, self.robot.dof))
        self._Hp = np.zeros_like(packed["Hp"])
        self._versions: Any = None  # the static obstacles' versions when their poses were put in _Hp

    def rows(self, q: np.ndarray, t: float, within: float) -> list[tuple[float, np.ndarray]] | None:
        """``[(distance [m], gradient (dof,))]`` of every link closer than ``within`` [m] at (q, t), in the
        order of the robot's collision links; None where the engine must answer (see the module docstring)."""
        eng, p = self.eng, self._p
        scene = eng.scene
        versions = None if scene.moving else scene.versions()
        if versions is None or versions != self._versions:
            eng._update_pieces(t)  # moving obstacles at t; static ones wherever they are now
            for k, pose in enumerate(eng._piece_pose):
                self._Hp[k] = pose()
            self._versions = versions
        q = np.ascontiguousarray(q, dtype=np.float64)
        if self._kernel(q, p["F"], p["I"], p["lay"], eng.piece_centre, self._Hp, self._elink, self._n_links,
                        float(within), self._d, self._g) != 1:
            return None
        return [(float(d), self._g[li].copy()) for li, d in enumerate(self._d.tolist()) if d < within]


def link_rows(traj: Any, robot: Any, scene: Any, eng: Any) -> LinkRows | None:
    """The :class:`LinkRows` of ``eng`` (kept on it), or None where they do not apply."""
    if not (USE_LINK_ROWS and compiled_sweep.USE_DRIVER) or eng.n_pieces == 0:
        return None
    cache = eng._sweep_arrays
    got = cache.get("link_rows")
    if got is None:
        got = False
        drv = compiled_sweep._driver()
        sw = Sweep(traj, robot, scene, eng, 0.0, 1e-3, self_collision=False) if drv is not None else None
        if sw is not None and sw._loop is not None and sw._loop["kind"] == "obstacles" and not sw.slides:
            key = ("drive", "obstacles", sw.n_obs, 0)
            if key not in cache:
                cache[key] = sw._drive_arrays(drv)
            if cache[key] is not None:
                got = LinkRows(eng, cache[key], drv.link_rows_kernel)
        cache["link_rows"] = got
    return got or None
