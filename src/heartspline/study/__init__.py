"""One study end to end, and many on a cluster: the orchestration layer.

Read top to bottom in the order of a run: :mod:`~heartspline.study.options` (the
parameters), :mod:`~heartspline.study.inputs` (what a path holds), :mod:`~.run` (fit and
measure), :mod:`~heartspline.study.metrics` (the numbers, their convention and warnings),
:mod:`~heartspline.study.outputs` and :mod:`~heartspline.study.present` (the folder, the
figures and the report); :mod:`~heartspline.study.compare` measures one image by every
method; :mod:`~heartspline.study.batch` maps a study over a manifest on Dask.

Each name below is imported from its module on first use (PEP 562, as in
:mod:`heartspline`), so ``heartspline fit`` does not import :mod:`~.ef` and the
segmentation it needs, nor ``heartspline phantom`` the fitting.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from heartspline.study.commands import run_phantom, run_view
    from heartspline.study.ef import run_ef
    from heartspline.study.options import FitOptions
    from heartspline.study.run import StudyResult, fit_stacks, run_demo, run_fit

#: Each lazily exported name and the module of this package it comes from.
_LAZY = {
    "run_phantom": "commands", "run_view": "commands",
    "run_ef": "ef",
    "FitOptions": "options",
    "StudyResult": "run", "fit_stacks": "run", "run_demo": "run", "run_fit": "run",
}

__all__ = ["FitOptions", "StudyResult", "fit_stacks", "run_demo", "run_ef", "run_fit",
           "run_phantom", "run_view"]


def __getattr__(name: str) -> Any:
    """Import a public name from its module on first use, then keep it here."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'heartspline.study' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"heartspline.study.{module}"), name)
    globals()[name] = value
    return value
