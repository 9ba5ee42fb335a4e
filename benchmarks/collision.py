"""Collision benchmarks: clearance queries and certified check() for the 7-joint arm.

Run ``python benchmarks/collision.py``.  Prints median times over repeated runs; targets:
one configuration against one convex obstacle <= 50 us, check() of a 2 s span <= 5 ms, and one clearance
query of the example-robot-data Panda against a box <= 1.5x pinocchio's ``computeDistances`` on the same
geometry in the same run (:func:`bench_pinocchio_ratio`).
"""

from __future__ import annotations

import functools
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import splineopt.models as models  # noqa: E402
from splineopt.geometry.certify import check  # noqa: E402
from splineopt.geometry.obstacles import Obstacle, Scene  # noqa: E402
from splineopt.geometry.proximity import engine_for  # noqa: E402
from splineopt.geometry.queries import clearance  # noqa: E402

SEED = 483
HOME = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])


def at(xyz, rpy=(0.0, 0.0, 0.0)):
    from splineopt.geometry.elements import rpy_matrix

    H = np.eye(4)
    H[:3, :3] = rpy_matrix(rpy)
    H[:3, 3] = xyz
    return H


def timings_us(fn, number=200, repeat=15):
    """(median, best) time per call [us] over ``repeat`` runs of ``number`` calls."""
    runs = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        runs.append((time.perf_counter() - t0) / number)
    return statistics.median(runs) * 1e6, min(runs) * 1e6


def interleaved_us(fns, number=20, repeat=40):
    """Median time per call [us] of each of ``fns``, measured in alternating batches of ``number`` calls
    (``repeat`` batches each), so that all of them see the same machine load."""
    runs = [[] for _ in fns]
    for _ in range(repeat):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            runs[k].append((time.perf_counter() - t0) / number)
    return [statistics.median(r) * 1e6 for r in runs]


def scenes():
    rng = np.random.default_rng(SEED)
    # the trajectory passes the box at about 0.1 m
    box = Scene([Obstacle.box([0.3, 0.3, 0.3], pose=at([0.9, 0.0, 0.3]), name="box")])
    mesh_box = Scene([models.obstacle("box", pose=at([0.9, 0.0, 0.3]), scale=0.3)])
    torus = Scene([models.obstacle("torus", pose=at([0.95, 0.0, 0.35], [0.3, 1.2, 0.0]), decompose="none")])
    many = []
    for i in range(20):
        u = rng.standard_normal(3)
        u[2] = abs(u[2])
        xyz = u / np.linalg.norm(u) * rng.uniform(1.05, 1.5) + [0.0, 0.0, 0.2]  # a shell around the arm
        H = at(xyz, rng.uniform(-np.pi, np.pi, 3))
        if i % 2:
            many.append(Obstacle.box(rng.uniform(0.05, 0.2, 3), pose=H, name=f"o{i}"))
        else:
            many.append(Obstacle.sphere(rng.uniform(0.04, 0.1), pose=H, name=f"o{i}"))
    return {"box (primitive)": box, "box (convex mesh)": mesh_box, "torus (1000-face BVH)": torus,
            "20 obstacles": Scene(many)}


def table(title, header, rows):
    print(f"\n{title}")
    widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
    line = "  ".join(str(h).ljust(w) for h, w in zip(header, widths))
    print(line)
    print("-" * len(line))
    for r in rows:
        print("  ".join(str(x).ljust(w) for x, w in zip(r, widths)))


def bench_clearance(robot):
    rows = []
    q = HOME
    for name, sc in scenes().items():
        eng = engine_for(robot, sc)
        out = [name, f"{clearance(robot, sc, q):+.4f}"]
        for method in ("spheres", "loop", "broadphase"):
            med, best = timings_us(functools.partial(clearance, robot, sc, q, method=method))
            out.append(f"{med:.1f} ({best:.1f})")
        med, best = timings_us(functools.partial(_engine_query, eng, q))
        out.append(f"{med:.1f} ({best:.1f})")
        q0 = eng.queries
        _engine_query(eng, q)
        out.append(str(eng.queries - q0))
        rows.append(out)
    table(
        "clearance(arm7 convex, one configuration) -- median (best) [us]",
        ["scene", "clearance [m]", "spheres (default)", "python-fcl loop", "fcl broadphase",
         "engine, unchecked", "exact queries"],
        rows,
    )
    return rows


def _engine_query(eng, q):
    return eng.min_over(eng.set_state(q, 0.0))


def arm_trajectory(rng, duration=10.0, n_knots=20):
    import splineopt

    times = np.linspace(0.0, duration, n_knots)
    pos = HOME + 0.25 * rng.standard_normal((n_knots, 7))
    return splineopt.plan(times, pos)


def bench_check(robot):
    import splineopt

    if not hasattr(splineopt, "plan"):
        print("\ncheck(): splineopt.plan is not available; skipped")
        return []
    rng = np.random.default_rng(SEED)
    traj = arm_trajectory(rng)
    rows = []
    for name, sc in scenes().items():
        for span, label in (((0.0, 10.0), "10 s"), ((4.0, 6.0), "2 s")):
            times = []
            for _ in range(15):
                rep = check(traj, robot, sc, margin=0.01, t_span=span)
                times.append(rep.compute_time)
            rows.append([name, label, f"{statistics.median(times) * 1e3:.2f} ({min(times) * 1e3:.2f})",
                         str(rep.certified), str(len(rep.conflicts)), str(rep.evaluations), str(rep.queries),
                         f"{rep.min_clearance:+.4f}"])
    table(
        "check(arm7 convex, 20-knot 10 s B-spline, margin 0.01 m) -- median (best) [ms]",
        ["scene", "span", "time", "certified", "conflicts", "evaluations", "exact queries", "min clearance [m]"],
        rows,
    )
    return rows


