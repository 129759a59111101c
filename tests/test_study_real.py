"""The study layer on the shared real case: the clinical set, conventions, warnings, safety."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from heartspline.cli import main
from heartspline.errors import FitError, InputError
from heartspline.geometry import ContourStack
from heartspline.study import FitOptions, run_ef, run_fit
from heartspline.study import run as study_run
from heartspline.study.metrics import MASS_AGREEMENT, mass_consistency, plausibility

ROOT = Path(__file__).resolve().parents[1]
SB = ROOT / ".." / "shared" / "data" / "sunnybrook-SC-HF-I-1"
needs_sb = pytest.mark.skipif(not SB.is_dir(), reason="../shared/data/sunnybrook-SC-HF-I-1 is "
                              "absent (the shared real data sit beside the repository)")
# ../shared/data/README.md: disc summation of the expert contours
DISCS = {"edv_ml": 191.3, "esv_ml": 141.3, "ef_percent": 26.2, "lv_mass_g": 116.7}
QUIET = FitOptions(figures=False)


@pytest.fixture(scope="module")
def sb_fit(tmp_path_factory: pytest.TempPathFactory):
    if not SB.is_dir():
        pytest.skip("../shared/data/sunnybrook-SC-HF-I-1 is absent")
    out = tmp_path_factory.mktemp("sb_fit")
    return run_fit(SB, out, QUIET), out


@needs_sb
def test_fit_of_expert_contours_states_the_slab_convention_and_matches_the_discs(sb_fit):
    result, out = sb_fit
    m = json.loads((out / "metrics.json").read_text())
    assert m["edv_ml"] == result.metrics["edv_ml"]
    assert m["surface"] == "endo" and m["cardiac_phase"] == "ED" and m["phase"] == 18
    assert m["convention"] == "slabs" and "10.0 mm" in m["convention_reason"]
    # measured: EDV 192.2 (+0.45 %), mass 118.5 g (+1.6 %)
    assert m["edv_ml"] == pytest.approx(DISCS["edv_ml"], rel=0.02)
    assert m["lv_mass_g"] == pytest.approx(DISCS["lv_mass_g"], rel=0.03)
    assert m["volume_discs_ml"] == pytest.approx(DISCS["edv_ml"], abs=0.15)
    assert m["lv_mass_discs_g"] == pytest.approx(DISCS["lv_mass_g"], abs=0.15)
    endo, epi = m["surfaces"]["endo"], m["surfaces"]["epi"]
    assert m["volume_ml"] == endo["volume_ml"] == endo["volume_slabs_ml"]
    assert m["fit_rms_mm"] == endo["fit_rms_mm"] and m["surface_area_cm2"] == endo[
        "surface_area_cm2"]
    assert endo["volume_surface_ml"] < endo["volume_slabs_ml"] < epi["volume_slabs_ml"]
    for name in ("surface.stl", "surface_endo.stl", "surface_epi.stl", "surface_endo.vtp",
                 "surface_epi.vtp", "model.json", "labelmap.nii.gz"):
        assert (out / name).is_file(), name


@needs_sb
def test_ef_from_one_contour_study_gives_the_clinical_set(tmp_path):
    m = run_ef(SB, None, tmp_path / "ef", FitOptions(height_cm=175, weight_kg=80,
                                                     heart_rate_bpm=70))
    assert (m["ed_phase"], m["es_phase"]) == (18, 7)
    assert m["convention"] == "slabs"
    # measured: EDV +0.45 %, ESV +0.9 %, EF -0.4 points, mass +1.6 %
    assert m["edv_ml"] == pytest.approx(DISCS["edv_ml"], rel=0.02)
    assert m["esv_ml"] == pytest.approx(DISCS["esv_ml"], rel=0.02)
    assert m["ef_percent"] == pytest.approx(DISCS["ef_percent"], abs=1.0)
    assert m["lv_mass_g"] == pytest.approx(DISCS["lv_mass_g"], rel=0.03)
    assert m["sv_ml"] == pytest.approx(m["edv_ml"] - m["esv_ml"])
    assert m["co_l_per_min"] == pytest.approx(m["sv_ml"] * 70 / 1000)
    bsa = np.sqrt(175 * 80 / 3600)                                      # Mosteller
    assert m["edvi_ml_m2"] == pytest.approx(m["edv_ml"] / bsa)
    assert m["lv_mass_index_g_per_m2"] == pytest.approx(m["lv_mass_g"] / bsa)
    assert m["ef_discs_percent"] == pytest.approx(DISCS["ef_percent"], abs=0.1)
    report = (tmp_path / "ef" / "report.html").read_text()
    figures = os.listdir(tmp_path / "ef" / "figures")
    assert any(f.startswith("overlays_ed") for f in figures)
    assert any(f.startswith("overlays_es") for f in figures)
    assert "edv_ml" in report and "ef_percent" in report
    assert json.loads((tmp_path / "ef" / "metrics.json").read_text())["edv_ml"] == m["edv_ml"]


@needs_sb
def test_a_failing_optional_step_is_a_warning_and_everything_else_is_written(tmp_path,
                                                                             monkeypatch):
    def broken(*_args, **_kwargs):
        raise ValueError("the model's angle does not increase monotonically")

    monkeypatch.setattr(study_run, "_regional", broken)
    result = run_fit(SB, tmp_path / "o", QUIET)
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert any(w.startswith("the AHA 17-segment analysis failed") for w in m["warnings"])
    assert m["warnings"] == result.warnings
    assert "regional" not in m and m["lv_mass_g"] > 0
    assert (tmp_path / "o" / "surface_epi.stl").is_file()


@needs_sb
def test_a_folder_of_several_cases_is_refused(tmp_path, capsys):
    for name in ("patient_a", "patient_b"):
        (tmp_path / "cohort" / name).mkdir(parents=True)
        shutil.copytree(SB / "contours", tmp_path / "cohort" / name / "contours")
        os.symlink(SB / "images", tmp_path / "cohort" / name / "images")
    code = main(["fit", str(tmp_path / "cohort"), "--out", str(tmp_path / "o"), "-q"])
    assert code == 3
    err = capsys.readouterr().err
    assert "several cases" in err and "patient_a" in err and "patient_b" in err
    assert not (tmp_path / "o" / "metrics.json").exists()


@needs_sb
def test_an_output_folder_inside_the_input_is_refused(tmp_path, capsys):
    study = tmp_path / "study"                   # a copy: the shared data are never at risk
    shutil.copytree(SB / "contours", study / "contours")
    os.symlink(SB / "images", study / "images")
    before = sorted(p.name for p in (study / "contours").iterdir())
    for out in (study / "contours" / "out", study, study / "images" / "out"):
        assert main(["fit", str(study), "--out", str(out), "-q"]) == 2
        assert "would write over or into the input" in capsys.readouterr().err
        assert not out.exists() or out == study
    assert sorted(p.name for p in (study / "contours").iterdir()) == before


def _rings(radius: float, heights: np.ndarray) -> ContourStack:
    t = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    pts = np.concatenate([np.column_stack([radius * np.cos(t), radius * np.sin(t),
                                           np.full(40, z)]) for z in heights])
    return ContourStack(pts, np.repeat(np.arange(len(heights)), 40), label="endo")


def test_a_flat_cavity_is_warned_about_against_a_naive_principal_spread():
    from heartspline.study.metrics import MIN_LV_ROUNDNESS, roundness

    tall, flat = _rings(20.0, np.arange(6) * 10.0), _rings(20.0, np.arange(6) * 1.0)
    # rings of radius r: in-plane spread r / sqrt(2); 6 heights h k: spread h sqrt(35 / 12)
    assert roundness(tall.points) == pytest.approx(1.0, abs=1e-9)
    assert roundness(flat.points) == pytest.approx(np.sqrt(35 / 12) / (20 / np.sqrt(2)),
                                                   rel=1e-9)
    assert roundness(flat.points) < MIN_LV_ROUNDNESS
    assert not [w for w in plausibility({}, {}, {"endo": tall}) if "flat" in w]
    assert [w for w in plausibility({}, {}, {"endo": flat}) if "surface is flat" in w]


def _sheared_cavity(drift_mm: float) -> ContourStack:
    """A half-spheroid cavity on 10 mm slices, each ring moved ``drift_mm`` sideways from
    the one below, its axis the slice normal (as expert contours and the active surface
    give them): a stack planned atan(drift / 10) off the LV's axis."""
    t = np.linspace(0, 2 * np.pi, 48, endpoint=False)
    z = 5.0 + 10.0 * np.arange(10)
    r = 28.0 * np.sqrt(1 - ((z - 95.0) / 95.0) ** 2)
    pts = np.concatenate([np.column_stack([rk * np.cos(t) + drift_mm * k, rk * np.sin(t),
                                           np.full(48, zk)])
                          for k, (rk, zk) in enumerate(zip(r, z, strict=True))])
    return ContourStack(pts, np.repeat(np.arange(10), 48), label="endo")


