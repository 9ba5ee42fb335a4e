"""The certified checks of the avoid suite's real-time events, replayed in one process.

    python benchmarks/check_split.py [--scenes N] [--reps R] [--out DIR]

Runs the 7-joint arm's events of ``avoid_suite.py`` (a planner prepared on the scene's trajectory, the obstacle
added, one ``avoid()``), keeps every ``check()`` call they make -- the first check against the new obstacle
(with the prepared swept spheres) and the re-checks of the changed spans -- and replays each call ``--reps``
times.  Per kind of call it reports the best time of each call, summed, and how much of it the compiled
sweep driver's kernel took (``drive_kernel``, timed around each call): the rest is the Python around it.
The best of many replays is what the code costs on this machine, without the phase of the machine that moves
the suite's medians between runs (the same code gave 1.25-2.58 ms event medians).

It then cuts the re-checks' spans and the first checks' trajectories into windows of 0.05-0.45 s (shorter
than ``certify.SPLIT_MIN_SPAN``) and checks each window with the self pairs on, both ways a short span can be
swept: the obstacle pairs and the self pairs apart (the compiled driver takes each; what ``check()`` does) and
one sample-by-sample sweep over every pair (``certify.SPLIT_SWEEPS = False``); it reports their times and
whether every verdict agrees.  No target of the real-time issue is measured here (the suite measures them);
the figures explain the suite's.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _bench  # noqa: E402  (the benchmarks' shared helper, next to this script)
import avoid_suite  # noqa: E402  (the suite's scenes)

from splineopt import Planner, Scene  # noqa: E402
from splineopt.geometry import certify, compiled_sweep  # noqa: E402
from splineopt.planner import core, detection  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
#: the window lengths [s] of the short-span comparison (all below certify.SPLIT_MIN_SPAN)
WINDOWS = (0.05, 0.15, 0.3, 0.45)
#: where in its span a window starts (fractions of the room left)
WINDOW_AT = (0.2, 0.5, 0.8)


class _KernelClock:
    """Times the compiled sweep driver's kernel while installed (the driver looks it up at each call)."""

    def __init__(self) -> None:
        self.drv = compiled_sweep._driver()
        self.total = 0.0
        self._kernel = None

    def __enter__(self) -> _KernelClock:
        if self.drv is not None:
            self._kernel = kernel = self.drv.drive_kernel

            def timed(*args: Any) -> int:
                t = time.perf_counter()
                try:
                    return kernel(*args)
                finally:
                    self.total += time.perf_counter() - t

            self.drv.drive_kernel = timed
        return self

    def __exit__(self, *exc: Any) -> None:
        if self._kernel is not None:
            self.drv.drive_kernel = self._kernel


def capture(n_scenes: int | None = None) -> list[dict[str, Any]]:
    """The ``check()`` calls of the arm's suite events: ``{"kind": "first" | "re", "args": ..., "kw": ...}``."""
    specs = [s for s in avoid_suite.make_suite() if s.robot == "arm7"][:n_scenes]
    calls: list[dict[str, Any]] = []
    real = certify.check

    def keep(traj: Any, robot: Any, scene: Any, **kw: Any) -> Any:
        swept = kw.get("swept")
        first = swept is not None and swept.built_on(traj)
        calls.append({"kind": "first" if first else "re", "args": (traj, robot, scene), "kw": dict(kw)})
        return real(traj, robot, scene, **kw)

    core.check, detection.check = keep, keep
    try:
        for spec in specs:
            b = avoid_suite.build(spec)
            planner = Planner(b.robot, Scene([]), margin=avoid_suite.MARGIN)
            planner.prepare(b.traj, t_now=spec.t_now)
            planner.add_obstacle(avoid_suite.make_obstacle(spec))
            planner.avoid(b.traj, t_now=spec.t_now)
    finally:
        core.check, detection.check = real, real
    return calls


