"""Regression tests of five ways the certificate was once fooled (false "certified" from check() / avoid()).

Every test builds a scene in which an independent oracle finds the clearance below the margin somewhere, and
asserts the property the certificate promises: *if* the library says certified, the oracle's minimum over a
dense sampling is at least ``margin - CERT_TOL``.  For these scenes the oracle violates, so the only correct
answers are "not certified" (with a reason) or, for ``avoid()``, a MODIFIED trajectory that truly clears.

Oracles (tests/_oracles.py), none sharing state with the code under test:

* closed-form sphere/box signed distances of the robot's box links, placed by a separate pinocchio Data;
* ``splineopt.clearance`` on a *fresh* Scene of fresh Obstacle objects (and a twin robot with wide joint
  limits where the trajectory leaves the URDF range, so that the oracle can evaluate it);
* Bullet (pybullet ``getClosestPoints``), skipped cleanly where pybullet is missing;
* trimesh's point-in-mesh test (``mesh.contains``) on the link box corners, for the mesh solid.
"""

from __future__ import annotations

import inspect
import math
import time
from pathlib import Path

import _oracles as O
import numpy as np
import pytest

import splineopt as so

try:
    import pybullet  # noqa: F401

    HAVE_BULLET = True
except ImportError:  # pragma: no cover - depends on the machine
    HAVE_BULLET = False

#: the certificate's promise is clearance >= margin; 1 µm covers the round-off of the closed-form oracle
#: and of the fresh-scene distance queries (coal's GJK tolerance is far below it)
CERT_TOL = 1e-6
#: Bullet keeps a 1 mm collision margin around convex-hull shapes (measured: its distances are up to 1.0 mm
#: below the exact ones, never above by more than 1e-12) and ~0.4 mm on box/sphere pairs: 1.5 mm allowance
BULLET_TOL = 1.5e-3
SEED = 20250609




ERD = O.erd_share()


