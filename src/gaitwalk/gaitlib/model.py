"""The gait model: what every walker shares, built once per canonical clip and gait profile.

:func:`build_model` reads from the canonical clip the per-step constants the paper's warps need
(gait events, forward biases, anchors, the pelvis's extremes and end-of-step offsets, foot-flexion
ratios, the legs' reach) and anchors the profile to the clip (:func:`gaitwalk.gaitlib.profile.anchor`);
:class:`GaitModel` holds them, with the clip sampler and the same constants as the compiled kernel
reads them (:func:`gaitwalk.gaitlib.kernel.kernel_model`). :mod:`gaitwalk.gaitlib.walker` says what
each becomes in a step.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import _kernel, quat
from gaitwalk.gaitlib.canonical import ANKLE, LIFT_HEIGHT, THIGH, TOE, CanonicalClip
from gaitwalk.gaitlib.kernel import MAX_HEEL_ELEVATION, SWING_SAMPLES, UPHILL_GRADES, kernel_model
from gaitwalk.gaitlib.prep.canonicalize import KNEE_GIVE as CLEANING_KNEE_GIVE
from gaitwalk.gaitlib.profile import GaitProfile, anchor, for_leg_length
from gaitwalk.gaitlib.sampling import LoopSampler
from gaitwalk.gaitlib.terrain import Terrain

Array = NDArray[np.float64]

_REACH_SOFTNESS = 0.01  # m of extra reach past the clip's own over which the pelvis gives way
# How far a leg's knee may straighten past the clip's own least flexion (radians), bearing its
# weight and at all (see _leg_reach): issue 12 allows 3 degrees past the take's least, and the
# contact cleaning may already have straightened the clip's knee by its own give past the take's
# (RobotExpressive's right knee, 14.0 degrees in the take as its foot lifts, is 13.0 in the clip).
_KNEE_GIVE = np.radians((2.0, 3.0)) - CLEANING_KNEE_GIVE
# How far (leg lengths) the pelvis may come down to let a lengthened step reach: 2.5 cm for an
# adult, inside issue 12's 3 cm below the clip's own lowest.
PELVIS_GIVE = 0.03
# The narrowest standing stance, ankle to ankle, in leg lengths (10 cm for an adult): a clip that
# walks with its feet on one line (a catwalk gait: 1 cm apart) would otherwise stand with one foot
# inside the other.
STANCE_MIN = 0.12
# Input slower than this share of the slowest walking speed asks the walker to stand.
STAND_SPEED = 0.1
# Up a slope (terrain.c's ground_cadence): the most (m) the pelvis may come down for a bearing leg
# that cannot reach its foot on the lower ground behind, a third of the 6 cm issue 16 allows on a
# ramp (the pelvis filter's lead and lag take more: CesiumMan 4.9 cm).
UPHILL_PELVIS_DROP = 0.02
UPHILL_LONGEST = 3.0  # the longest step ratio tried


@dataclass(frozen=True, eq=False)
class GaitModel:
    """Everything walkers share: the canonical clip, the profile anchored to it, and per-step
    constants of the clip (arrays indexed by step, shape (2, ...))."""

    canon: CanonicalClip
    profile: GaitProfile
    sampler: LoopSampler
    # per step k (support leg k, swing leg 1 - k)
    events: Array  # (2, 4) T_IC, T_OT, T_FA, T_OC
    foot_flat: Array  # (2, 2) support foot flat from .. to (flexion is zero in between)
    extremes: Array  # (2, 2) pelvis extremes in time order
    extreme_is_apex: NDArray[np.bool_]  # (2, 2)
    step_length: Array  # (2,) L_k
    beta_p: Array  # (2,)
    beta_w: Array  # (2,)
    anchor: Array  # (2, 3)
    next_anchor: Array  # (2, 3) the next support anchor, continued past the loop
    trailing_anchor: Array  # (2, 3) the previous support anchor (the trailing foot), continued
    root_end: Array  # (2, 3) clip pelvis at T_OC in step space
    step_hips: Array  # (2, 2, 2, 3) per step, at its first pelvis extreme and at T_OC: each leg's hip (thigh joint) less the pelvis
    end_offset: Array  # (2, 2) clip pelvis minus its constant-velocity line at T_OC (x, z)
    line_x: Array  # (2,) lateral position of the clip's line of travel in step space
    duration_ratio: Array  # (2,) clip step duration over the mean step duration
    length_ratio: Array  # (2,) clip step length over speed x step duration: an uneven clip keeps its unevenness
    double_support_ratio: Array  # (2,) each step's double support over the mean: an uneven clip keeps its unevenness
    flexion_ratio: Array  # (2, 3) support foot pitch at T_IC, T_OC over its toe-off pitch; swing foot at T_OC over its toe-off
    flexion_at_clip: Array  # (2,) what the warps compare F_FF(l) with: F_FF(L_k), or the clip's own
    # (2,) per leg: how far its foot pitches toe down from its landing (its step's T_IC) to its foot
    # flat, in the clip; the most landing flexion its support foot takes out by then without pitching back up
    landing_turn: Array
    swivel_at_clip: Array
    apex_at_clip: Array
    nadir_at_clip: Array
    ancestors_world: tuple[Array, Array]  # world rotation, position of the pelvis's parent (static)
    hip_chain: tuple[int, ...]  # joints from the pelvis (exclusive) to the thigh parents, in order
    toe_offset: Array  # (2, 3) each toe joint's offset in its ankle's frame
    # (2, 3) per leg: the clip's longest hip-ankle distance, the most a bearing leg is eased toward,
    # the most the IK is ever asked for
    leg_reach: Array
    uphill_reach: Array  # (2, UPHILL_GRADES) per step: its longest step, of the clip's, up 0 to 9 degrees (_uphill_reach)
    max_step_length: Array  # (2,) the longest step each can take (see _max_step_length): beyond it, quicker steps
    stride_speed: float  # the speed from which the steps are that long and only get quicker (inf: never in range)
    # per leg, for terrain (the kernel's terrain.c): the ankle at its step's initial contact, its
    # flat-standing ankle and toe (in that step's space), the foot's heading off the step's and its
    # ankle-toe length on the ground; per step, the swing ankle's way along its path at even clip
    # times from lift-off to landing (0 to 1)
    foot_pivot: Array  # (2, 3)
    foot_ankle: Array  # (2, 3)
    foot_toe: Array  # (2, 3)
    toe_out: Array  # (2,)
    foot_length: Array  # (2,)
    swing_progress: Array  # (2, SWING_SAMPLES + 1)
    swing_reach: Array  # (2, SWING_SAMPLES + 1) the swing toe ahead of its ankle along that way then, in foot lengths (0 to 1)
    swing_pitch: Array  # (2, SWING_SAMPLES + 1) and the swing foot's pitch then, toe up, off its flat-standing pitch (radians)
    swing_lift: Array  # (2, SWING_SAMPLES + 1) and the lower of its ankle and toe then above their flat-standing heights (m)
    # (2, SWING_SAMPLES + 1) per leg: its ankle at even clip times from its foot flat to the end of the step it
    # supports, how far back along that step's way from where it stands and how far above its standing height
    stance_back: Array
    stance_rise: Array
    # standing (see _standing)
    stand_rotations: Array  # (J, 4) local rotations of the standing pose
    stand_root_rotation: Array  # (4,) the pelvis's world rotation standing, heading +Z
    stand_height: float  # pelvis height standing (m)
    stand_hips: Array  # (2, 3) each hip in the standing pelvis's frame (m)
    stand_reach: Array  # (2,) each leg's hip-to-ankle length standing (m)
    stand_bend: Array  # (2, 2) knee bend per leg standing (as canonical's knee_bend)
    stance_width: float  # ankle to ankle, standing (m)
    flat_time: Array  # (2,) clip time of each leg's mid foot-flat
    left_leg: int  # the leg on +X
    stand_speed: float  # m/s: slower input asks the walker to stand
    heel_clear: float  # m: a heel the clip lifts is kept this far above where it stands (prepare's LIFT_HEIGHT)
    kernel: _kernel.Model  # all of the above, as the compiled kernel reads it
    terrain: Terrain | None = None  # the ground (None: flat, y = 0)

    @property
    def num_joints(self) -> int:
        return self.canon.clip.skeleton.num_joints


def build_model(canon: CanonicalClip, profile: GaitProfile, terrain: Terrain | None = None) -> GaitModel:
    """Precompute what every walker needs from a canonical clip and a gait profile, walking on
    ``terrain`` (None: flat ground at y = 0)."""
    clip = canon.clip
    skel = clip.skeleton
    period = clip.num_frames - 1
    travel = canon.cycle_travel
    world_rot, world_pos = canon.world
    j = skel.num_joints
    channels = np.concatenate(
        (
            quat.unroll(clip.rotations, axis=0).reshape(clip.num_frames, j * 4),
            canon.root_position,
            canon.root_rotation,
            canon.ankle_position.reshape(-1, 6),
            quat.unroll(canon.ankle_rotation, axis=0).reshape(-1, 8),
            canon.toe_position.reshape(-1, 6),
            canon.knee_bend.reshape(-1, 4),
        ),
        axis=1,
    )[:period]
    shift = np.zeros(channels.shape[1])
    base = 4 * j
    for offset in (base + 2, base + 7 + 2, base + 7 + 5, base + 7 + 14 + 2, base + 7 + 14 + 5):
        shift[offset] = travel
    sampler = LoopSampler(channels, shift, clip.fps)

    events = np.array(canon.events)
    durations = canon.step_durations
    mean_duration = durations.mean()
    ds = canon.double_support
    # The profile carried to this body's legs first (Froude), then, if it says so, to the clip's timing.
    body = for_leg_length(profile, canon.leg_length)
    anchored = anchor(body, canon.speed, 1.0 / mean_duration, float(ds.mean())) if body.anchor_to_clip else body
    lengths = canon.step_lengths
    beta_w, beta_p = canon.forward_bias
    anchors = canon.anchors
    forward_travel = np.array([0.0, 0.0, travel])
    next_anchor = np.stack((anchors[1], anchors[0] + forward_travel))
    trailing_anchor = np.stack((anchors[1] - forward_travel, anchors[0]))

    root = canon.root_position
    line_x = root[0, 0]
    root_end = np.stack([canon.sample_positions(root, events[k, 3]) - anchors[k] for k in range(2)])
    end_offset = np.array(
        [
            [
                root_end[k, 0] + anchors[k, 0] - line_x,
                root_end[k, 2] + anchors[k, 2] - (root[0, 2] + canon.speed * events[k, 3]),
            ]
            for k in range(2)
        ]
    )

    # Foot flat per support leg: where both its ankle and toe are planted.
    flat = np.empty((2, 2))
    times = clip.times
    for k in range(2):
        inside = (times >= events[k, 0]) & (times <= events[k, 3])
        both = inside & canon.contacts[:, k, 0] & canon.contacts[:, k, 1]
        if np.any(both):
            flat[k] = [min(times[both][0], events[k, 1]), max(times[both][-1], events[k, 2])]
        else:
            flat[k] = events[k, 1:3]

    pitch = canon.foot_pitch
    flexion_ratio = np.empty((2, 3))
    for k in range(2):
        support, swing = k, 1 - k
        support_toe_off = events[1 - k, 1] + (clip.duration if k == 1 else 0.0)
        p_support_to = float(canon.sample_positions(pitch[:, support], support_toe_off % clip.duration))
        p_swing_to = float(canon.sample_positions(pitch[:, swing], events[k, 1]))
        flexion_ratio[k] = [
            canon.sample_positions(pitch[:, support], events[k, 0]) / _nonzero(p_support_to),
            canon.sample_positions(pitch[:, support], events[k, 3]) / _nonzero(p_support_to),
            canon.sample_positions(pitch[:, swing], events[k, 3]) / _nonzero(p_swing_to),
        ]

    # Each leg's foot from its landing to its foot flat, pitched toe down by (never less than 0).
    landing_turn = np.empty(2)
    for k in range(2):
        landing, flat_from = canon.sample_positions(pitch[:, k], events[k, 0]), canon.sample_positions(pitch[:, k], flat[k, 0])
        landing_turn[k] = max(0.0, float(flat_from - landing))

    # What the clip itself shows, for absolute profiles; anchored ones compare with themselves.
    if anchored.anchor_to_clip:
        at_clip = tuple(getattr(anchored, name)(lengths) for name in ("foot_flexion", "pelvic_swivel", "hip_apex", "hip_nadir"))
    else:
        yaw = quat.heading(canon.root_rotation)
        height = root[:, 1] - root[:, 1].mean()
        at_clip = (
            np.array(
                [
                    canon.sample_positions(pitch[:, k], (events[1 - k, 1] + (clip.duration if k == 1 else 0.0)) % clip.duration)
                    for k in range(2)
                ]
            ),
            np.full(2, 0.5 * float(np.ptp(yaw))),
            np.array([canon.sample_positions(height, canon.pelvis_extremes[k, 1]) for k in range(2)]),
            np.array([canon.sample_positions(height, canon.pelvis_extremes[k, 0]) for k in range(2)]),
        )
    extremes = np.sort(canon.pelvis_extremes, axis=1)
    is_apex = np.array([[canon.pelvis_extremes[k, 1] == extremes[k, i] for i in range(2)] for k in range(2)])

    pelvis = canon.pelvis
    parent = int(skel.parents[pelvis])
    if parent >= 0:
        ancestors = (world_rot[0, parent], world_pos[0, parent])
    else:
        ancestors = (quat.identity(), np.zeros(3))
    chain: list[int] = []
    for leg in canon.legs:
        path = []
        joint = int(skel.parents[leg[THIGH]])
        while joint != pelvis:
            if joint < 0:
                raise ValueError(f"legs: thigh {skel.names[leg[THIGH]]!r} does not descend from the pelvis {skel.names[pelvis]!r}")
            path.append(joint)
            joint = int(skel.parents[joint])
        chain.extend(p for p in reversed(path) if p not in chain)

    parts: dict[str, Any] = dict(
        canon=canon,
        profile=anchored,
        sampler=sampler,
        events=events,
        foot_flat=flat,
        extremes=extremes,
        extreme_is_apex=is_apex,
        step_length=lengths,
        beta_p=beta_p,
        beta_w=beta_w,
        anchor=anchors,
        next_anchor=next_anchor,
        trailing_anchor=trailing_anchor,
        root_end=root_end,
        step_hips=np.array([[_hips_at(canon, t) for t in (extremes[k, 0], events[k, 3])] for k in range(2)]),
        end_offset=end_offset,
        line_x=line_x - anchors[:, 0],
        duration_ratio=durations / mean_duration,
        length_ratio=lengths / (canon.speed * durations),
        double_support_ratio=ds / ds.mean(),
        flexion_ratio=flexion_ratio,
        flexion_at_clip=at_clip[0],
        landing_turn=landing_turn,
        swivel_at_clip=at_clip[1],
        apex_at_clip=at_clip[2],
        nadir_at_clip=at_clip[3],
        ancestors_world=ancestors,
        hip_chain=tuple(chain),
        toe_offset=skel.rest_offsets[canon.legs[:, TOE]],
        leg_reach=np.array([_leg_reach(canon, leg) for leg in range(2)]),
    )
    parts["max_step_length"] = _max_step_length(canon, parts["leg_reach"][:, 0])
    parts["uphill_reach"] = _uphill_reach(canon, parts["leg_reach"][:, 0], anchored.ground.heel_lift_ratio)
    parts["stride_speed"] = _stride_speed(anchored, parts)
    parts.update(_feet(canon, sampler, flat))
    parts.update(_standing(canon, events, anchors))
    parts["stand_speed"] = STAND_SPEED * anchored.speed_range[0]
    parts["heel_clear"] = LIFT_HEIGHT
    return GaitModel(**parts, kernel=kernel_model(canon, anchored, sampler, parts, terrain), terrain=terrain)


def _hips_at(canon: CanonicalClip, t: float) -> Array:
    """(2, 3) each leg's hip (thigh joint) less the pelvis, in the clip at time ``t``."""
    hips = canon.world[1][:, canon.legs[:, THIGH]] - canon.root_position[:, None]
    return np.asarray(canon.sample_positions(hips, t))


