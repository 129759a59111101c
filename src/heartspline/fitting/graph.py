r"""Is the data a single-valued graph about the long axis? The check before a closed fit.

A closed model (:mod:`heartspline.models`) is one layer around its axis: a radius for
every angle u and every meridian position v. Data that are not (a fold, two layers, a
C-shape, a torus, two bodies) cannot be fitted honestly: least squares returns a surface
between the layers and a volume that means nothing. Three measurable criteria, on the
points' own (u, v) parameters and their distance :math:`\rho` from the axis:

**Layers.** The (u, v) square is cut into cells (about 12 points each; at most 24 x 16).
In a cell of a single layer the radii spread continuously over at most the radius change
across the cell, which is no more than the cell's extent along the meridian,
:math:`e = (H + \bar\rho) / n_v` (H the data's height, :math:`\bar\rho` their mean
radius, a bound on the meridian's length). Two layers leave a *gap* in the sorted radii.
A cell is layered when the largest gap with at least 3 points on each side exceeds
both :math:`2e` and :math:`0.2` times the cell's mean radius (so noise, which leaves no
gaps of that size, does not count). The data are refused when the layered cells hold
more than :data:`MAX_LAYERED` of the points. Sparse data (a mesh of a thousand vertices)
leave too few points per cell for a gap on both sides, so a second measure looks at the
*spread*: in each cell the radius is fitted as a plane in (u, v); one layer leaves
residuals of the order of the noise, two layers half their separation. The data are
refused when cells whose residual RMS exceeds :data:`SPREAD` times their mean radius hold
more than :data:`MAX_SPREAD` of the points.

**All around.** Every band of v (the rows of cells) holding at least 8 points must
surround the axis: the largest angle between neighbouring points about the axis must be
at most :data:`MAX_GAP_DEG`. Refused when the bands with a larger gap hold more than
:data:`MAX_OPEN` of the points (a C-shape; bodies beside the axis).

**No neck.** The radius of a band (the 10th percentile of its points' radii) must not
fall below :data:`NECK` times the largest band radius on *both* sides of it: such a
surface returns to the axis between apex and base (two bodies along the axis).

A measured quantity is reported in the error, so a borderline case can be judged.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import FitError
from heartspline.fitting.layout import GridLayout

__all__ = ["MAX_GAP_DEG", "MAX_LAYERED", "MAX_OPEN", "MAX_SPREAD", "NECK", "SPREAD",
           "check_single_valued", "graph_measures"]

MAX_LAYERED = 0.05
"""Largest fraction of the points allowed in cells that hold two layers."""
MAX_GAP_DEG = 60.0
"""Largest empty angle about the axis allowed in a band of v, degrees."""
MAX_OPEN = 0.10
"""Largest fraction of the points allowed in bands with a larger empty angle."""
NECK = 0.3
"""A band's median radius below this fraction of the largest on both sides is a neck."""
SPREAD = 0.1
"""A cell whose radii scatter about their (u, v) plane by more than this fraction of their
mean radius holds two layers (real contours and meshes: at most 0.08, measured; tori of a
thousand vertices: 0.12-0.43)."""
MAX_SPREAD = 0.25
"""Largest fraction of the points allowed in cells with such a spread."""

_PER_CELL = 12
_SIDE = 3
_MIN_BAND = 8


def _cells(n: int) -> tuple[int, int]:
    """Cells around (u) and along (v) for n points: about 12 points per cell."""
    nu = int(min(max((1.5 * n / _PER_CELL) ** 0.5, 4), 24))
    return nu, int(min(max(nu / 1.5, 3), 16))


def _layer_gaps(cell: IntArray, rho: FloatArray, size: IntArray, threshold: FloatArray,
                maybe: np.ndarray, n_points: int) -> tuple[float, float]:
    """Layered fraction and largest layer gap, sorting only the cells flagged ``maybe``.

    A cell's layer gap (the largest gap between its sorted radii with at least 3 on each
    side) is at most its radius range, so only cells whose range exceeds the threshold
    can be layered (``maybe``); ``cell`` and ``rho`` are the points of those cells.
    """
    if not maybe.any():
        return 0.0, 0.0
    order = np.lexsort((rho, cell))
    c, r = cell[order], rho[order]
    kept = np.where(maybe, size, 0)
    pos = np.arange(len(c)) - (np.cumsum(kept) - kept)[c]
    gap = np.diff(r)
    ok = (c[:-1] == c[1:]) & (pos[:-1] >= _SIDE - 1) & (pos[:-1] <= size[c[:-1]] - _SIDE - 1)
    best = np.zeros(len(size))
    np.maximum.at(best, c[:-1][ok], gap[ok])
    layered = best > threshold
    return float(size[layered].sum() / n_points), float(best[layered].max(initial=0.0))


