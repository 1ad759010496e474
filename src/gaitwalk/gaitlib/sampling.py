"""C1 sampling of a canonical clip's channels at arbitrary clip times.

The synthesizer reads the clip at warped times between frames. Linear interpolation would put a
velocity kink at every frame, so channels are sampled with Catmull–Rom cubics, which pass through
every frame (at the clip's own speed the clip comes back exactly) and are C1. The loop is
seamless: neighbours past the last frame wrap to the first, advanced by the cycle's travel.
"""

from __future__ import annotations

from dataclasses import dataclass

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

    @property
    def period(self) -> int:
        return int(self.values.shape[0])

    def __call__(self, t: ArrayLike) -> Array:
        """Channels (..., C) at clip times ``t`` (...,) in seconds; times wrap around the loop."""
        s = np.asarray(t, dtype=np.float64) * self.fps
        i = np.floor(s).astype(np.int64)
        u = (s - i)[..., None]
        p0, p1, p2, p3 = (self._frame(i + k) for k in (-1, 0, 1, 2))
        u2 = u * u
        u3 = u2 * u
        return 0.5 * ((2.0 * p1) + (p2 - p0) * u + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * u2 + (3.0 * p1 - p0 - 3.0 * p2 + p3) * u3)

    def derivative(self, t: ArrayLike) -> Array:
        """Time derivative (per second) of the sampled channels at ``t``."""
        s = np.asarray(t, dtype=np.float64) * self.fps
        i = np.floor(s).astype(np.int64)
        u = (s - i)[..., None]
        p0, p1, p2, p3 = (self._frame(i + k) for k in (-1, 0, 1, 2))
        d = 0.5 * ((p2 - p0) + 2.0 * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * u + 3.0 * (3.0 * p1 - p0 - 3.0 * p2 + p3) * u * u)
        return d * self.fps

    def _frame(self, i: NDArray[np.int64]) -> Array:
        laps, j = np.divmod(i, self.period)
        return self.values[j] + laps[..., None] * self.period_shift
