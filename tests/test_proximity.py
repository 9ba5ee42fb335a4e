"""Tests of splineopt.proximity against analytic distances and a brute-force FCL loop."""

from __future__ import annotations

import fcl
import numpy as np
import pytest

import splineopt.models as models
from splineopt.errors import CollisionBackendError, ShapeError
from splineopt.obstacles import Obstacle, Scene
from splineopt.proximity import clearance, distances, engine_for, self_clearance
from splineopt.robot import Robot, rpy_matrix

RNG_SEED = 483
TOL = 1e-9  # pairs FCL solves in closed form (sphere / capsule / box-box in its unsigned query)
#: python-fcl 0.7 runs GJK for box-capsule and in every signed (penetration) query and stops early; it
#: over-estimates distances by up to about 1e-3 of the distance plus 1e-5 m (measured over random poses).
GJK_REL, GJK_ABS = 1e-3, 1e-5


def rigid(rng):
    H = np.eye(4)
    H[:3, :3] = rpy_matrix(rng.uniform(-np.pi, np.pi, 3))
    H[:3, 3] = rng.uniform(-1, 1, 3)
    return H


def rpy_of(R):
    # inverse of rpy_matrix (R = Rz(y) Ry(p) Rx(r)), away from gimbal lock
    p = -np.arcsin(R[2, 0])
    return np.arctan2(R[2, 1], R[2, 2]), p, np.arctan2(R[1, 0], R[0, 0])


def one_link_robot(tmp_path, geom, base=None, col_xyz=(0, 0, 0), collision="convex"):
    base = np.eye(4) if base is None else base
    r, p, y = (float(v) for v in rpy_of(base[:3, :3]))
    x = [float(v) for v in base[:3, 3]]
    text = f"""<robot name="probe"><link name="base"/>
<joint name="j" type="revolute"><parent link="base"/><child link="probe"/>
<origin xyz="{x[0]!r} {x[1]!r} {x[2]!r}" rpy="{r!r} {p!r} {y!r}"/><axis xyz="0 0 1"/>
<limit lower="-3.2" upper="3.2" velocity="1" effort="1"/></joint>
<link name="probe"><collision><origin xyz="{col_xyz[0]} {col_xyz[1]} {col_xyz[2]}"/>
<geometry>{geom}</geometry></collision></link></robot>"""
    path = tmp_path / "probe.urdf"
    path.write_text(text)
    return Robot.from_urdf(path, collision=collision)


def test_sphere_sphere_analytic(tmp_path):
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(10):
        base = rigid(rng)
        r1, r2 = rng.uniform(0.05, 0.3, 2)
        robot = one_link_robot(tmp_path, f'<sphere radius="{float(r1)!r}"/>', base, col_xyz=(0.5, 0, 0))
        q = rng.uniform(-3, 3, 1)
        c1 = (robot.fk(q)["probe"] @ [0.5, 0, 0, 1])[:3]
        for gap in (0.2, 0.01, -0.05):
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            c2 = c1 + u * (r1 + r2 + gap)
            H = np.eye(4)
            H[:3, :3] = rpy_matrix(rng.uniform(-1, 1, 3))
            H[:3, 3] = c2
            (prox,) = distances(robot, Scene([Obstacle.sphere(r2, pose=H)]), q)
            assert prox.link == "probe" and prox.obstacle == "sphere" and prox.depth_known
            tol = TOL if gap > 0 else GJK_ABS  # a penetration goes through EPA
            assert prox.distance == pytest.approx(gap, abs=tol)
            np.testing.assert_allclose(prox.normal, -u, atol=1e-5 if gap > 0 else 10 * GJK_REL)
            if gap > 0:
                np.testing.assert_allclose(prox.point_robot, c1 + r1 * u, atol=1e-5)
                np.testing.assert_allclose(prox.point_obstacle, c2 - r2 * u, atol=1e-5)


