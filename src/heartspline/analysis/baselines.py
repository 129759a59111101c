"""Clinical volume methods, the baselines the B-spline model is compared against.

The paper (section 3.3) says the usual ways of measuring the left-ventricular volume,
"the volume of a truncated ellipse" and "the sum of multiple smaller volumes of several
slices", are "not accurate enough". This module implements them, and the two ways of
measuring a segmentation directly (voxel counting and marching cubes), so that the
claim can be checked on shapes of known volume:

- voxel counting (:func:`voxel_count_volume`, :func:`partial_volume_volume`): the
  mask is the object; a voxel is all in or all out, or holds a given fraction;
- disc (slice) summation (:func:`disc_summation_volume`): each slice is a prism as
  thick as the slice step;
- single-plane area-length (:func:`area_length_volume`): a prolate ellipsoid of
  revolution;
- bullet, 5/6 A L (:func:`bullet_volume`): a cylinder plus a hemi-ellipsoid;
- diameter-length ellipsoid (:func:`ellipsoid_volume`): an ellipsoid with axes L, D1, D2;
- marching cubes (:func:`marching_cubes_volume`): the closed iso-surface of the image.

The helpers :func:`long_axis_length`, :func:`mask_long_axis_length`,
:func:`cross_section_areas`, :func:`max_cross_section_area` and
:func:`long_axis_section_area` measure the L and A those formulas need, from a point
set or a mask, along a known :class:`~heartspline.geometry.AxisFrame`.

Conventions: masks are arrays in (z, y, x) order; ``spacing`` is (dz, dy, dx) in mm;
``affine`` is the (4, 4) voxel -> world map of :class:`heartspline.imaging.Volume`
(it maps ``[column, row, slice, 1]``); points are (N, 3) world mm. Every volume
returned is in ml (1 ml = 1000 mm^3), every area in mm^2 unless the name says cm2.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import BoolArray, FloatArray
from heartspline.errors import InputError
from heartspline.geometry import AxisFrame

__all__ = [
    "area_length_volume",
    "bullet_volume",
    "cross_section_areas",
    "disc_summation_volume",
    "discs_from_contours",
    "discs_from_mask",
    "ellipsoid_volume",
    "long_axis_length",
    "long_axis_section_area",
    "marching_cubes_volume",
    "mask_long_axis_length",
    "max_cross_section_area",
    "partial_volume_volume",
    "polygon_area_mm2",
    "polygon_area_vector",
    "voxel_count_volume",
]

MM3_PER_ML = 1000.0


# -- validation helpers ----------------------------------------------------------------
def _spacing(spacing: ArrayLike) -> FloatArray:
    s = np.asarray(spacing, dtype=float)
    if s.shape != (3,) or not np.all(np.isfinite(s)) or np.any(s <= 0.0):
        raise InputError(f"spacing must be three positive finite voxel sizes (dz, dy, dx) in "
                         f"mm; got {np.asarray(spacing).tolist()}")
    return s


def _mask3d(mask: ArrayLike, name: str = "mask") -> BoolArray:
    m = np.asarray(mask)
    if m.ndim != 3:
        raise InputError(f"{name} must be a 3-D (z, y, x) array; got shape {m.shape}")
    if m.dtype != np.bool_:
        raise InputError(f"{name} must be a boolean array; got dtype {m.dtype}. Build it "
                         f"with a comparison, e.g. labels == 3")
    return m


def _positive(value: float, name: str, unit: str) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0.0:
        raise InputError(f"{name} must be a positive finite number of {unit}; got {value!r}")
    return v


def _affine(affine: ArrayLike) -> FloatArray:
    a = np.asarray(affine, dtype=float)
    if a.shape != (4, 4) or not np.all(np.isfinite(a)):
        raise InputError(f"affine must be a finite (4, 4) voxel -> world matrix (Volume.affine);"
                         f" got shape {a.shape}")
    return a


def _voxel_centres(mask: BoolArray, affine: FloatArray) -> FloatArray:
    """World (x, y, z) mm of the centres of the True voxels of a (z, y, x) mask."""
    zyx = np.argwhere(mask).astype(float)
    return np.asarray(zyx[:, ::-1] @ affine[:3, :3].T + affine[:3, 3])


def _voxel_volume_mm3(affine: FloatArray) -> float:
    return float(abs(np.linalg.det(affine[:3, :3])))


def _voxel_widths_along(affine: FloatArray, direction: FloatArray) -> FloatArray:
    """Widths |d . e_i| of a voxel's three edge vectors projected on a unit direction, mm."""
    return np.asarray(np.abs(direction @ affine[:3, :3]), dtype=float)


