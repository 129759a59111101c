"""One study end to end: read -> extract -> fit -> measure -> write outputs.

Every stage is a plain function of the stage before (DESIGN.md's data flow). The study
functions return a :class:`StudyResult` and write into an output folder: each file is
written under a temporary name and renamed into place, so a crash never leaves a
half-written file under a final name, and inputs are only ever read.
"""

from __future__ import annotations

import tempfile
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, cast

import numpy as np

from heartspline._atomic import write_json
from heartspline._typing import FloatArray
from heartspline.analysis import measure
from heartspline.analysis.clinical import MYOCARDIAL_DENSITY_G_PER_ML, lv_mass_g
from heartspline.analysis.compare import find_truth
from heartspline.errors import HeartsplineError, InputError, OutputError, ReaderError
from heartspline.fitting import fit, fit_points, residual_summary
from heartspline.fitting.residuals import closest_points
from heartspline.geometry import ContourStack
from heartspline.imaging import Volume
from heartspline.models import ModelBase

__all__ = [
    "FitOptions",
    "StudyResult",
    "fit_stacks",
        "run_demo",
    "run_ef",
    "run_fit",
    "stacks_from_input",
]

_RESIDUAL_SAMPLE = 50_000
_MIN_SLICES = 3  # an image thinner than this in any direction holds no 3-D surface
_MAX_DROPPED_RAYS = 0.15  # phantoms: 0 % of rays without an edge; C-shapes, cut objects > 25 %

Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    """A progress callback that says nothing."""


@dataclass(frozen=True)
class FitOptions:
    """Every parameter of one study, with defaults that work on CT.

    Parameters
    ----------
    model : {"cylindrical", "cartesian", "radial"}
        Surface model (the paper's eq. 6 by default).
    degree : (int, int)
        Degrees around and along the axis (3 = cubic).
    n_ctrl : (int, int)
        Control net size around and along (the along count includes the apex row).
    target : {"auto", "outer", "endo", "epi", "myo"}
        What to model: the whole object's outer surface, the blood pool, the
        epicardium, or both myocardial borders. ``"auto"``: a label map or contours
        give what they hold (both borders where present), an intensity image the outer
        surface.
    n_angles : int
        Rays per slice of the edge extraction.
    n_slices : int, optional
        Resample the contour stack to this many slices (the paper: 40).
    smoothing_mm : float
        Gaussian smoothing of the image before the edge search, mm.
    threshold : float, optional
        Segmentation threshold (HU); default automatic (Otsu).
    seed_point : (float, float, float), optional
        A world point (mm) inside the structure, for the ROI.
    fit_smoothing : float, optional
        Control-net second-difference weight (default: none on a full grid).
    target_rms_mm : float, optional
        Refine the knots until this RMS distance.
    format, series, labels : str, optional
        Reader overrides: the format name, a DICOM series, a label mapping or preset.
    phase : int, optional
        Cine phase to fit (0-based); default the first (or ED for contour cases).
    mesh_res : (int, int)
        Mesh resolution of the exported surfaces.
    density_g_per_ml : float
        Myocardial density for the mass.
    figures : bool
        Write figures, the viewer and the report.
    compare : tuple of str
        Other model kinds to fit to the same points for comparison (metrics under
        ``comparison``, and the error-by-height figure).
    height_cm, weight_kg : float, optional
        The patient's size: body-surface area (Mosteller and DuBois) and the LV mass
        indexed by weight (g/kg; the paper's normal value 2.4 +- 0.3) and by BSA (g/m^2).
    heart_rate_bpm : float, optional
        Heart rate, for the cardiac output of ``ef``.
    """

    model: str = "cylindrical"
    degree: tuple[int, int] = (3, 3)
    n_ctrl: tuple[int, int] = (16, 12)
    target: str = "auto"
    n_angles: int = 48
    n_slices: int | None = None
    smoothing_mm: float = 1.0
    threshold: float | None = None
    seed_point: tuple[float, float, float] | None = None
    fit_smoothing: float | None = None
    target_rms_mm: float | None = None
    format: str | None = None
    series: str | None = None
    labels: str | None = None
    phase: int | None = None
    mesh_res: tuple[int, int] = (96, 48)
    density_g_per_ml: float = MYOCARDIAL_DENSITY_G_PER_ML
    figures: bool = True
    compare: tuple[str, ...] = ()
    height_cm: float | None = None
    weight_kg: float | None = None
    heart_rate_bpm: float | None = None


