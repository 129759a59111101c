r"""B-spline explicit active surfaces for the LV endocardium and epicardium.

The surface is :class:`~heartspline.segment.field.SplineField` :math:`r(\theta, z)` about
the long axis, sampled on the image slices (:class:`~heartspline.segment.polar.PolarSlices`).
Each iteration computes one image force per ray and moves the control values by its
B-spline projection (BEAS: Barbosa et al., IEEE TIP 2012; Queirós et al., Med. Image
Anal. 2014, on cine MRI).

**Endocardium.** A localised region energy (Chan-Vese / Yezzi, as in BEAS): along each
ray the mean inside, :math:`u`, over the band :math:`[r - b, r]` and outside, :math:`v`,
over :math:`[r, r + b]`; the force

.. math::

    g = \frac{(I - v)^2 - (I - u)^2}{(u - v)^2 + \epsilon^2}
      = \frac{2 I - u - v}{u - v} \quad (\epsilon = 0)

is positive (the surface grows) where the grey value :math:`I` at the surface looks like
the inside. It is blended with the same force against the slice's global blood and
myocardium levels (``global_weight``), which keeps a ray from following a dark papillary
muscle or the bright fat beyond a thin wall: the edge lies at ``edge_level`` between them.
A first evolution takes them from the two Otsu classes near the surface; its dark class
holds the lung beside a thin wall as well, which lowers the level below the myocardium's
own grey, so that the wall looks like the inside. The evolution therefore runs once more
with the myocardium's level measured where the first one stopped: the median grey 1 to
``1 + min_thickness_mm`` mm outside it (:func:`_myocardium_ring`, as the epicardium's
wall estimate), where that lies below half-way from the dark class's mean to the blood.
The blood pool is bright in both cine SSFP MRI and contrast CT
(``polarity=+1``).

**Epicardium.** The wall thickness :math:`t(\theta, z) \ge t_{min}` is a second field,
:math:`r_{epi} = r_{endo} + t`: a ray grows while its grey value at the surface looks like
the myocardium (within ``myo_tolerance`` standard deviations of the wall's own mean,
estimated just outside the endocardium) and shrinks where it does not — fat, blood of
the right ventricle and lung all differ from the myocardium, brighter or darker. A weak
pull towards the median thickness (``thickness_prior``) holds the surface where the
image shows no boundary (the wall against the liver).

The step shrinks geometrically (``step_decay``: the surface travels at most
``step_mm / (1 - step_decay)``), a bound on the radius (the localisation, the ED surface)
is kept by re-projecting the net, and the iteration stops when the largest radius change
of a step is below ``tol_mm``; an evolution that reaches ``max_iter`` is reported as not
converged, and its iterations and step history are recorded in :class:`Evolution`.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.geometry.rays import ray_polygon_distance
from heartspline.segment.field import SplineField
from heartspline.segment.polar import PolarSlices

__all__ = ["ActiveOptions", "Evolution", "convex_radius", "endo_field", "evolve_endo",
           "evolve_epi", "ring_levels", "widened"]


@dataclass(frozen=True)
class ActiveOptions:
    """Parameters of the active surfaces (mm unless stated).

    Attributes
    ----------
    band_mm : float
        Half-width of the local regions along each ray (endocardium).
    epi_band_mm : float
        The same for the epicardium.
    global_weight : float
        Share of the slice-global term in the endocardial force, 0..1.
    step_mm : float
        Largest radius change of the first iteration.
    step_decay : float
        Factor on the step after each iteration (the surface travels at most
        ``step_mm / (1 - step_decay)``, 25 mm by default).
    tol_mm : float
        Stop when no radius moves more than this in one iteration.
    max_iter : int
        Iteration limit.
    n_theta : int
        Control values around the axis (endocardium); the thickness uses half.
    z_spacing_mm : float
        Spacing of control rows along the axis.
    smoothing : float
        Second-difference penalty of the field (relative).
    min_radius_mm : float
        Smallest endocardial radius.
    min_thickness_mm, max_thickness_mm : float
        Wall thickness range.
    myo_tolerance : float
        Grey values within this many myocardial standard deviations count as myocardium.
    thickness_prior : float
        Strength of the pull towards the median thickness, 0..1.
    edge_level : float
        Where the endocardial edge lies between the slice's wall (0) and blood (1) grey
        levels: near the wall, so that trabeculae and papillary muscles fall inside (the
        smooth-endocardium convention of ``docs/conventions.md``).
    basal_edge_level : float
        The same on the basal slice of a cine (:func:`heartspline.segment.cycle.segment_cine`):
        half-way. The base is smooth-walled and cut obliquely by the valve plane, so its
        middle grey is partial volume of the outflow tract and the atrium, which an expert
        leaves out, not trabeculae (Sunnybrook SC-HF-I-1's basal section at 0.15: 1.37 x
        the expert's at ED, 1.76 x at ES; at 0.5: 1.04 and 1.22).
    max_radius_mm : float
        Longest ray, mm.
    init_thickness_mm : float
        Starting wall thickness of the epicardium, mm.
    convex : bool
        Close each endocardial section to its convex hull (papillary dents bridged).
    track_motion : bool
        In a cine, carry the ED surfaces to each later phase with the wall's motion
        (:mod:`heartspline.segment.motion`) and keep that phase's endocardium at least as
        wide as the carried one, its epicardium within the carried one plus a margin, on
        every slice but the basal one: at end-systole the compacted trabeculae have the
        wall's grey value, and only their motion shows them inside the cavity.
    """

    band_mm: float = 6.0
    epi_band_mm: float = 4.0
    global_weight: float = 0.85
    step_mm: float = 0.5
    tol_mm: float = 0.05
    step_decay: float = 0.98
    max_iter: int = 400
    n_theta: int = 12
    z_spacing_mm: float = 15.0
    smoothing: float = 0.05
    min_radius_mm: float = 1.0
    min_thickness_mm: float = 2.0
    max_thickness_mm: float = 20.0
    myo_tolerance: float = 2.0
    thickness_prior: float = 0.2
    edge_level: float = 0.15
    basal_edge_level: float = 0.5
    max_radius_mm: float = 80.0
    init_thickness_mm: float = 6.0
    convex: bool = True
    track_motion: bool = True


@dataclass(frozen=True)
class Evolution:
    """Result of one active-surface evolution.

    Attributes
    ----------
    radius : ndarray, shape (K, M)
        Converged radius on each ray, mm.
    control : ndarray
        Control values of the field (radius, or thickness for the epicardium).
    iterations : int
        Iterations run (the endocardium's two evolutions together, each limited to
        ``max_iter``: :func:`evolve_endo`).
    converged : bool
        Whether the step fell below the tolerance before ``max_iter`` (in the last
        evolution).
    history : list of float
        Largest radius change of each iteration, mm.
    meta : dict
        Intensity model and other diagnostics (JSON-ready).
    """

    radius: FloatArray
    control: FloatArray
    iterations: int
    converged: bool
    history: list[float] = field(default_factory=list)
    meta: dict[str, object] = field(default_factory=dict)


def _normalised(diff: FloatArray, contrast: FloatArray, eps: FloatArray) -> FloatArray:
    return np.asarray(np.clip(diff * contrast / (contrast ** 2 + eps ** 2), -1.0, 1.0))


def _slice_means(polar: PolarSlices, radius: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Blood and wall means per slice, (K,) each: the two Otsu classes near the surface.

    The samples within ``1.3 r + 10`` mm of the axis (the blood pool, its wall and a
    little beyond) are split by Otsu's threshold; the brighter class is the blood.
    """
    from skimage.filters import threshold_otsu

    s = polar.radii_mm[None, :]
    blood, wall = np.empty(len(radius)), np.empty(len(radius))
    for k in range(len(radius)):
        reach = 1.3 * float(np.mean(radius[k])) + 10.0
        v = polar.values[k][(s < reach) & polar.inside[k]]
        t = float(threshold_otsu(v))
        blood[k], wall[k] = float(np.mean(v[v > t])), float(np.mean(v[v <= t]))
    return blood, wall


def ring_levels(polar: PolarSlices, radius: FloatArray, width_mm: float = 3.0
                ) -> tuple[FloatArray, FloatArray]:
    """Inside and outside grey levels of each slice from rings about a known surface.

    The medians of the samples 1 to ``1 + width_mm`` mm inside and outside ``radius``:
    for a surface already near its edge (the paper's extraction), the two tissues it
    separates, whatever lies further in or out.

    Returns
    -------
    inside, outside : ndarray, shape (K,)
    """
    s = polar.radii_mm[None, None, :]
    r = radius[..., None]
    v = np.where(polar.inside, polar.values, np.nan)
    inner = np.where((s > r - 1.0 - width_mm) & (s < r - 1.0), v, np.nan).reshape(len(v), -1)
    outer = np.where((s > r + 1.0) & (s < r + 1.0 + width_mm), v, np.nan).reshape(len(v), -1)
    return np.nanmedian(inner, axis=1), np.nanmedian(outer, axis=1)


def convex_radius(angles: FloatArray, radius: FloatArray) -> FloatArray:
    """Radius of each slice's convex hull along the same rays, shape (K, M).

    The hull bridges the dents of papillary muscles and trabeculae, as an expert's
    smooth endocardium does.
    """
    from scipy.spatial import ConvexHull

    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)          # (M, 2)
    out = np.array(radius, dtype=float)
    for k, r in enumerate(radius):
        p = r[:, None] * d
        out[k] = ray_polygon_distance(d, p[ConvexHull(p).vertices])
    return np.where(np.isfinite(out), np.maximum(out, radius), radius)


