r"""Separable least-squares fits of gridded data: one 1-D solve per direction.

Data on a tensor grid (one u per angle, one v per slice) need no normal equations over
the whole net: the design matrix is the Kronecker product of two small 1-D bases, so the
tensor problem separates into a fit along v of every data row and one along u of every
result (:func:`fit_grid`). Pole rules as in :mod:`heartspline.fitting.lsq`. Global
interpolation of a grid separates the same way into two square collocation systems
(:func:`interpolate_net`), banded in a clamped direction and cyclic in a periodic one,
each factorised once per sites and knots: block LU of the band for a long direction
(:class:`_BandedInverse`), the inverse for a short one (banded LU per call beyond
:data:`DENSE_SITES` clamped sites).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg

from heartspline._threads import blas_threads_limited
from heartspline._typing import FloatArray
from heartspline.errors import FitError
from heartspline.fitting.lsq import PoleRule, RowRules
from heartspline.spline.basis import basis_values, find_spans
from heartspline.spline.knots import n_basis

__all__ = ["BLOCK_ROWS", "DENSE_SITES", "fit_grid", "fit_grid_unlimited", "interpolate_net",
           "interpolate_rows"]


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


def _frozen(a: FloatArray) -> FloatArray:
    a.flags.writeable = False
    return a


@lru_cache(maxsize=32)
def _u_solver(u: bytes, knots: bytes, degree: int, periodic: bool) -> FloatArray:
    """Pseudo-inverse (n, M) of the u basis at the grid's angles, once per grid and knots."""
    bu = _dense_basis(np.frombuffer(u), np.frombuffer(knots), degree, periodic)
    if bu.shape[0] < bu.shape[1]:
        raise FitError(f"a control net of {bu.shape[1]} columns around needs at least as "
                       f"many grid angles; got {bu.shape[0]}")
    _require_support(bu, "u")
    # well conditioned: every u span holds data
    return _frozen(np.asarray(np.linalg.pinv(bu), dtype=float))


@dataclass(frozen=True)
class _VSolver:
    r"""One channel's fit along v as linear maps of its data rows (see :func:`fit_grid`).

    The channel's rows ``X`` (M_u, M_v) give ``Y = X A^T + \sum_c r_c H_c - a G`` (M_u,
    n_free): ``A`` the data part of :math:`B_1^+`, ``H_c`` the (row-constant) effect of
    a row fixed to ``r_c``, and the shared pole value ``a = \bar x \cdot w + \sum_c r_c
    s_c`` taken off with ``G = B_1^+ b_0``.
    """

    free: np.ndarray          # (nv,) bool: columns solved for
    free_cols: slice          # the same columns (all but the end rows that a rule fixes)
    fixed: tuple[int, ...]    # columns fixed to a value (the rule's)
    shared: int | None        # the column tied to one shared value, if any
    a: FloatArray             # (n_free, Mv)
    h: FloatArray             # (len(fixed), n_free)
    w: FloatArray | None      # (Mv,) weights of the mean data row in the shared value
    s: FloatArray | None      # (len(fixed),) effect of the fixed values on it
    g: FloatArray | None      # (n_free,)


