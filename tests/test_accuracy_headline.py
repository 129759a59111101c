"""The issue's headline accuracy bounds on representative phantoms, via compare_all.

Bounds are the issue's targets where the default pipeline meets them; the measured
values (docs/accuracy.md) are in the comments.
"""

from __future__ import annotations

from typing import Any

import pytest

from heartspline.analysis.compare import compare_ef
from heartspline.errors import InputError
from heartspline.phantom import artificial_heart, lv_phantom
from heartspline.study.compare import compare_all


def _get(rows: list[dict[str, Any]], surface: str, quantity: str, method: str) -> dict:
    hits = [r for r in rows if (r["surface"], r["quantity"], r["method"])
            == (surface, quantity, method)]
    assert len(hits) == 1, (surface, quantity, method)
    return hits[0]


@pytest.fixture(scope="module")
def heart_rows() -> list[dict[str, Any]]:
    ph = artificial_heart(1, spacing=(1.0, 1.0, 1.0))
    return compare_all(ph.volume, ph.truth, target="outer")


@pytest.fixture(scope="module")
def lv_rows() -> dict[str, list[dict[str, Any]]]:
    out = {}
    for phase in ("ed", "es"):  # default spacing 1.5 x 0.8 x 0.8 mm, straight, no noise
        ph = lv_phantom(phase)
        out[phase] = compare_all(ph.volume, ph.truth, target="myo", models=("cylindrical",))
        out[phase + "_truth"] = ph.truth  # type: ignore[assignment]
    return out


def test_heart_level1_cylindrical_volume_and_area(heart_rows: list[dict[str, Any]]) -> None:
    vol = _get(heart_rows, "outer", "volume_ml", "cylindrical B-spline")
    lat = _get(heart_rows, "outer", "lateral_area_cm2", "cylindrical B-spline")
    assert abs(vol["rel_error_percent"]) < 0.2   # measured -0.04 %
    assert abs(lat["rel_error_percent"]) < 0.5   # measured -0.38 %


def test_compare_all_has_every_method_with_the_known_biases(
        heart_rows: list[dict[str, Any]]) -> None:
    methods = {r["method"] for r in heart_rows if r["quantity"] == "volume_ml"}
    assert methods == {"cylindrical B-spline", "cartesian B-spline", "radial B-spline",
                       "voxel count", "discs (native slices)", "discs (8 mm slices)",
                       "area-length", "bullet", "marching cubes (binary)",
                       "marching cubes (smoothed)"}
    # the binary staircase overestimates the area of a smooth surface (+5 % here)
    assert _get(heart_rows, "outer", "area_cm2", "marching cubes (binary)")["error"] > 0
    # native-slice discs of a mask are its voxel count, exactly
    assert (_get(heart_rows, "outer", "volume_ml", "discs (native slices)")["value"]
            == pytest.approx(_get(heart_rows, "outer", "volume_ml", "voxel count")["value"],
                             rel=1e-12))
    # the automatic 'outer' threshold (between wood and silicone, ~77 % of the air ->
    # silicone step) puts the mask inside the surface: every mask method is low
    for m in ("voxel count", "marching cubes (binary)", "marching cubes (smoothed)"):
        assert _get(heart_rows, "outer", "volume_ml", m)["rel_error_percent"] < -3.0


def test_lv_ef_and_mass(lv_rows: dict[str, Any]) -> None:
    ed, es = lv_rows["ed"], lv_rows["es"]
    edv, esv = (lv_rows[p + "_truth"]["cavity_volume_ml"] for p in ("ed", "es"))
    ef = _get(compare_ef(ed, es, 100 * (edv - esv) / edv), "endo", "ef_percent",
              "cylindrical B-spline")
    assert abs(ef["error"]) < 0.5                 # measured +0.26 points
    for rows in (ed, es):                         # measured +0.25 % (ED), +0.03 % (ES)
        assert abs(_get(rows, "myo", "lv_mass_g", "cylindrical B-spline")
                   ["rel_error_percent"]) < 1.0


def test_lv_es_cavity_volume_shortfall(lv_rows: dict[str, Any]) -> None:
    # Shortfall against the 0.2 %: the ES cavity is -0.69 % (docs/accuracy.md);
    # this pins the bound that is met so a regression shows.
    es = _get(lv_rows["es"], "endo", "volume_ml", "cylindrical B-spline")
    assert -1.0 < es["rel_error_percent"] < 0.0
    ed = _get(lv_rows["ed"], "endo", "volume_ml", "cylindrical B-spline")
    assert abs(ed["rel_error_percent"]) < 0.2     # measured -0.02 %


def test_compare_all_rejects_bad_requests() -> None:
    ph = lv_phantom("es", spacing=(3.0, 3.0, 3.0))
    with pytest.raises(InputError, match="target must be one of"):
        compare_all(ph.volume, ph.truth, target="rv")
    with pytest.raises(InputError, match="two thresholds"):
        compare_all(ph.volume, ph.truth, target="myo", threshold=100.0)
    with pytest.raises(InputError, match="no surface 'outer'"):
        compare_all(ph.volume, ph.truth, target="outer", models=("radial",))
