"""heartspline: closed B-spline models of heart surfaces and the clinical numbers they give.

The public face (see the README)::

    import heartspline as hs
    vol = hs.read("scan/")                         # Volume, ContourStack, ... by content
    stack = hs.extract(vol, target="outer")        # ContourStack (paper Sec. 4.1)
    model = hs.fit(stack, model="cylindrical")     # closed cylindrical B-spline (eq. 6)
    hs.measure(model)["volume_ml"]

``import heartspline`` loads only the version and the errors; each name below is
imported from its package on first use (PEP 562), so the command line and a script
that needs one stage do not pay for scipy's interpolation, sparse and spatial modules
(or the readers) that the other stages use.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from heartspline._version import __version__
from heartspline.errors import FitError, HeartsplineError, InputError

if TYPE_CHECKING:
    from heartspline import spline
    from heartspline.analysis import ejection_fraction, lv_mass, measure
    from heartspline.fitting import distance, fit, fit_points
    from heartspline.imaging import Volume, extract
    from heartspline.io import read
    from heartspline.models import (
        CartesianModel,
        CylindricalModel,
        RadialModel,
        model_from_dict,
    )

#: Each lazily exported name and the package it comes from (``spline`` is the package).
_LAZY = {
    "spline": "spline",
    "ejection_fraction": "analysis", "lv_mass": "analysis", "measure": "analysis",
    "distance": "fitting", "fit": "fitting", "fit_points": "fitting",
    "Volume": "imaging", "extract": "imaging",
    "read": "io",
    "CartesianModel": "models", "CylindricalModel": "models", "RadialModel": "models",
    "model_from_dict": "models",
}

__all__ = [
    "CartesianModel",
    "CylindricalModel",
    "FitError",
    "HeartsplineError",
    "InputError",
    "RadialModel",
    "Volume",
    "__version__",
    "distance",
    "ejection_fraction",
    "extract",
    "fit",
    "fit_points",
    "lv_mass",
    "measure",
    "model_from_dict",
    "read",
    "spline",
]


def __getattr__(name: str) -> Any:
    """Import a public name from its package on first use, then keep it here."""
    package = _LAZY.get(name)
    if package is None:
        raise AttributeError(f"module 'heartspline' has no attribute {name!r}")
    module = importlib.import_module(f"heartspline.{package}")
    value = module if name == package else getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
