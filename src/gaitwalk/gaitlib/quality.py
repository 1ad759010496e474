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

Issue 12's fidelity criteria (:func:`fidelity`), read at :data:`ANALYSIS_FPS` samples:

- **standing height** of each foot joint (ankle, toe, toe tip where the skeleton has one): the
  median of its heights over the planted frames in which it rests on the floor, within 3 mm of
  their bottom (:func:`standing_heights`); **interior drift**: the largest horizontal drift over the frames
  of a contact where the joint and its neighbours stand within 3 mm of it; **penetration**: its
  deepest dip below it, at the motion's own rate; **toe clearance**: the minimum toe clearance of each swing, the least
  local minimum of the toe's (and the tip's) height above where it stands while the foot moves
  fastest (its speed in the swing's upper quartile), between frames where the trough falls
  (:func:`swing_clearances_mm`), and a swing without one (lifted once and set down) by its
  **apex** (:func:`swing_apex`; heights above the ground under each joint, for a motion on
  uneven ground: :attr:`Motion.ground`);
- **knee flexion** (angle between thigh and shin, 0 = straight), its least, and the shares of
  frames at its least and at full extension; the knees' **peak acceleration**; the **pop ratio**
  (largest per-frame second difference of any joint over the 99th percentile of all of them);
  **pelvis height** above the toes' standing level.

:func:`compare` sets a synthesised walk beside the reference walk it came from
(:func:`reference_walk`: prepare's window of the source and whole gait cycles around it; its swing
apex the least it reads at any phase our 30 fps frames can fall at, :func:`least_apexes`).

:func:`motion_from_clip` turns a clip in its file's own axes and units into positions in ours,
finding the feet with :mod:`gaitwalk.gaitlib.prep` (rig names or shape, up from the body, the unit
from the leg length).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.prep import PrepareOptions, PrepareResult, axes, canonicalize, contacts, inplace, legs, prepare, virtual
from gaitwalk.gaitlib.prep.canonicalize import with_channels
from gaitwalk.gaitlib.skeleton import Clip, Skeleton

Array = NDArray[np.float64]
Bool = NDArray[np.bool_]

SKATE_HEIGHT = 0.025  # H of Zhang et al. 2018
RATIO_HEIGHT = 0.05
RATIO_SPEED = 0.5
PATH_WINDOW_S = 1.0  # about one stride: heading and speed are compared over this window
SIDES = ("left", "right")
FOOT_JOINTS = ("ankle", "toe")
# Issue 12's criteria are read at 30 fps samples: accelerations and per-frame second differences
# depend on the rate, so every motion is resampled to it before they are compared.
ANALYSIS_FPS = 30.0
INTERIOR_BAND = 0.003  # m: a contact's interior frames are this close to the joint's standing height
# A planted joint rests near the bottom of its planted heights, this low percentile of them (as
# prepare's contacts.REST_QUANTILE): a rare frame deeper is a dip below where it stands, not its floor.
REST_PERCENTILE = 20.0
PINNED_DEG = 0.5  # a knee within this of full extension (or of its own minimum) sits pinned there
POP_PERCENTILE = 99.0
CYCLE_SAMPLES = 101  # a gait cycle's curve, 0..100 %
SPEED_WINDOW_S = 1.0
# A reference walk is prepare's two-step window (one gait cycle) and this share of it on each side,
# so that each leg has a whole cycle between two of its own initial contacts.
REFERENCE_MARGIN = 0.6
# A foot is down (stance, not swing) when one of its joints is this near where it stands and this
# slow: a swinging foot moves faster through all but the first and last frames of its swing.
DOWN_HEIGHT = 0.025
DOWN_SPEED = 0.5
# Down spells closer than this are one stance (a toe lifting for a frame or two); the quickest swing
# of a walk lasts twice as long. Shorter spells are a swing foot skimming the floor.
MIN_SWING_S = 0.2
MIN_STANCE_S = 0.1
# Initial contacts are found to the nearest frame, a few % of a cycle: a cycle's knee curve is
# registered to the reference's by the circular shift within this share of the cycle that fits best.
MAX_PHASE_SHIFT = 0.08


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


# --- fidelity to a walk (issue 12's criteria) ------------------------------------------------------


def at_rate(values: Array, fps: float, rate: float = ANALYSIS_FPS) -> Array:
    """(F', ...) ``values`` (F, ...) sampled at ``fps`` resampled to ``rate`` by linear interpolation,
    from the first frame over the whole duration."""
    v = np.asarray(values, dtype=np.float64)
    if len(v) < 2 or abs(fps - rate) < 1e-9:
        return v.copy()
    x = np.arange(int(np.floor((len(v) - 1) / fps * rate + 1e-9)) + 1) * (fps / rate)
    i = np.clip(np.floor(x).astype(np.int64), 0, len(v) - 2)
    u = (x - i).reshape((-1,) + (1,) * (v.ndim - 1))
    return (1.0 - u) * v[i] + u * v[i + 1]


def standing_heights(heights: Array, planted: Bool, band: float = INTERIOR_BAND) -> Array:
    """(K,) the height each of K joints stands at: the median of its heights (F, K) over the
    planted frames (F, K) in which it rests, within ``band`` of the bottom of its planted heights
    (their :data:`REST_PERCENTILE`); its floor (a low percentile of all its heights) when it
    never plants.

    A planted frame more than ``band`` above that bottom is the joint lifting slowly enough to
    count as planted (a toe tip rocking up as the toes bend through the stance, a toe held clear
    of the floor while its heel is down, a heel creeping up at heel-off), not where it stands:
    the median of every planted frame depended on how many of those the detector kept (CMU 131's
    toe tip stood 50.7 mm high in our walk, 44.4 in the take, resting on the floor at 46.0 and
    44.1), and read the tip's return to the floor as penetration."""
    h = np.asarray(heights, dtype=np.float64)
    out = np.percentile(h, ContactThresholds.floor_percentile, axis=0)
    for k in range(h.shape[1]):
        mine = h[planted[:, k], k]
        if mine.size:
            out[k] = np.median(mine[mine <= np.percentile(mine, REST_PERCENTILE) + band])
    return out


def interior_runs(heights: Array, standing: float, band: float = INTERIOR_BAND) -> list[tuple[int, int]]:
    """``[start, end)`` runs of frames where a joint's height (F,), and its height on the frames
    before and after, are within ``band`` of ``standing``: the interiors of its contacts."""
    near = np.abs(np.asarray(heights) - standing) <= band
    interior = np.zeros_like(near)
    interior[1:-1] = near[:-2] & near[1:-1] & near[2:]
    return contacts.intervals(interior)


def interior_drifts_mm(positions: Array, standing: float, band: float = INTERIOR_BAND) -> list[float]:
    """Per contact of one joint (positions (F, 3)): the largest horizontal distance between two of
    its interior frames, in mm."""
    return [ground_extent(positions[a:b]) * 1000.0 for a, b in interior_runs(positions[:, 1], standing, band)]


def penetration_mm(heights: Array, standing: float) -> float:
    """How far a joint (heights (F,)) dips below the height it stands at, in mm (0 if never)."""
    return max(0.0, (standing - float(np.min(heights))) * 1000.0)


def foot_down(clearance: Array, speed: Array, fps: float) -> Bool:
    """(F,) when a foot is down: one of its joints within :data:`DOWN_HEIGHT` of where it stands
    (``clearance`` (F, K), m) and slower than :data:`DOWN_SPEED` (``speed`` (F, K), m/s); gaps
    shorter than :data:`MIN_SWING_S` filled, stances shorter than :data:`MIN_STANCE_S` dropped.
    Looser than a contact: a foot shuffling on the floor is down, though not planted."""
    down = np.any((np.asarray(clearance) < DOWN_HEIGHT) & (np.asarray(speed) < DOWN_SPEED), axis=1)
    return contacts.clean_runs(down, max(1, round(MIN_STANCE_S * fps)), max(1, round(MIN_SWING_S * fps)))


def swings(down: Bool) -> list[tuple[int, int]]:
    """``[start, end)`` frames between two stances of a foot (``down`` (F,)): its whole swings."""
    runs = contacts.intervals(np.asarray(down, dtype=bool))
    return [(b, c) for (_, b), (c, _) in itertools.pairwise(runs)]


def minimum_clearance(clearance: Array, speed: Array) -> float | None:
    """The minimum toe clearance of one swing of one foot point (``clearance`` (S,): its height
    above where it stands over the swing, m; ``speed`` (S,): the foot's speed along the ground),
    or None when the swing has none. Minimum toe clearance is the local minimum the toe's height
    reaches about halfway through swing, where the foot moves fastest (Winter 1991; Moosabhoy &
    Gard 2006); an MTC event is a local minimum while the foot's speed is in the upper quartile of
    its swing's (Schulz 2011, who counts swings without one as having no MTC event): the least
    such, refined to the bottom of the parabola through it and its neighbours, the trough's own
    depth wherever the frames fall in it. A slow foot's dip (the toe tip at toe-off, a foot
    settling to land) is not one."""
    c = np.asarray(clearance, dtype=np.float64)
    fast = np.asarray(speed) >= np.percentile(speed, 75.0)
    troughs = [i for i in range(1, len(c) - 1) if fast[i] and c[i] <= c[i - 1] and c[i] <= c[i + 1]]
    if not troughs:
        return None
    i = min(troughs, key=lambda f: float(c[f]))
    return _parabola_extremum(float(c[i - 1]), float(c[i]), float(c[i + 1]))


def _parabola_extremum(before: float, middle: float, after: float) -> float:
    """The extremum of the parabola through three evenly spaced samples about a local minimum or
    maximum at ``middle`` (``middle`` itself when they lie on a line)."""
    curvature = before - 2.0 * middle + after
    return middle - (before - after) ** 2 / (8.0 * curvature) if curvature != 0.0 else middle


def swing_apex(clearance: Array) -> float:
    """The highest ``clearance`` (S,) of one swing of one foot point (m), refined to the top of the
    parabola through it and its neighbours, as :func:`minimum_clearance` refines a trough: a
    stationary point, so where the frames fall barely moves it, unlike a point of the climb."""
    c = np.asarray(clearance, dtype=np.float64)
    i = int(np.argmax(c))
    return _parabola_extremum(float(c[i - 1]), float(c[i]), float(c[i + 1])) if 0 < i < len(c) - 1 else float(c[i])


def swing_apexes_mm(clearance: Array, down: Bool) -> list[float]:
    """Per whole swing of a foot (``down`` (F,)): the :func:`swing_apex` of one of its points
    (``clearance`` (F,): its height above where it stands, m), in mm."""
    return [swing_apex(clearance[a:b]) * 1000.0 for a, b in swings(down)]


def swing_clearances_mm(clearance: Array, down: Bool, speed: Array) -> list[float]:
    """Per whole swing of a foot (``down`` (F,)) that has one: the :func:`minimum_clearance` of one
    of its points (``clearance`` (F,): its height above where it stands, m; ``speed`` (F,): the
    foot's speed along the ground, m/s), in mm."""
    out = []
    for a, b in swings(down):
        least = minimum_clearance(clearance[a:b], speed[a:b])
        if least is not None:
            out.append(least * 1000.0)
    return out


def knee_flexion_deg(hip: Array, knee: Array, ankle: Array) -> Array:
    """(F,) angle between thigh (hip to knee) and shin (knee to ankle), degrees; 0 = straight."""
    thigh, shin = np.asarray(knee) - np.asarray(hip), np.asarray(ankle) - np.asarray(knee)
    cos = np.sum(thigh * shin, axis=-1) / np.maximum(np.linalg.norm(thigh, axis=-1) * np.linalg.norm(shin, axis=-1), 1e-12)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def peak_acceleration(positions: Array, fps: float) -> float:
    """Largest ``‖Δ²p‖ · fps²`` of points (F, K, 3) over points and frames, in m/s²."""
    d2 = second_differences(positions)
    return float(d2.max()) * fps * fps if d2.size else 0.0


def pop_ratio(positions: Array, percentile: float = POP_PERCENTILE) -> float:
    """The largest per-frame second difference of any joint (F, J, 3) over the ``percentile`` of all
    of them: about 1 for smooth motion, d over the motion's level for a jump of d."""
    d2 = second_differences(positions)
    if d2.size == 0 or d2.max() == 0.0:
        return 0.0
    return float(d2.max() / max(float(np.percentile(d2, percentile)), 1e-12))


def walking_speed(pelvis: Array, fps: float, window_s: float = SPEED_WINDOW_S) -> float:
    """Median ground speed of the pelvis (F, 3) over windows of ``window_s`` (the sway and surge of
    each step averaged out), m/s; 0 for a motion shorter than a window."""
    half = max(1, round(window_s * fps / 2))
    if len(pelvis) <= 2 * half:
        return 0.0
    ground = np.asarray(pelvis)[:, [0, 2]]
    return float(np.median(np.linalg.norm(_windowed_velocity(ground, half, fps), axis=1)))


def initial_contacts(down: Bool) -> list[int]:
    """Frames where a foot's stance (``down`` (F,)) begins (not one already under way on the first frame)."""
    return [a for a, _ in contacts.intervals(np.asarray(down, dtype=bool)) if a > 0]


def cycle_curves(values: Array, ics: list[int], samples: int = CYCLE_SAMPLES) -> Array:
    """(C, samples) ``values`` (F,) over each gait cycle between consecutive initial contacts
    ``ics``, on 0..100 % of the cycle (linear interpolation)."""
    phase = np.linspace(0.0, 1.0, samples)
    frames = np.arange(len(values))
    return np.array([np.interp(a + phase * (b - a), frames, values) for a, b in itertools.pairwise(ics)]).reshape(-1, samples)


def registered(cycles: Array, reference: Array, max_shift: float = MAX_PHASE_SHIFT) -> Array:
    """(C, S) each cycle curve of ``cycles`` (C, S), on 0..100 % with its ends at initial contacts,
    shifted circularly by the whole number of samples within ``max_shift`` of the cycle that brings
    it nearest ``reference`` (S,) (RMS)."""
    n = cycles.shape[1] - 1
    limit = round(max_shift * n)
    out = np.array(cycles, dtype=np.float64)
    for c, curve in enumerate(cycles):
        options = [np.append(np.roll(curve[:-1], k), np.roll(curve[:-1], k)[0]) for k in range(-limit, limit + 1)]
        out[c] = min(options, key=lambda o: float(np.sum((o - reference) ** 2)))
    return out


# --- clips in, reports out -----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Motion:
    """A clip's world positions in our axes: ``positions`` (F, J, 3) Y up, metres.

    legs: (2, 4) joint indices ``[leg, (thigh, knee, ankle, toe)]``, row 0 left; thigh and knee are
    -1 where the rig does not say (two bare end-effector chains). pelvis: the legs' common
    ancestor. tips: (F, 2, 3) each toe's tip (its End Site, or its one leaf child joint), or None
    where the skeleton has none. up_axis/scale/unit: how the file's numbers were read (``inferred``
    when guessed from the body). method: how the legs were found. warnings: what the caller should
    be told. ground: the ground's height at (x, z) (arrays), for a motion on uneven ground: foot
    heights, contacts and the pelvis height are then measured above it (None: a level floor).
    """

    names: tuple[str, ...]
    parents: NDArray[np.int64]
    positions: Array
    fps: float
    legs: NDArray[np.int64]
    pelvis: int
    up_axis: str
    scale: float
    unit: str
    method: str
    warnings: tuple[str, ...] = ()
    tips: Array | None = None
    ground: Callable[[Array, Array], Array] | None = None

    @property
    def feet(self) -> NDArray[np.int64]:
        """(2, 2) ``[leg, (ankle, toe)]`` joint indices."""
        return self.legs[:, 2:]

    @property
    def foot_positions(self) -> Array:
        """(F, 2, 2, 3) ``[frame, leg (left, right), (ankle, toe)]``."""
        return self.positions[:, self.feet]

    @property
    def foot_labels(self) -> tuple[str, ...]:
        return tuple(f"{side} {joint}" for side in SIDES for joint in FOOT_JOINTS)


def above_ground(points: Array, ground: Callable[[Array, Array], Array] | None) -> Array:
    """``points`` (..., 3) with their heights taken above ``ground`` (x, z) → y; as they are without one."""
    p = np.asarray(points, dtype=np.float64)
    if ground is None:
        return p
    out = p.copy()
    out[..., 1] -= np.asarray(ground(p[..., 0], p[..., 2]), dtype=np.float64)
    return out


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


def motion_from_clip(
    clip: Clip,
    up: str | None = None,
    scale: float | str | None = None,
    end_sites: Mapping[str, ArrayLike] | None = None,
    tips_m: Mapping[str, ArrayLike] | None = None,
    feet_m: Mapping[str, ArrayLike] | None = None,
) -> Motion:
    """World positions of ``clip`` in Y-up metres, with its legs.

    up: the file's up axis (``y``, ``z``, ``-z``...); scale: metres per file unit or a unit name
    (``m``, ``cm``, ``in``, ``cmu``...). Each is inferred from the body when None. end_sites:
    offsets (file units, in the joint's own frame) of End Sites by joint name, as a BVH has them:
    a toe's is its tip. tips_m: the same in metres, from another file of this skeleton (the clip a
    walk was synthesised from), for joints without their own. feet_m: the virtual ankles' and
    toes' offsets (metres, by name) of an IK rig or a foot without a toe, as prepare placed them on
    the clip a walk was synthesised from (:attr:`ReferenceWalk.feet_m`): otherwise they are derived
    from this clip's own frames, so the walk and its reference would be measured at different toes.
    Raises ValueError for a bad ``up``/``scale`` or a skeleton without two feet.
    """
    source, skel = clip, clip.skeleton
    raw_rot, raw = clip.world()
    warnings: list[str] = []
    try:
        found = legs.find_legs(skel)
    except legs.LegError:
        found = None
    if found is not None:
        leg_rows, pelvis, method = found.legs, found.pelvis, found.method
        up_vec = axes.infer_up(raw[:, pelvis], raw[:, leg_rows[:, 2]])[0] if up is None else axes.parse_axis(up)
        if found.needs_virtual:
            # An IK rig's feet hang off the root, or a foot has no toe: measure them as prepare
            # sees them, through the virtual ankle (on the foot) and toe (rigid with it).
            attached = virtual.attach_feet(clip, found.legs, up_vec)
            clip, skel, leg_rows = attached.clip, attached.clip.skeleton, attached.legs
            raw_rot, raw = clip.world()
        leg_units = axes.leg_length(skel, leg_rows)
        default_scale = axes.infer_scale(leg_units)
    else:
        low = _lowest_chains(
            skel.parents, skel.rest_offsets, raw if up is None else quat.rotate(axes.up_rotation(axes.parse_axis(up)), raw)
        )
        if low is None:
            raise ValueError("no two feet found: the skeleton has fewer than two end-effector chains")
        # Unnamed, odd rigs: the two lowest end effectors are the feet; their common ancestor the pelvis.
        leg_rows = np.full((2, 4), -1, dtype=np.int64)
        leg_rows[:, 2:] = low
        for k in range(2):
            knee = int(skel.parents[low[k, 0]]) if low[k, 0] != low[k, 1] else -1
            if knee >= 0 and skel.parents[knee] >= 0:
                leg_rows[k, :2] = (int(skel.parents[knee]), knee)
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
    if found is not None and found.needs_virtual and feet_m:
        # Attached again at the given feet, in this clip's unit (read from its legs as they came).
        given = {name: np.asarray(offset, dtype=np.float64) / factor for name, offset in feet_m.items()}
        attached = virtual.attach_feet(source, found.legs, up_vec, offsets=given)
        clip, skel, leg_rows = attached.clip, attached.clip.skeleton, attached.legs
        raw_rot, raw = clip.world()
    positions = quat.rotate(axes.up_rotation(up_vec), raw * factor)
    if found is not None and not found.sided:
        travel = (positions[-1, pelvis] - positions[0, pelvis]) * np.array([1.0, 0.0, 1.0])
        forward = travel / max(float(np.linalg.norm(travel)), 1e-12)
        leg_rows = legs.order_by_side(leg_rows, positions[:, leg_rows[:, 0]], np.cross([0.0, 1.0, 0.0], forward))
    if found is not None and inplace.is_in_place(positions[:, pelvis], clip.fps, axes.leg_length(skel, leg_rows) * factor):
        warnings.append("the clip walks in place: its planted feet slide backwards by design, so drift and skate are large")
    offsets = {name: np.asarray(o, dtype=np.float64) / factor for name, o in (tips_m or {}).items()} | dict(end_sites or {})
    tips = _toe_tips(skel, leg_rows[:, 3], raw_rot, raw, offsets)
    return Motion(
        names=skel.names,
        parents=skel.parents,
        positions=positions,
        fps=clip.fps,
        legs=leg_rows.copy(),
        pelvis=int(pelvis),
        up_axis=axes.axis_label(up_vec),
        scale=factor,
        unit=unit,
        method=method,
        warnings=tuple(warnings),
        tips=None if tips is None else quat.rotate(axes.up_rotation(up_vec), tips * factor),
    )


def _toe_tips(skel: Skeleton, toes: NDArray[np.int64], rot: Array, pos: Array, end_sites: Mapping[str, ArrayLike]) -> Array | None:
    """(F, 2, 3) file-space tips of both toes (End Site, else a sole leaf child), or None unless both have one."""
    tips = []
    for toe in (int(t) for t in toes):
        children = skel.children(toe)
        if skel.names[toe] in end_sites:
            offset = np.asarray(end_sites[skel.names[toe]], dtype=np.float64)
            tips.append(pos[:, toe] + quat.rotate(rot[:, toe], offset))
        elif len(children) == 1 and not skel.children(children[0]):
            tips.append(pos[:, children[0]])
        else:
            return None
    return np.stack(tips, axis=1)


POINTS = ("ankle", "toe", "toe tip")
ANKLE_POINT, TOE_POINT, TIP_POINT = range(3)


@dataclass(frozen=True)
class FootJoint:
    """One foot joint (``left ankle``, ``right toe tip``...): the height it stands at (m, Y), how
    many contacts have interior frames, the largest horizontal drift over one contact's interior
    frames (mm), its deepest dip below its standing height (mm) and, for a toe or tip, the least
    minimum toe clearance of its swings (mm; None for an ankle, or without one: see
    :func:`swing_clearances_mm`) and the least apex of its swings (mm; None for an ankle or
    without a whole swing: :func:`swing_apexes_mm`)."""

    label: str
    standing_m: float
    contacts: int
    drift_mm: float
    penetration_mm: float
    clearance_mm: float | None = None
    apex_mm: float | None = None


@dataclass(frozen=True)
class Knee:
    """One knee's flexion (degrees, 0 = straight): its least and most, the share of frames within
    :data:`PINNED_DEG` of its own least, and the share within it of full extension."""

    leg: str
    min_deg: float
    max_deg: float
    at_min_share: float
    straight_share: float


@dataclass(frozen=True)
class Fidelity:
    """Issue 12's criteria measured on one motion, at :data:`ANALYSIS_FPS` samples.

    speed: median pelvis ground speed (m/s). feet: per leg its ankle, toe and toe tip (when the
    skeleton has one). planted_drift_mm: the worst interior drift of an ankle or toe;
    penetration_mm: the deepest dip of any foot joint. toe_clearance_mm: per leg, the least minimum
    toe clearance of its swings, the mid-swing trough of its toe (and tip) above where they stand
    (None without a whole swing that has one, see :func:`swing_clearances_mm`). swing_height_mm:
    per leg, the least apex of its swings at its lower toe point (None without a whole swing). knees: per
    leg with a thigh and knee. knee_accel: the knee joints' peak acceleration (m/s²). pop_ratio: see
    :func:`pop_ratio`. Pelvis heights are above the toes' standing level (m).
    """

    fps: float
    frames: int
    speed: float
    feet: list[FootJoint]
    planted_drift_mm: float
    penetration_mm: float
    toe_clearance_mm: list[float | None]
    swing_height_mm: list[float | None]
    knees: list[Knee]
    knee_accel: float
    pop_ratio: float
    pelvis_lowest_m: float
    pelvis_mean_m: float


@dataclass(frozen=True, eq=False)
class _Analysis:
    """A motion at the analysis rate: positions (F, J, 3), foot points (F, 2, K, 3), their planted
    masks (F, 2, K) and standing heights (2, K), when each foot is down (F, 2, see :func:`foot_down`)
    and each knee's flexion (F,) (None for a leg without thigh and knee); and each foot point's
    lowest height (2, K) at the motion's own rate, where a dip between two analysis samples is
    still as deep as it is (CMU 131's toe tip reaches 39.0 mm at toe-off at its 120 fps, its 30 fps
    samples 41.7)."""

    positions: Array
    feet: Array
    planted: Bool
    standing: Array
    foot_down: Bool
    flexion: list[Array | None]
    lowest: Array


def _analyse(motion: Motion, thresholds: ContactThresholds | None = None) -> _Analysis:
    fps = ANALYSIS_FPS
    native = motion.positions[:, motion.feet]
    if motion.tips is not None:
        native = np.concatenate((native, motion.tips[:, :, None]), axis=2)
    lowest = np.min(above_ground(native, motion.ground)[..., 1], axis=0)
    p = at_rate(motion.positions, motion.fps, fps)
    feet = above_ground(at_rate(native, motion.fps, fps), motion.ground)
    f, k = len(p), feet.shape[2]
    planted = detect_contacts(feet.reshape(f, 2 * k, 3), fps, thresholds).reshape(f, 2, k)
    standing = standing_heights(feet[..., 1].reshape(f, 2 * k), planted.reshape(f, 2 * k)).reshape(2, k)
    flexion: list[Array | None] = []
    for thigh, knee, ankle, _ in motion.legs:
        flexion.append(knee_flexion_deg(p[:, thigh], p[:, knee], p[:, ankle]) if thigh >= 0 and knee >= 0 else None)
    speed = still_speeds(feet, fps)
    down = np.stack([foot_down(feet[:, leg, :, 1] - standing[leg], speed[:, leg], fps) for leg in range(2)], axis=1)
    return _Analysis(p, feet, planted, standing, down, flexion, lowest)


def _fidelity(motion: Motion, a: _Analysis) -> Fidelity:
    fps = ANALYSIS_FPS
    feet: list[FootJoint] = []
    clearance: list[float | None] = []
    height: list[float | None] = []
    for leg, side in enumerate(SIDES):
        speed = ground_speeds(a.feet[:, leg, TOE_POINT], fps)
        troughs: list[float] = []
        apexes: list[float] = []
        for k in range(a.feet.shape[2]):
            standing = float(a.standing[leg, k])
            drifts = interior_drifts_mm(a.feet[:, leg, k], standing)
            dip = penetration_mm(a.lowest[leg, k : k + 1], standing)
            lift = a.feet[:, leg, k, 1] - standing
            swung = swing_clearances_mm(lift, a.foot_down[:, leg], speed) if k >= TOE_POINT else []
            tops = swing_apexes_mm(lift, a.foot_down[:, leg]) if k >= TOE_POINT else []
            trough = min(swung) if swung else None
            apex = min(tops) if tops else None
            troughs += [trough] if trough is not None else []
            apexes += [apex] if apex is not None else []
            feet.append(FootJoint(f"{side} {POINTS[k]}", standing, len(drifts), max(drifts, default=0.0), dip, trough, apex))
        clearance.append(min(troughs) if troughs else None)
        height.append(min(apexes) if apexes else None)
    knees = []
    for leg, flex in enumerate(a.flexion):
        if flex is not None and flex.size:
            low = float(flex.min())
            knees.append(
                Knee(SIDES[leg], low, float(flex.max()), float(np.mean(flex <= low + PINNED_DEG)), float(np.mean(flex <= PINNED_DEG)))
            )
    knee_joints = [int(knee) for (thigh, knee, _, _), flex in zip(motion.legs, a.flexion, strict=True) if flex is not None]
    pelvis = above_ground(a.positions[:, motion.pelvis], motion.ground)[:, 1] - float(np.mean(a.standing[:, TOE_POINT]))
    return Fidelity(
        fps=fps,
        frames=len(a.positions),
        speed=walking_speed(a.positions[:, motion.pelvis], fps),
        feet=feet,
        planted_drift_mm=max((j.drift_mm for j in feet if not j.label.endswith("tip")), default=0.0),
        penetration_mm=max((j.penetration_mm for j in feet), default=0.0),
        toe_clearance_mm=clearance,
        swing_height_mm=height,
        knees=knees,
        knee_accel=peak_acceleration(a.positions[:, knee_joints], fps) if knee_joints else 0.0,
        pop_ratio=pop_ratio(a.positions),
        pelvis_lowest_m=float(pelvis.min()),
        pelvis_mean_m=float(pelvis.mean()),
    )


def fidelity(motion: Motion, thresholds: ContactThresholds | None = None) -> Fidelity:
    """Issue 12's criteria on ``motion`` alone (see :class:`Fidelity`)."""
    return _fidelity(motion, _analyse(motion, thresholds))


@dataclass(frozen=True, eq=False)
class ReferenceWalk:
    """The walk a synthesis from a clip should reproduce: ``motion``, the clip over prepare's
    two-step window (``window_s``, in the clip's time; a short loop tiled ``tiled`` times first, as
    prepare does) and :data:`REFERENCE_MARGIN` of it on each side, so each leg has a whole gait
    cycle; ``speed``, its walking speed (m/s), measured as :func:`walking_speed` measures ours;
    ``tips_m``: its End Site offsets in metres, for a walk synthesised from it (``tips_m`` of
    :func:`motion_from_clip`); ``feet_m``: the virtual ankles and toes prepare gave the rig (offsets
    in metres by name), at which it and every phase are measured, and a walk synthesised from it
    must be (``feet_m`` of :func:`motion_from_clip`); ``phases``: the same walk with its
    :data:`ANALYSIS_FPS` samples falling at other phases of the take, frame for frame as many (see
    :func:`reference_walk`), read for the swing apex only."""

    motion: Motion
    speed: float
    window_s: tuple[float, float]
    tiled: int
    tips_m: dict[str, Array] = field(default_factory=dict)
    phases: tuple[Motion, ...] = ()
    feet_m: dict[str, Array] = field(default_factory=dict)


def reference_walk(
    clip: Clip,
    up: str | None = None,
    scale: float | str | None = None,
    end_sites: Mapping[str, ArrayLike] | None = None,
    prepared: PrepareResult | None = None,
    margin: float = REFERENCE_MARGIN,
    phases: Sequence[Clip] = (),
    keyed_phases: int = 0,
) -> ReferenceWalk:
    """``clip`` (the file's axes and units) as a reference walk, with ``prepare``'s window
    (``prepared``, or prepared here with ``up``/``scale``): placed as prepare placed it, a short
    loop tiled and an in-place walk given its travel back as prepare does, so its planted feet
    stand still.

    phases: the take of ``clip`` sampled at other sub-frame offsets, frame for frame as many
    (:func:`gaitwalk.io.clips.read_phases`), each made a reference walk the same way, the loop
    tiled with ``clip``'s period; a clip at a multiple of :data:`ANALYSIS_FPS` adds the analysis
    samples starting on each of its own frames between two of them. Our walk's 30 fps frames fall
    anywhere in its swings, so the reference's swing apex is the least any phase reads (a 24 fps
    take's keyed peak, read at 30 fps, tops 419-426 mm by phase).

    keyed_phases: for a clip whose frames are its file's keys (``LoadedClip.keyed``: a glTF read
    at its keys' rate), what the keys say between them is known (local rotations slerped,
    translations lerped: :func:`keyed_takes`), so the take is tiled at its own rate, as prepare
    tiles it, and read from that at :data:`ANALYSIS_FPS` at ``keyed_phases`` phases of an analysis
    frame (the k-th k / keyed_phases of a frame later; the first is the reference, the others its
    phases), each then given its travel as prepare gives it: a loop of 23 keys at 24 fps is tiled
    every 23/24 s, where a 30 fps read of it could only be tiled every 29 or 28 frames. Not with
    ``phases``.

    Raises PrepareError when the clip holds no walk, ValueError as :func:`motion_from_clip` does,
    or when a phase's frames are not the clip's."""
    if phases and keyed_phases:
        raise ValueError("phases and keyed_phases: give one or the other")
    for take in phases:
        if take.num_frames != clip.num_frames or abs(take.fps - clip.fps) > 1e-9:
            frames = f"{take.num_frames} frames at {take.fps:g} fps; the clip, {clip.num_frames} at {clip.fps:g}"
            raise ValueError(f"a phase of the take has {frames}")
    result = prepared if prepared is not None else prepare(clip, PrepareOptions(up=up, scale=scale))
    report = result.report
    first = axes.place(clip, result.placement)
    period = inplace.loop_period(first) if report.tiled else None
    # Every phase travels as far a period as the clip: its frame after the period is not its first's pose.
    travel = None if period is None else inplace.period_travel(first, period)
    warnings: tuple[str, ...] = ()
    if report.in_place:
        warnings = ("the reference walks in place: its travel is rebuilt from its planted feet, as prepare does",)
    sites = {name: np.asarray(offset, dtype=np.float64) * report.scale for name, offset in (end_sites or {}).items()}
    # One placement of the virtual feet, prepare's: placed from each phase's own frames, a toe sat
    # up to 13 mm elsewhere on the foot from phase to phase (RobotExpressive's right).
    feet = virtual.offsets_of(result.canonical.clip.skeleton, result.canonical.virtual)

    def tiled(take: Clip) -> Clip:
        work = axes.place(take, result.placement)
        return work if period is None else inplace.tile(work, period, report.tiled, travel)

    def travelled(work: Clip) -> Clip:
        if not report.in_place:
            return work
        found = legs.find_legs(work.skeleton)
        if found.needs_virtual:
            # Rebuilt at the feet prepare rebuilds it at, an IK rig's virtual ankles and toes
            # (appended after the rig's joints), whose root then carries the travel.
            attached = virtual.attach_feet(work, found.legs, axes.AXES["+y"], offsets=feet)
            moved = inplace.reconstruct_travel(attached.clip, attached.legs, report.leg_length)
            return with_channels(work, np.array(work.rotations), moved.local_translations()[:, : len(work.skeleton.names)])
        return inplace.reconstruct_travel(work, found.legs, report.leg_length)

    def placed(work: Clip) -> Motion:
        motion = motion_from_clip(work, "y", 1.0, sites, feet_m=feet)
        return replace(motion, up_axis=report.up_axis, scale=report.scale, unit=report.unit, warnings=warnings)

    def cropped(motion: Motion, a: int, b: int) -> Motion:
        b = min(len(motion.positions), b)
        return replace(motion, positions=motion.positions[a:b], tips=None if motion.tips is None else motion.tips[a:b])

    if keyed_phases:
        # Tiled at the keys' rate, where a loop's period is whole frames, then read at the analysis
        # rate, each phase given its travel there as a phase read from the file at that rate was.
        takes = [placed(travelled(take)) for take in keyed_takes(tiled(clip), keyed_phases)]
        per_sample = 1
    else:
        takes = [placed(travelled(tiled(take))) for take in (clip, *phases)]
        ratio = takes[0].fps / ANALYSIS_FPS
        per_sample = round(ratio) if abs(ratio - round(ratio)) < 1e-9 else 1
    motion = takes[0]
    start, end = (float(t) for t in report.window_seconds)
    extra = margin * (end - start)
    a = max(0, int(np.floor((start - extra) * motion.fps)))
    b = int(np.ceil((end + extra) * motion.fps)) + 1
    reference = cropped(motion, a, b)
    others = [cropped(m, a + s, b + s) for m in takes for s in range(per_sample)][1:]
    speed = walking_speed(at_rate(reference.positions[:, reference.pelvis], reference.fps), ANALYSIS_FPS)
    return ReferenceWalk(reference, speed, (start, end), report.tiled, sites, tuple(others), feet)


def keyed_takes(clip: Clip, count: int, rate: float = ANALYSIS_FPS) -> list[Clip]:
    """``clip`` (frames that are keys, see :func:`reference_walk`) read at ``rate`` from its first
    frame and ``count - 1`` times more, the k-th ``k / count`` of a frame later, frame for frame as
    many (as many as the last fits): local rotations slerped and translations lerped between its
    frames."""
    ratio = clip.fps / rate  # the clip's frames per frame at ``rate``
    last = (count - 1) / count * ratio
    frames = int(np.floor((clip.num_frames - 1 - last) / ratio + 1e-9))
    if frames < 1:
        raise ValueError(f"the take is shorter than two frames at {rate:g} fps")
    out = []
    for k in range(count):
        start = k / count * ratio
        taken = canonicalize.resample(clip, start, start + frames * ratio, frames)
        out.append(replace(taken, fps=rate))
    return out


@dataclass(frozen=True)
class Comparison:
    """A synthesised walk against the reference walk it came from (see :func:`compare`).

    reference: the reference's own :class:`Fidelity`, its swing apexes the least over its phases
    (:func:`least_apexes`). speed_ratio: our speed over the reference's.
    penetration_excess_mm: the most a foot joint dips below where it stands beyond what the same
    joint does in the reference. toe_clearance_deficit_mm: per leg, how much less minimum toe
    clearance ours has at the toe point lowest at the reference's (0 when at least as much; None
    when no leg has one in both). swing_height_deficit_mm: per leg whose reference swings have no
    minimum toe clearance (each lifted once and set down, one peak), how much lower ours' swing
    apex is at the toe point lowest at the reference's apex (0 when at least as high; None when
    no leg is compared so). knee_overextension_deg: how far a knee extends
    past the reference's least flexion. knee_pinned_share: the share of frames a knee sits at full
    extension, on a leg whose reference knee never straightens. knee_curve_rms_deg/max_deg: knee
    flexion against the reference's mean gait cycle, per gait cycle (worst cycle; None without a
    whole cycle on either side); cycles: how many of ours were compared. knee_accel_ratio: our peak
    knee acceleration over the reference's, divided by (v / v_ref)² above the reference's speed
    (knee_accel_raw_ratio: undivided). pelvis_drop_cm: how far our lowest pelvis is below the
    reference's lowest.
    """

    reference: Fidelity
    speed_ratio: float
    penetration_excess_mm: float
    toe_clearance_deficit_mm: float | None
    swing_height_deficit_mm: float | None
    knee_overextension_deg: float
    knee_pinned_share: float
    knee_curve_rms_deg: float | None
    knee_curve_max_deg: float | None
    cycles: int
    knee_accel_raw_ratio: float
    knee_accel_ratio: float
    pelvis_drop_cm: float


def least_apexes(walk: Fidelity, phases: Sequence[Fidelity]) -> Fidelity:
    """``walk`` with each foot point's swing apex, and each leg's swing height, the least that it or
    any of ``phases`` (the same walk sampled at other phases) reads: where frames can fall in a
    swing, the lowest its top can look."""

    def least(values: Sequence[float | None]) -> float | None:
        known = [v for v in values if v is not None]
        return min(known) if known else None

    apexes = [{j.label: j.apex_mm for j in p.feet} for p in phases]
    feet = [replace(j, apex_mm=least([j.apex_mm, *(p.get(j.label) for p in apexes)])) for j in walk.feet]
    heights = [least([h, *(p.swing_height_mm[leg] for p in phases)]) for leg, h in enumerate(walk.swing_height_mm)]
    return replace(walk, feet=feet, swing_height_mm=heights)


def same_skeleton(ours: Motion, reference: Motion, name: str = "the motion") -> str | None:
    """None when both have the same joints (by name, in any order), else what differs, calling ours ``name``."""
    if sorted(ours.names) == sorted(reference.names):
        return None
    missing = [n for n in reference.names if n not in ours.names]
    extra = [n for n in ours.names if n not in reference.names]

    def listed(names: list[str]) -> str:
        return ", ".join(names[:3]) + (" ..." if len(names) > 3 else "")

    parts = [f"lacks {listed(missing)}" if missing else "", f"has {listed(extra)}" if extra else ""]
    differs = " and ".join(p for p in parts if p)
    return f"not the same skeleton as {name} ({len(reference.names)} joints against its {len(ours.names)}; {name} {differs})"


def compare(ours: Motion, reference: ReferenceWalk, thresholds: ContactThresholds | None = None) -> Comparison:
    """``ours`` (a walk synthesised from the reference's clip) against ``reference``.

    The walks need no phase alignment: knee flexion is compared **per gait cycle** (each of our
    cycles between two initial contacts of a foot, on 0..100 % of the cycle, registered by
    :func:`registered` to the mean of the reference's cycles of the same leg and compared with it);
    every other figure is a **statistic of each walk** (least, most, share, peak), set side by
    side. Raises ValueError when the skeletons differ.
    """
    problem = same_skeleton(ours, reference.motion)
    if problem is not None:
        raise ValueError(problem)
    a, r = _analyse(ours, thresholds), _analyse(reference.motion, thresholds)
    mine = _fidelity(ours, a)
    theirs = least_apexes(_fidelity(reference.motion, r), [fidelity(m, thresholds) for m in reference.phases])
    dips = {j.label: j.penetration_mm for j in theirs.feet}
    excess = max((j.penetration_mm - dips[j.label] for j in mine.feet if j.label in dips), default=0.0)
    # Like with like, as for the dips: per leg, the trough of the reference's lowest toe point at
    # mid-swing against the same point's (a toe joint's trough above its tip's is no clearance);
    # a leg whose reference swings have no trough (lifted once and set down) by its swings' apex.
    troughs = {j.label: j.clearance_mm for j in mine.feet}
    apexes = {j.label: j.apex_mm for j in mine.feet}
    deficits, lower = [], []
    for side in SIDES:
        legs_points = [j for j in theirs.feet if j.label.startswith(side)]
        trough = min(((j.clearance_mm, j.label) for j in legs_points if j.clearance_mm is not None), default=None)
        apex = min(((j.apex_mm, j.label) for j in legs_points if j.apex_mm is not None), default=None)
        if trough is not None:
            if (m := troughs.get(trough[1])) is not None:
                deficits.append(max(0.0, trough[0] - m))
        elif apex is not None and (m := apexes.get(apex[1])) is not None:
            lower.append(max(0.0, apex[0] - m))
    by_leg = {k.leg: k for k in theirs.knees}
    over = [max(0.0, by_leg[k.leg].min_deg - k.min_deg) for k in mine.knees if k.leg in by_leg]
    pinned = [k.straight_share for k in mine.knees if k.leg in by_leg and by_leg[k.leg].min_deg > PINNED_DEG]
    rms: list[float] = []
    worst: list[float] = []
    for leg in range(2):
        flex, ref_flex = a.flexion[leg], r.flexion[leg]
        if flex is None or ref_flex is None:
            continue
        cycles = cycle_curves(flex, initial_contacts(a.foot_down[:, leg]))
        ref_cycles = cycle_curves(ref_flex, initial_contacts(r.foot_down[:, leg]))
        if len(cycles) and len(ref_cycles):
            mean = ref_cycles.mean(axis=0)
            diff = registered(cycles, mean) - mean
            rms.extend(np.sqrt(np.mean(diff**2, axis=1)))
            worst.extend(np.abs(diff).max(axis=1))
    speed_ratio = mine.speed / reference.speed if reference.speed > 0 else 0.0
    raw = mine.knee_accel / theirs.knee_accel if theirs.knee_accel > 0 else 0.0
    return Comparison(
        reference=theirs,
        speed_ratio=speed_ratio,
        penetration_excess_mm=excess,
        toe_clearance_deficit_mm=max(deficits) if deficits else None,
        swing_height_deficit_mm=max(lower) if lower else None,
        knee_overextension_deg=max(over, default=0.0),
        knee_pinned_share=max(pinned, default=0.0),
        knee_curve_rms_deg=float(max(rms)) if rms else None,
        knee_curve_max_deg=float(max(worst)) if worst else None,
        cycles=len(rms),
        knee_accel_raw_ratio=raw,
        knee_accel_ratio=raw / max(1.0, speed_ratio**2),
        pelvis_drop_cm=(theirs.pelvis_lowest_m - mine.pelvis_lowest_m) * 100.0,
    )


@dataclass(frozen=True)
class JointDrift:
    """Drift of one foot joint over its stances (mm); zeros when it never plants."""

    label: str
    stances: int
    median_mm: float
    max_mm: float


STILL_SPEED = 0.02  # m/s: a pelvis slower than this on the ground stands (issue 14)
MIN_STAND_S = 0.5  # seconds: the shortest stand counted
WALKING_SHARE = 0.8  # of the walking speed: a stop's steps are counted from the last frame this fast


@dataclass(frozen=True)
class Standing:
    """Where a motion stands (its pelvis on the ground and every foot joint slower than
    :data:`STILL_SPEED` for at least :data:`MIN_STAND_S`), and its starts and stops (issue 14). steps_to_stop: per stop, the
    feet's initial contacts from the last frame at :data:`WALKING_SHARE` of the walking speed to
    the stand. feet_still_mm: the most a foot joint moves within any stand; pelvis_still_cm: the
    most the pelvis moves over any second of a stand. stop_error_m: per stop, with a trajectory,
    the pelvis at rest from the nearest point where the trajectory rests (None without one)."""

    stands: int
    starts: int
    stops: int
    steps_to_stop: list[int]
    feet_still_mm: float
    pelvis_still_cm: float
    stop_error_m: list[float] | None


def standing(motion: Motion, ideal: Array | None = None) -> Standing:
    """:class:`Standing` of ``motion``; ``ideal`` (F', 2) the trajectory's ground positions per frame."""
    a = _analyse(motion)
    fps = ANALYSIS_FPS
    pelvis = a.positions[:, motion.pelvis]
    ground = pelvis[:, [0, 2]]
    speed = np.r_[0.0, np.linalg.norm(np.diff(ground, axis=0), axis=1) * fps]
    feet_speed = np.r_[0.0, np.linalg.norm(np.diff(a.feet, axis=0), axis=-1).reshape(len(ground) - 1, -1).max(axis=1) * fps]
    still = (speed < STILL_SPEED) & (feet_speed < STILL_SPEED)
    runs = [(b, e) for b, e in contacts.intervals(still) if e - b >= MIN_STAND_S * fps]
    half = max(1, round(SPEED_WINDOW_S * fps / 2))
    smooth = np.zeros(len(ground))
    if len(ground) > 2 * half:
        smooth[half : len(ground) - half] = np.linalg.norm(_windowed_velocity(ground, half, fps), axis=1)
    walking = walking_speed(pelvis, fps)
    landings = sorted(f for leg in range(2) for f in initial_contacts(a.foot_down[:, leg]))
    steps, errors = [], []
    rests = None
    if ideal is not None and len(ideal) > 1:
        ideal = np.asarray(ideal, dtype=np.float64)
        still = np.r_[np.linalg.norm(np.diff(ideal, axis=0), axis=1) * motion.fps < STILL_SPEED, True]
        rests = ideal[still]
    feet_mm = pelvis_cm = 0.0
    second = round(fps)
    for b, e in runs:
        feet = a.feet[b:e]
        feet_mm = max(feet_mm, float(np.linalg.norm(feet - feet[0], axis=-1).max()) * 1000.0)
        span = min(second, e - b - 1)
        pelvis_cm = max(pelvis_cm, float(np.linalg.norm(pelvis[b + span : e] - pelvis[b : e - span], axis=-1).max()) * 100.0)
        if b == 0:
            continue
        fast = np.nonzero(smooth[:b] >= WALKING_SHARE * walking)[0]
        since = int(fast[-1]) if fast.size else 0
        steps.append(sum(1 for f in landings if since < f <= b))
        if rests is not None and rests.size:
            errors.append(float(np.linalg.norm(rests - ground[(b + e) // 2], axis=1).min()))
    return Standing(
        stands=len(runs),
        starts=sum(1 for _, e in runs if e < len(ground)),
        stops=len(steps),
        steps_to_stop=steps,
        feet_still_mm=feet_mm,
        pelvis_still_cm=pelvis_cm,
        stop_error_m=errors if rests is not None else None,
    )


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
    fidelity: Fidelity | None = None
    path: PathError | None = None
    reference: Comparison | None = None
    standing: Standing | None = None
    warnings: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def measure(
    motion: Motion, ideal: Array | None = None, thresholds: ContactThresholds | None = None, reference: ReferenceWalk | None = None
) -> QualityReport:
    """All metrics of ``motion``; ``ideal`` (F', 2) ground positions per frame from frame 0 give the
    path error of the pelvis over the first min(F, F') frames; ``reference`` the walk it was
    synthesised from, compared by :func:`compare` (ValueError when the skeletons differ)."""
    p = motion.positions
    foot_positions = above_ground(motion.foot_positions, motion.ground)
    feet = foot_positions.reshape(len(p), 4, 3)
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
        skating_ratio=skating_ratio(foot_positions, motion.fps),
        pop_mm=pop.size_mm,
        pop_frame=pop.frame,
        pop_joint=motion.names[pop.joint],
        pop_steady_mm=pop.steady_mm,
        jerk=mean_jerk(p, motion.fps),
        fidelity=fidelity(motion),
        path=path,
        reference=None if reference is None else compare(motion, reference),
        standing=standing(motion, ideal),
        warnings=warnings,
    )