def _run(field_: SplineField, control: FloatArray, force: Callable[[FloatArray], FloatArray],
         opts: ActiveOptions, lo: FloatArray | float, hi: FloatArray | float
         ) -> tuple[FloatArray, FloatArray, int, bool, list[float]]:
    """Move the control values by the projected force until the step is below tol."""
    r = np.clip(field_.values(control), lo, hi)
    history: list[float] = []
    step = opts.step_mm
    for it in range(1, opts.max_iter + 1):
        control = control + step * field_.project(force(r))
        free = field_.values(control)
        new = np.clip(free, lo, hi)
        if np.any(new != free):      # a bound holds some rays: the net follows them
            control = field_.project(new)
        move = float(np.max(np.abs(new - r)))
        history.append(move)
        r = new
        step *= opts.step_decay      # a decreasing step: the evolution settles
        if move < opts.tol_mm:
            return r, control, it, True, history
    return r, control, opts.max_iter, False, history


def evolve_endo(polar: PolarSlices, heights_mm: FloatArray, init_radius: FloatArray,
                options: ActiveOptions | None = None, *, polarity: float = 1.0,
                bound_mm: FloatArray | None = None,
                levels: tuple[FloatArray, FloatArray] | None = None,
                edge_levels: ArrayLike | None = None) -> Evolution:
    """Evolve the endocardium from ``init_radius`` (K, M) mm on ``polar``'s rays.

    Parameters
    ----------
    polar : PolarSlices
        The image on rays about the axis.
    heights_mm : ndarray, shape (K,)
        Height of each slice along the axis, increasing, mm.
    init_radius : ndarray, shape (K, M)
        Starting radius, mm (inside the blood pool, or near its edge).
    options : ActiveOptions, optional
    polarity : float
        ``+1`` when the blood pool is brighter than the myocardium.
    bound_mm : ndarray, shape (K, M), optional
        Largest radius of each ray (the end-diastolic surface, for a later phase).
    levels : (ndarray, ndarray), optional
        The inside and outside grey levels of each slice, (K,) each, for one evolution.
        Default: two evolutions, the first with the two Otsu classes about
        ``init_radius`` (:func:`_slice_means`), the second from where it stopped with the
        myocardium's grey next to it as the outside level (:func:`_myocardium_ring`, on the
        slices where it lies below half-way to the blood, :func:`_a_wall`; the module
        docstring says why). See also :func:`ring_levels`.
    edge_levels : array_like, shape (K,), optional
        Where on each slice the edge lies between those levels (0 the outside, 1 the
        inside); default ``options.edge_level`` on every slice.

    Returns
    -------
    Evolution
        ``meta``: ``blood_mean`` and ``wall_mean`` (the first levels), ``wall_level`` (the
        outside level of the last evolution).
    """
    o = options or ActiveOptions()
    fld = endo_field(heights_mm, len(polar.angles), o)
    blood, wall = _slice_means(polar, init_radius) if levels is None else levels
    level = (np.full(len(blood), o.edge_level) if edge_levels is None
             else np.asarray(edge_levels, dtype=float))
    if level.shape != blood.shape:
        raise InputError(f"edge_levels must hold one level per slice ({len(blood)}); got "
                         f"shape {level.shape}")
    b = o.band_mm

    def force_between(blood: FloatArray, wall: FloatArray) -> Callable[[FloatArray], FloatArray]:
        g_contrast = polarity * (blood - wall)
        g_mid = wall + level * (blood - wall)
        eps = 0.25 * np.abs(g_contrast)[:, None]

        def force(r: FloatArray) -> FloatArray:
            i0 = polar.value_at(r)
            u = polar.band_mean(r - b, r)
            v = polar.band_mean(r, r + b)
            local = _normalised(polarity * (2 * i0 - u - v) / 2, polarity * (u - v) / 2, eps)
            glob = np.clip(polarity * (i0 - g_mid[:, None]) / (0.5 * g_contrast[:, None]),
                           -1, 1)
            g = (1 - o.global_weight) * local + o.global_weight * glob
            return np.where(polar.leaves_image(r), -1.0, g)
        return force

    hi = polar.max_radius_mm if bound_mm is None else np.minimum(bound_mm, polar.max_radius_mm)
    r, c, n, ok, hist = _run(fld, fld.project(np.minimum(init_radius, hi)),
                             force_between(blood, wall), o, o.min_radius_mm, hi)
    first_wall = wall
    if levels is None:          # again, against the myocardium next to where it stopped
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)     # a slice without a ring
            near = np.nanmedian(_myocardium_ring(polar, r, o), axis=1)
        wall = np.where(_a_wall(near, blood, wall, polarity), near, wall)
        r, c, n_again, ok, more = _run(fld, c, force_between(blood, wall), o,
                                       o.min_radius_mm, hi)
        n, hist = n + n_again, hist + more
    ev = Evolution(r, c, n, ok, hist, {"blood_mean": blood.tolist(),
                                       "wall_mean": first_wall.tolist(),
                                       "wall_level": wall.tolist()})
    return widened(ev, fld, convex_radius(polar.angles, r), hi, o) if o.convex else ev


