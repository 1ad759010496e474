"""Animation curves as a table of channels, and channel-by-channel comparison of two of them.

For regression checks in CI: export a clip's curves as text, or compare two exports (a GLB and a
USD of the same synthesis, say) within tolerances.

What a channel is. A :class:`~gaitwalk.gaitlib.skeleton.Clip` stores each joint's *full* local
transform: ``rotations`` are the joint's rotation relative to its parent, not an offset from its
rest rotation (the rest pose is only the bind pose). That transform is what every format animates —
glTF node TRS, UsdSkel joint-local transforms, BVH channels on top of an OFFSET with identity rest
rotations — so local channels compare across formats: a BVH written from a GLB has other rest
rotations but the same local rotations. Where files distribute transforms differently (a glTF whose
armature node was folded into the root, a hierarchy with an extra helper joint), compare world
transforms instead (``world=True``).

Per joint the channels are its local translation ``tx ty tz`` (only for the root and joints whose
translation is animated; the others sit at their constant offset) and its local rotation, both as a
quaternion ``qx qy qz qw`` (hemisphere-continuous over time, ``qw >= 0`` on frame 0, so ``q`` and
``-q`` tables are identical) and as a rotation vector ``rx ry rz`` in degrees (axis times angle:
unique per rotation and free of Euler-order conventions, and a change of a few degrees reads as
about that many degrees).

Comparison never differences quaternion components: the rotational delta is the angle of the
relative rotation ``inv(qa) * qb`` (so ``q`` and ``-q`` are equal), the positional delta the
Euclidean distance. Joints are matched by name.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.skeleton import Array, Clip, forward_kinematics

TRANSLATION_CHANNELS = ("tx", "ty", "tz")
QUATERNION_CHANNELS = ("qx", "qy", "qz", "qw")
ROTVEC_CHANNELS = ("rx", "ry", "rz")

# Fixed decimals for text exports, chosen against float32 noise (files store float32): quaternion
# components (|q| <= 1) carry float32 errors up to 6e-8, 17x below the 1e-6 step (1e-4 degree);
# translations of a character within ~10 m carry up to 5e-7, 20x below the 1e-5 step; rotation
# vectors in degrees print to 1e-3 degree (the default angle tolerance). So a float32 round trip rarely moves a printed digit,
# while changes at the default diff tolerances (1e-5 m, 1e-3 degree) do.
TRANSLATION_DECIMALS = 5
QUATERNION_DECIMALS = 6
ROTVEC_DECIMALS = 3

# A non-root joint has translation channels when its translation leaves its offset by more than
# would print (half a printed step), so float32 noise does not add or remove channels.
MOVING_TOLERANCE = 0.5 * 10.0**-TRANSLATION_DECIMALS

DEFAULT_ABS_TOL = 1e-5
DEFAULT_ANGLE_TOL_DEG = 1e-3
# Frame rates closer than this (relative) are the same rate: 1 / 0.0083333 s is 120 fps.
_FPS_RTOL = 1e-4


@dataclass(frozen=True, eq=False)
class Curves:
    """Every animated channel of a clip, struct-of-arrays.

    names, parents: the joints in skeleton order (parents before children, ``-1`` for roots).
    fps: frames per second. translations: (F, J, 3) local translation of every joint on every
    frame. rotations: (F, J, 4) local xyzw rotations, ``qw >= 0`` on frame 0 and continuous after.
    rest_offsets: (J, 3) each joint's offset when its translation is not animated. translated:
    (J,) which joints have translation channels (the root and moving joints). source: the file's
    name (not its path) for headers and messages.
    """

    names: tuple[str, ...]
    parents: NDArray[np.int64]
    fps: float
    translations: Array
    rotations: Array
    rest_offsets: Array
    translated: NDArray[np.bool_]
    source: str = ""

    def __post_init__(self) -> None:
        j = len(self.names)
        shapes = {
            "parents": (np.shape(self.parents), (j,)),
            "rest_offsets": (np.shape(self.rest_offsets), (j, 3)),
            "translated": (np.shape(self.translated), (j,)),
        }
        frames = np.shape(self.rotations)[0] if np.ndim(self.rotations) == 3 else -1
        shapes["rotations"] = (np.shape(self.rotations), (frames, j, 4))
        shapes["translations"] = (np.shape(self.translations), (frames, j, 3))
        for name, (got, want) in shapes.items():
            if got != want or frames < 1:
                raise ValueError(f"{name}: expected shape {want} for {j} joints, got {got}")
        if len(set(self.names)) != j:
            raise ValueError("names: joint names must be unique")

    @property
    def num_frames(self) -> int:
        return int(self.rotations.shape[0])

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def rotvecs_deg(self) -> Array:
        """(F, J, 3) rotation vectors in degrees (short arc, so angles lie in [0, 180])."""
        return np.degrees(quat.to_rotvec(self.rotations))

    def world(self) -> tuple[Array, Array]:
        """World rotations (F, J, 4) and positions (F, J, 3)."""
        return forward_kinematics(self.parents, self.rotations, self.translations)

    def columns(self) -> list[tuple[int, str, int, Array]]:
        """Every channel as ``(joint, channel name, decimals, values (F,))`` in the stable export
        order: joints in skeleton order, then ``tx ty tz`` (translated joints), ``qx qy qz qw``,
        ``rx ry rz``."""
        rotvecs = self.rotvecs_deg()
        out: list[tuple[int, str, int, Array]] = []
        for j in range(self.num_joints):
            if self.translated[j]:
                out += [(j, c, TRANSLATION_DECIMALS, self.translations[:, j, k]) for k, c in enumerate(TRANSLATION_CHANNELS)]
            out += [(j, c, QUATERNION_DECIMALS, self.rotations[:, j, k]) for k, c in enumerate(QUATERNION_CHANNELS)]
            out += [(j, c, ROTVEC_DECIMALS, rotvecs[:, j, k]) for k, c in enumerate(ROTVEC_CHANNELS)]
        return out


def canonical_rotations(rotations: Array) -> Array:
    """(F, J, 4) unit quaternions with ``qw >= 0`` on frame 0, hemisphere-continuous after it."""
    q = quat.normalize(rotations)
    q = np.where(q[:1, :, 3:4] < 0.0, -q, q)
    return quat.unroll(q, axis=0)


def channel_table(clip: Clip, source: str = "") -> Curves:
    """The channels of ``clip`` (see the module docstring); ``source`` names the file it came from."""
    skeleton = clip.skeleton
    translations = clip.local_translations()
    translated = np.abs(translations - skeleton.rest_offsets).max(axis=(0, 2)) > MOVING_TOLERANCE
    translated[skeleton.parents < 0] = True
    return Curves(
        names=skeleton.names,
        parents=np.array(skeleton.parents),
        fps=clip.fps,
        translations=translations,
        rotations=canonical_rotations(clip.rotations),
        rest_offsets=np.array(skeleton.rest_offsets),
        translated=translated,
        source=source,
    )


@dataclass(frozen=True)
class ChannelDelta:
    """The largest difference on one channel of one joint.

    channel: ``translation`` / ``rotation`` (local) or ``position`` / ``orientation`` (world).
    frame: the frame of the largest difference. delta: its size, in the file's length unit for
    translations and positions, in degrees for rotations. frames_over: how many frames exceed
    ``tolerance``.
    """

    joint: str
    channel: str
    frame: int
    delta: float
    tolerance: float
    frames_over: int

    @property
    def unit(self) -> str:
        return "deg" if self.channel in ("rotation", "orientation") else "m"

    @property
    def over(self) -> bool:
        return self.frames_over > 0

    @property
    def severity(self) -> float:
        """delta in units of its tolerance: above 1 is over tolerance."""
        return self.delta / self.tolerance if self.tolerance > 0 else (np.inf if self.delta > 0 else 0.0)


@dataclass(frozen=True)
class Comparison:
    """The result of :func:`compare`.

    problems: structural differences (frame rate, frame count, joints present in only one, a joint
    with different parents in local mode), each one sentence; any of them makes the curves unequal.
    channels: one :class:`ChannelDelta` per compared joint channel, worst first (by severity, then
    skeleton order). frames: how many frames were compared (the shorter clip; 0 when the frame
    rates differ, since frame ``i`` is then not the same instant).
    """

    world: bool
    frames: int
    abs_tol: float
    angle_tol_deg: float
    problems: tuple[str, ...]
    channels: tuple[ChannelDelta, ...]

    @property
    def equal(self) -> bool:
        return not self.problems and not any(c.over for c in self.channels)

    @property
    def over(self) -> tuple[ChannelDelta, ...]:
        return tuple(c for c in self.channels if c.over)

    def max_delta(self, unit: str) -> float:
        """The largest delta over all channels measured in ``unit`` (``"m"`` or ``"deg"``), 0 if none."""
        return max((c.delta for c in self.channels if c.unit == unit), default=0.0)


def _names(names: list[str], limit: int = 5) -> str:
    shown = ", ".join(repr(n) for n in names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def _delta(joint: str, channel: str, values: Array, tolerance: float) -> ChannelDelta:
    frame = int(np.argmax(values))
    return ChannelDelta(joint, channel, frame, float(values[frame]), tolerance, int(np.count_nonzero(values > tolerance)))


def compare(
    a: Curves, b: Curves, *, abs_tol: float = DEFAULT_ABS_TOL, angle_tol_deg: float = DEFAULT_ANGLE_TOL_DEG, world: bool = False
) -> Comparison:
    """Compare ``a`` and ``b`` channel by channel, joints matched by name.

    Local mode compares each joint's full local transform (translation and rotation, so a changed
    bone length shows too); ``world=True`` compares world positions and orientations, which also
    works when the two hierarchies differ. Deltas are per frame: the Euclidean distance of
    translations, the angle in degrees between rotations. Mismatched structure is reported in
    :attr:`Comparison.problems`, and the joints and frames both have are still compared.
    """
    if not (abs_tol >= 0 and angle_tol_deg >= 0):
        raise ValueError(f"tolerances must be non-negative, got abs_tol={abs_tol!r}, angle_tol_deg={angle_tol_deg!r}")
    label_a, label_b = a.source or "A", b.source or "B"
    if label_a == label_b:
        label_a, label_b = "A", "B"
    problems: list[str] = []
    index_b = {n: j for j, n in enumerate(b.names)}
    common = [(j, index_b[n]) for j, n in enumerate(a.names) if n in index_b]
    only_a = [n for n in a.names if n not in index_b]
    only_b = [n for n in b.names if n not in set(a.names)]
    if only_a:
        problems.append(f"{len(only_a)} joint(s) only in {label_a}: {_names(only_a)}")
    if only_b:
        problems.append(f"{len(only_b)} joint(s) only in {label_b}: {_names(only_b)}")
    if not common:
        problems.append("no joint names in common")
    if abs(a.fps - b.fps) > _FPS_RTOL * max(a.fps, b.fps):
        problems.append(f"frame rates differ: {a.fps:g} fps in {label_a}, {b.fps:g} fps in {label_b}; frames not compared")
        frames = 0
    else:
        frames = min(a.num_frames, b.num_frames)
        if a.num_frames != b.num_frames:
            problems.append(f"frame counts differ: {a.num_frames} in {label_a}, {b.num_frames} in {label_b}; compared the first {frames}")
    if not world:
        kept = []
        for ja, jb in common:
            pa, pb = a.parents[ja], b.parents[jb]
            name_a = a.names[pa] if pa >= 0 else None
            name_b = b.names[pb] if pb >= 0 else None
            if name_a == name_b:
                kept.append((ja, jb))
            else:
                problems.append(
                    f"joint {a.names[ja]!r} has parent {name_a!r} in {label_a} but {name_b!r} in {label_b}; "
                    "its local channels are not comparable (try world mode)"
                )
        common = kept
    channels: list[ChannelDelta] = []
    if frames and common:
        ia = np.array([j for j, _ in common])
        ib = np.array([j for _, j in common])
        if world:
            (rot_a, pos_a), (rot_b, pos_b) = a.world(), b.world()
            names = ("position", "orientation")
        else:
            rot_a, pos_a, rot_b, pos_b = a.rotations, a.translations, b.rotations, b.translations
            names = ("translation", "rotation")
        dist = np.linalg.norm(pos_a[:frames, ia] - pos_b[:frames, ib], axis=-1)
        angle = np.degrees(quat.angle(quat.mul(quat.inv(rot_a[:frames, ia]), rot_b[:frames, ib])))
        for k, ja in enumerate(ia):
            channels.append(_delta(a.names[ja], names[0], dist[:, k], abs_tol))
            channels.append(_delta(a.names[ja], names[1], angle[:, k], angle_tol_deg))
    # Worst first; the stable sort keeps skeleton order among equals, so the order is deterministic.
    channels.sort(key=lambda c: -c.severity)
    return Comparison(world, frames, float(abs_tol), float(angle_tol_deg), tuple(problems), tuple(channels))
