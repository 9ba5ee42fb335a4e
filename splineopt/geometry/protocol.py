"""What the geometry side needs of a trajectory: :class:`TrajectoryLike`, written as code.

:func:`splineopt.check` (and everything built on it) reads a trajectory through these members only, so
any object that has them -- a :class:`splineopt.Trajectory`, a scipy spline wrapped for the purpose, a test
double -- can be checked.  The geometry package imports no trajectory type.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["TrajectoryLike", "PROTOCOL_MEMBERS"]

#: the members :func:`splineopt.check` looks for (checked by name before it starts)
PROTOCOL_MEMBERS = ("times", "dof", "duration", "speed_bound", "knots_affecting")


@runtime_checkable
class TrajectoryLike(Protocol):
    """A joint-space trajectory as the certified check reads it."""

    @property
    def times(self) -> np.ndarray:
        """Knot times, shape (n+1,) [s], increasing."""

    @property
    def dof(self) -> int:
        """Number of joints."""

    @property
    def duration(self) -> float:
        """t_n - t_0 [s]."""

    def __call__(self, t: Any, nu: int = 0) -> np.ndarray:
        """Positions [rad] / [m] (``nu = 0``) or their ``nu``-th derivative at scalar ``t`` [s]: (dof,)."""

    def speed_bound(self, t_start: float, t_end: float) -> np.ndarray:
        """A guaranteed upper bound of ``|qdot_j(t)|`` on [t_start, t_end], shape (dof,) [rad/s]."""

    def knots_affecting(self, t_start: float, t_end: float) -> np.ndarray:
        """Indices of the knots whose modification can change the trajectory on (t_start, t_end)."""

    # optional: ``warm_up()``, called (when present) by check() and the planner before their clocks start,
    # loads whatever compiled code the trajectory's evaluation and bounds use; ``sampler(t_start, t_end)``, a
    # member of the trajectory's type, returns a reader whose ``source`` is the trajectory and whose
    # ``state(t, sa, sb, ha, hb)`` gives q(t), q'(t) and the bounds of |q'| on [sa, sb] and |q''| on [ha, hb]
    # as an array (4, dof), or None (see splineopt.Trajectory.sampler): the sweep then reads its samples
    # through it
