"""Tests of splineopt.robot and splineopt.models: loading, kinematics, speed radii, bad input."""

from __future__ import annotations

import numpy as np
import pytest
from _oracles import erd_share

import splineopt.models as models
from splineopt.errors import DomainError, MethodError, ModelError, NonFiniteError, ShapeError
from splineopt.geometry.elements import fit_capsule
from splineopt.geometry.robot import Robot

RNG_SEED = 483




ERD = erd_share()
needs_erd = pytest.mark.skipif(ERD is None, reason="example-robot-data is not installed")


def random_q(robot, rng):
    lo = np.where(np.isfinite(robot.lower), robot.lower, -np.pi)
    hi = np.where(np.isfinite(robot.upper), robot.upper, np.pi)
    return rng.uniform(lo, hi)


def mdh(a, d, alpha, theta):
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -d * sa],
            [st * sa, ct * sa, ca, d * ca],
            [0, 0, 0, 1],
        ]
    )


def test_available_lists_bundled_models():
    av = models.available()
    assert set(av["robots"]) >= {"planar4", "arm7"}
    assert set(av["obstacles"]) >= {"box", "torus"}
    for rel in ("planar4.urdf", "arm7.urdf", "meshes/box.stl", "meshes/torus.obj"):
        assert models.path(rel).stat().st_size < 200_000


def test_planar4_fk_matches_planar_chain():
    r = models.robot("planar4")
    assert r.dof == 4 and r.joint_names == ("joint1", "joint2", "joint3", "joint4")
    np.testing.assert_allclose(r.velocity_limit, [2.0, 2.0, 2.5, 2.5])
    rng = np.random.default_rng(RNG_SEED)
    L = [0.45, 0.40, 0.35, 0.30]
    for _ in range(20):
        q = random_q(r, rng)
        poses = r.fk(q)
        phi = np.cumsum(q)
        tip = np.array([np.sum(L * np.cos(phi)), np.sum(L * np.sin(phi)), 0.0])
        np.testing.assert_allclose(poses["tool"][:3, 3], tip, atol=1e-12)
        np.testing.assert_allclose(poses["tool"][:2, 0], [np.cos(phi[-1]), np.sin(phi[-1])], atol=1e-12)


def test_arm7_fk_matches_modified_dh_product():
    r = models.robot("arm7")
    assert r.dof == 7
    dh = [(0, 0.333, 0), (0, 0, -np.pi / 2), (0, 0.316, np.pi / 2), (0.0825, 0, np.pi / 2),
          (-0.0825, 0.384, -np.pi / 2), (0, 0, np.pi / 2), (0.088, 0, np.pi / 2)]
    np.testing.assert_allclose(r.upper[3], -0.0698)
    np.testing.assert_allclose(r.velocity_limit[4:], 2.61)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        q = random_q(r, rng)
        poses = r.fk(q)
        T = np.eye(4)
        for i, (a, d, al) in enumerate(dh):
            T = T @ mdh(a, d, al, q[i])
            np.testing.assert_allclose(poses[f"link{i + 1}"], T, atol=1e-12)
        np.testing.assert_allclose(poses["flange"], T @ mdh(0, 0.107, 0, 0), atol=1e-12)
    # the published zero-configuration flange position of the Panda
    np.testing.assert_allclose(r.fk(np.zeros(7) + [0, 0, 0, -0.0698, 0, 0, 0])["link1"][:3, 3], [0, 0, 0.333])


@pytest.mark.parametrize("name", ["planar4", "arm7"])
def test_point_jacobian_matches_finite_differences(name):
    r = models.robot(name)
    rng = np.random.default_rng(RNG_SEED)
    h = 1e-6
    for _ in range(5):
        q = random_q(r, rng) * 0.9
        link = r.collision_links[rng.integers(len(r.collision_links))]
        p_local = rng.normal(size=3) * 0.1
        J = r.point_jacobian(q, link, p_local)
        Jfd = np.zeros_like(J)
        for j in range(r.dof):
            dq = np.zeros(r.dof)
            dq[j] = h
            pp = r.fk(q + dq)[link] @ np.append(p_local, 1)
            pm = r.fk(q - dq)[link] @ np.append(p_local, 1)
            Jfd[:, j] = (pp - pm)[:3] / (2 * h)
        np.testing.assert_allclose(J, Jfd, atol=1e-8)
        pw = (r.fk(q)[link] @ np.append(p_local, 1))[:3]
        np.testing.assert_allclose(r.point_jacobian(q, link, pw, frame="world"), J, atol=1e-12)


