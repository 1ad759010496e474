"""Foot contacts and gait events from joint trajectories (Y up, metres).

Two passes. First a robust *core* per joint: near its own floor and nearly still, with hysteresis
(stricter to enter than to stay), short drop-outs where the joint stays low merged, short blips
removed. Then each stance (the ankle and toe cores of one foot that overlap or nearly touch) is
refined into the events the synthesizer relies on, each from the signal that marks it:

- **foot-flat / contact starts**: the first core frame where the joint is at its resting height;
- **heel-off** (the ankle contact's end): the last frame before the ankle's final rise above its
  resting height, however slowly it rises;
- **toe-off**: where the toe joint lifts off (rises quickly, rises clear of the floor or moves
  forward fast), interpolated between frames; it may creep a little first while the foot peels
  off the toe tips;
- **initial contact**: the heel strike, before any joint is planted: the earliest of where the
  ankle is down at its resting height, where it stops swinging (slower than LAND_SPEED near the
  floor) and where the foot's heel-rocker
  pivot (the point of the foot that stays put while the foot rotates down onto the floor, fitted in
  the ankle→toe frame) came to rest, interpolated between frames.

Thresholds scale with the leg length (about 0.85 m for an adult), so a child and a giant are judged
alike. A stance is one :class:`Stance`; its planted frames satisfy the synthesizer's contract: the
ankle within ``[IC, heel-off]``, the toe within ``[foot-flat, toe-off]``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib.prep.filters import gaussian_filter1d, percentile_filter

Array = NDArray[np.float64]
Bool = NDArray[np.bool_]

# Thresholds in leg lengths and seconds.
ENTER_HEIGHT = 0.025
LEAVE_HEIGHT = 0.04
ENTER_SPEED = 0.3  # leg lengths per second
LEAVE_SPEED = 0.5
MIN_CONTACT_S = 0.06
MIN_GAP_S = 0.05
# A drop-out shorter than this during which the joint stays within MERGE_LIFT of the floor is
# noise in one contact (a 2 mm lift in a take), not two contacts.
MERGE_GAP_S = 0.15
MERGE_LIFT = 0.012
SMOOTH_S = 0.01
FLOOR_QUANTILE = 5.0
FLOOR_S = 2.0
# A planted joint rests within this of its resting height (its stance's low quantile) ...
REST_TOLERANCE = 0.0018
REST_QUANTILE = 20.0
# ... and a contact starts where the joint has settled within this.
SETTLE_TOLERANCE = 0.004
# The toe joint leaves where it lifts off (rises faster than TOE_RISE_SPEED, leg lengths per
# second), rises TOE_LIFT above its resting height or moves forward faster than TOE_LEAVE_SPEED: it
# may creep a little before that while the foot peels off the toe tips.
TOE_RISE_SPEED = 0.4
TOE_LIFT = 0.025
TOE_LEAVE_SPEED = 1.2
# Heel rocker: fitted over this much time before the first planted frame, when the foot turns at
# least MIN_ROCKER_DEG; the pivot is within PIVOT_REACH of the ankle and is down while it stays
# within PIVOT_TOLERANCE of where it rests.
ROCKER_S = 0.06
# The heel is also down once the ankle moves slower than this near the floor (leg lengths per
# second): what is left is the foot rolling onto its sole about the heel.
LAND_SPEED = 0.6
MIN_ROCKER_DEG = 3.0
PIVOT_REACH = 0.4
PIVOT_TOLERANCE = 0.004

# The feet's positions relative to the body are smoothed over this long (s) before their extremes
# are taken (a take's jitter makes spurious ones).
RELATIVE_SMOOTH_S = 0.02

UP = np.array([0.0, 1.0, 0.0])


def smooth(positions: Array, fps: float) -> Array:
    """Gaussian smoothing over time (axis 0) with sigma SMOOTH_S: only what is faster than a frame goes."""
    sigma = SMOOTH_S * fps
    return gaussian_filter1d(positions, sigma, axis=0, mode="nearest") if sigma >= 0.5 else np.array(positions)


def speeds(positions: Array, fps: float) -> Array:
    """Speed (F, ...) of smoothed positions (F, ..., 3), central differences."""
    return np.linalg.norm(np.gradient(smooth(positions, fps), axis=0), axis=-1) * fps


def intervals(mask: Bool) -> list[tuple[int, int]]:
    """``[start, end)`` runs of True in a 1-D mask."""
    padded = np.concatenate(([False], mask, [False]))
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def clean_runs(mask: Bool, min_on: int, min_off: int) -> Bool:
    """Fill gaps shorter than ``min_off`` frames, then drop contacts shorter than ``min_on``."""
    out = mask.copy()
    runs = intervals(out)
    for (_, b), (c, _) in itertools.pairwise(runs):
        if c - b < min_off:
            out[b:c] = True
    for a, b in intervals(out):
        if b - a < min_on:
            out[a:b] = False
    return out


def hysteresis(enter: Bool, stay: Bool) -> Bool:
    """True from a frame where ``enter`` holds for as long as ``stay`` holds."""
    out = np.zeros_like(enter)
    on = False
    for f in range(len(enter)):
        on = bool(stay[f]) and (on or bool(enter[f]))
        out[f] = on
    # Run backwards too, so a contact is not cut short at its start by the order of the scan.
    for f in range(len(enter) - 2, -1, -1):
        if out[f + 1] and stay[f] and not out[f]:
            out[f] = True
    return out


def floor_heights(heights: Array, fps: float) -> Array:
    """(F,) a joint's planted height near each frame: a low quantile of its heights within FLOOR_S.

    Local, not global: a take that also crouches or lunges has other low points than its walk.
    """
    size = max(3, round(FLOOR_S * fps) | 1)
    if size >= len(heights):
        return np.full(len(heights), np.percentile(heights, FLOOR_QUANTILE))
    return percentile_filter(heights, FLOOR_QUANTILE, size=size, mode="nearest")


@dataclass(frozen=True)
class _Joint:
    """One joint's signals: smoothed positions (F, 3), height above its floor, 3-D and horizontal speed."""

    p: Array
    height: Array
    speed: Array
    horizontal: Array


