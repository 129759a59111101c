"""Figures: every fig_* writes a PNG that is not blank and an SVG whose text says what it shows."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from heartspline.errors import InputError
from heartspline.fitting import distance, fit, fit_points
from heartspline.geometry import AxisFrame
from heartspline.viz.clinical_figures import fig_bullseye, fig_volume_curve
from heartspline.viz.fit_figures import fig_error_by_height, fig_residual_map, rms_by_height
from heartspline.viz.paper_figures import (
    fig_local_modification,
    fig_point_cloud,
    fig_roi,
    fig_slice_fit,
    fig_surface,
)

from shapes import prolate

Z_AXIS = AxisFrame(origin=[0.0, 0.0, 0.0], axis=[0.0, 0.0, 1.0])


def svg_text(path: Path) -> str:
    """All text of an SVG written with svg.fonttype 'none' (text kept as <text>)."""
    return " ".join(re.findall(r"<text[^>]*>([^<]*)</text>", path.read_text()))


def assert_figure(paths: list[Path], stem: str) -> str:
    """Both files written, PNG not blank; returns the SVG's text."""
    import matplotlib.image as mpimg

    png, svg = paths
    assert (png.name, svg.name) == (f"{stem}.png", f"{stem}.svg")
    assert png.stat().st_size > 5_000 and svg.stat().st_size > 5_000
    img = mpimg.imread(png)[..., :3]
    assert img.std() > 0.05  # not a flat image
    assert np.mean(np.any(img < 0.9, axis=-1)) > 0.02  # >2 % of pixels are drawn on
    assert svg.read_text().lstrip().startswith("<?xml")
    assert not list(png.parent.glob(".*.tmp"))  # atomic writes leave no temp files
    return svg_text(svg)


@pytest.fixture(scope="module")
def points() -> np.ndarray:
    rng = np.random.default_rng(1)
    return prolate(rng.uniform(0, 2 * np.pi, 2500), rng.uniform(0, 70, 2500))


@pytest.fixture(scope="module")
def models(points):
    return {k: fit_points(points, k, frame=Z_AXIS) for k in ("cartesian", "cylindrical")}


@pytest.fixture(scope="module")
def phantom():
    """Artificial heart CT (level 1), coarse grid, and the pipeline's contour stack."""
    phantom_mod = pytest.importorskip("heartspline.phantom")
    from heartspline.imaging import extract

    ph = phantom_mod.artificial_heart(1, spacing=(2.0, 1.5, 1.5), supersample=1)
    stack = extract(ph.volume, "outer", n_slices=20)
    hu = ph.truth["hu"]
    mask = ph.volume.data > 0.5 * (hu["air"] + hu["silicone"])
    return ph, stack, mask


@pytest.mark.parametrize("kind", ["cartesian", "cylindrical"])
def test_local_modification_changes_only_the_rectangle(tmp_path, models, kind):
    d = 8.0
    text = assert_figure(fig_local_modification(models[kind], 5, 6, d, tmp_path / "fig3"),
                         "fig3")
    assert "Fig. 3" in text
    outside = float(re.search(r"outside: ([-0-9.e+]+) mm", text).group(1))
    inside = float(re.search(r"inside: ([-0-9.e+]+) mm", text).group(1))
    assert outside == 0.0  # local support: exactly nothing moves outside
    # The peak change is d times the peak of N_i(u) N_j(v): (2/3)^2 = 0.44 on uniform
    # cubic knots; the fitted (arc-length) knots keep it between 0.25 and 0.6.
    assert 0.25 * d < inside < 0.6 * d


def test_local_modification_rejects_the_apex_pole_and_missing_points(tmp_path, models):
    with pytest.raises(InputError, match="apex pole"):
        fig_local_modification(models["cartesian"], 0, 0, 5.0, tmp_path / "pole")
    with pytest.raises(InputError, match="does not exist"):
        fig_local_modification(models["cylindrical"], 16, 3, 5.0, tmp_path / "none")
    assert list(tmp_path.iterdir()) == []


