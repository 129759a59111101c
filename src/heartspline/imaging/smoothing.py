"""Smoothing filters of a Volume (step 1 of the paper's Sec. 4.1), sized in millimetres."""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy import ndimage

from heartspline.errors import InputError
from heartspline.imaging.volume import Volume

__all__ = ["MAX_MEDIAN_BOX", "MAX_SIGMA_VOX", "smooth"]

#: The widest Gaussian, in voxels (its kernel spans 8 sigma + 1 = 513 voxels); beyond it the
#: filter's time grows without bound for no gain on a heart image.
MAX_SIGMA_VOX = 64.0
#: The most voxels in one median box (16 x 16 x 16); the filter's time is proportional.
MAX_MEDIAN_BOX = 4096


def _mm(spacing: np.ndarray) -> str:
    """Voxel size (dx, dy, dz) for messages."""
    return " x ".join(f"{v:.4g}" for v in spacing[::-1])


def _check_3d(volume: Volume, what: str) -> None:
    if volume.data.ndim != 3:
        raise InputError(f"{what} works on a 3-D volume; got shape {volume.data.shape}. "
                         "Pick one cine phase first with volume.phase(t)")


def smooth(volume: Volume, method: Literal["gaussian", "median"] = "gaussian", *,
           sigma_mm: float = 1.0, size_mm: float = 3.0) -> Volume:
    """Smooth an image with a Gaussian or a median filter sized in mm.

    Parameters
    ----------
    volume : Volume
        3-D image, data shape (z, y, x).
    method : {"gaussian", "median"}
        Gaussian: standard deviation ``sigma_mm`` in every world direction, i.e.
        ``sigma_mm / spacing`` voxels per axis. Median: a box ``size_mm`` wide, rounded per
        axis to an odd number of voxels (at least 1).
    sigma_mm : float, optional
        Gaussian standard deviation, mm. ``0`` returns a float32 copy unchanged.
    size_mm : float, optional
        Median box width, mm.

    Returns
    -------
    Volume
        Same grid and affine, data float32 (z, y, x); ``meta["smoothing"]`` records the
        filter and its size in mm and in voxels.

    Raises
    ------
    InputError
        A negative or non-finite size, a Gaussian wider than :data:`MAX_SIGMA_VOX`
        voxels or a median box of more than :data:`MAX_MEDIAN_BOX` voxels (a spacing of
        1e-3 mm would build a kernel of thousands of voxels).
    """
    _check_3d(volume, "smooth")
    spacing = np.asarray(volume.spacing)
    data = np.asarray(volume.data, dtype=np.float32)
    if method == "gaussian":
        if not np.isfinite(sigma_mm) or sigma_mm < 0:
            raise InputError(f"sigma_mm must be >= 0 mm; got {sigma_mm}")
        sigma_vox = sigma_mm / spacing
        if sigma_vox.max() > MAX_SIGMA_VOX:
            raise InputError(
                f"smoothing sigma {sigma_mm:g} mm is {sigma_vox.max():.4g} voxels at the voxel "
                f"size {_mm(spacing)} mm; expected at most {MAX_SIGMA_VOX:g} voxels (the kernel "
                "would take unbounded time); lower --smoothing-mm, or check the image's "
                "spacing (PixelSpacing / pixdim), which looks too small")
        out = (ndimage.gaussian_filter(data, sigma=tuple(sigma_vox), mode="nearest")
               if sigma_mm > 0 else data.copy())
        record = {"method": "gaussian", "sigma_mm": float(sigma_mm),
                  "sigma_vox": [float(s) for s in sigma_vox]}
    elif method == "median":
        if not np.isfinite(size_mm) or size_mm <= 0:
            raise InputError(f"size_mm must be > 0 mm; got {size_mm}")
        size_vox = np.maximum(1, 2 * np.round((size_mm / spacing - 1) / 2) + 1).astype(int)
        if int(np.prod(size_vox)) > MAX_MEDIAN_BOX:
            raise InputError(
                f"median box {size_mm:g} mm is {' x '.join(map(str, size_vox[::-1]))} voxels "
                f"at the voxel size {_mm(spacing)} mm; expected at most {MAX_MEDIAN_BOX} voxels "
                "in the box; lower the smoothing size, or check the image's spacing, which "
                "looks too small")
        out = ndimage.median_filter(data, size=tuple(int(s) for s in size_vox), mode="nearest")
        record = {"method": "median", "size_mm": float(size_mm),
                  "size_vox": [int(s) for s in size_vox]}
    else:
        raise InputError(f"smoothing method must be 'gaussian' or 'median'; got {method!r}")
    return Volume(out, volume.affine, volume.labels, volume.trigger_times_ms,
                  {**volume.meta, "smoothing": record})
