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

from heartspline.analysis.measure import (
    measure,
    model_area_cm2,
    model_volume_ml,
    radial_volume_ml,
)
from heartspline.errors import FitError, InputError
from heartspline.fitting import fit
from heartspline.fitting.grid import (
    BLOCK_ROWS,
    _BandedInverse,
    _collocation_solver,
    _dense_basis,
    fit_grid,
    interpolate_net,
)
from heartspline.fitting.prepare import knots_for
from heartspline.geometry import AxisFrame, ContourStack
from heartspline.models import CartesianModel, CylindricalModel, ModelBase, RadialModel
from heartspline.spline._eval import point_basis, uniform_cubic
from heartspline.spline.basis import design_matrix, local_basis
from heartspline.spline.curve import gauss_nodes
from heartspline.spline.knots import averaging, clamped_uniform, periodic_uniform
from heartspline.spline.surface import BSplineSurface

from shapes import prolate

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


# -- evaluation -------------------------------------------------------------------------
def _naive_surface(s: BSplineSurface, u: np.ndarray, v: np.ndarray, du: int, dv: int
                   ) -> np.ndarray:
    """Sum of P_ij N_i(u) N_j(v) point by point from design matrices, plus the lift."""
    uu = np.mod(u, 1.0) if s.periodic_u else u
    bu = design_matrix(uu, s.knots_u, s.degree_u, deriv=du, periodic=s.periodic_u).toarray()
    bv = design_matrix(v, s.knots_v, s.degree_v, deriv=dv).toarray()
    out = np.einsum("ni,ijd,nj->nd", bu, s.control_points, bv)
    if s.lift_u is not None and dv == 0:
        ext = design_matrix(uu, s.knots_u, s.degree_u, deriv=du).toarray()  # unwrapped
        out += (ext @ (np.arange(ext.shape[1]) // s.shape[0]))[:, None] * s.lift_u
    return np.asarray(out)


def _surfaces() -> list[BSplineSurface]:
    rng = np.random.default_rng(11)
    ku, kv = periodic_uniform(16, 3), clamped_uniform(12, 3)
    net = rng.normal(size=(16, 12, 3))
    return [BSplineSurface(ku, kv, net, 3, 3, True),
            BSplineSurface(ku, kv, net, 3, 3, True, np.array([0.0, 2 * np.pi, 0.0])),
            BSplineSurface(clamped_uniform(9, 2), averaging(np.sort(rng.uniform(size=7)), 7, 3),
                           rng.normal(size=(9, 7, 2)), 2, 3),
            BSplineSurface(periodic_uniform(7, 2), clamped_uniform(5, 1),
                           rng.normal(size=(7, 5, 1)), 2, 1, True)]


@pytest.mark.parametrize("index", range(4))
@pytest.mark.parametrize("deriv", [(0, 0), (1, 0), (0, 1), (2, 1)])
def test_surface_evaluation_matches_the_naive_sum(index: int, deriv: tuple[int, int]) -> None:
    s = _surfaces()[index]
    rng = np.random.default_rng(index)
    u = rng.uniform(-0.5, 1.5, 5000) if s.periodic_u else rng.uniform(0, 1, 5000)
    v = np.concatenate([[0.0, 1.0], rng.uniform(0, 1, 4998)])
    ref = _naive_surface(s, u, v, *deriv)
    tol = 1e-12 * max(1.0, np.abs(ref).max())
    np.testing.assert_allclose(s.evaluate(u, v, *deriv), ref, rtol=0, atol=tol)
    ug, vg = u[:60], np.sort(v[:45])
    grid = s.evaluate_grid(ug, vg, *deriv)
    uu, vv = np.meshgrid(ug, vg, indexing="ij")
    ref_grid = _naive_surface(s, uu.ravel(), vv.ravel(), *deriv).reshape(grid.shape)
    np.testing.assert_allclose(grid, ref_grid, rtol=0, atol=tol)


ROTATED = AxisFrame(origin=[10.0, -4.0, 2.5], axis=[0.3, -0.2, 1.0], reference=[1.0, 0.4, 0.0])


def _models() -> list[ModelBase]:
    """Fitted models of all kinds, in an oblique frame, plus edited cylindrical ones."""
    th = np.arange(25) / 25 * 2 * np.pi
    z = np.linspace(2.0, 70.0, 40)
    grid = ROTATED.to_world(prolate(th[:, None] + 0 * z[None, :], z[None, :] + 0 * th[:, None]))
    stack = ContourStack.from_grid(grid, ROTATED)
    models = [fit(stack, kind, n_ctrl=(16, 12)) for kind in ("cylindrical", "cartesian",
                                                              "radial")]
    cyl = models[0]

    def edited(shift: np.ndarray) -> CylindricalModel:
        net = cyl.surface.control_points.copy()
        net[:, :, 1] += shift
        surf = BSplineSurface(cyl.surface.knots_u, cyl.surface.knots_v, net, 3, 3, True,
                              cyl.surface.lift_u)
        return CylindricalModel(surf, cyl.frame, True, {})

    row, col = np.sin(np.arange(16))[:, None], np.cos(np.arange(12))[None, :]
    # theta offsets that depend on u alone (the fitted model's case), small and large
    models += [edited(shift * row + 0 * col) for shift in (3e-5, 0.4)]
    models.append(fit(stack, "cylindrical", n_ctrl=(16, 12), method="paper"))  # open
    # offsets that vary along v: small (Taylor path) and large (numpy's trig)
    models += [edited(shift * row * col) for shift in (3e-5, 0.4)]
    return models


def _naive_model(m: ModelBase, u: np.ndarray, v: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World points and first derivatives by the naive surface sum and the chain rule."""
    s = m.surface
    val, vu, vv = (_naive_surface(s, u, v, *d) for d in ((0, 0), (1, 0), (0, 1)))
    uu = np.mod(u, 1.0) if s.periodic_u else u
    if isinstance(m, CartesianModel):
        loc, lu, lv = val, vu, vv
    else:
        r = val[:, 0]
        t = val[:, 1] if isinstance(m, CylindricalModel) else 2 * np.pi * uu
        dt_u = vu[:, 1] if isinstance(m, CylindricalModel) else 2 * np.pi + 0 * r
        dt_v = vv[:, 1] if isinstance(m, CylindricalModel) else 0 * r
        if isinstance(m, CylindricalModel):
            z, zu, zv = val[:, 2], vu[:, 2], vv[:, 2]
        else:
            assert isinstance(m, RadialModel)
            z, zu, zv = m.z_apex + m.height * v * v, 0 * r, 2 * m.height * v
        c, sn = np.cos(t), np.sin(t)
        loc = np.stack([r * c, r * sn, z], 1)
        lu = np.stack([vu[:, 0] * c - r * sn * dt_u, vu[:, 0] * sn + r * c * dt_u, zu], 1)
        lv = np.stack([vv[:, 0] * c - r * sn * dt_v, vv[:, 0] * sn + r * c * dt_v, zv], 1)
    rot, o = m.frame.rotation, m.frame.origin
    return loc @ rot + o, lu @ rot, lv @ rot


@pytest.mark.parametrize("index", range(8))
def test_model_evaluation_matches_the_naive_chain_rule(index: int) -> None:
    m = _models()[index]
    rng = np.random.default_rng(20 + index)
    u, v = rng.uniform(0, 1, 3000), rng.uniform(0, 1, 3000)
    ref = _naive_model(m, u, v)
    scale = max(np.abs(r).max() for r in ref)
    for got, want in zip(m.derivatives(u, v), ref, strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(m.evaluate(u, v), ref[0], rtol=0, atol=1e-12 * scale)
    ug, vg = np.linspace(0, 1, 70), np.linspace(0, 1, 50)
    uu, vv = np.meshgrid(ug, vg, indexing="ij")
    ref_grid = _naive_model(m, uu.ravel(), vv.ravel())
    np.testing.assert_allclose(m.evaluate_grid(ug, vg), ref_grid[0].reshape(70, 50, 3),
                               rtol=0, atol=1e-12 * scale)
    for got, want in zip(m.derivatives_grid(ug, vg), ref_grid, strict=True):
        np.testing.assert_allclose(got, want.reshape(70, 50, 3), rtol=0, atol=1e-12 * scale)


@pytest.mark.parametrize("index", [0, 1, 2, 3, 4, 6, 7])
def test_measure_on_the_grid_path_matches_scattered_quadrature(index: int) -> None:
    m = _models()[index]
    bu, bv = m.surface.breakpoints
    xu, wu = gauss_nodes(bu, 12)
    xv, wv = gauss_nodes(bv, 12)
    uu, vv = (a.ravel() for a in np.meshgrid(xu, xv, indexing="ij"))
    w = np.outer(wu, wv).ravel()
    s, su, sv = _naive_model(m, uu, vv)
    ring, ring_u, _ = _naive_model(m, *gauss_nodes(bu, 12)[:1], np.ones(len(xu)))
    length = np.linalg.norm(ring_u, axis=1) * wu
    c = (ring * length[:, None]).sum(axis=0) / length.sum()
    n = np.cross(su, sv)
    volume = np.sum(w * np.einsum("ij,ij->i", s - c, n)) / 3000.0
    area = np.sum(w * np.linalg.norm(n, axis=1)) / 100.0
    got = measure(m)
    assert abs(got["volume_ml"] - volume) <= 1e-12 * volume
    assert abs(got["surface_area_cm2"] - area) <= 1e-12 * area
    assert abs(model_volume_ml(m) - volume) <= 1e-12 * volume
    assert abs(model_area_cm2(m) - area) <= 1e-12 * area
    if isinstance(m, RadialModel):
        assert abs(radial_volume_ml(m) - volume) <= 1e-9 * volume


# -- interpolation ----------------------------------------------------------------------
@pytest.mark.parametrize("shape", [(25, 41), (100, 201), (12, 9)])
@pytest.mark.parametrize("periodic", [True, False])
@pytest.mark.parametrize("degree", [(3, 3), (2, 3), (3, 2)])
def test_interpolate_net_matches_dense_solves(shape: tuple[int, int], periodic: bool,
                                              degree: tuple[int, int]) -> None:
    n, m = shape
    p, q = degree
    rng = np.random.default_rng(n + m + p)
    shift = 0.5 / n if periodic and p % 2 == 0 else 0.0
    u = np.mod(np.arange(n) / n + shift, 1.0) if periodic else np.linspace(0, 1, n)
    v = np.concatenate([[0.0], np.sort(rng.uniform(0.01, 1.0, m - 1))])
    ku = periodic_uniform(n, p) if periodic else averaging(u, n, p)
    kv = averaging(v, m, q)
    x = rng.normal(size=(n, m, 3))
    bu = _dense_basis(u, ku, p, periodic)
    bv = _dense_basis(v, kv, q, False)
    ref = np.linalg.solve(bu, np.linalg.solve(bv, x.transpose(1, 0, 2).reshape(m, -1))
                          .reshape(m, n, 3).transpose(1, 0, 2).reshape(n, -1)).reshape(n, m, 3)
    for _ in range(2):  # the second call reuses the cached inverse
        got = interpolate_net(u, v, x, ku, kv, degree, periodic)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("n, m, start", [(150, 160, 0.0), (150, 160, 1 / 3), (140, 300, 0.41),
                                         (64, 900, 0.0)])
@pytest.mark.parametrize("degree", [(3, 3), (2, 3), (3, 2)])
def test_banded_collocation_solves_match_dense_solves(n: int, m: int, start: float,
                                                      degree: tuple[int, int]) -> None:
    """Long directions by block LU (rolled and bordered when periodic), against np.linalg.solve.

    Rays from any starting angle (rows whose supports wrap), clamped directions up to
    and beyond DENSE_SITES (banded LU), and the dense inverse of short directions.
    """
    p, q = degree
    rng = np.random.default_rng(n + m + p)
    shift = 0.5 / n if p % 2 == 0 else 0.0
    u = np.mod(start + np.arange(n) / n + shift, 1.0)
    v = np.concatenate([[0.0], np.sort(rng.uniform(0.01, 1.0, m - 1))])
    ku, kv = periodic_uniform(n, p), averaging(v, m, q)
    x = rng.normal(size=(n, m, 3))
    bu = _dense_basis(u, ku, p, True)
    bv = _dense_basis(v, kv, q, False)
    ref = np.linalg.solve(bu, np.linalg.solve(bv, x.transpose(1, 0, 2).reshape(m, -1))
                          .reshape(m, n, 3).transpose(1, 0, 2).reshape(n, -1)).reshape(n, m, 3)
    solver = _collocation_solver(u.tobytes(), ku.tobytes(), p, True)
    long = n > 4 * BLOCK_ROWS  # block LU, rolled and bordered; else the dense inverse
    assert isinstance(solver, _BandedInverse) == long
    assert not long or (isinstance(solver, _BandedInverse) and solver.border > 0)
    for _ in range(2):  # the second call reuses the cached factorisation
        got = interpolate_net(u, v, x, ku, kv, degree, True)
        assert got.flags.c_contiguous
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * np.abs(ref).max())
    rhs = rng.normal(size=(n, 7))
    direct = solver.solve(rhs) if isinstance(solver, _BandedInverse) else solver @ rhs
    np.testing.assert_allclose(direct, np.linalg.solve(bu, rhs), rtol=0,
                               atol=1e-12 * np.abs(rhs).max())


def test_a_collocation_matrix_whose_rows_do_not_follow_its_columns_keeps_its_inverse() -> None:
    """Rows in shuffled order leave no narrow band: the dense inverse solves them."""
    n = 200
    u = np.random.default_rng(3).permutation(np.arange(n) / n)
    ku = periodic_uniform(n, 3)
    solver = _collocation_solver(u.tobytes(), ku.tobytes(), 3, True)
    assert not isinstance(solver, _BandedInverse)
    b = _dense_basis(u, ku, 3, True)
    np.testing.assert_allclose(solver @ b, np.eye(n), rtol=0, atol=1e-10)


def test_uniform_cubic_closed_form_matches_the_recursion() -> None:
    rng = np.random.default_rng(5)
    x = np.concatenate([[0.0, 1.0, 0.5, 1.0 - 1e-17], rng.uniform(0, 1, 10_000)])
    for knots in (periodic_uniform(16, 3), periodic_uniform(5, 3)):
        fast = uniform_cubic(x, knots)
        assert fast is not None
        first, vals = local_basis(x, knots, 3)
        np.testing.assert_array_equal(fast[0], first)
        np.testing.assert_allclose(fast[1], vals, rtol=0, atol=1e-15)
    assert uniform_cubic(x, clamped_uniform(12, 3)) is None  # repeated end knots
    with pytest.raises(InputError, match="domain"):
        point_basis(np.array([0.5, 1.2]), periodic_uniform(16, 3), 3, 0)
    with pytest.raises(InputError, match="domain"):
        point_basis(np.array([0.5, np.nan]), periodic_uniform(16, 3), 3, 0)
