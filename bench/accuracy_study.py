"""Accuracy study (issue 4): every volume/area/EF/mass method on phantoms with exact truth.

Run from the repository root::

    .venv/bin/python bench/accuracy_study.py            # writes docs/accuracy.md
    .venv/bin/python bench/accuracy_study.py --quick    # a smoke run (1 seed, fewer cases)

The tables between the GENERATED markers of ``docs/accuracy.md`` are replaced; the
hand-written text around them is kept. Raw rows go to ``bench/accuracy_results.json``.

Grid (reduced from the full product to stay under ~15 min on a shared 2-core machine;
the reductions are listed in the output): artificial heart levels 1-3, straight and
tilted 30 degrees, 1 mm isotropic and 1.5 x 0.8 x 0.8 mm voxels; LV at ED and ES,
straight and oblique, 1.5 x 0.8 x 0.8 mm (the phantom's default) and 1 mm voxels;
noise 0 / 15 / 30 HU with 3 seeds on the representative cases. Each geometry is
rendered once without noise; the noisy images add ``phantom.render.add_noise`` to a
copy, which is exactly what the phantom factories do with ``noise_hu`` and ``seed``
(ES uses ``seed + 1`` as :func:`heartspline.phantom.ed_es_pair` does).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

import heartspline as hs
from heartspline.analysis.compare import compare_ef
from heartspline.analysis.regional import aha_segment
from heartspline.analysis.regional_models import regional_analysis
from heartspline.geometry import theta_of
from heartspline.phantom import Phantom, artificial_heart, lv_phantom
from heartspline.phantom.render import add_noise
from heartspline.study.compare import compare_all

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "accuracy.md"
RAW = ROOT / "bench" / "accuracy_results.json"
BEGIN, END = "<!-- BEGIN GENERATED -->", "<!-- END GENERATED -->"
ISO, ANISO = (1.0, 1.0, 1.0), (1.5, 0.8, 0.8)
SP_NAME = {ISO: "1 mm", ANISO: "1.5x0.8x0.8"}
KINDS = ("cylindrical", "cartesian", "radial")
TARGETS = {"volume_pct": 0.2, "area_pct": 0.5, "ef_points": 0.5, "mass_pct": 1.0}


def log(msg: str, t0: float) -> None:
    print(f"[{time.perf_counter() - t0:7.1f} s] {msg}", flush=True)


def noisy(ph: Phantom, noise_hu: float, seed: int) -> Phantom:
    """The phantom with the factory's noise: same draw as ``noise_hu=..., seed=...``."""
    if noise_hu == 0:
        return ph
    data = np.array(ph.volume.data, dtype=np.float32, copy=True)
    add_noise(data, noise_hu, seed)
    return dataclasses.replace(ph, volume=dataclasses.replace(ph.volume, data=data))


def value_map(rows: list[dict[str, Any]], key: str = "rel_error_percent"
              ) -> dict[tuple[str, str, str], float]:
    return {(r["surface"], r["quantity"], r["method"]): r[key] for r in rows}


def median_rows(runs: list[list[dict[str, Any]]]) -> dict[tuple[str, str, str], float]:
    maps = [value_map(r) for r in runs]
    return {k: statistics.median(m[k] for m in maps) for k in maps[0]}


# -- diagnostics of the default fit: apex, base, extraction, net ------------------------
def fit_variants(ph: Phantom, surface: str, variants: list[tuple[int, tuple[int, int]]]
                 ) -> list[dict[str, Any]]:
    """Cylindrical fits for (n_angles, n_ctrl) variants, with ends and cap diagnostics."""
    t = ph.truth["surfaces"][surface]
    out = []
    stacks: dict[int, Any] = {}
    for n_angles, n_ctrl in variants:  # one extraction per ray count
        if n_angles not in stacks:
            stacks[n_angles] = hs.extract(ph.volume, surface, n_angles=n_angles)
        st = stacks[n_angles]
        m = hs.measure(hs.fit(st, "cylindrical", n_ctrl=n_ctrl))
        out.append({"n_angles": n_angles, "n_ctrl": list(n_ctrl),
                    "volume_pct": 100 * (m["volume_ml"] / t["volume_ml"] - 1),
                    "lateral_pct": 100 * (m["surface_area_cm2"] / t["lateral_area_cm2"] - 1),
                    "closed_pct": 100 * (m["surface_area_with_cap_cm2"]
                                         / t["surface_area_cm2"] - 1),
                    "cap_pct": 100 * (m["base_area_cm2"] / t["cap_area_cm2"] - 1),
                    "length_mm": m["length_mm"] - t["height_mm"],
                    "first_slice_mm": st.meta["heights_mm"][0],
                    "last_slice_gap_mm": (st.meta["extent"]["z_base_mm"]
                                          - st.meta["heights_mm"][-1])})
    return out


