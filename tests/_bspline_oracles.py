"""An independent oracle for the B-spline engine's tests: knot velocities straight from the control points."""

from __future__ import annotations

import numpy as np


def bspline_knot_velocities(tk: np.ndarray, d: np.ndarray) -> np.ndarray:
    """First derivative (n+1, dof) [rad/s] of the cubic B-spline at every knot from all its control points
    (the derivative part of :func:`bspline_knot_hermite`, vectorised without masks: with n >= 2 every
    denominator is a positive knot span)."""
    n = tk.shape[0] - 7
    r = np.arange(1, n + 3)
    p = 3.0 * np.diff(d, axis=0) / (tk[r + 3] - tk[r])[:, None]  # derivative control points, rows 1..n+2
    k = np.arange(n + 1)
    e, c, b = tk[k + 4], tk[k + 3], tk[k + 2]
    wl = (e - c) / (e - b)
    return wl[:, None] * p[:-1] + (1.0 - wl)[:, None] * p[1:]
