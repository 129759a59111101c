"""Where rays from the origin of a plane meet a polygon around it."""

from __future__ import annotations

import numpy as np

from heartspline._typing import FloatArray

__all__ = ["ray_polygon_distance"]


def ray_polygon_distance(directions: FloatArray, polygon: FloatArray) -> FloatArray:
    """Distance along unit rays from the origin to the first crossing of a polygon.

    Parameters
    ----------
    directions : ndarray, shape (n, 2)
        Unit ray directions in the plane.
    polygon : ndarray, shape (m, 2)
        Closed polygon (the last vertex joins the first), in the same units as the result.

    Returns
    -------
    ndarray, shape (n,)
        The nearest crossing along each ray; ``inf`` where a ray misses the polygon.
    """
    d = np.asarray(directions, dtype=float)
    p = np.asarray(polygon, dtype=float)
    e = np.roll(p, -1, axis=0) - p
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    safe = np.where(np.abs(den) > 1e-12, den, np.nan)
    t = (p[None, :, 0] * e[None, :, 1] - p[None, :, 1] * e[None, :, 0]) / safe
    s = (p[None, :, 0] * d[:, None, 1] - p[None, :, 1] * d[:, None, 0]) / safe
    ok = (s >= -1e-9) & (s <= 1 + 1e-9) & (t > 0)
    return np.asarray(np.where(ok, t, np.inf).min(axis=1))
