"""How each model kind turns local points into fitted channels and back into a model.

A *channel layout* says, for one model kind, which values are splined (x, y, z; or
r, theta, z; or r), how the apex row of the net is tied (see :mod:`.lsq`) and how a
fitted control net becomes the model.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.fitting.lsq import PoleRule, RowRules
from heartspline.fitting.parametrize import MeridianParametrization
from heartspline.geometry.frames import AxisFrame
from heartspline.models import CartesianModel, CylindricalModel, ModelBase, RadialModel
from heartspline.spline._refine import greville
from heartspline.spline.surface import BSplineSurface

__all__ = ["MODEL_KINDS", "assemble_model", "data_channels"]

MODEL_KINDS = ("cartesian", "cylindrical", "radial")
TWO_PI = 2.0 * np.pi


def data_channels(kind: str, local: FloatArray, rtz: FloatArray,
                  param: MeridianParametrization, closed: bool,
                  heights: FloatArray | None = None, u: FloatArray | None = None,
                  reuse_local: bool = False
                  ) -> tuple[FloatArray, FloatArray, FloatArray, tuple[RowRules, ...]]:
    """Parameters (u, v), values (N, d) and row rules (apex, base) for one model kind.

    A closed model ties its apex row to the pole (r = 0, z at the apex height; one
    shared Cartesian point); where the base plane is known its height fixes the last
    row's z, so the base ring lies in that plane.

    Parameters
    ----------
    kind : str
        ``"cartesian"``, ``"cylindrical"`` or ``"radial"``.
    local : ndarray, shape (N, 3)
        Points in the long-axis frame, mm.
    rtz : ndarray, shape (N, 3)
        The same points in cylindrical coordinates (eq. 5).
    param : MeridianParametrization
        The v parametrisation.
    closed : bool
        Closed (periodic, apex pole) or the paper's open surface.
    heights : ndarray, shape (m,), optional
        The points are an angle-major grid whose column j lies at height ``heights[j]``
        (see :meth:`MeridianParametrization.uv`).
    u : ndarray, shape (N,), optional
        The points' u = theta / 2 pi, where the caller has it already.
    reuse_local : bool
        The caller is done with ``local``: a cylindrical model's values may be written
        into its memory where its columns are contiguous (its heights are already the
        values' third column), instead of into a new (N, 3) buffer.
    """
    u, v = param.uv(rtz, heights, u)
    top_z: PoleRule = param.z_base if param.base_known else "free"
    free: tuple[RowRules, ...] = (("free", "free"),) * 3
    rules: tuple[RowRules, ...]
    if kind == "cartesian":
        rules = (("shared", "free"), ("shared", "free"), (param.z_apex, top_z))
        return u, v, local, rules if closed else free
    if kind == "cylindrical":
        # Closed: spline the offset of theta from the linear turn 2 pi u; it is periodic.
        # One (3, N) buffer, filled row by row (no temporaries, no column_stack), handed
        # back as (N, 3) columns, Fortran-ordered like the Cartesian model's local points.
        own = reuse_local and local.T.flags.c_contiguous
        buf = local.T if own else np.empty((3, len(u)))
        buf[0] = rtz[:, 0]
        if closed:
            np.multiply(u, TWO_PI, out=buf[1])
            np.subtract(rtz[:, 1], buf[1], out=buf[1])
        else:
            buf[1] = rtz[:, 1]
        if not own:  # local's heights are rtz's (both are the frame's z)
            buf[2] = rtz[:, 2]
        vals = buf.T
        rules = ((0.0, "free"), ("free", "free"), (param.z_apex, top_z))
        return u, v, vals, rules if closed else free
    if kind == "radial":
        if not closed:
            raise InputError("a radial model is always closed; use closed=True")
        h = param.z_base - param.z_apex
        z = rtz[:, 2] if heights is None else heights
        s = np.sqrt(np.clip((z - param.z_apex) / h, 0.0, 1.0))
        if heights is not None:
            s = np.tile(s, len(u) // len(heights))
        return u, s, rtz[:, :1], ((0.0, "free"),)
    raise InputError(f"unknown model {kind!r}; expected one of {MODEL_KINDS}")


@lru_cache(maxsize=32)
def _turn(knots_u: bytes, degree: int, n: int) -> FloatArray:
    """2 pi times the first n Greville abscissae of the knots, as a column (n, 1), read-only."""
    g = greville(np.frombuffer(knots_u), degree)[:n]
    out = TWO_PI * g[:, None]
    out.flags.writeable = False
    return out


def assemble_model(kind: str, net: FloatArray, knots_u: FloatArray, knots_v: FloatArray,
                   degree: tuple[int, int], closed: bool, frame: AxisFrame,
                   param: MeridianParametrization, info: dict[str, Any]) -> ModelBase:
    """Turn a fitted control net (nu, nv, d) into a model of the given kind.

    The model's net is C-ordered whatever the layout of ``net`` (a copy only where it
    is not; a cylindrical model's net is always a new array, its theta lifted).
    """
    p, q = degree
    if kind != "cylindrical":
        net = np.ascontiguousarray(net)
    if kind == "cartesian":
        surf = BSplineSurface(knots_u, knots_v, net, p, q, periodic_u=closed)
        return CartesianModel(surf, frame, closed, info)
    if kind == "cylindrical":
        net = net.copy()
        if closed:
            # theta = 2 pi u is reproduced exactly by control values 2 pi * Greville
            # (Marsden), and those grow by 2 pi per period: the lift.
            net[:, :, 1] += _turn(np.ascontiguousarray(knots_u, float).tobytes(), p,
                                  net.shape[0])
            surf = BSplineSurface(knots_u, knots_v, net, p, q, True, np.array([0, TWO_PI, 0]))
        else:
            surf = BSplineSurface(knots_u, knots_v, net, p, q)
        return CylindricalModel(surf, frame, closed, info)
    surf = BSplineSurface(knots_u, knots_v, net, p, q, periodic_u=True)
    return RadialModel(surf, frame, True, info, z_apex=param.z_apex,
                       height=param.z_base - param.z_apex)
