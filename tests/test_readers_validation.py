"""Reader field validation and memory bounds (issue 13, items 5 and 6), below the CLI.

The command-line view of the same defects is in ``test_reliability_catalogue.py``; here
each check is tested where it lives: the shared field checks, the bounded gzip read, the
streamed text points, the linear contour grouping, model and truth files, the options a
reader cannot use and the options the budget cannot hold.
"""

from __future__ import annotations

import gzip
import json
import tracemalloc
import warnings
import zlib
from pathlib import Path

import numpy as np
import pytest

from heartspline.errors import InputError, ReaderError, UsageError
from heartspline.imaging.budget import memory_budget
from heartspline.imaging.readers._common import check_coordinates, check_spacing, field_numbers
from heartspline.imaging.smoothing import smooth
from heartspline.imaging.volume import Volume
from heartspline.imaging.writers import write_nifti
from heartspline.io import read
from heartspline.io.contours import read_contour_csv
from heartspline.io.pointcloud import read_pointcloud
from heartspline.models import model_from_dict
from heartspline.study.inputs import read_input
from heartspline.study.options import FitOptions, check_options
from heartspline.study.truth import find_truth


# -- the shared field checks ---------------------------------------------------------------
@pytest.mark.parametrize(("value", "count", "message"), [
    ("three", None, "dx is 'three'; expected a finite number"),
    (None, None, "dx is None; expected a finite number"),
    (True, None, "dx is True; expected a finite number"),
    ([1, 2], None, "dx is \\[1, 2\\]; expected a finite number"),
    (5, 2, "dx is 5; expected 2 numbers"),
    ([1, "a"], 2, "dx is \\[1, 'a'\\]; expected 2 finite numbers"),
    ([1.0, float("inf")], 2, "dx is \\[1.0, inf\\]; expected 2 finite numbers"),
    ("12", 2, "dx is '12'; expected 2 numbers"),
])
def test_field_numbers_names_file_field_value_and_expectation(value: object, count: int | None,
                                                              message: str) -> None:
    with pytest.raises(ReaderError, match=f"^f.json: {message}"):
        field_numbers(value, "f.json", "dx", count)


def test_field_numbers_accepts_numeric_text_and_checks_range() -> None:
    assert field_numbers(["1.5", 2], "f", "v", 2) == [1.5, 2.0]
    with pytest.raises(ReaderError, match=r"expected values in 1 \.\. 32"):
        field_numbers(64, "f", "bits", lo=1, hi=32)
    with pytest.raises(ReaderError, match="expected whole numbers"):
        field_numbers(12.5, "f", "bits", integer=True)


@pytest.mark.parametrize("mm", [1e-3, 0.049, 50.5, 1e30, float("nan")])
def test_spacing_outside_0_05_to_50_mm_is_refused(mm: float) -> None:
    with pytest.raises(ReaderError, match=r"expected 0\.05 to 50 mm per axis"):
        check_spacing([1.0, mm], "scan.nii", "pixdim")
    check_spacing([0.05, 50.0], "scan.nii", "pixdim")


def test_coordinates_beyond_10_m_or_not_finite_are_refused() -> None:
    pts = np.zeros((4, 3))
    check_coordinates(pts, "c.xyz")
    pts[2, 1] = -1.5e4
    with pytest.raises(ReaderError, match=r"1 point\(s\) lie beyond 10000 mm .* row 2"):
        check_coordinates(pts, "c.xyz")
    pts[1, 0] = np.nan
    with pytest.raises(ReaderError, match=r"1 point\(s\) contain NaN or inf \(first at row 1\)"):
        check_coordinates(pts, "c.xyz")


# -- bounded reads -------------------------------------------------------------------------
def test_gzip_nifti_under_another_name_inflates_only_what_its_header_declares(
        tmp_path: Path) -> None:
    data = np.zeros((8, 8, 8), np.float32)
    data[2:6, 2:6, 2:6] = 1.0
    raw = gzip.decompress(write_nifti(Volume(data, np.diag([2.0, 2.0, 2.0, 1.0])),
                                      tmp_path / "v.nii.gz").read_bytes())
    z = zlib.compressobj(1, zlib.DEFLATED, 31)
    p = tmp_path / "scan.img"  # read by content: the name says nothing
    with open(p, "wb") as fh:
        fh.write(z.compress(raw))
        for _ in range(8):  # 128 MiB of zeros after the declared data, ~130 KiB on disk
            fh.write(z.compress(bytes(1 << 24)))
        fh.write(z.flush())
    before = p.read_bytes()
    tracemalloc.start()
    try:
        with memory_budget("64M"):
            vol = read(p)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert vol.data.shape == (8, 8, 8) and float(vol.data.sum()) == 64.0
    assert peak < 16 * 1024**2, f"peak {peak / 1024**2:.0f} MiB: the whole file was inflated"
    assert p.read_bytes() == before


