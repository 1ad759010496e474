"""Foot contacts and gait events from joint trajectories (Y up, metres).

A joint is planted when it is near its own floor height and nearly still. Real data is noisy, so
positions are smoothed first, the test has hysteresis (stricter to enter than to stay) and
contacts or gaps shorter than a minimum duration are removed. The thresholds scale with the leg
length, so a child and a giant are judged alike.

A foot's *stance* is the union of its ankle and toe contacts: its initial contact (IC) is where a
stance starts and its toe-off (TO) where it ends.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import gaussian_filter1d, percentile_filter

Array = NDArray[np.float64]
Bool = NDArray[np.bool_]

# Thresholds in leg lengths (about 0.85 m for an adult) and seconds.
ENTER_HEIGHT = 0.025
LEAVE_HEIGHT = 0.04
ENTER_SPEED = 0.3  # leg lengths per second
LEAVE_SPEED = 0.5
RISE_SPEED = 0.12
MIN_CONTACT_S = 0.06
MIN_GAP_S = 0.05
SMOOTH_S = 0.04
FLOOR_QUANTILE = 5.0
FLOOR_S = 2.0
TOUCH_HEIGHT = 0.025
TOUCH_SPEED = 1.5
LOWER_MARGIN = 0.03


def smooth(positions: Array, fps: float) -> Array:
    """Gaussian smoothing over time (axis 0); the window is SMOOTH_S, so 25 ms of noise goes."""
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


def joint_contacts(positions: Array, fps: float, leg: float, use_speed: bool = True) -> tuple[Bool, Bool]:
    """(F,) planted and touching masks of one joint from its (F, 3) positions (Y up).

    use_speed: False judges by height alone (for clips walking in place, where a planted foot moves).
    """
    p = smooth(positions, fps)
    height = p[:, 1] - floor_heights(p[:, 1], fps)
    vel = np.gradient(p, axis=0) * fps
    speed = np.linalg.norm(vel, axis=-1) if use_speed else np.zeros(len(p))
    # A joint that rises is leaving the floor (the heel coming up at heel-off), however slowly.
    still = (speed < LEAVE_SPEED * leg) & (vel[:, 1] < RISE_SPEED * leg)
    enter = (height < ENTER_HEIGHT * leg) & (speed < ENTER_SPEED * leg) & still
    stay = (height < LEAVE_HEIGHT * leg) & still
    planted = clean_runs(hysteresis(enter, stay), max(2, round(MIN_CONTACT_S * fps)), max(1, round(MIN_GAP_S * fps)))
    return planted, (height < TOUCH_HEIGHT * leg) & (speed < TOUCH_SPEED * leg)


def foot_contacts(world: Array, legs: NDArray[np.int64], fps: float, leg: float, use_speed: bool = True) -> tuple[Bool, Bool]:
    """Contacts from (F, J, 3) world positions.

    Returns planted (F, 2, 2) ``[frame, leg, (ankle, toe)]``: the joint is still on the floor; and
    stance (F, 2): the foot touches the floor, which is planted extended to where the heel first
    touches down (IC) and the toe last leaves (toe-off), while the foot may still be rolling.
    """
    planted = np.zeros((world.shape[0], 2, 2), dtype=bool)
    stance = np.zeros((world.shape[0], 2), dtype=bool)
    for k in range(2):
        touch = np.zeros(world.shape[0], dtype=bool)
        for c, joint in enumerate((legs[k, 2], legs[k, 3])):
            planted[:, k, c], touching = joint_contacts(world[:, joint], fps, leg, use_speed)
            touch |= touching
        on: Bool = np.any(planted[:, k], axis=-1)
        for a, b in intervals(touch):
            if on[a:b].any():
                stance[a:b, k] = True
    return planted, stance


def lower_foot_stance(world: Array, legs: NDArray[np.int64], fps: float, leg: float) -> Bool:
    """(F, 2) stance as "the lower foot, or both when they are within LOWER_MARGIN of each other".

    For stylised walks in place whose feet lift together off any floor height: a walk always has
    a foot down, and the lower one is the best guess of which.
    """
    heights = np.empty((world.shape[0], 2))
    for k in range(2):
        per_joint = []
        for joint in (legs[k, 2], legs[k, 3]):
            h = smooth(world[:, joint, 1], fps)
            per_joint.append(h - floor_heights(h, fps))
        heights[:, k] = np.minimum(*per_joint)
    stance = heights <= heights[:, ::-1] + LOWER_MARGIN * leg
    for k in range(2):
        stance[:, k] = clean_runs(stance[:, k], max(2, round(MIN_CONTACT_S * fps)), max(1, round(MIN_GAP_S * fps)))
    return stance


@dataclass(frozen=True)
class Stance:
    """One foot's stance ``[start, end)`` in frames (IC at start, toe-off at end)."""

    leg: int
    start: int
    end: int


def stances(stance: Bool) -> list[Stance]:
    """Every stance of both feet from an (F, 2) stance mask, sorted by start."""
    out = [Stance(k, a, b) for k in range(2) for a, b in intervals(stance[:, k])]
    return sorted(out, key=lambda s: (s.start, s.leg))


def flight_frames(stance: Bool) -> Bool:
    """Frames where neither foot touches the floor."""
    return np.logical_not(np.any(stance, axis=1))
