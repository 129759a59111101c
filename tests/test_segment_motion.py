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
    vol = phantom.volume
    theta = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    contours = {}
    for k in (3, 5):
        r = _true_radius(phantom, 0, k)
        centre = vol.index_to_world([float(k), (vol.shape[1] - 1) / 2, (vol.shape[2] - 1) / 2])
        plane = vol.index_to_world([float(k), 0.0, 0.0])
        assert np.isclose(plane[2], centre[2])
        contours[k] = centre + r * np.stack([np.cos(theta), np.sin(theta), 0 * theta], axis=1)
    moved = carry_contours(vol, 0, 1, contours)
    for k, pts in moved.items():
        assert np.allclose(vol.world_to_index(pts)[:, 0], k)          # the same slice
        centre = contours[k].mean(axis=0)
        r = np.linalg.norm(pts - centre, axis=1)
        assert abs(float(np.median(r)) - _true_radius(phantom, 1, k)) < 0.3


def test_radii_on_rays_of_a_circle(phantom) -> None:  # type: ignore[no-untyped-def]
    vol = phantom.volume.phase(0)
    centre = vol.index_to_world([[4.0, 60.0, 65.0], [5.0, 60.0, 65.0]])
    polar = sample_polar(vol, centre, [4, 5], n_angles=48)
    theta = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    ring = centre[0] + 12.0 * np.stack([np.cos(theta), np.sin(theta), 0 * theta], axis=1)
    r = radii_on_rays(polar, {4: ring})
    assert r.shape == (2, 48)
    assert np.all(np.abs(r[0] - 12.0) < 12.0 * (1 - np.cos(np.pi / 200)) + 1e-9)
    assert np.all(np.isnan(r[1]))                                    # slice 5: no contour
