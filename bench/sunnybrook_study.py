"""Real expert data: the B-spline model on Sunnybrook SC-HF-I-1 (MICCAI 2009 LV challenge).

Not a test (the tests in ``tests/test_sunnybrook_*.py`` import these functions and
assert the numbers). Two studies:

1. *Contours* (issue 4, item 6): cylindrical and Cartesian models fitted to the expert
   contours at ED (endo, epi) and ES (endo); EDV, ESV, EF and LV mass beside disc
   summation of the same contours, and the difference decomposed into its causes:
   the apical cap below the lowest contour against the disc's half slab there, the base
   (the model ends in the basal contour plane, the disc adds half a slab above it), the
   fit at the contour planes (model section area against the polygon area) and the
   spline's shape between the 10 mm slices (against the trapezoid rule).
2. *Images* (item 7): the LV blood pool extracted from the MRI itself at ED and ES,
   the model fitted, and on every slice with an expert contour the model's section and
   the extracted points scored against the expert polygon as the challenge did
   (APD, Dice), for the default (CT) pipeline and the cine MRI recipe of
   :mod:`heartspline.imaging.cine`.

Usage::

    .venv/bin/python bench/sunnybrook_study.py [--data ../shared/data] \
        [--out docs/accuracy_sunnybrook.md]
"""

from __future__ import annotations

import argparse
import itertools
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import heartspline as hs
from heartspline.analysis import clinical, model_volume_ml
from heartspline.analysis.baselines import disc_summation_volume, polygon_area_mm2
from heartspline.analysis.segmentation_metrics import (
    average_perpendicular_distance_mm,
    dice,
    model_section,
    polygon_mask,
)
from heartspline.errors import HeartsplineError
from heartspline.geometry import AxisFrame, ContourStack
from heartspline.imaging.cine import extract_cine_endo
from heartspline.io.contours import SunnybrookCase, read_sunnybrook
from heartspline.models import ModelBase

CASE = "sunnybrook-SC-HF-I-1"
ED, ES = 18, 7
STEP_MM = 10.0
REFERENCE = {"edv_ml": 191.3, "esv_ml": 141.3, "ef_pct": 26.2, "myo_ml": 111.2,
             "mass_g": 116.7}
MODELS = ("cylindrical", "cartesian")
FIT_SMOOTHING = 1e-6     # the library default for scattered data, also for gridded stacks


# -- item 6: models on the expert contours -------------------------------------------------
@dataclass(frozen=True)
class Decomposition:
    """Model volume minus disc volume of one contour set, split into causes (ml).

    ``model_ml - disc_ml = apex + base + fit + between + closure``, where ``closure``
    is the quadrature residual (model volume by the divergence theorem against the
    integral of its section areas).
    """

    disc_ml: float
    model_ml: float
    apex_ml: float           # model cap below the lowest contour - the disc's half slab there
    base_ml: float           # model above the basal contour plane - the disc's half slab
    fit_ml: float            # trapezoid of model section areas - trapezoid of polygon areas
    between_ml: float        # model between the end planes - trapezoid of its section areas
    closure_ml: float
    cap_ml: float            # the model's apical cap (below the lowest contour)
    cap_depth_mm: float      # apex pole below the lowest contour plane
    above_ml: float          # the model above the basal contour plane
    half_slab_apex_ml: float
    half_slab_base_ml: float
    section_areas_mm2: list[float] = field(default_factory=list)
    polygon_areas_mm2: list[float] = field(default_factory=list)


