"""Walkers spread over the cores: the kernel releases the GIL and walkers never touch each
other's state, so ranges of walkers run on persistent worker threads and in the caller, each
thread taking the next range left."""

from __future__ import annotations

import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

# Crowds at least this large spread their walkers over the cores, one thread per core; below it,
# handing work to a thread costs about what it saves (measured: benchmarks/bench_crowd.py).
PARALLEL_MIN_WALKERS = 400
# A crowd's walkers go to the threads in ranges of at most MAX_RANGE_WALKERS, at least
# RANGES_PER_THREAD ranges a thread: a call costs a few microseconds, a walker's frame about as much.
MAX_RANGE_WALKERS = 256
RANGES_PER_THREAD = 4


def cores() -> int:
    """The cores this process may run on."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def over_walkers(loop: Callable[..., None], n: int, threads: int, *args: Any) -> None:
    """Call ``loop(lo, hi, *args)`` over ranges of the ``n`` walkers, which the calling thread and
    the worker threads take in turn until none is left (the kernel releases the GIL, each call has
    its own scratch, and walkers never touch each other's state). Taken in turn, not split once:
    on cores other processes share, a thread the system holds back leaves its ranges to the others
    instead of the whole frame waiting for its half."""
    threads = max(1, min(threads, n))
    if threads == 1:
        loop(0, n, *args)
        return
    size = max(1, min(MAX_RANGE_WALKERS, -(-n // (RANGES_PER_THREAD * threads))))
    ranges = iter([(lo, min(lo + size, n)) for lo in range(0, n, size)])  # next() on it is atomic under the GIL

    def take_ranges() -> None:
        for lo, hi in ranges:
            loop(lo, hi, *args)

    jobs = [_workers().submit(take_ranges) for _ in range(threads - 1)]
    try:
        take_ranges()
    finally:
        for job in jobs:
            job.result()


_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def _workers() -> ThreadPoolExecutor:
    """Worker threads, one per core, started once: starting them every frame cost half a
    millisecond, more than a frame of a few hundred walkers."""
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(cores(), thread_name_prefix="gaitwalk")
        return _pool


def _forget_workers() -> None:
    global _pool, _pool_lock
    _pool, _pool_lock = None, threading.Lock()


os.register_at_fork(after_in_child=_forget_workers)  # a forked child has none of its parent's threads
