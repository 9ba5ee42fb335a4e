"""Independent distance oracles for the tests (no FCL, no coal): a sphere against the robot's convex hulls."""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy.spatial import ConvexHull


def hulls(robot) -> list[tuple[np.ndarray, np.ndarray, trimesh.Trimesh]]:
    """Per collision element: the half-spaces (A, b) of its convex hull (A x <= b inside) and the hull mesh."""
    out = []
    for e in robot.elements:
        assert e.inflation == 0.0  # the bundled robots: convex hulls / boxes without a swept radius
        h = ConvexHull(np.asarray(e.points, float))
        out.append((h.equations[:, :3], -h.equations[:, 3], trimesh.Trimesh(h.points, h.simplices)))
    return out


def touching_box_pose(robot, q, e: int, axis: int = 0, half: float = 0.05) -> np.ndarray:
    """The pose (4, 4) of an axis-aligned box of half-length ``half`` [m] along world ``axis`` whose face passes
    through the vertex of element ``e``'s hull farthest along that axis, the robot at ``q`` (the hulls touch:
    GJK finds no direction, EPA no tetrahedron).  Leaves the robot placed at ``q``."""
    robot.place(q)
    He = robot.data.oMf[robot.element_frames[e]].homogeneous
    pts = robot.elements[e].points @ He[:3, :3].T + He[:3, 3]
    H = np.eye(4)
    H[:3, 3] = pts[int(np.argmax(pts[:, axis]))]
    H[axis, 3] += half
    return H


def sphere_clearance(robot, element_hulls, q, core: np.ndarray, radius: float, exact_below: float) -> float:
    """Clearance [m] between the robot at q and a sphere (centre ``core``, ``radius``): exact where it is
    below ``exact_below``; above it, a lower bound that is itself above ``exact_below`` (a supporting plane
    of the hull), which is all a margin test needs.  Inside a hull the plane bound is minus the depth."""
    objs = robot.collision_objects(q)
    seen: dict[str, int] = {}
    best = math.inf
    for e, (A, b, mesh) in zip(robot.elements, element_hulls):
        i = seen.get(e.link, 0)
        seen[e.link] = i + 1
        R, p = np.asarray(objs[e.link][i].getRotation()), np.asarray(objs[e.link][i].getTranslation())
        x = R.T @ (core - p)  # the sphere's centre in the element frame
        bound = float((A @ x - b).max())  # <= the distance outside, = minus the depth inside
        if bound - radius > exact_below or bound <= 0.0:
            d = bound
        else:
            _, dist, _ = trimesh.proximity.closest_point(mesh, x[None, :])
            d = float(dist[0])
        best = min(best, d - radius)
    return best


# -- oracles of the certificate tests (tests/test_certificate_trust.py, tests/test_selfcheck_trust.py) ---------
# Oracles that share no state with the library's distance engines: forward kinematics from a separate
# pinocchio Data (so that configurations outside the robot's joint limits can be evaluated), closed-form
# sphere/box distances, Bullet's getClosestPoints, and trimesh's point-in-mesh test.


def element_poses(robot, qs: np.ndarray) -> np.ndarray:
    """World poses (k, n_elements, 4, 4) of the robot's collision elements at configurations ``qs`` (k, dof),
    from pinocchio's joint placements and the element offsets (no limit check: any finite q)."""
    import pinocchio as pin

    model = robot.model
    assert model.nq == model.nv, "oracle: continuous joints (nq != nv) are not supported"
    data = model.createData()
    qs = np.atleast_2d(np.asarray(qs, float))
    out = np.empty((qs.shape[0], len(robot.elements), 4, 4))
    for i, q in enumerate(qs):
        pin.forwardKinematics(model, data, q)
        for k, e in enumerate(robot.elements):
            out[i, k] = data.oMi[e.joint].homogeneous @ e.offset
    return out


def element_boxes(robot) -> np.ndarray:
    """Half extents (n_elements, 3) of the robot's box elements (all elements must be fcl boxes)."""
    import fcl

    half = []
    for e in robot.elements:
        assert isinstance(e.geometry, fcl.Box) and e.inflation == 0.0, "oracle: box elements only"
        half.append(np.asarray(e.geometry.side, float) / 2.0)
    return np.array(half)


