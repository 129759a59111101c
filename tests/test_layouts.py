"""Dataset folders whose layout names their ED and ES label maps (ACDC, UK Biobank, M&Ms)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from heartspline.imaging.volume import Volume
from heartspline.imaging.writers import write_nifti
from heartspline.study.layouts import find_layout

SB = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "sunnybrook-SC-HF-I-1"


def _map(path: Path, phases: int = 1) -> Path:
    data = np.zeros((phases, 4, 8, 8) if phases > 1 else (4, 8, 8), dtype=np.uint8)
    data[..., 1:3, 2:6, 2:6] = 2
    data[..., 1:3, 3:5, 3:5] = 1
    return write_nifti(Volume(data, np.diag([1.5, 1.5, 8.0, 1.0])), path)


def _image(path: Path) -> Path:
    noise = np.random.default_rng(0).normal(300, 50, (4, 8, 8)).astype(np.float32)
    return write_nifti(Volume(noise, np.diag([1.5, 1.5, 8.0, 1.0])), path)


def test_acdc_info_cfg_names_the_frames(tmp_path: Path) -> None:
    for f in (1, 12):
        _map(tmp_path / f"patient001_frame{f:02d}_gt.nii.gz")
        _image(tmp_path / f"patient001_frame{f:02d}.nii.gz")
    (tmp_path / "Info.cfg").write_text("ED: 12\nES: 1\nGroup: NOR\nNbFrame: 30\n")
    layout = find_layout(tmp_path)
    assert layout is not None
    assert [m.name for m in layout.maps] == ["patient001_frame12_gt.nii.gz",
                                             "patient001_frame01_gt.nii.gz"]
    assert "Info.cfg gives ED frame 12 and ES frame 1" in layout.rule


def test_uk_biobank_short_axis_maps_beside_long_axis_ones(tmp_path: Path) -> None:
    _image(tmp_path / "sa.nii.gz")
    for name in ("seg_sa_ED", "seg_sa_ES", "seg_la_4ch_ED", "seg_la_4ch_ES"):
        _map(tmp_path / f"{name}.nii.gz")
    layout = find_layout(tmp_path)
    assert layout is not None and [m.name for m in layout.maps] == ["seg_sa_ED.nii.gz",
                                                                   "seg_sa_ES.nii.gz"]


def test_a_long_axis_pair_never_stands_for_a_short_axis_cine(tmp_path: Path) -> None:
    for name in ("seg_la_2ch_ED", "seg_la_2ch_ES"):
        _map(tmp_path / f"{name}.nii.gz")
    _map(tmp_path / "seg_sa.nii.gz", phases=3)
    layout = find_layout(tmp_path)
    assert layout is not None and [m.name for m in layout.maps] == ["seg_sa.nii.gz"]


def test_mms_cine_label_map_beside_its_image(tmp_path: Path) -> None:
    _image(tmp_path / "A0S9V9_sa.nii.gz")
    _map(tmp_path / "A0S9V9_sa_gt.nii.gz", phases=3)
    layout = find_layout(tmp_path)
    assert layout is not None and [m.name for m in layout.maps] == ["A0S9V9_sa_gt.nii.gz"]


@pytest.mark.parametrize("names", [
    ["a.nii.gz", "b.nii.gz"],                                    # nothing says ED/ES
    ["x_ED.nii.gz", "y_ED.nii.gz", "z_ES.nii.gz"],
    ["seg_sa_ED.nii.gz", "seg_la_4ch_ED.nii.gz", "seg_la_4ch_ES.nii.gz"],  # SA ES lost
    ["patientA_ED.nii.gz", "patientB_ES.nii.gz"],                # two patients
    ["gt_ED.nii.gz", "pred_ES.nii.gz"],                          # two sources
    ["seg_sa_ED.nii.gz", "seg_sa_ES.nii.gz", "seg4_sa_ED.nii.gz", "seg4_sa_ES.nii.gz"]])
def test_no_layout_where_the_names_do_not_tell(tmp_path: Path, names: list[str]) -> None:
    for n in names:
        _map(tmp_path / n)
    assert find_layout(tmp_path) is None
    assert find_layout(tmp_path / names[0]) is None     # a file is no folder


def test_ef_of_an_acdc_patient_folder_gives_its_two_maps_figures(tmp_path: Path) -> None:
    """Sunnybrook's expert contours as an ACDC patient folder (frames 19 and 8)."""
    if not SB.is_dir():
        pytest.skip(f"real data not found at {SB} (../shared/data is not in the repository)")
    from heartspline.cli import main
    from heartspline.io import read
    from heartspline.io.rasterize import contours_to_labelmap

    case = read(SB)
    folder = tmp_path / "patient101"
    folder.mkdir()
    for frame, phase in ((19, 18), (8, 7)):
        write_nifti(contours_to_labelmap(case, phase, "acdc"),
                    folder / f"patient101_frame{frame:02d}_gt.nii.gz")
    write_nifti(Volume(case.volume.data[18], case.volume.affine, meta=dict(case.volume.meta)),
                folder / "patient101_frame19.nii.gz")
    (folder / "Info.cfg").write_text("ED: 19\nES: 8\nGroup: DCM\nNbFrame: 20\n")
    assert main(["ef", str(folder), "--out", str(tmp_path / "out"), "--no-figures", "-q"]) == 0
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    # the two ACDC maps given one by one: 196.2 / 146.4 ml, EF 25.4 %, 119.1 g
    assert (m["edv_ml"], m["esv_ml"]) == (pytest.approx(196.2, abs=0.1),
                                          pytest.approx(146.4, abs=0.1))
    assert m["lv_mass_g"] == pytest.approx(119.1, abs=0.1)
    assert "read patient101_frame19_gt.nii.gz and patient101_frame08_gt.nii.gz (ACDC" in \
        m["warnings"][0]


