"""``prepare`` end to end on the bundled walk and transformed copies of it.

The oracles: the transformations themselves (a Z-up file must report +Z up; a file in inches the
unit ``in``; a walk turned by 90° its heading), the bundled walk's authored speed, FK of the result
(planted joints constant, first and last frames equal), and the two-bone IK evaluated afresh.
"""

from __future__ import annotations

import numpy as np
import pytest

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.canonical import THIGH
from gaitwalk.gaitlib.prep import PrepareError, PrepareOptions, prepare
from gaitwalk.gaitlib.skeleton import Clip
from prepare_clips import (
    BUNDLED_SPEED,
    CMU_UNIT,
    bundled,
    check_canonical,
    cycles,
    file_direction,
    hold,
    in_file_space,
    in_place,
    noisy,
    running,
    snake,
    standing,
)


@pytest.fixture(scope="module")
def walk() -> Clip:
    return bundled()


def test_bundled_walk_prepares_to_its_own_gait(walk: Clip) -> None:
    result = prepare(walk)
    canon, report = result.canonical, result.report
    check_canonical(canon)
    # Leg 0 is whichever foot starts the chosen window; the canonical legs say the same.
    assert canon.clip.skeleton.names[canon.legs[0, THIGH]] == report.joints[report.leg0]["thigh"]
    assert report.method == "names (MotionBuilder/CMU)"
    assert report.joints["left"] == {"thigh": "LeftUpLeg", "knee": "LeftLeg", "ankle": "LeftFoot", "toe": "LeftToeBase"}
    assert report.up_axis == "+Y" and report.unit == "m"
    assert report.speed == pytest.approx(BUNDLED_SPEED, rel=0.01)
    # Against the clip itself: two steps cover the travel, each step length is speed × step time.
    assert report.stride_length == pytest.approx(sum(report.step_lengths), rel=1e-9)
    assert report.stride_length == pytest.approx(walk.root_translation[-1, 2] - walk.root_translation[0, 2], rel=0.01)
    for length, duration in zip(report.step_lengths, report.step_durations, strict=True):
        assert length == pytest.approx(report.speed * duration, rel=0.05)
    assert 0.1 < min(report.double_support) and max(report.double_support) < 0.35
    assert report.ik_position_error_mm < 0.5 and report.ik_rotation_error_deg < 0.1


def test_seam_is_c1(walk: Clip) -> None:
    """A noisy take's loop: across the seam the angular velocity changes no more than it does from
    any frame to the next inside the clip (before closure it jumps by the noise)."""
    clip = prepare(noisy(cycles(walk, 4), seed=3)).canonical.clip
    rot = clip.rotations
    w = quat.to_rotvec(quat.mul(rot[1:], quat.inv(rot[:-1])))  # (n, J, 3): frame i to i + 1
    inside = np.linalg.norm(np.diff(w, axis=0), axis=-1).max(axis=0)
    seam = np.linalg.norm(w[0] - w[-1], axis=-1)
    assert np.all(seam <= inside + 1e-12)


def test_closing_a_periodic_walk_changes_nothing(walk: Clip) -> None:
    """The bundled walk loops exactly, so closing its loop must not bend it: away from the legs
    (which pinning may touch) every joint turns as in the source, at the same sub-frame times."""
    result = prepare(walk)
    canon = result.canonical
    fps = walk.fps
    start = result.report.window_seconds[0] * fps % (walk.num_frames - 1)
    times = (start + np.arange(canon.clip.num_frames) * fps / canon.clip.fps) % (walk.num_frames - 1)
    i = np.floor(times).astype(int)
    u = times - i
    src = quat.slerp(walk.rotations[i], walk.rotations[i + 1], u[:, None])
    legs = set(canon.legs.ravel().tolist())
    others = [j for j in range(1, walk.skeleton.num_joints) if j not in legs]
    diff = np.degrees(quat.angle(quat.mul(quat.inv(src[:, others]), canon.clip.rotations[:, others])))
    assert diff.max() < 0.05


