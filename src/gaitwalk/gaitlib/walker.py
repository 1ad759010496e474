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
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.canonical import THIGH, TOE, CanonicalClip
from gaitwalk.gaitlib.hermite import evaluate
from gaitwalk.gaitlib.ik import two_bone_ik
from gaitwalk.gaitlib.profile import GaitProfile, anchor
from gaitwalk.gaitlib.sampling import LoopSampler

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
_UP = np.array([0.0, 1.0, 0.0])


# --- small vector helpers ------------------------------------------------------------------------


def _yaw_vec(angle: Array, v: Array) -> Array:
    """Rotate vectors (..., 3) about +Y by ``angle`` (...,): +Z turns toward +X."""
    c, s = np.cos(angle), np.sin(angle)
    out = np.array(v, dtype=np.float64)
    out[..., 0] = c * v[..., 0] + s * v[..., 2]
    out[..., 2] = -s * v[..., 0] + c * v[..., 2]
    return out


def _wrap(angle: Array) -> Array:
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def _ground(p: Array) -> Array:
    """Lift (..., 2) ground points (x, z) to (..., 3)."""
    return np.stack((p[..., 0], np.zeros(p.shape[:-1]), p[..., 1]), axis=-1)


def _flex(ankle: Array, rotation: Array, toe: Array, delta: Array, toe_pivot: NDArray[np.bool_]) -> tuple[Array, Array, Array]:
    """Pitch a rigid foot by ``delta`` about its lateral axis, pivoting on the toe where
    ``toe_pivot`` and on the ankle elsewhere, so the joint in contact stays where it is."""
    forward = toe - ankle
    axis = np.cross(_UP, forward)
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    q = quat.from_axis_angle(axis, delta)
    about_toe = toe + quat.rotate(q, ankle - toe)
    about_ankle = ankle + quat.rotate(q, toe - ankle)
    pivot = toe_pivot[..., None]
    return np.where(pivot, about_toe, ankle), quat.mul(q, rotation), np.where(pivot, toe, about_ankle)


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

    return GaitModel(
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


# --- channels of a sampled clip ----------------------------------------------------------------


@dataclass(frozen=True)
class _Channels:
    """Views into sampled channel rows (N, C)."""

    rotations: Array  # (N, J, 4)
    root_pos: Array
    root_rot: Array
    ankle_pos: Array  # (N, 2, 3)
    ankle_rot: Array  # (N, 2, 4)
    toe_pos: Array  # (N, 2, 3)
    swivel: Array  # (N, 2)


def _sample(model: GaitModel, t_clip: Array) -> _Channels:
    """The clip's channels at clip times ``t_clip`` (N,).

    Each foot's orientation is aimed, by the smallest rotation, at the sampled toe: channel by
    channel interpolation keeps the ankle and toe positions of a planted foot exactly still, but
    not the orientation that joins them, which would let the toe joint drift between frames.
    """
    rows = model.sampler(t_clip)
    n = rows.shape[0]
    j = model.num_joints
    b = 4 * j
    ankle_pos = rows[:, b + 7 : b + 13].reshape(n, 2, 3)
    ankle_rot = quat.normalize(rows[:, b + 13 : b + 21].reshape(n, 2, 4))
    toe_pos = rows[:, b + 21 : b + 27].reshape(n, 2, 3)
    ankle_rot = quat.mul(quat.between(quat.rotate(ankle_rot, model.toe_offset), toe_pos - ankle_pos), ankle_rot)
    return _Channels(
        rotations=quat.normalize(rows[:, :b].reshape(n, j, 4)),
        root_pos=rows[:, b : b + 3],
        root_rot=quat.normalize(rows[:, b + 3 : b + 7]),
        ankle_pos=ankle_pos,
        ankle_rot=ankle_rot,
        toe_pos=toe_pos,
        swivel=rows[:, b + 27 : b + 29],
    )


# --- walker state --------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CrowdState:
    """The state of N walkers, every field an array over walkers (about 2 KB per walker)."""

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
        return sum(getattr(self, f.name).nbytes for f in fields(self)) / self.size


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


# --- Hermite curves over walkers -----------------------------------------------------------------


def _pack(candidates: list[tuple[Array, Array, Array, NDArray[np.bool_]]]) -> tuple[Array, Array, Array]:
    """Knot arrays (M, KNOTS) from candidate knots listed in time order, keeping the valid ones.

    Knots closer than _MIN_GAP to the previous one are pushed later; unused trailing slots
    continue the curve's last tangent, so evaluating past the last knot is the same either way.
    """
    t = np.stack([c[0] for c in candidates], axis=1)
    x = np.stack([c[1] for c in candidates], axis=1)
    dx = np.stack([c[2] for c in candidates], axis=1)
    valid = np.stack([c[3] for c in candidates], axis=1)
    order = np.argsort(~valid, axis=1, kind="stable")
    t, x, dx = (np.take_along_axis(a, order, axis=1) for a in (t, x, dx))
    count = valid.sum(axis=1)
    m = t.shape[0]
    out_t = np.empty((m, KNOTS))
    out_x = np.empty((m, KNOTS))
    out_dx = np.empty((m, KNOTS))
    width = t.shape[1]
    out_t[:, :width] = t
    out_x[:, :width] = x
    out_dx[:, :width] = dx
    rows = np.arange(m)
    for i in range(1, KNOTS):
        used = i < count
        prev_t = out_t[:, i - 1]
        if i < width:
            out_t[:, i] = np.where(used, np.maximum(out_t[:, i], prev_t + _MIN_GAP), prev_t + 1.0)
        else:
            out_t[:, i] = prev_t + 1.0
        last = count - 1
        pad_x = out_x[rows, last] + out_dx[rows, last] * (out_t[:, i] - out_t[rows, last])
        out_x[:, i] = np.where(used, out_x[:, i], pad_x)
        out_dx[:, i] = np.where(used, out_dx[:, i], out_dx[rows, last])
    return out_t, out_x, out_dx


def _invert(t: Array, x: Array, dx: Array, target: Array, iterations: int = 40) -> Array:
    """World times at which monotone curves (M, K) reach ``target`` (M,), by bisection."""
    lo = t[:, 0].copy()
    hi = t[:, -1].copy()
    # Past the last knot the curve is a line: widen until it covers the target.
    hi_val = evaluate(t, x, dx, hi)[0]
    slope = np.maximum(dx[:, -1], 1e-6)
    hi = np.where(hi_val < target, hi + (target - hi_val) / slope + 1e-6, hi)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        below = evaluate(t, x, dx, mid)[0] < target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return 0.5 * (lo + hi)


def _harmonic(a: Array, b: Array) -> Array:
    return 2.0 * a * b / np.maximum(a + b, 1e-12)


# --- planning ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Gait:
    """Steady-state gait quantities at a speed, for a step (arrays over walkers)."""

    duration: Array
    double_support: Array
    length: Array


def _steady(model: GaitModel, speed: Array, step: IntArray) -> _Gait:
    profile = model.profile
    freq = profile.step_frequency(speed)
    ds = profile.double_support(freq) + model.double_support_shift[step]
    duration = model.duration_ratio[step] / freq
    return _Gait(duration, ds, speed * duration * model.length_ratio[step])


def _steady_tau(model: GaitModel, speed: Array, step: IntArray) -> tuple[Array, Array, Array]:
    """Table 2's time warp for a fresh step at ``speed``: knots (M, 3) in (world, clip, slope)."""
    gait = _steady(model, speed, step)
    nxt = _steady(model, speed, 1 - step)
    ev = model.events[step]
    ev_next = model.events[1 - step]
    w_ot = gait.double_support * gait.duration
    first = (ev[:, 1] - ev[:, 0]) / w_ot
    last = (ev[:, 3] - ev[:, 1]) / (gait.duration - w_ot)
    next_first = (ev_next[:, 1] - ev_next[:, 0]) / (nxt.double_support * nxt.duration)
    prev_last = (ev_next[:, 3] - ev_next[:, 1]) / (nxt.duration * (1.0 - nxt.double_support))
    t = np.stack((np.zeros_like(w_ot), w_ot, gait.duration), axis=1)
    x = ev[:, [0, 1, 3]]
    dx = np.stack((_harmonic(prev_last, first), _harmonic(first, last), _harmonic(last, next_first)), axis=1)
    return t, x, dx


@dataclass(frozen=True)
class _Now:
    """What a plan starts from, for M walkers: the step, the time within it, every curve's value
    and slope now, and the walker's placement and input."""

    step: IntArray
    time: Array
    value: Array  # (M, NUM_CURVES)
    slope: Array
    origin: Array
    heading: Array
    trailing_origin: Array
    trailing_heading: Array
    trailing_flex: tuple[Array, Array, Array]  # FLEX_TRAILING knots (M, K)
    ideal: Array
    velocity: Array  # (M, 2) clamped
    speed: Array
    target_heading: Array
    lean: Array
    retime: NDArray[np.bool_]  # (M,) re-plan the time warp (the speed changed)
    tau: tuple[Array, Array, Array]  # the current time warp's knots


def _plan(model: GaitModel, now: _Now) -> tuple[Array, Array, Array]:
    """New knots (M, NUM_CURVES, KNOTS) for every curve from the current configuration."""
    k = now.step
    m = k.shape[0]
    ev = model.events[k]
    w_c = now.time
    t_c = now.value[:, TAU]
    rate = np.maximum(now.slope[:, TAU], 1e-3)
    gait = _steady(model, now.speed, k)
    nxt = _steady(model, now.speed, 1 - k)
    length_clip = model.step_length[k]

    # Time warp (Tables 2 and 4, equation 1).
    st_t, st_x, st_dx = _steady_tau(model, now.speed, k)
    w_steady_c = _invert(st_t, st_x, st_dx, t_c)
    w_steady_ot = st_t[:, 1]
    before_ot = t_c < ev[:, 1] - 1e-9
    before_fa = t_c < ev[:, 2]
    root_clip_z_now = model.sampler(t_c)[:, 4 * model.num_joints + 2] - model.anchor[k, 2]
    root_now = root_clip_z_now + now.value[:, ROOT_Z]
    root_goal = model.root_end[k, 2] + model.beta_p[k] * (gait.length - length_clip)
    remaining_distance = np.maximum(root_goal - root_now, 0.0) / np.maximum(now.speed, 1e-6)
    remaining_steady = st_t[:, 2] - w_steady_c
    remaining = np.where(before_fa, remaining_distance, remaining_steady)
    # Keep the re-planned step within reach of the steady one: the heuristic is a heuristic.
    remaining = np.clip(remaining, 0.5 * remaining_steady, 2.0 * remaining_steady + _MIN_GAP)
    w_oc_new = w_c + np.maximum(remaining, 2 * _MIN_GAP)
    w_ot_new = np.clip(w_steady_ot + (w_c - w_steady_c), w_c + _MIN_GAP, w_oc_new - _MIN_GAP)
    # Monotone: the pinned current rate must stay within 3x each segment's secant.
    span_next = np.where(before_ot, ev[:, 1], ev[:, 3]) - t_c
    limit = w_c + 3.0 * span_next / rate
    w_first = np.minimum(np.where(before_ot, w_ot_new, w_oc_new), limit)
    w_ot_new = np.where(before_ot, w_first, w_ot_new)
    w_oc_new = np.where(before_ot, np.maximum(w_oc_new, w_ot_new + _MIN_GAP), w_first)
    sec_1 = (np.where(before_ot, ev[:, 1], ev[:, 3]) - t_c) / (np.where(before_ot, w_ot_new, w_oc_new) - w_c)
    sec_2 = (ev[:, 3] - ev[:, 1]) / np.maximum(w_oc_new - w_ot_new, _MIN_GAP)
    end_slope = st_dx[:, 2]
    ot_slope = np.clip(_harmonic(sec_1, sec_2), 0.0, 3.0 * np.minimum(sec_1, sec_2))
    end_slope = np.clip(end_slope, 0.0, 3.0 * np.where(before_ot, sec_2, sec_1))
    retimed = _pack(
        [
            (w_c, t_c, rate, np.ones(m, dtype=bool)),
            (w_ot_new, ev[:, 1], ot_slope, before_ot),
            (w_oc_new, ev[:, 3], end_slope, np.ones(m, dtype=bool)),
        ]
    )
    tau = tuple(np.where(now.retime[:, None], new, old) for new, old in zip(retimed, now.tau, strict=True))
    tau_t, tau_x, tau_dx = tau
    w_oc = _invert(tau_t, tau_x, tau_dx, ev[:, 3] - 1e-9)
    w_ot = np.where(before_ot, _invert(tau_t, tau_x, tau_dx, ev[:, 1]), w_c)
    flat = model.foot_flat[k]
    before_flat = t_c < flat[:, 0]
    before_heel_off = t_c < flat[:, 1]
    w_flat = np.where(before_flat, _invert(tau_t, tau_x, tau_dx, flat[:, 0]), w_c)
    w_heel_off = np.where(before_heel_off, _invert(tau_t, tau_x, tau_dx, flat[:, 1]), w_c)
    w_remaining = w_oc - w_c

    # Where the pelvis must be at the end of the step: the ideal position then, plus the clip's
    # own offset from its line of travel (zero every second step).
    ideal_end = now.ideal + now.velocity * w_remaining[:, None]
    off = model.end_offset[k]
    target_world = ideal_end + np.stack(
        (
            np.cos(now.target_heading) * off[:, 0] + np.sin(now.target_heading) * off[:, 1],
            -np.sin(now.target_heading) * off[:, 0] + np.cos(now.target_heading) * off[:, 1],
        ),
        axis=1,
    )
    max_turn = model.profile.max_turn_per_step
    alpha_end = np.clip(_wrap(now.target_heading - now.heading), -max_turn, max_turn)
    local = _yaw_vec(-(now.heading + alpha_end), _ground(target_world - now.origin))
    root_target_z = local[:, 2]
    # The lean swings the pelvis about the line of travel on the ground; place the line so the
    # leaning pelvis, not the upright one, meets the target.
    lean_shift = model.root_end[k, 1] * np.sin(now.lean)
    lateral = local[:, 0] - model.root_end[k, 0] - lean_shift
    landing = np.clip(root_target_z / model.beta_p[k], 0.5 * gait.length, 1.5 * gait.length)
    root_z_end = root_target_z - model.root_end[k, 2]

    profile = model.profile
    flex_gain = profile.foot_flexion(landing) - model.flexion_at_clip[k]
    swivel_scale = profile.pelvic_swivel(landing) / np.maximum(model.swivel_at_clip[k], 1e-9)
    apex = profile.hip_apex(landing) - model.apex_at_clip[k]
    nadir = profile.hip_nadir(landing) - model.nadir_at_clip[k]

    always = np.ones(m, dtype=bool)
    zeros = np.zeros(m)

    def from_now(curve: int) -> tuple[Array, Array, Array, NDArray[np.bool_]]:
        return (w_c, now.value[:, curve], now.slope[:, curve], always)

    # Pelvis height: nadir and apex, then the value at T_OC from extending them periodically.
    ext = model.extremes[k]
    is_apex = model.extreme_is_apex[k]
    ext_values = np.where(is_apex, apex[:, None], nadir[:, None])
    before_ext = t_c[:, None] < ext
    w_ext = np.stack([np.where(before_ext[:, i], _invert(tau_t, tau_x, tau_dx, ext[:, i]), w_c) for i in range(2)], axis=1)
    next_ext = model.extremes[1 - k][:, 0]
    next_tau = _steady_tau(model, now.speed, 1 - k)
    w_next_ext = w_oc + _invert(*next_tau, next_ext)
    next_is_apex = model.extreme_is_apex[1 - k][:, 0]
    next_value = np.where(next_is_apex, apex, nadir)
    y_end, y_end_slope = evaluate(
        np.stack((w_ext[:, 1], np.maximum(w_next_ext, w_ext[:, 1] + _MIN_GAP)), axis=1),
        np.stack((ext_values[:, 1], next_value), axis=1),
        np.zeros((m, 2)),
        w_oc,
    )

    # The swing foot from lift-off: start where the trailing foot really is then, moving as it
    # moves then (a finite difference over a short clip-time step ``eps``), for C1.
    swing = 1 - k
    rows = np.arange(m)
    flex_ot, flex_ot_slope = _curve_at(now.trailing_flex, w_ot)
    tau_rate_ot = np.maximum(evaluate(tau_t, tau_x, tau_dx, w_ot)[1], 1e-3)
    eps = 1e-3
    offsets = []
    for dt_clip in (0.0, eps):
        held = _trailing_foot(
            model, k, ev[:, 1] + dt_clip, now.trailing_origin, now.trailing_heading, flex_ot + flex_ot_slope * dt_clip / tau_rate_ot, swing
        )[0]
        clip_ankle = _sample(model, ev[:, 1] + dt_clip).ankle_pos[rows, swing] - model.anchor[k]
        offsets.append(_yaw_vec(-now.heading, held - _ground(now.origin)) - clip_ankle)
    offset_ot = offsets[0]
    offset_slope = (offsets[1] - offsets[0]) / eps * tau_rate_ot[:, None]
    yaw_ot = _wrap(now.trailing_heading - now.heading)
    end_swing = np.stack((zeros, zeros, landing - length_clip), axis=1)

    def swing_curve(curve: int, start: Array, start_slope: Array, end: Array) -> list[tuple[Array, Array, Array, NDArray[np.bool_]]]:
        return [
            (
                np.where(before_ot, w_ot, w_c),
                np.where(before_ot, start, now.value[:, curve]),
                np.where(before_ot, start_slope, now.slope[:, curve]),
                always,
            ),
            (w_oc, end, zeros, always),
        ]

    def turn_curve(curve: int, end: Array) -> list[tuple[Array, Array, Array, NDArray[np.bool_]]]:
        return swing_curve(curve, zeros, zeros, end)

    ratio = model.flexion_ratio[k]
    w_support_toe_off = w_oc + nxt.double_support * nxt.duration
    curves = [
        (TAU, None),
        (ROOT_Z, [from_now(ROOT_Z), (w_oc, root_z_end, zeros, always)]),
        (
            ROOT_Y,
            [
                from_now(ROOT_Y),
                (w_ext[:, 0], ext_values[:, 0], zeros, before_ext[:, 0]),
                (w_ext[:, 1], ext_values[:, 1], zeros, before_ext[:, 1]),
                (w_oc, y_end, y_end_slope, always),
            ],
        ),
        (ROOT_RY, [from_now(ROOT_RY), (w_oc, swivel_scale, zeros, always)]),
        (SWING_X, swing_curve(SWING_X, offset_ot[:, 0], offset_slope[:, 0], end_swing[:, 0])),
        (SWING_Y, swing_curve(SWING_Y, offset_ot[:, 1], offset_slope[:, 1], end_swing[:, 1])),
        (SWING_Z, swing_curve(SWING_Z, offset_ot[:, 2], offset_slope[:, 2], end_swing[:, 2])),
        (SWING_YAW, swing_curve(SWING_YAW, yaw_ot, zeros, zeros)),
        (TURN_ALPHA, turn_curve(TURN_ALPHA, alpha_end)),
        (TURN_D, turn_curve(TURN_D, lateral)),
        (
            FLEX_SUPPORT,
            [
                from_now(FLEX_SUPPORT),
                (w_flat, zeros, zeros, before_flat),
                (w_heel_off, zeros, zeros, before_heel_off),
                (w_oc, flex_gain * ratio[:, 1], zeros, always),
                (w_support_toe_off, flex_gain, zeros, always),
            ],
        ),
        (FLEX_SWING, swing_curve(FLEX_SWING, flex_ot, flex_ot_slope, flex_gain * ratio[:, 2])),
    ]
    out_t = np.empty((m, NUM_CURVES, KNOTS))
    out_x = np.empty_like(out_t)
    out_dx = np.empty_like(out_t)
    out_t[:, TAU], out_x[:, TAU], out_dx[:, TAU] = tau
    for curve, candidates in curves:
        if candidates is not None:
            out_t[:, curve], out_x[:, curve], out_dx[:, curve] = _pack(candidates)
    out_t[:, FLEX_TRAILING], out_x[:, FLEX_TRAILING], out_dx[:, FLEX_TRAILING] = now.trailing_flex
    return out_t, out_x, out_dx


def _curve_at(knots: tuple[Array, Array, Array], s: Array) -> tuple[Array, Array]:
    """Value and slope of per-walker curves ``knots`` (M, K) at ``s`` (M,)."""
    return evaluate(knots[0], knots[1], knots[2], s)


def _trailing_foot(
    model: GaitModel, step: IntArray, t_clip: Array, origin: Array, heading: Array, flex: Array, leg: IntArray
) -> tuple[Array, Array, Array]:
    """World ankle position, rotation and toe position of the trailing foot (held in the previous
    step's frame, rolling on its toe) at clip times ``t_clip``."""
    ch = _sample(model, t_clip)
    rows = np.arange(step.shape[0])
    base = model.trailing_anchor[step]
    ankle = ch.ankle_pos[rows, leg] - base
    toe = ch.toe_pos[rows, leg] - base
    ankle, rot, toe = _flex(ankle, ch.ankle_rot[rows, leg], toe, flex, np.ones(step.shape, dtype=bool))
    place = _ground(origin)
    return place + _yaw_vec(heading, ankle), quat.mul(quat.about_y(heading), rot), place + _yaw_vec(heading, toe)


# --- the engine ----------------------------------------------------------------------------------


def _velocity_input(model: GaitModel, velocity: Array, previous_heading: Array) -> tuple[Array, Array, Array, NDArray[np.bool_]]:
    raw = np.linalg.norm(velocity, axis=1)
    speed = model.profile.clamp_speed(raw)
    heading = np.where(raw > 1e-9, np.arctan2(velocity[:, 0], velocity[:, 1]), previous_heading)
    clamped_velocity = speed[:, None] * np.stack((np.sin(heading), np.cos(heading)), axis=1)
    out_of_range = (raw < model.profile.speed_range[0] - 1e-9) | (raw > model.profile.speed_range[1] + 1e-9)
    return speed, heading, clamped_velocity, out_of_range


def initial_state(model: GaitModel, positions: ArrayLike, headings: ArrayLike, speeds: ArrayLike) -> CrowdState:
    """Walkers in steady-state walking at the start of step 0, pelvis over ``positions`` (N, 2)."""
    positions = np.atleast_2d(np.asarray(positions, dtype=np.float64))
    n = positions.shape[0]
    heading = np.broadcast_to(np.asarray(headings, dtype=np.float64), (n,)).copy()
    speed = model.profile.clamp_speed(np.broadcast_to(np.asarray(speeds, dtype=np.float64), (n,)).copy())
    step = np.zeros(n, dtype=np.int64)
    gait = _steady(model, speed, step)
    prev = _steady(model, speed, 1 - step)
    length_clip = model.step_length[0]
    root_z = (model.beta_w[0] - 1.0) * (gait.length - length_clip)
    root_clip = model.canon.root_position[0] - model.anchor[0]
    origin = (
        positions
        - _yaw_vec(heading, np.tile([root_clip[0], 0.0, root_clip[2]], (n, 1)) + np.stack((np.zeros(n), np.zeros(n), root_z), 1))[:, [0, 2]]
    )
    # The virtual previous step: the trailing foot one steady step length behind.
    trailing_shift = (
        model.anchor[0] - model.trailing_anchor[0] + np.stack((np.zeros(n), np.zeros(n), prev.length - model.step_length[1]), 1)
    )
    trailing_origin = origin - _yaw_vec(heading, trailing_shift)[:, [0, 2]]
    profile = model.profile
    flex_prev = profile.foot_flexion(prev.length) - model.flexion_at_clip[1]
    flex_now = profile.foot_flexion(gait.length) - model.flexion_at_clip[0]
    trailing_flex = _pack(
        [
            (np.zeros(n), flex_prev * model.flexion_ratio[1, 1], np.zeros(n), np.ones(n, dtype=bool)),
            (gait.double_support * gait.duration, flex_prev, np.zeros(n), np.ones(n, dtype=bool)),
        ]
    )
    tau = _steady_tau(model, speed, step)
    value = np.zeros((n, NUM_CURVES))
    slope = np.zeros((n, NUM_CURVES))
    value[:, TAU] = model.events[0, 0]
    slope[:, TAU] = tau[2][:, 0]
    value[:, ROOT_Z] = root_z
    value[:, ROOT_RY] = profile.pelvic_swivel(gait.length) / np.maximum(model.swivel_at_clip[0], 1e-9)
    value[:, FLEX_SUPPORT] = flex_now * model.flexion_ratio[0, 0]
    tau_packed = _pack([(tau[0][:, i], tau[1][:, i], tau[2][:, i], np.ones(n, dtype=bool)) for i in range(3)])
    velocity = speed[:, None] * np.stack((np.sin(heading), np.cos(heading)), axis=1)
    now = _Now(
        step=step, time=np.zeros(n), value=value, slope=slope, origin=origin, heading=heading,
        trailing_origin=trailing_origin, trailing_heading=heading.copy(), trailing_flex=trailing_flex,
        ideal=positions.copy(), velocity=velocity, speed=speed, target_heading=heading, lean=np.zeros(n),
        retime=np.zeros(n, dtype=bool), tau=tau_packed,
    )  # fmt: skip
    knot_t, knot_x, knot_dx = _plan(model, now)
    # The pelvis height offset at T_IC: the value the periodic extension gives at T_OC.
    knot_x[:, ROOT_Y, 0] = knot_x[:, ROOT_Y, :][np.arange(n), _last_valid(knot_t[:, ROOT_Y])]
    return CrowdState(
        step=step,
        time=np.zeros(n),
        origin=origin,
        heading=heading,
        trailing_origin=trailing_origin,
        trailing_heading=heading.copy(),
        knot_t=knot_t,
        knot_x=knot_x,
        knot_dx=knot_dx,
        ideal=positions.copy(),
        plan_speed=speed,
        plan_heading=heading.copy(),
        velocity_heading=heading.copy(),
        lean=np.zeros(n),
        lean_rate=np.zeros(n),
        clamped=np.zeros(n, dtype=bool),
    )


def _last_valid(knot_t: Array) -> IntArray:
    """Index of the last real knot: padding knots sit exactly 1 s apart after it."""
    gaps = np.diff(knot_t, axis=1)
    is_pad = np.isclose(gaps, 1.0, rtol=0.0, atol=1e-12)
    first_pad = np.where(is_pad.any(axis=1), np.argmax(is_pad, axis=1), KNOTS - 1)
    return first_pad


def _evaluate_all(state_t: Array, state_x: Array, state_dx: Array, w: Array) -> tuple[Array, Array]:
    return evaluate(state_t, state_x, state_dx, np.broadcast_to(w[:, None], state_t.shape[:2]))


def advance(model: GaitModel, state: CrowdState, dt: float, velocity: ArrayLike) -> tuple[CrowdState, Pose]:
    """Advance every walker by ``dt`` seconds under ground velocities ``velocity`` (N, 2) (x, z)."""
    velocity = np.atleast_2d(np.asarray(velocity, dtype=np.float64))
    speed, heading, clamped_velocity, out_of_range = _velocity_input(model, velocity, state.velocity_heading)

    # Lean: a critically damped spring driven by the centripetal acceleration (section 4.4).
    turn_rate = _wrap(heading - state.velocity_heading) / dt
    target = np.arctan(speed * turn_rate / GRAVITY)
    omega = np.sqrt(model.profile.lean_stiffness)
    err = state.lean - target
    j = state.lean_rate + omega * err
    decay = np.exp(-omega * dt)
    lean = target + (err + j * dt) * decay
    lean_rate = (state.lean_rate - j * omega * dt) * decay

    ideal = state.ideal + clamped_velocity * dt
    time = state.time + dt
    knot_t, knot_x, knot_dx = state.knot_t.copy(), state.knot_x.copy(), state.knot_dx.copy()
    step = state.step.copy()
    origin, head = state.origin.copy(), state.heading.copy()
    trailing_origin, trailing_heading = state.trailing_origin.copy(), state.trailing_heading.copy()
    plan_speed, plan_heading = state.plan_speed.copy(), state.plan_heading.copy()

    # Step switch where the time warp has reached T_OC.
    end_w = _invert(knot_t[:, TAU], knot_x[:, TAU], knot_dx[:, TAU], model.events[step, 3] - 1e-9)
    switched = time >= end_w
    if np.any(switched):
        idx = np.nonzero(switched)[0]
        k = step[idx]
        value, slope = _evaluate_all(knot_t[idx], knot_x[idx], knot_dx[idx], end_w[idx])
        alpha = value[:, TURN_ALPHA]
        shift = model.next_anchor[k] - model.anchor[k] + np.stack((value[:, TURN_D], np.zeros(idx.size), value[:, SWING_Z]), axis=1)
        new_origin = origin[idx] + _yaw_vec(head[idx], _yaw_vec(alpha, shift))[:, [0, 2]]
        new_heading = head[idx] + alpha
        new_k = 1 - k
        carried = np.zeros((idx.size, NUM_CURVES))
        carried_slope = np.zeros((idx.size, NUM_CURVES))
        carried[:, TAU] = model.events[new_k, 0]
        carried_slope[:, TAU] = slope[:, TAU]
        carried[:, ROOT_Z] = value[:, ROOT_Z] - value[:, SWING_Z]
        for curve in (ROOT_Y, ROOT_RY):
            carried[:, curve] = value[:, curve]
            carried_slope[:, curve] = slope[:, curve]
        carried[:, FLEX_SUPPORT] = value[:, FLEX_SWING]
        carried_slope[:, FLEX_SUPPORT] = slope[:, FLEX_SWING]
        trailing_flex = (knot_t[idx, FLEX_SUPPORT] - end_w[idx, None], knot_x[idx, FLEX_SUPPORT], knot_dx[idx, FLEX_SUPPORT])
        remainder = time[idx] - end_w[idx]
        tau_fresh = _steady_tau(model, speed[idx], new_k)
        tau_fresh[2][:, 0] = slope[:, TAU]
        tau_packed = _pack([(tau_fresh[0][:, i], tau_fresh[1][:, i], tau_fresh[2][:, i], np.ones(idx.size, dtype=bool)) for i in range(3)])
        now = _Now(
            step=new_k, time=np.zeros(idx.size), value=carried, slope=carried_slope, origin=new_origin, heading=new_heading,
            trailing_origin=origin[idx], trailing_heading=head[idx], trailing_flex=trailing_flex,
            ideal=ideal[idx] - clamped_velocity[idx] * remainder[:, None], velocity=clamped_velocity[idx], speed=speed[idx],
            target_heading=heading[idx], lean=lean[idx], retime=np.zeros(idx.size, dtype=bool), tau=tau_packed,
        )  # fmt: skip
        kt, kx, kdx = _plan(model, now)
        knot_t[idx], knot_x[idx], knot_dx[idx] = kt, kx, kdx
        step[idx] = new_k
        trailing_origin[idx], trailing_heading[idx] = origin[idx], head[idx]
        origin[idx], head[idx] = new_origin, new_heading
        time[idx] = remainder
        plan_speed[idx], plan_heading[idx] = speed[idx], heading[idx]

    # Re-plan where the input changed (Table 4).
    changed = (~switched) & ((np.abs(speed - plan_speed) > _EPS_CHANGE) | (np.abs(_wrap(heading - plan_heading)) > _EPS_CHANGE))
    if np.any(changed):
        idx = np.nonzero(changed)[0]
        value, slope = _evaluate_all(knot_t[idx], knot_x[idx], knot_dx[idx], time[idx])
        value[:, TAU] = np.minimum(value[:, TAU], model.events[step[idx], 3] - 1e-6)
        trailing_flex = (knot_t[idx, FLEX_TRAILING], knot_x[idx, FLEX_TRAILING], knot_dx[idx, FLEX_TRAILING])
        tau_now = (knot_t[idx, TAU], knot_x[idx, TAU], knot_dx[idx, TAU])
        now = _Now(
            step=step[idx], time=time[idx], value=value, slope=slope, origin=origin[idx], heading=head[idx],
            trailing_origin=trailing_origin[idx], trailing_heading=trailing_heading[idx], trailing_flex=trailing_flex,
            ideal=ideal[idx], velocity=clamped_velocity[idx], speed=speed[idx], target_heading=heading[idx], lean=lean[idx],
            retime=np.abs(speed[idx] - plan_speed[idx]) > _EPS_CHANGE, tau=tau_now,
        )  # fmt: skip
        kt, kx, kdx = _plan(model, now)
        knot_t[idx], knot_x[idx], knot_dx[idx] = kt, kx, kdx
        plan_speed[idx], plan_heading[idx] = speed[idx], heading[idx]

    new_state = CrowdState(
        step=step,
        time=time,
        origin=origin,
        heading=head,
        trailing_origin=trailing_origin,
        trailing_heading=trailing_heading,
        knot_t=knot_t,
        knot_x=knot_x,
        knot_dx=knot_dx,
        ideal=ideal,
        plan_speed=plan_speed,
        plan_heading=plan_heading,
        velocity_heading=heading,
        lean=lean,
        lean_rate=lean_rate,
        clamped=out_of_range,
    )
    return new_state, pose_of(model, new_state, switched)


def pose_of(model: GaitModel, state: CrowdState, switched: NDArray[np.bool_] | None = None) -> Pose:
    """The pose of every walker in ``state``: warps, turning, lean and IK (sections 4.2–4.5)."""
    n = state.size
    rows = np.arange(n)
    k = state.step
    support, swing = k, 1 - k
    value, _ = _evaluate_all(state.knot_t, state.knot_x, state.knot_dx, state.time)
    ev = model.events[k]
    t_clip = np.clip(value[:, TAU], ev[:, 0], ev[:, 3])
    ch = _sample(model, t_clip)
    place = _ground(state.origin)
    anchor_k = model.anchor[k]

    # Root: warps (Table 1), then lean about the line of travel, then the turn (equation 2).
    root = ch.root_pos - anchor_k
    root[:, 1] += value[:, ROOT_Y]
    root[:, 2] += value[:, ROOT_Z]
    yaw = quat.heading(ch.root_rot)
    root_rot = quat.mul(quat.about_y((value[:, ROOT_RY] - 1.0) * yaw), ch.root_rot)
    lean_q = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), -state.lean)
    axis_point = np.stack((model.line_x[k], np.zeros(n), root[:, 2]), axis=1)
    root = axis_point + quat.rotate(lean_q, root - axis_point)
    root_rot = quat.mul(lean_q, root_rot)
    alpha = value[:, TURN_ALPHA]
    turned = np.array(root)
    turned[:, 0] += value[:, TURN_D]
    root_world = place + _yaw_vec(state.heading, _yaw_vec(alpha, turned))
    root_rot_world = quat.mul(quat.about_y(state.heading + alpha), root_rot)

    # Support foot: planted in step space, pitched by its flexion about the joint in contact.
    flat = model.foot_flat[k]
    s_ankle, s_rot, _ = _flex(
        ch.ankle_pos[rows, support] - anchor_k,
        ch.ankle_rot[rows, support],
        ch.toe_pos[rows, support] - anchor_k,
        value[:, FLEX_SUPPORT],
        t_clip > flat[:, 1],
    )
    support_ankle = place + _yaw_vec(state.heading, s_ankle)
    support_rot = quat.mul(quat.about_y(state.heading), s_rot)

    # Swing foot: the trailing foot until lift-off, then the warped, turned clip foot (equation 3).
    lifted = t_clip >= ev[:, 1]
    trail_ankle, trail_rot, _ = _trailing_foot(
        model, k, t_clip, state.trailing_origin, state.trailing_heading, value[:, FLEX_TRAILING], swing
    )
    w_ankle = ch.ankle_pos[rows, swing] - anchor_k + np.stack((value[:, SWING_X], value[:, SWING_Y], value[:, SWING_Z]), axis=1)
    forward = ch.toe_pos[rows, swing] - ch.ankle_pos[rows, swing]
    axis = np.cross(_UP, forward)
    axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    w_rot = quat.mul(
        quat.about_y(value[:, SWING_YAW]), quat.mul(quat.from_axis_angle(axis, value[:, FLEX_SWING]), ch.ankle_rot[rows, swing])
    )
    w_ankle[:, 0] += value[:, TURN_D]
    swing_ankle = np.where(lifted[:, None], place + _yaw_vec(state.heading, _yaw_vec(alpha, w_ankle)), trail_ankle)
    swing_rot = np.where(lifted[:, None], quat.mul(quat.about_y(state.heading + alpha), w_rot), trail_rot)
    swing_heading = np.where(lifted, state.heading + alpha, state.trailing_heading)

    ankles = np.empty((n, 2, 3))
    ankle_rots = np.empty((n, 2, 4))
    ankles[rows, support], ankles[rows, swing] = support_ankle, swing_ankle
    ankle_rots[rows, support], ankle_rots[rows, swing] = support_rot, swing_rot
    headings = np.empty((n, 2))
    headings[rows, support], headings[rows, swing] = state.heading, swing_heading

    rotations, translations = _solve_skeleton(model, ch, root_world, root_rot_world, ankles, ankle_rots, headings)
    # Planted only where the clip is planted on both frames around the sampled time.
    s = t_clip * model.canon.clip.fps
    last = model.canon.clip.num_frames - 1
    below = np.clip(np.floor(s + 1e-9).astype(np.int64), 0, last)
    above = np.clip(np.ceil(s - 1e-9).astype(np.int64), 0, last)
    contacts = model.canon.contacts[below] & model.canon.contacts[above]
    return Pose(
        rotations=rotations,
        translations=translations,
        contacts=contacts,
        ideal=state.ideal,
        root=root_world,
        step=k,
        switched=np.zeros(n, dtype=bool) if switched is None else switched,
    )


