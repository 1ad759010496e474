"""The six gait functions of the paper (section 3.1) and the other knobs of a gait profile.

Each gait function is an artist-editable Hermite curve (knots of value and slope):

================  ===================  ============================================
function          of                   value
================  ===================  ============================================
step_frequency    speed (m/s)          steps per second (reading notes 1: *step*)
double_support    step frequency (Hz)  fraction of a step in double support (IC→OT)
foot_flexion      step length (m)      foot pitch at toe-off (radians)
pelvic_swivel     step length (m)      amplitude of the pelvis yaw (radians)
hip_apex          step length (m)      pelvis height at its apex (m)
hip_nadir         step length (m)      pelvis height at its nadir (m)
================  ===================  ============================================

Step length is ``l = v / F_f(v)`` (reading notes 1).

A profile describes a body of leg length ``leg_length`` (hip to ankle; an adult's 0.85 m by
default). :func:`for_leg_length` carries it to another body by dynamic similarity (Alexander and
Jayes 1983: bodies of different size walk alike at equal Froude number ``v² / (g L)``): speeds and
step frequencies scale with ``sqrt(L)`` and ``1 / sqrt(L)``, step lengths and pelvis heights with
``L``, angles not at all, so a child-sized character takes quicker, shorter steps at the same
speed rather than crouching to reach an adult's.

A profile is either *anchored to the clip* or absolute. Anchored (the default profile): the warps
use flexion, swivel, apex and nadir relative to the profile's own value at the clip's step length,
and :func:`anchor` scales step frequency and shifts double support to pass through the clip's
timing, so at the clip's speed every warp is the identity and the profile only says how the gait
*varies* with speed. Absolute (stylised profiles): the values are targets, compared with what the
clip itself shows, so the style shows at every speed, the clip's own included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from gaitwalk.gaitlib.hermite import Hermite

GAIT_FUNCTIONS = ("step_frequency", "double_support", "foot_flexion", "pelvic_swivel", "hip_apex", "hip_nadir")
# An adult's hip-to-ankle length (m): the body a profile describes unless it says otherwise.
REFERENCE_LEG_M = 0.85
# Starting and stopping (m/s², configs/default.yaml gives the sources): how fast a walker from
# standing reaches its speed, and how hard it may brake to stand.
MAX_ACCELERATION = 1.2
MAX_DECELERATION = 2.0


class ProfileError(ValueError):
    """A gait profile that cannot drive the model; ``field`` names the offending key path."""

    def __init__(self, field: str, problem: str) -> None:
        self.field = field
        self.problem = problem
        super().__init__(f"{field}: {problem}")


@dataclass(frozen=True)
class GroundResponse:
    """How the walk takes uneven ground (``--terrain``; the kernel's ``terrain.c``).

    pelvis_stiffness: ``k`` (1/s², unit mass) of the critically damped filter that carries the
    pelvis over the ground height of the feet bearing the body. heel_lift_ratio: where a planted
    leg cannot reach its foot, the share of the shortfall taken by lifting that foot's heel rather
    than dropping the pelvis (UE5 Foot Placement's HeelLiftRatio: 1 lifts the heel first, 0 drops
    the hips first). lean_uphill, lean_downhill: trunk lean per unit of slope angle, forward going
    up and back going down (radians per radian). cadence_uphill, cadence_downhill: the step
    frequency's relative change per radian of slope climbed or descended (positive: quicker steps);
    the path sets the speed, so the steps shorten as the cadence rises. The kernel holds the slope
    at 9 degrees beyond it, the steepest grade the defaults were measured on. shortest_uphill_step:
    the shortest an uphill step may be made, as a fraction of its length on flat ground, for a clip
    whose legs cannot reach a trailing foot on the lower ground behind (a step no longer than its
    legs reach, quicker at the path's speed); 1 keeps the cadence settings' step lengths.
    """

    pelvis_stiffness: float = 30.0
    heel_lift_ratio: float = 0.5
    lean_uphill: float = 0.4
    lean_downhill: float = 0.15
    cadence_uphill: float = 0.0
    cadence_downhill: float = math.degrees(0.0077)
    shortest_uphill_step: float = 0.7

    def __post_init__(self) -> None:
        if not (np.isfinite(self.pelvis_stiffness) and self.pelvis_stiffness > 0.0):
            raise ProfileError("terrain.pelvis_stiffness", f"must be a positive number, got {self.pelvis_stiffness:g}")
        if not 0.0 <= self.heel_lift_ratio <= 1.0:
            raise ProfileError("terrain.heel_lift_ratio", f"must lie in [0, 1], got {self.heel_lift_ratio:g}")
        for name in ("lean_uphill", "lean_downhill"):
            if not -2.0 <= getattr(self, name) <= 2.0:
                raise ProfileError(f"terrain.{name}", f"must lie in [-2, 2] degrees per degree of slope, got {getattr(self, name):g}")
        for name in ("cadence_uphill", "cadence_downhill"):
            per_degree = math.radians(getattr(self, name))
            if not -0.05 <= per_degree <= 0.05:
                raise ProfileError(f"terrain.{name}", f"must lie in [-0.05, 0.05] per degree of slope, got {per_degree:g}")
        if not 0.5 <= self.shortest_uphill_step <= 1.0:
            got = self.shortest_uphill_step
            raise ProfileError("terrain.shortest_uphill_step", f"must lie in [0.5, 1] of the flat-ground step, got {got:g}")


@dataclass(frozen=True, eq=False)
class GaitProfile:
    """A complete gait profile. Angles in radians, lengths in metres, time in seconds.

    lean_stiffness: spring constant ``k`` (1/s², unit mass) of the critically damped lean spring.
    max_turn_per_step: the largest heading change one step may take (radians); sharper turns are
    spread over the following steps. anchor_to_clip: see the module docstring. Apex and nadir are
    pelvis heights relative to the pelvis's mean height over the cycle. leg_length: the hip-to-ankle
    length (m) of the body the curves describe. max_acceleration, max_deceleration (m/s²): how fast
    a walker from standing reaches its speed, and how hard it brakes to stand (accelerations are
    alike at equal Froude number for every body size, so they are not scaled). stand_idle: a
    standing walker sways its weight and breathes, rather than standing exactly still. ground: how
    it walks on uneven ground.
    """

    name: str
    speed_range: tuple[float, float]
    lean_stiffness: float
    max_turn_per_step: float
    step_frequency: Hermite
    double_support: Hermite
    foot_flexion: Hermite
    pelvic_swivel: Hermite
    hip_apex: Hermite
    hip_nadir: Hermite
    anchor_to_clip: bool = True
    leg_length: float = REFERENCE_LEG_M
    ground: GroundResponse = GroundResponse()
    max_acceleration: float = MAX_ACCELERATION
    max_deceleration: float = MAX_DECELERATION
    stand_idle: bool = False

    def __post_init__(self) -> None:
        lo, hi = (float(v) for v in self.speed_range)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
            raise ProfileError("speed_range", f"needs 0 < min < max, got [{lo:g}, {hi:g}]")
        object.__setattr__(self, "speed_range", (lo, hi))
        if not (np.isfinite(self.lean_stiffness) and self.lean_stiffness > 0.0):
            raise ProfileError("lean_stiffness", f"must be a positive number, got {self.lean_stiffness:g}")
        if not (0.0 < self.max_turn_per_step <= np.pi):
            raise ProfileError("max_turn_per_step", "must lie in (0, 180] degrees")
        for name in ("max_acceleration", "max_deceleration"):
            value = getattr(self, name)
            if not (np.isfinite(value) and 0.1 <= value <= 10.0):
                raise ProfileError(name, f"must be an acceleration from 0.1 to 10 m/s², got {value:g}")
        if not (np.isfinite(self.leg_length) and 0.05 <= self.leg_length <= 10.0):
            raise ProfileError("leg_length", f"must be a length in metres from 0.05 to 10, got {self.leg_length:g}")
        speeds = np.linspace(lo, hi, 64)
        freq = self.step_frequency(speeds)
        if np.any(freq <= 0.0):
            bad = speeds[np.argmax(freq <= 0.0)]
            raise ProfileError(
                "step_frequency",
                f"must stay positive over the speed range (it is {self.step_frequency(bad):.3g} at {bad:.3g} m/s): "
                "the time warp would run backwards",
            )
        ds = self.double_support(freq)
        if np.any(ds <= 0.0) or np.any(ds >= 0.6):
            bad = freq[np.argmax((ds <= 0.0) | (ds >= 0.6))]
            raise ProfileError(
                "double_support",
                f"must stay in (0, 0.6) of a step over the speed range (it is {self.double_support(bad):.3g} at {bad:.3g} steps/s)",
            )
        lengths = speeds / freq
        for name in ("foot_flexion", "pelvic_swivel"):
            if np.any(getattr(self, name)(lengths) < 0.0):
                raise ProfileError(name, "must not go negative over the step lengths of the speed range")

    def clamp_speed(self, speed: np.ndarray) -> np.ndarray:
        return np.clip(speed, *self.speed_range)

    def step_length(self, speed: np.ndarray) -> np.ndarray:
        return speed / self.step_frequency(speed)


def anchor(profile: GaitProfile, clip_speed: float, clip_step_frequency: float, clip_double_support: float) -> GaitProfile:
    """The profile whose timing passes through the clip's own step frequency and double support.

    Both are scaled, not shifted, so they keep their shape and stay positive whatever the clip.
    """
    freq = profile.step_frequency
    ratio = clip_step_frequency / float(freq(clip_speed))
    ds = profile.double_support
    ds_ratio = clip_double_support / float(ds(clip_step_frequency))
    return replace(
        profile,
        step_frequency=Hermite(freq.t, freq.x * ratio, freq.dx * ratio),
        double_support=Hermite(ds.t, ds.x * ds_ratio, ds.dx * ds_ratio),
    )


def _scaled(curve: Hermite, x_scale: float, y_scale: float) -> Hermite:
    """The curve ``y_scale * curve(x / x_scale)``."""
    return Hermite(curve.t * x_scale, curve.x * y_scale, curve.dx * (y_scale / x_scale))


def for_leg_length(profile: GaitProfile, leg_length: float) -> GaitProfile:
    """``profile`` carried to a body of hip-to-ankle length ``leg_length`` (m) by dynamic
    similarity (see the module docstring): at the same Froude number the new body's step frequency
    is the old one's times ``sqrt(L0 / L)``, its double support the same fraction, its step
    length, flexion, swivel and pelvis heights those of the old one's at ``L0 / L`` times the step
    length (heights times ``L / L0``), its speed range and lean spring's frequency scaled alike."""
    ratio = float(leg_length) / profile.leg_length
    if not (np.isfinite(ratio) and ratio > 0.0):
        raise ValueError(f"leg_length: must be a positive length, got {leg_length!r}")
    speed = np.sqrt(ratio)  # speeds (and 1 / frequencies) scale with sqrt(L)
    lo, hi = profile.speed_range
    return replace(
        profile,
        speed_range=(lo * speed, hi * speed),
        lean_stiffness=profile.lean_stiffness / ratio,
        step_frequency=_scaled(profile.step_frequency, speed, 1.0 / speed),
        double_support=_scaled(profile.double_support, 1.0 / speed, 1.0),
        foot_flexion=_scaled(profile.foot_flexion, ratio, 1.0),
        pelvic_swivel=_scaled(profile.pelvic_swivel, ratio, 1.0),
        hip_apex=_scaled(profile.hip_apex, ratio, ratio),
        hip_nadir=_scaled(profile.hip_nadir, ratio, ratio),
        leg_length=float(leg_length),
        ground=replace(profile.ground, pelvis_stiffness=profile.ground.pelvis_stiffness / ratio),
    )
