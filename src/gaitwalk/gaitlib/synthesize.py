"""Drive walkers through whole velocity sequences: what ``gaitwalk synth`` does, as a function.

The walkers are fed one frame at a time through the same online API a game uses
(:class:`~gaitwalk.gaitlib.walker.Crowd`), so offline synthesis and interactive use are the same
motion. When the input runs out a walker keeps its last velocity until its current step ends:
the model cannot stop (paper section 5.2), but it can finish the step, and at the next initial
contact both feet are on the ground.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib.skeleton import Clip
from gaitwalk.gaitlib.walker import Crowd, GaitModel, Pose

Array = NDArray[np.float64]

# A walker that has not finished its step this long after its input ends is stopped anyway.
_MAX_FINISH_SECONDS = 3.0


@dataclass(frozen=True, eq=False)
class Synthesis:
    """One walker's synthesised motion.

    clip: the motion on the canonical clip's skeleton. contacts (F, 2, 2): planted (ankle, toe) per
    leg. ideal (F, 2): the ideal ground position. root (F, 3): pelvis world position. driven_frames:
    frames that consumed input (the rest finish the last step). clamped_frames: frames whose input
    speed was outside the profile's range and was clamped. steps: initial contacts made.
    step (F,): which of the canonical clip's two steps each frame is in.
    """

    clip: Clip
    contacts: NDArray[np.bool_]
    ideal: Array
    root: Array
    driven_frames: int
    clamped_frames: int
    steps: int
    step: NDArray[np.int64]


def synthesize(model: GaitModel, velocities: ArrayLike, fps: float, starts: ArrayLike, headings: ArrayLike) -> list[Synthesis]:
    """Synthesise N walkers from per-frame ground velocities ``velocities`` (N, F, 2).

    Frame 0 is the starting pose (pelvis over ``starts`` (N, 2), facing ``headings`` (N,), walking
    at the first frame's speed); frame f + 1 follows velocity f.
    """
    velocities = np.asarray(velocities, dtype=np.float64)
    if velocities.ndim != 3 or velocities.shape[2] != 2 or velocities.shape[1] == 0:
        raise ValueError(f"velocities: expected shape (N, F, 2) with F >= 1, got {velocities.shape}")
    n, frames, _ = velocities.shape
    dt = 1.0 / fps
    crowd = Crowd(model, starts, headings, np.linalg.norm(velocities[:, 0], axis=1))
    poses: list[Pose] = [crowd.pose()]
    clamped = np.zeros(n, dtype=np.int64)
    steps = np.zeros(n, dtype=np.int64)
    for f in range(frames):
        pose = crowd.update(dt, velocities[:, f])
        poses.append(pose)
        clamped += crowd.state.clamped
        steps += pose.switched
    # Finish the step: hold each walker's last velocity until its next initial contact, where
    # both feet are on the ground; walkers already done hold still (their pose repeats) so all
    # clips have one length.
    done = np.zeros(n, dtype=bool)
    last = velocities[:, -1]
    for _ in range(int(np.ceil(_MAX_FINISH_SECONDS * fps))):
        pose = crowd.update(dt, last)
        steps += pose.switched & ~done
        poses.append(_hold(poses[-1], pose, done))
        done |= pose.switched
        if np.all(done):
            break
    return [_walker_synthesis(model, poses, i, fps, frames, int(clamped[i]), int(steps[i])) for i in range(n)]


def _hold(previous: Pose, current: Pose, hold: NDArray[np.bool_]) -> Pose:
    """``current`` with the walkers in ``hold`` kept at their ``previous`` pose."""
    if not np.any(hold):
        return current
    keep = hold[:, None, None]
    return Pose(
        rotations=np.where(keep, previous.rotations, current.rotations),
        translations=np.where(keep, previous.translations, current.translations),
        contacts=np.where(hold[:, None, None], previous.contacts, current.contacts),
        ideal=np.where(hold[:, None], previous.ideal, current.ideal),
        root=np.where(hold[:, None], previous.root, current.root),
        step=np.where(hold, previous.step, current.step),
        switched=current.switched & ~hold,
    )


def _walker_synthesis(model: GaitModel, poses: list[Pose], i: int, fps: float, driven: int, clamped: int, steps: int) -> Synthesis:
    rotations = np.stack([p.rotations[i] for p in poses])
    translations = np.stack([p.translations[i] for p in poses])
    skel = model.canon.clip.skeleton
    animated = np.any(np.abs(translations - skel.rest_offsets) > 1e-9, axis=(0, 2))
    animated[0] = False
    clip = Clip(
        skeleton=skel,
        fps=fps,
        rotations=rotations,
        root_translation=translations[:, 0],
        joint_translations=translations if np.any(animated) else None,
    )
    return Synthesis(
        clip=clip,
        contacts=np.stack([p.contacts[i] for p in poses]),
        ideal=np.stack([p.ideal[i] for p in poses]),
        root=np.stack([p.root[i] for p in poses]),
        driven_frames=driven,
        clamped_frames=clamped,
        steps=steps,
        step=np.array([p.step[i] for p in poses]),
    )
