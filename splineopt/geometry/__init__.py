"""The geometry room: robots and their collision elements, obstacles and scenes, distance backends, and
the certified check.

Arrows: nothing here imports the trajectory, modify or planner rooms; trajectories are read through
:class:`~splineopt.geometry.protocol.TrajectoryLike`.

Modules: :mod:`.robot` (the Robot, its kinematics and allowed pairs) with :mod:`.loading` (URDF / SRDF /
MJCF / pinocchio models), :mod:`.elements` (collision elements and mesh helpers), :mod:`.radii` (speed
radii), :mod:`.srdf`, :mod:`.allowed_pairs`; :mod:`.obstacles` (Obstacle, Scene), :mod:`.motion` (declared
motions), :mod:`.poses` (the pose check); :mod:`.proximity` (the cached distance engine), :mod:`.queries`
(distances, clearance, self_clearance), :mod:`.self_collision`, :mod:`.containment` (inside tests of meshes),
:mod:`.kernels`; :mod:`.certify` (``check``), :mod:`.sweep` (its state machine), :mod:`.reports` (CheckReport,
Conflict), :mod:`.protocol`.
"""

from __future__ import annotations

from .certify import check
from .motion import ConstantVelocity
from .obstacles import Obstacle, Scene
from .protocol import TrajectoryLike
from .proximity import Proximity
from .queries import clearance, distances, self_clearance
from .reports import CheckReport, Conflict
from .robot import CollisionElement, Robot

__all__ = ["Robot", "CollisionElement", "Obstacle", "Scene", "ConstantVelocity", "Proximity", "distances", "clearance",
           "self_clearance", "check", "CheckReport", "Conflict", "TrajectoryLike"]
