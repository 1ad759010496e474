"""Motion-quality metrics on analytic motions with known answers, and on real mocap against our output."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from gaitwalk.gaitlib import quality as Q
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.prep import PrepareResult, axes, inplace, legs, prepare
from gaitwalk.io.bvh import read_bvh
from gaitwalk.io.clips import REFERENCE_PHASES, read_clip, read_phases

REAL_BVH = ("bandai1_walk_normal_001.bvh", "bandai1_walk_tired_001.bvh", "cmu_131_01_start_walk_stop_maxfriendly.bvh")
BVH_NAMES = (
    *REAL_BVH,
    "bandai1_walk_musical_001.bvh",
    "bandai1_walk_sad_001.bvh",
    "bandai2_walk_active_001.bvh",
    "bandai2_walk_masculine_001.bvh",
)
GLTF_NAMES = (("CesiumMan.glb", None), ("RobotExpressive.glb", "Walking"), ("bandai1_walk_normal_001_blender_skeleton_only.glb", None))


def _dragged_foot(fps: float, speed: float, still: int = 30, drag: int = 50, hold: int = 20, lift: int = 20) -> np.ndarray:
    """(F, 1, 3): still on the floor, dragged along +X at ``speed``, still again, then lifted straight up."""
    x = np.concatenate((np.zeros(still), speed * np.arange(1, drag + 1) / fps, np.full(hold + lift, speed * drag / fps)))
    y = np.concatenate((np.zeros(still + drag + hold), 0.5 * np.arange(1, lift + 1) / fps))  # 0.5 m/s up
    return np.stack((x, y, np.zeros_like(x)), axis=-1)[:, None]


def test_a_foot_dragged_at_a_known_speed_drifts_speed_times_duration() -> None:
    fps, speed = 100.0, 0.05  # slower than the planted test's 0.1 m/s: still "planted", but creeping
    p = _dragged_foot(fps, speed)
    planted = Q.detect_contacts(p, fps)
    drifts = Q.stance_drifts(p, planted)
    assert len(drifts) == 1
    assert drifts[0].start == 0
    assert drifts[0].drift_mm == pytest.approx(speed * 50 / fps * 1000.0, abs=1e-9)  # 25 mm
    # Zhang's skate at h = 0 is the mean horizontal speed: the distance slid over the clip's duration
    # (np.gradient's central differences telescope to the displacement).
    assert Q.foot_skate(p, fps) == pytest.approx(speed * 50 / fps * fps / len(p), rel=1e-9)


def test_a_foot_sliding_faster_than_the_planted_speed_is_not_planted() -> None:
    fps = 100.0
    p = _dragged_foot(fps, 0.3, still=0, hold=0, drag=60)
    assert not Q.detect_contacts(p, fps)[:60].any()


def test_skate_weight_falls_with_height() -> None:
    fps, v, h = 60.0, 0.4, Q.SKATE_HEIGHT / 2
    t = np.arange(120) / fps
    # Moving at v throughout: the first half on the floor (weight 1), the second at H/2 (weight 2 - √2).
    y = np.where(np.arange(120) < 60, 0.0, h)
    p = np.stack((v * t, y, np.zeros_like(t)), axis=-1)[:, None]
    assert Q.foot_skate(p, fps) == pytest.approx(0.5 * v + 0.5 * v * (2 - np.sqrt(2)), rel=1e-9)
    high = p.copy()
    high[60:, 0, 1] = Q.SKATE_HEIGHT  # at H the weight is 0
    assert Q.foot_skate(high, fps) == pytest.approx(0.5 * v, rel=1e-9)


@pytest.mark.parametrize(("speed", "fast_frames", "fast_low_after_lift"), [(0.6, 28, 14), (1.2, 30, 15), (0.4, 0, 0)])
def test_skating_ratio_counts_frames_where_a_low_foot_slides_fast(speed: float, fast_frames: int, fast_low_after_lift: int) -> None:
    fps, frames = 50.0, 100
    x = np.zeros(frames)
    x[30:60] = speed * np.arange(30) / fps  # slides on the floor for 30 of 100 frames
    x[60:] = x[59]
    foot = np.stack((x, np.zeros(frames), np.zeros(frames)), axis=-1)
    feet = np.stack((foot, foot + np.array([0.0, 0.0, 0.2])), axis=1)[:, None]  # one foot: (ankle, toe)
    assert feet.shape == (frames, 1, 2, 3)
    # Central differences give the slide's two end frames half its speed: 28 frames above 0.5 m/s at
    # 0.6 m/s, all 30 at 1.2 m/s, none at 0.4 m/s.
    assert Q.skating_ratio(feet, fps) == pytest.approx(fast_frames / frames)
    # Lifted 6 cm from frame 45 on, the foot is no longer low: only frames 30..44 can count.
    lifted = feet.copy()
    lifted[45:, ..., 1] += 0.06
    assert Q.skating_ratio(lifted, fps) == pytest.approx(fast_low_after_lift / frames)


def test_a_pop_of_known_size_is_found_with_that_size() -> None:
    fps, frames, size = 30.0, 90, 0.03
    t = np.arange(frames) / fps
    # A joint circling smoothly (a steady second difference) that jumps by 3 cm at frame 40.
    circle = np.stack((0.2 * np.cos(2 * t), np.full(frames, 1.0), 0.2 * np.sin(2 * t)), axis=-1)
    still = np.zeros((frames, 3))
    jump = circle.copy()
    jump[40:, 1] += size
    p = np.stack((jump, still), axis=1)
    pop = Q.largest_pop(p)
    steady = 0.2 * (2 / fps) ** 2  # |Δ²| of the circle
    assert pop.joint == 0
    assert pop.frame in (39, 40)
    assert pop.steady_mm == pytest.approx(steady * 1000, rel=1e-3)
    assert abs(pop.size_mm - size * 1000) <= steady * 1000 + 1e-9
    assert Q.largest_pop(np.stack((circle, still), axis=1)).size_mm < 1e-6


def test_jerk_of_a_cubic_is_six_times_its_leading_coefficient() -> None:
    fps, c = 40.0, 0.7
    t = np.arange(50) / fps
    p = np.zeros((50, 2, 3))
    p[:, 0, 0] = c * t**3 + 0.3 * t**2 + t
    p[:, 1, 2] = -2 * c * t**3
    assert Q.mean_jerk(p, fps) == pytest.approx((6 * c + 12 * c) / 2, rel=1e-6)


def test_path_error_offset_speed_and_heading() -> None:
    fps = 30.0
    t = np.arange(150) / fps
    ideal = np.stack((np.zeros_like(t), 1.2 * t), axis=-1)
    shifted = Q.path_error(ideal + np.array([0.1, 0.0]), ideal, fps)
    assert (shifted.rms_m, shifted.max_m) == pytest.approx((0.1, 0.1))
    assert shifted.heading_max_deg == pytest.approx(0.0, abs=1e-9)
    assert shifted.speed_max == pytest.approx(0.0, abs=1e-9)
    faster = Q.path_error(ideal * 1.1, ideal, fps)
    assert faster.speed_mean == pytest.approx(0.12, rel=1e-9)
    assert faster.max_m == pytest.approx(0.1 * 1.2 * t[-1])
    turn = np.radians(10.0)
    rotated = ideal @ np.array([[np.cos(turn), -np.sin(turn)], [np.sin(turn), np.cos(turn)]])
    assert Q.path_error(rotated, ideal, fps).heading_mean_deg == pytest.approx(10.0)
    with pytest.raises(ValueError, match="shapes"):
        Q.path_error(ideal[:10], ideal, fps)


def test_motion_from_clip_undoes_z_up_centimetres(shared_data: Path) -> None:
    clip = read_bvh(shared_data / "bvh" / "bandai1_walk_normal_001.bvh").clip
    reference = Q.motion_from_clip(clip)
    # The same take in metres, then turned Z-up and written in millimetres.
    to_z = axes.Placement(axes.up_rotation(axes.AXES["+z"]) * np.array([-1, -1, -1, 1]), 1000.0 * 0.01, np.zeros(3))
    odd = axes.place(clip, to_z)
    motion = Q.motion_from_clip(odd)
    assert (motion.up_axis, motion.unit) == ("+Z", "mm")
    np.testing.assert_allclose(motion.positions, reference.positions, atol=1e-9)
    np.testing.assert_array_equal(motion.feet, reference.feet)
    explicit = Q.motion_from_clip(odd, up="z", scale="mm")
    np.testing.assert_allclose(explicit.positions, reference.positions, atol=1e-9)
    with pytest.raises(ValueError, match="up axis"):
        Q.motion_from_clip(odd, up="w")


@pytest.mark.parametrize("name", REAL_BVH)
def test_real_mocap_drifts_5_to_30_mm(shared_data: Path, name: str) -> None:
    report = Q.measure(Q.motion_from_clip(read_bvh(shared_data / "bvh" / name).clip))
    assert report.stances >= 20
    assert 5.0 <= report.drift_max_mm <= 30.0
    assert 2.0 <= report.drift_median_mm <= report.drift_max_mm


def test_our_export_drifts_under_a_millimetre(tmp_path: Path) -> None:
    from gaitwalk.api import load_model, load_trajectory, synthesize_trajectory
    from gaitwalk.io.export import write_clip
    from gaitwalk.io.gltf import read_gltf

    result = synthesize_trajectory(load_model(), load_trajectory(), fps=30.0)
    path = tmp_path / "walk.glb"
    write_clip(result.clip, path)
    report = Q.measure(Q.motion_from_clip(read_gltf(path).clip), result.ideal)
    assert report.stances >= 30
    assert report.drift_max_mm < 1.0
    assert report.path is not None and report.path.rms_m < 0.1


# --- fidelity metrics (issue 12): analytic cases with known answers ------------------------------


def test_at_rate_resamples_by_time() -> None:
    t = np.arange(121) / 120.0
    p = np.stack((t, 2 * t, np.zeros_like(t)), axis=-1)[:, None]
    np.testing.assert_allclose(Q.at_rate(p, 120.0), p[::4], atol=1e-12)
    fifty = np.arange(51) / 50.0
    out = Q.at_rate(np.stack((fifty, fifty, fifty), axis=-1), 50.0)
    np.testing.assert_allclose(out[:, 0], np.arange(31) / 30.0, atol=1e-12)


def _stance_then_swing(slide_mm_per_frame: float = 0.0, frames: int = 30) -> np.ndarray:
    """(F, 3) a joint standing at 0.1 m for ``frames`` frames (sliding along X as given), then
    lifting 5 cm a frame."""
    x = np.concatenate((slide_mm_per_frame * 1e-3 * np.arange(frames), np.full(10, slide_mm_per_frame * 1e-3 * (frames - 1))))
    y = np.concatenate((np.full(frames, 0.1), 0.1 + 0.05 * np.arange(1, 11)))
    return np.stack((x, y, np.zeros_like(x)), axis=-1)


def test_a_joint_held_still_drifts_nothing_and_a_slide_reads_its_length() -> None:
    assert Q.interior_drifts_mm(_stance_then_swing(), 0.1) == [0.0]
    # Interior frames: 1..28 (frame 0 has no frame before it, frame 29 a lifted one after): 27 mm.
    assert Q.interior_drifts_mm(_stance_then_swing(1.0), 0.1) == pytest.approx([27.0])
    # Frames more than 3 mm off the standing height are not interior: a contact split in two.
    p = _stance_then_swing()
    p[15, 1] += 0.004
    assert Q.interior_runs(p[:, 1], 0.1) == [(1, 14), (17, 29)]


def test_a_known_dip_reads_its_depth_and_standing_height_is_the_planted_median() -> None:
    heights = np.array([0.05, 0.05, 0.043, 0.05, 0.05, 0.2, 0.3])[:, None]
    planted = np.array([True, True, True, True, True, False, False])[:, None]
    standing = Q.standing_heights(heights, planted)
    assert standing == pytest.approx([0.05])
    assert Q.penetration_mm(heights[:, 0], float(standing[0])) == pytest.approx(7.0)
    assert Q.penetration_mm(heights[:, 0] + 0.01, 0.05) == 0.0


def test_a_toe_tip_rocking_up_through_its_stance_stands_where_it_rests() -> None:
    """A tip resting at 44 mm for 10 frames (1 mm of noise), then rocking up 14 mm and back over
    20 planted frames as the toes bend (slowly enough to count as planted), then dipping to
    40 mm after toe-off: it stands within a millimetre of 44 mm and dips about 4 mm below. The median of every planted frame
    (the old reading) stood it above 50 mm and read a dip of more than 10 mm."""
    rest = 0.044 + 0.001 * np.sin(np.arange(10))
    rock = 0.044 + 0.014 * np.sin(np.pi * np.arange(1, 21) / 21)
    tip = np.concatenate((rest, rock, [0.04, 0.08, 0.15]))[:, None]
    planted = np.arange(len(tip))[:, None] < 30
    standing = float(Q.standing_heights(tip, planted)[0])
    assert standing == pytest.approx(0.044, abs=1e-3)
    assert Q.penetration_mm(tip[:, 0], standing) == pytest.approx(4.0, abs=1.0)
    assert float(np.median(tip[planted[:, 0], 0])) > 0.05  # what the median of all planted frames read
    # A joint that stands still reads its height whatever the detector keeps; one never planted, its floor.
    still = np.full((30, 1), 0.1)
    assert Q.standing_heights(still, np.arange(30)[:, None] % 3 == 0) == pytest.approx([0.1])
    assert Q.standing_heights(tip, np.zeros_like(planted)) == pytest.approx(np.percentile(tip, 5.0, axis=0))


def test_a_knee_bent_to_a_known_angle_reads_it() -> None:
    angles = np.radians(np.array([0.0, 30.0, 90.0, 150.0]))
    hip = np.tile([0.0, 1.0, 0.0], (4, 1))
    knee = np.tile([0.0, 0.5, 0.0], (4, 1))
    ankle = knee + 0.4 * np.stack((np.sin(angles), -np.cos(angles), np.zeros(4)), axis=-1)
    np.testing.assert_allclose(Q.knee_flexion_deg(hip, knee, ankle), [0.0, 30.0, 90.0, 150.0], atol=1e-9)


def test_peak_acceleration_of_a_parabola_and_a_pop_over_its_level() -> None:
    fps, accel = 30.0, 7.0
    t = np.arange(60) / fps
    p = np.zeros((60, 2, 3))
    p[:, 0, 0] = 0.5 * accel * t**2
    assert Q.peak_acceleration(p, fps) == pytest.approx(accel, rel=1e-9)
    # Ten joints circling in the ground plane (|Δ²p| = r ω² / fps² on every frame) and a 2 cm
    # jump of one of them straight up: its two second differences are hypot(level, 2 cm).
    t = np.arange(300) / fps
    circle = np.stack((0.3 * np.cos(2 * t), np.ones_like(t), 0.3 * np.sin(2 * t)), axis=-1)
    joints = np.repeat(circle[:, None], 10, axis=1)
    level = 0.3 * (2.0 / fps) ** 2 * np.sinc(1.0 / (np.pi * fps)) ** 2  # exact for a sampled circle
    assert Q.pop_ratio(joints) == pytest.approx(1.0, abs=1e-9)
    joints[150:, 3, 1] += 0.02
    assert Q.pop_ratio(joints) == pytest.approx(np.hypot(level, 0.02) / level, rel=1e-3)


def test_walking_speed_toe_clearance_and_cycles() -> None:
    fps = 30.0
    t = np.arange(120) / fps
    pelvis = np.stack((0.02 * np.sin(2 * np.pi * t), np.ones_like(t), 1.1 * t), axis=-1)  # sways, walks 1.1 m/s
    assert Q.walking_speed(pelvis, fps) == pytest.approx(1.1, abs=1e-9)
    # Down 0..9, a swing 10..39 whose toe rises, comes down to a 15 mm trough and rises again, down 40..
    frames = np.arange(60, dtype=np.float64)
    down = (frames < 10) | (frames >= 40)
    clearance = np.where(down, 0.0, _swing_toe((frames - 10) / 30.0, 0.5))
    assert Q.swings(down) == [(10, 40)]
    assert Q.swing_clearances_mm(clearance, down, _foot_speed(frames, 25.0)) == pytest.approx([15.0], abs=1.2)
    assert Q.initial_contacts(down) == [40]
    flex = 30 + 30 * np.sin(2 * np.pi * np.arange(100) / 30.0)
    cycles = Q.cycle_curves(flex, [10, 40, 70])
    assert cycles.shape == (2, Q.CYCLE_SAMPLES)
    np.testing.assert_allclose(cycles[0], cycles[1], atol=1e-9)
    shifted = np.concatenate((cycles[0][3:-1], cycles[0][:3], cycles[0][3:4]))  # 3 % later
    np.testing.assert_allclose(Q.registered(shifted[None], cycles[0])[0], cycles[0], atol=1e-9)


@given(st.floats(0.0, 1.0), st.floats(0.005, 0.05), st.floats(0.5, 20.0))
def test_toe_clearance_is_the_troughs_depth_wherever_the_frames_fall(phase: float, depth: float, curvature: float) -> None:
    """A swing whose clearance is a parabola (m, over frames) with its bottom ``depth`` anywhere
    between two frames reads ``depth`` exactly; a cosine trough within a micrometre."""
    frames = np.arange(60, dtype=np.float64)
    bottom = 30.0 + phase
    down = (frames < 10) | (frames >= 50)
    parabola = np.where(down, 0.0, depth + curvature * 1e-4 * (frames - bottom) ** 2)
    speed = _foot_speed(frames, bottom)
    assert Q.swing_clearances_mm(parabola, down, speed) == pytest.approx([depth * 1000.0], abs=1e-9)
    cosine = np.where(down, 0.0, depth + 0.04 * (1.0 - np.cos((frames - bottom) / 20.0)))
    assert Q.swing_clearances_mm(cosine, down, speed) == pytest.approx([depth * 1000.0], abs=1e-3)


def _swing_toe(s: NDArray[np.float64], trough: float) -> NDArray[np.float64]:
    """Toe clearance (m) over a swing's share ``s`` (0..1), smooth and with level turns: up to a
    peak of 60 mm at a quarter of the swing, down to a 15 mm trough at ``trough``, up to 90 mm at
    ``trough`` + 0.15, down to the floor at its end."""

    def ease(u: NDArray[np.float64]) -> NDArray[np.float64]:
        return 0.5 - 0.5 * np.cos(np.pi * np.clip(u, 0.0, 1.0))

    peak = trough + 0.15
    up = 0.06 * ease(s / 0.25)
    down = 0.06 - 0.045 * ease((s - 0.25) / (trough - 0.25))
    climb = 0.015 + 0.075 * ease((s - trough) / (peak - trough))
    land = 0.09 * (1.0 - ease((s - peak) / (1.0 - peak)))
    return np.select([s < 0.25, s < trough, s < peak], [up, down, climb], land)


def _foot_speed(frames: NDArray[np.float64], fastest: float) -> NDArray[np.float64]:
    """A swinging foot's speed along the ground (m/s), fastest at frame ``fastest``."""
    return 4.0 * np.exp(-(((frames - fastest) / 8.0) ** 2))


