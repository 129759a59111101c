r"""The value every phantom module shares: a star-shaped closed surface and its radius.

This module is the bottom floor of :mod:`heartspline.phantom`: it holds the surface's
parameters and the analytic radius with its derivatives, and imports nothing else of the
subpackage. :mod:`~heartspline.phantom.measure` (volume, area) and
:mod:`~heartspline.phantom.closest` (exact distance) build on :class:`StarSurface`;
:class:`~heartspline.phantom.shapes.AnalyticSurface` adds them as methods on top.

A surface lives in a local :class:`~heartspline.geometry.AxisFrame` (x', y', z'), z' along
the long axis from the apex (``z_apex``) to the base (``z_base``), ``H = z_base - z_apex``.
With ``s = (z' - z_apex) / H`` in [0, 1] and theta measured in the local (x', y') plane
(eq. 5 of the paper), the radius is

.. math::

    r(\theta, z)^2 = s \, (1 - s)^{c} \, Q(s) \, e^{2 E(\theta, s)}, \qquad
    E = \sum_{k \ge 1} \big(a_k(s) \cos k\theta + b_k(s) \sin k\theta\big)
        + \sum_j A_j \, w\!\big(\Delta\theta_j / \omega_j\big)\,
          w\!\big((z - z_j) / h_j\big),

where ``Q`` (``profile``, mm^2, ascending powers of s) is positive on [0, 1], ``c`` is 1
for a surface closed at the top (a second pole, e.g. an ellipsoid) and 0 for one cut by
the flat base plane (then the base is capped by the disc ``rho <= r(theta, z_base)``),
``a_k``, ``b_k`` are polynomials in s (``fourier_cos[k-1]``, ``fourier_sin[k-1]``) and the
bumps use the compact C^3 window ``w(u) = cos^4(pi u / 2)`` for ``|u| < 1``, 0 elsewhere
(:class:`Bump`). The radius is exactly unchanged outside a bump's support. ``r -> 0`` like
``sqrt(s)`` at the apex pole, so the solid is ``{z_apex <= z' <= z_base, rho <= r}``.

Everything numeric is done in the parameter ``tau`` in [0, 1] with ``s = tau^2`` (open
top) or ``s = sin^2(pi tau / 2)`` (closed top): ``r = m(tau) G(theta, s)`` with ``m = tau``
or ``sin(pi tau) / 2`` and ``G = sqrt(Q) e^E`` smooth and positive, so the square-root
singularity at the poles is gone and every integrand (``measure``) and Newton step
(``closest``) is smooth.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Self

import numpy as np
from numpy.polynomial import polynomial as npoly
from numpy.typing import ArrayLike

from heartspline._typing import BoolArray, FloatArray
from heartspline.errors import InputError
from heartspline.geometry import AxisFrame, theta_of

__all__ = ["Bump", "StarSurface"]

TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Bump:
    """A smooth local bulge of the log-radius with compact support.

    ``E += amplitude * w(dtheta / half_width_theta) * w((z - z0) / half_width_z)`` with
    ``w(u) = cos^4(pi u / 2)`` for ``|u| < 1`` and 0 elsewhere (C^3; the radius is
    multiplied by ``exp(amplitude)`` at the centre, so 0.05 is a bulge of about 5 %).

    Parameters
    ----------
    theta0 : float
        Angular centre, radians (local frame).
    z0 : float
        Centre along the axis, local z' mm.
    half_width_theta : float
        Angular half width of the support, radians, in (0, pi].
    half_width_z : float
        Half height of the support, mm, > 0.
    amplitude : float
        Peak log-radius change (dimensionless); negative values make a dent.
    """

    theta0: float
    z0: float
    half_width_theta: float
    half_width_z: float
    amplitude: float

    def __post_init__(self) -> None:
        if not 0.0 < self.half_width_theta <= np.pi:
            raise InputError(f"bump half_width_theta must be in (0, pi] rad; got "
                             f"{self.half_width_theta}")
        if not self.half_width_z > 0.0:
            raise InputError(f"bump half_width_z must be > 0 mm; got {self.half_width_z}")

    def to_dict(self) -> dict[str, float]:
        """Plain JSON-ready parameters (radians, mm)."""
        return {"theta0": float(self.theta0), "z0": float(self.z0),
                "half_width_theta": float(self.half_width_theta),
                "half_width_z": float(self.half_width_z), "amplitude": float(self.amplitude)}


def _window(u: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``w(u) = cos^4(pi u / 2)`` on |u| < 1 (else 0) and its first two derivatives in u."""
    inside = np.abs(u) < 1.0
    a = 0.5 * np.pi * np.where(inside, u, 1.0)
    c, s = np.cos(a), np.sin(a)
    k = 0.5 * np.pi
    w = np.where(inside, c**4, 0.0)
    w1 = np.where(inside, -4.0 * c**3 * s * k, 0.0)
    w2 = np.where(inside, (12.0 * c**2 * s**2 - 4.0 * c**4) * k * k, 0.0)
    return w, w1, w2