def _feet(canon: CanonicalClip, sampler: LoopSampler, foot_flat: Array) -> dict[str, Array]:
    """What the kernel's terrain.c needs of each foot (see GaitModel), read through the kernel's own
    clip sampler (so the pivot is exactly where the kernel's landing ankle is): leg k is step k's
    support."""
    events = canon.events
    base = 4 * canon.clip.skeleton.num_joints + 7  # the ankle channels (ckernel/model.h's CH_ANKLE), then the toes' at + 14

    def ankle_at(t: Array | float, leg: int) -> Array:
        return sampler(t)[..., base + 3 * leg : base + 3 * leg + 3]

    def toe_at(t: Array | float, leg: int) -> Array:
        return sampler(t)[..., base + 14 + 3 * leg : base + 14 + 3 * leg + 3]

    pivot, ankle, toe = np.empty((2, 3)), np.empty((2, 3)), np.empty((2, 3))
    progress, toe_ahead, pitch = np.empty((2, SWING_SAMPLES + 1)), np.empty((2, SWING_SAMPLES + 1)), np.empty((2, SWING_SAMPLES + 1))
    back, rise, lift = np.empty((2, SWING_SAMPLES + 1)), np.empty((2, SWING_SAMPLES + 1)), np.empty((2, SWING_SAMPLES + 1))
    flat_times = [float(np.mean(foot_flat[leg])) for leg in range(2)]
    for k in range(2):
        a = canon.anchors[k]
        pivot[k] = ankle_at(float(events[k, 0]), k) - a
        flat_time = float(np.mean(foot_flat[k]))
        ankle[k] = ankle_at(flat_time, k) - a
        toe[k] = toe_at(flat_time, k) - a
        # Step k's swing (leg 1 - k) from lift-off to landing, measured along the line between them.
        times = np.linspace(events[k, 1], events[k, 3], SWING_SAMPLES + 1)
        path = ankle_at(times, 1 - k)[:, [0, 2]]
        line = path[-1] - path[0]
        along = (path - path[0]) @ line / max(float(line @ line), 1e-12)
        progress[k] = np.maximum.accumulate(np.clip(along, 0.0, 1.0))
        # The support ankle from its foot flat to the step's end: a foot that lifts early may kick
        # back first, low over the ground (RobotExpressive's, 5 cm at 2 mm, in its flight phase).
        stance = ankle_at(np.linspace(flat_time, events[k, 3], SWING_SAMPLES + 1), k) - ankle_at(flat_time, k)
        back[k] = -(stance[:, [0, 2]] @ line) / max(float(np.sqrt(line @ line)), 1e-12)
        rise[k] = stance[:, 1]
        # The swing toe ahead of its ankle along that line: little at lift-off, the foot pitched toe down.
        toe_ahead[k] = (toe_at(times, 1 - k)[:, [0, 2]] - path) @ line / max(float(np.sqrt(line @ line)), 1e-12)
        # And its ankle-toe line's elevation (its flat-standing one's is taken off below).
        sole = toe_at(times, 1 - k) - ankle_at(times, 1 - k)
        pitch[k] = np.arctan2(sole[:, 1], np.linalg.norm(sole[:, [0, 2]], axis=1))
        # And how high it is then: its sole's lower end (ankle or toe) above where it stands.
        swing_flat = flat_times[1 - k]
        lift[k] = np.minimum(
            ankle_at(times, 1 - k)[:, 1] - ankle_at(swing_flat, 1 - k)[1], toe_at(times, 1 - k)[:, 1] - toe_at(swing_flat, 1 - k)[1]
        )
    ground = (toe - ankle)[:, [0, 2]]
    length = np.maximum(np.linalg.norm(ground, axis=1), 0.02)
    standing_pitch = np.arctan2(toe[:, 1] - ankle[:, 1], length)
    return {
        "foot_pivot": pivot,
        "foot_ankle": ankle,
        "foot_toe": toe,
        "toe_out": np.arctan2(ground[:, 0], ground[:, 1]),
        "foot_length": length,
        "swing_progress": progress,
        "swing_reach": np.clip(toe_ahead / length[::-1, None], 0.0, 1.0),  # step k's swing is leg 1 - k
        "swing_pitch": pitch - standing_pitch[::-1, None],
        "swing_lift": lift,
        "stance_back": back,
        "stance_rise": rise,
    }


