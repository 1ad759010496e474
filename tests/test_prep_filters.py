"""prepare's numpy filters against scipy.ndimage, bit for bit: on random signals and on every real clip's own joints."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from gaitwalk.gaitlib.prep import filters
from gaitwalk.gaitlib.prep.contacts import FLOOR_QUANTILE, FLOOR_S, SMOOTH_S
from gaitwalk.gaitlib.prep.inplace import TRAVEL_SMOOTH_S
from gaitwalk.io.clips import read_clip
from prepare_clips import DATA, SHARED_CLIPS

MODES = ("nearest", "wrap")


def assert_bits_equal(ours: np.ndarray, theirs: np.ndarray) -> None:
    assert ours.shape == theirs.shape and ours.dtype == theirs.dtype
    # Bit patterns: a different rounding anywhere, or a zero of the other sign, fails.
    np.testing.assert_array_equal(np.ascontiguousarray(ours).view(np.int64), np.ascontiguousarray(theirs).view(np.int64))


def signals(seed: int) -> list[np.ndarray]:
    """Signals of many lengths (down to one sample) and scales, some holding runs of exact zeros."""
    rng = np.random.default_rng(seed)
    out = []
    for n in (1, 2, 5, 17, 64, 301):
        x = rng.normal(size=n) * 10.0 ** rng.uniform(-3, 3)
        out.append(x)
        out.append(np.where(rng.random(n) < 0.5, 0.0, x))
    return out


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("sigma", [0.5, 0.6, 1.0, 2.4, 3.3, 7.5, 30.0])
def test_gaussian_filter1d_is_scipys(mode: str, sigma: float) -> None:
    # Sigmas whose kernel reaches far past the shortest signals: the padding repeats or wraps many times.
    for x in signals(int(sigma * 10)):
        assert_bits_equal(filters.gaussian_filter1d(x, sigma, mode=mode), ndimage.gaussian_filter1d(x, sigma, mode=mode))


@pytest.mark.parametrize("axis", [0, 1, -1])
def test_gaussian_filter1d_along_any_axis_is_scipys(axis: int) -> None:
    x = np.random.default_rng(4).normal(size=(40, 5, 3))
    for mode in MODES:
        assert_bits_equal(filters.gaussian_filter1d(x, 2.2, axis=axis, mode=mode), ndimage.gaussian_filter1d(x, 2.2, axis=axis, mode=mode))


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("size", [1, 2, 3, 8, 21, 90])
def test_maximum_filter1d_is_scipys(mode: str, size: int) -> None:
    for x in signals(size):
        assert_bits_equal(filters.maximum_filter1d(x, size, mode=mode), ndimage.maximum_filter1d(x, size, mode=mode))


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("percentile", [0.0, 5.0, 37.5, 50.0, 99.0, 100.0])
def test_percentile_filter_is_scipys(mode: str, percentile: float) -> None:
    for size in (1, 2, 3, 8, 21, 61):
        for x in signals(size):
            theirs = ndimage.percentile_filter(x, percentile, size=size, mode=mode)
            assert_bits_equal(filters.percentile_filter(x, percentile, size, mode=mode), theirs)


def test_a_window_holding_zeros_of_both_signs_gives_an_equal_value() -> None:
    # -0.0 == 0.0: which of the two a window ranks first is the one thing left to the sort.
    x = np.array([0.0, -0.0, 1.0, -0.0, 0.0, 2.0, -1.0, -0.0])
    for size in (2, 3, 5):
        np.testing.assert_array_equal(
            filters.percentile_filter(x, 50.0, size), ndimage.percentile_filter(x, 50.0, size=size, mode="nearest")
        )
        np.testing.assert_array_equal(filters.maximum_filter1d(x, size), ndimage.maximum_filter1d(x, size, mode="nearest"))


def test_unsupported_modes_and_percentiles_are_refused() -> None:
    with pytest.raises(ValueError, match="mode"):
        filters.gaussian_filter1d(np.zeros(5), 1.0, mode="reflect")
    with pytest.raises(ValueError, match="percentile"):
        filters.percentile_filter(np.zeros(5), 101.0, 3)


@pytest.mark.parametrize("spec", SHARED_CLIPS)
def test_filters_on_a_real_clips_joints_are_scipys(spec: str) -> None:
    # prepare's own settings on every joint's world track (its raw file units: what prepare sees
    # before placing it differs only by a scale).
    rel, _, animation = spec.partition(":")
    clip = read_clip(DATA / rel, animation=animation or None).clip
    world = clip.world()[1]
    for sigma in (SMOOTH_S * clip.fps, TRAVEL_SMOOTH_S * clip.fps):
        for mode in MODES:
            ours = filters.gaussian_filter1d(world, sigma, axis=0, mode=mode)
            assert_bits_equal(ours, ndimage.gaussian_filter1d(world, sigma, axis=0, mode=mode))
    size = max(3, round(FLOOR_S * clip.fps) | 1)
    for track in world[..., 1].T:
        heights = track - track.min()
        theirs = ndimage.percentile_filter(heights, FLOOR_QUANTILE, size=size, mode="nearest")
        assert_bits_equal(filters.percentile_filter(heights, FLOOR_QUANTILE, size, mode="nearest"), theirs)
        assert_bits_equal(filters.maximum_filter1d(heights, 7, mode="wrap"), ndimage.maximum_filter1d(heights, 7, mode="wrap"))