@dataclass
class StudyResult:
    """What one study produced: metrics, model objects, files written, warnings."""

    metrics: dict[str, Any]
    models: dict[str, ModelBase]
    stacks: dict[str, ContourStack | FloatArray]
    files: dict[str, Path] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def _prepare_out(out_dir: str | Path) -> Path:
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=out, prefix=".probe.", delete=True)
        probe.close()
    except OSError as exc:
        raise OutputError(f"cannot write into the output folder {out}: {exc.strerror}; "
                          "choose a writable --out folder") from exc
    return out


# -- input -> contour stacks -----------------------------------------------------------
def _default_phase(case: Any, kind: str, phase: int | None) -> int:
    phases = case.phases(kind)
    if not phases:
        raise InputError(f"the contour case has no {kind} contours")
    if phase is None:
        return int(phases[0])
    if phase not in phases:
        raise InputError(f"phase {phase} has no {kind} contours; phases with contours: "
                         f"{phases}")
    return int(phase)


def stacks_from_input(data: Any, options: FitOptions, progress: Progress = _quiet
                      ) -> tuple[dict[str, ContourStack | FloatArray], dict[str, Any]]:
    """Surface points per structure from whatever :func:`heartspline.read` returned.

    Returns
    -------
    stacks : dict
        ``{"outer": stack}``, ``{"endo": ..., "epi": ...}`` or ``{"points": (N, 3)}``.
    geometry : dict
        JSON-ready description of the input (kind, shape, spacing, phases...).
    """
    from heartspline.imaging import extract, extract_labels
    from heartspline.io.contours import GuidePoints, SunnybrookCase

    target = options.target
    if isinstance(data, np.ndarray):
        return {"outer": data}, {"kind": "points", "n_points": len(data)}
    if isinstance(data, ContourStack):
        label = data.label if target == "auto" else target
        return {label: data}, {"kind": "contours", "n_points": len(data.points),
                               "n_slices": data.n_slices}
    if isinstance(data, SunnybrookCase):
        kinds = ["endo", "epi"] if target in ("auto", "myo") else [target]
        phase = _default_phase(data, kinds[-1] if target == "auto" else kinds[0],
                               options.phase)
        found: dict[str, ContourStack | FloatArray] = {
            k: data.stack(phase, k) for k in kinds if phase in data.phases(k)}
        return found, {"kind": "sunnybrook contours", "phase": phase,
                              "shape": list(data.volume.data.shape),
                              "spacing_mm": list(data.volume.spacing)}
    if isinstance(data, GuidePoints):
        names = {"endo": "SAX_LV_ENDOCARDIAL", "epi": "SAX_LV_EPICARDIAL"}
        kinds = ["endo", "epi"] if target in ("auto", "myo") else [target]
        return ({k: data.stack(names[k]) for k in kinds if names[k] in data.types},
                {"kind": "guide points", "types": data.types})
    if not isinstance(data, Volume):
        raise InputError(f"cannot fit a {type(data).__name__}; expected an image, a label "
                         "map, contours or points")
    vol = data
    geometry = {"kind": "label map" if vol.labels else "image", "shape": list(vol.data.shape),
                "spacing_mm": list(vol.spacing), "affine": vol.affine.tolist(),
                "n_phases": vol.n_phases}
    if vol.n_phases > 1:
        vol = vol.phase(options.phase or 0)
        geometry["phase"] = options.phase or 0
    if vol.labels:
        kinds = [k for k in ("endo", "epi") if target in ("auto", "myo", k)]
        progress("extracting borders from the label map")
        return {k: extract_labels(vol, cast(Any, k), n_angles=options.n_angles,
                                  n_slices=options.n_slices) for k in kinds}, geometry
    kinds = {"auto": ["outer"], "myo": ["endo", "epi"]}.get(target, [target])
    seed = None if options.seed_point is None else np.asarray(options.seed_point, float)
    thin = min(vol.data.shape[-3:])
    if thin < _MIN_SLICES:
        raise InputError(f"the image has shape {tuple(vol.data.shape)}: only {thin} voxel(s) "
                         f"along one axis; a 3-D surface needs at least {_MIN_SLICES} slices "
                         "in every direction; give the whole stack of slices, not one image")
    extracted: dict[str, ContourStack | FloatArray] = {}
    for k in kinds:
        progress(f"extracting the {k} surface (paper Sec. 4.1)")
        st = extract(vol, cast(Any, k), n_angles=options.n_angles, n_slices=options.n_slices,
                     smoothing_mm=options.smoothing_mm, threshold=options.threshold, seed=seed)
        _check_rays(st, k)
        extracted[k] = st
    return extracted, geometry


