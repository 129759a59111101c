"""The HTML report of one study: inputs, parameters, metrics, fit quality, figures, viewer.

One ``report.html`` written with the standard library only. Every string that comes
from the caller is HTML-escaped. Figures are embedded as base64 data URIs, so the
report reads on its own. The 3-D viewer is *linked*, not embedded: an ``<iframe>``
whose ``src`` is the viewer's path relative to the report (plus a plain link to open
it full-window). The viewer carries its own 4.6 MB plotly bundle and works on its own;
embedding it would copy that bundle into every report. Keep the two files together
(the pipeline writes both into one output folder).
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path, PurePath
from typing import Any
from urllib.parse import quote

import numpy as np

from heartspline.errors import InputError
from heartspline.viz._common import atomic_write, output_folder

__all__ = ["UNIT_SUFFIXES", "format_value", "unit_of", "write_report"]

#: Metric-name suffix -> unit shown in the report (the longest matching suffix wins).
UNIT_SUFFIXES: dict[str, str] = {
    "_ml": "ml", "_mm": "mm", "_mm2": "mm²", "_cm2": "cm²", "_m2": "m²", "_g": "g",
    "_pct": "%", "_percent": "%", "_ms": "ms", "_bpm": "bpm", "_deg": "°", "_rad": "rad",
    "_ml_per_m2": "ml/m²", "_g_per_m2": "g/m²", "_g_per_kg": "g/kg", "_g_per_ml": "g/ml",
    "_l_per_min": "l/min", "_cm": "cm", "_kg": "kg",
}

_CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;
max-width:1100px;color:#222;line-height:1.4;padding:0 1em}
h1{font-size:1.6em;margin-bottom:.2em}h2{border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:1.8em}nav a{margin-right:1em}
table{border-collapse:collapse;margin:.6em 0 1em 0}th,td{border:1px solid #ddd;padding:.25em .6em;
text-align:left;vertical-align:top}th{background:#f3f3f3}td.num{text-align:right;
font-variant-numeric:tabular-nums;white-space:nowrap}
ul.warnings li{color:#8a4b00}figure{margin:1em 0}figure img{max-width:100%;
border:1px solid #eee}figcaption{color:#555;font-size:.9em}
iframe{width:100%;height:720px;border:1px solid #ccc}footer{margin-top:3em;color:#777;
font-size:.85em}
"""


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def unit_of(name: str) -> str:
    """Return the unit of a metric name's suffix (``"lv_mass_g"`` -> ``"g"``), or ``""``."""
    best = ""
    for suffix in UNIT_SUFFIXES:
        if name.endswith(suffix) and len(suffix) > len(best):
            best = suffix
    return UNIT_SUFFIXES.get(best, "")


