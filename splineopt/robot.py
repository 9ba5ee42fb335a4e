"""Robot kinematics and collision geometry from URDF (+ SRDF), MJCF or pinocchio models.

Kinematics come from pinocchio (``pin.buildModelFromXML``); the URDF ``<collision>`` elements are parsed here
so that missing meshes are reported with the link and the path, and each becomes a python-fcl object
(:meth:`Robot.from_mjcf` and :meth:`Robot.from_pinocchio` map pinocchio's ``GeometryObject`` s instead):

``collision="convex"`` (default)
    the convex hull of each mesh as ``fcl.Convex`` -- FCL returns a true signed distance (penetration depth).
``collision="capsule"``
    the smallest-radius capsule around the principal axis of the geometry that encloses all of it.
``collision="mesh"``
    the raw triangles as ``fcl.BVHModel``; FCL gives no penetration depth for a BVH, so an overlapping pair
    is reported "in collision, depth unknown" (``Proximity.depth_known = False``), never with a number.

URDF primitives (box, sphere, cylinder, and the non-standard capsule) stay FCL primitives except in
``"capsule"`` mode.

Speed radii (used by :func:`splineopt.check` for certification)
--------------------------------------------------------------
For every collision element ``e`` and every joint ``j`` that moves it, :attr:`Robot.element_radii` holds a
configuration-independent ``r_{j,e}`` such that every point ``p`` of the element satisfies
``|v_p| <= sum_j |qdot_j| r_{j,e}``.  For a revolute joint ``r_{j,e}`` bounds the distance from ``p`` to the
axis of joint ``j``: the distance of the next joint origin on the chain to the axis (constant, it is fixed in
the body of ``j``), plus the lengths of the further joint offsets (constant by rigidity; a prismatic joint on
the way adds its stroke ``|q|``), plus the element's largest distance from its own joint origin (triangle
inequality).  For the element's own joint the exact largest distance to the axis is used.  A prismatic joint
contributes ``r = 1`` [m/m].  The geometry is bounded through the vertices of a set that contains it
(hull vertices, or capsule / cylinder segment end points plus the radius), so the bound is sound.  The
radii are affine in the prismatic strokes (:meth:`Robot.speed_radii`); :func:`splineopt.check` evaluates
them at the strokes the trajectory can reach over each step, never at the joint limits, so a slider driven
outside its URDF range (or one without a range) keeps the certificate sound.

Planned and locked joints
-------------------------
``joints=`` (names, or an SRDF group) picks the planned joints; the others are locked (``locked=``, an SRDF
group state, a URDF mimic, or the neutral value) and removed with ``pinocchio.buildReducedModel``, so that
:attr:`Robot.dof` counts the planned joints only and every collision element hangs on the joint of the
reduced model that moves it.  Self-collision checks skip :attr:`Robot.allowed_pairs`: the SRDF's
``<disable_collisions>`` (plus links rigid to one body) when an SRDF is given, else the adjacent links and
the pairs that never separate (:func:`never_separating_pairs`).

Joint limits follow URDF: a ``<limit>`` without ``lower`` / ``upper`` means 0 for both (a revolute or
prismatic joint without ``<limit>`` is taken as unbounded); continuous joints have none.
"""

from __future__ import annotations

import logging
import os
import pickle
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import fcl
import numpy as np
import pinocchio as pin
import trimesh

from ._srdf import Srdf, read_srdf, state_value
from ._validation import as_float_array
from .containment import MeshSolid
from .errors import DomainError, InputError, MethodError, ModelError, ShapeError

__all__ = ["Robot", "CollisionElement", "COLLISION_MODES", "never_separating_pairs", "NEVER_SEPARATE_SAMPLES"]

logger = logging.getLogger(__name__)

COLLISION_MODES = ("convex", "capsule", "mesh")

#: Relative safety inflation of fitted capsules, so that rounding never leaves a vertex outside.
_CAPSULE_INFLATION = 1e-9

#: Random configurations drawn by :func:`never_separating_pairs` (MoveIt's setup assistant samples the same
#: way; 200 draws leave a pair that separates in 5 % of the configuration space in the list with probability
#: 0.95**200 < 4e-5).
NEVER_SEPARATE_SAMPLES = 200

#: Seed of those draws, so that a robot's allowed pairs do not change from one load to the next.
NEVER_SEPARATE_SEED = 20240

#: Pinocchio stores "no limit" as the largest double; magnitudes above this are read as unbounded.
_PIN_NO_LIMIT = 1e300


@dataclass(frozen=True)
class CollisionElement:
    """One collision geometry of a robot link.

    Attributes
    ----------
    link : str
        The URDF link it belongs to.
    joint : int
        The pinocchio joint index the link is rigidly attached to (0: the fixed base).
    offset : ndarray, shape (4, 4)
        Pose of the geometry in the frame of ``joint``.
    geometry : fcl.CollisionGeometry
        The python-fcl shape.
    kind : str
        ``"primitive"``, ``"convex"``, ``"capsule"`` or ``"mesh"``.
    depth_known : bool
        Whether FCL reports a penetration depth for this shape (False for a BVH mesh).
    points : ndarray, shape (m, 3)
        Points in the geometry frame whose convex hull, inflated by ``inflation`` [m], contains the geometry.
    inflation : float
        See ``points`` [m].
    solid : MeshSolid or None
        For a BVH mesh (``kind="mesh"``): the solid it bounds, geometry frame (inside tests).
    """

    link: str
    joint: int
    offset: np.ndarray
    geometry: Any
    kind: str
    depth_known: bool
    points: np.ndarray
    inflation: float
    solid: Any = None


# ----------------------------------------------------------------------------------------------------------
# small geometry helpers (shared with obstacles.py)


def rpy_matrix(rpy: Sequence[float]) -> np.ndarray:
    """Rotation matrix of URDF roll-pitch-yaw angles [rad]: ``Rz(yaw) Ry(pitch) Rx(roll)``."""
    r, p, y = (float(a) for a in rpy)
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def convex_from_mesh(mesh: trimesh.Trimesh, what: str) -> tuple[Any, np.ndarray]:
    """Return ``(fcl.Convex, hull vertices)`` of the convex hull of ``mesh``.

    Raises :class:`ModelError` when the hull cannot be built (flat or degenerate point sets); warns when the
    hull is not watertight (FCL is then given the hull as it is).
    """
    try:
        hull = mesh.convex_hull
    except Exception as exc:  # qhull raises its own error types
        raise ModelError(f"{what}: the convex hull could not be computed ({exc})") from exc
    if len(hull.faces) < 4 or hull.volume <= 0:
        raise ModelError(f"{what}: the mesh is flat or degenerate; its convex hull has no volume")
    if not hull.is_watertight:
        warnings.warn(f"{what}: the convex hull is not watertight; it is used as it is", stacklevel=3)
    verts = np.ascontiguousarray(hull.vertices, dtype=float)
    faces = np.hstack([np.full((len(hull.faces), 1), 3), hull.faces]).astype(np.int64).ravel()
    return fcl.Convex(verts, len(hull.faces), faces), verts


def bvh_from_mesh(mesh: trimesh.Trimesh) -> Any:
    """Return an ``fcl.BVHModel`` of the triangles of ``mesh``."""
    bvh = fcl.BVHModel()
    bvh.beginModel(len(mesh.vertices), len(mesh.faces))
    bvh.addSubModel(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64))
    bvh.endModel()
    return bvh


