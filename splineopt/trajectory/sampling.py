"""The checked front door of sampling a trajectory into the ROS JointTrajectory layout."""

from __future__ import annotations

from typing import Any

from ..errors import InputError
from .base import Trajectory
from .joint_trajectory import JointTrajectory, sample

__all__ = ["to_joint_trajectory"]


def to_joint_trajectory(traj: Trajectory, joint_names: Any = None, dt: float = 0.01, *,
                        include_knots: bool = False, t_start: float | None = None) -> JointTrajectory:
    """Sample ``traj`` into a :class:`~splineopt.io.JointTrajectory` (see
    :func:`splineopt.trajectory.joint_trajectory.sample` for the parameters and the sample times).

    Raises
    ------
    InputError
        ``traj`` is not a Trajectory, ``joint_names`` is not a sequence of str.
    ShapeError
        ``joint_names`` does not hold one name per joint.
    NonFiniteError, DomainError
        ``dt`` NaN / inf, below 1e-9 s, or so small that more than 10⁷ samples would be made.
    """
    if not isinstance(traj, Trajectory):
        raise InputError(f"traj must be a splineopt.Trajectory, got {type(traj).__name__}")
    return sample(traj, joint_names=joint_names, dt=dt, include_knots=include_knots, t_start=t_start)
