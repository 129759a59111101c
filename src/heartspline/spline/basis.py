r"""B-spline basis functions and sparse design matrices, vectorised over points.

Every routine works on the *local* basis: at a parameter ``x`` in knot span
``[t_s, t_{s+1})`` exactly ``k + 1`` basis functions, ``N_{s-k} .. N_s``, are non-zero.
:func:`local_basis` returns the index of the first of them and their values (or
derivatives) for all points at once; loops run over the degree only, never over points.
The values are those of the Cox-de Boor recursion (the paper's eq. 2), computed by the
triangular scheme of Piegl & Tiller (algorithm A2.2), which is exact and stable.

Why not ``scipy.interpolate.BSpline.design_matrix`` directly: it gives the same matrix
(the tests hold the two to 1e-14), but costs about 0.35 s per 10^6 points on this
machine, which alone would break the fitting budget; the local form below takes about
0.1 s and also yields derivatives and the span indices that the fast normal-equation
assembly needs.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy import sparse

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import InputError

__all__ = ["basis_values", "design_matrix", "find_spans", "in_domain", "local_basis",
           "span_polynomials", "uniform_domain", "wrap_unit"]


def uniform_domain(knots: FloatArray, degree: int) -> tuple[float, float] | None:
    """``(start, length)`` of the base domain when its knots are uniformly spaced, else None.

    Uniform means every domain span is non-empty and the spans agree to 1e-12 of the
    domain: the default clamped and periodic vectors, whose spans are found by division.
    """
    n = len(knots) - degree - 1
    lo, hi = float(knots[degree]), float(knots[n])
    steps = np.diff(knots[degree:n + 1])
    if len(steps) and steps.min() > 0 and steps.max() - steps.min() <= 1e-12 * (hi - lo):
        return lo, hi - lo
    return None


#: Most cells of a span table (uneven knots with a span shorter than 2 / this of the
#: domain are searched instead).
_MAX_TABLE_CELLS = 1 << 16


def _span_table(knots: FloatArray, degree: int) -> tuple[FloatArray, IntArray] | None:
    """Domain knots and, on a uniform grid of cells over the domain, the span at each start.

    Every cell is at most half the shortest span wide, so a parameter lies in the span
    at its cell's start or in the next one (or, by rounding at a cell's edge, the one
    before). None where a span is empty or too short for :data:`_MAX_TABLE_CELLS`.
    """
    n = len(knots) - degree - 1
    breaks = np.asarray(knots[degree:n + 1], dtype=float)
    length = float(breaks[-1] - breaks[0])
    shortest = float(np.diff(breaks).min()) if len(breaks) > 1 else 0.0
    if shortest <= 0.0 or length / shortest > _MAX_TABLE_CELLS / 2:
        return None
    cells = int(np.ceil(2.0 * length / shortest))
    starts = breaks[0] + length * np.arange(cells) / cells
    first = np.clip(np.searchsorted(breaks, starts, side="right") - 1, 0, len(breaks) - 2)
    return breaks, first


def _spans_by_table(x: FloatArray, breaks: FloatArray, first: IntArray) -> IntArray:
    """Spans (counted from the domain's first) of ``x``: the cell's, then two comparisons."""
    cell = np.subtract(x, breaks[0])
    cell *= len(first) / (breaks[-1] - breaks[0])
    span = np.floor(cell, out=cell).astype(np.intp)
    np.clip(span, 0, len(first) - 1, out=span)
    np.take(first, span, out=span)
    span += x >= np.take(breaks, span + 1, mode="clip")
    span -= x < np.take(breaks, span, mode="clip")
    return span


def find_spans(x: FloatArray, knots: FloatArray, degree: int) -> IntArray:
    """Knot-span index ``s`` with ``t[s] <= x < t[s+1]``, clipped to the base domain.

    The right end of the domain belongs to the last non-empty span, so that x = 1
    evaluates the closed interval. Uniformly spaced domain knots (the default clamped
    and periodic vectors) are located by division instead of a search; a parameter
    within rounding of a knot may then land in the span on its left, where every basis
    function below degree k has the same value. Uneven knots (data-placed, refined) are
    located through a table of cells half the shortest span wide and two comparisons,
    exactly as the search would; empty spans (repeated knots) fall back to the search.
    """
    n = len(knots) - degree - 1
    domain = uniform_domain(knots, degree)
    if domain is not None:
        span = np.floor((x - domain[0]) * ((n - degree) / domain[1])).astype(np.intp) + degree
    elif (table := _span_table(knots, degree)) is not None:
        span = _spans_by_table(np.asarray(x, dtype=float), *table) + degree
    else:
        span = np.searchsorted(knots, x, side="right") - 1
    np.clip(span, degree, n - 1, out=span)
    return span


def _values(x: FloatArray, knots: FloatArray, degree: int, span: IntArray) -> list[FloatArray]:
    """Non-zero basis values of one degree at the given spans, as k + 1 columns."""
    m = len(x)
    left = [x - knots[span + 1 - j] for j in range(1, degree + 1)]
    right = [knots[span + j] - x for j in range(1, degree + 1)]
    cols: list[FloatArray] = [np.ones(m)]
    for j in range(1, degree + 1):
        saved: FloatArray | float = 0.0
        new: list[FloatArray] = []
        for r in range(j):
            # den = t[s+r+1] - t[s-j+r+1] >= t[s+1] - t[s] > 0 on a non-empty span
            tmp = cols[r] / (right[r] + left[j - r - 1])
            new.append(saved + right[r] * tmp)
            saved = left[j - r - 1] * tmp
        new.append(np.asarray(saved))
        cols = new
    return cols


def basis_values(x: FloatArray, knots: FloatArray, degree: int, span: IntArray) -> FloatArray:
    """Values (N, k + 1) of the non-zero basis functions at known spans (trusted path).

    For callers that already hold the spans of :func:`find_spans` and parameters known
    to lie in the domain (no checks are made): the fast path of the fitting.
    """
    return np.stack(_values(x, knots, degree, span), axis=1)


def span_polynomials(knots: FloatArray, degree: int) -> tuple[FloatArray, FloatArray]:
    r"""Power-form coefficients of the non-zero basis functions on every knot span.

    On span ``s`` (``t[s] <= x < t[s+1]``) with local coordinate
    :math:`\tau = (x - t_s) / (t_{s+1} - t_s) \in [0, 1]`,
    :math:`N_{s-k+r}(x) = \sum_a C[s-k, a, r] \tau^a`: each function is a polynomial of
    degree ``k``, found by interpolating its values (:func:`basis_values`) at ``k + 1``
    equispaced nodes of the span (exact up to rounding, ~1e-15 for k <= 5).

    Parameters
    ----------
    knots : ndarray, shape (n + k + 1,)
        Non-decreasing knot vector (clamped, or periodic extended).
    degree : int
        Degree ``k``.

    Returns
    -------
    inv_width : ndarray, shape (n - k,)
        ``1 / (t[s+1] - t[s])`` for the spans ``s = k .. n - 1`` (0 on an empty span).
    coef : ndarray, shape (n - k, k + 1, k + 1)
        ``coef[s - k, a, r]``; zero on an empty span (no parameter falls there).
    """
    k = int(degree)
    n = len(knots) - k - 1
    span = np.arange(k, n)
    width = knots[span + 1] - knots[span]
    full = width > 0
    inv = np.divide(1.0, width, out=np.zeros(len(span)), where=full)
    nodes = np.linspace(0.0, 1.0, k + 1) if k else np.zeros(1)
    x = knots[span[full]][:, None] + width[full][:, None] * nodes  # (spans, k + 1)
    vals = basis_values(x.ravel(), knots, k, np.repeat(span[full], k + 1))
    vander = np.vander(nodes, k + 1, increasing=True)  # (node, power)
    coef = np.zeros((len(span), k + 1, k + 1))
    coef[full] = np.linalg.solve(vander, vals.reshape(-1, k + 1, k + 1))
    return inv, coef


def _lift(cols: list[FloatArray], knots: FloatArray, j: int, span: IntArray) -> list[FloatArray]:
    """Differentiate: degree j-1 local coefficients -> derivative of the degree-j basis.

    Uses :math:`N'_{i,j} = j (N_{i,j-1}/(t_{i+j}-t_i) - N_{i+1,j-1}/(t_{i+j+1}-t_{i+1}))`.
    """
    out: list[FloatArray] = []
    m = len(span)
    zero = np.zeros(m)
    for r in range(j + 1):
        i = span - j + r
        term = zero.copy()
        if r > 0:
            d = knots[i + j] - knots[i]
            term += np.divide(cols[r - 1], d, out=np.zeros(m), where=d != 0.0)
        if r < j:
            d = knots[i + j + 1] - knots[i + 1]
            term -= np.divide(cols[r], d, out=np.zeros(m), where=d != 0.0)
        out.append(j * term)
    return out


def wrap_unit(x: FloatArray) -> FloatArray:
    """``numpy.mod(x, 1.0)``: periodic parameters into [0, 1), x itself where already there.

    ``x - floor(x)`` is the same single rounding of the same number as numpy's remainder,
    at a fraction of its cost; parameters already in [0, 1) (the usual case) are passed
    through without one.
    """
    if x.size and not (x.min() >= 0.0 and x.max() < 1.0):  # also NaN: left to the checks
        return np.asarray(x - np.floor(x))
    return x


def in_domain(x: FloatArray, knots: FloatArray, degree: int) -> FloatArray:
    """Parameters clipped to the base domain ``[t[k], t[-k-1]]``; refuse others.

    Values within 1e-12 (relative to the domain's length) outside it are rounding and
    are clipped; anything further out, NaN or inf raises :class:`InputError`.
    """
    k = int(degree)
    lo, hi = knots[k], knots[len(knots) - k - 1]
    tol = 1e-12 * max(1.0, hi - lo)
    if not x.size:
        return x
    x_lo, x_hi = x.min(), x.max()  # NaN anywhere makes both NaN, and fails the test
    if not (x_lo >= lo - tol and x_hi <= hi + tol):
        finite = x[np.isfinite(x)]
        found = (f"values in [{finite.min():g}, {finite.max():g}]" if finite.size
                 else "no finite value")
        raise InputError(f"parameters must lie in the spline's domain [{lo:g}, {hi:g}]; got "
                         f"{found}" + (" and NaN or inf" if finite.size < x.size else ""))
    return np.asarray(np.clip(x, lo, hi)) if x_lo < lo or x_hi > hi else x


def local_basis(x: ArrayLike, knots: ArrayLike, degree: int,
                deriv: int = 0) -> tuple[IntArray, FloatArray]:
    """Indices and values of the non-zero basis functions (or their derivatives).

    Parameters
    ----------
    x : array_like, shape (N,)
        Parameters inside the base domain ``[t[k], t[-k-1]]``.
    knots : array_like, shape (n + k + 1,)
        Non-decreasing knot vector (clamped, or the extended vector of a periodic
        spline; see :mod:`heartspline.spline.knots`).
    degree : int
        Degree ``k``.
    deriv : int, optional
        Order of the derivative (0 = values). Derivatives above ``k`` are zero.

    Returns
    -------
    first : ndarray of int, shape (N,)
        Index of the first non-zero basis function, ``span - k`` (unwrapped).
    values : ndarray, shape (N, k + 1)
        ``values[p, r]`` is the ``deriv``-th derivative of ``N_{first[p] + r, k}`` at
        ``x[p]``.
    """
    t = np.asarray(knots, dtype=float)
    xx = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
    k = int(degree)
    if len(t) < 2 * k + 2:
        raise InputError(f"a degree-{k} knot vector needs at least {2 * k + 2} knots; got "
                         f"{len(t)}")
    xx = in_domain(xx, t, k)
    span = find_spans(xx, t, k)
    if deriv > k:
        return span - k, np.zeros((len(xx), k + 1))
    cols = _values(xx, t, k - deriv, span)
    for j in range(k - deriv + 1, k + 1):
        cols = _lift(cols, t, j, span)
    return span - k, np.stack(cols, axis=1)


def design_matrix(x: ArrayLike, knots: ArrayLike, degree: int, *, deriv: int = 0,
                  periodic: bool = False) -> sparse.csr_array:
    """Sparse B-spline design (collocation) matrix ``B[p, i] = N_i^{(deriv)}(x_p)``.

    Parameters
    ----------
    x : array_like, shape (N,)
        Parameters in the base domain; for a periodic spline any real value, taken
        modulo the period.
    knots : array_like
        Clamped knots, shape (n + k + 1,), or periodic extended knots, shape
        (n + 2k + 1,).
    degree : int
        Degree ``k``.
    deriv : int, optional
        Derivative order.
    periodic : bool, optional
        Wrap basis function ``j`` onto column ``j mod n``.

    Returns
    -------
    scipy.sparse.csr_array, shape (N, n)
        ``k + 1`` stored entries per row.
    """
    t = np.asarray(knots, dtype=float)
    xx = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
    k = int(degree)
    if periodic:
        lo, hi = t[k], t[len(t) - k - 1]
        xx = lo + np.mod(xx - lo, hi - lo)
    first, vals = local_basis(xx, t, k, deriv)
    n_ext = len(t) - k - 1
    n = n_ext - k if periodic else n_ext
    idx = first[:, None] + np.arange(k + 1)
    if periodic:
        idx %= n
    indptr = np.arange(0, (k + 1) * len(xx) + 1, k + 1)
    mat = sparse.csr_array((vals.ravel(), idx.ravel(), indptr), shape=(len(xx), n))
    if periodic:
        mat.sum_duplicates()
    return mat
