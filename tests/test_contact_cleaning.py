"""Issue 12 item 4 where it starts, in ``prepare``: the canonical clip of every shared real clip
holds its planted feet still on the interior frames of each contact (frames in which the joint,
and the frames before and after it, are within 3 mm of where it stands), as measured by
``gaitlib.quality`` (the measure ``gaitwalk check`` and benchmarks/fidelity.py use), and the
lifting that gets it there keeps planted joints exactly where they were pinned.

The source clips themselves drift 7-27 mm on those frames (benchmarks/fidelity.py, "source").
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from gaitwalk.gaitlib import quality as Q
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.prep import prepare
from gaitwalk.gaitlib.prep.canonicalize import BAND_CLEAR, LIFT_HEIGHT, LIFT_KNEE, _going_on, _Pin, _rigid, lift_off_floor
from gaitwalk.io.clips import read_clip
from prepare_clips import DATA, SHARED_CLIPS


@pytest.mark.parametrize("spec", SHARED_CLIPS)
def test_canonical_feet_hold_still_on_their_interior_frames(spec: str) -> None:
    rel, _, animation = spec.partition(":")
    canon = prepare(read_clip(DATA / rel, animation=animation or None).clip).canonical
    n = canon.clip.num_frames - 1
    pos = canon.world[1][:n]
    # Three periods, so a contact across the loop's seam is whole in the middle one.
    tiled = np.concatenate([pos + m * np.array([0.0, 0.0, canon.cycle_travel]) for m in range(3)])
    worst = 0.0
    for k in range(2):
        for c in range(2):
            joint = canon.legs[k, 2 + c]
            standing = float(np.median(pos[canon.contacts[:n, k, c], joint, 1]))
            worst = max(worst, *Q.interior_drifts_mm(tiled[:, joint], standing))
    assert worst <= 1.0


def test_a_skidding_heel_is_lifted_clear_and_a_planted_one_does_not_move() -> None:
    """A flat foot (ankle 8 cm above its toe joint's height, foot 15 cm) skids 3 cm along the
    floor into its pin at frame 3, is pinned for frames 3-6, then creeps 2 mm a frame: every
    unpinned frame off the pin ends LIFT_HEIGHT above it; the pinned frames do not move."""
    n = 10
    x = np.array([-0.03, -0.02, -0.01, 0.0, 0.0, 0.0, 0.0, 0.002, 0.004, 0.006])
    ankle = np.stack([np.zeros(n), np.full(n, 0.08), x], axis=1)
    toe_offset = np.array([0.0, -0.04, 0.14])
    rotation = quat.identity((n,))
    pinned = np.zeros((n, 2), dtype=bool)
    pinned[3:7] = True
    pin = _Pin(np.arange(3, 7), np.arange(3, 7), ankle[3], ankle[3] + toe_offset)
    hips = ankle + np.array([0.0, 0.75, 0.0])
    lifted, turned = lift_off_floor(ankle, rotation, toe_offset, pinned, [pin], np.array([0.0, 0.0, 1.2]), hips, (0.42, 0.42))
    toes = lifted + quat.rotate(turned, toe_offset)
    np.testing.assert_allclose(lifted[3:7], ankle[3:7], atol=1e-12)
    np.testing.assert_allclose(toes[3:7], ankle[3:7] + toe_offset, atol=1e-12)
    off = np.r_[0:3, 7:10]
    assert np.all(lifted[off, 1] - ankle[3, 1] >= LIFT_HEIGHT - 1e-9)
    assert np.all(toes[off, 1] - toes[3, 1] >= LIFT_HEIGHT - 1e-9)
    # Raised, not moved along the floor.
    np.testing.assert_allclose(lifted[off][:, [0, 2]], ankle[off][:, [0, 2]], atol=1e-12)


def test_a_heel_skidding_in_on_a_straight_knee_comes_down_over_its_pin() -> None:
    """The frame before a heel strike skids 4 mm behind the pin 1.8 mm up, on a straight leg (hip
    0.84 m away, 20 deg behind): no lift is allowed, so the heel is put over the pin instead, as far
    from the hip as it was (the knee keeps its bend, but for the toe's lift: at most LIFT_KNEE),
    which raises it; the pinned frames do not move."""
    n = 10
    ankle = np.zeros((n, 3))
    ankle[:, 1] = 0.08
    ankle[:3, 2] = [-0.03, -0.015, -0.004]
    ankle[:3, 1] += [0.01, 0.005, 0.0018]
    ankle[7:, 2] = [0.01, 0.03, 0.06]
    ankle[7:, 1] += [0.01, 0.03, 0.06]
    toe_offset = np.array([0.0, -0.04, 0.14])
    pinned = np.zeros((n, 2), dtype=bool)
    pinned[3:7, 0] = True
    pinned[4:7, 1] = True
    pin = _Pin(np.arange(3, 7), np.arange(4, 7), ankle[3], ankle[3] + toe_offset)
    tilt = np.radians(20.0)
    hips = ankle + 0.84 * np.array([0.0, np.cos(tilt), -np.sin(tilt)])
    lifted, _ = lift_off_floor(ankle, quat.identity((n,)), toe_offset, pinned, [pin], np.array([0.0, 0.0, 1.2]), hips, (0.42, 0.42))
    np.testing.assert_allclose(lifted[3:7], ankle[3:7], atol=1e-12)
    np.testing.assert_allclose(lifted[2, [0, 2]], ankle[3, [0, 2]], atol=1e-12)
    reach = np.linalg.norm(hips[2] - lifted[2])
    knee = np.pi - np.arccos((2 * 0.42**2 - reach**2) / (2 * 0.42**2))
    assert knee <= LIFT_KNEE + 1e-6  # arccos near a straight knee is good to about sqrt(eps)
    assert lifted[2, 1] > ankle[2, 1]


def test_a_lift_bends_a_straight_knee_no_more_than_allowed() -> None:
    """With the hip right above a straight leg, raising the ankle bends the knee; the lift stops
    where it would bend it by more than LIFT_KNEE."""
    from gaitwalk.gaitlib.prep.canonicalize import LIFT_KNEE

    ankle = np.array([[0.0, 0.08, -0.01], [0.0, 0.08, 0.0]])
    hips = ankle[1] + np.array([0.0, 0.8399, 0.0])
    pinned = np.array([[False, False], [True, True]])
    toe_offset = np.array([0.0, -0.04, 0.14])
    pin = _Pin(np.array([1]), np.array([1]), ankle[1], ankle[1] + toe_offset)
    lifted, _ = lift_off_floor(
        ankle, quat.identity((2,)), toe_offset, pinned, [pin], np.array([0.0, 0.0, 1.2]), np.stack([hips, hips]), (0.42, 0.42)
    )

    def flexion(a: np.ndarray) -> float:
        d = float(np.linalg.norm(hips - a))
        return float(np.arccos(np.clip((d * d - 2 * 0.42**2) / (2 * 0.42**2), -1.0, 1.0)))

    assert flexion(lifted[0]) - flexion(ankle[0]) == pytest.approx(LIFT_KNEE, abs=1e-6)
    assert 0.0 < lifted[0, 1] - ankle[0, 1] < LIFT_HEIGHT


def test_a_heel_lifted_about_its_pinned_toe_bends_a_straight_knee_no_more_than_allowed() -> None:
    """At heel-off the toe is pinned and the heel, 3 mm on from its pin, must rise LIFT_HEIGHT over
    it: the foot pitches about the toe, which draws the ankle towards a hip ahead of it. On a
    nearly straight leg the pitch stops where it would bend the knee by more than LIFT_KNEE
    (CesiumMan's heel-off bent its knee 3 degrees more than the take's), but not before the heel
    is BAND_CLEAR up (clear of the band in which it would count as planted, and slide). With the
    hip far above, the whole lift is taken. The toe never moves."""
    toe_offset = np.array([0.0, -0.04, 0.14])
    pin_ankle = np.array([0.0, 0.08, 0.0])
    pin = _Pin(np.array([0]), np.array([0, 1]), pin_ankle, pin_ankle + toe_offset)
    pinned = np.array([[True, True], [False, True]])
    tilt = np.radians(15.0)

    def flexion(hip: np.ndarray, a: np.ndarray) -> float:
        d = float(np.linalg.norm(hip - a))
        return float(np.arccos(np.clip((d * d - 2 * 0.42**2) / (2 * 0.42**2), -1.0, 1.0)))

    def lifted(up: float, reach: float) -> tuple[float, float]:
        """The heel's height over its pin (m) after the lift and how much more its knee bends."""
        ankle = np.stack([pin_ankle, pin_ankle + np.array([0.0, up, 0.003])])
        hip = ankle[1] + reach * np.array([0.0, np.cos(tilt), np.sin(tilt)])
        out, turned = lift_off_floor(
            ankle, quat.identity((2,)), toe_offset, pinned, [pin], np.array([0.0, 0.0, 1.2]), np.stack([hip, hip]), (0.42, 0.42)
        )
        np.testing.assert_allclose(out + quat.rotate(turned, toe_offset), ankle + toe_offset, atol=1e-12)
        return float(out[1, 1] - pin_ankle[1]), flexion(hip, out[1]) - flexion(hip, ankle[1])

    height, bend = lifted(0.003, 0.839)
    assert bend == pytest.approx(LIFT_KNEE, abs=1e-5)
    assert BAND_CLEAR < height < LIFT_HEIGHT
    height, bend = lifted(0.001, 0.8399)
    assert height == pytest.approx(BAND_CLEAR, abs=1e-9)
    assert bend > LIFT_KNEE
    height, bend = lifted(0.001, 0.7)
    assert height == pytest.approx(LIFT_HEIGHT, abs=1e-9)
    assert bend < LIFT_KNEE


def test_a_heel_let_go_of_its_pin_goes_on_from_it() -> None:
    """After heel-off, under its pinned toe, the heel turns over from where its pin held it to
    where the take's leg length puts it (``reached``, 4 mm to the side and 3 mm up: CMU 131's step
    was 3.9 mm): wholly held, with the pin's fading correction carrying it exactly at the pin, it is
    at the pin (no step from the last pinned frame); carried 2 mm higher, it is pitched up about the
    toe to that elevation in the pin's heading; let go, it is at ``reached``; half-way, its heading
    is half-way round the toe. Always one foot from the toe; none where the leg would come out
    longer than the take's."""
    pin_ankle = np.array([0.0, 0.08, 0.0])
    toe = pin_ankle + np.array([0.0, -0.04, 0.14])
    pin = _Pin(np.array([0]), np.array([0, 1]), pin_ankle, toe)
    foot = float(np.linalg.norm(pin_ankle - toe))
    aside = toe + _about(toe, pin_ankle + np.array([0.004, 0.003, 0.0]), foot)
    hip = pin_ankle + np.array([0.0, 0.8, 0.1])
    far = 10.0

    at_pin = _going_on(pin, aside, pin_ankle, hip, far, 1.0)
    np.testing.assert_allclose(at_pin, pin_ankle, atol=1e-12)
    up = _going_on(pin, aside, pin_ankle + np.array([0.0, 0.002, 0.0]), hip, far, 1.0)
    assert np.linalg.norm(up - toe) == pytest.approx(foot, abs=1e-12)
    assert up[0] == pytest.approx(0.0, abs=1e-12)
    lifted = pin_ankle + np.array([0.0, 0.002, 0.0]) - toe
    assert np.arctan2(up[1] - toe[1], np.hypot(up[0] - toe[0], up[2] - toe[2])) == pytest.approx(
        np.arctan2(lifted[1], np.hypot(lifted[0], lifted[2])), abs=1e-12
    )
    np.testing.assert_allclose(_going_on(pin, aside, pin_ankle, hip, far, 0.0), aside, atol=1e-12)
    half = _going_on(pin, aside, pin_ankle, hip, far, 0.5)
    heading = [np.arctan2(p[0] - toe[0], p[2] - toe[2]) for p in (pin_ankle, aside, half)]
    assert heading[2] == pytest.approx(0.5 * (heading[0] + heading[1]), abs=1e-12)
    assert np.linalg.norm(half - toe) == pytest.approx(foot, abs=1e-12)
    assert _going_on(pin, aside, pin_ankle, hip, float(np.linalg.norm(hip - pin_ankle)) - 1e-4, 1.0) is None


def _about(toe: np.ndarray, point: np.ndarray, foot: float) -> np.ndarray:
    """``point`` seen from ``toe``, brought to ``foot`` from it."""
    return (point - toe) * foot / float(np.linalg.norm(point - toe))


def test_a_toe_lifting_off_after_its_heel_clears_the_band_on_a_straight_knee() -> None:
    """After heel-off only the toe is pinned; a frame later it has moved 3 mm on at its pin's
    height and must rise LIFT_HEIGHT over it. Raised whole on a nearly straight leg, the lift stops
    where it would bend the knee by more than LIFT_KNEE, but not before the toe is BAND_CLEAR up:
    hovering in the band in which it counts as planted, it would read as a planted toe sliding
    (CMU 131's right toe at 2.9-3.0 mm, sweeping sideways). With the hip far above, the whole lift
    is taken. The pinned frame does not move."""
    toe_offset = np.array([0.0, -0.04, 0.14])
    pin_toe = np.array([0.0, 0.04, 0.14])
    pin = _Pin(np.array([], dtype=np.int64), np.array([0]), np.zeros(3), pin_toe)
    pinned = np.array([[False, True], [False, False]])

    def flexion(hip: np.ndarray, a: np.ndarray) -> float:
        d = float(np.linalg.norm(hip - a))
        return float(np.arccos(np.clip((d * d - 2 * 0.42**2) / (2 * 0.42**2), -1.0, 1.0)))

    def lifted(reach: float) -> tuple[float, float]:
        """The toe's height over its pin (m) after the lift and how much more its knee bends."""
        ankle = np.stack([pin_toe - toe_offset, pin_toe - toe_offset + np.array([0.0, 0.0, 0.003])])
        hip = ankle[1] + np.array([0.0, reach, 0.0])
        out, turned = lift_off_floor(
            ankle, quat.identity((2,)), toe_offset, pinned, [pin], np.array([0.0, 0.0, 1.2]), np.stack([hip, hip]), (0.42, 0.42)
        )
        np.testing.assert_allclose(out[0], ankle[0], atol=1e-12)
        return float((out[1] + quat.rotate(turned[1], toe_offset))[1] - pin_toe[1]), flexion(hip, out[1]) - flexion(hip, ankle[1])

    height, bend = lifted(0.8399)
    assert height == pytest.approx(BAND_CLEAR, abs=1e-9)
    assert bend > LIFT_KNEE
    height, bend = lifted(0.7)
    assert height == pytest.approx(LIFT_HEIGHT, abs=1e-9)
    assert bend < LIFT_KNEE


@given(
    st.floats(-0.2, 0.2),
    st.floats(0.0, 0.2),
    st.floats(0.05, 0.15),
    st.floats(-0.1, 0.1),
    st.floats(0.05, 0.25),
    st.floats(0.08, 0.3),
)
def test_a_flat_foot_pins_keep_their_heights_and_come_one_bone_apart(
    x: float, ankle_y: float, drop: float, side: float, ahead: float, foot: float
) -> None:
    """The pins of a foot planted flat, placed from different frames (the toe's from a foot still
    rolling onto it) and so not one bone apart, are moved along the floor only: each keeps its
    height, the foot's length comes out, and their middle along the floor stays."""
    ankle = np.array([x, ankle_y, 0.3])
    toe = ankle + np.array([side, -drop, ahead])
    assume(drop < foot)
    a, t = _rigid(ankle, toe, foot)
    assert a[1] == pytest.approx(ankle[1], abs=1e-12) and t[1] == pytest.approx(toe[1], abs=1e-12)
    assert float(np.linalg.norm(t - a)) == pytest.approx(foot, abs=1e-12)
    np.testing.assert_allclose((a + t)[[0, 2]], (ankle + toe)[[0, 2]], atol=1e-12)
    # The toe stays ahead of the heel, in the direction it was.
    assert float(np.dot((t - a)[[0, 2]], (toe - ankle)[[0, 2]])) > 0.0
