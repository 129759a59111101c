"""A left ventricle at end-diastole and end-systole: endocardium and epicardium, exact truth.

Both walls are truncated prolate spheroids from their apex poles, cut by one shared base
plane (the mitral-valve plane), made mildly asymmetric by the same low-order Fourier
terms (oval sections towards the base, a slight lean) and, on the endocardium, a shallow
septal flattening (a -5 % dent). In the local frame (z' from the epicardial apex, mm):

=========================  ==========  ==========
                           ED          ES
=========================  ==========  ==========
base plane z'              82          72  (base descent 10 mm)
epicardium a, c            37, 62      solved, 54.44
endocardial apex z'        9           11
endocardium a, c           27, 54      18.5, 45.12
=========================  ==========  ==========

The ES epicardial equatorial semi-axis is solved so that the myocardial volume
``V_epi - V_endo`` equals ED's: the volume scales exactly with ``a^2`` at fixed shape, so
``a_es = sqrt((V_myo_ed + V_endo_es) / V_epi(a = 1))`` with no iteration; the truth
reports both myocardial volumes (equal to ~1e-13).

CT values: contrast blood +350 HU inside the endocardium, myocardium +80 HU between the
surfaces, and a uniform surrounding (``background_hu``: -50 HU fat by default; -800 for
lung). Above the base plane everything is background.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from heartspline.errors import InputError
from heartspline.geometry import AxisFrame
from heartspline.phantom.core import Phantom, grid_truth, grid_volume, surface_truth
from heartspline.phantom.render import Grid, add_noise, blur, field_of_view, partial_volume
from heartspline.phantom.shapes import AnalyticSurface, Bump

__all__ = ["LV_HU", "OBLIQUE_AXIS", "EdEsPair", "ed_es_pair", "lv_phantom", "lv_surfaces"]

#: Hounsfield units of contrast blood and myocardium.
LV_HU = {"blood": 350.0, "myocardium": 80.0}
#: Myocardial density, g/ml.
DENSITY_G_PER_ML = 1.05
#: World direction (apex -> base) of the oblique long axis: about 45 degrees from z.
OBLIQUE_AXIS = (-0.45, 0.55, 0.70)
FOURIER_COS = ((0.0, 0.02), (0.0, 0.05))
FOURIER_SIN = ((0.0, 0.03),)
LABELS = {"myo": 2, "endo": 3}
#: Label values of the label-map conventions (ACDC, UK Biobank).
CONVENTIONS = {"acdc": {"rv": 1, "myo": 2, "endo": 3}, "ukbb": {"endo": 1, "myo": 2, "rv": 3}}
#: Angle (rad, from the frame reference) at the centre of the open basal ring (the LV
#: outflow tract, anterior-septal); the septum and the RV are at theta = pi.
OUTFLOW_THETA = 0.75 * np.pi

_DESIGN = {  # base z', epi (a, c), endo apex z', endo (a, c)
    "ed": (82.0, (37.0, 62.0), 9.0, (27.0, 54.0)),
    "es": (72.0, (None, 62.0 * 72.0 / 82.0), 11.0, (18.5, 54.0 * 61.0 / 73.0)),
}


def _frame(oblique: bool) -> AxisFrame:
    if oblique:
        return AxisFrame(origin=np.zeros(3), axis=np.asarray(OBLIQUE_AXIS),
                         reference=np.array([1.0, 0.0, 0.0]))
    return AxisFrame(origin=np.zeros(3), axis=np.array([0.0, 0.0, 1.0]),
                     reference=np.array([1.0, 0.0, 0.0]))


def _wall(frame: AxisFrame, a: float, c: float, z_apex: float, z_base: float,
          bumps: tuple[Bump, ...] = ()) -> AnalyticSurface:
    h = (z_base - z_apex) / c
    return AnalyticSurface(frame, z_apex, z_base, (2.0 * a * a * h, -a * a * h * h),
                           fourier_cos=FOURIER_COS, fourier_sin=FOURIER_SIN, bumps=bumps)


def lv_surfaces(phase: str = "ed", frame: AxisFrame | None = None
                ) -> tuple[AnalyticSurface, AnalyticSurface]:
    """Endocardium and epicardium of the LV at ``phase`` ("ed" or "es").

    Parameters
    ----------
    phase : str
        "ed" (end-diastole) or "es" (end-systole).
    frame : AxisFrame, optional
        Local frame; default the straight one (axis +z, epicardial apex at the origin).

    Returns
    -------
    endo, epi : AnalyticSurface
        Sharing the base plane; the ES epicardium conserves the ED myocardial volume.
    """
    if phase not in _DESIGN:
        raise InputError(f"phase must be 'ed' or 'es'; got {phase!r}")
    fr = frame or _frame(False)
    zb, (ae, ce), za, (ai, ci) = _DESIGN[phase]
    septum = Bump(theta0=np.pi, z0=za + 0.55 * (zb - za), half_width_theta=0.9,
                  half_width_z=0.45 * (zb - za), amplitude=-0.05)
    endo = _wall(fr, ai, ci, za, zb, (septum,))
    if ae is None:
        ed_endo, ed_epi = lv_surfaces("ed", fr)
        v_myo = ed_epi.volume_ml() - ed_endo.volume_ml()
        unit = _wall(fr, 1.0, ce, 0.0, zb)
        ae = float(np.sqrt((v_myo + endo.volume_ml()) / unit.volume_ml()))
    return endo, _wall(fr, ae, ce, 0.0, zb)


def _mid_wall_thickness(endo: AnalyticSurface, epi: AnalyticSurface) -> float:
    """Mean over theta of r_epi - r_endo at mid-cavity height, mm (radial, not normal)."""
    z = 0.5 * (endo.z_apex + endo.z_base)
    th = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    return float(np.mean(epi.radius(th, z) - endo.radius(th, z)))


def _fov(epi: AnalyticSurface, fov_mm: tuple[float, float, float] | None,
         margin: float = 8.0, extra: tuple[AnalyticSurface, ...] = ()
         ) -> tuple[np.ndarray, np.ndarray]:
    pts = []
    for surf in (epi, *extra):
        th, zz = np.meshgrid(np.linspace(0, 2 * np.pi, 256),
                             np.linspace(surf.z_apex, surf.z_base, 97))
        pts.append(surf.points(th, zz).reshape(-1, 3))
    return field_of_view(np.concatenate(pts), margin, fov_mm)


def _rv_wall(frame: AxisFrame, epi: AnalyticSurface) -> AnalyticSurface:
    """A right-ventricular cavity: a prolate wall beside the septum (theta = pi).

    Its axis is parallel to the LV's, 0.9 epicardial radii towards the septum, so the
    cavity wraps the septal epicardium without reaching round the LV.
    """
    a_epi = float(epi.radius(np.array([np.pi]), np.array([0.6 * epi.z_base]))[0])
    origin = frame.to_world(np.array([-0.9 * a_epi, 0.0, 0.0]))
    rv_frame = AxisFrame(origin=origin, axis=frame.axis, reference=frame.reference)
    return _wall(rv_frame, 0.8 * a_epi, 0.85 * (epi.z_base - 15.0), 15.0, epi.z_base)


def _open_ring(label: np.ndarray, grid: Grid, frame: AxisFrame, myo: int,
               open_deg: float) -> int:
    """Clear the myocardium over ``open_deg`` degrees of the basal slice; voxels cleared.

    The basal slice is the last slice (along array axis 0) holding myocardium; the arc
    is centred on :data:`OUTFLOW_THETA`.
    """
    rows = np.flatnonzero((label == myo).reshape(len(label), -1).any(axis=1))
    if open_deg <= 0 or len(rows) == 0:
        return 0
    k = int(rows[-1])
    jj, ii = np.nonzero(label[k] == myo)
    world = (np.asarray(grid.origin)
             + np.column_stack([ii * grid.spacing[2], jj * grid.spacing[1],
                                np.full(len(ii), k * grid.spacing[0])]))
    loc = frame.to_local(world)
    dth = np.angle(np.exp(1j * (np.arctan2(loc[:, 1], loc[:, 0]) - OUTFLOW_THETA)))
    cut = np.abs(dth) <= np.radians(open_deg) / 2.0
    label[k, jj[cut], ii[cut]] = 0
    return int(cut.sum())


def lv_phantom(phase: str = "ed", *, spacing: tuple[float, float, float] = (1.5, 0.8, 0.8),
               oblique: bool = False, noise_hu: float = 0.0, blur_mm: float = 0.6,
               seed: int = 0, background_hu: float = -50.0,
               fov_mm: tuple[float, float, float] | None = None,
               supersample: int = 3, convention: str = "acdc", rv: bool = False,
               open_base_deg: float = 0.0) -> Phantom:
    """CT-like image and ACDC-style label map of the LV at ED or ES, with exact truth.

    Parameters
    ----------
    phase : str
        "ed" or "es".
    spacing : tuple of float
        Voxel size (dz, dy, dx) mm (default 1.5 x 0.8 x 0.8, anisotropic).
    oblique : bool
        Long axis along :data:`OBLIQUE_AXIS` instead of world +z (a rotation of the frame;
        the analytic truth is identical).
    noise_hu, blur_mm, seed : float, float, int
        White Gaussian noise sd (HU, seeded), Gaussian PSF sigma (mm).
    background_hu : float
        Surroundings: -50 (fat, default) or e.g. -800 (lung).
    fov_mm : tuple of float, optional
        Field of view (z, y, x) mm centred on the LV; default its bounding box + 8 mm.
    supersample : int
        Sub-samples per axis for partial volume.
    convention : {"acdc", "ukbb"}
        Label values of the label map: ACDC rv=1, myo=2, endo=3 (default); UK Biobank
        endo=1, myo=2, rv=3.
    rv : bool
        Add a right-ventricular cavity to the label map (only there, not in the image):
        voxels at least half inside a prolate wall beside the septum and not LV.
    open_base_deg : float
        Clear the myocardium label over this arc (degrees) of the basal slice - the last
        slice along array axis 0 holding myocardium - centred on :data:`OUTFLOW_THETA`,
        as a segmentation leaves the ring open at the LV outflow tract. Use with thick
        slices, e.g. ``spacing=(10, 1.4, 1.4)`` and ``open_base_deg=90``.

    Returns
    -------
    Phantom
        ``surfaces = {"endo", "epi"}``; ``labels``: uint8 label map, ``{"myo": 2,
        "endo": 3}`` by default (a voxel is cavity when at least half of it is inside the
        endocardium, else myocardium when at least half is inside the epicardium), plus
        ``"rv"`` with ``rv=True``, in the values of ``convention``. ``truth``:
        ``cavity_volume_ml`` (= endo ``volume_ml``, the volume enclosed by the endocardium
        below the base plane), ``myocardial_volume_ml = V_epi - V_endo`` (V_epi includes
        the cavity), ``lv_mass_g = 1.05 * myocardial_volume_ml``, per-surface quadrature
        truth (< 1e-10 relative), ``label_volumes_ml`` (label voxel counts x voxel volume),
        ``mid_wall_thickness_mm`` (design check: mean radial wall thickness at mid-cavity),
        grid, HU values, frame, base plane, noise, blur and seed.
    """
    if convention not in CONVENTIONS:
        raise InputError(f"convention must be one of {sorted(CONVENTIONS)}; got "
                         f"{convention!r}")
    if not 0.0 <= open_base_deg < 360.0:
        raise InputError(f"open_base_deg must be in [0, 360) degrees; got {open_base_deg}")
    values = {k: v for k, v in CONVENTIONS[convention].items() if rv or k != "rv"}
    frame = _frame(oblique)
    endo, epi = lv_surfaces(phase, frame)
    rv_wall = _rv_wall(frame, epi) if rv else None
    grid = Grid.covering(*_fov(epi, fov_mm, extra=(rv_wall,) if rv_wall else ()), spacing)
    f_epi = partial_volume(epi, grid, supersample)
    f_endo = partial_volume(endo, grid, supersample)
    myo, blood = LV_HU["myocardium"], LV_HU["blood"]
    data = (np.float32(background_hu) + np.float32(myo - background_hu) * f_epi
            + np.float32(blood - myo) * f_endo).astype(np.float32)
    label = np.where(f_endo >= 0.5, values["endo"],
                     np.where(f_epi >= 0.5, values["myo"], 0)).astype(np.uint8)
    if rv_wall is not None:
        label[(partial_volume(rv_wall, grid, supersample) >= 0.5) & (label == 0)] = \
            values["rv"]
    n_open = _open_ring(label, grid, frame, values["myo"], open_base_deg)
    vv = grid.voxel_volume_mm3 / 1000.0
    blur(data, blur_mm, grid.spacing)
    add_noise(data, noise_hu, seed)
    t_endo = surface_truth(endo, float(np.sum(f_endo, dtype=np.float64)), grid)
    t_epi = surface_truth(epi, float(np.sum(f_epi, dtype=np.float64)), grid)
    v_myo = t_epi["volume_ml"] - t_endo["volume_ml"]
    truth: dict[str, Any] = {
        "kind": "lv", "phase": phase,
        "surfaces": {"endo": t_endo, "epi": t_epi},
        "cavity_volume_ml": t_endo["volume_ml"],
        "myocardial_volume_ml": v_myo,
        "density_g_per_ml": DENSITY_G_PER_ML,
        "lv_mass_g": DENSITY_G_PER_ML * v_myo,
        "label_volumes_ml": {k: float(np.count_nonzero(label == v) * vv)
                             for k, v in values.items()},
        "labels": dict(values), "label_convention": convention,
        "open_base": {"degrees": float(open_base_deg), "voxels_cleared": n_open,
                      "theta_deg": float(np.degrees(OUTFLOW_THETA))},
        "mid_wall_thickness_mm": _mid_wall_thickness(endo, epi),
        "grid": grid_truth(grid),
        "hu": {"blood": blood, "myocardium": myo, "background": float(background_hu)},
        "axis_frame": frame.to_dict(), "oblique": bool(oblique),
        "base_plane": {"point_world": epi.base_world.tolist(),
                       "normal_world": frame.axis.tolist()},
        "blur_sigma_mm": float(blur_mm), "noise_hu": float(noise_hu), "seed": int(seed),
        "supersample": int(supersample),
    }
    meta = {"modality": "CT", "source": "heartspline.phantom.lv_phantom",
            "series_description": f"LV phantom {phase.upper()}"}
    labels = grid_volume(label, grid, labels=dict(values),
                         meta={"source": "heartspline.phantom.lv_phantom", "phase": phase})
    seed_point = frame.to_world(np.array([0.0, 0.0, 0.5 * (endo.z_apex + endo.z_base)]))
    return Phantom(grid_volume(data, grid, meta=meta), {"endo": endo, "epi": epi}, labels,
                   truth, seed_point)


class EdEsPair(NamedTuple):
    """ED and ES phantoms of one LV and their common truth (``ef_percent`` etc.)."""

    ed: Phantom
    es: Phantom
    truth: dict[str, Any]


def ed_es_pair(*, spacing: tuple[float, float, float] = (1.5, 0.8, 0.8),
               oblique: bool = False, noise_hu: float = 0.0, blur_mm: float = 0.6,
               seed: int = 0, background_hu: float = -50.0) -> EdEsPair:
    """Both phases of the LV phantom on grids of the same spacing, and the EF truth.

    The ES noise uses ``seed + 1`` so the two images are independent. ``truth``:
    ``edv_ml``, ``esv_ml`` (cavity volumes), ``stroke_volume_ml``, ``ef_percent =
    100 (EDV - ESV) / EDV``, ``lv_mass_g`` and ``myocardial_volume_ml`` per phase and
    ``myocardial_volume_change_percent`` (ES vs ED; ~1e-11 by construction).
    """
    kw: dict[str, Any] = {"spacing": spacing, "oblique": oblique, "noise_hu": noise_hu,
                          "blur_mm": blur_mm, "background_hu": background_hu}
    ed = lv_phantom("ed", seed=seed, **kw)
    es = lv_phantom("es", seed=seed + 1, **kw)
    edv, esv = ed.truth["cavity_volume_ml"], es.truth["cavity_volume_ml"]
    m_ed, m_es = ed.truth["myocardial_volume_ml"], es.truth["myocardial_volume_ml"]
    truth = {"kind": "lv_ed_es", "edv_ml": edv, "esv_ml": esv,
             "stroke_volume_ml": edv - esv, "ef_percent": 100.0 * (edv - esv) / edv,
             "lv_mass_g": {"ed": ed.truth["lv_mass_g"], "es": es.truth["lv_mass_g"]},
             "myocardial_volume_ml": {"ed": m_ed, "es": m_es},
             "myocardial_volume_change_percent": 100.0 * (m_es - m_ed) / m_ed}
    return EdEsPair(ed, es, truth)
