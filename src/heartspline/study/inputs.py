"""What an input path holds: read it, and turn it into surface points per structure.

:func:`read_input` reads any supported path (the reader is picked from the content);
:func:`stacks_from_input` turns what was read — an image, a label map, expert contours,
guide points, a mesh or a point cloud — into one :class:`ContourStack` (or point set) per
structure, with a JSON-ready description of the input; :func:`cine_phases` and
:func:`cardiac_phase` say which phases a cine input holds and which is ED or ES.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any, cast

import numpy as np

from heartspline._typing import FloatArray
from heartspline.errors import HeartsplineError, InputError, ReaderError, UsageError
from heartspline.geometry import ContourStack
from heartspline.imaging import Volume
from heartspline.study.options import FitOptions
from heartspline.study.progress import Progress, quiet

__all__ = ["CT_STABLE_HEART", "CT_STABLE_LV", "Stacks", "cardiac_phase", "cine_phases",
           "ct_stability_warnings", "label_edge_warnings", "read_input", "stacks_from_input",
           "trigger_time"]

Stacks = dict[str, ContourStack | FloatArray]
_MIN_SLICES = 3  # an image thinner than this in any direction holds no 3-D surface
_MAX_DROPPED_RAYS = 0.15  # phantoms: 0 % of rays without an edge; C-shapes, cut objects > 25 %


#: The formats whose reader takes a label mapping (a volume read as a label map).
_LABEL_FORMATS = ("labelmap", "nifti", "nrrd", "dicom", "bitmap")


def read_input(path: str | Path, options: FitOptions) -> Any:
    """Read ``path`` with the reader its content (or ``options.format``) calls for.

    ``options.series`` goes only to a reader that picks a DICOM series (a DICOM folder or
    file, a label map stored as DICOM) and ``options.labels`` only to a volume read as a
    label map (NIfTI, DICOM, bitmaps); either option for any other input is refused with
    a :class:`UsageError` that names the option, the input and what it was read as,
    never passed to a reader that cannot take it nor dropped.
    """
    from heartspline.imaging.readers.dicom import sniff as sniff_dicom
    from heartspline.io import read
    from heartspline.io.read import sniff

    src = Path(path)
    fmt = options.format or sniff(src, labels=options.labels is not None)
    opts: dict[str, Any] = {}
    if fmt is not None and options.labels is not None:
        if fmt not in _LABEL_FORMATS:
            raise UsageError(f"--labels {options.labels!r} maps label values, but {src} is "
                             f"read as {fmt} (not a label map); leave --labels out for this "
                             "input")
        opts["labels"] = options.labels
        fmt = "labelmap"
    if fmt is not None and options.series is not None:
        dicom = fmt == "dicom" or (fmt == "labelmap" and sniff_dicom(src))
        if not dicom:
            raise UsageError(f"--series {options.series!r} selects a DICOM series, but {src} "
                             f"is read as {fmt}" + (" (not DICOM)" if fmt == "labelmap" else "")
                             + "; leave --series out for this input")
        opts["series"] = options.series
    try:
        return read(src, format=fmt, **opts)
    except HeartsplineError:
        raise
    except OSError as exc:
        raise ReaderError(f"{src}: cannot be read ({exc.strerror or exc}); expected a readable "
                          "file or folder; check its permissions and that it is complete"
                          ) from exc


# -- phases ------------------------------------------------------------------------------
def cine_phases(data: Any) -> list[int]:
    """The phases of a cine input that hold data (0-based), or an error for one phase."""
    from heartspline.io.contours import GuidePointCine, SunnybrookCase

    if isinstance(data, SunnybrookCase):
        return list(data.phases("endo"))
    if isinstance(data, GuidePointCine):
        return data.phases()
    if isinstance(data, Volume) and data.n_phases > 1 and data.labels:
        # a cine label map may label some phases only (ED and ES): those are its phases
        held = np.asarray(data.data).reshape(data.n_phases, -1).any(axis=1)
        return [int(t) for t in np.flatnonzero(held)]
    if isinstance(data, Volume) and data.n_phases > 1:
        return list(range(data.n_phases))
    raise InputError("one input for 'ef' must be a cine series (a 4-D image or label map, "
                     "contours over several phases, or a folder of guide-point files); "
                     "otherwise give ED and ES inputs")


def trigger_time(data: Any, phase: int) -> float:
    """Trigger time of ``phase`` in ms (NaN when the input does not record it)."""
    vol = getattr(data, "volume", data)
    times = getattr(vol, "trigger_times_ms", None)
    return float(times[phase]) if times is not None and phase < len(times) else float("nan")


def _cavity_sizes(data: Any) -> dict[int, float]:
    """A cheap cavity size per phase (contour areas or cavity voxels), for ED/ES labels."""
    from heartspline.io.contours import GuidePointCine, SunnybrookCase

    if isinstance(data, SunnybrookCase):
        return {p: _area_sum(data.stack(p, "endo")) or 0.0 for p in data.phases("endo")}
    if isinstance(data, GuidePointCine):
        sizes = {}
        for t, gp in data.frames.items():   # a frame without a usable cavity has no size
            if "SAX_LV_ENDOCARDIAL" not in gp.types:
                continue
            try:
                area = _area_sum(gp.stack(("SAX_LV_ENDOCARDIAL",), label="endo"))
            except HeartsplineError:
                continue
            if area is not None:
                sizes[t] = area
        return sizes
    if isinstance(data, Volume) and data.labels and "endo" in data.labels and data.n_phases > 1:
        value = data.labels["endo"]
        counts = {t: float(np.count_nonzero(np.asarray(data.data[t]) == value))
                  for t in range(data.n_phases)}
        return {t: c for t, c in counts.items() if c > 0}   # unlabelled phases: no size
    return {}


def _area_sum(stack: ContourStack) -> float | None:
    """The summed contour areas of a stack of slices, mm^2 (None for fewer than two)."""
    from heartspline.study.metrics import slice_layout

    layout = slice_layout(stack)
    return None if layout is None else float(layout["areas_mm2"].sum())


def cardiac_phase(data: Any, phase: int | None) -> str | None:
    """``"ED"`` or ``"ES"`` when the input tells (largest / smallest cavity), else None."""
    sizes = _cavity_sizes(data)
    if phase is None or phase not in sizes or len(sizes) < 2:
        return None
    if phase == max(sizes, key=lambda p: sizes[p]):
        return "ED"
    if phase == min(sizes, key=lambda p: sizes[p]):
        return "ES"
    return None


def _default_phase(case: Any, kind: str, phase: int | None) -> int:
    phases = case.phases(kind)
    if not phases:
        raise InputError(f"the contour case has no {kind} contours")
    if phase is None:
        return int(phases[0])
    if phase not in phases:
        raise InputError(f"phase {phase} has no {kind} contours; phases with contours: "
                         f"{phases}")
    return int(phase)


# -- input -> stacks ---------------------------------------------------------------------
def stacks_from_input(data: Any, options: FitOptions, progress: Progress = quiet
                      ) -> tuple[Stacks, dict[str, Any]]:
    """Surface points per structure from whatever :func:`read_input` returned.

    Returns
    -------
    stacks : dict
        ``{"outer": stack}``, ``{"endo": ..., "epi": ...}`` or ``{"outer": (N, 3) points}``.
    geometry : dict
        JSON-ready description of the input (kind, shape, spacing, phase...).
    """
    from heartspline.io.contours import GuidePointCine, GuidePoints, SunnybrookCase

    target = options.target
    if isinstance(data, GuidePointCine):     # one frame: the one asked for, else ED
        sizes = _cavity_sizes(data)
        frame = options.phase
        if frame is None:
            frame = max(sizes, key=sizes.__getitem__) if sizes else data.phases()[0]
        if frame not in data.frames:
            raise InputError(f"frame {frame} has no guide-point file; frames with one: "
                             f"{data.phases()}")
        stacks, geometry = stacks_from_input(data.frames[frame], options, progress)
        return stacks, {**geometry, "phase": frame, "cardiac_phase": cardiac_phase(data, frame)}
    if isinstance(data, np.ndarray):
        return {"outer" if target == "auto" else target: data}, {
            "kind": "points", "n_points": len(data)}
    if isinstance(data, ContourStack):
        label = data.label if target == "auto" else target
        return {label: data}, {"kind": "contours", "n_points": len(data.points),
                               "n_slices": data.n_slices}
    if isinstance(data, SunnybrookCase):
        return _sunnybrook_stacks(data, options)
    if isinstance(data, GuidePoints):
        # biv-me draws the LV epicardium on the free wall only; on the septum it is the
        # RV's septal contour (GuidePoints.lv_points)
        names = {"endo": ("SAX_LV_ENDOCARDIAL",),
                 "epi": ("SAX_LV_EPICARDIAL", "SAX_RV_SEPTUM")}
        kinds = ["endo", "epi"] if target in ("auto", "myo") else [target]
        return ({k: data.stack(tuple(t for t in names[k] if t in data.types), label=k)
                 for k in kinds if names[k][0] in data.types},
                {"kind": "guide points", "types": data.types, "phase": data.time_frame})
    if not isinstance(data, Volume):
        raise InputError(f"cannot fit a {type(data).__name__}; expected an image, a label "
                         "map, contours or points")
    return _volume_stacks(data, options, progress)


def _sunnybrook_stacks(case: Any, options: FitOptions) -> tuple[Stacks, dict[str, Any]]:
    from heartspline.segment.cycle import ActiveSegmentation

    target = options.target
    kinds = ["endo", "epi"] if target in ("auto", "myo") else [target]
    if isinstance(case, ActiveSegmentation):      # every phase has both; default ED
        phase = case.ed_phase if options.phase is None else options.phase
        case.require(phase)
        phase = _default_phase(case, kinds[0], phase)
    elif options.phase is None and target in ("auto", "myo"):
        both = [p for p in case.phases("endo") if p in case.phases("epi")]
        phase = both[0] if both else _default_phase(case, "endo", None)
    else:
        phase = _default_phase(case, kinds[0], options.phase)
    found: Stacks = {k: case.stack(phase, k) for k in kinds if phase in case.phases(k)}
    geometry = {"kind": "expert contours (Sunnybrook)", "phase": phase,
                "cardiac_phase": cardiac_phase(case, phase),
                "shape": list(case.volume.data.shape), "spacing_mm": list(case.volume.spacing)}
    if isinstance(case, ActiveSegmentation):
        geometry.update({"kind": "image (segmented by the active surface)", "method": "active",
                         "segmentation": case.report})
    return found, geometry


def _volume_stacks(vol: Volume, options: FitOptions, progress: Progress
                   ) -> tuple[Stacks, dict[str, Any]]:
    from heartspline.imaging import extract

    geometry: dict[str, Any] = {"kind": "label map" if vol.labels else "image",
                                "shape": list(vol.data.shape), "spacing_mm": list(vol.spacing),
                                "affine": vol.affine.tolist(), "n_phases": vol.n_phases}
    if vol.labels:
        geometry["labels"] = dict(vol.labels)
    if vol.n_phases > 1:
        phase = options.phase
        if phase is None:   # a label map's ED (its largest cavity), else the first phase
            sizes = _cavity_sizes(vol)
            phase = max(sizes, key=sizes.__getitem__) if sizes else 0
        if phase >= vol.n_phases:
            raise InputError(f"phase {phase} does not exist: the input has {vol.n_phases} "
                             f"phases (0..{vol.n_phases - 1})")
        geometry["phase"] = phase
        geometry["cardiac_phase"] = cardiac_phase(vol, phase)
        vol = vol.phase(phase)
    thin = min(vol.data.shape[-3:])
    if thin < _MIN_SLICES:
        raise InputError(f"the image has shape {tuple(vol.data.shape)}: only {thin} voxel(s) "
                         f"along one axis; a 3-D surface needs at least {_MIN_SLICES} slices "
                         "in every direction; give the whole stack of slices, not one image")
    if vol.labels or vol.meta.get("label_map"):
        progress("extracting borders from the label map")
        stacks = _label_stacks(vol, options)
        ident = next(iter(stacks.values())).meta.get("label_identification")  # type: ignore[union-attr]
        if ident:
            geometry["kind"] = "label map"
            geometry["labels"] = ident
        for line in label_edge_warnings(vol, int((ident or {}).get("slice_axis", 0))):
            warnings.warn(line, stacklevel=2)
        return stacks, geometry
    from heartspline.study.segmentation import looks_like_chest_ct

    if options.method in ("auto", "active") and looks_like_chest_ct(vol):
        # finding the heart unaided is the active method's first step; "paper" keeps the
        # paper's threshold pipeline, which a chest full of other contrast defeats
        return _chest_ct_stacks(vol, options, progress, geometry)
    geometry["method"] = "active" if options.method == "active" else "paper"
    kinds = {"auto": ["outer"], "myo": ["endo", "epi"]}.get(options.target, [options.target])
    seed = None if options.seed_point is None else np.asarray(options.seed_point, float)
    extracted: Stacks = {}
    for k in kinds:
        progress(f"extracting the {k} surface (paper Sec. 4.1)")
        st = extract(vol, cast(Any, k), n_angles=options.n_angles, n_slices=options.n_slices,
                     smoothing_mm=options.smoothing_mm, threshold=options.threshold, seed=seed)
        _check_rays(st, k)
        if options.method == "active":
            from heartspline.segment.refine import refine_stack

            progress(f"evolving the {k} surface as an active surface")
            st = refine_stack(vol, st)
        extracted[k] = st
    return extracted, geometry


def _chest_ct_stacks(vol: Volume, options: FitOptions, progress: Progress,
                     geometry: dict[str, Any]) -> tuple[Stacks, dict[str, Any]]:
    """The heart's outer surface and the LV blood pool of a real contrast chest CT."""
    from heartspline.imaging.ct_heart import segment_ct_heart

    wanted = {"auto": ["outer", "endo"], "outer": ["outer"], "endo": ["endo"]}.get(
        options.target)
    if wanted is None:
        raise UsageError(f"--target {options.target}: a chest CT gives the heart's outer "
                         "surface (outer) and the LV blood pool (endo); the myocardium's "
                         "outer border is not found in CT; leave --target out or name one")
    progress("finding the heart in the chest CT (contrast-filled chambers, myocardium)")
    ct = segment_ct_heart(vol, n_angles=max(options.n_angles, 120))
    geometry.update({"method": "chest CT: contrast chambers and myocardium "
                               "(imaging.ct_heart)", "ct_heart": ct.report,
                     "headline": "outer"})
    warnings.warn("chest CT found unaided (docs/accuracy_ct.md): the heart's outer surface "
                  "(the headline) keeps the aortic root a few mm beyond the chambers and "
                  "leaves out the pulmonary trunk (volume within 5 %, surface ~3.4 mm from a "
                  "whole-heart segmentation on the one case measured); the LV blood pool is "
                  "cut by a watershed where the blood narrows and is a part of the cavity "
                  "only (on that case 58 ml of about 147: the LV body goes with the left "
                  "atrium), not an LV volume", stacklevel=2)
    for line in ct_stability_warnings(ct.report["stability"]):
        warnings.warn(line, stacklevel=2)
    found = {"outer": ct.stack, "endo": ct.lv_stack}
    return {k: found[k] for k in wanted}, geometry


