"""Where a structure ends along its long axis: the apex tip and the base plane.

The rays of :mod:`.edges` run across the axis, so they cannot see the two ends of a
structure, and the slices nearest the ends are not cast at all (partial volume). Here
the paper's border rule — the grey level changes fastest — is applied *along* the
axis: profiles parallel to the axis are sampled through the mask's two ends and the
edge is the maximum slope, refined by a parabola, as on the rays. The base plane is
the median edge height over profiles spread across the basal footprint; the apex is
the median over profiles through the tip. Heights are local z of the frame (mm).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import ndimage

from heartspline._typing import FloatArray
from heartspline.geometry.frames import AxisFrame
from heartspline.imaging.edges import PREPAD, Polarity, gradient_edge
from heartspline.imaging.volume import Volume

__all__ = ["align_to_base", "apex_vertex", "axial_extent", "fit_plane"]

_PROFILES = 64
#: Voxels of image kept around the samples when the cubic coefficients are computed on a
#: block: the B-spline prefilter's boundary effect decays as 0.268^k, so 24 voxels leave
#: the values within 1e-13 of those on the whole image (relative to its range).
_BLOCK_MARGIN = 24


def _profiles(image: Volume, starts: FloatArray, direction: FloatArray, t: FloatArray,
              coefficients: Volume | None = None) -> FloatArray:
    """Image values at ``starts + t * direction`` (world mm), shape (P, K), cubic.

    The values of ``map_coordinates(order=3, mode="nearest")`` on the whole image:
    from ``coefficients`` (:func:`~heartspline.imaging.edges.cubic_coefficients`) when
    given, otherwise with the cubic prefilter run on the block the samples touch (+ a
    margin) only.
    """
    pts = starts[:, None, :] + t[None, :, None] * direction
    if coefficients is not None:
        vals = ndimage.map_coordinates(coefficients.data,
                                       coefficients.world_to_index(pts.reshape(-1, 3)).T,
                                       order=3, mode="nearest", prefilter=False,
                                       output=np.float32)
        return np.asarray(vals.reshape(len(starts), len(t)), dtype=float)
    idx = image.world_to_index(pts.reshape(-1, 3))
    shape = np.asarray(image.data.shape)
    # At least the margin's depth of image inside every face, even for samples far outside.
    lo = np.clip(np.floor(idx.min(axis=0)).astype(int) - _BLOCK_MARGIN, 0,
                 np.maximum(shape - 1 - _BLOCK_MARGIN, 0))
    hi = np.clip(np.ceil(idx.max(axis=0)).astype(int) + _BLOCK_MARGIN + 1,
                 np.minimum(_BLOCK_MARGIN + 1, shape), shape)
    block = np.asarray(image.data[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]], dtype=np.float32)
    coeffs = ndimage.spline_filter(np.pad(block, PREPAD, mode="edge"), order=3,
                                   output=np.float64, mode="nearest")
    vals = ndimage.map_coordinates(coeffs, (idx - lo + PREPAD).T, order=3, mode="nearest",
                                   prefilter=False, output=np.float32)
    return np.asarray(vals.reshape(len(starts), len(t)), dtype=float)


def _end_points(image: Volume, local: FloatArray, frame: AxisFrame, end: int,
                window_mm: float, polarity: Polarity, footprint: float,
                coefficients: Volume | None) -> FloatArray:
    """World edge points found on axis-parallel profiles through one end of the mask.

    ``end = +1`` is the base (max local z), ``-1`` the apex (min local z); profiles
    start at the mask's extreme height, at mask points within ``footprint`` of the end
    section's radius from its centre.
    """
    s = local[:, 2]
    tip = s.max() if end > 0 else s.min()
    step = max(image.spacing)
    near = local[np.abs(s - tip) <= 2.0 * step]
    rho = np.hypot(near[:, 0] - near[:, 0].mean(), near[:, 1] - near[:, 1].mean())
    inner = near[rho <= footprint * max(float(rho.max()), 1e-9)]
    if len(inner) > _PROFILES:
        inner = inner[np.linspace(0, len(inner) - 1, _PROFILES).astype(int)]
    starts = frame.to_world(np.column_stack([inner[:, 0], inner[:, 1],
                                             np.full(len(inner), tip)]))
    direction = frame.axis * float(end)  # outwards through this end
    dt = 0.25 * min(image.spacing)
    t = np.arange(-3.0 * window_mm, 3.0 * window_mm + dt / 2, dt)
    prof = _profiles(image, starts, direction, t, coefficients)
    edge, _ = gradient_edge(prof, t, np.zeros(len(prof)), window_mm=2.0 * window_mm,
                            polarity=polarity)
    ok = np.isfinite(edge)
    return np.asarray(starts[ok] + edge[ok, None] * direction)


def fit_plane(points: FloatArray) -> tuple[FloatArray, FloatArray, float]:
    """Least-squares plane (centroid, unit normal, RMS residual mm) of (N, 3) points."""
    c = points.mean(axis=0)
    _, sv, vt = np.linalg.svd(points - c, full_matrices=False)
    return c, vt[2], float(sv[2] / np.sqrt(len(points)))


def apex_vertex(image: Volume, local_points: FloatArray, frame: AxisFrame, *,
                window_mm: float = 3.0, polarity: Polarity = "falling",
                coefficients: Volume | None = None) -> FloatArray | None:
    """The apex tip, world mm: vertex of a paraboloid fitted to the apical edge points.

    Edge points on axis-parallel profiles near the tip are fitted by
    :math:`z = z_0 + a((x - x_0)^2 + (y - y_0)^2)` (linear least squares in
    :math:`1, x, y, x^2 + y^2`); the vertex :math:`(x_0, y_0, z_0)` is the tip, where
    the surface is perpendicular to the axis. ``None`` when too few edges are found or
    the cap is not rounded (a <= 0 in the apex -> base direction). Arguments as in
    :func:`axial_extent`.
    """
    pts = _end_points(image, local_points, frame, -1, window_mm, polarity, 0.5, coefficients)
    if len(pts) < 6:
        return None
    q = frame.to_local(pts)
    x, y, z = q[:, 0], q[:, 1], q[:, 2]
    a_mat = np.column_stack([np.ones_like(x), x, y, x * x + y * y])
    c0, c1, c2, a = np.linalg.lstsq(a_mat, z, rcond=None)[0]
    if a <= 0:
        return None
    x0, y0 = -c1 / (2 * a), -c2 / (2 * a)
    if np.hypot(x0 - x.mean(), y0 - y.mean()) > 3 * max(image.spacing) + np.ptp(x):
        return None
    z0 = c0 - a * (x0 * x0 + y0 * y0)
    return np.asarray(frame.to_world([x0, y0, z0]))


def align_to_base(image: Volume, local_points: FloatArray, frame: AxisFrame, *,
                  window_mm: float = 3.0, polarity: Polarity = "falling",
                  max_tilt_deg: float = 25.0, coefficients: Volume | None = None
                  ) -> tuple[AxisFrame, dict[str, Any]]:
    """Turn the long axis perpendicular to a flat base, when the structure has one.

    The base edge points (maximum slope along the axis across the basal footprint) are
    fitted by a plane; when it is flat to within one voxel and within ``max_tilt_deg``
    of the current axis, the axis becomes its normal — short-axis slices parallel to
    the base, as in clinical short-axis imaging — keeping the origin and direction.
    Other arguments as in :func:`axial_extent`.

    Returns
    -------
    frame : AxisFrame
        The aligned frame (or the given one).
    info : dict
        The plane fit: ``base_point``, ``base_normal``, ``base_rms_mm``, ``aligned``.
    """
    pts = _end_points(image, local_points, frame, +1, window_mm, polarity, 0.6, coefficients)
    info: dict[str, Any] = {"aligned": False, "n_base_points": len(pts)}
    if len(pts) < 6:
        return frame, info
    c, n, rms = fit_plane(pts)
    if n @ frame.axis < 0:
        n = -n
    tilt = float(np.degrees(np.arccos(np.clip(n @ frame.axis, -1.0, 1.0))))
    info.update({"base_point": c.tolist(), "base_normal": n.tolist(), "base_rms_mm": rms,
                 "tilt_deg": tilt})
    if rms <= max(image.spacing) and tilt <= max_tilt_deg:
        info["aligned"] = True
        return AxisFrame(origin=frame.origin, axis=n, reference=frame.reference), info
    return frame, info


def axial_extent(image: Volume, local_points: FloatArray, frame: AxisFrame, *,
                 window_mm: float = 3.0, polarity: Polarity = "falling",
                 coefficients: Volume | None = None) -> dict[str, Any]:
    """Sub-voxel heights of the apex tip and of the base plane along ``frame.axis``.

    Parameters
    ----------
    image : Volume
        The smoothed image the mask was segmented from.
    local_points : ndarray, shape (N, 3)
        The mask's voxel centres in the frame's local coordinates, mm.
    frame : AxisFrame
        Long axis, apex -> base.
    window_mm : float
        Half-width of the edge search around the mask's end, mm.
    polarity : {"falling", "rising", "either"}
        Expected change of the grey level going out of the structure.
    coefficients : Volume, optional
        :func:`~heartspline.imaging.edges.cubic_coefficients` of ``image``, when the
        caller has them; otherwise the cubic prefilter runs on the block of image each
        end's profiles touch.

    Returns
    -------
    dict
        ``z_apex_mm``, ``z_base_mm`` (local heights, medians over the profiles), and
        how many profiles found an edge at each end (``n_apex``, ``n_base``). Where
        none does, the mask's own end is returned.
    """
    out: dict[str, Any] = {"method": "maximum slope along the axis (paper Sec. 4.1, step 4)"}
    for name, end, footprint in (("base", +1, 0.6), ("apex", -1, 0.25)):
        pts = _end_points(image, local_points, frame, end, window_mm, polarity, footprint,
                          coefficients)
        z = frame.to_local(pts)[:, 2] if len(pts) else np.empty(0)
        mask_end = local_points[:, 2].max() if end > 0 else local_points[:, 2].min()
        out[f"z_{name}_mm"] = float(np.median(z)) if len(z) else float(mask_end)
        out[f"n_{name}"] = len(z)
    return out
