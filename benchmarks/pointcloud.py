"""Point-cloud obstacles (splineopt.geometry.pointcloud) against the box primitive they sample, and retime vs toppra.

Scenes: the surface of a 0.3 x 0.2 x 0.4 m box, posed in front of the 7-joint arm, sampled uniformly by
N = 1e4 and 1e5 points, voxel edge 0.01 m.  Figures:

* build time of ``Obstacle.from_points`` (coal OcTree, voxel list, KD-tree) [ms];
* query time of :func:`splineopt.clearance` (arm7, all links) against the cloud and against the box
  primitive of the same size and pose, over random configurations, and their ratio;
* the largest deviation of the cloud distance below the box distance (at most a voxel diagonal, sqrt(3) x
  0.01 m) and above it (where the sampling leaves a voxel of the surface empty); PASS when the first holds
  and the cloud distance never exceeds the distance of the robot's witness point to the nearest sample
  point (an upper bound of the distance to the sampled surface: the documented guarantee);
* one :func:`splineopt.check` of the avoidance demo's trajectory with its sphere replaced by its sampled
  surface, and with the sphere itself [ms].

And :func:`splineopt.trajectory.retime` on random waypoint paths: its duration against toppra's time-optimal duration on
the same path (ratio; no target).

Usage::

    python benchmarks/pointcloud.py [--configs N]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import splineopt as so
from splineopt.geometry.elements import rpy_matrix
from splineopt.trajectory.retime import retime_report

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _bench  # noqa: E402

SIZE = np.array([0.3, 0.2, 0.4])
RES = 0.01


def box_surface(n: int, rng: np.random.Generator) -> np.ndarray:
    areas = np.array([SIZE[1] * SIZE[2], SIZE[0] * SIZE[2], SIZE[0] * SIZE[1]])
    face = rng.choice(3, n, p=areas / areas.sum())
    u = (rng.random((n, 3)) - 0.5) * SIZE
    u[np.arange(n), face] = rng.choice([-1.0, 1.0], n) * SIZE[face] / 2
    return u


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=300, help="random arm configurations per query figure")
    args = ap.parse_args(argv)
    env = _bench.environment()
    rng = np.random.default_rng(483)
    robot = so.models.robot("arm7")
    H = np.eye(4)
    H[:3, :3] = rpy_matrix([0.3, -0.2, 0.5])
    H[:3, 3] = [0.45, 0.1, 0.45]
    box = so.Scene(so.Obstacle.box(SIZE, pose=H))
    qs = rng.uniform(robot.lower, robot.upper, (args.configs, robot.dof))
    print(f"# point clouds: box surface {SIZE.tolist()} m, voxel {RES} m, {args.configs} arm7 configurations")
    print(f"commit {env['commit'][:10]}, {env['cpus']} CPUs, load {env['loadavg'][0]:.2f}\n")
    print("| points | build [ms] | query cloud [us] | query box [us] | ratio | max dev below box [mm] | "
          "above box [mm] | guarantee |")
    print("|---|---|---|---|---|---|---|---|")
    for n in (10_000, 100_000):
        pts = box_surface(n, rng)
        builds = []
        for _ in range(3):
            t = time.perf_counter()
            cloud = so.Scene(so.Obstacle.from_points(pts, resolution=RES, pose=H, name="cloud"))
            builds.append(time.perf_counter() - t)
        so.clearance(robot, cloud, qs[0])
        so.clearance(robot, box, qs[0])
        t = time.perf_counter()
        dc = np.array([so.clearance(robot, cloud, q) for q in qs])
        tc = (time.perf_counter() - t) / len(qs)
        world = pts @ H[:3, :3].T + H[:3, 3]
        from scipy.spatial import cKDTree

        tree = cKDTree(world)
        upper = np.array([min(tree.query(p.point_robot)[0] for p in so.distances(robot, cloud, q)) for q in qs])
        t = time.perf_counter()
        db = np.array([so.clearance(robot, box, q) for q in qs])
        tb = (time.perf_counter() - t) / len(qs)
        sep = db > 0.0
        below = float((db - dc)[sep].max())
        above = float((dc - db)[sep].max())
        ok = below <= np.sqrt(3.0) * RES + 1e-9 and bool(np.all(dc <= upper + 1e-9))
        print(f"| {n:,} | {1e3 * min(builds):.1f} | {1e6 * tc:.0f} | {1e6 * tb:.0f} | {tc / tb:.1f} | "
              f"{1e3 * below:.2f} | {1e3 * above:.2g} | {'PASS' if ok else 'MISS'} |")

    from splineopt.demo import avoid as demo_avoid

    st = demo_avoid.setup("arm7")
    v = rng.normal(size=(20_000, 3))
    sph = st.spec.radius * v / np.linalg.norm(v, axis=1, keepdims=True)
    P = np.eye(4)
    P[:3, 3] = st.centre
    scenes = {"sphere": so.Scene(so.Obstacle.sphere(st.spec.radius, pose=P)),
              "cloud (2e4 pts)": so.Scene(so.Obstacle.from_points(sph, resolution=RES, pose=P))}
    print("\n| check() of the demo trajectory | time [ms] | samples | conflicts | min clearance [mm] |")
    print("|---|---|---|---|---|")
    for label, sc in scenes.items():
        so.check(st.trajectory, st.robot, sc, margin=0.02)
        rep = so.check(st.trajectory, st.robot, sc, margin=0.02)
        print(f"| {label} | {1e3 * rep.compute_time:.1f} | {rep.samples} | {len(rep.conflicts)} | "
              f"{1e3 * rep.min_clearance:.1f} |")

    print("\n| retime: waypoints x dof | duration [s] | toppra optimal [s] | ratio | time [ms] |")
    print("|---|---|---|---|---|")
    ratios = []
    for k, dof in ((6, 7), (10, 7), (20, 7), (40, 6), (8, 2)):
        q = np.cumsum(rng.normal(0.0, 0.5, (k, dof)), axis=0)
        r = retime_report(q, max_velocity=rng.uniform(1.0, 2.0, dof), max_acceleration=rng.uniform(2.0, 5.0, dof))
        ratios.append(r.duration / r.optimal_duration)
        print(f"| {k} x {dof} | {r.duration:.2f} | {r.optimal_duration:.2f} | {ratios[-1]:.3f} | "
              f"{1e3 * r.compute_time:.0f} |")
    print(f"\nretime duration / toppra optimal: median {np.median(ratios):.3f}, max {max(ratios):.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
