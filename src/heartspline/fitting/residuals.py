"""Point-to-surface distances by closest-point projection, and their summary.

Each point starts from the nearest of a dense sample of the surface (a k-d tree) and
is projected by damped Gauss-Newton (Levenberg-Marquardt) on (u, v): minimise
:math:`|S(u, v) - p|^2` with the model's exact first derivatives. u wraps around a
closed model; v is kept in [0, 1].
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.models.base import SurfaceModel

__all__ = ["GAIN_TOL_MM", "closest_points", "distance", "residual_summary"]


def _as_points(points: ArrayLike) -> FloatArray:
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points must be an (N, 3) array in mm; got shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError("points contain NaN or inf; remove them first")
    return p


GAIN_TOL_MM = 1e-10
"""The closest-point search stops after two steps in a row in which no distance fell by
more than this (the demo fit's distances settle within 4e-14 mm in 4 of the 12 steps)."""


def closest_points(model: SurfaceModel, points: ArrayLike, *, iterations: int = 12,
                   sample: tuple[int, int] = (160, 80), chunk: int = 200_000
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Closest surface points of each data point.

    Parameters
    ----------
    model : SurfaceModel
    points : array_like, shape (N, 3)
        World mm.
    iterations : int
        Most Levenberg-Marquardt steps (each a full vectorised pass); fewer where two
        steps in a row shorten no distance by more than :data:`GAIN_TOL_MM`.
    sample : (int, int)
        Size of the (u, v) sample that seeds the search.
    chunk : int
        Points processed at a time (bounds memory).

    Returns
    -------
    u, v : ndarray, shape (N,)
        Parameters of the foot points.
    distance : ndarray, shape (N,)
        Unsigned distances, mm.
    """
    p = _as_points(points)
    closed = bool(getattr(model, "closed", True))
    su = np.arange(sample[0]) / sample[0] if closed else np.linspace(0, 1, sample[0])
    sv = np.linspace(0.0, 1.0, sample[1])
    grid = model.evaluate_grid(su, sv).reshape(-1, 3)
    tree = cKDTree(grid)
    uu = np.empty(len(p))
    vv = np.empty(len(p))
    dist = np.empty(len(p))
    for start in range(0, len(p), chunk):
        sl = slice(start, start + chunk)
        _, nearest = tree.query(p[sl])
        u = su[nearest // sample[1]].astype(float)
        v = sv[nearest % sample[1]].astype(float)
        u, v, d = _project(model, p[sl], u, v, iterations, closed)
        uu[sl], vv[sl], dist[sl] = u, v, d
    return uu, vv, dist


def _project(model: SurfaceModel, p: FloatArray, u: FloatArray, v: FloatArray,
             iterations: int, closed: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
    damp = np.full(len(p), 1e-6)
    s = model.evaluate(u, v)
    err = np.sum((s - p) ** 2, axis=1)
    still = 0  # steps in a row in which no distance fell by more than GAIN_TOL_MM
    for _ in range(iterations):
        s, su, sv = model.derivatives(u, v)
        r = s - p
        a11 = np.einsum("ij,ij->i", su, su)
        a12 = np.einsum("ij,ij->i", su, sv)
        a22 = np.einsum("ij,ij->i", sv, sv)
        g1 = np.einsum("ij,ij->i", su, r)
        g2 = np.einsum("ij,ij->i", sv, r)
        scale = damp * (a11 + a22 + 1e-12)
        b11, b22 = a11 + scale, a22 + scale
        det = b11 * b22 - a12 * a12
        det = np.where(np.abs(det) < 1e-300, 1e-300, det)
        du = -(b22 * g1 - a12 * g2) / det
        dv = -(b11 * g2 - a12 * g1) / det
        un = np.mod(u + du, 1.0) if closed else np.clip(u + du, 0.0, 1.0)
        vn = np.clip(v + dv, 0.0, 1.0)
        new_err = np.sum((model.evaluate(un, vn) - p) ** 2, axis=1)
        better = new_err <= err
        gain = float((np.sqrt(err) - np.sqrt(np.minimum(new_err, err))).max(initial=0.0))
        u = np.where(better, un, u)
        v = np.where(better, vn, v)
        err = np.where(better, new_err, err)
        damp = np.where(better, damp * 0.3, damp * 10.0)
        still = still + 1 if gain <= GAIN_TOL_MM else 0
        if still == 2:
            break  # two steps in a row gained nothing anywhere: converged
    return u, v, np.sqrt(err)


def distance(model: SurfaceModel, points: ArrayLike, **kwargs: Any) -> FloatArray:
    """Unsigned point-to-surface distance, mm, shape (N,) (see :func:`closest_points`)."""
    return closest_points(model, points, **kwargs)[2]


def residual_summary(d: ArrayLike) -> dict[str, float]:
    """RMS, mean, max and 95th percentile of distances (mm), and their count."""
    a = np.asarray(d, dtype=float)
    if a.size == 0:
        raise InputError("no residuals to summarise")
    return {"rms_mm": float(np.sqrt(np.mean(a * a))), "mean_mm": float(a.mean()),
            "max_mm": float(a.max()), "p95_mm": float(np.percentile(a, 95)),
            "n_points": int(a.size)}
