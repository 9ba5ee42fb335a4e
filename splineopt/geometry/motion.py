"""Declared obstacle motions: a moving obstacle's pose as a known function of time.

An obstacle's ``pose`` may be any callable ``t -> (4, 4)``; the certified check then asks it at every sample
from Python.  A :class:`ConstantVelocity` motion (what a tracker's constant-velocity prediction gives) is a
callable too, but one whose parameters the sweep's compiled driver reads, so it places the obstacle itself at
every sample; its speed bounds are known, so the obstacle needs no declared ``max_speed``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .._validation import as_float, as_float_array
from ..errors import ShapeError
from .poses import check_pose

__all__ = ["ConstantVelocity", "MOTION_FLOATS"]

#: the parameters of a motion as the compiled driver reads them: t0, R0 (row-major), p0, v, the unit rotation
#: axis (zero without rotation), the angular speed
MOTION_FLOATS = 20


class ConstantVelocity:
    """A rigid motion at constant linear and angular velocity.

    ``pose(t) = [E(t) R0 | p0 + v (t - t0)]`` with ``E(t) = exp([ω]× (t - t0))``: the frame origin moves at
    ``velocity`` and the frame turns about its origin at ``angular_velocity``, both in world coordinates.

    Parameters
    ----------
    pose : array_like, shape (4, 4)
        The pose at ``t0`` (checked: finite, orthonormal rotation, last row ``0 0 0 1``).
    velocity : array_like, shape (3,)
        Velocity of the frame origin [m/s].
    angular_velocity : array_like, shape (3,), optional
        Angular velocity [rad/s] (default zero).
    t0 : float
        Time of ``pose`` [s].

    Attributes
    ----------
    speed : float
        ``|velocity|`` [m/s]: the obstacle's ``max_speed`` unless a larger one is declared.
    angular_speed : float
        ``|angular_velocity|`` [rad/s]: its ``max_angular_speed`` likewise.
    """

    __slots__ = ("_R0", "_p0", "_v", "_w", "t0", "speed", "angular_speed", "_axis", "_params")

    def __init__(self, pose: Any, velocity: Any, *, angular_velocity: Any = (0.0, 0.0, 0.0),
                 t0: float = 0.0) -> None:
        H = check_pose("pose", pose)
        v = as_float_array("velocity", velocity, ndim=1)
        w = as_float_array("angular_velocity", angular_velocity, ndim=1)
        if v.shape != (3,):
            raise ShapeError(f"velocity must have shape (3,) [m/s], got {v.shape}")
        if w.shape != (3,):
            raise ShapeError(f"angular_velocity must have shape (3,) [rad/s], got {w.shape}")
        self.t0 = as_float("t0", t0)
        self._R0 = [float(x) for x in H[:3, :3].ravel()]
        self._p0 = [float(x) for x in H[:3, 3]]
        self._v = [float(x) for x in v]
        self._w = [float(x) for x in w]
        self.speed = math.sqrt(sum(x * x for x in self._v))
        self.angular_speed = math.sqrt(sum(x * x for x in self._w))
        s = self.angular_speed
        self._axis = [x / s for x in self._w] if s > 0.0 else [0.0, 0.0, 0.0]
        self._params = np.array([self.t0, *self._R0, *self._p0, *self._v, *self._axis, self.angular_speed])
        self._params.flags.writeable = False

    @property
    def velocity(self) -> np.ndarray:
        """The velocity (3,) of the frame origin [m/s] (a copy)."""
        return np.array(self._v)

    @property
    def angular_velocity(self) -> np.ndarray:
        """The angular velocity (3,) [rad/s] (a copy)."""
        return np.array(self._w)

    @property
    def params(self) -> np.ndarray:
        """The read-only parameters (:data:`MOTION_FLOATS`,) of the compiled placement: t0, R0 row-major, p0, v,
        the unit rotation axis, the angular speed."""
        return self._params

    def __call__(self, t: float) -> np.ndarray:
        """The pose (4, 4) at ``t`` [s]; the same floating-point operations as the compiled driver's
        :func:`splineopt.geometry._placement.motion_pose`."""
        tau = float(t) - self.t0
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = self._R0
        if self.angular_speed > 0.0:
            kx, ky, kz = self._axis
            th = self.angular_speed * tau
            s = math.sin(th)
            c = 1.0 - math.cos(th)
            e00, e01, e02 = (1.0 - c) + c * kx * kx, c * kx * ky - s * kz, c * kx * kz + s * ky
            e10, e11, e12 = c * ky * kx + s * kz, (1.0 - c) + c * ky * ky, c * ky * kz - s * kx
            e20, e21, e22 = c * kz * kx - s * ky, c * kz * ky + s * kx, (1.0 - c) + c * kz * kz
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = (
                e00 * r00 + e01 * r10 + e02 * r20, e00 * r01 + e01 * r11 + e02 * r21, e00 * r02 + e01 * r12 + e02 * r22,
                e10 * r00 + e11 * r10 + e12 * r20, e10 * r01 + e11 * r11 + e12 * r21, e10 * r02 + e11 * r12 + e12 * r22,
                e20 * r00 + e21 * r10 + e22 * r20, e20 * r01 + e21 * r11 + e22 * r21, e20 * r02 + e21 * r12 + e22 * r22)
        (px, py, pz), (vx, vy, vz) = self._p0, self._v
        return np.array([[r00, r01, r02, px + vx * tau], [r10, r11, r12, py + vy * tau],
                         [r20, r21, r22, pz + vz * tau], [0.0, 0.0, 0.0, 1.0]])

    def __reduce__(self) -> tuple:
        H = np.eye(4)
        H[:3, :3] = np.reshape(self._R0, (3, 3))
        H[:3, 3] = self._p0
        return _rebuild, (H, self._v, self._w, self.t0)

    def __repr__(self) -> str:
        return (f"ConstantVelocity(velocity={self._v}, angular_velocity={self._w}, t0={self.t0})")


def _rebuild(H: np.ndarray, v: list[float], w: list[float], t0: float) -> ConstantVelocity:
    return ConstantVelocity(H, v, angular_velocity=w, t0=t0)
