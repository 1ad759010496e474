"""Choosing the two-step window of a take: three alternating initial contacts, steady and straight.

A candidate is a stance of leg ``a``, the next of leg ``b`` and the next of leg ``a`` again, with
double support at both contacts (the other foot still down when a foot lands, so no flight). Each
is scored on how steady (the two steps' speeds alike), how fast (a take's starts and stops are
slower than its walk), how straight (the two steps' headings alike) and how periodic (first and
last poses alike, which the loop closure then has little to spread) it is; the lowest score wins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from gaitwalk.gaitlib import quat
from gaitwalk.gaitlib.prep.contacts import Stance

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Window:
    """Frames of the three ICs (leg0, leg1, leg0) and of the two toe-offs inside (leg1's, then leg0's)."""

    start: int
    mid: int
    end: int
    leg0: int
    toe_offs: tuple[int, int]
    score: float
    speed: float


@dataclass(frozen=True)
class Candidates:
    windows: list[Window]
    with_flight: int  # alternating triples rejected because a foot landed after the other had left


def candidates(stances: list[Stance], pelvis: Array, rotations: Array, fps: float, limit: tuple[int, int] | None = None) -> Candidates:
    """All usable two-step windows. pelvis: (F, 3) positions; rotations: (F, J, 4) local rotations."""
    lo, hi = limit if limit is not None else (0, len(pelvis) - 1)
    windows: list[Window] = []
    flight = 0
    by_leg = [[s for s in stances if s.leg == k] for k in range(2)]
    for s0 in stances:
        a, b = s0.leg, 1 - s0.leg
        s1 = next((s for s in by_leg[b] if s.start > s0.start), None)
        s2 = next((s for s in by_leg[a] if s1 is not None and s.start > s1.start), None)
        if s1 is None or s2 is None or not (lo <= s0.start and s2.start <= hi):
            continue
        # The stance of b that is under way when a lands, and a's own stance, give the toe-offs.
        prev_b = next((s for s in reversed(by_leg[b]) if s.start < s0.start), None)
        if prev_b is None:
            continue
        if prev_b.end <= s0.start or s0.end <= s1.start or s1.end <= s2.start:
            flight += 1
            continue
        windows.append(_scored(s0.start, s1.start, s2.start, a, (prev_b.end, s0.end), pelvis, rotations, fps))
    if windows:
        # Speed is judged against the take's fastest steady window: starts and stops are slower.
        top = max(w.speed for w in windows)
        windows = [
            Window(w.start, w.mid, w.end, w.leg0, w.toe_offs, w.score + 2.0 * (1.0 - w.speed / max(top, 1e-9)), w.speed) for w in windows
        ]
    return Candidates(windows, flight)


def _scored(start: int, mid: int, end: int, leg0: int, toe_offs: tuple[int, int], pelvis: Array, rotations: Array, fps: float) -> Window:
    d0 = (pelvis[mid] - pelvis[start])[[0, 2]]
    d1 = (pelvis[end] - pelvis[mid])[[0, 2]]
    v0 = np.linalg.norm(d0) * fps / (mid - start)
    v1 = np.linalg.norm(d1) * fps / (end - mid)
    speed = float(np.linalg.norm(d0 + d1) * fps / (end - start))
    steady = abs(v0 - v1) / max(0.5 * (v0 + v1), 1e-9)
    turn = float(np.arccos(np.clip(d0 @ d1 / max(np.linalg.norm(d0) * np.linalg.norm(d1), 1e-12), -1.0, 1.0)))
    residual = float(np.mean(quat.angle(quat.mul(quat.inv(rotations[start, 1:]), rotations[end, 1:])))) if rotations.shape[1] > 1 else 0.0
    return Window(start, mid, end, leg0, toe_offs, 2.0 * steady + 2.0 * turn + residual, speed)


def best(windows: list[Window]) -> Window:
    return min(windows, key=lambda w: w.score)