def test_a_stack_planned_far_off_the_long_axis_says_so_when_it_cannot_be_fitted():
    from heartspline.study.metrics import off_axis_warnings

    upright, tilted = _sheared_cavity(1.0), _sheared_cavity(4.7)   # 6 and 25 degrees
    assert off_axis_warnings("endo", upright) == []
    said = off_axis_warnings("endo", tilted)
    assert len(said) == 1 and "42 mm" in said[0] and "25 degrees" in said[0]
    study_run.fit_stacks({"endo": upright}, FitOptions())
    with pytest.raises(FitError, match="planned off the ventricle's long axis"):
        study_run.fit_stacks({"endo": tilted}, FitOptions())


def test_a_label_cut_by_the_field_of_view_is_warned_about():
    from heartspline.imaging.volume import Volume
    from heartspline.study.inputs import label_edge_warnings

    data = np.zeros((5, 12, 12), np.uint8)
    data[:, 3:9, 3:9] = 2                    # in every slice, the end ones too: no edge
    data[1:3, 5:7, 0:4] = 1                  # reaches column 0 on two slices
    vol = Volume(data, np.diag([1.5, 1.5, 8.0, 1.0]), labels={"endo": 1, "myo": 2})
    (line,) = label_edge_warnings(vol)
    assert line.startswith("the endo label (value 1) reaches the edge of the image on 2 of 2 "
                           "slice(s): the field of view cuts it")
    assert label_edge_warnings(vol, slice_axis=2) != []   # across columns, every slice
    iso = Volume(data, np.diag([1.5, 1.5, 1.5, 1.0]), labels={"endo": 1, "myo": 2})
    assert [w.split(" label")[0] for w in label_edge_warnings(iso)] == ["the endo", "the myo"]


