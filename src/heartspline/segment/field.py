r"""The explicit surface of the active contour: a tensor-product B-spline over (slice, angle).

A surface is the radius :math:`r(\theta, z) = \sum_{ij} c_{ij} N_i(z) P_j(\theta)` about the
long axis, with :math:`P_j` periodic cubic B-splines in the angle (the surface is closed
around the axis) and :math:`N_i` clamped B-splines over the height of the structure. Only
the control values :math:`c_{ij}` move. On the sampling grid (the image slices
:math:`z_k` and ray angles :math:`\theta_m`) the surface is :math:`R = B_z C B_\theta^T`.

BEAS (Barbosa et al., IEEE TIP 2012) moves the control values by the image force
:math:`G` (one value per ray) filtered through the B-spline basis; here the filter is the
regularised least-squares projection of each direction,

.. math::

    \Delta C = A_z G A_\theta^T, \qquad
    A = (B^T B + \lambda D^T D)^{-1} B^T,

with :math:`D` the second-difference matrix of the control values: the spline's own
smoothness is the regulariser, set by the number of control values and :math:`\lambda`.
The two directions are solved separately (the tensor structure; cf. splipy's
``least_square_fit``), so a step costs two small matrix products.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.spline.basis import design_matrix
from heartspline.spline.knots import clamped_uniform, periodic_uniform

__all__ = ["SplineField"]


def _second_differences(n: int, periodic: bool) -> FloatArray:
    d = np.zeros((n if periodic else max(n - 2, 0), n))
    for i in range(d.shape[0]):
        for j, w in zip((i, i + 1, i + 2), (1.0, -2.0, 1.0), strict=True):
            d[i, j % n] += w
    return d


def _smoother(b: FloatArray, lam: float, periodic: bool) -> FloatArray:
    d = _second_differences(b.shape[1], periodic)
    normal = b.T @ b + lam * d.T @ d + 1e-10 * np.eye(b.shape[1])
    return np.asarray(np.linalg.solve(normal, b.T))


@dataclass(frozen=True)
class SplineField:
    r"""A scalar B-spline field on the (slice, angle) sampling grid.

    Attributes
    ----------
    basis_z : ndarray, shape (K, n_z)
        Clamped basis at the slice heights.
    basis_theta : ndarray, shape (M, n_theta)
        Periodic cubic basis at the ray angles.
    filter_z : ndarray, shape (n_z, K)
        Regularised least squares :math:`A_z`.
    filter_theta : ndarray, shape (n_theta, M)
        Regularised least squares :math:`A_\theta`.
    """

    basis_z: FloatArray
    basis_theta: FloatArray
    filter_z: FloatArray
    filter_theta: FloatArray

    @classmethod
    def on_grid(cls, heights_mm: ArrayLike, n_angles: int, *, n_theta: int = 12,
                z_spacing_mm: float = 15.0, smoothing: float = 0.1) -> SplineField:
        r"""Build the field for slices at ``heights_mm`` and ``n_angles`` equal angles.

        Parameters
        ----------
        heights_mm : array_like, shape (K,)
            Slice heights along the long axis, increasing, mm.
        n_angles : int
            Rays per slice, ``M``.
        n_theta : int
            Control values around the axis (periodic cubic).
        z_spacing_mm : float
            About this many mm between control rows along the axis (at least 1 row per
            slice is never exceeded; one slice gives a single row, a constant in z).
        smoothing : float
            :math:`\lambda`, relative to the mean diagonal of :math:`B^T B`.
        """
        h = np.asarray(heights_mm, dtype=float).ravel()
        if len(h) < 1 or np.any(np.diff(h) <= 0):
            raise InputError(f"slice heights must be increasing; got {h.tolist()}")
        u = np.arange(n_angles) / n_angles
        b_t = design_matrix(u, periodic_uniform(n_theta, 3), 3, periodic=True).toarray()
        span = float(h[-1] - h[0])
        n_z = int(min(len(h), max(2, round(span / z_spacing_mm) + 2))) if len(h) > 1 else 1
        if n_z == 1:
            b_z = np.ones((len(h), 1))
        else:
            k = min(3, n_z - 1)
            b_z = design_matrix((h - h[0]) / span, clamped_uniform(n_z, k), k).toarray()

        def filt(b: FloatArray, periodic: bool) -> FloatArray:
            scale = float(np.mean(np.diag(b.T @ b)))
            return _smoother(b, smoothing * scale, periodic) if b.shape[1] > 2 else \
                np.asarray(np.linalg.pinv(b))
        return cls(b_z, b_t, filt(b_z, False), filt(b_t, True))

    @property
    def shape(self) -> tuple[int, int]:
        """Control net shape ``(n_z, n_theta)``."""
        return (self.basis_z.shape[1], self.basis_theta.shape[1])

    def values(self, control: FloatArray) -> FloatArray:
        """Field on the grid, ``B_z C B_theta^T``, shape (K, M)."""
        return np.asarray(self.basis_z @ control @ self.basis_theta.T)

    def project(self, samples: ArrayLike) -> FloatArray:
        """Control values whose field best matches ``samples`` (K, M): ``A_z S A_theta^T``."""
        s = np.asarray(samples, dtype=float)
        return np.asarray(self.filter_z @ s @ self.filter_theta.T)