def fit_capsule(points: np.ndarray) -> tuple[float, float, np.ndarray]:
    """Fit a capsule that encloses ``points`` (m, 3).

    The axis is the principal direction of the points through their centroid; the radius is the largest
    distance from it; the segment is the shortest one along the axis that keeps every point within the
    radius.  Returns ``(radius [m], length [m], pose (4, 4))`` with the capsule along the pose's z axis,
    centred at its origin (the convention of ``fcl.Capsule``).
    """
    c = points.mean(axis=0)
    x = points - c
    if len(points) >= 2 and np.any(x):
        _, _, vt = np.linalg.svd(x, full_matrices=False)
        axis = vt[0]
    else:
        axis = np.array([0.0, 0.0, 1.0])
    s = x @ axis
    perp = np.linalg.norm(x - np.outer(s, axis), axis=1)
    radius = float(perp.max())
    slack = np.sqrt(np.maximum(radius**2 - perp**2, 0.0))
    a = float(np.min(s + slack))
    b = float(np.max(s - slack))
    if a > b:  # the points fit in a sphere around the axis point (a + b) / 2 with a larger radius
        mid = 0.5 * (a + b)
        radius = float(np.linalg.norm(x - mid * axis, axis=1).max())
        a = b = mid
    radius = radius * (1 + _CAPSULE_INFLATION) + _CAPSULE_INFLATION  # rounding never leaves a point out
    centre = c + 0.5 * (a + b) * axis
    pose = np.eye(4)
    pose[:3, :3] = rotation_z_to(axis)
    pose[:3, 3] = centre
    return radius, b - a, pose


