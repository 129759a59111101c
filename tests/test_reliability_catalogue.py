"""A catalogue of bad inputs and faults, run through the ``heartspline`` command.

One row per case: a builder that makes the input (from a small artificial-heart phantom,
mutated, or by hand) and returns the command line, the expected exit code and a
fragment the one-line message must contain. For every case the test also checks that
no data was lost or damaged:

- every input file is byte-identical afterwards (sha256 before and after);
- no temporary file is left in the output folder, and every file under a final name
  parses (JSON, STL, VTP, HTML, PNG, SVG, NIfTI, DICOM).

Faults the file system would give (read-only folder, full disk) are simulated by
monkeypatching the calls that write, since tests run as root; a killed process is a
real ``SIGKILL`` of a subprocess in the middle of writing its outputs.
"""

from __future__ import annotations

import builtins
import contextlib
import errno
import gzip
import hashlib
import json
import os
import shutil
import signal
import socket
import struct
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import imageio.v3 as iio
import numpy as np
import pytest

from heartspline.cli import main
from heartspline.imaging.volume import Volume
from heartspline.imaging.writers import write_nifti

FAST = ["--no-figures", "-q", "--n-angles", "24", "--n-ctrl", "12,8", "--mesh-res", "32,16"]
TEMP_MARKERS = (".tmp", ".probe.")


# -- the phantom every case starts from ----------------------------------------------------
@dataclass(frozen=True)
class Base:
    """The written phantom: image.nii.gz, dicom/, bitmaps/, truth.json."""

    root: Path
    volume_ml: float


@pytest.fixture(scope="module")
def base(tmp_path_factory: pytest.TempPathFactory) -> Base:
    from heartspline.phantom import artificial_heart, write_phantom

    root = tmp_path_factory.mktemp("phantom") / "heart"
    ph = artificial_heart(1, spacing=(3.0, 3.0, 3.0), supersample=1)
    write_phantom(ph, root, formats=("nifti", "dicom", "bitmap"))
    return Base(root, float(ph.truth["surfaces"]["outer"]["volume_ml"]))


def _copy(base: Base, name: str, tmp: Path, to: str | None = None) -> Path:
    src = base.root / name
    dst = tmp / "in" / (to or name)
    dst.parent.mkdir(parents=True, exist_ok=True)
    if src.is_dir():
        shutil.copytree(src, dst)
    else:
        shutil.copy2(src, dst)
    return dst


def fit(tmp: Path, path: Path, *extra: str) -> list[str]:
    """Return the fast ``fit`` command line on ``path`` into ``tmp/out``."""
    return ["fit", str(path), "--out", str(tmp / "out"), *FAST, *extra]


def _nifti(tmp: Path, data: np.ndarray, name: str = "img.nii.gz",
           affine: np.ndarray | None = None) -> Path:
    path = tmp / "in" / name
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_nifti(Volume(data, np.diag([2.0, 2.0, 2.0, 1.0]) if affine is None else affine),
                       path)


def _grid(shape: tuple[int, int, int] = (30, 32, 32)) -> tuple[np.ndarray, ...]:
    return tuple(np.mgrid[: shape[0], : shape[1], : shape[2]].astype(float))


def _ball() -> np.ndarray:
    z, y, x = _grid()
    inside = (z - 15) ** 2 / 144 + (y - 16) ** 2 / 100 + (x - 16) ** 2 / 100 < 1
    return np.where(inside, 100.0, -1000.0).astype(np.float32)


def _dicom(tmp: Path, base: Base) -> Path:
    return _copy(base, "dicom", tmp)


def _edit_dicom(path: Path, **tags: Any) -> None:
    import pydicom

    ds = pydicom.dcmread(path)
    for k, v in tags.items():
        setattr(ds, k, v)
    ds.save_as(path)


def _slices(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.suffix == ".dcm")


# -- DICOM ---------------------------------------------------------------------------------
def dicom_truncated_only(tmp: Path, base: Base) -> list[str]:
    d = tmp / "in" / "dcm"
    d.mkdir(parents=True)
    (d / "a.dcm").write_bytes(_slices(base.root / "dicom")[0].read_bytes()[:400])
    return fit(tmp, d)


def dicom_not_dicom(tmp: Path, base: Base) -> list[str]:
    d = tmp / "in" / "dcm"
    d.mkdir(parents=True)
    (d / "notes.txt").write_text("not an image\n")
    (d / "scan.dcm").write_bytes(b"\x00" * 64)
    return fit(tmp, d, "--format", "dicom")


def dicom_mixed_sizes(tmp: Path, base: Base) -> list[str]:
    import pydicom

    d = _dicom(tmp, base)
    f = _slices(d)[5]
    ds = pydicom.dcmread(f)
    small = ds.pixel_array[:16, :16].copy()
    ds.Rows, ds.Columns = small.shape
    ds.PixelData = small.tobytes()
    ds.save_as(f)
    return fit(tmp, d)


def dicom_two_series(tmp: Path, base: Base) -> list[str]:
    d = _dicom(tmp, base)
    for k, f in enumerate(_slices(d)[:4]):
        other = d / f"other_{k}.dcm"
        shutil.copy2(f, other)
        _edit_dicom(other, SeriesInstanceUID="1.2.826.0.1.3680043.8.498.1", SeriesNumber=99,
                    SOPInstanceUID=f"1.2.826.0.1.3680043.8.498.2.{k}")
    return fit(tmp, d)


def dicom_missing_slice(tmp: Path, base: Base) -> list[str]:
    d = _dicom(tmp, base)
    _slices(d)[17].unlink()
    return fit(tmp, d)


def dicom_duplicate_slice(tmp: Path, base: Base) -> list[str]:
    """A second image at one position: another instance (its own SOPInstanceUID)."""
    d = _dicom(tmp, base)
    f = _slices(d)[10]
    other = d / "copy_of_slice.dcm"
    shutil.copy2(f, other)
    _edit_dicom(other, SOPInstanceUID="1.2.826.0.1.3680043.8.498.77")
    return fit(tmp, d)


def dicom_copied_file(tmp: Path, base: Base) -> list[str]:
    """The same file twice (a folder copied into itself): read once, with a warning."""
    d = _dicom(tmp, base)
    shutil.copy2(_slices(d)[10], d / "copy_of_slice.dcm")
    return fit(tmp, d)


def dicom_pixel_spacing(tmp: Path, base: Base) -> list[str]:
    d = _dicom(tmp, base)
    _edit_dicom(_slices(d)[8], PixelSpacing=[2.5, 2.5])
    return fit(tmp, d)


def dicom_uneven_spacing(tmp: Path, base: Base) -> list[str]:
    import pydicom

    d = _dicom(tmp, base)
    f = _slices(d)[12]
    ipp = [float(v) for v in pydicom.dcmread(f).ImagePositionPatient]
    _edit_dicom(f, ImagePositionPatient=[ipp[0], ipp[1], ipp[2] + 1.5])
    return fit(tmp, d)


def dicom_pixels_truncated(tmp: Path, base: Base) -> list[str]:
    d = _dicom(tmp, base)
    f = _slices(d)[20]
    f.write_bytes(f.read_bytes()[:-900])
    return fit(tmp, d)


def dicom_one_slice(tmp: Path, base: Base) -> list[str]:
    d = tmp / "in" / "dcm"
    d.mkdir(parents=True)
    shutil.copy2(_slices(base.root / "dicom")[20], d / "only.dcm")
    return fit(tmp, d)


def dicom_huge_header(tmp: Path, base: Base) -> list[str]:
    d = _dicom(tmp, base)
    for f in _slices(d):
        _edit_dicom(f, Rows=60000, Columns=60000)
    return fit(tmp, d)


