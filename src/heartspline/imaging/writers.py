"""Write Volumes as NIfTI, DICOM series and bitmap stacks that the readers read back.

Every writer is atomic: a file goes to a temporary name in the target folder and is
renamed into place; a folder is filled under a temporary name next to the target and
renamed as a whole, so a reader never sees half an output.
"""

from __future__ import annotations

import csv
import gzip
import json
from pathlib import Path
from typing import Any

import numpy as np

from heartspline._atomic import atomic_folder, atomic_open, atomic_path
from heartspline._typing import FloatArray
from heartspline.errors import InputError, OutputError
from heartspline.imaging.volume import Volume

__all__ = ["write_bitmap_stack", "write_dicom_series", "write_nifti"]

_LPS_RAS = np.diag([-1.0, -1.0, 1.0, 1.0])  # its own inverse
_SOP_CLASS = {"CT": "1.2.840.10008.5.1.4.1.1.2", "MR": "1.2.840.10008.5.1.4.1.1.4"}
_INT16 = (-32768, 32767)


def _world_affine(volume: Volume, target_frame: str) -> FloatArray:
    """Return the affine in the frame a format expects (RAS for NIfTI, LPS for DICOM)."""
    frame = volume.meta.get("world_frame")
    if frame in ("LPS", "RAS") and frame != target_frame:
        return _LPS_RAS @ volume.affine
    return volume.affine


def write_nifti(volume: Volume, path: str | Path) -> Path:
    """Write a Volume as NIfTI-1 (``.nii`` or ``.nii.gz``, compressed by the name).

    Parameters
    ----------
    volume : Volume
        3-D or 4-D; its array is transposed to nibabel's (x, y, z[, t]). A volume read
        from DICOM (``meta["world_frame"] == "LPS"``) has its affine turned to RAS.
    path : str or Path
        Target file; its name must end in ``.nii`` or ``.nii.gz``.

    Returns
    -------
    Path
        The file written. Integer data keeps its dtype; other data is written float32.
        For 4-D volumes ``pixdim[4]`` is the mean phase step of ``trigger_times_ms`` (ms),
        0 (not recorded) without them.

    Notes
    -----
    The dtypes of :data:`_NIFTI_CODES` are written by :func:`_nifti1_bytes` without
    importing nibabel (0.1 s, and pydicom with it): the same bytes as nibabel's
    ``Nifti1Image`` with qform and sform code 1 and mm / ms units, gzip'd as nibabel
    does (level 1, no name, mtime 0); ``tests/test_writers_roundtrip.py`` holds the two
    to byte equality. Other dtypes go through nibabel.
    """
    path = Path(path)
    if not path.name.lower().endswith((".nii", ".nii.gz")):
        raise InputError(f"{path}: a NIfTI file name must end in .nii or .nii.gz")
    data = np.asarray(volume.data)
    if not np.issubdtype(data.dtype, np.integer) and data.dtype != np.bool_:
        data = data.astype(np.float32)
    elif data.dtype == np.bool_:
        data = data.astype(np.uint8)
    affine = _world_affine(volume, "RAS")
    dt = 0.0
    if data.ndim == 4:
        times = volume.trigger_times_ms
        dt = float(np.mean(np.diff(times))) if times is not None and len(times) > 1 else 0.0
    if data.dtype.newbyteorder("<") in _NIFTI_CODES and data.ndim in (3, 4):
        with atomic_open(path, "wb") as fh:
            if path.name.lower().endswith(".gz"):
                with gzip.GzipFile(filename="", mode="wb", fileobj=fh, compresslevel=1,
                                   mtime=0) as gz:
                    _write_nifti1(gz, data, affine, dt)
            else:
                _write_nifti1(fh, data, affine, dt)
        return path
    _write_nifti_nibabel(data, affine, dt, path)
    return path


#: NumPy dtype -> (NIfTI-1 datatype code, bits per voxel) written without nibabel.
_NIFTI_CODES = {np.dtype("<u1"): (2, 8), np.dtype("<i2"): (4, 16), np.dtype("<i4"): (8, 32),
                np.dtype("<f4"): (16, 32), np.dtype("<i1"): (256, 8),
                np.dtype("<u2"): (512, 16), np.dtype("<u4"): (768, 32)}

