"""Smoothing, ROI and threshold segmentation: each step against exact values."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from heartspline.errors import InputError
from heartspline.imaging import Volume
from heartspline.imaging.roi import bounding_box, crop, select_component
from heartspline.imaging.smoothing import smooth
from heartspline.imaging.threshold import (
    auto_thresholds,
    fill_holes_per_slice,
    has_middle_class,
    segment,
    target_threshold,
)


def test_gaussian_sigma_is_in_mm_on_every_axis() -> None:
    spacing = (2.0, 0.5, 1.0)
    data = np.zeros((41, 121, 61), dtype=np.float32)
    data[20, 60, 30] = 1.0
    out = smooth(Volume.from_spacing(data, spacing), sigma_mm=3.0)
    assert out.data.sum() == pytest.approx(1.0, rel=1e-4)
    for ax, h in enumerate(spacing):
        other = tuple(a for a in range(3) if a != ax)
        w = out.data.sum(axis=other)
        x = (np.arange(w.size) - w.size // 2) * h
        assert np.sqrt(np.sum(w * x * x) / w.sum()) == pytest.approx(3.0, rel=0.01)
    assert out.meta["smoothing"]["sigma_vox"] == [1.5, 6.0, 3.0]


def test_median_removes_a_spike_and_keeps_an_edge() -> None:
    data = np.zeros((9, 9, 9), dtype=np.float32)
    data[:, :, 5:] = 100.0
    data[4, 4, 2] = 1000.0
    out = smooth(Volume.from_spacing(data, (1.0, 1.0, 1.0)), "median", size_mm=3.0)
    assert out.data[4, 4, 2] == 0.0
    np.testing.assert_array_equal(out.data[:, :, 5:], 100.0)
    np.testing.assert_array_equal(out.data[:, :, :5], 0.0)
    assert out.meta["smoothing"]["size_vox"] == [3, 3, 3]


def test_smooth_rejects_cine_and_bad_sizes() -> None:
    with pytest.raises(InputError, match="3-D volume"):
        smooth(Volume(np.zeros((2, 3, 3, 3))))
    with pytest.raises(InputError, match="sigma_mm must be >= 0"):
        smooth(Volume(np.zeros((3, 3, 3))), sigma_mm=-1.0)


def test_crop_keeps_voxels_in_place_in_the_world() -> None:
    aff = np.array([[0.8, 0.1, 0.0, -20.0], [0.0, 0.7, 0.3, 5.0], [0.1, 0.0, 2.0, 30.0],
                    [0, 0, 0, 1.0]])
    data = np.arange(10 * 12 * 14, dtype=float).reshape(10, 12, 14)
    vol = Volume(data, aff)
    sub = crop(vol, [[2, 3, 4], [7, 9, 13]], units="voxel")
    assert sub.shape == (5, 6, 9)
    np.testing.assert_array_equal(sub.data, data[2:7, 3:9, 4:13])
    idx = np.array([[0, 0, 0], [4, 5, 8], [1, 2, 3]])
    shifted = vol.index_to_world(idx + np.array([2, 3, 4]))
    np.testing.assert_allclose(sub.index_to_world(idx), shifted, atol=1e-12)


def test_crop_in_mm_takes_the_voxel_centres_inside_the_box() -> None:
    vol = Volume.from_spacing(np.zeros((20, 30, 40)), (2.0, 1.0, 0.5), origin=(10, 20, 30))
    sub = crop(vol, [[12.2, 21.0, 34.0], [15.0, 25.5, 41.0]], units="mm")
    # x: 12.2 .. 15.0 at 0.5 mm from 10 -> indices 5..10; y: 21..25.5 -> 1..5; z: 34..41 -> 2..5
    assert sub.meta["roi_vox"] == [[2, 1, 5], [6, 6, 11]]
    np.testing.assert_allclose(sub.index_to_world([0, 0, 0]), [12.5, 21.0, 34.0])
    with pytest.raises(InputError, match="does not overlap"):
        crop(vol, [[-50, -50, -50], [-40, -40, -40]])


def _two_blobs() -> tuple[Volume, np.ndarray]:
    m = np.zeros((20, 20, 40), dtype=bool)
    m[5:15, 5:15, 2:12] = True        # 1000 voxels
    m[8:12, 8:12, 25:29] = True       # 64 voxels
    return Volume.from_spacing(m.astype(np.float32), (1.0, 1.0, 1.0)), m


def test_component_by_seed_or_largest() -> None:
    vol, m = _two_blobs()
    assert select_component(m).sum() == 1000
    small = select_component(m, vol, seed=(27.0, 10.0, 10.0))
    assert small.sum() == 64 and small[10, 10, 27]
    with pytest.raises(InputError, match="not inside the segmented structure"):
        select_component(m, vol, seed=(20.0, 10.0, 10.0))
    with pytest.raises(InputError, match="outside the volume"):
        select_component(m, vol, seed=(200.0, 10.0, 10.0))
    assert bounding_box(m, 1) == (slice(4, 16), slice(4, 16), slice(1, 30))


def test_otsu_and_multiotsu_split_the_classes() -> None:
    rng = np.random.default_rng(0)
    data = rng.choice([-100.0, 40.0, 300.0], size=(30, 30, 30), p=[0.5, 0.3, 0.2])
    data += rng.normal(0, 5, data.shape)
    vol = Volume(data)
    lo, hi = auto_thresholds(vol, 3)
    assert -80 < lo < 20 and 60 < hi < 280
    assert target_threshold(vol, "epi") == lo and target_threshold(vol, "endo") == hi
    two = Volume(np.where(data > 100, 300.0, -100.0))
    assert -100 < target_threshold(two, "outer") < 300
    with pytest.raises(InputError, match="constant"):
        auto_thresholds(Volume(np.zeros((4, 4, 4))))
    with pytest.raises(InputError, match="too few distinct intensities"):
        auto_thresholds(two, 3)


def test_outer_threshold_skips_a_middle_material() -> None:
    """Air, a wooden block (-400 HU) and a silicone object: the object alone is 'outer'."""
    rng = np.random.default_rng(1)
    data = np.full((40, 40, 40), -1000.0)
    data[:, :, 25:32] = -400.0
    data[5:35, 5:35, 5:22] = 100.0
    data[:, 10:14, :] = rng.uniform(-1000, 100, (40, 4, 40))  # partial volume: flat mix
    data += rng.normal(0, 10, data.shape)
    vol = Volume(data)
    assert has_middle_class(vol)
    assert -400 < target_threshold(vol, "outer") < 100
    no_block = data.copy()
    no_block[:, :, 25:32] = -1000.0 + rng.normal(0, 10, (40, 40, 7))
    no_block[:, 10:14, :] = rng.uniform(-1000, 100, (40, 4, 40))
    no_block = Volume(no_block)
    assert not has_middle_class(no_block)
    assert -1000 < target_threshold(no_block, "outer") < 100


def test_holes_are_filled_per_slice_including_the_end_slices() -> None:
    m = np.zeros((3, 9, 9), dtype=bool)
    m[:, 2:7, 2:7] = True
    m[:, 4, 4] = False                 # a hole on every slice, the first and last included
    m[1, 4, 2] = False                 # slice 1: the hole opens to the outside in-plane...
    m[1, 4, 3] = False
    filled = fill_holes_per_slice(m)
    assert filled[0, 4, 4] and filled[2, 4, 4]
    assert not filled[1, 4, 4]         # ...so it is not a hole there, whatever slices 0/2 say


@pytest.mark.parametrize("shape", [(6, 20, 24), (4, 1, 9), (3, 7, 1), (5, 30, 30)])
def test_holes_per_slice_are_scipys_2d_holes_slice_by_slice(shape) -> None:
    rng = np.random.default_rng(sum(shape))
    for share in (0.3, 0.5, 0.7):
        m = rng.random(shape) < share
        m[:, ::7] |= ndimage.gaussian_filter(rng.random(shape), 1.0)[:, ::7] > 0.5
        naive = np.stack([ndimage.binary_fill_holes(s) for s in m])   # 4-connected in 2-D
        np.testing.assert_array_equal(fill_holes_per_slice(m), naive)
        if share >= 0.5 and min(shape[1:]) > 2:
            assert (naive & ~m).any()              # the denser masks do have holes


@pytest.mark.parametrize("shape", [(0, 5, 5), (3, 0, 5), (3, 5, 0)])
def test_holes_per_slice_of_an_empty_array_are_none(shape) -> None:
    filled = fill_holes_per_slice(np.zeros(shape, dtype=bool))
    assert filled.shape == shape and filled.dtype == bool


def test_segment_keeps_the_seeded_component_and_fills_it() -> None:
    vol, _ = _two_blobs()
    data = vol.data * 100.0
    data[10, 10, 7] = 0.0              # a hole inside the big blob
    v = Volume(data, vol.affine)
    mask = segment(v, "outer", 50.0, seed=(7.0, 7.0, 7.0))
    assert mask.sum() == 1000 and mask[10, 10, 7]
    auto = segment(v, "outer")
    assert auto.sum() == 1000
