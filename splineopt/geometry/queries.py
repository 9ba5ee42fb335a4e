"""The public distance queries: per-link closest pairs, the clearance of one configuration, the robot's
distance to itself.  They validate their input and run on the cached engine of
:mod:`splineopt.geometry.proximity` (see its docstring for backends and signed distances)."""

from __future__ import annotations

import math
from typing import Any

import fcl
import numpy as np

from .._validation import as_float
from ..errors import CollisionBackendError, InputError, MethodError
from .obstacles import Scene, as_scene
from .proximity import Proximity, ProximityEngine, engine_for
from .robot import Robot

__all__ = ["distances", "clearance", "self_clearance"]


def distances(robot: Robot, scene: Scene, q: Any, *, t: float = 0.0) -> list[Proximity]:
    """The closest obstacle of every collision link at configuration ``q``.

    Parameters
    ----------
    robot : Robot
    scene : Scene
    q : array_like, shape (dof,)
        Joint positions [rad] / [m] within the limits.
    t : float
        Time [s] at which moving obstacles are placed.

    Returns
    -------
    list of Proximity
        One per collision link (in ``robot.collision_links`` order), world frame.
    """
    if not isinstance(robot, Robot):
        raise InputError(f"robot must be a splineopt.Robot, got {type(robot).__name__}")
    sc = as_scene(scene)
    qv = robot.check_q(q)
    tt = as_float("t", t)
    if len(sc) == 0:
        return []
    return engine_for(robot, sc).link_proximities(qv, tt)


def clearance(robot: Robot, scene: Scene, q: Any, *, t: float = 0.0, method: str = "spheres") -> float:
    """The smallest signed distance [m] between the robot at ``q`` and the scene at time ``t`` [s].

    A penetration with unknown depth (a BVH mesh) gives 0.0 (see the module docstring).  ``method``:
    ``"spheres"`` (default, bounding-sphere pruning), ``"loop"`` (every pair through FCL) or
    ``"broadphase"`` (FCL's dynamic AABB tree of the scene, one tree query per robot element; when a BVH
    mesh is involved every penetration is reported as 0.0 there, since the tree does not say which pair).
    """
    if not isinstance(robot, Robot):
        raise InputError(f"robot must be a splineopt.Robot, got {type(robot).__name__}")
    sc = as_scene(scene)
    qv = robot.check_q(q)
    tt = t if type(t) is float and math.isfinite(t) else as_float("t", t)
    if len(sc) == 0:
        return float("inf")
    eng = engine_for(robot, sc)
    if method == "spheres":
        return eng.clearance(qv, tt)
    eng.set_state(qv, tt)  # places the robot and the scene for the queries below
    if method == "loop":
        return min(eng.exact(e, p)[0] for e in range(eng.n_elements) for p in range(eng.n_pieces))
    if method == "broadphase":
        return _broadphase_min(eng)
    raise MethodError(f"method must be 'spheres', 'loop' or 'broadphase', got {method!r}")


def _broadphase_min(eng: ProximityEngine) -> float:
    manager = eng.scene.manager
    unsigned, signed = eng.request, eng.signed_request
    all_known = bool(np.all(eng.depth_known))

    def callback(o1: Any, o2: Any, data: list) -> tuple[bool, float]:
        # o2 is the robot element: the same argument order as the other methods
        d = fcl.distance(o2, o1, unsigned, fcl.DistanceResult())
        eng.queries += 1
        if d <= 0.0:
            d = fcl.distance(o2, o1, signed, fcl.DistanceResult()) if all_known else 0.0
            eng.queries += 1
        if not math.isfinite(d):
            raise CollisionBackendError(f"FCL returned a non-finite distance ({d}) in the broadphase")
        if d < data[0]:
            data[0] = d
        return False, data[0]

    best = np.inf
    for e in range(eng.n_elements):
        obj = eng.robot.placed_object(e)
        data = [best]
        manager.distance(obj, data, callback)
        best = min(best, data[0])
    return float(best)


def self_clearance(robot: Robot, q: Any) -> tuple[float, str | None, str | None]:
    """Smallest distance [m] between non-adjacent links of the robot at ``q`` (dof,).

    Pairs of links joined by a URDF joint (and elements of the same link) are excluded.  Returns
    ``(distance, link_a, link_b)``; ``(inf, None, None)`` when there is no pair to check.  A penetration
    involving a BVH mesh gives 0.0 (depth unknown).
    """
    qv = robot.check_q(q)
    robot.place(qv)
    unsigned = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=False)
    signed = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=True)
    best: tuple[float, str | None, str | None] = (math.inf, None, None)
    placed: set[int] = set()
    for a, b in robot.self_pairs():
        for k in (a, b):
            if k not in placed:
                robot.placed_object(k)
                placed.add(k)
        oa, ob = robot._objects[a], robot._objects[b]
        d = fcl.distance(oa, ob, unsigned, fcl.DistanceResult())
        if d <= 0.0:
            known = robot.elements[a].depth_known and robot.elements[b].depth_known
            d = fcl.distance(oa, ob, signed, fcl.DistanceResult()) if known else 0.0
        if not math.isfinite(d):
            raise CollisionBackendError(f"FCL returned a non-finite self-distance ({d})")
        if d < best[0]:
            best = (float(d), robot.elements[a].link, robot.elements[b].link)
    return best
