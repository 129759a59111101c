"""Drawing helpers shared by the figure modules (matplotlib, Agg, no pyplot state).

One figure factory and one writer (PNG and SVG with text kept as text, each written
atomically), input checks for point sets and volumes, the grey-level window of an image,
and the small 3-D helpers (sampled surface grid, equal axes, control-net polylines).
matplotlib is imported inside the functions, so importing this module stays cheap.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.imaging.volume import Volume
from heartspline.models.base import SurfaceModel
from heartspline.viz._common import atomic_write

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "DPI",
    "MAX_SCATTER",
    "PNG_COMPRESSION",
    "RASTER_ABOVE",
    "SURFACE_GRID",
    "TITLE_Y",
    "axes_3d",
    "check_3d",
    "check_points",
    "draw_net",
    "equal_3d",
    "fixed_grid",
    "fmt",
    "intensity_label",
    "new_figure",
    "plane_labels",
    "plot_facets",
    "png_bytes",
    "save_figure",
    "side_colorbar",
    "slice_extent",
    "subsample",
    "surface_grid",
    "window",
]

#: Resolution of every figure, dots per inch.
DPI = 110
#: At most this many points in a scatter plot (a seeded subsample beyond).
MAX_SCATTER = 20_000
#: Collections of more elements than this (facets, markers, mesh cells) are drawn as an
#: image inside the SVG: thousands of vector paths cost seconds to write and to display.
RASTER_ABOVE = 1000
#: zlib level of the PNGs: 1 writes them 3-4 times faster than the default 6, 10-15 %
#: larger.
PNG_COMPRESSION = 1
#: PNG filter type of every row (2, "Up": the byte above subtracted). One fixed filter
#: instead of PIL's choice per row among all five: PIL tries each on every row, which
#: costs more than the compression itself; "Up" turns the figures' uniform areas into
#: zeros and keeps the files within 1 % of PIL's.
_PNG_FILTER_UP = 2
#: Height of a 2-D axes' title (``set_title(..., y=TITLE_Y)``), in axes units: where
#: matplotlib puts the title of an axes whose x ticks are at the bottom. Given, the title
#: stays there without matplotlib's search for tick labels it might overlap, which
#: measures every tick label of the axes on each draw (0.05-0.1 s of a figure of a few
#: axes) only to find none. Not for 3-D axes: matplotlib lifts their titles above the box.
TITLE_Y = 1.0
#: u samples (closing the seam) x v samples of a 3-D surface plot.
SURFACE_GRID = (73, 41)


def new_figure(size: tuple[float, float]) -> Figure:
    """Return a new Agg figure of ``size`` (width, height) inches at :data:`DPI`."""
    from matplotlib.figure import Figure

    return Figure(figsize=size, dpi=DPI, layout="constrained")


def fixed_grid(fig: Figure, nrow: int, ncol: int, *, left: float, right: float,
               bottom: float, top: float, wspace: float, hspace: float) -> Any:
    """A grid of axes cells with margins and gaps in inches, and no layout engine.

    For figures whose structure is known in advance: the positions that constrained
    layout would find, without its text-extent passes (a fifth to a half of a small
    figure's drawing time). ``right`` leaves room for a colour bar (:func:`side_colorbar`).

    Returns
    -------
    matplotlib.gridspec.GridSpec
    """
    fig.set_layout_engine("none")
    width, height = fig.get_size_inches()
    cell_w = (width - left - right - (ncol - 1) * wspace) / ncol
    cell_h = (height - bottom - top - (nrow - 1) * hspace) / nrow
    return fig.add_gridspec(nrow, ncol, left=left / width, right=1 - right / width,
                            bottom=bottom / height, top=1 - top / height,
                            wspace=wspace / cell_w, hspace=hspace / cell_h)


def axes_3d(fig: Figure, cell: Any, **kwargs: Any) -> Any:
    """A 3-D axes (mplot3d) filling one cell of :func:`fixed_grid`; ``kwargs`` to Axes3D."""
    return fig.add_axes(cell.get_position(fig).bounds, projection="3d", **kwargs)


def side_colorbar(fig: Figure, mappable: Any, *, right: float, bottom: float, top: float,
                  label: str, shrink: float = 0.8, pad: float = 0.25) -> Any:
    """A vertical colour bar ``pad`` inches right of the grid that ``right`` (inches) ends.

    ``shrink`` of the grid's height, centred on it, 0.15 in wide.
    """
    width, height = fig.get_size_inches()
    span = height - bottom - top
    cax = fig.add_axes(((width - right + pad) / width,
                        (bottom + 0.5 * (1 - shrink) * span) / height,
                        0.15 / width, shrink * span / height))
    return fig.colorbar(mappable, cax=cax, label=label)


def _rasterizable(artist: Any) -> bool:
    """Whether ``artist`` draws through a rasterization-aware ``draw``.

    mplot3d's scatter (``Path3DCollection``) overrides ``draw`` without the decorator
    but draws through ``Collection.draw``, which has it: a ``draw`` anywhere in the
    class's MRO counts.
    """
    return any(getattr(cls.__dict__.get("draw"), "_supports_rasterization", False)
               for cls in type(artist).__mro__)


def _rasterize_heavy(fig: Figure) -> None:
    """Mark each collection of more than :data:`RASTER_ABOVE` elements to be rasterized.

    Affects vector output only: the SVG holds such a surface, scatter or colour mesh as
    one image at :data:`DPI` inside its axes (text, axes and the small artists stay
    vectors); the PNG is the same pixels either way.
    """
    import warnings

    from matplotlib.collections import Collection, QuadMesh

    for ax in fig.axes:
        for artist in ax.get_children():
            if not (isinstance(artist, Collection) and _rasterizable(artist)):
                continue
            n = (int(np.prod(np.shape(artist.get_coordinates())[:2]))
                 if isinstance(artist, QuadMesh)
                 else max(len(artist.get_paths()), len(np.atleast_2d(artist.get_offsets()))))
            if n > RASTER_ABOVE:
                with warnings.catch_warnings():  # a 3-D scatter's own draw has no marker
                    warnings.simplefilter("ignore")
                    artist.set_rasterized(True)


def save_figure(fig: Figure, path: str | Path) -> list[Path]:
    """Write ``fig`` as ``<path>.png`` and ``<path>.svg`` atomically; return both paths.

    Each format is drawn once, straight through its canvas (``savefig`` draws a figure
    with a layout engine twice per format): the PNG first, which computes the layout,
    kept for the SVG. The PNG is opaque RGB at :data:`PNG_COMPRESSION` (the same pixels
    as ``savefig``'s RGBA at zlib level 6, written in a sixth of the time,
    :func:`png_bytes`); collections of more than :data:`RASTER_ABOVE` elements are
    images inside the SVG.
    """
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.backends.backend_svg import FigureCanvasSVG

    base = Path(path)
    if base.suffix.lower() in (".png", ".svg"):
        base = base.with_suffix("")
    png = base.with_name(base.name + ".png")
    svg = base.with_name(base.name + ".svg")
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "heartspline"}):
        agg = FigureCanvasAgg(fig)
        agg.draw()
        data = png_bytes(np.asarray(agg.buffer_rgba()), DPI)
        atomic_write(png, lambda tmp: tmp.write_bytes(data))
        fig.set_layout_engine("none")
        _rasterize_heavy(fig)
        atomic_write(svg, lambda tmp: FigureCanvasSVG(fig).print_svg(
            tmp, metadata={"Date": None}))
    return [png, svg]


def _png_chunk(tag: bytes, data: bytes) -> bytes:
    import struct
    import zlib

    return (struct.pack(">I", len(data)) + tag + data
            + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))


def png_bytes(rgba: np.ndarray, dpi: float = DPI) -> bytes:
    """An (H, W, 4) uint8 canvas as the bytes of an opaque 8-bit RGB PNG (alpha dropped).

    Every row filtered with filter type 2 (``_PNG_FILTER_UP``), one zlib stream at
    :data:`PNG_COMPRESSION`, the resolution in a ``pHYs`` chunk (as PIL writes it). The
    same pixels as PIL's PNG of the image at the same level, in less than half the time.
    """
    import struct
    import zlib

    from PIL import Image

    h, w = rgba.shape[:2]
    # RGBA -> RGB in C: twice as fast as a strided numpy copy
    rgb = np.asarray(Image.frombuffer("RGBA", (w, h), np.ascontiguousarray(rgba), "raw",
                                      "RGBA", 0, 1).convert("RGB")).reshape(h, 3 * w)
    raw = np.empty((h, 3 * w + 1), dtype=np.uint8)
    raw[:, 0] = _PNG_FILTER_UP
    raw[0, 1:] = rgb[0]
    np.subtract(rgb[1:], rgb[:-1], out=raw[1:, 1:])  # modulo 256, as PNG defines it
    ppm = int(dpi / 0.0254 + 0.5)
    return (b"\x89PNG\r\n\x1a\n"
            + _png_chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + _png_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1))
            + _png_chunk(b"IDAT", zlib.compress(raw.data, PNG_COMPRESSION))
            + _png_chunk(b"IEND", b""))


def check_points(points: ArrayLike, what: str = "points") -> FloatArray:
    """Return ``points`` as a finite non-empty (N, 3) float array of world mm, or raise."""
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) == 0:
        raise InputError(f"{what} must be a non-empty (N, 3) array of world mm; got shape "
                         f"{p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{what} contain NaN or inf; remove them before plotting")
    return p


def subsample(n: int, limit: int = MAX_SCATTER, seed: int = 0) -> np.ndarray:
    """Return indices of at most ``limit`` of ``n`` items (all, in order, if n <= limit)."""
    if n <= limit:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, size=limit, replace=False))


def surface_grid(model: SurfaceModel, res: tuple[int, int] = SURFACE_GRID
                 ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """World samples (Mu, Mv, 3) with the seam repeated, and their u, v parameters."""
    u = np.linspace(0.0, 1.0, res[0])
    v = np.linspace(0.0, 1.0, res[1])
    return model.evaluate_grid(u, v), u, v


def _patch_perimeters(grid: FloatArray, rstride: int, cstride: int) -> FloatArray:
    """The facets of ``plot_surface``: each (rstride+1) x (cstride+1) patch's perimeter.

    In its order (matplotlib's ``_array_perimeter``): the first row forward, the last
    column, the last row backward, the first column back up; patches row by row.
    Shape (P, 2 (rstride + cstride), 3).
    """
    di = np.concatenate([np.zeros(cstride, int), np.arange(rstride),
                         np.full(cstride, rstride), np.arange(rstride, 0, -1)])
    dj = np.concatenate([np.arange(cstride), np.full(rstride, cstride),
                         np.arange(cstride, 0, -1), np.zeros(rstride, int)])
    rs = np.arange(0, grid.shape[0] - 1, rstride)
    cs = np.arange(0, grid.shape[1] - 1, cstride)
    rows = (rs[:, None, None] + di[None, None, :]).repeat(len(cs), axis=1)
    cols = (cs[None, :, None] + dj[None, None, :]).repeat(len(rs), axis=0)
    return np.asarray(grid[rows, cols].reshape(len(rs) * len(cs), len(di), 3))


def plot_facets(ax: Any, grid: FloatArray, facecolors: ArrayLike, **kwargs: Any) -> Any:
    """``ax.plot_surface(x, y, z, facecolors=facecolors, **kwargs)``, the same collection.

    matplotlib builds a surface with per-facet colours one facet at a time, and converts
    each colour on its own; here the facets (the same polygons, in the same order, at
    ``plot_surface``'s default 50 x 50 counts) and their colours are whole arrays. Falls
    back to ``plot_surface`` where the strides do not tile the grid or it is not finite.

    Parameters
    ----------
    ax : Axes3D
    grid : ndarray, shape (Mu, Mv, 3)
        World samples of the surface (:func:`surface_grid`).
    facecolors : array_like, shape (Mu, Mv, 4)
        RGBA colour of each sample; a facet takes its first corner's.
    kwargs
        ``shade``, ``lightsource`` and :class:`~mpl_toolkits.mplot3d.art3d.Poly3DCollection`
        keywords, as for ``plot_surface``.
    """
    import matplotlib as mpl
    from mpl_toolkits.mplot3d import art3d

    rc: Any = mpl.rcParams  # a private key, unknown to its type
    rows, cols = grid.shape[:2]
    rstride = int(max(np.ceil(rows / 50), 1))
    cstride = int(max(np.ceil(cols / 50), 1))
    colours = np.asarray(facecolors, dtype=float)
    if ((rows - 1) % rstride or (cols - 1) % cstride or not np.isfinite(grid).all()
            or colours.shape != (rows, cols, 4) or rc["_internal.classic_mode"]):
        return ax.plot_surface(grid[..., 0], grid[..., 1], grid[..., 2],
                               facecolors=facecolors, **kwargs)
    had_data = ax.has_data()
    shade = kwargs.pop("shade", True)
    lightsource = kwargs.pop("lightsource", None)
    colset = colours[:rows - 1:rstride, :cols - 1:cstride].reshape(-1, 4)
    polyc = art3d.Poly3DCollection(_patch_perimeters(grid, rstride, cstride),
                                   edgecolors=colset, facecolors=colset, shade=shade,
                                   lightsource=lightsource, axlim_clip=False, **kwargs)
    ax.add_collection(polyc, autolim="_datalim_only")
    ax.auto_scale_xyz(grid[..., 0], grid[..., 1], grid[..., 2], had_data)
    return polyc


def equal_3d(ax: Any, pts: FloatArray) -> None:
    """Equal mm per unit on the three axes of a 3-D plot, labelled in mm."""
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre, half = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo)) * 1.02 + 1e-9
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")


def draw_net(ax: Any, net: FloatArray, closed: bool, **style: Any) -> None:
    """Draw a (nu, nv, 3) control net as polylines along u (closed) and along v.

    One 3-D line collection (``style``: ``color``, ``linewidth``, ``alpha``, ``zorder``)
    rather than one line artist per row: the same strokes, drawn in one call.
    """
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    rows = np.concatenate([net, net[:1]], axis=0) if closed else net
    lines = [rows[:, j] for j in range(net.shape[1])] + [net[i] for i in range(net.shape[0])]
    ax.add_collection3d(Line3DCollection(lines, **style), autolim=False)


def fmt(value: float, digits: int = 3) -> str:
    """Format ``value`` to ``digits`` significant digits; ``"n/a"`` when not finite."""
    return "n/a" if not np.isfinite(value) else f"{value:.{digits}g}"


def slice_extent(volume: Volume, k: int) -> tuple[tuple[float, float, float, float], str, str]:
    """Return the imshow extent (left, right, bottom, top) of slice k in mm and the axis labels.

    World x and y when the slice's rows and columns run along world x and y; in-plane
    millimetres from voxel (k, 0, 0) otherwise.
    """
    a = volume.affine
    _, ny, nx = volume.shape
    col, row = a[:3, 0], a[:3, 1]
    aligned = (abs(col[1]) + abs(col[2]) < 1e-6 * abs(col[0])
               and abs(row[0]) + abs(row[2]) < 1e-6 * abs(row[1]))
    if aligned:
        x0 = volume.index_to_world([k, 0, -0.5])[0]
        x1 = volume.index_to_world([k, 0, nx - 0.5])[0]
        y0 = volume.index_to_world([k, -0.5, 0])[1]
        y1 = volume.index_to_world([k, ny - 0.5, 0])[1]
        return (float(x0), float(x1), float(y0), float(y1)), "x (mm)", "y (mm)"
    _, dy, dx = volume.spacing
    return ((-0.5 * dx, (nx - 0.5) * dx, -0.5 * dy, (ny - 0.5) * dy),
            "along the rows (mm)", "along the columns (mm)")


def window(data: np.ndarray) -> tuple[float, float]:
    """Grey-level window (lo, hi) of an image: its 1st and 99.5th percentiles, lo < hi."""
    lo, hi = np.percentile(data, [1.0, 99.5])
    return float(lo), float(hi if hi > lo else lo + 1.0)


def intensity_label(volume: Volume) -> str:
    """Colour-bar label of an image's intensity, with HU for CT."""
    modality = str(volume.meta.get("modality", ""))
    return "intensity (HU)" if modality == "CT" else f"intensity ({modality or 'image'} units)"


def check_3d(volume: Volume) -> None:
    """Raise unless ``volume`` holds one 3-D image (not a cine series)."""
    if volume.data.ndim != 3:
        raise InputError(f"figures need one 3-D volume; got a series of {volume.n_phases} "
                         "phases: pass volume.phase(t)")


def plane_labels(rot: FloatArray) -> tuple[str, str]:
    """Axis labels of a plane spanned by ``rot[0]`` and ``rot[1]`` (world x, y or x', y')."""
    if np.allclose(rot[0], [1, 0, 0], atol=1e-9) and np.allclose(rot[1], [0, 1, 0], atol=1e-9):
        return "x (mm)", "y (mm)"
    return "x' (mm, long-axis frame)", "y' (mm, long-axis frame)"


