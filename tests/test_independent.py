"""The independent readers (tests/independent.py) against our readers' FK: agreeing to 1e-6 m on
every shared clip and the bundled walk proves both, since they share no code. Analytic cases pin
what both could get wrong together (sub-frame times, CUBICSPLINE, STEP, scene-root transforms)."""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import independent as I
from gaitwalk.api import bundled_clip_path
from gaitwalk.io.bvh import read_bvh
from gaitwalk.io.gltf import read_gltf

TOLERANCE_M = 1e-6
CMU_UNIT = 0.0254 / 0.45
# Metres per file unit (shared/data/README.md; the glTF files by the size of their characters).
BVH_UNITS = {
    "bandai1_walk_musical_001.bvh": 0.01,
    "bandai1_walk_normal_001.bvh": 0.01,
    "bandai1_walk_sad_001.bvh": 0.01,
    "bandai1_walk_tired_001.bvh": 0.01,
    "bandai2_walk_active_001.bvh": 0.01,
    "bandai2_walk_masculine_001.bvh": 0.01,
    "cmu_131_01_start_walk_stop_maxfriendly.bvh": CMU_UNIT,
}
GLTF_FILES = {
    "CesiumMan.glb": (None, 1.0),
    "RobotExpressive.glb": ("Walking", 1.0),
    "bandai1_walk_normal_001_blender_skeleton_only.glb": (None, 0.01),
}


def _assert_bvh_agrees(path: Path, unit: float) -> None:
    bvh = read_bvh(path)
    clip = bvh.clip
    oracle = I.bvh_world_positions(path)
    assert oracle.positions.shape[0] == clip.num_frames
    # Our reader snaps a written frame time (0.0333333) to its whole rate; the oracle keeps it.
    np.testing.assert_allclose(oracle.times, clip.times, rtol=1e-5, atol=1e-12)
    rot, pos = clip.world()
    error = np.linalg.norm(oracle.of(list(clip.skeleton.names)) - pos, axis=-1).max() * unit
    assert error < TOLERANCE_M, f"{path.name}: joints differ by {error:.3g} m"
    # End Sites: our reader keeps them as (parent, offset in the parent's frame).
    assert len(bvh.end_sites) == sum(n.endswith(" End Site") for n in oracle.names)
    for parent, offset in bvh.end_sites:
        ours = pos[:, parent] + Rotation.from_quat(rot[:, parent]).apply(np.array(offset))
        theirs = oracle.positions[:, oracle.index(f"{clip.skeleton.names[parent]} End Site")]
        assert np.linalg.norm(ours - theirs, axis=-1).max() * unit < TOLERANCE_M


@pytest.mark.parametrize("name", sorted(BVH_UNITS))
def test_bvh_oracle_agrees_with_our_fk_on_shared_clips(shared_data: Path, name: str) -> None:
    _assert_bvh_agrees(shared_data / "bvh" / name, BVH_UNITS[name])


def test_bvh_oracle_agrees_with_our_fk_on_the_bundled_walk() -> None:
    _assert_bvh_agrees(bundled_clip_path(), 1.0)


def test_bvh_oracle_is_bvhio_own_reading(shared_data: Path) -> None:
    """The float64 composition here is what bvhio's own (float32) hierarchy computes."""
    bvhio = pytest.importorskip("bvhio")
    path = shared_data / "bvh" / "bandai1_walk_normal_001.bvh"
    root = bvhio.readAsHierarchy(str(path))
    layout = root.layout()
    oracle = I.bvh_world_positions(path)
    for frame in (0, 77, 194):
        root.loadPose(frame)
        theirs = np.array([list(joint.PositionWorld) for joint, _, _ in layout])
        ours = oracle.of([joint.Name for joint, _, _ in layout])[frame]
        # float32 of positions up to 4 m in centimetres: a few µm.
        assert np.abs(theirs - ours).max() * 0.01 < 1e-5


