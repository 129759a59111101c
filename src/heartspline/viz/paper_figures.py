"""The paper's figures (Figs. 3-11) reproduced on our data: one function per figure.

Its one job is to show the method as the seed paper does: local modification by a
control point (Fig. 3), the ROI on the slices (Fig. 4), the extracted point cloud
(Fig. 5), points and model curve on a slice (Figs. 6, 7, 9) and the fitted surfaces
(Figs. 10, 11). The figures a clinician reads (residuals, volume curve, bull's-eye,
slice overlays) are in :mod:`heartspline.viz.clinical_figures`.

Every ``fig_*`` function draws one matplotlib figure (Agg, no pyplot state) and writes
it twice, as PNG and as SVG with its text kept as text, each atomically (temporary
name, then ``os.replace``). ``path`` names the output without or with a ``.png`` /
``.svg`` suffix; both files are written beside each other and returned as
``[png, svg]``. Axes carry millimetres; titles name the paper figure they reproduce.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from heartspline.errors import InputError
from heartspline.geometry.contours import ContourStack
from heartspline.imaging.volume import Volume
from heartspline.models.base import SurfaceModel
from heartspline.viz._common import (
    control_net_world,
    in_periodic_interval,
    outward_control_value,
    plane_section,
    sample_plane,
)
from heartspline.viz._draw import (
    MAX_SCATTER,
    TITLE_Y,
    axes_3d,
    check_3d,
    check_points,
    draw_net,
    equal_3d,
    fixed_grid,
    intensity_label,
    new_figure,
    plane_labels,
    plot_facets,
    save_figure,
    side_colorbar,
    slice_extent,
    subsample,
    surface_grid,
    window,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = [
    "fig_local_modification",
    "fig_point_cloud",
    "fig_roi",
    "fig_slice_fit",
    "fig_surface",
]


# -- Fig. 3 ------------------------------------------------------------------------------
def fig_local_modification(model: SurfaceModel, i: int, j: int, displacement_mm: float,
                           path: str | Path) -> list[Path]:
    r"""Fig. 3: one control point moved; only its rectangle of the surface changes.

    Parameters
    ----------
    model : SurfaceModel
        Any closed or open model.
    i, j : int
        Control point index in u (around) and v (apex -> base).
    displacement_mm : float
        Outward move of the control point away from the long axis, mm (the radius of a
        cylindrical or radial net; the in-plane radial direction of a Cartesian net).
    path : path-like
        Output name (``.png`` and ``.svg`` are written).

    Returns
    -------
    list of Path
        ``[png, svg]``. Three panels: the surface and its net before; after, with the
        affected patch coloured by the change; the change :math:`|\Delta S|` (mm) over
        the (u, v) domain with the rectangle
        :math:`[u_i, u_{i+p+1}) \times [v_j, v_{j+q+1})` shaded and the largest change
        outside it printed (0 by local support).
    """
    moved_surface, ((u0, u1), (v0, v1)) = model.surface.move_control_point(
        i, j, outward_control_value(model, i, j, float(displacement_mm)))
    moved = dataclasses.replace(model, surface=moved_surface)  # type: ignore[type-var]
    before, u, v = surface_grid(model)
    after = moved.evaluate_grid(u, v)
    change = np.linalg.norm(after - before, axis=-1)
    inside = in_periodic_interval(u, u0, u1)[:, None] & ((v >= v0) & (v <= v1))[None, :]
    # A facet belongs to the patch when its lower-left sample does.
    max_in = float(change[inside].max(initial=0.0))
    max_out = float(change[~inside].max(initial=0.0))

    import matplotlib
    from matplotlib.colors import Normalize
    from matplotlib.patches import Rectangle

    fig = new_figure((16.0, 5.4))
    margins = {"right": 1.05, "bottom": 0.55, "top": 0.75}
    cells = fixed_grid(fig, 1, 3, left=0.2, wspace=0.75, hspace=0.0, **margins)
    net_before = control_net_world(model)
    net_after = control_net_world(moved)
    allpts = np.concatenate([before.reshape(-1, 3), after.reshape(-1, 3),
                             net_after.reshape(-1, 3)])
    norm = Normalize(0.0, max(max_in, 1e-12))
    cmap = matplotlib.colormaps["viridis"]
    # Look at the moved control point from outside, so its patch faces the camera.
    side = model.frame.to_local(net_before[i, j])
    azim = float(np.degrees(np.arctan2(*(model.frame.directions_to_world(
        np.array([side[0], side[1], 0.0]))[[1, 0]]))))
    for k, (grid, net, name) in enumerate(((before, net_before, "before"),
                                           (after, net_after, "after"))):
        ax = axes_3d(fig, cells[0, k], computed_zorder=False)
        colours = np.empty((*grid.shape[:2], 4))
        colours[...] = (0.78, 0.78, 0.80, 1.0)
        if k == 1:
            colours[inside] = cmap(norm(change[inside]))
        plot_facets(ax, grid, colours, linewidth=0.0, antialiased=False, shade=True,
                    zorder=1)
        draw_net(ax, net, model.closed, color="0.25", linewidth=0.4, alpha=0.45, zorder=2)
        ax.scatter(*net_before[i, j], color="tab:red", s=30, depthshade=False, zorder=3,
                   label="control point, before")
        if k == 1:
            ax.scatter(*net_after[i, j], color="tab:orange", s=30, depthshade=False,
                       zorder=3, label="control point, after")
            ax.plot(*np.stack([net_before[i, j], net_after[i, j]]).T, color="tab:red",
                    linewidth=1.5, zorder=3)
        ax.view_init(elev=20.0, azim=azim)
        ax.set_title(f"{name}: control point ({i}, {j})"
                     + (f" moved {displacement_mm:g} mm outward" if k else ""))
        ax.legend(loc="upper left", fontsize=8)
        equal_3d(ax, allpts)
    ax2: Axes = fig.add_subplot(cells[0, 2])
    mesh = ax2.pcolormesh(u, v, change.T, cmap=cmap, norm=norm, shading="nearest")
    spans = [(u0, u1)] if u0 <= u1 else [(u0, 1.0), (0.0, u1)]
    for a, b in spans:
        ax2.add_patch(Rectangle((a, v0), b - a, v1 - v0, facecolor=(1.0, 1.0, 1.0, 0.18),
                                edgecolor="white", hatch="//", linewidth=1.2))
    ax2.set_xlabel("u (around the long axis)")
    ax2.set_ylabel("v (apex -> base)")
    ax2.set_title(f"|ΔS| over (u, v); affected rectangle [{u0:.3g}, {u1:.3g}) x "
                  f"[{v0:.3g}, {v1:.3g})", fontsize=9, y=TITLE_Y)
    ax2.text(0.02, 0.02, f"max |ΔS| inside: {max_in:.3g} mm\nmax |ΔS| outside: {max_out:.3g} mm",
             transform=ax2.transAxes, fontsize=9, color="white", va="bottom",
             bbox={"facecolor": "black", "alpha": 0.5, "linewidth": 0})
    side_colorbar(fig, mesh, label="|ΔS| (mm)", shrink=1.0, pad=0.2, **margins)
    kind = "Cartesian" if model.kind == "cartesian" else model.kind
    fig.suptitle(f"Fig. 3 — local modification of a {kind} B-spline surface")
    return save_figure(fig, path)


# -- Fig. 4 ------------------------------------------------------------------------------
def fig_roi(volume: Volume, mask: ArrayLike, slices: Sequence[int], path: str | Path
            ) -> list[Path]:
    """Fig. 4: the region of interest on a few CT slices.

    Parameters
    ----------
    volume : Volume
        3-D image (z, y, x).
    mask : array_like of bool, shape like ``volume.data``
        The segmented structure.
    slices : sequence of int
        Slice indices (array axis 0) to show, 1 to 8 of them.
    path : path-like
        Output name.

    Returns
    -------
    list of Path
        ``[png, svg]``: each slice in grey (1-99.5 % window) with the mask outline and
        the ROI window (the mask's bounding box over all slices) in mm.
    """
    check_3d(volume)
    m = np.asarray(mask, dtype=bool)
    if m.shape != volume.shape:
        raise InputError(f"mask has shape {m.shape} but the volume is {volume.shape}; "
                         "pass the mask of this volume")
    ks = [int(k) for k in slices]
    if not 1 <= len(ks) <= 8 or any(not 0 <= k < volume.shape[0] for k in ks):
        raise InputError(f"slices must be 1 to 8 indices in 0..{volume.shape[0] - 1}; got {ks}")
    from matplotlib.patches import Rectangle

    rows_any = np.flatnonzero(m.any(axis=(0, 2)))
    cols_any = np.flatnonzero(m.any(axis=(0, 1)))
    ncol = min(4, len(ks))
    nrow = (len(ks) + ncol - 1) // ncol
    fig = new_figure((3.6 * ncol + 0.8, 3.6 * nrow + 0.6))
    margins = {"right": 1.3, "bottom": 0.5, "top": 0.75}
    grid = fixed_grid(fig, nrow, ncol, left=0.6, wspace=0.65, hspace=0.8, **margins)
    vmin, vmax = window(volume.data)
    for n, k in enumerate(ks):
        ax = fig.add_subplot(grid[n // ncol, n % ncol])
        ext, xl, yl = slice_extent(volume, k)
        img = ax.imshow(volume.data[k], cmap="gray", vmin=vmin, vmax=vmax, extent=ext,
                        origin="lower", interpolation="none")
        if m[k].any() and not m[k].all():
            ax.contour(m[k].astype(float), levels=[0.5], colors="tab:red", linewidths=1.0,
                       extent=ext, origin="lower")
        if len(rows_any):
            ny, nx = volume.shape[1:]
            fx = (ext[1] - ext[0]) / nx
            fy = (ext[3] - ext[2]) / ny
            ax.add_patch(Rectangle((ext[0] + cols_any[0] * fx, ext[2] + rows_any[0] * fy),
                                   (cols_any[-1] - cols_any[0] + 1) * fx,
                                   (rows_any[-1] - rows_any[0] + 1) * fy, fill=False,
                                   edgecolor="gold", linestyle="--", linewidth=1.0))
        z = float(volume.index_to_world([k, 0, 0])[2])
        ax.set_title(f"slice {k} (z = {z:.1f} mm), {int(m[k].sum())} voxels", fontsize=9,
                     y=TITLE_Y)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
    side_colorbar(fig, img, label=intensity_label(volume), **margins)
    fig.suptitle("Fig. 4 — ROI window (dashed) and segmented region (red) on the slices")
    return save_figure(fig, path)


# -- Fig. 5 ------------------------------------------------------------------------------
def fig_point_cloud(points: ArrayLike, path: str | Path, max_points: int = MAX_SCATTER
                    ) -> list[Path]:
    """Fig. 5: the discrete cardiac surface, the extracted points in 3-D.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        World mm.
    path : path-like
    max_points : int
        At most this many points are drawn (a seeded subsample, noted in the title).

    Returns
    -------
    list of Path
        ``[png, svg]``, points coloured by world z (mm).
    """
    p = check_points(points)
    if max_points < 1:
        raise InputError(f"max_points must be at least 1; got {max_points}")
    q = p[subsample(len(p), int(max_points))]
    fig = new_figure((7.0, 6.2))
    margins = {"right": 1.4, "bottom": 0.2, "top": 0.45}
    cells = fixed_grid(fig, 1, 1, left=0.15, wspace=0.0, hspace=0.0, **margins)
    ax = axes_3d(fig, cells[0, 0])
    sc = ax.scatter(q[:, 0], q[:, 1], q[:, 2], c=q[:, 2], cmap="plasma", s=3, linewidths=0)
    equal_3d(ax, q)
    side_colorbar(fig, sc, label="z (mm)", shrink=0.7, pad=0.45, **margins)
    shown = f"{len(q)} of {len(p)}" if len(q) < len(p) else f"{len(p)}"
    fig.suptitle(f"Fig. 5 — discrete cardiac surface ({shown} points)")
    return save_figure(fig, path)


# -- Figs. 6, 7, 9 -----------------------------------------------------------------------
def fig_slice_fit(volume: Volume, stack: ContourStack, model: SurfaceModel, slice_index: int,
                  path: str | Path) -> list[Path]:
    """Figs. 6, 7 and 9: a slice, its contour points and the fitted model's curve on it.

    The slice is the plane through contour slice ``slice_index`` perpendicular to
    ``stack.frame.axis`` at the points' mean height. The image is resampled on that
    plane (linear, :func:`~heartspline.viz._common.sample_plane`), and the model is cut
    by it (:func:`~heartspline.viz._common.plane_section`). In-plane coordinates are
    world mm along the frame's x' and y' (world x and y for an axis-aligned frame).

    Parameters
    ----------
    volume : Volume
        3-D image the contours came from.
    stack : ContourStack
    model : SurfaceModel
        Model fitted to ``stack`` (any frame).
    slice_index : int
        Contour slice, 0 .. stack.n_slices - 1.
    path : path-like

    Returns
    -------
    list of Path
        ``[png, svg]``; the title gives the RMS point-to-surface distance of the
        slice's points (3-D, mm).
    """
    from heartspline.fitting.residuals import distance

    check_3d(volume)
    j = int(slice_index)
    if not 0 <= j < stack.n_slices:
        raise InputError(f"slice_index {j} is out of range; the stack has {stack.n_slices} "
                         f"slices (0 .. {stack.n_slices - 1})")
    pts = stack.slice_points(j)
    if len(pts) == 0:
        raise InputError(f"contour slice {j} has no points; pick another slice")
    frame = stack.frame
    rot = frame.rotation
    h = float(frame.to_local(pts)[:, 2].mean())
    centre = frame.to_world(np.array([0.0, 0.0, h]))
    ring = plane_section(model, centre, frame.axis)
    p2, r2 = pts @ rot[:2].T, ring @ rot[:2].T
    both = np.concatenate([p2, r2]) if len(r2) else p2
    lo, hi = both.min(axis=0) - 15.0, both.max(axis=0) + 15.0
    step = max(min(volume.spacing[1:]), float(np.max(hi - lo)) / 400.0)
    img, a, b = sample_plane(volume, frame, h, lo, hi, step)
    d = distance(model, pts)
    rms = float(np.sqrt(np.mean(d**2)))

    fig = new_figure((7.4, 6.4))
    margins = {"right": 1.35, "bottom": 0.55, "top": 0.7}
    ax: Axes = fig.add_subplot(fixed_grid(fig, 1, 1, left=0.75, wspace=0.0, hspace=0.0,
                                          **margins)[0, 0])
    finite = img[np.isfinite(img)]
    vmin, vmax = window(finite) if finite.size else (0.0, 1.0)
    im = ax.imshow(img, cmap="gray", vmin=vmin, vmax=vmax, origin="lower",
                   extent=(a[0] - step / 2, a[-1] + step / 2, b[0] - step / 2, b[-1] + step / 2),
                   interpolation="bilinear")
    if len(r2):
        ax.plot(r2[:, 0], r2[:, 1], color="tab:cyan", linewidth=1.6,
                label=f"{model.kind} model on this plane")
    ax.plot(p2[:, 0], p2[:, 1], "o", color="tab:red", markersize=4, linestyle="none",
            label=f"contour points ({len(pts)})")
    ax.set_aspect("equal")
    xl, yl = plane_labels(rot)
    ax.set_xlabel(xl)
    ax.set_ylabel(yl)
    ax.legend(loc="upper right", fontsize=8)
    side_colorbar(fig, im, label=intensity_label(volume), **margins)
    fig.suptitle(f"Figs. 6/7/9 — slice {j} at {h:.1f} mm on the long axis: points and "
                 f"model curve\nRMS point-to-surface distance {rms:.3g} mm", fontsize=11)
    return save_figure(fig, path)


# -- Figs. 10, 11 ------------------------------------------------------------------------
def fig_surface(model: SurfaceModel, path: str | Path, title: str | None = None,
                show_control_net: bool = False) -> list[Path]:
    """Figs. 10 and 11: the fitted surface in 3-D.

    Parameters
    ----------
    model : SurfaceModel
    path : path-like
    title : str, optional
        Default: ``"Fig. 10 — Cartesian B-spline surface"`` for a Cartesian model,
        ``"Fig. 11 — cylindrical B-spline surface"`` for a cylindrical one, the model
        kind otherwise.
    show_control_net : bool
        Draw the control net over the surface.

    Returns
    -------
    list of Path
        ``[png, svg]``.
    """
    if title is None:
        title = {"cartesian": "Fig. 10 — Cartesian B-spline surface",
                 "cylindrical": "Fig. 11 — cylindrical B-spline surface"}.get(
                     model.kind, f"{model.kind} B-spline surface")
    grid, _, _ = surface_grid(model)
    fig = new_figure((7.0, 6.4))
    cells = fixed_grid(fig, 1, 1, left=0.15, right=0.35, bottom=0.2, top=0.65, wspace=0.0,
                       hspace=0.0)
    ax = axes_3d(fig, cells[0, 0])
    ax.plot_surface(grid[..., 0], grid[..., 1], grid[..., 2], color="#c8504b", linewidth=0.0,
                    antialiased=False, shade=True)
    pts = grid.reshape(-1, 3)
    if show_control_net:
        net = control_net_world(model)
        draw_net(ax, net, model.closed, color="0.2", linewidth=0.5)
        pts = np.concatenate([pts, net.reshape(-1, 3)])
    equal_3d(ax, pts)
    nu, nv = model.surface.shape
    fig.suptitle(f"{title}\n{nu} x {nv} control points, degree "
                 f"({model.surface.degree_u}, {model.surface.degree_v})", fontsize=11)
    return save_figure(fig, path)
