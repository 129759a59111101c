"""The active surface on a dense volume (CT), started from the paper's extraction.

:func:`refine_stack` takes the contour stack of :func:`heartspline.imaging.extract` (its
long axis, slice planes and edge points), resamples the *unsmoothed* image on rays of the
same planes (:func:`~heartspline.segment.polar.sample_polar_frame`) and evolves the
explicit surface from those points (:func:`~heartspline.segment.active.evolve_endo`) with
the grey levels of the two tissues it separates (:func:`~heartspline.segment.active.ring_levels`)
and the edge at the half-way level: the boundary of a blurred step, where the extraction's
smoothing had moved the edge of a small, strongly curved cavity inwards. Noise is averaged
by the region bands along each ray and by the spline, not by smoothing the image.
"""

from __future__ import annotations

import numpy as np

from heartspline._typing import FloatArray
from heartspline.errors import FitError
from heartspline.geometry.contours import ContourStack
from heartspline.imaging.volume import Volume
from heartspline.segment.active import ActiveOptions, evolve_endo, ring_levels
from heartspline.segment.polar import sample_polar_frame

__all__ = ["CT_OPTIONS", "refine_stack"]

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
        The converged surface, one contour of ``n_angles`` points per plane, on the same
        frame; ``meta["active"]`` holds the iterations and convergence.

    Raises
    ------
    FitError
        When the evolution does not converge.
    """
    m = int(n_angles or stack.meta.get("n_angles") or 48)
    angles = 2 * np.pi * np.arange(m) / m
    heights, r0 = _initial_radius(stack, angles)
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
    return ContourStack(pts.reshape(-1, 3), np.repeat(np.arange(len(heights)), m),
                        stack.frame, np.transpose(pts, (1, 0, 2)), stack.label,
                        {**meta, "n_angles": m})

