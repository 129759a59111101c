r"""Volume conventions of short-axis stacks: the model's volume as disc summation counts it.

A short-axis stack samples the heart on planes a slice spacing :math:`h` apart.
Clinical disc summation (Simpson's rule of the guidelines), and voxel counting of a
label map, count every contour as a *slab* one spacing thick,
:math:`V_\text{discs} = h \sum_i A_i`: the basal contour stands for the half slab
above its plane as well as the half below, and the apical one for the half slab
beyond it. A surface fitted to the same contours ends where the data end — at the
basal contour plane, closed at an apex pole extrapolated below the last contour — so
its volume is systematically not the disc figure (on a 10 mm stack, the basal half
slab alone is 5 % of an EDV).

Two conventions, stated with every volume (``docs/conventions.md``):

``"surface"``
    The model's own closed volume (:func:`heartspline.analysis.measure`): right for
    dense data (CT, isotropic label maps) whose points reach the ends of the organ.
``"slabs"``
    The model between the outermost contour planes :math:`z_1 < \dots < z_n`, plus a
    prism half a spacing deep on each end contour — the model closed half a spacing
    beyond the outermost contours, as disc summation does, at the apex as at the base:

    .. math::

        V_\text{slabs} = \int_{z_1}^{z_n} A(z)\,dz + \tfrac{h}{2}\,(A(z_1) + A(z_n)),

    with :math:`A(z)` the model's cross-section in the plane at height :math:`z`. On a
    cylinder this is :math:`n h A`, disc summation exactly; where :math:`A(z)` is linear
    between slices it equals :math:`h \sum_i A(z_i)`; in general it differs from disc
    summation only by the smooth interpolation between slices.

Cross-sections are found without meshing: the model is evaluated on a fine (u, v)
grid, each meridian (fixed u) is cut by the plane by linear interpolation in v, and the
polygon of the cut points is measured by the shoelace formula.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.errors import FitError, InputError
from heartspline.geometry.contours import SPARSE_SPACING_MM
from heartspline.geometry.frames import AxisFrame
from heartspline.models import ModelBase

__all__ = ["SLAB_SPACING_MM", "cross_section_areas", "cross_sections",
           "default_convention", "slab_volume_ml"]

Convention = Literal["slabs", "surface"]

#: Stacks with a slice spacing at or above this (mm) use ``"slabs"`` by default.
SLAB_SPACING_MM = SPARSE_SPACING_MM

_N_U = 512          # meridians: the polygon's area error is ~ (2 pi / n)^2 / 6 ~ 1e-5
_N_V = 1024         # samples per meridian for the plane cut (linear interpolation)
_N_GAUSS = 6        # Gauss-Legendre nodes per inter-slice interval


def default_convention(slice_spacing_mm: float | None) -> Convention:
    """``"slabs"`` for sparse stacks (spacing >= :data:`SLAB_SPACING_MM`), else ``"surface"``.

    ``None`` (points without slices: a mesh, a point cloud) gives ``"surface"``.
    """
    if slice_spacing_mm is None or not np.isfinite(slice_spacing_mm):
        return "surface"
    return "slabs" if slice_spacing_mm >= SLAB_SPACING_MM else "surface"


def cross_sections(model: ModelBase, frame: AxisFrame, heights_mm: ArrayLike, *,
                   n_u: int = _N_U, n_v: int = _N_V, tolerance_mm: float = 0.05) -> FloatArray:
    """The model's sections by planes perpendicular to ``frame.axis``, as polygons.

    Parameters
    ----------
    model : ModelBase
        A closed model (periodic in u).
    frame : AxisFrame
        The planes are ``z' = h`` in this frame's local coordinates (for a short-axis
        stack, the stack's own frame: its axis is the slice normal).
    heights_mm : array_like, shape (k,)
        Plane heights along ``frame.axis``, mm.
    n_u, n_v : int
        Meridians and samples per meridian of the evaluation grid.
    tolerance_mm : float
        A plane up to this far beyond a meridian's end cuts it at its end point (the
        model's base ring lies on the basal contour plane only to rounding).

    Returns
    -------
    ndarray, shape (k, n_u, 2)
        Each section's vertices (one per meridian, in u order) in the frame's local
        x', y', mm.

    Raises
    ------
    FitError
        A plane misses some meridian of the model (it lies beyond the model's end on
        that side).
    """
    if not model.closed:
        raise InputError("cross-sections need a closed model (periodic in u); this one is "
                         "the paper's open surface: fit with closed=True")
    h = np.atleast_1d(np.asarray(heights_mm, dtype=float))
    uu = np.arange(n_u) / n_u
    local = frame.to_local(model.evaluate_grid(uu, np.linspace(0.0, 1.0, n_v)))
    z = local[..., 2]
    out = np.empty((len(h), n_u, 2))
    for i in range(n_u):  # one interpolation per meridian, all planes at once
        zi = np.maximum.accumulate(z[i])     # the first crossing, should a meridian fold
        inside = (h >= zi[0] - tolerance_mm) & (h <= zi[-1] + tolerance_mm)
        if not inside.all():
            bad = float(h[~inside][0])
            raise FitError(f"the plane at {bad:.2f} mm along the axis misses the model "
                           f"(meridian u={uu[i]:.3f} spans {zi[0]:.2f}..{zi[-1]:.2f} mm); "
                           "the model does not reach that slice")
        out[:, i, 0] = np.interp(h, zi, local[i, :, 0])
        out[:, i, 1] = np.interp(h, zi, local[i, :, 1])
    return out


def cross_section_areas(model: ModelBase, frame: AxisFrame, heights_mm: ArrayLike, *,
                        tolerance_mm: float = 0.05) -> FloatArray:
    """Areas (mm^2, shape (k,)) of :func:`cross_sections` by the shoelace formula."""
    xy = cross_sections(model, frame, heights_mm, tolerance_mm=tolerance_mm)
    x, y = xy[..., 0], xy[..., 1]
    return np.asarray(0.5 * np.abs(np.sum(x * np.roll(y, -1, axis=1)
                                          - np.roll(x, -1, axis=1) * y, axis=1)))


def slab_volume_ml(model: ModelBase, frame: AxisFrame, heights_mm: ArrayLike,
                   spacing_mm: float) -> dict[str, float]:
    """The model's volume in the ``"slabs"`` convention, and its parts.

    Parameters
    ----------
    model : ModelBase
        A closed model fitted to the stack.
    frame : AxisFrame
        The stack's frame (axis = slice normal, apex -> base).
    heights_mm : array_like, shape (n,)
        Heights of the stack's contours along ``frame.axis``, mm (any order).
    spacing_mm : float
        Slice spacing h, mm: each end contour adds a prism h / 2 deep. Where an end
        plane lies beyond the model's rim on some meridians (contours that are not quite
        perpendicular to the axis, as from separately planned slices: the rim follows the
        contour, not the mean plane), the section is taken where the model is whole and
        the prism reaches over the gap (at most h / 2 of it is allowed).

    Returns
    -------
    dict
        ``volume_ml`` (the slab volume), ``between_ml`` (the model between the outermost
        contour planes), ``apex_half_slab_ml``, ``base_half_slab_ml``, and the end
        sections ``apex_area_mm2``, ``base_area_mm2``.
    """
    h = np.unique(np.asarray(heights_mm, dtype=float))
    if len(h) == 0:
        raise InputError("slab volume needs at least one contour height; got none")
    if not np.isfinite(spacing_mm) or spacing_mm <= 0:
        raise InputError(f"slice spacing must be a positive number of mm; got {spacing_mm!r}")
    rim = frame.to_local(model.evaluate_grid(np.arange(_N_U) / _N_U, [0.0, 1.0]))[..., 2]
    whole_lo, whole_hi = float(rim[:, 0].max()), float(rim[:, 1].min())
    first, last = max(h[0], whole_lo), min(h[-1], whole_hi)
    half_h = 0.5 * float(spacing_mm)
    if first - h[0] > half_h or h[-1] - last > half_h or last <= first:
        raise FitError(f"the model does not reach its outermost contours (contours "
                       f"{h[0]:.1f}..{h[-1]:.1f} mm, model whole over {whole_lo:.1f}.."
                       f"{whole_hi:.1f} mm along the axis); the slab volume is undefined")
    h = np.concatenate([[first], h[(h > first) & (h < last)], [last]])
    nodes, weights = np.polynomial.legendre.leggauss(_N_GAUSS)
    lo, hi = h[:-1], h[1:]
    z = (0.5 * (hi - lo)[:, None] * nodes[None] + 0.5 * (hi + lo)[:, None]).ravel()
    w = (0.5 * (hi - lo)[:, None] * weights[None]).ravel()
    areas = cross_section_areas(model, frame, np.concatenate([h[[0, -1]], z]))
    a_apex, a_base, inner = float(areas[0]), float(areas[1]), areas[2:]
    between = float(inner @ w) / 1000.0
    apex = (half_h + first - float(np.min(heights_mm))) * a_apex / 1000.0
    base = (half_h + float(np.max(heights_mm)) - last) * a_base / 1000.0
    return {"volume_ml": between + apex + base, "between_ml": between,
            "apex_half_slab_ml": apex, "base_half_slab_ml": base,
            "apex_area_mm2": a_apex, "base_area_mm2": a_base}
