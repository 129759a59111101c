"""From a Volume to surface points: the extraction pipeline of the paper's Sec. 4.1.

``extract`` strings the steps together: (3) automatic ROI (a coarse threshold mask, its
connected component, the bounding box grown by ``margin_mm``) or a given box, (1) smoothing
of the ROI only, (3) threshold segmentation with hole filling, the long axis and its
frame, (4) edges of maximal slope on ``n`` rays per short-axis slice, (6) automatic noise
removal, and the paper's n x m grid (25 x 40 in the paper).

Conventions: slices are ordered apex -> base along ``frame.axis`` (slice ``j`` at height
``heights_mm[j]`` above ``frame.origin``); on every slice ray ``i`` leaves the axis at
``theta_i = 2 pi i / n``, measured from ``frame.reference`` towards
``frame.axis x frame.reference`` (eq. 5). The slices are the volume's own when the axis is
its slice normal (``axis="z"`` or a parallel frame), otherwise planes perpendicular to the
axis every ``slice_step_mm``, sampled straight from the smoothed image
(``sampling="direct"``: one interpolation) or from a reformatted short-axis volume
(``sampling="reformat"``: two).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from heartspline._threads import one_blas_thread
from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.geometry.contours import ContourStack
from heartspline.geometry.frames import AxisFrame
from heartspline.imaging.axis import frame_from_points, mask_points
from heartspline.imaging.edges import (
    Polarity,
    RayEdges,
    axis_points,
    crossing_radius,
    cubic_coefficients,
    ray_directions,
    ray_edges,
    sample_rays,
)
from heartspline.imaging.extent import align_to_base, apex_vertex, axial_extent
from heartspline.imaging.noise import fill_from_neighbours, find_noise
from heartspline.imaging.reformat import reformat
from heartspline.imaging.roi import bounding_box, crop, crop_to_box, select_component
from heartspline.imaging.smoothing import smooth
from heartspline.imaging.threshold import (
    TARGETS,
    Target,
    auto_thresholds,
    segment,
    target_threshold,
)
from heartspline.imaging.volume import Volume

__all__ = ["extract", "extract_label_rays", "extract_pair", "label_fraction"]

AxisSpec = Literal["auto", "z"] | AxisFrame | tuple[ArrayLike, ArrayLike]
_COARSE_VOXELS = 4_000_000
_MIN_VALID = 0.5          # a slice with fewer valid rays than this fraction is dropped


def _check_target(target: str) -> None:
    if target not in TARGETS:
        raise InputError(f"target must be one of {TARGETS}; got {target!r}")


def _check_3d(volume: Volume) -> None:
    if volume.data.ndim != 3:
        raise InputError(f"extraction works on a 3-D volume; got shape {volume.data.shape}. "
                         "Pick one cine phase first with volume.phase(t)")


def _auto_roi(volume: Volume, threshold: float, seed: ArrayLike | None,
              margin_mm: float) -> Volume:
    """Crop to the bounding box of the structure's component on a coarse grid, + margin."""
    s = max(1, int(np.ceil((volume.data.size / _COARSE_VOXELS) ** (1 / 3))))
    coarse = np.asarray(volume.data[::s, ::s, ::s] > threshold)
    aff = volume.affine @ np.diag([s, s, s, 1.0])
    comp = select_component(coarse, Volume(coarse, aff), seed)
    box = bounding_box(comp)
    margin = np.ceil(margin_mm / np.asarray(volume.spacing)).astype(int) + s
    full = tuple(slice(max(0, b.start * s - int(g)), min(n, (b.stop - 1) * s + 1 + int(g)))
                 for b, g, n in zip(box, margin, volume.shape, strict=True))
    return crop_to_box(volume, (full[0], full[1], full[2]))


