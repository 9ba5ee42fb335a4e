"""Point-cloud obstacles: a sensor's sampled surface as an OcTree of occupied voxels (coal).

:meth:`splineopt.Obstacle.from_points` builds a :class:`PointCloud` from an (N, 3) array of points [m] in the
obstacle frame; every point lies in an occupied cube of edge ``resolution`` [m] (``coal.makeOctree``).

Distances, and what they guarantee
----------------------------------
The distance of a robot element to the cloud is coal's distance to the union of the occupied voxels.  Every
sampled point lies in a voxel, so it is never larger than the distance to the sampled points, and at most a
voxel's diagonal (``sqrt(3) * resolution``) smaller.  For :func:`splineopt.check` a proof needs a guaranteed
lower bound, not a GJK number: :func:`certified_lower` takes, over every voxel that could be closer than the
reported distance, the larger of two exact bounds -- the separating-plane bound along the answer's witness
direction (support functions of the element and of the voxel cube) and the bounding-sphere bound -- and
returns the smallest over those voxels (never above the reported distance).

A point cloud samples a surface and has no inside: an element that touches or overlaps an occupied voxel is
reported "in collision, depth unknown" (distance 0.0, ``depth_known=False``), which :func:`splineopt.check`
always treats as a violation.  An element wholly behind the sampled surface (inside the object the sensor
sees) is not detected: the cloud does not say where the inside is.

Robot elements kept as BVH meshes (``collision="mesh"``) are measured by the convex hull of their vertices,
which contains them: the distance is again a lower bound.

Files (:func:`read_points`): ``.npy`` (an (N, 3) array), ``.ply`` (vertices, through trimesh) and ``.pcd``
(PCL's format, ``DATA ascii`` or ``binary``, fields ``x y z`` among others).
"""

from __future__ import annotations

import logging
import math
import os
from typing import Any

import coal
import numpy as np
from scipy.spatial import ConvexHull, cKDTree

from ..errors import CollisionBackendError, FileFormatError, InputError, NonFiniteError, ShapeError
from .kernels import CoalAnswer

__all__ = ["PointCloud", "read_points", "exact", "certified_lower", "refresh"]

logger = logging.getLogger(__name__)


class PointCloud:
    """The voxel OcTree of a point cloud, in the obstacle frame.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Sampled surface points [m], N >= 1, finite.
    resolution : float
        Voxel edge [m] (> 0).

    Attributes
    ----------
    points : ndarray, shape (N, 3)
    resolution : float
    octree : coal.OcTree
    centres : ndarray, shape (M, 3)
        Centres of the occupied leaf voxels [m].
    half : ndarray, shape (M,)
        Half edge of every leaf voxel [m] (the OcTree may merge full octants into larger cubes).
    corners : ndarray, shape (8, 3)
        The corners of the voxels' bounding box [m] (the obstacle's bounding sphere is built on them).
    frame : int
        Incremented by :meth:`set_points` (a new sensor frame).
    """

    def __init__(self, points: Any, resolution: float) -> None:
        self.resolution = _resolution(resolution)
        self.frame = 0
        self._build(points)

    def _build(self, points: Any) -> None:
        pts = check_points("points", points)
        try:
            self.octree = coal.makeOctree(pts, self.resolution)
            boxes = np.asarray(self.octree.toBoxes(), dtype=float).reshape(-1, 6)
        except Exception as exc:  # coal's own exception types: wrap, never leak
            raise CollisionBackendError(f"coal could not build the OcTree of {len(pts)} points: {exc}") from exc
        if boxes.shape[0] == 0:
            raise CollisionBackendError(f"coal's OcTree of {len(pts)} points has no occupied voxel")
        self.points = pts
        self.centres = np.ascontiguousarray(boxes[:, :3])
        self.half = 0.5 * boxes[:, 3]
        self.max_half = float(self.half.max())
        lo = (self.centres - self.half[:, None]).min(axis=0)
        hi = (self.centres + self.half[:, None]).max(axis=0)
        self.corners = np.array(np.meshgrid(*zip(lo, hi))).T.reshape(-1, 3)
        self.tree = cKDTree(self.centres)
        self._fcl: Any = None

    def set_points(self, points: Any) -> None:
        """Replace the points (a new sensor frame) at the same resolution; increments :attr:`frame`."""
        self._build(points)
        self.frame += 1

    @property
    def fcl_geometry(self) -> Any:
        """The same OcTree as a python-fcl ``fcl.OcTree`` (for FCL's collision queries and broadphase)."""
        if self._fcl is None:
            import fcl

            self._fcl = fcl.OcTree(self.resolution, self.octree.tobytes())
        return self._fcl

    def __getstate__(self) -> dict:
        return {"points": self.points, "resolution": self.resolution, "frame": self.frame}

    def __setstate__(self, state: dict) -> None:
        self.resolution = state["resolution"]
        self.frame = state["frame"]
        self._build(state["points"])


