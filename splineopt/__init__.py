"""splineopt: joint-space spline trajectories with constant-time local modification."""

from .errors import *  # noqa: F401,F403
