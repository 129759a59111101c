"""One entry point for every input: ``read(path)`` picks the reader from the content."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from heartspline.errors import ReaderError
from heartspline.imaging.readers import READERS as VOLUME_READERS
from heartspline.imaging.readers.labelmap import sniff as labelmap_sniff
from heartspline.io.contours import (
    read_contour_csv,
    read_guidepoint_cine,
    read_guidepoints,
    read_sunnybrook,
    sniff_contour_csv,
    sniff_guidepoint_cine,
    sniff_guidepoints,
    sniff_sunnybrook,
)
from heartspline.io.mesh import read_mesh, sniff_mesh
from heartspline.io.pointcloud import read_pointcloud, sniff_pointcloud

__all__ = ["FORMATS", "InputFormat", "read", "sniff"]


@dataclass(frozen=True)
class InputFormat:
    """A readable input: its reader, its content sniffer and what it returns."""

    read: Callable[..., Any]
    sniff: Callable[[str | Path], bool]
    returns: str


def _vol(name: str) -> InputFormat:
    fmt = VOLUME_READERS[name]
    return InputFormat(fmt.read, fmt.sniff, "Volume")


# Sniffed in this order: the most specific content first.
FORMATS: dict[str, InputFormat] = {
    "sunnybrook": InputFormat(read_sunnybrook, sniff_sunnybrook, "SunnybrookCase"),
    "guidepoints": InputFormat(read_guidepoints, sniff_guidepoints, "GuidePoints"),
    "guidepoint_cine": InputFormat(read_guidepoint_cine, sniff_guidepoint_cine,
                                   "GuidePointCine"),
    "dicom": _vol("dicom"),
    "labelmap": _vol("labelmap"),
    "nifti": _vol("nifti"),
    "nrrd": _vol("nrrd"),
    "nifti_slices": _vol("nifti_slices"),
    "bitmap": _vol("bitmap"),
    "contour_csv": InputFormat(read_contour_csv, sniff_contour_csv, "ContourStack"),
    "mesh": InputFormat(read_mesh, sniff_mesh, "ndarray (N, 3)"),
    "pointcloud": InputFormat(read_pointcloud, sniff_pointcloud, "ndarray (N, 3)"),
}


def sniff(path: str | Path, labels: bool = False) -> str | None:
    """Name of the format :func:`read` would use for ``path``, or ``None``.

    With ``labels`` true (a label mapping was given) any volume format becomes
    ``"labelmap"``; without, an unscaled integer NIfTI or NRRD with few distinct values
    (:func:`heartspline.imaging.readers.labelmap.sniff`) is a label map whose labels are
    identified from the anatomy, and any other NIfTI or NRRD is an image.
    """
    for name, fmt in FORMATS.items():
        if name == "labelmap":
            continue
        if fmt.sniff(path):
            if fmt.returns == "Volume" and (labels or (name in ("nifti", "nrrd")
                                                       and labelmap_sniff(path))):
                return "labelmap"
            return name
    return None


def read(path: str | Path, format: str | None = None, **opts: Any) -> Any:
    """Read any supported input; the reader is picked from the content.

    Parameters
    ----------
    path : str or Path
        A DICOM folder or file, a NIfTI file, a folder of bitmaps with an index, a label
        map (an integer NIfTI of few values, labels found from the anatomy; or any volume
        with ``labels=``), a Sunnybrook case folder, a biv-me guide-point file or a folder
        of them (one per cine frame), a contour CSV (x, y, z with slice and/or label
        columns), a surface mesh (STL, OBJ, VTK, VTP: its vertices) or a point-cloud file
        (CSV with only x, y, z, XYZ, PLY, NPY).
    format : str, optional
        A key of :data:`FORMATS` to skip sniffing.
    **opts
        Passed to the reader (``series=``, ``labels=``, ``slice_spacing_mm=``...).

    Returns
    -------
    Volume, SunnybrookCase, GuidePoints, GuidePointCine, ContourStack or ndarray (N, 3)
        According to the format; see ``FORMATS[name].returns``.

    Raises
    ------
    ReaderError
        The path does not exist, is not a regular file or folder (a FIFO, a device), or
        no format accepts it (the message lists those tried).
    """
    p = Path(path)
    if not p.exists():
        raise ReaderError(f"{p}: no such file or folder")
    if not (p.is_file() or p.is_dir()):  # a FIFO would block the reader forever
        raise ReaderError(f"{p}: is not a regular file or folder (a FIFO, socket or device); "
                          "expected an input file or folder on disk; copy the data into a file")
    if format is None:
        format = sniff(p, labels="labels" in opts)
        if format is None:
            raise ReaderError(f"{p}: cannot tell what this input is; tried "
                              f"{', '.join(FORMATS)}; pass format= if it is one of them"
                              f"{_inside(p)}")
    if format not in FORMATS:
        raise ReaderError(f"unknown format {format!r}; expected one of {', '.join(FORMATS)}")
    return FORMATS[format].read(p, **opts)


#: :func:`_inside` looks at no more than this many entries of a folder.
_LOOKED_AT = 100


def _inside(folder: Path) -> str:
    """For an error about a folder: the inputs it holds that are read one at a time.

    A folder of several NIfTI files or meshes is no one input (a folder of guide-point
    files is read as a cine). Empty for a file, or for a folder holding none (of its
    first :data:`_LOOKED_AT` entries).
    """
    if not folder.is_dir():
        return ""
    found = [f"{e.name} ({name})" for e in sorted(folder.iterdir())[:_LOOKED_AT]
             if e.is_file() and (name := _sniff_quietly(e)) is not None]
    if not found:
        return ""
    return (f"; it holds {len(found)} input(s) read one at a time: {', '.join(found[:6])}"
            f"{'...' if len(found) > 6 else ''}; give one of them (to ef: the ED one and the "
            "ES one)")


def _sniff_quietly(path: Path) -> str | None:
    """:func:`sniff`, or None for an entry that cannot be read (it is only a hint)."""
    try:
        return sniff(path)
    except OSError:
        return None
