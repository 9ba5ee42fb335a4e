"""Time per local modification against the number of knots, side by side with a scipy rebuild.

Problem suite: n knots (n = 10 ... 1e6), 7 joints, intervals uniform in [0.8, 1.2] s (seeded), positions
standard normal [rad], v0 = vn = 0; each modification moves one interior knot by a fixed random
displacement (|m| ~ 0.1 rad per joint).  "five-point" (Theorem 1) needs uniform knots, so it runs on a
uniform-knot trajectory with the same positions.

For every method:

* **first call per knot**: ``base.modify(i, m)`` on knots not modified before, so the call also computes and
  caches what depends on the knot times (B-spline weights, patch gain matrices); median over up to 15 knots;
* **cached call**: the same modification repeated on the same base trajectory (median per call);

* **prepare** (n = 100, 1000, 10000): ``traj.prepare_modifications(method, criterion=...)`` on a freshly
  planned trajectory (its own lineage: nothing cached; planning is not timed), median over repeats, in ms
  per 100 knots; then the **first call after prepare** at the same knots as the first-call table;

and for the peers, the time to rebuild the whole spline from the modified data (the copy of the data is not
timed): ``CubicSpline(t, q_new, bc_type="clamped")`` and ``make_interp_spline(t, q_new, k=3, ...)``.
"recompute" (the global baseline of paper 3.1) is timed too but is not a local method.

The B-spline corrections come from the compiled kernel (:mod:`splineopt.modify._correction_kernels`), loaded
by ``Trajectory.warm_up()`` before any clock starts, as the planner and the certified check load it;
``--no-compiled`` times the numpy path instead.

Targets (PASS/MISS printed at the end): the first call at an uncached knot <= 100 µs at every n >= 100 (n = 10
also pays one-time imports), or else all knots prepared (``Planner.prepare``) in <= 20 ms per 100 knots at
n = 100, 1000, 10000 with the first call after prepare <= 100 µs; every local method <= 20 µs median per
cached modification; t(1e6)/t(10) <= 1.5; >= 100x faster than the scipy rebuild at n = 1e4.

Usage::

    python benchmarks/modify_scaling.py [--quick] [--no-compiled] [--json PATH]
"""

from __future__ import annotations

import argparse
import gc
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
SIZES = (10, 100, 1_000, 10_000, 100_000, 1_000_000)
QUICK_SIZES = (10, 100, 1_000, 10_000)
SEED = 777
FIRST_CALL_KNOTS = 15
#: recompute is O(n); above this many knots it is skipped (its 1e5 time already shows the trend)
RECOMPUTE_MAX_N = 100_000

TARGET_CACHED_US = 20.0
#: the first call at a knot whose weights are not cached [µs], from this n on (n = 10 pays one-time imports)
TARGET_FIRST_US = 100.0
FIRST_FROM_N = 100
#: prepare_modifications of every knot [ms per 100 knots], at these n
TARGET_PREPARE_MS_PER_100 = 20.0
PREPARE_SIZES = (100, 1_000, 10_000)
TARGET_GROWTH = 1.5
TARGET_SPEEDUP_N = 10_000
TARGET_SPEEDUP = 100.0

#: (label, engine, method, criterion, uniform knots)
METHODS = (
    ("cubic/trig3", "cubic", "trig3", "S", False),
    ("cubic/trig4", "cubic", "trig4", "S", False),
    ("cubic/quintic", "cubic", "quintic", "S", False),
    ("bspline/one-point", "bspline", "one-point", "S", False),
    ("bspline/three-point", "bspline", "three-point", "S", False),
    ("bspline/five-point", "bspline", "five-point", "S", True),
    ("bspline/optimal S", "bspline", "optimal", "S", False),
    ("bspline/optimal minmax", "bspline", "optimal", "minmax", False),
    ("bspline/optimal L2", "bspline", "optimal", "L2", False),
    ("trig3/local", "trig3", "local", "S", False),
    ("trig4/local", "trig4", "local", "S", False),
    ("cubic/recompute", "cubic", "recompute", "S", False),
)
LOCAL = [m[0] for m in METHODS if m[2] != "recompute"]


#: the clock of every timing: wall time by default, process CPU time with --clock cpu (on a shared, loaded
#: machine the CPU time shows what the code costs without the waits for other processes)
CLOCK = time.perf_counter


def environment() -> dict:
    """Versions, commit and load, stored with the results."""
    return _bench.environment(CLOCK.__name__)


