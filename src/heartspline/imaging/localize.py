"""Find the left ventricle in short-axis cine MRI from the images alone.

:func:`locate_lv` turns a cine stack (a :class:`~heartspline.imaging.volume.Volume` of
several phases) into an :class:`LVLocation`: per slice and phase the blood-pool centre,
its equivalent radius and a rough mask, the long axis through the centres, the slices
where the LV begins (base) and ends (apex), and end-diastole / end-systole from the
blood-pool area curve. It is the initialisation of an active surface, not a
segmentation: the masks are convex, star-shaped regions of the bright blood pool.

The method (no seed point needed; a seed is only a hint):

1. **Heart region.** The first temporal harmonic of every pixel
   (:func:`~heartspline.imaging.bloodpool.first_harmonic`) times its mean brightness,
   smoothed by 8 mm and taken as the median over slices, peaks on the ventricles: they
   are the only bright tissue whose intensity changes once per beat. A box of
   75 mm half-width around the peak (or around the seed) is the region searched. The
   peak falls anywhere between LV and RV, so steps 2-4 run twice: on every other phase
   around the peak, then on all phases around the LV that the first pass found (the
   thresholds and scores then depend on the LV, not on where the peak fell).
2. **Candidates.** The bright class of a three-class Otsu split of each slice, cut into
   connected components per phase, each with its roundness, the share of a myocardial
   ring around it and its cycle variation
   (:func:`~heartspline.imaging.bloodpool.find_candidates`).
3. **One LV per slice.** A component's score is the product of its roundness, ring and
   motion factors, its size (equivalent radius 5-40 mm) and a weak nearness to the
   region's centre. Components of one slice within half a radius of each other over the
   phases form a track; a track's support is its best score per phase averaged over all
   phases: the LV is round, wrapped in muscle and present in every phase, the RV is a
   crescent with a thin wall, fat and the chest wall do not change over the cycle.
4. **Across slices.** From the best-supported track (or the one nearest the seed) the
   chain goes slice by slice towards both ends, taking in each the supported track
   nearest the previous centre (within 20 mm); it stops where no track is within reach
   or the support falls below a quarter of the anchor's. Past the end with the smaller
   pool (the apex) one more slice is traced locally (step 5) and kept if a pool is
   there in half the phases: the apical pool is too faint for the region's thresholds.
   Where the anatomy tells the base (step 6), one slice past the basal end is traced so
   too and kept if it beats with the chain (its area over the cycle correlates with the
   chain's by 0.6 or more): the basal section, open to the outflow tract, has an
   incomplete muscle ring and can fall below the support bound.
5. **Per phase.** Each slice of the chain is traced by rays from its track centre
   (:func:`~heartspline.imaging.pooltrace.trace_slice`: coil shading flattened, an edge
   level near the compact muscle so that trabeculae fall inside, rays stopped 4 mm past
   the halfway level against openings into the outflow tract or atrium), each slice's
   rays capped by its neighbour's, outwards from the anchor
   (:func:`~heartspline.imaging.pooltrace.clip_to_neighbours`). The convex hull of the
   ray ends gives the mask (papillary muscles inside: the smooth-endocardium
   convention), its centroid the centre, sqrt(area / pi) the equivalent radius.
6. **Cycle and axis.** The blood-pool area summed over the chain's slices is the area
   curve; its maximum is ED, its minimum ES. The base is the end of the chain towards
   the patient's right, back and head where the image is in a patient frame (DICOM LPS,
   NIfTI RAS) and its slices are oblique to the world axes and within 60 degrees of that
   direction, as a short-axis stack is; otherwise the end with the larger ED pools. The
   long axis is the total-least-squares line through the ED centres, directed apex ->
   base.

``docs/localization.md`` gives the measured accuracy against expert contours.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage
from skimage.draw import polygon as fill_polygon

from heartspline._typing import BoolArray, FloatArray, IntArray
from heartspline.errors import InputError
from heartspline.geometry.frames import AxisFrame
from heartspline.imaging.beat import beats_with, summed_area
from heartspline.imaging.bloodpool import (
    Candidates,
    find_candidates,
    first_harmonic,
    normalise_slices,
)
from heartspline.imaging.pooltrace import RayPools, clip_to_neighbours, trace_slice
from heartspline.imaging.volume import Volume

__all__ = ["LVLocation", "locate_lv"]

_REGION_HALF_MM = 75.0      # heart-region box half-width (holds LV and RV of a dilated heart)
_HEART_SMOOTH_MM = 8.0
_RADIUS_MM = (5.0, 40.0)    # plausible LV blood-pool equivalent radii
_NEAR_MM = 50.0             # scale of the weak nearness-to-the-heart-centre factor
_STEP_MM = 20.0             # largest in-plane move of the LV centre between slices
_MIN_SUPPORT = 0.08         # below this no track is taken for an LV
#: The LV's long axis from apex to base points to the patient's right, back and head
#: (unit vectors in the two patient frames). Cosine with the localised axis: 0.96 on
#: Sunnybrook SC-HF-I-1, 0.98 on biv-me patient 1.
_APEX_TO_BASE = {"LPS": np.array([-1.0, 1.0, 1.0]) / np.sqrt(3.0),
                 "RAS": np.array([1.0, -1.0, 1.0]) / np.sqrt(3.0)}
#: The slices' stacking direction is taken to tell base from apex when its cosine with
#: that direction is at least this ...
_ANATOMY_MIN_COSINE = 0.5
#: ... and it is not within 15 degrees of a world axis (a stack along a world axis comes
#: from a phantom, a transverse scan or a conversion that kept no orientation).
_WORLD_AXIS_COSINE = float(np.cos(np.radians(15.0)))
#: A slice past the basal end is the LV's when it beats with the chain
#: (:func:`~heartspline.imaging.beat.beats_with`) and its pool is at most this times the
#: end slice's in radius.
_BASAL_GROWTH = 1.3


@dataclass(frozen=True)
class LVLocation:
    """Where the LV blood pool is in a short-axis cine, per slice and phase.

    Attributes
    ----------
    centres : ndarray, shape (t, z, 3)
        Blood-pool centre (centroid of the mask) of each phase and slice, world mm; NaN
        on slices outside :attr:`slices` (and on a phase where the pool was not found).
    radii : ndarray, shape (t, z)
        Equivalent radius sqrt(area / pi) of each mask, mm; NaN where no centre.
    masks : ndarray of bool, shape (t, z, y, x)
        A rough blood-pool region on the image grid (convex, papillary muscles inside).
    slices : ndarray of int, shape (m,)
        Volume slice indices holding the LV, ordered from base to apex.
    ed_phase, es_phase : int
        0-based phases of the largest and smallest blood-pool area.
    areas : ndarray, shape (t,)
        Blood-pool area summed over :attr:`slices`, mm^2 (times the slice step: a volume).
    axis_point : ndarray, shape (3,)
        A point of the long axis (the mean ED centre), world mm.
    axis_direction : ndarray, shape (3,)
        Unit direction of the long axis, apex -> base.
    quality : float
        0-1: the square root of the median score of the chain's tracks times the share of
        its (phase, slice) images where a pool was traced (0.69 on Sunnybrook SC-HF-I-1,
        0.47 on biv-me patient 1). Below about 0.2 the localisation is doubtful.
    meta : dict
        The heart-region centre, the thresholds and the per-slice supports (JSON-ready).
    """

    centres: FloatArray
    radii: FloatArray
    masks: BoolArray
    slices: IntArray
    ed_phase: int
    es_phase: int
    areas: FloatArray
    axis_point: FloatArray
    axis_direction: FloatArray
    quality: float
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def base_slice(self) -> int:
        """Volume slice index where the LV begins at the base."""
        return int(self.slices[0])

    @property
    def apex_slice(self) -> int:
        """Volume slice index of the last LV slice towards the apex."""
        return int(self.slices[-1])

    @property
    def frame(self) -> AxisFrame:
        """The long axis as an :class:`~heartspline.geometry.frames.AxisFrame` (apex -> base)."""
        return AxisFrame(self.axis_point, self.axis_direction)


@dataclass(frozen=True)
class _Track:
    """One blood-pool candidate of a slice followed over the phases."""

    centre: FloatArray      # (row, col) pixels
    radius: float           # median equivalent radius, mm
    support: float          # mean over phases of the best member score
    score: float            # median member score


def _check(cine: Volume) -> None:
    if cine.n_phases < 2 or cine.data.ndim != 4:
        raise InputError(f"locate_lv needs a cine series (a 4-D volume with several phases); "
                         f"got {cine.n_phases} phase(s) of shape {cine.data.shape}; read a "
                         "cine DICOM folder (all phases) or give a 4-D NIfTI")
    if cine.labels is not None:
        raise InputError("locate_lv works on cine intensities; this volume is a label map "
                         f"({sorted(cine.labels)}): read its structures with extract_labels")
    if not np.all(np.isfinite(cine.data)):
        raise InputError("the cine holds NaN or infinite values; expected finite "
                         "intensities; check the reader's rescale tags")


def _heart_centre(image: np.ndarray, harmonic: np.ndarray, dy: float, dx: float
                  ) -> tuple[int, int]:
    """Pixel (row, col) where the variation times brightness peaks (median over slices)."""
    varying = ndimage.gaussian_filter(harmonic * image.mean(axis=0),
                                      (0, _HEART_SMOOTH_MM / dy, _HEART_SMOOTH_MM / dx))
    peak = np.median(varying, axis=0)
    r, c = np.unravel_index(int(np.argmax(peak)), peak.shape)
    return int(r), int(c)


def _region(centre: tuple[int, int], shape: tuple[int, int], dy: float, dx: float
            ) -> tuple[int, int, int, int]:
    hr, hc = int(np.ceil(_REGION_HALF_MM / dy)), int(np.ceil(_REGION_HALF_MM / dx))
    r, c = centre
    return (max(r - hr, 0), min(r + hr + 1, shape[0]), max(c - hc, 0), min(c + hc + 1, shape[1]))


def _ramp(x: FloatArray, lo: float, hi: float) -> FloatArray:
    return np.asarray(np.clip((x - lo) / (hi - lo), 0.0, 1.0))


def _scores(c: Candidates, centre: tuple[int, int], motion_ref: float,
            spacing: tuple[float, float]) -> FloatArray:
    """LV likeness of every candidate, 0-1 (module docstring, step 3)."""
    lo, hi = _RADIUS_MM
    size = _ramp(c.radius, lo / 2, lo) * (1.0 - _ramp(c.radius, hi, 1.5 * hi))
    d = np.hypot((c.centre[:, 0] - centre[0]) * spacing[0], (c.centre[:, 1] - centre[1])
                 * spacing[1])
    near = np.exp(-0.5 * (d / _NEAR_MM) ** 2)
    motion = c.motion / (c.motion + 3.0 * motion_ref)
    return np.asarray(c.ratio * np.minimum(c.fill, 1.0) ** 2 * c.ring * motion * size * near)


def _tracks(c: Candidates, score: FloatArray, z: int, n_phases: int,
            spacing: tuple[float, float], keep: int = 4) -> list[_Track]:
    """The best-supported candidate tracks of slice ``z`` (module docstring, step 3)."""
    idx = np.flatnonzero((c.slice == z) & (score > 0))
    if idx.size == 0:
        return []
    mm = c.centre[idx] * np.asarray(spacing)
    dist = np.linalg.norm(mm[:, None, :] - mm[None, :, :], axis=2)
    near = dist <= np.maximum(0.5 * c.radius[idx], 3.0)[:, None]
    s, ph = score[idx], c.phase[idx]
    best = np.zeros((idx.size, n_phases))
    for p in range(n_phases):
        on = ph == p
        if on.any():
            best[:, p] = np.max(np.where(near[:, on], s[on][None, :], 0.0), axis=1)
    support = best.mean(axis=1)
    tracks: list[_Track] = []
    free = np.ones(idx.size, dtype=bool)
    for i in np.argsort(-support):
        if not free[i] or len(tracks) == keep:
            continue
        members = near[i] & free
        w = s[members]
        centre = (c.centre[idx][members] * w[:, None]).sum(axis=0) / w.sum()
        tracks.append(_Track(centre, float(np.median(c.radius[idx][members])),
                             float(support[i]), float(np.median(w))))
        free &= dist[i] > np.maximum(c.radius[idx][i], 5.0)
    return tracks


def _anchor(tracks: list[list[_Track]], seed_rc: FloatArray | None,
            spacing: tuple[float, float]) -> tuple[int, int]:
    """(slice, track) where the chain starts: the best support, or the track at the seed."""
    cand = [(z, k) for z, ts in enumerate(tracks) for k in range(len(ts))]
    if seed_rc is None:
        return max(cand, key=lambda zk: tracks[zk[0]][zk[1]].support)
    sz, sr = int(np.rint(seed_rc[0])), seed_rc[1:]

    def closeness(zk: tuple[int, int]) -> float:
        t = tracks[zk[0]][zk[1]]
        d = float(np.linalg.norm((t.centre - sr) * np.asarray(spacing)))
        return t.support * np.exp(-0.5 * (d / max(t.radius, 5.0)) ** 2 - abs(zk[0] - sz))

    return max(cand, key=closeness)


def _chain(tracks: list[list[_Track]], start: tuple[int, int], spacing: tuple[float, float]
           ) -> dict[int, _Track]:
    """Follow the LV from the anchor track to both ends of the stack (step 4)."""
    z0, k0 = start
    first = tracks[z0][k0]
    chain = {z0: first}
    for step in (-1, 1):
        prev, z = first, z0 + step
        while 0 <= z < len(tracks):
            best, value = None, 0.0
            for t in tracks[z]:
                d = float(np.linalg.norm((t.centre - prev.centre) * np.asarray(spacing)))
                v = t.support * np.exp(-0.5 * (d / (_STEP_MM / 2)) ** 2)
                if d <= _STEP_MM and t.support >= 0.25 * first.support and v > value:
                    best, value = t, v
            if best is None:
                break
            chain[z] = prev = best
            z += step
    return chain


def _apex_slice(smooth: np.ndarray, chain: dict[int, _Track], box: tuple[int, int, int, int],
                spacing: tuple[float, float], side: int | None = None
                ) -> tuple[int, _Track, RayPools] | None:
    """The faint slice just past the chain's apical end, traced locally, if the pool is there.

    At the apex the blood pool is small and partial-volumed, so its bright class is
    missed by the region's thresholds; traced with the end slice's centre and a smaller
    radius, it is taken when found in at least half the phases, 3 mm or more in radius,
    and within half a radius (+ 5 mm) of the end's centre. The apical end is the one the
    anatomy gives (``side``: +1 where the base lies towards increasing slice index, see
    :func:`_anatomical_side`), else the end with the smaller pool (the base is where the
    chain meets the valve plane).
    """
    zs = sorted(chain)
    if len(zs) < 2:
        return None
    lo_end, hi_end = chain[zs[0]], chain[zs[-1]]
    low_is_apex = lo_end.radius < hi_end.radius if side is None else side > 0
    z, end = (zs[0] - 1, lo_end) if low_is_apex else (zs[-1] + 1, hi_end)
    if not 0 <= z < smooth.shape[1]:
        return None
    guess = _Track(end.centre, max(0.6 * end.radius, _RADIUS_MM[0]), 0.0, 0.0)
    for _ in range(2):  # traced from the end's centre, then again from its own
        p = trace_slice(smooth[:, z], guess.centre, guess.radius, (box[0], box[2]), spacing)
        pool = p.median_pool(spacing)
        if p.found.mean() < 0.5 or pool is None:
            return None
        centre, radius = pool
        guess = _Track(centre, max(radius, _RADIUS_MM[0]), 0.0, 0.0)
    shift = np.hypot((centre[0] - end.centre[0]) * spacing[0],
                     (centre[1] - end.centre[1]) * spacing[1])
    if radius < 3.0 or shift > 0.5 * end.radius + 5.0:
        return None
    return z, guess, p


def _basal_slice(smooth: np.ndarray, chain: dict[int, _Track], pools: dict[int, RayPools],
                 box: tuple[int, int, int, int], spacing: tuple[float, float], side: int
                 ) -> tuple[int, _Track, RayPools] | None:
    """The slice just past the chain's basal end, traced locally, if it beats with the LV.

    The basal LV section is open to the outflow tract: its muscle ring is incomplete, so
    its LV-likeness can fall below the chain's bound (Sunnybrook SC-HF-I-1's basal slice
    has a third of the anchor's support, and lost it with the pixels interpolated to half
    their size or the image blurred by 1.5 mm: EDV -13 %). Traced with the end slice's
    centre and size (``side`` +1: the base lies towards increasing slice index), it is taken
    when its pool is found in at least half the phases, no more than
    :data:`_BASAL_GROWTH` times the end's and within half a radius (+ 5 mm) of its centre,
    and its area over the cycle correlates with the chain's summed area by at least
    :data:`~heartspline.imaging.beat.MIN_BEAT_CORRELATION`: it contracts with the
    ventricle, where the atrium fills.
    """
    zs = sorted(chain)
    z_end = zs[-1] if side > 0 else zs[0]
    z = z_end + side
    if not 0 <= z < smooth.shape[1]:
        return None
    end = chain[z_end]
    p = trace_slice(smooth[:, z], end.centre, end.radius, (box[0], box[2]), spacing)
    pool = p.median_pool(spacing)
    if p.found.mean() < 0.5 or pool is None:
        return None
    centre, radius = pool
    shift = np.hypot((centre[0] - end.centre[0]) * spacing[0],
                     (centre[1] - end.centre[1]) * spacing[1])
    if radius > _BASAL_GROWTH * end.radius or shift > 0.5 * end.radius + 5.0:
        return None
    below = np.array([pools[k].areas(spacing) for k in zs]).T
    if not beats_with(p.areas(spacing), summed_area(below)):
        return None
    return z, _Track(centre, radius, 0.0, 0.0), p


def _axis(points: FloatArray, towards_base: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Mean point and principal direction of ``points`` (n >= 1, 3), signed towards the base.

    One point: the direction is ``towards_base`` (the slice normal, signed).
    """
    point = points.mean(axis=0)
    if len(points) < 2:
        direction = towards_base
    else:
        direction = np.linalg.svd(points - point)[2][0]
    direction = direction / np.linalg.norm(direction)
    if direction @ towards_base < 0:
        direction = -direction
    return np.asarray(point), np.asarray(direction)


