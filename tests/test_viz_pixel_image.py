"""The pixel-indexed image artist against matplotlib's own ``imshow``."""

from __future__ import annotations

import io

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: E402
from matplotlib.backends.backend_svg import FigureCanvasSVG  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from heartspline.viz._pixel_image import PixelImage, add_pixel_image  # noqa: E402


def _image(h: int, w: int, seed: int = 0) -> np.ndarray:
    rgba = np.random.default_rng(seed).integers(0, 256, (h, w, 4), dtype=np.uint8)
    rgba[..., 3] = 255
    return rgba


def _draw(rgba: np.ndarray, mine: bool, size: tuple[float, float], rect: tuple, flip_y: bool,
          zoom: float) -> tuple[np.ndarray, str]:
    h, w = rgba.shape[:2]
    fig = Figure(size, dpi=110)
    ax = fig.add_axes(rect)
    extent = (-0.5, w - 0.5, h - 0.5, -0.5)
    if mine:
        add_pixel_image(ax, rgba, extent)
    else:
        ax.imshow(rgba, origin="upper", interpolation="none", extent=extent)
    # a view that cuts the image (clipping) or shows all of it
    ax.set_xlim(-0.5, (w - 0.5) * zoom)
    ax.set_ylim(((h - 0.5) * zoom, -0.5) if flip_y else (-0.5, (h - 0.5) * zoom))
    ax.plot([0, w / 2], [0, h / 3], color="red")         # drawn over the image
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
    want_png, want_svg = _draw(rgba, False, size, rect, flip_y, zoom)
    got_png, got_svg = _draw(rgba, True, size, rect, flip_y, zoom)
    assert got_png.shape == want_png.shape
    assert np.array_equal(got_png, want_png)
    assert got_svg == want_svg


def test_only_opaque_bytes_are_taken():
    ax = Figure().add_subplot()
    with pytest.raises(ValueError, match="uint8"):
        PixelImage(ax, np.zeros((4, 4, 4)), (0, 1, 0, 1))
