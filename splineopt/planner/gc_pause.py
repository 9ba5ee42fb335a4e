"""Python's cyclic garbage collector paused for the length of a call (:meth:`splineopt.Planner.avoid`)."""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["paused_collector"]


@contextmanager
def paused_collector(pause: bool) -> Iterator[None]:
    """Inside the block, Python's cyclic garbage collector is disabled (:func:`gc.disable`) when ``pause``
    is true and the collector is enabled on entry; on leaving (also by an exception) it is enabled again.

    Allocations still count while it is paused, so the collection they are due runs at the first allocation
    after the block: deferred, not skipped.  A collector that is already disabled on entry (by the caller, or
    by another thread's paused call) is left as it is."""
    if not pause or not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