def _a_wall(near: FloatArray, blood: FloatArray, dark: FloatArray, polarity: float
            ) -> np.ndarray:
    """Which slices' ring level ``near`` can stand for their myocardium, (K,) bool.

    Where it exists and lies below half-way from the dark class's mean ``dark`` to the
    blood: a first surface that stopped in the blood pool or passed into bright fat has
    no wall next to it. It may lie below ``dark``: the dark class also holds partial
    volume and trabeculae brighter than the compact wall (on Sunnybrook's cine a floor
    at ``dark`` moved the ED endocardium from 1.66 to 1.73 mm from the experts' and the
    ES one from 1.99 to 2.02 mm).
    """
    contrast = polarity * (blood - dark)
    return np.asarray(np.isfinite(near) & (polarity * (blood - near) > 0.5 * contrast))


def _myocardium_ring(polar: PolarSlices, radius: FloatArray, o: ActiveOptions) -> FloatArray:
    """Samples 1 to ``1 + min_thickness_mm`` mm outside ``radius``, (K, M * S), NaN elsewhere.

    Just outside an endocardium lies the myocardium, whatever lies beyond a thin wall.
    """
    s = polar.radii_mm[None, None, :]
    ring = (s > radius[..., None] + 1.0) & (s < radius[..., None]
                                            + o.min_thickness_mm + 1.0) & polar.inside
    return np.where(ring, polar.values, np.nan).reshape(len(polar.values), -1)


