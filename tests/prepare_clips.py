"""Clips for the ``prepare`` tests, made from the bundled walk by transformations whose effect on
what ``prepare`` must report is known exactly (a rotation, a unit, a heading, removed travel)."""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from types import ModuleType

import numpy as np

from gaitwalk.api import bundled_clip_path
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.canonical import ANKLE, FORWARD, KNEE, THIGH, TOE, CanonicalClip
from gaitwalk.gaitlib.ik import two_bone_ik
from gaitwalk.gaitlib.model import GaitModel, build_model
from gaitwalk.gaitlib.prep import prepare
from gaitwalk.gaitlib.prep.axes import Placement, place
from gaitwalk.gaitlib.prep.canonicalize import cyclic_runs
from gaitwalk.gaitlib.skeleton import Clip, Skeleton
from gaitwalk.io.bvh import read_bvh
from gaitwalk.io.clips import read_clip
from gaitwalk.io.profile_file import load_profile

BUNDLED = Path(__file__).resolve().parents[1] / "src" / "gaitwalk" / "data" / "walk.bvh"
GENERATOR = Path(__file__).resolve().parents[1] / "examples" / "make_bundled_walk.py"
DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
CMU_UNIT = 0.0254 / 0.45


def shared_clips(data: Path) -> list[str]:
    """Every shared real clip in ``data`` as "folder/file[:animation]" (none when it is absent)."""
    if not data.exists():
        return []
    gltf = ("gltf/CesiumMan.glb", "gltf/RobotExpressive.glb:Walking", "gltf/bandai1_walk_normal_001_blender_skeleton_only.glb")
    return [*(f"bvh/{p.name}" for p in sorted((data / "bvh").glob("*.bvh"))), *gltf]


SHARED_CLIPS = shared_clips(DATA)


def clips_to_run(description: str) -> tuple[list[str], Path]:
    """A benchmark's clips from its command line (``--clip`` as "bundled" or "folder/file[:animation]",
    repeatable; the bundled walk and every shared clip by default) and the ``--data`` folder."""
    parser = argparse.ArgumentParser(description=description)
    parser.add_argument("--data", type=Path, default=DATA)
    parser.add_argument("--clip", action="append", help="a clip as 'bundled' or 'folder/file[:animation]' (default: all)")
    args = parser.parse_args()
    return args.clip or ["bundled", *shared_clips(args.data)], args.data


# The bundled walk's own numbers (examples/make_bundled_walk.py): 1.3 m/s, left IC at frame 0.
BUNDLED_SPEED = 1.3

# Leg joint names of each convention, MotionBuilder order (thigh, knee, ankle, toe), left side.
CONVENTIONS = {
    "MotionBuilder/CMU": ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase"),
    "Mixamo": ("mixamorig:LeftUpLeg", "mixamorig:LeftLeg", "mixamorig:LeftFoot", "mixamorig:LeftToeBase"),
    "3ds Max": ("LeftHip", "LeftKnee", "LeftAnkle", "LeftToe"),
    "Unreal": ("thigh_l", "calf_l", "foot_l", "ball_l"),
    "Blender": ("thigh.L", "shin.L", "foot.L", "toe.L"),
    "Bandai": ("UpperLeg_L", "LowerLeg_L", "Foot_L", "Toes_L"),
    "LAFAN": ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToe"),
}
_MB = ("LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase")


def clip_model(spec: str, data: Path = DATA) -> GaitModel:
    """The gait model of the bundled walk ("bundled") or of a shared clip ("folder/file[:animation]"
    in ``data``), prepared and with the default profile."""
    rel, _, animation = spec.partition(":")
    path = bundled_clip_path() if rel == "bundled" else data / rel
    return build_model(prepare(read_clip(path, animation=animation or None).clip).canonical, load_profile())


def right_names(left: tuple[str, ...]) -> tuple[str, ...]:
    """The right-side names of a convention's left-side names."""
    swaps = (("Left", "Right"), ("_l", "_r"), (".L", ".R"), ("_L", "_R"))
    out = []
    for n in left:
        for a, b in swaps:
            if a in n:
                n = n.replace(a, b)
                break
        out.append(n)
    return tuple(out)


def generator() -> ModuleType:
    """examples/make_bundled_walk.py, the bundled walk's author, imported as a module."""
    spec = importlib.util.spec_from_file_location("make_bundled_walk", GENERATOR)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the class is built
    spec.loader.exec_module(module)
    return module


def bundled() -> Clip:
    return read_bvh(BUNDLED).clip


def renamed(clip: Clip, mapping: dict[str, str]) -> Clip:
    skel = clip.skeleton
    names = tuple(mapping.get(n, n) for n in skel.names)
    return Clip(
        Skeleton(names, skel.parents, skel.rest_offsets, skel.rest_rotations),
        clip.fps,
        clip.rotations,
        clip.root_translation,
        clip.joint_translations,
    )


