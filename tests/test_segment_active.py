"""The B-spline explicit active surface (heartspline.segment) against exact truth.

Polar sampling and band means against naive numpy; the spline field's projection
against a field it can represent; one evolution against a disc of known radius; the whole
cycle against the synthetic cine of :mod:`heartspline.phantom.cine`, whose section areas
are analytic; and the command line on that cine written as an MR DICOM series.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from heartspline.errors import FitError, InputError
from heartspline.imaging.volume import Volume
from heartspline.phantom.cine import cine_lv_phantom
from heartspline.segment.active import ActiveOptions, evolve_endo
from heartspline.segment.cycle import segment_cine
from heartspline.segment.field import SplineField
from heartspline.segment.polar import sample_polar


def _disc_volume(radius_mm: float, n_slices: int = 3, size: int = 96, px: float = 1.0,
                 inside: float = 300.0, outside: float = 100.0) -> Volume:
    yy, xx = (np.mgrid[:size, :size] - (size - 1) / 2) * px
    img = np.where(np.hypot(xx, yy) < radius_mm, inside, outside).astype(np.float32)
    affine = np.diag([px, px, 10.0, 1.0])
    affine[:3, 3] = [-(size - 1) / 2 * px, -(size - 1) / 2 * px, 0.0]
    return Volume(np.repeat(img[None], n_slices, axis=0), affine)


def _centres(n: int) -> np.ndarray:
    return np.column_stack([np.zeros(n), np.zeros(n), 10.0 * np.arange(n)])


def test_polar_samples_and_band_means_match_a_naive_computation() -> None:
    vol = _disc_volume(20.0)
    rng = np.random.default_rng(3)
    vol = Volume(vol.data + rng.normal(0, 5, vol.data.shape).astype(np.float32), vol.affine)
    pol = sample_polar(vol, _centres(3), [0, 1, 2], n_angles=16, max_radius_mm=30,
                       step_mm=0.5)
    # a ray along the column axis samples the image row through the centre
    row = vol.data[1, 47:49, :].mean(axis=0)          # the centre lies between rows 47, 48
    x = (np.arange(96) - 47.5)
    naive = np.interp(pol.radii_mm, x, row)
    assert np.allclose(pol.values[1, 0], naive, atol=1e-3)
    lo, hi = np.full((3, 16), 4.2), np.full((3, 16), 11.7)
    s = np.linspace(4.2, 11.7, 2001)
    ref = np.array([[np.trapezoid(np.interp(s, pol.radii_mm, pol.values[k, m]), s) / 7.5
                     for m in range(16)] for k in range(3)])
    assert np.allclose(pol.band_mean(lo, hi), ref, rtol=1e-6)
    pts = pol.points(np.full((3, 16), 20.0))
    assert np.allclose(np.linalg.norm(pts[..., :2], axis=-1), 20.0)


def test_spline_field_projection_reproduces_a_field_in_its_space() -> None:
    heights = np.arange(7) * 10.0
    fld = SplineField.on_grid(heights, 64, n_theta=12, z_spacing_mm=15.0, smoothing=0.0)
    rng = np.random.default_rng(0)
    control = rng.normal(20, 3, fld.shape)
    values = fld.values(control)
    assert np.allclose(fld.values(fld.project(values)), values, atol=1e-8)
    # periodic: the field closes on itself around the axis
    full = SplineField.on_grid(heights, 65, n_theta=12)
    assert full.basis_theta.sum(axis=1) == pytest.approx(np.ones(65))


@pytest.mark.parametrize("start", [8.0, 30.0])
def test_endocardium_evolves_onto_a_disc_from_inside_and_outside(start: float) -> None:
    vol = _disc_volume(20.0)
    pol = sample_polar(vol, _centres(3), [0, 1, 2], n_angles=32, max_radius_mm=45)
    ev = evolve_endo(pol, np.arange(3) * 10.0, np.full((3, 32), start),
                     ActiveOptions(edge_level=0.5, global_weight=0.5))
    assert ev.converged
    # the edge of a pixelated disc (1 mm pixels, bilinear): within half a pixel
    assert np.abs(ev.radius - 20.0).max() < 0.6


@pytest.fixture(scope="module")
def phantom():  # type: ignore[no-untyped-def]
    return cine_lv_phantom()


@pytest.fixture(scope="module")
def segmented(phantom):  # type: ignore[no-untyped-def]
    return segment_cine(phantom.volume)


def _disc_volumes(phases: dict) -> dict:  # type: ignore[type-arg]
    """Each phase's disc volume (ml) from a segmentation report's ``phases``."""
    return {t: p["volume_discs_ml"] for t, p in phases.items()}


def test_cycle_finds_ed_and_es_and_every_phase_passes(phantom, segmented) -> None:  # type: ignore[no-untyped-def]
    rep = segmented.report
    assert rep["failed_phases"] == []
    vols = _disc_volumes(rep["phases"])
    assert max(vols, key=vols.__getitem__) in (0, 1, len(vols) - 1)
    assert abs(min(vols, key=vols.__getitem__) - phantom.truth["es_phase"]) <= 1
    assert all(p["endo_converged"] and p["epi_converged"] for p in rep["phases"].values())


def test_cycle_volumes_and_ef_against_the_analytic_areas(phantom, segmented) -> None:  # type: ignore[no-untyped-def]
    """The endocardium sits at 15 % of the blood-muscle contrast (trabeculae inside, as
    experts draw it): on the phantom's blurred step edge that is ~1 mm outwards, so the
    cavity comes out 8-15 % large, at ED and ES alike (the EF within 3 points)."""
    rep = segmented.report["phases"]
    for t in (0, phantom.truth["es_phase"]):
        truth = phantom.endo_area_mm2[t, rep[t]["slices"]].sum() * 10.0 / 1e3
        assert 1.05 <= rep[t]["volume_discs_ml"] / truth <= 1.17
    edv, esv = rep[0]["volume_discs_ml"], rep[phantom.truth["es_phase"]]["volume_discs_ml"]
    assert 100 * (edv - esv) / edv == pytest.approx(phantom.truth["ef_percent"], abs=3.0)


def test_a_dilated_thin_walled_ventricle_beside_the_lung_keeps_its_ef() -> None:
    """A failing, dilated LV (basal radius 34 -> 31 mm, wall 5-6 mm, EF 17 %) with the lung
    behind its thin wall: the dark Otsu class holds the lung, and its mean alone put the
    edge level below the myocardium's grey, so that the endocardium sank into the wall
    over systole (ESV +27 %, EF 4 %, ES two phases early). With the myocardium's own grey
    next to the surface the cavity keeps the bias of the normal phantom at ED and ES."""
    ph = cine_lv_phantom(a_ed_mm=34.0, a_es_mm=31.0, wall_mm=20.0)
    rep = segment_cine(ph.volume).report["phases"]
    es = ph.truth["es_phase"]
    vols = _disc_volumes(rep)
    assert abs(min(vols, key=vols.__getitem__) - es) <= 1
    for t in (0, es):
        truth = ph.endo_area_mm2[t, rep[t]["slices"]].sum() * 10.0 / 1e3
        assert 1.03 <= rep[t]["volume_discs_ml"] / truth <= 1.12
    edv, esv = vols[0], vols[es]
    assert 100 * (edv - esv) / edv == pytest.approx(ph.truth["ef_percent"], abs=2.5)


def test_a_stack_planned_off_the_long_axis_keeps_its_disc_volumes(phantom, segmented) -> None:  # type: ignore[no-untyped-def]
    """The heart moved 2.7 mm across the image per 10 mm slice (the stack 15 degrees off
    the LV's axis): the in-plane sections are the untilted ones, so their discs are too.
    They were 1 / cos(15 deg) = +3.5 % large while the discs' thickness was taken along
    the tilted axis."""
    tilted = segment_cine(cine_lv_phantom(drift_mm=2.7).volume).report["phases"]
    straight = segmented.report["phases"]
    for t in (0, phantom.truth["es_phase"]):
        assert tilted[t]["volume_discs_ml"] == pytest.approx(straight[t]["volume_discs_ml"],
                                                             rel=0.015)


def test_the_infarcted_phantoms_cavity_areas_are_its_bright_pixels() -> None:
    """Noise-free at 0.25 mm pixels, ED and ES: the blood pool's pixels (above half-way
    from muscle to blood under the coil's gain, inside the ED cavity's radius, which no
    phase exceeds) plus the two papillary discs are the truth's polar integrals, to the
    pixels' own error."""
    px = 0.25
    ph = cine_lv_phantom(n_phases=2, pixel_mm=px, size=768, noise=0.0, infarct_deg=90.0)
    data = ph.volume.data
    x = (np.arange(768) - 767 / 2) * px
    gain = 0.7 + 0.6 * (x - x[0]) / (x[-1] - x[0])                 # along each row
    rho = np.hypot(x[None, :], x[:, None])
    papillary = 2 * np.pi * 2.5**2
    for t in (0, 1):                                               # ED; ES (the akinetic
        for k in (2, 5, 8):                                        # sector held wide)
            inside = rho < np.sqrt(ph.endo_area_mm2[0, k] / np.pi) + 1.0
            bright = np.count_nonzero((data[t, k] > 200.0 * gain[None, :]) & inside) * px**2
            assert bright + papillary == pytest.approx(ph.endo_area_mm2[t, k], rel=2e-3)
    normal = cine_lv_phantom(n_phases=2, noise=0.0)
    assert (ph.endo_area_mm2[0] == pytest.approx(normal.endo_area_mm2[0]))     # ED alike
    assert (ph.endo_area_mm2[1, 1:-1] > 1.05 * normal.endo_area_mm2[1, 1:-1]).all()


