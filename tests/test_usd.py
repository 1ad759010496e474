"""USD writer and reader, checked against usd-core itself: its validators, UsdSkel's own FK and
skinning, and scipy for rotations."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Usd, UsdGeom, UsdSkel, UsdValidation, Vt
from scipy.spatial.transform import Rotation

from gaitwalk.gaitlib.skeleton import Clip, Skeleton
from gaitwalk.io.errors import InputError
from gaitwalk.io.usd import SkinnedMesh, list_skeletons, read_usd, write_usd, write_usd_crowd

SUFFIXES = [".usda", ".usdc", ".usdz"]


def chain_clip(frames: int = 24, fps: float = 30.0, seed: int = 0) -> Clip:
    """A 5-joint skeleton (a chain plus a branch) with awkward names, tilted rest rotations and a travelling root."""
    rng = np.random.default_rng(seed)
    names = ("mixamorig:Hips", "Spine 1", "mixamorig:Spine", "Head/Top", "Left Leg")
    parents = np.array([-1, 0, 1, 2, 0])
    offsets = np.array([[0.0, 0.9, 0.0], [0.0, 0.1, 0.02], [0.0, 0.25, 0.0], [0.01, 0.2, 0.0], [0.1, -0.05, 0.0]])
    rest = Rotation.from_rotvec(rng.normal(scale=0.6, size=(5, 3))).as_quat()
    t = np.arange(frames) / fps
    # Smooth rotations about varying axes so the clip is hemisphere-continuous and non-trivial.
    rotvec = 0.5 * np.sin(2 * np.pi * t[:, None, None] * (1 + np.arange(5))[None, :, None] / 2 + rng.normal(size=(1, 5, 3)))
    local = (Rotation.from_rotvec(rotvec.reshape(-1, 3)) * Rotation.from_quat(np.repeat(rest[None], frames, 0).reshape(-1, 4))).as_quat()
    root = np.stack((0.3 * t, 0.9 + 0.02 * np.sin(4 * np.pi * t), 1.3 * t), axis=1)
    return Clip(Skeleton(names, parents, offsets, rest), fps, local.reshape(frames, 5, 4), root)


def tree_clip(joints: int = 21, frames: int = 90, fps: float = 60.0, seed: int = 1) -> Clip:
    """A larger random tree with animated translations on some non-root joints."""
    rng = np.random.default_rng(seed)
    parents = np.array([-1] + [int(rng.integers(0, j)) for j in range(1, joints)])
    skeleton = Skeleton(
        tuple(f"joint {j}" for j in range(joints)), parents, rng.normal(scale=0.2, size=(joints, 3)), Rotation.random(joints, rng).as_quat()
    )
    base = Rotation.from_quat(np.tile(Rotation.random(joints, rng).as_quat(), (frames, 1)))
    rot = base * Rotation.from_rotvec(0.02 * np.cumsum(rng.normal(size=(frames, joints, 3)), axis=0).reshape(-1, 3))
    rotations = rot.as_quat().reshape(frames, joints, 4)
    translations = np.broadcast_to(skeleton.rest_offsets, (frames, joints, 3)).copy()
    translations[:, 0] = rng.normal(size=3) + np.cumsum(0.01 * rng.normal(size=(frames, 3)), axis=0)
    translations[:, 5] += 0.05 * np.sin(np.arange(frames) / 10)[:, None]
    return Clip(skeleton, fps, rotations, translations[:, 0], translations)


def validate(stage: Usd.Stage) -> None:
    """No validation errors; warnings are printed (and none are expected either)."""
    context = UsdValidation.ValidationContext(UsdValidation.ValidationRegistry().GetOrLoadAllValidators())
    issues = context.Validate(stage)
    for issue in issues:
        print("usd validation:", issue.GetType(), issue.GetMessage())
    assert not [i for i in issues if i.GetType() == UsdValidation.ValidationErrorType.Error]
    assert not issues


def skel_query(stage: Usd.Stage, path: str) -> UsdSkel.SkeletonQuery:
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath(path))
    assert skel, f"no Skeleton at {path}"
    query = UsdSkel.Cache().GetSkelQuery(skel)
    assert query and query.GetAnimQuery()
    return query


def assert_fk_matches(stage: Usd.Stage, skeleton_path: str, clip: Clip, frames: list[int]) -> None:
    """UsdSkel's joint world transforms equal our FK: positions within 1e-5 m, rotations within 1e-5 (scipy matrices)."""
    query = skel_query(stage, skeleton_path)
    world_rot, world_pos = clip.world()
    for f in frames:
        m = np.asarray(query.ComputeJointWorldTransforms(UsdGeom.XformCache(Usd.TimeCode(f))))
        np.testing.assert_allclose(m[:, 3, :3], world_pos[f], atol=1e-5)
        # USD matrices are row-vector: the upper 3x3 is the transpose of the column-vector rotation.
        np.testing.assert_allclose(np.swapaxes(m[:, :3, :3], 1, 2), Rotation.from_quat(world_rot[f]).as_matrix(), atol=1e-5)