def test_minimum_toe_clearance_is_the_mid_swing_trough_not_the_middle_thirds_least() -> None:
    """Minimum toe clearance is the local minimum the toe's height reaches about mid-swing, where
    the foot moves fastest (Winter 1991; Moosabhoy & Gard 2006; Schulz 2011: a local minimum
    while the foot's speed is in its swing's upper quartile). A swing of 30 frames whose 15 mm
    trough falls at 78 % of it, where the foot is fastest: the middle third (frames 10..19 of the
    swing) is all on the way down, and its least (the old reading) is a point of that descent,
    23-26 mm wherever the frames fall; the trough reads 15 mm, within the 1.2 mm a parabola
    through three frames misses a trough this narrow by. A dip while the foot is slow (a toe tip
    just after toe-off) is not the minimum toe clearance, and a swing lifted once and set down
    (one peak, no trough) has none."""
    frames = np.arange(50, dtype=np.float64)
    down = (frames < 10) | (frames >= 40)
    for phase in (0.0, 0.25, 0.5, 0.75):
        clearance = np.where(down, 0.0, _swing_toe((frames - 10 - phase) / 30.0, 0.78))
        speed = _foot_speed(frames, 10 + phase + 0.78 * 30)
        middle = clearance[20:30]
        assert middle.min() > 0.022 and np.all(np.diff(middle) < 0)  # the old reading: a point of the descent
        assert Q.swing_clearances_mm(clearance, down, speed) == pytest.approx([15.0], abs=1.2)
        tip = clearance.copy()
        tip[11:13] = -0.005  # dips 5 mm below where it stands as the toe leaves the floor
        assert Q.swing_clearances_mm(tip, down, speed) == pytest.approx([15.0], abs=1.2)
    once = np.where(down, 0.0, 0.1 * np.sin(np.pi * (frames - 9.5) / 31.0))
    assert Q.minimum_clearance(once[10:40], _foot_speed(frames, 25.0)[10:40]) is None
    assert Q.swing_clearances_mm(once, down, _foot_speed(frames, 25.0)) == []


