"""One image measured by every method the project knows, against a phantom's truth.

The B-spline models (extract once, fit each kind) and the clinical baselines of
:mod:`heartspline.analysis.baselines` (voxel count, discs, area-length, bullet,
marching cubes), all on the segmentation the edges were found in; the rows are those of
:func:`heartspline.analysis.compare.compare_methods`. A study, because it reads the
image, extracts and fits: ``analysis`` only measures.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import ndimage

from heartspline.analysis import baselines as bl
from heartspline.analysis.baselines import disc_summation_volume, discs_from_mask
from heartspline.analysis.compare import rows_against_truth, truth_values
from heartspline.analysis.measure import measure
from heartspline.errors import InputError
from heartspline.fitting import fit
from heartspline.geometry import ContourStack
from heartspline.imaging import Volume, extract
from heartspline.imaging.roi import crop_to_box
from heartspline.imaging.smoothing import smooth
from heartspline.imaging.threshold import segment
from heartspline.study.truth import find_truth

__all__ = ["BSPLINE_SUFFIX", "compare_all"]

#: Suffix of the method names of the fitted models in :func:`compare_all` rows.
BSPLINE_SUFFIX = " B-spline"
_TARGETS = ("outer", "endo", "epi", "myo")
_DISC_STEP_MM = 8.0


def _segmented(volume: Volume, stack: ContourStack, target: str,
               seed: ArrayLike | None) -> tuple[Volume, np.ndarray]:
    """The smoothed ROI and the mask that :func:`heartspline.imaging.extract` segmented.

    Rebuilt from the stack's record (ROI box, Gaussian sigma, threshold) with the same
    functions, so the baselines measure exactly the segmentation the edges were found in.
    """
    (z0, y0, x0), (z1, y1, x1) = stack.meta["roi"]["crop_vox"]
    crop = crop_to_box(volume, (slice(z0, z1), slice(y0, y1), slice(x0, x1)))
    image = smooth(crop, "gaussian", sigma_mm=float(stack.meta["smoothing"]["sigma_mm"]))
    mask = segment(image, target, float(stack.meta["threshold"]), seed=seed)  # type: ignore[arg-type]
    return image, mask


def _thick_discs_ml(mask: np.ndarray, spacing: tuple[float, float, float]) -> float:
    """Disc summation on every k-th native slice (k dz ~ 8 mm), as a thick-slice MRI stack.

    The first disc is centred k // 2 slices above the structure's first slice.
    """
    areas, dz = discs_from_mask(mask, spacing)
    k = max(1, round(_DISC_STEP_MM / dz))
    occupied = np.flatnonzero(areas > 0)
    picked = areas[occupied[0] + k // 2::k]
    return disc_summation_volume(picked, k * dz)


def _baselines(image: Volume, mask: np.ndarray, stack: ContourStack
               ) -> dict[str, dict[str, float]]:
    """Every baseline's volume (ml) and, for meshes, closed area (cm^2) of one mask."""
    sp, aff, frame = image.spacing, image.affine, stack.frame
    length = bl.mask_long_axis_length(mask, aff, frame)
    out: dict[str, dict[str, float]] = {
        "voxel count": {"volume_ml": bl.voxel_count_volume(mask, sp)},
        "discs (native slices)": {
            "volume_ml": bl.disc_summation_volume(*bl.discs_from_mask(mask, sp))},
        f"discs ({_DISC_STEP_MM:g} mm slices)": {"volume_ml": _thick_discs_ml(mask, sp)},
        "area-length": {"volume_ml": bl.area_length_volume(
            bl.long_axis_section_area(mask, aff, frame), length)},
        "bullet": {"volume_ml": bl.bullet_volume(
            bl.max_cross_section_area(mask, aff, frame), length)},
    }
    v, a = bl.marching_cubes_volume(mask, spacing=sp)
    out["marching cubes (binary)"] = {"volume_ml": v, "area_cm2": a}
    level = float(stack.meta["threshold"])
    near = ndimage.binary_dilation(mask, iterations=2)
    data = np.asarray(image.data, dtype=np.float64)
    field = np.where(near, data, min(float(data.min()), level) - 1.0)
    v, a = bl.marching_cubes_volume(field, level, spacing=sp)
    out["marching cubes (smoothed)"] = {"volume_ml": v, "area_cm2": a}
    return out


def _surface_values(volume: Volume, target: str, models: Sequence[str],
                    threshold: float | None, seed: ArrayLike | None,
                    n_angles: int, n_ctrl: tuple[int, int]) -> dict[str, dict[str, float]]:
    """Every method's values of one surface of one image."""
    stack = extract(volume, target, n_angles=n_angles, threshold=threshold,  # type: ignore[arg-type]
                    seed=seed)
    values: dict[str, dict[str, float]] = {}
    for kind in models:  # one fit per model kind
        m = measure(fit(stack, kind, n_ctrl=n_ctrl))
        values[kind + BSPLINE_SUFFIX] = {"volume_ml": m["volume_ml"],
                                         "area_cm2": m["surface_area_with_cap_cm2"],
                                         "lateral_area_cm2": m["surface_area_cm2"]}
    image, mask = _segmented(volume, stack, target, seed)
    values.update(_baselines(image, mask, stack))
    return values


