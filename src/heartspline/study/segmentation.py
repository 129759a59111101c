"""Which method segments an intensity image, and running the active surface once per study.

An input that already outlines its structures (contours, guide points, a label map, a
mesh, points) is never segmented. An intensity image is segmented by the method that
``FitOptions.method`` names, or for ``"auto"``:

- a cine MRI series (several phases, tagged MR, or untagged and without the negative
  CT numbers of air, lung and fat: a 4-D NIfTI such as UK Biobank's ``sa.nii.gz`` or
  ACDC's ``patientNNN_4d.nii.gz``, see :func:`is_mri`): the B-spline explicit active
  surface (:func:`heartspline.segment.cycle.segment_cine`): the LV is found in the images,
  the endocardium and epicardium are evolved at every phase, and the study goes on with
  those contours exactly as with expert ones;
- one MRI volume (a single phase: a DICOM MR series of one frame, ACDC's
  ``patientNNN_frameMM.nii.gz``): refused with what to give instead, since the LV is
  found by its motion over the cycle and the threshold pipeline is for CT (it still runs
  where ``--method paper``, a threshold or a seed point is given);
- a real contrast chest CT (:func:`looks_like_chest_ct`): the heart and its LV blood
  pool found among the lung, fat, vessels and bone
  (:func:`heartspline.imaging.ct_heart.segment_ct_heart`);
- anything else (CT phantoms, other CT volumes): the paper's threshold and
  grey-level slope pipeline (:func:`heartspline.imaging.extract`); with ``"active"``
  asked for, its edges then start the active surface on the unsmoothed image
  (:func:`heartspline.segment.refine.refine_stack`, in
  :func:`heartspline.study.inputs.stacks_from_input`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from heartspline.errors import InputError
from heartspline.imaging import Volume
from heartspline.study.options import FitOptions
from heartspline.study.progress import Progress, quiet

__all__ = ["CHEST_CT_LUNG_SHARE", "CT_NEGATIVE_SHARE", "chosen_method", "is_cine_mri",
           "is_mri", "looks_like_chest_ct", "segment_if_asked"]

#: A CT holding more than this share of lung (-950 to -400 HU) and some contrast blood
#: (> 200 HU) is a real chest CT: the heart lies among lung, fat, vessels and bone, and
#: is found by :func:`heartspline.imaging.ct_heart.segment_ct_heart`. The paper's
#: phantoms (an object in air at -1000 HU, or in fat) hold no lung.
CHEST_CT_LUNG_SHARE = 0.05

#: A NIfTI image (no modality tag) is taken for CT when more than this share of its voxels
#: lie below -5 % of its bright level (air, lung and fat in HU, or a phantom's fat
#: background); MRI magnitudes are >= 0.
CT_NEGATIVE_SHARE = 0.01


def is_mri(vol: Volume) -> bool:
    """Whether an intensity image is MRI (in any number of phases).

    DICOM says so in its Modality tag. NIfTI (and NRRD) carry no modality but keep the scanner's
    units: a cardiac CT holds air, lung or fat well below zero (the phantoms their fat or
    air background), while an MRI magnitude image holds no negative values (resampling
    leaves a slight undershoot at most), so such an image is MRI when at most
    :data:`CT_NEGATIVE_SHARE` of its voxels (every second one along each axis of the first
    phase) lie below -5 % of its bright level (the 99th percentile). A CT cropped to the
    contrast-filled heart alone, or stored without its rescale intercept, would pass for
    MRI; ``--method paper`` then says otherwise. Bitmap stacks hold display grey levels,
    not units, and are never taken for MRI (the paper's CT slices).

    Parameters
    ----------
    vol : Volume
        An intensity image, (z, y, x) or (t, z, y, x).

    Returns
    -------
    bool
    """
    modality = str(vol.meta.get("modality", "")).upper()
    if modality:
        return modality == "MR"
    if vol.meta.get("reader") not in ("nifti", "nrrd"):
        return False
    data = np.asarray(vol.data)
    first = (data[0] if data.ndim == 4 else data)[::2, ::2, ::2]
    first = first[np.isfinite(first)]
    if first.size == 0 or first.max() <= first.min():  # constant: neither MRI nor CT
        return False
    bright = float(np.percentile(first, 99))
    return bool(bright > 0 and np.count_nonzero(first < -0.05 * bright)
                <= CT_NEGATIVE_SHARE * first.size)


def is_cine_mri(vol: Volume) -> bool:
    """Whether an intensity image is a cine MRI series: several phases, MRI (:func:`is_mri`)."""
    return vol.n_phases > 1 and is_mri(vol)


def looks_like_chest_ct(vol: Volume) -> bool:
    """Whether a single-phase intensity image is a real contrast chest CT (HU)."""
    if vol.n_phases != 1 or str(vol.meta.get("modality", "CT")).upper() != "CT":
        return False
    v = np.asarray(vol.data)[::2, ::2, ::2]
    lung = np.count_nonzero((v > -950) & (v < -400)) / v.size
    return bool(lung > CHEST_CT_LUNG_SHARE and np.count_nonzero(v > 200) > 0.001 * v.size)


def chosen_method(data: Any, options: FitOptions) -> str | None:
    """``"active"`` or ``"paper"`` for an intensity image, ``None`` for any other input."""
    if not isinstance(data, Volume) or data.labels or data.meta.get("label_map"):
        return None
    if options.method != "auto":
        return options.method
    return "active" if is_cine_mri(data) else "paper"


def segment_if_asked(data: Any, options: FitOptions, progress: Progress = quiet) -> Any:
    """The input itself, or for the active method its automatic contours.

    Returns
    -------
    Volume, ActiveSegmentation or the input unchanged
        An :class:`~heartspline.segment.cycle.ActiveSegmentation` behaves as a contour case
        (:class:`~heartspline.io.contours.SunnybrookCase`) with every phase that passed its
        checks.
    """
    method = chosen_method(data, options)
    if (method == "paper" and options.method == "auto" and options.threshold is None
            and options.seed_point is None and is_mri(data)):
        raise InputError(
            "one MRI volume (a single phase) cannot be segmented unaided: the LV is found "
            "in cine MRI by its motion over the cardiac cycle, and the paper's threshold "
            "pipeline is for CT; give the whole cine (its DICOM series, or a 4-D NIfTI such "
            "as ACDC's patientNNN_4d.nii.gz or UK Biobank's sa.nii.gz), or this frame's "
            "label map (ACDC's _gt.nii.gz, UK Biobank's seg_sa_ED.nii.gz), or ask for the "
            "threshold pipeline with --method paper (or give --threshold or --seed-point)")
    if method != "active" or data.n_phases < 2:
        return data          # one volume: the active surface refines the paper's edges
    from heartspline.segment.cycle import segment_cine

    progress(f"segmenting the LV in {data.n_phases} phases (B-spline active surface)")
    seed = None if options.seed_point is None else np.asarray(options.seed_point, float)
    return segment_cine(data, seed, n_angles=max(options.n_angles, 96))
