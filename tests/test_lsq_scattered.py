"""The scattered least-squares solver against a naive dense reference.

The reference forms the N x K design matrix (``design_matrix``, itself held to scipy at
1e-14 in ``test_spline_basis.py``), the dense penalty and the row rules as an explicit
K x K' map ``c = T c' + c0``, and solves the dense normal equations: what the moment
assembly, the banded ordering and the index-selection constraints must reproduce.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import sparse
from scipy.sparse.linalg import spsolve

from heartspline.errors import FitError
from heartspline.fitting.lsq import fit_scattered, roughness_matrix
from heartspline.fitting.prepare import knots_for
from heartspline.spline.basis import design_matrix, find_spans, span_polynomials


def _reference(u, v, x, ku, kv, deg, periodic, pole, smoothing):
    p, q = deg
    bu = design_matrix(u, ku, p, periodic=periodic).toarray()
    bv = design_matrix(v, kv, q).toarray()
    nu, nv = bu.shape[1], bv.shape[1]
    b = (bu[:, :, None] * bv[:, None, :]).reshape(len(u), -1)
    gram = b.T @ b / len(u) + smoothing * roughness_matrix(nu, nv, periodic).toarray()
    rhs = b.T @ x / len(u)
    out = np.empty((nu * nv, x.shape[1]))
    for ch, rules in enumerate(pole):
        cols, c0, drop = [], np.zeros(nu * nv), []
        for row, rule in zip((0, nv - 1), rules, strict=True):
            idx = np.arange(nu) * nv + row
            if rule == "free":
                continue
            drop.extend(idx)
            if rule == "shared":
                cols.append(np.isin(np.arange(nu * nv), idx).astype(float))
            else:
                c0[idx] = rule
        keep = np.setdiff1d(np.arange(nu * nv), drop)
        t = np.column_stack([np.eye(nu * nv)[:, keep], *cols])
        sol = np.linalg.solve(t.T @ gram @ t, t.T @ (rhs[:, ch] - gram @ c0))
        out[:, ch] = t @ sol + c0
    return out.reshape(nu, nv, -1)


def _data(n, seed=0):
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(0, 1, n), rng.uniform(0, 1, n) ** 0.7
    x = np.column_stack([np.sin(6 * u) + v, v ** 2, np.cos(3 * v) + u])
    return u, v, x + rng.normal(0, 0.1, x.shape)


CLOSED = (("shared", "free"), (0.0, "free"), (-1.0, 0.5))


@pytest.mark.parametrize(("n_ctrl", "deg", "periodic", "smoothing"), [
    ((16, 12), (3, 3), True, 1e-6),
    ((16, 12), (3, 3), True, 0.0),
    ((9, 7), (2, 3), True, 1e-4),
    ((7, 5), (1, 1), True, 1e-3),
    ((8, 6), (3, 2), False, 0.0),
    ((30, 20), (3, 3), True, 1e-6),
])
def test_matches_the_dense_design_matrix_solve(n_ctrl, deg, periodic, smoothing) -> None:
    u, v, x = _data(20_000)
    ku, kv = knots_for(n_ctrl, deg, periodic)
    pole = CLOSED if periodic else (("free", "free"), ("free", 2.0), (1.0, "free"))
    got = fit_scattered(u, v, x, ku, kv, deg, periodic, pole, smoothing)
    want = _reference(u, v, x, ku, kv, deg, periodic, pole, smoothing)
    assert np.abs(got - want).max() <= 1e-10 * np.abs(want).max()


def test_non_uniform_knots_and_one_channel() -> None:
    u, v, x = _data(5000, seed=1)
    ku = knots_for((10, 6), (3, 3), True)[0]
    kv = np.r_[[0.0] * 4, 0.1, 0.15, 0.5, [1.0] * 4]  # 7 functions, uneven spans
    pole = ((0.0, "free"),)
    got = fit_scattered(u, v, x[:, :1], ku, kv, (3, 3), True, pole, 1e-5)
    want = _reference(u, v, x[:, :1], ku, kv, (3, 3), True, pole, 1e-5)
    assert np.abs(got - want).max() <= 1e-10 * np.abs(want).max()


def test_span_polynomials_reproduce_the_basis() -> None:
    kv = np.r_[[0.0] * 4, 0.1, 0.1, 0.5, [1.0] * 4]  # a double knot: one empty span
    inv, coef = span_polynomials(kv, 3)
    assert inv[1] == 0.0 and not coef[1].any()
    x = np.linspace(0, 1, 501)
    dm = design_matrix(x, kv, 3).toarray()
    span = np.searchsorted(kv, x, side="right") - 1
    span = np.clip(span, 3, len(kv) - 5)
    tau = (x - kv[span]) * inv[span - 3]
    vals = np.einsum("na,nar->nr", tau[:, None] ** np.arange(4), coef[span - 3])
    rows = np.arange(len(x))[:, None]
    assert np.abs(dm[rows, span[:, None] - 3 + np.arange(4)] - vals).max() < 1e-13


def test_large_net_is_banded_and_matches() -> None:
    # 64 x 48 = 3072 unknowns: the banded solve against a sparse direct solve of the
    # full system with the same constraints
    u, v, x = _data(60_000, seed=2)
    ku, kv = knots_for((64, 48), (3, 3), True)
    got = fit_scattered(u, v, x, ku, kv, (3, 3), True, ((0.0, "free"),) * 3, 1e-6)
    bu = design_matrix(u, ku, 3, periodic=True)
    bv = design_matrix(v, kv, 3)
    rows = np.repeat(np.arange(len(u)), 16)
    cols = (bu.indices.reshape(-1, 4)[:, :, None] * 48
            + bv.indices.reshape(-1, 4)[:, None, :]).reshape(-1)
    vals = (bu.data.reshape(-1, 4)[:, :, None] * bv.data.reshape(-1, 4)[:, None, :]).ravel()
    b = sparse.csr_array((vals, (rows, cols)), shape=(len(u), 64 * 48))
    g = (b.T @ b) / len(u) + 1e-6 * roughness_matrix(64, 48, True)
    keep = np.flatnonzero(np.arange(64 * 48) % 48 != 0)
    sol = spsolve(sparse.csc_array(g[keep][:, keep]), (b.T @ x / len(u))[keep])
    want = np.zeros((64 * 48, 3))
    want[keep] = sol
    assert np.abs(got.reshape(-1, 3) - want).max() <= 1e-9 * np.abs(want).max()


def test_empty_cells_are_refused_without_smoothing() -> None:
    u, v, x = _data(5000, seed=3)
    gap = (u > 0.2) & (u < 0.5)
    ku, kv = knots_for((16, 12), (3, 3), True)
    with pytest.raises(FitError, match="singular"):
        fit_scattered(u[~gap], v[~gap], x[~gap], ku, kv, (3, 3), True, CLOSED, 0.0)
    # the penalty bridges the gap
    net = fit_scattered(u[~gap], v[~gap], x[~gap], ku, kv, (3, 3), True, CLOSED, 1e-4)
    assert np.isfinite(net).all()


@pytest.mark.parametrize("uniform", [True, False])
def test_compiled_moments_equal_the_numpy_ones(uniform: bool,
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    from heartspline.fitting import _kernels, lsq

    if _kernels.compiled_moments() is None:
        pytest.skip("numba is not installed (pip install heartspline[fast]); numpy path only")
    u, v, x = _data(30_000, seed=4)
    ku, kv = knots_for((16, 12), (3, 3), True)
    if not uniform:  # uneven v knots (data_knots), searched in the kernel
        kv = np.r_[[0.0] * 4, 0.05, 0.1, 0.2, 0.35, 0.5, 0.62, 0.8, 0.9, [1.0] * 4]
        v[:10] = kv[3:-3]  # parameters on the knots and at both ends
    monkeypatch.setattr(lsq, "_COMPILED_MIN", 1)
    monkeypatch.setattr(lsq, "_COMPILED_MIN_CELLS", 1)
    fast = fit_scattered(u, v, x, ku, kv, (3, 3), True, CLOSED, 1e-6)
    monkeypatch.setattr(lsq, "_COMPILED_MIN", 10**12)
    slow = fit_scattered(u, v, x, ku, kv, (3, 3), True, CLOSED, 1e-6)
    assert np.abs(fast - slow).max() <= 1e-12 * np.abs(slow).max()


def _naive_moments(u, v, x, ku, kv, p, q):
    """Per-cell moments point by point (np.add.at), spans by ``find_spans``."""
    inv_u, _ = span_polynomials(ku, p)
    inv_v, _ = span_polynomials(kv, q)
    su, sv = find_spans(u, ku, p), find_spans(v, kv, q)
    tu = (u - ku[su]) * inv_u[su - p]
    tv = (v - kv[sv]) * inv_v[sv - q]
    cell = (su - p) * len(inv_v) + sv - q
    pu = tu[:, None] ** np.arange(2 * p + 1)
    pv = tv[:, None] ** np.arange(2 * q + 1)
    left = np.concatenate([pu, (pu[:, None, :p + 1] * x[:, :, None]).reshape(len(u), -1)], 1)
    mom = np.zeros((len(inv_u) * len(inv_v), left.shape[1], 2 * q + 1))
    np.add.at(mom, cell, left[:, :, None] * pv[:, None, :])
    return mom


@pytest.mark.parametrize("uniform", [True, False])
def test_moments_match_a_point_by_point_sum(uniform, monkeypatch: pytest.MonkeyPatch) -> None:
    # several chunks (the chunk is 32 points per cell at least), parameters on knots
    # and at both ends of the domain, uniform knots (spans by division) and uneven ones
    from heartspline.fitting import lsq

    monkeypatch.setattr(lsq, "_CHUNK", 1)
    monkeypatch.setattr(lsq, "_COMPILED_MIN", 10**12)
    u, v, x = _data(9000, seed=5)
    ku = knots_for((10, 6), (3, 3), True)[0]
    kv = (knots_for((10, 6), (3, 3), True)[1] if uniform
          else np.r_[[0.0] * 4, 0.1, 0.15, 0.5, [1.0] * 4])
    u[:40] = np.r_[ku[3:14], [0.0, 1.0] * 14, ku[3]][:40]
    v[40:80] = np.r_[kv[3:-3], [0.0, 1.0] * 20][:40]
    inv_u = span_polynomials(ku, 3)[0]
    inv_v = span_polynomials(kv, 3)[0]
    mom = np.zeros((len(inv_u) * len(inv_v), 7 + 12, 7))
    lsq._moments_numpy(u, v, x, ku, kv, 3, 3, inv_u, inv_v, mom)
    want = _naive_moments(u, v, x, ku, kv, 3, 3)
    assert np.abs(mom - want).max() <= 1e-12 * np.abs(want).max()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_span_table_finds_the_spans_find_spans_finds(seed: int) -> None:
    """Uneven knots: the table lookup equals the search, on and next to every knot too."""
    from heartspline.fitting.lsq import _local

    rng = np.random.default_rng(seed)
    inner = np.sort(rng.uniform(0.02, 0.98, 7))
    kv = np.r_[[0.0] * 4, inner, [1.0] * 4]
    inv = span_polynomials(kv, 3)[0]
    on = kv[3:-3]
    x = np.concatenate([rng.random(50_000), on, np.nextafter(on, -1.0), np.nextafter(on, 2.0),
                        [-1e-9, 0.0, 1.0, 1.0 + 1e-9]])
    want = np.clip(np.searchsorted(kv, x, side="right") - 1, 3, len(kv) - 5)  # the search
    span = find_spans(x, kv, 3)
    np.testing.assert_array_equal(span, want)
    np.testing.assert_array_equal(_local(x, span, kv, 3, inv), _local(x, want, kv, 3, inv))


def test_span_table_refuses_a_span_too_short_for_it() -> None:
    from heartspline.spline.basis import _span_table

    kv = np.r_[[0.0] * 4, 0.5, 0.5 + 1e-9, [1.0] * 4]
    assert _span_table(kv, 3) is None
    assert _span_table(np.r_[[0.0] * 4, 0.5, 0.5, [1.0] * 4], 3) is None
