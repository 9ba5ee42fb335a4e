"""Configuration-dependent speed radii (splineopt.geometry.config_radii): sound over the whole step, tighter
than the configuration-independent radii.

Oracle: the element points (hull vertices and random points of the bounding set, as in test_robot) placed by
pinocchio at configurations reached within the step, their distances to every revolute axis, and their
velocities from the robot's own point Jacobians at random joint velocities within the speed bound.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _oracles import erd_share
from test_robot import _element_points, axis_distances, random_q

import splineopt as so
import splineopt.geometry.config_radii as config_radii
import splineopt.models as models
from splineopt.geometry.config_radii import ConfigRadii


@pytest.fixture(params=[True, False], ids=["compiled", "numpy"], autouse=True)
def kernels(request, monkeypatch):
    """Every test runs on both paths: numba's compiled loops and the numpy reference."""
    if request.param:
        pytest.importorskip("numba")
    monkeypatch.setattr(config_radii, "USE_COMPILED", request.param)
    return request.param

ERD = erd_share()

RPR_URDF = """<?xml version="1.0"?>
<robot name="rpr">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" velocity="2.0" effort="10"/>
  </joint>
  <link name="arm">
    <collision><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="j2" type="prismatic">
    <parent link="arm"/><child link="slide"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.2" upper="0.4" velocity="1.0" effort="10"/>
  </joint>
  <link name="slide">
    <collision><origin xyz="0.05 0 0" rpy="0 0 0"/><geometry><box size="0.1 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="j3" type="revolute">
    <parent link="slide"/><child link="hand"/>
    <origin xyz="0.1 0 0" rpy="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="2.0" effort="10"/>
  </joint>
  <link name="hand">
    <collision><origin xyz="0.1 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.2"/></geometry></collision>
  </link>
</robot>
"""


def _robots(tmp_path: Path):
    p = tmp_path / "rpr.urdf"
    p.write_text(RPR_URDF)
    out = [("planar4", models.robot("planar4")), ("arm7", models.robot("arm7")), ("rpr", so.Robot.from_urdf(p))]
    if ERD is not None:
        src = ERD / "example-robot-data" / "robots" / "panda_description" / "urdf" / "panda.urdf"
        out.append(("panda", so.Robot.from_urdf(src, package_dirs=[ERD])))
    return out


def _velocities(robot, local, joint, q, qd, eps=1e-6):
    """Velocities (n, 3) [m/s] of the points ``local`` (n, 3), fixed in the frame of pinocchio joint
    ``joint``, at configuration ``q`` moving at ``qd``: central differences of placements (outside the joint
    limits too)."""
    out = []
    for sign in (1.0, -1.0):
        robot.place(q + sign * eps * qd)
        M = robot.data.oMi[joint]
        out.append(local @ M.rotation.T + M.translation)
    return (out[0] - out[1]) / (2 * eps)


def _global_radii(robot, q, s, h):
    stroke = np.abs(q) + s * h
    R = robot.radii_base.copy()
    for p, v in enumerate(robot.slide_joints.tolist()):
        R = R + stroke[v] * robot.radii_slide[p]
    return R


def test_config_radii_bound_lever_arms_and_point_speeds_over_the_step(tmp_path):
    rng = np.random.default_rng(2027)
    for name, robot in _robots(tmp_path):
        cfg = ConfigRadii.of(robot)
        table = robot._joint_axis_table()
        local = [_element_points(e, rng) for e in robot.elements]
        centres = np.zeros((len(robot.elements), 3))
        checked = 0
        for _ in range(25):
            q = random_q(robot, rng)
            s = rng.uniform(0.0, 2.0, robot.dof)
            h = float(rng.choice([0.0, 0.01, 0.1, 0.4]))
            robot.place(q)
            robot.sphere_centres(centres)
            R = _global_radii(robot, q, s, h)
            Rq = cfg.radii(centres, R, h, s)
            assert np.all(Rq <= R + 1e-15), name
            for _ in range(4):  # configurations reached within the step, joint velocities within s
                q2 = q + rng.uniform(-1, 1, robot.dof) * s * h * rng.uniform(0, 1)
                qd = rng.uniform(-1, 1, robot.dof) * s
                robot.place(q2)
                for k, e in enumerate(robot.elements):
                    if e.joint == 0:
                        continue
                    M = robot.data.oMi[e.joint]
                    pw = local[k] @ M.rotation.T + M.translation
                    for v, dist in axis_distances(robot, table, e.joint, pw):
                        assert dist.max() <= Rq[k, v] * (1 + 1e-9) + 1e-12, (name, k, v)
                        checked += 1
                    # point velocities by central differences along qd (placements outside the limits too)
                    vel = np.linalg.norm(_velocities(robot, local[k], e.joint, q2, qd), axis=1)
                    robot.place(q2)
                    assert vel.max() <= np.abs(qd) @ Rq[k] * (1 + 1e-6) + 1e-9, (name, k)
        assert checked > 0, name


