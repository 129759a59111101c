r"""A synthetic short-axis cine MRI of a beating LV, with exact section areas.

Each short-axis slice at height :math:`z` above the apex and phase :math:`t` holds

- the LV blood pool, a disc of radius
  :math:`r_{endo}(z, t) = a(t) \sqrt{1 - ((z - h) / h)^2}` (a half prolate spheroid,
  apex at :math:`z = 0`, widest at the base :math:`z = h`), with
  :math:`a(t) = a_{ED} - (a_{ED} - a_{ES}) (1 - \cos 2\pi t / T) / 2` (ED at t = 0,
  ES at t = T/2);
- the myocardium, the ring out to :math:`r_{epi} = \sqrt{r_{endo}^2 + w^2}`: its
  section area :math:`\pi w^2` does not change over the cycle (incompressible muscle);
  the apical cap is muscle below the cavity's tip;
- two papillary muscles, dark discs inside the cavity against the wall (the cavity's
  area includes them: the smooth-endocardium convention);
- a right ventricle, a bright crescent beside the septum that beats with the LV;
- lung (dark) around it and a bright layer of fat against the lateral wall;
- receiver-coil shading (a linear gain from 0.7 to 1.3 across the image) and the noise of
  a magnitude image: the modulus of the signal plus complex Gaussian noise (Rician, never
  negative, as a scanner's cine);
- optionally, an infarct (a sector of the wall that does not move, thinned) and a stack
  planned off the long axis (the heart shifted across the image slice by slice).

The truth is analytic: blood-pool and epicardial section areas per slice and phase
(:math:`\pi r^2`), and their disc sums (area times slice step), in ml.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from heartspline._typing import FloatArray
from heartspline.imaging.volume import Volume

__all__ = ["CinePhantom", "cine_lv_phantom"]


@dataclass(frozen=True)
class CinePhantom:
    """A cine MRI phantom and its exact truth.

    Attributes
    ----------
    volume : Volume
        (t, z, y, x) grey values, ``meta["modality"] == "MR"``.
    endo_area_mm2, epi_area_mm2 : ndarray, shape (t, z)
        Exact section areas of the blood pool (papillary muscles included) and of the
        epicardium on each slice (0 where the slice misses the structure).
    truth : dict
        ``edv_ml``, ``esv_ml``, ``ef_percent``, ``myo_ml`` (disc sums), ``ed_phase``,
        ``es_phase``, ``lv_slices`` (slices that cut the blood pool at ED).
    """

    volume: Volume
    endo_area_mm2: FloatArray
    epi_area_mm2: FloatArray
    truth: dict[str, Any]


#: Where the infarct sits (radians in the image plane, x along the rows): the wall facing
#: the lung, 90 degrees from the right ventricle (at pi) and from the lateral fat (at 0).
INFARCT_AT = -np.pi / 2
_TAPER = np.radians(20.0)
_ANGLES = 7200  # angles of the truth's polar integrals


def _infarct_weight(phi: FloatArray, width_deg: float) -> FloatArray:
    """1 inside the infarct, 0 outside, a cosine taper of :data:`_TAPER` between."""
    off = np.abs(np.angle(np.exp(1j * (phi - INFARCT_AT))))
    edge = np.radians(width_deg) / 2
    ramp = np.clip((edge + _TAPER / 2 - off) / _TAPER, 0.0, 1.0)
    return np.asarray(0.5 - 0.5 * np.cos(np.pi * ramp))


def _infarcted(weight: FloatArray, r_endo: Any, r_endo_ed: Any, wall_mm: float,
               infarct_wall_mm: float) -> tuple[FloatArray, FloatArray]:
    """Endocardial and epicardial radii at each angle's infarct weight (broadcast).

    Slices without a cavity at ED (the apical cap of muscle) have no infarct.
    """
    weight = weight * (np.asarray(r_endo_ed) > 0)
    re = r_endo + weight * (r_endo_ed - r_endo)              # akinetic: held at ED
    rp = (1 - weight) * np.sqrt(re ** 2 + wall_mm ** 2) + weight * (re + infarct_wall_mm)
    return np.asarray(re), np.asarray(rp)


def cine_lv_phantom(*, n_phases: int = 16, n_slices: int = 10, slice_step_mm: float = 10.0,
                    pixel_mm: float = 1.5, size: int = 128, a_ed_mm: float = 28.0,
                    a_es_mm: float = 20.0, wall_mm: float = 22.0, noise: float = 10.0,
                    drift_mm: float = 0.0, infarct_deg: float = 0.0,
                    infarct_wall_mm: float = 4.0, seed: int = 0) -> CinePhantom:
    r"""Build the phantom (see the module docstring).

    Parameters
    ----------
    n_phases, n_slices : int
        Phases over one cycle and short-axis slices (slice 0 is basal, as scanners
        usually order them).
    slice_step_mm, pixel_mm : float
        Slice step and in-plane pixel size, mm.
    size : int
        Image rows and columns.
    a_ed_mm, a_es_mm : float
        Basal blood-pool radius at ED and ES, mm.
    wall_mm : float
        :math:`w`: the myocardial ring's area is :math:`\pi w^2` (about 8 mm thick at
        the base at ED).
    noise : float
        Sigma of the complex Gaussian noise under the magnitude (the blood is 300, the
        muscle 100, the lung 20).
    drift_mm : float
        In-plane shift of the heart from one slice to the next (along the image rows),
        mm: a stack planned off the LV's long axis, tilted by ``atan(drift / step)``.
        The sections and their areas are those of the unshifted stack (a shear keeps
        every disc), so the truth is unchanged.
    infarct_deg, infarct_wall_mm : float
        An infarct: a sector this wide (degrees, with 20-degree tapers each side) of the
        wall facing the lung, away from the right ventricle, that does not move (its
        endocardium keeps its ED radius) and is ``infarct_wall_mm`` thick. 0: none. The
        truth areas are then the polar integrals of the radii over the angle.
    seed : int
        Noise seed.

    Returns
    -------
    CinePhantom
    """
    rng = np.random.default_rng(seed)
    h = slice_step_mm * (n_slices - 0.5)             # apex tip half a step below the last slice
    z = h - slice_step_mm * np.arange(n_slices)      # slice 0 basal
    t = np.arange(n_phases)
    a = a_ed_mm - (a_ed_mm - a_es_mm) * (1 - np.cos(2 * np.pi * t / n_phases)) / 2
    prof = np.sqrt(np.clip(1 - ((z - h) / h) ** 2, 0, None))
    r_endo = a[:, None] * prof[None, :]                               # (t, z)
    r_epi = np.sqrt(r_endo ** 2 + wall_mm ** 2)
    yy, grid_x = (np.mgrid[:size, :size] - (size - 1) / 2) * pixel_mm  # mm about the centre
    gain = 0.7 + 0.6 * (grid_x - grid_x.min()) / (grid_x.max() - grid_x.min())
    data = np.empty((n_phases, n_slices, size, size), dtype=np.float32)
    shifted = [grid_x - drift_mm * (k - (n_slices - 1) / 2) for k in range(n_slices)]
    for i in range(n_phases):
        for k in range(n_slices):
            xx = shifted[k]                                            # about the LV's centre
            rho = np.hypot(xx, yy)
            phi = np.arctan2(yy, xx)
            re = r_cavity = r_endo[i, k]
            rp = r_epi[i, k]
            rv_c = np.array([-(rp + 12.0), 0.0])                       # RV beside the septum
            if infarct_deg > 0:
                re, rp = _infarcted(_infarct_weight(phi, infarct_deg), r_endo[i, k],
                                    r_endo[0, k], wall_mm, infarct_wall_mm)
            img = np.full((size, size), 20.0)                          # lung
            fat = (rho < rp + 4) & (np.cos(phi) > 0.3)                 # lateral fat layer
            img[fat] = 260.0
            rv = (np.hypot(xx - rv_c[0], (yy - rv_c[1]) * 0.7) < 18 + 4 * (a[i] - a_es_mm)
                  / max(a_ed_mm - a_es_mm, 1e-9)) & (rho > rp + 2)
            img[rv] = 290.0
            img[rho < rp] = 100.0                                      # myocardium
            img[rho < re] = 300.0                                      # blood
            for ang in (0.9, 2.2):                                     # papillary muscles
                c = (r_cavity - 3.0) * np.array([np.cos(ang), np.sin(ang)])
                if r_cavity > 8:
                    img[np.hypot(xx - c[0], yy - c[1]) < 2.5] = 110.0
            data[i, k] = np.hypot(img * gain + rng.normal(0, noise, img.shape),
                                  rng.normal(0, noise, img.shape))
    affine = np.diag([pixel_mm, pixel_mm, -slice_step_mm, 1.0])
    affine[:3, 3] = [-(size - 1) / 2 * pixel_mm, -(size - 1) / 2 * pixel_mm, h]
    vol = Volume(data, affine, trigger_times_ms=40.0 * t.astype(float),
                 meta={"modality": "MR", "source": "cine_lv_phantom", "reader": "phantom"})
    endo_a = np.pi * r_endo ** 2 * (r_endo > 0)
    epi_a = np.pi * r_epi ** 2
    if infarct_deg > 0:  # 0.5 * the integral of r^2 over the angle, by the midpoint rule
        angles = (np.arange(_ANGLES) + 0.5) * 2 * np.pi / _ANGLES - np.pi
        re, rp = _infarcted(_infarct_weight(angles, infarct_deg), r_endo[..., None],
                            r_endo[:1, :, None], wall_mm, infarct_wall_mm)
        endo_a = np.pi * np.mean(re ** 2, axis=-1) * (r_endo > 0)
        epi_a = np.pi * np.mean(rp ** 2, axis=-1)
    disc = slice_step_mm / 1e3
    edv, esv = float(endo_a[0].sum() * disc), float(endo_a[n_phases // 2].sum() * disc)
    truth = {"edv_ml": edv, "esv_ml": esv, "ef_percent": 100 * (edv - esv) / edv,
             "myo_ml": float((epi_a[0] - endo_a[0]).sum() * disc), "ed_phase": 0,
             "es_phase": n_phases // 2,
             "lv_slices": [int(k) for k in np.flatnonzero(r_endo[0] > 0)]}
    return CinePhantom(vol, endo_a, epi_a, truth)
