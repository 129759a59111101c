"""NIfTI-1/2 images (.nii, .nii.gz) -> Volume, keeping the file's affine (RAS mm)."""

from __future__ import annotations

import gzip
import io
import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from heartspline.errors import DependencyError, InputError, ReaderError
from heartspline.imaging.budget import check_budget
from heartspline.imaging.readers._common import check_spacing, head_bytes
from heartspline.imaging.volume import Volume

__all__ = ["header_shape", "is_float_3d_nifti", "is_integer_nifti", "middle_plane",
           "open_image", "read_nifti", "sniff"]

_TIME_TO_MS = {"sec": 1000.0, "msec": 1.0, "usec": 1e-3}
_HEADER_BYTES = 348  # NIfTI-1; the data start at vox_offset >= 352


def _magic(path: Path) -> bytes:
    """Bytes 344..348 of the (decompressed) header: the NIfTI-1 magic."""
    head = head_bytes(path, 2)
    if head == b"\x1f\x8b":
        try:
            with gzip.open(path, "rb") as fh:
                return fh.read(348)[344:348]
        except (OSError, EOFError):
            return b""
    return head_bytes(path, 348)[344:348]


def sniff(path: str | Path) -> bool:
    """Tell whether ``path`` is NIfTI: magic ``n+1`` (gzipped or not), or a .nii[.gz] name."""
    p = Path(path)
    if not p.is_file():
        return False
    if _magic(p) in (b"n+1\x00", b"ni1\x00"):
        return True
    return p.name.lower().endswith((".nii", ".nii.gz"))


def _load(path: Path) -> Any:
    try:
        import nibabel as nib
    except ImportError as exc:  # pragma: no cover - nibabel is a core dependency
        raise DependencyError("reading NIfTI needs nibabel: pip install nibabel") from exc
    if not path.is_file():
        raise ReaderError(f"{path}: no such file; expected a .nii or .nii.gz file")
    # nibabel logs its header fixes ("setting 0 dims to 1"); the checks below judge the
    # raw header and say what is wrong in one error, so its log stays quiet.
    quiet = logging.getLogger("nibabel.global")
    level = quiet.level
    quiet.setLevel(logging.ERROR)
    try:
        if path.name.lower().endswith((".nii", ".nii.gz")):
            return nib.load(str(path))
        # sniffed by content under another name: nibabel picks its loader by suffix
        return nib.Nifti1Image.from_bytes(_declared_bytes(path, nib.Nifti1Header))
    except InputError:
        raise
    except Exception as exc:  # nibabel raises many types for a damaged file
        raise ReaderError(f"{path}: not a readable NIfTI image ({exc}); expected a .nii or "
                          ".nii.gz file with a valid header") from exc
    finally:
        quiet.setLevel(level)


def _declared_bytes(path: Path, header_class: Any) -> bytes:
    """The header and the image data it declares, never more (gzip inflated as it streams).

    A gzip file under a name without ``.nii.gz`` is read by content; inflating it whole
    first would let a small file claim gigabytes, so the header is read first, the
    declared size is checked against the memory budget, and only that many bytes are
    inflated.
    """
    opener: Any = gzip.open if head_bytes(path, 2) == b"\x1f\x8b" else open
    with opener(path, "rb") as fh:
        head = fh.read(_HEADER_BYTES)
        hdr = header_class.from_fileobj(io.BytesIO(head), check=False)
        shape = [max(int(d), 1) for d in hdr.get_data_shape()]
        offset = max(int(hdr["vox_offset"]), _HEADER_BYTES + 4)
        n_bytes = offset + math.prod(shape) * hdr.get_data_dtype().itemsize
        check_budget((n_bytes,), np.uint8, f"{path}: NIfTI file (header and the data it "
                     "declares)")
        return bytes(head + fh.read(n_bytes - _HEADER_BYTES))


def _raw_header(path: Path, header: Any) -> Any:
    """The header as stored, without nibabel's fixes (which set a zero pixdim to 1)."""
    opener = gzip.open if head_bytes(path, 2) == b"\x1f\x8b" else open
    try:
        with opener(path, "rb") as fh:
            return type(header).from_fileobj(fh, check=False)
    except Exception as exc:  # the same bytes nibabel has just read; damaged after all
        raise ReaderError(f"{path}: the NIfTI header cannot be read ({exc})") from exc


def _check_geometry(p: Path, img: Any) -> None:
    """Refuse a non-finite affine and voxel sizes outside 0.05 .. 50 mm."""
    affine = np.asarray(img.affine, dtype=float)
    if not np.all(np.isfinite(affine)):
        raise ReaderError(f"{p}: the header's affine (sform or qform) holds NaN or inf: "
                          f"{affine.round(4).tolist()}; expected a finite voxel-to-world map; "
                          "fix the header's srow_x/y/z or quatern fields")
    check_spacing(np.linalg.norm(affine[:3, :3], axis=0), str(p),
                  "the header's affine (pixdim / sform)")


def is_integer_nifti(path: str | Path) -> bool:
    """Tell whether a NIfTI file stores unscaled integers (a label-map candidate)."""
    p = Path(path)
    if not sniff(p):
        return False
    hdr = _load(p).header
    slope, inter = hdr.get_slope_inter()
    return bool(np.issubdtype(hdr.get_data_dtype(), np.integer)
                and slope in (None, 1.0) and inter in (None, 0.0))


def open_image(path: str | Path) -> Any:
    """The nibabel image of a NIfTI file, whatever its name; no voxel is read yet.

    Raises
    ------
    ReaderError
        Not a readable NIfTI file.
    """
    return _load(Path(path))


