"""The clinical set of one patient: EDV, ESV, SV, EF, LV mass, indexed values, one report.

:func:`run_ef` takes an ED and an ES study, or one cine or contour study (every phase with
data: ED is the largest cavity, ES the smallest), fits every structure at both phases
with :mod:`~heartspline.study.run`, and writes ``ed/``, ``es/``, ``metrics.json`` and one
``report.html`` with the volume curve and the overlays at ED and ES.
"""

from __future__ import annotations

import warnings
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from heartspline._atomic import write_json
from heartspline.errors import FitError, InputError
from heartspline.imaging import Volume
from heartspline.segment.cycle import MAX_FAILED_SHARE, ActiveSegmentation
from heartspline.study import metrics as M
from heartspline.study.folder import output_run
from heartspline.study.inputs import cine_phases, stacks_from_input, trigger_time
from heartspline.study.options import FitOptions, validate
from heartspline.study.outputs import optional_step
from heartspline.study.progress import Progress, quiet
from heartspline.study.run import (
    Analysis,
    StudyResult,
    analyse,
    fit_stacks,
    read_study,
    write_study,
)

__all__ = ["run_ef"]

def _ef_options(data: Any, options: FitOptions) -> FitOptions:
    """An intensity image gives its blood pool for EF; labels and contours give all."""
    if isinstance(data, Volume) and not data.labels and options.target in ("auto", "outer"):
        return replace(options, target="endo")
    return options


def _cavity_key(an: Analysis) -> str | None:
    """Which surface of one analysed phase is its blood pool (None: none is).

    ``endo``; or, of a label map holding a single structure (an end-systolic map with the
    cavity only, say), that structure.
    """
    per = an.result.metrics["surfaces"]
    if "endo" in per:
        return "endo"
    if set(per) == {"outer"} and an.geometry.get("kind") == "label map":
        return "outer"
    return None


def _cavity_volume(an: Analysis, src: Any, notes: list[str] | None = None) -> float:
    """The blood pool's volume of one analysed phase (ml), or an error naming what was found.

    A label map holding a single structure gives that structure as the cavity, with a note.
    """
    key = _cavity_key(an)
    per = an.result.metrics["surfaces"]
    if key is None:
        raise InputError(f"{src}: no blood pool (endocardium) was found, so EDV/ESV cannot "
                         f"be measured; found {sorted(per)}; give contours or labels of the "
                         "LV cavity, or --target endo for an image")
    if key == "outer" and notes is not None:
        notes.append(f"{src}: the label map holds one structure; it is taken as the LV "
                     "cavity (name it with --labels endo=VALUE to say so)")
    return float(per[key]["volume_ml"])


def _refuse_chest_ct(data: Any, src: Path, options: FitOptions) -> None:
    """Refuse, before any segmentation, a chest CT whose LV pool would be found unaided.

    A multi-phase (ECG-gated) CT is judged by its first phase: its pools are as partial.
    """
    from heartspline.study.segmentation import looks_like_chest_ct

    if (isinstance(data, Volume) and not data.labels and options.method in ("auto", "active")
            and looks_like_chest_ct(data.phase(0) if data.n_phases > 1 else data)):
        raise InputError(f"{src}: the LV blood pool of a chest CT found unaided is part of "
                         "the cavity only (the watershed gives the LV body to the left "
                         "atrium: docs/accuracy_ct.md), so EDV, ESV and EF cannot be "
                         "measured from it; give LV label maps of both phases")


def _cavity_stack(an: Analysis) -> Any:
    """The data of the blood pool that :func:`_cavity_volume` measures (None if absent)."""
    key = _cavity_key(an)
    return None if key is None else an.result.stacks.get(key)


def _phase_block(an: Analysis) -> dict[str, Any]:
    m = an.result.metrics
    keys = ("phase", "cardiac_phase", "volume_ml", "volume_discs_ml", "v_endo_ml", "v_epi_ml",
            "lv_mass_g", "lv_mass_discs_g", "convention", "convention_reason")
    return {**{k: m[k] for k in keys if k in m}, "surfaces": m["surfaces"],
            **({"voxel_count_ml": m["voxel_count_ml"]} if "voxel_count_ml" in m else {})}


