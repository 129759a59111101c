r"""AHA 17-segment analysis of fitted endocardial and epicardial models.

:mod:`heartspline.analysis.regional` holds the geometry that needs no model (segment
numbers, bull's-eye means, ray-cast thickness); here it is applied to two fitted
:class:`~heartspline.models.ModelBase` surfaces:

Segments
    Every endocardial point is placed in the endocardial model's frame: ``theta`` is its
    frame angle (eq. 5) and its height fraction is
    :math:`h = (z' - z'_{apex}) / (z'_{base} - z'_{apex})`, 0 at the model's apex pole
    and 1 at its base ring (the mean z' of the v = 1 ring), clipped to [0, 1].
    :func:`~heartspline.analysis.regional.aha_segment` numbers it. Segment 17 is the
    apical cap of the cavity surface, ``h < apex_fraction`` (default 0.1): its
    thickness is the apical wall beyond the end of the cavity.

Wall thickness
    From each endocardial sample :math:`P` along the endocardium's outward unit normal to
    the epicardial surface: :func:`~heartspline.analysis.regional.wall_thickness_mm` on a
    triangle mesh of the epicardium *without* its base cap (so that a ray leaving
    through the open base counts as a miss, not as the valve plane) finds the crossing,
    and Newton on the epicardial spline refines it to the surface itself. Per segment the
    mean is area-weighted (the weight of a sample is the endocardial area element
    :math:`|S_u \times S_v| \, du \, dv` of its cell); min and max are over the samples.

Segment volumes
    The cavity is split by the divergence theorem with the field
    :math:`F = \tfrac12 (x', y', 0)` (local frame), whose divergence is 1 and which is
    the radial vector from the long axis halved:

    .. math:: V = \oint F \cdot n \, dA
              = \int\!\!\int F(S) \cdot (S_u \times S_v) \, du \, dv + \text{cap}.

    On a surface that is star-shaped about the axis the flux through a patch equals the
    volume of the wedge between the axis and the patch, so a segment's share is
    :math:`\int\!\!\int r^2 / 2 \, d\theta \, dz` over its angles and heights — the
    cavity sector behind the segment, for every model kind (Cartesian ones included).
    The base cap (the cone from the ring's centroid, flat for a planar ring) carries
    :math:`F \cdot n = 0` when it is perpendicular to the axis; whatever it does carry
    goes to the basal segment of its ring point's angle, so the 17 volumes sum to the
    whole closed-surface integral. Quadrature: Gauss-Legendre on every knot span cut
    cut at the sector borders (see :func:`segment_volumes_ml`); each node goes to the
    segment of its point, so the sum is the total to rounding.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from heartspline._typing import FloatArray, IntArray
from heartspline.analysis.measure import model_volume_ml
from heartspline.analysis.regional import SEGMENT_NAMES, aha_segment, wall_thickness_mm
from heartspline.errors import InputError
from heartspline.geometry import AxisFrame, theta_of
from heartspline.models import ModelBase
from heartspline.models.base import grid_mesh
from heartspline.spline.curve import gauss_nodes

__all__ = ["regional_analysis", "segment_volumes_ml", "segments_of_points"]

TWO_PI = 2.0 * np.pi


def _closed(model: ModelBase, name: str) -> None:
    if not model.closed:
        raise InputError(f"the {name} model is open (the paper's surface); regional analysis "
                         "needs closed models (apex pole, base ring): refit with closed=True")


def _heights(model: ModelBase) -> tuple[float, float]:
    """Local z' of the model's apex pole and of its base ring (mean of 256 samples), mm."""
    f = model.frame
    apex = f.to_local(model.evaluate([0.0], [0.0]))[0, 2]
    u = np.arange(256) / 256.0
    base = float(f.to_local(model.evaluate(u, np.ones_like(u)))[:, 2].mean())
    if not base > apex:
        raise InputError(f"the model's base ring (z' = {base:.2f} mm) is not above its apex "
                         f"(z' = {apex:.2f} mm) along the frame axis; the frame must point "
                         "apex -> base")
    return float(apex), base


def segments_of_points(points: FloatArray, frame: AxisFrame, z_apex: float, z_base: float,
                       *, theta_rv_insertion: float = 0.0,
                       apex_fraction: float = 0.1) -> IntArray:
    """AHA segment of world points by their frame angle and height fraction.

    Parameters
    ----------
    points : ndarray, shape (N, 3)
        World mm.
    frame : AxisFrame
        Long-axis frame, axis apex -> base.
    z_apex, z_base : float
        Local z' of the apex and of the base plane, mm (``z_base > z_apex``).
    theta_rv_insertion, apex_fraction : float
        As in :func:`~heartspline.analysis.regional.aha_segment`.

    Returns
    -------
    ndarray of int, shape (N,)
        Segments 1..17; heights outside [z_apex, z_base] are clipped to the ends.
    """
    local = frame.to_local(points)
    h = np.clip((local[:, 2] - z_apex) / (z_base - z_apex), 0.0, 1.0)
    return aha_segment(theta_of(local[:, 0], local[:, 1]), h,
                       theta_rv_insertion=theta_rv_insertion, apex_fraction=apex_fraction)


def _radial_field(x: FloatArray, frame: AxisFrame) -> FloatArray:
    """F = (X - its foot on the axis) / 2, world (N, 3); div F = 1."""
    d = x - frame.origin
    return 0.5 * (d - np.outer(d @ frame.axis, frame.axis))


def _border_angles(theta_rv_insertion: float) -> FloatArray:
    """Frame angles of every sector border of the 6- and the 4-sector rings, [0, 2 pi)."""
    six = theta_rv_insertion - np.arange(6) * np.pi / 3.0
    four = theta_rv_insertion - np.pi / 12.0 - np.arange(4) * np.pi / 2.0
    return np.asarray(np.sort(np.mod(np.concatenate([six, four]), TWO_PI)))


def _row_theta(model: ModelBase, u: FloatArray, v: FloatArray) -> FloatArray:
    """Frame angle of the model at scattered (u, v), [0, 2 pi)."""
    q = model.frame.to_local(model.evaluate(u, v))
    return np.asarray(theta_of(q[:, 0], q[:, 1]))


def _crossings(model: ModelBase, rows: FloatArray, borders: FloatArray,
               n_table: int = 512, n_iter: int = 30) -> FloatArray:
    """Return the u at which theta(u, v) reaches each border angle per row v, shape (R, B).

    theta grows by one turn along u (star-shaped model, u counter-clockwise), so each
    border is crossed once: bracketed on a table of ``n_table`` samples, then refined
    by bisection on the model itself (2^-30 of a table cell).
    """
    ut = np.arange(n_table + 1) / n_table
    uu, vv = np.meshgrid(ut, rows, indexing="ij")
    th = _row_theta(model, uu.ravel(), vv.ravel()).reshape(n_table + 1, len(rows)).T
    th = np.unwrap(th, axis=1)
    if np.any(np.diff(th, axis=1) <= 0.0):
        raise InputError("the model's angle does not increase monotonically around its axis "
                         "(a fold, or a frame off the cavity): segments cannot be cut")
    target = th[:, :1] + np.mod(borders[None, :] - th[:, :1], TWO_PI)      # (R, B)
    k = np.clip(np.sum(th[:, None, :] < target[:, :, None], axis=2) - 1, 0, n_table - 1)
    lo, hi = ut[k], ut[k + 1]
    base = th[:, :1]
    rr = np.broadcast_to(rows[:, None], lo.shape).ravel()
    lo, hi, tgt = lo.ravel(), hi.ravel(), target.ravel()
    for _ in range(n_iter):  # bisection, vectorised over every (row, border)
        mid = 0.5 * (lo + hi)
        t = _row_theta(model, mid, rr)
        t = np.broadcast_to(base, (len(rows), len(borders))).ravel() \
            + np.mod(t - np.broadcast_to(base, (len(rows), len(borders))).ravel(), TWO_PI)
        below = t < tgt
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return np.asarray(0.5 * (lo + hi)).reshape(len(rows), len(borders))


def _height_borders(model: ModelBase, z_apex: float, z_base: float, fractions: FloatArray,
                    n_iter: int = 50) -> FloatArray:
    """Return the v at which the mean height fraction of a row equals each border."""
    u = np.arange(128) / 128.0
    lo = np.zeros(len(fractions))
    hi = np.ones(len(fractions))
    for _ in range(n_iter):  # bisection on v, vectorised over the borders
        mid = 0.5 * (lo + hi)
        z = model.frame.to_local(model.evaluate(np.tile(u, len(mid)), np.repeat(mid, 128)))
        h = ((z[:, 2] - z_apex) / (z_base - z_apex)).reshape(len(mid), 128).mean(axis=1)
        below = h < fractions
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return np.asarray(0.5 * (lo + hi))


def segment_volumes_ml(model: ModelBase, *, theta_rv_insertion: float = 0.0,
                       apex_fraction: float = 0.1, n_gauss: int = 6,
                       subdivide: int = 4) -> FloatArray:
    """Volume of the cavity behind each AHA segment of a closed model, ml.

    Parameters
    ----------
    model : ModelBase
        Closed cavity model; its frame is the long axis.
    theta_rv_insertion, apex_fraction : float
        As in :func:`~heartspline.analysis.regional.aha_segment`.
    n_gauss : int
        Gauss-Legendre nodes per interval and direction.
    subdivide : int
        Pieces each knot span in v is cut into.

    Returns
    -------
    ndarray, shape (17,)
        Index ``i`` holds segment ``i + 1``; see the module docstring for the split.

    Notes
    -----
    Each row of v nodes is integrated in u over the intervals between the knots and the
    u where the row's angle crosses a sector border (found by bisection on the model), so
    the angular borders are exact; the v intervals end at the v where a row's mean height
    reaches a ring border, and each node then goes to the segment of its own point, so a
    height border is exact where the rows are level (any model of revolution; a radial
    model always) and off by the cells it cuts elsewhere.
    """
    _closed(model, "cavity")
    if n_gauss < 1 or subdivide < 1:
        raise InputError(f"n_gauss and subdivide must be >= 1; got {n_gauss}, {subdivide}")
    z_apex, z_base = _heights(model)
    frame = model.frame
    seg_kw = {"theta_rv_insertion": theta_rv_insertion, "apex_fraction": apex_fraction}
    bu, bv = model.surface.breakpoints
    f = float(apex_fraction)
    rings = np.array([f, f + (1.0 - f) / 3.0, f + 2.0 * (1.0 - f) / 3.0])
    rings = rings[rings > 0.0]
    fine = np.linspace(0.0, 1.0, subdivide + 1)
    bv_fine = np.unique((bv[:-1, None] + np.diff(bv)[:, None] * fine[None, :]).ravel())
    bv_all = np.unique(np.concatenate([bv_fine, _height_borders(model, z_apex, z_base, rings)]))
    xv, wv = gauss_nodes(bv_all, n_gauss)
    borders = _border_angles(theta_rv_insertion)
    # Rows inside the apical cap belong to segment 17 whatever their angle: they need no
    # sector cuts (evenly spaced ones only refine the quadrature), so a cap whose rings do
    # not wind once around the axis (a sparse stack's pole region) cuts nothing wrong.
    v_cap = _height_borders(model, z_apex, z_base, np.array([f]))[0] if f > 0.0 else 0.0
    above = xv > v_cap
    cuts = np.broadcast_to((np.arange(len(borders)) + 0.5) / len(borders),
                           (len(xv), len(borders))).copy()                     # (R, B)
    cuts[above] = _crossings(model, xv[above], borders)
    br = np.sort(np.concatenate([np.broadcast_to(bu, (len(xv), len(bu))), cuts], axis=1),
                 axis=1)                                                      # (R, K)
    xg, wg = np.polynomial.legendre.leggauss(n_gauss)
    a, b = br[:, :-1, None], br[:, 1:, None]
    uu = (0.5 * (b - a) * xg + 0.5 * (a + b)).reshape(len(xv), -1)
    wu = (0.5 * (b - a) * wg).reshape(len(xv), -1)
    vv = np.broadcast_to(xv[:, None], uu.shape)
    s, su, sv = model.derivatives(uu.ravel(), vv.ravel())
    flux = np.einsum("ij,ij->i", _radial_field(s, frame), np.cross(su, sv))
    w = (wu * wv[:, None]).ravel()
    seg = segments_of_points(s, frame, z_apex, z_base, **seg_kw)
    out = np.bincount(seg - 1, weights=w * flux, minlength=17)
    # The cap: X = c + t (R(u) - c), n dA = t (R - c) x R_u du dt (outward, along +axis).
    cu = np.sort(np.concatenate([bu, _crossings(model, np.ones(1),
                                                _border_angles(theta_rv_insertion))[0]]))
    xr, wr = gauss_nodes(cu, n_gauss)
    ring, ring_u, _ = model.derivatives(xr, np.ones_like(xr))
    arc = np.linalg.norm(ring_u, axis=1) * wr
    c = (ring * arc[:, None]).sum(axis=0) / arc.sum()
    tg, wt = gauss_nodes(np.array([0.0, 1.0]), 3)
    x = c + tg[None, :, None] * (ring - c)[:, None, :]                   # (U, T, 3)
    normal = tg[None, :, None] * np.cross(ring - c, ring_u)[:, None, :]  # (U, T, 3)
    cap = np.einsum("utk,utk->ut", _radial_field(x.reshape(-1, 3), frame).reshape(x.shape),
                    normal) @ wt * wr
    seg = segments_of_points(ring, frame, z_apex, z_base, **seg_kw)
    out += np.bincount(seg - 1, weights=cap, minlength=17)
    return np.asarray(out / 1000.0)


def _epi_mesh(epi: ModelBase, res: tuple[int, int]
              ) -> tuple[FloatArray, IntArray, FloatArray]:
    """Epicardial triangle mesh without its base cap, and each vertex's (u, v)."""
    mu, mv = int(res[0]), int(res[1])
    if mu < 3 or mv < 3:
        raise InputError(f"mesh_res must be at least (3, 3); got {res}")
    u, v = np.arange(mu) / mu, np.linspace(0.0, 1.0, mv)
    verts, faces = grid_mesh(epi.evaluate_grid(u, v), True, True, False)
    uu, vv = np.meshgrid(u, v[1:], indexing="ij")
    uv = np.vstack([np.column_stack([uu.ravel(), vv.ravel()]), [[0.0, 0.0]]])  # + the pole
    return verts, faces, uv


