"""One study end to end: ``run_fit`` and ``run_demo`` (``run_ef`` in :mod:`~.ef`).

A study reads its input (:mod:`~heartspline.study.inputs`), fits one model per
structure, measures them (:mod:`~heartspline.study.metrics`), and writes its folder
(:mod:`~heartspline.study.outputs`, :mod:`~heartspline.study.present`). Steps that add to a
result (AHA segments, IGES, the label map, figures) are optional: their failure is a
warning and every other file is still written. A number that may be wrong carries a
warning; one that cannot be computed is an error, never exit 0.
"""

from __future__ import annotations

import warnings as pywarnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from heartspline._atomic import write_json
from heartspline.errors import FitError, HeartsplineError, InputError
from heartspline.fitting import fit, fit_points
from heartspline.geometry import ContourStack
from heartspline.imaging import Volume
from heartspline.models import ModelBase
from heartspline.study import metrics as M
from heartspline.study.folder import output_run
from heartspline.study.inputs import Stacks, read_input, stacks_from_input
from heartspline.study.options import FitOptions, validate
from heartspline.study.outputs import optional_step, write_labelmap_like, write_surfaces
from heartspline.study.progress import Progress, quiet
from heartspline.study.segmentation import segment_if_asked
from heartspline.study.truth import find_truth, truth_errors

__all__ = ["Analysis", "StudyResult", "analyse", "fit_stacks", "read_study", "run_demo", "run_fit",
           "write_study"]

@dataclass
class StudyResult:
    """What one study produced: metrics, model objects, files written, warnings."""

    metrics: dict[str, Any]
    models: dict[str, ModelBase]
    stacks: Stacks
    files: dict[str, Path] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


_POINTS_PER_CONTROL = 2  # fewer points than this per control value: the net is reduced


def _net_for(n_points: int, options: FitOptions) -> tuple[int, int]:
    """The control net asked for, or the largest of its shape that the data determine.

    A sparse study (a few guide-point slices, say) cannot determine a 16 x 12 net; the
    net keeps its aspect and shrinks until there are at least two points per control
    value (never below the degree + 2).
    """
    nu, nv = options.n_ctrl
    floor_u, floor_v = options.degree[0] + 2, options.degree[1] + 2
    while nu * nv * _POINTS_PER_CONTROL > n_points and (nu > floor_u or nv > floor_v):
        nu, nv = max(floor_u, nu - 2), max(floor_v, nv - 1)
    return nu, nv


def fit_stacks(stacks: Stacks, options: FitOptions, progress: Progress = quiet,
               notes: list[str] | None = None
               ) -> tuple[dict[str, ModelBase], dict[str, dict[str, Any]]]:
    """Fit one model per structure and measure it (:func:`~.metrics.surface_metrics`).

    A control net too large for the points is reduced, with a note in ``notes``. A
    cavity that cannot be fitted and is flat says so in its error
    (:func:`~.metrics.roundness_warnings`: a lost slice spacing folds the surface).
    """
    models: dict[str, ModelBase] = {}
    per: dict[str, dict[str, Any]] = {}
    for name, stack in stacks.items():
        progress(f"fitting the {name} surface ({options.model} B-spline)")
        kw: dict[str, Any] = {"smoothing": options.fit_smoothing,
                              "target_rms_mm": options.target_rms_mm}
        points = stack.points if isinstance(stack, ContourStack) else stack
        net = _net_for(len(points), options)
        if net != tuple(options.n_ctrl) and notes is not None:
            notes.append(f"the {name} surface has {len(points)} points, too few for a "
                         f"{options.n_ctrl[0]} x {options.n_ctrl[1]} control net; fitted with "
                         f"{net[0]} x {net[1]}")
        try:
            if isinstance(stack, ContourStack):
                model = fit(stack, options.model, options.degree, net, **kw)
            else:
                model = fit_points(stack, options.model, options.degree, net, **kw)
        except FitError as exc:  # a flattened stack (a lost spacing) folds: say so
            hint = M.roundness_warnings("endo", stacks["endo"]) if "endo" in stacks else []
            hint += M.off_axis_warnings(name, stack)  # or one planned off the LV's axis
            if not hint:
                raise
            raise type(exc)(f"{exc}; {hint[0]}") from exc
        models[name] = model
        progress(f"measuring the {name} surface")
        per[name] = M.surface_metrics(model, stack, options.convention)
    return models, per


