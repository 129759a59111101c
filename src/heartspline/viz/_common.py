"""Shared helpers of the figures, the viewer and the report.

Atomic output (temporary name in the target folder, then ``os.replace``), the control
net of any model in world millimetres (and one control point moved outward), the model's
cross-section by a plane (sampled meridians, or exact on a triangle mesh) and an image
resampled on a plane.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from heartspline._atomic import atomic_path
from heartspline._typing import BoolArray, FloatArray
from heartspline.errors import InputError, OutputError
from heartspline.geometry.cylindrical import from_cylindrical
from heartspline.geometry.frames import AxisFrame
from heartspline.imaging.volume import Volume
from heartspline.models.base import SurfaceModel
from heartspline.models.cartesian import CartesianModel
from heartspline.models.cylindrical import CylindricalModel
from heartspline.models.radial import RadialModel

__all__ = [
    "atomic_write",
    "control_net_local",
    "control_net_world",
    "cross_section",
    "height_range",
    "in_periodic_interval",
    "mesh_plane_segments",
    "output_folder",
    "outward_control_value",
    "plane_section",
    "sample_plane",
]


def output_folder(path: str | Path) -> Path:
    """Check that the folder of an output path exists and return the path.

    Raises
    ------
    OutputError
        When the folder is missing (outputs never create folders silently).
    """
    p = Path(path)
    if not p.parent.is_dir():
        raise OutputError(f"cannot write {p}: the folder {p.parent} does not exist; "
                          "create it first")
    return p


def atomic_write(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Write a file through a temporary name in the same folder, then rename it.

    Parameters
    ----------
    path : path-like
        Final file name.
    write : callable
        ``write(tmp_path)`` writes the whole file to ``tmp_path``.

    Returns
    -------
    Path
        ``path``.
    """
    final = output_folder(path)
    with atomic_path(final) as tmp:
        write(tmp)
    return final


def control_net_local(model: SurfaceModel) -> FloatArray:
    """Return the control net as points in the model's long-axis frame, shape (nu, nv, 3), mm.

    Cartesian nets are points already; cylindrical nets (r, theta, z) go through eq. 5;
    a radial net's scalar radii sit at the Greville abscissae of their basis functions
    (theta = 2 pi u, z = z_apex + H v^2).
    """
    cp = np.asarray(model.surface.control_points, dtype=float)
    nu, nv, _ = cp.shape
    if isinstance(model, CartesianModel):
        return cp
    if isinstance(model, CylindricalModel):
        return np.asarray(from_cylindrical(cp.reshape(-1, 3)).reshape(nu, nv, 3))
    if isinstance(model, RadialModel):
        gu, gv = model.surface.greville()
        t = 2.0 * np.pi * gu[:, None]
        r = cp[..., 0]
        z = np.broadcast_to(model.z_apex + model.height * gv[None, :] ** 2, r.shape)
        return np.stack([r * np.cos(t), r * np.sin(t), z], axis=-1)
    raise InputError(f"unknown model type {type(model).__name__}; expected a Cartesian, "
                     "cylindrical or radial model")


def control_net_world(model: SurfaceModel) -> FloatArray:
    """Return the control net in world mm, shape (nu, nv, 3) (see :func:`control_net_local`)."""
    return np.asarray(model.frame.to_world(control_net_local(model)))


def outward_control_value(model: SurfaceModel, i: int, j: int, displacement_mm: float
                          ) -> FloatArray:
    """Return control value (i, j) moved away from the long axis by ``displacement_mm``.

    The radius of a cylindrical (r, theta, z) or radial (r,) net; the in-plane radial
    direction of a Cartesian net. Raises when (i, j) does not exist or is the apex pole.
    """
    nu, nv = model.surface.shape
    if not (0 <= i < nu and 0 <= j < nv):
        raise InputError(f"control point ({i}, {j}) does not exist; the net is {nu} x {nv}")
    if model.closed and j == 0:
        raise InputError("row j = 0 of a closed model is the apex pole on the long axis: "
                         "moving one of its points would tear the apex open; pick j >= 1")
    cp = np.asarray(model.surface.control_points[i, j], dtype=float).copy()
    if isinstance(model, CartesianModel):
        radial = np.array([cp[0], cp[1], 0.0])
        norm = float(np.linalg.norm(radial))
        if norm < 1e-9:
            raise InputError(f"control point ({i}, {j}) lies on the long axis (the apex pole), "
                             "where outward is undefined; pick a row j >= 1")
        return np.asarray(cp + displacement_mm * radial / norm)
    cp[0] += displacement_mm  # cylindrical (r, theta, z) and radial (r,): the radius
    return cp