def _signals(positions: Array, fps: float) -> _Joint:
    p = smooth(positions, fps)
    vel = np.gradient(p, axis=0) * fps
    return _Joint(p, p[:, 1] - floor_heights(p[:, 1], fps), np.linalg.norm(vel, axis=-1), np.linalg.norm(vel[:, [0, 2]], axis=-1))


def _core(j: _Joint, fps: float, leg: float, use_speed: bool = True) -> Bool:
    """Where the joint is near its floor and nearly still, with short low drop-outs merged."""
    speed = j.speed if use_speed else np.zeros(len(j.speed))
    enter = (j.height < ENTER_HEIGHT * leg) & (speed < ENTER_SPEED * leg)
    stay = (j.height < LEAVE_HEIGHT * leg) & (speed < LEAVE_SPEED * leg)
    core = clean_runs(hysteresis(enter, stay), 1, max(1, round(MIN_GAP_S * fps)))
    for (_, b), (c, _) in itertools.pairwise(intervals(core)):
        if c - b <= MERGE_GAP_S * fps and j.height[b:c].max() < MERGE_LIFT * leg:
            core[b:c] = True
    return clean_runs(core, max(2, round(MIN_CONTACT_S * fps)), 1)


def joint_contacts(positions: Array, fps: float, leg: float, use_speed: bool = True) -> tuple[Bool, Bool]:
    """(F,) planted core and touching masks of one joint from its (F, 3) positions (Y up).

    use_speed: False judges by height alone (for clips walking in place, where a planted foot moves).
    """
    j = _signals(positions, fps)
    return _core(j, fps, leg, use_speed), j.height < ENTER_HEIGHT * leg


@dataclass(frozen=True)
class Stance:
    """One foot's stance. ic/toe_off: initial contact and toe-off in (sub-)frames. ankle/toe: the
    first and last planted frame of the ankle and of the toe joint (None when it never rests)."""

    leg: int
    ic: float
    toe_off: float
    ankle: tuple[int, int] | None
    toe: tuple[int, int] | None

    @property
    def start(self) -> int:
        """First frame at or after IC."""
        return int(np.ceil(self.ic - 1e-9))

    @property
    def end(self) -> int:
        """First frame after toe-off (the stance is ``[start, end)``)."""
        return int(np.floor(self.toe_off + 1e-9)) + 1

    def planted(self, times: Array) -> Bool:
        """(len(times), 2) whether ankle and toe are planted at (sub-)frame ``times``. The toe stays
        planted up to a sub-frame toe-off just after its last planted frame (it has not moved yet)."""
        out = np.zeros((len(times), 2), dtype=bool)
        if self.ankle is not None:
            out[:, 0] = (times >= self.ankle[0] - 1e-9) & (times <= self.ankle[1] + 1e-9)
        if self.toe is not None:
            last = max(self.toe[1], min(self.toe_off, self.toe[1] + 0.999))
            out[:, 1] = (times >= self.toe[0] - 1e-9) & (times <= last + 1e-9)
        return out


