"""The results of :func:`splineopt.check`: the report and its conflicts."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CheckReport", "Conflict"]


@dataclass(frozen=True)
class Conflict:
    """A time interval in which one link comes closer than the margin to one obstacle or to another link.

    Attributes
    ----------
    t_start, t_end : float
        The interval [s]; each end is within ``time_tol`` of the true crossing of the margin, on the outside.
    link : str
    obstacle : str
        The obstacle's name; for ``kind="self"`` the other link.
    min_distance : float
        The smallest distance sampled in the interval [m] (negative: penetration depth; 0.0 with
        ``depth_known=False``: in collision, depth unknown).
    knots : ndarray of int
        The knot indices whose modification can change the trajectory on the interval.
    depth_known : bool
        False if some sample found the pair in collision with unknown depth.
    t_min : float
        Time of ``min_distance`` [s].
    kind : str
        ``"obstacle"`` or ``"self"`` (two links of the robot, see :mod:`splineopt.self_collision`).
    """

    t_start: float
    t_end: float
    link: str
    obstacle: str
    min_distance: float
    knots: np.ndarray = field(repr=False)
    depth_known: bool = True
    t_min: float = float("nan")
    kind: str = "obstacle"


@dataclass(frozen=True)
class CheckReport:
    """Result of :func:`check`.

    Attributes
    ----------
    certified : bool
        True iff the clearance is proved ``>= margin`` on the whole ``t_span``.
    min_clearance : float
        The smallest clearance to the obstacles at the samples [m] (exact at every sample).
    min_clearance_time : float
        Where it occurred [s].
    conflicts : tuple of Conflict
        Sorted by ``t_start``.
    uncovered : tuple of (float, float)
        Stretches [s] the certification could not cover (steps below ``time_tol``); with the conflicts they
        hold every time at which the clearance is below the margin.
    samples : int
        Samples of the forward sweep.
    evaluations : int
        Configurations evaluated in total (samples plus bisection steps).
    queries : int
        FCL distance calls.
    outside_limits : tuple of float
        Sample times at which the configuration was outside the joint limits (at most 100 listed).
    margin : float
        [m].
    t_span : (float, float)
        [s].
    reason : str or None
        Why the report is not certified, in words (None when certified).
    compute_time : float
        Wall-clock time of the check [s].
    sample_times, sample_clearances : ndarray
        The sweep's samples [s] and the exact clearance at each [m] (bisection steps not included).
    complete : bool
        False when the sweep did not reach the end of ``t_span`` (a collision-backend failure, a
        non-finite bound, ``max_samples`` or ``time_budget``): then nothing after the stop is known,
        conflicts included.
    budget_exceeded : bool
        True when the sweep stopped because ``time_budget`` was spent.
    min_self_clearance : float
        The smallest distance between two checked links of the robot at the samples [m] (``inf`` when
        ``self_collision=False`` or no pair was evaluated exactly).
    """

    certified: bool
    min_clearance: float
    min_clearance_time: float
    conflicts: tuple[Conflict, ...]
    uncovered: tuple[tuple[float, float], ...]
    samples: int
    evaluations: int
    queries: int
    outside_limits: tuple[float, ...]
    margin: float
    t_span: tuple[float, float]
    reason: str | None
    compute_time: float
    sample_times: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    sample_clearances: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    complete: bool = True
    budget_exceeded: bool = False
    min_self_clearance: float = math.inf