# -- regional truth on the analytic LV walls -------------------------------------------
def exact_regional(ph: Phantom, n_theta: int = 256, n_z: int = 160) -> dict[str, Any]:
    """Area-weighted normal wall thickness and r^2/2 sector volumes of the analytic walls.

    Endocardial points on a (theta, z) midpoint grid of the analytic surface, normals
    from central differences of ``points(theta, z)``, thickness by bisection on the
    epicardium's ``signed_radial_distance`` along the ray; segment volumes by Gauss
    quadrature of ``r^2 / 2`` over each segment's (theta, z) rectangle.
    """
    endo, epi = ph.surfaces["endo"], ph.surfaces["epi"]
    za, zb = endo.z_apex, endo.z_base
    th = (np.arange(n_theta) + 0.5) / n_theta * 2 * np.pi
    zz = za + (np.arange(n_z) + 0.5) / n_z * (zb - za)
    tt, zg = np.meshgrid(th, zz, indexing="ij")
    eps = 1e-5
    p = endo.points(tt, zg).reshape(-1, 3)
    pt = (endo.points(tt + eps, zg) - endo.points(tt - eps, zg)).reshape(-1, 3) / (2 * eps)
    zp, zm = np.minimum(zg + eps, zb), np.maximum(zg - eps, za)
    pz = (endo.points(tt, zp) - endo.points(tt, zm)).reshape(-1, 3) / (zp - zm).reshape(-1, 1)
    n = np.cross(pt, pz)
    area = np.linalg.norm(n, axis=1)
    n /= area[:, None]
    lo, hi = np.zeros(len(p)), np.full(len(p), 40.0)
    for _ in range(50):  # bisection along the rays, vectorised
        mid = 0.5 * (lo + hi)
        inside = epi.signed_radial_distance(p + mid[:, None] * n) < 0
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    t = 0.5 * (lo + hi)
    exits = epi.frame.to_local(p + t[:, None] * n)[:, 2] >= epi.z_base - 1e-6
    t[exits] = np.nan  # left through the open base
    seg = aha_segment(tt.ravel(), (zg.ravel() - za) / (zb - za)) - 1
    ok = np.isfinite(t)
    w = np.bincount(seg[ok], weights=area[ok], minlength=17)
    mean = np.bincount(seg[ok], weights=area[ok] * t[ok], minlength=17) / w
    # sector volumes: theta borders of the rings and height thirds, Gauss on each rectangle
    xg, wg = np.polynomial.legendre.leggauss(24)
    vols = np.zeros(17)
    f = 0.1
    bands = [(0.0, f)] + [(f + k * (1 - f) / 3, f + (k + 1) * (1 - f) / 3) for k in range(3)]
    for (h0, h1) in bands:  # four height bands
        z_lo, z_hi = za + h0 * (zb - za), za + h1 * (zb - za)
        zq = 0.5 * (z_hi - z_lo) * xg + 0.5 * (z_hi + z_lo)
        wz = 0.5 * (z_hi - z_lo) * wg
        borders = np.sort(np.mod(np.concatenate([-np.arange(6) * np.pi / 3,
                                                 -np.pi / 12 - np.arange(4) * np.pi / 2]),
                                 2 * np.pi))
        edges = np.concatenate([[0.0], borders, [2 * np.pi]])
        for a, b in itertools.pairwise(edges):  # angular sectors
            if b - a < 1e-12:
                continue
            tq = 0.5 * (b - a) * xg + 0.5 * (a + b)
            wt = 0.5 * (b - a) * wg
            T, Z = np.meshgrid(tq, zq, indexing="ij")
            r = endo.radius(T, Z)
            s = aha_segment(0.5 * (a + b), 0.5 * (h0 + h1) if h0 > 0 else 0.5 * f) - 1
            vols[int(s)] += float(np.sum(np.outer(wt, wz) * 0.5 * r * r)) / 1000.0
    return {"thickness_mean_mm": mean, "volume_ml_per_segment": vols}


