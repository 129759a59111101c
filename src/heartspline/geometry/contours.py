"""ContourStack: surface points grouped by slice, the input of every surface fit."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import InputError
from heartspline.geometry.frames import AxisFrame

__all__ = ["SPARSE_SPACING_MM", "ContourStack"]

#: Native slices at least this far apart (mm) make a *sparse* stack: short-axis MRI,
#: whose contours stand for slabs (``docs/conventions.md``).
SPARSE_SPACING_MM = 3.0


@dataclass(frozen=True)
class ContourStack:
    """Surface points of one structure, slice by slice, in world millimetres.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Every surface point, world mm (x, y, z).
    slice_index : array_like of int, shape (N,)
        Slice each point belongs to, 0 .. m-1, ordered along ``frame.axis`` (apex first).
    frame : AxisFrame
        The long axis; slices are perpendicular to ``frame.axis``.
    grid : array_like, shape (n, m, 3), optional
        The paper's n x m matrix when every slice has the same ``n`` points at the same
        angles: ``grid[i, j]`` is angle ``i`` on slice ``j`` (world mm). ``None`` for
        scattered contours.
    label : str
        What the points outline: ``"outer"``, ``"endo"`` or ``"epi"``.
    meta : dict
        Provenance (source file, parameters, removed noise points...), JSON-ready.
    """

    points: FloatArray
    slice_index: IntArray
    frame: AxisFrame = field(default_factory=AxisFrame)
    grid: FloatArray | None = None
    label: str = "outer"
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise InputError(f"ContourStack points must be (N, 3); got shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise InputError("ContourStack points contain NaN or inf; remove them first")
        idx = np.asarray(self.slice_index)
        if idx.shape != (len(pts),):
            raise InputError(f"slice_index must have shape ({len(pts)},); got {idx.shape}")
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "slice_index", idx.astype(np.intp))
        if self.grid is not None:
            g = np.asarray(self.grid, dtype=float)
            if g.ndim != 3 or g.shape[2] != 3:
                raise InputError(f"ContourStack grid must be (n, m, 3); got {g.shape}")
            object.__setattr__(self, "grid", g)

    @property
    def n_slices(self) -> int:
        """Number of slices m."""
        return int(self.slice_index.max()) + 1 if len(self.slice_index) else 0

    def slice_points(self, j: int) -> FloatArray:
        """Points of slice ``j``, shape (n_j, 3), world mm."""
        return self.points[self.slice_index == j]

    @property
    def native_slices(self) -> bool:
        """Whether each slice is one contour on an image slice.

        True for expert contours, guide points and label maps contoured per slice; False
        for edges sampled by rays at chosen heights (``meta["n_angles"]``).
        """
        return "n_angles" not in self.meta or self.meta.get("method") == "slices"

    def slice_heights(self) -> FloatArray:
        """Mean height of each slice's points along ``frame.axis``, mm, shape (m,)."""
        z = self.frame.to_local(self.points)[:, 2]
        counts = np.bincount(self.slice_index, minlength=self.n_slices)
        sums = np.bincount(self.slice_index, weights=z, minlength=self.n_slices)
        return np.asarray(sums / np.maximum(counts, 1))

    def slice_spacing(self) -> float | None:
        """Spacing of the slices, mm (None for fewer than two slices).

        ``meta["slice_spacing_mm"]`` when recorded, else the median step between the
        slice heights.
        """
        if self.meta.get("slice_spacing_mm") is not None:
            return float(self.meta["slice_spacing_mm"])
        if self.n_slices < 2:
            return None
        return float(np.median(np.diff(np.sort(self.slice_heights()))))

    def sparse_ends(self) -> tuple[float, float] | None:
        """Where a model of a sparse stack closes: ``(z_apex, z_base)`` along the axis, mm.

        For native slices at least :data:`SPARSE_SPACING_MM` apart: the base ring on the
        basal contour's plane (the surface ends where the data end) and the apex pole
        half a spacing beyond the apical contour (the end of its slab: a bounded cap
        rather than a free extrapolation that folds near the pole). None otherwise.
        """
        spacing = self.slice_spacing()
        if not self.native_slices or spacing is None or spacing < SPARSE_SPACING_MM:
            return None
        h = np.sort(self.slice_heights())
        return float(h[0] - 0.5 * spacing), float(h[-1])

    @classmethod
    def from_grid(cls, grid: ArrayLike, frame: AxisFrame | None = None, label: str = "outer",
                  meta: dict[str, Any] | None = None) -> ContourStack:
        """Stack from the paper's n x m matrix, shape (n angles, m slices, 3), world mm."""
        g = np.asarray(grid, dtype=float)
        if g.ndim != 3 or g.shape[2] != 3:
            raise InputError(f"grid must be (n, m, 3); got {g.shape}")
        n, m, _ = g.shape
        idx = np.tile(np.arange(m), n)
        return cls(points=g.reshape(-1, 3), slice_index=idx, frame=frame or AxisFrame(),
                   grid=g, label=label, meta=dict(meta or {}))