def _prepare(volume: Volume, target: Target, threshold: float | None, seed: ArrayLike | None,
             roi: ArrayLike | None, roi_units: Literal["mm", "voxel"],
             smoothing: Literal["gaussian", "median"], smoothing_mm: float,
             margin_mm: float) -> tuple[Volume, dict[str, Any]]:
    """ROI (given or automatic) then smoothing; returns the smoothed crop and a record."""
    _check_3d(volume)
    _check_target(target)
    info: dict[str, Any] = {}
    if roi is not None:
        volume = crop(volume, roi, units=roi_units)
        info["roi"] = {"box": np.asarray(roi, dtype=float).tolist(), "units": roi_units}
    else:
        t0 = target_threshold(volume, target) if threshold is None else float(threshold)
        origin = volume.meta.get("roi_vox")
        volume = _auto_roi(volume, t0, seed, margin_mm)
        info["roi"] = {"auto": True, "coarse_threshold": t0, "margin_mm": float(margin_mm)}
        if origin is not None:
            info["roi"]["input_roi_vox"] = origin
    info["roi"]["crop_vox"] = volume.meta["roi_vox"]
    image = smooth(volume, smoothing, sigma_mm=smoothing_mm, size_mm=smoothing_mm)
    info["smoothing"] = image.meta["smoothing"]
    return image, info


def _frame(pts: FloatArray, image: Volume, axis: AxisSpec) -> AxisFrame:
    if isinstance(axis, AxisFrame):
        return axis
    if isinstance(axis, str):
        if axis == "auto":
            return frame_from_points(pts)
        if axis == "z":
            return frame_from_points(pts, image.slice_normal)
        raise InputError(f"axis must be 'auto', 'z', an AxisFrame or (apex, base); got {axis!r}")
    if isinstance(axis, tuple) and len(axis) == 2:
        return AxisFrame.from_apex_base(axis[0], axis[1])
    raise InputError(f"axis must be 'auto', 'z', an AxisFrame or (apex, base); got {axis!r}")


def _align(image: Volume, pts: FloatArray, frame: AxisFrame, axis: AxisSpec, window_mm: float,
           polarity: Polarity, coefficients: Volume | None) -> tuple[AxisFrame, dict[str, Any]]:
    """With ``axis="auto"``: turn the axis perpendicular to a flat base, through the apex.

    See :func:`~heartspline.imaging.extent.align_to_base` and
    :func:`~heartspline.imaging.extent.apex_vertex`; a given axis is kept as it is.
    """
    if not (isinstance(axis, str) and axis == "auto"):
        return frame, {"aligned": False, "reason": "axis given"}
    frame, info = align_to_base(image, frame.to_local(pts), frame, window_mm=window_mm,
                                polarity=polarity, coefficients=coefficients)
    tip = apex_vertex(image, frame.to_local(pts), frame, window_mm=window_mm,
                      polarity=polarity, coefficients=coefficients)
    if tip is not None:  # the axis through the apex tip: the pole of a closed model
        frame = AxisFrame(origin=tip, axis=frame.axis, reference=frame.reference)
        info["apex_world"] = tip.tolist()
    return frame, info


def _heights(pts: FloatArray, image: Volume, frame: AxisFrame, slice_step_mm: float | None,
             end_margin_mm: float) -> tuple[FloatArray, float, bool]:
    """Slice heights along the axis inside the mask's extent less the end margins."""
    s = (pts - frame.origin) @ frame.axis
    lo, hi = float(s.min()) + end_margin_mm, float(s.max()) - end_margin_mm
    native = slice_step_mm is None and abs(float(frame.axis @ image.slice_normal)) > 1 - 1e-9
    if native:
        k = np.arange(image.shape[0], dtype=float)
        centres = image.index_to_world(np.stack([k, np.zeros_like(k), np.zeros_like(k)], -1))
        h = np.sort((centres - frame.origin) @ frame.axis)
        h = h[(h >= lo - 1e-9) & (h <= hi + 1e-9)]
        step = image.spacing[0]
    else:
        step = float(slice_step_mm) if slice_step_mm is not None else image.spacing[0]
        if step <= 0:
            raise InputError(f"slice_step_mm must be > 0; got {slice_step_mm}")
        count = int(np.floor((hi - lo) / step + 1e-9)) + 1 if hi >= lo else 0
        first = lo + 0.5 * ((hi - lo) - (count - 1) * step)
        h = np.asarray(first + step * np.arange(count), dtype=float)
    if len(h) < 2:
        raise InputError(f"the structure spans {float(s.max() - s.min()):.1f} mm along its "
                         f"axis, which leaves {len(h)} slice(s) after the {end_margin_mm:g} mm "
                         "end margins; lower end_margin_mm or slice_step_mm")
    return np.asarray(h, dtype=float), float(step), native