def test_config_radii_are_tighter_than_the_global_ones_on_a_folded_arm():
    robot = models.robot("arm7")
    cfg = ConfigRadii.of(robot)
    rng = np.random.default_rng(5)
    centres = np.zeros((len(robot.elements), 3))
    ratios = []
    for _ in range(40):
        q = random_q(robot, rng)
        robot.place(q)
        robot.sphere_centres(centres)
        s = np.ones(robot.dof)
        R = robot.radii_base
        Rq = cfg.radii(centres, R, 0.005, s)
        ratios.append(float((Rq @ s).sum() / (R @ s).sum()))
    # element speed bounds summed over the elements: the lever arms at the placement are clearly shorter
    assert np.median(ratios) < 0.9, ratios


def test_config_radii_propagate_nan():
    robot = models.robot("planar4")
    cfg = ConfigRadii.of(robot)
    centres = np.full((len(robot.elements), 3), np.nan)
    robot.place(np.zeros(robot.dof))
    Rq = cfg.radii(centres, robot.radii_base, 0.01, np.ones(robot.dof))
    moved = robot.element_moved_by
    assert np.all(np.isnan(Rq[moved & (robot.radii_base > 0)]))


@pytest.mark.parametrize("h", [0.0, 0.05])
def test_check_with_config_radii_keeps_dense_oracle(h):
    """A sweep whose steps come from the configuration radii never certifies a trajectory that a dense
    sampling (fresh scene, 4001 samples) finds inside the margin (h only varies the trajectory)."""
    robot = models.robot("planar4")
    rng = np.random.default_rng(11 + int(100 * h))
    found = 0
    for trial in range(6):
        t = np.linspace(0, 4, 6)
        q = rng.uniform(-1.5, 1.5, (6, robot.dof))
        traj = so.plan(t, q, engine="bspline")
        ts = np.linspace(0, 4, 4001)
        centre = robot.fk(traj(2.0 + h))["link4"][:3, 3] + rng.normal(0, 0.05, 3) * np.array([1, 1, 0])
        pose = np.eye(4)
        pose[:3, 3] = centre
        ob = so.Obstacle.sphere(0.08, pose=pose)
        fresh = so.Scene([so.Obstacle.sphere(0.08, pose=pose.copy())])
        dense = min(so.clearance(robot, fresh, traj(x)) for x in ts)
        rep = so.check(traj, robot, so.Scene([ob]), margin=0.02, self_collision=False)
        if rep.certified:
            assert dense >= 0.02 - 1e-9, (trial, dense)
        found += dense < 0.02
    assert found > 0


def test_normal_speed_bounds_the_motion_along_a_fixed_direction_over_the_step(tmp_path):
    """|n . v| of every element point at configurations reached within the step, for joint velocities within
    s, stays below ConfigRadii.normal_speed (central differences of the placed points); and the bound is
    usually well below the full speed bound."""
    rng = np.random.default_rng(4242)
    ratios = []
    for name, robot in _robots(tmp_path):
        cfg = ConfigRadii.of(robot)
        local = [_element_points(e, rng) for e in robot.elements]
        centres = np.zeros((len(robot.elements), 3))
        for _ in range(20):
            q = random_q(robot, rng)
            s = rng.uniform(0.0, 2.0, robot.dof)
            h = float(rng.choice([0.0, 0.005, 0.05, 0.3]))
            robot.place(q)
            robot.sphere_centres(centres)
            R = cfg.radii(centres, _global_radii(robot, q, s, h), h, s)
            n = rng.normal(size=3)
            n /= np.linalg.norm(n)
            bounds = [cfg.normal_speed(k, n, R, s) for k in range(len(robot.elements))]
            for k in range(len(robot.elements)):
                assert bounds[k] <= float(R[k] @ s) * (1 + 1e-12) + 1e-15
                if float(R[k] @ s) > 0:
                    ratios.append(bounds[k] / float(R[k] @ s))
            for _ in range(4):
                q2 = q + rng.uniform(-1, 1, robot.dof) * s * h * rng.uniform(0, 1)
                qd = rng.uniform(-1, 1, robot.dof) * s
                for k, e in enumerate(robot.elements):
                    if e.joint == 0:
                        continue
                    vn = np.abs(_velocities(robot, local[k], e.joint, q2, qd) @ n)
                    assert vn.max() <= bounds[k] * (1 + 1e-6) + 1e-9, (name, k, vn.max(), bounds[k])
    assert np.median(ratios) < 0.95


