"""Run independent jobs (scenes of a suite, say) on a Dask distributed cluster, with progress logging.

:func:`map_jobs` submits ``fn(item)`` for every item to a ``dask.distributed`` cluster -- a ``LocalCluster``
of ``workers`` processes on the loopback interface (127.0.0.1) by default, or the existing scheduler at
``scheduler`` (``tcp://host:8786``: start one with ``dask scheduler`` and workers with ``dask worker
tcp://host:8786`` on each machine) -- and returns the results in the order of the items.  Progress is
logged every ``log_every`` finished jobs and at least every ``LOG_SECONDS`` seconds.

Jobs and their arguments travel by pickle (cloudpickle): :class:`splineopt.Robot` and
:class:`splineopt.Scene` pickle as their description (a Robot rebuilds from its URDF / MJCF path, which
must exist on the workers; a Scene from its obstacles' constructors).  Needs the optional dependency
``dask[distributed]`` (``pip install "splineopt[distributed]"``).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

from .errors import InputError

__all__ = ["map_jobs", "LOG_SECONDS"]

logger = logging.getLogger(__name__)

#: progress is logged at least this often [s] while jobs run
LOG_SECONDS = 10.0


def map_jobs(fn: Callable[[Any], Any], items: Sequence[Any], *, workers: int | None = None,
             scheduler: str | None = None, log_every: int = 10, by_value: Sequence[Any] = (),
             progress: Callable[[int, int, Any], None] | None = None) -> list[Any]:
    """``[fn(x) for x in items]`` computed on a Dask cluster, in the order of ``items``.

    Parameters
    ----------
    fn : callable
        A picklable function of one item (a module-level function).
    items : sequence
        The jobs' arguments (picklable).
    workers : int, optional
        Processes of the ``LocalCluster`` started for the call (one thread each, loopback only); default 2.
        Not allowed together with ``scheduler``.
    scheduler : str, optional
        Address of an existing scheduler (``tcp://host:port``); the cluster's workers run the jobs.
    log_every : int
        Log progress every this many finished jobs (and every :data:`LOG_SECONDS` s).
    by_value : sequence of modules
        Modules the workers cannot import (a script loaded by path) whose functions are sent by value.
    progress : callable, optional
        Called as ``progress(done, total, result)`` when a job finishes, in completion order.

    Raises
    ------
    InputError
        ``workers`` < 1, or both ``workers`` and ``scheduler``.
    ImportError
        ``dask.distributed`` is not installed.
    """
    if workers is not None and scheduler is not None:
        raise InputError("workers and scheduler: give one of them (workers starts a local cluster)")
    n_workers = 2 if workers is None else workers
    if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    if isinstance(log_every, bool) or not isinstance(log_every, int) or log_every < 1:
        raise InputError(f"log_every must be a positive integer, got {log_every!r}")
    try:
        import cloudpickle
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise ImportError("map_jobs needs dask.distributed: pip install \"splineopt[distributed]\"") from exc
    call: Callable[..., Any] = fn
    args: tuple = ()
    if by_value:
        # dask pickles a function by reference when plain pickle can: send it as cloudpickle bytes instead
        for mod in by_value:
            cloudpickle.register_pickle_by_value(mod)
        try:
            call, args = _call_pickled, (cloudpickle.dumps(fn),)
        finally:
            for mod in by_value:
                cloudpickle.unregister_pickle_by_value(mod)
    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(scheduler)
    try:
        t0 = last = time.perf_counter()
        futures = [client.submit(call, *args, x, key=f"job-{i}-{time.monotonic_ns()}", pure=False)
                   for i, x in enumerate(items)]
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[Any] = [None] * len(futures)
        done = 0
        where = scheduler or f"LocalCluster of {n_workers} processes"
        logger.info("%d jobs on %s", len(futures), where)
        for fut in as_completed(futures):
            res = fut.result()  # a job's exception is raised here, with its own traceback
            results[index[fut.key]] = res
            done += 1
            if progress is not None:
                progress(done, len(futures), res)
            now = time.perf_counter()
            if done % log_every == 0 or done == len(futures) or now - last >= LOG_SECONDS:
                logger.info("%d / %d jobs done (%.1f s)", done, len(futures), now - t0)
                last = now
        return results
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _call_pickled(payload: bytes, item: Any) -> Any:
    """Run the cloudpickled function ``payload`` on ``item`` (on a worker)."""
    import cloudpickle

    return cloudpickle.loads(payload)(item)