def _check_rays(stack: ContourStack, kind: str) -> None:
    """Refuse an extraction in which many rays from the axis found no edge.

    A star-shaped surface gives an edge on every ray; many rays without one mean a
    C-shaped or open structure, or an object that runs out of the field of view.
    """
    meta = stack.meta
    n_rays = int(meta.get("n_angles", 0)) * (len(meta.get("heights_mm", []))
                                           + len(meta.get("dropped_slices_mm", [])))
    dropped = int(meta.get("n_dropped_rays", 0))
    if n_rays and dropped > _MAX_DROPPED_RAYS * n_rays:
        raise InputError(
            f"{dropped} of {n_rays} rays from the long axis ({100 * dropped / n_rays:.0f} %) "
            f"found no {kind} edge (on {len(meta.get('dropped_slices_mm', []))} slice(s) "
            "almost none did); expected a closed surface, star-shaped about the axis, inside "
            f"the field of view (at most {100 * _MAX_DROPPED_RAYS:.0f} % of rays without an "
            "edge); the structure may be C-shaped or cut by the image border: check the "
            "threshold (--threshold), the seed point (--seed-point) and that the scan covers "
            "the whole heart")


# -- fitting and metrics ---------------------------------------------------------------
def fit_stacks(stacks: dict[str, ContourStack | FloatArray], options: FitOptions,
               progress: Progress = _quiet) -> tuple[dict[str, ModelBase],
                                                      dict[str, dict[str, Any]]]:
    """Fit one model per structure and measure it (volume, area, fit residuals)."""
    models: dict[str, ModelBase] = {}
    per: dict[str, dict[str, Any]] = {}
    for name, stack in stacks.items():
        progress(f"fitting the {name} surface ({options.model} B-spline)")
        kw: dict[str, Any] = {"smoothing": options.fit_smoothing,
                              "target_rms_mm": options.target_rms_mm}
        if isinstance(stack, ContourStack):
            model = fit(stack, options.model, options.degree, options.n_ctrl, **kw)
            points = stack.points
        else:
            model = fit_points(stack, options.model, options.degree, options.n_ctrl, **kw)
            points = stack
        models[name] = model
        progress(f"measuring the {name} surface")
        sample = points
        if len(points) > _RESIDUAL_SAMPLE:
            rng = np.random.default_rng(0)
            sample = points[rng.choice(len(points), _RESIDUAL_SAMPLE, replace=False)]
        res = residual_summary(closest_points(model, sample)[2])
        per[name] = {**measure(model), "fit_rms_mm": res["rms_mm"], "fit_max_mm": res["max_mm"],
                     "fit_mean_mm": res["mean_mm"], "fit_p95_mm": res["p95_mm"],
                     "n_points": len(points)}
    return models, per


def _summary(per: dict[str, dict[str, Any]], options: FitOptions) -> dict[str, Any]:
    """Top-level metrics: the main surface's numbers, plus the myocardium's."""
    main = "epi" if "epi" in per else ("endo" if "endo" in per else next(iter(per)))
    m = {k: per[main][k] for k in ("volume_ml", "surface_area_cm2", "fit_rms_mm",
                                   "fit_max_mm", "n_points", "n_control_points", "model",
                                   "degree")}
    m["surface"] = main
    if "endo" in per and "epi" in per:
        v_endo, v_epi = per["endo"]["volume_ml"], per["epi"]["volume_ml"]
        m.update({"v_endo_ml": v_endo, "v_epi_ml": v_epi,
                  "myocardial_volume_ml": v_epi - v_endo,
                  "lv_mass_g": lv_mass_g(v_epi, v_endo, options.density_g_per_ml),
                  "density_g_per_ml": options.density_g_per_ml})
        m["volume_ml"] = v_endo
        m["surface"] = "endo"
    m.update(_body_indices(m.get("lv_mass_g"), options))
    m["surfaces"] = per
    return m