def _no_lv(cands: Candidates, score: FloatArray) -> InputError:
    if score.size:
        i = int(np.argmax(score))
        found = (f"the most LV-like bright region (slice {int(cands.slice[i])}, phase "
                 f"{int(cands.phase[i])}) has roundness {cands.ratio[i]:.2f}, muscle ring "
                 f"{cands.ring[i]:.2f}, radius {cands.radius[i]:.1f} mm, score {score[i]:.3f}")
    else:
        found = "no bright region at all near the moving part of the image"
    return InputError("no LV-like region found: expected a bright, round blood pool "
                      f"({_RADIUS_MM[0]:.0f}-{_RADIUS_MM[1]:.0f} mm radius) that changes over "
                      "the cycle with a ring of myocardium around it, on short-axis cine "
                      f"slices; {found}; check that the input is a short-axis cine (SSFP) of "
                      "the whole cycle, or pass seed= (a world point inside the LV)")


def locate_lv(cine: Volume, seed: ArrayLike | None = None) -> LVLocation:
    """Locate the LV blood pool, its long axis, base, apex, ED and ES in a short-axis cine.

    Parameters
    ----------
    cine : Volume
        Short-axis cine MRI, data (t, z, y, x) with ``t >= 2`` phases of one cycle and
        ``z`` parallel slices (a DICOM cine folder as :func:`heartspline.read` gives it,
        also a stack of single-slice series such as biv-me's).
    seed : array_like, shape (3,), optional
        A world point (x, y, z) mm in or near the LV blood pool: a hint that centres the
        search and picks the LV track nearest to it. Not needed.

    Returns
    -------
    LVLocation
        Per (phase, slice) centres, radii and masks; slices base -> apex; ED, ES; long
        axis; quality. See the module docstring for the method.

    Raises
    ------
    InputError
        The volume is not a cine (one phase, a label map, non-finite values), the seed is
        not a finite point inside the image, or no region looks like an LV blood pool.
    """
    _check(cine)
    nt, nz, ny, nx = cine.data.shape
    _, dy, dx = cine.spacing
    image = normalise_slices(cine.data)
    harmonic = first_harmonic(image)
    seed_rc = None if seed is None else _seed_index(cine, seed)
    centre = (_heart_centre(image, harmonic, dy, dx) if seed_rc is None
              else (int(np.rint(seed_rc[1])), int(np.rint(seed_rc[2]))))
    # Pass 1 (every other phase) finds the LV near the moving region's peak; pass 2
    # recentres the region on it, so that thresholds and scores depend on the LV only.
    first = _search(image[::2], harmonic, centre, seed_rc, (dy, dx))[3]
    mid = first[min(first, key=lambda z: abs(z - float(np.median(list(first)))))].centre
    box, cands, score, chain, smooth = _search(
        image, harmonic, (int(np.rint(mid[0])), int(np.rint(mid[1]))), seed_rc, (dy, dx))
    pools = {z: trace_slice(smooth[:, z], t.centre, t.radius, (box[0], box[2]), (dy, dx))
             for z, t in chain.items()}
    side = _anatomical_side(cine)
    apex = _apex_slice(smooth, chain, box, (dy, dx), side)
    if apex is not None:
        chain[apex[0]], pools[apex[0]] = apex[1], apex[2]
    base = None if side is None else _basal_slice(smooth, chain, pools, box, (dy, dx), side)
    if base is not None:
        chain[base[0]], pools[base[0]] = base[1], base[2]
    pools = clip_to_neighbours(pools, list(chain), float(np.sqrt(dy * dx)))
    rows, cols, area, masks = _rasterise(pools, (nt, nz, ny, nx), (dy, dx))
    zs = np.array(sorted(chain))
    found = np.isfinite(area[:, zs])
    if not found.any():
        raise _no_lv(cands, score)
    curve = summed_area(area[:, zs])
    ed, es = int(np.argmax(curve)), int(np.argmin(curve))
    idx = np.stack([np.broadcast_to(np.arange(nz, dtype=float), rows.shape), rows, cols],
                   axis=-1)
    centres = cine.index_to_world(idx)
    centres[~np.isfinite(area)] = np.nan
    order = _base_to_apex(zs, area[ed, zs], side)
    if side is not None:
        towards_base = cine.slice_normal * float(side)
    else:
        towards_base = cine.slice_normal * (-1.0 if order[0] < order[-1] else 1.0)
    pts = centres[ed, order]
    if np.isfinite(pts[:, 0]).sum() < min(2, order.size):  # ED pools missing: the medians
        pts = np.nanmedian(centres[:, order], axis=0)
    point, direction = _axis(pts[np.isfinite(pts[:, 0])], towards_base)
    quality = float(np.median([chain[z].score for z in zs]) ** 0.5 * found.mean())
    meta = {"heart_centre_px": list(centre), "region_px": list(box), "seeded": seed is not None,
            "base_from": "the patient's anatomy" if side is not None else "the larger pools",
            "support": {int(z): round(chain[int(z)].support, 4) for z in zs},
            "levels": {int(z): round(p.level, 4) for z, p in pools.items()}}
    return LVLocation(centres, np.sqrt(area / np.pi), masks, order, ed, es, curve, point,
                      direction, min(quality, 1.0), meta)