@pytest.mark.parametrize("robot_is_box", [True, False])
def test_box_capsule_analytic_both_orderings(tmp_path, robot_is_box):
    rng = np.random.default_rng(RNG_SEED + int(robot_is_box))
    sx, sy, sz = 0.6, 0.4, 0.2
    rad, length = 0.05, 0.3
    for _ in range(6):
        W = rigid(rng)
        for gap in (0.1, 0.003, -0.02):
            # in the frame W: box at the origin, capsule along x above the +z face
            cap = np.eye(4)
            cap[:3, :3] = rpy_matrix([0, np.pi / 2, 0])  # capsule z axis -> frame x axis
            cap[:3, 3] = [0.05, -0.02, sz / 2 + rad + gap]
            if robot_is_box:
                robot = one_link_robot(tmp_path, f'<box size="{sx} {sy} {sz}"/>', W)
                obstacle = Obstacle.capsule(rad, length, pose=W @ cap)
            else:
                robot = one_link_robot(tmp_path, f'<cylinder radius="{rad}" length="{length}"/>', W @ cap,
                                       collision="capsule")
                obstacle = Obstacle.box([sx, sy, sz], pose=W)
            scene = Scene([obstacle])
            (prox,) = distances(robot, scene, np.zeros(1))
            # GJK over-estimates: gap <= FCL <= gap (1 + rel) + abs
            assert gap - TOL <= prox.distance <= gap + GJK_REL * abs(gap) + GJK_ABS
            n_face = W[:3, 2] if not robot_is_box else -W[:3, 2]
            np.testing.assert_allclose(prox.normal, n_face, atol=10 * GJK_REL)
            if gap > 0:
                # the separating-plane bound used by check() is a true lower bound
                eng = engine_for(robot, scene)
                eng.set_state(np.zeros(1), 0.0)
                d, known, res = eng.exact(0, 0)
                lower = eng.certified_lower(0, 0, d, res)
                assert 0.5 * gap <= lower <= gap + TOL
            assert clearance(robot, [obstacle], np.zeros(1)) == pytest.approx(prox.distance, abs=TOL)


def test_bvh_penetration_depth_unknown(tmp_path):
    robot = one_link_robot(tmp_path, '<sphere radius="0.1"/>')
    H = np.eye(4)
    H[:3, 3] = [-0.3, 0, 0]  # the torus tube (major radius 0.3, minor 0.08) passes through the origin
    torus = models.obstacle("torus", pose=H, decompose="none")
    (prox,) = distances(robot, Scene([torus]), np.zeros(1))
    assert prox.in_collision and not prox.depth_known and prox.distance == 0.0
    assert np.all(np.isfinite(prox.normal))
    assert clearance(robot, Scene([torus]), np.zeros(1)) == 0.0
    # apart: the distance from the torus centre (on its axis, 0.25 m up) to the tube, minus the radius;
    # the 25 x 20-section polygon lies within the chord sagittas of the smooth torus
    H[:3, 3] = [0, 0, -0.25]
    torus = models.obstacle("torus", pose=H, decompose="none")
    (prox,) = distances(robot, Scene([torus]), np.zeros(1))
    exact = np.hypot(0.3, 0.25) - 0.08 - 0.1
    sagitta = (0.3 + 0.08) * (1 - np.cos(np.pi / 25)) + 0.08 * (1 - np.cos(np.pi / 20))
    assert prox.depth_known and abs(prox.distance - exact) <= sagitta


def _random_scene(rng, n):
    obs = []
    for i in range(n):
        H = np.eye(4)
        H[:3, :3] = rpy_matrix(rng.uniform(-np.pi, np.pi, 3))
        H[:3, 3] = rng.uniform([-0.8, -0.8, 0.0], [0.8, 0.8, 1.2])
        kind = i % 3
        if kind == 0:
            obs.append(Obstacle.box(rng.uniform(0.05, 0.3, 3), pose=H, name=f"o{i}"))
        elif kind == 1:
            obs.append(Obstacle.sphere(rng.uniform(0.03, 0.15), pose=H, name=f"o{i}"))
        else:
            obs.append(Obstacle.capsule(rng.uniform(0.03, 0.1), rng.uniform(0.1, 0.4), pose=H, name=f"o{i}"))
    return Scene(obs)