def _layered_fraction(cell: IntArray, rho: FloatArray, n_cells: int, extent: float
                      ) -> tuple[float, float]:
    """Fraction of points in layered cells, and the largest layer gap found (mm)."""
    size = np.bincount(cell, minlength=n_cells)
    mean_r = np.bincount(cell, weights=rho, minlength=n_cells) / np.maximum(size, 1)
    threshold = np.maximum(2.0 * extent, 0.2 * mean_r)
    hi = np.full(n_cells, -np.inf)
    lo = np.full(n_cells, np.inf)
    np.maximum.at(hi, cell, rho)
    np.minimum.at(lo, cell, rho)
    maybe = (size >= 2 * _SIDE) & (hi - lo > threshold)
    pick = maybe[cell]
    return _layer_gaps(cell[pick], rho[pick], size, threshold, maybe, len(rho))


def _plane_scatter(size: FloatArray, mean_r: FloatArray, g00: FloatArray, g01: FloatArray,
                   g11: FloatArray, b0: FloatArray, b1: FloatArray, rr: FloatArray
                   ) -> tuple[float, float]:
    """Spread fraction and worst spread from per-cell centred sums (see :func:`_spread_fraction`).

    ``g`` are the sums of the centred (u, v) products, ``b`` those of (u, v) times the
    centred radius, ``rr`` of the squared centred radius.
    """
    g00, g11 = g00 + 1e-12, g11 + 1e-12
    det = g00 * g11 - g01 * g01  # > 0: a Gram matrix plus 1e-12 I
    fit = (b0 * (g11 * b0 - g01 * b1) + b1 * (g00 * b1 - g01 * b0)) / det  # b^T G^-1 b
    rel = np.sqrt(np.maximum(rr - fit, 0.0) / np.maximum(size, 1.0)) / np.maximum(mean_r, 1e-12)
    counted = size >= 2 * _SIDE
    spread = counted & (rel > SPREAD)
    return float(size[spread].sum() / size.sum()), float(rel[counted].max(initial=0.0))


def _spread_fraction(cell: IntArray, rho: FloatArray, u: FloatArray, v: FloatArray,
                     n_cells: int) -> tuple[float, float]:
    """Fraction of points in cells of two layers by their radial scatter, and the worst.

    A cell counts when its radii scatter about their least-squares plane in (u, v) by
    more than :data:`SPREAD` of their mean radius. One plane per cell, from per-cell
    sums (bincount), so the cost is linear in the number of points.
    """
    def sums(x: FloatArray) -> FloatArray:
        return np.asarray(np.bincount(cell, weights=x, minlength=n_cells), dtype=float)

    size = np.bincount(cell, minlength=n_cells).astype(float)
    n = np.maximum(size, 1.0)
    cu = u - (sums(u) / n)[cell]
    cv = v - (sums(v) / n)[cell]
    mean_r = sums(rho) / n
    r = rho - mean_r[cell]
    return _plane_scatter(size, mean_r, sums(cu * cu), sums(cu * cv), sums(cv * cv),
                          sums(cu * r), sums(cv * r), sums(r * r))


@dataclass(frozen=True)
class _GridCells:
    """Cells of an n x m grid that are blocks of whole rows (angles) x columns (slices).

    Row i has the parameter ``u[i]`` and cell ``iu[i]``, column j ``v[j]`` and ``iv[j]``,
    both non-decreasing; ``count_u`` and ``count_v`` are the rows (columns) in each u
    (v) cell; ``rows`` and ``cols`` start the occupied cells' blocks.
    """

    u: FloatArray
    v: FloatArray
    iu: IntArray
    iv: IntArray
    nu: int
    nv: int
    count_u: IntArray
    count_v: IntArray
    rows: IntArray
    cols: IntArray
    occ_u: IntArray
    occ_v: IntArray

    def full(self, part: FloatArray, fill: float) -> FloatArray:
        """An (occupied u, occupied v) array placed in the (nu, nv) cells."""
        if part.shape == (self.nu, self.nv):
            return part
        out = np.full((self.nu, self.nv), fill)
        out[self.occ_u[:, None], self.occ_v] = part
        return out

    def ids(self, mask: np.ndarray) -> tuple[IntArray, np.ndarray]:
        """The cell of every grid point (n, m) and which lie in the cells ``mask`` (nu, nv)."""
        cell = self.iu[:, None] * self.nv + self.iv[None, :]
        return cell, mask[self.iu][:, self.iv]


