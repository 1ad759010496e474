"""Root motion where engines look for it: a joint above the pelvis carries the walk's travel and
heading, the pelvis moves relative to it, and every joint's world pose stays what it was."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from gaitwalk.api import load_source
from gaitwalk.cli.app import app
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.rootmotion import body_track, root_joint, with_root_motion
from gaitwalk.gaitlib.skeleton import Clip, Skeleton
from independent import world_positions
from test_bvh import bvhio_world_positions

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
runner = CliRunner()


def _rooted_clip(frames: int = 40) -> Clip:
    """A static helper root, a travelling, turning pelvis under it and a leg."""
    skel = Skeleton(
        ("Root", "Hips", "Thigh", "Shin"),
        np.array([-1, 0, 1, 2]),
        np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.1, -0.1, 0.0], [0.0, -0.45, 0.0]]),
        quat.identity((4,)),
    )
    t = np.linspace(0.0, 2.0, frames)
    rng = np.random.default_rng(3)
    rotations = quat.normalize(np.tile(quat.identity(), (frames, 4, 1)) + 0.2 * rng.normal(size=(frames, 4, 4)))
    rotations[:, 0] = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.3)  # a tilted static root
    translations = np.broadcast_to(skel.rest_offsets, (frames, 4, 3)).copy()
    translations[:, 1] = np.stack([np.sin(t), 0.9 + 0.02 * np.cos(6 * t), 1.3 * t], axis=1)
    return Clip(skel, 20.0, rotations, translations[:, 0], translations)


def test_the_root_carries_the_travel_and_no_joint_moves_in_the_world() -> None:
    clip = _rooted_clip()
    ground = np.stack([np.linspace(0, 2, clip.num_frames), np.linspace(0, 3, clip.num_frames)], axis=1)
    headings = np.linspace(0.0, 1.0, clip.num_frames)
    moved = with_root_motion(clip, 1, ground, headings)
    before_rot, before_pos = clip.world()
    rot, pos = moved.world()
    np.testing.assert_allclose(pos[:, 1:], before_pos[:, 1:], atol=1e-12)
    np.testing.assert_allclose(np.abs(np.sum(rot[:, 1:] * before_rot[:, 1:], axis=-1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(pos[:, 0, [0, 2]], ground, atol=1e-12)
    np.testing.assert_allclose(pos[:, 0, 1], before_pos[:, 0, 1], atol=1e-12)
    turn = quat.mul(rot[:, 0], quat.inv(before_rot[:, 0]))
    np.testing.assert_allclose(np.abs(np.sum(turn * quat.about_y(headings), axis=-1)), 1.0, atol=1e-12)
    # Below the root's children nothing local changes.
    np.testing.assert_allclose(moved.rotations[:, 2:], clip.rotations[:, 2:], atol=1e-15)


def test_a_skeleton_rooted_at_its_pelvis_has_no_root_to_move() -> None:
    clip = _rooted_clip()
    assert root_joint(clip.skeleton, 1) == 0 and root_joint(clip.skeleton, 0) is None
    assert with_root_motion(clip, 0, np.zeros((clip.num_frames, 2)), np.zeros(clip.num_frames)) is clip


def test_the_body_track_takes_the_sway_out_and_keeps_the_body_s_offset_and_turn() -> None:
    """Analytic: a pelvis swaying about a straight ideal with the stride's period, a slow offset
    from it (a start trailing the path), and a pelvis axis that is not +Z (facing), its yaw ramping
    (a turn on the spot) with a swivel of the stride's period: the track is the ideal plus the
    offset, the heading the ramp, the sway and the swivel gone."""
    fps, stride = 30.0, 31 / 30.0  # an odd window of frames is a whole stride; the walk ends on 5 strides
    t = np.arange(156) / fps
    ideal = np.column_stack((0.2 * t, 1.3 * t))
    offset = np.column_stack((0.05 * t, -0.1 * t))
    sway = 0.03 * np.sin(2 * np.pi * t / stride)
    positions = np.column_stack((ideal[:, 0] + offset[:, 0] + sway, 0.9 + 0.0 * t, ideal[:, 1] + offset[:, 1]))
    yaw = 0.4 * t + 0.1 * np.sin(2 * np.pi * t / stride)
    facing = np.array([1.0, 0.0, 0.0])  # the pelvis's own +X points along the walk
    rotations = quat.mul(quat.about_y(yaw - np.pi / 2), quat.identity((len(t),)))
    ground, headings = body_track(ideal, positions, rotations, facing, round(stride * fps))
    np.testing.assert_allclose(ground, ideal + offset, atol=1e-9)
    np.testing.assert_allclose(headings, 0.4 * t, atol=1e-9)


def test_a_still_body_s_track_is_still() -> None:
    ideal = np.zeros((50, 2))
    positions = np.tile([0.1, 0.9, -0.2], (50, 1))
    ground, headings = body_track(ideal, positions, quat.identity((50,)), np.array([0.0, 0.0, 1.0]), 31)
    np.testing.assert_allclose(ground, np.tile([0.1, -0.2], (50, 1)), atol=1e-12)
    np.testing.assert_allclose(headings, 0.0, atol=1e-12)


def _bandai_corner(out: Path) -> list[str]:
    """synth's arguments for Bandai normal walking the corner path into ``out``."""
    clip = str(DATA / "bvh/bandai1_walk_normal_001.bvh")
    return ["synth", "--clip", clip, "-o", str(out), "--trajectory", "configs/trajectories/corner.yaml"]


