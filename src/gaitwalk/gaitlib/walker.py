"""The walking synthesizer of the paper (sections 4.2–4.5), online and vectorised over walkers.

One implementation serves one walker and a crowd: every quantity is an array over N walkers
(struct of arrays), and :class:`Walker` is the N = 1 case of :class:`Crowd`. Each frame a walker
sees only the velocity it is given now; it never sees the future path.

How a step is made
------------------
A walker is always in one of the canonical clip's two steps (``step`` 0 or 1; step k is supported
by leg k). *Step space* is the clip's own space shifted so the support foot's planted ankle (its
*anchor*) is at the origin; a *frame* (origin ``O`` on the ground, heading ``h``) places step space
in the world. Within a step, warp curves are Hermite curves over *world time since the step began*
``w``:

- ``TAU``: the time warp τ(w) → clip time (Table 2 / Table 4), monotone.
- ``ROOT_Z``, ``ROOT_Y``: offsets of the pelvis along the walk and up; ``ROOT_RY``: scale of the
  pelvis yaw (pelvic swivel).
- ``SWING_X``, ``SWING_Y``, ``SWING_Z``, ``SWING_YAW``: offsets of the swing ankle from lift-off (T_OT)
  to landing (T_OC). The paper warps tx and tz and, at a step switch, tx and ry (section 4.4);
  ``SWING_Y`` carries the small height difference between the foot rolling on its toe at lift-off
  and the clip's foot, which the paper leaves implicit.
- ``TURN_ALPHA``, ``TURN_D``: the turn of the swing space about the support foot and its lateral
  translation (Fig. 1, equations 2–4), zero during double support.
- ``FLEX_SUPPORT``, ``FLEX_SWING``, ``FLEX_TRAILING``: foot-flexion functions (Table 3): extra pitch
  of a foot about its lateral axis. The support curve runs past T_OC to the foot's own toe-off and
  is carried into the next step as ``FLEX_TRAILING`` (reading notes 5).

At a step switch the landing foot becomes the support foot: the new frame is the old one carried
through the swing's turn and offsets, so the landing foot does not move; the old support foot is
held in its old frame, rolling on its toe, until lift-off. A speed or heading change re-plans every
curve from the current time, with the current value and slope as the first constraint (Table 4),
so nothing pops and velocities stay continuous.

Centre of mass and the ideal position
-------------------------------------
The application's *ideal position* is the Euler integral of the velocity it gives. The pelvis
(projected on the ground; our centre-of-mass proxy) is planned to meet the ideal position at the
end of each step, offset by where the clip's own pelvis lies from its constant-velocity line at
that moment. That offset is zero at the end of every second step (the loop), so the pelvis meets
the ideal position exactly every second step and oscillates about it in between (section 4.3).

Readings of the paper this module takes (see ``shared/notes/reading-the-paper.md``): F_f is the
step frequency, l = v / F_f(v), Γ = l − L, τ maps world time to clip time, the pole value is the
knee's swivel angle, and the lean spring's steady angle is the inverted pendulum's atan(a_c / g).

Under input no walker could follow (a reversal every frame, a 180-degree turn in one frame, noise),
the model keeps its promise about the feet and gives way on the path: the lean follows the turn
rate the walker can take (``max_turn_per_step`` a step), the end-of-step pelvis target stays
between the feet and within ``_MAX_LATERAL`` step lengths aside, and a pelvis still out of a planted
leg's reach after it is lowered is pulled toward that ankle. The walker then lags the ideal
position by a few steps at most and meets it again once the input is sane.

How it runs
-----------
The model is one compiled kernel (numba): a walker's frame, advancing the state, re-planning and
solving the pose, written once over scalars (vectors are tuples), and loops over walkers, serial or,
for large crowds, over threads (the kernel releases the GIL). A crowd keeps its state as arrays over
walkers and the kernel updates them in place; :func:`build_model` builds the constants once.
The kernel allocates nothing and counts no references (``gaitlib/compiled.py``): each thread gets
its working arrays from :class:`_Scratch`. Nothing global is accumulated: positions are only ever
the frame origin and the ideal position, times restart at every step, so ten hours of walking are
as well conditioned as ten seconds.

The compiled code is cached on disk (numba ``cache=True``): the first run after an install compiles
for a minute or two, later runs load it in a fraction of a second. numba keys each cache on its
own source file only: after editing ``hermite.py``, ``sampling.py``, ``scalar.py`` or
``compiled.py``, touch this file (and ``ik.py`` for ``scalar.py``) too, or the kernel keeps the old
copies of their functions.
"""

from __future__ import annotations

import itertools
import math
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.canonical import THIGH, TOE, CanonicalClip
from gaitwalk.gaitlib.compiled import kernel, kernel_inline
from gaitwalk.gaitlib.hermite import invert, value_slope
from gaitwalk.gaitlib.profile import GAIT_FUNCTIONS, GaitProfile, anchor
from gaitwalk.gaitlib.sampling import LoopSampler, channel, segment
from gaitwalk.gaitlib.scalar import (
    Q4,
    V3,
    add,
    cross,
    norm,
    qabout_y,
    qaxis,
    qbetween,
    qheading,
    qinv,
    qmul,
    qnormalize,
    qrot,
    rotate_y,
    scale,
    sub,
    two_bone_ik,
    unit,
)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

GRAVITY = 9.81
KNOTS = 6
(TAU, ROOT_Z, ROOT_Y, ROOT_RY, SWING_X, SWING_Y, SWING_Z, SWING_YAW, TURN_ALPHA, TURN_D, FLEX_SUPPORT, FLEX_SWING, FLEX_TRAILING) = range(
    13
)
NUM_CURVES = 13
_MIN_GAP = 1e-3  # seconds between two knots of a re-planned curve
_EPS_CHANGE = 1e-9
_MAX_LATERAL = 0.4  # step lengths the pelvis's end-of-step target may lie beside the support foot
_REACH_SOFTNESS = 0.01  # m of extra reach past the clip's own over which the pelvis gives way
# Gait functions as the kernel indexes them (GAIT_FUNCTIONS order).
_FREQ, _DS, _FLEXION, _SWIVEL, _APEX, _NADIR = range(6)
# Crowds at least this large spread their walkers over the cores, one thread per core; below it,
# handing work to a thread costs about what it saves (measured: benchmarks/bench_crowd.py).
PARALLEL_MIN_WALKERS = 400


def _threads() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


# --- the shared model ----------------------------------------------------------------------------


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
    end_offset: Array  # (2, 2) clip pelvis minus its constant-velocity line at T_OC (x, z)
    line_x: Array  # (2,) lateral position of the clip's line of travel in step space
    duration_ratio: Array  # (2,) clip step duration over the mean step duration
    length_ratio: Array  # (2,) clip step length over speed x step duration: an uneven clip keeps its unevenness
    double_support_shift: Array  # (2,)
    flexion_ratio: Array  # (2, 3) support foot pitch at T_IC, T_OC over its toe-off pitch; swing foot at T_OC over its toe-off
    flexion_at_clip: Array  # (2,) what the warps compare F_FF(l) with: F_FF(L_k), or the clip's own
    swivel_at_clip: Array
    apex_at_clip: Array
    nadir_at_clip: Array
    ancestors_world: tuple[Array, Array]  # world rotation, position of the pelvis's parent (static)
    hip_chain: tuple[int, ...]  # joints from the pelvis (exclusive) to the thigh parents, in order
    toe_offset: Array  # (2, 3) each toe joint's offset in its ankle's frame
    leg_reach: Array  # (2, 2) per leg: the clip's longest hip-ankle distance, and the most we allow
    kernel: _KernelModel  # all of the above, as the compiled kernel reads it

    @property
    def num_joints(self) -> int:
        return self.canon.clip.skeleton.num_joints


def build_model(canon: CanonicalClip, profile: GaitProfile) -> GaitModel:
    """Precompute what every walker needs from a canonical clip and a gait profile."""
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
            canon.swivel,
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
    anchored = anchor(profile, canon.speed, 1.0 / mean_duration, float(ds.mean())) if profile.anchor_to_clip else profile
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
        end_offset=end_offset,
        line_x=line_x - anchors[:, 0],
        duration_ratio=durations / mean_duration,
        length_ratio=lengths / (canon.speed * durations),
        double_support_shift=ds - ds.mean(),
        flexion_ratio=flexion_ratio,
        flexion_at_clip=at_clip[0],
        swivel_at_clip=at_clip[1],
        apex_at_clip=at_clip[2],
        nadir_at_clip=at_clip[3],
        ancestors_world=ancestors,
        hip_chain=tuple(chain),
        toe_offset=skel.rest_offsets[canon.legs[:, TOE]],
        leg_reach=np.array([_leg_reach(canon, leg) for leg in range(2)]),
    )
    return GaitModel(**parts, kernel=_kernel_model(parts))


def _leg_reach(canon: CanonicalClip, leg: int) -> tuple[float, float]:
    """The longest hip–ankle distance the clip itself uses, and the longest we let the leg take:
    a centimetre more, but never the last half millimetre of a straight knee."""
    skel = canon.clip.skeleton
    thigh, knee, ankle = (int(j) for j in canon.legs[leg, :3])
    full = float(np.linalg.norm(skel.rest_offsets[knee]) + np.linalg.norm(skel.rest_offsets[ankle]))
    pos = canon.world[1]
    used = float(np.max(np.linalg.norm(pos[:, ankle] - pos[:, thigh], axis=-1)))
    return used, max(min(used + _REACH_SOFTNESS, full - 5e-4), used + 1e-4)