def box_sphere_distances(poses: np.ndarray, half: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """Exact signed distances (k,) [m] between a sphere and the nearest of the boxes: ``poses`` (k, n, 4, 4)
    box frames, ``half`` (n, 3) half extents.  Outside a box: |x - clamp(x)| - r; inside: -(min_i h_i - |x_i|) - r
    (the penetration depth of a sphere centre inside a box is the distance to the nearest face)."""
    R, p = poses[..., :3, :3], poses[..., :3, 3]
    x = np.einsum("knji,knj->kni", R, centre[None, None, :] - p)  # centre in each box frame
    ax = np.abs(x)
    outside = np.linalg.norm(np.maximum(ax - half[None], 0.0), axis=-1)
    inside = np.min(half[None] - ax, axis=-1)
    d = np.where(outside > 0.0, outside, -inside) - radius
    return d.min(axis=1)


def box_corners(poses: np.ndarray, half: np.ndarray) -> np.ndarray:
    """World corners (k, n*8, 3) of the boxes (poses (k, n, 4, 4), half extents (n, 3))."""
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3)
    local = signs[None, :, :] * half[:, None, :]  # (n, 8, 3)
    w = np.einsum("knij,nmj->knmi", poses[..., :3, :3], local) + poses[..., None, :3, 3]
    return w.reshape(poses.shape[0], -1, 3)


def l_prism(x0: float, x1: float, x2: float, y0: float, y1: float, y2: float, z0: float, z1: float) -> trimesh.Trimesh:
    """A closed L-shaped prism: the polygon (x0,y0) (x1,y0) (x1,y1) (x2,y1) (x2,y2) (x0,y2) extruded over
    [z0, z1] (x0 < x2 < x1, y0 < y1 < y2): the union of [x0,x1]x[y0,y1] and [x0,x2]x[y1,y2], non-convex."""
    assert x0 < x2 < x1 and y0 < y1 < y2 and z0 < z1
    poly = [(x0, y0), (x1, y0), (x1, y1), (x2, y1), (x2, y2), (x0, y2)]  # counter-clockwise, reflex vertex 3
    n = len(poly)
    v = np.array([(x, y, z0) for x, y in poly] + [(x, y, z1) for x, y in poly], float)
    fan = [(3, 4, 5), (3, 5, 0), (3, 0, 1), (3, 1, 2)]  # the L is star-shaped from its reflex vertex
    faces = [(a + n, b + n, c + n) for a, b, c in fan] + [(a, c, b) for a, b, c in fan]
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]
    mesh = trimesh.Trimesh(v, np.array(faces), process=True)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    return mesh


class Bullet:
    """Bullet (pybullet, DIRECT client) as a second collision path: the robot's elements rebuilt as Bullet
    shapes (boxes, spheres, cylinders, capsules; any other element as the convex hull of its points) and
    primitive obstacles given by parameters.  Placement from :func:`element_poses`."""

    def __init__(self, robot, obstacles: list[tuple]) -> None:
        import fcl
        import pybullet as pb

        self.pb = pb
        self.cid = pb.connect(pb.DIRECT)
        self.robot = robot
        self.bodies = []
        for e in robot.elements:
            assert e.inflation == 0.0, "oracle: elements without a swept radius only"
            g = e.geometry
            if isinstance(g, fcl.Box):
                s = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(np.asarray(g.side, float) / 2),
                                            physicsClientId=self.cid)
            elif isinstance(g, fcl.Sphere):
                s = pb.createCollisionShape(pb.GEOM_SPHERE, radius=float(g.radius), physicsClientId=self.cid)
            else:
                pts = np.asarray(e.points, float)
                s = pb.createCollisionShape(pb.GEOM_MESH, vertices=pts.tolist(), physicsClientId=self.cid)
            self.bodies.append(pb.createMultiBody(0.0, s, physicsClientId=self.cid))
        self.obstacles = []
        for kind, size, H in obstacles:
            if kind == "sphere":
                s = pb.createCollisionShape(pb.GEOM_SPHERE, radius=float(size), physicsClientId=self.cid)
            elif kind == "box":
                s = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(np.asarray(size, float) / 2),
                                            physicsClientId=self.cid)
            else:
                raise ValueError(kind)
            b = pb.createMultiBody(0.0, s, physicsClientId=self.cid)
            self._place(b, H)
            self.obstacles.append(b)

    def _place(self, body: int, H: np.ndarray) -> None:
        from scipy.spatial.transform import Rotation

        quat = Rotation.from_matrix(np.asarray(H[:3, :3], float)).as_quat()  # (x, y, z, w), Bullet's order
        self.pb.resetBasePositionAndOrientation(body, list(H[:3, 3]), list(quat), physicsClientId=self.cid)

    def clearance(self, qs: np.ndarray, cutoff: float = 0.5) -> np.ndarray:
        """Smallest signed distance (k,) [m] at each configuration (``cutoff`` when nothing is that close)."""
        poses = element_poses(self.robot, qs)
        out = np.full(poses.shape[0], float(cutoff))
        for i in range(poses.shape[0]):
            for k, b in enumerate(self.bodies):
                self._place(b, poses[i, k])
            for b in self.bodies:
                for o in self.obstacles:
                    for c in self.pb.getClosestPoints(b, o, cutoff, physicsClientId=self.cid):
                        out[i] = min(out[i], float(c[8]))
        return out

    def close(self) -> None:
        self.pb.disconnect(physicsClientId=self.cid)


