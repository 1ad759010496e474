"""What the benchmarks ran on: CPU model, cores usable, load, Python and library versions."""

from __future__ import annotations

import os
import platform
from pathlib import Path


def describe() -> str:
    model = "unknown CPU"
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.exists():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"
    import numpy

    from gaitwalk.gaitlib import _kernel

    return (
        f"machine: {model}, {cores} cores usable; load average {load} (other processes share these cores)\n"
        f"python {platform.python_version()}, numpy {numpy.__version__}, gaitwalk kernel build {_kernel.BUILD}"
    )
