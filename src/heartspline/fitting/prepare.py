"""Data made ready for a fit, and the least-squares fit of such data.

This is the floor the fitting entry points stand on: :func:`prepare` maps points into
a long-axis frame, parametrises them (:mod:`.parametrize`) and splits them into the
channels a model kind splines (:mod:`.channels`); :func:`fit_prepared` solves for the
control net (:mod:`.lsq`). :mod:`.api`, :mod:`.refine`, :mod:`.bias` and :mod:`.paper`
import from here; nothing here imports them.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from heartspline._threads import blas_threads_limited
from heartspline._typing import FloatArray, IntArray
from heartspline.errors import FitError, InputError
from heartspline.fitting.axis import find_axis
from heartspline.fitting.channels import MODEL_KINDS, assemble_model, data_channels
from heartspline.fitting.graph import check_single_valued
from heartspline.fitting.grid import fit_grid_unlimited
from heartspline.fitting.layout import GridLayout, grid_layout, scan_grid
from heartspline.fitting.lsq import fit_scattered
from heartspline.fitting.parametrize import MeridianParametrization, meridian_parametrization
from heartspline.geometry.cylindrical import theta_of
from heartspline.geometry.frames import AxisFrame
from heartspline.models import ModelBase
from heartspline.spline.knots import clamped_uniform, n_basis, periodic_uniform

__all__ = [
    "DEFAULT_SMOOTHING",
    "GRAPH_SAMPLE",
    "Prepared",
    "check_count",
    "check_graph",
    "check_graph_rtz",
    "check_model",
    "check_point_columns",
    "check_points",
    "cylindrical",
    "data_knots",
    "default_frame",
    "fit_prepared",
    "grid_local",
    "knots_for",
    "local_columns",
    "prepare",
    "prepare_local",
    "prepare_points",
    "solve_prepared",
]

COLUMN_POINTS = 1 << 17
"""Most points :func:`prepare_points` copies into coordinate rows (3 MB of them)."""
GRAPH_SAMPLE = 1 << 16
"""Most points :func:`check_graph` looks at (a seeded random subset of larger sets)."""

DEFAULT_SMOOTHING = 1e-6
"""Default second-difference weight for scattered data: small enough not to bias a
well-sampled surface (well under 0.01 mm on the phantoms), large enough to fill the
gap between the lowest slice and the apex pole."""


@dataclass(frozen=True)
class Prepared:
    """Data made ready for fitting: local points, parameters and channel values.

    ``axis_found`` says the frame was found from the points (no frame was given);
    ``layout``, for data declared an angle-major grid, what its rows and columns share
    (:mod:`.layout`).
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
    layout: GridLayout | None = None


def check_points(points: ArrayLike) -> FloatArray:
    """Points as an (N, 3) float array; refuse NaN, inf and collinear sets."""
    p = _as_points(points)
    mean = np.ones(len(p)) @ p / len(p)  # a BLAS product: 8x the speed of p.mean(axis=0)
    with np.errstate(invalid="ignore", over="ignore"):  # NaN, inf: refused just below
        cov = p.T @ p / len(p) - np.outer(mean, mean)  # no (N, 3) centred copy
    _refuse_degenerate(p.T, mean, cov)
    return p


def check_point_columns(points: ArrayLike, origin: FloatArray | None = None) -> FloatArray:
    """:func:`check_points`, returning the coordinates as rows: x, y, z, shape (3, N).

    A contiguous copy of each coordinate (24 bytes a point): its moments and the frame
    change (:func:`local_columns`) then run on contiguous rows, a third of the cost of
    the (N, 3) products. For grids and other moderate sets; the same checks.
    ``origin`` (3,): the rows are those of ``points - origin``, the shift made in the
    same pass as the copy (and the checks made on them: a shift changes neither which
    points are finite nor their spread).
    """
    p = _as_points(points)
    if origin is None:
        q = np.ascontiguousarray(p.T)
    else:
        q = np.empty((3, len(p)))
        np.subtract(p.T, origin[:, None], out=q)
    mean = q.sum(axis=1) / q.shape[1]
    # six dot products of rows (a (3, N) @ (N, 3) product is a slow BLAS shape)
    second = np.empty((3, 3))
    for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)):
        second[i, j] = second[j, i] = q[i] @ q[j]
    with np.errstate(invalid="ignore", over="ignore"):  # NaN, inf: refused just below
        cov = second / q.shape[1] - np.outer(mean, mean)
    _refuse_degenerate(q, mean, cov)
    return q


