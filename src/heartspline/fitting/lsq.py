r"""Least-squares tensor-product spline fits: scattered (normal equations) and gridded.

Scattered data minimise

.. math:: \frac1N \sum_p |S(u_p, v_p) - x_p|^2 + \lambda \bigl(|D_u^2 P|^2 + |D_v^2 P|^2\bigr)

where :math:`D^2` are second differences of the control net (periodic in a periodic
direction). The normal matrix is assembled without ever forming the N x K design
matrix: points are grouped by their knot cell, every point of a cell touches the same
(p+1)(q+1) control points, so each cell contributes one small dense Gram block
:math:`W_c^T W_c` (a BLAS product); points are processed in chunks so extra memory
stays bounded. The K x K system (K = number of control points) is solved by Cholesky.

Gridded data without smoothing separate exactly into two small 1-D least-squares
problems (QR), one direction at a time.

Constraints tie the first (v = 0) and last (v = 1) rows of the net, per channel, as a
pair ``(bottom, top)`` of rules: ``"free"`` (independent unknowns), ``"shared"`` (one
unknown for the whole row: an apex point) or a float (the whole row fixed to that
value: r = 0 at the pole, the apex height, the height of a known base plane).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg
from scipy import sparse

from heartspline._typing import FloatArray
from heartspline.errors import FitError
from heartspline.spline.basis import basis_values, find_spans
from heartspline.spline.knots import n_basis

__all__ = ["PoleRule", "RowRules", "fit_scattered", "roughness_matrix"]

PoleRule = str | float
RowRules = tuple[PoleRule, PoleRule]
_CHUNK = 1 << 17  # points per pass: ~17 MB of basis products, bounded memory


def _second_differences(n: int, periodic: bool) -> sparse.csr_array:
    if periodic:
        rows = np.repeat(np.arange(n), 3)
        cols = (np.arange(n)[:, None] + np.array([-1, 0, 1])).ravel() % n
        vals = np.tile([1.0, -2.0, 1.0], n)
        return sparse.csr_array((vals, (rows, cols)), shape=(n, n))
    if n < 3:
        return sparse.csr_array((0, n))
    return sparse.csr_array(sparse.diags_array([1.0, -2.0, 1.0], offsets=[0, 1, 2],
                                               shape=(n - 2, n)))


def roughness_matrix(nu: int, nv: int, periodic_u: bool) -> FloatArray:
    """``D_u^T D_u (x) I + I (x) D_v^T D_v`` for a net flattened as ``i * nv + j``, (K, K)."""
    du = _second_differences(nu, periodic_u)
    dv = _second_differences(nv, False)
    r = sparse.kron(du.T @ du, sparse.eye_array(nv)) + sparse.kron(sparse.eye_array(nu),
                                                                   dv.T @ dv)
    return np.asarray(r.toarray())


def _gram(u: FloatArray, v: FloatArray, values: FloatArray, knots_u: FloatArray,
          knots_v: FloatArray, p: int, q: int, periodic_u: bool
          ) -> tuple[FloatArray, FloatArray]:
    """Normal matrix ``B^T B`` (K, K) and right-hand side ``B^T X`` (K, d), by knot cells."""
    nu = n_basis(knots_u, p, periodic_u)
    nv = n_basis(knots_v, q)
    nu_ext = len(knots_u) - p - 1  # unwrapped u basis count
    n_cells = nu_ext * nv
    d = values.shape[1]
    nloc = (p + 1) * (q + 1)
    blocks = np.zeros((n_cells, nloc, nloc))
    rhs_blocks = np.zeros((n_cells, nloc, d))
    cell_type = np.int16 if n_cells < np.iinfo(np.int16).max else np.int64
    for start in range(0, len(u), _CHUNK):
        sl = slice(start, start + _CHUNK)
        # Sort the chunk by knot cell first (radix sort on small ints), then evaluate
        # the basis on sorted data so no (N, nloc) array is ever gathered.
        su = find_spans(u[sl], knots_u, p)
        sv = find_spans(v[sl], knots_v, q)
        cell = ((su - p) * nv + sv - q).astype(cell_type)
        order = np.argsort(cell, kind="stable")
        cell = cell[order]
        bu = basis_values(u[sl][order], knots_u, p, su[order])
        bv = basis_values(v[sl][order], knots_v, q, sv[order])
        w = (bu[:, :, None] * bv[:, None, :]).reshape(len(order), nloc)
        x = values[sl][order]
        cuts = np.flatnonzero(np.diff(cell)) + 1
        starts = np.concatenate([[0], cuts])
        ends = np.concatenate([cuts, [len(cell)]])
        for a, b in zip(starts, ends, strict=True):  # loop over knot cells, not points
            wc = w[a:b]
            c = int(cell[a])
            blocks[c] += wc.T @ wc
            rhs_blocks[c] += wc.T @ x[a:b]
    # Scatter the per-cell blocks into the global system once.
    used = np.flatnonzero(blocks.reshape(n_cells, -1).any(axis=1))
    blocks, rhs_blocks = blocks[used], rhs_blocks[used]
    i0, j0 = np.divmod(used, nv)
    iu = i0[:, None] + np.arange(p + 1)
    if periodic_u:
        iu %= nu
    idx = (iu[:, :, None] * nv + (j0[:, None] + np.arange(q + 1))[:, None, :]).reshape(
        len(used), nloc)
    k = nu * nv
    gram = np.zeros((k, k))
    np.add.at(gram, (np.repeat(idx, nloc, axis=1), np.tile(idx, (1, nloc))),
              blocks.reshape(len(used), -1))
    rhs = np.zeros((k, d))
    np.add.at(rhs, idx, rhs_blocks)
    return gram, rhs


def _reduction(nu: int, nv: int, rules: RowRules) -> tuple[FloatArray, FloatArray]:
    """Map reduced unknowns to the full net: ``c = T c_red + c0`` for one channel."""
    k = nu * nv
    t = np.eye(k)
    c0 = np.zeros(k)
    drop: list[np.ndarray] = []
    shared: list[np.ndarray] = []
    for row, rule in ((0, rules[0]), (nv - 1, rules[1])):
        if rule == "free":
            continue
        idx = np.arange(nu) * nv + row
        drop.append(idx)
        if rule == "shared":
            shared.append(idx)
        else:
            c0[idx] = float(rule)
    if not drop:
        return t, c0
    keep = np.setdiff1d(np.arange(k), np.concatenate(drop))
    cols = [t[:, keep]] + [np.isin(np.arange(k), idx).astype(float)[:, None] for idx in shared]
    return np.hstack(cols), c0


def _solve_spd(a: FloatArray, b: FloatArray, what: str) -> FloatArray:
    try:
        factor = scipy.linalg.cho_factor(a, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        raise FitError(
            f"the {what} least-squares system is singular: some control points have no data "
            "near them (an empty knot span, e.g. no points near the apex or in an angular "
            "gap). Use fewer control points, or a smoothing weight > 0 to bridge the gap."
        ) from None
    return np.asarray(scipy.linalg.cho_solve(factor, b, check_finite=False))


def fit_scattered(u: FloatArray, v: FloatArray, values: FloatArray, knots_u: FloatArray,
                  knots_v: FloatArray, degree: tuple[int, int], periodic_u: bool,
                  pole: Sequence[RowRules], smoothing: float = 0.0) -> FloatArray:
    r"""Least-squares control net for scattered data.

    Parameters
    ----------
    u, v : ndarray, shape (N,)
        Data parameters.
    values : ndarray, shape (N, d)
        Data values (one column per channel, e.g. x, y, z or r, theta, z).
    knots_u, knots_v : ndarray
        Knot vectors (``knots_u`` periodic extended when ``periodic_u``).
    degree : (int, int)
        Degrees (p, q).
    periodic_u : bool
        Periodic in u.
    pole : sequence of (rule, rule), length d
        Rules for the v = 0 and v = 1 rows, per channel (see the module notes).
    smoothing : float
        Weight :math:`\lambda` of the second-difference penalty, in units of the mean
        squared residual per squared control-value difference.

    Returns
    -------
    ndarray, shape (nu, nv, d)
    """
    p, q = degree
    nu = n_basis(knots_u, p, periodic_u)
    nv = n_basis(knots_v, q)
    n = len(u)
    gram, rhs = _gram(u, v, values, knots_u, knots_v, p, q, periodic_u)
    gram /= n
    rhs /= n
    if smoothing > 0:
        gram = gram + smoothing * roughness_matrix(nu, nv, periodic_u)
    out = np.empty((nu * nv, values.shape[1]))
    for ch, rules in enumerate(pole):
        t, c0 = _reduction(nu, nv, rules)
        if t.shape[1] > n:
            raise FitError(f"{t.shape[1]} control values per channel need at least as many "
                           f"points; got {n}. Use fewer control points.")
        a = t.T @ (t.T @ gram).T  # T selects and sums rows: tiny products
        b = t.T @ (rhs[:, ch] - gram @ c0)
        out[:, ch] = t @ _solve_spd(a, b, f"channel-{ch}") + c0
    return out.reshape(nu, nv, values.shape[1])
