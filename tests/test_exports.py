"""Exports onto the user's character, checked by the tools that will open them: the Khronos
validator and three.js for GLB, usd-core (UsdValidation, UsdSkel.Cache, UsdSkel skinning) for USD,
our own readers for what was written, and byte comparison for determinism."""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from pxr import Usd, UsdSkel, Vt
from typer.testing import CliRunner

from gaitwalk.api import load_source, load_trajectory, synthesize_trajectory
from gaitwalk.cli.app import app
from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.canonical import CanonicalClip
from gaitwalk.gaitlib.model import build_model
from gaitwalk.gaitlib.skeleton import Clip
from gaitwalk.gaitlib.synthesize import Synthesis
from gaitwalk.io.bvh import read_bvh
from gaitwalk.io.export import Character, skinned_mesh, to_character_space, write_clip
from gaitwalk.io.gltf import read_accessor, read_gltf
from gaitwalk.io.profile_file import load_profile
from nodetools import three_sample, validate
from test_usd import assert_fk_matches
from test_usd import validate as validate_usd
from walk_metrics import planted_drift

CESIUM = "CesiumMan.glb"
BANDAI = "bandai1_walk_normal_001_blender_skeleton_only.glb"
FPS = 30.0
TRAJECTORY = """\
format: gaitwalk-trajectory
version: 1
start: [1, -2]
heading: 30
segments:
  - straight: {length: 2.5, speed: 1.3}
  - arc: {angle: 70, radius: 2.5, speed: 1.2}
"""


@dataclass(frozen=True)
class Exported:
    """One synthesis onto a real character and the files written from it."""

    source: Path
    character: Character
    canon: CanonicalClip
    result: Synthesis
    glb: Path
    usda: Path
    bvh: Path

    @property
    def file_clip(self) -> Clip:
        """What we meant to write into the GLB: the motion in the character's file space."""
        return to_character_space(self.result.clip, self.character)


def synthesise(clip: Path, trajectory: Path) -> tuple[Character, CanonicalClip, Synthesis]:
    source = load_source(clip)
    assert source.asset is not None and source.placement is not None
    # Walking all the way (issue 14's start from standing would trail the path that sets off at once).
    model = build_model(source.canonical, load_profile())
    result = synthesize_trajectory(model, load_trajectory(trajectory), FPS, start_standing=False, stop=False)
    return Character(source.asset, source.placement), source.canonical, result


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("path") / "turn.yaml"
    path.write_text(TRAJECTORY)
    return path


@pytest.fixture(scope="module", params=[CESIUM, BANDAI])
def exported(request: pytest.FixtureRequest, shared_data: Path, trajectory: Path, tmp_path_factory: pytest.TempPathFactory) -> Exported:
    source = shared_data / "gltf" / request.param
    if not source.is_file():
        pytest.skip(f"{source} not available")
    character, canon, result = synthesise(source, trajectory)
    folder = tmp_path_factory.mktemp(source.stem)
    files = {suffix: folder / f"walk{suffix}" for suffix in (".glb", ".usda", ".bvh")}
    for path in files.values():
        write_clip(result.clip, path, character=character, name=source.stem)
    return Exported(source, character, canon, result, files[".glb"], files[".usda"], files[".bvh"])


def glb_json(path: Path) -> dict:
    data = path.read_bytes()
    (length,) = struct.unpack_from("<I", data, 12)
    return json.loads(data[20 : 20 + length])


# --- GLB --------------------------------------------------------------------------------------


def test_glb_onto_the_character_is_validator_clean(exported: Exported) -> None:
    issues = validate(exported.glb)["issues"]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"]


def test_glb_is_the_character_with_the_new_animation(exported: Exported) -> None:
    before, after = glb_json(exported.source), glb_json(exported.glb)
    for key in ("meshes", "materials", "textures", "images", "skins"):
        assert len(after.get(key, [])) == len(before.get(key, [])), key
    assert [n.get("name") for n in after["nodes"]] == [n.get("name") for n in before["nodes"]]
    assert [a["name"] for a in after["animations"]] == ["walk"]
    # Same skin joints and inverse bind matrices: the mesh binds to the skeleton exactly as before.
    src, out = read_gltf(exported.source), read_gltf(exported.glb)
    assert out.joint_nodes == src.joint_nodes
    for skin_before, skin_after in zip(src.document.skins, out.document.skins, strict=True):
        assert skin_after.joints == skin_before.joints
        ibm_before = read_accessor(src.document, src.buffers, skin_before.inverseBindMatrices, src.source)
        ibm_after = read_accessor(out.document, out.buffers, skin_after.inverseBindMatrices, out.source)
        np.testing.assert_array_equal(ibm_after, ibm_before)


