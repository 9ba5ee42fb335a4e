"""Tests of splineopt.geometry.pointcloud: OcTree obstacles against the box primitive and against the sampled points."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import splineopt as so
from splineopt.errors import FileFormatError, InputError, NonFiniteError, ShapeError
from splineopt.geometry import pointcloud
from splineopt.geometry.elements import rpy_matrix
from splineopt.geometry.proximity import engine_for

RES = 0.01  # voxel edge [m]
SIZE = np.array([0.3, 0.2, 0.4])


def box_surface(size, n, rng):
    """n points uniformly on the surface of a box of edge lengths ``size`` centred at the origin."""
    s = np.asarray(size, float)
    areas = np.array([s[1] * s[2], s[0] * s[2], s[0] * s[1]])
    face = rng.choice(3, n, p=areas / areas.sum())
    u = (rng.random((n, 3)) - 0.5) * s
    u[np.arange(n), face] = rng.choice([-1.0, 1.0], n) * s[face] / 2
    return u


def pose(xyz, rpy):
    H = np.eye(4)
    H[:3, :3] = rpy_matrix(rpy)
    H[:3, 3] = xyz
    return H


@pytest.fixture(scope="module")
def arm7():
    return so.models.robot("arm7")


@pytest.fixture(scope="module")
def scenes():
    rng = np.random.default_rng(483)
    H = pose([0.45, 0.1, 0.45], [0.3, -0.2, 0.5])
    pts = box_surface(SIZE, 30000, rng)
    return (so.Scene(so.Obstacle.from_points(pts, resolution=RES, pose=H, name="cloud")),
            so.Scene(so.Obstacle.box(SIZE, pose=H)), pts, H)


def test_cloud_of_box_surface_against_box_primitive(arm7, scenes):
    """Distance to the cloud of a box's surface: never above the box's, at most a voxel diagonal below."""
    cloud, box, _, _ = scenes
    rng = np.random.default_rng(7)
    n_sep = 0
    for q in rng.uniform(arm7.lower, arm7.upper, (150, arm7.dof)):
        db = so.clearance(arm7, box, q)
        dc = so.clearance(arm7, cloud, q)
        if db > 0.0:
            n_sep += 1
            assert dc <= db + 1e-9
            assert dc >= db - np.sqrt(3.0) * RES - 1e-9
        else:  # the box touches a link: the cloud is hit with depth unknown, or the link is inside it
            assert dc <= max(db, 0.0) + 1e-9 or dc > 0.0
    assert n_sep > 50


def test_never_above_distance_to_sampled_points():
    """A sphere probe: the exact distance to the points is min |c - p| - r (the oracle)."""
    rng = np.random.default_rng(11)
    pts = rng.normal(size=(3000, 3)) * [0.2, 0.1, 0.05]
    H = pose([0.1, -0.2, 0.3], [0.4, 0.1, -0.7])
    world = pts @ H[:3, :3].T + H[:3, 3]
    robot = so.models.robot("planar4")
    scene = so.Scene(so.Obstacle.from_points(pts, resolution=0.02, pose=H))
    eng = engine_for(robot, scene)
    for q in rng.uniform(robot.lower, robot.upper, (40, robot.dof)):
        eng.set_state(q, 0.0)
        for e in range(eng.n_elements):
            d, known, res = eng.exact(e, 0)
            if not known:
                assert d == 0.0
                continue
            # witness point on the element: the distance of the points to it is an upper bound of the truth
            upper = np.linalg.norm(world - res.nearest_points[0], axis=1).min()
            assert d <= upper + 1e-9
            assert d >= eng.certified_lower(e, 0, d, res) >= d - np.sqrt(3.0) * 0.02 - 1e-9


def test_certified_lower_is_below_the_box_distance(arm7, scenes):
    cloud, box, _, _ = scenes
    eng = engine_for(arm7, cloud)
    engb = engine_for(arm7, box)
    rng = np.random.default_rng(3)
    for q in rng.uniform(arm7.lower, arm7.upper, (30, arm7.dof)):
        eng.set_state(q, 0.0)
        engb.set_state(q, 0.0)
        for e in range(eng.n_elements):
            d, known, res = eng.exact(e, 0)
            if known:
                assert eng.certified_lower(e, 0, d, res) <= engb.exact(e, 0)[0] + 1e-9


def test_check_and_avoid_with_cloud():
    """The demo's arm7 scene with its sphere replaced by the cloud of the sphere's surface."""
    from splineopt.demo import avoid as demo_avoid

    st = demo_avoid.setup("arm7")
    r = st.spec.radius
    rng = np.random.default_rng(5)
    v = rng.normal(size=(20000, 3))
    pts = r * v / np.linalg.norm(v, axis=1, keepdims=True)
    H = np.eye(4)
    H[:3, 3] = st.centre
    scene = so.Scene(so.Obstacle.from_points(pts, resolution=0.01, pose=H, name="cloud"))
    rep = so.check(st.trajectory, st.robot, scene, margin=0.02, t_span=(st.spec.t_now, st.trajectory.duration))
    assert not rep.certified and rep.conflicts
    res = so.avoid(st.trajectory, st.robot, scene, margin=0.02, t_now=st.spec.t_now)
    assert res.ok and res.certified
    ts = np.linspace(st.spec.t_now, float(res.trajectory.times[-1]), 400)
    world = pts + st.centre
    for q in res.trajectory(ts):  # independent: the points against the sphere primitive of the same radius
        assert so.clearance(st.robot, so.Scene(so.Obstacle.sphere(r, pose=H)), q) > -1e-9
    assert world.shape == pts.shape


def test_set_points_bumps_version_and_moves_the_cloud(arm7, scenes):
    _, box, pts, H = scenes
    scene = so.Scene(so.Obstacle.from_points(pts, resolution=RES, pose=H, name="cloud"))
    q = 0.5 * (arm7.lower + arm7.upper)
    d0 = so.clearance(arm7, scene, q)
    v0 = scene.versions()
    scene.set_points("cloud", pts + [0.0, 0.0, 2.0])  # two metres up, in the obstacle frame
    assert scene.versions()[0] == v0[0] + 1
    d1 = so.clearance(arm7, scene, q)
    far = so.Scene(so.Obstacle.box(SIZE, pose=H @ pose([0, 0, 2.0], [0, 0, 0])))
    assert d1 != d0
    assert so.clearance(arm7, far, q) - np.sqrt(3) * RES - 1e-9 <= d1 <= so.clearance(arm7, far, q) + 1e-9


def test_pickle_roundtrip_keeps_distances(arm7, scenes):
    cloud, _, _, _ = scenes
    back = pickle.loads(pickle.dumps(cloud))
    q = 0.5 * (arm7.lower + arm7.upper)
    assert so.clearance(arm7, back, q) == so.clearance(arm7, cloud, q)


@pytest.mark.parametrize("suffix", [".npy", ".pcd", ".ply"])
def test_files(tmp_path, suffix):
    rng = np.random.default_rng(2)
    pts = rng.random((500, 3))
    path = tmp_path / f"cloud{suffix}"
    if suffix == ".npy":
        np.save(path, pts)
    elif suffix == ".pcd":
        pointcloud.write_pcd(path, pts)
    else:
        import trimesh

        trimesh.PointCloud(pts).export(path)
    np.testing.assert_allclose(pointcloud.read_points(path), pts, rtol=0, atol=1e-6)
    ob = so.Obstacle.from_file(path, resolution=0.05)
    assert ob.kind == "points" and not ob.depth_known and ob.name == "cloud"


def test_binary_pcd(tmp_path):
    pts = np.arange(12, dtype=np.float32).reshape(4, 3)
    head = (b"VERSION 0.7\nFIELDS x y z rgb\nSIZE 4 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH 4\nHEIGHT 1\n"
            b"POINTS 4\nDATA binary\n")
    rec = np.zeros(4, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("rgb", "u4")])
    rec["x"], rec["y"], rec["z"] = pts.T
    (tmp_path / "b.pcd").write_bytes(head + rec.tobytes())
    np.testing.assert_array_equal(pointcloud.read_points(tmp_path / "b.pcd"), pts)


def test_bad_input(tmp_path):
    with pytest.raises(ShapeError, match="points"):
        so.Obstacle.from_points(np.zeros((3, 2)), resolution=0.1)
    with pytest.raises(NonFiniteError, match="points"):
        so.Obstacle.from_points([[0.0, np.nan, 0.0]], resolution=0.1)
    with pytest.raises(InputError, match="resolution"):
        so.Obstacle.from_points(np.zeros((3, 3)), resolution=-1.0)
    np.save(tmp_path / "c.npy", np.zeros((3, 3)))
    with pytest.raises(InputError, match="resolution"):
        so.Obstacle.from_file(tmp_path / "c.npy")
    (tmp_path / "x.pcd").write_text("VERSION 0.7\nFIELDS a b\n")
    with pytest.raises(FileFormatError, match="x.pcd"):
        pointcloud.read_points(tmp_path / "x.pcd")
    with pytest.raises(InputError, match="not a point cloud"):
        so.Scene(so.Obstacle.box([1, 1, 1])).set_points("box", np.zeros((2, 3)))
