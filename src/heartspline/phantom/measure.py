r"""Volume and surface area of a :class:`StarSurface` by panel Gauss-Legendre quadrature.

In the smooth parameters (theta, tau) of :mod:`heartspline.phantom.surface`
(``z = z_apex + H s(tau)``, ``s = tau^2`` or ``sin^2(pi tau / 2)``):

.. math::

    V = \int_0^{2\pi}\!\!\int_0^1 \tfrac12 r^2 z_\tau \, d\tau\, d\theta, \qquad
    A_{lat} = \int\!\!\int \sqrt{z_\tau^2 (r^2 + r_\theta^2) + r^2 r_\tau^2}
              \, d\tau\, d\theta, \qquad
    A_{cap} = \int_0^{2\pi} \tfrac12 r(\theta, z_{base})^2 \, d\theta .

Both integrands are analytic in (theta, tau) except across the edges of the bumps'
supports, where the C^3 window makes them piecewise analytic. The domain is therefore cut
into panels at every support edge (theta_j +- omega_j, tau at z_j +- h_j) and each panel
gets an n-point Gauss-Legendre rule in each direction; the error then decays
exponentially in n. With the default n = 48 the relative error is below 1e-12 for the
phantoms of this package (checked in the tests against closed forms for spheroids and by
refinement n -> 2 n for the heart); :func:`surface_measures` reports the refinement change.
"""

from __future__ import annotations

import numpy as np

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.phantom.surface import StarSurface

__all__ = ["surface_measures"]

TWO_PI = 2.0 * np.pi


def _panel_rule(breaks: FloatArray, n: int) -> tuple[FloatArray, FloatArray]:
    """Composite n-point Gauss-Legendre nodes and weights over consecutive breakpoints."""
    x, w = np.polynomial.legendre.leggauss(n)
    a, b = breaks[:-1, None], breaks[1:, None]
    nodes = 0.5 * (b - a) * x[None, :] + 0.5 * (a + b)
    weights = 0.5 * (b - a) * w[None, :]
    return nodes.ravel(), weights.ravel()


def _breaks(surface: StarSurface) -> tuple[FloatArray, FloatArray]:
    th = [0.0, TWO_PI]
    su: list[float] = [0.0, 1.0]
    for b in surface.bumps:
        if b.half_width_theta < np.pi:
            th += [float(np.mod(b.theta0 - b.half_width_theta, TWO_PI)),
                   float(np.mod(b.theta0 + b.half_width_theta, TWO_PI))]
        for zz in (b.z0 - b.half_width_z, b.z0 + b.half_width_z):
            s = (zz - surface.z_apex) / surface.height
            if 0.0 < s < 1.0:
                su.append(float(surface._tau_of_s(np.asarray(s))))
    tb = np.unique(np.asarray(th))
    ub = np.unique(np.asarray(su))
    return tb[np.diff(tb, prepend=-1.0) > 1e-14], ub[np.diff(ub, prepend=-1.0) > 1e-14]


def _integrals(surface: StarSurface, n: int) -> tuple[float, float, float]:
    """(volume mm^3, lateral area mm^2, cap area mm^2) with n nodes per panel and axis."""
    tb, ub = _breaks(surface)
    th, wt = _panel_rule(tb, n)
    ta, wu = _panel_rule(ub, n)
    vol = lat = 0.0
    chunk = max(1, 400_000 // th.size)
    for i in range(0, ta.size, chunk):
        tt, uu = np.meshgrid(th, ta[i:i + chunk], indexing="ij")
        ev = surface._eval(tt, uu, order=1)
        w2 = wt[:, None] * wu[None, i:i + chunk]
        vol += float(np.sum(w2 * 0.5 * ev.r**2 * ev.z_u))
        dens = np.sqrt(ev.z_u**2 * (ev.r**2 + ev.r_t**2) + ev.r**2 * ev.r_u**2)
        lat += float(np.sum(w2 * dens))
    cap = 0.0
    if not surface.closed_top:
        rb = surface._eval(th, np.ones_like(th), order=0).r
        cap = float(np.sum(wt * 0.5 * rb**2))
    return vol, lat, cap


def surface_measures(surface: StarSurface, n_nodes: int = 48) -> dict[str, float]:
    """Volume and areas of an analytic surface, with a refinement error estimate.

    Parameters
    ----------
    surface : StarSurface
        The surface; every :class:`~heartspline.phantom.AnalyticSurface` is one.
    n_nodes : int, optional
        Gauss-Legendre nodes per panel and direction (>= 4).

    Returns
    -------
    dict
        ``volume_ml``, ``lateral_area_cm2``, ``cap_area_cm2``, ``surface_area_cm2``
        (lateral + cap), and ``quadrature_rel_change``: the largest relative change of
        those numbers between ``n_nodes // 2`` and ``n_nodes`` nodes (an upper estimate of
        the error of the coarser rule, so the reported values are at least that accurate).
    """
    if n_nodes < 4:
        raise InputError(f"n_nodes must be >= 4; got {n_nodes}")
    v, lat, cap = _integrals(surface, n_nodes)
    v2, lat2, cap2 = _integrals(surface, n_nodes // 2)
    change = max(abs(v - v2) / v, abs(lat - lat2) / lat,
                 abs(cap - cap2) / cap if cap > 0 else 0.0)
    return {"volume_ml": v / 1000.0, "lateral_area_cm2": lat / 100.0,
            "cap_area_cm2": cap / 100.0, "surface_area_cm2": (lat + cap) / 100.0,
            "quadrature_rel_change": float(change)}
