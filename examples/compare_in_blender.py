"""Look at a synthesized walk beside the clip it came from: Blender renders both, frame by frame.

Run with a Python that has Blender's ``bpy`` (PyPI's pins numpy below 2, so it lives in a venv of
its own, as .ci/run makes one)::

    .venv-ci/blender/bin/python examples/compare_in_blender.py OUT.png \\
        source=take.bvh@558,582,606 ours=walk.bvh@60,66,72

Each ``LABEL=FILE[@FRAME,...]`` (BVH, GLB or glTF) is imported by Blender's own importer and
drawn as one row of the sheet, a column per frame (Blender's frame numbers; six frames spread over
the animation when none are given). A skeleton without a mesh gets a rod per bone so the workbench
engine draws it; a skinned character draws as itself. The camera looks at the pelvis from the
walker's left, its distance and height set by how tall the character is (the extent of the
meshes its skeleton moves at the first frame, else of its bones), so rows compare poses whatever
the units, the proportions or the place: framed by the pelvis height (a human's stature is about
twice it), RobotExpressive, its pelvis 1.26 m up a body 3.95 m tall, stood with its head out of
the frame. It looks as high as the pelvis is then (on raised ground too: a ramp, a stair): a
high-stepping leg, a lunge or a locked knee shows at once.
"""

from __future__ import annotations

import sys
from pathlib import Path

import bpy
import numpy as np
from mathutils import Vector

RESOLUTION = 360
PELVIS_NAMES = ("hips", "pelvis", "skeleton_torso_joint_1", "root")


def import_file(path: str) -> tuple[bpy.types.Object, list[bpy.types.Object]]:
    """The armature Blender makes of ``path`` and every object the import added."""
    before = set(bpy.data.objects)
    if path.lower().endswith(".bvh"):
        bpy.ops.import_anim.bvh(filepath=path, rotate_mode="NATIVE", axis_forward="-Z", axis_up="Y")
    else:
        bpy.ops.import_scene.gltf(filepath=path)
    added = [o for o in bpy.data.objects if o not in before]
    return next(o for o in added if o.type == "ARMATURE"), added


def add_rods(armature: bpy.types.Object, radius: float) -> list[bpy.types.Object]:
    """A cylinder along each bone, parented to it, unless a mesh is skinned to ``armature``."""
    if any(o.type == "MESH" and o.find_armature() == armature for o in bpy.data.objects):
        return []
    rods = []
    for bone in armature.data.bones:
        if bone.length < 1e-6:
            continue
        bpy.ops.mesh.primitive_cylinder_add(radius=radius, depth=bone.length, vertices=8)
        rod = bpy.context.active_object
        rod.parent, rod.parent_type, rod.parent_bone = armature, "BONE", bone.name
        # A bone-parented child sits at the bone's tail, the bone's Y running head to tail.
        rod.matrix_parent_inverse.identity()
        rod.rotation_euler = (np.pi / 2, 0.0, 0.0)
        rod.location = (0.0, -bone.length / 2, 0.0)
        rods.append(rod)
    return rods


def pelvis_at(armature: bpy.types.Object, frame: int) -> Vector:
    bpy.context.scene.frame_set(frame)
    bones = armature.pose.bones
    bone = next((b for name in PELVIS_NAMES for b in bones if b.name.lower().endswith(name)), bones[0])
    return armature.matrix_world @ bone.head


def hip_axis(armature: bpy.types.Object, frame: int) -> Vector:
    """Across the hips at ``frame``: between the two children of the pelvis furthest apart (for a
    walk in place, whose travel says nothing of where it faces)."""
    pelvis_at(armature, frame)
    bones = armature.pose.bones
    pelvis = next((b for name in PELVIS_NAMES for b in bones if b.name.lower().endswith(name)), bones[0])
    heads = [armature.matrix_world @ b.head for b in pelvis.children] or [Vector((0.0, 0.0, 0.0))]
    a, b = max(((p, q) for p in heads for q in heads), key=lambda pq: (pq[0] - pq[1]).xy.length)
    across = Vector((a.x - b.x, a.y - b.y, 0.0))
    return across.normalized() if across.length > 0.0 else Vector((1.0, 0.0, 0.0))


