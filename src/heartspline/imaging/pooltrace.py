"""The blood pool of one short-axis slice traced by rays, phase by phase.

Step 5 of :func:`heartspline.imaging.localize.locate_lv`. Around a known centre and a
guessed radius:

1. the receiver coil's shading is flattened: the blood pool is one tissue, so a plane
   fitted to the log intensity of its bright pixels (all phases) is the coil's gradient;
2. two levels from the blood level (median of the inner half radius) and the compact-
   muscle level (30th percentile of a ring 3-7 mm outside): the edge level, 20 % of the
   way from muscle to blood, puts trabeculae inside as experts draw them; the halfway
   level marks the pool's sharp edge;
3. 64 rays from the centre end where they leave the edge level's component (holes
   filled), at most 4 mm past where they leave the halfway level's: partial volume and
   trabeculae at the wall are a few millimetres thick, an opening into the outflow tract
   or the atrium is not;
4. a circular median over the rays and a cap at 1.25 times their median cut what leaks
   remain; :func:`clip_to_neighbours` caps each slice at its neighbour's rays;
5. the convex hull of the ray ends is the pool (papillary muscles inside: the smooth-
   endocardium convention).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull, QhullError

from heartspline._typing import BoolArray, FloatArray

__all__ = ["RayPools", "clip_to_neighbours", "polygon_stats", "trace_slice"]

N_RAYS = 64
_ANGLES = np.linspace(0.0, 2.0 * np.pi, N_RAYS, endpoint=False)
_LEVEL = 0.2                # edge level: this far from the muscle to the blood level
_MARGIN_MM = 4.0            # an edge lies at most this far past the halfway level's exit
_LEAK_CAP = 1.25            # no ray longer than this times the median ray
_NEIGHBOUR = (1.3, 3.0)     # no ray longer than a * the neighbour slice's ray + b mm


def _levels(smooth: np.ndarray, rc: FloatArray, radius_px: float, px_mm: float
            ) -> tuple[float, float]:
    """Compact-muscle level (30th percentile of the ring 3-7 mm outside) and blood level.

    The blood level is the median over the inner half radius. The ring's lower values
    are taken because around a trabeculated pool its inner part is trabeculae (between
    blood and muscle); the compact myocardium is the darker part.
    """
    ang = np.linspace(0.0, 2.0 * np.pi, 32, endpoint=False)
    nt = smooth.shape[0]

    def sample(rad: FloatArray) -> FloatArray:
        py = rc[0] + rad[:, None] * np.sin(ang)[None, :]
        px = rc[1] + rad[:, None] * np.cos(ang)[None, :]
        shape = (nt, *py.shape)
        pt = np.broadcast_to(np.arange(nt, dtype=float)[:, None, None], shape)
        coords = [pt.ravel(), np.broadcast_to(py, shape).ravel(),
                  np.broadcast_to(px, shape).ravel()]
        return np.asarray(ndimage.map_coordinates(smooth, coords, order=1, mode="nearest"))

    blood = float(np.median(sample(np.linspace(0.0, 0.5, 4) * radius_px)))
    muscle = float(np.percentile(sample(radius_px + np.linspace(3.0, 7.0, 4) / px_mm), 30))
    return muscle, blood


def _flatten_shading(sub: np.ndarray, rc: FloatArray, radius_px: float, level: float
                     ) -> np.ndarray:
    """Divide out the linear (coil) shading that the blood inside ``radius_px`` shows.

    The blood pool is one tissue, so a gradient of its brightness across the slice is the
    receiver coil's; a plane fitted to the log intensity of the bright pixels within the
    radius over all phases, divided out of the window, leaves the pool level and the
    threshold the same all round.
    """
    yy, xx = np.mgrid[0:sub.shape[1], 0:sub.shape[2]]
    dy, dx = yy - rc[0], xx - rc[1]
    inner = dy ** 2 + dx ** 2 <= (0.8 * radius_px) ** 2
    vals = sub[:, inner]
    ok = vals > max(level, 1e-6)  # positive: the log is taken
    if ok.sum() < 30:
        return sub
    design = np.column_stack([np.ones(ok.sum()),
                              np.broadcast_to(dy[inner], vals.shape)[ok],
                              np.broadcast_to(dx[inner], vals.shape)[ok]])
    coef = np.linalg.lstsq(design, np.log(vals[ok]), rcond=None)[0]
    return np.asarray(sub / np.exp(coef[1] * dy + coef[2] * dx)[None].astype(np.float32))


def _exits(bright: np.ndarray, rc: FloatArray, steps: FloatArray) -> FloatArray | None:
    """Where each of the :data:`N_RAYS` rays from ``rc`` leaves the bright component there."""
    lab, _ = ndimage.label(bright)
    near = lab[max(int(rc[0]) - 1, 0):int(rc[0]) + 3, max(int(rc[1]) - 1, 0):int(rc[1]) + 3]
    near = near[near > 0]
    if near.size == 0:
        return None
    comp = ndimage.binary_fill_holes(lab == np.bincount(near).argmax())
    py = rc[0] + steps[None, :] * np.sin(_ANGLES)[:, None]
    px = rc[1] + steps[None, :] * np.cos(_ANGLES)[:, None]
    inside = ndimage.map_coordinates(comp, [py, px], order=0, cval=0) > 0
    out = np.argmin(inside, axis=1)
    out[inside.all(axis=1)] = steps.size - 1
    return np.asarray(steps[out])


def _trace(low: np.ndarray, high: np.ndarray, rc: FloatArray, reach_px: float,
           margin_px: float) -> FloatArray | None:
    """Ray radii (pixels) of the blood pool at ``rc``, leaks cut.

    ``low`` is bright above the edge level (near the muscle), ``high`` above the halfway
    level. A ray's edge is where it leaves ``low``, but at most ``margin_px`` beyond
    where it leaves ``high``: trabeculae and partial volume at the wall lie between the
    two levels for a few millimetres, an opening into the outflow tract or the atrium
    for much longer.
    """
    steps = np.arange(0.0, reach_px, 0.5)
    r_low = _exits(low, rc, steps)
    if r_low is None:
        return None
    r_high = _exits(high, rc, steps)
    if r_high is not None:
        r_low = np.minimum(r_low, r_high + margin_px)
    radius = ndimage.median_filter(r_low, size=7, mode="wrap")
    radius = np.minimum(radius, _LEAK_CAP * float(np.median(radius)))
    return radius if np.median(radius) > 0 else None


def _outline(origin: FloatArray, radius: FloatArray) -> tuple[FloatArray, FloatArray] | None:
    """Convex hull (rows, cols) of the ray ends around ``origin``: trabeculae inside."""
    if not np.all(np.isfinite(radius)):
        return None
    pts = np.column_stack([origin[0] + radius * np.sin(_ANGLES),
                           origin[1] + radius * np.cos(_ANGLES)])
    try:
        hull = pts[ConvexHull(pts).vertices]
    except QhullError:
        return None
    return hull[:, 0], hull[:, 1]


def polygon_stats(rows: FloatArray, cols: FloatArray, dy: float, dx: float
                   ) -> tuple[float, float, float]:
    """Centroid (row, col) in pixels and area in mm^2 of a closed polygon."""
    r2, c2 = np.roll(rows, -1), np.roll(cols, -1)
    cross = cols * r2 - c2 * rows
    a = 0.5 * cross.sum()
    if abs(a) < 1e-9:
        return float(rows.mean()), float(cols.mean()), 0.0
    cr = ((rows + r2) * cross).sum() / (6.0 * a)
    cc = ((cols + c2) * cross).sum() / (6.0 * a)
    return float(cr), float(cc), abs(a) * dy * dx


@dataclass(frozen=True)
class RayPools:
    """The traced blood pool of one slice over the phases.

    Attributes
    ----------
    origin : ndarray, shape (2,)
        (row, col) of the rays' common origin, pixels of the full grid.
    radius : ndarray, shape (t, N_RAYS)
        Length of each ray in pixels, at angles ``2 pi k / N_RAYS`` from the column axis
        towards the row axis; a row of NaN where no pool was found.
    level : float
        The edge level (shading-flattened, normalised intensity).
    """

    origin: FloatArray
    radius: FloatArray
    level: float

    @property
    def found(self) -> BoolArray:
        """Phases where a pool was traced, shape (t,)."""
        return np.asarray(np.all(np.isfinite(self.radius), axis=1))

    def shapes(self, spacing: tuple[float, float]
               ) -> list[tuple[FloatArray, FloatArray, float, float, float] | None]:
        """Per phase (hull rows, hull cols, centroid row, centroid col, area mm^2) or None."""
        out: list[tuple[FloatArray, FloatArray, float, float, float] | None] = []
        for r in self.radius:
            poly = _outline(self.origin, r)
            stats = None if poly is None else polygon_stats(poly[0], poly[1], *spacing)
            out.append(None if poly is None or stats is None or stats[2] <= 0
                       else (poly[0], poly[1], *stats))
        return out

    def areas(self, spacing: tuple[float, float]) -> FloatArray:
        """Area of each phase's pool (its hull), mm^2, shape (t,); NaN where none."""
        return np.array([np.nan if s is None else s[4] for s in self.shapes(spacing)])

    def median_pool(self, spacing: tuple[float, float]) -> tuple[FloatArray, float] | None:
        """Median centroid (row, col) and equivalent radius (mm) over the phases, or None."""
        got = [s for s in self.shapes(spacing) if s is not None]
        if not got:
            return None
        centre = np.median([[s[2], s[3]] for s in got], axis=0)
        return np.asarray(centre), float(np.sqrt(np.median([s[4] for s in got]) / np.pi))


