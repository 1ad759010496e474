"""How the synthesizer's kernel is compiled (numba), written once for every module it spans.

The kernel is compiled without numba's reference counting (numba's ``_nrt`` option, absent from
its type stubs): the kernel never allocates (its scratch arrays come from the caller) and never
keeps an array beyond a call, yet with counting on, every use of the model's and the state's
arrays took an atomic increment and decrement of their shared counters: most of the time per
walker (benchmarks/bench_crowd.py), and two threads contending for the same counters did not scale.
Code compiled this way cannot create arrays: numba refuses it at compile time.
"""

from __future__ import annotations

from typing import Any

from numba import njit

_OPTIONS: dict[str, Any] = {"cache": True, "nogil": True, "_nrt": False}

kernel = njit(**_OPTIONS)
# Small helpers, and those that take the model or the state, are inlined into their callers: as
# calls, the tuples of arrays would be flattened into hundreds of arguments each time, and even the
# vector helpers cost more to call than to run.
kernel_inline = njit(inline="always", **_OPTIONS)
