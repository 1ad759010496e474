"""The compiled kernel's vector, quaternion and IK code (ckernel/vec.h, ik.h) and its rolling foot (model.h),
against scipy and analytic cases."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from gaitwalk.gaitlib import _kernel, ik, quat


class _Helpers:
    """The kernel's C helpers one call at a time (the module's scalar entry): vectors and
    quaternions in and out as tuples, numbers as floats, the IK as (thigh, knee)."""

    def __getattr__(self, name: str) -> Callable[..., Any]:
        def call(*args: Any) -> Any:
            out = _kernel.scalar(name, tuple(float(x) for a in args for x in np.ravel(a)))
            if name == "two_bone_ik":
                return out[:4], out[4:]
            return out[0] if len(out) == 1 else out

        return call


scalar = _Helpers()

finite = st.floats(-10.0, 10.0, allow_nan=False)
vectors = st.tuples(finite, finite, finite).filter(lambda v: np.linalg.norm(v) > 1e-3)
unit_quats = st.integers(0, 2**31 - 1).map(lambda seed: tuple(Rotation.random(random_state=seed).as_quat()))
angles = st.floats(-np.pi, np.pi)


def same_rotation(a: tuple[float, ...], b: np.ndarray) -> bool:
    return abs(abs(float(np.dot(a, b))) - 1.0) < 1e-10


@settings(max_examples=100, deadline=None)
@given(unit_quats, unit_quats, vectors, vectors)
def test_vector_and_quaternion_arithmetic_matches_scipy(
    a: tuple[float, ...], b: tuple[float, ...], u: tuple[float, ...], v: tuple[float, ...]
) -> None:
    ra, rb = Rotation.from_quat(a), Rotation.from_quat(b)
    assert same_rotation(scalar.qmul(a, b), (ra * rb).as_quat())
    np.testing.assert_allclose(scalar.qrot(a, u), ra.apply(u), atol=1e-12)
    assert same_rotation(scalar.qinv(a), ra.inv().as_quat())
    assert same_rotation(scalar.qnormalize(tuple(2.5 * np.array(a))), np.array(a))
    np.testing.assert_allclose(scalar.cross(u, v), np.cross(u, v), atol=1e-12)
    assert scalar.dot(u, v) == pytest.approx(float(np.dot(u, v)), abs=1e-12)
    assert scalar.norm(u) == pytest.approx(float(np.linalg.norm(u)), rel=1e-14)
    np.testing.assert_allclose(scalar.unit(u), np.array(u) / np.linalg.norm(u), atol=1e-14)
    np.testing.assert_allclose(scalar.add(u, v), np.add(u, v), atol=1e-14)
    np.testing.assert_allclose(scalar.sub(u, v), np.subtract(u, v), atol=1e-14)
    np.testing.assert_allclose(scalar.scale(u, 1.5), 1.5 * np.array(u), atol=1e-14)
    assert scalar.qheading(a) == pytest.approx(float(quat.heading(np.array(a))), abs=1e-10)


@settings(max_examples=100, deadline=None)
@given(vectors, angles, vectors)
def test_axis_angle_and_turns_about_y_match_scipy(axis: tuple[float, ...], angle: float, v: tuple[float, ...]) -> None:
    unit = np.array(axis) / np.linalg.norm(axis)
    assert same_rotation(scalar.qaxis(tuple(unit), angle), Rotation.from_rotvec(unit * angle).as_quat())
    about_y = Rotation.from_rotvec([0.0, angle, 0.0])
    assert same_rotation(scalar.qabout_y(angle), about_y.as_quat())
    np.testing.assert_allclose(scalar.rotate_y(angle, v), about_y.apply(v), atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(finite, finite, st.integers(-4, 4), st.floats(0.5, 2.0))
def test_within_distance_is_hypot_against_the_limit(x: float, z: float, ulps: int, factor: float) -> None:
    """x^2 + z^2 decides only where it is clear of the limit: at and a few ulps either side of
    hypot (libm's, as numpy calls it) and well away from it, the answer is hypot's."""
    distance = float(np.hypot(x, z))
    at = distance
    for _ in range(abs(ulps)):
        at = float(np.nextafter(at, np.inf if ulps > 0 else -np.inf))
    for limit in (at, distance * factor, -at, np.inf, np.nan):
        assert scalar.within_distance(x, z, limit) == float(np.hypot(x, z) <= limit)
    assert scalar.within_distance(np.nan, z, 1.0) == 0.0
    assert scalar.within_distance(np.inf, z, 1e300) == 0.0


@settings(max_examples=100, deadline=None)
@given(vectors, vectors)
@example((0.0, 0.0, -1.0), (0.0, 5.9474187780075494e-09, 1.0))  # nearly opposite: 1 + u.v underflows
def test_between_takes_one_direction_onto_the_other(u: tuple[float, ...], v: tuple[float, ...]) -> None:
    for target in (v, tuple(-np.array(u))):  # any pair, and exactly opposite ones
        q = scalar.qbetween(u, target)
        np.testing.assert_allclose(
            Rotation.from_quat(q).apply(np.array(u) / np.linalg.norm(u)), np.array(target) / np.linalg.norm(target), atol=1e-9
        )


LEG = (np.array([0.02, -0.42, 0.01]), np.array([0.0, -0.40, -0.03]))  # knee offset in the thigh, ankle offset in the knee


def leg_fk(hip: np.ndarray, thigh: tuple[float, ...], knee: tuple[float, ...]) -> tuple[np.ndarray, np.ndarray]:
    knee_pos = hip + Rotation.from_quat(thigh).apply(LEG[0])
    return knee_pos, knee_pos + Rotation.from_quat(knee).apply(LEG[1])


@settings(max_examples=100, deadline=None)
@example((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.0), 0.5, (0.0, 0.0, 1.0), 1.0)  # along forward
@example((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1.0), 0.5, (1.0, 0.0, 0.0), 1.0)  # straight aside, level
@given(unit_quats, unit_quats, st.floats(0.1, 0.8), vectors, st.floats(-1.2, 1.2))
def test_two_bone_ik_reaches_the_target_with_the_swivel_asked(
    thigh_ref: tuple[float, ...], knee_ref: tuple[float, ...], reach: float, direction: tuple[float, ...], swivel: float
) -> None:
    """Inside the leg's reach the ankle lands on the target and the knee at the swivel angle (which
    only means something where the leg is not straight aside at its hip's height, where the swivel's
    reference vanishes: ik.h's swivel_reference); out of it the leg points straight at the target.
    FK is scipy's."""
    hip = np.array([0.1, 0.9, -0.2])
    target = hip + reach * np.array(direction) / np.linalg.norm(direction)
    forward = (0.0, 0.0, 1.0)
    thigh, knee = scalar.two_bone_ik(tuple(hip), tuple(target), swivel, forward, thigh_ref, knee_ref, tuple(LEG[0]), tuple(LEG[1]))
    knee_pos, ankle_pos = leg_fk(hip, thigh, knee)
    full = float(np.linalg.norm(LEG[0]) + np.linalg.norm(LEG[1]))
    if reach < full - 1e-6:
        np.testing.assert_allclose(ankle_pos, target, atol=1e-9)
        if abs(np.dot(target - hip, np.cross((0.0, 1.0, 0.0), forward))) < np.cos(0.1) * reach:
            assert float(ik.swivel_angle(hip, knee_pos, ankle_pos, forward)) == pytest.approx(swivel, abs=1e-7)
    else:
        np.testing.assert_allclose(ankle_pos, hip + full * (target - hip) / reach, atol=1e-6)


@pytest.mark.parametrize("ahead", [-1.0, 1.0])
def test_the_knee_does_not_turn_over_where_the_leg_passes_level_along_forward(ahead: float) -> None:
    """An ankle swept behind (and ahead of) its hip from 60 to 120 degrees from straight down, in
    the leg's sagittal plane at a fixed swivel, moves the knee (scipy's FK) smoothly: forward's part
    normal to the leg, the swivel's reference, vanishes at level and comes back the other way, and
    measured from it alone the knee turned over from below the leg to above it (CesiumMan's, kicked
    back to its hip's height down the made stairs). Below 75 degrees the reference is forward's
    part, as a walk on flat ground has it."""
    hip, forward = np.array([0.1, 0.9, -0.2]), (0.0, 0.0, 1.0)
    knees = []
    for angle in np.radians(np.arange(60.0, 120.01, 0.25)):
        target = hip + 0.5 * np.array([0.0, -np.cos(angle), ahead * np.sin(angle)])
        still = (0.0, 0.0, 0.0, 1.0)
        thigh, knee = scalar.two_bone_ik(tuple(hip), tuple(target), 0.3, forward, still, still, tuple(LEG[0]), tuple(LEG[1]))
        knee_pos, ankle_pos = leg_fk(hip, thigh, knee)
        np.testing.assert_allclose(ankle_pos, target, atol=1e-9)
        knees.append(knee_pos)
    # The knee 0.42 m from the hip, the leg turned 0.25 degrees a sample: 2 mm, and a little for the reference turning.
    assert np.linalg.norm(np.diff(knees, axis=0), axis=1).max() < 0.01


def test_batched_ik_is_the_scalar_ik_per_leg() -> None:
    rng = np.random.default_rng(4)
    n = 32
    hip = rng.normal(size=(n, 3))
    target = hip + rng.normal(scale=0.3, size=(n, 3))
    swivel = rng.uniform(-1, 1, n)
    refs = Rotation.random(2 * n, random_state=5).as_quat().reshape(2, n, 4)
    forward = np.array([0.0, 0.0, 1.0])  # broadcast over the batch
    thigh, knee = ik.two_bone_ik(hip, target, swivel, forward, refs[0], refs[1], LEG[0], LEG[1])
    assert thigh.shape == knee.shape == (n, 4)
    for i in range(n):
        t, k = scalar.two_bone_ik(
            tuple(hip[i]), tuple(target[i]), swivel[i], tuple(forward), tuple(refs[0, i]), tuple(refs[1, i]), tuple(LEG[0]), tuple(LEG[1])
        )
        np.testing.assert_array_equal(thigh[i], t)
        np.testing.assert_array_equal(knee[i], k)


HEEL_CLEAR = 0.004  # the model's heel_clear (prepare's LIFT_HEIGHT)


def _rolled(ankle: np.ndarray, toe: np.ndarray, axis: np.ndarray, delta: float, standing: float) -> tuple[np.ndarray, np.ndarray]:
    out = _kernel.scalar("rolled_foot", (*ankle, 0.0, 0.0, 0.0, 1.0, *toe, *axis, delta, standing, HEEL_CLEAR))
    return np.array(out[:3]), np.array(out[7:])


@settings(max_examples=300, deadline=None)
@given(
    st.floats(0.05, 0.12),  # the height the ankle stands at
    st.floats(0.0, 0.04),  # how far the clip's heel has risen above it
    st.floats(0.08, 0.2),  # ankle to toe along the ground
    st.floats(0.0, 0.05),  # toe joint height
    st.floats(-np.pi, np.pi),  # foot heading
    st.floats(-0.3, 0.3),  # the toe's turn out of the foot's heading (a toe joint off the foot's midline)
    st.floats(-0.4, 0.4),  # flexion
)
def test_a_rolling_foot_keeps_a_lifted_heel_off_the_floor(
    standing: float, rise: float, length: float, toe_y: float, heading: float, splay: float, delta: float
) -> None:
    """rolled_foot (ckernel/model.h) against scipy's rotation about the toe, about the foot's level
    lateral axis (flex_axis; its toe joint may lie off the foot's midline): the toe stays, the foot
    stays rigid and keeps its reach along the axis; where the flexion leaves the heel at least as
    high as the clip's rise or heel_clear (the lower), it is exactly scipy's pitch; elsewhere the
    heel is lowered only toward that, never below it by more than 0.375 mm (a heel prepare's
    cleaning clears by 3.5 mm stays clear of the 3 mm band in which a foot counts as planted; with
    0.75, CMU 131's came down to 2.9 mm as it swept sideways), never above the clip's heel, and
    higher flexion never lowers it."""
    forward = np.array([np.sin(heading), 0.0, np.cos(heading)])
    toward_toe = np.array([np.sin(heading + splay), 0.0, np.cos(heading + splay)])
    toe = np.array([0.3, toe_y, -0.2]) + length * toward_toe
    ankle = np.array([0.3, standing + rise, -0.2])
    axis = np.cross([0.0, 1.0, 0.0], forward)
    pitched = toe + Rotation.from_rotvec(axis * delta).apply(ankle - toe)
    got, got_toe = _rolled(ankle, toe, axis, delta, standing)
    np.testing.assert_array_equal(got_toe, toe)
    assert abs(np.linalg.norm(got - toe) - np.linalg.norm(ankle - toe)) < 1e-12
    assert abs(np.dot(got - toe, axis) - np.dot(ankle - toe, axis)) < 1e-12
    floor = min(rise, HEEL_CLEAR)
    if pitched[1] - standing >= floor:
        np.testing.assert_allclose(got, pitched, atol=1e-12)
    assert got[1] - standing >= floor - 0.000375 - 1e-12
    assert pitched[1] - 1e-12 <= got[1] <= max(ankle[1], pitched[1]) + 1e-12
    assert _rolled(ankle, toe, axis, delta + 1e-3, standing)[0][1] >= got[1] - 1e-12
