"""Volume conventions: slabs reproduce disc summation, surface is the model's own volume."""

from __future__ import annotations

import numpy as np
import pytest

import heartspline as hs
from heartspline.analysis.slabs import (
    cross_section_areas,
    default_convention,
    slab_volume_ml,
)
from heartspline.errors import InputError
from heartspline.geometry import AxisFrame, ContourStack
from heartspline.study.metrics import slice_layout, surface_metrics


def _stack(radius_of_z, heights: np.ndarray, n: int = 64) -> ContourStack:
    """Circular contours centred on the z axis, one per height (world mm)."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pts = [np.column_stack([radius_of_z(z) * np.cos(t), radius_of_z(z) * np.sin(t),
                            np.full(n, z)]) for z in heights]
    return ContourStack(np.concatenate(pts), np.repeat(np.arange(len(heights)), n),
                        AxisFrame(origin=[0, 0, heights[0]], axis=[0, 0, 1]), label="endo")


def test_slabs_on_a_cylinder_are_disc_summation_exactly():
    h, r = 10.0, 25.0
    heights = np.arange(8) * h
    stack = _stack(lambda z: r, heights)
    model = hs.fit(stack)
    slabs = slab_volume_ml(model, stack.frame, heights, h)
    discs = len(heights) * h * np.pi * r**2 / 1000.0      # n h A
    # the formula is n h A exactly; what remains is the closed model's own error on a flat-
    # ended cylinder (it rings by 0.4 % between the apex pole and the first contour):
    # measured -0.025 %
    assert slabs["volume_ml"] == pytest.approx(discs, rel=1e-3)
    assert slabs["apex_half_slab_ml"] == pytest.approx(h / 2 * np.pi * r**2 / 1000, rel=1e-3)


def test_slabs_on_a_frustum_match_the_integral_plus_half_slabs():
    h = 8.0
    heights = np.arange(9) * h
    radius = lambda z: 10.0 + 0.25 * z                                    # noqa: E731
    model = hs.fit(_stack(radius, heights))
    z0, z1 = heights[0], heights[-1]
    # exact: pi * int (10 + z/4)^2 dz, plus h/2 of each end section
    integral = np.pi * ((10 + z1 / 4) ** 3 - (10 + z0 / 4) ** 3) * 4 / 3
    exact = (integral + h / 2 * np.pi * (radius(z0) ** 2 + radius(z1) ** 2)) / 1000
    got = slab_volume_ml(model, AxisFrame(origin=[0, 0, 0], axis=[0, 0, 1]), heights, h)
    assert got["volume_ml"] == pytest.approx(exact, rel=5e-4)


def test_cross_sections_of_a_fitted_cylinder():
    heights = np.arange(6) * 10.0
    stack = _stack(lambda z: 20.0, heights)
    areas = cross_section_areas(hs.fit(stack), stack.frame, [5.0, 25.0, 45.0])
    # between the apical contours the spline, closing a flat-ended cylinder 5 mm below its
    # last contour, rings by 2.4 % (measured); higher up by 0.24 %
    assert areas[0] == pytest.approx(np.pi * 400.0, rel=0.03)
    np.testing.assert_allclose(areas[1:], np.pi * 400.0, rtol=3e-3)


def test_a_plane_beyond_the_model_is_an_error():
    heights = np.arange(6) * 10.0
    stack = _stack(lambda z: 20.0, heights)
    with pytest.raises(hs.FitError, match="misses the model"):
        cross_section_areas(hs.fit(stack), stack.frame, [200.0])


@pytest.mark.parametrize(("spacing", "expected"), [(10.0, "slabs"), (3.0, "slabs"),
                                                    (2.9, "surface"), (None, "surface")])
def test_default_convention_by_slice_spacing(spacing, expected):
    assert default_convention(spacing) == expected


def test_surface_metrics_give_both_conventions_and_the_disc_figure():
    h, r = 10.0, 22.0
    heights = np.arange(7) * h
    stack = _stack(lambda z: r, heights)
    model = hs.fit(stack)
    m = surface_metrics(model, stack, "auto")
    assert m["convention"] == "slabs" and "10.0 mm" in m["convention_reason"]
    assert m["volume_ml"] == m["volume_slabs_ml"]
    polygon = 0.5 * 64 * r**2 * np.sin(2 * np.pi / 64)                   # the 64-gon's area
    assert m["volume_discs_ml"] == pytest.approx(7 * h * polygon / 1000, rel=1e-9)
    # the same ringing of a closed flat-ended cylinder: measured +0.23 %
    assert m["volume_slabs_ml"] == pytest.approx(m["volume_discs_ml"], rel=5e-3)
    assert m["volume_surface_ml"] == pytest.approx(hs.measure(model)["volume_ml"])
    forced = surface_metrics(model, stack, "surface")
    assert forced["volume_ml"] == forced["volume_surface_ml"]
    assert forced["convention_reason"].startswith("asked for")


@pytest.mark.parametrize("drift", [2.0, 4.0])            # 11 and 22 degrees off the axis
def test_discs_of_sections_sheared_off_the_axis_are_the_upright_stacks(drift):
    """Horizontal rings drifting sideways slice by slice (a stack planned off the LV's
    axis), with the stack's axis through their centres: the same discs as the upright
    stack. Its in-plane areas times the spacing along the tilted axis made them
    1 / cos(tilt) large (+2.0 % and +8.2 % here)."""
    h, r, n = 10.0, 22.0, 64
    heights = np.arange(7) * h
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    pts = np.concatenate([np.column_stack([r * np.cos(t) + drift * k, r * np.sin(t),
                                           np.full(n, z)]) for k, z in enumerate(heights)])
    axis = np.array([drift, 0.0, h])
    stack = ContourStack(pts, np.repeat(np.arange(7), n),
                         AxisFrame(origin=[0, 0, 0], axis=axis / np.linalg.norm(axis)),
                         label="endo")
    m = surface_metrics(hs.fit(stack), stack, "slabs")
    polygon = 0.5 * n * r**2 * np.sin(2 * np.pi / n)
    assert m["volume_discs_ml"] == pytest.approx(7 * h * polygon / 1000, rel=1e-9)
    # the model's sections across the tilted axis cut the flat, tilted end rings: -1.2 %
    assert m["volume_slabs_ml"] == pytest.approx(m["volume_discs_ml"], rel=2e-2)


@pytest.mark.parametrize(("drift", "centred"), [(2.7, False), (2.7, True)])   # 15 degrees
def test_discs_of_upright_sections_about_a_tilted_axis_are_theirs(drift, centred):
    """Horizontal rings stacked straight up, and a frame given whose axis is tilted off
    their line of centres (as a long axis from apex to valve): the discs are still the
    rings' areas times the 10 mm between their planes. Projected across the axis and
    times the spacing along it they were cos^2(tilt) small (-6.8 %); wobbling
    centres under the same tilted axis (``centred``: the axis through the end centres,
    as the contour CSV reader's) moved them by +0.25 %."""
    h, r, n = 10.0, 22.0, 64
    heights = np.arange(7) * h
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    shift = (drift * np.arange(7) + np.random.default_rng(0).normal(0, 1.5, 7) if centred
             else np.zeros(7))
    pts = np.concatenate([np.column_stack([r * np.cos(t) + shift[k], r * np.sin(t),
                                           np.full(n, z)]) for k, z in enumerate(heights)])
    axis = (np.array([shift[-1] - shift[0], 0.0, heights[-1]]) if centred
            else np.array([drift, 0.0, h]))
    stack = ContourStack(pts, np.repeat(np.arange(7), n),
                         AxisFrame(origin=[shift[0], 0, 0], axis=axis / np.linalg.norm(axis)),
                         label="endo")
    layout = slice_layout(stack)
    polygon = 0.5 * n * r**2 * np.sin(2 * np.pi / n)
    assert (layout["areas_mm2"].sum() * layout["spacing_mm"]
            == pytest.approx(7 * h * polygon, rel=1e-9))


def test_slabs_on_points_without_slices_are_refused():
    rng = np.random.default_rng(0)
    u, v = rng.uniform(0, 2 * np.pi, 4000), rng.uniform(0.05, 1.0, 4000)
    pts = np.column_stack([20 * np.sin(v * np.pi / 2) * np.cos(u),
                           20 * np.sin(v * np.pi / 2) * np.sin(u), 60 * (1 - np.cos(v))])
    model = hs.fit_points(pts)
    with pytest.raises(InputError, match="point set without slices"):
        surface_metrics(model, pts, "slabs")
    assert surface_metrics(model, pts, "auto")["convention"] == "surface"


def test_ray_sampled_image_stacks_are_the_surface_convention_and_refuse_slabs():
    from heartspline.phantom import artificial_heart

    ph = artificial_heart(1, spacing=(4.0, 4.0, 4.0))
    stack = hs.extract(ph.volume)
    model = hs.fit(stack)
    m = surface_metrics(model, stack, "auto")
    assert m["convention"] == "surface" and "rays" in m["convention_reason"]
    assert "volume_slabs_ml" not in m and "volume_discs_ml" not in m
    exact = ph.truth["surfaces"]["outer"]["volume_ml"]
    assert m["volume_ml"] == pytest.approx(exact, rel=0.015)     # measured -0.1 to -0.5 %
    with pytest.raises(InputError, match="edges found along rays"):
        surface_metrics(model, stack, "slabs")
