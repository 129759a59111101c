r"""Image slices resampled on rays about a long axis: the active surface's view of the image.

The explicit active surface :math:`r(\theta, z)` moves along rays that start on the long
axis and run in each image slice. Sampling every slice once on a polar grid
(``n_angles`` rays of ``n_radii`` samples, ``step_mm`` apart) turns every later image
query of the evolution into a 1-D lookup along a ray: the grey value at a radius, and the
mean over a band of radii, from a cumulative sum (:meth:`PolarSlices.band_mean`).

For short-axis MRI (:func:`sample_polar`) the rays lie in the image slices, not
perpendicular to an oblique axis: there are 10 mm between slices and 1.4 mm within them,
so every sample is a bilinear value of one image, never a blend of two slices 10 mm apart.
For a dense volume (CT; :func:`sample_polar_frame`) the rays run in the planes
perpendicular to a long axis, as the paper's extraction casts them, sampled trilinearly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import InputError
from heartspline.geometry.frames import AxisFrame
from heartspline.imaging.volume import Volume

__all__ = ["PolarSlices", "sample_polar", "sample_polar_frame"]


@dataclass(frozen=True)
class PolarSlices:
    """Grey values on rays about the axis, slice by slice.

    Attributes
    ----------
    values : ndarray, shape (K, M, S)
        Grey value at slice ``k``, angle ``m``, radius ``radii_mm[s]`` (NaN outside the
        image).
    cumulative : ndarray, shape (K, M, S)
        Trapezoidal integral of ``values`` from radius 0, grey x mm (outside the image the
        last inside value is held).
    radii_mm : ndarray, shape (S,)
        ``0, step, 2 step, ...`` mm.
    angles : ndarray, shape (M,)
        Ray angles, radians, ``2 pi m / M``.
    centres : ndarray, shape (K, 3)
        Ray origin on each slice (the axis' crossing), world mm.
    directions : ndarray, shape (M, 3)
        Unit direction of each ray in the slice plane, world.
    slices : ndarray of int, shape (K,)
        Index of each slice in the volume.
    inside : ndarray of bool, shape (K, M, S)
        Whether a sample lies inside the image.
    """

    values: FloatArray
    cumulative: FloatArray
    radii_mm: FloatArray
    angles: FloatArray
    centres: FloatArray
    directions: FloatArray
    slices: IntArray
    inside: np.ndarray

    @property
    def step_mm(self) -> float:
        """Radial sample spacing, mm."""
        return float(self.radii_mm[1] - self.radii_mm[0])

    @property
    def max_radius_mm(self) -> float:
        """Largest sampled radius, mm."""
        return float(self.radii_mm[-1])

    def subset(self, keep: ArrayLike) -> PolarSlices:
        """The same rays on the slices ``keep`` (indices into :attr:`slices`) only."""
        i = np.asarray(keep, dtype=np.intp)
        return PolarSlices(self.values[i], self.cumulative[i], self.radii_mm, self.angles,
                           self.centres[i], self.directions, self.slices[i], self.inside[i])

    def _integral(self, radius: FloatArray) -> FloatArray:
        pos = np.clip(radius / self.step_mm, 0.0, len(self.radii_mm) - 1.000001)
        i = pos.astype(np.intp)
        f = pos - i
        c = self.cumulative
        k, m = np.indices(radius.shape)
        v0, v1 = self.values[k, m, i], self.values[k, m, i + 1]
        # exact integral of the linear interpolant from sample i to pos
        return c[k, m, i] + self.step_mm * f * (v0 + 0.5 * f * (v1 - v0))

    def value_at(self, radius: ArrayLike) -> FloatArray:
        """Grey value at ``radius[k, m]`` mm on each ray (linear), shape (K, M)."""
        r = np.asarray(radius, dtype=float)
        pos = np.clip(r / self.step_mm, 0.0, len(self.radii_mm) - 1.000001)
        i = pos.astype(np.intp)
        f = pos - i
        k, m = np.indices(r.shape)
        return (1 - f) * self.values[k, m, i] + f * self.values[k, m, i + 1]

    def band_mean(self, lo_mm: ArrayLike, hi_mm: ArrayLike) -> FloatArray:
        """Mean grey value between radii ``lo_mm[k, m]`` and ``hi_mm[k, m]``, shape (K, M).

        Radii are clipped to ``[0, max_radius_mm]``; a band of zero width gives the
        value at its radius.
        """
        lo = np.clip(np.asarray(lo_mm, dtype=float), 0.0, self.max_radius_mm)
        hi = np.clip(np.asarray(hi_mm, dtype=float), 0.0, self.max_radius_mm)
        width = hi - lo
        thin = width < 1e-6
        mean = (self._integral(hi) - self._integral(lo)) / np.where(thin, 1.0, width)
        return np.where(thin, self.value_at(lo), mean)

    def points(self, radius: ArrayLike) -> FloatArray:
        """World points at ``radius[k, m]`` mm on each ray, shape (K, M, 3)."""
        r = np.asarray(radius, dtype=float)
        return self.centres[:, None, :] + r[..., None] * self.directions[None, :, :]

    def leaves_image(self, radius: ArrayLike) -> np.ndarray:
        """Whether the point at ``radius[k, m]`` lies outside the image, (K, M) bool."""
        r = np.asarray(radius, dtype=float)
        pos = np.clip(np.rint(r / self.step_mm).astype(np.intp), 0, len(self.radii_mm) - 1)
        k, m = np.indices(r.shape)
        return ~self.inside[k, m, pos] | (r >= self.max_radius_mm)


def _in_plane_axes(volume: Volume) -> tuple[FloatArray, FloatArray]:
    """Unit world directions of the column and row index axes."""
    a = volume.affine[:3, :3]
    return a[:, 0] / np.linalg.norm(a[:, 0]), a[:, 1] / np.linalg.norm(a[:, 1])


def sample_polar(image: Volume, centres: ArrayLike, slices: ArrayLike, *, n_angles: int = 64,
                 max_radius_mm: float = 60.0, step_mm: float = 0.5) -> PolarSlices:
    """Resample image slices on rays from given centres (bilinear, in-plane).

    Parameters
    ----------
    image : Volume
        One 3-D image (one phase), (z, y, x).
    centres : array_like, shape (K, 3)
        Ray origin on each slice, world mm; projected onto the slice's plane.
    slices : array_like of int, shape (K,)
        Volume slice of each centre.
    n_angles : int
        Rays per slice, ``M``; angle 0 points along the image's column axis, angles grow
        towards its row axis.
    max_radius_mm : float
        Ray length, mm.
    step_mm : float
        Sample spacing along a ray, mm.

    Returns
    -------
    PolarSlices
    """
    if image.n_phases != 1:
        raise InputError(f"sample_polar needs one phase (a 3-D image); got {image.n_phases} "
                         "phases: pass volume.phase(t)")
    c = np.asarray(centres, dtype=float).reshape(-1, 3)
    ks = np.asarray(slices, dtype=np.intp).ravel()
    if len(ks) != len(c):
        raise InputError(f"{len(c)} centres but {len(ks)} slice indices")
    nz = image.shape[0]
    if np.any((ks < 0) | (ks >= nz)):
        raise InputError(f"slice indices must lie in 0..{nz - 1}; got {ks.tolist()}")
    e_col, e_row = _in_plane_axes(image)
    angles = 2.0 * np.pi * np.arange(n_angles) / n_angles
    # in-plane world directions; for a skewed affine the rows and columns need not be
    # perpendicular, so the direction is built in the plane's orthonormal frame
    e2 = e_row - e_col * float(e_row @ e_col)
    e2 /= np.linalg.norm(e2)
    dirs = np.cos(angles)[:, None] * e_col + np.sin(angles)[:, None] * e2
    radii = np.arange(0.0, max_radius_mm + 0.5 * step_mm, step_mm)
    idx_c = image.world_to_index(c)                       # (K, 3): slice, row, col
    idx_c[:, 0] = ks
    lin = np.linalg.inv(image.affine[:3, :3])             # world mm -> (col, row, slice)
    d_idx = (lin @ dirs.T).T[:, ::-1]                     # (M, 3): slice, row, col per mm
    d_idx[:, 0] = 0.0
    coords = (idx_c[:, None, None, :] + radii[None, None, :, None] * d_idx[None, :, None, :])
    flat = coords.reshape(-1, 3).T
    data = np.asarray(image.data, dtype=np.float32)
    vals = ndimage.map_coordinates(data, flat, order=1, mode="nearest").reshape(
        len(c), n_angles, len(radii)).astype(float)
    shape = np.asarray(image.shape[1:], dtype=float)
    inside = np.all((coords[..., 1:] >= -0.5) & (coords[..., 1:] <= shape - 0.5), axis=-1)
    cum = np.concatenate([np.zeros((*vals.shape[:2], 1)),
                          np.cumsum(0.5 * step_mm * (vals[..., 1:] + vals[..., :-1]), axis=-1)],
                         axis=-1)
    centres_w = image.index_to_world(idx_c)
    return PolarSlices(vals, cum, radii, angles, centres_w, dirs, ks, inside)


def sample_polar_frame(image: Volume, frame: AxisFrame, heights_mm: ArrayLike, *,
                       n_angles: int = 64, max_radius_mm: float = 80.0,
                       step_mm: float = 0.5) -> PolarSlices:
    """Resample a dense volume on rays perpendicular to a long axis (trilinear).

    Parameters
    ----------
    image : Volume
        One 3-D image, (z, y, x).
    frame : AxisFrame
        The long axis; angle 0 points along ``frame.reference``.
    heights_mm : array_like, shape (K,)
        Heights of the ray planes above ``frame.origin`` along ``frame.axis``, mm.
    n_angles, max_radius_mm, step_mm
        As :func:`sample_polar`.

    Returns
    -------
    PolarSlices
        ``slices`` numbers the planes 0 .. K-1.
    """
    if image.n_phases != 1:
        raise InputError(f"sample_polar_frame needs one phase (a 3-D image); got "
                         f"{image.n_phases} phases")
    h = np.asarray(heights_mm, dtype=float).ravel()
    angles = 2.0 * np.pi * np.arange(n_angles) / n_angles
    e1 = frame.to_world(np.array([[1.0, 0.0, 0.0]])) - frame.origin
    e2 = frame.to_world(np.array([[0.0, 1.0, 0.0]])) - frame.origin
    dirs = np.cos(angles)[:, None] * e1 + np.sin(angles)[:, None] * e2
    radii = np.arange(0.0, max_radius_mm + 0.5 * step_mm, step_mm)
    centres = frame.origin + h[:, None] * frame.axis
    world = centres[:, None, None, :] + radii[None, None, :, None] * dirs[None, :, None, :]
    idx = image.world_to_index(world)                                   # (K, M, S, 3)
    data = np.asarray(image.data, dtype=np.float32)
    vals = ndimage.map_coordinates(data, idx.reshape(-1, 3).T, order=1, mode="nearest"
                                   ).reshape(idx.shape[:3]).astype(float)
    shape = np.asarray(image.shape, dtype=float)
    inside = np.all((idx >= -0.5) & (idx <= shape - 0.5), axis=-1)
    cum = np.concatenate([np.zeros((*vals.shape[:2], 1)),
                          np.cumsum(0.5 * step_mm * (vals[..., 1:] + vals[..., :-1]), axis=-1)],
                         axis=-1)
    return PolarSlices(vals, cum, radii, angles, centres, dirs, np.arange(len(h)), inside)
