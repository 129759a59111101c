r"""Surface parameters (u, v) for data points in a long-axis frame.

u is the angle about the axis, :math:`u = \theta / 2\pi` (eq. 5). v runs from the
apex pole (0) to the base (1) by the *meridian arc length* of the data's mean profile:
with the mean radius :math:`\bar r(z)` per slice or height bin, v is the cumulative length of
the polyline (apex, (z_1, r_1), (z_2, r_2), ...) divided by its total. Parameters
spaced like arc length keep the spline's knots where the surface is, also across the
flat bottom of the heart, where a parameter proportional to z would crowd all the data
of the apical cap into a sliver of v.

Each meridian ends at its own rim: with :math:`s(z)` that arc length (0 at the pole,
1 at the highest datum) and :math:`z_b(\theta)` the height of the highest datum near the
angle :math:`\theta` (a smooth periodic fit to the highest point of each angular sector),
:math:`v = s(z) / s(z_b(\theta))`, so the v = 1 ring follows an oblique or saddle-shaped
base rim instead of a plane of constant height, and no meridian is extrapolated above its
data. Where every sector's highest datum is at the same height (a stack of slices
perpendicular to the axis, whose top slice is the rim) or a base plane is given,
:math:`z_b` is that constant and v is :math:`s(z)` as before.

Scattered heights (not on slices) carry noise, and their extremes move outwards with the
number of points (the largest of N noise draws): the height bins and the base ring use
the band's ends where the height density falls to half its plateau instead, so the
knots, the pole and the base stay put as N grows; only noise lies beyond them.

The apex pole is extrapolated below the lowest slice by the paraboloid
:math:`r^2 \propto z - z_a` through the two lowest height bins (a rounded cap), never
further than two radii of the lowest slice; a data set that reaches the apex (a tiny
lowest ring) thus gets its pole just below its lowest points. A known apex height can
be given instead.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import FitError, InputError
from heartspline.fitting.layout import GridScan

__all__ = ["MeridianParametrization", "meridian_parametrization"]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class MeridianParametrization:
    r"""Map local (r, theta, z) to surface parameters (u, v).

    Parameters
    ----------
    z_knots : ndarray, shape (m,)
        Increasing heights (local mm), the first the apex pole, the last the base.
    v_knots : ndarray, shape (m,)
        Their v values, 0 .. 1; v is interpolated linearly in z between them.
    pole : bool
        v = 0 is an apex pole (closed models) rather than the lowest data ring.
    base_known : bool
        The last knot is a known base plane (beyond the data), not the highest datum.
    rim : ndarray, shape (2 K + 1,), optional
        Fourier coefficients ``(c0, a1, b1, ..., aK, bK)`` of the rim height
        :math:`z_b(\theta) = c_0 + \sum_k a_k \cos k\theta + b_k \sin k\theta`, local
        mm; ``None``: the rim is the plane ``z = z_base``.
    """

    z_knots: FloatArray
    v_knots: FloatArray
    pole: bool = True
    base_known: bool = False
    rim: FloatArray | None = None

    @property
    def z_apex(self) -> float:
        """Local height of the apex pole, mm."""
        return float(self.z_knots[0])

    @property
    def z_base(self) -> float:
        """Local height of the base ring, mm."""
        return float(self.z_knots[-1])

    def v_of_z(self, z: ArrayLike) -> FloatArray:
        r"""The parameter v in [0, 1] of local heights z (clipped outside apex..base).

        Linear between profile knots, except below the first one, where the apical cap
        is the paraboloid of the apex estimate and arc length grows like
        :math:`\sqrt{z - z_a}`.
        """
        zz = np.asarray(z, float)
        period = _repeat_period(zz)
        if period is not None:  # a grid's heights, slice after slice for every angle
            return np.tile(self._v_of_z(zz[:period]), len(zz) // period)
        return self._v_of_z(zz)

    def _v_of_z(self, zz: FloatArray) -> FloatArray:
        v = np.interp(zz, self.z_knots, self.v_knots)
        if not self.pole:
            return np.asarray(v)
        za, z1, v1 = self.z_knots[0], self.z_knots[1], self.v_knots[1]
        cap = zz < z1
        v[cap] = v1 * np.sqrt(np.clip((zz[cap] - za) / (z1 - za), 0.0, 1.0))
        return np.asarray(v)

    def z_rim(self, theta: ArrayLike) -> FloatArray:
        """Local height of the base rim at angles ``theta`` (rad), mm, shape of ``theta``."""
        t = np.asarray(theta, float)
        if self.rim is None:
            return np.full(t.shape, self.z_base)
        return _fourier(self.rim, t)

    def uv(self, rtz: FloatArray, heights: FloatArray | None = None,
           u: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
        """(u, v) for cylindrical local points, shape (N, 3) (r, theta, z).

        v is the meridian arc length of the point's height over that of its meridian's
        rim (see the module docstring), in [0, 1]. ``heights`` (m,): the points are an
        angle-major grid whose column j lies at height ``heights[j]`` (see
        :func:`heartspline.fitting.layout.slice_heights`); below a plane rim v is then
        found once per column. ``u`` (N,): the points' u, theta / 2 pi, where the caller
        has it already (:class:`~heartspline.fitting.layout.GridScan`).
        """
        if u is None:
            u = rtz[:, 1] / TWO_PI
        if heights is not None and self.rim is None:
            v = np.empty(len(rtz))  # every row the columns' v (one write, no np.tile)
            v.reshape(-1, len(heights))[:] = self._v_of_z(heights)
            return u, v
        v = self.v_of_z(rtz[:, 2])
        if self.rim is not None:
            top = self.v_of_z(self.z_rim(rtz[:, 1]))
            v = np.clip(v / np.maximum(top, 1e-12), 0.0, 1.0)
        return u, v


def _repeat_period(z: FloatArray) -> int | None:
    """The period m of heights that repeat exactly (``z[k] == z[k mod m]``), or None.

    An angle-major grid's heights run through its m slices once per angle, so each
    height's parameter is needed once, not n times. One comparison over half the
    heights finds the candidate (the first recurrence of ``z[0]``); it is then checked
    over all of them.
    """
    if z.ndim != 1 or len(z) < 64:
        return None
    hits = np.flatnonzero(z[1:len(z) // 2 + 1] == z[0])
    if not len(hits):
        return None
    m = int(hits[0]) + 1
    if len(z) % m or not np.array_equal(z.reshape(-1, m), np.broadcast_to(z[:m], (len(z) // m, m))):
        return None
    return m


def meridian_parametrization(rtz: FloatArray, n_bins: int | None = None,
                             z_apex: float | None = None, pole: bool = True,
                             z_base: float | None = None, *,
                             grid_shape: tuple[int, int] | None = None,
                             scan: GridScan | None = None) -> MeridianParametrization:
    """Build the arc-length parametrisation of v from cylindrical local points.

    Parameters
    ----------
    rtz : ndarray, shape (N, 3)
        (r mm, theta rad, z mm) in the long-axis frame, z increasing apex -> base.
    n_bins : int, optional
        Height bins for the mean profile (default: one per distinct slice height when
        the data are sliced, else 32).
    z_apex : float, optional
        Known apex height (local mm), e.g. from an apex landmark.
    pole : bool
        Start v at an apex pole (closed models); without one (the paper's open
        surface) v starts at the lowest data.
    z_base : float, optional
        Known height of the base plane (local mm); v = 1 there. Default: the highest
        datum.
    grid_shape : (int, int), optional
        The points are an n x m grid, angle-major (``N = n m``): where every slice
        (column) keeps one height to 1e-6 mm, its slices are found column by column
        instead of point by point (the same profile). Without it, heights that repeat
        exactly with some period m (a flattened grid's) are taken as such a grid.
    scan : GridScan, optional
        With ``grid_shape``: what the grid's rows and columns hold
        (:func:`heartspline.fitting.layout.scan_grid`): its height range, and where every
        column j lies at one height, those heights (so no column is checked).

    Returns
    -------
    MeridianParametrization
    """
    z = rtz[:, 2]
    r = rtz[:, 0]
    if len(z) < 4:
        raise FitError(f"a surface needs at least 4 points; got {len(z)}")
    z_lo, z_hi = (float(z.min()), float(z.max())) if scan is None else scan.z_range
    if z_hi - z_lo <= 1e-9 * max(1.0, abs(z_hi)):
        raise InputError("all points lie in one plane perpendicular to the axis (one slice); "
                         "a surface needs points on at least two slices")
    if grid_shape is None:  # heights that repeat exactly: a flattened grid's
        period = _repeat_period(z)
        grid_shape = None if period is None else (len(z) // period, period)
    zc, rc, r2c, top_edge = _profile(z, r, n_bins, grid_shape,
                                     None if scan is None else scan.heights)
    ok = np.isfinite(rc)
    zc, rc, r2c = zc[ok], rc[ok], r2c[ok]
    if not pole:
        z_apex = z_lo
        zc, rc = np.insert(zc, 0, z_lo), np.insert(rc, 0, rc[0])
    elif z_apex is None:
        z_apex = _apex_height(zc, r2c)
    if pole and z_apex >= zc[0]:
        z_apex = zc[0] - 1e-3 * (zc[-1] - zc[0])
    # The profile runs from the pole to the highest point (the base rim), so no datum
    # is clipped onto v = 1; scattered heights end at the rim found from their density
    # (see _density_ends), above which only noise lies.
    top = z_hi if z_base is None else max(float(z_base), z_hi)
    if top_edge is not None and z_base is None and pole:
        top = top_edge
    if top > zc[-1]:
        zc, rc = np.append(zc, top), np.append(rc, rc[-1])
    zs = np.concatenate([[z_apex], zc]) if pole else zc
    rs = np.concatenate([[0.0], rc]) if pole else rc
    keep = np.concatenate([[True], zs[1:] > zs[:-1]])
    zs, rs = zs[keep], rs[keep]
    seg = np.hypot(zs[1:] - zs[:-1], rs[1:] - rs[:-1])
    s = np.concatenate([[0.0], np.cumsum(seg)])
    rim = _rim_fit(rtz, zs[0], grid_shape, scan) if pole and z_base is None else None
    return MeridianParametrization(zs, s / s[-1], pole, z_base is not None, rim)


def _fourier(coef: FloatArray, theta: FloatArray) -> FloatArray:
    """Evaluate ``c0 + sum_k a_k cos k theta + b_k sin k theta`` at ``theta``."""
    k = np.arange(1, (len(coef) - 1) // 2 + 1)
    kt = np.multiply.outer(theta, k)
    return np.asarray(coef[0] + np.cos(kt) @ coef[1::2] + np.sin(kt) @ coef[2::2])


def _rim_fit(rtz: FloatArray, z_apex: float, grid_shape: tuple[int, int] | None = None,
             scan: GridScan | None = None) -> FloatArray | None:
    """Fourier coefficients of the rim height from the highest datum of each sector.

    The turn is cut into sectors (about 30 points each, 8 to 90 of them); the highest
    point of every occupied sector, at its own angle, is fitted by least squares with
    up to 6 harmonics (at most a quarter as many as occupied sectors). ``None`` (a rim
    perpendicular to the axis, at the highest datum) when all those highest points lie
    at one height (within 1e-6 of the data's height), or when the fitted rim varies by
    no more than 4 times the median gap between a sector's highest and second-highest
    datum: scatter from sampling a rim of one height, not its shape.

    On an angle-major n x m grid (``grid_shape``) whose every column has one height,
    the occupied sectors and those of the highest columns follow from a few angles
    per row (:func:`_flat_grid_rim`), without looking at the points one by one
    (``scan``: the grid's :class:`~heartspline.fitting.layout.GridScan`, its rows' angles
    and its columns' heights).
    """
    theta, z = rtz[:, 1], rtz[:, 2]
    n_sec = min(max(len(z) // 30, 8), 90)
    z_top = float(z.max()) if scan is None else scan.z_range[1]
    height = z_top - z_apex
    # Every sector's highest datum lies at most at z_top; when every occupied sector
    # holds one within 0.5e-6 x height of it, their spread is below the 1e-6 x height
    # of a flat rim (the test below), found without ranking any sector.
    z_high = z_top - 0.5e-6 * height
    if grid_shape is not None and _flat_grid_rim(theta.reshape(grid_shape),
                                                 z.reshape(grid_shape), n_sec, z_high, scan):
        return None
    sec = np.minimum((theta / TWO_PI * n_sec).astype(np.intp), n_sec - 1)
    high = z > z_high
    occupied = np.bincount(sec, minlength=n_sec) > 0
    if np.all(np.bincount(sec[high], minlength=n_sec) >= occupied):
        return None
    top, second_z, size = _two_highest(sec, z, n_sec)
    zt, tt = z[top], theta[top]
    if np.ptp(zt) <= 1e-6 * height:
        return None
    # How far below the rim a sector's highest datum may fall by sampling alone: the
    # gap to the sector's second-highest datum (median over sectors).
    same = size >= 2
    gap = float(np.median(zt[same] - second_z[same])) if same.any() else 0.0
    n_harm = int(min(6, len(top) // 4))
    k = np.arange(1, n_harm + 1)
    a = np.column_stack([np.ones_like(tt), *(f(kk * tt) for kk in k for f in (np.cos, np.sin))])
    coef = np.asarray(np.linalg.lstsq(a, zt, rcond=None)[0])
    grid = _fourier(coef, np.linspace(0.0, TWO_PI, 721))
    if np.ptp(grid) <= 4.0 * gap:
        return None  # the variation is sampling scatter of a rim at one height
    if grid.min() <= z_apex:
        return None  # a rim reaching below the pole is no rim: the plane z = z_base
    return coef


def _flat_grid_rim(theta: FloatArray, z: FloatArray, n_sec: int, z_high: float,
                   scan: GridScan | None = None) -> bool:
    """Whether a grid's highest columns hold a datum above ``z_high`` in every occupied sector.

    For an (n, m) grid whose every column has one height (checked unless ``scan`` gives
    the columns' heights, or says that they keep none). The sector index is monotone
    in the angle, so the sectors of a row are those from its smallest to its largest
    angle's: the occupied sectors follow from two angles per row, where no row spans
    more than two sectors (else False: the caller looks at every point). ``scan``
    holds the rows' smallest and largest u = theta / 2 pi already (the same sectors:
    dividing by 2 pi keeps the order).
    """
    heights = z[0] if scan is None else scan.heights
    if heights is None:
        return False  # some column keeps no one height (the scan says so)
    high = np.asarray(heights > z_high)
    if not high.any() or (scan is None and not np.array_equal(z.max(axis=0), z.min(axis=0))):
        return False
    if scan is None:
        low, top = theta.min(axis=1) / TWO_PI, theta.max(axis=1) / TWO_PI
        at_top = theta[:, high] / TWO_PI
    else:
        low, top, at_top = scan.u_low, scan.u_high, scan.u.reshape(theta.shape)[:, high]
    first = np.minimum((low * n_sec).astype(np.intp), n_sec - 1)
    last = np.minimum((top * n_sec).astype(np.intp), n_sec - 1)
    if (last - first > 1).any():
        return False
    covered = np.zeros(n_sec, dtype=bool)
    covered[np.minimum((at_top * n_sec).astype(np.intp), n_sec - 1)] = True
    return bool(covered[first].all() and covered[last].all())


def _two_highest(sec: IntArray, z: FloatArray, n_sec: int
                 ) -> tuple[IntArray, FloatArray, IntArray]:
    """Per occupied sector: the index of its highest point, the second-highest height.

    Ties go to the point with the larger index (as a stable sort by sector, then
    height, would order them). Linear in the number of points (no sort). Returns the
    top indices (S,), the second-highest heights (S,; the top height where it is
    tied, -inf for a single point) and the sector sizes (S,), for the S occupied
    sectors in increasing order.
    """
    size = np.bincount(sec, minlength=n_sec)
    best = np.full(n_sec, -np.inf)
    np.maximum.at(best, sec, z)
    at_top = z == best[sec]
    top = np.full(n_sec, -1)
    np.maximum.at(top, sec[at_top], np.flatnonzero(at_top))
    tied = np.bincount(sec[at_top], minlength=n_sec) >= 2
    below = np.full(n_sec, -np.inf)
    np.maximum.at(below, sec[~at_top], z[~at_top])
    second = np.where(tied, best, below)
    occ = size > 0
    return top[occ], second[occ], size[occ]


def _profile(z: FloatArray, r: FloatArray, n_bins: int | None,
             grid_shape: tuple[int, int] | None = None, heights: FloatArray | None = None
             ) -> tuple[FloatArray, FloatArray, FloatArray, float | None]:
    """Mean height, radius and squared radius per slice or per height bin.

    Slices are exact heights. Height bins span the range between the data's lower and
    upper edges as their density shows them (:func:`_density_ends`), not their extremes,
    so noise in the heights moves neither the bins nor the pole with the number of
    points; the upper edge is returned too (None for slices).
    """
    if n_bins is None and grid_shape is not None:
        by_column = _grid_profile(z.reshape(grid_shape), r.reshape(grid_shape), heights)
        if by_column is not None:
            return by_column
    zr = np.round(z, 6)
    step = max(1, len(z) // 20_000)
    levels = np.unique(zr[::step])
    sliced = len(levels) <= 256
    if sliced:
        which = np.clip(np.searchsorted(levels, zr), 0, len(levels) - 1)
        sliced = bool(np.all(levels[which] == zr))
    if sliced and n_bins is None:
        nb = len(levels)
    else:
        nb = n_bins or 32
        lo, hi = _density_ends(z)
        edges = np.linspace(lo, hi, nb + 1)
        which = _uniform_bins(z, edges)
    count = np.bincount(which, minlength=nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        zc = np.bincount(which, weights=z, minlength=nb) / count
        rc = np.bincount(which, weights=r, minlength=nb) / count
        r2c = np.bincount(which, weights=r * r, minlength=nb) / count
    return zc, rc, r2c, None if sliced and n_bins is None else float(edges[-1])


def _grid_profile(z: FloatArray, r: FloatArray, heights: FloatArray | None = None
                  ) -> tuple[FloatArray, FloatArray, FloatArray, None] | None:
    """:func:`_profile` of an (n, m) grid whose every column is one slice, else None.

    A column is one slice when all its heights round (to 1e-6 mm) to the same value
    (not checked where ``heights`` (m,), the columns' heights, are given); the
    slices are then the distinct rounded heights of the first row, and a slice's sums
    are its columns' sums (the same additions, in the same order, as the per-point
    ``bincount`` where no two columns share a height).
    """
    zr = np.round(z[0], 6)
    ordered = bool((zr[1:] > zr[:-1]).all())  # slices apex -> base: their own levels
    levels, which = (zr, None) if ordered else np.unique(zr, return_inverse=True)
    if len(levels) > 256:
        return None
    if heights is None and not np.array_equal(z.max(axis=0), z.min(axis=0)) and not (
            np.array_equal(np.round(z, 6), np.broadcast_to(zr, z.shape))):  # not one per column
        return None
    sums = [z.sum(axis=0), r.sum(axis=0), (r * r).sum(axis=0)]
    if which is None:  # distinct and in order: one column per slice
        count = np.full(len(levels), z.shape[0])
    else:
        count = np.bincount(which, minlength=len(levels)) * z.shape[0]
        if len(levels) < z.shape[1]:  # columns sharing a height
            sums = [np.bincount(which, weights=s, minlength=len(levels)) for s in sums]
        else:
            sums = [s[np.argsort(zr)] for s in sums]
    return sums[0] / count, sums[1] / count, sums[2] / count, None


_EDGE_BINS = 256
_PLATEAU = 0.15


def _density_ends(z: FloatArray) -> tuple[float, float]:
    """Lower and upper edge of scattered heights: where their density falls to half.

    A band of surface sampled with noise in height has, near each end, a density that
    falls from its plateau to zero over a few noise widths; the true end is where it
    is half the plateau (a step blurred by a symmetric kernel). The extremes instead
    move outwards with the number of points (as the largest of N noise draws). The
    heights (at most about 2^18 of them, evenly strided) are counted in 256 bins over
    their range; the plateau is the median count of the 15 % of the bins next to each
    end, and the edge is the outer side of the outermost bin holding at least half of
    it (the extreme itself for noise-free data, whose end bins are full).
    """
    lo, hi = float(z.min()), float(z.max())
    edges = np.linspace(lo, hi, _EDGE_BINS + 1)
    step = max(1, len(z) >> 18)  # a quarter million heights describe the density well
    count = np.bincount(_uniform_bins(z[::step], edges), minlength=_EDGE_BINS)
    k = max(1, int(_PLATEAU * _EDGE_BINS))
    top = np.flatnonzero(count >= 0.5 * np.median(count[-k:]))
    bottom = np.flatnonzero(count >= 0.5 * np.median(count[:k]))
    return float(edges[bottom[0]]), float(edges[top[-1] + 1])


def _uniform_bins(z: FloatArray, edges: FloatArray) -> IntArray:
    """``searchsorted(edges, z, "right") - 1`` clipped to the bins, for uniform edges.

    By division, then one correction step either way for points within rounding of an
    edge, so the result is that of the search exactly.
    """
    nb = len(edges) - 1
    scale = nb / (edges[-1] - edges[0])
    which = np.clip(((z - edges[0]) * scale).astype(np.intp), 0, nb - 1)
    which -= (z < edges[which]) & (which > 0)
    which += (z >= edges[which + 1]) & (which < nb - 1)
    return which


def _apex_height(zc: FloatArray, r2c: FloatArray) -> float:
    """Height of the apex pole from the two lowest bins' mean z and mean r^2.

    On a paraboloid cap :math:`r^2 = A (z - z_a)` is linear in z, so bin means of
    :math:`r^2` (not of r) lie exactly on that line, whatever the spread within a bin.
    """
    r1 = float(np.sqrt(r2c[0]))
    if len(zc) < 2:
        return float(zc[0] - r1)
    slope = (r2c[1] - r2c[0]) / (zc[1] - zc[0])
    depth = r2c[0] / slope if slope > 0 else 2.0 * r1
    return float(zc[0] - min(depth, 2.0 * r1))
