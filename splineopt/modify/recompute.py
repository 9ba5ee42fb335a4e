"""The global baseline of paper 3.1: re-solve the whole clamped cubic spline through the moved knots."""

from __future__ import annotations

import numpy as np

from ..errors import MethodError
from ..splines.algebraic import clamped_cubic_velocities

__all__ = ["recompute"]


def recompute(times: np.ndarray, positions: np.ndarray, knots: list[int], disp: np.ndarray, v0: np.ndarray,
              vn: np.ndarray, t_now: float | None) -> np.ndarray:
    """Hermite knot data (n+1, 2, dof) — value and velocity per knot — of the clamped cubic spline through
    ``positions`` (n+1, dof) [rad] with ``disp`` added at ``knots``; O(n).

    Raises MethodError for ``t_now`` after t_0: a global solve cannot keep [t_0, t_now] intact.
    """
    if t_now is not None and t_now > times[0]:
        raise MethodError("method 'recompute' re-solves the whole spline and cannot keep [t_0, t_now] intact; "
                          "use a local method ('trig3', 'trig4', 'quintic')")
    data = np.empty((times.shape[0], 2, positions.shape[1]))
    data[:, 0] = positions
    data[knots, 0] += disp
    clamped_cubic_velocities(times, data[:, 0], v0, vn, out=data[:, 1])
    return data