def local_columns(frame: AxisFrame, q: FloatArray) -> FloatArray:
    """World coordinate rows (3, N) -> local points (N, 3), each column contiguous.

    :meth:`AxisFrame.to_local` of the points (the same products, ``R (p - o)``), laid
    out Fortran-ordered; ``q`` is overwritten with ``p - o``.
    """
    q -= frame.origin[:, None]
    return _rotated(frame, q)


def _rotated(frame: AxisFrame, q: FloatArray) -> FloatArray:
    """Rows of ``p - o`` (3, N) -> local points ``R (p - o)`` (N, 3), Fortran-ordered."""
    out = np.empty_like(q)
    np.matmul(frame.rotation, q, out=out)
    return out.T


def grid_local(grid: FloatArray, frame: AxisFrame | None, closed: bool
               ) -> tuple[FloatArray, AxisFrame, bool]:
    """An (n, m, 3) grid's points checked and moved into the frame, for :func:`prepare_local`.

    Parameters
    ----------
    grid : ndarray, shape (n, m, 3)
        World mm, angle-major.
    frame : AxisFrame, optional
        Long axis; default found from the points (closed) or world z (open), as in
        :func:`prepare`.
    closed : bool
        Closed model or the paper's open surface.

    Returns
    -------
    local : ndarray, shape (n m, 3)
        Local points, each column contiguous (:func:`local_columns`).
    frame : AxisFrame
    found : bool
        The frame was found from the points.
    """
    if frame is not None:  # the shift in the copy's pass: the same p - o, one pass less
        return _rotated(frame, check_point_columns(grid.reshape(-1, 3), frame.origin)), frame, False
    q = check_point_columns(grid.reshape(-1, 3))
    frame = find_axis(q.T) if closed else default_frame(q.T)
    return local_columns(frame, q), frame, closed


def _as_points(points: ArrayLike) -> FloatArray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points must be an (N, 3) array of world mm; got shape {p.shape}")
    if len(p) == 0:
        raise InputError("no points were given; a surface needs data")
    return p


def _refuse_degenerate(q: FloatArray, mean: FloatArray, cov: FloatArray) -> None:
    """Refuse NaN or inf points and collinear sets, from their moments; q is (3, N)."""
    if not np.isfinite(cov).all():  # NaN or inf somewhere (or an overflow)
        bad = ~np.all(np.isfinite(q), axis=0)
        if bad.any():
            raise InputError(f"{int(bad.sum())} points contain NaN or inf (first at index "
                             f"{int(np.flatnonzero(bad)[0])}); remove them first")
        centred = q - mean[:, None]
        cov = centred @ centred.T / q.shape[1]
    if _clearly_spread(cov):
        return
    spread = np.sqrt(np.abs(np.linalg.eigvalsh(cov)))[::-1]
    if spread[1] <= 1e-7 * max(spread[0], 1e-300):
        raise InputError("the points are collinear (or all coincide): they span no surface")