def _foot_frames(ankle: Array, toe: Array) -> Array:
    """(F, 3, 3) rotations of the foot bone from its two joints: columns ankle→toe, up in their
    vertical plane, and their cross product. A rigid frame for the foot's pitch and heading."""
    x = toe - ankle
    x /= np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-12)
    y = UP - (x @ UP)[:, None] * x
    y /= np.maximum(np.linalg.norm(y, axis=-1, keepdims=True), 1e-12)
    return np.stack([x, y, np.cross(x, y)], axis=-1)


def _crossing(values: Array, a: int, b: int, level: float) -> float:
    """Sub-frame position between frames ``a`` and ``b`` where ``values`` crosses ``level``."""
    va, vb = float(values[a]), float(values[b])
    if va == vb:
        return 0.5 * (a + b)
    u = float(np.clip((level - va) / (vb - va), 0.0, 1.0))
    return a + u * (b - a)


def _heel_strike(ankle: Array, toe: Array, first: int, earliest: int, fps: float, leg: float) -> float | None:
    """Sub-frame IC from the heel-rocker pivot before ``first`` (the first planted frame), not before
    ``earliest``; None when the foot does not rotate onto the floor (it lands flat)."""
    lo = max(first - max(2, round(ROCKER_S * fps)), earliest)
    if first - lo < 2:
        return None
    frames = _foot_frames(ankle[lo : first + 1], toe[lo : first + 1])
    turn = np.degrees(np.arccos(np.clip(frames[0, :, 0] @ frames[-1, :, 0], -1.0, 1.0)))
    if turn < MIN_ROCKER_DEG:
        return None
    # The point p of the foot's own plane (no sideways part: a heel is under the foot) whose world
    # position M_t p + a_t is stillest over the rocker; least squares with its mean eliminated.
    a = (frames[:, :, :2] - frames[:, :, :2].mean(axis=0)).reshape(-1, 2)
    b = (ankle[lo : first + 1] - ankle[lo : first + 1].mean(axis=0)).reshape(-1)
    p = np.append(np.linalg.lstsq(a, -b, rcond=1e-6)[0], 0.0)
    if np.linalg.norm(p) > PIVOT_REACH * leg:
        return None
    seg = slice(earliest, first + 1)
    pivot = np.einsum("fij,j->fi", _foot_frames(ankle[seg], toe[seg]), p) + ankle[seg]
    if pivot[-1, 1] > ankle[first, 1]:
        return None  # a pivot above the ankle is not a heel
    # Distance in the foot's own plane: a heel that slides sideways a little has still landed.
    side = _foot_frames(ankle[first : first + 1], toe[first : first + 1])[0, :, 2]
    moved = pivot - pivot[-1]
    dist = np.linalg.norm(moved - np.outer(moved @ side, side), axis=-1)
    tol = PIVOT_TOLERANCE * leg
    if np.max(dist[lo - earliest :]) > 4.0 * tol:
        return None  # not a rocker: the best pivot still moves
    t = len(dist) - 1
    while t > 0 and dist[t - 1] < tol:
        t -= 1
    if t == 0:
        return float(earliest)
    # The heel lands where its distance falls to its resting level, not to the tolerance.
    return earliest + _crossing(dist, t - 1, t, float(np.median(dist[t:])))


def _landing(ankle: _Joint, first: int, earliest: int, leg: float) -> float:
    """Sub-frame time, not before ``earliest``, from which the ankle has stopped swinging (slower
    than LAND_SPEED, near the floor) up to ``first``: the foot is down and rolling onto its sole."""
    t = first
    while t > earliest and ankle.speed[t - 1] < LAND_SPEED * leg and ankle.height[t - 1] < LEAVE_HEIGHT * leg:
        t -= 1
    if t == earliest:
        return float(t)
    return _crossing(ankle.speed, t - 1, t, LAND_SPEED * leg)


def _touchdown(ankle: _Joint, contact: tuple[int, int], earliest: int, leg: float) -> float:
    """Sub-frame time, not before ``earliest``, from which the ankle is down at its resting height
    (within SETTLE_TOLERANCE) up to its contact, however fast the foot still slides or rolls."""
    level = rest_level(ankle.height[contact[0] : contact[1] + 1]) + SETTLE_TOLERANCE * leg
    t = contact[0]
    while t > earliest and ankle.height[t - 1] <= level:
        t -= 1
    return float(t) if t == earliest else _crossing(ankle.height, t - 1, t, level)