def test_roi_on_phantom_slices(tmp_path, phantom):
    ph, _, mask = phantom
    k = [int(s) for s in np.linspace(5, ph.volume.shape[0] - 8, 4)]
    text = assert_figure(fig_roi(ph.volume, mask, k, tmp_path / "fig4.png"), "fig4")
    assert "Fig. 4" in text and "x (mm)" in text and f"slice {k[0]} " in text
    assert "intensity (HU)" in text
    with pytest.raises(InputError, match="mask has shape"):
        fig_roi(ph.volume, mask[1:], k, tmp_path / "bad")
    with pytest.raises(InputError, match="slices must be"):
        fig_roi(ph.volume, mask, [ph.volume.shape[0]], tmp_path / "bad")


def test_point_cloud_subsamples_large_clouds(tmp_path):
    rng = np.random.default_rng(2)
    many = prolate(rng.uniform(0, 2 * np.pi, 3000), rng.uniform(0, 70, 3000))
    text = assert_figure(fig_point_cloud(many, tmp_path / "fig5", max_points=1000), "fig5")
    assert "Fig. 5" in text and "1000 of 3000 points" in text and "z (mm)" in text
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        fig_point_cloud(many[:, :2], tmp_path / "bad")


def test_slice_fit_on_the_phantom_pipeline(tmp_path, phantom):
    ph, stack, _ = phantom
    model = fit(stack, "cylindrical")
    j = stack.n_slices // 2
    text = assert_figure(fig_slice_fit(ph.volume, stack, model, j, tmp_path / "fig9"), "fig9")
    assert "Figs. 6/7/9" in text and f"slice {j} " in text
    rms = float(re.search(r"distance ([0-9.e+-]+) mm", text).group(1))
    exact = float(np.sqrt(np.mean(distance(model, stack.slice_points(j)) ** 2)))
    assert rms == pytest.approx(exact, rel=5e-3)  # three significant digits
    assert rms < 1.0  # the model passes through its own contour points
    with pytest.raises(InputError, match="out of range"):
        fig_slice_fit(ph.volume, stack, model, stack.n_slices, tmp_path / "bad")


def test_slice_fit_on_real_mri_with_expert_contours(tmp_path):
    """Sunnybrook SC-HF-I-1 at end-diastole: oblique patient geometry, expert endocardium."""
    case_dir = Path(__file__).parents[1] / ".." / "shared" / "data" / "sunnybrook-SC-HF-I-1"
    if not (case_dir / "contours").is_dir():
        pytest.skip(f"real data not found at {case_dir.resolve()} (see shared/data/README.md)")
    from heartspline.io.contours import read_sunnybrook

    case = read_sunnybrook(case_dir)
    stack = case.stack(18, "endo")
    model = fit_points(stack.points, "cylindrical", n_ctrl=(12, 6), frame=stack.frame)
    text = assert_figure(fig_slice_fit(case.volume.phase(18), stack, model, 4,
                                         tmp_path / "sunnybrook"), "sunnybrook")
    rms = float(re.search(r"distance ([0-9.e+-]+) mm", text).group(1))
    assert rms < 2.0  # measured 1.02 mm for a 12 x 6 net on 255 expert points
    assert "x' (mm, long-axis frame)" in text and "intensity (MR units)" in text


@pytest.mark.parametrize(("kind", "fig"), [("cartesian", "Fig. 10"), ("cylindrical", "Fig. 11")])
def test_surface_figures_name_the_paper_figure(tmp_path, models, kind, fig):
    text = assert_figure(fig_surface(models[kind], tmp_path / kind, show_control_net=True),
                         kind)
    assert fig in text and "16 x 12 control points" in text and "z (mm)" in text


def test_residual_map_reports_the_rms(tmp_path, models, points):
    d = distance(models["cylindrical"], points)
    text = assert_figure(fig_residual_map(models["cylindrical"], points, d,
                                            tmp_path / "resid"), "resid")
    assert f"RMS {np.sqrt(np.mean(d**2)):.3g} mm" in text
    assert "point-to-surface distance (mm)" in text
    with pytest.raises(InputError, match="one per point"):
        fig_residual_map(models["cylindrical"], points, d[:-1], tmp_path / "bad")


