r"""CylindricalModel: r, theta and z splined (the paper's eq. 6), closed by default."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from math import factorial
from typing import ClassVar

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.models.base import Components, ModelBase, _to_world
from heartspline.spline._refine import greville
from heartspline.spline.surface import BSplineSurface

__all__ = ["CylindricalModel"]

TWO_PI = 2.0 * np.pi
_TRIG_TOL = 2.0**-56  # Taylor remainder allowed in cos and sin (an eighth of an ulp of 1)
_MAX_TERMS = 4        # per series; beyond that numpy's cos and sin are cheaper
_ROW_TOL = 2.0**-47   # spread of a theta row taken as none (8 ulps of 2 pi)


def _taylor_terms(bound: float) -> tuple[int, int] | None:
    """Terms of the sine and cosine series that reach :data:`_TRIG_TOL` for |x| <= bound.

    The alternating series' remainder is below its first omitted term, ``bound^(2k+1) /
    (2k+1)!`` for the sine after k terms and ``bound^(2k) / (2k)!`` for the cosine.
    ``None`` when either needs more than :data:`_MAX_TERMS`.
    """
    ks = next((k for k in range(1, _MAX_TERMS + 1)
               if bound ** (2 * k + 1) / factorial(2 * k + 1) <= _TRIG_TOL), None)
    kc = next((k for k in range(1, _MAX_TERMS + 1)
               if bound ** (2 * k) / factorial(2 * k) <= _TRIG_TOL), None)
    return None if ks is None or kc is None else (ks, kc)


def _series(x2: FloatArray, coeffs: list[float]) -> FloatArray | float:
    """Horner sum of ``coeffs[k] x2^k``; the constant itself for a single term."""
    acc: FloatArray | float = coeffs[-1]
    for c in reversed(coeffs[:-1]):
        acc = acc * x2 + c
    return acc


def _cos_sin(delta: FloatArray, c: FloatArray, s: FloatArray, terms: tuple[int, int],
             overwrite: bool = False) -> tuple[FloatArray, FloatArray]:
    r""":math:`(\cos\theta, \sin\theta)` for :math:`\theta = 2 \pi u + \delta`.

    ``c, s`` the turn's cosine and sine, ``delta`` the small offset, ``terms`` those of
    :func:`_taylor_terms` for its bound. ``overwrite``: ``delta`` is scratch, and the
    sine may be computed in its place (one fresh array fewer).
    """
    if terms == (1, 1):  # |delta| at rounding level: cos = 1 and sin = delta exactly
        x = np.multiply(s, delta)
        np.subtract(c, x, out=x)
        y = delta if overwrite else np.empty(np.broadcast_shapes(c.shape, delta.shape))
        np.multiply(c, delta, out=y)
        y += s
        return x, y
    x2 = delta * delta
    sin_d = delta * _series(x2, [(-1) ** k / factorial(2 * k + 1) for k in range(terms[0])])
    cos_d = _series(x2, [(-1) ** k / factorial(2 * k) for k in range(terms[1])])
    return c * cos_d - s * sin_d, s * cos_d + c * sin_d


def _angle_cos_sin(u: FloatArray, delta: FloatArray) -> tuple[FloatArray, FloatArray]:
    r""":math:`(\cos\theta, \sin\theta)` for :math:`\theta = 2 \pi u + \delta`, one sample each.

    By the sum formulas, so that the offset keeps its own digits.
    """
    turn = TWO_PI * u
    c, s = np.cos(turn), np.sin(turn)
    cd, sd = np.cos(delta), np.sin(delta)
    return c * cd - s * sd, s * cd + c * sd


@dataclass(frozen=True)
class CylindricalModel(ModelBase):
    r"""Eq. 6: :math:`r(u,v)`, :math:`\theta(u,v)`, :math:`z(u,v)` over one basis.

    ``surface.control_points`` has shape (nu, nv, 3) holding (r mm, theta rad, z mm)
    in the long-axis frame. A closed model is periodic in u with
    ``surface.lift_u = (0, 2 pi, 0)``: theta is stored unwrapped and grows by one turn
    around the loop, so it is never splined across the 2 pi -> 0 jump and the surface
    is :math:`C^{p-1}` across the seam. ``closed=False`` is the paper's open surface,
    clamped in u, whose seam need not meet.
    """

    kind: ClassVar[str] = "cylindrical"

    @cached_property
    def _turn_offset(self) -> tuple[BSplineSurface, float] | None:
        """(r, theta - 2 pi u, z) as one unlifted spline, and a bound on |theta - 2 pi u|.

        The lift and the control values 2 pi x Greville reproduce the turn 2 pi u exactly
        (Marsden), so the rest is the offset spline; by the convex hull property its
        largest control value bounds it. ``None`` unless the surface carries the lift
        ``(0, 2 pi, 0)`` of a closed model.
        """
        s = self.surface
        if s.lift_u is None or not np.array_equal(s.lift_u, [0.0, TWO_PI, 0.0]):
            return None
        net = s.control_points.copy()
        net[:, :, 1] -= TWO_PI * greville(s.knots_u, s.degree_u)[: s.shape[0], None]
        offset = BSplineSurface(s.knots_u, s.knots_v, net, s.degree_u, s.degree_v, True)
        return offset, float(np.abs(net[:, :, 1]).max())

    def evaluate(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        """World points (N, 3) at scattered parameters, as :meth:`ModelBase.evaluate`.

        The cosine and sine are written over fresh rows of the spline values (one
        temporary instead of four).
        """
        uu, vv = self._params(u, v)
        r, t, z = self.surface.evaluate(uu, vv).T  # fresh rows, channel first
        x = np.cos(t)
        x *= r
        np.sin(t, out=t)
        t *= r
        return _to_world(self.frame, (x, t, z), True)

    @cached_property
    def _angle_in_u(self) -> bool:
        r"""Whether theta depends on u alone: each u row of the offset's theta net is constant.

        Constant to :data:`_ROW_TOL` rad, the rounding that a fit leaves in angles its
        data share: theta then differs from its value on the first column by no more
        than that anywhere (convex hull), a point moves by at most r times it (7e-13 mm
        at r = 100 mm), and :math:`\theta_v` is dropped.
        """
        turn = self._turn_offset
        if turn is None:
            return False
        delta = turn[0].control_points[:, :, 1]
        return bool(np.ptp(delta, axis=1).max() <= _ROW_TOL)

    def evaluate_grid(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        r"""World points on the grid ``u x v``, shape (Mu, Mv, 3), mm.

        With :math:`\theta = 2 \pi u + \delta(u, v)`, :math:`\cos \theta = \cos 2\pi u
        \cos \delta - \sin 2 \pi u \sin \delta`: the turn's cosine and sine are taken once
        per u sample, and a small offset :math:`\delta` (a closed model fitted to data
        has :math:`|\delta|` at rounding level) by a few terms of its Taylor series,
        accurate to 1e-17, instead of a cosine and a sine at every grid point. Where
        theta depends on u alone (:meth:`_grid_angle_in_u`) no work per grid point is
        left but one matrix product, straight into the result.
        """
        turn = self._turn_offset
        if turn is not None and self._angle_in_u:
            return self._grid_angle_in_u(turn[0], *self._params(u, v))
        terms = None if turn is None else _taylor_terms(turn[1])
        if turn is None or terms is None:
            return super().evaluate_grid(u, v)
        uu, vv = self._params(u, v)
        r, delta, z = np.moveaxis(turn[0].evaluate_grid(uu, vv), -1, 0)  # fresh planes
        c, s = np.cos(TWO_PI * uu)[:, None], np.sin(TWO_PI * uu)[:, None]
        x, y = _cos_sin(delta, c, s, terms, overwrite=True)
        x *= r
        y *= r
        return _to_world(self.frame, (x, y, z), True)

    def _grid_angle_in_u(self, offset: BSplineSurface, u: FloatArray, v: FloatArray
                         ) -> FloatArray:
        r""":meth:`evaluate_grid` where theta depends on u alone (:attr:`_angle_in_u`).

        A world coordinate is then :math:`r (\cos\theta\, R_{0k} + \sin\theta\,
        R_{1k}) + z R_{2k} + o_k`, whose factors of r and z depend on u alone: they
        scale the rows of ``B_u P`` (:meth:`~BSplineSurface.u_factor`), and one product
        with ``B_v`` per u sample writes the (Mu, Mv, 3) result.
        """
        left = offset.u_factor(u)  # (3, Mu, nv): r, delta, z
        cos_t, sin_t = _angle_cos_sin(u, left[1, :, 0])
        rot = self.frame.rotation
        ring = np.outer(cos_t, rot[0])  # (Mu, 3): the radial direction at theta, world
        ring += np.outer(sin_t, rot[1])
        rows = left[0][:, :, None] * ring[:, None, :]
        rows += left[2][:, :, None] * rot[2]
        out = np.matmul(offset.v_basis(v), rows)
        if self.frame.origin.any():
            out += self.frame.origin
        return np.asarray(out)

    def local_derivatives_grid(self, u: ArrayLike, v: ArrayLike
                               ) -> tuple[Components, Components, Components]:
        r"""Local points and partial derivatives on the grid ``u x v`` (see the base class).

        As :meth:`evaluate_grid`: the angle's cosine and sine from the turn's, taken once
        per u sample, and the small offset's series (:math:`\theta_u = 2 \pi +
        \delta_u`, :math:`\theta_v = \delta_v`), no cosine or sine per grid point; where
        theta depends on u alone, :meth:`_derivatives_angle_in_u`.
        """
        turn = self._turn_offset
        if turn is not None and self._angle_in_u:
            return self._derivatives_angle_in_u(turn[0], *self._params(u, v))
        terms = None if turn is None else _taylor_terms(turn[1])
        if turn is None or terms is None:
            return super().local_derivatives_grid(u, v)
        uu, vv = self._params(u, v)
        off = turn[0]
        r, delta, z = np.moveaxis(off.evaluate_grid(uu, vv), -1, 0)
        ru, du_, zu = np.moveaxis(off.evaluate_grid(uu, vv, 1, 0), -1, 0)
        rv, dv_, zv = np.moveaxis(off.evaluate_grid(uu, vv, 0, 1), -1, 0)
        cos_t, sin_t = _cos_sin(delta, np.cos(TWO_PI * uu)[:, None],
                                np.sin(TWO_PI * uu)[:, None], terms)
        tu = du_ + TWO_PI

        def chain(dr: FloatArray, dt: FloatArray, dz: FloatArray) -> Components:
            rdt = r * dt
            return dr * cos_t - rdt * sin_t, dr * sin_t + rdt * cos_t, dz

        return (r * cos_t, r * sin_t, z), chain(ru, tu, zu), chain(rv, dv_, zv)

    def _derivatives_angle_in_u(self, offset: BSplineSurface, u: FloatArray, v: FloatArray
                                ) -> tuple[Components, Components, Components]:
        r""":meth:`local_derivatives_grid` where theta depends on u alone.

        :math:`\theta_v = 0` and :math:`\theta_u = 2 \pi + \delta_u(u)`, so the points and
        both derivatives are products of rows that depend on u alone (those of
        :meth:`_grid_angle_in_u`) with ``B_v`` or its derivative: three matrix
        products, no work per grid point.
        """
        left, left_u = offset.u_factor(u), offset.u_factor(u, 1)  # (3, Mu, nv) each
        cos_t, sin_t = (a[:, None] for a in _angle_cos_sin(u, left[1, :, 0]))
        r, r_u = left[0], left_u[0]
        r_tu = r * (left_u[1, :, :1] + TWO_PI)  # r theta_u
        rows = np.stack([r * cos_t, r * sin_t, left[2]])
        rows_u = np.stack([r_u * cos_t - r_tu * sin_t, r_u * sin_t + r_tu * cos_t, left_u[2]])
        basis_v = offset.v_basis(v)
        s, s_u = rows @ basis_v.T, rows_u @ basis_v.T
        s_v = rows @ offset.v_basis(v, 1).T
        return (s[0], s[1], s[2]), (s_u[0], s_u[1], s_u[2]), (s_v[0], s_v[1], s_v[2])

    def _to_local(self, values: FloatArray, u: FloatArray, v: FloatArray) -> Components:
        r, t, z = values
        return r * np.cos(t), r * np.sin(t), z

    def _local_derivatives(self, values: FloatArray, du: FloatArray, dv: FloatArray,
                           u: FloatArray, v: FloatArray) -> tuple[Components, Components]:
        r, t = values[0], values[1]
        c, s = np.cos(t), np.sin(t)

        def chain(d: FloatArray) -> Components:
            return d[0] * c - r * s * d[1], d[0] * s + r * c * d[1], d[2]

        return chain(du), chain(dv)