#: The NIfTI-1 header (348 bytes, little endian), field by field as the standard lists it.
_NIFTI1_HEADER = np.dtype([
    ("sizeof_hdr", "<i4"), ("data_type", "S10"), ("db_name", "S18"), ("extents", "<i4"),
    ("session_error", "<i2"), ("regular", "S1"), ("dim_info", "u1"), ("dim", "<i2", (8,)),
    ("intent_p", "<f4", (3,)), ("intent_code", "<i2"), ("datatype", "<i2"),
    ("bitpix", "<i2"), ("slice_start", "<i2"), ("pixdim", "<f4", (8,)),
    ("vox_offset", "<f4"), ("scl_slope", "<f4"), ("scl_inter", "<f4"),
    ("slice_end", "<i2"), ("slice_code", "u1"), ("xyzt_units", "u1"), ("cal_max", "<f4"),
    ("cal_min", "<f4"), ("slice_duration", "<f4"), ("toffset", "<f4"), ("glmax", "<i4"),
    ("glmin", "<i4"), ("descrip", "S80"), ("aux_file", "S24"), ("qform_code", "<i2"),
    ("sform_code", "<i2"), ("quatern", "<f4", (3,)), ("qoffset", "<f4", (3,)),
    ("srow", "<f4", (3, 4)), ("intent_name", "S16"), ("magic", "S4"),
])
_NIFTI_MM_MS = 2 | 16  # xyzt_units: NIFTI_UNITS_MM | NIFTI_UNITS_MSEC


def _quaternion(rotation: FloatArray) -> FloatArray:
    """Unit quaternion (w, x, y, z), w >= 0, of a 3 x 3 rotation (nibabel's mat2quat).

    Bar-Itzhack's method: the eigenvector of the largest eigenvalue of a symmetric 4 x 4
    matrix, computed with the same operations as nibabel so the header bits agree.
    """
    qxx, qyx, qzx, qxy, qyy, qzy, qxz, qyz, qzz = rotation.flat
    k = np.array([[qxx - qyy - qzz, 0, 0, 0],
                  [qyx + qxy, qyy - qxx - qzz, 0, 0],
                  [qzx + qxz, qzy + qyz, qzz - qxx - qyy, 0],
                  [qyz - qzy, qzx - qxz, qxy - qyx, qxx + qyy + qzz]]) / 3.0
    vals, vecs = np.linalg.eigh(k)
    q = vecs[[3, 0, 1, 2], np.argmax(vals)]
    return -q if q[0] < 0 else q


def _nifti1_header(shape: tuple[int, ...], dtype: np.dtype, affine: FloatArray,
                   dt_ms: float) -> bytes:
    """The 348-byte header and the empty extension flag of a single-file NIfTI-1.

    ``shape`` is nibabel's (x, y, z[, t]); the qform is the affine's rotation (the
    closest orthogonal one, by polar decomposition), zooms and offset, with
    ``pixdim[0]`` the sign of its determinant, as nibabel's ``set_qform`` writes it.
    """
    hdr = np.zeros((), dtype=_NIFTI1_HEADER)
    code, bitpix = _NIFTI_CODES[dtype.newbyteorder("<")]
    hdr["sizeof_hdr"], hdr["datatype"], hdr["bitpix"] = 348, code, bitpix
    hdr["dim"] = [len(shape), *shape, *([1] * (7 - len(shape)))]
    rzs = affine[:3, :3]
    zooms = np.sqrt(np.sum(rzs * rzs, axis=0))
    rot = rzs / zooms
    qfac = 1 if np.linalg.det(rot) > 0 else -1
    if qfac < 0:
        rot[:, -1] *= -1
    p, _, qs = np.linalg.svd(rot)
    pixdim = np.ones(8)
    pixdim[0], pixdim[1:4] = qfac, zooms
    if len(shape) == 4:
        pixdim[4] = dt_ms
    hdr["pixdim"] = pixdim
    hdr["vox_offset"], hdr["scl_slope"], hdr["scl_inter"] = 352, 1.0, 0.0
    hdr["xyzt_units"], hdr["qform_code"], hdr["sform_code"] = _NIFTI_MM_MS, 1, 1
    hdr["quatern"] = _quaternion(np.dot(p, qs))[1:]
    hdr["qoffset"] = affine[:3, 3]
    hdr["srow"] = affine[:3]
    hdr["magic"] = b"n+1"
    return hdr.tobytes() + bytes(4)


def _write_nifti1(fh: Any, data: np.ndarray, affine: FloatArray, dt_ms: float) -> None:
    """Write header and voxels; ``data`` is ([t,] z, y, x), so its C order is NIfTI's."""
    shape = data.shape[::-1]
    fh.write(_nifti1_header(shape, data.dtype, affine, dt_ms))
    fh.write(np.ascontiguousarray(data, dtype=data.dtype.newbyteorder("<")).tobytes())


