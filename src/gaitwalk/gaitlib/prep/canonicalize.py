"""From a two-step window to a :class:`CanonicalClip`: rigid legs, loop closure, clean contacts.

The window's frames ``0..N`` hold two steps; frame ``N`` is the next initial contact of leg 0, so
the clip is periodic with period ``N`` frames and a travel ``D`` along +Z: position(f + N) =
position(f) + D. Everything below works on that periodic timeline, so a stance that runs across
the seam (leg 1's, which starts mid-clip and ends after the next IC) is handled like any other.

- Loop closure: every channel's residual ``X[N] - X[0]`` (less the travel) is spread linearly
  over the clip and its velocity mismatch by a quadratic with zero ends, so the seam is C1.
- Contact cleaning: each planted ankle is pinned at the mean of its planted positions, each planted
  toe at the mean of its own (at the toe bone's length from the ankle); the ankle rotation turns so
  the toe lands there during foot-flat, and the ankle moves so the toe stays during heel-off. The
  corrections fade out C1 outside the contacts, and the analytic two-bone IK (with the data's own
  knee swivel) turns them into thigh and knee rotations, so the result is exact by construction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.canonical import ANKLE, FORWARD, KNEE, TOE, CanonicalClip
from gaitwalk.gaitlib.ik import swivel_angle, two_bone_ik
from gaitwalk.gaitlib.prep.contacts import Stance, intervals
from gaitwalk.gaitlib.skeleton import Clip

Array = NDArray[np.float64]
Bool = NDArray[np.bool_]
Ints = NDArray[np.int64]

FADE_S = 0.12  # how far outside a contact its correction fades out


def resample(clip: Clip, start: float, end: float, frames: int) -> Clip:
    """``frames + 1`` evenly spaced frames from (sub-)frame ``start`` to ``end`` inclusive: local
    rotations slerped and translations interpolated between the frames around each time. The
    result's frame rate makes its duration the span's, so events keep their times."""
    t = np.linspace(start, end, frames + 1)
    i = np.clip(np.floor(t).astype(np.int64), 0, clip.num_frames - 2)
    u = np.clip(t - i, 0.0, 1.0)
    rot = quat.unroll(np.array(clip.rotations), axis=0)
    trans = clip.local_translations()
    rotations = quat.slerp(rot[i], rot[i + 1], u[:, None])
    translations = (1.0 - u)[:, None, None] * trans[i] + u[:, None, None] * trans[i + 1]
    fps = clip.fps * frames / (end - start)
    jt = translations if clip.joint_translations is not None or int(np.sum(clip.skeleton.parents < 0)) > 1 else None
    return Clip(clip.skeleton, fps, quat.normalize(rotations), translations[:, 0], jt)


def window_contacts(stances: tuple[Stance, Stance], start: float, end: float, frames: int) -> Bool:
    """(frames + 1, 2, 2) planted masks of leg 0's and leg 1's stances on the periodic timeline of
    ``resample(clip, start, end, frames)``: a stance across the seam is planted on both sides."""
    t = np.linspace(start, end, frames + 1)
    period = end - start
    out = np.zeros((frames + 1, 2, 2), dtype=bool)
    for k, stance in enumerate(stances):
        out[:, k] = stance.planted(t) | stance.planted(t + period) | stance.planted(t - period)
    return out


def with_channels(clip: Clip, rotations: Array, translations: Array) -> Clip:
    """``clip`` with new local rotations and (F, J, 3) local translations (kept per joint if it had them)."""
    keep = clip.joint_translations is not None or int(np.sum(clip.skeleton.parents < 0)) > 1
    return Clip(clip.skeleton, clip.fps, quat.normalize(rotations), translations[:, 0], translations if keep else None)


def rigid_legs(clip: Clip, legs: NDArray[np.int64]) -> Clip:
    """Knee, ankle and toe at a constant offset from their parents: the IK form needs fixed bones."""
    if clip.joint_translations is None:
        return clip
    trans = clip.local_translations()
    cols = legs[:, [KNEE, ANKLE, TOE]].ravel()
    trans[:, cols] = trans[:, cols].mean(axis=0)
    return with_channels(clip, np.array(clip.rotations), trans)


def _path_to_root(parents: NDArray[np.int64], joint: int) -> list[int]:
    out = []
    while joint >= 0:
        out.append(joint)
        joint = int(parents[joint])
    return out


def _seam_correction(residual: Array, velocity_mismatch: Array, frames: int) -> Array:
    """(frames + 1, ...) correction: ``residual`` at the end, zero at the start, fixing the velocity mismatch."""
    u = (np.arange(frames + 1) / frames).reshape((-1,) + (1,) * residual.ndim)
    return residual * u + velocity_mismatch * frames * (u * u - u) / 2.0


@dataclass(frozen=True)
class Closure:
    clip: Clip
    position_mm: float  # largest joint position residual at the seam before closing
    rotation_deg: float  # largest local rotation residual at the seam before closing


def close_loop(clip: Clip, pelvis: int) -> Closure:
    """Make the last frame the first one advanced along +Z, with a C1 seam."""
    n = clip.num_frames - 1
    skel = clip.skeleton
    rot = quat.unroll(np.array(clip.rotations), axis=0)
    trans = clip.local_translations()
    world_rot, world_pos = clip.world()
    travel = float(world_pos[n, pelvis, 2] - world_pos[0, pelvis, 2])
    # Joints on the pelvis's path to the root keep the forward part of their translation change.
    expected = np.zeros_like(trans[0])
    for j in _path_to_root(skel.parents, pelvis):
        p = int(skel.parents[j])
        forward = FORWARD if p < 0 else quat.rotate(quat.inv(world_rot[0, p]), FORWARD)
        expected[j] = (trans[n, j] - trans[0, j]) @ forward * forward
    residual_t = trans[n] - trans[0] - expected
    # Velocities at the seam by second-order one-sided differences: a first-order one mistakes the
    # curvature of a perfectly periodic motion (a foot decelerating into its heel strike) for a
    # mismatch, and its correction bends the whole clip.
    v_end_t = (3.0 * trans[n] - 4.0 * trans[n - 1] + trans[n - 2]) / 2.0
    v_start_t = (-3.0 * trans[0] + 4.0 * trans[1] - trans[2]) / 2.0
    trans = trans - _seam_correction(residual_t, v_end_t - v_start_t, n)
    residual_r = quat.to_rotvec(quat.mul(rot[n], quat.inv(rot[0])))
    v_end_r = (-4.0 * quat.to_rotvec(quat.mul(rot[n - 1], quat.inv(rot[n]))) + quat.to_rotvec(quat.mul(rot[n - 2], quat.inv(rot[n])))) / 2.0
    v_start_r = (4.0 * quat.to_rotvec(quat.mul(rot[1], quat.inv(rot[0]))) - quat.to_rotvec(quat.mul(rot[2], quat.inv(rot[0])))) / 2.0
    rot = quat.mul(quat.from_rotvec(-_seam_correction(residual_r, v_end_r - v_start_r, n)), rot)
    # Exactly equal at the seam, not merely to rounding.
    rot[n] = rot[0]
    trans[n] = trans[0] + expected
    # Joints above the pelvis (a static helper root) do not travel: the seam is judged below it.
    below = [j for j in range(skel.num_joints) if pelvis in _path_to_root(skel.parents, j)]
    gap = world_pos[n, below] - world_pos[0, below] - np.array([0.0, 0.0, travel])
    return Closure(
        with_channels(clip, rot, trans),
        float(np.max(np.linalg.norm(gap, axis=-1)) * 1000.0),
        float(np.degrees(np.max(np.linalg.norm(residual_r, axis=-1)))),
    )


def cyclic_runs(mask: Bool) -> list[tuple[int, int]]:
    """``[start, end)`` runs of a periodic mask; a run across the seam has ``end > len(mask)``."""
    n = len(mask)
    if mask.all():
        return [(0, n)]
    runs = intervals(mask)
    if len(runs) > 1 and runs[0][0] == 0 and runs[-1][1] == n:
        first = runs.pop(0)
        runs[-1] = (runs[-1][0], n + first[1])
    return runs


def _smooth_fade(s: float | Array) -> Array:
    """1 at 0, 0 at 1, zero slope at both ends."""
    s = np.clip(s, 0.0, 1.0)
    return 1.0 - 3.0 * s * s + 2.0 * s**3


def fill_periodic(known: Bool, values: Array, fade: int) -> Array:
    """Values on a periodic timeline: ``values`` where ``known``, C1 fades to zero in between."""
    n = len(known)
    out = np.where(known[:, None], values, 0.0)
    runs = cyclic_runs(known)
    if not runs or runs == [(0, n)]:
        return out
    for i, (_a, b) in enumerate(runs):
        nxt = runs[(i + 1) % len(runs)][0] + (n if i == len(runs) - 1 else 0)
        gap = nxt - (b - 1)  # frames from the last known frame to the next known one
        if gap <= 1:
            continue
        span = max(1, min(fade, gap))
        last, first = (b - 1) % n, nxt % n
        slope_out = values[last] - values[(last - 1) % n] if known[(last - 1) % n] else 0.0 * values[last]
        slope_in = values[(first + 1) % n] - values[first] if known[(first + 1) % n] else 0.0 * values[first]
        for s in range(1, gap):
            f = (b - 1 + s) % n
            out[f] = (values[last] + slope_out * s) * _smooth_fade(s / span) + (values[first] - slope_in * (gap - s)) * _smooth_fade(
                (gap - s) / span
            )
    return out


def _unwrapped(positions: Array, frames: Ints, travel: Array) -> Array:
    n = positions.shape[0] - 1
    return positions[frames % n] + (frames // n)[:, None] * travel


@dataclass(frozen=True)
class Cleaning:
    clip: Clip
    contacts: Bool  # (F, 2, 2) as cleaned (each contact a single interval per stance)
    slides_mm: list[tuple[int, float, float]]  # per stance: (leg, ankle slide, toe slide) before cleaning


@dataclass(frozen=True)
class _Pin:
    """One stance's pinned frames (unwrapped) and targets: ankle over ``ankle``, toe over ``toe``."""

    ankle: Ints
    toe: Ints
    ankle_target: Array
    toe_target: Array


