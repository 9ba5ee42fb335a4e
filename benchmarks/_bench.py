"""What every benchmark script stores next to its figures: versions, commit, machine and load."""

from __future__ import annotations

import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import scipy

ROOT = Path(__file__).resolve().parent.parent


def environment(clock: str = "perf_counter", **extra: Any) -> dict[str, Any]:
    """Versions, commit (and whether splineopt/ has uncommitted changes), CPUs and load average."""
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                                check=False, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "splineopt"],
                               cwd=ROOT, capture_output=True, text=True, check=False, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit, dirty = "", ""
    return {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "machine": platform.machine(), "cpus": os.cpu_count(), "loadavg": os.getloadavg(),
            "commit": commit, "splineopt_dirty": bool(dirty), "clock": clock, **extra}


def clock(name: str):
    """The timer of ``--clock wall|cpu``: the wall clock, or the process CPU time (on a shared machine the
    CPU time shows what the code costs without the waits for other processes)."""
    return time.process_time if name == "cpu" else time.perf_counter


def announce(clock_name: str, env: dict[str, Any]) -> None:
    """Print the run's header line: clock, load and commit."""
    dirty = " (splineopt modified)" if env["splineopt_dirty"] else ""
    print(f"clock: {clock_name}; load average at start {env['loadavg'][0]:.2f} on {env['cpus']} CPUs; "
          f"commit {env['commit'][:10]}{dirty}")


#: :func:`settle` watches the process for windows of this length [s] ...
SETTLE_WINDOW_S = 0.005
#: ... and calls it quiet when its CPU time grew by at most this share of a window (the watching thread
#: sleeps, so any CPU time is another thread's) ...
SETTLE_BUSY_SHARE = 0.2
#: ... waiting at most this long [s]
SETTLE_MAX_S = 1.0


def settle(max_wait: float = SETTLE_MAX_S) -> float:
    """Wait until no other thread of this process is running, and return how long it took [s].

    A numerical library's worker threads may busy-wait for a while after their last task (OpenBLAS's idle
    threads spin for about 0.1 s after a multi-threaded BLAS call: measured after the global
    re-optimisation's IPOPT solve, one thread at 100 % of a CPU for 0.05-0.3 s).  A method timed right after
    another would then share the machine with that thread.  Called before each method's timed part, so that
    no method runs beside an earlier method's idle threads; the libraries keep their default settings.
    Returns after ``max_wait`` [s] at the latest (busy or not)."""
    t0 = time.perf_counter()
    while True:
        c0, w0 = time.process_time(), time.perf_counter()
        time.sleep(SETTLE_WINDOW_S)
        c1, w1 = time.process_time(), time.perf_counter()
        if c1 - c0 <= SETTLE_BUSY_SHARE * (w1 - w0) or w1 - t0 >= max_wait:
            return w1 - t0