def _resolution(resolution: Any) -> float:
    try:
        r = float(resolution)
    except (TypeError, ValueError) as exc:
        raise InputError(f"resolution must be a positive number [m], got {resolution!r}") from exc
    if not (math.isfinite(r) and r > 0.0):
        raise InputError(f"resolution must be a positive finite number [m], got {resolution!r}")
    return r


def check_points(name: str, points: Any) -> np.ndarray:
    """Validate an (N, 3) array of finite points [m] with N >= 1; return it as a float array."""
    try:
        pts = np.array(points, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be an (N, 3) array of points [m], got {type(points).__name__}") from exc
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 1:
        raise ShapeError(f"{name} must be an (N, 3) array of points [m] with N >= 1, got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise NonFiniteError(f"{name} must be finite (no NaN or inf)")
    return pts


# -- files ------------------------------------------------------------------------------------------------
def read_points(path: str | os.PathLike) -> np.ndarray:
    """The (N, 3) points [m] of a ``.npy``, ``.ply`` or ``.pcd`` file.

    Raises
    ------
    FileFormatError
        The file is not such a file, or has no x / y / z points (the message names the path).
    OSError
        The file cannot be read.
    """
    where = os.fspath(path)
    suffix = os.path.splitext(where)[1].lower()
    if suffix == ".npy":
        try:
            data = np.load(where, allow_pickle=False)
        except ValueError as exc:
            raise FileFormatError(f"{where}: not a numpy .npy array file ({exc})") from exc
    elif suffix == ".ply":
        import trimesh

        try:
            geom = trimesh.load(where, process=False)
        except Exception as exc:  # trimesh raises many types for a broken file
            raise FileFormatError(f"{where}: not a readable PLY file ({exc})") from exc
        if not hasattr(geom, "vertices"):
            raise FileFormatError(f"{where}: the PLY file holds no vertices")
        data = np.asarray(geom.vertices, dtype=float)
    elif suffix == ".pcd":
        data = _read_pcd(where)
    else:
        raise FileFormatError(f"{where}: a point cloud file must end in .npy, .ply or .pcd, got {suffix!r}")
    try:
        return check_points(f"the points of {where}", data)
    except ShapeError as exc:
        raise FileFormatError(str(exc)) from exc


_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4", ("I", 8): "i8",
              ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}


def _read_pcd(where: str) -> np.ndarray:
    """x, y, z of a PCD file (v0.7 header; ``DATA ascii`` or ``binary``)."""
    with open(where, "rb") as fh:
        raw = fh.read()
    header: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = raw.find(b"\n", pos)
        if end < 0:
            raise FileFormatError(f"{where}: the PCD header ends before its DATA line")
        line = raw[pos:end].decode("ascii", errors="replace").strip()
        pos = end + 1
        if not line or line.startswith("#"):
            continue
        key, *vals = line.split()
        header[key.upper()] = vals
        if key.upper() == "DATA":
            break
    try:
        fields = header["FIELDS"]
        sizes = [int(s) for s in header["SIZE"]]
        types = header["TYPE"]
        counts = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
        n = int(header["POINTS"][0]) if "POINTS" in header else int(header["WIDTH"][0]) * int(header["HEIGHT"][0])
        mode = header["DATA"][0].lower()
    except (KeyError, IndexError, ValueError) as exc:
        raise FileFormatError(f"{where}: malformed PCD header ({exc!r} missing or not a number)") from exc
    if not {"x", "y", "z"} <= set(fields):
        raise FileFormatError(f"{where}: the PCD fields {fields} do not include x, y and z")
    if mode == "ascii":
        try:
            table = np.loadtxt(raw[pos:].decode("ascii").splitlines(), ndmin=2)
        except ValueError as exc:
            raise FileFormatError(f"{where}: malformed PCD ascii data ({exc})") from exc
        cols = np.cumsum([0] + counts)
        return np.stack([table[:, cols[fields.index(c)]] for c in "xyz"], axis=1)
    if mode == "binary":
        try:
            dtype = np.dtype([(f, _PCD_TYPES[(t.upper(), s)], (c,))
                              for f, s, t, c in zip(fields, sizes, types, counts)])
        except KeyError as exc:
            raise FileFormatError(f"{where}: unsupported PCD field type {exc}") from exc
        if len(raw) - pos < n * dtype.itemsize:
            raise FileFormatError(f"{where}: the PCD file holds fewer than its {n} points")
        rec = np.frombuffer(raw, dtype=dtype, count=n, offset=pos)
        return np.stack([rec[c][:, 0].astype(float) for c in "xyz"], axis=1)
    raise FileFormatError(f"{where}: PCD 'DATA {mode}' is not supported (ascii or binary)")


def write_pcd(path: str | os.PathLike, points: np.ndarray) -> None:
    """Write (N, 3) points [m] as an ASCII PCD file (fields x y z)."""
    pts = check_points("points", points)
    head = ("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\n"
            f"WIDTH {len(pts)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(pts)}\nDATA ascii\n")
    with open(path, "w", encoding="ascii") as fh:
        fh.write(head)
        np.savetxt(fh, pts, fmt="%.17g")


# -- the distance path of splineopt.geometry.proximity.ProximityEngine ----------------------------------------------
def _coal_shape(eng: Any, e: int) -> Any:
    """The coal shape of element ``e``: its own, or the convex hull of a BVH mesh element's vertices."""
    cache = eng.__dict__.setdefault("_cloud_elem", {})
    g = cache.get(e)
    if g is None:
        g = eng.coal_element(e)
        if g is None:
            pts = np.asarray(eng.robot.elements[e].points, dtype=float).reshape(-1, 3)
            pts = pts[ConvexHull(pts).vertices]
            verts = coal.StdVec_Vec3s()
            for x in pts:
                verts.append(x)
            g = coal.Convex.convexHull(verts, False, None)
        cache[e] = g
    return g


def exact(eng: Any, e: int, p: int, cloud: PointCloud) -> tuple[float, bool, Any]:
    """Distance of element ``e`` to the cloud piece ``p`` at the engine's placement.

    Returns ``(d, True, CoalAnswer)`` for a separated pair (``d`` > 0, to the occupied voxels, see the
    module docstring) and ``(0.0, False, CoalAnswer)`` for a pair in collision (depth unknown).
    """
    H = eng._piece_pose[p]()
    M = eng._oMf[eng._frames[e]]
    try:
        r = coal.DistanceResult()
        d = coal.distance(cloud.octree, coal.Transform3s(H[:3, :3], H[:3, 3]), _coal_shape(eng, e),
                          coal.Transform3s(M), eng.coal_request, r)
        po = np.array(r.getNearestPoint1(), dtype=float)
        pr = np.array(r.getNearestPoint2(), dtype=float)
        n = np.array(r.normal, dtype=float)
    except Exception as exc:  # coal raises its own exception types: wrap, never leak
        raise CollisionBackendError(
            f"coal failed for link {eng.robot.elements[e].link!r} and point cloud "
            f"{eng.scene.names[eng.piece_obstacle[p]]!r}: {exc}") from exc
    eng.queries += 1
    eng.coal_queries += 1
    if not (math.isfinite(d) and np.all(np.isfinite(pr)) and np.all(np.isfinite(po))):
        raise CollisionBackendError(
            f"coal returned a non-finite distance ({d}) for link {eng.robot.elements[e].link!r} and point cloud "
            f"{eng.scene.names[eng.piece_obstacle[p]]!r}")
    v = pr - po
    nv = float(np.linalg.norm(v))
    if d > 0.0 and nv > 0.0:
        n = v / nv
    elif not np.all(np.isfinite(n)) or not np.linalg.norm(n) > 0.0:
        n = eng.element_centre[e] - eng.piece_centre[p]
    if d <= 0.0:
        return 0.0, False, CoalAnswer(0.0, pr, po, n)
    return float(d), True, CoalAnswer(float(d), pr, po, n)


#: :func:`certified_lower` refines voxel bounds while the smallest is more than this fraction of a voxel
#: below the reported distance, at most ``CERTIFY_REFINEMENTS`` voxels per call (each one coal query).
CERTIFY_SLACK = 0.05
CERTIFY_REFINEMENTS = 48


def certified_lower(eng: Any, e: int, p: int, d: float, res: Any, cloud: PointCloud) -> float:
    """A guaranteed lower bound [m] of the distance of element ``e`` to the voxels of cloud piece ``p``.

    Every voxel whose bounding-sphere bound is below ``d`` gets the larger of that bound and the
    separating-plane bound along the witness direction of ``res``.  While the smallest of these lies more
    than ``CERTIFY_SLACK`` voxels below ``d``, that voxel is measured on its own (coal, element against the
    voxel cube) and gets the plane bound along its own witness direction instead.  Returns the smallest
    voxel bound, and at most ``d``: every bound used is exact arithmetic on support functions, so the result
    is below the distance to every voxel whatever the accuracy of the GJK answers.
    """
    if d <= 0.0:
        return d
    H = eng._piece_pose[p]()
    R, t = H[:3, :3], H[:3, 3]
    ce = eng.element_centre[e]
    re = float(eng.element_radius[e])
    local = R.T @ (ce - t)
    idx = cloud.tree.query_ball_point(local, d + re + cloud.max_half * math.sqrt(3.0))
    if not idx:
        return d
    idx = np.asarray(idx, dtype=int)
    c = cloud.centres[idx]
    h = cloud.half[idx]
    bound = np.linalg.norm(c - local, axis=1) - re - math.sqrt(3.0) * h
    pr, po = res.nearest_points
    v = np.subtract(pr, po)
    nv = math.sqrt(float(v @ v))
    if nv > 0.0:
        bound = np.maximum(bound, _plane(eng, e, v / nv, R, t, c, h))
    bound = np.maximum(bound, _box_planes(eng, e, R, t, c, h))
    target = d - CERTIFY_SLACK * cloud.resolution
    M = coal.Transform3s(eng._oMf[eng._frames[e]])
    shape = _coal_shape(eng, e)
    for _ in range(CERTIFY_REFINEMENTS):
        k = int(np.argmin(bound))
        if bound[k] >= target:
            break
        bound[k] = max(bound[k], _voxel_bound(eng, e, shape, M, R, t, c[k], float(h[k])))
        if bound[k] < target:  # measured and still low: it is this close
            break
    return float(min(d, bound.min()))


def _plane(eng: Any, e: int, n: np.ndarray, R: np.ndarray, t: np.ndarray, c: np.ndarray, h: np.ndarray) -> Any:
    """Separating-plane bounds along the unit world direction ``n`` of element ``e`` against the voxel
    cubes of centres ``c`` (k, 3) and half edges ``h`` (k,) in the cloud frame ``(R, t)``."""
    nl = R.T @ n
    return eng.element_support_min(e, n) - (float(n @ t) + c @ nl + h * float(np.abs(nl).sum()))


def _box_planes(eng: Any, e: int, R: np.ndarray, t: np.ndarray, c: np.ndarray, h: np.ndarray) -> Any:
    """Per voxel, the separating-plane bound along the direction from its centre to the nearest point of the
    element's bounding box (in the element frame; the element is its vertex set plus inflation)."""
    Me = eng._oMf[eng._frames[e]]
    Re, te = np.asarray(Me.rotation), np.asarray(Me.translation)
    pts, infl = eng._elem_points[e]
    lo, hi = pts.min(axis=0) - infl, pts.max(axis=0) + infl
    cw = c @ R.T + t
    cl = (cw - te) @ Re
    m = (np.clip(cl, lo, hi) - cl) @ Re.T
    norm = np.linalg.norm(m, axis=1)
    ok = norm > 0.0
    out = np.full(len(c), -math.inf)
    if not np.any(ok):
        return out
    m = m[ok] / norm[ok, None]
    elem_min = (pts @ Re.T + te) @ m.T
    out[ok] = (elem_min.min(axis=0) - infl) - (np.einsum("ij,ij->i", m, cw[ok])
                                               + h[ok] * np.abs(m @ R).sum(axis=1))
    return out


def _voxel_bound(eng: Any, e: int, shape: Any, M: Any, R: np.ndarray, t: np.ndarray, c: np.ndarray,
                 h: float) -> float:
    """The plane bound of element ``e`` against one voxel cube along coal's witness direction of the pair."""
    try:
        r = coal.DistanceResult()
        d = coal.distance(shape, M, coal.Box(2 * h, 2 * h, 2 * h), coal.Transform3s(R, R @ c + t),
                          eng.coal_request, r)
    except Exception as exc:  # coal raises its own exception types: wrap, never leak
        raise CollisionBackendError(f"coal failed on a voxel of a point cloud: {exc}") from exc
    eng.queries += 1
    eng.coal_queries += 1
    v = np.array(r.getNearestPoint1(), dtype=float) - np.array(r.getNearestPoint2(), dtype=float)
    nv = float(np.linalg.norm(v))
    if not (d > 0.0 and math.isfinite(nv) and nv > 0.0):
        return -math.inf
    return float(_plane(eng, e, v / nv, R, t, c[None, :], np.array([h]))[0])


def refresh(eng: Any) -> None:
    """Update the engine's per-piece bounding spheres of clouds that got new points (:meth:`set_points`)."""
    for p, cloud in enumerate(eng._clouds):
        if cloud is None or eng._cloud_frames[p] == cloud.frame:
            continue
        pts = cloud.corners
        centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
        radius = float(np.linalg.norm(pts - centre, axis=1).max())
        eng._piece_local[p] = centre
        eng.piece_radius[p] = radius
        eng.radius_sum[:, p] = eng.element_radius + radius
        eng._piece_points[p] = (np.ascontiguousarray(pts), 0.0)
        eng._cloud_frames[p] = cloud.frame
