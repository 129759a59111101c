"""Adaptive refinement: insert knots where residuals are largest until a target RMS."""

from __future__ import annotations

import dataclasses

import numpy as np

from heartspline._typing import FloatArray
from heartspline.fitting.prepare import Prepared, fit_prepared
from heartspline.fitting.residuals import distance
from heartspline.models import ModelBase
from heartspline.spline._refine import periodic_breaks
from heartspline.spline.knots import periodic_from_breaks

__all__ = ["refine"]

_SAMPLE = 50_000


def _span_energy(x: FloatArray, breaks: FloatArray, d2: FloatArray) -> FloatArray:
    span = np.clip(np.searchsorted(breaks, x, side="right") - 1, 0, len(breaks) - 2)
    return np.asarray(np.bincount(span, weights=d2, minlength=len(breaks) - 1), dtype=float)


def refine(prep: Prepared, points: FloatArray, model: ModelBase, target_rms_mm: float,
           max_ctrl: int, smoothing: float, seed: int = 0) -> ModelBase:
    """Refit with more knots where the fit is worst, until ``rms <= target_rms_mm``.

    Each step measures true point-to-surface distances (on a seeded sample of at most
    50 000 points), sums the squared distances per knot span in u and in v, splits the
    span whose share most exceeds the average (u or v) at its midpoint, and refits.
    It stops when the target is met or the next split would exceed ``max_ctrl``.

    Parameters
    ----------
    prep : heartspline.fitting.prepare.Prepared
        The prepared data the model was fitted to.
    points : ndarray, shape (N, 3)
        The same points, world mm.
    model : ModelBase
        The initial fit.
    target_rms_mm : float
        Target RMS distance, mm.
    max_ctrl : int
        Budget of control points (nu x nv).
    smoothing : float
        Penalty weight used for every refit.
    seed : int
        Seed of the point sample.

    Returns
    -------
    ModelBase
        The refined fit; ``info["refinement"]`` lists (n_ctrl, rms_mm) per step and
        ``info["target_met"]`` whether the target was reached.
    """
    rng = np.random.default_rng(seed)
    idx = np.arange(len(points))
    if len(idx) > _SAMPLE:
        idx = np.sort(rng.choice(len(points), _SAMPLE, replace=False))
    sample, us, vs = points[idx], np.mod(prep.u[idx], 1.0), prep.v[idx]
    history: list[dict[str, object]] = []
    s = model.surface
    deg = (s.degree_u, s.degree_v)
    met = False
    while True:
        d = distance(model, sample)
        rms = float(np.sqrt(np.mean(d * d)))
        nu, nv = model.surface.shape
        history.append({"n_ctrl": [nu, nv], "rms_mm": rms})
        if rms <= target_rms_mm:
            met = True
            break
        ku, kv = model.surface.knots_u, model.surface.knots_v
        bu = np.unique(ku[deg[0]:len(ku) - deg[0]])
        bv = np.unique(kv[deg[1]:len(kv) - deg[1]])
        eu = _span_energy(us, bu, d * d)
        ev = _span_energy(vs, bv, d * d)
        split_u = eu.max() / eu.mean() >= ev.max() / ev.mean()
        if (nu + 1) * nv > max_ctrl and nu * (nv + 1) > max_ctrl:
            break
        if (split_u and (nu + 1) * nv <= max_ctrl) or nu * (nv + 1) > max_ctrl:
            i = int(np.argmax(eu))
            mid = 0.5 * (bu[i] + bu[i + 1])
            if prep.closed:
                ku = periodic_from_breaks(np.sort(np.append(periodic_breaks(ku, deg[0]), mid)),
                                          deg[0])
            else:
                ku = np.sort(np.append(ku, mid))
        else:
            j = int(np.argmax(ev))
            kv = np.sort(np.append(kv, 0.5 * (bv[j] + bv[j + 1])))
        model = fit_prepared(prep, ku, kv, deg, smoothing)
    info = {**model.info, "refinement": history, "target_rms_mm": target_rms_mm,
            "target_met": met}
    return dataclasses.replace(model, info=info)
