"""heartspline.viz: figures by purpose, the interactive 3-D viewer and the HTML report.

:mod:`~heartspline.viz.paper_figures` reproduces the paper's Figs. 3-11,
:mod:`~heartspline.viz.fit_figures` shows the fit residuals and
:mod:`~heartspline.viz.clinical_figures` what a clinician checks (the models over every
slice, the volume curve, the bull's-eye). matplotlib and plotly are imported inside the
functions that draw, so importing this package stays cheap.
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
from heartspline.viz.report import format_value, unit_of, write_report
from heartspline.viz.viewer import write_viewer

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
    "format_value",
    "rms_by_height",
    "slice_intersections",
    "unit_of",
    "write_report",
    "write_viewer",
]
