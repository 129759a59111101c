"""Benchmark (issue 2): surface fitting, heartspline side by side with peer libraries.

Not a test. Shape and data: see ``bench/_shapes.py`` (truncated prolate spheroid a = 30,
c = 50 mm, apex z = 0, base z = 70, a 3.1 mm bump and a 0.5 mm cos(5 theta) ripple).
Cases: exact 25 x 40 and 100 x 200 (angles x slices) grids; 10^5 and 10^6 points
uniform by area with N(0, 0.5^2) mm noise per coordinate (seed 0). Cubic x cubic, a 16 x 12
control-point budget (or the nearest knot count a peer allows) for every method.

Per case and method: fit time (median, and min, of 7 repeats on grids, 5 for 10^5, 3 for 10^6;
one untimed warm-up first; world points in, fitted object out, every conversion
included), 200 x 200 evaluation time to world points (median), the area-weighted RMS,
the max and the RMS off the bump's support of the exact distance from the fitted
surface to the analytic one (each fitted surface sampled on a 301 x 301 grid of its
own parameters; samples outside the data-covered z range dropped; weights = a quarter
of the adjacent sample-cell areas),
and the peak extra memory of one fit: ``tracemalloc`` peak (Python and numpy
allocations) and the peak RSS increase (``malloc_trim(0)``, then ``VmHWM`` reset through
``/proc/self/clear_refs`` right before the fit, minus ``VmRSS`` then; same process).

Usage::

    .venv/bin/python bench/fit_bench.py [--json out.json] [--quick]
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import gc
import json
import os
import platform
import statistics
import time
import tracemalloc
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy
from _shapes import C_MM, FRAME, HEIGHT_MM, Data, errors, grid_data, scattered_data
from scipy import sparse
from scipy.interpolate import (
    LSQBivariateSpline,
    LSQSphereBivariateSpline,
    RectSphereBivariateSpline,
)
from threadpoolctl import threadpool_info, threadpool_limits

import heartspline
from heartspline.fitting import fit, fit_points
from heartspline.geometry import ContourStack

DEGREE = (3, 3)
N_CTRL = (16, 12)
N_EVAL = 200
N_DENSE = 301
END_MM = 5.0  # the apex and base ends of the data band, reported apart
Z_CENTRE = HEIGHT_MM - 20.0  # spheroid centre, z = c = 50 mm
TWO_PI = 2.0 * np.pi
_LIBC = ctypes.CDLL("libc.so.6")


class Skip(Exception):
    """A method does not apply to a case (the message says why)."""


@dataclass
class Method:
    """fit(data) -> object; evaluate(object, n) -> (n, n, 3) world points."""

    name: str
    fit: Callable[[Data], Any]
    evaluate: Callable[[Any, int], np.ndarray]


# -- heartspline ------------------------------------------------------------------------
def _hs(model: str) -> Method:
    def fit_(d: Data) -> Any:
        if d.grid is not None:
            return fit(ContourStack.from_grid(d.grid, FRAME), model, DEGREE, N_CTRL)
        return fit_points(d.points, model, DEGREE, N_CTRL, frame=FRAME)

    def eval_(m: Any, n: int) -> np.ndarray:
        t = np.linspace(0.0, 1.0, n)
        return np.asarray(m.evaluate_grid(t, t))

    return Method(f"heartspline {model}", fit_, eval_)


# -- the reference kernel: heartspline with numba's fused moments pass ---------------------
@contextmanager
def _compiled_moments() -> Iterator[None]:
    """Make heartspline's scattered fits sum their moments with the numba kernel."""
    from heartspline.fitting import _kernels, lsq

    if _kernels.compiled_moments() is None:
        raise Skip("numba is not installed (pip install heartspline[fast])")
    saved = lsq._COMPILED_MIN, lsq._COMPILED_MIN_CELLS
    lsq._COMPILED_MIN, lsq._COMPILED_MIN_CELLS = 0, 0
    try:
        yield
    finally:
        lsq._COMPILED_MIN, lsq._COMPILED_MIN_CELLS = saved