def open_stage(path: Path) -> Usd.Stage:
    stage = Usd.Stage.Open(str(path))
    assert stage
    return stage


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("make", [chain_clip, tree_clip])
def test_written_stage_validates_and_matches_our_fk(tmp_path: Path, suffix: str, make) -> None:
    clip = make()
    path = tmp_path / f"walk{suffix}"
    write_usd(clip, path, name="Walker")
    stage = open_stage(path)
    validate(stage)
    assert_fk_matches(stage, "/World/Walker/Skeleton", clip, [0, 1, clip.num_frames // 2, clip.num_frames - 1])
    # Rest pose: bindTransforms are world rest matrices, restTransforms local ones.
    rest_rot, rest_pos = clip.skeleton.rest_pose()
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Walker/Skeleton"))
    bind = np.asarray(skel.GetBindTransformsAttr().Get())
    np.testing.assert_allclose(bind[:, 3, :3], rest_pos, atol=1e-9)
    np.testing.assert_allclose(np.swapaxes(bind[:, :3, :3], 1, 2), Rotation.from_quat(rest_rot).as_matrix(), atol=1e-9)
    rest = np.asarray(skel.GetRestTransformsAttr().Get())
    np.testing.assert_allclose(rest[:, 3, :3], clip.skeleton.rest_offsets, atol=1e-9)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_stage_layout_and_metadata(tmp_path: Path, suffix: str) -> None:
    clip = chain_clip(frames=24, fps=30.0)
    path = tmp_path / f"walk{suffix}"
    write_usd(clip, path)
    stage = open_stage(path)
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == 30.0
    assert stage.GetFramesPerSecond() == 30.0
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0.0, 23.0)
    assert stage.GetDefaultPrim().GetPath() == "/World"
    root = stage.GetPrimAtPath("/World/Character")
    assert root.IsA(UsdSkel.Root) and root.HasAPI(UsdSkel.BindingAPI)
    assert UsdSkel.BindingAPI(root).GetSkeletonRel().GetTargets() == ["/World/Character/Skeleton"]
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/World/Character/Skeleton"))
    assert list(skel.GetJointsAttr().Get()) == [
        "mixamorig_Hips",
        "mixamorig_Hips/Spine_1",
        "mixamorig_Hips/Spine_1/mixamorig_Spine",
        "mixamorig_Hips/Spine_1/mixamorig_Spine/Head_Top",
        "mixamorig_Hips/Left_Leg",
    ]
    assert list(skel.GetJointNamesAttr().Get()) == list(clip.skeleton.names)
    assert UsdSkel.BindingAPI(skel.GetPrim()).GetAnimationSourceRel().GetTargets() == ["/World/Character/Animation"]
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/World/Character/Animation"))
    assert anim.GetTranslationsAttr().GetTypeName() == "float3[]"
    assert anim.GetRotationsAttr().GetTypeName() == "quatf[]"
    assert anim.GetScalesAttr().GetTypeName() == "half3[]"
    assert anim.GetTranslationsAttr().GetTimeSamples() == [float(f) for f in range(24)]
    np.testing.assert_array_equal(np.asarray(anim.GetScalesAttr().Get()), np.ones((5, 3)))
    # Gf.Quatf is wxyz; check one authored value against our xyzw data through the scalar API.
    q = anim.GetRotationsAttr().Get(7)[2]
    np.testing.assert_allclose([*q.GetImaginary(), q.GetReal()], clip.rotations[7, 2], atol=1e-7)


@pytest.mark.parametrize("suffix", SUFFIXES)
@pytest.mark.parametrize("make", [chain_clip, tree_clip])
def test_read_round_trip(tmp_path: Path, suffix: str, make) -> None:
    clip = make()
    path = tmp_path / f"walk{suffix}"
    write_usd(clip, path)
    back = read_usd(path)
    assert back.skeleton.names == clip.skeleton.names
    np.testing.assert_array_equal(back.skeleton.parents, clip.skeleton.parents)
    assert back.fps == clip.fps and back.num_frames == clip.num_frames
    np.testing.assert_allclose(back.skeleton.rest_offsets, clip.skeleton.rest_offsets, atol=1e-12)
    # The rest pose is stored in double precision; the motion in float32.
    np.testing.assert_allclose(np.abs(np.sum(back.skeleton.rest_rotations * clip.skeleton.rest_rotations, -1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(back.world()[1], clip.world()[1], atol=2e-6)
    np.testing.assert_allclose(np.abs(np.sum(back.rotations * clip.rotations, -1)), 1.0, atol=1e-6)
    # Only the tree clip animates non-root translations.
    assert (back.joint_translations is None) == (clip.joint_translations is None)


def test_reader_skeleton_choice_and_errors(tmp_path: Path) -> None:
    clips = [chain_clip(seed=0), tree_clip(frames=30, fps=30.0)]
    path = tmp_path / "two.usda"
    write_usd_crowd(clips, ["a", "b"], path)
    assert list_skeletons(path) == ["/World/a/Skeleton", "/World/b/Skeleton"]
    assert read_usd(path).skeleton.names == clips[0].skeleton.names
    assert read_usd(path, skeleton_path="/World/b/Skeleton").skeleton.names == clips[1].skeleton.names
    with pytest.raises(InputError, match=r"two\.usda:/World/a: no Skeleton prim"):
        read_usd(path, skeleton_path="/World/a")
    with pytest.raises(InputError, match="no Skeleton prim"):
        read_usd(path, skeleton_path="not a path")
    with pytest.raises(InputError, match="no such file"):
        read_usd(tmp_path / "missing.usda")
    garbage = tmp_path / "garbage.usda"
    garbage.write_text('#usda 1.0\ndef Xform "A" {\n  float x = \n')
    with pytest.raises(InputError, match=r"garbage\.usda: usd-core cannot open"):
        read_usd(garbage)
    # A skeleton without animation: an error for read_usd, still listed.
    stage = Usd.Stage.CreateInMemory()
    UsdSkel.Root.Define(stage, "/R")
    skel = UsdSkel.Skeleton.Define(stage, "/R/Skel")
    skel.CreateJointsAttr(["a"])
    skel.CreateRestTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1.0)]))
    skel.CreateBindTransformsAttr(Vt.Matrix4dArray([Gf.Matrix4d(1.0)]))
    static = tmp_path / "static.usda"
    stage.GetRootLayer().Export(str(static))
    assert list_skeletons(static) == ["/R/Skel"]
    with pytest.raises(InputError, match="no Skeleton with a bound SkelAnimation"):
        read_usd(static)
    with pytest.raises(InputError, match="/R/Skel: the Skeleton has no bound SkelAnimation"):
        read_usd(static, skeleton_path="/R/Skel")


