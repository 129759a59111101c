"""Edge points along rays: "the border is where the grey level changes fastest".

Step 4 of the paper's Sec. 4.1. On every slice (a plane perpendicular to the long axis,
at height ``h`` along ``frame.axis``) ``n`` rays leave the slice's axis point at the
uniform angles ``theta_i = 2 pi i / n``, measured in the frame from ``frame.reference``
towards ``frame.axis x frame.reference`` (eq. 5). Each ray samples the smoothed image
(``scipy.ndimage.map_coordinates``, all rays and samples of a block of slices in one
call). The mask's boundary crossing along the ray picks a window; inside it the edge is
the maximum of the directional derivative with the expected sign, refined to sub-sample
precision by a parabola through the three samples around the maximum.

Status codes of a ray (:data:`STATUS`): 0 edge found, 1 the ray never leaves the mask,
2 no derivative maximum of the expected sign inside the window (the maximum sits on the
window's end or the slope is not positive).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import InputError
from heartspline.geometry.frames import AxisFrame
from heartspline.imaging.volume import Volume

__all__ = [
    "PREPAD",
    "STATUS",
    "RayEdges",
    "axis_points",
    "crossing_radius",
    "cubic_coefficients",
    "gradient_edge",
    "ray_directions",
    "ray_edges",
    "sample_rays",
]

STATUS = {0: "edge", 1: "no_crossing", 2: "no_peak"}
_BLOCK_SAMPLES = 2_000_000  # samples per map_coordinates call (bounds memory)

Polarity = Literal["falling", "rising", "either"]


@dataclass(frozen=True)
class RayEdges:
    """Edge points of ``n`` rays on each of ``m`` slices.

    Attributes
    ----------
    radius : ndarray, shape (n, m)
        Distance of the edge from the slice's axis point, mm; NaN where dropped.
    points : ndarray, shape (n, m, 3)
        Edge points, world mm; NaN where dropped.
    status : ndarray of int, shape (n, m)
        0 edge, 1 no crossing, 2 no peak (see :data:`STATUS`).
    slope : ndarray, shape (n, m)
        Signed directional derivative at the edge, image units per mm (NaN where
        dropped); positive means "as expected".
    heights : ndarray, shape (m,)
        Slice heights along ``frame.axis`` from ``frame.origin``, mm.
    theta : ndarray, shape (n,)
        Ray angles, radians.
    """

    radius: FloatArray
    points: FloatArray
    status: IntArray
    slope: FloatArray
    heights: FloatArray
    theta: FloatArray

    def dropped(self) -> list[dict[str, object]]:
        """JSON-ready record of the rays without an edge: angle, slice and reason."""
        ii, jj = np.nonzero(self.status != 0)
        return [{"angle_index": int(i), "slice_index": int(j),
                 "reason": STATUS[int(self.status[i, j])]} for i, j in zip(ii, jj, strict=True)]


def ray_directions(frame: AxisFrame, n_angles: int) -> tuple[FloatArray, FloatArray]:
    """Angles ``2 pi i / n`` and the world unit directions of the rays, shapes (n,), (n, 3)."""
    if n_angles < 3:
        raise InputError(f"n_angles must be at least 3; got {n_angles}")
    theta = 2.0 * np.pi * np.arange(n_angles) / n_angles
    local = np.stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)], axis=-1)
    return theta, frame.directions_to_world(local)


#: Edge padding of an image before its cubic prefilter, as scipy's own for
#: ``mode="nearest"``: the coefficients then give ``map_coordinates``' values up to the
#: image's faces and beyond.
PREPAD = 12


def cubic_coefficients(image: Volume) -> Volume:
    """Cubic B-spline coefficients of ``image``, on its grid grown by :data:`PREPAD` voxels.

    The image is padded by repeating its faces and prefiltered
    (``scipy.ndimage.spline_filter(order=3, mode="nearest")``), as ``map_coordinates``
    does for itself: ``map_coordinates(c.data, i, order=3, mode="nearest",
    prefilter=False)`` at the indices ``i`` of a world point on the returned grid ``c``
    gives ``map_coordinates(image.data, j, order=3, mode="nearest")`` at its indices
    ``j`` on the image's (within float32 rounding). Computed once, they serve every
    cubic sampling of that image (the rays of :func:`ray_edges`, the axial profiles of
    :mod:`~heartspline.imaging.extent`), which otherwise each run the prefilter again.

    Returns
    -------
    Volume
        float32 coefficients, shape ``image.shape + 2 * PREPAD``, affine shifted by
        ``PREPAD`` voxels along each index.
    """
    padded = np.pad(np.asarray(image.data, dtype=np.float32), PREPAD, mode="edge")
    coeffs = ndimage.spline_filter(padded, order=3, output=np.float32, mode="nearest")
    affine = np.array(image.affine, dtype=float)
    affine[:3, 3] -= affine[:3, :3] @ np.full(3, float(PREPAD))
    return Volume(np.asarray(coeffs), affine)


def sample_rays(data: np.ndarray, volume: Volume, frame: AxisFrame, heights: ArrayLike,
                directions: ArrayLike, t: ArrayLike, *, order: int = 3, cval: float | None = None,
                prefiltered: bool = False) -> np.ndarray:
    """Sample an array on the grid of ``volume`` along rays, all at once per block of slices.

    Parameters
    ----------
    data : ndarray, shape (z, y, x)
        Values on ``volume``'s grid (the smoothed image, or a mask as float). With
        ``order > 1`` and ``prefiltered=True`` it must already hold spline coefficients
        (``scipy.ndimage.spline_filter`` with ``mode="nearest"``).
    volume : Volume
        Gives the grid (affine) of ``data``.
    frame : AxisFrame
    heights : array_like, shape (m,)
        Slice heights along ``frame.axis``, mm.
    directions : array_like, shape (n, 3)
        World unit ray directions.
    t : array_like, shape (K,)
        Distances along each ray, mm.
    order : int
        Interpolation order (1 linear, 3 cubic).
    cval : float, optional
        Value outside the grid; ``None`` repeats the nearest voxel.
    prefiltered : bool
        ``data`` already holds spline coefficients.

    Returns
    -------
    ndarray, shape (n, m, K), float32
    """
    h = np.asarray(heights, dtype=float)
    d = np.asarray(directions, dtype=float)
    tt = np.asarray(t, dtype=float)
    centres = axis_points(frame, h)
    inv = np.linalg.inv(volume.affine)
    c_idx = (centres @ inv[:3, :3].T + inv[:3, 3])[:, ::-1]       # (m, 3) z, y, x
    d_idx = (d @ inv[:3, :3].T)[:, ::-1]                           # (n, 3) per mm
    n, m, k = len(d), len(h), len(tt)
    out = np.empty((n, m, k), dtype=np.float32)
    mode = "nearest" if cval is None else "grid-constant"
    per_slice = max(1, _BLOCK_SAMPLES // max(1, n * k))
    for j0 in range(0, m, per_slice):                               # loop over slice blocks
        j1 = min(m, j0 + per_slice)
        coords = (c_idx[None, j0:j1, None, :]
                  + d_idx[:, None, None, :] * tt[None, None, :, None])  # (n, b, K, 3)
        out[:, j0:j1] = ndimage.map_coordinates(
            data, np.moveaxis(coords, -1, 0), order=order, mode=mode,
            cval=0.0 if cval is None else cval, prefilter=order > 1 and not prefiltered,
            output=np.float32)
    return out


def crossing_radius(profiles: ArrayLike, t: ArrayLike, *, level: float = 0.5,
                    which: Literal["first", "last"] = "first") -> FloatArray:
    """Where each profile falls through ``level`` (inside -> outside), by linear interpolation.

    Parameters
    ----------
    profiles : array_like, shape (..., K)
        Mask (or mask fraction) sampled along rays.
    t : array_like, shape (K,)
        Sample distances, mm.
    level : float
        Crossing level (0.5 for a binary or partial-volume mask).
    which : {"first", "last"}
        First crossing going out from the axis, or the outermost one.

    Returns
    -------
    ndarray, shape (...)
        Crossing distance in mm; NaN where the profile never falls through ``level``.
    """
    p = np.asarray(profiles, dtype=float)
    tt = np.asarray(t, dtype=float)
    inside = p >= level
    falls = inside[..., :-1] & ~inside[..., 1:]                    # (..., K-1)
    has = falls.any(axis=-1)
    if which == "first":
        k = np.argmax(falls, axis=-1)
    elif which == "last":
        k = falls.shape[-1] - 1 - np.argmax(falls[..., ::-1], axis=-1)
    else:
        raise InputError(f"which must be 'first' or 'last'; got {which!r}")
    a = np.take_along_axis(p, k[..., None], axis=-1)[..., 0]
    b = np.take_along_axis(p, k[..., None] + 1, axis=-1)[..., 0]
    frac = np.clip((a - level) / np.where(a != b, a - b, 1.0), 0.0, 1.0)
    step = tt[1] - tt[0]
    r = tt[k] + frac * step
    return np.asarray(np.where(has, r, np.nan))


def gradient_edge(profiles: ArrayLike, t: ArrayLike, centre: ArrayLike, *,
                  window_mm: float = 3.0, polarity: Polarity = "falling",
                  ) -> tuple[FloatArray, FloatArray]:
    """Edge of maximal slope of each profile inside ``centre +- window_mm``.

    Parameters
    ----------
    profiles : array_like, shape (..., K)
        Image values along rays, uniform spacing.
    t : array_like, shape (K,)
        Sample distances, mm, uniform step.
    centre : array_like, shape (...)
        Centre of the search window on each ray (the mask crossing), mm; NaN: no window.
    window_mm : float
        Half-width of the search window, mm.
    polarity : {"falling", "rising", "either"}
        Expected sign of the change going outwards: ``"falling"`` for an object brighter
        than its outside, ``"rising"`` for darker, ``"either"`` for the largest magnitude.

    Returns
    -------
    radius : ndarray, shape (...)
        Edge distance, mm, refined by a parabola through the three derivative samples
        around the maximum; NaN where there is no interior maximum with positive slope.
    slope : ndarray, shape (...)
        Signed derivative at the maximum sample, units per mm (NaN where none).
    """
    p = np.asarray(profiles, dtype=float)
    tt = np.asarray(t, dtype=float)
    c = np.asarray(centre, dtype=float)
    step = float(tt[1] - tt[0])
    deriv = np.gradient(p, step, axis=-1)
    if polarity == "falling":
        s = -deriv
    elif polarity == "rising":
        s = deriv
    elif polarity == "either":
        s = np.abs(deriv)
    else:
        raise InputError(f"polarity must be 'falling', 'rising' or 'either'; got {polarity!r}")
    inwin = np.abs(tt - c[..., None]) <= window_mm                 # NaN centre -> all False
    inwin[..., 0] = inwin[..., -1] = False                         # need both neighbours
    score = np.where(inwin, s, -np.inf)
    k = np.argmax(score, axis=-1)
    kk = k[..., None]
    f0 = np.take_along_axis(s, kk, axis=-1)[..., 0]
    fm = np.take_along_axis(s, np.maximum(kk - 1, 0), axis=-1)[..., 0]
    fp = np.take_along_axis(s, np.minimum(kk + 1, s.shape[-1] - 1), axis=-1)[..., 0]
    wm = np.take_along_axis(inwin, np.maximum(kk - 1, 0), axis=-1)[..., 0]
    wp = np.take_along_axis(inwin, np.minimum(kk + 1, s.shape[-1] - 1), axis=-1)[..., 0]
    ok = (np.take_along_axis(inwin, kk, axis=-1)[..., 0] & wm & wp
          & (f0 > 0) & (f0 >= fm) & (f0 >= fp))
    denom = fm - 2.0 * f0 + fp
    off = np.where(denom < 0, 0.5 * (fm - fp) / np.where(denom < 0, denom, -1.0), 0.0)
    r = tt[k] + np.clip(off, -0.5, 0.5) * step
    return np.asarray(np.where(ok, r, np.nan)), np.asarray(np.where(ok, f0, np.nan))


def _ray_coordinates(image: Volume, frame: AxisFrame, heights: FloatArray,
                     directions: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Index (z, y, x) of each slice's axis point, (m, 3), and of each ray's unit step, (n, 3).

    The same arithmetic as :func:`sample_rays`, so that a sample at ``c + d * t`` is the
    same point (bit for bit) whichever function takes it.
    """
    inv = np.linalg.inv(image.affine)
    c_idx = (axis_points(frame, heights) @ inv[:3, :3].T + inv[:3, 3])[:, ::-1]
    d_idx = (directions @ inv[:3, :3].T)[:, ::-1]
    return c_idx, d_idx