_GRID_TOL = 1e-12
_GRID_MIN_POINTS = 2000
"""Fewest points for which the block sums of a grid beat the per-point ones (measured with
a known layout: 1000 points 124 us per point against 129 in blocks, 2000 173 against 148,
20 000 1320 against 290)."""


def _grid_cells(u: FloatArray, v: FloatArray, nu: int, nv: int,
                layout: GridLayout | None = None) -> _GridCells | None:
    """Block cells of (n, m) parameters, or None where the grid is not that regular.

    Regular means: u in [0, 1) and v in [0, 1]; every row's u within :data:`_GRID_TOL`
    of its first column's and
    every column's v within it of its first row's; every point in its row's u cell and
    its column's v cell (the cell index is monotone in the parameter, so a row whose
    smallest and largest u share a cell has all its points there); the cells
    non-decreasing down the rows and along the columns. A separable ``layout`` knows
    the rows' u ranges and the columns' v already, so only the cells are looked at.
    """
    if layout is not None and layout.separable:
        assert layout.u_low is not None and layout.u_high is not None
        assert layout.u_rows is not None and layout.v_cols is not None
        u_lo, u_hi = layout.u_low, layout.u_high
        v_lo = v_hi = layout.v_cols
        if v_lo.min() < 0.0 or v_hi.max() > 1.0:
            return None
        u_first, v_first = layout.u_rows, layout.v_cols
    else:
        u_lo, u_hi, v_lo, v_hi = u.min(axis=1), u.max(axis=1), v.min(axis=0), v.max(axis=0)
        if (u_lo.min() < 0.0 or u_hi.max() >= 1.0 or v_lo.min() < 0.0 or v_hi.max() > 1.0
                or (u_hi - u_lo).max() > _GRID_TOL or (v_hi - v_lo).max() > _GRID_TOL):
            return None
        u_first, v_first = u[:, 0], v[0]
    iu = np.minimum((u_lo * nu).astype(np.intp), nu - 1)
    iv = np.minimum((v_lo * nv).astype(np.intp), nv - 1)
    if (not np.array_equal(iu, np.minimum((u_hi * nu).astype(np.intp), nu - 1))
            or (v_hi is not v_lo
                and not np.array_equal(iv, np.minimum((v_hi * nv).astype(np.intp), nv - 1)))
            or (iu[1:] < iu[:-1]).any() or (iv[1:] < iv[:-1]).any()):
        return None
    cu, cv = np.bincount(iu, minlength=nu), np.bincount(iv, minlength=nv)
    occ_u, occ_v = np.flatnonzero(cu), np.flatnonzero(cv)
    return _GridCells(u_first, v_first, iu, iv, nu, nv, cu, cv, np.cumsum(cu[occ_u]) - cu[occ_u],
                      np.cumsum(cv[occ_v]) - cv[occ_v], occ_u, occ_v)


