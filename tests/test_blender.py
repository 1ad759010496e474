"""Blender (PyPI ``bpy``) imports our GLB, USD and BVH files: the right frame range, and the
character travelling where our own FK says, in Blender's Z-up world ((x, y, z) → (x, −z, y)).

bpy pins its own numpy (below 2), so it lives in an interpreter of its own: $GAITWALK_BPY_PYTHON
(.ci/run installs one), else this interpreter when it has bpy. Each import runs
tests/blender_import.py in a fresh process; without bpy the tests skip.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gaitwalk.api import load_source, load_trajectory, synthesize_trajectory
from gaitwalk.gaitlib.model import build_model
from gaitwalk.gaitlib.synthesize import Synthesis
from gaitwalk.io.export import Character, to_character_space, write_clip
from gaitwalk.io.profile_file import load_profile

SCRIPT = Path(__file__).resolve().parent / "blender_import.py"
FPS = 30.0
TRAJECTORY = """\
format: gaitwalk-trajectory
version: 1
segments:
  - straight: {length: 3, speed: 1.3}
  - arc: {angle: 90, radius: 2, speed: 1.2}
"""
KINDS = {".glb": "glb", ".usdc": "usd", ".usda": "usd", ".bvh": "bvh"}


def bpy_python() -> str:
    python = os.environ.get("GAITWALK_BPY_PYTHON")
    if python:
        return python
    if importlib.util.find_spec("bpy") is not None:
        return sys.executable
    pytest.skip("bpy is not installed (set GAITWALK_BPY_PYTHON to a Python that has it)")


def blender_import(path: Path, joint: str) -> dict[str, Any]:
    """What Blender makes of ``path``: frame range, actions, skinned meshes, ``joint``'s world path."""
    proc = subprocess.run(
        [bpy_python(), str(SCRIPT), KINDS[path.suffix], str(path), str(FPS), joint],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    line = next(line for line in proc.stdout.splitlines() if line.startswith("GAITWALK-REPORT "))
    report: dict[str, Any] = json.loads(line.removeprefix("GAITWALK-REPORT "))
    return report


def blender_axes(p: np.ndarray) -> np.ndarray:
    """Our Y-up world in Blender's Z-up one."""
    return np.stack([p[..., 0], -p[..., 2], p[..., 1]], axis=-1)


@pytest.fixture(scope="module")
def trajectory(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("path") / "turn.yaml"
    path.write_text(TRAJECTORY)
    return path


def synthesise(clip: Path | None, trajectory: Path) -> tuple[Synthesis, Character | None, int]:
    source = load_source(clip)
    result = synthesize_trajectory(build_model(source.canonical, load_profile()), load_trajectory(trajectory), FPS)
    character = Character(source.asset, source.placement) if source.asset is not None and source.placement is not None else None
    return result, character, source.canonical.pelvis


def check(path: Path, result: Synthesis, world: np.ndarray, joint: str, *, skinned: bool) -> None:
    """Blender's frame range is our frame count, and ``joint`` is where ``world`` (F, 3) puts it."""
    report = blender_import(path, joint)
    frames = result.clip.num_frames
    first, last = report["action_range"]
    assert last - first + 1 == frames, report
    if path.suffix.startswith(".usd"):
        # The USD importer sets the scene's range from the stage's start and end time codes.
        assert (report["frame_start"], report["frame_end"]) == (0, frames - 1)
    start, end = np.array(report["positions"][joint])
    np.testing.assert_allclose(start, blender_axes(world[0]), atol=1e-3)
    np.testing.assert_allclose(end, blender_axes(world[-1]), atol=1e-3)
    travel = float(np.linalg.norm(world[-1] - world[0]))
    assert float(np.linalg.norm(end - start)) == pytest.approx(travel, abs=1e-3)
    assert travel > 3.0
    assert bool(report["skinned_meshes"]) == skinned, report


@pytest.mark.parametrize("suffix", [".glb", ".usdc", ".bvh"])
def test_blender_imports_the_bundled_walk(suffix: str, trajectory: Path, tmp_path: Path) -> None:
    bpy_python()
    result, _, pelvis = synthesise(None, trajectory)
    path = tmp_path / f"walk{suffix}"
    write_clip(result.clip, path)
    name = result.clip.skeleton.names[pelvis]
    # Our skeleton-only GLB carries a bone mesh skinned to the joints; USD and BVH carry joints only.
    check(path, result, result.clip.world()[1][:, pelvis], name, skinned=suffix == ".glb")


@pytest.mark.parametrize("suffix", [".glb", ".usda"])
def test_blender_imports_the_character(suffix: str, shared_data: Path, trajectory: Path, tmp_path: Path) -> None:
    bpy_python()
    source = shared_data / "gltf" / "CesiumMan.glb"
    if not source.is_file():
        pytest.skip(f"{source} not available")
    result, character, pelvis = synthesise(source, trajectory)
    assert character is not None
    path = tmp_path / f"cesium{suffix}"
    write_clip(result.clip, path, character=character, name=source.stem)
    # The GLB is in the file's space, the USD in ours; for CesiumMan (Y up, metres) they agree.
    clip = to_character_space(result.clip, character) if suffix == ".glb" else result.clip
    check(path, result, clip.world()[1][:, pelvis], result.clip.skeleton.names[pelvis], skinned=True)


@pytest.mark.parametrize(
    ("clip", "character", "suffix"),
    [
        ("bvh/cmu_131_01_start_walk_stop_maxfriendly.bvh", "gltf/CesiumMan.glb", ".glb"),
        ("bvh/cmu_131_01_start_walk_stop_maxfriendly.bvh", "gltf/CesiumMan.glb", ".usda"),
        ("bvh/bandai1_walk_normal_001.bvh", "gltf/RobotExpressive.glb", ".glb"),
        ("bvh/bandai1_walk_normal_001.bvh", "gltf/bandai1_walk_normal_001_blender_skeleton_only.glb", ".glb"),
        ("bvh/bandai1_walk_normal_001.bvh", "gltf/RobotExpressive.glb", ".bvh"),
    ],
)
def test_blender_imports_a_character_another_clip_drives(
    clip: str, character: str, suffix: str, shared_data: Path, trajectory: Path, tmp_path: Path
) -> None:
    """The character (not the clip's skeleton) walking: its own pelvis travels where our FK says."""
    from gaitwalk.api import drive, load_character

    bpy_python()
    clip_path, character_path = shared_data / clip, shared_data / character
    if not clip_path.is_file() or not character_path.is_file():
        pytest.skip("shared clips not available")
    target = load_character(character_path)
    source = drive(load_source(clip_path), target)
    model = build_model(source.canonical, load_profile())
    result = synthesize_trajectory(model, load_trajectory(trajectory), FPS)
    from gaitwalk.gaitlib.synthesize import character_motion

    motion = character_motion(model, result, "pelvis")
    placement = target.placed.placement
    actor = Character(target.file.asset, placement, target.file.mesh)
    path = tmp_path / f"walk{suffix}"
    write_clip(motion, path, character=actor, name=character_path.stem)
    # The GLB is in the character file's space (its units: Blender reads them as metres); USD and BVH in ours.
    clip_world = to_character_space(motion, actor).world()[1] if suffix == ".glb" else motion.world()[1]
    pelvis = source.canonical.clip.skeleton.names[source.canonical.pelvis]
    scale = placement.scale if suffix == ".glb" else 1.0
    report = blender_import(path, pelvis)
    start, end = (np.array(p) * scale for p in report["positions"][pelvis])
    np.testing.assert_allclose(start, blender_axes(clip_world[0, source.canonical.pelvis]) * scale, atol=1e-3)
    np.testing.assert_allclose(end, blender_axes(clip_world[-1, source.canonical.pelvis]) * scale, atol=1e-3)
    assert report["action_range"][1] - report["action_range"][0] + 1 == motion.num_frames
    assert bool(report["skinned_meshes"]) == (suffix != ".bvh" and "skeleton_only" not in character)