def _volume_curve(data: Any, src: Path, options: FitOptions, progress: Progress,
                  notes: list[str]) -> tuple[list[int], list[float], list[float]]:
    """The cavity volume of every phase of a cine input that fits, with its trigger time.

    A phase whose cavity cannot be fitted (its data two-layered, too few points) is left
    out of the ED/ES choice with a note; more than
    :data:`~heartspline.segment.cycle.MAX_FAILED_SHARE` of them end the run, as for the
    active surface's own phases. An active-surface segmentation gives its own disc volumes.

    Returns
    -------
    phases, volumes_ml, times_ms : list
        Of the phases kept, in order (times NaN where the input records none).
    """
    cavity = replace(_ef_options(data, options), target="endo", figures=False)
    phases: list[int] = []
    volumes: list[float] = []
    failed: list[tuple[int, Exception]] = []
    for t in cine_phases(data):
        if isinstance(data, ActiveSegmentation):   # its disc volumes pick ED and ES
            phases.append(t)
            volumes.append(float(data.report["phases"][t]["volume_discs_ml"]))
            continue
        progress(f"fitting the cavity at phase {t}")
        try:
            with warnings.catch_warnings():  # said again by the ED and ES analyses
                warnings.simplefilter("ignore")
                stacks, geometry = stacks_from_input(data, replace(cavity, phase=t))
                _, per = fit_stacks(stacks, cavity)
            volumes.append(_cavity_volume(Analysis(StudyResult({"surfaces": per}, {}, stacks),
                                                    geometry, None, None), src))
        except (FitError, InputError) as exc:
            failed.append((t, exc))
            continue
        phases.append(t)
    n_all = len(phases) + len(failed)
    if n_all < 2:
        raise InputError(f"{src}: the cine holds the LV cavity at {n_all} phase(s) only; "
                         "expected ED and ES at least; give ED and ES inputs instead")
    if len(failed) > MAX_FAILED_SHARE * n_all or len(phases) < 2:
        t0, first = failed[0]
        error = InputError if all(isinstance(e, InputError) for _, e in failed) else FitError
        raise error(f"{src}: the cavity could not be fitted at {len(failed)} of {n_all} "
                    f"phases (first, phase {t0}: {first}); expected a cine whose every phase "
                    "outlines the LV cavity; give ED and ES inputs of the phases that are "
                    "right")
    notes += [f"left out of ED/ES: phase {t}: {e}" for t, e in failed]
    return phases, volumes, [trigger_time(data, t) for t in phases]


def run_ef(ed_input: str | Path, es_input: str | Path | None, out_dir: str | Path,
           options: FitOptions | None = None, progress: Progress = quiet) -> dict[str, Any]:
    """The clinical set from an ED and an ES study, or from one cine or contour study.

    With two inputs each is fitted (every structure it holds) into ``out/ed`` and
    ``out/es``. With one cine input (a 4-D image or label map, or contours over several
    phases) the cavity is fitted at every phase with data (a cine MRI segmented by the
    active surface gives the disc volumes of its contours instead), ED is the largest and
    ES the smallest volume, and both are then fitted in full. Writes ``metrics.json`` with
    ``edv_ml``, ``esv_ml``, ``sv_ml``, ``ef_percent``, ``lv_mass_g`` (ED) and
    ``lv_mass_es_g`` when the myocardium is there, ``co_l_per_min`` with a heart rate,
    indexed values with height and weight, the phase numbers and trigger times, the
    volume convention and the disc-summation figures; ``report.html``; and ``run.json``
    last. The folder is locked for the run and its files appear together when all are
    written (:func:`~heartspline.study.folder.output_run`).
    """
    from heartspline.io.read import sniff
    from heartspline.study.layouts import find_layout

    options = validate(options or FitOptions())
    sources = [Path(ed_input)] + ([] if es_input is None else [Path(es_input)])
    notes: list[str] = []
    layout = (find_layout(sources[0]) if es_input is None and sources[0].is_dir()
              and sniff(sources[0]) is None else None)
    if layout is not None:  # a dataset folder (ACDC, UK Biobank, M&Ms): its label maps
        sources = layout.maps
        if not layout.image:
            options = replace(options, format="labelmap",
                              labels=options.labels or layout.labels)
        notes.append(f"{ed_input}: read {' and '.join(m.name for m in sources)} "
                     f"({layout.rule})")
    with output_run(out_dir, list(dict.fromkeys([Path(ed_input), *sources])), "ef") as stage:
        return _ef_into(sources, len(sources) == 2, stage, options, progress, notes)


