"""Write -> read round trips for NIfTI, DICOM series and bitmap stacks."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from heartspline.errors import InputError, OutputError
from heartspline.imaging.readers import read_bitmap, read_dicom, read_nifti, read_volume
from heartspline.imaging.volume import Volume
from heartspline.imaging.writers import write_bitmap_stack, write_dicom_series, write_nifti


def _rotation(ax: float, ay: float, az: float) -> np.ndarray:
    cx, sx, cy, sy, cz, sz = np.cos(ax), np.sin(ax), np.cos(ay), np.sin(ay), np.cos(az), np.sin(az)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _oblique_affine() -> np.ndarray:
    aff = np.eye(4)
    aff[:3, :3] = _rotation(0.35, -0.6, 0.9) @ np.diag([0.7, 0.8, 2.5])
    aff[:3, 3] = [10.0, -20.0, 30.0]
    return aff


AXIS = np.diag([0.7, 0.8, 2.5, 1.0]) + np.array([[0, 0, 0, -40.0], [0, 0, 0, 12.0],
                                                   [0, 0, 0, 100.0], [0, 0, 0, 0]])


@pytest.fixture
def hu() -> np.ndarray:
    rng = np.random.default_rng(7)
    return rng.normal(0.0, 300.0, (5, 12, 10)).astype(np.float32)


@pytest.mark.parametrize("name", ["v.nii", "v.nii.gz"])
@pytest.mark.parametrize("affine", [AXIS, _oblique_affine()], ids=["axis", "oblique"])
def test_nifti_round_trip_keeps_data_and_affine(tmp_path, hu, name, affine):
    out = write_nifti(Volume(hu, affine), tmp_path / name)
    back = read_nifti(out)
    np.testing.assert_array_equal(back.data, hu)
    np.testing.assert_allclose(back.affine, affine, atol=1e-5)  # header stores float32
    assert [p.name for p in tmp_path.iterdir()] == [name]       # no temporary left


def test_nifti_4d_round_trip_keeps_phase_order_and_times(tmp_path):
    rng = np.random.default_rng(1)
    data = rng.integers(-1000, 1000, (3, 4, 6, 5)).astype(np.int16)
    vol = Volume(data, AXIS, trigger_times_ms=[0.0, 40.0, 80.0])
    back = read_nifti(write_nifti(vol, tmp_path / "cine.nii.gz"))
    assert back.data.dtype == np.int16
    np.testing.assert_array_equal(back.data, data)
    np.testing.assert_allclose(back.trigger_times_ms, [0.0, 40.0, 80.0])


def test_nifti_4d_written_without_trigger_times_reads_back_without(tmp_path):
    vol = Volume(np.zeros((3, 2, 4, 4), np.int16), AXIS)  # phases without trigger times
    assert read_nifti(write_nifti(vol, tmp_path / "none.nii.gz")).trigger_times_ms is None


@pytest.mark.parametrize("unit", ["msec", "unknown"])
def test_nifti_4d_without_a_time_step_reports_no_times(tmp_path, unit):
    """No time is made up: a step of 0 (not recorded) or of an unknown unit gives none."""
    import nibabel as nib

    img = nib.Nifti1Image(np.zeros((4, 4, 2, 3), np.int16), np.eye(4))
    img.header.set_xyzt_units("mm", unit)
    img.header["pixdim"][4] = 0.0 if unit == "msec" else 40.0
    nib.save(img, tmp_path / "step.nii.gz")
    assert read_nifti(tmp_path / "step.nii.gz").trigger_times_ms is None


def _sheared_lps_affine() -> np.ndarray:
    aff = np.eye(4)
    shear = np.array([[1.0, 0.05, 0.0], [0.0, 1.0, 0.0], [0.02, 0.0, 1.0]])
    aff[:3, :3] = shear @ _rotation(-0.2, 0.4, 1.3) @ np.diag([0.6, 0.9, -1.7])
    aff[:3, 3] = [1.0, 2.0, 3.0]
    return aff


_AFFINES = {"axis": AXIS, "flipped": np.diag([-0.7, -0.8, 2.5, 1.0]),
            "negative z": np.diag([0.7, 0.8, -2.5, 1.0]), "oblique": _oblique_affine(),
            "sheared, det < 0": _sheared_lps_affine()}


@pytest.mark.parametrize("name", ["v.nii", "v.nii.gz"])
@pytest.mark.parametrize("affine", list(_AFFINES.values()), ids=list(_AFFINES))
@pytest.mark.parametrize("dtype", ["u1", "i1", "i2", "u2", "i4", "u4", "f4", "f8", "bool"])
@pytest.mark.parametrize("four_d", [False, True], ids=["3d", "4d"])
@pytest.mark.parametrize("frame", [None, "LPS"])
def test_nifti_writer_gives_nibabels_bytes(tmp_path, name, affine, dtype, four_d, frame):
    """The nibabel-free writer: the very bytes nibabel writes, gzip included, and read back
    by nibabel field for field (header, qform / sform and their codes, data)."""
    nib = pytest.importorskip("nibabel")
    from heartspline.imaging.writers import _world_affine, _write_nifti_nibabel

    rng = np.random.default_rng(3)
    data = (rng.random((3, 4, 5, 6) if four_d else (4, 5, 6)) * 100).astype(dtype)
    times = [0.0, 40.0, 85.0] if four_d else None
    vol = Volume(data, affine, trigger_times_ms=times,
                 meta={} if frame is None else {"world_frame": frame})
    ours = write_nifti(vol, tmp_path / name)
    stored = data.astype(np.uint8) if dtype == "bool" else (
        data.astype(np.float32) if dtype == "f8" else data)
    ref = tmp_path / f"ref_{name}"
    _write_nifti_nibabel(stored, _world_affine(vol, "RAS"), 42.5 if four_d else 0.0, ref)
    assert ours.read_bytes() == ref.read_bytes()
    a, b = nib.load(str(ours)), nib.load(str(ref))
    for key in a.header:
        np.testing.assert_array_equal(a.header[key], b.header[key], err_msg=key)
    assert a.header.get_qform(coded=True)[1] == a.header.get_sform(coded=True)[1] == 1
    np.testing.assert_array_equal(a.affine, b.affine)
    np.testing.assert_array_equal(np.asanyarray(a.dataobj), np.asanyarray(b.dataobj))
    np.testing.assert_array_equal(np.asanyarray(a.dataobj), stored.transpose(
        tuple(range(stored.ndim))[::-1]))


def test_nifti_index_order_matches_nibabel_xyz(tmp_path, hu):
    import nibabel as nib

    write_nifti(Volume(hu, AXIS), tmp_path / "v.nii")
    arr = np.asanyarray(nib.load(str(tmp_path / "v.nii")).dataobj)
    assert arr.shape == (10, 12, 5)
    assert arr[3, 7, 2] == hu[2, 7, 3]


@pytest.mark.parametrize("affine", [AXIS, _oblique_affine()], ids=["axis", "oblique"])
def test_dicom_round_trip_within_int16_quantisation(tmp_path, hu, affine):
    write_dicom_series(Volume(hu, affine), tmp_path / "ct", series_description="rt")
    back = read_dicom(tmp_path / "ct")
    slope = (float(hu.max()) - float(hu.min())) / 65534.0
    assert np.max(np.abs(back.data - hu)) <= slope / 2 * (1 + 1e-6) + 1e-4
    np.testing.assert_allclose(back.affine, affine, atol=1e-9)
    assert back.meta["series_description"] == "rt"


def test_dicom_integer_hu_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(3)
    data = rng.integers(-1024, 3000, (4, 8, 9)).astype(np.float32)
    write_dicom_series(Volume(data, AXIS), tmp_path / "ct", rescale=False)
    np.testing.assert_array_equal(read_dicom(tmp_path / "ct").data, data)


def test_dicom_headers_hold_the_geometry(tmp_path, hu):
    import pydicom

    aff = _oblique_affine()
    write_dicom_series(Volume(hu, aff), tmp_path / "ct")
    ds = pydicom.dcmread(tmp_path / "ct" / "slice_0003.dcm")
    np.testing.assert_allclose([float(v) for v in ds.ImagePositionPatient],
                               aff[:3, :3] @ [0, 0, 3] + aff[:3, 3], atol=1e-9)
    np.testing.assert_allclose([float(v) for v in ds.PixelSpacing], [0.8, 0.7])
    assert float(ds.SliceThickness) == pytest.approx(2.5)
    assert ds.Modality == "CT" and ds.pixel_array.dtype == np.int16
    assert pydicom.uid.UID(ds.SeriesInstanceUID).is_valid
    assert float(ds.RescaleSlope) > 0


def test_dicom_4d_cine_round_trip_orders_phases_by_trigger_time(tmp_path):
    rng = np.random.default_rng(5)
    data = rng.integers(0, 2000, (4, 3, 6, 7)).astype(np.float32)
    vol = Volume(data, _oblique_affine(), trigger_times_ms=[10.0, 50.0, 90.0, 130.0])
    write_dicom_series(vol, tmp_path / "mr", modality="MR")
    back = read_dicom(tmp_path / "mr")
    np.testing.assert_array_equal(back.data, data)
    np.testing.assert_allclose(back.trigger_times_ms, [10.0, 50.0, 90.0, 130.0])
    np.testing.assert_allclose(back.affine, vol.affine, atol=1e-9)


@pytest.mark.parametrize("affine", [AXIS, _oblique_affine()], ids=["axis", "oblique"])
def test_bitmap_stack_round_trip_within_png_quantisation(tmp_path, hu, affine):
    lo, hi = -2000.0, 2000.0
    write_bitmap_stack(Volume(hu, affine), tmp_path / "png", window=(lo, hi))
    back = read_bitmap(tmp_path / "png")
    assert np.max(np.abs(back.data - hu)) <= (hi - lo) / 65535 / 2 + 1e-3
    np.testing.assert_allclose(back.affine, affine, atol=1e-12)
    geo = json.loads((tmp_path / "png" / "geometry.json").read_text())
    assert geo["window_hu"] == [lo, hi] and geo["bits"] == 16


def test_bitmap_index_gives_world_z_for_an_axis_aligned_volume(tmp_path, hu):
    write_bitmap_stack(Volume(hu, AXIS), tmp_path / "png")
    lines = (tmp_path / "png" / "index.csv").read_text().splitlines()
    assert lines[0] == "file,z_mm,pixel_mm" or lines[0].startswith("file,z_mm")
    z = [float(ln.split(",")[1]) for ln in lines[1:]]
    np.testing.assert_allclose(z, 100.0 + 2.5 * np.arange(5))
    (tmp_path / "png" / "geometry.json").unlink()     # index alone, pixel size from pixel_mm
    back = read_bitmap(tmp_path / "png", pixel_mm=(0.8, 0.7))
    np.testing.assert_allclose(back.affine[2, 2:], [2.5, 100.0])


def test_writers_refuse_a_non_empty_folder_and_leave_it_alone(tmp_path, hu):
    target = tmp_path / "busy"
    target.mkdir()
    (target / "keep.txt").write_text("mine")
    with pytest.raises(OutputError, match="exists and is not an empty folder"):
        write_dicom_series(Volume(hu, AXIS), target)
    with pytest.raises(OutputError, match="exists and is not an empty folder"):
        write_bitmap_stack(Volume(hu, AXIS), target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy"]
    assert [p.name for p in target.iterdir()] == ["keep.txt"]


def test_dicom_writer_turns_a_nifti_volume_into_lps(tmp_path, hu):
    ras = Volume(hu, AXIS, meta={"world_frame": "RAS"})
    write_dicom_series(ras, tmp_path / "ct")
    back = read_dicom(tmp_path / "ct")
    np.testing.assert_allclose(back.affine, np.diag([-1, -1, 1, 1]) @ AXIS, atol=1e-9)
    again = read_nifti(write_nifti(back, tmp_path / "v.nii"))
    np.testing.assert_allclose(again.affine, AXIS, atol=1e-5)


def test_writer_argument_errors(tmp_path, hu):
    with pytest.raises(InputError, match=r"must end in \.nii or \.nii\.gz"):
        write_nifti(Volume(hu, AXIS), tmp_path / "v.img")
    with pytest.raises(InputError, match="not all int16 integers"):
        write_dicom_series(Volume(hu, AXIS), tmp_path / "a", rescale=False)
    sheared = AXIS.copy()
    sheared[0, 1] = 0.3
    with pytest.raises(InputError, match="not orthogonal"):
        write_dicom_series(Volume(hu, sheared), tmp_path / "b")
    with pytest.raises(InputError, match="one 3-D volume"):
        write_bitmap_stack(Volume(hu[None], AXIS), tmp_path / "c")
    assert sorted(p.name for p in tmp_path.iterdir()) == []


def test_read_volume_sniffs_each_written_format(tmp_path, hu):
    vol = Volume(hu, AXIS)
    paths = {"nifti": write_nifti(vol, tmp_path / "v.nii.gz"),
             "dicom": write_dicom_series(vol, tmp_path / "dcm"),
             "bitmap": write_bitmap_stack(vol, tmp_path / "png", window=(-2000, 2000))}
    for reader, path in paths.items():
        back = read_volume(Path(path))
        assert back.meta["reader"] == reader
        assert back.shape == (5, 12, 10)