_CHUNK = 32  # mask samples per ray and pass of _first_crossing


def _first_crossing(mask: np.ndarray, image: Volume, frame: AxisFrame, heights: FloatArray,
                    directions: FloatArray, t: FloatArray) -> FloatArray:
    """``crossing_radius(sample_rays(mask, ..., order=1, cval=0), t)``, sampling less.

    The rays are sampled outwards :data:`_CHUNK` samples at a time (each pass starting on
    the last sample of the one before), and a ray stops once its first fall through 0.5
    is found: the samples beyond it, which the first crossing never reads, are not
    taken. The same sample values and the same interpolation between them, so the same
    radii.
    """
    n, m, k = len(directions), len(heights), len(t)
    c_idx, d_idx = _ray_coordinates(image, frame, heights, directions)
    radius = np.full((n, m), np.nan)
    ii, jj = (a.ravel() for a in np.indices((n, m)))
    step = t[1] - t[0]
    start = 0
    while len(ii) and start < k - 1:
        stop = min(k, start + _CHUNK)
        tt = t[start:stop]
        coords = c_idx[jj, None, :] + d_idx[ii, None, :] * tt[None, :, None]
        p = np.asarray(ndimage.map_coordinates(
            mask, np.moveaxis(coords, -1, 0), order=1, mode="grid-constant", cval=0.0,
            prefilter=False, output=np.float32), dtype=float)
        inside = p >= 0.5
        falls = inside[:, :-1] & ~inside[:, 1:]
        has = falls.any(axis=-1)
        q = np.argmax(falls, axis=-1)[has]
        rows = np.flatnonzero(has)
        a, b = p[rows, q], p[rows, q + 1]
        frac = np.clip((a - 0.5) / np.where(a != b, a - b, 1.0), 0.0, 1.0)
        radius[ii[has], jj[has]] = t[start + q] + frac * step
        ii, jj = ii[~has], jj[~has]
        start = stop - 1
    return radius