def test_distances_match_brute_force_fcl_loop():
    rng = np.random.default_rng(RNG_SEED)
    robot = models.robot("arm7")
    req = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=False)
    sreq = fcl.DistanceRequest(enable_nearest_points=True, enable_signed_distance=True)
    for _ in range(8):
        scene = _random_scene(rng, 6)
        q = rng.uniform(robot.lower, robot.upper)
        got = {p.link: p for p in distances(robot, scene, q)}
        objs = robot.collision_objects(q)
        for link, items in objs.items():
            best = np.inf
            for o in scene:
                for ob in o.objects:
                    for it in items:
                        d = fcl.distance(it, ob, req, fcl.DistanceResult())
                        if d <= 0:
                            d = fcl.distance(it, ob, sreq, fcl.DistanceResult())
                        best = min(best, d)
            assert got[link].distance == pytest.approx(best, abs=1e-12)
        c = [clearance(robot, scene, q, method=m) for m in ("spheres", "loop", "broadphase")]
        assert c[0] == pytest.approx(min(p.distance for p in got.values()), abs=1e-12)
        np.testing.assert_allclose(c, c[0], atol=TOL)


def test_moving_obstacle_is_placed_at_t(tmp_path):
    robot = one_link_robot(tmp_path, '<sphere radius="0.1"/>')

    def pose(t):
        H = np.eye(4)
        H[:3, 3] = [1.0 - 0.5 * t, 0, 0]
        return H

    scene = Scene([Obstacle.sphere(0.1, pose=pose, max_speed=0.5)])
    for t in (0.0, 0.7, 1.4):
        assert clearance(robot, scene, np.zeros(1), t=t) == pytest.approx(1.0 - 0.5 * t - 0.2, abs=TOL)


def test_fcl_nan_answers_raise(monkeypatch, tmp_path):
    robot = one_link_robot(tmp_path, '<sphere radius="0.1"/>')
    scene = Scene([Obstacle.sphere(0.1, pose=np.eye(4) + np.pad(np.array([[1.0], [0], [0]]), ((0, 1), (3, 0))))])
    eng = engine_for(robot, scene)
    eng.set_state(np.zeros(1), 0.0)

    class FakeResult:
        nearest_points = (np.array([np.nan, 0, 0]), np.zeros(3))

    with pytest.raises(CollisionBackendError, match="witness"):
        eng.proximity(0, 0, 0.5, True, FakeResult())
    monkeypatch.setattr(fcl, "distance", lambda *a: float("nan"))
    with pytest.raises(CollisionBackendError, match="non-finite distance"):
        clearance(robot, scene, np.zeros(1))


def test_bad_q(tmp_path):
    robot = one_link_robot(tmp_path, '<sphere radius="0.1"/>')
    with pytest.raises(ShapeError):
        distances(robot, Scene([Obstacle.sphere(0.1)]), np.zeros(2))


def test_self_clearance_excludes_adjacent_links_and_matches_fcl():
    robot = models.robot("planar4")
    # folded back: link3 comes back over link1 (both at z = 0), adjacent pairs always overlap at joints
    d, la, lb = self_clearance(robot, np.array([0.0, 2.5, 2.5, 0.0]))
    assert {la, lb} & {"link1"} and frozenset((la, lb)) not in robot.adjacent_pairs
    objs = robot.collision_objects(np.array([0.0, 2.5, 2.5, 0.0]))
    req = fcl.DistanceRequest(enable_signed_distance=True)
    ref = min(
        fcl.distance(objs[a][0], objs[b][0], req, fcl.DistanceResult())
        for a, b in (("link1", "link3"), ("link1", "link4"), ("link2", "link4"))
    )
    assert d == pytest.approx(ref, abs=GJK_ABS)
    straight, _, _ = self_clearance(robot, np.zeros(4))
    assert straight > 0.0