@pytest.mark.skipif(not (DATA / "bvh").exists(), reason="needs ../shared/data")
@pytest.mark.parametrize("mode", ["root", "pelvis", "in-place"])
def test_bandai_root_joint_walks_with_the_character(tmp_path: Path, mode: str) -> None:
    """Bandai's joint_Root, read back by bvhio from the written BVH: it walks the path under the
    hips (root), stays where the take had it (pelvis), or stays at the origin (in place)."""
    out = tmp_path / "walk.bvh"
    args = [*_bandai_corner(out), "--no-start-standing", "--no-stop"]
    args += ["--in-place"] if mode == "in-place" else ["--root-motion", mode]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    names, pos = bvhio_world_positions(out, _frame_range(out))
    root, hips = pos[:, names.index("joint_Root")], pos[:, names.index("Hips")]
    apart = np.linalg.norm((hips - root)[:, [0, 2]], axis=1)
    if mode == "root":
        assert np.all(apart < 0.15), f"hips up to {apart.max():.3f} m from the root on the ground"
        assert np.linalg.norm(root[-1, [0, 2]] - root[0, [0, 2]]) > 3.0
        assert np.ptp(root[:, 1]) < 1e-6  # on the ground, at its own height
    else:
        assert np.ptp(root[:, [0, 2]], axis=0).max() < 1e-6
        if mode == "pelvis":
            assert apart.max() > 3.0  # the long spike from the origin to the walking hips


@pytest.mark.skipif(not (DATA / "bvh").exists(), reason="needs ../shared/data")
def test_bandai_root_joint_stays_under_the_hips_through_a_start_and_a_stop(tmp_path: Path) -> None:
    """As above, from standing and stopping to standing (synth's default): the root stays within
    15 cm of the hips on the ground."""
    out = tmp_path / "walk.bvh"
    result = runner.invoke(app, _bandai_corner(out))
    assert result.exit_code == 0, result.output
    names, pos = bvhio_world_positions(out, _frame_range(out))
    apart = np.linalg.norm((pos[:, names.index("Hips")] - pos[:, names.index("joint_Root")])[:, [0, 2]], axis=1)
    assert np.all(apart < 0.15), f"hips up to {apart.max():.3f} m from the root on the ground"


# Stand, walk 3 m, stand and turn round on the spot, walk back, stand.
THERE_AND_BACK = """format: gaitwalk-trajectory
version: 1
start: [0, 0]
segments:
  - stand: 1
  - straight: {length: 3, speed: 1.3}
  - stand: 3
  - waypoints: {points: [[0, 0]], speed: 1.3}
  - stand: 3
"""
ROOTED_CLIPS = [
    *(f"bvh/{p.name}" for p in sorted((DATA / "bvh").glob("bandai*.bvh"))),
    "gltf/bandai1_walk_normal_001_blender_skeleton_only.glb",
    "gltf/RobotExpressive.glb:Walking",
]
ROOTED_KNOWN = {
    "gltf/RobotExpressive.glb:Walking": "the pelvis up to 0.25 m from the root on the ground (at 1.3 m/s, inside its range; issue 12)"
}


@pytest.mark.skipif(not DATA.exists(), reason="needs ../shared/data")
@pytest.mark.parametrize("spec", ROOTED_CLIPS)
def test_the_root_goes_with_the_body_through_starts_stops_and_a_turn_on_the_spot(
    tmp_path: Path, spec: str, request: pytest.FixtureRequest
) -> None:
    """Every shared clip with a root above its pelvis, walked from standing, stopping, turning
    round on the spot, walking back and stopping (synth's default), read back by the independent
    reader: the root stays within 15 cm of the pelvis on the ground, on the ground at its height,
    and still where the body stands at the end."""
    if spec in ROOTED_KNOWN:
        request.applymarker(pytest.mark.xfail(strict=True, reason=ROOTED_KNOWN[spec]))
    rel, _, animation = spec.partition(":")
    trajectory = tmp_path / "there_and_back.yaml"
    trajectory.write_text(THERE_AND_BACK)
    out = tmp_path / ("walk.bvh" if rel.endswith(".bvh") else "walk.glb")
    args = ["synth", "--clip", str(DATA / rel), "-o", str(out), "--trajectory", str(trajectory)]
    result = runner.invoke(app, args + (["--anim", animation] if animation else []))
    assert result.exit_code == 0, result.output
    world = world_positions(out)
    source = load_source(DATA / rel, animation or None)
    skeleton = source.canonical.clip.skeleton
    pelvis = skeleton.names[source.canonical.pelvis]
    root_index = root_joint(skeleton, source.canonical.pelvis)
    assert root_index is not None
    root, hips = world.of([skeleton.names[root_index], pelvis]).transpose(1, 0, 2)
    # A glTF character is written in its file's units: the 3 m the walk goes out by give them.
    metres = 3.0 / np.linalg.norm(hips[:, [0, 2]] - hips[0, [0, 2]], axis=1).max()
    root, hips = root * metres, hips * metres
    apart = np.linalg.norm((hips - root)[:, [0, 2]], axis=1)
    assert apart.max() < 0.15, f"{spec}: the pelvis up to {apart.max():.3f} m from the root on the ground"
    assert np.ptp(root[:, 1]) < 1e-6
    standing = world.times >= world.times[-1] - 0.5  # the last half second of the stand at the end
    assert np.ptp(root[standing], axis=0).max() < 1e-4, f"{spec}: the root moves standing"


def _frame_range(path: Path) -> range:
    frames = int(next(line.split()[-1] for line in path.read_text().splitlines() if line.startswith("Frames:")))
    return range(0, frames, 3)
