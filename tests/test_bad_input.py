"""The cross-cutting bad-input catalogue: every public entry point against what a user or a
sensor may feed it.

Each case asserts the exact exception type of the splineopt tree and a fragment of its message (the message
names the argument), or the exact :class:`splineopt.Status` of the planner.  Inputs that are unusual but
legal (a million knots, time scales of 1e-6 s and 1e6 s, a mesh with degenerate faces, an obstacle that
touches a waypoint configuration) are checked against independent oracles: the scaling law of splines, the
planned positions, closed-form point-segment distances of a capsule robot.

The cases of tests/test_trajectory_bad_input.py (plan / evaluation / modify / correction argument checks),
tests/test_robot.py and tests/test_obstacles.py are not repeated here.
"""

from __future__ import annotations

import functools
import json
import math
import re
import tracemalloc

import numpy as np
import pytest
import trimesh

import splineopt as so
from splineopt import io as sio
from splineopt import models

NAN, INF = float("nan"), float("inf")

# a 7-joint problem with non-uniform knots [s] and positions [rad]
T7 = np.array([0.0, 0.7, 1.5, 2.1, 3.0, 3.6, 4.5, 5.2])
Q7 = np.random.default_rng(483).uniform(-1.0, 1.0, (8, 7))

# planar4 waypoints [rad] on uniform knots [s]: the arm sweeps about its base, the joints bend a little
T4 = np.linspace(0.0, 6.0, 7)
Q4 = np.array([[0.0, 0.0, 0.0, 0.0], [0.3, 0.2, 0.1, 0.0], [0.6, 0.4, 0.2, 0.1], [0.9, 0.5, 0.3, 0.2],
               [1.2, 0.4, 0.2, 0.1], [1.5, 0.2, 0.1, 0.0], [1.8, 0.0, 0.0, 0.0]])
#: planar4 link lengths [m] (models/planar4.urdf): joint origins and capsule segments lie along them
LINKS4 = (0.45, 0.40, 0.35, 0.30)


@functools.lru_cache(maxsize=None)
def planar4(collision: str = "convex") -> so.Robot:
    return models.robot("planar4", collision=collision)


@functools.lru_cache(maxsize=None)
def traj7(engine: str = "bspline") -> so.Trajectory:
    return so.plan(T7, Q7, engine=engine)


@functools.lru_cache(maxsize=None)
def traj4(engine: str = "bspline") -> so.Trajectory:
    return so.plan(T4, Q4, engine=engine)


def pose_at(p, R=None) -> np.ndarray:
    H = np.eye(4)
    if R is not None:
        H[:3, :3] = R
    H[:3, 3] = p
    return H


def ball(p, r: float = 0.08, name: str = "ball") -> so.Obstacle:
    return so.Obstacle.sphere(r, pose=pose_at(p), name=name)


def tool(q) -> np.ndarray:
    """Tool position [m] of planar4 at q, from the link lengths (independent of pinocchio)."""
    th = np.cumsum(q)
    return np.array([sum(L * math.cos(a) for L, a in zip(LINKS4, th)),
                     sum(L * math.sin(a) for L, a in zip(LINKS4, th)), 0.0])


def scene_mid() -> so.Scene:
    """A ball on the tool at the middle waypoint."""
    return so.Scene([ball(tool(Q4[3]))])


_URDF = """<?xml version="1.0"?>
<robot name="r"><link name="base"/>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>
<limit lower="{lower}" upper="1" velocity="1" effort="1"/></joint>
<link name="l1"><collision>{origin}<geometry>{geometry}</geometry></collision></link></robot>
"""