@pytest.mark.parametrize(
    ("up", "unit", "unit_name", "heading"),
    [
        ("y", 1.0, "m", 0.0),
        ("z", 1.0, "m", 0.0),
        ("y", 0.01, "cm", 0.0),
        ("y", 0.0254, "in", 0.0),
        ("z", CMU_UNIT, "cmu", 0.0),
        ("y", 1.0, "m", 90.0),
        ("y", 1.0, "m", 180.0),
        ("z", 0.01, "cm", 270.0),
        ("z", 0.0254, "in", 135.0),
    ],
)
def test_axes_units_and_direction_are_inferred(walk: Clip, up: str, unit: float, unit_name: str, heading: float) -> None:
    result = prepare(in_file_space(walk, up, unit, heading))
    report = result.report
    assert report.up_axis == f"+{up.upper()}"
    assert report.unit == unit_name and report.scale == pytest.approx(unit)
    np.testing.assert_allclose(report.direction, file_direction(up, heading), atol=0.02)
    assert report.speed == pytest.approx(BUNDLED_SPEED, rel=0.01)
    assert report.leg_length == pytest.approx(prepare(walk).report.leg_length, rel=1e-9)
    check_canonical(result.canonical)


def test_overrides_win_over_inference(walk: Clip) -> None:
    report = prepare(in_file_space(walk, "z", 0.01), PrepareOptions(up="z", scale="cm")).report
    assert not report.up_inferred and not report.scale_inferred and report.unit == "cm"
    # A deliberately wrong unit is obeyed (the legs come out ten times longer).
    wrong = prepare(in_file_space(walk, "y", 0.01), PrepareOptions(scale=0.1)).report
    assert wrong.leg_length == pytest.approx(10.0 * prepare(walk).report.leg_length, rel=1e-6)


def test_in_place_walk_gets_its_travel_from_the_feet(walk: Clip) -> None:
    clip = in_place(cycles(walk, 3))
    assert abs(clip.root_translation[-1, 2] - clip.root_translation[0, 2]) < 1e-9
    result = prepare(clip)
    assert result.report.in_place
    assert result.report.speed == pytest.approx(BUNDLED_SPEED, rel=0.05)
    check_canonical(result.canonical)


def test_long_take_standing_at_both_ends_picks_the_walk(walk: Clip) -> None:
    take = noisy(hold(cycles(walk, 5), 1.5, 1.5), seed=1)
    result = prepare(take)
    start, end = result.report.window_seconds
    assert 1.5 + 0.3 < start and end < take.duration - 1.5 - 0.3
    assert result.report.speed == pytest.approx(BUNDLED_SPEED, rel=0.03)
    check_canonical(result.canonical)


def test_window_option_restricts_the_search(walk: Clip) -> None:
    take = cycles(walk, 5)
    report = prepare(take, PrepareOptions(window=(3.0, 5.0))).report
    assert 3.0 - 1e-9 <= report.window_seconds[0] and report.window_seconds[1] <= 5.0 + 1e-9
    with pytest.raises(PrepareError) as err:
        prepare(take, PrepareOptions(window=(3.0, 3.4)))
    assert err.value.reason == "too-short"


@pytest.mark.parametrize(
    ("make", "reason"),
    [
        (lambda w: Clip(w.skeleton, w.fps, w.rotations[:25], w.root_translation[:25]), "too-short"),
        (lambda w: standing(w), "no-walking"),
        (lambda w: running(cycles(w, 4)), "running"),
        (lambda w: snake(), "non-humanoid"),
    ],
    ids=["too-short", "no-walking", "running", "non-humanoid"],
)
def test_unusable_clips_are_rejected_with_their_reason(walk: Clip, make, reason: str) -> None:
    with pytest.raises(PrepareError) as err:
        prepare(make(walk))
    assert err.value.reason == reason
    assert str(err.value).startswith(reason + ": ")
