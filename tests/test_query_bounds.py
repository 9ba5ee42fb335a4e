"""The fast clearance path: its lower bounds never exceed an exact distance, and its minimum is the minimum
over every pair (the facet bounds of static convex pieces, the regressor sphere centres, the reused coal
result)."""

from __future__ import annotations

import numpy as np
import pytest

import splineopt as so
import splineopt.models as models
from splineopt.geometry.elements import rpy_matrix
from splineopt.geometry.proximity import engine_for


def _at(xyz, rpy=(0.0, 0.0, 0.0)):
    H = np.eye(4)
    H[:3, :3] = rpy_matrix(rpy)
    H[:3, 3] = xyz
    return H


@pytest.fixture(scope="module")
def arm():
    return models.robot("arm7")


def _scenes():
    return {
        "rotated primitives": so.Scene([
            so.Obstacle.box([0.3, 0.1, 0.2], pose=_at([0.5, 0.1, 0.5], [0.3, 0.2, 0.1])),
            so.Obstacle.sphere(0.08, pose=_at([0.3, -0.3, 0.6])),
            so.Obstacle.capsule(0.05, 0.3, pose=_at([0.2, 0.4, 0.3], [1.0, 0.0, 0.3])),
            so.Obstacle.cylinder(0.06, 0.4, pose=_at([-0.3, 0.3, 0.5], [0.0, 1.2, 0.0]))]),
        "big box through the arm": so.Scene([so.Obstacle.box([0.4, 0.4, 0.4], pose=_at([0.45, 0.0, 0.5]))]),
        "convex mesh": so.Scene([models.obstacle("box", pose=_at([0.6, 0.0, 0.4], [0.2, 0.0, 0.4]), scale=0.3)]),
    }


def _configs(robot, n, seed):
    rng = np.random.default_rng(seed)
    home = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    return np.clip(home + 0.8 * rng.standard_normal((n, robot.dof)), robot.lower, robot.upper)


@pytest.mark.parametrize("name", list(_scenes()))
def test_bounds_below_every_exact_distance(arm, name):
    sc = _scenes()[name]
    eng = engine_for(arm, sc)
    for q in _configs(arm, 25, 1):
        lb = eng.set_state(q, 0.0)
        tight = eng.tight_bounds()
        assert tight is not None
        for e in range(eng.n_elements):
            for p in range(eng.n_pieces):
                d = eng.exact(e, p)[0]
                assert lb[e, p] <= d + 1e-9
                assert tight[e, p] <= d + 1e-9, (e, p, tight[e, p], d)


@pytest.mark.parametrize("name", list(_scenes()))
def test_clearance_is_the_minimum_over_all_pairs(arm, name):
    sc = _scenes()[name]
    hits = 0
    for q in _configs(arm, 40, 2):
        fast = so.clearance(arm, sc, q)
        loop = so.clearance(arm, sc, q, method="loop")
        assert fast == pytest.approx(loop, abs=1e-9)
        hits += fast < 0.0
    if name == "big box through the arm":
        assert hits > 0  # penetrating configurations were met


def test_sphere_centres_match_the_frames(arm):
    out = np.zeros((len(arm.elements), 3))
    for q in _configs(arm, 10, 3):
        arm.place(q)
        arm.sphere_centres(out)
        want = np.array([arm.data.oMf[f].translation for f in arm._sphere_frames])
        np.testing.assert_allclose(out, want, atol=1e-12)
    arm.fk(q)  # another placement of data: the centres follow it (frame read-out)
    arm.sphere_centres(out)
    np.testing.assert_allclose(out, np.array([arm.data.oMf[f].translation for f in arm._sphere_frames]), atol=1e-12)


def test_answers_do_not_depend_on_earlier_queries(arm):
    sc = _scenes()["rotated primitives"]
    eng = engine_for(arm, sc)
    qs = _configs(arm, 6, 4)
    first = []
    for q in qs:
        eng.set_state(q, 0.0)
        first.append([eng.exact(e, p)[0] for e in range(eng.n_elements) for p in range(eng.n_pieces)])
    for q, want in zip(qs[::-1], first[::-1]):
        eng.set_state(q, 0.0)
        assert [eng.exact(e, p)[0] for e in range(eng.n_elements) for p in range(eng.n_pieces)] == want