def rotation_z_to(axis: np.ndarray) -> np.ndarray:
    """A rotation matrix whose z column is the unit vector ``axis``."""
    z = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def check_mesh(mesh: Any, what: str) -> trimesh.Trimesh:
    """Validate a loaded mesh: a Trimesh with faces and finite vertices."""
    if isinstance(mesh, trimesh.Scene):
        mesh = mesh.to_geometry() if hasattr(mesh, "to_geometry") else mesh.dump(concatenate=True)
    if not isinstance(mesh, trimesh.Trimesh):
        raise ModelError(f"{what}: expected a triangle mesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0:
        raise ModelError(f"{what}: the mesh has no faces")
    if not np.all(np.isfinite(mesh.vertices)):
        raise ModelError(f"{what}: the mesh has non-finite (NaN or inf) vertices")
    return mesh


def load_mesh(path: str | os.PathLike, what: str) -> trimesh.Trimesh:
    """Load a mesh file with trimesh (STL, OBJ, DAE, ...), raising :class:`ModelError` naming ``what``."""
    p = Path(path)
    if not p.is_file():
        raise ModelError(f"{what}: mesh file not found: {p}")
    try:
        mesh = trimesh.load(str(p), force="mesh", process=False)
    except Exception as exc:
        raise ModelError(f"{what}: trimesh could not load the mesh file {p} ({exc})") from exc
    mesh = check_mesh(mesh, f"{what} ({p})")  # before processing, which would drop NaN vertices silently
    mesh.merge_vertices()
    return mesh


def capsule_points(radius: float, length: float) -> tuple[np.ndarray, float]:
    """Bounding set of an fcl capsule / cylinder along z: the segment end points and the radius."""
    h = 0.5 * length
    return np.array([[0.0, 0.0, -h], [0.0, 0.0, h]]), float(radius)


# ----------------------------------------------------------------------------------------------------------


class Robot:
    """A serial or tree robot: pinocchio kinematics plus python-fcl collision geometry per link.

    Build it with :meth:`from_urdf`, :meth:`from_mjcf`, :meth:`from_pinocchio` or
    :func:`splineopt.models.robot`.

    Attributes
    ----------
    dof : int
        Number of planned joint coordinates (one per revolute / prismatic / continuous joint that is not
        locked).
    joint_names : tuple of str, length dof
        The planned joints, in the model's (tree) order.
    locked : dict of str to float
        The locked joints and the values [rad] / [m] they are locked at (empty when every joint is planned).
    adjacent_pairs : frozenset of frozenset of str
        Link pairs that are adjacent: on the same moving body (rigidly attached, also through fixed or locked
        joints) or on the two bodies one moving joint connects.
    allowed_pairs : frozenset of frozenset of str
        Link pairs excluded from self-collision checks (see :meth:`from_urdf` for the rule).
    link_names : tuple of str
        Every URDF link, in pinocchio's frame order.
    collision_links : tuple of str
        The links that carry collision geometry (the ``link`` of :class:`splineopt.Proximity`).
    lower, upper : ndarray, shape (dof,)
        Joint limits [rad] (revolute) or [m] (prismatic); ``-inf`` / ``inf`` where the URDF gives none.
    velocity_limit : ndarray, shape (dof,)
        [rad/s] or [m/s]; NaN where the URDF gives none.
    elements : tuple of CollisionElement
    element_radii : ndarray, shape (n_elements, dof)
        Speed radii ``r_{j,e}`` [m/rad] (see the module docstring) for prismatic joints within their limits
        (``inf`` where such a radius depends on an unbounded slider); see :meth:`speed_radii`.
    radii_base, slide_joints, radii_slide
        The radii as an affine function of the prismatic strokes (see :meth:`_radii_decomposition`):
        ``radii_base`` (n_elements, dof) at zero stroke, ``slide_joints`` (P,) the prismatic joints whose
        stroke enters some radius, ``radii_slide`` (P, n_elements, dof) the 0/1 coefficients.
    link_radii : ndarray, shape (n_collision_links, dof)
        ``r_{j,l}``: the largest element radius of each collision link.
    collision : str
        The collision mode used.
    """

    #: how to rebuild this robot when unpickled: (constructor, path, keyword arguments); None when built
    #: from pinocchio models directly (such a robot does not pickle)
    _recipe: tuple[str, str, dict] | None = None

    def __reduce__(self) -> tuple:
        """Pickle as the description the robot was loaded from (the file is read again when unpickled)."""
        if self._recipe is None:
            raise pickle.PicklingError(f"robot {self.name!r} was built from pinocchio models, not from a file "
                                       "(Robot.from_urdf / from_mjcf), so it cannot be rebuilt when unpickled")
        constructor, path, kwargs = self._recipe
        return _rebuild_robot, (constructor, path, kwargs)

    def __init__(
        self,
        model: Any,
        elements: Sequence[CollisionElement],
        *,
        name: str = "robot",
        collision: str = "convex",
        lower: np.ndarray | None = None,
        upper: np.ndarray | None = None,
        velocity_limit: np.ndarray | None = None,
        adjacent: Iterable[Iterable[str]] = (),
        allowed: Iterable[Iterable[str]] | None = None,
        locked: Mapping[str, float] | None = None,
    ) -> None:
        self.model = model
        self.name = name
        self.collision = collision
        joints = [model.joints[i] for i in range(1, model.njoints)]
        self.dof = int(model.nv)
        self.joint_names = tuple(model.names[i] for i in range(1, model.njoints) if model.joints[i].nv > 0)
        self.link_names = tuple(f.name for f in model.frames if f.type == pin.FrameType.BODY)
        self._continuous = [(j.idx_q, j.idx_v) for j in joints if j.nq == 2 and j.nv == 1]
        if any(j.nv > 1 or (j.nq != j.nv and not (j.nq == 2 and j.nv == 1)) for j in joints):
            raise ModelError("robot: only revolute, continuous, prismatic and fixed joints are supported")
        self.lower = np.full(self.dof, -np.inf) if lower is None else np.asarray(lower, float)
        self.upper = np.full(self.dof, np.inf) if upper is None else np.asarray(upper, float)
        vl = np.full(self.dof, np.nan) if velocity_limit is None else np.asarray(velocity_limit, float)
        self.velocity_limit = vl
        self._lo, self._hi = self.lower.tolist(), self.upper.tolist()
        self.elements = tuple(elements)
        links: list[str] = []
        for e in self.elements:
            if e.link not in links:
                links.append(e.link)
        self.collision_links = tuple(links)
        self.element_link = np.array([links.index(e.link) for e in self.elements], dtype=int)
        self.adjacent_pairs = frozenset(frozenset(p) for p in adjacent)
        self.allowed_pairs = self.adjacent_pairs if allowed is None else frozenset(frozenset(p) for p in allowed)
        self.locked = {str(k): float(v) for k, v in (locked or {}).items()}
        self._self_pairs_cache: tuple[frozenset, list[tuple[int, int]]] | None = None
        self._q_pin = pin.neutral(model)
        # one operational frame per element at the geometry's pose, so that pinocchio's C++
        # updateFramePlacements gives every element pose without a Python-level SE3 product
        self._offsets = [pin.SE3(e.offset[:3, :3].copy(), e.offset[:3, 3].copy()) for e in self.elements]
        self._objects = [fcl.CollisionObject(e.geometry, fcl.Transform()) for e in self.elements]
        # bounding spheres: centre in the joint frame and radius, from the bounding sets
        centres, radii = [], []
        for e in self.elements:
            pts = e.points
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            c = 0.5 * (lo + hi)
            centres.append(c)
            radii.append(float(np.linalg.norm(pts - c, axis=1).max()) + e.inflation)
        self._sphere_local = np.array(centres).reshape(-1, 3)  # in the element (geometry) frame
        self._element_frames = [
            int(model.addFrame(pin.Frame(f"_splineopt_element_{k}", e.joint, off, pin.FrameType.OP_FRAME)))
            for k, (e, off) in enumerate(zip(self.elements, self._offsets))
        ]
        # and one at each bounding-sphere centre: its world position is then a translation read-out
        self._sphere_frames = [
            int(
                model.addFrame(
                    pin.Frame(
                        f"_splineopt_sphere_{k}",
                        e.joint,
                        off * pin.SE3(np.eye(3), self._sphere_local[k].copy()),
                        pin.FrameType.OP_FRAME,
                    )
                )
            )
            for k, (e, off) in enumerate(zip(self.elements, self._offsets))
        ]
        self.data = model.createData()
        self._sphere_radii = np.array(radii)
        self.radii_base, self.slide_joints, self.radii_slide = self._radii_decomposition()
        self.element_radii = self.speed_radii()
        revolute = np.zeros(self.dof, dtype=bool)
        for v, _, prism in self._joint_axis_table().values():
            revolute[v] = not prism
        # (n_elements, dof): the bounding-sphere radius where a revolute joint moves the element (an
        # ancestor of its joint), else 0; added to the radii it bounds the speed of the sphere's centre
        self.element_radius_rev = np.zeros((len(self.elements), self.dof))
        # (n_elements, dof) bool: joint j moves element e (an ancestor of its joint, or its own joint)
        self.element_moved_by = np.zeros((len(self.elements), self.dof), dtype=bool)
        for k, e in enumerate(self.elements):
            i = e.joint
            while i > 0:
                if model.joints[i].nv > 0:
                    self.element_moved_by[k, model.joints[i].idx_v] = True
                    if revolute[model.joints[i].idx_v]:
                        self.element_radius_rev[k, model.joints[i].idx_v] = self._sphere_radii[k]
                i = int(model.parents[i])
        n_links = len(self.collision_links)
        self.link_radii = np.zeros((n_links, self.dof))
        for k, e_link in enumerate(self.element_link):
            self.link_radii[e_link] = np.maximum(self.link_radii[e_link], self.element_radii[k])
        self.fk_calls = 0

    # ------------------------------------------------------------------------------------------------
    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        *,
        collision: str = "convex",
        package_dirs: Sequence[str | os.PathLike] | None = None,
        srdf: str | os.PathLike | None = None,
        joints: str | Sequence[str] | None = None,
        locked: Mapping[str, float] | None = None,
    ) -> Robot:
        """Load a robot from a URDF file, optionally with its SRDF and a subset of planned joints.

        Parameters
        ----------
        path : path-like
            The URDF file.
        collision : {"convex", "capsule", "mesh"}
            How mesh collision geometry is represented (see the module docstring).
        package_dirs : sequence of path-like, optional
            Directories in which ``package://NAME/...`` mesh URIs are resolved (``DIR/NAME/...``, then
            ``DIR/...``).  After them come the entries of ``ROS_PACKAGE_PATH`` (colon-separated package roots
            or folders holding packages), then ``PREFIX/share`` for every prefix of ``AMENT_PREFIX_PATH``,
            then the URDF's folder and its parents.
        srdf : path-like, optional
            An SRDF file: its ``<disable_collisions>`` pairs are :attr:`allowed_pairs` (plus the links rigidly
            attached to one body), its groups name planned joints, its group states give locked values.
        joints : str or sequence of str, optional
            The planned joints: joint names, or the name of an SRDF group (needs ``srdf``).  Default: every
            moving joint not in ``locked``.  :attr:`joint_names` lists them in the model's order.
        locked : mapping of str to float, optional
            Values [rad] (revolute) / [m] (prismatic) of joints that are not planned.  A joint neither
            planned nor in ``locked`` is locked at its value in the SRDF group state "default", else in the
            first group state that has it, else (a URDF ``<mimic>`` joint) at the mimicked joint's locked
            value times the multiplier plus the offset, else at pinocchio's neutral value clipped into its
            limits.

        Notes
        -----
        Locked joints are removed with ``pinocchio.buildReducedModel``: the links they carry become part of
        the body above them.  Without ``srdf``, :attr:`allowed_pairs` holds the adjacent links
        (:attr:`adjacent_pairs`) and the pairs that never separate: in collision (distance <= 0) in every
        one of :data:`NEVER_SEPARATE_SAMPLES` seeded random configurations within the limits (see
        :func:`never_separating_pairs`).  Pairs that collide in some configurations only are kept: they are
        real self-collisions.

        Raises
        ------
        ModelError
            The URDF or SRDF file is missing or malformed, a mesh file is missing (the message names the link
            and path) or unusable, an SRDF group state puts a joint outside its limits.
        MethodError
            Unknown ``collision``.
        InputError
            Unknown or duplicate names in ``joints``, a group name without ``srdf``, an unknown group, an
            unknown or planned joint in ``locked``.
        DomainError
            A ``locked`` value outside the joint's limits.
        """
        if collision not in COLLISION_MODES:
            raise MethodError(f"collision must be one of {COLLISION_MODES}, got {collision!r}")
        p = Path(path)
        if not p.is_file():
            raise ModelError(f"path: URDF file not found: {p}")
        text = p.read_text()
        try:
            root = ET.fromstring(text)
        except ET.ParseError as exc:
            raise ModelError(f"path: the URDF file {p} is not well-formed XML ({exc})") from exc
        if root.tag != "robot":
            raise ModelError(f"path: the URDF file {p} has root element <{root.tag}>, expected <robot>")
        try:
            full = pin.buildModelFromXML(text)
        except (ValueError, RuntimeError) as exc:
            raise ModelError(f"path: pinocchio could not parse the URDF file {p} ({exc})") from exc
        srdf_data = _read_srdf_for(srdf, full)
        lower, upper, vel = _parse_limits(root, full)
        limits = _limits_by_name(full, lower, upper, vel)
        lock_ids, qref, values = _select_joints(full, limits, srdf_data, joints, locked, _mimic_joints(root))
        model = pin.buildReducedModel(full, lock_ids, qref) if lock_ids else full
        dirs = [Path(d) for d in (package_dirs or ())] + _env_package_dirs()
        dirs += [p.parent, *list(p.parent.parents)[:4]]
        elements = _parse_collisions(root, model, collision, dirs, p.parent)
        robot = cls._assemble(model, elements, limits, name=root.get("name", p.stem), collision=collision,
                              srdf=srdf_data, locked=values)
        robot._recipe = ("from_urdf", str(p.resolve()), dict(
            collision=collision, package_dirs=None if package_dirs is None else [str(d) for d in package_dirs],
            srdf=None if srdf is None else str(Path(srdf).resolve()), joints=joints,
            locked=None if locked is None else dict(locked)))
        return robot

    @classmethod
    def from_pinocchio(
        cls,
        model: Any,
        collision_model: Any,
        *,
        collision: str = "convex",
        srdf: str | os.PathLike | None = None,
        joints: str | Sequence[str] | None = None,
        locked: Mapping[str, float] | None = None,
    ) -> Robot:
        """Build a robot from a pinocchio model and its collision geometry model.

        The caller's objects are copied (``pin.Model(model)``, ``pin.GeometryModel(collision_model)``) and never
        changed.  Every ``pin.GeometryObject`` becomes one :class:`CollisionElement` of the link named by
        its ``parentFrame`` (a BODY frame; else the object's own name): coal ``Box``, ``Sphere``, ``Capsule``
        and ``Cylinder`` stay primitives, ``Convex`` and BVH meshes follow ``collision``.  Unbounded shapes
        (``Plane``, ``Halfspace``) are skipped with a warning.

        Parameters
        ----------
        model : pinocchio.Model
            Kinematics with revolute, continuous, prismatic and fixed joints only.
        collision_model : pinocchio.GeometryModel
            Its collision geometry (e.g. ``pin.buildGeomFromUrdf(..., pin.COLLISION)``).
        collision, srdf, joints, locked
            As in :meth:`from_urdf`.  Limits are the model's ``lowerPositionLimit`` / ``upperPositionLimit`` /
            ``velocityLimit`` (pinocchio's "no limit", the largest double, reads as unbounded / NaN).

        Raises
        ------
        InputError
            ``model`` or ``collision_model`` is not a pinocchio object of that type; see :meth:`from_urdf`
            for ``joints`` and ``locked``.
        ModelError
            A geometry object of an unsupported shape or with an invalid parent; see :meth:`from_urdf`.
        """
        if not isinstance(model, pin.Model):
            raise InputError(f"model must be a pinocchio.Model, got {type(model).__name__}")
        if not isinstance(collision_model, pin.GeometryModel):
            raise InputError(f"collision_model must be a pinocchio.GeometryModel, got "
                             f"{type(collision_model).__name__}")
        if collision not in COLLISION_MODES:
            raise MethodError(f"collision must be one of {COLLISION_MODES}, got {collision!r}")
        full = pin.Model(model)
        geom = pin.GeometryModel(collision_model)
        return cls._from_pin_copies(full, geom, collision=collision, srdf=srdf, joints=joints, locked=locked,
                                    name=str(model.name) or "robot")

    @classmethod
    def from_mjcf(
        cls,
        path: str | os.PathLike,
        *,
        collision: str = "convex",
        joints: Sequence[str] | None = None,
        locked: Mapping[str, float] | None = None,
    ) -> Robot:
        """Load a robot from a MuJoCo MJCF file through pinocchio's MJCF parser.

        Kinematics from ``pin.buildModelFromMJCF``, collision geometry from ``pin.buildGeomFromMJCF(...,
        pin.COLLISION)`` (box, sphere, capsule, cylinder, mesh; see :meth:`from_pinocchio`).  MJCF angles
        follow the file's ``<compiler angle=...>`` (MuJoCo's default is degrees); the robot's limits are
        in [rad].  Allowed pairs follow the rule of :meth:`from_urdf` without SRDF.

        Parameters
        ----------
        path : path-like
            The MJCF file.
        collision, joints, locked
            As in :meth:`from_urdf` (``joints``: joint names).

        Raises
        ------
        ModelError
            The file is missing, not well-formed XML, or pinocchio cannot parse it; see :meth:`from_pinocchio`.
        """
        if collision not in COLLISION_MODES:
            raise MethodError(f"collision must be one of {COLLISION_MODES}, got {collision!r}")
        p = Path(path)
        if not p.is_file():
            raise ModelError(f"path: MJCF file not found: {p}")
        try:
            root = ET.parse(p).getroot()
        except ET.ParseError as exc:
            raise ModelError(f"path: the MJCF file {p} is not well-formed XML ({exc})") from exc
        if root.tag != "mujoco":
            raise ModelError(f"path: the MJCF file {p} has root element <{root.tag}>, expected <mujoco>")
        try:
            model = pin.buildModelFromMJCF(str(p))
            geom = pin.buildGeomFromMJCF(model, str(p), pin.COLLISION)
        except (ValueError, RuntimeError) as exc:
            raise ModelError(f"path: pinocchio could not parse the MJCF file {p} ({exc})") from exc
        robot = cls._from_pin_copies(model, geom, collision=collision, srdf=None, joints=joints, locked=locked,
                                     name=root.get("model", p.stem))
        robot._recipe = ("from_mjcf", str(p.resolve()), dict(
            collision=collision, joints=joints, locked=None if locked is None else dict(locked)))
        return robot

    @classmethod
    def _from_pin_copies(
        cls, full: Any, geom: Any, *, collision: str, srdf: Any, joints: Any, locked: Any, name: str
    ) -> Robot:
        """:meth:`from_pinocchio` on objects it may change (copies, or models it built itself)."""
        srdf_data = _read_srdf_for(srdf, full)
        lower, upper, vel = _pin_limits(full)
        limits = _limits_by_name(full, lower, upper, vel)
        lock_ids, qref, values = _select_joints(full, limits, srdf_data, joints, locked, {})
        if lock_ids:
            model, geom = pin.buildReducedModel(full, geom, lock_ids, qref)
        else:
            model = full
        elements = []
        for go in geom.geometryObjects:
            el = _element_from_geometry(model, go, collision)
            if el is not None:
                elements.append(el)
        return cls._assemble(model, elements, limits, name=name, collision=collision, srdf=srdf_data,
                             locked=values)

    @classmethod
    def _assemble(
        cls,
        model: Any,
        elements: Sequence[CollisionElement],
        limits: Mapping[str, tuple[float, float, float]],
        *,
        name: str,
        collision: str,
        srdf: Srdf | None,
        locked: Mapping[str, float],
    ) -> Robot:
        """The robot on the (reduced) ``model``, with its limits and allowed pairs."""
        dof = int(model.nv)
        lower, upper, vel = np.full(dof, -np.inf), np.full(dof, np.inf), np.full(dof, np.nan)
        for i in range(1, model.njoints):
            j = model.joints[i]
            if j.nv == 1:
                lower[j.idx_v], upper[j.idx_v], vel[j.idx_v] = limits[model.names[i]]
        rigid, adjacent = _body_pairs(model, elements)
        robot = cls(model, elements, name=name, collision=collision, lower=lower, upper=upper,
                    velocity_limit=vel, adjacent=adjacent, locked=locked)
        if srdf is not None:
            robot.allowed_pairs = srdf.disabled | rigid
        else:
            robot.allowed_pairs = robot.adjacent_pairs | never_separating_pairs(robot)
        return robot

    # ------------------------------------------------------------------------------------------------
    def __repr__(self) -> str:
        return (
            f"Robot({self.name!r}, dof={self.dof}, collision={self.collision!r}, "
            f"{len(self.elements)} collision elements on {len(self.collision_links)} links)"
        )

    def check_q(self, q: Any, *, name: str = "q", limits: bool = True) -> np.ndarray:
        """Validate a configuration: shape (dof,), finite and (if ``limits``) within the joint limits."""
        if limits and type(q) is np.ndarray and q.dtype == np.float64 and q.shape == (self.dof,):
            # fast path of the real-time queries: scalar comparisons beat numpy calls at this size;
            # x - x == 0 rejects inf (NaN fails the comparisons); anything else takes the full path
            if all(lo <= x <= hi and x - x == 0.0 for x, lo, hi in zip(q.tolist(), self._lo, self._hi)):
                return q
        arr = as_float_array(name, q, ndim=(0, 1))
        arr = arr.reshape(-1) if arr.ndim == 0 else arr
        if arr.shape != (self.dof,):
            raise ShapeError(f"{name} must have shape ({self.dof},), one entry per joint, got {arr.shape}")
        if limits:
            bad = np.nonzero((arr < self.lower) | (arr > self.upper))[0]
            if bad.size:
                j = int(bad[0])
                raise DomainError(
                    f"{name}[{j}] = {arr[j]:.6g} is outside the limits [{self.lower[j]:.6g}, "
                    f"{self.upper[j]:.6g}] of joint {self.joint_names[j]!r}"
                )
        return arr

    def within_limits(self, q: Any) -> bool:
        """Whether ``q`` (dof,) lies within the joint limits."""
        arr = self.check_q(q, limits=False)
        return bool(np.all((arr >= self.lower) & (arr <= self.upper)))

    def _pin_q(self, q: np.ndarray) -> np.ndarray:
        if not self._continuous:
            return q
        qp = self._q_pin
        v = 0
        for i in range(1, self.model.njoints):
            j = self.model.joints[i]
            if j.nq == 2:
                qp[j.idx_q], qp[j.idx_q + 1] = np.cos(q[j.idx_v]), np.sin(q[j.idx_v])
            elif j.nq == 1:
                qp[j.idx_q] = q[j.idx_v]
            v += j.nv
        return qp

    def _fk(self, q: np.ndarray) -> None:
        """Unchecked forward kinematics of the joints (hot path)."""
        pin.forwardKinematics(self.model, self.data, self._pin_q(q))
        pin.updateFramePlacements(self.model, self.data)
        self.fk_calls += 1

    def _element_pose(self, k: int) -> Any:
        """World pose (pinocchio SE3) of element ``k`` after :meth:`_fk`."""
        return self.data.oMf[self._element_frames[k]]

    def _update_object(self, k: int) -> Any:
        """Move the fcl object of element ``k`` to its pose after :meth:`_fk`; return the object."""
        M = self.data.oMf[self._element_frames[k]]
        obj = self._objects[k]
        obj.setRotation(M.rotation)
        obj.setTranslation(M.translation)
        return obj

    def _sphere_centres_world(self, out: np.ndarray) -> np.ndarray:
        """World centres of the elements' bounding spheres after :meth:`_fk`, written into ``out``."""
        oMf = self.data.oMf
        for k, fid in enumerate(self._sphere_frames):
            out[k] = oMf[fid].translation
        return out

    def fk(self, q: Any) -> dict[str, np.ndarray]:
        """Forward kinematics of every link.

        Parameters
        ----------
        q : array_like, shape (dof,)
            Joint positions [rad] / [m], within the limits.

        Returns
        -------
        dict of str to ndarray, shape (4, 4)
            The world pose of each link frame.
        """
        qv = self.check_q(q)
        pin.framesForwardKinematics(self.model, self.data, self._pin_q(qv))
        return {
            f.name: self.data.oMf[i].homogeneous.copy()
            for i, f in enumerate(self.model.frames)
            if f.type == pin.FrameType.BODY
        }

    def _frame_id(self, link: str) -> int:
        if not isinstance(link, str) or link not in self.link_names:
            raise InputError(f"link must be one of the robot's links {self.link_names}, got {link!r}")
        return int(self.model.getFrameId(link, pin.FrameType.BODY))

    def point_jacobian(self, q: Any, link: str, point: Any, *, frame: str = "local") -> np.ndarray:
        """Translational Jacobian of a point fixed on a link.

        Parameters
        ----------
        q : array_like, shape (dof,)
            Joint positions [rad] / [m].
        link : str
            The link the point is attached to.
        point : array_like, shape (3,)
            The point [m], in the link frame (``frame="local"``) or in the world frame at ``q``
            (``frame="world"``).

        Returns
        -------
        ndarray, shape (3, dof)
            ``d p / d q`` in world coordinates [m/rad] (or [m/m] for a prismatic joint).
        """
        qv = self.check_q(q)
        fid = self._frame_id(link)
        p = as_float_array("point", point, ndim=1)
        if p.shape != (3,):
            raise ShapeError(f"point must have shape (3,), got {p.shape}")
        if frame not in ("local", "world"):
            raise MethodError(f"frame must be 'local' or 'world', got {frame!r}")
        self._jacobians_at(qv)
        M = self.data.oMf[fid]
        return self._point_jacobian_now(fid, M.act(p) if frame == "local" else p)

    def _jacobians_at(self, q: np.ndarray) -> None:
        """Unchecked: joint Jacobians and frame placements at q, for :meth:`_point_jacobian_now`."""
        pin.computeJointJacobians(self.model, self.data, self._pin_q(q))
        pin.updateFramePlacements(self.model, self.data)

    def _point_jacobian_now(self, fid: int, point_world: np.ndarray) -> np.ndarray:
        """Unchecked: (3, dof) Jacobian of a world point fixed on frame ``fid`` after :meth:`_jacobians_at`."""
        J = np.asarray(pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)).reshape(6, -1)
        r = point_world - self.data.oMf[fid].translation
        skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        return J[:3] - skew @ J[3:]

    def collision_objects(self, q: Any) -> dict[str, list[Any]]:
        """The python-fcl objects of every collision link, placed at configuration ``q`` (dof,)."""
        qv = self.check_q(q)
        self._fk(qv)
        out: dict[str, list[Any]] = {name: [] for name in self.collision_links}
        for k, e in enumerate(self.elements):
            out[e.link].append(self._update_object(k))
        return out

    def joint_axes(self, q: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World axis directions (dof, 3), points on the axes (dof, 3) and joint kinds (dof,) at ``q``.

        Kinds: 0 revolute / continuous, 1 prismatic.
        """
        qv = self.check_q(q, limits=False)
        self._fk(qv)
        dirs, pts, kinds = np.zeros((self.dof, 3)), np.zeros((self.dof, 3)), np.zeros(self.dof, int)
        for i, (v, axis, prism) in self._joint_axis_table().items():
            M = self.data.oMi[i]
            dirs[v] = M.rotation @ axis
            pts[v] = M.translation
            kinds[v] = int(prism)
        return dirs, pts, kinds

    def _joint_axis_table(self) -> dict[int, tuple[int, np.ndarray, bool]]:
        """For every moving pinocchio joint: (velocity index, local axis, is_prismatic)."""
        if hasattr(self, "_axis_table"):
            return self._axis_table
        model = self.model
        data = model.createData()
        q0 = pin.neutral(model)
        pin.computeJointJacobians(model, data, q0)
        table = {}
        for i in range(1, model.njoints):
            j = model.joints[i]
            if j.nv == 0:
                continue
            J = np.asarray(pin.getJointJacobian(model, data, i, pin.LOCAL)).reshape(6, -1)[:, j.idx_v]
            ang, lin = J[3:], J[:3]
            prism = bool(np.linalg.norm(ang) < 1e-12)
            axis = lin if prism else ang
            table[i] = (int(j.idx_v), axis / np.linalg.norm(axis), prism)
        self._axis_table = table
        return table

    def _speed_radii(self, stroke: np.ndarray) -> np.ndarray:
        """Speed radii (n_elements, dof) [m/rad] for prismatic joints within ``|q_j| <= stroke_j`` [m]
        (see the module docstring); ``stroke`` (dof,) is read for prismatic joints only."""
        model = self.model
        table = self._joint_axis_table()
        R = np.zeros((len(self.elements), self.dof))
        for k, e in enumerate(self.elements):
            pts = e.points @ e.offset[:3, :3].T + e.offset[:3, 3]  # in the frame of joint e.joint
            i = e.joint
            if i == 0:
                continue
            if i in table:
                v, axis, prism = table[i]
                perp = pts - np.outer(pts @ axis, axis)
                R[k, v] = 1.0 if prism else float(np.linalg.norm(perp, axis=1).max()) + e.inflation
            # bound on |p - o_child| for the current child joint on the way up (o: joint origin)
            bound = float(np.linalg.norm(pts, axis=1).max()) + e.inflation
            child, i = i, int(model.parents[i])
            while i > 0:
                oc = np.asarray(model.jointPlacements[child].translation, float)
                slide = float(stroke[table[child][0]]) if child in table and table[child][2] else 0.0
                if i in table:
                    v, axis, prism = table[i]
                    perp = float(np.linalg.norm(oc - (oc @ axis) * axis))
                    R[k, v] = 1.0 if prism else perp + slide + bound
                bound += float(np.linalg.norm(oc)) + slide
                child, i = i, int(model.parents[i])
        return R

    def _radii_decomposition(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(R0, slide_joints, D)`` with ``R(stroke) = R0 + sum_p stroke_p D[p]`` for every stroke >= 0.

        The radii are affine in the strokes of the prismatic joints with 0/1 coefficients (a stroke is added
        once to the radius of every revolute joint above it), so the unit strokes give the decomposition.
        ``slide_joints`` (P,) are the prismatic velocity indices whose stroke enters some radius, ``D``
        (P, n_elements, dof).
        """
        zero = np.zeros(self.dof)
        R0 = self._speed_radii(zero)
        prismatic = sorted(v for v, _, prism in self._joint_axis_table().values() if prism)
        joints, D = [], []
        for v in prismatic:
            unit = zero.copy()
            unit[v] = 1.0
            d = self._speed_radii(unit) - R0
            if np.any(d != 0.0):
                joints.append(v)
                D.append(d)
        return R0, np.array(joints, dtype=int), np.array(D).reshape(len(joints), len(self.elements), self.dof)

    def speed_radii(self, stroke: Any = None) -> np.ndarray:
        """Speed radii ``r_{j,e}`` (n_elements, dof) [m/rad] valid while every prismatic joint ``j`` stays
        within ``|q_j| <= stroke[j]`` [m] (default: its joint limits, where finite).

        A radius that depends on an unbounded stroke is ``inf``.  :func:`splineopt.check` does not rely on the
        limits: it bounds the strokes from the configurations the trajectory actually visits.
        """
        if stroke is None:
            s = np.maximum(np.abs(self.lower), np.abs(self.upper))
        else:
            s = as_float_array("stroke", stroke, ndim=1)
            if s.shape != (self.dof,) or np.any(s < 0) or np.any(np.isnan(s)):
                raise ShapeError(f"stroke must have shape ({self.dof},) with entries >= 0 [m], got {s}")
        R = self.radii_base.copy()
        for p, v in enumerate(self.slide_joints.tolist()):
            D = self.radii_slide[p]
            with np.errstate(invalid="ignore"):
                R += np.where(D > 0.0, D * s[v], 0.0)
        return R

    def self_pairs(self) -> list[tuple[int, int]]:
        """Element index pairs ``(a, b)``, ``a < b``, for self-collision checks: elements of different links
        whose link pair is not in :attr:`allowed_pairs`."""
        cache = self._self_pairs_cache
        if cache is not None and cache[0] is self.allowed_pairs:
            return list(cache[1])
        pairs = []
        for a in range(len(self.elements)):
            for b in range(a + 1, len(self.elements)):
                la, lb = self.elements[a].link, self.elements[b].link
                if la != lb and frozenset((la, lb)) not in self.allowed_pairs:
                    pairs.append((a, b))
        self._self_pairs_cache = (self.allowed_pairs, pairs)
        return list(pairs)


# ----------------------------------------------------------------------------------------------------------
# URDF parsing


def _rebuild_robot(constructor: str, path: str, kwargs: dict) -> Robot:
    return getattr(Robot, constructor)(path, **kwargs)


def _origin(el: ET.Element | None) -> np.ndarray:
    H = np.eye(4)
    if el is None:
        return H
    try:
        xyz = [float(x) for x in el.get("xyz", "0 0 0").split()]
        rpy = [float(x) for x in el.get("rpy", "0 0 0").split()]
    except ValueError as exc:
        raise ModelError(f"URDF <origin> has a non-numeric xyz/rpy ({exc})") from exc
    if len(xyz) != 3 or len(rpy) != 3 or not np.all(np.isfinite(xyz + rpy)):
        raise ModelError(f"URDF <origin> must have 3 finite xyz and rpy values, got {el.attrib}")
    H[:3, :3] = rpy_matrix(rpy)
    H[:3, 3] = xyz
    return H


def _floats(el: ET.Element, attr: str, n: int, what: str) -> list[float]:
    try:
        vals = [float(x) for x in el.get(attr, "").split()]
    except ValueError as exc:
        raise ModelError(f"{what}: attribute {attr!r} is not numeric ({exc})") from exc
    if len(vals) != n or not all(np.isfinite(vals)) or any(v <= 0 for v in vals):
        raise ModelError(f"{what}: attribute {attr!r} must hold {n} positive numbers, got {el.get(attr)!r}")
    return vals


def _resolve(uri: str, dirs: Sequence[Path], base: Path) -> Path:
    if uri.startswith("package://"):
        rest = uri[len("package://") :]
        for d in dirs:
            cand = d / rest
            if cand.is_file():
                return cand
        pkg_rel = rest.split("/", 1)[1] if "/" in rest else rest
        for d in dirs:
            cand = d / pkg_rel
            if cand.is_file():
                return cand
        return dirs[0] / rest if dirs else Path(rest)
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    p = Path(uri)
    return p if p.is_absolute() else base / p


def _parse_collisions(
    root: ET.Element, model: Any, mode: str, dirs: Sequence[Path], base: Path
) -> list[CollisionElement]:
    elements = []
    for link in root.findall("link"):
        lname = link.get("name", "")
        if not model.existFrame(lname, pin.FrameType.BODY):
            raise ModelError(f"URDF link {lname!r} is not in the kinematic tree")
        frame = model.frames[model.getFrameId(lname, pin.FrameType.BODY)]
        link_in_joint = frame.placement.homogeneous
        for ci, col in enumerate(link.findall("collision")):
            what = f"link {lname!r}, collision {ci}"
            geo = col.find("geometry")
            if geo is None or len(geo) == 0:
                raise ModelError(f"{what}: <collision> has no <geometry>")
            g = geo[0]
            offset = link_in_joint @ _origin(col.find("origin"))
            elements.append(_make_element(g, lname, int(frame.parentJoint), offset, mode, dirs, base, what))
    return elements


def _make_element(
    g: ET.Element,
    lname: str,
    joint: int,
    offset: np.ndarray,
    mode: str,
    dirs: Sequence[Path],
    base: Path,
    what: str,
) -> CollisionElement:
    """The element of a URDF ``<geometry>`` child ``g`` (box, sphere, cylinder, capsule or mesh)."""
    if g.tag == "box":
        return shape_element("box", _floats(g, "size", 3, what), None, lname, joint, offset, mode, what)
    if g.tag == "sphere":
        return shape_element("sphere", _floats(g, "radius", 1, what), None, lname, joint, offset, mode, what)
    if g.tag in ("cylinder", "capsule"):
        dims = _floats(g, "radius", 1, what) + _floats(g, "length", 1, what)
        return shape_element(g.tag, dims, None, lname, joint, offset, mode, what)
    if g.tag != "mesh":
        raise ModelError(f"{what}: unsupported collision geometry <{g.tag}>")
    fname = g.get("filename")
    if not fname:
        raise ModelError(f"{what}: <mesh> has no filename")
    path = _resolve(fname, dirs, base)
    if not path.is_file():
        raise ModelError(f"{what}: mesh file not found: {fname!r} (looked for {path})")
    mesh = load_mesh(path, what)
    if g.get("scale"):
        try:
            scale = [float(x) for x in g.get("scale", "").split()]
        except ValueError as exc:
            raise ModelError(f"{what}: mesh scale is not numeric") from exc
        mesh = mesh.copy()
        mesh.apply_scale(scale if len(scale) == 3 else scale[0])
    return shape_element("mesh", (), mesh, lname, joint, offset, mode, what)


def shape_element(
    kind: str,
    dims: Sequence[float],
    mesh: trimesh.Trimesh | None,
    lname: str,
    joint: int,
    offset: np.ndarray,
    mode: str,
    what: str,
) -> CollisionElement:
    """A :class:`CollisionElement` of one shape in collision mode ``mode``.

    Parameters
    ----------
    kind : {"box", "sphere", "cylinder", "capsule", "mesh"}
        The shape; ``dims`` are the box's full side lengths (3,) [m], the sphere's radius (1,) [m], or the
        cylinder's / capsule's radius and full length (2,) [m] along its z axis; a mesh comes as ``mesh``.
    lname, joint, offset
        As in :class:`CollisionElement` (``offset``: pose of the shape in the frame of ``joint``).
    mode : {"convex", "capsule", "mesh"}
        See the module docstring.
    what : str
        Where the shape comes from, for error messages.
    """
    def elem(geom: Any, k: str, depth: bool, pts: np.ndarray, infl: float, pose: np.ndarray | None = None,
             solid: MeshSolid | None = None) -> CollisionElement:
        off = offset if pose is None else offset @ pose
        return CollisionElement(lname, joint, off, geom, k, depth, pts, infl, solid)

    if kind == "box":
        sx, sy, sz = (float(d) for d in dims)
        if mode != "capsule":
            corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3) * [sx, sy, sz] / 2
            return elem(fcl.Box(sx, sy, sz), "primitive", True, corners, 0.0)
        mesh = trimesh.creation.box([sx, sy, sz])
    elif kind == "sphere":
        r = float(dims[0])
        return elem(fcl.Sphere(r), "primitive", True, np.zeros((1, 3)), r)
    elif kind in ("cylinder", "capsule"):
        r, length = float(dims[0]), float(dims[1])
        pts, infl = capsule_points(r, length)
        if kind == "capsule" or mode == "capsule":  # a capsule encloses the cylinder
            return elem(fcl.Capsule(r, length), "capsule", True, pts, infl)
        return elem(fcl.Cylinder(r, length), "primitive", True, pts, infl)
    elif kind != "mesh" or mesh is None:
        raise ModelError(f"{what}: unsupported collision geometry {kind!r}")
    if mode == "capsule":
        r, length, pose = fit_capsule(np.asarray(mesh.vertices, float))
        pts, infl = capsule_points(r, length)
        return elem(fcl.Capsule(r, length), "capsule", True, pts, infl, pose)
    if mode == "convex":
        geom, verts = convex_from_mesh(mesh, what)
        return elem(geom, "convex", True, verts, 0.0)
    return elem(bvh_from_mesh(mesh), "mesh", False, np.asarray(mesh.vertices, float), 0.0,
                solid=MeshSolid(mesh.vertices, mesh.faces))