def regional_case(ph: Phantom) -> dict[str, Any]:
    endo = hs.fit(hs.extract(ph.volume, "endo"), "cylindrical")
    epi = hs.fit(hs.extract(ph.volume, "epi"), "cylindrical")
    got = regional_analysis(endo, epi)
    ref = exact_regional(ph)
    # the model frame is estimated: express the RV reference angle in it as the truth's 0
    return {"fitted": {k: np.asarray(got[k]).tolist() for k in
                       ("thickness_mean_mm", "volume_ml_per_segment")},
            "exact": {k: np.asarray(v).tolist() for k, v in ref.items()},
            "volume_ml": got["volume_ml"], "segment_volume_sum_ml": got["segment_volume_sum_ml"],
            "truth_cavity_ml": ph.truth["cavity_volume_ml"],
            "frame_reference_angle_deg": float(np.degrees(theta_of(
                *ph.surfaces["endo"].frame.to_local(
                    endo.frame.origin + endo.frame.reference)[:2]))),
            "mid_wall_thickness_mm_truth": ph.truth["mid_wall_thickness_mm"]}


# -- the study -------------------------------------------------------------------------
def heart_cases(quick: bool) -> list[dict[str, Any]]:
    if quick:
        return [{"level": 1, "tilt": 0.0, "spacing": ISO, "noise": (0.0, 15.0), "seeds": 1}]
    cases = [{"level": 1, "tilt": t, "spacing": s, "noise": (0.0,), "seeds": 1}
             for t in (0.0, 30.0) for s in (ISO, ANISO)]
    cases += [{"level": lv, "tilt": t, "spacing": ISO, "noise": (0.0,), "seeds": 1}
              for lv in (2, 3) for t in (0.0, 30.0)]
    for c in cases:  # noise sweep on the paper's setting (straight, 1 mm), levels 1 and 3
        if c["tilt"] == 0.0 and c["spacing"] == ISO and c["level"] in (1, 3):
            c["noise"], c["seeds"] = (0.0, 15.0, 30.0), 3
    return cases


def lv_cases(quick: bool) -> list[dict[str, Any]]:
    if quick:
        return [{"oblique": False, "spacing": ANISO, "noise": (0.0,), "seeds": 1}]
    cases = [{"oblique": o, "spacing": s, "noise": (0.0,), "seeds": 1}
             for o in (False, True) for s in (ANISO, ISO)]
    cases[0]["noise"], cases[0]["seeds"] = (0.0, 15.0, 30.0), 3
    return cases


