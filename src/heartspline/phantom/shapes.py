r"""The phantoms' exact truth: analytic surfaces with their measures, and two factories.

:class:`AnalyticSurface` is the :class:`~heartspline.phantom.surface.StarSurface` of
:mod:`heartspline.phantom.surface` (the formula, the radius and its derivatives) with its
volume and area (:mod:`heartspline.phantom.measure`, Gauss-Legendre panels) and its exact
point-to-surface distance (:mod:`heartspline.phantom.closest`, damped Newton) as methods.
Those two modules take a ``StarSurface``, so every import inside the subpackage points
one way: ``shapes -> measure, closest -> surface``.
"""

from __future__ import annotations

from dataclasses import dataclass

from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.geometry import AxisFrame
from heartspline.phantom.closest import closest_points as _closest_points
from heartspline.phantom.measure import surface_measures
from heartspline.phantom.surface import Bump, StarSurface

__all__ = ["AnalyticSurface", "Bump", "prolate_spheroid", "truncated_prolate"]


@dataclass(frozen=True)
class AnalyticSurface(StarSurface):
    """A closed star-shaped surface about a long axis with an exact analytic radius.

    The geometry and its parameters are those of :class:`~heartspline.phantom.surface.
    StarSurface` (see there, and :mod:`heartspline.phantom.surface` for the formula); this
    class adds the exact measures (volume, areas) and the exact point-to-surface distance.
    Instances are immutable; build variants with :func:`dataclasses.replace`.
    """

    # -- measures and distance (implemented one floor down) --------------------------
    def volume_ml(self, n_nodes: int = 48) -> float:
        """Enclosed volume, ml, by Gauss-Legendre panel quadrature (see ``measure``)."""
        return surface_measures(self, n_nodes)["volume_ml"]

    def surface_area_cm2(self, include_cap: bool = True, n_nodes: int = 48) -> float:
        """Surface area, cm^2: lateral surface plus, if ``include_cap``, the flat base disc."""
        m = surface_measures(self, n_nodes)
        return m["surface_area_cm2"] if include_cap else m["lateral_area_cm2"]

    def distance(self, points: ArrayLike) -> FloatArray:
        """Unsigned Euclidean distance, mm, from world points (..., 3) to the surface.

        The surface includes the flat base cap of an open-top surface. See
        :func:`heartspline.phantom.closest.closest_points` for the method and accuracy.
        """
        return _closest_points(self, points)[0]

    def closest_points(self, points: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Distance, mm, shape (...), and the closest surface points, world (..., 3) mm."""
        return _closest_points(self, points)


def prolate_spheroid(a: float, c: float, frame: AxisFrame | None = None) -> AnalyticSurface:
    """Full spheroid with equatorial semi-axis ``a`` and polar semi-axis ``c``, mm.

    Centred on the frame origin: z_apex = -c, z_base = +c, ``r^2 = 4 a^2 s (1 - s)``.
    """
    if not (a > 0 and c > 0):
        raise InputError(f"spheroid semi-axes must be > 0 mm; got a={a}, c={c}")
    return AnalyticSurface(frame or AxisFrame(), -float(c), float(c), (4.0 * a * a,),
                           closed_top=True)


def truncated_prolate(a: float, c: float, height: float,
                      frame: AxisFrame | None = None) -> AnalyticSurface:
    """Spheroid (semi-axes ``a``, ``c`` mm) from its apex pole, cut at ``height`` mm.

    The apex is at the frame origin (z_apex = 0), the flat base at z' = ``height`` with
    ``0 < height < 2 c``; with ``h = height / c``, ``r^2 = a^2 h s (2 - h s)``.
    """
    if not (a > 0 and c > 0 and 0 < height < 2 * c):
        raise InputError(f"need a > 0, c > 0 and 0 < height < 2 c (mm); got a={a}, c={c}, "
                         f"height={height}")
    h = height / c
    return AnalyticSurface(frame or AxisFrame(), 0.0, float(height),
                           (2.0 * a * a * h, -a * a * h * h))
