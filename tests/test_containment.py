"""Tests of splineopt.containment (winding numbers, connected components) and of its use by the distance
engine: a body inside a closed BVH mesh is in collision, a body outside is not."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

import splineopt as so
from splineopt.geometry.containment import MeshSolid, component_points, winding_numbers

RNG_SEED = 483


def l_prism() -> trimesh.Trimesh:
    """A closed, non-convex L-shaped prism (footprint 3 m x 3 m, 1 m high, centred at z = 0)."""
    v = np.array([(-1, -0.5), (2, -0.5), (2, 0.5), (0, 0.5), (0, 2.5), (-1, 2.5), (-1, 0.5)], float)
    f = np.array([(0, 1, 2), (0, 2, 3), (0, 3, 6), (6, 3, 4), (6, 4, 5)])
    m = trimesh.creation.extrude_triangulation(v, f, 1.0)
    m.apply_translation([0.0, 0.0, -0.5])
    return m


def test_l_prism_is_a_closed_non_convex_solid():
    m = l_prism()
    assert m.is_watertight and not m.is_convex
    assert m.volume == pytest.approx(5.0)


def test_winding_numbers_match_trimesh_point_in_mesh():
    """Oracle: trimesh's ray-cast contains() on random points (none within 1 mm of the surface)."""
    rng = np.random.default_rng(RNG_SEED)
    m = l_prism()
    pts = rng.uniform([-1.5, -1.0, -0.8], [2.5, 3.0, 0.8], (400, 3))
    far = np.abs(trimesh.proximity.signed_distance(m, pts)) > 1e-3
    pts = pts[far]
    w = winding_numbers(pts, m.triangles)
    inside = m.contains(pts)
    assert inside.any() and (~inside).any()
    np.testing.assert_array_equal(np.abs(w) >= 0.5, inside)
    np.testing.assert_allclose(np.abs(w[inside]), 1.0, atol=1e-9)
    np.testing.assert_allclose(w[~inside], 0.0, atol=1e-9)
    solid = MeshSolid(m.vertices, m.faces)
    assert [solid.contains(p) for p in pts[:50]] == inside[:50].tolist()


def test_open_sheet_has_no_inside():
    sheet = trimesh.creation.box([1.0, 1.0, 1.0])
    top = sheet.faces[sheet.face_normals[:, 2] > 0.5]  # only the top face: an open square sheet
    w = winding_numbers(np.array([[0.0, 0.0, 0.4], [0.0, 0.0, -0.4], [0.2, 0.1, 0.0]]), sheet.vertices[top])
    assert np.all(np.abs(w) < 0.5)


def test_one_representative_per_connected_component():
    a = trimesh.creation.box([1.0, 1.0, 1.0])
    b = trimesh.creation.icosphere(subdivisions=1, radius=0.3)
    b.apply_translation([3.0, 0.0, 0.0])
    both = trimesh.util.concatenate([a, b])
    reps = component_points(both.vertices, both.faces)
    assert reps.shape == (2, 3)
    assert sum(np.abs(r).max() <= 0.5 for r in reps) == 1  # one in each component
    assert sum(np.linalg.norm(r - [3.0, 0.0, 0.0]) <= 0.3 + 1e-9 for r in reps) == 1


def test_robot_inside_closed_mesh_is_in_collision_and_outside_is_clear():
    robot = so.models.robot("planar4")
    q = np.zeros(robot.dof)
    inside = so.Scene([so.Obstacle.from_trimesh(l_prism(), decompose="none", name="L")])
    d = so.distances(robot, inside, q)
    assert all(p.distance == 0.0 and not p.depth_known for p in d)  # every link inside the solid
    H = np.eye(4)
    H[:3, 3] = [0.0, 0.0, 3.0]
    outside = so.Scene([so.Obstacle.from_trimesh(l_prism(), decompose="none", name="L", pose=H)])
    assert so.clearance(robot, outside, q) == pytest.approx(3.0 - 0.5 - 0.03, abs=1e-9)


def test_mesh_inside_a_robot_mesh_link_is_in_collision(tmp_path):
    """The other nesting: a small box obstacle inside a link kept as a closed BVH mesh."""
    mesh = trimesh.creation.box([0.4, 0.2, 0.2])
    mesh.export(tmp_path / "link.stl")
    (tmp_path / "r.urdf").write_text(
        '<robot name="r"><link name="base"/><joint name="j" type="revolute"><parent link="base"/>'
        '<child link="l"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" effort="1"/></joint>'
        '<link name="l"><collision><geometry><mesh filename="link.stl"/></geometry></collision></link></robot>')
    robot = so.Robot.from_urdf(tmp_path / "r.urdf", collision="mesh")
    small = so.Scene([so.Obstacle.box([0.02, 0.02, 0.02], name="crumb")])
    assert so.clearance(robot, small, [0.0]) == 0.0
    H = np.eye(4)
    H[:3, 3] = [0.0, 0.5, 0.0]
    away = so.Scene([so.Obstacle.box([0.02, 0.02, 0.02], pose=H, name="crumb")])
    assert so.clearance(robot, away, [0.0]) == pytest.approx(0.5 - 0.1 - 0.01, abs=1e-6)
