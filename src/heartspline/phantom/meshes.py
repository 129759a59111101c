r"""Synthetic LV surface meshes with exact truth: ellipsoids cut by an oblique base plane.

The cavity (or epicardium) is the part of the ellipsoid

.. math:: \frac{x'^2}{a^2} + \frac{y'^2}{b^2} + \frac{z'^2}{c^2} \le 1

below the base plane :math:`n \cdot x' = d`, in a local frame whose z' is the long axis
(apex at :math:`z' = -c`). The plane passes through the axis at :math:`z' =`
``cut_mm`` and its normal is tilted from the axis by ``tilt_deg``, so the base rim is an
oblique ellipse, as in real hearts (the mitral annulus is not perpendicular to the long
axis). The mesh is the open cup (closed apex, open base): what atlas and segmentation
tools export for one LV surface.

The exact volume has a closed form: the map :math:`X = (x'/a, y'/b, z'/c)` takes the
ellipsoid to the unit ball and the plane to a plane at distance
:math:`\delta = d / |(a n_x, b n_y, c n_z)|` from its centre, and the part of the unit
ball on the near side of that plane is :math:`4\pi/3 - \pi h^2 (3 - h) / 3` with
:math:`h = 1 - \delta`; the volume is that times :math:`abc`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import InputError
from heartspline.geometry import AxisFrame

__all__ = ["LVMesh", "cut_ellipsoid_volume_ml", "lv_mesh", "lv_mesh_pair"]


@dataclass(frozen=True)
class LVMesh:
    """An open LV surface mesh (closed apex, oblique open base) and its exact truth.

    Attributes
    ----------
    vertices : ndarray, shape (V, 3)
        World mm; every vertex lies exactly on the ellipsoid, the rim vertices exactly
        in the base plane.
    faces : ndarray of int, shape (F, 3)
        Triangles, outward oriented (the rim is left open).
    frame : AxisFrame
        The ellipsoid's frame: origin at its centre, axis apex -> base.
    truth : dict
        ``volume_ml`` (the region closed by the rim plane, exact), ``apex_mm`` (world),
        ``axis`` (world unit vector), ``rim_normal`` (world unit normal of the base plane,
        pointing out of the region), ``rim_point_mm`` (its point on the axis),
        ``semi_axes_mm``, ``tilt_deg``, ``cut_mm``.
    """

    vertices: FloatArray
    faces: IntArray
    frame: AxisFrame
    truth: dict[str, Any] = field(default_factory=dict)


def _plane(tilt_deg: float, tilt_about_deg: float, cut_mm: float) -> tuple[FloatArray, float]:
    """Local unit normal and offset d of the base plane ``n . x' = d``."""
    t, w = np.radians(tilt_deg), np.radians(tilt_about_deg)
    n = np.array([np.sin(t) * np.cos(w), np.sin(t) * np.sin(w), np.cos(t)])
    return n, float(cut_mm * n[2])


def cut_ellipsoid_volume_ml(semi_axes: ArrayLike, normal: ArrayLike, offset: float) -> float:
    """Exact volume of ``{x : sum (x_i / s_i)^2 <= 1, normal . x <= offset}``, ml.

    Parameters
    ----------
    semi_axes : array_like, shape (3,)
        a, b, c in mm, along the frame's x', y', z'.
    normal : array_like, shape (3,)
        Normal of the cutting plane (any length), local coordinates.
    offset : float
        The plane is ``normal . x = offset`` (in the units of ``normal`` times mm).

    Returns
    -------
    float
        Volume in ml; 0 when the plane misses the ellipsoid on its far side, the whole
        ellipsoid when it misses it on the near side.
    """
    s = np.asarray(semi_axes, dtype=float).reshape(3)
    m = np.asarray(normal, dtype=float).reshape(3) * s
    delta = float(offset) / float(np.linalg.norm(m))
    h = 1.0 - float(np.clip(delta, -1.0, 1.0))
    unit = 4.0 * np.pi / 3.0 - np.pi * h * h * (3.0 - h) / 3.0
    return float(unit * np.prod(s) / 1000.0)