@needs_sb
def test_a_label_map_whose_slice_spacing_was_lost_is_warned_about(tmp_path):
    """Sunnybrook's ED map written with 3 mm between its 10 mm slices: 56 ml, not 196."""
    from heartspline.imaging.volume import Volume
    from heartspline.imaging.writers import write_nifti
    from heartspline.io import read
    from heartspline.io.rasterize import contours_to_labelmap

    ed = contours_to_labelmap(read(SB), 18, "acdc")
    volumes = []
    for step, flat in ((10.0, False), (3.0, True)):
        affine = ed.affine.copy()
        affine[:3, 2] *= step / np.linalg.norm(affine[:3, 2])
        path = write_nifti(Volume(np.asarray(ed.data).astype(np.int16), affine,
                                  meta=dict(ed.meta)), tmp_path / f"ed_{step:g}.nii.gz")
        res = run_fit(path, tmp_path / f"out_{step:g}", FitOptions(figures=False))
        assert any("the endo surface is flat" in w for w in res.warnings) is flat
        volumes.append(res.metrics["surfaces"]["endo"]["volume_ml"])
    assert volumes[0] == pytest.approx(196.2, rel=0.01)
    assert 0.25 < volumes[1] / volumes[0] < 0.35        # the wrong number the warning flags


def test_ed_and_es_masses_that_disagree_are_warned_about():
    # within the bound, or either mass missing: nothing
    assert mass_consistency(120.0, 120.0 * (1 + MASS_AGREEMENT) - 1e-9) == []
    assert mass_consistency(120.0, None) == [] and mass_consistency(None, 140.0) == []
    more = mass_consistency(120.8, 145.8)          # the automatic Sunnybrook segmentation
    assert len(more) == 1 and "+21 %" in more[0] and "trabeculae" in more[0]
    assert "145.8 g at ES" in more[0] and "120.8 g at ED" in more[0]
    less = mass_consistency(150.0, 100.0)
    assert len(less) == 1 and "-33 %" in less[0] and "ESV too large" in less[0]


