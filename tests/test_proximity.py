"""Tests of splineopt.proximity against analytic distances and a brute-force FCL loop."""

from __future__ import annotations

import math

import coal
import fcl
import numpy as np
import pytest
from _oracles import touching_box_pose
from scipy.optimize import minimize
from scipy.spatial import ConvexHull

import splineopt
import splineopt.models as models
from splineopt.errors import CollisionBackendError, ShapeError
from splineopt.geometry.certify import check
from splineopt.geometry.elements import rpy_matrix
from splineopt.geometry.obstacles import Obstacle, Scene
from splineopt.geometry.proximity import engine_for
from splineopt.geometry.queries import clearance, distances, self_clearance
from splineopt.geometry.robot import Robot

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


def _coal_shape(geom, points):
    # the oracle's own coal shapes: primitives by dimension, hulls through coal.Convex of scipy's hull
    if isinstance(geom, fcl.Box):
        return coal.Box(*geom.side)
    if isinstance(geom, fcl.Sphere):
        return coal.Sphere(geom.radius)
    if isinstance(geom, fcl.Capsule):
        return coal.Capsule(geom.radius, geom.lz)
    if isinstance(geom, fcl.Cylinder):
        return coal.Cylinder(geom.radius, geom.lz)
    hull = ConvexHull(points)
    verts, tris = coal.StdVec_Vec3s(), coal.StdVec_Triangle()
    for x in points:
        verts.append(np.asarray(x, float))
    for a, b, c in hull.simplices:
        tris.append(coal.Triangle(int(a), int(b), int(c)))
    return coal.Convex(verts, tris)


def _coal_link_distances(robot, scene, q):
    """Per link, the smallest coal signed distance over its elements and all obstacle pieces."""
    req = coal.DistanceRequest()
    req.gjk_tolerance = req.epa_tolerance = 1e-10
    objs = robot.collision_objects(q)
    out, seen = {}, {}
    for el in robot.elements:
        i = seen.get(el.link, 0)
        seen[el.link] = i + 1
        o = objs[el.link][i]
        ge = _coal_shape(el.geometry, np.asarray(el.points))
        tf = coal.Transform3s(np.asarray(o.getRotation()), np.asarray(o.getTranslation()))
        for ob in scene:
            H = ob.pose()
            for g, pts in zip(ob.pieces, ob.piece_points):
                d = coal.distance(ge, tf, _coal_shape(g, pts), coal.Transform3s(H[:3, :3], H[:3, 3]), req,
                                  coal.DistanceResult())
                out[el.link] = min(out.get(el.link, np.inf), d)
    return out


def test_distances_match_coal_oracle_and_methods_agree():
    rng = np.random.default_rng(RNG_SEED)
    robot = models.robot("arm7")
    for _ in range(8):
        scene = _random_scene(rng, 6)
        q = rng.uniform(robot.lower, robot.upper)
        got = {p.link: p for p in distances(robot, scene, q)}
        want = _coal_link_distances(robot, scene, q)
        for link, p in got.items():
            assert p.distance == pytest.approx(want[link], abs=1e-6)
            if p.distance > 0:  # witnesses consistent with the distance, normal along them
                assert np.linalg.norm(p.point_robot - p.point_obstacle) == pytest.approx(p.distance, abs=1e-9)
                np.testing.assert_allclose(p.normal * p.distance, p.point_robot - p.point_obstacle, atol=1e-9)
        c = [clearance(robot, scene, q, method=m) for m in ("spheres", "loop", "broadphase")]
        assert c[0] == pytest.approx(min(p.distance for p in got.values()), abs=1e-12)
        assert c[1] == pytest.approx(c[0], abs=1e-12)
        # the broadphase reports python-fcl's values: within FCL's GJK error of the exact clearance
        if c[0] > 0:
            assert c[0] - 1e-9 <= c[2] <= c[0] * (1 + GJK_REL) + GJK_ABS


# ---------------------------------------------------------------------------------------------------------
# python-fcl 0.7 inconsistent GJK answer (planar4 box links against a box): coal answers

REPRO_Q = np.array([1.103669, 0.003354, -0.785302, 0.053921])


def _repro_scene():
    H = np.eye(4)
    H[:3, :3] = [[-0.6185029187151422, -0.7857825014218949, 0.0], [0.7857825014218949, -0.6185029187151422, 0.0],
                 [0.0, 0.0, 1.0]]
    H[:3, 3] = [-0.09114990677255462, 0.48980404920452203, 0.0]
    return Scene([Obstacle.box([0.14274230418938905, 0.12891854147867074, 0.3], pose=H, name="box")])


