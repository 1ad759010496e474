"""Vectors and quaternions over scalars, for compiled code: the one implementation of the leg IK
and of the vector and quaternion arithmetic the walker's kernel runs per walker.

Vectors are 3-tuples and quaternions xyzw 4-tuples with :mod:`gaitwalk.gaitlib.quat`'s conventions
(``qmul(a, b)`` applies ``b`` first). Every function is inlined into its compiled caller (numba):
as calls they would cost more than their arithmetic. :func:`gaitwalk.gaitlib.ik.two_bone_ik` runs
:func:`two_bone_ik` over batches; ``tests/test_scalar.py`` checks the rest against scipy.
"""

from __future__ import annotations

import math

from gaitwalk.gaitlib.compiled import kernel_inline

V3 = tuple[float, float, float]
Q4 = tuple[float, float, float, float]


@kernel_inline
def add(a: V3, b: V3) -> V3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@kernel_inline
def sub(a: V3, b: V3) -> V3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel_inline
def scale(a: V3, s: float) -> V3:
    return (a[0] * s, a[1] * s, a[2] * s)


@kernel_inline
def dot(a: V3, b: V3) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@kernel_inline
def cross(a: V3, b: V3) -> V3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel_inline
def norm(a: V3) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@kernel_inline
def unit(a: V3) -> V3:
    n = max(norm(a), 1e-12)
    return (a[0] / n, a[1] / n, a[2] / n)


@kernel_inline
def qmul(a: Q4, b: Q4) -> Q4:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


@kernel_inline
def qinv(q: Q4) -> Q4:
    return (-q[0], -q[1], -q[2], q[3])


@kernel_inline
def qrot(q: Q4, v: V3) -> V3:
    u = (q[0], q[1], q[2])
    t = scale(cross(u, v), 2.0)
    return add(add(v, scale(t, q[3])), cross(u, t))


@kernel_inline
def qnormalize(q: Q4) -> Q4:
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


@kernel_inline
def qaxis(axis: V3, angle: float) -> Q4:
    s = math.sin(0.5 * angle)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(0.5 * angle))


@kernel_inline
def qabout_y(angle: float) -> Q4:
    return (0.0, math.sin(0.5 * angle), 0.0, math.cos(0.5 * angle))


@kernel_inline
def qheading(q: Q4) -> float:
    f = qrot(q, (0.0, 0.0, 1.0))
    return math.atan2(f[0], f[2])


@kernel_inline
def qbetween(u: V3, v: V3) -> Q4:
    """Shortest rotation taking direction ``u`` onto direction ``v`` (quat.between)."""
    u = scale(u, 1.0 / norm(u))
    v = scale(v, 1.0 / norm(v))
    c = cross(u, v)
    d = dot(u, v)
    if 1.0 + d < 1e-9:
        p = cross(u, (1.0, 0.0, 0.0) if abs(u[0]) < 0.9 else (0.0, 1.0, 0.0))
        return qnormalize((p[0], p[1], p[2], 0.0))
    return qnormalize((c[0], c[1], c[2], 1.0 + d))


@kernel_inline
def rotate_y(angle: float, v: V3) -> V3:
    """Rotate ``v`` about +Y by ``angle``: +Z turns toward +X."""
    c, s = math.cos(angle), math.sin(angle)
    return (c * v[0] + s * v[2], v[1], -s * v[0] + c * v[2])


@kernel_inline
def two_bone_ik(
    hip: V3, target: V3, swivel: float, forward: V3, thigh_ref: Q4, knee_ref: Q4, knee_offset: V3, ankle_offset: V3
) -> tuple[Q4, Q4]:
    """World rotations of thigh and knee that put the ankle at ``target`` with the knee at
    ``swivel`` radians about the hip–target axis from ``forward`` (paper section 4.5).

    The knee position is unique given the swivel; the rotations are the smallest ones carrying the
    reference pose's bones (``thigh_ref``, ``knee_ref``: world rotations) onto the solved ones, so
    bone twist comes from the reference. ``knee_offset`` is the knee's offset in the thigh,
    ``ankle_offset`` the ankle's in the knee. Out of reach, the leg points straight at the target.
    A leg pointing along ``forward`` has no swivel: the knee then bends any way that reaches.
    """
    thigh_length, shin_length = norm(knee_offset), norm(ankle_offset)
    u = sub(target, hip)
    dist = norm(u)
    d = max(dist, 1e-12)
    axis = (u[0] / d, u[1] / d, u[2] / d)
    reach = min(max(dist, abs(thigh_length - shin_length) + 1e-9), (thigh_length + shin_length) * (1.0 - 1e-9))
    cos_hip = min(max((thigh_length**2 + reach**2 - shin_length**2) / (2.0 * thigh_length * reach), -1.0), 1.0)
    sin_hip = math.sqrt(1.0 - cos_hip**2)
    along = sub(forward, scale(axis, dot(forward, axis)))
    if norm(along) < 1e-9:  # the leg points along forward: the swivel means nothing, any knee will do
        along = cross(axis, (1.0, 0.0, 0.0) if abs(axis[0]) < 0.9 else (0.0, 1.0, 0.0))
    ref = unit(along)
    side = cross(axis, ref)
    bend = add(scale(ref, math.cos(swivel)), scale(side, math.sin(swivel)))
    knee = add(hip, scale(add(scale(axis, cos_hip), scale(bend, sin_hip)), thigh_length))
    ankle = add(hip, scale(axis, reach))
    thigh = qmul(qbetween(qrot(thigh_ref, knee_offset), sub(knee, hip)), thigh_ref)
    # Keep the reference's knee local rotation, then swing the shin onto the solved direction.
    knee_carried = qmul(thigh, qmul(qinv(thigh_ref), knee_ref))
    knee_rot = qmul(qbetween(qrot(knee_carried, ankle_offset), sub(ankle, knee)), knee_carried)
    return thigh, knee_rot
