r"""A model's interior on an image grid, and label maps for 3D Slicer and ITK-SNAP.

Method: exact scan conversion of the model's watertight mesh along the grid's column
axis, in the grid's own index space. Voxel indices are an affine image of world space,
so the mesh vertices are mapped once through the inverse of the Volume's affine (any
orientation, anisotropic or sheared grids alike) and every test happens on the integer
lattice of voxel centres. For each row (slice k, row j) the ray along the column axis
crosses the closed mesh an even number of times; a voxel centre is inside when an odd
number of crossings lie before it (Jordan parity). Triangles are projected onto the
(k, j) plane, the lattice points inside each projection are enumerated from its bounding
box, the crossing column comes from barycentric interpolation, and a cumulative sum of
crossing counts along the column gives the parity of every voxel at once - no loop over
voxels or points, no spatial index (trimesh's ``contains`` needs rtree or embree, which
are not dependencies here, and costs a ray query per voxel).

A lattice point exactly on a shared edge of two triangles is claimed by exactly one of
them (a top-left rule on an edge function computed the same way, bit for bit, for both
triangles), so a ray that passes through an edge or a vertex is counted once, and one
that grazes a silhouette edge twice or never; parity survives both.

The mesh is the model's own :meth:`~heartspline.models.ModelBase.mesh` with the base
cap, sampled so that its edges are no longer than a (sub-)voxel; its chordal error,
:math:`h^2 / (8 R)` for edge length h and curvature radius R, is then far below a voxel.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import InputError
from heartspline.imaging.volume import Volume
from heartspline.models import SurfaceModel

if TYPE_CHECKING:
    from heartspline.io.contours import SunnybrookCase

__all__ = ["auto_resolution", "contours_to_labelmap", "rasterize", "rasterize_mesh",
           "write_labelmap"]

_CHUNK = 2_000_000  # (triangle, lattice point) candidates handled at once
_RES_LIMITS = ((32, 4096), (16, 2048))


def auto_resolution(model: SurfaceModel, edge_mm: float) -> tuple[int, int]:
    """Mesh resolution (around, along) whose edges are at most about ``edge_mm``.

    Parameters
    ----------
    model : SurfaceModel
    edge_mm : float
        Target edge length, mm (positive).

    Returns
    -------
    (int, int)
        Samples around (u) and along (v): the longest ring and the longest meridian of
        a 64 x 32 probe grid divided by ``edge_mm``, within (32..4096, 16..2048).
    """
    if not edge_mm > 0:
        raise InputError(f"edge length must be positive; got {edge_mm}")
    grid = model.evaluate_grid(np.arange(64) / 64, np.linspace(0.0, 1.0, 32))
    ring = np.linalg.norm(grid - np.roll(grid, 1, axis=0), axis=2).sum(axis=0).max()
    meridian = np.linalg.norm(np.diff(grid, axis=1), axis=2).sum(axis=1).max()
    (lo_u, hi_u), (lo_v, hi_v) = _RES_LIMITS
    mu = int(np.clip(math.ceil(ring / edge_mm), lo_u, hi_u))
    mv = int(np.clip(math.ceil(meridian / edge_mm), lo_v, hi_v))
    return mu, mv


def _lattice_candidates(p2: FloatArray, lo: IntArray, hi: IntArray
                        ) -> tuple[IntArray, IntArray, IntArray]:
    """Every (triangle, k, j) whose integer (k, j) lies in the triangle's 2-D bounding box."""
    kmin = np.maximum(np.ceil(p2[:, :, 0].min(axis=1)).astype(np.int64), lo[0])
    kmax = np.minimum(np.floor(p2[:, :, 0].max(axis=1)).astype(np.int64), hi[0])
    jmin = np.maximum(np.ceil(p2[:, :, 1].min(axis=1)).astype(np.int64), lo[1])
    jmax = np.minimum(np.floor(p2[:, :, 1].max(axis=1)).astype(np.int64), hi[1])
    nk = np.clip(kmax - kmin + 1, 0, None)
    nj = np.clip(jmax - jmin + 1, 0, None)
    count = nk * nj
    tri = np.repeat(np.arange(len(p2)), count)
    start = np.cumsum(count) - count
    local = np.arange(int(count.sum())) - np.repeat(start, count)
    njr = np.repeat(nj, count)
    return tri, np.repeat(kmin, count) + local // njr, np.repeat(jmin, count) + local % njr


