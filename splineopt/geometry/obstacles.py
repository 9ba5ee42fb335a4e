"""Obstacles (python-fcl geometry with a pose, static or moving) and the :class:`Scene` that holds them.

Poses are 4x4 homogeneous matrices (rotation orthonormal to 1e-6, last row ``0 0 0 1``), or a callable
``t -> (4, 4)`` for a moving obstacle together with its declared ``max_speed`` [m/s] (of the pose origin)
and ``max_angular_speed`` [rad/s]; the certification of :func:`splineopt.check` bounds the speed of every
obstacle point by ``max_speed + max_angular_speed * radius`` (``radius``: the largest distance of the
geometry from the pose origin).  A :class:`~splineopt.geometry.motion.ConstantVelocity` pose brings its own
speeds (declared ones may only be larger), and the sweep's compiled driver places it without calling back.

Non-convex meshes (:meth:`Obstacle.from_file`, :meth:`Obstacle.from_trimesh`): with ``decompose="auto"``
(default) a mesh that is convex becomes one ``fcl.Convex``; a non-convex one is split into convex pieces
with CoACD when the optional package ``coacd`` is importable (``pip install coacd``), and is otherwise
kept as one ``fcl.BVHModel`` whose penetrations are reported "in collision, depth unknown"; a body
entirely inside the solid the mesh bounds counts as in collision too (:mod:`splineopt.containment`).  In this
installation ``coacd`` is not a dependency, so the BVH path is the one taken unless it is installed.
"""

from __future__ import annotations

import logging
import os
import pickle
import weakref
from typing import Any, Callable, Sequence

import fcl
import numpy as np
import trimesh

from .._validation import as_float, as_float_array
from ..errors import InputError, MethodError, ModelError, ShapeError
from . import pointcloud
from .containment import MeshSolid
from .elements import bvh_from_mesh, capsule_points, check_mesh, convex_from_mesh, load_mesh
from .motion import ConstantVelocity
from .poses import _PoseName, check_pose

__all__ = ["Obstacle", "Scene", "check_pose", "as_scene"]

logger = logging.getLogger(__name__)

Pose = Any  # (4, 4) array_like or callable t -> (4, 4)