def _standing(canon: CanonicalClip, events: Array, anchors: Array) -> dict[str, Any]:
    """The standing pose, from the clip alone (issue 14): the upper body and the pelvis's tilt are
    their mean over the clip's double-support frames (both steps', so the arms come to hang
    between their swings); the feet are each leg's own at its mid foot-flat (its anchor), side by
    side at the clip's step width (at least STANCE_MIN leg lengths), toes along the heading as the
    clip sets them; the knee bend (as the walker samples it) is its mean over those frames; the pelvis stands over the
    middle of the feet, as high as lets each leg be as long, hip to ankle, as the clip's over its
    foot-flat frames (so the knees bend as the clip's do in mid-stance); each hip in the pelvis's
    frame and that length are kept too (stand_hips, stand_reach), by which the walker lowers the
    pelvis over a slope, where the downhill leg would be longer."""
    clip = canon.clip
    times = clip.times
    double_support = np.zeros(clip.num_frames, dtype=bool)
    for k in range(2):
        double_support |= (times >= events[k, 0] - 1e-9) & (times <= events[k, 1] + 1e-9)
    rotations = quat.normalize(quat.unroll(clip.rotations, axis=0)[double_support].mean(axis=0))
    pelvis_rot = quat.normalize(quat.unroll(canon.root_rotation, axis=0)[double_support].mean(axis=0))
    pelvis_rot = quat.mul(quat.about_y(-quat.heading(pelvis_rot)), pelvis_rot)
    stand_bend = canon.knee_bend[double_support].mean(axis=0)
    flat_time = events[:, 1:3].mean(axis=1)
    left = int(np.argmax(anchors[:, 0]))
    width = max(abs(float(anchors[0, 0] - anchors[1, 0])), STANCE_MIN * canon.leg_length)

    world_rot, world_pos = canon.world
    pelvis = canon.pelvis
    height = np.inf
    hips, reaches = np.zeros((2, 3)), np.zeros(2)
    for leg in range(2):
        thigh, ankle, toe = (int(canon.legs[leg, j]) for j in (THIGH, ANKLE, TOE))
        # The hip in the pelvis's frame, and how long the leg is, hip to ankle, with its foot flat.
        hip = quat.rotate(quat.inv(world_rot[double_support, pelvis]), world_pos[double_support, thigh] - world_pos[double_support, pelvis])
        flat = (times >= canon.events[leg, 1] - 1e-9) & (times <= canon.events[leg, 2] + 1e-9)
        reach = float(np.median(np.linalg.norm(world_pos[flat, ankle] - world_pos[flat, thigh], axis=-1)))
        hips[leg], reaches[leg] = hip.mean(axis=0), reach
        foot_ankle = canon.sample_positions(world_pos[:, ankle], flat_time[leg]) - anchors[leg]
        foot_toe = canon.sample_positions(world_pos[:, toe], flat_time[leg]) - anchors[leg]
        middle = 0.5 * (foot_ankle + foot_toe)
        side = 1.0 if leg == left else -1.0
        ankle_at = foot_ankle + np.array([0.5 * side * width - middle[0], 0.0, -middle[2]])
        offset = quat.rotate(pelvis_rot, hip.mean(axis=0)) - ankle_at
        height = min(height, float(np.sqrt(max(reach**2 - offset[0] ** 2 - offset[2] ** 2, 0.0)) - offset[1]))
    return dict(
        stand_rotations=rotations,
        stand_root_rotation=pelvis_rot,
        stand_height=height,
        stand_hips=hips,
        stand_reach=reaches,
        stand_bend=stand_bend,
        stance_width=width,
        flat_time=flat_time,
        left_leg=left,
    )