def test_glb_walks_the_trajectory_in_the_scene(exported: Exported, trajectory: Path) -> None:
    """Read back, the joints are our synthesis in the file's space; in metres the pelvis follows the
    path on the scene's ground (Y up), scaled with the character's own size."""
    clip = read_gltf(exported.glb, fps=FPS).clip
    scale = exported.character.placement.scale
    np.testing.assert_allclose(clip.world()[1] * scale, exported.file_clip.world()[1] * scale, atol=1e-4)
    assert clip.num_frames == exported.result.clip.num_frames
    path = load_trajectory(trajectory)
    canon = exported.canon
    world = clip.world()[1] * scale
    times = clip.times[clip.times <= path.duration]
    assert np.linalg.norm(world[: len(times), canon.pelvis, [0, 2]] - path.positions_at(times), axis=1).max() < 0.25
    # On the scene's ground: the planted ankles come down as low as in the example walk.
    ankles = canon.legs[:, 2]
    assert world[:, ankles, 1].min() == pytest.approx(canon.clip.world()[1][:, ankles, 1].min(), abs=0.01)


def test_three_js_plays_the_character_where_our_fk_says(exported: Exported) -> None:
    asset = read_gltf(exported.glb, fps=FPS)
    world = asset.clip.world()[1]
    scale = exported.character.placement.scale
    frames = [0, 17, asset.clip.num_frames // 2, asset.clip.num_frames - 2]
    # Pelvis, a foot and the last joint (a hand or toe end): the chain three.js evaluates is long.
    canon = exported.canon
    for joint in (canon.pelvis, int(canon.legs[0, 2]), asset.clip.skeleton.num_joints - 1):
        sampled = three_sample(exported.glb, asset.joint_nodes[joint], "walk", [f / FPS for f in frames])
        assert [a["name"] for a in sampled["animations"]] == ["walk"]
        np.testing.assert_allclose(np.array(sampled["positions"]) * scale, world[frames, joint] * scale, atol=1e-4)


def test_planted_feet_stay_planted_in_the_exported_character(exported: Exported) -> None:
    clip = read_gltf(exported.glb, fps=FPS).clip
    legs = exported.canon.legs
    # Distances in metres: the file may be in other units, and the up rotation does not change them.
    drift = planted_drift(exported.result, legs, clip.world()[1] * exported.character.placement.scale)
    assert drift < 1e-3


def test_in_place_character_keeps_its_bob_and_loses_its_travel(exported: Exported, tmp_path: Path) -> None:
    out = tmp_path / "still.glb"
    write_clip(exported.result.clip, out, in_place=True, character=exported.character)
    canon = exported.canon
    pelvis = read_gltf(out, fps=FPS).clip.world()[1][:, canon.pelvis] * exported.character.placement.scale
    assert np.ptp(pelvis[:, [0, 2]], axis=0).max() < 1e-4
    assert np.ptp(pelvis[:, 1]) > 0.005
    assert validate(out)["issues"]["numErrors"] == 0


# --- USD --------------------------------------------------------------------------------------


def test_usd_validates_and_usdskel_fk_is_ours(exported: Exported) -> None:
    stage = Usd.Stage.Open(str(exported.usda))
    validate_usd(stage)
    frames = exported.result.clip.num_frames
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode(), stage.GetTimeCodesPerSecond()) == (0.0, frames - 1, FPS)
    assert_fk_matches(stage, f"/World/{exported.source.stem}/Skeleton", exported.result.clip, [0, 1, frames // 3, frames - 1])


def test_usd_carries_the_skinned_mesh_and_deforms_it_as_gltf_does(exported: Exported) -> None:
    """UsdSkel's skinning of the mesh we wrote equals glTF's linear blend skinning (vertex =
    Σ w · joint world · inverse bind matrix · vertex) of the character's own mesh and bind matrices
    under the same motion, mapped into our space."""
    asset = exported.character.asset
    if exported.source.name != CESIUM:
        assert skinned_mesh(exported.character) is None  # a skeleton-only file has no mesh to carry
        return
    stage = Usd.Stage.Open(str(exported.usda))
    root = UsdSkel.Root(stage.GetPrimAtPath(f"/World/{exported.source.stem}"))
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    (binding,) = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
    (target,) = binding.GetSkinningTargets()
    query = cache.GetSkelQuery(binding.GetSkeleton())

    doc = asset.document
    (mesh_node,) = [n for n in doc.nodes if n.mesh is not None]
    (primitive,) = doc.meshes[mesh_node.mesh].primitives
    skin = doc.skins[mesh_node.skin]
    vertices = read_accessor(doc, asset.buffers, primitive.attributes.POSITION, asset.source)
    joints = read_accessor(doc, asset.buffers, primitive.attributes.JOINTS_0, asset.source).astype(int)
    weights = read_accessor(doc, asset.buffers, primitive.attributes.WEIGHTS_0, asset.source)
    weights /= weights.sum(axis=1, keepdims=True)
    ibm = np.swapaxes(read_accessor(doc, asset.buffers, skin.inverseBindMatrices, asset.source).reshape(-1, 4, 4), 1, 2)
    assert np.allclose(np.linalg.svd(ibm[:, :3, :3])[1], 1.0, atol=1e-4), "the oracle below assumes rigid bind matrices"
    node_joint = [asset.joint_nodes.index(n) for n in skin.joints]
    world_rot, world_pos = exported.result.clip.world()
    up, scale = exported.character.up_rotation, exported.character.placement.scale
    for f in (0, exported.result.clip.num_frames // 2, exported.result.clip.num_frames - 1):
        points = Vt.Vec3fArray(target.GetPrim().GetAttribute("points").Get())
        assert target.ComputeSkinnedPoints(query.ComputeSkinningTransforms(f), points, f)
        # Our joint world (our space) taken into the file's space, then glTF skinning, then back.
        rot = quat.to_matrix(quat.mul(quat.inv(up), world_rot[f, node_joint]))
        pos = quat.rotate(quat.inv(up), world_pos[f, node_joint]) / scale
        skinning = np.zeros((len(node_joint), 4, 4))
        skinning[:, :3, :3], skinning[:, :3, 3], skinning[:, 3, 3] = rot, pos, 1.0
        skinning = skinning @ ibm
        homogeneous = np.concatenate([vertices, np.ones((len(vertices), 1))], axis=1)
        per_joint = np.einsum("jab,vb->vja", skinning, homogeneous)[..., :3]
        expected = np.einsum("vk,vka->va", weights, per_joint[np.arange(len(vertices))[:, None], joints])
        np.testing.assert_allclose(np.asarray(points), quat.rotate(up, expected * scale), atol=2e-5)


# --- BVH --------------------------------------------------------------------------------------


def test_bvh_travels_as_our_fk_does(exported: Exported) -> None:
    clip = read_bvh(exported.bvh).clip
    ours = exported.result.clip.world()[1]
    np.testing.assert_allclose(clip.world()[1], ours, atol=1e-4)
    pelvis = ours[:, exported.canon.pelvis]
    assert np.linalg.norm(pelvis[-1, [0, 2]] - pelvis[0, [0, 2]]) > 3.0


# --- the command line and determinism ---------------------------------------------------------


def test_cli_writes_the_character_and_the_same_bytes_twice(shared_data: Path, trajectory: Path, tmp_path: Path) -> None:
    """``gaitwalk synth --clip CesiumMan.glb`` writes CesiumMan (mesh, skin, material) walking, and
    the same inputs give the same bytes."""
    source = shared_data / "gltf" / CESIUM
    if not source.is_file():
        pytest.skip(f"{source} not available")
    out = tmp_path / "cesium.glb"
    written = []
    for _ in range(2):
        result = CliRunner().invoke(app, ["synth", "--clip", str(source), "--trajectory", str(trajectory), "-o", str(out)])
        assert result.exit_code == 0, result.output
        written.append(out.read_bytes())
    assert written[0] == written[1]
    doc = glb_json(out)
    assert len(doc["meshes"]) == 1 and len(doc["skins"]) == 1 and len(doc["materials"]) == 1
    assert not list(tmp_path.glob(".*")), "temporary files left behind"


def test_every_format_is_byte_identical_for_the_same_inputs(shared_data: Path, trajectory: Path, tmp_path: Path) -> None:
    """Two whole runs (read, prepare, synthesise, write) give byte-identical USD (every flavour) and BVH."""
    source = shared_data / "gltf" / CESIUM
    if not source.is_file():
        pytest.skip(f"{source} not available")
    suffixes = (".usda", ".usdc", ".usdz", ".bvh")
    runs = []
    for _ in range(2):
        character, _, result = synthesise(source, trajectory)
        written = {}
        for suffix in suffixes:
            out = tmp_path / f"cesium{suffix}"
            write_clip(result.clip, out, character=character, name=source.stem)
            written[suffix] = out.read_bytes()
        runs.append(written)
    for suffix in suffixes:
        assert runs[0][suffix] == runs[1][suffix], suffix
    stage = Usd.Stage.Open(str(tmp_path / "cesium.usdz"))
    assert stage.GetPrimAtPath("/World/CesiumMan/Cesium_Man").HasAPI(UsdSkel.BindingAPI)
