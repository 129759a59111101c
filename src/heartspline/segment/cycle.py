"""The LV through the cardiac cycle: ED first, then each phase from its neighbour.

:func:`segment_cine` finds the LV (:func:`heartspline.imaging.localize.locate_lv`), evolves
the endocardium and the epicardium at end-diastole from that localisation
(:mod:`~heartspline.segment.active`), then both surfaces of every other phase, each
initialised with the converged surfaces of the phase next to it towards ED (forwards and
backwards round the cycle), held within the ED endocardium, and held to the ED surfaces
carried there by the wall's motion (:mod:`~heartspline.segment.motion`): the endocardium
at least as wide as the carried one, to within the field's smoothing (the compacted
trabeculae of end-systole lie inside it), the epicardium within the carried one plus
:data:`ED_MARGIN_MM`. Every phase is checked: an evolution that did not converge, a
surface that leaves the field of view, a cavity volume that differs from the last passed
phase's by more than the frames between them can change (:func:`max_phase_change` a
frame). A phase that fails is reported and left out of the ED/ES
choice; when more than ``MAX_FAILED_SHARE`` of the phases fail the segmentation is refused
(:class:`~heartspline.errors.FitError`), never a number.

The result is an :class:`ActiveSegmentation`: the contours of every phase on the image
slices, used by the study exactly as expert contours are (:mod:`heartspline.io.contours`).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from heartspline._typing import FloatArray
from heartspline.errors import FitError, InputError
from heartspline.imaging.beat import MIN_BEAT_CORRELATION, beats_with, summed_area
from heartspline.imaging.volume import Volume
from heartspline.io.contours import SunnybrookCase
from heartspline.segment.active import (
    ActiveOptions,
    Evolution,
    endo_field,
    evolve_endo,
    evolve_epi,
    widened,
)
from heartspline.segment.motion import carry_contours, radii_on_rays
from heartspline.segment.polar import PolarSlices, sample_polar

if TYPE_CHECKING:
    from heartspline.imaging.localize import LVLocation

__all__ = ["MAX_FAILED_SHARE", "MAX_PHASE_CHANGE", "MIN_BEAT_CORRELATION", "ActiveSegmentation",
           "PhaseResult", "dark_band_share", "max_phase_change", "segment_cine"]

#: Largest relative change of the cavity volume between neighbouring phases at 25 frames
#: per cycle (a healthy LV changes by under 15 % per frame at 20-30 frames);
#: :func:`max_phase_change` scales it to other frame counts.
MAX_PHASE_CHANGE = 0.25
#: :func:`max_phase_change`: the largest ejection fraction allowed for (hyperdynamic), the
#: share of the cycle that systole takes and the peak ejection rate over its mean.
_EF_MAX, _SYSTOLE_SHARE, _PEAK_RATE = 0.8, 1.0 / 3.0, 1.5
#: More failed phases than this share end the segmentation.
MAX_FAILED_SHARE = 0.25
#: A basal section larger than this times the largest section below it has opened into
#: the atrium or the outflow tract (the LV cavity is widest near the base, but not by
#: this much) ...
MAX_BASAL_GROWTH = 1.3
#: ... and is evolved again no wider, ray by ray, than this times the section below it.
MAX_BASAL_WIDENING = 1.1
#: The ED endocardium stays within this scale of the localised blood pool plus this
#: margin (mm) on each ray: the localisation is a convex outline of the bright pool, at most
#: some 5 mm inside an expert's contour (trabeculae, partial volume at the apex).
LOCATED_SCALE = 1.25
LOCATED_MARGIN_MM = 3.0
#: A later phase's endocardium stays within the end-diastolic one plus this margin, mm:
#: the cavity is largest at ED, and a basal section that opens into the outflow tract or
#: the atrium as the valve plane descends in systole cannot leak past it. Its epicardium
#: stays within the ED one carried there by the wall's motion plus the same margin
#: (``ActiveOptions.track_motion``; the basal slice excepted).
ED_MARGIN_MM = 2.0
#: Fewest slices of an LV segmentation.
MIN_SLICES = 3
#: A dip of the grey profile inside the ED endocardium (over its outer half) deeper than
#: this share of the slice's blood-to-wall contrast is a dark band the contour passed ...
DARK_BAND_DEPTH = 0.3
#: ... and when more than this share of the rays (basal slice left out) cross one, the
#: segmentation warns: a wall too thin for the edge level to find, with bright fat or the
#: right ventricle behind it (cine phantoms with a 3.4 and a 4.2 mm wall: 35 and 30 % of
#: the rays, EDV +35 %; Sunnybrook's and biv-me's cines 1.6 and 6 %, at most 5 and 12 %
#: as acquired otherwise; the other kinds of heart at most 2 %; measured 2026-12-17).
MAX_DARK_BAND_SHARE = 0.2
#: Gaussian smoothing of each slice before sampling, mm (the image noise, not anatomy).
SMOOTHING_MM = 1.0


@dataclass(frozen=True)
class PhaseResult:
    """The endocardium (and epicardium) of one phase, with its checks.

    Attributes
    ----------
    phase : int
        0-based phase.
    endo : Evolution
    epi : Evolution
    volume_ml : float
        Disc summation of the endocardial sections (area x slice step), ml.
    problems : list of str
        Why the phase failed; empty when it passed.
    seconds : float
        Run time of the phase's evolutions.
    slices : ndarray of int
        Volume slices of the contours, apex first.
    capped_basal : bool
        Whether the basal section opened into the outflow tract or the atrium and was
        closed no wider than the section below (:data:`MAX_BASAL_GROWTH`).
    widened_rays : int
        Rays on which the ED endocardium carried by the wall's motion lay outside the
        evolved one (:func:`_widened_to`; counted before the field's projection).
    """

    phase: int
    endo: Evolution
    epi: Evolution
    volume_ml: float
    problems: list[str] = field(default_factory=list)
    seconds: float = 0.0
    slices: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))
    capped_basal: bool = False
    widened_rays: int = 0

    @property
    def ok(self) -> bool:
        """Whether the phase passed every check."""
        return not self.problems


@dataclass(frozen=True)
class ActiveSegmentation(SunnybrookCase):
    """Automatic contours of a cine study, in the form of an expert contour case.

    ``contours`` holds the endocardium of every phase that passed its checks and the
    epicardium at ED (``(phase, kind) -> [(slice, polygon)]``, world mm);
    ``report`` the per-phase evolutions (iterations, convergence, volumes, failures),
    JSON-ready.
    """

    report: dict[str, Any] = field(default_factory=dict)

    @property
    def ed_phase(self) -> int:
        """The phase of the largest cavity (disc volume) among those that passed."""
        ok = {int(t): p["volume_discs_ml"] for t, p in self.report["phases"].items()
              if p["ok"]}
        return max(ok, key=ok.__getitem__)

    def failures(self) -> list[str]:
        """One line per phase that failed its checks (left out of the study)."""
        return [f"phase {t}: {'; '.join(self.report['phases'][t]['problems'])}"
                for t in self.report["failed_phases"]]

    def require(self, phase: int) -> None:
        """Raise when ``phase`` does not exist (InputError) or failed its checks (FitError)."""
        n = self.volume.n_phases
        if not 0 <= phase < n:
            raise InputError(f"phase {phase} does not exist: the cine has {n} phases "
                             f"(0..{n - 1})")
        if phase in self.report["failed_phases"]:
            raise FitError(f"the active surface failed at phase {phase} "
                           f"({'; '.join(self.report['phases'][phase]['problems'])}), so it "
                           "gives no number there; choose another --phase")


def _smoothed(image: Volume) -> Volume:
    dy, dx = image.spacing[1:]
    data = ndimage.gaussian_filter(np.asarray(image.data, dtype=np.float32),
                                   (0, SMOOTHING_MM / dy, SMOOTHING_MM / dx))
    return Volume(data, image.affine)


def _axis_centres(volume: Volume, slices: np.ndarray, point: FloatArray,
                  direction: FloatArray) -> FloatArray:
    """Where the long axis crosses each slice plane, (K, 3) world mm."""
    normal = volume.plane_normal
    out = []
    for k in slices:
        p0 = volume.index_to_world([float(k), 0.0, 0.0])
        den = float(direction @ normal)
        if abs(den) < 0.2:
            raise InputError(f"the long axis lies within 12 degrees of the image slices "
                             f"(cosine {den:.2f} with their normal); expected short-axis "
                             "slices, roughly perpendicular to the LV's long axis")
        out.append(point + direction * float((p0 - point) @ normal) / den)
    return np.asarray(out)


def _ray_centres(loc: LVLocation, slices: np.ndarray, crossings: FloatArray) -> FloatArray:
    """Origin of each slice's rays: its blood pool's centre at ED, (K, 3) world mm.

    The localised pool's centroid, where the axis crossing is taken only on a slice
    without an ED pool. Rays from the pool's own centre see a round pool at an even
    radius, which the field's few control values follow, and a slice moved in plane
    between breath-holds keeps its rays about its own pool (Sunnybrook with its slices
    moved by up to 4 mm: ESV +14 % from the axis crossings, +2 % from the pools).
    """
    own = np.asarray(loc.centres)[int(loc.ed_phase), slices]
    return np.asarray(np.where(np.isfinite(own), own, crossings))


def _mask_radii(polar: PolarSlices, masks: np.ndarray, volume: Volume) -> FloatArray:
    """Radius along each ray where the localisation mask ends, (K, M) mm."""
    out = np.empty(polar.values.shape[:2])
    for j, k in enumerate(polar.slices):
        p = (polar.centres[j][None, None, :] + polar.radii_mm[None, :, None]
             * polar.directions[:, None, :])                               # (M, S, 3)
        idx = volume.world_to_index(p)
        inside = ndimage.map_coordinates(masks[k].astype(np.float32), [idx[..., 1].ravel(),
                                         idx[..., 2].ravel()], order=1, mode="constant"
                                         ).reshape(p.shape[:2]) > 0.5
        first_out = np.argmax(~inside, axis=1)
        out[j] = polar.radii_mm[np.maximum(first_out - 1, 1)]
    return out


def _areas_mm2(radius: FloatArray) -> FloatArray:
    """Polygon area of each slice's contour (rays at equal angles), (K,) mm^2."""
    d_theta = 2 * np.pi / radius.shape[1]
    return np.asarray(0.5 * np.sin(d_theta) * np.sum(radius * np.roll(radius, -1, axis=1),
                                                     axis=1))


def _basal_excess(radius: FloatArray) -> float:
    """Area of the basal section over the largest section below it."""
    a = _areas_mm2(radius)
    return float(a[-1] / max(float(np.max(a[:-1])), 1e-9)) if len(a) >= 2 else 1.0


def _beating(slices: np.ndarray, radii: FloatArray) -> np.ndarray:
    """The LV slices (apex first) without the basal slices that do not beat with it.

    A section through the valve plane or the atrium does not contract with the ventricle:
    its area (the localised radius squared) keeps its size, or grows as the atrium fills
    in systole. The basal slice is left out, and the next one looked at, while it does not
    beat (:func:`~heartspline.imaging.beat.beats_with`: its area over the cycle correlates
    by less than :data:`MIN_BEAT_CORRELATION`) with the ventricle's curve; at least
    :data:`MIN_SLICES` remain. Its amount of shortening is no criterion: on a coarse stack
    the basal LV section shortens less than the apical ones, which nearly vanish at
    end-systole.

    The ventricle's curve is the summed area of the slices below
    (:func:`~heartspline.imaging.beat.summed_area`), which the large mid sections carry:
    small apical sections traced out of phase cannot make the real basal slices look as
    if they beat on their own (with the median of the normalised curves as the reference,
    two such sections left five of Sunnybrook's nine LV slices out once its grey levels
    were raised to the power 0.6). Two atrial slices as large as the ventricle's sections
    would carry it instead and both be kept; the localisation's chain has held one at most
    on the real cines.
    """
    keep = np.asarray(slices)
    while len(keep) > MIN_SLICES:
        area = radii[:, keep] ** 2
        if beats_with(area[:, -1], summed_area(area[:, :-1])) is not False:
            break
        keep = keep[:-1]
    return keep


def max_phase_change(n_phases: int) -> float:
    """Largest plausible cavity change between neighbouring frames of an n-frame cine.

    An ejection fraction of up to 80 % over a systole of a third of the cycle, at a peak
    rate 1.5 times its mean: :math:`1 - 0.2^{1.5 / (n / 3)}`, which is
    :data:`MAX_PHASE_CHANGE` (25 %) at 25 frames, 30 % at 20, 43 % at 13; never below
    :data:`MAX_PHASE_CHANGE`. A change is measured against the larger of the two frames'
    cavities, so rapid filling is held to the same bound as ejection.

    Parameters
    ----------
    n_phases : int
        Frames per cardiac cycle.

    Returns
    -------
    float
        The largest relative change, in (0, 1).
    """
    per_frame = 1.0 - (1.0 - _EF_MAX) ** (_PEAK_RATE / (_SYSTOLE_SHARE * max(n_phases, 1)))
    return float(max(MAX_PHASE_CHANGE, per_frame))


def _matching(values: FloatArray, have: np.ndarray, want: np.ndarray) -> FloatArray:
    """Rows of ``values`` (on slices ``have``) for slices ``want``; the nearest where absent."""
    pos = [int(np.argmin(np.abs(have - k))) for k in want]
    return np.asarray(values[pos])


def _size_change(radii: FloatArray, t_from: int, t_to: int, slices: np.ndarray
                 ) -> FloatArray:
    """Ratio of the localised blood-pool radii of two phases on each slice, (K,).

    The neighbour phase's surface gives the shape, the localisation of this phase its
    size; 1 where either phase has no localisation on the slice, and at most 20 % either way.
    """
    ratio = np.asarray(radii)[t_to, slices] / np.asarray(radii)[t_from, slices]
    return np.clip(np.where(np.isfinite(ratio), ratio, 1.0), 1 / 1.2, 1.2)


def _common_change(a: PhaseResult, b: PhaseResult) -> float:
    """Change of the summed section area between phases ``a`` and ``b``, common slices.

    Relative to the larger of the two (as :func:`max_phase_change` bounds it: ejection and
    filling alike).
    """
    both = np.intersect1d(a.slices, b.slices)
    if len(both) == 0:
        return float("inf")
    area_a = _areas_mm2(a.endo.radius)[np.isin(a.slices, both)].sum()
    area_b = _areas_mm2(b.endo.radius)[np.isin(b.slices, both)].sum()
    return float(abs(area_b - area_a) / max(area_a, area_b, 1e-9))


def _off_base(radius: FloatArray, fill: float) -> FloatArray:
    """``radius`` (K, M, apex first) with its basal slice and its NaN set to ``fill``.

    The motion is in-plane, and the valve plane moves through the basal slice, which is
    not carried.
    """
    out = np.where(np.isfinite(radius), radius, fill)
    out[-1] = fill
    return out


def _widened_to(carried: dict[int, FloatArray], endo: Evolution, polar: PolarSlices,
                heights_mm: FloatArray, o: ActiveOptions, bound_mm: FloatArray
                ) -> tuple[Evolution, int]:
    """The endocardium widened to the carried ED endocardium where that lies outside it.

    On every slice but the basal one (:func:`_off_base`) and within ``bound_mm``
    (:func:`~heartspline.segment.active.widened`: to within the field's smoothing; on the
    cine phantom a ray or two in 864 fall short by up to 0.5 mm). Returns the new evolution
    and the number of rays the carried endocardium lay outside.
    """
    hi = np.minimum(bound_mm, polar.max_radius_mm)
    wide = np.minimum(_off_base(radii_on_rays(polar, carried), 0.0), hi)
    n = int(np.count_nonzero(wide > endo.radius))
    if n == 0:
        return endo, 0
    return widened(endo, endo_field(heights_mm, len(polar.angles), o), wide, hi, o), n


def _change_problems(last: PhaseResult, r: PhaseResult, direction: int, n_t: int
                     ) -> list[str]:
    """Why phase ``r``'s cavity is too far from that of ``last``, the last phase that passed.

    ``r`` lies ``k`` frames from ``last`` in ``direction`` (more than one past a failed
    phase), over which the cavity can change by :math:`1 - (1 - c)^k`, ``c`` the change of
    one frame (:func:`max_phase_change`).
    """
    change = _common_change(last, r)
    frames = ((r.phase - last.phase) * direction) % n_t
    allowed = 1.0 - (1.0 - max_phase_change(n_t)) ** frames
    if change <= allowed:
        return []
    return [f"the cavity changed by {100 * change:.0f} % from phase {last.phase} on the "
            f"slices both hold (at most {100 * allowed:.0f} % expected over {frames} "
            f"frame(s) at {n_t} frames per cycle)"]


def _disc_volume_ml(polar: PolarSlices, radius: FloatArray, step_mm: float) -> float:
    """Sum of the contours' polygon areas times the slice step, ml."""
    return float(np.sum(_areas_mm2(radius)) * step_mm / 1e3)


def dark_band_share(polar: PolarSlices, endo: Evolution) -> FloatArray:
    """Share of each slice's rays that cross a dark band inside the endocardium, (K,).

    Over the outer half of each ray inside the contour (from half its radius to it), the
    deepest dip of the grey profile below the lower of the brightest values on either
    side of it, as a share of the slice's blood-to-wall contrast (``endo.meta``'s levels);
    a ray crosses a dark band where that exceeds :data:`DARK_BAND_DEPTH`. Papillary
    muscles make a few such rays; a thin wall the contour passed makes many.
    """
    s = polar.radii_mm[None, None, :]
    r = endo.radius[..., None]
    v = np.where((s > 0.5 * r) & (s <= r) & polar.inside, polar.values, np.nan)
    left = np.fmax.accumulate(v, axis=2)
    right = np.fmax.accumulate(v[..., ::-1], axis=2)[..., ::-1]
    pit = np.nan_to_num(np.minimum(left, right) - v, nan=0.0).max(axis=2)
    contrast = (np.asarray(endo.meta["blood_mean"], dtype=float)
                - np.asarray(endo.meta["wall_level"], dtype=float))
    return np.asarray(np.mean(pit > DARK_BAND_DEPTH * np.abs(contrast)[:, None], axis=1))


def _problems(ev: Evolution, polar: PolarSlices, what: str) -> list[str]:
    out = []
    if not ev.converged:
        out.append(f"the {what} did not converge in {ev.iterations} iterations (last step "
                   f"{ev.history[-1]:.2f} mm)")
    leave = polar.leaves_image(ev.radius + 1.0)
    if np.any(leave):
        out.append(f"the {what} leaves the field of view on {int(leave.sum())} of "
                   f"{leave.size} rays")
    return out


def segment_cine(cine: Volume, seed: ArrayLike | None = None,
                 options: ActiveOptions | None = None, *, n_angles: int = 96
                 ) -> ActiveSegmentation:
    """Segment the LV endocardium and epicardium of every phase, ED first.

    Parameters
    ----------
    cine : Volume
        Short-axis cine MRI, (t, z, y, x), t > 1.
    seed : array_like, shape (3,), optional
        A world point inside the LV blood pool, as a hint for the localisation.
    options : ActiveOptions, optional
    n_angles : int
        Rays per slice.

    Returns
    -------
    ActiveSegmentation

    Raises
    ------
    FitError
        The ED evolution failed, or more than ``MAX_FAILED_SHARE`` of the phases did.
    """
    from heartspline.imaging.localize import locate_lv

    o = options or ActiveOptions()
    t0 = time.perf_counter()
    loc = locate_lv(cine, seed)
    t_loc = time.perf_counter() - t0
    slices = _beating(np.asarray(loc.slices)[::-1], np.asarray(loc.radii))  # apex first
    if len(slices) < MIN_SLICES:
        n_z = cine.data.shape[1]
        held = (f"the series holds {n_z} slice(s): give the short-axis stack"
                if n_z < MIN_SLICES else "check that the series is the short-axis stack")
        raise InputError(f"the LV was found on {len(slices)} short-axis slice(s) only "
                         f"(slices {slices.tolist()}); expected a stack of at least "
                         f"{MIN_SLICES} covering the ventricle from base to apex; {held}")
    crossings = _axis_centres(cine, slices, np.asarray(loc.axis_point),
                              np.asarray(loc.axis_direction))
    heights = (crossings - crossings[0]) @ np.asarray(loc.axis_direction)
    centres = _ray_centres(loc, slices, crossings)
    # The contours lie in the slice planes, so their discs are as thick as the planes are
    # apart along their normal; the axis' steps are longer by 1 / cos of its tilt (and a
    # sheared grid's slice steps by 1 / cos of its shear).
    step = (abs(float(np.median(np.diff((crossings - crossings[0]) @ cine.plane_normal))))
            if len(slices) > 1 else abs(float(cine.affine[:3, 2] @ cine.plane_normal)))
    n_t = cine.n_phases
    ed = int(loc.ed_phase)

    def run(t: int, init: PhaseResult | None, frame_step: int = 1
            ) -> tuple[PhaseResult, PolarSlices]:
        s = time.perf_counter()
        polar = sample_polar(_smoothed(cine.phase(t)), centres, slices, n_angles=n_angles,
                             max_radius_mm=o.max_radius_mm)
        # ED decides the slices; later phases keep them (a slice that comes and goes
        # would make steps in the volume curve), bounded by the ED surface
        keep = (np.arange(len(slices)) if init is None
                else np.flatnonzero(np.isin(slices, results[ed].slices)))
        pol = polar.subset(keep)
        located = _mask_radii(pol, loc.masks[t], cine)
        # the localisation bounds the ED surface: a gap in a thin wall or the apex cannot
        # lead the surface far into a neighbour
        start, bound = located, LOCATED_SCALE * located + LOCATED_MARGIN_MM
        if init is not None:           # the neighbour phase's surface where it has the slice
            near = _matching(init.endo.radius, init.slices, pol.slices) * _size_change(
                loc.radii, init.phase, t, pol.slices)[:, None]
            start = np.where(np.isin(pol.slices, init.slices)[:, None], near, start)
            ed_r = results[ed]
            bound = np.where(np.isin(pol.slices, ed_r.slices)[:, None],
                             _matching(ed_r.endo.radius, ed_r.slices, pol.slices)
                             + ED_MARGIN_MM, np.inf)
        edge = np.full(len(keep), o.edge_level)
        edge[-1] = o.basal_edge_level          # the basal slice (apex first; >= 3 kept)
        endo = evolve_endo(pol, heights[keep], start, o, bound_mm=bound, edge_levels=edge)
        capped = False
        if init is None and len(keep) > 1 and _basal_excess(endo.radius) > MAX_BASAL_GROWTH:
            # the basal section opened into the outflow tract or the atrium: close it as an
            # expert does, no wider than the section below it
            bound[-1] = np.minimum(bound[-1], MAX_BASAL_WIDENING * endo.radius[-2])
            endo = evolve_endo(pol, heights[keep], np.minimum(start, bound), o, bound_mm=bound,
                               edge_levels=edge)
            capped = True
        widened, epi_bound = 0, None
        if init is not None and o.track_motion:
            # from the frame before, whether its phase passed or not; n endocardial
            # points, then n epicardial ones per slice
            before, n = (t - frame_step) % n_t, len(pol.angles)
            walls[t] = carry_contours(cine, before, t, walls[before])
            endo, widened = _widened_to({k: w[:n] for k, w in walls[t].items()}, endo, pol,
                                        heights[keep], o, bound)
            epi_bound = _off_base(radii_on_rays(pol, {k: w[n:] for k, w in walls[t].items()})
                                  + ED_MARGIN_MM, np.inf)
        thick = (None if init is None else
                 _matching(init.epi.radius - init.endo.radius, init.slices, pol.slices))
        epi = evolve_epi(pol, heights[keep], endo.radius, o, init_thickness_mm=thick,
                         max_radius_mm=epi_bound)
        probs = _problems(endo, pol, "endocardium") + _problems(epi, pol, "epicardium")
        return PhaseResult(t, endo, epi, _disc_volume_ml(pol, endo.radius, step), probs,
                           time.perf_counter() - s, pol.slices, capped, widened), pol

    results: dict[int, PhaseResult] = {}
    polars: dict[int, PolarSlices] = {}
    # the ED endocardium and epicardium, carried by the wall's motion to each phase in
    # turn (ActiveOptions.track_motion), the basal slice left out (_off_base):
    # {phase: {slice: (2 M, 3) world mm}}
    walls: dict[int, dict[int, FloatArray]] = {}
    results[ed], polars[ed] = run(ed, None)
    ed_walls = np.concatenate([polars[ed].points(results[ed].endo.radius),
                               polars[ed].points(results[ed].epi.radius)], axis=1)
    walls[ed] = {int(k): w for k, w in zip(polars[ed].slices[:-1], ed_walls[:-1],
                                           strict=True)}
    dark = float(np.mean(dark_band_share(polars[ed], results[ed].endo)[:-1]))
    if dark > MAX_DARK_BAND_SHARE:
        warnings.warn(f"the end-diastolic endocardium passes a dark band on {dark:.0%} of its "
                      f"rays (at most {MAX_DARK_BAND_SHARE:.0%} expected): a myocardial wall "
                      "thinner than the edge level can find (about 4.5 mm at 1.5 mm pixels), "
                      "with fat or the right ventricle bright behind it, so the cavity may "
                      "reach beyond the wall (on a phantom with a 3.4 mm wall, EDV +35 % and "
                      "the EF 4.5 points low); check the overlays, or give contours or a "
                      "label map", stacklevel=2)
    if not results[ed].ok:
        raise FitError("the active surface failed at end-diastole (phase "
                       f"{ed}): {'; '.join(results[ed].problems)}; expected a short-axis "
                       "cine with the LV inside the field of view")
    half = n_t // 2
    for direction, count in ((1, half), (-1, n_t - 1 - half)):
        prev = results[ed]
        for i in range(1, count + 1):
            t = (ed + direction * i) % n_t
            r, polars[t] = run(t, prev, direction)
            r.problems.extend(_change_problems(prev, r, direction, n_t))
            results[t] = r
            if r.ok:
                prev = r
    failed = [t for t, r in results.items() if not r.ok]
    if len(failed) > MAX_FAILED_SHARE * len(results):
        raise FitError(f"the active surface failed on {len(failed)} of {len(results)} phases "
                       f"({', '.join(f'{t}: {results[t].problems[0]}' for t in failed[:3])}"
                       f"{'...' if len(failed) > 3 else ''}); expected a short-axis cine "
                       "of the LV; give expert contours or a label map instead")
    contours: dict[tuple[int, str], list[tuple[int, FloatArray]]] = {}
    for t, r in results.items():
        if not r.ok:
            continue
        polar = polars[t]
        for kind, ev in (("endo", r.endo), ("epi", r.epi)):
            pts = polar.points(ev.radius)
            contours[(t, kind)] = sorted((int(k), pts[j]) for j, k in enumerate(polar.slices))
    report = {
        "method": "active surface (BEAS)", "localisation": {
            "slices_base_to_apex": [int(k) for k in loc.slices], "ed_phase": ed,
            "quality": float(loc.quality), "seconds": t_loc},
        "options": {k: v for k, v in vars(o).items()},
        "ed_rays_past_a_dark_band": dark,
        "phases": {int(t): {"volume_discs_ml": r.volume_ml, "ok": r.ok,
                            "problems": r.problems, "seconds": r.seconds,
                            "slices": [int(k) for k in r.slices],
                            "capped_basal_section": r.capped_basal,
                            "rays_widened_by_motion": r.widened_rays,
                            "endo_iterations": r.endo.iterations,
                            "endo_converged": r.endo.converged,
                            "epi_iterations": r.epi.iterations,
                            "epi_converged": r.epi.converged}
                   for t, r in sorted(results.items())},
        "failed_phases": sorted(failed)}
    meta = {**cine.meta, "segmentation": "active"}
    vol = Volume(cine.data, cine.affine, None, cine.trigger_times_ms, meta)
    return ActiveSegmentation(vol, contours, {}, report)