def _nonzero(x: float) -> float:
    return x if abs(x) > 1e-6 else 1e-6


class _KernelModel(NamedTuple):
    """The model's constants as the kernel reads them: contiguous arrays and plain numbers."""

    values: Array  # sampler channels (P, C)
    slopes: Array
    shift: Array
    fps: float
    period: int
    joints: int
    events: Array
    foot_flat: Array
    extremes: Array
    is_apex: NDArray[np.bool_]
    step_length: Array
    beta_p: Array
    beta_w: Array
    anchor: Array
    next_anchor: Array
    trailing_anchor: Array
    root_end: Array
    end_offset: Array
    line_x: Array
    duration_ratio: Array
    length_ratio: Array
    ds_shift: Array
    flexion_ratio: Array
    flexion_at_clip: Array
    swivel_at_clip: Array
    apex_at_clip: Array
    nadir_at_clip: Array
    anc_rot: Array  # (4,)
    anc_pos: Array  # (3,)
    hip_chain: IntArray
    parents: IntArray
    rest_offsets: Array
    root_t0: Array  # (3,) the clip's root translation at frame 0
    root0: Array  # (3,) the clip's pelvis world position at frame 0
    legs: IntArray
    pelvis: int
    toe_offset: Array
    leg_reach: Array
    contacts: NDArray[np.bool_]
    clip_fps: float
    num_frames: int
    speed_lo: float
    speed_hi: float
    lean_stiffness: float
    max_turn: float
    gait_t: Array  # (6, K) the gait functions' knots, padded; gait_k (6,) knots in use
    gait_x: Array
    gait_dx: Array
    gait_k: IntArray


def _kernel_model(parts: dict[str, Any]) -> _KernelModel:
    canon: CanonicalClip = parts["canon"]
    profile: GaitProfile = parts["profile"]
    skel = canon.clip.skeleton
    sampler: LoopSampler = parts["sampler"]
    curves = [getattr(profile, name) for name in GAIT_FUNCTIONS]
    width = max(c.t.size for c in curves)
    gait = np.zeros((3, 6, width))
    for g, c in enumerate(curves):
        gait[:, g, : c.t.size] = (c.t, c.x, c.dx)

    def f64(a: Any) -> Array:
        return np.ascontiguousarray(a, dtype=np.float64)

    return _KernelModel(
        values=f64(sampler.values),
        slopes=f64(sampler.slopes),
        shift=f64(sampler.period_shift),
        fps=float(sampler.fps),
        period=sampler.period,
        joints=skel.num_joints,
        **{
            name: f64(parts[key])
            for name, key in (
                ("events", "events"),
                ("foot_flat", "foot_flat"),
                ("extremes", "extremes"),
                ("step_length", "step_length"),
                ("beta_p", "beta_p"),
                ("beta_w", "beta_w"),
                ("anchor", "anchor"),
                ("next_anchor", "next_anchor"),
                ("trailing_anchor", "trailing_anchor"),
                ("root_end", "root_end"),
                ("end_offset", "end_offset"),
                ("line_x", "line_x"),
                ("duration_ratio", "duration_ratio"),
                ("length_ratio", "length_ratio"),
                ("ds_shift", "double_support_shift"),
                ("flexion_ratio", "flexion_ratio"),
                ("flexion_at_clip", "flexion_at_clip"),
                ("swivel_at_clip", "swivel_at_clip"),
                ("apex_at_clip", "apex_at_clip"),
                ("nadir_at_clip", "nadir_at_clip"),
                ("toe_offset", "toe_offset"),
                ("leg_reach", "leg_reach"),
            )
        },
        is_apex=np.ascontiguousarray(parts["extreme_is_apex"], dtype=np.bool_),
        anc_rot=f64(parts["ancestors_world"][0]),
        anc_pos=f64(parts["ancestors_world"][1]),
        hip_chain=np.array(parts["hip_chain"], dtype=np.int64),
        parents=np.ascontiguousarray(skel.parents, dtype=np.int64),
        rest_offsets=f64(skel.rest_offsets),
        root_t0=f64(canon.clip.root_translation[0]),
        root0=f64(canon.root_position[0]),
        legs=np.ascontiguousarray(canon.legs, dtype=np.int64),
        pelvis=int(canon.pelvis),
        contacts=np.ascontiguousarray(canon.contacts, dtype=np.bool_),
        clip_fps=float(canon.clip.fps),
        num_frames=int(canon.clip.num_frames),
        speed_lo=float(profile.speed_range[0]),
        speed_hi=float(profile.speed_range[1]),
        lean_stiffness=float(profile.lean_stiffness),
        max_turn=float(profile.max_turn_per_step),
        gait_t=f64(gait[0]),
        gait_x=f64(gait[1]),
        gait_dx=f64(gait[2]),
        gait_k=np.array([c.t.size for c in curves], dtype=np.int64),
    )


# --- walker state --------------------------------------------------------------------------------


class CrowdState(NamedTuple):
    """The state of N walkers, every field an array over walkers (about 2 KB per walker).

    A :class:`Crowd` updates its state's arrays in place; :func:`advance` works on a copy.
    """

    step: IntArray  # (N,) 0 or 1
    time: Array  # (N,) world seconds since the current step began
    origin: Array  # (N, 2) frame origin on the ground (x, z)
    heading: Array  # (N,) frame heading
    trailing_origin: Array  # (N, 2) the previous step's frame, which holds the trailing foot
    trailing_heading: Array  # (N,)
    knot_t: Array  # (N, NUM_CURVES, KNOTS)
    knot_x: Array
    knot_dx: Array
    ideal: Array  # (N, 2)
    plan_speed: Array  # (N,)
    plan_heading: Array  # (N,)
    velocity_heading: Array  # (N,) heading of the last velocity (for the lean)
    lean: Array  # (N,) radians, toward the walker's left
    lean_rate: Array  # (N,)
    clamped: NDArray[np.bool_]  # (N,) the last velocity was outside the profile's speed range

    @property
    def size(self) -> int:
        return int(self.step.shape[0])

    def nbytes_per_walker(self) -> float:
        return sum(a.nbytes for a in self) / self.size

    def copy(self) -> CrowdState:
        return CrowdState(*(a.copy() for a in self))

    @staticmethod
    def empty(n: int) -> CrowdState:
        def f(*shape: int) -> Array:
            return np.zeros((n, *shape))

        knots = (NUM_CURVES, KNOTS)
        return CrowdState(
            np.zeros(n, dtype=np.int64), f(), f(2), f(), f(2), f(), f(*knots), f(*knots), f(*knots),
            f(2), f(), f(), f(), f(), f(), np.zeros(n, dtype=np.bool_),
        )  # fmt: skip


class _Scratch(NamedTuple):
    """One thread's working arrays for the kernel, which allocates nothing itself."""

    value: Array  # (NUM_CURVES,) every curve's value and slope now
    slope: Array
    carried: Array  # (NUM_CURVES,) the same, carried over into a new step
    carried_slope: Array
    cand: Array  # (4, 5) candidate knots rows t, x, dx, valid
    trailing_flex: Array  # (3, KNOTS)
    tau: Array  # (3, KNOTS)
    plan: Array  # (3, NUM_CURVES, KNOTS) a new plan's knots t, x, dx
    world_rot: Array  # (J, 4) world transforms down to the thighs' parents
    world_pos: Array  # (J, 3)

    @staticmethod
    def empty(joints: int) -> _Scratch:
        curves = (NUM_CURVES,)
        knots = (3, KNOTS)
        shapes = (curves, curves, curves, curves, (4, 5), knots, knots, (3, NUM_CURVES, KNOTS), (joints, 4), (joints, 3))
        return _Scratch(*(np.empty(shape) for shape in shapes))


@dataclass(frozen=True, eq=False)
class Pose:
    """Synthesised poses of N walkers for one frame.

    rotations (N, J, 4) and translations (N, J, 3) are local joint transforms of the canonical
    clip's skeleton; contacts (N, 2, 2) flag planted (ankle, toe) per leg; ideal (N, 2) is the
    ideal ground position; switched (N,) marks walkers that began a new step this frame.
    """

    rotations: Array
    translations: Array
    contacts: NDArray[np.bool_]
    ideal: Array
    root: Array
    step: IntArray
    switched: NDArray[np.bool_]


# --- the public API ------------------------------------------------------------------------------


def initial_state(model: GaitModel, positions: ArrayLike, headings: ArrayLike, speeds: ArrayLike) -> CrowdState:
    """Walkers in steady-state walking at the start of step 0, pelvis over ``positions`` (N, 2)."""
    positions = np.ascontiguousarray(np.atleast_2d(np.asarray(positions, dtype=np.float64)))
    n = positions.shape[0]
    if positions.shape != (n, 2) or n == 0:
        raise ValueError(f"positions: expected shape (N, 2) with N >= 1, got {positions.shape}")
    heading = np.ascontiguousarray(np.broadcast_to(np.asarray(headings, dtype=np.float64), (n,)))
    speed = np.ascontiguousarray(np.broadcast_to(np.asarray(speeds, dtype=np.float64), (n,)))
    if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(heading)) and np.all(np.isfinite(speed))):
        raise ValueError("positions, headings and speeds must be finite")
    state = CrowdState.empty(n)
    _initial_kernel(model.kernel, state, _Scratch.empty(model.num_joints), positions, heading, speed)
    return state


