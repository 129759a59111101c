"""Intensity thresholds and threshold segmentation (step 3 of the paper's Sec. 4.1).

Targets and the classes they separate (CT, contrast-enhanced):

``"outer"``
    object vs air: one Otsu threshold, mask = brighter class; when the histogram holds a
    third material between air and the object (:func:`has_middle_class`: the wooden block
    under the artificial heart, -400 HU), the upper of the two multi-Otsu thresholds, so
    that the object is the brightest material alone.
``"endo"``
    contrast blood vs myocardium: the upper of two multi-Otsu thresholds
    (background / myocardium / blood), mask = blood pool.
``"epi"``
    myocardium + blood vs background: the lower multi-Otsu threshold, mask = the whole
    ventricle (myocardium with the blood pool inside).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from heartspline._typing import BoolArray
from heartspline.errors import InputError
from heartspline.imaging.roi import select_component
from heartspline.imaging.volume import Volume

__all__ = ["Target", "auto_thresholds", "fill_holes_per_slice", "has_middle_class", "segment",
           "target_threshold"]

Target = Literal["outer", "endo", "epi"]
TARGETS = ("outer", "endo", "epi")
_MAX_SAMPLES = 2_000_000


def _sample(data: np.ndarray) -> np.ndarray:
    """At most ~2 million voxels on a regular stride (histogram statistics only)."""
    step = max(1, int(np.ceil((data.size / _MAX_SAMPLES) ** (1 / 3))))
    s = np.asarray(data[::step, ::step, ::step], dtype=np.float32).ravel()
    return s[np.isfinite(s)]


def auto_thresholds(volume: Volume, classes: int = 2) -> np.ndarray:
    """Otsu (``classes=2``) or multi-Otsu (``classes >= 3``) thresholds of an image.

    Parameters
    ----------
    volume : Volume
        3-D image; the histogram is taken on a regular subsample of at most about two
        million voxels (``skimage.filters``, 256 bins).
    classes : int
        Number of intensity classes.

    Returns
    -------
    ndarray, shape (classes - 1,)
        Increasing thresholds in the image's units (HU for CT).
    """
    return _thresholds(_sample(np.asarray(volume.data)), classes)


def _thresholds(s: np.ndarray, classes: int) -> np.ndarray:
    """:func:`auto_thresholds` of the subsample ``s`` (:func:`_sample`)."""
    from skimage.filters import threshold_multiotsu, threshold_otsu

    if s.size == 0 or float(s.min()) == float(s.max()):
        raise InputError("the image is constant (or all NaN), so no threshold separates an "
                         "object from its background; check the input or give threshold=")
    if classes < 2:
        raise InputError(f"auto_thresholds needs classes >= 2; got {classes}")
    try:
        if classes == 2:
            return np.array([float(threshold_otsu(s, nbins=256))])
        return np.asarray(threshold_multiotsu(s, classes=classes, nbins=256), dtype=float)
    except ValueError as exc:        # a nearly constant image, or too few distinct values
        raise InputError(f"the image holds too few distinct intensities ({float(s.min())!r}"
                         f"..{float(s.max())!r}) for {classes} classes: it is (nearly) "
                         "constant, so no threshold separates an object from its "
                         f"background ({exc}); check the input or give threshold=") from exc


def has_middle_class(volume: Volume, peak_ratio: float = 4.0) -> bool:
    """Tell whether the histogram has a third material between its darkest and brightest.

    The two multi-Otsu thresholds split the histogram (256 bins) in three; the middle class
    is a material when its highest bin is at least ``peak_ratio`` times the bins at both
    thresholds. Voxels that only mix two materials (partial volume, blur) fill the gap
    between them flatly, with no such peak.

    Parameters
    ----------
    volume : Volume
        3-D image (a regular subsample of at most ~2 million voxels is used).
    peak_ratio : float
        Peak-to-threshold ratio that makes the middle class a material.

    Returns
    -------
    bool
    """
    s = _sample(np.asarray(volume.data))
    return _middle_class(s, _three_classes(s), peak_ratio)


def _three_classes(s: np.ndarray) -> np.ndarray | None:
    """The two multi-Otsu thresholds of the subsample ``s``; None when it has no three."""
    try:
        return _thresholds(s, 3)
    except InputError:               # two values (or one): no middle class
        return None


def _middle_class(s: np.ndarray, thresholds: np.ndarray | None, peak_ratio: float = 4.0
                  ) -> bool:
    """:func:`has_middle_class` of the subsample ``s`` and its three-class thresholds."""
    if thresholds is None:
        return False
    t1, t2 = thresholds
    hist, edges = np.histogram(s, bins=256)
    centres = 0.5 * (edges[:-1] + edges[1:])
    mid = (centres > t1) & (centres < t2)
    if not mid.any():
        return False
    at = hist[np.clip(np.searchsorted(centres, [t1, t2]), 0, 255)]
    return bool(hist[mid].max() >= peak_ratio * max(float(at.max()), 1.0))


def target_threshold(volume: Volume, target: Target) -> float:
    """Return the automatic threshold of one target (see the module docstring), image units.

    The subsample and its thresholds are computed once per call.
    """
    if target not in TARGETS:
        raise InputError(f"target must be one of {TARGETS}; got {target!r}")
    s = _sample(np.asarray(volume.data))
    if target == "outer":
        three = _three_classes(s)
        if three is not None and _middle_class(s, three):
            return float(three[1])
        return float(_thresholds(s, 2)[0])
    return float(_thresholds(s, 3)[1 if target == "endo" else 0])


def fill_holes_per_slice(mask: ArrayLike) -> BoolArray:
    """Fill the holes of a mask on each slice (array axis 0) separately.

    A hole is a background region of a slice not 4-connected to that slice's border
    (papillary muscles inside the blood pool, the cavity inside the myocardium).

    Parameters
    ----------
    mask : array_like of bool, shape (z, y, x)

    Returns
    -------
    ndarray of bool, shape (z, y, x)
    """
    m = np.asarray(mask, dtype=bool)
    if m.size == 0:                                          # no slice border to index
        return m.copy()
    structure = np.zeros((3, 3, 3), dtype=bool)
    structure[1] = ndimage.generate_binary_structure(2, 1)   # 4-connected within a slice
    # One labelling of the background (3x cheaper than binary_fill_holes' repeated
    # dilations): its regions that reach a slice's border stay background.
    background, n = ndimage.label(~m, structure=structure)
    outside = np.zeros(n + 1, dtype=bool)
    for face in (background[:, 0], background[:, -1], background[:, :, 0],
                 background[:, :, -1]):
        outside[face.ravel()] = True
    outside[0] = False                                       # the mask itself
    return np.asarray(~outside[background])


def segment(volume: Volume, target: Target = "outer", threshold: float | None = None, *,
            seed: ArrayLike | None = None, component: bool = True,
            fill_holes: bool = True) -> BoolArray:
    """Threshold segmentation of one structure, on the volume's grid.

    Parameters
    ----------
    volume : Volume
        3-D image (smoothed or not), data (z, y, x).
    target : {"outer", "endo", "epi"}
        Which border the mask is for (see the module docstring).
    threshold : float, optional
        Image units (HU); ``None`` picks it with :func:`target_threshold`.
    seed : array_like, shape (3,), optional
        World point (x, y, z) mm inside the structure; keeps the connected component
        holding it. ``None`` keeps the largest component.
    component : bool
        Keep one connected component (``False``: every voxel above the threshold).
    fill_holes : bool
        Fill holes slice by slice (:func:`fill_holes_per_slice`).

    Returns
    -------
    ndarray of bool, shape (z, y, x)
        True inside the structure.
    """
    if volume.data.ndim != 3:
        raise InputError(f"segment works on a 3-D volume; got shape {volume.data.shape}. "
                         "Pick one cine phase first with volume.phase(t)")
    t = target_threshold(volume, target) if threshold is None else float(threshold)
    mask = np.asarray(volume.data > t)
    if fill_holes:
        mask = fill_holes_per_slice(mask)
    if component:
        mask = select_component(mask, volume, seed)
    return mask
