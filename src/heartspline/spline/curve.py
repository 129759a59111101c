r"""B-spline curves, open (clamped) or closed (periodic): the paper's eq. 1."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.spline._refine import (
    greville,
    insert_knot_clamped,
    insert_knot_periodic,
)
from heartspline.spline.basis import local_basis
from heartspline.spline.knots import n_basis

__all__ = ["BSplineCurve"]


def _check_net(knots: FloatArray, degree: int, n_ctrl: int, periodic: bool, what: str) -> None:
    """Refuse knots that are not finite and non-decreasing or do not carry ``n_ctrl`` points.

    Knot vectors that passed are remembered (by their bytes, with the degree, count
    and kind): every fit builds its surface from the same few vectors, and the checks
    cost more than the rest of the construction. A failing vector raises every time.
    """
    knots = np.ascontiguousarray(knots, dtype=float)
    if knots.ndim != 1:
        raise InputError(f"{what}: knots must be a 1-D array; got shape {knots.shape}")
    _check_net_once(knots.tobytes(), int(degree), int(n_ctrl), bool(periodic), what)


@lru_cache(maxsize=64)
def _check_net_once(knot_bytes: bytes, degree: int, n_ctrl: int, periodic: bool,
                    what: str) -> None:
    """:func:`_check_net` of the knots whose float64 bytes are ``knot_bytes``."""
    knots = np.frombuffer(knot_bytes)
    if degree < 0:
        raise InputError(f"{what}: degree must be >= 0; got {degree}")
    if np.any(np.diff(knots) < 0) or not np.all(np.isfinite(knots)):
        raise InputError(f"{what}: knots must be finite and non-decreasing")
    expected = n_basis(knots, degree, periodic)
    if expected != n_ctrl:
        kind = "periodic extended" if periodic else "clamped"
        raise InputError(f"{what}: {len(knots)} {kind} knots of degree {degree} carry "
                         f"{expected} control points; got {n_ctrl}")
    if n_ctrl < degree + 1:
        raise InputError(f"{what}: degree {degree} needs at least {degree + 1} control points; "
                         f"got {n_ctrl}. Lower the degree or add control points.")


@lru_cache(maxsize=16)
def _legendre(n: int) -> tuple[FloatArray, FloatArray]:
    """Gauss-Legendre nodes and weights on [-1, 1], once per order (read-only)."""
    x, w = np.polynomial.legendre.leggauss(n)
    x.flags.writeable = w.flags.writeable = False
    return x, w


def gauss_nodes(breaks: FloatArray, n_gauss: int) -> tuple[FloatArray, FloatArray]:
    """Gauss-Legendre nodes and weights on every non-empty interval of ``breaks``.

    Exact for polynomials of degree ``2 n_gauss - 1`` on each interval.
    """
    b = np.unique(np.asarray(breaks, dtype=float))
    xg, wg = _legendre(int(n_gauss))
    a, c = b[:-1, None], b[1:, None]
    nodes = 0.5 * (c - a) * xg + 0.5 * (a + c)
    weights = 0.5 * (c - a) * wg
    return nodes.ravel(), weights.ravel()


@dataclass(frozen=True)
class BSplineCurve:
    r"""A B-spline curve :math:`P(u) = \sum_i V_i N_{i,k}(u)`, u in [0, 1] (eq. 1).

    Parameters
    ----------
    knots : array_like
        Clamped knots, shape (n + k + 1,); or, when ``periodic``, the extended
        periodic knot vector, shape (n + 2k + 1,), with base domain [0, 1].
    control_points : array_like, shape (n, d)
        Control points, any dimension d (mm for geometry).
    degree : int
        Degree ``k`` (3 = cubic).
    periodic : bool
        A closed curve, :math:`C^{k-1}` everywhere including the seam u = 0 = 1.
    """

    knots: FloatArray
    control_points: FloatArray
    degree: int
    periodic: bool = False

    def __post_init__(self) -> None:
        t = np.asarray(self.knots, dtype=float)
        c = np.asarray(self.control_points, dtype=float)
        if c.ndim == 1:
            c = c[:, None]
        if c.ndim != 2:
            raise InputError(f"control points must be (n, d); got shape {c.shape}")
        if not np.all(np.isfinite(c)):
            raise InputError("control points contain NaN or inf")
        _check_net(t, int(self.degree), len(c), self.periodic, "BSplineCurve")
        object.__setattr__(self, "knots", t)
        object.__setattr__(self, "control_points", c)
        object.__setattr__(self, "degree", int(self.degree))

    @property
    def n_ctrl(self) -> int:
        """Number of (distinct) control points."""
        return int(self.control_points.shape[0])

    @property
    def breakpoints(self) -> FloatArray:
        """Distinct knots of the base domain [0, 1], the polynomial pieces' ends."""
        k = self.degree
        return np.unique(self.knots[k:len(self.knots) - k])

    def __call__(self, u: ArrayLike, deriv: int = 0) -> FloatArray:
        """Points (or derivatives) at parameters ``u``, shape (N, d)."""
        return self.evaluate(u, deriv)

    def evaluate(self, u: ArrayLike, deriv: int = 0) -> FloatArray:
        """Evaluate the curve or its ``deriv``-th derivative.

        Parameters
        ----------
        u : array_like, shape (N,)
            Parameters in [0, 1] (any real value for a closed curve).
        deriv : int, optional
            Derivative order.

        Returns
        -------
        ndarray, shape (N, d)
        """
        uu = np.atleast_1d(np.asarray(u, dtype=float)).ravel()
        if self.periodic:
            uu = np.mod(uu, 1.0)
        first, vals = local_basis(uu, self.knots, self.degree, deriv)
        idx = first[:, None] + np.arange(self.degree + 1)
        if self.periodic:
            idx %= self.n_ctrl
        return np.asarray(np.einsum("pr,prd->pd", vals, self.control_points[idx]))

    def tangent(self, u: ArrayLike) -> FloatArray:
        """Unit tangents, shape (N, d); zero where the derivative vanishes."""
        d = self.evaluate(u, 1)
        n = np.linalg.norm(d, axis=1, keepdims=True)
        return np.asarray(np.divide(d, n, out=np.zeros_like(d), where=n > 0))

    def length(self, n_gauss: int | None = None) -> float:
        """Arc length, mm, by Gauss-Legendre quadrature on every knot span.

        ``n_gauss`` points per span (default ``2k + 4``); the integrand |P'| is smooth on
        each span, so the error falls spectrally.
        """
        nodes, w = gauss_nodes(self.breakpoints, n_gauss or 2 * self.degree + 4)
        return float(np.sum(w * np.linalg.norm(self.evaluate(nodes, 1), axis=1)))

    def area_vector(self) -> FloatArray:
        r"""Vector area :math:`\frac12 \oint P \times P' \, du` of a closed curve, shape (3,).

        For a planar curve its norm is the enclosed area (mm^2) and it points along the
        normal given by the curve's orientation. The integrand is a polynomial of
        degree ``2k - 1`` on each span, so ``k`` Gauss points per span make it exact.
        """
        if not self.periodic:
            raise InputError("the enclosed area needs a closed (periodic) curve")
        d = self.control_points.shape[1]
        if d not in (2, 3):
            raise InputError(f"the enclosed area needs a 2-D or 3-D curve; this one is {d}-D")
        nodes, w = gauss_nodes(self.breakpoints, max(self.degree, 1))
        p, dp = self.evaluate(nodes), self.evaluate(nodes, 1)
        if d == 2:
            p = np.column_stack([p, np.zeros(len(p))])
            dp = np.column_stack([dp, np.zeros(len(dp))])
        return np.asarray(0.5 * np.sum(w[:, None] * np.cross(p, dp), axis=0))

    def enclosed_area(self) -> float:
        """Area enclosed by a closed planar curve, mm^2 (exact for the spline)."""
        return float(np.linalg.norm(self.area_vector()))

    def insert_knot(self, u: float, times: int = 1) -> BSplineCurve:
        """Insert knot ``u`` ``times`` times (Boehm); the curve is unchanged.

        A closed curve is refined by exact collocation in the refined space (see
        :func:`~heartspline.spline._refine.insert_knot_periodic`).
        """
        t, c = self.knots, self.control_points
        for _ in range(times):
            if self.periodic:
                t, c = insert_knot_periodic(t, self.degree, c, u)
            else:
                t, c = insert_knot_clamped(t, self.degree, c, u)
        return BSplineCurve(t, c, self.degree, self.periodic)

    def transform(self, matrix: ArrayLike, offset: ArrayLike | None = None) -> BSplineCurve:
        """Affine image ``x -> matrix @ x + offset``, applied to the control points only.

        Affine invariance (the paper's Sec. 3, property 4) makes this exact.
        """
        a = np.asarray(matrix, dtype=float)
        d = self.control_points.shape[1]
        if a.shape != (d, d):
            raise InputError(f"matrix must be ({d}, {d}); got {a.shape}")
        b = np.zeros(d) if offset is None else np.asarray(offset, dtype=float).reshape(d)
        return BSplineCurve(self.knots, self.control_points @ a.T + b, self.degree,
                            self.periodic)

    def move_control_point(self, i: int, position: ArrayLike
                           ) -> tuple[BSplineCurve, tuple[float, float]]:
        """Move control point ``i``; return the new curve and the parameter interval changed.

        Only :math:`[t_i, t_{i+k+1})` changes (local support, the paper's Sec. 2.2); for a
        closed curve the interval is given modulo 1 and may wrap (start > end).
        """
        c = self.control_points.copy()
        if not 0 <= i < self.n_ctrl:
            raise InputError(f"control point {i} does not exist; there are {self.n_ctrl}")
        c[i] = np.asarray(position, dtype=float)
        t = self.knots
        lo, hi = float(t[i]), float(t[i + self.degree + 1])
        if self.periodic:
            lo, hi = lo % 1.0, hi % 1.0 if hi % 1.0 != 0.0 else 1.0
        else:
            lo, hi = max(lo, 0.0), min(hi, 1.0)
        return BSplineCurve(t, c, self.degree, self.periodic), (lo, hi)

    def greville(self) -> FloatArray:
        """Greville abscissae of the control points, shape (n,), in [0, 1] (mod 1 if closed)."""
        g = greville(self.knots, self.degree)[: self.n_ctrl]
        return np.asarray(np.mod(g, 1.0) if self.periodic else g)