def _leg_reach(canon: CanonicalClip, leg: int) -> tuple[float, float, float]:
    """The longest hip–ankle distance the clip itself uses; the longest a bearing leg is eased
    toward (the pelvis comes down for the rest): a centimetre more, but never the last half
    millimetre of a straight knee, nor with the knee straighter than the clip's own least flexion
    less _KNEE_GIVE[0], or two thirds of it; and the longest the IK is ever asked for, a leg that
    bears part of its weight included: its knee straighter than that by _KNEE_GIVE[1], or half the
    clip's least. Near a straight knee a millimetre of reach is degrees of knee: CesiumMan's knees,
    at least 1.2 degrees bent in its clip, are 30 micrometres short of straight, and the
    centimetre more locked them straight."""
    skel = canon.clip.skeleton
    thigh, knee, ankle = (int(j) for j in canon.legs[leg, :3])
    a, b = float(np.linalg.norm(skel.rest_offsets[knee])), float(np.linalg.norm(skel.rest_offsets[ankle]))
    pos = canon.world[1]
    used = float(np.max(np.linalg.norm(pos[:, ankle] - pos[:, thigh], axis=-1)))
    least = float(np.arccos(np.clip((used * used - a * a - b * b) / (2.0 * a * b), -1.0, 1.0)))

    def reach(flexion: float) -> float:
        return float(np.sqrt(a * a + b * b + 2.0 * a * b * np.cos(flexion)))

    most = min(used + _REACH_SOFTNESS, reach(max(least - _KNEE_GIVE[0], least * 2.0 / 3.0)))
    if a + b - 5e-4 > used:
        most = min(most, a + b - 5e-4)
    most = max(most, used + 1e-7)
    ceiling = max(reach(max(least - _KNEE_GIVE[1], 0.5 * least)), most + 1e-7)
    return used, most, ceiling


