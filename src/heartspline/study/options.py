"""The parameters of one study: :class:`FitOptions`, their validation and their text form.

(The memory budget, :func:`memory_budget` and :func:`parse_size`, is re-exported from
:mod:`heartspline.imaging.budget` for the command line, which talks to this layer only.)

One definition serves the command line, the Python API and batch manifests: the CLI
builds a :class:`FitOptions` from its flags, a manifest cell is parsed by
:func:`parse_option` into the type of the field it names, and :func:`check_options`
lists every value that would make any study fail the same way.
"""

from __future__ import annotations

import re
import types
import typing
from dataclasses import asdict, dataclass, fields
from typing import Any

from heartspline.analysis.clinical import MYOCARDIAL_DENSITY_G_PER_ML
from heartspline.errors import InputError
from heartspline.imaging.budget import budget_bytes, format_bytes, memory_budget, parse_size

__all__ = ["CONVENTIONS", "METHODS", "TARGETS", "FitOptions", "check_options", "describe_type",
           "memory_budget", "option_types", "options_dict", "parse_option", "parse_size",
           "validate"]

TARGETS = ("auto", "outer", "endo", "epi", "myo")
#: Segmentation methods for intensity images: the paper's threshold and edge pipeline, or
#: the B-spline explicit active surface (cine MRI); ``auto``: active for MR cine series,
#: the paper's pipeline otherwise.
METHODS = ("auto", "paper", "active")
#: Volume conventions (``docs/conventions.md``); ``auto``: slabs for stacks with a slice
#: spacing of 3 mm or more, surface otherwise.
CONVENTIONS = ("auto", "slabs", "surface")
_MAX_CTRL = 400          # control points per direction: far beyond any heart surface
_MAX_ANGLES = 4096
_MAX_SLICES = 4096
_MAX_MESH = 4096
# Peak memory per unit of what the options ask for, measured on a fit of the phantom with
# twice the margin (1024 x 512 mesh: ~700 B per vertex; 512 rays x 512 slices: ~130 B per
# point; a 200 x 200 net: ~5 kB per control point), so a request that cannot fit the
# memory budget is refused before the study starts.
_BYTES_PER_MESH_VERTEX = 1536
_BYTES_PER_RAY_POINT = 512
_BYTES_PER_CONTROL_POINT = 10240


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
    method : {"auto", "paper", "active"}
        How an intensity image is segmented: ``"paper"``, the threshold and grey-level
        slope pipeline of the paper (Sec. 4.1; CT); ``"active"``, the B-spline explicit
        active surface, which finds the LV in a cine MRI series by itself
        (:mod:`heartspline.segment`); ``"auto"``, active for MR cine series, paper
        otherwise. Contours, label maps and points are never segmented.
    convention : {"auto", "slabs", "surface"}
        How volumes are counted (``docs/conventions.md``): ``"slabs"``, every
        short-axis contour a slab one slice spacing thick (as disc summation and voxel
        counting do); ``"surface"``, the model's own closed volume; ``"auto"``, slabs
        for stacks with a slice spacing of 3 mm or more.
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
        Cine phase to fit (0-based); default the first (ED for contour cases).
    mesh_res : (int, int)
        Mesh resolution of the exported surfaces.
    density_g_per_ml : float
        Myocardial density for the mass.
    figures : bool
        Write figures, the viewer and the report.
    compare : tuple of str
        Other model kinds to fit to the same points for comparison.
    height_cm, weight_kg : float, optional
        The patient's size: body-surface area and indexed values.
    heart_rate_bpm : float, optional
        Heart rate, for the cardiac output.
    """

    model: str = "cylindrical"
    degree: tuple[int, int] = (3, 3)
    n_ctrl: tuple[int, int] = (16, 12)
    target: str = "auto"
    method: str = "auto"
    convention: str = "auto"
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


def options_dict(options: FitOptions) -> dict[str, Any]:
    """JSON-ready form of the options (tuples as lists)."""
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(options).items()}


def _in_range(name: str, value: float | None, lo: float, hi: float, unit: str = "") -> list[str]:
    if value is None or lo <= value <= hi:
        return []
    return [f"{name}={value!r} is outside {lo:g}..{hi:g}{unit}"]


def check_options(options: FitOptions) -> list[str]:
    """Problems of option values that would fail every study the same way.

    Values out of range first; when there are none, the options whose arrays (mesh
    vertices, control points, resampled edge points) would not fit the memory budget
    in force (:mod:`heartspline.imaging.budget`), from measured costs per element.

    Returns
    -------
    list of str
        One message per problem (empty when the options are usable); the CLI exits 2
        and a manifest is refused with them.
    """
    from heartspline.models import MODEL_CLASSES

    o = options
    out = [f"{name}={value!r} is not a model; use one of {sorted(MODEL_CLASSES)}"
           for name, value in (("model", o.model), *(("compare", c) for c in o.compare))
           if value not in MODEL_CLASSES]
    if o.target not in TARGETS:
        out.append(f"target={o.target!r} is not one of {list(TARGETS)}")
    if o.method not in METHODS:
        out.append(f"method={o.method!r} is not one of {list(METHODS)}")
    if o.convention not in CONVENTIONS:
        out.append(f"convention={o.convention!r} is not one of {list(CONVENTIONS)}")
    if min(o.degree) < 1 or max(o.degree) > 5:
        out.append(f"degree={o.degree} must be 1..5 in each direction (3 = cubic)")
    if min(o.n_ctrl) < 2 or max(o.n_ctrl) > _MAX_CTRL:
        out.append(f"n_ctrl={o.n_ctrl} must be 2..{_MAX_CTRL} in each direction")
    out += _in_range("n_angles", o.n_angles, 8, _MAX_ANGLES)
    out += _in_range("n_slices", o.n_slices, 3, _MAX_SLICES)
    if min(o.mesh_res) < 3 or max(o.mesh_res) > _MAX_MESH:
        out.append(f"mesh_res={o.mesh_res} must be 3..{_MAX_MESH} in each direction")
    out += _in_range("smoothing_mm", o.smoothing_mm, 0.0, 20.0, " mm")
    out += _in_range("target_rms_mm", o.target_rms_mm, 1e-3, 100.0, " mm")
    out += _in_range("density_g_per_ml", o.density_g_per_ml, 0.5, 2.0, " g/ml")
    out += _in_range("height_cm", o.height_cm, 40.0, 260.0, " cm")
    out += _in_range("weight_kg", o.weight_kg, 2.0, 400.0, " kg")
    out += _in_range("heart_rate_bpm", o.heart_rate_bpm, 10.0, 300.0, " beats/min")
    if o.phase is not None and o.phase < 0:
        out.append(f"phase={o.phase} must be 0 or more (phases are 0-based)")
    return out or _budget_problems(o)


def _budget_problems(o: FitOptions) -> list[str]:
    """Options whose arrays would not fit the memory budget in force (estimated)."""
    budget = budget_bytes()
    asks = [("mesh_res", o.mesh_res, "mesh vertices", _BYTES_PER_MESH_VERTEX, "96,48"),
            ("n_ctrl", o.n_ctrl, "control points", _BYTES_PER_CONTROL_POINT, "16,12")]
    if o.n_slices is not None:
        asks.append(("n_angles x n_slices", (o.n_angles, o.n_slices), "edge points",
                     _BYTES_PER_RAY_POINT, "48 x 40"))
    out = []
    for name, pair, what, per, usual in asks:
        count = int(pair[0]) * int(pair[1])
        if count * per > budget:
            out.append(f"{name}={pair} asks for {count:,} {what}, about "
                       f"{format_bytes(count * per)} of memory, but the memory budget is "
                       f"{format_bytes(budget)}; lower {name} (usual: {usual}) or raise "
                       "--memory-budget")
    return out


def validate(options: FitOptions) -> FitOptions:
    """Return ``options`` unchanged, or raise :class:`InputError` listing its problems."""
    problems = check_options(options)
    if problems:
        raise InputError("invalid options: " + "; ".join(problems))
    return options


# -- text form (manifest cells) ----------------------------------------------------------
def option_types() -> dict[str, Any]:
    """The type hint of every :class:`FitOptions` field, by name."""
    hints = typing.get_type_hints(FitOptions)
    return {f.name: hints[f.name] for f in fields(FitOptions)}


def describe_type(hint: Any) -> str:
    """What a cell of a field of type ``hint`` must look like, for messages."""
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (types.UnionType, typing.Union):
        return describe_type(next(a for a in args if a is not type(None)))
    if typing.get_origin(hint) is tuple:
        if args[-1] is Ellipsis:
            return "a list of names like cartesian,radial"
        what = "integers" if args[0] is int else "numbers"
        return f"{len(args)} {what} like " + ",".join(["16", "12", "40"][:len(args)])
    return {bool: "true or false", int: "an integer", float: "a number"}.get(hint, "text")


def _scalar(text: str, kind: Any) -> Any:
    if kind is bool:
        flags = {"true": True, "yes": True, "1": True, "on": True,
                 "false": False, "no": False, "0": False, "off": False}
        if text.lower() not in flags:
            raise ValueError(text)
        return flags[text.lower()]
    if kind is int:
        return int(text)
    if kind is float:
        value = float(text)
        if value != value or value in (float("inf"), float("-inf")):
            raise ValueError(text)
        return value
    return text


def parse_option(text: str, hint: Any) -> Any:
    """Convert one text cell to the type ``hint`` of a FitOptions field.

    Tuples accept ``"16,12"``, ``"16x12"`` or ``"16 12"``; booleans true/false, yes/no,
    1/0, on/off. Raises ``ValueError`` when the text does not parse.
    """
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (types.UnionType, typing.Union):
        return parse_option(text, next(a for a in args if a is not type(None)))
    if typing.get_origin(hint) is tuple:
        parts = [p for p in re.split(r"[,;\s]+" if args[0] is str else r"[,;x\s]+", text) if p]
        kinds = [args[0]] * len(parts) if args[-1] is Ellipsis else list(args)
        if len(parts) != len(kinds):
            raise ValueError(text)
        return tuple(_scalar(p, k) for p, k in zip(parts, kinds, strict=True))
    return _scalar(text, hint)