@dataclass(frozen=True)
class _LegFrame:
    """What one leg's cleaning reads from the clip: world poses over the period and bone offsets."""

    ankle_p: Array  # (n + 1, 3)
    ankle_q: Array  # (n, 4)
    toe_p: Array  # (n + 1, 3)
    hip_p: Array  # (n, 3)
    toe_offset: Array
    reach: float  # thigh + shin length
    travel: Array


def _unit(v: Array) -> Array:
    return v / max(float(np.linalg.norm(v)), 1e-12)


def _within_reach(point: Array, centers: Array, radius: float) -> Array:
    """``point`` moved (by cyclic projection) into every ball of ``radius`` about ``centers``, when it can be."""
    for _ in range(200):
        d = point - centers
        dist = np.linalg.norm(d, axis=-1)
        worst = int(np.argmax(dist - radius))
        if dist[worst] <= radius:
            break
        point = centers[worst] + d[worst] / dist[worst] * radius
    return point


def _pins(planted: Bool, ref_ankle: Array, ref_toe: Array, ref_travel: Array, leg: _LegFrame | None = None) -> list[_Pin]:
    """One pin per stance at the mean planted positions of ``ref_*`` (n + 1, 3); with ``leg``, moved
    where that leg reaches on every pinned frame when possible, the toe one foot bone from the ankle."""
    n = len(planted)
    pins = []
    for a, b in cyclic_runs(np.any(planted, axis=-1)):
        frames = np.arange(a, b, dtype=np.int64)
        ankle = _hull(frames, planted[frames % n, 0])
        toe = _hull(frames, planted[frames % n, 1])
        # The ankle is stillest while the whole foot is flat: pin it where it is then.
        flat = np.intersect1d(ankle, toe)
        pa = _unwrapped(ref_ankle, flat if len(flat) else ankle, ref_travel).mean(axis=0) if len(ankle) else np.zeros(3)
        pt = _unwrapped(ref_toe, toe, ref_travel).mean(axis=0) if len(toe) else np.zeros(3)
        if leg is not None:
            # The toe is the foot's last pivot, when the leg is most stretched: pin it first, where
            # the leg reaches it while only the toe is down, then the ankle one foot bone from it.
            slack = leg.reach * (1.0 - 1e-4)
            hips = _unwrapped(np.concatenate([leg.hip_p, leg.hip_p[:1] + leg.travel]), frames, leg.travel)
            only_toe = np.isin(frames, toe) & ~np.isin(frames, ankle)
            if only_toe.any():
                feet = quat.rotate(leg.ankle_q[frames[only_toe] % n], leg.toe_offset)
                pt = _within_reach(pt, hips[only_toe] + feet, slack)
            if len(ankle) and len(toe):
                pa = pt + _unit(pa - pt) * float(np.linalg.norm(leg.toe_offset))
            if len(ankle):
                pa = _within_reach(pa, hips[np.isin(frames, ankle)], slack)
                if len(toe):
                    pt = pa + _unit(pt - pa) * float(np.linalg.norm(leg.toe_offset))
        pins.append(_Pin(ankle, toe, pa, pt))
    return pins