def test_an_es_cavity_beyond_the_ed_slices_is_warned_about():
    """The cavity is largest at ED: an ES slice beyond the ED stack means a missing ED one."""
    from heartspline.study.metrics import extent_consistency

    heights = np.arange(0.0, 80.0, 10.0)          # 8 slices, 10 mm apart
    assert extent_consistency(_rings(25.0, heights), _rings(20.0, heights)) == []
    # ES without its basal slice (turned atrium) is normal; within half a spacing is too
    assert extent_consistency(_rings(25.0, heights), _rings(20.0, heights[1:] + 4.0)) == []
    (line,) = extent_consistency(_rings(25.0, heights[1:]), _rings(20.0, heights))
    assert "1 slice(s) beyond" in line and "at 0.0 mm" in line and "10.0 to 70.0" in line
    assert extent_consistency(_rings(25.0, heights), np.zeros((10, 3))) == []  # points
    # in a tilted, shifted frame (the heights are taken along the ED stack's axis)
    from heartspline.geometry.frames import AxisFrame

    frame = AxisFrame(origin=[40.0, -25.0, 60.0], axis=[0.3, -0.2, 0.9])

    def tilted(radius: float, h: np.ndarray) -> ContourStack:
        st = _rings(radius, h)
        return ContourStack(frame.to_world(st.points), st.slice_index, frame, label="endo")

    assert extent_consistency(tilted(25.0, heights), tilted(20.0, heights)) == []
    assert len(extent_consistency(tilted(25.0, heights[:-1]), tilted(20.0, heights))) == 1
    rays = ContourStack(frame.to_world(_rings(20.0, heights).points), _rings(20.0, heights)
                        .slice_index, frame, label="endo", meta={"n_angles": 40})
    assert extent_consistency(tilted(25.0, heights[1:]), rays) == []  # ray planes: unchecked


@needs_sb
def test_ef_of_label_maps_whose_ed_basal_slice_is_unlabelled_says_so(tmp_path):
    """Sunnybrook's expert contours as ACDC label maps, the ED map's basal slice erased."""
    from heartspline.cli import main
    from heartspline.imaging.volume import Volume
    from heartspline.imaging.writers import write_nifti
    from heartspline.io import read
    from heartspline.io.rasterize import contours_to_labelmap

    case = read(SB)
    ed, es = (contours_to_labelmap(case, t, "acdc") for t in (18, 7))
    erased = np.asarray(ed.data).astype(np.int16)
    erased[np.flatnonzero(erased.any(axis=(1, 2)))[0]] = 0
    paths = {}
    for name, vol, data in (("ed", ed, erased), ("es", es, np.asarray(es.data))):
        paths[name] = write_nifti(Volume(data.astype(np.int16), vol.affine, meta=dict(vol.meta)),
                                  tmp_path / f"{name}.nii.gz")
    assert main(["ef", str(paths["ed"]), str(paths["es"]), "--out", str(tmp_path / "out"),
                 "--no-figures", "-q"]) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert any("beyond the ED cavity's end slices" in w for w in m["warnings"])


def test_identical_contours_and_implausible_numbers_are_warned_about():
    st = _rings(20.0, np.arange(6) * 10.0)
    notes = plausibility({"lv_mass_g": 5.0, "edv_ml": 900.0, "ef_percent": 95.0}, {},
                         {"endo": st, "epi": st})
    text = " ".join(notes)
    assert "identical" in text
    for key in ("lv_mass_g", "edv_ml", "ef_percent"):
        assert f"{key} = " in text


def test_a_thin_or_crossed_wall_is_warned_about():
    import heartspline as hs

    heights = np.arange(6) * 10.0
    endo = _rings(20.0, heights)
    models = {"endo": hs.fit(endo), "epi": hs.fit(_rings(21.0, heights))}
    notes = plausibility({}, models, {"endo": endo, "epi": _rings(21.0, heights)})
    assert any("thinner than 2 mm" in n for n in notes)
    crossed = {"endo": models["endo"], "epi": hs.fit(_rings(18.0, heights))}
    notes = plausibility({}, crossed, {"endo": endo, "epi": _rings(18.0, heights)})
    assert any("inside the endocardium" in n for n in notes)