def _frames_input(velocity: ArrayLike, n: int, dt: float) -> Array:
    v = np.ascontiguousarray(np.asarray(velocity, dtype=np.float64).reshape(-1, 2))
    if v.shape[0] != n:
        raise ValueError(f"velocity: expected one (vx, vz) per walker, shape ({n}, 2), got {np.shape(velocity)}")
    if not np.all(np.isfinite(v)):
        raise ValueError("velocity: every component must be finite")
    if not (dt > 0.0 and math.isfinite(dt)):
        raise ValueError(f"dt: must be a positive number of seconds, got {dt!r}")
    return v


def _new_pose(model: GaitModel, n: int) -> tuple[Array, Array, NDArray[np.bool_], Array, Array, IntArray, NDArray[np.bool_]]:
    """Arrays for a :class:`Pose` of ``n`` walkers, in its field order."""
    j = model.num_joints
    return (
        np.empty((n, j, 4)), np.empty((n, j, 3)), np.empty((n, 2, 2), dtype=np.bool_), np.empty((n, 2)), np.empty((n, 3)),
        np.empty(n, dtype=np.int64), np.zeros(n, dtype=np.bool_),
    )  # fmt: skip


def advance_in_place(
    model: GaitModel, state: CrowdState, dt: float, velocity: ArrayLike, threads: int | None = None, out: Pose | None = None
) -> Pose:
    """Advance every walker of ``state`` (updated in place) by ``dt`` seconds under ground
    velocities ``velocity`` (N, 2) (x, z), and return their poses. ``threads``: how many cores to
    spread the walkers over (default: all of them from PARALLEL_MIN_WALKERS walkers on, else 1).

    ``out``: a pose of these walkers (an earlier return value) to write this frame's into, and
    return, instead of new arrays. A frame loop that reuses one saves fresh memory every frame
    (12 MB for 10,000 walkers), which costs time, most of all when threads fault it in together.
    """
    n = state.size
    v = _frames_input(velocity, n, float(dt))
    if out is None:
        out = Pose(*_new_pose(model, n))
    else:
        _check_pose(out, n, model.num_joints)
    if threads is None:
        threads = _threads() if n >= PARALLEL_MIN_WALKERS else 1
    _over_walkers(_frame, model, state, threads, float(dt), v, out.rotations, out.translations, out.contacts, out.root, out.switched)
    np.copyto(out.ideal, state.ideal)
    np.copyto(out.step, state.step)
    return out


def _check_pose(pose: Pose, n: int, j: int) -> None:
    expected = (
        ("rotations", (n, j, 4), np.float64),
        ("translations", (n, j, 3), np.float64),
        ("contacts", (n, 2, 2), np.bool_),
        ("ideal", (n, 2), np.float64),
        ("root", (n, 3), np.float64),
        ("step", (n,), np.int64),
        ("switched", (n,), np.bool_),
    )
    for name, shape, dtype in expected:
        a = getattr(pose, name)
        if a.shape != shape or a.dtype != dtype or not a.flags.c_contiguous or not a.flags.writeable:
            raise ValueError(f"out.{name}: expected a writeable C-contiguous {np.dtype(dtype).name} array of shape {shape}")


def advance(model: GaitModel, state: CrowdState, dt: float, velocity: ArrayLike) -> tuple[CrowdState, Pose]:
    """Advance every walker by ``dt`` seconds under ground velocities ``velocity`` (N, 2) (x, z);
    ``state`` is left as it was (see :func:`advance_in_place`)."""
    new = state.copy()
    return new, advance_in_place(model, new, dt, velocity)


def pose_of(model: GaitModel, state: CrowdState, switched: NDArray[np.bool_] | None = None) -> Pose:
    """The pose of every walker in ``state``: warps, turning, lean and IK (sections 4.2–4.5)."""
    pose = Pose(*_new_pose(model, state.size))
    _pose_kernel(model.kernel, state, _Scratch.empty(model.num_joints), pose.rotations, pose.translations, pose.contacts, pose.root)
    np.copyto(pose.ideal, state.ideal)
    np.copyto(pose.step, state.step)
    if switched is not None:
        np.copyto(pose.switched, switched)
    return pose


@dataclass(frozen=True, eq=False)
class Run:
    """N walkers driven through whole velocity sequences (see :func:`run`), per walker and frame.

    rotations (N, T, J, 4), translations (N, T, J, 3), contacts (N, T, 2, 2), ideal (N, T, 2),
    root (N, T, 3), step (N, T); clamped_frames and steps (N,) count clamped inputs and initial
    contacts made; length (N,) is each walker's own frame count (start, driven frames, finish).
    Frame 0 is the start; frames past a walker's length repeat its last pose.
    """

    rotations: Array
    translations: Array
    contacts: NDArray[np.bool_]
    ideal: Array
    root: Array
    step: IntArray
    clamped_frames: IntArray
    steps: IntArray
    length: IntArray


def run(model: GaitModel, state: CrowdState, dt: float, velocities: ArrayLike, finish_frames: int, frames: ArrayLike | None = None) -> Run:
    """Drive the walkers of ``state`` (updated in place) frame by frame through ``velocities``
    (N, F, 2), each frame the same online update as :meth:`Crowd.update`; then, for up to
    ``finish_frames`` more, hold each walker's last velocity until its next initial contact (both
    feet on the ground) and hold its pose from there. ``frames`` (N,) gives walkers inputs of
    their own length (the first ``frames[i]`` rows of theirs; default all F). Walkers run in
    parallel over the cores.
    """
    v = np.ascontiguousarray(np.asarray(velocities, dtype=np.float64))
    n = state.size
    if v.ndim != 3 or v.shape[0] != n or v.shape[2] != 2 or v.shape[1] == 0:
        raise ValueError(f"velocities: expected shape ({n}, F, 2) with F >= 1, got {v.shape}")
    driven = np.full(n, v.shape[1], dtype=np.int64) if frames is None else np.ascontiguousarray(np.asarray(frames, dtype=np.int64))
    if driven.shape != (n,) or driven.min() < 1 or driven.max() > v.shape[1]:
        raise ValueError(f"frames: expected ({n},) counts between 1 and {v.shape[1]}")
    _frames_input(v[:, 0], n, float(dt))
    if not all(np.all(np.isfinite(v[i, : driven[i]])) for i in range(n)):
        raise ValueError("velocities: every component must be finite")
    total = int(driven.max()) + 1 + max(int(finish_frames), 0)
    j = model.num_joints
    out = Run(
        rotations=np.empty((n, total, j, 4)),
        translations=np.empty((n, total, j, 3)),
        contacts=np.empty((n, total, 2, 2), dtype=np.bool_),
        ideal=np.empty((n, total, 2)),
        root=np.empty((n, total, 3)),
        step=np.empty((n, total), dtype=np.int64),
        clamped_frames=np.zeros(n, dtype=np.int64),
        steps=np.zeros(n, dtype=np.int64),
        length=np.zeros(n, dtype=np.int64),
    )
    _over_walkers(_run, model, state, _threads(), float(dt), v, driven, out.rotations, out.translations, out.contacts,
                  out.ideal, out.root, out.step, out.clamped_frames, out.steps, out.length)  # fmt: skip
    used = int(out.length.max())
    return Run(
        out.rotations[:, :used], out.translations[:, :used], out.contacts[:, :used], out.ideal[:, :used], out.root[:, :used],
        out.step[:, :used], out.clamped_frames, out.steps, out.length,
    )  # fmt: skip


class Crowd:
    """N walkers sharing one model; ``update(dt, velocities)`` advances all of them one frame.

    The state's arrays are updated in place. ``threads`` as for :func:`advance_in_place`.
    """

    def __init__(
        self, model: GaitModel, positions: ArrayLike, headings: ArrayLike = 0.0, speeds: ArrayLike | None = None, threads: int | None = None
    ) -> None:
        self.model = model
        self.threads = threads
        positions = np.atleast_2d(np.asarray(positions, dtype=np.float64))
        start = model.canon.speed if speeds is None else speeds
        self.state = initial_state(model, positions, headings, start)

    def update(self, dt: float, velocities: ArrayLike, out: Pose | None = None) -> Pose:
        """Advance one frame; ``out`` as for :func:`advance_in_place` (reuse a pose's arrays)."""
        return advance_in_place(self.model, self.state, dt, velocities, self.threads, out)

    def pose(self) -> Pose:
        return pose_of(self.model, self.state)


class Walker:
    """One walker: ``update(dt, velocity)`` with a ground velocity (vx, vz) returns its pose.

    The pose's arrays drop the walker axis: rotations (J, 4), translations (J, 3), contacts (2, 2).
    """

    def __init__(self, model: GaitModel, position: ArrayLike = (0.0, 0.0), heading: float = 0.0, speed: float | None = None) -> None:
        self._crowd = Crowd(model, np.asarray(position, dtype=np.float64)[None], heading, None if speed is None else [speed])

    @property
    def state(self) -> CrowdState:
        return self._crowd.state

    def update(self, dt: float, velocity: ArrayLike) -> Pose:
        return _single(self._crowd.update(dt, velocity))

    def pose(self) -> Pose:
        return _single(self._crowd.pose())