def fresh_dense_min(robot, make_obstacles, traj, ts: np.ndarray) -> tuple[float, float]:
    """(min, argmin time) of ``splineopt.clearance`` over the samples ``ts`` on a fresh Scene built from
    fresh obstacles (``make_obstacles()`` returns new Obstacle objects): no cache shared with the code under
    test.  ``robot`` must accept every sampled configuration (give a twin with wide limits if needed)."""
    import splineopt as so

    scene = so.Scene(make_obstacles())
    qs = traj(ts)
    d = np.array([so.clearance(robot, scene, q, t=float(t)) for q, t in zip(qs, ts)])
    k = int(np.argmin(d))
    return float(d[k]), float(ts[k])


def bullet_self_clearance(robot, qs: np.ndarray, cutoff: float = 0.5) -> np.ndarray:
    """Smallest Bullet distance (k,) [m] between the elements of every pair of ``robot.self_pairs()`` at the
    configurations ``qs`` (k, dof) (``cutoff`` when none is that close)."""
    bullet = Bullet(robot, [])
    pb = bullet.pb
    try:
        poses = element_poses(robot, qs)
        out = np.full(len(poses), float(cutoff))
        pairs = robot.self_pairs()
        for i in range(len(poses)):
            for k, body in enumerate(bullet.bodies):
                bullet._place(body, poses[i, k])
            for a, b in pairs:
                for c in pb.getClosestPoints(bullet.bodies[a], bullet.bodies[b], cutoff, physicsClientId=bullet.cid):
                    out[i] = min(out[i], float(c[8]))
        return out
    finally:
        bullet.close()


def erd_share():
    """The share folder of example-robot-data (its URDFs use ``package://example-robot-data/...``), or None
    when it is not installed."""
    import importlib.metadata
    from pathlib import Path

    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or []:
        if str(f).endswith("share/example-robot-data/package.xml"):
            return Path(dist.locate_file(f)).parent.parent
    return None


#: a planar two-link arm whose second link is a box beyond a gap (the L-solid families place it inside)
GAP_URDF = """<?xml version="1.0"?>
<robot name="gap">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="l1"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="2" effort="10"/>
  </joint>
  <link name="l1"><collision><origin xyz="0.2 0 0"/><geometry><box size="0.4 0.06 0.06"/></geometry></collision></link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/><origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="2" effort="10"/>
  </joint>
  <link name="l2"><collision><origin xyz="0.7 0 0"/><geometry><box size="0.2 0.06 0.06"/></geometry></collision></link>
</robot>
"""


def load_avoid_suite():
    """``benchmarks/avoid_suite.py`` as a module (loaded once per test process)."""
    return load_benchmark("avoid_suite")


def load_benchmark(stem: str):
    """``benchmarks/<stem>.py`` as a module, named ``<stem>_under_test`` (loaded once per test process)."""
    import importlib.util
    import sys
    from pathlib import Path

    name = f"{stem}_under_test"
    if name in sys.modules:
        return sys.modules[name]
    path = Path(__file__).resolve().parents[1] / "benchmarks" / f"{stem}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # dataclasses look their module up while the class is created
    spec.loader.exec_module(mod)
    return mod



def corotating_ball(robot, q1, q1_speed: float, margin: float, gap: float = 1e-5, r: float = 0.1):
    """A ball in the plane of the planar arm that turns with joint 1 (``q1(t)`` [rad], at most ``q1_speed``
    [rad/s]) beside the straight arm's tip, ``gap`` [m] above ``margin``: the clearance stays ``margin +
    gap`` all along, so a sweep can only crawl (steps of gap over the relative speed bound)."""
    import splineopt as so

    def at(x, y):
        H = np.eye(4)
        H[0, 3], H[1, 3] = x, y
        return H

    probe = so.Scene([so.Obstacle.sphere(r, pose=at(10.0, 0.0), name="probe")])
    x = 10.0 + margin + gap - so.clearance(robot, probe, np.zeros(robot.dof))

    def pose(t):
        a = float(q1(t))
        H = at(np.cos(a) * x, np.sin(a) * x)
        H[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
        return H

    return so.Obstacle.sphere(r, pose=pose, max_speed=q1_speed * x, name="ball")
