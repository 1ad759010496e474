"""What walking on terrain costs (issue 16): Crowd.update per frame for N walkers on flat ground and
on the 15 degree hill height map (examples/terrain/hill.yaml, 20 m square at 10 cm), the walkers
spread over it, steady and turning (re-planning every frame), one thread; and the ratio. The kernel
queries the grid itself, so the difference is the kernel's own terrain work.

    python benchmarks/bench_terrain.py [N ...]      (default 1 800 10000)
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_crowd import DT, best, crowd_inputs
from gaitwalk.api import load_canonical_clip
from gaitwalk.gaitlib.model import GaitModel, build_model
from gaitwalk.gaitlib.walker import Crowd
from gaitwalk.io.profile_file import load_profile
from gaitwalk.io.terrain_file import load_terrain
from machine import crowd_sizes, describe

HILL = Path(__file__).resolve().parents[1] / "examples" / "terrain" / "hill.yaml"


def update_cost(model: GaitModel, n: int, turning: bool) -> float:
    """Per-frame CPU time of ``Crowd.update`` for ``n`` walkers starting spread over the hill's square."""
    rng = np.random.default_rng(16)
    crowd = Crowd(model, rng.uniform(-6.0, 6.0, (n, 2)), 0.0, np.full(n, 1.3), threads=1)
    velocity = crowd_inputs(n, turning)
    inputs = [velocity(f) for f in range(240)]
    frame = [0]
    pose = [crowd.pose()]

    def step() -> None:
        frame[0] += 1
        pose[0] = crowd.update(DT, inputs[frame[0] % len(inputs)], out=pose[0])

    for _ in range(90):
        step()
    return best(step, 1.5, time.process_time)


def main(sizes: list[int]) -> None:
    print(describe())
    canon = load_canonical_clip()[0]
    flat, hill = build_model(canon, load_profile()), build_model(canon, load_profile(), load_terrain(HILL))
    head = f"{'N':>6} | {'steady flat ms':>14} {'hill ms':>8} {'ratio':>5} | {'turning flat ms':>15} {'hill ms':>8} {'ratio':>5}"
    print(head)
    print("-" * len(head))
    for n in sizes:
        row = [f"{n:>6}"]
        for turning in (False, True):
            a, b = update_cost(flat, n, turning), update_cost(hill, n, turning)
            row.append(f"{a * 1e3:>{15 if turning else 14}.3f} {b * 1e3:>8.3f} {b / a:>5.2f}")
        print(" | ".join(row), flush=True)


if __name__ == "__main__":
    main(crowd_sizes(sys.argv[1:], [1, 800, 10_000], __doc__))