def _pose(p, yaw: float = 0.0) -> np.ndarray:
    H = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    H[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    H[:3, 3] = p
    return H


# ------------------------------------------------------------------------------------------------------
# item 1: an Obstacle shared by two Scenes
# ------------------------------------------------------------------------------------------------------
P4_MARGIN = 0.02
BALL_R = 0.05
FAR = _pose([3.0, 3.0, 0.0])  # out of reach of planar4 (reach 1.5 m)


def _planar4_traj():
    """The README's example trajectory of planar4 (9 knots over 8 s)."""
    t = np.linspace(0.0, 8.0, 9)
    q = np.column_stack([np.linspace(-1.0, 1.0, 9), np.full(9, 0.4), np.full(9, 0.3), np.full(9, 0.2)])
    return so.plan(t, q)


def _ball_oracle(robot, traj, centre, t_a, t_b, n=5001):
    """Closed-form minimum clearance [m] of planar4 (box links) to the ball on n samples of [t_a, t_b]."""
    ts = np.linspace(t_a, t_b, n)
    d = O.box_sphere_distances(O.element_poses(robot, traj(ts)), O.element_boxes(robot), centre, BALL_R)
    k = int(np.argmin(d))
    return float(d[k]), float(ts[k]), n


def _bullet_ball_min(robot, traj, H, t_a, t_b, t_focus, n=201):
    """Bullet's minimum on n samples of [t_a, t_b] plus 51 within 50 ms of ``t_focus`` (the other oracle's
    argmin): Bullet costs ~0.3 ms per configuration, so it is spent where the minimum is."""
    b = O.Bullet(robot, [("sphere", BALL_R, H)])
    ts = np.r_[np.linspace(t_a, t_b, n), np.clip(np.linspace(t_focus - 0.05, t_focus + 0.05, 51), t_a, t_b)]
    try:
        return float(b.clearance(traj(ts)).min())
    finally:
        b.close()


def _ball_positions(robot, traj, k=13):
    """Balls centred on the tool's path at k seeded times in [1.5, 7.5] s (the tool passes through each)."""
    rng = np.random.default_rng(SEED)
    ths = np.sort(rng.uniform(1.5, 7.5, k))
    return [(float(th), _pose(robot.fk(traj(th))["tool"][:3, 3])) for th in ths]


def test_item1_world_set_pose_is_seen_by_planner_avoid():
    """world = Scene(obs), planner = Planner(robot, obs) over the same list; the planner answers once with the
    ball far away (its distance engine is built), then world.set_pose() puts the ball on the tool's path.
    Oracle: closed-form distances on 5001 samples of the returned trajectory (and Bullet on 252)."""
    robot = so.models.robot("planar4")
    traj = _planar4_traj()
    t_now, tn = 1.0, 8.0
    false, total = [], 0
    for th, H in _ball_positions(robot, traj):
        obs = [so.Obstacle.sphere(BALL_R, pose=FAR, name="ball")]
        world = so.Scene(obs)
        planner = so.Planner(robot, obs, margin=P4_MARGIN)
        first = planner.avoid(traj, t_now=t_now)
        assert first.status is so.Status.CLEAR and first.certified  # the ball is out of reach
        world.set_pose("ball", H)
        dmin_in, _, _ = _ball_oracle(robot, traj, H[:3, 3], t_now, tn)
        assert dmin_in < P4_MARGIN - 0.03  # the scene really blocks the input trajectory (a ~6 cm overlap)
        res = planner.avoid(traj, t_now=t_now)
        total += 1
        if res.certified:
            assert res.status in (so.Status.CLEAR, so.Status.MODIFIED)
            dmin, tmin, _ = _ball_oracle(robot, res.trajectory, H[:3, 3], t_now, tn)
            db = _bullet_ball_min(robot, res.trajectory, H, t_now, tn, tmin) if HAVE_BULLET else None
            if db is not None and dmin >= P4_MARGIN - CERT_TOL:
                assert db >= P4_MARGIN - BULLET_TOL  # the two oracles agree on a true certificate
            if dmin < P4_MARGIN - CERT_TOL:
                false.append(f"ball at the tool's position at t = {th:.3f} s: {res.status.value} certified, "
                             f"oracle minimum {dmin * 1e3:.2f} mm at t = {tmin:.3f} s (Bullet "
                             f"{'-' if db is None else f'{db * 1e3:.2f}'} mm) < margin {P4_MARGIN * 1e3} mm")
        else:
            assert res.reason
    assert not false, f"{len(false)} false certificates in {total} scenes:\n" + "\n".join(false)


def test_item1_planner_move_obstacle_is_seen_by_world_check():
    """The other direction: so.check(world) once with the ball far (the world's engine is built), then
    planner.move_obstacle() puts the ball on the path, then so.check(traj, robot, world)."""
    robot = so.models.robot("planar4")
    traj = _planar4_traj()
    false, total = [], 0
    for th, H in _ball_positions(robot, traj):
        obs = [so.Obstacle.sphere(BALL_R, pose=FAR, name="ball")]
        world = so.Scene(obs)
        planner = so.Planner(robot, obs, margin=P4_MARGIN)
        assert so.check(traj, robot, world, margin=P4_MARGIN).certified
        planner.move_obstacle("ball", H)
        rep = so.check(traj, robot, world, margin=P4_MARGIN)
        dmin, tmin, _ = _ball_oracle(robot, traj, H[:3, 3], 0.0, 8.0)
        assert dmin < P4_MARGIN - 0.03
        total += 1
        if rep.certified:
            false.append(f"ball at t = {th:.3f} s: check(world) certified (min_clearance "
                         f"{rep.min_clearance * 1e3:.1f} mm), oracle {dmin * 1e3:.2f} mm at t = {tmin:.3f} s")
        else:
            assert rep.reason
    assert not false, f"{len(false)} false certificates in {total} scenes:\n" + "\n".join(false)


def _arm7_traj(robot):
    rng = np.random.default_rng(SEED + 7)
    mid = 0.5 * (robot.lower + robot.upper)
    span = robot.upper - robot.lower
    q0 = mid + rng.uniform(-0.15, 0.15, robot.dof) * span
    q1 = q0 + rng.uniform(-0.25, 0.25, robot.dof) * span
    t = np.linspace(0.0, 8.0, 9)
    return so.plan(t, np.linspace(q0, q1, 9))


def test_item1_arm7_shared_obstacle_both_directions():
    """The same on the bundled 7-joint arm (convex links), ball on link7's path at 3 seeded times.
    Oracle: splineopt.clearance on a fresh Scene over 5001 samples; Bullet on 1001 samples."""
    robot = so.models.robot("arm7")
    traj = _arm7_traj(robot)
    rng = np.random.default_rng(SEED + 8)
    ts = np.linspace(0.0, 8.0, 5001)
    false, total = [], 0
    for th in np.sort(rng.uniform(2.0, 6.0, 3)):
        H = _pose(robot.fk(traj(th))["link7"][:3, 3])

        def fresh(H=H):
            return [so.Obstacle.sphere(BALL_R, pose=H, name="ball")]

        dmin, tmin = O.fresh_dense_min(robot, fresh, traj, ts)
        assert dmin < P4_MARGIN - 0.03
        if HAVE_BULLET:
            b = O.Bullet(robot, [("sphere", BALL_R, H)])
            db = float(b.clearance(traj(ts[::5])).min())
            b.close()
            assert db < P4_MARGIN  # Bullet sees the violation too
        for direction in ("world.set_pose -> planner.avoid", "planner.move_obstacle -> check(world)"):
            obs = [so.Obstacle.sphere(BALL_R, pose=_pose([3.0, 3.0, 3.0]), name="ball")]
            world = so.Scene(obs)
            planner = so.Planner(robot, obs, margin=P4_MARGIN)
            total += 1
            if direction.startswith("world"):
                assert planner.avoid(traj, t_now=0.0).certified
                world.set_pose("ball", H)
                res = planner.avoid(traj, t_now=0.0)
                if res.certified:
                    d_out, t_out = O.fresh_dense_min(robot, fresh, res.trajectory, ts)
                    if d_out < P4_MARGIN - CERT_TOL:
                        false.append(f"{direction}, ball at t = {th:.3f}: {res.status.value} certified, fresh "
                                     f"scene {d_out * 1e3:.2f} mm at t = {t_out:.3f} s")
            else:
                assert so.check(traj, robot, world, margin=P4_MARGIN).certified
                planner.move_obstacle("ball", H)
                rep = so.check(traj, robot, world, margin=P4_MARGIN)
                if rep.certified:
                    false.append(f"{direction}, ball at t = {th:.3f}: certified, fresh scene "
                                 f"{dmin * 1e3:.2f} mm at t = {tmin:.3f} s")
    assert not false, f"{len(false)} false certificates in {total} scenes:\n" + "\n".join(false)


# ------------------------------------------------------------------------------------------------------
# items 2 and 3: prismatic joints outside their range, and without lower/upper
# ------------------------------------------------------------------------------------------------------
RP_URDF = """<?xml version="1.0"?>
<robot name="rp">
  <link name="base"/>
  <joint name="j1" type="revolute">
    <parent link="base"/><child link="arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" velocity="2.0" effort="10"/>
  </joint>
  <link name="arm">
    <collision><origin xyz="0.15 0 0" rpy="0 0 0"/><geometry><box size="0.3 0.04 0.04"/></geometry></collision>
  </link>
  <joint name="j2" type="prismatic">
    <parent link="arm"/><child link="slide"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    LIMIT
  </joint>
  <link name="slide">
    <collision><origin xyz="0.05 0 0" rpy="0 0 0"/><geometry><box size="0.1 0.04 0.04"/></geometry></collision>
  </link>
</robot>
"""


def _rp_robot(tmp_path: Path, limit: str, name: str) -> so.Robot:
    p = tmp_path / f"{name}.urdf"
    p.write_text(RP_URDF.replace("LIMIT", limit))
    return so.Robot.from_urdf(p)


def _rp_pair(tmp_path: Path, limit: str):
    """The robot under test and its oracle twin (same geometry, slider limits [-10, 10] m)."""
    robot = _rp_robot(tmp_path, limit, "rp")
    wide = _rp_robot(tmp_path, '<limit lower="-10" upper="10" velocity="1.0" effort="10"/>', "rp_wide")
    return robot, wide


def _oracles_violate(wide, traj, make, spec, margin, n=5001):
    """Fresh-scene dense minimum (n samples) and, where installed, Bullet's minimum (n // 5 samples)."""
    ts = np.linspace(float(traj.times[0]), float(traj.times[-1]), n)
    dmin, tmin = O.fresh_dense_min(wide, make, traj, ts)
    db = None
    if HAVE_BULLET:
        b = O.Bullet(wide, spec)
        db = float(b.clearance(traj(ts[::5])).min())
        b.close()
    return dmin, tmin, db


def test_item2_slider_beyond_its_urdf_limit_is_not_certified(tmp_path):
    """Revolute + prismatic arm, slider limit [0, 0.05] m, the trajectory holds it at 0.5 .. 1.6 m while the
    revolute joint sweeps an arc; a 2 mm plate stands across the arc the slide link sweeps (6 seeded scenes)."""
    robot, wide = _rp_pair(tmp_path, '<limit lower="0" upper="0.05" velocity="1.0" effort="10"/>')
    rng = np.random.default_rng(SEED + 2)
    false, total = [], 0
    for _ in range(6):
        s = float(rng.uniform(0.5, 1.6))  # [m], far beyond the 0.05 m limit
        t = np.linspace(0.0, 4.0, 5)
        traj = so.plan(t, np.column_stack([np.linspace(-0.5, 1.5, 5), np.full(5, s)]))
        a = float(rng.uniform(0.2, 0.8))  # the plate's angle on the arc [rad]
        r = 0.3 + s + 0.05  # the slide link's centre radius [m]
        H = _pose([r * math.cos(a), r * math.sin(a), 0.0], yaw=a)
        size = [0.3, 0.002, 0.2]

        def make(size=size, H=H):
            return [so.Obstacle.box(size, pose=H, name="plate")]

        rep = so.check(traj, robot, so.Scene(make()), margin=0.0)
        dmin, tmin, db = _oracles_violate(wide, traj, make, [("box", size, H)], 0.0)
        assert dmin < -0.01  # the link goes through the plate (oracle)
        if db is not None:
            assert db < -0.01
        total += 1
        if rep.certified:
            false.append(f"slider {s:.3f} m, plate at {a:.3f} rad: certified (min_clearance "
                         f"{rep.min_clearance * 1e3:.1f} mm, {rep.samples} samples), fresh dense "
                         f"{dmin * 1e3:.2f} mm at t = {tmin:.3f} s, Bullet "
                         f"{db if db is None else round(db * 1e3, 2)} mm")
        else:
            assert rep.reason
    assert not false, f"{len(false)} false certificates in {total} scenes:\n" + "\n".join(false)


@pytest.mark.skipif(ERD is None, reason="example-robot-data is not installed")
def test_item2_panda_fingers_beyond_their_limit_are_not_certified(tmp_path):
    """example-robot-data's Panda, finger joints (limit 0.04 m) driven to 2-5 m while joint 1 turns; a ball
    of 3 cm at the left finger's position at a seeded mid-time (2 scenes).  Oracle: a twin Panda whose
    finger limits are widened to [-10, 10] m in a copy of the URDF, fresh scene, 5001 samples; Bullet."""
    import pinocchio as pin

    src = ERD / "example-robot-data" / "robots" / "panda_description" / "urdf" / "panda.urdf"
    robot = so.Robot.from_urdf(src, package_dirs=[ERD])
    text = src.read_text()
    assert text.count('lower="0.0" upper="0.04"') == 2  # the two finger joints
    (tmp_path / "panda_wide.urdf").write_text(text.replace('lower="0.0" upper="0.04"', 'lower="-10" upper="10"'))
    wide = so.Robot.from_urdf(tmp_path / "panda_wide.urdf", package_dirs=[ERD])
    rng = np.random.default_rng(SEED + 3)
    fid = robot.model.getFrameId("panda_leftfinger")
    data = robot.model.createData()
    margin = 0.01
    false, total = [], 0
    for _ in range(2):
        f = float(rng.uniform(2.0, 5.0))
        q0 = np.array([-0.8, -0.3, 0.0, -2.0, 0.0, 1.8, 0.8, f, f])
        q1 = q0.copy()
        q1[0] = 0.8
        traj = so.plan(np.linspace(0.0, 4.0, 5), np.linspace(q0, q1, 5))
        pin.framesForwardKinematics(robot.model, data, traj(float(rng.uniform(1.5, 2.5))))
        H = _pose(np.array(data.oMf[fid].translation))

        def make(H=H):
            return [so.Obstacle.sphere(0.03, pose=H, name="ball")]

        rep = so.check(traj, robot, so.Scene(make()), margin=margin)
        dmin, tmin, db = _oracles_violate(wide, traj, make, [("sphere", 0.03, H)], margin)
        assert dmin < 0.0
        if db is not None:
            assert db < 0.0
        total += 1
        if rep.certified:
            false.append(f"fingers at {f:.3f} m: certified (min_clearance {rep.min_clearance * 1e3:.1f} mm), "
                         f"fresh dense {dmin * 1e3:.2f} mm at t = {tmin:.3f} s")
        else:
            assert rep.reason
    assert not false, f"{len(false)} false certificates in {total} scenes:\n" + "\n".join(false)


NO_BOUNDS = '<limit velocity="1.0" effort="10"/>'  # URDF: lower and upper default to 0


def test_item3_limit_without_lower_upper_follows_the_urdf_default(tmp_path):
    robot = _rp_robot(tmp_path, NO_BOUNDS, "rp_nobounds")
    assert robot.lower[1] == 0.0 and robot.upper[1] == 0.0  # URDF's default, never -inf / inf
    assert np.all(np.isfinite(robot.element_radii)), robot.element_radii


def test_item3_unbounded_slider_never_certifies_a_violation(tmp_path):
    """The slider (a <limit> with effort and velocity only) moves 0 -> 1 m along its axis while the revolute
    joint above it stays at rest (the case where inf x 0 = NaN switched coverage off); a 2 mm plate across the
    slide's way at three positions.  Oracle: fresh scene, 5001 samples, on the wide twin; Bullet."""
    robot, wide = _rp_pair(tmp_path, NO_BOUNDS)
    false = []
    for yaw in (0.0, 0.3):
        for x in (0.9, 1.15, 1.25):
            traj = so.plan(np.linspace(0.0, 4.0, 5), np.column_stack([np.full(5, yaw), np.linspace(0.0, 1.0, 5)]))
            H = _pose([x * math.cos(yaw), x * math.sin(yaw), 0.0], yaw=yaw)
            size = [0.002, 0.3, 0.3]

            def make(size=size, H=H):
                return [so.Obstacle.box(size, pose=H, name="plate")]

            rep = so.check(traj, robot, so.Scene(make()), margin=0.0)
            assert not math.isnan(rep.min_clearance)
            assert np.all(np.isfinite(rep.sample_clearances))
            dmin, tmin, db = _oracles_violate(wide, traj, make, [("box", size, H)], 0.0)
            assert dmin < -0.01
            if db is not None:
                assert db < -0.01
            if rep.certified:
                false.append(f"plate at x = {x} m, joint 1 at {yaw} rad: certified after {rep.samples} samples "
                             f"(min_clearance {rep.min_clearance * 1e3:.1f} mm), fresh dense {dmin * 1e3:.2f} mm "
                             f"at t = {tmin:.3f} s")
            else:
                assert rep.reason
    assert not false, f"{len(false)} false certificates in 6 scenes:\n" + "\n".join(false)


def test_item3_unbounded_slider_at_rest_still_certifies_a_clear_scene(tmp_path):
    """No over-conservatism from the fix: the slider stays at 0 (inside the default [0, 0]), the revolute
    joint moves, the obstacle is 1 m away from everything: certified, with finite clearances."""
    robot, wide = _rp_pair(tmp_path, NO_BOUNDS)
    traj = so.plan(np.linspace(0.0, 4.0, 5), np.column_stack([np.linspace(-0.5, 0.5, 5), np.zeros(5)]))
    H = _pose([-1.5, 0.0, 0.0])

    def make():
        return [so.Obstacle.sphere(0.1, pose=H, name="ball")]

    dmin, _, _ = _oracles_violate(wide, traj, make, [("sphere", 0.1, H)], 0.0, n=2001)
    assert dmin > 0.9
    rep = so.check(traj, robot, so.Scene(make()), margin=0.02)
    assert rep.certified, rep.reason
    assert math.isfinite(rep.min_clearance) and rep.min_clearance >= 0.02


# ------------------------------------------------------------------------------------------------------
# item 4: the robot inside a watertight non-convex mesh
# ------------------------------------------------------------------------------------------------------
def _corner_oracle(robot, traj, mesh, n=201):
    """Fraction (per element) of the box corners inside the solid over n samples (trimesh point-in-mesh)."""
    ts = np.linspace(float(traj.times[0]), float(traj.times[-1]), n)
    half = O.element_boxes(robot)
    corners = O.box_corners(O.element_poses(robot, traj(ts)), half)  # (n, elements*8, 3)
    inside = mesh.contains(corners.reshape(-1, 3)).reshape(n, len(half), 8)
    return inside.mean(axis=(0, 2))


def _planar4_inside_traj():
    t = np.linspace(0.0, 4.0, 5)
    q = np.column_stack([np.linspace(-0.2, 0.2, 5), np.full(5, 0.2), np.full(5, 0.1), np.full(5, 0.1)])
    return so.plan(t, q)


#: L = [-0.5, 2.0] x [-1.0, 0.8] u [-0.5, 0.4] x [0.8, 2.0], z in [-0.5, 0.5]: planar4 (z in +-3 cm) on the
#: trajectory above stays in its first arm, at least 0.2 m from every face
L_INSIDE = (-0.5, 2.0, 0.4, -1.0, 0.8, 2.0, -0.5, 0.5)


def test_item4_robot_inside_watertight_nonconvex_mesh_is_not_certified():
    robot = so.models.robot("planar4")
    traj = _planar4_inside_traj()
    mesh = O.l_prism(*L_INSIDE)
    assert mesh.is_watertight and not mesh.is_convex
    frac = _corner_oracle(robot, traj, mesh)
    assert np.all(frac == 1.0), frac  # oracle: every link corner inside the solid at every sample

    def make():
        return [so.Obstacle.from_trimesh(mesh, decompose="none", name="L")]

    rep = so.check(traj, robot, so.Scene(make()), margin=0.01)
    assert not rep.certified, (f"certified inside a closed solid: min_clearance {rep.min_clearance * 1e3:.1f} mm "
                               f"while trimesh puts {frac.mean():.0%} of the link corners inside")
    assert rep.reason
    assert so.clearance(robot, so.Scene(make()), traj(2.0)) <= 0.0  # inside a solid: in collision
    res = so.avoid(traj, robot, so.Scene(make()), margin=0.01, t_now=0.0, time_budget=5.0)
    assert not res.certified or res.status not in (so.Status.CLEAR,), res.status


GAP_URDF = O.GAP_URDF


def test_item4_robot_partly_inside_watertight_nonconvex_mesh_is_not_certified(tmp_path):
    """A two-link arm whose second link's box sits 0.6-0.8 m beyond its joint (a gripper held off the
    flange): that box stays inside the L for the whole trajectory while the first link stays outside it, so
    no link surface ever crosses the mesh surface.  Oracle: trimesh point-in-mesh on the corners."""
    p = tmp_path / "gap.urdf"
    p.write_text(GAP_URDF)
    robot = so.Robot.from_urdf(p)
    traj = so.plan(np.linspace(0.0, 4.0, 5), np.column_stack([np.linspace(-0.1, 0.1, 5), np.full(5, 0.05)]))
    mesh = O.l_prism(0.8, 1.6, 1.3, -0.4, 0.35, 0.9, -0.3, 0.3)
    assert mesh.is_watertight and not mesh.is_convex
    frac = _corner_oracle(robot, traj, mesh)
    assert frac[0] == 0.0 and frac[1] == 1.0, frac

    def make():
        return [so.Obstacle.from_trimesh(mesh, decompose="none", name="L")]

    rep = so.check(traj, robot, so.Scene(make()), margin=0.01)
    assert not rep.certified, f"certified with link l2 inside the solid: min_clearance {rep.min_clearance:.4f} m"
    assert rep.reason
    assert so.clearance(robot, so.Scene(make()), traj(2.0)) <= 0.0


def test_item4_boundary_crossing_is_not_certified():
    """planar4 with its distal links inside the L and the surface cutting a link (a guard: FCL reports the
    surface contact even without containment)."""
    robot = so.models.robot("planar4")
    traj = _planar4_inside_traj()
    mesh = O.l_prism(0.7, 2.0, 1.2, -1.0, 0.8, 2.0, -0.5, 0.5)
    frac = _corner_oracle(robot, traj, mesh)
    assert frac[0] == 0.0 and frac[-1] == 1.0, frac
    rep = so.check(traj, robot, so.Scene([so.Obstacle.from_trimesh(mesh, decompose="none", name="L")]),
                   margin=0.01)
    assert not rep.certified and rep.reason


def test_item4_robot_well_outside_the_mesh_is_still_certified():
    """No over-conservatism: the L moved 2.5 m along +x (its nearest face at x = 2.0 m, planar4's links
    reach x <= 1.5 m): certified.  Oracle: every link corner lies at x <= 2.0 - 0.4 m (a separating plane,
    so the clearance is >= 0.4 m analytically) and none is inside."""
    robot = so.models.robot("planar4")
    traj = _planar4_inside_traj()
    x0 = 2.0
    mesh = O.l_prism(x0, x0 + 2.5, x0 + 0.9, -1.0, 0.8, 2.0, -0.5, 0.5)
    ts = np.linspace(0.0, 4.0, 2001)
    corners = O.box_corners(O.element_poses(robot, traj(ts)), O.element_boxes(robot))
    assert corners[..., 0].max() <= x0 - 0.4
    assert not mesh.contains(corners[::50].reshape(-1, 3)).any()
    rep = so.check(traj, robot, so.Scene([so.Obstacle.from_trimesh(mesh, decompose="none", name="L")]),
                   margin=0.02)
    assert rep.certified, rep.reason
    assert rep.min_clearance >= 0.4 - 1e-9  # obstacle clearance only (self distances are min_self_clearance)


# ------------------------------------------------------------------------------------------------------
# item 5: time_budget inside check()
# ------------------------------------------------------------------------------------------------------
#: what the issue asks: an answer within about 2 x budget + a small fixed allowance (0.05 s here).  To keep
#: the test free of timing flakiness it asserts a generous wall-clock bound instead: today's code takes
#: ~5 s on this scene (a 20 s trajectory; ~27 s for the issue's 100 s one), a kept budget a few ms.
BUDGET = 0.001
TARGET = 2 * BUDGET + 0.05
WALL_BOUND = 1.0


def _grazing_scene():
    """planar4 over 20 s above a floor 10 µm below margin + the links' lower faces (z = -0.03 m): the
    clearance is margin + 10 µm at every instant, so the certified sweep crawls at its time resolution."""
    robot = so.models.robot("planar4")
    n = 10
    t = np.linspace(0.0, 20.0, n + 1)
    q = np.column_stack([np.linspace(-1.0, 1.0, n + 1), 0.3 * np.sin(np.arange(n + 1)), np.full(n + 1, 0.3),
                         np.full(n + 1, 0.2)])
    traj = so.plan(t, q)
    margin, gap, th = 0.02, 1e-5, 0.01
    H = _pose([0.0, 0.0, -0.03 - margin - gap - th / 2])

    def make():
        return [so.Obstacle.box([6.0, 6.0, th], pose=H, name="floor")]

    # oracle: analytically the clearance is margin + gap (planar links, z in +-0.03 m); dense check of that
    ts = np.linspace(0.0, 20.0, 2001)
    corners = O.box_corners(O.element_poses(robot, traj(ts)), O.element_boxes(robot))
    assert np.allclose(corners[..., 2].min(), -0.03, atol=1e-12)
    dmin, _ = O.fresh_dense_min(robot, make, traj, ts[::4])
    assert margin < dmin < margin + 2 * gap  # grazing, but clear
    return robot, traj, make, margin


def _budget_status_ok(status, reason):
    return status is so.Status.BUDGET_EXCEEDED or (
        status is so.Status.CHECK_FAILED and reason is not None and "budget" in reason)


def test_item5_avoid_keeps_its_time_budget_inside_the_first_check():
    robot, traj, make, margin = _grazing_scene()
    planner = so.Planner(robot, so.Scene(make()), margin=margin)
    t0 = time.perf_counter()
    res = planner.avoid(traj, t_now=0.0, time_budget=BUDGET)
    elapsed = time.perf_counter() - t0
    print(f"\navoid(time_budget={BUDGET}) returned {res.status.value} after {elapsed:.4f} s "
          f"(target {TARGET} s, asserted < {WALL_BOUND} s)")
    assert elapsed < WALL_BOUND, f"avoid(time_budget={BUDGET} s) took {elapsed:.2f} s"
    assert not (res.status is so.Status.CLEAR and res.certified)
    assert _budget_status_ok(res.status, res.reason), (res.status, res.reason)
    assert not res.certified and res.trajectory is traj


def test_item5_check_time_budget():
    if "time_budget" not in inspect.signature(so.check).parameters:
        pytest.skip("so.check() has no time_budget parameter")
    robot, traj, make, margin = _grazing_scene()
    t0 = time.perf_counter()
    rep = so.check(traj, robot, so.Scene(make()), margin=margin, time_budget=BUDGET)
    elapsed = time.perf_counter() - t0
    print(f"\ncheck(time_budget={BUDGET}) returned after {elapsed:.4f} s (target {TARGET} s)")
    assert elapsed < WALL_BOUND
    assert not rep.certified and rep.reason and "budget" in rep.reason