def rest_level(height: Array) -> float:
    """Where a joint rests over a contact's heights (F,): their low quantile, REST_QUANTILE."""
    return float(np.percentile(height, REST_QUANTILE))


def _ankle_contact(j: _Joint, a: int, b: int, leg: float) -> tuple[int, int] | None:
    """Planted ankle frames in the core ``[a, b)``: from where it has settled to heel-off, the last
    frame before its final rise above its resting height."""
    h = j.height[a:b]
    level = rest_level(h)
    ok = h <= level + REST_TOLERANCE * leg
    if not ok.any():
        return None
    end = a + int(np.flatnonzero(ok)[-1])
    settled = np.flatnonzero((h <= level + SETTLE_TOLERANCE * leg) & (j.speed[a:b] < ENTER_SPEED * leg))
    if not len(settled):  # low, but never slow enough to have landed (a take cut mid-stance)
        return None
    start = a + int(settled[0])
    return (start, end) if end > start else None


def _toe_contact(j: _Joint, a: int, b: int, fps: float, leg: float) -> tuple[tuple[int, int], float] | None:
    """Planted toe frames in the core ``[a, b)`` and the sub-frame toe-off: the toe leaves where it
    moves forward or rises clear, wherever the core's own (3-D speed) end lies. Its heights are
    its own, not above the local floor: under one contact the floor stays put, while the local
    floor's window slides (it rose 6.6 mm under CMU 131's right toe, whose contact then began
    0.29 s after its heel's, and the cleaned toe hovered 4 mm above its pin meanwhile)."""
    h = j.p[:, 1]
    level = rest_level(h[a:b])
    settled = np.flatnonzero((h[a:b] <= level + SETTLE_TOLERANCE * leg) & (j.speed[a:b] < ENTER_SPEED * leg))
    if not len(settled):
        return None
    start = a + int(settled[0])
    rise = np.gradient(j.p[:, 1]) * fps
    score = np.maximum.reduce([rise / (TOE_RISE_SPEED * leg), (h - level) / (TOE_LIFT * leg), j.horizontal / (TOE_LEAVE_SPEED * leg)])
    last = b - 1
    while last > start and score[last] >= 1.0:
        last -= 1
    while last + 1 < len(score) and score[last + 1] < 1.0:
        last += 1
    if last <= start:
        return None
    off = float(last) if last + 1 >= len(score) else _crossing(score, last, last + 1, 1.0)
    return (start, last), off


def foot_stances(world: Array, legs: NDArray[np.int64], fps: float, leg: float) -> list[Stance]:
    """Every stance of both feet from (F, J, 3) world positions, sorted by IC."""
    out: list[Stance] = []
    for k in range(2):
        ankle, toe = (_signals(world[:, legs[k, c]], fps) for c in (2, 3))
        cores = [_core(ankle, fps, leg), _core(toe, fps, leg)]
        # A stance is one run of either joint's core; runs a short low gap apart are one stance.
        union = cores[0] | cores[1]
        previous_off = 0.0
        for a, b in intervals(union):
            ankle_run = _hull(cores[0], a, b)
            toe_run = _hull(cores[1], a, b)
            ankle_c = _ankle_contact(ankle, *ankle_run, leg) if ankle_run else None
            toe_found = _toe_contact(toe, *toe_run, fps, leg) if toe_run else None
            toe_c, off = toe_found if toe_found else (None, float(b - 1))
            if ankle_c is not None and toe_c is not None:
                # Foot-flat is where both rest: the toe is not planted before the ankle (the
                # synthesizer pivots about the ankle until then) and the heel rises first.
                toe_c = (max(toe_c[0], ankle_c[0]), toe_c[1])
                ankle_c = (ankle_c[0], min(ankle_c[1], toe_c[1]))
            if ankle_c is None and toe_c is None:
                continue
            if ankle_c is None and toe_found is None:
                off = float(b - 1)
            elif toe_c is None:
                assert ankle_c is not None
                off = float(ankle_c[1])
            first = min(c[0] for c in (ankle_c, toe_c) if c is not None)
            earliest = int(np.ceil(previous_off)) + 1
            earliest = min(max(earliest, 0), first)
            landed = [_landing(ankle, first, earliest, leg)]
            if ankle_c is not None:
                landed.append(_touchdown(ankle, ankle_c, earliest, leg))
            if (pivot := _heel_strike(ankle.p, toe.p, first, earliest, fps, leg)) is not None:
                landed.append(pivot)
            ic = min(landed)
            out.append(Stance(k, ic, max(off, ic + 1.0), ankle_c, toe_c))
            previous_off = off
    return sorted(out, key=lambda s: (s.ic, s.leg))


