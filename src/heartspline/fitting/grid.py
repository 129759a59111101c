r"""Separable least-squares fits of gridded data: one 1-D solve per direction.

Data on a tensor grid (one u per angle, one v per slice) need no normal equations over
the whole net: the design matrix is the Kronecker product of two small 1-D bases, so the
tensor problem separates into a fit along v of every data row and one along u of every
result (:func:`fit_grid`). Pole rules as in :mod:`heartspline.fitting.lsq`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg

from heartspline._typing import FloatArray
from heartspline.errors import FitError
from heartspline.fitting.lsq import RowRules
from heartspline.spline.basis import basis_values, find_spans
from heartspline.spline.knots import n_basis

__all__ = ["fit_grid"]


def _dense_basis(x: FloatArray, knots: FloatArray, degree: int, periodic: bool) -> FloatArray:
    """Dense (M, n) basis at data parameters already inside the domain (trusted path)."""
    n = n_basis(knots, degree, periodic)
    span = find_spans(x, knots, degree)
    vals = basis_values(x, knots, degree, span)
    idx = span[:, None] - degree + np.arange(degree + 1)
    if periodic:
        idx %= n
    out = np.zeros((len(x), n))
    out[np.arange(len(x))[:, None], idx] = vals
    return out


def fit_grid(u: FloatArray, v: FloatArray, values: FloatArray, knots_u: FloatArray,
             knots_v: FloatArray, degree: tuple[int, int], periodic_u: bool,
             pole: Sequence[RowRules], smoothing: float = 0.0) -> FloatArray:
    r"""Least-squares control net for gridded data, separably (two 1-D solves).

    Parameters
    ----------
    u : ndarray, shape (Mu,)
    v : ndarray, shape (Mv,)
    values : ndarray, shape (Mu, Mv, d)
        ``values[a, b]`` is the datum at ``(u[a], v[b])``.
    knots_u, knots_v, degree, periodic_u, pole
        As in :func:`fit_scattered`.
    smoothing : float
        Weight :math:`\lambda` of a second-difference penalty along v (see Notes).

    Returns
    -------
    ndarray, shape (nu, nv, d)

    Notes
    -----
    The tensor problem :math:`\min |B_u P B_v^T - X|^2 + \lambda M_v n_u |B_u P D_v^T|^2`
    (the penalty is the v-roughness of the surface at the data angles, scaled by the
    number of slices :math:`M_v` and of control columns :math:`n_u` so that its weight
    per data point and per control row matches :func:`fit_scattered`'s) has the
    normal matrix :math:`B_u^T B_u \otimes (B_v^T B_v + \lambda M_v n_u D_v^T D_v)`,
    so it separates: each data row is fitted along v (a small QR solve of the stacked
    system :math:`[B_v; \sqrt{\lambda M_v n_u} D_v]`), then :math:`P = B_u^+ Y`. The penalty
    bridges the slices-free gap between the lowest contour and the apex pole. Rows
    fixed to a value move to the data side. A row tied to one shared value ``a`` keeps
    the separation: with :math:`b_0` its (stacked) column, :math:`B_1` the free ones
    and :math:`Q = I - B_1 B_1^+`, partition of unity in u gives
    :math:`a = ar x^T Q b_0 / (b_0^T Q b_0)` (:math:`ar x` the mean data row).
    """
    p, q = degree
    bu = _dense_basis(u, knots_u, p, periodic_u)
    bv = _dense_basis(v, knots_v, q, False)
    if bu.shape[0] < bu.shape[1] or bv.shape[0] < bv.shape[1]:
        # fewer slices than control rows: the v-penalty alone would shape the rows
        raise FitError(f"a {bu.shape[1]} x {bv.shape[1]} control net needs at least as many "
                       f"grid rows and columns; got {bu.shape[0]} x {bv.shape[0]}")
    mu, mv, d = values.shape
    nu, nv = bu.shape[1], bv.shape[1]
    _require_support(bu, "u")
    pinv_u = np.linalg.pinv(bu)  # well conditioned: every u span holds data
    penalty = np.sqrt(smoothing * mv * nu) * np.diff(np.eye(nv), n=2, axis=0)  # (nv-2, nv)
    stacked = np.vstack([bv, penalty])
    out = np.empty((nu, nv, d))
    for ch, rules in enumerate(pole):
        x = np.hstack([values[:, :, ch], np.zeros((mu, len(penalty)))])
        free = np.ones(nv, dtype=bool)
        shared_col = None
        for col, rule in ((0, rules[0]), (nv - 1, rules[1])):
            if rule == "free":
                continue
            free[col] = False
            if rule == "shared":
                shared_col = col
            else:
                out[:, col, ch] = float(rule)
                x -= float(rule) * stacked[None, :, col]
        b1 = stacked[:, free]
        if smoothing == 0:
            used = free.copy()
            if shared_col is not None:
                used[shared_col] = True
            _require_support(bv[:, used], "v")
        if shared_col is not None:
            b0 = stacked[:, shared_col]
            qb0 = b0 - b1 @ _lstsq(b1, b0)
            den = float(b0 @ qb0)
            if den <= 1e-12 * float(b0 @ b0):
                raise FitError("no data near the apex pole: the pole value is undetermined; "
                               "use smoothing or fewer control points in v")
            a = float(x.mean(axis=0) @ qb0) / den
            out[:, shared_col, ch] = a
            x -= a * b0[None, :]
        out[:, free, ch] = pinv_u @ _lstsq(b1, x.T).T
    return out


_MIN_SUPPORT = 1e-3


def _require_support(b: FloatArray, direction: str) -> None:
    """Refuse a basis whose weakest column carries almost no data (an empty knot span).

    Exact rank deficiency is rare in floating point; a column whose energy at the data
    is a tiny fraction of the strongest one is as bad: its control value is fixed by
    round-off and the surface oscillates wildly where there are no data (between the
    lowest slice and the apex pole, typically).
    """
    energy = np.sum(b * b, axis=0)
    if energy.min() < _MIN_SUPPORT * energy.max():
        raise FitError(f"some control points in {direction} have (almost) no data under their "
                       "basis functions, so least squares cannot place them; use smoothing > 0 "
                       "to bridge the gap, or fewer control points")


def _lstsq(a: FloatArray, b: FloatArray) -> FloatArray:
    sol, _, rank, _ = scipy.linalg.lstsq(a, b, check_finite=False, lapack_driver="gelsy")
    if rank < a.shape[1]:
        raise FitError(f"the least-squares system is rank deficient ({rank} of {a.shape[1]}): "
                       "some knot spans hold no data. Use fewer control points.")
    return np.asarray(sol)
