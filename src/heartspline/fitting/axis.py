r"""The long axis of an LV-like cup found from its points alone.

A left-ventricular surface (cavity or epicardium) is a cup: closed at the apex, open at
the base. Its long axis is found in three steps.

1. **Which principal direction.** Each of the three eigenvectors :math:`e_k` of the
   points' covariance is a candidate. Along the cup's own axis one end is closed (the
   apex: the points there lie near the axis) and the other open (the rim: the points
   there lie far from it); along a transverse direction both ends are alike. The score
   of a candidate is that asymmetry, :math:`|\tilde\rho_{hi} - \tilde\rho_{lo}| /
   \tilde\rho`, with :math:`\tilde\rho_{lo}, \tilde\rho_{hi}` the median distances from the
   candidate line of the lowest and highest 5 % of points along it and :math:`\tilde\rho`
   that of all points. The highest score wins; the axis points from the end with the
   smaller distances (the apex) to the other. The variance alone would not do: a cup cut
   above its equator is wider than it is long, and its axis is the direction of *least*
   variance.
2. **Through the middle of the cavity.** The points are cut into slabs across the axis
   (the data's own slices where their heights come in clusters, else 16 equal slabs);
   each slab whose points occupy every one of 12 sectors around the axis (a whole ring,
   not the part of the oblique rim band or a one-sided patch) gets its centre by an
   algebraic circle fit, each sector weighted equally; a line is fitted through the
   centres and becomes the axis. This is repeated (at most 8 times) until the axis
   moves by less than 1e-4 rad.
   The line, not the principal axis through the centroid, passes through the apex:
   an oblique base cut removes more of one side, which tilts and shifts the principal
   axis.
3. **World axes kept.** An axis within 2 degrees of a world axis (x, y or z) is snapped
   to it, so data acquired along z are fitted in the paper's set-up exactly.

The frame's origin is the axis point level with the lowest datum. Points in one plane
get the plane's normal (and the parametrisation then refuses a single slice). The rule assumes
one cup; whether the points really are a single-valued graph about the axis found is
checked after parametrisation (:mod:`heartspline.fitting.graph`).
"""

from __future__ import annotations

import numpy as np

from heartspline._typing import FloatArray, IntArray
from heartspline.geometry.frames import AxisFrame

__all__ = ["SNAP_DEG", "find_axis"]

SNAP_DEG = 2.0
"""An axis found within this many degrees of a world axis is snapped to it."""

_SAMPLE = 20_000
_END = 0.05
_SLABS = 16
_SECTORS = 12


