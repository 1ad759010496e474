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

A profile is either *anchored to the clip* or absolute. Anchored (the default profile): the warps
use flexion, swivel, apex and nadir relative to the profile's own value at the clip's step length,
and :func:`anchor` scales step frequency and shifts double support to pass through the clip's
timing, so at the clip's speed every warp is the identity and the profile only says how the gait
*varies* with speed. Absolute (stylised profiles): the values are targets, compared with what the
clip itself shows, so the style shows at every speed, the clip's own included.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from gaitwalk.gaitlib.hermite import Hermite

GAIT_FUNCTIONS = ("step_frequency", "double_support", "foot_flexion", "pelvic_swivel", "hip_apex", "hip_nadir")


class ProfileError(ValueError):
    """A gait profile that cannot drive the model; ``field`` names the offending key path."""

    def __init__(self, field: str, problem: str) -> None:
        self.field = field
        self.problem = problem
        super().__init__(f"{field}: {problem}")


@dataclass(frozen=True, eq=False)
class GaitProfile:
    """A complete gait profile. Angles in radians, lengths in metres, time in seconds.

    lean_stiffness: spring constant ``k`` (1/s², unit mass) of the critically damped lean spring.
    max_turn_per_step: the largest heading change one step may take (radians); sharper turns are
    spread over the following steps. anchor_to_clip: see the module docstring. Apex and nadir are
    pelvis heights relative to the pelvis's mean height over the cycle.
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

    def __post_init__(self) -> None:
        lo, hi = (float(v) for v in self.speed_range)
        if not (np.isfinite(lo) and np.isfinite(hi) and 0.0 < lo < hi):
            raise ProfileError("speed_range", f"needs 0 < min < max, got [{lo:g}, {hi:g}]")
        object.__setattr__(self, "speed_range", (lo, hi))
        if not (np.isfinite(self.lean_stiffness) and self.lean_stiffness > 0.0):
            raise ProfileError("lean_stiffness", f"must be a positive number, got {self.lean_stiffness:g}")
        if not (0.0 < self.max_turn_per_step <= np.pi):
            raise ProfileError("max_turn_per_step", "must lie in (0, 180] degrees")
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