def test_a_label_map_saved_as_float_is_still_a_label_map(tmp_path: Path) -> None:
    """Some ACDC exports store the labels as float32; intensities stay images."""
    from heartspline.io.read import sniff

    labels = np.zeros((4, 8, 8), np.float32)
    labels[1:3, 2:6, 2:6], labels[1:3, 3:5, 3:5] = 2.0, 3.0
    affine = np.diag([1.5, 1.5, 8.0, 1.0])
    assert sniff(write_nifti(Volume(labels, affine), tmp_path / "gt.nii.gz")) == "labelmap"
    rng = np.random.default_rng(5)
    whole = np.rint(rng.uniform(0, 800, (4, 8, 8))).astype(np.float32)   # an MR in float
    assert sniff(write_nifti(Volume(whole, affine), tmp_path / "mr.nii.gz")) == "nifti"
    halves = labels + 0.5 * (labels > 0)                                  # not whole
    assert sniff(write_nifti(Volume(halves, affine), tmp_path / "pv.nii.gz")) == "nifti"


def test_uk_biobank_image_folder_reads_its_short_axis_cine(tmp_path: Path) -> None:
    """sa.nii.gz beside 4-D long-axis cines, no label map: the short-axis cine, segmented."""
    from heartspline.phantom.cine import cine_lv_phantom
    from heartspline.study import FitOptions, run_ef

    vol = cine_lv_phantom(n_phases=8).volume
    folder = tmp_path / "1000001"
    folder.mkdir()
    write_nifti(vol, folder / "sa.nii.gz")
    for name in ("la_2ch", "la_4ch"):                 # one slice x 8 phases each
        write_nifti(Volume(vol.data[:, 4:5], vol.affine, None, vol.trigger_times_ms,
                           dict(vol.meta)), folder / f"{name}.nii.gz")
    layout = find_layout(folder)
    assert layout is not None and layout.image and [m.name for m in layout.maps] == ["sa.nii.gz"]
    a = run_ef(folder, None, tmp_path / "a", FitOptions(figures=False))
    b = run_ef(folder / "sa.nii.gz", None, tmp_path / "b", FitOptions(figures=False))
    assert (a["edv_ml"], a["esv_ml"]) == (b["edv_ml"], b["esv_ml"])
    assert "read sa.nii.gz (the folder's short-axis cine image" in a["warnings"][0]


def test_the_cine_image_rule_needs_its_name_and_survives_odd_files(tmp_path: Path) -> None:
    import shutil

    from heartspline.phantom.cine import cine_lv_phantom

    vol = cine_lv_phantom(n_phases=4).volume
    perfusion = tmp_path / "perf"
    perfusion.mkdir()
    write_nifti(vol, perfusion / "perfusion_dynamics.nii.gz")     # 4-D, but not named a cine
    assert find_layout(perfusion) is None
    ukbb = tmp_path / "ukbb"
    ukbb.mkdir()
    write_nifti(vol, ukbb / "sa.nii.gz")
    shutil.copy(ukbb / "sa.nii.gz", ukbb / "la_4ch.bak")           # NIfTI by content only
    for name in ("seg_la_4ch_ED", "seg_la_4ch_ES"):                # long-axis maps only
        _map(ukbb / f"{name}.nii.gz")
    layout = find_layout(ukbb)
    assert layout is not None and layout.image and [m.name for m in layout.maps] == ["sa.nii.gz"]
