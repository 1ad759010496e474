"""Analytic two-bone leg IK with a swivel (pole) value (paper section 4.5).

A leg is hip → knee → ankle. Given the hip position, an ankle target and one number per leg, the
*swivel*: the angle of the knee about the hip–ankle axis measured from a forward reference
direction, the knee position is unique. The joint rotations are then the smallest rotations that
carry a reference pose's bones onto the solved ones, so bone twist comes from the reference (the
time-warped clip) and, when the target and swivel are the clip's own, the clip comes back exactly.

All functions broadcast over leading axes (frames, walkers, legs).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib import quat

Array = NDArray[np.float64]


def _unit(v: Array) -> Array:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


def _swivel_frame(axis: Array, forward: Array) -> tuple[Array, Array]:
    """Two unit vectors spanning the plane normal to ``axis``: ``forward`` projected, and axis × it."""
    ref = _unit(forward - np.sum(forward * axis, axis=-1, keepdims=True) * axis)
    return ref, np.cross(axis, ref)


def swivel_angle(hip: ArrayLike, knee: ArrayLike, ankle: ArrayLike, forward: ArrayLike) -> Array:
    """The knee's angle (radians) about the hip→ankle axis, zero where it points along ``forward``."""
    hip, knee, ankle, forward = (np.asarray(a, dtype=np.float64) for a in (hip, knee, ankle, forward))
    axis = _unit(ankle - hip)
    ref, side = _swivel_frame(axis, np.broadcast_to(forward, axis.shape))
    k = knee - hip
    return np.arctan2(np.sum(k * side, axis=-1), np.sum(k * ref, axis=-1))


def solve_knee(hip: Array, target: Array, swivel: Array, forward: Array, thigh_length: float, shin_length: float) -> tuple[Array, Array]:
    """Knee and reached ankle positions for an ankle ``target`` (clamped to the leg's reach)."""
    u = target - hip
    dist = np.linalg.norm(u, axis=-1)
    axis = u / np.maximum(dist, 1e-12)[..., None]
    reach = np.clip(dist, abs(thigh_length - shin_length) + 1e-9, (thigh_length + shin_length) * (1.0 - 1e-9))
    cos_hip = np.clip((thigh_length**2 + reach**2 - shin_length**2) / (2.0 * thigh_length * reach), -1.0, 1.0)
    sin_hip = np.sqrt(1.0 - cos_hip**2)
    ref, side = _swivel_frame(axis, np.broadcast_to(forward, axis.shape))
    bend = np.cos(swivel)[..., None] * ref + np.sin(swivel)[..., None] * side
    knee = hip + thigh_length * (cos_hip[..., None] * axis + sin_hip[..., None] * bend)
    ankle = hip + reach[..., None] * axis
    return knee, ankle


def two_bone_ik(
    hip: ArrayLike,
    target: ArrayLike,
    swivel: ArrayLike,
    forward: ArrayLike,
    thigh_rotation_ref: ArrayLike,
    knee_rotation_ref: ArrayLike,
    knee_offset: ArrayLike,
    ankle_offset: ArrayLike,
) -> tuple[Array, Array]:
    """World rotations of thigh and knee that put the ankle at ``target`` with the given swivel.

    hip: (..., 3) world position of the thigh joint. target: (..., 3) ankle goal. swivel: (...,)
    radians. forward: (..., 3) swivel reference direction. thigh/knee_rotation_ref: (..., 4) world
    rotations of a reference pose (their bone twist is kept). knee_offset: (3,) knee's local
    offset in the thigh; ankle_offset: (3,) ankle's local offset in the knee.
    """
    hip, target, swivel, forward = (np.asarray(a, dtype=np.float64) for a in (hip, target, swivel, forward))
    thigh_ref = np.asarray(thigh_rotation_ref, dtype=np.float64)
    knee_ref = np.asarray(knee_rotation_ref, dtype=np.float64)
    knee_offset = np.asarray(knee_offset, dtype=np.float64)
    ankle_offset = np.asarray(ankle_offset, dtype=np.float64)
    knee, ankle = solve_knee(hip, target, swivel, forward, float(np.linalg.norm(knee_offset)), float(np.linalg.norm(ankle_offset)))
    thigh = quat.mul(quat.between(quat.rotate(thigh_ref, knee_offset), knee - hip), thigh_ref)
    # Keep the reference's knee local rotation, then swing the shin onto the solved direction.
    knee_carried = quat.mul(thigh, quat.mul(quat.inv(thigh_ref), knee_ref))
    knee_rot = quat.mul(quat.between(quat.rotate(knee_carried, ankle_offset), ankle - knee), knee_carried)
    return thigh, knee_rot