def _single(pose: Pose) -> Pose:
    return Pose(pose.rotations[0], pose.translations[0], pose.contacts[0], pose.ideal[0], pose.root[0], pose.step[0], pose.switched[0])


# --- the compiled kernel -------------------------------------------------------------------------
#
# One walker's frame over scalars: vectors are 3-tuples and quaternions xyzw 4-tuples, with the
# arithmetic of gaitlib/scalar.py. ``K`` is the model's _KernelModel, ``S`` a CrowdState, ``work``
# the thread's _Scratch and ``i`` the walker.


# Array-to-array assignment could need a temporary (numba copies overlapping operands), which the
# kernel cannot allocate: these copy element by element.
@kernel_inline
def _copy1(dst: Array, src: Array) -> None:
    for a in range(src.shape[0]):
        dst[a] = src[a]


@kernel_inline
def _copy2(dst: Array, src: Array) -> None:
    for a in range(src.shape[0]):
        for b in range(src.shape[1]):
            dst[a, b] = src[a, b]


@kernel_inline
def _row3(a: Array, i: int) -> V3:
    return (a[i, 0], a[i, 1], a[i, 2])


@kernel_inline
def _row4(a: Array, i: int) -> Q4:
    return (a[i, 0], a[i, 1], a[i, 2], a[i, 3])


@kernel_inline
def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@kernel_inline
def _harmonic(a: float, b: float) -> float:
    return 2.0 * a * b / max(a + b, 1e-12)


@kernel_inline
def _ch(K: _KernelModel, seg: Any, c: int) -> float:
    return channel(K.values, K.slopes, K.shift, seg, c)


@kernel_inline
def _seg(K: _KernelModel, t_clip: float) -> Any:
    return segment(K.period, K.fps, t_clip)


@kernel_inline
def _gait(K: _KernelModel, g: int, s: float) -> float:
    return value_slope(K.gait_t[g], K.gait_x[g], K.gait_dx[g], K.gait_k[g], s)[0]


# --- the clip's feet -----------------------------------------------------------------------------


@kernel_inline
def _foot(K: _KernelModel, seg: Any, leg: int) -> tuple[V3, Q4, V3]:
    """The clip's ankle position, orientation and toe position of ``leg`` at ``seg``.

    The orientation is aimed, by the smallest rotation, at the sampled toe: channel by channel
    interpolation keeps the ankle and toe positions of a planted foot exactly still, but not the
    orientation that joins them, which would let the toe joint drift between frames.
    """
    b = 4 * K.joints
    ankle = (_ch(K, seg, b + 7 + 3 * leg), _ch(K, seg, b + 8 + 3 * leg), _ch(K, seg, b + 9 + 3 * leg))
    r = 4 * leg
    rot = qnormalize((_ch(K, seg, b + 13 + r), _ch(K, seg, b + 14 + r), _ch(K, seg, b + 15 + r), _ch(K, seg, b + 16 + r)))
    toe = (_ch(K, seg, b + 21 + 3 * leg), _ch(K, seg, b + 22 + 3 * leg), _ch(K, seg, b + 23 + 3 * leg))
    aim = qbetween(qrot(rot, _row3(K.toe_offset, leg)), sub(toe, ankle))
    return ankle, qmul(aim, rot), toe


@kernel_inline
def _flex(ankle: V3, rotation: Q4, toe: V3, delta: float, toe_pivot: bool) -> tuple[V3, Q4, V3]:
    """Pitch a rigid foot by ``delta`` about its lateral axis, pivoting on the toe where
    ``toe_pivot`` and on the ankle elsewhere, so the joint in contact stays where it is."""
    q = qaxis(unit(cross((0.0, 1.0, 0.0), sub(toe, ankle))), delta)
    rot = qmul(q, rotation)
    if toe_pivot:
        return add(toe, qrot(q, sub(ankle, toe))), rot, toe
    return ankle, rot, add(ankle, qrot(q, sub(toe, ankle)))


@kernel_inline
def _trailing_foot(
    K: _KernelModel, step: int, seg: Any, origin: tuple[float, float], heading: float, flex: float, leg: int
) -> tuple[V3, Q4, V3]:
    """World ankle position, rotation and toe position of the trailing foot (held in the previous
    step's frame, rolling on its toe) at the clip time of ``seg``."""
    ankle, rot, toe = _foot(K, seg, leg)
    base = _row3(K.trailing_anchor, step)
    ankle, rot, toe = _flex(sub(ankle, base), rot, sub(toe, base), flex, True)
    place = (origin[0], 0.0, origin[1])
    return add(place, rotate_y(heading, ankle)), qmul(qabout_y(heading), rot), add(place, rotate_y(heading, toe))


# --- knots ---------------------------------------------------------------------------------------


@kernel_inline
def _put(cand: Array, i: int, t: float, x: float, dx: float, valid: bool) -> None:
    cand[0, i], cand[1, i], cand[2, i], cand[3, i] = t, x, dx, 1.0 if valid else 0.0


@kernel
def _pack(cand: Array, width: int, out_t: Array, out_x: Array, out_dx: Array) -> None:
    """Knots (KNOTS,) from ``width`` candidate knots in time order (``cand`` rows t, x, dx,
    valid), keeping the valid ones.

    Knots closer than _MIN_GAP to the previous one are pushed later; unused trailing slots
    continue the curve's last tangent, so evaluating past the last knot is the same either way.
    """
    count = 0
    for valid_pass in (True, False):
        for c in range(width):
            if (cand[3, c] > 0.5) == valid_pass:
                out_t[count], out_x[count], out_dx[count] = cand[0, c], cand[1, c], cand[2, c]
                count += 1
        if valid_pass:
            used = count
    last = used - 1
    for i in range(1, KNOTS):
        prev = out_t[i - 1]
        if i < used:
            out_t[i] = max(out_t[i], prev + _MIN_GAP)
        else:
            out_t[i] = prev + 1.0
            out_x[i] = out_x[last] + out_dx[last] * (out_t[i] - out_t[last])
            out_dx[i] = out_dx[last]


@kernel
def _last_valid(knot_t: Array) -> int:
    """Index of the last real knot: padding knots sit exactly 1 s apart after it."""
    for g in range(KNOTS - 1):
        if abs(knot_t[g + 1] - knot_t[g] - 1.0) <= 1e-12:
            return g
    return KNOTS - 1


# --- planning ------------------------------------------------------------------------------------


@kernel_inline
def _steady(K: _KernelModel, speed: float, step: int) -> tuple[float, float, float]:
    """Steady-state step duration, double-support fraction and step length at ``speed``."""
    freq = _gait(K, _FREQ, speed)
    ds = _gait(K, _DS, freq) + K.ds_shift[step]
    duration = K.duration_ratio[step] / freq
    return duration, ds, speed * duration * K.length_ratio[step]


@kernel_inline
def _steady_tau(K: _KernelModel, step: int, gait: tuple[float, float, float], next_gait: tuple[float, float, float]) -> tuple[V3, V3, V3]:
    """Table 2's time warp for a fresh ``step`` whose steady gait (:func:`_steady`) is ``gait``
    and the next step's ``next_gait``: knots (world, clip, slope)."""
    duration, ds, _ = gait
    next_duration, next_ds, _ = next_gait
    ev = K.events
    w_ot = ds * duration
    first = (ev[step, 1] - ev[step, 0]) / w_ot
    last = (ev[step, 3] - ev[step, 1]) / (duration - w_ot)
    next_first = (ev[1 - step, 1] - ev[1 - step, 0]) / (next_ds * next_duration)
    prev_last = (ev[1 - step, 3] - ev[1 - step, 1]) / (next_duration * (1.0 - next_ds))
    return (
        (0.0, w_ot, duration),
        (ev[step, 0], ev[step, 1], ev[step, 3]),
        (_harmonic(prev_last, first), _harmonic(first, last), _harmonic(last, next_first)),
    )


@kernel
def _swing_offset(
    K: _KernelModel, k: int, t_clip: float, trailing_origin: tuple[float, float], trailing_heading: float, flex: float,
    origin: tuple[float, float], heading: float,
) -> V3:  # fmt: skip
    """Where the trailing foot really is at clip time ``t_clip``, as an offset of the swing
    ankle from the clip's in the current step space."""
    seg = _seg(K, t_clip)
    held = _trailing_foot(K, k, seg, trailing_origin, trailing_heading, flex, 1 - k)[0]
    b = 4 * K.joints + 7 + 3 * (1 - k)
    clip_ankle = sub((_ch(K, seg, b), _ch(K, seg, b + 1), _ch(K, seg, b + 2)), _row3(K.anchor, k))
    return sub(rotate_y(-heading, sub(held, (origin[0], 0.0, origin[1]))), clip_ankle)


@kernel
def _swing_curve(
    cand: Array, out: Array, curve: int, before_ot: bool, w_ot: float, w_c: float, w_oc: float, start: float, start_slope: float,
    end: float, value: Array, slope: Array,
) -> None:  # fmt: skip
    """A swing curve: from lift-off (or now, once lifted) to ``end`` at landing, flat there."""
    if before_ot:
        _put(cand, 0, w_ot, start, start_slope, True)
    else:
        _put(cand, 0, w_c, value[curve], slope[curve], True)
    _put(cand, 1, w_oc, end, 0.0, True)
    _pack(cand, 2, out[0, curve], out[1, curve], out[2, curve])