def _hs_numba(model: str) -> Method:
    """heartspline's fit with the fused numba moments kernel in place of numpy's."""
    plain = _hs(model)

    def fit_(d: Data) -> Any:
        if d.grid is not None:
            raise Skip("scattered fits only (grids are solved separably)")
        with _compiled_moments():
            return plain.fit(d)

    return Method(f"heartspline {model}, numba moments (reference kernel)", fit_,
                  plain.evaluate)


# -- scipy: r(theta, z) on a rectangle, not periodic ---------------------------------------
def _cyl(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.mod(np.arctan2(p[:, 1], p[:, 0]), TWO_PI), p[:, 2], np.hypot(p[:, 0], p[:, 1])


def _lsq_bivariate_fit(d: Data) -> Any:
    theta, z, r = _cyl(d.points)
    z0, z1 = float(z.min()), float(z.max())
    tx = np.linspace(0.0, TWO_PI, N_CTRL[0] - 2)[1:-1]   # 12 interior -> 16 coefficients
    ty = np.linspace(z0, z1, N_CTRL[1] - 2)[1:-1]        # 8 interior -> 12 coefficients
    spl = LSQBivariateSpline(theta, z, r, tx, ty, bbox=[0.0, TWO_PI, z0, z1], kx=3, ky=3)
    return spl, (z0, z1)


def _lsq_bivariate_eval(obj: Any, n: int) -> np.ndarray:
    spl, (z0, z1) = obj
    theta, z = np.linspace(0.0, TWO_PI, n), np.linspace(z0, z1, n)
    r = spl(theta, z)
    t = theta[:, None]
    return np.stack([r * np.cos(t), r * np.sin(t), np.broadcast_to(z, r.shape)], axis=-1)


# -- scipy: periodic least squares of r(theta, z), design matrix + sparse Cholesky ---------
# The reference of issue 9: the same 16 x 12 budget (16 periodic in theta, 12 clamped
# uniform in z over the data band), the N x K design matrix from scipy's
# BSpline.design_matrix (theta periodic), normal equations B^T B c = B^T r solved by
# scipy's sparse direct solver (SuperLU). No pole, no seam.
def _periodic_lsq(n_ctrl: tuple[int, int]) -> Callable[[Data], Any]:
    from scipy.interpolate import BSpline
    from scipy.sparse.linalg import spsolve

    def fit_(d: Data) -> Any:
        theta, z, r = _cyl(d.points)
        z0, z1 = float(z.min()), float(z.max())
        nu, nv = n_ctrl
        tu = np.arange(-3, nu + 4) / nu
        tv = np.r_[[0.0] * 3, np.linspace(0.0, 1.0, nv - 2), [1.0] * 3]
        bu = BSpline.design_matrix(theta / TWO_PI, tu, 3, extrapolate="periodic")
        bv = BSpline.design_matrix((z - z0) / (z1 - z0), tv, 3)
        rows = np.repeat(np.arange(len(r)), 16)
        cols = ((bu.indices.reshape(-1, 4) % nu)[:, :, None] * nv  # wrap: periodic
                + bv.indices.reshape(-1, 4)[:, None, :]).ravel()
        vals = (bu.data.reshape(-1, 4)[:, :, None] * bv.data.reshape(-1, 4)[:, None, :]).ravel()
        b = sparse.csr_array((vals, (rows, cols)), shape=(len(r), nu * nv))
        c = spsolve(sparse.csc_array(b.T @ b), b.T @ r)
        return BSpline(tv, c.reshape(nu, nv).T, 3), (tu, z0, z1, nu)

    return fit_


def _periodic_lsq_eval(obj: Any, n: int) -> np.ndarray:
    from scipy.interpolate import BSpline

    spl_v, (tu, z0, z1, nu) = obj
    t = np.linspace(0.0, 1.0, n)
    cv = spl_v(t)  # (n, nu): each column's v-curve at the z samples
    bu = BSpline.design_matrix(t, tu, 3, extrapolate="periodic").toarray()
    bu[:, :3] += bu[:, nu:]  # wrap the 3 extra functions of the periodic vector
    r = bu[:, :nu] @ cv.T  # (theta, z)
    th = TWO_PI * t[:, None]
    zz = np.broadcast_to(z0 + (z1 - z0) * t, r.shape)
    return np.stack([r * np.cos(th), r * np.sin(th), zz], axis=-1)


# -- scipy: spheres, on the spheroid's parametric colatitude -------------------------------
# A point is (g sin(phi) cos(lam), g sin(phi) sin(lam), z_c + c cos(phi)): phi =
# arccos((z - z_c) / c) depends on z only (a slice is a row of constant colatitude, which
# RectSphere's lattice needs), lam = theta, and the splined value g = r / sin(phi) is the
# equatorial radius a of the nominal spheroid (constant 30 mm without bump and ripple),
# smooth and single-valued at the apex pole. The peers get the truth's centre and c.
def _sphere_coords(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    theta, z, r = _cyl(p)
    cphi = np.clip((z - Z_CENTRE) / C_MM, -1.0, 1.0)
    phi = np.arccos(cphi)
    sphi = np.maximum(np.sqrt(1.0 - cphi * cphi), 1e-9)  # FITPACK needs weights > 0
    return phi, theta, r / sphi, sphi


def _sphere_eval(obj: Any, n: int) -> np.ndarray:
    spl, (phi0, phi1) = obj
    phi, lam = np.linspace(phi0, phi1, n), np.linspace(0.0, TWO_PI, n)
    r = spl(phi, lam) * np.sin(phi)[:, None]
    zz = np.broadcast_to((Z_CENTRE + C_MM * np.cos(phi))[:, None], r.shape)
    return np.stack([r * np.cos(lam), r * np.sin(lam), zz], axis=-1)


def _rect_sphere_fit(d: Data, s: float) -> Any:
    if d.grid is None:
        raise Skip("needs a (colatitude, longitude) lattice: gridded cases only")
    phi, lam, g, _ = _sphere_coords(d.grid.reshape(-1, 3))
    n, m = d.grid.shape[:2]
    u = phi.reshape(n, m)[0, ::-1]                    # slices base -> apex: ascending
    v = lam.reshape(n, m)[:, 0]
    spl = RectSphereBivariateSpline(u, v, g.reshape(n, m)[:, ::-1].T, s=s)
    return spl, (float(u[0]), float(u[-1]))


def _rect_sphere_s(d: Data) -> tuple[float, str]:
    """Smoothing factor whose knot set is nearest the 16 x 12 budget (bisection on log s)."""
    target = N_CTRL[0] * N_CTRL[1]
    lo, hi = -12.0, 4.0
    best: tuple[float, float, str] = (np.inf, 0.0, "")
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        tu, tv = _rect_sphere_fit(d, 10.0**mid)[0].get_knots()
        nu, nv = len(tu) - 4, len(tv) - 4 - 3  # clamped colatitude; periodic longitude
        miss = abs(nu * nv - target)
        if miss < best[0]:
            best = (miss, 10.0**mid, f"s={10.0**mid:.2g}: {nu} x {nv} coefficients")
        lo, hi = (lo, mid) if nu * nv < target else (mid, hi)
    return best[1], best[2]


def _lsq_sphere_fit(d: Data) -> Any:
    if d.grid is not None:
        raise Skip("gridded cases use RectSphereBivariateSpline")
    phi, lam, g, w = _sphere_coords(d.points)
    phi0 = float(np.arccos((HEIGHT_MM - Z_CENTRE) / C_MM))
    tt = np.linspace(phi0, np.pi, N_CTRL[1] - 2)[1:-1]   # 8 interior colatitude knots
    tp = np.linspace(0.0, TWO_PI, N_CTRL[0] + 1)[1:-1]   # 15 interior: 16 periodic
    # weights sin(phi): residuals in g times sin(phi) are residuals in r (mm)
    spl = LSQSphereBivariateSpline(phi, lam, g, tt, tp, w=w)
    return spl, (phi0, float(phi.max()))


# -- splipy: tensor least squares of x, y, z (grids only), periodic in u -----------------
def _splipy() -> Method | str:
    try:
        from splipy import BSplineBasis
        from splipy.surface_factory import least_square_fit
    except ImportError as exc:  # optional peer
        return f"splipy not importable ({exc}); pip install splipy"

    def fit_(d: Data) -> Any:
        if d.grid is None:
            raise Skip("least_square_fit needs a tensor grid; splipy has no scattered fit")
        n, m = d.grid.shape[:2]
        bu = BSplineBasis(4, np.arange(-3, N_CTRL[0] + 4) / N_CTRL[0], periodic=2)
        kv = np.r_[[0.0] * 4, np.arange(1, N_CTRL[1] - 3) / (N_CTRL[1] - 3), [1.0] * 4]
        bv = BSplineBasis(4, kv)
        return least_square_fit(d.grid, [bu, bv], [np.arange(n) / n, np.linspace(0, 1, m)])

    def eval_(s: Any, n: int) -> np.ndarray:
        t = np.linspace(0.0, 1.0, n)
        return np.asarray(s(t, t))

    return Method("splipy least_square_fit", fit_, eval_)


# -- geomdl: NURBS-book A9.7, pure Python (grids only), clamped: seam column repeated ------
def _geomdl() -> Method | str:
    try:
        from geomdl import fitting as gfit
    except ImportError as exc:  # optional peer
        return f"geomdl not importable ({exc}); pip install geomdl"

    def fit_(d: Data) -> Any:
        if d.grid is None:
            raise Skip("approximate_surface needs a size_u x size_v grid; geomdl has no "
                       "scattered surface fit")
        closed = np.concatenate([d.grid, d.grid[:1]], axis=0)  # repeat angle 0 at 2 pi
        n, m = closed.shape[:2]
        return gfit.approximate_surface(closed.reshape(-1, 3).tolist(), n, m, 3, 3,
                                        ctrlpts_size_u=N_CTRL[0], ctrlpts_size_v=N_CTRL[1])

    def eval_(s: Any, n: int) -> np.ndarray:
        s.sample_size = n
        return np.asarray(s.evalpts).reshape(n, n, 3)

    return Method("geomdl approximate_surface", fit_, eval_)


# -- measurement ------------------------------------------------------------------------
def _rss_kib(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    return -1


def _memory(method: Method, d: Data) -> tuple[float, float]:
    """(tracemalloc peak MiB, peak RSS increase MiB or nan) of one fit."""
    rss = float("nan")
    gc.collect()
    _LIBC.malloc_trim(0)  # hand freed heap back, so the fit cannot reuse resident pages
    try:
        Path("/proc/self/clear_refs").write_text("5")
        before = _rss_kib("VmRSS")
        method.fit(d)
        rss = (_rss_kib("VmHWM") - before) / 1024.0
    except OSError:
        pass
    tracemalloc.start()
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    method.fit(d)
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    return peak / 2**20, rss


def _alternating(fns: list[Callable[[], Any]], repeats: int) -> list[tuple[float, float]]:
    """(median, min) wall seconds of each function, called in turn ``repeats`` times.

    Alternating (round r calls every function once) spreads the load of a shared
    machine evenly over the methods compared.
    """
    out: list[list[float]] = [[] for _ in fns]
    for _ in range(repeats):
        for i, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            out[i].append(time.perf_counter() - t0)
    return [(statistics.median(t), min(t)) for t in out]


def run_case(d: Data, methods: list[Method], repeats: int) -> list[dict[str, Any]]:
    rows, live, objs = [], [], []
    for m in methods:
        row: dict[str, Any] = {"case": d.name, "method": m.name, "load": os.getloadavg()[0]}
        try:
            objs.append(m.fit(d))  # warm-up, and the object that is measured
        except Skip as why:
            rows.append({**row, "skip": str(why)})
            print(f"  {m.name}: skipped ({why})", flush=True)
            continue
        live.append((m, row))
        rows.append(row)
    fast = [(m, row, o) for (m, row), o in zip(live, objs, strict=True)
            if not m.name.startswith("geomdl")]
    fits = _alternating([lambda m=m: m.fit(d) for m, _ in live], repeats)
    evals = _alternating([lambda m=m, o=o: m.evaluate(o, N_EVAL) for m, _, o in fast], 21)
    slow = {m.name: _alternating([lambda m=m, o=o: m.evaluate(o, N_EVAL)], 3)[0]
            for (m, _), o in zip(live, objs, strict=True) if m.name.startswith("geomdl")}
    ev = {m.name: t for (m, _, _), t in zip(fast, evals, strict=True)} | slow
    for ((m, row), o), (fit_s, fit_min) in zip(zip(live, objs, strict=True), fits,
                                                strict=True):
        row["fit_s"], row["fit_min_s"] = fit_s, fit_min
        row["eval_s"], row["eval_min_s"] = ev[m.name]
        dense = m.evaluate(o, N_DENSE)
        err = errors(dense, d.z_range)
        row["rms_mm"], row["max_mm"], row["rms_off_bump_mm"] = err
        lo, hi = d.z_range
        row["rms_apex_mm"] = errors(dense, (lo, lo + END_MM))[0]
        row["rms_base_mm"] = errors(dense, (hi - END_MM, hi))[0]
        row["tracemalloc_mib"], row["rss_mib"] = _memory(m, d)
        row["load_end"] = os.getloadavg()[0]
        print(f"  {m.name}: fit {row['fit_s'] * 1e3:.3g} ms (min {fit_min * 1e3:.3g}), eval "
              f"{row['eval_s'] * 1e3:.3g} ms, rms {row['rms_mm']:.4f} mm (off bump "
              f"{row['rms_off_bump_mm']:.4f}), max {row['max_mm']:.3f} mm, tracemalloc "
              f"{row['tracemalloc_mib']:.1f} MiB, rss {row['rss_mib']:.1f} MiB", flush=True)
    return rows


def _threads_note() -> str:
    """BLAS libraries and their default thread counts, for the table headers."""
    info = threadpool_info()
    libs = ", ".join(f"{i.get('internal_api')} {i.get('num_threads')} threads" for i in info
                     if i.get("user_api") == "blas")
    return (f"BLAS default: {libs or 'none found'}; OPENBLAS_NUM_THREADS="
            f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}")


def run_threads(cases: list[Data], repeats: int) -> list[dict[str, Any]]:
    """heartspline's scattered fit with the default BLAS threads and with one, alternating."""
    rows = []
    for d in cases:
        for model in ("cylindrical", "cartesian"):
            m = _hs(model)
            m.fit(d)

            def one(m: Method = m, d: Data = d) -> None:
                with threadpool_limits(limits=1, user_api="blas"):
                    m.fit(d)

            (dflt, dmin), (single, smin) = _alternating([lambda m=m, d=d: m.fit(d), one],
                                                        repeats)
            rows.append({"case": d.name, "method": m.name, "default_s": dflt,
                         "default_min_s": dmin, "one_s": single, "one_min_s": smin,
                         "load": os.getloadavg()[0]})
            print(f"  {d.name} {m.name}: default threads {dflt * 1e3:.4g} ms (min "
                  f"{dmin * 1e3:.4g}), one thread {single * 1e3:.4g} ms (min {smin * 1e3:.4g}),"
                  f" load {os.getloadavg()[0]:.2f}", flush=True)
    return rows


def run_big(repeats: int) -> list[dict[str, Any]]:
    """Big nets and 3e6 points: heartspline cylindrical against the design-matrix solve."""
    rows = []
    specs = [(10**6, (64, 48)), (10**6, (128, 96)), (3 * 10**6, (16, 12))]
    for n, net in specs:
        d = scattered_data(n)
        methods = [Method(f"heartspline cylindrical {net[0]}x{net[1]}",
                          lambda dd, net=net: fit_points(dd.points, "cylindrical", DEGREE, net,
                                                         frame=FRAME), _hs("").evaluate)]
        if net[0] * net[1] <= 64 * 48:  # the reference's SuperLU fill grows too fast beyond
            methods.append(Method(f"periodic LSQ r(theta,z) {net[0]}x{net[1]}",
                                  _periodic_lsq(net), _periodic_lsq_eval))
        print(f"\n## big: {d.name}, {net[0]} x {net[1]} net", flush=True)
        for m in methods:
            m.fit(d)
        times = _alternating([lambda m=m, d=d: m.fit(d) for m in methods], repeats)
        for m, (med, mn) in zip(methods, times, strict=True):
            peak, rss = _memory(m, d)
            rms = errors(m.evaluate(m.fit(d), N_DENSE), d.z_range)[0]
            rows.append({"case": f"{d.name} {net[0]}x{net[1]}", "method": m.name, "fit_s": med,
                         "fit_min_s": mn, "tracemalloc_mib": peak, "rss_mib": rss,
                         "rms_mm": rms, "load": os.getloadavg()[0]})
            print(f"  {m.name}: fit {med:.3g} s (min {mn:.3g}), rms {rms:.4f} mm, tracemalloc "
                  f"{peak:.1f} MiB, rss {rss:.1f} MiB, load {os.getloadavg()[0]:.2f}",
                  flush=True)
    return rows


def run_head_to_head(n: int, rounds: int) -> list[dict[str, Any]]:
    """Item 1 of issue 9 in one alternating run: numpy moments, numba's, scipy's fit.

    Wall and CPU seconds (``time.process_time``, less disturbed by other jobs) of each
    method, called in turn for ``rounds`` rounds after a warm-up.
    """
    d = scattered_data(n)
    methods = [_hs("cylindrical"), _hs_numba("cylindrical"), _hs("cartesian"),
               _hs_numba("cartesian"),
               Method("scipy LSQBivariateSpline r(theta,z)", _lsq_bivariate_fit,
                      _lsq_bivariate_eval)]
    live = []
    for m in methods:
        try:
            m.fit(d)
            live.append(m)
        except Skip as why:
            print(f"  {m.name}: skipped ({why})", flush=True)
    wall: list[list[float]] = [[] for _ in live]
    cpu: list[list[float]] = [[] for _ in live]
    load = [os.getloadavg()[0]]
    for _ in range(rounds):
        for i, m in enumerate(live):
            c0, w0 = time.process_time(), time.perf_counter()
            m.fit(d)
            cpu[i].append(time.process_time() - c0)
            wall[i].append(time.perf_counter() - w0)
        load.append(os.getloadavg()[0])
    rows = []
    for m, w, c in zip(live, wall, cpu, strict=True):
        rows.append({"case": d.name, "method": m.name, "wall_min_s": min(w),
                     "wall_s": statistics.median(w), "cpu_min_s": min(c),
                     "cpu_s": statistics.median(c), "load": min(load), "load_end": max(load)})
        print(f"  {m.name}: wall {min(w):.3f} / {statistics.median(w):.3f} s, CPU "
              f"{min(c):.3f} / {statistics.median(c):.3f} s (min / median)", flush=True)
    return rows


def table_head_to_head(rows: list[dict[str, Any]]) -> str:
    ref = next(r for r in rows if r["method"] == "heartspline cylindrical")
    return _conditioned_table(
        rows, ["method", "wall s min / median", "CPU s min / median", "CPU median x cyl"],
        lambda r: f"| {r['method']} | {r['wall_min_s']:.3f} / {r['wall_s']:.3f} | "
                  f"{r['cpu_min_s']:.3f} / {r['cpu_s']:.3f} | {r['cpu_s'] / ref['cpu_s']:.2f} |")


@contextmanager
def _bump_at(z0: float) -> Iterator[None]:
    """Move the truth's bump to height ``z0`` (mm) for the data and the error measure."""
    import _shapes

    saved = _shapes.SURFACE
    bump = dataclasses.replace(saved.bumps[0], z0=z0)
    _shapes.SURFACE = dataclasses.replace(saved, bumps=(bump,))
    try:
        yield
    finally:
        _shapes.SURFACE = saved


PHASES_MM = (30.0, 33.0, 36.0, 38.0, 40.0, 42.0, 44.0, 47.0, 50.0)


def run_phases(n: int) -> list[dict[str, Any]]:
    """Accuracy with the bump moved along the band (its phase against each knot set)."""
    rows = []
    methods = [_hs("cylindrical"), _hs("cartesian"),
               Method("periodic LSQ r(theta,z)", _periodic_lsq(N_CTRL), _periodic_lsq_eval)]
    for z0 in PHASES_MM:
        with _bump_at(z0):
            d = scattered_data(n)
            for m in methods:
                dense = m.evaluate(m.fit(d), N_DENSE)
                row = {"z0": z0, "method": m.name, "rms_mm": errors(dense, d.z_range)[0],
                       "rms_apex_mm": errors(dense, (0.0, END_MM))[0],
                       "rms_mid_mm": errors(dense, (END_MM, HEIGHT_MM - END_MM))[0],
                       "rms_base_mm": errors(dense, (HEIGHT_MM - END_MM, HEIGHT_MM))[0]}
                rows.append(row)
                print(f"  bump z0 {z0:g}: {m.name}: rms {row['rms_mm']:.4f} (apex "
                      f"{row['rms_apex_mm']:.4f}, mid {row['rms_mid_mm']:.4f}, base "
                      f"{row['rms_base_mm']:.4f})", flush=True)
    return rows


def table_phases(rows: list[dict[str, Any]]) -> str:
    names = list(dict.fromkeys(r["method"] for r in rows))
    lines = ["| bump z0 mm | " + " | ".join(f"{nm} RMS (apex / mid / base)" for nm in names)
             + " |", "|" + "---|" * (len(names) + 1)]
    for z0 in dict.fromkeys(r["z0"] for r in rows):
        cells = [r for r in rows if r["z0"] == z0]
        lines.append(f"| {z0:g} | " + " | ".join(
            f"{r['rms_mm']:.4f} ({r['rms_apex_mm']:.4f} / {r['rms_mid_mm']:.4f} / "
            f"{r['rms_base_mm']:.4f})" for r in cells) + " |")
    means = [statistics.mean(r["rms_mm"] for r in rows if r["method"] == nm) for nm in names]
    lines.append("| mean | " + " | ".join(f"{m:.4f}" for m in means) + " |")
    return "\n".join(lines)


def _conditions(rows: list[dict[str, Any]]) -> str:
    loads = [r[k] for r in rows for k in ("load", "load_end") if k in r]
    return (f"_load average {min(loads):.2f}-{max(loads):.2f} during these rows; "
            f"{_threads_note()}; heartspline fits limit BLAS to one thread inside "
            "(heartspline/_threads.py)_")


def _conditioned_table(rows: list[dict[str, Any]], columns: list[str],
                       line: Callable[[dict[str, Any]], str]) -> str:
    """A markdown table of ``rows`` (one ``line`` each) under the load they ran at."""
    return "\n".join([_conditions(rows), "", "| " + " | ".join(columns) + " |",
                      "|" + "---|" * len(columns), *map(line, rows)])


def table(rows: list[dict[str, Any]]) -> str:
    ref = next(r for r in rows if r["method"] == "heartspline cylindrical")

    def line(r: dict[str, Any]) -> str:
        if "skip" in r:
            return f"| {r['method']} | skipped: {r['skip']} |" + " |" * 12
        return (f"| {r['method']} | {r['fit_s'] * 1e3:.3g} ({r['fit_min_s'] * 1e3:.3g}) | "
                f"{r['fit_s'] / ref['fit_s']:.2g} | {r['eval_s'] * 1e3:.3g} "
                f"({r['eval_min_s'] * 1e3:.3g}) | {r['eval_s'] / ref['eval_s']:.2g} | "
                f"{r['rms_mm']:.4f} | {r['rms_mm'] / ref['rms_mm']:.2g} | {r['max_mm']:.3f} | "
                f"{r['rms_off_bump_mm']:.4f} | {r['rms_apex_mm']:.4f} | "
                f"{r['rms_base_mm']:.4f} | {r['tracemalloc_mib']:.1f} | {r['rss_mib']:.1f} | "
                f"{r['load']:.2f} |")

    return _conditioned_table(rows, [
        "method", "fit ms (min)", "x cyl", "eval 200^2 ms (min)", "x cyl", "RMS mm", "x cyl",
        "max mm", "RMS off bump mm", "RMS apex 5 mm", "RMS base 5 mm", "tracemalloc MiB",
        "RSS MiB", "load"], line)


def table_threads(rows: list[dict[str, Any]]) -> str:
    return _conditioned_table(
        rows, ["case", "method", "default BLAS threads ms (min)", "one thread ms (min)",
               "ratio", "load"],
        lambda r: f"| {r['case']} | {r['method']} | {r['default_s'] * 1e3:.4g} "
                  f"({r['default_min_s'] * 1e3:.4g}) | {r['one_s'] * 1e3:.4g} "
                  f"({r['one_min_s'] * 1e3:.4g}) | {r['default_s'] / r['one_s']:.2f} | "
                  f"{r['load']:.2f} |")


def table_big(rows: list[dict[str, Any]]) -> str:
    return _conditioned_table(
        rows, ["case", "method", "fit s (min)", "RMS mm", "tracemalloc MiB", "RSS MiB", "load"],
        lambda r: f"| {r['case']} | {r['method']} | {r['fit_s']:.3g} ({r['fit_min_s']:.3g}) | "
                  f"{r['rms_mm']:.4f} | {r['tracemalloc_mib']:.1f} | {r['rss_mib']:.1f} | "
                  f"{r['load']:.2f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="also write the rows as JSON here")
    ap.add_argument("--quick", action="store_true", help="grids and 10^5 only, 3 repeats")
    ap.add_argument("--scattered", action="store_true",
                    help="scattered cases only (with the thread and big-net sections)")
    ap.add_argument("--head-to-head", action="store_true",
                    help="only 10^6 points: numpy and numba moments and LSQBivariateSpline, "
                         "9 alternating rounds, wall and CPU time")
    ap.add_argument("--phases", action="store_true",
                    help="only the accuracy with the bump moved along the band (10^5 points)")
    args = ap.parse_args()
    if args.head_to_head:
        rows = run_head_to_head(10**6, 9)
        print("\n" + table_head_to_head(rows), flush=True)
        if args.json:
            args.json.write_text(json.dumps({"head_to_head": rows}, indent=1))
        return
    if args.phases:
        rows = run_phases(10**5)
        print("\n" + table_phases(rows), flush=True)
        if args.json:
            args.json.write_text(json.dumps({"phases": rows}, indent=1))
        return

    peers: list[Method] = [_hs("cylindrical"), _hs("cartesian"), _hs("radial"),
                           Method("scipy LSQBivariateSpline r(theta,z)", _lsq_bivariate_fit,
                                  _lsq_bivariate_eval)]
    for opt in (_splipy(), _geomdl()):
        if isinstance(opt, str):
            print(f"skipping optional peer: {opt}")
        else:
            peers.append(opt)
    print("SmoothSphereBivariateSpline not run: it picks its knots from a smoothing factor "
          "(no fixed 16 x 12 budget); LSQSphereBivariateSpline is its fixed-knot form.")
    cpu = next((ln.split(":", 1)[1].strip() for ln in
                Path("/proc/cpuinfo").read_text().splitlines() if ln.startswith("model name")),
               platform.processor())
    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy "
          f"{scipy.__version__}, heartspline {heartspline.__version__}; {os.cpu_count()} x "
          f"{cpu}; {_threads_note()}; load {os.getloadavg()}")
    cases: list[tuple[Data, int]] = []
    if not args.scattered:
        cases += [(grid_data(25, 40), 7), (grid_data(100, 200), 7)]
    cases += [(scattered_data(10**4), 7), (scattered_data(10**5), 5)]
    if not args.quick:
        cases.append((scattered_data(10**6), 3))
    all_rows: dict[str, list[dict[str, Any]]] = {"cases": []}
    for d, reps in cases:
        reps = 3 if args.quick else reps
        print(f"\n## {d.name} ({len(d.points)} points, z in {d.z_range})", flush=True)
        methods = list(peers)
        if d.grid is not None:
            s, what = _rect_sphere_s(d)
            methods.append(Method(f"scipy RectSphereBivariateSpline ({what})",
                                  lambda dd, s=s: _rect_sphere_fit(dd, s), _sphere_eval))
        else:
            methods.append(Method("scipy LSQSphereBivariateSpline", _lsq_sphere_fit,
                                  _sphere_eval))
            methods.append(Method("periodic LSQ r(theta,z) (scipy design matrix + SuperLU)",
                                  _periodic_lsq(N_CTRL), _periodic_lsq_eval))
            methods.append(_hs_numba("cylindrical"))
        rows = run_case(d, methods, reps)
        print("\n" + table(rows), flush=True)
        all_rows["cases"].extend(rows)
    print("\n## BLAS threads: heartspline scattered fits", flush=True)
    scattered = [d for d, _ in cases if d.grid is None]
    all_rows["threads"] = run_threads(scattered, 3 if args.quick else 5)
    print("\n" + table_threads(all_rows["threads"]), flush=True)
    if not args.quick:
        all_rows["big"] = run_big(3)
        print("\n## Big nets and 3 x 10^6 points\n\n" + table_big(all_rows["big"]), flush=True)
    if args.json:
        args.json.write_text(json.dumps(all_rows, indent=1))


if __name__ == "__main__":
    main()