#: The heart's and the LV pool's volume may differ by at most these shares between the
#: blurs of ``report["stability"]`` (:func:`heartspline.imaging.ct_heart.segment_ct_heart`).
CT_STABLE_HEART, CT_STABLE_LV = 0.05, 0.10


def ct_stability_warnings(stability: dict[str, list[float | None]]) -> list[str]:
    """Warnings where the CT segmentation's volumes hinge on the image's blur.

    Parameters
    ----------
    stability : dict
        ``smooth_mm``, ``heart_ml`` and ``lv_ml``: three blurs, the middle one the
        result's (both volumes None where a blur found no LV, and so no result).

    Returns
    -------
    list of str
        One warning per structure whose volumes lie further apart than
        :data:`CT_STABLE_HEART` or :data:`CT_STABLE_LV` of the result's (or that a blur
        did not find).
    """
    out = []
    blur = stability["smooth_mm"]
    for key, name, bound in (("heart_ml", "heart", CT_STABLE_HEART),
                             ("lv_ml", "LV blood pool", CT_STABLE_LV)):
        vals = stability[key]
        mid = vals[1]
        if mid is None or mid <= 0:
            continue
        found = [v for v in vals if v is not None]
        spread = (max(found) - min(found)) / mid if len(found) == len(vals) else np.inf
        if spread > bound:
            shown = ", ".join("none" if v is None else f"{v:.0f}" for v in vals)
            out.append(f"the {name}'s volume hinges on the image's blur: smoothed by "
                       f"{blur[0]:g}, {blur[1]:g} and {blur[2]:g} mm the segmentation gives "
                       f"{shown} ml (this result {mid:.0f} ml; at most {100 * bound:.0f} % "
                       "apart expected): a cut at a valve or a vessel origin moves with the "
                       f"scan's resolution and noise, so the {name}'s figures are not "
                       "reliable here; check the overlays, or give a label map of this scan")
    return out


