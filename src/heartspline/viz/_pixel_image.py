"""An opaque RGBA image drawn at the canvas's own pixels, without matplotlib's resampling.

``imshow`` of an (H, W, 4) uint8 image on a raster canvas converts it to float32,
resamples it at the output size, divides by alpha and converts it back to bytes: four
passes of 16 bytes per *output* pixel. For a figure-sized mosaic of slices (2123 x 1914
pixels in the demo study's overlays) that is 0.3 s of its 0.67 s. Nearest-neighbour
sampling of an opaque image needs none of it: :class:`PixelImage` picks each output
pixel's source pixel by index arithmetic (the pixel whose area holds the output pixel's
centre) and hands the bytes to the renderer (``RendererBase.draw_image``). That is what
``imshow(..., interpolation="none")`` draws, pixel for pixel, except at ties: where an
edge of the image or of a source pixel falls exactly on an output pixel's centre,
matplotlib's fixed-point resampling may take the neighbour, so that one row or column of
output pixels differs (both are nearest-neighbour images; the tests hold both cases).
Vector canvases (SVG, PDF) get the image at its own resolution, as ``imshow`` gives them,
through a matplotlib ``AxesImage``.

matplotlib is imported at the top: import this module where a figure is drawn.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.artist import Artist, allow_rasterization
from matplotlib.image import AxesImage

__all__ = ["PixelImage", "add_pixel_image"]


class PixelImage(Artist):
    """An opaque (H, W, 4) uint8 image over ``extent`` of an axes, row 0 at the top.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes whose data coordinates ``extent`` is given in; the image is clipped to it.
    rgba : ndarray, shape (H, W, 4), uint8
        Opaque pixels (alpha 255), row 0 drawn at ``extent``'s top.
    extent : tuple of float
        (left, right, bottom, top) in data coordinates, as ``imshow``'s with
        ``origin="upper"``.

    Notes
    -----
    Always clipped to the axes (``set_clip_on`` is not honoured); the artist's alpha and
    filters are not applied (the pixels are opaque); it sets no data limits, so give the
    axes their limits (:func:`add_pixel_image` sets the equal aspect ``imshow`` sets).
    """

    def __init__(self, ax: Any, rgba: np.ndarray, extent: tuple[float, float, float, float]
                 ) -> None:
        super().__init__()
        if rgba.ndim != 3 or rgba.shape[2] != 4 or rgba.dtype != np.uint8:
            raise ValueError(f"expected an (H, W, 4) uint8 image; got {rgba.shape} {rgba.dtype}")
        self._rgba = rgba
        self._extent = extent
        self._ax = ax
        self.axes = ax
        self.set_figure(ax.figure)
        self.set_transform(ax.transData)
        self.set_clip_path(ax.patch)
        self._vector = AxesImage(ax, origin="upper", interpolation="none", extent=extent)
        self._vector.set_data(rgba)
        self._vector.set_transform(ax.transData)
        self._vector.set_clip_path(ax.patch)

    @allow_rasterization
    def draw(self, renderer: Any) -> None:
        """Draw the image: resampled here on raster canvases, whole on vector ones."""
        if not self.get_visible():
            return
        if renderer.option_scale_image():       # a vector canvas takes the image as is
            self._vector.draw(renderer)
            return
        left, right, bottom, top = self._extent
        (x0, y0), (x1, y1) = self.get_transform().transform([(left, bottom), (right, top)])
        clip = self._ax.bbox
        # the output pixels whose centres the clipped image covers (matplotlib's rounding)
        px0 = int(np.floor(max(min(x0, x1), clip.x0) + 0.5))
        px1 = int(np.floor(min(max(x0, x1), clip.x1) + 0.5))
        py0 = int(np.ceil(max(min(y0, y1), clip.y0) - 0.5))
        py1 = int(np.ceil(min(max(y0, y1), clip.y1) - 0.5))
        if px1 <= px0 or py1 <= py0:
            return
        h, w = self._rgba.shape[:2]
        # each output pixel centre's position in the image, in pixels from its left and
        # from its top (row 0 at ``top``); nearest neighbour is the floor
        cols = np.floor((np.arange(px0, px1) + 0.5 - x0) / (x1 - x0) * w).astype(np.intp)
        rows = np.floor((np.arange(py0, py1) + 0.5 - y1) / (y0 - y1) * h).astype(np.intp)
        np.clip(cols, 0, w - 1, out=cols)
        np.clip(rows, 0, h - 1, out=rows)
        gc = renderer.new_gc()
        gc.set_clip_rectangle(clip)
        # the renderer takes the bottom row first
        renderer.draw_image(gc, px0, py0, self._rgba[rows[:, None], cols[None, :]])
        gc.restore()
        self.stale = False


def add_pixel_image(ax: Any, rgba: np.ndarray, extent: tuple[float, float, float, float]
                    ) -> PixelImage:
    """Add :class:`PixelImage` to ``ax`` with equal aspect, as ``imshow`` sets it."""
    image = PixelImage(ax, rgba, extent)
    ax.add_artist(image)
    ax.set_aspect("equal")
    return image
