"""The package as a whole: light import, the public names, and the bounded per-lineage caches."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import splineopt as so
from splineopt.splines.lineage import CACHE_MAX_ENTRIES, BoundedCache

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("pinocchio", "coal", "fcl", "trimesh", "casadi", "matplotlib", "osqp", "qpsolvers")

_SPLINE_ONLY = """
import json, sys
import numpy as np
import splineopt as so
t = np.arange(12.0)
q = np.random.default_rng(1).normal(size=(12, 3))
out = {}
for engine, method in (("cubic", "trig3"), ("cubic", "quintic"), ("cubic", "trig4"), ("cubic", "recompute"),
                       ("bspline", "one-point"), ("bspline", "three-point"), ("trig3", "local"),
                       ("trig4", "local")):
    tr = so.plan(t, q, engine=engine)
    new = tr.modify(5, [0.1, -0.2, 0.3], method=method)
    new(np.linspace(0, 11, 101), 2); new(3.3); new.speed_bound(2.0, 4.0)
    so.io.to_joint_trajectory(new, dt=0.5)
so.plan(t, q, engine="bspline").modify(5, [0.1, 0.2, 0.3], criterion="L2")
out["spline"] = [m for m in {heavy!r} if m in sys.modules]
so.plan(t, q, engine="bspline").modify(5, [0.1, 0.2, 0.3])  # the S-optimal LP: qpsolvers on first use
out["lp"] = [m for m in {heavy!r} if m in sys.modules]
print(json.dumps(out))
"""


def test_spline_only_use_loads_no_heavy_library():
    code = _SPLINE_ONLY.replace("{heavy!r}", repr(HEAVY))
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT,
                         env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["spline"] == []
    assert set(out["lp"]) <= {"qpsolvers", "osqp"}  # the optimal LP's solver, loaded when first needed


def test_every_public_name_resolves():
    for name in so.__all__:
        assert getattr(so, name) is not None, name
    assert callable(so.check) and callable(so.avoid) and so.planner.avoid is so.avoid
    assert so.models.robot is not None and so.io.save is not None and so.io.load is not None
    assert issubclass(so.Status, object) and so.Scene is so.geometry.obstacles.Scene
    assert so.check is so.geometry.check and so.Status is so.planner.Status
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        so.nonexistent  # noqa: B018


@pytest.mark.parametrize("engine", so.ENGINES)
def test_every_engine_is_a_trajectory(engine):
    tr = so.plan(np.arange(6.0), np.arange(6.0), engine=engine)
    assert isinstance(tr, so.Trajectory) and tr.engine == engine
    assert isinstance(tr.modify(2, 0.1), so.Trajectory)


def test_bounded_cache_drops_the_oldest_entries():
    c = BoundedCache(maxsize=3)
    for k in range(5):
        assert c.put(k, k * 10) == k * 10
    assert list(c) == [2, 3, 4] and c[4] == 40
    assert CACHE_MAX_ENTRIES >= 1000


@pytest.mark.parametrize("engine,method", [("cubic", "trig3"), ("bspline", "one-point"), ("trig4", "local")])
def test_lineage_cache_is_bounded_and_changes_nothing(engine, method):
    rng = np.random.default_rng(11)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.8, 1.2, 40)])
    q = rng.normal(size=(41, 2))
    capped = so.plan(t, q, engine=engine)
    free = so.plan(t, q, engine=engine)
    capped._ctx.cache.maxsize = 4
    for k in list(range(3, 38)) + list(range(3, 38)):
        m = rng.normal(0.0, 0.1, 2)
        a, b = capped.modify(k, m, method=method), free.modify(k, m, method=method)
        assert len(capped._ctx.cache) <= 4
        ts = np.linspace(t[k - 3], t[k + 3], 50)
        assert np.array_equal(a(ts, 2), b(ts, 2))
    assert len(free._ctx.cache) > 4


def test_trajectories_are_safe_to_share_between_threads():
    """Two threads modify and evaluate one lineage at once (lazy positions, control points, cache):
    every answer equals the single-threaded one."""
    rng = np.random.default_rng(5)
    t = np.arange(60.0)
    q = rng.normal(size=(60, 3))
    jobs = [(int(k), rng.normal(0.0, 0.2, 3)) for k in rng.integers(2, 57, 200)]
    ref_base = so.plan(t, q, engine="bspline")
    expected = [ref_base.modify(k, m, method="three-point").positions for k, m in jobs]
    base = so.plan(t, q, engine="bspline")
    results: list = [None] * len(jobs)
    errors: list = []

    def work(part: int) -> None:
        try:
            for j in range(part, len(jobs), 2):
                k, m = jobs[j]
                new = base.modify(k, m, method="three-point")
                new.control_points  # noqa: B018  (built on first use, under the lineage's lock)
                results[j] = new.positions
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(p,)) for p in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    for got, want in zip(results, expected):
        assert np.array_equal(got, want)


def test_every_subpackage_is_installed():
    """pyproject.toml lists its packages by hand: every folder of splineopt with an __init__.py must be in
    the list, or `pip install .` (not editable) ships a package that cannot import it."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    root = Path(__file__).resolve().parents[1]
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(root).parts) for p in (root / "splineopt").rglob("__init__.py")}
    assert found <= listed, sorted(found - listed)
