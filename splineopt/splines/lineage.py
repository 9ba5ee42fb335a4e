"""What a planned spline shares with every spline derived from it by local modification, and the pieces
one member of such a lineage is made of.

:class:`Lineage` holds what depends on the knot times only (never on positions), so it stays valid along
the lineage: the times, segment midpoints, the B-spline knot vector and a bounded cache of correction
weights, patch maps and end matrices.  :class:`Pieces` is one spline's data: its persistent per-segment
storage (:mod:`.pvec`), the patch layer if it has one, and the kind of its base segments.  Both are what
the modification kernels (:mod:`splineopt.modify`) take and return.

Thread safety: a Lineage may be shared by trajectories used from several threads.  Its cache is a dict
whose single operations are atomic under the GIL; two threads missing the same key both compute the
(identical) value and one of them is kept.  The one lazily built field, :attr:`Lineage.tlist`, is built
under :attr:`Lineage.lock`.
"""

from __future__ import annotations

import threading
from typing import Any, NamedTuple

import numpy as np

from .pvec import PObj, PVec

__all__ = ["Lineage", "Pieces", "CACHE_MAX_ENTRIES"]

#: The most entries a lineage's cache holds; beyond it the oldest entries are dropped (first in, first
#: out).  Every entry is a few small matrices (at most ~10 kB), so a full cache stays below ~100 MB; a
#: lineage that modifies the same few thousand knots again and again keeps all of them.
CACHE_MAX_ENTRIES = 8192
#: the band maps a lineage keeps (:attr:`Lineage.bands`)
BAND_CACHE_ENTRIES = 16


_LAZY_LOCK = threading.Lock()


class BoundedCache(dict):
    """A dict with at most ``maxsize`` entries: :meth:`put` drops the oldest insertion beyond that."""

    __slots__ = ("maxsize",)

    def __init__(self, maxsize: int = CACHE_MAX_ENTRIES) -> None:
        super().__init__()
        self.maxsize = maxsize

    def put(self, key: Any, value: Any) -> Any:
        """Store ``value`` under ``key`` and return it."""
        self[key] = value
        while len(self) > self.maxsize:
            try:
                del self[next(iter(self))]
            except (KeyError, StopIteration, RuntimeError):  # another thread evicted concurrently
                break
        return value


class Lineage:
    """Knot-time data shared along a lineage of splines (see the module docstring).

    Attributes
    ----------
    times : ndarray, shape (n+1,)
        Knot times [s] (read-only).
    t_mid : ndarray, shape (n,)
        Segment midpoints [s] (read-only).
    tk : ndarray, shape (n+7,) or None
        The B-spline knot vector (B-spline engine only).
    cache : BoundedCache
        Correction weights, patch maps, end matrices, keyed by what they depend on.
    tables : dict
        Tables of the corrections of every knot at once, one per (kind, method, criterion, window, ...), made
        by :meth:`splineopt.Trajectory.prepare_modifications`; never evicted (each is O(n)).
    computed : int
        How many per-knot correction data (weights, patch maps) were computed on a miss of both the cache
        and the tables (a diagnostic counter: approximate when several threads compute at once).
    bands : BoundedCache
        The dense maps of the last few large knot sets moved together (a planner's bands), each up to about
        a hundred kB: at most ``BAND_CACHE_ENTRIES`` of them.
    """

    __slots__ = ("times", "t_mid", "tk", "cache", "tables", "computed", "_tlist", "bands")

    def __init__(self, times: np.ndarray, tk: np.ndarray | None = None) -> None:
        self.times = times
        t_mid = 0.5 * (times[:-1] + times[1:])
        t_mid.setflags(write=False)
        self.t_mid = t_mid
        self.tk = tk
        self.cache = BoundedCache()
        self.bands = BoundedCache(BAND_CACHE_ENTRIES)
        self.tables: dict = {}
        self.computed = 0
        self._tlist: list | None = None

    @property
    def lock(self) -> threading.Lock:
        """The lock under which values built on first use are published (one for every lineage: they are
        built once each, so it is rarely contended)."""
        return _LAZY_LOCK

    @property
    def tlist(self) -> list:
        """The knot times as a Python list: bisect on it beats numpy for one point (built on first use)."""
        tl = self._tlist
        if tl is None:
            with _LAZY_LOCK:
                if self._tlist is None:
                    self._tlist = self.times.tolist()
                tl = self._tlist
        return tl


class Pieces(NamedTuple):
    """One spline's pieces.

    Attributes
    ----------
    ctx : Lineage
    coef : PVec
        Base data: Hermite knot data rows (n+1, 2, dof) — value and velocity per knot — when ``m == 0``,
        else trigonometric segment coefficients (n, 2m, dof) in the kernel's basis (:mod:`.trig`).
    patches : PObj or None
        Per segment a :class:`~.pieces.PolyPatch` / :class:`~.pieces.TrigPatch` replacing it, or None; None
        (no layer) for splines whose modifications rewrite ``coef`` instead.
    m : int
        0 for Hermite base segments, else the trigonometric order (3 or 4).
    scale : float
        The time scale c [rad/s] of eq. 6 for trigonometric base segments (0 otherwise).
    """

    ctx: Lineage
    coef: PVec
    patches: PObj | None
    m: int
    scale: float