def _crossings(tris: FloatArray, k: IntArray, j: IntArray) -> tuple[FloatArray, np.ndarray]:
    """Column of the crossing of ray (k, j) with each candidate triangle, and a hit flag.

    ``tris`` is (N, 3, 3) in index space (k, j, i) per vertex, one row per candidate.
    """
    pk, pj = k.astype(float), j.astype(float)
    area = ((tris[:, 1, 0] - tris[:, 0, 0]) * (tris[:, 2, 1] - tris[:, 0, 1])
            - (tris[:, 1, 1] - tris[:, 0, 1]) * (tris[:, 2, 0] - tris[:, 0, 0]))
    sign = np.sign(area)
    hit = sign != 0
    weights = []
    for a, b in ((1, 2), (2, 0), (0, 1)):  # edge opposite vertex 0, 1, 2
        pa, pb = tris[:, a, :2], tris[:, b, :2]
        swap = (pa[:, 0] > pb[:, 0]) | ((pa[:, 0] == pb[:, 0]) & (pa[:, 1] > pb[:, 1]))
        lo_pt = np.where(swap[:, None], pb, pa)
        hi_pt = np.where(swap[:, None], pa, pb)
        w_canon = ((hi_pt[:, 0] - lo_pt[:, 0]) * (pj - lo_pt[:, 1])
                   - (hi_pt[:, 1] - lo_pt[:, 1]) * (pk - lo_pt[:, 0]))
        w = np.where(swap, -w_canon, w_canon) * sign  # > 0 inside, for either winding
        dk = (pb[:, 0] - pa[:, 0]) * sign
        dj = (pb[:, 1] - pa[:, 1]) * sign
        top_left = (dk < 0) | ((dk == 0) & (dj > 0))
        hit &= (w > 0) | ((w == 0) & top_left)
        weights.append(w)
    w0, w1, w2 = weights
    total = np.where(hit, w0 + w1 + w2, 1.0)
    col = (w0 * tris[:, 0, 2] + w1 * tris[:, 1, 2] + w2 * tris[:, 2, 2]) / total
    return col, hit


def rasterize_mesh(vertices: FloatArray, faces: IntArray, like: Volume, *,
                   supersample: int = 1) -> np.ndarray:
    """Interior of a closed, consistently oriented triangle mesh on a Volume's grid.

    Parameters
    ----------
    vertices : ndarray, shape (V, 3)
        World mm, in the same frame as ``like.affine``.
    faces : ndarray of int, shape (F, 3)
        Watertight (every edge shared by two faces); orientation does not matter.
    like : Volume
        Grid to fill: its spatial shape (z, y, x) and affine. Its data are not read.
    supersample : int
        Sub-voxel samples per axis; the result is then the inside fraction of s^3
        regularly placed samples per voxel.

    Returns
    -------
    ndarray, shape like.shape
        bool for ``supersample == 1`` (is the voxel centre inside), else float32 in [0, 1].
    """
    s = int(supersample)
    if s < 1 or s != supersample:
        raise InputError(f"supersample must be a positive integer; got {supersample}")
    shape = np.array(like.shape)
    coarse = like.world_to_index(vertices)  # (V, 3) fractional (k, j, i)
    lo_c = np.maximum(np.floor(coarse.min(axis=0)).astype(np.int64), 0)
    hi_c = np.minimum(np.ceil(coarse.max(axis=0)).astype(np.int64), shape - 1)
    out_dtype = np.bool_ if s == 1 else np.float32
    out: np.ndarray = np.zeros(like.shape, dtype=out_dtype)
    if np.any(hi_c < lo_c):
        return out  # the mesh lies outside the grid
    lo, hi = lo_c * s, (hi_c + 1) * s - 1  # fine-lattice bounds of the crop
    fine = s * coarse + (s - 1) / 2.0  # sub-voxel centres sit on the integer lattice
    tris = fine[faces]  # (F, 3, 3)
    n_k, n_j, n_i = (hi - lo + 1).tolist()
    flips = np.zeros(n_k * n_j * (n_i + 1), dtype=np.int64)
    tri, kk, jj = _lattice_candidates(tris[:, :, :2], lo[:2], hi[:2])
    for a in range(0, len(tri), _CHUNK):
        t, k, j = tri[a:a + _CHUNK], kk[a:a + _CHUNK], jj[a:a + _CHUNK]
        col, hit = _crossings(tris[t], k, j)
        first = np.clip(np.floor(col[hit]).astype(np.int64) + 1 - lo[2], 0, n_i)
        flat = ((k[hit] - lo[0]) * n_j + (j[hit] - lo[1])) * (n_i + 1) + first
        flips += np.bincount(flat, minlength=len(flips))
    parity = np.cumsum(flips.reshape(n_k, n_j, n_i + 1), axis=2)[:, :, :n_i] % 2 == 1
    region = tuple(slice(int(a), int(b) + 1) for a, b in zip(lo_c, hi_c, strict=True))
    if s == 1:
        out[region] = parity
    else:
        ck, cj, ci = (hi_c - lo_c + 1).tolist()
        out[region] = parity.reshape(ck, s, cj, s, ci, s).mean(axis=(1, 3, 5))
    return out