def _project(x, kind, dims):
    """Projection of local points x (3,) onto a box / sphere / cylinder (closed forms)."""
    if kind == "box":
        return np.clip(x, -dims, dims)
    if kind == "sphere":
        n = np.linalg.norm(x)
        return x if n <= dims else x * (dims / n)
    r, h = dims
    rho = np.linalg.norm(x[:2])
    xy = x[:2] if rho <= r else x[:2] * (r / rho)
    return np.r_[xy, np.clip(x[2], -h, h)]


def _slsqp_distance(P, kind, dims, H):
    """min over the convex hull of world points P (m, 3) of the distance to a primitive posed at H (SLSQP)."""
    R, t = H[:3, :3], H[:3, 3]
    L = (P - t) @ R  # local coordinates of the hull vertices

    def f(w):
        x = w @ L
        g = x - _project(x, kind, dims)
        return float(g @ g), 2.0 * (L @ g)

    m = len(P)
    res = minimize(f, np.full(m, 1.0 / m), jac=True, bounds=[(0.0, 1.0)] * m, method="SLSQP",
                   constraints=[{"type": "eq", "fun": lambda w: w.sum() - 1.0, "jac": lambda w: np.ones(m)}],
                   options={"ftol": 1e-16, "maxiter": 1000})
    return math.sqrt(max(res.fun, 0.0))


def _posed_points(robot, q):
    objs = robot.collision_objects(q)
    seen, out = {}, []
    for el in robot.elements:
        i = seen.get(el.link, 0)
        seen[el.link] = i + 1
        o = objs[el.link][i]
        out.append((el.link, np.asarray(el.points) @ np.asarray(o.getRotation()).T + np.asarray(o.getTranslation())))
    return out


def test_reproducer_gives_the_true_distance():
    robot, scene = models.robot("planar4"), _repro_scene()
    box = scene.obstacles[0]
    half = np.asarray(box.pieces[0].side) / 2
    got = {p.link: p for p in distances(robot, scene, REPRO_Q)}
    for link, P in _posed_points(robot, REPRO_Q):
        want = _slsqp_distance(P, "box", half, box.pose())
        assert got[link].distance == pytest.approx(want, abs=1e-6)
    assert got["link2"].distance == pytest.approx(0.1818, abs=1e-4)  # FCL said 0.2558
    # FCL first, coal as second opinion: the inconsistent answer is detected and replaced
    eng = engine_for(robot, scene)
    eng.coal_primary = False
    try:
        lb = eng.set_state(REPRO_Q, 0.0)
        n0 = eng.second_opinions
        e = [el.link for el in robot.elements].index("link2")
        d, known, res = eng.exact(e, 0)
        assert eng.second_opinions == n0 + 1 and known
        assert d == pytest.approx(got["link2"].distance, abs=1e-9)
        assert eng.certified_lower(e, 0, d, res) == pytest.approx(d, abs=1e-7)
        assert lb[e, 0] <= d
    finally:
        eng.coal_primary = True


@pytest.mark.parametrize("name", ["planar4", "arm7"])
def test_random_primitives_match_slsqp_hull_distance(name):
    rng = np.random.default_rng(RNG_SEED + 1)
    robot = models.robot(name)
    checked = 0
    for trial in range(6 if name == "arm7" else 10):
        kinds, obs = [], []
        for i in range(3):
            H = np.eye(4)
            H[:3, :3] = rpy_matrix(rng.uniform(-np.pi, np.pi, 3))
            H[:3, 3] = rng.uniform([-0.9, -0.9, -0.2], [0.9, 0.9, 1.0])
            k = (trial + i) % 3
            if k == 0:
                size = rng.uniform(0.05, 0.4, 3)
                obs.append(Obstacle.box(size, pose=H, name=f"o{i}"))
                kinds.append(("box", size / 2, H))
            elif k == 1:
                r = float(rng.uniform(0.03, 0.2))
                obs.append(Obstacle.sphere(r, pose=H, name=f"o{i}"))
                kinds.append(("sphere", r, H))
            else:
                r, h = (float(v) for v in rng.uniform([0.03, 0.05], [0.2, 0.4]))
                obs.append(Obstacle.cylinder(r, h, pose=H, name=f"o{i}"))
                kinds.append(("cyl", (r, h / 2), H))
        scene = Scene(obs)
        q = rng.uniform(robot.lower, robot.upper)
        got = {p.link: p.distance for p in distances(robot, scene, q)}
        want: dict[str, float] = {}
        for link, P in _posed_points(robot, q):
            c = P.mean(axis=0)
            rad = float(np.linalg.norm(P - c, axis=1).max())
            for kind, dims, H in kinds:
                x = (c - H[:3, 3]) @ H[:3, :3]
                if np.linalg.norm(x - _project(x, kind, dims)) - rad >= want.get(link, np.inf):
                    continue  # a bounding-sphere lower bound: this obstacle cannot be the nearest
                want[link] = min(want.get(link, np.inf), _slsqp_distance(P, kind, dims, H))
        for link, w in want.items():
            if w > 1e-3:  # the oracle is a distance, not a depth
                assert got[link] == pytest.approx(w, abs=1e-6), (trial, link)
                checked += 1
    assert checked >= 15