def _hull(mask: Bool, a: int, b: int) -> tuple[int, int] | None:
    on = np.flatnonzero(mask[a:b])
    return (a + int(on[0]), a + int(on[-1]) + 1) if len(on) else None


def masks(stances: list[Stance], frames: int) -> tuple[Bool, Bool]:
    """planted (F, 2, 2) ``[frame, leg, (ankle, toe)]`` and stance (F, 2) masks of ``stances``."""
    planted = np.zeros((frames, 2, 2), dtype=bool)
    stance = np.zeros((frames, 2), dtype=bool)
    times = np.arange(frames, dtype=np.float64)
    for s in stances:
        planted[:, s.leg] |= s.planted(times)
        stance[max(s.start, 0) : min(s.end, frames), s.leg] = True
    return planted, stance


def foot_contacts(world: Array, legs: NDArray[np.int64], fps: float, leg: float, use_speed: bool = True) -> tuple[Bool, Bool]:
    """Contacts from (F, J, 3) world positions.

    Returns planted (F, 2, 2) ``[frame, leg, (ankle, toe)]``: the joint is still on the floor; and
    stance (F, 2): the foot is on the floor, from its initial contact to its toe-off. use_speed:
    False judges planted joints by height alone (walks in place, whose planted feet slide) and
    returns their union as the stance.
    """
    if not use_speed:
        planted = np.zeros((world.shape[0], 2, 2), dtype=bool)
        for k in range(2):
            for c in range(2):
                planted[:, k, c] = _core(_signals(world[:, legs[k, 2 + c]], fps), fps, leg, use_speed=False)
        stance = np.asarray(planted.any(axis=-1), dtype=bool)
        return planted, stance
    return masks(foot_stances(world, legs, fps, leg), world.shape[0])


def relative_stances(world: Array, legs: NDArray[np.int64], pelvis: int, fps: float, leg: float) -> list[Stance]:
    """Stances of a stylised walk whose feet leave any floor together: a foot is down while it
    moves back relative to the body (Zeni et al. 2008): IC where the ankle is furthest ahead of the
    pelvis along the travel, toe-off where the toe is furthest behind. The planted frames are the
    joints' cores inside each stance."""
    travel = (world[-1, pelvis] - world[0, pelvis]) * np.array([1.0, 0.0, 1.0])
    forward = travel / max(float(np.linalg.norm(travel)), 1e-12)
    out: list[Stance] = []
    for k in range(2):
        ankle, toe = (_signals(world[:, legs[k, c]], fps) for c in (2, 3))
        sigma = RELATIVE_SMOOTH_S * fps
        ahead = gaussian_filter1d((ankle.p - world[:, pelvis]) @ forward, sigma, mode="nearest")
        behind = gaussian_filter1d((toe.p - world[:, pelvis]) @ forward, sigma, mode="nearest")
        ics = [_extremum(ahead, f) for f in range(1, len(ahead) - 1) if ahead[f - 1] < ahead[f] >= ahead[f + 1]]
        offs = [_extremum(-behind, f) for f in range(1, len(behind) - 1) if behind[f - 1] > behind[f] <= behind[f + 1]]
        cores = [_core(ankle, fps, leg), _core(toe, fps, leg)]
        for ic in ics:
            off = next((t for t in offs if t > ic), None)
            if off is None:
                continue
            lo, hi = int(np.ceil(ic)), int(np.floor(off))
            ankle_c = _hull(cores[0], lo, hi + 1)
            toe_c = _hull(cores[1], lo, hi + 1)
            a = (ankle_c[0], ankle_c[1] - 1) if ankle_c and ankle_c[1] - 1 > ankle_c[0] else None
            t = (toe_c[0], toe_c[1] - 1) if toe_c and toe_c[1] - 1 > toe_c[0] else None
            if a is not None and t is not None:
                t = (max(t[0], a[0]), t[1])
                a = (a[0], min(a[1], t[1])) if t[1] > a[0] else None
            out.append(Stance(k, ic, off, a, t))
    return sorted(out, key=lambda s: (s.ic, s.leg))


def _extremum(values: Array, i: int) -> float:
    """Sub-frame position of the local maximum at ``i`` (parabola through its neighbours)."""
    a, b, c = values[i - 1], values[i], values[i + 1]
    denom = a - 2.0 * b + c
    return i + 0.5 * (a - c) / denom if denom < 0.0 else float(i)