def _corrections(leg: _LegFrame, pins: list[_Pin], fade: int) -> tuple[Array, Array]:
    """Per-frame ankle position (n, 3) and rotation-vector (n, 3) corrections for one leg's pins."""
    n = len(leg.ankle_q)
    # Rotation: turn the foot so the toe lands on its pin during foot-flat, hold that turn while
    # only the toe is down, fade it elsewhere.
    dr = np.zeros((n, 3))
    dr_known = np.zeros(n, dtype=bool)
    for pin in pins:
        both = np.intersect1d(pin.ankle, pin.toe)
        for f in pin.toe if len(both) else ():
            g = both[np.argmin(np.abs(both - f))] % n
            dr[f % n] = quat.to_rotvec(quat.between(quat.rotate(leg.ankle_q[g], leg.toe_offset), pin.toe_target - pin.ankle_target))
            dr_known[f % n] = True
    dr = fill_periodic(dr_known, dr, fade)
    # Position: the ankle on its pin; during heel-off wherever keeps the toe on its pin.
    dp = np.zeros((n, 3))
    dp_known = np.zeros(n, dtype=bool)
    for pin in pins:
        for f in pin.ankle:
            dp[f % n] = pin.ankle_target - _unwrapped(leg.ankle_p, np.array([f]), leg.travel)[0]
            dp_known[f % n] = True
        for f in np.setdiff1d(pin.toe, pin.ankle):
            q = quat.mul(quat.from_rotvec(dr[f % n]), leg.ankle_q[f % n])
            dp[f % n] = pin.toe_target - quat.rotate(q, leg.toe_offset) - _unwrapped(leg.ankle_p, np.array([f]), leg.travel)[0]
            dp_known[f % n] = True
    return fill_periodic(dp_known, dp, fade), dr