class Obstacle:
    """An obstacle: one or more python-fcl shapes in a common frame, placed by a (possibly moving) pose.

    Use the constructors :meth:`box`, :meth:`sphere`, :meth:`cylinder`, :meth:`capsule`,
    :meth:`from_file` and :meth:`from_trimesh`.

    Attributes
    ----------
    name : str
    pieces : list of fcl.CollisionGeometry
        The shapes, in the obstacle frame.
    piece_points, piece_inflations : list
        Per piece: points (m, 3) [m] in the obstacle frame whose convex hull, inflated by the inflation [m],
        contains the piece (the support functions of the distance bounds read them).
    piece_centres, piece_radii : ndarray, shapes (P, 3) and (P,)
        Per piece: a bounding sphere in the obstacle frame [m].
    solids : list of MeshSolid or None
        Per piece: the solid a BVH mesh bounds (its inside is tested, see :mod:`splineopt.containment`);
        None for convex pieces.
    kind : str
        ``"primitive"``, ``"convex"``, ``"decomposed"`` or ``"mesh"`` (a BVH).
    depth_known : bool
        Whether FCL reports penetration depths against it (False for a BVH mesh).
    radius : float
        Largest distance of the geometry from the obstacle frame's origin [m].
    max_speed : float
        Declared bound of the pose origin's speed [m/s] (0 for a static obstacle).
    max_angular_speed : float
        Declared bound of the angular speed [rad/s].
    motion : ConstantVelocity or None
        The pose when it is a declared :class:`~splineopt.geometry.motion.ConstantVelocity` motion.
    version : int
        Incremented by every change of the static pose (:meth:`set_pose`).  Everything that caches
        pose-dependent data of this obstacle (distance engines, broadphase trees) compares it before use,
        so an obstacle shared by several :class:`Scene` objects or planners is never seen at a stale pose,
        whichever of them moved it.

    cloud : PointCloud or None
        The voxel OcTree of a point-cloud obstacle (:meth:`from_points`, :mod:`splineopt.geometry.pointcloud`).

    Thread safety: an Obstacle is mutable (its pose); share it between threads only if no thread moves it.
    Pickling rebuilds it from its description (constructor and arguments, current pose, motion, version).
    """

    cloud: pointcloud.PointCloud | None = None
    _recipe: tuple[str, tuple, dict] | None = None

    def __init__(
        self,
        pieces: Sequence[Any],
        points: Sequence[np.ndarray],
        inflations: Sequence[float],
        *,
        kind: str,
        depth_known: bool,
        pose: Pose = None,
        name: str = "obstacle",
        max_speed: float | None = None,
        max_angular_speed: float | None = None,
        solids: Sequence[MeshSolid | None] | None = None,
    ) -> None:
        if not isinstance(name, str) or not name:
            raise InputError(f"name must be a non-empty string, got {name!r}")
        self.name = name
        self.pieces = list(pieces)
        self.kind = kind
        self.depth_known = bool(depth_known)
        self.solids = list(solids) if solids is not None else [None] * len(self.pieces)
        self.piece_points = [np.asarray(p, float).reshape(-1, 3) for p in points]
        self.piece_inflations = [float(x) for x in inflations]
        allpts = np.vstack(self.piece_points)
        infl = max(self.piece_inflations)
        self.radius = float(np.linalg.norm(allpts, axis=1).max()) + infl
        # bounding sphere in the obstacle frame, per piece
        self.piece_centres = np.array([0.5 * (p.min(axis=0) + p.max(axis=0)) for p in self.piece_points])
        self.piece_radii = np.array([np.linalg.norm(p - c, axis=1).max() + r for p, c, r in
                                     zip(self.piece_points, self.piece_centres, self.piece_inflations)])
        self.motion: ConstantVelocity | None = pose if isinstance(pose, ConstantVelocity) else None
        if callable(pose):
            if max_speed is None and self.motion is not None:
                max_speed = self.motion.speed
            if max_angular_speed is None and self.motion is not None:
                max_angular_speed = self.motion.angular_speed
            if max_speed is None:
                raise InputError(
                    f"max_speed [m/s] must be declared for the moving obstacle {name!r} (pose is callable)"
                )
            self._pose_fn: Callable[[float], Any] | None = pose
            self.max_speed = as_float("max_speed", max_speed, minimum=0.0)
            self.max_angular_speed = as_float(
                "max_angular_speed", 0.0 if max_angular_speed is None else max_angular_speed, minimum=0.0
            )
            if self.motion is not None and (self.max_speed < self.motion.speed * (1.0 - 1e-9)
                                            or self.max_angular_speed < self.motion.angular_speed * (1.0 - 1e-9)):
                raise InputError(
                    f"max_speed {self.max_speed} m/s and max_angular_speed {self.max_angular_speed} rad/s of "
                    f"obstacle {name!r} must be at least its motion's {self.motion.speed} m/s and "
                    f"{self.motion.angular_speed} rad/s"
                )
            if self.motion is not None:  # a declared speed equal to the motion's but for its rounding
                self.max_speed = max(self.max_speed, self.motion.speed)
                self.max_angular_speed = max(self.max_angular_speed, self.motion.angular_speed)
            H = check_pose(f"pose({0.0}) of obstacle {name!r}", pose(0.0))
        else:
            self._pose_fn = None
            self.max_speed = 0.0 if max_speed is None else as_float("max_speed", max_speed, minimum=0.0)
            self.max_angular_speed = (
                0.0 if max_angular_speed is None else as_float("max_angular_speed", max_angular_speed, minimum=0.0)
            )
            H = check_pose("pose", np.eye(4) if pose is None else pose)
        self._pose = H
        self.version = 0
        self.objects = [fcl.CollisionObject(g, fcl.Transform(H[:3, :3], H[:3, 3])) for g in self.pieces]

    # ------------------------------------------------------------------------------------------------
    @property
    def moving(self) -> bool:
        """Whether the pose is a function of time."""
        return self._pose_fn is not None

    @property
    def speed_bound(self) -> float:
        """Bound of the speed of every obstacle point [m/s]: ``max_speed + max_angular_speed * radius``."""
        return self.max_speed + self.max_angular_speed * self.radius

    @property
    def current_pose(self) -> np.ndarray:
        """The pose (4, 4) the obstacle is placed at now (its static pose, or a moving one's pose at the time
        last placed); the array itself, replaced on every change and never modified in place: do not write
        to it."""
        return self._pose

    def pose(self, t: float = 0.0) -> np.ndarray:
        """The pose (4, 4) at time ``t`` [s] (checked: finite and orthonormal)."""
        if self._pose_fn is None:
            return self._pose.copy()
        return check_pose(_PoseName(t, self.name), self._pose_fn(float(t)))

    def set_pose(self, pose: Any) -> None:
        """Give this static obstacle a new pose (4, 4) (a sensor's new estimate between two planner calls).

        Moving obstacles (pose callables) are refused: their motion is their pose function.  Increments
        :attr:`version`, so every scene and planner holding this obstacle sees the new pose.
        """
        if self._pose_fn is not None:
            raise InputError(f"obstacle {self.name!r} moves by its pose function; give a new Scene instead")
        H = check_pose("pose", pose)
        self._pose = H
        for obj in self.objects:
            obj.setRotation(H[:3, :3])
            obj.setTranslation(H[:3, 3])
        self.version += 1

    def _place(self, t: float) -> np.ndarray:
        """Move the fcl objects to the pose at ``t`` (moving obstacles only); return the pose."""
        if self._pose_fn is None:
            return self._pose
        H = self.pose(t)
        for o in self.objects:
            o.setRotation(H[:3, :3])
            o.setTranslation(H[:3, 3])
        self._pose = H
        return H

    def __repr__(self) -> str:
        motion = "moving" if self.moving else "static"
        return f"Obstacle({self.name!r}, {self.kind}, {len(self.pieces)} piece(s), {motion})"

    # ------------------------------------------------------------------------------------------------
    @classmethod
    def box(cls, size: Any, *, pose: Pose = None, name: str = "box", **motion: Any) -> Obstacle:
        """A box with edge lengths ``size`` (3,) [m], centred at the pose origin."""
        s = as_float_array("size", size, ndim=1)
        if s.shape != (3,) or np.any(s <= 0):
            raise ShapeError(f"size must hold 3 positive edge lengths [m], got {s.tolist()}")
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3) * s / 2
        return cls([fcl.Box(*s)], [corners], [0.0], kind="primitive", depth_known=True, pose=pose, name=name,
                   **motion)._described("box", s)

    @classmethod
    def sphere(cls, radius: float, *, pose: Pose = None, name: str = "sphere", **motion: Any) -> Obstacle:
        """A sphere of ``radius`` [m] centred at the pose origin."""
        r = as_float("radius", radius, minimum=0.0, allow_equal=False)
        return cls([fcl.Sphere(r)], [np.zeros((1, 3))], [r], kind="primitive", depth_known=True, pose=pose,
                   name=name, **motion)._described("sphere", r)

    @classmethod
    def cylinder(
        cls, radius: float, length: float, *, pose: Pose = None, name: str = "cylinder", **motion: Any
    ) -> Obstacle:
        """A cylinder of ``radius`` and ``length`` [m] along the pose's z axis, centred at its origin."""
        r = as_float("radius", radius, minimum=0.0, allow_equal=False)
        h = as_float("length", length, minimum=0.0, allow_equal=False)
        pts, infl = capsule_points(r, h)
        return cls([fcl.Cylinder(r, h)], [pts], [infl], kind="primitive", depth_known=True, pose=pose,
                   name=name, **motion)._described("cylinder", r, h)

    @classmethod
    def capsule(
        cls, radius: float, length: float, *, pose: Pose = None, name: str = "capsule", **motion: Any
    ) -> Obstacle:
        """A capsule: segment of ``length`` [m] along the pose's z axis, centred, swept by ``radius`` [m]."""
        r = as_float("radius", radius, minimum=0.0, allow_equal=False)
        h = as_float("length", length, minimum=0.0)
        pts, infl = capsule_points(r, h)
        return cls([fcl.Capsule(r, h)], [pts], [infl], kind="primitive", depth_known=True, pose=pose,
                   name=name, **motion)._described("capsule", r, h)

    @classmethod
    def from_trimesh(
        cls,
        mesh: trimesh.Trimesh,
        *,
        pose: Pose = None,
        name: str = "mesh",
        decompose: str = "auto",
        **motion: Any,
    ) -> Obstacle:
        """An obstacle from a trimesh mesh (vertices in the obstacle frame [m]).

        Parameters
        ----------
        decompose : {"auto", "coacd", "none"}
            For a non-convex mesh: ``"auto"`` uses CoACD if importable and otherwise keeps a BVH;
            ``"coacd"`` requires it; ``"none"`` always keeps the BVH (depth unknown on penetration).
            A convex mesh always becomes one ``fcl.Convex``.
        """
        if decompose not in ("auto", "coacd", "none"):
            raise MethodError(f"decompose must be 'auto', 'coacd' or 'none', got {decompose!r}")
        mesh = check_mesh(mesh, f"obstacle {name!r}")
        return cls._from_mesh(mesh, pose, name, decompose, motion)._described("from_trimesh", mesh,
                                                                             decompose=decompose)

    @classmethod
    def _from_mesh(cls, mesh: trimesh.Trimesh, pose: Pose, name: str, decompose: str, motion: dict) -> Obstacle:
        if mesh.is_convex:
            geom, verts = convex_from_mesh(mesh, f"obstacle {name!r}")
            return cls([geom], [verts], [0.0], kind="convex", depth_known=True, pose=pose, name=name, **motion)
        parts = _decompose(mesh, decompose, name)
        if parts is not None:
            built = [convex_from_mesh(p, f"obstacle {name!r}, convex piece {i}") for i, p in enumerate(parts)]
            return cls([g for g, _ in built], [v for _, v in built], [0.0] * len(built), kind="decomposed",
                       depth_known=True, pose=pose, name=name, **motion)
        if not mesh.is_watertight:
            logger.info("obstacle %r: the mesh is not watertight; it is kept as a BVH surface", name)
        return cls([bvh_from_mesh(mesh)], [np.asarray(mesh.vertices, float)], [0.0], kind="mesh",
                   depth_known=False, pose=pose, name=name, solids=[MeshSolid(mesh.vertices, mesh.faces)],
                   **motion)

    @classmethod
    def from_file(
        cls,
        path: str | os.PathLike,
        *,
        pose: Pose = None,
        scale: float = 1.0,
        name: str | None = None,
        decompose: str = "auto",
        **motion: Any,
    ) -> Obstacle:
        """An obstacle from any mesh file trimesh loads (STL, OBJ, PLY, DAE, ...), scaled by ``scale``.

        A point-cloud file (``.npy``, ``.pcd``, or a ``.ply`` without faces) needs ``resolution=`` [m] (the
        voxel edge) and becomes :meth:`from_points` of its points (scaled); a ``.ply`` with faces is a mesh.
        """
        s = as_float("scale", scale, minimum=0.0, allow_equal=False)
        nm = name or os.path.splitext(os.path.basename(os.fspath(path)))[0]
        suffix = os.path.splitext(os.fspath(path))[1].lower()
        resolution = motion.pop("resolution", None)
        if suffix in (".npy", ".pcd") or (suffix == ".ply" and resolution is not None):
            if resolution is None:
                raise InputError(f"obstacle {nm!r}: the point cloud {os.fspath(path)!r} needs resolution= [m]")
            return cls.from_points(pointcloud.read_points(path) * s, resolution=resolution, pose=pose, name=nm,
                                   **motion)
        if resolution is not None:
            raise InputError(f"obstacle {nm!r}: resolution applies to point clouds (.npy, .pcd, .ply), not to "
                             f"{os.fspath(path)!r}")
        mesh = load_mesh(path, f"obstacle {nm!r}")
        if s != 1.0:
            mesh = mesh.copy()
            mesh.apply_scale(s)
        return cls.from_trimesh(mesh, pose=pose, name=nm, decompose=decompose, **motion)


    @classmethod
    def from_points(
        cls, points: Any, *, resolution: float, pose: Pose = None, name: str = "points", **motion: Any
    ) -> Obstacle:
        """A point-cloud obstacle: the OcTree of ``points`` (N, 3) [m] (obstacle frame) with voxel edge
        ``resolution`` [m].

        Distances to it are never larger than the distance to the points and at most ``sqrt(3) *
        resolution`` smaller; touching an occupied voxel is "in collision, depth unknown" (see
        :mod:`splineopt.geometry.pointcloud`).  :meth:`set_points` gives it a new frame.
        """
        cloud = pointcloud.PointCloud(points, resolution)
        obj = cls([cloud.fcl_geometry], [cloud.corners], [0.0], kind="points", depth_known=False, pose=pose,
                  name=name, **motion)
        obj.cloud = cloud
        return obj._described("from_points", resolution=cloud.resolution)

    def set_points(self, points: Any) -> None:
        """Replace the points (N, 3) [m] of a point-cloud obstacle (a new sensor frame); increments
        :attr:`version`, so every engine sees the new cloud."""
        if self.cloud is None:
            raise InputError(f"obstacle {self.name!r} is not a point cloud (made by Obstacle.from_points)")
        if self._pose_fn is not None:
            raise InputError(f"obstacle {self.name!r} moves by its pose function; give a new Scene instead")
        self.cloud.set_points(points)
        corners = self.cloud.corners
        self.pieces = [self.cloud.fcl_geometry]
        self.piece_points = [corners]
        self.piece_centres = np.array([0.5 * (corners.min(axis=0) + corners.max(axis=0))])
        self.piece_radii = np.array([np.linalg.norm(corners - self.piece_centres[0], axis=1).max()])
        self.radius = float(np.linalg.norm(corners, axis=1).max())
        H = self._pose
        self.objects = [fcl.CollisionObject(g, fcl.Transform(H[:3, :3], H[:3, 3])) for g in self.pieces]
        self.version += 1

    # -- pickling -------------------------------------------------------------------------------------
    def _described(self, constructor: str, *args: Any, **kwargs: Any) -> Obstacle:
        self._recipe = (constructor, args, kwargs)
        return self

    def __reduce__(self) -> tuple:
        if self._recipe is None:
            raise pickle.PicklingError(f"obstacle {self.name!r} was not made by an Obstacle constructor "
                                       "(box, sphere, ..., from_points), so it cannot be rebuilt")
        constructor, args, kwargs = self._recipe
        if constructor == "from_points":
            args = (self.cloud.points,)
        motion = {"max_speed": self.max_speed, "max_angular_speed": self.max_angular_speed}
        pose = self._pose_fn if self._pose_fn is not None else self._pose
        return _rebuild_obstacle, (constructor, args, kwargs, pose, self.name, motion, self.version)