def test_a_model_far_from_its_own_discs_and_contours_short_of_the_valve_are_warned_about():
    from dataclasses import replace

    st = _rings(20.0, np.arange(6) * 10.0)
    notes = plausibility({"surfaces": {"endo": {"volume_slabs_ml": 80.0,
                                                "volume_discs_ml": 70.0}}}, {}, {"endo": st})
    assert any("differ by +14 %" in n for n in notes)
    short = replace(st, meta={**st.meta, "mitral_valve_height_mm": 75.0})   # basal ring at 50
    notes = plausibility({}, {}, {"endo": short})
    assert any("end 25 mm below the mitral valve" in n for n in notes)
    assert plausibility({}, {}, {"endo": replace(st, meta={
        **st.meta, "mitral_valve_height_mm": 58.0})}) == []                   # within 10 mm


BIVME = ROOT / ".." / "shared" / "data" / "bivme-patient1" / "guidepoints"


@pytest.mark.skipif(not BIVME.is_dir(), reason="../shared/data/bivme-patient1 is absent")
def test_bivme_guide_points_join_the_septum_and_say_the_base_is_missing(tmp_path):
    m = run_ef(BIVME / "GPFile_024.txt", BIVME / "GPFile_009.txt", tmp_path / "ef", QUIET)
    for phase in ("ed", "es"):
        epi = m[phase]["surfaces"]["epi"]
        # with the RV septum the epicardium is closed: the model agrees with its own discs
        # (measured -0.5 % ED, -0.3 % ES; +19 % with the free wall alone)
        assert epi["volume_slabs_ml"] == pytest.approx(epi["volume_discs_ml"], rel=0.03)
    assert m["edv_ml"] == pytest.approx(m["edv_discs_ml"], rel=0.03)          # measured -2.4 %
    assert m["esv_ml"] == pytest.approx(m["esv_discs_ml"], rel=0.03)          # measured +1.2 %
    notes = " ".join(m["warnings"])
    assert "ED: the endo short-axis contours end 18 mm below the mitral valve" in notes


def test_slices_coarser_than_a_standard_cine_are_warned_with_the_ends_uncertainty():
    """18 mm apart: half a spacing of the two end sections, against the sum written out."""
    heights = np.arange(5) * 18.0
    st = _rings(20.0, heights)
    notes = [n for n in plausibility({}, {}, {"endo": st}) if "mm apart" in n]
    assert len(notes) == 1 and "18.0 mm apart" in notes[0]
    area = np.pi * 20.0 ** 2                       # the rings' sections, mm^2 (polygons: less)
    ends = 0.5 * 18.0 * 2 * area / 1e3             # 11.3 ml
    assert f"+-{ends:.0f} ml" in notes[0] and "(20 %" in notes[0]
    assert not any("mm apart" in n for n in plausibility({}, {}, {"endo": _rings(
        20.0, np.arange(8) * 10.0)}))               # a standard 10 mm stack: no warning


@pytest.mark.skipif(not BIVME.is_dir(), reason="../shared/data/bivme-patient1 is absent")
def test_ef_of_the_guide_point_cine_finds_ed_and_es_and_leaves_out_bad_frames(tmp_path):
    """biv-me's guidepoints/ folder (25 frames): ED and ES are biv-me's own frames 24 and 9,
    the figures those of the ED/ES pair of files, and the two frames whose points are two
    layers (6 and 13: the cavity jumps from 104 to 55 ml and back around them) are left
    out of the ED/ES choice with their reason, not the end of the run."""
    gp = BIVME                                     # the guidepoints/ folder
    whole = run_ef(gp, None, tmp_path / "cine", FitOptions(figures=False))
    pair = run_ef(gp / "GPFile_024.txt", gp / "GPFile_009.txt", tmp_path / "pair",
                  FitOptions(figures=False))
    assert (whole["ed_phase"], whole["es_phase"]) == (24, 9)
    for key in ("edv_ml", "esv_ml", "ef_percent"):
        assert whole[key] == pytest.approx(pair[key], rel=1e-9)
    left = [w for w in whole["warnings"] if w.startswith("left out of ED/ES")]
    assert [w.split(":")[1].strip() for w in left] == ["phase 6", "phase 13"]
    assert 6 not in whole["phases"] and len(whole["phases"]) == 23
    assert (whole["ed"]["cardiac_phase"], whole["es"]["cardiac_phase"]) == ("ED", "ES")


