"""The LV wall's motion between cine phases: contours carried by optical flow.

At end-systole the trabeculae and papillary muscles are pressed against the wall, and
their grey value is the wall's: a surface placed by grey levels alone stops on them,
inside the smooth endocardium that an expert draws (Sunnybrook SC-HF-I-1's mid sections
0.84-0.91 of the experts' at ES, biv-me's ES guide points 4-6 mm outside). Their motion
tells them apart: the endocardial edge found at end-diastole, where blood still lies
between them, is carried with the tissue from phase to phase (:func:`carry_contours`) and
marks where the wall's inner border has gone; the ED epicardium, carried the same way,
where its outer border has gone (:mod:`heartspline.segment.cycle` holds each later
phase's epicardium within it plus a margin).

The flow is scikit-image's iterative Lucas-Kanade (``skimage.registration.
optical_flow_ilk``) on a crop about each contour, its window of radius
:data:`WINDOW_RADIUS_MM`. On the cine phantom (:mod:`heartspline.phantom.cine`) its exact
ED edge, carried over the 8 phases to ES (6-8 mm of motion), lands with a median error
within 0.15 mm of the exact ES edge and 90 % of its points within 0.5 mm at radii of 4.5
and 6 mm; medians of 0.03-0.26 mm at 7.5 mm, 0.3-0.7 mm at 10.5 mm, and 0.8-1.0 mm with
the TV-L1 flow (``optical_flow_tvl1``) at its defaults, whose regularisation averages the
edge's motion with that of the tissue about it (measured 2026-12-17).

The flow lies in the image plane: a slice through the base, which the valve plane
crosses as it descends in systole, shows other tissue at each phase, so the carried
contour does not hold there (:mod:`heartspline.segment.cycle` leaves the basal slice
to the grey levels).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from heartspline._typing import FloatArray
from heartspline.geometry.rays import ray_polygon_distance
from heartspline.imaging.volume import Volume
from heartspline.segment.polar import PolarSlices

__all__ = ["CROP_MARGIN_MM", "WINDOW_RADIUS_MM", "carry_contours", "carry_points", "radii_on_rays"]

#: Margin of the image crop about a contour for its flow, mm: the wall and the tissue
#: about it. Twice as wide gave the same ES volumes to 0.1 ml on the two real cines, in
#: 1.6 times the time.
CROP_MARGIN_MM = 20.0

#: Radius of the Lucas-Kanade window, mm (rounded to whole pixels; the module docstring
#: for why).
WINDOW_RADIUS_MM = 6.0


def carry_points(image_from: np.ndarray, image_to: np.ndarray, rows_cols: FloatArray,
                 spacing_mm: tuple[float, float]) -> FloatArray:
    """Where the points of one image lie in the next: the optical flow at them.

    Parameters
    ----------
    image_from, image_to : ndarray, shape (Ny, Nx)
        The same slice at two phases.
    rows_cols : ndarray, shape (N, 2)
        Points of ``image_from``, (row, column) index units.
    spacing_mm : (float, float)
        Row and column spacing, mm (the crop's margin is :data:`CROP_MARGIN_MM`, the
        flow's window radius :data:`WINDOW_RADIUS_MM`).

    Returns
    -------
    ndarray, shape (N, 2)
        The points moved with the image content, index units.
    """
    from skimage.registration import optical_flow_ilk

    pts = np.asarray(rows_cols, dtype=float)
    margin = np.ceil(CROP_MARGIN_MM / np.asarray(spacing_mm, dtype=float)).astype(int)
    lo = np.maximum(np.floor(pts.min(axis=0)).astype(int) - margin, 0)
    hi = np.minimum(np.ceil(pts.max(axis=0)).astype(int) + margin + 1, image_from.shape)
    a = np.asarray(image_from[lo[0]:hi[0], lo[1]:hi[1]], dtype=np.float32)
    b = np.asarray(image_to[lo[0]:hi[0], lo[1]:hi[1]], dtype=np.float32)
    # skimage leaves out pixels whose 2 x 2 system has a determinant below an absolute
    # 1e-14: on unit grey levels a flow does not depend on how the scanner scaled them
    scale = float(np.percentile(np.abs(a), 99)) or 1.0
    radius = max(1, round(WINDOW_RADIUS_MM / float(np.mean(spacing_mm))))
    flow = optical_flow_ilk(a / scale, b / scale, radius=radius)  # a(p) ~ b(p + flow(p))
    local = pts - lo
    moved = np.stack([ndimage.map_coordinates(flow[c], [local[:, 0], local[:, 1]], order=1,
                                              mode="nearest") for c in range(2)], axis=1)
    return np.asarray(pts + moved)


def carry_contours(cine: Volume, t_from: int, t_to: int,
                   contours: dict[int, FloatArray]) -> dict[int, FloatArray]:
    """Carry contours on the slices of a cine from one phase to another.

    Parameters
    ----------
    cine : Volume
        Short-axis cine, (t, z, y, x).
    t_from, t_to : int
        Phases; neighbours for a faithful flow.
    contours : dict
        ``{slice: (N, 3) world mm}`` at phase ``t_from``.

    Returns
    -------
    dict
        The same slices' contours at phase ``t_to``, world mm.
    """
    out = {}
    spacing = (float(cine.spacing[1]), float(cine.spacing[2]))
    for k, pts in contours.items():
        ij = cine.world_to_index(pts)
        moved = ij.copy()
        moved[:, 1:] = carry_points(cine.data[t_from, k], cine.data[t_to, k], ij[:, 1:],
                                    spacing)
        out[k] = np.asarray(cine.index_to_world(moved))
    return out


def radii_on_rays(polar: PolarSlices, contours: dict[int, FloatArray]) -> FloatArray:
    """The radius of each slice's contour along ``polar``'s rays, (K, M) mm.

    NaN on a slice without a contour and on a ray that misses its contour.
    """
    d = polar.directions
    e1 = d[0]
    e2 = d[1] - (d[1] @ e1) * e1                     # the rays' plane, orthonormal
    e2 = e2 / np.linalg.norm(e2)
    rays = np.stack([d @ e1, d @ e2], axis=1)
    out = np.full((len(polar.slices), len(d)), np.nan)
    for j, k in enumerate(polar.slices):
        if int(k) in contours:
            p = contours[int(k)] - polar.centres[j]
            r = ray_polygon_distance(rays, np.stack([p @ e1, p @ e2], axis=1))
            out[j] = np.where(np.isfinite(r), r, np.nan)
    return out
