"""Tests of the obstacle-avoidance demo (``splineopt demo``, :mod:`splineopt.demo_avoid`).

The demo runs once per robot into a temporary directory: the 7-joint arm through :func:`demo_avoid.run`
with its defaults, the planar arm through the command line with options.  The clearance of the returned
trajectory is re-derived without FCL: the robot's links are convex hulls of their collision points and the
obstacles are a sphere and an upright cylinder, so the distance of the obstacle's core (the sphere centre;
for the planar arm, the cylinder axis point in the arm's plane) to each hull minus the radius is the exact
clearance.  A hull's face planes give a lower bound of that distance everywhere (max_i n_i·x - b_i); where
the bound does not already exceed the margin the exact distance to the hull surface comes from trimesh.
"""

from __future__ import annotations

import json
import math
import struct

import numpy as np
import pytest
from _oracles import hulls, sphere_clearance

from splineopt import DomainError, MethodError, ModelError, NonFiniteError, cli, models
from splineopt.demo import avoid as demo_avoid
from splineopt.geometry.obstacles import Obstacle, Scene
from splineopt.geometry.queries import clearance
from splineopt.planner import avoid

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: the oracle's grid step on [t_now, t_n] [s]: 1 ms, more than ten times finer than the check's time_tol
#: needs and than the demo's own dense sampling (5 ms)
ORACLE_STEP = 1e-3
#: agreement of the FCL clearance with the analytic one at the obstacle placement [m]
PLACEMENT_TOL = 1e-6


