"""numba's on-disk cache of the package's compiled kernels, kept consistent with their sources.

numba invalidates a cached kernel when the file that defines it changes, but not when a file it calls into
or takes a compile-time constant from changes (the sweep driver inlines the GJK of ``geometry/_gjk.py`` and
the layout constants of ``geometry/_sweep_driver.py`` are constants of ``geometry/_query_kernels.py``).  A
checkout that changed one kernel module but not another would then run stale machine code.  :func:`guard`
prevents that: before the first kernel of a process is loaded it compares a hash of every kernel module's
source (and numba's version) with the one stored next to their cache files, and where it differs removes
those modules' cache files, so that numba compiles them anew (about 75 s once on 2 cores).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import logging
import os
from typing import Any

__all__ = ["KERNEL_MODULES", "guard", "load", "stamp", "STAMP_FILE"]

logger = logging.getLogger(__name__)

#: every module of the package that defines numba kernels with ``cache=True``
KERNEL_MODULES = ("splineopt.splines._bound_kernels", "splineopt.geometry._gjk", "splineopt.geometry._simplex",
                  "splineopt.geometry._lever_kernels",
                  "splineopt.geometry._sample_loop", "splineopt.geometry._placement", "splineopt.geometry._views",
                  "splineopt.geometry._sweep_driver",
                  "splineopt.geometry._query_kernels", "splineopt.planner._dense_qp", "splineopt.planner._qp_rows",
                  "splineopt.modify._correction_kernels")
#: the file, in each cache directory, holding the hash the cache files there were compiled from
STAMP_FILE = "splineopt-kernels.stamp"

_checked = False


def stamp() -> str:
    """The hash of the kernel modules' sources and numba's version."""
    import numba

    h = hashlib.sha256(numba.__version__.encode())
    for name in KERNEL_MODULES:
        spec = importlib.util.find_spec(name)
        if spec is None or spec.origin is None:
            continue
        with open(spec.origin, "rb") as fh:
            h.update(name.encode() + b"\0" + fh.read())
    return h.hexdigest()


def _cache_dirs() -> dict[str, set[str]]:
    """Cache directory -> the file stems of the kernel modules cached there (numba's own choice: next to
    the source, or its user-wide directory where that is not writable)."""
    dirs: dict[str, set[str]] = {}
    for name in KERNEL_MODULES:
        mod = importlib.import_module(name)  # defines the dispatchers; nothing is compiled or loaded yet
        stem = name.rsplit(".", 1)[1]
        for obj in vars(mod).values():  # a kernel defined here (not one imported from another module)
            path = getattr(getattr(obj, "_cache", None), "_cache_path", None)
            if isinstance(path, str) and getattr(getattr(obj, "py_func", None), "__module__", None) == name:
                dirs.setdefault(path, set()).add(stem)
                break
    return dirs


def guard() -> None:
    """Remove the kernels' cache files where their sources changed since they were compiled (once per
    process, before any kernel is loaded; a directory that cannot be read or written is left to numba)."""
    global _checked
    if _checked:
        return
    _checked = True
    try:
        current = stamp()
        dirs = _cache_dirs()
    except ImportError:  # numba is not installed: nothing is cached
        return
    for path, stems in dirs.items():
        _refresh(path, stems, current)


_LOADED: dict[str, Any] = {}  # module name -> the kernel module loaded and warmed up (None: numba is missing)


def load(name: str) -> Any:
    """The kernel module ``name`` (one of :data:`KERNEL_MODULES` with a ``warm_up()``), imported after
    :func:`guard` and warmed up once per process; None where numba is not installed."""
    if name not in _LOADED:
        try:
            guard()
            mod = importlib.import_module(name)
            mod.warm_up()
        except ImportError:
            mod = None
        _LOADED[name] = mod
    return _LOADED[name]


def _refresh(path: str, stems: set[str], current: str) -> None:
    marker = os.path.join(path, STAMP_FILE)
    try:
        with open(marker, encoding="ascii") as fh:
            if fh.read().strip() == current:
                return
    except OSError:
        pass
    removed = 0
    try:
        os.makedirs(path, exist_ok=True)
        for entry in os.listdir(path):
            if entry.endswith((".nbi", ".nbc")) and entry.split(".", 1)[0] in stems:
                os.remove(os.path.join(path, entry))
                removed += 1
        with open(marker, "w", encoding="ascii") as fh:
            fh.write(current + "\n")
    except OSError as exc:  # pragma: no cover - a read-only or vanished cache directory
        logger.debug("kernel cache guard: %s: %s", path, exc)
        return
    if removed:
        logger.info("kernel sources changed: removed %d stale numba cache files in %s", removed, path)

