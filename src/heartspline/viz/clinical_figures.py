"""The figures a clinician reads: the model on the image, the volume curve, the bull's-eye.

Its one job is to show one study's results to the person who signs them off: the fitted
surfaces drawn over every short-axis slice of the image (:func:`fig_slice_overlays`,
the first figure to check: does the model sit on the wall?), the LV volume over the
cardiac cycle with ED and ES, and the AHA 17-segment bull's-eye of a regional value.
The fit residuals are in :mod:`heartspline.viz.fit_figures`, the paper's method figures
in :mod:`heartspline.viz.paper_figures`.

Every ``fig_*`` function draws one matplotlib figure (Agg, no pyplot state) and writes
it twice, as PNG and as SVG with its text kept as text, each atomically; ``path`` names
the output without or with a ``.png`` / ``.svg`` suffix and ``[png, svg]`` is returned.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.geometry.contours import ContourStack
from heartspline.imaging.volume import Volume
from heartspline.models.base import SurfaceModel
from heartspline.viz._common import mesh_plane_segments
from heartspline.viz._draw import new_figure, save_figure, window

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = [
    "fig_bullseye",
    "fig_slice_overlays",
    "fig_volume_curve",
    "slice_intersections",
]

# Line colours of the usual surfaces (endocardium red, epicardium green); other names take
# the next colour of _MORE_COLOURS.
_SURFACE_COLOURS = {"endo": "#e8202a", "epi": "#21b34a", "outer": "#2b7bd6"}
_MORE_COLOURS = ("#f29a12", "#9b4fd1", "#19c3d0", "#e64fa8", "#c9c21e")
_MAX_PANELS = 40  # default panels at most (one per slice of a short-axis stack)


# -- slice overlays ----------------------------------------------------------------------
def _slice_plane(volume: Volume) -> tuple[FloatArray, FloatArray]:
    """Unit normal of the image slices (rows x columns) and the slice offsets along it, mm."""
    a = volume.affine[:3, :3]
    n = np.cross(a[:, 0], a[:, 1])
    n = n / np.linalg.norm(n)
    ks = np.arange(volume.shape[0], dtype=float)
    origins = volume.index_to_world(np.stack([ks, 0.0 * ks, 0.0 * ks], axis=-1))
    return n, np.asarray(origins @ n)


def _check_slices(volume: Volume, slices: Sequence[int] | None) -> list[int]:
    nz = volume.shape[0]
    ks = list(range(nz)) if slices is None else [int(k) for k in slices]
    if not ks or any(not 0 <= k < nz for k in ks):
        raise InputError(f"slices must be indices in 0..{nz - 1} (array axis 0); got {ks}")
    return ks


def slice_intersections(volume: Volume, model: SurfaceModel, slices: Sequence[int] | None = None,
                        res: tuple[int, int] = (192, 96)) -> dict[int, FloatArray]:
    """Where a model's surface cuts the image slices, in pixel coordinates.

    The model is tessellated (``model.mesh(res)``, apex pole and base cap included) and
    every triangle is cut by the plane of each slice (the plane through the slice's voxel
    centres, spanned by its rows and columns); the segments' world end points are mapped
    to fractional voxel indices through the inverse affine. At the default resolution
    the mesh departs from the surface by well under 0.05 mm for a heart-sized model.

    Parameters
    ----------
    volume : Volume
        The image, data (z, y, x) or (t, z, y, x); only its grid and affine are used.
    model : SurfaceModel
        Any fitted model, world mm.
    slices : sequence of int, optional
        Slice indices (array axis 0); default every slice.
    res : (int, int)
        Mesh samples around (u) and along (v).

    Returns
    -------
    dict of int to ndarray, shape (K, 2, 2)
        Per slice, K segments as (column, row) pixel coordinates of their two ends
        (pixel centres at integers, as ``imshow`` draws them); K = 0 where the slice
        misses the surface.
    """
    ks = _check_slices(volume, slices)
    vertices, faces = model.mesh(res)
    normal, offsets = _slice_plane(volume)
    # Each plane is cut against the triangles whose height range along the normal holds
    # it (with a margin): the same segments, in the same order, as against every triangle.
    height = (vertices @ normal)[faces]
    low, high = height.min(axis=1), height.max(axis=1)
    margin = 1e-9 * (1.0 + float(np.abs(height).max(initial=0.0)))
    out: dict[int, FloatArray] = {}
    for k in ks:
        near = faces[(low <= offsets[k] + margin) & (high >= offsets[k] - margin)]
        used, local = np.unique(near, return_inverse=True)  # only their vertices
        seg = mesh_plane_segments(vertices[used], local.reshape(near.shape),
                                  offsets[k] * normal, normal)
        idx = volume.world_to_index(seg.reshape(-1, 3)).reshape(-1, 2, 3)
        out[k] = np.asarray(idx[..., [2, 1]])
    return out


def _contour_pixels(volume: Volume, stack: ContourStack, ks: list[int]
                    ) -> dict[int, FloatArray]:
    """Contour points within half a slice of each slice k, as (column, row) pixels."""
    idx = volume.world_to_index(stack.points)
    near = np.rint(idx[:, 0]).astype(int)
    return {k: np.asarray(idx[near == k][:, [2, 1]]) for k in ks}


def _polyline(segments: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The x and y of (K, 2, 2) segments as one line broken by NaN after each segment.

    One path per cut instead of one per segment: the same strokes, and an SVG of a few
    hundred paths instead of tens of thousands.
    """
    seg = np.asarray(segments, dtype=float).reshape(-1, 2, 2)
    gap = np.full((len(seg), 1), np.nan)
    return (np.hstack([seg[:, :, 0], gap]).ravel(), np.hstack([seg[:, :, 1], gap]).ravel())