def _seed_index(cine: Volume, seed: ArrayLike) -> FloatArray:
    """Fractional (slice, row, col) index of a seed point, refused outside the image."""
    s = np.asarray(seed, dtype=float).reshape(-1)
    if s.size != 3 or not np.all(np.isfinite(s)):
        raise InputError(f"seed must be a finite world point (x, y, z) mm; got {seed!r}")
    idx = cine.world_to_index(s)
    nz, ny, nx = cine.shape
    if not (-0.5 <= idx[0] <= nz - 0.5 and 0 <= idx[1] < ny and 0 <= idx[2] < nx):
        raise InputError(f"seed {s.round(1).tolist()} mm lies outside the image (index "
                         f"{idx.round(1).tolist()} of shape {(nz, ny, nx)}); give a point "
                         "inside the LV blood pool, in world mm")
    return idx


def _rasterise(pools: dict[int, RayPools], shape: tuple[int, int, int, int],
               spacing: tuple[float, float]
               ) -> tuple[FloatArray, FloatArray, FloatArray, BoolArray]:
    """Centroid rows, cols, areas (t, z) (NaN where none) and masks (t, z, y, x)."""
    nt, nz, ny, nx = shape
    rows, cols, area = (np.full((nt, nz), np.nan) for _ in range(3))
    masks = np.zeros(shape, dtype=bool)
    for z, p in pools.items():
        for t, got in enumerate(p.shapes(spacing)):
            if got is not None:
                pr, pc, rows[t, z], cols[t, z], area[t, z] = got
                rr, cc = fill_polygon(pr, pc, (ny, nx))
                masks[t, z, rr, cc] = True
    return rows, cols, area, masks