def run(quick: bool) -> dict[str, Any]:
    t0 = time.perf_counter()
    out: dict[str, Any] = {"heart": [], "lv": [], "variants": [], "regional": {}}
    for c in heart_cases(quick):
        ph = artificial_heart(c["level"], spacing=c["spacing"], tilt_deg=c["tilt"])
        log(f"heart level {c['level']} tilt {c['tilt']:g} {SP_NAME[c['spacing']]} rendered", t0)
        for noise in c["noise"]:
            seeds = range(c["seeds"]) if noise > 0 else range(1)
            runs = [compare_all(noisy(ph, noise, s).volume, ph.truth, target="outer")
                    for s in seeds]
            out["heart"].append({**{k: c[k] for k in ("level", "tilt")},
                                 "spacing": SP_NAME[c["spacing"]], "noise": noise,
                                 "n_seeds": len(runs), "median": median_rows(runs),
                                 "rows": runs[0]})
            log(f"  noise {noise:g} HU x {len(runs)} seeds", t0)
        if c["tilt"] == 0.0 and c["spacing"] == ISO and not quick:
            variants = [(25, (16, 12)), (25, (24, 16)), (48, (16, 12)), (48, (24, 16))]
            out["variants"].append({"case": f"heart level {c['level']}", "surface": "outer",
                                    "fits": fit_variants(ph, "outer", variants)})
            log("  fit variants", t0)
    for c in lv_cases(quick):
        phs = {p: lv_phantom(p, spacing=c["spacing"], oblique=c["oblique"]) for p in ("ed", "es")}
        geo = "oblique" if c["oblique"] else "straight"
        log(f"LV {geo} {SP_NAME[c['spacing']]} rendered", t0)
        edv, esv = phs["ed"].truth["cavity_volume_ml"], phs["es"].truth["cavity_volume_ml"]
        ef_truth = 100 * (edv - esv) / edv
        for noise in c["noise"]:
            seeds = range(c["seeds"]) if noise > 0 else range(1)
            per_phase: dict[str, list[list[dict[str, Any]]]] = {"ed": [], "es": []}
            efs = []
            for s in seeds:  # ED and ES of one seed give one EF
                ed = compare_all(noisy(phs["ed"], noise, s).volume, phs["ed"].truth, target="myo")
                es = compare_all(noisy(phs["es"], noise, s + 1).volume, phs["es"].truth,
                                 target="myo")
                per_phase["ed"].append(ed)
                per_phase["es"].append(es)
                efs.append(compare_ef(ed, es, ef_truth))
            ef_err = {r["method"]: statistics.median(
                e[i]["error"] for e in efs) for i, r in enumerate(efs[0])}
            ef_val = {r["method"]: statistics.median(
                e[i]["value"] for e in efs) for i, r in enumerate(efs[0])}
            out["lv"].append({"geometry": geo, "spacing": SP_NAME[c["spacing"]], "noise": noise,
                              "n_seeds": len(efs), "ef_truth": ef_truth, "ef_error": ef_err,
                              "ef_value": ef_val,
                              "ed": median_rows(per_phase["ed"]),
                              "es": median_rows(per_phase["es"])})
            log(f"  noise {noise:g} HU x {len(efs)} seeds", t0)
        if not c["oblique"] and c["spacing"] == ANISO and not quick:
            variants = [(25, (16, 12)), (25, (24, 16)), (48, (16, 12))]
            for p in ("ed", "es"):
                for surf in ("endo", "epi"):
                    out["variants"].append({"case": f"LV {p.upper()}", "surface": surf,
                                            "fits": fit_variants(phs[p], surf, variants)})
                out["regional"][p] = regional_case(phs[p])
            log("  fit variants and regional analysis", t0)
    out["runtime_s"] = time.perf_counter() - t0
    return out


# -- report ----------------------------------------------------------------------------
def fmt(x: float | None, nd: int = 2) -> str:
    return "—" if x is None or not np.isfinite(x) else f"{x:+.{nd}f}"


def verdict(ok: bool) -> str:
    return "met" if ok else "**not met**"


VOL_METHODS = [k + " B-spline" for k in KINDS] + [
    "voxel count", "discs (8 mm slices)", "area-length", "bullet",
    "marching cubes (binary)", "marching cubes (smoothed)"]
AREA_METHODS = [k + " B-spline" for k in KINDS] + ["marching cubes (binary)",
                                                    "marching cubes (smoothed)"]
SHORT = {"cylindrical B-spline": "cyl", "cartesian B-spline": "cart", "radial B-spline": "rad",
         "voxel count": "voxels", "discs (8 mm slices)": "discs 8 mm",
         "area-length": "area-len", "bullet": "bullet", "marching cubes (binary)": "MC bin",
         "marching cubes (smoothed)": "MC smooth"}


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)] + \
        ["| " + " | ".join(r) + " |" for r in rows]