# -- NIfTI ---------------------------------------------------------------------------------
def nifti_truncated(tmp: Path, base: Base) -> list[str]:
    raw = gzip.decompress((base.root / "image.nii.gz").read_bytes())
    p = tmp / "in" / "cut.nii"
    p.parent.mkdir(parents=True)
    p.write_bytes(raw[: len(raw) // 2])
    return fit(tmp, p)


def nifti_gz_truncated(tmp: Path, base: Base) -> list[str]:
    raw = (base.root / "image.nii.gz").read_bytes()
    p = tmp / "in" / "cut.nii.gz"
    p.parent.mkdir(parents=True)
    p.write_bytes(raw[: len(raw) // 2])
    return fit(tmp, p)


def nifti_huge_header(tmp: Path, base: Base) -> list[str]:
    import nibabel as nib

    hdr = nib.Nifti1Header()
    hdr.set_data_dtype(np.float32)
    hdr.set_data_shape((1000, 1000, 1000))  # 10^9 voxels claimed, 416 bytes on disk
    p = tmp / "in" / "huge.nii"
    p.parent.mkdir(parents=True)
    p.write_bytes(hdr.binaryblock + b"\x00" * 68)
    return fit(tmp, p)


def nifti_nan(tmp: Path, base: Base) -> list[str]:
    data = _ball()
    data[15, 10:12, 10:12] = np.nan
    return fit(tmp, _nifti(tmp, data))


def nifti_zero_spacing(tmp: Path, base: Base) -> list[str]:
    import nibabel as nib

    img = nib.Nifti1Image(_ball().T, None)  # no sform: the affine comes from pixdim
    img.header["pixdim"][1:4] = [2.0, 2.0, 0.0]
    p = tmp / "in" / "flat_z.nii"
    p.parent.mkdir(parents=True)
    nib.save(img, str(p))
    return fit(tmp, p)


def nifti_2d(tmp: Path, base: Base) -> list[str]:
    import nibabel as nib

    p = tmp / "in" / "flat.nii"
    p.parent.mkdir(parents=True)
    nib.save(nib.Nifti1Image(_ball()[15], np.eye(4)), str(p))
    return fit(tmp, p)


def nifti_random_bytes(tmp: Path, base: Base) -> list[str]:
    p = tmp / "in" / "noise.nii"
    p.parent.mkdir(parents=True)
    p.write_bytes(np.random.default_rng(3).integers(0, 256, 2000, dtype=np.uint8).tobytes())
    return fit(tmp, p)


def nifti_empty_file(tmp: Path, base: Base) -> list[str]:
    p = tmp / "in" / "empty.nii.gz"
    p.parent.mkdir(parents=True)
    p.write_bytes(b"")
    return fit(tmp, p)


def nifti_one_slice(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _nifti(tmp, _ball()[15:16]))


def nifti_uniform(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _nifti(tmp, np.full((30, 32, 32), 40.0, np.float32)))


def nifti_cut_by_border(tmp: Path, base: Base) -> list[str]:
    z = _grid()[0]
    return fit(tmp, _nifti(tmp, np.where(abs(z - 15) < 10, 100.0, -1000.0).astype(np.float32)))


def nifti_c_shape(tmp: Path, base: Base) -> list[str]:
    z, y, x = _grid()
    r, th = np.hypot(y - 16, x - 16), np.arctan2(y - 16, x - 16)
    c = (r > 6) & (r < 12) & (abs(th) > 0.6) & (abs(z - 15) < 10)
    return fit(tmp, _nifti(tmp, np.where(c, 100.0, -1000.0).astype(np.float32)))


def _big_nifti(tmp: Path) -> Path:
    """96^3 float32 (7 MiB decoded with its copy): over a 2 MiB budget that the options fit."""
    return _nifti(tmp, np.zeros((96, 96, 96), np.float32), "big.nii.gz")


def nifti_budget_option(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _big_nifti(tmp), "--memory-budget", "2M")


def nifti_budget_env(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _big_nifti(tmp))


def _env_budget(value: str) -> Callable[[pytest.MonkeyPatch], None]:
    return lambda mp: mp.setenv("HEARTSPLINE_MEMORY_BUDGET", value)


# -- bitmaps -------------------------------------------------------------------------------
def _bitmaps(tmp: Path, base: Base) -> Path:
    return _copy(base, "bitmaps", tmp)


def _index_rows(folder: Path) -> list[str]:
    return (folder / "index.csv").read_text().splitlines()


def bitmap_missing_file(tmp: Path, base: Base) -> list[str]:
    d = _bitmaps(tmp, base)
    (d / "slice_0007.png").unlink()
    return fit(tmp, d)


def bitmap_sizes(tmp: Path, base: Base) -> list[str]:
    d = _bitmaps(tmp, base)
    img = iio.imread(d / "slice_0009.png")
    iio.imwrite(d / "slice_0009.png", img[:20, :20])
    return fit(tmp, d)


def bitmap_zero_spacing(tmp: Path, base: Base) -> list[str]:
    d = _bitmaps(tmp, base)
    rows = _index_rows(d)
    rows[1:] = [",".join([r.split(",")[0], "0.0", r.split(",")[2]]) for r in rows[1:]]
    (d / "index.csv").write_text("\n".join(rows) + "\n")
    return fit(tmp, d)


def bitmap_uneven(tmp: Path, base: Base) -> list[str]:
    d = _bitmaps(tmp, base)
    rows = _index_rows(d)
    del rows[15]  # a slice missing from the index: a 8 mm gap among 4 mm steps
    (d / "index.csv").write_text("\n".join(rows) + "\n")
    return fit(tmp, d)


def bitmap_truncated_png(tmp: Path, base: Base) -> list[str]:
    d = _bitmaps(tmp, base)
    f = d / "slice_0011.png"
    f.write_bytes(f.read_bytes()[:60])
    return fit(tmp, d)


def bitmap_text_z(tmp: Path, base: Base) -> list[str]:
    d = _bitmaps(tmp, base)
    rows = _index_rows(d)
    rows[3] = rows[3].replace(rows[3].split(",")[1], "two")
    (d / "index.csv").write_text("\n".join(rows) + "\n")
    return fit(tmp, d)


def bitmap_no_pixel_size(tmp: Path, base: Base) -> list[str]:
    d = _bitmaps(tmp, base)
    (d / "geometry.json").unlink()
    rows = [",".join(r.split(",")[:2]) for r in _index_rows(d)]
    (d / "index.csv").write_text("\n".join(rows) + "\n")
    return fit(tmp, d)


def bitmap_bad_geometry(tmp: Path, base: Base) -> list[str]:
    d = _bitmaps(tmp, base)
    (d / "geometry.json").write_text("{ dx_mm: 4")
    return fit(tmp, d)


# -- label maps ----------------------------------------------------------------------------
def _labels(tmp: Path) -> Path:
    z, y, x = _grid()
    r = np.sqrt((z - 15) ** 2 / 144 + (y - 16) ** 2 / 100 + (x - 16) ** 2 / 100)
    lab = np.where(r < 0.6, 3, np.where(r < 1.0, 2, 0)).astype(np.uint8)
    return _nifti(tmp, lab, "labels.nii.gz")


def labels_absent(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _labels(tmp), "--labels", "endo=3,myo=2,rv=7")


def labels_malformed(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _labels(tmp), "--labels", "endo")


def labels_float_image(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _copy(base, "image.nii.gz", tmp), "--labels", "acdc")


# -- contours and points -------------------------------------------------------------------
_T = np.linspace(0, 2 * np.pi, 40, endpoint=False)


def _circle(r: float, cx: float = 0.0) -> np.ndarray:
    return np.c_[cx + r * np.cos(_T), r * np.sin(_T)]


def _contour_csv(tmp: Path, slices: list[np.ndarray], labels: list[str] | None = None) -> Path:
    rows = ["x,y,z,slice" + (",label" if labels else "")]
    for k, pts in enumerate(slices):
        tail = f",{labels[k % len(labels)]}" if labels else ""
        rows += [f"{x:.4f},{y:.4f},{5.0 * k},{k}{tail}" for x, y in pts]
    p = tmp / "in" / "contours.csv"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text("\n".join(rows) + "\n")
    return p


def contour_c_shape(tmp: Path, base: Base) -> list[str]:
    a = np.linspace(0.6, 2 * np.pi - 0.6, 30)
    c = np.r_[np.c_[12 * np.cos(a), 12 * np.sin(a)], np.c_[6 * np.cos(a[::-1]),
                                                          6 * np.sin(a[::-1])]]
    return fit(tmp, _contour_csv(tmp, [_circle(9)] * 3 + [c] + [_circle(9)] * 3))


def contour_two_blobs(tmp: Path, base: Base) -> list[str]:
    blobs = np.r_[_circle(4, -8), _circle(4, 8)]
    return fit(tmp, _contour_csv(tmp, [_circle(10)] * 3 + [blobs] + [_circle(10)] * 3))


def contour_several_labels(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _contour_csv(tmp, [_circle(10)] * 6, labels=["endo", "epi"]))


def contour_not_numbers(tmp: Path, base: Base) -> list[str]:
    p = _contour_csv(tmp, [_circle(10)] * 6)
    text = p.read_text().splitlines()
    text[5] = "a,b,c,0"
    p.write_text("\n".join(text) + "\n")
    return fit(tmp, p)


def _cloud(tmp: Path, name: str, pts: np.ndarray, fmt: str = "%.4f") -> Path:
    p = tmp / "in" / name
    p.parent.mkdir(parents=True, exist_ok=True)
    if name.endswith(".npy"):
        np.save(p, pts)
    else:
        np.savetxt(p, pts, fmt=fmt, delimiter="," if name.endswith(".csv") else " ")
    return p


def _sphere_points(n: int = 600) -> np.ndarray:
    v = np.random.default_rng(4).normal(size=(n, 3))
    return 20 * v / np.linalg.norm(v, axis=1, keepdims=True)


def points_nan(tmp: Path, base: Base) -> list[str]:
    pts = _sphere_points()
    pts[17, 1] = np.nan
    return fit(tmp, _cloud(tmp, "cloud.xyz", pts))


def points_two_columns(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _cloud(tmp, "cloud.csv", _sphere_points()[:, :2]))


def points_too_few(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _cloud(tmp, "cloud.xyz", _sphere_points(5)))


def points_npy_huge_header(tmp: Path, base: Base) -> list[str]:
    p = tmp / "in" / "cloud.npy"
    p.parent.mkdir(parents=True)
    with open(p, "wb") as fh:
        np.lib.format.write_array_header_1_0(
            fh, {"descr": "<f8", "fortran_order": False, "shape": (10**9, 3)})
    return fit(tmp, p)


def points_damaged_ply(tmp: Path, base: Base) -> list[str]:
    p = tmp / "in" / "cloud.ply"
    p.parent.mkdir(parents=True)
    p.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 500\n"
                  b"property float x\nproperty float y\nproperty float z\nend_header\n"
                  + b"\x00" * 100)
    return fit(tmp, p)


def guidepoints_malformed(tmp: Path, base: Base) -> list[str]:
    p = tmp / "in" / "GPFile_000.txt"
    p.parent.mkdir(parents=True)
    p.write_text("x\ty\tz\tcontour type\tframeID\tweight\ttime frame\n"
                 "1.0\t2.0\t3.0\tSAX_LV_ENDOCARDIAL\tone\t1\t0\n")
    return fit(tmp, p)


def sunnybrook_orphan_contour(tmp: Path, base: Base) -> list[str]:
    case = tmp / "in" / "case"
    shutil.copytree(base.root / "dicom", case / "images")
    (case / "IM-0001-0999-icontour-manual.txt").write_text("10 10\n12 10\n12 12\n10 12\n")
    return fit(tmp, case)


# -- paths that must work --------------------------------------------------------------
def path_unicode(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _copy(base, "image.nii.gz", tmp, "dossier cœur 心臓 ❤/scan ü.nii.gz"))


def path_spaces(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _copy(base, "bitmaps", tmp, "my scans/heart  level 1/bit maps"))


def path_unicode_out(tmp: Path, base: Base) -> list[str]:
    d = _copy(base, "dicom", tmp, "DICOM série")
    return ["fit", str(d), "--out", str(tmp / "out" / "résultats 結果 ✓"), *FAST]


# -- output faults -------------------------------------------------------------------------
def out_is_a_file(tmp: Path, base: Base) -> list[str]:
    src = _copy(base, "image.nii.gz", tmp)
    (tmp / "in" / "occupied").write_text("a file where the output folder should be\n")
    return ["fit", str(src), "--out", str(tmp / "in" / "occupied"), *FAST]


def out_under_a_file(tmp: Path, base: Base) -> list[str]:
    src = _copy(base, "image.nii.gz", tmp)
    (tmp / "in" / "occupied").write_text("a file where a folder should be\n")
    return ["fit", str(src), "--out", str(tmp / "in" / "occupied" / "o"), *FAST]


def _raise_on_replace(mp: pytest.MonkeyPatch) -> None:
    def replace(src: Any, dst: Any) -> None:
        raise PermissionError(errno.EACCES, "Permission denied", str(dst))

    mp.setattr(os, "replace", replace)


def _half_write_then_enospc(mp: pytest.MonkeyPatch) -> None:
    """Every JSON file opened for writing stores half its text, then the disk is full."""
    real_open = builtins.open

    class HalfFull:
        def __init__(self, fh: Any) -> None:
            self.fh = fh

        def write(self, data: str) -> int:
            self.fh.write(data[: len(data) // 2])
            raise OSError(errno.ENOSPC, "No space left on device")

        def __getattr__(self, name: str) -> Any:
            return getattr(self.fh, name)

        def __enter__(self) -> HalfFull:
            return self

        def __exit__(self, *exc: object) -> None:
            self.fh.close()

    def fake_open(file: Any, mode: str = "r", *args: Any, **kwargs: Any) -> Any:
        fh = real_open(file, mode, *args, **kwargs)
        return HalfFull(fh) if "w" in mode and str(file).endswith(".json") else fh

    mp.setattr(builtins, "open", fake_open)


def _enospc_on_fsync(mp: pytest.MonkeyPatch) -> None:
    def fsync(fd: int) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    mp.setattr(os, "fsync", fsync)


def readonly_out(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _copy(base, "image.nii.gz", tmp))


# -- command line ------------------------------------------------------------------------
def _argv(*argv: str) -> Callable[[Path, Base], list[str]]:
    return lambda tmp, base: list(argv)


def cli_missing_input(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, tmp / "in" / "nowhere.nii.gz")


def cli_unknown_format(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _copy(base, "image.nii.gz", tmp), "--format", "analyze")


def cli_degree_too_high(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _copy(base, "image.nii.gz", tmp), "--n-ctrl", "3,3", "--degree", "5,5")


def cli_ef_not_cine(tmp: Path, base: Base) -> list[str]:
    return ["ef", str(_copy(base, "image.nii.gz", tmp)), "--out", str(tmp / "out"), *FAST]


def cli_view_broken_model(tmp: Path, base: Base) -> list[str]:
    p = tmp / "in" / "model.json"
    p.parent.mkdir(parents=True)
    p.write_text('{"surfaces": {"outer": {"model": "cyl')
    return ["view", str(p), "--no-open"]


# -- every field validated at the reader (issue 13, item 6) ----------------------------------
def _dicom_each(tmp: Path, base: Base, edit: Callable[[Any, int], None]) -> Path:
    """The phantom's DICOM series with ``edit(dataset, slice_number)`` applied to every file."""
    import pydicom

    d = _dicom(tmp, base)
    for k, f in enumerate(_slices(d)):
        ds = pydicom.dcmread(f)
        edit(ds, k)
        ds.save_as(f)
    return d


def _dicom_tag(tag: str, value: Any) -> Callable[[Path, Base], list[str]]:
    def build(tmp: Path, base: Base) -> list[str]:
        return fit(tmp, _dicom_each(tmp, base, lambda ds, k: setattr(ds, tag, value)))
    return build


def dicom_ipp_two_values(tmp: Path, base: Base) -> list[str]:
    def edit(ds: Any, k: int) -> None:
        ds.ImagePositionPatient = [float(v) for v in ds.ImagePositionPatient][:2]
    return fit(tmp, _dicom_each(tmp, base, edit))


def dicom_slice_step_100mm(tmp: Path, base: Base) -> list[str]:
    def edit(ds: Any, k: int) -> None:
        x, y, _ = (float(v) for v in ds.ImagePositionPatient)
        ds.ImagePositionPatient = [x, y, 100.0 * k]
    return fit(tmp, _dicom_each(tmp, base, edit))


def nifti_spacing(mm: float) -> Callable[[Path, Base], list[str]]:
    return lambda tmp, base: fit(tmp, _nifti(tmp, _ball(), affine=np.diag([mm, mm, mm, 1.0])))


def nifti_affine_inf(tmp: Path, base: Base) -> list[str]:
    import nibabel as nib

    affine = np.diag([2.0, 2.0, 2.0, 1.0])
    affine[0, 3] = np.inf
    p = tmp / "in" / "inf.nii"
    p.parent.mkdir(parents=True)
    nib.save(nib.Nifti1Image(_ball().T, affine), str(p))
    return fit(tmp, p)


def nifti_complex(tmp: Path, base: Base) -> list[str]:
    import nibabel as nib

    p = tmp / "in" / "complex.nii"
    p.parent.mkdir(parents=True)
    nib.save(nib.Nifti1Image(_ball().T.astype(np.complex64), np.diag([2.0, 2.0, 2.0, 1.0])),
             str(p))
    return fit(tmp, p)


def nifti_gzip_other_name(tmp: Path, base: Base) -> list[str]:
    """The phantom as gzip under 'scan.img' with 256 MiB of zeros after the data it declares."""
    import zlib

    raw = gzip.decompress((base.root / "image.nii.gz").read_bytes())
    p = tmp / "in" / "scan.img"
    p.parent.mkdir(parents=True)
    z = zlib.compressobj(1, zlib.DEFLATED, 31)  # 31: gzip framing
    with open(p, "wb") as fh:
        fh.write(z.compress(raw))
        zeros = bytes(1 << 24)
        for _ in range(16):
            fh.write(z.compress(zeros))
        fh.write(z.flush())
    return fit(tmp, p, "--memory-budget", "64M")


def nifti_fine_spacing_big_kernel(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _nifti(tmp, _ball(), affine=np.diag([0.05, 0.05, 0.05, 1.0])),
               "--smoothing-mm", "20")


def _geometry(key: str, value: Any, no_index_pixel: bool = False
              ) -> Callable[[Path, Base], list[str]]:
    def build(tmp: Path, base: Base) -> list[str]:
        d = _bitmaps(tmp, base)
        geom = json.loads((d / "geometry.json").read_text())
        geom[key] = value
        (d / "geometry.json").write_text(json.dumps(geom))
        if no_index_pixel:  # the pixel size then comes from geometry.json
            rows = [",".join(r.split(",")[:2]) for r in _index_rows(d)]
            (d / "index.csv").write_text("\n".join(rows) + "\n")
        return fit(tmp, d)
    return build


def bitmap_geometry_number(tmp: Path, base: Base) -> list[str]:
    d = _bitmaps(tmp, base)
    (d / "geometry.json").write_text("5")
    return fit(tmp, d)


def bitmap_index_cell(column: int, value: str) -> Callable[[Path, Base], list[str]]:
    def build(tmp: Path, base: Base) -> list[str]:
        d = _bitmaps(tmp, base)
        rows = _index_rows(d)
        cells = rows[4].split(",")
        cells[column] = value
        rows[4] = ",".join(cells)
        (d / "index.csv").write_text("\n".join(rows) + "\n")
        return fit(tmp, d)
    return build


def bitmap_one_huge_slice(tmp: Path, base: Base) -> list[str]:
    d = _bitmaps(tmp, base)
    iio.imwrite(d / "slice_0005.png", np.zeros((12000, 12000), np.uint8))
    return fit(tmp, d, "--memory-budget", "256M")


def bitmap_stack_over_budget(tmp: Path, base: Base) -> list[str]:
    d = tmp / "in" / "big"
    d.mkdir(parents=True)
    for k in range(3):
        iio.imwrite(d / f"s{k}.png", np.zeros((4000, 4000), np.uint8))
    (d / "index.csv").write_text("file,z_mm,pixel_mm\n"
                                 + "".join(f"s{k}.png,{k},1\n" for k in range(3)))
    return fit(tmp, d, "--memory-budget", "64M")


def contour_nan_slice(tmp: Path, base: Base) -> list[str]:
    p = _contour_csv(tmp, [_circle(10)] * 6)
    rows = p.read_text().splitlines()
    rows[100] = ",".join([*rows[100].split(",")[:3], "nan"])
    p.write_text("\n".join(rows) + "\n")
    return fit(tmp, p)


def contour_one_id_over_35mm(tmp: Path, base: Base) -> list[str]:
    p = _contour_csv(tmp, [_circle(10)] * 8)
    rows = p.read_text().splitlines()
    p.write_text("\n".join([rows[0]] + [",".join([*r.split(",")[:3], "0"])
                                         for r in rows[1:]]) + "\n")
    return fit(tmp, p)


def contour_200000_slice_ids(tmp: Path, base: Base) -> list[str]:
    k = np.arange(200_000)
    a = 2.39996 * k
    table = np.c_[10 * np.cos(a), 10 * np.sin(a), 1e-3 * k, k]
    p = tmp / "in" / "contours.csv"
    p.parent.mkdir(parents=True)
    np.savetxt(p, table, fmt=["%.3f", "%.3f", "%.4f", "%d"], delimiter=",",
               header="x,y,z,slice", comments="")
    return fit(tmp, p)


def contour_beyond_10m(tmp: Path, base: Base) -> list[str]:
    p = _contour_csv(tmp, [_circle(10)] * 6)
    rows = p.read_text().splitlines()
    rows[7] = "25000.0," + ",".join(rows[7].split(",")[1:])
    p.write_text("\n".join(rows) + "\n")
    return fit(tmp, p)


def points_far(value: float) -> Callable[[Path, Base], list[str]]:
    def build(tmp: Path, base: Base) -> list[str]:
        pts = _sphere_points()
        pts[3] = [value, 0.0, 0.0]
        return fit(tmp, _cloud(tmp, "cloud.xyz", pts, fmt="%.6g"))
    return build


def points_text_over_budget(tmp: Path, base: Base) -> list[str]:
    pts = np.random.default_rng(5).normal(size=(200_000, 3))
    return fit(tmp, _cloud(tmp, "cloud.xyz", pts, fmt="%.3f"), "--memory-budget", "4M")


def points_ply_declares_huge(tmp: Path, base: Base) -> list[str]:
    p = tmp / "in" / "cloud.ply"
    p.parent.mkdir(parents=True)
    p.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 4000000000\n"
                  b"property float x\nproperty float y\nproperty float z\nend_header\n"
                  + b"\x00" * 120)
    return fit(tmp, p)


def guidepoints_beyond_10m(tmp: Path, base: Base) -> list[str]:
    p = tmp / "in" / "GPFile_000.txt"
    p.parent.mkdir(parents=True)
    p.write_text("x\ty\tz\tcontour type\tframeID\tweight\ttime frame\n"
                 "1e300\t2.0\t3.0\tSAX_LV_ENDOCARDIAL\t1\t1\t0\n")
    return fit(tmp, p)


def mesh_beyond_10m(tmp: Path, base: Base) -> list[str]:
    import trimesh

    mesh = trimesh.creation.icosphere(subdivisions=3, radius=20.0)
    mesh.vertices[5] = [3e4, 0.0, 0.0]
    p = tmp / "in" / "surface.stl"
    p.parent.mkdir(parents=True)
    mesh.export(str(p))
    return fit(tmp, p)


def fifo(name: str, *extra: str) -> Callable[[Path, Base], list[str]]:
    def build(tmp: Path, base: Base) -> list[str]:
        (tmp / "in").mkdir(parents=True)
        os.mkfifo(tmp / "in" / name)
        return fit(tmp, tmp / "in" / name, *extra)
    return build


def _model_dict() -> dict[str, Any]:
    """A small fitted model's to_dict(), made once."""
    if not _MODEL:
        from heartspline import fit_points

        _MODEL.update(fit_points(_sphere_points(), model="cylindrical", n_ctrl=(8, 6)).to_dict())
    return json.loads(json.dumps(_MODEL))


_MODEL: dict[str, Any] = {}


def model_edited(edit: Callable[[dict[str, Any]], None], text: str | None = None
                 ) -> Callable[[Path, Base], list[str]]:
    def build(tmp: Path, base: Base) -> list[str]:
        p = tmp / "in" / "model.json"
        p.parent.mkdir(parents=True)
        if text is None:
            d = _model_dict()
            edit(d)
            p.write_text(json.dumps(d))
        else:
            p.write_text(text)
        return ["view", str(p), "--no-open", "--out", str(tmp / "out")]
    return build


def _drop(key: str) -> Callable[[dict[str, Any]], None]:
    return lambda d: d.pop(key)


def _set(key: str, value: Any) -> Callable[[dict[str, Any]], None]:
    return lambda d: d.__setitem__(key, value)


def _radial_without_z_apex(d: dict[str, Any]) -> None:
    d.update(model="radial", height=50.0)


def truth_beside(truth: Any) -> Callable[[Path, Base], list[str]]:
    def build(tmp: Path, base: Base) -> list[str]:
        src = _copy(base, "image.nii.gz", tmp)
        (tmp / "in" / "truth.json").write_text(json.dumps(truth))
        return fit(tmp, src)
    return build


def with_option(what: str, *extra: str) -> Callable[[Path, Base], list[str]]:
    """The fast fit of one kind of input with extra options."""
    def build(tmp: Path, base: Base) -> list[str]:
        if what == "nifti":
            src = _copy(base, "image.nii.gz", tmp)
        elif what == "bitmap":
            src = _bitmaps(tmp, base)
        elif what == "points":
            src = _cloud(tmp, "cloud.xyz", _sphere_points())
        elif what == "contours":
            src = _contour_csv(tmp, [_circle(10)] * 6)
        else:  # a Sunnybrook-like case: DICOM images and one expert contour
            src = tmp / "in" / "case"
            shutil.copytree(base.root / "dicom", src / "images")
            name = _slices(src / "images")[10].stem
            (src / f"{name}-icontour-manual.txt").write_text("10 10\n30 10\n30 30\n10 30\n")
        return fit(tmp, src, *extra)
    return build


# -- output folders: inputs are sacred (issue 13, item 1) -----------------------------------
def fit_to(path: Path, out: Path, *extra: str) -> list[str]:
    """The fast ``fit`` command line on ``path`` into ``out``."""
    return ["fit", str(path), "--out", str(out), *FAST, *extra]


def _ct(tmp: Path, base: Base, name: str = "ct.nii.gz") -> Path:
    return _copy(base, "image.nii.gz", tmp, name)


def _link(link: Path, target: Path) -> Path:
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(target)
    return link


def out_is_the_input_folder(tmp: Path, base: Base) -> list[str]:
    d = _dicom(tmp, base)
    return fit_to(d, d)


def out_is_the_input_file(tmp: Path, base: Base) -> list[str]:
    src = _ct(tmp, base)
    return fit_to(src, src)


def out_inside_the_input_folder(tmp: Path, base: Base) -> list[str]:
    d = _dicom(tmp, base)
    return fit_to(d, d / "results")


def out_holds_an_input_named_like_an_output(name: str) -> Callable[[Path, Base], list[str]]:
    """The input sits in --out under a name the study writes (labelmap.nii.gz, figures)."""
    def build(tmp: Path, base: Base) -> list[str]:
        src = _copy(base, "dicom" if name == "figures" else "image.nii.gz", tmp, name)
        return fit_to(src, tmp / "in")
    return build


def out_link_inside_the_input(tmp: Path, base: Base) -> list[str]:
    d = _dicom(tmp, base)
    return fit_to(d, _link(tmp / "alias", d) / "results")


def out_link_to_the_input_folder(tmp: Path, base: Base) -> list[str]:
    d = _dicom(tmp, base)
    return fit_to(d, _link(tmp / "alias", d))


def input_through_a_link_out_holds_it(tmp: Path, base: Base) -> list[str]:
    _ct(tmp, base, "labelmap.nii.gz")
    return fit_to(_link(tmp / "alias", tmp / "in") / "labelmap.nii.gz", tmp / "in")


def ef_out_inside_an_input(tmp: Path, base: Base) -> list[str]:
    ed, es = _copy(base, "dicom", tmp, "ed"), _copy(base, "dicom", tmp, "es")
    return ["ef", str(ed), str(es), "--out", str(ed / "results"), *FAST]


def ef_out_holds_both_inputs(tmp: Path, base: Base) -> list[str]:
    """The issue's ``ef study/ed study/es --out study``: outputs land in the input folders."""
    ed, es = _copy(base, "dicom", tmp, "study/ed"), _copy(base, "dicom", tmp, "study/es")
    return ["ef", str(ed), str(es), "--out", str(tmp / "in" / "study"), *FAST]


def ef_out_is_an_input_file(tmp: Path, base: Base) -> list[str]:
    src = _ct(tmp, base)
    return ["ef", str(src), str(src), "--out", str(src), *FAST]


_CELLS = 'false,24,"12,8","32,16"'


def _manifest(path: Path, rows: dict[str, Path]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(["id,input,figures,n_angles,n_ctrl,mesh_res"]
                              + [f"{sid},{inp},{_CELLS}" for sid, inp in rows.items()]) + "\n")
    return path


def batch(manifest: Path, out: Path) -> list[str]:
    """The one-worker, quiet ``batch`` command line."""
    return ["batch", str(manifest), "--out", str(out), "--workers", "1", "-q"]


def batch_layout(layout: str) -> Callable[[Path, Base], list[str]]:
    """A batch whose --out touches its manifest or a study's input."""
    def build(tmp: Path, base: Base) -> list[str]:
        i = tmp / "in"
        if layout == "out-holds-the-manifest":
            src = _ct(tmp, base, "scans/p01.nii.gz")
            return batch(_manifest(i / "manifest.csv", {"p01": src}), i)
        if layout == "manifest-named-results-csv":
            src = _ct(tmp, base, "scans/p01.nii.gz")
            return batch(_manifest(i / "cohort" / "results.csv", {"p01": src}), i / "cohort")
        if layout == "out-is-the-manifest":
            src = _ct(tmp, base, "scans/p01.nii.gz")
            manifest = _manifest(i / "manifest.csv", {"p01": src})
            return batch(manifest, manifest)
        if layout == "out-holds-a-study-input":
            d = _copy(base, "dicom", tmp, "cohort/studies/p01/dicom")
            return batch(_manifest(i / "m" / "manifest.csv", {"p01": d}), i / "cohort")
        if layout == "out-inside-a-study-input":
            d = _dicom(tmp, base)
            return batch(_manifest(i / "m" / "manifest.csv", {"p01": d}), d / "results")
        # out-link-to-the-inputs: --out is a link to the folder of the scans
        src = _ct(tmp, base, "scans/p01.nii.gz")
        return batch(_manifest(i / "m" / "manifest.csv", {"p01": src}),
                     _link(tmp / "alias", i / "scans"))
    return build


# -- output folders: links and users' files ----------------------------------------------
def _mine(tmp: Path) -> Path:
    """A folder of the user's files (under in/, so its checksums are compared)."""
    mine = tmp / "in" / "mine"
    mine.mkdir(parents=True, exist_ok=True)
    (mine / "fig05_point_cloud.png").write_bytes(b"the user's picture")
    (mine / "precious.txt").write_text("keep me\n")
    return mine


def _out_with(tmp: Path, rel: str, content: str | None = None, link: str | None = None,
              folder: bool = False) -> Path:
    """The output folder holding, at ``rel``, a user's file, a link into in/mine, or a folder."""
    out = tmp / "out"
    target = out / rel
    target.parent.mkdir(parents=True, exist_ok=True)
    if link is not None:
        target.symlink_to(_mine(tmp) / link if link else _mine(tmp))
    elif folder:
        target.mkdir()
    else:
        target.write_text(content if content is not None else "the user's notes\n")
    return out


def _writer(command: str, tmp: Path, base: Base) -> list[str]:
    """The command line of one writer into tmp/out: fit, ef, view or batch."""
    out = tmp / "out"
    if command == "view":
        model = tmp / "in" / "model.json"
        model.parent.mkdir(parents=True, exist_ok=True)
        model.write_text(json.dumps(_model_dict()))
        return ["view", str(model), "--no-open", "--out", str(out)]
    src = _ct(tmp, base)
    if command == "ef":
        return ["ef", str(src), str(src), "--out", str(out), *FAST]
    if command == "batch":
        return batch(_manifest(tmp / "in" / "m" / "manifest.csv", {"p01": src}), out)
    return fit_to(src, out)


def in_out(command: str, rel: str, content: str | None = None, link: str | None = None,
           folder: bool = False) -> Callable[[Path, Base], list[str]]:
    """``command`` into an output folder that holds a user's file, link or folder at ``rel``."""
    def build(tmp: Path, base: Base) -> list[str]:
        _out_with(tmp, rel, content, link, folder)
        return _writer(command, tmp, base)
    return build


def view_beside_a_users_viewer(tmp: Path, base: Base) -> list[str]:
    model = tmp / "in" / "model.json"
    model.parent.mkdir(parents=True)
    model.write_text(json.dumps(_model_dict()))
    (tmp / "in" / "model_viewer.html").write_text("<html>the user's own page</html>\n")
    return ["view", str(model), "--no-open"]


def view_into_a_fit_folder(tmp: Path, base: Base) -> list[str]:
    """A fit's folder, then ``view`` of its model.json into it: model_viewer.html beside."""
    assert main(fit(tmp, _ct(tmp, base))) == 0
    return ["view", str(tmp / "out" / "model.json"), "--no-open"]


# -- output folders: one writer (item 2) -------------------------------------------------
def _holding(command: str) -> Callable[[Path], contextlib.AbstractContextManager[None]]:
    """Hold tmp/out's lock, as a running ``heartspline command`` does, while the case runs."""
    from heartspline.study.lock import folder_lock

    def hold(tmp: Path) -> contextlib.AbstractContextManager[None]:
        (tmp / "out").mkdir(parents=True, exist_ok=True)
        return folder_lock(tmp / "out", command)
    return hold


def writer(command: str) -> Callable[[Path, Base], list[str]]:
    return lambda tmp, base: _writer(command, tmp, base)


def with_lock_file(content: str | dict[str, Any]) -> Callable[[Path, Base], list[str]]:
    """A fit into a folder whose lock file was left with ``content`` (nobody holds it)."""
    from heartspline.study.lock import LOCK_NAME

    def build(tmp: Path, base: Base) -> list[str]:
        if isinstance(content, dict):
            text = json.dumps({"host": socket.gethostname(), "command": "fit",
                               "since": "2024-01-01T00:00:00", **content})
        else:
            text = content
        _out_with(tmp, LOCK_NAME, text)
        return _writer("fit", tmp, base)
    return build


def _folder_is_one_run(tmp: Path) -> None:
    """After a rerun: run.json verifies, no lock, journal or stage is left."""
    from heartspline.study.folder import JOURNAL, verify_run
    from heartspline.study.lock import LOCK_NAME

    out = tmp / "out"
    assert verify_run(out) is not None
    assert not any(os.path.lexists(out / n) for n in (LOCK_NAME, JOURNAL))
    assert not list(out.glob(".heartspline-stage-*"))


def _viewer_beside_the_fit(tmp: Path) -> None:
    from heartspline.study.folder import verify_run

    out = tmp / "out"
    assert verify_run(out) is not None  # the fit's files (viewer.html among them) untouched
    assert (out / "model_viewer.html").read_text().rstrip().endswith("</html>")


# -- output folders: whole or absent (item 3) --------------------------------------------
def after_an_interrupted_commit(tmp: Path, base: Base) -> list[str]:
    """A finished fit whose next commit was killed between model.json and metrics.json."""
    from heartspline.study.folder import JOURNAL, RUN_MANIFEST

    argv = fit(tmp, _ct(tmp, base))
    assert main(argv) == 0
    out = tmp / "out"
    files = json.loads((out / RUN_MANIFEST).read_text())["files"]
    (out / JOURNAL).write_text(json.dumps({"schema": 1, "old": sorted(files),
                                           "new": sorted(files)}))
    (out / RUN_MANIFEST).unlink()
    (out / "model.json").write_text("{}")
    return argv


def after_a_killed_stage(tmp: Path, base: Base) -> list[str]:
    """A stage folder (with a half-written file) left by a run killed before its commit."""
    stage = tmp / "out" / ".heartspline-stage-killed"
    stage.mkdir(parents=True)
    (stage / "model.json").write_text('{"half": ')
    return fit(tmp, _ct(tmp, base))


# -- meshes (io/mesh.py) -----------------------------------------------------------------
def _in_file(tmp: Path, name: str, data: str | bytes) -> Path:
    p = tmp / "in" / name
    p.parent.mkdir(parents=True, exist_ok=True)
    if isinstance(data, bytes):
        p.write_bytes(data)
    else:
        p.write_text(data)
    return p


def mesh_stl_over_budget(tmp: Path, base: Base) -> list[str]:
    """A binary STL of 10^6 triangles (a 50 MB sparse file) with a 64 MiB budget."""
    p = _in_file(tmp, "huge.stl", b"\0" * 80 + struct.pack("<I", 10**6))
    with open(p, "r+b") as fh:
        fh.truncate(84 + 50 * 10**6)
    return fit(tmp, p, "--memory-budget", "64M", "--format", "mesh")


def mesh_stl_sniffed(tmp: Path, base: Base) -> list[str]:
    """A 200 KB binary STL of zeros (no newline) sniffed: every sniffer reads its head."""
    p = _in_file(tmp, "zeros.stl", b"\0" * 80 + struct.pack("<I", 4000) + b"\0" * 200_000)
    return fit(tmp, p)


def mesh_stl_truncated(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _in_file(tmp, "short.stl", b"\0" * 80 + struct.pack("<I", 10**8)),
               "--format", "mesh")


def mesh_obj_over_budget(tmp: Path, base: Base) -> list[str]:
    lines = "".join(f"v {x:.3f} {y:.3f} {z:.3f}\n" for x, y, z in _sphere_points(30000))
    return fit(tmp, _in_file(tmp, "ball.obj", lines), "--memory-budget", "4M")


_VTP_HEAD = ('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" '
             'byte_order="{order}">\n<PolyData>\n<Piece NumberOfPoints="{n}" '
             'NumberOfPolys="0">\n')


def vtp(n: int = 3, order: str = "LittleEndian", array: str | None = None
        ) -> Callable[[Path, Base], list[str]]:
    """A VTP declaring ``n`` points, with a Points ``array`` element (None: the default)."""
    if array is None:
        array = ('<Points><DataArray type="Float32" NumberOfComponents="3" format="ascii">'
                 '0 0 0 10 0 0 0 10 0</DataArray></Points>')

    def build(tmp: Path, base: Base) -> list[str]:
        text = (_VTP_HEAD.format(order=order, n=n) + array
                + "\n</Piece>\n</PolyData>\n</VTKFile>\n")
        return fit(tmp, _in_file(tmp, "surface.vtp", text))
    return build


def vtk_text(dataset: str, body: str) -> Callable[[Path, Base], list[str]]:
    def build(tmp: Path, base: Base) -> list[str]:
        text = f"# vtk DataFile Version 4.2\nsurface\nASCII\nDATASET {dataset}\n{body}"
        return fit(tmp, _in_file(tmp, "surface.vtk", text))
    return build


def mesh_obj_nan_vertex(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _in_file(tmp, "bad.obj", "v 0 0 0\nv nan 1 0\nv 0 1 1\nf 1 2 3\n"))


def ply_declares_faces(tmp: Path, base: Base) -> list[str]:
    return fit(tmp, _in_file(tmp, "faces.ply", b"ply\nformat binary_little_endian 1.0\n"
                             b"element vertex 3\nproperty float x\nproperty float y\n"
                             b"property float z\nelement face 2000000000\n"
                             b"property list uchar int vertex_indices\nend_header\n"
                             + b"\0" * 36))


# -- point clouds (io/pointcloud.py) -----------------------------------------------------
def points_file(name: str, data: str | bytes, *extra: str) -> Callable[[Path, Base], list[str]]:
    return lambda tmp, base: fit(tmp, _in_file(tmp, name, data), *extra)


def points_npy(arr: np.ndarray) -> Callable[[Path, Base], list[str]]:
    def build(tmp: Path, base: Base) -> list[str]:
        p = tmp / "in" / "cloud.npy"
        p.parent.mkdir(parents=True)
        np.save(p, arr)
        return fit(tmp, p)
    return build


# -- contour CSV, guide points, Sunnybrook (io/contours.py) ------------------------------
def contour_text(text: str | bytes) -> Callable[[Path, Base], list[str]]:
    return lambda tmp, base: fit(tmp, _in_file(tmp, "contours.csv", text),
                                 "--format", "contour_csv")


_GP_HEAD = "x\ty\tz\tcontour type\tframeID\tweight\ttime frame\n"


def guidepoints(rows: str, head: str = _GP_HEAD) -> Callable[[Path, Base], list[str]]:
    return lambda tmp, base: fit(tmp, _in_file(tmp, "GPFile_000.txt", head + rows))


def _gp_row(frame_id: str = "1", weight: str = "1", x: str = "1.0") -> str:
    good = "".join(f"{10 * np.cos(a):.3f}\t{10 * np.sin(a):.3f}\t0\tSAX_LV_ENDOCARDIAL\t1\t1"
                   f"\t0\n" for a in np.linspace(0, 6, 8))
    return good + f"{x}\t2.0\t3.0\tSAX_LV_ENDOCARDIAL\t{frame_id}\t{weight}\t0\n"


def sunnybrook(contour: str, several: bool = False) -> Callable[[Path, Base], list[str]]:
    """A Sunnybrook-like case: the phantom's DICOM images and one expert contour file."""
    def build(tmp: Path, base: Base) -> list[str]:
        case = tmp / "in" / "case"
        shutil.copytree(base.root / "dicom", case / "images")
        name = _slices(case / "images")[10].stem
        for sub in (("a", "b") if several else ("",)):
            f = case / sub / f"{name}-icontour-manual.txt"
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text(contour)
        return fit(tmp, case)
    return build


# -- model.json (models/serialize.py, io/model_json.py) ----------------------------------
def model_bytes(data: bytes) -> Callable[[Path, Base], list[str]]:
    def build(tmp: Path, base: Base) -> list[str]:
        p = _in_file(tmp, "model.json", data)
        return ["view", str(p), "--no-open", "--out", str(tmp / "out")]
    return build


def _container(schema: int, surfaces: Any) -> str:
    return json.dumps({"kind": "heartspline-models", "schema_version": schema,
                       "surfaces": surfaces})


def _radial(**fields: Any) -> Callable[[dict[str, Any]], None]:
    return lambda d: d.update({"model": "radial", "height": 50.0, "z_apex": 0.0, **fields})


# -- the table -----------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """One bad input or fault: how to make it, and what the command must answer."""

    id: str
    category: str
    build: Callable[[Path, Base], list[str]]
    code: int
    fragment: str
    patch: Callable[[pytest.MonkeyPatch], None] | None = None
    #: held while the command runs (another writer's lock on the output folder)
    during: Callable[[Path], contextlib.AbstractContextManager[None]] | None = None
    #: further checks of the folder after the command (``tmp_path`` given)
    after: Callable[[Path], None] | None = None
    #: a known defect, not yet fixed: the case runs as a strict xfail, and says why
    known: str | None = None


CASES = [
    Case("dicom-truncated-only", "DICOM", dicom_truncated_only, 3, "no readable DICOM image"),
    Case("dicom-not-dicom", "DICOM", dicom_not_dicom, 3, "no readable DICOM image"),
    Case("dicom-mixed-image-sizes", "DICOM", dicom_mixed_sizes, 3, "one image size"),
    Case("dicom-two-series", "DICOM", dicom_two_series, 0, "reading the largest"),
    Case("dicom-missing-slice", "DICOM", dicom_missing_slice, 3, "a slice may be missing"),
    Case("dicom-duplicate-slice", "DICOM", dicom_duplicate_slice, 3, "missing or duplicated"),
    Case("dicom-copied-file", "DICOM", dicom_copied_file, 0, "copies of others"),
    Case("dicom-pixel-spacing-differs", "DICOM", dicom_pixel_spacing, 3, "PixelSpacing"),
    Case("dicom-uneven-spacing", "DICOM", dicom_uneven_spacing, 3, "not evenly spaced"),
    Case("dicom-pixel-data-truncated", "DICOM", dicom_pixels_truncated, 3,
         "not evenly spaced"),
    Case("dicom-one-slice", "DICOM", dicom_one_slice, 3, "at least 3 slices"),
    Case("dicom-header-claims-huge-images", "DICOM", dicom_huge_header, 3,
         "memory budget"),
    Case("nifti-truncated", "NIfTI", nifti_truncated, 3, "truncated or damaged"),
    Case("nifti-gz-truncated", "NIfTI", nifti_gz_truncated, 3, "truncated or damaged"),
    Case("nifti-header-claims-1e9-voxels", "NIfTI", nifti_huge_header, 3,
         "1,000,000,000 values"),
    Case("nifti-nan-voxels", "NIfTI", nifti_nan, 3, "NaN or inf"),
    Case("nifti-zero-spacing", "NIfTI", nifti_zero_spacing, 3, "zero voxel spacing"),
    Case("nifti-2d", "NIfTI", nifti_2d, 3, "expected 3-D"),
    Case("nifti-random-bytes", "NIfTI", nifti_random_bytes, 3, "not a readable NIfTI"),
    Case("nifti-empty-file", "NIfTI", nifti_empty_file, 3, "not a readable NIfTI"),
    Case("nifti-one-slice", "NIfTI", nifti_one_slice, 3, "at least 3 slices"),
    Case("image-uniform-empty-mask", "extraction", nifti_uniform, 3, "image is constant"),
    Case("image-object-cut-by-border", "extraction", nifti_cut_by_border, 3,
         "found no outer edge"),
    Case("image-c-shape-rays-without-edge", "extraction", nifti_c_shape, 3,
         "found no outer edge"),
    Case("budget-option", "memory budget", nifti_budget_option, 3, "memory budget is 2 MiB"),
    Case("budget-environment", "memory budget", nifti_budget_env, 3, "memory budget is 2 MiB",
         _env_budget("2M")),
    Case("budget-environment-not-a-size", "memory budget", nifti_budget_env, 3,
         "is not a size", _env_budget("lots")),
    Case("bitmap-missing-file", "bitmap", bitmap_missing_file, 3, "do not exist"),
    Case("bitmap-slice-sizes-differ", "bitmap", bitmap_sizes, 3, "the same size"),
    Case("bitmap-zero-spacing", "bitmap", bitmap_zero_spacing, 3, "at the same position"),
    Case("bitmap-uneven-spacing", "bitmap", bitmap_uneven, 3, "not evenly spaced"),
    Case("bitmap-truncated-png", "bitmap", bitmap_truncated_png, 3, "not a readable image"),
    Case("bitmap-z-not-a-number", "bitmap", bitmap_text_z, 3, "must be numbers"),
    Case("bitmap-no-pixel-size", "bitmap", bitmap_no_pixel_size, 3, "no pixel size"),
    Case("bitmap-bad-geometry-json", "bitmap", bitmap_bad_geometry, 3, "not valid JSON"),
    Case("labels-absent", "label map", labels_absent, 3, "do not occur in the data"),
    Case("labels-malformed-mapping", "label map", labels_malformed, 3, "is not name=value"),
    Case("labels-on-an-intensity-image", "label map", labels_float_image, 3,
         "needs integer values"),
    Case("contour-c-shape", "contours/points", contour_c_shape, 3,
         "star-shaped about the long axis"),
    Case("contour-two-blobs", "contours/points", contour_two_blobs, 3,
         "star-shaped about the long axis"),
    Case("contour-several-labels", "contours/points", contour_several_labels, 3,
         "several labels"),
    Case("contour-not-numbers", "contours/points", contour_not_numbers, 3, "must be numbers"),
    Case("points-nan", "contours/points", points_nan, 3, "contain NaN or inf"),
    Case("points-two-columns", "contours/points", points_two_columns, 3, "exactly 3 columns"),
    Case("points-too-few", "contours/points", points_too_few, 4, "at least as many points"),
    Case("points-npy-header-claims-3e9-values", "contours/points", points_npy_huge_header, 3,
         "memory budget"),
    Case("points-damaged-ply", "contours/points", points_damaged_ply, 3, "not a readable PLY"),
    Case("guidepoints-malformed-row", "contours/points", guidepoints_malformed, 3,
         "a row is malformed"),
    Case("sunnybrook-contour-without-image", "contours/points", sunnybrook_orphan_contour, 3,
         "cannot be placed"),
    Case("path-unicode-input", "paths", path_unicode, 0, ""),
    Case("path-spaces-input", "paths", path_spaces, 0, ""),
    Case("path-unicode-output", "paths", path_unicode_out, 0, ""),
    Case("out-is-a-file", "output faults", out_is_a_file, 1,
         "cannot write into the output folder"),
    Case("out-under-a-file", "output faults", out_under_a_file, 1,
         "cannot write into the output folder"),
    Case("out-read-only-rename-refused", "output faults", readonly_out, 1, "Permission denied",
         _raise_on_replace),
    Case("disk-full-mid-write", "output faults", readonly_out, 1, "No space left on device",
         _half_write_then_enospc),
    Case("disk-full-on-fsync", "output faults", readonly_out, 1, "No space left on device",
         _enospc_on_fsync),
    Case("cli-no-command", "command line", _argv(), 2, "required"),
    Case("cli-unknown-command", "command line", _argv("frobnicate"), 2, "invalid choice"),
    Case("cli-bad-pair", "command line", _argv("fit", "x", "--n-ctrl", "abc"), 2,
         "expected two integers"),
    Case("cli-bad-budget", "command line", _argv("fit", "x", "--memory-budget", "lots"), 2,
         "is not a size"),
    Case("cli-missing-input", "command line", cli_missing_input, 3, "no such file or folder"),
    Case("cli-unknown-format", "command line", cli_unknown_format, 3, "unknown format"),
    Case("cli-degree-above-control-points", "command line", cli_degree_too_high, 3,
         "control points"),
    Case("cli-ef-needs-cine", "command line", cli_ef_not_cine, 3, "cine series"),
    Case("cli-view-broken-model", "command line", cli_view_broken_model, 3,
         "is not valid JSON"),
    # issue 13, items 5 and 6: every field validated at the reader, every size bounded
    Case("dicom-ipp-two-values", "DICOM", dicom_ipp_two_values, 3,
         "ImagePositionPatient is [-61.5, -61.5]; expected 3 numbers"),
    Case("dicom-iop-five-values", "DICOM", _dicom_tag("ImageOrientationPatient", [1, 0, 0, 0, 1]),
         3, "ImageOrientationPatient is [1.0, 0.0, 0.0, 0.0, 1.0]; expected 6 numbers"),
    Case("dicom-iop-not-unit", "DICOM", _dicom_tag("ImageOrientationPatient", [0.6, 0, 0, 0, 1, 0]),
         3, "expected two orthogonal unit vectors"),
    Case("dicom-pixel-spacing-negative", "DICOM", _dicom_tag("PixelSpacing", [-3.0, -3.0]), 3,
         "PixelSpacing is [-3.0, -3.0]; expected 2 positive sizes"),
    Case("dicom-pixel-spacing-1e-3", "DICOM", _dicom_tag("PixelSpacing", [1e-3, 1e-3]), 3,
         "PixelSpacing gives a voxel size of [0.001, 0.001] mm; expected 0.05 to 50 mm"),
    Case("dicom-pixel-spacing-one-value", "DICOM", _dicom_tag("PixelSpacing", [3.0]), 3,
         "expected 2 numbers"),
    Case("dicom-pixel-spacing-nan", "DICOM", _dicom_tag("PixelSpacing", ["nan", "nan"]), 3,
         "expected 2 finite numbers"),
    Case("dicom-slice-step-100mm", "DICOM", dicom_slice_step_100mm, 3,
         "the slice step (ImagePositionPatient along the normal) gives a voxel size of [100.0]"),
    Case("dicom-rows-zero", "DICOM", _dicom_tag("Rows", 0), 3,
         "Rows is 0; expected values in 1"),
    Case("nifti-spacing-1e30", "NIfTI", nifti_spacing(1e30), 3,
         "gives a voxel size of [1e+30, 1e+30, 1e+30] mm; expected 0.05 to 50 mm"),
    Case("nifti-spacing-1000mm", "NIfTI", nifti_spacing(1000.0), 3,
         "gives a voxel size of [1000.0, 1000.0, 1000.0] mm"),
    Case("nifti-spacing-0.01mm", "NIfTI", nifti_spacing(0.01), 3,
         "gives a voxel size of [0.01, 0.01, 0.01] mm"),
    Case("nifti-affine-inf", "NIfTI", nifti_affine_inf, 3, "affine (sform or qform) holds NaN"),
    Case("nifti-complex", "NIfTI", nifti_complex, 3, "datatype is complex64 (complex values)"),
    Case("image-kernel-of-400-voxels", "memory budget", nifti_fine_spacing_big_kernel, 3,
         "smoothing sigma 20 mm is 400 voxels"),
    Case("nifti-gzip-under-other-name", "memory budget", nifti_gzip_other_name, 0, ""),
    Case("bitmap-geometry-bare-number", "bitmap", bitmap_geometry_number, 3,
         "geometry.json: holds int"),
    Case("bitmap-dx-text", "bitmap", _geometry("dx_mm", "three", True), 3,
         "dx_mm is 'three'; expected a finite number"),
    Case("bitmap-dx-null", "bitmap", _geometry("dx_mm", None, True), 3,
         "dx_mm is None; expected a finite number"),
    Case("bitmap-dx-list", "bitmap", _geometry("dx_mm", [1, 2], True), 3,
         "dx_mm is [1, 2]; expected a finite number"),
    Case("bitmap-dx-1e-3", "bitmap", _geometry("dx_mm", 1e-3, True), 3,
         "dx_mm gives a voxel size of [0.001] mm"),
    Case("bitmap-dx-boolean", "bitmap", _geometry("dx_mm", True, True), 3,
         "dx_mm is True; expected a finite number"),
    Case("bitmap-window-text", "bitmap", _geometry("window_hu", "wide"), 3,
         "window_hu is 'wide'; expected 2 numbers"),
    Case("bitmap-window-one-value", "bitmap", _geometry("window_hu", [1]), 3,
         "window_hu is [1]; expected 2 numbers"),
    Case("bitmap-window-bare-number", "bitmap", _geometry("window_hu", 5), 3,
         "window_hu is 5; expected 2 numbers"),
    Case("bitmap-window-reversed", "bitmap", _geometry("window_hu", [100, 0]), 3,
         "expected [lo, hi] with lo < hi"),
    Case("bitmap-window-null-value", "bitmap", _geometry("window_hu", [None, 100]), 3,
         "expected 2 finite numbers"),
    Case("bitmap-bits-text", "bitmap", _geometry("bits", "x"), 3,
         "bits is 'x'; expected a finite number"),
    Case("bitmap-bits-null", "bitmap", _geometry("bits", None), 3, "bits is None"),
    Case("bitmap-bits-fraction", "bitmap", _geometry("bits", 12.5), 3,
         "bits is 12.5; expected whole numbers"),
    Case("bitmap-bits-64", "bitmap", _geometry("bits", 64), 3,
         "bits is 64; expected values in 1 .. 32"),
    Case("bitmap-origin-bare-number", "bitmap", _geometry("origin_mm", 5), 3,
         "origin_mm is 5; expected 2 or 3 numbers"),
    Case("bitmap-origin-text-value", "bitmap", _geometry("origin_mm", ["a", 1]), 3,
         "origin_mm is ['a', 1]; expected 2 or 3 finite numbers"),
    Case("bitmap-origin-beyond-10m", "bitmap", _geometry("origin_mm", [1e6, 0, 0]), 3,
         "expected values in -10000 .. 10000"),
    Case("bitmap-affine-text", "bitmap", _geometry("affine", "eye"), 3,
         "affine is 'eye'; expected a 4x4 matrix"),
    Case("bitmap-affine-ragged", "bitmap", _geometry("affine", [[1, 2], [3], [4], [5]]), 3,
         "affine row 0 is [1, 2]; expected 4 numbers"),
    Case("bitmap-affine-null", "bitmap", _geometry("affine", None), 3, "expected a 4x4 matrix"),
    Case("bitmap-affine-last-row", "bitmap", _geometry(
        "affine", [[3, 0, 0, 0], [0, 3, 0, 0], [0, 0, 3, 0], [0, 0, 1, 1]]), 3,
         "affine's last row is [0.0, 0.0, 1.0, 1.0]"),
    Case("bitmap-affine-spacing-1000", "bitmap", _geometry(
        "affine", [[1000, 0, 0, 0], [0, 3, 0, 0], [0, 0, 3, 0], [0, 0, 0, 1]]), 3,
         "affine gives a voxel size of [1000.0, 3.0, 3.0] mm"),
    Case("bitmap-slice-spacing-text", "bitmap", _geometry("slice_spacing_mm", "x"), 3,
         "slice_spacing_mm is 'x'"),
    Case("bitmap-frame-number", "bitmap", _geometry("frame", 5), 3,
         "frame is 5; expected a name"),
    Case("bitmap-index-z-nan", "bitmap", bitmap_index_cell(1, "nan"), 3,
         "z_mm of row 4 is nan; expected finite slice positions"),
    Case("bitmap-index-pixel-1e-3", "bitmap", bitmap_index_cell(2, "0.001"), 3,
         "pixel_mm differs between slices"),
    Case("bitmap-one-slice-12000-square", "memory budget", bitmap_one_huge_slice, 3,
         "slice 5 (slice_0005.png) is 12000x12000 but the others are 42x42"),
    Case("bitmap-stack-over-budget", "memory budget", bitmap_stack_over_budget, 3,
         "sizes from their headers): the header gives 3 x 4000 x 4000"),
    Case("contour-nan-slice-id", "contours/points", contour_nan_slice, 3,
         "slice of row 101 is 'nan'; expected a finite slice number"),
    Case("contour-one-id-over-35mm", "contours/points", contour_one_id_over_35mm, 3,
         "the 320 points of slice 0 do not lie in one plane"),
    Case("contour-200000-slice-ids", "contours/points", contour_200000_slice_ids, 3,
         "200,000 distinct slices; expected at most 4096"),
    Case("contour-beyond-10m", "contours/points", contour_beyond_10m, 3,
         "1 contour point(s) lie beyond 10000 mm"),
    Case("points-1e300", "contours/points", points_far(1e300), 3,
         "1 point(s) lie beyond 10000 mm (10 m) from the origin (first at row 3"),
    Case("points-20-m", "contours/points", points_far(2e4), 3, "1 point(s) lie beyond"),
    Case("points-text-over-budget", "memory budget", points_text_over_budget, 3,
         "text point cloud: the file holds at least 131072 x 3"),
    Case("points-ply-declares-4e9-vertices", "memory budget", points_ply_declares_huge, 3,
         "PLY vertices: the header gives 4000000000 x 3"),
    Case("guidepoints-beyond-10m", "contours/points", guidepoints_beyond_10m, 3,
         "1 guide point(s) lie beyond"),
    Case("mesh-vertex-beyond-10m", "contours/points", mesh_beyond_10m, 3,
         "mesh vertex(s) lie beyond 10000 mm"),
    Case("fifo-format-contour-csv", "paths", fifo("pipe.csv", "--format", "contour_csv"), 3,
         "is not a regular file or folder (a FIFO"),
    Case("fifo-sniffed", "paths", fifo("pipe.nii"), 3, "is not a regular file or folder"),
    Case("model-missing-closed", "model.json", model_edited(_drop("closed")), 3,
         "lacks the field 'closed'"),
    Case("model-missing-frame", "model.json", model_edited(_drop("frame")), 3,
         "lacks the field 'frame'"),
    Case("model-missing-knots", "model.json", model_edited(_drop("knots_v")), 3,
         "lacks the field 'knots_v'"),
    Case("model-radial-missing-z-apex", "model.json", model_edited(_radial_without_z_apex), 3,
         "lacks the field 'z_apex'"),
    Case("model-closed-text", "model.json", model_edited(_set("closed", "no")), 3,
         "model field 'closed' is 'no'; expected true or false"),
    Case("model-degree-text", "model.json", model_edited(_set("degree", "33")), 3,
         "model field 'degree' is '33'; expected two integers 1..5"),
    Case("model-control-points-text", "model.json", model_edited(_set("control_points", "abc")),
         3, "model field 'control_points' is 'abc'"),
    Case("model-knots-nan", "model.json", model_edited(_set("knots_u", [float("nan")] * 12)), 3,
         "model field 'knots_u' holds NaN or inf"),
    Case("model-units-metres", "model.json", model_edited(_set("units", {"length": "m"})), 3,
         "model units {'length': 'm'} are not supported"),
    Case("model-frame-text", "model.json", model_edited(_set("frame", "z")), 3,
         "model field 'frame' is 'z'"),
    Case("model-nested-200000-deep", "model.json",
         model_edited(_set("x", 0), "[" * 200_000 + "]" * 200_000), 3, "nested too deeply"),
    Case("model-a-list", "model.json", model_edited(_set("x", 0), "[1, 2]"), 3,
         "is JSON but not a heartspline model"),
    Case("truth-a-list", "truth.json", truth_beside([1, 2]), 0,
         "truth.json: holds list; expected a JSON object"),
    Case("truth-zero-volume", "truth.json", truth_beside({"surfaces": {"outer": {
        "volume_ml": 0}}}), 0, "surface 'outer' has volume_ml 0; expected volume_ml"),
    Case("truth-missing-volume", "truth.json", truth_beside({"surfaces": {"outer": {
        "lateral_area_cm2": 3}}}), 0, "surface 'outer' has no volume_ml"),
    Case("truth-text-volume", "truth.json", truth_beside({"surfaces": {"outer": {
        "volume_ml": "big"}}}), 0, "surface 'outer' has volume_ml 'big'"),
    Case("truth-text-mass", "truth.json", truth_beside({"surfaces": {}, "lv_mass_g": "x"}), 0,
         "lv_mass_g is 'x'; expected a positive number"),
    Case("truth-not-json", "truth.json", truth_beside("x"), 0, "truth.json: holds str"),
    Case("cli-series-on-nifti", "command line", with_option("nifti", "--series", "3"), 2,
         "--series '3' selects a DICOM series, but"),
    Case("cli-series-on-bitmap-label-map", "command line",
         with_option("bitmap", "--series", "3", "--labels", "acdc"), 2,
         "is read as labelmap (not DICOM)"),
    Case("cli-series-on-points", "command line", with_option("points", "--series", "3"), 2,
         "is read as pointcloud"),
    Case("cli-series-on-sunnybrook", "command line", with_option("sunnybrook", "--series", "3"),
         2, "is read as sunnybrook"),
    Case("cli-labels-on-points", "command line", with_option("points", "--labels", "acdc"), 2,
         "--labels 'acdc' maps label values, but"),
    Case("cli-labels-on-contours", "command line", with_option("contours", "--labels", "ukbb"),
         2, "is read as contour_csv (not a label map)"),
    Case("cli-degree-zero", "command line", with_option("nifti", "--degree", "0,0"), 2,
         "degree=(0, 0) must be 1..5"),
    Case("cli-target-rms-negative", "command line", with_option("nifti", "--target-rms", "-1"),
         2, "target_rms_mm=-1.0 is outside"),
    Case("cli-n-ctrl-5000", "command line", with_option("nifti", "--n-ctrl", "5000,5000"), 2,
         "n_ctrl=(5000, 5000) must be 2..400"),
    Case("cli-mesh-res-20000", "command line", with_option("nifti", "--mesh-res", "20000,20000"),
         2, "mesh_res=(20000, 20000) must be 3..4096"),
    Case("cli-n-slices-1e6", "command line", with_option("nifti", "--n-slices", "1000000"), 2,
         "n_slices=1000000 is outside 3..4096"),
    Case("cli-n-angles-1e6", "command line", with_option("nifti", "--n-angles", "1000000"), 2,
         "n_angles=1000000 is outside 8..4096"),
    Case("cli-mesh-over-budget", "memory budget", with_option("nifti", "--mesh-res", "4096,4096"),
         2, "mesh_res=(4096, 4096) asks for 16,777,216 mesh vertices"),
    Case("cli-rays-over-budget", "memory budget",
         with_option("nifti", "--n-angles", "4096", "--n-slices", "4096"), 2,
         "asks for 16,777,216 edge points"),
    Case("cli-n-ctrl-over-budget", "memory budget",
         with_option("nifti", "--n-ctrl", "400,400", "--memory-budget", "512M"), 2,
         "n_ctrl=(400, 400) asks for 160,000 control points"),
    # issue 13, item 1: an --out that touches an input, as written and through links
    Case("out-is-the-input-folder", "inputs sacred", out_is_the_input_folder, 2,
         "would write over or into the input"),
    Case("out-is-the-input-file", "inputs sacred", out_is_the_input_file, 2,
         "would write over or into the input"),
    Case("out-inside-the-input-folder", "inputs sacred", out_inside_the_input_folder, 2,
         "would write over or into the input"),
    Case("out-holds-an-input-labelmap", "inputs sacred",
         out_holds_an_input_named_like_an_output("labelmap.nii.gz"), 2,
         "would write over or into the input"),
    Case("out-holds-an-input-folder-figures", "inputs sacred",
         out_holds_an_input_named_like_an_output("figures"), 2,
         "would write over or into the input"),
    Case("out-link-inside-the-input", "inputs sacred", out_link_inside_the_input, 2,
         "would write over or into the input"),
    Case("out-link-to-the-input-folder", "inputs sacred", out_link_to_the_input_folder, 2,
         "would write over or into the input"),
    Case("input-through-a-link-out-holds-it", "inputs sacred",
         input_through_a_link_out_holds_it, 2, "would write over or into the input"),
    Case("ef-out-inside-an-input", "inputs sacred", ef_out_inside_an_input, 2,
         "would write over or into the input"),
    Case("ef-out-holds-both-input-folders", "inputs sacred", ef_out_holds_both_inputs, 2,
         "would write over or into the input"),
    Case("ef-out-is-an-input-file", "inputs sacred", ef_out_is_an_input_file, 2,
         "would write over or into the input"),
    Case("batch-out-holds-the-manifest", "inputs sacred",
         batch_layout("out-holds-the-manifest"), 2, "holds the manifest"),
    Case("batch-manifest-named-results-csv", "inputs sacred",
         batch_layout("manifest-named-results-csv"), 2, "holds the manifest"),
    Case("batch-out-is-the-manifest", "inputs sacred", batch_layout("out-is-the-manifest"), 2,
         "is or lies inside the manifest"),
    Case("batch-out-holds-a-study-input", "inputs sacred",
         batch_layout("out-holds-a-study-input"), 2, "holds the input of study p01"),
    Case("batch-out-inside-a-study-input", "inputs sacred",
         batch_layout("out-inside-a-study-input"), 2, "is or lies inside the input of study p01"),
    Case("batch-out-link-to-the-inputs", "inputs sacred",
         batch_layout("out-link-to-the-inputs"), 2, "holds the input of study p01"),
    # links and users' files in the output folder: never written through, never replaced
    Case("fit-figures-is-a-link", "links and users' files", in_out("fit", "figures", link=""),
         2, "figures is a symbolic link (to"),
    Case("ef-ed-folder-is-a-link", "links and users' files", in_out("ef", "ed", link=""), 2,
         "ed is a symbolic link (to"),
    Case("fit-lock-file-is-a-link", "links and users' files",
         in_out("fit", ".heartspline.lock", link="precious.txt"), 2,
         ".heartspline.lock is a symbolic link (to"),
    Case("batch-lock-file-is-a-link", "links and users' files",
         in_out("batch", ".heartspline.lock", link="precious.txt"), 2,
         ".heartspline.lock is a symbolic link (to"),
    Case("view-lock-file-is-a-link", "links and users' files",
         in_out("view", ".heartspline.lock", link="precious.txt"), 2,
         ".heartspline.lock is a symbolic link (to"),
    Case("fit-lock-file-is-a-folder", "links and users' files",
         in_out("fit", ".heartspline.lock", folder=True), 1, "cannot create the lock file"),
    Case("fit-users-model-json", "links and users' files",
         in_out("fit", "model.json", '{"mine": 1}'), 2,
         "model.json exists and was not written by a heartspline run"),
    Case("fit-users-metrics-json", "links and users' files",
         in_out("fit", "metrics.json", '{"mine": 1}'), 2,
         "metrics.json exists and was not written by a heartspline run"),
    Case("fit-users-viewer-html", "links and users' files",
         in_out("fit", "viewer.html", "<html>mine</html>"), 2,
         "viewer.html exists and was not written by a heartspline run"),
    Case("fit-users-file-named-figures", "links and users' files", in_out("fit", "figures"), 2,
         "figures is not a folder"),
    Case("fit-model-json-is-a-link", "links and users' files",
         in_out("fit", "model.json", link="precious.txt"), 2,
         "model.json is a symbolic link (to"),
    Case("ef-users-file-in-ed", "links and users' files",
         in_out("ef", "ed/model.json", '{"mine": 1}'), 2,
         "model.json exists and was not written by a heartspline run"),
    Case("ef-ed-is-a-file", "links and users' files", in_out("ef", "ed"), 2,
         "ed is not a folder"),
    Case("batch-studies-is-a-link", "links and users' files",
         in_out("batch", "studies", link=""), 2, "studies is a link or a file"),
    Case("batch-users-results-csv", "links and users' files",
         in_out("batch", "results.csv", "name,age\nann,41\n"), 2,
         "results.csv is not a batch's results table"),
    Case("batch-users-folder-at-a-study", "links and users' files",
         in_out("batch", "studies/p01/notes.txt"), 2, "studies/p01"),
    Case("view-users-viewer-beside-the-model", "links and users' files",
         view_beside_a_users_viewer, 2,
         "model_viewer.html exists and was not written by 'heartspline view model.json'"),
    Case("view-users-viewer-in-out", "links and users' files",
         in_out("view", "model_viewer.html", "<html>the user's own page</html>"), 2,
         "model_viewer.html exists and was not written by 'heartspline view model.json'"),
    Case("view-viewer-is-a-link", "links and users' files",
         in_out("view", "model_viewer.html", link="precious.txt"), 2,
         "model_viewer.html exists and was not written by 'heartspline view"),
    Case("view-beside-a-fit-keeps-its-viewer", "links and users' files",
         view_into_a_fit_folder, 0, "", after=_viewer_beside_the_fit),
    # issue 13, item 2: one writer per folder
    Case("fit-while-a-fit-holds-the-lock", "one writer", writer("fit"), 1, "is in use by PID",
         during=_holding("fit")),
    Case("ef-while-a-batch-holds-the-lock", "one writer", writer("ef"), 1,
         "is in use by PID", during=_holding("batch")),
    Case("view-while-a-fit-holds-the-lock", "one writer", writer("view"), 1,
         "is in use by PID", during=_holding("fit")),
    Case("batch-while-a-fit-holds-the-lock", "one writer", writer("batch"), 1,
         "is in use by PID", during=_holding("fit")),
    Case("stale-lock-of-this-host", "one writer", with_lock_file({"pid": 2**30}), 0, "",
         after=_folder_is_one_run),
    Case("lock-of-another-host", "one writer",
         with_lock_file({"pid": 2**30, "host": "elsewhere.example"}), 1,
         "in use by PID 1073741824 on elsewhere.example"),
    Case("lock-file-left-empty", "one writer", with_lock_file(""), 0, "",
         after=_folder_is_one_run),
    Case("lock-file-of-garbage", "one writer", with_lock_file("\x00\xff not json"), 0, "",
         after=_folder_is_one_run),
    # issue 13, item 3: whole or absent
    Case("rerun-after-an-interrupted-commit", "whole or absent", after_an_interrupted_commit, 0,
         "", after=_folder_is_one_run),
    Case("rerun-after-a-killed-stage", "whole or absent", after_a_killed_stage, 0, "",
         after=_folder_is_one_run),
    # meshes: fields and the memory budget before parsing
    Case("mesh-stl-1e6-triangles-over-budget", "memory budget", mesh_stl_over_budget, 3,
         "binary STL triangles (3 vertices each): the header gives 1000000 x 3 x 3"),
    Case("mesh-stl-of-zeros-sniffed", "meshes", mesh_stl_sniffed, 3,
         "the points are collinear (or all coincide)"),
    Case("mesh-stl-shorter-than-its-header", "meshes", mesh_stl_truncated, 3,
         "the binary STL header declares 100,000,000 triangles"),
    Case("mesh-obj-size-over-budget", "memory budget", mesh_obj_over_budget, 3,
         "text OBJ vertices: its size"),
    Case("mesh-vtp-declares-1e9-points", "memory budget", vtp(10**9), 3,
         "VTP points: the header gives 1000000000 x 3"),
    Case("mesh-vtk-declares-1e9-points", "memory budget",
         vtk_text("UNSTRUCTURED_GRID", "POINTS 1000000000 float\n0 0 0\n"), 3,
         "VTK points: the header gives 1000000000 x 3"),
    Case("mesh-vtk-dimensions-8e9", "memory budget",
         vtk_text("STRUCTURED_POINTS", "DIMENSIONS 2000 2000 2000\nSPACING 1 1 1\n"), 3,
         "VTK points: the header gives 8000000000 x 3"),
    Case("mesh-ply-declares-2e9-faces", "memory budget", ply_declares_faces, 3,
         "PLY faces: the header gives 2000000000 x 3"),
    Case("mesh-vtk-polydata", "meshes",
         vtk_text("POLYDATA", "POINTS 3 float\n0 0 0 1 0 0 0 1 0\nPOLYGONS 1 4\n3 0 1 2\n"), 3,
         "not a readable VTK mesh (Only VTK"),
    Case("mesh-vtp-no-points", "meshes", vtp(array="<PointData/>"), 3,
         "the VTP file has no Points array"),
    Case("mesh-vtp-big-endian", "meshes", vtp(order="BigEndian"), 3,
         "big-endian VTP is not supported"),
    Case("mesh-vtp-point-type-text", "meshes", vtp(array=(
        '<Points><DataArray type="String" NumberOfComponents="3" format="ascii">a b c'
        '</DataArray></Points>')), 3, "unsupported VTP point type 'String'"),
    Case("mesh-vtp-two-components", "meshes", vtp(array=(
        '<Points><DataArray type="Float32" NumberOfComponents="2" format="ascii">0 0 1 0 0 1'
        '</DataArray></Points>')), 3, "the VTP Points array has 2 components"),
    Case("mesh-vtp-unknown-data-format", "meshes", vtp(array=(
        '<Points><DataArray type="Float32" NumberOfComponents="3" format="hex">00'
        '</DataArray></Points>')), 3, "unknown VTP data format 'hex'"),
    Case("mesh-vtp-text-value", "meshes", vtp(array=(
        '<Points><DataArray type="Float32" NumberOfComponents="3" format="ascii">0 0 zero'
        '</DataArray></Points>')), 3, "not a readable VTP mesh"),
    Case("mesh-obj-nan-vertex", "meshes", mesh_obj_nan_vertex, 3,
         "mesh vertices contain NaN or inf"),
    # point clouds: every field
    Case("points-csv-header-without-xyz", "contours/points",
         points_file("cloud.csv", "a,b,c\n1,2,3\n4,5,6\n", "--format", "pointcloud"), 3,
         "has no x, y, z columns"),
    Case("points-ragged-lines", "contours/points",
         points_file("cloud.xyz", "1 2 3\n4 5 6\n7 8\n", "--format", "pointcloud"), 3,
         "lines have different numbers"),
    Case("points-empty-file", "contours/points",
         points_file("cloud.xyz", "", "--format", "pointcloud"), 3, "the point cloud is empty"),
    Case("points-header-only", "contours/points",
         points_file("cloud.csv", "x,y,z\n", "--format", "pointcloud"), 3,
         "a header but no points"),
    Case("points-npy-damaged-header", "contours/points",
         points_file("cloud.npy", b"\x93NUMPY\x01\x00\x10\x00{'descr': 'x  "), 3,
         "not a readable .npy file: its header is damaged"),
    Case("points-npy-two-columns", "contours/points", points_npy(np.zeros((50, 2))), 3,
         "points must have shape (N, 3); got (50, 2)"),
    Case("points-npy-text", "contours/points", points_npy(np.array([["a", "b", "c"]] * 9)), 3,
         "not a readable .npy array of numbers"),
    Case("points-unknown-suffix", "contours/points",
         points_file("cloud.dat", "1 2 3\n", "--format", "pointcloud"), 3,
         "unknown point-cloud type '.dat'"),
    # contour CSV
    Case("contour-csv-without-z", "contours/points", contour_text("x,y,slice\n1,2,0\n"), 3,
         "a contour CSV needs columns x, y, z"),
    Case("contour-csv-not-utf8", "contours/points",
         contour_text(b"x,y,z,slice\n" + b"1,2,3,0\n" * 4000 + b"\xff\xfe,1,2,0\n"), 3,
         "not a readable UTF-8 CSV"),
    Case("contour-csv-empty-slice-cell", "contours/points",
         contour_text("x,y,z,slice\n1,2,3,0\n1,2,3,\n"), 3,
         "x, y, z and slice must be numbers"),
    Case("contour-csv-header-only", "contours/points", contour_text("x,y,z,slice\n"), 3,
         "no contour points"),
    Case("contour-csv-nan-coordinate", "contours/points",
         contour_text("x,y,z,slice\n1,2,3,0\nnan,2,3,0\n"), 3,
         "1 contour point(s) contain NaN or inf"),
    # biv-me guide points
    Case("guidepoints-no-frameid-column", "contours/points",
         guidepoints("1\t2\t3\tSAX_LV_ENDOCARDIAL\n", "x\ty\tz\tcontour type\n"), 3,
         "expected a biv-me guide-point file with the header"),
    Case("guidepoints-header-only", "contours/points", guidepoints(""), 3,
         "the guide-point file has a header but no points"),
    Case("guidepoints-nan-point", "contours/points", guidepoints(_gp_row(x="nan")), 3,
         "guide points contain NaN or inf"),
    Case("guidepoints-frameid-inf", "contours/points", guidepoints(_gp_row("inf")), 3,
         "frameID of row 10 is 'inf'; expected a whole slice number"),
    Case("guidepoints-frameid-fraction", "contours/points", guidepoints(_gp_row("2.5")), 3,
         "frameID of row 10 is '2.5'"),
    Case("guidepoints-frameid-text", "contours/points", guidepoints(_gp_row("one")), 3,
         "a row is malformed"),
    Case("guidepoints-weight-nan", "contours/points", guidepoints(_gp_row(weight="nan")), 3,
         "weight of row 10 is 'nan'; expected a finite number"),
    Case("guidepoints-short-row", "contours/points",
         guidepoints("1\t2\t3\tSAX_LV_ENDOCARDIAL\n"), 3, "a row is malformed"),
    # Sunnybrook contour files
    Case("sunnybrook-contour-one-column", "contours/points", sunnybrook("10\n30\n40\n"), 3,
         "expected at least 3 finite 'x y' pairs; got shape (3, 1)"),
    Case("sunnybrook-contour-text", "contours/points", sunnybrook("ten ten\n30 10\n30 30\n"), 3,
         "expected one 'x y' pair per line"),
    Case("sunnybrook-contour-two-points", "contours/points", sunnybrook("10 10\n30 10\n"), 3,
         "expected at least 3 finite 'x y' pairs; got shape (2, 2)"),
    Case("sunnybrook-contour-nan", "contours/points", sunnybrook("10 10\nnan 10\n30 30\n"), 3,
         "expected at least 3 finite 'x y' pairs"),
    Case("sunnybrook-contour-beyond-10m", "contours/points",
         sunnybrook("10 10\n1e7 10\n30 30\n"), 3, "contour point(s) lie beyond 10000 mm"),
    Case("sunnybrook-several-cases", "contours/points",
         sunnybrook("10 10\n30 10\n30 30\n10 30\n", several=True), 3,
         "holds the contours of several cases"),
    # model.json: the fields not yet covered
    Case("model-schema-version-2", "model.json", model_edited(_set("schema_version", 2)), 3,
         "model schema version 2 is not supported"),
    Case("model-unknown-kind", "model.json", model_edited(_set("model", "torus")), 3,
         "unknown model kind 'torus'"),
    Case("model-info-a-list", "model.json", model_edited(_set("info", [1])), 3,
         "model field 'info' is '[1]'; expected an object"),
    Case("model-radial-height-negative", "model.json", model_edited(_radial(height=-5.0)), 3,
         "model field 'height' is -5.0; expected a positive height"),
    Case("model-radial-z-apex-text", "model.json", model_edited(_radial(z_apex="low")), 3,
         "model field 'z_apex' is 'low'; expected a finite number"),
    Case("model-control-points-flat", "model.json",
         model_edited(_set("control_points", [1.0, 2.0, 3.0])), 3,
         "model field 'control_points' has shape (3,)"),
    Case("model-degree-boolean", "model.json", model_edited(_set("degree", [True, 3])), 3,
         "model field 'degree' is [True, 3]; expected two integers 1..5"),
    Case("model-not-utf8", "model.json", model_bytes(b'{"model": "\xff\xfe"}'), 3,
         "is not a text (UTF-8 JSON) file"),
    Case("model-container-schema-9", "model.json",
         model_edited(_set("x", 0), _container(9, {})), 3,
         "model container schema version 9 is not supported"),
    Case("model-container-no-surfaces", "model.json",
         model_edited(_set("x", 0), _container(1, {})), 3,
         "the model container holds no 'surfaces'"),
]


# -- the checks ----------------------------------------------------------------------------
def digest(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root`` (relative path -> hex digest; a link: its target).

    Links are recorded, not followed: a case that puts a link in the output folder checks
    that the link and the user's files it points to are both as they were.
    """
    if not root.exists():
        return {}
    found: dict[str, str] = {}
    for p in sorted(root.rglob("*")):
        rel = str(p.relative_to(root))
        if p.is_symlink():
            found[rel] = "link to " + os.readlink(p)
        elif p.is_file():
            h = hashlib.sha256()
            with open(p, "rb") as fh:
                for block in iter(lambda: fh.read(1 << 22), b""):
                    h.update(block)
            found[rel] = h.hexdigest()
    return found


def parse_output(path: Path) -> None:
    """Load one output file in full by its kind; raise if it is damaged or unknown."""
    name = path.name.lower()
    if name.endswith(".json"):
        json.loads(path.read_text(encoding="utf-8"))
    elif name.endswith(".stl"):
        import trimesh

        mesh = trimesh.load(str(path), file_type="stl", process=False)
        assert len(mesh.faces) > 0 and np.all(np.isfinite(mesh.vertices))
    elif name.endswith(".vtp"):
        raw = path.read_bytes()
        assert raw.startswith(b"<?xml") and raw.rstrip().endswith(b"</VTKFile>")
    elif name.endswith(".html"):
        assert path.read_text(encoding="utf-8").rstrip().lower().endswith("</html>")
    elif name.endswith(".png"):
        assert iio.imread(path).size > 0
    elif name.endswith(".svg"):
        ET.parse(path)
    elif name.endswith((".nii", ".nii.gz")):
        import nibabel as nib

        assert np.all(np.isfinite(nib.load(str(path)).get_fdata()))
    elif name.endswith(".dcm"):
        import pydicom

        assert pydicom.dcmread(path).pixel_array.size > 0
    elif name.endswith(".igs"):  # fixed 80-column records ending in the Terminate section
        lines = path.read_text(encoding="ascii").splitlines()
        assert all(len(line) == 80 for line in lines) and lines[-1][72] == "T"
    else:
        raise AssertionError(f"unexpected output {path}")


def check_outputs(root: Path, exclude: Path, before: dict[str, str] | None = None) -> int:
    """No temporary file left; every file under a final name parses. Returns the count.

    Files that were there before the command, unchanged (``before``: :func:`digest` of
    ``root``), are the user's, not outputs: they are only required to be unchanged.
    """
    before = before or {}
    now = digest(root)
    files = [p for p in root.rglob("*") if p.is_file() and not p.is_symlink()
             and exclude not in p.parents
             and now.get(str(p.relative_to(root))) != before.get(str(p.relative_to(root)))]
    leftovers = [p for p in files if p.name.startswith(".")
                 or any(m in p.name for m in TEMP_MARKERS)]
    assert not leftovers, f"temporary files left behind: {leftovers}"
    for p in files:
        parse_output(p)
    return len(files)


def _params() -> list[Any]:
    return [pytest.param(c, id=c.id, marks=[pytest.mark.xfail(strict=True, reason=c.known)]
                         if c.known else []) for c in CASES]


@pytest.mark.parametrize("case", _params())
def test_catalogue(case: Case, base: Base, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                   capsys: pytest.CaptureFixture[str], record_property: Any) -> None:
    record_property("category", case.category)
    record_property("expected_exit_code", case.code)
    record_property("known_defect", case.known or "")
    argv = case.build(tmp_path, base)
    inputs = tmp_path / "in"
    before = digest(inputs)
    everything = digest(tmp_path)
    capsys.readouterr()
    with monkeypatch.context() as mp, contextlib.ExitStack() as held:
        if case.patch is not None:
            case.patch(mp)
        if case.during is not None:
            held.enter_context(case.during(tmp_path))
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse: usage errors
            code = int(exc.code or 0)
    err = capsys.readouterr().err
    assert code == case.code, err
    assert case.fragment.lower() in err.lower(), err
    if code not in (0, 2):
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("heartspline: error: "), err
    assert digest(inputs) == before, "an input file changed"
    if code in (1, 2):  # refused (usage, a busy folder): nothing anywhere changed at all
        assert digest(tmp_path) == everything, "a refused command changed a file"
    n_out = check_outputs(tmp_path, exclude=inputs, before=everything)
    if code == 0:  # the phantom fitted through an awkward path: the right answer too
        out = next(tmp_path.joinpath("out").rglob("metrics.json"))
        volume = json.loads(out.read_text())["volume_ml"]
        assert abs(volume / base.volume_ml - 1) < 0.03
    if case.after is not None:
        case.after(tmp_path)
    record_property("exit_code", code)
    record_property("inputs", len(before))
    record_property("outputs_checked", n_out)


def test_catalogue_covers_every_category_with_200_cases() -> None:
    cats = {c.category for c in CASES}
    assert len(CASES) >= 200 and len({c.id for c in CASES}) == len(CASES)
    assert {"DICOM", "NIfTI", "bitmap", "label map", "contours/points", "paths",
            "output faults", "command line", "memory budget", "extraction", "model.json",
            "truth.json", "meshes", "inputs sacred", "links and users' files", "one writer",
            "whole or absent"} <= cats
    assert all(c.fragment for c in CASES if c.code != 0), "every refusal names its words"


# -- a killed process --------------------------------------------------------------------
_COMMAND = ("import sys; from heartspline.cli import main; sys.exit(main(sys.argv[1:]))")


@pytest.mark.parametrize("stage", ["writing meshes", "drawing figures"])
def test_sigkill_mid_write_leaves_no_half_written_file(stage: str, base: Base, tmp_path: Path,
                                                       record_property: Any) -> None:
    src = _copy(base, "image.nii.gz", tmp_path)
    before = digest(tmp_path / "in")
    out = tmp_path / "out"
    argv = ["fit", str(src), "--out", str(out), "--verbose", "--n-angles", "24",
            "--n-ctrl", "12,8", "--mesh-res", "160,80"]
    proc = subprocess.Popen([sys.executable, "-c", _COMMAND, *argv], stderr=subprocess.PIPE,
                            stdout=subprocess.DEVNULL, text=True)
    assert proc.stderr is not None
    seen = []
    for line in proc.stderr:  # progress lines, one per stage
        seen.append(line)
        if stage in line:
            proc.send_signal(signal.SIGKILL)
            break
    proc.wait(timeout=120)
    assert proc.returncode == -signal.SIGKILL, "".join(seen)
    assert digest(tmp_path / "in") == before
    finals = [p for p in out.rglob("*") if p.is_file() and not p.name.startswith(".")]
    for p in finals:  # whatever is under a final name is whole
        parse_output(p)
    assert not (out / "metrics.json").exists()  # written last: its absence says "incomplete"
    # a rerun into the same folder completes and replaces everything
    assert main(["fit", str(src), "--out", str(out), *FAST]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert abs(metrics["volume_ml"] / base.volume_ml - 1) < 0.03
    record_property("category", "killed process")
    record_property("final_files_checked", len(finals))
    record_property("stale_temp_files", len([p for p in out.rglob(".*") if p.is_file()]))
