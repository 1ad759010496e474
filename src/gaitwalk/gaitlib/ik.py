"""Analytic two-bone leg IK with a swivel (pole) value (paper section 4.5).

A leg is hip → knee → ankle. Given the hip position, an ankle target and one number per leg, the
*swivel*: the angle of the knee about the hip–ankle axis measured from a forward reference
direction, the knee position is unique. The joint rotations are then the smallest rotations that
carry a reference pose's bones onto the solved ones, so bone twist comes from the reference (the
time-warped clip) and, when the target and swivel are the clip's own, the clip comes back exactly.

All functions broadcast over leading axes (frames, walkers, legs). The solve itself is written
once, in C (``ckernel/ik.h``): the walker's kernel calls it per leg, :func:`two_bone_ik` over batches.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib import _kernel

Array = NDArray[np.float64]


def _unit(v: Array) -> Array:
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), 1e-12)


# sin 15 and sin 5 degrees: a leg within this of level, and from this on, measures its swivel from
# the sagittal reference (ckernel/ik.h's swivel_reference).
LEVEL_FROM, LEVEL_FULL = 0.25881904510252074, 0.08715574274765817


def _swivel_frame(axis: Array, forward: Array) -> tuple[Array, Array]:
    """Two unit vectors spanning the plane normal to ``axis``: ``forward`` projected, and axis × it;
    within LEVEL_FROM of level, the projection turned into axis × (up × forward), which does not
    turn over where the leg passes level along forward (ckernel/ik.h's swivel_reference)."""
    along = forward - np.sum(forward * axis, axis=-1, keepdims=True) * axis
    u = np.clip((axis[..., 1:2] + LEVEL_FROM) / (LEVEL_FROM - LEVEL_FULL), 0.0, 1.0)
    level = u * u * (3.0 - 2.0 * u)
    if np.any(level > 0.0):
        sagittal = np.cross(axis, np.cross(np.array([0.0, 1.0, 0.0]), forward))
        along = np.where(level > 0.0, along * (1.0 - level) + sagittal * level, along)
    ref = _unit(along)
    return ref, np.cross(axis, ref)


def swivel_angle(hip: ArrayLike, knee: ArrayLike, ankle: ArrayLike, forward: ArrayLike) -> Array:
    """The knee's angle (radians) about the hip→ankle axis, zero where it points along ``forward``."""
    hip, knee, ankle, forward = (np.asarray(a, dtype=np.float64) for a in (hip, knee, ankle, forward))
    axis = _unit(ankle - hip)
    ref, side = _swivel_frame(axis, np.broadcast_to(forward, axis.shape))
    k = knee - hip
    return np.arctan2(np.sum(k * side, axis=-1), np.sum(k * ref, axis=-1))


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
    offset in the thigh; ankle_offset: (3,) ankle's local offset in the knee. A target out of
    reach is met by the straight leg along the hip-target direction.

    The solve is the walker kernel's own (``ckernel/ik.h``), per leg.
    """
    hip, target, swivel, forward = (np.asarray(a, dtype=np.float64) for a in (hip, target, swivel, forward))
    thigh_ref = np.asarray(thigh_rotation_ref, dtype=np.float64)
    knee_ref = np.asarray(knee_rotation_ref, dtype=np.float64)
    shape = np.broadcast_shapes(
        hip.shape[:-1], target.shape[:-1], swivel.shape, forward.shape[:-1], thigh_ref.shape[:-1], knee_ref.shape[:-1]
    )

    def rows(a: Array, width: int) -> Array:
        return np.ascontiguousarray(np.broadcast_to(a, (*shape, width)).reshape(-1, width))

    offsets = np.ascontiguousarray(np.stack((np.asarray(knee_offset, dtype=np.float64), np.asarray(ankle_offset, dtype=np.float64))))
    thigh = np.empty((int(np.prod(shape)), 4))
    knee = np.empty_like(thigh)
    _kernel.two_bone_ik(
        rows(hip, 3), rows(target, 3), np.ascontiguousarray(np.broadcast_to(swivel, shape).reshape(-1)), rows(forward, 3),
        rows(thigh_ref, 4), rows(knee_ref, 4), offsets, thigh, knee,
    )  # fmt: skip
    return thigh.reshape(*shape, 4), knee.reshape(*shape, 4)
