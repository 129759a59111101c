"""The biv-me guide points: LV endo- and epicardium fitted on the apex -> mitral valve axis.

biv-me's own fitted meshes (valves capped) give 179.0 ml at ED (frame 24) and 72.0 ml at
ES (frame 9). The guide points are five (ED) or four (ES) short-axis contours; the top
one lies 12 mm (ED) below the mitral valve, so the SAX points alone miss the base, and
placing the base ring in the valve plane (``z_base``) restores it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import heartspline as hs
from heartspline.fitting import distance, residual_summary


def _frame(shared_data: Path, frame_id: int):
    gp = hs.read(shared_data / "bivme-patient1" / "guidepoints" / f"GPFile_{frame_id:03d}.txt")
    axis = gp.long_axis()
    valve_mm = float(((gp.mitral_valve - axis.origin) @ axis.axis).mean())
    return gp, axis, valve_mm


def test_ed_endocardium_and_epicardium(shared_data: Path) -> None:
    gp, axis, valve_mm = _frame(shared_data, 24)
    endo_pts = gp.lv_points("endo")
    endo = hs.fit_points(endo_pts, frame=axis)
    rms = residual_summary(distance(endo, endo_pts))["rms_mm"]
    assert rms < 0.3  # measured 0.22 mm
    sax_only = hs.measure(endo)["volume_ml"]
    assert 0.65 * 179.0 < sax_only < 179.0  # measured 134.8 ml: the base is missing
    capped = hs.fit_points(endo_pts, frame=axis, z_base=valve_mm)
    v_endo = hs.measure(capped)["volume_ml"]
    assert v_endo == pytest.approx(179.0, rel=0.08)  # measured 189.5 ml (+5.9 %)
    epi = hs.fit_points(gp.lv_points("epi"), frame=axis, z_base=valve_mm)
    v_epi = hs.measure(epi)["volume_ml"]
    assert 1.3 < v_epi / v_endo < 1.9  # measured 306.0 ml; 122 g of myocardium
    assert 80.0 < hs.lv_mass(capped, epi) < 200.0


def test_es_endocardium_with_the_valve_plane(shared_data: Path) -> None:
    gp, axis, valve_mm = _frame(shared_data, 9)
    pts = gp.lv_points("endo")  # 111 points: a smaller net than the default
    model = hs.fit_points(pts, n_ctrl=(10, 8), frame=axis, z_base=valve_mm)
    assert residual_summary(distance(model, pts))["rms_mm"] < 0.35  # measured 0.26 mm
    assert hs.measure(model)["volume_ml"] == pytest.approx(72.0, rel=0.12)  # 78.6 ml


def test_the_lv_epicardium_includes_the_septum(shared_data: Path) -> None:
    gp, axis, _ = _frame(shared_data, 24)
    free_wall = gp.of_type("SAX_LV_EPICARDIAL")
    both = gp.lv_points("epi")
    assert len(both) == len(free_wall) + len(gp.of_type("SAX_RV_SEPTUM"))
    # about the long axis, the free wall alone leaves the septal sector empty
    local = axis.to_local(free_wall)
    theta = np.sort(np.arctan2(local[:, 1], local[:, 0]))
    assert np.degrees(np.diff(np.r_[theta, theta[0] + 2 * np.pi]).max()) > 60.0