def with_convention(clip: Clip, convention: str) -> Clip:
    left = CONVENTIONS[convention]
    mapping = dict(zip(_MB, left, strict=True)) | dict(zip(right_names(_MB), right_names(left), strict=True))
    if convention == "Mixamo":
        mapping |= {n: "mixamorig:" + n for n in clip.skeleton.names if n not in mapping}
    return renamed(clip, mapping)


def meaningless(clip: Clip) -> Clip:
    """Every joint renamed ``j07`` and so on: no name says anything."""
    return renamed(clip, {n: f"j{i:02d}" for i, n in enumerate(clip.skeleton.names)})


FILE_FROM_OURS = {"y": quat.identity(), "z": quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), np.pi / 2)}


def in_file_space(clip: Clip, up: str = "y", unit: float = 1.0, heading_deg: float = 0.0) -> Clip:
    """``clip`` (ours: Y up, metres, walking +Z) as a file would hold it: ``up`` axis, ``unit`` metres
    per file unit, walking ``heading_deg`` about the up axis from the file's forward."""
    turn = quat.about_y(np.radians(heading_deg))
    return place(clip, Placement(quat.mul(FILE_FROM_OURS[up], turn), 1.0 / unit, np.zeros(3)))


def file_direction(up: str, heading_deg: float) -> np.ndarray:
    """Where ``in_file_space`` sends the walking direction +Z."""
    return quat.rotate(quat.mul(FILE_FROM_OURS[up], quat.about_y(np.radians(heading_deg))), np.array([0.0, 0.0, 1.0]))


def in_place(clip: Clip) -> Clip:
    """The root's horizontal travel removed (its straight-line part; the sway stays)."""
    root = np.array(clip.root_translation)
    t = np.arange(clip.num_frames) / max(clip.num_frames - 1, 1)
    root[:, [0, 2]] -= np.outer(t, root[-1, [0, 2]] - root[0, [0, 2]])
    return Clip(clip.skeleton, clip.fps, clip.rotations, root, None)


def cycles(clip: Clip, count: int) -> Clip:
    """``count`` loops of a clip whose last frame is its first advanced: one long straight walk."""
    period = clip.num_frames - 1
    travel = clip.root_translation[-1] - clip.root_translation[0]
    rot = np.concatenate([clip.rotations[:period]] * count + [clip.rotations[:1]])
    root = np.concatenate(
        [clip.root_translation[:period] + i * travel for i in range(count)] + [clip.root_translation[:1] + count * travel]
    )
    return Clip(clip.skeleton, clip.fps, rot, root)


def hold(clip: Clip, before_s: float, after_s: float) -> Clip:
    """The first pose held ``before_s`` seconds before the clip, the last ``after_s`` after it: standing."""
    a, b = round(before_s * clip.fps), round(after_s * clip.fps)
    rot = np.concatenate([np.repeat(clip.rotations[:1], a, 0), clip.rotations, np.repeat(clip.rotations[-1:], b, 0)])
    root = np.concatenate([np.repeat(clip.root_translation[:1], a, 0), clip.root_translation, np.repeat(clip.root_translation[-1:], b, 0)])
    return Clip(clip.skeleton, clip.fps, rot, root)


def noisy(clip: Clip, rotation_deg: float = 0.1, position_m: float = 0.001, seed: int = 0) -> Clip:
    rng = np.random.default_rng(seed)
    noise = quat.from_rotvec(rng.normal(0.0, np.radians(rotation_deg), (*clip.rotations.shape[:-1], 3)))
    root = clip.root_translation + rng.normal(0.0, position_m, clip.root_translation.shape)
    return Clip(clip.skeleton, clip.fps, quat.mul(noise, clip.rotations), root)


def running(clip: Clip, lift: float = 0.12) -> Clip:
    """The body lifted through each double support, so both feet are off the ground: a flight phase.

    The bundled walk's double supports are around 0.075 s and 0.625 s of its 1.1 s loop.
    """
    t = np.arange(clip.num_frames) / clip.fps % 1.1
    bump = np.zeros_like(t)
    for centre in (0.075, 0.625, 1.175):
        bump = np.maximum(bump, np.clip(1.0 - ((t - centre) / 0.14) ** 2, 0.0, None))
    root = np.array(clip.root_translation)
    root[:, 1] += lift * bump
    return Clip(clip.skeleton, clip.fps, clip.rotations, root)


def standing(clip: Clip, seconds: float = 3.0) -> Clip:
    """The first pose held still for ``seconds``."""
    n = round(seconds * clip.fps)
    return Clip(clip.skeleton, clip.fps, np.repeat(clip.rotations[:1], n, 0), np.repeat(clip.root_translation[:1], n, 0))