def _label_stacks(vol: Volume, options: FitOptions) -> Stacks:
    """Every structure of a label map that the target asks for, as contour stacks.

    The labels are those given (checked against the anatomy) or identified from it
    (:func:`heartspline.imaging.labels.extract_label_structures`); sparse short-axis maps
    are contoured slice by slice, so every slice that holds a structure counts.
    """
    from heartspline.imaging.labels import extract_label_structures

    found: Stacks = dict(extract_label_structures(vol, n_angles=options.n_angles))
    if options.target in ("auto", "myo"):
        return found
    if options.target in found:
        return {options.target: found[options.target]}
    raise InputError(f"--target {options.target} is not in this label map, which holds "
                     f"{sorted(found)}; leave --target out (auto) or name a structure it has")


def label_edge_warnings(vol: Volume, slice_axis: int = 0) -> list[str]:
    """Structures of a 3-D label map that reach the image's edge within its slices.

    A structure cut by the field of view has a volume that is a lower bound (a crop too
    tight, or a label that is background). In a sparse map (a short-axis stack,
    :func:`~heartspline.imaging.labels.is_sparse`) its two end slices are not an edge:
    the stack may end inside the ventricle; in an isotropic one every face is.

    Parameters
    ----------
    vol : Volume
        A 3-D label map (``labels`` set).
    slice_axis : int
        The array axis across the slices (0 for (z, y, x)).

    Returns
    -------
    list of str
        One warning per structure that reaches the edge.
    """
    from heartspline.imaging.labels import is_sparse

    out = []
    ends = not is_sparse(vol)
    for name, value in sorted((vol.labels or {}).items()):
        mask = np.moveaxis(np.asarray(vol.data) == value, slice_axis, 0)
        edge = (mask[:, 0, :] | mask[:, -1, :]).any(axis=1) | \
            (mask[:, :, 0] | mask[:, :, -1]).any(axis=1)
        if ends:
            edge[[0, -1]] |= mask[[0, -1]].any(axis=(1, 2))
        if edge.any():
            out.append(f"the {name} label (value {value}) reaches the edge of the image on "
                       f"{int(edge.sum())} of {int(mask.any(axis=(1, 2)).sum())} slice(s): "
                       "the field of view cuts it, so its volume is a lower bound; check "
                       "that the map is not cropped and that the label is not background")
    return out


def _check_rays(stack: ContourStack, kind: str) -> None:
    """Refuse an extraction in which many rays from the axis found no edge.

    A star-shaped surface gives an edge on every ray; many rays without one mean a
    C-shaped or open structure, or an object that runs out of the field of view.
    """
    meta = stack.meta
    n_rays = int(meta.get("n_angles", 0)) * (len(meta.get("heights_mm", []))
                                           + len(meta.get("dropped_slices_mm", [])))
    dropped = int(meta.get("n_dropped_rays", 0))
    if n_rays and dropped > _MAX_DROPPED_RAYS * n_rays:
        raise InputError(
            f"{dropped} of {n_rays} rays from the long axis ({100 * dropped / n_rays:.0f} %) "
            f"found no {kind} edge (on {len(meta.get('dropped_slices_mm', []))} slice(s) "
            "almost none did); expected a closed surface, star-shaped about the axis, inside "
            f"the field of view (at most {100 * _MAX_DROPPED_RAYS:.0f} % of rays without an "
            "edge); the structure may be C-shaped or cut by the image border: check the "
            "threshold (--threshold), the seed point (--seed-point) and that the scan covers "
            "the whole heart")