def _gauss(a: float, b: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (b - a) * x + 0.5 * (a + b), 0.5 * (b - a) * w


def _trapezoid_ml(areas_mm2: np.ndarray, heights_mm: np.ndarray) -> float:
    return float(np.trapezoid(areas_mm2, heights_mm)) / 1e3


def section_area_mm2(model: ModelBase, frame: AxisFrame, height_mm: float) -> float:
    """Area of the model's section by the plane ``height_mm`` above ``frame.origin``, mm^2."""
    return polygon_area_mm2(model_section(model, frame.origin + height_mm * frame.axis,
                                          frame.axis, n=240, n_search=120))


def section_integral_ml(model: ModelBase, frame: AxisFrame, lo_mm: float, hi_mm: float,
                        n_gauss: int = 6) -> float:
    """Model volume between two planes perpendicular to ``frame.axis``, ml (Gauss-Legendre)."""
    if hi_mm <= lo_mm:
        return 0.0
    z, w = _gauss(lo_mm, hi_mm, n_gauss)
    return float(w @ np.array([section_area_mm2(model, frame, float(x)) for x in z])) / 1e3


def top_height_mm(model: ModelBase, frame: AxisFrame) -> float:
    """Height of the model's base ring above ``frame.origin`` (its lowest point), mm."""
    ring = (model.evaluate(np.arange(360) / 360, np.ones(360)) - frame.origin) @ frame.axis
    return float(ring.min()) - 1e-3      # the base ring is planar to ~1e-3 mm


def decompose(model: ModelBase, stack: ContourStack, step_mm: float = STEP_MM,
              n_gauss: int = 6) -> Decomposition:
    """Split model volume minus disc summation into its causes (see :class:`Decomposition`)."""
    f = stack.frame
    polys = [stack.points[stack.slice_index == j] for j in np.unique(stack.slice_index)]
    h = np.array([float((p.mean(axis=0) - f.origin) @ f.axis) for p in polys])
    a_exp = np.array([polygon_area_mm2(p) for p in polys])
    z_apex = float((model.evaluate([0.0], [0.0])[0] - f.origin) @ f.axis)
    z_top = top_height_mm(model, f)
    # the basal section is taken just below the ring when the ring lies in its plane
    a_mod = np.array([section_area_mm2(model, f, min(float(x), z_top)) for x in h])
    cap = section_integral_ml(model, f, z_apex, float(h[0]), n_gauss)
    mid = sum(section_integral_ml(model, f, float(a), float(b), n_gauss)
              for a, b in itertools.pairwise(h))
    above = section_integral_ml(model, f, float(h[-1]), z_top, n_gauss)
    disc = disc_summation_volume(a_exp, step_mm)
    v_model = model_volume_ml(model)
    half_apex, half_base = 0.5 * step_mm * a_exp[0] / 1e3, 0.5 * step_mm * a_exp[-1] / 1e3
    # discs = trapezoid of the polygon areas + the two end half slabs (equal steps)
    return Decomposition(
        disc_ml=disc, model_ml=v_model, apex_ml=cap - half_apex, base_ml=above - half_base,
        fit_ml=_trapezoid_ml(a_mod, h) - _trapezoid_ml(a_exp, h),
        between_ml=mid - _trapezoid_ml(a_mod, h),
        closure_ml=v_model - (cap + mid + above), cap_ml=cap, cap_depth_mm=h[0] - z_apex,
        above_ml=above, half_slab_apex_ml=half_apex, half_slab_base_ml=half_base,
        section_areas_mm2=a_mod.tolist(), polygon_areas_mm2=a_exp.tolist())


def contour_study(case: SunnybrookCase, models: tuple[str, ...] = MODELS,
                  decompose_surfaces: tuple[str, ...] = ("ed_endo", "es_endo", "ed_epi"),
                  ) -> dict[str, Any]:
    """Models fitted to the expert contours: volumes, EF, mass and decompositions."""
    out: dict[str, Any] = {"disc": {}, "models": {}}
    stacks = {"ed_endo": case.stack(ED, "endo"), "es_endo": case.stack(ES, "endo"),
              "ed_epi": case.stack(ED, "epi")}
    for name, st in stacks.items():
        out["disc"][name] = disc_summation_volume(
            [polygon_area_mm2(st.points[st.slice_index == j]) for j in
             np.unique(st.slice_index)], STEP_MM)
    d = out["disc"]
    out["disc"]["ef_pct"] = clinical.ejection_fraction(d["ed_endo"], d["es_endo"])
    out["disc"]["mass_g"] = clinical.lv_mass_g(d["ed_epi"], d["ed_endo"])
    for kind in models:
        res: dict[str, Any] = {"decomposition": {}}
        for name, st in stacks.items():
            m = hs.fit(st, model=kind)
            res[name] = model_volume_ml(m)
            if name in decompose_surfaces:
                res["decomposition"][name] = decompose(m, st)
            res.setdefault("rms_mm", {})[name] = float(
                np.sqrt(np.mean(hs.distance(m, st.points) ** 2)))
        res["ef_pct"] = clinical.ejection_fraction(res["ed_endo"], res["es_endo"])
        res["mass_g"] = clinical.lv_mass_g(res["ed_epi"], res["ed_endo"])
        out["models"][kind] = res
    return out


# -- item 7: the image pipeline on the MRI -------------------------------------------------
def seed_point(case: SunnybrookCase, phase: int) -> np.ndarray:
    """Centre of the middle expert endocardial contour of ``phase`` (world mm)."""
    entries = case.contours[(phase, "endo")]
    return np.asarray(entries[len(entries) // 2][1].mean(axis=0))


def _default(volume: Any, seed: np.ndarray) -> ContourStack:
    return hs.extract(volume, target="endo", seed=seed, axis="z", n_angles=72)


VARIANTS: dict[str, Callable[[Any, np.ndarray], ContourStack]] = {
    "default (CT thresholds, axis='z')": _default,
    "cine: seed ROI + Otsu-2": lambda vol, seed: extract_cine_endo(vol, seed, convex=False),
    "cine: seed ROI + Otsu-2 + convex slices": lambda vol, seed: extract_cine_endo(vol, seed),
}
MAIN_VARIANT = "cine: seed ROI + Otsu-2 + convex slices"


def slice_scores(case: SunnybrookCase, phase: int, stack: ContourStack, model: ModelBase
                 ) -> list[dict[str, Any]]:
    """APD and Dice of the model section and of the extracted points on each expert slice."""
    vol = case.volume
    shape = vol.shape[1:]
    f = stack.frame
    heights = np.asarray([float((stack.points[stack.slice_index == j].mean(axis=0)
                                 - f.origin) @ f.axis) for j in np.unique(stack.slice_index)])
    rows = []
    for z, poly in case.contours[(phase, "endo")]:
        expert_px = vol.world_to_index(poly)[:, 1:]
        m_exp = polygon_mask(expert_px, shape)
        row: dict[str, Any] = {"slice": z, "expert_area_mm2": polygon_area_mm2(poly)}
        try:
            sec = model_section(model, poly.mean(axis=0), vol.slice_normal)
            row["model_apd_mm"] = average_perpendicular_distance_mm(sec, poly)
            row["model_apd_sym_mm"] = average_perpendicular_distance_mm(sec, poly,
                                                                        symmetric=True)
            row["model_dice"] = dice(polygon_mask(vol.world_to_index(sec)[:, 1:], shape), m_exp)
            row["model_area_mm2"] = polygon_area_mm2(sec)
        except HeartsplineError as exc:
            row["model_error"] = str(exc)
        hp = float((poly.mean(axis=0) - f.origin) @ f.axis)
        k = int(np.argmin(np.abs(heights - hp))) if len(heights) else -1
        if k >= 0 and abs(heights[k] - hp) < 1.0:
            pts = stack.points[stack.slice_index == np.unique(stack.slice_index)[k]]
            row["points_apd_mm"] = average_perpendicular_distance_mm(pts, poly)
            row["points_dice"] = dice(polygon_mask(vol.world_to_index(pts)[:, 1:], shape),
                                      m_exp)
        rows.append(row)
    return rows


def volume_to_disc_base_ml(case: SunnybrookCase, phase: int, stack: ContourStack,
                           model: ModelBase, step_mm: float = STEP_MM) -> float:
    """Model volume below the discs' basal edge (half a slab above the basal expert contour).

    The image model's base is where the image shows it, often a slice above the expert's
    basal contour (the LV outflow tract and the atrium are bright too); cutting it where
    the discs end compares like with like.
    """
    f = stack.frame
    h = max(float((p.mean(axis=0) - f.origin) @ f.axis)
            for _, p in case.contours[(phase, "endo")])
    return model_volume_ml(model) - section_integral_ml(model, f, h + 0.5 * step_mm,
                                                       top_height_mm(model, f))


def image_study(case: SunnybrookCase, variants: dict[str, Callable[[Any, np.ndarray],
                                                                     ContourStack]] | None = None,
                phases: tuple[int, ...] = (ED, ES)) -> dict[str, Any]:
    """Extract, fit and score every variant at each phase; volumes and EF from the models."""
    out: dict[str, Any] = {}
    for name, run in (variants or VARIANTS).items():
        res: dict[str, Any] = {}
        for ph in phases:
            t0 = time.perf_counter()
            try:
                st = run(case.volume.phase(ph), seed_point(case, ph))
                m = hs.fit(st, model="cylindrical", smoothing=FIT_SMOOTHING)
            except HeartsplineError as exc:
                res[ph] = {"error": str(exc)}
                continue
            res[ph] = {"volume_ml": model_volume_ml(m),
                       "volume_to_disc_base_ml": volume_to_disc_base_ml(case, ph, st, m),
                       "slices": slice_scores(case, ph, st, m),
                       "threshold": st.meta.get("threshold"), "seconds": time.perf_counter() - t0}
        if all("volume_ml" in res.get(p, {}) for p in (ED, ES)):
            res["ef_pct"] = clinical.ejection_fraction(res[ED]["volume_ml"], res[ES]["volume_ml"])
            res["ef_to_disc_base_pct"] = clinical.ejection_fraction(
                res[ED]["volume_to_disc_base_ml"], res[ES]["volume_to_disc_base_ml"])
        out[name] = res
    return out


def summary(slices: list[dict[str, Any]], which: str = "model", mid_only: bool = False
            ) -> tuple[float, float]:
    """Mean APD (mm) and Dice over slices (``mid_only``: without the first and last)."""
    rows = slices[1:-1] if mid_only else slices
    apd = [r[f"{which}_apd_mm"] for r in rows if f"{which}_apd_mm" in r]
    dc = [r[f"{which}_dice"] for r in rows if f"{which}_dice" in r]
    return (float(np.mean(apd)) if apd else float("nan"),
            float(np.mean(dc)) if dc else float("nan"))


# -- report -----------------------------------------------------------------------------
def _f(x: Any, nd: int = 1) -> str:
    return "-" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{nd}f}"


def report(contours: dict[str, Any], images: dict[str, Any], seconds: float,
           command: str) -> str:
    """Markdown report of both studies."""
    d = contours["disc"]
    lines = [
        "# Accuracy on real expert data: Sunnybrook SC-HF-I-1",
        "",
        f"Generated by `bench/sunnybrook_study.py`. Command: `{command}` "
        f"({platform.node()}, {os.cpu_count()} CPUs, Python {platform.python_version()}, "
        f"numpy {np.__version__}); total runtime {seconds:.1f} s.",
        "",
        "Data: cine SSFP short-axis MRI, 12 slices x 20 phases, 1.367 mm pixels, 10 mm slice "
        "step; expert endocardial contours at ED (phase 18) and ES (phase 7), epicardial at "
        "ED, 9 slices each (volume slices 2-10). Cite Radau et al., MIDAS Journal 2009 (CC0).",
        "",
        "## 1. Models fitted to the expert contours (item 6)",
        "",
        "Disc summation: sum of polygon areas x 10 mm (the README's reference). Models: "
        "`hs.fit(case.stack(phase, kind), model=...)` with the defaults (degree 3 x 3, 16 x 12 "
        "control points, the apex pole half a slice spacing below the lowest contour and the "
        "base ring in the basal contour plane: the closing rule of every sparse stack, "
        "`docs/conventions.md`); volumes by the divergence theorem (`model_volume_ml`), the "
        "`surface` convention. The `slabs` convention, the default of `heartspline fit/ef` "
        "on these contours, is in `docs/accuracy_real.md`.",
        "",
        "| quantity | discs (README) | discs (here) | cylindrical | cartesian |",
        "|---|---|---|---|---|",
    ]
    mc, mk = contours["models"]["cylindrical"], contours["models"]["cartesian"]
    for label, key, ref in (("EDV ml", "ed_endo", "edv_ml"), ("ESV ml", "es_endo", "esv_ml"),
                            ("epicardial volume ED ml", "ed_epi", None),
                            ("EF %", "ef_pct", "ef_pct"), ("LV mass ED g", "mass_g", "mass_g")):
        lines.append(f"| {label} | {_f(REFERENCE.get(ref or '', None))} | {_f(d[key])} | "
                     f"{_f(mc[key])} | {_f(mk[key])} |")
    lines.append(f"| myocardium ED ml | {_f(REFERENCE['myo_ml'])} | "
                 f"{_f(d['ed_epi'] - d['ed_endo'])} | {_f(mc['ed_epi'] - mc['ed_endo'])} | "
                 f"{_f(mk['ed_epi'] - mk['ed_endo'])} |")
    rms = ", ".join(f"{k} {v:.2f}" for k, v in mc["rms_mm"].items())
    lines += ["", f"Fit RMS point-to-surface distance (cylindrical), mm: {rms}.", "",
              "### Why the model differs from the discs", "",
              "Discs count every contour as a 10 mm prism centred on its plane, so they equal "
              "the trapezoid rule between the first and last contour plus half a slab "
              "(5 mm x end area) beyond each end. The model instead (a) closes the apex with a "
              "rounded cap below the lowest contour, down to its pole half a slice below, (b) "
              "ends in "
              "the basal contour plane (nothing above it), (c) passes near, not through, the "
              "polygons (least squares with smoothing), and (d) is a smooth cubic between the "
              "10 mm slices where the trapezoid rule is linear. Each term below is measured "
              "from the model's own cross-sections (plane sections by `model_section`, "
              "Gauss-Legendre in height): "
              "apex = cap volume - apical half slab; base = model above the basal plane - basal "
              "half slab; fit = trapezoid of model section areas - trapezoid of polygon areas "
              "(both at the contour planes); between = model volume between the end planes - "
              "trapezoid of its section areas. closure = model volume (divergence theorem) - "
              "integral of its section areas (quadrature check).", "",
              "| model | surface | model - discs | apex | base | fit | between | closure | "
              "cap ml (depth mm) | half slabs apex / base ml |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for kind in MODELS:
        for name, dec in contours["models"][kind]["decomposition"].items():
            lines.append(
                f"| {kind} | {name} | {_f(dec.model_ml - dec.disc_ml)} | {_f(dec.apex_ml)} | "
                f"{_f(dec.base_ml)} | {_f(dec.fit_ml)} | {_f(dec.between_ml)} | "
                f"{_f(dec.closure_ml, 2)} | {_f(dec.cap_ml)} ({_f(dec.cap_depth_mm)}) | "
                f"{_f(dec.half_slab_apex_ml)} / {_f(dec.half_slab_base_ml)} |")
    lines += ["", "## 2. The image pipeline on the MRI (item 7)", "",
              "Per phase: extract the LV blood pool from that phase's images with a seed "
              "(the centre of the middle slice's expert contour, as challenge entries were "
              "allowed), fit a cylindrical model (`smoothing=1e-6`), then on each slice with "
              "an expert contour cut the model with the image plane (`model_section`, 180 "
              "points) and score it against the expert polygon: APD = mean distance from each "
              "automatic point to the expert polyline (MICCAI 2009; `sym` = mean of both "
              "directions), Dice of both contours filled on the 256 x 256 image grid "
              "(`skimage.draw.polygon`). `points` = the extracted edge points of that slice "
              "themselves, before the fit. Good challenge methods: ~2 mm, 0.9; experts "
              "differ by < 1 mm. Mid = without the most basal and most apical slice.", "",
              "| variant | phase | model ml | APD mm all / mid | Dice all / mid | points APD "
              "mid | points Dice mid | threshold |",
              "|---|---|---|---|---|---|---|---|"]
    for name, res in images.items():
        for ph, tag in ((ED, "ED"), (ES, "ES")):
            r = res.get(ph, {})
            if "error" in r:
                lines.append(f"| {name} | {tag} | fails: {r['error']} | | | | | |")
                continue
            a_all, d_all = summary(r["slices"])
            a_mid, d_mid = summary(r["slices"], mid_only=True)
            pa, pd = summary(r["slices"], "points", mid_only=True)
            lines.append(f"| {name} | {tag} | {_f(r['volume_ml'])} | {_f(a_all, 2)} / "
                         f"{_f(a_mid, 2)} | {_f(d_all, 3)} / {_f(d_mid, 3)} | {_f(pa, 2)} | "
                         f"{_f(pd, 3)} | {_f(r['threshold'], 0)} |")
    lines += ["", "Volumes: the whole model (its base where the image shows it), and the model "
              "cut where the discs end (5 mm above the basal expert contour).", "",
              "| variant | EDV ml | ESV ml | EF % | EDV / ESV / EF cut at the discs' base |",
              "|---|---|---|---|---|",
              f"| expert discs (README) | {REFERENCE['edv_ml']} | {REFERENCE['esv_ml']} | "
              f"{REFERENCE['ef_pct']} | |"]
    for name, res in images.items():
        ed, es = res.get(ED, {}), res.get(ES, {})
        lines.append(f"| {name} | {_f(ed.get('volume_ml'))} | {_f(es.get('volume_ml'))} | "
                     f"{_f(res.get('ef_pct'))} | {_f(ed.get('volume_to_disc_base_ml'))} / "
                     f"{_f(es.get('volume_to_disc_base_ml'))} / "
                     f"{_f(res.get('ef_to_disc_base_pct'))} |")
    main = images[MAIN_VARIANT]
    for ph, tag in ((ED, "ED"), (ES, "ES")):
        lines += ["", f"### Per slice, {MAIN_VARIANT}, {tag} (slice 2 = base, 10 = apex)", "",
                  "| slice | expert area mm2 | model area mm2 | model APD mm | sym APD mm | "
                  "model Dice | points APD mm | points Dice |", "|---|---|---|---|---|---|---|---|"]
        for r in main[ph]["slices"]:
            lines.append(f"| {r['slice']} | {_f(r['expert_area_mm2'], 0)} | "
                         f"{_f(r.get('model_area_mm2'), 0)} | {_f(r.get('model_apd_mm'), 2)} | "
                         f"{_f(r.get('model_apd_sym_mm'), 2)} | {_f(r.get('model_dice'), 3)} | "
                         f"{_f(r.get('points_apd_mm'), 2)} | {_f(r.get('points_dice'), 3)} |")
    lines += ["", "### Findings", "",
              "- The default (CT) pipeline fails on this MRI: the upper multi-Otsu threshold "
              "(257) splits the coil-shaded blood pool (230-400 within one slice), so the "
              "cavity is about 60 % of the expert's; at ES the seed is not even inside the "
              "coarse ROI mask. `axis='auto'` leaves 2 slices (the mask of 10 mm slices gives "
              "no long axis) and the fit fails, so `axis='z'` is used throughout.",
              "- The fix (`heartspline.imaging.cine.extract_cine_endo`): a 45 mm box around the "
              "seed and the two-class Otsu threshold of that box (blood vs the rest), on the "
              "volume's own slices. `convex_slices` then bridges papillary muscles and "
              "trabeculae, which the experts draw inside the cavity: mid-slice APD 2.98 -> "
              "2.68 mm and Dice 0.873 -> 0.892 at ED (3.62 -> 3.24 mm, 0.825 -> 0.847 at ES).",
              "- Hard slices, as in the challenge: the apical slice 10 is missed by the "
              "extraction (inside its end margin), so the model's apical cap stands in and "
              "overshoots (Dice 0.4-0.5); the basal ES slice 2 takes in the LV outflow tract "
              "the expert cut straight across (APD 5.8 mm); leaks through thin myocardium "
              "into bright neighbours on slices 7-8 cost ~1 mm of APD there. Mid slices are "
              "about 1 mm worse than the best challenge entries (~2 mm).",
              "- Volumes: the image finds the base a slice above the expert's basal contour "
              "(the bright LVOT and atrium), so the whole model is larger than the discs; cut "
              "where the discs end it is 5 % (ED) and 0.5 % (ES) off. EF from the whole "
              "models agrees within 1 point, by partial cancellation; cut at the discs' base "
              "it is 4 points low."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Run both studies and write the Markdown report."""
    here = Path(__file__).resolve().parents[1]
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", type=Path, default=here / ".." / "shared" / "data")
    ap.add_argument("--out", type=Path, default=here / "docs" / "accuracy_sunnybrook.md")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    case = read_sunnybrook(args.data / CASE)
    contours = contour_study(case)
    images = image_study(case)
    seconds = time.perf_counter() - t0
    text = report(contours, images, seconds, "python bench/sunnybrook_study.py")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_name(args.out.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, args.out)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
