"""Vectorised unit-quaternion helpers.

Every function takes and returns arrays of shape ``(..., 4)`` in **xyzw** order (vectors are
``(..., 3)``) and broadcasts over the leading axes, so one call handles a frame, a clip or a crowd.
Rotations act on column vectors: ``rotate(q, v)`` is ``R(q) @ v`` and ``mul(a, b)`` applies ``b``
first, then ``a``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

_EPS = 1e-12


def identity(shape: tuple[int, ...] = ()) -> Array:
    """Identity quaternions of the given leading shape."""
    q = np.zeros((*shape, 4))
    q[..., 3] = 1.0
    return q


def normalize(q: ArrayLike) -> Array:
    q = np.asarray(q, dtype=np.float64)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def mul(a: ArrayLike, b: ArrayLike) -> Array:
    """Hamilton product ``a * b`` (rotate by ``b``, then by ``a``)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    ax, ay, az, aw = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bx, by, bz, bw = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        (
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz,
        ),
        axis=-1,
    )


def inv(q: ArrayLike) -> Array:
    """Inverse of a unit quaternion (its conjugate)."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([-1.0, -1.0, -1.0, 1.0])


def cross(a: ArrayLike, b: ArrayLike) -> Array:
    """Cross products of 3-vectors (..., 3), broadcast: ``np.cross`` bit for bit (each component
    formed in its order), without its axis handling, which takes most of its time on a few vectors."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def rotate(q: ArrayLike, v: ArrayLike) -> Array:
    """Rotate vectors ``v`` (..., 3) by unit quaternions ``q`` (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u = q[..., :3]
    w = q[..., 3:4]
    t = 2.0 * cross(u, v)
    return v + w * t + cross(u, t)


def from_axis_angle(axis: ArrayLike, angle: ArrayLike) -> Array:
    """Rotation of ``angle`` radians about the (unit) ``axis``; both broadcast."""
    axis = np.asarray(axis, dtype=np.float64)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    vec = axis * np.sin(half)
    # Broadcast w to the vector's leading shape only: one axis with many angles gives (..., 4).
    return np.concatenate((vec, np.broadcast_to(np.cos(half), (*vec.shape[:-1], 1))), axis=-1)


def from_euler(axes: str, angles: ArrayLike) -> Array:
    """Rotation of intrinsic Euler ``angles`` (..., len(axes)) radians about ``axes`` ("ZXY": R =
    Rz·Rx·Ry, each turn about the axes the turns before it moved), as BVH channels mean them.

    Bit for bit scipy's ``Rotation.from_euler`` with the same upper-case axes: each turn about one
    axis has exact zeros off that axis, so every product term is formed and summed as scipy does.
    """
    angles = np.asarray(angles, dtype=np.float64)
    turns = []
    for k, name in enumerate(axes):
        turn = np.zeros((*angles.shape[:-1], 4))
        turn[..., 3] = np.cos(0.5 * angles[..., k])
        turn[..., "XYZ".index(name)] = np.sin(0.5 * angles[..., k])
        turns.append(turn)
    q = turns[0]
    for turn in turns[1:]:
        q = mul(q, turn)
    return q


def exp(v: ArrayLike) -> Array:
    """Quaternion exponential of a pure quaternion ``v`` (..., 3): ``exp(v) = (sin|v| v/|v|, cos|v|)``.

    ``exp(0.5 * rotvec)`` is the rotation of the rotation vector ``rotvec``.
    """
    v = np.asarray(v, dtype=np.float64)
    half = np.linalg.norm(v, axis=-1, keepdims=True)
    # sin(x)/x with its Taylor limit near zero keeps exp smooth through the identity.
    small = half < 1e-8
    safe = np.where(small, 1.0, half)
    sinc = np.where(small, 1.0 - half**2 / 6.0, np.sin(safe) / safe)
    return np.concatenate((v * sinc, np.cos(half)), axis=-1)


def log(q: ArrayLike) -> Array:
    """Quaternion logarithm (..., 3) of unit ``q``: half the rotation vector, on the short arc."""
    q = np.asarray(q, dtype=np.float64)
    q = np.where(q[..., 3:4] < 0.0, -q, q)
    vec = q[..., :3]
    s = np.linalg.norm(vec, axis=-1, keepdims=True)
    half = np.arctan2(s, q[..., 3:4])
    small = s < 1e-8
    scale = np.where(small, 1.0, half / np.where(small, 1.0, s))
    return vec * scale


def to_rotvec(q: ArrayLike) -> Array:
    return 2.0 * log(q)


def from_rotvec(v: ArrayLike) -> Array:
    return exp(0.5 * np.asarray(v, dtype=np.float64))


def slerp(a: ArrayLike, b: ArrayLike, t: ArrayLike) -> Array:
    """Spherical interpolation from ``a`` (t=0) to ``b`` (t=1) along the shorter arc."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0.0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin_theta = np.sin(theta)
    near = sin_theta < 1e-6
    safe = np.where(near, 1.0, sin_theta)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    return normalize(wa * a + wb * b)


