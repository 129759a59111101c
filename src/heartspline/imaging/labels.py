r"""Label maps: which label is which structure, and each structure's contours.

**Which label is which** (:func:`identify_labels`) is read from the anatomy, never from
the numbers: on every slice (planes across the thickest voxel axis) the boundary edges of
each label are counted by the label on their other side. The LV cavity is the label
*enclosed* by another one - at least 90 % of its boundary edges on that slice face it -
on most of the slices that hold it; the label enclosing it is the myocardium; the right
ventricle is a label that touches the myocardium (the septum) without being enclosed by
it. A map holding one structure only is the paper's ``"outer"`` surface.
:func:`check_labels` refuses a given mapping (a preset) that the anatomy contradicts.

**Contours** (:func:`extract_labels`): a label map with one thick axis (largest spacing
>= 3 mm, or twice the smallest: short-axis MRI) is contoured *slice by slice* in its own
slice planes, so every slice that holds the structure counts, as disc summation and voxel
counting do (:func:`extract_label_slices`). Per slice the structure's largest 4-connected
piece is taken (after the largest 3-D component), its holes filled, and its outline is the
marching-squares contour of the pixel mask at 0.5 (:func:`skimage.measure.find_contours`,
pixel centres on the integer lattice). For a hole-free 4-connected piece that polygon
encloses exactly the pixel count less half a pixel (four convex corners more than concave
ones, each cut by 1/8 pixel): 0.5 px on contours of hundreds to thousands of pixels, a bias
well under 0.1 % of a realistic LV slab volume, so no correction is applied. Dense, near-
isotropic maps (CT) keep the ray method of
:func:`heartspline.imaging.extract.extract_label_rays`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy import ndimage

from heartspline._typing import FloatArray
from heartspline.errors import InputError
from heartspline.geometry.contours import ContourStack
from heartspline.geometry.frames import AxisFrame
from heartspline.imaging.extract import extract_label_rays, label_fraction
from heartspline.imaging.roi import select_component
from heartspline.imaging.volume import Volume

__all__ = [
    "PRESETS",
    "LabelIdentification",
    "check_labels",
    "extract_label_slices",
    "extract_label_structures",
    "extract_labels",
    "identify_labels",
    "is_sparse",
    "label_fraction",
]

Target = Literal["outer", "endo", "epi"]
#: Label conventions of public data sets: name -> {structure: value}.
PRESETS: dict[str, dict[str, int]] = {
    # ACDC challenge: 1 RV cavity, 2 LV myocardium, 3 LV cavity
    "acdc": {"rv": 1, "myo": 2, "endo": 3},
    # UK Biobank (Bai et al.): 1 LV cavity, 2 LV myocardium, 3 RV cavity
    "ukbb": {"endo": 1, "myo": 2, "rv": 3},
}
#: A slice on which at least this fraction of a label's boundary faces one other label
#: counts as "enclosed" by it.
ENCLOSED_FRACTION = 0.9
#: A label enclosed on at least this fraction of its slices is enclosed (the LV cavity).
#: Only the slices that hold the other label too count (a cine map may draw the
#: myocardium at some phases only: Sunnybrook's experts, at end-diastole), when they are
#: at least :data:`SHARED_SLICES` of the label's.
ENCLOSED_SLICES = 0.5
#: Fewest of a label's slices, as a fraction, that must hold the other label for the
#: enclosure to be judged at all.
SHARED_SLICES = 1.0 / 3.0
#: A label with at least this fraction of its boundary against the myocardium touches it.
TOUCH_FRACTION = 0.02
#: Largest number of distinct values (0 included) that makes an integer image a label map.
MAX_LABEL_VALUES = 8
_MAX_COMPARED = 32       # the contact table is (slices, values, values)
_SPARSE_MM = 3.0
_SPARSE_RATIO = 2.0
_TRY = ("--labels acdc (rv=1,myo=2,endo=3), --labels ukbb (endo=1,myo=2,rv=3) or an "
        "explicit mapping such as --labels endo=3,myo=2")


# -- identification -------------------------------------------------------------------
@dataclass(frozen=True)
class LabelIdentification:
    """Which label value is which structure, and the evidence.

    Attributes
    ----------
    mapping : dict of str to int
        ``{"endo": v, "myo": v[, "rv": v]}`` for an LV map, ``{"outer": v}`` for a
        single-structure mask.
    report : dict
        JSON-ready: ``values`` (label -> voxel count), ``slice_axis``, ``enclosed``
        (``"a in b"`` -> fraction of a's slices on which b encloses it), ``touching``
        (``"a-b"`` -> fraction of a's boundary against b), ``unidentified`` labels and
        ``decision`` (one sentence).
    """

    mapping: dict[str, int]
    report: dict[str, Any] = field(default_factory=dict)


def _thick_axis(spacing: tuple[float, float, float]) -> int:
    """Array axis (0, 1, 2) of the largest spacing; axis 0 when they are equal."""
    s = np.asarray(spacing)
    return int(np.argmax(s)) if s.max() > s.min() * (1 + 1e-6) else 0


def is_sparse(volume: Volume) -> bool:
    """Tell whether a volume has one thick axis (spacing >= 3 mm or >= 2x the smallest)."""
    s = np.asarray(volume.spacing)
    return bool(s.max() >= _SPARSE_MM or s.max() >= _SPARSE_RATIO * s.min())


def _slices_first(data: np.ndarray, axis: int) -> np.ndarray:
    """(S, Y, X) with the slice axis first; 4-D (t, z, y, x) phases become more slices."""
    arr = np.moveaxis(np.asarray(data), data.ndim - 3 + axis, -3)
    return arr.reshape((-1, *arr.shape[-2:]))


def _contacts(stack: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Edge counts ``c[s, a, b]``: in-plane pixel edges of slice s between a and b != a.

    ``values`` sorted, holding 0; the image border counts as 0 (background).
    """
    n = len(values)
    idx = np.searchsorted(values, stack).astype(np.int64)
    bg = int(np.searchsorted(values, 0))
    pad = np.pad(idx, ((0, 0), (1, 1), (1, 1)), constant_values=bg)
    centre = pad[:, 1:-1, 1:-1]
    s_idx = np.arange(stack.shape[0], dtype=np.int64)[:, None, None]
    counts = np.zeros(stack.shape[0] * n * n, dtype=np.int64)
    for dy, dx in ((-1, 0), (1, 0), (0, -1), (0, 1)):
        other = pad[:, 1 + dy:pad.shape[1] - 1 + dy, 1 + dx:pad.shape[2] - 1 + dx]
        diff = centre != other
        key = ((np.broadcast_to(s_idx, centre.shape)[diff] * n + centre[diff]) * n
               + other[diff])
        counts += np.bincount(key, minlength=len(counts))
    return counts.reshape(stack.shape[0], n, n)


def _anatomy(volume: Volume) -> tuple[dict[str, int] | None, dict[str, Any]]:
    """Mapping read from the anatomy (``None`` when it cannot be told) and the evidence."""
    data = np.asarray(volume.data)
    if not np.issubdtype(data.dtype, np.integer):
        raise InputError("label identification needs an integer label map; got "
                         f"{data.dtype} data; read it as a label map first")
    values, counts = np.unique(data, return_counts=True)
    voxels = {int(v): int(c) for v, c in zip(values, counts, strict=True) if v != 0}
    axis = _thick_axis(volume.spacing)
    report: dict[str, Any] = {"values": voxels, "slice_axis": axis,
                              "rule": f"enclosed: >= {ENCLOSED_FRACTION:.0%} of the boundary "
                                      f"on >= {ENCLOSED_SLICES:.0%} of the slices holding "
                                      f"both labels (>= {SHARED_SLICES:.0%} of its own)"}
    labels = sorted(voxels)
    if len(values) > _MAX_COMPARED:
        report["decision"] = (f"{len(values)} distinct values, more than a label map holds "
                              f"(at most {_MAX_COMPARED} compared)")
        return None, report
    if len(labels) == 0:
        report["decision"] = "the map holds no label other than 0"
        return None, report
    if len(labels) == 1:
        report["decision"] = f"one structure (label {labels[0]}): the outer surface"
        return {"outer": labels[0]}, report
    allv = np.union1d(values, [0])
    c = _contacts(_slices_first(data, axis), allv)
    pos = {int(v): i for i, v in enumerate(allv)}
    border = c.sum(axis=2)                                   # (S, L) boundary edges
    enclosed: dict[tuple[int, int], float] = {}
    touching: dict[tuple[int, int], float] = {}
    for a in labels:
        ia = pos[a]
        present = border[:, ia] > 0
        for b in labels:
            if a == b:
                continue
            ib = pos[b]
            shared = present & (border[:, ib] > 0)
            if shared.sum() < max(1, SHARED_SLICES * present.sum()):
                enclosed[(a, b)] = 0.0
            else:
                frac = c[shared, ia, ib] / border[shared, ia]
                enclosed[(a, b)] = float(np.mean(frac >= ENCLOSED_FRACTION))
            touching[(a, b)] = float(c[:, ia, ib].sum() / max(border[:, ia].sum(), 1))
    report["enclosed"] = {f"{a} in {b}": round(v, 3) for (a, b), v in enclosed.items()}
    report["touching"] = {f"{a}-{b}": round(v, 3) for (a, b), v in touching.items()}
    ranked = sorted(enclosed.items(), key=lambda kv: -kv[1])
    (endo, myo), best = ranked[0]
    if best < ENCLOSED_SLICES:
        report["decision"] = (f"no label is enclosed by another on most slices (best: label "
                              f"{endo} inside {myo} on {best:.0%} of its slices)")
        return None, report
    rival = next(((a, b, v) for (a, b), v in ranked[1:] if a != endo and b != endo), None)
    if rival is not None and rival[2] >= ENCLOSED_SLICES and rival[2] > best - 0.2:
        report["decision"] = (f"two labels look enclosed: {endo} inside {myo} on {best:.0%} "
                              f"and {rival[0]} inside {rival[1]} on {rival[2]:.0%} of their "
                              "slices")
        return None, report
    mapping = {"endo": endo, "myo": myo}
    rest = [v for v in labels if v not in (endo, myo)]
    rv = [v for v in rest if touching[(v, myo)] >= TOUCH_FRACTION
          and enclosed[(v, myo)] < ENCLOSED_SLICES]
    if rv:
        mapping["rv"] = max(rv, key=lambda v: touching[(v, myo)] * voxels[v])
    report["unidentified"] = [v for v in rest if v not in mapping.values()]
    text = (f"label {endo} is enclosed by label {myo} on {best:.0%} of its slices: LV cavity "
            f"(endo) and myocardium (myo)")
    if "rv" in mapping:
        v = mapping["rv"]
        text += (f"; label {v} touches the myocardium on {touching[(v, myo)]:.0%} of its "
                 "boundary without being enclosed: RV")
    report["decision"] = text
    return mapping, report


def _found(report: dict[str, Any]) -> str:
    return ", ".join(f"{v} ({n:,} voxels)" for v, n in report["values"].items()) or "none"


def identify_labels(volume: Volume) -> LabelIdentification:
    """Which label value is the LV cavity, the myocardium, the RV - from the anatomy.

    Parameters
    ----------
    volume : Volume
        Integer label map, (z, y, x) or (t, z, y, x) (phases are pooled as more slices).
        Slices are the planes across the thickest voxel axis (axis 0 when isotropic).

    Returns
    -------
    LabelIdentification
        ``{"endo", "myo"[, "rv"]}`` or ``{"outer": v}`` when the map holds one label.

    Raises
    ------
    InputError
        The anatomy does not tell: no label is enclosed by another on most slices, or two
        are. The message lists the labels found (values, voxel counts) and the
        ``--labels`` values to try.
    """
    mapping, report = _anatomy(volume)
    if mapping is None:
        raise InputError(f"cannot tell which label is the LV cavity from the anatomy: "
                         f"{report['decision']}; the map holds labels {_found(report)}; pass "
                         f"{_TRY}")
    return LabelIdentification(mapping, report)


def check_labels(volume: Volume, mapping: dict[str, int], given: str = "the mapping"
                 ) -> dict[str, Any]:
    """Refuse a label mapping (a preset) that the anatomy of the map contradicts.

    Parameters
    ----------
    volume : Volume
        Integer label map.
    mapping : dict of str to int
        Names -> values as given (only ``endo``, ``myo`` and ``rv`` are checked).
    given : str
        How the mapping was given, for the message (e.g. ``"preset 'acdc'"``).

    Returns
    -------
    dict
        The anatomy report, with ``"agrees"``: True, or None when the anatomy cannot
        tell (the mapping is then taken as given).

    Raises
    ------
    InputError
        The anatomy shows another label as the LV cavity, the myocardium or the RV; the
        message says what it shows and which preset (or mapping) matches.
    """
    found, report = _anatomy(volume)
    if found is None or "outer" in found:
        return {**report, "agrees": None}
    wrong = [k for k in ("endo", "myo", "rv") if k in mapping and k in found
             and mapping[k] != found[k]]
    wrong += [k for k in ("endo", "myo", "rv") if k in mapping and k not in found
              and mapping[k] in found.values()]
    if not wrong:
        return {**report, "agrees": True}
    matches = [name for name, p in PRESETS.items()
               if all(p.get(k) == v for k, v in found.items())]
    hint = (f"labels={matches[0]!r} (--labels {matches[0]})" if matches else
            "--labels " + ",".join(f"{k}={v}" for k, v in found.items()))
    said = ", ".join(f"{k}={mapping[k]}" for k in wrong)
    raise InputError(f"{given} says {said}, but the anatomy shows {report['decision']} "
                     f"(labels found: {_found(report)}); the mapping that matches is {hint}")


# -- the structure's mask ---------------------------------------------------------------
# -- per-slice contours -------------------------------------------------------------------
def _polygon_area(rc: FloatArray) -> float:
    """Unsigned shoelace area of a closed (row, col) polygon, px^2."""
    r, c = rc[:, 0], rc[:, 1]
    return float(0.5 * abs(r @ np.roll(c, -1) - c @ np.roll(r, -1)))


def _outline(piece: np.ndarray) -> FloatArray:
    """Marching-squares outline (row, col) of a filled 2-D piece at 0.5, without repeat."""
    from skimage.measure import find_contours

    cs = find_contours(np.pad(piece.astype(np.float32), 1), 0.5)
    c = max(cs, key=_polygon_area) - 1.0
    return np.asarray(c[:-1] if np.allclose(c[0], c[-1]) else c)


def _resample(rc: FloatArray, n: int) -> FloatArray:
    """``n`` points equally spaced in arc length along a closed polygon."""
    closed = np.vstack([rc, rc[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], n, endpoint=False)
    return np.column_stack([np.interp(t, s, closed[:, 0]), np.interp(t, s, closed[:, 1])])


def _plane_normal(volume: Volume, axis: int) -> FloatArray:
    """Unit normal of the planes across array axis ``axis``, pointing along that axis."""
    cols = volume.affine[:3, :3]                 # columns: x (col), y (row), z (slice) index
    k = 2 - axis                                  # affine column of the slice axis
    a, b = [cols[:, i] for i in range(3) if i != k]
    n = np.cross(a, b)
    n = n / np.linalg.norm(n)
    return np.asarray(n if n @ cols[:, k] > 0 else -n)


def extract_label_slices(label_volume: Volume, target: Target = "endo", *,
                         labels: list[str] | list[int] | None = None, n_angles: int = 25,
                         axis: Literal["auto", "z"] | AxisFrame = "auto",
                         min_pixels: int = 2) -> ContourStack:
    """Contours of one structure on every native slice of a label map.

    Parameters
    ----------
    label_volume : Volume
        3-D label map (integers, ``labels`` naming them) or a fractional mask in [0, 1].
        Slices are the planes across its thickest voxel axis (any of the three).
    target : {"outer", "endo", "epi"}
        As in :func:`label_fraction`. The epicardium is the outline of cavity and
        myocardium together, holes filled: where the myocardial ring is open (the LV
        outflow tract of the basal slice) it runs along the cavity.
    labels : list of str or int, optional
        Label names or values that make the structure.
    n_angles : int
        Points per contour, equally spaced in arc length from the point nearest to
        ``frame.reference`` (at least 3).
    axis : "auto", "z" or AxisFrame
        ``"auto"``/``"z"``: the slice normal, oriented apex -> base so that the contour
        areas grow towards the base (a least-squares slope of area over height); origin
        on the apical slice plane at the area-weighted mean centroid of the contours. A
        frame is used as given (its axis must be parallel to the slice normal).
    min_pixels : int
        A slice whose largest piece has fewer pixels is left out (noise), and recorded.

    Returns
    -------
    ContourStack
        Scattered contours (``grid=None``), slice 0 the apical one. ``meta``:
        ``method="slices"``, ``heights_mm`` (each slice's height along ``frame.axis``
        from ``frame.origin``), ``slice_spacing_mm``, ``slice_areas_mm2`` (polygon area
        of the full-resolution contour, mm^2), ``slab_volume_ml`` (sum of area x
        spacing), ``voxel_volume_ml`` (structure voxels x voxel volume, before any
        selection), ``components_removed_ml`` (outside the largest 3-D component),
        ``dropped_slices`` (``{"height_mm", "reason"}``), ``dropped_pieces``
        (``{"height_mm", "pixels", "area_mm2"}`` of smaller pieces on kept slices),
        ``holes_filled_mm2`` per slice, ``empty_slices_mm`` (gaps between contoured
        slices), ``frame``, and the label identification when the volume has one. A fit
        closes the stack by the rule of every sparse stack
        (:meth:`~heartspline.geometry.ContourStack.sparse_ends`).

    Raises
    ------
    InputError
        A 4-D volume, a frame not parallel to the slice normal, fewer than 2 slices with
        the structure, ``n_angles < 3``.
    """
    if label_volume.data.ndim != 3:
        raise InputError(f"label contours need a 3-D map; got shape {label_volume.data.shape}."
                         " Pick one cine phase first with volume.phase(t)")
    if n_angles < 3:
        raise InputError(f"n_angles must be at least 3 points per contour; got {n_angles}")
    frac = label_fraction(label_volume, target, labels)
    full = frac >= 0.5
    voxel_ml = float(np.prod(label_volume.spacing)) / 1000.0
    if not full.any():
        raise InputError(f"the label map holds no voxel of {target!r}; check labels=")
    mask = select_component(full)
    ax = _thick_axis(label_volume.spacing)
    m3 = np.moveaxis(mask, ax, 0)
    normal = _plane_normal(label_volume, ax)
    # the in-plane pixel area is |a x b| of the in-plane index steps (sheared grids too)
    cols = label_volume.affine[:3, :3]
    inplane = [cols[:, 2 - i] for i in range(3) if i != ax]
    px_area = float(np.linalg.norm(np.cross(inplane[0], inplane[1])))

    def world(k: int, rc: FloatArray) -> FloatArray:
        idx = np.empty((len(rc), 3))
        idx[:, ax] = k
        others = [i for i in range(3) if i != ax]
        idx[:, others[0]], idx[:, others[1]] = rc[:, 0], rc[:, 1]
        return label_volume.index_to_world(idx)

    height0 = float(label_volume.index_to_world(np.zeros(3)) @ normal)
    step = float(abs(cols[:, 2 - ax] @ normal))
    recs: list[dict[str, Any]] = []
    dropped: list[dict[str, Any]] = []
    pieces: list[dict[str, Any]] = []
    for k in np.flatnonzero(m3.reshape(len(m3), -1).any(axis=1)):
        h = height0 + step * float(k)
        lab, n = ndimage.label(m3[k])
        sizes = np.bincount(lab.ravel())[1:]
        big = int(np.argmax(sizes)) + 1
        pieces += [{"height_mm": h, "pixels": int(sizes[i]), "area_mm2": float(sizes[i]) *
                    px_area} for i in range(n) if i + 1 != big]
        if sizes[big - 1] < min_pixels:
            dropped.append({"height_mm": h, "reason": f"{int(sizes[big - 1])} pixel(s), "
                            f"fewer than min_pixels={min_pixels} (noise)"})
            continue
        piece = ndimage.binary_fill_holes(lab == big)
        rc = _outline(piece)
        recs.append({"k": int(k), "h": h, "rc": rc, "area": _polygon_area(rc) * px_area,
                     "holes": float(piece.sum() - sizes[big - 1]) * px_area,
                     "centroid": world(int(k), rc).mean(axis=0)})
    if len(recs) < 2:
        raise InputError(f"the structure {target!r} has contours on {len(recs)} slice(s); a "
                         "surface needs at least 2; check the labels and min_pixels")
    hs = np.array([r["h"] for r in recs])
    areas = np.array([r["area"] for r in recs])
    if isinstance(axis, AxisFrame):
        if abs(float(axis.axis @ normal)) < 1 - 1e-6:
            raise InputError("per-slice contours need the long axis along the slice normal "
                             f"{np.round(normal, 4).tolist()}; the frame given has axis "
                             f"{np.round(axis.axis, 4).tolist()}; use method='rays' for a "
                             "tilted axis")
        frame = axis
    elif axis in ("auto", "z"):
        sense = 1.0 if np.polyfit(hs, areas, 1)[0] >= 0 else -1.0
        apex = recs[int(np.argmin(sense * hs))]
        centre = (areas[:, None] * np.array([r["centroid"] for r in recs])).sum(0) / areas.sum()
        origin = centre + ((apex["h"] - centre @ normal) * normal)
        frame = AxisFrame(origin=origin, axis=sense * normal)
    else:
        raise InputError(f"axis must be 'auto', 'z' or an AxisFrame; got {axis!r}")
    local_h = np.array([float((world(r["k"], r["rc"][:1])[0] - frame.origin) @ frame.axis)
                        for r in recs])
    order = np.argsort(local_h)
    pts, idx = [], []
    for j, i in enumerate(order):
        r = recs[i]
        xyz = world(r["k"], r["rc"])
        ang = frame.to_local(xyz)
        first = int(np.argmin(np.abs(np.arctan2(ang[:, 1], ang[:, 0]))))
        sampled = _resample(np.roll(r["rc"], -first, axis=0), n_angles)
        pts.append(world(r["k"], sampled))
        idx.append(np.full(n_angles, j))
    heights = local_h[order]
    sign = float(frame.axis @ normal)
    ks = np.array([recs[i]["k"] for i in order])
    span = np.arange(ks.min(), ks.max() + 1)
    empty = [float((height0 + step * float(k) - frame.origin @ normal) * sign) for k in span
             if k not in set(ks.tolist())]
    for d in dropped + pieces:
        d["height_mm"] = float((d["height_mm"] - frame.origin @ normal) * sign)
    meta: dict[str, Any] = {
        "source": label_volume.meta.get("source"), "target": target, "from_labels": True,
        "method": "slices", "labels": labels,
        "label_map": dict(label_volume.labels) if label_volume.labels else None,
        "n_angles": int(n_angles), "slice_axis": ax, "native": True,
        "heights_mm": heights.tolist(), "slice_spacing_mm": step,
        "slice_areas_mm2": areas[order].tolist(),
        "slab_volume_ml": float(areas.sum() * step / 1000.0),
        "voxel_volume_ml": float(np.count_nonzero(full) * voxel_ml),
        "components_removed_ml": float((np.count_nonzero(full) - np.count_nonzero(mask))
                                       * voxel_ml),
        "dropped_slices": dropped, "dropped_slices_mm": [d["height_mm"] for d in dropped],
        "dropped_pieces": pieces, "n_dropped_rays": 0,
        "holes_filled_mm2": [recs[i]["holes"] for i in order],
        "empty_slices_mm": empty,
        "contour": "marching squares at 0.5 of the filled pixel mask (area = pixels - 0.5)",
        "frame": frame.to_dict(),
    }
    if "label_identification" in label_volume.meta:
        meta["label_identification"] = label_volume.meta["label_identification"]
    return ContourStack(points=np.concatenate(pts), slice_index=np.concatenate(idx),
                        frame=frame, grid=None, label=target, meta=meta)


# -- the entry points -----------------------------------------------------------------------
def extract_labels(label_volume: Volume, target: Target = "endo", *,
                   labels: list[str] | list[int] | None = None, n_angles: int = 25,
                   n_slices: int | None = None, axis: Any = "auto",
                   method: Literal["auto", "slices", "rays"] = "auto",
                   slice_step_mm: float | None = None, end_margin_mm: float | None = None,
                   crossing: Literal["first", "last"] = "first", remove_noise: bool = True,
                   noise_k: float = 4.0, noise_min_mm: float = 1.0, noise_size: int = 3,
                   min_pixels: int = 2) -> ContourStack:
    """Surface points of one structure of a label map or a partial-volume mask.

    Parameters
    ----------
    label_volume : Volume
        3-D label map (integers, ``labels`` naming them) or a fractional mask in [0, 1].
    target : {"outer", "endo", "epi"}
        See :func:`label_fraction`.
    labels : list of str or int, optional
        Label names or values that make the structure.
    n_angles : int
        Rays per slice (rays) or points per contour (slices).
    method : {"auto", "slices", "rays"}
        ``"slices"``: contours on every native slice (:func:`extract_label_slices`);
        ``"rays"``: rays from a fitted long axis
        (:func:`~heartspline.imaging.extract.extract_label_rays`). ``"auto"``: slices
        for a map with one thick axis (:func:`is_sparse`) unless a resampled grid
        (``n_slices``, ``slice_step_mm``) or a frame that is not along the slice normal
        is asked for; rays otherwise.
    n_slices, axis, slice_step_mm, end_margin_mm, crossing, remove_noise, noise_k, \
noise_min_mm, noise_size
        As in :func:`~heartspline.imaging.extract.extract_label_rays` (``axis`` may be
        ``"auto"``, ``"z"`` or an AxisFrame for slices).
    min_pixels : int
        Slices: smallest piece kept (see :func:`extract_label_slices`).

    Returns
    -------
    ContourStack
        ``meta["method"]`` says which method made it.
    """
    if target not in ("outer", "endo", "epi"):
        raise InputError(f"target must be one of ('outer', 'endo', 'epi'); got {target!r}")
    if method not in ("auto", "slices", "rays"):
        raise InputError(f"method must be 'auto', 'slices' or 'rays'; got {method!r}")
    if method == "auto":
        along = not isinstance(axis, AxisFrame) or abs(float(
            axis.axis @ _plane_normal(label_volume, _thick_axis(label_volume.spacing)))) \
            > 1 - 1e-6
        slices_ok = (isinstance(axis, AxisFrame) or axis in ("auto", "z")) and along
        method = ("slices" if is_sparse(label_volume) and slices_ok and n_slices is None
                  and slice_step_mm is None else "rays")
    if method == "slices":
        return extract_label_slices(label_volume, target, labels=labels, n_angles=n_angles,
                                    axis=axis, min_pixels=min_pixels)
    return extract_label_rays(label_volume, target, labels=labels, n_angles=n_angles,
                              n_slices=n_slices, axis=axis, slice_step_mm=slice_step_mm,
                              end_margin_mm=end_margin_mm, crossing=crossing,
                              remove_noise=remove_noise, noise_k=noise_k,
                              noise_min_mm=noise_min_mm, noise_size=noise_size)


def extract_label_structures(volume: Volume, *, n_angles: int = 48,
                             method: Literal["auto", "slices", "rays"] = "auto",
                             ) -> dict[str, ContourStack]:
    """Every surface a label map describes, with no options: LV walls or one outer surface.

    Parameters
    ----------
    volume : Volume
        3-D label map. Without ``labels`` (an integer image) the labels are identified
        from the anatomy (:func:`identify_labels`); with them they are checked against it
        (:func:`check_labels`).
    n_angles : int
        Points per contour (slices) or rays per slice (rays).
    method : {"auto", "slices", "rays"}
        See :func:`extract_labels`.

    Returns
    -------
    dict of str to ContourStack
        ``{"endo": ..., "epi": ...}`` for an LV map (the endocardium in the epicardium's
        frame), ``{"endo": ...}`` for a cavity-only map named so, ``{"outer": ...}`` for a
        single-structure mask. Each stack's ``meta["label_identification"]`` holds the
        mapping and the evidence.

    Raises
    ------
    InputError
        A 4-D map, labels that the anatomy cannot tell apart or contradicts, a map that
        names neither ``endo`` nor ``outer``.
    """
    if volume.data.ndim != 3:
        raise InputError(f"label contours need a 3-D map; got shape {volume.data.shape}. "
                         "Pick one cine phase first with volume.phase(t)")
    if volume.labels is None:
        found = identify_labels(volume)
        volume = Volume(volume.data, volume.affine, labels=found.mapping,
                        meta={**volume.meta, "label_identification": {
                            "mapping": found.mapping, "from": "anatomy", **found.report}})
    elif "label_identification" not in volume.meta:
        report = check_labels(volume, volume.labels)
        volume = Volume(volume.data, volume.affine, labels=volume.labels,
                        meta={**volume.meta, "label_identification": {
                            "mapping": dict(volume.labels), "from": "given", **report}})
    names = volume.labels or {}
    kw: dict[str, Any] = {"n_angles": n_angles, "method": method}
    if "endo" in names and "myo" in names and np.any(np.asarray(volume.data) == names["myo"]):
        epi = extract_labels(volume, "epi", **kw)
        same = epi.frame if epi.meta.get("method") == "slices" else "auto"
        return {"endo": extract_labels(volume, "endo", axis=same, **kw), "epi": epi}
    if "endo" in names:  # (a cine map's phase may hold the cavity without its wall)
        return {"endo": extract_labels(volume, "endo", **kw)}
    if "outer" in names or len(names) == 1:
        return {"outer": extract_labels(volume, "outer", **kw)}
    raise InputError(f"the label map names {sorted(names)}; expected an LV map (endo and "
                     "myo), a cavity (endo) or one structure; pass labels= naming them")
