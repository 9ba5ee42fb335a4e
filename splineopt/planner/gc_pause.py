"""Python's cyclic garbage collector paused for the length of a call (:meth:`splineopt.Planner.avoid`)."""

from __future__ import annotations

import gc
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = ["call_paused"]

_R = TypeVar("_R")


def call_paused(pause: bool, fn: Callable[..., _R], *args: Any) -> _R:
    """``fn(*args)`` with Python's cyclic garbage collector disabled (:func:`gc.disable`) while it runs, when
    ``pause`` is true and the collector is enabled on entry; it is enabled again when ``fn`` returns or raises.

    Allocations still count while it is paused, so the collection they are due runs at the first allocation
    of a tracked object after the call, in the caller's code: deferred past the answer, not skipped.  Nothing
    is allocated between enabling the collector and returning ``fn``'s value (a context manager's exit would
    allocate, and the collection would run there, inside the call).  A collector that is already disabled on
    entry (by the caller, or by another thread's paused call) is left as it is."""
    if not pause or not gc.isenabled():
        return fn(*args)
    gc.disable()
    try:
        return fn(*args)
    finally:
        gc.enable()
