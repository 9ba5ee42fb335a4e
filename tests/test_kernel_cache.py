"""The guard of numba's on-disk kernel cache (:mod:`splineopt._kernel_cache`): cache files compiled from
other kernel sources are removed before any kernel loads, so a checkout that changed one kernel module
never runs another's stale machine code."""

from __future__ import annotations

import importlib
import os
import sys

import numpy as np

import splineopt as so
from splineopt import _kernel_cache as kc


def test_stale_cache_files_of_the_kernel_modules_are_removed(tmp_path):
    names = ["_gjk.gjk_distance-88.py311.nbi", "_gjk.gjk_distance-88.py311.1.nbc",
             "_sweep_driver.drive_kernel-400.py311.nbi", "other.f-1.py311.nbi", "_gjk.cpython-311.pyc"]
    for n in names:
        (tmp_path / n).write_text("x")
    (tmp_path / kc.STAMP_FILE).write_text("old\n")
    kc._refresh(str(tmp_path), {"_gjk", "_sweep_driver"}, "new")
    left = sorted(os.listdir(tmp_path))
    assert left == sorted(["other.f-1.py311.nbi", "_gjk.cpython-311.pyc", kc.STAMP_FILE])
    assert (tmp_path / kc.STAMP_FILE).read_text().strip() == "new"
    # the same sources: files compiled since are kept
    (tmp_path / "_gjk.gjk_distance-88.py311.nbi").write_text("x")
    kc._refresh(str(tmp_path), {"_gjk"}, "new")
    assert (tmp_path / "_gjk.gjk_distance-88.py311.nbi").exists()
    # no stamp yet (a directory numba has not written to): created, with the stamp
    fresh = tmp_path / "fresh"
    kc._refresh(str(fresh), {"_gjk"}, "new")
    assert (fresh / kc.STAMP_FILE).read_text().strip() == "new"


def test_the_stamp_follows_every_kernel_source(tmp_path, monkeypatch):
    pkg = tmp_path / "kcpkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "_a.py").write_text("X = 1\n")
    (pkg / "_b.py").write_text("Y = 2\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(kc, "KERNEL_MODULES", ("kcpkg._a", "kcpkg._b"))
    first = kc.stamp()
    assert kc.stamp() == first
    (pkg / "_b.py").write_text("Y = 3\n")  # a module the others call into
    importlib.invalidate_caches()
    assert kc.stamp() != first
    sys.modules.pop("kcpkg", None)


def test_every_kernel_module_is_found_and_stamped_after_loading():
    """numba exposes where each kernel module is cached (the guard reads it), every module with cached
    kernels is listed, and after the kernels load each cache directory holds the current stamp."""
    traj = so.plan(np.linspace(0, 1, 4), np.zeros((4, 2)))
    traj.warm_up()
    from splineopt.geometry import config_radii
    from splineopt.planner.qp import ActiveSetBackend

    config_radii._compiled()
    ActiveSetBackend()
    dirs = kc._cache_dirs()
    stems = set().union(*dirs.values())
    assert stems == {m.rsplit(".", 1)[1] for m in kc.KERNEL_MODULES}
    for path, in_dir in dirs.items():  # each module's kernels are cached next to its own source
        for stem in in_dir:
            assert os.path.exists(os.path.join(os.path.dirname(path), stem + ".py")), (path, stem)
    current = kc.stamp()
    for path in dirs:
        assert open(os.path.join(path, kc.STAMP_FILE)).read().strip() == current
    root = os.path.dirname(so.__file__)
    listed = set(kc.KERNEL_MODULES)
    for dirpath, _, files in os.walk(root):
        for f in files:
            if f.endswith(".py") and "cache=True" in open(os.path.join(dirpath, f), encoding="utf-8").read():
                rel = os.path.relpath(os.path.join(dirpath, f), os.path.dirname(root))[:-3].replace(os.sep, ".")
                if rel != "splineopt._kernel_cache":
                    assert rel in listed, rel
