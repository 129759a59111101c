"""What a reader of one study sees: its figures, the 3-D viewer and the HTML report.

:func:`write_fit_views` draws the paper's figures once per study (of the headline
surface), the clinical ones (residual map, overlays of every fitted surface on the
image slices, bull's-eye, error by height) and writes ``viewer.html`` and
``report.html``; :func:`write_ef_views` does the same for an ED/ES pair. Each figure is
an optional step: one that fails is a warning in the report, never a lost study.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from heartspline.fitting.residuals import closest_points
from heartspline.geometry import ContourStack
from heartspline.imaging import Volume
from heartspline.models import ModelBase
from heartspline.study.outputs import optional_step
from heartspline.study.progress import Progress

__all__ = ["report_metrics", "write_ef_views", "write_fit_views"]

_FIGURE_POINTS = 20_000
#: Each surface's own numbers shown in a report, in this order.
SURFACE_QUANTITIES = ("volume_ml", "volume_surface_ml", "volume_slabs_ml", "volume_discs_ml",
                      "surface_area_cm2", "fit_rms_mm", "fit_max_mm", "fit_p95_mm",
                      "n_points", "n_slices", "iges_max_deviation_mm")


def _points(stack: ContourStack | np.ndarray) -> np.ndarray:
    return stack.points if isinstance(stack, ContourStack) else np.asarray(stack)


def report_metrics(metrics: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The report's two tables: clinical numbers, and each surface's own numbers labelled.

    Returns
    -------
    headline : dict
        The top-level scalars (EDV, LV mass, convention...).
    per_surface : dict
        ``"<surface>: <quantity>"`` -> value for every surface's volume (in both
        conventions), area and fit residuals.
    """
    headline = {k: v for k, v in metrics.items() if not isinstance(v, dict | list)}
    per: dict[str, Any] = {}
    for name, vals in metrics.get("surfaces", {}).items():
        for q in SURFACE_QUANTITIES:
            if q in vals:
                per[f"{name}: {q}"] = vals[q]
    for kind, vals in metrics.get("comparison", {}).items():
        for k, v in vals.items():
            if isinstance(v, int | float) and not isinstance(v, bool):
                per[f"{kind} model: {k}"] = v
    return headline, per


