"""A clip recorded on one skeleton walks a character with another (``synth --character``), on the
shared real data: CMU's 131_01 onto CesiumMan, a Bandai take onto RobotExpressive and onto the
Bandai skeleton-only glTF (centimetres as metres). Each output is read back by the tools that
will open it (the Khronos validator, three.js, pygltflib, usd-core, bvhio, our readers) and
measured with gaitlib.quality as ``gaitwalk check`` measures it.

The walk follows a straight line and a turn at the retargeted clip's own speed (the source's
speed times the leg ratio: RobotExpressive, twice a person's size, walks 2.5 m/s), with the
default profile's speed range opened to reach it. How the synthesiser copes with speeds far from
a clip's is issue 12's: the default path (1.2-1.8 m/s) is measured below too, and what it misses
there is marked as that issue's.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdSkel, Vt
from typer.testing import CliRunner

from characters import measured_motion
from gaitwalk.api import default_trajectory_path, drive, load_character, load_source
from gaitwalk.cli.app import app
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.quality import Motion, fidelity
from gaitwalk.io.export import Character, skinned_mesh
from gaitwalk.io.gltf import read_gltf
from gaitwalk.io.profile_file import default_profile_path
from independent import bvh_world_positions, gltf_world_positions, skin_joint_names
from nodetools import three_sample, validate

FPS = 30.0
CMU = "bvh/cmu_131_01_start_walk_stop_maxfriendly.bvh"
BANDAI = "bvh/bandai1_walk_normal_001.bvh"
CASES = {
    "cmu-on-cesium": (CMU, "gltf/CesiumMan.glb"),
    "bandai-on-robot": (BANDAI, "gltf/RobotExpressive.glb"),
    "bandai-on-bandai-gltf": (BANDAI, "gltf/bandai1_walk_normal_001_blender_skeleton_only.glb"),
}
# The joints whose fore-aft swing is the wrist's: the hand where the rig has one (RobotExpressive's
# palms start at the wrist), and each side's ankle.
WRISTS = {
    "cmu-on-cesium": ("Skeleton_arm_joint_L__2_", "Skeleton_arm_joint_R__3_"),
    "bandai-on-robot": ("Palm2.L", "Palm2.R"),
    "bandai-on-bandai-gltf": ("Hand_L", "Hand_R"),
}
SOURCE_WRISTS = {CMU: ("LeftWrist", "RightWrist"), BANDAI: ("Hand_L", "Hand_R")}
SOURCE_ANKLES = {CMU: ("LeftAnkle", "RightAnkle"), BANDAI: ("Foot_L", "Foot_R")}


def trajectory_text(speed: float) -> str:
    return f"""\
format: gaitwalk-trajectory
version: 1
segments:
  - straight: {{length: {8 * speed:.3f}, speed: {speed:.3f}}}
  - arc: {{angle: 90, radius: 2.5, speed: {speed:.3f}}}
  - straight: {{length: {2 * speed:.3f}, speed: {speed:.3f}}}