def _voxel_extent_along(affine: FloatArray, direction: FloatArray) -> float:
    """Width of one voxel (a parallelepiped) projected on a unit direction, mm."""
    return float(_voxel_widths_along(affine, direction).sum())


def _projected_cdf(heights: FloatArray, widths: FloatArray, edges: FloatArray) -> FloatArray:
    """Voxels below each edge, counting each voxel's spread along the direction exactly.

    A voxel projects on a direction as the sum of three uniform variables (its edge
    vectors' widths ``widths``), so its share below height ``t`` is the cumulative
    distribution of that sum, a piecewise polynomial (a box spline):
    ``F(t) = sum_s (prod s) (t - c + s . w / 2)_+^n / (n! prod w)`` over the sign
    vectors ``s`` of the n non-negligible widths. Counting shares instead of centres
    removes the aliasing that binning voxel centres on an oblique axis suffers. Widths
    under 1e-3 of the total are treated as zero (an error below 1e-3 of a voxel).
    """
    w = widths[widths > 1e-3 * widths.sum()]
    n = len(w)
    signs = np.array(list(itertools.product((-1.0, 1.0), repeat=n)))
    shifts = signs @ (0.5 * w)
    coef = signs.prod(axis=1)
    norm = math.factorial(n) * float(np.prod(w))
    half = 0.5 * float(w.sum())
    c = np.sort(heights)
    below = np.searchsorted(c, edges - half)
    upto = np.searchsorted(c, edges + half)
    cdf = below.astype(float)
    for i, t in enumerate(edges):  # one pass per slab edge over the voxels that straddle it
        d = np.clip(t - c[below[i]:upto[i], None] + shifts[None, :], 0.0, None)
        cdf[i] += float((coef * d**n).sum()) / norm
    return cdf


# -- voxel counting --------------------------------------------------------------------
def voxel_count_volume(mask: ArrayLike, spacing: ArrayLike) -> float:
    """Volume of a binary mask by counting its voxels.

    Parameters
    ----------
    mask : ndarray of bool, shape (z, y, x)
        True inside the structure.
    spacing : array_like, shape (3,)
        Voxel size (dz, dy, dx) in mm.

    Returns
    -------
    float
        Volume in ml: ``count * dz * dy * dx / 1000``.

    Notes
    -----
    Assumes every voxel is wholly inside or wholly outside. Voxels cut by the surface
    are counted when their centre is inside, so the error is a surface effect: it
    shrinks like (voxel size / object size) and is typically well below 1 % for a
    left ventricle at 1 mm, a few per cent at 10 mm slices.

    Examples
    --------
    >>> voxel_count_volume(np.ones((10, 10, 10), dtype=bool), (1.0, 1.0, 1.0))
    1.0
    """
    m = _mask3d(mask)
    return float(np.count_nonzero(m)) * float(np.prod(_spacing(spacing))) / MM3_PER_ML


def partial_volume_volume(fractions: ArrayLike, spacing: ArrayLike) -> float:
    """Volume from per-voxel fill fractions (the partial-volume variant of voxel counting).

    Parameters
    ----------
    fractions : array_like of float, shape (z, y, x)
        Fraction of each voxel inside the structure, in [0, 1] (e.g. a blood-pool
        probability, or a label map resampled with linear interpolation).
    spacing : array_like, shape (3,)
        Voxel size (dz, dy, dx) in mm.

    Returns
    -------
    float
        Volume in ml: ``sum(fractions) * dz * dy * dx / 1000``.
    """
    f = np.asarray(fractions, dtype=float)
    if f.ndim != 3:
        raise InputError(f"fractions must be a 3-D (z, y, x) array; got shape {f.shape}")
    if not np.all(np.isfinite(f)) or f.min(initial=0.0) < 0.0 or f.max(initial=0.0) > 1.0:
        raise InputError(f"fractions must lie in [0, 1]; found values in "
                         f"[{np.nanmin(f)}, {np.nanmax(f)}]. Rescale them (e.g. divide by "
                         f"the label value) before measuring")
    return float(f.sum()) * float(np.prod(_spacing(spacing))) / MM3_PER_ML