def _parse_limits(root: ET.Element, model: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    dof = model.nv
    lower, upper, vel = np.full(dof, -np.inf), np.full(dof, np.inf), np.full(dof, np.nan)
    by_name = {j.get("name"): j for j in root.findall("joint")}
    for i in range(1, model.njoints):
        j = model.joints[i]
        if j.nv == 0:
            continue
        el = by_name.get(model.names[i])
        lim = el.find("limit") if el is not None else None
        if lim is None:
            continue
        jtype = el.get("type")
        try:
            if jtype != "continuous":  # URDF: lower and upper default to 0
                lower[j.idx_v] = float(lim.get("lower", "0"))
                upper[j.idx_v] = float(lim.get("upper", "0"))
            if lim.get("velocity") is not None:
                vel[j.idx_v] = float(lim.get("velocity"))
        except ValueError as exc:
            raise ModelError(f"joint {model.names[i]!r}: <limit> has a non-numeric attribute") from exc
        if np.isnan(lower[j.idx_v]) or np.isnan(upper[j.idx_v]):
            raise ModelError(f"joint {model.names[i]!r}: <limit> lower / upper must be numbers, not NaN")
        if lower[j.idx_v] > upper[j.idx_v]:
            raise ModelError(f"joint {model.names[i]!r}: lower limit exceeds upper limit")
    return lower, upper, vel


# ----------------------------------------------------------------------------------------------------------
# planned / locked joints, limits, allowed pairs


def _read_srdf_for(srdf: str | os.PathLike | None, model: Any) -> Srdf | None:
    if srdf is None:
        return None
    if not isinstance(srdf, (str, os.PathLike)):
        raise InputError(f"srdf must be a path to an SRDF file, got {type(srdf).__name__}")
    links = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
    return read_srdf(srdf, links)


def _limits_by_name(
    model: Any, lower: np.ndarray, upper: np.ndarray, vel: np.ndarray
) -> dict[str, tuple[float, float, float]]:
    """``{joint name: (lower, upper, velocity)}`` of every 1-dof joint of ``model`` from per-velocity arrays."""
    out = {}
    for i in range(1, model.njoints):
        j = model.joints[i]
        if j.nv == 1:
            out[model.names[i]] = (float(lower[j.idx_v]), float(upper[j.idx_v]), float(vel[j.idx_v]))
    return out


def _pin_limits(model: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Limits (per velocity index) read from a pinocchio model; continuous joints are unbounded."""
    dof = model.nv
    lower, upper, vel = np.full(dof, -np.inf), np.full(dof, np.inf), np.full(dof, np.nan)
    for i in range(1, model.njoints):
        j = model.joints[i]
        if j.nv != 1:
            continue
        v = float(model.velocityLimit[j.idx_v])
        vel[j.idx_v] = v if np.isfinite(v) and abs(v) < _PIN_NO_LIMIT else np.nan
        if j.nq == 1:
            lo, hi = float(model.lowerPositionLimit[j.idx_q]), float(model.upperPositionLimit[j.idx_q])
            lower[j.idx_v] = lo if abs(lo) < _PIN_NO_LIMIT else -np.inf
            upper[j.idx_v] = hi if abs(hi) < _PIN_NO_LIMIT else np.inf
            if lower[j.idx_v] > upper[j.idx_v]:
                raise ModelError(f"model: joint {model.names[i]!r} has lower limit {lo} above upper limit {hi}")
    return lower, upper, vel


def _mimic_joints(root: ET.Element) -> dict[str, tuple[str, float, float]]:
    """``{joint: (mimicked joint, multiplier, offset)}`` of the URDF ``<mimic>`` tags."""
    out = {}
    for j in root.findall("joint"):
        m = j.find("mimic")
        if m is None or not m.get("joint"):
            continue
        try:
            out[j.get("name", "")] = (m.get("joint", ""), float(m.get("multiplier", "1")), float(m.get("offset", "0")))
        except ValueError as exc:
            raise ModelError(f"joint {j.get('name')!r}: <mimic> has a non-numeric multiplier / offset") from exc
    return out


def _select_joints(
    model: Any,
    limits: Mapping[str, tuple[float, float, float]],
    srdf: Srdf | None,
    joints: str | Sequence[str] | None,
    locked: Mapping[str, float] | None,
    mimic: Mapping[str, tuple[str, float, float]],
) -> tuple[list[int], np.ndarray, dict[str, float]]:
    """Validate ``joints`` / ``locked``; return the joint ids to lock, the reference configuration (pinocchio
    layout) and the locked values by name (see :meth:`Robot.from_urdf` for the rule)."""
    moving = [model.names[i] for i in range(1, model.njoints) if model.joints[i].nv > 0]
    given: dict[str, float] = {}
    if locked is not None:
        if not isinstance(locked, Mapping):
            raise InputError(f"locked must be a mapping of joint name to value, got {type(locked).__name__}")
        for k, v in locked.items():
            if k not in moving:
                raise InputError(f"locked: unknown joint {k!r}; the moving joints are {moving}")
            try:
                val = float(v)
            except (TypeError, ValueError) as exc:
                raise InputError(f"locked[{k!r}] must be a number [rad] or [m], got {v!r}") from exc
            if not np.isfinite(val):
                raise InputError(f"locked[{k!r}] must be finite, got {val}")
            given[k] = val
    if joints is None:
        planned = [n for n in moving if n not in given]
    elif isinstance(joints, str):
        if srdf is None:
            raise InputError(f"joints: {joints!r} is read as an SRDF group name, which needs srdf; pass a list "
                             f"of joint names otherwise")
        planned = srdf.group_joints(joints, model)
    else:
        try:
            planned = list(joints)
        except TypeError as exc:
            raise InputError(f"joints must be a sequence of joint names or a group name, got "
                             f"{type(joints).__name__}") from exc
        for n in planned:
            if not isinstance(n, str):
                raise InputError(f"joints must hold joint names (str), got {n!r}")
            if n not in moving:
                kind = "a fixed joint" if model.existFrame(n) else "an unknown joint"
                raise InputError(f"joints: {n!r} is {kind}; the moving joints are {moving}")
        dup = sorted({n for n in planned if planned.count(n) > 1})
        if dup:
            raise InputError(f"joints: duplicate joint names {dup}")
    if not planned:
        raise InputError("joints: no joint is left to plan")
    both = [n for n in given if n in planned]
    if both:
        raise InputError(f"locked: joints {both} are planned (in joints); a joint is either planned or locked")
    values: dict[str, float] = {}
    to_lock = [n for n in moving if n not in planned]
    for n in to_lock:
        lo, hi, _ = limits[n]
        st = state_value(srdf, n)
        if n in given:
            values[n], source = given[n], f"locked[{n!r}]"
        elif st is not None:
            values[n], source = st[0], f"srdf: group_state {st[1]!r}, joint {n!r},"
        elif n in mimic and mimic[n][0] in values:
            src, mult, off = mimic[n]
            values[n], source = mult * values[src] + off, f"path: joint {n!r} (mimic of {src!r})"
        else:  # pinocchio's neutral value of a 1-dof joint is 0
            values[n], source = float(np.clip(0.0, lo, hi)), f"joint {n!r}"
        if not lo <= values[n] <= hi:
            err = DomainError if n in given else ModelError
            raise err(f"{source} = {values[n]:.6g} is outside the limits [{lo:.6g}, {hi:.6g}] of joint {n!r}")
    q = pin.neutral(model)
    ids = []
    for n in to_lock:
        jid = int(model.getJointId(n))
        j = model.joints[jid]
        if j.nq == 2:
            q[j.idx_q], q[j.idx_q + 1] = np.cos(values[n]), np.sin(values[n])
        else:
            q[j.idx_q] = values[n]
        ids.append(jid)
    return ids, q, values


def _body_pairs(model: Any, elements: Sequence[CollisionElement]) -> tuple[frozenset, frozenset]:
    """``(rigid, adjacent)`` link pairs: links on the same pinocchio joint (one rigid body), and those plus
    the links of a joint and of its parent joint."""
    joint_of: dict[str, int] = {f.name: int(f.parentJoint) for f in model.frames if f.type == pin.FrameType.BODY}
    for e in elements:
        joint_of.setdefault(e.link, e.joint)
    by_joint: dict[int, list[str]] = {}
    for link, j in joint_of.items():
        by_joint.setdefault(j, []).append(link)
    rigid, adjacent = set(), set()
    for j, links in by_joint.items():
        for a in range(len(links)):
            for b in range(a + 1, len(links)):
                rigid.add(frozenset((links[a], links[b])))
        if j > 0:
            for la in links:
                for lb in by_joint.get(int(model.parents[j]), []):
                    adjacent.add(frozenset((la, lb)))
    return frozenset(rigid), frozenset(rigid | adjacent)


def never_separating_pairs(
    robot: Robot, *, samples: int = NEVER_SEPARATE_SAMPLES, seed: int = NEVER_SEPARATE_SEED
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
        robot._fk(rng.uniform(lo, hi))
        for k in range(len(robot.elements)):
            robot._update_object(k)
        objs = robot._objects
        by_links = {
            key: pairs
            for key, pairs in by_links.items()
            if any(fcl.distance(objs[a], objs[b], request, fcl.DistanceResult()) <= 0.0 for a, b in pairs)
        }
    return frozenset(by_links)


def _env_package_dirs() -> list[Path]:
    """Package search folders from ``ROS_PACKAGE_PATH`` (entries as they are) and ``AMENT_PREFIX_PATH``
    (``PREFIX/share``)."""
    dirs = [Path(d) for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    dirs += [Path(d) / "share" for d in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if d]
    return dirs


# ----------------------------------------------------------------------------------------------------------
# pinocchio geometry objects


def _element_from_geometry(model: Any, go: Any, mode: str) -> CollisionElement | None:
    """The element of a ``pin.GeometryObject`` on ``model`` (None for an unbounded shape, with a warning)."""
    import coal

    what = f"geometry object {go.name!r}"
    joint = int(go.parentJoint)
    if not 0 <= joint < model.njoints:
        raise ModelError(f"collision_model: {what} has parent joint {joint}, the model has {model.njoints}")
    pf = int(go.parentFrame)
    frame = model.frames[pf] if 0 <= pf < model.nframes else None
    if frame is not None and frame.type == pin.FrameType.BODY and int(frame.parentJoint) == joint:
        link = frame.name
    else:
        link = go.name
    offset = np.asarray(go.placement.homogeneous, float).copy()
    shape = go.geometry
    if isinstance(shape, (coal.Plane, coal.Halfspace)):
        warnings.warn(f"{what}: an unbounded {type(shape).__name__} is not robot geometry; skipped", stacklevel=4)
        return None
    if isinstance(shape, coal.Box):
        dims = [2.0 * float(x) for x in shape.halfSide]
        return shape_element("box", dims, None, link, joint, offset, mode, what)
    if isinstance(shape, coal.Sphere):
        return shape_element("sphere", [float(shape.radius)], None, link, joint, offset, mode, what)
    if isinstance(shape, (coal.Capsule, coal.Cylinder)):
        kind = "capsule" if isinstance(shape, coal.Capsule) else "cylinder"
        dims = [float(shape.radius), 2.0 * float(shape.halfLength)]
        return shape_element(kind, dims, None, link, joint, offset, mode, what)
    if isinstance(shape, coal.ConvexBase):
        pts = np.asarray(shape.points(), float).reshape(-1, 3)
        mesh = check_mesh(trimesh.convex.convex_hull(pts), what)
        return shape_element("mesh", (), mesh, link, joint, offset, mode, what)
    if isinstance(shape, coal.BVHModelBase):
        verts = np.asarray(shape.vertices(), float).reshape(-1, 3)
        tris = [shape.tri_indices(i) for i in range(int(shape.num_tris))]
        faces = np.array([[t[0], t[1], t[2]] for t in tris], dtype=np.int64).reshape(-1, 3)
        mesh = check_mesh(trimesh.Trimesh(verts, faces, process=False), what)
        mesh.merge_vertices()
        return shape_element("mesh", (), mesh, link, joint, offset, mode, what)
    raise ModelError(f"collision_model: {what} has an unsupported shape {type(shape).__name__} (supported: Box, "
                     f"Sphere, Capsule, Cylinder, Convex, BVH meshes)")
