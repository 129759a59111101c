"""Evaluation kernels of tensor-product splines: scattered points and grids, vectorised.

A surface's control net is held *unwrapped* in u (a periodic net gets its first p
columns appended, plus the lift), so basis function ``first + a`` of the extended knot
vector always addresses row ``first + a`` and no modulo or lift correction is needed.

Scattered points: every point touches (p + 1)(q + 1) control points with weights
``N_a(u) N_b(v)``. For each of the p + 1 rows of its u support, the q + 1 v weights form
one sparse row (the v basis values themselves are the CSR data, no copy), and the
product of that CSR matrix with the net (a compiled loop, no BLAS) contracts v for every
channel at once; the u weights then sum the p + 1 results. Grids: the
two dense 1-D bases, ``B_u P B_v^T`` per channel, as two small matrix products.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from heartspline._typing import FloatArray, IntArray

__all__ = ["tensor_grid", "tensor_points"]


def tensor_points(net: FloatArray, first_u: IntArray, bu: FloatArray, first_v: IntArray,
                  bv: FloatArray) -> FloatArray:
    """Values at scattered points of a net unwrapped in u.

    Parameters
    ----------
    net : ndarray, shape (n_u, n_v, d)
        Control values, u unwrapped (see the module notes).
    first_u, first_v : ndarray of int, shape (N,)
        Index of the first non-zero basis function in u and in v.
    bu : ndarray, shape (N, p + 1)
    bv : ndarray, shape (N, q + 1)
        Their values (or derivatives).

    Returns
    -------
    ndarray, shape (N, d)
    """
    n, ku = bu.shape
    kv = bv.shape[1]
    nu, nv, d = net.shape
    flat = net.reshape(nu * nv, d)
    base = first_u * nv + first_v
    cols = np.arange(kv)
    data = np.ascontiguousarray(bv).ravel()
    indptr = np.arange(0, kv * n + 1, kv)
    out = np.zeros((n, d))
    for a in range(ku):  # v first: one sparse product per row of the u support
        idx = (base + a * nv)[:, None] + cols
        rows = sparse.csr_array((data, idx.ravel(), indptr), shape=(n, nu * nv)) @ flat
        out += bu[:, a, None] * rows
    return out


def _dense(first: IntArray, vals: FloatArray, n: int) -> FloatArray:
    out = np.zeros((len(first), n))
    out[np.arange(len(first))[:, None], first[:, None] + np.arange(vals.shape[1])] = vals
    return out


def tensor_grid(net_channels: FloatArray, first_u: IntArray, bu: FloatArray,
                first_v: IntArray, bv: FloatArray) -> FloatArray:
    """Values on the grid of the u and v samples, channel first.

    Parameters
    ----------
    net_channels : ndarray, shape (d, n_u, n_v)
        Control values, channel first, u unwrapped.
    first_u, bu, first_v, bv
        As in :func:`tensor_points`, for the Mu u samples and the Mv v samples.

    Returns
    -------
    ndarray, shape (d, Mu, Mv)
    """
    _, nu, nv = net_channels.shape
    dense_u = _dense(first_u, bu, nu)
    dense_v = _dense(first_v, bv, nv)
    return np.asarray((dense_u @ net_channels) @ dense_v.T)
