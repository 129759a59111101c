"""The active surface on a dense volume (CT), started from the paper's extraction.

:func:`refine_stack` takes the contour stack of :func:`heartspline.imaging.extract` (its
long axis, slice planes and edge points), resamples the *unsmoothed* image on rays of the
same planes (:func:`~heartspline.segment.polar.sample_polar_frame`) and evolves the
explicit surface from those points (:func:`~heartspline.segment.active.evolve_endo`) with
the grey levels of the two tissues it separates (:func:`~heartspline.segment.active.ring_levels`)
and the edge at the half-way level: the boundary of a blurred step, where the extraction's
smoothing had moved the edge of a small, strongly curved cavity inwards. Noise is averaged
by the region bands along each ray and by the spline, not by smoothing the image.

The two ends, which the rays across the axis cannot see, are found by the same rule
(:func:`refine_ends`): on profiles along the axis through the apical cap and the basal
footprint, where the grey value crosses half-way between the plateaus inside and beyond
the end; the apex is the vertex of a paraboloid through the apical crossings. The
extraction's maximum-slope rule on the smoothed image placed the apex 0.16-0.39 mm out on
the LV phantoms. Ray planes are then added in the extraction's end margins (which it
leaves for its smoothing), so the fit closes the surface over a millimetre or so instead
of 4: the LV phantom's ES cavity -0.69 % (paper) -> -0.22 %.
"""

from __future__ import annotations

import numpy as np

from heartspline._typing import FloatArray
from heartspline.errors import FitError
from heartspline.geometry.contours import ContourStack
from heartspline.imaging.volume import Volume
from heartspline.segment.active import ActiveOptions, evolve_endo, ring_levels
from heartspline.segment.polar import sample_polar_frame

__all__ = ["CT_OPTIONS", "refine_ends", "refine_stack"]

#: Half-length of the axial profiles about the extraction's end, mm; the plateaus are
#: taken beyond a third of it on each side.
END_SEARCH_MM = 9.0
#: Fewest profiles with a crossing for an end to be refined (else the extraction's stays).
MIN_END_PROFILES = 6
#: Ray planes are added in the extraction's end margins up to this far from the apex tip
#: and from the base plane, mm (a voxel's partial volume at the base plane).
APEX_GAP_MM = 1.0
BASE_GAP_MM = 1.5

#: The active surface for CT: the edge half-way between the two tissues (no trabeculae
#: convention: the paper's surfaces are the boundaries themselves), no convex hull (the
#: artificial heart has dents), a short band (the phantom's wall is 4-8 mm thick), and a
#: field as fine as the dense data carry: 36 control values round the axis for 48 rays and
#: a control row every 4.5 mm for planes every 1.5 mm (24 x 6 mm smoothed the artificial
#: heart's bumps: edge points 0.08 mm RMS from the truth at level 3 against 0.04 for the
#: paper's own points; 36 x 4.5 mm: 0.025, measured by bench/segmentation_study.py).
CT_OPTIONS = ActiveOptions(band_mm=3.0, global_weight=0.5, edge_level=0.5, convex=False,
                           n_theta=36, z_spacing_mm=4.5, smoothing=0.02, step_mm=0.25,
                           tol_mm=0.002)