def _clearly_spread(cov: FloatArray) -> bool:
    r"""Whether a 3 x 3 covariance is far from collinear, without its eigenvalues.

    For eigenvalues :math:`\lambda_1 \ge \lambda_2 \ge \lambda_3 \ge 0`, the sum of the
    principal 2 x 2 minors :math:`c_2 = \lambda_1 \lambda_2 + \lambda_1 \lambda_3 + \lambda_2
    \lambda_3 \le 3 \lambda_1 \lambda_2` and the trace :math:`T \ge \lambda_1`, so
    :math:`\lambda_2 / \lambda_1 \ge c_2 / (3 T^2)`. Where that bound exceeds 1e-12 (a
    spread ratio of 1e-6, against the 1e-7 refused, far above the rounding of
    :math:`c_2`), the set is not collinear; otherwise the eigenvalues decide.
    """
    c = cov
    trace = float(c[0, 0] + c[1, 1] + c[2, 2])
    minors = float(c[0, 0] * c[1, 1] - c[0, 1] * c[1, 0] + c[0, 0] * c[2, 2]
                   - c[0, 2] * c[2, 0] + c[1, 1] * c[2, 2] - c[1, 2] * c[2, 1])
    return trace > 0.0 and minors > 3e-12 * trace * trace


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
    check_model(model)
    with blas_threads_limited():  # (N, 3) @ (3, 3) products and small LAPACK calls
        return prepare_points(points, model, frame, closed, z_apex, z_base)[0]


def prepare_points(points: ArrayLike, model: str, frame: AxisFrame | None, closed: bool,
                   z_apex: float | None, z_base: float | None
                   ) -> tuple[Prepared, FloatArray]:
    """:func:`prepare` for callers already inside a one-thread block; also (r, theta, z).

    The second result is the points' local cylindrical coordinates (N, 3), for
    :func:`check_graph_rtz`. Up to :data:`COLUMN_POINTS` points are checked and moved
    into the frame as coordinate rows (:func:`check_point_columns`,
    :func:`local_columns`; the local points, a Cartesian model's values, then come
    Fortran-ordered); more, in place as (N, 3) products (no copy of the coordinates).
    """
    p = _as_points(points)
    if frame is not None and len(p) <= COLUMN_POINTS:  # shifted in the copy's pass
        local = _rotated(frame, check_point_columns(p, frame.origin))
        return prepare_local(local, model, frame, closed, False, z_apex, z_base,
                             reuse_local=True)
    q = check_point_columns(p) if len(p) <= COLUMN_POINTS else None
    if q is None:
        check_points(p)
    found = frame is None and closed
    if frame is None:
        frame = find_axis(p) if closed else default_frame(p)
    local = frame.to_local(p) if q is None else local_columns(frame, q)
    return prepare_local(local, model, frame, closed, found, z_apex, z_base, reuse_local=True)


def check_model(model: str) -> None:
    """Refuse an unknown model kind (:data:`MODEL_KINDS`)."""
    if model not in MODEL_KINDS:
        raise InputError(f"unknown model {model!r}; expected one of {MODEL_KINDS}")


def cylindrical(local: FloatArray) -> FloatArray:
    r"""Local points (N, 3) -> (r, theta, z) (N, 3), column by column in memory.

    The numbers of :func:`heartspline.geometry.cylindrical.to_cylindrical` (theta by
    eq. 5 in [0, 2 pi), 0 on the axis) with r as :math:`\sqrt{x^2 + y^2}` (within an
    ulp of ``hypot``, at a tenth of its cost). Each column is contiguous (the array is
    Fortran-ordered), so per-channel work reads it in place.
    """
    x, y = local[:, 0], local[:, 1]
    out = np.empty((3, len(local)))
    r, t = out[0], out[1]
    np.multiply(x, x, out=r)
    np.multiply(y, y, out=t)  # scratch: the angles overwrite it next
    r += t
    np.sqrt(r, out=r)
    theta_of(x, y, out=t)  # eq. 5's [0, 2 pi), into the buffer
    out[2] = local[:, 2]
    return out.T


