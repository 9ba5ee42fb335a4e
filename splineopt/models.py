"""Bundled robots and obstacles.

``robot("planar4")``
    a planar redundant arm, 4 revolute joints about z, box links of 0.45 / 0.40 / 0.35 / 0.30 m.
``robot("arm7")``
    a 7-joint arm written from the Franka Emika Panda's published modified-DH parameters and joint
    position / velocity limits, with one convex capsule-like mesh per link (an approximation of the real
    links; see ``models/_generate.py``).

Each bundled robot ships an SRDF next to its URDF (``planar4.srdf``, ``arm7.srdf``) with its allowed-collision
list (adjacent links only: no pair of either robot is in collision in every configuration), a group "arm"
and a group state "home"; :func:`robot` loads it, so a self conflict on a bundled robot is a real overlap
of its collision geometry.
``obstacle("box")``
    a 1 m cube (12-face STL), ``obstacle("torus")``: a non-convex torus mesh (1000-face OBJ, major
    radius 0.3 m, minor radius 0.08 m).

The files live in the package ``splineopt._models_data`` (the repository's ``models/`` folder).
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ModelError
from .geometry.obstacles import Obstacle
from .geometry.robot import Robot

__all__ = ["robot", "obstacle", "available", "path"]

_ROBOTS = {"planar4": "planar4.urdf", "arm7": "arm7.urdf"}
_SRDFS = {"planar4": "planar4.srdf", "arm7": "arm7.srdf"}
_OBSTACLES = {"box": "meshes/box.stl", "torus": "meshes/torus.obj"}


def path(relative: str) -> Path:
    """Absolute path of a bundled model file, e.g. ``path("arm7.urdf")``."""
    # a source checkout (../models beside this package, with its generator) wins, so that the data always
    # matches the code that runs, also from a second checkout of an editable install
    root = Path(__file__).resolve().parent.parent / "models"
    if not (root / "_generate.py").is_file():
        try:
            root = Path(str(importlib.resources.files("splineopt._models_data")))
        except ModuleNotFoundError as exc:
            raise ModelError("relative: the bundled model data (splineopt._models_data) is not installed") from exc
    p = root / relative
    if not p.is_file():
        raise ModelError(f"relative: no bundled model file {relative!r} (looked for {p})")
    return p


def available() -> dict[str, tuple[str, ...]]:
    """Names of the bundled models: ``{"robots": (...), "obstacles": (...)}``."""
    return {"robots": tuple(_ROBOTS), "obstacles": tuple(_OBSTACLES)}


def robot(name: str, *, collision: str = "convex") -> Robot:
    """Load a bundled robot with its SRDF (see the module docstring); ``collision`` as in
    :meth:`Robot.from_urdf`."""
    if name not in _ROBOTS:
        raise ModelError(f"name must be one of the bundled robots {tuple(_ROBOTS)}, got {name!r}")
    return Robot.from_urdf(path(_ROBOTS[name]), collision=collision, srdf=path(_SRDFS[name]))


def obstacle(
    name: str,
    *,
    pose: Any = None,
    scale: float = 1.0,
    obstacle_name: str | None = None,
    **kwargs: Any,
) -> Obstacle:
    """Load a bundled obstacle mesh (see the module docstring); arguments as in :meth:`Obstacle.from_file`."""
    if name not in _OBSTACLES:
        raise ModelError(f"name must be one of the bundled obstacles {tuple(_OBSTACLES)}, got {name!r}")
    return Obstacle.from_file(
        path(_OBSTACLES[name]), pose=np.eye(4) if pose is None else pose, scale=scale,
        name=obstacle_name or name, **kwargs
    )
