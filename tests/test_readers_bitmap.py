"""Bitmap slice stacks: index files, natural order, bit depths, RGB, formats."""

from __future__ import annotations

import json
import warnings

import imageio.v3 as iio
import numpy as np
import pytest

from heartspline.imaging.readers import read_bitmap
from heartspline.imaging.readers._common import natural_key


def _slices(n: int = 4, shape: tuple[int, int] = (6, 5), dtype=np.uint8) -> np.ndarray:
    rng = np.random.default_rng(11)
    return rng.integers(0, np.iinfo(dtype).max, (n, *shape)).astype(dtype)


def test_index_csv_orders_slices_by_row_not_by_file_name(tmp_path):
    imgs = _slices()
    names = ["d.png", "b.png", "c.png", "a.png"]
    for name, img in zip(names, imgs, strict=True):
        iio.imwrite(tmp_path / name, img)
    rows = "\n".join(f"{n},{z}" for n, z in zip(names, [5.0, 7.5, 10.0, 12.5], strict=True))
    (tmp_path / "index.csv").write_text("file,z_mm,pixel_mm\n" + rows.replace(
        "\n", ",0.6\n") + ",0.6\n")
    vol = read_bitmap(tmp_path)
    np.testing.assert_array_equal(vol.data, imgs.astype(np.float32))
    np.testing.assert_allclose(vol.spacing, (2.5, 0.6, 0.6))
    np.testing.assert_allclose(vol.index_to_world([2, 1, 3]), [1.8, 0.6, 10.0])


def test_decreasing_z_gives_a_negative_slice_step(tmp_path):
    imgs = _slices(3)
    for k, img in enumerate(imgs):
        iio.imwrite(tmp_path / f"s{k}.png", img)
    (tmp_path / "index.csv").write_text("file,z_mm\ns0.png,30\ns1.png,28\ns2.png,26\n")
    (tmp_path / "geometry.json").write_text(json.dumps(
        {"dx_mm": 0.5, "dy_mm": 0.75, "origin_mm": [-10, 20]}))
    vol = read_bitmap(tmp_path)
    np.testing.assert_allclose(vol.affine[:3, 2], [0, 0, -2.0])
    np.testing.assert_allclose(vol.index_to_world([2, 4, 2]), [-9.0, 23.0, 26.0])


def test_plain_file_list_with_slice_spacing(tmp_path):
    imgs = _slices(3, dtype=np.uint16)
    for name, img in zip(["x3.png", "x1.png", "x2.png"], imgs, strict=True):
        iio.imwrite(tmp_path / name, img)
    (tmp_path / "index.txt").write_text("# order\nx3.png\nx1.png\nx2.png\n")
    vol = read_bitmap(tmp_path, slice_spacing_mm=1.5, pixel_mm=0.9)
    np.testing.assert_array_equal(vol.data, imgs.astype(np.float32))  # 16-bit kept
    assert vol.spacing == pytest.approx((1.5, 0.9, 0.9))


def test_no_index_uses_natural_order_and_warns(tmp_path):
    imgs = _slices(11)
    for k, img in enumerate(imgs):
        iio.imwrite(tmp_path / f"img{k}.png", img)
    with pytest.warns(UserWarning, match="natural file-name order"):
        vol = read_bitmap(tmp_path, slice_spacing_mm=2.0, pixel_mm=1.0)
    np.testing.assert_array_equal(vol.data, imgs.astype(np.float32))
    assert vol.meta["files"][:3] == ["img0.png", "img1.png", "img2.png"]
    assert sorted(["img10", "img2", "img1"], key=natural_key) == ["img1", "img2", "img10"]


def test_rgb_is_made_grey_by_luminance(tmp_path):
    rgb = np.zeros((2, 4, 4, 3), dtype=np.uint8)
    rgb[..., 0], rgb[..., 1], rgb[..., 2] = 200, 100, 50
    for k, img in enumerate(rgb):
        iio.imwrite(tmp_path / f"c{k}.png", img)
    (tmp_path / "index.csv").write_text("file,z_mm,pixel_mm\nc0.png,0,1\nc1.png,1,1\n")
    vol = read_bitmap(tmp_path)
    np.testing.assert_allclose(vol.data, 0.2125 * 200 + 0.7154 * 100 + 0.0721 * 50, rtol=1e-6)


@pytest.mark.parametrize("ext", ["tif", "bmp", "jpg"])
def test_other_formats_read_by_content(tmp_path, ext):
    imgs = _slices(2, shape=(16, 16))
    imgs[:] = 120  # flat, so lossy JPEG is exact up to rounding
    for k, img in enumerate(imgs):
        iio.imwrite(tmp_path / f"s{k}.{ext}", img)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        vol = read_bitmap(tmp_path, slice_spacing_mm=1.0, pixel_mm=1.0)
    assert vol.shape == (2, 16, 16)
    assert np.max(np.abs(vol.data - 120)) <= 1.0


@pytest.mark.parametrize("mode", ["L", "I;16", "RGB", "RGBA", "tiff"])
def test_pillow_fast_path_reads_what_imageio_reads(tmp_path, mode):
    """PNG slices decoded by Pillow directly give imageio's arrays (TIFF goes through it)."""
    from heartspline.imaging.readers import bitmap

    rng = np.random.default_rng(3)
    shape = {"RGB": (7, 5, 3), "RGBA": (7, 5, 4)}.get(mode, (7, 5))
    img = rng.integers(0, 60000 if mode == "I;16" else 255, shape).astype(
        np.uint16 if mode == "I;16" else np.uint8)
    path = tmp_path / ("s.tif" if mode == "tiff" else "s.png")
    iio.imwrite(path, img)
    assert (bitmap._open_png(path) is None) == (mode == "tiff")
    assert bitmap._header_shape(path) == tuple(int(n) for n in iio.improps(path).shape)
    np.testing.assert_array_equal(bitmap._decode(path), iio.imread(path))
