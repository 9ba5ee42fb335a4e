"""Self-collision in the certificate: robot link pairs certified between samples like obstacles
(splineopt.self_collision), conflicts of kind "self", and the planner keeping its own links apart.

Oracle: Bullet (pybullet) on the robot's elements rebuilt from their parameters, placed by pinocchio on a
separate Data (tests/_oracles.py), at dense samples."""

from __future__ import annotations

import numpy as np
import pytest
from _oracles import bullet_self_clearance as _bullet_self_clearance

import splineopt as so

RNG_SEED = 483
#: Bullet's convex-hull distances carry its collision margin (about 1e-4 m in DIRECT mode)
BULLET_TOL = 5e-4


def bullet_self_clearance(robot, qs: np.ndarray, cutoff: float = 0.5) -> np.ndarray:
    pytest.importorskip("pybullet")
    return _bullet_self_clearance(robot, qs, cutoff)


def folding(amp: float) -> so.Trajectory:
    """planar4 folding joints 2 and 3 by ``amp`` [rad] around t = 4 s (link 4 reaches link 1 above 1.9)."""
    t = np.linspace(0.0, 8.0, 17)
    q = np.zeros((17, 4))
    q[:, 0] = np.linspace(-0.5, 0.5, 17)
    q[:, 1] = q[:, 2] = amp * np.exp(-(((t - 4.0) / 1.2) ** 2))
    return so.plan(t, q, engine="bspline")


@pytest.fixture(scope="module")
def planar():
    return so.models.robot("planar4")


def test_self_colliding_trajectory_is_not_certified_and_names_both_links(planar):
    tr = folding(2.0)
    ts = np.linspace(0.0, 8.0, 801)
    oracle = bullet_self_clearance(planar, tr(ts))
    assert oracle.min() < -0.01  # link 4 dips into link 1 around t = 4 s
    rep = so.check(tr, planar, so.Scene([]), margin=0.02)
    assert not rep.certified and "own links" in rep.reason
    selfs = [c for c in rep.conflicts if c.kind == "self"]
    assert selfs and {(c.link, c.obstacle) for c in selfs} <= {("link1", "link3"), ("link1", "link4")}
    bad = ts[oracle < -BULLET_TOL]
    for t in bad:  # every oracle violation lies in a reported self conflict
        assert any(c.t_start <= t <= c.t_end for c in selfs), t
    assert rep.min_self_clearance == pytest.approx(oracle.min(), abs=2e-3)
    off = so.check(tr, planar, so.Scene([]), margin=0.02, self_collision=False)
    assert off.certified and not off.conflicts


def test_obstacle_and_self_conflicts_have_their_kinds(planar):
    tr = folding(2.0)
    tip = planar.fk(tr(6.5))["tool"][:3, 3]
    H = np.eye(4)
    H[:3, 3] = tip
    rep = so.check(tr, planar, so.Scene([so.Obstacle.sphere(0.05, pose=H, name="ball")]), margin=0.02)
    kinds = {c.kind for c in rep.conflicts}
    assert kinds == {"self", "obstacle"}
    assert all(c.obstacle == "ball" for c in rep.conflicts if c.kind == "obstacle")


@pytest.mark.parametrize("hierarchy", [True, False])
def test_self_certificates_are_sound_on_random_trajectories(planar, hierarchy):
    """Whenever a random planar4 trajectory is certified self-collision free, Bullet agrees at 2001
    samples; and some are certified, some are not (the family exercises both answers)."""
    rng = np.random.default_rng(RNG_SEED)
    answers = []
    for _ in range(12):
        t = np.linspace(0.0, 4.0, 6)
        q = rng.uniform(-1.0, 1.0, (6, 4)) * [1.0, 2.4, 2.4, 2.4]
        tr = so.plan(t, q, engine="bspline")
        rep = so.check(tr, planar, so.Scene([]), margin=0.0, hierarchy=hierarchy)
        answers.append(rep.certified)
        if rep.certified:
            ts = np.linspace(0.0, 4.0, 2001)
            assert bullet_self_clearance(planar, tr(ts)).min() >= -BULLET_TOL
    assert any(answers) and not all(answers)


def test_avoid_unfolds_a_self_collision(planar):
    tr = folding(2.0)
    res = so.avoid(tr, planar, so.Scene([]), margin=0.02, t_now=0.5)
    assert res.status is so.Status.MODIFIED and res.certified, res.reason
    ts = np.linspace(0.0, 8.0, 2001)
    assert bullet_self_clearance(planar, res.trajectory(ts)).min() >= -BULLET_TOL
    before = ts <= 0.5
    np.testing.assert_array_equal(res.trajectory(ts[before]), tr(ts[before]))
    off = so.avoid(tr, planar, so.Scene([]), margin=0.02, t_now=0.5, self_collision=False)
    assert off.status is so.Status.CLEAR