def _max_radius(pts: FloatArray, image: Volume, frame: AxisFrame, window_mm: float) -> float:
    loc = frame.to_local(pts)
    return float(np.hypot(loc[:, 0], loc[:, 1]).max()) + window_mm + 2.0 * max(image.spacing)


def _rays_on_image(image: Volume, mask: np.ndarray, pts: FloatArray, frame: AxisFrame,
                   heights: FloatArray, *, n_angles: int, window_mm: float,
                   polarity: Polarity, order: int,
                   sampling: Literal["direct", "reformat"],
                   coefficients: Volume | None) -> RayEdges:
    rmax = _max_radius(pts, image, frame, window_mm)
    if sampling == "direct":
        return ray_edges(image, mask, frame, heights, n_angles=n_angles, max_radius_mm=rmax,
                         window_mm=window_mm, polarity=polarity, order=order,
                         coefficients=coefficients)
    if sampling != "reformat":
        raise InputError(f"sampling must be 'direct' or 'reformat'; got {sampling!r}")
    d = min(image.spacing)
    step = float(heights[1] - heights[0])
    if not np.allclose(np.diff(heights), step, atol=1e-6):
        raise InputError("sampling='reformat' needs uniformly spaced slices; give "
                         "slice_step_mm")
    bounds = [[-rmax, rmax], [-rmax, rmax], [heights[0], heights[-1]]]
    sa_img = reformat(image, frame, spacing_mm=(step, d, d), bounds_mm=bounds, order=3,
                      cval=float(np.min(image.data)))
    sa_mask = reformat(Volume(mask.astype(np.float32), image.affine), frame,
                       spacing_mm=(step, d, d), bounds_mm=bounds, order=1, cval=0.0)
    return ray_edges(sa_img, sa_mask.data, frame, heights, n_angles=n_angles,
                     max_radius_mm=rmax, window_mm=window_mm, polarity=polarity, order=order)


def _stack(edges: RayEdges, frame: AxisFrame, target: str, *, n_slices: int | None,
           remove_noise: bool, noise_k: float, noise_min_mm: float, noise_size: int,
           meta: dict[str, Any]) -> ContourStack:
    """Drop empty slices, remove noise, refill and resample the grid; build the stack."""
    n, m = edges.radius.shape
    valid = edges.status == 0
    keep_slice = valid.mean(axis=0) >= _MIN_VALID
    dropped = [{**r, "height_mm": float(edges.heights[int(str(r["slice_index"]))])}
               for r in edges.dropped()]
    meta["dropped_rays"] = dropped
    meta["n_dropped_rays"] = len(dropped)
    meta["dropped_slices_mm"] = edges.heights[~keep_slice].tolist()
    if keep_slice.sum() < 2:
        raise InputError(f"only {int(keep_slice.sum())} of {m} slices have edges on at least "
                         f"half of their rays; check the target ({target!r}), the threshold "
                         "and the seed point")
    h = edges.heights[keep_slice]
    r = np.where(valid, edges.radius, np.nan)[:, keep_slice]
    _, dirs = ray_directions(frame, n)
    noise_meta: dict[str, Any] = {"enabled": bool(remove_noise)}
    keep = np.isfinite(r)
    if remove_noise:
        res = find_noise(r, k=noise_k, min_dev_mm=noise_min_mm, size=noise_size)
        keep = res.keep
        for rec in res.removed:
            rec["height_mm"] = float(h[int(str(rec["slice_index"]))])
        noise_meta.update({"k": float(noise_k), "min_dev_mm": float(noise_min_mm),
                           "size": int(noise_size), "sigma_mm": res.sigma_mm,
                           "n_removed": len(res.removed), "removed": res.removed})
    meta["noise"] = noise_meta
    r_kept = np.where(keep, r, np.nan)
    full = fill_from_neighbours(r_kept, size=3)
    meta["heights_mm"] = h.tolist()
    meta["frame"] = frame.to_dict()
    if n_slices is not None:
        if n_slices < 2:
            raise InputError(f"n_slices must be at least 2; got {n_slices}")
        h_new = np.linspace(h[0], h[-1], n_slices)
        pos = np.interp(h_new, h, np.arange(len(h)))               # fractional slice index
        j0 = np.minimum(np.floor(pos).astype(int), len(h) - 2)
        w = pos - j0
        r_new = full[:, j0] * (1 - w) + full[:, j0 + 1] * w
        grid = axis_points(frame, h_new)[None] + r_new[..., None] * dirs[:, None, :]
        meta["grid_heights_mm"] = h_new.tolist()
        return ContourStack.from_grid(grid, frame=frame, label=target, meta=meta)
    grid = axis_points(frame, h)[None] + full[..., None] * dirs[:, None, :]
    ii, jj = np.nonzero(keep)
    return ContourStack(points=grid[ii, jj], slice_index=jj, frame=frame, grid=grid,
                        label=target, meta=meta)