def _grid_layers_and_spread(g: _GridCells, rho: FloatArray, extent: float
                            ) -> tuple[tuple[float, float], tuple[float, float]]:
    r"""Both per-cell measures on block cells; rho is (n, m).

    Within a block u depends on the row only and v on the column only, so the centred
    sums separate: :math:`\sum (u - \bar u)(r - \bar r) = \sum_i (u_i - \bar u) R_i` with
    :math:`R_i` the row's sum over the block's columns, likewise in v, and
    :math:`\sum (u - \bar u)(v - \bar v) = 0`. A block can hold a layer gap only where
    its radius range exceeds the threshold; no block can when twice the largest
    deviation of a radius from its block's mean is below the smallest threshold. The
    per-point products reuse the deviations' grid (no further temporaries of its size).
    """
    cu, cv = g.count_u[g.occ_u], g.count_v[g.occ_v]
    n_occ = np.outer(cu, cv).astype(float)
    row_sums = np.add.reduceat(rho, g.cols, axis=1)            # (n, occupied v)
    mean_r = np.add.reduceat(row_sums, g.rows, axis=0) / n_occ  # (occupied u, occupied v)
    # every point's block mean, then its deviation from it, in place
    centred = np.repeat(np.repeat(mean_r, cu, axis=0), cv, axis=1)
    np.subtract(rho, centred, out=centred)
    scratch = centred  # for the per-point products once the deviations are summed
    # layers
    size = g.full(n_occ, 0.0)
    threshold = g.full(np.maximum(2.0 * extent, 0.2 * mean_r), np.inf)
    layers = (0.0, 0.0)
    if 2.0 * max(float(centred.max(initial=0.0)), -float(centred.min(initial=0.0))) > float(
            threshold.min()):
        hi = np.maximum.reduceat(np.maximum.reduceat(rho, g.cols, axis=1), g.rows, axis=0)
        lo = np.minimum.reduceat(np.minimum.reduceat(rho, g.cols, axis=1), g.rows, axis=0)
        maybe = (size >= 2 * _SIDE) & (g.full(hi - lo, 0.0) > threshold)
        if maybe.any():
            cell, pick = g.ids(maybe)
            layers = _layer_gaps(cell[pick], rho[pick], size.ravel().astype(np.intp),
                                 threshold.ravel(), maybe.ravel(), rho.size)
    # spread: the plane fit of every block from separable sums
    rr = np.add.reduceat(np.add.reduceat(np.square(centred, out=scratch), g.cols, axis=1),
                         g.rows, axis=0)
    du = g.u - np.repeat(np.add.reduceat(g.u, g.rows) / cu, cu)    # (n,) u minus block mean
    dv = g.v - np.repeat(np.add.reduceat(g.v, g.cols) / cv, cv)    # (m,)
    g00 = np.add.reduceat(du * du, g.rows)[:, None] * cv[None, :].astype(float)
    g11 = cu[:, None].astype(float) * np.add.reduceat(dv * dv, g.cols)[None, :]
    b0 = np.add.reduceat(du[:, None] * row_sums, g.rows, axis=0)
    b1 = np.add.reduceat(np.add.reduceat(np.multiply(rho, dv, out=scratch), g.cols, axis=1),
                         g.rows, axis=0)
    scatter = _plane_scatter(n_occ.ravel(), mean_r.ravel(), g00.ravel(),
                             np.zeros(n_occ.size), g11.ravel(), b0.ravel(), b1.ravel(),
                             rr.ravel())
    return layers, scatter


def _band_order(band: IntArray, x: FloatArray, period: float) -> IntArray:
    """Indices sorting points by band, then by ``x`` in [0, period): one float sort.

    The key ``band * 2 period + x`` keeps the bands apart exactly; within a band it
    rounds x to a unit in the last place of the key (at most about 1e-13 relative to
    ``period`` for 16 bands), so values closer than that may come out swapped.
    """
    return np.argsort(band * (2.0 * period) + x)


def _open_fraction(band: IntArray, theta: FloatArray, n_bands: int) -> tuple[float, float]:
    """Fraction of points in bands with a large empty angle, and the largest (degrees)."""
    order = _band_order(band, theta, 2 * np.pi)
    b, t = band[order], theta[order]
    size = np.bincount(b, minlength=n_bands)
    first = np.cumsum(size) - size
    gap = np.diff(t, append=0.0)
    same = np.append(b[:-1] == b[1:], False)
    gap[~same] = 0.0
    widest = np.zeros(n_bands)
    np.maximum.at(widest, b, gap)
    # the wrap-around gap of each band: from its last angle to its first plus a turn
    has = size > 0
    last = first + size - 1
    wrap = np.zeros(n_bands)
    wrap[has] = t[first[has]] + 2 * np.pi - t[last[has]]
    widest = np.degrees(np.maximum(widest, wrap))
    open_ = (size >= _MIN_BAND) & (widest > MAX_GAP_DEG)
    counted = size >= _MIN_BAND
    return (float(size[open_].sum() / len(b)),
            float(widest[counted].max(initial=0.0)))


def _lerp(a: FloatArray, b: FloatArray, t: FloatArray) -> FloatArray:
    """Numpy's quantile interpolation: ``a + (b - a) t``, or ``b - (b - a)(1 - t)`` for t >= 0.5."""
    diff = b - a
    return np.where(t >= 0.5, b - diff * (1 - t), a + diff * t)


def _ranks(size: IntArray, q: float) -> tuple[IntArray, IntArray, FloatArray]:
    """Order statistics below and above quantile q of runs of ``size`` (numpy's linear method)."""
    virtual = (size - 1) * q
    below = np.floor(virtual)
    lo = below.astype(np.intp)
    return lo, np.minimum(lo + 1, size - 1), virtual - below