def test_gzip_nifti_whose_header_claims_more_than_the_budget_is_refused_unread(
        tmp_path: Path) -> None:
    import nibabel as nib

    hdr = nib.Nifti1Header()
    hdr.set_data_dtype(np.float32)
    hdr.set_data_shape((1000, 1000, 1000))
    p = tmp_path / "scan.img"
    p.write_bytes(gzip.compress(hdr.binaryblock + b"\x00" * 68))
    with memory_budget("64M"), pytest.raises(InputError, match=r"NIfTI file .* memory budget"):
        read(p, format="nifti")


def test_text_points_are_counted_against_the_budget_as_they_stream(tmp_path: Path) -> None:
    p = tmp_path / "cloud.xyz"
    np.savetxt(p, np.random.default_rng(0).normal(size=(150_000, 3)), fmt="%.3f")
    with memory_budget("4M"), pytest.raises(
            InputError, match="the file holds at least 131072 x 3 = 393,216 values"):
        read_pointcloud(p)
    with memory_budget("64M"):
        assert read_pointcloud(p).shape == (150_000, 3)


def test_a_ply_header_declaring_billions_of_vertices_is_refused_unread(tmp_path: Path) -> None:
    p = tmp_path / "cloud.ply"
    p.write_bytes(b"ply\nformat ascii 1.0\nelement vertex 4000000000\nproperty float x\n"
                  b"property float y\nproperty float z\nend_header\n1 2 3\n")
    with pytest.raises(InputError, match="PLY vertices: the header gives 4000000000 x 3"):
        read_pointcloud(p)


