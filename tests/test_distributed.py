"""The avoid suite on a 2-process Dask LocalCluster (loopback) against the sequential run of the same scenes."""

from __future__ import annotations

import logging
import sys

import numpy as np
import pytest
from _oracles import load_avoid_suite

import splineopt as so

pytest.importorskip("dask.distributed")

from splineopt.distributed import map_jobs  # noqa: E402
from splineopt.errors import InputError  # noqa: E402


def clearance_job(job):
    robot, scene, q = job
    return so.clearance(robot, scene, q), scene.versions(), robot.name


def test_suite_on_local_cluster_matches_sequential(caplog):
    suite = load_avoid_suite()
    methods = ("splineopt", "recompute")
    seq, _ = suite.run_suite(4, suite.DEFAULT_SEED, warm=False, methods=methods)
    lines: list[str] = []
    with caplog.at_level(logging.INFO, logger="splineopt.distributed"):
        dist, env = suite.run_suite(4, suite.DEFAULT_SEED, workers=2, methods=methods, progress=lines.append)
    assert env["cluster"] == "LocalCluster(2 processes)"
    assert len(lines) == 4 and lines[-1].startswith("[4/4] scene")
    assert any("4 / 4 jobs done" in r.getMessage() for r in caplog.records)
    assert [r["scene"] for r in dist] == [r["scene"] for r in seq]
    for a, b in zip(seq, dist):
        for m in methods:
            ra, rb = a["results"][m], b["results"][m]
            assert ra["success"] == rb["success"]
            assert ra.get("status") == rb.get("status")
            assert ra.get("modified_knots") == rb.get("modified_knots")
            # the same to the QP's accuracy only: a worker process has its own history of cached engines,
            # robots and correction weights (the sequential run reuses them across scenes and earlier tests),
            # and the planner's QP answers agree to its tolerance (1e-9 on unit-scaled rows for the active-set
            # solver, eps 1e-6 where OSQP answers), so the modified trajectories -- and their clearances
            # [m] -- agree to about that; seen up to 1.2e-7 m
            assert ra["min_clearance_m"] == pytest.approx(rb["min_clearance_m"], abs=1e-5)
    # the summary figures other than timings agree
    sa, sb = suite.summarise(seq), suite.summarise(dist)
    for robot in sa:
        for m in methods:
            assert sa[robot][m]["success_rate"] == sb[robot][m]["success_rate"]


def test_robot_and_scene_travel_to_workers():
    robot = so.models.robot("arm7")
    H = np.eye(4)
    H[:3, 3] = [0.4, 0.1, 0.5]
    scene = so.Scene([so.Obstacle.box([0.2, 0.2, 0.2], pose=np.eye(4)), so.Obstacle.sphere(0.1)])
    scene.set_pose("box", H)
    rng = np.random.default_rng(483)
    jobs = [(robot, scene, q) for q in rng.uniform(robot.lower, robot.upper, (3, robot.dof))]
    got = map_jobs(clearance_job, jobs, workers=2, by_value=[sys.modules[__name__]])
    for (r, s, q), (d, versions, name) in zip(jobs, got):
        assert d == so.clearance(r, s, q) and versions == s.versions() and name == r.name


def test_bad_arguments():
    with pytest.raises(InputError, match="workers"):
        map_jobs(abs, [1], workers=0)
    with pytest.raises(InputError, match="scheduler"):
        map_jobs(abs, [1], workers=2, scheduler="tcp://127.0.0.1:1")