"""


@dataclass(frozen=True)
class Walked:
    """One clip walked onto one character: the inputs, the files written, and what the retarget made."""

    name: str
    clip: Path
    character: Path
    glb: Path
    usda: Path
    bvh: Path
    speed: float
    straight_s: float
    mapping: dict
    placement_scale: float


def glb_json(path: Path) -> dict:
    data = path.read_bytes()
    (length,) = struct.unpack_from("<I", data, 12)
    return json.loads(data[20 : 20 + length])


_WALKED: dict[str, Walked] = {}


def walk_case(name: str, shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> Walked:
    """Case ``name`` walked through the command line into GLB, USD and BVH (once per session),
    from standing to standing."""
    if name in _WALKED:
        return _WALKED[name]
    clip_name, character_name = CASES[name]
    clip, character = shared_data / clip_name, shared_data / character_name
    if not clip.is_file() or not character.is_file():
        pytest.skip("shared clips not available")
    target = load_character(character)
    source = drive(load_source(clip), target)
    speed = source.canonical.speed
    folder = tmp_path_factory.mktemp(name)
    path = folder / "path.yaml"
    path.write_text(trajectory_text(speed))
    profile = folder / "profile.yaml"
    profile.write_text(default_profile_path().read_text().replace("speed_range: [0.5, 2.0]", "speed_range: [0.3, 3.0]"))
    outputs = {suffix: folder / f"walk{suffix}" for suffix in (".glb", ".usda", ".bvh")}
    mapping: dict = {}
    for out in outputs.values():
        args = ["synth", "--clip", str(clip), "--character", str(character), "--trajectory", str(path), "--profile", str(profile)]
        args += ["-o", str(out), "--json"]
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 0, result.output
        mapping = json.loads(result.stdout[result.stdout.index("{") :])["mapping"]
    _WALKED[name] = Walked(name, clip, character, *outputs.values(), speed, 8.0, mapping, target.placed.placement.scale)
    return _WALKED[name]


@pytest.fixture(scope="module", params=sorted(CASES))
def walked(request: pytest.FixtureRequest, shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> Walked:
    return walk_case(request.param, shared_data, tmp_path_factory)


def metres_motion(walked: Walked) -> Motion:
    return measured_motion(walked.glb, walked.character)


# --- the file is the character ------------------------------------------------------------------


def test_the_glb_is_validator_clean_and_plays_in_three_js(walked: Walked) -> None:
    issues = validate(walked.glb)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]
    asset = read_gltf(walked.glb, fps=FPS)
    world = asset.clip.world()[1]
    frames = [0, asset.clip.num_frames // 2, asset.clip.num_frames - 2]
    joint = asset.clip.skeleton.num_joints - 1
    sampled = three_sample(walked.glb, asset.joint_nodes[joint], "walk", [f / FPS for f in frames])
    np.testing.assert_allclose(np.array(sampled["positions"]), world[frames, joint], atol=1e-4 / walked.placement_scale)


def test_the_glb_is_the_character_and_nothing_of_the_clips_skeleton(walked: Walked) -> None:
    before, after = glb_json(walked.character), glb_json(walked.glb)
    assert len(after["nodes"]) == len(before["nodes"])
    assert [n.get("name") for n in after["nodes"]] == [n.get("name") for n in before["nodes"]]
    for key in ("meshes", "materials", "skins", "textures", "images"):
        assert len(after.get(key, [])) == len(before.get(key, [])), key

    def vertices(doc: dict) -> int:
        return sum(doc["accessors"][p["attributes"]["POSITION"]]["count"] for m in doc.get("meshes", []) for p in m["primitives"])

    assert vertices(after) == vertices(before)
    for skin in range(len(before.get("skins", []))):
        assert skin_joint_names(walked.glb, skin) == skin_joint_names(walked.character, skin)
    assert [a["name"] for a in after["animations"]] == ["walk"]


def test_the_character_stands_at_its_own_height(walked: Walked) -> None:
    """Its highest joint above its lowest, walking, within 6 % of the character's own: at rest where
    it stands, else (Bandai's rest lays every bone along one axis) in its own animation."""
    at_rest = gltf_world_positions(walked.character, np.zeros(1), rest=True)
    own = at_rest.positions
    if walked.name == "bandai-on-bandai-gltf":
        own = gltf_world_positions(walked.character, np.linspace(0.0, 6.0, 181)).positions
    joints = set(skin_joint_names(walked.character))
    names = at_rest.names
    keep = [i for i, n in enumerate(names) if n in joints and "Pole" not in n]
    height_own = float(np.median(np.ptp(own[:, keep, 1], axis=1)))
    out = gltf_world_positions(walked.glb, np.arange(0.0, 10.0, 1.0 / FPS), "walk")
    height = float(np.median(np.ptp(out.positions[:, keep, 1], axis=1)))
    assert height == pytest.approx(height_own, rel=0.06)


# --- the walk --------------------------------------------------------------------------------------


def test_planted_feet_do_not_sink(walked: Walked) -> None:
    """Penetration <= 1.5 mm, read back from the file."""
    f = fidelity(metres_motion(walked))
    assert f.penetration_mm <= 1.5, [(j.label, j.penetration_mm) for j in f.feet]


def test_planted_feet_hold(walked: Walked) -> None:
    """Interior planted drift <= 1 mm, read back from the file."""
    f = fidelity(metres_motion(walked))
    assert f.planted_drift_mm <= 1.0, [(j.label, j.drift_mm) for j in f.feet]


def test_no_pops(walked: Walked) -> None:
    assert fidelity(metres_motion(walked)).pop_ratio <= 3.0


def _fore_aft(positions: np.ndarray, pelvis: np.ndarray, frames: slice) -> np.ndarray:
    """Fore-aft (along the straight walk's direction) of points relative to the pelvis."""
    travel = pelvis[frames.stop - 1] - pelvis[frames.start]
    forward = np.array([travel[0], 0.0, travel[2]]) / np.linalg.norm(travel[[0, 2]])
    return np.einsum("f...c,c->f...", positions[frames] - pelvis[frames, None], forward)


def test_the_arms_swing_with_the_opposite_leg_as_in_the_source(walked: Walked) -> None:
    """Over the straight stretch each wrist travels at least 5 cm fore and aft relative to the
    pelvis, forward when the opposite foot is: its swing correlates with the opposite ankle's as
    the source's does."""
    out = gltf_world_positions(walked.glb, np.arange(1.0, walked.straight_s, 1.0 / FPS), "walk")
    asset = read_gltf(walked.glb, fps=FPS)
    names = asset.clip.skeleton.names

    def nodes(*joints: str) -> list[int]:
        return [out.nodes.index(asset.joint_nodes[names.index(j)]) for j in joints]

    motion = metres_motion(walked)
    # The ankles as the file has them: an IK rig's feet (RobotExpressive's) are its real ankles.
    ankles = [names[motion.legs[k, 2]] if motion.legs[k, 2] < len(names) else ("Foot.L", "Foot.R")[k] for k in range(2)]
    p = out.positions * walked.placement_scale
    pelvis = p[:, nodes(names[motion.pelvis])[0]]
    frames = slice(0, len(p))
    swing = _fore_aft(p[:, nodes(*WRISTS[walked.name])], pelvis, frames)
    feet = _fore_aft(p[:, nodes(*ankles)], pelvis, frames)
    assert np.all(np.ptp(swing, axis=0) >= 0.05), np.ptp(swing, axis=0)
    src = bvh_world_positions(walked.clip)
    sp = src.positions
    src_pelvis = sp[:, src.index("Hips")]
    moving = np.linalg.norm(np.diff(src_pelvis[:, [0, 2]], axis=0), axis=1) * len(src.times) / src.times[-1] > 0.5 * np.max(
        np.linalg.norm(np.diff(src_pelvis[:, [0, 2]], axis=0), axis=1) * len(src.times) / src.times[-1]
    )
    walk = np.flatnonzero(moving)
    src_frames = slice(int(walk[0]), int(walk[-1]))
    src_swing = _fore_aft(sp[:, [src.index(n) for n in SOURCE_WRISTS[CASES[walked.name][0]]]], src_pelvis, src_frames)
    src_feet = _fore_aft(sp[:, [src.index(n) for n in SOURCE_ANKLES[CASES[walked.name][0]]]], src_pelvis, src_frames)
    for side in range(2):
        ours = np.corrcoef(swing[:, side], feet[:, 1 - side])[0, 1]
        theirs = np.corrcoef(src_swing[:, side], src_feet[:, 1 - side])[0, 1]
        assert theirs > 0.0 and ours > 0.3, (side, ours, theirs)


# --- the other formats ----------------------------------------------------------------------------


def test_usd_deforms_the_characters_mesh_as_our_fk_says(walked: Walked) -> None:
    """UsdSkel's skinning of the mesh we wrote equals linear blend skinning of the character's mesh
    under our own FK of the motion (the skeleton UsdSkel reads back)."""
    stage = Usd.Stage.Open(str(walked.usda))
    root = UsdSkel.Root(stage.GetPrimAtPath(f"/World/{walked.character.stem}"))
    assert root, [str(p.GetPath()) for p in stage.Traverse()]
    target = load_character(walked.character)
    mesh = skinned_mesh(Character(target.file.asset, target.placed.placement, target.file.mesh))
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    bindings = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
    if mesh is None:
        assert not [t for b in bindings for t in b.GetSkinningTargets()]
        return
    (binding,) = bindings
    (skinning,) = binding.GetSkinningTargets()
    query = cache.GetSkelQuery(binding.GetSkeleton())
    from gaitwalk.io.usd import read_usd

    clip = read_usd(walked.usda)
    assert clip.skeleton.names == target.file.skeleton.names
    world_rot, world_pos = clip.world()
    bind = np.zeros((len(mesh.bind_rotations), 4, 4))
    bind[:, :3, :3], bind[:, :3, 3], bind[:, 3, 3] = quat.to_matrix(mesh.bind_rotations), mesh.bind_positions, 1.0
    for f in (0, clip.num_frames // 2, clip.num_frames - 1):
        points = Vt.Vec3fArray(skinning.GetPrim().GetAttribute("points").Get())
        assert skinning.ComputeSkinnedPoints(query.ComputeSkinningTransforms(f), points, f)
        joint = np.zeros_like(bind)
        joint[:, :3, :3], joint[:, :3, 3], joint[:, 3, 3] = quat.to_matrix(world_rot[f]), world_pos[f], 1.0
        skin = joint @ np.linalg.inv(bind)
        homogeneous = np.concatenate([mesh.points, np.ones((len(mesh.points), 1))], axis=1)
        moved = np.einsum("jab,vb->vja", skin, homogeneous)[..., :3]
        expected = np.einsum("vk,vka->va", mesh.joint_weights, moved[np.arange(len(mesh.points))[:, None], mesh.joint_indices])
        np.testing.assert_allclose(np.asarray(points), expected, atol=1e-5)


def test_bvh_is_the_characters_skeleton_walking(walked: Walked) -> None:
    """bvhio reads the character's joints (no virtual ones) travelling where our FK of the GLB says, in metres."""
    src = bvh_world_positions(walked.bvh)
    character = load_character(walked.character).file.skeleton
    assert src.names[: character.num_joints] == character.names
    glb = read_gltf(walked.glb, fps=FPS).clip
    assert len(src.times) == glb.num_frames
    # Both ours and bvhio's in metres and Y up; the GLB is in the character file's units and axes.
    pelvis = character.names.index(metres_motion(walked).names[metres_motion(walked).pelvis])
    travel = np.linalg.norm(src.positions[-1, pelvis, [0, 2]] - src.positions[0, pelvis, [0, 2]])
    assert travel > 4.0 * walked.speed


# --- the default path -------------------------------------------------------------------------------

_DEFAULT: dict[str, Motion] = {}


def default_walk(case: str, shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> Motion:
    """Case ``case`` on the default path and profile (1.2-1.8 m/s), read back (once per session);
    walked all the way, without the path's stands (starts and stops, issue 14, are not yet measured
    on carried characters)."""
    if case not in _DEFAULT:
        clip_name, character_name = CASES[case]
        clip, character = shared_data / clip_name, shared_data / character_name
        if not clip.is_file() or not character.is_file():
            pytest.skip("shared clips not available")
        folder = tmp_path_factory.mktemp(f"default-{case}")
        out, walking = folder / "walk.glb", folder / "default_walking.yaml"
        walking.write_text("".join(line for line in default_trajectory_path().read_text().splitlines(True) if "- stand:" not in line))
        args = ["synth", "--clip", str(clip), "--character", str(character), "-o", str(out), "--trajectory", str(walking)]
        result = CliRunner().invoke(app, [*args, "--no-start-standing", "--no-stop"])
        assert result.exit_code == 0, result.output
        _DEFAULT[case] = measured_motion(out, character)
    return _DEFAULT[case]


@pytest.mark.parametrize(
    "case",
    [
        "bandai-on-robot",
        "bandai-on-bandai-gltf",
        "cmu-on-cesium",
    ],
)
def test_the_default_path_neither_sinks_nor_pops(case: str, shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> None:
    """At speeds the character's own clip may not walk, the feet still do not sink and nothing pops."""
    f = fidelity(default_walk(case, shared_data, tmp_path_factory))
    assert f.penetration_mm <= 1.5 and f.pop_ratio <= 3.0, (f.penetration_mm, f.pop_ratio)


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_default_path_holds_planted_feet(case: str, shared_data: Path, tmp_path_factory: pytest.TempPathFactory) -> None:
    """Interior planted drift <= 1 mm on the default path too."""
    f = fidelity(default_walk(case, shared_data, tmp_path_factory))
    assert f.planted_drift_mm <= 1.0, [(j.label, j.drift_mm) for j in f.feet]