def report(res: dict[str, Any]) -> str:
    lines = [f"Generated by `bench/accuracy_study.py` in {res['runtime_s'] / 60:.1f} min on "
             f"{platform.machine()} ({os.cpu_count()} CPUs, shared), Python "
             f"{platform.python_version()}, numpy {np.__version__}. Errors are signed "
             "(value - truth); percent of the truth unless marked points. Noisy rows are the "
             "median over the seeds shown.", ""]
    # heart volume
    lines += ["### Artificial heart: volume error (%)", ""]
    hdr = ["level", "tilt", "voxels", "noise HU", "seeds"] + [SHORT[m] for m in VOL_METHODS] + \
        ["cyl vs 0.2 %"]
    rows = []
    for c in res["heart"]:
        m = c["median"]
        vals = [m.get(("outer", "volume_ml", k)) for k in VOL_METHODS]
        rows.append([str(c["level"]), f"{c['tilt']:g}°", c["spacing"], f"{c['noise']:g}",
                     str(c["n_seeds"])] + [fmt(v) for v in vals] +
                    [verdict(abs(vals[0]) <= TARGETS["volume_pct"])])
    lines += [*table(hdr, rows), ""]
    lines += ["### Artificial heart: surface-area error (%)", "",
              "`lateral` is the heart surface without the base cap (what `measure` calls "
              "`surface_area_cm2`); `closed` adds the base cap, which is what a marching-cubes "
              "mesh measures.", ""]
    hdr = ["level", "tilt", "voxels", "noise HU", "cyl lateral", "cart lateral", "rad lateral",
           "cyl closed", "MC bin closed", "MC smooth closed", "cyl lateral vs 0.5 %"]
    rows = []
    for c in res["heart"]:
        m = c["median"]
        lat = [m.get(("outer", "lateral_area_cm2", k + " B-spline")) for k in KINDS]
        rows.append([str(c["level"]), f"{c['tilt']:g}°", c["spacing"], f"{c['noise']:g}"] +
                    [fmt(v) for v in lat] +
                    [fmt(m.get(("outer", "area_cm2", k))) for k in
                     ("cylindrical B-spline", "marching cubes (binary)",
                      "marching cubes (smoothed)")] +
                    [verdict(abs(lat[0]) <= TARGETS["area_pct"])])
    lines += [*table(hdr, rows), ""]
    # LV
    lines += ["### LV phantom: cavity (endo) and epicardial volume error (%)", ""]
    hdr = ["geometry", "voxels", "noise HU", "phase", "surface"] + \
        [SHORT[m] for m in VOL_METHODS]
    rows = []
    for c in res["lv"]:
        for p in ("ed", "es"):
            for s in ("endo", "epi"):
                rows.append([c["geometry"], c["spacing"], f"{c['noise']:g}", p.upper(), s] +
                            [fmt(c[p].get((s, "volume_ml", k))) for k in VOL_METHODS])
    lines += [*table(hdr, rows), ""]
    lines += ["### LV phantom: endocardial surface-area error (%)", ""]
    hdr = ["geometry", "voxels", "noise HU", "phase", "cyl lateral", "cyl closed",
           "MC bin closed", "MC smooth closed", "cyl lateral vs 0.5 %"]
    rows = []
    for c in res["lv"]:
        for p in ("ed", "es"):
            lat = c[p].get(("endo", "lateral_area_cm2", "cylindrical B-spline"))
            rows.append([c["geometry"], c["spacing"], f"{c['noise']:g}", p.upper(), fmt(lat)] +
                        [fmt(c[p].get(("endo", "area_cm2", k))) for k in
                         ("cylindrical B-spline", "marching cubes (binary)",
                          "marching cubes (smoothed)")] +
                        [verdict(abs(lat) <= TARGETS["area_pct"])])
    lines += [*table(hdr, rows), ""]
    lines += ["### LV phantom: mass error (%) and EF error (points)", "",
              "EF truth is 100 (EDV - ESV) / EDV of the analytic cavities "
              f"({res['lv'][0]['ef_truth']:.2f} %); the EF error of a method uses its own EDV "
              "and ESV.", ""]
    hdr = ["geometry", "voxels", "noise HU", "quantity"] + [SHORT[m] for m in VOL_METHODS] + \
        ["cyl vs target"]
    rows = []
    for c in res["lv"]:
        for p in ("ed", "es"):
            vals = [c[p].get(("myo", "lv_mass_g", k)) for k in VOL_METHODS]
            rows.append([c["geometry"], c["spacing"], f"{c['noise']:g}", f"mass {p.upper()}"] +
                        [fmt(v) for v in vals] + [verdict(abs(vals[0]) <= TARGETS["mass_pct"])])
        vals = [c["ef_error"].get(k) for k in VOL_METHODS]
        rows.append([c["geometry"], c["spacing"], f"{c['noise']:g}", "EF (points)"] +
                    [fmt(v) for v in vals] + [verdict(abs(vals[0]) <= TARGETS["ef_points"])])
    lines += [*table(hdr, rows), ""]
    # variants
    if res["variants"]:
        lines += ["### Cylindrical fit: extraction and net alternatives (no noise)", "",
                  "Diagnostics of where the error sits: `length` is the model's apex-to-base "
                  "length minus the truth (mm), `cap` the base-cap area error (%), `first "
                  "slice` the height of the lowest cast slice above the apex (mm) and `base "
                  "gap` the distance from the highest cast slice to the detected base plane "
                  "(mm): the model is extrapolated over both.", ""]
        hdr = ["case", "surface", "n_angles", "n_ctrl", "volume", "lateral area",
               "closed area", "cap", "length mm", "first slice mm", "base gap mm"]
        rows = []
        for v in res["variants"]:
            for f in v["fits"]:
                rows.append([v["case"], v["surface"], str(f["n_angles"]),
                             f"{f['n_ctrl'][0]}x{f['n_ctrl'][1]}", fmt(f["volume_pct"]),
                             fmt(f["lateral_pct"]), fmt(f["closed_pct"]), fmt(f["cap_pct"]),
                             fmt(f["length_mm"]), f"{f['first_slice_mm']:.2f}",
                             f"{f['last_slice_gap_mm']:.2f}"])
        lines += [*table(hdr, rows), ""]
    if res["regional"]:
        lines += ["### Regional (AHA 17) from the fitted cylindrical endo and epi models", "",
                  "Straight LV, 1.5 x 0.8 x 0.8 mm, no noise, RV insertion at theta = 0 of "
                  "each frame. `exact` is the analytic pair: normal thickness from the "
                  "analytic endocardium to the analytic epicardium (area-weighted), sector "
                  "volume the integral of r^2/2 over the segment's angles and heights.", ""]
        hdr = ["phase", "segment", "thickness fitted mm", "thickness exact mm",
               "volume fitted ml", "volume exact ml"]
        rows = []
        for p, r in res["regional"].items():
            for k in range(17):
                rows.append([p.upper(), str(k + 1), f"{r['fitted']['thickness_mean_mm'][k]:.2f}",
                             f"{r['exact']['thickness_mean_mm'][k]:.2f}",
                             f"{r['fitted']['volume_ml_per_segment'][k]:.2f}",
                             f"{r['exact']['volume_ml_per_segment'][k]:.2f}"])
        lines += [*table(hdr, rows), ""]
        for p, r in res["regional"].items():
            lines.append(f"{p.upper()}: 17 segment volumes sum to "
                         f"{r['segment_volume_sum_ml']:.9f} ml, model volume "
                         f"{r['volume_ml']:.9f} ml (difference "
                         f"{r['segment_volume_sum_ml'] - r['volume_ml']:.1e}); truth "
                         f"{r['truth_cavity_ml']:.3f} ml; the fitted frame's theta = 0 is "
                         f"{r['frame_reference_angle_deg']:.1f}° from the truth's.")
        lines.append("")
    return "\n".join(lines)