def edited(tmp_path: Path, edit) -> Path:
    """A written chain clip after ``edit(stage)`` has changed it in place."""
    path = tmp_path / "edited.usda"
    write_usd(chain_clip(), path)
    stage = Usd.Stage.Open(str(path))
    edit(stage)
    stage.GetRootLayer().Save()
    return path


def test_reader_reports_what_usdskel_would_reject(tmp_path: Path) -> None:
    skel_path, anim_path = "/World/Character/Skeleton", "/World/Character/Animation"
    # UsdSkel ignores an animation without scales and silently shows the rest pose: an error for us.
    path = edited(tmp_path, lambda stage: stage.GetPrimAtPath(anim_path).RemoveProperty("scales"))
    with pytest.raises(InputError, match=f"{anim_path}: UsdSkel cannot evaluate this SkelAnimation"):
        read_usd(path)
    path = edited(
        tmp_path,
        lambda stage: (
            UsdSkel.Skeleton(stage.GetPrimAtPath(skel_path)).GetRestTransformsAttr().Set(Vt.Matrix4dArray([Gf.Matrix4d(1.0)] * 4))
        ),
    )
    with pytest.raises(InputError, match=r"first: /World/Character/Skeleton: restTransforms has 4 matrices for 5 joints"):
        read_usd(path)
    with pytest.raises(InputError, match=f"{skel_path}: restTransforms has 4 matrices"):
        read_usd(path, skeleton_path=skel_path)
    # Without usable jointNames the reader falls back to the joint paths' last elements.
    path = edited(tmp_path, lambda stage: stage.GetPrimAtPath(skel_path).RemoveProperty("jointNames"))
    assert read_usd(path).skeleton.names == ("mixamorig_Hips", "Spine_1", "mixamorig_Spine", "Head_Top", "Left_Leg")


