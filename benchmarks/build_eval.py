"""Planning and evaluation cost of every engine, side by side with scipy on the same data.

Problem suite: n knots (n = 10 ... 1e5), 7 joints, intervals uniform in [0.8, 1.2] s (seeded), positions
standard normal [rad], v0 = vn = 0.  Peers, built in the same process on the same data:
``scipy.interpolate.CubicSpline(t, q, bc_type="clamped")`` and
``make_interp_spline(t, q, k=3, bc_type=([(1, 0)], [(1, 0)]))``.

Measured per engine and n:

* planning time (median over repeats),
* one-point evaluation near the start and near the end (median per call over many calls),
* a batch of 1e6 random points.

Targets (printed with PASS/MISS at the end): cubic and bspline planning <= 1.0x make_interp_spline at
n = 1e4 and 1e5; one-point evaluation <= 5 µs median and end/start <= 1.3 at 1e5 knots; 1e6 points in
<= 0.5 s.

Usage::

    python benchmarks/build_eval.py [--quick] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline, make_interp_spline

import splineopt as so

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _bench  # noqa: E402  (the benchmarks' shared helper, next to this script)

DOF = 7
SIZES = (10, 100, 1_000, 10_000, 100_000)
QUICK_SIZES = (10, 100, 1_000, 10_000)
BATCH = 1_000_000
QUICK_BATCH = 200_000
SEED = 20240

TARGET_PLAN_RATIO = 1.0  # ours / make_interp_spline, cubic and bspline, n >= 1e4
TARGET_ONE_POINT_US = 5.0
TARGET_END_START = 1.3
TARGET_BATCH_S = 0.5  # for 1e6 points


#: the clock of every timing: wall time by default, process CPU time with --clock cpu (on a shared, loaded
#: machine the CPU time shows what the code costs without the waits for other processes)
CLOCK = time.perf_counter


def environment() -> dict:
    """Versions, commit and load, stored with the results."""
    return _bench.environment(CLOCK.__name__)


def problem(n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(SEED + n)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.8, 1.2, n - 1))])
    q = rng.normal(0.0, 1.0, (n, DOF))
    return t, q


def median_time(fn, *, budget: float = 0.3, min_repeats: int = 3, max_repeats: int = 200) -> float:
    """Median wall time [s] of fn() over repeats filling about ``budget`` seconds."""
    times = []
    start = time.perf_counter()
    while len(times) < max_repeats and (len(times) < min_repeats or time.perf_counter() - start < budget):
        t0 = CLOCK()
        fn()
        times.append(CLOCK() - t0)
    return statistics.median(times)


def per_call(fn, x: float, *, inner: int = 200, outer: int = 60) -> float:
    """Median over ``outer`` loops of the mean time [s] of one call fn(x) in a loop of ``inner`` calls."""
    for _ in range(inner):
        fn(x)
    samples = []
    for _ in range(outer):
        t0 = CLOCK()
        for _ in range(inner):
            fn(x)
        samples.append((CLOCK() - t0) / inner)
    return statistics.median(samples)


def scipy_peers(t: np.ndarray, q: np.ndarray) -> dict:
    zero = np.zeros(DOF)
    return {
        "CubicSpline": lambda: CubicSpline(t, q, bc_type="clamped"),
        "make_interp_spline": lambda: make_interp_spline(t, q, k=3, bc_type=([(1, zero)], [(1, zero)])),
    }


def measure(n: int, batch: int) -> list[dict]:
    t, q = problem(n)
    rng = np.random.default_rng(SEED)
    ts = rng.uniform(t[0], t[-1], batch)
    h0, h1 = t[1] - t[0], t[-1] - t[-2]
    x_start, x_end = t[0] + 0.37 * h0, t[-1] - 0.37 * h1
    budget = 0.3 if n <= 10_000 else 1.0
    rows = []
    builders = {e: (lambda e=e: so.plan(t, q, engine=e)) for e in so.ENGINES}
    builders.update(scipy_peers(t, q))
    for name, build in builders.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", so.IllConditionedWarning)
            plan_s = median_time(build, budget=budget)
            obj = build()
        start_s = per_call(obj, x_start)
        end_s = per_call(obj, x_end)
        batch_s = median_time(lambda obj=obj: obj(ts), budget=budget, min_repeats=3, max_repeats=7)
        rows.append({"n": n, "name": name, "plan_s": plan_s, "eval_start_s": start_s, "eval_end_s": end_s,
                     "batch_s": batch_s, "batch_points": batch})
    mis = next(r for r in rows if r["name"] == "make_interp_spline")
    cs = next(r for r in rows if r["name"] == "CubicSpline")
    for r in rows:
        r["plan_vs_mis"] = r["plan_s"] / mis["plan_s"]
        r["plan_vs_cs"] = r["plan_s"] / cs["plan_s"]
        r["start_vs_cs"] = r["eval_start_s"] / cs["eval_start_s"]
        r["end_vs_start"] = r["eval_end_s"] / r["eval_start_s"]
        r["batch_vs_cs"] = r["batch_s"] / cs["batch_s"]
    return rows


def print_table(rows: list[dict]) -> None:
    head = (f"{'n':>7} {'engine':<19} {'plan [ms]':>10} {'/mis':>6} {'/cs':>6} {'1pt start [µs]':>14} "
            f"{'1pt end [µs]':>12} {'end/start':>9} {'/cs':>6} {'batch [s]':>9} {'/cs':>6}")
    print(head)
    print("-" * len(head))
    for r in rows:
        print(f"{r['n']:>7} {r['name']:<19} {r['plan_s'] * 1e3:>10.3f} {r['plan_vs_mis']:>6.2f} "
              f"{r['plan_vs_cs']:>6.2f} {r['eval_start_s'] * 1e6:>14.2f} {r['eval_end_s'] * 1e6:>12.2f} "
              f"{r['end_vs_start']:>9.2f} {r['start_vs_cs']:>6.2f} {r['batch_s']:>9.3f} "
              f"{r['batch_vs_cs']:>6.2f}")


def check_targets(rows: list[dict], batch: int) -> list[dict]:
    out = []

    def add(what: str, value: float, limit: float, unit: str = "") -> None:
        out.append({"target": what, "value": value, "limit": limit, "pass": bool(value <= limit),
                    "unit": unit})

    sizes = sorted({r["n"] for r in rows})
    for n in (10_000, 100_000):
        if n not in sizes:
            continue
        for e in ("cubic", "bspline"):
            r = next(x for x in rows if x["n"] == n and x["name"] == e)
            add(f"plan {e} / make_interp_spline at n={n}", r["plan_vs_mis"], TARGET_PLAN_RATIO, "x")
    big = max(sizes)
    for e in so.ENGINES:
        r = next(x for x in rows if x["n"] == big and x["name"] == e)
        add(f"one-point {e} median (start) at n={big}", r["eval_start_s"] * 1e6, TARGET_ONE_POINT_US, "µs")
        add(f"one-point {e} median (end) at n={big}", r["eval_end_s"] * 1e6, TARGET_ONE_POINT_US, "µs")
        add(f"one-point {e} end/start at n={big}", r["end_vs_start"], TARGET_END_START, "x")
        per_million = r["batch_s"] * 1e6 / batch
        add(f"1e6 points {e} at n={big}", per_million, TARGET_BATCH_S, "s")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="n up to 1e4 and 2e5-point batches")
    ap.add_argument("--json", type=Path, default=Path(__file__).parent / "results" / "build_eval.json")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="time with the wall clock (default) or the process CPU time")
    args = ap.parse_args(argv)
    global CLOCK
    CLOCK = _bench.clock(args.clock)
    env_start = environment()
    _bench.announce(args.clock, env_start)
    sizes, batch = (QUICK_SIZES, QUICK_BATCH) if args.quick else (SIZES, BATCH)
    rows = []
    t0 = time.perf_counter()
    for n in sizes:
        print(f"n = {n} ...", file=sys.stderr, flush=True)
        rows += measure(n, batch)
    print(f"\nplanning and evaluation, {DOF} joints, batch of {batch} points "
          f"(/mis, /cs: ours over make_interp_spline, CubicSpline)\n")
    print_table(rows)
    targets = check_targets(rows, batch)
    print("\ntargets:")
    for tg in targets:
        print(f"  {'PASS' if tg['pass'] else 'MISS'}  {tg['target']}: {tg['value']:.3g} {tg['unit']} "
              f"(limit {tg['limit']:g})")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    env_end = environment()
    print(f"load average at the end {env_end['loadavg'][0]:.2f}")
    info = {**env_start, "loadavg_end": env_end["loadavg"], "quick": args.quick,
            "seconds": time.perf_counter() - t0, "dof": DOF, "batch_points": batch}
    args.json.write_text(json.dumps({"info": info, "rows": rows, "targets": targets}, indent=1),
                         encoding="utf-8")
    print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
