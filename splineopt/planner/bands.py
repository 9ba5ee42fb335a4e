"""Band corrections for densely knotted trajectories: every knot of a conflict (widened) moved along a
smooth displacement profile with a few parameters per joint."""

from __future__ import annotations

import numpy as np

from ..trajectory import Trajectory

__all__ = ["BAND_PROFILES", "BAND_MIN_KNOTS", "BAND_PAD", "band_method", "bump_basis"]


#: band corrections (densely knotted trajectories): the profile sizes tried in turn, the fewest knots a
#: band needs (fewer: the knot sets below are enough), and the least widening of the conflict [s] each side
BAND_PROFILES = (3, 5)
BAND_MIN_KNOTS = 6
BAND_PAD = 0.3


def band_method(traj: Trajectory) -> str | None:
    """The correction a band uses: B-splines the one-point correction (a band's joint solve is always
    regular: tridiagonal, diagonally dominant), the other engines their default."""
    return "one-point" if traj.engine == "bspline" else None


def bump_basis(times: np.ndarray, nb: int) -> np.ndarray:
    """(len(times), nb) displacement profiles over the band ``times`` [s]: ``nb`` cubic B-spline bumps on a
    uniform grid, each zero with its first two derivatives at the band's ends, peak value 1."""
    ta, tb = float(times[0]), float(times[-1])
    w = (tb - ta) / (nb + 3)
    out = np.zeros((len(times), nb))
    for j in range(nb):
        u = np.abs((times - (ta + (2 + j) * w)) / w)
        inner = u < 1.0
        outer = (u >= 1.0) & (u < 2.0)
        out[inner, j] = (4.0 - 6.0 * u[inner] ** 2 + 3.0 * u[inner] ** 3) / 4.0
        out[outer, j] = (2.0 - u[outer]) ** 3 / 4.0
    return out
