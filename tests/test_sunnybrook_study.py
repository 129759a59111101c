"""The model's numbers on the Sunnybrook expert contours, and the image pipeline on its MRI.

The numbers asserted are those reported in docs/accuracy_sunnybrook.md (written by
bench/sunnybrook_study.py, whose functions these tests run). Reference figures (data
README, disc summation of the expert polygons): EDV 191.3 ml, ESV 141.3 ml, EF 26.2 %,
mass 116.7 g.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CASE = ROOT / ".." / "shared" / "data" / "sunnybrook-SC-HF-I-1"


@pytest.fixture(scope="module")
def study():
    if not (CASE / "contours").is_dir():
        pytest.skip(f"real data not found at {CASE.resolve()} (see shared/data/README.md)")
    spec = importlib.util.spec_from_file_location("sunnybrook_study",
                                                  ROOT / "bench" / "sunnybrook_study.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod          # dataclasses look their module up there
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def case(study):
    return study.read_sunnybrook(CASE)


@pytest.fixture(scope="module")
def contours(study, case):
    return study.contour_study(case, decompose_surfaces=("ed_endo", "ed_epi"))


def test_disc_summation_matches_the_readme(contours):
    d = contours["disc"]
    assert d["ed_endo"] == pytest.approx(191.3, abs=0.1)
    assert d["es_endo"] == pytest.approx(141.3, abs=0.1)
    assert d["ef_pct"] == pytest.approx(26.2, abs=0.1)
    assert d["mass_g"] == pytest.approx(116.7, abs=0.1)


@pytest.mark.parametrize("kind, edv, esv, ef, mass", [
    ("cylindrical", 181.5, 136.5, 24.8, 111.5),
    ("cartesian", 181.4, 136.4, 24.8, 111.5),
])
def test_models_on_the_expert_contours_give_the_reported_numbers(contours, kind, edv, esv, ef,
                                                                  mass):
    m, d = contours["models"][kind], contours["disc"]
    assert m["ed_endo"] == pytest.approx(edv, abs=0.5)
    assert m["es_endo"] == pytest.approx(esv, abs=0.5)
    assert m["ef_pct"] == pytest.approx(ef, abs=0.3)
    assert m["mass_g"] == pytest.approx(mass, abs=0.6)
    # the model's own (surface) volumes against the discs: 3-6 % lower (the basal half
    # slab), EF within 2 points, mass within 6 %; the slab convention, which counts the
    # half slabs as the discs do, is within 1 % and 1 point (tests/test_study_real.py)
    assert -0.06 < m["ed_endo"] / d["ed_endo"] - 1 < -0.03
    assert -0.045 < m["es_endo"] / d["es_endo"] - 1 < -0.02
    assert abs(m["ef_pct"] - d["ef_pct"]) < 2.0
    assert abs(m["mass_g"] / d["mass_g"] - 1) < 0.06
    assert max(m["rms_mm"].values()) < 0.35          # the fit passes within a third of a mm


@pytest.mark.parametrize("kind", ["cylindrical", "cartesian"])
@pytest.mark.parametrize("surface", ["ed_endo", "ed_epi"])
def test_the_reasons_add_up(contours, kind, surface):
    dec = contours["models"][kind]["decomposition"][surface]
    parts = dec.apex_ml + dec.base_ml + dec.fit_ml + dec.between_ml
    # the model's volume by the divergence theorem and by its section areas agree (the
    # residual is the 6-node quadrature of the 5 mm apical cap, measured 0.24-0.85 ml) ...
    assert abs(dec.closure_ml) < 1.0
    # ... so the named causes explain the difference from the discs to that residual
    assert abs(parts - (dec.model_ml - dec.disc_ml)) < 1.0
    # the model ends in the basal contour plane: the base term is the disc's half slab
    assert dec.above_ml < 0.05
    assert dec.base_ml == pytest.approx(-dec.half_slab_base_ml, abs=0.05)
    # the least-squares fit keeps the section areas at the contours (within 0.2 ml)
    assert abs(dec.fit_ml) < 0.2
    # the apex pole sits half a slice (5 mm) below the lowest contour, the rule of every
    # sparse stack: a rounded cap holds less than the half slab the discs count there
    assert dec.cap_depth_mm == pytest.approx(5.0, abs=0.01) and -2.5 < dec.apex_ml < 0.0
    # the smooth spline between 10 mm slices holds a little more than the trapezoid rule
    # (measured 0.8 ml endo, 2.6 ml epi)
    assert 0.0 < dec.between_ml < 3.0


@pytest.fixture(scope="module")
def images(study, case):
    name = study.MAIN_VARIANT
    return study.image_study(case, {name: study.VARIANTS[name]})[name]


def test_image_pipeline_at_ed_reaches_the_reported_agreement(study, images):
    ed = images[study.ED]["slices"]
    apd_mid, dice_mid = study.summary(ed, mid_only=True)   # slices 3-9 of 2-10
    assert apd_mid < 2.9 and dice_mid > 0.88               # measured 2.68 mm, 0.892
    apd_all, dice_all = study.summary(ed)
    assert apd_all < 3.8 and dice_all > 0.82               # the apical slice 10 fails
    assert all(r["model_dice"] > 0.85 for r in ed[:-1])    # every slice but the apex


def test_image_pipeline_at_es_and_the_ejection_fraction(study, images):
    apd_mid, dice_mid = study.summary(images[study.ES]["slices"], mid_only=True)
    assert apd_mid < 3.5 and dice_mid > 0.83               # measured 3.24 mm, 0.847
    assert abs(images["ef_pct"] - 26.2) < 3.0              # measured 27.1 %
    assert abs(images["ef_to_disc_base_pct"] - 26.2) < 6.0  # measured 21.8 %
    edv = images[study.ED]["volume_to_disc_base_ml"]
    assert abs(edv / 191.3 - 1) < 0.08                     # measured 181.7 ml
