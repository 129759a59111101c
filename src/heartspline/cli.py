"""The ``heartspline`` command: parses, calls the study layer, prints, sets exit codes.

Exit codes: 0 ok, 2 usage (bad options, an output folder that would overwrite an
input), 3 bad input, 4 fit failure, 1 any other heartspline error
(an output that cannot be written, a missing optional dependency) or, for ``batch``, a
study that failed. Errors print one line without a traceback; ``--debug`` shows it.
"""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import heartspline.study._idle  # noqa: F401  (counts idle cores from now: the figures)
from heartspline.errors import FitError, HeartsplineError, InputError, UsageError

__all__ = ["build_parser", "main"]

EXIT_OK, EXIT_ERROR, EXIT_USAGE, EXIT_INPUT, EXIT_FIT = 0, 1, 2, 3, 4


def _pair(text: str) -> tuple[int, int]:
    try:
        a, b = (int(x) for x in text.replace("x", ",").split(","))
    except ValueError:
        msg = f"expected two integers like 16,12; got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None
    return a, b


def _point(text: str) -> tuple[float, float, float]:
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        msg = f"expected x,y,z in mm like 12.5,-3,40; got {text!r}"
        raise argparse.ArgumentTypeError(msg) from None
    return x, y, z


def _size(text: str) -> int:
    from heartspline.study.options import parse_size

    try:
        return parse_size(text)
    except InputError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("out"),
                   help="output folder (created; files are written atomically) [out]")
    p.add_argument("--memory-budget", type=_size, default=None, metavar="SIZE",
                   help="refuse inputs whose arrays would need more memory than this, e.g. "
                        "8G [$HEARTSPLINE_MEMORY_BUDGET or 4G]")
    p.add_argument("--json", action="store_true", help="print metrics.json to stdout")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quiet", "-q", action="store_true", help="no progress, only errors")
    g.add_argument("--verbose", "-v", action="store_true", help="say each step in full")
    p.add_argument("--debug", action="store_true", help="show tracebacks of errors")