@given(st.floats(0.0, 0.999), st.floats(0.05, 0.5), st.floats(0.5, 4.0))
def test_a_swings_apex_is_its_peaks_height_wherever_the_frames_fall(phase: float, height: float, curvature: float) -> None:
    """A swing lifted once and set down (no trough, so no minimum toe clearance) is measured by its
    apex, refined as a trough is: a parabola's top reads exactly wherever the 30 fps frames fall on
    it, and a cosine bump's (up to 0.5 m high, 40 frames wide) within 10 micrometres."""
    frames = np.arange(60, dtype=np.float64)
    top = 30.0 + phase
    down = (frames < 10) | (frames >= 50)
    parabola = np.where(down, 0.0, height - curvature * 1e-4 * (frames - top) ** 2)
    assert Q.minimum_clearance(parabola[10:50], _foot_speed(frames, top)[10:50]) is None
    assert Q.swing_apexes_mm(parabola, down) == pytest.approx([height * 1000.0], abs=1e-9)
    bump = np.where(down, 0.0, height * (0.5 + 0.5 * np.cos(np.pi * (frames - top) / 20.0)))
    assert Q.swing_apexes_mm(bump, down) == pytest.approx([height * 1000.0], abs=1e-2)


def test_foot_down_fills_short_gaps_and_drops_skims() -> None:
    fps = 30.0
    clearance = np.full((40, 1), 0.1)
    clearance[0:10] = 0.0
    clearance[12:20] = 0.0  # a 2-frame lift: the same stance
    clearance[30:32] = 0.0  # a 2-frame skim: not a stance
    down = Q.foot_down(clearance, np.zeros((40, 1)), fps)
    assert Q.swings(down) == []
    np.testing.assert_array_equal(np.flatnonzero(down), np.arange(20))
    fast = Q.foot_down(np.zeros((40, 1)), np.full((40, 1), 1.0), fps)
    assert not fast.any()