def _default_end_margin(image: Volume, smoothing_mm: float) -> float:
    return 1.5 * max(image.spacing) + 2.0 * smoothing_mm


@one_blas_thread
def extract(volume: Volume, target: Target = "outer", *, n_angles: int = 25,
            n_slices: int | None = None, smoothing: Literal["gaussian", "median"] = "gaussian",
            smoothing_mm: float = 1.0, threshold: float | None = None,
            seed: ArrayLike | None = None, roi: ArrayLike | None = None,
            roi_units: Literal["mm", "voxel"] = "mm", axis: AxisSpec = "auto",
            slice_step_mm: float | None = None, end_margin_mm: float | None = None,
            window_mm: float = 3.0, polarity: Polarity = "falling", order: int = 3,
            sampling: Literal["direct", "reformat"] = "direct", remove_noise: bool = True,
            noise_k: float = 4.0, noise_min_mm: float = 1.0, noise_size: int = 3,
            margin_mm: float = 10.0) -> ContourStack:
    """Surface points of one structure of a CT (or MRI) volume, on the paper's n x m grid.

    Parameters
    ----------
    volume : Volume
        3-D image, HU for CT, data (z, y, x).
    target : {"outer", "endo", "epi"}
        ``"outer"``: the outer surface of the whole object vs air (the artificial heart);
        ``"endo"``: the blood-pool border (contrast blood vs myocardium); ``"epi"``: the
        outer border of the myocardium.
    n_angles : int
        Rays per slice, ``n`` (paper: 25).
    n_slices : int, optional
        Resample to ``m`` slices evenly spaced between the first and the last valid slice
        (radius interpolated linearly per angle along the axis; paper: 40). ``None`` keeps
        the slices as cast.
    smoothing, smoothing_mm : str, float
        Filter of :func:`~heartspline.imaging.smoothing.smooth`: Gaussian sigma or median
        width, mm.
    threshold : float, optional
        Segmentation threshold, image units; ``None``: automatic (Otsu / multi-Otsu, see
        :mod:`~heartspline.imaging.threshold`), computed on the smoothed ROI.
    seed : array_like, shape (3,), optional
        World point (x, y, z) mm inside the structure; default the largest component.
    roi : array_like, shape (2, 3), optional
        A box (see :func:`~heartspline.imaging.roi.crop`, ``roi_units``); default
        automatic: the structure's bounding box + ``margin_mm``.
    axis : "auto", "z", AxisFrame or (apex, base)
        Long axis: principal axis of the mask, the slice normal, a given frame, or given
        apex and base points (world mm).
    slice_step_mm : float, optional
        Distance between slices; ``None``: the volume's own slices when the axis is the
        slice normal, otherwise the slice spacing.
    end_margin_mm : float, optional
        Slices closer than this to the structure's ends along the axis are not cast
        (partial volume at the apex tip and at a cut base); default
        ``1.5 * max(spacing) + 2 * smoothing_mm``.
    window_mm : float
        Half-width of the edge search window around the mask crossing.
    polarity : {"falling", "rising", "either"}
        Expected change of the grey level going outwards (bright inside -> falling).
    order : int
        Interpolation order on the rays (1 or 3).
    sampling : {"direct", "reformat"}
        Rays sampled from the smoothed image directly, or from a cubic short-axis
        reformat of it (:func:`~heartspline.imaging.reformat.reformat`).
    remove_noise, noise_k, noise_min_mm, noise_size
        Automatic noise removal (:func:`~heartspline.imaging.noise.find_noise`).
    margin_mm : float
        Margin of the automatic ROI around the structure, mm.

    Returns
    -------
    ContourStack
        ``grid`` (n, m, 3) world mm, gaps (dropped rays, removed noise) refilled from the
        neighbours' median radius. With ``n_slices=None``, ``points`` holds only the
        measured, kept edge points; with ``n_slices`` given, the resampled grid. ``meta``
        records every parameter, the threshold used, the ROI, the slice heights, the
        dropped rays and slices, and the removed noise points.
    """
    image, info = _prepare(volume, target, threshold, seed, roi, roi_units, smoothing,
                           smoothing_mm, margin_mm)
    t = target_threshold(image, target) if threshold is None else float(threshold)
    mask = segment(image, target, t, seed=seed)
    pts = mask_points(mask, image)
    # One cubic prefilter of the smoothed image for the rays and the axial profiles.
    coeffs = cubic_coefficients(image) if order == 3 else None
    frame = _frame(pts, image, axis)
    frame, base_info = _align(image, pts, frame, axis, window_mm, polarity, coeffs)
    em = _default_end_margin(image, smoothing_mm) if end_margin_mm is None else end_margin_mm
    heights, step, native = _heights(pts, image, frame, slice_step_mm, em)
    edges = _rays_on_image(image, mask, pts, frame, heights, n_angles=n_angles, window_mm=window_mm,
                           polarity=polarity, order=order, sampling=sampling,
                           coefficients=coeffs)
    meta = _params_meta(volume, target, info, n_angles=n_angles, n_slices=n_slices,
                        threshold=t, auto=threshold is None, seed=seed, axis=axis,
                        slice_step_mm=step, native=native, end_margin_mm=em,
                        window_mm=window_mm, polarity=polarity, order=order, sampling=sampling)
    meta["extent"] = axial_extent(image, frame.to_local(pts), frame, window_mm=window_mm,
                                  polarity=polarity, coefficients=coeffs)
    meta["base_plane"] = base_info
    return _stack(edges, frame, target, n_slices=n_slices, remove_noise=remove_noise,
                  noise_k=noise_k, noise_min_mm=noise_min_mm, noise_size=noise_size,
                  meta=meta)