def _release(mask: Bool, pins: list[_Pin], far: Bool) -> None:
    """Unpin frames the leg cannot reach, keeping each contact one interval: a far frame with the
    ankle pinned lets the heel go; a far frame with only the toe pinned ends the toe contact there
    (or starts it after, for a toe that lands before the heel)."""
    n = len(mask)
    for pin in pins:
        ankle = set((pin.ankle % n).tolist())
        for f in pin.toe if len(pin.toe) else pin.ankle:
            i = int(f % n)
            if not far[i]:
                continue
            if i in ankle:
                mask[i, 0] = False
            elif len(pin.ankle) and f > pin.ankle[-1]:
                mask[pin.toe[pin.toe >= f] % n, 1] = False
                break
            elif len(pin.ankle):
                mask[pin.toe[pin.toe <= f] % n, 1] = False
            else:
                mask[i, 1] = False
        for f in pin.ankle:
            if far[f % n]:
                mask[f % n, 0] = False


def clean_contacts(clip: Clip, legs: NDArray[np.int64], planted: Bool, reference: Clip | None = None) -> Cleaning:
    """Pin planted ankles and toes exactly (see the module docstring). planted: (F, 2, 2).

    reference: where the pins come from (default ``clip``): the window before loop closure, whose
    feet agree with its own hips, so pinning them asks less of the legs' reach.

    A pinned frame whose ankle target the leg cannot reach (a nearly straight knee at heel strike
    or toe-off, pulled further by the pin) is not pinned: it is dropped from the contact and the
    pins are recomputed, so a contact is always exact.
    """
    n = clip.num_frames - 1
    skel = clip.skeleton
    world_rot, world_pos = clip.world()
    trans = clip.local_translations()
    # Every joint below the pelvis (a thigh, say) advances by the cycle's travel.
    travel = world_pos[n, legs[0, 0]] - world_pos[0, legs[0, 0]]
    ref_pos = (reference or clip).world()[1]
    ref_travel = ref_pos[n, legs[0, 0]] - ref_pos[0, legs[0, 0]]
    rot = np.array(clip.rotations)
    contacts = np.zeros((n + 1, 2, 2), dtype=bool)
    fade = max(2, round(FADE_S * clip.fps))
    slides: list[tuple[int, float, float]] = []
    for k in range(2):
        thigh, knee, ankle, toe = (int(j) for j in legs[k])
        leg = _LegFrame(
            world_pos[:, ankle],
            world_rot[:n, ankle],
            world_pos[:, toe],
            world_pos[:n, thigh],
            trans[0, toe],
            float(np.linalg.norm(trans[0, knee]) + np.linalg.norm(trans[0, ankle])),
            travel,
        )
        mask = np.array(planted[:n, k])
        for _ in range(n):
            pins = _pins(mask, ref_pos[:, ankle], ref_pos[:, toe], ref_travel, leg)
            dp, dr = _corrections(leg, pins, fade)
            pinned = np.zeros(n, dtype=bool)
            for pin in pins:
                pinned[np.union1d(pin.ankle, pin.toe) % n] = True
            far = pinned & (np.linalg.norm(leg.ankle_p[:n] + dp - leg.hip_p, axis=-1) > leg.reach * (1.0 - 1e-6))
            if not far.any():
                break
            _release(mask, pins, far)
        for pin in pins:
            contacts[pin.ankle % n, k, 0] = True
            contacts[pin.toe % n, k, 1] = True
            slides.append((k, _extent_mm(_unwrapped(leg.ankle_p, pin.ankle, travel)), _extent_mm(_unwrapped(leg.toe_p, pin.toe, travel))))
        idx = np.flatnonzero((np.abs(dp).max(axis=1) > 0.0) | (np.abs(dr).max(axis=1) > 0.0))
        if not len(idx):
            continue
        target_q = quat.mul(quat.from_rotvec(dr[idx]), leg.ankle_q[idx])
        swivel = swivel_angle(leg.hip_p[idx], world_pos[idx, knee], leg.ankle_p[idx], FORWARD)
        thigh_w, knee_w = two_bone_ik(
            leg.hip_p[idx],
            leg.ankle_p[idx] + dp[idx],
            swivel,
            FORWARD,
            world_rot[idx, thigh],
            world_rot[idx, knee],
            trans[0, knee],
            trans[0, ankle],
        )
        parent = int(skel.parents[thigh])
        parent_w = world_rot[idx, parent] if parent >= 0 else quat.identity((len(idx),))
        rot[idx, thigh] = quat.mul(quat.inv(parent_w), thigh_w)
        rot[idx, knee] = quat.mul(quat.inv(thigh_w), knee_w)
        rot[idx, ankle] = quat.mul(quat.inv(knee_w), target_q)
    rot[n] = rot[0]
    contacts[n] = contacts[0]
    return Cleaning(with_channels(clip, rot, trans), contacts, slides)


