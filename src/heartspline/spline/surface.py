r"""Tensor-product B-spline surfaces (the paper's eq. 4), optionally periodic in u."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.spline._eval import (
    CHUNK,
    MAX_PATCH_DEGREE,
    dense_basis,
    patch_points,
    patch_table,
    point_basis,
    tensor_points,
)
from heartspline.spline._refine import (
    greville,
    insert_knot_clamped,
    insert_knot_periodic,
)
from heartspline.spline.basis import in_domain, local_basis, wrap_unit
from heartspline.spline.curve import _check_net

__all__ = ["BSplineSurface"]

_NORMAL_EPS = 1e-12


@dataclass(frozen=True)
class BSplineSurface:
    r"""A surface :math:`S(u, v) = \sum_i \sum_j P_{ij} N_{i,p}(u) N_{j,q}(v)` (eq. 4).

    Parameters
    ----------
    knots_u, knots_v : array_like
        Knot vectors; ``knots_u`` is the extended periodic vector when ``periodic_u``.
    control_points : array_like, shape (nu, nv, d)
        The control net (d = 3 for a Cartesian surface, 1 for a scalar field such as
        r(u, v) of a cylindrical model).
    degree_u, degree_v : int
        Degrees p and q.
    periodic_u : bool
        Closed in u (u wraps at 1), :math:`C^{p-1}` across the seam.
    lift_u : array_like, shape (d,), optional
        For periodic u only: the increment of the control points per period, so that
        control point ``i + nu`` is ``P_i + lift_u``. With ``lift_u = 2 pi`` a scalar
        field represents an angle that grows by one turn around the loop, seamlessly
        (the unwrapped theta of a closed cylindrical model).
    """

    knots_u: FloatArray
    knots_v: FloatArray
    control_points: FloatArray
    degree_u: int
    degree_v: int
    periodic_u: bool = False
    lift_u: FloatArray | None = None

    def __post_init__(self) -> None:
        tu = np.asarray(self.knots_u, dtype=float)
        tv = np.asarray(self.knots_v, dtype=float)
        c = np.asarray(self.control_points, dtype=float)
        if c.ndim == 2:
            c = c[:, :, None]
        if c.ndim != 3:
            raise InputError(f"control net must be (nu, nv, d); got shape {c.shape}")
        if not np.isfinite(c).all():
            raise InputError("control net contains NaN or inf")
        _check_net(tu, int(self.degree_u), c.shape[0], self.periodic_u, "BSplineSurface u")
        _check_net(tv, int(self.degree_v), c.shape[1], False, "BSplineSurface v")
        lift = self.lift_u
        if lift is not None:
            if not self.periodic_u:
                raise InputError("lift_u only applies to a surface periodic in u")
            lift = np.broadcast_to(np.asarray(lift, dtype=float), (c.shape[2],)).copy()
        for name, val in (("knots_u", tu), ("knots_v", tv), ("control_points", c),
                          ("lift_u", lift)):
            object.__setattr__(self, name, val)
        object.__setattr__(self, "degree_u", int(self.degree_u))
        object.__setattr__(self, "degree_v", int(self.degree_v))

    # -- shape ------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """Control net size (nu, nv)."""
        return (int(self.control_points.shape[0]), int(self.control_points.shape[1]))

    @property
    def dim(self) -> int:
        """Dimension d of the control points."""
        return int(self.control_points.shape[2])

    @property
    def breakpoints(self) -> tuple[FloatArray, FloatArray]:
        """Distinct knots of the base domain in u and in v."""
        p, q = self.degree_u, self.degree_v
        return (np.unique(self.knots_u[p:len(self.knots_u) - p]),
                np.unique(self.knots_v[q:len(self.knots_v) - q]))

    def _u(self, u: ArrayLike) -> FloatArray:
        uu = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
        return wrap_unit(uu) if self.periodic_u else uu

    @cached_property
    def _unwrapped(self) -> FloatArray:
        """The net (nu + p, nv, d) with its first p columns repeated (plus the lift) if periodic."""
        c = self.control_points
        if self.periodic_u:
            wrap = c[: self.degree_u]
            c = np.concatenate([c, wrap if self.lift_u is None else wrap + self.lift_u])
        c.flags.writeable = False
        return c

    @cached_property
    def _unwrapped_channels(self) -> FloatArray:
        """:attr:`_unwrapped` channel first, (d, nu + p, nv)."""
        c = np.ascontiguousarray(np.moveaxis(self._unwrapped, 2, 0))
        c.flags.writeable = False
        return c

    # -- evaluation -------------------------------------------------------------------
    def evaluate(self, u: ArrayLike, v: ArrayLike, du: int = 0, dv: int = 0) -> FloatArray:
        """Points or partial derivatives at scattered parameter pairs.

        Parameters
        ----------
        u, v : array_like, shape (N,)
            Parameters; v in [0, 1], u in [0, 1] (any real if periodic).
        du, dv : int, optional
            Orders of the partial derivatives.

        Returns
        -------
        ndarray, shape (N, d)
        """
        uu = self._u(u)
        vv = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
        if uu.shape != vv.shape:
            raise InputError(f"u and v must have the same length; got {uu.shape} and {vv.shape}")
        if max(self.degree_u, self.degree_v) <= MAX_PATCH_DEGREE:
            return self._evaluate_channels(uu, vv, du, dv).T
        out = np.empty((len(uu), self.dim))
        for start in range(0, len(uu), CHUNK):
            sl = slice(start, start + CHUNK)
            fu, bu = point_basis(uu[sl], self.knots_u, self.degree_u, du)
            fv, bv = point_basis(vv[sl], self.knots_v, self.degree_v, dv)
            out[sl] = tensor_points(self._unwrapped, fu, bu, fv, bv)
        return out

    @cached_property
    def _patches(self) -> dict[tuple[int, int], tuple[FloatArray, FloatArray, FloatArray]]:
        """Power-form patch tables (:func:`~heartspline.spline._eval.patch_table`) by (du, dv)."""
        return {}

    def _evaluate_channels(self, u: FloatArray, v: FloatArray, du: int = 0, dv: int = 0
                           ) -> FloatArray:
        """:meth:`evaluate` channel first, shape (d, N), by the power-form patches.

        ``u`` already modulo 1 when periodic; both are checked against the domain.
        """
        p, q = self.degree_u, self.degree_v
        u, v = in_domain(u, self.knots_u, p), in_domain(v, self.knots_v, q)
        key = (int(du), int(dv))
        if key not in self._patches:
            self._patches[key] = patch_table(self._unwrapped, self.knots_u, self.knots_v, p, q,
                                             *key)
        return patch_points(self._patches[key], self.knots_u, self.knots_v, p, q, u, v)

    def evaluate_grid(self, u: ArrayLike, v: ArrayLike, du: int = 0, dv: int = 0) -> FloatArray:
        """Points or partial derivatives on the grid ``u x v``, separably.

        Two small dense products, ``B_u @ P @ B_v^T``, per coordinate
        (:meth:`u_factor` and :meth:`v_basis`).

        Parameters
        ----------
        u : array_like, shape (Mu,)
        v : array_like, shape (Mv,)
        du, dv : int, optional

        Returns
        -------
        ndarray, shape (Mu, Mv, d)
            A view of a channel-first array: ``np.moveaxis(out, -1, 0)`` gives each
            channel as a contiguous (Mu, Mv) plane.
        """
        return np.moveaxis(self.u_factor(u, du) @ self.v_basis(v, dv).T, 0, -1)

    def u_factor(self, u: ArrayLike, du: int = 0) -> FloatArray:
        """The net contracted with the u basis, ``B_u @ P`` per channel.

        Parameters
        ----------
        u : array_like, shape (Mu,)
            Parameters in [0, 1] (any real if periodic).
        du : int, optional
            Order of the u derivative.

        Returns
        -------
        ndarray, shape (d, Mu, nv)
            Channel first: channel c of :meth:`evaluate_grid` is
            ``u_factor(u, du)[c] @ v_basis(v, dv).T``, and any factor that depends on u
            alone may be applied to these rows before that product.
        """
        first, values = local_basis(self._u(u), self.knots_u, self.degree_u, du)
        net = self._unwrapped_channels
        return np.asarray(dense_basis(first, values, net.shape[1]) @ net)

    def v_basis(self, v: ArrayLike, dv: int = 0) -> FloatArray:
        """The v basis functions (or their dv-th derivatives) at ``v``, dense.

        Parameters
        ----------
        v : array_like, shape (Mv,)
            Parameters in [0, 1].
        dv : int, optional
            Order of the v derivative.

        Returns
        -------
        ndarray, shape (Mv, nv)
            ``B_v``, the right-hand factor of :meth:`evaluate_grid` (see :meth:`u_factor`).
        """
        vv = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
        first, values = local_basis(vv, self.knots_v, self.degree_v, dv)
        return dense_basis(first, values, self.shape[1])

    def normals(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        """Unit normals ``S_u x S_v / |S_u x S_v|`` at scattered parameters, shape (N, 3).

        At a degenerate point (a pole, where a whole row of control points coincides) the
        normal is the limit taken a little way into the domain.
        """
        if self.dim != 3:
            raise InputError(f"normals need a 3-D surface; this one is {self.dim}-D")
        uu = self._u(u)
        vv = np.atleast_1d(np.asarray(v, dtype=float)).ravel()
        n = np.cross(self.evaluate(uu, vv, 1, 0), self.evaluate(uu, vv, 0, 1))
        norm = np.linalg.norm(n, axis=1)
        bad = norm < _NORMAL_EPS * max(1.0, float(np.abs(self.control_points).max())) ** 2
        if np.any(bad):
            step = 1e-6
            vb = np.where(vv[bad] < 0.5, vv[bad] + step, vv[bad] - step)
            nb = np.cross(self.evaluate(uu[bad], vb, 1, 0), self.evaluate(uu[bad], vb, 0, 1))
            n[bad] = nb
            norm[bad] = np.linalg.norm(nb, axis=1)
        return np.asarray(n / np.where(norm > 0, norm, 1.0)[:, None])

    # -- editing ----------------------------------------------------------------------
    def insert_knot_u(self, u: float) -> BSplineSurface:
        """Insert one knot in u (Boehm; exact collocation if periodic); shape unchanged."""
        c = self.control_points
        if self.periodic_u:
            t, c2 = insert_knot_periodic(self.knots_u, self.degree_u, c, u, self.lift_u)
        else:
            t, c2 = insert_knot_clamped(self.knots_u, self.degree_u, c, u)
        return BSplineSurface(t, self.knots_v, c2, self.degree_u, self.degree_v,
                              self.periodic_u, self.lift_u)

    def insert_knot_v(self, v: float) -> BSplineSurface:
        """Insert one knot in v (Boehm); the surface is unchanged."""
        c = np.swapaxes(self.control_points, 0, 1)
        t, c2 = insert_knot_clamped(self.knots_v, self.degree_v, c, v)
        return BSplineSurface(self.knots_u, t, np.swapaxes(c2, 0, 1), self.degree_u,
                              self.degree_v, self.periodic_u, self.lift_u)

    def move_control_point(self, i: int, j: int, position: ArrayLike
                           ) -> tuple[BSplineSurface, tuple[tuple[float, float],
                                                            tuple[float, float]]]:
        r"""Move control point (i, j); return the new surface and the rectangle it affects.

        Only :math:`[u_i, u_{i+p+1}) \times [v_j, v_{j+q+1})` changes (local modification,
        the paper's Sec. 2.2 and Fig. 3). In a periodic u direction the u interval is
        given modulo 1 and may wrap (start > end).
        """
        nu, nv = self.shape
        if not (0 <= i < nu and 0 <= j < nv):
            raise InputError(f"control point ({i}, {j}) does not exist; the net is {nu} x {nv}")
        c = self.control_points.copy()
        c[i, j] = np.asarray(position, dtype=float).reshape(self.dim)
        p, q = self.degree_u, self.degree_v
        tu, tv = self.knots_u, self.knots_v
        lo, hi = float(tu[i]), float(tu[i + p + 1])
        if self.periodic_u:
            lo, hi = lo % 1.0, (hi % 1.0 if hi % 1.0 != 0.0 else 1.0)
        else:
            lo, hi = max(lo, 0.0), min(hi, 1.0)
        rect = ((lo, hi), (max(float(tv[j]), 0.0), min(float(tv[j + q + 1]), 1.0)))
        moved = BSplineSurface(tu, tv, c, p, q, self.periodic_u, self.lift_u)
        return moved, rect

    def transform(self, matrix: ArrayLike, offset: ArrayLike | None = None) -> BSplineSurface:
        """Affine image ``x -> matrix @ x + offset`` of the surface (control net only).

        Exact by affine invariance (the paper's Sec. 3, property 4). A lifted surface
        is a scalar angle field and has no affine image.
        """
        if self.lift_u is not None:
            raise InputError("a lifted (angle) surface has no affine image; transform the "
                             "Cartesian surface instead")
        a = np.asarray(matrix, dtype=float)
        if a.shape != (self.dim, self.dim):
            raise InputError(f"matrix must be ({self.dim}, {self.dim}); got {a.shape}")
        b = np.zeros(self.dim) if offset is None else np.asarray(offset, float).reshape(-1)
        return BSplineSurface(self.knots_u, self.knots_v, self.control_points @ a.T + b,
                              self.degree_u, self.degree_v, self.periodic_u)

    def greville(self) -> tuple[FloatArray, FloatArray]:
        """Greville abscissae of the control net in u (mod 1 if periodic) and in v."""
        gu = greville(self.knots_u, self.degree_u)[: self.shape[0]]
        if self.periodic_u:
            gu = np.mod(gu, 1.0)
        return np.asarray(gu), greville(self.knots_v, self.degree_v)
