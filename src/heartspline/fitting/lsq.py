r"""Least-squares tensor-product spline fits: scattered (normal equations) and gridded.

Scattered data minimise

.. math:: \frac1N \sum_p |S(u_p, v_p) - x_p|^2 + \lambda \bigl(|D_u^2 P|^2 + |D_v^2 P|^2\bigr)

where :math:`D^2` are second differences of the control net (periodic in a periodic
direction). The normal matrix is assembled without ever forming the N x K design
matrix: points are grouped by their knot cell, and on a cell every basis function is
a polynomial in the local coordinates :math:`\tau_u, \tau_v \in [0, 1]` of the
cell (:func:`~heartspline.spline.basis.span_polynomials`), so the cell's
(p+1)(q+1) x (p+1)(q+1) Gram block follows exactly from the moments
:math:`\sum \tau_u^\alpha \tau_v^\beta` (:math:`\alpha \le 2p, \beta \le 2q`), and its
right-hand side from :math:`\sum \tau_u^a \tau_v^b x`: one small BLAS product per cell,
(2p+1+d(p+1)) x (2q+1) numbers from every point, instead of a
(p+1)^2 (q+1)^2 outer product. Points are processed in chunks (sorted by cell inside
each) so extra memory stays bounded. With numba installed, large point sets on
uniform knots with many cells (big nets, where numpy's one product per cell and chunk
costs most) are summed by one compiled pass instead (:mod:`._kernels`, same moments);
on the default 16 x 12 net numpy is as fast, and no fit needs numba.

The K x K system (K = number of control points) is sparse: it is kept as a sparse
matrix, its unknowns are ordered so that it is banded (u folded as 0, n-1, 1, n-2, ...
when periodic, then u or v running fastest, whichever band is narrower: about
:math:`\min(q n_u, 2 p n_v)`), and it is solved by a banded Cholesky factorisation,
so time and memory grow like K times the bandwidth, not K^3.

Gridded data without smoothing separate exactly into two small 1-D least-squares
problems (QR), one direction at a time.

Constraints tie the first (v = 0) and last (v = 1) rows of the net, per channel, as a
pair ``(bottom, top)`` of rules: ``"free"`` (independent unknowns), ``"shared"`` (one
unknown for the whole row: an apex point) or a float (the whole row fixed to that
value: r = 0 at the pole, the apex height, the height of a known base plane). The
scattered solve applies them by index selection: a fixed row leaves the unknowns and
moves to the right-hand side, a shared row becomes one unknown that borders the
banded system and is eliminated by its Schur complement. Channels with the same rules share one
factorisation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.linalg
from scipy import sparse

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import FitError
from heartspline.fitting._kernels import compiled_moments
from heartspline.spline.basis import find_spans, span_polynomials, uniform_domain
from heartspline.spline.knots import n_basis

__all__ = ["PoleRule", "RowRules", "fit_scattered", "roughness_matrix"]

PoleRule = str | float
RowRules = tuple[PoleRule, PoleRule]
_COMPILED_MIN = 1 << 18  # points from which the compiled moments pay (if numba is there)
_COMPILED_MIN_CELLS = 256  # knot cells from which they do: 1e6 points, 16 x 12 (144 cells)
# numpy 56 ms, numba 62; 24 x 18 (360) 66 / 63; 32 x 24 (672) 89 / 64; 64 x 48 140 / 76
_CHUNK = 1 << 15  # points per pass: ~7 MB of power rows, in the cache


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


def roughness_matrix(nu: int, nv: int, periodic_u: bool) -> sparse.csr_array:
    """``D_u^T D_u (x) I + I (x) D_v^T D_v`` for a net flattened as ``i * nv + j``, (K, K)."""
    du = _second_differences(nu, periodic_u)
    dv = _second_differences(nv, False)
    r = sparse.kron(du.T @ du, sparse.eye_array(nv)) + sparse.kron(sparse.eye_array(nu),
                                                                   dv.T @ dv)
    return sparse.csr_array(r)


def _local(x: FloatArray, span: IntArray, knots: FloatArray, degree: int,
           inv_width: FloatArray) -> FloatArray:
    """Local coordinate ``(x - t_s) / (t_{s+1} - t_s)`` in [0, 1] of parameters in span s."""
    tau = x - np.take(knots, span)
    tau *= np.take(inv_width, span - degree)
    return tau


def _powers(tau: FloatArray, out: FloatArray) -> None:
    """Powers ``tau^0 .. tau^(m-1)`` into ``out`` (m, N)."""
    out[0] = 1.0
    out[1] = tau
    for a in range(2, len(out)):
        np.multiply(out[a - 1], tau, out=out[a])


def _moments(u: FloatArray, v: FloatArray, values: FloatArray, knots_u: FloatArray,
             knots_v: FloatArray, p: int, q: int, inv_u: FloatArray, inv_v: FloatArray
             ) -> tuple[IntArray, FloatArray, FloatArray]:
    r"""Per knot cell moments of the local coordinates and of the data.

    Returns the used cells (as ``(span_u, span_v)`` counted from 0, shape (C, 2)),
    :math:`M_c[\alpha, \beta] = \sum_{p \in c} \tau_u^\alpha \tau_v^\beta` for
    :math:`\alpha \le 2p, \beta \le 2q`, shape (C, 2p+1, 2q+1), and
    :math:`X_c[a, b, :] = \sum_{p \in c} \tau_u^a \tau_v^b x_p` for a <= p, b <= q,
    shape (C, p+1, q+1, d). With numba installed and at least
    :data:`_COMPILED_MIN` points in at least :data:`_COMPILED_MIN_CELLS` cells, one
    compiled pass adds them up (:mod:`._kernels`); otherwise numpy does
    (:func:`_moments_numpy`), each cell of a chunk one small product
    ``[tau_u^alpha; tau_u^a x] @ [tau_v^beta]^T``.
    """
    nsv = len(inv_v)
    n_cells = len(inv_u) * nsv
    d = values.shape[1]
    nu_pow = 2 * p + 1
    n_left = nu_pow + d * (p + 1)
    mom = np.zeros((n_cells, n_left, 2 * q + 1))
    ends_u, ends_v = uniform_domain(knots_u, p), uniform_domain(knots_v, q)
    pays = len(u) >= _COMPILED_MIN and n_cells >= _COMPILED_MIN_CELLS
    kernel = compiled_moments() if pays else None
    if kernel is not None:
        lo_u, sc_u, br_u, iw_u = _kernel_axis(knots_u, p, inv_u, ends_u)
        lo_v, sc_v, br_v, iw_v = _kernel_axis(knots_v, q, inv_v, ends_v)
        kernel(np.ascontiguousarray(u, float), np.ascontiguousarray(v, float),
               np.ascontiguousarray(values, float), lo_u, sc_u, len(inv_u), lo_v, sc_v,
               nsv, p, q, mom, br_u, iw_u, br_v, iw_v)
    else:
        _moments_numpy(u, v, values, knots_u, knots_v, p, q, inv_u, inv_v, mom)
    used = np.flatnonzero(mom[:, 0, 0])  # the cell's point count
    xm = mom[used, nu_pow:, :q + 1].reshape(len(used), d, p + 1, q + 1).transpose(0, 2, 3, 1)
    return np.column_stack(np.divmod(used, nsv)), mom[used, :nu_pow], xm


_NO_BREAKS = np.zeros(0)


def _kernel_axis(knots: FloatArray, degree: int, inv_width: FloatArray,
                 uniform: tuple[float, float] | None
                 ) -> tuple[float, float, FloatArray, FloatArray]:
    """One axis' span arguments of the compiled kernel.

    The domain start and spans per unit (uniform knots: spans by division) or the domain
    knots and the spans' inverse widths (a search).
    """
    if uniform is not None:
        return uniform[0], len(inv_width) / uniform[1], _NO_BREAKS, _NO_BREAKS
    breaks = np.ascontiguousarray(knots[degree:degree + len(inv_width) + 1], dtype=float)
    return 0.0, 0.0, breaks, np.ascontiguousarray(inv_width, dtype=float)


def _moments_numpy(u: FloatArray, v: FloatArray, values: FloatArray, knots_u: FloatArray,
                   knots_v: FloatArray, p: int, q: int, inv_u: FloatArray, inv_v: FloatArray,
                   mom: FloatArray) -> None:
    """The moments of :func:`_moments` in numpy, added into ``mom`` (cells, rows, 2q+1).

    A chunk of :data:`_CHUNK` points at a time: spans and local coordinates (by
    division on uniform knots, in place), a stable radix sort of the chunk by cell,
    the gathers straight into the power rows, the data rows ``tau_u^a x`` by one
    broadcast product, then one ``(rows, m) @ (m, 2q+1)`` product per cell. Every
    buffer is allocated once and reused, and a chunk's ~26 rows stay in the cache.
    """
    nsu, nsv = len(inv_u), len(inv_v)
    n_cells = nsu * nsv
    d = values.shape[1]
    nu_pow = 2 * p + 1
    n_left = mom.shape[1]
    chunk = max(1, min(len(u), max(_CHUNK, 32 * n_cells)))  # >= ~32 points per cell
    cell_type = np.int16 if n_cells <= np.iinfo(np.int16).max else np.int32
    left = np.empty((n_left, chunk))
    right = np.empty((2 * q + 1, chunk))
    left[0] = 1.0
    right[0] = 1.0
    tau = np.empty((2, chunk))
    span = np.empty((2, chunk), dtype=np.intp)
    xs = np.empty((2, d, chunk))  # the chunk's data values, in order and by cell
    axes = ((u, knots_u, p, inv_u, uniform_domain(knots_u, p)),
            (v, knots_v, q, inv_v, uniform_domain(knots_v, q)))
    for start in range(0, len(u), chunk):
        n = min(chunk, len(u) - start)
        for k, (x, knots, deg, inv, uniform) in enumerate(axes):
            _span_and_local(x[start:start + n], knots, deg, inv, uniform, span[k, :n],
                            tau[k, :n])
        cell = span[0, :n]
        cell *= nsv
        cell += span[1, :n]
        cell_id = cell.astype(cell_type)
        order = np.argsort(cell_id, kind="stable")  # a radix sort on 16-bit cell numbers
        count = np.bincount(cell_id, minlength=n_cells)
        lt, rt = left[:, :n], right[:, :n]
        # mode="clip": order is a permutation; it skips the bounds check (2x faster)
        np.take(tau[0, :n], order, out=lt[1], mode="clip")
        np.take(tau[1, :n], order, out=rt[1], mode="clip")
        for a in range(2, nu_pow):
            np.multiply(lt[a - 1], lt[1], out=lt[a])
        for b in range(2, 2 * q + 1):
            np.multiply(rt[b - 1], rt[1], out=rt[b])
        # the data rows: read the chunk once in order (a transposing copy that the
        # prefetcher streams), then gather each channel from the cache
        np.copyto(xs[0, :, :n], values[start:start + n].T)
        for ch in range(d):
            np.take(xs[0, ch, :n], order, out=xs[1, ch, :n], mode="clip")
        np.multiply(lt[None, :p + 1], xs[1, :, None, :n],
                    out=lt[nu_pow:].reshape(d, p + 1, n))
        cells = np.flatnonzero(count)
        bounds = np.concatenate([[0], np.cumsum(count[cells])]).tolist()
        part = np.empty((len(cells), n_left, 2 * q + 1))
        for i in range(len(cells)):
            lo, hi = bounds[i], bounds[i + 1]
            np.matmul(lt[:, lo:hi], rt[:, lo:hi].T, out=part[i])
        mom[cells] += part


def _span_and_local(x: FloatArray, knots: FloatArray, degree: int, inv_width: FloatArray,
                    uniform: tuple[float, float] | None, span: IntArray, tau: FloatArray
                    ) -> None:
    """Span numbers counted from 0 and local coordinates of ``x`` into ``span``, ``tau``.

    On uniform knots (``uniform`` = (start, length) of the domain) by division in
    place, as :func:`~heartspline.spline.basis.find_spans` finds them (a parameter
    within rounding of a knot may land in the span on its left, where every basis
    function has the same value); on uneven ones by ``find_spans`` itself (its span
    table) and :func:`_local`.
    """
    if uniform is None:
        s = find_spans(x, knots, degree)
        tau[:] = _local(x, s, knots, degree, inv_width)
        np.subtract(s, degree, out=span)
        return
    np.subtract(x, uniform[0], out=tau)
    tau *= len(inv_width) / uniform[1]
    np.floor(tau, out=span, casting="unsafe")
    np.clip(span, 0, len(inv_width) - 1, out=span)
    tau -= span


def _normal_equations(u: FloatArray, v: FloatArray, values: FloatArray, knots_u: FloatArray,
                      knots_v: FloatArray, p: int, q: int, periodic_u: bool
                      ) -> tuple[sparse.csr_array, FloatArray]:
    r"""Normal matrix ``B^T B`` (K, K), sparse, and right-hand side ``B^T X`` (K, d).

    Each knot cell's Gram block is :math:`(C_u \otimes C_v)^T H (C_u \otimes C_v)` with
    :math:`C` the span's power-form coefficients (:func:`span_polynomials`) and
    :math:`H[(a, b), (a', b')] = M[a + a', b + b']` the cell's moments.
    """
    inv_u, coef_u = span_polynomials(knots_u, p)
    inv_v, coef_v = span_polynomials(knots_v, q)
    spans, mom, xm = _moments(u, v, values, knots_u, knots_v, p, q, inv_u, inv_v)
    cu, cv = coef_u[spans[:, 0]], coef_v[spans[:, 1]]  # (C, p+1, p+1), (C, q+1, q+1)
    ia = np.add.outer(np.arange(p + 1), np.arange(p + 1))
    ib = np.add.outer(np.arange(q + 1), np.arange(q + 1))
    hankel = mom[:, ia[:, :, None, None], ib[None, None, :, :]]  # (C, a, a', b, b')
    blocks = np.einsum("nar,nAR,nbc,nBC,naAbB->nrcRC", cu, cu, cv, cv, hankel,
                       optimize=True)
    rhs_blocks = np.einsum("nar,nbc,nabd->nrcd", cu, cv, xm, optimize=True)
    nu = n_basis(knots_u, p, periodic_u)
    nv = n_basis(knots_v, q)
    iu = spans[:, :1] + np.arange(p + 1)
    if periodic_u:
        iu %= nu
    idx = (iu[:, :, None] * nv + (spans[:, 1:] + np.arange(q + 1))[:, None, :])
    idx = idx.reshape(len(spans), -1)
    nloc = idx.shape[1]
    k = nu * nv
    gram = sparse.coo_array((blocks.ravel(), (np.repeat(idx, nloc, axis=1).ravel(),
                                              np.tile(idx, (1, nloc)).ravel())),
                            shape=(k, k)).tocsr()
    rhs = np.zeros((k, values.shape[1]))
    np.add.at(rhs, idx, rhs_blocks.reshape(len(spans), nloc, -1))
    return gram, rhs


def _fold(n: int, periodic: bool) -> IntArray:
    """Position of index i in the order 0, n-1, 1, n-2, ...: periodic neighbours stay near."""
    if not periodic:
        return np.arange(n)
    seq = np.empty(n, dtype=np.intp)
    seq[0::2] = np.arange((n + 1) // 2)
    seq[1::2] = n - 1 - np.arange(n // 2)
    pos = np.empty(n, dtype=np.intp)
    pos[seq] = np.arange(n)
    return pos


def _band_order(gram: sparse.csr_array, nu: int, nv: int, periodic_u: bool) -> IntArray:
    """Position of every unknown in an order that makes the normal matrix banded.

    The u index is folded when periodic (:func:`_fold`), then either u or v runs
    fastest, whichever gives the narrower band (about ``2 p nv`` or ``q nu``).
    """
    fu = _fold(nu, periodic_u)
    i, j = np.divmod(np.arange(nu * nv), nv)
    coo = gram.tocoo()
    orders = (fu[i] * nv + j, j * nu + fu[i])
    widths = [int(np.abs(pos[coo.row] - pos[coo.col]).max(initial=0)) for pos in orders]
    return orders[int(np.argmin(widths))]


def _structure(rules: RowRules) -> tuple[str, str]:
    """What a pair of row rules does to the unknowns, whatever the fixed values."""
    bottom, top = (str(r) if r in ("free", "shared") else "fixed" for r in rules)
    return bottom, top


def _reduced_solve(gram: sparse.csr_array, rhs: FloatArray, pos: IntArray, nu: int, nv: int,
                   rules: Sequence[RowRules], n_points: int, what: str) -> FloatArray:
    """Solve channels of one row-rule structure, by index selection and banded Cholesky.

    ``rhs`` (K, m) holds the m channels, ``rules`` their rules (the same rows fixed or
    shared, fixed values may differ). Fixed rows leave the unknowns and move to the
    right-hand side; a shared row becomes one unknown bordering the banded system,
    eliminated by its Schur complement. One factorisation serves all m channels.
    Returns the full control values, (K, m).
    """
    k = nu * nv
    m = rhs.shape[1]
    c0 = np.zeros((k, m))
    kind = np.zeros(k, dtype=np.int8)  # 0 free, 1 fixed, 2 shared
    for end, row in enumerate((0, nv - 1)):
        idx = np.arange(nu) * nv + row
        for ch, rule in enumerate(rules):
            if rule[end] not in ("free", "shared"):
                kind[idx] = 1
                c0[idx, ch] = float(rule[end])
            elif rule[end] == "shared":
                kind[idx] = 2
    free = np.flatnonzero(kind == 0)
    free = free[np.argsort(pos[free])]
    sh = kind == 2
    has_shared = bool(sh.any())
    n_unknown = len(free) + has_shared
    if n_unknown > n_points:
        raise FitError(f"{n_unknown} control values per channel need at least as many "
                       f"points; got {n_points}. Use fewer control points.")
    new = np.full(k, -1)
    new[free] = np.arange(len(free))
    coo = gram.tocoo()
    r, c, val = coo.row, coo.col, coo.data
    b = rhs - gram @ c0
    nr, nc = new[r], new[c]
    low = (nr >= 0) & (nc >= 0) & (nr >= nc)
    width = int((nr[low] - nc[low]).max(initial=0))
    band = np.zeros((width + 1, len(free)))
    np.add.at(band, (nr[low] - nc[low], nc[low]), val[low])
    try:
        factor = (scipy.linalg.cholesky_banded(band, lower=True, check_finite=False), True)
        bf = b[free]
        if not has_shared:
            sol = scipy.linalg.cho_solve_banded(factor, bf, check_finite=False)
        else:
            border = np.zeros(len(free))
            to_free = sh[r] & (nc >= 0)
            np.add.at(border, nc[to_free], val[to_free])
            corner = float(val[sh[r] & sh[c]].sum())
            both = scipy.linalg.cho_solve_banded(factor, np.column_stack([bf, border]),
                                                 check_finite=False)
            schur = corner - border @ both[:, m]
            if not schur > 1e-12 * max(corner, 1e-300):
                raise np.linalg.LinAlgError(what)
            shared = (b[sh].sum(axis=0) - border @ both[:, :m]) / schur  # (m,)
            sol = both[:, :m] - np.outer(both[:, m], shared)
            c0[sh] = shared
    except np.linalg.LinAlgError:
        raise FitError(
            f"the {what} least-squares system is singular: some control points have no data "
            "near them (an empty knot span, e.g. no points near the apex or in an angular "
            "gap). Use fewer control points, or a smoothing weight > 0 to bridge the gap."
        ) from None
    c0[free] = sol
    return c0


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
    gram, rhs = _normal_equations(u, v, values, knots_u, knots_v, p, q, periodic_u)
    gram /= n
    rhs /= n
    if smoothing > 0:
        gram = sparse.csr_array(gram + smoothing * roughness_matrix(nu, nv, periodic_u))
    pos = _band_order(gram, nu, nv, periodic_u)
    out = np.empty((nu * nv, values.shape[1]))
    groups: dict[tuple[str, str], list[int]] = {}
    for ch, rules in enumerate(pole):
        groups.setdefault(_structure(rules), []).append(ch)
    for chans in groups.values():
        name = "channel-" + "/".join(map(str, chans))
        out[:, chans] = _reduced_solve(gram, rhs[:, chans], pos, nu, nv,
                                       [pole[ch] for ch in chans], n, name)
    return out.reshape(nu, nv, values.shape[1])