def _body_indices(mass_g: float | None, options: FitOptions) -> dict[str, float]:
    """BSA and indexed LV mass when the patient's height and weight are given."""
    from heartspline.analysis.clinical import body_surface_area_m2, mass_index

    out: dict[str, float] = {}
    h, w = options.height_cm, options.weight_kg
    if h is not None and w is not None:
        out["bsa_mosteller_m2"] = body_surface_area_m2(h, w, "mosteller")
        out["bsa_dubois_m2"] = body_surface_area_m2(h, w, "dubois")
    if mass_g is not None and w is not None:
        idx = mass_index(mass_g, weight_kg=w, bsa_m2=out.get("bsa_mosteller_m2"))
        out.update({f"lv_mass_index_{k}": v for k, v in idx.items() if v is not None})
    return out


def _regional(models: dict[str, ModelBase], labels: Volume | None) -> dict[str, Any]:
    """AHA 17-segment wall thickness and cavity volumes of an endo/epi pair.

    Sectors are counted from the anterior RV insertion when the label map has an RV;
    otherwise from the frame's reference direction (``theta_rv_insertion`` 0, which
    the report states).
    """
    from heartspline.analysis.regional import estimate_rv_insertion
    from heartspline.analysis.regional_models import regional_analysis

    theta0, source = 0.0, "frame reference (no RV label)"
    if labels is not None and labels.labels and "rv" in labels.labels and "myo" in labels.labels:
        vol = labels.phase(0) if labels.n_phases > 1 else labels
        theta0 = estimate_rv_insertion(vol.mask("rv"), vol.mask("myo"), models["endo"].frame,
                                       vol.affine)
        source = "anterior RV insertion from the label map"
    reg = regional_analysis(models["endo"], models["epi"], theta_rv_insertion=theta0)
    return {"segments": reg["segments"], "theta_rv_insertion_rad": theta0,
            "theta_reference": source, "segment_volume_sum_ml": reg["segment_volume_sum_ml"],
            "thickness_mean_mm": np.asarray(reg["thickness_mean_mm"]).tolist(),
            "method": reg["method"]}


def _truth_by_metric(metrics: dict[str, Any], truth: dict[str, Any]) -> dict[str, float]:
    """A phantom's exact values under the names of the top-level metrics they check."""
    surfaces = truth.get("surfaces", {})
    out: dict[str, float] = {}
    main = surfaces.get(metrics.get("surface", ""), {})
    if "volume_ml" in main:
        out["volume_ml"] = main["volume_ml"]
    if "lateral_area_cm2" in main and metrics.get("surface") in ("outer", "epi"):
        out["surface_area_cm2"] = main["lateral_area_cm2"]
    for name, key in (("endo", "v_endo_ml"), ("epi", "v_epi_ml")):
        if name in surfaces and key in metrics:
            out[key] = surfaces[name]["volume_ml"]
    if "lv_mass_g" in truth and "lv_mass_g" in metrics:
        out["lv_mass_g"] = truth["lv_mass_g"]
    return out


def _truth_errors(metrics: dict[str, Any], truth: dict[str, Any]) -> dict[str, Any]:
    """Relative errors of each surface's volume and area against a phantom's truth.json."""
    out: dict[str, Any] = {}
    for name, vals in metrics["surfaces"].items():
        t = truth.get("surfaces", {}).get(name)
        if not t:
            continue
        out[name] = {
            "volume_ml": t["volume_ml"],
            "volume_error_pct": 100 * (vals["volume_ml"] / t["volume_ml"] - 1),
            "lateral_area_cm2": t.get("lateral_area_cm2"),
            "area_error_pct": (100 * (vals["surface_area_cm2"] / t["lateral_area_cm2"] - 1)
                               if t.get("lateral_area_cm2") else None),
        }
    if "lv_mass_g" in metrics and "lv_mass_g" in truth:
        out["lv_mass_g"] = truth["lv_mass_g"]
        out["lv_mass_error_pct"] = 100 * (metrics["lv_mass_g"] / truth["lv_mass_g"] - 1)
    return out


