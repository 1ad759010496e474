"""BVH reader and writer, checked against analytic rotations, scipy and the independent bvhio reader."""

from __future__ import annotations

import itertools
import os
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitwalk.gaitlib.skeleton import Clip, Skeleton
from gaitwalk.io.bvh import BvhFile, format_bvh, parse_bvh, read_bvh, write_bvh
from gaitwalk.io.errors import InputError
from prepare_clips import DATA

REAL_FILES = ["cmu_131_01_start_walk_stop_maxfriendly.bvh", "bandai1_walk_normal_001.bvh", "bandai1_walk_tired_001.bvh"]
ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]


def elementary(axis: str, degrees: float) -> np.ndarray:
    """Rotation matrix about one coordinate axis, written out by hand (the analytic oracle)."""
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    return {
        "X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
        "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
        "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]),
    }[axis]


def angle_between(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Rotation angle (radians) between xyzw quaternions, sign-insensitive.

    The atan2 form stays accurate for tiny angles, where arccos of the dot product does not.
    """
    q2 = np.where(np.sum(q1 * q2, axis=-1, keepdims=True) < 0, -q2, q2)
    return 2.0 * np.arctan2(np.linalg.norm(q1 - q2, axis=-1), np.linalg.norm(q1 + q2, axis=-1))


def world_positions(bvh: BvhFile) -> np.ndarray:
    return bvh.clip.world()[1]


# A small file in the common layout: root with 6 channels, a chain with ZXY rotations, End Sites.
SIMPLE = """HIERARCHY
ROOT Hips
{
  OFFSET 1 2 3
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
  JOINT Leg
  {
    OFFSET 4 -8 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -9 1
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.04
10 20 30 0 0 0 90 0 0 0 0 0
11 21 31 0 0 90 0 0 0 0 90 0
"""


def test_simple_file_maps_onto_the_data_model() -> None:
    bvh = parse_bvh(SIMPLE)
    clip = bvh.clip
    sk = clip.skeleton
    assert sk.names == ("Hips", "Spine", "Leg")
    assert sk.parents.tolist() == [-1, 0, 0]
    np.testing.assert_array_equal(sk.rest_offsets, [[1, 2, 3], [0, 10, 0], [4, -8, 0]])
    np.testing.assert_array_equal(sk.rest_rotations, np.tile([0, 0, 0, 1], (3, 1)))
    assert clip.fps == 25.0 and clip.num_frames == 2
    np.testing.assert_array_equal(clip.root_translation, [[10, 20, 30], [11, 21, 31]])
    assert clip.joint_translations is None
    assert bvh.channels[0] == ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
    assert bvh.channels[1] == bvh.channels[2] == ("Zrotation", "Xrotation", "Yrotation")
    assert [p for p, _ in bvh.end_sites] == [1, 2]
    np.testing.assert_array_equal(bvh.end_sites[1][1], [0, -9, 1])
    # Frame 0: Spine rotated 90° about its Z; frame 1: Hips 90° about Y, Leg 90° about X. Checked
    # by hand: the Leg sits at root + Ry(90)·(4, -8, 0) = (11, 21, 31) + (0, -8, -4).
    pos = world_positions(bvh)
    np.testing.assert_allclose(pos[0, 1], [10, 30, 30], atol=1e-12)
    np.testing.assert_allclose(pos[1, 2], [11, 13, 27], atol=1e-12)


@pytest.mark.parametrize("order", ORDERS)
def test_euler_channels_decode_in_their_written_order(order: str) -> None:
    rng = np.random.default_rng(ORDERS.index(order))
    angles = rng.uniform(-180, 180, size=(5, 3))
    names = " ".join(f"{a}rotation" for a in order)
    rows = "\n".join(" ".join(f"{v:.6f}" for v in row) for row in angles)
    text = f"HIERARCHY\nROOT J\n{{\nOFFSET 0 0 0\nCHANNELS 3 {names}\n}}\nMOTION\nFrames: 5\nFrame Time: 0.1\n{rows}\n"
    q = parse_bvh(text).clip.rotations[:, 0]
    angles = np.round(angles, 6)
    for f in range(5):
        # Channels in file order compose left to right: R = R_first · R_second · R_third.
        expected = elementary(order[0], angles[f, 0]) @ elementary(order[1], angles[f, 1]) @ elementary(order[2], angles[f, 2])
        np.testing.assert_allclose(Rotation.from_quat(q[f]).as_matrix(), expected, atol=1e-12)
    assert np.all(angle_between(q, Rotation.from_euler(order, angles, degrees=True).as_quat()) < 1e-9)


def test_per_joint_rotation_orders_in_one_file() -> None:
    text = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation
\tJOINT LeftHip
\t{
\t\tOFFSET 1 -1 0
\t\tCHANNELS 3 Zrotation Yrotation Xrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -5 0
\t\t}
\t}
\tJOINT LeftArm
\t{
\t\tOFFSET 1 5 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 5 0 0
\t\t}
\t}
}
MOTION
Frames: 1
Frame Time: .0083333
0 0 0 10 20 30 40 50 60 70 80 90
"""
    bvh = parse_bvh(text)
    q = bvh.clip.rotations[0]
    oracle = {
        0: elementary("Z", 10) @ elementary("Y", 20) @ elementary("X", 30),
        1: elementary("Z", 40) @ elementary("Y", 50) @ elementary("X", 60),
        2: elementary("Z", 70) @ elementary("X", 80) @ elementary("Y", 90),
    }
    for j, m in oracle.items():
        np.testing.assert_allclose(Rotation.from_quat(q[j]).as_matrix(), m, atol=1e-12)
    assert bvh.clip.fps == 120.0


def test_names_with_colons_and_spaces_tabs_crlf_and_short_frame_time() -> None:
    text = (
        "HIERARCHY\r\nROOT mixamorig:Hips\r\n{\r\n\tOFFSET\t0\t90.5\t0\r\n"
        "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\r\n"
        "\tJOINT   mixamorig:Left Leg  \r\n\t{\r\n\t\tOFFSET 8.5\t-40 0\r\n\t\tCHANNELS 3 Zrotation Xrotation Yrotation\r\n"
        "\t\tEnd Site\r\n\t\t{\r\n\t\t\tOFFSET 0 0 0\r\n\t\t}\r\n\t}\r\n}\r\n"
        "MOTION\r\nFrames:\t2\r\nFrame Time: .0083333\r\n"
        "0 90 0 0 0 0 0 0 0\r\n\t1 90 0 0 0 0 0 0 0 \r\n\r\n"
    )
    bvh = parse_bvh(text)
    assert bvh.clip.skeleton.names == ("mixamorig:Hips", "mixamorig:Left Leg")
    np.testing.assert_array_equal(bvh.clip.skeleton.rest_offsets[1], [8.5, -40, 0])
    assert bvh.clip.fps == 120.0
    # A zero-length End Site is kept as such.
    assert len(bvh.end_sites) == 1 and bvh.end_sites[0][0] == 1
    np.testing.assert_array_equal(bvh.end_sites[0][1], [0, 0, 0])


@pytest.mark.parametrize(("frame_time", "fps"), [(".0083333", 120.0), ("0.0333333", 30.0), ("0.04", 25.0), (repr(1 / 29.97), 29.97)])
def test_fps_snaps_only_near_integers(frame_time: str, fps: float) -> None:
    text = SIMPLE.replace("Frame Time: 0.04", f"Frame Time: {frame_time}")
    assert parse_bvh(text).clip.fps == pytest.approx(fps, rel=1e-12)


SIX_CHANNELS = """HIERARCHY
ROOT joint_Root
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Hips
  {
    OFFSET 0 90 -3
    CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
    JOINT Spine
    {
      OFFSET 15 0 0
      CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
      End Site
      {
        OFFSET 0 0 0
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 0 0 0 0 0 5 91 10 0 0 0 15 0 0 0 0 0
0 0 0 0 0 0 6 92 20 0 0 90 16 0 0 0 0 0
"""


def test_position_channels_on_every_joint_and_static_helper_root() -> None:
    clip = parse_bvh(SIX_CHANNELS).clip
    assert clip.joint_translations is not None
    np.testing.assert_array_equal(clip.joint_translations[:, 0], clip.root_translation)
    np.testing.assert_array_equal(clip.root_translation, 0.0)
    # Hips travels through its position channels, not its OFFSET.
    np.testing.assert_array_equal(clip.joint_translations[:, 1], [[5, 91, 10], [6, 92, 20]])
    np.testing.assert_array_equal(clip.joint_translations[:, 2], [[15, 0, 0], [16, 0, 0]])
    pos = clip.world()[1]
    # Frame 1: Hips yawed 90° about Y, so Spine's local (16, 0, 0) points along world -Z.
    np.testing.assert_allclose(pos[1, 2], [6, 92, 20 - 16], atol=1e-12)


def test_root_without_position_channels_stays_at_its_offset_and_partial_positions_keep_offset() -> None:
    text = """HIERARCHY
ROOT Helper
{
  OFFSET 3 4 5
  CHANNELS 1 yrotation
  JOINT Hips
  {
    OFFSET 0 90 0
    CHANNELS 1 Yposition
  }
}
MOTION
Frames: 3
Frame Time: 0.5
0 91
90 92
0 93
"""
    bvh = parse_bvh(text)
    clip = bvh.clip
    assert clip.fps == 2.0
    np.testing.assert_array_equal(clip.root_translation, np.tile([3, 4, 5], (3, 1)))
    assert clip.joint_translations is not None
    np.testing.assert_array_equal(clip.joint_translations[:, 1], [[0, 91, 0], [0, 92, 0], [0, 93, 0]])
    assert bvh.channels == (("Yrotation",), ("Yposition",))
    assert bvh.end_sites == ()
    np.testing.assert_allclose(clip.rotations[1, 0], Rotation.from_euler("Y", 90, degrees=True).as_quat(), atol=1e-12)
    np.testing.assert_array_equal(clip.rotations[:, 1], np.tile([0, 0, 0, 1], (3, 1)))


# --- real clips against bvhio ---------------------------------------------------------------


def bvhio_world_positions(path: Path, frames: range) -> tuple[list[str], np.ndarray]:
    bvhio = pytest.importorskip("bvhio")
    root = bvhio.readAsHierarchy(str(path))
    layout = root.layout()
    out = []
    for f in frames:
        root.loadPose(f)
        out.append([list(joint.PositionWorld) for joint, _, _ in layout])
    return [joint.Name for joint, _, _ in layout], np.array(out)


@pytest.mark.parametrize("name", REAL_FILES)
def test_real_clip_fk_matches_bvhio(shared_data: Path, name: str) -> None:
    path = shared_data / "bvh" / name
    bvh = read_bvh(path)
    clip = bvh.clip
    container = pytest.importorskip("bvhio").readAsBvh(str(path), loadKeyFrames=False)
    assert clip.num_frames == container.FrameCount
    assert clip.fps == round(1.0 / container.FrameTime)
    frames = range(0, clip.num_frames, 5)
    names, oracle = bvhio_world_positions(path, frames)
    assert list(clip.skeleton.names) == names
    pos = clip.world()[1][list(frames)]
    # All three files are Y-up (shared/data/README.md): body height = the largest vertical extent.
    height = float(np.max(np.ptp(pos[..., 1], axis=1)))
    assert height > 0
    error = np.max(np.linalg.norm(pos - oracle, axis=-1))
    assert error < 1e-4 * height, f"{name}: worst FK difference {error:.3g} vs height {height:.3g}"


@pytest.mark.parametrize("name", sorted(p.name for p in (DATA / "bvh").glob("*.bvh")))
def test_real_clip_rotations_are_scipys_decoding_bit_for_bit(shared_data: Path, name: str) -> None:
    # The MOTION table read with Python alone, each joint's rotation channels decoded by scipy.
    path = shared_data / "bvh" / name
    lines = path.read_text(encoding="utf-8-sig").splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip().lower().startswith("frame time")) + 1
    motion = np.array([[float(v) for v in line.split()] for line in lines[start:] if line.strip()])
    bvh = read_bvh(path)
    column = 0
    for j, names in enumerate(bvh.channels):
        rot = [column + k for k, c in enumerate(names) if c.endswith("rotation")]
        column += len(names)
        axes = "".join(c[0] for c in names if c.endswith("rotation"))
        expected = Rotation.from_euler(axes, motion[:, rot], degrees=True).as_quat()
        ours = bvh.clip.rotations[:, j]
        # A Clip keeps its quaternions hemisphere-continuous over time: q or -q, each exactly.
        expected = np.where(np.sum(ours * expected, axis=-1, keepdims=True) < 0.0, -expected, expected)
        assert ours.tobytes() == expected.tobytes(), f"{name}: joint {bvh.clip.skeleton.names[j]}"
    assert column == motion.shape[1]


def test_real_clip_quirks_are_read(shared_data: Path) -> None:
    cmu = read_bvh(shared_data / "bvh" / REAL_FILES[0])
    assert cmu.clip.fps == 120.0 and cmu.clip.num_frames == 994
    orders = {"".join(c[0] for c in ch if c.endswith("rotation")) for ch in cmu.channels}
    assert orders == {"ZYX", "ZXY"}
    assert cmu.clip.joint_translations is None
    bandai = read_bvh(shared_data / "bvh" / REAL_FILES[1])
    assert bandai.clip.skeleton.names[:2] == ("joint_Root", "Hips")
    assert all(len(c) == 6 for c in bandai.channels)
    assert bandai.clip.joint_translations is not None
    # The helper root is static while Hips travels.
    assert np.ptp(bandai.clip.root_translation, axis=0).max() == 0.0
    assert np.ptp(bandai.clip.joint_translations[:, 1], axis=0).max() > 50.0


# --- writing --------------------------------------------------------------------------------


def assert_same_motion(a: Clip, b: Clip, position_tol: float) -> None:
    """Same joints (matched by name), rotations and world positions."""
    index = [b.skeleton.index(n) for n in a.skeleton.names]
    assert a.num_frames == b.num_frames and a.fps == pytest.approx(b.fps, rel=1e-12)
    assert np.max(angle_between(a.rotations, b.rotations[:, index])) < 1e-6
    np.testing.assert_allclose(a.world()[1], b.world()[1][:, index], atol=position_tol, rtol=0)


@pytest.mark.parametrize("name", REAL_FILES)
def test_round_trip_reproduces_layout_and_motion(shared_data: Path, name: str, tmp_path: Path) -> None:
    original = read_bvh(shared_data / "bvh" / name)
    out = tmp_path / "out.bvh"
    write_bvh(original.clip, out, channels=original.channels, end_sites=original.end_sites)
    again = read_bvh(out)
    assert again.channels == original.channels
    assert [p for p, _ in again.end_sites] == [p for p, _ in original.end_sites]
    np.testing.assert_allclose(np.array([o for _, o in again.end_sites]), np.array([o for _, o in original.end_sites]), atol=1e-6)
    np.testing.assert_allclose(again.clip.skeleton.rest_offsets, original.clip.skeleton.rest_offsets, atol=1e-6)
    assert_same_motion(original.clip, again.clip, position_tol=1e-4)
    # Default layout (ZXY everywhere) holds the same motion.
    default = parse_bvh(format_bvh(original.clip))
    assert all(c[-3:] == ("Zrotation", "Xrotation", "Yrotation") for c in default.channels)
    assert_same_motion(original.clip, default.clip, position_tol=1e-4)


def test_format_is_deterministic_and_reproduces_bvhio_fk(tmp_path: Path) -> None:
    bvh = parse_bvh(SIMPLE)
    text = format_bvh(bvh.clip, channels=bvh.channels, end_sites=bvh.end_sites)
    assert text == format_bvh(bvh.clip, channels=bvh.channels, end_sites=bvh.end_sites)
    assert "-0.000000" not in text
    path = tmp_path / "simple.bvh"
    write_bvh(bvh.clip, path, channels=bvh.channels, end_sites=bvh.end_sites)
    names, oracle = bvhio_world_positions(path, range(2))
    assert names == list(bvh.clip.skeleton.names)
    np.testing.assert_allclose(world_positions(bvh), oracle, atol=1e-4)


def random_clip(rng: np.random.Generator, names: tuple[str, ...], parents: list[int], frames: int = 20) -> Clip:
    j = len(names)
    rotations = Rotation.random(frames * j, random_state=rng).as_quat().reshape(frames, j, 4)
    # Include gimbal-locked poses for ZXY (X = ±90°) to check the decomposition still reproduces them.
    rotations[0, :] = Rotation.from_euler("ZXY", [30, 90, -40], degrees=True).as_quat()
    rotations[1, :] = Rotation.from_euler("ZXY", [-70, -90, 15], degrees=True).as_quat()
    skeleton = Skeleton(names, np.array(parents), rng.normal(size=(j, 3)), np.tile([0.0, 0.0, 0.0, 1.0], (j, 1)))
    return Clip(skeleton, 60.0, rotations, rng.normal(size=(frames, 3)))


def test_writer_reorders_joints_depth_first_and_keeps_motion() -> None:
    rng = np.random.default_rng(7)
    # Breadth-first order: A's child C comes after B, so the file's depth-first order differs.
    clip = random_clip(rng, ("Root", "A", "B", "C", "D"), [-1, 0, 0, 1, 2])
    again = parse_bvh(format_bvh(clip)).clip
    assert again.skeleton.names == ("Root", "A", "C", "B", "D")
    assert again.skeleton.parents.tolist() == [-1, 0, 1, 0, 3]
    assert_same_motion(clip, again, position_tol=1e-5)


def test_writer_adds_position_channels_for_moving_joints_only() -> None:
    rng = np.random.default_rng(3)
    clip = random_clip(rng, ("Root", "A", "B"), [-1, 0, 1])
    jt = clip.local_translations()
    jt[:, 2] += rng.normal(size=(clip.num_frames, 3))
    clip = Clip(clip.skeleton, clip.fps, clip.rotations, clip.root_translation, jt)
    bvh = parse_bvh(format_bvh(clip))
    assert [len(c) for c in bvh.channels] == [6, 3, 6]
    assert_same_motion(clip, bvh.clip, position_tol=1e-5)
    with pytest.raises(ValueError, match="position channel"):
        format_bvh(clip, channels=(bvh.channels[0], bvh.channels[1], ("Zrotation", "Xrotation", "Yrotation")))
    with pytest.raises(ValueError, match="rotation channels"):
        format_bvh(clip, channels=(bvh.channels[0], ("Zrotation",), bvh.channels[2]))


def test_default_end_sites_are_zero_length_safe() -> None:
    skeleton = Skeleton(
        ("Root", "Leg", "Toe", "Tip"),
        np.array([-1, 0, 1, 1]),
        np.array([[0, 0, 0], [0, -4, 0], [0, 0, 0], [2, 0, 0]], dtype=float),
        np.tile([0.0, 0, 0, 1], (4, 1)),
    )
    clip = Clip(skeleton, 30.0, np.tile([0.0, 0, 0, 1], (1, 4, 1)), np.zeros((1, 3)))
    bvh = parse_bvh(format_bvh(clip))
    sites = dict(bvh.end_sites)
    # Toe has a zero offset: its End Site follows the parent bone (Leg); Tip follows its own.
    assert set(sites) == {2, 3}
    np.testing.assert_allclose(sites[2], [0, -1, 0])
    np.testing.assert_allclose(sites[3], [0.5, 0, 0])
    lone = Clip(
        Skeleton(("Root",), np.array([-1]), np.zeros((1, 3)), np.array([[0.0, 0, 0, 1]])),
        30.0,
        np.array([[[0.0, 0, 0, 1]]]),
        np.zeros((1, 3)),
    )
    np.testing.assert_array_equal(parse_bvh(format_bvh(lone)).end_sites[0][1], [0, 0, 0])


def test_failed_write_leaves_existing_file(tmp_path: Path) -> None:
    path = tmp_path / "keep.bvh"
    path.write_text("old")
    clip = parse_bvh(SIMPLE).clip
    with pytest.raises(ValueError):
        write_bvh(clip, path, channels=(("Bogus",), (), ()))
    assert path.read_text() == "old"
    assert list(tmp_path.iterdir()) == [path]


# --- bad input ------------------------------------------------------------------------------


def simple_with(old: str, new: str, count: int = 1) -> str:
    assert old in SIMPLE
    return SIMPLE.replace(old, new, count)


SIMPLE_FRAMES = "10 20 30 0 0 0 90 0 0 0 0 0\n11 21 31 0 0 90 0 0 0 0 90 0\n"
CHAIN_1001 = "HIERARCHY\nROOT J0\n{\nOFFSET 0 0 0\nCHANNELS 0\n" + "".join(
    f"JOINT J{i}\n{{\nOFFSET 0 1 0\nCHANNELS 0\n" for i in range(1, 1001)
)

BAD = {
    "missing HIERARCHY": (SIMPLE.replace("HIERARCHY\n", "\n"), 2, "missing HIERARCHY"),
    "empty": ("", 1, "missing HIERARCHY"),
    "missing MOTION": (SIMPLE.split("MOTION")[0], 24, "missing MOTION"),
    "unknown channel": (
        simple_with("Zrotation Xrotation Yrotation\n    End", "Zrotation Xrotation Wrotation\n    End"),
        9,
        "unknown channel name 'Wrotation'",
    ),
    "channel count": (simple_with("CHANNELS 3 Zrotation", "CHANNELS 4 Zrotation"), 9, "declares 4 channels but names 3"),
    "channel count missing": (simple_with("CHANNELS 3 Zrotation", "CHANNELS Zrotation"), 9, "CHANNELS needs a count"),
    # The root's CHANNELS line (5) is the first to hold the replaced text.
    "repeated channel": (simple_with("Zrotation Xrotation Yrotation", "Zrotation Xrotation Xrotation"), 5, "repeated channel"),
    "short frame line": (SIMPLE.replace("90 0\n", "90\n"), 29, "has 11 values"),
    "long frame line": (SIMPLE.replace("90 0 0 0 0 0\n", "90 0 0 0 0 0 7\n"), 28, "has 13 values"),
    "non-numeric": (SIMPLE.replace("11 21 31", "11 21 abc"), 29, "non-numeric value"),
    "nan": (SIMPLE.replace("11 21 31", "11 21 nan"), 29, "NaN or infinite"),
    "inf": (SIMPLE.replace("10 20 30", "10 -inf 30"), 28, "NaN or infinite"),
    "nan offset": (simple_with("OFFSET 0 10 0", "OFFSET 0 nan 0"), 8, "NaN or infinite"),
    "bad offset": (simple_with("OFFSET 0 10 0", "OFFSET 0 10"), 8, "OFFSET needs 3 values"),
    "zero frames": (SIMPLE.replace("Frames: 2", "Frames: 0").replace(SIMPLE_FRAMES, ""), 26, "at least one frame"),
    "frames not integer": (SIMPLE.replace("Frames: 2", "Frames: two"), 26, "not an integer"),
    "more frames declared": (SIMPLE.replace("Frames: 2", "Frames: 3"), 26, "Frames: 3 declared on line 26 but 2 frame lines follow"),
    "fewer frames declared": (SIMPLE.replace("Frames: 2", "Frames: 1"), 29, "Frames: 1 declared on line 26 but 2 frame lines follow"),
    "missing Frames": (SIMPLE.replace("Frames: 2\n", ""), 26, "expected 'Frames: <count>'"),
    "bad frame time": (SIMPLE.replace("Frame Time: 0.04", "Frame Time: 0"), 27, "positive number of seconds"),
    "extra closing brace": (SIMPLE.replace("}\nMOTION", "}\n}\nMOTION"), 25, "unbalanced braces"),
    "missing closing brace": (SIMPLE.replace("  }\n}\nMOTION", "  }\nMOTION"), 24, "unbalanced braces"),
    "missing opening brace": (simple_with("  JOINT Leg\n  {\n", "  JOINT Leg\n"), 16, "expected '{' to open joint 'Leg'"),
    "duplicate name": (simple_with("JOINT Leg", "JOINT Spine"), 15, "duplicate joint name 'Spine' (first defined on line 6)"),
    "truncated hierarchy": (SIMPLE[: SIMPLE.index("JOINT Leg")], 15, "truncated file: ends inside joint 'Hips'"),
    "truncated motion header": (SIMPLE[: SIMPLE.index("Frames")], 25, "missing 'Frames: <count>' line"),
    "two roots": (SIMPLE.replace("MOTION", "ROOT Other\n{\nOFFSET 0 0 0\nCHANNELS 0\n}\nMOTION"), 25, "a second ROOT"),
    "joint without name": (simple_with("JOINT Leg", "JOINT"), 15, "JOINT without a joint name"),
    "no offset": (simple_with("    OFFSET 0 10 0\n", ""), 13, "joint 'Spine' (line 6) has no OFFSET"),
    "channels in end site": (simple_with("OFFSET 0 5 0\n", "OFFSET 0 5 0\n      CHANNELS 0\n"), 13, "End Sites have no channels"),
    "too many values": (SIMPLE.replace("Frames: 2", "Frames: 1000000"), 26, "refusing more than 10000000"),
    # J0 opens on line 2, joint Ji on line 6 + 4 (i - 1): J1000 is the 1001st joint.
    "too many joints": (CHAIN_1001, 6 + 4 * 999, "more than 1000 joints"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_raises_input_error_naming_the_line(case: str) -> None:
    text, line, problem = BAD[case]
    with pytest.raises(InputError) as info:
        parse_bvh(text, source="bad.bvh")
    assert info.value.file == "bad.bvh"
    assert info.value.where == f"line {line}", str(info.value)
    assert problem in info.value.problem
    assert str(info.value).startswith(f"bad.bvh:line {line}: ")


def test_read_refuses_huge_and_missing_files(tmp_path: Path) -> None:
    huge = tmp_path / "huge.bvh"
    with huge.open("wb") as f:
        f.truncate(513 * 2**20)  # sparse: refused from its size, never read
    with pytest.raises(InputError, match="513 MB"):
        read_bvh(huge)
    with pytest.raises(InputError, match="cannot read") as info:
        read_bvh(tmp_path / "absent.bvh")
    assert info.value.file == str(tmp_path / "absent.bvh")
    os.remove(huge)


def test_read_accepts_latin1_names(tmp_path: Path) -> None:
    path = tmp_path / "latin.bvh"
    path.write_bytes(SIMPLE.replace("Spine", "Épine").encode("latin-1"))
    assert read_bvh(path).clip.skeleton.names[1] == "Épine"
