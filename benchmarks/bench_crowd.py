"""Per-frame cost of the synthesizer for crowds of N walkers (issue 6), against playing the clip back.

For N = 1, 100, 800 and 10,000 walkers this prints, per frame and per skeleton:

- the full update through the public API (``Crowd.update``: synthesis, re-planning, lean, turning
  and IK to the local joint rotations of the whole skeleton), for walkers going straight at a
  steady speed (no re-plans) and for walkers whose speed and heading change every frame (every
  walker re-plans every frame: the worst case, and what a crowd simulator's output looks like),
  writing into the previous frame's pose (``out=``) as a frame loop does, and for the turning
  walkers also into new arrays every frame; and for walkers that start and stop (issue 14: each
  walks 3 s and stands 2 s, phases staggered, so at any frame some brake, close, settle, stand and
  start), with its ratio to the steady walkers' cost in the same run;
- the plainest baseline: playing the canonical clip back, i.e. sampling its channels at each
  walker's clip time and FK to world transforms, both vectorised over walkers with numpy and
  compiled as the synthesizer is (the kernel's ``Model.playback``, over the same threads);
- the ratio of synthesis to compiled playback, the state per walker and the peak memory per
  walker of one update.

Times are the best of several rounds of CPU time (``time.process_time``; wall time where threads
run), so that other processes on a shared machine inflate them less. The machine line names the
kernel build timed (AVX2 where the CPU has it; ``GAITWALK_KERNEL=generic`` times the build for any
x86-64). Usage::

    python benchmarks/bench_crowd.py [N ...]
"""

from __future__ import annotations

import math
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from gaitwalk.api import load_model
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.model import GaitModel
from gaitwalk.gaitlib.skeleton import forward_kinematics
from gaitwalk.gaitlib.threads import over_walkers
from gaitwalk.gaitlib.walker import Crowd, Walker
from machine import crowd_sizes, describe

DT = 1.0 / 30.0


def best(fn: Callable[[], object], seconds: float = 1.0, clock: Callable[[], float] = time.process_time) -> float:
    """Best per-call time of ``fn`` over rounds of about ``seconds / 5``."""
    fn()
    start = time.perf_counter()
    calls = 1
    while time.perf_counter() - start < 0.05:
        fn()
        calls += 1
    per_round = max(1, int(calls * (seconds / 5) / 0.05))
    times = []
    for _ in range(5):
        t = clock()
        for _ in range(per_round):
            fn()
        times.append((clock() - t) / per_round)
    return min(times)


# A starting and stopping walker's cycle: walking, then standing, in seconds.
WALK_S, STAND_S = 3.0, 2.0


def crowd_inputs(n: int, motion: str) -> Callable[[int], np.ndarray]:
    """Per-frame velocities (n, 2): ``steady``, ``turning`` (speed and heading change every frame)
    or ``stopping`` (each walker walks WALK_S and stands STAND_S, phases staggered)."""
    rng = np.random.default_rng(1)
    base_speed = rng.uniform(0.9, 1.7, n)
    base_heading = rng.uniform(-np.pi, np.pi, n)
    phase = rng.uniform(0, 2 * np.pi, n)

    def velocity(frame: int) -> np.ndarray:
        speed, heading = base_speed, base_heading
        if motion == "turning":
            speed = base_speed + 0.2 * np.sin(frame * DT + phase)
            heading = base_heading + 0.5 * np.sin(0.4 * frame * DT + phase)
        elif motion == "stopping":
            cycle = (frame * DT + phase / (2 * np.pi) * (WALK_S + STAND_S)) % (WALK_S + STAND_S)
            speed = np.where(cycle < WALK_S, base_speed, 0.0)
        return np.stack((speed * np.sin(heading), speed * np.cos(heading)), axis=1)

    return velocity


def update_cost(model: GaitModel, n: int, motion: str, threads: int | None, reuse: bool = True) -> float:
    """Per-frame time of ``Crowd.update`` under ``motion`` (crowd_inputs); ``reuse`` writes into
    the previous frame's pose, as a frame loop does, rather than into new arrays."""
    crowd = Crowd(model, np.zeros((n, 2)), 0.0, np.full(n, 1.3), threads=threads)
    velocity = crowd_inputs(n, motion)
    cycle = round((WALK_S + STAND_S) / DT)  # whole stop-start cycles, so every phase is timed
    inputs = [velocity(f) for f in range(cycle * 2)]  # the inputs' own arithmetic is not the update's
    frame = [0]
    pose = [crowd.pose()]

    def step() -> None:
        frame[0] += 1
        pose[0] = crowd.update(DT, inputs[frame[0] % len(inputs)], out=pose[0] if reuse else None)

    for _ in range(90):  # settle into the inputs
        step()
    clock = time.perf_counter if threads != 1 else time.process_time
    return best(step, 1.5, clock)


