"""Closed fits refuse data that are not one layer all around the axis, and accept LVs."""

from __future__ import annotations

import numpy as np
import pytest

import heartspline as hs
from heartspline.errors import FitError
from heartspline.fitting.graph import (
    MAX_GAP_DEG,
    MAX_LAYERED,
    MAX_OPEN,
    MAX_SPREAD,
    NECK,
    graph_measures,
)
from heartspline.fitting.prepare import prepare
from heartspline.geometry import AxisFrame
from heartspline.geometry.cylindrical import to_cylindrical
from heartspline.phantom.meshes import lv_mesh

from shapes import prolate

RNG_SEED = 11


def _sphere(rng: np.random.Generator, n: int, centre, radius: float) -> np.ndarray:
    p = rng.normal(size=(n, 3))
    return np.asarray(centre) + radius * p / np.linalg.norm(p, axis=1, keepdims=True)


def _torus(rng: np.random.Generator, n: int, big: float = 30.0, small: float = 10.0):
    u, w = rng.uniform(0, 2 * np.pi, (2, n))
    ring = big + small * np.cos(w)
    return np.c_[ring * np.cos(u), ring * np.sin(u), small * np.sin(w)]


def _overhang(rng: np.random.Generator, n: int) -> np.ndarray:
    """A cup whose meridian curls back down outside its rim (a C-shaped meridian)."""
    t, th = 2 * rng.uniform(0, 1, n), rng.uniform(0, 2 * np.pi, n)
    r = np.where(t < 1, 20 * np.sqrt(t), 26 - 6 * np.cos(np.pi * (t - 1)))
    z = np.where(t < 1, 40 * t, 40 + 8 * np.sin(np.pi * (t - 1)) - 20 * (t - 1))
    return np.c_[r * np.cos(th), r * np.sin(th), z]


def _cup(rng: np.random.Generator, n: int) -> np.ndarray:
    th = rng.uniform(0, 2 * np.pi, n)
    return prolate(th, 50 - 50 * np.cos(rng.uniform(0, np.arccos(-0.4), n)))


def _measures(points: np.ndarray, frame: AxisFrame | None = None) -> dict[str, float]:
    prep = prepare(points, frame=frame)
    rtz = to_cylindrical(prep.frame.to_local(points))
    return graph_measures(rtz, *prep.param.uv(rtz))


REFUSED = {
    "torus": (lambda rng: _torus(rng, 20_000), "not a single-valued surface"),
    "thin torus": (lambda rng: _torus(rng, 20_000, 30.0, 5.0),
                   "not a single-valued surface|do not go around"),
    "two blobs side by side": (lambda rng: np.r_[_sphere(rng, 8000, [0, 0, 0], 15),
                                                 _sphere(rng, 8000, [40, 0, 0], 15)],
                               "not a single-valued surface"),
    "two blobs along the axis": (lambda rng: np.r_[_sphere(rng, 8000, [0, 0, 0], 15),
                                                   _sphere(rng, 8000, [0, 0, 40], 15)],
                                 "not a single-valued|returns to the long axis"),
    "C-shaped meridian": (lambda rng: _overhang(rng, 30_000), "not a single-valued surface"),
}


@pytest.mark.parametrize("name", list(REFUSED))
def test_not_a_single_valued_graph_is_a_fit_error(name: str) -> None:
    make, match = REFUSED[name]
    pts = make(np.random.default_rng(RNG_SEED))
    with pytest.raises(FitError, match=match):
        hs.fit_points(pts)


def test_the_measures_separate_the_refused_from_the_accepted_with_margin() -> None:
    rng = np.random.default_rng(RNG_SEED)
    torus = _measures(_torus(rng, 20_000), AxisFrame())  # about its own axis
    assert torus["layered_fraction"] > 4 * MAX_LAYERED and torus["layer_gap_mm"] > 15
    overhang = _measures(_overhang(rng, 30_000))
    assert overhang["layered_fraction"] > 4 * MAX_LAYERED
    blobs = np.r_[_sphere(rng, 8000, [0, 0, 0], 15), _sphere(rng, 8000, [0, 0, 40], 15)]
    assert _measures(blobs, AxisFrame(origin=[0, 0, -15]))["neck_ratio"] < 0.6 * NECK
    with pytest.raises(FitError, match="returns to the long axis"):
        hs.fit_points(blobs, frame=AxisFrame(origin=[0, 0, -15]))
    half = rng.uniform(0, 1.5 * np.pi, 20_000)  # a tube with a quarter missing
    tube = np.c_[25 * np.cos(half), 25 * np.sin(half), rng.uniform(0, 80, 20_000)]
    m = _measures(tube, AxisFrame(origin=[0, 0, 0]))
    assert m["widest_gap_deg"] > MAX_GAP_DEG and m["open_fraction"] > 5 * MAX_OPEN
    for ok in (_cup(rng, 40_000), _cup(rng, 40_000) + rng.normal(0, 2.0, (40_000, 3)),
               lv_mesh(tilt_deg=30, axis=[1, 1, 0]).vertices,
               lv_mesh(tilt_deg=20, n_around=16, n_along=8).vertices):
        m = _measures(ok)
        assert m["layered_fraction"] == 0.0 and m["open_fraction"] == 0.0
        assert m["widest_gap_deg"] < 0.6 * MAX_GAP_DEG and m["neck_ratio"] > 2 * NECK


def test_a_given_frame_skips_the_all_around_test_but_not_the_layers() -> None:
    # the paper's set-up: around a caller's axis only layers and necks are refused
    rng = np.random.default_rng(RNG_SEED)
    cup = _cup(rng, 20_000)
    near = AxisFrame(origin=[8.0, 0.0, 0.0])   # off the centre, inside every ring but the
    m = _measures(cup, near)                    # apex's: fitted, as before
    assert m["spread_fraction"] <= MAX_SPREAD
    hs.fit_points(cup, frame=near)
    wall = AxisFrame(origin=[18.0, 0.0, 0.0])  # the axis runs along the wall, outside the
    m = _measures(cup, wall)                    # lower rings: each ray meets them twice
    assert m["open_fraction"] > MAX_OPEN and m["layered_fraction"] <= MAX_LAYERED
    assert m["spread_fraction"] > MAX_SPREAD    # the sparse-data measure sees the layers
    with pytest.raises(FitError, match="not a single-valued surface"):
        hs.fit_points(cup, frame=wall)
    with pytest.raises(FitError, match="not a single-valued surface"):
        hs.fit_points(_torus(rng, 20_000), frame=AxisFrame())
