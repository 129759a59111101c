"""The heartspline command end to end: outputs, numbers against truth, exit codes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from heartspline.cli import main
from heartspline.io.model_json import load_models
from heartspline.phantom import ed_es_pair, write_phantom


@pytest.fixture(scope="module")
def lv_pair(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict]:
    root = tmp_path_factory.mktemp("lv")
    pair = ed_es_pair()
    ed = write_phantom(pair.ed, root / "ed", formats=("nifti",))
    es = write_phantom(pair.es, root / "es", formats=("nifti",))
    return ed["nifti"].parent, es["nifti"].parent, pair.truth


def test_demo_writes_every_output_and_meets_the_volume_target(tmp_path: Path,
                                                              capsys: pytest.CaptureFixture
                                                              ) -> None:
    assert main(["demo", "--out", str(tmp_path), "--quiet"]) == 0
    for name in ("model.json", "metrics.json", "surface.stl", "surface.vtp", "report.html",
                 "viewer.html", "figures/fig11_cylindrical_surface.png",
                 "figures/fig10_cartesian_surface.png", "figures/error_by_height.png"):
        assert (tmp_path / name).is_file(), name
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    for key in ("volume_ml", "surface_area_cm2", "fit_rms_mm", "fit_max_mm", "n_points",
                "n_control_points", "model", "degree"):
        assert key in metrics
    err = metrics["truth"]["outer"]
    assert abs(err["volume_error_pct"]) < 0.2       # the target for the B-spline model
    assert abs(err["area_error_pct"]) < 0.5
    assert metrics["fit_rms_mm"] < 0.2
    assert "volume_ml" in (tmp_path / "report.html").read_text()
    assert capsys.readouterr().out == ""            # --quiet


def test_fit_json_on_a_label_map_gives_mass_within_1_percent(lv_pair: tuple[Path, Path, dict],
                                                            tmp_path: Path,
                                                            capsys: pytest.CaptureFixture
                                                            ) -> None:
    ed_dir, _, _ = lv_pair
    truth = json.loads((ed_dir / "truth.json").read_text())
    code = main(["fit", str(ed_dir / "labels.nii.gz"), "--labels", "acdc", "--out",
                 str(tmp_path), "--json", "--no-figures", "--height-cm", "180",
                 "--weight-kg", "80"])
    assert code == 0
    metrics = json.loads(capsys.readouterr().out)
    assert {"v_endo_ml", "v_epi_ml", "lv_mass_g"} <= set(metrics)
    assert metrics["bsa_mosteller_m2"] == pytest.approx(2.0, abs=1e-12)
    assert metrics["lv_mass_index_g_per_kg"] == pytest.approx(metrics["lv_mass_g"] / 80)
    assert metrics["lv_mass_index_g_per_m2"] == pytest.approx(metrics["lv_mass_g"] / 2.0)
    assert abs(metrics["lv_mass_g"] / truth["lv_mass_g"] - 1) < 0.01
    assert abs(metrics["v_endo_ml"] / truth["cavity_volume_ml"] - 1) < 0.01
    models = load_models(tmp_path / "model.json")
    assert set(models) == {"endo", "epi"}
    segments = metrics["regional"]["segments"]
    assert [s["segment"] for s in segments] == list(range(1, 18))
    # the phantom's wall is 10.26 mm thick at mid height (radially), thinner at the apex
    mid = [s["thickness_mean_mm"] for s in segments if 7 <= s["segment"] <= 12]
    assert all(9.0 < t < 11.5 for t in mid)
    total = sum(s["volume_ml"] for s in segments)
    assert abs(total - metrics["v_endo_ml"]) < 1e-6 * metrics["v_endo_ml"]


def test_ef_from_two_ct_studies_is_within_half_a_point(lv_pair: tuple[Path, Path, dict],
                                                      tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    ed_dir, es_dir, truth = lv_pair
    code = main(["ef", str(ed_dir / "image.nii.gz"), str(es_dir / "image.nii.gz"),
                 "--target", "endo", "--out", str(tmp_path), "--json", "--no-figures"])
    assert code == 0
    metrics = json.loads(capsys.readouterr().out)
    assert abs(metrics["ef_percent"] - truth["ef_percent"]) < 0.5
    assert metrics["convention"] == "surface"          # rays from an image: the model's own


def test_view_writes_the_viewer_of_a_saved_model(tmp_path: Path,
                                                 lv_pair: tuple[Path, Path, dict]) -> None:
    ed_dir, _, _ = lv_pair
    out = tmp_path / "fit"
    assert main(["fit", str(ed_dir / "labels.nii.gz"), "--labels", "acdc", "--out", str(out),
                 "--no-figures", "-q"]) == 0
    before = (out / "model.json").read_bytes()
    assert main(["view", str(out / "model.json"), "--no-open"]) == 0
    html = (out / "model_viewer.html").read_text()      # never over a fit's viewer.html
    assert "plotly" in html.lower() and "endo" in html
    assert (out / "model.json").read_bytes() == before


def test_exit_codes_and_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["fit", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("heartspline: error:") and "no such file" in err[-1]
    assert not any("Traceback" in line for line in err)  # progress lines, then one error
    with pytest.raises(SystemExit) as usage:
        main(["fit", "--n-ctrl", "abc", "x"])
    assert usage.value.code == 2
    broken = tmp_path / "model.json"
    broken.write_text("{not json")
    assert main(["view", str(broken), "--no-open"]) == 3
    assert "is not valid JSON" in capsys.readouterr().err


def test_fit_help_reads_as_a_manual(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    text = capsys.readouterr().out
    for option in ("--model", "--degree", "--n-ctrl", "--target", "--n-angles", "--labels",
                   "--json", "--quiet", "--debug"):
        assert option in text


def test_ef_from_one_cine_contour_case(shared_data: Path, tmp_path: Path,
                                       capsys: pytest.CaptureFixture) -> None:
    # Sunnybrook: expert endocardial contours at ED (phase 18) and ES (phase 7) only
    code = main(["ef", str(shared_data / "sunnybrook-SC-HF-I-1"), "--out", str(tmp_path),
                 "--json", "--no-figures"])
    assert code == 0
    m = json.loads(capsys.readouterr().out)
    assert sorted(m["phases"]) == [7, 18]
    assert (m["ed_phase"], m["es_phase"]) == (18, 7)
    # slabs (the default for 10 mm contours) vs the README's disc summation (191.3 / 141.3
    # ml, EF 26.2 %, 116.7 g): the targets 2 %, 2 %, 1 point, 3 %
    assert m["convention"] == "slabs"
    assert abs(m["edv_ml"] / 191.3 - 1) < 0.02 and abs(m["esv_ml"] / 141.3 - 1) < 0.02
    assert abs(m["ef_percent"] - 26.2) < 1.0
    assert abs(m["lv_mass_g"] / 116.7 - 1) < 0.03