def playback_cost(model: GaitModel, n: int) -> float:
    """Sample the canonical clip's local rotations at each walker's clip time, then FK."""
    canon = model.canon
    skel = canon.clip.skeleton
    j = skel.num_joints
    rng = np.random.default_rng(2)
    times = rng.uniform(0.0, canon.clip.duration, n)
    translations = np.broadcast_to(skel.rest_offsets, (n, j, 3))

    def step() -> None:
        times[:] += DT
        rows = model.sampler(times)
        rotations = quat.normalize(rows[:, : 4 * j].reshape(n, j, 4))
        forward_kinematics(skel.parents, rotations, translations)

    return best(step, 1.5)


def compiled_playback_cost(model: GaitModel, n: int, threads: int) -> float:
    """The same playback in C: the kernel's sampler and FK, over ``threads`` threads as a crowd's update."""
    canon = model.canon
    skel = canon.clip.skeleton
    j = skel.num_joints
    times = np.random.default_rng(2).uniform(0.0, canon.clip.duration, n)
    world_rot, world_pos = np.empty((n, j, 4)), np.empty((n, j, 3))
    # It is the numpy playback's result, computed in C.
    model.kernel.playback(0, n, times, world_rot, world_pos)
    rows = model.sampler(times)
    local = quat.normalize(rows[:, : 4 * j].reshape(n, j, 4))
    expected = forward_kinematics(skel.parents, local, np.broadcast_to(skel.rest_offsets, (n, j, 3)))
    assert np.allclose(world_rot, expected[0], atol=1e-12) and np.allclose(world_pos, expected[1], atol=1e-12)

    def step() -> None:
        times[:] += DT
        over_walkers(model.kernel.playback, n, threads, times, world_rot, world_pos)

    return best(step, 1.5, time.perf_counter if threads != 1 else time.process_time)


def memory_per_walker(model: GaitModel, n: int) -> tuple[float, float]:
    crowd = Crowd(model, np.zeros((n, 2)), 0.0, np.full(n, 1.3))
    velocity = crowd_inputs(n, True)
    crowd.update(DT, velocity(1))
    tracemalloc.start()
    pose = crowd.update(DT, velocity(2))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    del pose
    return crowd.state.nbytes_per_walker(), peak / n


def main(sizes: list[int]) -> None:
    print(describe())
    model = load_model()
    walker = Walker(model, speed=1.3)
    # 30 s of a heading swinging to and fro, computed before the clock starts: numpy's sin on
    # scalars (0.8 us a frame) is the input's arithmetic, not the update's, as for the crowds.
    headings = 0.5 * np.sin(0.4 * DT * np.arange(1, round(30.0 / DT)))
    walker_inputs = [(1.3 * math.sin(h), 1.3 * math.cos(h)) for h in headings.tolist()]
    frame = [0]

    def single() -> None:
        frame[0] += 1
        walker.update(DT, walker_inputs[frame[0] % len(walker_inputs)])

    print(f"N = 1 through Walker.update (turning, re-plans every frame): {best(single) * 1e6:.1f} us per update\n")
    head = f"{'N':>6} {'threads':>7} | {'steady ms':>9} {'us/skel':>7} | {'turning ms':>10} {'us/skel':>7} | "
    head += f"{'numpy playback ms':>17} | {'C playback ms':>13} {'us/skel':>7} | "
    head += f"{'turning/C playback':>18} | {'turning, new arrays ms':>22} | {'stop/start ms':>13} {'us/skel':>7} {'/steady':>7} | "
    head += f"{'state B/walker':>14} {'peak B/walker':>13}"
    print(head)
    print("-" * len(head))
    for n in sizes:
        thread_counts = [1, 2] if n >= 800 else [1]
        playback = playback_cost(model, n)
        state_bytes, peak = memory_per_walker(model, n)
        for threads in thread_counts:
            steady = update_cost(model, n, "steady", threads)
            turning = update_cost(model, n, "turning", threads)
            fresh = update_cost(model, n, "turning", threads, reuse=False)
            stopping = update_cost(model, n, "stopping", threads)
            compiled = compiled_playback_cost(model, n, threads)
            print(
                f"{n:>6} {threads:>7} | {steady * 1e3:>9.3f} {steady / n * 1e6:>7.2f} | {turning * 1e3:>10.3f} {turning / n * 1e6:>7.2f} | "
                f"{playback * 1e3:>17.3f} | {compiled * 1e3:>13.3f} {compiled / n * 1e6:>7.2f} | {turning / compiled:>18.2f} | "
                f"{fresh * 1e3:>22.3f} | {stopping * 1e3:>13.3f} {stopping / n * 1e6:>7.2f} {stopping / steady:>7.2f} | "
                f"{state_bytes:>14.0f} {peak:>13.0f}"
            )


if __name__ == "__main__":
    main(crowd_sizes(sys.argv[1:], [1, 100, 800, 10_000], __doc__))
