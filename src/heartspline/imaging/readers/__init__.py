"""Volume readers, one module per format, registered with a content sniffer each.

``READERS`` maps a format name to a :class:`VolumeFormat` (``read(path, **opts) -> Volume``
and ``sniff(path) -> bool``, from magic bytes and folder contents). :func:`read_volume`
picks the first format whose sniffer accepts the path, in the order of ``READERS``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from heartspline.errors import ReaderError
from heartspline.imaging.readers import bitmap, dicom, labelmap, nifti, nifti_slices, nrrd
from heartspline.imaging.readers.bitmap import read_bitmap
from heartspline.imaging.readers.dicom import SeriesInfo, list_series, read_dicom
from heartspline.imaging.readers.labelmap import PRESETS, parse_labels, read_labelmap
from heartspline.imaging.readers.nifti import read_nifti
from heartspline.imaging.readers.nifti_slices import read_nifti_slices
from heartspline.imaging.readers.nrrd import read_nrrd
from heartspline.imaging.volume import Volume

__all__ = [
    "PRESETS",
    "READERS",
    "SeriesInfo",
    "VolumeFormat",
    "list_series",
    "parse_labels",
    "read_bitmap",
    "read_dicom",
    "read_labelmap",
    "read_nifti",
    "read_nifti_slices",
    "read_nrrd",
    "read_volume",
    "sniff_volume",
]


@dataclass(frozen=True)
class VolumeFormat:
    """A volume format: its reader, its content sniffer and a one-line description."""

    read: Callable[..., Volume]
    sniff: Callable[[str | Path], bool]
    description: str


READERS: dict[str, VolumeFormat] = {
    "dicom": VolumeFormat(read_dicom, dicom.sniff,
                          "DICOM file or folder (recursive), one series or a stack of them"),
    "nifti": VolumeFormat(read_nifti, nifti.sniff, "NIfTI-1/2 .nii or .nii.gz, 3-D or 4-D"),
    "nrrd": VolumeFormat(read_nrrd, nrrd.sniff, "NRRD .nrrd/.nhdr (3D Slicer volumes and "
                         ".seg.nrrd segmentations), 3-D or 4-D"),
    "nifti_slices": VolumeFormat(read_nifti_slices, nifti_slices.sniff,
                                 "folder of one-slice NIfTI files (dcm2niix of per-slice "
                                 "series), stacked"),
    "labelmap": VolumeFormat(read_labelmap, labelmap.sniff,
                             "integer label map: a NIfTI of few integer values, or any "
                             "volume with labels="),
    "bitmap": VolumeFormat(read_bitmap, bitmap.sniff,
                           "folder of PNG/TIFF/BMP/JPEG slices with index.csv or a file list"),
}


def sniff_volume(path: str | Path, labels: bool = False) -> str | None:
    """Name of the first volume format whose sniffer accepts ``path``, or ``None``.

    ``"labelmap"`` when ``labels`` is true (a mapping was given) for any volume format,
    and for an unscaled integer NIfTI or NRRD with few distinct values
    (:func:`~heartspline.imaging.readers.labelmap.sniff`) without one; other integer
    NIfTI and NRRD files (CT in HU) are images.
    """
    for name, fmt in READERS.items():
        if name == "labelmap":
            continue
        if fmt.sniff(path):
            if labels or (name in ("nifti", "nrrd") and labelmap.sniff(path)):
                return "labelmap"
            return name
    return None


def read_volume(path: str | Path, format: str | None = None, **opts: Any) -> Volume:
    """Read any supported volume; the format is sniffed from the content unless given.

    Parameters
    ----------
    path : str or Path
        File or folder.
    format : str, optional
        A key of :data:`READERS` to skip sniffing.
    **opts
        Passed to the reader (``series=``, ``labels=``, ``slice_spacing_mm=``...).

    Returns
    -------
    Volume
    """
    if format is None:
        format = sniff_volume(path, labels="labels" in opts)
        if format is None:
            raise ReaderError(f"{path}: not a volume format heartspline knows; tried "
                              f"{', '.join(k for k in READERS if k != 'labelmap')}")
    if format not in READERS:
        raise ReaderError(f"unknown volume format {format!r}; expected one of {list(READERS)}")
    if format == "labelmap":
        labels = opts.pop("labels", None)  # None: identified from the anatomy
        return read_labelmap(path, labels=labels, **opts)
    return READERS[format].read(path, **opts)
