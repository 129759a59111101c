"""The v knots of a least-squares fit follow the data (``fitting.prepare.data_knots``)."""

from __future__ import annotations

import numpy as np
import pytest

from heartspline.fitting import fit_points
from heartspline.fitting.prepare import KNOT_BINS, MIN_SPAN_SHARE, data_knots, knots_for
from heartspline.geometry import AxisFrame

UNIFORM = knots_for((16, 12), (3, 3), True)[1]          # 8 interior knots
INNER = slice(4, -4)
TARGETS = np.arange(1, 9) / 9


def test_uniform_data_keep_uniform_knots() -> None:
    v = np.random.default_rng(0).random(200_000)
    k = data_knots(v, UNIFORM, 3)
    assert k.shape == UNIFORM.shape
    np.testing.assert_array_equal(k[:4], 0.0)
    np.testing.assert_array_equal(k[-4:], 1.0)
    np.testing.assert_allclose(k[INNER], TARGETS, atol=5e-3)


def test_interior_knots_are_the_quantiles_of_the_data() -> None:
    """Against numpy's quantiles of the same data: a density (2 + 2v) / 3 on [0, 1]."""
    v = np.sqrt(1.0 + 3.0 * np.random.default_rng(1).random(300_000)) - 1.0
    k = data_knots(v, UNIFORM, 3)[INNER]
    np.testing.assert_allclose(k, np.quantile(v, TARGETS), atol=1.0 / KNOT_BINS)
    np.testing.assert_allclose(k, np.sqrt(1.0 + 3.0 * TARGETS) - 1.0, atol=5e-3)


def test_where_there_are_no_data_the_mean_density_is_kept() -> None:
    """Data only on [0.3, 1] (an extrapolated apex): uniform knots, not all above 0.3."""
    v = np.random.default_rng(2).uniform(0.3, 1.0, 100_000)
    np.testing.assert_allclose(data_knots(v, UNIFORM, 3)[INNER], TARGETS, atol=5e-3)


def test_data_on_slices_keep_uniform_knots() -> None:
    """A stack of slices (lumps along v, empty between them): the uniform knots."""
    v = np.repeat(np.linspace(0.1, 1.0, 10), 500) + np.tile(np.linspace(0, 1e-3, 500), 10)
    np.testing.assert_array_equal(data_knots(v, UNIFORM, 3), UNIFORM)


def test_no_span_shorter_than_the_floor() -> None:
    """Dense data with a lump of 90 % of them: every span at least the floor, summing to 1."""
    rng = np.random.default_rng(4)
    v = np.concatenate([rng.random(20_000), rng.uniform(0.50, 0.52, 180_000)])
    k = data_knots(v, UNIFORM, 3)
    spans = np.diff(k[3:-3])
    assert spans.min() >= MIN_SPAN_SHARE / 9 * (1 - 1e-12)
    assert abs(spans.sum() - 1.0) < 1e-12
    assert np.sum((k[INNER] > 0.45) & (k[INNER] < 0.6)) >= 2    # the lump draws knots


@pytest.mark.parametrize("v", [np.array([]), np.array([0.5])])
def test_degenerate_data(v: np.ndarray) -> None:
    k = data_knots(v, UNIFORM, 3)
    assert np.all(np.diff(k) >= 0) and k[0] == 0.0 and k[-1] == 1.0


def test_a_fit_places_its_v_knots_at_the_data() -> None:
    """A cylinder sampled densely low and sparsely high: more knots where the data are."""
    rng = np.random.default_rng(3)
    n = 40_000
    z = 80.0 * rng.random(n) ** 2                    # density falls with height
    t = rng.uniform(0, 2 * np.pi, n)
    r = 20.0 + 3.0 * np.sin(z / 9.0)
    pts = np.column_stack([r * np.cos(t), r * np.sin(t), z])
    model = fit_points(pts, "cylindrical", frame=AxisFrame(), z_apex=-5.0)
    kv = np.asarray(model.surface.knots_v)[INNER]
    assert np.all(np.diff(kv) > 0)
    # the lower half of the parameter range holds more than half of the interior knots
    assert np.sum(kv < 0.5) >= 5


def test_the_model_says_which_knots_it_has() -> None:
    rng = np.random.default_rng(5)
    t, z = rng.uniform(0, 2 * np.pi, 20_000), rng.uniform(0, 60, 20_000)
    cloud = np.column_stack([20 * np.cos(t), 20 * np.sin(t), z])
    assert fit_points(cloud, frame=AxisFrame(), z_apex=-5.0).info["knots_v"] == "data shares"
    rings = np.column_stack([20 * np.cos(t), 20 * np.sin(t), np.round(z / 10) * 10])
    assert fit_points(rings, frame=AxisFrame(), z_apex=-5.0).info["knots_v"] == "uniform"


@pytest.mark.parametrize("k", [40, 90, 130, 143, 144, 150])
def test_few_data_decide_their_knots_as_many_would(k: int) -> None:
    """Fewer data than coarse bins (144 for 12 rows) are judged from their ends alone;
    the same data counted twice go through every bin: the same knots."""
    rng = np.random.default_rng(k)
    for v in (np.linspace(0.05, 0.95, k), np.sort(rng.uniform(0.3, 0.5, k)),
              np.sort(rng.uniform(0.0, 1.0, k) ** 2)):
        np.testing.assert_allclose(data_knots(v, UNIFORM, 3), data_knots(np.repeat(v, 2),
                                                                          UNIFORM, 3),
                                   rtol=0, atol=1e-14)
