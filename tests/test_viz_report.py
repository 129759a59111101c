"""The HTML report: sections, units from name suffixes, truth columns, escaping, embedding."""

from __future__ import annotations

import base64
import re
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from heartspline.errors import InputError, OutputError
from heartspline.viz.clinical_figures import fig_bullseye
from heartspline.viz.report import format_value, unit_of, write_report


class Collect(HTMLParser):
    """Tags, section ids, text and img/iframe sources of a page (checks it parses)."""

    def __init__(self) -> None:
        super().__init__()
        self.sections: list[str] = []
        self.imgs: list[str] = []
        self.iframes: list[str] = []
        self.text: list[str] = []
        self.scripts = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "section":
            self.sections.append(a["id"])
        elif tag == "img":
            self.imgs.append(a["src"])
        elif tag == "iframe":
            self.iframes.append(a["src"])
        elif tag == "script":
            self.scripts += 1

    def handle_data(self, data):
        self.text.append(data)


def parse(html: str) -> Collect:
    c = Collect()
    c.feed(html)
    return c


METRICS = {"v_endo_ml": 191.2958, "v_epi_ml": 302.5, "lv_mass_g": 116.7183,
           "surface_area_cm2": 143.2, "ef_pct": 26.1196, "fit_rms_mm": 0.0070312,
           "n_points": 1934, "model": "cylindrical", "degree": [3, 3]}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("report")
    figs = fig_bullseye(np.arange(17.0), tmp_path / "bull")
    viewer = tmp_path / "viewer" / "view er.html"
    viewer.parent.mkdir()
    viewer.write_text("<html></html>")
    path = write_report(
        tmp_path / "report.html", title="Study <1> & \"ED\"",
        inputs={"image": "/data/scan <a>.nii.gz"},
        geometry={"shape": (77, 83, 83), "spacing_mm": np.array([2.0, 1.5, 1.5]),
                  "frame": {"origin": [0.0, 0.0, 0.0], "axis": [0, 0, 1]}},
        parameters={"extract": {"n_angles": 25, "threshold": np.float32(-480.0)},
                    "fit": {"model": "cylindrical", "n_ctrl": (16, 12), "smoothing": None}},
        metrics=METRICS,
        fit_quality={"endo": {"rms_mm": 0.41, "max_mm": 1.9}},
        warnings=["<script>alert('x')</script>", "slice 3 & 4 dropped"],
        figures=figs, viewer=viewer,
        truth={"v_endo_ml": 190.0, "lv_mass_g": 120.0, "ef_pct": 26.2, "model": "cylindrical"})
    return path, path.read_text(encoding="utf-8"), figs


def test_sections_in_order_warnings_first(report):
    _, html, _ = report
    c = parse(html)
    assert c.sections == ["warnings", "metrics", "fit-quality", "figures", "viewer", "inputs",
                          "parameters"]
    assert html.startswith("<!DOCTYPE html>") and c.scripts == 0


def test_metrics_with_units_and_errors_against_truth(report):
    _, html, _ = report
    rows = dict(re.findall(r'<tr><th scope="row">([^<]+)</th>(.*?)</tr>', html))
    cells = {k: re.findall(r"<td[^>]*>([^<]*)</td>", v) for k, v in rows.items()}
    assert cells["v_endo_ml"] == ["191.3 ml", "190 ml", "+1.296 ml", "+0.682"]
    assert cells["lv_mass_g"] == ["116.7 g", "120 g", "-3.282 g", "-2.735"]
    assert cells["ef_pct"][:3] == ["26.12 %", "26.2 %", "-0.0804 %"]
    assert cells["surface_area_cm2"] == ["143.2 cm²", "", "", ""]
    assert cells["fit_rms_mm"][0] == "0.00703 mm"
    assert cells["n_points"][0] == "1934" and cells["degree"][0] == "[3, 3]"
    assert cells["model"] == ["cylindrical", "cylindrical", "", ""]  # text truth, no error


def test_every_string_is_escaped(report):
    _, html, _ = report
    assert "<script>" not in html
    assert "&lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt;" in html
    assert "<title>Study &lt;1&gt; &amp; &quot;ED&quot;</title>" in html
    assert "/data/scan &lt;a&gt;.nii.gz" in html and "slice 3 &amp; 4 dropped" in html


def test_parameters_geometry_and_fit_quality_are_flattened(report):
    _, html, _ = report
    text = " ".join(parse(html).text)
    for key, shown in (("extract.n_angles", "25"), ("extract.threshold", "-480"),
                       ("fit.n_ctrl", "[16, 12]"), ("fit.smoothing", "—"),
                       ("frame.axis", "[0, 0, 1]"), ("spacing_mm", "[2.0, 1.5, 1.5] mm"),
                       ("endo.rms_mm", "0.41 mm"), ("endo.max_mm", "1.9 mm")):
        assert re.search(rf'<th scope="row">{re.escape(key)}</th><td>{re.escape(shown)}</td>',
                         html), key
    assert "Inputs and their geometry" in text


def test_figures_embedded_and_viewer_linked(report):
    path, html, figs = report
    c = parse(html)
    assert len(c.imgs) == 1  # bull.png only; its svg twin is not repeated
    mime, data = c.imgs[0].split(",", 1)
    assert mime == "data:image/png;base64"
    assert base64.b64decode(data) == figs[0].read_bytes()
    assert c.iframes == ["viewer/view%20er.html"]
    assert (path.parent / "viewer" / "view er.html").is_file()


def test_without_viewer_truth_or_warnings(tmp_path):
    path = write_report(tmp_path / "r.html", title="t", inputs={}, geometry={}, parameters={},
                        metrics={"v_ml": float("nan")}, fit_quality={}, warnings=[],
                        figures=[], viewer=None)
    html = path.read_text()
    assert "No warnings." in html and "No figures." in html and "No 3-D viewer" in html
    assert "<th>truth</th>" not in html and "n/a" in html


def test_bad_inputs(tmp_path):
    kwargs = dict(title="t", inputs={}, geometry={}, parameters={}, metrics={},
                  fit_quality={}, warnings=[], viewer=None)
    (tmp_path / "a.txt").write_text("x")
    with pytest.raises(InputError, match=r"not a \.png or \.svg"):
        write_report(tmp_path / "r.html", figures=[tmp_path / "a.txt"], **kwargs)
    with pytest.raises(InputError, match="does not exist"):
        write_report(tmp_path / "r.html", figures=[tmp_path / "none.png"], **kwargs)
    with pytest.raises(InputError, match="viewer"):
        write_report(tmp_path / "r.html", figures=[], **{**kwargs, "viewer": Path("no.html")})
    with pytest.raises(OutputError, match="does not exist"):
        write_report(tmp_path / "no" / "r.html", figures=[], **kwargs)
    assert not (tmp_path / "r.html").exists()


def test_units_and_number_format():
    assert [unit_of(n) for n in ("v_ml", "wall_mm", "area_mm2", "mass_g", "ef_pct",
                                 "bsa_m2", "edvi_ml_per_m2", "count")] == [
        "ml", "mm", "mm²", "g", "%", "m²", "ml/m²", ""]
    assert format_value(12345.6, "ml") == "12346 ml"
    assert format_value(0.0, "mm") == "0 mm"
    assert format_value(np.float64(2.5)) == "2.5"
    assert format_value(float("inf"), "g") == "n/a"
    assert format_value(True) == "True"
