"""splineopt: joint-space spline trajectories with constant-time, continuity-preserving local modification.

The front doors are :func:`plan` (build a trajectory with any engine), :meth:`Trajectory.modify` (move a
knot locally) and, for collision-aware use, :func:`splineopt.planner.avoid`.  SI units and radians
throughout.
"""

from __future__ import annotations

from ._modify import CRITERIA, METHODS, Correction, ModificationRecord
from .errors import (
    CollisionBackendError,
    DomainError,
    FileFormatError,
    IllConditionedWarning,
    InputError,
    KnotError,
    MethodError,
    ModelError,
    NonFiniteError,
    ROSUnavailableError,
    ShapeError,
    SolverError,
    SplineoptError,
)
from .planning import plan
from .trajectory import ENGINES, Trajectory

__version__ = "0.1.0"

__all__ = [
    "plan", "Trajectory", "ENGINES", "METHODS", "CRITERIA", "Correction", "ModificationRecord",
    "SplineoptError", "InputError", "KnotError", "ShapeError", "NonFiniteError", "DomainError", "MethodError",
    "ModelError", "SolverError", "CollisionBackendError", "IllConditionedWarning", "FileFormatError",
    "ROSUnavailableError",
]