def test_bitmap_slice_sizes_come_from_headers_before_any_decode(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import imageio.v3 as iio

    from heartspline.imaging.readers import bitmap

    for k in range(4):
        iio.imwrite(tmp_path / f"s{k}.png", np.zeros((30, 30) if k != 2 else (3000, 3000),
                                                     np.uint8))
    (tmp_path / "index.csv").write_text(
        "file,z_mm,pixel_mm\n" + "".join(f"s{k}.png,{2 * k},1\n" for k in range(4)))
    decoded: list[Path] = []
    monkeypatch.setattr(bitmap, "_imread", lambda path: decoded.append(path))
    with pytest.raises(ReaderError, match=r"slice 2 \(s2.png\) is 3000x3000 but the others"):
        bitmap.read_bitmap(tmp_path)
    assert decoded == []


def test_smoothing_kernels_are_bounded_in_voxels() -> None:
    vol = Volume.from_spacing(np.zeros((8, 8, 8), np.float32), (1e-3, 1e-3, 1e-3))
    with pytest.raises(InputError, match="smoothing sigma 1 mm is 1000 voxels"):
        smooth(vol, "gaussian", sigma_mm=1.0)
    with pytest.raises(InputError, match="median box 3 mm is 3001 x 3001 x 3001 voxels"):
        smooth(vol, "median", size_mm=3.0)
    fine = Volume.from_spacing(np.zeros((8, 8, 8), np.float32), (0.5, 0.5, 0.5))
    assert smooth(fine, "gaussian", sigma_mm=1.0).data.shape == (8, 8, 8)


# -- contour CSV -------------------------------------------------------------------------
def _write_csv(path: Path, table: np.ndarray) -> Path:
    np.savetxt(path, table, fmt="%.6g", delimiter=",", header="x,y,z,slice", comments="")
    return path


def test_contour_csv_groups_interleaved_rows_by_slice(tmp_path: Path) -> None:
    t = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    rows = [[10 * np.cos(a), 10 * np.sin(a), 4.0 * k, k] for a in t for k in range(5)]
    st = read_contour_csv(_write_csv(tmp_path / "c.csv", np.asarray(rows)))
    assert st.n_slices == 5 and len(st.points) == 150
    for j in range(5):  # each slice holds its own 30 points, all at its height
        pts = st.points[st.slice_index == j]
        assert len(pts) == 30 and np.ptp(pts[:, 2]) == 0


def test_contour_csv_refuses_nan_slice_ids_and_non_planar_slices(tmp_path: Path) -> None:
    t = np.linspace(0, 2 * np.pi, 30, endpoint=False)
    rows = np.asarray([[10 * np.cos(a), 10 * np.sin(a), 5.0 * k, k] for k in range(4)
                       for a in t])
    bad = rows.copy()
    bad[40, 3] = np.nan
    with pytest.raises(ReaderError, match="slice of row 42 is 'nan'; expected a finite"):
        read_contour_csv(_write_csv(tmp_path / "nan.csv", bad))
    one = rows.copy()
    one[:, 3] = 7
    with pytest.raises(ReaderError, match=r"the 120 points of slice 7 do not lie in one plane: "
                                          r"they are up to 7\.5 mm off"):
        read_contour_csv(_write_csv(tmp_path / "one.csv", one))


# -- model.json and truth.json -------------------------------------------------------------
def _model() -> dict:
    from heartspline import fit_points

    v = np.random.default_rng(4).normal(size=(400, 3))
    return fit_points(20 * v / np.linalg.norm(v, axis=1, keepdims=True), model="cylindrical",
                      n_ctrl=(8, 6)).to_dict()


@pytest.mark.parametrize(("key", "value", "message"), [
    ("closed", ..., "lacks the field 'closed'"),
    ("periodic_u", "yes", "'periodic_u' is 'yes'; expected true or false"),
    ("degree", [3, True], "'degree' is \\[3, True\\]; expected two integers 1..5"),
    ("knots_u", [[0.0]], "'knots_u' has shape \\(1, 1\\); expected 1-D"),
    ("control_points", [[[0, 0, 0]], [[1]]], "'control_points' is"),
    ("info", [], "'info' is '\\[\\]'; expected an object"),
])
def test_model_from_dict_checks_every_field(key: str, value: object, message: str) -> None:
    d = _model()
    if value is ...:
        del d[key]
    else:
        d[key] = value
    with pytest.raises(InputError, match=message):
        model_from_dict(d)


def test_truth_values_that_cannot_be_used_are_left_out_with_a_warning(tmp_path: Path) -> None:
    (tmp_path / "truth.json").write_text(json.dumps({"surfaces": {
        "outer": {"volume_ml": 100.0, "lateral_area_cm2": "x"},
        "endo": {"volume_ml": 0}, "epi": {"volume_ml": float("inf")}}, "lv_mass_g": True}))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        truth = find_truth(tmp_path / "scan.nii.gz")
    assert truth is not None
    assert truth["surfaces"] == {"outer": {"volume_ml": 100.0}} and "lv_mass_g" not in truth
    texts = [str(w.message) for w in caught]
    assert len(texts) == 4 and all("truth.json" in t for t in texts)
    assert any("surface 'endo' has volume_ml 0" in t for t in texts)


# -- options -------------------------------------------------------------------------------
@pytest.mark.parametrize(("options", "message"), [
    (FitOptions(series="3"), "--series '3' selects a DICOM series, but .* is read as nifti"),
    (FitOptions(series="3", format="labelmap"), "is read as labelmap \\(not DICOM\\)"),
])
def test_options_a_reader_cannot_use_are_a_usage_error(tmp_path: Path, options: FitOptions,
                                                       message: str) -> None:
    p = write_nifti(Volume(np.zeros((4, 4, 4), np.float32), np.eye(4)), tmp_path / "v.nii.gz")
    with pytest.raises(UsageError, match=message):
        read_input(p, options)


def test_options_whose_arrays_exceed_the_budget_are_refused_before_work() -> None:
    assert check_options(FitOptions()) == []
    with memory_budget("4G"):
        problems = check_options(FitOptions(mesh_res=(4096, 4096), n_ctrl=(400, 400),
                                            n_angles=4096, n_slices=4096))
    assert len(problems) == 2 and problems[0].startswith(
        "mesh_res=(4096, 4096) asks for 16,777,216 mesh vertices")
    assert problems[1].startswith("n_angles x n_slices=(4096, 4096) asks for")
    with memory_budget("64M"):
        assert check_options(FitOptions(n_ctrl=(100, 100)))[0].startswith(
            "n_ctrl=(100, 100) asks for 10,000 control points")


def test_a_nearly_constant_image_is_refused_with_a_message() -> None:
    """skimage's Otsu raised 'Too many bins for data range' (a traceback in the CLI)."""
    from heartspline.imaging import Volume
    from heartspline.imaging.threshold import auto_thresholds

    data = np.full((8, 8, 8), 100.0, np.float32)
    data[0, 0, 0] = np.nextafter(np.float32(100), np.float32(200))
    with pytest.raises(InputError, match=r"nearly\) constant"):
        auto_thresholds(Volume(data, np.eye(4)))
