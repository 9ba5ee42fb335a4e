"""What the planner returns, and the limits it keeps: :class:`AvoidResult`, :class:`Limits`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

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


class AvoidResult:
    """What :func:`avoid` returns (immutable: its attributes cannot be set).

    Attributes
    ----------
    status : Status
    trajectory : Trajectory
        The (possibly) modified trajectory; for a failure status the best attempt or the input.
    modified_knots : tuple of int
        The knots whose displacement was chosen.
    displacements : ndarray, shape (len(modified_knots), dof)
        The displacement m_i of each modified knot [rad] (read-only).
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

    ``displacements`` and ``affected_knots`` are read off the two trajectories (the input ``source`` and
    ``trajectory``, at the knots inside ``changed_span``) when first asked for, not by the planner before it
    answers; they are then kept.  Given to the constructor (not None), they are taken as they are.
    """

    __slots__ = ("status", "trajectory", "modified_knots", "min_clearance", "certified", "iterations", "timings",
                 "reason", "changed_span", "report", "_displacements", "_affected", "_source")

    def __init__(self, status: Status, trajectory: Trajectory, modified_knots: tuple[int, ...],
                 displacements: np.ndarray | None, min_clearance: float, certified: bool, iterations: int,
                 timings: dict[str, float], reason: str | None = None,
                 changed_span: tuple[float, float] | None = None, affected_knots: tuple[int, ...] | None = (),
                 report: CheckReport | None = None, *, source: Trajectory | None = None) -> None:
        if (displacements is None or affected_knots is None) and source is None:
            raise InputError("AvoidResult needs the input trajectory `source` to derive the displacements or "
                             "the affected knots it is not given")
        put = object.__setattr__
        put(self, "status", status)
        put(self, "trajectory", trajectory)
        put(self, "modified_knots", tuple(modified_knots))
        put(self, "min_clearance", min_clearance)
        put(self, "certified", certified)
        put(self, "iterations", iterations)
        put(self, "timings", timings)
        put(self, "reason", reason)
        put(self, "changed_span", changed_span)
        put(self, "report", report)
        put(self, "_displacements", None if displacements is None else _frozen_copy(displacements))
        put(self, "_affected", None if affected_knots is None else tuple(int(k) for k in affected_knots))
        put(self, "_source", source)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"AvoidResult is immutable: cannot set {name!r}")

    def __getstate__(self) -> dict[str, Any]:
        """Every slot as it is (a part not derived yet travels with ``source``), for pickle and copy."""
        return {name: getattr(self, name) for name in AvoidResult.__slots__}

    def __setstate__(self, state: dict[str, Any]) -> None:
        for name, value in state.items():
            object.__setattr__(self, name, value)

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"AvoidResult is immutable: cannot delete {name!r}")

    @property
    def displacements(self) -> np.ndarray:
        """The displacement m_i of each modified knot [rad], (len(modified_knots), dof), read-only."""
        if self._displacements is None:
            self._derive()
        return self._displacements

    @property
    def affected_knots(self) -> tuple[int, ...]:
        """The knots whose value changed."""
        if self._affected is None:
            self._derive()
        return self._affected

    def _derive(self) -> None:
        """The knots inside the changed span evaluated once on both trajectories: which moved, and by how
        much (the displacements of the modified knots where they lie there, else evaluated at them)."""
        traj, tr, knots, span = self._source, self.trajectory, list(self.modified_knots), self.changed_span
        affected: tuple[int, ...] = ()
        M = self._displacements
        if span is not None:
            idx = ((traj.times > span[0]) & (traj.times < span[1])).nonzero()[0]
            if idx.size:
                lo, hi = int(idx[0]), int(idx[-1]) + 1  # (consecutive)
                new, old = tr._at_knots(lo, hi), traj._at_knots(lo, hi)
                if new is None or old is None:
                    new, old = tr(traj.times[idx]), traj(traj.times[idx])
                diff = new - old
                changed = (diff != 0.0).any(axis=1)
                affected = tuple(int(k) for k in idx[changed])
                at = {int(k): j for j, k in enumerate(idx.tolist())}
                if M is None and all(k in at for k in knots):
                    M = diff[[at[k] for k in knots]].reshape(len(knots), traj.dof)
        if M is None:
            M = displacements_at(traj, tr, knots)
        put = object.__setattr__
        if self._affected is None:
            put(self, "_affected", affected)
        if self._displacements is None:
            put(self, "_displacements", _frozen_copy(M))

    @property
    def ok(self) -> bool:
        """True when the returned trajectory is certified clear."""
        return self.status.ok

    def __repr__(self) -> str:
        return (f"AvoidResult(status={self.status!r}, trajectory={self.trajectory!r}, "
                f"modified_knots={self.modified_knots!r}, displacements={self.displacements!r}, "
                f"min_clearance={self.min_clearance!r}, certified={self.certified!r}, "
                f"iterations={self.iterations!r}, timings={self.timings!r}, reason={self.reason!r}, "
                f"changed_span={self.changed_span!r}, affected_knots={self.affected_knots!r})")


def displacements_at(orig: Trajectory, new: Trajectory, knots: list[int]) -> np.ndarray:
    """``new - orig`` at the times of ``knots`` [rad], (len(knots), dof)."""
    if not knots:
        return np.zeros((0, orig.dof))
    t = orig.times[knots]
    return new(t) - orig(t)


def _frozen_copy(M: Any) -> np.ndarray:
    out = np.array(M, dtype=float)
    out.setflags(write=False)
    return out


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
