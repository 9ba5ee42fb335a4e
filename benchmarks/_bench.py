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
