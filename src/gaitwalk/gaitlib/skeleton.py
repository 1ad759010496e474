"""Skeletons, clips and forward kinematics as frozen dataclasses of numpy arrays.

A :class:`Skeleton` is a joint hierarchy with its rest pose; a :class:`Clip` animates one. Joints
are stored parents-before-children, so FK is one pass over joints vectorised over frames.
Construction validates shapes, finiteness and the hierarchy, and raises :class:`ValueError` naming
the offending field, so a bad reader cannot build a bad clip.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import quat

Array = NDArray[np.float64]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def _check(name: str, a: np.ndarray, shape: tuple[int | None, ...]) -> None:
    if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape, strict=False)):
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {a.shape}")
    if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or infinite values")


def _check_unit(name: str, q: np.ndarray) -> None:
    norms = np.linalg.norm(q, axis=-1)
    if q.size and np.max(np.abs(norms - 1.0)) > 1e-4:
        raise ValueError(f"{name}: quaternions must be unit length (worst norm {norms.flat[np.argmax(np.abs(norms - 1.0))]:.6g})")


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A joint hierarchy and its rest pose.

    names: joint names, unique. parents: index of each joint's parent, ``-1`` for a root; every
    parent comes before its children. rest_offsets: (J, 3) local translation of each joint from
    its parent (for a root: from the origin). rest_rotations: (J, 4) local rest rotation, xyzw.
    """

    names: tuple[str, ...]
    parents: NDArray[np.int64]
    rest_offsets: Array
    rest_rotations: Array

    def __post_init__(self) -> None:
        names = tuple(str(n) for n in self.names)
        parents = np.asarray(self.parents, dtype=np.int64)
        offsets = np.asarray(self.rest_offsets, dtype=np.float64)
        rotations = np.asarray(self.rest_rotations, dtype=np.float64)
        j = len(names)
        if j == 0:
            raise ValueError("names: a skeleton needs at least one joint")
        if len(set(names)) != j:
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"names: duplicate joint names {dup}")
        _check("parents", parents, (j,))
        _check("rest_offsets", offsets, (j, 3))
        _check("rest_rotations", rotations, (j, 4))
        _check_unit("rest_rotations", rotations)
        bad = np.nonzero((parents >= np.arange(j)) | (parents < -1))[0]
        if bad.size:
            i = int(bad[0])
            raise ValueError(f"parents: joint {i} ({names[i]!r}) has parent {parents[i]}; parents must come before children")
        object.__setattr__(self, "names", names)
        object.__setattr__(self, "parents", _frozen(parents))
        object.__setattr__(self, "rest_offsets", _frozen(offsets))
        object.__setattr__(self, "rest_rotations", _frozen(rotations))

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called ``name`` (``KeyError`` naming it when absent)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no joint named {name!r}") from None

    def children(self, joint: int) -> list[int]:
        return [int(i) for i in np.nonzero(self.parents == joint)[0]]

    def rest_pose(self) -> tuple[Array, Array]:
        """World rotations (J, 4) and positions (J, 3) of the rest pose."""
        rot, pos = forward_kinematics(self.parents, self.rest_rotations[None], self.rest_offsets[None])
        return rot[0], pos[0]


