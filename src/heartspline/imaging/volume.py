"""Volume: an image array with its physical geometry."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.errors import InputError

__all__ = ["Volume"]


@dataclass(frozen=True)
class Volume:
    """A 3-D image (or a cine series of them) and where its voxels are in the world.

    Parameters
    ----------
    data : ndarray, shape (z, y, x) or (t, z, y, x)
        Voxel values: HU for CT, arbitrary units for MRI, integers for label maps.
        Index order is (slice, row, column); a 4-D array holds one volume per phase.
    affine : array_like, shape (4, 4)
        Voxel -> world map in mm: ``world = affine @ [x, y, z, 1]`` where (x, y, z) are
        the *column, row, slice* indices (note: the reverse of the array's index order,
        as in NIfTI and DICOM). Voxel centres sit at integer indices.
    labels : dict of str to int, optional
        For label maps: structure name (``"endo"``, ``"myo"``, ``"rv"``...) -> value.
        ``None`` for intensity images.
    trigger_times_ms : array_like, shape (t,), optional
        Trigger time of each phase of a 4-D volume, ms.
    meta : dict
        Provenance: source path, reader, series description, modality... (JSON-ready).
    """

    data: np.ndarray
    affine: FloatArray = field(default_factory=lambda: np.eye(4))
    labels: dict[str, int] | None = None
    trigger_times_ms: FloatArray | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        data = np.asarray(self.data)
        if data.ndim not in (3, 4):
            raise InputError(
                f"a Volume holds a 3-D (z, y, x) or 4-D (t, z, y, x) array; got {data.ndim}-D "
                f"with shape {data.shape}")
        if min(data.shape) < 1:
            raise InputError(f"a Volume cannot be empty; got shape {data.shape}")
        aff = np.asarray(self.affine, dtype=float)
        if aff.shape != (4, 4) or not np.all(np.isfinite(aff)):
            raise InputError(f"affine must be a finite 4x4 matrix; got shape {aff.shape}")
        if abs(np.linalg.det(aff[:3, :3])) < 1e-12:
            raise InputError("affine is singular (a voxel spacing is zero); check the header")
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "affine", aff)
        if self.trigger_times_ms is not None:
            object.__setattr__(self, "trigger_times_ms",
                               np.asarray(self.trigger_times_ms, dtype=float))

    # -- geometry ---------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int, int]:
        """Spatial shape (z, y, x)."""
        s = self.data.shape[-3:]
        return (int(s[0]), int(s[1]), int(s[2]))

    @property
    def n_phases(self) -> int:
        """Number of cine phases (1 for a 3-D volume)."""
        return int(self.data.shape[0]) if self.data.ndim == 4 else 1

    @property
    def spacing(self) -> tuple[float, float, float]:
        """Voxel size in mm in array order (dz, dy, dx)."""
        cols = np.linalg.norm(self.affine[:3, :3], axis=0)  # x, y, z index steps
        return (float(cols[2]), float(cols[1]), float(cols[0]))

    def index_to_world(self, index: ArrayLike) -> FloatArray:
        """Map voxel indices, shape (..., 3) in array order (z, y, x), to world (x, y, z) mm."""
        idx = np.asarray(index, dtype=float)
        xyz = idx[..., ::-1]
        return np.asarray(xyz @ self.affine[:3, :3].T + self.affine[:3, 3])

    def world_to_index(self, points: ArrayLike) -> FloatArray:
        """Map world points, shape (..., 3) mm, to fractional indices in array order (z, y, x)."""
        p = np.asarray(points, dtype=float)
        inv = np.linalg.inv(self.affine)
        xyz = p @ inv[:3, :3].T + inv[:3, 3]
        return np.asarray(xyz[..., ::-1])

    @property
    def slice_normal(self) -> FloatArray:
        """Unit world direction of increasing slice index, shape (3,)."""
        v = self.affine[:3, 2]
        return np.asarray(v / np.linalg.norm(v))

    @property
    def plane_normal(self) -> FloatArray:
        """Unit normal of the slice planes, on the side of increasing slice index, (3,).

        The cross product of the in-plane index steps: :attr:`slice_normal` unless the
        grid is sheared (slices stepped off their normal, as under a tilted CT gantry),
        where the slices lie ``|affine[:3, 2] @ plane_normal|`` mm apart, not
        ``spacing[0]``.
        """
        n = np.cross(self.affine[:3, 0], self.affine[:3, 1])
        n = n / np.linalg.norm(n)
        return np.asarray(n if n @ self.affine[:3, 2] >= 0 else -n)

    def phase(self, t: int) -> Volume:
        """The 3-D volume of cine phase ``t`` (0-based)."""
        if self.data.ndim == 3:
            if t != 0:
                raise InputError(f"this volume has 1 phase; phase {t} was asked for")
            return self
        if not 0 <= t < self.n_phases:
            raise InputError(f"phase {t} is out of range; this series has {self.n_phases} "
                             f"phases (0 .. {self.n_phases - 1})")
        times = None
        meta = {**self.meta, "phase": int(t)}
        if self.trigger_times_ms is not None:
            meta["trigger_time_ms"] = float(self.trigger_times_ms[t])
        return Volume(self.data[t], self.affine, self.labels, times, meta)

    def mask(self, name: str) -> np.ndarray:
        """Boolean mask of one labelled structure, shape like :attr:`data`."""
        if self.labels is None:
            raise InputError("this volume is not a label map; pass labels= (e.g. "
                             "'endo=3,myo=2') or a preset when reading it")
        if name not in self.labels:
            raise InputError(f"label {name!r} is not in this label map; it has "
                             f"{sorted(self.labels)}")
        return np.asarray(self.data == self.labels[name])

    @classmethod
    def from_spacing(cls, data: ArrayLike, spacing: tuple[float, float, float],
                     origin: ArrayLike = (0.0, 0.0, 0.0), **kwargs: Any) -> Volume:
        """Axis-aligned volume from spacing (dz, dy, dx) mm and the world (x, y, z) of voxel 0."""
        dz, dy, dx = (float(s) for s in spacing)
        if min(dz, dy, dx) <= 0 or not np.all(np.isfinite([dz, dy, dx])):
            raise InputError(f"voxel spacing must be positive and finite; got {spacing}")
        aff = np.diag([dx, dy, dz, 1.0])
        aff[:3, 3] = np.asarray(origin, dtype=float)
        return cls(np.asarray(data), aff, **kwargs)
