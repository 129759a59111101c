"""Bright blood-pool candidates of a short-axis cine MRI, with the features that tell the LV.

Step one of :func:`heartspline.imaging.localize.locate_lv`. On every slice and phase of a
region around the heart, the bright class of a three-class Otsu split (lung and air /
myocardium and muscle / blood and fat; SSFP cine) is opened by one pixel and cut into
connected components; each component gets the numbers that single out the LV blood pool:

``ratio``
    minor / major axis of the component's second-moment ellipse (1 for a disc; the
    crescent of the RV about 0.3-0.5);
``fill``
    area / area of that ellipse (about 1 for a convex blob, lower for a crescent or a
    branched region);
``ring``
    the share of samples 2-7 mm outside its equivalent circle that fall in the middle
    (myocardium) class: the LV is wrapped in a thick muscle ring, the RV's free wall is
    2-3 mm thick with fat or lung behind it, the atria and vessels have thin walls;
``motion``
    the mean first-harmonic amplitude of the intensity over the cycle (see
    :func:`first_harmonic`) on the component: blood pools change through the cycle,
    fat and the chest wall do not.

Everything is vectorised over (phase, slice): one labelling of the stacked images, the
moments by ``bincount`` and the ring by one interpolation call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from skimage.filters import threshold_multiotsu

from heartspline._typing import FloatArray, IntArray

__all__ = ["Candidates", "find_candidates", "first_harmonic", "normalise_slices"]

_SMOOTH_MM = 0.8            # in-plane Gaussian before thresholding (noise, not edges)
_RING_MM = (2.0, 7.0)       # the myocardial ring sampled outside the equivalent circle
_RING_ANGLES = 24


@dataclass(frozen=True)
class Candidates:
    """Bright connected components of every (phase, slice) image of a region.

    Attributes
    ----------
    phase, slice : ndarray of int, shape (n,)
        The image each component lies on.
    centre : ndarray, shape (n, 2)
        Centroid (row, column) in pixels of the full image grid.
    radius : ndarray, shape (n,)
        Equivalent radius sqrt(area / pi), mm.
    ratio, fill, ring, motion : ndarray, shape (n,)
        Shape, surrounding-muscle and cycle-variation features (module docstring).
    thresholds : ndarray, shape (z, 2)
        The two multi-Otsu thresholds of each slice (normalised intensity).
    """

    phase: IntArray
    slice: IntArray
    centre: FloatArray
    radius: FloatArray
    ratio: FloatArray
    fill: FloatArray
    ring: FloatArray
    motion: FloatArray
    thresholds: FloatArray


def normalise_slices(data: np.ndarray) -> np.ndarray:
    """Cine data scaled per slice so that its 99th percentile is 1.

    Parameters
    ----------
    data : ndarray, shape (t, z, y, x)
        Cine intensities (arbitrary MRI units).

    Returns
    -------
    ndarray of float32, shape (t, z, y, x)
        Each slice divided by the 99th percentile of its pixels over all phases, so that
        a slice with its own receiver scaling (or a rescaled series) reads the same.
    """
    z = data.shape[1]
    step = max(1, int(np.sqrt(data.shape[2] * data.shape[3] / 4096)))
    sample = np.moveaxis(data[:, :, ::step, ::step], 1, 0).reshape(z, -1)
    scale = np.percentile(sample, 99, axis=1)
    scale = np.where(scale > 0, scale, 1.0).astype(np.float32)
    return np.asarray(data, dtype=np.float32) / scale[None, :, None, None]


def first_harmonic(data: np.ndarray) -> np.ndarray:
    r"""Amplitude of the first temporal harmonic of each pixel over the cardiac cycle.

    Parameters
    ----------
    data : ndarray, shape (t, z, y, x)
        Cine intensities, one full cycle over ``t`` phases.

    Returns
    -------
    ndarray of float32, shape (z, y, x)
        :math:`|\frac{2}{T}\sum_t I_t e^{-2\pi i t/T}|`: large where the intensity
        changes once per beat (the blood-muscle boundaries of the ventricles), small for
        static tissue and for noise.
    """
    n = data.shape[0]
    ang = 2.0 * np.pi * np.arange(n) / n
    re = np.tensordot(np.cos(ang).astype(np.float32), data, axes=(0, 0))
    im = np.tensordot(np.sin(ang).astype(np.float32), data, axes=(0, 0))
    return np.asarray(np.hypot(re, im) * np.float32(2.0 / n))


def _bright_threshold(values: FloatArray) -> FloatArray:
    """Three-class Otsu thresholds of one slice's values.

    +inf (nothing bright) for a slice too uniform for three classes (a blank slice at
    the end of a stack).
    """
    try:
        return threshold_multiotsu(values, classes=3, nbins=128)
    except ValueError:
        return np.full(2, np.inf)


def find_candidates(image: np.ndarray, harmonic: np.ndarray, box: tuple[int, int, int, int],
                    spacing: tuple[float, float]) -> tuple[Candidates, np.ndarray]:
    """Bright components of each (phase, slice) image inside a box, with their features.

    Parameters
    ----------
    image : ndarray, shape (t, z, y, x)
        Normalised cine (:func:`normalise_slices`).
    harmonic : ndarray, shape (z, y, x)
        :func:`first_harmonic` of ``image``.
    box : tuple of 4 int
        ``(row0, row1, col0, col1)``, stop exclusive: the region around the heart; only
        pixels inside its inscribed disc are thresholded.
    spacing : tuple of 2 float
        Pixel size (row, column) in mm.

    Returns
    -------
    Candidates
        Every component of at least 3 pixels.
    ndarray of float32, shape (t, z, h, w)
        The smoothed image of the box (for the local refinement).
    """
    dy, dx = spacing
    r0, r1, c0, c1 = box
    crop = image[:, :, r0:r1, c0:c1]
    nt, nz, h, w = crop.shape
    smooth = ndimage.gaussian_filter(crop, (0, 0, _SMOOTH_MM / dy, _SMOOTH_MM / dx))
    rows, cols = np.ogrid[0:h, 0:w]
    half = min(h * dy, w * dx) / 2.0
    disc = ((rows - (h - 1) / 2) * dy) ** 2 + ((cols - (w - 1) / 2) * dx) ** 2 <= half ** 2
    thr = np.array([_bright_threshold(smooth[::2, z][:, disc]) for z in range(nz)])
    bright = (smooth > thr[None, :, 1, None, None]) & disc
    plane = np.zeros((3, 3, 3), dtype=bool)
    plane[1] = ndimage.generate_binary_structure(2, 1)
    bright = ndimage.binary_opening(bright.reshape(nt * nz, h, w), plane)
    lab, n = ndimage.label(bright, plane)
    on = np.flatnonzero(lab)                     # the bright pixels only: moments by bincount
    flat = lab.ravel()[on]
    count = np.bincount(flat, minlength=n + 1).astype(float)
    keep = np.flatnonzero(count[1:] >= 3) + 1
    img_of_pixel, pix = np.divmod(on, h * w)
    ys = (pix // w) * dy
    xs = (pix % w) * dx

    def mean(v: np.ndarray) -> FloatArray:
        return np.asarray(np.bincount(flat, v, n + 1)[keep] / count[keep])

    my, mx = mean(ys), mean(xs)
    syy, sxx, sxy = mean(ys * ys) - my ** 2, mean(xs * xs) - mx ** 2, mean(xs * ys) - mx * my
    half_tr = (syy + sxx) / 2.0
    root = np.sqrt(np.maximum(half_tr ** 2 - (syy * sxx - sxy ** 2), 0.0))
    l1 = np.maximum(half_tr + root, 1e-9)
    l2 = np.maximum(half_tr - root, 1e-9)
    area = count[keep] * dy * dx
    z_of_pixel = img_of_pixel % nz
    motion = mean(harmonic[:, r0:r1, c0:c1].reshape(nz, h * w)[z_of_pixel, pix])
    image_of = np.zeros(n + 1, dtype=np.intp)
    image_of[flat] = img_of_pixel
    img = image_of[keep]
    radius = np.sqrt(area / np.pi)
    ring = _ring_share(smooth.reshape(nt * nz, h, w), img, my / dy, mx / dx, radius,
                       thr[img % nz], spacing)
    cands = Candidates(img // nz, img % nz, np.column_stack([my / dy + r0, mx / dx + c0]),
                       radius, np.sqrt(l2 / l1), area / (4.0 * np.pi * np.sqrt(l1 * l2)),
                       ring, motion, thr)
    return cands, smooth


def _ring_share(stack: np.ndarray, img: IntArray, row: FloatArray, col: FloatArray,
                radius: FloatArray, thr: FloatArray, spacing: tuple[float, float]
                ) -> FloatArray:
    """Share of samples on rings 2-7 mm outside each equivalent circle in the middle class."""
    dy, dx = spacing
    ang = 2.0 * np.pi * np.arange(_RING_ANGLES) / _RING_ANGLES
    dist = radius[:, None, None] + np.linspace(*_RING_MM, 4)[None, None, :]
    py = row[:, None, None] + dist * np.sin(ang)[None, :, None] / dy
    px = col[:, None, None] + dist * np.cos(ang)[None, :, None] / dx
    pz = np.broadcast_to(img[:, None, None].astype(float), py.shape)
    val = ndimage.map_coordinates(stack, [pz.ravel(), py.ravel(), px.ravel()], order=1,
                                  cval=0.0).reshape(py.shape)
    middle = (val > thr[:, 0, None, None]) & (val < thr[:, 1, None, None])
    return np.asarray(middle.mean(axis=(1, 2)))