@kernel_inline
def _retime(K: _KernelModel, k: int, w_c: float, value: Array, slope: Array, speed: float, cand: Array, tau: Array) -> None:
    """Re-plan the time warp ``tau`` (3, KNOTS) of step ``k`` from ``w_c`` for a new ``speed``
    (Tables 2 and 4, equation 1), keeping its value and slope now (``value``, ``slope``)."""
    ev = K.events
    t_c = value[TAU]
    rate = max(slope[TAU], 1e-3)
    gait = _steady(K, speed, k)
    length = gait[2]
    ev_ot, ev_fa, ev_oc = ev[k, 1], ev[k, 2], ev[k, 3]
    st_t, st_x, st_dx = _steady_tau(K, k, gait, _steady(K, speed, 1 - k))
    w_steady_c = invert(st_t, st_x, st_dx, 3, t_c)
    before_ot = t_c < ev_ot - 1e-9
    remaining_steady = st_t[2] - w_steady_c
    if t_c < ev_fa:
        root_now = _ch(K, _seg(K, t_c), 4 * K.joints + 2) - K.anchor[k, 2] + value[ROOT_Z]
        root_goal = K.root_end[k, 2] + K.beta_p[k] * (length - K.step_length[k])
        remaining = max(root_goal - root_now, 0.0) / max(speed, 1e-6)
    else:
        remaining = remaining_steady
    # Keep the re-planned step within reach of the steady one: the heuristic is a heuristic.
    remaining = min(max(remaining, 0.5 * remaining_steady), 2.0 * remaining_steady + _MIN_GAP)
    w_oc_new = w_c + max(remaining, 2 * _MIN_GAP)
    w_ot_new = min(max(st_t[1] + (w_c - w_steady_c), w_c + _MIN_GAP), w_oc_new - _MIN_GAP)
    # Monotone: the pinned current rate must stay within 3x each segment's secant.
    if before_ot:
        w_ot_new = min(w_ot_new, w_c + 3.0 * (ev_ot - t_c) / rate)
        w_oc_new = max(w_oc_new, w_ot_new + _MIN_GAP)
        sec_1 = (ev_ot - t_c) / (w_ot_new - w_c)
    else:
        w_oc_new = min(w_oc_new, w_c + 3.0 * (ev_oc - t_c) / rate)
        sec_1 = (ev_oc - t_c) / (w_oc_new - w_c)
    sec_2 = (ev_oc - ev_ot) / max(w_oc_new - w_ot_new, _MIN_GAP)
    ot_slope = min(max(_harmonic(sec_1, sec_2), 0.0), 3.0 * min(sec_1, sec_2))
    end_slope = min(max(st_dx[2], 0.0), 3.0 * (sec_2 if before_ot else sec_1))
    _put(cand, 0, w_c, t_c, rate, True)
    _put(cand, 1, w_ot_new, ev_ot, ot_slope, before_ot)
    _put(cand, 2, w_oc_new, ev_oc, end_slope, True)
    _pack(cand, 3, tau[0], tau[1], tau[2])


@kernel
def _plan(
    K: _KernelModel, k: int, w_c: float, value: Array, slope: Array, origin: tuple[float, float], heading: float,
    trailing_origin: tuple[float, float], trailing_heading: float, trailing_flex: Array, ideal: tuple[float, float],
    velocity: tuple[float, float], speed: float, target_heading: float, lean: float, tau: Array, out: Array, cand: Array,
) -> None:  # fmt: skip
    """New knots ``out`` (3, NUM_CURVES, KNOTS) (t, x, dx) for every curve from the current
    configuration: step ``k`` at ``w_c`` under the time warp ``tau`` (3, KNOTS), every curve's
    ``value`` and ``slope`` now, the walker's placement and input. ``trailing_flex`` (3, KNOTS) is
    the trailing foot's flexion; ``cand`` (4, 5) is scratch.

    Callers pass variables, not integer or boolean constants: numba compiles a function once per
    argument types, and such a constant is a type of its own (a call with step 0 would compile all
    of this again)."""
    ev = K.events
    t_c = value[TAU]
    gait = _steady(K, speed, k)
    next_gait = _steady(K, speed, 1 - k)
    length = gait[2]
    next_duration, next_ds, _ = next_gait
    length_clip = K.step_length[k]
    ev_ot, ev_oc = ev[k, 1], ev[k, 3]
    before_ot = t_c < ev_ot - 1e-9
    _copy2(out[:, TAU], tau)
    tau_t, tau_x, tau_dx = out[0, TAU], out[1, TAU], out[2, TAU]
    w_oc = invert(tau_t, tau_x, tau_dx, KNOTS, ev_oc - 1e-9)
    w_ot = invert(tau_t, tau_x, tau_dx, KNOTS, ev_ot) if before_ot else w_c
    flat_from, flat_to = K.foot_flat[k, 0], K.foot_flat[k, 1]
    before_flat = t_c < flat_from
    before_heel_off = t_c < flat_to
    w_flat = invert(tau_t, tau_x, tau_dx, KNOTS, flat_from) if before_flat else w_c
    w_heel_off = invert(tau_t, tau_x, tau_dx, KNOTS, flat_to) if before_heel_off else w_c
    w_remaining = w_oc - w_c

    # Where the pelvis must be at the end of the step: the ideal position then, plus the clip's
    # own offset from its line of travel (zero every second step).
    off_x, off_z = K.end_offset[k, 0], K.end_offset[k, 1]
    c, s = math.cos(target_heading), math.sin(target_heading)
    target_x = ideal[0] + velocity[0] * w_remaining + (c * off_x + s * off_z)
    target_z = ideal[1] + velocity[1] * w_remaining + (-s * off_x + c * off_z)
    alpha_end = min(max(_wrap(target_heading - heading), -K.max_turn), K.max_turn)
    local = rotate_y(-(heading + alpha_end), (target_x - origin[0], 0.0, target_z - origin[1]))
    # A target the legs cannot reach (a reversal, a 180-degree turn in one frame) would have the IK
    # drag a planted foot: keep the pelvis between the feet and at most _MAX_LATERAL step lengths
    # aside (normal paths stay well inside: a 90-degree corner takes 0.26), and let the next steps
    # catch up with the ideal position instead.
    root_target_z = min(max(local[2], 0.0), 1.5 * K.beta_p[k] * length)
    # The lean swings the pelvis about the line of travel on the ground; place the line so the
    # leaning pelvis, not the upright one, meets the target.
    lateral = local[0] - K.root_end[k, 0] - K.root_end[k, 1] * math.sin(lean)
    lateral = min(max(lateral, -_MAX_LATERAL * length), _MAX_LATERAL * length)
    landing = min(max(root_target_z / K.beta_p[k], 0.5 * length), 1.5 * length)
    root_z_end = root_target_z - K.root_end[k, 2]
    flex_gain = _gait(K, _FLEXION, landing) - K.flexion_at_clip[k]
    swivel_scale = _gait(K, _SWIVEL, landing) / max(K.swivel_at_clip[k], 1e-9)
    apex = _gait(K, _APEX, landing) - K.apex_at_clip[k]
    nadir = _gait(K, _NADIR, landing) - K.nadir_at_clip[k]

    # Pelvis height: nadir and apex, then the value at T_OC from extending them periodically.
    ext_0, ext_1 = K.extremes[k, 0], K.extremes[k, 1]
    ext_value_0 = apex if K.is_apex[k, 0] else nadir
    ext_value_1 = apex if K.is_apex[k, 1] else nadir
    before_ext_0, before_ext_1 = t_c < ext_0, t_c < ext_1
    w_ext_0 = invert(tau_t, tau_x, tau_dx, KNOTS, ext_0) if before_ext_0 else w_c
    w_ext_1 = invert(tau_t, tau_x, tau_dx, KNOTS, ext_1) if before_ext_1 else w_c
    nt_t, nt_x, nt_dx = _steady_tau(K, 1 - k, next_gait, gait)
    w_next_ext = w_oc + invert(nt_t, nt_x, nt_dx, 3, K.extremes[1 - k, 0])
    next_value = apex if K.is_apex[1 - k, 0] else nadir
    y_end, y_end_slope = value_slope((w_ext_1, max(w_next_ext, w_ext_1 + _MIN_GAP)), (ext_value_1, next_value), (0.0, 0.0), 2, w_oc)

    # The swing foot from lift-off: start where the trailing foot really is then, moving as it
    # moves then (a finite difference over a short clip-time step ``eps``), for C1.
    # Once lifted, the swing curves start from their own value and slope now instead.
    flex_ot, flex_ot_slope = value_slope(trailing_flex[0], trailing_flex[1], trailing_flex[2], KNOTS, w_ot)
    offset_ot = offset_slope = (0.0, 0.0, 0.0)
    if before_ot:
        tau_rate_ot = max(value_slope(tau_t, tau_x, tau_dx, KNOTS, w_ot)[1], 1e-3)
        eps = 1e-3
        offset_ot = _swing_offset(K, k, ev_ot, trailing_origin, trailing_heading, flex_ot, origin, heading)
        offset_eps = _swing_offset(
            K, k, ev_ot + eps, trailing_origin, trailing_heading, flex_ot + flex_ot_slope * eps / tau_rate_ot, origin, heading
        )
        offset_slope = scale(sub(offset_eps, offset_ot), tau_rate_ot / eps)
    yaw_ot = _wrap(trailing_heading - heading)

    _put(cand, 0, w_c, value[ROOT_Z], slope[ROOT_Z], True)
    _put(cand, 1, w_oc, root_z_end, 0.0, True)
    _pack(cand, 2, out[0, ROOT_Z], out[1, ROOT_Z], out[2, ROOT_Z])
    _put(cand, 0, w_c, value[ROOT_Y], slope[ROOT_Y], True)
    _put(cand, 1, w_ext_0, ext_value_0, 0.0, before_ext_0)
    _put(cand, 2, w_ext_1, ext_value_1, 0.0, before_ext_1)
    _put(cand, 3, w_oc, y_end, y_end_slope, True)
    _pack(cand, 4, out[0, ROOT_Y], out[1, ROOT_Y], out[2, ROOT_Y])
    _put(cand, 0, w_c, value[ROOT_RY], slope[ROOT_RY], True)
    _put(cand, 1, w_oc, swivel_scale, 0.0, True)
    _pack(cand, 2, out[0, ROOT_RY], out[1, ROOT_RY], out[2, ROOT_RY])
    # The swing curves SWING_X .. TURN_D, then FLEX_SWING (in a loop: a constant curve index would
    # compile _swing_curve once per curve).
    starts = (offset_ot[0], offset_ot[1], offset_ot[2], yaw_ot, 0.0, 0.0, flex_ot)
    start_slopes = (offset_slope[0], offset_slope[1], offset_slope[2], 0.0, 0.0, 0.0, flex_ot_slope)
    ends = (0.0, 0.0, landing - length_clip, 0.0, alpha_end, lateral, flex_gain * K.flexion_ratio[k, 2])
    for j in range(7):
        curve = SWING_X + j if j < 6 else FLEX_SWING
        _swing_curve(cand, out, curve, before_ot, w_ot, w_c, w_oc, starts[j], start_slopes[j], ends[j], value, slope)
    _put(cand, 0, w_c, value[FLEX_SUPPORT], slope[FLEX_SUPPORT], True)
    _put(cand, 1, w_flat, 0.0, 0.0, before_flat)
    _put(cand, 2, w_heel_off, 0.0, 0.0, before_heel_off)
    _put(cand, 3, w_oc, flex_gain * K.flexion_ratio[k, 1], 0.0, True)
    _put(cand, 4, w_oc + next_ds * next_duration, flex_gain, 0.0, True)
    _pack(cand, 5, out[0, FLEX_SUPPORT], out[1, FLEX_SUPPORT], out[2, FLEX_SUPPORT])
    _copy2(out[:, FLEX_TRAILING], trailing_flex)


