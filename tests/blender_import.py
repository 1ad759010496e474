"""Import one of our files into Blender (PyPI ``bpy``) headless and report what Blender made of it.

Run with a Python that has bpy (tests/test_blender.py runs it in a subprocess, so bpy and its own
numpy never enter the pytest process):

    python blender_import.py {glb|usd|bvh} FILE FPS JOINT [JOINT ...]

Prints JSON: the scene's frame range and fps, each action's frame range, the skinned meshes (mesh
objects deformed by an armature), and each named bone's world head position (Blender's Z-up
world) at the first and last frame of the armature's action.
"""

from __future__ import annotations

import json
import sys

import bpy


def main() -> None:
    kind, path, fps, *joints = sys.argv[1:]
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    if kind == "glb":
        # glTF keys are seconds: Blender turns them into frames at the scene's rate, so set ours first.
        scene.render.fps = round(float(fps))
        bpy.ops.import_scene.gltf(filepath=path)
    elif kind == "usd":
        bpy.ops.wm.usd_import(filepath=path)
    elif kind == "bvh":
        bpy.ops.import_anim.bvh(filepath=path, update_scene_fps=True, update_scene_duration=True)
    else:
        raise SystemExit(f"unknown kind {kind!r}")
    armature = next(o for o in scene.objects if o.type == "ARMATURE")
    action = armature.animation_data.action
    first, last = (round(f) for f in action.frame_range)
    positions: dict[str, list[list[float]]] = {name: [] for name in joints}
    for frame in (first, last):
        scene.frame_set(frame)
        bpy.context.view_layer.update()
        for name in joints:
            bone = armature.pose.bones[name]
            positions[name].append(list(armature.matrix_world @ bone.head))
    skinned = [
        o.name for o in scene.objects if o.type == "MESH" and any(m.type == "ARMATURE" and m.object == armature for m in o.modifiers)
    ]
    report = {
        "frame_start": scene.frame_start,
        "frame_end": scene.frame_end,
        "fps": scene.render.fps / scene.render.fps_base,
        "actions": {a.name: list(a.frame_range) for a in bpy.data.actions},
        "action": action.name,
        "action_range": [first, last],
        "skinned_meshes": skinned,
        "positions": positions,
    }
    sys.stdout.write("\nGAITWALK-REPORT " + json.dumps(report) + "\n")


main()