def _solve_skeleton(
    model: GaitModel, ch: _Channels, root_pos: Array, root_rot: Array, ankles: Array, ankle_rots: Array, headings: Array
) -> tuple[Array, Array]:
    """Local rotations and translations of the whole skeleton: the clip's upper body under the
    synthesised root, and the legs by two-bone IK to the ankle targets (section 4.5)."""
    skel = model.canon.clip.skeleton
    n = root_pos.shape[0]
    pelvis = model.canon.pelvis
    rotations = np.array(ch.rotations)
    translations = np.broadcast_to(skel.rest_offsets, (n, skel.num_joints, 3)).copy()
    translations[:, 0] = model.canon.clip.root_translation[0]
    # World transforms from the pelvis down to the thighs' parents.
    world_rot = {pelvis: root_rot}
    world_pos = {pelvis: np.zeros_like(root_pos)}
    for j in model.hip_chain:
        p = int(skel.parents[j])
        world_rot[j] = quat.mul(world_rot[p], rotations[:, j])
        world_pos[j] = world_pos[p] + quat.rotate(world_rot[p], translations[:, j])
    legs = [tuple(int(x) for x in leg) for leg in model.canon.legs]
    hips = np.stack(
        [
            world_pos[int(skel.parents[leg[THIGH]])] + quat.rotate(world_rot[int(skel.parents[leg[THIGH]])], translations[:, leg[THIGH]])
            for leg in legs
        ],
        axis=1,
    )
    hips += root_pos[:, None]
    drop = _reach_drop(hips, ankles, model.leg_reach)
    root_pos = root_pos - drop[:, None] * _UP
    hips[..., 1] -= drop[:, None]
    anc_rot, anc_pos = model.ancestors_world
    anc_inv = quat.inv(anc_rot)
    rotations[:, pelvis] = quat.mul(anc_inv, root_rot)
    translations[:, pelvis] = quat.rotate(anc_inv, root_pos - anc_pos)
    forward = np.zeros((n, 3))
    for leg_index, (thigh, knee, ankle_j, _toe) in enumerate(legs):
        parent_rot = world_rot[int(skel.parents[thigh])]
        thigh_ref = quat.mul(parent_rot, rotations[:, thigh])
        knee_ref = quat.mul(thigh_ref, rotations[:, knee])
        forward[:, 0], forward[:, 2] = np.sin(headings[:, leg_index]), np.cos(headings[:, leg_index])
        thigh_w, knee_w = two_bone_ik(
            hips[:, leg_index],
            ankles[:, leg_index],
            ch.swivel[:, leg_index],
            forward,
            thigh_ref,
            knee_ref,
            skel.rest_offsets[knee],
            skel.rest_offsets[ankle_j],
        )
        rotations[:, thigh] = quat.mul(quat.inv(parent_rot), thigh_w)
        rotations[:, knee] = quat.mul(quat.inv(thigh_w), knee_w)
        rotations[:, ankle_j] = quat.mul(quat.inv(knee_w), ankle_rots[:, leg_index])
    return rotations, translations