def _add_fit_options(p: argparse.ArgumentParser) -> None:
    m = p.add_argument_group("model")
    m.add_argument("--model", choices=["cylindrical", "cartesian", "radial"],
                   default="cylindrical",
                   help="what is splined: r, theta, z (the paper's eq. 6); x, y, z (eq. 4); "
                        "or r(theta, z) [cylindrical]")
    m.add_argument("--degree", type=_pair, default=(3, 3), metavar="P,Q",
                   help="degrees around and along the long axis; 3 = cubic [3,3]")
    m.add_argument("--n-ctrl", type=_pair, default=(16, 12), metavar="NU,NV",
                   help="control points around and along (the along count includes the "
                        "apex row) [16,12]")
    m.add_argument("--fit-smoothing", type=float, default=None, metavar="LAMBDA",
                   help="weight of the control-net second-difference penalty; default none "
                        "on a full grid, 1e-6 on scattered points")
    m.add_argument("--target-rms", type=float, default=None, metavar="MM",
                   help="insert knots where residuals are largest until this RMS distance")
    m.add_argument("--convention", choices=["auto", "slabs", "surface"], default="auto",
                   help="how volumes are counted: slabs (each short-axis contour a slab one "
                        "slice spacing thick, as disc summation and voxel counting), surface "
                        "(the model's own closed volume); auto: slabs for slice spacings of "
                        "3 mm or more (docs/conventions.md) [auto]")
    e = p.add_argument_group("segmentation of an image")
    e.add_argument("--method", choices=["auto", "paper", "active"], default="auto",
                   help="paper: the threshold and grey-level slope edges of the paper "
                        "(Sec. 4.1, CT); active: find the heart unaided (the LV of a cine MRI "
                        "series by the B-spline active surface, the heart of a real chest CT "
                        "by its contrast chambers) or, on another CT volume, evolve the "
                        "active surface from the paper's edges; auto: active for MR cine "
                        "series and real chest CT, paper otherwise [auto]")
    e.add_argument("--target", choices=["auto", "outer", "endo", "epi", "myo"], default="auto",
                   help="surface to model: the object's outer surface, the blood pool, the "
                        "epicardium, or both myocardial borders; auto: what a label map or "
                        "contour set holds, else the outer surface [auto]")
    e.add_argument("--n-angles", type=int, default=48,
                   help="rays per slice (the paper's n uses 25) [48]")
    e.add_argument("--n-slices", type=int, default=None,
                   help="resample to this many slices (the paper's m = 40) [as cast]")
    e.add_argument("--smoothing-mm", type=float, default=1.0,
                   help="Gaussian sigma of the image smoothing, mm [1.0]")
    e.add_argument("--threshold", type=float, default=None,
                   help="segmentation threshold in HU [automatic: Otsu]")
    e.add_argument("--seed-point", type=_point, default=None, metavar="X,Y,Z",
                   help="a world point (mm) inside the structure, for the ROI")
    r = p.add_argument_group("input")
    r.add_argument("--format", default=None,
                   help="reader to use instead of guessing from the content (dicom, nifti, "
                        "bitmap, labelmap, sunnybrook, guidepoints, contour_csv, pointcloud)")
    r.add_argument("--series", default=None, help="DICOM series (UID, number or description)")
    r.add_argument("--labels", default=None,
                   help="label mapping of a label map: a preset, acdc (1 RV cavity, 2 LV "
                        "myocardium, 3 LV cavity) or ukbb (1 LV cavity, 2 LV myocardium, 3 RV "
                        "cavity), or name=value pairs, e.g. 'endo=3,myo=2' (names endo, myo, "
                        "rv, outer); default: found from the anatomy of an integer image with "
                        "few values")
    r.add_argument("--phase", type=int, default=None, help="cine phase to fit (0-based)")
    b = p.add_argument_group("patient (for indexed values)")
    b.add_argument("--height-cm", type=float, default=None, help="height, cm (for BSA)")
    b.add_argument("--weight-kg", type=float, default=None,
                   help="weight, kg (LV mass index in g/kg; with --height-cm also g/m^2)")
    b.add_argument("--heart-rate", type=float, default=None, metavar="BPM",
                   help="heart rate, beats/min (cardiac output of 'ef')")
    o = p.add_argument_group("output")
    o.add_argument("--mesh-res", type=_pair, default=(96, 48), metavar="NU,NV",
                   help="samples around and along of the exported meshes [96,48]")
    o.add_argument("--no-figures", action="store_true",
                   help="skip figures, viewer and report (faster)")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``heartspline`` command."""
    parser = argparse.ArgumentParser(
        prog="heartspline",
        description="Closed B-spline models of heart surfaces from CT/MRI slices, and the "
                    "volumes, mass and ejection fraction they give.")
    from heartspline._version import __version__

    parser.add_argument("--version", action="version", version=f"heartspline {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("demo", help="phantom -> fit -> metrics -> report, no downloads",
                       description="Run the whole pipeline on the built-in artificial-heart "
                                   "phantom and write the report; errors against the exact "
                                   "truth are printed.")
    _add_common(p)

    p = sub.add_parser("fit", help="fit one study",
                       description="Fit a closed B-spline surface model to one study. INPUT "
                                   "is a DICOM folder, a NIfTI file, a folder of bitmaps with an "
                                   "index file, a label map, a contour folder or file, or a "
                                   "point cloud; the reader is picked from the content.")
    p.add_argument("input", type=Path, metavar="INPUT")
    _add_common(p)
    _add_fit_options(p)

    p = sub.add_parser("ef", help="ejection fraction from ED and ES (or one cine input)",
                       description="Fit the blood pool at end-diastole and end-systole and "
                                   "report EDV, ESV, stroke volume and EF (eq. 8). With one "
                                   "cine INPUT every phase is fitted; one patient folder of "
                                   "ACDC, UK Biobank or M&Ms is measured by its ED and ES "
                                   "(or cine) label maps.")
    p.add_argument("ed_input", type=Path, metavar="ED_INPUT")
    p.add_argument("es_input", type=Path, nargs="?", default=None, metavar="ES_INPUT")
    _add_common(p)
    _add_fit_options(p)

    p = sub.add_parser("phantom", help="synthetic data with truth.json",
                       description="Write a phantom with exact truth: the paper's artificial "
                                   "heart (levels 1-3) or a left ventricle at ED or ES.")
    p.add_argument("kind", choices=["heart", "lv-ed", "lv-es"])
    p.add_argument("--level", type=int, choices=[1, 2, 3], default=1,
                   help="deformation level of the artificial heart [1]")
    p.add_argument("--noise", type=float, default=0.0, help="noise sigma, HU [0]")
    p.add_argument("--oblique", action="store_true", help="tilt the long axis")
    p.add_argument("--formats", default="bitmap,dicom,nifti",
                   help="comma-separated: bitmap, dicom, nifti [all]")
    p.add_argument("--out", type=Path, required=True, help="new folder to write into")
    p.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    p.add_argument("--quiet", "-q", action="store_true", help="print nothing on success")

    p = sub.add_parser("batch", help="many studies on a Dask cluster",
                       description="Run one study per manifest row (columns id, input or "
                                   "ed_input + es_input, optional command fit|ef and any "
                                   "option below by its name, e.g. model, n_ctrl, target). "
                                   "The options given here are the defaults of every row. "
                                   "Writes results.csv, results.parquet and studies/<id>/; "
                                   "a rerun skips the studies already done. Exits 1 when a "
                                   "study failed (its row says why).")
    p.add_argument("manifest", type=Path)
    p.add_argument("--scheduler", default=None, help="address of an existing Dask scheduler")
    p.add_argument("--workers", type=int, default=2, help="local workers [2]")
    _add_common(p)
    _add_fit_options(p)

    p = sub.add_parser("view", help="write and open the HTML viewer of a model.json",
                       description="Write MODEL_viewer.html beside MODEL.json and open it.")
    p.add_argument("model", type=Path, metavar="MODEL.json")
    p.add_argument("--out", type=Path, default=None,
                   help="folder for MODEL_viewer.html [beside MODEL.json]")
    p.add_argument("--no-open", action="store_true", help="write the file only")
    p.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    return parser


def _options(args: argparse.Namespace) -> Any:
    """FitOptions from the parsed flags; out-of-range values are a UsageError (exit 2)."""
    from heartspline.study.options import FitOptions, check_options

    options = FitOptions(model=args.model, degree=args.degree, n_ctrl=args.n_ctrl,
                         target=args.target, method=args.method, convention=args.convention,
                         n_angles=args.n_angles, n_slices=args.n_slices,
                         smoothing_mm=args.smoothing_mm, threshold=args.threshold,
                         seed_point=args.seed_point, fit_smoothing=args.fit_smoothing,
                         target_rms_mm=args.target_rms, format=args.format, series=args.series,
                         labels=args.labels, phase=args.phase, mesh_res=args.mesh_res,
                         figures=not args.no_figures, height_cm=args.height_cm,
                         weight_kg=args.weight_kg, heart_rate_bpm=args.heart_rate)
    problems = check_options(options)
    if problems:
        raise UsageError("invalid options: " + "; ".join(problems))
    return options


class _Progress:
    """Stage-by-stage progress on stderr (a tqdm bar), silent with --quiet."""

    def __init__(self, quiet: bool, verbose: bool) -> None:
        self.quiet, self.verbose = quiet, verbose
        self.bar: Any = None
        self.lines = not quiet and (verbose or not sys.stderr.isatty())
        if not quiet and not self.lines:
            from tqdm import tqdm

            self.bar = tqdm(total=None, unit=" steps", file=sys.stderr, leave=False,
                            bar_format="{desc} [{elapsed}]", dynamic_ncols=True)

    def __call__(self, stage: str) -> None:
        if self.lines:  # a log or --verbose: one line per stage
            print(f"- {stage}", file=sys.stderr, flush=True)
        elif self.bar is not None:
            self.bar.set_description_str(stage)
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


_CLINICAL = ("cardiac_phase", "phase", "edv_ml", "esv_ml", "sv_ml", "ef_percent", "lv_mass_g",
             "lv_mass_es_g", "co_l_per_min", "edvi_ml_m2", "esvi_ml_m2", "svi_ml_m2",
             "lv_mass_index_g_per_m2", "lv_mass_index_g_per_kg", "bsa_mosteller_m2",
             "ed_phase", "es_phase", "ed_time_ms", "es_time_ms", "v_endo_ml", "v_epi_ml",
             "myocardial_volume_ml", "edv_discs_ml", "esv_discs_ml", "ef_discs_percent",
             "lv_mass_discs_g", "convention", "convention_reason")
_PER_SURFACE = ("volume_ml", "volume_surface_ml", "volume_slabs_ml", "volume_discs_ml",
                "surface_area_cm2", "fit_rms_mm", "fit_max_mm", "n_points", "n_slices")


def _fmt(v: Any) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _print_metrics(metrics: dict[str, Any], as_json: bool, quiet: bool, out: Path) -> None:
    if as_json:
        print(json.dumps(metrics, indent=2, default=str))
        return
    if quiet:
        return
    rows = [(k, metrics[k]) for k in _CLINICAL if metrics.get(k) is not None]
    if "surface" in metrics:
        rows.insert(0, ("headline surface", metrics["surface"]))
    width = max([len(k) for k, _ in rows] + [24])
    for k, v in rows:
        print(f"{k:<{width}}  {_fmt(v)}")
    for name, vals in metrics.get("surfaces", {}).items():
        shown = ", ".join(f"{q} {_fmt(vals[q])}" for q in _PER_SURFACE if q in vals)
        print(f"{name + ' surface':<{width}}  {shown}")
    for label in ("ed", "es"):
        block = metrics.get(label)
        if isinstance(block, dict):
            phase = "" if block.get("phase") is None else f" (phase {block['phase']})"
            for name, vals in block.get("surfaces", {}).items():
                shown = ", ".join(f"{q} {_fmt(vals[q])}" for q in _PER_SURFACE if q in vals)
                print(f"{label.upper() + phase + ' ' + name:<{width}}  {shown}")
    for name, t in metrics.get("truth", {}).items():
        if isinstance(t, dict) and "volume_error_pct" in t:
            area = t.get("area_error_pct")
            print(f"truth ({name}): volume {t['volume_ml']:.2f} ml, error "
                  f"{t['volume_error_pct']:+.3f} %"
                  + ("" if area is None else f"; lateral area error {area:+.3f} %"))
    if metrics.get("studies") is not None:
        for k in ("studies", "ok", "failed", "reused", "run", "wall_s", "cluster"):
            print(f"{k:<{width}}  {_fmt(metrics.get(k))}")
    print(f"outputs in {out}")


def _run(args: argparse.Namespace) -> int:
    from heartspline import study

    if args.command == "phantom":
        paths = study.run_phantom(args.kind, args.out, level=args.level, noise_hu=args.noise,
                                  oblique=args.oblique, formats=tuple(args.formats.split(",")))
        if not args.quiet:
            for k, v in paths.items():
                print(f"{k:<8} {v}")
        return EXIT_OK
    if args.command == "view":
        path = study.run_view(args.model, args.out)
        print(path)
        if not args.no_open:
            import webbrowser

            webbrowser.open(path.resolve().as_uri())
        return EXIT_OK
    from heartspline.study.options import memory_budget

    progress = _Progress(args.quiet or args.json, args.verbose)
    try:
        with memory_budget(args.memory_budget):
            if args.command in ("demo", "fit"):
                result = (study.run_demo(args.out, progress) if args.command == "demo" else
                          study.run_fit(args.input, args.out, _options(args), progress))
                metrics = result.metrics
            elif args.command == "ef":
                metrics = study.run_ef(args.ed_input, args.es_input, args.out,
                                       _options(args), progress)
            else:
                from heartspline.study.batch import run_batch

                metrics = run_batch(args.manifest, args.out, scheduler=args.scheduler,
                                    workers=args.workers, progress=progress,
                                    options=_options(args))
    finally:
        progress.close()
    for text in metrics.get("warnings", []):  # skipped files, implausible numbers: never silent
        print(f"heartspline: warning: {' '.join(str(text).split())}", file=sys.stderr)
    _print_metrics(metrics, args.json, args.quiet, args.out)
    if args.command == "batch" and metrics.get("failed"):
        print(f"heartspline: error: {metrics['failed']} of {metrics['studies']} studies failed; "
              f"their rows in {metrics['results_csv']} say why", file=sys.stderr)
        return EXIT_ERROR
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``heartspline`` command; returns the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return _run(args)
    except HeartsplineError as exc:
        if getattr(args, "debug", False):
            traceback.print_exc()
        print(f"heartspline: error: {' '.join(str(exc).split())}", file=sys.stderr)
        if isinstance(exc, UsageError):
            return EXIT_USAGE
        if isinstance(exc, InputError):
            return EXIT_INPUT
        if isinstance(exc, FitError):
            return EXIT_FIT
        return EXIT_ERROR
    except MemoryError:
        if getattr(args, "debug", False):
            traceback.print_exc()
        print("heartspline: error: out of memory; crop or downsample the input, or lower "
              "--memory-budget so that oversized inputs are refused up front", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt:
        print("heartspline: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