@dataclass(frozen=True, eq=False)
class Clip:
    """An animation of a skeleton sampled at a fixed frame rate.

    rotations: (F, J, 4) local joint rotations, xyzw, hemisphere-continuous over time.
    root_translation: (F, 3) local translation of joint 0 (the root), in its parent space (world).
    joint_translations: optional (F, J, 3) local translations for joints whose translation is
    animated; where absent every non-root joint sits at its rest offset. When given, its joint-0
    column must equal ``root_translation``.
    """

    skeleton: Skeleton
    fps: float
    rotations: Array
    root_translation: Array
    joint_translations: Array | None = field(default=None)

    def __post_init__(self) -> None:
        fps = float(self.fps)
        if not np.isfinite(fps) or fps <= 0.0:
            raise ValueError(f"fps: must be a positive number, got {self.fps!r}")
        j = self.skeleton.num_joints
        rotations = np.asarray(self.rotations, dtype=np.float64)
        root = np.asarray(self.root_translation, dtype=np.float64)
        _check("rotations", rotations, (None, j, 4))
        frames = rotations.shape[0]
        if frames == 0:
            raise ValueError("rotations: a clip needs at least one frame")
        _check("root_translation", root, (frames, 3))
        _check_unit("rotations", rotations)
        object.__setattr__(self, "fps", fps)
        object.__setattr__(self, "rotations", _frozen(quat.unroll(rotations, axis=0)))
        object.__setattr__(self, "root_translation", _frozen(root))
        if self.joint_translations is not None:
            jt = np.asarray(self.joint_translations, dtype=np.float64)
            _check("joint_translations", jt, (frames, j, 3))
            if not np.allclose(jt[:, 0], root):
                raise ValueError("joint_translations: joint 0 column must equal root_translation")
            object.__setattr__(self, "joint_translations", _frozen(jt))

    @property
    def num_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last frame."""
        return (self.num_frames - 1) / self.fps

    @property
    def times(self) -> Array:
        return np.arange(self.num_frames) / self.fps

    def local_translations(self) -> Array:
        """(F, J, 3) local translation of every joint on every frame."""
        if self.joint_translations is not None:
            return np.array(self.joint_translations)
        t = np.broadcast_to(self.skeleton.rest_offsets, (self.num_frames, self.skeleton.num_joints, 3)).copy()
        t[:, 0] = self.root_translation
        return t

    def world(self) -> tuple[Array, Array]:
        """World rotations (F, J, 4) and positions (F, J, 3) of every joint on every frame."""
        return forward_kinematics(self.skeleton.parents, self.rotations, self.local_translations())

    def without_travel(self) -> Clip:
        """The clip played in place, as engines with root motion want it: the topmost joint whose
        translation moves on the ground keeps its first frame's x and z; its vertical bob stays."""
        local = self.local_translations()
        moving = np.ptp(local[:, :, [0, 2]], axis=0).max(axis=1) > 1e-9
        if not np.any(moving):
            return self
        joint = int(np.argmax(moving))
        local[:, joint, 0] = local[0, joint, 0]
        local[:, joint, 2] = local[0, joint, 2]
        return Clip(self.skeleton, self.fps, self.rotations, local[:, 0], local if self.joint_translations is not None or joint else None)


def forward_kinematics(parents: NDArray[np.int64], local_rotations: Array, local_translations: Array) -> tuple[Array, Array]:
    """World rotations and positions from local ones.

    ``local_rotations`` (..., J, 4) and ``local_translations`` (..., J, 3) share leading axes
    (frames, walkers, ...); ``parents`` must list parents before children.
    """
    local_rotations = np.asarray(local_rotations, dtype=np.float64)
    local_translations = np.asarray(local_translations, dtype=np.float64)
    world_rot = np.empty_like(local_rotations)
    world_pos = np.empty_like(local_translations)
    for j, p in enumerate(parents):
        if p < 0:
            world_rot[..., j, :] = local_rotations[..., j, :]
            world_pos[..., j, :] = local_translations[..., j, :]
        else:
            world_rot[..., j, :] = quat.mul(world_rot[..., p, :], local_rotations[..., j, :])
            world_pos[..., j, :] = world_pos[..., p, :] + quat.rotate(world_rot[..., p, :], local_translations[..., j, :])
    return world_rot, world_pos


def local_from_world(parents: NDArray[np.int64], world_rotations: Array, world_positions: Array) -> tuple[Array, Array]:
    """Inverse of :func:`forward_kinematics`: local rotations and translations from world ones."""
    world_rotations = np.asarray(world_rotations, dtype=np.float64)
    world_positions = np.asarray(world_positions, dtype=np.float64)
    local_rot = np.array(world_rotations)
    local_pos = np.array(world_positions)
    for j, p in enumerate(parents):
        if p >= 0:
            parent_inv = quat.inv(world_rotations[..., p, :])
            local_rot[..., j, :] = quat.mul(parent_inv, world_rotations[..., j, :])
            local_pos[..., j, :] = quat.rotate(parent_inv, world_positions[..., j, :] - world_positions[..., p, :])
    return local_rot, local_pos
