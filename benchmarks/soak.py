"""Soak test: one long trajectory through many successive online modifications and avoid()
events with advancing t_now.

One B-spline trajectory of the 7-joint arm7 (default 10 001 knots, ~500 s) is modified 10 000 times with
:meth:`Trajectory.modify` (a random knot 0.2-2 s ahead of t_now, a small random displacement, ``t_now``
advancing from t_0 to the end), and every ``--avoid-every``-th (default 25th) event is an ``avoid()`` call of one
persistent :class:`splineopt.Planner` against a static ball moved (``Planner.move_obstacle``) onto the
wrist's path 2 s ahead and a sphere circling above the arm (a moving obstacle with a declared speed).
A certified answer (CLEAR / MODIFIED) replaces the current trajectory.

At the end it checks and prints:

* every knot never modified and outside every changed span is still interpolated exactly: its value is
  bit for bit the planned one, which matches the planned position to 1e-12 (relative);
* C² everywhere: the jumps of q, q', q'' at every interior knot, relative to their scale, stay below 1e-10;
* memory: the growth of the RSS (or, with ``--tracemalloc``, of the Python heap) after a warm-up tenth;
  the trajectories share their data (persistent tries, see splineopt/_pvec.py), so the growth is
  proportional to the number of modifications (history records, control-point log, cached
  corrections): the stated bound is ``MEMORY_PER_MODIFY`` bytes per modification plus
  ``MEMORY_PER_AVOID`` per avoid() call;
* latency drift: the median of modify() (and of avoid()) over the first and the last tenth of the run, and
  their ratio (bound ``DRIFT_BOUND``).

Usage::

    python benchmarks/soak.py            # full run (well under 10 minutes)
    python benchmarks/soak.py --quick    # 2 001 knots, 1 000 modifications
    python benchmarks/soak.py --out benchmarks/results/soak.json
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path
from types import SimpleNamespace

import numpy as np

import splineopt as so
from splineopt import models

#: stated memory bound [B] per modification: a history record and a control-point log entry (a few hundred
#: bytes each), the cached correction weights and update of each new (knot, t_now row) pair (about 3 KiB
#: measured), the changed trie leaves the current trajectory holds
MEMORY_PER_MODIFY = 8 * 1024
#: stated memory bound [B] per avoid() call: every call leaves cached corrections of the knot sets it tried
#: (with their t_now rows) and the planner's influence data behind (about 0.4 MiB measured on the heap)
MEMORY_PER_AVOID = 1024 * 1024
#: latency drift bound: median of the last tenth / median of the first tenth
DRIFT_BOUND = 2.0
HIT_RTOL = 1e-12
JUMP_RTOL = 1e-10


def _rss() -> int:
    """Resident set size [B] (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=Path(__file__).resolve().parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def build(robot: so.Robot, n: int, rng: np.random.Generator) -> tuple[so.Trajectory, np.ndarray, np.ndarray]:
    """A smooth 7-joint motion: sums of slow sinusoids within half the joint ranges, knots ~50 ms apart."""
    t = np.r_[0.0, np.cumsum(rng.uniform(0.04, 0.06, n))]
    mid = 0.5 * (robot.lower + robot.upper)
    half = 0.25 * (robot.upper - robot.lower)
    q = np.tile(mid, (n + 1, 1))
    for _ in range(3):
        period = rng.uniform(4.0, 12.0, robot.dof)  # [s]
        phase = rng.uniform(0.0, 2 * np.pi, robot.dof)
        q += (half / 3) * np.sin(2 * np.pi * t[:, None] / period + phase)
    return so.plan(t, q, engine="bspline"), t, q


def _ball_pose(robot: so.Robot, traj: so.Trajectory, t_hit: float, depth: float) -> np.ndarray:
    """The ball's pose: above the wrist (link7 origin) at t_hit, lowered until it cuts ``depth`` [m] into the
    arm there (bisection on the clearance of that one configuration)."""
    q = np.clip(traj(t_hit), robot.lower, robot.upper)
    p = robot.fk(q)["link7"][:3, 3]

    def pose(s: float) -> np.ndarray:
        H = np.eye(4)
        H[:3, 3] = p + np.array([0.0, 0.0, s])
        return H

    def gap(s: float) -> float:
        return so.clearance(robot, so.Scene([so.Obstacle.sphere(BALL_RADIUS, pose=pose(s))]), q) + depth

    lo, hi = 0.0, 0.5  # [m]: at 0 the ball sits on the wrist, at 0.5 m it is clear
    if gap(lo) >= 0.0 or gap(hi) <= 0.0:
        return pose(hi)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if gap(mid) < 0.0 else (lo, mid)
    return pose(hi)


BALL_RADIUS = 0.03  # [m]
AVOID_BUDGET = 1.0  # [s] per avoid() call
DRONE_RADIUS = 0.06  # [m]
DRONE_SPEED = 0.05  # [m/s]


def _drone(t: float) -> np.ndarray:
    """A sphere circling 1.3 m above the base on a 0.8 m circle at DRONE_SPEED."""
    w = DRONE_SPEED / 0.8
    H = np.eye(4)
    H[:3, 3] = [0.8 * math.cos(w * t), 0.8 * math.sin(w * t), 1.3]
    return H


#: the global peer's horizon [s] on the long soak trajectory (see avoid_suite.run_global_opt)
PEER_HORIZON = 10.0
#: target: MODIFIED (certified) in at least this share of the avoid events the global peer solves
PEER_SHARE = 0.8


def _peer(robot: so.Robot, traj: so.Trajectory, scene: so.Scene, t_now: float) -> bool:
    """Whether the global re-optimisation (benchmarks/avoid_suite.py, receding horizon) certifies the event."""
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import avoid_suite  # noqa: PLC0415  (a sibling script, imported only with --peer)

    spec = SimpleNamespace(t_now=t_now)
    rec, _ = avoid_suite.run_global_opt(avoid_suite.Built(spec, robot, traj, scene), horizon=PEER_HORIZON)
    return bool(rec["success"])


def run(*, knots: int, mods: int, avoid_every: int, seed: int, use_tracemalloc: bool, peer: bool = False,
        ) -> dict:
    rng = np.random.default_rng(seed)
    robot = models.robot("arm7")
    t_build = time.perf_counter()
    traj0, t, q = build(robot, knots - 1, rng)
    t_build = time.perf_counter() - t_build
    n = t.size - 1
    far = np.eye(4)
    far[0, 3] = 5.0  # [m]: parked out of reach until the first avoid event
    scene = so.Scene([so.Obstacle.sphere(BALL_RADIUS, pose=far, name="ball"),
                      so.Obstacle.sphere(DRONE_RADIUS, pose=_drone, max_speed=DRONE_SPEED, name="drone")])
    planner = so.Planner(robot, scene, margin=0.01)

    if use_tracemalloc:
        tracemalloc.start()
    heap0, rss0, warm = 0, 0, mods // 10  # the baseline is taken after a warm-up tenth (imports, first caches)
    cur = traj0
    modified: set[int] = set()
    spans: list[tuple[float, float]] = []
    lat_mod: list[float] = []
    lat_avoid: list[float] = []
    statuses: dict[str, int] = {}
    peer_events: list[tuple[str, bool, bool]] = []  # (splineopt status, certified, peer certified)
    refused = 0
    t_end = float(t[-1]) - 3.0
    wall = time.perf_counter()
    events = mods + mods // avoid_every
    for j in range(mods):
        if j == warm:
            heap0 = tracemalloc.get_traced_memory()[0] if use_tracemalloc else 0
            rss0 = _rss()
        t_now = float(t[0]) + (t_end - float(t[0])) * j / mods
        lo = int(np.searchsorted(t, t_now + 0.2))
        hi = int(np.searchsorted(t, t_now + 2.0))
        i = int(rng.integers(lo, hi))
        m = rng.normal(0.0, 1e-3, robot.dof)
        a = time.perf_counter()
        try:
            new = cur.modify(i, m, t_now=t_now)
        except so.MethodError:
            refused += 1
            continue
        lat_mod.append(time.perf_counter() - a)
        modified.add(i)
        spans.append(new.changed_span)
        cur = new
        if (j + 1) % avoid_every == 0:
            t_hit = min(t_now + 2.0, float(t[-1]) - 0.5)
            planner.move_obstacle("ball", _ball_pose(robot, cur, t_hit, depth=float(rng.uniform(0.0, 0.01))))
            a = time.perf_counter()
            res = planner.avoid(cur, t_now=t_now, time_budget=AVOID_BUDGET)
            lat_avoid.append(time.perf_counter() - a)
            statuses[res.status.value] = statuses.get(res.status.value, 0) + 1
            if peer:
                peer_events.append((res.status.value, res.certified, _peer(robot, cur, scene, t_now)))
            if res.ok and res.trajectory is not cur:
                modified.update(res.modified_knots)
                if res.changed_span is not None:
                    spans.append(res.changed_span)
                cur = res.trajectory
    wall = time.perf_counter() - wall
    heap1 = tracemalloc.get_traced_memory()[0] if use_tracemalloc else 0
    peak = tracemalloc.get_traced_memory()[1] if use_tracemalloc else 0
    if use_tracemalloc:
        tracemalloc.stop()
    rss1 = _rss()

    # -- the final checks ----------------------------------------------------------------------------------
    inside = np.zeros(n + 1, dtype=bool)
    sp = np.array(spans) if spans else np.zeros((0, 2))
    order = np.argsort(t)
    for ta, tb in sp:
        inside[order[(t > ta) & (t < tb)]] = True
    untouched = ~inside
    untouched[list(modified)] = False
    idx = np.flatnonzero(untouched)
    final_vals = cur(t[idx])
    exact_same = bool(np.array_equal(final_vals, traj0(t[idx])))
    interp_err = float(np.abs(final_vals - q[idx]).max()) if idx.size else 0.0
    interp_ok = exact_same and interp_err <= HIT_RTOL * max(float(np.abs(q).max()), 1.0)
    jumps = []
    ts = np.linspace(float(t[0]), float(t[-1]), 200_001)
    for nu in range(3):
        scale = max(float(np.abs(cur(ts, nu)).max()), 1e-300)
        worst = 0.0
        for k in range(1, n):
            tk = float(t[k])
            worst = max(worst, float(np.abs(cur._eval_one(k - 1, tk, nu) - cur(tk, nu)).max()))
        jumps.append(worst / scale)
    c2_ok = all(j <= JUMP_RTOL for j in jumps)
    growth = heap1 - heap0
    measured = events - warm - warm // avoid_every  # events after the baseline
    measured_avoid = len(lat_avoid) - warm // avoid_every
    mem_bound = MEMORY_PER_MODIFY * (measured - measured_avoid) + MEMORY_PER_AVOID * measured_avoid
    mem_ok = (growth <= mem_bound) if use_tracemalloc else (rss1 - rss0 <= mem_bound)
    if peer and not use_tracemalloc:
        mem_ok = None  # the global peer (casadi / IPOPT) allocates in this process too: no verdict on the RSS

    def tenth(x: list[float]) -> tuple[float, float, float]:
        if len(x) < 10:
            return math.nan, math.nan, math.nan
        k = len(x) // 10
        a, b = float(np.median(x[:k])), float(np.median(x[-k:]))
        return a, b, b / a

    m_first, m_last, m_ratio = tenth(lat_mod)
    a_first, a_last, a_ratio = tenth(lat_avoid)
    drift_ok = m_ratio <= DRIFT_BOUND and (math.isnan(a_ratio) or a_ratio <= DRIFT_BOUND)
    solved = [e for e in peer_events if e[2]]
    peer_share = (sum(e[0] == "modified" and e[1] for e in solved) / len(solved)) if solved else math.nan
    return dict(
        peer_events=len(peer_events), peer_solved=len(solved), peer_modified_share=peer_share,
        peer_clear=sum(e[0] == "clear" for e in solved), peer_target=PEER_SHARE,
        commit=_commit(), python=platform.python_version(), seed=seed, knots=n + 1, duration_s=float(t[-1] - t[0]),
        modifications=len(lat_mod), refused=refused, avoid_calls=len(lat_avoid), avoid_statuses=statuses,
        events=events, measured_events=measured, build_s=t_build, run_s=wall, modified_knots=len(modified),
        untouched_knots=int(idx.size), untouched_bit_identical=exact_same, untouched_max_error=interp_err,
        interpolation_ok=interp_ok, c2_max_relative_jump=dict(zip(("q", "qd", "qdd"), jumps)), c2_ok=c2_ok,
        tracemalloc=use_tracemalloc, heap_growth_bytes=growth, heap_peak_bytes=peak, rss_start_bytes=rss0,
        rss_end_bytes=rss1, rss_growth_bytes=rss1 - rss0, memory_bound_bytes=mem_bound,
        memory_bound_per_modify=MEMORY_PER_MODIFY, memory_bound_per_avoid=MEMORY_PER_AVOID,
        measured_avoid_calls=measured_avoid, memory_ok=mem_ok,
        modify_median_first_tenth_s=m_first, modify_median_last_tenth_s=m_last, modify_drift_ratio=m_ratio,
        avoid_median_first_tenth_s=a_first, avoid_median_last_tenth_s=a_last, avoid_drift_ratio=a_ratio,
        drift_bound=DRIFT_BOUND, drift_ok=drift_ok, ok=interp_ok and c2_ok and mem_ok is not False and drift_ok,
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 001 knots, 1 000 modifications")
    ap.add_argument("--knots", type=int, default=None, help="number of knots (default 10 001)")
    ap.add_argument("--mods", type=int, default=None, help="number of modifications (default 10 000)")
    ap.add_argument("--avoid-every", type=int, default=25, help="an avoid() call after every N-th modification")
    ap.add_argument("--seed", type=int, default=6)
    ap.add_argument("--tracemalloc", action="store_true",
                    help="bound the Python heap growth (tracemalloc) instead of the RSS; slows every call down")
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON")
    ap.add_argument("--peer", action="store_true",
                    help=f"also run the global re-optimisation on every avoid event ({PEER_HORIZON:g} s horizon)")
    args = ap.parse_args(argv)
    knots = args.knots or (2_001 if args.quick else 10_001)
    mods = args.mods or (1_000 if args.quick else 10_000)
    r = run(knots=knots, mods=mods, avoid_every=args.avoid_every, seed=args.seed,
            use_tracemalloc=args.tracemalloc, peer=args.peer)
    mib = 1024 * 1024
    lines = [
        f"soak: {r['knots']} knots ({r['duration_s']:.1f} s), {r['modifications']} modifications "
        f"({r['refused']} refused), {r['avoid_calls']} avoid() calls {r['avoid_statuses']}; "
        f"run {r['run_s']:.1f} s (plan {r['build_s']:.2f} s), commit {r['commit']}",
        f"  untouched knots: {r['untouched_knots']} of {r['knots']} ({r['modified_knots']} modified); "
        f"bit-identical to the plan: {r['untouched_bit_identical']}, max |q(t_k) - q_k| = "
        f"{r['untouched_max_error']:.3g}  -> {'PASS' if r['interpolation_ok'] else 'FAIL'}",
        "  C2 at every knot, max relative jump: " + ", ".join(f"{k} {v:.3g}" for k, v in
                                                           r["c2_max_relative_jump"].items())
        + f" (bound {JUMP_RTOL:g})  -> {'PASS' if r['c2_ok'] else 'FAIL'}",
        (f"  memory after the warm-up tenth: heap growth {r['heap_growth_bytes'] / mib:.2f} MiB (tracemalloc, "
         f"{r['heap_growth_bytes'] / max(r['measured_events'], 1):.0f} B/event), " if r["tracemalloc"] else
         "  memory after the warm-up tenth: ")
        + f"RSS {r['rss_start_bytes'] / mib:.1f} -> {r['rss_end_bytes'] / mib:.1f} MiB "
        f"({r['rss_growth_bytes'] / max(r['measured_events'], 1):.0f} B/event); bound "
        f"{MEMORY_PER_MODIFY // 1024} KiB x {r['measured_events'] - r['measured_avoid_calls']} modifications + "
        f"{MEMORY_PER_AVOID // 1024} KiB x {r['measured_avoid_calls']} avoid calls = "
        f"{r['memory_bound_bytes'] / mib:.1f} MiB "
        f"on the {'heap' if r['tracemalloc'] else 'RSS'}  -> "
        + ({True: "PASS", False: "FAIL"}.get(r["memory_ok"], "not judged: the global peer allocates in this process")),
        f"  latency modify(): first-tenth median {r['modify_median_first_tenth_s'] * 1e6:.1f} us, last-tenth "
        f"{r['modify_median_last_tenth_s'] * 1e6:.1f} us, ratio {r['modify_drift_ratio']:.2f}",
        f"  latency avoid():  first-tenth median {r['avoid_median_first_tenth_s'] * 1e3:.1f} ms, last-tenth "
        f"{r['avoid_median_last_tenth_s'] * 1e3:.1f} ms, ratio {r['avoid_drift_ratio']:.2f} (bound "
        f"{DRIFT_BOUND:g})  -> {'PASS' if r['drift_ok'] else 'FAIL'}",
        f"soak: {'PASS' if r['ok'] else 'FAIL'}",
    ]
    if r["peer_events"]:
        share = r["peer_modified_share"]
        lines.insert(-1, f"  global peer solved {r['peer_solved']} of {r['peer_events']} avoid events; splineopt "
                         f"MODIFIED (certified) in {100 * share:.0f} % of those ({r['peer_clear']} CLEAR) (target "
                         f">= {100 * PEER_SHARE:.0f} %)  -> {'PASS' if share >= PEER_SHARE else 'MISS'}")
    sys.stdout.write("\n".join(lines) + "\n")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(r, indent=2) + "\n")
    return 0 if r["ok"] else 1


if __name__ == "__main__":
    sys.exit(main())
