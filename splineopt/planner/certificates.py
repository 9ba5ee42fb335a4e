"""Proofs a :class:`~splineopt.planner.Planner` keeps between calls.

A certificate says: this trajectory object keeps the margin from this obstacle (at this pose version), or
from itself (self-collision), on this time span, under these settings.  Trajectories are immutable and an
obstacle's pose changes only with its :attr:`~splineopt.Obstacle.version`, so a certificate stays true for
as long as both objects live; keys hold the obstacle weakly and entries hold the trajectory weakly, and a
dead or reused object never matches.  Nothing else is remembered: a new obstacle, a moved one or another
trajectory is checked anew.
"""

from __future__ import annotations

import weakref
from collections import OrderedDict
from typing import Any, Hashable

__all__ = ["Certificates"]


class Certificates:
    """Certified spans per (trajectory, key), at most ``maxsize`` trajectories (the least recently used
    are dropped first).

    Keys: :meth:`obstacle_key` and :meth:`self_key`; both include the margins and time resolution they
    were proved with.
    """

    def __init__(self, maxsize: int = 64) -> None:
        self.maxsize = int(maxsize)
        self._by_traj: OrderedDict[int, tuple[Any, dict[Hashable, tuple[float, float, float]]]] = OrderedDict()

    @staticmethod
    def obstacle_key(obstacle: Any, margin: float, time_tol: float) -> Hashable:
        """The key of one obstacle at its current pose version."""
        return ("obstacle", weakref.ref(obstacle), obstacle.version, margin, time_tol)

    @staticmethod
    def self_key(self_margin: float, time_tol: float) -> Hashable:
        """The key of the robot's own link pairs."""
        return ("self", self_margin, time_tol)

    def _entry(self, traj: Any) -> dict | None:
        got = self._by_traj.get(id(traj))
        if got is None or got[0]() is not traj:
            return None
        self._by_traj.move_to_end(id(traj))
        return got[1]

    def _new_entry(self, traj: Any) -> dict:
        """The entry of ``traj``, made (and the least recently used dropped beyond ``maxsize``) if absent."""
        entry = self._entry(traj)
        if entry is None:
            entry = {}
            self._by_traj[id(traj)] = (weakref.ref(traj), entry)
            while len(self._by_traj) > self.maxsize:
                self._by_traj.popitem(last=False)
        return entry

    def covered(self, traj: Any, key: Hashable, t_start: float, t_end: float) -> float | None:
        """The smallest clearance [m] seen when ``traj`` was certified for ``key`` on a span containing
        [t_start, t_end] [s]; None when there is no such certificate."""
        entry = self._entry(traj)
        if entry is None or key not in entry:
            return None
        lo, hi, clearance = entry[key]  # type: ignore[misc]
        return clearance if lo <= t_start and t_end <= hi else None

    def add(self, traj: Any, key: Hashable, t_start: float, t_end: float, clearance: float) -> None:
        """Record that ``traj`` is certified for ``key`` on [t_start, t_end] [s]."""
        entry = self._new_entry(traj)
        old = entry.get(key)
        if old is None or (t_end - t_start) >= (old[1] - old[0]):
            entry[key] = (float(t_start), float(t_end), float(clearance))

    def set_swept(self, traj: Any, swept: Any, span: tuple[float, float] | None) -> None:
        """Keep swept bounding spheres for ``traj``: built on ``traj`` itself (``span`` None) or on an
        ancestor that ``traj`` equals outside ``span`` [s]."""
        self._new_entry(traj)["swept"] = (swept, span)

    def swept(self, traj: Any) -> tuple[Any, tuple[float, float] | None] | None:
        """``(swept spheres, span)`` kept for ``traj`` (see :meth:`set_swept`), or None."""
        entry = self._entry(traj)
        return None if entry is None else entry.get("swept")

    def __len__(self) -> int:
        return len(self._by_traj)