# --- fidelity and the reference comparison on whole walks --------------------------------------


def _bundled_reference() -> Q.ReferenceWalk:
    return Q.reference_walk(read_bvh(BUNDLED_BVH).clip)


BUNDLED_BVH = Path(__file__).resolve().parents[1] / "src" / "gaitwalk" / "data" / "walk.bvh"


def test_a_walk_against_itself_reads_ratios_of_one_and_drops_of_zero() -> None:
    ref = _bundled_reference()
    same = Q.compare(ref.motion, ref)
    assert same.knee_accel_ratio == pytest.approx(1.0) and same.knee_accel_raw_ratio == pytest.approx(1.0)
    assert same.speed_ratio == pytest.approx(1.0)
    assert (same.pelvis_drop_cm, same.penetration_excess_mm, same.knee_overextension_deg, same.knee_pinned_share) == (0, 0, 0, 0)
    assert same.toe_clearance_deficit_mm == 0.0
    assert same.swing_height_deficit_mm is None  # its swings have a mid-swing trough: compared by it
    # The bundled walk's cycles are copies of one loop: its knee curves match exactly.
    assert same.cycles >= 2 and same.knee_curve_max_deg == pytest.approx(0.0, abs=1e-6)


def test_known_changes_read_as_their_size() -> None:
    ref = _bundled_reference()
    m = ref.motion
    p = np.array(m.positions)
    p[:, m.pelvis, 1] -= 0.05  # the pelvis joint 5 cm lower throughout
    assert Q.compare(replace(m, positions=p), ref).pelvis_drop_cm == pytest.approx(5.0, abs=1e-9)
    p = np.array(m.positions)
    toe = int(m.feet[0, 1])
    standing = Q.fidelity(m).feet[1].standing_m
    planted_frame = 10 + int(np.argmin(np.abs(p[10:-10, toe, 1] - standing)))
    p[planted_frame - 1 : planted_frame + 2, toe, 1] -= 0.004  # the left toe 4 mm into the floor for 3 frames (60 fps)
    assert Q.compare(replace(m, positions=p), ref).penetration_excess_mm == pytest.approx(4.0, abs=0.05)
    # A dip between two 30 fps analysis samples (the 60 fps clip's even frames) is as deep as it is.
    p = np.array(m.positions)
    p[planted_frame | 1, toe, 1] -= 0.004  # on one odd frame
    assert Q.compare(replace(m, positions=p), ref).penetration_excess_mm == pytest.approx(4.0, abs=0.05)
    # Twice the speed: the knee may accelerate 4x as much.
    fast = Q.ReferenceWalk(ref.motion, ref.speed / 2.0, ref.window_s, ref.tiled)
    c = Q.compare(ref.motion, fast)
    assert c.speed_ratio == pytest.approx(2.0)
    assert c.knee_accel_ratio == pytest.approx(0.25) and c.knee_accel_raw_ratio == pytest.approx(1.0)


