"""Compiled loops (numba) of :mod:`splineopt.geometry.config_radii`: the lever arms of one placement and the
motion bound along a fixed direction.

They compute exactly the bounds of the numpy reference in :class:`~splineopt.geometry.config_radii.ConfigRadii`
(the squared arm from the differences themselves, not from their expanded products: the same value up to
rounding, both covered by ``ARM_SLACK``); a NaN anywhere propagates to the result as there.  Imported
lazily, on the first sweep: numba's compilation is cached on disk (``cache=True``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["radii_kernel", "normal_kernel"]


@njit(cache=True)
def radii_kernel(centres, O, A, R, s, h, between, radius_rev, rho, moves, cols, slack, out, drift):  # pragma: no cover
    n_el, dof = R.shape
    nr = O.shape[0]
    for e in range(n_el):
        for j in range(dof):
            out[e, j] = R[e, j]
    for e in range(n_el):
        for c in range(nr):
            acc = 0.0
            for k in range(dof):
                b = between[e, c, k]
                if b != 0.0:
                    acc += b * (R[e, k] + radius_rev[e, k]) * s[k]
            dr = acc * h
            drift[e, c] = dr
            if not moves[e, c]:
                continue
            rx = centres[e, 0] - O[c, 0]
            ry = centres[e, 1] - O[c, 1]
            rz = centres[e, 2] - O[c, 2]
            al = rx * A[c, 0] + ry * A[c, 1] + rz * A[c, 2]
            sq = rx * rx + ry * ry + rz * rz - al * al
            if sq < 0.0:
                sq = 0.0
            arm = math.sqrt(sq + slack) + rho[e] + dr
            j = cols[c]
            if arm != arm:
                out[e, j] = arm
            elif arm < out[e, j]:
                out[e, j] = arm
    return out


@njit(cache=True)
def normal_kernel(n, centre, O, A, drift_e, h, omega, sc, R_cols, moves_e, rho):  # pragma: no cover
    nr = O.shape[0]
    total = 0.0
    for c in range(nr):
        if not moves_e[c]:
            continue
        ax, ay, az = A[c, 0], A[c, 1], A[c, 2]
        wx = n[1] * az - n[2] * ay
        wy = n[2] * ax - n[0] * az
        wz = n[0] * ay - n[1] * ax
        rx = centre[0] - O[c, 0]
        ry = centre[1] - O[c, 1]
        rz = centre[2] - O[c, 2]
        wn = math.sqrt(wx * wx + wy * wy + wz * wz)
        D = math.sqrt(rx * rx + ry * ry + rz * rz)
        dr = drift_e[c]
        om = omega[c]
        lever = (abs(rx * wx + ry * wy + rz * wz) + rho * min(1.0, wn + om * h)
                 + h * (om + sc[c]) * (D + dr) + dr + h * D * om)
        if R_cols[c] < lever:
            lever = R_cols[c]
        total += sc[c] * lever
    return total


def warm_up() -> None:
    """Compile (or load from the cache) both kernels on tiny inputs."""
    z3 = np.zeros((1, 3))
    z = np.zeros((1, 1))
    radii_kernel(z3, z3, z3, z, np.zeros(1), 0.0, np.zeros((1, 1, 1)), z, np.zeros(1), np.ones((1, 1), np.bool_),
                 np.zeros(1, np.int64), 0.0, np.zeros((1, 1)), np.zeros((1, 1)))
    normal_kernel(np.zeros(3), np.zeros(3), z3, z3, np.zeros(1), 0.0, np.zeros(1), np.zeros(1), np.zeros(1),
                  np.ones(1, np.bool_), 0.0)