def _initial_radius(stack: ContourStack, angles: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Heights (K,) and radius (K, M) of the stack's points at ``angles``, per slice."""
    loc = stack.frame.to_local(stack.points)
    heights, radius = [], []
    for j in range(stack.n_slices):
        p = loc[stack.slice_index == j]
        if len(p) < 3:
            continue
        theta = np.mod(np.arctan2(p[:, 1], p[:, 0]), 2 * np.pi)
        order = np.argsort(theta)
        r = np.hypot(p[order, 0], p[order, 1])
        radius.append(np.interp(angles, theta[order], r, period=2 * np.pi))
        heights.append(float(np.mean(p[:, 2])))
    return np.asarray(heights), np.asarray(radius)


def _half_level_crossings(volume: Volume, starts: FloatArray, direction: FloatArray
                          ) -> FloatArray:
    """Offset (mm, along ``direction``) of the half-level crossing nearest each start.

    The image is sampled linearly (a partial-volume step crosses its half level at the
    boundary) on ``starts + t * direction``, ``|t| <= END_SEARCH_MM``; the half level lies
    between the medians of the first and the last third of each profile. NaN where the
    profile has no contrast or no crossing.
    """
    from scipy import ndimage

    dt = 0.25 * min(volume.spacing)
    t = np.arange(-END_SEARCH_MM, END_SEARCH_MM + dt / 2, dt)
    pts = starts[:, None, :] + t[None, :, None] * direction
    idx = volume.world_to_index(pts.reshape(-1, 3)).T
    prof = ndimage.map_coordinates(np.asarray(volume.data, dtype=np.float32), idx, order=1,
                                   mode="nearest").reshape(len(starts), len(t))
    third = len(t) // 3
    inner = np.median(prof[:, :third], axis=1)
    outer = np.median(prof[:, -third:], axis=1)
    f = prof - 0.5 * (inner + outer)[:, None]
    out = np.full(len(starts), np.nan)
    for i in np.flatnonzero(np.abs(inner - outer) > 1e-6):
        j = np.flatnonzero(np.sign(f[i, :-1]) != np.sign(f[i, 1:]))
        if len(j):
            k = j[np.argmin(np.abs(t[j]))]
            out[i] = t[k] + dt * f[i, k] / (f[i, k] - f[i, k + 1])
    return out


def refine_ends(volume: Volume, stack: ContourStack) -> dict[str, float] | None:
    r"""Heights of the apex tip and of the base plane by the half-level rule, local mm.

    Profiles along the axis start at the extraction's end heights
    (``stack.meta["extent"]``): through the basal plane at the points of the last contour
    drawn in to 0.6 of its radius, and through the apical cap at the first contour's
    points drawn in to 0.1 and 0.2 of its radius (near the tip, where the cap meets the
    profiles nearly square on); the base is the median crossing, the apex the vertex of
    the paraboloid :math:`z = z_0 + a \rho^2` through the apical
    crossings (a least-squares fit, the axis through the tip as the extraction's).

    Returns
    -------
    dict or None
        ``z_apex_mm`` and ``z_base_mm`` where each end had :data:`MIN_END_PROFILES`
        crossings (the other keeps the extraction's value); None without an extent.
    """
    ext = stack.meta.get("extent")
    if not ext or "z_base_mm" not in ext or "z_apex_mm" not in ext:
        return None
    frame = stack.frame
    loc = frame.to_local(stack.points)
    first, last = loc[stack.slice_index == 0], loc[stack.slice_index == stack.n_slices - 1]
    out = {"z_apex_mm": float(ext["z_apex_mm"]), "z_base_mm": float(ext["z_base_mm"])}
    base_xy = 0.6 * last[:, :2]
    d = _half_level_crossings(volume, frame.to_world(np.column_stack(
        [base_xy, np.full(len(base_xy), out["z_base_mm"])])), frame.axis)
    if np.sum(np.isfinite(d)) >= MIN_END_PROFILES:
        out["z_base_mm"] += float(np.nanmedian(d))
    apex_xy = np.concatenate([0.1 * first[:, :2], 0.2 * first[:, :2]])
    d = _half_level_crossings(volume, frame.to_world(np.column_stack(
        [apex_xy, np.full(len(apex_xy), out["z_apex_mm"])])), -frame.axis)
    ok = np.isfinite(d)
    if np.sum(ok) >= MIN_END_PROFILES:
        z = out["z_apex_mm"] - d[ok]
        rho2 = np.sum(apex_xy[ok] ** 2, axis=1)
        z0, a = np.linalg.lstsq(np.column_stack([np.ones_like(rho2), rho2]), z, rcond=None)[0]
        if a > 0:                                  # a rounded cap: its vertex is the tip
            out["z_apex_mm"] = float(z0)
    return out


def _with_end_planes(heights: FloatArray, radius: FloatArray, ends: dict[str, float]
                     ) -> tuple[FloatArray, FloatArray]:
    """Add ray planes in the extraction's end margins, at its own plane step.

    Down to :data:`APEX_GAP_MM` above the apex tip, started on a paraboloid through the
    first contour; up to :data:`BASE_GAP_MM` below the base plane, started at the last.
    """
    step = float(np.median(np.diff(heights)))
    z_apex, z_base = ends["z_apex_mm"], ends["z_base_mm"]
    low = heights[0] - step * np.arange(1, 64)
    low = low[low > z_apex + APEX_GAP_MM][::-1]
    high = heights[-1] + step * np.arange(1, 64)
    high = high[high < z_base - BASE_GAP_MM]
    span = max(heights[0] - z_apex, 1e-6)
    r_low = radius[0] * np.sqrt(np.clip((low - z_apex) / span, 0.0, 1.0))[:, None]
    r_high = np.repeat(radius[-1:], len(high), axis=0)
    return (np.concatenate([low, heights, high]),
            np.concatenate([r_low, radius, r_high], axis=0))


def refine_stack(volume: Volume, stack: ContourStack, options: ActiveOptions = CT_OPTIONS,
                 *, n_angles: int | None = None) -> ContourStack:
    """Evolve the active surface from an extracted contour stack.

    Parameters
    ----------
    volume : Volume
        The 3-D image the stack was extracted from (unsmoothed).
    stack : ContourStack
        Edge points on planes perpendicular to ``stack.frame.axis``.
    options : ActiveOptions
        Default :data:`CT_OPTIONS`.
    n_angles : int, optional
        Rays per plane (default: the stack's own).

    Returns
    -------
    ContourStack
        The converged surface, one contour of ``n_angles`` points per plane (the
        extraction's planes and those added in its end margins), on the same frame;
        ``meta["active"]`` holds the iterations and convergence, ``meta["extent"]`` the
        ends found by :func:`refine_ends` (the extraction's under ``"extraction"``).

    Raises
    ------
    FitError
        When the evolution does not converge.
    """
    m = int(n_angles or stack.meta.get("n_angles") or 48)
    angles = 2 * np.pi * np.arange(m) / m
    heights, r0 = _initial_radius(stack, angles)
    ends = refine_ends(volume, stack)
    if ends is not None and len(heights) > 1:
        heights, r0 = _with_end_planes(heights, r0, ends)
    polar = sample_polar_frame(volume, stack.frame, heights, n_angles=m,
                               max_radius_mm=float(r0.max()) * 1.5 + 10.0)
    levels = ring_levels(polar, r0)
    if np.any(~np.isfinite(np.concatenate(levels))):
        raise FitError("the active surface found no grey levels on one side of the "
                       "extracted surface; expected a surface inside the image")
    ev = evolve_endo(polar, heights, r0, options, levels=levels)
    if not ev.converged:
        raise FitError(f"the active surface did not converge in {ev.iterations} iterations "
                       f"(last step {ev.history[-1]:.3f} mm); use --method paper")
    pts = polar.points(ev.radius)                                  # (K, M, 3)
    meta = {**stack.meta, "active": {"iterations": ev.iterations, "converged": ev.converged,
                                     "options": {k: v for k, v in vars(options).items()},
                                     "levels": [lv.tolist() for lv in levels]}}
    if ends is not None:
        meta["extent"] = {**stack.meta["extent"], **ends,
                          "method": "half level between the plateaus along the axis "
                                    "(active surface), apex at the paraboloid vertex",
                          "extraction": {k: stack.meta["extent"][k]
                                         for k in ("z_apex_mm", "z_base_mm")}}
    return ContourStack(pts.reshape(-1, 3), np.repeat(np.arange(len(heights)), m),
                        stack.frame, np.transpose(pts, (1, 0, 2)), stack.label,
                        {**meta, "n_angles": m})

