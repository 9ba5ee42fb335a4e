"""What a :class:`~splineopt.planner.Planner` keeps of its scene between calls: scene changes (an obstacle
appears, moves or goes away), sub-scenes of some obstacles, and the certificates of
:mod:`splineopt.planner.certificates` -- :meth:`SceneKeeping.prepare` makes them, :meth:`Planner.avoid`
reads and extends them.

:class:`SceneKeeping` is a mix-in of the Planner; it reads the planner's ``robot``, ``scene``, ``margin``,
``time_tol``, ``self_collision``, ``self_margin``, ``certificates``, ``_subscenes`` and ``_clock``.
"""

from __future__ import annotations

import operator
import weakref
from typing import Any

import numpy as np

from .._validation import as_float
from ..errors import DomainError, InputError, ShapeError
from ..geometry.certify import check, set_up
from ..geometry.hierarchy import SweptSpheres
from ..geometry.obstacles import as_scene
from ..trajectory import Trajectory
from .bands import BAND_MIN_KNOTS, BAND_PAD, BAND_PROFILES, band_method

__all__ = ["SceneKeeping"]


class SceneKeeping:
    """Scene changes, sub-scenes and certificates of the planner (see the module docstring)."""

    def set_scene(self, scene: Any) -> None:
        """Replace the scene (obstacles appeared or went away); certificates of obstacles kept from the old
        scene stay valid.

        Also builds the new scene's distance engine and the compiled sweep's arrays for it
        (:func:`splineopt.geometry.certify.set_up`; about 0.3 ms on the bundled arm), once the planner has
        seen a trajectory (:meth:`prepare` or :meth:`avoid`), so the next :meth:`avoid` starts without
        that set-up."""
        self.scene = as_scene(scene)
        self._subscenes.clear()
        self._set_up([self.scene])

    def move_obstacle(self, name: str, pose: Any) -> None:
        """Give the static obstacle ``name`` a new pose (4, 4) before the next call (its certificates lapse
        with its :attr:`~splineopt.Obstacle.version`)."""
        self.scene.set_pose(name, pose)

    def add_obstacle(self, obstacle: Any) -> None:
        """An obstacle appeared: add it to the scene (every certificate of the others stays).  As
        :meth:`set_scene`, it sets up the new scene, and the sub-scene of the new obstacle alone that the next
        :meth:`avoid` checks first."""
        new = list(as_scene(obstacle).obstacles)
        self.set_scene(list(self.scene.obstacles) + new)
        if len(new) < len(self.scene):
            self._set_up([self._subscene(new)])

    def _set_up(self, scenes: list[Any]) -> None:
        """:func:`splineopt.geometry.certify.set_up` of each scene, with the last trajectory the planner
        prepared or returned (nothing before it has seen one)."""
        traj = self._seen() if self._seen is not None else None
        if traj is None:
            return
        for sc in scenes:
            set_up(traj, self.robot, sc)

    def _saw(self, traj: Trajectory) -> None:
        """Keep (weakly) a trajectory of this planner's kind for :meth:`_set_up`."""
        self._seen = weakref.ref(traj)

    def remove_obstacle(self, name: str) -> None:
        """The obstacle ``name`` went away."""
        if name not in self.scene.names:
            raise InputError(f"name must be one of the scene's obstacles {self.scene.names}, got {name!r}")
        self.set_scene([o for o, n in zip(self.scene.obstacles, self.scene.names) if n != name])

    def prepare(self, traj: Trajectory, *, t_now: float = 0.0) -> dict[str, Any]:
        """Certify ``traj`` on [t_now, t_n] against each obstacle of the scene and against itself, one by
        one, and keep the certificates: a later :meth:`avoid` on this trajectory checks only what they do not
        cover (a new or moved obstacle).  :meth:`avoid` keeps the certificates of the trajectory it returns
        in the same way.

        It also computes the correction weights (patch maps) of every knot after t_now for the planner's
        method, criterion and window, and for the band corrections' method
        (:meth:`Trajectory.prepare_modifications`; O(n), kept in the trajectory's lineage, so the
        trajectories :meth:`avoid` returns use them too), sets up the QP solver's workspaces for the sizes of
        the knot sets and bands :meth:`avoid` tries (when the solver has ``reserve``; the default backend keeps
        none while its compiled solver answers), and builds and keeps the
        swept bounding spheres of ``traj`` on a grid of [t_now, t_n]
        (:class:`splineopt.geometry.hierarchy.SweptSpheres`): the checks
        of a later :meth:`avoid` prove the intervals far from a new obstacle with them, without samples, and
        the re-checks of its modified trajectories reuse them (grown by the modification's displacement
        bound).  For a trajectory :meth:`avoid` returned only the changed span is built anew.

        Returns what was certified and the times it took: ``{"certified": [obstacle names, "self"],
        "uncertified": [...], "corrections_s": s, "swept_s": s, "compute_time": s}`` (``corrections_s`` [s]:
        the weights alone; ``swept_s`` [s]: the swept spheres; ``compute_time`` [s]: all of it).
        """
        if isinstance(traj, Trajectory):
            traj.warm_up()  # the compiled speed bound, once per process, before the clock
        t0 = self._clock()
        if not isinstance(traj, Trajectory):
            raise InputError(f"traj must be a splineopt.Trajectory, got {type(traj).__name__}")
        if traj.dof != self.robot.dof:
            raise ShapeError(f"traj has {traj.dof} joints but the robot has {self.robot.dof}")
        t_now = as_float("t_now", t_now)
        tn = float(traj.times[-1])
        if not float(traj.times[0]) <= t_now <= tn:
            raise DomainError(f"t_now must lie in the trajectory's domain, got {t_now!r}")
        corrections_s = 0.0
        for method in dict.fromkeys((self.method, band_method(traj) or self.method)):  # a band's method
            if method is None or method in traj.METHODS:  # a method of another engine: avoid() refuses it
                corrections_s += traj.prepare_modifications(method, criterion=self.criterion, window=self.window,
                                                            t_now=t_now if t_now > traj.times[0] else None)
        reserve = getattr(self._qp, "reserve", None)
        if callable(reserve):  # the solver's workspaces for the sizes of the knot sets (and bands) avoid() tries
            sizes = {traj.dof * k for k in range(1, self.max_knots + 1)}
            t, w = traj.times, BAND_MIN_KNOTS - 1
            if t.size > w and bool(np.any(t[w:] - t[:-w] <= 2.0 * BAND_PAD)):
                # knotted densely enough that a short conflict's band has BAND_MIN_KNOTS knots: bands first
                sizes |= {traj.dof * nb for nb in BAND_PROFILES}
            reserve(sorted(sizes))
        done, not_done = [], []
        ts = self._clock()
        swept = self._prepare_swept(traj, t_now, tn)
        t_swept = self._clock() - ts
        for o, name in zip(self.scene.obstacles, self.scene.names):
            key = self._obstacle_key(o)
            if self.certificates.covered(traj, key, t_now, tn) is not None:
                done.append(name)
                continue
            rep = check(traj, self.robot, self._subscene([o]), margin=self.margin, t_span=(t_now, tn),
                        time_tol=self.time_tol, self_collision=False, swept=swept)
            if rep.certified:
                self.certificates.add(traj, key, t_now, tn, rep.min_clearance)
            (done if rep.certified else not_done).append(name)
        if self.self_collision:
            key = self.certificates.self_key(self.self_margin, self.time_tol)
            if self.certificates.covered(traj, key, t_now, tn) is None:
                rep = check(traj, self.robot, self._subscene([]), margin=self.margin, t_span=(t_now, tn),
                            time_tol=self.time_tol, self_collision=True, self_margin=self.self_margin,
                            swept=swept)
                if rep.certified:
                    self.certificates.add(traj, key, t_now, tn, rep.min_self_clearance)
                (done if rep.certified else not_done).append("self")
            else:
                done.append("self")
        self._saw(traj)
        return {"certified": done, "uncertified": not_done, "corrections_s": corrections_s, "swept_s": t_swept,
                "compute_time": self._clock() - t0}

    def _prepare_swept(self, traj: Trajectory, t_now: float, tn: float) -> SweptSpheres:
        """The swept spheres of ``traj`` covering [t_now, tn], kept: rebuilt only on the changed span when
        ``traj`` came from a trajectory that has them (an answer of :meth:`avoid`)."""
        got = self.certificates.swept(traj)
        if got is not None:
            sw, span = got
            if span is not None:
                sw = sw.rebuilt(traj, span)
            if sw.edges[0] <= t_now and sw.edges[-1] >= tn:
                self.certificates.set_swept(traj, sw, None)
                return sw
        sw = SweptSpheres(traj, self.robot, (t_now, tn))
        self.certificates.set_swept(traj, sw, None)
        return sw

    def _swept_of(self, traj: Trajectory) -> tuple[SweptSpheres, tuple[float, float] | None] | None:
        """The swept spheres kept for ``traj`` or its ancestor, with the span where they differ."""
        return self.certificates.swept(traj)

    def _obstacle_key(self, obstacle: Any) -> Any:
        return self.certificates.obstacle_key(obstacle, self.margin, self.time_tol)

    def _subscene(self, obstacles: list[Any]) -> Any:
        """A Scene of some of the scene's obstacles (kept, so that its distance engines are reused); the
        planner's scene itself when they are all of its obstacles, in its order (one engine serves both)."""
        own = self.scene.obstacles
        if len(obstacles) == len(own) and all(map(operator.is_, obstacles, own)):
            return self.scene
        key = tuple(id(o) for o in obstacles)
        sub = self._subscenes.get(key)
        if sub is None or any(a is not b for a, b in zip(sub.obstacles, obstacles)):
            sub = self._subscenes[key] = as_scene(list(obstacles))
        return sub

    def _uncovered(self, traj: Trajectory, t_now: float, tn: float) -> tuple[list[Any], bool, float]:
        """The obstacles and whether the self pairs still need a check of ``traj`` on [t_now, tn], and the
        smallest clearance of the certificates that cover the rest."""
        need, best = [], float("inf")
        for o in self.scene.obstacles:
            c = self.certificates.covered(traj, self._obstacle_key(o), t_now, tn)
            if c is None:
                need.append(o)
            else:
                best = min(best, c)
        need_self = self.self_collision and self.certificates.covered(
            traj, self.certificates.self_key(self.self_margin, self.time_tol), t_now, tn) is None
        return need, need_self, best

    def _certify_all(self, traj: Trajectory, t_now: float, tn: float, clearance: float) -> None:
        """``traj`` is certified on [t_now, tn] against the whole scene (and itself): keep it."""
        for o in self.scene.obstacles:
            self.certificates.add(traj, self._obstacle_key(o), t_now, tn, clearance)
        if self.self_collision:
            self.certificates.add(traj, self.certificates.self_key(self.self_margin, self.time_tol), t_now, tn,
                                  self.self_margin)
