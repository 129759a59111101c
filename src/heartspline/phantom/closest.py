"""Exact point-to-surface distance for a :class:`StarSurface` (vectorised Newton).

For each query point q (local frame) the squared distance
``F(theta, tau) = |S(theta, tau) - q|^2 / 2`` to the lateral surface
``S = (r cos theta, r sin theta, z)`` is minimised over theta (periodic) and tau in [0, 1]:

1. start at the nearest node of a 128 x 96 (theta, tau) sampling of the surface (a k-d tree);
2. damped Newton with the exact Hessian (second derivatives of r are analytic), the shift
   ``mu >= 0`` making ``H + mu I`` positive definite and a backtracking line search so that
   F never increases; tau is clipped to [0, 1] and, where the base rim tau = 1 is active
   (the gradient points outwards), the step is taken along theta only;
3. iterate until every step is below 1e-13 (parameter units) or 60 iterations.

The lateral minimum is then compared with the other pieces of the surface: the apex pole,
the top pole (closed top) and the flat base cap of an open-top surface (its distance is
``|z - z_base|`` when the projection of q on the base plane falls inside the cap disc;
otherwise the nearest cap point is on the rim, already covered by tau = 1). The smallest
candidate is returned. Every candidate is the distance to a true surface point, so the
result never underestimates; at a converged interior minimum the residual is orthogonal
to the surface to ~1e-12, i.e. the distance is accurate to far better than 1e-6 mm unless
the start lies in the basin of a non-global local minimum (ruled out in the tests by
comparison with dense brute-force sampling).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import cKDTree

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import InputError
from heartspline.geometry import theta_of
from heartspline.phantom.surface import StarSurface

__all__ = ["closest_points"]

TWO_PI = 2.0 * np.pi


def _surface_local(surface: StarSurface, th: FloatArray, ta: FloatArray) -> FloatArray:
    ev = surface._eval(th, ta, order=0)
    return np.stack([ev.r * np.cos(th), ev.r * np.sin(th), ev.z], axis=-1)


def _newton(surface: StarSurface, q: FloatArray, th: FloatArray, ta: FloatArray,
            max_iter: int = 60) -> tuple[FloatArray, FloatArray]:
    active: IntArray = np.arange(len(q))
    for _ in range(max_iter):
        if active.size == 0:
            break
        t, u, p = th[active], ta[active], q[active]
        ev = surface._eval(t, u, order=2)
        assert ev.r_tt is not None and ev.r_tu is not None
        assert ev.r_uu is not None and ev.z_uu is not None
        c, s = np.cos(t), np.sin(t)
        d = np.stack([ev.r * c, ev.r * s, ev.z], axis=-1) - p
        st = np.stack([ev.r_t * c - ev.r * s, ev.r_t * s + ev.r * c, np.zeros_like(t)], -1)
        su = np.stack([ev.r_u * c, ev.r_u * s, ev.z_u], -1)
        stt = np.stack([(ev.r_tt - ev.r) * c - 2 * ev.r_t * s,
                        (ev.r_tt - ev.r) * s + 2 * ev.r_t * c, np.zeros_like(t)], -1)
        stu = np.stack([ev.r_tu * c - ev.r_u * s, ev.r_tu * s + ev.r_u * c,
                        np.zeros_like(t)], -1)
        suu = np.stack([ev.r_uu * c, ev.r_uu * s, ev.z_uu], -1)
        gt = np.sum(st * d, -1)
        gu = np.sum(su * d, -1)
        a = np.sum(st * st, -1) + np.sum(stt * d, -1)
        b = np.sum(st * su, -1) + np.sum(stu * d, -1)
        cc = np.sum(su * su, -1) + np.sum(suu * d, -1)
        lam_min = 0.5 * (a + cc) - np.sqrt(0.25 * (a - cc) ** 2 + b * b)
        mu = np.maximum(0.0, -lam_min) + 1e-12 * (np.abs(a) + np.abs(cc)) + 1e-30
        a1, c1 = a + mu, cc + mu
        det = a1 * c1 - b * b
        dt = -(c1 * gt - b * gu) / det
        du = -(a1 * gu - b * gt) / det
        rim = ((u >= 1.0) & (gu < 0.0)) | ((u <= 0.0) & (gu > 0.0))
        dt = np.where(rim, -gt / a1, dt)
        du = np.where(rim, 0.0, du)
        f0 = 0.5 * np.sum(d * d, -1)
        step = np.ones_like(t)
        accepted = np.zeros(t.shape, dtype=bool)
        nt, nu = t.copy(), u.copy()
        for _half in range(40):
            pending = ~accepted
            if not pending.any():
                break
            tt = t[pending] + step[pending] * dt[pending]
            uu = np.clip(u[pending] + step[pending] * du[pending], 0.0, 1.0)
            f1 = 0.5 * np.sum((_surface_local(surface, tt, uu) - p[pending]) ** 2, -1)
            ok = f1 <= f0[pending]
            idx = np.flatnonzero(pending)
            nt[idx[ok]], nu[idx[ok]] = tt[ok], uu[ok]
            accepted[idx[ok]] = True
            step[idx[~ok]] *= 0.5
        moved = np.maximum(np.abs(nt - t), np.abs(nu - u))
        th[active] = np.mod(nt, TWO_PI)
        ta[active] = nu
        active = active[accepted & (moved > 1e-13)]
    return th, ta


def closest_points(surface: StarSurface,
                   points: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Unsigned distance from world points to the closed surface and the nearest points.

    Parameters
    ----------
    surface : StarSurface
        The surface; every :class:`~heartspline.phantom.AnalyticSurface` is one.
    points : array_like, shape (..., 3)
        World mm.

    Returns
    -------
    distance : ndarray, shape (...)
        mm, accurate to ~1e-9 mm (see the module docstring).
    closest : ndarray, shape (..., 3)
        The nearest surface points (lateral surface, pole or base cap), world mm.
    """
    p = np.asarray(points, dtype=float)
    if p.shape[-1:] != (3,):
        raise InputError(f"points must have shape (..., 3) (x, y, z) mm; got {p.shape}")
    shape = p.shape[:-1]
    q = surface.frame.to_local(p.reshape(-1, 3))
    g_th, g_ta, g_pts = surface._start_grid
    _, nearest = cKDTree(g_pts).query(q)
    th, ta = _newton(surface, q, g_th[nearest].copy(), g_ta[nearest].copy())
    foot = _surface_local(surface, th, ta)
    dist = np.linalg.norm(foot - q, axis=-1)
    poles = [np.array([0.0, 0.0, surface.z_apex])]
    if surface.closed_top:
        poles.append(np.array([0.0, 0.0, surface.z_base]))
    for pole in poles:
        dp = np.linalg.norm(q - pole, axis=-1)
        better = dp < dist
        dist = np.where(better, dp, dist)
        foot[better] = pole
    if not surface.closed_top:
        rho = np.hypot(q[:, 0], q[:, 1])
        rim = surface._eval(theta_of(q[:, 0], q[:, 1]), np.ones(len(q)), order=0).r
        dc = np.where(rho <= rim, np.abs(q[:, 2] - surface.z_base), np.inf)
        better = dc < dist
        dist = np.where(better, dc, dist)
        foot[better] = np.column_stack([q[better, 0], q[better, 1],
                                        np.full(int(better.sum()), surface.z_base)])
    return dist.reshape(shape), surface.frame.to_world(foot).reshape(*shape, 3)