def test_rms_by_height_matches_a_naive_loop():
    rng = np.random.default_rng(3)
    h = rng.uniform(0, 70, 500)
    d = rng.exponential(0.3, 500)
    edges = np.array([0.0, 10.0, 25.0, 40.0, 70.0, 80.0])
    h[0] = 70.0  # on an inner edge: belongs to the bin [70, 80]
    centres, rms, counts = rms_by_height(h, d, edges)
    for b in range(len(edges) - 1):
        last = b == len(edges) - 2
        sel = (h >= edges[b]) & ((h <= edges[b + 1]) if last else (h < edges[b + 1]))
        assert counts[b] == sel.sum()
        if sel.any():
            assert rms[b] == pytest.approx(np.sqrt(np.mean(d[sel] ** 2)), rel=1e-12)
    assert counts[-1] == 1 and rms[-1] == pytest.approx(d[0])
    np.testing.assert_allclose(centres, [5.0, 17.5, 32.5, 55.0, 75.0])
    assert np.isnan(rms_by_height([1.0], [1.0], [5.0, 6.0])[1][0])
    with pytest.raises(InputError, match="increasing"):
        rms_by_height(h, d, [0.0, 0.0])


def test_error_by_height_compares_models(tmp_path, models, points):
    errors = {k: (points[:, 2], distance(m, points)) for k, m in models.items()}
    text = assert_figure(fig_error_by_height(errors, tmp_path / "height"), "height")
    assert "bottom of the heart" in text and "cartesian" in text and "cylindrical" in text
    with pytest.raises(InputError, match="errors is empty"):
        fig_error_by_height({}, tmp_path / "bad")


def test_volume_curve_gives_the_sunnybrook_ef(tmp_path):
    t = np.arange(20) * 45.0
    v = 166.3 + 25.0 * np.cos(2 * np.pi * (t - t[18]) / (20 * 45.0))
    v[18], v[7] = 191.3, 141.3  # the data README's EDV and ESV
    text = assert_figure(fig_volume_curve(t, v, 18, 7, tmp_path / "curve"), "curve")
    assert "EF 26.1 %" in text and "EDV 191.3 ml" in text and "SV 50.0 ml" in text
    assert "time (ms)" in text and "volume (ml)" in text
    with pytest.raises(InputError, match="out of range"):
        fig_volume_curve(t, v, 20, 7, tmp_path / "bad")


def test_bullseye_places_17_segments_in_the_aha_layout(tmp_path):
    values = np.arange(1.0, 18.0) * 0.5
    values[16] = np.nan
    paths = fig_bullseye(values, tmp_path / "bull", label="wall thickness (mm)")
    assert_figure(paths, "bull")
    svg = paths[1].read_text()
    pos = {}
    for seg in range(1, 18):
        m = re.search(rf'<g id="aha-segment-{seg}">\s*<text[^>]*x="([-0-9.]+)" y="([-0-9.]+)"'
                      rf'[^>]*>{seg}</text>', svg)
        assert m, f"segment {seg} missing"
        pos[seg] = np.array([float(m.group(1)), -float(m.group(2))])  # SVG y points down
    c = pos[17]
    rel = {s: p - c for s, p in pos.items()}
    radius = {s: float(np.hypot(*r)) for s, r in rel.items()}
    assert radius[17] < 1e-6
    assert min(radius[s] for s in range(1, 7)) > max(radius[s] for s in range(7, 13))
    assert min(radius[s] for s in range(7, 13)) > max(radius[s] for s in range(13, 17))
    for ring in (range(1, 7), range(7, 13)):  # anterior top, septum left, counter-clockwise
        ang = [np.degrees(np.arctan2(rel[s][1], rel[s][0])) % 360 for s in ring]
        np.testing.assert_allclose(ang, [90, 150, 210, 270, 330, 30], atol=0.5)
    ang = [np.degrees(np.arctan2(rel[s][1], rel[s][0])) % 360 for s in range(13, 17)]
    np.testing.assert_allclose(ang, [90, 180, 270, 0], atol=0.5)
    text = svg_text(paths[1])
    assert "8.0" in text and "n/a" in text and "wall thickness (mm)" in text
    with pytest.raises(InputError, match="17 AHA segments"):
        fig_bullseye(values[:16], tmp_path / "bad")


