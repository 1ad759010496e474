"""Motion-quality metrics on world joint positions: what ``gaitwalk check`` measures.

Every function takes plain arrays in our conventions (Y up, metres, seconds) and returns numbers,
so a pipeline can call them on any motion, captured or synthesised:

- **planted drift**: how far a foot joint slides while it is planted (near its floor and still),
  per stance, in mm on the ground plane. A foot joint's height is measured from its own floor, a
  low percentile of its heights over the clip, so a planted ankle (which stands some 8 cm above
  the floor) and a planted toe both read 0;
- **foot skate** (Zhang et al. 2018): per foot joint and frame, ``v_xz · (2 − 2^(h/H))`` for
  ``h < H`` (H = 2.5 cm), 0 above, averaged over joints and frames (m/s);
- **skating ratio**: the share of frames in which a foot below 5 cm moves faster than 0.5 m/s on
  the ground plane; a foot is below 5 cm when all its joints (ankle and toe) are, and its speed is
  their mean position's (the toe alone skims the floor through much of every swing);
- **pop**: the largest per-frame second difference of a joint's position above that joint's
  median (steady) level, in mm, so a joint that jumps by d on one frame reads d;
- **jerk**: mean ``‖Δ³p‖ · fps³`` over joints and frames (m/s³);
- **path error** against ideal ground positions per frame: distance (RMS, max), heading of travel
  and speed of travel, both measured over a window about one stride long because a walking
  pelvis sways from side to side and surges within every step.

:func:`motion_from_clip` turns a clip in its file's own axes and units into positions in ours,
finding the feet with :mod:`gaitwalk.gaitlib.prep` (rig names or shape, up from the body, the unit
from the leg length).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.prep import axes, contacts, inplace, legs
from gaitwalk.gaitlib.skeleton import Clip

Array = NDArray[np.float64]
Bool = NDArray[np.bool_]

SKATE_HEIGHT = 0.025  # H of Zhang et al. 2018
RATIO_HEIGHT = 0.05
RATIO_SPEED = 0.5
PATH_WINDOW_S = 1.0  # about one stride: heading and speed are compared over this window
SIDES = ("left", "right")
FOOT_JOINTS = ("ankle", "toe")


@dataclass(frozen=True)
class ContactThresholds:
    """When a foot joint counts as planted (metres, m/s, seconds).

    A joint enters a contact when it is below ``enter_height`` above its floor and slower than
    ``enter_speed``, and stays in it while below ``leave_height`` and slower than ``leave_speed``
    (hysteresis, so noise does not chop a stance up). Gaps shorter than ``min_gap_s`` are filled,
    then contacts shorter than ``min_contact_s`` dropped. A frame's speed is the larger of its
    speeds to and from its neighbours: still means it neither arrives nor leaves.

    The speed hysteresis is narrow on purpose: a joint creeping faster than 12 cm/s (4 mm a frame
    at 30 fps) is sliding or rolling off, not planted, and the heel rising at heel-off ends the
    ankle's contact. 0.12 m/s is also the tightest leave speed that keeps every stance of the
    real mocap in ``shared/data`` whole (0.1 splits CMU's); 0.2 would count the first frames of
    heel-off as planted and roughly double every figure.
    """

    enter_height: float = 0.025
    leave_height: float = 0.04
    enter_speed: float = 0.1
    leave_speed: float = 0.12
    min_contact_s: float = 0.1
    min_gap_s: float = 0.05
    floor_percentile: float = 5.0


def heights_above_floor(positions: Array, percentile: float = ContactThresholds.floor_percentile) -> Array:
    """(F, ...) heights of joints (F, ..., 3) above their own floor (a low percentile over frames)."""
    y = np.asarray(positions, dtype=np.float64)[..., 1]
    return y - np.percentile(y, percentile, axis=0)


def still_speeds(positions: Array, fps: float) -> Array:
    """(F, ...) per-frame speed (m/s): the larger of the distances to the previous and next frame, × fps."""
    p = np.asarray(positions, dtype=np.float64)
    step = np.linalg.norm(np.diff(p, axis=0), axis=-1) * fps
    if len(step) == 0:
        return np.zeros(p.shape[:-1])
    return np.maximum(np.concatenate((step[:1], step)), np.concatenate((step, step[-1:])))


def ground_speeds(positions: Array, fps: float) -> Array:
    """(F, ...) horizontal (x, z) speed by central differences (one-sided at the ends)."""
    p = np.asarray(positions, dtype=np.float64)[..., [0, 2]]
    if len(p) < 2:
        return np.zeros(p.shape[:-1])
    return np.linalg.norm(np.gradient(p, axis=0), axis=-1) * fps


def detect_contacts(positions: Array, fps: float, thresholds: ContactThresholds | None = None) -> Bool:
    """(F, K) planted masks of K joints from their (F, K, 3) positions (Y up, metres)."""
    th = thresholds or ContactThresholds()
    p = np.asarray(positions, dtype=np.float64)
    h = heights_above_floor(p, th.floor_percentile)
    v = still_speeds(p, fps)
    enter = (h < th.enter_height) & (v < th.enter_speed)
    stay = (h < th.leave_height) & (v < th.leave_speed)
    min_on = max(2, round(th.min_contact_s * fps))
    min_off = max(1, round(th.min_gap_s * fps))
    out = np.zeros(h.shape, dtype=bool)
    for k in range(h.shape[1]):
        out[:, k] = contacts.clean_runs(contacts.hysteresis(enter[:, k], stay[:, k]), min_on, min_off)
    return out


@dataclass(frozen=True)
class StanceDrift:
    """One contact of foot joint ``joint`` (column of the positions) on frames ``[start, end)``."""

    joint: int
    start: int
    end: int
    drift_mm: float


def ground_extent(points: Array) -> float:
    """Largest horizontal (x, z) distance between two of the points (N, 3), in metres."""
    g = np.asarray(points, dtype=np.float64)[:, [0, 2]]
    if len(g) < 2:
        return 0.0
    return float(np.max(np.linalg.norm(g[:, None] - g[None], axis=-1)))


def stance_drifts(positions: Array, planted: Bool) -> list[StanceDrift]:
    """Every contact of every joint: how far the joint slid on the ground plane while planted."""
    out = []
    for k in range(planted.shape[1]):
        for a, b in contacts.intervals(planted[:, k]):
            out.append(StanceDrift(k, a, b, ground_extent(positions[a:b, k]) * 1000.0))
    return sorted(out, key=lambda s: (s.start, s.joint))


def foot_skate(positions: Array, fps: float, height: float = SKATE_HEIGHT, percentile: float = ContactThresholds.floor_percentile) -> float:
    """Height-weighted foot skate of Zhang et al. 2018 (m/s) of foot joints (F, K, 3)."""
    h = np.clip(heights_above_floor(positions, percentile), 0.0, None)
    weight = np.where(h < height, 2.0 - np.exp2(h / height), 0.0)
    return float(np.mean(ground_speeds(positions, fps) * weight))


def skating_ratio(
    feet: Array,
    fps: float,
    height: float = RATIO_HEIGHT,
    speed: float = RATIO_SPEED,
    percentile: float = ContactThresholds.floor_percentile,
) -> float:
    """Share of frames in which some foot of ``feet`` (F, N feet, K joints, 3), all its joints below
    ``height``, moves faster than ``speed``."""
    low = np.all(heights_above_floor(feet, percentile) < height, axis=2)
    fast = ground_speeds(np.mean(feet, axis=2), fps) > speed
    return float(np.mean(np.any(low & fast, axis=1)))


@dataclass(frozen=True)
class Pop:
    """The worst pop: ``size_mm`` above the joint's steady level ``steady_mm`` at ``frame``."""

    size_mm: float
    frame: int
    joint: int
    steady_mm: float


def second_differences(positions: Array) -> Array:
    """(F - 2, J) ``‖p[f+1] − 2 p[f] + p[f−1]‖`` of joints (F, J, 3), for frames 1..F-2."""
    p = np.asarray(positions, dtype=np.float64)
    return np.linalg.norm(p[2:] - 2.0 * p[1:-1] + p[:-2], axis=-1)


def largest_pop(positions: Array) -> Pop:
    """The largest second difference above its joint's median, over joints (F, J, 3) and frames."""
    d2 = second_differences(positions)
    if d2.size == 0:
        return Pop(0.0, 0, 0, 0.0)
    steady = np.median(d2, axis=0)
    excess = d2 - steady
    f, j = np.unravel_index(int(np.argmax(excess)), excess.shape)
    return Pop(float(excess[f, j]) * 1000.0, int(f) + 1, int(j), float(steady[j]) * 1000.0)


def mean_jerk(positions: Array, fps: float) -> float:
    """Mean ``‖Δ³p‖ · fps³`` over joints (F, J, 3) and frames, in m/s³."""
    p = np.asarray(positions, dtype=np.float64)
    if len(p) < 4:
        return 0.0
    return float(np.mean(np.linalg.norm(np.diff(p, n=3, axis=0), axis=-1)) * fps**3)


@dataclass(frozen=True)
class PathError:
    """Ground path (F, 2) against ideal positions: distance (m), heading (degrees) and speed (m/s)
    of travel over :data:`PATH_WINDOW_S` windows; the means are over frames, errors absolute."""

    rms_m: float
    max_m: float
    heading_mean_deg: float
    heading_max_deg: float
    speed_mean: float
    speed_max: float
    frames: int


def _windowed_velocity(points: Array, half: int, fps: float) -> Array:
    """(F - 2·half, 2) velocity over ``2·half`` frames, for frames half..F-half-1."""
    return (points[2 * half :] - points[: len(points) - 2 * half]) * fps / (2 * half)


def path_error(actual: Array, ideal: Array, fps: float, window_s: float = PATH_WINDOW_S) -> PathError:
    """How far ground positions ``actual`` (F, 2) stray from ``ideal`` (F, 2), both (x, z) per frame."""
    actual = np.asarray(actual, dtype=np.float64)
    ideal = np.asarray(ideal, dtype=np.float64)
    if actual.shape != ideal.shape or actual.ndim != 2 or actual.shape[1] != 2:
        raise ValueError(f"actual and ideal: expected equal (F, 2) shapes, got {actual.shape} and {ideal.shape}")
    dist = np.linalg.norm(actual - ideal, axis=1)
    half = max(1, round(window_s * fps / 2))
    heading_err = speed_err = np.zeros(0)
    if len(actual) > 2 * half:
        va = _windowed_velocity(actual, half, fps)
        vi = _windowed_velocity(ideal, half, fps)
        si, sa = np.linalg.norm(vi, axis=1), np.linalg.norm(va, axis=1)
        speed_err = np.abs(sa - si)
        # Heading only where the ideal path moves: a standing target has no direction.
        moving = si > 0.05
        turn = np.arctan2(va[:, 0], va[:, 1]) - np.arctan2(vi[:, 0], vi[:, 1])
        heading_err = np.degrees(np.abs((turn + np.pi) % (2 * np.pi) - np.pi))[moving]

    def stat(a: Array, f: Any) -> float:
        return float(f(a)) if a.size else 0.0

    return PathError(
        rms_m=float(np.sqrt(np.mean(dist**2))),
        max_m=float(np.max(dist)),
        heading_mean_deg=stat(heading_err, np.mean),
        heading_max_deg=stat(heading_err, np.max),
        speed_mean=stat(speed_err, np.mean),
        speed_max=stat(speed_err, np.max),
        frames=len(actual),
    )


# --- clips in, reports out -----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Motion:
    """A clip's world positions in our axes: ``positions`` (F, J, 3) Y up, metres.

    feet: (2, 2) joint indices ``[leg, (ankle, toe)]``, row 0 left. pelvis: the legs' common
    ancestor. up_axis/scale/unit: how the file's numbers were read (``inferred`` when guessed
    from the body). method: how the legs were found. warnings: what the caller should be told.
    """

    names: tuple[str, ...]
    parents: NDArray[np.int64]
    positions: Array
    fps: float
    feet: NDArray[np.int64]
    pelvis: int
    up_axis: str
    scale: float
    unit: str
    method: str
    warnings: tuple[str, ...] = ()

    @property
    def foot_positions(self) -> Array:
        """(F, 2, 2, 3) ``[frame, leg (left, right), (ankle, toe)]``."""
        return self.positions[:, self.feet]

    @property
    def foot_labels(self) -> tuple[str, ...]:
        return tuple(f"{side} {joint}" for side in SIDES for joint in FOOT_JOINTS)


def _lowest_chains(parents: NDArray[np.int64], offsets: Array, positions: Array) -> NDArray[np.int64] | None:
    """(2, 2) ``(ankle, toe)`` of the two end effectors lowest most of the time, or None.

    The ankle is the toe's parent unless that is a root or shared with the other foot (IK rigs with
    single-bone feet), when the toe stands for both."""
    has_child = np.zeros(len(parents), dtype=bool)
    has_child[parents[parents >= 0]] = True
    feet: list[tuple[int, int]] = []
    for leaf in np.argsort(np.median(positions[:, :, 1], axis=0)):
        if has_child[leaf]:
            continue
        toe = int(leaf)
        # A zero-length end site sits on its parent: the parent is the toe.
        if np.linalg.norm(offsets[toe]) < 1e-9 and parents[toe] >= 0:
            toe = int(parents[toe])
        if any(toe in f for f in feet):
            continue
        ankle = int(parents[toe])
        if ankle < 0 or parents[ankle] < 0 or any(ankle in f for f in feet):
            ankle = toe
        feet.append((ankle, toe))
        if len(feet) == 2:
            return np.array(feet, dtype=np.int64)
    return None


def motion_from_clip(clip: Clip, up: str | None = None, scale: float | str | None = None) -> Motion:
    """World positions of ``clip`` in Y-up metres, with its feet.

    up: the file's up axis (``y``, ``z``, ``-z``...); scale: metres per file unit or a unit name
    (``m``, ``cm``, ``in``, ``cmu``...). Each is inferred from the body when None. Raises
    ValueError for a bad ``up``/``scale`` or a skeleton without two feet.
    """
    skel = clip.skeleton
    raw = clip.world()[1]
    warnings: list[str] = []
    try:
        found = legs.find_legs(skel)
    except legs.LegError:
        found = None
    if found is not None:
        leg_rows, pelvis, method = found.legs, found.pelvis, found.method
        up_vec = axes.infer_up(raw[:, pelvis], raw[:, leg_rows[:, 2]])[0] if up is None else axes.parse_axis(up)
        leg_units = axes.leg_length(skel, leg_rows)
        default_scale = axes.infer_scale(leg_units)
    else:
        low = _lowest_chains(
            skel.parents, skel.rest_offsets, raw if up is None else quat.rotate(axes.up_rotation(axes.parse_axis(up)), raw)
        )
        if low is None:
            raise ValueError("no two feet found: the skeleton has fewer than two end-effector chains")
        # Unnamed, odd rigs: the two lowest end effectors are the feet; their common ancestor the pelvis.
        leg_rows = np.zeros((2, 4), dtype=np.int64)
        leg_rows[:, 2:] = low
        pelvis = legs.common_ancestor(skel, int(low[0, 0]), int(low[1, 0])) or 0
        method = "lowest two end effectors"
        up_vec = axes.AXES["+y"] if up is None else axes.parse_axis(up)
        default_scale = (1.0, "m")
        if up is None or scale is None:
            warnings.append("no legs recognised: assumed Y up and metres unless --up/--scale say otherwise")
    if scale is None:
        factor, unit = default_scale
    elif isinstance(scale, str):
        factor, unit = axes.parse_scale(scale)
    else:
        factor, unit = float(scale), f"{float(scale):g} m/unit"
    positions = quat.rotate(axes.up_rotation(up_vec), raw * factor)
    if found is not None and not found.sided:
        travel = (positions[-1, pelvis] - positions[0, pelvis]) * np.array([1.0, 0.0, 1.0])
        forward = travel / max(float(np.linalg.norm(travel)), 1e-12)
        leg_rows = legs.order_by_side(leg_rows, positions[:, leg_rows[:, 0]], np.cross([0.0, 1.0, 0.0], forward))
    if found is not None and inplace.is_in_place(positions[:, pelvis], clip.fps, axes.leg_length(skel, leg_rows) * factor):
        warnings.append("the clip walks in place: its planted feet slide backwards by design, so drift and skate are large")
    return Motion(
        names=skel.names,
        parents=skel.parents,
        positions=positions,
        fps=clip.fps,
        feet=leg_rows[:, 2:].copy(),
        pelvis=int(pelvis),
        up_axis=axes.axis_label(up_vec),
        scale=factor,
        unit=unit,
        method=method,
        warnings=tuple(warnings),
    )


@dataclass(frozen=True)
class JointDrift:
    """Drift of one foot joint over its stances (mm); zeros when it never plants."""

    label: str
    stances: int
    median_mm: float
    max_mm: float


@dataclass(frozen=True)
class QualityReport:
    """Everything :func:`measure` found, JSON-ready through :meth:`to_dict`."""

    frames: int
    fps: float
    duration: float
    stances: int
    drift_median_mm: float
    drift_max_mm: float
    per_joint: list[JointDrift]
    foot_skate: float
    skating_ratio: float
    pop_mm: float
    pop_frame: int
    pop_joint: str
    pop_steady_mm: float
    jerk: float
    path: PathError | None = None
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def measure(motion: Motion, ideal: Array | None = None, thresholds: ContactThresholds | None = None) -> QualityReport:
    """All metrics of ``motion``; ``ideal`` (F', 2) ground positions per frame from frame 0 give the
    path error of the pelvis over the first min(F, F') frames."""
    p = motion.positions
    feet = motion.foot_positions.reshape(len(p), 4, 3)
    planted = detect_contacts(feet, motion.fps, thresholds)
    drifts = stance_drifts(feet, planted)
    values = np.array([d.drift_mm for d in drifts])
    per_joint = []
    for k, label in enumerate(motion.foot_labels):
        mine = np.array([d.drift_mm for d in drifts if d.joint == k])
        per_joint.append(
            JointDrift(label, len(mine), float(np.median(mine)) if mine.size else 0.0, float(mine.max()) if mine.size else 0.0)
        )
    pop = largest_pop(p)
    warnings = list(motion.warnings)
    if not drifts:
        warnings.append("no planted foot found: drift is not measured")
    path = None
    if ideal is not None:
        n = min(len(p), len(ideal))
        if n < len(p):
            warnings.append(f"path error over the first {n} of {len(p)} frames (the trajectory ends there)")
        path = path_error(p[:n, motion.pelvis][:, [0, 2]], np.asarray(ideal)[:n], motion.fps)
    return QualityReport(
        frames=len(p),
        fps=motion.fps,
        duration=(len(p) - 1) / motion.fps,
        stances=len(drifts),
        drift_median_mm=float(np.median(values)) if values.size else 0.0,
        drift_max_mm=float(values.max()) if values.size else 0.0,
        per_joint=per_joint,
        foot_skate=foot_skate(feet, motion.fps),
        skating_ratio=skating_ratio(motion.foot_positions, motion.fps),
        pop_mm=pop.size_mm,
        pop_frame=pop.frame,
        pop_joint=motion.names[pop.joint],
        pop_steady_mm=pop.steady_mm,
        jerk=mean_jerk(p, motion.fps),
        path=path,
        warnings=warnings,
    )