def problem(n: int, uniform: bool) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(SEED)
    h = np.ones(n - 1) if uniform else rng.uniform(0.8, 1.2, n - 1)
    t = np.concatenate([[0.0], np.cumsum(h)])
    q = np.random.default_rng(SEED + 1).normal(0.0, 1.0, (n, DOF))
    return t, q


def per_call(fn, *, inner: int = 50, outer: int = 200) -> float:
    """Median over ``outer`` loops of the mean time [s] of one fn() in a loop of ``inner`` calls."""
    for _ in range(inner):
        fn()
    samples = []
    for _ in range(outer):
        t0 = CLOCK()
        for _ in range(inner):
            fn()
        samples.append((CLOCK() - t0) / inner)
    return statistics.median(samples)


def once(fn) -> float:
    t0 = CLOCK()
    fn()
    return CLOCK() - t0


def median_time(fn, *, budget: float, min_repeats: int = 3) -> float:
    times = []
    start = time.perf_counter()
    while len(times) < min_repeats or time.perf_counter() - start < budget:
        times.append(once(fn))
    return statistics.median(times)


def knots_for(n: int) -> list[int]:
    """Interior knots usable by every method (five-point needs 4 <= i <= n-4 with n intervals)."""
    lo, hi = 4, n - 5
    count = min(FIRST_CALL_KNOTS + 1, hi - lo + 1)
    return sorted({int(k) for k in np.linspace(lo, hi, count).round()})


