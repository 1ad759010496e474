"""C1 sampling of a canonical clip's channels at arbitrary clip times.

The synthesizer reads the clip at warped times between frames. Linear interpolation would put a
velocity kink at every frame, so channels are sampled with monotone cubic Hermite curves
(Fritsch–Carlson slopes per channel): they pass through every frame (at the clip's own speed the
clip comes back exactly), are C1, and are constant wherever two frames are equal, so a joint the
clip holds still, a planted foot, stays still between frames too (a Catmull–Rom spline would let it
drift near the ends of the hold). The loop is seamless: neighbours past the last frame wrap to the
first, advanced by the cycle's travel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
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
        p0, p1, m0, m1, u = self._segment(t)
        u2 = u * u
        u3 = u2 * u
        return (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * m1

    def derivative(self, t: ArrayLike) -> Array:
        """Time derivative (per second) of the sampled channels at ``t``."""
        p0, p1, m0, m1, u = self._segment(t)
        u2 = u * u
        d = (6 * u2 - 6 * u) * p0 + (3 * u2 - 4 * u + 1) * m0 + (-6 * u2 + 6 * u) * p1 + (3 * u2 - 2 * u) * m1
        return d * self.fps

    def _segment(self, t: ArrayLike) -> tuple[Array, Array, Array, Array, Array]:
        s = np.asarray(t, dtype=np.float64) * self.fps
        i = np.floor(s).astype(np.int64)
        u = (s - i)[..., None]
        laps, j = np.divmod(i, self.period)
        nxt = j + 1
        wrap = nxt == self.period
        nxt = np.where(wrap, 0, nxt)
        base = laps[..., None] * self.period_shift
        slopes = self.slopes
        p0 = self.values[j] + base
        p1 = self.values[nxt] + base + wrap[..., None] * self.period_shift
        return p0, p1, slopes[j], slopes[nxt], u