# -- discs -----------------------------------------------------------------------------
def polygon_area_mm2(polygon: ArrayLike) -> float:
    """Area of a simple closed polygon, 2-D or planar 3-D (shoelace formula).

    Parameters
    ----------
    polygon : array_like, shape (n, 2) or (n, 3)
        Vertices in order (either sense) in mm; the last vertex joins the first and
        need not repeat it. 3-D vertices must lie in one plane.

    Returns
    -------
    float
        Area in mm^2, non-negative. For (n, 3) input this is the norm of the area
        vector ``0.5 * sum(p_i x p_i+1)``, which equals the area of a planar polygon
        in any orientation.

    Examples
    --------
    >>> polygon_area_mm2([[0, 0], [2, 0], [2, 3], [0, 3]])
    6.0
    """
    p = np.asarray(polygon, dtype=float)
    if p.ndim != 2 or p.shape[1] not in (2, 3) or len(p) < 3:
        raise InputError(f"a polygon is an (n, 2) or (n, 3) array with n >= 3 vertices; got "
                         f"shape {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError("polygon vertices must be finite; found NaN or inf")
    if p.shape[1] == 3:
        return float(np.linalg.norm(polygon_area_vector(p)))
    p = p - p.mean(axis=0)  # centring keeps the sum of cross products well conditioned
    q = np.roll(p, -1, axis=0)
    return float(0.5 * abs(np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1])))


def polygon_area_vector(polygon: ArrayLike) -> FloatArray:
    """Area vector ``0.5 * sum(p_i x p_i+1)`` of a closed 3-D polygon, mm^2, shape (3,).

    For a planar polygon its norm is the area and its direction the plane's normal (by
    the right-hand rule of the vertices' order); its component along a unit vector is
    the area of the polygon's projection across that vector.

    Parameters
    ----------
    polygon : array_like, shape (n, 3)
        Vertices in order, mm, finite (not checked: see :func:`polygon_area_mm2`).
    """
    p = np.asarray(polygon, dtype=float)
    p = p - p.mean(axis=0)  # centring keeps the sum of cross products well conditioned
    return np.asarray(0.5 * np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0))


