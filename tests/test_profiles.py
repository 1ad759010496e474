"""Gait profiles: the default and stylised profiles, and clear errors for broken ones."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitwalk.api import load_canonical_clip
from gaitwalk.gaitlib.model import build_model
from gaitwalk.gaitlib.synthesize import synthesize
from gaitwalk.io.errors import InputError
from gaitwalk.io.profile_file import load_profile, parse_profile
from walk_metrics import planted_drift

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
STYLES = ("brisk", "heavy", "bouncy")
DEFAULT_TEXT = (CONFIGS / "default.yaml").read_text()


@pytest.fixture(scope="module")
def canon():
    return load_canonical_clip()[0]


def measure(canon, profile_name: str, speed: float) -> tuple[float, float, float]:
    """(steps per second, pelvis vertical excursion in m, worst planted drift in m) at ``speed``."""
    model = build_model(canon, load_profile(CONFIGS / f"{profile_name}.yaml"))
    frames = 300
    result = synthesize(model, np.tile([0.0, speed], (1, frames, 1)), 60.0, np.zeros((1, 2)), np.zeros(1))[0]
    switches = np.nonzero(np.diff(result.step[: result.driven_frames]) != 0)[0]
    cadence = (len(switches) - 1) / ((switches[-1] - switches[0]) / 60.0)
    return cadence, float(np.ptp(result.root[120:frames, 1])), planted_drift(result, canon.legs)


def test_default_profile_is_grounded_in_biomechanics() -> None:
    profile = load_profile()
    # Grieve & Gear: stride frequency 0.78 v^0.58 Hz, so about 1.81 steps/s at 1.3 m/s.
    assert profile.step_frequency(1.3) == pytest.approx(2 * 0.78 * 1.3**0.58, rel=0.01)
    # Kirtley: double support 0.284 - 0.070 v of a stride, one such period per step.
    assert profile.double_support(profile.step_frequency(1.3)) == pytest.approx(0.284 - 0.070 * 1.3, abs=0.005)
    assert profile.anchor_to_clip


@pytest.mark.parametrize("name", STYLES)
def test_stylised_profiles_walk_skate_free(canon, name: str) -> None:
    for speed in (0.8, 1.9):
        assert measure(canon, name, speed)[2] < 1e-3


def test_stylised_profiles_look_clearly_different(canon) -> None:
    figures = {name: measure(canon, name, 1.3) for name in ("default", *STYLES)}
    cadence = {name: f[0] for name, f in figures.items()}
    bob = {name: f[1] for name, f in figures.items()}
    # Brisk steps fastest, heavy slowest; bouncy bobs most and heavy sags more than default.
    assert cadence["brisk"] > cadence["default"] * 1.08 > cadence["heavy"] * 1.08
    assert bob["bouncy"] > 2.0 * bob["default"]
    assert bob["heavy"] > 1.2 * bob["default"]
    assert bob["brisk"] < bob["default"]


@pytest.mark.parametrize(
    "edit, where, problem",
    [
        (lambda t: t + "wobble: 3\n", "wobble", "unknown key"),
        (lambda t: t.replace("    - [0.8, 1.45, 0.692]", "    - [0.3, 1.45, 0.692]"), "step_frequency.knots[1]", "must increase"),
        (lambda t: t.replace("lean_stiffness: 30.0", "lean_stiffness: soft"), "lean_stiffness", "finite number"),
        (lambda t: t.replace("    - [0.5, 1.25, 0.667]", "    - [0.5, -1.25, 0.667]"), "step_frequency", "run backwards"),
        (lambda t: t.replace("version: 1", "version: 7"), "version", "unsupported gait profile version"),
        (lambda t: t.replace("    - [1.25, 0.249, -0.105]", "    - [1.25, 0.249]"), "double_support.knots[0]", "[x, value, slope]"),
        (lambda t: t.replace("cadence_downhill: 0.0077", "cadence_downhill: 0.2"), "terrain.cadence_downhill", "must lie in [-0.05, 0.05]"),
        (
            lambda t: t.replace("shortest_uphill_step: 0.7", "shortest_uphill_step: 0.3"),
            "terrain.shortest_uphill_step",
            "must lie in [0.5, 1]",
        ),
    ],
)
def test_broken_profiles_name_the_line_and_key(edit, where: str, problem: str) -> None:
    with pytest.raises(InputError) as info:
        parse_profile(edit(DEFAULT_TEXT), "broken.yaml")
    message = info.value.line()
    assert message.startswith("broken.yaml:line ")
    assert where in message and problem in message


# --- bodies of another size (dynamic similarity) ---------------------------------------------


def test_a_profile_carried_to_other_legs_is_dynamically_similar() -> None:
    """At equal Froude number a body r times as long steps 1/sqrt(r) as often, r times as far,
    with the same double-support fraction, flexion and swivel and r times the pelvis excursion."""
    from gaitwalk.gaitlib.profile import for_leg_length

    profile = load_profile()
    assert for_leg_length(profile, profile.leg_length).step_frequency(1.3) == pytest.approx(profile.step_frequency(1.3))
    for r in (0.5, 0.64, 1.6):
        body = for_leg_length(profile, profile.leg_length * r)
        v = np.linspace(0.6, 1.9, 7)
        u = v * np.sqrt(r)  # the same Froude number on the new legs
        np.testing.assert_allclose(body.step_frequency(u), profile.step_frequency(v) / np.sqrt(r), rtol=1e-12)
        np.testing.assert_allclose(body.step_length(u), r * profile.step_length(v), rtol=1e-12)
        f = profile.step_frequency(v)
        np.testing.assert_allclose(body.double_support(f / np.sqrt(r)), profile.double_support(f), rtol=1e-12)
        lengths = profile.step_length(v)
        np.testing.assert_allclose(body.foot_flexion(r * lengths), profile.foot_flexion(lengths), rtol=1e-12)
        np.testing.assert_allclose(body.hip_nadir(r * lengths), r * profile.hip_nadir(lengths), rtol=1e-12)
        assert body.speed_range == pytest.approx(tuple(np.array(profile.speed_range) * np.sqrt(r)))


def _scaled_clip(canon, r: float):
    """``canon`` as a body r times as long walking dynamically alike: lengths times r, times sqrt(r)."""
    from dataclasses import replace as dc_replace

    from gaitwalk.gaitlib.skeleton import Clip, Skeleton

    clip, skel = canon.clip, canon.clip.skeleton
    body = Skeleton(skel.names, skel.parents, skel.rest_offsets * r, skel.rest_rotations)
    jt = None if clip.joint_translations is None else clip.joint_translations * r
    moving = Clip(body, clip.fps / np.sqrt(r), clip.rotations, clip.root_translation * r, jt)
    return dc_replace(canon, clip=moving, events=canon.events * np.sqrt(r), pelvis_extremes=canon.pelvis_extremes * np.sqrt(r))


def _gait_at(model, speed: float) -> tuple[float, float]:
    """(steps per second, metres per step) of steady walking at ``speed``."""
    fps = 60.0
    frames = 480
    result = synthesize(model, np.tile([0.0, speed], (1, frames, 1)), fps, np.zeros((1, 2)), np.zeros(1))[0]
    switches = np.nonzero(np.diff(result.step[: result.driven_frames]) != 0)[0]
    seconds = (switches[-1] - switches[2]) / fps
    return (len(switches) - 3) / seconds, speed * seconds / (len(switches) - 3)


def test_a_smaller_body_takes_quicker_shorter_steps_at_every_speed(canon) -> None:
    """The bundled walk and the same walk on a body 0.64 times as long, dynamically alike: at
    corresponding speeds (0.8x) the small one steps 1.25x as often and 0.64x as far, at every
    speed and not only the clip's own, rather than crouching to take the big one's steps."""
    profile = load_profile()
    big, small = build_model(canon, profile), build_model(_scaled_clip(canon, 0.64), profile)
    for v in (0.9, 1.3, 1.7):
        (f_big, l_big), (f_small, l_small) = _gait_at(big, v), _gait_at(small, 0.8 * v)
        assert f_small / f_big == pytest.approx(1.25, rel=0.02), v
        assert l_small / l_big == pytest.approx(0.64, rel=0.02), v


def test_steps_longer_than_the_legs_take_become_quicker_steps(canon) -> None:
    """A profile that strides long (half the default cadence) asks at 1.8 m/s for steps longer
    than the bundled walk's legs can take: the walker keeps them at the longest it can and steps
    quicker, and its pelvis stays within 3 cm of the clip's lowest instead of sinking."""
    text = DEFAULT_TEXT.replace("- [0.5, 1.25, 0.667]", "- [0.5, 0.625, 0.333]").replace("- [0.8, 1.45, 0.692]", "- [0.8, 0.725, 0.346]")
    text = text.replace("- [1.3, 1.81, 0.731]", "- [1.3, 0.905, 0.365]").replace("- [2.0, 2.33, 0.743]", "- [2.0, 1.165, 0.372]")
    text = text.replace("anchor_to_clip: true", "anchor_to_clip: false")
    model = build_model(canon, parse_profile(text))
    assert model.stride_speed < 1.8
    cadence, length = _gait_at(model, 1.8)
    assert length == pytest.approx(float(model.max_step_length.mean()), rel=0.03)
    assert cadence == pytest.approx(1.8 / length, rel=0.01)
    fps, frames = 60.0, 480
    result = synthesize(model, np.tile([0.0, 1.8], (1, frames, 1)), fps, np.zeros((1, 2)), np.zeros(1))[0]
    pelvis = result.clip.world()[1][:, canon.pelvis, 1]  # as solved (the root output is before the reach's drop)
    assert pelvis.min() >= canon.root_position[:, 1].min() - 0.03
