"""The avoidance demo's scenes: deterministic obstacles placed from the robot's forward kinematics so
that they cut into the original motion by a set depth, and the set-up of robot, trajectory and scene."""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np
import trimesh

from ..errors import MethodError, ModelError
from ..geometry.obstacles import Obstacle, Scene
from ..geometry.queries import clearance
from ..geometry.robot import Robot
from ..models import robot as load_robot
from ..trajectory import METHODS, Trajectory, plan

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class DemoScene:
    """A bundled demo scene.

    Attributes
    ----------
    robot : str
        Bundled robot name (:func:`splineopt.models.robot`).
    times : tuple of float, length n+1
        Knot times [s].
    waypoints : tuple of tuple of float, shape (n+1, dof)
        Joint positions at the knots [rad], inside the joint limits.
    t_now : float
        When the obstacle appears [s]; the trajectory on [t_0, t_now] is already executed.
    t_hit : float
        The time [s] at which the original motion cuts into the obstacle by ``depth``.
    anchor : str
        The link frame whose origin the obstacle is placed against at ``t_hit``.
    side : {"up", "radial"}
        Where the obstacle comes from: above the anchor's path, or outward from the base's z axis; the
        direction is made orthogonal to the anchor's velocity at ``t_hit``.
    shape : {"sphere", "cylinder"}
        The obstacle (a cylinder stands along the world z axis).
    radius : float
        [m].
    length : float
        Cylinder length [m] (unused for a sphere).
    depth : float
        How far the obstacle cuts into the robot at ``t_hit`` [m]: the clearance there is ``-depth``.
    view : {"3d", "top"}
        How the closest approach is drawn.
    """

    robot: str
    times: tuple[float, ...]
    waypoints: tuple[tuple[float, ...], ...]
    t_now: float
    t_hit: float
    anchor: str
    side: str
    shape: str
    radius: float
    length: float
    depth: float
    view: str


# The 7-joint arm sweeps its wrist from the right (-y) through the front (+x) to the left (+y) in 10 s,
# reaching out and down in the middle: joint 1 turns from -1.5 to 1.5 rad, the shoulder (2) and elbow (4)
# open and close again, the wrist joints vary a little.  Every value is inside the joint limits (joint 4
# must stay in [-3.07, -0.07] rad, joint 6 in [-0.02, 3.75] rad); peak speeds stay below a quarter of the
# velocity limits.
_ARM7_WAYPOINTS = (
    (-1.50, -0.30, 0.00, -2.20, 0.00, 1.90, 0.80),
    (-1.20, 0.00, 0.10, -2.00, 0.10, 2.00, 0.70),
    (-0.85, 0.30, 0.15, -1.75, 0.15, 2.05, 0.60),
    (-0.50, 0.50, 0.10, -1.50, 0.10, 2.00, 0.50),
    (-0.15, 0.60, 0.00, -1.35, 0.00, 1.95, 0.40),
    (0.20, 0.55, -0.10, -1.40, -0.10, 1.95, 0.40),
    (0.55, 0.40, -0.15, -1.60, -0.15, 2.00, 0.50),
    (0.90, 0.20, -0.15, -1.85, -0.15, 2.05, 0.60),
    (1.20, 0.00, -0.10, -2.05, -0.10, 2.05, 0.70),
    (1.40, -0.15, -0.05, -2.20, -0.05, 2.00, 0.80),
    (1.50, -0.30, 0.00, -2.30, 0.00, 1.95, 0.80),
)

# The planar arm sweeps from -90 deg to +57 deg about its base with the elbow bent and unbending, so that
# the tip can pull in (a straight arm cannot retract its tip radially).
_PLANAR4_WAYPOINTS = (
    (-1.60, 1.10, 0.70, 0.40),
    (-1.35, 1.00, 0.65, 0.35),
    (-1.05, 0.90, 0.60, 0.30),
    (-0.75, 0.80, 0.55, 0.25),
    (-0.45, 0.70, 0.50, 0.20),
    (-0.15, 0.55, 0.40, 0.10),
    (0.15, 0.40, 0.25, 0.00),
    (0.45, 0.20, 0.10, -0.10),
    (0.70, 0.00, -0.10, -0.20),
    (0.90, -0.20, -0.30, -0.30),
    (1.00, -0.35, -0.45, -0.40),
)