def header_shape(path: str | Path) -> tuple[int, ...]:
    """The image's shape (x, y, z[, t]) from its header alone, trailing singletons dropped.

    Raises
    ------
    ReaderError
        Not a readable NIfTI file.
    """
    shape = [int(s) for s in _load(Path(path)).shape]
    while len(shape) > 3 and shape[-1] == 1:
        shape.pop()
    return tuple(shape)


def is_float_3d_nifti(path: str | Path) -> bool:
    """Tell whether a NIfTI file is one 3-D volume of floats (or scaled integers).

    A label map saved as float (some ACDC exports) is one; the header alone is read.
    """
    p = Path(path)
    return sniff(p) and len(header_shape(p)) == 3 and not is_integer_nifti(p)


def middle_plane(path: str | Path) -> np.ndarray:
    """The middle plane along the file's third axis (x, y), scaled: a cheap sample.

    Raises
    ------
    ReaderError
        Not a readable NIfTI file.
    """
    img = _load(Path(path))
    return np.asarray(img.dataobj[:, :, int(img.shape[2]) // 2], dtype=np.float64)


def read_nifti(path: str | Path) -> Volume:
    """Read a 3-D or 4-D NIfTI image.

    Parameters
    ----------
    path : str or Path
        A ``.nii`` or ``.nii.gz`` file.

    Returns
    -------
    Volume
        ``data`` (z, y, x) or (t, z, y, x): nibabel's (x, y, z[, t]) array transposed.
        Unscaled integer files keep their integer dtype; scaled or float files become
        float32. ``affine`` is the file's best affine (sform, else qform), which maps
        (column, row, slice) = nibabel's (i, j, k) to RAS mm, so it is kept unchanged.
        For 4-D files, ``trigger_times_ms`` is ``t * pixdim[4]`` converted to ms; None
        where the step is 0 (not recorded) or its unit unknown (``xyzt_units``), so no
        time is reported that the file does not give.

    Raises
    ------
    ReaderError
        An unreadable file, a dimension other than 3 or 4 (after dropping trailing
        singleton axes), truncated image data, or NaN/inf voxels.
    InputError
        The header's size exceeds the memory budget (:mod:`heartspline.imaging.budget`);
        refused before any voxel is read.
    """
    p = Path(path)
    img = _load(p)
    shape = tuple(int(s) for s in img.shape)
    while len(shape) > 3 and shape[-1] == 1:
        shape = shape[:-1]
    if len(shape) not in (3, 4):
        raise ReaderError(f"{p}: NIfTI image has shape {img.shape}; expected 3-D (x, y, z) or "
                          "4-D (x, y, z, t)")
    hdr = img.header
    raw = _raw_header(p, hdr)  # as in the file: nibabel's checks turn a zero pixdim into 1
    zooms = np.asarray(raw["pixdim"][1:4], dtype=float)
    if int(raw["sform_code"]) == 0 and not np.all(np.isfinite(zooms) & (zooms > 0)):
        # without an sform the affine comes from pixdim, where nibabel turns 0 into 1 mm
        raise ReaderError(f"{p}: the header gives the voxel size pixdim[1:4] = "
                          f"{zooms.tolist()} mm and no sform; expected positive sizes, found "
                          "a zero voxel spacing (or a negative / non-finite one); fix the "
                          "header (e.g. nibabel's header.set_zooms) with the true spacing")
    _check_geometry(p, img)
    stored = hdr.get_data_dtype()
    if stored.kind == "c" or stored.fields is not None:
        kind = "complex" if stored.kind == "c" else "RGB"
        raise ReaderError(f"{p}: NIfTI datatype is {stored} ({kind} values); expected "
                          "real scalar voxels (integers or floats); save "
                          "the magnitude (or one channel) as a real image")
    slope, inter = hdr.get_slope_inter()
    unscaled = slope in (None, 1.0) and inter in (None, 0.0)
    integer = unscaled and np.issubdtype(hdr.get_data_dtype(), np.integer)
    # decoded array + its (z, y, x) copy, checked from the header before any data is read
    check_budget(shape, hdr.get_data_dtype() if integer else np.float32,
                 f"{p}: NIfTI image", copies=2)
    try:
        arr = (np.asanyarray(img.dataobj) if integer
               else np.asarray(img.get_fdata(dtype=np.float32))).reshape(shape)
    except Exception as exc:  # nibabel/gzip/zlib raise many types for damaged data
        raise ReaderError(f"{p}: the header is readable but the image data is not ({exc}); "
                          f"expected {int(np.prod(shape)):,} values of "
                          f"{hdr.get_data_dtype()}; the file is truncated or damaged, copy "
                          "it again from the source") from exc
    if np.issubdtype(arr.dtype, np.floating) and not np.all(np.isfinite(arr)):
        n_bad = int(np.count_nonzero(~np.isfinite(arr)))
        raise ReaderError(f"{p}: {n_bad} voxel(s) are NaN or inf; expected finite values; "
                          "replace them (e.g. with the background value) before reading")
    data = np.ascontiguousarray(arr.transpose(tuple(range(arr.ndim))[::-1]))
    times = None
    if data.ndim == 4:
        t_unit = hdr.get_xyzt_units()[1]
        step = float(hdr["pixdim"][4])
        if not (math.isfinite(step) and step >= 0):
            raise ReaderError(f"{p}: the header gives the time step pixdim[4] = "
                              f"{step!r}; expected a finite step >= 0 (0: not recorded)")
        if step > 0 and t_unit in _TIME_TO_MS:
            times = np.arange(data.shape[0], dtype=np.float64) * step * _TIME_TO_MS[t_unit]
    meta = {"source": str(p), "reader": "nifti", "world_frame": "RAS",
            "description": hdr["descrip"].tobytes().rstrip(b"\x00").decode("latin-1")}
    return Volume(data=data, affine=np.asarray(img.affine, dtype=float),
                  trigger_times_ms=times, meta=meta)
