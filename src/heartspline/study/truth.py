"""A phantom's exact truth beside a study: find its ``truth.json``, compare every number.

``heartspline phantom`` writes ``truth.json`` beside the images it makes; a study of such
an input reports its errors against it (``metrics["truth"]``, the report's truth column).

A ``truth.json`` that is not what the phantom writes (a list, a volume of zero, missing or
in text) is left out with a warning, value by value, never an error: it is an optional
side-car that only adds a comparison, and the study's own numbers do not depend on it, so
refusing the study would lose a valid result, while ignoring it silently would hide that
the comparison is missing.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["find_truth", "truth_by_metric", "truth_errors"]


def find_truth(source: Any) -> dict[str, Any] | None:
    """The ``truth.json`` written beside an image by ``heartspline phantom``, if any.

    Looks in the folder ``source`` names (a DICOM or bitmap folder) and in the folder
    holding it (a NIfTI file); for a Volume, ``source`` is its ``meta["source"]``.
    Returns ``None`` when neither holds a ``truth.json``, or when it is not a JSON object
    with a ``surfaces`` mapping (with a warning). Values that are not positive numbers
    (``volume_ml``, ``lateral_area_cm2``, ``lv_mass_g``) are left out with a warning, and a
    surface without a usable ``volume_ml`` with them.
    """
    meta = getattr(source, "meta", None)
    src = meta.get("source") if isinstance(meta, dict) else source
    if not src:
        return None
    path = Path(str(src))
    for candidate in (path / "truth.json", path.parent / "truth.json"):
        if candidate.is_file():
            return _checked(candidate)
    return None


def _ignored(path: Path, what: str) -> None:
    warnings.warn(f"{path}: {what}; the comparison with the phantom's truth leaves it out "
                  "(the study's own numbers do not depend on it)", stacklevel=3)


def _checked(path: Path) -> dict[str, Any] | None:
    """A truth.json with every value checked; what cannot be used is left out, with a warning."""
    try:
        truth = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, RecursionError, ValueError) as exc:
        _ignored(path, f"not readable JSON ({exc})")
        return None
    surfaces = truth.get("surfaces", {}) if isinstance(truth, dict) else None
    if not isinstance(surfaces, dict):
        _ignored(path, f"holds {type(truth).__name__ if surfaces is None else 'surfaces as '}"
                 f"{'' if surfaces is None else type(surfaces).__name__}; expected a JSON "
                 "object with a 'surfaces' mapping (name -> volume_ml, lateral_area_cm2)")
        return None
    kept: dict[str, Any] = {}
    for name, vals in surfaces.items():
        volume = _positive(vals.get("volume_ml")) if isinstance(vals, dict) else None
        if volume is None:
            got = (("no volume_ml" if "volume_ml" not in vals else
                    f"volume_ml {vals['volume_ml']!r}") if isinstance(vals, dict)
                   else f"the value {vals!r}")
            _ignored(path, f"surface {name!r} has {got}; expected volume_ml, a positive "
                     "number (ml)")
            continue
        kept[name] = dict(vals)
        area = vals.get("lateral_area_cm2")
        if area is not None and _positive(area) is None:
            _ignored(path, f"surface {name!r} has lateral_area_cm2 {area!r}; expected a "
                     "positive number (cm2)")
            del kept[name]["lateral_area_cm2"]
    out = {**truth, "surfaces": kept}
    if "lv_mass_g" in truth and _positive(truth["lv_mass_g"]) is None:
        _ignored(path, f"lv_mass_g is {truth['lv_mass_g']!r}; expected a positive number (g)")
        del out["lv_mass_g"]
    return out


def _positive(value: Any) -> float | None:
    """``value`` as a float if it is a finite positive number (not a boolean), else None."""
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    return float(value) if ok and math.isfinite(value) and value > 0 else None


def truth_errors(metrics: Mapping[str, Any], truth: Mapping[str, Any]) -> dict[str, Any]:
    """Relative errors of each surface's volume and area against a phantom's truth."""
    out: dict[str, Any] = {}
    for name, vals in metrics["surfaces"].items():
        t = truth.get("surfaces", {}).get(name)
        if not isinstance(t, Mapping) or _positive(t.get("volume_ml")) is None:
            continue
        area = _positive(t.get("lateral_area_cm2"))
        out[name] = {
            "volume_ml": t["volume_ml"],
            "volume_error_pct": 100 * (vals["volume_ml"] / t["volume_ml"] - 1),
            "lateral_area_cm2": area,
            "area_error_pct": (100 * (vals["surface_area_cm2"] / area - 1) if area else None),
        }
    mass = _positive(truth.get("lv_mass_g"))
    if "lv_mass_g" in metrics and mass is not None:
        out["lv_mass_g"] = mass
        out["lv_mass_error_pct"] = 100 * (metrics["lv_mass_g"] / mass - 1)
    return out


def truth_by_metric(metrics: Mapping[str, Any], truth: Mapping[str, Any]) -> dict[str, float]:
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
