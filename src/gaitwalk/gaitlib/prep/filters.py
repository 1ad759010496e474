"""The 1-D filters ``prepare`` smooths and bounds its signals with, in numpy.

Each gives what the ``scipy.ndimage`` function of the same name gives, bit for bit (the same
kernel, summed in the same order), for the boundary modes prepare uses: ``"nearest"`` (the end
values repeat) and ``"wrap"`` (periodic). Importing ``scipy.ndimage`` takes longer than preparing
the bundled walk, and every ``gaitwalk synth`` of a raw clip prepares it.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

# np.pad's names for the boundary modes.
_PAD_MODES: dict[str, Literal["edge", "wrap"]] = {"nearest": "edge", "wrap": "wrap"}
# How many sigmas the Gaussian kernel reaches (scipy's default ``truncate``).
_TRUNCATE = 4.0


def _padded(values: Array, before: int, after: int, mode: str) -> Array:
    """``values`` extended along axis 0 by ``before`` and ``after`` samples as ``mode`` says."""
    if mode not in _PAD_MODES:
        raise ValueError(f"mode: expected one of {', '.join(_PAD_MODES)}, got {mode!r}")
    return np.pad(values, [(before, after)] + [(0, 0)] * (values.ndim - 1), mode=_PAD_MODES[mode])


def gaussian_filter1d(values: ArrayLike, sigma: float, axis: int = -1, mode: str = "nearest") -> Array:
    """``values`` smoothed along ``axis`` by a Gaussian of standard deviation ``sigma`` samples,
    truncated at four sigmas."""
    moved = np.moveaxis(np.asarray(values, dtype=np.float64), axis, 0)
    radius = int(_TRUNCATE * float(sigma) + 0.5)
    offsets = np.arange(-radius, radius + 1)
    weights = np.exp(-0.5 / (sigma * sigma) * offsets**2)
    weights = weights / weights.sum()
    n = moved.shape[0]
    padded = _padded(moved, radius, radius, mode)
    # As scipy sums a symmetric kernel: the centre first, then each pair of samples from the
    # outermost inwards, so every rounding is the same as scipy's.
    out = padded[radius : radius + n] * weights[radius]
    for k in range(radius, 0, -1):
        out += (padded[radius - k : radius - k + n] + padded[radius + k : radius + k + n]) * weights[radius - k]
    return np.moveaxis(out, 0, axis)


def _windows(values: ArrayLike, size: int, mode: str) -> Array:
    """(n, size) the ``size`` samples of 1-D ``values`` around each one (as scipy centres a window:
    ``size // 2`` before it)."""
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or size < 1:
        raise ValueError(f"expected 1-D values and a window of at least 1, got shape {values.shape} and size {size}")
    before = size // 2
    return np.lib.stride_tricks.sliding_window_view(_padded(values, before, size - 1 - before, mode), size)


def maximum_filter1d(values: ArrayLike, size: int, mode: str = "nearest") -> Array:
    """(n,) the largest of the ``size`` samples around each sample of 1-D ``values``."""
    return _windows(values, size, mode).max(axis=1)


def percentile_filter(values: ArrayLike, percentile: float, size: int, mode: str = "nearest") -> Array:
    """(n,) the ``percentile`` (0..100) of the ``size`` samples around each sample of 1-D ``values``:
    the sample of rank ``int(size * percentile / 100)`` among them, as scipy ranks (no interpolation)."""
    if not 0.0 <= percentile <= 100.0:
        raise ValueError(f"percentile: expected 0..100, got {percentile}")
    rank = size - 1 if percentile == 100.0 else int(float(size) * percentile / 100.0)
    return np.partition(_windows(values, size, mode), rank, axis=1)[:, rank]