@lru_cache(maxsize=64)
def _v_solver(v: bytes, knots: bytes, degree: int, scale: float,
              shape: tuple[str, str], nv_check: bool) -> _VSolver:
    r"""Factorise one channel's v problem, once per slice heights, knots and row rules.

    ``shape`` gives the kind of each end rule (``"free"``, ``"shared"`` or ``"value"``);
    ``scale`` is :math:`\sqrt{\lambda M_v n_u}`; ``nv_check`` asks for the support test
    (no smoothing).
    """
    bv = _dense_basis(np.frombuffer(v), np.frombuffer(knots), degree, False)
    mv, nv = bv.shape
    if mv < nv:
        # fewer slices than control rows: the v-penalty alone would shape the rows
        raise FitError(f"a control net of {nv} rows along needs at least as many grid "
                       f"slices; got {mv}")
    penalty = scale * np.diff(np.eye(nv), n=2, axis=0)  # (nv - 2, nv)
    stacked = np.vstack([bv, penalty])
    free = np.ones(nv, dtype=bool)
    fixed: list[int] = []
    shared = None
    for col, kind in ((0, shape[0]), (nv - 1, shape[1])):
        if kind == "free":
            continue
        free[col] = False
        if kind == "shared":
            shared = col
        else:
            fixed.append(col)
    if nv_check:
        used = free.copy()
        if shared is not None:
            used[shared] = True
        _require_support(bv[:, used], "v")
    pinv = _pinv(stacked[:, free])  # (n_free, Mv + nv - 2)
    # a fixed row r_c moves -r_c S[:, c] to the data side, the same in every data row
    h = -(stacked[:, fixed].T @ pinv.T) if fixed else np.zeros((0, int(free.sum())))
    w = s = g = None
    if shared is not None:
        b0 = stacked[:, shared]
        qb0 = b0 - stacked[:, free] @ (pinv @ b0)
        den = float(b0 @ qb0)
        if den <= 1e-12 * float(b0 @ b0):
            raise FitError("no data near the apex pole: the pole value is undetermined; "
                           "use smoothing or fewer control points in v")
        wq = qb0 / den
        w = _frozen(wq[:mv].copy())
        s = _frozen(-(stacked[:, fixed].T @ wq)) if fixed else _frozen(np.zeros(0))
        g = _frozen(pinv @ b0)
    solved = np.flatnonzero(free)  # contiguous: only the end rows are ever fixed
    cols = slice(int(solved[0]), int(solved[-1]) + 1) if len(solved) else slice(0, 0)
    return _VSolver(_frozen(free), cols, tuple(fixed),
                    shared, _frozen(pinv[:, :mv].copy()),
                    _frozen(np.ascontiguousarray(h)), w, s, g)


def _pinv(b: FloatArray) -> FloatArray:
    """Pseudo-inverse of a full-column-rank matrix by QR; refuse a rank-deficient one."""
    q, r = np.linalg.qr(b)
    d = np.abs(np.diag(r))
    if d.min(initial=np.inf) <= 1e-10 * d.max(initial=0.0):
        rank = int(np.sum(d > 1e-10 * d.max()))
        raise FitError(f"the least-squares system is rank deficient ({rank} of {b.shape[1]}): "
                       "some knot spans hold no data. Use fewer control points.")
    return np.asarray(scipy.linalg.solve_triangular(r, q.T, check_finite=False))


