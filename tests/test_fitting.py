"""Fitting against exact truth: analytic shapes, the paper's modes, noise bias, refinement."""

from __future__ import annotations

import numpy as np
import pytest

from heartspline.analysis import model_volume_ml
from heartspline.errors import FitError, InputError
from heartspline.fitting import (
    distance,
    fit,
    fit_points,
    interpolate_grid,
    paper_curve,
    residual_summary,
)
from heartspline.geometry import AxisFrame, ContourStack
from heartspline.spline import BSplineCurve, periodic_uniform
from heartspline.spline.basis import design_matrix

from shapes import prolate, prolate_distance

FRAME = AxisFrame(origin=[0, 0, 0], axis=[0, 0, 1])


def prolate_grid(n: int = 25, m: int = 40, z_top: float = 70.0) -> np.ndarray:
    th = np.arange(n) / n * 2 * np.pi
    z = np.linspace(2.0, z_top, m)
    return prolate(th[:, None] + 0 * z[None, :], z[None, :] + 0 * th[:, None])


def test_paper_sec_4_2_twenty_points_degree_two_curve() -> None:
    # 20 points of a slice contour as the control polygon, degree 2, eq. 3 knots.
    ang = np.linspace(0, 2 * np.pi, 20)
    pts = np.c_[40 * np.cos(ang) + 3 * np.cos(3 * ang), 30 * np.sin(ang)]
    c = paper_curve(pts, 2)
    assert len(c.knots) == 20 + 2 + 1  # n + k + 2 with n + 1 = 20 points
    assert np.allclose(c([0.0, 1.0]), pts[[0, -1]], atol=1e-12)  # clamped ends
    # "almost all the control points are near the curve": measure it
    s = np.linspace(0, 1, 20_001)
    dense = c(s)
    d = np.min(np.linalg.norm(dense[None, :, :] - pts[:, None, :], axis=2), axis=1)
    chord = np.linalg.norm(np.diff(pts, axis=0), axis=1).mean()
    assert np.median(d) < 0.1 * chord and d.max() < 0.2 * chord


def test_paper_sec_4_3_grid_as_control_net_both_models() -> None:
    grid = prolate_grid() + np.array([66.0, 124.5, 0.0])  # the paper's axis offset
    stack = ContourStack.from_grid(grid, AxisFrame(origin=[66.0, 124.5, 0.0]))
    for kind in ("cartesian", "cylindrical"):
        m = fit(stack, kind, method="paper")
        assert not m.closed and m.surface.shape == (25, 40)
        # a cubic spline whose control net lies on a convex surface lies just inside it
        d = distance(m, grid.reshape(-1, 3))
        assert residual_summary(d)["rms_mm"] < 0.5
    cyl = fit(stack, "cylindrical", method="paper")
    car = fit(stack, "cartesian", method="paper")
    u, v = np.random.default_rng(0).uniform(0.05, 0.95, (2, 500))
    # the cylindrical net interpolates angles, the Cartesian net chords: the cylindrical
    # surface stays closer to the true (round) shape
    d_cyl = np.abs(np.hypot(*(cyl.evaluate(u, v)[:, :2] - [66, 124.5]).T)
                   - np.hypot(*(prolate(0 * u, cyl.evaluate(u, v)[:, 2])[:, :2].T)))
    d_car = np.abs(np.hypot(*(car.evaluate(u, v)[:, :2] - [66, 124.5]).T)
                   - np.hypot(*(prolate(0 * u, car.evaluate(u, v)[:, 2])[:, :2].T)))
    assert np.mean(d_cyl) < np.mean(d_car)


@pytest.mark.parametrize("kind", ["cartesian", "cylindrical", "radial"])
def test_interpolation_passes_through_every_point(kind: str) -> None:
    grid = prolate_grid(24, 15)
    m = interpolate_grid(grid, kind, (3, 3), frame=FRAME)
    assert distance(m, grid.reshape(-1, 3)).max() < 1e-9


