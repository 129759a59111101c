"""What an angle-major n x m grid of data shares: one height per slice, one angle per row.

A gridded contour stack (the paper's n x m matrix: n angles on m slices) whose slices
are perpendicular to the long axis keeps one height per column, and rays cast at fixed
angles keep one angle per row. Found once (:func:`slice_heights`, :func:`grid_layout`),
these let the parametrisation, the knot placement, the graph check and the separable
solve work on m heights and n angles, and spare each stage its own test of the grid's
regularity over every point. Where a grid is not that regular, the stages look at every
point, as for any other data.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from heartspline._typing import FloatArray

__all__ = ["HEIGHT_TOL", "ROW_TOL", "GridLayout", "GridScan", "grid_layout", "scan_grid",
           "slice_heights"]

ROW_TOL = 1e-12
"""Largest spread of u along a row for the row to keep one u (a fraction of a turn)."""
HEIGHT_TOL = 1e-12
"""Largest spread of a column's heights, relative to the largest height (at least 1 mm),
for the column to keep one height: far above the rounding of a frame change (about
1e-16 of the coordinates), far below any real difference between slices."""


@dataclass(frozen=True)
class GridLayout:
    """The parameters an angle-major n x m grid shares along its rows and columns.

    Parameters
    ----------
    shape : (int, int)
        (n angles, m slices); point ``i * m + j`` is angle i on slice j.
    v_cols : ndarray, shape (m,), optional
        Every column's v, where v depends on the column alone (every slice keeps one
        height and the base rim is a plane); ``None`` otherwise.
    u_rows : ndarray, shape (n,), optional
        Every row's u in [0, 1) (its first column's), where each row keeps it to
        :data:`ROW_TOL`; ``None`` otherwise.
    u_low, u_high : ndarray, shape (n,), optional
        Each such row's smallest and largest u.
    z_range : (float, float), optional
        The lowest and the highest of all the grid's heights, mm.
    """

    shape: tuple[int, int]
    v_cols: FloatArray | None
    u_rows: FloatArray | None
    u_low: FloatArray | None = None
    u_high: FloatArray | None = None
    z_range: tuple[float, float] | None = None

    @property
    def separable(self) -> bool:
        """One u per row and one v per column: a tensor grid of parameters."""
        return self.v_cols is not None and self.u_rows is not None


@dataclass(frozen=True)
class GridScan:
    """What one look at an angle-major grid's cylindrical coordinates finds, row and column.

    Parameters
    ----------
    u : ndarray, shape (n m,)
        Every point's u = theta / 2 pi (eq. 5's theta in [0, 2 pi)).
    u_low, u_high : ndarray, shape (n,)
        Each row's smallest and largest u.
    z_low, z_high : ndarray, shape (m,)
        Each column's lowest and highest height, mm.
    heights : ndarray, shape (m,), optional
        The columns' heights where every column keeps one (:func:`slice_heights`).
    z_range : (float, float)
        The lowest and the highest height of the grid, mm (its own extremes).
    """

    u: FloatArray
    u_low: FloatArray
    u_high: FloatArray
    z_low: FloatArray
    z_high: FloatArray
    heights: FloatArray | None
    z_range: tuple[float, float]


def scan_grid(rtz: FloatArray, shape: tuple[int, int]) -> GridScan:
    """The :class:`GridScan` of an (n, m) grid's (r, theta, z), shape (n m, 3).

    Each quantity once: the stages that need the rows' angles (the rim test, the
    layout) or the heights' extremes (the parametrisation, the graph check) read them
    here instead of each reducing the grid again.
    """
    u = rtz[:, 1] / (2.0 * np.pi)
    ug = u.reshape(shape)
    z = rtz[:, 2].reshape(shape)
    z_low, z_high = z.min(axis=0), z.max(axis=0)
    return GridScan(u, ug.min(axis=1), ug.max(axis=1), z_low, z_high,
                    _kept_heights(z, z_low, z_high), (float(z_low.min()), float(z_high.max())))


def _kept_heights(grid: FloatArray, low: FloatArray, high: FloatArray) -> FloatArray | None:
    """The first row of the (n, m) heights where every column spreads by at most the tolerance."""
    first = grid[0]
    tol = HEIGHT_TOL * max(1.0, float(np.abs(first).max()))
    return first.copy() if float((high - low).max()) <= tol else None


def slice_heights(z: FloatArray, shape: tuple[int, int]) -> FloatArray | None:
    """Each column's height where every column of the (n, m) grid keeps one.

    A column keeps one height when its heights spread by at most :data:`HEIGHT_TOL`
    times the largest height (at least 1 mm): the slices of a stack perpendicular to
    the axis, also after the rounding of a frame change.

    Parameters
    ----------
    z : ndarray, shape (n m,)
        Local heights, angle-major, mm.
    shape : (int, int)
        (n, m).

    Returns
    -------
    ndarray, shape (m,), or None
        The first row's heights, where every column keeps one.
    """
    grid = z.reshape(shape)
    return _kept_heights(grid, grid.min(axis=0), grid.max(axis=0))


def grid_layout(shape: tuple[int, int], u: FloatArray, v_cols: FloatArray | None,
                scan: GridScan | None = None) -> GridLayout:
    """The layout of an (n, m) grid with parameters ``u`` (n m,) and known column v.

    A row keeps one u where its spread is at most :data:`ROW_TOL` and u lies in [0, 1).
    ``scan``: the grid's :class:`GridScan`, whose u is ``u``: its rows' extremes and
    height range are taken from it.
    """
    ug = u.reshape(shape)
    lo, hi = (ug.min(axis=1), ug.max(axis=1)) if scan is None else (scan.u_low, scan.u_high)
    z_range = None if scan is None else scan.z_range
    keeps = bool(lo.min() >= 0.0) and bool(hi.max() < 1.0) and float((hi - lo).max()) <= ROW_TOL
    if not keeps:
        return GridLayout(shape, v_cols, None, z_range=z_range)
    return GridLayout(shape, v_cols, ug[:, 0].copy(), lo, hi, z_range)