def test_a_knee_straightened_beyond_the_reference_reads_over_extension_and_pinning() -> None:
    ref = _bundled_reference()
    m = ref.motion
    thigh, knee, ankle, _ = (int(j) for j in m.legs[0])
    p = np.array(m.positions)
    # The left ankle put in line with the thigh, 0 degrees, over the first half of the clip.
    straight = (
        p[:, knee]
        + (p[:, knee] - p[:, thigh])
        / np.linalg.norm(p[:, knee] - p[:, thigh], axis=1)[:, None]
        * np.linalg.norm(p[:, ankle] - p[:, knee], axis=1)[:, None]
    )
    half = len(p) // 2
    p[:half, ankle] = straight[:half]
    c = Q.compare(replace(m, positions=p), ref)
    kept = 2 * np.arange(c.reference.frames) < half  # the 30 fps samples are the 60 fps clip's even frames
    ref_min = min(k.min_deg for k in Q.fidelity(m).knees if k.leg == "left")
    assert ref_min > Q.PINNED_DEG
    assert c.knee_overextension_deg == pytest.approx(ref_min, abs=1e-6)
    assert c.knee_pinned_share == pytest.approx(np.mean(kept), abs=1e-9)


def test_another_skeleton_is_refused() -> None:
    ref = _bundled_reference()
    other = replace(ref.motion, names=tuple(n + "_x" if i == 3 else n for i, n in enumerate(ref.motion.names)))
    with pytest.raises(ValueError, match="not the same skeleton"):
        Q.compare(other, ref)


