"""What a reader of one study sees: its figures, the 3-D viewer and the HTML report.

:func:`write_fit_views` draws the paper's figures once per study (of the headline
surface), the clinical ones (residual map, overlays of every fitted surface on the
image slices, bull's-eye, error by height) and writes ``viewer.html`` and
``report.html``; :func:`write_ef_views` does the same for an ED/ES pair. Each figure is
an optional step: one that fails is a warning in the report, never a lost study. The
figures (and the viewer) are drawn in parallel forked processes, one per idle core,
longest first; their files and warnings keep the order of the serial drawing.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from heartspline._threads import blas_threads_limited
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


@dataclass(frozen=True)
class _Drawing:
    """One figure (or the viewer) of a study: what it is, how to draw it, its rough cost."""

    what: str
    draw: Callable[[], list[Path]]
    cost: float = 1.0  # CPU time relative to Fig. 9 (measured 2026-12-17), longest first


def _paper_figures(models: Mapping[str, ModelBase], stacks: Mapping[str, Any], name: str,
                   volume: Volume | None, figdir: Path, options: Any,
                   sample: np.ndarray) -> list[_Drawing]:
    from heartspline.viz import paper_figures as figures

    model, stack = models[name], stacks[name]
    nu, nv = model.surface.shape
    out = [_Drawing("figure 3 (local modification)", partial(
        figures.fig_local_modification, model, nu // 2, nv // 2, 8.0,
        figdir / "fig03_local_modification"), 2.4)]
    if volume is not None and isinstance(stack, ContourStack):
        thr = stack.meta.get("threshold")
        if thr is not None and not volume.labels:
            def roi() -> list[Path]:
                mask = np.asarray(volume.data > float(thr))
                k = np.linspace(0, volume.shape[0] - 1, 6)[1:-1].round().astype(int)
                return figures.fig_roi(volume, mask, list(k), figdir / "fig04_roi")
            out.append(_Drawing("figure 4 (ROI)", roi, 1.75))
        out.append(_Drawing("figure 9 (slice fit)", partial(
            figures.fig_slice_fit, volume, stack, model, stack.n_slices // 2,
            figdir / "fig09_slice_fit")))
    out.append(_Drawing("figure 5 (point cloud)", partial(
        figures.fig_point_cloud, sample, figdir / "fig05_point_cloud"), 1.05))
    number = {"cartesian": "fig10", "cylindrical": "fig11"}
    shown = {options.model: model, **{k: models[f"{k}_{name}"] for k in options.compare}}
    for kind, m in shown.items():
        out.append(_Drawing(f"the {kind} surface figure", partial(
            figures.fig_surface, m, figdir / f"{number.get(kind, 'fig')}_{kind}_surface",
            title=f"{kind} B-spline surface ({name})"), 0.7))
    return out


def _clinical_figures(models: Mapping[str, ModelBase], stacks: Mapping[str, Any], name: str,
                      volume: Volume | None, metrics: Mapping[str, Any], figdir: Path,
                      options: Any, sample: np.ndarray, dist: np.ndarray) -> list[_Drawing]:
    from heartspline import viz as figures

    model = models[name]
    out = [_Drawing("the residual map", partial(
        figures.fig_residual_map, model, sample, dist, figdir / "residual_map"), 1.5)]
    fitted = {k: m for k, m in models.items() if k in stacks}
    if volume is not None and any(isinstance(s, ContourStack) for s in stacks.values()):
        out.append(_Drawing("the slice overlays", partial(
            figures.fig_slice_overlays, volume, fitted, figdir / "overlays",
            contours={k: s for k, s in stacks.items() if isinstance(s, ContourStack)},
            title=_overlay_title(metrics)), 2.6))
    if "regional" in metrics:
        out.append(_Drawing("the bull's-eye", partial(
            figures.fig_bullseye,
            np.asarray(metrics["regional"]["thickness_mean_mm"], dtype=float),
            figdir / "bullseye_wall_thickness", label="wall thickness (mm)")))
    if options.compare:
        def by_height() -> list[Path]:
            heights = model.frame.to_local(sample)[:, 2]
            errors = {options.model: (heights, dist)}
            for kind in options.compare:
                errors[kind] = (heights, closest_points(models[f"{kind}_{name}"], sample)[2])
            return figures.fig_error_by_height(errors, figdir / "error_by_height")
        out.append(_Drawing("the error-by-height figure", by_height))
    return out


def _overlay_title(metrics: Mapping[str, Any]) -> str:
    phase = metrics.get("phase")
    label = metrics.get("cardiac_phase")
    return "fitted surfaces on the image" + (
        f", phase {phase}" if phase is not None else "") + (f" ({label})" if label else "")


def _draw_one(drawing: _Drawing) -> tuple[list[Path], list[str]]:
    """Draw one figure as an optional step; its files and the warning if it failed.

    In one BLAS thread: the 3-D projections are small ``(4, 4) @ (4, N)`` products, which
    BLAS threads only slow on a busy machine (the same pixels either way).
    """
    notes: list[str] = []
    paths: list[Path] = []
    with optional_step(drawing.what, notes), blas_threads_limited(), _one_gc_pass():
        paths = drawing.draw()
    return paths, notes


@contextlib.contextmanager
def _one_gc_pass() -> Iterator[None]:
    """No garbage collection in the block, one pass over its young objects at the end.

    A figure is thousands of artists that live as long as it does, so the collector's
    passes during a drawing (about 25 per figure, 190 over a demo study's drawings) find
    little garbage and traverse the same objects again as they age; one pass afterwards
    frees the figure's cycles in less collector time (56-93 -> 40-43 ms over a demo
    study's drawings, measured 2026-12-17). Leaves the collector as it found it.
    """
    import gc

    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()
            gc.collect(0)


#: The drawings of the study being drawn, inherited by the forked workers (never pickled).
_PENDING: list[_Drawing] = []


def _draw_pending(i: int) -> tuple[list[Path], list[str]]:
    return _draw_one(_PENDING[i])


def _exit_with_parent(parent: int) -> None:
    """Worker initializer: end this worker as soon as the study's process is gone.

    A worker outliving a killed study would wait for work forever and keep the output
    folder's lock (its ``flock``, inherited at the fork), so that no rerun could write
    there. On Linux the kernel kills it with its parent (``PR_SET_PDEATHSIG``); everywhere
    a watcher thread ends it within 0.1 s of its parent's death.
    """
    if sys.platform.startswith("linux"):
        import ctypes

        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.1)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _workers(n: int) -> int:
    """Worker processes for ``n`` drawings: one per idle core; 0 (draw here) if fewer than 2.

    Idle cores are this process's and those that stood idle since the command started
    (:func:`heartspline.study._idle.idle_cores`, Linux), at most the usable cores; elsewhere,
    or within 0.2 s of the start, the usable cores less the 1-minute load average of
    the others (this process counts as one), which lags a minute behind (after the
    previous study of a loop it still counts the cores that one used). On a busy
    machine the drawings run here, one after the other: workers would only take turns
    on the same cores and cost more CPU (the forks' page copies), as BLAS threads do on
    small products. Never without fork.
    """
    from heartspline.study._idle import idle_cores

    if n < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return 0
    cores = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
             else os.cpu_count()) or 1
    lately = idle_cores()
    if lately is not None:
        free = min(float(cores), lately + 1.0)
    else:
        free = cores - (max(0.0, os.getloadavg()[0] - 1.0) if hasattr(os, "getloadavg")
                        else 0.0)
    idle = int(free + 0.5)
    return min(n, idle) if idle >= 2 else 0


def _draw_all(drawings: Sequence[_Drawing], warnings: list[str]) -> list[Path]:
    """Draw every figure, in parallel forked processes where there are idle cores.

    The files and the warnings come back in the order of ``drawings`` whatever order the
    workers finish in; the longest drawings start first. matplotlib is imported before
    the fork, so the workers share it. Without fork (Windows, macOS' default), with one
    core or on a busy machine (:func:`_workers`) the drawings run here, one after the
    other. Either way they run with the objects loaded before them out of the garbage
    collector's passes (:func:`_gc_frozen`), and each without passes until it ends
    (:func:`_one_gc_pass`).
    """
    with _gc_frozen():
        results = _draw_results(drawings)
    figs: list[Path] = []
    for paths, notes in results:
        figs += paths
        warnings += notes
    return figs


@contextlib.contextmanager
def _gc_frozen() -> Iterator[None]:
    """Leave the objects that exist now out of the garbage collector's passes in the block.

    The figures allocate many objects, and each full collection would scan every module,
    array and model loaded before them again: 0.2-0.6 s of the 2.5-3 s of CPU that a
    demo study's drawings take (measured 2026-12-17). The objects go back to the
    collector at the end (``gc.unfreeze``); forked workers inherit the frozen state.
    """
    import gc

    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


def _draw_results(drawings: Sequence[_Drawing]) -> list[tuple[list[Path], list[str]]]:
    """Every drawing's files and warnings, in the order of ``drawings`` (see :func:`_draw_all`)."""
    workers = _workers(len(drawings))
    if workers:
        import matplotlib.figure  # noqa: F401  (imported once, shared by the workers)
        import mpl_toolkits.mplot3d  # noqa: F401

        _PENDING[:] = drawings
        try:
            with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                     initializer=_exit_with_parent,
                                     initargs=(os.getpid(),)) as pool:
                order = sorted(range(len(drawings)), key=lambda i: -drawings[i].cost)
                futures = {i: pool.submit(_draw_pending, i) for i in order}
                return [futures[i].result() for i in range(len(drawings))]
        except BrokenProcessPool:
            pass  # a worker died (out of memory, a signal): draw them here
        finally:
            _PENDING.clear()
    return [_draw_one(d) for d in drawings]


def write_fit_views(result: Any, out: Path, options: Any, geometry: Mapping[str, Any],
                    truth: Mapping[str, Any] | None, volume: Volume | None,
                    progress: Progress) -> None:
    """Figures, ``viewer.html`` and ``report.html`` of one fit study (into ``out``).

    The figures and the viewer are drawn in parallel processes (:func:`_draw_all`).
    """
    from heartspline.study.options import options_dict
    from heartspline.study.truth import truth_by_metric
    from heartspline.viz.report import write_report
    from heartspline.viz.viewer import write_viewer

    progress("drawing figures, the viewer and the report")
    name = result.metrics["surface"]
    figdir = out / "figures"
    figdir.mkdir(exist_ok=True)
    points = _points(result.stacks[name])
    sample = points[:: max(1, len(points) // _FIGURE_POINTS)]
    dist = closest_points(result.models[name], sample)[2]
    shown = {k: m for k, m in result.models.items() if k in result.stacks}
    drawings = _paper_figures(result.models, result.stacks, name, volume, figdir, options,
                              sample)
    drawings += _clinical_figures(result.models, result.stacks, name, volume, result.metrics,
                                  figdir, options, sample, dist)
    drawings.append(_Drawing("the 3-D viewer", lambda: [write_viewer(
        out / "viewer.html", shown, points=sample, residuals_mm=dist,
        title="heartspline model")], 1.05))  # with plotly's import in its worker
    figs = _draw_all(drawings, result.warnings)
    viewer = [f for f in figs if f.name == "viewer.html"]
    if viewer:
        result.files["viewer"] = viewer[0]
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
    drawings: list[_Drawing] = []
    curve = metrics.get("volumes_ml", [])
    if len(curve) > 2:
        def volume_curve() -> list[Path]:
            t = np.asarray(metrics.get("trigger_times_ms") or metrics["phases"], float)
            if np.isnan(t).any():
                t = np.asarray(metrics["phases"], float)
            return figures.fig_volume_curve(t, np.asarray(curve), int(np.argmax(curve)),
                                            int(np.argmin(curve)), figdir / "volume_curve")
        drawings.append(_Drawing("the volume curve", volume_curve))
    for label, (models, stacks, volume) in phases.items():
        if volume is None:
            continue
        drawings.append(_Drawing(f"the {label} overlays", partial(
            figures.fig_slice_overlays, volume, models, figdir / f"overlays_{label.lower()}",
            contours={k: s for k, s in stacks.items() if isinstance(s, ContourStack)},
            title=f"fitted surfaces at {label}"), 2.6))
    figs = _draw_all(drawings, warnings)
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