def test_penetration_depth_of_sphere_in_box_link():
    rng = np.random.default_rng(RNG_SEED + 2)
    robot = models.robot("planar4")
    el = robot.elements[1]
    half = np.asarray(el.geometry.side) / 2
    for _ in range(10):
        q = rng.uniform(robot.lower, robot.upper)
        o = robot.collision_objects(q)[el.link][0]
        R, t = np.asarray(o.getRotation()), np.asarray(o.getTranslation())
        c_loc = rng.uniform(-half, half) * 0.8
        r = float(rng.uniform(0.01, 0.05))
        scene = Scene([Obstacle.sphere(r, pose=np.r_[np.c_[np.eye(3), R @ c_loc + t], [[0, 0, 0, 1]]])])
        depth = float(np.min(half - np.abs(c_loc))) + r  # centre inside the box: nearest face plus radius
        got = {p.link: p for p in distances(robot, scene, q)}[el.link]
        assert got.depth_known and got.distance <= 0.0
        # another link may be nearer; this element's own depth is at least as deep
        assert got.distance == pytest.approx(-depth, abs=1e-6) or got.distance < -depth


def test_check_certifies_the_reproducer_stretch():
    robot, scene = models.robot("planar4"), _repro_scene()
    times = np.linspace(0.0, 1.0, 5)
    pos = REPRO_Q + 0.01 * np.random.default_rng(RNG_SEED).standard_normal((5, 4))
    traj = splineopt.plan(times, pos)
    rep = check(traj, robot, scene, margin=0.01)
    assert rep.certified, rep.reason
    assert rep.min_clearance > 0.01
    assert min(clearance(robot, scene, traj(t)) for t in np.linspace(0.0, 1.0, 201)) > 0.01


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
    # sphere/capsule pairs are closed-form (no backend); a box pair goes to the compiled GJK (declining
    # here, as it does for non-finite data), then coal, then FCL: both answer NaN
    import coal

    from splineopt.geometry import gjk_pairs

    box = Scene([Obstacle.box([0.2, 0.2, 0.2], pose=np.eye(4) + np.pad(np.array([[1.0], [0], [0]]), ((0, 1), (3, 0))))])
    monkeypatch.setattr(gjk_pairs, "distance", lambda *a: None)
    monkeypatch.setattr(gjk_pairs, "exact", lambda *a: None)
    monkeypatch.setattr(fcl, "distance", lambda *a: float("nan"))
    monkeypatch.setattr(coal, "distance", lambda *a: float("nan"))
    with pytest.raises(CollisionBackendError, match="non-finite distance"):
        clearance(robot, box, np.zeros(1))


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


def test_closest_points_of_segments_against_brute_force():
    """The closed form behind sphere/capsule pairs: segment-segment closest points vs a dense grid search,
    including degenerate (point) segments and parallel ones."""
    from splineopt.geometry.kernels import closest_points_of_segments

    rng = np.random.default_rng(5)
    u = np.linspace(0.0, 1.0, 401)
    for case in range(200):
        p1, q1, p2, q2 = rng.normal(size=(4, 3))
        if case % 5 == 0:
            q1 = p1.copy()  # a point
        if case % 7 == 0:
            q2 = p2 + (q1 - p1)  # parallel
        a, b = closest_points_of_segments(p1.tolist(), q1.tolist(), p2.tolist(), q2.tolist())
        got = np.linalg.norm(np.subtract(a, b))
        A = p1 + u[:, None] * (q1 - p1)
        B = p2 + u[:, None] * (q2 - p2)
        brute = np.sqrt(((A[:, None, :] - B[None, :, :]) ** 2).sum(-1)).min()
        assert got <= brute + 1e-12
        assert got >= brute - 2e-2 * max(np.linalg.norm(q1 - p1), np.linalg.norm(q2 - p2), 1e-9)