def trace_slice(smooth: np.ndarray, centre: FloatArray, radius_mm: float,
                origin: tuple[int, int], spacing: tuple[float, float]) -> RayPools:
    """Ray radii of the blood pool of one slice in every phase.

    Parameters
    ----------
    smooth : ndarray, shape (t, h, w)
        The slice's smoothed image over a region of the full grid.
    centre : ndarray, shape (2,)
        (row, col) of the pool's centre, pixels of the full grid: the rays' origin.
    radius_mm : float
        A guess of the pool's radius (sets the window, the levels' samples, the reach).
    origin : tuple of 2 int
        (row, col) of ``smooth[:, 0, 0]`` on the full grid.
    spacing : tuple of 2 float
        Pixel size (row, column), mm.

    Returns
    -------
    RayPools
    """
    dy, dx = spacing
    px = float(np.sqrt(dy * dx))
    nt = smooth.shape[0]
    rad = radius_mm / px
    reach = 2.0 * rad + 10.0 / px
    at = np.asarray(origin, dtype=float)
    lo = np.maximum(np.floor(centre - at - reach), 0).astype(int)
    size = int(2 * reach) + 2
    sub = smooth[:, lo[0]:lo[0] + size, lo[1]:lo[1] + size]
    local = centre - at - lo
    muscle, blood = _levels(sub, local, rad, px)
    sub = _flatten_shading(sub, local, rad, muscle + _LEVEL * (blood - muscle))
    muscle, blood = _levels(sub, local, rad, px)
    level = muscle + _LEVEL * (blood - muscle)
    low, high = sub > level, sub > 0.5 * (muscle + blood)
    radius = np.full((nt, N_RAYS), np.nan)
    for t in range(nt):
        r = _trace(ndimage.binary_opening(low[t]), ndimage.binary_opening(high[t]), local,
                   min(reach, _LEAK_CAP * 2 * rad), _MARGIN_MM / px)
        if r is not None:
            radius[t] = r
    return RayPools(np.asarray(centre, dtype=float), radius, level)


def clip_to_neighbours(pools: dict[int, RayPools], order: list[int], px_mm: float
                        ) -> dict[int, RayPools]:
    """Cap each slice's rays at 1.3 times its neighbour's (towards the start) + 3 mm.

    The LV changes slowly from slice to slice; a pool that opens into the outflow tract or
    the atrium at the base grows far beyond the slice next to it in those directions only.
    ``order`` starts at the most reliable slice (the anchor) and moves outwards; ``pools``
    maps slice index to its rays, ``px_mm`` is the pixel size.
    """
    out = {order[0]: pools[order[0]]}
    for z in order[1:]:
        ref = z + 1 if z + 1 in out and abs(z + 1 - order[0]) < abs(z - order[0]) else z - 1
        if ref not in out:
            out[z] = pools[z]
            continue
        cap = _NEIGHBOUR[0] * out[ref].radius + _NEIGHBOUR[1] / px_mm
        radius = np.where(np.isfinite(cap), np.fmin(pools[z].radius, cap), pools[z].radius)
        out[z] = RayPools(pools[z].origin, radius, pools[z].level)
    return out