def _params_meta(volume: Volume, target: str, info: dict[str, Any], *, threshold: float,
                 auto: bool, seed: ArrayLike | None, axis: AxisSpec, **params: Any,
                 ) -> dict[str, Any]:
    axis_desc: Any = axis if isinstance(axis, str) else (
        {"frame": axis.to_dict()} if isinstance(axis, AxisFrame)
        else {"apex": np.asarray(axis[0], dtype=float).tolist(),
              "base": np.asarray(axis[1], dtype=float).tolist()})
    return {"source": volume.meta.get("source"), "target": target, **info,
            "threshold": float(threshold), "threshold_auto": bool(auto),
            "seed": None if seed is None else np.asarray(seed, dtype=float).tolist(),
            "axis": axis_desc, **params}


@one_blas_thread
def extract_pair(volume: Volume, *, n_angles: int = 25, n_slices: int | None = None,
                 smoothing_mm: float = 1.0, thresholds: tuple[float, float] | None = None,
                 seed: ArrayLike | None = None, roi: ArrayLike | None = None,
                 axis: AxisSpec = "auto", slice_step_mm: float | None = None,
                 end_margin_mm: float | None = None, window_mm: float = 3.0,
                 remove_noise: bool = True, margin_mm: float = 10.0,
                 ) -> tuple[ContourStack, ContourStack]:
    """Endocardium and epicardium of one contrast CT, sharing one ROI, smoothing and axis.

    Parameters
    ----------
    volume : Volume
        3-D image, HU.
    thresholds : (float, float), optional
        (myocardium vs background, blood vs myocardium), image units; default the two
        multi-Otsu thresholds of the smoothed ROI.
    seed : array_like, shape (3,), optional
        World point inside the blood pool (it is inside both structures).
    axis : "auto", "z", AxisFrame or (apex, base)
        Estimated on the epicardial mask when "auto" or "z".
    n_angles, n_slices, smoothing_mm, roi, slice_step_mm, end_margin_mm, window_mm, \
remove_noise, margin_mm
        As in :func:`extract` (Gaussian smoothing, cubic rays, falling edges).

    Returns
    -------
    (endo, epi) : tuple of ContourStack
        Both in the same frame; each with its own slice range.
    """
    lo_hi = None if thresholds is None else (float(thresholds[0]), float(thresholds[1]))
    image, info = _prepare(volume, "epi", None if lo_hi is None else lo_hi[0], seed, roi,
                           "mm", "gaussian", smoothing_mm, margin_mm)
    if lo_hi is None:
        t = auto_thresholds(image, 3)
        lo_hi = (float(t[0]), float(t[1]))
    masks = {"epi": segment(image, "epi", lo_hi[0], seed=seed),
             "endo": segment(image, "endo", lo_hi[1], seed=seed)}
    pts = {name: mask_points(mask, image) for name, mask in masks.items()}
    coeffs = cubic_coefficients(image)  # shared by both surfaces' rays and profiles
    frame = _frame(pts["epi"], image, axis)
    frame, base_info = _align(image, pts["epi"], frame, axis, window_mm, "falling", coeffs)
    em = _default_end_margin(image, smoothing_mm) if end_margin_mm is None else end_margin_mm
    out = {}
    for name, mask in masks.items():
        heights, step, native = _heights(pts[name], image, frame, slice_step_mm, em)
        edges = _rays_on_image(image, mask, pts[name], frame, heights, n_angles=n_angles,
                               window_mm=window_mm, polarity="falling", order=3,
                               sampling="direct", coefficients=coeffs)
        meta = _params_meta(volume, name, info, n_angles=n_angles, n_slices=n_slices,
                            threshold=lo_hi[0] if name == "epi" else lo_hi[1],
                            auto=thresholds is None, seed=seed, axis=axis,
                            slice_step_mm=step, native=native, end_margin_mm=em,
                            window_mm=window_mm, polarity="falling", order=3,
                            sampling="direct")
        meta["base_plane"] = base_info
        meta["extent"] = axial_extent(image, frame.to_local(pts[name]), frame,
                                      window_mm=window_mm, polarity="falling",
                                      coefficients=coeffs)
        out[name] = _stack(edges, frame, name, n_slices=n_slices, remove_noise=remove_noise,
                           noise_k=4.0, noise_min_mm=1.0, noise_size=3, meta=meta)
    return out["endo"], out["epi"]


