"""Model <-> JSON-ready dict, with schema version and units."""

from __future__ import annotations

from typing import Any

import numpy as np

from heartspline.errors import InputError
from heartspline.geometry.frames import AxisFrame
from heartspline.models.base import SCHEMA_VERSION, ModelBase
from heartspline.models.cartesian import CartesianModel
from heartspline.models.cylindrical import CylindricalModel
from heartspline.models.radial import RadialModel
from heartspline.spline.surface import BSplineSurface

__all__ = ["MODEL_CLASSES", "model_from_dict"]

MODEL_CLASSES: dict[str, type[ModelBase]] = {
    "cartesian": CartesianModel,
    "cylindrical": CylindricalModel,
    "radial": RadialModel,
}


def _get(d: dict[str, Any], key: str) -> Any:
    if key not in d:
        raise InputError(f"model description lacks the field {key!r}")
    return d[key]


def _flag(d: dict[str, Any], key: str) -> bool:
    value = _get(d, key)
    if not isinstance(value, bool):
        raise InputError(f"model field {key!r} is {value!r}; expected true or false")
    return value


def _array(value: Any, key: str, ndim: int, last: int | None = None) -> np.ndarray:
    """A finite float array of ``ndim`` dimensions (and ``last`` values on the last axis)."""
    shown = repr(value) if len(repr(value)) <= 60 else repr(value)[:57] + "..."
    try:
        if isinstance(value, str | bool | dict) or value is None:
            raise ValueError
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"model field {key!r} is {shown}; expected "
                         f"{'numbers' if ndim == 1 else f'a {ndim}-D array of numbers'}"
                         ) from None
    if arr.ndim != ndim or (last is not None and arr.shape[-1] != last) or arr.size == 0:
        want = f"{ndim}-D" + (f" with {last} values per entry" if last else "")
        raise InputError(f"model field {key!r} has shape {arr.shape}; expected {want}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"model field {key!r} holds NaN or inf; expected finite numbers")
    return arr


def _number(d: dict[str, Any], key: str) -> float:
    value = _get(d, key)
    if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value):
        raise InputError(f"model field {key!r} is {value!r}; expected a finite number (mm)")
    return float(value)


def _frame(value: Any) -> AxisFrame:
    if not isinstance(value, dict):
        raise InputError(f"model field 'frame' is {str(value)[:40]!r}; expected an object "
                         "with origin, axis (and reference)")
    ref = value.get("reference")
    return AxisFrame(origin=_array(_get(value, "origin"), "frame.origin", 1, 3),
                     axis=_array(_get(value, "axis"), "frame.axis", 1, 3),
                     reference=None if ref is None else _array(ref, "frame.reference", 1, 3))


def model_from_dict(d: dict[str, Any]) -> ModelBase:
    """Rebuild a model from :meth:`ModelBase.to_dict` output.

    Raises
    ------
    InputError
        Unknown schema version, model kind or units; a missing field (named); a field of
        the wrong type (``closed`` as text, knots that are not numbers), shape or with
        NaN/inf; or a spline the knots and degrees do not define.
    """
    if not isinstance(d, dict):
        raise InputError(f"a model description is a JSON object; got {type(d).__name__}")
    version = d.get("schema_version")
    if version != SCHEMA_VERSION:
        raise InputError(f"model schema version {version!r} is not supported; this heartspline "
                         f"reads version {SCHEMA_VERSION}. Refit the model or upgrade.")
    kind = d.get("model")
    if kind not in MODEL_CLASSES:
        raise InputError(f"unknown model kind {kind!r}; expected one of {sorted(MODEL_CLASSES)}")
    units = d.get("units", {"length": "mm", "angle": "rad"})
    if not isinstance(units, dict) or units.get("length", "mm") != "mm" or units.get(
            "angle", "rad") != "rad":
        raise InputError(f"model units {units!r} are not supported; expected "
                         "{'length': 'mm', 'angle': 'rad'}")
    degree = _get(d, "degree")
    if not (isinstance(degree, list) and len(degree) == 2 and all(
            isinstance(k, int) and not isinstance(k, bool) and 1 <= k <= 5 for k in degree)):
        raise InputError(f"model field 'degree' is {degree!r}; expected two integers 1..5")
    lift = d.get("lift_u")
    surface = BSplineSurface(_array(_get(d, "knots_u"), "knots_u", 1),
                             _array(_get(d, "knots_v"), "knots_v", 1),
                             _array(_get(d, "control_points"), "control_points", 3),
                             degree[0], degree[1], _flag(d, "periodic_u"),
                             None if lift is None else _array(lift, "lift_u", 1))
    info = d.get("info", {})
    if not isinstance(info, dict):
        raise InputError(f"model field 'info' is {str(info)[:40]!r}; expected an object")
    cls = MODEL_CLASSES[kind]
    common: dict[str, Any] = {"surface": surface, "frame": _frame(_get(d, "frame")),
                              "closed": _flag(d, "closed"), "info": dict(info)}
    if cls is RadialModel:
        height = _number(d, "height")
        if height <= 0:
            raise InputError(f"model field 'height' is {height!r}; expected a positive "
                             "height in mm")
        return RadialModel(**common, z_apex=_number(d, "z_apex"), height=height)
    return cls(**common)