def test_compiled_and_numpy_paths_agree(monkeypatch):
    pytest.importorskip("numba")
    rng = np.random.default_rng(77)
    for robot in (models.robot("arm7"), models.robot("planar4")):
        cfg = ConfigRadii.of(robot)
        centres = np.zeros((len(robot.elements), 3))
        for _ in range(30):
            q = random_q(robot, rng)
            s = rng.uniform(0, 2, robot.dof)
            h = float(rng.uniform(0, 0.3))
            robot.place(q)
            robot.sphere_centres(centres)
            n = rng.normal(size=3)
            n /= np.linalg.norm(n)
            got = {}
            for flag in (True, False):
                monkeypatch.setattr(config_radii, "USE_COMPILED", flag)
                R = cfg.radii(centres, robot.radii_base, h, s)
                got[flag] = (R, [cfg.normal_speed(k, n, R, s) for k in range(len(robot.elements))])
            assert np.allclose(got[True][0], got[False][0], rtol=1e-12, atol=1e-12)
            assert np.allclose(got[True][1], got[False][1], rtol=1e-12, atol=1e-12)


def test_loading_the_compiled_loops_never_counts_against_a_budget(monkeypatch):
    """check() and the Planner load the compiled loops before their clocks start: a slow load (0.3 s here)
    leaves a 0.2 s budget untouched."""
    import time

    import splineopt.geometry.certify as certify
    import splineopt.planner.core as core

    config_radii.warm()  # the real loops loaded; the fakes below are slow on their first call only

    def slow_once():
        calls = []

        def fake():
            if not calls:
                time.sleep(0.3)
            calls.append(1)
            return True

        return fake

    monkeypatch.setattr(certify, "warm", slow_once())
    monkeypatch.setattr(core, "warm", slow_once())
    robot = models.robot("planar4")
    traj = so.plan(np.linspace(0, 2, 5), np.linspace(-0.3, 0.3, 5)[:, None] * np.ones(robot.dof), engine="bspline")
    far = np.eye(4)
    far[:3, 3] = [5.0, 5.0, 5.0]
    scene = so.Scene([so.Obstacle.sphere(0.1, pose=far, name="far")])
    rep = so.check(traj, robot, scene, margin=0.02, time_budget=0.2)
    assert rep.certified and not rep.budget_exceeded and rep.compute_time < 0.3
    planner = so.Planner(robot, scene, margin=0.02)
    res = planner.avoid(traj, time_budget=0.2)
    assert res.certified and res.status is so.Status.CLEAR and res.timings["total"] < 0.3



def test_loading_the_trajectorys_compiled_bound_never_counts_against_a_budget(monkeypatch):
    """check(), Planner.prepare and Planner.avoid call the trajectory's warm_up() (the compiled speed bound)
    before their clocks start: a slow first load (0.3 s here) leaves a 0.2 s budget untouched, and the
    compiled bound is in use afterwards."""
    import time

    from splineopt.trajectory import hermite

    robot = models.robot("planar4")
    traj = so.plan(np.linspace(0, 2, 5), np.linspace(-0.3, 0.3, 5)[:, None] * np.ones(robot.dof), engine="bspline")
    far = np.eye(4)
    far[:3, 3] = [5.0, 5.0, 5.0]
    scene = so.Scene([so.Obstacle.sphere(0.1, pose=far, name="far")])
    config_radii.warm()
    real = hermite.use_compiled_bounds

    for call in ("check", "prepare", "avoid"):
        monkeypatch.setattr(hermite, "_kernel", None)  # not loaded yet (and wanted)
        loads = []

        def slow(on=True, loads=loads):
            if on and not loads:
                time.sleep(0.3)
                loads.append(1)
            return real(on)

        monkeypatch.setattr(hermite, "use_compiled_bounds", slow)
        if call == "check":
            rep = so.check(traj, robot, scene, margin=0.02, time_budget=0.2)
            assert rep.certified and not rep.budget_exceeded and rep.compute_time < 0.3
        elif call == "prepare":
            out = so.Planner(robot, scene, margin=0.02).prepare(traj)
            assert out["certified"] and out["compute_time"] < 0.3
        else:
            res = so.Planner(robot, scene, margin=0.02).avoid(traj, time_budget=0.2)
            assert res.certified and res.status is so.Status.CLEAR and res.timings["total"] < 0.3
        assert loads == [1] and hermite._kernel is not None, call
        monkeypatch.setattr(hermite, "use_compiled_bounds", real)
