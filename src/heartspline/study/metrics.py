"""The numbers of one study: each surface measured, the clinical set, and what to doubt.

(A phantom's exact truth is compared in :mod:`~heartspline.study.truth`.)

:func:`surface_metrics` measures one fitted surface (its own closed volume, the slab
volume of a short-axis stack, the disc-summation figure of its contours, the fit
residuals); :func:`summary` names the clinical quantities (EDV or ESV by the phase, LV
mass, indexed values) under one key each and states the volume convention;
:func:`plausibility` lists the warnings a reader must see before trusting a number.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from heartspline._typing import FloatArray
from heartspline.analysis import measure
from heartspline.analysis.baselines import polygon_area_vector
from heartspline.analysis.clinical import body_surface_area_m2, mass_index
from heartspline.analysis.slabs import default_convention, slab_volume_ml
from heartspline.analysis.wall import WALL_MIN_MM, radial_wall_thickness, thin_wall_fraction
from heartspline.errors import HeartsplineError, InputError
from heartspline.fitting import residual_summary
from heartspline.fitting.residuals import closest_points
from heartspline.geometry import ContourStack
from heartspline.geometry.frames import principal_axis
from heartspline.models import ModelBase

__all__ = ["COARSE_SPACING_MM", "MASS_AGREEMENT", "MIN_LV_ROUNDNESS", "OFF_AXIS_DEG",
           "PLAUSIBLE", "SURFACE_ML", "body_indices", "extent_consistency",
           "mass_consistency", "off_axis_warnings", "plausibility", "roundness",
           "roundness_warnings", "slice_layout", "summary", "surface_metrics",
           "unit_warnings", "voxel_volumes_ml"]

#: Ranges outside which a number is reported with a warning (adult and paediatric LVs).
PLAUSIBLE = {"lv_mass_g": (30.0, 400.0), "edv_ml": (20.0, 600.0), "ef_percent": (5.0, 90.0)}
#: Volumes of any cardiac surface, ml (an infant's end-systolic LV to a dilated whole
#: heart): outside, the coordinates are probably not in mm.
SURFACE_ML = (1.0, 5000.0)
#: Units a mesh or point set may have come in, with their factor to mm.
_UNITS = (("cm", 10.0), ("m", 1000.0), ("um", 1e-3))
_RESIDUAL_SAMPLE = 50_000
_THIN_SHARE = 0.10      # warn when more than this share of the wall is under 2 mm
#: The slab volume and the disc figure of the same contours differ only by the smooth
#: interpolation between slices: measured within 1.2 % on every real case with closed
#: contours; more than this means contours the model does not follow.
DISC_AGREEMENT = 0.05
#: Heart muscle is nearly incompressible: the LV masses measured at ED and at ES of one
#: cycle agree closely, and a difference beyond this share means one of the four surfaces
#: is off (measured on the automatic segmentations: +21 % and +35 % where the ES
#: endocardium lies inside the trabeculae, docs/accuracy_segmentation.md).
MASS_AGREEMENT = 0.20
#: Short-axis slices further apart than this (mm) leave the base and the apex poorly
#: placed: the standard cine protocol (SCMR 2020: 6-8 mm slices with 2-4 mm gaps) is 10 mm.
COARSE_SPACING_MM = 12.0
#: A left ventricle's cavity is round in section and longer than wide: of its surface
#: points' three principal spreads (standard deviations), the smallest over the middle
#: one (:func:`roundness`) is 0.83-0.99 on the shared real cases (cine MRI segmented,
#: expert contours, guide points, CT; ED and ES). Below this the cavity is flat: a
#: slice spacing or pixel size lost from the header, or contours covering a part of it.
MIN_LV_ROUNDNESS = 0.55
#: Tilt of the line through a stack's slice centres from its axis beyond which a fit that
#: fails says so (:func:`off_axis_warnings`): Sunnybrook's and biv-me's lie 6-7 degrees off
#: the slice normal, the cine phantom fits up to 20 and is refused at 25.
OFF_AXIS_DEG = 15.0


# -- one surface -------------------------------------------------------------------------
def _vector_area(points: FloatArray, stack: ContourStack) -> FloatArray:
    """Vector area of a slice's points ordered by angle about the stack's axis, mm^2 (3,).

    Its norm is the contour's area in its own plane (:func:`polygon_area_vector`), its
    direction the plane's normal, on the axis' side.
    """
    d = stack.frame.to_local(points)[:, :2]
    d = d - d.mean(axis=0)
    return polygon_area_vector(points[np.argsort(np.arctan2(d[:, 1], d[:, 0]))])


def _disc_factor(centres: FloatArray, heights: FloatArray, vectors: FloatArray) -> float:
    """The slice planes' spacing along their normal over the slices' spacing along the axis.

    A contour's disc is its in-plane area times the planes' spacing along their normal;
    its area times this factor is that disc per mm of axis. 1 for contours across the
    axis; ``cos(tilt)`` for sections tilted off an axis through their centres (a
    sheared stack: their areas projected across the axis); ``1 / cos(tilt)`` for an
    axis tilted through sections stacked along their normal.
    """
    order = np.argsort(heights)
    normal = (vectors / np.linalg.norm(vectors, axis=1, keepdims=True)).sum(axis=0)
    along_axis = float(np.median(np.diff(heights[order])))
    along_normal = float(np.median(np.diff(centres[order] @ (normal / np.linalg.norm(normal)))))
    if not along_axis > 0 or not along_normal > 0:
        return 1.0                     # slices on one height: no spacing to compare
    ratio = along_normal / along_axis
    return 1.0 if abs(ratio - 1.0) < 1e-9 else ratio


def slice_layout(stack: ContourStack | FloatArray) -> dict[str, Any] | None:
    """Heights, spacing and contour areas of a stack of slices (None for point sets).

    Heights and spacing are the stack's own, along its axis
    (:meth:`ContourStack.slice_heights`, :meth:`ContourStack.slice_spacing`). Areas are
    the recorded contour areas, else each slice's points ordered by angle about the axis,
    by the shoelace formula in their plane; either times the ratio of the planes'
    spacing along their normal to the slices' spacing along the axis, so that
    ``areas * spacing`` are the discs (in-plane area times the planes' spacing) whatever
    the axis: for sections tilted off an axis through their centres (a stack planned
    off the LV's axis, a contour CSV's axis) the ratio is the cosine of the tilt, and
    the areas are the sections projected across the axis.
    """
    if not isinstance(stack, ContourStack) or stack.n_slices < 2:
        return None
    keep = np.bincount(stack.slice_index, minlength=stack.n_slices) >= 3
    heights = stack.slice_heights()[keep]
    slices = [stack.slice_points(int(j)) for j in np.flatnonzero(keep)]
    vectors = np.array([_vector_area(p, stack) for p in slices])
    areas = stack.meta.get("slice_areas_mm2")
    if areas is None or len(areas) != len(heights):
        areas = np.linalg.norm(vectors, axis=1)
    factor = _disc_factor(np.array([p.mean(axis=0) for p in slices]), heights, vectors)
    return {"heights_mm": heights, "spacing_mm": stack.slice_spacing(),
            "areas_mm2": np.asarray(areas, dtype=float) * factor, "n_slices": len(heights)}


def surface_metrics(model: ModelBase, data: ContourStack | FloatArray, convention: str
                    ) -> dict[str, Any]:
    """Every number of one fitted surface, under the volume convention asked for.

    Parameters
    ----------
    model : ModelBase
        The fitted closed model.
    data : ContourStack or ndarray, shape (N, 3)
        What it was fitted to.
    convention : {"auto", "slabs", "surface"}
        ``volume_ml`` is ``volume_slabs_ml`` or ``volume_surface_ml`` accordingly;
        ``"auto"`` picks slabs for stacks with a slice spacing of 3 mm or more.

    Returns
    -------
    dict
        :func:`heartspline.analysis.measure`'s keys, ``volume_surface_ml``, the fit
        residuals (``fit_rms_mm``, ``fit_max_mm``, ``fit_mean_mm``, ``fit_p95_mm``,
        ``n_points``), ``convention`` and ``convention_reason``; for a short-axis stack
        also ``volume_slabs_ml`` (and its parts), ``volume_discs_ml`` (disc summation of
        the contours), ``n_slices`` and ``slice_spacing_mm`` — for contours on image slices
        only, not for edges sampled by rays at chosen heights.
    """
    points = data.points if isinstance(data, ContourStack) else np.asarray(data)
    sample = points
    if len(points) > _RESIDUAL_SAMPLE:
        rng = np.random.default_rng(0)
        sample = points[rng.choice(len(points), _RESIDUAL_SAMPLE, replace=False)]
    res = residual_summary(closest_points(model, sample)[2])
    out: dict[str, Any] = {**measure(model), "fit_rms_mm": res["rms_mm"],
                           "fit_max_mm": res["max_mm"], "fit_mean_mm": res["mean_mm"],
                           "fit_p95_mm": res["p95_mm"], "n_points": len(points)}
    out["volume_surface_ml"] = out["volume_ml"]
    rays = isinstance(data, ContourStack) and not data.native_slices
    layout = None if rays else slice_layout(data)    # ray heights are no slabs of anything
    spacing = None if layout is None else layout["spacing_mm"]
    chosen = ("surface" if rays else default_convention(spacing)) if convention == "auto" \
        else convention
    if layout is None:
        if chosen == "slabs":
            raise InputError("convention 'slabs' counts short-axis contours (one per image "
                             "slice) as slabs, but this input is "
                             + ("edges found along rays at chosen heights" if rays else
                                "a point set without slices")
                             + "; use --convention surface, or give contours or a label map")
        reason = ("edges found along rays from an image, which stop short of the ends: the "
                  "model's surface, its apex extrapolated" if rays else
                  "points without slices: the model's own closed volume")
    else:
        assert isinstance(data, ContourStack) and spacing is not None
        slabs = slab_volume_ml(model, data.frame, layout["heights_mm"], spacing)
        out.update({"volume_slabs_ml": slabs["volume_ml"],
                    "volume_between_contours_ml": slabs["between_ml"],
                    "apex_half_slab_ml": slabs["apex_half_slab_ml"],
                    "base_half_slab_ml": slabs["base_half_slab_ml"],
                    "volume_discs_ml": float(layout["areas_mm2"].sum()) * spacing / 1e3,
                    "n_slices": layout["n_slices"], "slice_spacing_mm": spacing})
        if convention != "auto":
            reason = "asked for (--convention)"
        elif chosen == "slabs":
            reason = (f"slice spacing {spacing:.1f} mm >= 3 mm: each contour a slab one "
                      "spacing thick, as disc summation and voxel counting")
        else:
            reason = f"slice spacing {spacing:.2f} mm < 3 mm: dense data, the model's surface"
    out["volume_ml"] = out[f"volume_{chosen}_ml"]
    out["convention"], out["convention_reason"] = chosen, reason
    dropped = data.meta.get("dropped_slices") if isinstance(data, ContourStack) else None
    if dropped:
        out["dropped_slices"] = list(dropped)
    return out


# -- the clinical summary ----------------------------------------------------------------
def summary(per: Mapping[str, Mapping[str, Any]], density_g_per_ml: float,
            geometry: Mapping[str, Any], height_cm: float | None = None,
            weight_kg: float | None = None) -> dict[str, Any]:
    """Top-level metrics: the headline surface, the myocardium and the clinical names.

    The headline (``surface``) is the endocardium when there is one (the cavity is what
    EDV, ESV and EF are about), else the only surface, unless ``geometry["headline"]``
    names another (a chest CT: its whole heart, the LV pool found there being partial);
    ``volume_ml``,
    ``surface_area_cm2``, ``fit_rms_mm``... are all that surface's own. With both
    borders: ``v_endo_ml``, ``v_epi_ml``, ``myocardial_volume_ml``, ``lv_mass_g`` and the
    disc-summation figures beside them; at a known ED or ES phase the cavity volume is
    also ``edv_ml`` or ``esv_ml``.
    """
    main = geometry.get("headline") or ("endo" if "endo" in per else next(iter(per)))
    if main not in per:
        main = "endo" if "endo" in per else next(iter(per))
    m: dict[str, Any] = {k: per[main][k] for k in (
        "volume_ml", "surface_area_cm2", "fit_rms_mm", "fit_max_mm", "n_points",
        "n_control_points", "model", "degree", "convention", "convention_reason")}
    m["surface"] = main
    if "volume_discs_ml" in per[main]:
        m["volume_discs_ml"] = per[main]["volume_discs_ml"]
    m["phase"] = geometry.get("phase")
    m["cardiac_phase"] = geometry.get("cardiac_phase")
    if "endo" in per and "epi" in per:
        v_endo, v_epi = per["endo"]["volume_ml"], per["epi"]["volume_ml"]
        m.update({"v_endo_ml": v_endo, "v_epi_ml": v_epi,
                  "myocardial_volume_ml": v_epi - v_endo,
                  "lv_mass_g": density_g_per_ml * (v_epi - v_endo),
                  "density_g_per_ml": density_g_per_ml})
        if "volume_discs_ml" in per["endo"] and "volume_discs_ml" in per["epi"]:
            d_endo, d_epi = per["endo"]["volume_discs_ml"], per["epi"]["volume_discs_ml"]
            m["lv_mass_discs_g"] = density_g_per_ml * (d_epi - d_endo)
    if main == "endo" and m["cardiac_phase"] in ("ED", "ES"):
        m[f"{m['cardiac_phase'].lower()}v_ml"] = m["volume_ml"]
    m.update(body_indices(m.get("lv_mass_g"), height_cm, weight_kg))
    m["surfaces"] = {k: dict(v) for k, v in per.items()}
    return m


def body_indices(mass_g: float | None, height_cm: float | None, weight_kg: float | None,
                 volumes_ml: Mapping[str, float] | None = None) -> dict[str, float]:
    """BSA, the LV mass index and volumes indexed by BSA (``edvi_ml_m2``...) when known.

    Parameters
    ----------
    mass_g : float, optional
        LV mass.
    height_cm, weight_kg : float, optional
        The patient's size; BSA by Mosteller (and DuBois, reported beside it).
    volumes_ml : mapping, optional
        ``{"edv": ..., "esv": ..., "sv": ...}``: each gives ``<name>i_ml_m2``.
    """
    out: dict[str, float] = {}
    if height_cm is None or weight_kg is None:
        if mass_g is not None and weight_kg is not None:
            out["lv_mass_index_g_per_kg"] = mass_index(mass_g, weight_kg=weight_kg)["g_per_kg"]
        return out
    bsa = body_surface_area_m2(height_cm, weight_kg, "mosteller")
    out["bsa_mosteller_m2"] = bsa
    out["bsa_dubois_m2"] = body_surface_area_m2(height_cm, weight_kg, "dubois")
    if mass_g is not None:
        idx = mass_index(mass_g, weight_kg=weight_kg, bsa_m2=bsa)
        out["lv_mass_index_g_per_m2"] = idx["g_per_m2"]
        out["lv_mass_index_g_per_kg"] = idx["g_per_kg"]
    for name, v in (volumes_ml or {}).items():
        out[f"{name}i_ml_m2"] = float(v) / bsa
    return out


def voxel_volumes_ml(labels: Any) -> dict[str, float]:
    """Voxel-count volumes of a label map's LV structures (the reference of label inputs).

    ``endo`` (cavity voxels), ``epi`` (cavity + myocardium) and ``outer`` (a single
    structure), each the count times the voxel volume, ml.
    """
    names = labels.labels or {}
    data = np.asarray(labels.data)
    voxel_ml = float(abs(np.linalg.det(labels.affine[:3, :3]))) / 1000.0
    out: dict[str, float] = {}
    if "endo" in names:
        out["endo"] = float(np.count_nonzero(data == names["endo"])) * voxel_ml
        if "myo" in names:
            out["epi"] = out["endo"] + float(np.count_nonzero(data == names["myo"])) * voxel_ml
    if "outer" in names:
        out["outer"] = float(np.count_nonzero(data == names["outer"])) * voxel_ml
    return out


# -- what to doubt -----------------------------------------------------------------------
def _wall_warnings(models: Mapping[str, ModelBase], stacks: Mapping[str, Any]) -> list[str]:
    endo, epi = models["endo"], models["epi"]
    stack = stacks.get("endo")
    layout = slice_layout(stack) if stack is not None else None
    frame = stack.frame if isinstance(stack, ContourStack) else endo.frame
    if layout is not None:
        heights = layout["heights_mm"]
    else:
        z = frame.to_local(endo.evaluate_grid(np.linspace(0, 1, 16, endpoint=False),
                                              np.linspace(0.15, 0.95, 9)))[..., 2]
        heights = np.linspace(z.min(), z.max(), 9)
    try:
        t = radial_wall_thickness(endo, epi, frame, heights)
    except HeartsplineError as exc:
        return [f"the wall thickness could not be checked ({exc})"]
    share = thin_wall_fraction(t)
    out = []
    if share["crossed_fraction"] > 0.01:
        out.append(f"the epicardium lies inside the endocardium over "
                   f"{100 * share['crossed_fraction']:.0f} % of the wall: the two borders "
                   "cross; check the contours or labels of both surfaces")
    if share["thin_fraction"] > _THIN_SHARE:
        out.append(f"the wall is thinner than {WALL_MIN_MM:g} mm over "
                   f"{100 * share['thin_fraction']:.0f} % of it (median "
                   f"{share['median_mm']:.1f} mm): the myocardium, and the LV mass, are not "
                   "plausible; check the epicardial contours or labels")
    return out


def plausibility(metrics: Mapping[str, Any], models: Mapping[str, ModelBase],
                 stacks: Mapping[str, Any]) -> list[str]:
    """Warnings for numbers that may be wrong: implausible values, crossed borders, drops.

    Checks the LV mass (30-400 g), EDV (20-600 ml), EF (5-90 %), the wall (the
    epicardium inside the endocardium, or thinner than 2 mm over more than 10 % of it),
    endo and epi contours that are identical, slices left out of a stack, a slab volume
    more than 5 % from the disc figure of the same contours, short-axis contours
    that end more than a slice spacing below the mitral valve (guide points), and
    cavity slices more than :data:`COARSE_SPACING_MM` apart (with the volume's
    uncertainty from its two ends).
    """
    out: list[str] = []
    for key, (lo, hi) in PLAUSIBLE.items():
        v = metrics.get(key)
        if isinstance(v, int | float) and not lo <= v <= hi:
            out.append(f"{key} = {v:.1f} is outside the plausible range {lo:g}-{hi:g}; check "
                       "the input (labels, contours, spacing) before using it")
    if "endo" in stacks and "epi" in stacks:
        a, b = stacks["endo"], stacks["epi"]
        pa = a.points if isinstance(a, ContourStack) else np.asarray(a)
        pb = b.points if isinstance(b, ContourStack) else np.asarray(b)
        if pa.shape == pb.shape and np.allclose(pa, pb, atol=1e-6):
            out.append("the endocardial and epicardial contours are identical: the "
                       "myocardium is empty; check that the epicardium was given")
        elif "endo" in models and "epi" in models:
            out += _wall_warnings(models, stacks)
    for name, st in stacks.items():
        dropped = st.meta.get("dropped_slices") if isinstance(st, ContourStack) else None
        if dropped:
            listing = "; ".join(f"{d.get('height_mm', float('nan')):.1f} mm ({d.get('reason')})"
                                if isinstance(d, Mapping) else str(d) for d in dropped)
            out.append(f"{len(dropped)} slice(s) of the {name} surface were left out: {listing}")
        out += _coverage_warnings(name, st, metrics.get("surfaces", {}).get(name, {}))
    cavity = stacks.get("endo")
    if cavity is not None:
        out += _spacing_warnings("endo", cavity) + roundness_warnings("endo", cavity)
    unitless = metrics.get("input", {}).get("kind") in ("points", "contours")
    for name, m in metrics.get("surfaces", {}).items():
        out += unit_warnings(name, m.get("volume_ml"), unitless)
    return out


def unit_warnings(name: str, volume_ml: float | None, unitless: bool = True) -> list[str]:
    """A warning when a surface's volume is no heart's at all (outside :data:`SURFACE_ML`).

    Meshes, point clouds and contour files carry no unit; heartspline reads mm. For them
    the warning names the unit that would bring the volume inside (cm, m or
    micrometres), where one does; an image's affine is in mm already.

    Parameters
    ----------
    name : str
        The surface (``endo``, ``outer``...).
    volume_ml : float or None
        Its volume as read, ml.
    unitless : bool
        The input carries no unit (a mesh, points, a contour file).

    Returns
    -------
    list of str
        Empty, or one warning.
    """
    lo, hi = SURFACE_ML
    if volume_ml is None or not np.isfinite(volume_ml) or lo <= volume_ml <= hi:
        return []
    guess = next((f"; read in {unit} it would hold {volume_ml * k ** 3:.4g} ml: scale the "
                  f"coordinates by {k:g}" for unit, k in _UNITS
                  if unitless and lo <= volume_ml * k ** 3 <= hi), "")
    return [f"the {name} surface holds {volume_ml:.4g} ml, outside the {lo:g}-{hi:g} ml of "
            f"any cardiac structure: heartspline reads coordinates in mm{guess}"]


def _spacing_warnings(name: str, stack: Any) -> list[str]:
    """Slices more than :data:`COARSE_SPACING_MM` apart: how uncertain the volume's ends are.

    By slabs (and by discs) the volume ends half a spacing beyond the end slices; the
    true apex and base can lie anywhere within that half spacing, so the volume is
    uncertain by half a spacing times the two end sections' areas.
    """
    layout = slice_layout(stack)
    if layout is None or layout["spacing_mm"] is None:
        return []
    step = float(layout["spacing_mm"])
    if step <= COARSE_SPACING_MM:
        return []
    heights, areas = layout["heights_mm"], layout["areas_mm2"]
    ends_ml = 0.5 * step * float(areas[np.argmin(heights)] + areas[np.argmax(heights)]) / 1e3
    total_ml = float(areas.sum()) * step / 1e3
    return [f"the {name} slices are {step:.1f} mm apart, coarser than the 10 mm of a "
            "standard short-axis cine (SCMR: 6-8 mm slices with 2-4 mm gaps): the base and "
            "the apex can lie anywhere within half a spacing beyond the end slices, so the "
            f"volume is uncertain by about +-{ends_ml:.0f} ml ({100 * ends_ml / total_ml:.0f} % "
            "of it, half a spacing of each end section); acquire the stack at 10 mm or "
            "finer for volumes to the usual accuracy"]


def extent_consistency(ed: Any, es: Any) -> list[str]:
    """A warning when the ES cavity has slices beyond the ED cavity's end slices.

    The cavity is largest at end-diastole and the base descends towards the apex in
    systole, so every slice holding the cavity at ES holds it at ED; an ES slice beyond
    the ED stack (by more than half its spacing, along the ED stack's axis) means the ED
    input misses one, an unlabelled basal slice say, and EDV and EF come out too small.
    The reverse is normal (the experts leave out the basal slice that has become atrium
    at ES).

    Parameters
    ----------
    ed, es : ContourStack or ndarray
        The two cavities' data; only stacks of several native image slices (contours,
        label-map slices, guide points) are checked, not ray planes resampled along an
        axis of their own.

    Returns
    -------
    list of str
        Empty, or one warning naming the ES slices beyond the ED ones.
    """
    lay = slice_layout(ed)
    if (lay is None or slice_layout(es) is None
            or not (getattr(ed, "native_slices", False) and getattr(es, "native_slices", False))):
        return []
    # both stacks' slice heights along the ED stack's axis, from the world origin
    es_lay = slice_layout(ContourStack(es.points, es.slice_index, ed.frame, label=es.label))
    if es_lay is None:
        return []
    offset = float(np.asarray(ed.frame.origin, float) @ np.asarray(ed.frame.axis, float))
    es_h = es_lay["heights_mm"] + offset
    ed_h = lay["heights_mm"] + offset
    lo, hi = float(ed_h.min()), float(ed_h.max())
    margin = 0.5 * float(lay["spacing_mm"])
    beyond = np.sort(es_h[(es_h < lo - margin) | (es_h > hi + margin)])
    if not len(beyond):
        return []
    return [f"the ES cavity holds {len(beyond)} slice(s) beyond the ED cavity's end slices "
            f"(at {', '.join(f'{h:.1f}' for h in beyond)} mm along the long axis; ED spans "
            f"{lo:.1f} to {hi:.1f} mm): the cavity is largest at ED, so the ED input "
            "probably misses a slice (an unlabelled basal slice), and EDV and EF are too "
            "small; check that both inputs label the cavity on the same slices"]


def mass_consistency(ed_g: float | None, es_g: float | None) -> list[str]:
    """A warning when the LV masses at ED and ES differ by more than :data:`MASS_AGREEMENT`.

    Parameters
    ----------
    ed_g, es_g : float or None
        LV mass at end-diastole and at end-systole, g (None: not measured, no check).

    Returns
    -------
    list of str
        Empty, or one warning naming both masses and what they suggest.
    """
    if ed_g is None or es_g is None or not ed_g > 0:
        return []
    change = es_g / ed_g - 1.0
    if abs(change) <= MASS_AGREEMENT:
        return []
    likely = ("the ES endocardium lies inside the trabeculae and papillary muscles (ESV too "
              "small, EF too high) or the ES epicardium outside the wall (ESV and EF "
              "unaffected)" if change > 0 else
              "the ES endocardium or epicardium cuts into the wall (ESV too large, EF too low)")
    return [f"the LV mass is {es_g:.1f} g at ES against {ed_g:.1f} g at ED "
            f"({100 * change:+.0f} %; heart muscle is nearly incompressible, so they should "
            f"agree within {100 * MASS_AGREEMENT:.0f} %): probably {likely}; check the ES "
            "contours (es/ figures) before using ESV and EF"]


def roundness(points: FloatArray) -> float:
    """Smallest over middle principal spread of a point set (1: round or elongated, 0: flat).

    Parameters
    ----------
    points : ndarray, shape (N, 3)
        Surface points, mm (the unit cancels).

    Returns
    -------
    float
        The ratio of the two smaller square roots of the eigenvalues of the points'
        covariance; 1.0 for fewer than 4 points.
    """
    p = np.asarray(points, dtype=float)
    if len(p) < 4:
        return 1.0
    c = p - p.mean(axis=0)
    spread = np.sqrt(np.maximum(np.linalg.eigvalsh(c.T @ c / len(p)), 0.0))
    return float(spread[0] / spread[1]) if spread[1] > 0 else 1.0


def roundness_warnings(name: str, stack: Any) -> list[str]:
    """A flat cavity (:func:`roundness` below :data:`MIN_LV_ROUNDNESS`): a lost spacing.

    Parameters
    ----------
    name : str
        The surface, for the message.
    stack : ContourStack or ndarray
        Its contours or points.

    Returns
    -------
    list of str
        Empty, or one warning.
    """
    points = stack.points if isinstance(stack, ContourStack) else np.asarray(stack)
    ratio = roundness(points)
    if ratio >= MIN_LV_ROUNDNESS:
        return []
    return [f"the {name} surface is flat (its points spread {ratio:.2f} times as far across "
            "its thinnest direction as across the next; a left ventricle is round in section, "
            "0.83-0.99 on real cases): the slice spacing or pixel size of the input is "
            "probably wrong (a header that lost it: NIfTI pixdim, DICOM PixelSpacing or "
            "ImagePositionPatient), or the contours cover a part of the ventricle; every "
            "volume scales with the spacing"]


def off_axis_warnings(name: str, stack: Any) -> list[str]:
    """Slices whose centres drift off the stack's axis until it leaves a contour.

    A stack planned off the ventricle's long axis puts the axis along the slice normal
    outside its small apical contours, where no closed model about that axis can wind.

    Parameters
    ----------
    name : str
        The surface, for the message.
    stack : ContourStack or ndarray
        Its contours (anything else gives no warning).

    Returns
    -------
    list of str
        Empty, or one warning.
    """
    if not isinstance(stack, ContourStack) or stack.n_slices < 3:
        return []
    centres = np.array([stack.frame.to_local(stack.slice_points(j)).mean(axis=0)
                        for j in range(stack.n_slices)])
    line = principal_axis(centres)[1]
    tilt = float(np.degrees(np.arccos(min(1.0, abs(float(line[2]))))))
    off = np.hypot(*(centres[:, :2] - centres[:, :2].mean(axis=0)).T)
    if tilt < OFF_AXIS_DEG:
        return []
    return [f"the {name} slices' centres drift {2 * off.max():.0f} mm across the stack, on a "
            f"line {tilt:.0f} degrees off its axis (the slice normal): the stack was planned "
            "off the ventricle's long axis, and the apical contours lie off the axis that the "
            "closed model winds around; re-plan the short-axis stack, or give contours whose "
            "stack is upright"]


def _coverage_warnings(name: str, stack: Any, surface: Mapping[str, Any]) -> list[str]:
    """A model that disagrees with its own contours' discs; contours that stop short."""
    out = []
    slabs, discs = surface.get("volume_slabs_ml"), surface.get("volume_discs_ml")
    if slabs and discs and abs(slabs / discs - 1) > DISC_AGREEMENT:
        out.append(f"the {name} model's slab volume ({slabs:.1f} ml) and disc summation of "
                   f"its own contours ({discs:.1f} ml) differ by {100 * (slabs / discs - 1):+.0f}"
                   " %: the contours may be open, partial or unordered; check them")
    if isinstance(stack, ContourStack) and "mitral_valve_height_mm" in stack.meta:
        gap = float(stack.meta["mitral_valve_height_mm"]) - float(stack.slice_heights().max())
        spacing = stack.slice_spacing() or 0.0
        if gap > spacing:
            out.append(f"the {name} short-axis contours end {gap:.0f} mm below the mitral "
                       "valve (more than a slice spacing): the volumes leave out the LV "
                       "between them; contours up to the valve plane are needed for "
                       "volumes to the base")
    return out
