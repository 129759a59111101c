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

__all__ = ["HEIGHT_TOL", "ROW_TOL", "GridLayout", "grid_layout", "slice_heights"]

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
    """

    shape: tuple[int, int]
    v_cols: FloatArray | None
    u_rows: FloatArray | None
    u_low: FloatArray | None = None
    u_high: FloatArray | None = None

    @property
    def separable(self) -> bool:
        """One u per row and one v per column: a tensor grid of parameters."""
        return self.v_cols is not None and self.u_rows is not None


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
    first = grid[0]
    tol = HEIGHT_TOL * max(1.0, float(np.abs(first).max()))
    keeps = float((grid.max(axis=0) - grid.min(axis=0)).max()) <= tol
    return first.copy() if keeps else None


def grid_layout(shape: tuple[int, int], u: FloatArray, v_cols: FloatArray | None
                ) -> GridLayout:
    """The layout of an (n, m) grid with parameters ``u`` (n m,) and known column v.

    A row keeps one u where its spread is at most :data:`ROW_TOL` and u lies in [0, 1).
    """
    ug = u.reshape(shape)
    lo, hi = ug.min(axis=1), ug.max(axis=1)
    keeps = bool(lo.min() >= 0.0) and bool(hi.max() < 1.0) and float((hi - lo).max()) <= ROW_TOL
    if not keeps:
        return GridLayout(shape, v_cols, None)
    return GridLayout(shape, v_cols, ug[:, 0].copy(), lo, hi)
