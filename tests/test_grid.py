"""Separable grid fits and grid evaluation held to naive references at 1e-12.

The references are the previous implementations (dense pseudo-inverses and per-row
least squares for :func:`~heartspline.fitting.grid.fit_grid`; dense solves for the
interpolation) and point-by-point sums for evaluation.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pytest
import scipy.linalg

from heartspline.errors import FitError
from heartspline.fitting.grid import _dense_basis, fit_grid
from heartspline.fitting.prepare import knots_for
from heartspline.spline.knots import clamped_uniform, periodic_uniform

RULES = [("free", "free"), ("shared", "free"), (1.5, "free"), (0.0, 2.0), ("shared", 3.0),
         ("free", -1.0)]


def _ref_lstsq(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    sol, _, rank, _ = scipy.linalg.lstsq(a, b, check_finite=False, lapack_driver="gelsy")
    assert rank == a.shape[1]
    return np.asarray(sol)


def ref_fit_grid(u: np.ndarray, v: np.ndarray, values: np.ndarray, knots_u: np.ndarray,
                 knots_v: np.ndarray, degree: tuple[int, int], periodic_u: bool,
                 pole: Sequence[tuple[object, object]], smoothing: float = 0.0) -> np.ndarray:
    """The previous fit_grid, verbatim but for its refusals."""
    p, q = degree
    bu = _dense_basis(u, knots_u, p, periodic_u)
    bv = _dense_basis(v, knots_v, q, False)
    mu, mv, d = values.shape
    nu, nv = bu.shape[1], bv.shape[1]
    pinv_u = np.linalg.pinv(bu)
    penalty = np.sqrt(smoothing * mv * nu) * np.diff(np.eye(nv), n=2, axis=0)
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
                out[:, col, ch] = float(rule)  # type: ignore[arg-type]
                x -= float(rule) * stacked[None, :, col]  # type: ignore[arg-type]
        b1 = stacked[:, free]
        if shared_col is not None:
            b0 = stacked[:, shared_col]
            qb0 = b0 - b1 @ _ref_lstsq(b1, b0)
            a = float(x.mean(axis=0) @ qb0) / float(b0 @ qb0)
            out[:, shared_col, ch] = a
            x -= a * b0[None, :]
        out[:, free, ch] = pinv_u @ _ref_lstsq(b1, x.T).T
    return out


def _grid(mu: int, mv: int, periodic: bool, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    u = np.arange(mu) / mu if periodic else np.linspace(0.0, 1.0, mu)
    u = np.mod(u + rng.uniform(-0.2, 0.2, mu) / mu, 1.0) if periodic else u
    v = np.sort(rng.uniform(0.03, 1.0, mv))
    values = rng.normal(size=(mu, mv, len(RULES)))
    return u, v, values


@pytest.mark.parametrize("shape", [(25, 40), (100, 200), (17, 13)])
@pytest.mark.parametrize("periodic", [True, False])
@pytest.mark.parametrize("smoothing", [0.0, 1e-6, 0.3])
def test_fit_grid_matches_the_previous_implementation(shape: tuple[int, int], periodic: bool,
                                                      smoothing: float) -> None:
    u, v, values = _grid(*shape, periodic, seed=shape[0] + 7 * shape[1])
    ku, kv = knots_for((16, 12), (3, 3), periodic)
    if shape == (17, 13):  # a small net: at least as many angles and slices as controls
        ku = periodic_uniform(9, 2) if periodic else clamped_uniform(9, 2)
        kv = clamped_uniform(7, 3)
        deg = (2, 3)
    else:
        deg = (3, 3)
    if smoothing == 0.0:
        v = np.linspace(0.0, 1.0, shape[1])  # support near the pole without a penalty
    ref = ref_fit_grid(u, v, values, ku, kv, deg, periodic, RULES, smoothing)
    for _ in range(2):  # the second call runs on the cached factorisations
        got = fit_grid(u, v, values, ku, kv, deg, periodic, RULES, smoothing)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_fit_grid_cache_is_keyed_on_the_grid_and_unaffected_by_the_caller() -> None:
    u, v, values = _grid(25, 40, True, seed=3)
    ku, kv = knots_for((16, 12), (3, 3), True)
    first = fit_grid(u, v, values, ku, kv, (3, 3), True, RULES, 1e-6)
    first[:] = 0.0  # the caller owns its result
    v2 = v.copy()
    v2[5] += 1e-3  # another grid: another factorisation
    ref2 = ref_fit_grid(u, v2, values, ku, kv, (3, 3), True, RULES, 1e-6)
    np.testing.assert_allclose(fit_grid(u, v2, values, ku, kv, (3, 3), True, RULES, 1e-6),
                               ref2, rtol=0, atol=1e-12 * np.abs(ref2).max())
    ref = ref_fit_grid(u, v, values, ku, kv, (3, 3), True, RULES, 1e-6)
    np.testing.assert_allclose(fit_grid(u, v, values, ku, kv, (3, 3), True, RULES, 1e-6),
                               ref, rtol=0, atol=1e-12 * np.abs(ref).max())


def test_fit_grid_refuses_what_it_cannot_place() -> None:
    ku, kv = knots_for((16, 12), (3, 3), True)
    u, v, values = _grid(25, 40, True, seed=4)
    with pytest.raises(FitError, match="at least as many grid slices"):
        fit_grid(u, v[:8], values[:, :8], ku, kv, (3, 3), True, RULES, 1e-6)
    with pytest.raises(FitError, match="at least as many grid angles"):
        fit_grid(u[:10], v, values[:10], ku, kv, (3, 3), True, RULES, 1e-6)
    high = np.linspace(0.5, 1.0, 40)  # no data below v = 0.5, no smoothing
    with pytest.raises(FitError, match="no data"):
        fit_grid(u, high, values, ku, kv, (3, 3), True, RULES, 0.0)
