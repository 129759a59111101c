"""How good the fit is, where on the surface and at which height: the residual figures.

Its one job is to show the fit error of a model against its data points: on the surface
and unwrapped over (theta, height) (:func:`fig_residual_map`), and binned by height for
several models side by side (:func:`fig_error_by_height`; the paper's claim that the
cylindrical model is closer at the bottom of the heart, measured). The image overlays,
volume curve and bull's-eye are in :mod:`heartspline.viz.clinical_figures`, the paper's
method figures in :mod:`heartspline.viz.paper_figures`.

Every ``fig_*`` function draws one matplotlib figure (Agg, no pyplot state) and writes
it twice, as PNG and as SVG with its text kept as text, each atomically; ``path`` names
the output without or with a ``.png`` / ``.svg`` suffix and ``[png, svg]`` is returned.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.geometry.cylindrical import theta_of
from heartspline.models.base import SurfaceModel
from heartspline.viz._draw import (
    TITLE_Y,
    axes_3d,
    check_points,
    equal_3d,
    fixed_grid,
    fmt,
    new_figure,
    plot_facets,
    save_figure,
    side_colorbar,
    surface_grid,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["fig_error_by_height", "fig_residual_map", "rms_by_height"]


def fig_residual_map(model: SurfaceModel, points: ArrayLike, distances_mm: ArrayLike,
                     path: str | Path) -> list[Path]:
    """Draw the fit residual on the surface: a 3-D colour map and an unwrapped (theta, z) map.

    Parameters
    ----------
    model : SurfaceModel
    points : array_like, shape (N, 3)
        Data points, world mm.
    distances_mm : array_like, shape (N,)
        Their point-to-surface distances (e.g. :func:`heartspline.fitting.distance`), mm.
    path : path-like

    Returns
    -------
    list of Path
        ``[png, svg]``. Left: each surface facet coloured by the distance of its nearest
        data point. Right: RMS distance per (theta, height) bin in the model's frame.
        Both share one colour bar in mm (0 to the 99th percentile).
    """
    from scipy.spatial import cKDTree

    p = check_points(points)
    d = np.asarray(distances_mm, dtype=float).ravel()
    if d.shape != (len(p),) or not np.all(np.isfinite(d)):
        raise InputError(f"distances_mm must be {len(p)} finite values (one per point); got "
                         f"shape {d.shape}")
    import matplotlib
    from matplotlib.colors import Normalize

    grid, _, _ = surface_grid(model)
    _, nearest = cKDTree(p).query(grid.reshape(-1, 3))
    on_surface = d[nearest].reshape(grid.shape[:2])
    top = float(np.percentile(d, 99.0))
    norm = Normalize(0.0, top if top > 0 else 1.0)
    cmap = matplotlib.colormaps["magma"].with_extremes(bad="0.85")
    local = model.frame.to_local(p)
    theta = np.degrees(theta_of(local[:, 0], local[:, 1]))
    tb = np.linspace(0.0, 360.0, 37)
    zb = np.linspace(local[:, 2].min(), local[:, 2].max() + 1e-9, 21)
    s2, _, _ = np.histogram2d(theta, local[:, 2], bins=(tb, zb), weights=d**2)
    cnt, _, _ = np.histogram2d(theta, local[:, 2], bins=(tb, zb))
    rms = np.full_like(s2, np.nan)
    np.divide(s2, cnt, out=rms, where=cnt > 0)
    rms = np.sqrt(rms)

    fig = new_figure((13.0, 5.6))
    margins = {"right": 1.3, "bottom": 0.55, "top": 0.65}
    cells = fixed_grid(fig, 1, 2, left=0.15, wspace=1.2, hspace=0.0, **margins)
    ax = axes_3d(fig, cells[0, 0])
    plot_facets(ax, grid, cmap(norm(on_surface)), linewidth=0.0, antialiased=False,
                shade=False)
    equal_3d(ax, grid.reshape(-1, 3))
    ax.set_title("nearest-point distance on the surface", fontsize=10)
    ax2: Axes = fig.add_subplot(cells[0, 1])
    mesh = ax2.pcolormesh(tb, zb, rms.T, cmap=cmap, norm=norm)
    ax2.set_xlabel("theta around the long axis (degrees)")
    ax2.set_ylabel("height on the long axis (mm)")
    ax2.set_title("RMS distance per (theta, height) bin", fontsize=10, y=TITLE_Y)
    side_colorbar(fig, mesh, label="point-to-surface distance (mm)", shrink=0.85, **margins)
    fig.suptitle(f"Residuals of the {model.kind} model: RMS "
                 f"{float(np.sqrt(np.mean(d**2))):.3g} mm, max {float(d.max()):.3g} mm, "
                 f"{len(p)} points")
    return save_figure(fig, path)


def rms_by_height(heights_mm: ArrayLike, distances_mm: ArrayLike, edges_mm: ArrayLike
                  ) -> tuple[FloatArray, FloatArray, np.ndarray]:
    r"""RMS distance per height bin.

    Parameters
    ----------
    heights_mm, distances_mm : array_like, shape (N,)
        Height of each point on the long axis and its distance to the surface, mm.
    edges_mm : array_like, shape (B + 1,)
        Increasing bin edges, mm; the last bin includes its right edge. Points outside
        are ignored.

    Returns
    -------
    centres : ndarray, shape (B,)
        Bin centres, mm.
    rms : ndarray, shape (B,)
        :math:`\sqrt{\mathrm{mean}(d^2)}` of the points in each bin, mm; NaN if empty.
    counts : ndarray of int, shape (B,)
    """
    hgt = np.asarray(heights_mm, dtype=float).ravel()
    dist = np.asarray(distances_mm, dtype=float).ravel()
    e = np.asarray(edges_mm, dtype=float).ravel()
    if hgt.shape != dist.shape:
        raise InputError(f"heights ({hgt.shape}) and distances ({dist.shape}) must have the "
                         "same length")
    if len(e) < 2 or np.any(np.diff(e) <= 0):
        raise InputError(f"edges_mm must be at least 2 increasing values; got {e.tolist()}")
    s2, _ = np.histogram(hgt, bins=e, weights=dist**2)
    counts, _ = np.histogram(hgt, bins=e)
    rms = np.full(len(e) - 1, np.nan)
    np.divide(s2, counts, out=rms, where=counts > 0)
    return 0.5 * (e[1:] + e[:-1]), np.sqrt(rms), counts


def fig_error_by_height(errors: Mapping[str, tuple[ArrayLike, ArrayLike]], path: str | Path,
                        bins: int = 12) -> list[Path]:
    """RMS fit error per height for several models (Cartesian vs cylindrical).

    The paper (Sec. 4.3, 3) says the cylindrical model is closer to the original
    shape "at the bottom of the heart"; this figure measures it.

    Parameters
    ----------
    errors : mapping of str to (heights_mm, distances_mm)
        Per model: the height of every data point on the long axis and its distance to
        that model, mm.
    path : path-like
    bins : int
        Number of equal height bins over the combined range.

    Returns
    -------
    list of Path
        ``[png, svg]``; binned RMS (mm) against height (mm), one line per model, with
        the point count per bin below.
    """
    if not errors:
        raise InputError("errors is empty; pass {model name: (heights_mm, distances_mm)}")
    data = {k: (np.asarray(h, float).ravel(), np.asarray(d, float).ravel())
            for k, (h, d) in errors.items()}
    allh = np.concatenate([h for h, _ in data.values()])
    if allh.size == 0 or not np.all(np.isfinite(allh)):
        raise InputError("heights must be finite and not all empty")
    edges = np.linspace(allh.min(), allh.max() + 1e-9 * max(1.0, abs(allh.max())), bins + 1)
    fig = new_figure((7.6, 6.0))
    ax: Axes = fig.add_subplot(2, 1, 1)
    axc: Axes = fig.add_subplot(2, 1, 2, sharex=ax)
    width = (edges[1] - edges[0]) / (len(data) + 1)
    for n, (name, (h, d)) in enumerate(data.items()):
        centres, rms, counts = rms_by_height(h, d, edges)
        total = float(np.sqrt(np.mean(d**2))) if d.size else float("nan")
        ax.plot(centres, rms, marker="o", label=f"{name} (overall {fmt(total)} mm)")
        axc.bar(edges[:-1] + (n + 0.5) * width, counts, width=width, label=name)
    ax.set_ylabel("RMS distance (mm)")
    ax.set_ylim(bottom=0.0)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    ax.set_title("apex (left) to base (right)", fontsize=9, y=TITLE_Y)
    axc.set_xlabel("height on the long axis (mm)")
    axc.set_ylabel("points per bin")
    fig.suptitle("Fit error by height — Sec. 4.3: is the cylindrical model closer at the "
                 "bottom of the heart?", fontsize=10)
    return save_figure(fig, path)
