"""A phantom's exact truth beside a study: find its ``truth.json``, compare every number.

``heartspline phantom`` writes ``truth.json`` beside the images it makes; a study of such
an input reports its errors against it (``metrics["truth"]``, the report's truth column).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

__all__ = ["find_truth", "truth_by_metric", "truth_errors"]


def find_truth(source: Any) -> dict[str, Any] | None:
    """The ``truth.json`` written beside an image by ``heartspline phantom``, if any.

    Looks in the folder ``source`` names (a DICOM or bitmap folder) and in the folder
    holding it (a NIfTI file); for a Volume, ``source`` is its ``meta["source"]``.
    Returns ``None`` when neither holds a readable ``truth.json`` with a ``surfaces``
    mapping.
    """
    meta = getattr(source, "meta", None)
    src = meta.get("source") if isinstance(meta, dict) else source
    if not src:
        return None
    path = Path(str(src))
    for candidate in (path / "truth.json", path.parent / "truth.json"):
        if candidate.is_file():
            try:
                truth = json.loads(candidate.read_text())
            except (OSError, ValueError):
                return None
            return truth if isinstance(truth, dict) and isinstance(
                truth.get("surfaces", {}), dict) else None
    return None


def _positive(value: Any) -> float | None:
    return float(value) if isinstance(value, int | float) and value > 0 else None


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