def prepare_local(local: FloatArray, model: str, frame: AxisFrame, closed: bool, found: bool,
                  z_apex: float | None, z_base: float | None,
                  grid_shape: tuple[int, int] | None = None, reuse_local: bool = False
                  ) -> tuple[Prepared, FloatArray]:
    """:func:`prepare` of points already checked and in the frame; also their (r, theta, z).

    For callers that run it inside their own one-thread block (:func:`prepare`, the
    grid path of :func:`heartspline.fitting.api.fit`). ``grid_shape`` declares an
    angle-major n x m grid (see
    :func:`~heartspline.fitting.parametrize.meridian_parametrization`); its rows and
    columns are looked at once (:func:`~heartspline.fitting.layout.scan_grid`) and its
    :class:`~heartspline.fitting.layout.GridLayout` kept in ``Prepared.layout``.
    ``reuse_local``: the caller is done with ``local``, whose memory may then hold the
    values (:func:`~heartspline.fitting.channels.data_channels`).
    """
    rtz = cylindrical(local)
    scan = None if grid_shape is None else scan_grid(rtz, grid_shape)
    heights = None if scan is None else scan.heights
    param = meridian_parametrization(rtz, z_apex=z_apex, pole=closed,
                                     z_base=z_base if closed else None, grid_shape=grid_shape,
                                     scan=scan)
    u, v, values, pole = data_channels(model, local, rtz, param, closed, heights,
                                       None if scan is None else scan.u, reuse_local)
    layout = None
    if grid_shape is not None:
        by_column = heights is not None and (param.rim is None or model == "radial")
        layout = grid_layout(grid_shape, u, v[:grid_shape[1]].copy() if by_column else None,
                             scan)
    return Prepared(model, closed, frame, param, u, v, values, pole, len(local), found,
                    layout), rtz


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
    ku, kv = _knots(int(n_ctrl[0]), int(n_ctrl[1]), int(degree[0]), int(degree[1]),
                    bool(closed))
    return ku.copy(), kv.copy()


#: :func:`data_knots` counts the parameters in this many equal bins of [0, 1].
KNOT_BINS = 4096
#: No span of :func:`data_knots` is shorter than this share of the uniform span.
MIN_SPAN_SHARE = 0.5
#: :func:`data_knots` follows data that leave none of this many equal bins per span
#: empty between the first datum and the last; others (slices, guide points) keep
#: uniform knots.
DENSE_BINS_PER_SPAN = 16


def data_knots(v: FloatArray, knots: FloatArray, degree: int) -> FloatArray:
    """Clamped knots whose interior ones divide the data's parameters into equal shares.

    The parameter stays meridian arc length (which resolves the closed apex); the knots
    are placed so that every span holds about as many data as the others, as in
    least-squares approximation (Piegl & Tiller, *The NURBS Book*, eq. 9.68-9.69).
    Uniform knots in arc length spend a span on the apex cap, where data taken at equal
    heights are sparse, and are longer than the data's own spacing along the rest of the
    band (a 16 x 12 fit of 10^5 points of the benchmark shape: RMS 0.077 mm against 0.085,
    and less dependent on where a feature falls between knots; ``bench/fit_bench.py
    --phases``). Where there are no data, below the first datum (an extrapolated apex)
    or above the last, the knots keep the spacing of the data's mean density, as
    uniform knots would. No span is shorter than :data:`MIN_SPAN_SHARE` of the uniform
    one.

    The rule is for data that sample the axis densely (point clouds, meshes: data in
    every one of :data:`DENSE_BINS_PER_SPAN` bins per span). Data on slices (contour stacks,
    label maps, a ray grid) or a few hundred guide points come in lumps along v: the
    quantiles would fall on the lumps, and on real short-axis stacks they moved the
    volumes by up to 10 % (Sunnybrook's image pipeline at ED, biv-me's guide points with
    their valve points); those keep uniform knots.

    The shares are counted in :data:`KNOT_BINS` bins (every datum, one pass) and
    interpolated within a bin.

    Parameters
    ----------
    v : ndarray, shape (N,)
        Data parameters in [0, 1] (values outside are clipped).
    knots : ndarray
        Clamped knot vector on [0, 1] whose interior count is kept.
    degree : int

    Returns
    -------
    ndarray
        A new knot vector of the same length.
    """
    n_inner = len(knots) - 2 * (degree + 1)
    if n_inner <= 0 or len(v) == 0:
        return np.array(knots, dtype=float)
    n_coarse = min(DENSE_BINS_PER_SPAN * (n_inner + 1), KNOT_BINS)
    if len(v) < n_coarse:  # too few data to fill every coarse bin between their ends?
        first, last = (int(min(max(float(end) * KNOT_BINS, 0.0), KNOT_BINS - 1.0)) * n_coarse
                       // KNOT_BINS for end in (v.min(), v.max()))
        if len(v) < last - first + 1:
            return np.array(knots, dtype=float)   # lumps along v: uniform knots
    cells = np.multiply(v, KNOT_BINS)
    np.clip(cells, 0, KNOT_BINS - 1, out=cells)
    counts = np.bincount(cells.astype(np.intp), minlength=KNOT_BINS)
    held = counts > 0
    first, last = int(np.argmax(held)), KNOT_BINS - 1 - int(np.argmax(held[::-1]))
    coarse = np.add.reduceat(counts, _coarse_starts(n_coarse))
    if not coarse[first * n_coarse // KNOT_BINS:last * n_coarse // KNOT_BINS + 1].all():
        return np.array(knots, dtype=float)       # lumps along v: uniform knots
    counts = counts.astype(float)
    mean = counts[first:last + 1].sum() / (last - first + 1)
    counts[:first] = mean
    counts[last + 1:] = mean
    cdf = np.concatenate([[0.0], np.cumsum(counts)])
    inner = np.interp(np.arange(1, n_inner + 1) / (n_inner + 1) * cdf[-1], cdf,
                      np.linspace(0.0, 1.0, KNOT_BINS + 1))
    inner = np.cumsum(_floored(np.diff(inner, prepend=0.0, append=1.0),
                               MIN_SPAN_SHARE / (n_inner + 1)))[:-1]
    return np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])