@pytest.fixture(scope="module")
def f(tmp_path_factory):
    """Malformed files, by name."""
    d = tmp_path_factory.mktemp("bad_input")
    out = {}

    def put(name, text, binary=False):
        p = d / name
        if binary:
            p.write_bytes(text)
        else:
            p.write_text(text)
        out[name] = p
        return p

    put("empty.stl", b"", binary=True)
    put("points.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
        "property float z\nend_header\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n")
    put("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n")
    put("nan.obj", "v 0 0 0\nv 1 0 0\nv 0 nan 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    # every face degenerate: the vertices lie on the x axis from 0 to 3 m
    put("degenerate.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\nf 1 3 4\n")

    def urdf(name, geometry, origin="", lower="-1"):
        return put(name, _URDF.format(geometry=geometry, origin=origin, lower=lower))

    urdf("missing_mesh.urdf", '<mesh filename="meshes/nope.stl"/>')
    urdf("missing_package_mesh.urdf", '<mesh filename="package://nopkg/meshes/nope.stl"/>')
    urdf("empty_mesh.urdf", f'<mesh filename="{out["empty.stl"]}"/>')
    urdf("points_mesh.urdf", f'<mesh filename="{out["points.obj"]}"/>')
    urdf("nan_mesh.urdf", f'<mesh filename="{out["nan.obj"]}"/>')
    urdf("degenerate_mesh.urdf", f'<mesh filename="{out["degenerate.obj"]}"/>')
    urdf("nan_origin.urdf", '<box size="0.1 0.1 0.1"/>', origin='<origin xyz="0 nan 0"/>')
    urdf("nan_limit.urdf", '<box size="0.1 0.1 0.1"/>', lower="nan")
    put("empty.urdf", "")

    traj = traj4().modify(3, [0.1, -0.05, 0.0, 0.02])
    sio.save(d / "good.json", traj)
    good = json.loads((d / "good.json").read_text())
    put("bad.json", '{"format": "splineopt/1", "kind": ')
    put("nan.json", (d / "good.json").read_text().replace(repr(float(T4[2])), "NaN", 1))
    put("decreasing.json", json.dumps({**good, "times": good["times"][::-1]}))
    rec = dict(good["modifications"][0], knots=[70])
    put("bad_knot.json", json.dumps({**good, "modifications": [rec]}))
    jt = traj.to_joint_trajectory(dt=0.5)
    sio.save(d / "good.csv", jt)
    lines = (d / "good.csv").read_text().splitlines()
    cells = lines[3].split(",")
    put("empty.csv", "")
    put("nan.csv", "\n".join(lines[:3] + [",".join([cells[0], "nan"] + cells[2:])] + lines[4:]) + "\n")
    put("binary.csv", bytes(range(256)), binary=True)
    put("traj.yaml", "format: splineopt/1\n")
    out["dir"] = d
    return out


def _moving(fn, name="mover"):
    return so.Obstacle.sphere(0.05, pose=fn, max_speed=1.0, name=name)


def _nan_after_half(t):
    return pose_at([2.0, 0.0, 0.0]) if t < 0.5 else np.full((4, 4), NAN)


def _shear(t):
    H = np.eye(4)
    H[0, 1] = 0.2
    return H


SHEAR = np.eye(4)
SHEAR[0, 1] = 0.1
REFLECT = np.diag([1.0, -1.0, 1.0, 1.0])
POSE_NAN = pose_at([0.0, NAN, 0.0])
POSE_INF = pose_at([0.0, 0.0, 0.0], R=np.diag([1.0, INF, 1.0]))
Q_OK = np.zeros(4)


def _m7(**where):
    """A (2, 7) displacement [rad] with the given entries (e.g. e1_1=nan)."""
    m = np.full((2, 7), 0.01)
    for k, v in where.items():
        i, j = (int(x) for x in k[1:].split("_"))
        m[i, j] = v
    return m


# id, call(f), exception type, message fragment (regex)
CASES = [
    # -- plan ------------------------------------------------------------------------------------------------
    ("plan: reversed times", lambda f: so.plan(T7[::-1], Q7), so.KnotError, r"strictly increasing.*decreasing"),
    ("plan: last knot repeated", lambda f: so.plan(np.r_[T7[:-1], T7[-2]], Q7, engine="trig4"), so.KnotError,
     r"times\[6\].*times\[7\].*duplicated"),
    ("plan: 1e-12 s gap mid-trajectory", lambda f: so.plan(np.r_[T7[:4], T7[3] + 1e-12, T7[5:]], Q7,
                                                           engine="cubic"),
     so.KnotError, r"interval of 1e-12 s between knots 3 and 4"),
    ("plan: 1e-6 s steps at t = 1e12 s round to duplicates", lambda f: so.plan(1e12 + 1e-6 * np.arange(8), Q7),
     so.KnotError, r"strictly increasing.*duplicated"),
    ("plan: inf time", lambda f: so.plan(np.r_[T7[:-1], INF], Q7, engine="trig3"), so.NonFiniteError,
     r"times must be finite"),
    ("plan: NaN in one joint of one knot", lambda f: so.plan(T7, np.where(np.eye(8, 7, -3) > 0, NAN, Q7)),
     so.NonFiniteError, r"positions must be finite.*\(3, 0\)"),
    ("plan: complex positions (imaginary part would be dropped)", lambda f: so.plan(T7, Q7 + 1e-3j),
     so.ShapeError, r"positions"),
    # -- evaluation ------------------------------------------------------------------------------------------
    ("eval: t = inf", lambda f: traj7()(INF), so.NonFiniteError, r"t must be finite"),
    ("eval: NaN among the times", lambda f: traj7("trig4")(np.array([0.0, NAN, 1.0])), so.NonFiniteError,
     r"t must be finite"),
    ("eval: nu = NaN", lambda f: traj7()(1.0, nu=NAN), so.InputError, r"nu must be an integer"),
    ("speed_bound: NaN start", lambda f: traj7().speed_bound(NAN, 1.0), so.NonFiniteError, r"t_start"),
    ("knots_affecting: NaN start", lambda f: traj7().knots_affecting(NAN, 1.0), so.NonFiniteError, r"t_start"),
    ("to_joint_trajectory: dt = NaN", lambda f: traj7().to_joint_trajectory(dt=NAN), so.NonFiniteError,
     r"dt must be finite"),
    # -- modify / correction ---------------------------------------------------------------------------------
    ("modify: NaN in the second knot's displacement", lambda f: traj7().modify([2, 5], _m7(e1_1=NAN)),
     so.NonFiniteError, r"m must be finite.*\(1, 1\)"),
    ("modify: inf displacement, trig4", lambda f: traj7("trig4").modify(3, np.r_[INF, np.zeros(6)]),
     so.NonFiniteError, r"m must be finite"),
    ("modify: t_now = NaN", lambda f: traj7("cubic").modify(4, np.full(7, 0.01), t_now=NAN), so.NonFiniteError,
     r"t_now must be finite"),
    ("modify: t_now = -inf", lambda f: traj7().modify(4, np.full(7, 0.01), t_now=-INF), so.NonFiniteError,
     r"t_now must be finite"),
    ("modify: knot index NaN", lambda f: traj7().modify(NAN, np.full(7, 0.01)), so.InputError,
     r"i must be a knot index"),
    ("correction: t_now = inf", lambda f: traj7().correction(4, t_now=INF), so.NonFiniteError,
     r"t_now must be finite"),
    ("correction: window = NaN", lambda f: traj7().correction(4, window=NAN), so.InputError, r"window must be"),
    # -- Robot.from_urdf -------------------------------------------------------------------------------------
    ("urdf: missing mesh", lambda f: so.Robot.from_urdf(f["missing_mesh.urdf"]), so.ModelError,
     r"link 'l1', collision 0: mesh file not found: 'meshes/nope\.stl'"),
    ("urdf: missing package:// mesh", lambda f: so.Robot.from_urdf(f["missing_package_mesh.urdf"]),
     so.ModelError, r"link 'l1'.*mesh file not found: 'package://nopkg/meshes/nope\.stl'"),
    ("urdf: empty mesh file", lambda f: so.Robot.from_urdf(f["empty_mesh.urdf"]), so.ModelError,
     r"link 'l1'.*no faces"),
    ("urdf: mesh of points only", lambda f: so.Robot.from_urdf(f["points_mesh.urdf"], collision="mesh"),
     so.ModelError, r"link 'l1'.*no faces"),
    ("urdf: mesh with a NaN vertex", lambda f: so.Robot.from_urdf(f["nan_mesh.urdf"], collision="capsule"),
     so.ModelError, r"link 'l1'.*non-finite"),
    ("urdf: mesh of degenerate faces (convex)", lambda f: so.Robot.from_urdf(f["degenerate_mesh.urdf"]),
     so.ModelError, r"link 'l1'.*flat or degenerate"),
    ("urdf: NaN origin", lambda f: so.Robot.from_urdf(f["nan_origin.urdf"]), so.ModelError,
     r"<origin> must have 3 finite xyz and rpy"),
    ("urdf: NaN joint limit", lambda f: so.Robot.from_urdf(f["nan_limit.urdf"]), so.ModelError,
     r"nan_limit\.urdf"),
    ("urdf: empty file", lambda f: so.Robot.from_urdf(f["empty.urdf"]), so.ModelError, r"not well-formed XML"),
    # -- Obstacle.* ------------------------------------------------------------------------------------------
    ("obstacle: empty STL", lambda f: so.Obstacle.from_file(f["empty.stl"]), so.ModelError,
     r"obstacle 'empty'.*no faces"),
    ("obstacle: PLY of points only", lambda f: so.Obstacle.from_file(f["points.ply"]), so.ModelError,
     r"obstacle 'points'.*no faces"),
    ("obstacle: OBJ with a NaN vertex", lambda f: so.Obstacle.from_file(f["nan.obj"], decompose="none"),
     so.ModelError, r"obstacle 'nan'.*non-finite"),
    ("obstacle: a point cloud", lambda f: so.Obstacle.from_trimesh(trimesh.PointCloud(np.eye(3))),
     so.ModelError, r"expected a triangle mesh, got PointCloud"),
    ("obstacle: sheared pose", lambda f: so.Obstacle.box([0.1, 0.2, 0.3], pose=SHEAR), so.ModelError,
     r"not orthonormal"),
    ("obstacle: reflecting pose", lambda f: so.Obstacle.sphere(0.1, pose=REFLECT), so.ModelError,
     r"determinant 1"),
    ("obstacle: NaN in the pose", lambda f: so.Obstacle.cylinder(0.1, 0.2, pose=POSE_NAN), so.NonFiniteError,
     r"pose must be finite"),
    ("obstacle: inf in the pose", lambda f: so.Obstacle.capsule(0.1, 0.2, pose=POSE_INF), so.NonFiniteError,
     r"pose must be finite"),
    ("obstacle: moving pose sheared at t = 0", lambda f: _moving(_shear), so.ModelError,
     r"pose\(0\.0\) of obstacle 'mover'.*not orthonormal"),
    ("obstacle: infinite radius", lambda f: so.Obstacle.sphere(INF), so.NonFiniteError, r"radius must be finite"),
    ("obstacle: NaN edge length", lambda f: so.Obstacle.box([0.1, NAN, 0.1]), so.NonFiniteError,
     r"size must be finite"),
    # -- Scene -----------------------------------------------------------------------------------------------
    ("scene: a string among the obstacles", lambda f: so.Scene([ball([1, 0, 0]), "wall"]), so.InputError,
     r"obstacles\[1\] must be an Obstacle"),
    ("scene: not a sequence", lambda f: so.Scene(3), so.InputError, r"obstacles"),
    ("scene.set_pose: sheared", lambda f: scene_mid().set_pose("ball", SHEAR), so.ModelError, r"not orthonormal"),
    ("scene.set_pose: inf", lambda f: scene_mid().set_pose("ball", POSE_INF), so.NonFiniteError,
     r"pose must be finite"),
    ("scene.set_pose: unknown name", lambda f: scene_mid().set_pose("wall", np.eye(4)), so.InputError,
     r"name must be one of the scene's obstacles"),
    # -- distances / clearance -------------------------------------------------------------------------------
    ("distances: NaN joint", lambda f: so.distances(planar4(), scene_mid(), [0.0, NAN, 0.0, 0.0]),
     so.NonFiniteError, r"q must be finite"),
    ("clearance: inf joint", lambda f: so.clearance(planar4(), scene_mid(), [INF, 0.0, 0.0, 0.0]),
     so.NonFiniteError, r"q must be finite"),
    ("distances: t = NaN", lambda f: so.distances(planar4(), scene_mid(), Q_OK, t=NAN), so.NonFiniteError,
     r"t must be finite"),
    ("distances: moving pose NaN at t = 1", lambda f: so.distances(planar4(), [_moving(_nan_after_half)], Q_OK,
                                                                     t=1.0),
     so.NonFiniteError, r"pose\(1\.0\) of obstacle 'mover' must be finite"),
    ("distances: robot given by name", lambda f: so.distances("planar4", scene_mid(), Q_OK), so.InputError,
     r"robot must be a splineopt\.Robot"),
    ("clearance: beyond a joint limit", lambda f: so.clearance(planar4(), scene_mid(), [0.0, 0.0, 2.7, 0.0]),
     so.DomainError, r"q\[2\] = 2\.7 is outside the limits"),
    # -- check -----------------------------------------------------------------------------------------------
    ("check: margin NaN", lambda f: so.check(traj4(), planar4(), scene_mid(), margin=NAN), so.NonFiniteError,
     r"margin must be finite"),
    ("check: t_span with NaN", lambda f: so.check(traj4(), planar4(), scene_mid(), t_span=(NAN, 2.0)),
     so.DomainError, r"t_span must be finite"),
    ("check: time_tol inf", lambda f: so.check(traj4(), planar4(), scene_mid(), time_tol=INF),
     so.NonFiniteError, r"time_tol must be finite"),
    ("check: 7-joint trajectory, 4-joint robot", lambda f: so.check(traj7(), planar4(), scene_mid()),
     so.ShapeError, r"traj\.dof = 7 does not match robot\.dof = 4"),
    # -- avoid / Planner -------------------------------------------------------------------------------------
    ("avoid: margin inf", lambda f: so.avoid(traj4(), planar4(), scene_mid(), margin=INF), so.NonFiniteError,
     r"margin must be finite"),
    ("avoid: t_now NaN", lambda f: so.avoid(traj4(), planar4(), scene_mid(), t_now=NAN), so.NonFiniteError,
     r"t_now must be finite"),
    ("avoid: NaN velocity limit", lambda f: so.avoid(traj4(), planar4(), scene_mid(),
                                                     limits=so.Limits(velocity=[1.0, NAN, 1.0, 1.0])),
     so.NonFiniteError, r"limits\.velocity must be finite"),
    ("avoid: traj is an array", lambda f: so.avoid(Q4, planar4(), scene_mid()), so.InputError,
     r"traj must be a splineopt\.Trajectory"),
    ("avoid: unknown method", lambda f: so.avoid(traj4(), planar4(), scene_mid(), method="bogus"),
     so.MethodError, r"method must be one of"),
    ("avoid: unknown criterion", lambda f: so.avoid(traj4(), planar4(), scene_mid(), criterion="L1"),
     so.MethodError, r"criterion must be one of"),
    ("avoid: window NaN", lambda f: so.avoid(traj4(), planar4(), scene_mid(), window=NAN), so.InputError,
     r"window must be"),
    ("planner.prepare: 7-joint trajectory, 4-joint robot", lambda f: so.Planner(planar4(), scene_mid()).prepare(
        traj7()), so.ShapeError, r"traj has 7 joints but the robot has 4"),
    ("planner: inf weight", lambda f: so.Planner(planar4(), scene_mid(), weights=[1.0, INF, 1.0, 1.0]),
     so.NonFiniteError, r"weights must be finite"),
    ("planner.move_obstacle: reflecting pose", lambda f: so.Planner(planar4(), scene_mid()).move_obstacle(
        "ball", REFLECT), so.ModelError, r"determinant 1"),
    ("planner.avoid: time_budget NaN", lambda f: so.Planner(planar4(), scene_mid()).avoid(traj4(),
                                                                                          time_budget=NAN),
     so.NonFiniteError, r"time_budget must be finite"),
    # -- io --------------------------------------------------------------------------------------------------
    ("io.load: truncated JSON", lambda f: sio.load(f["bad.json"]), so.FileFormatError, r"not a valid JSON file"),
    ("io.load: NaN literal in JSON", lambda f: sio.load(f["nan.json"]), so.FileFormatError, r"NaN"),
    ("io.load: saved times reversed", lambda f: sio.load(f["decreasing.json"]), so.FileFormatError,
     r"plan inputs are not accepted.*strictly increasing"),
    ("io.load: history names knot 70 of 6", lambda f: sio.load(f["bad_knot.json"]), so.FileFormatError,
     r"modifications\[0\] cannot be replayed.*0\.\.6, got 70"),
    ("io.load: empty CSV", lambda f: sio.load(f["empty.csv"]), so.FileFormatError, r"empty file"),
    ("io.load: NaN in a CSV cell", lambda f: sio.load(f["nan.csv"]), so.FileFormatError,
     r"line 4: positions must be finite"),
    ("io.load: binary CSV", lambda f: sio.load(f["binary.csv"]), so.FileFormatError, r"not a readable CSV"),
    ("io.load: unknown suffix", lambda f: sio.load(f["traj.yaml"]), so.InputError, r"must end in \.json or \.csv"),
    ("io.save: Trajectory as CSV", lambda f: sio.save(f["dir"] / "t.csv", traj4()), so.InputError,
     r"a Trajectory is saved as \.json"),
]


@pytest.mark.parametrize("case_id,call,exc,match", CASES, ids=[c[0] for c in CASES])
def test_bad_input(f, case_id, call, exc, match):
    with pytest.raises(so.SplineoptError) as info:  # a bare ValueError / TypeError must not leak
        call(f)
    assert type(info.value) is exc, f"{type(info.value).__name__}: {info.value}"
    assert re.search(match, str(info.value)), str(info.value)
    if issubclass(exc, so.InputError):
        assert isinstance(info.value, ValueError)


def test_catalogue_size():
    assert len(CASES) + len(STATUS_CASES) + 3 * 3 + 2 >= 40


# -- the planner's statuses -------------------------------------------------------------------------------
STATUS_CASES = [
    # id, scene, avoid() options, status
    ("obstacle at the start", lambda: so.Scene([ball(tool(Q4[0]))]), {}, so.Status.START_IN_COLLISION),
    ("obstacle at the goal", lambda: so.Scene([ball(tool(Q4[-1]))]), {}, so.Status.GOAL_IN_COLLISION),
    ("unreachable margin of 5 m", scene_mid, dict(margin=5.0), so.Status.START_IN_COLLISION),
    ("obstacle ahead of t_now, robot already inside", scene_mid, dict(t_now=3.0), so.Status.START_IN_COLLISION),
    ("velocity limits no fix can respect", scene_mid, dict(limits=so.Limits(velocity=np.full(4, 1e-3))),
     so.Status.INFEASIBLE),
    ("empty scene", lambda: so.Scene([]), {}, so.Status.CLEAR),
]


@pytest.mark.parametrize("case_id,scene,options,status", STATUS_CASES, ids=[c[0] for c in STATUS_CASES])
def test_avoid_status(case_id, scene, options, status):
    traj = traj4()
    before = traj(np.linspace(0.0, 6.0, 61))
    res = so.avoid(traj, planar4(), scene(), **options)
    assert res.status is status, (res.status, res.reason)
    assert res.ok == (status in (so.Status.CLEAR, so.Status.MODIFIED))
    if not res.ok:
        assert not res.certified and res.reason
    np.testing.assert_array_equal(traj(np.linspace(0.0, 6.0, 61)), before)  # the input is never changed


# -- an obstacle exactly touching a waypoint configuration -----------------------------------------------
def _capsule_segments(q) -> list[tuple[np.ndarray, np.ndarray]]:
    """World segments [m] of planar4's capsules at q, from the link lengths (no pinocchio, no FCL)."""
    segs, p, th = [], np.zeros(3), 0.0
    for L, qj in zip(LINKS4, q):
        th += qj
        e = p + L * np.array([math.cos(th), math.sin(th), 0.0])
        segs.append((p, e))
        p = e
    return segs


def _exact_clearance(q, centre, rs: float) -> float:
    """Closed-form distance [m] of planar4 (capsule mode) at q to a sphere (centre, rs)."""
    rc = planar4("capsule").elements[0].geometry.radius
    best = math.inf
    for a, b in _capsule_segments(q):
        ab = b - a
        s = min(max(float((centre - a) @ ab / (ab @ ab)), 0.0), 1.0)
        best = min(best, float(np.linalg.norm(centre - (a + s * ab))) - rc - rs)
    return best


RS = 0.05  # radius of the touching sphere [m]


def _touching(q, delta: float) -> np.ndarray:
    """Centre of a sphere at distance ``delta`` [m] beyond the tool end cap of planar4 (capsule mode) at q."""
    rc = planar4("capsule").elements[0].geometry.radius
    th = float(np.sum(q))
    axis = np.array([math.cos(th), math.sin(th), 0.0])
    return tool(q) + axis * (rc + RS + delta)


@pytest.mark.parametrize("delta", [0.0, 1e-12, -1e-12], ids=["d=0", "d=+1e-12", "d=-1e-12"])
@pytest.mark.parametrize("knot,status", [(0, so.Status.START_IN_COLLISION), (3, so.Status.MODIFIED),
                                         (6, so.Status.GOAL_IN_COLLISION)], ids=["start", "middle", "goal"])
def test_obstacle_touching_a_waypoint(knot, status, delta):
    robot = planar4("capsule")
    traj = traj4()
    centre = _touching(Q4[knot], delta)
    assert abs(_exact_clearance(Q4[knot], centre, RS) - delta) < 1e-15  # the placement itself
    margin = 0.02
    res = so.avoid(traj, robot, so.Scene([so.Obstacle.sphere(RS, pose=pose_at(centre))]), margin=margin)
    assert res.status is status, (res.status, res.reason)
    if status is so.Status.MODIFIED:
        # re-checked in closed form at 4001 samples: the certificate holds
        ts = np.linspace(0.0, 6.0, 4001)
        got = min(_exact_clearance(q, centre, RS) for q in res.trajectory(ts))
        assert got >= margin - 1e-12, got
        assert res.certified and res.min_clearance >= margin


@pytest.mark.parametrize("knot,status", [(0, so.Status.START_IN_COLLISION), (3, so.Status.MODIFIED),
                                         (6, so.Status.GOAL_IN_COLLISION)], ids=["start", "middle", "goal"])
def test_penetration_of_1e12_with_zero_margin(knot, status):
    """Margin 0: a penetration of 1e-12 m is a collision, and must be reported as one."""
    centre = _touching(Q4[knot], -1e-12)
    res = so.avoid(traj4(), planar4("capsule"), so.Scene([so.Obstacle.sphere(RS, pose=pose_at(centre))]),
                   margin=0.0)
    assert res.status is status, (res.status, res.reason)
    if status is so.Status.MODIFIED:
        ts = np.linspace(0.0, 6.0, 4001)
        assert min(_exact_clearance(q, centre, RS) for q in res.trajectory(ts)) >= 0.0


@pytest.mark.parametrize("knot", [0, 3, 6], ids=["start", "middle", "goal"])
def test_clearance_sign_at_1e12_penetration(knot):
    """The signed distance of a sphere penetrating a capsule by 1e-12 m is not positive (documented: FCL
    returns the penetration depth as a negative distance for primitives)."""
    centre = _touching(Q4[knot], -1e-12)
    got = so.clearance(planar4("capsule"), so.Scene([so.Obstacle.sphere(RS, pose=pose_at(centre))]), Q4[knot])
    assert got <= 0.0, got


@pytest.mark.parametrize("knot", [0, 6], ids=["start", "goal"])
def test_clear_by_1e12_with_zero_margin_is_never_reported_safe_uncertified(knot):
    """1e-12 m from the obstacle at a fixed end with margin 0: whatever the planner answers, it does not
    claim a certificate it cannot have unless the closed-form clearance agrees."""
    centre = _touching(Q4[knot], 1e-12)
    res = so.avoid(traj4(), planar4("capsule"), so.Scene([so.Obstacle.sphere(RS, pose=pose_at(centre))]),
                   margin=0.0)
    if res.ok:
        ts = np.linspace(0.0, 6.0, 4001)
        assert min(_exact_clearance(q, centre, RS) for q in res.trajectory(ts)) >= 0.0
    else:
        assert res.status in (so.Status.INFEASIBLE, so.Status.CHECK_FAILED), res.status
        assert not res.certified


# -- unusual but legal input ------------------------------------------------------------------------------
def test_a_million_knots():
    """plan() and modify() on 10^6 + 1 knots work, and memory stays proportional to the data (their speed is
    measured in benchmarks/, not asserted here)."""
    n = 1_000_000
    rng = np.random.default_rng(7)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.5, 1.5, n)]) * 1e-3
    q = rng.normal(size=(n + 1, 2))
    tracemalloc.start()
    try:
        traj = so.plan(t, q, engine="bspline")
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # the coefficients alone take n * 4 * 2 * 8 B = 64 MB; allow the banded solve's workspace on top
    assert peak < 12 * 64e6, peak
    k = rng.integers(0, n + 1, 2000)
    np.testing.assert_allclose(traj(t[k]), q[k], rtol=0, atol=1e-12 * np.abs(q).max())
    new = traj.modify(n // 2, [0.3, -0.2])
    ta, tb = new.changed_span
    np.testing.assert_allclose(new(t[n // 2]), q[n // 2] + [0.3, -0.2], rtol=0, atol=1e-12)
    far = np.r_[t[:1000], t[-1000:], t[n // 2 - 2000 : n // 2 - 10], t[n // 2 + 10 : n // 2 + 2000]]
    far = far[(far < ta) | (far > tb)]
    np.testing.assert_array_equal(new(far), traj(far))


@pytest.mark.parametrize("engine", so.ENGINES)
@pytest.mark.parametrize("scale", [1e-6, 1e6], ids=["1e-6 s", "1e6 s"])
def test_time_scales(engine, scale):
    """Knot times multiplied by s: q_s(s u) = q_1(u) and q_s^(nu)(s u) = s^-nu q_1^(nu)(u) (end velocities
    divided by s), before and after a modification."""
    rng = np.random.default_rng(11)
    v0, vn = rng.normal(size=7), rng.normal(size=7)
    ref = so.plan(T7, Q7, engine=engine, v0=v0, vn=vn)
    big = so.plan(T7 * scale, Q7, engine=engine, v0=v0 / scale, vn=vn / scale)
    u = np.linspace(T7[0], T7[-1], 301)
    m = np.linspace(-0.05, 0.05, 7)
    for a, b in ((ref, big), (ref.modify(4, m), big.modify(4, m))):
        for nu in range(4 if engine == "trig4" else 3):
            want = a(u, nu)
            np.testing.assert_allclose(b(np.minimum(u * scale, b.times[-1]), nu) * scale**nu, want, rtol=0,
                                       atol=1e-9 * max(np.abs(want).max(), 1.0))


def test_degenerate_face_mesh_is_a_segment_obstacle(f):
    """A mesh whose faces all have zero area (its vertices on a line) is kept as a BVH "mesh" obstacle; its
    distances are those of the segment."""
    ob = so.Obstacle.from_file(f["degenerate.obj"], pose=pose_at([0.0, 0.5, 0.0]), decompose="none")
    assert ob.kind == "mesh" and not ob.depth_known
    # planar4 straight along x at q = 0: every box link spans y in [-0.03, 0.03], the segment lies at y = 0.5
    assert so.clearance(planar4(), so.Scene([ob]), Q_OK) == pytest.approx(0.47, abs=1e-9)