@pytest.fixture(scope="module")
def arm7(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo_arm7")
    return demo_avoid.run(out=out)


@pytest.fixture(scope="module")
def planar4(tmp_path_factory):
    """The planar demo through the command line, with the run's result captured on the way."""
    out = tmp_path_factory.mktemp("demo_planar4")
    captured = []
    original = demo_avoid.run

    def spy(**kwargs):
        captured.append((kwargs, original(**kwargs)))
        return captured[-1][1]

    mp = pytest.MonkeyPatch()
    mp.setattr(demo_avoid, "run", spy)
    try:
        status = cli.main(["demo", "--robot", "planar4", "--margin", "0.03", "--method", "optimal",
                           "--out", str(out), "--quiet"])
    finally:
        mp.undo()
    assert status == 0
    assert len(captured) == 1
    kwargs, result = captured[0]
    assert kwargs == {"out": out, "robot": "planar4", "margin": 0.03, "method": "optimal"}
    return result


@pytest.fixture(params=["arm7", "planar4"])
def demo(request):
    return request.getfixturevalue(request.param)


# -- the oracle ------------------------------------------------------------------------------------------
def _posed_vertices(robot, q):
    objs = robot.collision_objects(q)
    seen: dict[str, int] = {}
    out = []
    for e in robot.elements:
        i = seen.get(e.link, 0)
        seen[e.link] = i + 1
        R, p = np.asarray(objs[e.link][i].getRotation()), np.asarray(objs[e.link][i].getTranslation())
        out.append(np.asarray(e.points) @ R.T + p)
    return np.vstack(out)


def _core(report, z_plane=None):
    ob = report["scene"]["obstacle"]
    c = np.array(ob["centre_m"], float)
    if ob["shape"] == "cylinder":
        c[2] = z_plane
    return c, ob["radius_m"]


def oracle_clearance(robot, element_hulls, core, radius, qs, margin):
    """Exact clearance [m] where it is <= margin, else a lower bound above the margin, for each q in qs."""
    return np.array([sphere_clearance(robot, element_hulls, q, core, radius, margin) for q in qs])


def _load(result):
    return json.loads((result.out / "report.json").read_text(encoding="utf-8"))


# -- files -----------------------------------------------------------------------------------------------
def test_every_file_is_written(demo):
    names = sorted(p.name for p in demo.out.iterdir())
    assert names == sorted(demo_avoid.FILES)
    assert sorted(p.name for p in demo.files) == sorted(demo_avoid.FILES)


def test_pictures_are_real_pngs(demo):
    import matplotlib.image as mpimg

    for name in demo_avoid.FILES:
        if not name.endswith(".png"):
            continue
        raw = (demo.out / name).read_bytes()
        assert raw[:8] == PNG_MAGIC, name
        width, height = struct.unpack(">II", raw[16:24])  # the IHDR chunk
        assert width >= 800 and height >= 400, (name, width, height)
        pixels = mpimg.imread(demo.out / name)
        assert pixels[..., :3].std() > 0.05, f"{name} is (nearly) blank"


# -- the report ------------------------------------------------------------------------------------------
def test_report_says_modified_and_certified(demo):
    rep = _load(demo)
    assert rep["status"] == "MODIFIED"
    assert rep["certified"] is True
    assert rep["reason"] is None
    md = (demo.out / "report.md").read_text(encoding="utf-8")
    assert "| status | **MODIFIED** |" in md
    assert "| certified clear on [t_now, t_n] | yes |" in md
    for name in demo_avoid.FILES:
        if name.endswith(".png"):
            assert f"]({name})" in md


def test_report_matches_the_planner_result(demo):
    rep, res = _load(demo), demo.result
    assert [k["knot"] for k in rep["knots_moved"]] == list(res.modified_knots)
    assert len(rep["knots_moved"]) >= 1
    for row, m in zip(rep["knots_moved"], res.displacements):
        np.testing.assert_array_equal(row["displacement_rad"], m)
        assert row["norm_rad"] == pytest.approx(float(np.linalg.norm(m)), rel=1e-12)
        assert row["norm_deg"] == pytest.approx(math.degrees(float(np.linalg.norm(m))), rel=1e-12)
    np.testing.assert_allclose(rep["max_displacement_per_joint_deg"],
                               np.degrees(np.abs(res.displacements).max(axis=0)), rtol=1e-12)
    assert rep["changed_span_s"] == list(res.changed_span)
    assert set(rep["timings_ms"]) == {"check", "linearise", "qp", "modify", "recheck", "total"}
    assert rep["timings_ms"]["total"] == pytest.approx(1e3 * res.timings["total"], rel=1e-12)
    assert rep["clearance_after"]["avoid_min_m"] == pytest.approx(res.min_clearance, rel=1e-12)
    assert rep["clearance_before"]["check_min_m"] < 0.0 < rep["scene"]["margin_m"]
    assert rep["clearance_after"]["dense_min_m"] >= rep["scene"]["margin_m"]


def test_cli_options_reach_the_demo(planar4):
    rep = _load(planar4)
    assert rep["scene"]["robot"] == "planar4"
    assert rep["scene"]["margin_m"] == 0.03
    assert rep["scene"]["method"] == "optimal"
    assert planar4.result.trajectory.engine == "bspline"


# -- the scene and the avoided trajectory -------------------------------------------------------------------
def test_obstacle_cuts_the_path_shortly_after_t_now(demo):
    """The placement: FCL's clearance at t_hit is -depth, the analytic one agrees, the first conflict of the
    original trajectory starts after t_now and the robot is clear at t_now."""
    st, rep = demo.setup, _load(demo)
    spec = st.spec
    q_hit = st.trajectory(spec.t_hit)
    assert clearance(st.robot, st.scene, q_hit) == pytest.approx(-spec.depth, abs=1e-9)
    core, radius = _core(rep, z_plane=0.0)
    exact = oracle_clearance(st.robot, hulls(st.robot), core, radius, [q_hit], margin=math.inf)
    assert exact[0] == pytest.approx(-spec.depth, abs=PLACEMENT_TOL)
    conflicts = rep["clearance_before"]["conflicts"]
    assert conflicts
    first = min(c["t_start_s"] for c in conflicts)
    assert spec.t_now < first < spec.t_hit
    assert clearance(st.robot, st.scene, st.trajectory(spec.t_now)) > rep["scene"]["margin_m"]


def test_independent_dense_clearance_stays_above_the_margin(demo):
    """A fresh robot, the obstacle rebuilt from report.json, a 1 ms grid and a hull-plane / trimesh oracle."""
    rep = _load(demo)
    robot = models.robot(rep["scene"]["robot"])
    margin = rep["scene"]["margin_m"]
    traj = demo.result.trajectory
    t_now, tn = rep["scene"]["t_now_s"], float(traj.times[-1])
    ts = np.linspace(t_now, tn, int(round((tn - t_now) / ORACLE_STEP)) + 1)
    ob = rep["scene"]["obstacle"]
    if ob["shape"] == "cylinder":  # the planar arm stays within the upright cylinder's height
        for q in traj(ts[::500]):
            zs = _posed_vertices(robot, q)[:, 2]
            assert np.all(np.abs(zs - ob["centre_m"][2]) < 0.5 * ob["length_m"])
    core, radius = _core(rep, z_plane=0.0)
    cl = oracle_clearance(robot, hulls(robot), core, radius, traj(ts), margin)
    assert cl.min() > margin, f"clearance {cl.min()} m at t = {ts[cl.argmin()]} s below the margin {margin} m"
    # and the original trajectory really is in collision on the same grid
    before = oracle_clearance(robot, hulls(robot), core, radius, demo.setup.trajectory(ts), margin)
    assert before.min() < 0.0


def test_the_report_agrees_with_fcl_on_its_own_grid(demo):
    rep = _load(demo)
    st, traj = demo.setup, demo.result.trajectory
    t = rep["clearance_after"]["dense_min_time_s"]
    obstacle = (Obstacle.sphere if rep["scene"]["obstacle"]["shape"] == "sphere" else Obstacle.cylinder)
    ob = rep["scene"]["obstacle"]
    pose = np.eye(4)
    pose[:3, 3] = ob["centre_m"]
    args = (ob["radius_m"],) if ob["shape"] == "sphere" else (ob["radius_m"], ob["length_m"])
    scene = Scene([obstacle(*args, pose=pose)])
    d = clearance(models.robot(st.spec.robot), scene, traj(t), method="loop")
    assert d == pytest.approx(rep["clearance_after"]["dense_min_m"], abs=1e-9)


def test_past_and_outside_the_changed_span_are_untouched(demo):
    old, new = demo.setup.trajectory, demo.result.trajectory
    rep = _load(demo)
    ts = np.linspace(old.times[0], old.times[-1], 4001)
    a, b = demo.result.changed_span
    assert demo.setup.spec.t_now <= a < b <= old.times[-1]
    keep = (ts < demo.setup.spec.t_now) | (ts < a) | (ts > b)  # the changed span is the open (a, b)
    for nu in range(3):
        np.testing.assert_array_equal(new(ts[keep], nu), old(ts[keep], nu))
    # at the span's ends the new pieces start: equal up to rounding (C2 joins)
    ends = np.array([demo.setup.spec.t_now, a, b])
    for nu in range(3):
        np.testing.assert_allclose(new(ends, nu), old(ends, nu), rtol=0, atol=1e-14)
    assert rep["max_change_until_t_now_rad"] == 0.0
    assert rep["max_change_outside_span_rad"] == 0.0
    assert np.abs(new(ts) - old(ts)).max() > 1e-3  # something did change


def test_same_inputs_same_output(arm7):
    st = demo_avoid.setup("arm7")
    np.testing.assert_array_equal(st.centre, arm7.setup.centre)
    res = avoid(st.trajectory, st.robot, st.scene, margin=0.02, t_now=st.spec.t_now)
    ts = np.linspace(0.0, 10.0, 1001)
    np.testing.assert_array_equal(res.trajectory(ts), arm7.result.trajectory(ts))
    assert res.modified_knots == arm7.result.modified_knots


def test_waypoints_are_inside_the_joint_limits():
    for name, spec in demo_avoid.SCENES.items():
        robot = models.robot(name)
        q = np.array(spec.waypoints)
        assert q.shape == (len(spec.times), robot.dof)
        assert np.all(q > robot.lower) and np.all(q < robot.upper)
        assert 8 <= len(spec.times) <= 12
        assert spec.times[0] < spec.t_now < spec.t_hit < spec.times[-1]


def test_engine_follows_the_method():
    assert demo_avoid.engine_for_method(None) == "bspline"
    assert demo_avoid.engine_for_method("optimal") == "bspline"
    assert demo_avoid.engine_for_method("three-point") == "bspline"
    assert demo_avoid.engine_for_method("trig3") == "cubic"
    assert demo_avoid.engine_for_method("local") == "trig3"


# -- bad input ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize(("kwargs", "error", "match"), [
    ({"robot": "ur5"}, ModelError, r"robot must be one of the demo robots \('arm7', 'planar4'\), got 'ur5'"),
    ({"method": "bogus"}, MethodError, r"method must be one of .*'optimal'.*got 'bogus'"),
    ({"margin": -0.01}, DomainError, r"margin must be >= 0"),
    ({"margin": float("nan")}, NonFiniteError, r"margin must be finite"),
])
def test_bad_input_is_rejected_before_anything_is_written(tmp_path, kwargs, error, match):
    out = tmp_path / "never"
    with pytest.raises(error, match=match):
        demo_avoid.run(out=out, **kwargs)
    assert not out.exists()


def test_cli_reports_bad_input(tmp_path, capsys):
    assert cli.main(["demo", "--robot", "ur5", "--out", str(tmp_path / "x"), "--quiet"]) == 1
    assert "robot must be one of the demo robots" in capsys.readouterr().err
