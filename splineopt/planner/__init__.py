"""Collision-aware local modification: :func:`avoid` and the real-time :class:`Planner`.

Rooms: :mod:`.core` (the Planner and ``avoid``), :mod:`.detection` (the first check that finds the conflicts,
and the probes), :mod:`.scene_keeping` and :mod:`.certificates` (what is kept between calls: certificates, swept
spheres), :mod:`.linearise` (the QP rows), :mod:`.bands` (band corrections for dense trajectories),
:mod:`.qp` (the QP backends: a dense active-set solver, :mod:`._dense_qp`, with OSQP as its fallback),
:mod:`.results` and :mod:`.status` (what a call returns).
"""

from __future__ import annotations

from .core import DEFAULT_TIME_BUDGET, Planner, avoid
from .qp import ActiveSetBackend, OSQPBackend, QPBackend
from .results import AvoidResult, Limits
from .status import Status

__all__ = ["avoid", "Planner", "AvoidResult", "Limits", "Status", "DEFAULT_TIME_BUDGET", "QPBackend",
           "OSQPBackend", "ActiveSetBackend"]