def endo_field(heights_mm: FloatArray, n_rays: int, options: ActiveOptions) -> SplineField:
    """The endocardium's radius field on slices at ``heights_mm`` with ``n_rays`` rays."""
    return SplineField.on_grid(heights_mm, n_rays, n_theta=options.n_theta,
                               z_spacing_mm=options.z_spacing_mm, smoothing=options.smoothing)


def widened(ev: Evolution, fld: SplineField, lower_mm: FloatArray, hi_mm: FloatArray | float,
            options: ActiveOptions) -> Evolution:
    """``ev`` widened to at least ``lower_mm`` (K, M) on each ray, projected on ``fld``.

    The widened radii are projected on the field as the converged ones are, then held
    within ``[options.min_radius_mm, hi_mm]``: as wide as ``lower_mm`` to within the
    field's smoothing. Used for each section's convex hull and, in a cine, for the ED
    endocardium carried by the wall's motion (:mod:`heartspline.segment.cycle`).
    """
    c = fld.project(np.maximum(ev.radius, lower_mm))
    r = np.clip(fld.values(c), options.min_radius_mm, hi_mm)
    return Evolution(r, c, ev.iterations, ev.converged, ev.history, ev.meta)


def evolve_epi(polar: PolarSlices, heights_mm: FloatArray, endo_radius: FloatArray,
               options: ActiveOptions | None = None, *,
               init_thickness_mm: float | FloatArray | None = None,
               max_radius_mm: FloatArray | None = None) -> Evolution:
    """Evolve the epicardium as ``endo_radius + t`` with the thickness field ``t``.

    Parameters
    ----------
    polar : PolarSlices
        The image on the same rays as the endocardium.
    heights_mm : ndarray, shape (K,)
        Slice heights, mm.
    endo_radius : ndarray, shape (K, M)
        Converged endocardium, mm.
    options : ActiveOptions, optional
    init_thickness_mm : float or ndarray, shape (K, M), optional
        Starting wall thickness, mm (default ``ActiveOptions.init_thickness_mm``).
    max_radius_mm : ndarray, shape (K, M), optional
        Largest epicardial radius of each ray (``inf`` where free), mm; the thickness
        stays within ``ActiveOptions``' range whatever it says.

    Returns
    -------
    Evolution
        ``radius`` is the epicardial radius; ``control`` the thickness field's.
    """
    o = options or ActiveOptions()
    fld = SplineField.on_grid(heights_mm, len(polar.angles), n_theta=max(4, o.n_theta // 2),
                              z_spacing_mm=o.z_spacing_mm, smoothing=o.smoothing)
    vals = _myocardium_ring(polar, endo_radius, o)
    myo = np.nanmedian(vals, axis=1)
    spread = 1.4826 * np.nanmedian(np.abs(vals - myo[:, None]), axis=1)
    blood, _ = _slice_means(polar, endo_radius)
    spread = np.maximum(spread, 0.1 * np.abs(blood - myo))
    tol = o.myo_tolerance * spread[:, None]
    b = o.epi_band_mm

    def force(t: FloatArray) -> FloatArray:
        r = endo_radius + t
        i0 = polar.value_at(r)
        u = polar.band_mean(np.maximum(r - b, endo_radius + 0.5), r)
        v = polar.band_mean(r, r + b)
        like_myo = np.clip((tol - np.abs(i0 - myo[:, None])) / tol, -1, 1)
        local = np.clip(((i0 - v) ** 2 - (i0 - u) ** 2) / ((u - v) ** 2 + tol ** 2), -1, 1)
        med = float(np.median(t))
        prior = -np.clip((t - med) / max(med, 1.0), -1, 1)
        g = (1 - o.thickness_prior) * 0.5 * (like_myo + local) + o.thickness_prior * prior
        return np.where(polar.leaves_image(r), -1.0, g)

    t0 = np.broadcast_to(o.init_thickness_mm if init_thickness_mm is None
                         else init_thickness_mm, endo_radius.shape)
    hi_t = (o.max_thickness_mm if max_radius_mm is None else
            np.clip(max_radius_mm - endo_radius, o.min_thickness_mm, o.max_thickness_mm))
    t, c, n, ok, hist = _run(fld, fld.project(np.minimum(t0, hi_t)), force, o,
                             o.min_thickness_mm, hi_t)
    return Evolution(endo_radius + t, c, n, ok, hist,
                     {"myo_mean": myo.tolist(), "myo_spread": spread.tolist()})