REAL_CLIPS = [("bvh", n, None) for n in sorted(BVH_NAMES)] + [("gltf", n, a) for n, a in GLTF_NAMES]


@pytest.mark.parametrize(("kind", "name", "anim"), REAL_CLIPS)
def test_a_real_source_against_itself(shared_data: Path, kind: str, name: str, anim: str | None) -> None:
    from gaitwalk.io.clips import read_clip

    path = shared_data / kind / name
    clip = read_clip(path, animation=anim).clip
    ref = Q.reference_walk(clip)
    same = Q.compare(ref.motion, ref)
    assert same.knee_accel_ratio == pytest.approx(1.0) and same.speed_ratio == pytest.approx(1.0)
    assert (same.pelvis_drop_cm, same.penetration_excess_mm, same.knee_overextension_deg, same.knee_pinned_share) == (0, 0, 0, 0)
    assert same.cycles >= 1
    assert ref.motion.fps * (ref.window_s[1] - ref.window_s[0]) < len(ref.motion.positions)
    # Every swing is compared, by its minimum toe clearance or, on a leg without one, its apex.
    swing_checks = [same.toe_clearance_deficit_mm, same.swing_height_deficit_mm]
    assert any(d is not None for d in swing_checks) and all(d in (None, 0.0) for d in swing_checks)


def test_a_swing_without_a_trough_is_compared_by_its_apex(shared_data: Path) -> None:
    """CesiumMan's keyed swings rise once and come down (read by tests/independent.py, its toes'
    heights at 30 fps climb 10-16 mm a frame to one peak 331-342 mm above their floor): no mid-swing
    trough, so no minimum toe clearance, on either leg. Each leg's swing apex is the take's top,
    within the 3 mm its sharp keyed peak loses to 30 fps samples, and a swing held 5 mm lower
    about its peak reads a 5 mm swing height deficit."""
    import independent as I
    from gaitwalk.io.clips import read_clip

    path = shared_data / "gltf" / "CesiumMan.glb"
    loaded = read_clip(path)
    result = prepare(loaded.clip)
    ref = Q.reference_walk(loaded.clip, prepared=result)
    f = Q.fidelity(ref.motion)
    assert f.toe_clearance_mm == [None, None]
    m, skeleton = ref.motion, loaded.clip.skeleton
    period = loaded.clip.duration
    times = float(I.gltf_animation_times(path, None, 30.0)[0]) + np.arange(0.0, period, 1.0 / 600.0)
    for leg, side in enumerate(Q.SIDES):
        toe = m.names[m.legs[leg, 3]]
        node = loaded.asset.joint_nodes[skeleton.names.index(toe)]
        take = I.gltf_world_positions(path, times, period=period).of_nodes([node])[:, 0]
        top = float(np.max(quat.rotate(result.placement.rotation, take * result.placement.scale)[:, 1] + result.placement.translation[1]))
        joint = next(j for j in f.feet if j.label == f"{side} toe")
        assert joint.apex_mm is not None
        assert top - 0.003 <= joint.standing_m + joint.apex_mm / 1000.0 <= top
    p = np.array(m.positions)
    toe = int(m.legs[0, 3])
    high = p[:, toe, 1] > next(j for j in f.feet if j.label == "left toe").standing_m + 0.2
    p[high, toe, 1] -= 0.005
    lowered = Q.compare(replace(m, positions=p), ref)
    assert lowered.swing_height_deficit_mm == pytest.approx(5.0, abs=0.05)
    assert lowered.toe_clearance_deficit_mm is None


