"""Root motion: the travel of a walk carried by the joint engines read it from.

UE and Unity take a character's root motion from the root bone above the pelvis (Bandai's
``joint_Root``, a UE or Mixamo ``root``): it moves on the ground and turns with the body, and the
pelvis moves relative to it. The synthesizer moves the pelvis in the world; :func:`body_track`
says where the body goes (the pelvis on the ground, its sway averaged out), and
:func:`with_root_motion` hands that travel to the root, leaving every joint's world pose as it was.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.skeleton import Clip, Skeleton, local_from_world

Array = NDArray[np.float64]

# Which joint carries the travel in an export: the root above the pelvis, or the pelvis itself.
ROOT_MOTION = ("root", "pelvis")


def root_joint(skeleton: Skeleton, pelvis: int) -> int | None:
    """The joint above the pelvis that engines take root motion from (Bandai's ``joint_Root``, a
    UE or Mixamo ``root``): the top of the pelvis's chain of parents; None when the pelvis is the top."""
    joint = pelvis
    while skeleton.parents[joint] >= 0:
        joint = int(skeleton.parents[joint])
    return None if joint == pelvis else joint


def pelvis_facing(canonical: Clip, pelvis: int) -> Array:
    """(3,) the pelvis's own axis that points along the walk on average over ``canonical`` (whose
    walk is along +Z): turned by the pelvis's world rotation, it points where the body faces."""
    rot, _ = canonical.world()
    axes = quat.rotate(quat.inv(rot[:, pelvis]), np.array([0.0, 0.0, 1.0]))
    mean = axes.mean(axis=0)
    return mean / np.linalg.norm(mean)


def body_track(ideal: Array, positions: Array, rotations: Array, facing: Array, window: int) -> tuple[Array, Array]:
    """Where the body goes, for the root to carry: ground positions (F, 2) (x, z) and headings (F,)
    (radians from +Z toward +X). The position is the ideal ``ideal`` (F, 2) plus the pelvis's
    offset from it (the pelvis at world ``positions`` (F, 3)) averaged over a centred ``window`` of
    frames: walking, the pelvis sways about the ideal and the mean offset over a stride is about
    nil, so the root follows the path (its turns not cut); where the body leaves the ideal (a start
    trailing it, a stop short of its point) the root goes with the body. The heading is the pelvis's
    (``rotations`` (F, 4) turning its axis ``facing``, :func:`pelvis_facing`) averaged the same
    way (the swivel out of it), so the root turns with the body when it turns on the spot."""
    turned = quat.rotate(rotations, facing)
    headings = np.unwrap(np.arctan2(turned[:, 0], turned[:, 2]))
    track = _centred_mean(np.column_stack((positions[:, 0] - ideal[:, 0], positions[:, 2] - ideal[:, 1], headings)), window)
    return ideal + track[:, :2], track[:, 2]


def _centred_mean(values: Array, window: int) -> Array:
    """(F, C) each frame's mean over the ``window`` frames centred on it (one more when even); beyond the ends the
    values are mirrored through the end value, so a steady motion stays unbiased there and a still one still."""
    half = min(window // 2, len(values) - 1)
    if half <= 0:
        return values.copy()
    before = 2.0 * values[0] - values[half:0:-1]
    after = 2.0 * values[-1] - values[-2 : -half - 2 : -1]
    padded = np.concatenate((before, values, after))
    sums = np.concatenate((np.zeros((1, values.shape[1])), np.cumsum(padded, axis=0)))
    return (sums[2 * half + 1 :] - sums[: -2 * half - 1]) / (2 * half + 1)


def with_root_motion(clip: Clip, pelvis: int, ground: Array, headings: Array) -> Clip:
    """``clip`` with its travel carried by the root joint above the pelvis (:func:`root_joint`), as
    UE's and Unity's root motion expect: the root on the ground at ``ground`` (F, 2) (x, z), turned
    by ``headings`` (F,) from its own orientation, and the pelvis moving relative to it. World FK of
    every joint below the root is unchanged. A clip without such a root is returned as it is."""
    root = root_joint(clip.skeleton, pelvis)
    if root is None:
        return clip
    rot, pos = clip.world()
    rot, pos = np.array(rot), np.array(pos)
    rot[:, root] = quat.mul(quat.about_y(np.asarray(headings, dtype=np.float64))[:, None], rot[:, root])[:, 0]
    pos[:, root, 0], pos[:, root, 2] = ground[:, 0], ground[:, 1]
    local_rot, local_pos = local_from_world(clip.skeleton.parents, rot, pos)
    # Only the root and its children change locally: every other joint's parent stays where it was.
    translations = clip.local_translations()
    rotations = np.array(clip.rotations)
    for j in [root, *clip.skeleton.children(root)]:
        rotations[:, j], translations[:, j] = local_rot[:, j], local_pos[:, j]
    return Clip(clip.skeleton, clip.fps, quat.normalize(rotations), translations[:, 0], translations)
