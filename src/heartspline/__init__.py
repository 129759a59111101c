"""heartspline: closed B-spline models of heart surfaces and the clinical numbers they give.

The public face (see the README)::

    import heartspline as hs
    vol = hs.read("scan/")                         # Volume, ContourStack, ... by content
    stack = hs.extract(vol, target="outer")        # ContourStack (paper Sec. 4.1)
    model = hs.fit(stack, model="cylindrical")     # closed cylindrical B-spline (eq. 6)
    hs.measure(model)["volume_ml"]
"""

from heartspline import spline
from heartspline._version import __version__
from heartspline.analysis import ejection_fraction, lv_mass, measure
from heartspline.errors import FitError, HeartsplineError, InputError
from heartspline.fitting import distance, fit, fit_points
from heartspline.imaging import Volume, extract
from heartspline.io import read
from heartspline.models import CartesianModel, CylindricalModel, RadialModel, model_from_dict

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
