"""``prepare`` on the real third-party clips in ../shared/data (skipped when the folder is absent).

The oracles are the clips themselves and their README: the units and axes it states, travel
measured from the take's own pelvis, and step length = speed × step duration.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitwalk.gaitlib.prep import prepare
from gaitwalk.io.clips import read_clip
from prepare_clips import DATA, SHARED_CLIPS, check_canonical

pytestmark = pytest.mark.skipif(not DATA.exists(), reason="../shared/data not present")

# file, unit, in place, leg names (thigh of the left leg), pelvis
CLIPS = [
    ("bvh/cmu_131_01_start_walk_stop_maxfriendly.bvh", "cmu", False, "LeftHip", "Hips"),
    ("bvh/bandai1_walk_normal_001.bvh", "cm", False, "UpperLeg_L", "Hips"),
    ("bvh/bandai1_walk_tired_001.bvh", "cm", False, "UpperLeg_L", "Hips"),
    ("gltf/CesiumMan.glb", "m", True, "leg_joint_L_1", "Skeleton_torso_joint_1"),
    ("gltf/bandai1_walk_normal_001_blender_skeleton_only.glb", "cm", False, "UpperLeg_L", "Hips"),
]


@pytest.fixture(scope="module", params=CLIPS, ids=[Path(c[0]).stem for c in CLIPS])
def prepared(request):
    name, unit, in_place, thigh, pelvis = request.param
    loaded = read_clip(DATA / name)
    return loaded, prepare(loaded.clip), (unit, in_place, thigh, pelvis)


def test_real_clip_prepares_to_a_valid_canonical_clip(prepared) -> None:
    _, result, _ = prepared
    check_canonical(result.canonical)


def test_real_clip_report_is_plausible(prepared) -> None:
    loaded, result, (unit, in_place, thigh, pelvis) = prepared
    r = result.report
    assert r.up_axis == "+Y" and r.unit == unit and r.in_place == in_place
    assert r.joints["left"]["thigh"] == thigh and r.joints["pelvis"] == pelvis
    assert 0.5 < r.speed < 1.8
    assert 50 < r.cadence < 130  # CesiumMan's cycle is a slow 60 steps/min
    assert 0.02 < min(r.double_support) and max(r.double_support) < 0.35
    # Each step's length against its duration at the mean speed (CMU's stylised steps differ by 15%).
    for length, duration in zip(r.step_lengths, r.step_durations, strict=True):
        assert length == pytest.approx(r.speed * duration, rel=0.2)
    if not in_place:
        # Against the take itself: the pelvis's own travel over the chosen window, in metres.
        pos = loaded.clip.world()[1][:, loaded.clip.skeleton.index(pelvis)]
        a, b = r.window_frames
        travel = np.linalg.norm((pos[b] - pos[a])[[0, 2]]) * r.scale
        assert r.stride_length == pytest.approx(travel, rel=0.02)


def test_cmu_window_is_inside_the_walk() -> None:
    """CMU 131_01 stands, steps about oddly, walks from about 4.2 s to 6 s, then stands: find the walk."""
    r = prepare(read_clip(DATA / "bvh/cmu_131_01_start_walk_stop_maxfriendly.bvh").clip).report
    assert 4.0 < r.window_seconds[0] and r.window_seconds[1] < 6.5
    assert r.direction[2] > 0.95  # walks +Z in the file


def test_robot_ik_rig_prepares_with_virtual_feet() -> None:
    """RobotExpressive's feet hang off the root (an IK rig) and have no toe joints: the legs get
    virtual ankles and toes, the original feet follow the virtual ankles exactly, and the cartoon
    walk in place (a bouncy cycle: both feet leave the floor between steps) gets its travel back."""
    from gaitwalk.gaitlib.canonical import to_character

    loaded = read_clip(DATA / "gltf/RobotExpressive.glb", animation="Walking")
    result = prepare(loaded.clip)
    canon, r = result.canonical, result.report
    check_canonical(canon)
    assert r.method.startswith("names (IK-style") and r.in_place
    names = canon.clip.skeleton.names
    assert {names[int(d)] for _, d in canon.virtual if d >= 0} == {"Foot.L", "Foot.R"}
    pos = canon.world[1]
    for v, d in canon.virtual[canon.virtual[:, 1] >= 0]:
        np.testing.assert_allclose(pos[:, d], pos[:, v], atol=1e-9)
    character = to_character(canon.clip, canon.virtual)
    assert character.skeleton.names == loaded.clip.skeleton.names
    # Against the take: the cycle's own duration, two steps of about equal length.
    assert canon.duration == pytest.approx(29 / 30, abs=1.5 / 30)
    assert r.step_lengths[0] == pytest.approx(r.step_lengths[1], rel=0.1)
    assert 0.02 < min(r.double_support) and max(r.double_support) < 0.35


def test_contacts_are_one_interval_per_joint_and_stance(prepared) -> None:
    """Each planted ankle and toe is one interval over the loop (a stance across the seam, like CMU's
    right foot, is not split by a small lift)."""
    from gaitwalk.gaitlib.prep.canonicalize import cyclic_runs

    canon = prepared[1].canonical
    for k in range(2):
        for c in range(2):
            assert len(cyclic_runs(canon.contacts[:-1, k, c])) == 1


def test_bandai_gltf_agrees_with_its_bvh() -> None:
    """The Blender-exported glb is the same take as the BVH: the same axes, unit and gait."""
    a = prepare(read_clip(DATA / "bvh/bandai1_walk_normal_001.bvh").clip).report
    b = prepare(read_clip(DATA / "gltf/bandai1_walk_normal_001_blender_skeleton_only.glb").clip).report
    assert (a.up_axis, a.unit) == (b.up_axis, b.unit)
    assert b.speed == pytest.approx(a.speed, rel=0.05)
    assert b.cadence == pytest.approx(a.cadence, rel=0.08)


def test_a_toe_that_lands_at_its_lowest_is_pinned_there() -> None:
    """RobotExpressive's toes land at the bottom of their contacts and rise as the heel comes down:
    each rests where it landed, and its pin stands there, as low as the take's toe gets in the
    contact, not at the contact's median (the rule for a toe sinking through the floor
    mid-contact, CesiumMan's, which lands above its bottom): 36.94 mm and 4.54 mm, against medians
    of 37.90 and 5.21. Pinned higher, the toe stood higher in every synthesized walk than in the
    take, so its swing top came out lower above where it stands. The take is read by
    tests/independent.py where the canonical frames are (its window's start and then every
    duration / (frames - 1): the loop, 23/24 s, is no whole number of its 24 fps keys' frames at
    the canonical's 30.26 fps, so the keys alone miss the toe's lowest, 41.4 mm at them for the
    first toe), the loop wrapped on its period, its virtual toe composed from the take's knee and
    foot as prepare places it (the shin's length to the virtual ankle, the toe's offset in the
    foot's frame). Between the canonical frames, within a contact, the take's toe goes lower
    still (36.77 and 3.53 mm, read 400 times over each): no frame of the canonical clip is
    there."""
    from scipy.spatial.transform import Rotation

    import independent as I

    path, animation = DATA / "gltf/RobotExpressive.glb", "Walking"
    loaded = read_clip(path, animation=animation)
    result = prepare(loaded.clip)
    canon = result.canonical
    skeleton = canon.clip.skeleton
    frames = canon.clip.num_frames
    times = result.report.window_seconds[0] + np.arange(frames) * canon.duration / (frames - 1)
    first = float(I.gltf_animation_times(path, animation, 30.0)[0])
    world = I.gltf_world_matrices(path, first + times, animation, period=I.gltf_loop_period(path, animation))
    nodes = dict(zip(loaded.clip.skeleton.names, loaded.asset.joint_nodes, strict=True))  # type: ignore[union-attr]
    up = Rotation.from_quat(result.placement.rotation).as_matrix()

    def at(name: str) -> tuple[np.ndarray, np.ndarray]:
        """A joint's placed positions (T, 3) and world rotations (T, 3, 3, scale divided out)."""
        m = world[nodes[name]]
        turn = up @ m[:, :3, :3]
        turn /= np.linalg.norm(turn, axis=1, keepdims=True)
        return result.placement.scale * m[:, :3, 3] @ up.T + result.placement.translation, turn

    drives = dict(canon.virtual.tolist())
    for leg in range(2):
        _, knee, ankle, toe = (int(j) for j in canon.legs[leg])
        knee_at = at(skeleton.names[knee])[0]
        foot_at, foot_turn = at(skeleton.names[drives[ankle]])
        shin = (foot_at - knee_at) / np.linalg.norm(foot_at - knee_at, axis=1, keepdims=True)
        take_toe = knee_at + np.linalg.norm(skeleton.rest_offsets[ankle]) * shin + foot_turn @ skeleton.rest_offsets[toe]
        contact = canon.contacts[:, leg, 1]
        pinned = canon.toe_position[contact, leg, 1]
        lowest = float(np.min(take_toe[contact, 1]))
        assert np.ptp(pinned) < 1e-9
        assert pinned[0] == pytest.approx(lowest, abs=0.5e-3), leg
        assert np.median(take_toe[contact, 1]) - lowest > 0.5e-3, leg  # (the median is no pin for these toes)


@pytest.mark.parametrize("spec", SHARED_CLIPS)
def test_the_seam_floor_drift_is_the_feet_moving_on_the_floor(spec: str) -> None:
    """The floor drift prepare reports for each loop closure it tried (the figure that chooses
    between a cross-fade and keeping a stance across the seam) is how far a foot joint moves along
    the floor unpinned. Every shared clip's cleaned loop holds its feet, so it is under a mm. An
    ankle levelled where only its toe is pinned (a rising heel's height) read a landing heel
    passing through that height as a slide: bandai1 tired 72.9 mm, bandai2 masculine 46.2, cmu
    35.3 and 44.4."""
    rel, _, animation = spec.partition(":")
    report = prepare(read_clip(DATA / rel, animation=animation or None).clip).report
    assert max(report.seam_floor_drift_mm) <= 1.0, f"{spec}: {report.seam_floor_drift_mm} mm"
