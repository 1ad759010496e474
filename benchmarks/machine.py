"""What the benchmarks ran on (CPU model, cores usable, load, Python and library versions), and the
crowd benchmarks' shared command line."""

from __future__ import annotations

import argparse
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


def crowd_sizes(argv: list[str], default: list[int], description: str | None) -> list[int]:
    """The walker counts ``N ...`` on a crowd benchmark's command line, or ``default``; ``--help``
    prints ``description`` (the script's docstring) and a bad count one line of usage."""

    def count(text: str) -> int:
        n = int(text)
        if n < 1:
            raise ValueError(text)
        return n

    parser = argparse.ArgumentParser(description=description, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sizes", nargs="*", type=count, metavar="N", help=f"walker counts (default {' '.join(map(str, default))})")
    return parser.parse_args(argv).sizes or default
