"""Reading robot models: URDF (collision elements, limits, mimic joints, ``package://`` paths), SRDF
selections of planned and locked joints, pinocchio geometry models.

Every function here returns plain parts -- a pinocchio model, :class:`CollisionElement` s, limits by joint
name -- that :class:`splineopt.geometry.robot.Robot` assembles; nothing here knows the Robot type.
"""

from __future__ import annotations

import logging
import os
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import pinocchio as pin
import trimesh

from ..errors import DomainError, InputError, ModelError
from .elements import (
    CollisionElement,
    check_mesh,
    load_mesh,
    rpy_matrix,
    shape_element,
)
from .srdf import Srdf, read_srdf, state_value, xml_root

__all__ = ["urdf_parts", "pinocchio_parts", "mjcf_parts"]

logger = logging.getLogger(__name__)


#: Pinocchio stores "no limit" as the largest double; magnitudes above this are read as unbounded.
_PIN_NO_LIMIT = 1e300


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


def body_pairs(model: Any, elements: Sequence[CollisionElement]) -> tuple[frozenset, frozenset]:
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


def _env_package_dirs() -> list[Path]:
    """Package search folders from ``ROS_PACKAGE_PATH`` (entries as they are) and ``AMENT_PREFIX_PATH``
    (``PREFIX/share``)."""
    dirs = [Path(d) for d in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if d]
    dirs += [Path(d) / "share" for d in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if d]
    return dirs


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


def urdf_parts(path: str | os.PathLike, *, collision: str, package_dirs: Sequence[str | os.PathLike] | None,
               srdf: str | os.PathLike | None, joints: Any, locked: Mapping[str, float] | None) -> dict[str, Any]:
    """The parts of :meth:`Robot.from_urdf` (see it for the arguments and the errors)."""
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
    return dict(model=model, elements=elements, limits=limits, name=root.get("name", p.stem), collision=collision,
                srdf=srdf_data, locked=values)


def pinocchio_parts(full: Any, geom: Any, *, collision: str, srdf: Any, joints: Any, locked: Any, name: str,
                    ) -> dict[str, Any]:
    """The parts of :meth:`Robot.from_pinocchio` from models it may change (copies, or models built here)."""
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
    return dict(model=model, elements=elements, limits=limits, name=name, collision=collision, srdf=srdf_data,
                locked=values)


def mjcf_parts(path: str | os.PathLike, *, collision: str, joints: Any, locked: Mapping[str, float] | None,
               ) -> dict[str, Any]:
    """The parts of :meth:`Robot.from_mjcf` (see it for the arguments and the errors)."""
    p = Path(path)
    root = xml_root(p, "path", "MJCF", "mujoco")
    try:
        model = pin.buildModelFromMJCF(str(p))
        geom = pin.buildGeomFromMJCF(model, str(p), pin.COLLISION)
    except (ValueError, RuntimeError) as exc:
        raise ModelError(f"path: pinocchio could not parse the MJCF file {p} ({exc})") from exc
    return pinocchio_parts(model, geom, collision=collision, srdf=None, joints=joints, locked=locked,
                           name=root.get("model", p.stem))


def limit_arrays(model: Any, limits: Mapping[str, tuple[float, float, float]],
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lower, upper [rad] / [m] and velocity [rad/s] / [m/s] limits (dof,) of ``model``'s joints from the
    limits by joint name (``-inf`` / ``inf`` / NaN where none)."""
    dof = int(model.nv)
    lower, upper, vel = np.full(dof, -np.inf), np.full(dof, np.inf), np.full(dof, np.nan)
    for i in range(1, model.njoints):
        j = model.joints[i]
        if j.nv == 1:
            lower[j.idx_v], upper[j.idx_v], vel[j.idx_v] = limits[model.names[i]]
    return lower, upper, vel