def test_reader_rejects_scaled_joints(tmp_path: Path) -> None:
    scales = np.ones((5, 3), dtype=np.float16)
    scales[3] = 2.0
    path = edited(
        tmp_path,
        lambda stage: (
            UsdSkel.Animation(stage.GetPrimAtPath("/World/Character/Animation")).GetScalesAttr().Set(Vt.Vec3hArray.FromNumpy(scales))
        ),
    )
    with pytest.raises(InputError, match="'mixamorig_Hips/Spine_1/mixamorig_Spine/Head_Top' has scale or shear"):
        read_usd(path)


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_output_is_deterministic(tmp_path: Path, suffix: str) -> None:
    clip = tree_clip()
    mesh = chain_mesh(clip.skeleton)
    outputs = []
    for d in ("one", "two"):
        (tmp_path / d).mkdir()
        write_usd(clip, tmp_path / d / f"walk{suffix}", mesh=mesh)
        outputs.append((tmp_path / d / f"walk{suffix}").read_bytes())
    assert outputs[0] == outputs[1]
    assert len(outputs[0]) > 10_000


def test_failed_write_leaves_existing_target_untouched(tmp_path: Path) -> None:
    clip = chain_clip()
    target = tmp_path / "walk.usdc"
    write_usd(clip, target)
    before = target.read_bytes()
    # The mesh names joint 7 of a 5-joint skeleton: the writer fails part-way through authoring.
    bad = SkinnedMesh(
        points=np.zeros((3, 3)),
        face_vertex_counts=np.array([3]),
        face_vertex_indices=np.array([0, 1, 2]),
        joint_indices=np.array([[0], [1], [7]]),
        joint_weights=np.ones((3, 1)),
    )
    with pytest.raises(ValueError, match="joint index 7 out of range"):
        write_usd(clip, target, mesh=bad, in_place=True)
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["walk.usdc"]  # no temporary file left behind
    # The target is a directory: the final rename fails and the temporary file is removed.
    (tmp_path / "dir.usda").mkdir()
    with pytest.raises(OSError):
        write_usd(clip, tmp_path / "dir.usda")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dir.usda", "walk.usdc"]


