"""The heart found unaided in CT (imaging.ct_heart) and masks as graphs (imaging.star).

Analytic shapes check the ray sampling exactly; the shared chest CTA checks the
segmentation against its TotalSegmentator mask (bounds a little wider than measured,
values in the comments; docs/accuracy_ct.md has the full study).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from heartspline.analysis.measure import model_volume_ml
from heartspline.errors import InputError
from heartspline.fitting import fit
from heartspline.geometry.frames import AxisFrame
from heartspline.imaging import Volume
from heartspline.imaging.ct_heart import CTHeart, segment_ct_heart
from heartspline.imaging.star import star_axis, star_measures, star_stack

CT = Path(__file__).parents[1] / ".." / "shared" / "data" / "ct-cta-crop"
SEMI = (30.0, 22.0, 18.0)  # ellipsoid semi-axes along world (z, y, x), mm


def _ellipsoid(spacing: float = 1.0) -> tuple[Volume, float]:
    """A tilted-free ellipsoid mask (1 mm voxels) and its exact volume, ml."""
    n = int(2 * max(SEMI) / spacing) + 8
    g = (np.mgrid[0:n, 0:n, 0:n] - (n - 1) / 2) * spacing
    inside = sum((gi / a) ** 2 for gi, a in zip(g, SEMI, strict=True)) <= 1.0
    return (Volume.from_spacing(inside.astype(np.uint8), (spacing,) * 3),
            4.0 / 3.0 * np.pi * np.prod(SEMI) / 1000.0)


def _centre(vol: Volume) -> np.ndarray:
    return vol.index_to_world((np.asarray(vol.data.shape) - 1) / 2.0)


def test_star_stack_of_an_ellipsoid_keeps_its_volume_and_surface() -> None:
    vol, exact = _ellipsoid()
    frame = AxisFrame(origin=_centre(vol), axis=[0.0, 0.0, 1.0])  # world z = array axis 0
    stack = star_stack(vol, frame, n_angles=90, step_mm=1.0)
    # equal-area radii sum to the sampled mask: measured -0.1 % of the exact volume
    assert stack.meta["volume_ml"] == pytest.approx(exact, rel=0.01)
    q = stack.points - _centre(vol)
    # semi-axes in world (x, y, z) order: x <-> array axis 2
    level = np.sqrt((q[:, 0] / SEMI[2]) ** 2 + (q[:, 1] / SEMI[1]) ** 2
                    + (q[:, 2] / SEMI[0]) ** 2)
    # within a voxel of the surface, except the pole rings (fewer than 1 in 20 points)
    assert np.mean(np.abs(level - 1.0) * min(SEMI) < 1.0) > 0.95
    model = fit(stack, n_ctrl=(16, 12))
    assert model_volume_ml(model) == pytest.approx(exact, rel=0.02)  # measured +0.3 %


def test_star_measures_see_a_convex_body_whole_and_miss_a_torus_hole() -> None:
    vol, _ = _ellipsoid()
    frame = AxisFrame(origin=_centre(vol), axis=[0.0, 0.0, 1.0])
    convex = star_measures(vol, frame, n_angles=48, step_mm=2.0, dr_mm=0.5)
    assert abs(convex.excess) < 0.03 and convex.coverage == 1.0
    n = 80
    g = np.mgrid[0:n, 0:n, 0:n] - (n - 1) / 2
    rho = np.hypot(g[1], g[2])
    torus = ((rho - 25.0) ** 2 + g[0] ** 2 <= 8.0**2).astype(np.uint8)
    tv = Volume.from_spacing(torus, (1.0, 1.0, 1.0))
    # about its own axis the torus's hole is hidden: the hull at height z is the disc of
    # radius R + w, w = sqrt(a^2 - z^2), so hull = pi (2 a R^2 + pi a^2 R + 4 a^3 / 3)
    # against 2 pi^2 R a^2: excess 0.563 for R = 25, a = 8
    big, a = 25.0, 8.0
    exact = np.pi * (2 * a * big**2 + np.pi * a**2 * big + 4 * a**3 / 3) / (
        2 * np.pi**2 * big * a**2) - 1.0
    holed = star_measures(tv, AxisFrame(origin=_centre(tv), axis=[0.0, 0.0, 1.0]),
                          n_angles=90, step_mm=1.0, dr_mm=0.5)
    assert holed.excess == pytest.approx(exact, abs=0.05)


def test_star_axis_prefers_the_axis_that_sees_a_bent_body() -> None:
    # an "L": a long bar along world x and a foot along z at one end. Every plane across
    # the bar's axis cuts a rectangle around it (a graph, no excess); across the foot's
    # axis the bar is a side arm that the axis cannot see whole
    n = 70
    m = np.zeros((n, n, n), np.uint8)
    m[28:42, 28:42, 5:65] = 1          # bar along x (array axis 2), 60 mm
    m[28:60, 28:42, 5:19] = 1          # foot along z (array axis 0)
    vol = Volume.from_spacing(m, (1.0, 1.0, 1.0))
    found = star_axis(vol, n_directions=30)
    assert abs(found.frame.axis[0]) > np.cos(np.radians(10.0))   # measured 5 degrees
    assert found.excess < 0.02


def test_segment_refuses_a_scan_without_contrast() -> None:
    flat = Volume.from_spacing(np.full((20, 20, 20), 40, np.int16), (1.5, 1.5, 1.5))
    with pytest.raises(InputError, match="contrast-enhanced CT"):
        segment_ct_heart(flat)


@pytest.fixture(scope="module")
def real() -> tuple[CTHeart, Volume]:
    if not (CT / "ct.nii.gz").exists():
        pytest.skip(f"real data not found at {CT} (the shared data folder is absent)")
    from heartspline.io import read

    return segment_ct_heart(read(CT / "ct.nii.gz")), read(CT / "heart_mask.nii.gz")


def test_real_cta_heart_agrees_with_the_totalsegmentator_mask(
        real: tuple[CTHeart, Volume]) -> None:
    seg, ref = real
    mine = np.asarray(seg.heart.data) > 0
    theirs = np.asarray(ref.data) > 0
    # measured 696.5 ml (+4.1 %) against 668.8 ml, Dice 0.868
    assert seg.heart_ml == pytest.approx(668.8, rel=0.08)
    assert 2 * (mine & theirs).sum() / (mine.sum() + theirs.sum()) > 0.85
    model = fit(seg.stack, n_ctrl=(24, 16))           # the graph check passes
    assert model_volume_ml(model) == pytest.approx(668.8, rel=0.08)


def test_real_cta_lv_blood_pool_is_a_contrast_chamber_inside_the_heart(
        real: tuple[CTHeart, Volume]) -> None:
    seg, ref = real
    lv = np.asarray(seg.lv_blood.data) > 0
    theirs = np.asarray(ref.data) > 0
    assert theirs[lv].mean() > 0.98                       # measured 1.00
    assert seg.report["lv_inside_heart"] == 1.0
    assert 30.0 < seg.lv_ml < 250.0                        # measured 58 ml
    assert 300.0 < seg.report["lv_mean_hu"] < 600.0        # measured 414 HU
    assert seg.lv_stack.label == "endo"
    assert model_volume_ml(fit(seg.lv_stack, n_ctrl=(16, 12))) == pytest.approx(
        seg.lv_ml, rel=0.1)


def test_real_cta_segmentation_is_repeated_at_two_other_blurs(
        real: tuple[CTHeart, Volume]) -> None:
    seg, _ = real
    st = seg.report["stability"]
    assert st["smooth_mm"] == [1.25, 1.5, 1.75]
    assert st["heart_ml"][1] == pytest.approx(seg.heart_ml) and st["lv_ml"][1] == seg.lv_ml
    # measured 689 / 696 / 791 ml and 61 / 58 / 23 ml: the instability itself, which a
    # more robust chamber split would remove (then these two bounds are to be rewritten)
    assert st["heart_ml"][0] == pytest.approx(seg.heart_ml, rel=0.03)
    assert st["heart_ml"][2] > 1.1 * seg.heart_ml and st["lv_ml"][2] < 0.5 * seg.lv_ml


def test_ct_stability_warnings_name_the_spread_beyond_its_bound() -> None:
    from heartspline.study.inputs import ct_stability_warnings

    steady = {"smooth_mm": [1.25, 1.5, 1.75], "heart_ml": [690.0, 696.0, 710.0],
              "lv_ml": [60.0, 58.0, 57.0]}   # 2.9 % and 5.2 %: within 5 and 10 %
    assert ct_stability_warnings(steady) == []
    jumpy = {**steady, "lv_ml": [61.0, 58.0, 23.0]}
    (line,) = ct_stability_warnings(jumpy)
    assert "LV blood pool" in line and "61, 58, 23 ml" in line
    lost = {**steady, "heart_ml": [690.0, 696.0, None]}  # no LV at one blur: unknown
    assert "696, none ml" in ct_stability_warnings(lost)[0]


@pytest.mark.parametrize(("phase", "oblique", "noise"),
                         [("ed", False, 0.0), ("es", False, 30.0), ("es", True, 15.0)])
def test_lv_phantom_blood_pool_matches_its_true_cavity(phase: str, oblique: bool,
                                                       noise: float) -> None:
    from heartspline import phantom

    ph = phantom.lv_phantom(phase, oblique=oblique, noise_hu=noise)
    seg = segment_ct_heart(ph.volume)
    true_ml = ph.surfaces["endo"].volume_ml()
    # measured +1.0 % (ED, 0 HU), +0.9 % (ES, 30 HU): blood 350 HU against a myocardium
    # of 80 HU, cut at 200 HU, 15 HU below their midpoint; +0.2 % (oblique ES, whose
    # narrow cavity splits into two basins that the like-wall rule joins: -13 % without)
    assert seg.lv_ml == pytest.approx(true_ml, rel=0.02)
    assert model_volume_ml(fit(seg.lv_stack, n_ctrl=(16, 12))) == pytest.approx(true_ml,
                                                                               rel=0.02)


def test_fit_command_on_the_real_cta_finds_the_heart_unaided(tmp_path: Path) -> None:
    """`heartspline fit ct.nii.gz` with no option: the chest-CT path, both surfaces, the
    heart's volume within 5 % of the reference mask, and a warning on what it leaves out;
    the same with ``--method active``; the phantoms stay on the paper's pipeline."""
    import json

    from heartspline.cli import main
    from heartspline.phantom import lv_phantom
    from heartspline.study.segmentation import looks_like_chest_ct

    src = CT / "ct.nii.gz"
    if not src.is_file():
        pytest.skip(f"real CT not found at {src}")
    out = tmp_path / "ct"
    assert main(["fit", str(src), "--out", str(out), "--no-figures", "-q"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["method"].startswith("chest CT")
    assert set(m["surfaces"]) == {"outer", "endo"}
    assert m["surfaces"]["outer"]["volume_ml"] == pytest.approx(668.8, rel=0.05)
    assert any("part of the cavity only" in w for w in m["warnings"])
    assert m["surface"] == "outer"  # the headline: the LV pool found is partial
    # which is no cavity to take EF from
    assert main(["ef", str(src), str(src), "--out", str(tmp_path / "ef"), "--no-figures",
                 "-q"]) == 3
    assert not (tmp_path / "ef").exists()
    # nor from an ECG-gated CT of several phases (it gave EDV 57.8 ml with exit 0)
    from heartspline.imaging.readers import read_nifti
    from heartspline.imaging.volume import Volume
    from heartspline.imaging.writers import write_nifti

    ct = read_nifti(src)
    gated = write_nifti(Volume(np.stack([ct.data] * 3), ct.affine, None,
                               np.array([0.0, 300.0, 600.0]), dict(ct.meta)),
                        tmp_path / "gated.nii.gz")
    assert main(["ef", str(gated), "--out", str(tmp_path / "ef4d"), "--no-figures",
                 "-q"]) == 3
    assert not (tmp_path / "ef4d").exists()
    # the chain stands near a jump on this scan (1.75 mm of blur: 791 ml, LV 23 ml): said
    assert any("hinges on the image's blur" in w and "LV blood pool" in w
               for w in m["warnings"])
    assert not looks_like_chest_ct(lv_phantom("ed", noise_hu=30).volume)
    # --method active takes the same unaided path (the paper's pipeline fails on it)
    out = tmp_path / "ct-active"
    assert main(["fit", str(src), "--method", "active", "--target", "outer", "--out",
                 str(out), "--no-figures", "-q"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["method"].startswith("chest CT") and set(m["surfaces"]) == {"outer"}
