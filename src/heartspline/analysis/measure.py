r"""Volume and surface area of a closed model, by quadrature on its knot spans.

Volume uses the divergence theorem on the closed surface formed by the model and a
cone cap over its base ring from the ring's centroid :math:`c` (a flat cap when the
ring is planar, as every fitted base ring is to within the fit):

.. math:: V = \frac13 \oint (X - c) \cdot n \, dA
          = \frac13 \int_0^1 \int_0^1 (S - c) \cdot (S_u \times S_v) \, du \, dv,

because the cap contributes nothing when the origin lies on it (the cone's generators
pass through :math:`c`). The integrand is evaluated at Gauss-Legendre nodes on every
knot span. For a Cartesian model it is a polynomial of degree :math:`3p-1` in u and
:math:`3q-1` in v on each span, so :math:`\lceil 3k/2 \rceil` nodes are exact; the
cylindrical and radial models carry cos and sin of theta and converge spectrally —
the default node count reaches 1e-12 relative (the test suite checks convergence).

A :class:`~heartspline.models.RadialModel` also has the direct form
:math:`V = \int\int r^2/2 \, d\theta \, dz`, which gives the same number.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.models import ModelBase, RadialModel
from heartspline.spline.curve import gauss_nodes

__all__ = ["base_ring", "measure", "model_area_cm2", "model_volume_ml", "radial_volume_ml"]


def _require_closed(model: ModelBase) -> None:
    if not model.closed:
        raise InputError("volume and area need a closed model (apex pole, periodic in u); "
                         "this one is the paper's open surface. Refit with closed=True.")


def _nodes(model: ModelBase, n_gauss: int | None) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Gauss nodes in u (Mu,) and v (Mv,) over all knot spans, and the weights (Mu, Mv)."""
    bu, bv = model.surface.breakpoints
    k = max(model.surface.degree_u, model.surface.degree_v)
    n = n_gauss or (3 * k + 3)
    xu, wu = gauss_nodes(bu, n)
    xv, wv = gauss_nodes(bv, n)
    return xu, xv, np.outer(wu, wv)


def base_ring(model: ModelBase, n: int = 720) -> FloatArray:
    """Samples of the base ring (v = 1), shape (n, 3), world mm."""
    u = np.arange(n) / n
    return model.evaluate(u, np.ones(n))


def _ring_quadrature(model: ModelBase, n_gauss: int) -> tuple[FloatArray, FloatArray,
                                                                FloatArray]:
    bu, _ = model.surface.breakpoints
    xu, wu = gauss_nodes(bu, n_gauss)
    s, su, _ = model.derivatives_grid(xu, np.ones(1))  # the ring as a grid of one row
    return s[:, 0], su[:, 0], wu


def _ring(model: ModelBase, n_gauss: int) -> tuple[FloatArray, float]:
    """Centroid of the base ring (by arc length), world mm, and the cone cap's area, mm^2."""
    s, su, w = _ring_quadrature(model, n_gauss)
    length = np.linalg.norm(su, axis=1) * w
    c = np.asarray((s * length[:, None]).sum(axis=0) / length.sum())
    return c, float(0.5 * np.sum(w * np.linalg.norm(np.cross(s - c, su), axis=1)))


def _flux_and_area(model: ModelBase, n_gauss: int | None, centre: FloatArray
                   ) -> tuple[float, float]:
    r"""Integrals of :math:`(S - c) \cdot (S_u \times S_v)`, mm^3, and of its normal's length, mm^2.

    On the tensor grid of Gauss nodes, separably, in the long-axis frame
    (:meth:`ModelBase.local_derivatives_grid`; a rotation changes neither integral).
    """
    u, v, w = _nodes(model, n_gauss)
    (x, y, z), (xu, yu, zu), (xv, yv, zv) = model.local_derivatives_grid(u, v)
    c = model.frame.to_local(centre)
    nx, ny, nz = yu * zv - zu * yv, zu * xv - xu * zv, xu * yv - yu * xv
    flux = (x - c[0]) * nx + (y - c[1]) * ny + (z - c[2]) * nz
    length = np.sqrt(nx * nx + ny * ny + nz * nz)
    return float(np.sum(w * flux)), float(np.sum(w * length))


def model_volume_ml(model: ModelBase, n_gauss: int | None = None) -> float:
    """Enclosed volume of a closed model with its base capped, ml.

    Parameters
    ----------
    model : ModelBase
        A closed model (apex pole, periodic in u).
    n_gauss : int, optional
        Gauss-Legendre nodes per knot span and direction (default 3k + 3).

    Returns
    -------
    float
        Volume in ml (1 ml = 1000 mm^3).
    """
    _require_closed(model)
    flux, _ = _flux_and_area(model, n_gauss, _ring(model, n_gauss or 12)[0])
    return flux / 3.0 / 1000.0


def radial_volume_ml(model: RadialModel, n_gauss: int | None = None) -> float:
    r"""Volume of a radial model by :math:`\int_0^1 \int_0^1 \tfrac12 r^2 \, 2\pi \, 2Hv \, du\,dv`.

    With :math:`\theta = 2\pi u` and :math:`z = z_a + H v^2` the integrand is a
    polynomial, so Gauss-Legendre on the knot spans is exact.
    """
    if not isinstance(model, RadialModel):
        raise InputError("radial_volume_ml needs a RadialModel")
    u, v, w = _nodes(model, n_gauss)
    r = model.surface.evaluate_grid(u, v)[:, :, 0]
    return float(np.sum(w * 0.5 * r * r * 2 * np.pi * 2 * model.height * v[None, :]) / 1000.0)


def model_area_cm2(model: ModelBase, include_cap: bool = False,
                   n_gauss: int | None = None) -> float:
    """Surface area of a closed model, cm^2, optionally with its base cap.

    The cap is the cone from the ring centroid (the flat cap of a planar ring).
    """
    _require_closed(model)
    _, area = _flux_and_area(model, n_gauss, np.zeros(3))
    if include_cap:
        area += _ring(model, n_gauss or 12)[1]
    return area / 100.0


def measure(model: ModelBase) -> dict[str, Any]:
    """Every geometric number of one closed model, units in the names.

    Returns
    -------
    dict
        ``volume_ml``, ``surface_area_cm2`` (the heart surface, no cap),
        ``surface_area_with_cap_cm2``, ``base_area_cm2``, ``length_mm`` (apex pole to
        the base plane along the axis), ``model``, ``degree``, ``n_control_points``.
    """
    _require_closed(model)
    apex = model.evaluate([0.0], [0.0])[0]
    c, cap_mm2 = _ring(model, 12)
    cap = cap_mm2 / 100.0
    flux, area = _flux_and_area(model, None, c)
    lateral = area / 100.0
    s = model.surface
    return {
        "volume_ml": flux / 3.0 / 1000.0,
        "surface_area_cm2": lateral,
        "surface_area_with_cap_cm2": lateral + cap,
        "base_area_cm2": cap,
        "length_mm": float(abs((c - apex) @ model.frame.axis)),
        "model": model.kind,
        "degree": [s.degree_u, s.degree_v],
        "n_control_points": model.n_control_points,
    }
