"""Where the walking pelvis sits along the path on average (issue 14's on-time walks, issue 12's
root motion): the mean of the pelvis's lead over the ideal position, along the walk, over four
whole cycles of a steady straight walk, on the bundled walk and every shared clip, at several speeds.

    python benchmarks/pelvis_lag.py [--data ../shared/data] [--clip NAME ...]

A walk whose pelvis surges within its steps (RobotExpressive's, 0.93-5.6 m/s within a cycle of its
own 3.2 m/s) keeps that surge about its travel; the travel itself (its mean) should be on the path.
Printed per clip: the canonical pelvis's own mean, over its cycle, ahead of the line of constant
velocity through its frame 0 (the line a step's end target is measured from), then per speed the
synthesized pelvis's mean lead over the ideal (negative: it trails) and its surge's half range.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from gaitwalk.api import synthesize_trajectory
from gaitwalk.gaitlib.model import GaitModel
from gaitwalk.gaitlib.trajectory import Stand, Straight, Trajectory
from prepare_clips import clip_model, clips_to_run

FPS = 30.0
SPEEDS = (0.6, 1.0, 1.3, 1.6, 2.0)
WALK_S = 12.0
CYCLES = 4


def clip_lead(model: GaitModel) -> float:
    """The canonical pelvis's mean over its cycle ahead of the constant-velocity line through its frame 0 (m)."""
    canon = model.canon
    period = canon.clip.num_frames - 1
    along = canon.root_position[:period, 2] - canon.root_position[0, 2] - canon.speed * canon.clip.times[:period]
    return float(along.mean())


def walk_lead(model: GaitModel, speed: float) -> tuple[float, float]:
    """From standing, a straight walk at ``speed`` (+Z): the pelvis's mean lead over the ideal over the
    last CYCLES whole cycles before the path ends, and half the range of that lead (m)."""
    path = Trajectory.from_segments([Stand(duration=1.0), Straight(length=WALK_S * speed, speed=speed), Stand(duration=3.0)])
    result = synthesize_trajectory(model, path, FPS)
    _, positions = result.clip.world()
    lead = positions[:, model.canon.pelvis, 2] - result.ideal[:, 1]
    switches = np.nonzero(np.diff(result.step) != 0)[0] + 1
    switches = switches[switches < round((1.0 + WALK_S) * FPS)]
    window = lead[switches[-1 - 2 * CYCLES] : switches[-1]]
    return float(window.mean()), 0.5 * float(np.ptp(window))


def main() -> None:
    specs, data = clips_to_run(__doc__.splitlines()[0])
    worst = 0.0
    for spec in specs:
        model = clip_model(spec, data)
        lo, hi = model.profile.speed_range
        cells = []
        for speed in sorted({min(max(s, lo), hi) for s in SPEEDS}):
            mean, surge = walk_lead(model, speed)
            worst = max(worst, abs(mean))
            cells.append(f"{speed:.1f}: {mean * 100:+5.1f} (±{surge * 100:4.1f})")
        print(f"{spec[:54]:54} clip {clip_lead(model) * 100:+5.1f} | " + "  ".join(cells), flush=True)
    print(f"worst mean lead or lag: {worst * 100:.1f} cm")


if __name__ == "__main__":
    main()
