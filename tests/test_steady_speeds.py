"""Issue 12 item 4, "natural at every speed, 0.5-2.0 m/s": walking steadily at the profile's
slowest speeds (0.5 and 0.6 m/s), at 1.3 and at its fastest (2.0), on the bundled walk and every
shared real clip, no joint pops (issue 12's pop ratio: the largest per-frame second difference of
any joint at most 3x the 99th percentile of all of them), on FK of the walker's pose (the
skeleton's forward kinematics of the local rotations and translations it writes).

The fidelity table's 0.6x, 1x and 1.5x runs do not reach 0.5 m/s on the faster takes (0.6x of
bandai1 musical is 0.85 m/s), where a slower step's foot flexion is largest.

The same walks at 60 fps, a game's rate, for the feet: a jump shows there that 30 fps hides. A
joint that jumps d in a frame has a second difference of d at any rate, while smooth motion's 99th
percentile falls fourfold from 30 to 60 fps: CesiumMan's swing ankle, raised 4.4 cm in a frame at
lift-off at 0.5 m/s, read 2.8 at 30 fps and 7.1 at 60."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwalk.gaitlib.quality import pop_ratio, second_differences
from prepare_clips import SHARED_CLIPS, clip_model
from walk_metrics import crowd_positions

FPS = 30.0
GAME_FPS = 60.0
SECONDS = 6.0
SPEEDS = (0.5, 0.6, 1.3, 2.0)
MAX_POP = 3.0


def _steady_positions(spec: str, fps: float) -> np.ndarray:
    """(walkers, F, J, 3): four walkers, each straight on at one of SPEEDS."""
    velocity = np.stack([np.zeros(len(SPEEDS)), np.array(SPEEDS)], axis=1)
    positions, _ = crowd_positions(clip_model(spec), np.tile(velocity, (round(SECONDS * fps), 1, 1)), fps)
    return positions


@pytest.fixture(scope="module", params=["bundled", *SHARED_CLIPS])
def steady_walks(request: pytest.FixtureRequest) -> tuple[str, dict[float, float]]:
    """Each speed's pop ratio for one clip: four walkers, each straight on at one speed."""
    positions = _steady_positions(request.param, FPS)
    return request.param, {speed: pop_ratio(positions[w]) for w, speed in enumerate(SPEEDS)}


@pytest.mark.parametrize("speed", SPEEDS)
def test_a_steady_walk_does_not_pop_at_any_speed(steady_walks: tuple[str, dict[float, float]], speed: float) -> None:
    name, ratios = steady_walks
    assert ratios[speed] <= MAX_POP, f"{name} at {speed} m/s: pop ratio {ratios[speed]:.2f}"


@pytest.fixture(scope="module", params=["bundled", *SHARED_CLIPS])
def feet_at_game_rate(request: pytest.FixtureRequest) -> tuple[str, dict[float, float]]:
    """Each speed's largest second difference of a foot joint (ankle, toe) at GAME_FPS, over the
    99th percentile of all joints' (the pop ratio, of the feet)."""
    positions = _steady_positions(request.param, GAME_FPS)
    feet = clip_model(request.param).canon.legs[:, 2:4].ravel()
    ratios = {}
    for w, speed in enumerate(SPEEDS):
        second = second_differences(positions[w])
        ratios[speed] = float(second[:, feet].max() / np.percentile(second, 99))
    return request.param, ratios


@pytest.mark.parametrize("speed", SPEEDS)
def test_the_feet_do_not_jump_at_a_games_rate(feet_at_game_rate: tuple[str, dict[float, float]], speed: float) -> None:
    name, ratios = feet_at_game_rate
    assert ratios[speed] <= MAX_POP, f"{name} at {speed} m/s, {GAME_FPS:.0f} fps: the feet's pop ratio {ratios[speed]:.2f}"