_TIMES = tuple(float(t) for t in range(11))

#: the bundled scenes by robot name
SCENES: dict[str, DemoScene] = {
    # a ball drops in above the wrist's path 1.5 s ahead: the arm ducks under it
    "arm7": DemoScene("arm7", _TIMES, _ARM7_WAYPOINTS, t_now=2.0, t_hit=3.5, anchor="link7", side="up",
                      shape="sphere", radius=0.10, length=0.0, depth=0.05, view="3d"),
    # a post appears just beyond the tip's arc 1.5 s ahead: the arm pulls its tip in
    "planar4": DemoScene("planar4", _TIMES, _PLANAR4_WAYPOINTS, t_now=2.0, t_hit=3.5, anchor="tool",
                         side="radial", shape="cylinder", radius=0.10, length=0.20, depth=0.05, view="top"),
}

#: samples of the dense clearance and deviation grids on [t_0, t_n]
DENSE_SAMPLES = 2001
#: bisection steps of the obstacle placement (the bracket shrinks to 2**-60 of its length)
_PLACEMENT_STEPS = 60


@dataclass
class DemoSetup:
    """A scene made concrete: the robot, the planned trajectory and the placed obstacle.

    Attributes
    ----------
    spec : DemoScene
    robot : Robot
    trajectory : Trajectory
        Through ``spec.waypoints`` with zero end velocities.
    obstacle : Obstacle
    scene : Scene
    centre : ndarray, shape (3,)
        The obstacle's centre [m] (world frame).
    mesh : trimesh.Trimesh
        The obstacle's surface in the world frame (for drawing).
    """

    spec: DemoScene
    robot: Robot
    trajectory: Trajectory
    obstacle: Obstacle
    scene: Scene
    centre: np.ndarray
    mesh: trimesh.Trimesh


# -- the scene -------------------------------------------------------------------------------------------
def engine_for_method(method: str | None) -> str:
    """The trajectory engine a modification method belongs to (``None``: the B-spline default)."""
    if method is None:
        return "bspline"
    for engine in ("bspline", "cubic", "trig3"):
        if method in METHODS[engine]:
            return engine
    known = sorted({m for ms in METHODS.values() for m in ms})
    raise MethodError(f"method must be one of {', '.join(map(repr, known))}, got {method!r}")


def _obstacle(spec: DemoScene, centre: np.ndarray) -> Obstacle:
    pose = np.eye(4)
    pose[:3, 3] = centre
    if spec.shape == "sphere":
        return Obstacle.sphere(spec.radius, pose=pose, name="ball")
    if spec.shape == "cylinder":
        return Obstacle.cylinder(spec.radius, spec.length, pose=pose, name="post")
    raise ModelError(f"shape must be 'sphere' or 'cylinder', got {spec.shape!r}")


def _obstacle_mesh(spec: DemoScene, centre: np.ndarray) -> trimesh.Trimesh:
    if spec.shape == "sphere":
        mesh = trimesh.creation.icosphere(subdivisions=3, radius=spec.radius)
    else:
        mesh = trimesh.creation.cylinder(radius=spec.radius, height=spec.length, sections=64)
    mesh.apply_translation(centre)
    return mesh