@pytest.mark.parametrize("suffix", [".usda", ".usdz"])
def test_in_place_removes_horizontal_root_travel(tmp_path: Path, suffix: str) -> None:
    clip = chain_clip()
    path = tmp_path / f"in_place{suffix}"
    write_usd(clip, path, in_place=True)
    stage = open_stage(path)
    validate(stage)
    query = skel_query(stage, "/World/Character/Skeleton")
    root = np.stack([np.asarray(query.ComputeJointWorldTransforms(UsdGeom.XformCache(f)))[0, 3, :3] for f in range(clip.num_frames)])
    travelled = clip.root_translation
    np.testing.assert_allclose(root[:, [0, 2]], np.broadcast_to(travelled[0, [0, 2]], (clip.num_frames, 2)), atol=1e-6)
    np.testing.assert_allclose(root[:, 1], travelled[:, 1], atol=1e-6)  # the vertical bounce stays
    assert np.ptp(travelled[:, 2]) > 0.9  # the source really travels
    # Everything else is unchanged relative to the root.
    back = read_usd(path)
    np.testing.assert_allclose(back.world()[1] - back.root_translation[:, None], clip.world()[1] - travelled[:, None], atol=2e-6)


@pytest.mark.parametrize("share", [True, False])
def test_crowd_validates_and_every_agent_matches(tmp_path: Path, share: bool) -> None:
    clips = [chain_clip(seed=0), chain_clip(seed=0, frames=40), tree_clip(frames=24, fps=30.0)]
    # Agent 1 shares agent 0's skeleton but moves differently; agent 2 has its own skeleton.
    clips[1] = Clip(clips[0].skeleton, 30.0, clips[1].rotations[::-1], clips[1].root_translation + np.array([2.0, 0.0, 0.0]))
    names = ["agent 0", "agent:1", "agent 2"]
    path = tmp_path / "crowd.usda"
    write_usd_crowd(clips, names, path, share_skeletons=share)
    stage = open_stage(path)
    validate(stage)
    assert stage.GetEndTimeCode() == 39.0
    agents = ["/World/agent_0", "/World/agent_1", "/World/agent_2"]
    assert list_skeletons(path) == [f"{a}/Skeleton" for a in agents]
    for agent, clip in zip(agents, clips, strict=True):
        assert_fk_matches(stage, f"{agent}/Skeleton", clip, [0, 5, clip.num_frames - 1])
        back = read_usd(path, skeleton_path=f"{agent}/Skeleton")
        assert back.num_frames == clip.num_frames
        np.testing.assert_allclose(back.world()[1], clip.world()[1], atol=2e-6)
    # Sharing: one class prim per distinct skeleton, referenced by its agents.
    classes = [str(p.GetPath()) for p in stage.GetPseudoRoot().GetAllChildren() if p.IsAbstract()]
    assert classes == (["/_Character0", "/_Character1"] if share else [])


def chain_mesh(skeleton: Skeleton) -> SkinnedMesh:
    """One quad per joint around its rest position, weighted 0.75 to the joint and 0.25 to its parent."""
    _, rest_pos = skeleton.rest_pose()
    corners = np.array([[-0.05, 0.0, -0.05], [0.05, 0.0, -0.05], [0.05, 0.0, 0.05], [-0.05, 0.0, 0.05]])
    points = (rest_pos[:, None] + corners[None]).reshape(-1, 3)
    j = np.repeat(np.arange(skeleton.num_joints), 4)
    parent = np.maximum(skeleton.parents[j], 0)
    return SkinnedMesh(
        points=points,
        face_vertex_counts=np.full(skeleton.num_joints, 4),
        face_vertex_indices=np.arange(points.shape[0]),
        joint_indices=np.stack((j, parent), axis=1),
        joint_weights=np.tile([0.75, 0.25], (points.shape[0], 1)),
        normals=np.tile([0.0, 1.0, 0.0], (points.shape[0], 1)),
        name="Body",
    )