def in_periodic_interval(x: FloatArray, lo: float, hi: float) -> BoolArray:
    """Test x in [lo, hi) or, for a wrapped periodic interval (lo > hi), in [lo, 1) u [0, hi)."""
    if lo <= hi:
        return np.asarray((x >= lo) & ((x < hi) | (hi >= 1.0)))
    return np.asarray((x >= lo) | (x < hi))


def height_range(model: SurfaceModel, samples: tuple[int, int] = (64, 64)) -> tuple[float, float]:
    """Lowest and highest point of the surface along its long axis, local z in mm."""
    u = np.arange(samples[0]) / samples[0]
    z = model.frame.to_local(model.evaluate_grid(u, np.linspace(0.0, 1.0, samples[1])))[..., 2]
    return float(z.min()), float(z.max())


def plane_section(model: SurfaceModel, point: ArrayLike, normal: ArrayLike,
                  samples: tuple[int, int] = (128, 256)) -> FloatArray:
    """Where a plane cuts the surface, as a ring ordered by u.

    Each meridian u = const is sampled along v and the first sign change of the signed
    distance to the plane is interpolated linearly (error O(h^2) in the v step h).

    Parameters
    ----------
    model : SurfaceModel
    point : array_like, shape (3,)
        A point of the plane, world mm.
    normal : array_like, shape (3,)
        Plane normal (need not be unit length), world.
    samples : (int, int)
        Meridians (u) and samples along each (v).

    Returns
    -------
    ndarray, shape (K, 3)
        World mm. The first point is repeated at the end when every meridian crosses
        the plane (a closed ring); ``K = 0`` when the plane misses the surface.
    """
    n = np.asarray(normal, dtype=float).reshape(3)
    norm = float(np.linalg.norm(n))
    if not norm > 0:
        raise InputError(f"plane normal must be a non-zero vector; got {n.tolist()}")
    n = n / norm
    mu, mv = int(samples[0]), int(samples[1])
    u = np.arange(mu) / mu if model.closed else np.linspace(0.0, 1.0, mu)
    grid = model.evaluate_grid(u, np.linspace(0.0, 1.0, mv))
    dz = (grid - np.asarray(point, dtype=float).reshape(3)) @ n
    cross = (np.sign(dz[:, :-1]) != np.sign(dz[:, 1:])) | (dz[:, :-1] == 0.0)
    rows = np.flatnonzero(cross.any(axis=1))
    k = np.argmax(cross[rows], axis=1)
    z0, z1 = dz[rows, k], dz[rows, k + 1]
    same = z0 == z1
    t = np.where(same, 0.0, z0 / np.where(same, 1.0, z0 - z1))[:, None]
    ring = grid[rows, k] + t * (grid[rows, k + 1] - grid[rows, k])
    if model.closed and len(rows) == mu:
        ring = np.concatenate([ring, ring[:1]])
    return np.asarray(ring).reshape(-1, 3)