def _rule_kind(rule: PoleRule) -> str:
    return rule if isinstance(rule, str) else "value"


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
        As in :func:`heartspline.fitting.lsq.fit_scattered`.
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
    per data point and per control row matches ``fit_scattered``'s) has the
    normal matrix :math:`B_u^T B_u \otimes (B_v^T B_v + \lambda M_v n_u D_v^T D_v)`,
    so it separates: each data row is fitted along v (the stacked system
    :math:`[B_v; \sqrt{\lambda M_v n_u} D_v]`, by QR), then :math:`P = B_u^+ Y`. The
    penalty bridges the slices-free gap between the lowest contour and the apex pole.
    Rows fixed to a value move to the data side. A row tied to one shared value ``a``
    keeps the separation: with :math:`b_0` its (stacked) column, :math:`B_1` the free
    ones and :math:`Q = I - B_1 B_1^+`, partition of unity in u gives
    :math:`a = \bar x^T Q b_0 / (b_0^T Q b_0)` (:math:`\bar x` the mean data row).

    Every step is linear in the data, so the factorisations (the pseudo-inverses of
    :math:`B_u` and :math:`B_1`, per grid, knots and kind of row rules) are cached and a
    fit is a few small matrix products; BLAS runs in one thread.
    """
    with blas_threads_limited():
        return fit_grid_unlimited(u, v, values, knots_u, knots_v, degree, periodic_u, pole,
                                  smoothing)


def fit_grid_unlimited(u: FloatArray, v: FloatArray, values: FloatArray, knots_u: FloatArray,
                       knots_v: FloatArray, degree: tuple[int, int], periodic_u: bool,
                       pole: Sequence[RowRules], smoothing: float = 0.0) -> FloatArray:
    """:func:`fit_grid` for callers already inside a one-thread block (no limit of its own)."""
    p, q = degree
    u = np.ascontiguousarray(u, dtype=float)
    v = np.ascontiguousarray(v, dtype=float)
    _, mv, d = values.shape
    pinv_u = _u_solver(u.tobytes(), np.ascontiguousarray(knots_u, float).tobytes(), p,
                       periodic_u)
    nu = pinv_u.shape[0]
    kv = np.ascontiguousarray(knots_v, float).tobytes()
    scale = float(np.sqrt(smoothing * mv * nu))
    nv = n_basis(knots_v, q)
    out = np.empty((nu, nv, d))
    v_key = v.tobytes()
    free_cols: list[tuple[int, slice]] = []
    ys = []
    for ch, rules in enumerate(pole):
        sol = _v_solver(v_key, kv, q, scale, (_rule_kind(rules[0]), _rule_kind(rules[1])),
                        smoothing == 0)
        x = values[:, :, ch]
        y = x @ sol.a.T
        vals = np.array([float(rules[0 if c == 0 else 1]) for c in sol.fixed])
        if sol.fixed:
            y += vals @ sol.h
            for col, val in zip(sol.fixed, vals, strict=True):
                out[:, col, ch] = val
        if sol.shared is not None:
            assert sol.w is not None and sol.s is not None and sol.g is not None
            a = float(x.mean(axis=0) @ sol.w + vals @ sol.s)
            out[:, sol.shared, ch] = a
            y -= a * sol.g
        free_cols.append((ch, sol.free_cols))
        ys.append(y)
    sols = pinv_u @ np.hstack(ys)
    start = 0
    for (ch, cols), y in zip(free_cols, ys, strict=True):
        out[:, cols, ch] = sols[:, start:start + y.shape[1]]
        start += y.shape[1]
    return out


DENSE_SITES = 400
"""Largest clamped collocation system built densely and factorised once (block LU or its
inverse); beyond it, banded LU at every call."""
SCRATCH = 8192
"""Most values (64 KB) of the scratch an in-place solve by a dense inverse takes at once."""
BLOCK_ROWS = 32
"""Rows per diagonal block of :class:`_BandedInverse`: larger blocks cost more flops,
smaller ones more products (either way far less than the dense inverse's product)."""


@dataclass(frozen=True)
class _BandedInverse:
    r"""``A^-1 X`` for a (cyclic) banded collocation matrix A, many right-hand sides at once.

    The dense inverse costs :math:`N^2` per right-hand side; A has at most l + w + 1
    non-zeros a row (l below the diagonal, w above, both at most :data:`BLOCK_ROWS`). Its
    diagonal blocks of about :data:`BLOCK_ROWS` rows are eliminated in order (block LU:
    :math:`U_0 = A_{00}`, :math:`L_k = A_{k,k-1} U_{k-1}^{-1}`,
    :math:`U_k = A_{kk} - L_k A_{k-1,k}`); :math:`A_{k,k-1}` is zero but for its top-right
    l x l corner, so :math:`L_k` is zero but for its first l rows, and
    :math:`A_{k-1,k}` is zero but for its bottom-left w x w corner. A solve is then a
    product with every :math:`U_k^{-1}` and a few rows' corrections: about
    :math:`N (b + l + w)` per right-hand side for blocks of b rows, one product per
    block and step.

    A cyclic matrix (periodic u) is first rolled by ``roll`` columns, so that its band
    lies about the diagonal but for its corners, and bordered: its last s = max(l, w)
    rows and columns (which hold the corners) are eliminated through the Schur
    complement :math:`S = A_{22} - A_{21} A_{11}^{-1} A_{12}` of the banded rest
    :math:`A_{11}`.
    """

    bounds: tuple[tuple[int, int], ...]  # the blocks of A_11, [start, end)
    lower: int
    upper: int
    low: tuple[FloatArray, ...]          # L_k's first l rows, k >= 1
    up: tuple[FloatArray, ...]           # A_{k,k+1}'s bottom-left corner, (w, w), k < K - 1
    inv: tuple[FloatArray, ...]          # U_k^-1
    border: int = 0
    a21: FloatArray | None = None        # (s, N - s)
    g: FloatArray | None = None          # A_11^-1 A_12, (N - s, s)
    schur_inv: FloatArray | None = None  # S^-1, (s, s)
    roll: int = 0

    def solve(self, x: FloatArray, overwrite: bool = False) -> FloatArray:
        """``A^-1 x`` for x of shape (N, R); in x itself where ``overwrite`` (and not rolled)."""
        y = x if overwrite else np.array(x, dtype=float, order="K")
        s = self.border
        if not s:
            self._inner(y)
            return y
        assert self.a21 is not None and self.g is not None and self.schur_inv is not None
        y1 = self._inner(y[:-s])
        y[-s:] = self.schur_inv @ (y[-s:] - self.a21 @ y1)
        y1 -= self.g @ y[-s:]
        return np.roll(y, self.roll, axis=0) if self.roll else y

    def _inner(self, y: FloatArray) -> FloatArray:
        """The block LU solve of :math:`A_{11}` (the whole matrix when not bordered), in place."""
        b, lo, w = self.bounds, self.lower, self.upper
        for k in range(1, len(b)):
            start, (prev, end) = b[k][0], b[k - 1]
            y[start:start + lo] -= self.low[k - 1] @ y[prev:end]
        start, end = b[-1]
        y[start:end] = self.inv[-1] @ y[start:end]  # a block's worth of scratch at a time
        for k in range(len(b) - 2, -1, -1):
            start, end = b[k]
            y[end - w:end] -= self.up[k] @ y[end:end + w]
            y[start:end] = self.inv[k] @ y[start:end]
        return y


def _band_widths(b: FloatArray, cyclic: bool) -> tuple[int, int]:
    """Lower and upper bandwidth of a square matrix (offsets modulo its size when cyclic)."""
    rows, cols = np.nonzero(b)
    d = cols - rows
    if cyclic:
        d = (d + len(b) // 2) % len(b) - len(b) // 2
    return int(max(0, -d.min(initial=0))), int(max(0, d.max(initial=0)))


def _block_lu(a: FloatArray, lower: int, upper: int) -> _BandedInverse:
    """Block LU of a banded matrix (:class:`_BandedInverse`); LinAlgError if a block is singular."""
    n = len(a)
    size = max(BLOCK_ROWS, lower, upper, 1)
    starts = list(range(0, n, size))
    if len(starts) > 1 and n - starts[-1] < max(lower, upper):
        starts.pop()  # a last block narrower than the band joins its neighbour
    bounds = tuple(zip(starts, [*starts[1:], n], strict=True))
    low: list[FloatArray] = []
    up: list[FloatArray] = []
    inv: list[FloatArray] = []
    for k, (start, end) in enumerate(bounds):
        akk = a[start:end, start:end].copy()
        if k:
            prev, stop = bounds[k - 1]
            lk = a[start:start + lower, prev:stop] @ inv[-1]
            akk[:lower] -= lk @ a[prev:stop, start:end]
            low.append(_frozen(lk))
            up.append(_frozen(a[stop - upper:stop, start:start + upper].copy()))
        inv.append(_frozen(np.asarray(np.linalg.inv(akk), dtype=float)))
    return _BandedInverse(bounds, lower, upper, tuple(low), tuple(up), tuple(inv))


def _banded_inverse(b: FloatArray, degree: int, periodic: bool) -> _BandedInverse | None:
    """:class:`_BandedInverse` of a square collocation matrix, or None where it does not pay.

    None where the matrix is small (at most four blocks: there the dense product is as
    fast), where its band is wider than a block (a cyclic one whose rows do not follow
    its columns), or where the elimination, which pivots within blocks only, does not
    reproduce seeded right-hand sides to 1e-12: the dense inverse serves then.
    """
    n = len(b)
    if n <= 4 * BLOCK_ROWS:
        return None
    roll = 0
    if periodic:  # roll the columns so that row 0's support centres on the diagonal
        cols = np.flatnonzero(b[0])
        start = int(cols[np.argmax(np.diff(cols, append=cols[0] + n))] + 1) % n \
            if cols[-1] - cols[0] > degree else int(cols[0])  # the support's first column
        roll = (start + degree // 2) % n
        b = np.roll(b, -roll, axis=1)
    lower, upper = _band_widths(b, periodic)
    s = max(lower, upper) if periodic else 0
    if max(lower, upper) > BLOCK_ROWS:
        return None
    try:
        inner = _block_lu(b[:n - s, :n - s], lower, upper)
        if s:
            a21 = b[n - s:, :n - s].copy()
            g = inner.solve(b[:n - s, n - s:])
            schur = np.asarray(np.linalg.inv(b[n - s:, n - s:] - a21 @ g), dtype=float)
            inner = _BandedInverse(inner.bounds, lower, upper, inner.low, inner.up, inner.inv,
                                   s, _frozen(a21), _frozen(g), _frozen(schur), roll)
    except np.linalg.LinAlgError:
        return None
    rhs = np.random.default_rng(0).uniform(-1.0, 1.0, (n, 4))
    if not np.abs(np.roll(b, roll, axis=1) @ inner.solve(rhs) - rhs).max() <= 1e-12:
        return None
    return inner


@lru_cache(maxsize=32)
def _collocation_solver(x: bytes, knots: bytes, degree: int, periodic: bool
                        ) -> _BandedInverse | FloatArray:
    """A collocation system's solver, once per sites and knots: banded, else its inverse.

    Raises ``numpy.linalg.LinAlgError`` when the matrix is singular (repeated sites).
    """
    b = _dense_basis(np.frombuffer(x), np.frombuffer(knots), degree, periodic)
    banded = _banded_inverse(b, degree, periodic)
    if banded is not None:
        return banded
    return _frozen(np.asarray(np.linalg.inv(b), dtype=float))


def _banded_solve(x: FloatArray, knots: FloatArray, degree: int, rhs: FloatArray
                  ) -> FloatArray:
    """Solve the clamped collocation system ``B c = rhs`` (B banded, (M, M)) by banded LU."""
    span = find_spans(x, knots, degree)
    vals = basis_values(x, knots, degree, span)
    rows = np.arange(len(x))[:, None]
    cols = span[:, None] - degree + np.arange(degree + 1)
    lower = int(np.max(rows - cols))
    upper = int(np.max(cols - rows))
    ab = np.zeros((lower + upper + 1, len(x)))
    ab[upper + rows - cols, cols] = vals
    return np.asarray(scipy.linalg.solve_banded((lower, upper), ab, rhs, overwrite_b=True,
                                                check_finite=False))


def interpolate_net(u: FloatArray, v: FloatArray, values: FloatArray, knots_u: FloatArray,
                    knots_v: FloatArray, degree: tuple[int, int], periodic_u: bool
                    ) -> FloatArray:
    """Control net of the surface through every grid value: ``B_u P B_v^T = X``.

    Parameters
    ----------
    u : ndarray, shape (n,)
        Sites in u, inside the domain (modulo 1 when periodic).
    v : ndarray, shape (m,)
        Sites in v, increasing.
    values : ndarray, shape (n, m, d)
    knots_u, knots_v : ndarray
        Knots with n (periodic extended when ``periodic_u``) and m basis functions.
    degree : (int, int)
    periodic_u : bool

    Returns
    -------
    ndarray, shape (n, m, d)

    Notes
    -----
    Solved one direction at a time, along v then along u, every channel at once (the
    values laid out angle, channel, slice): each direction by the block LU of its banded
    collocation matrix (:class:`_BandedInverse`), or for a short one (at most
    4 x :data:`BLOCK_ROWS` sites) by the product with its inverse; both cached per
    sites and knots; both in place where the values are the caller's scratch
    (:func:`interpolate_rows`). Banded LU of one right-hand side (of n d or m d) after
    another would run at a small fraction of the processor's speed (0.7 ms against
    0.25 ms for 201 slices by 300 columns). A clamped direction of more than
    :data:`DENSE_SITES` sites is solved by banded LU. Small dense work only, in one BLAS
    thread.

    Raises
    ------
    numpy.linalg.LinAlgError
        A collocation matrix is singular (repeated sites).
    """
    rows = np.array(np.asarray(values, dtype=float).transpose(0, 2, 1), order="C")
    with blas_threads_limited():
        return np.ascontiguousarray(interpolate_rows(u, v, rows, knots_u, knots_v, degree,
                                                     periodic_u))


def interpolate_rows(u: FloatArray, v: FloatArray, rows: FloatArray, knots_u: FloatArray,
                     knots_v: FloatArray, degree: tuple[int, int], periodic_u: bool
                     ) -> FloatArray:
    """:func:`interpolate_net` of values laid out (n, d, m), C-ordered; ``rows`` is overwritten.

    For callers that build the values in that layout themselves and run it inside their
    own one-thread block (:func:`heartspline.fitting.paper.interpolate_grid`): no copy
    of the values is made. Returns the net, shape (n, m, d), as a view of that layout
    (:func:`~heartspline.fitting.channels.assemble_model` lays it out in one copy).
    """
    p, q = degree
    n, d, m = rows.shape
    # along v: every data row of every channel at once, X B_v^-T
    along = _solve_collocation(v, knots_v, q, False, rows.reshape(n * d, m), right=True,
                               overwrite=True)
    # along u: every column of every channel at once, B_u^-1 Y
    across = _solve_collocation(u, knots_u, p, periodic_u, along.reshape(n, d * m),
                                overwrite=True)
    return np.asarray(across.reshape(n, d, m).transpose(0, 2, 1))


def _solve_collocation(x: FloatArray, knots: FloatArray, degree: int, periodic: bool,
                       rhs: FloatArray, right: bool = False, overwrite: bool = False
                       ) -> FloatArray:
    """``B^-1 rhs`` (rhs (len(x), k)), or ``rhs B^-T`` (rhs (k, len(x))) when ``right``.

    B is the collocation matrix of the sites x (cyclic banded when periodic): by its
    cached :class:`_BandedInverse` (or inverse, where that does not pay) up to
    :data:`DENSE_SITES` sites (and always when periodic), else by banded LU.
    ``overwrite``: rhs may be overwritten (the result may then be rhs itself).
    """
    if periodic or len(x) <= DENSE_SITES:
        solver = _collocation_solver(np.ascontiguousarray(x, float).tobytes(),
                                     np.ascontiguousarray(knots, float).tobytes(), degree,
                                     periodic)
        if isinstance(solver, _BandedInverse):
            return solver.solve(rhs.T, overwrite).T if right else solver.solve(rhs, overwrite)
        if overwrite and not right and rhs.flags.c_contiguous:
            # in place, a block of columns at a time: scratch of at most SCRATCH values
            step = max(1, SCRATCH // len(x))
            for start in range(0, rhs.shape[1], step):
                rhs[:, start:start + step] = solver @ rhs[:, start:start + step]
            return rhs
        return np.asarray(rhs @ solver.T if right else solver @ rhs)
    if right:
        return np.ascontiguousarray(_banded_solve(x, knots, degree, rhs.T).T)
    return _banded_solve(x, knots, degree, rhs)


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