def _max_step_length(canon: CanonicalClip, reach: Array) -> Array:
    """(2,) per step the longest step the legs can take: where the step lengthens, both legs must
    reach the ground at double support, when they are furthest apart. The hips' horizontal distances
    to the ankles then grow with the step length; the legs may reach no further than the clip's own
    longest (``reach``, per leg), with the pelvis lowered by at most PELVIS_GIVE of the leg (the
    gait's nadir does that). Beyond it the walker takes quicker steps of this length rather than
    crouching (Froude keeps bodies of every size walking alike up to it, but the clip's own gait
    may stride longer for its legs than a profile expects)."""
    pos = canon.world[1]
    fps = canon.clip.fps
    give = PELVIS_GIVE * canon.leg_length
    longest = np.empty(2)
    for k in range(2):
        # The double support that ends the step, when its length separates the feet: from its
        # landing (the next step's initial contact) to the next step's lift-off.
        ic, ot = canon.events[1 - k, 0], canon.events[1 - k, 1]
        frames = range(int(np.floor(ic * fps + 1e-9)), min(int(np.ceil(ot * fps - 1e-9)), canon.clip.num_frames - 1) + 1)
        factor = np.inf
        for f in frames:
            for leg in range(2):
                thigh, ankle = int(canon.legs[leg, THIGH]), int(canon.legs[leg, ANKLE])
                delta = pos[f, thigh] - pos[f, ankle]
                across = float(np.hypot(delta[0], delta[2]))
                down = max(float(delta[1]) - give, 0.0)
                if across > 1e-6 and reach[leg] > down:
                    factor = min(factor, np.sqrt(reach[leg] ** 2 - down**2) / across)
        longest[k] = canon.step_lengths[k] * max(factor, 1.0) if np.isfinite(factor) else np.inf
    return longest


