"""The paper's fitting mode (Sec. 4.2-4.3) and global interpolation of a grid."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from heartspline._threads import blas_threads_limited
from heartspline.errors import FitError, InputError
from heartspline.fitting.channels import assemble_model
from heartspline.fitting.grid import interpolate_rows
from heartspline.fitting.prepare import (
    Prepared,
    check_graph_rtz,
    grid_local,
    prepare,
    prepare_local,
)
from heartspline.geometry.cylindrical import to_cylindrical
from heartspline.geometry.frames import AxisFrame
from heartspline.models import ModelBase
from heartspline.spline.curve import BSplineCurve
from heartspline.spline.knots import averaging, paper_knots, periodic_uniform

__all__ = ["fit_paper", "interpolate_grid", "paper_curve"]


def paper_curve(points: ArrayLike, degree: int = 2) -> BSplineCurve:
    """Sec. 4.2: the contour points themselves are the control polygon, knots by eq. 3.

    Parameters
    ----------
    points : array_like, shape (n + 1, d)
        Contour points in order (the paper uses 20, degree 2).
    degree : int
        Degree k.
    """
    p = np.asarray(points, dtype=float)
    return BSplineCurve(paper_knots(p, degree), p, degree)


def fit_paper(grid: ArrayLike, model: str = "cylindrical", degree: tuple[int, int] = (3, 3),
              *, frame: AxisFrame | None = None) -> ModelBase:
    """Sec. 4.3: the n x m grid of surface points is the control net (open surface).

    Parameters
    ----------
    grid : array_like, shape (n, m, 3)
        ``grid[i, j]`` is point i of slice j, world mm (the paper: 25 x 40).
    model : {"cylindrical", "cartesian"}
        Cylindrical converts the net to (r, theta, z) about the frame's axis, eq. 5-6
        (the paper subtracts the axis (66, 124.5) first: that is the frame's origin).
    degree : (int, int)
        Degrees in u and v (the paper: 3, 3).
    frame : AxisFrame, optional
        Long axis; default world z through the grid's centroid.

    Returns
    -------
    CartesianModel or CylindricalModel
        ``closed`` is False: the paper's surface has a seam and no apex pole.
    """
    g = np.asarray(grid, dtype=float)
    if g.ndim != 3 or g.shape[2] != 3:
        raise InputError(f"the paper's grid must be (n, m, 3); got {g.shape}")
    if model not in ("cartesian", "cylindrical"):
        raise InputError(f"the paper's mode fits 'cartesian' or 'cylindrical' models; got "
                         f"{model!r}")
    prep = prepare(g.reshape(-1, 3), model, frame=frame, closed=False)
    local = prep.frame.to_local(g)
    ku = paper_knots(local, degree[0])
    kv = paper_knots(np.swapaxes(local, 0, 1), degree[1])
    if model == "cartesian":
        net = local
    else:
        rtz = to_cylindrical(local)
        # Unwrap theta around each slice (and the first column along the stack) so the
        # net never jumps from 2 pi back to 0 between neighbouring control points.
        rtz[:, :, 1] = np.unwrap(rtz[:, :, 1], axis=0)
        rtz[:, :, 1] += (np.unwrap(rtz[0, :, 1]) - rtz[0, :, 1])[None, :]
        net = rtz
    info = {"method": "paper", "degree": list(degree), "n_ctrl": list(g.shape[:2]),
            "knots": "eq. 3 (chord lengths, averaged over the other direction)"}
    return assemble_model(model, net, ku, kv, degree, False, prep.frame, prep.param, info)


def interpolate_grid(grid: ArrayLike, model: str = "cylindrical",
                     degree: tuple[int, int] = (3, 3), *, frame: AxisFrame | None = None,
                     closed: bool = True) -> ModelBase:
    """Global interpolation: a surface through every point of an n x m grid.

    A closed model also passes through the apex pole (an extra row at v = 0), so its
    net is n x (m + 1). v knots by averaging (Piegl & Tiller eq. 9.8); u knots uniform
    periodic (closed) or averaged (open). For an even degree the periodic sites are
    shifted by half a span, where the collocation matrix is regular. A closed model's
    data are checked as a least-squares fit's are (:func:`check_graph_rtz`): a surface
    through every point of two layers would be drawn through both.
    """
    g = np.asarray(grid, dtype=float)
    if g.ndim != 3 or g.shape[2] != 3:
        raise InputError(f"the grid must be (n, m, 3); got {g.shape}")
    n, m, _ = g.shape
    p, q = degree
    with blas_threads_limited():  # the grid path of a least-squares fit, without its ends
        local, frame, found = grid_local(g, frame, closed)
        prep, rtz = prepare_local(local, model, frame, closed, found, None, None,
                                  grid_shape=(n, m), reuse_local=True)
        if closed:
            check_graph_rtz(prep, rtz, grid_shape=(n, m))
        del local, rtz
        return _interpolate_prepared(prep, (n, m), (p, q), closed)


def _interpolate_prepared(prep: Prepared, shape: tuple[int, int], degree: tuple[int, int],
                          closed: bool) -> ModelBase:
    """:func:`interpolate_grid` of the prepared (n, m) grid, in the caller's one-thread block."""
    n, m = shape
    p, q = degree
    u = prep.u.reshape(n, m)[:, 0]
    v = prep.v.reshape(n, m)[0]
    x = prep.values.reshape(n, m, -1)
    if closed:
        shift = 0.5 / n if p % 2 == 0 else 0.0
        if shift and prep.kind == "radial":
            raise InputError("a radial model ties u to the angle, so it interpolates a "
                             "periodic grid with an odd degree only; use degree 3")
        u = np.mod(u, 1.0) + shift
        # The pole row: fixed values where the rules give them, the axis point (x = y = 0)
        # for shared Cartesian coordinates, no theta offset. Built angle, channel, slice:
        # the layout interpolate_rows solves in (one copy of the values).
        pole = np.array([float(rules[0]) if not isinstance(rules[0], str) else 0.0
                         for rules in prep.pole])
        rows = np.empty((n, len(pole), m + 1))
        rows[:, :, 0] = pole
        rows[:, :, 1:] = x.transpose(0, 2, 1)
        if prep.kind == "cylindrical" and shift:
            rows[:, 1, 1:] -= 2.0 * np.pi * shift  # theta offset from the shifted turn
        v = np.concatenate([[0.0], v])
        ku = periodic_uniform(n, p)
    else:
        rows = np.array(x.transpose(0, 2, 1), order="C")
        ku = averaging(u, n, p)
    if (v[1:] <= v[:-1]).any():
        raise InputError("interpolation needs slices at distinct heights, ordered apex -> base")
    kv = averaging(v, len(v), q)
    try:
        net3 = interpolate_rows(np.mod(u, 1.0) if closed else u, v, rows, ku, kv, (p, q), closed)
    except np.linalg.LinAlgError:
        raise FitError("the interpolation system is singular: repeated angles or heights in "
                       "the grid; remove duplicate points") from None
    info = {"method": "interpolate", "degree": [p, q], "n_ctrl": [n, len(v)]}
    return assemble_model(prep.kind, net3, ku, kv, (p, q), closed, prep.frame, prep.param, info)
