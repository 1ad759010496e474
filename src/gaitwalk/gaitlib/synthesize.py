"""Drive walkers through whole velocity sequences: what ``gaitwalk synth`` does, as a function.

Every frame is the same online update a game gets from :class:`~gaitwalk.gaitlib.walker.Crowd`
(the model's compiled kernel, each walker seeing only the velocity so far), so offline synthesis and
interactive use are the same motion; here the frames loop inside the kernel, walkers in parallel,
writing straight into (N, F, ...) arrays. A walker may start from standing and, when its input
runs out, stop to standing where its path ends (issue 14; the paper's model cannot stop, section
5.2); without ``stop`` it keeps its last velocity until its current step ends, and at the next
initial contact both feet are on the ground. Since the whole input is known ahead, each walker is
told where its path next comes to rest (a frame slower than the model's ``stand_speed``, or the
end with ``stop``), so it brakes for the point and stands on it rather than overshooting.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib.canonical import to_character
from gaitwalk.gaitlib.model import GaitModel
from gaitwalk.gaitlib.rootmotion import ROOT_MOTION, body_track, pelvis_facing, with_root_motion
from gaitwalk.gaitlib.skeleton import Clip
from gaitwalk.gaitlib.walker import Run, initial_state, run

Array = NDArray[np.float64]

# A walker that has not finished its step (or stopped) this long after its input ends is cut off.
_MAX_FINISH_SECONDS = 5.0
# A rest point further along the path than this is not told yet: the walker brakes within about
# two steps of it (at most 2 m at 2 m/s), and a far point would mean nothing on a winding path.
STOP_HORIZON_M = 4.0
# How long start_lag walks a start for: long enough to reach any speed of the range and walk on at it.
_START_PROBE_SECONDS = 4.0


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


def synthesize(
    model: GaitModel,
    velocities: ArrayLike,
    fps: float,
    starts: ArrayLike,
    headings: ArrayLike,
    frames: ArrayLike | None = None,
    start_standing: bool = False,
    stop: bool = False,
) -> list[Synthesis]:
    """Synthesise N walkers from per-frame ground velocities ``velocities`` (N, F, 2).

    Frame 0 is the starting pose (pelvis over ``starts`` (N, 2), facing ``headings`` (N,), walking
    at the first frame's speed, or with ``start_standing`` standing); frame f + 1 follows velocity
    f. With ``stop`` each walker stops to standing where its input ends. All clips have one
    length, walkers that finished early holding their last pose; with ``frames`` (N,), walker i
    follows only its first ``frames[i]`` velocities and its clip ends where it finishes.
    """
    velocities = np.asarray(velocities, dtype=np.float64)
    if velocities.ndim != 3 or velocities.shape[2] != 2 or velocities.shape[1] == 0:
        raise ValueError(f"velocities: expected shape (N, F, 2) with F >= 1, got {velocities.shape}")
    speeds = np.zeros(velocities.shape[0]) if start_standing else np.linalg.norm(velocities[:, 0], axis=1)
    state = initial_state(model, starts, headings, speeds)
    driven_frames = np.full(velocities.shape[0], velocities.shape[1]) if frames is None else np.asarray(frames, dtype=np.int64)
    rests = rest_points(velocities, fps, starts, driven_frames, model.stand_speed, stop)
    # The path is known ahead: each start from standing begins early, by as long as a start falls
    # behind, so the walker is where the path is once it has reached its speed.
    velocities, rests = velocities.copy(), rests.copy()
    leads = np.zeros(velocities.shape[:2])
    lags: dict[float, float] = {}

    def lag(speed: float) -> float:
        if speed not in lags:
            lags[speed] = start_lag(model, speed, fps)
        return lags[speed]

    for i in range(velocities.shape[0]):
        own = slice(0, int(driven_frames[i]))
        source, leads[i, own] = early_starts(velocities[i, own], model.stand_speed, fps, lag)
        velocities[i, own], rests[i, own] = velocities[i, own][source], rests[i, own][source]
    result = run(model, state, 1.0 / fps, velocities, int(np.ceil(_MAX_FINISH_SECONDS * fps)), frames, rests, stop, leads)
    driven = np.full(velocities.shape[0], velocities.shape[1]) if frames is None else np.asarray(frames)
    lengths = np.full(velocities.shape[0], result.rotations.shape[1]) if frames is None else result.length
    return [_walker_synthesis(model, result, i, fps, int(driven[i]), int(lengths[i])) for i in range(velocities.shape[0])]


def start_lag(model: GaitModel, speed: float, fps: float) -> float:
    """Seconds a start from standing falls behind a path that sets off at once at ``speed``
    (clamped to the profile's range; its weight shift, shorter first step and bounded
    acceleration), found by walking one: what a walker whose path is known ahead begins its starts early by."""
    lo, hi = model.profile.speed_range
    speed = float(np.clip(speed, lo, hi))
    count = round(_START_PROBE_SECONDS * fps)
    velocities = np.zeros((1, count, 2))
    velocities[0, :, 1] = speed
    state = initial_state(model, np.zeros((1, 2)), np.zeros(1), np.zeros(1))
    unreachable = np.full((1, count), 1e6)  # nothing caught up: the lag as it falls
    ideal = run(model, state, 1.0 / fps, velocities, 0, leads=unreachable).ideal[0, count]
    return max(speed * count / fps - float(ideal[1]), 0.0) / speed


def early_starts(velocities: Array, still_below: float, fps: float, lag: Callable[[float], float]) -> tuple[NDArray[np.int64], Array]:
    """Each start from standing in ``velocities`` (F, 2) at ``fps`` begun early, by ``lag(speed)``
    seconds (:func:`start_lag`), or by half the stand before it (its frames slower than
    ``still_below``) when that is less: the stand's other half is the walker's to come to rest in
    (after a stop it comes to rest about as late as a start is early) and be seen standing.
    Returns (F,) the frame whose velocity (and stop point) each frame walks at, the start's for the
    frames it took, and (F,) the seconds each frame's input runs ahead of its path."""
    speeds = np.linalg.norm(velocities, axis=1)
    still = speeds < still_below
    source = np.arange(len(velocities))
    leads = np.zeros(len(velocities))
    for start in np.nonzero(still[:-1] & ~still[1:])[0] + 1:
        stand = start - 1
        while stand > 0 and still[stand - 1]:
            stand -= 1
        frames = min(round(lag(round(float(speeds[start]), 3)) * fps), (start - stand) // 2)
        source[start - frames : start] = start
        leads[start - frames :] = frames / fps
    return source, leads


def rest_points(velocities: Array, fps: float, starts: ArrayLike, frames: NDArray[np.int64], still_below: float, stop: bool) -> Array:
    """(N, F, 2) for each walker and frame, where its path next comes to rest: the ideal position
    (``starts`` plus the integrated ``velocities``) at its next frame slower than ``still_below``,
    or with ``stop`` at the end of its ``frames``; NaN where there is none within
    :data:`STOP_HORIZON_M` along the path."""
    n, f = velocities.shape[:2]
    rests = np.full((n, f, 2), np.nan)
    origins = np.broadcast_to(np.asarray(starts, dtype=np.float64).reshape(-1, 2), (n, 2))
    for i in range(n):
        v = velocities[i, : frames[i]]
        count = v.shape[0]
        ideal = origins[i] + np.concatenate((np.zeros((1, 2)), np.cumsum(v / fps, axis=0)))
        along = np.concatenate(([0.0], np.cumsum(np.linalg.norm(v, axis=1) / fps)))
        still = np.append(np.linalg.norm(v, axis=1) < still_below, stop)
        # The first still frame at or after each frame (count + 1: none).
        marks = np.where(still, np.arange(count + 1), count + 1)
        upcoming = np.minimum.accumulate(marks[::-1])[::-1][:count]
        known = upcoming <= count
        near = known & (along[np.minimum(upcoming, count)] - along[:count] <= STOP_HORIZON_M)
        rests[i, :count][near] = ideal[upcoming[near]]
    return rests


def _walker_synthesis(model: GaitModel, result: Run, i: int, fps: float, driven: int, length: int) -> Synthesis:
    rotations = result.rotations[i, :length]
    translations = result.translations[i, :length]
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
        contacts=result.contacts[i, :length],
        ideal=result.ideal[i, :length],
        root=result.root[i, :length],
        driven_frames=driven,
        clamped_frames=int(result.clamped_frames[i]),
        steps=int(result.steps[i]),
        step=result.step[i, :length],
    )


def character_motion(model: GaitModel, synthesis: Synthesis, root_motion: str = "root") -> Clip:
    """What to export of ``synthesis``: the character's own joints (an IK rig's feet driven from
    their virtual ankles), with the travel on the root joint above the pelvis (``root_motion``
    ``"root"``, :func:`with_root_motion`, when the skeleton has one: it goes where the body does,
    :func:`body_track` over a stride of the clip) or on the pelvis (``"pelvis"``)."""
    if root_motion not in ROOT_MOTION:
        raise ValueError(f"root_motion: expected one of {ROOT_MOTION}, got {root_motion!r}")
    clip = synthesis.clip
    if root_motion == "root":
        pelvis = model.canon.pelvis
        rot, pos = clip.world()
        stride = round(model.canon.clip.duration * clip.fps)
        ground, headings = body_track(synthesis.ideal, pos[:, pelvis], rot[:, pelvis], pelvis_facing(model.canon.clip, pelvis), stride)
        clip = with_root_motion(clip, pelvis, ground, headings)
    return to_character(clip, model.canon.virtual)