def _rim_angle(a: float, b: float, c: float, n: FloatArray, d: float, phi: FloatArray
               ) -> FloatArray:
    r"""Polar angle psi (from the apex) where each meridian phi meets the plane.

    The meridian is :math:`(a \sin\psi \cos\phi, b \sin\psi \sin\phi, -c \cos\psi)`;
    :math:`f(\psi) = n \cdot P - d` is negative at the apex and positive at the top pole,
    and a sinusoid in psi, so it has exactly one root in [0, pi]: bisection to 1e-15.
    """
    amp = n[0] * a * np.cos(phi) + n[1] * b * np.sin(phi)
    lo, hi = np.zeros_like(phi), np.full_like(phi, np.pi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        below = amp * np.sin(mid) - n[2] * c * np.cos(mid) - d < 0
        lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
    return np.asarray(0.5 * (lo + hi))


def lv_mesh(semi_axes: tuple[float, float, float] = (25.0, 22.0, 45.0), *,
            cut_mm: float = 15.0, tilt_deg: float = 20.0, tilt_about_deg: float = 90.0,
            axis: ArrayLike = (0.0, 0.0, 1.0), centre: ArrayLike = (0.0, 0.0, 0.0),
            reference: ArrayLike | None = None, n_around: int = 96,
            n_along: int = 48) -> LVMesh:
    """An ellipsoidal LV cup cut by a tilted base plane, as a triangle mesh.

    Parameters
    ----------
    semi_axes : (float, float, float)
        a, b (short axes, along the frame's x' and y') and c (long axis), mm.
    cut_mm : float
        Where the base plane crosses the long axis, mm above the ellipsoid's centre
        (``-c < cut_mm < c``).
    tilt_deg : float
        Angle between the base plane's normal and the long axis, degrees (0: a plane
        perpendicular to the axis; at most 60).
    tilt_about_deg : float
        Azimuth (from x' towards y') of the direction the normal tilts to, degrees.
    axis : array_like, shape (3,)
        World direction of the long axis, apex -> base.
    centre : array_like, shape (3,)
        World position of the ellipsoid's centre, mm.
    reference : array_like, shape (3,), optional
        World direction of x' (see :class:`~heartspline.geometry.AxisFrame`).
    n_around, n_along : int
        Vertices per rim ring and rings from the apex to the rim (inclusive).

    Returns
    -------
    LVMesh
        Vertices uniform in polar angle along each meridian (denser at the apex, like
        most generated meshes), the rim ring exactly in the base plane.

    Raises
    ------
    InputError
        Non-positive semi-axes, a plane that misses the ellipsoid, a tilt above 60
        degrees, or fewer than 3 x 2 vertices.
    """
    a, b, c = (float(x) for x in semi_axes)
    if min(a, b, c) <= 0:
        raise InputError(f"semi-axes must be > 0 mm; got {semi_axes}")
    if not -c < cut_mm < c:
        raise InputError(f"the base plane must cross the long axis inside the ellipsoid "
                         f"(-{c:g} < cut_mm < {c:g}); got cut_mm={cut_mm}")
    if not 0.0 <= tilt_deg <= 60.0:
        raise InputError(f"tilt_deg must be in [0, 60] degrees; got {tilt_deg}")
    if n_around < 3 or n_along < 2:
        raise InputError(f"need n_around >= 3 and n_along >= 2; got {n_around}, {n_along}")
    n, d = _plane(tilt_deg, tilt_about_deg, cut_mm)
    if n[2] * c - d <= 0:
        raise InputError(f"a base plane tilted {tilt_deg} degrees at cut_mm={cut_mm} passes "
                         "above the ellipsoid's top pole; lower the tilt or the cut")
    frame = AxisFrame(origin=np.asarray(centre, dtype=float), axis=np.asarray(axis, dtype=float),
                      reference=None if reference is None else np.asarray(reference, dtype=float))
    phi = 2.0 * np.pi * np.arange(n_around) / n_around
    psi_rim = _rim_angle(a, b, c, n, d, phi)
    frac = np.arange(1, n_along + 1) / n_along
    psi = psi_rim[:, None] * frac[None, :]
    ring = np.stack([a * np.sin(psi) * np.cos(phi)[:, None],
                     b * np.sin(psi) * np.sin(phi)[:, None], -c * np.cos(psi)], axis=-1)
    # Put the rim exactly in the plane (bisection leaves ~1e-14 mm).
    rim = ring[:, -1]
    ring[:, -1] = rim - ((rim @ n) - d)[:, None] * n
    local = np.concatenate([[[0.0, 0.0, -c]], ring.reshape(-1, 3)])
    ids = 1 + np.arange(n_around * n_along).reshape(n_around, n_along)
    right = np.roll(ids, -1, axis=0)
    quads_a = np.stack([ids[:, :-1], right[:, :-1], right[:, 1:]], -1).reshape(-1, 3)
    quads_b = np.stack([ids[:, :-1], right[:, 1:], ids[:, 1:]], -1).reshape(-1, 3)
    fan = np.stack([np.zeros(n_around, int), right[:, 0], ids[:, 0]], -1)
    faces = np.concatenate([fan, quads_a, quads_b]).astype(np.intp)
    world_n = frame.directions_to_world(n)
    truth = {
        "volume_ml": cut_ellipsoid_volume_ml((a, b, c), n, d),
        "apex_mm": frame.to_world([0.0, 0.0, -c]).tolist(),
        "axis": frame.axis.tolist(),
        "rim_normal": world_n.tolist(),
        "rim_point_mm": frame.to_world([0.0, 0.0, cut_mm]).tolist(),
        "semi_axes_mm": [a, b, c], "tilt_deg": float(tilt_deg), "cut_mm": float(cut_mm),
    }
    return LVMesh(frame.to_world(local), faces, frame, truth)


def lv_mesh_pair(semi_axes: tuple[float, float, float] = (25.0, 22.0, 45.0), *,
                 wall_mm: float = 8.0, **kwargs: Any) -> tuple[LVMesh, LVMesh]:
    """Endocardium and epicardium, the epicardium ``wall_mm`` larger on every semi-axis.

    Both are cut by the same base plane (``cut_mm``, ``tilt_deg``... as in
    :func:`lv_mesh`); the epicardium's semi-axes are the cavity's plus ``wall_mm``.

    Returns
    -------
    (LVMesh, LVMesh)
        Endocardium, epicardium.
    """
    if wall_mm <= 0:
        raise InputError(f"wall_mm must be > 0 mm; got {wall_mm}")
    epi_axes = (semi_axes[0] + wall_mm, semi_axes[1] + wall_mm, semi_axes[2] + wall_mm)
    return lv_mesh(semi_axes, **kwargs), lv_mesh(epi_axes, **kwargs)
