"""Homogeneous poses: the check every pose a user gives passes (:func:`check_pose`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..errors import ModelError, NonFiniteError, ShapeError

__all__ = ["check_pose", "POSE_ORTHONORMAL_TOL"]

#: Tolerance on ``R^T R - I`` and ``det R - 1`` for a pose's rotation to count as orthonormal.
POSE_ORTHONORMAL_TOL = 1e-6


class _PoseName:
    """``pose(t) of obstacle 'name'``, formatted only when an error message needs it (a moving obstacle's
    pose is checked at every sample)."""

    __slots__ = ("t", "name")

    def __init__(self, t: float, name: str) -> None:
        self.t, self.name = t, name

    def __str__(self) -> str:
        return f"pose({self.t}) of obstacle {self.name!r}"

    def __format__(self, spec: str) -> str:
        return format(str(self), spec)


def check_pose(name: Any, pose: Any) -> np.ndarray:
    """Validate a homogeneous pose: shape (4, 4), finite, orthonormal rotation, last row ``0 0 0 1``."""
    try:
        H = np.asarray(pose, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be a (4, 4) homogeneous matrix, got {type(pose).__name__}") from exc
    if H.shape != (4, 4):
        raise ShapeError(f"{name} must be a (4, 4) homogeneous matrix, got shape {H.shape}")
    # plain floats: on a 4 x 4 matrix a few dozen float operations beat a dozen small numpy calls (moving
    # obstacles are placed at every sample of a check)
    (a, b, c, x), (d, e, f, y), (g, h, i, z), last = H.tolist()
    if not all(map(math.isfinite, (a, b, c, d, e, f, g, h, i, x, y, z, *last))):
        raise NonFiniteError(f"{name} must be finite (no NaN or inf)")
    err = max(abs(a * a + d * d + g * g - 1.0), abs(b * b + e * e + h * h - 1.0), abs(c * c + f * f + i * i - 1.0),
              abs(a * b + d * e + g * h), abs(a * c + d * f + g * i), abs(b * c + e * f + h * i))
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if not (err <= POSE_ORTHONORMAL_TOL and abs(det - 1.0) <= POSE_ORTHONORMAL_TOL):
        raise ModelError(
            f"{name}: the rotation block is not orthonormal with determinant 1 (|R^T R - I| = {err:.3g})"
        )
    if last != [0.0, 0.0, 0.0, 1.0]:
        raise ModelError(f"{name}: the last row must be [0, 0, 0, 1], got {last}")
    return H.copy()