@pytest.mark.parametrize("suffix", SUFFIXES)
def test_skinned_mesh_is_bound_and_deforms_like_our_lbs(tmp_path: Path, suffix: str) -> None:
    clip = chain_clip()
    mesh = chain_mesh(clip.skeleton)
    path = tmp_path / f"skinned{suffix}"
    write_usd(clip, path, mesh=mesh)
    stage = open_stage(path)
    validate(stage)
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/World/Character"))
    assert cache.Populate(root, Usd.PrimDefaultPredicate)
    bindings = cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate)
    assert len(bindings) == 1
    assert bindings[0].GetSkeleton().GetPath() == "/World/Character/Skeleton"
    targets = bindings[0].GetSkinningTargets()
    assert [t.GetPrim().GetPath() for t in targets] == ["/World/Character/Body"]
    skinning = targets[0]
    assert skinning.HasJointInfluences() and skinning.GetNumInfluencesPerComponent() == 2
    # UsdSkel's LBS against ours: p' = sum_i w_i * world_i(t) * bind_i^-1 * p.
    query = cache.GetSkelQuery(bindings[0].GetSkeleton())
    rest_rot, rest_pos = clip.skeleton.rest_pose()
    world_rot, world_pos = clip.world()
    for f in (0, 11, 23):
        xforms = query.ComputeSkinningTransforms(f)
        points = Vt.Vec3fArray.FromNumpy(mesh.points.astype(np.float32))
        assert skinning.ComputeSkinnedPoints(xforms, points, f)
        local = (
            Rotation.from_quat(rest_rot[mesh.joint_indices].reshape(-1, 4))
            .inv()
            .apply((mesh.points[:, None] - rest_pos[mesh.joint_indices]).reshape(-1, 3))
        )
        moved = Rotation.from_quat(world_rot[f][mesh.joint_indices].reshape(-1, 4)).apply(local).reshape(-1, 2, 3)
        moved += world_pos[f][mesh.joint_indices]
        expected = np.sum(mesh.joint_weights[..., None] * moved, axis=1)
        np.testing.assert_allclose(np.asarray(points), expected, atol=1e-5)
        assert np.abs(expected - mesh.points).max() > 0.1  # the mesh really moves


def test_skinned_mesh_rejects_bad_arrays() -> None:
    with pytest.raises(ValueError, match="weights must sum to 1"):
        SkinnedMesh(np.zeros((3, 3)), np.array([3]), np.arange(3), np.zeros((3, 1), int), np.array([[0.5], [1.0], [1.0]]))
    with pytest.raises(ValueError, match="face_vertex_indices"):
        SkinnedMesh(np.zeros((3, 3)), np.array([3]), np.array([0, 1, 3]), np.zeros((3, 1), int), np.ones((3, 1)))
    with pytest.raises(ValueError, match="not a valid USD prim name"):
        SkinnedMesh(np.zeros((3, 3)), np.array([3]), np.arange(3), np.zeros((3, 1), int), np.ones((3, 1)), name="my mesh")


def test_writer_rejects_bad_arguments(tmp_path: Path) -> None:
    clip = chain_clip()
    with pytest.raises(ValueError, match="must end in one of"):
        write_usd(clip, tmp_path / "walk.usd.txt")
    with pytest.raises(ValueError, match="share one fps"):
        write_usd_crowd([clip, chain_clip(fps=24.0)], ["a", "b"], tmp_path / "c.usda")
    with pytest.raises(ValueError, match="duplicate agent names"):
        write_usd_crowd([clip, clip], ["a", "a"], tmp_path / "c.usda")
    assert not os.listdir(tmp_path)
