r"""The outward bias of a fitted radius under noise, and its removal.

A point on a circle of radius :math:`r` displaced by isotropic noise of standard
deviation :math:`\sigma` per coordinate has distance
:math:`\sqrt{(r + e_1)^2 + e_2^2} \approx r + e_1 + e_2^2 / (2r)` from the axis, whose
mean is :math:`r + \sigma^2 / (2r)`: the tangential noise component only ever adds
radius. A least-squares fit of r(theta, z) inherits that bias, so noisy contours give
a surface about :math:`\sigma^2/(2r)` too far out (0.1 mm for sigma = 2 mm, r = 20 mm,
a volume bias of about +1 %). A Cartesian fit whose parameters come from the same noisy
angles is biased alike (the test suite measures both): the mean of the points seen at
one angle lies outside the circle, whatever coordinates are splined.

The remedy here estimates :math:`\sigma^2` from the radial residuals of the fit and
moves every radial control value in by :math:`\hat\sigma^2 / (2 r_{ij})`; the test suite
measures the bias before and after.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from heartspline.errors import InputError
from heartspline.fitting.prepare import Prepared
from heartspline.models import CylindricalModel, ModelBase, RadialModel

__all__ = ["debias_radius"]


def debias_radius(model: ModelBase, prep: Prepared) -> ModelBase:
    """Return ``model`` with the noise bias of its radius removed.

    Parameters
    ----------
    model : CylindricalModel or RadialModel
        A fit to the prepared data ``prep``.
    prep : heartspline.fitting.prepare.Prepared
        The data it was fitted to.

    Returns
    -------
    ModelBase
        ``info["debias"]`` holds the estimated noise sigma (mm) and the mean shift (mm).
    """
    if not isinstance(model, CylindricalModel | RadialModel):
        raise InputError("debias applies to radial channels: cylindrical and radial models; "
                         "a Cartesian fit has no first-order radial bias")
    s = model.surface
    u = np.mod(prep.u, 1.0) if model.closed else prep.u
    r_fit = s.evaluate(u, prep.v)[:, 0]
    sigma2 = float(np.mean((prep.values[:, 0] - r_fit) ** 2))
    net = s.control_points.copy()
    r = net[:, :, 0]
    shift = np.where(r > 0, sigma2 / (2.0 * np.maximum(r, 1e-9)), 0.0)
    net[:, :, 0] = r - shift
    surf = dataclasses.replace(s, control_points=net)
    info = {**model.info, "debias": {"sigma_mm": float(np.sqrt(sigma2)),
                                     "mean_shift_mm": float(shift[r > 0].mean())}}
    return dataclasses.replace(model, surface=surf, info=info)
