"""Cartesian <-> cylindrical coordinates, the paper's eq. 5, vectorised.

The angle convention is the paper's: theta in [0, 2 pi), measured from +x towards +y.
Where the paper leaves the angle undefined (x = y = 0) we return r = 0 and theta = 0.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray

__all__ = ["from_cylindrical", "theta_of", "to_cylindrical", "unwrap_closed"]

TWO_PI = 2.0 * np.pi


def theta_of(x: ArrayLike, y: ArrayLike, out: FloatArray | None = None) -> FloatArray:
    """Angle of eq. 5 in [0, 2 pi), with theta = 0 where x = y = 0.

    Parameters
    ----------
    x, y : array_like
        Coordinates relative to the axis, mm; broadcast together.
    out : ndarray, optional
        A float64 array of the broadcast shape to write the angles into (1-D or more).

    Returns
    -------
    ndarray
        theta in radians, in [0, 2 pi).

    Notes
    -----
    Eq. 5 of the paper, case by case: x = 0, y > 0 -> pi/2; x = 0, y < 0 -> 3 pi/2;
    x > 0, y >= 0 -> atan(y/x); x < 0 -> pi + atan(y/x); x > 0, y < 0 ->
    2 pi + atan(y/x). ``arctan2`` gives the same values after folding into [0, 2 pi).

    Examples
    --------
    >>> float(theta_of(0.0, -1.0)) == 1.5 * np.pi
    True
    >>> float(theta_of(0.0, 0.0))
    0.0
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    theta = np.atleast_1d(np.arctan2(y, x) if out is None else np.arctan2(y, x, out=out))
    # arctan2(-0.0, x<0) gives -pi where eq. 5 gives pi; fold negatives up by one turn
    # (a product, not a masked assignment: a quarter of the time on 10^6 points) and any
    # rounding to 2 pi back to 0.
    theta += TWO_PI * (theta < 0.0)
    if theta.max(initial=0.0) >= TWO_PI:
        theta[theta >= TWO_PI] -= TWO_PI
    x1 = np.atleast_1d(x)
    if (x1 == 0.0).any():
        theta[(x1 == 0.0) & (np.atleast_1d(y) == 0.0)] = 0.0
    return theta.reshape(x.shape if x.shape == y.shape else np.broadcast_shapes(x.shape, y.shape))


def to_cylindrical(points: ArrayLike) -> FloatArray:
    """Convert (x, y, z) points to (r, theta, z), eq. 5.

    Parameters
    ----------
    points : array_like, shape (..., 3)
        Cartesian points, mm, relative to an axis along z through the origin.

    Returns
    -------
    ndarray, shape (..., 3)
        (r in mm, theta in [0, 2 pi) radians, z in mm).
    """
    p = np.asarray(points, dtype=float)
    x, y = p[..., 0], p[..., 1]
    out = np.empty(p.shape)
    # sqrt(x^2 + y^2) is within an ulp of hypot for any radius in mm, at a third the time
    np.sqrt(x * x + y * y, out=out[..., 0])
    out[..., 1] = theta_of(x, y)
    out[..., 2] = p[..., 2]
    return out


def from_cylindrical(rtz: ArrayLike) -> FloatArray:
    """Convert (r, theta, z) to (x, y, z); theta may be any real (not only [0, 2 pi)).

    Parameters
    ----------
    rtz : array_like, shape (..., 3)
        r in mm, theta in radians, z in mm.

    Returns
    -------
    ndarray, shape (..., 3)
        Cartesian points, mm.
    """
    c = np.asarray(rtz, dtype=float)
    r, t, z = c[..., 0], c[..., 1], c[..., 2]
    return np.stack([r * np.cos(t), r * np.sin(t), z], axis=-1)


def unwrap_closed(theta: ArrayLike, axis: int = 0) -> FloatArray:
    """Unwrap angles along ``axis`` so that they increase continuously around a loop.

    The first sample keeps its value in [0, 2 pi); each later sample is moved by a
    multiple of 2 pi to lie within pi of its predecessor (``numpy.unwrap``). A closed
    loop sampled counter-clockwise then ends near ``theta[0] + 2 pi``.

    Parameters
    ----------
    theta : array_like
        Angles in radians.
    axis : int, optional
        Axis along which the loop runs.

    Returns
    -------
    ndarray
        Unwrapped angles, same shape as ``theta``.
    """
    return np.unwrap(np.asarray(theta, dtype=float), axis=axis)