def _window_edge(coeffs: np.ndarray, image: Volume, frame: AxisFrame, heights: FloatArray,
                 directions: FloatArray, t: FloatArray, centre: FloatArray, *, order: int,
                 window_mm: float, polarity: Polarity) -> tuple[FloatArray, FloatArray]:
    """:func:`gradient_edge` of the rays' image profiles, sampled inside the windows only.

    The same values as sampling every ray over all of ``t`` (:func:`sample_rays`) and
    calling :func:`gradient_edge`: each window sample is the same interpolation at the
    same point, and the derivative inside a window is the same central difference; the
    samples outside the windows, which the edge never reads, are not computed.
    """
    if polarity not in ("falling", "rising", "either"):
        raise InputError(f"polarity must be 'falling', 'rising' or 'either'; got {polarity!r}")
    n, m, k = len(directions), len(heights), len(t)
    inwin = np.abs(t - centre[..., None]) <= window_mm             # NaN centre -> all False
    inwin[..., 0] = inwin[..., -1] = False                         # need both neighbours
    count = inwin.sum(axis=-1)
    first = np.argmax(inwin, axis=-1)                              # the window is contiguous
    width = int(count.max(initial=0))
    radius = np.full((n, m), np.nan)
    slope = np.full((n, m), np.nan)
    ii, jj = np.nonzero(count > 0)
    if width == 0:
        return radius, slope
    # Samples first - 1 .. first + width of each ray that has a window (within 0 .. k-1).
    kk = np.minimum(first[ii, jj, None] + np.arange(-1, width + 1), k - 1)   # (R, width+2)
    c_idx, d_idx = _ray_coordinates(image, frame, heights, directions)
    coords = c_idx[jj, None, :] + d_idx[ii, None, :] * t[kk][..., None]
    prof = ndimage.map_coordinates(coeffs, np.moveaxis(coords, -1, 0), order=order,
                                   mode="nearest", prefilter=False, output=np.float32)
    p = np.asarray(prof, dtype=float)
    step = float(t[1] - t[0])
    deriv = (p[:, 2:] - p[:, :-2]) / (2.0 * step)                  # at first .. first+width-1
    s = -deriv if polarity == "falling" else deriv if polarity == "rising" else np.abs(deriv)
    valid = np.arange(width)[None, :] < count[ii, jj, None]
    score = np.where(valid, s, -np.inf)
    q = np.argmax(score, axis=-1)
    rows = np.arange(len(ii))
    f0 = s[rows, q]
    fm = s[rows, np.maximum(q - 1, 0)]
    fp = s[rows, np.minimum(q + 1, width - 1)]
    ok = (q >= 1) & (q + 1 < count[ii, jj]) & (f0 > 0) & (f0 >= fm) & (f0 >= fp)
    denom = fm - 2.0 * f0 + fp
    off = np.where(denom < 0, 0.5 * (fm - fp) / np.where(denom < 0, denom, -1.0), 0.0)
    r = t[first[ii, jj] + q] + np.clip(off, -0.5, 0.5) * step
    radius[ii, jj] = np.where(ok, r, np.nan)
    slope[ii, jj] = np.where(ok, f0, np.nan)
    return radius, slope


