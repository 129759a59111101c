"""Side-by-side errors of several measurements of one quantity against its truth.

:func:`compare_methods` tabulates values someone has already measured; :func:`truth_values`
picks a phantom's exact values; :func:`compare_ef` turns an ED and an ES table into
ejection fractions per method. Measuring one image by every method (extraction, fits,
baselines) is a study: :func:`heartspline.study.compare.compare_all`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from heartspline.errors import InputError

__all__ = ["compare_ef", "compare_methods", "rows_against_truth", "truth_values"]


def compare_methods(results: Mapping[str, float], truth: float) -> list[dict[str, Any]]:
    """Error table of several methods' values of one quantity.

    Parameters
    ----------
    results : mapping of str to float
        Method name -> its value (e.g. ``{"voxels": 95.3, "discs 10 mm": 101.2}``), in
        the unit of ``truth``.
    truth : float
        The exact value (a phantom's analytic volume, say); finite and non-zero.

    Returns
    -------
    list of dict
        One row per method, in the order given, with keys ``method``, ``value``,
        ``error`` (value - truth), ``abs_error`` and ``rel_error_percent`` (signed,
        ``100 * error / |truth|``). ``pandas.DataFrame(rows)`` makes it a table.

    Examples
    --------
    >>> compare_methods({"a": 11.0}, 10.0)[0]["rel_error_percent"]
    10.0
    """
    t = float(truth)
    if not np.isfinite(t) or t == 0.0:
        raise InputError(f"truth must be finite and non-zero to give relative errors; got "
                         f"{truth!r}")
    if len(results) == 0:
        raise InputError("compare_methods needs at least one method's result; got none")
    rows = []
    for name, value in results.items():  # one row per method
        v = float(value)
        if not np.isfinite(v):
            raise InputError(f"the value of method {name!r} is not finite ({value!r})")
        rows.append({"method": str(name), "value": v, "error": v - t,
                     "abs_error": abs(v - t), "rel_error_percent": 100.0 * (v - t) / abs(t)})
    return rows


# -- truth -----------------------------------------------------------------------------
def truth_values(truth: Mapping[str, Any], surface: str) -> dict[str, float]:
    """Exact values of one surface of a phantom's truth, keyed like ``compare_all`` rows.

    Parameters
    ----------
    truth : mapping
        A phantom's truth (``Phantom.truth`` or its ``truth.json``).
    surface : {"outer", "endo", "epi", "myo"}
        ``"myo"`` gives the LV mass alone.

    Returns
    -------
    dict
        ``volume_ml``, ``area_cm2`` (closed surface: lateral + base cap) and
        ``lateral_area_cm2`` for a surface; ``lv_mass_g`` for ``"myo"``.
    """
    if surface == "myo":
        if "lv_mass_g" not in truth:
            raise InputError(f"the truth has no lv_mass_g (keys {sorted(truth)}); mass needs "
                             "an LV phantom's truth")
        return {"lv_mass_g": float(truth["lv_mass_g"])}
    surfaces = truth.get("surfaces", {})
    if surface not in surfaces:
        raise InputError(f"the truth has no surface {surface!r} (it has {sorted(surfaces)}); "
                         "pick the target that matches the phantom")
    s = surfaces[surface]
    return {"volume_ml": float(s["volume_ml"]), "area_cm2": float(s["surface_area_cm2"]),
            "lateral_area_cm2": float(s["lateral_area_cm2"])}


def rows_against_truth(surface: str, quantity: str, values: Mapping[str, float],
                       truth: Mapping[str, float] | None) -> list[dict[str, Any]]:
    """Rows of :func:`compare_methods`, tagged with the surface and the quantity.

    Without a truth (or without this quantity in it) the rows carry values only.
    """
    if truth is not None and quantity in truth:
        rows = compare_methods(values, truth[quantity])
        t: float | None = float(truth[quantity])
    else:
        rows = [{"method": k, "value": float(v), "error": None, "abs_error": None,
                 "rel_error_percent": None} for k, v in values.items()]
        t = None
    return [{"surface": surface, "quantity": quantity, **r, "truth": t} for r in rows]


def compare_ef(ed_rows: Sequence[Mapping[str, Any]], es_rows: Sequence[Mapping[str, Any]],
               truth_ef_percent: float | None = None) -> list[dict[str, Any]]:
    """Ejection fraction of every method from its ED and ES cavity volumes.

    Parameters
    ----------
    ed_rows, es_rows : sequence of mapping
        ``heartspline.study.compare.compare_all`` rows of the ED and ES images (target
        ``"endo"`` or ``"myo"``); their ``endo`` ``volume_ml`` rows are used.
    truth_ef_percent : float, optional
        Exact EF, percent (``ed_es_pair(...).truth["ef_percent"]``).

    Returns
    -------
    list of dict
        One row per method present in both: ``surface`` ``"endo"``, ``quantity``
        ``"ef_percent"``, ``method``, ``value`` (percent), ``truth``, ``error`` in
        percentage points (value - truth), ``abs_error`` and ``rel_error_percent``.
    """
    def volumes(rows: Sequence[Mapping[str, Any]]) -> dict[str, float]:
        return {str(r["method"]): float(r["value"]) for r in rows
                if r["surface"] == "endo" and r["quantity"] == "volume_ml"}

    ed, es = volumes(ed_rows), volumes(es_rows)
    common = [k for k in ed if k in es]
    if not common:
        raise InputError("the ED and ES tables share no method with an endo volume_ml row; "
                         "run compare_all with target='endo' (or 'myo') on both phases")
    ef = {k: 100.0 * (ed[k] - es[k]) / ed[k] for k in common}
    truth = None if truth_ef_percent is None else {"ef_percent": float(truth_ef_percent)}
    return rows_against_truth("endo", "ef_percent", ef, truth)