def _colour(name: str, n: int) -> str:
    return _SURFACE_COLOURS.get(name, _MORE_COLOURS[n % len(_MORE_COLOURS)])


def fig_slice_overlays(volume: Volume, models: Mapping[str, SurfaceModel],
                       out_stem: str | Path, *, slices: Sequence[int] | None = None,
                       contours: Mapping[str, ContourStack] | None = None,
                       phase: int | None = None,
                       title: str = "Fitted surfaces on every short-axis slice"
                       ) -> list[Path]:
    """Every slice of the image with each fitted surface's cut drawn over it.

    The check a clinician makes first: does the endocardium follow the blood pool and the
    epicardium the outer wall on every slice, from apex to base? Each panel is one slice
    in grey (1-99.5 % window of the shown region), in pixel coordinates as a viewer shows
    it (row 0 at the top), with the intersection of every model with that slice's plane
    (:func:`slice_intersections`) as lines in one colour per surface (endo red, epi green)
    and, if given, the input contour points of the slice as dots of the same colour. All
    panels share one crop around everything drawn; a 10 mm bar gives the scale.

    Parameters
    ----------
    volume : Volume
        The image, data (z, y, x) or a cine series (t, z, y, x) with ``phase``.
    models : mapping of str to SurfaceModel
        Surfaces by name (``{"endo": ..., "epi": ...}``), world mm.
    out_stem : path-like
        Output name; ``.png`` and ``.svg`` are written.
    slices : sequence of int, optional
        Slices (array axis 0) to show; default every slice, or for more than 40 slices
        (a dense CT) 40 evenly spaced from the first to the last one the models cut.
    contours : mapping of str to ContourStack, optional
        Input points by surface name, drawn on the slice they lie on (within half a
        slice step).
    phase : int, optional
        Phase of a cine series to show (required for 4-D data).
    title : str
        First line of the figure title.

    Returns
    -------
    list of Path
        ``[png, svg]``. SVG groups are named ``overlay-<name>-slice-<k>`` and
        ``contour-<name>-slice-<k>``.
    """
    if not models:
        raise InputError("models is empty; pass {name: model}, e.g. {'endo': m1, 'epi': m2}")
    if volume.data.ndim == 4:
        if phase is None:
            raise InputError(f"the volume is a cine series of {volume.n_phases} phases; pass "
                             "phase= (the phase the models were fitted to)")
        volume = volume.phase(int(phase))
    ks = _check_slices(volume, slices)
    cuts = {name: slice_intersections(volume, m, ks) for name, m in models.items()}
    if slices is None and len(ks) > _MAX_PANELS:  # a dense CT: the cut slices, evenly
        hit = [k for k in ks if any(len(c[k]) for c in cuts.values())] or ks
        ks = sorted({int(k) for k in np.linspace(hit[0], hit[-1], _MAX_PANELS).round()})
    dots = {name: _contour_pixels(volume, st, ks) for name, st in (contours or {}).items()}
    drawn = [c.reshape(-1, 2) for per in cuts.values() for c in per.values()]
    drawn += [d for per in dots.values() for d in per.values()]
    ny, nx = volume.shape[1:]
    allpix = np.concatenate(drawn) if drawn else np.zeros((0, 2))
    if len(allpix):
        lo, hi = allpix.min(axis=0), allpix.max(axis=0)
        pad = np.maximum(12.0, 0.3 * (hi - lo))
        lo = np.maximum(lo - pad, -0.5)
        hi = np.minimum(hi + pad, [nx - 0.5, ny - 0.5])
    else:
        lo, hi = np.array([-0.5, -0.5]), np.array([nx - 0.5, ny - 0.5])
    c0, r0 = (int(np.floor(v + 0.5)) for v in lo)
    c1, r1 = (int(np.ceil(v + 0.5)) for v in hi)
    vmin, vmax = window(volume.data[ks][:, r0:r1, c0:c1])

    import matplotlib
    from matplotlib.colors import Normalize
    from matplotlib.lines import Line2D
    from matplotlib.transforms import Bbox, TransformedBbox

    from heartspline.viz._pixel_image import add_pixel_image

    ncol = min(len(ks), 4) if len(ks) <= 12 else int(np.ceil(np.sqrt(len(ks))))
    nrow = -(-len(ks) // ncol)
    width, height = 2.7 * ncol + 0.4, 2.7 * nrow + 1.2
    fig = new_figure((width, height))
    fig.set_layout_engine("none")
    _, offsets = _slice_plane(volume)
    _, dy, dx = volume.spacing
    # One axes holding every panel as a tile of one mosaic image (pixel units, row 0 at
    # the top): the same pictures as one axes per slice, without 40 axes to lay out.
    w, h = c1 - c0, r1 - r0
    gap_x, gap_y = max(2, round(0.04 * w)), max(4, round(0.13 * h))
    pitch_x, pitch_y = w + gap_x, h + gap_y
    mosaic = np.full((nrow * pitch_y - gap_y + gap_y, ncol * pitch_x - gap_x), np.nan)
    ax: Axes = fig.add_axes((0.2 / width, 0.45 / height, 1 - 0.4 / width, 1 - 1.1 / height))
    for n, k in enumerate(ks):
        row, col = divmod(n, ncol)
        top, left = gap_y + row * pitch_y, col * pitch_x
        mosaic[top:top + h, left:left + w] = volume.data[k][r0:r1, c0:c1]
        # slice pixel (c, r) sits at mosaic (c + sx, r + sy)
        sx, sy = left - c0, top - r0
        clip = TransformedBbox(Bbox([[left - 0.5, top - 0.5], [left + w - 0.5, top + h - 0.5]]),
                               ax.transData)
        for m, name in enumerate(models):
            xs, ys = _polyline(cuts[name][k])
            line = Line2D(xs + sx, ys + sy, color=_colour(name, m), linewidth=1.4,
                          solid_capstyle="butt", gid=f"overlay-{name}-slice-{k}")
            ax.add_line(line)
            line.set_clip_box(clip)
            if name in dots and len(dots[name][k]):
                ax.plot(dots[name][k][:, 0] + sx, dots[name][k][:, 1] + sy, "o",
                        color=_colour(name, m), markersize=2.2, markeredgecolor="black",
                        markeredgewidth=0.3, linestyle="none", clip_box=clip,
                        gid=f"contour-{name}-slice-{k}")
        ax.text(left + 0.5 * w - 0.5, top - 0.5 - 0.03 * h,
                f"slice {k} ({offsets[k] - offsets[ks[0]]:+.1f} mm)", fontsize=8,
                ha="center", va="bottom")
        if n == 0:
            x0, y0 = left - 0.5 + 0.06 * w, top - 0.5 + 0.94 * h
            ax.plot([x0, x0 + 10.0 / dx], [y0, y0], color="white", linewidth=2.0)
            ax.text(x0, y0 - 0.03 * h, "10 mm", color="white", fontsize=7)
    # grey levels mapped here, on the mosaic's own pixels: the colours matplotlib maps
    # after its nearest-neighbour resampling, at less cost. The gaps take the figure's
    # colour, opaque, and the mosaic is drawn by index at the canvas's pixels
    # (viz._pixel_image: imshow's nearest-neighbour pixels without its float passes over
    # the resampled image, 0.67 -> 0.39 s of CPU for this figure of the demo study).
    grey = matplotlib.colormaps["gray"].with_extremes(bad=fig.get_facecolor())
    add_pixel_image(ax, grey(Normalize(vmin, vmax)(np.ma.masked_invalid(mosaic)), bytes=True),
                    (-0.5, mosaic.shape[1] - 0.5, mosaic.shape[0] - 0.5, -0.5))
    ax.set_xlim(-0.5, mosaic.shape[1] - 0.5)
    ax.set_ylim(mosaic.shape[0] - 0.5, -0.5)
    ax.set_axis_off()
    handles = []
    for m, name in enumerate(models):
        handles.append(Line2D([], [], color=_colour(name, m), linewidth=1.6,
                              label=f"{name} model"))
        if name in dots:
            handles.append(Line2D([], [], color=_colour(name, m), marker="o", markersize=3,
                                  linestyle="none", label=f"{name} contour points"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8,
               bbox_to_anchor=(0.5, 0.05 / height))
    fig.suptitle(f"{title}\n{len(ks)} slices, pixels {dx:.3g} x {dy:.3g} mm, offsets along "
                 "the slice normal from the first slice shown", fontsize=10,
                 y=1 - 0.08 / height, va="top")
    return save_figure(fig, out_stem)


def fig_volume_curve(times_ms: ArrayLike, volumes_ml: ArrayLike, ed_index: int, es_index: int,
                     path: str | Path) -> list[Path]:
    """LV volume over the cardiac cycle with end-diastole and end-systole marked.

    Parameters
    ----------
    times_ms, volumes_ml : array_like, shape (T,)
        Trigger time (ms) and volume (ml) of each phase.
    ed_index, es_index : int
        Phases of end-diastole and end-systole.
    path : path-like

    Returns
    -------
    list of Path
        ``[png, svg]``; the title gives EDV, ESV, SV and EF (:mod:`heartspline.analysis.clinical`).
    """
    from heartspline.analysis.clinical import ejection_fraction, stroke_volume_ml

    t = np.asarray(times_ms, dtype=float).ravel()
    vol = np.asarray(volumes_ml, dtype=float).ravel()
    if t.shape != vol.shape or len(t) < 2:
        raise InputError(f"times_ms and volumes_ml must have one value per phase (>= 2); got "
                         f"{t.shape} and {vol.shape}")
    for name, k in (("ed_index", ed_index), ("es_index", es_index)):
        if not 0 <= int(k) < len(t):
            raise InputError(f"{name} {k} is out of range 0..{len(t) - 1}")
    edv, esv = float(vol[int(ed_index)]), float(vol[int(es_index)])
    ef = ejection_fraction(edv, esv)
    sv = stroke_volume_ml(edv, esv)
    fig = new_figure((7.4, 4.6))
    ax: Axes = fig.add_subplot(1, 1, 1)
    ax.plot(t, vol, marker="o", markersize=3, color="tab:blue", label="volume")
    for k, name, colour in ((int(ed_index), "ED", "tab:red"), (int(es_index), "ES", "tab:green")):
        ax.plot(t[k], vol[k], "o", markersize=9, color=colour, label=f"{name}: {vol[k]:.1f} ml")
        ax.annotate(f"{name} {vol[k]:.1f} ml", (t[k], vol[k]), textcoords="offset points",
                    xytext=(6, 8), fontsize=9, color=colour)
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("volume (ml)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.suptitle(f"LV volume curve — EDV {edv:.1f} ml, ESV {esv:.1f} ml, SV {sv:.1f} ml, "
                 f"EF {ef:.1f} %", fontsize=10)
    return save_figure(fig, path)


#: Bull's-eye rings (inner radius, outer radius, first segment, segment count, first
#: segment's centre angle in degrees counter-clockwise from 3 o'clock). Standard AHA
#: layout: anterior at the top, septum on the left, segments numbered counter-clockwise.
_RINGS = ((3.0, 4.0, 1, 6, 90.0), (2.0, 3.0, 7, 6, 90.0), (1.0, 2.0, 13, 4, 90.0))


def fig_bullseye(values: ArrayLike, path: str | Path, label: str = "wall thickness (mm)"
                 ) -> list[Path]:
    """AHA 17-segment bull's-eye plot.

    Parameters
    ----------
    values : array_like, shape (17,)
        Value of segments 1..17 (index i holds segment i + 1); NaN is drawn grey.
    path : path-like
    label : str
        Colour-bar label with its unit.

    Returns
    -------
    list of Path
        ``[png, svg]``. Basal segments 1-6 on the outer ring, mid 7-12, apical 13-16,
        apex 17 in the centre; segment 1 (basal anterior) at the top, 2-3 septal on the
        left, 4 inferior at the bottom, 5-6 lateral on the right. Each segment shows its
        number (SVG group id ``aha-segment-<n>``) and value.
    """
    import matplotlib
    from matplotlib.colors import Normalize
    from matplotlib.patches import Circle, Patch, Wedge

    from heartspline.analysis.regional import SEGMENT_NAMES

    vals = np.asarray(values, dtype=float).ravel()
    if vals.shape != (17,):
        raise InputError(f"values must hold the 17 AHA segments; got shape {vals.shape}")
    finite = vals[np.isfinite(vals)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    norm = Normalize(lo, hi if hi > lo else lo + 1.0)
    cmap = matplotlib.colormaps["viridis"]
    grey = (0.85, 0.85, 0.85, 1.0)

    fig = new_figure((6.6, 5.6))
    ax: Axes = fig.add_subplot(1, 1, 1)
    centres: list[tuple[float, float]] = []
    patches: list[tuple[int, Patch]] = []
    for r0, r1, first, count, start in _RINGS:
        span = 360.0 / count
        for k in range(count):
            mid = start + k * span
            patches.append((first + k, Wedge((0.0, 0.0), r1, mid - span / 2, mid + span / 2,
                                             width=r1 - r0)))
            rad = 0.5 * (r0 + r1)
            centres.append((rad * np.cos(np.radians(mid)), rad * np.sin(np.radians(mid))))
    patches.append((17, Circle((0.0, 0.0), 1.0)))
    centres.append((0.0, 0.0))
    for (seg, patch), (cx, cy) in zip(patches, centres, strict=True):
        value = vals[seg - 1]
        colour = cmap(norm(value)) if np.isfinite(value) else grey
        patch.set_facecolor(colour)
        patch.set_edgecolor("white")
        patch.set_linewidth(1.5)
        patch.set_gid(f"aha-wedge-{seg}")
        ax.add_patch(patch)
        dark = np.isfinite(value) and float(np.dot(colour[:3], (0.299, 0.587, 0.114))) < 0.5
        ink = "white" if dark else "black"
        ax.text(cx, cy + 0.13, str(seg), ha="center", va="center", fontsize=10,
                fontweight="bold", color=ink, gid=f"aha-segment-{seg}")
        shown = f"{value:.1f}" if np.isfinite(value) else "n/a"
        ax.text(cx, cy - 0.17, shown, ha="center", va="center", fontsize=8, color=ink,
                gid=f"aha-value-{seg}")
    for text, (x, y), rot in (("anterior", (0, 4.3), 0), ("inferior", (0, -4.3), 0),
                              ("septal", (-4.3, 0), 90), ("lateral", (4.3, 0), -90)):
        ax.text(x, y, text, ha="center", va="center", fontsize=9, rotation=rot, color="0.3")
    ax.set_xlim(-4.7, 4.7)
    ax.set_ylim(-4.7, 4.7)
    ax.set_aspect("equal")
    ax.set_axis_off()
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=ax, label=label, shrink=0.8)
    fig.suptitle(f"AHA 17-segment bull's-eye: {label}\n(1 = {SEGMENT_NAMES[0]}, "
                 f"17 = {SEGMENT_NAMES[16]})", fontsize=10)
    return save_figure(fig, path)