def _search(image: np.ndarray, harmonic: np.ndarray, centre: tuple[int, int],
            seed_rc: FloatArray | None, spacing: tuple[float, float]
            ) -> tuple[tuple[int, int, int, int], Candidates, FloatArray, dict[int, _Track],
                       np.ndarray]:
    """Region, candidates, scores and the slice chain of the LV around ``centre`` (steps 2-4)."""
    nt, nz, ny, nx = image.shape
    box = _region(centre, (ny, nx), *spacing)
    cands, smooth = find_candidates(image, harmonic, box, spacing)
    motion_ref = max(float(np.median(harmonic[:, box[0]:box[1], box[2]:box[3]])), 1e-4)
    score = _scores(cands, centre, motion_ref, spacing)
    tracks = [_tracks(cands, score, z, nt, spacing) for z in range(nz)]
    if not any(t.support >= _MIN_SUPPORT for ts in tracks for t in ts):
        raise _no_lv(cands, score)
    chain = _chain(tracks, _anchor(tracks, seed_rc, spacing), spacing)
    return box, cands, score, chain, smooth


def _anatomical_side(cine: Volume) -> int | None:
    """+1 where the base lies towards increasing slice index, -1 the other way, else None.

    From the patient frame of the image (``meta["world_frame"]`` LPS or RAS) and
    :data:`_APEX_TO_BASE`, where the stacking direction is oblique to the world axes and
    within 60 degrees of that anatomical direction (:data:`_ANATOMY_MIN_COSINE`,
    :data:`_WORLD_AXIS_COSINE`): as a short-axis stack planned on the heart is.
    """
    prior = _APEX_TO_BASE.get(str(cine.meta.get("world_frame")))
    normal = cine.slice_normal
    if prior is None or float(np.max(np.abs(normal))) > _WORLD_AXIS_COSINE:
        return None
    cosine = float(normal @ prior)
    if abs(cosine) < _ANATOMY_MIN_COSINE:
        return None
    return 1 if cosine > 0 else -1


def _base_to_apex(zs: IntArray, ed_area: FloatArray, side: int | None = None) -> IntArray:
    """The chain's slices ordered from the base to the apex.

    By the patient's anatomy where the image's frame tells it (``side``, from
    :func:`_anatomical_side`), else the end with the larger ED pools is the base. The
    pools alone mislead on a stack that misses the apex and reaches the atrium, whose
    pool is smallest at ED (biv-me without its two apical slices: the atrium was taken for
    the apex and kept, EDV 189.7 ml, more than the whole stack's 162.8).
    """
    if zs.size < 2:
        return zs
    if side is not None:
        return zs[::-1] if side > 0 else zs
    ok = np.isfinite(ed_area)
    if ok.sum() < 2:
        return zs
    slope = np.polyfit(zs[ok].astype(float), ed_area[ok], 1)[0]
    return zs if slope < 0 else zs[::-1]
