"""How tight ``Trajectory.speed_bound`` is, per engine, against a dense maximum.

Problem suite (seeded): random trajectories of 12 knots, 3 joints, intervals uniform in [0.5, 1.5] s, positions
standard normal [rad]; per engine 40 trajectories × 10 random intervals [a, b] of three kinds (inside one
segment, short spans like a collision sweep's step of 1-20 ms, and spans of 1-3 segments).  Engines: cubic,
bspline, trig3, trig4, and a cubic trajectory after one ``modify`` with each patch kind (quintic, trig3,
trig4 patches).

Measured per engine and nu = 1, 2: the ratio ``speed_bound(a, b, nu) / max_{dense} |q^(nu)|`` per joint (dense:
2001 points on [a, b], ``traj(ts, nu)``), median and maximum over all samples; any ratio below 1 is a
failure of the bound (counted as ``under``).  Also the per-call cost of ``speed_bound(a, a + 0.01)`` (median
over 2000 calls, nu = 1).

Target (PASS/MISS): every engine's median ratio ≤ 1.25 (the polynomial engines' bound is the exact maximum
for nu = 1, so this is "as tight as the polynomial engines' within 25 %"), and never under 1.

Usage::

    python benchmarks/speed_bound_tightness.py [--quick]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import splineopt as so

TARGET_MEDIAN = 1.25
DENSE = 2001


def _trajectories(rng: np.random.Generator, count: int):
    """Yield (label, trajectory) for every engine and patch kind."""
    for _ in range(count):
        n = 12
        t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, n - 1))])
        q = rng.standard_normal((n, 3))
        for engine in ("cubic", "bspline", "trig3", "trig4"):
            yield engine, so.plan(t, q, engine=engine)
        base = so.plan(t, q, engine="cubic")
        for method in ("quintic", "trig3", "trig4"):
            k = int(rng.integers(2, n - 2))
            yield f"cubic+{method}", base.modify(k, 0.3 * rng.standard_normal(3), method=method)


def _interval(rng: np.random.Generator, traj) -> tuple[float, float]:
    t = traj.times
    kind = rng.integers(3)
    if kind == 0:  # inside one segment
        k = int(rng.integers(traj.n_segments))
        a, b = np.sort(rng.uniform(t[k], t[k + 1], 2))
    elif kind == 1:  # a sweep step
        a = rng.uniform(t[0], t[-1] - 0.02)
        b = a + rng.uniform(0.001, 0.02)
    else:  # one to three segments
        k = int(rng.integers(traj.n_segments - 3))
        a = rng.uniform(t[k], t[k + 1])
        b = min(a + rng.uniform(1.0, 3.0), t[-1])
    return float(a), float(b)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 trajectories per engine instead of 40")
    args = ap.parse_args()
    rng = np.random.default_rng(20240611)
    ratios: dict[tuple[str, int], list[float]] = {}
    under: dict[str, int] = {}
    cost: dict[str, list[float]] = {}
    for label, traj in _trajectories(rng, 10 if args.quick else 40):
        for _ in range(10):
            a, b = _interval(rng, traj)
            ts = np.linspace(a, b, DENSE)
            for nu in (1, 2):
                dense = np.abs(traj(ts, nu)).max(axis=0)
                bound = traj.speed_bound(a, b, nu)
                ok = dense > 1e-9
                r = bound[ok] / dense[ok]
                ratios.setdefault((label, nu), []).extend(r.tolist())
                under[label] = under.get(label, 0) + int(np.sum(bound < dense))
        if len(cost.get(label, [])) < 3:
            a = float(traj.times[0]) + 0.37 * traj.duration
            reps = 2000
            t0 = time.perf_counter()
            for _ in range(reps):
                traj.speed_bound(a, a + 0.01)
            cost.setdefault(label, []).append((time.perf_counter() - t0) / reps * 1e6)
    print(f"{'engine':<16}{'nu':>3}{'median':>9}{'max':>9}{'under':>7}{'cost/call':>12}  target median <= "
          f"{TARGET_MEDIAN}")
    all_pass = True
    for (label, nu), r in ratios.items():
        med, top = statistics.median(r), max(r)
        ok = med <= TARGET_MEDIAN and under[label] == 0
        all_pass &= ok
        c = statistics.median(cost[label])
        print(f"{label:<16}{nu:>3}{med:>9.3f}{top:>9.3f}{under[label]:>7}{c:>10.1f}µs  {'PASS' if ok else 'MISS'}")
    print("overall:", "PASS" if all_pass else "MISS")


if __name__ == "__main__":
    main()
