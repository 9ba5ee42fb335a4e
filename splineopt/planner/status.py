"""Outcome codes of the collision-aware planner."""

from __future__ import annotations

import enum

__all__ = ["Status"]


class Status(enum.Enum):
    """What :func:`splineopt.planner.avoid` did.

    CLEAR
        The trajectory was already certified clear on [t_now, t_n]; it is returned unchanged.
    MODIFIED
        Knots were moved and the changed spans re-checked: certified clear on [t_now, t_n].
    INFEASIBLE
        No local fix was found within the limits, trust region, knot and iteration caps; ``reason`` says
        why and the best attempt (not certified) is returned.
    START_IN_COLLISION
        The robot is already closer than the margin at t_now; nothing after it can change that.
    GOAL_IN_COLLISION
        The fixed end configuration q(t_n) is closer than the margin.
    BUDGET_EXCEEDED
        ``time_budget`` ran out; the best certified trajectory found so far is returned (the input if
        none), with ``certified`` saying whether it is certified.
    SOLVER_FAILED
        The QP solver failed (inaccurate, non-finite, an exception): ``reason`` carries its words.
    CHECK_FAILED
        The collision check could not certify for a reason other than a conflict (backend failure,
        sample cap): ``reason`` carries the check's words.
    """

    CLEAR = "clear"
    MODIFIED = "modified"
    INFEASIBLE = "infeasible"
    START_IN_COLLISION = "start_in_collision"
    GOAL_IN_COLLISION = "goal_in_collision"
    BUDGET_EXCEEDED = "budget_exceeded"
    SOLVER_FAILED = "solver_failed"
    CHECK_FAILED = "check_failed"

    @property
    def ok(self) -> bool:
        """True for the statuses whose trajectory is certified clear (CLEAR, MODIFIED)."""
        return self in (Status.CLEAR, Status.MODIFIED)