def label_fraction(volume: Volume, target: Target,
                   labels: list[str] | list[int] | None = None) -> np.ndarray:
    """The structure of ``target`` as a fraction in [0, 1] on the label map's grid.

    Named labels: ``"endo"`` -> endo, ``"epi"`` -> endo + myo, ``"outer"`` -> every
    label; ``labels=`` overrides (names or values); a float map in [0, 1] is taken as a
    partial-volume fraction; an unnamed integer map gives ``"outer"`` = every value > 0.

    Returns
    -------
    ndarray of float32, shape volume.data.shape
    """
    data = np.asarray(volume.data)
    if labels is not None:
        values = [volume.labels[v] if isinstance(v, str) and volume.labels else v
                  for v in labels]
        if any(isinstance(v, str) for v in values):
            raise InputError(f"label names {labels} need a label map with names; this one "
                             "has none: pass label values (ints) instead")
        return np.isin(data, values).astype(np.float32)
    if volume.labels:
        names = {"endo": ["endo"], "epi": ["endo", "myo"],
                 "outer": sorted(volume.labels)}[target]
        missing = [v for v in names if v not in volume.labels]
        if missing:
            raise InputError(f"target {target!r} needs labels {names} but the map has "
                             f"{sorted(volume.labels)}; pass labels=[...] explicitly")
        return np.isin(data, [volume.labels[v] for v in names]).astype(np.float32)
    if np.issubdtype(data.dtype, np.floating) and data.min() >= 0 and data.max() <= 1:
        return data.astype(np.float32)                              # a partial-volume mask
    if target == "outer":
        return (data > 0).astype(np.float32)
    raise InputError(f"target {target!r} needs named labels (volume.labels is None) or "
                     "labels=[values]; or give a fractional mask in [0, 1]")



