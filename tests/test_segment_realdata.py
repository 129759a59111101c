"""The active surface on real cine MRI with no contour and no seed (issue 12, item 5).

Bounds at the measured values of ``docs/accuracy_segmentation.md`` with a small margin
(a regression guard; the issue's targets are stated there, with what falls short), from
``bench/segmentation_study.py``'s own functions. Skips when ``../shared/data`` is absent.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
sys.path.insert(0, str(ROOT / "bench"))

pytestmark = pytest.mark.skipif(not (DATA / "sunnybrook-SC-HF-I-1").is_dir(),
                                reason=f"real data not found at {DATA}")


@pytest.fixture(scope="module")
def sunnybrook():  # type: ignore[no-untyped-def]
    import segmentation_study as S

    return S.sunnybrook_study(DATA)


def test_endocardium_and_epicardium_against_the_experts(sunnybrook) -> None:  # type: ignore[no-untyped-def]
    s = sunnybrook["slices"]
    assert s["ED endo"]["apd_mm"] < 1.85 and s["ED endo"]["dice"] > 0.91  # 1.66, 0.919
    assert s["ES endo"]["apd_mm"] < 2.15 and s["ES endo"]["dice"] > 0.893  # 1.99, 0.898
    # (2.08 and 0.890 without the wall's motion: ActiveOptions.track_motion)
    assert s["ED epi"]["apd_mm"] < 1.9 and s["ED epi"]["dice"] > 0.93     # 1.71, 0.940
    assert all(v["good_share"] == 1.0 for v in s.values())


def test_clinical_figures_against_the_experts(sunnybrook) -> None:  # type: ignore[no-untyped-def]
    import segmentation_study as S

    e = sunnybrook["ef"]
    assert e["edv_ml"] == pytest.approx(S.REFERENCE["edv_ml"], rel=0.04)
    assert e["esv_ml"] == pytest.approx(S.REFERENCE["esv_ml"], rel=0.08)
    assert abs(e["ef_percent"] - S.REFERENCE["ef_pct"]) < 4.0
    assert e["lv_mass_g"] == pytest.approx(S.REFERENCE["mass_g"], rel=0.08)
    # ES: the experts' phase or its neighbour (the cavity at phases 6 and 7 differs by
    # under 1 %: 139.9 and 140.5 ml of discs)
    assert abs(e["es_phase"] - S.ES) <= 1 and (e["ed_phase"] - S.ED) % 20 in (0, 1, 2, 18, 19)


@pytest.mark.skipif(not (DATA / "bivme-patient1").is_dir(), reason="biv-me case absent")
def test_bivme_guide_points_lie_near_the_segmented_contours() -> None:
    import segmentation_study as S

    bv = S.bivme_study(DATA)
    assert bv["failed_phases"] == []
    assert bv["es_phase"] == S.BIVME_REFERENCE["es"]
    assert bv["distances"]["ED endo"]["median_mm"] < 1.5
    assert bv["distances"]["ED epi"]["median_mm"] < 2.0
    # the compacted trabeculae of ES inside the cavity (the wall's motion): 3.59 mm without
    assert bv["distances"]["ES endo"]["median_mm"] < 2.0        # 1.55
    assert bv["ef_discs_pct"] == pytest.approx(S.BIVME_REFERENCE["ef_pct"], abs=5.0)


def test_the_same_cavity_when_the_image_grid_is_mirrored_and_rescaled() -> None:
    """The method may not depend on the image's orientation or grey scale: the columns
    reversed (the affine following) and the intensities scaled by 3 give the same volumes
    within 2 %."""
    import numpy as np

    from heartspline.imaging.volume import Volume
    from heartspline.io.contours import read_sunnybrook
    from heartspline.segment.cycle import segment_cine

    vol = read_sunnybrook(DATA / "sunnybrook-SC-HF-I-1").volume
    aff = vol.affine.copy()
    aff[:3, 3] = vol.affine[:3, 3] + vol.affine[:3, 0] * (vol.shape[2] - 1)
    aff[:3, 0] = -vol.affine[:3, 0]
    mirrored = Volume(3.0 * vol.data[..., ::-1], aff, None, vol.trigger_times_ms, vol.meta)
    a, b = segment_cine(vol).report["phases"], segment_cine(mirrored).report["phases"]
    for t in (7, 18):
        assert b[t]["volume_discs_ml"] == pytest.approx(a[t]["volume_discs_ml"], rel=0.02)
    assert np.isclose(sum(p["volume_discs_ml"] for p in a.values()),
                      sum(p["volume_discs_ml"] for p in b.values()), rtol=0.02)


def test_the_cine_as_a_4d_nifti_gives_the_dicom_figures(tmp_path: Path) -> None:
    """UK Biobank's sa.nii.gz and ACDC's patientNNN_4d.nii.gz: a NIfTI cine has no modality
    tag, yet ``heartspline ef`` segments it as the DICOM series, to the same figures."""
    import json

    from heartspline.cli import main
    from heartspline.imaging.writers import write_nifti
    from heartspline.io import read

    images = DATA / "sunnybrook-SC-HF-I-1" / "images"
    nifti = write_nifti(read(images), tmp_path / "sa.nii.gz")
    figures = {}
    for name, src in (("dicom", images), ("nifti", nifti)):
        assert main(["ef", str(src), "--out", str(tmp_path / name), "--no-figures", "-q"]) == 0
        figures[name] = json.loads((tmp_path / name / "metrics.json").read_text())
    for key in ("edv_ml", "esv_ml", "ef_percent", "lv_mass_g"):
        assert figures["nifti"][key] == pytest.approx(figures["dicom"][key], rel=1e-3), key
    assert figures["nifti"]["ed_phase"] == figures["dicom"]["ed_phase"]


@pytest.mark.skipif(not (DATA / "bivme-patient1").is_dir(), reason="biv-me case absent")
@pytest.mark.parametrize("variant", ["atrial slice not acquired", "every second frame",
                                     "noise of 8 % of the bright blood"])
def test_bivme_figures_hold_on_a_study_acquired_otherwise(variant: str) -> None:
    """Studies not seen by the team differ in coverage, frame rate and noise. biv-me's cine
    without the atrial slice above its base (5 slices, not 6), at 13 frames instead of 25,
    or with noise added gives its own EDV within 3 % and EF within 3 points: before, the
    first lost the basal LV slice to the shortening rule (EDV 104 ml instead of 163), the
    second was refused (systole changes the cavity by 30 % a frame at 13 frames) and the
    third kept the atrium (EDV 211 ml)."""
    import numpy as np

    from heartspline.imaging.volume import Volume
    from heartspline.io import read
    from heartspline.segment.cycle import segment_cine

    vol = read(DATA / "bivme-patient1" / "dicoms")
    d = np.asarray(vol.data, dtype=float)
    data, times = {
        "atrial slice not acquired": (d[:, :-1], vol.trigger_times_ms),
        "every second frame": (d[::2], None),
        "noise of 8 % of the bright blood": (
            d + np.random.default_rng(0).normal(0, 0.08 * np.percentile(d, 99), d.shape),
            vol.trigger_times_ms)}[variant]

    def figures(v: Volume) -> tuple[float, float]:
        ph = segment_cine(v).report["phases"]
        vols = [p["volume_discs_ml"] for p in ph.values() if p["ok"]]
        return max(vols), 100 * (1 - min(vols) / max(vols))

    edv, ef = figures(vol)
    edv2, ef2 = figures(Volume(data, vol.affine, None, times, vol.meta))
    assert edv2 == pytest.approx(edv, rel=0.03) and abs(ef2 - ef) < 3.0


@pytest.mark.skipif(not (DATA / "bivme-patient1").is_dir(), reason="biv-me case absent")
def test_a_stack_that_misses_the_apex_keeps_its_base_at_the_base() -> None:
    """biv-me without its two apical slices: three LV slices and the atrium above them.

    At ED the atrium's pool is the smallest of the four, so the larger-pools rule took it
    for the apex and kept it: EDV 189.7 ml, more than the whole stack's 162.8, ESV 127.9
    ml, EF 32.6 % for 61.5, exit 0. The patient frame (the base towards the patient's
    right, back and head) puts the base at the atrium, whose section does not beat with
    the ventricle and is left out.
    """
    import numpy as np

    from heartspline.imaging.volume import Volume
    from heartspline.io import read
    from heartspline.segment.cycle import segment_cine

    vol = read(DATA / "bivme-patient1" / "dicoms")
    full = segment_cine(vol).report
    shift = np.eye(4)
    shift[2, 3] = 2.0                          # the first two slices not acquired
    cut = segment_cine(Volume(np.asarray(vol.data)[:, 2:], vol.affine @ shift, None,
                              vol.trigger_times_ms, vol.meta)).report

    def edv_ef(rep: dict) -> tuple[float, float, list[int]]:  # type: ignore[type-arg]
        ok = {t: p for t, p in rep["phases"].items() if p["ok"]}
        ed = max(ok, key=lambda t: ok[t]["volume_discs_ml"])
        vols = [p["volume_discs_ml"] for p in ok.values()]
        return max(vols), 100 * (1 - min(vols) / max(vols)), ok[ed]["slices"]

    edv, ef, _ = edv_ef(full)
    edv_cut, ef_cut, slices = edv_ef(cut)
    assert sorted(slices) == [0, 1, 2]                # the atrium (slice 3) left out
    assert 0.75 * edv < edv_cut < edv                 # measured 132.1 of 156.8 ml
    assert abs(ef_cut - ef) < 6.0                     # measured 59.0 % against 62.9


def test_the_basal_slice_is_kept_when_the_image_is_softer() -> None:
    """Sunnybrook blurred by 1.5 mm in plane (a softer reconstruction; interpolating the
    pixels to half their size did the same): the basal section, open to the outflow
    tract, fell below the chain's LV-likeness bound and was lost, EDV 173.1 ml for 194.7,
    exit 0. Traced past the chain's basal end and kept because it beats with the
    ventricle, it is back."""
    import numpy as np
    from scipy import ndimage

    from heartspline.imaging.volume import Volume
    from heartspline.io import read
    from heartspline.segment.cycle import segment_cine

    vol = read(DATA / "sunnybrook-SC-HF-I-1" / "images")
    sigma = [0.0, 0.0, *(1.5 / s for s in vol.spacing[1:])]
    soft = Volume(ndimage.gaussian_filter(np.asarray(vol.data, dtype=np.float32), sigma),
                  vol.affine, None, vol.trigger_times_ms, vol.meta)

    def edv(v: Volume) -> tuple[float, list[int]]:
        rep = segment_cine(v).report
        ok = {t: p for t, p in rep["phases"].items() if p["ok"]}
        ed = max(ok, key=lambda t: ok[t]["volume_discs_ml"])
        return ok[ed]["volume_discs_ml"], sorted(ok[ed]["slices"])

    (v0, s0), (v1, s1) = edv(vol), edv(soft)
    assert s1 == s0 == list(range(2, 11))
    assert v1 == pytest.approx(v0, rel=0.04)          # measured 189.3 ml against 187.3


def test_slices_moved_between_breath_holds_keep_the_cavity() -> None:
    """Sunnybrook's slices moved in plane by 3 mm, one way and the other in turn, as
    breath-holds that differ leave a stack: the rays start at each slice's own pool
    centre, so the sections keep their size (ESV +0.2 %, EF -1.2 points). From the long
    axis's crossings ESV rose by 12 % (155.0 ml for 138.4) and EF fell by 4.8 points,
    exit 0."""
    import numpy as np
    from scipy import ndimage

    from heartspline.imaging.volume import Volume
    from heartspline.io import read
    from heartspline.segment.cycle import segment_cine

    vol = read(DATA / "sunnybrook-SC-HF-I-1" / "images")
    d = np.asarray(vol.data, dtype=np.float32)
    moves = 3.0 * np.stack([(-1.0) ** np.arange(d.shape[1]), np.zeros(d.shape[1])], axis=1)
    moved = np.stack([ndimage.shift(d[:, k], (0, *(moves[k] / vol.spacing[1:])), order=1,
                                    mode="nearest") for k in range(d.shape[1])], axis=1)

    def figures(v: Volume) -> tuple[float, float, float]:
        ph = segment_cine(v).report["phases"]
        vols = [p["volume_discs_ml"] for p in ph.values() if p["ok"]]
        return max(vols), min(vols), 100 * (1 - min(vols) / max(vols))

    edv, esv, ef = figures(vol)
    edv2, esv2, ef2 = figures(Volume(moved, vol.affine, None, vol.trigger_times_ms, vol.meta))
    assert edv2 == pytest.approx(edv, rel=0.03) and esv2 == pytest.approx(esv, rel=0.05)
    assert abs(ef2 - ef) < 2.5                 # before: ESV +12 %, EF -4.8 points
