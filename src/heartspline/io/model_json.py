"""model.json: a fitted surface model as readable, versioned JSON, and back.

A single-model file is :meth:`heartspline.models.ModelBase.to_dict` written with an
indent: ``schema_version``, ``model`` kind, ``units``, degrees, knots, the control net,
the long-axis frame and the fit's provenance (``info``). A multi-surface file (endo and
epi of one myocardium) wraps such dicts by name. Floats are written with Python's
shortest round-trip repr, so loading gives back the identical model.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from heartspline._atomic import write_json
from heartspline.errors import InputError, ReaderError
from heartspline.models import SCHEMA_VERSION, ModelBase, SurfaceModel, model_from_dict

__all__ = ["CONTAINER_KIND", "CONTAINER_SCHEMA", "load_model", "load_models", "save_model",
           "save_models"]

#: ``kind`` and schema version of a file holding several named surfaces.
CONTAINER_KIND = "heartspline-models"
CONTAINER_SCHEMA = 1


def _write(data: dict[str, Any], path: str | os.PathLike[str]) -> Path:
    try:
        return write_json(path, data, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise InputError(f"the model cannot be written as JSON: {exc}; keep model.info to "
                         "numbers, strings, lists and dicts") from exc


def save_model(model: SurfaceModel, path: str | os.PathLike[str]) -> Path:
    """Write one model to a JSON file atomically.

    Parameters
    ----------
    model : CartesianModel, CylindricalModel or RadialModel
        Any model with ``to_dict()``.
    path : str or path-like
        Target file, conventionally ``model.json``.

    Returns
    -------
    Path
        The file written (UTF-8, two-space indent, LF line ends).

    Raises
    ------
    InputError
        ``model.info`` holds a value JSON cannot represent.
    OutputError
        The file cannot be written.
    """
    return _write(model.to_dict(), path)


def save_models(models: Mapping[str, SurfaceModel], path: str | os.PathLike[str]) -> Path:
    """Write several named surfaces (``{"endo": ..., "epi": ...}``) to one JSON file.

    The container is ``{"schema_version": 1, "kind": "heartspline-models",
    "surfaces": {name: model.to_dict()}}``, the ``model.json`` of a myocardium fit.

    Parameters
    ----------
    models : mapping of str to SurfaceModel
        At least one.
    path : str or path-like

    Returns
    -------
    Path
    """
    if not models:
        raise InputError("save_models needs at least one model")
    return _write({"schema_version": CONTAINER_SCHEMA, "kind": CONTAINER_KIND,
                   "surfaces": {str(k): m.to_dict() for k, m in models.items()}}, path)


def _read_json(src: Path) -> Any:
    if not src.is_file():
        raise ReaderError(f"{src}: no such model file; pass the model.json that "
                          "'heartspline fit' wrote")
    try:
        return json.loads(src.read_text(encoding="utf-8"))
    except UnicodeDecodeError as exc:
        raise ReaderError(f"{src} is not a text (UTF-8 JSON) file; pass a model.json") from exc
    except json.JSONDecodeError as exc:
        raise ReaderError(f"{src} is not valid JSON (line {exc.lineno}, column {exc.colno}: "
                          f"{exc.msg}); pass a model.json written by heartspline") from exc
    except RecursionError:
        raise ReaderError(f"{src}: the JSON is nested too deeply to be a model (thousands of "
                          "levels); pass a model.json written by heartspline") from None
    except OSError as exc:
        raise ReaderError(f"cannot read {src}: {exc}") from exc


def _model(src: Path, where: str, d: Any) -> ModelBase:
    if not isinstance(d, dict) or "schema_version" not in d:
        raise ReaderError(f"{src}{where} is JSON but not a heartspline model (no "
                          f"'schema_version' field; expected a model.json of schema version "
                          f"{SCHEMA_VERSION})")
    try:
        return model_from_dict(d)
    except InputError as exc:
        raise ReaderError(f"{src}{where}: {exc}") from exc
    except (TypeError, ValueError) as exc:
        raise ReaderError(f"{src}{where}: malformed model description ({exc}); the file may "
                          "have been edited by hand - refit the model or restore the file"
                          ) from exc


def load_models(path: str | os.PathLike[str]) -> dict[str, ModelBase]:
    """Read every surface of a model file: a container of named surfaces, or one model.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    dict of str to model
        A single-model file gives ``{"surface": model}``.

    Raises
    ------
    ReaderError
        Missing, unreadable or not JSON (or nested too deeply); not a heartspline model
        or container; an unsupported schema version; a field missing (named), of the
        wrong type or shape, or not finite.
    """
    src = Path(path)
    data = _read_json(src)
    if isinstance(data, dict) and data.get("kind") == CONTAINER_KIND:
        if data.get("schema_version") != CONTAINER_SCHEMA:
            raise InputError(f"{src}: model container schema version "
                             f"{data.get('schema_version')!r} is not supported; this "
                             f"heartspline reads version {CONTAINER_SCHEMA}")
        surfaces = data.get("surfaces")
        if not isinstance(surfaces, dict) or not surfaces:
            raise InputError(f"{src}: the model container holds no 'surfaces'")
        return {str(k): _model(src, f" (surface {k!r})", v) for k, v in surfaces.items()}
    return {"surface": _model(src, "", data)}


def load_model(path: str | os.PathLike[str], name: str | None = None) -> ModelBase:
    """Read one model from a file written by :func:`save_model` or :func:`save_models`.

    Parameters
    ----------
    path : str or path-like
        A ``model.json`` file.
    name : str, optional
        Which surface of a multi-surface file (``"endo"``, ``"epi"``); needed when the
        file holds more than one.

    Returns
    -------
    CartesianModel, CylindricalModel or RadialModel

    Raises
    ------
    ReaderError
        The file is missing, unreadable or not JSON.
    InputError
        The JSON is not a heartspline model of a supported schema version, or ``name``
        is missing or unknown.
    """
    models = load_models(path)
    if name is None:
        if len(models) > 1:
            raise InputError(f"{path} holds {len(models)} surfaces {sorted(models)}; pass "
                             "name= to pick one, or use load_models")
        return next(iter(models.values()))
    if name not in models:
        raise InputError(f"{path} has no surface {name!r}; it has {sorted(models)}")
    return models[name]
