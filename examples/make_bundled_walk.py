"""Author gaitwalk's bundled default walk, keyframed from scratch (no motion capture).

Run ``python examples/make_bundled_walk.py`` to rebuild ``src/gaitwalk/data/walk.bvh`` and
``walk.glb`` and print the gait events measured from the result.

The clip is the paper's canonical clip (section 4.1): two steps in a straight line along +Z that
loop exactly, starting at initial contact (IC) of the left foot, at a preferred adult speed. It is
built like an animator would build it, from a handful of curves:

- the **feet** are keyed in the world: one foot-pitch curve over the stride, and the ankle's swing
  path. While a foot touches the ground it pivots about a fixed point (heel rocker, foot flat,
  toe rocker), so planted feet never slide;
- the **pelvis** travels at constant speed with a vertical bob, a lateral sway, a yaw and a list;
  its height is chosen as the highest that keeps a little knee flexion on every frame;
- the **legs** are solved with the analytic two-bone IK (:mod:`gaitwalk.gaitlib.ik`) onto the feet;
- the **spine** counter-rotates the pelvis, the **head** is stabilised in the world and the **arms**
  counter-swing the legs.

Phases are fractions of the stride (0..1, IC of the left foot at 0, IC of the right foot at 0.5).
Every curve is periodic in phase and C1 (cubic Hermite keys with automatic monotone tangents, or
sinusoids), so the loop has no seam.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.hermite import Hermite, monotone_slopes
from gaitwalk.gaitlib.ik import two_bone_ik
from gaitwalk.gaitlib.skeleton import Clip, Skeleton

Array = NDArray[np.float64]

# --- Timing -------------------------------------------------------------------------------------
FPS = 60
SPEED = 1.3  # m/s: preferred adult walking speed (1.2–1.4 m/s).
CYCLE_FRAMES = 66  # one stride (two steps) = 1.1 s: 0.91 Hz, as f ≈ 0.78·v^0.58 gives at 1.3 m/s.
STRIDE_TIME = CYCLE_FRAMES / FPS
STRIDE_LENGTH = SPEED * STRIDE_TIME  # 1.43 m, so a step is 0.715 m.
STEP_LENGTH = STRIDE_LENGTH / 2.0

# Per-foot events, as fractions of the stride after that foot's own IC.
TOE_OFF = 0.60  # stance ≈ 0.642 − 0.035·v (Kirtley): 0.1 of the stride in each double support.
FOOT_FLAT = 0.08  # end of the heel rocker (loading response).
HEEL_OFF = 0.30  # heel rise: the toe rocker starts in terminal stance.
RIGHT_IC = 0.5  # the right foot strikes half a stride after the left.

# --- Feet ---------------------------------------------------------------------------------------
# Foot pitch in degrees, toe up positive, keyed over the foot's own stride. Stance keys are set by
# the rockers; swing keys make the foot keep plantarflexing just after toe-off, level out at mid
# swing and reach toe-up before the heel strikes.
HEEL_STRIKE_PITCH = 18.0  # dorsiflexed foot at IC (15–20°).
PUSH_OFF = (0.50, -18.0)  # the heel rises slowly in terminal stance, then pushes off in double support
TOE_OFF_PITCH = -58.0  # plantarflexed foot at toe-off (40–60°): the ankle rises, so the trailing knee can bend.
FOOT_PITCH_KEYS = (
    (0.0, HEEL_STRIKE_PITCH),
    (FOOT_FLAT, 0.0),
    (HEEL_OFF, 0.0),
    PUSH_OFF,
    (TOE_OFF, TOE_OFF_PITCH),
    (0.64, -64.0),  # the push-off carries on for a moment after the toe leaves (far enough to stay monotone at its rate)
    (0.82, 0.0),  # level foot as it passes the support foot
    (0.94, 24.0),  # terminal swing: toes up, then the foot rotates down onto the heel
)
# The foot still pitches at the push-off's mean rate (degrees per stride) as the toe leaves the
# ground. The monotone tangent there (a third of it) slowed the toe rocker just before toe-off,
# so the trailing ankle's forward speed dipped to 40 % for a frame, and the trailing knee
# snapped straight there whenever the walker stretched the step.
TOE_OFF_PITCH_RATE = (TOE_OFF_PITCH - PUSH_OFF[1]) / (TOE_OFF - PUSH_OFF[0])
TOE_RELAX = 0.14  # the toe joint straightens within this much of the stride after toe-off.
SWING_LIFT_PHASE = 0.69  # the ankle is highest early in swing (the knee's peak flexion follows) ...
SWING_LIFT_HEIGHT = 0.25  # ... at this height (m), for about 60° of knee flexion ...
SWING_CLEARANCE_PHASE = 0.78  # ... and the toes are lowest near mid swing ...
TOE_CLEARANCE = 0.015  # ... clearing the ground by 1–2 cm.
FOOT_SPREAD = 0.055  # lateral ankle position (m): a step width of 11 cm.

# --- Pelvis -------------------------------------------------------------------------------------
FORWARD_BIAS = 0.53  # at IC the pelvis is this fraction of the way from the back foot to the front one.
BOB = 0.035  # vertical excursion (m) of the pelvis, nadir to apex: 3–4 cm at this step length.
NADIR_DELAY = 0.02  # the pelvis is lowest shortly after each IC (in double support) ...
APEX_DELAY = 0.05  # ... and highest shortly after feet-adjacent, this long (stride fractions) after.
SWAY = 0.02  # lateral sway (m) toward the support foot, greatest at mid stance.
SURGE = 0.004  # forward speed dips at mid stance (m of lag): the inverted pendulum trades speed for height.
PELVIS_YAW = 4.0  # degrees each way, the swing-side hip forward.
PELVIS_LIST = 3.0  # degrees each way, the swing side lower, ...
LIST_PEAK = 0.15  # ... most at the end of loading response.
PELVIS_TILT = 5.0  # degrees of anterior (forward) tilt.
MIN_KNEE_FLEXION = 4.0  # degrees: the pelvis is as high as this flexion on the straightest leg allows.

# --- Upper body ---------------------------------------------------------------------------------
TRUNK_LEAN = 2.0  # degrees forward for the thorax.
THORAX_YAW = 3.0  # degrees each way, opposite to the pelvis.
ARM_HANG = 80.0  # degrees the arms are lowered from the T-pose (a little outward of vertical).
ARM_SWING = 20.0  # degrees each way at the shoulder, opposite to the same-side leg ...
ARM_LAG = 0.04  # ... lagging the legs a little (stride fraction).
ELBOW_FLEXION = 15.0  # degrees at the back of the swing ...
ELBOW_EXTRA = 20.0  # ... plus this much at the front.

# --- Skeleton (T-pose, metres, identity rest rotations) -----------------------------------------
HIP_HEIGHT = 0.96
THIGH = 0.43
SHIN = 0.43
ANKLE_HEIGHT = 0.08
TOE_FORWARD = 0.13
TOE_HEIGHT = 0.02
TOE_TIP_LENGTH = 0.06
# Points of the foot in its own frame, relative to the ankle: the heel's ground contact and the toe
# joint (the ball pivot). The sole's ball and toe tip lie TOE_HEIGHT below the toe joint and tip.
HEEL = np.array([0.0, -ANKLE_HEIGHT, -0.06])
TOE_JOINT = np.array([0.0, TOE_HEIGHT - ANKLE_HEIGHT, TOE_FORWARD])
BALL = TOE_JOINT - np.array([0.0, TOE_HEIGHT, 0.0])
TOE_TIP = np.array([0.0, -TOE_HEIGHT, TOE_TIP_LENGTH])  # in the toe's frame, from the toe joint

# name, parent, rest offset
JOINTS = (
    ("Hips", None, (0.0, HIP_HEIGHT, 0.0)),
    ("Spine", "Hips", (0.0, 0.12, 0.0)),
    ("Spine1", "Spine", (0.0, 0.18, 0.0)),
    ("Neck", "Spine1", (0.0, 0.22, 0.0)),
    ("Head", "Neck", (0.0, 0.12, 0.0)),
    ("LeftShoulder", "Spine1", (0.04, 0.17, 0.0)),
    ("LeftArm", "LeftShoulder", (0.14, 0.0, 0.0)),
    ("LeftForeArm", "LeftArm", (0.28, 0.0, 0.0)),
    ("LeftHand", "LeftForeArm", (0.25, 0.0, 0.0)),
    ("RightShoulder", "Spine1", (-0.04, 0.17, 0.0)),
    ("RightArm", "RightShoulder", (-0.14, 0.0, 0.0)),
    ("RightForeArm", "RightArm", (-0.28, 0.0, 0.0)),
    ("RightHand", "RightForeArm", (-0.25, 0.0, 0.0)),
    ("LeftUpLeg", "Hips", (0.09, -(HIP_HEIGHT - THIGH - SHIN - ANKLE_HEIGHT), 0.0)),
    ("LeftLeg", "LeftUpLeg", (0.0, -THIGH, 0.0)),
    ("LeftFoot", "LeftLeg", (0.0, -SHIN, 0.0)),
    ("LeftToeBase", "LeftFoot", tuple(TOE_JOINT)),
    ("RightUpLeg", "Hips", (-0.09, -(HIP_HEIGHT - THIGH - SHIN - ANKLE_HEIGHT), 0.0)),
    ("RightLeg", "RightUpLeg", (0.0, -THIGH, 0.0)),
    ("RightFoot", "RightLeg", (0.0, -SHIN, 0.0)),
    ("RightToeBase", "RightFoot", tuple(TOE_JOINT)),
)
# End sites for the leaves, so files show a head top at 1.75 m, hands and toe tips.
END_SITES = {"Head": (0.0, 0.15, 0.02), "LeftHand": (0.09, 0.0, 0.0), "RightHand": (-0.09, 0.0, 0.0)}
END_SITES |= {f"{side}ToeBase": (0.0, 0.0, TOE_TIP_LENGTH) for side in ("Left", "Right")}

X_AXIS = np.array([1.0, 0.0, 0.0])
Y_AXIS = np.array([0.0, 1.0, 0.0])
Z_AXIS = np.array([0.0, 0.0, 1.0])
DATA_DIR = Path(__file__).resolve().parents[1] / "src" / "gaitwalk" / "data"


def skeleton() -> Skeleton:
    """The 21-joint, 1.75 m T-pose skeleton (MotionBuilder/CMU-style names)."""
    names = tuple(n for n, _, _ in JOINTS)
    parents = [-1 if p is None else names.index(p) for _, p, _ in JOINTS]
    offsets = np.array([o for _, _, o in JOINTS])
    return Skeleton(names, np.array(parents), offsets, quat.identity((len(names),)))


def end_sites(skel: Skeleton) -> tuple[tuple[int, Array], ...]:
    """``(joint index, offset)`` end sites for writers that take them."""
    return tuple((skel.index(n), np.array(o)) for n, o in END_SITES.items())


def periodic(keys: Sequence[tuple[float, float]], pinned: dict[float, float] | None = None) -> Hermite:
    """A period-1 Hermite curve through ``(phase, value)`` keys, phases in [0, 1).

    Tangents are Fritsch–Carlson (monotone between keys, zero at a key whose neighbours are both
    above or both below it), computed with the keys wrapped around so the seam is C1 too, but for
    the keys ``pinned`` gives a tangent (phase: slope per stride). Evaluate at ``phase % 1``.
    """
    t = np.array([k[0] for k in keys], dtype=np.float64)
    x = np.array([k[1] for k in keys], dtype=np.float64)
    tt = np.concatenate(([t[-1] - 1.0], t, [t[0] + 1.0]))
    xx = np.concatenate(([x[-1]], x, [x[0]]))
    m = monotone_slopes(tt, xx)
    for phase, slope in (pinned or {}).items():
        m[1 + int(np.flatnonzero(t == phase)[0])] = slope
    m[0], m[-1] = m[-2], m[1]  # the wrapped copies take their originals' tangents
    return Hermite(tt, xx, m)


def _rx(angle: ArrayLike) -> Array:
    return quat.from_axis_angle(X_AXIS, angle)


def _ry(angle: ArrayLike) -> Array:
    return quat.from_axis_angle(Y_AXIS, angle)


def _rz(angle: ArrayLike) -> Array:
    return quat.from_axis_angle(Z_AXIS, angle)


def _foot_rotation(pitch: Array) -> Array:
    # Toe-up pitch is a negative rotation about +X (a positive one sends +Z down).
    return _rx(-pitch)


def _about_pivot(pivot: Array, pitch: Array, dpitch: Array) -> tuple[Array, Array]:
    """Ankle position (relative to its flat placement) and its d/dphase, for a foot pivoting about ``pivot``.

    ``pivot`` is a point of the foot (relative to the ankle) that stays where it is when the foot is flat.
    """
    arm = quat.rotate(_foot_rotation(pitch), -pivot)
    # d/dα (Rx(α) v) = x̂ × (Rx(α) v), and α = −pitch.
    return pivot + arm, -dpitch[..., None] * np.cross(X_AXIS, arm)


@dataclass(frozen=True)
class FootCurves:
    """The keyed curves of one foot over its own stride (phase 0 = its IC), shared by both feet.

    pitch: foot pitch (radians, toe up). swing_y/swing_z: the ankle's path in swing, relative to the
    flat placement the foot leaves (z reaches ``STRIDE_LENGTH`` at the next IC). toe_swing: toe
    extension in swing as the toe relaxes after toe-off.
    """

    pitch: Hermite
    swing_y: Hermite
    swing_z: Hermite
    toe_swing: Hermite


@dataclass(frozen=True)
class FootPose:
    """One foot in the world over frames: ankle (F, 3), foot rotation (F, 4), toe extension (F,) radians."""

    ankle: Array
    rotation: Array
    toe_extension: Array


def foot_curves() -> FootCurves:
    """Build the foot curves; the mid-swing ankle height is solved so the toes clear by ``TOE_CLEARANCE``."""
    pitch = periodic([(t, np.radians(v)) for t, v in FOOT_PITCH_KEYS], {TOE_OFF: np.radians(TOE_OFF_PITCH_RATE)})
    # Swing starts in the toe-rocker state at toe-off and ends in the heel-rocker state at the next
    # IC: matching values and slopes there makes the foot C1 through both events.
    at = np.array([TOE_OFF, 0.0])
    a_to, v_to = (v[0] for v in _about_pivot(TOE_JOINT, pitch(at[:1]), pitch.slope(at[:1])))
    a_ic, v_ic = (v[0] for v in _about_pivot(HEEL, pitch(at[1:]), pitch.slope(at[1:])))
    swing_z = Hermite(np.array([TOE_OFF, 1.0]), np.array([a_to[2], a_ic[2] + STRIDE_LENGTH]), np.array([v_to[2], v_ic[2]]))
    relax_t = np.array([TOE_OFF, TOE_OFF + TOE_RELAX])
    toe_swing = Hermite(relax_t, np.array([-pitch(TOE_OFF), 0.0]), np.array([-pitch.slope(TOE_OFF), 0.0]))
    keys_t = np.array([TOE_OFF, SWING_LIFT_PHASE, SWING_CLEARANCE_PHASE, 1.0])

    def with_clearance_key(y: float) -> FootCurves:
        keys_y = np.array([a_to[1], SWING_LIFT_HEIGHT - ANKLE_HEIGHT, y, a_ic[1]])
        swing_y = Hermite(keys_t, keys_y, monotone_slopes(keys_t, keys_y, start_slope=v_to[1], end_slope=v_ic[1]))
        return FootCurves(pitch, swing_y, swing_z, toe_swing)

    # The toes are lowest near (not exactly at) the clearance key: a few fixed-point steps place it.
    y = TOE_CLEARANCE
    for _ in range(20):
        curves = with_clearance_key(y)
        y += TOE_CLEARANCE - min_toe_clearance(curves)
    return with_clearance_key(y)


def foot_pose(curves: FootCurves, foot_phase: Array, placement: Array) -> FootPose:
    """Foot pose at per-foot stride phases ``foot_phase`` (F,), which may run past [0, 1).

    In stride ``k = floor(phase)`` the foot's flat placement puts the ankle at ``placement +
    k·STRIDE_LENGTH`` along +Z: it pivots about that placement's heel (heel rocker), rests flat, pivots
    about its toe joint (toe rocker), then swings to the next placement.
    """
    k = np.floor(foot_phase)
    q = foot_phase - k
    pitch, dpitch = curves.pitch(q), curves.pitch.slope(q)
    heel_rocker = _about_pivot(HEEL, pitch, dpitch)[0]
    toe_rocker = _about_pivot(TOE_JOINT, pitch, dpitch)[0]
    swing = np.stack((np.zeros_like(q), curves.swing_y(q), curves.swing_z(q)), axis=-1)
    stage = q[:, None]
    rel = np.select([stage < FOOT_FLAT, stage < HEEL_OFF, stage < TOE_OFF], [heel_rocker, np.zeros_like(swing), toe_rocker], swing)
    # The toe is rigid with the foot until heel-off, lies flat on the ground in the toe rocker, then relaxes.
    toe = np.select([q < HEEL_OFF, q < TOE_OFF], [np.zeros_like(q), -pitch], curves.toe_swing(q))
    ankle = rel + placement + (k * STRIDE_LENGTH)[:, None] * Z_AXIS
    return FootPose(ankle=ankle, rotation=_foot_rotation(pitch), toe_extension=toe)


def sole_heights(pose: FootPose) -> tuple[Array, Array, Array]:
    """World heights (F,) of the heel, the ball (under the toe joint) and the toe tip."""
    heel = pose.ankle + quat.rotate(pose.rotation, HEEL)
    ball = pose.ankle + quat.rotate(pose.rotation, BALL)
    toe_rotation = quat.mul(pose.rotation, _rx(-pose.toe_extension))
    tip = pose.ankle + quat.rotate(pose.rotation, TOE_JOINT) + quat.rotate(toe_rotation, TOE_TIP)
    return heel[:, 1], ball[:, 1], tip[:, 1]


def min_toe_clearance(curves: FootCurves) -> float:
    """Lowest height of the ball or toe tip between the early-swing lift and heel strike."""
    q = np.linspace(SWING_LIFT_PHASE, 1.0, 2001)
    _, ball, tip = sole_heights(foot_pose(curves, q, np.array([0.0, ANKLE_HEIGHT, 0.0])))
    return float(min(ball.min(), tip.min()))


def feet_adjacent_phase(curves: FootCurves) -> float:
    """Phase (after the swing foot's own IC) at which its ankle passes the support ankle."""
    q = np.linspace(TOE_OFF, 1.0, 4001)
    z = curves.swing_z(q)
    return float(np.interp(STEP_LENGTH, z, q))  # swing z increases monotonically


@dataclass(frozen=True)
class Pelvis:
    """Hips position (F, 3) and world rotation (F, 4) before the height is fixed, and the bob (F,)."""

    position: Array
    rotation: Array


def pelvis(phase: Array, apex: float) -> Pelvis:
    """The pelvis over stride phases, with its bob centred on height 0 (the height is fitted later)."""
    nadir = NADIR_DELAY
    bob = periodic([(nadir, -BOB / 2), (apex, BOB / 2), (nadir + 0.5, -BOB / 2), (apex + 0.5, BOB / 2)])
    turn = 2.0 * np.pi * phase
    # Sway peaks toward the left (+X) in the left foot's mid stance, the height's apex.
    x = SWAY * np.cos(turn - 2.0 * np.pi * apex)
    # Steady travel, slowest at each apex; SURGE is zero at frame 0 so the Hips start at the origin.
    surge = np.sin(2.0 * turn - 4.0 * np.pi * apex) - np.sin(-4.0 * np.pi * apex)
    z = STRIDE_LENGTH * phase - SURGE * surge
    yaw = -np.radians(PELVIS_YAW) * np.cos(turn)  # negative yaw brings the left hip (+X) forward, as at left IC
    roll = np.radians(PELVIS_LIST) * np.cos(turn - 2.0 * np.pi * LIST_PEAK)  # positive lifts the left side
    rotation = quat.mul(_ry(yaw), quat.mul(_rz(roll), _rx(np.full_like(phase, np.radians(PELVIS_TILT)))))
    return Pelvis(position=np.stack((x, bob(phase % 1.0), z), axis=-1), rotation=rotation)


def _half(q: Array) -> Array:
    """The rotation that, applied twice, is ``q``: splits a correction evenly over two joints."""
    return quat.exp(0.5 * quat.log(q))


def author_walk(fps: int = FPS) -> Clip:
    """The bundled walk: two steps along +Z at ``SPEED``, looping, from the left foot's IC.

    ``fps`` samples the same motion at another rate; the stride must span a whole number of frames
    there (60 fps: 66 frames, 30 fps: 33) so the loop stays exact.
    """
    cycle = round(STRIDE_TIME * fps)
    if cycle < 2 or abs(cycle - STRIDE_TIME * fps) > 1e-9:
        raise ValueError(f"fps: the {STRIDE_TIME:g} s stride must span a whole number of frames, not {STRIDE_TIME * fps:g}")
    skel = skeleton()
    j = skel.index
    frames = cycle + 1  # the last frame repeats the first, two steps further on
    phase = np.arange(frames) / cycle
    curves = foot_curves()
    apex = feet_adjacent_phase(curves) - RIGHT_IC + APEX_DELAY  # FA of the first step: the right foot swings

    # Feet: the left's flat placement sits (1 − FORWARD_BIAS) of a step ahead of the Hips at IC.
    left_z = (1.0 - FORWARD_BIAS) * STEP_LENGTH
    feet = _feet(curves, phase, left_z)

    hips = pelvis(phase, apex)
    hips_pos = hips.position + np.array([0.0, _fit_height(skel, curves, apex, left_z), 0.0])
    rot = quat.identity((frames, skel.num_joints))
    rot[:, j("Hips")] = hips.rotation

    # Spine: the thorax counter-rotates the pelvis and leans a little; the neck and head undo the
    # thorax so the head keeps a constant world orientation. Each correction is split over two joints.
    thorax = quat.mul(_ry(np.radians(THORAX_YAW) * np.cos(2.0 * np.pi * phase)), _rx(np.full(frames, np.radians(TRUNK_LEAN))))
    rot[:, j("Spine")] = rot[:, j("Spine1")] = _half(quat.mul(quat.inv(hips.rotation), thorax))
    rot[:, j("Neck")] = rot[:, j("Head")] = _half(quat.inv(thorax))

    # Arms hang down and swing about the lateral axis (negative X rotation = forward), each one
    # forward while the opposite leg is; the elbow bends more at the front of the swing.
    for side, sign, forward_at in (("Left", 1.0, RIGHT_IC), ("Right", -1.0, 0.0)):
        swing = np.cos(2.0 * np.pi * (phase - forward_at - ARM_LAG))
        hang = _rz(np.full(frames, -sign * np.radians(ARM_HANG)))
        rot[:, j(f"{side}Arm")] = quat.mul(_rx(-np.radians(ARM_SWING) * swing), hang)
        elbow = np.radians(ELBOW_FLEXION + ELBOW_EXTRA * 0.5 * (1.0 + swing))
        rot[:, j(f"{side}ForeArm")] = _ry(-sign * elbow)

    # Legs: two-bone IK from the hip joints onto the authored ankles, knees toward +Z.
    for side, foot in feet.items():
        up, leg, ankle, toe = (j(f"{side}{n}") for n in ("UpLeg", "Leg", "Foot", "ToeBase"))
        hip = hips_pos + quat.rotate(hips.rotation, skel.rest_offsets[up])
        thigh, knee = two_bone_ik(
            hip, foot.ankle, np.zeros(frames), Z_AXIS, hips.rotation, hips.rotation, skel.rest_offsets[leg], skel.rest_offsets[ankle]
        )
        rot[:, up] = quat.mul(quat.inv(hips.rotation), thigh)
        rot[:, leg] = quat.mul(quat.inv(thigh), knee)
        rot[:, ankle] = quat.mul(quat.inv(knee), foot.rotation)
        rot[:, toe] = _rx(-foot.toe_extension)

    return Clip(skeleton=skel, fps=float(fps), rotations=quat.normalize(rot), root_translation=hips_pos)


def _leg_reach(flexion_deg: float) -> float:
    """Hip-to-ankle distance of a leg with this much knee flexion."""
    return float(np.sqrt(THIGH**2 + SHIN**2 + 2.0 * THIGH * SHIN * np.cos(np.radians(flexion_deg))))


def _feet(curves: FootCurves, phase: Array, left_z: float) -> dict[str, FootPose]:
    return {
        "Left": foot_pose(curves, phase, np.array([FOOT_SPREAD, ANKLE_HEIGHT, left_z])),
        "Right": foot_pose(curves, phase - RIGHT_IC, np.array([-FOOT_SPREAD, ANKLE_HEIGHT, left_z + STEP_LENGTH])),
    }


def _fit_height(skel: Skeleton, curves: FootCurves, apex: float, left_z: float) -> float:
    """The highest pelvis offset that keeps every knee at least ``MIN_KNEE_FLEXION`` bent.

    Fitted on a fine phase grid, not the output frames, so every frame rate gets the same motion.
    """
    phase = np.linspace(0.0, 1.0, 2001)
    hips = pelvis(phase, apex)
    reach = _leg_reach(MIN_KNEE_FLEXION)
    limits = []
    for side, foot in _feet(curves, phase, left_z).items():
        hip = hips.position + quat.rotate(hips.rotation, skel.rest_offsets[skel.index(f"{side}UpLeg")])
        d = hip - foot.ankle
        across = np.hypot(d[:, 0], d[:, 2])
        if np.any(across >= reach):
            raise ValueError("legs: the steps are too long for the legs to reach")
        limits.append(foot.ankle[:, 1] - hip[:, 1] + np.sqrt(reach**2 - across**2))
    return float(np.min(limits))


@dataclass(frozen=True)
class GaitEvents:
    """Events measured from a clip of this skeleton, as frame numbers (fractional where interpolated).

    Per step ``s`` (0: left support, 1: right support): ``ic`` initial contact of the support foot,
    ``ot`` opposite toe-off (first frame the other foot is off the ground), ``fa`` feet adjacent
    (the swing ankle passes the support ankle), ``oc`` opposite contact, ``nadir``/``apex`` the
    pelvis's lowest and highest frames. Lengths in metres, speed in m/s.
    """

    ic: tuple[float, float]
    ot: tuple[float, float]
    fa: tuple[float, float]
    oc: tuple[float, float]
    nadir: tuple[float, float]
    apex: tuple[float, float]
    step_length: tuple[float, float]
    speed: float
    bob: float


def foot_contacts(clip: Clip, side: str, tolerance: float = 1e-6) -> NDArray[np.bool_]:
    """(F,) whether the foot touches the ground: its heel point on the floor, or its toe joint at rest height."""
    rot, pos = clip.world()
    foot, toe = clip.skeleton.index(f"{side}Foot"), clip.skeleton.index(f"{side}ToeBase")
    heel = pos[:, foot] + quat.rotate(rot[:, foot], HEEL)
    return (heel[:, 1] < tolerance) | (pos[:, toe, 1] < TOE_HEIGHT + tolerance)


def gait_events(clip: Clip) -> GaitEvents:
    """Measure the two steps' events from ``clip`` (a looped two-step walk starting at left IC)."""
    _, pos = clip.world()
    n = clip.num_frames - 1  # frames in one loop
    contact = {s: foot_contacts(clip, s)[:n] for s in ("Left", "Right")}
    ankle = {s: pos[:, clip.skeleton.index(f"{s}Foot")] for s in ("Left", "Right")}
    hips_y = pos[:, 0, 1]

    def first(mask: NDArray[np.bool_], start: int) -> int:
        # The first frame at or after ``start`` (cyclically) where ``mask`` switches on.
        rolled = np.roll(mask, -start)
        rises = np.nonzero(rolled & ~np.roll(rolled, 1))[0]
        return int((rises[0] + start) % n)

    ic, ot, fa, oc, nadir, apex, lengths = [], [], [], [], [], [], []
    for support, swing in (("Left", "Right"), ("Right", "Left")):
        start = first(contact[support], 0 if support == "Left" else n // 2)
        end = first(contact[swing], start + 1)
        end = end if end > start else end + n
        off = first(~contact[swing], start)
        ahead = ankle[swing][start : end + 1, 2] - ankle[support][start : end + 1, 2]
        cross = int(np.nonzero((ahead[:-1] < 0.0) & (ahead[1:] >= 0.0))[0][0])
        ic.append(float(start))
        oc.append(float(end))
        ot.append(float(off))
        fa.append(start + cross + float(-ahead[cross] / (ahead[cross + 1] - ahead[cross])))
        nadir.append(float(start + np.argmin(hips_y[start:end])))
        apex.append(float(start + np.argmax(hips_y[start:end])))
        # Step length: from one heel strike to the next, both feet in the same pose.
        lengths.append(float(ankle[swing][end, 2] - ankle[support][start, 2]))
    speed = float((pos[-1, 0, 2] - pos[0, 0, 2]) / clip.duration)
    return GaitEvents(
        ic=(ic[0], ic[1]),
        ot=(ot[0], ot[1]),
        fa=(fa[0], fa[1]),
        oc=(oc[0], oc[1]),
        nadir=(nadir[0], nadir[1]),
        apex=(apex[0], apex[1]),
        step_length=(lengths[0], lengths[1]),
        speed=speed,
        bob=float(hips_y.max() - hips_y.min()),
    )


def main() -> None:
    """Write the bundled walk as BVH and GLB into the package data and print its measured gait."""
    from gaitwalk.io.bvh import write_bvh
    from gaitwalk.io.gltf_write import write_glb

    clip = author_walk()
    skel = clip.skeleton
    DATA_DIR.mkdir(parents=True, exist_ok=True)
    write_bvh(clip, DATA_DIR / "walk.bvh", end_sites=end_sites(skel))
    write_glb(clip, DATA_DIR / "walk.glb", animation_name="walk")
    ev = gait_events(clip)
    fps = clip.fps
    print(f"wrote {DATA_DIR / 'walk.bvh'} and {DATA_DIR / 'walk.glb'}: {clip.num_frames} frames at {fps:g} fps")
    for s, name in enumerate(("left support", "right support")):
        cells = [
            f"{label} {f[s] / fps:.3f} s (frame {f[s]:g})" for label, f in (("IC", ev.ic), ("OT", ev.ot), ("FA", ev.fa), ("OC", ev.oc))
        ]
        print(f"step {s + 1} ({name}): " + ", ".join(cells))
        print(f"  pelvis nadir {ev.nadir[s] / fps:.3f} s (frame {ev.nadir[s]:g}), apex {ev.apex[s] / fps:.3f} s (frame {ev.apex[s]:g})")
        print(f"  step length {ev.step_length[s]:.3f} m")
    print(f"speed {ev.speed:.3f} m/s, pelvis vertical excursion {ev.bob * 100:.1f} cm")


if __name__ == "__main__":
    main()
