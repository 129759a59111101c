r"""A binary mask as a surface the closed models can hold: one radius per angle and height.

The closed models (:mod:`heartspline.models`) are graphs :math:`r(\theta, z)` about a
straight long axis. A real whole-heart mask is not one: the great vessels, the atrial
appendages and the grooves between the chambers leave rays from any axis that cross
its border several times. Two steps turn a mask into such a graph honestly.

**The axis** (:func:`star_axis`). For a candidate axis (a direction through a point)
the mask is cut by planes across it and every plane by rays from the axis point. The
*star hull* keeps, on each ray, everything up to the outermost mask sample; its
volume exceeds the mask's by the parts that the axis cannot see (concavities, and the
wedge between the axis and a cross-section that does not contain it). The score of an
axis is that relative excess plus :data:`MISS_WEIGHT` times the fraction of rays that
meet no mask on planes that do meet it (an axis that leaves the mask makes the graph
extrapolate there). The three principal directions and :data:`N_DIRECTIONS` directions
spread over a hemisphere, all through the mask's centroid, are scored on a coarse
sampling; the best two are moved across themselves (6, 3, 1.5 mm) and tilted (7, 3.4,
1.7 degrees) while the score falls.

**The radius** (:func:`star_stack`). On each ray the mask's *equal-area radius*
:math:`r = \sqrt{2 \int_0^\infty m(\rho)\, \rho \, d\rho}` (m the mask sampled
with linear interpolation, so partial voxels count) is the radius of the circular
sector holding the same area as the mask holds along that ray. Where the ray crosses
the border once it is that crossing; where it crosses several times (two layers) it
lies between them, so the surface keeps the mask's volume slice by slice
(:math:`\sum \tfrac12 r^2 \Delta\theta \, \Delta z` is the mask's volume) instead of
the outermost crossing's excess. Rays with an equal-area radius under 3 mm (the ends
of an axis that leaves the mask) give no point: points on the axis would read as the
surface returning to it (the neck criterion of :mod:`heartspline.fitting.graph`).

Conventions: world millimetres; a mask is a :class:`~heartspline.imaging.Volume`
whose data are (z, y, x) voxels, non-zero inside; the returned frame's axis points
from the end with the smaller cross-sections to the larger one (the apex of a heart,
not its base, has the smaller cross-sections).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.geometry.contours import ContourStack
from heartspline.geometry.frames import AxisFrame
from heartspline.imaging.volume import Volume

__all__ = ["MISS_WEIGHT", "N_DIRECTIONS", "StarFit", "star_axis", "star_measures", "star_stack"]

N_DIRECTIONS = 60
"""Directions tried over the hemisphere by :func:`star_axis` (besides the principal ones)."""
MISS_WEIGHT = 0.2
"""Weight of the rays that miss the mask in the axis score: an axis that leaves the mask
(its planes' rays find nothing) makes the graph extrapolate there, so it costs even
where the star hull's excess is small."""

# (rays per plane, plane spacing mm, sample spacing mm) of the search and of the result
_COARSE: tuple[int, float, float] = (32, 4.5, 1.5)
_FINE: tuple[int, float, float] = (120, 1.5, 0.5)


@dataclass(frozen=True)
class StarFit:
    """How well an axis sees a mask, from :func:`star_measures`.

    Attributes
    ----------
    frame : AxisFrame
        The axis.
    mask_ml : float
        The mask's volume summed over the sectors, ml.
    hull_ml : float
        Volume of the star hull (each ray filled to its outermost mask sample), ml.
    coverage : float
        Fraction of the rays (on planes that meet the mask) whose sector holds mask.
    """

    frame: AxisFrame
    mask_ml: float
    hull_ml: float
    coverage: float

    @property
    def excess(self) -> float:
        """Relative volume the axis cannot see: ``hull_ml / mask_ml - 1``."""
        return self.hull_ml / max(self.mask_ml, 1e-12) - 1.0

    def score(self, miss_weight: float = MISS_WEIGHT) -> float:
        """What :func:`star_axis` minimises: ``excess + miss_weight * (1 - coverage)``."""
        return self.excess + miss_weight * (1.0 - self.coverage)


def _check_mask(mask: Volume) -> FloatArray:
    data = np.asarray(mask.data)
    if data.ndim != 3:
        raise InputError(f"a mask must be a 3-D volume; got shape {data.shape}")
    m = (data != 0).astype(np.float32)
    if m.sum() < 8:
        raise InputError(f"the mask holds {int(m.sum())} voxels; a surface needs a "
                         "structure of at least 8 voxels")
    return m


def _sample(m: FloatArray, mask: Volume, world: FloatArray, order: int) -> FloatArray:
    """Mask values at world points (..., 3), 0 outside the grid."""
    idx = mask.world_to_index(world.reshape(-1, 3))  # (z, y, x)
    vals = ndimage.map_coordinates(m, idx.T, order=order, mode="constant", cval=0.0)
    return np.asarray(vals).reshape(world.shape[:-1])


def _extent(m: FloatArray, mask: Volume, frame: AxisFrame) -> tuple[float, float, float]:
    """Heights (lowest, highest) of the mask along the frame axis, and its largest radius."""
    pts = mask.index_to_world(np.argwhere(m > 0))
    loc = frame.to_local(pts)
    return (float(loc[:, 2].min()), float(loc[:, 2].max()),
            float(np.hypot(loc[:, 0], loc[:, 1]).max()))


def _ray_profiles(m: FloatArray, mask: Volume, frame: AxisFrame, n_angles: int,
                  step_mm: float, dr_mm: float, order: int
                  ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Mask samples on rays, shape (slices, angles, radii), and heights, angles, radii."""
    lo, hi, rmax = _extent(m, mask, frame)
    n_sl = max(2, int(np.floor((hi - lo) / step_mm)) + 1)
    heights = 0.5 * (lo + hi) + step_mm * (np.arange(n_sl) - 0.5 * (n_sl - 1))
    theta = 2.0 * np.pi * np.arange(n_angles) / n_angles
    radii = dr_mm * (np.arange(int(np.ceil((rmax + 2 * dr_mm) / dr_mm))) + 0.5)
    rot = frame.rotation
    dirs = np.cos(theta)[:, None] * rot[0] + np.sin(theta)[:, None] * rot[1]
    world = (frame.origin + heights[:, None, None, None] * rot[2]
             + radii[None, None, :, None] * dirs[None, :, None, :])
    return (_sample(m, mask, world, order), np.asarray(heights, float), theta,
            np.asarray(radii, float))


def star_measures(mask: Volume, frame: AxisFrame, *, n_angles: int = 48,
                  step_mm: float = 3.0, dr_mm: float = 1.0) -> StarFit:
    """Mask volume, star-hull volume and ray coverage of ``mask`` about ``frame``'s axis.

    Parameters
    ----------
    mask : Volume
        Binary mask, non-zero inside.
    frame : AxisFrame
        The candidate axis.
    n_angles, step_mm, dr_mm : int, float, float
        Rays per plane, spacing of the planes (mm) and of the samples on a ray (mm).

    Returns
    -------
    StarFit
    """
    m = _check_mask(mask)
    return _measures(m, mask, frame, n_angles, step_mm, dr_mm)


def _measures(m: FloatArray, mask: Volume, frame: AxisFrame, n_angles: int,
              step_mm: float, dr_mm: float) -> StarFit:
    s, _, _, radii = _ray_profiles(m, mask, frame, n_angles, step_mm, dr_mm, 0)
    inside = np.asarray(s > 0.5, dtype=bool)
    dtheta = 2.0 * np.pi / n_angles
    area = (inside * radii).sum(axis=2) * dr_mm                    # int m rho drho
    has = np.asarray(inside.any(axis=2), dtype=bool)
    last = inside.shape[2] - 1 - np.argmax(inside[:, :, ::-1], axis=2)
    r_out = np.where(has, radii[last] + 0.5 * dr_mm, 0.0)
    mask_ml = float(area.sum() * dtheta * step_mm / 1000.0)
    hull_ml = float((0.5 * r_out**2).sum() * dtheta * step_mm / 1000.0)
    met = has[has.any(axis=1)]
    return StarFit(frame, mask_ml, hull_ml, float(met.mean()) if met.size else 0.0)


def _hemisphere(n: int) -> FloatArray:
    """N unit vectors spread evenly (Fibonacci) over the hemisphere z >= 0."""
    i = np.arange(n) + 0.5
    polar = np.arccos(1.0 - i / n)
    az = np.pi * (1.0 + np.sqrt(5.0)) * i
    return np.stack([np.cos(az) * np.sin(polar), np.sin(az) * np.sin(polar),
                     np.cos(polar)], axis=1)


def _oriented(m: FloatArray, mask: Volume, frame: AxisFrame) -> AxisFrame:
    """The frame with its axis from the smaller-section end to the larger one."""
    s, _, _, radii = _ray_profiles(m, mask, frame, 24, 3.0, 1.0, 0)
    area = ((s > 0.5) * radii).sum(axis=(1, 2))
    k = max(1, len(area) // 4)
    axis = frame.axis if area[:k].sum() <= area[-k:].sum() else -frame.axis
    return AxisFrame(origin=frame.origin, axis=axis)


def star_axis(mask: Volume, *, n_directions: int = N_DIRECTIONS,
              miss_weight: float = MISS_WEIGHT) -> StarFit:
    """The straight axis about which ``mask`` is closest to a graph r(theta, z).

    Parameters
    ----------
    mask : Volume
        Binary mask (whole heart, a chamber), non-zero inside.
    n_directions : int
        Directions tried over the hemisphere before refinement.
    miss_weight : float
        Weight of the rays that meet no mask in the score (:data:`MISS_WEIGHT`); 0
        scores the star-hull excess alone.

    Returns
    -------
    StarFit
        The axis with the smallest score (module docstring) and its measures, on
        120 rays per plane every 1.5 mm; the frame's origin is the mask's centroid
        moved onto the axis, its axis oriented from the smaller-section end to the
        larger.
    """
    m = _check_mask(mask)

    def coarse(frame: AxisFrame) -> StarFit:
        return _measures(m, mask, frame, *_COARSE)

    pts = mask.index_to_world(np.argwhere(m > 0))
    centre = pts.mean(axis=0)
    principal = np.linalg.eigh(np.cov(pts.T))[1].T
    dirs = np.vstack([principal, _hemisphere(n_directions)])
    tried = sorted((coarse(AxisFrame(origin=centre, axis=a)) for a in dirs),
                   key=lambda f: f.score(miss_weight))
    best = tried[0]
    for start in tried[:2]:
        cur = start
        for shift, tilt in ((6.0, 0.12), (3.0, 0.06), (1.5, 0.03)):
            improved = True
            while improved:
                improved = False
                rot = cur.frame.rotation
                moves = [cur.frame.origin + sgn * shift * rot[k] for k in (0, 1)
                         for sgn in (-1, 1)]
                cands = [AxisFrame(origin=o, axis=cur.frame.axis) for o in moves]
                cands += [AxisFrame(origin=cur.frame.origin,
                                    axis=cur.frame.axis + sgn * tilt * rot[k])
                          for k in (0, 1) for sgn in (-1, 1)]
                for cand in map(coarse, cands):
                    if cand.score(miss_weight) < cur.score(miss_weight) - 1e-4:
                        cur, improved = cand, True
        if cur.score(miss_weight) < best.score(miss_weight):
            best = cur
    frame = _oriented(m, mask, best.frame)
    return _measures(m, mask, frame, *_FINE)


def star_stack(mask: Volume, frame: AxisFrame, *, n_angles: int = 120, step_mm: float = 1.5,
               dr_mm: float = 0.25, label: str = "outer",
               min_radius_mm: float = 3.0) -> ContourStack:
    r"""Equal-area radii of ``mask`` on rays about ``frame``'s axis, as a contour stack.

    Parameters
    ----------
    mask : Volume
        Binary mask, non-zero inside.
    frame : AxisFrame
        The long axis (e.g. from :func:`star_axis`); planes are cut across it.
    n_angles : int
        Rays per plane, at :math:`\theta_i = 2 \pi i / n` from ``frame.reference``.
    step_mm : float
        Spacing of the planes along the axis, mm.
    dr_mm : float
        Spacing of the samples along a ray, mm.
    label : str
        The stack's label (``"outer"`` for the whole heart, ``"endo"`` for a cavity).
    min_radius_mm : float
        Rays whose equal-area radius is smaller give no point (their sector holds
        almost no mask: the axis has left it).

    Returns
    -------
    ContourStack
        One point per kept ray, world mm, slices apex -> base along ``frame.axis``;
        ``meta`` holds ``method`` ("equal-area rays"), ``n_angles``, ``heights_mm``,
        ``slice_spacing_mm``, ``n_dropped_rays`` (rays without a point),
        ``volume_ml`` (the mask's volume summed over the sectors) and ``frame``.
    """
    m = _check_mask(mask)
    s, heights, theta, radii = _ray_profiles(m, mask, frame, n_angles, step_mm, dr_mm, 1)
    r = np.sqrt(2.0 * (np.clip(s, 0.0, 1.0) * radii).sum(axis=2) * dr_mm)
    keep = r >= min_radius_mm
    rows = keep.any(axis=1)
    r, keep, heights = r[rows], keep[rows], heights[rows]
    rot = frame.rotation
    dirs = np.cos(theta)[:, None] * rot[0] + np.sin(theta)[:, None] * rot[1]
    pts = frame.origin + heights[:, None, None] * rot[2] + r[:, :, None] * dirs[None]
    slice_index = np.broadcast_to(np.arange(len(heights))[:, None], r.shape)
    volume = float((0.5 * r**2).sum() * (2 * np.pi / n_angles) * step_mm / 1000.0)
    meta = {"method": "equal-area rays", "n_angles": int(n_angles),
            "heights_mm": heights.tolist(), "slice_spacing_mm": float(step_mm),
            "n_dropped_rays": int((~keep).sum()), "volume_ml": volume,
            "frame": frame.to_dict()}
    grid = np.transpose(pts, (1, 0, 2)) if keep.all() else None
    return ContourStack(points=pts[keep], slice_index=slice_index[keep], frame=frame,
                        grid=grid, label=label, meta=meta)
