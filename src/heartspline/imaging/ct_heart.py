r"""The heart and its LV blood pool in a contrast-enhanced chest CT, found unaided.

The paper's threshold pipeline (:mod:`heartspline.imaging.extract`) suits an artificial
heart in air; in a real chest CT angiogram the heart lies among lung, fat, vessels,
liver and spine, and a threshold keeps them all. :func:`segment_ct_heart` uses what
sets the heart apart, step by step (HU after a Gaussian of :data:`SMOOTH_MM`):

1. **Contrast blood.** Voxels above :data:`BLOOD_HU`; of its connected components the
   one with the deepest interior (largest distance to its own border): the cardiac
   chambers with the vessels they feed, not a coronary or a rib.
2. **Chambers, not vessels.** Its interior deeper than :data:`CORE_MM` falls into
   cores: the largest is the chambers' (ventricles and atria are wide, vessels are
   not); every core seeds a watershed of the depth (:func:`skimage.segmentation.watershed`),
   so the blood splits where it narrows (valves, vessel origins). The chambers are the
   largest core's basin, no further than :data:`REACH_MM` beyond that core's depth
   (the stumps of the great vessels are cut there).
3. **Myocardium.** Grown from the chambers by at most :data:`WALL_MM` through
   voxels between :data:`WALL_HU` and :data:`BLOOD_HU` (enhanced myocardium; fat and
   lung stop it), never into *thick soft tissue* (voxels of 20-140 HU deeper than
   10 mm in such tissue, grown by 12 mm: the liver below the diaphragm, chest-wall
   muscle), then closed (:data:`CLOSE_MM`) and its holes filled: the heart.
4. **LV blood pool.** The blood splits again with deeper cores (:data:`LV_CORE_MM`);
   the LV is the basin, of at least 10 ml and inside the heart, whose non-blood
   surroundings lie furthest from fat or lung (its lower quartile): the chamber with
   the thick wall; neighbouring basins inside the heart with at least three quarters
   of that wall join it (a narrowing inside the cavity splits it too). Papillary
   muscles and trabeculae stay in the cavity (closed by :data:`CLOSE_MM`, holes
   filled), the smooth-endocardium convention.

5. **Stability.** Steps 1-4 again with the Gaussian :data:`STABILITY_MM` narrower and
   wider: a scan of another resolution or noise blurs the image by about that much, and
   the watershed's cuts (a valve, a vessel origin) can jump with it. ``report["stability"]``
   holds the three heart and LV volumes; the study warns where they disagree (on the
   shared CTA the heart is 689 / 696 / 791 ml and the LV pool 61 / 58 / 23 ml at 1.25 /
   1.5 / 1.75 mm: the chain stands close to such a jump there).

The surface of each mask is then sampled as a graph about its own straight axis
(:func:`heartspline.imaging.star.star_axis`, :func:`~heartspline.imaging.star.star_stack`):
the contour stacks that :func:`heartspline.fitting.fit` takes. HU thresholds are
those of an arterial-phase CTA (blood pool 300-600 HU); a scan without such contrast
is refused, since the heart cannot be told from its neighbours there (use
:func:`heartspline.imaging.extract` for a phantom in air).

Measured on the shared CTA (``docs/accuracy_ct.md``): the steps are general rules, not
fitted to that case, and the numbers there say how far they come.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import ndimage

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.geometry.contours import ContourStack
from heartspline.imaging.star import StarFit, star_axis, star_stack
from heartspline.imaging.volume import Volume

__all__ = ["BLOOD_HU", "CLOSE_MM", "CORE_MM", "LV_CORE_MM", "REACH_MM", "SMOOTH_MM",
           "STABILITY_MM", "WALL_HU", "WALL_MM", "CTHeart", "segment_ct_heart"]

SMOOTH_MM = 1.5
"""Standard deviation of the Gaussian applied before any threshold, mm."""
BLOOD_HU = 200.0
"""Contrast-filled blood is brighter than this (HU); myocardium is not."""
CORE_MM = 10.0
"""Blood deeper than this (mm from its border) is a core: chambers and wide vessels."""
REACH_MM = 4.0
"""The chambers end this far beyond the depth of their core, mm (vessel stumps)."""
WALL_HU = 90.0
"""Enhanced myocardium is brighter than this (HU); fat, lung and pericardium are not."""
WALL_MM = 6.0
"""Largest myocardial thickness grown from the chambers, mm."""
CLOSE_MM = 3.0
"""Radius of the closing that fills the clefts between chambers and wall, mm."""
LV_CORE_MM = 14.0
"""Depth of the cores that split the blood into single chambers, mm."""
STABILITY_MM = 0.25
"""The segmentation is repeated with :data:`SMOOTH_MM` this much narrower and wider, mm."""

_MIN_LV_ML = 10.0
_LIKE_WALL = 0.75  # a neighbouring basin with at least this share of the LV's wall joins it
_THICK_SOFT = (20.0, 140.0, 10.0, 12.0)  # HU range, depth mm, guard grown mm


@dataclass(frozen=True)
class CTHeart:
    """The heart and LV blood pool of one CT, as masks and as contour stacks.

    Attributes
    ----------
    heart : Volume
        Whole-heart mask (uint8, 1 inside) on the CT's grid.
    lv_blood : Volume
        LV blood-pool mask (uint8), papillary muscles included.
    heart_axis : StarFit
        The straight axis of the heart's surface and how well it sees the mask.
    stack : ContourStack
        The heart's outer surface, ``label="outer"``: equal-area radii on rays about
        ``heart_axis.frame`` (:func:`heartspline.imaging.star.star_stack`).
    lv_axis : StarFit
        The LV blood pool's own axis.
    lv_stack : ContourStack
        The LV blood pool's surface, ``label="endo"``.
    report : dict
        JSON-ready: ``heart_ml``, ``lv_ml`` (voxel counts), ``lv_mean_hu``,
        ``lv_inside_heart`` (fraction of the LV inside the heart mask),
        ``heart_axis_excess`` and ``lv_axis_excess`` (star-hull excess of each axis),
        ``lv_basins`` (the chamber basins considered for the LV: ml, wall lower
        quartile mm, fraction inside the heart) and ``parameters``.
    """

    heart: Volume
    lv_blood: Volume
    heart_axis: StarFit
    stack: ContourStack
    lv_axis: StarFit
    lv_stack: ContourStack
    report: dict[str, Any] = field(default_factory=dict)

    @property
    def heart_ml(self) -> float:
        """Whole-heart volume by voxel count, ml."""
        return float(self.report["heart_ml"])

    @property
    def lv_ml(self) -> float:
        """LV blood-pool volume by voxel count, ml."""
        return float(self.report["lv_ml"])


def _ball(radius_mm: float, spacing: tuple[float, float, float]) -> np.ndarray:
    """Ellipsoidal structuring element of a radius in mm on a (dz, dy, dx) grid."""
    half = [max(1, int(np.floor(radius_mm / s))) for s in spacing]
    g = np.mgrid[tuple(slice(-h, h + 1) for h in half)]
    d2 = sum((gi * s) ** 2 for gi, s in zip(g, spacing, strict=True))
    return np.asarray(d2 <= radius_mm**2 + 1e-9)


def _blood(sm: FloatArray, spacing: tuple[float, float, float]
           ) -> tuple[np.ndarray, FloatArray]:
    """The blood component with the deepest interior, and its depth map (mm)."""
    bright = sm > BLOOD_HU
    lab, n = ndimage.label(bright)
    if n == 0:
        raise InputError(f"no voxel is brighter than {BLOOD_HU:.0f} HU after smoothing: "
                         "expected a contrast-enhanced CT (blood pool 300-600 HU); for a "
                         "phantom or a non-contrast scan use heartspline.extract")
    depth = ndimage.distance_transform_edt(bright, sampling=spacing)
    deepest = ndimage.maximum(depth, lab, np.arange(1, n + 1))
    blood = lab == int(np.argmax(deepest)) + 1
    return blood, np.where(blood, depth, 0.0)


def _basins(blood: np.ndarray, depth: FloatArray, core_mm: float
            ) -> tuple[np.ndarray, np.ndarray, int]:
    """Watershed basins of the depth seeded by its cores; core labels; their count."""
    from skimage.segmentation import watershed

    cores, n = ndimage.label(depth > core_mm)
    if n == 0:
        raise InputError(f"no blood lies deeper than {core_mm:.0f} mm inside the contrast: "
                         "expected cardiac chambers wider than "
                         f"{2 * core_mm:.0f} mm; is the heart in the field of view?")
    return np.asarray(watershed(-depth, cores, mask=blood)), cores, n


def _chambers(blood: np.ndarray, depth: FloatArray,
              spacing: tuple[float, float, float]) -> np.ndarray:
    """The basin of the largest core, cut :data:`REACH_MM` beyond its depth."""
    basins, cores, _ = _basins(blood, depth, CORE_MM)
    main = int(np.argmax(np.bincount(cores.ravel())[1:])) + 1
    near = ndimage.distance_transform_edt(cores != main, sampling=spacing)
    return np.asarray((basins == main) & (near <= CORE_MM + REACH_MM))


def _thick_soft(sm: FloatArray, spacing: tuple[float, float, float]) -> np.ndarray:
    """Deep soft tissue (liver, muscle) grown by a guard: where no myocardium grows."""
    lo, hi, deep, guard = _THICK_SOFT
    soft = (sm > lo) & (sm < hi)
    core = ndimage.distance_transform_edt(soft, sampling=spacing) > deep
    return np.asarray(ndimage.distance_transform_edt(~core, sampling=spacing) <= guard)


def _grow_wall(chambers: np.ndarray, sm: FloatArray,
               spacing: tuple[float, float, float]) -> np.ndarray:
    """Chambers grown through enhanced myocardium, closed and filled: the heart."""
    allowed = (sm > WALL_HU) & (sm <= BLOOD_HU) & ~_thick_soft(sm, spacing)
    step = ndimage.generate_binary_structure(3, 1)
    heart = chambers.copy()
    for _ in range(round(WALL_MM / min(spacing))):
        heart |= ndimage.binary_dilation(heart, step) & allowed
    heart |= ndimage.binary_closing(heart, _ball(CLOSE_MM, spacing))
    heart = ndimage.binary_fill_holes(heart)
    lab, _ = ndimage.label(heart)
    return np.asarray(lab == int(np.argmax(np.bincount(lab.ravel())[1:])) + 1)


def _basin_table(basins: np.ndarray, n: int, blood: np.ndarray, heart: np.ndarray,
                 to_fat: FloatArray, voxel_ml: float) -> list[dict[str, Any]]:
    """Volume, wall lower quartile and fraction inside the heart of every basin."""
    rows = []
    for k in range(1, n + 1):
        b = basins == k
        around = ndimage.binary_dilation(b) & ~blood
        rows.append({"basin": k, "ml": round(float(b.sum()) * voxel_ml, 1),
                     "wall_p25_mm": round(float(np.percentile(to_fat[around], 25))
                                          if around.any() else 0.0, 2),
                     "inside_heart": round(float(heart[b].mean()) if b.any() else 0.0, 3)})
    return rows


def _lv(blood: np.ndarray, depth: FloatArray, sm: FloatArray, heart: np.ndarray,
        spacing: tuple[float, float, float]) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """The basin with the thickest surrounding wall and its like neighbours (docstring)."""
    basins, _, n = _basins(blood, depth, LV_CORE_MM)
    to_fat = ndimage.distance_transform_edt(sm >= -30.0, sampling=spacing)
    rows = _basin_table(basins, n, blood, heart, to_fat, float(np.prod(spacing)) / 1000.0)
    inside = [r for r in rows if r["inside_heart"] >= 0.9]
    candidates = [r for r in inside if r["ml"] >= _MIN_LV_ML]
    if not candidates:
        raise InputError(f"no blood chamber of at least {_MIN_LV_ML:.0f} ml lies inside the "
                         "heart found; expected a contrast-filled LV")
    best = max(candidates, key=lambda r: r["wall_p25_mm"])
    lv = basins == best["basin"]
    # a narrowing inside the cavity splits it into several basins: the neighbours
    # walled as thickly belong to it, and theirs in turn
    like = {r["basin"] for r in inside
            if r["wall_p25_mm"] >= _LIKE_WALL * best["wall_p25_mm"]}
    joined = {best["basin"]}
    touching: set[int] = set()
    while True:
        touching = set(np.unique(basins[ndimage.binary_dilation(lv) & ~lv]).tolist())
        new = (touching & like) - joined
        if not new:
            break
        joined |= new
        lv = np.isin(basins, sorted(joined))
    lv |= ndimage.binary_closing(lv, _ball(CLOSE_MM, spacing))
    return np.asarray(ndimage.binary_fill_holes(lv) & heart), [
        {**r, "joined": r["basin"] in joined} for r in rows
        if r["ml"] >= _MIN_LV_ML or r["basin"] in touching | joined]


def _masks(data: np.ndarray, spacing: tuple[float, float, float], smooth_mm: float
           ) -> tuple[np.ndarray, np.ndarray, list[dict[str, Any]]]:
    """Steps 1-4 of the module docstring after a Gaussian of ``smooth_mm``: heart, LV, basins."""
    sm = ndimage.gaussian_filter(data.astype(np.float32), [smooth_mm / s for s in spacing])
    blood, depth = _blood(sm, spacing)
    heart = _grow_wall(_chambers(blood, depth, spacing), sm, spacing)
    lv, basins = _lv(blood, depth, sm, heart, spacing)
    return heart, lv, basins


def segment_ct_heart(volume: Volume, *, n_angles: int = 120, step_mm: float = 1.5
                     ) -> CTHeart:
    """Find the heart and the LV blood pool of a contrast CT (module docstring).

    Parameters
    ----------
    volume : Volume
        One 3-D CT in Hounsfield units, (z, y, x), any spacing and orientation
        (arterial-phase contrast: blood pool 300-600 HU).
    n_angles : int
        Rays per plane for the contour stacks.
    step_mm : float
        Spacing of the planes along each axis, mm.

    Returns
    -------
    CTHeart
        Masks, axes, contour stacks ready for :func:`heartspline.fitting.fit`, report.

    Raises
    ------
    InputError
        Not a 3-D volume, no contrast-filled blood, or no chamber that could be the LV.

    Examples
    --------
    >>> from heartspline.fitting import fit
    >>> from heartspline.io import read
    >>> ct = segment_ct_heart(read("ct.nii.gz"))                  # doctest: +SKIP
    >>> heart = fit(ct.stack, n_ctrl=(32, 24))                    # doctest: +SKIP
    >>> lv_cavity = fit(ct.lv_stack, n_ctrl=(16, 12))             # doctest: +SKIP
    """
    data = np.asarray(volume.data)
    if data.ndim != 3:
        raise InputError(f"segment_ct_heart needs one 3-D CT; got shape {data.shape} "
                         "(pick a phase with volume.phase(t))")
    spacing = volume.spacing
    heart, lv, basins = _masks(data, spacing, SMOOTH_MM)
    voxel_ml = float(np.prod(spacing)) / 1000.0
    stability: dict[str, list[float | None]] = {"smooth_mm": [], "heart_ml": [], "lv_ml": []}
    for smooth in (SMOOTH_MM - STABILITY_MM, SMOOTH_MM, SMOOTH_MM + STABILITY_MM):
        found: tuple[np.ndarray, np.ndarray] | None = (heart, lv)
        if smooth != SMOOTH_MM:
            try:
                found = _masks(data, spacing, smooth)[:2]
            except InputError:    # no chamber found at that blur: the volumes are unknown
                found = None
        stability["smooth_mm"].append(smooth)
        for key, mask in zip(("heart_ml", "lv_ml"), found or (None, None), strict=True):
            stability[key].append(None if mask is None else float(mask.sum()) * voxel_ml)
    heart_vol = Volume(heart.astype(np.uint8), volume.affine, meta={"label_map": True})
    lv_vol = Volume(lv.astype(np.uint8), volume.affine, meta={"label_map": True})
    heart_axis = star_axis(heart_vol)
    lv_axis = star_axis(lv_vol)
    report = {
        "heart_ml": float(heart.sum()) * voxel_ml, "lv_ml": float(lv.sum()) * voxel_ml,
        "lv_mean_hu": float(data[lv].mean()), "lv_inside_heart": float(heart[lv].mean()),
        "heart_axis_excess": heart_axis.excess, "lv_axis_excess": lv_axis.excess,
        "lv_basins": basins, "stability": stability,
        "parameters": {"smooth_mm": SMOOTH_MM, "blood_hu": BLOOD_HU, "core_mm": CORE_MM,
                       "reach_mm": REACH_MM, "wall_hu": WALL_HU, "wall_mm": WALL_MM,
                       "close_mm": CLOSE_MM, "lv_core_mm": LV_CORE_MM},
    }
    return CTHeart(heart_vol, lv_vol, heart_axis,
                   star_stack(heart_vol, heart_axis.frame, n_angles=n_angles,
                              step_mm=step_mm, min_radius_mm=3.0),
                   lv_axis,
                   star_stack(lv_vol, lv_axis.frame, n_angles=n_angles, step_mm=step_mm,
                              label="endo", min_radius_mm=3.0),
                   report)