def stature(armature: bpy.types.Object, parts: list[bpy.types.Object], frame: int) -> float:
    """How tall the character is at ``frame``: the vertical extent of the meshes among ``parts``
    that ``armature`` moves, skinned or carried by a bone (a character's head reaches above its
    last bone; an icosphere 2 m across that the glTF importer adds, moved by nothing, is not one),
    else of its bones."""
    bpy.context.scene.frame_set(frame)
    depsgraph = bpy.context.evaluated_depsgraph_get()

    def moved(o: bpy.types.Object) -> bool:
        carrier = o.parent
        while carrier is not None and carrier != armature:
            carrier = carrier.parent
        return o.find_armature() == armature or carrier == armature

    shown = [o.evaluated_get(depsgraph) for o in parts if o.type == "MESH" and moved(o)]
    heights = [(o.matrix_world @ Vector(corner)).z for o in shown for corner in o.bound_box]
    if not heights:
        heights = [(armature.matrix_world @ end).z for bone in armature.pose.bones for end in (bone.head, bone.tail)]
    return max(heights) - min(heights)


def render_row(label: str, path: str, frames: list[int] | None, out: Path, camera: bpy.types.Object) -> list[Path]:
    scene = bpy.context.scene
    armature, added = import_file(path)
    action = armature.animation_data.action if armature.animation_data else None
    first, last = (int(action.frame_range[0]), int(action.frame_range[1])) if action else (1, 1)
    height = max(pelvis_at(armature, first).z, 1e-3)
    tall = max(stature(armature, added, first), height)
    added += add_rods(armature, 0.025 * height)
    bpy.ops.mesh.primitive_plane_add(size=200 * height)
    floor = bpy.context.active_object
    floor.color = (0.6, 0.6, 0.6, 1.0)
    added.append(floor)
    pngs = []
    for frame in frames or [int(f) for f in np.linspace(first, last, 6)]:
        # Heading from the pelvis's travel over a third of a second either side.
        ahead, behind = pelvis_at(armature, min(frame + 10, last)), pelvis_at(armature, max(frame - 10, first))
        forward = Vector((ahead.x - behind.x, ahead.y - behind.y, 0.0))
        side = Vector((-forward.y, forward.x, 0.0)).normalized() if forward.length > 0.05 * height else hip_axis(armature, frame)
        # As high as the pelvis is over the same window less its bob (on raised ground, a stair or
        # a ramp, the body is that much higher than on the flat ground of the first frame).
        window = range(max(frame - 10, first), min(frame + 10, last) + 1)
        raised = float(np.mean([pelvis_at(armature, f).z for f in window])) - height
        hip = pelvis_at(armature, frame)  # (and the scene back at the frame it renders)
        target = Vector((hip.x, hip.y, 0.42 * tall + raised))
        camera.location = target + side * (1.7 * tall)
        camera.rotation_euler = (target - camera.location).to_track_quat("-Z", "Y").to_euler()
        pngs.append(out.with_name(f"{out.stem}.{label}.{frame}.png"))
        scene.render.filepath = str(pngs[-1])
        bpy.ops.render.render(write_still=True)
    for obj in added:
        obj.hide_render = True
    return pngs


def sheet(rows: list[list[Path]], out: Path) -> None:
    """The rows' frames side by side, one row per file, written to ``out``."""
    strips = []
    for row in rows:
        images = [bpy.data.images.load(str(p)) for p in row]
        strips.append(np.concatenate([np.array(im.pixels[:]).reshape(im.size[1], im.size[0], 4)[::-1] for im in images], axis=1))
    width = max(s.shape[1] for s in strips)
    full = np.concatenate([np.pad(s, ((0, 0), (0, width - s.shape[1]), (0, 0)), constant_values=1.0) for s in strips])
    image = bpy.data.images.new("sheet", full.shape[1], full.shape[0], alpha=True)
    image.pixels = full[::-1].ravel()
    image.filepath_raw, image.file_format = str(out), "PNG"
    image.save()


def main(argv: list[str]) -> None:
    if len(argv) < 2 or any("=" not in a for a in argv[1:]):
        raise SystemExit(__doc__)
    out = Path(argv[0]).resolve()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.render.resolution_x = scene.render.resolution_y = RESOLUTION
    scene.display.shading.color_type = "OBJECT"
    scene.world = bpy.data.worlds.new("world")
    lens = bpy.data.cameras.new("camera")
    lens.lens = 35.0
    camera = bpy.data.objects.new("camera", lens)
    scene.collection.objects.link(camera)
    scene.camera = camera
    rows = []
    for arg in argv[1:]:
        label, spec = arg.split("=", 1)
        path, _, frames = spec.partition("@")
        rows.append(render_row(label, path, [int(f) for f in frames.split(",")] if frames else None, out, camera))
    sheet(rows, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv[1:])
