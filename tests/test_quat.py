"""Quaternion helpers against scipy's Rotation (xyzw, scalar last), batched and one at a time."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation, Slerp

from gaitwalk.gaitlib import quat

RNG = np.random.default_rng(3)
Q = Rotation.random(64, random_state=11).as_quat()
P = Rotation.random(64, random_state=12).as_quat()
V = RNG.normal(size=(64, 3))


def same_rotation(a: np.ndarray, b: np.ndarray, tol: float = 1e-10) -> bool:
    """q and -q are the same rotation."""
    return bool(np.all(np.abs(np.abs(np.sum(a * b, axis=-1)) - 1.0) < tol))


def test_mul_matches_scipy_composition() -> None:
    assert same_rotation(quat.mul(Q, P), (Rotation.from_quat(Q) * Rotation.from_quat(P)).as_quat())


def test_rotate_matches_scipy_apply() -> None:
    np.testing.assert_allclose(quat.rotate(Q, V), Rotation.from_quat(Q).apply(V), atol=1e-12)


def test_inverse() -> None:
    assert same_rotation(quat.inv(Q), Rotation.from_quat(Q).inv().as_quat())
    np.testing.assert_allclose(quat.rotate(quat.mul(quat.inv(Q), Q), V), V, atol=1e-12)


def test_rotvec_exp_log_match_scipy() -> None:
    rotvec = Rotation.from_quat(Q).as_rotvec()
    assert same_rotation(quat.from_rotvec(rotvec), Q)
    np.testing.assert_allclose(quat.to_rotvec(Q), rotvec, atol=1e-10)
    # log takes the short arc, so exp(log(q)) is q on the w >= 0 hemisphere.
    np.testing.assert_allclose(quat.exp(quat.log(Q)), Q * np.sign(Q[:, 3:4]), atol=1e-12)


def test_tiny_rotations_stay_accurate() -> None:
    tiny = np.array([[1e-12, -2e-12, 3e-12], [0.0, 0.0, 0.0]])
    assert same_rotation(quat.from_rotvec(tiny), Rotation.from_rotvec(tiny).as_quat(), tol=1e-15)
    np.testing.assert_allclose(quat.to_rotvec(quat.from_rotvec(tiny)), tiny, atol=1e-20)


def test_slerp_matches_scipy() -> None:
    t = np.linspace(0.0, 1.0, 9)
    for a, b in zip(Q[:8], P[:8], strict=True):
        ours = quat.slerp(np.broadcast_to(a, (9, 4)), np.broadcast_to(b, (9, 4)), t)
        theirs = Slerp([0.0, 1.0], Rotation.from_quat([a, b]))(t).as_quat()
        assert same_rotation(ours, theirs, tol=1e-9)


def test_matrix_round_trip_matches_scipy() -> None:
    np.testing.assert_allclose(quat.to_matrix(Q), Rotation.from_quat(Q).as_matrix(), atol=1e-12)
    assert same_rotation(quat.from_matrix(Rotation.from_quat(Q).as_matrix()), Q)
    # Near-180-degree rotations exercise every branch of the matrix conversion.
    flips = Rotation.from_rotvec(np.pi * np.eye(3) * (1 - 1e-9)).as_matrix()
    assert same_rotation(quat.from_matrix(flips), Rotation.from_matrix(flips).as_quat(), tol=1e-8)


def test_between_takes_u_onto_v() -> None:
    u = RNG.normal(size=(64, 3))
    v = RNG.normal(size=(64, 3))
    v[0] = -u[0]  # opposite directions
    v[1] = u[1] * 3.0  # the same direction
    got = quat.rotate(quat.between(u, v), u / np.linalg.norm(u, axis=1, keepdims=True))
    np.testing.assert_allclose(got, v / np.linalg.norm(v, axis=1, keepdims=True), atol=1e-9)
    # Shortest: its angle is the angle between u and v.
    cos = np.sum(u * v, axis=1) / np.linalg.norm(u, axis=1) / np.linalg.norm(v, axis=1)
    np.testing.assert_allclose(quat.angle(quat.between(u, v)), np.arccos(np.clip(cos, -1, 1)), atol=1e-7)


def test_unroll_makes_neighbours_share_a_hemisphere() -> None:
    path = Slerp([0.0, 1.0], Rotation.from_quat([Q[0], P[0]]))(np.linspace(0.0, 1.0, 50)).as_quat()
    flipped = path * np.where(RNG.random(50) < 0.5, -1.0, 1.0)[:, None]
    unrolled = quat.unroll(flipped)
    assert np.all(np.sum(unrolled[1:] * unrolled[:-1], axis=1) > 0.0)
    assert same_rotation(unrolled, path)


def test_heading_and_about_y() -> None:
    angles = np.linspace(-3.0, 3.0, 13)
    np.testing.assert_allclose(quat.heading(quat.about_y(angles)), angles, atol=1e-12)
    # +Z turns toward +X for a positive heading (the character's left).
    np.testing.assert_allclose(quat.rotate(quat.about_y(np.pi / 2), [0.0, 0.0, 1.0]), [1.0, 0.0, 0.0], atol=1e-12)


def test_one_axis_many_angles_broadcasts() -> None:
    q = quat.from_axis_angle(np.array([0.0, 0.0, 1.0]), np.linspace(0, 1, 5))
    assert q.shape == (5, 4)
    assert same_rotation(q, Rotation.from_rotvec(np.outer(np.linspace(0, 1, 5), [0, 0, 1])).as_quat())


unit_quats = (
    arrays(np.float64, (4,), elements=st.floats(-1.0, 1.0)).filter(lambda a: np.linalg.norm(a) > 0.1).map(lambda a: a / np.linalg.norm(a))
)


@settings(max_examples=200, deadline=None)
@given(unit_quats, unit_quats, arrays(np.float64, (3,), elements=st.floats(-10.0, 10.0)))
def test_batched_equals_single(a: np.ndarray, b: np.ndarray, v: np.ndarray) -> None:
    """Every helper on a batch gives what it gives on each item alone."""
    batch_a = np.stack([a, b, a])
    batch_b = np.stack([b, a, a])
    batch_v = np.stack([v, -v, 2 * v])
    for i in range(3):
        np.testing.assert_allclose(quat.mul(batch_a, batch_b)[i], quat.mul(batch_a[i], batch_b[i]), atol=1e-15)
        np.testing.assert_allclose(quat.rotate(batch_a, batch_v)[i], quat.rotate(batch_a[i], batch_v[i]), atol=1e-13)
        np.testing.assert_allclose(quat.slerp(batch_a, batch_b, 0.3)[i], quat.slerp(batch_a[i], batch_b[i], 0.3), atol=1e-12)
        np.testing.assert_allclose(quat.log(batch_a)[i], quat.log(batch_a[i]), atol=1e-15)
    assert same_rotation(quat.mul(a, b), (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat(), tol=1e-9)


@pytest.mark.parametrize("shape", [(), (7,), (3, 5)])
def test_identity_shapes(shape: tuple[int, ...]) -> None:
    q = quat.identity(shape)
    assert q.shape == (*shape, 4)
    np.testing.assert_allclose(quat.rotate(q, np.ones((*shape, 3))), np.ones((*shape, 3)))


EULER_ORDERS = ["".join(p) for n in (1, 2, 3) for p in itertools.permutations("XYZ", n)]


@pytest.mark.parametrize("axes", EULER_ORDERS)
def test_from_euler_is_scipys_bit_for_bit(axes: str) -> None:
    # The BVH reader decodes every channel with it: its clips (and the goldens) were scipy's.
    rng = np.random.default_rng(EULER_ORDERS.index(axes))
    angles = rng.uniform(-4 * np.pi, 4 * np.pi, size=(5000, len(axes)))
    # Exact zeros of both signs and quarter turns, as BVH files hold them (-0.000000, 90.000000).
    special = rng.random(angles.shape) < 0.4
    angles[special] = rng.choice(np.deg2rad([0.0, -0.0, 90.0, -90.0, 180.0, -180.0, 360.0]), size=int(special.sum()))
    ours = quat.from_euler(axes, angles)
    theirs = Rotation.from_euler(axes, angles).as_quat()
    # Compared as bit patterns, so a zero's sign counts too.
    np.testing.assert_array_equal(ours.view(np.int64), theirs.view(np.int64))
    assert quat.from_euler(axes, angles[7]).view(np.int64).tolist() == theirs[7].view(np.int64).tolist()


def test_cross_is_numpys_bit_for_bit() -> None:
    rng = np.random.default_rng(5)
    for a_shape, b_shape in [((3,), (3,)), ((40, 3), (3,)), ((3,), (7, 5, 3)), ((6, 1, 3), (1, 4, 3))]:
        a = rng.normal(size=a_shape) * 10.0 ** rng.uniform(-5, 5, size=a_shape)
        b = np.where(rng.random(b_shape) < 0.3, -0.0, rng.normal(size=b_shape))
        ours, theirs = quat.cross(a, b), np.cross(a, b)
        assert ours.shape == theirs.shape
        np.testing.assert_array_equal(ours.view(np.int64), theirs.view(np.int64))