def test_bvh_oracle_between_frames_slerps_local_rotations(tmp_path: Path) -> None:
    path = tmp_path / "arm.bvh"
    path.write_text(
        "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
        "  JOINT Arm\n  {\n    OFFSET 0 1 0\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
        "    End Site\n    {\n      OFFSET 2 0 0\n    }\n  }\n}\n"
        "MOTION\nFrames: 2\nFrame Time: 0.5\n0 5 0 0 0 0 0 0 0\n4 5 0 0 0 0 90 0 0\n"
    )
    at = I.bvh_world_positions(path, np.array([0.25, 1.0]))  # half-way, and past the end (held)
    tip = at.positions[:, at.index("Arm End Site")]
    # Half-way: the root at x = 2, the arm turned 45 degrees about Z: its tip 2 m along (cos 45, sin 45).
    np.testing.assert_allclose(tip[0], [2 + 2 * np.cos(np.pi / 4), 6 + 2 * np.sin(np.pi / 4), 0], atol=1e-12)
    np.testing.assert_allclose(tip[1], [4, 8, 0], atol=1e-12)


@pytest.mark.parametrize("name", sorted(GLTF_FILES))
def test_gltf_oracle_agrees_with_our_fk_on_shared_clips(shared_data: Path, name: str) -> None:
    animation, unit = GLTF_FILES[name]
    path = shared_data / "gltf" / name
    _assert_gltf_agrees(path, animation, unit)


def test_gltf_oracle_agrees_with_our_fk_on_the_bundled_walk() -> None:
    _assert_gltf_agrees(bundled_clip_path().with_suffix(".glb"), None, 1.0)


def _assert_gltf_agrees(path: Path, animation: str | None, unit: float) -> None:
    asset = read_gltf(path, animation=animation, fps=30.0)
    times = I.gltf_animation_times(path, animation, 30.0)
    assert len(times) == asset.clip.num_frames
    oracle = I.gltf_world_positions(path, times, animation)
    error = np.linalg.norm(oracle.of_nodes(asset.joint_nodes) - asset.clip.world()[1], axis=-1).max() * unit
    assert error < TOLERANCE_M, f"{path.name}: joints differ by {error:.3g} m"


def _authored_gltf(folder: Path) -> Path:
    """A root node turning Z up into Y up at 1/100 scale, over a joint whose translation is a
    CUBICSPLINE and a child whose rotation is STEP."""
    times = [0.0, 2.0]
    # CUBICSPLINE: (in-tangent, value, out-tangent) per key; tangents per second.
    spline = [[0, 0, 0], [0, 0, 0], [30, 0, 0], [0, 0, 0], [100, 0, 0], [0, 0, 0]]
    step = [[0, 0, 0, 1], [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)]]
    data = struct.pack("<2f", *times) + struct.pack("<18f", *np.ravel(spline)) + struct.pack("<8f", *np.ravel(step))
    views = [(0, 8), (8, 72), (80, 32)]
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            {"name": "Z_UP", "children": [1], "rotation": [-np.sin(np.pi / 4), 0, 0, np.cos(np.pi / 4)], "scale": [0.01, 0.01, 0.01]},
            {"name": "Hips", "children": [2]},
            {"name": "Arm", "children": [3], "translation": [0, 0, 10]},
            {"name": "Hand", "translation": [10, 0, 0]},
        ],
        "skins": [{"joints": [1, 2, 3]}],
        "buffers": [{"byteLength": len(data), "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": o, "byteLength": n} for o, n in views],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [2.0]},
            {"bufferView": 1, "componentType": 5126, "count": 6, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 2, "type": "VEC4"},
        ],
        "animations": [
            {
                "name": "Move",
                "samplers": [
                    {"input": 0, "output": 1, "interpolation": "CUBICSPLINE"},
                    {"input": 0, "output": 2, "interpolation": "STEP"},
                ],
                "channels": [
                    {"sampler": 0, "target": {"node": 1, "path": "translation"}},
                    {"sampler": 1, "target": {"node": 2, "path": "rotation"}},
                ],
            }
        ],
    }
    path = folder / "authored.gltf"
    path.write_text(json.dumps(doc))
    return path


