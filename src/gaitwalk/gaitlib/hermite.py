"""Cubic Hermite curves from constraint tuples ``(t_i, x_i, xdot_i)``.

The paper models every warp and gait function this way (section 3.2): an ordered list of
constraints with strictly increasing ``t``; between two constraints the curve is the cubic that
matches both values and both slopes. Outside the first/last constraint the curve continues along
the end tangent (linear extrapolation), which keeps gait functions sane past their last knot.

Evaluation is compiled (numba): the synthesizer evaluates and inverts thousands of small curves per
frame, where numpy's per-call overhead, not the arithmetic, would be the cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import ArrayLike, NDArray

from gaitwalk.gaitlib.compiled import kernel

Array = NDArray[np.float64]
# Knot rows as the compiled functions take them: an array row, or a tuple of floats.
Knots = Array | tuple[float, ...]


@dataclass(frozen=True, eq=False)
class Hermite:
    """A piecewise cubic Hermite curve. ``t``, ``x``, ``dx`` are (K,) knot times, values, slopes."""

    t: Array
    x: Array
    dx: Array

    def __post_init__(self) -> None:
        t = np.atleast_1d(np.asarray(self.t, dtype=np.float64))
        x = np.atleast_1d(np.asarray(self.x, dtype=np.float64))
        dx = np.atleast_1d(np.asarray(self.dx, dtype=np.float64))
        if t.ndim != 1 or t.shape != x.shape or t.shape != dx.shape or t.size == 0:
            raise ValueError(f"knots: t, x, dx must be equal-length 1-D arrays, got {t.shape}, {x.shape}, {dx.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x)) and np.all(np.isfinite(dx))):
            raise ValueError("knots: values must be finite")
        if np.any(np.diff(t) <= 0.0):
            i = int(np.nonzero(np.diff(t) <= 0.0)[0][0])
            raise ValueError(f"knots: times must increase strictly (knot {i + 1} at t={t[i + 1]:g} after t={t[i]:g})")
        for name, a in (("t", t), ("x", x), ("dx", dx)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    @classmethod
    def from_tuples(cls, constraints: ArrayLike) -> Hermite:
        c = np.asarray(constraints, dtype=np.float64).reshape(-1, 3)
        return cls(c[:, 0], c[:, 1], c[:, 2])

    def __call__(self, s: ArrayLike) -> Array:
        return evaluate(self.t, self.x, self.dx, s)[0]

    def slope(self, s: ArrayLike) -> Array:
        return evaluate(self.t, self.x, self.dx, s)[1]


def evaluate(t: ArrayLike, x: ArrayLike, dx: ArrayLike, s: ArrayLike) -> tuple[Array, Array]:
    """Value and slope at ``s`` of the Hermite curve through knots ``(t, x, dx)``.

    ``t``, ``x``, ``dx`` are (..., K) so a batch of curves (one per walker) evaluates in one call
    at a batch of parameters ``s`` (...,); a single curve takes (K,) knots and any ``s``.
    """
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    dx = np.asarray(dx, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    k = t.shape[-1]
    shape = np.broadcast_shapes(t.shape[:-1], s.shape)
    rows = [np.ascontiguousarray(np.broadcast_to(a, (*shape, k)).reshape(-1, k)) for a in (t, x, dx)]
    value, slope = _evaluate_rows(rows[0], rows[1], rows[2], np.ascontiguousarray(np.broadcast_to(s, shape).reshape(-1)))
    return value.reshape(shape), slope.reshape(shape)


# Inlined into its callers: called across modules, each call would pass the knot arrays' full
# descriptors, several times the cost of the arithmetic.
@njit(cache=True, nogil=True, inline="always")
def value_slope(t: Knots, x: Knots, dx: Knots, k: int, s: float) -> tuple[float, float]:
    """Value and slope at ``s`` of one curve: the first ``k`` knots of ``t``, ``x``, ``dx``.

    This scalar form is the one implementation: :func:`evaluate` loops it over batches and the
    walker's compiled kernel calls it per curve.
    """
    if k == 1:
        return x[0] + dx[0] * (s - t[0]), dx[0]
    # Segment: the last interior knot at or before s (knots are sorted).
    i = 0
    for j in range(1, k - 1):
        if t[j] <= s:
            i = j
    t0, t1, x0, x1, m0, m1 = t[i], t[i + 1], x[i], x[i + 1], dx[i], dx[i + 1]
    if s < t0:
        return x0 + m0 * (s - t0), m0
    if s > t1:
        return x1 + m1 * (s - t1), m1
    h = t1 - t0
    u = min(max((s - t0) / h, 0.0), 1.0)
    u2 = u * u
    u3 = u2 * u
    value = (2 * u3 - 3 * u2 + 1) * x0 + (u3 - 2 * u2 + u) * h * m0 + (-2 * u3 + 3 * u2) * x1 + (u3 - u2) * h * m1
    slope = ((6 * u2 - 6 * u) * x0 + (3 * u2 - 4 * u + 1) * h * m0 + (-6 * u2 + 6 * u) * x1 + (3 * u2 - 2 * u) * h * m1) / h
    return value, slope


# Compiled as the kernel is (no reference counting): it calls this several times per walker and frame.
@kernel
def invert(t: Knots, x: Knots, dx: Knots, k: int, target: float) -> float:
    """The first parameter at which a non-decreasing curve (first ``k`` knots) reaches ``target``.

    Below the first knot's value: the first knot's time; past the last: along the end tangent.
    Inside, the crossing segment's cubic is solved by Newton's method kept inside a shrinking
    bracket (bisection where a Newton step would leave it), to about 1e-15 of the segment.
    """
    if not target > x[0]:
        return t[0]
    for i in range(k - 1):
        if x[i + 1] >= target:
            t0, h, x0, x1 = t[i], t[i + 1] - t[i], x[i], x[i + 1]
            m0, m1 = dx[i] * h, dx[i + 1] * h
            lo, hi = 0.0, 1.0
            u = (target - x0) / (x1 - x0)
            for _ in range(60):
                u2 = u * u
                u3 = u2 * u
                f = (2 * u3 - 3 * u2 + 1) * x0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * x1 + (u3 - u2) * m1 - target
                if f < 0.0:
                    lo = u
                else:
                    hi = u
                d = (6 * u2 - 6 * u) * x0 + (3 * u2 - 4 * u + 1) * m0 + (-6 * u2 + 6 * u) * x1 + (3 * u2 - 2 * u) * m1
                step = u - f / d if d > 0.0 else -1.0
                if abs(step - u) < 1e-15 or hi - lo < 1e-15:
                    u = min(max(step, lo), hi)
                    break
                # Bisect only where Newton would leave the bracket: a converged step that lands
                # on an end of the bracket must not be thrown back to its middle.
                u = step if lo < step < hi else 0.5 * (lo + hi)
            return t0 + u * h
    return t[k - 1] + (target - x[k - 1]) / max(dx[k - 1], 1e-6)


@njit(cache=True, nogil=True)
def _evaluate_rows(t: Array, x: Array, dx: Array, s: Array) -> tuple[Array, Array]:
    n, k = t.shape
    value = np.empty(n)
    slope = np.empty(n)
    for i in range(n):
        value[i], slope[i] = value_slope(t[i], x[i], dx[i], k, s[i])
    return value, slope


def monotone_slopes(t: ArrayLike, x: ArrayLike, start_slope: float | None = None, end_slope: float | None = None) -> Array:
    """Slopes that make the Hermite curve through ``(t, x)`` monotone wherever the data are.

    Fritsch–Carlson: interior slopes are the harmonic mean of the neighbouring secants (zero at a
    local extremum), end slopes default to their secant; both ends may be pinned, and pinned or
    not, every slope is limited to three times its secants so no segment overshoots.
    """
    t = np.asarray(t, dtype=np.float64)
    x = np.asarray(x, dtype=np.float64)
    secants = np.diff(x) / np.diff(t)
    m = np.empty_like(x)
    m[0] = secants[0] if start_slope is None else start_slope
    m[-1] = secants[-1] if end_slope is None else end_slope
    a, b = secants[:-1], secants[1:]
    same_sign = a * b > 0.0
    m[1:-1] = np.where(same_sign, 2.0 * a * b / np.where(same_sign, a + b, 1.0), 0.0)
    pinned = np.zeros(m.shape, dtype=bool)
    pinned[0] = start_slope is not None
    pinned[-1] = end_slope is not None
    # Limit free slopes to the sign and three times the secant of both segments they touch
    # (the Fritsch–Carlson region); pinned slopes carry continuity and are left as given.
    for j, sec in enumerate(secants):
        for idx in (j, j + 1):
            if not pinned[idx]:
                m[idx] = np.clip(m[idx], min(0.0, 3.0 * sec), max(0.0, 3.0 * sec))
    return m
