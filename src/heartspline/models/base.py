"""The SurfaceModel protocol and the machinery every closed heart model shares.

A model is a map (u, v) -> world mm with u in [0, 1] around the long axis (periodic
for a closed model) and v in [0, 1] from the apex (v = 0, a pole on the axis) to the
base (v = 1, an open ring that analysis caps with its plane).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import InputError
from heartspline.geometry.frames import AxisFrame
from heartspline.spline.basis import wrap_unit
from heartspline.spline.surface import BSplineSurface

__all__ = ["SCHEMA_VERSION", "Components", "ModelBase", "SurfaceModel", "grid_mesh"]

SCHEMA_VERSION = 1

Components = tuple[FloatArray, FloatArray, FloatArray]
"""Local x, y, z (mm, or mm per unit parameter), arrays broadcasting to one shape."""


@runtime_checkable
class SurfaceModel(Protocol):
    """What analysis, export and viewing need from any heart surface model."""

    kind: ClassVar[str]

    @property
    def frame(self) -> AxisFrame:
        """The long-axis frame of the model's local coordinates."""

    @property
    def surface(self) -> BSplineSurface:
        """The B-spline surface whose control values the model maps to points."""

    @property
    def closed(self) -> bool:
        """Periodic in u with an apex pole (else the paper's open surface)."""

    def evaluate(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        """World points at scattered (u, v), shape (N, 3), mm."""

    def evaluate_grid(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        """World points on the grid u x v, shape (Mu, Mv, 3), mm."""

    def derivatives(self, u: ArrayLike, v: ArrayLike) -> tuple[FloatArray, FloatArray,
                                                               FloatArray]:
        """World points and partial derivatives S, S_u, S_v, each shape (N, 3)."""

    def mesh(self, res: tuple[int, int] = (96, 48)) -> tuple[FloatArray, IntArray]:
        """Watertight triangle mesh (vertices (V, 3) world mm, faces (F, 3)) with base cap."""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description with schema version and units."""


def grid_mesh(points: FloatArray, closed_u: bool, pole_v0: bool, cap_v1: bool
              ) -> tuple[FloatArray, IntArray]:
    """Triangulate a (Mu, Mv, 3) grid of surface points.

    Parameters
    ----------
    points : ndarray, shape (Mu, Mv, 3)
        Samples with u along axis 0 (periodic samples exclude u = 1) and v along axis 1.
    closed_u : bool
        Join the last u column to the first.
    pole_v0 : bool
        The v = 0 row is one point (a pole): emit it once and fan to it.
    cap_v1 : bool
        Close the v = 1 ring with a fan around its centroid (the base cap).

    Returns
    -------
    vertices : ndarray, shape (V, 3)
    faces : ndarray of int, shape (F, 3)
        Oriented consistently; outward when u runs counter-clockwise about an axis
        pointing from v = 0 to v = 1.
    """
    mu, mv, _ = points.shape
    start = 1 if pole_v0 else 0
    body = points[:, start:, :].reshape(-1, 3)
    ids = np.arange(mu * (mv - start)).reshape(mu, mv - start)
    verts = [body]
    nxt = len(body)
    cols = np.arange(mu)
    right = (cols + 1) % mu if closed_u else cols[1:]
    left = cols if closed_u else cols[:-1]
    a = ids[left, :-1]
    b = ids[right, :-1]
    c = ids[right, 1:]
    d = ids[left, 1:]
    faces = [np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, d], -1).reshape(-1, 3)]
    if pole_v0:
        pole = nxt
        verts.append(points[:1, 0, :])
        nxt += 1
        ring = ids[:, 0]
        faces.append(np.stack([np.full(len(left), pole), ring[right], ring[left]], -1))
    if cap_v1:
        centre = nxt
        verts.append(points[:, -1, :].mean(axis=0, keepdims=True))
        ring = ids[:, -1]
        faces.append(np.stack([np.full(len(left), centre), ring[left], ring[right]], -1))
    return np.concatenate(verts), np.concatenate(faces).astype(np.intp)


def _to_world(frame: AxisFrame, local: Components, translate: bool) -> FloatArray:
    """Local coordinates (3, ...) -> world (..., 3): ``x R + origin`` component by component.

    Zero entries of the rotation are skipped (an axis-aligned frame costs three scaled
    copies), so no BLAS call and no (N, 3) temporary is made.
    """
    parts = np.broadcast_arrays(*local)
    rot, origin = frame.rotation, frame.origin
    out = np.empty((*parts[0].shape, 3))
    scratch: FloatArray | None = None
    for k in range(3):
        col = out[..., k]
        terms = [(parts[j], float(rot[j, k])) for j in range(3) if rot[j, k] != 0.0]
        if not terms:
            col.fill(0.0)
        else:
            np.multiply(terms[0][0], terms[0][1], out=col)
            for part, weight in terms[1:]:
                scratch = np.empty(col.shape) if scratch is None else scratch
                np.multiply(part, weight, out=scratch)
                col += scratch
        if translate and origin[k] != 0.0:
            col += origin[k]
    return out


@dataclass(frozen=True)
class ModelBase(abc.ABC):
    """Shared behaviour: a B-spline surface in a long-axis frame, with provenance.

    Subclasses define how the surface's control values map to local Cartesian points
    (:meth:`_to_local` and :meth:`_local_derivatives`).
    """

    surface: BSplineSurface
    frame: AxisFrame = field(default_factory=AxisFrame)
    closed: bool = True
    info: dict[str, Any] = field(default_factory=dict)

    kind: ClassVar[str] = "base"

    @abc.abstractmethod
    def _to_local(self, values: FloatArray, u: FloatArray, v: FloatArray) -> Components:
        """Surface values, channel first (d, ...), -> local Cartesian x, y, z (each ...).

        ``u`` and ``v`` (the parameters, u taken modulo 1 when periodic) broadcast to
        the trailing shape: (N,) each at scattered points, (Mu, 1) and (1, Mv) on a grid.
        """

    @abc.abstractmethod
    def _local_derivatives(self, values: FloatArray, du: FloatArray, dv: FloatArray,
                           u: FloatArray, v: FloatArray) -> tuple[Components, Components]:
        """Chain rule: value derivatives (d, ...) -> local Cartesian derivatives (3, ...)."""

    # -- evaluation -------------------------------------------------------------------
    def _params(self, u: ArrayLike, v: ArrayLike) -> tuple[FloatArray, FloatArray]:
        uu = np.atleast_1d(np.asarray(u, float)).ravel()
        vv = np.atleast_1d(np.asarray(v, float)).ravel()
        return (wrap_unit(uu) if self.surface.periodic_u else uu), vv

    def evaluate(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        """World points at scattered parameters.

        Parameters
        ----------
        u, v : array_like, shape (N,)
            u in [0, 1] around the axis, v in [0, 1] apex -> base.

        Returns
        -------
        ndarray, shape (N, 3)
            World mm.
        """
        uu, vv = self._params(u, v)
        vals = self.surface.evaluate(uu, vv).T
        return _to_world(self.frame, self._to_local(vals, uu, vv), True)

    def evaluate_grid(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        """World points on the grid ``u x v``, shape (Mu, Mv, 3), mm."""
        uu, vv = self._params(u, v)
        vals = np.moveaxis(self.surface.evaluate_grid(uu, vv), -1, 0)
        return _to_world(self.frame, self._to_local(vals, uu[:, None], vv[None, :]), True)

    def derivatives(self, u: ArrayLike, v: ArrayLike
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """World points and first partial derivatives (S, S_u, S_v), each (N, 3), mm."""
        uu, vv = self._params(u, v)
        s = self.surface
        vals = s.evaluate(uu, vv).T
        lu, lv = self._local_derivatives(vals, s.evaluate(uu, vv, 1, 0).T,
                                         s.evaluate(uu, vv, 0, 1).T, uu, vv)
        return (_to_world(self.frame, self._to_local(vals, uu, vv), True),
                _to_world(self.frame, lu, False), _to_world(self.frame, lv, False))

    def derivatives_grid(self, u: ArrayLike, v: ArrayLike
                         ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """World points and first partial derivatives on the grid ``u x v``, separably.

        Parameters
        ----------
        u : array_like, shape (Mu,)
        v : array_like, shape (Mv,)

        Returns
        -------
        S, S_u, S_v : ndarray, shape (Mu, Mv, 3)
            World mm (the derivatives mm per unit parameter).
        """
        ls, lu, lv = self.local_derivatives_grid(u, v)
        return (_to_world(self.frame, ls, True), _to_world(self.frame, lu, False),
                _to_world(self.frame, lv, False))

    def local_derivatives_grid(self, u: ArrayLike, v: ArrayLike
                               ) -> tuple[Components, Components, Components]:
        """:meth:`derivatives_grid` in the long-axis frame, component by component.

        Returns
        -------
        S, S_u, S_v : tuple of three ndarray, each (Mu, Mv)
            Local x, y, z of the points and of both partial derivatives, mm (per unit
            parameter): for quantities that a rotation leaves alone (lengths, areas,
            fluxes), no change of frame.
        """
        uu, vv = self._params(u, v)
        s = self.surface
        ug, vg = uu[:, None], vv[None, :]

        def channels(du: int, dv: int) -> FloatArray:
            return np.moveaxis(s.evaluate_grid(uu, vv, du, dv), -1, 0)

        vals = channels(0, 0)
        lu, lv = self._local_derivatives(vals, channels(1, 0), channels(0, 1), ug, vg)
        return self._to_local(vals, ug, vg), lu, lv

    def normals(self, u: ArrayLike, v: ArrayLike) -> FloatArray:
        """Unit outward normals, shape (N, 3); at the apex pole the limit from inside."""
        uu = np.atleast_1d(np.asarray(u, float)).ravel()
        vv = np.atleast_1d(np.asarray(v, float)).ravel()
        _, su, sv = self.derivatives(uu, vv)
        n = np.cross(su, sv)
        norm = np.linalg.norm(n, axis=1)
        bad = norm < 1e-9 * max(1.0, float(np.max(norm, initial=0.0)))
        if np.any(bad):
            _, su2, sv2 = self.derivatives(uu[bad], np.clip(vv[bad], 1e-4, 1 - 1e-4))
            n[bad] = np.cross(su2, sv2)
            norm[bad] = np.linalg.norm(n[bad], axis=1)
        return np.asarray(n / np.where(norm > 0, norm, 1.0)[:, None])

    def mesh(self, res: tuple[int, int] = (96, 48)) -> tuple[FloatArray, IntArray]:
        """Triangle mesh of the surface, watertight when closed (apex pole + base cap).

        Parameters
        ----------
        res : (int, int)
            Samples around (u) and along (v).

        Returns
        -------
        vertices : ndarray, shape (V, 3), world mm
        faces : ndarray of int, shape (F, 3), outward oriented
        """
        mu, mv = int(res[0]), int(res[1])
        if mu < 3 or mv < 2:
            raise InputError(f"mesh resolution must be at least (3, 2); got {res}")
        u = np.arange(mu) / mu if self.closed else np.linspace(0.0, 1.0, mu)
        grid = self.evaluate_grid(u, np.linspace(0.0, 1.0, mv))
        return grid_mesh(grid, self.closed, self.closed, self.closed)

    @property
    def n_control_points(self) -> int:
        """Number of control points of the net (nu x nv)."""
        nu, nv = self.surface.shape
        return nu * nv

    # -- serialisation ----------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description: control net, knots, degrees, frame, units, schema."""
        s = self.surface
        return {
            "schema_version": SCHEMA_VERSION,
            "model": self.kind,
            "units": {"length": "mm", "angle": "rad"},
            "closed": self.closed,
            "degree": [s.degree_u, s.degree_v],
            "periodic_u": s.periodic_u,
            "knots_u": s.knots_u.tolist(),
            "knots_v": s.knots_v.tolist(),
            "control_points": s.control_points.tolist(),
            "lift_u": None if s.lift_u is None else s.lift_u.tolist(),
            "frame": self.frame.to_dict(),
            "info": self.info,
        }