def _write_nifti_nibabel(data: np.ndarray, affine: FloatArray, dt_ms: float,
                         path: Path) -> None:
    """Write with nibabel: the dtypes :func:`_write_nifti1` does not cover."""
    import nibabel as nib

    arr = data.transpose(tuple(range(data.ndim))[::-1])
    img = nib.Nifti1Image(arr, affine)
    img.set_qform(affine, code=1)
    img.set_sform(affine, code=1)
    img.header.set_xyzt_units("mm", "msec")
    if data.ndim == 4:
        img.header["pixdim"][4] = dt_ms
    with atomic_path(path) as tmp:
        nib.save(img, str(tmp))


def _int16_scaling(data: np.ndarray, rescale: bool) -> tuple[float, float]:
    """(slope, intercept) so that data = stored * slope + intercept with int16 stored."""
    lo, hi = float(data.min()), float(data.max())
    integral = np.issubdtype(data.dtype, np.integer) or np.array_equal(data, np.round(data))
    if integral and lo >= _INT16[0] and hi <= _INT16[1]:
        return 1.0, 0.0
    if not rescale:
        raise InputError(f"values span [{lo:g}, {hi:g}] and are not all int16 integers; "
                         "pass rescale=True to store them with RescaleSlope/Intercept")
    slope = (hi - lo) / 65534.0 if hi > lo else 1.0
    return slope, (hi + lo) / 2.0


def write_dicom_series(volume: Volume, folder: str | Path, *, modality: str = "CT",
                       series_description: str = "heartspline",
                       rescale: bool = True) -> Path:
    """Write a Volume as a DICOM series, one single-frame file per slice (and phase).

    Parameters
    ----------
    volume : Volume
        3-D, or 4-D cine (one file per phase and slice, TriggerTime from
        ``trigger_times_ms``). The affine may be oblique but its two in-plane columns must
        be orthogonal (DICOM cannot store shear). A volume read from NIfTI
        (``meta["world_frame"] == "RAS"``) has its affine turned to LPS.
    folder : str or Path
        New (or empty) output folder.
    modality : str
        ``"CT"`` or ``"MR"`` (sets the SOP class).
    series_description : str
        SeriesDescription.
    rescale : bool
        Store non-integer values as int16 with RescaleSlope/Intercept (quantisation error
        at most slope / 2). With ``False`` values must be int16 integers.

    Returns
    -------
    Path
        The folder, holding ``slice_KKKK.dcm`` (3-D) or ``phase_TT_slice_KKKK.dcm`` (4-D).
    """
    from pydicom.dataset import FileDataset, FileMetaDataset
    from pydicom.uid import UID, ExplicitVRLittleEndian, generate_uid
    from pydicom.valuerep import format_number_as_ds

    def ds_(values: Any) -> list[str]:
        return [format_number_as_ds(float(v)) for v in np.atleast_1d(values)]

    if modality not in _SOP_CLASS:
        raise InputError(f"modality {modality!r} is not supported; expected one of "
                         f"{sorted(_SOP_CLASS)}")
    affine = _world_affine(volume, "LPS")
    a = affine[:3, :3]
    dx, dy, dz = (float(np.linalg.norm(a[:, i])) for i in range(3))
    row_dir, col_dir = a[:, 0] / dx, a[:, 1] / dy
    if abs(row_dir @ col_dir) > 1e-6:
        raise InputError("the affine's row and column directions are not orthogonal "
                         f"(cosine {row_dir @ col_dir:.3g}); DICOM cannot store sheared pixels; "
                         "resample the volume first")
    data4 = np.asarray(volume.data)
    data4 = data4[None] if data4.ndim == 3 else data4
    if not np.all(np.isfinite(data4)):
        raise InputError("volume holds NaN or inf; DICOM stores integers only")
    slope, intercept = _int16_scaling(data4, rescale)
    stored = np.clip(np.round((data4.astype(np.float64) - intercept) / slope), *_INT16)
    stored = stored.astype(np.int16)
    n_t, n_z = data4.shape[:2]
    times = volume.trigger_times_ms
    study, series, frame_ref = generate_uid(), generate_uid(), generate_uid()
    sop_class = UID(_SOP_CLASS[modality])
    with atomic_folder(Path(folder)) as tmp:
        for t in range(n_t):
            for k in range(n_z):
                meta = FileMetaDataset()
                meta.MediaStorageSOPClassUID = sop_class
                meta.MediaStorageSOPInstanceUID = generate_uid()
                meta.TransferSyntaxUID = ExplicitVRLittleEndian
                name = f"slice_{k:04d}.dcm" if volume.data.ndim == 3 else \
                    f"phase_{t:02d}_slice_{k:04d}.dcm"
                ds = FileDataset(name, {}, file_meta=meta, preamble=b"\0" * 128)
                ds.SOPClassUID = sop_class
                ds.SOPInstanceUID = meta.MediaStorageSOPInstanceUID
                ds.StudyInstanceUID, ds.SeriesInstanceUID = study, series
                ds.FrameOfReferenceUID = frame_ref
                ds.Modality = modality
                ds.SeriesDescription = series_description
                ds.SeriesNumber = 1
                ds.InstanceNumber = t * n_z + k + 1
                ds.PatientName, ds.PatientID = "phantom", "phantom"
                ds.ImagePositionPatient = ds_(affine[:3, :3] @ [0, 0, k] + affine[:3, 3])
                ds.ImageOrientationPatient = ds_(np.concatenate([row_dir, col_dir]))
                ds.PixelSpacing = ds_([dy, dx])
                ds.SliceThickness = ds_(dz)[0]
                ds.SpacingBetweenSlices = ds_(dz)[0]
                if n_t > 1:
                    ds.TriggerTime = ds_(times[t] if times is not None else t)[0]
                    ds.CardiacNumberOfImages = n_t
                ds.Rows, ds.Columns = stored.shape[2], stored.shape[3]
                ds.SamplesPerPixel = 1
                ds.PhotometricInterpretation = "MONOCHROME2"
                ds.BitsAllocated, ds.BitsStored, ds.HighBit = 16, 16, 15
                ds.PixelRepresentation = 1
                ds.RescaleSlope, ds.RescaleIntercept = ds_(slope)[0], ds_(intercept)[0]
                ds.PixelData = np.ascontiguousarray(stored[t, k]).tobytes()
                try:
                    ds.save_as(tmp / name, enforce_file_format=True)
                except (OSError, ValueError) as exc:
                    raise OutputError(f"cannot write {Path(folder) / name}: {exc}") from exc
    return Path(folder)


