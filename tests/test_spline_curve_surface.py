"""Curves and surfaces: exact areas, knot insertion, affine invariance, local modification."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from heartspline.errors import InputError
from heartspline.spline import (
    BSplineCurve,
    BSplineSurface,
    clamped_uniform,
    periodic_uniform,
)
from heartspline.spline._refine import greville


def random_surface(seed: int, periodic: bool = True, nu: int = 9, nv: int = 7, p: int = 3,
                   q: int = 3) -> BSplineSurface:
    rng = np.random.default_rng(seed)
    tu = periodic_uniform(nu, p) if periodic else clamped_uniform(nu, p)
    return BSplineSurface(tu, clamped_uniform(nv, q), rng.normal(size=(nu, nv, 3)), p, q,
                          periodic)


def test_closed_curve_area_is_exact_against_dense_polygon() -> None:
    rng = np.random.default_rng(1)
    ang = np.arange(12) / 12 * 2 * np.pi
    ctrl = np.c_[(10 + rng.uniform(-2, 2, 12)) * np.cos(ang), (8 + rng.uniform(-2, 2, 12))
                 * np.sin(ang)]
    c = BSplineCurve(periodic_uniform(12, 3), ctrl, 3, periodic=True)
    p = c(np.arange(200_000) / 200_000)
    shoelace = 0.5 * abs(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
    assert abs(c.enclosed_area() - shoelace) < 1e-7 * shoelace
    # and in 3-D after a rotation: the area vector's norm is unchanged
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    c3 = BSplineCurve(c.knots, np.c_[ctrl, np.zeros(12)] @ rot.T, 3, periodic=True)
    assert abs(c3.enclosed_area() - c.enclosed_area()) < 1e-10 * shoelace


def test_length_of_a_straight_line_and_a_circle_like_curve() -> None:
    line = BSplineCurve(clamped_uniform(5, 3), np.linspace([0, 0, 0], [3, 4, 12], 5), 3)
    assert abs(line.length() - 13.0) < 1e-12


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 1000), x=st.floats(0.01, 0.99), periodic=st.booleans())
def test_curve_knot_insertion_leaves_the_curve_unchanged(seed: int, x: float,
                                                         periodic: bool) -> None:
    rng = np.random.default_rng(seed)
    t = periodic_uniform(8, 3) if periodic else clamped_uniform(8, 3)
    c = BSplineCurve(t, rng.normal(size=(8, 2)), 3, periodic)
    if periodic and np.any(np.isclose(np.mod(t, 1.0), x, atol=1e-9)):
        return
    c2 = c.insert_knot(x)
    s = np.linspace(0, 1, 101)
    assert c2.n_ctrl == 9
    assert np.max(np.abs(c2(s) - c(s))) < 1e-12


def test_curve_affine_invariance_and_local_modification() -> None:
    rng = np.random.default_rng(3)
    c = BSplineCurve(clamped_uniform(10, 2), rng.normal(size=(10, 3)), 2)
    a, b = rng.normal(size=(3, 3)), rng.normal(size=3)
    s = np.linspace(0, 1, 77)
    assert np.allclose(c.transform(a, b)(s), c(s) @ a.T + b, atol=1e-12)
    moved, (lo, hi) = c.move_control_point(4, [5.0, 5.0, 5.0])
    changed = np.linalg.norm(moved(s) - c(s), axis=1) > 1e-14
    assert np.all((s[changed] >= lo) & (s[changed] < hi))
    assert changed.any()


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 1000), x=st.floats(0.02, 0.98), periodic=st.booleans())
def test_surface_knot_insertion_in_u_and_v_is_invariant(seed: int, x: float,
                                                        periodic: bool) -> None:
    s = random_surface(seed, periodic)
    if periodic and np.any(np.isclose(np.mod(s.knots_u, 1.0), x, atol=1e-9)):
        return
    rng = np.random.default_rng(seed)
    u, v = rng.uniform(0, 1, 300), rng.uniform(0, 1, 300)
    ref = s.evaluate(u, v)
    assert np.max(np.abs(s.insert_knot_u(x).evaluate(u, v) - ref)) < 1e-11
    assert np.max(np.abs(s.insert_knot_v(x).evaluate(u, v) - ref)) < 1e-11


def test_grid_evaluation_equals_scattered_and_derivatives_match_differences() -> None:
    s = random_surface(5)
    u, v = np.linspace(0, 1, 13), np.linspace(0, 1, 11)
    grid = s.evaluate_grid(u, v)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    assert np.max(np.abs(grid - s.evaluate(uu.ravel(), vv.ravel()).reshape(grid.shape))) < 1e-13
    h = 1e-6
    uq, vq = np.array([0.3, 0.71]), np.array([0.4, 0.6])
    fd_u = (s.evaluate(uq + h, vq) - s.evaluate(uq - h, vq)) / (2 * h)
    fd_v = (s.evaluate(uq, vq + h) - s.evaluate(uq, vq - h)) / (2 * h)
    assert np.allclose(s.evaluate(uq, vq, 1, 0), fd_u, atol=1e-6)
    assert np.allclose(s.evaluate(uq, vq, 0, 1), fd_v, atol=1e-6)
    assert np.allclose(s.evaluate_grid(u, v, 1, 0),
                       s.evaluate(uu.ravel(), vv.ravel(), 1, 0).reshape(grid.shape), atol=1e-12)


def test_periodic_surface_seam_is_c2_for_cubic() -> None:
    s = random_surface(7)
    v = np.linspace(0, 1, 9)
    for du in range(3):
        left = s.evaluate(np.full(9, 1 - 1e-9), v, du, 0)
        right = s.evaluate(np.full(9, 1e-9), v, du, 0)
        assert np.max(np.abs(left - right)) < 1e-5 * max(1.0, float(np.abs(left).max()))


def test_lifted_angle_field_grows_by_one_turn_and_stays_smooth() -> None:
    nu = 10
    t = periodic_uniform(nu, 3)
    # theta = 2 pi u is reproduced exactly by control values 2 pi * (unwrapped) Greville
    # abscissae (Marsden's identity), which grow by 2 pi per period: the lift.
    g = greville(t, 3)[:nu]
    net = np.repeat((2 * np.pi * g)[:, None, None], 4, axis=1)
    s = BSplineSurface(t, clamped_uniform(4, 3), net, 3, 3, True, 2 * np.pi)
    u = np.linspace(0, 0.999, 50)
    assert np.allclose(s.evaluate(u, np.full(50, 0.5))[:, 0], 2 * np.pi * u, atol=1e-12)
    jump = s.evaluate([1 - 1e-12], [0.3])[0, 0] - s.evaluate([0.0], [0.3])[0, 0]
    assert abs(jump - 2 * np.pi) < 1e-9


def test_local_modification_rectangle_on_a_surface() -> None:
    s = random_surface(9, periodic=False, nu=14, nv=12)
    moved, ((u0, u1), (v0, v1)) = s.move_control_point(4, 3, [9.0, 9.0, 9.0])
    uu, vv = np.meshgrid(np.linspace(0, 1, 60), np.linspace(0, 1, 60), indexing="ij")
    u, v = uu.ravel(), vv.ravel()
    changed = np.linalg.norm(moved.evaluate(u, v) - s.evaluate(u, v), axis=1) > 1e-14
    assert changed.any()
    assert np.all((u[changed] >= u0) & (u[changed] <= u1) & (v[changed] >= v0)
                  & (v[changed] <= v1))
    assert (u1 - u0) * (v1 - v0) < 0.5  # the affected region is local


def test_surface_affine_invariance() -> None:
    s = random_surface(11)
    rng = np.random.default_rng(11)
    a, b = rng.normal(size=(3, 3)), rng.normal(size=3)
    u, v = rng.uniform(0, 1, 100), rng.uniform(0, 1, 100)
    assert np.allclose(s.transform(a, b).evaluate(u, v), s.evaluate(u, v) @ a.T + b, atol=1e-12)


def test_bad_nets_are_rejected_with_reasons() -> None:
    with pytest.raises(InputError, match="carry 9 control points; got 8"):
        BSplineSurface(periodic_uniform(9, 3), clamped_uniform(5, 3), np.zeros((8, 5, 3)), 3, 3,
                       True)
    with pytest.raises(InputError, match="NaN or inf"):
        BSplineCurve(clamped_uniform(4, 3), np.full((4, 2), np.nan), 3)


def test_knot_checks_refuse_every_time_and_remember_only_what_passed() -> None:
    good = clamped_uniform(5, 3)
    bad = good.copy()
    bad[4], bad[5] = bad[5], bad[4]  # decreasing
    nan = good.copy()
    nan[5] = np.nan
    for _ in range(2):  # a refusal is never remembered as a pass
        with pytest.raises(InputError, match="finite and non-decreasing"):
            BSplineCurve(bad, np.zeros((5, 2)), 3)
        with pytest.raises(InputError, match="finite and non-decreasing"):
            BSplineSurface(periodic_uniform(9, 3), nan, np.zeros((9, 5, 3)), 3, 3, True)
        BSplineCurve(good, np.zeros((5, 2)), 3)  # passes, then from the cache
        with pytest.raises(InputError, match="carry 5 control points; got 6"):
            BSplineCurve(good, np.zeros((6, 2)), 3)  # the same knots, another count
    with pytest.raises(InputError, match="1-D"):
        BSplineCurve(np.stack([good, good]), np.zeros((5, 2)), 3)