def ray_edges(image: Volume, mask: ArrayLike, frame: AxisFrame, heights: ArrayLike, *,
              n_angles: int = 25, max_radius_mm: float | None = None,
              step_mm: float | None = None, window_mm: float = 3.0,
              polarity: Polarity = "falling", order: int = 3,
              crossing: Literal["first", "last"] = "first",
              coefficients: Volume | None = None) -> RayEdges:
    """Edge points on rays cast in the slices perpendicular to ``frame.axis``.

    Parameters
    ----------
    image : Volume
        The smoothed image, data (z, y, x).
    mask : array_like of bool or float, shape (z, y, x)
        Segmentation on ``image``'s grid; its 0.5 crossing along a ray centres the window.
    frame : AxisFrame
        Long axis; slice ``j`` is the plane through ``frame.origin + heights[j] * axis``.
    heights : array_like, shape (m,)
        Slice heights, mm, increasing (apex -> base).
    n_angles : int
        Rays per slice ``n``.
    max_radius_mm : float, optional
        Ray length; default: the distance from the axis to the farthest corner of the grid.
    step_mm : float, optional
        Sample step along a ray; default a quarter of the smallest voxel spacing.
    window_mm : float
        Half-width of the search window around the mask crossing, mm.
    polarity : {"falling", "rising", "either"}
        See :func:`gradient_edge`.
    order : int
        Interpolation order of the image (1 or 3); the mask is always linear.
    crossing : {"first", "last"}
        Which mask crossing centres the window (see :func:`crossing_radius`).
    coefficients : Volume, optional
        With ``order=3``: the image's :func:`cubic_coefficients`, when the caller has
        them; computed here otherwise.

    Returns
    -------
    RayEdges
    """
    data = np.asarray(image.data)
    if data.ndim != 3:
        raise InputError(f"ray_edges works on a 3-D image; got shape {data.shape}")
    m_arr = np.asarray(mask)
    if m_arr.shape != data.shape:
        raise InputError(f"mask shape {m_arr.shape} differs from the image's {data.shape}; "
                         "segment on the same grid")
    if order not in (1, 3):
        raise InputError(f"interpolation order must be 1 or 3; got {order}")
    h = np.asarray(heights, dtype=float).reshape(-1)
    theta, dirs = ray_directions(frame, n_angles)
    step = float(step_mm) if step_mm is not None else 0.25 * min(image.spacing)
    if max_radius_mm is None:
        corners = np.array([[z, y, x] for z in (0, data.shape[0] - 1)
                            for y in (0, data.shape[1] - 1) for x in (0, data.shape[2] - 1)])
        loc = frame.to_local(image.index_to_world(corners))
        max_radius_mm = float(np.hypot(loc[:, 0], loc[:, 1]).max())
    t = np.arange(0.0, max_radius_mm + 2 * step, step)
    if order == 1:
        grid = Volume(np.asarray(data, dtype=np.float32), image.affine)
    elif coefficients is None:
        grid = cubic_coefficients(image)
    elif coefficients.shape != tuple(n + 2 * PREPAD for n in data.shape):
        raise InputError(f"coefficients of shape {coefficients.shape} do not belong to the "
                         f"image of shape {data.shape}; compute them with "
                         "cubic_coefficients(image)")
    else:
        grid = coefficients
    mask32 = np.asarray(m_arr, dtype=np.float32)
    if crossing == "first":
        centre = _first_crossing(mask32, image, frame, h, dirs, t)
    else:
        mprof = sample_rays(mask32, image, frame, h, dirs, t, order=1, cval=0.0)
        centre = crossing_radius(mprof, t, which=crossing)
    radius, slope = _window_edge(np.asarray(grid.data), grid, frame, h, dirs, t, centre,
                                 order=order, window_mm=window_mm, polarity=polarity)
    status = np.where(np.isnan(centre), 1, np.where(np.isnan(radius), 2, 0)).astype(np.intp)
    points = axis_points(frame, h)[None, :, :] + radius[..., None] * dirs[:, None, :]
    return RayEdges(radius=radius, points=points, status=status, slope=slope, heights=h,
                    theta=theta)


def axis_points(frame: AxisFrame, heights: ArrayLike) -> FloatArray:
    """World points of the axis at ``heights`` mm along it, shape (m, 3)."""
    h = np.asarray(heights, dtype=float).reshape(-1)
    return frame.to_world(np.stack([np.zeros_like(h), np.zeros_like(h), h], axis=-1))
