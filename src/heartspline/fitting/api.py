"""Fit a heart surface model to points or to a contour stack: the public entry points."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from heartspline._threads import blas_threads_limited
from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.fitting.bias import debias_radius
from heartspline.fitting.paper import fit_paper, interpolate_grid
from heartspline.fitting.prepare import (
    DEFAULT_SMOOTHING,
    Prepared,
    check_count,
    check_graph_rtz,
    check_model,
    data_knots,
    fit_prepared,
    grid_local,
    knots_for,
    prepare,
    prepare_local,
    prepare_points,
    solve_prepared,
)
from heartspline.fitting.refine import refine
from heartspline.geometry.contours import SPARSE_SPACING_MM, ContourStack
from heartspline.geometry.frames import AxisFrame
from heartspline.models import ModelBase

__all__ = ["DEFAULT_SMOOTHING", "Prepared", "fit", "fit_points", "fit_prepared", "prepare"]


def fit_points(points: ArrayLike, model: str = "cylindrical", degree: tuple[int, int] = (3, 3),
               n_ctrl: tuple[int, int] = (16, 12), *, closed: bool = True,
               frame: AxisFrame | None = None, smoothing: float | None = None,
               z_apex: float | None = None, z_base: float | None = None,
               target_rms_mm: float | None = None, max_ctrl: int | None = None,
               debias: bool = False) -> ModelBase:
    """Fit a closed heart-surface model to scattered points by least squares.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Surface points, world mm (10^4 - 10^6 is typical).
    model : {"cylindrical", "cartesian", "radial"}
        What is splined: r, theta, z (eq. 6); x, y, z (eq. 4); or r(theta, z).
    degree : (int, int)
        Degrees (p around, q along); 3 = cubic.
    n_ctrl : (int, int)
        Control net size (around, along), the along count including the apex row.
        Knots are uniform around; along, a dense point set (a cloud, a mesh) has its
        interior knots at equal shares of its data, while data on slices keep uniform
        knots (:func:`~heartspline.fitting.prepare.data_knots`; ``model.info["knots_v"]``
        says which).
    closed : bool
        Periodic in u with an apex pole (default), or the paper's open surface.
    frame : AxisFrame, optional
        Long axis (apex -> base). Pass one for the paper's set-up (e.g. world z,
        ``AxisFrame()``) or a known axis. Default: a closed model finds the axis of the
        cup from the points (:mod:`heartspline.fitting.axis`: the principal direction
        with one closed and one open end, moved onto the line through the ring centres,
        snapped to a world axis within 2 degrees, apex at the closed end); an open
        surface uses world z through the centroid. Closed-model data that are not one
        layer all around the axis are refused (:mod:`heartspline.fitting.graph`).
    smoothing : float, optional
        Second-difference penalty weight; default :data:`DEFAULT_SMOOTHING`.
    z_apex : float, optional
        Known apex height in the frame, mm (default: extrapolated from the data).
    z_base : float, optional
        Known height of the base plane in the frame, mm: the base ring is placed in it
        (default: the highest datum).
    target_rms_mm : float, optional
        Insert knots where residuals are largest until the RMS point-to-surface
        distance is at most this (see :func:`heartspline.fitting.refine.refine`).
    max_ctrl : int, optional
        Control-point budget for the refinement (default 4x the initial net).
    debias : bool
        Remove the outward bias sigma^2 / (2 r) that noise gives a fitted radius
        (cylindrical and radial models; see :func:`heartspline.fitting.bias.debias_radius`).

    Returns
    -------
    CartesianModel, CylindricalModel or RadialModel
        ``model.info`` records the method, parameters and, after refinement, its history.
        The base ring (v = 1) follows the data's own rim, oblique or not (see
        :mod:`heartspline.fitting.parametrize`); a radial model's base is a plane of
        constant height, so use the cylindrical or Cartesian model for oblique rims.

    Raises
    ------
    FitError
        Too few points for the net, or (closed models) points that are not a
        single-valued graph about the axis: a fold, two layers, a torus, bodies beside
        or along the axis.
    """
    check_model(model)
    lam = DEFAULT_SMOOTHING if smoothing is None else float(smoothing)
    ku, kv = knots_for(n_ctrl, degree, closed)
    with blas_threads_limited():  # (N, 3) @ (3, 3) products and small LAPACK calls
        prep, rtz = prepare_points(points, model, frame, closed, z_apex, z_base)
        placed = data_knots(prep.v, kv, degree[1])
        check_count(prep, ku, placed, degree, lam)
        check_graph_rtz(prep, rtz)
        del rtz
        fitted = solve_prepared(prep, ku, placed, degree, lam,
                                info={"knots_v": _knots_kind(placed, kv)})
    if target_rms_mm is not None:
        fitted = refine(prep, np.asarray(points, float), fitted, target_rms_mm,
                        max_ctrl or 4 * n_ctrl[0] * n_ctrl[1], lam)
    if debias:
        fitted = debias_radius(fitted, prep)
    return fitted


def fit(stack: ContourStack, model: str = "cylindrical", degree: tuple[int, int] = (3, 3),
        n_ctrl: tuple[int, int] = (16, 12), *, method: str = "lsq", closed: bool = True,
        smoothing: float | None = None, target_rms_mm: float | None = None,
        max_ctrl: int | None = None, debias: bool = False) -> ModelBase:
    """Fit a model to a :class:`~heartspline.geometry.ContourStack`.

    Parameters
    ----------
    stack : ContourStack
        Contour points and their long axis. A stack with a ``grid`` (the paper's
        n x m matrix) is solved separably. Where
        ``stack.meta["extent"]`` holds the apex and base heights found in the image
        (:func:`heartspline.imaging.extent.axial_extent`), the pole and the base ring
        are placed there; a sparse short-axis stack without one closes at
        :meth:`~heartspline.geometry.ContourStack.sparse_ends` (its basal plane, the
        apex half a slice spacing beyond the apical contour).
    model, degree, n_ctrl, closed, smoothing, target_rms_mm, max_ctrl, debias
        As in :func:`fit_points`.
    method : {"lsq", "interpolate", "paper"}
        Least squares (default); global interpolation of the grid; or the paper's mode,
        in which the grid itself is the control net with eq. 3 knots (Sec. 4.3).

    Returns
    -------
    CartesianModel, CylindricalModel or RadialModel
    """
    if method in ("interpolate", "paper"):
        if stack.grid is None:
            raise InputError(f"method={method!r} needs a gridded stack (the paper's n x m "
                             "matrix); extract with n_angles/n_slices, or use method='lsq'")
        if method == "paper":
            return fit_paper(stack.grid, model, degree, frame=stack.frame)
        return interpolate_grid(stack.grid, model, degree, frame=stack.frame, closed=closed)
    if method != "lsq":
        raise InputError(f"unknown method {method!r}; expected 'lsq', 'interpolate' or 'paper'")
    if stack.grid is None or target_rms_mm is not None or debias:
        ext = stack.meta.get("extent", {})
        ends = {"z_apex": ext.get("z_apex_mm"), "z_base": ext.get("z_base_mm")}
        sparse = stack.sparse_ends() if not ext else None
        if sparse is not None:
            ends = {"z_apex": sparse[0], "z_base": sparse[1]}
        return fit_points(stack.points, model, degree, n_ctrl, closed=closed, frame=stack.frame,
                          smoothing=smoothing, target_rms_mm=target_rms_mm, max_ctrl=max_ctrl,
                          debias=debias, **ends)
    return _fit_grid_stack(stack, model, degree, n_ctrl, closed,
                           DEFAULT_SMOOTHING if smoothing is None else float(smoothing))


def _fit_grid_stack(stack: ContourStack, model: str, degree: tuple[int, int],
                    n_ctrl: tuple[int, int], closed: bool, smoothing: float) -> ModelBase:
    """Least squares of a gridded stack: one frame change, checks on the grid, separable solve.

    The same fit as :func:`fit_points` of the grid's points in the stack's frame (with
    the ends of :func:`_stack_ends`), solved separably where the grid allows
    (:func:`~heartspline.fitting.prepare.fit_prepared` with its ``grid_shape``).
    """
    check_model(model)
    grid = np.asarray(stack.grid, dtype=float)
    n, m = grid.shape[:2]
    ku, kv = knots_for(n_ctrl, degree, closed)
    with blas_threads_limited():  # (N, 3) @ (3, 3) products and small LAPACK calls
        local, frame, _ = grid_local(grid, stack.frame, closed)
        prep, rtz = prepare_local(local, model, frame, closed, False,
                                  **_stack_ends(stack, local[:, 2].reshape(n, m)),
                                  grid_shape=(n, m), reuse_local=True)
        del local  # its memory holds a cylindrical model's values now
        v_cols = None if prep.layout is None else prep.layout.v_cols
        # where every column shares one v, its m values have the same shares as all n m
        placed = data_knots(prep.v if v_cols is None else v_cols, kv, degree[1])
        check_count(prep, ku, placed, degree, smoothing)
        check_graph_rtz(prep, rtz, grid_shape=(n, m))
        return solve_prepared(prep, ku, placed, degree, smoothing, grid_shape=(n, m),
                              info={"label": stack.label, "knots_v": _knots_kind(placed, kv)})


def _knots_kind(placed: FloatArray, uniform: FloatArray) -> str:
    """``"data shares"`` where :func:`data_knots` moved the v knots, else ``"uniform"``."""
    return "uniform" if np.array_equal(placed, uniform) else "data shares"


def _stack_ends(stack: ContourStack, z: FloatArray) -> dict[str, float | None]:
    """Apex and base heights of a gridded stack, from its grid's local heights z (n, m).

    ``stack.meta["extent"]`` where recorded, else
    :meth:`~heartspline.geometry.ContourStack.sparse_ends` computed from z (a grid's
    slice j is its column j, whose mean height is the slice's) instead of a second
    frame change of every point.
    """
    ext = stack.meta.get("extent", {})
    if ext:
        return {"z_apex": ext.get("z_apex_mm"), "z_base": ext.get("z_base_mm")}
    spacing = stack.meta.get("slice_spacing_mm")
    if not stack.native_slices or (spacing is not None and spacing < SPARSE_SPACING_MM):
        return {"z_apex": None, "z_base": None}
    heights = np.sort(z.sum(axis=0) / z.shape[0])  # the columns' means
    if spacing is None and len(heights) >= 2:
        steps = np.sort(heights[1:] - heights[:-1])  # their median, as numpy.median
        half = len(steps) // 2
        spacing = float(steps[half] if len(steps) % 2 else 0.5 * (steps[half - 1] + steps[half]))
    if spacing is None or spacing < SPARSE_SPACING_MM:
        return {"z_apex": None, "z_base": None}
    return {"z_apex": float(heights[0] - 0.5 * spacing), "z_base": float(heights[-1])}
