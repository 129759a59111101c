r"""Evaluation kernels of tensor-product splines: scattered points and grids, vectorised.

A surface's control net is held *unwrapped* in u (a periodic net gets its first p
columns appended, plus the lift), so basis function ``first + a`` of the extended knot
vector always addresses row ``first + a`` and no modulo or lift correction is needed.

Scattered points: on each knot-span patch the surface is a polynomial in the local
coordinates :math:`(\tau_u, \tau_v) \in [0, 1]^2`, and its power-form coefficients
(:func:`patch_table`: the span polynomials of the bases,
:func:`~heartspline.spline.basis.span_polynomials`, applied to the patch's
(p + 1)(q + 1) control points) are
computed once per surface and derivative. A point then costs its two spans, its two
local coordinates, one gather of its patch's (p + 1)(q + 1) coefficients per channel and
a sum of products with the monomials :math:`\tau_u^a \tau_v^b`
(:func:`patch_points`): no basis recursion and no sparse matrix per call. Points go in
chunks of :data:`CHUNK`. Above degree :data:`MAX_PATCH_DEGREE` (where the power form
loses digits) every point touches (p + 1)(q + 1) control points with weights
``N_a(u) N_b(v)``, one sparse row, and the product of that CSR matrix with the net
gives every channel at once (:func:`tensor_points`). Grids: the two dense 1-D bases,
``B_u P B_v^T`` per channel, as two small matrix products.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse

from heartspline._typing import FloatArray, IntArray
from heartspline.spline.basis import find_spans, local_basis, span_polynomials, uniform_domain

__all__ = ["CHUNK", "MAX_PATCH_DEGREE", "dense_basis", "patch_points", "patch_table",
           "point_basis", "tensor_points", "uniform_cubic"]


CHUNK = 2048
"""Points per pass of :func:`patch_points` and of :func:`tensor_points`' callers: the
temporaries (for a cubic, 16 weights and 48 coefficients per point: 1 MB) stay in cache
and are reused by the allocator; 40 000 points at once cost some 3 000 fresh pages (page
faults) per call and about twice the time."""

MAX_PATCH_DEGREE = 5
"""Highest degree evaluated in power form (the span polynomials are exact to about 1e-15
up to it)."""


def _derivative(coef: FloatArray, inv_width: FloatArray, k: int) -> FloatArray:
    """The k-th derivative, in x, of power-form span coefficients ``coef[s, a, r]``."""
    if k == 0:
        return coef
    deg = coef.shape[1] - 1
    out = np.zeros_like(coef)
    for a in range(deg + 1 - k):
        falling = float(np.prod(np.arange(a + 1, a + k + 1)))  # (a + k)! / a!
        out[:, a] = coef[:, a + k] * (falling * inv_width[:, None] ** k)
    return out


def patch_table(net: FloatArray, knots_u: FloatArray, knots_v: FloatArray, p: int, q: int,
                du: int = 0, dv: int = 0) -> tuple[FloatArray, FloatArray, FloatArray]:
    r"""Power-form coefficients of the (du, dv) derivative on every knot-span patch.

    Parameters
    ----------
    net : ndarray, shape (n_u, n_v, d)
        Control values, u unwrapped (see the module notes).
    knots_u, knots_v : ndarray
        Knot vectors (the extended one when periodic in u).
    p, q : int
        Degrees.
    du, dv : int
        Orders of the partial derivatives.

    Returns
    -------
    inv_u : ndarray, shape (S_u,)
        ``1 / (t[s+1] - t[s])`` of the u spans ``s = p ..`` (0 on an empty span).
    inv_v : ndarray, shape (S_v,)
    table : ndarray, shape (d, (p + 1)(q + 1), S_u S_v)
        ``table[c, a (q + 1) + b, i S_v + j]`` multiplies :math:`\tau_u^a \tau_v^b` on
        patch (i, j) (u span p + i, v span q + j).
    """
    inv_u, cu = span_polynomials(knots_u, p)   # cu[i, a, r]
    inv_v, cv = span_polynomials(knots_v, q)
    cu, cv = _derivative(cu, inv_u, du), _derivative(cv, inv_v, dv)
    su, sv = len(inv_u), len(inv_v)
    blocks = np.lib.stride_tricks.sliding_window_view(net, (p + 1, q + 1), axis=(0, 1))
    t = np.einsum("iar,jbs,ijcrs->cabij", cu, cv, blocks[:su, :sv])
    return inv_u, inv_v, np.ascontiguousarray(t.reshape(net.shape[2], -1, su * sv))


def patch_points(patches: tuple[FloatArray, FloatArray, FloatArray], knots_u: FloatArray,
                 knots_v: FloatArray, p: int, q: int, u: FloatArray, v: FloatArray
                 ) -> FloatArray:
    """Values at scattered parameters (inside the domain) from :func:`patch_table`.

    Returns
    -------
    ndarray, shape (d, N)
        Channel first.
    """
    inv_u, inv_v, table = patches
    d, n = table.shape[0], len(u)
    kk = table.shape[1]
    rows = np.ascontiguousarray(table.transpose(2, 0, 1)).reshape(-1, d * kk)  # per patch
    sv_count = len(inv_v)
    loc_u, loc_v = uniform_domain(knots_u, p), uniform_domain(knots_v, q)
    out = np.empty((d, n))
    chunk = max(1, min(n, CHUNK))  # no points: no chunk, an empty result
    # monomials and weights parameter-last: every product below runs over a whole chunk
    pu, pv = np.empty((p + 1, chunk)), np.empty((q + 1, chunk))
    pu[0], pv[0] = 1.0, 1.0
    weights = np.empty((p + 1, q + 1, chunk))
    for start in range(0, n, chunk):
        sl = slice(start, start + chunk)
        uu, vv = u[sl], v[sl]
        m = len(uu)
        first = []
        for x, k, knots, inv, loc, pw in ((uu, p, knots_u, inv_u, loc_u, pu),
                                          (vv, q, knots_v, inv_v, loc_v, pv)):
            if loc is None:
                s = find_spans(x, knots, k) - k
                np.multiply(x - knots[s + k], inv[s], out=pw[1, :m])
            else:  # uniform spans: the local coordinate is the scaled parameter's fraction
                y = np.subtract(x, loc[0])
                y *= len(inv) / loc[1]           # spans per unit
                s = y.astype(np.intp)
                np.maximum(s, 0, out=s)  # np.clip costs several times two ufuncs here
                np.minimum(s, len(inv) - 1, out=s)
                np.subtract(y, s, out=pw[1, :m])
            for a in range(2, k + 1):
                np.multiply(pw[a - 1, :m], pw[1, :m], out=pw[a, :m])
            first.append(s)
        su, sv = first
        w = weights[:, :, :m]
        for a in range(p + 1):
            np.multiply(pu[a, :m], pv[:, :m], out=w[a])
        coef = np.take(rows, su * sv_count + sv, axis=0).reshape(m, d, kk)
        np.einsum("kn,nck->cn", w.reshape(kk, m), coef, out=out[:, sl])
    return out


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


def dense_basis(first: IntArray, values: FloatArray, n: int) -> FloatArray:
    """The 1-D basis of the samples as a dense matrix, shape (M, n).

    Parameters
    ----------
    first : ndarray of int, shape (M,)
        Index of each sample's first non-zero basis function (unwrapped).
    values : ndarray, shape (M, k + 1)
        Their values (or derivatives), as :func:`~heartspline.spline.basis.local_basis`.
    n : int
        Number of basis functions (control points along that direction, unwrapped).

    Returns
    -------
    ndarray, shape (M, n)
        Row m holds ``values[m]`` from column ``first[m]`` on, zeros elsewhere: the
        grid of a net ``P`` (n, n_v) is ``B_u P B_v^T`` (see
        :meth:`~heartspline.spline.surface.BSplineSurface.u_factor`).
    """
    out = np.zeros((len(first), n))
    out[np.arange(len(first))[:, None], first[:, None] + np.arange(values.shape[1])] = values
    return out