def stance_slides(clip: Clip, legs: NDArray[np.int64], planted: Bool) -> list[tuple[int, float, float]]:
    """Per stance ``(leg, ankle mm, toe mm)``: how far each planted joint slides in ``clip``."""
    n = clip.num_frames - 1
    pos = clip.world()[1]
    travel = pos[n, legs[0, 0]] - pos[0, legs[0, 0]]
    out = []
    for k in range(2):
        for pin in _pins(planted[:n, k], pos[:, legs[k, ANKLE]], pos[:, legs[k, TOE]], travel):
            out.append(
                (
                    k,
                    _extent_mm(_unwrapped(pos[:, legs[k, ANKLE]], pin.ankle, travel)),
                    _extent_mm(_unwrapped(pos[:, legs[k, TOE]], pin.toe, travel)),
                )
            )
    return out


def _hull(frames: Ints, mask: Bool) -> Ints:
    """The frames from the first to the last True of ``mask`` (one interval per stance)."""
    on = np.flatnonzero(mask)
    return frames[on[0] : on[-1] + 1] if len(on) else frames[:0]


def _extent_mm(p: Array) -> float:
    """Largest distance between two of the positions (how far a planted joint slid)."""
    if len(p) < 2:
        return 0.0
    return float(np.max(np.linalg.norm(p[:, None] - p[None], axis=-1)) * 1000.0)


