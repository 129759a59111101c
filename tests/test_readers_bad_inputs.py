"""A catalogue of bad inputs: each gives a clear error (or warning) and is left untouched."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from heartspline.errors import InputError, ReaderError
from heartspline.imaging.readers import read_bitmap, read_dicom, read_nifti, read_volume
from heartspline.imaging.readers.labelmap import parse_labels, read_labelmap
from heartspline.imaging.volume import Volume
from heartspline.imaging.writers import write_dicom_series, write_nifti
from heartspline.io import read
from heartspline.io.contours import read_contour_csv, read_guidepoints
from heartspline.io.pointcloud import read_pointcloud


def _digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def _dicom(folder: Path, n: int = 5, affine: np.ndarray | None = None) -> Path:
    rng = np.random.default_rng(2)
    data = rng.integers(-100, 100, (n, 6, 7)).astype(np.float32)
    return write_dicom_series(Volume(data, np.diag([1.0, 1.0, 3.0, 1.0]) if affine is None
                                     else affine), folder)


def _pngs(folder: Path, shapes: list[tuple[int, int]]) -> list[str]:
    folder.mkdir(parents=True, exist_ok=True)
    names = []
    for k, shape in enumerate(shapes):
        iio.imwrite(folder / f"s{k}.png", np.full(shape, 10 * k, dtype=np.uint8))
        names.append(f"s{k}.png")
    return names


def _index(folder: Path, rows: list[tuple[str, float]], pixel: str = "1.0") -> None:
    text = "file,z_mm,pixel_mm\n" + "".join(f"{f},{z},{pixel}\n" for f, z in rows)
    (folder / "index.csv").write_text(text)


# each case: builds its input under tmp_path, returns (callable, error type, match)
def _truncated_dicom_only(tmp: Path):
    src = _dicom(tmp / "src", n=1)
    (tmp / "in").mkdir()
    data = (src / "slice_0000.dcm").read_bytes()
    (tmp / "in" / "a.dcm").write_bytes(data[:100])
    return lambda: read_dicom(tmp / "in"), ReaderError, "no readable DICOM image found"


def _non_dicom_only(tmp: Path):
    (tmp / "in").mkdir()
    (tmp / "in" / "notes.txt").write_text("hello")
    return lambda: read_dicom(tmp / "in"), ReaderError, "no readable DICOM image found"


def _dicom_missing_slice(tmp: Path):
    _dicom(tmp / "in", n=6)
    (tmp / "in" / "slice_0003.dcm").unlink()
    return lambda: read_dicom(tmp / "in"), ReaderError, "not evenly spaced.*slice may be missing"


def _dicom_mixed_sizes(tmp: Path):
    _dicom(tmp / "in", n=3)
    other = write_dicom_series(Volume(np.zeros((1, 4, 4)), np.diag([1.0, 1.0, 3.0, 1.0])),
                               tmp / "other")
    import pydicom
    a = pydicom.dcmread(tmp / "in" / "slice_0000.dcm")
    b = pydicom.dcmread(other / "slice_0000.dcm")
    b.SeriesInstanceUID = a.SeriesInstanceUID
    b.ImagePositionPatient = [0, 0, 9.0]
    b.save_as(tmp / "in" / "slice_0003.dcm")
    shutil.rmtree(other)
    return lambda: read_dicom(tmp / "in"), ReaderError, "is 4x4 but .* is 6x7"


def _dicom_unknown_series(tmp: Path):
    _dicom(tmp / "in", n=2)
    return (lambda: read_dicom(tmp / "in", series="nope"), ReaderError,
            "series='nope' matches no series")


def _bitmap_missing_file(tmp: Path):
    names = _pngs(tmp / "in", [(4, 4)] * 3)
    _index(tmp / "in", [(names[0], 0), (names[1], 1), ("gone.png", 2)])
    return (lambda: read_bitmap(tmp / "in"), ReaderError,
            "1 file\\(s\\) named in index.csv do not exist: gone.png")


def _bitmap_mixed_sizes(tmp: Path):
    names = _pngs(tmp / "in", [(256, 256)] * 12 + [(240, 256)])
    _index(tmp / "in", [(n, k) for k, n in enumerate(names)])
    return (lambda: read_bitmap(tmp / "in"), ReaderError,
            "slice 12 \\(s12.png\\) is 256x240 but the others are 256x256")


def _bitmap_duplicate_z(tmp: Path):
    names = _pngs(tmp / "in", [(4, 4)] * 3)
    _index(tmp / "in", [(names[0], 0), (names[1], 2), (names[2], 2)])
    return lambda: read_bitmap(tmp / "in"), ReaderError, "slices 1 and 2 are at the same position"


def _bitmap_non_monotonic_z(tmp: Path):
    names = _pngs(tmp / "in", [(4, 4)] * 3)
    _index(tmp / "in", [(names[0], 0), (names[1], 2), (names[2], 1)])
    return lambda: read_bitmap(tmp / "in"), ReaderError, "positions are not monotonic"


def _bitmap_uneven_z(tmp: Path):
    names = _pngs(tmp / "in", [(4, 4)] * 4)
    _index(tmp / "in", [(names[0], 0), (names[1], 1), (names[2], 2), (names[3], 3.01)])
    return (lambda: read_bitmap(tmp / "in"), ReaderError,
            "not evenly spaced: the step is 1 mm for most slices but 1.01 mm")


def _bitmap_zero_spacing(tmp: Path):
    _pngs(tmp / "in", [(4, 4)] * 3)
    (tmp / "in" / "index.txt").write_text("s0.png\ns1.png\ns2.png\n")
    return (lambda: read_bitmap(tmp / "in", slice_spacing_mm=0.0, pixel_mm=1.0), ReaderError,
            "zero spacing")


def _bitmap_no_spacing(tmp: Path):
    _pngs(tmp / "in", [(4, 4)] * 3)
    (tmp / "in" / "index.txt").write_text("s0.png\ns1.png\ns2.png\n")
    return (lambda: read_bitmap(tmp / "in", pixel_mm=1.0), ReaderError,
            "gives no slice positions; pass slice_spacing_mm=")


def _bitmap_no_pixel_size(tmp: Path):
    names = _pngs(tmp / "in", [(4, 4)] * 2)
    (tmp / "in" / "index.csv").write_text(f"file,z_mm\n{names[0]},0\n{names[1]},1\n")
    return lambda: read_bitmap(tmp / "in"), ReaderError, "no pixel size; pass pixel_mm="


def _bitmap_wrong_columns(tmp: Path):
    names = _pngs(tmp / "in", [(4, 4)] * 2)
    (tmp / "in" / "index.csv").write_text(f"name,z\n{names[0]},0\n{names[1]},1\n")
    return (lambda: read_bitmap(tmp / "in"), ReaderError,
            "needs columns 'file' and 'z_mm'; found \\['name', 'z'\\]")


def _nifti_nan(tmp: Path):
    import nibabel as nib
    arr = np.zeros((4, 4, 3), dtype=np.float32)
    arr[1, 2, 0] = np.nan
    (tmp / "in").mkdir()
    nib.save(nib.Nifti1Image(arr, np.eye(4)), str(tmp / "in" / "v.nii"))
    return lambda: read_nifti(tmp / "in" / "v.nii"), ReaderError, "1 voxel\\(s\\) are NaN or inf"


def _nifti_garbage(tmp: Path):
    (tmp / "in").mkdir()
    (tmp / "in" / "v.nii").write_bytes(b"not a nifti" * 10)
    return lambda: read_nifti(tmp / "in" / "v.nii"), ReaderError, "not a readable NIfTI image"


def _labelmap_absent_label(tmp: Path):
    (tmp / "in").mkdir()
    data = np.zeros((3, 4, 4), dtype=np.int16)
    data[1, 1:3, 1:3] = 3
    write_nifti(Volume(data), tmp / "in" / "lab.nii.gz")
    return (lambda: read_labelmap(tmp / "in" / "lab.nii.gz", "endo=3,myo=2"), ReaderError,
            "label\\(s\\) \\{'myo': 2\\} do not occur in the data")


def _labelmap_non_integer(tmp: Path):
    (tmp / "in").mkdir()
    write_nifti(Volume(np.full((3, 4, 4), 0.5)), tmp / "in" / "img.nii.gz")
    return (lambda: read_labelmap(tmp / "in" / "img.nii.gz", "acdc"), ReaderError,
            "a label map needs integer values")


def _pointcloud_empty(tmp: Path):
    (tmp / "in").mkdir()
    (tmp / "in" / "p.xyz").write_text("# nothing\n")
    return lambda: read_pointcloud(tmp / "in" / "p.xyz"), ReaderError, "the point cloud is empty"


def _pointcloud_nan(tmp: Path):
    (tmp / "in").mkdir()
    (tmp / "in" / "p.csv").write_text("x,y,z\n1,2,3\n4,nan,6\n")
    return (lambda: read_pointcloud(tmp / "in" / "p.csv"), ReaderError,
            "1 point\\(s\\) contain NaN or inf \\(first at row 1\\)")


def _pointcloud_wrong_columns(tmp: Path):
    (tmp / "in").mkdir()
    (tmp / "in" / "p.csv").write_text("a,b,c\n1,2,3\n")
    return (lambda: read_pointcloud(tmp / "in" / "p.csv"), ReaderError,
            "has no x, y, z columns")


def _pointcloud_wrong_shape(tmp: Path):
    (tmp / "in").mkdir()
    np.save(tmp / "in" / "p.npy", np.zeros((5, 2)))
    return (lambda: read_pointcloud(tmp / "in" / "p.npy"), ReaderError,
            "must have shape \\(N, 3\\); got \\(5, 2\\)")


def _contour_csv_wrong_columns(tmp: Path):
    (tmp / "in").mkdir()
    (tmp / "in" / "c.csv").write_text("u,v,slice\n1,2,0\n")
    return (lambda: read_contour_csv(tmp / "in" / "c.csv"), ReaderError,
            "needs columns x, y, z \\(mm\\); found \\['u', 'v', 'slice'\\]")


def _contour_csv_two_labels(tmp: Path):
    (tmp / "in").mkdir()
    (tmp / "in" / "c.csv").write_text("x,y,z,label\n1,2,0,endo\n1,2,0,epi\n")
    return (lambda: read_contour_csv(tmp / "in" / "c.csv"), ReaderError,
            "several labels \\['endo', 'epi'\\]; pass label=")


def _guidepoints_bad_header(tmp: Path):
    (tmp / "in").mkdir()
    (tmp / "in" / "GPFile_000.txt").write_text("a\tb\n1\t2\n")
    return (lambda: read_guidepoints(tmp / "in" / "GPFile_000.txt"), ReaderError,
            "expected a biv-me guide-point file")


def _unknown_content(tmp: Path):
    (tmp / "in").mkdir()
    (tmp / "in" / "thing.bin").write_bytes(b"\x00\x01\x02")
    return (lambda: read(tmp / "in" / "thing.bin"), ReaderError,
            "cannot tell what this input is; tried sunnybrook, guidepoints, guidepoint_cine, "
            "dicom")


CASES = [_truncated_dicom_only, _non_dicom_only, _dicom_missing_slice, _dicom_mixed_sizes,
         _dicom_unknown_series, _bitmap_missing_file, _bitmap_mixed_sizes, _bitmap_duplicate_z,
         _bitmap_non_monotonic_z, _bitmap_uneven_z, _bitmap_zero_spacing, _bitmap_no_spacing,
         _bitmap_no_pixel_size, _bitmap_wrong_columns, _nifti_nan, _nifti_garbage,
         _labelmap_absent_label, _labelmap_non_integer, _pointcloud_empty, _pointcloud_nan,
         _pointcloud_wrong_columns, _pointcloud_wrong_shape, _contour_csv_wrong_columns,
         _contour_csv_two_labels, _guidepoints_bad_header, _unknown_content]


@pytest.mark.parametrize("case", CASES, ids=[c.__name__.lstrip("_") for c in CASES])
def test_bad_input_gives_its_message_and_is_left_untouched(tmp_path, case):
    fn, err, match = case(tmp_path)
    root = tmp_path / "in"
    before = _digest(root)
    with pytest.raises(err, match=match):
        fn()
    assert _digest(root) == before


def test_truncated_and_foreign_files_are_skipped_with_a_warning(tmp_path):
    folder = _dicom(tmp_path / "in", n=4)
    full = (folder / "slice_0000.dcm").read_bytes()
    (folder / "zz_header_only.dcm").write_bytes(full[:100])
    (folder / "readme.txt").write_text("not an image")
    before = _digest(folder)
    with pytest.warns(UserWarning, match="skipped 2 file\\(s\\) that are not readable DICOM"):
        vol = read_dicom(folder)
    assert vol.shape == (4, 6, 7)
    assert _digest(folder) == before


def test_dicom_with_cut_pixel_data_is_skipped_then_the_gap_is_reported(tmp_path):
    folder = _dicom(tmp_path / "in", n=5)
    path = folder / "slice_0002.dcm"
    path.write_bytes(path.read_bytes()[:-40])
    with pytest.warns(UserWarning, match="pixel data cannot be read: slice_0002.dcm"), \
            pytest.raises(ReaderError, match="slice may be missing"):
        read_dicom(folder)
    last = folder / "slice_0004.dcm"
    last.unlink()
    path.unlink()
    (folder / "slice_0003.dcm").unlink()                 # 0, 1 left: still a valid stack
    assert read_dicom(folder).shape == (2, 6, 7)


def test_several_series_read_the_largest_with_a_warning_or_the_one_asked(tmp_path):
    _dicom(tmp_path / "in" / "a", n=4)
    write_dicom_series(Volume(np.ones((2, 6, 7)), np.diag([1.0, 1.0, 5.0, 1.0])),
                       tmp_path / "in" / "b", series_description="small")
    with pytest.warns(UserWarning, match="2 series found; reading the largest"):
        assert read_dicom(tmp_path / "in").shape == (4, 6, 7)
    assert read_dicom(tmp_path / "in", series="SMALL").shape == (2, 6, 7)
    assert read_dicom(tmp_path / "in", series="heartspline").shape == (4, 6, 7)
    with pytest.raises(ReaderError, match="stack_series=True needs at least two series of one"):
        read_dicom(tmp_path / "in", stack_series=True)


def _one_slice_series(folder: Path, number: int, position: float, *, long_axis: bool = False,
                      phases: int = 3, description: str = "sax") -> Path:
    """A single-position cine series (1 slice x ``phases``) at ``position`` mm along z."""
    import pydicom

    affine = np.diag([1.0, 1.0, 8.0, 1.0])
    if long_axis:  # columns along z: a plane through the short-axis normal
        affine[:3, :3] = [[1.0, 0.0, 0.0], [0.0, 0.0, 8.0], [0.0, 1.0, 0.0]]
    affine[2, 3] = position
    data = np.full((phases, 1, 6, 7), float(number % 97), dtype=np.float32)
    out = write_dicom_series(Volume(data, affine, None, 40.0 * np.arange(phases)), folder,
                             modality="MR", series_description=description)
    for f in out.glob("*.dcm"):
        ds = pydicom.dcmread(f)
        ds.SeriesNumber = number
        ds.save_as(f)
    return out


def test_a_whole_mr_study_reads_its_short_axis_stack_and_says_what_it_left_out(tmp_path):
    root = tmp_path / "study"
    for k in range(4):                                 # one series per short-axis slice
        _one_slice_series(root / f"sax_{k}", 10 + k, 8.0 * k)
    _one_slice_series(root / "la_4ch", 5, 0.0, long_axis=True, description="4ch")
    _one_slice_series(root / "la_2ch", 6, 8.0, long_axis=True, description="2ch")
    before = _digest(root)
    with pytest.warns(UserWarning, match="6 series found; reading the cine stack, 4 "
                      "single-position series 10, 11, 12, 13 'sax' \\(4 positions x 3 images"
                      ".*left out: series 5 '4ch' \\(3 images at 1 position\\(s\\)\\); "
                      "series 6 '2ch'"):
        vol = read_dicom(root)
    assert vol.data.shape == (3, 4, 6, 7)
    assert vol.meta["series_numbers"] == [10, 11, 12, 13]
    np.testing.assert_allclose(vol.data[0, :, 0, 0], [10, 11, 12, 13])   # ordered along z
    assert vol.spacing[0] == pytest.approx(8.0)
    assert _digest(root) == before
    # asked for, a long-axis series alone; never a stack when stack_series=False
    assert read_dicom(root, series="4ch").data.shape == (3, 1, 6, 7)
    with pytest.warns(UserWarning, match="reading the largest stack, series 5 '4ch'"):
        assert read_dicom(root, stack_series=False).data.shape == (3, 1, 6, 7)


def test_a_repeated_slice_keeps_the_later_series_with_a_warning(tmp_path):
    root = tmp_path / "study"
    for k in range(3):
        _one_slice_series(root / f"sax_{k}", 10 + k, 8.0 * k)
    _one_slice_series(root / "sax_1_repeat", 20, 8.5)  # the middle slice again, replanned
    with pytest.warns(UserWarning) as said:
        vol = read_dicom(root)
    text = [str(w.message) for w in said]
    assert any("series 11 lie at the slice position of a later series of the stack (within "
               "a quarter of the slice thickness) and are left out" in t for t in text)
    assert any("lie off an even grid by up to 0.50 mm (slice 1); they are placed on the "
               "grid" in t for t in text)                 # 8.5 against the 0 .. 16 grid
    np.testing.assert_allclose(vol.data[0, :, 0, 0], [10, 20, 12])
    assert vol.meta["series_numbers"] == [10, 12, 20]


def test_a_parallel_slice_with_another_phase_count_is_named_as_missing(tmp_path):
    root = tmp_path / "study"
    for k in range(4):
        _one_slice_series(root / f"sax_{k}", 10 + k, 8.0 * k)
        _one_slice_series(root / f"lge_{k}", 30 + k, 8.0 * k + 1.0, phases=1)  # one phase
    _one_slice_series(root / "sax_4", 14, 32.0, phases=6)   # the apex, acquired at 6 phases
    _one_slice_series(root / "la", 5, 0.0, long_axis=True)
    with pytest.warns(UserWarning) as said:
        assert read_dicom(root).data.shape == (3, 4, 6, 7)
    (text,) = [str(w.message) for w in said]
    assert ("Series 14 lie in the stack's planes, within its extent and not at one of its "
            "slices, but hold another number of images than its 3: the volumes leave them "
            "out") in text                             # not the LGE slices, not the 4-chamber


def test_the_short_axis_cine_beats_a_single_phase_stack_of_more_slices(tmp_path):
    """An axial HASTE localiser (30 slices, one phase) beside a 6-slice cine."""
    for k in range(6):
        _one_slice_series(tmp_path / "study" / f"sax_{k}", 10 + k, 8.0 * k)
    write_dicom_series(Volume(np.ones((30, 6, 7), np.float32), np.diag([1.0, 1.0, 5.0, 1.0])),
                       tmp_path / "study" / "haste", modality="MR",
                       series_description="haste ax")
    with pytest.warns(UserWarning, match="reading the cine stack, 6 single-position series"):
        assert read_dicom(tmp_path / "study").data.shape == (3, 6, 6, 7)


def test_a_three_plane_localiser_is_no_cine(tmp_path):
    """Nine localiser images (3 axial, 3 coronal, 3 sagittal) in one series beside LGE."""
    import pydicom

    loc = write_dicom_series(Volume(np.ones((9, 6, 7), np.float32),
                                    np.diag([1.0, 1.0, 5.0, 1.0])), tmp_path / "study" / "loc",
                             modality="MR", series_description="localiser")
    planes = ([1, 0, 0, 0, 1, 0], [1, 0, 0, 0, 0, 1], [0, 1, 0, 0, 0, 1])
    for k, f in enumerate(sorted(loc.glob("*.dcm"))):
        ds = pydicom.dcmread(f)
        ds.ImageOrientationPatient = planes[k // 3]
        ds.ImagePositionPatient = [0.0, 0.0, 5.0 * (k % 3)]
        ds.save_as(f)
    write_dicom_series(Volume(np.ones((12, 6, 7), np.float32), np.diag([1.0, 1.0, 8.0, 1.0])),
                       tmp_path / "study" / "lge", modality="MR", series_description="lge")
    with pytest.warns(UserWarning, match="reading the largest stack, series 1 'lge'"):
        assert read_dicom(tmp_path / "study").data.shape == (12, 6, 7)


def test_a_repeat_replanned_by_a_sixth_of_the_thickness_is_placed_on_the_grid(tmp_path):
    root = tmp_path / "study"
    for k in range(4):
        _one_slice_series(root / f"sax_{k}", 10 + k, 8.0 * k)
    _one_slice_series(root / "sax_2_repeat", 20, 17.5)     # 1.5 mm off; 8 mm thick
    with pytest.warns(UserWarning, match="off an even grid by up to 1.50 mm"):
        vol = read_dicom(root)
    np.testing.assert_allclose(vol.data[0, :, 0, 0], [10, 11, 20, 13])
    assert vol.spacing[0] == pytest.approx(8.0)


def test_a_multi_slice_stack_beats_single_long_axis_series(tmp_path):
    affine = np.diag([1.0, 1.0, 8.0, 1.0])
    write_dicom_series(Volume(np.ones((3, 5, 6, 7), np.float32), affine, None,
                              40.0 * np.arange(3)), tmp_path / "study" / "sax", modality="MR")
    _one_slice_series(tmp_path / "study" / "la", 5, 0.0, long_axis=True, phases=30)
    with pytest.warns(UserWarning, match="2 series found; reading the cine stack, "
                      "series 1 'heartspline': 15 images"):
        assert read_dicom(tmp_path / "study").data.shape == (3, 5, 6, 7)


def test_label_mapping_errors():
    with pytest.raises(InputError, match="'endo' is not name=value"):
        parse_labels("endo,myo=2")
    with pytest.raises(InputError, match="label 'myo' has value 'two'; expected an integer"):
        parse_labels("myo=two")
    with pytest.raises(InputError, match="gives one value to two structures"):
        parse_labels({"endo": 1, "myo": 1})


def test_read_volume_unknown_format_name(tmp_path):
    with pytest.raises(ReaderError, match="unknown volume format 'tiff'"):
        read_volume(tmp_path, format="tiff")
    with pytest.raises(ReaderError, match="unknown format 'tiff'; expected one of sunnybrook"):
        read(tmp_path, format="tiff")


def test_a_folder_of_several_inputs_names_them(tmp_path: Path) -> None:
    """A folder of NIfTI files (image beside its masks) is no one input: say which are there."""
    folder = tmp_path / "case"
    folder.mkdir()
    write_nifti(Volume(np.random.default_rng(0).normal(size=(4, 8, 8)).astype(np.float32)),
                folder / "ct.nii.gz")
    labels = np.zeros((4, 8, 8), np.int16)
    labels[1:3, 2:6, 2:6] = 1
    write_nifti(Volume(labels), folder / "heart_mask.nii.gz")
    before = _digest(folder)
    with pytest.raises(ReaderError, match=r"holds 2 input\(s\) read one at a time: "
                                          r"ct\.nii\.gz \(nifti\), heart_mask\.nii\.gz"):
        read(folder)
    assert _digest(folder) == before


def test_sunnybrook_contours_without_their_images_say_what_is_missing(tmp_path: Path) -> None:
    folder = tmp_path / "contours"
    folder.mkdir()
    (folder / "IM-0001-0048-icontour-manual.txt").write_text("120.5 130.0\n121.0 131.5\n"
                                                             "119.0 132.0\n")
    with pytest.raises(ReaderError, match=r"1 Sunnybrook contour file\(s\) but no DICOM image"
                                          r".*images/ and contours/"):
        read(folder)


def test_an_error_after_the_reader_warned_carries_the_warning(tmp_path):
    """ef on a folder of long-axis cines: the series chosen is part of why it fails."""
    from heartspline.errors import HeartsplineError
    from heartspline.study.options import FitOptions
    from heartspline.study.run import read_study

    root = tmp_path / "study"
    _one_slice_series(root / "la_4ch", 5, 0.0, long_axis=True, description="4ch")
    _one_slice_series(root / "la_2ch", 6, 8.0, long_axis=True, description="2ch")
    with pytest.raises(HeartsplineError, match=r"\(while reading: .*2 series found; reading "
                       r"the largest stack, series 5 '4ch'"):
        read_study(root, FitOptions(), lambda _: None)


def test_a_folder_copied_into_itself_reads_each_image_once(tmp_path):
    """A backup copy inside the series' folder made a 20-phase cine read as 40 phases."""
    import pydicom

    vol = Volume(np.random.default_rng(3).uniform(0, 500, (3, 4, 6, 7)).astype(np.float32),
                 np.diag([1.0, 1.0, 8.0, 1.0]), None, 40.0 * np.arange(3))
    folder = write_dicom_series(vol, tmp_path / "cine", modality="MR")
    shutil.copytree(folder, tmp_path / "backup")
    shutil.move(tmp_path / "backup", folder / "backup")
    with pytest.warns(UserWarning, match="12 image\\(s\\) are copies of others \\(the same "
                      "SOPInstanceUID\\) and are read once: backup/"):
        assert read_dicom(folder).data.shape == (3, 4, 6, 7)
    for f in sorted(folder.glob("*.dcm")):                 # one UID for every file:
        ds = pydicom.dcmread(f)                            # positions and times still differ
        ds.SOPInstanceUID = "1.2.3"
        ds.save_as(f)
    shutil.rmtree(folder / "backup")
    assert read_dicom(folder).data.shape == (3, 4, 6, 7)