def axis_distances(robot, table, joint, pw):
    """For every revolute joint from ``joint`` up to the base (``table``: ``robot._joint_axis_table()``), its
    velocity index and the distances (n,) [m] of the world points ``pw`` (n, 3) to its axis at the robot's
    current placement."""
    i = joint
    while i > 0:
        if i in table and not table[i][2]:
            v, axis, _ = table[i]
            Mi = robot.data.oMi[i]
            a = Mi.rotation @ axis
            rel = pw - Mi.translation
            yield v, np.linalg.norm(rel - np.outer(rel @ a, a), axis=1)
        i = int(robot.model.parents[i])


def _element_points(e, rng, n=200):
    """Points of the element's bounding set interior (world-independent, in the joint frame)."""
    pts = e.points
    w = rng.dirichlet(np.ones(len(pts)), size=n)
    inner = w @ pts
    if e.inflation > 0:
        u = rng.normal(size=(n, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        inner = inner + u * e.inflation * rng.uniform(0, 1, (n, 1))
    allp = np.vstack([pts, inner])
    return allp @ e.offset[:3, :3].T + e.offset[:3, 3]


def _check_radii(r, n_q=40):
    rng = np.random.default_rng(RNG_SEED)
    table = r._joint_axis_table()
    local = [_element_points(e, rng) for e in r.elements]
    for _ in range(n_q):
        q = random_q(r, rng)
        r.place(q)
        qd = rng.normal(size=r.dof)
        for k, e in enumerate(r.elements):
            M = r.data.oMi[e.joint]
            pw = local[k] @ M.rotation.T + M.translation
            # distance to every revolute axis that moves the element is within r_{j,e}
            for v, dist in axis_distances(r, table, e.joint, pw):
                assert dist.max() <= r.element_radii[k, v] * (1 + 1e-9) + 1e-12
            # and the point-speed bound holds for a random joint velocity
            if e.joint > 0:
                link = e.link
                M_link = r.fk(q)[link]
                for p in pw[:: max(1, len(pw) // 5)]:
                    J = r.point_jacobian(q, link, p, frame="world")
                    assert np.linalg.norm(J @ qd) <= np.abs(qd) @ r.element_radii[k] * (1 + 1e-9) + 1e-12
                del M_link


@pytest.mark.parametrize("name", ["planar4", "arm7"])
def test_speed_radii_are_sound(name):
    _check_radii(models.robot(name))


def test_speed_radii_bound_tight_enough_for_planar4():
    r = models.robot("planar4")
    # link4 rotating about joint1: the chain length is 1.5 m (+ half box width)
    assert 1.5 <= r.link_radii[3, 0] <= 1.5 + 0.05


def test_capsule_fit_encloses_points():
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        pts = rng.normal(size=(50, 3)) * rng.uniform(0.01, 1, 3)
        radius, length, pose = fit_capsule(pts)
        loc = (pts - pose[:3, 3]) @ pose[:3, :3]
        z = np.clip(loc[:, 2], -length / 2, length / 2)
        dist = np.linalg.norm(loc - np.column_stack([0 * z, 0 * z, z]), axis=1)
        assert np.all(dist <= radius)


@pytest.mark.parametrize("mode", ["convex", "capsule", "mesh"])
def test_collision_modes_build_fcl_objects(mode):
    r = models.robot("arm7", collision=mode)
    kinds = {e.kind for e in r.elements}
    assert kinds == {"convex": {"convex"}, "capsule": {"capsule"}, "mesh": {"mesh"}}[mode]
    assert all(e.depth_known == (mode != "mesh") for e in r.elements)
    objs = r.collision_objects(np.array([0, 0, 0, -1, 0, 1, 0.0]))
    assert set(objs) == set(r.collision_links)
    _check_radii(r, n_q=5)


def test_adjacent_pairs_excluded_from_self_pairs():
    r = Robot.from_urdf(models.path("arm7.urdf"))  # without the bundled SRDF: the adjacency rule alone
    names = [(r.elements[a].link, r.elements[b].link) for a, b in r.self_pairs()]
    assert ("link0", "link2") in names
    assert ("link0", "link1") not in names and ("link3", "link4") not in names
    shipped = models.robot("arm7")  # its SRDF also allows the reviewed pairs (models/_generate.py)
    names = [(shipped.elements[a].link, shipped.elements[b].link) for a, b in shipped.self_pairs()]
    assert ("link0", "link2") not in names and ("link5", "link7") not in names
    assert ("link0", "link7") in names


@needs_erd
@pytest.mark.parametrize(
    "rel, dof, n_links",
    [("panda_description/urdf/panda.urdf", 9, 11), ("ur_description/urdf/ur5_robot.urdf", 6, 8)],
)
def test_example_robot_data_loader(rel, dof, n_links):
    path = ERD / "example-robot-data" / "robots" / rel
    r = Robot.from_urdf(path, package_dirs=[ERD])
    assert r.dof == dof
    assert len(r.collision_links) == n_links
    assert np.all(np.isfinite(r.velocity_limit))
    assert np.all(np.isfinite(r.lower)) and np.all(r.lower < r.upper)
    _check_radii(r, n_q=5)
    import pinocchio as pin

    ref = pin.buildModelFromUrdf(str(path))
    data = ref.createData()
    q = random_q(r, np.random.default_rng(RNG_SEED))
    pin.framesForwardKinematics(ref, data, q)
    poses = r.fk(q)
    for i, f in enumerate(ref.frames):
        if f.type == pin.FrameType.BODY:
            np.testing.assert_allclose(poses[f.name], data.oMf[i].homogeneous, atol=1e-12)


# ------------------------------------------------------------------------------------------------ bad input


def test_missing_urdf(tmp_path):
    with pytest.raises(ModelError, match="URDF file not found"):
        Robot.from_urdf(tmp_path / "nope.urdf")


def test_malformed_urdf(tmp_path):
    p = tmp_path / "bad.urdf"
    p.write_text('<robot name="x"><link name="a"></robot>')
    with pytest.raises(ModelError, match="not well-formed"):
        Robot.from_urdf(p)
    p.write_text('<robot name="x"><joint name="j" type="revolute"><parent link="a"/></joint></robot>')
    with pytest.raises(ModelError, match="pinocchio could not parse"):
        Robot.from_urdf(p)


ONE_LINK = """<robot name="one"><link name="base"/>
<joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
<link name="arm"><collision><geometry>{geom}</geometry></collision></link></robot>"""


def test_missing_mesh_names_link_and_path(tmp_path):
    p = tmp_path / "r.urdf"
    p.write_text(ONE_LINK.format(geom='<mesh filename="package://pkg/meshes/gone.stl"/>'))
    with pytest.raises(ModelError, match=r"link 'arm'.*gone\.stl"):
        Robot.from_urdf(p)


def test_mesh_without_faces_or_with_nan(tmp_path):
    (tmp_path / "empty.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n")
    p = tmp_path / "r.urdf"
    p.write_text(ONE_LINK.format(geom='<mesh filename="empty.obj"/>'))
    with pytest.raises(ModelError, match="link 'arm'"):
        Robot.from_urdf(p)
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv nan 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    p.write_text(ONE_LINK.format(geom='<mesh filename="nan.obj"/>'))
    with pytest.raises(ModelError, match="non-finite"):
        Robot.from_urdf(p)
    (tmp_path / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    p.write_text(ONE_LINK.format(geom='<mesh filename="flat.obj"/>'))
    with pytest.raises(ModelError, match="flat or degenerate"):
        Robot.from_urdf(p)


def test_bad_primitive_and_mode(tmp_path):
    p = tmp_path / "r.urdf"
    p.write_text(ONE_LINK.format(geom='<box size="1 -1 1"/>'))
    with pytest.raises(ModelError, match="size"):
        Robot.from_urdf(p)
    p.write_text(ONE_LINK.format(geom='<box size="1 1 1"/>'))
    with pytest.raises(MethodError, match="collision must be one of"):
        Robot.from_urdf(p, collision="voxels")


def test_bad_configurations():
    r = models.robot("planar4")
    with pytest.raises(ShapeError, match=r"shape \(4,\)"):
        r.fk(np.zeros(3))
    with pytest.raises(NonFiniteError, match="q must be finite"):
        r.fk([0, np.nan, 0, 0])
    with pytest.raises(DomainError, match="outside the limits.*joint2"):
        r.fk([0, 3.0, 0, 0])
    assert not r.within_limits([0, 3.0, 0, 0]) and r.within_limits(np.zeros(4))
    with pytest.raises(ModelError, match="bundled robots"):
        models.robot("r2d2")


_SLIDER_URDF = """<robot name="rp"><link name="base"/>
<joint name="j1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>
<limit lower="-3.14" upper="3.14" velocity="2" effort="1"/></joint>
<link name="link1"><collision><origin xyz="0.1 0 0"/><geometry><box size="0.2 0.04 0.04"/></geometry></collision>
</link>
<joint name="j2" type="prismatic"><parent link="link1"/><child link="link2"/><origin xyz="0.2 0 0"/>
<axis xyz="1 0 0"/>{limit}</joint>
<link name="link2"><collision><origin xyz="0.05 0 0.02"/><geometry><box size="0.1 0.04 0.04"/></geometry>
</collision></link>
<joint name="j3" type="revolute"><parent link="link2"/><child link="link3"/><origin xyz="0.1 0 0"/>
<axis xyz="0 1 0"/><limit lower="-3" upper="3" velocity="2" effort="1"/></joint>
<link name="link3"><collision><origin xyz="0.1 0 0"/><geometry><cylinder radius="0.02" length="0.2"/></geometry>
</collision></link></robot>"""


def _slider_robot(tmp_path, limit='<limit lower="0" upper="0.05" velocity="1" effort="1"/>'):
    path = tmp_path / "rp.urdf"
    path.write_text(_SLIDER_URDF.format(limit=limit))
    return Robot.from_urdf(path)


def test_limit_without_lower_upper_follows_the_urdf_default(tmp_path):
    robot = _slider_robot(tmp_path, limit='<limit velocity="1" effort="1"/>')
    assert robot.lower[1] == 0.0 and robot.upper[1] == 0.0
    assert np.all(np.isfinite(robot.element_radii))


def test_speed_radii_are_affine_in_the_slider_stroke(tmp_path):
    robot = _slider_robot(tmp_path)
    assert robot.slide_joints.tolist() == [1]
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(5):
        stroke = np.array([0.0, rng.uniform(0.0, 3.0), 0.0])
        np.testing.assert_allclose(robot.speed_radii(stroke), robot._speed_radii(stroke), atol=1e-15)
    np.testing.assert_allclose(robot.speed_radii(), robot._speed_radii(np.array([0.0, 0.05, 0.0])))
    with pytest.raises(ShapeError, match="stroke"):
        robot.speed_radii([0.0, -1.0, 0.0])


def test_speed_radii_bound_point_speeds_at_any_stroke(tmp_path):
    """Oracle: finite differences of the world positions of every element's bounding points, with the slider
    far outside its URDF range; |v_p| <= sum_j |qdot_j| r_j(stroke) with stroke >= |q_slider|."""
    import pinocchio as pin

    robot = _slider_robot(tmp_path)
    data = robot.model.createData()
    rng = np.random.default_rng(RNG_SEED)

    def points(q):
        pin.forwardKinematics(robot.model, data, q)
        return [(data.oMi[e.joint].homogeneous @ e.offset)[:3, :3] @ e.points.T
                + (data.oMi[e.joint].homogeneous @ e.offset)[:3, 3:] for e in robot.elements]

    h = 1e-7
    for _ in range(200):
        q = rng.uniform([-3.0, -4.0, -3.0], [3.0, 4.0, 3.0])
        qd = rng.normal(0.0, 1.0, 3)
        R = robot.speed_radii(np.abs(q) + 1e-6)
        p0, p1 = points(q), points(q + h * qd)
        for k in range(len(robot.elements)):
            speed = np.linalg.norm((p1[k] - p0[k]) / h, axis=0).max()
            assert speed <= np.abs(qd) @ R[k] + 1e-5
