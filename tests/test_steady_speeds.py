"""Issue 12 item 4, "natural at every speed, 0.5-2.0 m/s": walking steadily at the profile's
slowest speeds (0.5 and 0.6 m/s), at 1.3 and at its fastest (2.0), on the bundled walk and every
shared real clip, no joint pops (issue 12's pop ratio: the largest per-frame second difference of
any joint at most 3x the 99th percentile of all of them), on FK of the walker's pose (the
skeleton's forward kinematics of the local rotations and translations it writes).

The fidelity table's 0.6x, 1x and 1.5x runs do not reach 0.5 m/s on the faster takes (0.6x of
bandai1 musical is 0.85 m/s), where a slower step's foot flexion is largest."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwalk.gaitlib.quality import pop_ratio
from prepare_clips import SHARED_CLIPS, clip_model
from walk_metrics import crowd_positions

FPS = 30.0
SECONDS = 6.0
SPEEDS = (0.5, 0.6, 1.3, 2.0)
MAX_POP = 3.0


@pytest.fixture(scope="module", params=["bundled", *SHARED_CLIPS])
def steady_walks(request: pytest.FixtureRequest) -> tuple[str, dict[float, float]]:
    """Each speed's pop ratio for one clip: four walkers, each straight on at one speed."""
    velocity = np.stack([np.zeros(len(SPEEDS)), np.array(SPEEDS)], axis=1)
    positions, _ = crowd_positions(clip_model(request.param), np.tile(velocity, (round(SECONDS * FPS), 1, 1)), FPS)
    return request.param, {speed: pop_ratio(positions[w]) for w, speed in enumerate(SPEEDS)}


@pytest.mark.parametrize("speed", SPEEDS)
def test_a_steady_walk_does_not_pop_at_any_speed(steady_walks: tuple[str, dict[float, float]], speed: float) -> None:
    name, ratios = steady_walks
    assert ratios[speed] <= MAX_POP, f"{name} at {speed} m/s: pop ratio {ratios[speed]:.2f}"
