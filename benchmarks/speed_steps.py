"""Online speed steps (issue 14): the pop ratio of a walker whose velocity jumps from one walking
speed to another, at every frame of a stride, on the bundled walk and every shared clip.

    python benchmarks/speed_steps.py [--data ../shared/data] [--clip NAME ...]

For each clip and speed pair, a crowd of 45 walkers (crowd == singles: Walker.update walks each the
same) walks 2 s at the first speed, the velocity steps to the second at a frame of its own (one
walker per frame over 1.5 s, a stride at 0.5 m/s), and walks on 2.5 s. Each walker's pop ratio is
issue 12's (gaitwalk.gaitlib.quality.pop_ratio, on FK of its poses: the largest second difference
of any joint over the 99th percentile of all of them); the worst over the walkers is printed, with
the frame the step came at and the frame and joint of the pop.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from gaitwalk.gaitlib import quality as Q
from gaitwalk.gaitlib.model import GaitModel
from prepare_clips import clip_model, clips_to_run
from walk_metrics import crowd_positions

FPS = 30.0
PAIRS = ((1.3, 0.6), (0.6, 1.3), (2.0, 1.3), (1.3, 2.0), (2.0, 0.5), (0.5, 2.0))
WARM, STRIDE, AFTER = 60, 45, 75  # frames


def worst_step(model: GaitModel, before: float, after: float) -> tuple[float, int, int, str]:
    """The worst pop ratio over the walkers, the frame its step came at, the frame of its pop and the joint."""
    step_at = WARM + np.arange(STRIDE)
    frames = np.arange(WARM + STRIDE + AFTER)[:, None]
    velocities = np.stack([np.zeros((len(frames), STRIDE)), np.where(frames >= step_at, after, before)], axis=-1)
    positions, driven = crowd_positions(model, velocities, FPS)
    names = np.array(model.canon.clip.skeleton.names)[driven]
    worst = (0.0, 0, 0, "")
    for at, pos in zip(step_at, positions, strict=True):
        ratio = Q.pop_ratio(pos)
        if ratio > worst[0]:
            d2 = Q.second_differences(pos)
            frame, joint = np.unravel_index(np.argmax(d2), d2.shape)
            worst = (ratio, int(at), int(frame) + 1, str(names[joint]))
    return worst


def main() -> None:
    specs, data = clips_to_run(__doc__.splitlines()[0])
    overall = 0.0
    for spec in specs:
        model = clip_model(spec, data)
        print(spec)
        for before, after in PAIRS:
            ratio, at, frame, joint = worst_step(model, before, after)
            overall = max(overall, ratio)
            print(f"  {before} -> {after} m/s: pop ratio {ratio:.2f} (step at frame {at}, pop at {frame}, {joint})", flush=True)
    print(f"worst: {overall:.2f}")


if __name__ == "__main__":
    main()
