"""Feet without the joints the IK form needs get virtual ones: IK-style legs and missing toes.

Rigs made for IK (RobotExpressive, many game rigs) parent each foot to the root and place it with
an IK target; the shin is a leaf that merely points at the foot. The IK form of the paper needs
thigh → knee → ankle → toe chains, so :func:`attach_feet` adds, per leg:

- for a foot that is not the knee's child, a *virtual ankle* under the shin, at the shin's tail
  (the mean of the foot's position in the shin's frame over the clip), whose world rotation is the
  foot's on every frame;
- for a foot without a toe joint (IK-style or not), a *virtual toe* under the ankle, rigid with
  the foot: a point FOOT_LENGTH leg lengths ahead of the ankle along the character's forward (by
  default the way the knees point), level with the ankle while the foot is down. A foot with a toe
  joint whose ankle is virtual gets a virtual toe at that joint's offset, driving it.

The shin of an IK-style leg is turned to point at the foot, the thigh kept: the knee stays where
the take has it, bent as much as the take's knee-to-foot line, and the virtual ankle is the foot
wherever the keyed foot is one shin length from the knee (an IK rig's foot may stray a little off
the shin's tail: RobotExpressive's 1-9 mm, 39 mm as it stretches the leg at toe-off; solved onto
the foot with the two-bone IK instead, that leg straightened its knee from the take's 13 degrees
to 0 and moved it 9 cm). The virtual joints come after the original ones; ``virtual`` rows
``(virtual joint, the original joint it drives or -1)`` say which original foot follows which
virtual ankle (see :func:`gaitwalk.gaitlib.canonical.to_character`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.skeleton import Clip, Skeleton

Array = NDArray[np.float64]
Ints = NDArray[np.int64]

FOOT_LENGTH = 0.17  # ankle to ball of an adult foot, in leg (thigh + shin) lengths
# A keyed foot within this of its shin's tail (mm) on every frame, resampled, rides on the shin.
ON_SHIN_MM = 0.5
DOWN_QUANTILE = 30.0  # the lowest 30 % of a foot's frames are taken as its stance


@dataclass(frozen=True)
class Attached:
    """clip: with the virtual joints appended. legs: (2, 4) ``(thigh, knee, ankle, toe)``, the
    ankle virtual for an IK-style leg and the toe for a foot without one.
    virtual: (V, 2) rows ``(virtual joint, driven original joint or -1)``."""

    clip: Clip
    legs: Ints
    virtual: Ints


def _unique(name: str, taken: set[str]) -> str:
    out, i = name, 2
    while out in taken:
        out, i = f"{name}_{i}", i + 1
    taken.add(out)
    return out


def attach_feet(clip: Clip, legs: Ints, up: Array, forward: Array | None = None, offsets: Mapping[str, Array] | None = None) -> Attached:
    """Virtual ankles for legs ``(thigh, knee, foot, toe or -1)`` whose feet are not the knees'
    children, and virtual toes for feet without one. ``up``: the file's up direction (the clip is
    in its own axes); ``forward``: the character's forward in them (default: where the knees point).
    offsets: virtual joints' offsets from their parents (clip units) by joint name, as another
    clip of this rig placed them (prepare's, :func:`offsets_of`): those are not derived from this
    clip's frames, which place them differently for every take of the same walk."""
    given = dict(offsets or {})
    skel = clip.skeleton
    rot, pos = clip.world()
    trans = clip.local_translations()
    thigh_len = float(np.mean([np.linalg.norm(trans[:, int(leg[1])], axis=-1).mean() for leg in legs]))
    foot_in_shin = [quat.rotate(quat.inv(rot[:, int(leg[1])]), pos[:, int(leg[2])] - pos[:, int(leg[1])]) for leg in legs]
    shin_len = float(np.mean([np.linalg.norm(f, axis=-1).mean() for f in foot_in_shin]))
    leg_len = thigh_len + shin_len
    if forward is None:
        forward = _knee_forward(pos, legs, up)

    names = list(skel.names)
    taken = set(names)
    parents = list(skel.parents)
    offsets = list(skel.rest_offsets)
    rest_rot = list(skel.rest_rotations)
    new_rot = [np.array(clip.rotations)]
    new_trans = [trans]
    out_legs = np.array(legs, dtype=np.int64)
    virtual: list[tuple[int, int]] = []
    rotations = np.array(clip.rotations)
    for k, leg in enumerate(legs):
        thigh, knee, foot, toe = (int(j) for j in leg)
        ankle = foot
        if skel.parents[foot] != knee:
            ankle_name = _unique(f"{skel.names[foot]}_virtual_ankle", taken)
            ankle_offset = np.asarray(given.get(ankle_name, foot_in_shin[k].mean(axis=0)), dtype=np.float64)
            # The thigh keeps the take's rotation and the shin is turned (the least turn) to point
            # its tail, the virtual ankle, at the foot: the knee where the take has it, bent as the
            # take's knee-to-foot line says. A keyed foot off the shin's tail (RobotExpressive's,
            # 39 mm past it at toe-off) is not reached by straightening the knee.
            knee_w = quat.mul(quat.between(quat.rotate(rot[:, knee], ankle_offset), pos[:, foot] - pos[:, knee]), rot[:, knee])
            rotations[:, knee] = quat.mul(quat.inv(rot[:, thigh]), knee_w)
            ankle_local = quat.mul(quat.inv(knee_w), rot[:, foot])
            ankle = len(names)
            names.append(ankle_name)
            parents.append(knee)
            offsets.append(ankle_offset)
            rest_rot.append(ankle_local[0])
            new_rot.append(ankle_local[:, None])
            new_trans.append(np.broadcast_to(ankle_offset, (clip.num_frames, 1, 3)))
            virtual.append((ankle, foot))
        elif toe >= 0:
            continue
        toe_name = _unique(f"{skel.names[foot]}_virtual_toe", taken)
        if toe >= 0:
            toe_offset, toe_rot, toe_rest = trans[:, toe].mean(axis=0), clip.rotations[:, toe], skel.rest_rotations[toe]
            driven = toe
        else:
            # Ahead of the ankle along forward while the foot is down, in the foot's own frame.
            height = pos[:, foot] @ up
            down = height <= np.percentile(height, DOWN_QUANTILE)
            local = quat.rotate(quat.inv(rot[down, foot]), np.broadcast_to(forward, (int(down.sum()), 3))).mean(axis=0)
            toe_offset = local / max(float(np.linalg.norm(local)), 1e-12) * FOOT_LENGTH * leg_len
            toe_rot, toe_rest, driven = quat.identity((clip.num_frames,)), quat.identity(), -1
        toe_offset = np.asarray(given.get(toe_name, toe_offset), dtype=np.float64)
        t = len(names)
        names.append(toe_name)
        parents.append(ankle)
        offsets.append(toe_offset)
        rest_rot.append(toe_rest)
        new_rot.append(np.asarray(toe_rot)[:, None])
        new_trans.append(np.broadcast_to(toe_offset, (clip.num_frames, 1, 3)))
        virtual.append((t, driven))
        out_legs[k] = [thigh, knee, ankle, t]
    new_rot[0] = rotations
    skeleton = Skeleton(tuple(names), np.array(parents, dtype=np.int64), np.array(offsets), np.array(rest_rot))
    all_trans = np.concatenate(new_trans, axis=1)
    out = Clip(skeleton, clip.fps, quat.normalize(np.concatenate(new_rot, axis=1)), all_trans[:, 0], all_trans)
    return Attached(out, out_legs, np.array(virtual, dtype=np.int64).reshape(-1, 2))


def repoint_shins(clip: Clip, virtual: Ints, ankles: set[int]) -> Clip:
    """``clip`` (with the virtual joints of :func:`attach_feet`, ``virtual`` its rows) with the shin
    above each virtual ankle of ``ankles`` pointed at its keyed foot again on every frame, as
    :func:`attach_feet` points it on the take's. Resampled between the frames it was pointed on, a
    shin's rotation is slerped, and where the keyed foot strays off the shin's tail its tail
    strays off the line to the foot: RobotExpressive's 24 keys a cycle resampled to 29 canonical
    frames, its right ankle's swing top came 7.7 mm under the keyed foot's (now 0.1 mm): on its 24
    keys its right foot is on the shin's tail to 0.12 mm, between them (lerped, the shin slerped)
    up to 22 mm off it. Prepare leaves out the ankles whose feet stay within :data:`ON_SHIN_MM`
    of the tail on every resampled frame: they ride on the shin, as an ordinary leg's ankle does."""
    skel = clip.skeleton
    driven = {int(v): int(d) for v, d in virtual if int(v) in ankles and d >= 0}
    if not driven:
        return clip
    rot, pos = clip.world()
    trans = clip.local_translations()
    rotations = np.array(clip.rotations)
    for ankle, foot in driven.items():
        knee = int(skel.parents[ankle])
        thigh = int(skel.parents[knee])
        knee_w = quat.mul(quat.between(quat.rotate(rot[:, knee], trans[:, ankle]), pos[:, foot] - pos[:, knee]), rot[:, knee])
        rotations[:, knee] = quat.mul(quat.inv(rot[:, thigh]), knee_w) if thigh >= 0 else knee_w
        rotations[:, ankle] = quat.mul(quat.inv(knee_w), rot[:, foot])
    return Clip(skel, clip.fps, quat.normalize(rotations), clip.root_translation, clip.joint_translations)


def offsets_of(skeleton: Skeleton, virtual: Ints, scale: float = 1.0) -> dict[str, Array]:
    """The offsets of ``skeleton``'s virtual joints (rows ``virtual``, see :class:`Attached`) by
    name, times ``scale``: for :func:`attach_feet` to place them so on another clip of the rig."""
    return {skeleton.names[int(v)]: np.asarray(skeleton.rest_offsets[int(v)], dtype=np.float64) * scale for v in virtual[:, 0]}


def feet_off_shins(clip: Clip, legs: Ints, virtual: Ints) -> list[tuple[int, float]]:
    """Per leg ``k`` of ``legs`` (2, 4) whose ankle is a virtual one driving a keyed foot, ``(k,
    mm)``: the farthest the keyed foot lies from the shin's tail (the virtual ankle) over ``clip``,
    the correction prepare makes where the take keys a foot a rigid leg does not reach."""
    pos = clip.world()[1]
    driven = dict(zip(virtual[:, 0].tolist(), virtual[:, 1].tolist(), strict=True))
    out = []
    for k, leg in enumerate(legs):
        foot = driven.get(int(leg[2]), -1)
        if foot >= 0:
            out.append((k, float(np.linalg.norm(pos[:, int(leg[2])] - pos[:, foot], axis=-1).max() * 1000.0)))
    return out


def _knee_forward(pos: Array, legs: Ints, up: Array) -> Array:
    """Where the knees point, off the hip–foot line, flattened onto the floor (world positions (F, J, 3))."""
    bend = np.zeros(3)
    for leg in legs:
        hip, knee, foot = (pos[:, int(j)] for j in leg[:3])
        axis = (foot - hip) / np.maximum(np.linalg.norm(foot - hip, axis=-1, keepdims=True), 1e-12)
        off = (knee - hip) - np.sum((knee - hip) * axis, axis=-1, keepdims=True) * axis
        bend += off.sum(axis=0)
    bend -= (bend @ up) * up
    return bend / max(float(np.linalg.norm(bend)), 1e-12)