def test_a_heavy_3d_scatter_is_one_image_in_the_svg(tmp_path):
    """mplot3d's scatter rasterized in the SVG like any collection over RASTER_ABOVE."""
    rng = np.random.default_rng(4)
    pts = prolate(rng.uniform(0, 2 * np.pi, 3000), rng.uniform(0, 70, 3000))
    svg = fig_point_cloud(pts, tmp_path / "cloud")[1].read_text()
    assert svg.count("<use") < 100 and "<image" in svg


def test_png_holds_the_pixels_savefig_draws(tmp_path):
    """save_figure's one-pass opaque RGB PNG: savefig's RGBA pixels, alpha 255 dropped."""
    import matplotlib.image as mpimg

    from heartspline.viz._draw import new_figure, save_figure

    def figure():
        fig = new_figure((4.0, 3.0))
        ax = fig.add_subplot(1, 1, 1)
        ax.plot([0, 1, 2], [1, 0, 2], "o-")
        ax.set_title("three points")
        fig.colorbar(ax.imshow(np.arange(12.0).reshape(3, 4)), ax=ax)
        return fig

    png = save_figure(figure(), tmp_path / "ours")[0]
    figure().savefig(tmp_path / "ref.png", dpi=figure().dpi)
    ours, ref = mpimg.imread(png), mpimg.imread(tmp_path / "ref.png")
    assert ours.shape[-1] == 3 and np.all(ref[..., 3] == 1.0)
    np.testing.assert_array_equal(ours, ref[..., :3])


def test_png_bytes_decode_to_the_canvas_pixels_at_the_figure_resolution():
    """Our Up-filtered PNG: PIL reads back the RGB of the canvas exactly, and its dpi."""
    import io

    from PIL import Image

    from heartspline.viz._draw import DPI, png_bytes

    rng = np.random.default_rng(3)
    rgba = rng.integers(0, 256, (37, 53, 4), dtype=np.uint8)
    rgba[10:20] = 255  # uniform rows, as the figures' white margins
    im = Image.open(io.BytesIO(png_bytes(rgba, DPI)))
    assert im.mode == "RGB" and im.size == (53, 37)
    assert im.info["dpi"] == pytest.approx((DPI, DPI), abs=0.01)  # whole pixels per metre
    np.testing.assert_array_equal(np.asarray(im), rgba[..., :3])


@pytest.mark.parametrize("shape", [(73, 41), (10, 7), (101, 101)])
def test_plot_facets_draws_the_pixels_of_plot_surface(shape):
    """The vectorised per-facet colours give plot_surface's collection, pixel for pixel."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from heartspline.viz._draw import axes_3d, fixed_grid, new_figure, plot_facets

    u = np.linspace(0.0, 2.0 * np.pi, shape[0])[:, None]
    v = np.linspace(0.0, 1.0, shape[1])[None, :]
    grid = np.stack(np.broadcast_arrays(np.cos(u) * (1 + v), np.sin(u) * (1 + v), 3 * v + 0 * u),
                    axis=-1)
    colours = matplotlib.colormaps["viridis"](np.random.default_rng(0).random(shape))
    pixels = []
    for ours in (False, True):
        fig = new_figure((3.0, 3.0))
        cells = fixed_grid(fig, 1, 1, left=0.1, right=0.1, bottom=0.1, top=0.1, wspace=0.0,
                           hspace=0.0)
        ax = axes_3d(fig, cells[0, 0], computed_zorder=False)
        style = {"linewidth": 0.0, "antialiased": False, "shade": True, "zorder": 1}
        if ours:
            plot_facets(ax, grid, colours, **style)
        else:
            ax.plot_surface(grid[..., 0], grid[..., 1], grid[..., 2], facecolors=colours,
                            **style)
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        pixels.append(np.asarray(canvas.buffer_rgba()).copy())
    assert np.array_equal(pixels[0], pixels[1])