def _rebuild_obstacle(constructor: str, args: tuple, kwargs: dict, pose: Pose, name: str, motion: dict,
                      version: int) -> Obstacle:
    obj = getattr(Obstacle, constructor)(*args, pose=pose, name=name, **kwargs, **motion)
    obj.version = version
    return obj


def _decompose(mesh: trimesh.Trimesh, mode: str, name: str) -> list[trimesh.Trimesh] | None:
    if mode == "none":
        return None
    try:
        import coacd  # optional dependency, imported lazily
    except ImportError as exc:
        if mode == "coacd":
            raise ModelError(
                f"obstacle {name!r}: decompose='coacd' needs the optional package coacd (pip install coacd)"
            ) from exc
        logger.info("obstacle %r: coacd is not installed; the non-convex mesh is kept as a BVH", name)
        return None
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices), np.asarray(mesh.faces)))
    return [trimesh.Trimesh(v, f) for v, f in parts]


class Scene:
    """A set of obstacles with unique names and, when there are several, an FCL dynamic AABB tree.

    Thread safety: a Scene places its moving obstacles and keeps distance engines that hold one placement
    each; do not query one Scene (or one Robot) from two threads at once -- give each thread its own.

    Parameters
    ----------
    obstacles : sequence of Obstacle
    """

    def __init__(self, obstacles: Sequence[Obstacle] | Obstacle) -> None:
        if isinstance(obstacles, Obstacle):
            obstacles = [obstacles]
        try:
            obs = list(obstacles)
        except TypeError as exc:
            raise InputError(f"obstacles must be an Obstacle or a sequence of them, got "
                             f"{type(obstacles).__name__}") from exc
        for i, o in enumerate(obs):
            if not isinstance(o, Obstacle):
                raise InputError(f"obstacles[{i}] must be an Obstacle, got {type(o).__name__}")
        names = [o.name for o in obs]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            # scene names are made unique by suffixing the occurrence index (the obstacles keep theirs)
            seen: dict[str, int] = {}
            for i, n in enumerate(names):
                k = seen.get(n, 0)
                seen[n] = k + 1
                if n in dup:
                    names[i] = f"{n}{k}"
        self.obstacles = tuple(obs)
        self.names = tuple(names)
        self.moving = any(o.moving for o in obs)
        self._manager: Any = None
        self._manager_owner: list[int] = []
        self._manager_versions: tuple[int, ...] = ()
        self._cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    def __len__(self) -> int:
        return len(self.obstacles)

    def __iter__(self):
        return iter(self.obstacles)

    def __repr__(self) -> str:
        return f"Scene({len(self.obstacles)} obstacles: {', '.join(self.names)})"

    def place(self, t: float) -> None:
        """Move the moving obstacles to time ``t`` [s] (and refit the broadphase tree)."""
        if not self.moving:
            return
        for o in self.obstacles:
            o._place(t)
        if self._manager is not None:
            self._manager.update()

    def __reduce__(self) -> tuple:
        return Scene, (list(self.obstacles),)

    def set_points(self, name: str, points: Any) -> None:
        """Give the point-cloud obstacle ``name`` new points (N, 3) [m] (see :meth:`Obstacle.set_points`)."""
        if name not in self.names:
            raise InputError(f"name must be one of the scene's obstacles {self.names}, got {name!r}")
        self.obstacles[self.names.index(name)].set_points(points)
        if self._manager is not None:  # the cloud's fcl object was replaced: rebuild the tree on next use
            self._manager = None

    def set_pose(self, name: str, pose: Any) -> None:
        """Move the static obstacle ``name`` to ``pose`` (4, 4) (see :meth:`Obstacle.set_pose`)."""
        if name not in self.names:
            raise InputError(f"name must be one of the scene's obstacles {self.names}, got {name!r}")
        self.obstacles[self.names.index(name)].set_pose(pose)

    def cached(self, key: Any, build: Callable[[], Any]) -> Any:
        """What ``build()`` made for ``key`` (a weakly referenced object, e.g. a Robot) the first time it was
        asked for: the scene owns the caches that describe it (distance engines per robot).  Such an entry
        follows the obstacles' poses by their :attr:`Obstacle.version`, so it never goes stale."""
        value = self._cache.get(key)
        if value is None:
            value = self._cache[key] = build()
        return value

    def versions(self) -> tuple[int, ...]:
        """The :attr:`Obstacle.version` of every obstacle, in order (compare to detect pose changes)."""
        return tuple(o.version for o in self.obstacles)

    @property
    def manager(self) -> Any:
        """The ``fcl.DynamicAABBTreeCollisionManager`` over all obstacle pieces (built on first use, refit
        when an obstacle's pose changed since)."""
        if self._manager is not None and self._manager_versions != self.versions():
            self._manager.update()
            self._manager_versions = self.versions()
        if self._manager is None:
            objs, owner = [], []
            for i, o in enumerate(self.obstacles):
                objs += o.objects
                owner += [i] * len(o.objects)
            m = fcl.DynamicAABBTreeCollisionManager()
            m.registerObjects(objs)
            m.setup()
            self._manager, self._manager_owner = m, owner
            self._manager_versions = self.versions()
        return self._manager


def as_scene(scene: Any) -> Scene:
    """Accept a Scene, an Obstacle or a sequence of obstacles."""
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, Obstacle):
        scene = [scene]
    try:
        return Scene(list(scene))
    except TypeError as exc:
        raise InputError(f"scene must be a splineopt.Scene or obstacles, got {type(scene).__name__}") from exc