def _sample(points: FloatArray) -> FloatArray:
    """Every k-th point, at most ``_SAMPLE`` of them (deterministic)."""
    step = max(1, len(points) // _SAMPLE)
    return points[::step]


def _end_asymmetry(p: FloatArray, c: FloatArray, e: FloatArray) -> tuple[float, float]:
    """Signed asymmetry (rim minus apex end, over the median distance) along ``e``."""
    q = p - c
    t = q @ e
    rho = np.linalg.norm(q - np.outer(t, e), axis=1)
    lo = t <= np.quantile(t, _END)
    hi = t >= np.quantile(t, 1.0 - _END)
    scale = max(float(np.median(rho)), 1e-12)
    signed = (float(np.median(rho[hi])) - float(np.median(rho[lo]))) / scale
    return abs(signed), signed


def _circle_centre(xy: FloatArray, sector: FloatArray) -> FloatArray | None:
    """Algebraic (Kasa) circle fit with every occupied sector weighted equally."""
    count = np.bincount(sector, minlength=_SECTORS)
    if np.any(count == 0) or len(xy) < 3 * _SECTORS // 2:
        return None
    w = np.sqrt(1.0 / count[sector])
    a = np.column_stack([xy, np.ones(len(xy))]) * w[:, None]
    b = -(xy * xy).sum(axis=1) * w
    sol = np.linalg.lstsq(a, b, rcond=None)[0]
    return np.asarray(-0.5 * sol[:2])


def _slabs(t: FloatArray) -> tuple[IntArray, int]:
    """Slab index of each height, and the number of slabs.

    The data's own slices where the heights come in thin clusters (gaps of more than
    3 times the median step and 1 % of the range, each cluster thinner than a quarter
    of the narrowest gap), else 16 equal slabs.
    """
    order = np.argsort(t)
    step = np.diff(t[order])
    span = float(t[order[-1]] - t[order[0]])
    cut = step > max(3.0 * float(np.median(step)), 0.01 * span)
    n = int(cut.sum()) + 1
    if 3 <= n <= 64:
        ids = np.concatenate([[0], np.cumsum(cut)])
        ts = t[order]
        spread = np.maximum.reduceat(ts, np.flatnonzero(np.r_[True, cut])) - \
            np.minimum.reduceat(ts, np.flatnonzero(np.r_[True, cut]))
        if spread.max() < 0.25 * float(step[cut].min()):  # thin slices, wide gaps
            slab = np.empty(len(t), dtype=np.intp)
            slab[order] = ids
            return slab, n
    edges = np.linspace(t.min(), t.max(), _SLABS + 1)
    return np.clip(np.searchsorted(edges, t, side="right") - 1, 0, _SLABS - 1), _SLABS


def _rings(p: FloatArray, origin: FloatArray, axis: FloatArray
           ) -> tuple[FloatArray, FloatArray, AxisFrame]:
    """Centres (k, 2) and heights (k,) of the slabs that are whole rings across ``axis``."""
    frame = AxisFrame(origin=origin, axis=axis)
    local = frame.to_local(p)
    t = local[:, 2]
    slab, n_slabs = _slabs(t)
    centres, heights = [], []
    for j in range(n_slabs):
        sel = slab == j
        xy = local[sel, :2]
        if len(xy) == 0:
            continue
        # sectors about the slab's own mean: a whole ring occupies all of them
        ang = np.arctan2(*(xy - xy.mean(axis=0))[:, ::-1].T) + np.pi
        sector = np.minimum((ang / (2 * np.pi) * _SECTORS).astype(np.intp), _SECTORS - 1)
        cen = _circle_centre(xy, sector)
        if cen is not None:
            centres.append(cen)
            heights.append(float(t[sel].mean()))
    return np.asarray(centres).reshape(-1, 2), np.asarray(heights), frame


def _centre_line(p: FloatArray, origin: FloatArray, axis: FloatArray
                 ) -> tuple[FloatArray, FloatArray] | None:
    """The line through the ring centres of the slabs across ``axis``: (point, direction)."""
    cxy, h, frame = _rings(p, origin, axis)
    if len(h) < 3:
        return None
    a = np.column_stack([np.ones_like(h), h])
    (x0, sx), (y0, sy) = np.linalg.lstsq(a, cxy, rcond=None)[0].T
    rot = frame.rotation
    point = frame.origin + x0 * rot[0] + y0 * rot[1]
    direction = rot[2] + sx * rot[0] + sy * rot[1]
    return point, direction / np.linalg.norm(direction)


def _snap(axis: FloatArray) -> FloatArray:
    """The nearest signed world axis if within :data:`SNAP_DEG`, else ``axis``."""
    k = int(np.argmax(np.abs(axis)))
    if np.degrees(np.arccos(min(1.0, abs(float(axis[k]))))) < SNAP_DEG:
        snapped = np.zeros(3)
        snapped[k] = np.sign(axis[k])
        return snapped
    return axis


def find_axis(points: FloatArray) -> AxisFrame:
    """The long axis of a cup-shaped point set, apex -> base (see the module docstring).

    Parameters
    ----------
    points : ndarray, shape (N, 3)
        Surface points, world mm, not collinear.

    Returns
    -------
    AxisFrame
        Axis from the apex (closed end) towards the base (open end), through the ring
        centres; origin on the axis level with the lowest datum.
    """
    p = _sample(np.asarray(points, dtype=float))
    c = p.mean(axis=0)
    vals, vecs = np.linalg.eigh(np.cov(p.T))
    if vals[0] <= 1e-12 * vals[2]:
        # one plane (a single slice): its normal, so the parametrisation says so
        return AxisFrame(origin=c, axis=vecs[:, 0])
    ends = [_end_asymmetry(p, c, vecs[:, k])[0] for k in range(3)]
    axis = vecs[:, int(np.argmax(ends))]
    origin = c
    for _ in range(8):
        line = _centre_line(p, origin, axis)
        if line is None:
            break
        new_origin, new_axis = line
        if new_axis @ axis < 0:
            new_axis = -new_axis
        moved = float(np.arccos(np.clip(new_axis @ axis, -1.0, 1.0)))
        origin, axis = new_origin, new_axis
        if moved < 1e-4:
            break
    if _end_asymmetry(p, origin, axis)[1] < 0:
        axis = -axis
    axis = _snap(axis)
    t_low = float(((np.asarray(points, dtype=float) - origin) @ axis).min())
    return AxisFrame(origin=origin + t_low * axis, axis=axis)