def _paper_figures(models: Mapping[str, ModelBase], stacks: Mapping[str, Any], name: str,
                   volume: Volume | None, figdir: Path, options: Any,
                   warnings: list[str]) -> list[Path]:
    from heartspline.viz import paper_figures as figures

    model, stack = models[name], stacks[name]
    sample = _points(stack)[:: max(1, len(_points(stack)) // _FIGURE_POINTS)]
    figs: list[Path] = []
    nu, nv = model.surface.shape
    with optional_step("figure 3 (local modification)", warnings):
        figs += figures.fig_local_modification(model, nu // 2, nv // 2, 8.0,
                                               figdir / "fig03_local_modification")
    if volume is not None and isinstance(stack, ContourStack):
        thr = stack.meta.get("threshold")
        if thr is not None and not volume.labels:
            with optional_step("figure 4 (ROI)", warnings):
                mask = np.asarray(volume.data > float(thr))
                k = np.linspace(0, volume.shape[0] - 1, 6)[1:-1].round().astype(int)
                figs += figures.fig_roi(volume, mask, list(k), figdir / "fig04_roi")
        with optional_step("figure 9 (slice fit)", warnings):
            figs += figures.fig_slice_fit(volume, stack, model, stack.n_slices // 2,
                                          figdir / "fig09_slice_fit")
    with optional_step("figure 5 (point cloud)", warnings):
        figs += figures.fig_point_cloud(sample, figdir / "fig05_point_cloud")
    number = {"cartesian": "fig10", "cylindrical": "fig11"}
    shown = {options.model: model, **{k: models[f"{k}_{name}"] for k in options.compare}}
    for kind, m in shown.items():
        with optional_step(f"the {kind} surface figure", warnings):
            figs += figures.fig_surface(m, figdir / f"{number.get(kind, 'fig')}_{kind}_surface",
                                        title=f"{kind} B-spline surface ({name})")
    return figs


def _clinical_figures(models: Mapping[str, ModelBase], stacks: Mapping[str, Any], name: str,
                      volume: Volume | None, metrics: Mapping[str, Any], figdir: Path,
                      options: Any, warnings: list[str]) -> list[Path]:
    from heartspline import viz as figures

    model = models[name]
    sample = _points(stacks[name])[:: max(1, len(_points(stacks[name])) // _FIGURE_POINTS)]
    dist = closest_points(model, sample)[2]
    figs: list[Path] = []
    with optional_step("the residual map", warnings):
        figs += figures.fig_residual_map(model, sample, dist, figdir / "residual_map")
    fitted = {k: m for k, m in models.items() if k in stacks}
    if volume is not None and any(isinstance(s, ContourStack) for s in stacks.values()):
        with optional_step("the slice overlays", warnings):
            figs += figures.fig_slice_overlays(
                volume, fitted, figdir / "overlays",
                contours={k: s for k, s in stacks.items() if isinstance(s, ContourStack)},
                title=_overlay_title(metrics))
    if "regional" in metrics:
        with optional_step("the bull's-eye", warnings):
            figs += figures.fig_bullseye(np.asarray(metrics["regional"]["thickness_mean_mm"],
                                                    dtype=float),
                                         figdir / "bullseye_wall_thickness",
                                         label="wall thickness (mm)")
    if options.compare:
        with optional_step("the error-by-height figure", warnings):
            heights = model.frame.to_local(sample)[:, 2]
            errors = {options.model: (heights, dist)}
            for kind in options.compare:
                errors[kind] = (heights, closest_points(models[f"{kind}_{name}"], sample)[2])
            figs += figures.fig_error_by_height(errors, figdir / "error_by_height")
    return figs


def _overlay_title(metrics: Mapping[str, Any]) -> str:
    phase = metrics.get("phase")
    label = metrics.get("cardiac_phase")
    return "fitted surfaces on the image" + (
        f", phase {phase}" if phase is not None else "") + (f" ({label})" if label else "")


def write_fit_views(result: Any, out: Path, options: Any, geometry: Mapping[str, Any],
                    truth: Mapping[str, Any] | None, volume: Volume | None,
                    progress: Progress) -> None:
    """Figures, ``viewer.html`` and ``report.html`` of one fit study (into ``out``)."""
    from heartspline.study.options import options_dict
    from heartspline.study.truth import truth_by_metric
    from heartspline.viz.report import write_report
    from heartspline.viz.viewer import write_viewer

    progress("drawing figures, the viewer and the report")
    name = result.metrics["surface"]
    figdir = out / "figures"
    figdir.mkdir(exist_ok=True)
    figs = _paper_figures(result.models, result.stacks, name, volume, figdir, options,
                          result.warnings)
    figs += _clinical_figures(result.models, result.stacks, name, volume, result.metrics,
                              figdir, options, result.warnings)
    shown = {k: m for k, m in result.models.items() if k in result.stacks}
    points = _points(result.stacks[name])
    sample = points[:: max(1, len(points) // _FIGURE_POINTS)]
    with optional_step("the 3-D viewer", result.warnings):
        result.files["viewer"] = write_viewer(
            out / "viewer.html", shown, points=sample,
            residuals_mm=closest_points(result.models[name], sample)[2],
            title="heartspline model")
    headline, per = report_metrics(result.metrics)
    inputs = {k: v for k, v in result.metrics.get("input", {}).items() if k not in geometry}
    result.files["report"] = write_report(
        out / "report.html", title="heartspline study", inputs=inputs, geometry=geometry,
        parameters=options_dict(options), metrics=headline, fit_quality=per,
        warnings=result.warnings, figures=[f for f in figs if f.suffix == ".png"],
        viewer=result.files.get("viewer"),
        truth=None if truth is None else truth_by_metric(result.metrics, truth))


def write_ef_views(out: Path, metrics: Mapping[str, Any], phases: Mapping[str, Any],
                   options: Any, warnings: list[str], progress: Progress) -> Path:
    """The ``ef`` report: volume curve, overlays at ED and ES, one table of the clinical set.

    Parameters
    ----------
    phases : mapping
        ``{"ED": (models, stacks, volume or None), "ES": (...)}``.
    """
    from heartspline.study.options import options_dict
    from heartspline.viz import clinical_figures as figures
    from heartspline.viz.report import write_report

    progress("drawing the volume curve, the overlays and the report")
    figdir = out / "figures"
    figdir.mkdir(exist_ok=True)
    figs: list[Path] = []
    curve = metrics.get("volumes_ml", [])
    if len(curve) > 2:
        with optional_step("the volume curve", warnings):
            t = np.asarray(metrics.get("trigger_times_ms") or metrics["phases"], float)
            if np.isnan(t).any():
                t = np.asarray(metrics["phases"], float)
            figs += figures.fig_volume_curve(t, np.asarray(curve), int(np.argmax(curve)),
                                             int(np.argmin(curve)), figdir / "volume_curve")
    for label, (models, stacks, volume) in phases.items():
        if volume is None:
            continue
        with optional_step(f"the {label} overlays", warnings):
            figs += figures.fig_slice_overlays(
                volume, models, figdir / f"overlays_{label.lower()}",
                contours={k: s for k, s in stacks.items() if isinstance(s, ContourStack)},
                title=f"fitted surfaces at {label}")
    headline = {k: v for k, v in metrics.items() if not isinstance(v, dict | list)}
    per: dict[str, Any] = {}
    for label in phases:
        for name, vals in metrics.get(label.lower(), {}).get("surfaces", {}).items():
            for q in SURFACE_QUANTITIES:
                if q in vals:
                    per[f"{label} {name}: {q}"] = vals[q]
    return write_report(out / "report.html", title="heartspline ejection fraction",
                        inputs=dict(metrics.get("inputs", {})), geometry={},
                        parameters=options_dict(options), metrics=headline, fit_quality=per,
                        warnings=warnings, figures=[f for f in figs if f.suffix == ".png"],
                        viewer=None)
