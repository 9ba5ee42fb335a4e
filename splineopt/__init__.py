"""splineopt: joint-space spline trajectories with constant-time, continuity-preserving local modification.

The front doors are :func:`plan` (build a trajectory with any engine), :meth:`Trajectory.modify` (move a
knot locally) and, for collision-aware use, :func:`splineopt.planner.avoid`.  SI units and radians
throughout.
"""

from __future__ import annotations

from . import io, models, planner  # noqa: E402  (modules of the public API)
from ._modify import CRITERIA, METHODS, Correction, ModificationRecord
from .check import CheckReport, Conflict, check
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
from .obstacles import Obstacle, Scene
from .planner import AvoidResult, Limits, Planner, avoid
from .planning import plan
from .proximity import Proximity, clearance, distances, self_clearance
from .retime import retime
from .robot import Robot
from .status import Status
from .trajectory import ENGINES, Trajectory

__version__ = "0.1.0"

__all__ = [
    "plan", "Trajectory", "Status", "Robot", "Obstacle", "Scene", "Proximity", "distances", "clearance",
    "self_clearance", "check", "CheckReport", "Conflict", "models", "planner", "io", "avoid", "Planner",
    "AvoidResult", "Limits", "ENGINES", "METHODS", "CRITERIA", "Correction", "ModificationRecord",
    "SplineoptError", "InputError", "KnotError", "ShapeError", "NonFiniteError", "DomainError", "MethodError",
    "ModelError", "SolverError", "CollisionBackendError", "IllConditionedWarning", "FileFormatError",
    "ROSUnavailableError", "retime",
]
