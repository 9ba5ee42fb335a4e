"""Tests of splineopt.obstacles: constructors, poses, meshes, decomposition status, Scene."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import trimesh

import splineopt.models as models
from splineopt.errors import InputError, MethodError, ModelError, NonFiniteError, ShapeError
from splineopt.geometry.obstacles import Obstacle, Scene, check_pose

HAS_COACD = importlib.util.find_spec("coacd") is not None


def pose_at(xyz, rpy=(0.0, 0.0, 0.0)):
    from splineopt.geometry.elements import rpy_matrix

    H = np.eye(4)
    H[:3, :3] = rpy_matrix(rpy)
    H[:3, 3] = xyz
    return H


def test_primitives_radius_and_kind():
    b = Obstacle.box([0.2, 0.4, 0.6], pose=pose_at([1, 2, 3], [0.1, 0.2, 0.3]))
    assert b.kind == "primitive" and b.depth_known and not b.moving
    np.testing.assert_allclose(b.radius, np.linalg.norm([0.1, 0.2, 0.3]))
    assert Obstacle.sphere(0.3).radius == pytest.approx(0.3)
    assert Obstacle.cylinder(0.1, 1.0).radius >= np.hypot(0.1, 0.5) - 1e-12
    assert Obstacle.capsule(0.1, 1.0).radius == pytest.approx(0.6)
    np.testing.assert_allclose(b.pose(), pose_at([1, 2, 3], [0.1, 0.2, 0.3]))


def test_bundled_meshes():
    box = models.obstacle("box")
    assert box.kind == "convex" and box.depth_known
    torus = models.obstacle("torus", decompose="none")
    assert torus.kind == "mesh" and not torus.depth_known
    mesh = trimesh.load(str(models.path("meshes/torus.obj")), force="mesh")
    assert len(mesh.faces) == 1000 and not mesh.is_convex


@pytest.mark.skipif(HAS_COACD, reason="coacd is installed; the BVH fallback is not taken")
def test_auto_decomposition_falls_back_to_bvh_without_coacd():
    torus = models.obstacle("torus")
    assert torus.kind == "mesh" and not torus.depth_known
    with pytest.raises(ModelError, match="coacd"):
        models.obstacle("torus", decompose="coacd")


@pytest.mark.skipif(not HAS_COACD, reason="coacd is not installed")
def test_coacd_decomposition():  # pragma: no cover - depends on the optional package
    torus = models.obstacle("torus", decompose="coacd")
    assert torus.kind == "decomposed" and torus.depth_known and len(torus.pieces) > 1


def test_from_file_scale_and_missing(tmp_path):
    big = Obstacle.from_file(models.path("meshes/box.stl"), scale=2.0)
    assert big.radius == pytest.approx(np.sqrt(3.0))
    with pytest.raises(ModelError, match="mesh file not found"):
        Obstacle.from_file(tmp_path / "none.stl")
    (tmp_path / "empty.obj").write_text("v 0 0 0\n")
    with pytest.raises(ModelError, match="no faces|triangle mesh"):
        Obstacle.from_file(tmp_path / "empty.obj")


def test_bad_poses():
    with pytest.raises(ShapeError, match=r"\(4, 4\)"):
        Obstacle.sphere(0.1, pose=np.eye(3))
    H = np.eye(4)
    H[0, 3] = np.nan
    with pytest.raises(NonFiniteError, match="finite"):
        Obstacle.sphere(0.1, pose=H)
    H = np.eye(4)
    H[0, 0] = 1.1
    with pytest.raises(ModelError, match="orthonormal"):
        Obstacle.sphere(0.1, pose=H)
    H = np.diag([1.0, 1.0, -1.0, 1.0])  # a reflection
    with pytest.raises(ModelError, match="determinant"):
        check_pose("pose", H)
    H = np.eye(4)
    H[3, 0] = 1.0
    with pytest.raises(ModelError, match="last row"):
        check_pose("pose", H)


def test_moving_obstacle_needs_speed_and_checks_pose():
    with pytest.raises(InputError, match="max_speed"):
        Obstacle.sphere(0.1, pose=lambda t: pose_at([t, 0, 0]))
    o = Obstacle.sphere(0.1, pose=lambda t: pose_at([t, 0, 0]), max_speed=1.0, max_angular_speed=2.0)
    assert o.moving and o.speed_bound == pytest.approx(1.0 + 2.0 * 0.1)
    np.testing.assert_allclose(o.pose(0.5)[:3, 3], [0.5, 0, 0])
    bad = Obstacle.sphere(0.1, pose=lambda t: pose_at([np.nan if t > 1 else 0, 0, 0]), max_speed=1.0)
    with pytest.raises(NonFiniteError):
        bad.pose(2.0)


def test_bad_sizes_and_options():
    with pytest.raises(ShapeError, match="size"):
        Obstacle.box([1, 1])
    with pytest.raises(Exception, match="radius"):
        Obstacle.sphere(-1.0)
    with pytest.raises(MethodError, match="decompose"):
        Obstacle.from_trimesh(trimesh.creation.box(), decompose="vhacd")


def test_scene_names_and_broadphase():
    obs = [Obstacle.sphere(0.1, pose=pose_at([i, 0, 0]), name="s") for i in range(3)]
    sc = Scene(obs)
    assert sc.names == ("s0", "s1", "s2") and len(sc) == 3
    assert sc.manager.size() == 3
    with pytest.raises(InputError, match=r"obstacles\[1\]"):
        Scene([obs[0], "not an obstacle"])


def test_set_pose_moves_a_static_obstacle_like_a_fresh_scene():
    import splineopt as so

    robot = so.models.robot("arm7")
    q = 0.5 * (robot.lower + robot.upper)
    H = np.eye(4)
    H[:3, 3] = [0.5, 0.1, 0.4]
    scene = so.Scene([so.Obstacle.box([0.2, 0.2, 0.2], pose=H, name="box")])
    so.clearance(robot, scene, q)  # builds and caches the distance engine of this scene
    for shift in ([0.05, 0.03, -0.02], [0.3, -0.2, 0.1]):
        H2 = H.copy()
        H2[:3, 3] += shift
        scene.set_pose("box", H2)
        fresh = so.Scene([so.Obstacle.box([0.2, 0.2, 0.2], pose=H2, name="box")])
        assert so.clearance(robot, scene, q) == so.clearance(robot, fresh, q)
    with pytest.raises(so.InputError, match="name"):
        scene.set_pose("nope", H)
    moving = so.Scene([so.Obstacle.sphere(0.1, pose=lambda t: H, max_speed=0.0, name="ball")])
    with pytest.raises(so.InputError, match="moves"):
        moving.set_pose("ball", H)
