"""The bundled walk (examples/make_bundled_walk.py and the package data it writes), tested by measuring it.

Every figure is measured from world joint positions (forward kinematics), not read back from the
generator's constants: speed, the exact loop, planted feet, foot pitch at heel strike and toe-off,
knee flexion, pelvic excursion, arm counter-swing and smoothness. The packaged ``walk.bvh`` and
``walk.glb`` must equal a fresh ``author_walk()`` within their printed/stored precision.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.skeleton import Clip
from prepare_clips import generator

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]


@pytest.fixture(scope="module")
def gen() -> ModuleType:
    return generator()


@pytest.fixture(scope="module")
def clip(gen: ModuleType) -> Clip:
    return gen.author_walk()


@pytest.fixture(scope="module")
def world(clip: Clip) -> tuple[Array, Array]:
    return clip.world()


def _pos(clip: Clip, world: tuple[Array, Array], name: str) -> Array:
    return world[1][:, clip.skeleton.index(name)]


def _contact(gen: ModuleType, clip: Clip, world: tuple[Array, Array], side: str) -> tuple[Mask, Mask, Array]:
    """Per frame: heel point on the floor, toe joint at its rest height, and the heel point itself."""
    rot, pos = world
    foot = clip.skeleton.index(f"{side}Foot")
    heel = pos[:, foot] + quat.rotate(rot[:, foot], gen.HEEL)
    toe_y = _pos(clip, world, f"{side}ToeBase")[:, 1]
    heel_down: Mask = heel[:, 1] < 1e-9
    toe_down: Mask = np.abs(toe_y - gen.TOE_HEIGHT) < 1e-9
    return heel_down, toe_down, heel


def _runs(mask: Mask) -> list[tuple[int, int]]:
    """(start, stop) of each run of True frames."""
    edges = np.diff(np.concatenate(([0], mask.astype(int), [0])))
    return list(zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0], strict=True))


def _knee_flexion(clip: Clip, world: tuple[Array, Array], side: str) -> Array:
    hip, knee, ankle = (_pos(clip, world, f"{side}{n}") for n in ("UpLeg", "Leg", "Foot"))
    thigh, shin = knee - hip, ankle - knee
    cos = np.sum(thigh * shin, -1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shin, axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _foot_pitch(clip: Clip, world: tuple[Array, Array], side: str) -> Array:
    """Degrees, toe up positive: the ankle→toe vector's elevation relative to its rest elevation."""
    v = _pos(clip, world, f"{side}ToeBase") - _pos(clip, world, f"{side}Foot")
    rest = clip.skeleton.rest_offsets[clip.skeleton.index(f"{side}ToeBase")]
    return np.degrees(np.arctan2(v[:, 1], np.hypot(v[:, 0], v[:, 2])) - np.arctan2(rest[1], np.hypot(rest[0], rest[2])))


