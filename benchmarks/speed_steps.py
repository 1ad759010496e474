"""Online speed steps (issue 14): the pop ratio of a walker whose velocity jumps from one walking
speed to another, at every frame of a stride, on the bundled walk and every shared clip.

    python benchmarks/speed_steps.py [--data ../shared/data] [--clip NAME ...]

For each clip and speed pair, a crowd of 45 walkers (crowd == singles: Walker.update walks each the
same) walks 2 s at the first speed, the velocity steps to the second at a frame of its own (one
walker per frame over 1.5 s, a stride at 0.5 m/s), and walks on 2.5 s. Each walker's pop ratio is
issue 12's (gaitwalk.gaitlib.quality.pop_ratio, on FK of its poses: the largest second difference
of any joint over the 99th percentile of all of them); the worst over the walkers is printed, with
the frame the step came at and the frame and joint of the pop.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from gaitwalk.api import bundled_clip_path
from gaitwalk.gaitlib import quality as Q
from gaitwalk.gaitlib.model import GaitModel, build_model
from gaitwalk.gaitlib.prep import prepare
from gaitwalk.gaitlib.skeleton import forward_kinematics
from gaitwalk.gaitlib.walker import Crowd
from gaitwalk.io.clips import read_clip
from gaitwalk.io.profile_file import load_profile

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
FPS = 30.0
PAIRS = ((1.3, 0.6), (0.6, 1.3), (2.0, 1.3), (1.3, 2.0), (2.0, 0.5), (0.5, 2.0))
WARM, STRIDE, AFTER = 60, 45, 75  # frames


def clips(data: Path) -> list[str]:
    """The bundled walk and every shared clip, as 'folder/file[:animation]'."""
    gltf = ("gltf/CesiumMan.glb", "gltf/RobotExpressive.glb:Walking", "gltf/bandai1_walk_normal_001_blender_skeleton_only.glb")
    shared = [*(f"bvh/{p.name}" for p in sorted((data / "bvh").glob("*.bvh"))), *gltf] if data.exists() else []
    return ["bundled", *shared]


def model_of(spec: str, data: Path) -> GaitModel:
    rel, _, animation = spec.partition(":")
    path = bundled_clip_path() if rel == "bundled" else data / rel
    return build_model(prepare(read_clip(path, animation=animation or None).clip).canonical, load_profile())


def worst_step(model: GaitModel, before: float, after: float) -> tuple[float, int, int, str]:
    """The worst pop ratio over the walkers, the frame its step came at, the frame of its pop and the joint."""
    skeleton = model.canon.clip.skeleton
    step_at = WARM + np.arange(STRIDE)
    crowd = Crowd(model, np.zeros((STRIDE, 2)), 0.0, np.full(STRIDE, before))
    velocity = np.zeros((STRIDE, 2))
    rotations, translations = [], []
    for f in range(WARM + STRIDE + AFTER):
        velocity[:, 1] = np.where(f >= step_at, after, before)
        pose = crowd.update(1.0 / FPS, velocity)
        rotations.append(pose.rotations.copy())
        translations.append(pose.translations.copy())
    rot, trans = np.array(rotations), np.array(translations)
    worst = (0.0, 0, 0, "")
    for w, at in enumerate(step_at):
        pos = forward_kinematics(skeleton.parents, rot[:, w], trans[:, w])[1]
        read = np.isfinite(pos[0, :, 0])  # an IK rig's undriven virtual joints are NaN
        ratio = Q.pop_ratio(pos[:, read])
        if ratio > worst[0]:
            d2 = Q.second_differences(pos[:, read])
            frame, joint = np.unravel_index(np.argmax(d2), d2.shape)
            worst = (ratio, int(at), int(frame) + 1, np.array(skeleton.names)[read][joint])
    return worst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DATA)
    parser.add_argument("--clip", action="append", help="a clip as 'bundled' or 'folder/file[:animation]' (default: all)")
    args = parser.parse_args()
    overall = 0.0
    for spec in args.clip or clips(args.data):
        model = model_of(spec, args.data)
        print(spec)
        for before, after in PAIRS:
            ratio, at, frame, joint = worst_step(model, before, after)
            overall = max(overall, ratio)
            print(f"  {before} -> {after} m/s: pop ratio {ratio:.2f} (step at frame {at}, pop at {frame}, {joint})", flush=True)
    print(f"worst: {overall:.2f}")


if __name__ == "__main__":
    main()
