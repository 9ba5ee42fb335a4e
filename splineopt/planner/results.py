"""What the planner returns, and the limits it keeps: :class:`AvoidResult`, :class:`Limits`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._validation import as_float_array
from ..errors import DomainError, InputError, ShapeError
from ..geometry.reports import CheckReport
from ..trajectory import Trajectory
from .status import Status

__all__ = ["AvoidResult", "Limits", "Attempt", "check_limits"]


@dataclass(frozen=True)
class Limits:
    """Kinematic limits enforced at the samples of the changed span.

    Attributes
    ----------
    velocity : ndarray, shape (dof,), optional
        Largest |q̇_j| [rad/s].
    acceleration : ndarray, shape (dof,), optional
        Largest |q̈_j| [rad/s²].
    position : bool
        Also keep q within the robot's joint limits [rad] (default True).
    """

    velocity: np.ndarray | None = None
    acceleration: np.ndarray | None = None
    position: bool = True


@dataclass(frozen=True)
class AvoidResult:
    """What :func:`avoid` returns.

    Attributes
    ----------
    status : Status
    trajectory : Trajectory
        The (possibly) modified trajectory; for a failure status the best attempt or the input.
    modified_knots : tuple of int
        The knots whose displacement was chosen.
    displacements : ndarray, shape (len(modified_knots), dof)
        The displacement m_i of each modified knot [rad].
    min_clearance : float
        The smallest clearance found by the final checks on [t_now, t_n] at their samples [m].
    certified : bool
        The returned trajectory is certified to keep ``margin`` on [t_now, t_n].
    iterations : int
        QP iterations in total.
    timings : dict of str to float
        Wall-clock time per phase [s]: ``check``, ``linearise``, ``qp``, ``modify``, ``recheck``, ``total``.
    reason : str or None
        Why the status is not CLEAR / MODIFIED, in words.
    changed_span : tuple of float or None
        The hull of the changed spans [s].
    affected_knots : tuple of int
        Knots whose value changed (the modified ones and, for B-spline corrections, small effects on
        neighbours inside the changed span).
    report : CheckReport or None
        The first check of the input trajectory.
    """

    status: Status
    trajectory: Trajectory
    modified_knots: tuple[int, ...]
    displacements: np.ndarray
    min_clearance: float
    certified: bool
    iterations: int
    timings: dict[str, float]
    reason: str | None = None
    changed_span: tuple[float, float] | None = None
    affected_knots: tuple[int, ...] = ()
    report: CheckReport | None = field(default=None, repr=False)

    @property
    def ok(self) -> bool:
        """True when the returned trajectory is certified clear."""
        return self.status.ok


@dataclass
class Attempt:
    """One try of the SQP on one knot set (or band): its trajectory and whether it is certified."""

    traj: Trajectory
    knots: list[int]
    M: np.ndarray
    report: CheckReport | None
    certified: bool
    reason: str | None
    iterations: int
    status: Status | None = None


def check_limits(limits: Limits | None, dof: int) -> Limits:
    if limits is None:
        return Limits()
    if not isinstance(limits, Limits):
        raise InputError(f"limits must be a splineopt.planner.Limits, got {type(limits).__name__}")
    out = {}
    for name in ("velocity", "acceleration"):
        v = getattr(limits, name)
        if v is None:
            out[name] = None
            continue
        arr = as_float_array(f"limits.{name}", v, ndim=(0, 1))
        arr = np.broadcast_to(arr, (dof,)).copy() if arr.ndim == 0 else arr
        if arr.shape != (dof,):
            raise ShapeError(f"limits.{name} must have shape ({dof},), got {arr.shape}")
        if np.any(arr <= 0):
            raise DomainError(f"limits.{name} must be positive, got {arr}")
        out[name] = arr
    return Limits(out["velocity"], out["acceleration"], bool(limits.position))