def compare_all(volume: Volume, truth: Mapping[str, Any] | None = None, *,
                target: str = "outer",
                models: Sequence[str] = ("cylindrical", "cartesian", "radial"),
                threshold: float | None = None, seed: ArrayLike | None = None,
                n_angles: int = 25, n_ctrl: tuple[int, int] = (16, 12),
                density_g_per_ml: float = 1.05) -> list[dict[str, Any]]:
    """Measure one image by every method and tabulate the errors against the truth.

    Parameters
    ----------
    volume : Volume
        3-D image (HU), data (z, y, x).
    truth : mapping, optional
        A phantom's truth (``Phantom.truth``); by default the ``truth.json`` beside the
        image's source file (:func:`find_truth`), if any. Without truth the rows carry
        values only.
    target : {"outer", "endo", "epi", "myo"}
        Surface to measure (as :func:`heartspline.imaging.extract`); ``"myo"`` measures
        ``"endo"`` and ``"epi"`` and adds the LV mass ``rho (V_epi - V_endo)`` of every
        method.
    models : sequence of str
        B-spline model kinds to fit (extract once, fit each).
    threshold : float, optional
        Segmentation threshold (HU), default automatic; with ``"myo"`` it must be None.
    seed : array_like, shape (3,), optional
        World point (mm) inside the structure.
    n_angles : int
        Rays per slice of the extraction.
    n_ctrl : (int, int)
        Control net of the fits (around, along).
    density_g_per_ml : float
        Myocardial density for the mass.

    Returns
    -------
    list of dict
        One row per (surface, quantity, method): ``surface``, ``quantity``
        (``volume_ml``; ``area_cm2``, the closed surface with its base cap; or
        ``lateral_area_cm2`` without it; ``lv_mass_g``), ``method``, ``value``, ``truth``,
        ``error``, ``abs_error`` and ``rel_error_percent`` (``None`` without truth).

    Notes
    -----
    Methods, all on the same segmentation as the fit's edge points (the ROI, Gaussian
    smoothing and threshold that :func:`~heartspline.imaging.extract` records):

    - ``"<kind> B-spline"``: :func:`~heartspline.fitting.fit` of the extracted stack,
      measured by :func:`~heartspline.analysis.measure` (volume, closed and lateral area);
    - ``"voxel count"``: the thresholded, hole-filled component of the smoothed image;
    - ``"discs (native slices)"``: disc summation of that mask's native slices, which
      equals the voxel count exactly (every voxel is in one slice's prism);
    - ``"discs (8 mm slices)"``: every k-th native slice (k dz ~ 8 mm), as a clinical
      thick-slice stack would see it;
    - ``"area-length"``: ``8 A^2 / (3 pi L)`` with A the mask's section through the
      extraction's long axis and L the mask's length along it;
    - ``"bullet"``: ``5/6 A L`` with A the largest short-axis cross-section (the basal
      one on a ventricle);
    - ``"marching cubes (binary)"``: the mask's iso-surface at 0.5;
    - ``"marching cubes (smoothed)"``: the smoothed image's iso-surface at the threshold,
      restricted to 2 voxels around the mask (so other bright structures are left out).
    """
    if target not in _TARGETS:
        raise InputError(f"target must be one of {_TARGETS}; got {target!r}")
    if target == "myo" and threshold is not None:
        raise InputError("target 'myo' measures two surfaces with two thresholds; leave "
                         "threshold=None (automatic) or call compare_all per surface")
    if len(models) == 0:
        raise InputError("compare_all needs at least one model kind; got models=()")
    t = truth if truth is not None else find_truth(volume)
    surfaces = ("endo", "epi") if target == "myo" else (target,)
    values = {s: _surface_values(volume, s, models, threshold, seed, n_angles, n_ctrl)
              for s in surfaces}
    rows: list[dict[str, Any]] = []
    for s in surfaces:  # one block of rows per surface and quantity
        tv = truth_values(t, s) if t is not None else None
        for q in ("volume_ml", "area_cm2", "lateral_area_cm2"):
            per = {k: v[q] for k, v in values[s].items() if q in v}
            rows += rows_against_truth(s, q, per, tv)
    if target == "myo":
        mass = {k: density_g_per_ml * (values["epi"][k]["volume_ml"]
                                       - values["endo"][k]["volume_ml"])
                for k in values["endo"]}
        rows += rows_against_truth("myo", "lv_mass_g", mass,
                                   truth_values(t, "myo") if t else None)
    return rows