@pytest.mark.skipif(not BIVME.is_dir(), reason="../shared/data/bivme-patient1 is absent")
def test_a_guide_point_frame_without_its_endocardium_is_left_out(tmp_path):
    """Frame 3 without its SAX_LV_ENDOCARDIAL rows: that frame is left out, the others
    still give ED 24 and ES 9 with their cardiac phases named."""
    folder = tmp_path / "guidepoints"
    shutil.copytree(BIVME, folder)
    f3 = folder / "GPFile_003.txt"
    lines = f3.read_text().splitlines(keepends=True)
    f3.write_text("".join([lines[0]] + [ln for ln in lines[1:]
                                        if "SAX_LV_ENDOCARDIAL" not in ln]))
    m = run_ef(folder, None, tmp_path / "out", FitOptions(figures=False))
    assert (m["ed_phase"], m["es_phase"]) == (24, 9) and 3 not in m["phases"]
    assert (m["ed"]["cardiac_phase"], m["es"]["cardiac_phase"]) == ("ED", "ES")
    assert any(w.startswith("left out of ED/ES: phase 3") for w in m["warnings"])


@needs_sb
def test_ef_of_a_cine_label_map_labelled_at_ed_and_es_only(tmp_path):
    """Sunnybrook's expert contours as one 4-D UK Biobank map: ED (cavity and wall) and ES
    (cavity only, as the experts drew it) labelled, the other 18 phases empty. The map's
    phases are the labelled two, the labels are identified from the ED slices (where the
    wall is), and the figures are those of the two 3-D maps; no ES mass from a missing wall."""
    from heartspline.imaging.volume import Volume
    from heartspline.imaging.writers import write_nifti
    from heartspline.io import read
    from heartspline.io.rasterize import contours_to_labelmap

    case = read(SB)
    ed, es = (contours_to_labelmap(case, t, "ukbb") for t in (18, 7))
    cine = np.zeros((20, *ed.data.shape), np.int16)
    cine[18], cine[7] = ed.data, es.data
    src = write_nifti(Volume(cine, ed.affine, meta=dict(ed.meta)), tmp_path / "seg_sa.nii.gz")
    pair = [write_nifti(Volume(np.asarray(v.data).astype(np.int16), v.affine,
                               meta=dict(v.meta)), tmp_path / f"{n}.nii.gz")
            for n, v in (("ed", ed), ("es", es))]
    whole = run_ef(src, None, tmp_path / "cine", FitOptions(figures=False))
    two = run_ef(pair[0], pair[1], tmp_path / "pair", FitOptions(figures=False))
    assert whole["phases"] == [7, 18] and (whole["ed_phase"], whole["es_phase"]) == (18, 7)
    for key in ("edv_ml", "esv_ml", "ef_percent", "lv_mass_g"):
        assert whole[key] == pytest.approx(two[key], rel=1e-9), key
    assert "lv_mass_es_g" not in whole and whole["trigger_times_ms"] is None
    assert (whole["ed"]["cardiac_phase"], whole["es"]["cardiac_phase"]) == ("ED", "ES")
    # fit takes the map's ED (its largest cavity), not its empty phase 0
    fitted = run_fit(src, tmp_path / "fit", FitOptions(figures=False)).metrics
    assert fitted["phase"] == 18 and fitted["cardiac_phase"] == "ED"
    # a cine map labelled at one phase only is no cine: said so, as an input error
    one = np.zeros_like(cine)
    one[18] = ed.data
    with pytest.raises(InputError, match=r"at 1 phase\(s\) only"):
        run_ef(write_nifti(Volume(one, ed.affine, meta=dict(ed.meta)), tmp_path / "one.nii.gz"),
               None, tmp_path / "one", FitOptions(figures=False))



def test_a_surface_in_other_units_is_warned_about_with_the_unit_that_fits():
    from heartspline.study.metrics import unit_warnings

    assert unit_warnings("endo", 76.4) == [] and unit_warnings("outer", None) == []
    (cm,) = unit_warnings("outer", 0.0764)           # a mesh written in cm
    assert "0.0764 ml" in cm and "read in cm it would hold 76.4 ml" in cm
    assert "scale the coordinates by 10" in cm
    (m,) = unit_warnings("outer", 7.64e-8)           # in metres
    assert "read in m it would hold 76.4 ml" in m and "by 1000" in m
    (um,) = unit_warnings("outer", 7.64e10)          # in micrometres
    assert "read in um it would hold 76.4 ml" in um and "by 0.001" in um
    (far,) = unit_warnings("outer", 1e20)            # no unit brings it in: none named
    assert "read in" not in far and "reads coordinates in mm" in far
