"""The extraction's shortcuts give the values of the plain computations they replace.

``extent._profiles`` prefilters only the block its samples touch; ``edges._window_edge``
samples the rays only inside their edge windows. Both are held to the naive reference
(``map_coordinates`` with its own prefilter on the whole image; every ray sample, then
:func:`~heartspline.imaging.edges.gradient_edge`) bit for bit, on a seeded noisy image.
The image's cubic coefficients, computed once by ``extract`` and handed to the rays and
the axial profiles, give the values each would compute on its own.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from heartspline.errors import InputError
from heartspline.geometry.frames import AxisFrame
from heartspline.imaging import edges, extent
from heartspline.imaging.volume import Volume


@pytest.fixture(scope="module")
def image() -> Volume:
    rng = np.random.default_rng(7)
    z, y, x = np.meshgrid(np.arange(60) * 1.5, np.arange(70) * 0.8, np.arange(80) * 0.7,
                          indexing="ij")
    r = np.hypot(x - 28.0, y - 27.0)
    data = np.where(r < 15.0 + 0.1 * z, 300.0, 0.0) + rng.normal(0.0, 20.0, r.shape)
    affine = np.diag([0.7, 0.8, 1.5, 1.0])
    affine[:3, 3] = [-3.0, 2.0, 5.0]
    return Volume(ndimage.gaussian_filter(data, 1.0).astype(np.float32), affine)


def test_block_profiles_are_the_whole_image_values(image):
    rng = np.random.default_rng(3)
    lows, highs = [[-10, -10, -10]] * 10 + [[-90, 5, 5], [5, 120, 5]], [[60, 60, 100]] * 10 + [
        [-60, 50, 90], [50, 150, 90]]                    # the last two: all far outside
    for low, high in zip(lows, highs, strict=True):
        starts = rng.uniform(low, high, size=(25, 3))
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        t = np.arange(-9.0, 9.01, 0.25) * rng.uniform(0.3, 2.0)
        pts = starts[:, None, :] + t[None, :, None] * d
        idx = image.world_to_index(pts.reshape(-1, 3)).T
        ref = ndimage.map_coordinates(image.data, idx, order=3, mode="nearest")
        got = extent._profiles(image, starts, d, t)
        np.testing.assert_array_equal(got, ref.reshape(len(starts), len(t)).astype(float))


def test_shared_coefficients_give_the_profiles_and_rays_each_computes_alone(image):
    coeffs = edges.cubic_coefficients(image)
    assert coeffs.shape == tuple(n + 2 * edges.PREPAD for n in image.shape)
    frame = AxisFrame(origin=np.array([25.0, 30.0, 2.0]), axis=np.array([0.1, -0.05, 1.0]))
    rng = np.random.default_rng(11)
    starts = rng.uniform(-10.0, 60.0, size=(25, 3))       # inside, near and past the faces
    t = np.arange(-9.0, 9.01, 0.25)
    own = extent._profiles(image, starts, frame.axis, t)
    shared = extent._profiles(image, starts, frame.axis, t, coeffs)
    # float32 coefficients against the block's float64: a few float32 ulps of the range
    np.testing.assert_allclose(shared, own, rtol=0, atol=1e-5 * np.ptp(image.data))
    mask = image.data > 150.0
    heights = np.linspace(5.0, 70.0, 12)
    alone = edges.ray_edges(image, mask, frame, heights, n_angles=16)
    given = edges.ray_edges(image, mask, frame, heights, n_angles=16, coefficients=coeffs)
    np.testing.assert_array_equal(given.radius, alone.radius)
    assert np.isfinite(alone.radius).sum() > 150
    with pytest.raises(InputError, match="do not belong to the image"):
        edges.ray_edges(image, mask, frame, heights,
                        coefficients=edges.cubic_coefficients(Volume(image.data[1:], image.affine)))


@pytest.mark.parametrize("polarity", ["falling", "rising", "either"])
@pytest.mark.parametrize("window_mm", [1.0, 3.0])
def test_window_edges_are_the_full_ray_edges(image, polarity, window_mm):
    frame = AxisFrame(origin=np.array([25.0, 30.0, 2.0]), axis=np.array([0.1, -0.05, 1.0]))
    heights = np.linspace(5.0, 70.0, 23)
    _, dirs = edges.ray_directions(frame, 17)
    t = np.arange(0.0, 30.0, 0.2)
    coeffs = ndimage.spline_filter(image.data, order=3, output=np.float32, mode="nearest")
    rng = np.random.default_rng(5)
    centre = rng.uniform(-2.0, 33.0, (17, 23))          # windows past both ends included
    centre[rng.random(centre.shape) < 0.1] = np.nan      # rays without a crossing
    prof = edges.sample_rays(coeffs, image, frame, heights, dirs, t, prefiltered=True)
    ref = edges.gradient_edge(prof, t, centre, window_mm=window_mm, polarity=polarity)
    got = edges._window_edge(coeffs, image, frame, heights, dirs, t, centre, order=3,
                             window_mm=window_mm, polarity=polarity)
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_array_equal(a, b)
    assert np.isfinite(ref[0]).sum() > 50                # the comparison has edges in it


@pytest.mark.parametrize("chunk", [2, 7, 32])
def test_first_crossings_are_those_of_the_full_rays(image, monkeypatch, chunk):
    monkeypatch.setattr(edges, "_CHUNK", chunk)
    rng = np.random.default_rng(11)
    mask = (image.data > 150.0) & (rng.random(image.data.shape) > 0.02)  # with pinholes
    mask = ndimage.gaussian_filter(mask.astype(np.float32), 0.7)          # partial volume
    frame = AxisFrame(origin=np.array([25.0, 30.0, -5.0]), axis=np.array([0.1, -0.05, 1.0]))
    heights = np.linspace(0.0, 95.0, 31)                                  # some off the image
    _, dirs = edges.ray_directions(frame, 19)
    t = np.arange(0.0, 45.0, 0.2)
    prof = edges.sample_rays(mask, image, frame, heights, dirs, t, order=1, cval=0.0)
    ref = edges.crossing_radius(prof, t)
    got = edges._first_crossing(mask, image, frame, heights, dirs, t)
    np.testing.assert_array_equal(got, ref)
    assert np.isfinite(ref).sum() > 200 and np.isnan(ref).sum() > 0
