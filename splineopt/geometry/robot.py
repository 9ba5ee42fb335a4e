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

Speed radii
-----------
:attr:`Robot.element_radii` bound the speed of every point of every collision element by the joint speeds
(:mod:`splineopt.geometry.radii`); the certified check relies on them.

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
import math
import os
import pickle
from operator import le as _le
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import fcl
import numpy as np
import pinocchio as pin

from .._validation import as_float_array
from ..errors import DomainError, InputError, MethodError, ModelError, ShapeError
from . import loading
from .allowed_pairs import NEVER_SEPARATE_SAMPLES, never_separating_pairs
from .elements import COLLISION_MODES, CollisionElement
from .radii import joint_axis_table, moving_joints, radii_decomposition, speed_radii
from .srdf import Srdf

__all__ = ["Robot", "CollisionElement", "COLLISION_MODES", "never_separating_pairs", "NEVER_SEPARATE_SAMPLES"]

logger = logging.getLogger(__name__)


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

    Thread safety: a Robot holds one placement (pinocchio data, fcl objects) that every query overwrites;
    do not query one Robot from two threads at once -- load one per thread (they are cheap to rebuild).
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
        self._axis_table: dict[int, tuple[int, np.ndarray, bool]] | None = None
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
        self._limits_finite = bool(np.all(np.isfinite(self.lower)) and np.all(np.isfinite(self.upper)))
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
        #: coal shapes of the elements, built on first use by the distance engines and shared by them
        self.coal_shapes: list[Any] | None = None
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
        self.element_frames = [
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
        self.sphere_radii = np.array(radii)
        #: counts the placements of ``data`` (place, fk, jacobians_at): the engines follow it
        self.placements = 0
        self._centre_map = self._sphere_centre_map()
        self._regressor: np.ndarray | None = None
        self._regressor_of = -1
        self.radii_base, self.slide_joints, self.radii_slide = radii_decomposition(
            self.model, self.elements, self.dof, self._joint_axis_table())
        self.element_radii = self.speed_radii()
        # which joints move each element, and the sphere radius they add to its centre's speed radius
        self.element_moved_by, self.element_radius_rev = moving_joints(
            model, self.elements, self.dof, self._joint_axis_table(), self.sphere_radii)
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
        robot = cls._assemble(**loading.urdf_parts(path, collision=collision, package_dirs=package_dirs, srdf=srdf,
                                                   joints=joints, locked=locked))
        robot._recipe = ("from_urdf", str(Path(path).resolve()), dict(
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
        parts = loading.pinocchio_parts(pin.Model(model), pin.GeometryModel(collision_model), collision=collision,
                                        srdf=srdf, joints=joints, locked=locked, name=str(model.name) or "robot")
        return cls._assemble(**parts)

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
        robot = cls._assemble(**loading.mjcf_parts(path, collision=collision, joints=joints, locked=locked))
        robot._recipe = ("from_mjcf", str(Path(path).resolve()), dict(
            collision=collision, joints=joints, locked=None if locked is None else dict(locked)))
        return robot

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
        lower, upper, vel = loading.limit_arrays(model, limits)
        rigid, adjacent = loading.body_pairs(model, elements)
        robot = cls(model, elements, name=name, collision=collision, lower=lower, upper=upper,
                    velocity_limit=vel, adjacent=adjacent, locked=locked)
        robot.allowed_pairs = (srdf.disabled | rigid if srdf is not None
                               else robot.adjacent_pairs | never_separating_pairs(robot))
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
            # fast path of the real-time queries: scalar comparisons beat numpy calls at this size (NaN fails
            # them, and so does inf against finite limits; math.isfinite where a limit is infinite); anything
            # else takes the full path
            ql = q.tolist()
            if (all(map(_le, self._lo, ql)) and all(map(_le, ql, self._hi))
                    and (self._limits_finite or all(map(math.isfinite, ql)))):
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

    def place(self, q: np.ndarray) -> None:
        """Place the robot at ``q`` (dof,) [rad] / [m]: forward kinematics of every frame.

        The hot path of the distance engines: ``q`` is not validated (give finite float64 values).  Until the
        next call, :meth:`placed_object`, :meth:`sphere_centres` and ``data.oMf`` describe this placement.
        A Robot holds one placement: share it between threads only if no two of them place it.
        """
        if self._centre_map is not None:
            # pinocchio's forward kinematics, plus every joint placement in one (3, 4 njoints) array (the
            # static regressor: translation and rotation per joint, over the total mass), from which
            # :meth:`sphere_centres` gets all centres in one product instead of one SE3 read-out each
            self._regressor = pin.computeStaticRegressor(self._kin_model, self.data, self._pin_q(q))
            self._regressor_of = self.placements + 1
        else:
            pin.forwardKinematics(self.model, self.data, self._pin_q(q))
        pin.updateFramePlacements(self.model, self.data)
        self.fk_calls += 1
        self.placements += 1

    def element_pose(self, k: int) -> Any:
        """World pose (pinocchio SE3) of element ``k`` in the current placement (:meth:`place`)."""
        return self.data.oMf[self.element_frames[k]]

    def placed_object(self, k: int) -> Any:
        """The fcl object of element ``k`` moved to its pose in the current placement (:meth:`place`)."""
        M = self.data.oMf[self.element_frames[k]]
        obj = self._objects[k]
        obj.setRotation(M.rotation)
        obj.setTranslation(M.translation)
        return obj

    def sphere_centres(self, out: np.ndarray) -> np.ndarray:
        """World centres (n_elements, 3) [m] of the elements' bounding spheres in the current placement
        (:meth:`place`), written into ``out`` (C-contiguous float64) and returned."""
        cmap = self._centre_map
        if cmap is not None and self._regressor_of == self.placements:
            # centre_e = p_j + R_j c_e for the joint j of element e: one (n_e, 4 nj) x (4 nj, 3) product
            # (the map carries the total mass the regressor divides by); the fixed-base elements are constants
            np.dot(cmap[0], self._regressor.T, out=out)
            if cmap[1] is not None:
                out += cmap[1]
            return out
        oMf = self.data.oMf
        for k, fid in enumerate(self._sphere_frames):
            out[k] = oMf[fid].translation
        return out

    def _sphere_centre_map(self) -> tuple[np.ndarray, np.ndarray | None] | None:
        """``(W, C0)`` with ``centres = W @ regressor.T + C0`` (see :meth:`sphere_centres`), or None when the
        static regressor cannot give them (checked once against pinocchio's frame placements at two
        configurations, to 1e-12 m).

        The regressor is pinocchio's static regressor of ``_kin_model``: a copy of :attr:`model` with the
        same joints and frames whose only mass is 1 kg, so that its columns are exactly the joint
        translations and rotations (:meth:`place` runs it on :attr:`data`; forward kinematics reads the joint
        placements only, never the inertias).
        """
        model = self.model
        if model.njoints < 2:
            return None
        kin = pin.Model(model)
        for i in range(len(kin.inertias)):
            kin.inertias[i] = pin.Inertia.Zero()
        kin.inertias[1] = pin.Inertia(1.0, np.zeros(3), np.eye(3))
        self._kin_model = kin
        data = model.createData()
        q0 = pin.neutral(model)
        with np.errstate(all="ignore"):
            mass = 1.0 / float(np.linalg.norm(pin.computeStaticRegressor(kin, data, q0)[:, 1]))
        if mass != 1.0:
            return None
        n = len(self.elements)
        W = np.zeros((n, 4 * (model.njoints - 1)))
        C0 = np.zeros((n, 3))
        fixed = False
        for k, fid in enumerate(self._sphere_frames):
            frame = model.frames[fid]
            j = int(frame.parentJoint)
            c = np.asarray(frame.placement.translation, dtype=float)
            if j == 0:
                C0[k] = c
                fixed = True
            else:
                W[k, 4 * (j - 1)] = 1.0
                W[k, 4 * (j - 1) + 1:4 * j] = c
        cmap = (W, C0 if fixed else None)
        for q in (q0, pin.integrate(model, q0, np.linspace(0.3, 1.1, model.nv))):
            Y = pin.computeStaticRegressor(kin, data, q)
            pin.updateFramePlacements(model, data)
            got = W @ Y.T + C0
            want = np.array([data.oMf[f].translation for f in self._sphere_frames]).reshape(n, 3)
            if not np.all(np.abs(got - want) <= 1e-12 * (1.0 + np.abs(want))):
                logger.debug("static-regressor sphere centres do not match the frames: frame read-out used")
                return None
        return cmap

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
        self.placements += 1
        return {
            f.name: self.data.oMf[i].homogeneous.copy()
            for i, f in enumerate(self.model.frames)
            if f.type == pin.FrameType.BODY
        }

    def frame_id(self, link: str) -> int:
        """The pinocchio frame index of ``link`` (a BODY frame)."""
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
        fid = self.frame_id(link)
        p = as_float_array("point", point, ndim=1)
        if p.shape != (3,):
            raise ShapeError(f"point must have shape (3,), got {p.shape}")
        if frame not in ("local", "world"):
            raise MethodError(f"frame must be 'local' or 'world', got {frame!r}")
        self.jacobians_at(qv)
        M = self.data.oMf[fid]
        return self.point_jacobian_at(fid, M.act(p) if frame == "local" else p)

    def jacobians_at(self, q: np.ndarray) -> None:
        """Joint Jacobians and frame placements at ``q`` (dof,), unchecked, for :meth:`point_jacobian_at`
        (the linearisation's hot path)."""
        pin.computeJointJacobians(self.model, self.data, self._pin_q(q))
        pin.updateFramePlacements(self.model, self.data)
        self.placements += 1

    def point_jacobian_at(self, fid: int, point_world: np.ndarray) -> np.ndarray:
        """(3, dof) Jacobian [m/rad] of the world point ``point_world`` (3,) [m] fixed on frame ``fid``, after
        :meth:`jacobians_at` (unchecked)."""
        J = np.asarray(pin.getFrameJacobian(self.model, self.data, fid, pin.LOCAL_WORLD_ALIGNED)).reshape(6, -1)
        r = point_world - self.data.oMf[fid].translation
        skew = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        return J[:3] - skew @ J[3:]

    def collision_objects(self, q: Any) -> dict[str, list[Any]]:
        """The python-fcl objects of every collision link, placed at configuration ``q`` (dof,)."""
        qv = self.check_q(q)
        self.place(qv)
        out: dict[str, list[Any]] = {name: [] for name in self.collision_links}
        for k, e in enumerate(self.elements):
            out[e.link].append(self.placed_object(k))
        return out

    def joint_axes(self, q: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World axis directions (dof, 3), points on the axes (dof, 3) and joint kinds (dof,) at ``q``.

        Kinds: 0 revolute / continuous, 1 prismatic.
        """
        qv = self.check_q(q, limits=False)
        self.place(qv)
        dirs, pts, kinds = np.zeros((self.dof, 3)), np.zeros((self.dof, 3)), np.zeros(self.dof, int)
        for i, (v, axis, prism) in self._joint_axis_table().items():
            M = self.data.oMi[i]
            dirs[v] = M.rotation @ axis
            pts[v] = M.translation
            kinds[v] = int(prism)
        return dirs, pts, kinds

    def _joint_axis_table(self) -> dict[int, tuple[int, np.ndarray, bool]]:
        """For every moving pinocchio joint: (velocity index, local axis, is_prismatic) (built once)."""
        if self._axis_table is None:
            self._axis_table = joint_axis_table(self.model)
        return self._axis_table

    def _speed_radii(self, stroke: np.ndarray) -> np.ndarray:
        """Speed radii (n_elements, dof) for prismatic strokes ``stroke`` (dof,) [m] (:mod:`.radii`)."""
        return speed_radii(self.model, self.elements, self.dof, self._joint_axis_table(), stroke)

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
# pinocchio geometry objects


def _rebuild_robot(constructor: str, path: str, kwargs: dict) -> Robot:
    return getattr(Robot, constructor)(path, **kwargs)
