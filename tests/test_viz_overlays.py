"""Slice overlays: the drawn cut of each model lies on its contour points, slice by slice."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from heartspline import fit
from heartspline.errors import InputError
from heartspline.imaging.extract import extract_pair
from heartspline.phantom import lv_phantom
from heartspline.viz.clinical_figures import fig_slice_overlays, slice_intersections

CASE = Path(__file__).parents[1] / ".." / "shared" / "data" / "sunnybrook-SC-HF-I-1"


def point_to_segments(points: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance of each 2-D point (N, 2) to the nearest of the segments (K, 2, 2)."""
    a, ab = segments[:, 0], segments[:, 1] - segments[:, 0]
    t = np.einsum("nkd,kd->nk", points[:, None] - a[None], ab) / (ab**2).sum(-1)
    foot = a[None] + np.clip(t, 0.0, 1.0)[..., None] * ab[None]
    return np.linalg.norm(points[:, None] - foot, axis=-1).min(axis=1)


def contour_pixels(volume, stack, k: int) -> np.ndarray:
    idx = volume.world_to_index(stack.points)
    return idx[np.rint(idx[:, 0]) == k][:, [2, 1]]


def assert_written(paths: list[Path], stem: str) -> str:
    """PNG and SVG both written and drawn on; returns the SVG."""
    import matplotlib.image as mpimg

    png, svg = paths
    assert (png.name, svg.name) == (f"{stem}.png", f"{stem}.svg")
    assert mpimg.imread(png)[..., :3].std() > 0.05
    assert not list(png.parent.glob(".*.tmp"))
    return svg.read_text()


@pytest.fixture(scope="module")
def lv():
    """LV phantom as a short-axis stack (6 mm slices), contours on its own slices, fits."""
    ph = lv_phantom("ed", spacing=(6.0, 1.2, 1.2), supersample=2)
    endo, epi = extract_pair(ph.volume, axis="z", n_angles=48)
    stacks = {"endo": endo, "epi": epi}
    return ph, stacks, {k: fit(s) for k, s in stacks.items()}


def test_cut_lies_on_the_contour_points_of_the_mid_slice(lv):
    ph, stacks, models = lv
    vol = ph.volume
    for name, stack in stacks.items():
        ks = np.unique(np.rint(vol.world_to_index(stack.points)[:, 0]).astype(int))
        k = int(ks[len(ks) // 2])
        cut = slice_intersections(vol, models[name], [k])[k]
        pts = contour_pixels(vol, stack, k)
        assert len(pts) >= 40 and len(cut) > 100
        # Every input point is within a pixel of the drawn curve (measured <= 0.13 px) ...
        assert point_to_segments(pts, cut).max() < 1.0
        # ... and the curve is a closed loop around them: every end point is shared by
        # exactly two segments, and no part of it strays more than a pixel from them.
        ends = np.round(cut.reshape(-1, 2), 9)
        _, counts = np.unique(ends, axis=0, return_counts=True)
        assert set(counts.tolist()) == {2}
        ring = np.concatenate([pts, pts[:1]])
        ring_segments = np.stack([ring[:-1], ring[1:]], axis=1)
        assert point_to_segments(cut.reshape(-1, 2), ring_segments).max() < 1.0


def test_cut_matches_the_analytic_truth_in_millimetres(lv):
    """Independent of the pixel mapping: the cut's world points lie on the true surface."""
    ph, _, models = lv
    vol = ph.volume
    k = vol.shape[0] // 2
    for name, model in models.items():
        cut = slice_intersections(vol, model, [k])[k].reshape(-1, 2)
        idx = np.column_stack([np.full(len(cut), float(k)), cut[:, 1], cut[:, 0]])
        world = vol.index_to_world(idx)
        assert np.abs(world[:, 2] - vol.index_to_world([k, 0, 0])[2]).max() < 1e-9
        # Extraction + fit error of the model, mm (measured 0.09 endo, 0.14 epi).
        assert ph.surfaces[name].distance(world).max() < 0.3


def test_figure_labels_every_surface_and_slice(tmp_path, lv):
    ph, stacks, models = lv
    svg = assert_written(fig_slice_overlays(ph.volume, models, tmp_path / "ov",
                                            contours=stacks, slices=range(3, 15)), "ov")
    for name in ("endo", "epi"):
        assert f"{name} model" in svg and f"{name} contour points" in svg
        assert len(re.findall(rf'<g id="overlay-{name}-slice-\d+"', svg)) == 12
    assert "slice 3 (+0.0 mm)" in svg and "slice 14 (+66.0 mm)" in svg
    assert "pixels 1.2 x 1.2 mm" in svg


def test_a_dense_ct_shows_40_slices_spanning_the_models(tmp_path, lv):
    """The same LV on 1 mm slices (about 100): 40 panels from apex to base, not 100,
    from the first to the last slice any surface cuts (the phantom's base lies on a
    slice's plane, so whether the epicardium's or the endocardium's base reaches that
    slice is a matter of micrometres)."""
    models = lv[2]
    dense = lv_phantom("ed", spacing=(1.0, 2.5, 2.5), supersample=1).volume
    assert dense.shape[0] > 80
    svg = assert_written(fig_slice_overlays(dense, models, tmp_path / "ct"), "ct")
    shown = sorted({int(k) for k in re.findall(r'<g id="overlay-epi-slice-(\d+)"', svg)})
    cut = sorted({k for m in models.values()
                  for k, c in slice_intersections(dense, m).items() if len(c)})
    assert 38 <= len(shown) <= 40 and (shown[0], shown[-1]) == (cut[0], cut[-1])


def test_bad_requests_say_what_to_pass(tmp_path, lv):
    ph, _, models = lv
    with pytest.raises(InputError, match="models is empty"):
        fig_slice_overlays(ph.volume, {}, tmp_path / "bad")
    with pytest.raises(InputError, match=r"slices must be indices in 0\.\.17"):
        fig_slice_overlays(ph.volume, models, tmp_path / "bad", slices=[18])
    assert list(tmp_path.iterdir()) == []


def test_sunnybrook_overlays_follow_the_expert_contours(tmp_path):
    """Real cine MRI, oblique patient geometry: ED endo and epi over all 12 slices."""
    if not (CASE / "contours").is_dir():
        pytest.skip(f"Sunnybrook case not found at {CASE.resolve()} (see shared/data/README.md)")
    from heartspline.io import read

    case = read(CASE)
    stacks = {k: case.stack(18, k) for k in ("endo", "epi")}
    models = {k: fit(s) for k, s in stacks.items()}
    with pytest.raises(InputError, match="pass phase="):
        fig_slice_overlays(case.volume, models, tmp_path / "bad")
    svg = assert_written(fig_slice_overlays(case.volume, models, tmp_path / "sb", phase=18,
                                            contours=stacks), "sb")
    assert len(re.findall(r'<g id="overlay-endo-slice-\d+"', svg)) == 12
    vol = case.volume
    for name, stack in stacks.items():
        k = stack.meta["volume_slices"][stack.n_slices // 2]
        d = point_to_segments(contour_pixels(vol, stack, k),
                              slice_intersections(vol, models[name], [k])[k])
        # A smooth 16 x 12 net against hand-drawn polygons on 1.37 mm pixels: within about
        # a pixel everywhere (measured RMS 0.24 px, max 0.67 endo / 0.78 epi).
        assert np.sqrt(np.mean(d**2)) < 0.5 and d.max() < 1.5, (name, d.max())