def _placement_direction(robot: Robot, traj: Trajectory, spec: DemoScene) -> tuple[np.ndarray, np.ndarray]:
    """The anchor's position p [m] at t_hit and the unit direction n the obstacle is moved along."""
    q = traj(spec.t_hit)
    p = robot.fk(q)[spec.anchor][:3, 3]
    v = robot.point_jacobian(q, spec.anchor, np.zeros(3)) @ traj(spec.t_hit, 1)  # [m/s]
    if spec.side == "up":
        d = np.array([0.0, 0.0, 1.0])
    elif spec.side == "radial":
        d = np.array([p[0], p[1], 0.0])
    else:
        raise ModelError(f"side must be 'up' or 'radial', got {spec.side!r}")
    vv = float(v @ v)
    n = d - (d @ v) / vv * v if vv > 0 else d
    norm = float(np.linalg.norm(n))
    if norm == 0.0:
        raise ModelError(f"scene {spec.robot!r}: the placement direction is parallel to the anchor's "
                         "velocity")
    return p, n / norm


def _place(robot: Robot, traj: Trajectory, spec: DemoScene) -> np.ndarray:
    """The obstacle centre c = p + s n with clearance(q(t_hit)) = -depth, s found by bisection.

    At s = 0 the obstacle is centred on the anchor (deep inside); s grows until the clearance exceeds
    -depth, then the bracket is bisected.  Every step is deterministic.
    """
    p, n = _placement_direction(robot, traj, spec)
    q = traj(spec.t_hit)

    def depth_at(s: float) -> float:
        return clearance(robot, Scene([_obstacle(spec, p + s * n)]), q) + spec.depth

    lo, hi = 0.0, spec.radius
    if depth_at(lo) >= 0.0:
        raise ModelError(f"scene {spec.robot!r}: an obstacle centred on {spec.anchor!r} does not cut "
                         f"{spec.depth} m into the robot; choose a larger radius")
    while depth_at(hi) < 0.0:
        lo, hi = hi, 2.0 * hi
        if hi > 100.0:
            raise ModelError(f"scene {spec.robot!r}: no placement found along {n.tolist()}")
    for _ in range(_PLACEMENT_STEPS):
        mid = 0.5 * (lo + hi)
        if depth_at(mid) < 0.0:
            lo = mid
        else:
            hi = mid
    return p + hi * n


def setup(robot: str = "arm7", *, method: str | None = None) -> DemoSetup:
    """Build the bundled scene of ``robot``: the robot, the planned trajectory and the placed obstacle.

    Parameters
    ----------
    robot : {"arm7", "planar4"}
    method : str, optional
        The modification method; it selects the trajectory engine (see :func:`engine_for_method`).
    """
    if robot not in SCENES:
        raise ModelError(f"robot must be one of the demo robots {tuple(SCENES)}, got {robot!r}")
    spec = SCENES[robot]
    rob = load_robot(spec.robot)
    q = np.array(spec.waypoints)
    if q.shape != (len(spec.times), rob.dof):
        raise ModelError(f"scene {robot!r}: waypoints have shape {q.shape}, expected "
                         f"({len(spec.times)}, {rob.dof})")
    if np.any(q < rob.lower) or np.any(q > rob.upper):
        raise ModelError(f"scene {robot!r}: a waypoint lies outside the joint limits")
    traj = plan(spec.times, q, engine=engine_for_method(method))
    centre = _place(rob, traj, spec)
    obstacle = _obstacle(spec, centre)
    return DemoSetup(spec, rob, traj, obstacle, Scene([obstacle]), centre, _obstacle_mesh(spec, centre))


# -- independent numbers -----------------------------------------------------------------------------------
def dense_clearance(robot: Robot, scene: Scene, traj: Trajectory, ts: np.ndarray, *,
                    label: str = "") -> np.ndarray:
    """Clearance [m] of ``traj`` at every time of ``ts`` (k,) with :func:`splineopt.proximity.clearance`."""
    out = np.empty(ts.size)
    qs = traj(ts)
    step = max(ts.size // 4, 1)
    for k, (t, q) in enumerate(zip(ts, qs)):
        out[k] = clearance(robot, scene, q, t=float(t))
        if label and (k + 1) % step == 0:
            logger.info("  clearance %s: %d / %d samples", label, k + 1, ts.size)
    return out
