"""Is the myocardium a wall? Radial thickness between an endocardium and an epicardium.

A plausibility check, not the regional analysis (:mod:`~heartspline.analysis.regional_models`
measures thickness along the normal per AHA segment): on planes across the cavity the
two sections are compared along rays from the cavity's centroid, which needs nothing
but the models, never fails on a model whose angle is not monotone, and tells where the
epicardium crosses inside the endocardium (negative thickness).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.analysis.slabs import cross_sections
from heartspline.geometry.frames import AxisFrame
from heartspline.models import ModelBase

__all__ = ["WALL_MIN_MM", "radial_wall_thickness", "thin_wall_fraction"]

#: A myocardium thinner than this (mm) is not plausible over a large part of the LV.
WALL_MIN_MM = 2.0


def _polar(xy: FloatArray, centre: FloatArray, angles: FloatArray) -> FloatArray:
    """Radius of a closed polygon along rays from ``centre`` at ``angles`` (first crossing)."""
    d = xy - centre
    phi = np.arctan2(d[:, 1], d[:, 0])
    r = np.hypot(d[:, 0], d[:, 1])
    order = np.argsort(phi)
    phi, r = phi[order], r[order]
    return np.interp(angles, np.concatenate([phi - 2 * np.pi, phi, phi + 2 * np.pi]),
                     np.concatenate([r, r, r]))


def radial_wall_thickness(endo: ModelBase, epi: ModelBase, frame: AxisFrame,
                          heights_mm: ArrayLike, n_angles: int = 180) -> FloatArray:
    """Epicardial minus endocardial radius on rays from the cavity centroid, per plane.

    Parameters
    ----------
    endo, epi : ModelBase
        Closed models of the two borders.
    frame : AxisFrame
        The planes are perpendicular to ``frame.axis`` (a short-axis stack's frame).
    heights_mm : array_like, shape (k,)
        Heights of the planes along ``frame.axis``; both models must reach them.
    n_angles : int
        Rays per plane.

    Returns
    -------
    ndarray, shape (k, n_angles)
        Thickness, mm; negative where the epicardium lies inside the endocardium.
    """
    h = np.atleast_1d(np.asarray(heights_mm, dtype=float))
    inner = cross_sections(endo, frame, h)
    outer = cross_sections(epi, frame, h)
    angles = np.linspace(-np.pi, np.pi, n_angles, endpoint=False)
    out = np.empty((len(h), n_angles))
    for k in range(len(h)):  # one plane at a time: a few hundred vertices each
        c = inner[k].mean(axis=0)
        out[k] = _polar(outer[k], c, angles) - _polar(inner[k], c, angles)
    return out


def thin_wall_fraction(thickness_mm: ArrayLike, minimum_mm: float = WALL_MIN_MM
                       ) -> dict[str, float]:
    """Share of the wall thinner than ``minimum_mm`` and share with the borders crossed.

    Returns
    -------
    dict
        ``thin_fraction`` (thickness < minimum), ``crossed_fraction`` (thickness < 0),
        ``median_mm``.
    """
    t = np.asarray(thickness_mm, dtype=float)
    return {"thin_fraction": float(np.mean(t < minimum_mm)),
            "crossed_fraction": float(np.mean(t < 0.0)), "median_mm": float(np.median(t))}