def rasterize(model: SurfaceModel, like: Volume, *, supersample: int = 1,
              res: tuple[int, int] | None = None) -> np.ndarray:
    """Rasterise the interior of a closed model on the grid of a Volume.

    Parameters
    ----------
    model : SurfaceModel
        A closed model (apex pole, base capped by its plane fan) in the world frame of
        ``like`` (the frame the model was fitted in).
    like : Volume
        Grid to fill: spatial shape (z, y, x) and voxel -> world affine, any orientation.
    supersample : int
        Sub-voxel samples per axis (1 = voxel centres only).
    res : (int, int), optional
        Mesh resolution; default :func:`auto_resolution` with edges of one (sub-)voxel.

    Returns
    -------
    ndarray, shape like.shape (z, y, x)
        bool (voxel centre inside) when ``supersample == 1``; else float32 inside
        fraction in [0, 1]. ``mask.sum() * prod(like.spacing)`` is a volume in mm^3.

    Raises
    ------
    InputError
        The model is open (``closed=False``): it has no interior.
    """
    if not model.closed:
        raise InputError("an open model (closed=False) has no interior to rasterise; fit a "
                         "closed model")
    if res is None:
        res = auto_resolution(model, min(like.spacing) / int(max(supersample, 1)))
    vertices, faces = model.mesh(res)
    return rasterize_mesh(vertices, faces, like, supersample=supersample)