def _erd_panda() -> tuple[Path, Path] | None:
    """(panda.urdf, the folder ``package://`` resolves in) of example-robot-data, or None."""
    import importlib.metadata

    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        return None
    for f in dist.files or []:
        if str(f).endswith("share/example-robot-data/package.xml"):
            share = Path(dist.locate_file(f)).parent.parent
            return share / "example-robot-data/robots/panda_description/urdf/panda.urdf", share
    return None


def bench_pinocchio_ratio(rounds: int = 7) -> float | None:
    """One clearance query of the example-robot-data Panda (convex links) against a box, splineopt against
    pinocchio's ``computeDistances`` on the same geometry in the same run; the median over ``rounds`` rounds
    of the ratio of median times, the two measured in alternating batches of 20 calls (the same load).

    Like for like: the same 17 convex link geometries (coal convex hulls of the URDF meshes, the finger
    boxes as boxes) against one 0.2 m box, the same configuration, both from q (forward kinematics and
    placement included), both exact signed distances (coal's GJK / EPA, at the same tolerance: pinocchio's
    requests get splineopt's ``COAL_GJK_TOLERANCE``).  pinocchio computes every pair (17) and returns the
    index of the smallest; splineopt returns the smallest distance and asks only the pairs its bounds
    cannot rule out (the number is printed).  The "all pairs" column is splineopt asking every pair too
    (``method="loop"``).
    """
    import coal
    import pinocchio as pin

    import splineopt as so
    from splineopt.geometry.proximity import COAL_GJK_TOLERANCE

    found = _erd_panda()
    if found is None:
        print("\nPanda ratio: example-robot-data is not installed; skipped")
        return None
    urdf, share = found
    robot = so.Robot.from_urdf(urdf, package_dirs=[share])
    model = pin.buildModelFromUrdf(str(urdf))
    gm = pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.COLLISION, package_dirs=[str(share)])
    for g in gm.geometryObjects:
        if isinstance(g.geometry, coal.BVHModelBase):
            g.geometry.buildConvexRepresentation(False)
            g.geometry = g.geometry.convex
    H = at([0.55, 0.0, 0.45])
    bid = gm.addGeometryObject(pin.GeometryObject("box", 0, 0, pin.SE3(np.eye(3), H[:3, 3]), coal.Box(0.2, 0.2, 0.2)))
    for i in range(bid):
        gm.addCollisionPair(pin.CollisionPair(i, bid))
    data, gd = model.createData(), pin.GeometryData(gm)
    for k in range(len(gm.collisionPairs)):
        gd.distanceRequests[k].gjk_tolerance = COAL_GJK_TOLERANCE
        gd.distanceRequests[k].epa_tolerance = COAL_GJK_TOLERANCE
    q = pin.neutral(model)
    q[:7] = HOME
    sc = so.Scene([so.Obstacle.box([0.2, 0.2, 0.2], pose=H)])
    qq = q[: robot.dof].copy()
    if len(robot.elements) != bid:
        print(f"\nPanda ratio: splineopt has {len(robot.elements)} collision elements, pinocchio {bid}: not the same "
              "pairs; skipped")
        return None
    rows = []
    ratios, ratios_all = [], []
    fns = (lambda: pin.computeDistances(model, data, gm, gd, q), lambda: so.clearance(robot, sc, qq),
           lambda: so.clearance(robot, sc, qq, method="loop"))
    for _ in range(rounds):
        t_pin, t_so, t_all = interleaved_us(fns)
        ratios.append(t_so / t_pin)
        ratios_all.append(t_all / t_pin)
        rows.append([f"{t_pin:.1f}", f"{t_so:.1f}", f"{t_so / t_pin:.2f}", f"{t_all:.1f}", f"{t_all / t_pin:.2f}"])
    k = pin.computeDistances(model, data, gm, gd, q)
    d_pin = gd.distanceResults[k].min_distance
    eng = engine_for(robot, sc)
    q0 = eng.queries
    d_so = so.clearance(robot, sc, qq)
    asked = eng.queries - q0
    table(f"Panda (example-robot-data, convex links) vs a box: one clearance query [us] (clearance "
          f"{d_so:+.6f} m, pinocchio {d_pin:+.6f} m; exact pairs asked: splineopt {asked}, pinocchio "
          f"{len(gm.collisionPairs)})",
          ["pinocchio computeDistances", "splineopt clearance", "ratio", "splineopt, all pairs", "ratio"], rows)
    print(f"  median ratio, all pairs asked: {statistics.median(ratios_all):.2f}x")
    return statistics.median(ratios)


def main() -> None:
    robot = models.robot("arm7")
    print(f"robot: {robot}")
    print(f"load average before the run: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs "
          "(times grow with the load of a shared machine)")
    rows = bench_clearance(robot)
    rows2 = bench_check(robot)
    print("\ntargets (median)")
    print(f"  one configuration vs one convex obstacle: {rows[0][2]} us (target <= 50 us)")
    two = [r[2] for r in rows2 if r[1] == "2 s" and r[0] == "box (primitive)"]
    if two:
        print(f"  check() of a 2 s span (box scene): {two[0]} ms (target <= 5 ms)")
    ratio = bench_pinocchio_ratio()
    if ratio is not None:
        print(f"  Panda clearance query / pinocchio computeDistances: {ratio:.2f}x (target <= 1.5x)  -> "
              f"{'PASS' if ratio <= 1.5 else 'MISS'}")


if __name__ == "__main__":
    main()