def _take_toe_tops(
    path: Path,
    animation: str | None,
    result: PrepareResult,
    times: NDArray[np.float64],
    joints: tuple[tuple[str, int], ...],
    toes: list[str],
    swings: list[list[list[tuple[int, int]]]],
) -> NDArray[np.float64]:
    """(phases, toes) the least swing top of the take's toe (m, placed as prepare places it) over
    the samples ``times`` (phases, T: seconds after the first key, one row per phase), per toe of
    ``toes`` (joint names): read by tests/independent.py (a loop wrapped onto its own period, from
    its keys), and each swing's top refined to the top of the parabola through the highest sample
    and its neighbours, over the ``swings`` (per phase, per toe: ``[start, end)`` samples) the
    reference holds whole (its contacts say where they are; the heights are the take's). An IK rig's virtual toe (Robot's) is
    composed here from the take's knee, foot and foot rotation with the two lengths prepare gave it,
    the same at every phase (the canonical clip's: the shin's length to the virtual ankle, the
    toe's offset in the foot's frame). joints: the take's joints as (name, glTF node)."""
    import independent as I

    first = float(I.gltf_animation_times(path, animation, 30.0)[0])
    loop = I.gltf_loop_period(path, animation)
    phases, count = times.shape
    world = I.gltf_world_matrices(path, first + times.ravel(), animation, period=loop)
    up = Rotation.from_quat(result.placement.rotation).as_matrix()
    canon = result.canonical
    skeleton = canon.clip.skeleton
    nodes = dict(joints)

    def at(name: str, k: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """A joint's placed positions (T, 3) and world rotations (T, 3, 3, scale divided out) at phase ``k``."""
        m = world[nodes[name]][k * count : (k + 1) * count]
        turn = up @ m[:, :3, :3]
        turn /= np.linalg.norm(turn, axis=1, keepdims=True)
        return result.placement.scale * m[:, :3, 3] @ up.T + result.placement.translation, turn

    tops = np.zeros((phases, len(toes)))
    for k in range(phases):
        for t, name in enumerate(toes):
            if name in nodes:
                toe = at(name, k)[0]
            else:
                _, knee, ankle, toe_joint = next(leg for leg in canon.legs if skeleton.names[leg[3]] == name)
                knee_p = at(skeleton.names[knee], k)[0]
                foot_p, foot_r = at(skeleton.names[dict(canon.virtual.tolist())[int(ankle)]], k)
                shin = (foot_p - knee_p) / np.linalg.norm(foot_p - knee_p, axis=1, keepdims=True)
                toe = knee_p + np.linalg.norm(skeleton.rest_offsets[ankle]) * shin + foot_r @ skeleton.rest_offsets[toe_joint]
            y = toe[:, 1]
            found = []
            for a, b in swings[k][t]:
                i = a + int(np.argmax(y[a:b]))
                if a < i < b - 1:
                    before, top, after = y[i - 1], y[i], y[i + 1]
                    found.append(top - (before - after) ** 2 / (8.0 * (before - 2.0 * top + after)))
                else:
                    found.append(y[i])
            tops[k, t] = min(found)
    return tops


@pytest.mark.parametrize(("name", "anim"), [("CesiumMan.glb", None), ("RobotExpressive.glb", "Walking")])
def test_the_reference_swing_apex_is_the_least_any_phase_of_our_frames_reads(shared_data: Path, name: str, anim: str | None) -> None:
    """Our walk's 30 fps frames fall anywhere in its swings; a take keyed at 24 fps read at 30 fps
    has its keyed peak at one phase. The reference reads the take at 8 phases of a 30 fps frame
    (its glTF keys say where it is between frames; RobotExpressive's loop, read at its keys, tiled
    at them every 23/24 s): at each, each leg's swing tops are the take's own at the reference's
    samples (tests/independent.py, the loop wrapped onto its period; RobotExpressive's virtual toe
    where prepare put it on the foot, at every phase: placed from each phase's own frames, it moved
    up to 13 mm), and its swing apex is the least over them. RobotExpressive's reads 419.7 mm where
    its first phase reads 426.6 (its phases 419.7-426.6): more than the 1 mm a swing may fall short
    (benchmarks/fidelity.py). A swing 1.5 mm below that least still falls short by 1.5 mm, past the
    allowance; 0.5 mm below, by 0.5."""
    path = shared_data / "gltf" / name
    loaded = read_clip(path, animation=anim)
    result = prepare(loaded.clip)
    if loaded.keyed:
        ref = Q.reference_walk(loaded.clip, prepared=result, keyed_phases=REFERENCE_PHASES)
    else:
        ref = Q.reference_walk(loaded.clip, prepared=result, phases=read_phases(path, anim))
    assert len(ref.phases) == REFERENCE_PHASES - 1 and all(len(m.positions) == len(ref.motion.positions) for m in ref.phases)
    assert result.report.tiled
    # The reference's samples: 30 fps from its crop's first frame, the k-th phase k / 8 of a frame later.
    start, end = result.report.window_seconds
    crop = int(np.floor((start - Q.REFERENCE_MARGIN * (end - start)) * 30.0))
    frames = crop + np.arange(len(ref.motion.positions))
    times = (frames[None, :] + np.arange(REFERENCE_PHASES)[:, None] / REFERENCE_PHASES) / 30.0
    toes = [ref.motion.names[int(t)] for t in ref.motion.legs[:, 3]]
    joints = tuple(zip(loaded.clip.skeleton.names, loaded.asset.joint_nodes, strict=True))  # type: ignore[union-attr]
    swings = [[Q.swings(Q._analyse(motion).foot_down[:, leg]) for leg in range(2)] for motion in (ref.motion, *ref.phases)]
    tops = _take_toe_tops(path, anim, result, times, joints, toes, swings)
    apexes: dict[str, list[float]] = {}
    for k, motion in enumerate((ref.motion, *ref.phases)):
        for leg, side in enumerate(Q.SIDES):
            joint = next(j for j in Q.fidelity(motion).feet if j.label == f"{side} toe")
            if joint.apex_mm is not None:
                assert joint.standing_m + joint.apex_mm / 1000.0 == pytest.approx(tops[k, leg], abs=2e-5)
                apexes.setdefault(joint.label, []).append(joint.apex_mm)
    same = Q.compare(ref.motion, ref)
    least = {j.label: j.apex_mm for j in same.reference.feet if j.label in apexes}
    assert least == pytest.approx({label: min(values) for label, values in apexes.items()}, abs=1e-9)
    assert same.swing_height_deficit_mm == 0.0
    if name.startswith("Robot"):
        assert least["left toe"] == pytest.approx(419.7, abs=0.1) and apexes["left toe"][0] - least["left toe"] > 1.0
    m = ref.motion
    toe = int(m.legs[0, 3])
    first = next(j for j in Q.fidelity(m).feet if j.label == "left toe")
    assert first.apex_mm is not None
    high = m.positions[:, toe, 1] > first.standing_m + 0.5 * first.apex_mm / 1000.0
    for short in (1.5, 0.5):
        p = np.array(m.positions)
        p[high, toe, 1] -= (first.apex_mm - least["left toe"] + short) / 1000.0
        lowered = Q.compare(replace(m, positions=p), ref)
        assert lowered.swing_height_deficit_mm == pytest.approx(short, abs=0.01)


def test_an_ik_rigs_reference_gets_its_travel_back_at_the_feet_prepare_uses(shared_data: Path) -> None:
    """RobotExpressive walks in place on IK legs without toe joints (find_legs gives their toe as
    -1). Its reference rebuilds the travel as prepare does, at the virtual ankles and toes prepare
    gives the rig, so it walks the canonical clip's speed (3.11 m/s; 1.47 when the rebuild read the
    rig's last joint, a knee pole target, as both toes: its right foot slid while down, so that leg
    had no whole swing). The rebuild refuses a leg without an ankle or toe."""
    loaded = read_clip(shared_data / "gltf" / "RobotExpressive.glb", animation="Walking")
    result = prepare(loaded.clip)
    ref = Q.reference_walk(loaded.clip, prepared=result)
    assert ref.speed == pytest.approx(result.canonical.speed, rel=0.005)
    assert all(height is not None for height in Q.fidelity(ref.motion).swing_height_mm)
    placed = axes.place(loaded.clip, result.placement)
    with pytest.raises(ValueError, match="lacks"):
        inplace.reconstruct_travel(placed, legs.find_legs(placed.skeleton).legs, result.report.leg_length)


def test_end_sites_give_the_toe_tips_the_independent_reader_finds(shared_data: Path) -> None:
    import independent as I

    path = shared_data / "bvh" / "bandai1_walk_normal_001.bvh"
    bvh = read_bvh(path)
    names = bvh.clip.skeleton.names
    motion = Q.motion_from_clip(bvh.clip, end_sites={names[j]: o for j, o in bvh.end_sites})
    oracle = I.bvh_world_positions(path)
    assert motion.tips is not None and motion.up_axis == "+Y"
    toes = [names[int(t)] for t in motion.feet[:, 1]]
    np.testing.assert_allclose(motion.tips, oracle.of([f"{t} End Site" for t in toes]) * 0.01, atol=1e-9)
    assert Q.motion_from_clip(bvh.clip).tips is None


def test_tips_borrowed_in_metres_land_where_the_files_own_end_sites_put_them(shared_data: Path) -> None:
    """A walk synthesised from a BVH is written in metres; the BVH's End Sites (its units) apply to it in metres."""
    from prepare_clips import in_file_space

    bvh = read_bvh(shared_data / "bvh" / "cmu_131_01_start_walk_stop_maxfriendly.bvh")
    names = bvh.clip.skeleton.names
    sites = {names[j]: o for j, o in bvh.end_sites}
    own = Q.motion_from_clip(bvh.clip, end_sites=sites)
    assert own.tips is not None and np.ptp(own.tips - own.positions[:, own.feet[:, 1]], axis=0).max() > 0.01  # a real offset
    metres = axes.place(bvh.clip, axes.Placement(np.array([0.0, 0.0, 0.0, 1.0]), own.scale, np.zeros(3)))
    borrowed = Q.motion_from_clip(metres, scale="m", tips_m={n: np.asarray(o) * own.scale for n, o in sites.items()})
    assert borrowed.tips is not None
    np.testing.assert_allclose(borrowed.tips, own.tips, atol=1e-9)
    # The same in centimetres, told so.
    cm = in_file_space(metres, unit=0.01)
    np.testing.assert_allclose(
        Q.motion_from_clip(cm, scale="cm", tips_m={n: np.asarray(o) * own.scale for n, o in sites.items()}).tips, own.tips, atol=1e-9
    )


@pytest.mark.skipif(not (Path(__file__).resolve().parents[1].parent / "shared" / "data").exists(), reason="needs ../shared/data")
def test_ik_rig_feet_are_measured_at_their_virtual_ankles_and_toes() -> None:
    """RobotExpressive's feet hang off the root and have no toe joints: the feet measured are the
    virtual ankles prepare adds (the shins' tails, turned to the feet) and virtual toes rigid with
    them, not a pole target."""
    from gaitwalk.gaitlib.quality import motion_from_clip
    from gaitwalk.io.clips import read_clip

    # At 30 fps, the rate check reads a glTF it measures at (read at its 24 fps keys, prepare's
    # rate for this loop, the stretch at toe-off reads 53 mm from a shin placed from those frames).
    path = Path(__file__).resolve().parents[1].parent / "shared/data/gltf/RobotExpressive.glb"
    clip = read_clip(path, animation="Walking", fps=30.0).clip
    motion = motion_from_clip(clip)
    names = [motion.names[j] for j in motion.legs[:, 2:].ravel()]
    assert names == ["Foot.L_virtual_ankle", "Foot.L_virtual_toe", "Foot.R_virtual_ankle", "Foot.R_virtual_toe"]
    # The knee where the take has it, the virtual ankle a constant shin's length from it on the
    # take's knee-to-foot line: off the keyed foot only by how far that strays from the shin's tail
    # (39 mm as the take stretches the leg at toe-off), the knee bent as the take's knee-to-foot line.
    take = clip.world()[1]
    names = list(motion.names)
    knee, foot, ankle = (motion.positions[:, names.index(n)] for n in ("LowerLeg.L", "Foot.L", "Foot.L_virtual_ankle"))
    np.testing.assert_allclose(knee, take[:, clip.skeleton.index("LowerLeg.L")] * motion.scale, atol=1e-9)
    shin = np.linalg.norm(ankle - knee, axis=-1)
    np.testing.assert_allclose(shin, shin[0], atol=1e-9)
    along = (foot - knee) / np.linalg.norm(foot - knee, axis=-1, keepdims=True)
    np.testing.assert_allclose(ankle, knee + shin[:, None] * along, atol=1e-9)
    assert np.linalg.norm(ankle - foot, axis=-1).max() < 0.05
