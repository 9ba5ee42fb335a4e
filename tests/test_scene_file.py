"""Tests of splineopt.geometry.scene_file: YAML / JSON scene files against the Python constructors."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest
import trimesh

import splineopt as so
from splineopt.errors import FileFormatError, InputError
from splineopt.geometry.elements import rpy_matrix
from splineopt.geometry.scene_file import ConstantVelocity, rpy_from_matrix

YAML = """\
obstacles:
  - name: table
    type: box
    size: [1.2, 0.8, 0.05]
    pose: {xyz: [0.5, 0.0, 0.2], rpy: [0.1, -0.2, 0.3]}
  - name: ball
    type: sphere
    radius: 0.08
    pose: {xyz: [0.4, 0.3, 0.6]}
    velocity: [0.0, -0.1, 0.05]
  - {name: post, type: cylinder, radius: 0.05, length: 0.6}
  - {name: pill, type: capsule, radius: 0.04, length: 0.3,
     pose: [[1, 0, 0, 0.1], [0, 1, 0, 0.2], [0, 0, 1, 0.3], [0, 0, 0, 1]]}
  - {name: part, type: mesh, file: meshes/part.stl, scale: 0.5}
  - {name: scan, type: points, file: scan.npy, resolution: 0.02}
"""


@pytest.fixture()
def scene_dir(tmp_path):
    (tmp_path / "meshes").mkdir()
    trimesh.creation.icosphere(radius=0.2).export(tmp_path / "meshes" / "part.stl")
    np.save(tmp_path / "scan.npy", np.random.default_rng(0).random((200, 3)))
    (tmp_path / "scene.yaml").write_text(YAML)
    return tmp_path


def test_load_yaml_matches_constructors(scene_dir):
    sc = so.io.load_scene(scene_dir / "scene.yaml")
    assert sc.names == ("table", "ball", "post", "pill", "part", "scan")
    H = np.eye(4)
    H[:3, :3] = rpy_matrix([0.1, -0.2, 0.3])
    H[:3, 3] = [0.5, 0.0, 0.2]
    np.testing.assert_allclose(sc.obstacles[0].pose(), H, atol=1e-15)
    # roll about x first: a fixed-axis rotation (the URDF convention), checked on a basis vector
    Rx = rpy_matrix([0.3, 0.0, 0.0])
    np.testing.assert_allclose(Rx @ [0, 1, 0], [0, np.cos(0.3), np.sin(0.3)], atol=1e-15)
    ball = sc.obstacles[1]
    assert ball.moving and ball.max_speed == pytest.approx(np.hypot(0.1, 0.05))
    np.testing.assert_allclose(ball.pose(2.0)[:3, 3], [0.4, 0.3 - 0.2, 0.6 + 0.1], atol=1e-15)
    np.testing.assert_allclose(sc.obstacles[3].pose()[:3, 3], [0.1, 0.2, 0.3])
    assert sc.obstacles[4].radius == pytest.approx(0.1, rel=1e-6)  # scaled by 0.5
    assert sc.obstacles[5].kind == "points"
    robot = so.models.robot("arm7")
    q = 0.5 * (robot.lower + robot.upper)
    ref = so.Scene([so.Obstacle.box([1.2, 0.8, 0.05], pose=H), so.Obstacle.cylinder(0.05, 0.6)])
    sub = so.Scene([sc.obstacles[0], sc.obstacles[2]])
    assert so.clearance(robot, sub, q) == so.clearance(robot, ref, q)


@pytest.mark.parametrize("suffix", [".yaml", ".json"])
def test_save_load_roundtrip(scene_dir, tmp_path, suffix):
    sc = so.io.load_scene(scene_dir / "scene.yaml")
    out = tmp_path / "out"
    out.mkdir()
    so.io.save_scene(out / f"again{suffix}", sc)
    back = so.io.load_scene(out / f"again{suffix}")
    assert back.names == sc.names
    for a, b in zip(sc.obstacles, back.obstacles):
        assert a.kind == b.kind and a.moving == b.moving
        np.testing.assert_allclose(b.pose(1.5), a.pose(1.5), atol=1e-14)
    robot = so.models.robot("arm7")
    q = 0.5 * (robot.lower + robot.upper)
    assert so.clearance(robot, back, q, t=0.7) == pytest.approx(so.clearance(robot, sc, q, t=0.7), abs=1e-12)
    if suffix == ".json":
        assert json.loads((out / "again.json").read_text())["obstacles"][1]["velocity"] == [0.0, -0.1, 0.05]


def test_rpy_roundtrip():
    rng = np.random.default_rng(483)
    for _ in range(200):
        rpy = rng.uniform([-np.pi, -np.pi / 2, -np.pi], [np.pi, np.pi / 2, np.pi])
        np.testing.assert_allclose(rpy_matrix(rpy_from_matrix(rpy_matrix(rpy))), rpy_matrix(rpy), atol=1e-12)


def test_moving_scene_pickles(scene_dir):
    sc = so.io.load_scene(scene_dir / "scene.yaml")
    back = pickle.loads(pickle.dumps(sc))
    np.testing.assert_allclose(back.obstacles[1].pose(3.0), sc.obstacles[1].pose(3.0))
    assert isinstance(back.obstacles[1]._pose_fn, ConstantVelocity)


@pytest.mark.parametrize("text, match", [
    ("obstacles:\n  - {name: a, type: box, size: [1, 1]}\n", r"obstacle 'a'.*key 'size'"),
    ("obstacles:\n  - {name: a, type: box, size: [1, 1, 1], colour: red}\n", r"obstacle 'a'.*unknown key.*colour"),
    ("obstacles:\n  - {name: a, type: cone}\n", r"obstacle 'a'.*key 'type'"),
    ("obstacles:\n  - {name: a, type: sphere, radius: -1}\n", r"obstacle 'a'.*key 'radius'"),
    ("obstacles:\n  - {name: a, type: sphere}\n", r"obstacle 'a'.*missing.*radius"),
    ("obstacles:\n  - {name: a, type: sphere, radius: 1, pose: {xyz: [0, 0, 0], q: 1}}\n", r"'a'.*key 'pose'"),
    ("obstacles:\n  - {name: a, type: sphere, radius: 1, pose: [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], "
     "[0, 0, 0, 1]]}\n", r"'a'.*key 'pose'.*orthonormal"),
    ("obstacles:\n  - {name: a, type: sphere, radius: 1, velocity: [0, .nan, 0]}\n", r"'a'.*key 'velocity'"),
    ("obstacles:\n  - {name: a, type: mesh, file: nothere.stl}\n", r"'a'.*key 'file'.*nothere"),
    ("obstacles:\n  - {name: a, type: sphere, radius: 1}\n  - {name: a, type: sphere, radius: 2}\n", "twice"),
    ("obstacle: []\n", "top-level"),
    ("obstacles: [\n", "not valid YAML"),
])
def test_bad_files(tmp_path, text, match):
    (tmp_path / "s.yaml").write_text(text)
    with pytest.raises(FileFormatError, match=match):
        so.io.load_scene(tmp_path / "s.yaml")
    assert issubclass(FileFormatError, ValueError)


def test_unsupported_suffix(tmp_path):
    (tmp_path / "s.txt").write_text("")
    with pytest.raises(FileFormatError, match="yaml"):
        so.io.load_scene(tmp_path / "s.txt")


def test_only_translations_at_constant_velocity_are_written(tmp_path):
    """A ConstantVelocity translation (any t0) is written as its pose at t = 0 and its velocity and read back
    with the same poses; a turning one, or another pose function, is refused."""
    H = np.eye(4)
    H[:3, 3] = [0.3, 0.1, 0.5]
    moving = so.Obstacle.sphere(0.1, name="ball", pose=ConstantVelocity(H, [0.0, -0.1, 0.2], t0=2.0))
    path = tmp_path / "moving.yaml"
    so.io.save_scene(path, so.Scene([moving]))
    back = so.io.load_scene(path).obstacles[0]
    for t in (0.0, 2.0, 7.5):
        np.testing.assert_allclose(back.pose(t), moving.pose(t), atol=1e-14)
    assert back.max_speed == pytest.approx(moving.max_speed)
    turning = so.Obstacle.sphere(0.1, name="spin", pose=ConstantVelocity(H, [0.1, 0, 0], angular_velocity=[0, 0, 1]))
    with pytest.raises(InputError, match="spin"):
        so.io.save_scene(tmp_path / "t.yaml", so.Scene([turning]))
    other = so.Obstacle.sphere(0.1, name="fn", pose=lambda t: H, max_speed=0.0)
    with pytest.raises(InputError, match="fn"):
        so.io.save_scene(tmp_path / "f.yaml", so.Scene([other]))
