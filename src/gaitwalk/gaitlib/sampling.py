"""C1 sampling of a canonical clip's channels at arbitrary clip times.

The synthesizer reads the clip at warped times between frames. Linear interpolation would put a
velocity kink at every frame, so channels are sampled with monotone cubic Hermite curves
(Fritsch–Carlson slopes per channel): they pass through every frame (at the clip's own speed the
clip comes back exactly), are C1, and are constant wherever two frames are equal, so a joint the
clip holds still, a planted foot, stays still between frames too (a Catmull–Rom spline would let it
drift near the ends of the hold). The loop is seamless: neighbours past the last frame wrap to the
first, advanced by the cycle's travel.

Sampling is compiled (numba): :func:`segment` and :func:`channel` are the scalar form the walker's
kernel calls per channel, and :class:`LoopSampler` loops them over batches.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class LoopSampler:
    """Samples ``values`` (P, C): one period of a looping signal at ``fps``, where a period later
    every channel equals its value plus ``period_shift`` (C,) (the travel of position channels)."""

    values: Array
    period_shift: Array
    fps: float
    slopes: Array = field(init=False, repr=False)  # (P, C) per-frame slopes, from the values

    def __post_init__(self) -> None:
        values = np.asarray(self.values, dtype=np.float64)
        shift = np.asarray(self.period_shift, dtype=np.float64)
        following = np.concatenate((values[1:], values[:1] + shift), axis=0)
        secant = following - values  # per frame, segment i -> i + 1
        before = np.roll(secant, 1, axis=0)
        same = before * secant > 0.0
        slopes = np.where(same, 2.0 * before * secant / np.where(same, before + secant, 1.0), 0.0)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "period_shift", shift)
        object.__setattr__(self, "slopes", slopes)

    @property
    def period(self) -> int:
        return int(self.values.shape[0])

    def __call__(self, t: ArrayLike) -> Array:
        """Channels (..., C) at clip times ``t`` (...,) in seconds; times wrap around the loop."""
        return self._rows(t, False)

    def derivative(self, t: ArrayLike) -> Array:
        """Time derivative (per second) of the sampled channels at ``t``."""
        return self._rows(t, True)

    def _rows(self, t: ArrayLike, derivative: bool) -> Array:
        times = np.asarray(t, dtype=np.float64)
        out = np.empty((times.size, self.values.shape[1]))
        _sample_rows(self.values, self.slopes, self.period_shift, self.fps, np.ascontiguousarray(times.reshape(-1)), derivative, out)
        return out.reshape((*times.shape, self.values.shape[1]))


# The scalar cores are inlined into their callers: called across modules, each call would pass
# the arrays' full descriptors, several times the cost of the arithmetic.
@njit(cache=True, nogil=True, inline="always")
def segment(period: int, fps: float, t: float) -> tuple[int, int, float, float, float]:
    """Where clip time ``t`` falls: frame ``j``, the next frame ``nxt`` (wrapping), the loop
    shift factors of both (laps completed at ``j`` and at ``nxt``) and the fraction ``u``."""
    s = t * fps
    if not abs(s) < 1e12:  # NaN or absurd: sample frame 0 rather than index outside the arrays
        s = 0.0
    i = np.floor(s)
    u = s - i
    laps = np.floor(i / period)
    j = min(max(int(i - laps * period), 0), period - 1)
    nxt = j + 1
    laps_next = laps
    if nxt == period:
        nxt = 0
        laps_next = laps + 1.0
    return j, nxt, laps, laps_next, u


@njit(cache=True, nogil=True, inline="always")
def channel(values: Array, slopes: Array, shift: Array, seg: tuple[int, int, float, float, float], c: int) -> float:
    """Channel ``c`` at the clip time whose :func:`segment` is ``seg``."""
    j, nxt, laps, laps_next, u = seg
    p0 = values[j, c] + laps * shift[c]
    p1 = values[nxt, c] + laps_next * shift[c]
    u2 = u * u
    u3 = u2 * u
    return (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * slopes[j, c] + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * slopes[nxt, c]


@njit(cache=True, nogil=True)
def _sample_rows(values: Array, slopes: Array, shift: Array, fps: float, t: Array, derivative: bool, out: Array) -> None:
    period = values.shape[0]
    for r in range(t.shape[0]):
        seg = segment(period, fps, t[r])
        if not derivative:
            for c in range(values.shape[1]):
                out[r, c] = channel(values, slopes, shift, seg, c)
            continue
        j, nxt, laps, laps_next, u = seg
        u2 = u * u
        for c in range(values.shape[1]):
            p0 = values[j, c] + laps * shift[c]
            p1 = values[nxt, c] + laps_next * shift[c]
            d = (6 * u2 - 6 * u) * p0 + (3 * u2 - 4 * u + 1) * slopes[j, c] + (-6 * u2 + 6 * u) * p1 + (3 * u2 - 2 * u) * slopes[nxt, c]
            out[r, c] = d * fps
