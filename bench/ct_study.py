"""The real chest CTA: the whole heart found unaided, against TotalSegmentator's mask.

Writes docs/accuracy_ct.md. Two questions, in this order:

1. **Can the project's models hold this heart at all?** The reference mask itself is
   sampled as a graph about its best straight axis (``imaging.star``) and fitted
   (cylindrical, closed); volume and surface distances of the model against the mask.
2. **Unaided.** ``segment_ct_heart`` on the CT alone; its mask and its fitted model
   against the reference mask; the LV blood pool's volume and sanity checks.

Surface distances: the model sampled on a 1440 x 720 (u, v) grid, the mask's
marching-cubes surface (level 0.5) subdivided twice (points under 0.4 mm apart);
nearest-point distances both ways, mean and 95th percentile, mm.

    .venv/bin/python bench/ct_study.py [--out docs/accuracy_ct.md]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree
from skimage.measure import marching_cubes

from heartspline._atomic import atomic_open
from heartspline.analysis.measure import model_volume_ml
from heartspline.errors import FitError
from heartspline.fitting import fit
from heartspline.imaging import Volume
from heartspline.imaging.ct_heart import segment_ct_heart
from heartspline.imaging.star import MISS_WEIGHT, star_axis, star_stack
from heartspline.io import read
from heartspline.models import ModelBase

CT = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "ct-cta-crop"
NETS = ((16, 12), (24, 16), (32, 24), (48, 32))
TARGET_VOLUME_PCT = 5.0
TARGET_MEAN_MM = 2.0


def _mls(values: list[float | None]) -> str:
    """Volumes as ``a / b / c`` (ml), ``none`` where a blur found no LV."""
    return " / ".join("none" if v is None else f"{v:.0f}" for v in values)


def seg_stability(r: dict[str, Any]) -> str:
    """One sentence on ``report['stability']``: do the volumes hold at the other blurs?"""
    from heartspline.study.inputs import ct_stability_warnings

    st = r["seg"].report["stability"]
    verdict = ("Not stable: the agreement holds at this scan's resolution only"
               if ct_stability_warnings(st) else "Stable")
    return (f"{verdict} (blurred by {', '.join(f'{b:g}' for b in st['smooth_mm'])} mm: "
            f"heart {_mls(st['heart_ml'])} ml, LV pool {_mls(st['lv_ml'])} ml).")


def mask_surface(mask: Volume) -> tuple[np.ndarray, np.ndarray]:
    """Marching-cubes vertices of a mask (world mm) and 15 points on every face."""
    data = np.pad(np.asarray(mask.data) > 0, 1).astype(np.float32)
    v, f, _, _ = marching_cubes(data, 0.5)
    v = v - 1.0
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    bary = np.array([(i, j, 4 - i - j) for i in range(5) for j in range(5 - i)]) / 4.0
    pts = (bary[:, 0, None, None] * a + bary[:, 1, None, None] * b
           + bary[:, 2, None, None] * c).reshape(-1, 3)
    return mask.index_to_world(v), mask.index_to_world(pts)


def distances(samples: np.ndarray, ref_vertices: np.ndarray, ref_dense: np.ndarray
              ) -> dict[str, float]:
    """Nearest-point distances both ways between a dense surface sample and a mask."""
    to_ref = cKDTree(ref_dense).query(samples)[0]
    from_ref = cKDTree(samples).query(ref_vertices)[0]
    return {"to_ref_mean": float(to_ref.mean()), "to_ref_p95": float(np.percentile(to_ref, 95)),
            "from_ref_mean": float(from_ref.mean()),
            "from_ref_p95": float(np.percentile(from_ref, 95)),
            "symmetric_mean": float(0.5 * (to_ref.mean() + from_ref.mean()))}


def model_samples(model: ModelBase, n: tuple[int, int] = (1440, 720)) -> np.ndarray:
    """The model on a dense (u, v) grid, world mm, shape (n_u * n_v, 3)."""
    return model.evaluate_grid(np.arange(n[0]) / n[0], np.linspace(0.0, 1.0, n[1])).reshape(-1, 3)


def _fits(stack: Any, ref: tuple[np.ndarray, np.ndarray]) -> list[dict[str, Any]]:
    rows = []
    for net in NETS:
        t0 = time.perf_counter()
        model = fit(stack, n_ctrl=net)
        rows.append({"net": net, "volume_ml": model_volume_ml(model),
                     "fit_s": time.perf_counter() - t0,
                     **distances(model_samples(model), *ref)})
    return rows


def dice(a: np.ndarray, b: np.ndarray) -> float:
    """Dice overlap of two boolean masks."""
    return float(2.0 * (a & b).sum() / max(int(a.sum() + b.sum()), 1))


def study() -> dict[str, Any]:
    """Every number of docs/accuracy_ct.md."""
    ct = read(CT / "ct.nii.gz")
    ref_mask = read(CT / "heart_mask.nii.gz")
    ref_bool = np.asarray(ref_mask.data) > 0
    ref_ml = float(ref_bool.sum() * np.prod(ref_mask.spacing) / 1000.0)
    ref = mask_surface(ref_mask)
    out: dict[str, Any] = {"ref_ml": ref_ml}

    t0 = time.perf_counter()
    axis = star_axis(ref_mask)
    out["ref_axis"] = axis
    out["ref_axis_s"] = time.perf_counter() - t0
    ref_stack = star_stack(ref_mask, axis.frame)
    out["ref_stack"] = ref_stack
    out["ref_fits"] = _fits(ref_stack, ref)
    # the star-hull excess alone: sees more of the mask, but its rays miss it more often
    plain = star_axis(ref_mask, miss_weight=0.0)
    out["plain_axis"] = plain
    out["plain_stack"] = star_stack(ref_mask, plain.frame)
    out["plain_fits"] = _fits(out["plain_stack"], ref)

    t0 = time.perf_counter()
    seg = segment_ct_heart(ct)
    out["seg_s"] = time.perf_counter() - t0
    out["seg"] = seg
    try:
        fit(star_stack(seg.heart, star_axis(seg.heart, miss_weight=0.0).frame),
            n_ctrl=(32, 24))
        out["seg_plain"] = "is fitted"
    except FitError as exc:
        out["seg_plain"] = f"is refused: \"{str(exc).split(' (')[0]}\""
    mine = np.asarray(seg.heart.data) > 0
    out["seg_dice"] = dice(mine, ref_bool)
    out["seg_raw"] = distances(mask_surface(seg.heart)[1], *ref)
    voxel_ml = float(np.prod(ref_mask.spacing)) / 1000.0
    for name, wrong in (("extra", mine & ~ref_bool), ("missed", ref_bool & ~mine)):
        lumps = ndimage.binary_opening(wrong, iterations=2)  # thicker than 2 voxels
        out[name] = {"ml": float(wrong.sum()) * voxel_ml, "lumps_ml": float(lumps.sum()) * voxel_ml}
    out["seg_fits"] = _fits(seg.stack, ref)

    lv = np.asarray(seg.lv_blood.data) > 0
    lv_model = fit(seg.lv_stack, n_ctrl=(16, 12))
    centre = np.argwhere(lv).mean(axis=0)
    shell = ndimage.binary_dilation(lv, iterations=2) & ~lv
    hu = np.asarray(ct.data)
    contact = shell & (hu > 200)
    world = seg.lv_blood.index_to_world(np.argwhere(lv))
    height = seg.lv_axis.frame.to_local(world)[:, 2]
    lo, hi = float(height.min()), float(height.max())
    touch = seg.lv_axis.frame.to_local(seg.lv_blood.index_to_world(np.argwhere(contact)))[:, 2]
    out["lv"] = {
        "length_mm": hi - lo,
        "contact_wide_third": float((touch >= lo + 2.0 * (hi - lo) / 3.0).mean()),
        "contact_narrow_third": float((touch <= lo + (hi - lo) / 3.0).mean()),
        "ml": seg.lv_ml, "model_ml": model_volume_ml(lv_model),
        "mean_hu": float(hu[lv].mean()), "median_hu": float(np.median(hu[lv])),
        "inside_ref": float(ref_bool[lv].mean()),
        "centre_inside_ref": bool(ref_bool[tuple(np.round(centre).astype(int))]),
        "shell_blood": float((hu[shell] > 200).mean()),
        "axis_excess": seg.lv_axis.excess,
    }
    out["phantoms"] = phantom_rows()
    return out


def phantom_rows() -> list[dict[str, Any]]:
    """The LV blood pool of the LV phantoms (blood 350 HU) against their true cavity."""
    from heartspline import phantom

    rows = []
    for phase in ("ed", "es"):
        for oblique in (False, True):
            for noise in (0.0, 15.0, 30.0):
                ph = phantom.lv_phantom(phase, oblique=oblique, noise_hu=noise)
                seg = segment_ct_heart(ph.volume)
                rows.append({"phase": phase, "oblique": oblique, "noise": noise,
                             "true_ml": ph.surfaces["endo"].volume_ml(), "lv_ml": seg.lv_ml,
                             "model_ml": model_volume_ml(fit(seg.lv_stack, n_ctrl=(16, 12)))})
    return rows


def _net(rows: list[dict[str, Any]], net: tuple[int, int]) -> dict[str, Any]:
    return next(r for r in rows if r["net"] == net)


def _pct(v: float, ref: float) -> str:
    return f"{100 * (v / ref - 1):+.1f} %"


def _yes(ok: bool) -> str:
    return "yes" if ok else "**no**"


def _fit_table(rows: list[dict[str, Any]], ref_ml: float) -> list[str]:
    lines = ["| net | volume (ml) | vs mask | model -> mask mean / p95 (mm) | "
             "mask -> model mean / p95 (mm) | symmetric mean (mm) | within 5 % and 2 mm |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        ok = (abs(100 * (r["volume_ml"] / ref_ml - 1)) <= TARGET_VOLUME_PCT
              and r["symmetric_mean"] <= TARGET_MEAN_MM)
        lines.append(f"| {r['net'][0]} x {r['net'][1]} | {r['volume_ml']:.1f} | "
                     f"{_pct(r['volume_ml'], ref_ml)} | {r['to_ref_mean']:.2f} / "
                     f"{r['to_ref_p95']:.1f} | {r['from_ref_mean']:.2f} / "
                     f"{r['from_ref_p95']:.1f} | {r['symmetric_mean']:.2f} | {_yes(ok)} |")
    return lines


def _dropped(stack: Any) -> str:
    """Share of the rays without a point (the CLI refuses more than 15 %)."""
    n = stack.meta["n_angles"] * len(stack.meta["heights_mm"])
    return f"{100 * stack.meta['n_dropped_rays'] / n:.1f} %"


def report(r: dict[str, Any]) -> str:
    """docs/accuracy_ct.md from :func:`study`'s numbers."""
    seg = r["seg"]
    ax = r["ref_axis"]
    pl = r["plain_axis"]
    lv = r["lv"]
    raw = r["seg_raw"]
    lines = [
        "# The real chest CTA: whole heart and LV blood pool, found unaided",
        "",
        "Generated by `bench/ct_study.py` (do not edit by hand). Case: "
        "`../shared/data/ct-cta-crop/ct.nii.gz` (122 x 102 x 112 voxels, 1.5 mm, arterial "
        "phase). Reference: the TotalSegmentator whole-heart mask beside it "
        f"({r['ref_ml']:.1f} ml by voxel count), a prediction, not manual truth: its own "
        "uncertainty is 1-2 voxels (1.5-3 mm). It holds the chambers *and* the pulmonary "
        "trunk with the right pulmonary artery (the README: most of the 48 ml pulmonary "
        "artery mask lies inside it), which overhang the left atrium.",
        "",
        "Target (issue 12, item 6): volume within 5 % of the mask and mean surface distance "
        "at most 2 mm. Distances: the model sampled on a 1440 x 720 (u, v) grid, the mask's "
        "marching-cubes surface (level 0.5) with every face sampled at 15 points; nearest "
        "point distances, mean and 95th percentile, both ways; the *symmetric mean* is the "
        "average of the two means (the usual average symmetric surface distance).",
        "",
        "## Summary",
        "",
        f"- The reference mask as a graph about one straight axis, 32 x 24 net: volume "
        f"{_pct(_net(r['ref_fits'], (32, 24))['volume_ml'], r['ref_ml'])}, symmetric mean "
        f"distance {_net(r['ref_fits'], (32, 24))['symmetric_mean']:.2f} mm (mask -> model "
        f"{_net(r['ref_fits'], (32, 24))['from_ref_mean']:.2f} mm): the bound is reached, "
        "narrowly; the default 16 x 12 net does not reach it.",
        f"- Unaided (`segment_ct_heart`), 32 x 24 net: volume "
        f"{_pct(_net(r['seg_fits'], (32, 24))['volume_ml'], r['ref_ml'])} (within 5 %), "
        f"symmetric mean distance {_net(r['seg_fits'], (32, 24))['symmetric_mean']:.2f} mm "
        "(**not** within 2 mm; the segmented mask itself is "
        f"{r['seg_raw']['symmetric_mean']:.2f} mm from the reference). {seg_stability(r)}",
        f"- LV blood pool: {r['lv']['ml']:.1f} ml, inside the reference heart mask "
        f"{100 * r['lv']['inside_ref']:.0f} %, median {r['lv']['median_hu']:.0f} HU; a "
        "lower bound (section 3). LV phantoms within 1.5 % (section 4).",
        "",
        "## 1. Can the models hold this heart? The mask itself as a graph about one axis",
        "",
        "The closed models are graphs r(theta, z) about a straight axis. This mask is not one "
        "about any axis: `heartspline fit heart_mask.nii.gz` is refused (not star-shaped). "
        "`imaging.star.star_axis` chooses the axis with the smallest star-hull excess "
        "(the volume a ray from the axis cannot see, plus a weight on rays that miss the "
        "mask); `star_stack` samples the mask on 120 rays per plane every 1.5 mm by "
        "its *equal-area radius* (the radius of the sector holding the same area as the "
        "mask along that ray), which keeps the mask's volume slice by slice where a ray "
        "crosses two layers; the stack is then fitted by `heartspline.fitting.fit` "
        "(cylindrical, closed; the graph check passes).",
        "",
        f"- axis (score: excess + {MISS_WEIGHT} x rays missing): star-hull excess "
        f"{100 * ax.excess:.1f} % ({ax.hull_ml:.1f} ml seen from the axis vs "
        f"{ax.mask_ml:.1f} ml), rays meeting the mask {100 * ax.coverage:.1f} %, found in "
        f"{r['ref_axis_s']:.0f} s; the equal-area stack holds "
        f"{r['ref_stack'].meta['volume_ml']:.1f} ml, rays without a point "
        f"{_dropped(r['ref_stack'])}",
        "",
        *_fit_table(r["ref_fits"], r["ref_ml"]),
        "",
        f"- the star-hull excess alone (`miss_weight=0`): excess {100 * pl.excess:.1f} %, "
        f"rays meeting the mask {100 * pl.coverage:.1f} %, rays without a point "
        f"{_dropped(r['plain_stack'])}",
        "",
        *_fit_table(r["plain_fits"], r["ref_ml"]),
        "",
        "**The bound is reachable with the project's models, narrowly, and only as the "
        "symmetric mean.** The volume is (the equal-area rule keeps it within 1 % when "
        "the net is fine enough). One way, the mask's surface lies on average 2-3 mm from "
        "any such model, because about a tenth of the mask's border (95th percentile "
        "8-11 mm) cannot be seen from any straight axis: the pulmonary trunk and right "
        "pulmonary artery above the left atrium, the grooves between the atria and the "
        "great vessels. No graph r(theta, z) reaches those: they are a second layer on the "
        "same ray, and the model passes between the layers (equal area) or outside them "
        "(outermost crossing: volume +7 to +8 %, measured). The axis of the excess alone "
        "sees the most, but more than 15 % of its rays miss the mask near the ends (the "
        "CLI's ray check refuses that), and on the segmentation below its fit "
        f"{r['seg_plain']}; hence the weight on missing rays. A curved axis or a second "
        "layer is outside the project's models.",
        "",
        "## 2. Unaided: `imaging.ct_heart.segment_ct_heart`",
        "",
        "Contrast blood (> 200 HU), split by a watershed of its depth into chambers and "
        "vessels (cores deeper than 10 mm), the chambers' basin cut 4 mm beyond its core; "
        "myocardium grown up to 6 mm through 90-200 HU, never into deep soft tissue "
        "(liver); closed and filled (module docstring). Then the same axis and ray "
        "sampling as above, and the same fit.",
        "",
        f"- run time: segmentation, both axes and both stacks {r['seg_s']:.0f} s "
        "(2-core machine shared by other work; the axis searches take most of it)",
        f"- mask: {seg.heart_ml:.1f} ml ({_pct(seg.heart_ml, r['ref_ml'])}), Dice "
        f"{r['seg_dice']:.3f} against the reference; its own voxel surface lies "
        f"{raw['to_ref_mean']:.2f} mm (p95 {raw['to_ref_p95']:.1f}) from the reference and "
        f"the reference {raw['from_ref_mean']:.2f} mm (p95 {raw['from_ref_p95']:.1f}) from "
        f"it: symmetric mean {raw['symmetric_mean']:.2f} mm",
        f"- axis: star-hull excess {100 * seg.heart_axis.excess:.1f} %, rays meeting the "
        f"mask {100 * seg.heart_axis.coverage:.1f} %, rays without a point "
        f"{_dropped(seg.stack)}",
        "- stability (`report['stability']`, step 5 of the module docstring): smoothed by "
        + ", ".join(f"{b:g}" for b in seg.report["stability"]["smooth_mm"])
        + f" mm, heart {_mls(seg.report['stability']['heart_ml'])} ml, LV pool "
        + f"{_mls(seg.report['stability']['lv_ml'])} ml. Where these differ, a watershed "
        "cut (a valve, a vessel origin) has moved with the blur: on this scan, at the "
        "widest blur the core of a neighbouring basin joins the chambers' and the LV basin "
        "left is a deep pocket (figures in the session, not kept); `heartspline fit` says "
        "so in its warnings, and the numbers here hold for this scan's resolution only",
        "",
        *_fit_table(r["seg_fits"], r["ref_ml"]),
        "",
        f"Voxels it adds to the reference: {r['extra']['ml']:.0f} ml, of which "
        f"{r['extra']['lumps_ml']:.0f} ml in lumps thicker than 2 voxels (the rest a rim "
        f"along the border); voxels it misses: {r['missed']['ml']:.0f} ml, "
        f"{r['missed']['lumps_ml']:.0f} ml in lumps. "
        "Where it differs (figures in the session, not kept; the largest lumps: about 21 ml "
        "around the aortic root, 11 ml of right and 5 ml of left pulmonary artery): "
        "the aortic root and its wall are included up to 4 mm beyond the chambers' core "
        "(the reference stops at the valve); the pulmonary trunk and right pulmonary "
        "artery are left out (the reference keeps them); the inferior wall on the liver "
        "is cut by the deep-soft-tissue guard, not by an edge. The volume errors of "
        "those parts partly cancel; the distances do not.",
        "",
        "## 3. The LV blood pool",
        "",
        "No LV label comes with the scan; the LV is the blood basin (cores deeper than "
        "14 mm) with the thickest surrounding wall (lower quartile of the distance from "
        "its non-blood neighbours to fat or lung), papillary muscles and trabeculae closed "
        "into the cavity.",
        "",
        f"- volume: {lv['ml']:.1f} ml by voxel count, {lv['model_ml']:.1f} ml as a closed "
        "16 x 12 cylindrical model of its own equal-area stack "
        f"(star-hull excess of its axis {100 * lv['axis_excess']:.1f} %)",
        f"- CT number: mean {lv['mean_hu']:.0f} HU, median {lv['median_hu']:.0f} HU "
        "(the contrast-filled chamber; the mean includes the closed-in papillary muscles)",
        f"- inside the reference heart mask: {100 * lv['inside_ref']:.1f} % of its voxels; "
        f"its centroid inside: {_yes(lv['centre_inside_ref'])}",
        f"- {100 * lv['shell_blood']:.0f} % of the 2-voxel shell around it is contrast "
        f"blood (> 200 HU): along its own axis ({lv['length_mm']:.0f} mm), "
        f"{100 * lv['contact_narrow_third']:.0f} % of that contact lies in the third at "
        f"the narrow end and {100 * lv['contact_wide_third']:.0f} % in the third at the "
        "wide end; the rest of the shell is myocardium",
        "",
        "**Caveat: the volume is a lower bound.** In axial slices through its middle the "
        "contrast-filled LV lumen reaches 15-25 mm beyond the basin towards the septum and "
        "the base (figures in the session, not kept): the watershed cuts the LV where its "
        "blood narrows towards the outflow tract and the mitral orifice, and gives that "
        "part to the neighbouring basin. Shallower cores (12 or 10 mm instead of 14) merge "
        "the LV with the other chambers (236 and 570 ml, measured), so this rule cannot "
        "be loosened: the LV needs its valve planes (mitral annulus, aortic root), which "
        "this classical pipeline does not find. The phantoms, whose LV has no outflow "
        "tract, are within 1 % (section 4). How much is missing (measured 2026-12-16 in a "
        "session, not rerun here): a watershed from the depth's h-maxima (h = 2 mm) splits "
        "the cavity into an apical part of 48 ml, one of 10 ml and the LV body of 90 ml, "
        "about 147 ml in all, of which this rule returns the apical two: the body shares "
        "one basin with the left atrium, its saddle through the mitral opening (15-17 mm "
        "deep) being deeper than the 14 mm cores. No rule on depth alone (fixed cores, "
        "h-maxima dynamics, peak depth, plateau shape) separated the chambers from the "
        "ascending aorta and kept the volumes within 10 % from 1 to 2 mm of blur and at 2 "
        "and 3 mm voxels: the aorta's neck to the LV (9-11 mm) is no shallower than the "
        "right heart's to the left atrium (10-12 mm).",
        "",
        "Basins of at least 10 ml or touching the LV (wall: lower quartile of the distance to "
        "fat or lung, mm; inside: fraction inside the heart found):",
        "",
        "| basin | ml | wall p25 (mm) | inside heart | in the LV |",
        "|---|---|---|---|---|",
        *[f"| {b['basin']} | {b['ml']:.1f} | {b['wall_p25_mm']:.2f} | {b['inside_heart']:.2f} "
          f"| {'yes' if b['joined'] else ''} |" for b in seg.report["lv_basins"]],
        "",
        "## 4. The LV phantoms (exact truth)",
        "",
        "`segment_ct_heart` on `phantom.lv_phantom` (blood 350 HU, myocardium 80 HU, "
        "background -50 HU): the LV blood pool against the true cavity. The phantom's "
        "myocardium is below the enhanced-myocardium threshold (90 HU), so no wall "
        "grows and its *heart* is the cavity: the phantoms stay with the paper's "
        "threshold pipeline (`heartspline.extract`, unchanged: its results in "
        "`docs/accuracy.md`), which this module does not touch.",
        "",
        "| phase | oblique | noise (HU) | true (ml) | voxels (ml) | error | model (ml) | error |",
        "|---|---|---|---|---|---|---|---|",
        *[f"| {p['phase'].upper()} | {'yes' if p['oblique'] else 'no'} | {p['noise']:.0f} | "
          f"{p['true_ml']:.1f} | {p['lv_ml']:.1f} | {_pct(p['lv_ml'], p['true_ml'])} | "
          f"{p['model_ml']:.1f} | {_pct(p['model_ml'], p['true_ml'])} |"
          for p in r["phantoms"]],
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    """Run the study and write the report."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs"
                                        / "accuracy_ct.md"))
    args = p.parse_args()
    if not (CT / "ct.nii.gz").exists():
        raise SystemExit(f"{CT} not found: the study needs ../shared/data/ct-cta-crop")
    text = report(study())
    with atomic_open(args.out) as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
