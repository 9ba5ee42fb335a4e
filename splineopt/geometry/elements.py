"""Collision elements: the geometry of one robot link as a python-fcl shape with a set that bounds it.

A URDF ``<collision>`` geometry or a pinocchio ``GeometryObject`` becomes a :class:`CollisionElement` by
the collision mode (see :mod:`splineopt.geometry.robot`): primitives stay primitives, meshes become their
convex hull (``"convex"``), a fitted capsule (``"capsule"``) or a BVH surface with its inside
(``"mesh"``).  The mesh helpers here are shared with :mod:`splineopt.geometry.obstacles`.
"""

from __future__ import annotations

import logging
import os
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import fcl
import numpy as np
import trimesh

from ..errors import ModelError
from .containment import MeshSolid

__all__ = ["CollisionElement", "COLLISION_MODES", "shape_element", "rpy_matrix", "convex_from_mesh",
           "bvh_from_mesh", "fit_capsule", "rotation_z_to", "check_mesh", "load_mesh", "capsule_points"]

logger = logging.getLogger(__name__)


COLLISION_MODES = ("convex", "capsule", "mesh")


#: Relative safety inflation of fitted capsules, so that rounding never leaves a vertex outside.
_CAPSULE_INFLATION = 1e-9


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