@kernel_inline
def _store_plan(S: CrowdState, i: int, out: Array) -> None:
    _copy2(S.knot_t[i], out[0])
    _copy2(S.knot_x[i], out[1])
    _copy2(S.knot_dx[i], out[2])


@kernel_inline
def _knots_of(S: CrowdState, i: int, curve: int, out: Array) -> None:
    """Walker ``i``'s knots of ``curve`` into ``out`` (3, KNOTS) rows t, x, dx."""
    _copy1(out[0], S.knot_t[i, curve])
    _copy1(out[1], S.knot_x[i, curve])
    _copy1(out[2], S.knot_dx[i, curve])


@kernel_inline
def _curves_at(S: CrowdState, i: int, w: float, value: Array, slope: Array) -> None:
    for c in range(NUM_CURVES):
        value[c], slope[c] = value_slope(S.knot_t[i, c], S.knot_x[i, c], S.knot_dx[i, c], KNOTS, w)


# --- one walker's frame --------------------------------------------------------------------------


@kernel
def _initial_one(K: _KernelModel, S: CrowdState, work: _Scratch, i: int, px: float, pz: float, heading: float, start_speed: float) -> None:
    """Walker ``i`` in steady-state walking at the start of step 0, pelvis over (px, pz)."""
    speed = min(max(start_speed, K.speed_lo), K.speed_hi)
    gait = _steady(K, speed, 0)
    prev_gait = _steady(K, speed, 1)
    duration, ds, length = gait
    prev_length = prev_gait[2]
    root_z = (K.beta_w[0] - 1.0) * (length - K.step_length[0])
    root_clip = sub((K.root0[0], K.root0[1], K.root0[2]), _row3(K.anchor, 0))
    o = rotate_y(heading, (root_clip[0] + 0.0, 0.0, root_clip[2] + root_z))
    origin = (px - o[0], pz - o[2])
    # The virtual previous step: the trailing foot one steady step length behind.
    shift = sub(_row3(K.anchor, 0), _row3(K.trailing_anchor, 0))
    shift = rotate_y(heading, (shift[0], shift[1], shift[2] + (prev_length - K.step_length[1])))
    trailing_origin = (origin[0] - shift[0], origin[1] - shift[2])
    flex_prev = _gait(K, _FLEXION, prev_length) - K.flexion_at_clip[1]
    flex_now = _gait(K, _FLEXION, length) - K.flexion_at_clip[0]
    cand, trailing_flex, tau, value, slope, out = work.cand, work.trailing_flex, work.tau, work.value, work.slope, work.plan
    _put(cand, 0, 0.0, flex_prev * K.flexion_ratio[1, 1], 0.0, True)
    _put(cand, 1, ds * duration, flex_prev, 0.0, True)
    _pack(cand, 2, trailing_flex[0], trailing_flex[1], trailing_flex[2])
    st_t, st_x, st_dx = _steady_tau(K, 0, gait, prev_gait)
    for j in range(3):
        _put(cand, j, st_t[j], st_x[j], st_dx[j], True)
    _pack(cand, 3, tau[0], tau[1], tau[2])
    value[:] = 0.0
    slope[:] = 0.0
    value[TAU] = K.events[0, 0]
    slope[TAU] = st_dx[0]
    value[ROOT_Z] = root_z
    value[ROOT_RY] = _gait(K, _SWIVEL, length) / max(K.swivel_at_clip[0], 1e-9)
    value[FLEX_SUPPORT] = flex_now * K.flexion_ratio[0, 0]
    velocity = (speed * math.sin(heading), speed * math.cos(heading))
    S.step[i] = 0
    _plan(K, S.step[i], 0.0, value, slope, origin, heading, trailing_origin, heading, trailing_flex, (px, pz), velocity, speed, heading,
          0.0, tau, out, cand)  # fmt: skip
    # The pelvis height offset at T_IC: the value the periodic extension gives at T_OC.
    out[1, ROOT_Y, 0] = out[1, ROOT_Y, _last_valid(out[0, ROOT_Y])]
    _store_plan(S, i, out)
    S.time[i] = 0.0
    S.origin[i, 0], S.origin[i, 1] = origin
    S.heading[i] = heading
    S.trailing_origin[i, 0], S.trailing_origin[i, 1] = trailing_origin
    S.trailing_heading[i] = heading
    S.ideal[i, 0], S.ideal[i, 1] = px, pz
    S.plan_speed[i] = speed
    S.plan_heading[i] = heading
    S.velocity_heading[i] = heading
    S.lean[i] = 0.0
    S.lean_rate[i] = 0.0
    S.clamped[i] = False