def replay(calls: list[dict[str, Any]], reps: int) -> dict[str, dict[str, float]]:
    """Each call's best time over ``reps`` replays and the kernel's time in that replay, summed per kind:
    ``{kind: {"calls", "total_us", "kernel_us", "python_us"}}`` (per call, the means over the calls)."""
    best = [(np.inf, 0.0)] * len(calls)
    with _KernelClock() as clock:
        for _ in range(reps):
            for i, c in enumerate(calls):
                clock.total = 0.0
                t = time.perf_counter()
                certify.check(*c["args"], **c["kw"])
                dt = time.perf_counter() - t
                if dt < best[i][0]:
                    best[i] = (dt, clock.total)
    out = {}
    for kind in ("first", "re"):
        sel = [best[i] for i, c in enumerate(calls) if c["kind"] == kind]
        if sel:
            total = sum(x[0] for x in sel) / len(sel)
            kernel = sum(x[1] for x in sel) / len(sel)
            out[kind] = {"calls": len(sel), "total_us": 1e6 * total, "kernel_us": 1e6 * kernel,
                         "python_us": 1e6 * (total - kernel)}
    return out


def windows(calls: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Short windows of the calls' spans (see the module docstring), self pairs on, no swept spheres."""
    jobs = []
    for c in calls:
        a, b = c["kw"]["t_span"]
        for length in WINDOWS:
            for at in WINDOW_AT:
                u = a + at * max(b - a - length, 0.0)
                kw = {k: v for k, v in c["kw"].items() if k not in ("swept", "time_budget")}
                kw.update(t_span=(u, min(u + length, b)), self_collision=True)
                jobs.append({"kind": c["kind"], "length": length, "args": c["args"], "kw": kw})
    return jobs


def compare_short(jobs: list[dict[str, Any]], reps: int) -> dict[str, Any]:
    """Each window checked both ways (best of ``reps``): per length the mean times [us] apart and together,
    their ratio, and whether every verdict (certified, complete, conflicts' pairs) agrees."""
    best = {True: [np.inf] * len(jobs), False: [np.inf] * len(jobs)}
    verdict: dict[bool, list[Any]] = {True: [], False: []}
    for rep in range(reps):
        for apart in ((True, False) if rep % 2 else (False, True)):
            certify.SPLIT_SWEEPS = apart
            try:
                for i, j in enumerate(jobs):
                    t = time.perf_counter()
                    r = certify.check(*j["args"], **j["kw"])
                    best[apart][i] = min(best[apart][i], time.perf_counter() - t)
                    if rep == 0:
                        verdict[apart].append((r.certified, r.complete, tuple((c.link, c.obstacle, c.kind)
                                                                               for c in r.conflicts)))
            finally:
                certify.SPLIT_SWEEPS = True
    rows = {}
    for length in WINDOWS:
        sel = [i for i, j in enumerate(jobs) if j["length"] == length]
        if not sel:
            continue
        a = np.array([best[True][i] for i in sel])
        t = np.array([best[False][i] for i in sel])
        rows[f"{length:g}"] = {"windows": len(sel), "apart_us": 1e6 * float(a.mean()),
                               "together_us": 1e6 * float(t.mean()), "speedup": float(t.sum() / a.sum()),
                               "with_conflicts": int(sum(bool(verdict[True][i][2]) for i in sel))}
    return {"by_length": rows, "same_verdicts": verdict[True] == verdict[False], "windows": len(jobs)}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=None, help="the first N arm scenes (default: all 36)")
    ap.add_argument("--reps", type=int, default=30, help="replays of each call (default 30)")
    ap.add_argument("--out", type=Path, default=RESULTS)
    args = ap.parse_args(argv)
    env = _bench.environment()
    _bench.announce("perf_counter", env)
    calls = capture(args.scenes)
    split = replay(calls, args.reps)
    for kind, r in split.items():
        name = "first check" if kind == "first" else "re-check"
        print(f"{name:12s} {r['calls']:4d} calls: {r['total_us']:7.1f} us a call, driver kernel "
              f"{r['kernel_us']:7.1f} us, Python around it {r['python_us']:6.1f} us")
    short = compare_short(windows(calls), max(2, args.reps // 4))
    for length, r in short["by_length"].items():
        print(f"span {length} s ({r['windows']} windows, {r['with_conflicts']} with conflicts): apart (driven) "
              f"{r['apart_us']:6.1f} us, one sweep over every pair {r['together_us']:6.1f} us: {r['speedup']:.2f}x")
    print(f"the same verdicts in all {short['windows']} windows: {short['same_verdicts']}")
    out = {"environment": env, "replay": split, "short_spans": short}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "check_split.json").write_text(json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