def _refine_hits(epi: ModelBase, points: FloatArray, dirs: FloatArray, t: FloatArray,
                 uv_start: FloatArray, n_iter: int = 8) -> FloatArray:
    """Newton on ``S(u, v) = P + t d`` from the mesh hits: thickness to the spline itself.

    A refined value replaces the mesh's where Newton converged (residual < 1e-6 mm) to a
    point within 0.5 mm of the mesh hit (the same crossing); elsewhere the mesh value,
    short by at most the sagitta, is kept.
    """
    u, v = uv_start[:, 0].copy(), np.clip(uv_start[:, 1], 1e-3, 1.0)
    tt = t.copy()
    res = np.full(len(t), np.inf)
    for _ in range(n_iter):  # vectorised Newton over every ray
        s, su, sv = epi.derivatives(u, v)
        r = s - points - tt[:, None] * dirs
        res = np.linalg.norm(r, axis=1)
        jac = np.stack([su, sv, -dirs], axis=2)
        ok = np.abs(np.linalg.det(jac)) > 1e-12
        step = np.zeros_like(r)
        step[ok] = np.linalg.solve(jac[ok], -r[ok][..., None])[..., 0]
        u = np.mod(u + step[:, 0], 1.0)
        v = np.clip(v + step[:, 1], 0.0, 1.0)
        tt = tt + step[:, 2]
    s = epi.evaluate(u, v)
    res = np.linalg.norm(s - points - tt[:, None] * dirs, axis=1)
    good = (res < 1e-6) & (np.abs(tt - t) < 0.5)
    return np.asarray(np.where(good, tt, t))