def test_an_infarcted_ventricle_keeps_its_ef() -> None:
    """A 90-degree akinetic sector of the wall, thinned to 4 mm, facing the lung (as
    Sunnybrook's heart-failure-with-infarct cases): ES found, EF within 3 points of the
    truth as on the normal phantom, and no warning."""
    ph = cine_lv_phantom(infarct_deg=90.0, infarct_wall_mm=4.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        rep = segment_cine(ph.volume).report
    vols = _disc_volumes(rep["phases"])
    ed, es = max(vols, key=vols.__getitem__), min(vols, key=vols.__getitem__)
    assert abs(es - ph.truth["es_phase"]) <= 1 and rep["failed_phases"] == []
    ef = 100 * (vols[ed] - vols[es]) / vols[ed]
    assert ef == pytest.approx(ph.truth["ef_percent"], abs=3.0)


def test_a_sheared_grid_keeps_its_disc_volumes(phantom, segmented) -> None:  # type: ignore[no-untyped-def]
    """The tilted stack's images on a grid sheared to hold the LV upright (each slice's
    pixels 2.7 mm across from the one before, as under a tilted CT gantry): the planes are
    still 10 mm apart along their normal, though the slice step is 10.36 mm long. With
    the step's direction taken for the planes' normal the discs were 4 % large."""
    drifted = cine_lv_phantom(drift_mm=2.7).volume
    affine = drifted.affine.copy()
    affine[0, 2] = -2.7
    sheared = Volume(drifted.data, affine, trigger_times_ms=drifted.trigger_times_ms,
                     meta=drifted.meta)
    assert sheared.spacing[0] == pytest.approx(np.hypot(10.0, 2.7))
    assert abs(sheared.plane_normal @ [0.0, 0.0, 1.0]) == pytest.approx(1.0)
    tilted = segment_cine(sheared).report["phases"]
    straight = segmented.report["phases"]
    for t in (0, phantom.truth["es_phase"]):
        assert tilted[t]["volume_discs_ml"] == pytest.approx(straight[t]["volume_discs_ml"],
                                                             rel=0.015)


@pytest.mark.parametrize("kind", [
    {"a_ed_mm": 22.0, "a_es_mm": 12.0, "wall_mm": 28.0},     # hypertrophic: EF -2.5 points
    {"a_ed_mm": 26.0, "a_es_mm": 9.0, "wall_mm": 24.0},      # hyperdynamic: EF -1.6 points
])
def test_thick_walled_and_hyperdynamic_ventricles_keep_their_ef(kind) -> None:  # type: ignore[no-untyped-def]
    """Kinds of heart beside the normal phantom (the table in
    docs/accuracy_segmentation.md): every phase passes, ES is found, and the EF is within
    3.5 points although the ES cavity (small here) takes the level's millimetre as a
    larger share than the ED one."""
    ph = cine_lv_phantom(**kind)
    rep = segment_cine(ph.volume).report
    assert rep["failed_phases"] == []
    vols = _disc_volumes(rep["phases"])
    ed, es = max(vols, key=vols.__getitem__), min(vols, key=vols.__getitem__)
    assert abs(es - ph.truth["es_phase"]) <= 1
    ef = 100 * (vols[ed] - vols[es]) / vols[ed]
    assert ef == pytest.approx(ph.truth["ef_percent"], abs=3.5)


def test_a_wall_too_thin_to_find_is_warned_about(segmented) -> None:  # type: ignore[no-untyped-def]
    """A dilated LV with a 3.4 mm wall before bright fat and the right ventricle: the edge
    level passes the wall (EDV +35 %, not handled), and the dark band the ED contour then
    encloses on a third of its rays is said; the normal phantom's contour crosses none."""
    ph = cine_lv_phantom(a_ed_mm=36.0, a_es_mm=33.0, wall_mm=16.0)
    with pytest.warns(UserWarning, match="passes a dark band on"):
        seg = segment_cine(ph.volume)
    assert seg.report["ed_rays_past_a_dark_band"] > 0.25
    assert segmented.report["ed_rays_past_a_dark_band"] < 0.05


def test_epicardium_against_the_analytic_areas(phantom, segmented) -> None:  # type: ignore[no-untyped-def]
    from heartspline.analysis.baselines import polygon_area_mm2

    for t in (0, phantom.truth["es_phase"]):
        ratio = [polygon_area_mm2(p) / phantom.epi_area_mm2[t, z]
                 for z, p in segmented.contours[(t, "epi")]]
        # every slice but the apical one (a wall of 15 mm there, the prior holds it thinner)
        assert np.all(np.abs(np.asarray(ratio[:-1]) - 1) < 0.05), ratio  # slice 0 basal


def test_a_blank_slice_at_the_end_of_the_stack_changes_nothing(phantom, segmented) -> None:  # type: ignore[no-untyped-def]
    """Padding slices of zeros (too uniform for three Otsu classes) hold no candidate."""
    data = np.concatenate([phantom.volume.data, np.zeros_like(phantom.volume.data[:, :1])],
                          axis=1)                     # one more slice, beyond the apex
    vol = Volume(data, phantom.volume.affine, None, phantom.volume.trigger_times_ms,
                 dict(phantom.volume.meta))
    blank = segment_cine(vol).report["phases"]
    for t, p in segmented.report["phases"].items():
        assert blank[t]["volume_discs_ml"] == pytest.approx(p["volume_discs_ml"], rel=0.02)


def test_a_cine_without_a_heart_is_refused() -> None:
    rng = np.random.default_rng(1)
    noise = rng.normal(100, 20, (12, 8, 64, 64)).astype(np.float32)
    vol = Volume(noise, np.diag([1.5, 1.5, 10.0, 1.0]), meta={"modality": "MR"})
    with pytest.raises((InputError, FitError), match=r"LV|blood|active surface"):
        segment_cine(vol)


def test_ef_command_on_a_cine_mri_series_without_contours(phantom, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    from heartspline.cli import main
    from heartspline.imaging.writers import write_dicom_series

    src = write_dicom_series(phantom.volume, tmp_path / "cine", modality="MR")
    out = tmp_path / "ef"
    assert main(["ef", str(src), "--out", str(out), "--no-figures", "-q"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["ed"]["surfaces"].keys() >= {"endo", "epi"}
    assert json.loads((out / "ed" / "metrics.json").read_text())["method"] == "active"
    assert m["ef_percent"] == pytest.approx(phantom.truth["ef_percent"], abs=3.0)
    assert m["edv_ml"] == pytest.approx(phantom.truth["edv_ml"], rel=0.15)
    # the paper's pipeline is still there when asked for
    assert main(["fit", str(src), "--method", "paper", "--phase", "0", "--out",
                 str(tmp_path / "paper"), "--no-figures", "-q"]) in (0, 3, 4)


def test_ef_command_on_a_cine_as_4d_nifti(phantom, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """UK Biobank's sa.nii.gz and ACDC's patientNNN_4d.nii.gz carry no modality tag."""
    from heartspline.cli import main
    from heartspline.imaging.writers import write_nifti

    src = write_nifti(phantom.volume, tmp_path / "sa.nii.gz")
    out = tmp_path / "ef"
    assert main(["ef", str(src), "--out", str(out), "--no-figures", "-q"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert json.loads((out / "ed" / "metrics.json").read_text())["method"] == "active"
    assert m["ef_percent"] == pytest.approx(phantom.truth["ef_percent"], abs=3.0)


def test_one_mri_volume_is_refused_with_what_to_give_instead(phantom, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    """ACDC's patientNNN_frameMM.nii.gz: one phase, no modality tag; the LV needs the cycle."""
    from heartspline.cli import main
    from heartspline.imaging.writers import write_nifti

    frame = write_nifti(phantom.volume.phase(0), tmp_path / "frame01.nii.gz")
    out = tmp_path / "new" / "runs" / "fit"
    assert main(["fit", str(frame), "--out", str(out), "--no-figures", "-q"]) == 3
    assert not (tmp_path / "new").exists()  # a failed first run leaves no folders behind


def test_one_mri_volume_refusal_names_the_inputs_that_work(phantom) -> None:  # type: ignore[no-untyped-def]
    from heartspline.study.options import FitOptions
    from heartspline.study.segmentation import segment_if_asked

    one = phantom.volume.phase(0)
    with pytest.raises(InputError, match=r"single phase.*4-D NIfTI.*label map.*--method paper"):
        segment_if_asked(one, FitOptions())
    # asked for, with a threshold, the paper's pipeline still gets the volume
    assert segment_if_asked(one, FitOptions(method="paper", threshold=150.0)) is one


def test_an_untagged_series_is_mri_only_without_ct_numbers(phantom) -> None:  # type: ignore[no-untyped-def]
    from heartspline.study.segmentation import is_cine_mri

    nifti = {"reader": "nifti"}  # no modality tag
    untagged = Volume(phantom.volume.data, phantom.volume.affine, meta=nifti)
    assert is_cine_mri(phantom.volume) and is_cine_mri(untagged)
    ct = np.asarray(phantom.volume.data, dtype=float) - 1000.0  # air, as in any CT
    assert not is_cine_mri(Volume(ct, phantom.volume.affine, meta=nifti))
    assert not is_cine_mri(Volume(ct, phantom.volume.affine, meta={"modality": "CT"}))
    assert not is_cine_mri(phantom.volume.phase(0))  # one volume is no cine
    # bitmaps hold display grey levels (the paper's CT slices), whatever their values
    assert not is_cine_mri(Volume(phantom.volume.data, phantom.volume.affine,
                                  meta={"reader": "bitmap"}))


@pytest.mark.parametrize(("kind", "low", "high"), [("lv-es", -0.30, 0.0), ("heart3", -0.03, 0.03)])
def test_active_surface_on_ct_phantoms_against_exact_volumes(kind: str, low: float,
                                                             high: float) -> None:
    """From the paper's extraction, on the unsmoothed image, with ray planes in the end
    margins: the ES cavity's smoothing bias (-0.69 % with the paper's pipeline alone) down
    to a third (-0.22 % measured), the heart within 0.03 % (-0.005 % measured)."""
    import heartspline as hs
    from heartspline.analysis import model_volume_ml
    from heartspline.phantom import artificial_heart, lv_phantom
    from heartspline.segment.refine import refine_stack

    ph = lv_phantom("es", noise_hu=15) if kind == "lv-es" else artificial_heart(3, noise_hu=30)
    target = "endo" if kind == "lv-es" else "outer"
    truth = ph.truth["surfaces"][target]["volume_ml"]
    paper = hs.extract(ph.volume, target, n_angles=48)
    active = refine_stack(ph.volume, paper)
    err = 100 * (model_volume_ml(hs.fit(active)) / truth - 1)
    err_paper = 100 * (model_volume_ml(hs.fit(paper)) / truth - 1)
    assert active.meta["active"]["converged"]
    assert active.n_slices > paper.n_slices             # planes added in the end margins
    assert low <= err <= high
    assert abs(err) <= abs(err_paper)


def test_fit_of_a_cine_defaults_to_ed_and_refuses_a_failed_phase(phantom, segmented,  # type: ignore[no-untyped-def]
                                                                  tmp_path: Path) -> None:
    from dataclasses import replace

    from heartspline.study.inputs import stacks_from_input
    from heartspline.study.options import FitOptions

    stacks, geometry = stacks_from_input(segmented, FitOptions())
    assert geometry["phase"] == segmented.ed_phase and geometry["method"] == "active"
    assert set(stacks) == {"endo", "epi"}
    report = {**segmented.report, "failed_phases": [3],
              "phases": {**segmented.report["phases"],
                         3: {**segmented.report["phases"][3], "ok": False,
                             "problems": ["the endocardium did not converge"]}}}
    failed = replace(segmented, report=report)
    with pytest.raises(FitError, match="failed at phase 3"):
        stacks_from_input(failed, FitOptions(phase=3))
    assert failed.failures() == ["phase 3: the endocardium did not converge"]


@pytest.mark.parametrize(("phase", "oblique"), [("ed", False), ("es", False), ("es", True)])
def test_refined_ends_lie_nearer_the_true_apex_and_base(phase: str, oblique: bool) -> None:
    import heartspline as hs
    from heartspline.phantom import lv_phantom
    from heartspline.segment.refine import refine_ends

    ph = lv_phantom(phase, oblique=oblique, noise_hu=15.0)
    stack = hs.extract(ph.volume, "endo", n_angles=48)
    ends = refine_ends(ph.volume, stack)
    assert ends is not None
    truth = ph.truth["surfaces"]["endo"]
    axis = stack.frame.axis

    def off(z: float, key: str) -> float:     # signed, along the axis, mm
        return float((stack.frame.to_world([0.0, 0.0, z]) - np.asarray(truth[key])) @ axis)

    was = stack.meta["extent"]
    # the half-level rule: within 0.16 mm of both true ends (the extraction's maximum
    # slope is 0.16-0.39 mm out at the apex on these cases)
    assert abs(off(ends["z_apex_mm"], "apex_world")) < 0.16
    assert abs(off(ends["z_base_mm"], "base_world")) < 0.12
    assert abs(off(ends["z_apex_mm"], "apex_world")) < abs(off(was["z_apex_mm"], "apex_world"))


def _slice_radii(n_phases: int = 25) -> np.ndarray:
    """Localised radii (t, 6): five LV slices beating with a volume curve, apex first."""
    t = np.arange(n_phases) / n_phases
    area = 1.0 - 0.6 * np.sin(np.pi * np.minimum(t / 0.4, 1.0)) ** 2   # systole in 0.4
    sizes = np.array([4.0, 12.0, 18.0, 22.0, 24.0])
    shortening = np.array([0.9, 0.5, 0.4, 0.3, 0.12])   # the basal LV section barely shortens
    r2 = sizes[None, :] ** 2 * (1.0 - shortening[None, :] * (1.0 - area[:, None]) / 0.6)
    return np.sqrt(r2)


def test_basal_slices_that_do_not_beat_with_the_ventricle_are_left_out() -> None:
    from heartspline.segment.cycle import MIN_SLICES, _beating

    lv = _slice_radii()
    n = len(lv)
    atrium = np.sqrt(600.0 * (1.0 + 0.3 * np.sin(2 * np.pi * np.arange(n) / n)))  # fills late
    valve = np.full(n, 20.0) + 0.05 * np.cos(np.arange(n))         # barely changing, no beat
    radii = np.column_stack([lv, valve, atrium])  # slice 5 the valve plane, 6 the atrium
    # the basal LV slice shortens by only 12 % (the apex by 90 %) and is kept: it beats
    assert _beating(np.arange(5), radii).tolist() == [0, 1, 2, 3, 4]
    assert _beating(np.arange(6), radii).tolist() == [0, 1, 2, 3, 4]
    assert _beating(np.arange(7), radii).tolist() == [0, 1, 2, 3, 4]  # both left out
    assert _beating(np.array([0, 5, 6]), radii).tolist() == [0, 5, 6]  # never fewer than 3
    assert MIN_SLICES == 3


def test_apical_slices_traced_out_of_phase_do_not_remove_the_basal_ones() -> None:
    """The reference curve is the summed area below, which the large slices carry.

    Sunnybrook with its grey levels raised to the power 0.6 localised its two apical
    sections a quarter cycle late; with the median of the normalised curves as the
    reference the basal slice then beat "out of phase", and so did the next ones: five
    of nine LV slices were left out (EDV 48.7 ml for 205).
    """
    from heartspline.segment.cycle import _beating

    lv = _slice_radii()
    n = len(lv)
    late = np.roll(lv[:, :2], n // 4, axis=0)         # the two apical sections, traced late
    junk = np.sqrt(np.roll(lv[:, 1] ** 2, n // 4) * 1.5)  # and a third one past the apex
    radii = np.column_stack([junk, late, lv[:, 2:]])
    assert _beating(np.arange(6), radii).tolist() == [0, 1, 2, 3, 4, 5]
    atrium = np.sqrt(600.0 * (1.0 + 0.3 * np.sin(2 * np.pi * np.arange(n) / n)))
    with_atrium = np.column_stack([radii, atrium])
    assert _beating(np.arange(7), with_atrium).tolist() == [0, 1, 2, 3, 4, 5]


def test_the_frame_to_frame_limit_follows_the_frame_count() -> None:
    from heartspline.segment.cycle import MAX_PHASE_CHANGE, max_phase_change

    for n in (10, 13, 16, 20, 25, 30, 50):  # EF 80 % in a third of the cycle, peak 1.5 x mean
        plain = 1.0 - 0.2 ** (1.5 / (n / 3.0))
        assert max_phase_change(n) == pytest.approx(max(plain, MAX_PHASE_CHANGE), rel=1e-12)
    assert max_phase_change(25) == pytest.approx(0.2515, abs=1e-3)
    assert max_phase_change(13) > 0.40 and max_phase_change(50) == MAX_PHASE_CHANGE


def test_the_edge_level_of_each_slice_places_its_edge() -> None:
    """A disc of 20 mm blurred by 1.5 mm: at the half level the edge is the step itself
    (the basal slice of a cine, partial volume of the valve plane); at 0.15 of the way
    from the wall it lies outside (the trabecular convention; 1.5 mm on a lone slice, 0.9
    here, where the field's smoothness along the axis ties it to the middle slice)."""
    from scipy import ndimage

    vol = _disc_volume(20.0)
    vol = Volume(ndimage.gaussian_filter(vol.data, (0, 1.5, 1.5)), vol.affine)
    pol = sample_polar(vol, _centres(3), [0, 1, 2], n_angles=32, max_radius_mm=40)
    opts = ActiveOptions(convex=False, n_theta=8)
    ev = evolve_endo(pol, 10.0 * np.arange(3), np.full((3, 32), 12.0), opts,
                     levels=(np.full(3, 300.0), np.full(3, 100.0)),
                     edge_levels=[0.15, 0.5, 0.15])
    r = ev.radius.mean(axis=1)
    assert r[1] == pytest.approx(20.0, abs=0.35)
    assert r[0] - r[1] > 0.6 and r[2] - r[1] > 0.6
    with pytest.raises(InputError, match="one level per slice"):
        evolve_endo(pol, 10.0 * np.arange(3), np.full((3, 32), 12.0), opts,
                    edge_levels=[0.15, 0.5])


def test_a_phase_after_a_failed_one_is_held_to_the_change_of_its_frames() -> None:
    """k frames from the last phase that passed, 1 - (1 - c)^k of change is allowed."""
    from heartspline.segment.active import Evolution
    from heartspline.segment.cycle import PhaseResult, _change_problems, max_phase_change

    def phase(t: int, radius: float) -> PhaseResult:
        ev = Evolution(np.full((3, 16), radius), np.zeros(1), 1, True)
        return PhaseResult(t, ev, ev, 0.0, slices=np.arange(3))

    c = max_phase_change(20)
    last, shrunk = phase(5, 20.0), 20.0 * np.sqrt(1 - 1.5 * c)   # its area 1.5 c smaller
    one = _change_problems(last, phase(6, shrunk), 1, 20)
    assert len(one) == 1 and "over 1 frame(s)" in one[0]
    assert not _change_problems(last, phase(7, shrunk), 1, 20)       # two frames on
    assert not _change_problems(last, phase(3, shrunk), -1, 20)      # two frames back
    assert _change_problems(last, phase(4, shrunk), -1, 20)          # one frame back
    assert "over 6 frame(s)" in _change_problems(last, phase(19, 0.3 * shrunk), -1, 20)[0]


def test_dark_band_share_counts_the_rays_with_a_deep_dip_inside_the_contour() -> None:
    """Eight rays of one slice, blood 300 and wall 100 (contrast 200), contour at 30 mm:
    a dip of 0.5 of the contrast at 20 mm counts, one of 0.2 does not, nor one of 0.5 at
    10 mm (inside half the radius) or beyond the contour, nor a profile that only falls."""
    from heartspline.segment.active import Evolution
    from heartspline.segment.cycle import dark_band_share
    from heartspline.segment.polar import PolarSlices

    s = np.arange(0.0, 40.5, 0.5)
    m = 8
    v = np.full((1, m, len(s)), 300.0)

    def dip(ray: int, at_mm: float, depth: float) -> None:
        v[0, ray] -= depth * 200.0 * np.exp(-0.5 * ((s - at_mm) / 1.0) ** 2)

    dip(0, 20.0, 0.5)
    dip(1, 22.0, 0.6)
    dip(2, 20.0, 0.2)
    dip(3, 10.0, 0.5)
    dip(4, 35.0, 0.5)
    v[0, 5] = np.where(s > 25.0, 300.0 - 8.0 * (s - 25.0), 300.0)    # falls towards the edge
    angles = np.linspace(0.0, 2 * np.pi, m, endpoint=False)
    polar = PolarSlices(v, np.cumsum(v, axis=2) * 0.5, s, angles, np.zeros((1, 3)),
                        np.column_stack([np.cos(angles), np.sin(angles), np.zeros(m)]),
                        np.array([0]), np.ones_like(v, dtype=bool))
    endo = Evolution(np.full((1, m), 30.0), np.zeros(1), 1, True, [],
                     {"blood_mean": [300.0], "wall_mean": [100.0], "wall_level": [100.0]})
    assert dark_band_share(polar, endo) == pytest.approx([2 / 8])