def snake(frames: int = 120) -> Clip:
    """A single chain of joints wiggling along: no legs at all."""
    j = 8
    offsets = np.zeros((j, 3))
    offsets[1:, 2] = 0.2
    skel = Skeleton(tuple(f"seg{i}" for i in range(j)), np.arange(-1, j - 1), offsets, quat.identity((j,)))
    t = np.arange(frames) / 60.0
    angles = 0.3 * np.sin(2 * np.pi * (t[:, None] - np.arange(j) / j))
    rot = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), angles)
    root = np.stack([np.zeros(frames), np.full(frames, 0.1), 0.5 * t], axis=-1)
    return Clip(skel, 60.0, rot, root)


def planted_spread(canon: CanonicalClip) -> float:
    """Largest movement (m) of a planted ankle or toe over one contact, across the seam too."""
    pos = canon.world[1]
    n = canon.clip.num_frames - 1
    travel = pos[n, canon.legs[0, THIGH]] - pos[0, canon.legs[0, THIGH]]
    worst = 0.0
    for k in range(2):
        assert canon.contacts[:, k].any(), f"leg {k} never planted"
        for c, joint in enumerate((canon.legs[k, ANKLE], canon.legs[k, TOE])):
            for a, b in cyclic_runs(canon.contacts[:n, k, c]):
                f = np.arange(a, b)
                p = pos[f % n, joint] + (f // n)[:, None] * travel
                worst = max(worst, float(np.ptp(p, axis=0).max()))
    return worst


def check_canonical(canon: CanonicalClip) -> None:
    """The contract of a canonical clip, checked from FK and the IK afresh."""
    clip = canon.clip
    n = clip.num_frames - 1
    # Loop: every local rotation equal, the pelvis advanced along +Z only.
    np.testing.assert_allclose(np.abs(np.sum(clip.rotations[0] * clip.rotations[n], axis=-1)), 1.0, atol=1e-12)
    root = canon.root_position
    np.testing.assert_allclose(root[n] - root[0], [0.0, 0.0, canon.cycle_travel], atol=1e-9)
    assert canon.cycle_travel > 0.3
    # Planted joints do not move (the contract says exactly; allow float rounding).
    assert planted_spread(canon) < 1e-9
    # Events ordered, pelvis extremes inside their steps (CanonicalClip checks too), DS a fraction.
    assert np.all(np.diff(canon.events, axis=1) > 0)
    assert np.all((canon.double_support > 0.0) & (canon.double_support < 0.5))
    # The analytic IK with the clip's own targets and swivels reproduces its legs.
    rot, pos = canon.world
    trans = clip.local_translations()
    for k in range(2):
        thigh, knee, ankle = (int(j) for j in canon.legs[k, [THIGH, KNEE, ANKLE]])
        thigh_w, knee_w = two_bone_ik(
            pos[:, thigh], pos[:, ankle], canon.swivel[:, k], FORWARD, rot[:, thigh], rot[:, knee], trans[0, knee], trans[0, ankle]
        )
        knee_p = pos[:, thigh] + quat.rotate(thigh_w, trans[0, knee])
        ankle_p = knee_p + quat.rotate(knee_w, trans[0, ankle])
        assert np.max(np.linalg.norm(knee_p - pos[:, knee], axis=-1)) < 0.5e-3
        assert np.max(np.linalg.norm(ankle_p - pos[:, ankle], axis=-1)) < 0.5e-3
        assert np.degrees(np.max(quat.angle(quat.mul(quat.inv(thigh_w), rot[:, thigh])))) < 0.1
        assert np.degrees(np.max(quat.angle(quat.mul(quat.inv(knee_w), rot[:, knee])))) < 0.1


def ik_style(clip: Clip) -> Clip:
    """``clip`` rigged the IK way: each foot re-parented to the root (its world motion kept, so its
    local channels are the root-relative ones) with its toe, and the shins left as leaves."""
    skel = clip.skeleton
    rot, pos = clip.world()
    trans = clip.local_translations()
    rotations = np.array(clip.rotations)
    parents = np.array(skel.parents)
    rest_offsets = np.array(skel.rest_offsets)
    rest_rotations = np.array(skel.rest_rotations)
    for side in ("Left", "Right"):
        foot = skel.index(f"{side}Foot")
        parents[foot] = 0
        inv = quat.inv(rot[:, 0])
        rotations[:, foot] = quat.mul(inv, rot[:, foot])
        trans[:, foot] = quat.rotate(inv, pos[:, foot] - pos[:, 0])
        rest_offsets[foot] = trans[0, foot]
        rest_rotations[foot] = rotations[0, foot]
    ik = Skeleton(skel.names, parents, rest_offsets, rest_rotations)
    return Clip(ik, clip.fps, rotations, trans[:, 0], trans)


def every_other_frame(clip: Clip) -> Clip:
    """``clip`` at half its frame rate (the bundled walk's 60 fps → 30 fps, as the Bandai takes)."""
    jt = clip.joint_translations[::2] if clip.joint_translations is not None else None
    return Clip(clip.skeleton, clip.fps / 2.0, clip.rotations[::2], clip.root_translation[::2], jt)
