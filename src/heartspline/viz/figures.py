"""Old home of every figure, kept only while ``study/present.py`` imports it; do not use.

The figures now live by purpose: :mod:`heartspline.viz.paper_figures` (the paper's
Figs. 3-11), :mod:`heartspline.viz.fit_figures` (residuals) and
:mod:`heartspline.viz.clinical_figures` (slice overlays, volume curve, bull's-eye).
This re-export goes once its last caller imports from those modules.
"""

from heartspline.viz.clinical_figures import (
    fig_bullseye,
    fig_slice_overlays,
    fig_volume_curve,
    slice_intersections,
)
from heartspline.viz.fit_figures import fig_error_by_height, fig_residual_map, rms_by_height
from heartspline.viz.paper_figures import (
    fig_local_modification,
    fig_point_cloud,
    fig_roi,
    fig_slice_fit,
    fig_surface,
)

__all__ = [
    "fig_bullseye",
    "fig_error_by_height",
    "fig_local_modification",
    "fig_point_cloud",
    "fig_residual_map",
    "fig_roi",
    "fig_slice_fit",
    "fig_slice_overlays",
    "fig_surface",
    "fig_volume_curve",
    "rms_by_height",
    "slice_intersections",
]
