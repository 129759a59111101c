"""The LV blood pool of short-axis cine MRI (SSFP), with the extraction pipeline.

The defaults of :func:`~heartspline.imaging.extract.extract` are set for contrast CT,
where the upper multi-Otsu threshold of an automatic ROI separates blood from
myocardium. On cine SSFP MRI (Sunnybrook SC-HF-I-1) it does not: the receiver coil's
shading makes the blood pool itself span 230-400 (arbitrary units) within one slice,
so the upper of three classes splits the blood into a bright and a dark half and the
cavity comes out at about 60 % of the expert's (EDV 117 ml against 191 ml). The
recipe here is the smallest change that works:

1. a tight ROI, a box of ``half_width_mm`` around the seed on every slice (the
   MICCAI 2009 challenge allowed a seed point), so that the ROI holds mostly blood,
   myocardium and lung;
2. the two-class Otsu threshold of that smoothed ROI (blood vs everything else);
3. the volume's own slices (``axis="z"``: short-axis slices 10 mm apart give no useful
   long-axis estimate from the mask);
4. optionally (:func:`convex_slices`) the convex hull of each slice's edge points,
   because expert contours draw papillary muscles and trabeculae inside the cavity
   while the grey-level edge runs around them.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import ConvexHull

from heartspline.errors import InputError
from heartspline.geometry.contours import ContourStack
from heartspline.geometry.rays import ray_polygon_distance
from heartspline.imaging.extract import extract
from heartspline.imaging.roi import crop
from heartspline.imaging.smoothing import smooth
from heartspline.imaging.threshold import auto_thresholds
from heartspline.imaging.volume import Volume

__all__ = ["convex_slices", "extract_cine_endo", "seed_roi"]


def seed_roi(volume: Volume, seed: ArrayLike, half_width_mm: float) -> list[list[int]]:
    """Voxel box of ``half_width_mm`` around a seed in-plane, over every slice.

    Parameters
    ----------
    volume : Volume
        3-D image, (z, y, x).
    seed : array_like, shape (3,)
        World point (x, y, z) mm.
    half_width_mm : float
        Half the box side in the image plane, mm.

    Returns
    -------
    list
        ``[[0, row0, col0], [nz, row1, col1]]``, stop exclusive, for
        :func:`~heartspline.imaging.roi.crop` with ``units="voxel"``.
    """
    if half_width_mm <= 0:
        raise InputError(f"half_width_mm must be > 0; got {half_width_mm}")
    c = np.rint(volume.world_to_index(np.asarray(seed, dtype=float).reshape(3))).astype(int)
    if np.any(c < 0) or np.any(c >= np.asarray(volume.shape)):
        raise InputError(f"seed {np.asarray(seed).tolist()} mm lies outside the volume (voxel "
                         f"{c.tolist()}, shape {volume.shape})")
    h = np.ceil(half_width_mm / np.asarray(volume.spacing[1:])).astype(int)
    return [[0, int(c[1] - h[0]), int(c[2] - h[1])],
            [volume.shape[0], int(c[1] + h[0] + 1), int(c[2] + h[1] + 1)]]


def convex_slices(stack: ContourStack) -> ContourStack:
    """Move each slice's points out along their rays onto the slice's convex hull.

    Every point keeps its angle about the axis (``stack.frame``) and its height; its
    radius becomes that of the convex hull of its slice's points in that direction.
    Dents where the edge ran around a papillary muscle or trabeculae are bridged,
    as an expert's cavity contour bridges them; convex parts are unchanged.

    Parameters
    ----------
    stack : ContourStack
        Slices perpendicular to ``stack.frame.axis`` (as :func:`extract` casts them),
        with the axis inside every slice's contour.

    Returns
    -------
    ContourStack
        Same slices and frame, ``grid`` dropped, ``meta["convex_slices"] = True``.
    """
    loc = stack.frame.to_local(stack.points)
    out = loc.copy()
    for j in np.unique(stack.slice_index):      # one hull per slice
        sel = stack.slice_index == j
        p = loc[sel, :2]
        if len(p) < 3:
            continue
        r = np.hypot(p[:, 0], p[:, 1])
        if np.any(r == 0):
            raise InputError(f"slice {int(j)} has a point on the axis, so its ray direction "
                             "is undefined")
        d = p / r[:, None]
        rr = ray_polygon_distance(d, p[ConvexHull(p).vertices])
        out[sel, :2] = d * np.where(np.isfinite(rr), np.maximum(rr, r), r)[:, None]
    return ContourStack(stack.frame.to_world(out), stack.slice_index, stack.frame, None,
                        stack.label, {**stack.meta, "convex_slices": True})


def extract_cine_endo(volume: Volume, seed: ArrayLike, *, half_width_mm: float = 45.0,
                      n_angles: int = 72, smoothing_mm: float = 1.0,
                      convex: bool = True) -> ContourStack:
    """LV endocardium of one short-axis cine MRI phase (blood bright, myocardium dark).

    Parameters
    ----------
    volume : Volume
        One phase, 3-D (z, y, x), short-axis slices.
    seed : array_like, shape (3,)
        World point (x, y, z) mm inside the LV blood pool (e.g. the centre of the
        middle slice's cavity); it centres the ROI and picks the component.
    half_width_mm : float
        Half side of the in-plane ROI box around the seed, mm (45 mm holds a dilated LV
        and its wall, and little else).
    n_angles : int
        Rays per slice.
    smoothing_mm : float
        Gaussian sigma, mm.
    convex : bool
        Bridge papillary muscles and trabeculae with :func:`convex_slices`.

    Returns
    -------
    ContourStack
        On the volume's own slices; ``meta["cine"]`` records the ROI and threshold.
    """
    roi = seed_roi(volume, seed, half_width_mm)
    image = smooth(crop(volume, roi, units="voxel"), "gaussian", sigma_mm=smoothing_mm)
    t = float(auto_thresholds(image, 2)[0])
    stack = extract(volume, target="endo", seed=seed, roi=roi, roi_units="voxel", axis="z",
                    threshold=t, n_angles=n_angles, smoothing_mm=smoothing_mm,
                    polarity="falling")
    stack.meta["cine"] = {"roi_vox": roi, "half_width_mm": float(half_width_mm),
                          "threshold": t, "threshold_rule": "Otsu (2 classes) of the ROI",
                          "convex": bool(convex)}
    return convex_slices(stack) if convex else stack
