"""The canonical clip (paper section 4.1) and its IK form.

A canonical clip is two straight-line steps along +Z that loop, starting at the initial contact
(IC) of leg 0. Step 0 is supported by leg 0, step 1 by leg 1. The stored data are the full-skeleton
clip (so exports land back on the user's character), the joints that form the IK root and the legs,
and the gait events. The IK form of the paper, root 6 DOF + per ankle position, orientation and one
swivel value + toe rotation, is derived from those on construction, as are the quantities the warps
need (step lengths, forward biases, flexion ratios).

Event times are seconds from the first frame. Per step ``k`` the events row is
``[T_IC, T_OT, T_FA, T_OC]`` and the pelvis extremes row ``[t_min, t_max]`` (nadir, apex).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.ik import swivel_angle
from gaitwalk.gaitlib.skeleton import Clip, Skeleton

Array = NDArray[np.float64]

FORWARD = np.array([0.0, 0.0, 1.0])
UP = np.array([0.0, 1.0, 0.0])
# Leg joint columns in ``CanonicalClip.legs``.
THIGH, KNEE, ANKLE, TOE = range(4)
# A canonical clip's foot joint that is not pinned and moves over the floor is this far above where
# it stands (m): clear of the 3 mm band in which a joint counts as planted, so a heel skidding in to
# land, or a toe sweeping round a planted heel, lands rather than slides (prepare's cleaning puts
# it there; the walker keeps a heel it lifts as clear).
LIFT_HEIGHT = 0.004


@dataclass(frozen=True, eq=False)
class CanonicalClip:
    """Two looping straight-line steps in canonical space, with their legs and gait events.

    clip: the motion, Y up, metres, walking +Z, frame 0 at leg 0's initial contact, the last frame
    the first one advanced by two steps (every local rotation equal). pelvis: joint index of the IK
    root. legs: (2, 4) joint indices (thigh, knee, ankle, toe) of leg 0 and leg 1. events: (2, 4)
    per-step ``[T_IC, T_OT, T_FA, T_OC]``. pelvis_extremes: (2, 2) per-step ``[t_min, t_max]``.
    contacts: (F, 2, 2) bool, ``[frame, leg, (ankle, toe)]``: where that joint is planted; the clip
    guarantees a planted joint does not move.
    virtual: (V, 2) rows ``(joint, driven)``: joints that are not the character's own (the virtual
    ankle and toe prepare adds to an IK-style leg whose foot hangs off the root), and the original
    joint each one drives (its world transform is the virtual joint's on every frame) or -1.
    Virtual joints have only virtual children; :func:`to_character` turns motion on this skeleton
    back into motion of the character's own joints.
    """

    clip: Clip
    pelvis: int
    legs: NDArray[np.int64]
    events: Array
    pelvis_extremes: Array
    contacts: NDArray[np.bool_]
    virtual: NDArray[np.int64] = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))

    def __post_init__(self) -> None:
        skel = self.clip.skeleton
        legs = np.asarray(self.legs, dtype=np.int64)
        events = np.asarray(self.events, dtype=np.float64)
        extremes = np.asarray(self.pelvis_extremes, dtype=np.float64)
        contacts = np.asarray(self.contacts, dtype=bool)
        if contacts.shape != (self.clip.num_frames, 2, 2):
            raise ValueError(f"contacts: expected shape ({self.clip.num_frames}, 2, 2), got {contacts.shape}")
        if legs.shape != (2, 4) or legs.min() < 0 or legs.max() >= skel.num_joints:
            raise ValueError(f"legs: expected (2, 4) joint indices below {skel.num_joints}, got {legs.tolist()}")
        for leg in legs:
            for child, parent in zip(leg[1:], leg[:-1], strict=True):
                if skel.parents[child] != parent:
                    raise ValueError(f"legs: {skel.names[child]!r} is not a child of {skel.names[parent]!r}")
        if not 0 <= self.pelvis < skel.num_joints:
            raise ValueError(f"pelvis: joint index {self.pelvis} out of range")
        if events.shape != (2, 4) or extremes.shape != (2, 2):
            raise ValueError(f"events/pelvis_extremes: expected shapes (2, 4) and (2, 2), got {events.shape}, {extremes.shape}")
        duration = self.clip.duration
        if abs(events[0, 0]) > 1e-9 or abs(events[1, 3] - duration) > 0.5 / self.clip.fps or abs(events[0, 3] - events[1, 0]) > 1e-9:
            raise ValueError("events: step 0 must start at 0, step 1 start where step 0 ends, and step 1 end at the clip's end")
        if np.any(np.diff(events, axis=1) <= 0.0):
            raise ValueError(f"events: each step needs T_IC < T_OT < T_FA < T_OC, got {events.tolist()}")
        for k in range(2):
            if not (events[k, 0] < extremes[k, 0] < events[k, 3] and events[k, 0] < extremes[k, 1] < events[k, 3]):
                raise ValueError(f"pelvis_extremes: step {k} nadir/apex must lie inside the step")
        virtual = np.asarray(self.virtual, dtype=np.int64).reshape(-1, 2) if np.size(self.virtual) else np.zeros((0, 2), dtype=np.int64)
        _check_virtual(skel.parents, virtual)
        for name, value in (
            ("legs", legs),
            ("events", events),
            ("pelvis_extremes", extremes),
            ("contacts", contacts),
            ("virtual", virtual),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)

    # --- the IK form -----------------------------------------------------------------------------

    @functools.cached_property
    def world(self) -> tuple[Array, Array]:
        return self.clip.world()

    @property
    def root_position(self) -> Array:
        """(F, 3) world position of the IK root (pelvis)."""
        return self.world[1][:, self.pelvis]

    @property
    def root_rotation(self) -> Array:
        return self.world[0][:, self.pelvis]

    @property
    def ankle_position(self) -> Array:
        """(F, 2, 3) world ankle positions of leg 0 and leg 1."""
        return self.world[1][:, self.legs[:, ANKLE]]

    @property
    def ankle_rotation(self) -> Array:
        return self.world[0][:, self.legs[:, ANKLE]]

    @property
    def toe_position(self) -> Array:
        return self.world[1][:, self.legs[:, TOE]]

    @functools.cached_property
    def swivel(self) -> Array:
        """(F, 2) the knee's swivel about the hip–ankle axis from +Z: the paper's pole value."""
        pos = self.world[1]
        return swivel_angle(pos[:, self.legs[:, THIGH]], pos[:, self.legs[:, KNEE]], pos[:, self.legs[:, ANKLE]], FORWARD)

    @functools.cached_property
    def knee_bend(self) -> Array:
        """(F, 2, 2) the knee's offset from the hip–ankle axis as (r cos, r sin) of its swivel: what
        the walker samples, so that between frames a nearly straight knee whose swivel swings round
        (a knee passing through straight) stays nearly straight instead of bending the long way."""
        pos = self.world[1]
        hip, knee, ankle = (pos[:, self.legs[:, joint]] for joint in (THIGH, KNEE, ANKLE))
        axis = ankle - hip
        axis /= np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
        offset = (knee - hip) - axis * np.sum((knee - hip) * axis, axis=-1, keepdims=True)
        r = np.linalg.norm(offset, axis=-1)
        return np.stack((r * np.cos(self.swivel), r * np.sin(self.swivel)), axis=-1)

    # --- gait quantities -----------------------------------------------------------------------

    @property
    def duration(self) -> float:
        return self.clip.duration

    @functools.cached_property
    def leg_length(self) -> float:
        """The legs' hip-to-ankle length (thigh + shin bones, the mean of both legs), m."""
        offsets = self.clip.skeleton.rest_offsets
        return float(np.mean([np.linalg.norm(offsets[leg[KNEE]]) + np.linalg.norm(offsets[leg[ANKLE]]) for leg in self.legs]))

    @functools.cached_property
    def cycle_travel(self) -> float:
        """Distance along +Z covered by the two steps."""
        return float(self.root_position[-1, 2] - self.root_position[0, 2])

    @property
    def speed(self) -> float:
        return self.cycle_travel / self.duration

    @functools.cached_property
    def anchors(self) -> Array:
        """(2, 3) ground point of each leg's planted ankle during its foot-flat (between T_OT and T_FA)."""
        mid = self.events[:, 1:3].mean(axis=1)
        anchors = np.stack([self.sample_positions(self.ankle_position[:, k], mid[k]) for k in range(2)])
        anchors[:, 1] = 0.0
        return anchors

    @functools.cached_property
    def step_lengths(self) -> Array:
        """(2,) distance along +Z from each step's support anchor to the next support anchor."""
        z = self.anchors[:, 2]
        return np.array([z[1] - z[0], z[0] + self.cycle_travel - z[1]])

    @property
    def step_durations(self) -> Array:
        return self.events[:, 3] - self.events[:, 0]

    @property
    def double_support(self) -> Array:
        """(2,) fraction of each step spent in double support (IC → OT)."""
        return (self.events[:, 1] - self.events[:, 0]) / self.step_durations

    @functools.cached_property
    def forward_bias(self) -> tuple[Array, Array]:
        """(beta_W, beta_P) per step: where the pelvis lies between back and front foot at T_IC and T_OC."""
        z = self.anchors[:, 2]
        beta_w = np.empty(2)
        beta_p = np.empty(2)
        for k in range(2):
            back = z[1 - k] - (self.cycle_travel if k == 0 else 0.0)
            front_next = z[1 - k] + (self.cycle_travel if k == 1 else 0.0)
            root_ic = self.sample_positions(self.root_position[:, 2], self.events[k, 0])
            root_oc = self.sample_positions(self.root_position[:, 2], self.events[k, 3])
            beta_w[k] = (root_ic - back) / (z[k] - back)
            beta_p[k] = (root_oc - z[k]) / (front_next - z[k])
        return beta_w, beta_p

    @functools.cached_property
    def foot_pitch(self) -> Array:
        """(F, 2) each foot's pitch (radians, toe down positive) relative to its foot-flat pose."""
        ankle = self.ankle_position
        toe = self.toe_position
        fwd = toe - ankle
        elevation = np.arctan2(fwd[..., 1], np.linalg.norm(fwd[..., [0, 2]], axis=-1))
        flat = np.array([self.sample_positions(elevation[:, k], self.events[k, 1:3].mean()) for k in range(2)])
        return flat - elevation

    def sample_positions(self, values: ArrayLike, t: ArrayLike) -> Array:
        """Linear interpolation of per-frame ``values`` (F, ...) at clip times ``t`` (seconds)."""
        values = np.asarray(values, dtype=np.float64)
        s = np.clip(np.asarray(t, dtype=np.float64) * self.clip.fps, 0.0, self.clip.num_frames - 1)
        i = np.minimum(np.floor(s).astype(np.int64), self.clip.num_frames - 2)
        u = (s - i).reshape(s.shape + (1,) * (values.ndim - 1))
        return (1.0 - u) * values[i] + u * values[i + 1]


def _check_virtual(parents: NDArray[np.int64], virtual: NDArray[np.int64]) -> None:
    """ValueError naming ``virtual`` unless its rows are virtual joints with only virtual children,
    each driving a distinct original joint (or -1) that is not its own ancestor."""
    j = len(parents)
    if virtual.ndim != 2 or virtual.shape[1] != 2:
        raise ValueError(f"virtual: expected shape (V, 2), got {virtual.shape}")
    joints, driven = virtual[:, 0], virtual[:, 1]
    if len(joints) and (joints.min() < 0 or joints.max() >= j or len(set(joints.tolist())) != len(joints)):
        raise ValueError(f"virtual: joints must be distinct indices below {j}, got {joints.tolist()}")
    real = driven[driven >= 0]
    if len(real) and (real.max() >= j or len(set(real.tolist())) != len(real) or np.isin(real, joints).any() or driven.min() < -1):
        raise ValueError(f"virtual: driven joints must be distinct original joints or -1, got {driven.tolist()}")
    is_virtual = np.zeros(j, dtype=bool)
    is_virtual[joints] = True
    for child in range(j):
        p = int(parents[child])
        if p >= 0 and is_virtual[p] and not is_virtual[child]:
            raise ValueError(f"virtual: joint {p} is virtual but its child {child} is not")
    for v, d in virtual:
        a = int(parents[v])
        while a >= 0 and d >= 0:
            if a == d:
                raise ValueError(f"virtual: joint {v} drives its own ancestor {d}")
            a = int(parents[a])


def drive_originals(clip: Clip, virtual: ArrayLike) -> Clip:
    """``clip`` with each driven original joint's local channels set so its world transform is its
    virtual joint's on every frame (the rest of the skeleton keeps its local channels)."""
    virtual = np.asarray(virtual, dtype=np.int64).reshape(-1, 2)
    pairs = [(int(v), int(d)) for v, d in virtual if d >= 0]
    if not pairs:
        return clip
    rot, pos = clip.world()
    local_rot = np.array(clip.rotations)
    local_trans = clip.local_translations()
    parents = clip.skeleton.parents
    # New world transforms in hierarchy order: a driven joint takes its virtual joint's; anything
    # else follows its (possibly moved) parent with its own local channels.
    new_rot, new_pos = np.array(rot), np.array(pos)
    source = dict((d, v) for v, d in pairs)
    for j in range(clip.skeleton.num_joints):
        p = int(parents[j])
        if j in source:
            new_rot[:, j], new_pos[:, j] = rot[:, source[j]], pos[:, source[j]]
            if p >= 0:
                inv = quat.inv(new_rot[:, p])
                local_rot[:, j] = quat.mul(inv, new_rot[:, j])
                local_trans[:, j] = quat.rotate(inv, new_pos[:, j] - new_pos[:, p])
            else:
                local_rot[:, j], local_trans[:, j] = new_rot[:, j], new_pos[:, j]
        elif p >= 0:
            new_rot[:, j] = quat.mul(new_rot[:, p], local_rot[:, j])
            new_pos[:, j] = new_pos[:, p] + quat.rotate(new_rot[:, p], local_trans[:, j])
    return Clip(clip.skeleton, clip.fps, quat.normalize(local_rot), local_trans[:, 0], local_trans)


def strip_virtual(clip: Clip, virtual: ArrayLike) -> Clip:
    """``clip`` without its virtual joints (they only ever parent virtual joints, so nothing moves)."""
    virtual = np.asarray(virtual, dtype=np.int64).reshape(-1, 2)
    if not len(virtual):
        return clip
    skel = clip.skeleton
    keep = np.setdiff1d(np.arange(skel.num_joints), virtual[:, 0])
    remap = np.full(skel.num_joints, -1, dtype=np.int64)
    remap[keep] = np.arange(len(keep))
    parents = np.where(skel.parents[keep] >= 0, remap[skel.parents[keep]], -1)
    skeleton = Skeleton(tuple(skel.names[int(j)] for j in keep), parents, skel.rest_offsets[keep], skel.rest_rotations[keep])
    jt = clip.joint_translations[:, keep] if clip.joint_translations is not None else None
    root = clip.local_translations()[:, keep[0]] if jt is None else jt[:, 0]
    return Clip(skeleton, clip.fps, clip.rotations[:, keep], root, jt)


def to_character(clip: Clip, virtual: ArrayLike) -> Clip:
    """Motion on a canonical skeleton (a :class:`CanonicalClip`'s, or a synthesis of it) as motion
    of the character's own joints: the driven joints follow their virtual joints, which are dropped.
    The identity when the clip has no virtual joints."""
    return strip_virtual(drive_originals(clip, virtual), virtual)