def disc_summation_volume(areas_mm2: ArrayLike, slice_step_mm: float) -> float:
    """Volume by disc (slice) summation: the sum of the slice areas times the step.

    Parameters
    ----------
    areas_mm2 : array_like, shape (m,)
        Cross-sectional area of the structure on each of m equally spaced slices, mm^2
        (0 for slices that miss it).
    slice_step_mm : float
        Distance between slice centres along their normal, mm.

    Returns
    -------
    float
        ``sum(areas) * step / 1000`` ml.

    Notes
    -----
    This is the slice summation used clinically in short-axis MRI and CT ("Simpson's
    rule" in the clinical literature, although it is the midpoint rule): each slice
    stands for a prism of height ``step`` centred on it. On a shape whose area varies
    as a quadratic along the axis (a prolate ellipsoid) with slices centred on the
    intervals of a covering grid, the error is exactly ``+h^2/(8 a^2)`` of the volume
    (h the step, a the semi-long axis); with a random slice offset it also loses or
    gains the caps beyond the first and last slices.
    """
    a = np.asarray(areas_mm2, dtype=float)
    if a.ndim != 1 or len(a) == 0:
        raise InputError(f"areas_mm2 must be a 1-D array of slice areas; got shape {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0.0):
        raise InputError("slice areas must be finite and non-negative mm^2; found "
                         f"min {np.nanmin(a)}")
    step = _positive(slice_step_mm, "slice_step_mm", "mm")
    return float(a.sum()) * step / MM3_PER_ML


def discs_from_mask(mask: ArrayLike, spacing: ArrayLike) -> tuple[FloatArray, float]:
    """Slice areas of a mask along its slice (first) axis, for disc summation.

    Parameters
    ----------
    mask : ndarray of bool, shape (z, y, x)
    spacing : array_like, shape (3,)
        Voxel size (dz, dy, dx) in mm.

    Returns
    -------
    areas_mm2 : ndarray, shape (z,)
        Pixel count of each slice times ``dy * dx``.
    slice_step_mm : float
        ``dz``. ``disc_summation_volume(*discs_from_mask(m, s))`` then equals
        ``voxel_count_volume(m, s)``: on a mask the two methods coincide.
    """
    m = _mask3d(mask)
    dz, dy, dx = _spacing(spacing)
    areas = np.count_nonzero(m, axis=(1, 2)).astype(float) * dy * dx
    return areas, float(dz)


def discs_from_contours(polygons: Sequence[ArrayLike], slice_normal: ArrayLike, *,
                        slice_step_mm: float | None = None,
                        tolerance_mm: float = 0.5) -> tuple[FloatArray, float]:
    """Slice areas from closed contours (one or more per slice), for disc summation.

    Parameters
    ----------
    polygons : sequence of array_like, each shape (n_i, 3)
        Closed contours in world mm, each lying in one slice plane (an expert's
        endocardial tracings, say). Contours whose positions along the normal agree
        within ``tolerance_mm`` belong to one slice and their areas add.
    slice_normal : array_like, shape (3,)
        Direction normal to the slices (e.g. ``Volume.slice_normal``); normalised here.
    slice_step_mm : float, optional
        Slice step. By default it is the spacing of the slice positions, which must
        then be uniform (within ``tolerance_mm``) with no missing slice in between.
    tolerance_mm : float, optional
        Positions closer than this are one slice; steps that differ by more are an error.

    Returns
    -------
    areas_mm2 : ndarray, shape (m,)
        Area of each slice, ordered along the normal; each contour contributes the
        area of its projection on the slice plane, ``|a . n|`` with ``a`` its area
        vector (the true area for an in-plane contour).
    slice_step_mm : float
        The step used.
    """
    if len(polygons) == 0:
        raise InputError("discs_from_contours needs at least one contour; got none")
    n = np.asarray(slice_normal, dtype=float).reshape(-1)
    if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0.0:
        raise InputError(f"slice_normal must be a finite non-zero 3-vector; got {n.tolist()}")
    n = n / np.linalg.norm(n)
    areas = np.empty(len(polygons))
    positions = np.empty(len(polygons))
    for i, poly in enumerate(polygons):  # one loop per contour (per slice), not per point
        p = np.asarray(poly, dtype=float)
        if p.ndim != 2 or p.shape[1] != 3 or len(p) < 3:
            raise InputError(f"contour {i} must be an (n, 3) array of world mm with n >= 3; "
                             f"got shape {p.shape}")
        areas[i] = abs(float(polygon_area_vector(p) @ n))
        positions[i] = float(p.mean(axis=0) @ n)
    order = np.argsort(positions)
    positions, areas = positions[order], areas[order]
    new_slice = np.concatenate([[True], np.diff(positions) > tolerance_mm])
    slice_id = np.cumsum(new_slice) - 1
    slice_areas = np.asarray(np.bincount(slice_id, weights=areas), dtype=float)
    slice_pos = positions[new_slice]
    if slice_step_mm is not None:
        return slice_areas, _positive(slice_step_mm, "slice_step_mm", "mm")
    if len(slice_pos) < 2:
        raise InputError("all contours lie on one slice, so the slice step cannot be "
                         "inferred; pass slice_step_mm=")
    steps = np.diff(slice_pos)
    step = float(np.median(steps))
    if np.any(np.abs(steps - step) > tolerance_mm):
        raise InputError(f"the slice positions are not equally spaced (steps "
                         f"{np.round(steps, 3).tolist()} mm); a slice may be missing. "
                         f"Pass slice_step_mm= to sum them anyway")
    return slice_areas, step


# -- geometric formulas ----------------------------------------------------------------
def area_length_volume(area_mm2: float, length_mm: float) -> float:
    """Single-plane area-length volume, ``V = 8 A^2 / (3 pi L)``.

    Parameters
    ----------
    area_mm2 : float
        Area of the ventricle in a long-axis plane (the planimetered apical view), mm^2.
    length_mm : float
        Long-axis length, apex to the middle of the base, mm.

    Returns
    -------
    float
        Volume in ml.

    Notes
    -----
    Assumes a prolate ellipsoid of revolution with semi-axes a (long) and b: its long-
    axis section has ``A = pi a b`` and ``L = 2 a``, so ``8 A^2 / (3 pi L) = 4/3 pi a
    b^2`` exactly. Real ventricles are truncated at the base and not axially symmetric,
    which is where the method's error comes from.
    """
    a = _positive(area_mm2, "area_mm2", "mm^2")
    ell = _positive(length_mm, "length_mm", "mm")
    return 8.0 * a * a / (3.0 * np.pi * ell) / MM3_PER_ML


def bullet_volume(area_mm2: float, length_mm: float) -> float:
    """Bullet (hemi-ellipsoid plus cylinder) volume, ``V = 5/6 A L``.

    Parameters
    ----------
    area_mm2 : float
        Short-axis cross-sectional area at the base (mitral-valve level), mm^2.
    length_mm : float
        Long-axis length, apex to base, mm.

    Returns
    -------
    float
        Volume in ml.

    Notes
    -----
    The model is a cylinder of cross-section A over the basal half of the length and a
    hemi-ellipsoid of the same cross-section over the apical half:
    ``A L / 2 + (2/3) A (L / 2) = 5/6 A L``, exact for that shape. This is the
    "bullet" or "hemicylinder-hemiellipsoid" formula of echocardiography (e.g. Folland
    et al., Circulation 1979; 60: 760-766, which compared it with the other formulas
    here). Some texts take A at the papillary-muscle level instead, which
    underestimates the basal cylinder.
    """
    a = _positive(area_mm2, "area_mm2", "mm^2")
    ell = _positive(length_mm, "length_mm", "mm")
    return 5.0 / 6.0 * a * ell / MM3_PER_ML


def ellipsoid_volume(length_mm: float, d1_mm: float, d2_mm: float) -> float:
    """Diameter-length (prolate ellipsoid) volume, ``V = pi/6 L D1 D2``.

    Parameters
    ----------
    length_mm : float
        Long-axis length (the full major axis), mm.
    d1_mm, d2_mm : float
        Two orthogonal short-axis diameters (full, not semi-axes), mm.

    Returns
    -------
    float
        Volume in ml; exact for an ellipsoid with axes L, D1, D2.
    """
    ell = _positive(length_mm, "length_mm", "mm")
    d1 = _positive(d1_mm, "d1_mm", "mm")
    d2 = _positive(d2_mm, "d2_mm", "mm")
    return np.pi / 6.0 * ell * d1 * d2 / MM3_PER_ML


# -- marching cubes --------------------------------------------------------------------
def marching_cubes_volume(volume_or_mask: ArrayLike, level: float | None = None,
                          spacing: ArrayLike = (1.0, 1.0, 1.0)) -> tuple[float, float]:
    """Volume and surface area of the iso-surface of an image, by marching cubes.

    Parameters
    ----------
    volume_or_mask : array_like, shape (z, y, x)
        A boolean mask, or an intensity image (e.g. a smoothed mask or a CT in HU)
        whose region of interest is brighter than ``level``.
    level : float, optional
        Iso-value. Required for an intensity image; 0.5 (and only 0.5 makes sense)
        for a mask.
    spacing : array_like, shape (3,)
        Voxel size (dz, dy, dx) in mm.

    Returns
    -------
    volume_ml : float
        Volume enclosed by the mesh, by the divergence theorem: the sum of the signed
        volumes of the tetrahedra joining each triangle to the centroid.
    area_cm2 : float
        Mesh surface area (``skimage.measure.mesh_surface_area``), cm^2.

    Notes
    -----
    The image is padded by one voxel below ``level`` so that a structure touching the
    border is closed by a flat cap. On a binary mask the mesh follows the voxel
    staircase at half-voxel offsets: the volume is close to the voxel count but the
    area of a smooth surface is overestimated (about +8 to +10 % for a sphere); on a
    smoothed image (or a partial-volume one) both come within about 1 %.
    scikit-image's faces are wound clockwise seen from the brighter side with its
    default ``gradient_direction="descent"``, so the signed sum is negated; a result
    that is not positive means there is no region above ``level`` and is an error.
    """
    from skimage import measure  # heavy optional import

    data = np.asarray(volume_or_mask)
    if data.ndim != 3:
        raise InputError(f"marching_cubes_volume needs a 3-D (z, y, x) array; got shape "
                         f"{data.shape}")
    sp = _spacing(spacing)
    if data.dtype == np.bool_:
        if level not in (None, 0.5):
            raise InputError(f"a boolean mask has its surface at level 0.5; got level={level}")
        lev = 0.5
        field = data.astype(np.float64)
    else:
        if level is None:
            raise InputError("an intensity image needs level= (the iso-value, e.g. the "
                             "blood-pool threshold in HU); pass a boolean mask to use 0.5")
        lev = float(level)
        field = data.astype(np.float64)
    if not np.all(np.isfinite(field)):
        raise InputError("the image holds NaN or inf; fill them before meshing")
    if not (field.min() < lev < field.max()):
        raise InputError(f"level {lev} is outside the image's range [{field.min()}, "
                         f"{field.max()}]: there is no surface to mesh")
    pad_value = min(float(field.min()), lev) - 1.0
    field = np.pad(field, 1, mode="constant", constant_values=pad_value)
    verts, faces, _, _ = measure.marching_cubes(field, lev, spacing=tuple(sp))
    v = verts - verts.mean(axis=0)
    a, b, c = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
    signed_mm3 = -float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0
    if signed_mm3 <= 0.0:
        raise InputError(f"the iso-surface at level {lev} encloses no volume (signed volume "
                         f"{signed_mm3:.3g} mm^3); the region of interest must be brighter "
                         f"than the level (negate the image otherwise)")
    area_mm2 = float(measure.mesh_surface_area(verts, faces))
    return signed_mm3 / MM3_PER_ML, area_mm2 / 100.0


# -- long-axis length and cross-sections ----------------------------------------------
def long_axis_length(points: ArrayLike, frame: AxisFrame) -> float:
    """Extent of a point set along the frame's long axis, mm.

    Parameters
    ----------
    points : array_like, shape (N, 3)
        Surface or contour points, world mm.
    frame : AxisFrame
        Its ``axis`` is the long axis (apex -> base).

    Returns
    -------
    float
        ``max(z') - min(z')`` of the points in the frame, i.e. the distance between the
        two planes perpendicular to the axis that touch the shape (apex to base plane).
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or len(p) < 2:
        raise InputError(f"points must be an (N, 3) array of world mm with N >= 2; got shape "
                         f"{p.shape}")
    z = (p - frame.origin) @ frame.axis
    return float(z.max() - z.min())


def mask_long_axis_length(mask: ArrayLike, affine: ArrayLike, frame: AxisFrame) -> float:
    """Extent of a mask along the frame's long axis, voxels counted as boxes, mm.

    Parameters
    ----------
    mask : ndarray of bool, shape (z, y, x)
    affine : array_like, shape (4, 4)
        Voxel -> world map (``Volume.affine``).
    frame : AxisFrame

    Returns
    -------
    float
        Extent of the voxel centres plus the width of one voxel projected on the axis
        (``sum_i |axis . e_i|`` over the voxel's edge vectors), so that a box of n
        slices along an aligned axis measures ``n * dz``.
    """
    m = _mask3d(mask)
    aff = _affine(affine)
    if not m.any():
        raise InputError("the mask is empty; there is no long axis to measure")
    z = (_voxel_centres(m, aff) - frame.origin) @ frame.axis
    return float(z.max() - z.min()) + _voxel_extent_along(aff, frame.axis)


def cross_section_areas(mask: ArrayLike, affine: ArrayLike, frame: AxisFrame, *,
                        step_mm: float | None = None) -> tuple[FloatArray, FloatArray]:
    """Area profile of a mask perpendicular to the frame's long axis.

    Each voxel is spread along the axis as its box projects there (see Notes) and the
    spread volumes are summed in slabs of thickness ``step_mm``; the area of a slab is
    its volume divided by its thickness. For an axis along the slice direction and
    the default step this is exactly the pixel area of each slice.

    Parameters
    ----------
    mask : ndarray of bool, shape (z, y, x)
    affine : array_like, shape (4, 4)
        Voxel -> world map (``Volume.affine``).
    frame : AxisFrame
    step_mm : float, optional
        Slab thickness; default the width of one voxel projected on the axis.

    Returns
    -------
    z_mm : ndarray, shape (k,)
        Slab centres along the axis (frame z', mm), increasing apex -> base; the first
        slab starts where the lowest voxel's box starts.
    areas_mm2 : ndarray, shape (k,)

    Notes
    -----
    Binning voxel *centres* along an oblique axis aliases: the centres project on a
    lattice of heights, and a slab catches a varying number of its layers (errors of
    10-20 % per slab at 2 mm). Spreading each voxel by the exact distribution of its
    projected box (a box spline) removes it: the error left is that of the staircase
    mask itself.
    """
    m = _mask3d(mask)
    aff = _affine(affine)
    if not m.any():
        raise InputError("the mask is empty; there is no cross-section to measure")
    widths = _voxel_widths_along(aff, frame.axis)
    h = (float(widths.sum()) if step_mm is None
         else _positive(step_mm, "step_mm", "mm"))
    z = (_voxel_centres(m, aff) - frame.origin) @ frame.axis
    z0 = float(z.min()) - 0.5 * float(widths.sum())
    n_slabs = max(1, math.ceil((float(z.max()) - z0 + 0.5 * float(widths.sum())) / h - 1e-9))
    edges = z0 + np.arange(n_slabs + 1, dtype=float) * h
    counts = np.diff(_projected_cdf(z, widths, edges))
    centres = 0.5 * (edges[:-1] + edges[1:])
    return np.asarray(centres, dtype=float), np.asarray(counts * (_voxel_volume_mm3(aff) / h))


def max_cross_section_area(mask: ArrayLike, affine: ArrayLike, frame: AxisFrame, *,
                           step_mm: float | None = None) -> float:
    """Largest cross-section of a mask perpendicular to the long axis, mm^2.

    The short-axis area the bullet formula uses when the base is the widest level; see
    :func:`cross_section_areas` for the slabs and ``step_mm``.
    """
    return float(cross_section_areas(mask, affine, frame, step_mm=step_mm)[1].max())


def long_axis_section_area(mask: ArrayLike, affine: ArrayLike, frame: AxisFrame, *,
                           theta_rad: float = 0.0, thickness_mm: float | None = None) -> float:
    """Area of a mask's section by a plane containing the long axis, mm^2.

    The plane holds the axis and the direction at angle ``theta_rad`` from
    ``frame.reference`` (towards ``axis x reference``), as an apical long-axis view
    does; the area-length formula takes this area. It is estimated as the volume of
    the mask within ``thickness_mm / 2`` of the plane, each voxel spread across the
    plane's normal as its box projects there (as in :func:`cross_section_areas`),
    divided by the thickness.

    Parameters
    ----------
    mask : ndarray of bool, shape (z, y, x)
    affine : array_like, shape (4, 4)
        Voxel -> world map (``Volume.affine``).
    frame : AxisFrame
    theta_rad : float, optional
        Orientation of the plane about the axis.
    thickness_mm : float, optional
        Slab thickness; default the width of one voxel projected on the plane normal.

    Returns
    -------
    float
    """
    m = _mask3d(mask)
    aff = _affine(affine)
    if not m.any():
        raise InputError("the mask is empty; there is no section to measure")
    rot = frame.rotation
    in_plane = np.cos(theta_rad) * rot[0] + np.sin(theta_rad) * rot[1]
    normal = np.cross(frame.axis, in_plane)
    widths = _voxel_widths_along(aff, normal)
    h = (float(widths.sum()) if thickness_mm is None
         else _positive(thickness_mm, "thickness_mm", "mm"))
    d = (_voxel_centres(m, aff) - frame.origin) @ normal
    below = _projected_cdf(d, widths, np.array([-0.5 * h, 0.5 * h]))
    return float(below[1] - below[0]) * _voxel_volume_mm3(aff) / h