def _plain(value: Any) -> Any:
    """Convert numpy scalars and arrays to Python values (for formatting and JSON)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, PurePath):
        return str(value)
    return value


def format_value(value: Any, unit: str = "") -> str:
    """Format a value for the report, with its unit.

    Numbers: integers as they are; floats with 4 significant digits (no exponent),
    whole units above 1000; NaN and inf as ``"n/a"``. Other values: strings as they
    are, containers as compact JSON. The result is not yet HTML-escaped.

    Examples
    --------
    >>> format_value(191.2958, "ml")
    '191.3 ml'
    >>> format_value(0.0070312, "mm")
    '0.00703 mm'
    """
    v = _plain(value)
    if v is None:
        return "—"  # not given: no unit either
    if isinstance(v, bool):
        text = str(v)
    elif isinstance(v, int):
        text = str(v)
    elif isinstance(v, float):
        if not math.isfinite(v):
            return "n/a"
        if abs(v) >= 1000:
            text = f"{v:.0f}"
        elif abs(v) >= 1 or v == 0:
            text = f"{v:.4g}"
        else:
            text = np.format_float_positional(v, precision=3, fractional=False, trim="-")
    elif isinstance(v, str):
        text = v
    else:
        text = json.dumps(v, default=lambda o: str(_plain(o)), ensure_ascii=False)
    return f"{text} {unit}" if unit else text


def _flatten(d: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """Nested mappings -> (dotted key, leaf value) rows, in insertion order."""
    rows: list[tuple[str, Any]] = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and v:
            rows.extend(_flatten(v, key + "."))
        else:
            rows.append((key, v))
    return rows


def _kv_table(d: Mapping[str, Any], empty: str) -> str:
    rows = _flatten(d)
    if not rows:
        return f"<p>{_e(empty)}</p>"
    body = "".join(f"<tr><th scope=\"row\">{_e(k)}</th><td>{_e(format_value(v, unit_of(k)))}"
                   "</td></tr>" for k, v in rows)
    return f"<table>{body}</table>"


def _number(v: Any) -> float | None:
    v = _plain(v)
    if isinstance(v, bool) or not isinstance(v, int | float):
        return None
    return float(v)


def _metrics_table(metrics: Mapping[str, Any], truth: Mapping[str, Any] | None) -> str:
    if not metrics:
        return "<p>No metrics.</p>"
    head = "<tr><th>metric</th><th>value</th>"
    if truth is not None:
        head += "<th>truth</th><th>error</th><th>error (%)</th>"
    rows = [head + "</tr>"]
    for name, value in metrics.items():
        unit = unit_of(name)
        cells = [f"<th scope=\"row\">{_e(name)}</th>",
                 f"<td class=\"num\">{_e(format_value(value, unit))}</td>"]
        if truth is not None:
            t = _number(truth.get(name)) if name in truth else None
            v = _number(value)
            if t is None or v is None:
                shown = format_value(truth[name], unit) if name in truth else ""
                cells += [f"<td class=\"num\">{_e(shown)}</td>", "<td></td>", "<td></td>"]
            else:
                err = v - t
                rel = format_value(100.0 * err / t) if t != 0 else "n/a"
                sign = "+" if err >= 0 else ""
                cells += [f"<td class=\"num\">{_e(format_value(t, unit))}</td>",
                          f"<td class=\"num\">{_e(sign + format_value(err, unit))}</td>",
                          f"<td class=\"num\">{_e((sign if rel != 'n/a' else '') + rel)}</td>"]
        rows.append("<tr>" + "".join(cells) + "</tr>")
    return "<table>" + "".join(rows) + "</table>"


def _figures(figures: Sequence[str | Path]) -> str:
    paths = [Path(f) for f in figures]
    for p in paths:
        if p.suffix.lower() not in (".png", ".svg"):
            raise InputError(f"figure {p} is not a .png or .svg file; pass the paths that "
                             "the fig_* functions return")
        if not p.is_file():
            raise InputError(f"figure {p} does not exist; write it before the report")
    pngs = {(p.parent, p.stem) for p in paths if p.suffix.lower() == ".png"}
    shown = [p for p in paths if p.suffix.lower() == ".png" or (p.parent, p.stem) not in pngs]
    if not shown:
        return "<p>No figures.</p>"
    parts = []
    for p in dict.fromkeys(shown):  # drop repeats, keep order
        mime = "image/png" if p.suffix.lower() == ".png" else "image/svg+xml"
        data = base64.b64encode(p.read_bytes()).decode("ascii")
        parts.append(f"<figure><img src=\"data:{mime};base64,{data}\" alt=\"{_e(p.stem)}\">"
                     f"<figcaption>{_e(p.name)}</figcaption></figure>")
    return "".join(parts)


def _viewer(viewer: str | Path | None, report: Path) -> str:
    if viewer is None:
        return "<p>No 3-D viewer was written for this study.</p>"
    v = Path(viewer)
    if not v.is_file():
        raise InputError(f"viewer {v} does not exist; write it (write_viewer) before the report")
    rel = Path(os.path.relpath(v.resolve(), report.resolve().parent)).as_posix()
    href = _e(quote(rel))
    return (f"<p>Interactive model (opens offline; keep it beside this report): "
            f"<a href=\"{href}\">{_e(rel)}</a></p>"
            f"<iframe src=\"{href}\" title=\"3-D viewer\" loading=\"lazy\"></iframe>")


def _warnings(warnings: Iterable[str]) -> str:
    items = [str(w) for w in warnings]
    if not items:
        return "<p>No warnings.</p>"
    return "<ul class=\"warnings\">" + "".join(f"<li>{_e(w)}</li>" for w in items) + "</ul>"


# Warnings first: a number that may be wrong must be seen before the number itself.
_SECTIONS = (("warnings", "Warnings"), ("metrics", "Metrics"),
             ("fit-quality", "Each surface"), ("figures", "Figures"), ("viewer", "3-D viewer"),
             ("inputs", "Inputs and their geometry"), ("parameters", "Parameters"))


def write_report(path: str | Path, *, title: str, inputs: Mapping[str, Any],
                 geometry: Mapping[str, Any], parameters: Mapping[str, Any],
                 metrics: Mapping[str, Any], fit_quality: Mapping[str, Any],
                 warnings: Sequence[str], figures: Sequence[str | Path],
                 viewer: str | Path | None, truth: Mapping[str, Any] | None = None) -> Path:
    """Write the study report, one HTML file.

    Parameters
    ----------
    path : path-like
        Output file, e.g. ``out/report.html`` (atomic write; the folder must exist).
    title : str
        Report title.
    inputs : mapping
        What was read: name -> path or description.
    geometry : mapping
        The inputs' geometry (shape, spacing, orientation, frame...). Nested mappings
        are shown with dotted keys.
    parameters : mapping
        Every parameter used (extraction, fitting, analysis).
    metrics : mapping of str to value
        Clinical and geometric numbers; the unit comes from the name's suffix
        (:data:`UNIT_SUFFIXES`: ``_ml``, ``_mm``, ``_g``, ``_cm2``, ``_pct``...).
    fit_quality : mapping
        Residual statistics per model (RMS, max, percentiles, mm).
    warnings : sequence of str
        Shown as a list (escaped).
    figures : sequence of path
        PNG or SVG files, embedded as base64; when both ``x.png`` and ``x.svg`` are
        given only the PNG is embedded.
    viewer : path, optional
        The viewer HTML (see :func:`heartspline.viz.viewer.write_viewer`), linked by its
        path relative to the report and shown in an iframe.
    truth : mapping of str to number, optional
        Exact values of some metrics (a phantom's); adds truth, error and relative error
        columns.

    Returns
    -------
    Path
        ``path``.
    """
    from heartspline._version import __version__

    out = output_folder(path)
    body = {
        "inputs": _kv_table(inputs, "No inputs recorded.") + "<h3>Geometry</h3>"
                  + _kv_table(geometry, "No geometry recorded."),
        "parameters": _kv_table(parameters, "No parameters recorded."),
        "metrics": _metrics_table(metrics, truth),
        "fit-quality": _kv_table(fit_quality, "No fit-quality figures."),
        "warnings": _warnings(warnings),
        "figures": _figures(figures),
        "viewer": _viewer(viewer, out),
    }
    nav = "".join(f"<a href=\"#{sid}\">{_e(name)}</a>" for sid, name in _SECTIONS)
    sections = "".join(f"<section id=\"{sid}\"><h2>{_e(name)}</h2>{body[sid]}</section>"
                       for sid, name in _SECTIONS)
    page = (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{_e(title)}</title><style>{_CSS}</style></head><body>"
            f"<h1>{_e(title)}</h1><nav>{nav}</nav>{sections}"
            f"<footer>heartspline {_e(__version__)}</footer></body></html>\n")
    return atomic_write(out, lambda tmp: tmp.write_text(page, encoding="utf-8"))
