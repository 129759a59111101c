"""The wall's motion between cine phases (:mod:`heartspline.segment.motion`).

Against the exact geometry of the cine phantom (:mod:`heartspline.phantom.cine`): its
blood pool is a disc about the image centre whose radius is known at every phase.
"""

from __future__ import annotations

import numpy as np
import pytest

from heartspline.phantom.cine import cine_lv_phantom
from heartspline.segment.motion import carry_contours, carry_points, radii_on_rays
from heartspline.segment.polar import sample_polar


@pytest.fixture(scope="module")
def phantom():  # type: ignore[no-untyped-def]
    return cine_lv_phantom()


def _true_radius(phantom, t: int, k: int) -> float:  # type: ignore[no-untyped-def]
    return float(np.sqrt(phantom.endo_area_mm2[t, k] / np.pi))


@pytest.mark.parametrize("k", [2, 4, 6])
def test_the_ed_edge_carried_to_es_lands_on_the_es_edge(phantom, k: int) -> None:  # type: ignore[no-untyped-def]
    """Eight phases of 6-8 mm of contraction in all; the TV-L1 flow at its defaults
    lagged by 0.8-1.0 mm (measured), the Lucas-Kanade window by under 0.15 mm."""
    data = phantom.volume.data
    pixel = float(phantom.volume.spacing[1])
    centre = (data.shape[-1] - 1) / 2
    theta = np.linspace(0, 2 * np.pi, 96, endpoint=False)
    r = _true_radius(phantom, 0, k) / pixel
    pts = np.stack([centre + r * np.sin(theta), centre + r * np.cos(theta)], axis=1)
    es = phantom.truth["es_phase"]
    for t in range(es):
        pts = carry_points(data[t, k], data[t + 1, k], pts, (pixel, pixel))
    moved = np.hypot(pts[:, 0] - centre, pts[:, 1] - centre) * pixel
    assert _true_radius(phantom, 0, k) - _true_radius(phantom, es, k) > 6.0
    assert abs(float(np.median(moved)) - _true_radius(phantom, es, k)) < 0.3
    assert float(np.percentile(np.abs(moved - _true_radius(phantom, es, k)), 90)) < 0.8


def test_contours_carried_in_world_coordinates_stay_on_their_slices(phantom) -> None:  # type: ignore[no-untyped-def]
    """Phases 3 to 4, where the edge moves 1.2-1.5 mm (the identity would miss by that)."""
    vol = phantom.volume
    theta = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    contours = {}
    for k in (3, 5):
        centre = vol.index_to_world([float(k), (vol.shape[1] - 1) / 2, (vol.shape[2] - 1) / 2])
        contours[k] = centre + _true_radius(phantom, 3, k) * np.stack(
            [np.cos(theta), np.sin(theta), 0 * theta], axis=1)
    moved = carry_contours(vol, 3, 4, contours)
    for k, pts in moved.items():
        assert _true_radius(phantom, 3, k) - _true_radius(phantom, 4, k) > 1.0
        assert np.allclose(vol.world_to_index(pts)[:, 0], k)          # the same slice
        r = np.linalg.norm(pts - contours[k].mean(axis=0), axis=1)
        assert abs(float(np.median(r)) - _true_radius(phantom, 4, k)) < 0.25


def test_a_flow_does_not_depend_on_the_grey_scale(phantom) -> None:  # type: ignore[no-untyped-def]
    """skimage leaves out pixels by an absolute determinant: unscaled, grey levels of
    1e-3 moved nothing."""
    data, c = phantom.volume.data, (phantom.volume.data.shape[-1] - 1) / 2
    theta = np.linspace(0, 2 * np.pi, 32, endpoint=False)
    r = _true_radius(phantom, 3, 4) / 1.5
    pts = np.stack([c + r * np.sin(theta), c + r * np.cos(theta)], axis=1)
    moved = [carry_points(data[3, 4] * s, data[4, 4] * s, pts, (1.5, 1.5)) for s in (1e3, 1e-6)]
    assert np.allclose(moved[0], moved[1], atol=1e-6)
    assert float(np.abs(moved[0] - pts).max()) > 0.5


def test_radii_on_rays_of_an_off_centre_circle(phantom) -> None:  # type: ignore[no-untyped-def]
    """Against the exact crossing of each ray with a circle about another centre."""
    vol = phantom.volume.phase(0)
    centre = vol.index_to_world([[4.0, 60.0, 65.0], [5.0, 60.0, 65.0]])
    polar = sample_polar(vol, centre, [4, 5], n_angles=48)
    offset, radius = np.array([3.0, -2.0, 0.0]), 12.0
    theta = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    ring = centre[0] + offset + radius * np.stack([np.cos(theta), np.sin(theta), 0 * theta],
                                                  axis=1)
    r = radii_on_rays(polar, {4: ring})
    b = polar.directions @ offset                      # ray o + s d meets |p - o - c| = R
    exact = b + np.sqrt(b ** 2 - offset @ offset + radius ** 2)
    assert r.shape == (2, 48)
    assert np.abs(r[0] - exact).max() < 1e-4          # the 2000-gon's chords: 1.5e-5
    assert np.all(np.isnan(r[1]))                                    # slice 5: no contour
