"""From the images alone: the active surface against experts (issue 12, item 5).

Not a test (``tests/test_segment_realdata.py`` asserts bounds on the same numbers).

1. *Sunnybrook SC-HF-I-1* (MICCAI 2009 LV challenge, expert contours): the cine MRI is
   segmented with no contour and no seed (:func:`heartspline.segment.cycle.segment_cine`),
   and on every slice with an expert contour the automatic contour is scored as the
   challenge did: the average perpendicular distance (APD, automatic to expert, mm) and
   the Dice overlap of the filled contours, for the endocardium at the experts' ED and ES
   and the epicardium at ED; the share of "good" contours (APD < 5 mm); then
   ``heartspline ef`` on the image folder gives EDV, ESV, EF and mass beside the expert
   disc figures; and the run time per phase.
2. *biv-me patient 1* (automatic guide points, no expert contours): the distance of each
   guide point of the LV endocardium and epicardium to the segmented contour of its
   slice, at ED and ES; and the volumes beside biv-me's own meshes.
3. *Acquired otherwise*: both cines changed as studies the team has not seen differ (the
   atrial slice above the base not acquired, the apical slice missing, two slices missing
   at either end, half or a third of the frames, added noise, Rician noise, coil shading,
   pixels twice or half as large, a softer image, the FOV cropped or widened, slices moved
   in plane between breath-holds, the slice order reversed, the image rotated or mirrored
   on its grid, the series starting mid-cycle, the grey levels scaled or given another
   contrast curve): the disc EDV, ESV and EF beside the original's.
4. *CT phantoms* (exact truth): the model volume from the paper's threshold pipeline
   against the active surface started from it (:func:`heartspline.segment.refine.refine_stack`),
   on the artificial heart (levels 1-3), the LV at ED and ES and the oblique LV, with
   noise 0, 15 and 30 HU.
5. *Kinds of heart* (exact truth): cine phantoms of a normal, hypertrophic, dilated,
   hyperdynamic, small and noisy LV (``HEART_KINDS``), disc EDV, ESV and EF.

Usage::

    .venv/bin/python bench/segmentation_study.py [--data ../shared/data] \
        [--out docs/accuracy_segmentation.md]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from heartspline._atomic import atomic_open
from heartspline.analysis.baselines import polygon_area_mm2
from heartspline.analysis.segmentation_metrics import (
    average_perpendicular_distance_mm,
    dice,
    point_to_polyline_mm,
    polygon_mask,
)
from heartspline.io.contours import SunnybrookCase, read_guidepoints, read_sunnybrook
from heartspline.segment.cycle import ActiveSegmentation, segment_cine

SUNNYBROOK = "sunnybrook-SC-HF-I-1"
BIVME = "bivme-patient1"
ED, ES = 18, 7                      # the experts' phases (0-based)
REFERENCE = {"edv_ml": 191.3, "esv_ml": 141.3, "ef_pct": 26.2, "mass_g": 116.7}
BIVME_REFERENCE = {"edv_ml": 179.0, "esv_ml": 72.0, "ef_pct": 59.8, "ed": 24, "es": 9}
GOOD_APD_MM = 5.0


def score_slices(case: SunnybrookCase, seg: ActiveSegmentation, phase: int, kind: str
                 ) -> list[dict[str, Any]]:
    """APD and Dice of the automatic contour on each slice with an expert contour."""
    vol = case.volume
    shape = vol.shape[1:]
    auto = dict(seg.contours.get((phase, kind), []))
    rows = []
    for z, expert in case.contours[(phase, kind)]:
        row: dict[str, Any] = {"slice": int(z), "expert_area_mm2": polygon_area_mm2(expert)}
        if z not in auto:
            row.update({"apd_mm": float("nan"), "dice": 0.0, "missing": True})
        else:
            a = auto[z]
            row.update({
                "apd_mm": average_perpendicular_distance_mm(a, expert),
                "dice": dice(polygon_mask(vol.world_to_index(a)[:, 1:], shape),
                             polygon_mask(vol.world_to_index(expert)[:, 1:], shape)),
                "area_ratio": polygon_area_mm2(a) / polygon_area_mm2(expert)})
        rows.append(row)
    return rows


def grey_levels(case: SunnybrookCase, seg: ActiveSegmentation, phase: int
                ) -> list[dict[str, Any]]:
    """Where the two endocardia lie in the grey levels, per slice with both contours.

    On the image the active surface sees (each slice smoothed by
    :data:`~heartspline.segment.cycle.SMOOTHING_MM`), the grey value along a contour as a
    level between the wall (0: the median 4 mm outside the automatic contour) and the blood
    (1: the median half-way from its centroid): the median level along the expert's
    contour and along the automatic one. The active surface places the edge at
    ``ActiveOptions.edge_level``.
    """
    from scipy import ndimage

    from heartspline.segment.cycle import SMOOTHING_MM

    vol = case.volume
    auto = dict(seg.contours.get((phase, "endo"), []))
    sigma = [SMOOTHING_MM / d for d in vol.spacing[1:]]
    out = []
    for z, expert in case.contours[(phase, "endo")]:
        if z not in auto:
            continue
        image = ndimage.gaussian_filter(np.asarray(vol.data[phase, z], dtype=float), sigma)

        def at(points: np.ndarray, image: np.ndarray = image) -> np.ndarray:
            ij = vol.world_to_index(points)
            return ndimage.map_coordinates(image, [ij[:, 1], ij[:, 2]], order=1)

        a = auto[z]
        out_dir = (a - a.mean(axis=0)) / np.linalg.norm(a - a.mean(axis=0), axis=1)[:, None]
        blood = float(np.median(at(a.mean(axis=0) + 0.5 * (a - a.mean(axis=0)))))
        wall = float(np.median(at(a + 4.0 * out_dir)))
        out.append({"slice": int(z),
                    "expert_level": float(np.median((at(expert) - wall) / (blood - wall))),
                    "auto_level": float(np.median((at(a) - wall) / (blood - wall)))})
    return out


def wall_volumes(seg: ActiveSegmentation) -> dict[int, float]:
    """Disc volume between the epicardium and the endocardium of every phase, ml."""
    step = seg.volume.spacing[0]
    out = {}
    for (t, kind), contours in seg.contours.items():
        if kind == "endo" and (t, "epi") in seg.contours:
            endo = sum(polygon_area_mm2(c) for _, c in contours)
            epi = sum(polygon_area_mm2(c) for _, c in seg.contours[(t, "epi")])
            out[int(t)] = float((epi - endo) * step / 1e3)
    return dict(sorted(out.items()))


def summary(rows: list[dict[str, Any]]) -> dict[str, float]:
    """Mean APD and Dice over the slices, and the share of good contours."""
    apd = np.array([r["apd_mm"] for r in rows], dtype=float)
    return {"apd_mm": float(np.nanmean(apd)), "dice": float(np.mean([r["dice"] for r in rows])),
            "good_share": float(np.mean(np.nan_to_num(apd, nan=np.inf) < GOOD_APD_MM)),
            "n_slices": len(rows)}


def sunnybrook_study(root: Path) -> dict[str, Any]:
    """Segment, score per slice, and run ``heartspline ef`` on the image folder."""
    from heartspline.study.ef import run_ef
    from heartspline.study.options import FitOptions

    case = read_sunnybrook(root / SUNNYBROOK)
    t0 = time.perf_counter()
    seg = segment_cine(case.volume)
    seconds = time.perf_counter() - t0
    out: dict[str, Any] = {"segment_seconds": seconds, "report": seg.report, "slices": {}}
    for name, (phase, kind) in {"ED endo": (ED, "endo"), "ES endo": (ES, "endo"),
                                "ED epi": (ED, "epi")}.items():
        rows = score_slices(case, seg, phase, kind)
        out["slices"][name] = {"rows": rows, **summary(rows)}
    out["levels"] = {"ED": grey_levels(case, seg, ED), "ES": grey_levels(case, seg, ES)}
    out["wall_ml"] = wall_volumes(seg)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        m = run_ef(root / SUNNYBROOK / "images", None, Path(tmp) / "ef",
                   FitOptions(figures=False))
        out["ef_seconds"] = time.perf_counter() - t0
    out["ef"] = {k: m.get(k) for k in ("edv_ml", "esv_ml", "ef_percent", "lv_mass_g",
                                       "lv_mass_es_g", "ed_phase", "es_phase", "edv_discs_ml",
                                       "esv_discs_ml", "lv_mass_discs_g", "convention",
                                       "warnings")}
    return out


def disc_ed_es(report: dict[str, Any]) -> tuple[dict[int, float], int, int]:
    """The disc volume (ml) of every phase that passed, and the ED and ES phases they pick."""
    vols = {int(t): p["volume_discs_ml"] for t, p in report["phases"].items() if p["ok"]}
    return vols, max(vols, key=vols.__getitem__), min(vols, key=vols.__getitem__)


def _guide_distances(seg: ActiveSegmentation, gp: Any, phase: int, kind: str,
                     types: tuple[str, ...]) -> np.ndarray:
    """Distance of each guide point to the automatic contour of the nearest slice, mm."""
    contours = seg.contours.get((phase, kind), [])
    if not contours:
        return np.array([])
    normal = seg.volume.slice_normal
    heights = np.array([float(p.mean(axis=0) @ normal) for _, p in contours])
    pts = np.concatenate([gp.of_type(t) for t in types if t in gp.types])
    h = pts @ normal
    nearest = np.argmin(np.abs(heights[None, :] - h[:, None]), axis=1)
    on_slice = np.abs(heights[nearest] - h) < 3.0          # the point lies on that slice
    out = [point_to_polyline_mm(np.vstack([pts[sel], pts[sel][:1]]), contours[j][1])[:-1]
           for j in np.unique(nearest[on_slice])
           if len(sel := np.flatnonzero(on_slice & (nearest == j)))]
    return np.concatenate(out) if out else np.array([])


def bivme_study(root: Path) -> dict[str, Any]:
    """Segment biv-me's cine and measure against its guide points and meshes."""
    from heartspline.io import read

    vol = read(root / BIVME / "dicoms")
    t0 = time.perf_counter()
    seg = segment_cine(vol)
    seconds = time.perf_counter() - t0
    rep = seg.report
    vols, ed, es = disc_ed_es(rep)
    out: dict[str, Any] = {"segment_seconds": seconds, "n_phases": len(rep["phases"]),
                           "failed_phases": rep["failed_phases"], "ed_phase": ed,
                           "es_phase": es, "edv_discs_ml": vols[ed], "esv_discs_ml": vols[es],
                           "ef_discs_pct": 100 * (vols[ed] - vols[es]) / vols[ed],
                           "wall_ml": wall_volumes(seg), "distances": {}}
    for label, phase in (("ED", BIVME_REFERENCE["ed"]), ("ES", BIVME_REFERENCE["es"])):
        gp = read_guidepoints(root / BIVME / "guidepoints" / f"GPFile_{phase:03d}.txt")
        for kind, types in (("endo", ("SAX_LV_ENDOCARDIAL",)),
                            ("epi", ("SAX_LV_EPICARDIAL", "SAX_RV_SEPTUM"))):
            d = _guide_distances(seg, gp, phase, kind, types)
            out["distances"][f"{label} {kind}"] = {
                "n": len(d), "mean_mm": float(d.mean()) if len(d) else float("nan"),
                "median_mm": float(np.median(d)) if len(d) else float("nan"),
                "p95_mm": float(np.percentile(d, 95)) if len(d) else float("nan")}
    return out