def _regional(models: dict[str, ModelBase], labels: Volume | None) -> dict[str, Any]:
    """AHA 17-segment wall thickness and cavity volumes of an endo/epi pair.

    Sectors are counted from the anterior RV insertion when the label map has an RV;
    otherwise from the frame's reference direction (``theta_rv_insertion`` 0).
    """
    from heartspline.analysis.regional import estimate_rv_insertion
    from heartspline.analysis.regional_models import regional_analysis

    theta0, source = 0.0, "frame reference (no RV label)"
    if labels is not None and labels.labels and "rv" in labels.labels and "myo" in labels.labels:
        theta0 = estimate_rv_insertion(labels.mask("rv"), labels.mask("myo"),
                                       models["endo"].frame, labels.affine)
        source = "anterior RV insertion from the label map"
    reg = regional_analysis(models["endo"], models["epi"], theta_rv_insertion=theta0)
    return {"segments": reg["segments"], "theta_rv_insertion_rad": theta0,
            "theta_reference": source, "segment_volume_sum_ml": reg["segment_volume_sum_ml"],
            "thickness_mean_mm": np.asarray(reg["thickness_mean_mm"]).tolist(),
            "method": reg["method"]}


@dataclass
class Analysis:
    """A study analysed but not yet written."""

    result: StudyResult
    geometry: dict[str, Any]
    truth: dict[str, Any] | None
    volume: Volume | None


def analyse(data: Any, src: Path, options: FitOptions, progress: Progress,
             caught: list[str]) -> Analysis:
    """Fit and measure every structure of one input (one phase); nothing is written.

    ``caught`` are the reader's warnings; those raised on the way here (the segmentation
    of an image, a fit) follow them in ``result.warnings``.
    """
    with pywarnings.catch_warnings(record=True) as more:
        pywarnings.simplefilter("always")
        an = _analysed(data, src, options, progress, caught)
    an.result.warnings[len(caught):len(caught)] = [" ".join(str(w.message).split())
                                                   for w in more]
    return an


def _analysed(data: Any, src: Path, options: FitOptions, progress: Progress,
              caught: list[str]) -> Analysis:
    """:func:`analyse` without collecting the warnings raised on the way."""
    from heartspline.io.contours import SunnybrookCase

    stacks, geometry = stacks_from_input(data, options, progress)
    if not stacks:
        raise InputError(f"{src} holds no surface of the kind asked for (target="
                         f"{options.target!r}); try --target auto, or --labels to name the "
                         "structures of a label map")
    notes = list(caught)
    models, per = fit_stacks(stacks, options, progress, notes)
    metrics = M.summary(per, options.density_g_per_ml, geometry, options.height_cm,
                        options.weight_kg)
    metrics["input"] = {"path": str(src), "format": options.format or "auto", **geometry}
    metrics["method"] = geometry.get("method", "none (the input outlines its structures)")
    volume: Volume | None = data.volume if isinstance(data, SunnybrookCase) else (
        data if isinstance(data, Volume) else None)
    phase = geometry.get("phase")
    if volume is not None and volume.n_phases > 1:
        volume = volume.phase(int(phase or 0))
    if volume is not None and volume.labels:
        metrics["voxel_count_ml"] = M.voxel_volumes_ml(volume)
    if "endo" in models and "epi" in models:
        progress("regional analysis (AHA 17 segments)")
        with optional_step("the AHA 17-segment analysis", notes):
            metrics["regional"] = _regional(models, volume if volume is not None
                                            and volume.labels else None)
    truth = find_truth(src)
    if truth is not None:
        metrics["truth"] = truth_errors(metrics, truth)
    for kind in options.compare:
        progress(f"fitting the {kind} model for comparison")
        other, per_other = fit_stacks(stacks, replace(options, model=kind))
        models.update({f"{kind}_{k}": m for k, m in other.items()})
        metrics.setdefault("comparison", {})[kind] = {
            f"{k}_{q}": v[q] for k, v in per_other.items()
            for q in ("volume_ml", "surface_area_cm2", "fit_rms_mm", "fit_max_mm")}
        if truth is not None:
            errs = truth_errors({"surfaces": per_other}, truth)
            metrics["comparison"][kind].update(
                {f"{k}_volume_error_pct": e["volume_error_pct"] for k, e in errs.items()
                 if isinstance(e, dict)})
    notes += M.plausibility(metrics, models, stacks)
    result = StudyResult(metrics, models, dict(stacks), warnings=notes)
    return Analysis(result, geometry, truth, volume)


