"""The exception tree of splineopt.

Every error the library raises on purpose derives from :class:`SplineoptError`.  Errors caused by the
caller's input also derive from :class:`ValueError`, so ``except ValueError`` keeps working for code that
does not know this library.  Solver and collision-backend failures met during planning are reported as a
status in a result object (see :class:`splineopt.Status`); the exceptions below for them are used where
there is no result object to carry the status (a correction whose LP the solver did not solve, say).
"""

from __future__ import annotations

__all__ = [
    "SplineoptError",
    "InputError",
    "KnotError",
    "ShapeError",
    "NonFiniteError",
    "DomainError",
    "MethodError",
    "ModelError",
    "SolverError",
    "CollisionBackendError",
    "FileFormatError",
    "ROSUnavailableError",
    "IllConditionedWarning",
]


class SplineoptError(Exception):
    """Base class of every exception raised by splineopt."""


class InputError(SplineoptError, ValueError):
    """An argument is not what the function accepts; the message names the argument."""


class KnotError(InputError):
    """Knot times are not strictly increasing, too close together, or too few for the engine."""


class TimeResolutionError(KnotError):
    """Knot times so large that their floating-point spacing is too coarse for the knot intervals."""


class ShapeError(InputError):
    """An array argument has the wrong shape; the message prints the shapes involved."""


class NonFiniteError(InputError):
    """An array argument contains NaN or infinity."""


class DomainError(InputError):
    """A value lies outside the domain where it is defined (a time outside the trajectory, say)."""


class MethodError(InputError):
    """An unknown engine, method or criterion, or a method that cannot be used where it was asked for."""


class ModelError(InputError):
    """A robot or obstacle model is missing, malformed or unusable (URDF, mesh, pose)."""


class SolverError(SplineoptError):
    """An LP/QP solver did not return an optimal solution; ``status`` carries the solver's words."""

    def __init__(self, message: str, status: str = "unknown") -> None:
        super().__init__(message)
        self.status = status


class CollisionBackendError(SplineoptError):
    """The collision backend (python-fcl) failed or answered with non-finite values."""


class FileFormatError(InputError):
    """A file or dictionary is not in a format :mod:`splineopt.io` reads; the message says where and what."""


class ROSUnavailableError(SplineoptError, ImportError):
    """The ROS 2 Python message packages needed by ``JointTrajectory.to_ros`` cannot be imported."""


class IllConditionedWarning(UserWarning):
    """A computation is numerically ill-conditioned; results may lose accuracy."""
