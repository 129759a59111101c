"""The ends of scattered heights: from their density, not from the noise extremes."""

from __future__ import annotations

import numpy as np

from heartspline.fitting.parametrize import _density_ends, _two_highest, _uniform_bins


def test_noisy_band_ends_stay_put_as_points_grow() -> None:
    # heights uniform on [0, 70] with N(0, 0.5^2) noise: the extremes lie 1-1.5 mm
    # outside and move out as the points grow; the density edges stay within 0.25 mm
    rng = np.random.default_rng(0)
    ends = []
    for n in (10_000, 100_000, 1_000_000):
        z = rng.uniform(0.0, 70.0, n) + rng.normal(0.0, 0.5, n)
        ends.append(_density_ends(z))
        assert z.max() > 71.0 and z.min() < -1.0
    for lo, hi in ends:
        assert abs(lo) < 0.25 and abs(hi - 70.0) < 0.25


def test_noise_free_ends_are_the_extremes() -> None:
    rng = np.random.default_rng(1)
    z = rng.uniform(3.0, 70.0, 50_000)
    assert _density_ends(z) == (z.min(), z.max())


def test_uniform_bins_equal_the_search() -> None:
    rng = np.random.default_rng(2)
    z = np.r_[rng.uniform(-3, 72, 100_000), np.linspace(0.0, 70.0, 33)]  # edges exactly
    for nb in (1, 7, 32, 256):
        edges = np.linspace(0.0, 70.0, nb + 1)
        want = np.clip(np.searchsorted(edges, z, side="right") - 1, 0, nb - 1)
        assert np.array_equal(_uniform_bins(z, edges), want)


def test_two_highest_per_sector_match_a_sort() -> None:
    rng = np.random.default_rng(3)
    sec = rng.integers(0, 9, 2000)
    sec[sec == 4] = 5  # an empty sector
    z = np.round(rng.uniform(0, 10, 2000))  # many ties
    top, second, size = _two_highest(sec, z, 9)
    order = np.lexsort((z, sec))
    last = np.flatnonzero(np.diff(np.append(sec[order], 9)) != 0)
    assert np.array_equal(top, order[last])
    assert np.array_equal(second, z[order[last - 1]]) and np.all(size >= 2)