@dataclass(frozen=True)
class Events:
    events: Array  # (2, 4)
    extremes: Array  # (2, 2)


def gait_events(clip: Clip, pelvis: int, legs: NDArray[np.int64], mid: float, toe_offs: tuple[float, float]) -> Events:
    """Events of the two steps from the (sub-)frames of leg 1's IC and the two toe-offs; FA where
    the ankles pass, the pelvis extremes from its height."""
    fps = clip.fps
    n = clip.num_frames - 1
    pos = clip.world()[1]
    ic = [0.0, mid, float(n)]
    events = np.zeros((2, 4))
    extremes = np.zeros((2, 2))
    for k in range(2):
        support, swing = legs[k, ANKLE], legs[1 - k, ANKLE]
        lo, ot, hi = ic[k], toe_offs[k], ic[k + 1]
        gap = pos[:, swing, 2] - pos[:, support, 2]
        fa = 0.5 * (ot + hi)
        for f in range(int(np.floor(ot)), int(np.ceil(hi))):
            if gap[f] < 0.0 <= gap[f + 1] and f + 1 > ot:
                fa = f + gap[f] / (gap[f] - gap[f + 1])
                break
        events[k] = np.array([lo, ot, min(max(fa, ot + 0.25), hi - 0.25), hi]) / fps
        first, last = int(np.floor(lo)) + 1, int(np.ceil(hi))
        height = pos[first:last, pelvis, 1]
        extremes[k] = [(first + _peak(-height)) / fps, (first + _peak(height)) / fps]
    return Events(events, extremes)


def _peak(values: Array) -> float:
    """Sub-frame index of the maximum of ``values`` (parabolic fit through its neighbours)."""
    i = int(np.argmax(values))
    if 0 < i < len(values) - 1:
        a, b, c = values[i - 1], values[i], values[i + 1]
        denom = a - 2.0 * b + c
        if denom < 0.0:
            return i + 0.5 * (a - c) / denom
    return float(i)


def build(clip: Clip, pelvis: int, legs: NDArray[np.int64], contacts: Bool, events: Events, virtual: Ints | None = None) -> CanonicalClip:
    return CanonicalClip(
        clip=clip,
        pelvis=pelvis,
        legs=legs,
        events=events.events,
        pelvis_extremes=events.extremes,
        contacts=contacts,
        virtual=np.zeros((0, 2), dtype=np.int64) if virtual is None else virtual,
    )
