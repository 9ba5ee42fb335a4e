"""What every benchmark script stores next to its figures: versions, commit, machine and load."""

from __future__ import annotations

import os
import platform
import subprocess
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
