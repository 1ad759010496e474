"""From a two-step window to a :class:`CanonicalClip`: rigid legs, loop closure, clean contacts.

The window's frames ``0..N`` hold two steps; frame ``N`` is the next initial contact of leg 0, so
the clip is periodic with period ``N`` frames and a travel ``D`` along +Z: position(f + N) =
position(f) + D. Everything below works on that periodic timeline, so a stance that runs across
the seam (leg 1's, which starts mid-clip and ends after the next IC) is handled like any other.

- Loop closure: a cross-fade across the seam between the two cycles the take holds there. Near
  the seam each channel is a blend of the window's own frames and the frames one period away
  (the take just after the window's end, or just before its start, less the travel), weighed
  by a smoothstep that gives half of each at the seam itself. The seam is then as smooth as the
  take, and every frame further than SEAM_BLEND_S from it is the take's own: closing the loop
  never reaches into the middle of a step (a correction spread over the whole clip bent one
  leg's swing by tens of degrees where the foot's velocity at heel strike differs by a little
  from one step to the next). Leg 1 stands across the seam: where the take's cycles place that
  foot so far apart that the cross-fade turns it on the floor beyond what the cleaning holds
  (CMU 131: 68 mm and 31 degrees apart, its toe swept 50 mm sideways), the leg keeps the stance
  the take carries across the window's end and changes placement in its swing instead
  (close_window picks whichever leaves the feet stiller on the floor).
- Contact cleaning: each contact is first trimmed to the frames in which its joint is down (within
  REST_BAND of the height at which it stands): a toe peeling off the floor is lifting, and holding
  it down dragged the leg back by centimetres. Each planted ankle is then pinned at the middle of
  the positions it takes while the foot is flat, each planted toe at the middle of its own (at
  its lowest while the foot is flat), one foot bone apart, so no frame moves
  along the floor further than half its slide; the ankle rotation turns so the toe lands there
  during foot-flat, and while only the toe is down the foot turns about the pinned toe to keep
  the ankle nearest the take's (at the take's hip-ankle distance, so the knee keeps its bend;
  after heel-off turning there from where the heel's pin held it, C1 over FADE_S), and the
  pinned toe keeps the take's world rotation, lying on the floor as the take's does.
  The corrections fade out C1 outside the contacts, keeping the take's hip-ankle distance there
  (near a straight knee a millimetre of leg length is degrees of knee), and the analytic
  two-bone IK (with the data's own knee swivel) turns them into thigh and knee rotations, so the
  result is exact by construction.
  A pinned leg that comes out longer or shorter than the take's moves the pelvis instead of its
  knee: lowered where a pin is further from the hip than the take's ankle, raised where it is
  nearer (a keyframed foot sinking into the floor mid-stance, CesiumMan's by 6-9 mm, stood on the
  floor), each until the knee is within KNEE_GIVE of the take's. A lowered pelvis bends the other
  knee where its foot keeps its height, so the two knees share the misfit; a raised one carries a
  foot off its pin up with it as its pin's correction fades, the knee keeping the take's bend.
- Off the floor, or on a pin: within its stance, a joint still down by its pin (within
  LIFT_HEIGHT above it and HOLD_REACH beside it: a heel creeping up through heel-off) is held
  on the pin; every other frame in which a foot joint is off its pin is lifted LIFT_HEIGHT
  clear of it (a heel skidding in to land, a toe sweeping round a planted heel), as far as the
  knee allows (LIFT_KNEE), so a foot on the floor is a foot that stands still; a heel the knee
  keeps in the band next to its pin is put over the pin instead (at the hip distance it had), so
  it comes straight down onto it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.canonical import ANKLE, FORWARD, KNEE, LIFT_HEIGHT, TOE, CanonicalClip
from gaitwalk.gaitlib.ik import swivel_angle, two_bone_ik
from gaitwalk.gaitlib.prep.contacts import Stance, intervals, rest_level
from gaitwalk.gaitlib.prep.filters import gaussian_filter1d, maximum_filter1d
from gaitwalk.gaitlib.skeleton import Clip, forward_kinematics

Array = NDArray[np.float64]
Bool = NDArray[np.bool_]
Ints = NDArray[np.int64]

FADE_S = 0.12  # how far outside a contact its correction fades out
SEAM_BLEND_S = 0.15  # how far to each side of the loop seam its cross-fade reaches
# How far a cleaned knee may straighten past the take's own flexion on a frame (radians) before the
# pelvis is lowered instead, and over how long (s) about the frames that need it that is spread.
KNEE_GIVE = np.radians(1.0)
# A knee bent less than this is "nearly straight" for the cleaning (radians).
STRAIGHT_KNEE = np.radians(15.0)
DROP_SPREAD_S = 0.05
# A planted joint is pinned only while it is within this of the height at which it stands (m): a
# toe that has begun to peel off the floor is lifting, and holding it down dragged the whole leg.
REST_BAND = 0.003
# A foot joint that is not pinned and moves over the floor further than this (m) from where it
# stands is kept LIFT_HEIGHT above it (canonical.py).
HOLD_RADIUS = 0.0005
# Within its stance, a joint still below LIFT_HEIGHT and within this (m) of its pin (a heel
# creeping up through heel-off, a toe settling) is held on the pin instead: lifted, it would hover
# a few millimetres up, nearly still, and a foot that hovers is not one that stands.
HOLD_REACH = 0.005
# The most a lift may bend the knee (radians): the take's knee is kept before the floor's band.
LIFT_KNEE = np.radians(1.75)
# Bisections of a heel's lift about its toe to the most that keeps the knee (0.1 mm / 2^20).
PITCH_BISECTIONS = 20
# The least (m) a foot joint lifted off its pin rises over it even where that bends the knee more
# than LIFT_KNEE (a heel turned up about its pinned toe, a toe lifting off after its heel): clear of
# the 3 mm band in which it counts as planted (LIFT_HEIGHT's), for a joint that hovers in it slides.
BAND_CLEAR = 0.0035


def resample(clip: Clip, start: float, end: float, frames: int, before: int = 0, after: int = 0) -> Clip:
    """``frames + 1`` evenly spaced frames from (sub-)frame ``start`` to ``end`` inclusive, with
    ``before`` more of the same spacing before them and ``after`` after: local rotations slerped and translations
    interpolated between the frames around each time (times outside the take hold its first or
    last frame). The result's frame rate makes its duration the span's, so events keep their times."""
    step = (end - start) / frames
    t = start + step * np.arange(-before, frames + after + 1)
    i = np.clip(np.floor(t).astype(np.int64), 0, clip.num_frames - 2)
    u = np.clip(t - i, 0.0, 1.0)
    rot = quat.unroll(np.array(clip.rotations), axis=0)
    trans = clip.local_translations()
    rotations = quat.slerp(rot[i], rot[i + 1], u[:, None])
    translations = (1.0 - u)[:, None, None] * trans[i] + u[:, None, None] * trans[i + 1]
    fps = clip.fps * frames / (end - start)
    jt = translations if clip.joint_translations is not None or int(np.sum(clip.skeleton.parents < 0)) > 1 else None
    return Clip(clip.skeleton, fps, quat.normalize(rotations), translations[:, 0], jt)


def seam_margins(num_frames: int, start: float, end: float, frames: int) -> tuple[int, int]:
    """How many frames of the window's spacing (``resample``) the take holds before ``start`` and
    after ``end``, up to just under half the window: what the loop closure can cross-fade with (a
    leg's cross-fade reaches through its swing, see :func:`seam_blend`)."""
    step = (end - start) / frames
    wanted = max(1, (frames - 1) // 2)
    before = int(np.floor(start / step + 1e-9))
    after = int(np.floor((num_frames - 1 - end) / step + 1e-9))
    return min(wanted, before), min(wanted, after)


def window_contacts(stances: tuple[Stance, Stance], start: float, end: float, frames: int, carried: Array | None = None) -> Bool:
    """(frames + 1, 2, 2) planted masks of leg 0's and leg 1's stances on the periodic timeline of
    ``resample(clip, start, end, frames)``: a stance across the seam is planted on both sides.
    ``carried`` (frames + 1,): the frames of the take after the window that leg 1's stance plays
    on each frame after the seam (see :meth:`SeamBlend.carried`; default the frames themselves)."""
    t = np.linspace(start, end, frames + 1)
    period = end - start
    after = t if carried is None else start + np.asarray(carried) * period / frames
    out = np.zeros((frames + 1, 2, 2), dtype=bool)
    for k, stance in enumerate(stances):
        out[:, k] = stance.planted(t) | stance.planted((after if k == 1 else t) + period) | stance.planted(t - period)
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


@dataclass(frozen=True)
class Closure:
    clip: Clip
    position_mm: float  # largest joint position residual at the seam before closing
    rotation_deg: float  # largest local rotation residual at the seam before closing


@dataclass(frozen=True)
class SeamBlend:
    """Where the loop closure cross-fades each joint (J,): seam offsets (frames of the window's
    spacing, negative before the seam) from which the end cycle's weight falls from 1 (``lo``)
    until it reaches 0 (``hi``). ``chains``: both legs' thigh, knee and ankle. ``stance``: leg 1's
    joints (its thigh and below) when it keeps the stance the take carries across the window's end
    (see :func:`seam_blend`), cross-fading in its swing, else None; ``lift``, the window's own
    toe-off of leg 1 after the seam, ``lead`` how much later that is than the carried stance's."""

    lo: Array
    hi: Array
    chains: tuple[tuple[int, int, int], tuple[int, int, int]]
    stance: Ints | None = None
    lift: float = 0.0
    lead: float = 0.0

    def end_weights(self, s: Ints) -> Array:
        """(len(s), J) the end cycle's weight at seam offsets ``s``: 1 up to ``lo``, falling C1 to 0
        at ``hi``."""
        return _smooth_fade((s[:, None] - self.lo) / np.maximum(self.hi - self.lo, 1.0))

    def carried(self, s: ArrayLike) -> Array:
        """The end cycle's (sub-)frame offsets that leg 1 plays at seam offsets ``s``: after the seam
        its carried stance retimed C1 to lift off at ``lift``, then the take's pace (a smoothstep's
        slope reaches 1.5, so a lead of more than two thirds of the lift is cut to that)."""
        s = np.asarray(s, dtype=np.float64)
        if self.stance is None:
            return s
        lead = max(-self.lead, -self.lift / 1.5 + 1e-3)
        u = np.clip(s / max(self.lift, 1e-9), 0.0, 1.0)
        return s + lead * (3.0 * u * u - 2.0 * u**3) * (s >= 0.0)


def seam_blend(
    parents: NDArray[np.int64],
    legs: NDArray[np.int64],
    fps: float,
    before: int,
    after: int,
    swing: tuple[float, float] | None = None,
    carried_lift: float = 0.0,
) -> SeamBlend:
    """Where :func:`close_loop` cross-fades each joint of a window with ``before``/``after`` frames
    of the take around it (at ``fps``, the window's spacing): across the seam, SEAM_BLEND_S to
    each side. With ``swing`` (leg 1's own lift-off and landing frames after the seam), leg 1,
    which stands across the seam, keeps the stance the take carries across the window's end
    (lifting off at ``carried_lift`` there, retimed to the window's own) and changes to its own
    cycle in that swing: cross-faded at the seam, a planted foot turns from one cycle's placement
    to the other's on the floor (CMU 131's toe swept 50 mm sideways). A swing the take's margin
    does not reach keeps the cross-fade at the seam."""
    wanted = max(1, round(SEAM_BLEND_S * fps))
    lo = np.full(len(parents), float(-min(before, wanted)))
    hi = np.full(len(parents), float(min(after, wanted)))
    chains = ((int(legs[0, 0]), int(legs[0, 1]), int(legs[0, 2])), (int(legs[1, 0]), int(legs[1, 1]), int(legs[1, 2])))
    if swing is None:
        return SeamBlend(lo, hi, chains)
    start, end = float(np.ceil(swing[0] - 1e-6)), min(float(np.floor(swing[1] + 1e-6)), after - 1.0)
    if end - start < 2.0 or end < hi[0]:
        return SeamBlend(lo, hi, chains)
    joints = _below(parents, int(legs[1, 0]))
    lo[joints], hi[joints] = start, end
    return SeamBlend(lo, hi, chains, joints, float(swing[0]), float(swing[0] - carried_lift))


@dataclass(frozen=True)
class _SeamLeg:
    """One leg in :func:`_keep_stance` at its seam offsets: its ``chain`` (thigh, knee, ankle), its
    ankle ``target`` and ``target_rot`` (world), knee ``swivel``, the world rotations its bones
    twist as (``refs``), its hip-ankle ``distance`` and how much it stands (``held``, 0 to 1)."""

    chain: tuple[int, int, int]
    target: Array
    target_rot: Array
    swivel: Array
    refs: Array
    distance: Array
    held: Array


# A window keeps leg 1's stance across the seam only where that leaves its feet moving on the floor
# this much less (mm) than the cross-fade at the seam does.
FLOOR_DRIFT_GAIN_MM = 1.0
# The least knee flexion the pelvis correction weighs a leg by (radians): a straight knee's
# degrees per millimetre are unbounded. The damping (per square degree of knee per metre) makes
# the correction the least movement that meets the standing legs.
SEAM_KNEE_FLOOR = np.radians(3.0)
SEAM_SHIFT_DAMPING = 1.0


def _standing_shift(hips: list[Array], legs: list[_SeamLeg], trans: Array) -> Array:
    """(S, 3) how far to move the pelvis (m) so the standing legs' hips (S, 3) are their cycles'
    hip-ankle distance from their ankle targets: least squares in knee degrees (linearised), the
    least movement that does it."""
    normal = np.zeros((len(hips[0]), 3, 3)) + SEAM_SHIFT_DAMPING * np.eye(3)
    rhs = np.zeros((len(hips[0]), 3))
    for hip, leg in zip(hips, legs, strict=True):
        a, b = (float(np.linalg.norm(trans[0, j])) for j in leg.chain[1:])
        reach = hip - leg.target
        length = np.maximum(np.linalg.norm(reach, axis=-1), 1e-9)
        bend = _flexion(leg.distance, a, b)
        per_metre = leg.distance / (a * b * np.sin(np.maximum(bend, SEAM_KNEE_FLOOR)))
        weight = leg.held * per_metre**2
        along = reach / length[:, None]
        normal += weight[:, None, None] * along[:, :, None] * along[:, None, :]
        rhs -= (weight * (length - leg.distance))[:, None] * along
    return np.asarray(np.linalg.solve(normal, rhs[..., None])[..., 0], dtype=np.float64)


def _sampled(values: Array, frames: Array) -> Array:
    """``values`` (F, ...) at fractional ``frames`` (T,), linearly between the frames around each."""
    i = np.clip(np.floor(frames).astype(np.int64), 0, len(values) - 2)
    u = (frames - i).reshape((-1,) + (1,) * (values.ndim - 1))
    return (1.0 - u) * values[i] + u * values[i + 1]


def _sampled_rotations(q: Array, frames: Array) -> Array:
    """Rotations ``q`` (F, J, 4) at fractional ``frames`` (T,), slerped between the frames around each."""
    i = np.clip(np.floor(frames).astype(np.int64), 0, len(q) - 2)
    return quat.slerp(q[i], q[i + 1], np.broadcast_to((frames - i)[:, None], q[i].shape[:-1]))


def _below(parents: NDArray[np.int64], joint: int) -> Ints:
    """``joint`` and every joint below it (parents come before their children)."""
    inside = np.zeros(len(parents), dtype=bool)
    inside[joint] = True
    for j in range(joint + 1, len(parents)):
        inside[j] = parents[j] >= 0 and inside[parents[j]]
    return np.flatnonzero(inside)


def close_loop(clip: Clip, pelvis: int, before: int, after: int, blend: SeamBlend) -> Closure:
    """The window of ``clip`` (its frames ``before .. len - 1 - after``; the rest are the take
    around it, see ``resample``) closed into a loop: its last frame the first one advanced along
    +Z, by a cross-fade across the seam (module docstring) where ``blend`` puts it."""
    skel = clip.skeleton
    n = clip.num_frames - 1 - before - after
    first, last = before, before + n
    rot = quat.unroll(np.array(clip.rotations), axis=0)
    trans = clip.local_translations()
    world_rot, world_pos = clip.world()
    travel = float(world_pos[last, pelvis, 2] - world_pos[first, pelvis, 2])
    # Joints on the pelvis's path to the root keep the forward part of their translation change.
    expected = np.zeros_like(trans[0])
    for j in _path_to_root(skel.parents, pelvis):
        p = int(skel.parents[j])
        forward = FORWARD if p < 0 else quat.rotate(quat.inv(world_rot[first, p]), FORWARD)
        expected[j] = (trans[last, j] - trans[first, j]) @ forward * forward
    residual_r = quat.to_rotvec(quat.mul(rot[last], quat.inv(rot[first])))
    out_rot = rot[first : last + 1].copy()
    out_trans = trans[first : last + 1].copy()
    # Seam offsets s = -before .. after: the window's own frame (first + s, or last + s before the
    # seam) blended with the one a period away, the end cycle's weight 1 before a joint's
    # cross-fade and 0 after it.
    s = np.arange(-before, after + 1)
    weight = blend.end_weights(s)
    end_cycle_rot, start_cycle_rot = rot[last + s], rot[first + s]
    end_cycle_trans, start_cycle_trans = trans[last + s] - expected, trans[first + s]
    blend_rot = quat.slerp(start_cycle_rot, end_cycle_rot, weight)
    blend_trans = weight[..., None] * end_cycle_trans + (1.0 - weight[..., None]) * start_cycle_trans
    if blend.stance is not None:
        _keep_stance(blend, clip, (rot, trans, world_rot, world_pos), s, (first, last, pelvis), weight, expected, blend_rot, blend_trans)
    ahead = s >= 0
    out_rot[s[ahead]] = blend_rot[ahead]
    out_trans[s[ahead]] = blend_trans[ahead]
    out_rot[n + s[~ahead]] = blend_rot[~ahead]
    out_trans[n + s[~ahead]] = blend_trans[~ahead] + expected
    # Exactly equal at the seam, not merely to rounding.
    out_rot[n] = out_rot[0]
    out_trans[n] = out_trans[0] + expected
    # Joints above the pelvis (a static helper root) do not travel: the seam is judged below it.
    below = [j for j in range(skel.num_joints) if pelvis in _path_to_root(skel.parents, j)]
    gap = world_pos[last, below] - world_pos[first, below] - np.array([0.0, 0.0, travel])
    return Closure(
        with_channels(clip, out_rot, out_trans),
        float(np.max(np.linalg.norm(gap, axis=-1)) * 1000.0),
        float(np.degrees(np.max(np.linalg.norm(residual_r, axis=-1)))),
    )


def _keep_stance(
    blend: SeamBlend,
    clip: Clip,
    channels: tuple[Array, Array, Array, Array],
    s: Ints,
    frames: tuple[int, int, int],
    weight: Array,
    expected: Array,
    blend_rot: Array,
    blend_trans: Array,
) -> None:
    """Leg 1's part of :func:`close_loop`, into the cross-faded ``blend_rot`` and ``blend_trans`` at
    seam offsets ``s``, from ``clip``'s ``channels`` (its unrolled local rotations, local
    translations, world rotations and positions) and ``frames`` (the window's first and last frame,
    the pelvis). Up to its swing the leg plays the end cycle's stance carried across the
    seam (retimed: :meth:`SeamBlend.carried`), its foot where that stance holds it in the world. In
    its swing the foot follows its own cycle's, moved by how far the carried foot was from its own
    at the lift by the carried one's share, the height part of that gone sooner (a swing lifted
    5 mm less). Cross-faded with the take's next swing instead, CMU 131's lifted 3 cm less (its next
    step is a stopping one); its rotations warped instead, a toe-off's knee bend went into the swing
    (15 degrees). Leg 0 keeps its foot and knee as the cross-fade has them. A foot held in the world
    under the cross-faded pelvis is nearer or further than its cycle has it, and near a straight
    knee a millimetre is degrees of knee (sad's heel strike bent 7 degrees): the pelvis moves the
    least that keeps both legs' cycle hip-ankle distances (:func:`_standing_shift`), and where it
    swings with its knee nearly straight the foot keeps that distance and only swings. Thigh and
    knee by the two-bone IK, the knee's swivel warped like the foot; the joints below the ankle
    keep their rotations, warped alike."""
    assert blend.stance is not None
    skel = clip.skeleton
    rot, trans, world_rot, world_pos = channels
    first, last, pelvis = frames
    travel = np.array([0.0, 0.0, float(world_pos[last, pelvis, 2] - world_pos[first, pelvis, 2])])
    place = np.where(s >= 0, 0.0, 1.0)[:, None, None] * expected
    fk_rot, fk_pos = forward_kinematics(skel.parents, blend_rot, blend_trans + place)
    (thigh0, knee0, ankle0), (thigh, knee, ankle) = blend.chains
    lo, hi = float(blend.lo[thigh]), float(blend.hi[thigh])
    w = np.where((s >= lo) & (s <= hi), weight[:, thigh], 0.0)
    cycle = np.where(s < lo, last + blend.carried(s), first + s)
    mine, anchor = float(first + lo), float(last + blend.carried(np.array([lo]))[0])
    own_pos = _sampled(world_pos, cycle) - np.where(cycle >= last, 1.0, 0.0)[:, None, None] * travel
    own_rot = _sampled_rotations(world_rot, cycle)
    (mine_pos, mine_rot), (other_pos, other_rot) = (
        (_sampled(world_pos, np.array([f]))[0], _sampled_rotations(world_rot, np.array([f]))[0]) for f in (mine, anchor)
    )
    step = other_pos[ankle] - travel - mine_pos[ankle]
    turn = quat.mul(other_rot[ankle], quat.inv(mine_rot[ankle]))
    at_other, at_mine = (swivel_angle(p[thigh], p[knee], p[ankle], FORWARD) for p in (other_pos, mine_pos))
    reach_step = np.linalg.norm(other_pos[thigh] - other_pos[ankle]) - np.linalg.norm(mine_pos[thigh] - mine_pos[ankle])
    swinging = _SeamLeg(
        (thigh, knee, ankle), own_pos[:, ankle] + np.stack((w, w**3, w), axis=1) * step,
        quat.mul(quat.slerp(quat.identity(), turn, w), own_rot[:, ankle]),
        swivel_angle(own_pos[:, thigh], own_pos[:, knee], own_pos[:, ankle], FORWARD) + w * np.angle(np.exp(1j * (at_other - at_mine))),
        own_rot, np.linalg.norm(own_pos[:, thigh] - own_pos[:, ankle], axis=-1) + w * reach_step,
        np.where((s >= lo) & (s <= hi), weight[:, thigh] ** 3, 1.0),
    )  # fmt: skip
    hip0, foot0 = fk_pos[:, thigh0], fk_pos[:, ankle0]
    crossed = _SeamLeg(
        (thigh0, knee0, ankle0), foot0, fk_rot[:, ankle0], swivel_angle(hip0, fk_pos[:, knee0], foot0, FORWARD), fk_rot,
        np.linalg.norm(hip0 - foot0, axis=-1), np.ones(len(s)),
    )  # fmt: skip
    up = _standing_shift([fk_pos[:, thigh0], fk_pos[:, thigh]], [crossed, swinging], trans)
    parent = int(skel.parents[pelvis])
    blend_trans[:, pelvis] += up if parent < 0 else quat.rotate(quat.inv(fk_rot[:, parent]), up)
    for leg in (crossed, swinging):
        hip_j, knee_j, ankle_j = leg.chain
        hip = fk_pos[:, hip_j] + up
        reach = leg.target - hip
        kept = hip + reach * (leg.distance / np.maximum(np.linalg.norm(reach, axis=-1), 1e-9))[:, None]
        bones = (float(np.linalg.norm(trans[0, knee_j])), float(np.linalg.norm(trans[0, ankle_j])))
        straight = _nearly_straight(_flexion(leg.distance, *bones))
        target = leg.target + ((1.0 - leg.held) * straight)[:, None] * (kept - leg.target)
        thigh_w, knee_w = two_bone_ik(
            hip, target, leg.swivel, FORWARD, leg.refs[:, hip_j], leg.refs[:, knee_j], trans[0, knee_j], trans[0, ankle_j]
        )
        above = int(skel.parents[hip_j])
        parent_w = fk_rot[:, above] if above >= 0 else quat.identity((len(s),))
        blend_rot[:, hip_j] = quat.mul(quat.inv(parent_w), thigh_w)
        blend_rot[:, knee_j] = quat.mul(quat.inv(thigh_w), knee_w)
        blend_rot[:, ankle_j] = quat.mul(quat.inv(knee_w), leg.target_rot)
    below = _below(skel.parents, ankle)[1:]
    offset = quat.mul(_sampled_rotations(rot, np.array([anchor]))[0, below], quat.inv(_sampled_rotations(rot, np.array([mine]))[0, below]))
    blend_rot[:, below] = quat.mul(quat.slerp(quat.identity((len(below),)), offset, w[:, None]), _sampled_rotations(rot, cycle)[:, below])


@dataclass(frozen=True)
class Closing:
    """The loop a window closes into (:func:`close_window`): the ``blend`` used, the planted masks
    (frames + 1, 2, 2) of the take's stances on the loop, the ``closure`` and its ``cleaning``,
    leg 1's toe-off after the seam (``lift``, frames) and each closure's floor drift (mm: the
    cross-fade at the seam's, then keeping leg 1's stance's where that was tried; see
    :func:`floor_drift_mm`)."""

    blend: SeamBlend
    planted: Bool
    closure: Closure
    cleaning: Cleaning
    lift: float
    floor_drift_mm: tuple[float, ...]


def close_window(
    around: Clip,
    pelvis: int,
    legs: NDArray[np.int64],
    stances: tuple[Stance, Stance],
    span: tuple[float, float],
    margins: tuple[int, int],
    mid: float,
    own_lift: float,
) -> Closing:
    """The window of ``around`` (``resample``'s, with ``margins``) closed and cleaned, the take's
    ``stances`` of leg 0 and leg 1 (whose ICs at ``span`` and ``mid`` bound the two steps) planted on
    it: cross-faded at the seam, or, where that leaves a foot moving on the floor more than
    FLOOR_DRIFT_GAIN_MM beyond what keeping leg 1's stance across the seam does (its cycles place
    that foot apart; see :func:`seam_blend`), with leg 1's stance kept (lifting at ``own_lift``, the
    window's own toe-off)."""
    frames = around.num_frames - 1 - margins[0] - margins[1]
    per_frame = frames / (span[1] - span[0])
    carried_lift = (stances[1].toe_off - span[1]) * per_frame
    parents = around.skeleton.parents
    plain = seam_blend(parents, legs, around.fps, *margins)
    kept = seam_blend(parents, legs, around.fps, *margins, (own_lift, mid), carried_lift)
    options: list[tuple[float, SeamBlend, Bool, Closure, Cleaning, float]] = []
    for blend, lift in ((plain, carried_lift), (kept, own_lift)):
        # Only a cross-fade that leaves a foot moving more than the gain could be bettered.
        if blend is kept and (kept.stance is None or options[0][0] <= FLOOR_DRIFT_GAIN_MM):
            continue
        planted = window_contacts(stances, span[0], span[1], frames, blend.carried(np.arange(frames + 1)))
        closure = close_loop(around, pelvis, *margins, blend)
        cleaning = clean_contacts(closure.clip, legs, planted)
        options.append((floor_drift_mm(cleaning.clip, legs, cleaning.contacts), blend, planted, closure, cleaning, lift))
    drifts = tuple(o[0] for o in options)
    chosen = options[-1] if len(options) > 1 and drifts[1] < drifts[0] - FLOOR_DRIFT_GAIN_MM else options[0]
    return Closing(chosen[1], chosen[2], chosen[3], chosen[4], chosen[5], drifts)


def floor_drift_mm(clip: Clip, legs: NDArray[np.int64], contacts: Bool) -> float:
    """How far a foot joint of a cleaned loop (``contacts`` (F, 2, 2): its pinned frames) moves along
    the floor, at most, over frames in which it and the frames beside it are within REST_BAND of
    the height it is pinned at (where it is never pinned, of the height it has while the rest of
    its foot is) (mm): a foot on the floor that no pin holds (a toe swept round a pinned heel). An
    ankle's height while only its toe is pinned is a rising heel's, not a floor: levelled there,
    a landing heel passing through it read as an 80 mm slide (bandai1 tired's 72.9 mm)."""
    n = clip.num_frames - 1
    pos = clip.world()[1]
    travel = pos[n, legs[0, 0]] - pos[0, legs[0, 0]]
    worst = 0.0
    for k in range(2):
        for column, role in ((0, ANKLE), (1, TOE)):
            joint, pinned, other = int(legs[k, role]), contacts[:n, k, column], contacts[:n, k, 1 - column]
            resting = pinned if pinned.any() else other
            if not resting.any():
                continue
            heights = pos[:n, joint, 1]
            near = np.abs(heights - np.median(heights[resting])) <= REST_BAND
            interior = near & np.roll(near, 1) & np.roll(near, -1)
            for a, b in cyclic_runs(interior):
                worst = max(worst, _extent_mm(_unwrapped(pos[:, joint], np.arange(a, b), travel) * np.array([1.0, 0.0, 1.0])))
    return worst


def seam_shares(frames: int, before: int, after: int, blend: SeamBlend) -> Array:
    """(frames + 1, J) how much of each frame and joint of a window closed by :func:`close_loop`
    is the other cycle's (the take one period away) rather than its own: the correction the
    closure makes, 0 beyond the cross-fade."""
    s = np.arange(-before, after + 1)
    weight = blend.end_weights(s)
    shares = np.zeros((frames + 1, weight.shape[1]))
    ahead = s >= 0
    shares[s[ahead]] = weight[ahead]
    shares[frames + s[~ahead]] = 1.0 - weight[~ahead]
    shares[frames] = 1.0 - weight[before]  # the last frame is the first one's copy: the other cycle's at s = 0
    return shares


def window_of(clip: Clip, before: int, after: int) -> Clip:
    """The window frames of a clip resampled with margins (``resample``)."""
    stop = clip.num_frames - after
    jt = None if clip.joint_translations is None else clip.joint_translations[before:stop]
    return Clip(clip.skeleton, clip.fps, clip.rotations[before:stop], clip.root_translation[before:stop], jt)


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


def _slope_fade(s: float | Array) -> Array:
    """0 at 0 and 1, slope 1 at 0 and 0 at 1: with :func:`_smooth_fade`, the cubic Hermite basis
    that takes a value and a slope to zero, never further from zero than a seventh of the slope
    times the span beyond the value."""
    s = np.clip(s, 0.0, 1.0)
    return s * (1.0 - s) ** 2


def fill_periodic(known: Bool, values: Array, fade: int) -> Array:
    """Values on a periodic timeline: ``values`` where ``known``, in between a cubic from each known
    run's last value and slope to zero within ``fade`` frames (and likewise into the next run), so
    the whole is C1 and a correction does not grow past where it was known (a linear extrapolation
    of a toe pin's last slope dragged the lifting foot back by a centimetre more)."""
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
            leaving, arriving = s / span, (gap - s) / span
            out[f] = (
                values[last] * _smooth_fade(leaving)
                + slope_out * span * _slope_fade(leaving)
                + values[first] * _smooth_fade(arriving)
                - slope_in * span * _slope_fade(arriving)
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


def _pins(
    planted: Bool, ref_ankle: Array, ref_toe: Array, ref_travel: Array, foot: float | None = None, resting: Bool | None = None
) -> list[_Pin]:
    """One pin per stance where ``ref_*`` (n + 1, 3) rest: the ankle at the :func:`_box_middle` of
    its resting positions, the toe at the :func:`_toe_middle` of its own (so no frame is moved along
    the floor further than half its slide), the ankle's taken while the whole foot is flat when it
    is. ``resting`` (n, 2; default ``planted``) picks the frames that place the pins: a heel held
    on its pin as it creeps up through heel-off does not raise the pin. With ``foot`` (the
    ankle-to-toe bone length), a foot planted flat gets pins one bone apart (see :func:`_rigid`):
    the cleaned foot is the same rigid foot."""
    n = len(planted)
    rest = planted if resting is None else resting

    def placing(frames: Ints, joint: int) -> Ints:
        kept = frames[rest[frames % n, joint]]
        return kept if len(kept) else frames

    pins = []
    for a, b in cyclic_runs(np.any(planted, axis=-1)):
        frames = np.arange(a, b, dtype=np.int64)
        ankle = _hull(frames, planted[frames % n, 0])
        toe = _hull(frames, planted[frames % n, 1])
        flat = np.intersect1d(ankle, toe)
        pa = _box_middle(_unwrapped(ref_ankle, placing(flat if len(flat) else ankle, 0), ref_travel)) if len(ankle) else np.zeros(3)
        resting_toe = placing(toe, 1)
        pt = _toe_middle(_unwrapped(ref_toe, resting_toe, ref_travel), np.isin(resting_toe, flat)) if len(toe) else np.zeros(3)
        if foot is not None and len(flat):
            pa, pt = _rigid(pa, pt, foot)
        pins.append(_Pin(ankle, toe, pa, pt))
    return pins


def _rigid(ankle: Array, toe: Array, foot: float) -> tuple[Array, Array]:
    """Pins ``ankle`` and ``toe`` (3,) moved equally along the floor, towards or away from their
    middle, until they are ``foot`` apart: each keeps its height, where the take's foot stands
    (the pins' middles come from different frames, the toe's from a foot still rolling onto it,
    and moving them along their slant lowered the heel and raised the toe)."""
    rise = toe[1] - ankle[1]
    along = np.array([toe[0] - ankle[0], 0.0, toe[2] - ankle[2]])
    if abs(rise) >= foot or not np.any(along):
        middle, half = 0.5 * (ankle + toe), 0.5 * foot * _unit(toe - ankle)
        return middle - half, middle + half
    half = 0.5 * np.sqrt(foot * foot - rise * rise) * _unit(along)
    middle = 0.5 * (ankle + toe) * np.array([1.0, 0.0, 1.0])
    height = np.array([0.0, 1.0, 0.0])
    return middle - half + ankle[1] * height, middle + half + toe[1] * height


def _near_pin(point: Array, target: Array) -> bool:
    """Whether a joint at ``point`` is down by its pin at ``target``: within LIFT_HEIGHT of its
    height and HOLD_REACH of it along the floor."""
    return bool(abs(point[1] - target[1]) < LIFT_HEIGHT and np.hypot(*(point - target)[[0, 2]]) < HOLD_REACH)


def hold_creep(mask: Bool, stance: Bool, positions: tuple[Array, Array], pins: list[_Pin], travel: Array) -> Bool:
    """``mask`` (n, 2: ankle, toe) with each joint's pinned frames grown, inside its stance (any
    joint of the leg planted in ``stance`` (n,)), over the neighbouring frames in which it is
    still within LIFT_HEIGHT above and HOLD_REACH beside its pin (``positions``: ankle and toe,
    (n + 1, 3) each)."""
    n = len(mask)
    out = mask.copy()
    for pin in pins:
        for joint, frames, target in ((0, pin.ankle, pin.ankle_target), (1, pin.toe, pin.toe_target)):
            if not len(frames):
                continue
            for start, step in ((int(frames[-1]) + 1, 1), (int(frames[0]) - 1, -1)):
                f = start
                while stance[f % n] and not out[f % n, joint] and _near_pin(_unwrapped(positions[joint], np.array([f]), travel)[0], target):
                    out[f % n, joint] = True
                    f += step
    return out


def _box_middle(points: Array) -> Array:
    """Where an ankle resting at ``points`` (m, 3) is pinned: the middle of the box they span, so no
    frame moves further than half the slide."""
    return 0.5 * (points.min(axis=0) + points.max(axis=0))


def _toe_height(heights: Array, flat: Bool) -> float:
    """The height a toe resting at ``heights`` (m,) over one contact stands at: where it rests, its
    lowest while the whole foot is flat (``flat`` (m,): the frames in which its heel is down too),
    where the take's toe is when its foot lies on the floor; for a toe whose heel is never down
    with it, the bottom of its contact (:func:`rest_level`). A take that rocks its foot up
    mid-stance has its toes down, their tips on the floor, only for a moment: the bottom of the
    contact stood CMU 131's left toe 0.8 mm above that (77.1 mm, the take's 76.3), so its tip, which
    keeps the take's pitch, never came down to where the take's rests (44.6 mm, the take's 43.8).
    After heel-off a toe may press deeper as it pushes off (a Bandai sad toe by 2.8 mm in its last
    three frames): a dip, not where it rests. A toe whose median lies more than REST_BAND above the
    bottom of its contact is not resting there but sinking through the floor mid-contact
    (CesiumMan's keyframed toe, by 11 mm): it stands at its median, on the floor its heel and knee
    are fitted to. A toe that lands at the bottom of its contact is resting there, and rises after
    as its heel comes down (RobotExpressive's right toe, 7-8 mm): at the median, it stood 3.6 mm
    above where the take's rests, and every walk's swing top 3.7 mm lower above it."""
    bottom, median = rest_level(heights), float(np.median(heights))
    if median - bottom > REST_BAND and heights[0] - bottom > REST_BAND:
        return median
    return float(np.min(heights[flat])) if np.any(flat) else bottom


def _toe_middle(points: Array, flat: Bool) -> Array:
    """Where a toe resting at ``points`` is pinned: along the floor the box's middle, in height
    :func:`_toe_height` (``flat``: the frames in which its heel is down too). The ankle keeps the
    box's middle: at its median, CesiumMan's sliding keyframed heel drifted 1.1 mm through starts
    and stops."""
    middle = _box_middle(points)
    middle[1] = _toe_height(points[:, 1], flat)
    return middle


def settled(planted: Bool, heights: Array, heel_down: Bool | None = None, band: float = REST_BAND) -> Bool:
    """``planted`` (n,) on a periodic timeline, each contact trimmed at both ends to the frames in
    which the joint (heights (n,)) is within ``band`` of the height at which it stands there: an
    ankle's median, a toe's :func:`_toe_height` (``heel_down`` (n,): the frames in which its heel is
    down), where its pin stands it. A joint that has begun to lift is not held down. At that height
    it is held however it moves, a toe creeping forward on the floor included: that is the slide
    cleaning removes. (Trimmed about its median, CMU 131's toe stayed pinned until its take had
    lifted it 4.7 mm above its pin, and the pin's fading correction dipped its tip 1.9 mm below
    the take's at toe-off.)"""
    out = np.zeros_like(planted)
    n = len(planted)
    for a, b in cyclic_runs(planted):
        frames = np.arange(a, b) % n
        level = float(np.median(heights[frames])) if heel_down is None else _toe_height(heights[frames], heel_down[frames])
        low = heights[frames] <= level + band
        out[_hull(frames, low)] = True
    return out


def _about_toe(pivot: Array, ankle: Array, hip: Array, distance: float) -> Array | None:
    """The point one foot (``|ankle - pivot|``) from ``pivot`` and ``distance`` from ``hip``
    nearest ``ankle``: the foot turned about its planted toe so the leg is as long as it was (and
    the knee as bent); None when no turn of the foot gets there."""
    foot = float(np.linalg.norm(ankle - pivot))
    d = float(np.linalg.norm(hip - pivot))
    if not abs(foot - distance) < d < foot + distance:
        return None
    axis = (hip - pivot) / d
    along = (foot * foot - distance * distance + d * d) / (2.0 * d)
    center = pivot + along * axis
    aside = ankle - center
    aside = aside - (aside @ axis) * axis
    if np.linalg.norm(aside) < 1e-12:
        aside = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    return center + _unit(aside) * float(np.sqrt(max(foot * foot - along * along, 0.0)))


def _corrections(leg: _LegFrame, pins: list[_Pin], fade: int) -> tuple[Array, Array, Bool, Array]:
    """Per-frame ankle position (n, 3) and rotation-vector (n, 3) corrections for one leg's pins,
    the pinned frames (n,) the leg cannot reach, and how much (n,) of the leg's length the
    position correction may change: 1 where the ankle is pinned, fading C1 to 0 between pins."""
    n = len(leg.ankle_q)
    slack = leg.reach * (1.0 - 1e-4)
    # Rotation: turn the foot so the toe lands on its pin during foot-flat, hold that turn while
    # only the toe is down (there, turned further about the toe where the leg would not reach).
    dr = np.zeros((n, 3))
    dr_known = np.zeros(n, dtype=bool)
    dp = np.zeros((n, 3))
    dp_known = np.zeros(n, dtype=bool)
    far = np.zeros(n, dtype=bool)
    for pin in pins:
        both = np.intersect1d(pin.ankle, pin.toe)
        for f in pin.toe if len(both) else ():
            g = both[np.argmin(np.abs(both - f))] % n
            dr[f % n] = quat.to_rotvec(quat.between(quat.rotate(leg.ankle_q[g], leg.toe_offset), pin.toe_target - pin.ankle_target))
            dr_known[f % n] = True
        # Position: the ankle on its pin; during heel-off wherever keeps the toe on its pin.
        for f in pin.ankle:
            dp[f % n] = pin.ankle_target - _unwrapped(leg.ankle_p, np.array([f]), leg.travel)[0]
            dp_known[f % n] = True
            far[f % n] = np.linalg.norm(leg.ankle_p[f % n] + dp[f % n] - leg.hip_p[f % n]) > slack
    # Where its pin lets go of the heel under a pinned toe, the heel goes on as the pin's correction
    # fades (C1 over the fade), turning over to where the take's leg length puts it only as that
    # fades. (Put there at once, CMU 131's right leg shortened 3 mm in one frame, 6 frames before
    # the landing, its heel stepping 3.9 mm to the side: at 1.3 m/s and 60 fps its knee popped at 3.48.)
    heel = fill_periodic(dp_known, dp, fade)
    for pin in pins:
        for f in np.setdiff1d(pin.toe, pin.ankle):
            i = f % n
            q = quat.mul(quat.from_rotvec(dr[i]), leg.ankle_q[i])
            source = _unwrapped(leg.ankle_p, np.array([f]), leg.travel)[0]
            hip = source + leg.hip_p[i] - leg.ankle_p[i]
            # The foot turned about its pinned toe to keep the take's leg length (so its knee), the
            # ankle nearest where the take has it.
            foot = float(np.linalg.norm(leg.toe_offset))
            toward = pin.toe_target + foot * _unit(source - pin.toe_target)
            take = min(float(np.linalg.norm(source - hip)), slack)
            reached = _about_toe(pin.toe_target, toward, hip, take)
            if reached is None:
                far[i] = True
                continue
            held = float(_smooth_fade((f - pin.ankle[-1]) / fade)) if len(pin.ankle) and f > pin.ankle[-1] else 0.0
            on = _going_on(pin, reached, source + heel[i], hip, take, held) if held > 0.0 else None
            reached = reached if on is None else on
            turn = quat.between(quat.rotate(q, leg.toe_offset), pin.toe_target - reached)
            dr[i] = quat.to_rotvec(quat.mul(turn, quat.from_rotvec(dr[i])))
            dr_known[i] = True
            dp[i] = reached - source
            dp_known[i] = True
    lengthen = fill_periodic(dp_known, np.ones((n, 1)), fade)[:, 0]
    return fill_periodic(dp_known, dp, fade), fill_periodic(dr_known, dr, fade), far, lengthen


def _going_on(pin: _Pin, reached: Array, carried: Array, hip: Array, take: float, held: float) -> Array | None:
    """Where a heel under its pinned toe goes on from its pin (``pin``): ``held`` (0..1) of the way
    from ``reached`` (where the take's leg length puts it) to the pin's heading, pitched about the
    toe as far as ``carried`` (where the pin's fading correction carries it), heading and pitch
    blended. None where that leaves the leg longer than the take's (``take``, from ``hip``): it
    would straighten the knee past the take's, and the pelvis come down for it with the other foot
    (Bandai normal's swinging toe 1.3 mm nearer the floor)."""
    arm, pinned = reached - pin.toe_target, pin.ankle_target - pin.toe_target
    foot = float(np.linalg.norm(arm))
    turn = np.arctan2(pinned[0], pinned[2]) - np.arctan2(arm[0], arm[2])
    yaw = np.arctan2(arm[0], arm[2]) + held * ((turn + np.pi) % (2.0 * np.pi) - np.pi)
    toward = carried - pin.toe_target
    pitch = held * np.arctan2(toward[1], np.hypot(toward[0], toward[2])) + (1.0 - held) * np.arcsin(np.clip(arm[1] / foot, -1.0, 1.0))
    heel = pin.toe_target + foot * np.array([np.cos(pitch) * np.sin(yaw), np.sin(pitch), np.cos(pitch) * np.cos(yaw)])
    return heel if np.linalg.norm(heel - hip) <= take else None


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


def clean_contacts(clip: Clip, legs: NDArray[np.int64], planted: Bool) -> Cleaning:
    """Pin planted ankles and toes exactly (see the module docstring). planted: (F, 2, 2).

    A pinned frame whose ankle target the leg cannot reach even so (a leg pulled far past its
    length) is not pinned: it is dropped from the contact and the pins are recomputed, so a contact
    is always exact.
    """
    n = clip.num_frames - 1
    skel = clip.skeleton
    world_rot, world_pos = clip.world()
    trans = clip.local_translations()
    # Every joint below the pelvis (a thigh, say) advances by the cycle's travel.
    travel = world_pos[n, legs[0, 0]] - world_pos[0, legs[0, 0]]
    contacts = np.zeros((n + 1, 2, 2), dtype=bool)
    fade = max(2, round(FADE_S * clip.fps))
    slides: list[tuple[int, float, float]] = []
    targets, target_rots, swivels, free, lengthens = [], [], [], [], []
    leg_pins: list[list[_Pin]] = []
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
        ankle_down = settled(planted[:n, k, 0], leg.ankle_p[:n, 1])
        mask = np.stack([ankle_down, settled(planted[:n, k, 1], leg.toe_p[:n, 1], ankle_down)], axis=-1)
        foot = float(np.linalg.norm(leg.toe_offset))
        rest = mask
        pins = _pins(rest, world_pos[:, ankle], world_pos[:, toe], travel, foot)
        mask = hold_creep(rest, np.any(planted[:n, k], axis=-1), (world_pos[:, ankle], world_pos[:, toe]), pins, travel)
        for _ in range(n):
            pins = _pins(mask, world_pos[:, ankle], world_pos[:, toe], travel, foot, resting=mask & rest)
            dp, dr, far, lengthen = _corrections(leg, pins, fade)
            if not far.any():
                break
            _release(mask, pins, far)
        leg_pins.append(pins)
        for pin in pins:
            contacts[pin.ankle % n, k, 0] = True
            contacts[pin.toe % n, k, 1] = True
            slides.append((k, _extent_mm(_unwrapped(leg.ankle_p, pin.ankle, travel)), _extent_mm(_unwrapped(leg.toe_p, pin.toe, travel))))
        # Between pins the leg keeps (nearly) the take's hip-ankle distance and only swings: near a
        # straight knee a millimetre of length is degrees of knee, which a fading correction must not take.
        reach = leg.ankle_p[:n] + dp - leg.hip_p
        source = np.linalg.norm(leg.ankle_p[:n] - leg.hip_p, axis=-1)
        length = np.linalg.norm(reach, axis=-1)
        kept = source + lengthen * (length - source)
        targets.append(leg.hip_p + reach * (kept / np.maximum(length, 1e-12))[:, None])
        free.append((1.0 - lengthen) * _straightness(leg, world_pos[:n, knee]))
        lengthens.append(lengthen)
        target_rots.append(quat.mul(quat.from_rotvec(dr), leg.ankle_q))
        swivels.append(swivel_angle(leg.hip_p, world_pos[:n, knee], leg.ankle_p[:n], FORWARD))
    pinned = [contacts[:n, k, 0] | contacts[:n, k, 1] for k in range(2)]
    fits = [_knee_fit(clip, legs[k], world_pos[:n]) for k in range(2)]
    drop = _knee_keeping_drop(world_pos[:n], legs, targets, fits, pinned, free, clip.fps)
    # A foot that is not pinned and whose knee is nearly straight comes down with the pelvis, so
    # the knee keeps the take's bend; a swinging foot with its knee bent keeps its height. Where
    # the pelvis rises instead, a foot rises with it as far as its pin's correction has faded: its
    # knee keeps the take's bend, and it only clears the floor by more.
    for k in range(2):
        targets[k][:, 1] -= drop * np.where(drop > 0.0, free[k], 1.0 - lengthens[k])
        hips = world_pos[:n, legs[k, 0]] - drop[:, None] * np.array([0.0, 1.0, 0.0])
        targets[k] = _unstretched(targets[k], hips, pinned[k], fits[k].longest)
        bones = (float(np.linalg.norm(trans[0, legs[k, KNEE]])), float(np.linalg.norm(trans[0, legs[k, ANKLE]])))
        targets[k], target_rots[k] = lift_off_floor(
            targets[k], target_rots[k], trans[0, legs[k, TOE]], contacts[:n, k], leg_pins[k], travel, hips, bones
        )
    rot = np.array(clip.rotations)
    carrier = _travelling_joint(clip, legs)
    if np.any(drop != 0.0):
        # The joint that carries the pelvis's motion is lowered (or raised), in its parent's frame.
        p = int(skel.parents[carrier])
        down = np.zeros((n + 1, 3))
        down[:n, 1] = -drop
        down[n] = down[0]
        trans[:, carrier] += down if p < 0 else quat.rotate(quat.inv(world_rot[:, p]), down)
    for k in range(2):
        thigh, knee, ankle = (int(j) for j in legs[k, :3])
        hips = world_pos[:n, thigh] - np.stack([np.zeros(n), drop, np.zeros(n)], axis=1)
        if not (np.any(drop != 0.0) or np.any(np.abs(targets[k] - world_pos[:n, ankle]) > 0.0)):
            continue
        thigh_w, knee_w = two_bone_ik(
            hips, targets[k], swivels[k], FORWARD, world_rot[:n, thigh], world_rot[:n, knee], trans[0, knee], trans[0, ankle]
        )
        parent = int(skel.parents[thigh])
        parent_w = world_rot[:n, parent] if parent >= 0 else quat.identity((n,))
        rot[:n, thigh] = quat.mul(quat.inv(parent_w), thigh_w)
        rot[:n, knee] = quat.mul(quat.inv(thigh_w), knee_w)
        rot[:n, ankle] = quat.mul(quat.inv(knee_w), target_rots[k])
        toe = int(legs[k, TOE])
        if skel.parents[toe] == ankle:
            # A pinned toe lies on the floor as the take's does: it keeps the take's world rotation
            # while the foot turns about it (turning with the foot, CMU 131's toe segment pitched
            # 6 degrees further down than the take's and its tip dipped 8 mm lower at toe-off);
            # off the floor its joint angle comes back, C1 over FADE_S.
            kept = quat.mul(quat.inv(target_rots[k]), world_rot[:n, toe])
            turn = quat.to_rotvec(quat.mul(quat.inv(rot[:n, toe]), kept))
            rot[:n, toe] = quat.mul(rot[:n, toe], quat.from_rotvec(fill_periodic(contacts[:n, k, 1], turn, fade)))
    rot[n] = rot[0]
    contacts[n] = contacts[0]
    cleaned = Clip(skel, clip.fps, quat.normalize(rot), trans[:, 0], trans)
    return Cleaning(cleaned, contacts, slides)


def _unstretched(targets: Array, hips: Array, pinned: Bool, longest: Array) -> Array:
    """One leg's ankle ``targets`` (n, 3) off its pins (``pinned`` (n,)) pulled along the leg
    towards ``hips`` (n, 3, where the pelvis moved) to at most ``longest`` (n,) from them: beside a
    pin, where the pelvis fits the pinned leg to the take's knee, the fading correction does not
    lock a nearly straight knee (CesiumMan's at toe-off). A shorter leg is left as it is (a foot
    lifting clear of the floor)."""
    reach = targets - hips
    now = np.linalg.norm(reach, axis=-1)
    return hips + reach * np.where(pinned, 1.0, np.minimum(1.0, longest / np.maximum(now, 1e-12)))[:, None]


def _nearest_pin(points: Array, pins: Array, travel: Array) -> tuple[Array, Array]:
    """Horizontal distance (n,) from each of ``points`` (n, 3) to the nearest of ``pins`` (P, 3)
    (unwrapped: each also one travel either way), and that pin (n, 3)."""
    copies = np.concatenate([pins + m * travel for m in (-1.0, 0.0, 1.0)])
    gaps = np.linalg.norm(points[:, None, [0, 2]] - copies[None, :, [0, 2]], axis=-1)
    nearest = np.argmin(gaps, axis=1)
    return gaps[np.arange(len(points)), nearest], copies[nearest]


def _lift_needed(points: Array, pinned: Bool, pins: Array, travel: Array) -> Array:
    """(n,) how far to raise each unpinned point so that where it is off its pin horizontally it is
    LIFT_HEIGHT above the pin's height, and nowhere below it."""
    if len(pins) == 0:
        return np.zeros(len(points))
    gap, pin = _nearest_pin(points, pins, travel)
    height = pin[:, 1]
    need = LIFT_HEIGHT * (1.0 - _smooth_fade(gap / HOLD_RADIUS))
    return np.where(pinned, 0.0, np.maximum(need - (points[:, 1] - height), 0.0))


def _pitched(arm: Array, lift: Array) -> Array:
    """(n, 4) the turns that raise the end of each ``arm`` (n, 3) by ``lift`` (n,) about its start,
    keeping its length and its heading: a foot pitched about its heel or its toe."""
    length = np.linalg.norm(arm, axis=-1)
    up = np.minimum(arm[:, 1] + lift, length)
    flat = arm * np.array([1.0, 0.0, 1.0])
    flat *= (np.sqrt(np.maximum(length**2 - up**2, 0.0)) / np.maximum(np.linalg.norm(flat, axis=-1), 1e-12))[:, None]
    return quat.between(arm, flat + up[:, None] * np.array([0.0, 1.0, 0.0]))


def _knee_kept_reach(ankle: Array, hip: Array, bones: tuple[float, float]) -> Array:
    """(n,) the shortest hip-ankle distance that bends each knee (``bones``: thigh and shin
    lengths) at most LIFT_KNEE more than its ankle (n, 3) and hip (n, 3) have it: near a straight
    knee a millimetre of leg length is degrees of knee, and the take's knee is what the cleaning keeps."""
    l1, l2 = bones
    flexion = _flexion(np.linalg.norm(hip - ankle, axis=-1), l1, l2)
    return np.sqrt(l1 * l1 + l2 * l2 + 2 * l1 * l2 * np.cos(np.minimum(flexion + LIFT_KNEE, np.pi)))


def _knee_kept_rise(ankle: Array, hip: Array, bones: tuple[float, float]) -> Array:
    """(n,) how far each ankle (n, 3) may rise below its hip (n, 3) before the knee bends LIFT_KNEE
    more (:func:`_knee_kept_reach`)."""
    delta = hip - ankle
    allowed = _knee_kept_reach(ankle, hip, bones)
    horizontal2 = delta[:, 0] ** 2 + delta[:, 2] ** 2
    return np.maximum(delta[:, 1] - np.sqrt(np.maximum(allowed**2 - horizontal2, 0.0)), 0.0)


def _knee_kept_pitch(toe: Array, ankle: Array, lift: Array, hip: Array, bones: tuple[float, float]) -> Array:
    """(n,) as much of each ``lift`` (n,) of an ankle (n, 3) pitched about its toe (n, 3,
    :func:`_pitched`) as bends the knee at most LIFT_KNEE more (:func:`_knee_kept_reach`), but at
    least what raises it BAND_CLEAR: turning a heel up about a planted toe draws a nearly straight
    leg in (CesiumMan's heel-off bent its knee 3 degrees more than the take's)."""
    allowed = _knee_kept_reach(ankle, hip, bones)
    arm = ankle - toe

    def fits(up: Array) -> Bool:
        return np.linalg.norm(hip - toe - quat.rotate(_pitched(arm, up), arm), axis=-1) >= allowed

    # The leg shortens as the heel rises over the toe: the most that fits, found by bisection.
    lo, hi = np.zeros_like(lift), np.array(lift, dtype=np.float64)
    for _ in range(PITCH_BISECTIONS):
        mid = 0.5 * (lo + hi)
        ok = fits(mid)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return np.where(fits(lift), lift, np.maximum(lo, _band_cleared(lift)))


def _band_cleared(lift: Array) -> Array:
    """(n,) the least of each ``lift`` (n,) towards LIFT_HEIGHT over a pin that a joint takes
    whatever it costs the knee: what leaves it BAND_CLEAR over the pin."""
    return np.clip(lift - (LIFT_HEIGHT - BAND_CLEAR), 0.0, lift)


def lift_off_floor(
    ankle: Array, rotation: Array, toe_offset: Array, pinned: Bool, pins: list[_Pin], travel: Array, hip: Array, bones: tuple[float, float]
) -> tuple[Array, Array]:
    """One leg's ankle targets (n, 3) and world rotations (n, 4) with every unpinned foot joint
    that is off its pin kept LIFT_HEIGHT above the floor (``pinned`` (n, 2): ankle, toe): the
    ankle raised (turned about the toe where the toe is pinned), then the toe (the foot pitched
    about the ankle where the ankle is pinned, raised whole elsewhere: pitching a foot that hangs
    toe down swings it forward). Planted joints do not move; an ankle raised, whole or about its
    toe, rises no more than bends its knee (hips (n, 3), ``bones``) LIFT_KNEE further, except that
    a heel turned up about its toe and a toe raised whole clear the band: BAND_CLEAR over the pin."""
    ankle, rotation = ankle.copy(), rotation.copy()
    ankle_pins = np.array([p.ankle_target for p in pins if len(p.ankle)]).reshape(-1, 3)
    toe_pins = np.array([p.toe_target for p in pins if len(p.toe)]).reshape(-1, 3)
    lift = _lift_needed(ankle, pinned[:, 0], ankle_pins, travel)
    toe = ankle + quat.rotate(rotation, toe_offset)
    about_toe = pinned[:, 1] & (lift > 0.0)
    if about_toe.any():
        up = _knee_kept_pitch(toe[about_toe], ankle[about_toe], lift[about_toe], hip[about_toe], bones)
        turn = _pitched(ankle[about_toe] - toe[about_toe], up)
        ankle[about_toe] = toe[about_toe] + quat.rotate(turn, ankle[about_toe] - toe[about_toe])
        rotation[about_toe] = quat.mul(turn, rotation[about_toe])
    budget = _knee_kept_rise(ankle, hip, bones)
    rise = np.where(about_toe, 0.0, np.minimum(lift, budget))
    ankle[:, 1] += rise
    if len(ankle_pins):
        # A heel the knee would not let rise clear, left in the band next to its pin (skidding in
        # to land, most often), is put over the pin, as far from the hip as it was (the knee keeps
        # its bend; a leg reaching forward rises so) but not below the pin: it comes straight down.
        gap, pin = _nearest_pin(ankle, ankle_pins, travel)
        beside = ~pinned[:, 0] & ~pinned[:, 1] & (np.roll(pinned[:, 0], -1) | np.roll(pinned[:, 0], 1))
        low = beside & (ankle[:, 1] - pin[:, 1] < LIFT_HEIGHT - 1e-9) & (gap > HOLD_RADIUS)
        reach = np.linalg.norm(hip[low] - ankle[low], axis=-1)
        across = np.linalg.norm((hip[low] - pin[low])[:, [0, 2]], axis=-1)
        kept = hip[low, 1] - np.sqrt(np.maximum(reach**2 - across**2, 0.0))
        ankle[low] = np.stack([pin[low, 0], np.maximum(kept, pin[low, 1]), pin[low, 2]], axis=-1)
        budget[low] = rise[low] + _knee_kept_rise(ankle[low], hip[low], bones)
    toe = ankle + quat.rotate(rotation, toe_offset)
    lift = _lift_needed(toe, pinned[:, 1], toe_pins, travel)
    about_ankle = pinned[:, 0] & (lift > 0.0)
    if about_ankle.any():
        rotation[about_ankle] = quat.mul(_pitched(toe[about_ankle] - ankle[about_ankle], lift[about_ankle]), rotation[about_ankle])
    # A toe lifting off after its heel clears the band even where the knee would not let it: at
    # the knee's limit CMU 131's right toe hovered 2.9-3.0 mm over its pin while it swept 20 mm
    # sideways, and where the walker's frames fell it read as a planted toe sliding 1.25 mm.
    ankle[:, 1] += np.where(about_ankle, 0.0, np.maximum(np.minimum(lift, budget - rise), _band_cleared(lift)))
    return ankle, quat.normalize(rotation)


def _straightness(leg: _LegFrame, knee: Array) -> Array:
    """(n,) 1 where the take's knee is nearly straight (flexion under STRAIGHT_KNEE), 0 where it
    is bent more than twice that, C1 in between: where a millimetre of leg length is degrees of knee."""
    thigh = np.linalg.norm(knee - leg.hip_p, axis=-1)
    shin = np.linalg.norm(leg.ankle_p[: len(knee)] - knee, axis=-1)
    reach = np.linalg.norm(leg.ankle_p[: len(knee)] - leg.hip_p, axis=-1)
    flexion = np.pi - np.arccos(np.clip((thigh**2 + shin**2 - reach**2) / (2.0 * thigh * shin), -1.0, 1.0))
    return _nearly_straight(flexion)


def _nearly_straight(flexion: Array) -> Array:
    """1 where a knee's flexion (radians) is under STRAIGHT_KNEE, 0 where it is bent more than twice
    that, C1 in between."""
    return 1.0 - _smooth_fade(np.clip((STRAIGHT_KNEE * 2.0 - flexion) / STRAIGHT_KNEE, 0.0, 1.0))


def _flexion(distance: Array, thigh: float, shin: float) -> Array:
    """Knee flexion (radians, 0 straight) of a leg of ``thigh`` and ``shin`` whose hip and ankle are
    ``distance`` apart."""
    return np.arccos(np.clip((distance**2 - thigh * thigh - shin * shin) / (2.0 * thigh * shin), -1.0, 1.0))


def _travelling_joint(clip: Clip, legs: NDArray[np.int64]) -> int:
    """The joint whose translation moves the pelvis: the nearest ancestor of the thighs (the
    pelvis, or the root above it) whose translation changes over the clip."""
    trans = clip.local_translations()
    joint = int(clip.skeleton.parents[legs[0, 0]])
    while clip.skeleton.parents[joint] >= 0 and not np.any(np.ptp(trans[:, joint], axis=0) > 0.0):
        joint = int(clip.skeleton.parents[joint])
    return joint


@dataclass(frozen=True)
class _KneeFit:
    """One leg's bone lengths, the take's knee flexion on every frame (radians), and the shortest
    and the longest hip-ankle distance (n,) at which the knee is within KNEE_GIVE of it (neither
    past the take's own distance nor the leg's length)."""

    thigh: float
    shin: float
    take: Array
    shortest: Array
    longest: Array


def _knee_fit(clip: Clip, leg: NDArray[np.int64], world_pos: Array) -> _KneeFit:
    """:class:`_KneeFit` of one leg (thigh, knee, ankle joints first in ``leg``) of the take
    (``world_pos`` (n, J, 3))."""
    trans = clip.local_translations()
    thigh, knee, ankle = (int(j) for j in leg[:3])
    l1, l2 = float(np.linalg.norm(trans[0, knee])), float(np.linalg.norm(trans[0, ankle]))
    source = np.linalg.norm(world_pos[:, ankle] - world_pos[:, thigh], axis=-1)
    flexion = _flexion(source, l1, l2)
    shortest = np.minimum(_distance(np.minimum(flexion + KNEE_GIVE, np.pi), l1, l2), source)
    longest = np.minimum(np.maximum(_distance(np.maximum(flexion - KNEE_GIVE, 0.0), l1, l2), source), (l1 + l2) * (1.0 - 1e-6))
    return _KneeFit(l1, l2, flexion, shortest, longest)


def _distance(flexion: Array, thigh: float, shin: float) -> Array:
    """Hip-ankle distance of a leg of ``thigh`` and ``shin`` whose knee is bent ``flexion`` (radians)."""
    return np.sqrt(thigh * thigh + shin * shin + 2.0 * thigh * shin * np.cos(flexion))


def _dropped_flexion(knee: _KneeFit, delta: Array, drop: Array, sink: Array) -> Array:
    """(n,) a knee's flexion (radians) once its hip comes down ``drop`` (n,) and its ankle ``sink``
    (n,) of that: ``delta`` (n, 3), its hip less its ankle before."""
    reach = np.sqrt(delta[:, 0] ** 2 + (delta[:, 1] - drop * (1.0 - sink)) ** 2 + delta[:, 2] ** 2)
    return _flexion(reach, knee.thigh, knee.shin)


def _least(holds: Callable[[Array], Bool], lo: Array, hi: Array) -> Array:
    """(n,) per frame the least value between ``lo`` and ``hi`` (n,) at which ``holds`` (monotonic:
    false below it, true above), bisected to 1e-9 of the bracket; ``hi`` where it never holds."""
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        ok = holds(mid)
        lo, hi = np.where(ok, lo, mid), np.where(ok, mid, hi)
    return hi


def _shared_drop(need: Array, knee: _KneeFit, delta: Array, other: _KneeFit, other_delta: Array, other_free: Array) -> Array:
    """(n,) the least drop, up to ``need`` (n,), at which a knee (``knee``; its hip less its target
    ``delta`` (n, 3)) straightens past the take's by no more than KNEE_GIVE or than the drop bends
    the other knee (``other``, ``other_delta``; its foot comes down by ``other_free`` (n,) of it)."""
    stays = np.zeros(len(delta))

    def shared(drop: Array) -> Bool:
        straighter = knee.take - _dropped_flexion(knee, delta, drop, stays)
        bent = np.abs(_dropped_flexion(other, other_delta, drop, other_free) - other.take)
        return straighter <= np.maximum(KNEE_GIVE, bent)

    return _least(shared, np.zeros(len(delta)), np.maximum(need, 0.0))


def _bending_drop(knee: _KneeFit, delta: Array, free: Array) -> Array:
    """(n,) the drop (up to 10 cm) that bends a knee (``knee``; its hip less its target ``delta``
    (n, 3), its foot coming down by ``free`` (n,) of the drop) KNEE_GIVE past the take's."""

    def bent(drop: Array) -> Bool:
        return _dropped_flexion(knee, delta, drop, free) - knee.take > KNEE_GIVE

    return _least(bent, np.zeros(len(delta)), np.full(len(delta), 0.1))


def _knee_keeping_drop(
    world_pos: Array, legs: NDArray[np.int64], targets: list[Array], fits: list[_KneeFit], pinned: list[Bool], free: list[Array], fps: float
) -> Array:
    """(n,) how far to lower the pelvis (m; below zero, to raise it) so that no knee of the take
    (``world_pos`` (n, J, 3); ``fits`` per leg), reaching its cleaned ankle target, straightens
    more than KNEE_GIVE past the take's own flexion on that frame, nor bends more than KNEE_GIVE
    past it. A pin a few millimetres further from the hip than the take's ankle would otherwise
    lock a nearly straight knee at heel strike or toe-off, and a pin a few millimetres nearer (a
    keyframed foot sinking into the floor mid-stance, stood on it: CesiumMan's by 6-9 mm) fold it
    by up to 10 degrees.

    A drop bends the other knee too where its foot keeps its height (``free`` (n,) per leg: how
    much of a drop its foot comes down with), so a knee straightens past KNEE_GIVE as far as the
    drop would bend the other one: the two share the misfit. The largest drop either leg needs is
    spread C1 over the frames about it, no further than bends a swinging knee KNEE_GIVE; then the
    largest rise a pinned leg (``pinned`` (n,) per leg) needs, spread alike, as far as no pinned
    leg is stretched past KNEE_GIVE."""
    n = len(world_pos)
    deltas = [world_pos[:, legs[k, 0]] - targets[k] for k in range(2)]
    need, highest, lowest = np.zeros(n), [], []
    for k in range(2):
        horizontal2 = deltas[k][:, 0] ** 2 + deltas[k][:, 2] ** 2
        # How high above its target the hip may stand, and how low, for this knee.
        highest.append(np.sqrt(np.maximum(fits[k].longest ** 2 - horizontal2, 0.0)) - deltas[k][:, 1])
        lowest.append(np.sqrt(np.maximum(fits[k].shortest ** 2 - horizontal2, 0.0)) - deltas[k][:, 1])
        need = np.maximum(need, _shared_drop(-highest[k], fits[k], deltas[k], fits[1 - k], deltas[1 - k], free[1 - k]))
    # Spread over the frames about it, a drop goes no further than bends a swinging knee KNEE_GIVE.
    cap = np.minimum(*(np.where(pinned[k], np.inf, _bending_drop(fits[k], deltas[k], free[k])) for k in range(2)))
    drop = np.maximum(np.minimum(spread_drop(need, fps), cap), need)
    rise, room = np.zeros(n), np.full(n, np.inf)
    for k in range(2):
        # Only where the pin itself folds the knee (not where the drop's spread does, next to
        # where it is needed: rising there rang about it).
        rise = np.maximum(rise, np.where(pinned[k] & (lowest[k] > 0.0), lowest[k] + drop, 0.0))
        room = np.minimum(room, np.where(pinned[k], np.maximum(highest[k] + drop, 0.0), np.inf))
    if not np.any(rise > 0.0):
        return drop
    return drop - np.minimum(spread_drop(rise, fps), room)


def spread_drop(need: Array, fps: float) -> Array:
    """(n,) a periodic pelvis drop at least ``need`` (n,) (m, negative is none) on every frame,
    spread C1 over DROP_SPREAD_S about the frames that need it."""
    need = np.maximum(need, 0.0)
    if not np.any(need > 0.0):
        return need
    width = max(1, round(DROP_SPREAD_S * fps))
    spread = gaussian_filter1d(maximum_filter1d(need, 2 * width + 1, mode="wrap"), width / 2.0, mode="wrap")
    return np.maximum(spread, need)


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