def test_fcl_path_gives_the_signed_depth_of_a_penetrating_convex_pair(tmp_path):
    """With coal as second opinion only (coal_primary False) a penetrating box pair goes through FCL's
    signed query: the depth is the true one (analytic: two axis-aligned boxes overlapping by 3 cm)."""
    robot = one_link_robot(tmp_path, '<box size="0.2 0.2 0.2"/>', col_xyz=(0.5, 0.0, 0.0))
    H = np.eye(4)
    H[:3, 3] = [0.5 + 0.2 - 0.03, 0.0, 0.0]  # centres 0.17 m apart, half widths 0.1 + 0.1: 3 cm overlap
    scene = Scene([Obstacle.box([0.2, 0.2, 0.2], pose=H, name="b")])
    eng = engine_for(robot, scene)
    eng.coal_primary = False
    eng.set_state(np.zeros(1), 0.0)
    d, known, _ = eng.exact(0, 0)
    assert known and d == pytest.approx(-0.03, abs=2e-3)


@pytest.mark.parametrize("name", ["arm7", "planar4"])
def test_compiled_gjk_answers_as_coal_for_separated_convex_pairs(name):
    """ProximityEngine.exact's first answer for separated convex pairs (splineopt.geometry.gjk_pairs) against
    coal's (the engine's own query): the same distance; witness points that distance apart whose direction
    is the normal and along which the separating-plane bound is the distance (so the certificate built on
    it is as tight as coal's); clearance() the same with the compiled GJK on and off.  Overlapping shapes
    (a sphere or capsule reaching into a link, or hulls that overlap: EPA's depth) are answered too, with
    coal's negative distance, normal and witness points; touching hulls are left to coal."""
    import trimesh

    from splineopt.geometry import gjk_pairs
    from splineopt.geometry.proximity import _GJK

    robot = models.robot(name)
    rng = np.random.default_rng(23)
    hull = trimesh.convex.convex_hull(rng.normal(size=(30, 3)) * [0.08, 0.05, 0.1])
    answered = declined = overlapping = 0
    for trial in range(24):
        H = np.eye(4)
        H[:3, :3] = rpy_matrix(rng.uniform(-np.pi, np.pi, 3))
        H[:3, 3] = rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 0.0 if name == "planar4" else 0.8])
        obstacle = [Obstacle.box([0.2, 0.1, 0.15], pose=H), Obstacle.sphere(0.07, pose=H),
                    Obstacle.capsule(0.05, 0.3, pose=H), Obstacle.from_trimesh(hull, pose=H)][trial % 4]
        scene = Scene([obstacle])
        eng = engine_for(robot, scene)
        q = rng.uniform(robot.lower, robot.upper)
        eng.set_state(q, 0.0)
        rows = gjk_pairs.rows(eng, _GJK)
        assert rows is not None
        for e in range(eng.n_elements):
            for p in range(eng.n_pieces):
                if not rows[e][p]:
                    continue
                ref = eng._coal_exact(e, p)
                got = gjk_pairs.exact(eng, e, p)
                if got is None:
                    declined += 1
                    assert ref is None or ref[0] <= 1e-9, ref
                    continue
                answered += 1
                d, known, res = got
                assert known and ref is not None and d == pytest.approx(ref[0], rel=1e-9, abs=1e-10)
                pr, po = res.nearest_points
                assert np.linalg.norm(pr - po) == pytest.approx(abs(d), rel=1e-9)
                assert np.allclose(res.normal, (pr - po) / d, atol=1e-9)  # pr - po = d n
                if d <= 0.0:  # the shapes overlap: coal's answer is the oracle
                    overlapping += 1
                    assert np.allclose(res.normal, ref[2].normal, atol=1e-6)
                    assert np.allclose(pr, ref[2].nearest_points[0], atol=1e-6)
                    assert np.allclose(po, ref[2].nearest_points[1], atol=1e-6)
                    continue
                assert eng.certified_lower(e, p, d, res) == pytest.approx(d, rel=1e-7, abs=1e-9)
        with_gjk = eng.clearance(q, 0.0)
        eng._fast_rows = False
        assert eng.clearance(q, 0.0) == pytest.approx(with_gjk, rel=1e-9, abs=1e-10)
        eng._fast_rows = None
    assert answered > 50 and overlapping > 3, (answered, overlapping)
    # hulls that touch (a box face through a vertex of a link's hull): left to coal, which finds 0
    q = np.clip(np.linspace(-0.5, 0.6, robot.dof), robot.lower, robot.upper)
    e = len(robot.elements) - 1
    H = touching_box_pose(robot, q, e)
    eng = engine_for(robot, Scene([Obstacle.box([0.1, 0.02, 0.02], pose=H)]))
    eng.set_state(q, 0.0)
    gjk_pairs.rows(eng, _GJK)
    assert gjk_pairs.exact(eng, e, 0) is None
    assert abs(eng._coal_exact(e, 0)[0]) <= 1e-9