def _band_radii(band: IntArray, rho: FloatArray, n_bands: int) -> FloatArray:
    """The 10th percentile of the radius in each band of at least 8 points, apex first.

    The numbers of ``numpy.quantile`` band by band, after one sort by band and radius
    (see :func:`_band_order`).
    """
    size = np.bincount(band, minlength=n_bands)
    x = rho[_band_order(band, rho, float(rho.max(initial=0.0)) + 1.0)]
    keep = size >= _MIN_BAND
    first = (np.cumsum(size) - size)[keep]
    lo, hi, t = _ranks(size[keep], 0.1)
    return _lerp(x[first + lo], x[first + hi], t)


def _grid_band_radii(g: _GridCells, rho: FloatArray) -> FloatArray:
    """:func:`_band_radii` on block cells: a band is a range of columns of rho (n, m).

    The bands' slices, gathered from the transposed grid as one row per band and padded
    with +inf to the widest band (which leaves their low order statistics alone), are
    partitioned at once at the largest rank any band needs; the values below it are
    then sorted, and each band's two order statistics read off (no sort of the grid).
    """
    cv = g.count_v
    size = cv * rho.shape[0]
    keep = size >= _MIN_BAND
    if not keep.any():
        return np.zeros(0)
    lo, hi, t = _ranks(size[keep], 0.1)
    width = int(cv[keep].max())
    steps = np.arange(width)
    slices = np.minimum(((np.cumsum(cv) - cv)[keep])[:, None] + steps, rho.shape[1] - 1)
    bands = rho.T[slices]                           # (bands, width, n), a copy
    bands[steps >= cv[keep][:, None]] = np.inf      # the narrower bands' padding
    flat = bands.reshape(len(slices), -1)
    k = int(hi.max())
    flat.partition(k, axis=1)
    low = np.sort(flat[:, :k + 1], axis=1)
    which = np.arange(len(slices))
    return _lerp(low[which, lo], low[which, hi], t)


def _neck(low: FloatArray) -> float:
    """Smallest ratio of a band's radius to the largest radii on both sides of it."""
    if len(low) < 3:
        return 1.0
    below = np.maximum.accumulate(low)
    above = np.maximum.accumulate(low[::-1])[::-1]
    ratio = low[1:-1] / np.maximum(np.minimum(below[:-2], above[2:]), 1e-12)
    return float(ratio.min())


def graph_measures(rtz: FloatArray, u: FloatArray, v: FloatArray, *, around: bool = True,
                   grid_shape: tuple[int, int] | None = None,
                   layout: GridLayout | None = None) -> dict[str, float]:
    """The three measures of the module docstring for points in the long-axis frame.

    Parameters
    ----------
    rtz : ndarray, shape (N, 3)
        (r mm, theta rad, z mm) in the long-axis frame.
    u, v : ndarray, shape (N,)
        Their surface parameters, u in [0, 1) around, v in [0, 1] apex -> base.
    around : bool
        Also measure the empty angles ("all around"); False leaves those two out.
    grid_shape : (int, int), optional
        The points are an n x m grid, angle-major (``N = n m``). Where every angle's u
        and every slice's v agree to 1e-12 and no cell edge falls between them, the
        cells are blocks of rows x columns and the sums separate (see
        :func:`_grid_layers_and_spread`; from :data:`_GRID_MIN_POINTS` points on, below
        which the per-point sums are cheaper): the measures agree with the per-point
        ones to rounding (a relative 1e-10 at worst, from the 1e-12 in u and v).
    layout : GridLayout, optional
        With ``grid_shape``: what the grid's rows and columns are known to share
        (:mod:`heartspline.fitting.layout`); a separable one spares the test of every
        point's u and v, and its ``z_range`` (the points' own lowest and highest height)
        the search for them.

    Returns
    -------
    dict
        ``layered_fraction``, ``layer_gap_mm`` (largest gap in a layered cell),
        ``spread_fraction``, ``worst_spread`` (largest relative scatter of a cell),
        ``open_fraction``, ``widest_gap_deg`` (over bands of at least 8 points; only
        with ``around``), ``neck_ratio`` (1 when there is no interior narrowing).
    """
    rho, theta, z = rtz[:, 0], rtz[:, 1], rtz[:, 2]
    nu, nv = _cells(len(rho))
    z_lo, z_hi = ((float(z.min()), float(z.max())) if layout is None or layout.z_range is None
                  else layout.z_range)
    extent = (z_hi - z_lo + float(rho.sum()) / len(rho)) / nv  # the mean, without np.mean
    grid = None
    if grid_shape is not None and len(rho) >= _GRID_MIN_POINTS:
        grid = _grid_cells(u.reshape(grid_shape), v.reshape(grid_shape), nu, nv, layout)
    if grid is None:
        if len(u) and (u.min() < 0.0 or u.max() >= 1.0):
            u = np.mod(u, 1.0)
        if len(v) and (v.min() < 0.0 or v.max() > 1.0):
            v = np.clip(v, 0.0, 1.0)
    iv = None
    if grid is not None:
        rho_g = np.ascontiguousarray(rho).reshape(grid_shape)
        (layered, layer_gap), (spread, worst) = _grid_layers_and_spread(grid, rho_g, extent)
        low = _grid_band_radii(grid, rho_g)
    else:
        iu = np.minimum((u * nu).astype(np.intp), nu - 1)
        iv = np.minimum((v * nv).astype(np.intp), nv - 1)
        layered, layer_gap = _layered_fraction(iu * nv + iv, rho, nu * nv, extent)
        spread, worst = _spread_fraction(iu * nv + iv, rho, u, v, nu * nv)
        low = _band_radii(iv, rho, nv)
    out = {"layered_fraction": layered, "layer_gap_mm": layer_gap,
           "spread_fraction": spread, "worst_spread": worst}
    if around:
        if iv is None:
            iv = np.minimum((v * nv).astype(np.intp), nv - 1)
        out["open_fraction"], out["widest_gap_deg"] = _open_fraction(iv, theta, nv)
    out["neck_ratio"] = _neck(low)
    return out