# -- outputs ---------------------------------------------------------------------------
def _write_outputs(result: StudyResult, out: Path, options: FitOptions,
                   geometry: dict[str, Any], truth: dict[str, Any] | None,
                   volume: Volume | None, progress: Progress) -> None:
    from heartspline.io.iges import write_iges
    from heartspline.io.mesh import write_mesh
    from heartspline.io.model_json import save_models

    files = result.files
    fitted = {k: m for k, m in result.models.items() if k in result.stacks}
    files["model"] = save_models(fitted, out / "model.json")
    main = result.metrics["surface"]
    outer = "epi" if "epi" in result.models else main
    progress("writing meshes (STL, VTP)")
    for ext in ("stl", "vtp"):
        files[f"surface.{ext}"] = write_mesh(result.models[outer], out / f"surface.{ext}",
                                             res=options.mesh_res)
        if len(fitted) > 1:
            for name, model in fitted.items():
                files[f"surface_{name}.{ext}"] = write_mesh(
                    model, out / f"surface_{name}.{ext}", res=options.mesh_res)
    progress("writing the CAD surface (IGES) and the label map")
    for name, model in fitted.items():
        suffix = "" if len(fitted) == 1 else f"_{name}"
        export = write_iges(model, out / f"surface{suffix}.igs")
        files[f"surface{suffix}.igs"] = export.path
        result.metrics["surfaces"][name]["iges_max_deviation_mm"] = export.max_deviation_mm
    if volume is not None:
        files["labelmap"] = _write_labelmap(fitted, volume, out / "labelmap.nii.gz")
    if options.figures:
        _write_figures(result, out, options, geometry, truth, volume, progress)
    files["metrics"] = write_json(out / "metrics.json", result.metrics)


def _write_labelmap(models: dict[str, ModelBase], like: Volume, path: Path) -> Path:
    """The fitted surfaces rasterised on the input grid (NIfTI, for 3D Slicer, ITK-SNAP).

    Values follow the ACDC convention: 2 myocardium (epi minus endo), 3 LV cavity; a
    single outer surface is 1.
    """
    from heartspline.io.rasterize import write_labelmap

    grid = Volume(np.zeros(like.shape, np.uint8), like.affine, meta=dict(like.meta))
    if "endo" in models or "epi" in models:
        order = {2: models["epi"]} if "epi" in models else {}
        if "endo" in models:
            order[3] = models["endo"]
        return write_labelmap(order, grid, path, names={2: "myo", 3: "endo"})
    return write_labelmap([next(iter(models.values()))], grid, path, names={1: "outer"})


