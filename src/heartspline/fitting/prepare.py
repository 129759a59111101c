"""Data made ready for a fit, and the least-squares fit of such data.

This is the floor the fitting entry points stand on: :func:`prepare` maps points into
a long-axis frame, parametrises them (:mod:`.parametrize`) and splits them into the
channels a model kind splines (:mod:`.channels`); :func:`fit_prepared` solves for the
control net (:mod:`.lsq`). :mod:`.api`, :mod:`.refine`, :mod:`.bias` and :mod:`.paper`
import from here; nothing here imports them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from heartspline._threads import blas_threads_limited
from heartspline._typing import FloatArray
from heartspline.errors import FitError, InputError
from heartspline.fitting.axis import find_axis
from heartspline.fitting.channels import MODEL_KINDS, assemble_model, data_channels
from heartspline.fitting.graph import check_single_valued
from heartspline.fitting.grid import fit_grid
from heartspline.fitting.lsq import fit_scattered
from heartspline.fitting.parametrize import MeridianParametrization, meridian_parametrization
from heartspline.geometry.cylindrical import to_cylindrical
from heartspline.geometry.frames import AxisFrame
from heartspline.models import ModelBase
from heartspline.spline.knots import clamped_uniform, n_basis, periodic_uniform

__all__ = ["DEFAULT_SMOOTHING", "GRAPH_SAMPLE", "Prepared", "check_count", "check_graph",
           "default_frame",
           "fit_prepared", "knots_for", "prepare"]

GRAPH_SAMPLE = 1 << 16
"""Most points :func:`check_graph` looks at (a seeded random subset of larger sets)."""

DEFAULT_SMOOTHING = 1e-6
"""Default second-difference weight for scattered data: small enough not to bias a
well-sampled surface (well under 0.01 mm on the phantoms), large enough to fill the
gap between the lowest slice and the apex pole."""


@dataclass(frozen=True)
class Prepared:
    """Data made ready for fitting: local points, parameters and channel values.

    ``axis_found`` says the frame was found from the points (no frame was given).
    """

    kind: str
    closed: bool
    frame: AxisFrame
    param: MeridianParametrization
    u: FloatArray
    v: FloatArray
    values: FloatArray
    pole: tuple[Any, ...]
    n_points: int
    axis_found: bool = False


def _check_points(points: ArrayLike) -> FloatArray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points must be an (N, 3) array of world mm; got shape {p.shape}")
    if len(p) == 0:
        raise InputError("no points were given; a surface needs data")
    mean = np.ones(len(p)) @ p / len(p)  # a BLAS product: 8x the speed of p.mean(axis=0)
    cov = p.T @ p / len(p) - np.outer(mean, mean)  # no (N, 3) centred copy
    if not np.isfinite(cov).all():  # NaN or inf somewhere (or an overflow)
        bad = ~np.all(np.isfinite(p), axis=1)
        if bad.any():
            raise InputError(f"{int(bad.sum())} points contain NaN or inf (first at index "
                             f"{int(np.flatnonzero(bad)[0])}); remove them first")
        centred = p - mean
        cov = centred.T @ centred / len(p)
    spread = np.sqrt(np.abs(np.linalg.eigvalsh(cov)))[::-1]
    if spread[1] <= 1e-7 * max(spread[0], 1e-300):
        raise InputError("the points are collinear (or all coincide): they span no surface")
    return p


def default_frame(points: FloatArray) -> AxisFrame:
    """Axis along world z through the points' centroid (the paper's set-up)."""
    c = points.mean(axis=0)
    return AxisFrame(origin=np.array([c[0], c[1], points[:, 2].min()]),
                     axis=np.array([0.0, 0.0, 1.0]))


def prepare(points: ArrayLike, model: str = "cylindrical", *, frame: AxisFrame | None = None,
            closed: bool = True, z_apex: float | None = None,
            z_base: float | None = None) -> Prepared:
    """Transform, parametrise and split points into the channels ``model`` splines.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        World mm.
    model : str
        ``"cartesian"``, ``"cylindrical"`` or ``"radial"``.
    frame : AxisFrame, optional
        Long axis. Default: for a closed model, found from the points
        (:func:`heartspline.fitting.axis.find_axis`); for the paper's open surface,
        world z through the centroid (the paper's set-up).
    closed : bool
        Closed model (periodic in u, apex pole) or the paper's open surface.
    z_apex, z_base : float, optional
        Known heights of the apex tip and of the base plane in the frame, mm.
    """
    if model not in MODEL_KINDS:
        raise InputError(f"unknown model {model!r}; expected one of {MODEL_KINDS}")
    with blas_threads_limited():  # (N, 3) @ (3, 3) products and small LAPACK calls
        p = _check_points(points)
        found = frame is None and closed
        if frame is None:
            frame = find_axis(p) if closed else default_frame(p)
        local = frame.to_local(p)
        rtz = to_cylindrical(local)
        param = meridian_parametrization(rtz, z_apex=z_apex, pole=closed,
                                         z_base=z_base if closed else None)
        u, v, values, pole = data_channels(model, local, rtz, param, closed)
    return Prepared(model, closed, frame, param, u, v, values, pole, len(p), found)


def knots_for(n_ctrl: tuple[int, int], degree: tuple[int, int], closed: bool
              ) -> tuple[FloatArray, FloatArray]:
    """Uniform knot vectors for an ``n_ctrl`` net: periodic (closed) or clamped in u.

    Parameters
    ----------
    n_ctrl : (int, int)
        Control points around (u) and along (v).
    degree : (int, int)
        Degrees (p, q).
    closed : bool
        Periodic in u (closed model) or clamped (the paper's open surface).

    Returns
    -------
    knots_u, knots_v : ndarray
    """
    nu, nv = n_ctrl
    p, q = degree
    if nv < q + 1 or nu < p + 1:
        raise InputError(f"a degree ({p}, {q}) net needs at least ({p + 1}, {q + 1}) control "
                         f"points; got n_ctrl={n_ctrl}. Raise n_ctrl or lower the degree.")
    ku = periodic_uniform(nu, p) if closed else clamped_uniform(nu, p)
    return ku, clamped_uniform(nv, q)


def check_count(prep: Prepared, knots_u: FloatArray, knots_v: FloatArray,
                degree: tuple[int, int], smoothing: float) -> None:
    """Raise :class:`FitError` when an unpenalised fit has fewer points than unknowns."""
    n_unknown = n_basis(knots_u, int(degree[0]), prep.closed) * n_basis(knots_v,
                                                                         int(degree[1]))
    if prep.n_points < n_unknown and smoothing == 0:
        raise FitError(f"{prep.n_points} points cannot determine {n_unknown} control points "
                       "per coordinate; use fewer control points or smoothing > 0")


def check_graph(prep: Prepared, points: FloatArray) -> dict[str, float]:
    """Refuse closed-model data that are not one layer all around the axis.

    Every criterion applies to an axis found from the points. Around an axis the caller
    gave (the paper's set-up, a contour stack's slice normal) only the layer and neck
    criteria apply: contours that do not enclose that axis at every level are still
    fitted, as the cylindrical model's theta channel allows.

    Of more than :data:`GRAPH_SAMPLE` points a random subset of that size (seeded, so
    the verdict is reproducible) is checked: the measures are fractions of points in
    cells of a grid that stops growing at about 5000 points, and a subset of 65 536
    still puts about 170 points in every cell, so the verdicts agree while the cost
    stays bounded (1.9 s for 10^6 points checked whole).

    Parameters
    ----------
    prep : Prepared
        The prepared data (its frame and parametrisation are used).
    points : ndarray, shape (N, 3)
        The same points, world mm.

    Returns
    -------
    dict
        The measures of :func:`heartspline.fitting.graph.graph_measures` (empty for an
        open surface, which is not checked).

    Raises
    ------
    FitError
        See :func:`heartspline.fitting.graph.check_single_valued`.
    """
    if not prep.closed:
        return {}
    if len(points) > GRAPH_SAMPLE:
        pick = np.random.default_rng(0).integers(0, len(points), GRAPH_SAMPLE)
        points = points[np.unique(pick)]
    with blas_threads_limited():
        rtz = to_cylindrical(prep.frame.to_local(points))
    return check_single_valued(rtz, *prep.param.uv(rtz), around=prep.axis_found)


def fit_prepared(prep: Prepared, knots_u: FloatArray, knots_v: FloatArray,
                 degree: tuple[int, int], smoothing: float,
                 grid_shape: tuple[int, int] | None = None,
                 info: dict[str, Any] | None = None) -> ModelBase:
    """Least-squares fit of prepared data with the given knots.

    ``grid_shape = (n, m)`` declares that the data are an n x m grid (angle-major) with
    one u per angle and one v per slice; it is then solved separably
    (:func:`~heartspline.fitting.grid.fit_grid`, smoothing along v only).
    """
    deg = (int(degree[0]), int(degree[1]))
    check_count(prep, knots_u, knots_v, deg, smoothing)
    with blas_threads_limited():
        net = _solve(prep, knots_u, knots_v, deg, smoothing, grid_shape)
    meta = {"method": "lsq", "smoothing": smoothing, "n_points": prep.n_points,
            "degree": list(deg), "n_ctrl": list(net.shape[:2]), **(info or {})}
    return assemble_model(prep.kind, net, knots_u, knots_v, deg, prep.closed, prep.frame,
                          prep.param, meta)


def _solve(prep: Prepared, knots_u: FloatArray, knots_v: FloatArray, deg: tuple[int, int],
           smoothing: float, grid_shape: tuple[int, int] | None) -> FloatArray:
    """The control net: separable on a full grid, else by normal equations."""
    net = None
    if grid_shape is not None:
        n, m = grid_shape
        ug = prep.u.reshape(n, m)
        vg = prep.v.reshape(n, m)
        turns = ug - ug[:, :1]  # spread of u along each angle's row, modulo whole turns
        spread_u = np.abs(turns - np.round(turns)).max()
        if spread_u < 0.25 / n and np.ptp(vg, axis=0).max() < 1e-9:
            u_axis = np.mod(ug[:, 0], 1.0) if prep.closed else ug[:, 0]
            try:
                net = fit_grid(u_axis, vg[0], prep.values.reshape(n, m, -1), knots_u,
                               knots_v, deg, prep.closed, prep.pole, smoothing)
            except FitError:
                # e.g. fewer slices than control rows, or no data next to the
                # pole without smoothing: the general solver, penalised in u and v, copes
                net = None
                smoothing = smoothing or DEFAULT_SMOOTHING
    if net is None:
        u = prep.u  # theta / 2 pi is in [0, 1] already: skip a 10 ms pass at 10^6
        if prep.closed and not (u.min() >= 0.0 and u.max() <= 1.0):
            u = np.mod(u, 1.0)
        net = fit_scattered(u, prep.v, prep.values, knots_u, knots_v, deg, prep.closed,
                            prep.pole, smoothing)
    return net