@one_blas_thread
def extract_label_rays(label_volume: Volume, target: Target = "endo", *,
                       labels: list[str] | list[int] | None = None, n_angles: int = 25,
                       n_slices: int | None = None, axis: AxisSpec = "auto",
                       slice_step_mm: float | None = None,
                       end_margin_mm: float | None = None,
                       crossing: Literal["first", "last"] = "first",
                       remove_noise: bool = True, noise_k: float = 4.0,
                       noise_min_mm: float = 1.0, noise_size: int = 3) -> ContourStack:
    """Surface points of a label map or a partial-volume mask on rays from a long axis.

    The ray method, for dense (near-isotropic) maps; a map with one thick axis is
    contoured per native slice instead (:func:`heartspline.imaging.labels.extract_labels`
    picks). The structure is the mask of ``target`` (named labels: ``"endo"`` -> ``endo``,
    ``"epi"`` -> ``endo`` + ``myo``, ``"outer"`` -> every label; or ``labels=``; or the
    data itself when it is a fraction in [0, 1]). The rays sample the mask linearly and
    the edge is its 0.5 crossing, to sub-voxel precision by linear interpolation.

    Parameters
    ----------
    label_volume : Volume
        Label map (integers, ``labels`` naming them) or a fractional mask.
    target : {"outer", "endo", "epi"}
    labels : list of str or int, optional
        Label names or values that make the structure (overrides the target's default).
    n_angles, n_slices, axis, slice_step_mm, remove_noise, noise_k, noise_min_mm, noise_size
        As in :func:`extract`.
    end_margin_mm : float, optional
        Default: the largest voxel spacing.
    crossing : {"first", "last"}
        First 0.5 crossing out from the axis, or the outermost.

    Returns
    -------
    ContourStack
        As :func:`extract`.
    """
    _check_3d(label_volume)
    _check_target(target)
    frac = label_fraction(label_volume, target, labels)
    box = bounding_box(frac >= 0.5, margin_vox=2)
    vol = crop_to_box(Volume(frac, label_volume.affine, meta=label_volume.meta), box)
    mask = np.asarray(vol.data >= 0.5)
    mask = select_component(mask)
    frac_c = np.where(mask, vol.data, np.minimum(vol.data, 0.49)).astype(np.float32)
    pts = mask_points(mask, vol)
    frame = _frame(pts, vol, axis)
    fraction = Volume(frac_c, vol.affine)
    coeffs = cubic_coefficients(fraction)  # for the four sets of axial profiles
    frame, base_info = _align(fraction, pts, frame, axis, 2.0 * max(vol.spacing), "falling",
                              coeffs)
    em = max(vol.spacing) if end_margin_mm is None else end_margin_mm
    heights, step, native = _heights(pts, vol, frame, slice_step_mm, em)
    theta, dirs = ray_directions(frame, n_angles)
    rmax = _max_radius(pts, vol, frame, 0.0)
    t = np.arange(0.0, rmax + 0.25 * min(vol.spacing), 0.25 * min(vol.spacing))
    prof = sample_rays(frac_c, vol, frame, heights, dirs, t, order=1, cval=0.0)
    radius = crossing_radius(prof, t, which=crossing)
    status = np.where(np.isnan(radius), 1, 0).astype(np.intp)
    points = axis_points(frame, heights)[None] + radius[..., None] * dirs[:, None, :]
    edges = RayEdges(radius=radius, points=points, status=status,
                     slope=np.full_like(radius, np.nan), heights=heights, theta=theta)
    meta = {"source": label_volume.meta.get("source"), "target": target,
            "from_labels": True, "labels": labels, "n_angles": n_angles, "n_slices": n_slices,
            "axis": axis if isinstance(axis, str) else "given", "slice_step_mm": step,
            "native": native, "end_margin_mm": em, "crossing": crossing, "method": "rays",
            "roi": {"crop_vox": vol.meta["roi_vox"]}, "base_plane": base_info,
            "extent": axial_extent(fraction, frame.to_local(pts), frame,
                                   window_mm=2.0 * max(vol.spacing), polarity="falling",
                                   coefficients=coeffs)}
    return _stack(edges, frame, target, n_slices=n_slices, remove_noise=remove_noise,
                  noise_k=noise_k, noise_min_mm=noise_min_mm, noise_size=noise_size,
                  meta=meta)