def _ef_into(sources: list[Path], two: bool, out: Path, options: FitOptions,
             progress: Progress, notes: list[str]) -> dict[str, Any]:
    """Measure the clinical set and write every file of an ``ef`` run into ``out``.

    ``notes`` (how the inputs were chosen) open the run's warnings.
    """
    from heartspline.analysis.clinical import cardiac_output_l_per_min, volume_curve_summary
    from heartspline.study.present import write_ef_views

    if two:
        analysed = {}
        for label, src in zip(("ED", "ES"), sources, strict=True):
            data, caught = read_study(src, options, progress)
            _refuse_chest_ct(data, src, options)
            progress(f"fitting the {label} study")
            analysed[label] = analyse(data, src, _ef_options(data, options), progress, caught)
            notes += [f"{label}: {w}" for w in analysed[label].result.warnings]
        volumes = [_cavity_volume(analysed[k], sources[i], notes)
                   for i, k in enumerate(("ED", "ES"))]
        phases: list[int] = [0, 1]
        times: list[float] = [float("nan"), float("nan")]
    else:
        data, caught = read_study(sources[0], options, progress)
        _refuse_chest_ct(data, sources[0], options)
        notes += caught
        if isinstance(data, ActiveSegmentation):
            notes += [f"left out of ED/ES: {f}" for f in data.failures()]
        phases, volumes, times = _volume_curve(data, sources[0], options, progress, notes)
        curve = volume_curve_summary(np.asarray(volumes))
        analysed = {}
        for label, index in (("ED", curve["ed_index"]), ("ES", curve["es_index"])):
            progress(f"fitting every surface at {label} (phase {phases[index]})")
            analysed[label] = analyse(data, sources[0], replace(
                _ef_options(data, options), phase=phases[index]), progress, [])
            notes += [f"{label}: {w}" for w in analysed[label].result.warnings]
    t_known = None if any(np.isnan(times)) else np.asarray(times)
    summary = volume_curve_summary(np.asarray(volumes), t_known)
    ed, es = analysed["ED"].result.metrics, analysed["ES"].result.metrics
    metrics: dict[str, Any] = {"edv_ml": _cavity_volume(analysed["ED"], sources[0]),
                               "esv_ml": _cavity_volume(analysed["ES"], sources[-1])}
    metrics["sv_ml"] = metrics["edv_ml"] - metrics["esv_ml"]
    metrics["ef_percent"] = 100.0 * metrics["sv_ml"] / metrics["edv_ml"]
    if "lv_mass_g" in ed:
        metrics["lv_mass_g"] = ed["lv_mass_g"]
    if "lv_mass_g" in es:
        metrics["lv_mass_es_g"] = es["lv_mass_g"]
    if options.heart_rate_bpm is not None:
        metrics["heart_rate_bpm"] = options.heart_rate_bpm
        metrics["co_l_per_min"] = cardiac_output_l_per_min(metrics["sv_ml"],
                                                           options.heart_rate_bpm)
    metrics.update(M.body_indices(metrics.get("lv_mass_g"), options.height_cm,
                                  options.weight_kg, {"edv": metrics["edv_ml"],
                                                      "esv": metrics["esv_ml"],
                                                      "sv": metrics["sv_ml"]}))
    d_ed, d_es = ed.get("volume_discs_ml"), es.get("volume_discs_ml")
    if d_ed is not None and d_es is not None:
        metrics.update({"edv_discs_ml": d_ed, "esv_discs_ml": d_es,
                        "ef_discs_percent": 100.0 * (d_ed - d_es) / d_ed})
    if "lv_mass_discs_g" in ed:
        metrics["lv_mass_discs_g"] = ed["lv_mass_discs_g"]
    metrics.update({
        "convention": ed["convention"], "convention_reason": ed["convention_reason"],
        "ed_phase": phases[summary["ed_index"]] if not two else None,
        "es_phase": phases[summary["es_index"]] if not two else None,
        "ed_time_ms": summary.get("ed_time_ms"), "es_time_ms": summary.get("es_time_ms"),
        "phases": phases, "volumes_ml": volumes,
        "trigger_times_ms": None if t_known is None else t_known.tolist(),
        "inputs": {"ed_input": str(sources[0]), "es_input": str(sources[-1])},
        "ed": _phase_block(analysed["ED"]), "es": _phase_block(analysed["ES"])})
    if two and volumes[1] > volumes[0]:
        notes.append(f"the ES input's cavity ({volumes[1]:.1f} ml) is larger than the ED "
                     f"input's ({volumes[0]:.1f} ml): are the inputs swapped?")
    notes += M.plausibility({k: metrics[k] for k in ("edv_ml", "ef_percent", "lv_mass_g")
                             if k in metrics}, {}, {})
    notes += M.mass_consistency(metrics.get("lv_mass_g"), metrics.get("lv_mass_es_g"))
    notes += M.extent_consistency(*(_cavity_stack(analysed[k]) for k in ("ED", "ES")))
    for label, sub in (("ed", "ED"), ("es", "ES")):
        (out / label).mkdir()
        write_study(analysed[sub], out / label, replace(options, figures=False), progress)
    if options.figures:
        with optional_step("the ef report", notes):
            write_ef_views(out, metrics, {k: (
                {n: m for n, m in a.result.models.items() if n in a.result.stacks},
                a.result.stacks, a.volume) for k, a in analysed.items()}, options, notes,
                progress)
    metrics["warnings"] = notes
    write_json(out / "metrics.json", metrics)
    return metrics