def unroll(q: ArrayLike, axis: int = 0) -> Array:
    """Flip signs along ``axis`` (time) so consecutive quaternions lie in the same hemisphere."""
    q = np.moveaxis(np.array(q, dtype=np.float64), axis, 0)
    dots = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumprod(np.where(dots < 0.0, -1.0, 1.0), axis=0)
    q[1:] *= flips[..., None]
    return np.moveaxis(q, 0, axis)


def to_matrix(q: ArrayLike) -> Array:
    """Rotation matrices (..., 3, 3) acting on column vectors."""
    q = np.asarray(q, dtype=np.float64)
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        (
            np.stack((1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)), -1),
            np.stack((2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)), -1),
            np.stack((2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)), -1),
        ),
        axis=-2,
    )


def from_matrix(m: ArrayLike) -> Array:
    """Unit quaternions from rotation matrices (..., 3, 3), numerically stable on every branch."""
    m = np.asarray(m, dtype=np.float64)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    candidates = np.stack(
        (
            np.stack((1 + m00 - m11 - m22, m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0], m[..., 2, 1] - m[..., 1, 2]), -1),
            np.stack((m[..., 0, 1] + m[..., 1, 0], 1 - m00 + m11 - m22, m[..., 1, 2] + m[..., 2, 1], m[..., 0, 2] - m[..., 2, 0]), -1),
            np.stack((m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1], 1 - m00 - m11 + m22, m[..., 1, 0] - m[..., 0, 1]), -1),
            np.stack((m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1], 1 + trace), -1),
        ),
        axis=-2,
    )
    # Pick the branch with the largest diagonal term: it has the largest, best-conditioned norm.
    choice = np.argmax(np.stack((m00, m11, m22, trace), -1), axis=-1)
    q = np.take_along_axis(candidates, choice[..., None, None], axis=-2)[..., 0, :]
    return normalize(q)


def between(u: ArrayLike, v: ArrayLike) -> Array:
    """Shortest rotation taking direction ``u`` onto direction ``v`` (both (..., 3), any length)."""
    u = np.asarray(u, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    u = u / np.linalg.norm(u, axis=-1, keepdims=True)
    v = v / np.linalg.norm(v, axis=-1, keepdims=True)
    c = cross(u, v)
    d = np.sum(u * v, axis=-1, keepdims=True)
    q = np.concatenate((c, 1.0 + d), axis=-1)
    # Opposite directions: any axis perpendicular to u works; take the one least aligned with u.
    opposite = (1.0 + d[..., 0]) < 1e-9
    if np.any(opposite):
        helper = np.where(np.abs(u[..., :1]) < 0.9, [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
        perp = cross(u, helper)
        q = np.where(opposite[..., None], np.concatenate((perp, np.zeros_like(d)), -1), q)
    return normalize(q)


def about_y(angle: ArrayLike) -> Array:
    """Rotation about the vertical (+Y) axis by ``angle`` radians (heading)."""
    return from_axis_angle(np.array([0.0, 1.0, 0.0]), angle)


def heading(q: ArrayLike) -> Array:
    """Heading angle (radians about +Y) of the forward axis +Z after rotation by ``q``."""
    f = rotate(q, np.array([0.0, 0.0, 1.0]))
    return np.arctan2(f[..., 0], f[..., 2])


def angle(q: ArrayLike) -> Array:
    """Rotation angle in radians, in [0, pi]."""
    q = np.asarray(q, dtype=np.float64)
    return 2.0 * np.arctan2(np.linalg.norm(q[..., :3], axis=-1), np.abs(q[..., 3]))
