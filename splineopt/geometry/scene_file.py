"""Scene files: obstacles described in YAML or JSON (:func:`load_scene`, :func:`save_scene`).

The format (YAML shown; JSON is the same structure)::

    obstacles:
      - name: table
        type: box
        size: [1.2, 0.8, 0.05]              # edge lengths [m]
        pose: {xyz: [0.5, 0.0, 0.2], rpy: [0.0, 0.0, 0.3]}
      - name: ball
        type: sphere
        radius: 0.08                        # [m]
        pose: {xyz: [0.4, 0.3, 0.6]}
        velocity: [0.0, -0.1, 0.0]          # constant [m/s]: moving obstacle
      - {name: post, type: cylinder, radius: 0.05, length: 0.6}      # also: capsule (radius, length)
      - {name: part, type: mesh, file: meshes/part.stl, scale: 0.001}
      - {name: scan, type: points, file: scan.pcd, resolution: 0.01}  # .pcd / .ply / .npy

Keys of an obstacle: ``name`` (required, unique), ``type`` (required), the type's own keys, ``pose``
(optional, default identity) and ``velocity`` (optional).  ``pose`` is either ``{xyz: [x, y, z], rpy: [roll,
pitch, yaw]}`` (metres; radians, fixed-axis roll-pitch-yaw as in URDF: ``Rz(yaw) Ry(pitch) Rx(roll)``; either
part may be left out) or a 4x4 homogeneous matrix as a list of four rows.  A moving obstacle's ``pose`` is
its pose at ``t = 0`` and it translates with ``velocity`` [m/s]
(:class:`~splineopt.geometry.motion.ConstantVelocity`).  Relative
``file`` paths are resolved against the folder of the scene file.  Unknown keys and bad values raise
:class:`splineopt.FileFormatError` naming the file, the obstacle and the key.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FileFormatError, InputError, SplineoptError
from .elements import rpy_matrix
from .motion import ConstantVelocity
from .obstacles import Obstacle, Scene, check_pose

__all__ = ["load_scene", "save_scene", "scene_from_dict", "scene_to_dict", "ConstantVelocity"]

#: the keys every obstacle may carry, and those of each type (required, optional)
_COMMON = {"name", "type", "pose", "velocity"}
_TYPES: dict[str, tuple[set, set]] = {
    "box": ({"size"}, set()),
    "sphere": ({"radius"}, set()),
    "cylinder": ({"radius", "length"}, set()),
    "capsule": ({"radius", "length"}, set()),
    "mesh": ({"file"}, {"scale", "decompose"}),
    "points": ({"file", "resolution"}, {"scale"}),
}


# -- reading ----------------------------------------------------------------------------------------------
def load_scene(path: str | os.PathLike) -> Scene:
    """Read a scene file (``.yaml`` / ``.yml`` or ``.json``, see the module docstring).

    Raises
    ------
    FileFormatError
        The file is not a scene file, or an obstacle has an unknown key or a bad value (the message names the
        file, the obstacle and the key); also for a referenced mesh or point file that cannot be used.
    OSError
        The file cannot be read.
    """
    where = os.fspath(path)
    suffix = os.path.splitext(where)[1].lower()
    with open(where, encoding="utf-8") as fh:
        text = fh.read()
    if suffix in (".yaml", ".yml"):
        import yaml

        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise FileFormatError(f"{where}: not valid YAML ({exc})") from exc
    elif suffix == ".json":
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise FileFormatError(f"{where}: not valid JSON ({exc})") from exc
    else:
        raise FileFormatError(f"{where}: a scene file must end in .yaml, .yml or .json, got {suffix!r}")
    return scene_from_dict(data, base=Path(where).parent, where=where)


def scene_from_dict(data: Any, *, base: str | os.PathLike = ".", where: str = "scene") -> Scene:
    """The :class:`Scene` of a parsed scene file ``data`` (relative files resolved against ``base``)."""
    if not isinstance(data, dict):
        raise FileFormatError(f"{where}: expected a mapping with the key 'obstacles', got {type(data).__name__}")
    extra = set(data) - {"obstacles"}
    if extra:
        raise FileFormatError(f"{where}: unknown top-level key(s) {sorted(extra)} (only 'obstacles')")
    items = data.get("obstacles")
    if not isinstance(items, list):
        raise FileFormatError(f"{where}: 'obstacles' must be a list, got {type(items).__name__}")
    obstacles, names = [], set()
    for i, item in enumerate(items):
        ob = _obstacle(item, i, Path(base), where)
        if ob.name in names:
            raise FileFormatError(f"{where}: obstacles[{i}] {ob.name!r}: key 'name': the name is used twice")
        names.add(ob.name)
        obstacles.append(ob)
    return Scene(obstacles)


def _obstacle(item: Any, i: int, base: Path, where: str) -> Obstacle:
    if not isinstance(item, dict):
        raise FileFormatError(f"{where}: obstacles[{i}] must be a mapping, got {type(item).__name__}")
    name = item.get("name")
    if not isinstance(name, str) or not name:
        raise FileFormatError(f"{where}: obstacles[{i}]: key 'name': a non-empty string is required, got {name!r}")
    loc = f"{where}: obstacle {name!r}"
    kind = item.get("type")
    if kind not in _TYPES:
        raise FileFormatError(f"{loc}: key 'type': must be one of {sorted(_TYPES)}, got {kind!r}")
    required, optional = _TYPES[kind]
    unknown = set(item) - _COMMON - required - optional
    if unknown:
        raise FileFormatError(f"{loc}: unknown key(s) {sorted(unknown)} for type {kind!r} (allowed: "
                              f"{sorted(_COMMON | required | optional)})")
    missing = required - set(item)
    if missing:
        raise FileFormatError(f"{loc}: missing key(s) {sorted(missing)} for type {kind!r}")
    H = _pose(item.get("pose"), loc)
    motion: dict[str, Any] = {}
    if "velocity" in item:
        v = _vector(item["velocity"], 3, f"{loc}: key 'velocity'")
        pose: Any = ConstantVelocity(H, v)  # its speed is the obstacle's max_speed
    else:
        pose = H

    def num(key: str, positive: bool = True) -> float:
        x = item[key]
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or (positive and x <= 0):
            raise FileFormatError(f"{loc}: key {key!r}: a positive finite number is required, got {x!r}")
        return float(x)

    try:
        if kind == "box":
            return Obstacle.box(_vector(item["size"], 3, f"{loc}: key 'size'"), pose=pose, name=name, **motion)
        if kind == "sphere":
            return Obstacle.sphere(num("radius"), pose=pose, name=name, **motion)
        if kind in ("cylinder", "capsule"):
            return getattr(Obstacle, kind)(num("radius"), num("length"), pose=pose, name=name, **motion)
        file = item["file"]
        if not isinstance(file, str) or not file:
            raise FileFormatError(f"{loc}: key 'file': a path is required, got {file!r}")
        p = Path(file) if Path(file).is_absolute() else base / file
        if not p.is_file():
            raise FileFormatError(f"{loc}: key 'file': no such file {str(p)!r}")
        scale = num("scale") if "scale" in item else 1.0
        if kind == "mesh":
            return Obstacle.from_file(p, pose=pose, scale=scale, name=name,
                                      decompose=item.get("decompose", "auto"), **motion)
        return Obstacle.from_file(p, pose=pose, scale=scale, name=name, resolution=num("resolution"), **motion)
    except FileFormatError:
        raise
    except SplineoptError as exc:
        raise FileFormatError(f"{loc}: {exc}") from exc


def _vector(x: Any, n: int, loc: str) -> np.ndarray:
    if not (isinstance(x, list) and len(x) == n and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in x)):
        raise FileFormatError(f"{loc}: a list of {n} finite numbers is required, got {x!r}")
    return np.array(x, dtype=float)


def _pose(x: Any, loc: str) -> np.ndarray:
    if x is None:
        return np.eye(4)
    if isinstance(x, dict):
        unknown = set(x) - {"xyz", "rpy"}
        if unknown:
            raise FileFormatError(f"{loc}: key 'pose': unknown key(s) {sorted(unknown)} (xyz [m], rpy [rad])")
        H = np.eye(4)
        if "xyz" in x:
            H[:3, 3] = _vector(x["xyz"], 3, f"{loc}: key 'pose.xyz'")
        if "rpy" in x:
            H[:3, :3] = rpy_matrix(_vector(x["rpy"], 3, f"{loc}: key 'pose.rpy'"))
        return H
    if isinstance(x, list) and len(x) == 4 and all(isinstance(r, list) for r in x):
        rows = [_vector(r, 4, f"{loc}: key 'pose' (row {k})") for k, r in enumerate(x)]
        try:
            return check_pose("pose", np.array(rows))
        except SplineoptError as exc:
            raise FileFormatError(f"{loc}: key 'pose': {exc}") from exc
    raise FileFormatError(f"{loc}: key 'pose': expected {{xyz: [..], rpy: [..]}} or a 4x4 matrix, got {x!r}")


# -- writing ----------------------------------------------------------------------------------------------
def rpy_from_matrix(R: np.ndarray) -> list[float]:
    """URDF roll-pitch-yaw [rad] of a rotation matrix (the inverse of
    :func:`~splineopt.geometry.elements.rpy_matrix`)."""
    pitch = math.atan2(-R[2, 0], math.hypot(R[0, 0], R[1, 0]))
    if math.hypot(R[0, 0], R[1, 0]) > 1e-12:
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: yaw and roll share one axis; put it all in yaw
        roll = 0.0
        yaw = math.atan2(-R[0, 1], R[1, 1])
    return [roll, pitch, yaw]


def scene_to_dict(scene: Scene, *, files: str | os.PathLike | None = None) -> dict:
    """The scene-file structure of ``scene``.

    Meshes and point clouds are written as files (``<name>.stl`` / ``<name>.npy``) into the folder
    ``files``, referred to by their base name (so they resolve next to the scene file); without ``files``
    such obstacles are an error.

    Raises
    ------
    InputError
        An obstacle that the format cannot describe: moving by another pose function than a
        :class:`~splineopt.geometry.motion.ConstantVelocity` translation, or made without an Obstacle
        constructor, or a mesh / cloud without ``files``.
    """
    if not isinstance(scene, Scene):
        raise InputError(f"scene must be a splineopt.Scene, got {type(scene).__name__}")
    out = []
    for name, ob in zip(scene.names, scene.obstacles):
        recipe = ob._recipe
        if recipe is None:
            raise InputError(f"scene: obstacle {name!r} was not made by an Obstacle constructor")
        constructor, args, kwargs = recipe
        d: dict[str, Any] = {"name": name}
        if constructor == "box":
            d.update(type="box", size=[float(v) for v in args[0]])
        elif constructor == "sphere":
            d.update(type="sphere", radius=float(args[0]))
        elif constructor in ("cylinder", "capsule"):
            d.update(type=constructor, radius=float(args[0]), length=float(args[1]))
        elif files is None:
            raise InputError(f"scene: obstacle {name!r} ({constructor}) needs files= to write its data")
        elif constructor == "from_trimesh":
            args[0].export(Path(files) / f"{name}.stl")
            d.update(type="mesh", file=f"{name}.stl", decompose=kwargs.get("decompose", "auto"))
        else:
            np.save(Path(files) / f"{name}.npy", ob.cloud.points)
            d.update(type="points", file=f"{name}.npy", resolution=float(kwargs["resolution"]))
        if ob.moving:
            fn = ob._pose_fn
            if not isinstance(fn, ConstantVelocity) or fn.angular_speed > 0.0:
                raise InputError(f"scene: obstacle {name!r} moves by a pose function the scene format cannot "
                                 "describe (only a translation at constant velocity, "
                                 "splineopt.ConstantVelocity without angular velocity)")
            H, d["velocity"] = fn(0.0), fn.velocity.tolist()
        else:
            H = ob.pose()
        d["pose"] = {"xyz": H[:3, 3].tolist(), "rpy": rpy_from_matrix(H[:3, :3])}
        out.append(d)
    return {"obstacles": out}


def save_scene(path: str | os.PathLike, scene: Scene) -> None:
    """Write ``scene`` as a scene file (``.yaml`` / ``.yml`` or ``.json`` by the suffix).

    Meshes and point clouds go into files next to it (see :func:`scene_to_dict`).  Poses are written as
    ``xyz`` + ``rpy``: reading the file back gives the same poses to about 1e-15.
    """
    where = os.fspath(path)
    suffix = os.path.splitext(where)[1].lower()
    if suffix not in (".yaml", ".yml", ".json"):
        raise InputError(f"path {where!r} must end in .yaml, .yml or .json, got {suffix!r}")
    data = scene_to_dict(scene, files=Path(where).parent)
    with open(where, "w", encoding="utf-8") as fh:
        if suffix == ".json":
            json.dump(data, fh, indent=2, allow_nan=False)
        else:
            import yaml

            yaml.safe_dump(data, fh, sort_keys=False, default_flow_style=None)