def check_single_valued(rtz: FloatArray, u: FloatArray, v: FloatArray, *,
                        around: bool = True, grid_shape: tuple[int, int] | None = None,
                        layout: GridLayout | None = None
                        ) -> dict[str, float]:
    """Raise :class:`FitError` unless the points are one layer all around the axis.

    Parameters
    ----------
    rtz, u, v
        As in :func:`graph_measures`.
    around : bool
        Also require every band to surround the axis (the "all around" criterion).
    grid_shape : (int, int), optional
        The points are an angle-major n x m grid (see :func:`graph_measures`).
    layout : GridLayout, optional
        Its known layout (see :func:`graph_measures`).

    Returns
    -------
    dict
        The measures, when the data pass.

    Raises
    ------
    FitError
        A criterion of the module docstring fails; the message gives the measured value.
    """
    m = graph_measures(rtz, u, v, around=around, grid_shape=grid_shape, layout=layout)
    hint = ("expected one surface, star-shaped about its long axis (every ray from the "
            "axis meets it once, all the way around); fit each structure separately, "
            "or pass frame= with the structure's own long axis")
    if m["layered_fraction"] > MAX_LAYERED:
        raise FitError(
            f"the points are not a single-valued surface about the long axis: "
            f"{100 * m['layered_fraction']:.0f} % of them lie where the same angle and "
            f"height also hold points up to {m['layer_gap_mm']:.1f} mm further out (two "
            f"layers: a fold, a torus, a C-shaped meridian; at most "
            f"{100 * MAX_LAYERED:.0f} % allowed); {hint}")
    if m["spread_fraction"] > MAX_SPREAD:
        raise FitError(
            f"the points are not a single-valued surface about the long axis: "
            f"{100 * m['spread_fraction']:.0f} % of them lie where points of the same angle "
            f"and height scatter in radius by up to {100 * m['worst_spread']:.0f} % of it "
            f"(two layers: a fold, a torus, a C-shaped meridian; at most "
            f"{100 * SPREAD:.0f} % over {100 * MAX_SPREAD:.0f} % of the points allowed); "
            f"{hint}")
    if around and m["open_fraction"] > MAX_OPEN:
        raise FitError(
            f"the points do not go around the long axis: {100 * m['open_fraction']:.0f} % "
            f"of them lie in bands with an empty sector of up to "
            f"{m['widest_gap_deg']:.0f} degrees (a C-shape, or bodies beside the axis; at "
            f"most {MAX_GAP_DEG:.0f} degrees allowed); {hint}")
    if m["neck_ratio"] < NECK:
        raise FitError(
            f"the surface returns to the long axis between apex and base: a band's radius "
            f"is {100 * m['neck_ratio']:.0f} % of the larger radii on both sides of it "
            f"(two bodies along the axis; at least {100 * NECK:.0f} % allowed); {hint}")
    return m