@pytest.mark.parametrize("kind", ["cartesian", "cylindrical", "radial"])
def test_grid_least_squares_on_a_prolate_spheroid(kind: str) -> None:
    grid = prolate_grid()
    m = fit(ContourStack.from_grid(grid, FRAME), kind, n_ctrl=(16, 12))
    # true error of the surface: distance of dense surface samples to the analytic shape
    u, v = np.meshgrid(np.linspace(0, 1, 80, endpoint=False), np.linspace(0, 1, 60))
    samples = m.evaluate(u.ravel(), v.ravel())
    err = prolate_distance(samples)
    covered = samples[:, 2] >= 2.0  # the lowest slice; below it the apex is extrapolated
    assert np.sqrt(np.mean(err[covered] ** 2)) < 0.02  # mm, on a 30 x 50 mm spheroid
    assert err[covered].max() < 0.1
    assert err[~covered].max() < 0.5  # the extrapolated apical cap


@pytest.mark.parametrize("kind", ["cartesian", "cylindrical", "radial"])
def test_scattered_least_squares_with_noise(kind: str) -> None:
    rng = np.random.default_rng(4)
    n = 100_000
    th = rng.uniform(0, 2 * np.pi, n)
    z = 50 - 50 * np.cos(rng.uniform(0, np.arccos(-0.4), n))
    clean = prolate(th, z)
    noisy = clean + rng.normal(0, 0.5, clean.shape)
    m = fit_points(noisy, kind, frame=FRAME)
    u, v = np.meshgrid(np.linspace(0, 1, 60, endpoint=False), np.linspace(0.02, 1, 30))
    err = prolate_distance(m.evaluate(u.ravel(), v.ravel()))
    # noise 0.5 mm averaged out; worst near the apex, where z noise on a nearly flat cap
    # moves the parameters (the radial model, explicit in z, suffers most)
    assert np.sqrt(np.mean(err ** 2)) < (0.15 if kind == "radial" else 0.1)
    assert err.max() < 0.5
    d = distance(m, noisy[:5000])
    assert abs(residual_summary(d)["rms_mm"] - 0.5) < 0.05  # residual ~ the noise


def test_circle_fit_and_exact_enclosed_area() -> None:
    # a closed curve fitted by least squares to 2000 points of a circle r = 20
    t = np.linspace(0, 1, 2000, endpoint=False)
    pts = 20 * np.c_[np.cos(2 * np.pi * t), np.sin(2 * np.pi * t)]
    knots = periodic_uniform(16, 3)
    b = design_matrix(t, knots, 3, periodic=True).toarray()
    ctrl = np.linalg.lstsq(b, pts, rcond=None)[0]
    c = BSplineCurve(knots, ctrl, 3, periodic=True)
    r = np.linalg.norm(c(np.linspace(0, 1, 1000)), axis=1)
    assert np.abs(r - 20).max() < 2e-3
    assert abs(c.enclosed_area() - np.pi * 400) / (np.pi * 400) < 1e-4


def test_noise_biases_radius_outward_by_sigma2_over_2r_and_debias_removes_it() -> None:
    rng = np.random.default_rng(5)
    n, r0, sigma = 200_000, 20.0, 2.0
    th = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0, 60, n)
    pts = np.c_[r0 * np.cos(th), r0 * np.sin(th), z] + rng.normal(0, sigma, (n, 3))
    # An open cylinder (no apex to model): the paper's open surface, measured mid-way.
    kw = {"frame": FRAME, "n_ctrl": (10, 6), "closed": False}
    u, v = np.meshgrid(np.linspace(0.2, 0.8, 40), np.linspace(0.3, 0.7, 10))

    def mean_radius(model) -> float:
        return float(np.hypot(*model.evaluate(u.ravel(), v.ravel())[:, :2].T).mean())

    expected = sigma ** 2 / (2 * r0)  # 0.1 mm
    bias = mean_radius(fit_points(pts, "cylindrical", **kw)) - r0
    assert abs(bias - expected) < 0.3 * expected
    fixed = fit_points(pts, "cylindrical", debias=True, **kw)
    assert abs(mean_radius(fixed) - r0) < 0.3 * expected
    assert abs(fixed.info["debias"]["sigma_mm"] - sigma) < 0.1
    # fitting x, y, z has the same bias: it comes from parameters taken from noisy
    # angles (the mean point seen at an angle lies outside the circle), not from r
    cart_bias = mean_radius(fit_points(pts, "cartesian", **kw)) - r0
    assert abs(cart_bias - expected) < 0.3 * expected


