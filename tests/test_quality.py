"""Motion-quality metrics on analytic motions with known answers, and on real mocap against our output."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitwalk.gaitlib import quality as Q
from gaitwalk.gaitlib.prep import axes
from gaitwalk.io.bvh import read_bvh

REAL_BVH = ("bandai1_walk_normal_001.bvh", "bandai1_walk_tired_001.bvh", "cmu_131_01_start_walk_stop_maxfriendly.bvh")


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
