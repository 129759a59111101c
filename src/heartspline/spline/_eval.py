"""Evaluation kernels of tensor-product splines: scattered points and grids, vectorised.

A surface's control net is held *unwrapped* in u (a periodic net gets its first p
columns appended, plus the lift), so basis function ``first + a`` of the extended knot
vector always addresses row ``first + a`` and no modulo or lift correction is needed.

Scattered points: every point touches (p + 1)(q + 1) control points with weights
``N_a(u) N_b(v)``, one sparse row; the product of that CSR matrix with the net (a
compiled loop, no BLAS) gives every channel at once. Points go in chunks of
:data:`CHUNK`, the cubic basis on uniform knots (the default periodic u) in closed form. Grids: the
two dense 1-D bases, ``B_u P B_v^T`` per channel, as two small matrix products.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from heartspline._typing import FloatArray, IntArray
from heartspline.spline.basis import find_spans, local_basis

__all__ = ["CHUNK", "point_basis", "tensor_grid", "tensor_points", "uniform_cubic"]


CHUNK = 4096
"""Points per pass of :func:`tensor_points`' callers: the temporaries (16 weights and
indices per point) stay in cache and are reused by the allocator; 40 000 points at once
cost some 3 000 fresh pages (page faults) per call and about twice the time."""


def uniform_cubic(x: FloatArray, knots: FloatArray) -> tuple[IntArray, FloatArray] | None:
    """First basis index and the 4 values of a cubic on uniformly spaced knots, closed form.

    For equally spaced knots (a periodic uniform vector, all of it) the four non-zero
    cubic B-splines on a span are, in the local coordinate t in [0, 1),
    :math:`(1-t)^3/6`, :math:`(3t^3 - 6t^2 + 4)/6`, :math:`(-3t^3 + 3t^2 + 3t + 1)/6`
    and :math:`t^3/6`. ``None`` when the knots are not uniform (use the recursion).
    The spans are those of :func:`heartspline.spline.basis.find_spans`.
    """
    steps = np.diff(knots)
    h = float(steps.mean()) if len(steps) else 0.0
    if h <= 0.0 or np.abs(steps - h).max() > 1e-12 * h:
        return None
    span = find_spans(x, knots, 3)
    t = (x - knots[span]) / h
    t2 = t * t
    t3 = t2 * t
    omt = 1.0 - t
    vals = np.empty((len(x), 4))
    vals[:, 0] = omt * omt * omt / 6.0
    vals[:, 1] = (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0
    vals[:, 2] = (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0
    vals[:, 3] = t3 / 6.0
    return span - 3, vals


def point_basis(x: FloatArray, knots: FloatArray, degree: int, deriv: int
                ) -> tuple[IntArray, FloatArray]:
    """:func:`~heartspline.spline.basis.local_basis`, by :func:`uniform_cubic` where it applies.

    Parameters outside the domain (or NaN) take the general path, which refuses them.
    """
    if deriv == 0 and degree == 3 and x.size:
        lo, hi = knots[3], knots[len(knots) - 4]
        tol = 1e-12 * max(1.0, hi - lo)
        if x.min() >= lo - tol and x.max() <= hi + tol:
            fast = uniform_cubic(np.clip(x, lo, hi), knots)
            if fast is not None:
                return fast
    return local_basis(x, knots, degree, deriv)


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
    k = ku * kv
    w = np.einsum("na,nb->nab", bu, bv)  # (n, ku, kv): the CSR data, row by row
    offsets = (np.arange(ku)[:, None] * nv + np.arange(kv)[None, :]).ravel().astype(np.int32)
    idx = (first_u * nv + first_v).astype(np.int32)[:, None] + offsets
    mat = sparse.csr_array((w.ravel(), idx.ravel(), np.arange(0, k * n + 1, k, dtype=np.int32)),
                           shape=(n, nu * nv))
    return np.asarray(mat @ net.reshape(nu * nv, d))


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
