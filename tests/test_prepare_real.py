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


@pytest.mark.xfail(
    strict=True,
    reason="issue 12: its left toe is pinned at 36.9 mm, the take's lowest at its keys 41.4 (lower between them, on slerped shins)",
)
def test_a_toe_that_lands_at_its_lowest_is_pinned_there() -> None:
    """RobotExpressive's right toe lands at the bottom of its contact and rises 7-8 mm as its heel
    comes down: it rests where it landed, and its pin stands there, as low as the take's toe gets
    in the contact (read at prepare's virtual toe), not at the contact's median 3.6 mm higher
    (the rule for a toe sinking through the floor mid-contact, CesiumMan's, which lands above its
    bottom). Pinned higher, the toe stood higher in every synthesized walk than in the take, so its
    swing top came out 3.7 mm lower above where it stands."""
    from gaitwalk.cli.check import end_sites
    from gaitwalk.gaitlib import quality as Q

    path = DATA / "gltf/RobotExpressive.glb"
    loaded = read_clip(path, animation="Walking")
    result = prepare(loaded.clip)
    canon = result.canonical
    take = Q._analyse(Q.reference_walk(loaded.clip, end_sites=end_sites(path), prepared=result).motion)
    for leg in range(2):
        pinned = canon.toe_position[canon.contacts[:, leg, 1], leg, 1]
        take_toe = take.feet[:, leg, 1, 1]
        lowest = float(np.min(take_toe))
        assert np.ptp(pinned) < 1e-9
        assert pinned[0] == pytest.approx(lowest, abs=0.5e-3), leg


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