@dataclass(frozen=True)
class _Eval:
    """Radius and its derivatives in (theta, tau) at a set of points (internal)."""

    r: FloatArray
    r_t: FloatArray        # d r / d theta
    r_u: FloatArray        # d r / d tau
    z: FloatArray
    z_u: FloatArray
    r_tt: FloatArray | None = None
    r_tu: FloatArray | None = None
    r_uu: FloatArray | None = None
    z_uu: FloatArray | None = None


@dataclass(frozen=True)
class StarSurface:
    """Parameters and analytic radius of a closed star-shaped surface about a long axis.

    See the module docstring for the formula. This is the geometry only (evaluation,
    inside tests, sampling, serialisation); the measures and the exact distance live in
    :mod:`~heartspline.phantom.measure` and :mod:`~heartspline.phantom.closest` and are
    methods of the public subclass :class:`~heartspline.phantom.shapes.AnalyticSurface`.
    Instances are immutable; build variants with :func:`dataclasses.replace`.

    Parameters
    ----------
    frame : AxisFrame
        Local frame; z' runs along ``frame.axis`` (apex -> base).
    z_apex, z_base : float
        Local z' of the apex pole and of the base plane (or top pole), mm; ``z_base > z_apex``.
    profile : tuple of float
        Coefficients of Q(s), mm^2, ascending powers of s; Q > 0 on [0, 1].
    closed_top : bool
        True: a second pole at ``z_base`` (factor ``1 - s``), no cap. False: cut by the base
        plane and capped by a flat disc.
    fourier_cos, fourier_sin : tuple of tuple of float
        ``fourier_cos[k-1]`` are the ascending coefficients in s of a_k(s) (dimensionless,
        a log-radius modulation); likewise b_k. Coefficients with a zero constant term keep
        the cross-sections near the apex circular (a C^2 apex).
    bumps : tuple of Bump
        Local bulges (see :class:`Bump`).
    """

    frame: AxisFrame
    z_apex: float
    z_base: float
    profile: tuple[float, ...]
    closed_top: bool = False
    fourier_cos: tuple[tuple[float, ...], ...] = ()
    fourier_sin: tuple[tuple[float, ...], ...] = ()
    bumps: tuple[Bump, ...] = ()
    _q: FloatArray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.z_apex) and np.isfinite(self.z_base)
                and self.z_base > self.z_apex):
            raise InputError(f"z_base must be finite and above z_apex; got z_apex="
                             f"{self.z_apex}, z_base={self.z_base}")
        q = np.asarray(self.profile, dtype=float).reshape(-1)
        if q.size == 0 or not np.all(np.isfinite(q)):
            raise InputError(f"profile must hold finite polynomial coefficients; got "
                             f"{self.profile}")
        grid = np.linspace(0.0, 1.0, 4001)
        qmin = float(npoly.polyval(grid, q).min())
        if qmin <= 0.0:
            raise InputError(f"profile Q(s) must be positive on [0, 1]; its minimum is "
                             f"{qmin:.4g} mm^2; change the coefficients {q.tolist()}")
        object.__setattr__(self, "_q", q)
        object.__setattr__(self, "profile", tuple(float(v) for v in q))
        for name in ("fourier_cos", "fourier_sin"):
            coeffs = tuple(tuple(float(v) for v in row) for row in getattr(self, name))
            object.__setattr__(self, name, coeffs)
        object.__setattr__(self, "bumps", tuple(self.bumps))

    # -- basic geometry ---------------------------------------------------------------
    @property
    def height(self) -> float:
        """Length along the axis ``z_base - z_apex``, mm."""
        return float(self.z_base - self.z_apex)

    @property
    def apex_world(self) -> FloatArray:
        """World position of the apex pole, shape (3,), mm."""
        return self.frame.to_world(np.array([0.0, 0.0, self.z_apex]))

    @property
    def base_world(self) -> FloatArray:
        """World position of the axis point on the base plane (or top pole), shape (3,)."""
        return self.frame.to_world(np.array([0.0, 0.0, self.z_base]))

    def _s_of_tau(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        if self.closed_top:
            h = 0.5 * np.pi
            return (np.sin(h * tau) ** 2, h * np.sin(np.pi * tau),
                    2.0 * h * h * np.cos(np.pi * tau))
        return tau * tau, 2.0 * tau, np.full_like(tau, 2.0)

    def _tau_of_s(self, s: FloatArray) -> FloatArray:
        s = np.clip(s, 0.0, 1.0)
        if self.closed_top:
            return np.asarray(np.arcsin(np.sqrt(s)) / (0.5 * np.pi))
        return np.asarray(np.sqrt(s))

    def _m_of_tau(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        if self.closed_top:
            return (0.5 * np.sin(np.pi * tau), 0.5 * np.pi * np.cos(np.pi * tau),
                    -0.5 * np.pi**2 * np.sin(np.pi * tau))
        return tau, np.ones_like(tau), np.zeros_like(tau)

    def _log_g(self, theta: FloatArray, s: FloatArray, order: int) -> list[FloatArray]:
        """Compute lambda = log G = 0.5 log Q(s) + E(theta, s) and derivatives.

        Returns [lam] (order 0), + [lam_t, lam_s] (1), + [lam_tt, lam_ts, lam_ss] (2).
        """
        q0 = npoly.polyval(s, self._q)
        lam = 0.5 * np.log(q0)
        zeros = np.zeros_like(s)
        lt = ls = ltt = lts = lss = zeros  # every update below is out of place
        if order >= 1:
            dq = npoly.polyder(self._q)
            q1 = npoly.polyval(s, dq) if dq.size else zeros
            ls = 0.5 * q1 / q0
            if order >= 2:
                ddq = npoly.polyder(self._q, 2)
                q2 = npoly.polyval(s, ddq) if ddq.size else zeros
                lss = 0.5 * (q2 / q0 - (q1 / q0) ** 2)
        for sign, table in ((0, self.fourier_cos), (1, self.fourier_sin)):
            for k0, coeffs in enumerate(table):
                k = k0 + 1
                c = np.asarray(coeffs)
                if not c.size:
                    continue
                trig = np.sin(k * theta) if sign else np.cos(k * theta)
                p0 = npoly.polyval(s, c)
                lam = lam + p0 * trig
                if order >= 1:
                    dtrig = k * np.cos(k * theta) if sign else -k * np.sin(k * theta)
                    p1 = npoly.polyval(s, npoly.polyder(c)) if c.size > 1 else zeros
                    lt = lt + p0 * dtrig
                    ls = ls + p1 * trig
                    if order >= 2:
                        p2 = npoly.polyval(s, npoly.polyder(c, 2)) if c.size > 2 else zeros
                        ltt = ltt - k * k * p0 * trig
                        lts = lts + p1 * dtrig
                        lss = lss + p2 * trig
        h = self.height
        zz = (self.z_apex + h * s).ravel()
        n_out = (1, 3, 6)[order]
        flat = [np.array(a, dtype=float).ravel() for a in (lam, lt, ls, ltt, lts, lss)[:n_out]]
        th_flat = np.broadcast_to(theta, s.shape).ravel()
        for b in self.bumps:
            uz = (zz - b.z0) / b.half_width_z
            idx = np.flatnonzero(np.abs(uz) < 1.0)
            if idx.size == 0:
                continue
            dth = np.mod(th_flat[idx] - b.theta0 + np.pi, TWO_PI) - np.pi
            ua = dth / b.half_width_theta
            keep = np.abs(ua) < 1.0
            idx, ua, ub = idx[keep], ua[keep], uz[idx[keep]]
            if idx.size == 0:
                continue
            wa, wa1, wa2 = _window(ua)
            wb, wb1, wb2 = _window(ub)
            ka, kb, amp = 1.0 / b.half_width_theta, h / b.half_width_z, b.amplitude
            flat[0][idx] += amp * wa * wb
            if order >= 1:
                flat[1][idx] += amp * wa1 * ka * wb
                flat[2][idx] += amp * wa * wb1 * kb
                if order >= 2:
                    flat[3][idx] += amp * wa2 * ka * ka * wb
                    flat[4][idx] += amp * wa1 * wb1 * ka * kb
                    flat[5][idx] += amp * wa * wb2 * kb * kb
        return [a.reshape(s.shape) for a in flat]

    def _eval(self, theta: ArrayLike, tau: ArrayLike, order: int = 1) -> _Eval:
        """r, z and their derivatives in (theta, tau); order 0, 1 or 2."""
        th = np.asarray(theta, dtype=float)
        ta = np.asarray(tau, dtype=float)
        th, ta = np.broadcast_arrays(th, ta)
        s, s1, s2 = self._s_of_tau(ta)
        m, m1, m2 = self._m_of_tau(ta)
        parts = self._log_g(th, s, order)
        g = np.exp(parts[0])
        z = self.z_apex + self.height * s
        z_u = self.height * s1
        r = m * g
        if order == 0:
            zero = np.zeros_like(r)
            return _Eval(r, zero, zero, z, z_u)
        lt, ls = parts[1], parts[2]
        g_t, g_s = g * lt, g * ls
        g_u = g_s * s1
        r_t = m * g_t
        r_u = m1 * g + m * g_u
        if order == 1:
            return _Eval(r, r_t, r_u, z, z_u)
        ltt, lts, lss = parts[3], parts[4], parts[5]
        g_tt = g * (ltt + lt * lt)
        g_ts = g * (lts + lt * ls)
        g_ss = g * (lss + ls * ls)
        g_uu = g_ss * s1 * s1 + g_s * s2
        g_tu = g_ts * s1
        return _Eval(r, r_t, r_u, z, z_u,
                     r_tt=m * g_tt, r_tu=m1 * g_t + m * g_tu,
                     r_uu=m2 * g + 2.0 * m1 * g_u + m * g_uu, z_uu=self.height * s2)

    def _s_of_z(self, z: ArrayLike, *, check: bool = True) -> FloatArray:
        zz = np.asarray(z, dtype=float)
        s = (zz - self.z_apex) / self.height
        if check and (np.any(s < -1e-12) or np.any(s > 1.0 + 1e-12)):
            raise InputError(f"z must lie in [z_apex, z_base] = [{self.z_apex}, {self.z_base}] "
                             f"mm (local frame); got values in [{np.min(zz)}, {np.max(zz)}]")
        return np.asarray(np.clip(s, 0.0, 1.0))

    # -- public evaluation ------------------------------------------------------------
    def radius(self, theta: ArrayLike, z: ArrayLike) -> FloatArray:
        """Radius r(theta, z), mm.

        Parameters
        ----------
        theta : array_like
            Angle in the local frame, radians (any real; periodic).
        z : array_like
            Local z' in [z_apex, z_base], mm; broadcast with ``theta``.

        Returns
        -------
        ndarray
            r >= 0, mm; 0 at the poles.
        """
        tau = self._tau_of_s(self._s_of_z(z))
        return self._eval(theta, tau, order=0).r

    def points(self, theta: ArrayLike, z: ArrayLike) -> FloatArray:
        """World points of the lateral surface at (theta, z), shape (..., 3), mm."""
        th = np.asarray(theta, dtype=float)
        zz = np.asarray(z, dtype=float)
        th, zz = np.broadcast_arrays(th, zz)
        r = self.radius(th, zz)
        local = np.stack([r * np.cos(th), r * np.sin(th), zz], axis=-1)
        return self.frame.to_world(local)

    def _local_cyl(self, points: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        p = np.asarray(points, dtype=float)
        if p.shape[-1:] != (3,):
            raise InputError(f"points must have shape (..., 3) (x, y, z) mm; got {p.shape}")
        q = self.frame.to_local(p)
        return np.hypot(q[..., 0], q[..., 1]), theta_of(q[..., 0], q[..., 1]), q[..., 2]

    @cached_property
    def r_bound(self) -> float:
        """Upper bound of r over the surface, mm.

        1.02 x the largest of 128 x 96 samples plus 0.5 mm (the sampled maximum misses the
        true one by far less).
        """
        pts = self._start_grid[2]
        return float(1.02 * np.hypot(pts[:, 0], pts[:, 1]).max() + 0.5)

    def contains(self, points: ArrayLike) -> BoolArray:
        """Tell which world points (..., 3) are inside the closed solid or on its boundary."""
        return np.asarray(self.occupancy(points) > 0.0)

    def occupancy(self, points: ArrayLike) -> FloatArray:
        """1 strictly inside, 0.5 on the surface (lateral, poles or cap), 0 outside.

        The half weight on the boundary keeps sub-voxel samples that fall exactly on the
        flat base plane (common on axis-aligned grids) from biasing partial volumes.
        """
        rho, th, z = self._local_cyl(points)
        out = np.zeros(rho.shape, dtype=float)
        near = (z >= self.z_apex) & (z <= self.z_base) & (rho <= self.r_bound)
        if near.any():
            zn, rn = z[near], rho[near]
            tau = self._tau_of_s(self._s_of_z(zn, check=False))
            r = self._eval(th[near], tau, order=0).r
            strict = (rn < r) & (zn > self.z_apex) & (zn < self.z_base)
            out[near] = 0.5 * ((rn <= r).astype(float) + strict)
        return out

    def signed_radial_distance(self, points: ArrayLike) -> FloatArray:
        """``rho - r(theta, z)`` in mm: negative strictly inside, positive outside.

        Within ``z_apex <= z' <= z_base`` this is the radial (perpendicular to the axis)
        offset from the lateral surface, not the Euclidean distance. Outside that slab the
        value is ``max(rho - r(theta, clip(z)), distance to the slab) > 0``, so its sign
        agrees with :meth:`contains` everywhere.
        """
        rho, th, z = self._local_cyl(points)
        tau = self._tau_of_s(self._s_of_z(z, check=False))
        f = rho - self._eval(th, tau, order=0).r
        out = np.maximum(self.z_apex - z, z - self.z_base)
        return np.asarray(np.where(out > 0.0, np.maximum(f, out), f))

    def distance_estimate(self, points: ArrayLike) -> FloatArray:
        """First-order signed distance estimate, mm (negative inside), for band tests.

        ``(rho - r) / |grad(rho - r)|`` with ``|grad|^2 = 1 + (r_theta / rho)^2 + r_z^2``,
        combined by ``max`` with the signed distances to the base and apex planes; outside
        the cylinder ``rho <= r_bound`` it is the lower bound ``rho - r_bound``. It is
        exact for planes; elsewhere it may overestimate |distance| by a bounded factor
        (measured <= 1.3 within 10 mm of the heart's and the LV's surfaces, the worst cases
        inside near the apex), which the renderer's band margin (1.75 half diagonals)
        covers; the tests check the band against full supersampling.
        """
        rho, th, z = self._local_cyl(points)
        est = rho - self.r_bound  # lower bound of the distance outside the bounding cylinder
        near = est <= 0.0
        if near.any():
            rn, tn = rho[near], th[near]
            tau = self._tau_of_s(self._s_of_z(z[near], check=False))
            ev = self._eval(tn, tau, order=1)
            with np.errstate(divide="ignore", invalid="ignore"):
                r_z = np.where(ev.z_u > 0.0, ev.r_u / ev.z_u, np.inf)
                a = np.where(rn > 0.0, ev.r_t / rn, np.where(ev.r_t == 0.0, 0.0, np.inf))
                grad = np.sqrt(1.0 + a * a + r_z * r_z)
                est[near] = np.where(np.isfinite(grad), (rn - ev.r) / grad, 0.0)
        # The solid lies between the apex and base planes (a lower bound of the distance
        # outside them; inside, the plane distances cap the estimate near poles and cap).
        return np.asarray(np.maximum(est, np.maximum(self.z_apex - z, z - self.z_base)))

    @cached_property
    def _start_grid(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(theta, tau, local points) of a 128 x 96 sampling used to start Newton."""
        th = np.linspace(0.0, TWO_PI, 128, endpoint=False)
        ta = np.linspace(0.0, 1.0, 96)
        tt, uu = np.meshgrid(th, ta, indexing="ij")
        ev = self._eval(tt, uu, order=0)
        pts = np.stack([ev.r * np.cos(tt), ev.r * np.sin(tt), ev.z], axis=-1)
        return tt.ravel(), uu.ravel(), pts.reshape(-1, 3)

    # -- (de)serialisation ------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready parameters that rebuild the surface exactly (:meth:`from_dict`).

        The ``type`` tag is the public class name, ``"AnalyticSurface"``.
        """
        return {
            "type": "AnalyticSurface",
            "formula": "r^2 = s (1-s)^closed_top Q(s) exp(2 E(theta, s)), s = (z - z_apex)/H; "
                       "E = sum_k a_k(s) cos k theta + b_k(s) sin k theta + sum_j A_j "
                       "w(dtheta/half_width_theta) w((z - z0)/half_width_z), "
                       "w(u) = cos^4(pi u/2) on |u|<1",
            "frame": self.frame.to_dict(),
            "z_apex": float(self.z_apex), "z_base": float(self.z_base),
            "profile": list(self.profile), "closed_top": bool(self.closed_top),
            "fourier_cos": [list(c) for c in self.fourier_cos],
            "fourier_sin": [list(c) for c in self.fourier_sin],
            "bumps": [b.to_dict() for b in self.bumps],
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Self:
        """Inverse of :meth:`to_dict`."""
        if d.get("type") != "AnalyticSurface":
            raise InputError(f"expected a dict with type 'AnalyticSurface'; got type "
                             f"{d.get('type')!r}")
        return cls(frame=AxisFrame.from_dict(d["frame"]), z_apex=float(d["z_apex"]),
                   z_base=float(d["z_base"]), profile=tuple(d["profile"]),
                   closed_top=bool(d["closed_top"]),
                   fourier_cos=tuple(tuple(c) for c in d["fourier_cos"]),
                   fourier_sin=tuple(tuple(c) for c in d["fourier_sin"]),
                   bumps=tuple(Bump(**b) for b in d["bumps"]))
