"""splineopt: joint-space spline trajectories with constant-time, continuity-preserving local modification.

The front doors are :func:`plan` (build a trajectory with any engine), :meth:`Trajectory.modify` (move a
knot locally) and, for collision-aware use, :func:`splineopt.planner.avoid`.  SI units and radians
throughout.

``import splineopt`` loads the spline side only (numpy and scipy); the geometry and planner names
(``Robot``, ``Scene``, ``check``, ``avoid``, ``models``, ...) are imported on first use, together with
their backends (pinocchio, coal, python-fcl, trimesh, osqp).
"""

from __future__ import annotations

import importlib
from typing import Any

from . import io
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
    TimeResolutionError,
)
from .trajectory import CRITERIA, ENGINES, METHODS, Correction, ModificationRecord, Trajectory, plan

__version__ = "0.1.0"

#: names resolved on first use: name -> (module, attribute or None for the module itself)
_LAZY = {
    "models": (".models", None),
    "planner": (".planner", None),
    "geometry": (".geometry", None),
    "Status": (".planner.status", "Status"),
    "Robot": (".geometry.robot", "Robot"),
    "Obstacle": (".geometry.obstacles", "Obstacle"),
    "Scene": (".geometry.obstacles", "Scene"),
    "ConstantVelocity": (".geometry.motion", "ConstantVelocity"),
    "Proximity": (".geometry.proximity", "Proximity"),
    "distances": (".geometry.queries", "distances"),
    "clearance": (".geometry.queries", "clearance"),
    "self_clearance": (".geometry.queries", "self_clearance"),
    "check": (".geometry.certify", "check"),
    "CheckReport": (".geometry.reports", "CheckReport"),
    "Conflict": (".geometry.reports", "Conflict"),
    "avoid": (".planner", "avoid"),
    "Planner": (".planner", "Planner"),
    "AvoidResult": (".planner", "AvoidResult"),
    "Limits": (".planner", "Limits"),
    "retime": (".trajectory.retime", "retime"),
}


def __getattr__(name: str) -> Any:
    entry = _LAZY.get(name)
    if entry is None:
        raise AttributeError(f"module 'splineopt' has no attribute {name!r}")
    module = importlib.import_module(entry[0], __name__)
    value = module if entry[1] is None else getattr(module, entry[1])
    globals()[name] = value  # resolved once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))





__all__ = [
    "plan", "Trajectory", "Status", "Robot", "Obstacle", "Scene", "ConstantVelocity", "Proximity", "distances",
    "clearance",
    "self_clearance", "check", "CheckReport", "Conflict", "models", "planner", "io", "avoid", "Planner",
    "AvoidResult", "Limits", "ENGINES", "METHODS", "CRITERIA", "Correction", "ModificationRecord",
    "SplineoptError", "InputError", "KnotError", "ShapeError", "NonFiniteError", "DomainError", "MethodError",
    "ModelError", "SolverError", "CollisionBackendError", "IllConditionedWarning", "FileFormatError",
    "ROSUnavailableError", "TimeResolutionError", "retime",
]
