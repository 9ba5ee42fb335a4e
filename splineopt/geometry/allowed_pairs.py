"""Allowed pairs without an SRDF: the link pairs that never separate over random configurations."""

from __future__ import annotations

from typing import Any

import fcl
import numpy as np

from ..errors import InputError

__all__ = ["never_separating_pairs", "NEVER_SEPARATE_SAMPLES", "NEVER_SEPARATE_SEED"]


#: Random configurations drawn by :func:`never_separating_pairs` (MoveIt's setup assistant samples the same
#: way; 200 draws leave a pair that separates in 5 % of the configuration space in the list with probability
#: 0.95**200 < 4e-5).
NEVER_SEPARATE_SAMPLES = 200


#: Seed of those draws, so that a robot's allowed pairs do not change from one load to the next.
NEVER_SEPARATE_SEED = 20240


def never_separating_pairs(
    robot: Any, *, samples: int = NEVER_SEPARATE_SAMPLES, seed: int = NEVER_SEPARATE_SEED
) -> frozenset:
    """Link pairs in collision in every one of ``samples`` random configurations.

    The configurations are uniform within the joint limits (``[-pi, pi]`` [rad] where a limit is infinite),
    drawn with ``numpy.random.default_rng(seed)``.  A pair counts as in collision when the FCL distance of
    some pair of their elements is <= 0 [m]; only the pairs of :meth:`Robot.self_pairs` are tried.  A pair
    that separates in even one configuration is a real self-collision candidate and is not returned.

    Returns
    -------
    frozenset of frozenset of str
        The link pairs.
    """
    if not isinstance(samples, int) or samples < 1:
        raise InputError(f"samples must be a positive int, got {samples!r}")
    by_links: dict[frozenset, list[tuple[int, int]]] = {}
    for a, b in robot.self_pairs():
        by_links.setdefault(frozenset((robot.elements[a].link, robot.elements[b].link)), []).append((a, b))
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    rng = np.random.default_rng(seed)
    request = fcl.DistanceRequest(enable_nearest_points=False, enable_signed_distance=False)
    for _ in range(samples):
        if not by_links:
            break
        robot.place(rng.uniform(lo, hi))
        for k in range(len(robot.elements)):
            robot.placed_object(k)
        objs = robot._objects
        by_links = {
            key: pairs
            for key, pairs in by_links.items()
            if any(fcl.distance(objs[a], objs[b], request, fcl.DistanceResult()) <= 0.0 for a, b in pairs)
        }
    return frozenset(by_links)