def mesh_plane_segments(vertices: ArrayLike, faces: ArrayLike, point: ArrayLike,
                        normal: ArrayLike) -> FloatArray:
    """Where a plane cuts a triangle mesh, as one line segment per cut triangle.

    A vertex on the plane counts as above it, so every triangle with vertices on both
    sides has exactly two crossing edges and gives one segment (linear interpolation of
    the signed distance along each edge); zero-length segments (a triangle touching the
    plane at a vertex) are dropped. Segments are not ordered or joined.

    Parameters
    ----------
    vertices : array_like, shape (V, 3)
        Mesh vertices, world mm.
    faces : array_like of int, shape (F, 3)
        Vertex indices of each triangle.
    point : array_like, shape (3,)
        A point of the plane, world mm.
    normal : array_like, shape (3,)
        Plane normal (need not be unit length).

    Returns
    -------
    ndarray, shape (K, 2, 3)
        Segment end points, world mm; ``K = 0`` when the plane misses the mesh.
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.intp)
    n = np.asarray(normal, dtype=float).reshape(3)
    if not float(np.linalg.norm(n)) > 0:
        raise InputError(f"plane normal must be a non-zero vector; got {n.tolist()}")
    d = (v - np.asarray(point, dtype=float).reshape(3)) @ (n / np.linalg.norm(n))
    above = (d >= 0.0)[f]
    count = above.sum(axis=1)
    cut = (count == 1) | (count == 2)
    f, above, count = f[cut], above[cut], count[cut]
    # The lone vertex is the one on its own side; the segment joins its two edges' crossings.
    lone = np.where(count == 1, np.argmax(above, axis=1), np.argmin(above, axis=1))
    rows = np.arange(len(f))
    a, b, c = (f[rows, (lone + k) % 3] for k in range(3))

    def crossing(i: np.ndarray, j: np.ndarray) -> FloatArray:
        t = d[i] / (d[i] - d[j])
        return np.asarray(v[i] + t[:, None] * (v[j] - v[i]))

    seg = np.stack([crossing(a, b), crossing(a, c)], axis=1)
    keep = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=-1) > 1e-12
    return np.asarray(seg[keep]).reshape(-1, 2, 3)


def cross_section(model: SurfaceModel, height_mm: float, samples: tuple[int, int] = (128, 256)
                  ) -> FloatArray:
    """Return the ring where the plane ``local z = height_mm`` of the model's frame cuts it.

    See :func:`plane_section`; returns shape (K, 3), world mm.
    """
    f = model.frame
    return plane_section(model, f.to_world(np.array([0.0, 0.0, float(height_mm)])), f.axis,
                         samples)


def sample_plane(volume: Volume, frame: AxisFrame, height_mm: float, lo: ArrayLike,
                 hi: ArrayLike, step_mm: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Resample a 3-D image on the plane ``local z = height_mm`` of a long-axis frame.

    In-plane coordinates (a, b) are world mm along the frame's x' and y' directions
    (``frame.rotation[0]`` and ``[1]``): world point = a x' + b y' + s z' with
    s = (origin + height_mm z') . z'. For a frame aligned with the world axes, a and b
    are world x and y.

    Parameters
    ----------
    volume : Volume
        3-D image (z, y, x).
    frame : AxisFrame
    height_mm : float
        Plane height in the frame, mm.
    lo, hi : array_like, shape (2,)
        Corners of the sampled (a, b) rectangle, mm.
    step_mm : float
        Sample spacing, mm.

    Returns
    -------
    image : ndarray, shape (len(b), len(a))
        Linear interpolation of ``volume.data``; NaN outside the volume.
    a, b : ndarray
        Sample coordinates, mm (image columns along a, rows along b).
    """
    from scipy.ndimage import map_coordinates

    if volume.data.ndim != 3:
        raise InputError(f"sampling a plane needs one 3-D volume; got a series of "
                         f"{volume.n_phases} phases: pass volume.phase(t)")
    if not step_mm > 0:
        raise InputError(f"step_mm must be positive; got {step_mm}")
    lo2, hi2 = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    a = np.arange(lo2[0], hi2[0] + 0.5 * step_mm, step_mm)
    b = np.arange(lo2[1], hi2[1] + 0.5 * step_mm, step_mm)
    rot = frame.rotation
    s = float(frame.to_world(np.array([0.0, 0.0, float(height_mm)])) @ rot[2])
    world = a[None, :, None] * rot[0] + b[:, None, None] * rot[1] + s * rot[2]
    idx = volume.world_to_index(world.reshape(-1, 3)).T
    img = map_coordinates(volume.data, idx, output=np.float64, order=1, cval=np.nan)
    return img.reshape(len(b), len(a)), a, b