_REACH_SOFTNESS = 0.01  # m of extra reach past the clip's own over which the pelvis gives way


def _reach_drop(hips: Array, ankles: Array, reach: Array) -> Array:
    """How far (N,) to lower the pelvis so both legs reach their ankles: warps that lengthen the
    step would otherwise straighten a leg past its length and pull a planted foot.

    ``reach`` (2, 2) holds per leg the longest hip–ankle distance the clip itself uses and the
    longest the leg may take. Up to the first nothing changes (so the clip comes back exactly);
    beyond it the distance is eased, C1, toward the second, and the pelvis drops to match.
    """
    delta = hips - ankles
    horizontal2 = delta[..., 0] ** 2 + delta[..., 2] ** 2
    dist = np.sqrt(horizontal2 + delta[..., 1] ** 2)
    start, limit = reach[:, 0], reach[:, 1]
    span = limit - start
    eased = start + span * (1.0 - np.exp(-np.maximum(dist - start, 0.0) / span))
    wanted = np.where(dist > start, eased, dist)
    vertical = np.sqrt(np.maximum(wanted**2 - horizontal2, 0.0))
    return np.maximum(np.max(delta[..., 1] - vertical, axis=-1), 0.0)


# --- the public, stateful wrappers ---------------------------------------------------------------


class Crowd:
    """N walkers sharing one model; ``update(dt, velocities)`` advances all of them one frame."""

    def __init__(self, model: GaitModel, positions: ArrayLike, headings: ArrayLike = 0.0, speeds: ArrayLike | None = None) -> None:
        self.model = model
        positions = np.atleast_2d(np.asarray(positions, dtype=np.float64))
        start = model.canon.speed if speeds is None else speeds
        self.state = initial_state(model, positions, headings, start)

    def update(self, dt: float, velocities: ArrayLike) -> Pose:
        self.state, pose = advance(self.model, self.state, dt, velocities)
        return pose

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
        return _single(self._crowd.update(dt, np.asarray(velocity, dtype=np.float64)[None]))

    def pose(self) -> Pose:
        return _single(self._crowd.pose())


def _single(pose: Pose) -> Pose:
    return Pose(*(getattr(pose, f.name)[0] for f in fields(pose)))