def write_labelmap(models: Mapping[int, SurfaceModel] | Sequence[SurfaceModel], like: Volume,
                   path: str | os.PathLike[str], *, supersample: int = 1,
                   names: Mapping[int, str] | None = None) -> Path:
    """Write models as one NIfTI label map on the grid of ``like``.

    Models are painted in the given order, each over the ones before, so
    ``{2: epi, 3: endo}`` gives myocardium (epi minus endo) = 2 and cavity = 3,
    background 0.

    Parameters
    ----------
    models : mapping of int to SurfaceModel, or sequence of SurfaceModel
        Label value -> model, in painting order; a sequence gets labels 1, 2, 3...
    like : Volume
        Target grid (shape and affine); its ``meta["world_frame"]`` (``"LPS"`` for
        DICOM input) tells :func:`~heartspline.imaging.writers.write_nifti` to turn
        the affine to RAS.
    path : str or path-like
        ``.nii`` or ``.nii.gz``.
    supersample : int
        With s > 1 a voxel takes a label when at least half of its s^3 samples are
        inside that model.
    names : mapping of int to str, optional
        Structure names stored in the Volume's ``labels`` (e.g. ``{2: "myo"}``).

    Returns
    -------
    Path
        The file written (uint8 for labels up to 255, else uint16).
    """
    from heartspline.imaging.writers import write_nifti

    items = (list(models.items()) if isinstance(models, Mapping)
             else list(enumerate(models, start=1)))
    if not items:
        raise InputError("write_labelmap needs at least one model")
    values = [int(v) for v, _ in items]
    if min(values) < 1 or max(values) > 65535:
        raise InputError(f"label values must be in 1..65535 (0 is background); got {values}")
    dtype = np.uint8 if max(values) <= 255 else np.uint16
    labels = np.zeros(like.shape, dtype=dtype)
    for value, model in items:
        inside = rasterize(model, like, supersample=supersample)
        labels[inside >= 0.5 if supersample > 1 else inside] = value
    meta = {"world_frame": like.meta["world_frame"]} if "world_frame" in like.meta else {}
    named = {name: int(v) for v, name in (names or {}).items()}
    return write_nifti(Volume(labels, like.affine, labels=named or None, meta=meta),
                       Path(path))


#: Label values of the conventions :func:`contours_to_labelmap` writes.
CONVENTIONS: dict[str, dict[str, int]] = {"acdc": {"myo": 2, "endo": 3},
                                          "ukbb": {"endo": 1, "myo": 2}}


def contours_to_labelmap(case: SunnybrookCase, phase: int, convention: str = "acdc"
                         ) -> Volume:
    """Expert contours of one phase painted onto their own DICOM grid as a label map.

    A pixel belongs to a contour when its centre lies inside the polygon
    (:func:`skimage.draw.polygon`, pixel coordinates of the image the contour was drawn
    on). The cavity is inside the endocardium; the myocardium is inside the epicardium
    and not in the cavity (only where the phase has epicardial contours: Sunnybrook
    draws them at end-diastole only).

    Parameters
    ----------
    case : SunnybrookCase
        From :func:`heartspline.io.contours.read_sunnybrook`.
    phase : int
        0-based cine phase with endocardial contours (``case.phases("endo")``).
    convention : {"acdc", "ukbb"}
        Label values: ACDC myo=2, endo=3; UK Biobank endo=1, myo=2 (no RV is drawn).

    Returns
    -------
    Volume
        uint8 (z, y, x) on the case's grid (its affine, patient LPS mm,
        ``meta["world_frame"] = "LPS"``), ``labels`` the convention's values of the
        structures present, ``meta["contour_slices"]`` the slices with contours per kind.
    """
    from skimage.draw import polygon

    if convention not in CONVENTIONS:
        raise InputError(f"convention must be one of {sorted(CONVENTIONS)}; got "
                         f"{convention!r}")
    if (phase, "endo") not in case.contours:
        raise InputError(f"phase {phase} has no endocardial contours; phases with them: "
                         f"{case.phases('endo')}")
    values = CONVENTIONS[convention]
    grid = case.volume.phase(phase)
    shape = grid.shape
    fills: dict[str, np.ndarray] = {}
    slices: dict[str, list[int]] = {}
    for kind in ("epi", "endo"):
        inside = np.zeros(shape, dtype=bool)
        for z, poly in case.contours.get((phase, kind), []):
            idx = grid.world_to_index(poly)
            rr, cc = polygon(idx[:, 1], idx[:, 2], shape[1:])
            inside[z, rr, cc] = True
            slices.setdefault(kind, []).append(int(z))
        fills[kind] = inside
    data = np.zeros(shape, dtype=np.uint8)
    data[fills["epi"]] = values["myo"]
    data[fills["endo"]] = values["endo"]
    present = {k: v for k, v in values.items() if np.any(data == v)}
    meta = {"source": case.volume.meta.get("source"), "world_frame": "LPS",
            "phase": int(phase), "convention": convention, "contour_slices": slices,
            "from": "expert contours, pixel centres inside the polygons"}
    return Volume(data, grid.affine, labels=present, meta=meta)