@lru_cache(maxsize=16)
def _coarse_starts(n_coarse: int) -> IntArray:
    """First of the :data:`KNOT_BINS` bins in each of ``n_coarse`` equal coarse bins."""
    return -(-np.arange(n_coarse) * KNOT_BINS // n_coarse)


def _floored(spans: FloatArray, floor: float) -> FloatArray:
    """Spans summing to 1 with none below ``floor``.

    The short ones are raised to it and the others shrunk in one proportion (at most one
    pass per span).
    """
    low = np.zeros(len(spans), dtype=bool)
    while True:
        scale = (1.0 - floor * low.sum()) / spans[~low].sum()
        more = low | (spans * scale < floor)
        if more.sum() == low.sum():
            return np.where(low, floor, spans * scale)
        low = more


@lru_cache(maxsize=64)
def _knots(nu: int, nv: int, p: int, q: int, closed: bool) -> tuple[FloatArray, FloatArray]:
    """:func:`knots_for`, once per net, degrees and kind (the caller copies them)."""
    if nv < q + 1 or nu < p + 1:
        raise InputError(f"a degree ({p}, {q}) net needs at least ({p + 1}, {q + 1}) control "
                         f"points; got n_ctrl={(nu, nv)}. Raise n_ctrl or lower the degree.")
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
    stays bounded.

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
        open surface, which is not checked; without the "all around" ones when the
        axis was given).

    Raises
    ------
    FitError
        See :func:`heartspline.fitting.graph.check_single_valued`.
    """
    if not prep.closed:
        return {}
    with blas_threads_limited():
        sub = _sample(points)
        rtz = cylindrical(prep.frame.to_local(sub))
        if sub is points:                  # the prepared points themselves
            return check_graph_rtz(prep, rtz)
        u, v = prep.param.uv(rtz)
        return check_single_valued(rtz, u, v, around=prep.axis_found)


def _sample(a: FloatArray) -> FloatArray:
    """At most :data:`GRAPH_SAMPLE` rows of ``a``: a seeded random subset of larger sets."""
    if len(a) <= GRAPH_SAMPLE:
        return a
    return a[np.unique(np.random.default_rng(0).integers(0, len(a), GRAPH_SAMPLE))]


def check_graph_rtz(prep: Prepared, rtz: FloatArray, grid_shape: tuple[int, int] | None = None
                    ) -> dict[str, float]:
    """:func:`check_graph` of the prepared points' own (r, theta, z), shape (N, 3).

    The second result of :func:`prepare_points` or :func:`prepare_local`: no second
    frame change. Where all of them are checked and the model splines u and v
    themselves (Cartesian, cylindrical), their parameters are ``prep.u`` and ``prep.v``.
    ``grid_shape``: an angle-major n x m grid (see
    :func:`heartspline.fitting.graph.graph_measures`).
    """
    if not prep.closed:
        return {}
    sub = _sample(rtz)
    layout = prep.layout
    if sub is rtz and prep.kind != "radial":
        u, v = prep.u, prep.v
    else:
        u, v = prep.param.uv(sub)
        grid_shape = layout = None
    return check_single_valued(sub, u, v, around=prep.axis_found, grid_shape=grid_shape,
                               layout=layout)


def fit_prepared(prep: Prepared, knots_u: FloatArray, knots_v: FloatArray,
                 degree: tuple[int, int], smoothing: float,
                 grid_shape: tuple[int, int] | None = None,
                 info: dict[str, Any] | None = None) -> ModelBase:
    """Least-squares fit of prepared data with the given knots.

    ``grid_shape = (n, m)`` declares that the data are an n x m grid (angle-major) with
    one u per angle and one v per slice; it is then solved separably
    (:func:`~heartspline.fitting.grid.fit_grid`, smoothing along v only).
    """
    with blas_threads_limited():
        return solve_prepared(prep, knots_u, knots_v, degree, smoothing, grid_shape, info)


def solve_prepared(prep: Prepared, knots_u: FloatArray, knots_v: FloatArray,
                   degree: tuple[int, int], smoothing: float,
                   grid_shape: tuple[int, int] | None = None,
                   info: dict[str, Any] | None = None) -> ModelBase:
    """:func:`fit_prepared` for callers already inside a one-thread block."""
    deg = (int(degree[0]), int(degree[1]))
    check_count(prep, knots_u, knots_v, deg, smoothing)
    net = _solve(prep, knots_u, knots_v, deg, smoothing, grid_shape)
    meta = {"method": "lsq", "smoothing": smoothing, "n_points": prep.n_points,
            "degree": list(deg), "n_ctrl": list(net.shape[:2]), **(info or {})}
    return assemble_model(prep.kind, net, knots_u, knots_v, deg, prep.closed, prep.frame,
                          prep.param, meta)


def _on_grid(prep: Prepared, n: int, m: int) -> bool:
    """Whether the n x m data have one u per angle (modulo whole turns) and one v per slice.

    The u test: each angle's u spread, modulo whole turns, under a quarter of the angle
    step; it is the row's plain spread wherever that is already small (no row crosses
    the seam), without rounding every point. A separable ``prep.layout`` answers both.
    """
    if prep.layout is not None and prep.layout.shape == (n, m) and prep.layout.separable:
        return True
    ug = prep.u.reshape(n, m)
    vg = prep.v.reshape(n, m)
    if np.max(vg.max(axis=0) - vg.min(axis=0)) >= 1e-9:
        return False
    if np.max(ug.max(axis=1) - ug.min(axis=1)) < 0.25 / n:
        return True
    turns = ug - ug[:, :1]  # spread of u along each angle's row, modulo whole turns
    return bool(np.abs(turns - np.round(turns)).max() < 0.25 / n)


def _solve(prep: Prepared, knots_u: FloatArray, knots_v: FloatArray, deg: tuple[int, int],
           smoothing: float, grid_shape: tuple[int, int] | None) -> FloatArray:
    """The control net: separable on a full grid, else by normal equations."""
    net = None
    if grid_shape is not None and _on_grid(prep, *grid_shape):
        n, m = grid_shape
        lay = prep.layout
        if lay is not None and lay.shape == (n, m) and lay.separable:
            assert lay.u_rows is not None and lay.v_cols is not None
            u_axis, v_axis = lay.u_rows, lay.v_cols  # the rows' u, in [0, 1) already
        else:
            u0 = prep.u[::m]
            u_axis, v_axis = (np.mod(u0, 1.0) if prep.closed else u0), prep.v[:m]
        try:
            net = fit_grid_unlimited(u_axis, v_axis, prep.values.reshape(n, m, -1),
                                     knots_u, knots_v, deg, prep.closed, prep.pole, smoothing)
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
