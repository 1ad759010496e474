"""Short looping cycles and clips that walk in place.

Many glTF walk cycles are one loop of a stride, too short to hold three initial contacts, and do
not travel: the body stays over the origin while the feet slide back under it. A loop is tiled
(one period after another) and an in-place walk gets its travel back from the planted feet: while a
foot is down it should not move, so the body moves by minus the planted foot's velocity, frame by
frame.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.prep.canonicalize import with_channels
from gaitwalk.gaitlib.prep.contacts import foot_contacts
from gaitwalk.gaitlib.prep.filters import gaussian_filter1d
from gaitwalk.gaitlib.skeleton import Clip

Array = NDArray[np.float64]

# A loop's last frame is a copy of its first when their poses differ this much less than two
# consecutive frames do; it wraps onto the first (period = all frames) within WRAP_RATIO.
DUPLICATE_RATIO = 0.1
WRAP_RATIO = 2.5
# Mean pelvis speed (leg lengths per second) under which a clip with stepping feet walks in place.
IN_PLACE_SPEED = 0.08
# The rebuilt travel velocity is smoothed over this long (s): the body does not jolt at each contact.
TRAVEL_SMOOTH_S = 0.03


def _pose_distance(a: Array, b: Array) -> float:
    return float(np.mean(quat.angle(quat.mul(quat.inv(a), b))))


def loop_period(clip: Clip) -> int | None:
    """Frames per period of a looping clip (``F - 1`` when the last frame repeats the first), else None."""
    f = clip.num_frames
    if f < 4:
        return None
    rot = clip.rotations
    step = float(np.median([_pose_distance(rot[i], rot[i + 1]) for i in range(f - 1)]))
    end = _pose_distance(rot[-1], rot[0])
    if step < 1e-6:
        return None  # a still pose is not a loop
    if end <= DUPLICATE_RATIO * step + 1e-6:
        return f - 1
    if end <= WRAP_RATIO * step:
        return f
    return None


def period_travel(clip: Clip, period: int) -> Array:
    """(J, 3) how far each joint's local translation travels horizontally over one period of a loop."""
    trans = clip.local_translations()
    # Travel of one period: to the frame after the period's last (the next period's first).
    if period < clip.num_frames:
        per = trans[period] - trans[0]
    else:
        per = trans[-1] + (trans[-1] - trans[-2]) - trans[0]
    # Whichever joints carry the travel (the root, or a pelvis under a static helper root) advance
    # by it each period; in a loop every other joint's change over a period is nil anyway.
    per[:, 1] = 0.0
    return per


def tile(clip: Clip, period: int, repeats: int, travel: Array | None = None) -> Clip:
    """``repeats`` periods of a loop one after another; horizontal travel accumulates, by
    ``travel`` (J, 3) a period (default: :func:`period_travel`; the same take read at another
    phase travels as far, though its frame after the period is not its first's pose)."""
    rot = np.array(clip.rotations[:period])
    trans = clip.local_translations()
    shift = period_travel(clip, period) if travel is None else travel
    rots = np.concatenate([rot] * repeats + [rot[:1]])
    trs = np.concatenate([trans[:period] + i * shift for i in range(repeats)] + [trans[:1] + repeats * shift])
    return with_channels(clip, quat.unroll(rots, axis=0), trs)


def is_in_place(pelvis: Array, fps: float, leg: float) -> bool:
    """Whether the pelvis (F, 3), Y up, barely travels horizontally."""
    travel = np.linalg.norm((pelvis[-1] - pelvis[0])[[0, 2]])
    return bool(travel * fps / max(len(pelvis) - 1, 1) < IN_PLACE_SPEED * leg)


def reconstruct_travel(clip: Clip, legs: NDArray[np.int64], leg: float) -> Clip:
    """``clip`` (Y up, metres) moved so that its planted feet stay where they land.

    Contacts are judged by height alone here (the planted foot of an in-place walk slides back under
    the body). On every frame with a foot down the body moves by minus the velocity of the planted
    joint sliding back fastest; in between (both feet up in a stylised cycle) it is interpolated.
    A treadmill cycle whose feet ease in and out of their slide so keeps them still, rather than
    sliding against a constant travel.
    """
    if np.any(legs[:, 2:] < 0):
        raise ValueError("the travel is rebuilt from ankles and toes: a leg lacks one (attach virtual feet first)")
    world = clip.world()[1]
    planted, _ = foot_contacts(world, legs, clip.fps, leg, use_speed=False)
    vel = np.gradient(world, axis=0) * clip.fps
    joints = np.stack([legs[:, 2], legs[:, 3]], axis=-1)  # (2, 2) ankle, toe per leg
    feet = -vel[:, joints]  # (F, 2, 2, 3)
    known = planted.reshape(len(world), -1).any(axis=1)
    if not known.any():
        return clip
    # Of the joints down on a frame, the one sliding back fastest along the overall travel is the
    # one stuck to the floor: a heel rolling onto the sole or a rising heel slides back slower.
    overall = np.median(feet[planted], axis=0) * np.array([1.0, 0.0, 1.0])
    direction = overall / max(float(np.linalg.norm(overall)), 1e-12)
    body = np.zeros((len(world), 3))
    for f in np.flatnonzero(known):
        down = feet[f][planted[f]]
        body[f] = down[int(np.argmax(down @ direction))]
    frames = np.arange(len(world))
    for c in (0, 2):
        body[:, c] = np.interp(frames, frames[known], body[known, c])
    body[:, 1] = 0.0
    body = gaussian_filter1d(body, TRAVEL_SMOOTH_S * clip.fps, axis=0, mode="nearest")
    offset = np.concatenate([np.zeros((1, 3)), np.cumsum(0.5 * (body[1:] + body[:-1]), axis=0) / clip.fps])
    trans = clip.local_translations()
    roots = np.flatnonzero(clip.skeleton.parents < 0)
    trans[:, roots] += offset[:, None]
    return with_channels(clip, np.array(clip.rotations), trans)