def _variants(vol: Any) -> dict[str, Any]:
    """The cine as other scanners and protocols would have acquired it (see the docstring)."""
    from scipy import ndimage

    from heartspline.imaging.volume import Volume

    d = np.asarray(vol.data, dtype=float)
    a, times, meta = vol.affine, vol.trigger_times_ms, dict(vol.meta)
    n_z, ny, nx = d.shape[1:]
    p99 = float(np.percentile(d, 99))
    rng = np.random.default_rng(0)

    def shift(di: float = 0.0, dj: float = 0.0, dk: float = 0.0) -> np.ndarray:
        step = np.eye(4)
        step[:3, 3] = [di, dj, dk]             # (column, row, slice) index offsets
        return np.asarray(a @ step)

    def flip_slices() -> np.ndarray:
        m = np.eye(4)
        m[2, 2], m[2, 3] = -1.0, n_z - 1
        return np.asarray(a @ m)

    def rotated() -> np.ndarray:        # new (column j, row i) is old (column nx-1-i, row j)
        m = np.eye(4)
        m[:2, :2] = [[0.0, -1.0], [1.0, 0.0]]
        m[0, 3] = nx - 1
        return np.asarray(a @ m)

    def mirrored() -> np.ndarray:
        m = np.eye(4)
        m[0, 0], m[0, 3] = -1.0, nx - 1
        return np.asarray(a @ m)

    step = 3.0 / vol.spacing[2]               # 3 mm along the rows, one way then the other
    moved = np.stack([ndimage.shift(d[:, k], (0, 0, step * (-1) ** k), order=1,
                                    mode="nearest") for k in range(n_z)], axis=1)
    padded = np.zeros((*d.shape[:3], nx + 96))
    padded[..., 96:] = d
    top = float(d.max())

    out: dict[str, tuple[np.ndarray, np.ndarray, Any]] = {
        "first slice not acquired": (d[:, 1:], shift(dk=1.0), times),
        "last slice not acquired": (d[:, :-1], a, times),
        "every second frame": (d[::2], a, None),
        "every third frame": (d[::3], a, None),
        "noise 8 % of the bright blood": (d + rng.normal(0, 0.08 * p99, d.shape), a, times),
        "Rician noise 8 %": (np.hypot(d + rng.normal(0, 0.08 * p99, d.shape),
                                      rng.normal(0, 0.08 * p99, d.shape)), a, times),
        "coil shading 0.5-1.5 across": (d * np.linspace(0.5, 1.5, nx), a, times),
        "pixels twice as large": (_binned(d), shift(0.5, 0.5) @ np.diag([2.0, 2.0, 1.0, 1.0]),
                                  times),
        "FOV cropped to 128 x 128": (d[:, :, ny // 2 - 64:ny // 2 + 64, nx // 2 - 64:nx // 2 + 64],
                                     shift(nx // 2 - 64, ny // 2 - 64), times),
        "slice order reversed": (d[:, ::-1], flip_slices(), times),
        "rows and columns swapped (rotated 90 deg)": (np.rot90(d, 1, axes=(2, 3)), rotated(),
                                                      times),
        "columns mirrored": (d[..., ::-1], mirrored(), times),
        "FOV widened by 96 columns of zeros": (padded, shift(-96.0), times),
        "slices moved 3 mm in plane, alternately": (moved, a, times),
        "phases rolled by 10 (ED mid-series)": (np.roll(d, 10, axis=0), a, None),
        "first two slices not acquired": (d[:, 2:], shift(dk=2.0), times),
        "last two slices not acquired": (d[:, :-2], a, times),
        "pixels half as large (cubic interpolation)": (
            ndimage.zoom(d, (1, 1, 2, 2), order=3, grid_mode=True, mode="nearest"),
            shift(-0.25, -0.25) @ np.diag([0.5, 0.5, 1.0, 1.0]), times),
        "blurred by 1.5 mm in plane": (
            ndimage.gaussian_filter(d, (0, 0, 1.5 / vol.spacing[1], 1.5 / vol.spacing[2])),
            a, times),
        "grey levels x 0.01": (0.01 * d, a, times),
        "grey levels to the power 0.8": (top * (d / top) ** 0.8, a, times),
        "grey levels to the power 0.6": (top * (d / top) ** 0.6, a, times)}
    return {k: Volume(v, aff, None, t, meta) for k, (v, aff, t) in out.items()}


def _binned(d: np.ndarray) -> np.ndarray:
    """Pixels twice as large: the mean of every 2 x 2 block (as a coarser scan averages)."""
    ny, nx = (d.shape[-2] // 2) * 2, (d.shape[-1] // 2) * 2
    blocks = d[..., :ny, :nx].reshape(*d.shape[:-2], ny // 2, 2, nx // 2, 2)
    return np.asarray(blocks.mean(axis=(-3, -1)))


def otherwise_study(root: Path) -> list[dict[str, Any]]:
    """Disc EDV, ESV and EF of both cines and of their :func:`_variants`."""
    from heartspline.errors import HeartsplineError
    from heartspline.io import read

    rows = []
    for case, path in (("Sunnybrook", root / SUNNYBROOK / "images"),
                       ("biv-me", root / BIVME / "dicoms")):
        if not path.is_dir():
            continue
        vol = read(path)
        for name, v in {"as acquired": vol, **_variants(vol)}.items():
            row: dict[str, Any] = {"case": case, "variant": name}
            try:
                rep = segment_cine(v).report
            except HeartsplineError as exc:
                row["refused"] = str(exc)
            else:
                vols, ed, es = disc_ed_es(rep)
                row.update(edv_ml=vols[ed], esv_ml=vols[es],
                           ef_pct=100 * (1 - vols[es] / vols[ed]),
                           n_slices=len(rep["phases"][ed]["slices"]),
                           n_failed=len(rep["failed_phases"]), n_phases=len(rep["phases"]))
            rows.append(row)
    return rows


def _otherwise_lines(rows: list[dict[str, Any]]) -> list[str]:
    L = ["## Studies acquired otherwise", "",
         "Each cine changed as studies the team has not seen differ (`_variants` in this "
         "script), segmented with the same defaults; disc volumes (ml) and EF (%), with the "
         "difference from the cine as acquired. A missing end slice removes real volume "
         "where it held ventricle (biv-me's first slice is its apex, Sunnybrook's first two "
         "lie above its base).", "",
         "| case | variant | LV slices | frames (failed) | EDV | ESV | EF | EDV vs as acquired "
         "| EF vs as acquired |", "|---|---|---|---|---|---|---|---|---|"]
    base: dict[str, dict[str, Any]] = {}
    for r in rows:
        if "refused" in r:
            L.append(f"| {r['case']} | {r['variant']} | refused: {r['refused'][:120]} "
                     "| | | | | | |")
            continue
        if r["variant"] == "as acquired":
            base[r["case"]] = r
        b = base.get(r["case"])   # none where the cine as acquired was refused
        versus = ("— | —" if b is None else f"{100 * (r['edv_ml'] / b['edv_ml'] - 1):+.1f} % | "
                  f"{r['ef_pct'] - b['ef_pct']:+.1f}")
        L.append(f"| {r['case']} | {r['variant']} | {r['n_slices']} | {r['n_phases']} "
                 f"({r['n_failed']}) | {r['edv_ml']:.1f} | {r['esv_ml']:.1f} | "
                 f"{r['ef_pct']:.1f} | {versus} |")
    L += ["", "Before the basal-slice rule looked at whether a slice beats with the ventricle "
          "(it looked at how much its section shortens) and before the frame-to-frame limit "
          "followed the frame rate (25 % at any), biv-me without its atrial slice lost its "
          "basal LV slice (EDV 104 ml), with noise kept the atrium (EDV 211 ml, ESV 118 ml) "
          "and at 13 frames was refused (measured 2026-12-16).", "",
          "The two contrast curves are not how an MR magnitude image is stored (its grey "
          "value is linear in the signal); they stand for a blood-to-muscle contrast unlike "
          "these two cines'. Where the edge lies in a wide band of trabeculae of middle grey "
          "(Sunnybrook), the level rule of the active surface moves with such a curve, and "
          "the volumes with it, with no warning; on biv-me's thin band they barely move. "
          "Before the localisation took the base from the patient frame (it took the end "
          "with the larger pools), biv-me without its two apical slices kept its atrium, "
          "small at ED, as the apex: EDV 189.7 ml, EF 32.6 %; before it traced one slice "
          "past the basal end, Sunnybrook with pixels half as large or blurred lost its "
          "basal section: EDV 169.6 and 173.1 ml. "
          "Before the basal-slice rule took the summed area of the slices below as the "
          "ventricle's curve (it took the median of the slices' normalised curves), "
          "Sunnybrook at the power 0.6 had its two apical sections traced out of phase, and "
          "five of its nine LV slices were left out: EDV 48.7 ml, ESV 42.6 ml, EF 12.4 % "
          "(measured 2026-12-17).", ""]
    return L


def _radial_error(surface: Any, points: np.ndarray) -> dict[str, float]:
    """Signed radial offset of contour points from the analytic surface, mm.

    ``rho - r(theta, z)`` in the surface's own frame (negative inside), over the points
    of the data band: the accuracy of the edge points themselves, before any fit closes
    the ends beyond the first and last plane.
    """
    d = surface.signed_radial_distance(points)
    return {"mean_mm": float(np.mean(d)), "rms_mm": float(np.sqrt(np.mean(d ** 2)))}


def _in_band(stack: Any, band: Any) -> np.ndarray:
    """Points of ``stack`` on planes within the height range of ``band``'s planes."""
    h = band.frame.to_local(band.points)[:, 2]
    z = band.frame.to_local(stack.points)[:, 2]
    return np.asarray(stack.points[(z >= h.min() - 1e-6) & (z <= h.max() + 1e-6)])


def phantom_study() -> list[dict[str, Any]]:
    """Volume errors of the paper's pipeline and of the active surface on the CT phantoms."""
    import heartspline as hs
    from heartspline.analysis import model_volume_ml
    from heartspline.phantom import artificial_heart, lv_phantom
    from heartspline.segment.refine import refine_stack

    rows = []
    for noise in (0.0, 15.0, 30.0):
        cases = [(f"heart level {lv}", artificial_heart(lv, noise_hu=noise), "outer")
                 for lv in (1, 2, 3)]
        cases += [(f"LV {p.upper()}", lv_phantom(p, noise_hu=noise), "endo") for p in ("ed", "es")]
        cases += [("LV ED oblique", lv_phantom("ed", oblique=True, noise_hu=noise), "endo")]
        for name, ph, target in cases:
            truth = ph.truth["surfaces"][target]["volume_ml"]
            paper = hs.extract(ph.volume, target, n_angles=48)
            t0 = time.perf_counter()
            active = refine_stack(ph.volume, paper)
            seconds = time.perf_counter() - t0
            surface = ph.surfaces[target]
            rows.append({"case": name, "noise_hu": noise, "truth_ml": truth,
                         "paper_pct": 100 * (model_volume_ml(hs.fit(paper)) / truth - 1),
                         "active_pct": 100 * (model_volume_ml(hs.fit(active)) / truth - 1),
                         "paper_points": _radial_error(surface, paper.points),
                         "active_points": _radial_error(surface, _in_band(active, paper)),
                         "iterations": active.meta["active"]["iterations"],
                         "seconds": seconds})
    return rows


#: Cine phantoms of the kinds of LV a study meets (``phantom.cine.cine_lv_phantom``'s
#: basal blood-pool radius at ED and ES, the wall parameter w, the grid), exact truth.
HEART_KINDS: dict[str, dict[str, float]] = {
    "normal (the default phantom)": {},
    "hypertrophic (thick wall, small cavity)": {"a_ed_mm": 22.0, "a_es_mm": 12.0,
                                                "wall_mm": 28.0},
    "dilated, failing (wall 5-6 mm beside the lung)": {"a_ed_mm": 34.0, "a_es_mm": 31.0,
                                                       "wall_mm": 20.0},
    "dilated, wall 3.4 mm (thinned, as over a scar)": {"a_ed_mm": 36.0, "a_es_mm": 33.0,
                                                       "wall_mm": 16.0},
    "hyperdynamic (ES cavity nearly closed)": {"a_ed_mm": 26.0, "a_es_mm": 9.0,
                                               "wall_mm": 24.0},
    "small (a child's: 1 mm pixels, 6 mm slices)": {"a_ed_mm": 16.0, "a_es_mm": 11.0,
                                                     "wall_mm": 13.0, "pixel_mm": 1.0,
                                                     "slice_step_mm": 6.0},
    "noisy (noise 30 instead of 10)": {"noise": 30.0},
    "infarct (90 degrees akinetic, 4 mm thin, beside the lung)": {"infarct_deg": 90.0,
                                                                 "infarct_wall_mm": 4.0},
    "dilated with an infarct (90 degrees akinetic, 3 mm)": {
        "a_ed_mm": 34.0, "a_es_mm": 29.0, "wall_mm": 20.0, "infarct_deg": 90.0,
        "infarct_wall_mm": 3.0},
    "stack planned 15 degrees off the long axis": {"drift_mm": 2.7},
}


def kinds_study() -> list[dict[str, Any]]:
    """Disc EDV, ESV and EF of the active surface on each cine phantom of HEART_KINDS."""
    import warnings

    from heartspline.phantom.cine import cine_lv_phantom

    rows = []
    for name, kw in HEART_KINDS.items():
        ph = cine_lv_phantom(**kw)
        with warnings.catch_warnings(record=True) as said:
            warnings.simplefilter("always")
            seg = segment_cine(ph.volume)
        vols, ed, es = disc_ed_es(seg.report)
        rows.append({"kind": name, "truth": ph.truth, "ed": ed, "es": es, "edv": vols[ed],
                     "esv": vols[es], "ef": 100 * (vols[ed] - vols[es]) / vols[ed],
                     "failed": seg.report["failed_phases"],
                     "dark": seg.report["ed_rays_past_a_dark_band"],
                     "warned": any(issubclass(w.category, UserWarning) for w in said)})
    return rows


def _kinds_lines(rows: list[dict[str, Any]]) -> list[str]:
    L = ["## Kinds of heart: cine phantoms with exact truth", "",
         "`phantom.cine.cine_lv_phantom` (blood pool, myocardium of constant section area, "
         "papillary muscles, right ventricle, lung, fat, coil shading, Rician noise) with "
         "the parameters of `HEART_KINDS` in this script, segmented with the same defaults; "
         "disc volumes against the analytic ones. The phantom's edges are steps without the "
         "trabecular band of a real LV, so the 15 % level rule (`docs/conventions.md`) puts "
         "every endocardium about 1 mm outside them: the cavities come out large by the "
         "share that millimetre is of each, more at ES and in small hearts, and the EF a "
         "little low.", "",
         "| kind | EDV (ml) auto / truth | ESV (ml) auto / truth | EF (%) auto / truth | "
         "EF error (points) | ES phase auto / truth | failed phases | ED rays past a dark "
         "band | warned |",
         "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        t = r["truth"]
        L.append(f"| {r['kind']} | {r['edv']:.1f} / {t['edv_ml']:.1f} "
                 f"({100 * (r['edv'] / t['edv_ml'] - 1):+.1f} %) | {r['esv']:.1f} / "
                 f"{t['esv_ml']:.1f} ({100 * (r['esv'] / t['esv_ml'] - 1):+.1f} %) | "
                 f"{r['ef']:.1f} / {t['ef_percent']:.1f} | {r['ef'] - t['ef_percent']:+.1f} | "
                 f"{r['es']} / {t['es_phase']} | {len(r['failed'])} | {r['dark']:.0%} | "
                 f"{'yes' if r['warned'] else 'no'} |")
    L += ["", "Before the endocardium's second evolution against the myocardium's own grey "
          "(`segment.active.evolve_endo`), the dilated LV's level lay below its wall's grey "
          "(the slice's dark class held the lung behind the thin wall): its endocardium sank "
          "into the wall over systole, ESV +27.0 %, EF 4.1 % for 16.9 %, ES at phase 6, "
          "with no warning; the others moved by under 2 points of EF (measured 2026-12-17). "
          "On Sunnybrook it moved the ED endocardium from 1.72 mm / 0.915 to 1.66 mm / "
          "0.919 and the ES phase from 6 to the experts' 7, but EDV from -2.0 to -3.1 %, "
          "ESV from -1.1 to -2.2 %, the mass from -1.9 to -3.2 % of the experts' and the "
          "ED-to-ES mass change from -1 to +4 %; on biv-me the ES endocardium from 2.26 to "
          "2.08 mm from its guide points (better) and the ED epicardium from 1.54 to 1.67 mm "
          "(95th percentile 4.06 to 4.90 mm), its ES wall from +21 to +19 % of ED's.", "",
          "**Not handled, but warned about: a wall thinner than about 4.5 mm.** With 1.5 mm "
          "pixels and the 1 mm smoothing, the dark band of a 3.4 mm wall between the blood "
          "and the bright fat or right ventricle no longer falls to the 15 % level, and the "
          "endocardium passes it (at ED 4-5 mm beyond the true edge on the mid slices, the "
          "epicardium 10-12 mm): the cavities come out a third too large and the EF several "
          "points low. A wall of 4.2 mm (w = 18) leaks on the basal half alike. The band "
          "stays inside the ED contour as a dip of the grey profile deeper than 30 % of the "
          "contrast (`segment.cycle.dark_band_share`): on 35 and 30 % of the rays of these "
          "two phantoms, 0.3-2 % on the other kinds, 1.6 % on Sunnybrook's cine and 6 % on "
          "biv-me's (at most 5 and 12 % over their variants acquired otherwise), so "
          "`segment_cine` (and `heartspline fit` / `ef` on a cine) warns beyond 20 % "
          "(measured 2026-12-17). Moving the contour back to the band was not tried: a "
          "papillary muscle makes the same dip on a few rays, which the convention keeps "
          "inside.", "",
          "**Infarcts and tilted stacks.** An akinetic sector of 90 degrees whose wall is "
          "thinned to 4 mm costs under a point of EF more than the normal phantom (a first "
          "version of the sector, with a linear taper, gave -1.8 to -1.9 points at 3 and 4 "
          "mm, 2.5 mm over 60 degrees and 5 mm over 120, measured 2026-12-17): the rest of "
          "the wall holds the endocardium. The same infarct, 3 mm thin, in the dilated LV "
          "whose wall is 5-6 mm (the failing one above) costs 10.5 points of EF (29 % of "
          "the ED rays pass a dark band, as in the thin-wall case above) and is warned "
          "about. Before the disc volumes took the slices' spacing along their normal, the "
          "tilted stack's discs were 1 / cos(15 deg) = 3.5 % larger than the upright one's "
          "(Sunnybrook's 0.7 %, biv-me's 0.5 %); its EF is unchanged. At 25 degrees (4.7 mm "
          "per slice) the segmentation is as good (discs within 0.2 % of the upright "
          "stack's at ED and ES), but the model of the ES endocardium, about the slice "
          "normal, is refused as not single-valued (ED's and the epicardia fit; measured "
          "2026-12-17).", ""]
    return L


def _f(x: Any, nd: int = 2) -> str:
    return "—" if x is None or (isinstance(x, float) and not np.isfinite(x)) else f"{x:.{nd}f}"


def _wall_line(wall: dict[int, float], ed: int, es: int) -> str:
    lo, hi = min(wall.values()), max(wall.values())
    return (f"wall volume (discs) {wall[ed]:.0f} ml at ED (phase {ed}), {wall[es]:.0f} ml at "
            f"ES (phase {es}, {100 * (wall[es] / wall[ed] - 1):+.0f} %), {lo:.0f}-{hi:.0f} ml "
            "over the cycle")


def _shortfall(sb: dict[str, Any]) -> list[str]:
    """The section on why the endocardium misses its target: sizes and grey levels."""
    rows = {name: {r["slice"]: r for r in sb["slices"][name]["rows"]}
            for name in ("ED endo", "ES endo")}
    levels = {k: {r["slice"]: r for r in v} for k, v in sb["levels"].items()}
    L = ["### Where the endocardium falls short", "",
         "Per slice (basal first): the automatic section's area over the expert's, and the "
         "grey level along each contour between the wall (0) and the blood (1), medians "
         "(`grey_levels` in this script; the active surface puts its edge at "
         "`edge_level` 0.15 of the slice's blood-wall contrast, then closes the convex "
         "hull; after ED it is widened to the ED endocardium carried by the wall's motion, "
         "below the basal slice).", "",
         "| slice | ED area ratio | ED level expert / auto | ES area ratio | "
         "ES level expert / auto |", "|---|---|---|---|---|"]
    for z in sorted(rows["ED endo"]):
        cells = []
        for name, key in (("ED endo", "ED"), ("ES endo", "ES")):
            r, lv = rows[name].get(z, {}), levels[key].get(z)
            cells.append(_f(r.get("area_ratio")))
            cells.append("—" if lv is None else
                         f"{lv['expert_level']:.2f} / {lv['auto_level']:.2f}")
        L.append(f"| {z} | " + " | ".join(cells) + " |")
    e = sb["ef"]
    L += ["", f"Through the cycle: {_wall_line(sb['wall_ml'], e['ed_phase'], e['es_phase'])}; "
          f"LV mass {_f(e.get('lv_mass_g'), 1)} g at ED and {_f(e.get('lv_mass_es_g'), 1)} g "
          "at ES (`heartspline ef` warns beyond 20 %: `study.metrics.mass_consistency`).", "",
          "Reading (measured 2026-12-16 with this script's functions and other "
          "`ActiveOptions`, not rerun here): on the mid and apical slices the experts' "
          "contour lies nearer the wall's grey value than the automatic one (they keep the "
          "darker trabecular band and the papillary muscles in the cavity), so the automatic "
          "sections are smaller; on the basal slice the experts cut through bright blood "
          "(they close the section below the outflow tract and the mitral valve) and the "
          "automatic section is larger. The two partly cancel in the volumes. A lower "
          "`edge_level` moves the mid slices out but opens the basal sections into the "
          "outflow tract (0.05: ED APD 3.15 mm, ES 3.72 mm); a basal section capped at the "
          "size of the one below brings this case's base in but moves biv-me's ED "
          "endocardium from 1.0 to 2.1 mm off its guide points (its basal section is wider "
          "than the one below); a looser localisation bound, a lower local-term weight, a "
          "finer field or other grey-level estimates moved the means by under 0.1 mm. None "
          "is a rule for unseen studies, so none is taken. The wall volume rising towards "
          "ES says the same from inside the product: at ES the endocardium stops at the "
          "compacted trabeculae (biv-me's ES guide points lie 4-6 mm outside the automatic "
          "contour on its two mid slices). Using that as a prior, the endocardium of every "
          "later phase moved out (all rays alike, within the epicardium less 2 mm and the "
          "ED bound) until its wall is at most 0-10 % above ED's, made both cases worse: "
          "Sunnybrook ES APD 2.46 -> 2.68-2.88 mm and EF 28.9 -> 22.7-23.2 % (experts "
          "26.2), biv-me EF 61.5 -> 28.7-50.9 % (mesh 59.8); the slices are fixed while the "
          "base descends in systole, so the wall inside the stack is not conserved, and the "
          "displacement lands on the basal sections. Valve planes from long-axis views, or a "
          "learned "
          "appearance of the trabecular band, are what the remaining error needs.", "",
          "Measured 2026-12-17: rays from each slice's own ED pool centre (the "
          "localisation's centroid) instead of the long axis's crossing of the slice "
          "(`segment.cycle._ray_centres`) moved ED endocardium APD 2.36 -> 1.98 mm and "
          "Dice 0.890 -> 0.907, ES 2.46 -> 2.40 mm and 0.873 -> 0.877 (its basal section "
          "4.7 -> 5.4 mm: no longer good), ED epicardium 1.99 -> 1.82 mm and 0.932 -> "
          "0.937, EF +2.7 -> +1.8 points and mass +3.5 -> -1.1 %; biv-me's ED "
          "endocardium 1.02 -> 0.96 mm from its guide points. With the slices moved by up "
          "to 4 mm in plane (breath-holds that differ) Sunnybrook's ESV rose 14 % from the "
          "crossings and 2 % from the pools. Each phase's own pool centres instead of ED's "
          "did not help (ES APD 2.44 mm). Then the basal slice's edge at the half-way "
          "level (`ActiveOptions.basal_edge_level`; partial volume of the valve plane, not "
          "trabeculae): ED endocardium 1.98 -> 1.72 mm and 0.907 -> 0.915, ES 2.40 -> "
          "2.08 mm and 0.877 -> 0.890 with every slice good (its basal section 5.4 -> 3.2 "
          "mm), ED epicardium 1.82 -> 1.70 mm; the disc EDV 196.2 -> 187.3 ml, ESV 141.5 "
          "-> 133.9 ml, EF 27.9 -> 28.5 % (experts 191.3, 141.3, 26.2): the basal excess no "
          "longer offsets the mid slices' deficit. biv-me's ED endocardium moved from 0.96 "
          "to 1.13 mm from its guide points (its basal slice 0.73 -> 1.25 mm, now inside "
          "them), EDV 162.9 -> 156.8 ml, EF 61.2 -> 62.9 % (its mesh 59.8). A level of 0.3 "
          "lay between (Sunnybrook ED 1.77 mm, ES 2.18 mm; biv-me's basal slice unchanged); "
          "the second slice from the base at 0.3 as well helped neither case. With the "
          "base so held, `edge_level` 0.1 instead of 0.15 elsewhere gave ED 1.70 mm / "
          "0.919, ES 2.05 mm / 0.898, disc EF 25.8 % and biv-me's ES endocardium 3.30 mm "
          "from its guide points (3.75), but ES at phase 6 for the experts' 7 and a 1.5 mm "
          "blur +5.3 % in EDV (+1 % at 0.15): nearer the wall the edge follows the blur, so "
          "0.15 stays.", "",
          "Measured 2026-12-17, before the endocardium's second evolution (the section on "
          "kinds of heart): the wall's motion (`ActiveOptions.track_motion`, "
          "`segment.motion`; the tables above are with it). The ED endocardium and epicardium "
          "are carried phase by phase by optical flow, and every later phase's endocardium is "
          "kept at least as wide as the carried one, its epicardium within the carried one plus "
          "2 mm, on all slices but the basal one (the valve plane moves through it). Without "
          "it: Sunnybrook's ES endocardium 2.08 mm and Dice 0.890 (mid sections 0.84-0.91 of "
          "the experts'; with it 0.88-0.97), ESV 133.8 ml (-5.3 %), EF 28.6 % (+2.4 points), ES "
          "at phase 7 (6 with it: the two phases' disc cavities differ by 0.4 %), and its wall "
          "21 % larger at ES than at ED, so that `heartspline ef` warned about the mass (with "
          "the endocardium alone carried: the same 21 %; with both, 108 ml at ED and at ES); "
          "biv-me's ES endocardium 3.75 mm from its guide points (median 3.59), its ES "
          "epicardium 1.88 mm (p95 5.6 mm), disc EF 62.9 %; the cine 2.1 s instead of 5.7 s. "
          "The flow is scikit-image's Lucas-Kanade with a window of radius 6 mm. Its TV-L1 flow "
          "at its defaults did better on both cines (Sunnybrook ES 1.98 mm / 0.900, biv-me 1.90 "
          "mm, the endocardium alone carried) but lagged the cine phantom's exact edge by "
          "0.8-1.0 mm over systole (Lucas-Kanade: a median under 0.15 mm) and made the "
          "phantom's ES cavity 1.25 x the truth (1.13 x with Lucas-Kanade, 1.12 x without "
          "motion): on the cines too, part of its gain was that lag, so it is not used. Radii "
          "of 4.5 and 9 mm moved Sunnybrook's ES APD by under 0.05 mm and biv-me's ES distance "
          "by under 0.05 mm. biv-me's wall still came out 21 % larger at ES: its slices are "
          "17.7 mm apart, and its ES epicardium lies 1.8-2.2 mm outside its guide points on the "
          "two apical slices, within 0.8 mm on the two mid ones (not measured further).", ""]
    return L


def report(sb: dict[str, Any], bv: dict[str, Any] | None,
           phantoms: list[dict[str, Any]] | None = None,
           otherwise: list[dict[str, Any]] | None = None,
           kinds: list[dict[str, Any]] | None = None) -> str:
    """The markdown of docs/accuracy_segmentation.md."""
    load = os.getloadavg()
    L = ["# Segmentation from the images alone: the active surface against experts",
         "", "Generated by `.venv/bin/python bench/segmentation_study.py` (issue 12, item 5) "
         f"on {platform.node() or 'this machine'}, Python {platform.python_version()}, "
         f"load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (2 cores, shared).",
         "Method: `heartspline.segment` (B-spline explicit active surface; "
         "`docs/conventions.md` for the smooth-endocardium convention). No contour and no "
         "seed point is given; the LV is found by `heartspline.imaging.localize.locate_lv`.",
         "", "## Sunnybrook SC-HF-I-1 (MICCAI 2009 challenge case, heart failure with infarct)",
         "", "Per slice with an expert contour, scored as the challenge did (APD: every point "
         "of the automatic contour to the expert polyline; Dice of the filled contours on "
         f"the image grid; \"good\": APD < {GOOD_APD_MM:g} mm). Targets: endocardium APD "
         "<= 2.0 mm and Dice >= 0.90, epicardium APD <= 2.2 mm and Dice >= 0.93, every "
         "slice good.", "",
         "| contour | slices | APD mean (mm) | Dice mean | good share "
         "| APD per slice (mm, basal first) |",
         "|---|---|---|---|---|---|"]
    for name, s in sb["slices"].items():
        per = ", ".join(_f(r["apd_mm"], 1) for r in s["rows"])
        L.append(f"| {name} | {s['n_slices']} | {_f(s['apd_mm'])} | {_f(s['dice'], 3)} | "
                 f"{_f(s['good_share'])} | {per} |")
    e = sb["ef"]
    L += ["", "Clinical figures of `heartspline ef images/` (fully automatic; slab "
          "convention; the experts' figures are disc sums of their contours):", "",
          "| quantity | heartspline (model) | heartspline (its own discs) | experts | difference |",
          "|---|---|---|---|---|",
          f"| EDV (ml) | {_f(e['edv_ml'], 1)} | {_f(e.get('edv_discs_ml'), 1)} | "
          f"{REFERENCE['edv_ml']} | {100 * (e['edv_ml'] / REFERENCE['edv_ml'] - 1):+.1f} % |",
          f"| ESV (ml) | {_f(e['esv_ml'], 1)} | {_f(e.get('esv_discs_ml'), 1)} | "
          f"{REFERENCE['esv_ml']} | {100 * (e['esv_ml'] / REFERENCE['esv_ml'] - 1):+.1f} % |",
          f"| EF (%) | {_f(e['ef_percent'], 1)} | — | {REFERENCE['ef_pct']} | "
          f"{e['ef_percent'] - REFERENCE['ef_pct']:+.1f} points |",
          f"| LV mass (g) | {_f(e.get('lv_mass_g'), 1)} | {_f(e.get('lv_mass_discs_g'), 1)} | "
          f"{REFERENCE['mass_g']} | "
          + (f"{100 * (e['lv_mass_g'] / REFERENCE['mass_g'] - 1):+.1f} % |"
             if e.get("lv_mass_g") else "— |"),
          f"| ED / ES phase | {e['ed_phase']} / {e['es_phase']} | — | {ED} / {ES} | |", "",
          f"Warnings printed: {'; '.join(e['warnings']) or 'none'}.", ""]
    rep = sb["report"]["phases"]
    secs = np.array([p["seconds"] for p in rep.values()])
    L += [f"Run time: the whole cine ({len(rep)} phases, localisation included) "
          f"{sb['segment_seconds']:.2f} s; per phase median {np.median(secs):.2f} s, max "
          f"{secs.max():.2f} s (target <= 5 s per phase); `heartspline ef` end to end "
          f"(segmentation, one fit per phase for the volume curve, full fits at ED and ES, "
          f"files) {sb['ef_seconds']:.1f} s.", ""]
    L += _shortfall(sb)
    if bv is not None:
        L += ["## biv-me patient 1 (normal function; guide points produced automatically)",
              "", "Distance of each short-axis guide point to the segmented contour of its "
              "slice (the guide points are biv-me's automatic preprocessing, not an "
              "expert's):", "", "| surface | points | mean (mm) | median (mm) | 95th pct (mm) |",
              "|---|---|---|---|---|"]
        for name, d in bv["distances"].items():
            L.append(f"| {name} | {d['n']} | {_f(d['mean_mm'])} | {_f(d['median_mm'])} | "
                     f"{_f(d['p95_mm'])} |")
        L += ["", f"Disc volumes of the segmentation: EDV {bv['edv_discs_ml']:.1f} ml (phase "
              f"{bv['ed_phase']}), ESV {bv['esv_discs_ml']:.1f} ml (phase {bv['es_phase']}), "
              f"EF {bv['ef_discs_pct']:.1f} %; biv-me's own meshes (valves capped, the base "
              f"above the short-axis stack included): {BIVME_REFERENCE['edv_ml']} / "
              f"{BIVME_REFERENCE['esv_ml']} ml, EF {BIVME_REFERENCE['ef_pct']} %. Failed "
              f"phases: {bv['failed_phases'] or 'none'}; run time {bv['segment_seconds']:.2f} s "
              f"for {bv['n_phases']} phases; "
              f"{_wall_line(bv['wall_ml'], bv['ed_phase'], bv['es_phase'])}.", ""]
    if otherwise:
        L += _otherwise_lines(otherwise)
    if kinds:
        L += _kinds_lines(kinds)
    if phantoms:
        L += ["## CT phantoms: the paper's pipeline and the active surface started from it", "",
              "Model volume (cylindrical, 16 x 12) against the exact truth; the active surface "
              "evolves on the unsmoothed image with the edge half-way between the tissues "
              "(`heartspline fit --method active`; `auto` keeps the paper's pipeline for CT).",
              "The edge points themselves are scored too, within the data band (on the "
              "extraction's planes only, for both): their signed radial offset from the "
              "analytic surface, mean and RMS (mm, negative inside).",
              "", "| case | noise (HU) | truth (ml) | paper | active | paper points mean / RMS "
              "(mm) | active points mean / RMS (mm) | iterations | active (s) |",
              "|---|---|---|---|---|---|---|---|---|"]
        for r in phantoms:
            pp, ap = r["paper_points"], r["active_points"]
            L.append(f"| {r['case']} | {r['noise_hu']:g} | {r['truth_ml']:.2f} | "
                     f"{r['paper_pct']:+.3f} % | {r['active_pct']:+.3f} % | "
                     f"{pp['mean_mm']:+.3f} / {pp['rms_mm']:.3f} | "
                     f"{ap['mean_mm']:+.3f} / {ap['rms_mm']:.3f} | {r['iterations']} | "
                     f"{r['seconds']:.2f} |")
        better = sum(r["active_points"]["rms_mm"] <= r["paper_points"]["rms_mm"]
                     for r in phantoms)
        closer = sum(abs(r["active_points"]["mean_mm"]) <= abs(r["paper_points"]["mean_mm"])
                     for r in phantoms)
        worse = [r for r in phantoms if abs(r["active_pct"]) > abs(r["paper_pct"])]
        gap = max((abs(r["active_pct"]) - abs(r["paper_pct"]) for r in worse), default=0.0)
        L += ["", f"Edge points: the active surface's RMS offset is at most the paper's in "
              f"{better} of {len(phantoms)} cases and its mean offset is the smaller in "
              f"{closer}. Model volume: the active surface's error is the smaller in "
              f"{len(phantoms) - len(worse)} of {len(phantoms)} cases"
              + (f", larger by at most {gap:.3f} points in the others "
                 f"({', '.join(sorted({r['case'] for r in worse}))})" if worse else "")
              + ". Beyond the extraction's planes the active surface places the two ends "
              "by its own half-level rule (`segment.refine.refine_ends`; the extraction's "
              "maximum slope puts the apex 0.16-0.39 mm out on the LV phantoms) and adds ray "
              "planes in the end margins, so the fit closes the surface over about a "
              "millimetre; on the axis-aligned LV at ED its base plane is found 0.1 mm high "
              "(the oblique one within 0.01 mm, measured with `segment.refine.refine_ends`). "
              "That is the half-level rule's own error on a partial-volume step sampled "
              "linearly, up to a twelfth of a voxel by where the plane falls in its voxel "
              "(not the phantom's supersampling: 0.095 mm with 3 and with 9 samples per "
              "axis). Placing the base by the area of the normalised profiles instead, exact "
              "for a plane, put it within 0.03 mm on all eight LV cases (ED and ES, straight "
              "and oblique, noise 0 and 30 HU) but moved the LV ED cavity to -0.11...-0.13 % "
              "and the level-1 and level-3 hearts at 30 HU below the paper's, 13 of 18 cases "
              "at or below the paper's error instead of 16 (measured 2026-12-16): the base "
              "error was offsetting a deficit of the active surface elsewhere, still to be "
              "found, so the half-level rule stays.", ""]
    return "\n".join(L)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("../shared/data"))
    ap.add_argument("--out", type=Path, default=Path("docs/accuracy_segmentation.md"))
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    if not (args.data / SUNNYBROOK).is_dir():
        sys.exit(f"{args.data / SUNNYBROOK} not found: give --data")
    sb = sunnybrook_study(args.data)
    bv = bivme_study(args.data) if (args.data / BIVME).is_dir() else None
    text = report(sb, bv, phantom_study(), otherwise_study(args.data), kinds_study())
    with atomic_open(args.out) as fh:
        fh.write(text + "\n")
    if args.json:
        args.json.write_text(json.dumps({"sunnybrook": sb, "bivme": bv}, default=float,
                                        indent=1))
    print(text)


if __name__ == "__main__":
    main()
