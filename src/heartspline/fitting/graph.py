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

import numpy as np

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import FitError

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
    nu = int(np.clip(np.sqrt(1.5 * n / _PER_CELL), 4, 24))
    return nu, int(np.clip(nu / 1.5, 3, 16))


def _layered_fraction(cell: IntArray, rho: FloatArray, n_cells: int, extent: float
                      ) -> tuple[float, float]:
    """Fraction of points in layered cells, and the largest layer gap found (mm)."""
    order = np.lexsort((rho, cell))
    c, r = cell[order], rho[order]
    size = np.bincount(c, minlength=n_cells)
    start = np.concatenate([[0], np.cumsum(size)[:-1]])
    pos = np.arange(len(c)) - start[c]
    mean_r = np.bincount(c, weights=r, minlength=n_cells) / np.maximum(size, 1)
    gap = np.diff(r)
    ok = (c[:-1] == c[1:]) & (pos[:-1] >= _SIDE - 1) & (pos[:-1] <= size[c[:-1]] - _SIDE - 1)
    best = np.zeros(n_cells)
    np.maximum.at(best, c[:-1][ok], gap[ok])
    layered = best > np.maximum(2.0 * extent, 0.2 * mean_r)
    return float(size[layered].sum() / len(c)), float(best[layered].max(initial=0.0))


def _spread_fraction(cell: IntArray, rho: FloatArray, u: FloatArray, v: FloatArray,
                     n_cells: int) -> tuple[float, float]:
    """Fraction of points in cells of two layers by their radial scatter, and the worst.

    A cell counts when its radii scatter about their least-squares plane in (u, v) by
    more than :data:`SPREAD` of their mean radius. One plane per cell, from per-cell
    sums (bincount), so the cost is linear in the number of points.
    """
    size = np.bincount(cell, minlength=n_cells).astype(float)
    n = np.maximum(size, 1.0)
    cols = [u - (np.bincount(cell, weights=u, minlength=n_cells) / n)[cell],
            v - (np.bincount(cell, weights=v, minlength=n_cells) / n)[cell]]
    mean_r = np.bincount(cell, weights=rho, minlength=n_cells) / n
    r = rho - mean_r[cell]
    gram = np.empty((n_cells, 2, 2))
    rhs = np.empty((n_cells, 2))
    for i in range(2):
        rhs[:, i] = np.bincount(cell, weights=cols[i] * r, minlength=n_cells)
        for j in range(2):
            gram[:, i, j] = np.bincount(cell, weights=cols[i] * cols[j], minlength=n_cells)
    gram += 1e-12 * np.eye(2)
    coef = np.linalg.solve(gram, rhs[..., None])[..., 0]
    rss = np.bincount(cell, weights=r * r, minlength=n_cells) - np.einsum("ci,ci->c", coef, rhs)
    rel = np.sqrt(np.maximum(rss, 0.0) / n) / np.maximum(mean_r, 1e-12)
    spread = (size >= 2 * _SIDE) & (rel > SPREAD)
    return float(size[spread].sum() / len(rho)), float(rel[size >= 2 * _SIDE].max(initial=0.0))


def _open_fraction(band: IntArray, theta: FloatArray, n_bands: int) -> tuple[float, float]:
    """Fraction of points in bands with a large empty angle, and the largest (degrees)."""
    order = np.lexsort((theta, band))
    b, t = band[order], theta[order]
    size = np.bincount(b, minlength=n_bands)
    first = np.concatenate([[0], np.cumsum(size)[:-1]])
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


def _band_radii(band: IntArray, rho: FloatArray, n_bands: int) -> FloatArray:
    """The 10th percentile of the radius in each band of at least 8 points, apex first."""
    low = np.full(n_bands, np.nan)
    for j in range(n_bands):
        sel = band == j
        if sel.sum() >= _MIN_BAND:
            low[j] = np.quantile(rho[sel], 0.1)
    return np.asarray(low[np.isfinite(low)])


def _neck(low: FloatArray) -> float:
    """Smallest ratio of a band's radius to the largest radii on both sides of it."""
    if len(low) < 3:
        return 1.0
    below = np.maximum.accumulate(low)
    above = np.maximum.accumulate(low[::-1])[::-1]
    ratio = low[1:-1] / np.maximum(np.minimum(below[:-2], above[2:]), 1e-12)
    return float(ratio.min())


def graph_measures(rtz: FloatArray, u: FloatArray, v: FloatArray) -> dict[str, float]:
    """The three measures of the module docstring for points in the long-axis frame.

    Parameters
    ----------
    rtz : ndarray, shape (N, 3)
        (r mm, theta rad, z mm) in the long-axis frame.
    u, v : ndarray, shape (N,)
        Their surface parameters, u in [0, 1) around, v in [0, 1] apex -> base.

    Returns
    -------
    dict
        ``layered_fraction``, ``layer_gap_mm`` (largest gap in a layered cell),
        ``spread_fraction``, ``worst_spread`` (largest relative scatter of a cell),
        ``open_fraction``, ``widest_gap_deg`` (over bands of at least 8 points),
        ``neck_ratio`` (1 when there is no interior narrowing).
    """
    rho, theta, z = rtz[:, 0], rtz[:, 1], rtz[:, 2]
    nu, nv = _cells(len(rho))
    iu = np.minimum((np.mod(u, 1.0) * nu).astype(np.intp), nu - 1)
    iv = np.minimum((np.clip(v, 0.0, 1.0) * nv).astype(np.intp), nv - 1)
    extent = (float(np.ptp(z)) + float(rho.mean())) / nv
    layered, layer_gap = _layered_fraction(iu * nv + iv, rho, nu * nv, extent)
    spread, worst = _spread_fraction(iu * nv + iv, rho, np.mod(u, 1.0), np.clip(v, 0.0, 1.0),
                                     nu * nv)
    open_, widest = _open_fraction(iv, theta, nv)
    return {"layered_fraction": layered, "layer_gap_mm": layer_gap,
            "spread_fraction": spread, "worst_spread": worst,
            "open_fraction": open_, "widest_gap_deg": widest,
            "neck_ratio": _neck(_band_radii(iv, rho, nv))}


def check_single_valued(rtz: FloatArray, u: FloatArray, v: FloatArray, *,
                        around: bool = True) -> dict[str, float]:
    """Raise :class:`FitError` unless the points are one layer all around the axis.

    Parameters
    ----------
    rtz, u, v
        As in :func:`graph_measures`.
    around : bool
        Also require every band to surround the axis (the "all around" criterion).

    Returns
    -------
    dict
        The measures, when the data pass.

    Raises
    ------
    FitError
        A criterion of the module docstring fails; the message gives the measured value.
    """
    m = graph_measures(rtz, u, v)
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