def regional_analysis(endo: ModelBase, epi: ModelBase, *, theta_rv_insertion: float = 0.0,
                      n: tuple[int, int] = (48, 24), apex_fraction: float = 0.1,
                      mesh_res: tuple[int, int] = (96, 48), n_gauss: int = 6,
                      subdivide: int = 4) -> dict[str, Any]:
    """AHA 17-segment wall thickness and cavity volume from fitted endo and epi models.

    Parameters
    ----------
    endo, epi : ModelBase
        Closed endocardial (cavity) and epicardial models; the segments live in the
        endocardial model's frame (axis apex -> base).
    theta_rv_insertion : float
        Frame angle of the anterior RV insertion, radians
        (:func:`~heartspline.analysis.regional.estimate_rv_insertion`).
    n : (int, int)
        Endocardial thickness samples (around, along): cell midpoints
        ``u = (i + 1/2) / n_u``, ``v = (j + 1/2) / n_v``.
    apex_fraction : float
        Height fraction of the cavity below which a point is segment 17.
    mesh_res : (int, int)
        Epicardial mesh resolution for the ray cast; each hit is then refined by Newton
        on the epicardial spline itself (``S(u, v) = P + t n``), so the thickness does
        not carry the mesh's sagitta.
    n_gauss, subdivide : int
        Quadrature of the segment volumes (:func:`segment_volumes_ml`).

    Returns
    -------
    dict
        ``segments``: 17 dicts (``segment``, ``name``, ``thickness_mean_mm`` (area-
        weighted), ``thickness_min_mm``, ``thickness_max_mm``, ``n_samples``,
        ``n_missed`` (rays that met no epicardium), ``endo_area_cm2``, ``volume_ml``);
        the same as 17-arrays for a bull's-eye plot: ``thickness_mean_mm``,
        ``thickness_min_mm``, ``thickness_max_mm``, ``volume_ml_per_segment`` (index ``i``
        is segment ``i + 1``; NaN thickness where a segment has no hit);
        ``volume_ml`` (:func:`~heartspline.analysis.measure.model_volume_ml` of the
        cavity), ``segment_volume_sum_ml``, ``theta_rv_insertion``, ``apex_fraction``,
        ``z_apex_mm`` and ``z_base_mm`` (endocardial frame) and ``method``.
    """
    _closed(endo, "endocardial")
    _closed(epi, "epicardial")
    nu, nv = int(n[0]), int(n[1])
    if nu < 6 or nv < 3:
        raise InputError(f"n must be at least (6, 3) samples to reach every segment; got {n}")
    z_apex, z_base = _heights(endo)
    uu, vv = np.meshgrid((np.arange(nu) + 0.5) / nu, (np.arange(nv) + 0.5) / nv,
                         indexing="ij")
    p, su, sv = endo.derivatives(uu.ravel(), vv.ravel())
    area = np.linalg.norm(np.cross(su, sv), axis=1) / (nu * nv)  # mm^2 per sample
    normals = endo.normals(uu.ravel(), vv.ravel())
    verts, faces, uv = _epi_mesh(epi, mesh_res)
    thick = wall_thickness_mm(p, normals, verts, faces)
    hit = np.isfinite(thick)
    if hit.any():
        from scipy.spatial import cKDTree

        x = p[hit] + thick[hit, None] * normals[hit]
        nearest = cKDTree(verts).query(x)[1]
        thick[hit] = _refine_hits(epi, p[hit], normals[hit], thick[hit], uv[nearest])
    seg = segments_of_points(p, endo.frame, z_apex, z_base,
                             theta_rv_insertion=theta_rv_insertion, apex_fraction=apex_fraction)
    idx = seg - 1
    w_hit = np.bincount(idx[hit], weights=area[hit], minlength=17)
    mean = np.full(17, np.nan)
    tmin = np.full(17, np.nan)
    tmax = np.full(17, np.nan)
    has = w_hit > 0
    mean[has] = np.bincount(idx[hit], weights=area[hit] * thick[hit], minlength=17)[has] \
        / w_hit[has]
    order = np.lexsort((thick[hit], idx[hit]))  # by segment, then thickness
    s_sorted, t_sorted = idx[hit][order], thick[hit][order]
    first = np.searchsorted(s_sorted, np.arange(17), side="left")
    last = np.searchsorted(s_sorted, np.arange(17), side="right") - 1
    tmin[has] = t_sorted[first[has]]
    tmax[has] = t_sorted[last[has]]
    n_samples = np.bincount(idx, minlength=17)
    n_missed = np.bincount(idx[~hit], minlength=17)
    seg_area = np.bincount(idx, weights=area, minlength=17) / 100.0
    vols = segment_volumes_ml(endo, theta_rv_insertion=theta_rv_insertion,
                              apex_fraction=apex_fraction, n_gauss=n_gauss,
                              subdivide=subdivide)
    segments = [{"segment": k + 1, "name": SEGMENT_NAMES[k],
                 "thickness_mean_mm": float(mean[k]), "thickness_min_mm": float(tmin[k]),
                 "thickness_max_mm": float(tmax[k]), "n_samples": int(n_samples[k]),
                 "n_missed": int(n_missed[k]), "endo_area_cm2": float(seg_area[k]),
                 "volume_ml": float(vols[k])} for k in range(17)]
    return {
        "segments": segments,
        "thickness_mean_mm": mean, "thickness_min_mm": tmin, "thickness_max_mm": tmax,
        "volume_ml_per_segment": vols,
        "volume_ml": model_volume_ml(endo),
        "segment_volume_sum_ml": float(vols.sum()),
        "theta_rv_insertion": float(theta_rv_insertion), "apex_fraction": float(apex_fraction),
        "z_apex_mm": z_apex, "z_base_mm": z_base,
        "method": {"thickness": "endocardial outward normal to the epicardial spline (mesh "
                                f"{tuple(mesh_res)} ray cast, Newton refined); "
                                "area-weighted means",
                   "volume": "divergence theorem with F = (x', y', 0) / 2 per (u, v) node "
                             "(= r^2/2 dtheta dz for a star-shaped cavity), cap to the "
                             "basal segments"},
    }
