"""Robot and Scene pickle by their description: the rebuilt objects give the same distances."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
import trimesh

import splineopt as so


def test_robot_and_scene_roundtrip():
    robot = so.models.robot("arm7")
    scene = so.Scene([so.Obstacle.box([0.2, 0.3, 0.4]), so.Obstacle.capsule(0.05, 0.3, name="c"),
                      so.Obstacle.from_trimesh(trimesh.creation.icosphere(radius=0.1), name="m")])
    H = np.eye(4)
    H[:3, 3] = [0.4, 0.2, 0.5]
    scene.set_pose("box", H)
    r2, s2 = pickle.loads(pickle.dumps((robot, scene)))
    assert r2.joint_names == robot.joint_names and r2.allowed_pairs == robot.allowed_pairs
    assert s2.versions() == scene.versions() and s2.names == scene.names
    rng = np.random.default_rng(483)
    for q in rng.uniform(robot.lower, robot.upper, (20, robot.dof)):
        assert so.clearance(r2, s2, q) == so.clearance(robot, scene, q)


def test_unpicklable_is_reported():
    ob = so.Obstacle(so.Obstacle.box([1, 1, 1]).pieces, [np.zeros((1, 3))], [0.5], kind="primitive",
                     depth_known=True)
    with pytest.raises(pickle.PicklingError, match="constructor"):
        pickle.dumps(ob)
    moving = so.Obstacle.sphere(0.1, pose=lambda t: np.eye(4), max_speed=0.0)
    with pytest.raises((pickle.PicklingError, AttributeError, TypeError)):
        pickle.dumps(moving)