def test_gltf_oracle_cubicspline_step_and_scene_root(tmp_path: Path) -> None:
    path = _authored_gltf(tmp_path)
    times = np.array([0.0, 1.0, 1.999, 2.0])
    oracle = I.gltf_world_positions(path, times)
    # Hermite from 0 (out-tangent 30/s) to 100 (in-tangent 0) over 2 s, at s = 1/2:
    # 0.5 * 0 + 0.125 * 2 * 30 + 0.5 * 100 - 0.125 * 2 * 0 = 57.5 (file units along file X).
    hips_x = 0.5 * 0 + 0.125 * 2 * 30 + 0.5 * 100
    hips = oracle.positions[:, oracle.index("Hips")]
    np.testing.assert_allclose(hips[1], [0.01 * hips_x, 0, 0], atol=1e-12)
    # Z up turned to Y up: the arm's file +Z offset of 10 is 0.1 up.
    hand = oracle.positions[:, oracle.index("Hand")]
    np.testing.assert_allclose(hand[0], [0.1, 0.1, 0.0], atol=1e-12)  # STEP: the first key until t = 2
    np.testing.assert_allclose(hand[2] - hips[2], [0.1, 0.1, 0.0], atol=1e-12)
    np.testing.assert_allclose(hand[3] - hips[3], [0.0, 0.1, -0.1], atol=1e-12)  # 90 degrees about file Z: +X to +Y (file), -Z (ours)
    asset = read_gltf(path, fps=30.0)
    grid = I.gltf_animation_times(path, None, 30.0)
    error = np.linalg.norm(I.gltf_world_positions(path, grid).of_nodes(asset.joint_nodes) - asset.clip.world()[1], axis=-1).max()
    assert error < TOLERANCE_M


def test_gltf_oracle_looping_runs_from_the_last_key_back_to_the_first(tmp_path: Path) -> None:
    """A take keyed 0.5, 1.0, 1.5 s (a joint at x = 0, 10, 20) looping every 1.5 s: between its last
    key and its first one period on (1.5 to 2.0 s) the joint runs back from 20 to 0, as the take
    tiled does; without a period it holds its last key."""
    data = struct.pack("<3f", 0.5, 1.0, 1.5) + struct.pack("<9f", 0, 0, 0, 10, 0, 0, 20, 0, 0)
    doc = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "Hips"}],
        "buffers": [{"byteLength": len(data), "uri": "data:application/octet-stream;base64," + base64.b64encode(data).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 12}, {"buffer": 0, "byteOffset": 12, "byteLength": 36}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 3, "type": "SCALAR", "min": [0.5], "max": [1.5]},
            {"bufferView": 1, "componentType": 5126, "count": 3, "type": "VEC3"},
        ],
        "animations": [
            {
                "samplers": [{"input": 0, "output": 1, "interpolation": "LINEAR"}],
                "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}],
            }
        ],
    }
    path = tmp_path / "loop.gltf"
    path.write_text(json.dumps(doc))
    times = np.array([0.75, 1.75, 2.0, 2.25, 3.25])
    looped = I.gltf_world_positions(path, times, period=1.5).positions[:, 0, 0]
    np.testing.assert_allclose(looped, [5.0, 10.0, 0.0, 5.0, 10.0], atol=1e-6)
    held = I.gltf_world_positions(path, times).positions[:, 0, 0]
    np.testing.assert_allclose(held, [5.0, 20.0, 20.0, 20.0, 20.0], atol=1e-6)
    # Its last key is not its first: it loops over its keyed span and one key interval more.
    assert not I.gltf_keys_close_the_loop(path, None)
    assert I.gltf_loop_period(path, None) == pytest.approx(1.5)
    # Keyed back to 0 at 1.5 s instead, its last key repeats its first: it loops over its keyed span.
    closed = data[:-12] + struct.pack("<3f", 0, 0, 0)
    path.write_text(json.dumps(doc).replace(base64.b64encode(data).decode(), base64.b64encode(closed).decode()))
    assert I.gltf_keys_close_the_loop(path, None)
    assert I.gltf_loop_period(path, None) == pytest.approx(1.0)


def test_bvh_oracle_loop_period_drops_a_last_frame_that_repeats_the_first() -> None:
    """The bundled walk's 67 frames at 60 fps end on its first pose, its root moved on: a loop of
    66 frames, 1.1 s (prepare's loop_period, read off its poses, says as much)."""
    assert I.bvh_loop_period(bundled_clip_path()) == pytest.approx(66 / 60, abs=1e-9)