def test_refinement_reaches_a_target_rms_and_reports_it() -> None:
    rng = np.random.default_rng(6)
    th = rng.uniform(0, 2 * np.pi, 12_000)
    z = 50 - 50 * np.cos(rng.uniform(0.1, np.arccos(-0.4), 12_000))
    bump = 4 * np.exp(-((th - 1.0) ** 2 / 0.05 + (z - 40) ** 2 / 40))
    p = prolate(th, z)
    p[:, :2] *= (1 + bump / 30)[:, None]
    coarse = fit_points(p, "cylindrical", n_ctrl=(8, 6), frame=FRAME)
    rms0 = residual_summary(distance(coarse, p))["rms_mm"]
    m = fit_points(p, "cylindrical", n_ctrl=(8, 6), frame=FRAME, target_rms_mm=0.1,
                   max_ctrl=600)
    hist = m.info["refinement"]
    assert m.info["target_met"] and hist[-1]["rms_mm"] <= 0.1 < rms0
    assert m.n_control_points <= 600
    assert residual_summary(distance(m, p))["rms_mm"] < 0.12


def test_bad_inputs_say_what_is_wrong() -> None:
    good = prolate_grid(10, 10).reshape(-1, 3)
    with pytest.raises(InputError, match="NaN or inf"):
        fit_points(np.vstack([good, [np.nan, 0, 0]]))
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        fit_points(good[:, :2])
    with pytest.raises(InputError, match="collinear"):
        fit_points(np.outer(np.arange(50.0), [1, 2, 3]))
    with pytest.raises(InputError, match="needs at least"):
        fit_points(good, n_ctrl=(3, 3))
    with pytest.raises(InputError, match="one slice"):
        fit_points(np.c_[good[:, :2], np.zeros(len(good))])
    with pytest.raises(FitError, match="cannot determine 192 control points"):
        fit_points(good[:40], n_ctrl=(16, 12), smoothing=0.0)
    with pytest.raises(InputError, match="unknown model"):
        fit_points(good, "spherical")
    dup = prolate_grid(10, 10)
    dup[1] = dup[0]
    with pytest.raises(FitError, match="singular"):
        interpolate_grid(dup, "cartesian", frame=FRAME)


@pytest.mark.parametrize("kind", ["cartesian", "cylindrical", "radial"])
def test_sphere_truncated_above_its_equator(kind: str) -> None:
    # A sphere of radius 25 mm, apex at z = 0, cut by the plane z = 37.5 (h = 1.5 R).
    rng = np.random.default_rng(7)
    radius, h = 25.0, 37.5
    n = 40_000
    th = rng.uniform(0, 2 * np.pi, n)
    z = rng.uniform(0, h, n)  # uniform in z is uniform in area on a sphere
    r = np.sqrt(np.clip(radius ** 2 - (z - radius) ** 2, 0, None))
    pts = np.c_[r * np.cos(th), r * np.sin(th), z]
    m = fit_points(pts, kind, frame=FRAME, z_base=h)
    u, v = np.meshgrid(np.linspace(0, 1, 60, endpoint=False), np.linspace(0, 1, 40))
    s = m.evaluate(u.ravel(), v.ravel())
    err = np.abs(np.linalg.norm(s - [0, 0, radius], axis=1) - radius)
    assert np.sqrt(np.mean(err ** 2)) < 0.01 and err.max() < 0.05  # mm
    exact = np.pi * h * h * (3 * radius - h) / 3 / 1000
    assert abs(model_volume_ml(m) / exact - 1) < 2e-4


def test_closest_points_stop_where_no_distance_gains_and_agree_with_every_step(
        monkeypatch: pytest.MonkeyPatch) -> None:
    from heartspline.fitting import residuals

    rng = np.random.default_rng(5)
    cloud = prolate(rng.uniform(0, 2 * np.pi, 6000), rng.uniform(1, 70, 6000))
    model = fit_points(cloud, frame=AxisFrame())
    u, v = rng.random(3000), rng.uniform(0.05, 0.95, 3000)
    pts = model.evaluate(u, v) + rng.normal(0, 0.2, (3000, 3))
    calls: list[int] = []
    real = type(model).derivatives

    def counted(self: object, *args: object) -> object:
        calls.append(1)
        return real(self, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(type(model), "derivatives", counted)  # a frozen model: its class
    stopped = residuals.closest_points(model, pts)[2]
    steps = len(calls)
    monkeypatch.setattr(residuals, "GAIN_TOL_MM", -1.0)  # every one of the 12 steps
    full = residuals.closest_points(model, pts)[2]
    assert steps < 12 and len(calls) == steps + 12
    np.testing.assert_allclose(stopped, full, rtol=0, atol=1e-12)