def _write_figures(result: StudyResult, out: Path, options: FitOptions,
                   geometry: dict[str, Any], truth: dict[str, Any] | None,
                   volume: Volume | None, progress: Progress) -> None:
    from heartspline.viz import figures
    from heartspline.viz.report import write_report
    from heartspline.viz.viewer import write_viewer

    progress("drawing figures, the viewer and the report")
    figs: list[Path] = []
    name = next(iter(result.models))
    model = result.models[name]
    stack = result.stacks[name]
    points = stack.points if isinstance(stack, ContourStack) else np.asarray(stack)
    sample = points[:: max(1, len(points) // 20_000)]
    dist = closest_points(model, sample)[2]
    figdir = out / "figures"
    figdir.mkdir(exist_ok=True)
    nu, nv = model.surface.shape
    figs += figures.fig_local_modification(model, nu // 2, nv // 2, 8.0,
                                           figdir / "fig03_local_modification")
    if volume is not None and isinstance(stack, ContourStack):
        thr = stack.meta.get("threshold")
        if thr is not None and not volume.labels:
            mask = np.asarray(volume.data > float(thr))
            k = np.linspace(0, volume.shape[0] - 1, 6)[1:-1].round().astype(int)
            figs += figures.fig_roi(volume, mask, list(k), figdir / "fig04_roi")
        figs += figures.fig_slice_fit(volume, stack, model, stack.n_slices // 2,
                                      figdir / "fig09_slice_fit")
    figs += figures.fig_point_cloud(sample, figdir / "fig05_point_cloud")
    number = {"cartesian": "fig10", "cylindrical": "fig11"}
    for kind, m in {options.model: model, **{k: result.models[f"{k}_{name}"]
                                             for k in options.compare}}.items():
        figs += figures.fig_surface(m, figdir / f"{number.get(kind, 'fig')}_{kind}_surface",
                                    title=f"{kind} B-spline surface ({name})")
    figs += figures.fig_residual_map(model, sample, dist, figdir / "residual_map")
    if "regional" in result.metrics:
        figs += figures.fig_bullseye(np.asarray(result.metrics["regional"]["thickness_mean_mm"],
                                                dtype=float),
                                     figdir / "bullseye_wall_thickness",
                                     label="wall thickness (mm)")
    if options.compare:
        heights = model.frame.to_local(sample)[:, 2]
        errors = {options.model: (heights, dist)}
        for kind in options.compare:
            errors[kind] = (heights, closest_points(result.models[f"{kind}_{name}"], sample)[2])
        figs += figures.fig_error_by_height(errors, figdir / "error_by_height")
    shown = {k: m for k, m in result.models.items() if k in result.stacks}
    result.files["viewer"] = write_viewer(out / "viewer.html", shown, points=sample,
                                          residuals_mm=dist, title="heartspline model")
    metrics = {k: v for k, v in result.metrics.items() if not isinstance(v, dict | list)}
    fit_quality = {f"{k}_{q}": v[q] for k, v in result.metrics["surfaces"].items()
                   for q in ("fit_rms_mm", "fit_max_mm", "fit_p95_mm", "n_points")}
    for kind, vals in result.metrics.get("comparison", {}).items():
        for k, v in vals.items():
            if isinstance(v, int | float) and not isinstance(v, bool):
                fit_quality[f"{kind}_{k}"] = v
    inputs = {k: v for k, v in result.metrics.get("input", {}).items() if k not in geometry}
    result.files["report"] = write_report(
        out / "report.html", title="heartspline study", inputs=inputs,
        geometry=geometry, parameters=_options_dict(options), metrics=metrics,
        fit_quality=fit_quality, warnings=result.warnings,
        figures=[f for f in figs if f.suffix == ".png"], viewer=result.files["viewer"],
        truth=None if truth is None else _truth_by_metric(result.metrics, truth))


def _options_dict(options: FitOptions) -> dict[str, Any]:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(options).items()}


# -- studies ---------------------------------------------------------------------------
def run_fit(input_path: str | Path, out_dir: str | Path, options: FitOptions | None = None,
            progress: Progress = _quiet) -> StudyResult:
    """Fit one study: read ``input_path``, model its surfaces, write everything to ``out_dir``.

    Writes ``model.json``, ``metrics.json``, ``surface.stl``, ``surface.vtp`` (and one
    mesh per surface when there are several), figures, ``viewer.html`` and
    ``report.html``.
    """
    from heartspline.io import read

    options = options or FitOptions()
    src = Path(input_path)
    out = _prepare_out(out_dir)
    progress(f"reading {src}")
    opts: dict[str, Any] = {}
    if options.series is not None:
        opts["series"] = options.series
    if options.labels is not None:
        opts["labels"] = options.labels
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            data = read(src, format=options.format, **opts)
        except OSError as exc:
            if isinstance(exc, HeartsplineError):
                raise
            raise ReaderError(f"{src}: cannot be read ({exc.strerror or exc}); expected a "
                              "readable file or folder; check its permissions and that it is "
                              "complete") from exc
        stacks, geometry = stacks_from_input(data, options, progress)
        if not stacks:
            raise InputError(f"{src} holds no surface of the kind asked for "
                             f"(target={options.target!r})")
        models, per = fit_stacks(stacks, options, progress)
    metrics = _summary(per, options)
    metrics["input"] = {"path": str(src), "format": options.format or "auto", **geometry}
    if "endo" in models and "epi" in models:
        progress("regional analysis (AHA 17 segments)")
        metrics["regional"] = _regional(models, data if isinstance(data, Volume) else None)
    truth = find_truth(src)
    if truth is not None:
        metrics["truth"] = _truth_errors(metrics, truth)
    for kind in options.compare:
        progress(f"fitting the {kind} model for comparison")
        other, per_other = fit_stacks(stacks, FitOptions(**{**asdict(options), "model": kind}))
        models.update({f"{kind}_{k}": m for k, m in other.items()})
        metrics.setdefault("comparison", {})[kind] = {
            f"{k}_{q}": v[q] for k, v in per_other.items()
            for q in ("volume_ml", "surface_area_cm2", "fit_rms_mm", "fit_max_mm")}
        if truth is not None:
            errs = _truth_errors({"surfaces": per_other}, truth)
            metrics["comparison"][kind].update(
                {f"{k}_volume_error_pct": e["volume_error_pct"] for k, e in errs.items()
                 if isinstance(e, dict)})
    result = StudyResult(metrics, models, dict(stacks),
                         warnings=[str(w.message) for w in caught])
    _write_outputs(result, out, options, geometry, truth,
                   data if isinstance(data, Volume) and data.n_phases == 1 else None, progress)
    return result


def run_ef(ed_input: str | Path, es_input: str | Path | None, out_dir: str | Path,
           options: FitOptions | None = None, progress: Progress = _quiet) -> dict[str, Any]:
    """Ejection fraction from an ED and an ES study (or one cine input, every phase).

    With two inputs, the blood pool (endocardium) is fitted in each: EDV, ESV, stroke
    volume and EF (eq. 8). With one cine input (a 4-D image or label map, or a contour
    case with several phases) every phase with data is fitted; ED is the largest and
    ES the smallest volume. Writes ``metrics.json`` (and the volume curve figure).
    """
    from heartspline.analysis.clinical import volume_curve_summary
    from heartspline.io import read

    options = options or FitOptions()
    out = _prepare_out(out_dir)
    cavity = FitOptions(**{**asdict(options), "target": "endo" if options.target in (
        "auto", "myo") else options.target})
    volumes: list[float] = []
    times: list[float] | None = None
    if es_input is not None:
        for label, path in (("ED", ed_input), ("ES", es_input)):
            progress(f"fitting the {label} study")
            res = run_fit(path, out / label.lower(), cavity, progress)
            volumes.append(float(res.metrics["volume_ml"]))
        phases = [0, 1]
    else:
        data = read(ed_input, format=options.format)
        phases = _cine_phases(data)
        times = []
        for t in phases:
            progress(f"fitting phase {t}")
            opt_t = FitOptions(**{**asdict(cavity), "phase": t})
            stacks, _ = stacks_from_input(data, opt_t)
            _, per = fit_stacks({k: v for k, v in stacks.items() if k == "endo"} or stacks,
                                opt_t)
            volumes.append(float(next(iter(per.values()))["volume_ml"]))
            times.append(_trigger_time(data, t))
    summary = volume_curve_summary(np.asarray(volumes), None if times is None or any(
        np.isnan(times)) else np.asarray(times), heart_rate_bpm=options.heart_rate_bpm)
    metrics = {"volumes_ml": volumes, "phases": phases, **summary,
               "ejection_fraction_pct": summary["ef_percent"]}
    if options.figures and len(volumes) > 2:
        from heartspline.viz.figures import fig_volume_curve

        t_axis = np.asarray(times if times and not np.any(np.isnan(times)) else phases, float)
        fig_volume_curve(t_axis, np.asarray(volumes), int(np.argmax(volumes)),
                         int(np.argmin(volumes)), out / "volume_curve")
    write_json(out / "metrics.json", metrics)
    return metrics


def _cine_phases(data: Any) -> list[int]:
    from heartspline.io.contours import SunnybrookCase

    if isinstance(data, SunnybrookCase):
        return list(data.phases("endo"))
    if isinstance(data, Volume) and data.n_phases > 1:
        return list(range(data.n_phases))
    raise InputError("one input for 'ef' must be a cine series (a 4-D image or label map, "
                     "or contours over several phases); otherwise give ED and ES inputs")


def _trigger_time(data: Any, t: int) -> float:
    vol = getattr(data, "volume", data)
    times = getattr(vol, "trigger_times_ms", None)
    return float(times[t]) if times is not None and t < len(times) else float("nan")


def run_demo(out_dir: str | Path, progress: Progress = _quiet) -> StudyResult:
    """The built-in study: the paper's artificial heart phantom, end to end.

    Generates the level-1 artificial heart as CT bitmap slices with an index file and
    ``truth.json`` (like the paper's data), fits the cylindrical model (and the
    Cartesian one for comparison), and writes the report; the metrics carry the errors
    against the exact truth.
    """
    from heartspline.phantom import artificial_heart, write_phantom

    out = _prepare_out(out_dir)
    data_dir = out / "input"
    if not (data_dir / "truth.json").is_file():
        progress("generating the artificial heart phantom (level 1)")
        write_phantom(artificial_heart(1), data_dir, formats=("bitmap",))
    return run_fit(data_dir / "bitmaps", out, FitOptions(compare=("cartesian",)), progress)