def _uphill_reach(canon: CanonicalClip, reach: Array, heel_lift_ratio: float) -> Array:
    """(2, UPHILL_GRADES) per step, the longest step (as a ratio to the clip's own) whose legs still
    reach the ground up a slope of 0, 1, ... 9 degrees (kernel terrain.c's ground_cadence makes an
    uphill step no longer). Up a slope a bearing foot a distance b behind its hip stands b x grade
    lower than the ground under the hip, which the pelvis follows. A leg takes that out of its
    slack (how much lower its ankle could be before the leg is longer than the clip's longest,
    ``reach``), then lifts its heel for heel_lift_ratio of the rest (up to the steepest heel,
    MAX_HEEL_ELEVATION) and lowers the pelvis for the remainder, by at most UPHILL_PELVIS_DROP. The
    horizontal distances scale with the step (ratio q): b and the slack's own across the ground.
    Over the step's frames: its support leg's, and its trailing leg's up to lift-off. A clip
    straight-legged at push-off on flat ground with its heel already high (CesiumMan) has the
    least; a step its legs reach at every ratio tried is UPHILL_LONGEST."""
    pos = canon.world[1]
    fps = canon.clip.fps
    share = heel_lift_ratio / max(1.0 - heel_lift_ratio, 1e-9) * UPHILL_PELVIS_DROP
    grades = np.tan(np.radians(np.arange(UPHILL_GRADES)))
    ratios = np.linspace(0.05, UPHILL_LONGEST, 600)
    longest = np.full((2, UPHILL_GRADES), UPHILL_LONGEST)
    for k in range(2):
        ic, ot, oc = canon.events[k, 0], canon.events[k, 1], canon.events[k, 3]
        for leg, end in ((k, oc), (1 - k, ot)):
            frames = np.arange(int(np.ceil(ic * fps - 1e-9)), int(np.floor(end * fps + 1e-9)) + 1) % canon.clip.num_frames
            thigh, ankle, toe = (int(canon.legs[leg, j]) for j in (THIGH, ANKLE, TOE))
            delta = pos[frames, thigh] - pos[frames, ankle]
            behind, across2, down = delta[:, 2], delta[:, 0] ** 2 + delta[:, 2] ** 2, delta[:, 1]
            heel = pos[frames, ankle] - pos[frames, toe]
            elevation = np.arctan2(heel[:, 1], np.hypot(heel[:, 0], heel[:, 2]))
            heel_room = np.maximum(np.linalg.norm(heel, axis=1) * (np.sin(MAX_HEEL_ELEVATION) - np.sin(elevation)), 0.0)
            bearing = behind > 1e-3
            if not bearing.any():
                continue
            q = ratios[:, None]
            slack = np.sqrt(np.maximum(reach[leg] ** 2 - q**2 * across2[bearing], 0.0)) - down[bearing]
            allowed = slack + UPHILL_PELVIS_DROP + np.minimum(heel_room[bearing], share)
            for g, grade in enumerate(grades):
                short = np.any(q * behind[bearing] * grade > allowed, axis=1)
                if short.any():
                    longest[k, g] = min(longest[k, g], ratios[max(int(np.argmax(short)) - 1, 0)])
    return longest


def _stride_speed(profile: GaitProfile, parts: dict[str, Any]) -> float:
    """The slowest speed in the profile's range at which a step reaches its longest (kernel's
    steady gait), or inf: from there on the walker takes quicker steps, not longer ones."""
    speeds = np.linspace(*profile.speed_range, 2001)
    lengths = speeds[:, None] * parts["duration_ratio"] * parts["length_ratio"] / profile.step_frequency(speeds)[:, None]
    over = np.any(lengths > parts["max_step_length"], axis=1)
    return float(speeds[np.argmax(over)]) if over.any() else float("inf")


def _nonzero(x: float) -> float:
    return x if abs(x) > 1e-6 else 1e-6