def measure(n: int) -> dict:
    rng = np.random.default_rng(SEED + 2)
    m = rng.uniform(-0.1, 0.1, DOF)
    knots = knots_for(n)
    i_cached, first_knots = knots[len(knots) // 2], [k for k in knots if k != knots[len(knots) // 2]]
    result = {"n": n, "methods": {}, "scipy": {}}
    bases: dict[tuple[str, bool], so.Trajectory] = {}
    for label, engine, method, criterion, uniform in METHODS:
        if method == "recompute" and n > RECOMPUTE_MAX_N:
            why = f"O(n) global baseline, skipped above {RECOMPUTE_MAX_N} knots"
            result["methods"][label] = {"skipped": why}
            continue
        key = (engine, uniform)
        if key not in bases:
            t, q = problem(n, uniform)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", so.IllConditionedWarning)
                bases[key] = so.plan(t, q, engine=engine)
                bases[key].warm_up()  # the compiled code, loaded once per process (not timed)
        base = bases[key]
        def call(k: int, base=base, method=method, criterion=criterion) -> so.Trajectory:
            return base.modify(k, m, method=method, criterion=criterion)

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", so.IllConditionedWarning)
            if method == "recompute":
                first = [once(lambda: call(i_cached))]
                cached = median_time(lambda: call(i_cached), budget=0.3 if n <= 10_000 else 1.0)
            else:
                first = [once(lambda k=k: call(k)) for k in first_knots]
                cached = per_call(lambda: call(i_cached))
        first_med = statistics.median(first)
        result["methods"][label] = {"first_s": first_med, "first_max_s": max(first),
                                    "first_count": len(first), "cached_s": cached}
        extra = ""
        if method != "recompute" and n in PREPARE_SIZES:
            prep = measure_prepare(n, engine, method, criterion, uniform, first_knots, m)
            result["methods"][label].update(prep)
            extra = (f"   prepare {prep['prepare_ms_per_100']:7.2f} ms/100 knots   after prepare "
                     f"{prep['first_prepared_s'] * 1e6:8.1f} µs")
        print(f"  {label:<24} first {first_med * 1e6:10.1f} µs   cached {cached * 1e6:10.2f} µs{extra}",
              file=sys.stderr, flush=True)
    bases.clear()
    gc.collect()
    t, q = problem(n, False)
    q_new = q.copy()
    q_new[i_cached] += m
    zero = np.zeros(DOF)
    budget = 0.3 if n <= 10_000 else 1.0
    result["scipy"]["CubicSpline"] = median_time(lambda: CubicSpline(t, q_new, bc_type="clamped"),
                                                 budget=budget)
    result["scipy"]["make_interp_spline"] = median_time(
        lambda: make_interp_spline(t, q_new, k=3, bc_type=([(1, zero)], [(1, zero)])), budget=budget)
    return result


def measure_prepare(n: int, engine: str, method: str, criterion: str, uniform: bool, knots: list[int],
                    m: np.ndarray) -> dict:
    """prepare_modifications on fresh trajectories (median over repeats) and the first call per knot after
    it (median over ``knots``, one fresh prepared trajectory)."""
    t, q = problem(n, uniform)
    repeats = 5 if n <= 1_000 else 3
    times = []
    for _ in range(repeats):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", so.IllConditionedWarning)
            fresh = so.plan(t, q, engine=engine)
        gc.collect()
        t0 = CLOCK()
        fresh.prepare_modifications(method, criterion=criterion)
        times.append(CLOCK() - t0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", so.IllConditionedWarning)
        first = [once(lambda k=k: fresh.modify(k, m, method=method, criterion=criterion)) for k in knots]
    prep = statistics.median(times)
    return {"prepare_s": prep, "prepare_max_s": max(times), "prepare_ms_per_100": prep * 1e3 / (n / 100.0),
            "first_prepared_s": statistics.median(first), "first_prepared_max_s": max(first)}


def fmt_us(x: float | None) -> str:
    return f"{x * 1e6:10.2f}" if x is not None else f"{'–':>10}"


def print_tables(results: list[dict]) -> None:
    sizes = [r["n"] for r in results]
    head = f"{'method':<24}" + "".join(f"{n:>10}" for n in sizes)
    for key, title in (("cached_s", "cached call [µs] (same modification repeated on the same base)"),
                       ("first_s", "first call per knot [µs] (computes and caches the weights; median)")):
        print(f"\n{title}\n{head}\n{'-' * len(head)}")
        for label, *_ in METHODS:
            cells = [r["methods"][label].get(key) for r in results]
            print(f"{label:<24}" + "".join(fmt_us(c) for c in cells))
    psizes = [r["n"] for r in results if r["n"] in PREPARE_SIZES]
    if psizes:
        phead = f"{'method':<24}" + "".join(f"{n:>10}" for n in psizes)
        by_n = {r["n"]: r for r in results}
        print(f"\nprepare: all knots' weights [ms per 100 knots] (prepare_modifications, fresh lineage; "
              f"median; target <= {TARGET_PREPARE_MS_PER_100:g})\n{phead}\n{'-' * len(phead)}")
        for label in LOCAL:
            cells = [by_n[n]["methods"][label]["prepare_ms_per_100"] for n in psizes]
            verdict = "PASS" if max(cells) <= TARGET_PREPARE_MS_PER_100 else "MISS"
            print(f"{label:<24}" + "".join(f"{c:10.2f}" for c in cells) + f"   {verdict}")
        print(f"\nfirst call per knot after prepare [µs] (median over the same knots; target <= "
              f"{TARGET_FIRST_US:g})\n{phead}\n{'-' * len(phead)}")
        for label in LOCAL:
            cells = [by_n[n]["methods"][label]["first_prepared_s"] for n in psizes]
            verdict = "PASS" if max(cells) * 1e6 <= TARGET_FIRST_US else "MISS"
            print(f"{label:<24}" + "".join(fmt_us(c) for c in cells) + f"   {verdict}")
    print(f"\nscipy rebuild of the modified data [µs]\n{head}\n{'-' * len(head)}")
    for peer in ("CubicSpline", "make_interp_spline"):
        print(f"{peer:<24}" + "".join(fmt_us(r["scipy"][peer]) for r in results))


def ratios(results: list[dict]) -> list[dict]:
    rows = []
    by_n = {r["n"]: r for r in results}
    lo, hi = min(by_n), max(by_n)
    ref = by_n.get(TARGET_SPEEDUP_N)
    for label in LOCAL:
        cached = {n: by_n[n]["methods"][label].get("cached_s") for n in by_n}
        row = {"method": label, "cached_max_us": max(c for c in cached.values() if c) * 1e6,
               "growth": cached[hi] / cached[lo], "growth_range": (lo, hi)}
        if ref is not None:
            c = ref["methods"][label]["cached_s"]
            row["speedup_vs_cs"] = ref["scipy"]["CubicSpline"] / c
            row["speedup_vs_mis"] = ref["scipy"]["make_interp_spline"] / c
        rows.append(row)
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="n up to 1e4 only")
    ap.add_argument("--json", type=Path, default=Path(__file__).parent / "results" / "modify_scaling.json")
    ap.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                    help="time with the wall clock (default) or the process CPU time")
    ap.add_argument("--no-compiled", action="store_true",
                    help="the B-spline corrections by the numpy path (the compiled kernel turned off)")
    args = ap.parse_args(argv)
    if args.no_compiled:
        from splineopt.modify.bspline_compiled import use_compiled_corrections

        use_compiled_corrections(False)
    global CLOCK
    CLOCK = _bench.clock(args.clock)
    env_start = environment()
    _bench.announce(args.clock, env_start)
    sizes = QUICK_SIZES if args.quick else SIZES
    t0 = time.perf_counter()
    results = []
    for n in sizes:
        print(f"n = {n} ...", file=sys.stderr, flush=True)
        results.append(measure(n))
    print(f"\nmodification cost, {DOF} joints")
    print_tables(results)
    rat = ratios(results)
    print(f"\nratios (cached calls): growth = t(n={results[-1]['n']}) / t(n={results[0]['n']}); "
          f"speed-up = scipy rebuild / ours at n = {TARGET_SPEEDUP_N}")
    print(f"{'method':<24}{'max [µs]':>10}{'growth':>8}{'vs CubicSpline':>16}{'vs make_interp':>16}")
    for r in rat:
        cs, mis = r.get("speedup_vs_cs", float("nan")), r.get("speedup_vs_mis", float("nan"))
        print(f"{r['method']:<24}{r['cached_max_us']:>10.2f}{r['growth']:>8.2f}{cs:>15.0f}x{mis:>15.0f}x")
    targets = []
    for r in rat:
        targets.append({"target": f"{r['method']} cached <= {TARGET_CACHED_US} µs at every n",
                        "value": r["cached_max_us"], "pass": r["cached_max_us"] <= TARGET_CACHED_US})
        lo, hi = r["growth_range"]
        targets.append({"target": f"{r['method']} t({hi})/t({lo}) <= {TARGET_GROWTH}", "value": r["growth"],
                        "pass": r["growth"] <= TARGET_GROWTH})
        if "speedup_vs_cs" in r:
            s = min(r["speedup_vs_cs"], r["speedup_vs_mis"])
            what = f"{r['method']} >= {TARGET_SPEEDUP:g}x faster than scipy's rebuild at n={TARGET_SPEEDUP_N}"
            targets.append({"target": what, "value": s, "pass": s >= TARGET_SPEEDUP})
    for label in LOCAL:  # the real-time target of the first call at a knot whose weights are not cached
        firsts = [r["methods"][label]["first_s"] * 1e6 for r in results if r["n"] >= FIRST_FROM_N]
        if firsts:
            targets.append({"target": f"{label} first call <= {TARGET_FIRST_US} µs at every n >= {FIRST_FROM_N} "
                                      f"(median over knots)", "value": max(firsts),
                            "pass": max(firsts) <= TARGET_FIRST_US})
    for label in LOCAL:  # ... or every knot prepared in Planner.prepare, O(n), and then a cached first call
        rows = [r["methods"][label] for r in results if r["n"] in PREPARE_SIZES]
        if rows:
            worst = max(x["prepare_ms_per_100"] for x in rows)
            targets.append({"target": f"{label} prepare <= {TARGET_PREPARE_MS_PER_100:g} ms per 100 knots at n = "
                                      f"{', '.join(str(r['n']) for r in results if r['n'] in PREPARE_SIZES)} "
                                      f"(median)", "value": worst, "pass": worst <= TARGET_PREPARE_MS_PER_100})
            after = max(x["first_prepared_s"] for x in rows) * 1e6
            targets.append({"target": f"{label} first call after prepare <= {TARGET_FIRST_US:g} µs (median over "
                                      f"knots)", "value": after, "pass": after <= TARGET_FIRST_US})
            firsts = [r["methods"][label]["first_s"] * 1e6 for r in results if r["n"] >= FIRST_FROM_N]
            real_time = (max(firsts) <= TARGET_FIRST_US) or (worst <= TARGET_PREPARE_MS_PER_100
                                                             and after <= TARGET_FIRST_US)
            targets.append({"target": f"{label} real time: first call <= {TARGET_FIRST_US:g} µs, or prepared in "
                                      f"<= {TARGET_PREPARE_MS_PER_100:g} ms/100 knots and then <= "
                                      f"{TARGET_FIRST_US:g} µs", "value": max(firsts), "pass": real_time})
    print("\ntargets:")
    for tg in targets:
        print(f"  {'PASS' if tg['pass'] else 'MISS'}  {tg['target']}: {tg['value']:.3g}")
    args.json.parent.mkdir(parents=True, exist_ok=True)
    env_end = environment()
    print(f"load average at the end {env_end['loadavg'][0]:.2f}")
    info = {**env_start, "splineopt": str(Path(so.__file__).parent), "loadavg_end": env_end["loadavg"],
            "quick": args.quick, "compiled_corrections": not args.no_compiled,
            "seconds": time.perf_counter() - t0, "dof": DOF}
    args.json.write_text(json.dumps({"info": info, "results": results, "ratios": rat, "targets": targets},
                                    indent=1), encoding="utf-8")
    print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