def write_study(an: Analysis, out: Path, options: FitOptions, progress: Progress) -> None:
    """Every output of one analysed study into ``out``; ``metrics.json`` last."""
    result = an.result
    fitted = {k: m for k, m in result.models.items() if k in result.stacks}
    result.files.update(write_surfaces(fitted, result.metrics["surface"], out,
                                       options.mesh_res, result.warnings, result.metrics,
                                       progress))
    if an.volume is not None:
        progress("writing the label map on the input grid")
        with optional_step("the label map export", result.warnings):
            result.files["labelmap"] = write_labelmap_like(fitted, an.volume,
                                                           out / "labelmap.nii.gz")
    if options.figures:
        from heartspline.study.present import write_fit_views

        with optional_step("the figures and the report", result.warnings):
            write_fit_views(result, out, options, an.geometry, an.truth, an.volume, progress)
    result.metrics["warnings"] = list(result.warnings)
    result.files["metrics"] = write_json(out / "metrics.json", result.metrics)


def read_study(src: Path, options: FitOptions, progress: Progress) -> tuple[Any, list[str]]:
    """Read one input; return what was read and the warnings the reader gave.

    An intensity image that the active surface segments comes back as its automatic
    contours (:func:`~heartspline.study.segmentation.segment_if_asked`). An error raised
    after the reader warned (which series it read, files it skipped) carries those
    warnings in its message.
    """
    progress(f"reading {src}")
    with pywarnings.catch_warnings(record=True) as caught:
        pywarnings.simplefilter("always")
        try:
            data = segment_if_asked(read_input(src, options), options, progress)
        except HeartsplineError as exc:  # what the reader chose can be why it failed
            said = _said(caught)
            if not said:
                raise
            raise type(exc)(f"{exc} (while reading: {'; '.join(said)})") from exc
    return data, _said(caught)


def _said(caught: list[pywarnings.WarningMessage]) -> list[str]:
    """The readers' own warnings (UserWarning: not a library's deprecation), once each."""
    return list(dict.fromkeys(" ".join(str(w.message).split()) for w in caught
                              if issubclass(w.category, UserWarning)))


def _fit_into(src: Path, stage: Path, options: FitOptions,
              progress: Progress) -> StudyResult:
    """Read, analyse and write one study into the stage folder of its run."""
    data, caught = read_study(src, options, progress)
    an = analyse(data, src, options, progress, caught)
    write_study(an, stage, options, progress)
    return an.result


def _moved(result: StudyResult, stage: Path, out: Path) -> StudyResult:
    """The result with its files named where the commit moved them."""
    result.files = {k: out / p.relative_to(stage) for k, p in result.files.items()}
    return result


def run_fit(input_path: str | Path, out_dir: str | Path, options: FitOptions | None = None,
            progress: Progress = quiet) -> StudyResult:
    """Fit one study: read ``input_path``, model its surfaces, write everything to ``out_dir``.

    Writes ``model.json``, ``metrics.json``, ``surface.stl``/``.vtp``/``.igs`` (the
    headline surface) and ``surface_<name>.*`` for each of several surfaces,
    ``labelmap.nii.gz`` for image inputs, with figures ``figures/``, ``viewer.html`` and
    ``report.html``, and ``run.json`` (every file with its sha256) last.
    ``metrics["warnings"]`` lists every warning. The folder is locked for the run and its
    files appear together when all are written (:func:`~heartspline.study.folder.output_run`).
    """
    options = validate(options or FitOptions())
    src = Path(input_path)
    with output_run(out_dir, [src], "fit") as stage:
        result = _fit_into(src, stage, options, progress)
    return _moved(result, stage, Path(out_dir))


def run_demo(out_dir: str | Path, progress: Progress = quiet) -> StudyResult:
    """The built-in study: the paper's artificial heart phantom, end to end.

    Generates the level-1 artificial heart as CT bitmap slices with an index file and
    ``truth.json`` (like the paper's data) in ``out_dir/input`` (kept for the next run),
    fits the cylindrical model (and the Cartesian one for comparison), and writes the
    report beside it; the metrics carry the errors against the exact truth.
    """
    from heartspline.phantom import artificial_heart, write_phantom

    data_dir = Path(out_dir) / "input"
    with output_run(out_dir, (), "demo") as stage:
        if not (data_dir / "truth.json").is_file():
            progress("generating the artificial heart phantom (level 1)")
            write_phantom(artificial_heart(1), data_dir, formats=("bitmap",))
        result = _fit_into(data_dir / "bitmaps", stage,
                           validate(FitOptions(compare=("cartesian",))), progress)
    return _moved(result, stage, Path(out_dir))