@kernel
def _advance_one(K: _KernelModel, S: CrowdState, work: _Scratch, i: int, dt: float, vx: float, vz: float) -> bool:
    """Advance walker ``i`` by ``dt`` under ground velocity (vx, vz); True where a step began."""
    raw = math.sqrt(vx * vx + vz * vz)
    speed = min(max(raw, K.speed_lo), K.speed_hi)
    heading = math.atan2(vx, vz) if raw > 1e-9 else S.velocity_heading[i]
    vel = (speed * math.sin(heading), speed * math.cos(heading))

    # Lean: a critically damped spring driven by the centripetal acceleration (section 4.4). The
    # walker turns at most max_turn_per_step a step: an input heading changing faster (a reversal
    # in one frame) is not a turn it could lean into, and would throw the hips out of reach.
    max_rate = K.max_turn * _gait(K, _FREQ, speed) / K.duration_ratio[S.step[i]]  # per steady step
    turn_rate = min(max(_wrap(heading - S.velocity_heading[i]) / dt, -max_rate), max_rate)
    target = math.atan(speed * turn_rate / GRAVITY)
    omega = math.sqrt(K.lean_stiffness)
    err = S.lean[i] - target
    j = S.lean_rate[i] + omega * err
    decay = math.exp(-omega * dt)
    lean = target + (err + j * dt) * decay
    S.lean_rate[i] = (S.lean_rate[i] - j * omega * dt) * decay
    S.lean[i] = lean
    S.clamped[i] = raw < K.speed_lo - 1e-9 or raw > K.speed_hi + 1e-9
    S.velocity_heading[i] = heading

    S.ideal[i, 0] += vel[0] * dt
    S.ideal[i, 1] += vel[1] * dt
    time = S.time[i] + dt
    k = S.step[i]
    ev = K.events
    # Step switch where the time warp has reached T_OC.
    end_w = invert(S.knot_t[i, TAU], S.knot_x[i, TAU], S.knot_dx[i, TAU], KNOTS, ev[k, 3] - 1e-9)
    switched = time >= end_w
    retime = abs(speed - S.plan_speed[i]) > _EPS_CHANGE
    if not (switched or retime or abs(_wrap(heading - S.plan_heading[i])) > _EPS_CHANGE):
        S.time[i] = time
        return False
    value, slope, trailing_flex, tau, out, cand = work.value, work.slope, work.trailing_flex, work.tau, work.plan, work.cand
    origin = (S.origin[i, 0], S.origin[i, 1])
    head = S.heading[i]
    if switched:
        _curves_at(S, i, end_w, value, slope)
        alpha = value[TURN_ALPHA]
        shift = sub(_row3(K.next_anchor, k), _row3(K.anchor, k))
        moved = rotate_y(head, rotate_y(alpha, (shift[0] + value[TURN_D], shift[1], shift[2] + value[SWING_Z])))
        new_origin = (origin[0] + moved[0], origin[1] + moved[2])
        new_k = 1 - k
        # The landing foot becomes the support foot: carry the pelvis and flexion curves over.
        carried, carried_slope = work.carried, work.carried_slope
        carried[:] = 0.0
        carried_slope[:] = 0.0
        carried[TAU] = ev[new_k, 0]
        carried_slope[TAU] = slope[TAU]
        carried[ROOT_Z] = value[ROOT_Z] - value[SWING_Z]
        for curve in (ROOT_Y, ROOT_RY):
            carried[curve] = value[curve]
            carried_slope[curve] = slope[curve]
        carried[FLEX_SUPPORT] = value[FLEX_SWING]
        carried_slope[FLEX_SUPPORT] = slope[FLEX_SWING]
        _knots_of(S, i, FLEX_SUPPORT, trailing_flex)
        for a in range(KNOTS):
            trailing_flex[0, a] -= end_w
        remainder = time - end_w
        st_t, st_x, st_dx = _steady_tau(K, new_k, _steady(K, speed, new_k), _steady(K, speed, k))
        _put(cand, 0, st_t[0], st_x[0], slope[TAU], True)
        for a in range(1, 3):
            _put(cand, a, st_t[a], st_x[a], st_dx[a], True)
        _pack(cand, 3, tau[0], tau[1], tau[2])
        ideal = (S.ideal[i, 0] - vel[0] * remainder, S.ideal[i, 1] - vel[1] * remainder)
        _plan(K, new_k, 0.0, carried, carried_slope, new_origin, head + alpha, origin, head, trailing_flex, ideal, vel, speed, heading,
              lean, tau, out, cand)  # fmt: skip
        S.step[i] = new_k
        S.trailing_origin[i, 0], S.trailing_origin[i, 1] = origin
        S.trailing_heading[i] = head
        S.origin[i, 0], S.origin[i, 1] = new_origin
        S.heading[i] = head + alpha
        S.time[i] = remainder
    else:
        # Re-plan from now (Table 4): the input changed.
        _curves_at(S, i, time, value, slope)
        value[TAU] = min(value[TAU], ev[k, 3] - 1e-6)
        _knots_of(S, i, FLEX_TRAILING, trailing_flex)
        _knots_of(S, i, TAU, tau)
        if retime:
            _retime(K, k, time, value, slope, speed, cand, tau)
        trailing = (S.trailing_origin[i, 0], S.trailing_origin[i, 1])
        ideal = (S.ideal[i, 0], S.ideal[i, 1])
        _plan(K, k, time, value, slope, origin, head, trailing, S.trailing_heading[i], trailing_flex, ideal, vel, speed, heading, lean,
              tau, out, cand)  # fmt: skip
        S.time[i] = time
    _store_plan(S, i, out)
    S.plan_speed[i] = speed
    S.plan_heading[i] = heading
    return switched


@kernel
def _pose_one(K: _KernelModel, S: CrowdState, work: _Scratch, i: int, rot: Array, trans: Array, contacts: Array, root_out: Array) -> None:
    """Walker ``i``'s pose: warps, turning, lean and IK (sections 4.2–4.5), into ``rot`` (J, 4),
    ``trans`` (J, 3), ``contacts`` (2, 2) and ``root_out`` (3,) (the pelvis before any drop)."""
    k = S.step[i]
    value = work.value
    for c in range(NUM_CURVES):
        value[c] = value_slope(S.knot_t[i, c], S.knot_x[i, c], S.knot_dx[i, c], KNOTS, S.time[i])[0]
    ev = K.events
    t_clip = min(max(value[TAU], ev[k, 0]), ev[k, 3])
    seg = _seg(K, t_clip)
    heading = S.heading[i]
    place = (S.origin[i, 0], 0.0, S.origin[i, 1])
    anchor_k = _row3(K.anchor, k)
    b = 4 * K.joints

    # Root: warps (Table 1), then lean about the line of travel, then the turn (equation 2).
    root = sub((_ch(K, seg, b), _ch(K, seg, b + 1), _ch(K, seg, b + 2)), anchor_k)
    root = (root[0], root[1] + value[ROOT_Y], root[2] + value[ROOT_Z])
    clip_rot = qnormalize((_ch(K, seg, b + 3), _ch(K, seg, b + 4), _ch(K, seg, b + 5), _ch(K, seg, b + 6)))
    root_rot = qmul(qabout_y((value[ROOT_RY] - 1.0) * qheading(clip_rot)), clip_rot)
    lean_q = qaxis((0.0, 0.0, 1.0), -S.lean[i])
    axis_point = (K.line_x[k], 0.0, root[2])
    root = add(axis_point, qrot(lean_q, sub(root, axis_point)))
    root_rot = qmul(lean_q, root_rot)
    alpha = value[TURN_ALPHA]
    root_world = add(place, rotate_y(heading, rotate_y(alpha, (root[0] + value[TURN_D], root[1], root[2]))))
    root_rot_world = qmul(qabout_y(heading + alpha), root_rot)

    # Support foot: planted in step space, pitched by its flexion about the joint in contact.
    ankle, rot_s, toe = _foot(K, seg, k)
    s_ankle, s_rot, _ = _flex(sub(ankle, anchor_k), rot_s, sub(toe, anchor_k), value[FLEX_SUPPORT], t_clip > K.foot_flat[k, 1])
    support_ankle = add(place, rotate_y(heading, s_ankle))
    support_rot = qmul(qabout_y(heading), s_rot)

    # Swing foot: the trailing foot until lift-off, then the warped, turned clip foot (equation 3).
    swing = 1 - k
    if t_clip >= ev[k, 1]:
        ankle, rot_w, toe = _foot(K, seg, swing)
        w_ankle = sub(ankle, anchor_k)
        w_ankle = (w_ankle[0] + value[SWING_X] + value[TURN_D], w_ankle[1] + value[SWING_Y], w_ankle[2] + value[SWING_Z])
        axis = unit(cross((0.0, 1.0, 0.0), sub(toe, ankle)))
        w_rot = qmul(qabout_y(value[SWING_YAW]), qmul(qaxis(axis, value[FLEX_SWING]), rot_w))
        swing_ankle = add(place, rotate_y(heading, rotate_y(alpha, w_ankle)))
        swing_rot = qmul(qabout_y(heading + alpha), w_rot)
        swing_heading = heading + alpha
    else:
        trailing = (S.trailing_origin[i, 0], S.trailing_origin[i, 1])
        swing_ankle, swing_rot, _ = _trailing_foot(K, k, seg, trailing, S.trailing_heading[i], value[FLEX_TRAILING], swing)
        swing_heading = S.trailing_heading[i]
    if k == 0:
        ankles, ankle_rots, headings = (support_ankle, swing_ankle), (support_rot, swing_rot), (heading, swing_heading)
    else:
        ankles, ankle_rots, headings = (swing_ankle, support_ankle), (swing_rot, support_rot), (swing_heading, heading)
    _solve_skeleton(K, work, seg, root_world, root_rot_world, ankles, ankle_rots, headings, rot, trans)
    root_out[0], root_out[1], root_out[2] = root_world
    # Planted only where the clip is planted on both frames around the sampled time.
    s = t_clip * K.clip_fps
    last = K.num_frames - 1
    s = min(max(s, 0.0), float(last)) if s == s else 0.0
    below = min(max(math.floor(s + 1e-9), 0), last)
    above = min(max(math.ceil(s - 1e-9), 0), last)
    for leg in range(2):
        for joint in range(2):
            contacts[leg, joint] = K.contacts[below, leg, joint] and K.contacts[above, leg, joint]


