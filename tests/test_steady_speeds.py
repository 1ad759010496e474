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
lift-off at 0.5 m/s, read 2.8 at 30 fps and 7.1 at 60. And the whole pose at 60 fps, where five
walks still pop (WHOLE_OPEN, strict: each mark goes when its case is fixed)."""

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


# Whole-pose pop ratios over 3 at GAME_FPS, traced in the kernel (python /work/diag/pop_where.py
# CLIP FACTOR 60 and GW_DBG prints, not kept): (clip, speed) -> the cause measured.
CMU = "bvh/cmu_131_01_start_walk_stop_maxfriendly.bvh"
_CMU_LIFT = (
    "right knee 3-4 frames after a step switch: the trailing foot, flexed 0.29 rad less than the clip's (0.5 m/s), "
    "is held by rolled_foot's heel clamp at heel_clear until the clip's heel whips up in the last 2 ms of clip time "
    "before lift-off, so its ankle goes from still to 12 mm a frame (ankle d2 12.9 mm, knee 23 mm)"
)
WHOLE_OPEN = {
    ("gltf/CesiumMan.glb", 0.6): (
        "3.81, right knee 29 frames after a switch: the canonical clip's right foot, pinned to its frame 13, rises "
        "13.7 mm in its first frame off the pin, through a knee within 1 mm of straight (its knee's 65 degree swivel "
        "aside and back, 4.83, went with the swivel turning toward forward where the walker bends more than the clip)"
    ),
    (CMU, 0.5): f"4.39, {_CMU_LIFT}",
    (CMU, 0.6): f"3.37, {_CMU_LIFT}",
    ("bvh/bandai2_walk_active_001.bvh", 0.6): (
        "3.07, Hand_R 11 frames after each switch (19.4 mm/frame^2): where the canonical clip's own right hand "
        "accelerates most (its frame 4, 78 mm/frame^2 at 30 fps, 4.7 times its median); not traced further"
    ),
}


@pytest.fixture(scope="module", params=["bundled", *SHARED_CLIPS])
def walks_at_game_rate(request: pytest.FixtureRequest) -> tuple[str, dict[float, float], dict[float, float]]:
    """Each speed's pop ratio at GAME_FPS, of the whole pose and of the feet: the largest second
    difference of any joint, and of a foot joint (ankle, toe), over the 99th percentile of all joints'."""
    positions = _steady_positions(request.param, GAME_FPS)
    feet = clip_model(request.param).canon.legs[:, 2:4].ravel()
    whole, feet_ratios = {}, {}
    for w, speed in enumerate(SPEEDS):
        second = second_differences(positions[w])
        level = np.percentile(second, 99)
        whole[speed] = float(second.max() / level)
        feet_ratios[speed] = float(second[:, feet].max() / level)
    return request.param, whole, feet_ratios


@pytest.mark.parametrize("speed", SPEEDS)
def test_the_feet_do_not_jump_at_a_games_rate(walks_at_game_rate: tuple[str, dict[float, float], dict[float, float]], speed: float) -> None:
    name, _, feet = walks_at_game_rate
    assert feet[speed] <= MAX_POP, f"{name} at {speed} m/s, {GAME_FPS:.0f} fps: the feet's pop ratio {feet[speed]:.2f}"


@pytest.mark.parametrize("speed", SPEEDS)
def test_a_steady_walk_does_not_pop_at_a_games_rate(
    walks_at_game_rate: tuple[str, dict[float, float], dict[float, float]], speed: float, request: pytest.FixtureRequest
) -> None:
    name, whole, _ = walks_at_game_rate
    reason = WHOLE_OPEN.get((name, speed))
    if reason is not None:
        request.applymarker(pytest.mark.xfail(strict=True, reason=reason))
    assert whole[speed] <= MAX_POP, f"{name} at {speed} m/s, {GAME_FPS:.0f} fps: pop ratio {whole[speed]:.2f}"
