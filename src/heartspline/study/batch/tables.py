"""The batch's results: one row per study, as ``results.csv`` and ``results.parquet``.

:func:`flatten_metrics` turns a study's nested metrics into the scalar columns of its
row; :func:`write_tables` rewrites both tables atomically (after every finished study).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["LEAD_COLUMNS", "flatten_metrics", "table", "write_tables"]

#: The first columns of the results tables, then every scalar metric in sorted order.
LEAD_COLUMNS = ("id", "command", "status", "reused", "error_class", "error_message",
                "duration_s", "checksum", "batch", "input", "ed_input", "es_input")


def flatten_metrics(metrics: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Every scalar of a nested metrics dict, keyed by its dotted path.

    Nested dicts give ``"surfaces.outer.volume_ml"``; lists (control points, volume
    curves, the affine) are left out: they stay in the study's ``metrics.json``.

    >>> flatten_metrics({"volume_ml": 1.5, "truth": {"outer": {"error": 0.1}}, "deg": [3, 3]})
    {'volume_ml': 1.5, 'truth.outer.error': 0.1}
    """
    out: dict[str, Any] = {}
    for key, value in metrics.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten_metrics(value, f"{name}."))
        elif value is None or isinstance(value, str | int | float | bool):
            out[name] = value
        elif hasattr(value, "item") and getattr(value, "ndim", 1) == 0:
            out[name] = value.item()
    return out


def table(rows: Iterable[dict[str, Any]]) -> Any:
    """The results as a DataFrame: lead columns, then metrics sorted.

    Each column gets one type for parquet: nullable integers or booleans where every
    value is one, floats where all are numbers, text otherwise (a failed row leaves its
    metrics empty).
    """
    import pandas as pd

    rows = list(rows)
    names = sorted({k for r in rows for k in r} - set(LEAD_COLUMNS))
    columns: dict[str, Any] = {}
    for name in [*LEAD_COLUMNS, *names]:
        values = [r.get(name) for r in rows]
        present = [v for v in values if v is not None and v == v]
        kinds = {type(v) for v in present}
        if not kinds or kinds <= {str}:
            columns[name] = pd.Series(values, dtype=object)
        elif kinds <= {bool}:
            columns[name] = pd.Series(values, dtype="boolean")
        elif kinds <= {int}:
            columns[name] = pd.Series(values, dtype="Int64")
        elif kinds <= {int, float}:
            columns[name] = pd.Series([float("nan") if v is None else v for v in values],
                                      dtype=float)
        else:
            columns[name] = pd.Series([v if v is None else str(v) for v in values], dtype=object)
    return pd.DataFrame(columns)


def write_tables(out: Path, rows: Iterable[dict[str, Any]]) -> None:
    """Rewrite ``out/results.csv`` and ``out/results.parquet`` atomically from ``rows``."""
    from heartspline._atomic import atomic_path

    frame = table(rows)
    with atomic_path(out / "results.csv") as tmp:
        frame.to_csv(tmp, index=False)
    with atomic_path(out / "results.parquet") as tmp:
        frame.to_parquet(tmp, index=False)