@kernel
def _solve_skeleton(
    K: _KernelModel, work: _Scratch, seg: Any, root_pos: V3, root_rot: Q4, ankles: tuple[V3, V3], ankle_rots: tuple[Q4, Q4],
    headings: tuple[float, float], rot: Array, trans: Array,
) -> None:  # fmt: skip
    """Local rotations and translations of the whole skeleton: the clip's upper body under the
    synthesised root, and the legs by two-bone IK to the ankle targets (section 4.5)."""
    n = K.joints
    for j in range(n):
        q = qnormalize((_ch(K, seg, 4 * j), _ch(K, seg, 4 * j + 1), _ch(K, seg, 4 * j + 2), _ch(K, seg, 4 * j + 3)))
        rot[j, 0], rot[j, 1], rot[j, 2], rot[j, 3] = q
        trans[j, 0], trans[j, 1], trans[j, 2] = K.rest_offsets[j, 0], K.rest_offsets[j, 1], K.rest_offsets[j, 2]
    trans[0, 0], trans[0, 1], trans[0, 2] = K.root_t0[0], K.root_t0[1], K.root_t0[2]
    # World transforms from the pelvis down to the thighs' parents.
    pelvis = K.pelvis
    world_rot, world_pos = work.world_rot, work.world_pos
    world_rot[pelvis, 0], world_rot[pelvis, 1], world_rot[pelvis, 2], world_rot[pelvis, 3] = root_rot
    world_pos[pelvis, 0], world_pos[pelvis, 1], world_pos[pelvis, 2] = 0.0, 0.0, 0.0
    for j in K.hip_chain:
        p = K.parents[j]
        parent_rot = _row4(world_rot, p)
        world_rot[j, 0], world_rot[j, 1], world_rot[j, 2], world_rot[j, 3] = qmul(parent_rot, _row4(rot, j))
        world_pos[j, 0], world_pos[j, 1], world_pos[j, 2] = add(_row3(world_pos, p), qrot(parent_rot, _row3(trans, j)))
    hips = (_hip(K, 0, world_rot, world_pos, trans, root_pos), _hip(K, 1, world_rot, world_pos, trans, root_pos))
    drop = _reach_drop(hips, ankles, K.leg_reach)
    hips = ((hips[0][0], hips[0][1] - drop, hips[0][2]), (hips[1][0], hips[1][1] - drop, hips[1][2]))
    # Still out of reach (wild input ran the pelvis ahead of a planted foot, further than lowering
    # it can make up): pull the pelvis toward that ankle along the ground until the leg reaches, so
    # the planted foot stays planted. Normal walking never gets here.
    pull = (0.0, 0.0, 0.0)
    for _ in range(2):
        for leg in range(2):
            hip = add(hips[leg], pull)
            delta = sub(hip, ankles[leg])
            limit = K.leg_reach[leg, 1]
            horizontal = math.sqrt(delta[0] ** 2 + delta[2] ** 2)
            if norm(delta) > limit and horizontal > 0.0:
                excess = horizontal - math.sqrt(max(limit**2 - delta[1] ** 2, 0.0))
                pull = sub(pull, (delta[0] * excess / horizontal, 0.0, delta[2] * excess / horizontal))
    hips = (add(hips[0], pull), add(hips[1], pull))
    root_pos = add((root_pos[0], root_pos[1] - drop, root_pos[2]), pull)
    anc_inv = qinv((K.anc_rot[0], K.anc_rot[1], K.anc_rot[2], K.anc_rot[3]))
    rot[pelvis, 0], rot[pelvis, 1], rot[pelvis, 2], rot[pelvis, 3] = qmul(anc_inv, root_rot)
    trans[pelvis, 0], trans[pelvis, 1], trans[pelvis, 2] = qrot(anc_inv, sub(root_pos, (K.anc_pos[0], K.anc_pos[1], K.anc_pos[2])))
    for leg in range(2):
        thigh, knee, ankle = K.legs[leg, 0], K.legs[leg, 1], K.legs[leg, 2]
        parent_rot = _row4(world_rot, K.parents[thigh])
        thigh_ref = qmul(parent_rot, _row4(rot, thigh))
        knee_ref = qmul(thigh_ref, _row4(rot, knee))
        forward = (math.sin(headings[leg]), 0.0, math.cos(headings[leg]))
        swivel = _ch(K, seg, 4 * n + 27 + leg)
        thigh_w, knee_w = two_bone_ik(
            hips[leg], ankles[leg], swivel, forward, thigh_ref, knee_ref,
            _row3(K.rest_offsets, knee), _row3(K.rest_offsets, ankle),
        )  # fmt: skip
        rot[thigh, 0], rot[thigh, 1], rot[thigh, 2], rot[thigh, 3] = qmul(qinv(parent_rot), thigh_w)
        rot[knee, 0], rot[knee, 1], rot[knee, 2], rot[knee, 3] = qmul(qinv(thigh_w), knee_w)
        rot[ankle, 0], rot[ankle, 1], rot[ankle, 2], rot[ankle, 3] = qmul(qinv(knee_w), ankle_rots[leg])


@kernel_inline
def _hip(K: _KernelModel, leg: int, world_rot: Array, world_pos: Array, trans: Array, root_pos: V3) -> V3:
    thigh = K.legs[leg, 0]
    p = K.parents[thigh]
    return add(add(_row3(world_pos, p), qrot(_row4(world_rot, p), _row3(trans, thigh))), root_pos)


@kernel_inline
def _reach_drop(hips: tuple[V3, V3], ankles: tuple[V3, V3], reach: Array) -> float:
    """How far to lower the pelvis so both legs reach their ankles: warps that lengthen the step
    would otherwise straighten a leg past its length and pull a planted foot.

    ``reach`` (2, 2) holds per leg the longest hip–ankle distance the clip itself uses and the
    longest the leg may take. Up to the first nothing changes (so the clip comes back exactly);
    beyond it the distance is eased, C1, toward the second, and the pelvis drops to match.
    """
    drop = 0.0
    for leg in range(2):
        delta = sub(hips[leg], ankles[leg])
        horizontal2 = delta[0] ** 2 + delta[2] ** 2
        dist = math.sqrt(horizontal2 + delta[1] ** 2)
        start, limit = reach[leg, 0], reach[leg, 1]
        span = limit - start
        wanted = start + span * (1.0 - math.exp(-max(dist - start, 0.0) / span)) if dist > start else dist
        drop = max(drop, delta[1] - math.sqrt(max(wanted**2 - horizontal2, 0.0)))
    return drop


# --- loops over walkers --------------------------------------------------------------------------


@kernel
def _initial_kernel(K: _KernelModel, S: CrowdState, work: _Scratch, positions: Array, headings: Array, speeds: Array) -> None:
    for i in range(positions.shape[0]):
        _initial_one(K, S, work, i, positions[i, 0], positions[i, 1], headings[i], speeds[i])


@kernel
def _pose_kernel(
    K: _KernelModel, S: CrowdState, work: _Scratch, rot: Array, trans: Array, contacts: NDArray[np.bool_], root: Array
) -> None:
    for i in range(rot.shape[0]):
        _pose_one(K, S, work, i, rot[i], trans[i], contacts[i], root[i])


@kernel
def _frame(
    K: _KernelModel, S: CrowdState, work: _Scratch, lo: int, hi: int, dt: float, v: Array, rot: Array, trans: Array, contacts: Array,
    root: Array, switched: Array,
) -> None:  # fmt: skip
    for i in range(lo, hi):
        switched[i] = _advance_one(K, S, work, i, dt, v[i, 0], v[i, 1])
        _pose_one(K, S, work, i, rot[i], trans[i], contacts[i], root[i])


@kernel
def _run(
    K: _KernelModel, S: CrowdState, work: _Scratch, lo: int, hi: int, dt: float, v: Array, driven: IntArray, rot: Array, trans: Array,
    contacts: NDArray[np.bool_], ideal: Array, root: Array, step: IntArray, clamped: IntArray, steps: IntArray, length: IntArray,
) -> None:  # fmt: skip
    for i in range(lo, hi):
        frames = driven[i]
        _pose_one(K, S, work, i, rot[i, 0], trans[i, 0], contacts[i, 0], root[i, 0])
        _copy1(ideal[i, 0], S.ideal[i])
        step[i, 0] = S.step[i]
        length[i] = rot.shape[1]
        for f in range(1, rot.shape[1]):
            if f >= length[i]:  # finished: hold the pose where both feet came down
                _copy2(rot[i, f], rot[i, f - 1])
                _copy2(trans[i, f], trans[i, f - 1])
                _copy2(contacts[i, f], contacts[i, f - 1])
                _copy1(ideal[i, f], ideal[i, f - 1])
                _copy1(root[i, f], root[i, f - 1])
                step[i, f] = step[i, f - 1]
                continue
            g = min(f, frames) - 1
            switched = _advance_one(K, S, work, i, dt, v[i, g, 0], v[i, g, 1])
            _pose_one(K, S, work, i, rot[i, f], trans[i, f], contacts[i, f], root[i, f])
            _copy1(ideal[i, f], S.ideal[i])
            step[i, f] = S.step[i]
            if f <= frames:
                clamped[i] += S.clamped[i]
            steps[i] += switched
            if switched and f > frames:
                length[i] = f + 1


def _over_walkers(loop: Callable[..., None], model: GaitModel, state: CrowdState, threads: int, *args: Any) -> None:
    """Call ``loop(K, S, work, lo, hi, *args)`` over walker ranges, each with its own scratch: the
    first range in the calling thread, the others on the worker threads (the kernels release the
    GIL, and walkers never touch each other's state)."""
    n = state.size
    threads = max(1, min(threads, n))
    bounds = [n * t // threads for t in range(threads + 1)]
    ranges = list(itertools.pairwise(bounds))
    jobs = [_workers().submit(loop, model.kernel, state, _Scratch.empty(model.num_joints), lo, hi, *args) for lo, hi in ranges[1:]]
    try:
        loop(model.kernel, state, _Scratch.empty(model.num_joints), *ranges[0], *args)
    finally:
        for job in jobs:
            job.result()


_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def _workers() -> ThreadPoolExecutor:
    """Worker threads, one per core, started once: starting them every frame cost half a
    millisecond, more than a frame of a few hundred walkers."""
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(_threads(), thread_name_prefix="gaitwalk")
        return _pool


def _forget_workers() -> None:
    global _pool, _pool_lock
    _pool, _pool_lock = None, threading.Lock()


os.register_at_fork(after_in_child=_forget_workers)  # a forked child has none of its parent's threads
