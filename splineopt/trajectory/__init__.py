"""The trajectory types and :func:`plan`: the user-facing value of the package.

A :class:`Trajectory` is one of three engine types (:class:`CubicTrajectory`, :class:`BSplineTrajectory`,
:class:`TrigTrajectory`, all subclasses of it); :func:`plan` builds one and :meth:`Trajectory.modify` hands
the work to the kernels of :mod:`splineopt.modify`.  Imports :mod:`splineopt.splines` and
:mod:`splineopt.modify` only.
"""

from ..modify import CRITERIA, Correction
from ._args import ModificationRecord
from .base import Trajectory
from .bspline import BSplineTrajectory
from .cubic import CubicTrajectory
from .joint_trajectory import JointTrajectory
from .plan import DEFAULT_METHOD, ENGINE_TYPES, ENGINES, METHODS, MIN_KNOTS, plan
from .sampling import to_joint_trajectory
from .trig import TrigTrajectory

__all__ = ["Trajectory", "CubicTrajectory", "BSplineTrajectory", "TrigTrajectory", "plan", "ENGINES",
           "ENGINE_TYPES", "METHODS", "CRITERIA", "DEFAULT_METHOD", "MIN_KNOTS", "Correction",
           "ModificationRecord", "JointTrajectory", "to_joint_trajectory"]
