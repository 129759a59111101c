"""The pixel-indexed image artist against matplotlib's ``imshow`` and a per-pixel reference."""

from __future__ import annotations

import io

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.backends.backend_svg import FigureCanvasSVG  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from heartspline.viz._pixel_image import PixelImage, add_pixel_image  # noqa: E402

DPI = 110


def _image(h: int, w: int, seed: int = 0) -> np.ndarray:
    rgba = np.random.default_rng(seed).integers(0, 256, (h, w, 4), dtype=np.uint8)
    rgba[..., 3] = 255
    return rgba


def _figure(rgba: np.ndarray, mine: bool, size: tuple[float, float], rect: tuple,
            flip_y: bool, zoom: float) -> tuple[Figure, object]:
    h, w = rgba.shape[:2]
    fig = Figure(size, dpi=DPI)
    ax = fig.add_axes(rect)
    extent = (-0.5, w - 0.5, h - 0.5, -0.5)
    if mine:
        add_pixel_image(ax, rgba, extent)
    else:
        ax.imshow(rgba, origin="upper", interpolation="none", extent=extent)
    # a view that cuts the image (clipping) or shows all of it
    ax.set_xlim(-0.5, (w - 0.5) * zoom)
    ax.set_ylim(((h - 0.5) * zoom, -0.5) if flip_y else (-0.5, (h - 0.5) * zoom))
    ax.set_axis_off()                    # as in the figures: no spine hides an edge pixel
    return fig, ax


def _draw(fig: Figure) -> tuple[np.ndarray, str]:
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    svg = io.StringIO()
    with matplotlib.rc_context({"svg.hashsalt": "test"}):      # clip-path ids repeatable
        FigureCanvasSVG(fig).print_svg(svg, metadata={"Date": None})
    return np.asarray(canvas.buffer_rgba()).copy(), svg.getvalue()


@pytest.mark.parametrize(("shape", "size", "rect", "flip_y", "zoom"), [
    ((173, 241), (8.3, 7.1), (0.03, 0.07, 0.93, 0.86), True, 1.0),    # upsampled
    ((400, 650), (3.1, 2.3), (0.11, 0.13, 0.77, 0.71), True, 1.0),    # downsampled
    ((37, 29), (4.0, 5.0), (0.2, 0.1, 0.6, 0.8), False, 1.0),         # y not inverted
    ((120, 90), (5.0, 4.0), (0.1, 0.1, 0.8, 0.8), True, 0.6),         # clipped by the axes
])
def test_pixels_and_svg_are_those_of_imshow(shape, size, rect, flip_y, zoom):
    rgba = _image(*shape)
    want_png, want_svg = _draw(_figure(rgba, False, size, rect, flip_y, zoom)[0])
    got_png, got_svg = _draw(_figure(rgba, True, size, rect, flip_y, zoom)[0])
    assert got_png.shape == want_png.shape
    assert np.array_equal(got_png, want_png)
    assert got_svg == want_svg


@pytest.mark.parametrize(("shape", "rect", "flip_y"), [
    ((61, 83), (0.2 / 7.0, 0.45 / 6.0, 1 - 0.4 / 7.0, 1 - 1.1 / 6.0), True),  # half-pixel edges
    ((50, 50), (0.1, 0.1, 0.8, 0.8), False),
])
def test_each_output_pixel_shows_the_source_pixel_under_its_centre(shape, rect, flip_y):
    """Written plainly, pixel by pixel: the output pixel whose centre lies in the image
    shows the source pixel whose area holds that centre (where a centre falls on an edge,
    matplotlib's own resampling may take the neighbour: the module docstring)."""
    rgba = _image(*shape, seed=1)
    h, w = shape
    fig, ax = _figure(rgba, True, (7.0, 6.0), rect, flip_y, 1.0)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    png = np.asarray(canvas.buffer_rgba())
    height = png.shape[0]
    (x0, y0), (x1, y1) = ax.transData.transform([(-0.5, h - 0.5), (w - 0.5, -0.5)])
    checked = 0
    for py in range(int(np.floor(min(y0, y1))), int(np.ceil(max(y0, y1)))):
        for px in range(int(np.floor(x0)), int(np.ceil(x1))):
            fx = (px + 0.5 - x0) / (x1 - x0)            # 0..1 from the image's left
            fy = (py + 0.5 - y1) / (y0 - y1)            # 0..1 from the image's top
            if not (0 < fx < 1 and 0 < fy < 1) or 0.0 in (fx * w % 1, fy * h % 1):
                continue                                 # outside, or a tie
            col, row = int(fx * w), int(fy * h)
            assert np.array_equal(png[height - 1 - py, px, :3], rgba[row, col, :3]), (px, py)
            checked += 1
    assert checked > 0.9 * (abs(x1 - x0) * abs(y1 - y0))


def test_only_opaque_bytes_are_taken():
    ax = Figure().add_subplot()
    with pytest.raises(ValueError, match="uint8"):
        PixelImage(ax, np.zeros((4, 4, 4)), (0, 1, 0, 1))