def write_doc(text: str) -> None:
    old = DOC.read_text() if DOC.is_file() else f"# Accuracy on phantoms\n\n{BEGIN}\n{END}\n"
    if BEGIN not in old or END not in old:
        old = old + f"\n{BEGIN}\n{END}\n"
    head, rest = old.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    new = f"{head}{BEGIN}\n{text}\n{END}{tail}"
    fd, tmp = tempfile.mkstemp(dir=DOC.parent, prefix=".accuracy.", suffix=".md")
    with os.fdopen(fd, "w") as fh:
        fh.write(new)
    os.replace(tmp, DOC)


def _jsonable(res: dict[str, Any]) -> Any:
    def conv(o: Any) -> Any:
        if isinstance(o, dict):
            return {" | ".join(k) if isinstance(k, tuple) else k: conv(v) for k, v in o.items()}
        if isinstance(o, list | tuple):
            return [conv(v) for v in o]
        if isinstance(o, np.generic):
            return o.item()
        return o
    return conv(res)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke run; does not touch the docs")
    args = ap.parse_args(argv)
    res = run(args.quick)
    text = report(res)
    if args.quick:
        print(text)
        return 0
    RAW.write_text(json.dumps(_jsonable(res), indent=1) + "\n")
    write_doc(text)
    print(f"wrote {DOC} and {RAW} in {res['runtime_s']:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
