"""A folder of one-slice NIfTI files -> one stack: dcm2niix's output for per-slice series.

Scanners that store each short-axis slice of a cine as its own DICOM series (biv-me's
data, Kaggle's) become, through dcm2niix, one NIfTI file per slice: (x, y, 1, t). The
files of one stack are parallel, of one in-plane grid and one phase count; the largest
such set is the stack (a warning names the files left out, such as 2- and 4-chamber
cines), ordered along the slice normal and evenly spaced as a DICOM stack must be.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from heartspline.errors import ReaderError
from heartspline.imaging.readers._common import check_even_steps, plain_files
from heartspline.imaging.readers.nifti import open_image, read_nifti
from heartspline.imaging.readers.nifti import sniff as sniff_nifti
from heartspline.imaging.volume import Volume

__all__ = ["read_nifti_slices", "sniff"]

_MAX_FILES = 512
_ORIENT_TOL = 1e-3  # unit normals this close are one stack's


def _headers(folder: Path) -> list[tuple[Path, Any]] | None:
    """(file, nibabel image) of every NIfTI file of the folder, or None beyond the limit."""
    files = [f for f in plain_files(folder, recursive=False) if sniff_nifti(f)]
    if not 2 <= len(files) <= _MAX_FILES:
        return None
    out = []
    for f in files:
        try:
            out.append((f, open_image(f)))            # the header only
        except ReaderError:  # a damaged file is not this folder's stack; its reader says why
            return None
    return out


def _key(image: Any) -> tuple[Any, ...] | None:
    """(in-plane shape, phases, slice normal) of a one-slice image, or None."""
    shape = [int(n) for n in image.shape]
    while len(shape) > 3 and shape[-1] == 1:
        shape.pop()
    if len(shape) not in (3, 4) or shape[2] != 1:
        return None
    a = np.asarray(image.affine, dtype=float)[:3, :3]
    normal = np.cross(a[:, 0], a[:, 1])
    normal /= np.linalg.norm(normal) or 1.0
    normal *= np.sign(normal[np.argmax(np.abs(normal))])
    return (shape[0], shape[1], shape[3] if len(shape) == 4 else 1,
            *np.round(normal / _ORIENT_TOL).astype(int).tolist())


def _groups(headers: list[tuple[Path, Any]]) -> list[list[Path]] | None:
    """Files by stack, largest first; None where any file holds several slices."""
    groups: dict[tuple[Any, ...], list[Path]] = {}
    for f, image in headers:
        key = _key(image)
        if key is None:
            return None
        groups.setdefault(key, []).append(f)
    return sorted(groups.values(), key=len, reverse=True)


def sniff(path: str | Path) -> bool:
    """Tell whether ``path`` is a folder of one-slice NIfTI files, two or more parallel.

    Every NIfTI file of the folder must hold one slice (a multi-slice image beside them
    makes the folder another kind), read from the headers alone.
    """
    p = Path(path)
    if not p.is_dir():
        return False
    headers = _headers(p)
    groups = None if headers is None else _groups(headers)
    return bool(groups) and len(groups[0]) >= 2  # type: ignore[index]


def read_nifti_slices(path: str | Path) -> Volume:
    """Read a folder of one-slice NIfTI files as one (cine) stack.

    Parameters
    ----------
    path : str or Path
        The folder (not searched below).

    Returns
    -------
    Volume
        ``data`` (z, y, x) or (t, z, y, x), slices ordered along their normal; the
        affine's slice column is the even step between them (RAS mm, as NIfTI);
        ``trigger_times_ms`` those of the first file; ``meta["files"]`` the file of each
        slice.

    Raises
    ------
    ReaderError
        Not such a folder; uneven or missing slices; files whose in-plane grids differ.
    """
    p = Path(path)
    headers = _headers(p) if p.is_dir() else None
    groups = None if headers is None else _groups(headers)
    if not groups or len(groups[0]) < 2:
        raise ReaderError(f"{p}: expected a folder of two or more one-slice NIfTI files "
                          "(x, y, 1[, t]) in parallel planes, as dcm2niix writes per-slice "
                          "series; found none that stack")
    if len(groups) > 1 and len(groups[1]) == len(groups[0]):
        raise ReaderError(f"{p}: two stacks of {len(groups[0])} one-slice files each "
                          f"({groups[0][0].name} ..., {groups[1][0].name} ...); expected one: "
                          "give the short-axis files in a folder of their own")
    files = groups[0]
    left = [f.name for g in groups[1:] for f in g]
    if left:
        warnings.warn(f"{p}: reading the stack of {len(files)} one-slice files; left out "
                      f"{len(left)} file(s) of other planes or sizes: {', '.join(left[:8])}",
                      stacklevel=2)
    vols = [read_nifti(f) for f in files]
    ref = vols[0]
    for f, v in zip(files, vols, strict=True):
        if not np.allclose(v.affine[:3, :2], ref.affine[:3, :2], rtol=1e-4, atol=1e-4):
            raise ReaderError(f"{f}: its in-plane axes {v.affine[:3, :2].round(4).tolist()} "
                              f"differ from {files[0].name}'s; expected one pixel grid for "
                              "every slice of a stack")
    normal = np.cross(ref.affine[:3, 0], ref.affine[:3, 1])
    normal /= np.linalg.norm(normal)
    heights = np.asarray([v.affine[:3, 3] @ normal for v in vols])
    order = np.argsort(heights)
    check_even_steps(heights[order], f"{p}: the slice origins along their normal",
                     rtol=1e-2, atol_mm=0.01)
    first, last = vols[order[0]], vols[order[-1]]
    affine = first.affine.copy()
    affine[:3, 2] = (last.affine[:3, 3] - first.affine[:3, 3]) / (len(vols) - 1)
    data = np.stack([np.asarray(vols[k].data)[..., 0, :, :] for k in order], axis=-3)
    meta = {"source": str(p), "reader": "nifti", "world_frame": "RAS",
            "files": [files[k].name for k in order]}
    return Volume(data=data, affine=affine, trigger_times_ms=ref.trigger_times_ms, meta=meta)