def write_bitmap_stack(volume: Volume, folder: str | Path, *,
                       window: tuple[float, float] = (-1024.0, 3071.0)) -> Path:
    """Write a 3-D Volume as 16-bit PNG slices with ``index.csv`` and ``geometry.json``.

    Parameters
    ----------
    volume : Volume
        3-D (write one phase of a cine with ``volume.phase(t)``).
    folder : str or Path
        New (or empty) output folder.
    window : (lo, hi)
        HU mapped to 0 .. 65535 (values outside are clipped); geometry.json records it
        so :func:`~heartspline.imaging.readers.read_bitmap` maps values back to HU, with a
        quantisation error of at most (hi - lo) / 65535 / 2.

    Returns
    -------
    Path
        The folder: ``slice_KKKK.png``, ``index.csv`` (file, z_mm: slice position along
        the right-handed slice normal, = world z for an axis-aligned volume), and
        ``geometry.json`` (dx_mm, dy_mm, origin_mm, slice_spacing_mm, affine, window_hu,
        bits, frame).
    """
    import imageio.v3 as iio

    if volume.data.ndim != 3:
        raise InputError(f"a bitmap stack holds one 3-D volume; got shape {volume.data.shape}; "
                         "write one phase with volume.phase(t)")
    lo, hi = (float(w) for w in window)
    if not hi > lo:
        raise InputError(f"window must be (lo, hi) with hi > lo; got {window}")
    data = np.asarray(volume.data, dtype=np.float64)
    scaled = np.round((np.clip(data, lo, hi) - lo) / (hi - lo) * 65535.0).astype(np.uint16)
    a = volume.affine
    dz, dy, dx = volume.spacing
    normal = np.cross(a[:3, 0], a[:3, 1])
    normal /= np.linalg.norm(normal)
    z_mm = (a[:3, :3] @ np.vstack([np.zeros((2, len(data))), np.arange(len(data))])
            + a[:3, 3:4]).T @ normal
    geometry: dict[str, Any] = {
        "dx_mm": dx, "dy_mm": dy, "origin_mm": a[:3, 3].tolist(), "slice_spacing_mm": dz,
        "affine": a.tolist(), "window_hu": [lo, hi], "bits": 16,
        "frame": str(volume.meta.get("world_frame", "image")),
    }
    with atomic_folder(Path(folder)) as tmp:
        names = [f"slice_{k:04d}.png" for k in range(len(data))]
        try:
            for name, img in zip(names, scaled, strict=True):
                iio.imwrite(tmp / name, img)
            with open(tmp / "index.csv", "w", newline="", encoding="utf-8") as fh:
                w = csv.writer(fh)
                w.writerow(["file", "z_mm", "pixel_mm"])
                square = abs(dx - dy) <= 1e-9 * dx
                for name, z in zip(names, z_mm, strict=True):
                    w.writerow([name, repr(float(z)), repr(dx) if square else ""])
            (tmp / "geometry.json").write_text(json.dumps(geometry, indent=2), encoding="utf-8")
        except OSError as exc:
            raise OutputError(f"cannot write {folder}: {exc}") from exc
    return Path(folder)
