"""The compiled signed distance of two convex vertex sets (:func:`splineopt.geometry._gjk.gjk_signed`: GJK,
then EPA where the hulls overlap) against coal's signed distance (its GJK/EPA at a 1e-9 tolerance) and
against the closed form of axis-aligned boxes."""

from __future__ import annotations

import coal
import fcl
import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

pytest.importorskip("numba")

from splineopt.geometry._gjk import WARM_LEN, gjk_signed, gjk_signed_warm, gjk_work  # noqa: E402
from splineopt.geometry.proximity import coal_geometry  # noqa: E402

CORNERS = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).T.reshape(-1, 3)


def _shape(rng, kind):
    if kind == "box":
        s = rng.uniform(0.05, 0.3, 3)
        return CORNERS * s / 2, coal.Box(*s)
    pts = rng.normal(size=(int(rng.integers(8, 40)), 3)) * rng.uniform(0.03, 0.15, 3)
    hull = trimesh.convex.convex_hull(pts)
    v = np.ascontiguousarray(hull.vertices)
    tris = np.c_[np.full(len(hull.faces), 3), hull.faces].ravel()
    return v, coal_geometry(fcl.Convex(v, len(hull.faces), tris), v, 0.0)


def _coal(ga, Ha, gb, Hb):
    req = coal.DistanceRequest()
    req.gjk_tolerance = req.epa_tolerance = 1e-9
    res = coal.DistanceResult()
    d = coal.distance(ga, coal.Transform3s(Ha[:3, :3], Ha[:3, 3]), gb, coal.Transform3s(Hb[:3, :3], Hb[:3, 3]),
                      req, res)
    return d, res.getNearestPoint1(), res.getNearestPoint2(), -res.normal


def _pose(rng, spread):
    H = np.eye(4)
    H[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    H[:3, 3] = rng.normal(size=3) * spread
    return H


@pytest.mark.parametrize("start", ["cold", "warm"])
def test_signed_distance_equals_coals_for_boxes_and_hulls(start):
    """Random boxes and hulls apart and overlapping: coal's signed distance, witness points and normal --
    from a cold start, and started from the record of the same pair's last simplex at a nearby pose (the
    sweep's warm start)."""
    rng = np.random.default_rng(1)
    overlaps = apart = 0
    S = gjk_work()
    for _ in range(800):
        (pa, ga), (pb, gb) = (_shape(rng, rng.choice(["box", "hull"])) for _ in range(2))
        Ha, Hb = _pose(rng, 0.05), _pose(rng, 0.05)
        out = np.zeros(6)
        if start == "cold":
            d = gjk_signed(Ha, pa, Hb, pb, out)
        else:
            rec = np.zeros(WARM_LEN)
            near = Hb.copy()
            near[:3, 3] += rng.normal(size=3) * 0.01
            gjk_signed_warm(Ha, pa, near, pb, np.zeros(6), S, rec)
            d = gjk_signed_warm(Ha, pa, Hb, pb, out, S, rec)
        dc, p1, p2, nc = _coal(ga, Ha, gb, Hb)
        assert not np.isnan(d)
        assert d == pytest.approx(dc, abs=1e-9)
        a, b = out[:3], out[3:]
        assert np.linalg.norm(a - b) == pytest.approx(abs(d), abs=1e-12)
        if d < 0.0:
            overlaps += 1
            assert np.allclose((a - b) / d, nc, atol=1e-7)  # the normal from B to A (A's way out)
            assert np.allclose(a, p1, atol=1e-7) and np.allclose(b, p2, atol=1e-7)
        else:
            apart += 1
    assert overlaps > 500 and apart > 20


@pytest.mark.parametrize("mode", ["aligned", "concentric"])
def test_penetration_of_aligned_boxes_is_exact(mode):
    """Parallel faces (the degenerate case of EPA's faces) and deep, nearly concentric overlaps: the depth of
    axis-aligned boxes is min over the axes of (half sizes summed - |offset|)."""
    rng = np.random.default_rng(2)
    for _ in range(400):
        s1, s2 = rng.uniform(0.05, 0.3, 3), rng.uniform(0.05, 0.3, 3)
        Hb = np.eye(4)
        if mode == "aligned":
            Hb[:3, 3] = rng.choice([-1, 1], 3) * (s1 + s2) / 2 * rng.uniform(0.0, 0.999, 3)
        else:
            Hb[:3, 3] = rng.normal(size=3) * 1e-3
        exact = -np.min((s1 + s2) / 2 - np.abs(Hb[:3, 3]))
        d = gjk_signed(np.eye(4), CORNERS * s1 / 2, Hb, CORNERS * s2 / 2, np.zeros(6))
        assert d == pytest.approx(exact, abs=1e-14)


def test_touching_and_bad_input_give_nan():
    """Hulls that touch (a vertex on a face) have no direction and no tetrahedron: NaN (the caller asks
    coal); so does a NaN pose."""
    box = CORNERS * 0.05
    H = np.eye(4)
    H[0, 3] = 0.1  # face to face at x = 0.05
    assert np.isnan(gjk_signed(np.eye(4), box, H, box, np.zeros(6)))
    H[0, 3] = np.nan
    assert np.isnan(gjk_signed(np.eye(4), box, H, box, np.zeros(6)))