def test_skeleton_is_a_175_m_t_pose_with_cmu_names(clip: Clip) -> None:
    skel = clip.skeleton
    assert skel.num_joints == 21
    assert {"Hips", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RightUpLeg", "RightArm", "Head"} <= set(skel.names)
    assert np.allclose(skel.rest_rotations, [0.0, 0.0, 0.0, 1.0])
    _, rest = skel.rest_pose()
    assert rest[skel.index("LeftUpLeg"), 0] == pytest.approx(0.09) and rest[skel.index("RightUpLeg"), 0] == pytest.approx(-0.09)
    assert rest[skel.index("LeftFoot"), 1] == pytest.approx(0.08)
    assert rest[skel.index("LeftHand"), 0] > 0.6  # T-pose: arms out along ±X
    assert 1.55 < rest[skel.index("Head"), 1] < 1.65


def test_speed_is_a_preferred_walking_speed(gen: ModuleType, clip: Clip) -> None:
    travel = clip.root_translation[-1] - clip.root_translation[0]
    assert clip.fps == 60.0
    assert 1.2 <= travel[2] / clip.duration <= 1.4
    events = gen.gait_events(clip)
    assert events.step_length == pytest.approx((travel[2] / 2, travel[2] / 2), abs=1e-9)


def test_loop_is_exact(clip: Clip, world: tuple[Array, Array]) -> None:
    dots = np.abs(np.sum(clip.rotations[0] * clip.rotations[-1], axis=-1))
    assert dots.min() > 1.0 - 1e-12
    travel = clip.root_translation[-1] - clip.root_translation[0]
    assert abs(travel[0]) < 1e-12 and abs(travel[1]) < 1e-12
    # Every joint, feet included, comes back two steps further along +Z.
    pos = world[1]
    assert np.abs(pos[-1] - pos[0] - [0.0, 0.0, travel[2]]).max() < 1e-9
    step = _pos(clip, world, "RightFoot")[33, 2] - _pos(clip, world, "LeftFoot")[0, 2]
    assert travel[2] == pytest.approx(2 * step, abs=1e-9)


@pytest.mark.parametrize("side", ["Left", "Right"])
def test_planted_feet_do_not_move(gen: ModuleType, clip: Clip, world: tuple[Array, Array], side: str) -> None:
    heel_down, toe_down, heel = _contact(gen, clip, world, side)
    ankle, toe = _pos(clip, world, f"{side}Foot"), _pos(clip, world, f"{side}ToeBase")
    flat = _runs(heel_down & toe_down)
    assert sum(b - a for a, b in flat) >= 0.2 * clip.num_frames  # foot flat is most of stance
    for a, b in flat:
        assert np.abs(ankle[a:b] - ankle[a]).max() < 1e-4
        assert np.abs(toe[a:b] - toe[a]).max() < 1e-4
    # Heel rocker: the heel point pivots in place; toe rocker: the toe joint does.
    for mask, point in ((heel_down & ~toe_down, heel), (toe_down & ~heel_down, toe)):
        runs = [(a, b) for a, b in _runs(mask) if b - a >= 2]
        assert runs
        for a, b in runs:
            assert np.abs(point[a:b] - point[a]).max() < 1e-4
    stance = np.mean(heel_down | toe_down)
    assert 0.55 < stance < 0.65  # stance fraction ≈ 0.642 − 0.035·v


def test_feet_never_go_through_the_floor_and_clear_it_in_swing(gen: ModuleType, clip: Clip) -> None:
    fine = gen.author_walk(fps=600)
    rot, pos = fine.world()
    for side in ("Left", "Right"):
        j = fine.skeleton.index
        toe = fine.rotations[:, j(f"{side}ToeBase")]
        extension = -2.0 * np.arctan2(toe[:, 0], toe[:, 3])  # the toe bends about X only
        assert np.abs(toe[:, 1:3]).max() < 1e-12
        heights = np.stack(gen.sole_heights(gen.FootPose(pos[:, j(f"{side}Foot")], rot[:, j(f"{side}Foot")], extension)))
        assert heights.min() > -1e-9
        # From the first quarter of swing to heel strike the toes (ball, tip) clear the floor by 1–2 cm.
        airborne = _runs(heights.min(axis=0) > 1e-6)
        a, b = max(airborne, key=lambda r: r[1] - r[0])
        assert 0.35 < (b - a) / 660 < 0.45
        assert 0.01 <= heights[1:, a + (b - a) // 4 : b].min() <= 0.02


def test_heel_strike_is_dorsiflexed_and_toe_off_plantarflexed(gen: ModuleType, clip: Clip, world: tuple[Array, Array]) -> None:
    for side, ic in (("Left", 0), ("Right", 33)):
        heel_down, toe_down, _ = _contact(gen, clip, world, side)
        pitch = _foot_pitch(clip, world, side)
        # IC: the heel has just landed and the toe is higher than its rest height above the ankle.
        assert heel_down[ic] and not heel_down[(ic - 1) % 66] and not toe_down[ic]
        assert 15.0 <= pitch[ic] <= 20.0
        toe = _pos(clip, world, f"{side}ToeBase")[ic, 1] - _pos(clip, world, f"{side}Foot")[ic, 1]
        assert toe > gen.TOE_JOINT[1]
        # Toe-off: the last frame on the ground has the foot steeply plantarflexed, toe joint bent.
        on = heel_down | toe_down
        last = next(i for i in range(ic + 1, ic + clip.num_frames) if on[i % 66] and not on[(i + 1) % 66]) % 66
        assert -60.0 <= pitch[last] <= -40.0
        toe_bend = np.degrees(quat.angle(clip.rotations[last, clip.skeleton.index(f"{side}ToeBase")]))
        assert toe_bend > 30.0


def test_swing_knee_flexion_and_no_hyperextension(gen: ModuleType, clip: Clip, world: tuple[Array, Array]) -> None:
    """Swing flexion in the textbook range, never straighter than MIN_KNEE_FLEXION, and the pelvis
    fitted as high as that allows: some knee reaches it, to within 0.1 degrees at 600 fps (the
    straightest moment, just before heel strike, lasts less than a frame at 60 fps)."""
    fine = gen.author_walk(fps=600)
    fine_world = fine.world()
    straightest = []
    for side in ("Left", "Right"):
        heel_down, toe_down, _ = _contact(gen, clip, world, side)
        knee = _knee_flexion(clip, world, side)
        assert 50.0 <= knee[~(heel_down | toe_down)].max() <= 70.0
        assert knee.min() >= gen.MIN_KNEE_FLEXION - 1e-6
        straightest.append(_knee_flexion(fine, fine_world, side).min())
    assert gen.MIN_KNEE_FLEXION - 1e-6 <= min(straightest) < gen.MIN_KNEE_FLEXION + 0.1


def test_pelvis_bobs_with_nadir_after_contact_and_apex_after_feet_adjacent(gen: ModuleType, clip: Clip) -> None:
    y = clip.root_translation[:, 1]
    assert 0.02 <= y.max() - y.min() <= 0.05
    events = gen.gait_events(clip)
    for s in range(2):
        assert events.ic[s] < events.nadir[s] <= events.ic[s] + 0.1 * 66  # shortly after IC
        assert events.fa[s] < events.apex[s] <= events.fa[s] + 0.1 * 66  # shortly after feet adjacent
        assert events.ic[s] < events.ot[s] < events.fa[s] < events.oc[s]
        assert (events.ot[s] - events.ic[s]) / 66 == pytest.approx(0.1, abs=0.02)  # double support
    # Lateral sway toward the support foot: left (+X) while the left foot is flat.
    assert clip.root_translation[15, 0] > 0.015 and clip.root_translation[48, 0] < -0.015


def test_pelvis_yaw_brings_the_swing_hip_forward(clip: Clip, world: tuple[Array, Array]) -> None:
    lead = _pos(clip, world, "LeftUpLeg")[:, 2] - _pos(clip, world, "RightUpLeg")[:, 2]
    yaw = np.degrees(np.arcsin(np.clip(lead / 0.18, -1.0, 1.0)))
    assert 3.0 < yaw[0] < 5.0 and -5.0 < yaw[33] < -3.0  # the leg just swung forward leads
    # The thorax turns the other way, and the head keeps its world orientation.
    head = world[0][:, clip.skeleton.index("Head")]
    assert np.degrees(quat.angle(quat.mul(quat.inv(head[:1]), head))).max() < 1e-6


def test_arms_counter_swing_the_legs(clip: Clip, world: tuple[Array, Array]) -> None:
    hips = world[1][:, 0]
    for arm, leg in (("Left", "Right"), ("Right", "Left")):
        swing = _pos(clip, world, f"{arm}Hand")[:, 2] - _pos(clip, world, f"{arm}Arm")[:, 2]
        leg_forward = _pos(clip, world, f"{leg}Foot")[:, 2] - hips[:, 2]
        assert np.corrcoef(swing, leg_forward)[0, 1] > 0.8
        hand, top = _pos(clip, world, f"{arm}Hand"), _pos(clip, world, f"{arm}Arm")
        assert (hand[:, 1] < top[:, 1] - 0.35).all()  # the arms hang down
        shoulder = np.degrees(np.arcsin(np.clip(swing / np.linalg.norm(hand - top, axis=-1), -1, 1)))
        assert 15.0 < shoulder.max() < 45.0 and -35.0 < shoulder.min() < -5.0


def _roughness(clip: Clip) -> float:
    pos = clip.world()[1]
    return float(np.abs(np.diff(pos, 2, axis=0)).max() / np.abs(np.diff(pos, axis=0)).max())


def test_no_joint_velocity_discontinuity(gen: ModuleType, clip: Clip) -> None:
    # A velocity jump keeps max|Δ²|/max|Δ| fixed as the sampling gets finer; a C1 motion's ratio
    # shrinks with the time step. From 600 to 6000 fps (60 fps under-resolves the sharpest
    # accelerations, at push-off) it must shrink about tenfold.
    assert _roughness(clip) < 0.5
    fine, finer = gen.author_walk(fps=600), gen.author_walk(fps=6000)
    assert _roughness(finer) < 0.2 * _roughness(fine)
    # The same motion at every rate.
    assert np.abs(fine.world()[1][::10] - clip.world()[1]).max() < 1e-9


def test_roughness_detects_a_velocity_jump(gen: ModuleType) -> None:
    # The oracle above must be able to fail: a 0.5 m/s jump in the root's velocity keeps the ratio
    # high when refined.
    def kinked(c: Clip) -> Clip:
        t = c.times
        root = c.root_translation + np.stack((np.zeros_like(t), 0.25 * np.abs(t - 0.5), np.zeros_like(t)), -1)
        return Clip(c.skeleton, c.fps, c.rotations, root)

    assert _roughness(kinked(gen.author_walk(fps=6000))) > 0.2 * _roughness(kinked(gen.author_walk(fps=600)))


def test_fps_must_give_a_whole_number_of_frames_per_stride(gen: ModuleType) -> None:
    assert gen.author_walk(fps=30).num_frames == 34
    with pytest.raises(ValueError, match="whole number of frames"):
        gen.author_walk(fps=24)


def _packaged(name: str) -> Path:
    path = Path(str(resources.files("gaitwalk") / "data" / name))
    if not path.is_file():
        pytest.fail(f"package data {name} is missing: run examples/make_bundled_walk.py")
    return path


def test_packaged_bvh_equals_the_generator(clip: Clip, world: tuple[Array, Array]) -> None:
    from gaitwalk.io.bvh import read_bvh

    packaged = read_bvh(_packaged("walk.bvh")).clip
    assert packaged.skeleton.names == clip.skeleton.names
    assert np.array_equal(packaged.skeleton.parents, clip.skeleton.parents)
    assert np.abs(packaged.skeleton.rest_offsets - clip.skeleton.rest_offsets).max() < 1e-6
    assert packaged.fps == clip.fps and packaged.num_frames == clip.num_frames
    # Six printed decimals: 1e-6 m and 1e-6 degree per channel.
    dots = np.abs(np.sum(packaged.rotations * clip.rotations, axis=-1))
    assert np.degrees(2.0 * np.arccos(np.clip(dots, -1.0, 1.0))).max() < 1e-5
    assert np.abs(packaged.world()[1] - world[1]).max() < 1e-5


def test_packaged_glb_equals_the_generator(clip: Clip, world: tuple[Array, Array]) -> None:
    from gaitwalk.io.gltf import read_gltf

    packaged = read_gltf(_packaged("walk.glb"), fps=clip.fps).clip
    assert packaged.skeleton.names == clip.skeleton.names
    assert packaged.num_frames == clip.num_frames
    assert np.abs(packaged.world()[1] - world[1]).max() < 1e-5  # float32 storage


def test_from_axis_angle_broadcasts_one_axis_over_many_angles() -> None:
    # The walk keys every rotation as one axis with an angle per frame (a fixed quat.py bug).
    angles = np.linspace(-1.0, 1.0, 5)
    q = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), angles)
    assert q.shape == (5, 4)
    assert np.allclose(q, Rotation.from_rotvec(np.outer(angles, [1.0, 0.0, 0.0])).as_quat())
