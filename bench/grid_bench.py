"""Benchmark (issue 9, items 4 and 5): grid fits and evaluation beside splipy and scipy.

Not a test. Data: the exact 25 x 40 and 100 x 200 (angles x slices) grids of
``bench/_shapes.py``; cubic x cubic, a 16 x 12 net for least squares (as
``bench/fit_bench.py``), a net through every point for interpolation.

Fits (world points in, fitted object out, every conversion included):
heartspline ``fit(stack)`` (least squares; cylindrical) and ``fit(stack,
method="interpolate")``; heartspline's separable solve alone (``fitting.grid.fit_grid``
and ``interpolate_net`` on prepared data); splipy ``least_square_fit`` and
``interpolate`` of x, y, z (periodic u basis); scipy ``LSQBivariateSpline`` and
``RectBivariateSpline`` (s = 0) of r(theta, z) on the grid points (not periodic).

Evaluation of a model fitted to the 25 x 40 grid: a 200 x 200 grid of world points
(heartspline cylindrical and Cartesian ``evaluate_grid``, the cylindrical spline values
alone, splipy's surface, scipy's r(theta, z) with its cosines and sines); 40 000
scattered points (heartspline ``evaluate``, its spline values alone, and scipy
``NdBSpline`` on the same unwrapped net, values alone); ``analysis.measure``.

Every case runs its methods in alternating rounds in one process (round k runs each
method once, in turn), once with the default BLAS threads and once limited to one thread
(threadpoolctl); wall time, min and median over the rounds. The load average is printed
beside every table.

Usage::

    PYTHONPATH=src .venv/bin/python bench/grid_bench.py [--rounds 41] \\
        [--out docs/benchmarks_grid.md]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import scipy
from _shapes import FRAME, grid_data
from scipy.interpolate import LSQBivariateSpline, NdBSpline, RectBivariateSpline
from threadpoolctl import threadpool_info, threadpool_limits

import heartspline
from heartspline._atomic import atomic_open
from heartspline.analysis.measure import measure
from heartspline.fitting import fit
from heartspline.fitting.grid import fit_grid, interpolate_net
from heartspline.fitting.prepare import DEFAULT_SMOOTHING, knots_for, prepare
from heartspline.geometry import ContourStack
from heartspline.spline.knots import averaging, periodic_uniform

N_CTRL = (16, 12)
DEGREE = (3, 3)
N_EVAL = 200
N_SCATTER = 40_000
TWO_PI = 2.0 * np.pi
Case = list[tuple[str, Callable[[], Any]]]


def _cyl(p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.mod(np.arctan2(p[..., 1], p[..., 0]), TWO_PI), p[..., 2], np.hypot(p[..., 0],
                                                                                p[..., 1])


def fit_cases(n: int, m: int) -> Case:
    """Fit methods on the n x m grid."""
    grid = grid_data(n, m).grid
    assert grid is not None
    stack = ContourStack.from_grid(grid, FRAME)
    prep = prepare(grid.reshape(-1, 3), "cylindrical", frame=FRAME)
    ku, kv = knots_for(N_CTRL, DEGREE, True)
    u_axis = np.mod(prep.u.reshape(n, m)[:, 0], 1.0)
    v_axis = prep.v.reshape(n, m)[0]
    values = prep.values.reshape(n, m, -1)
    ku_i = periodic_uniform(n, 3)
    v_i = np.linspace(0.0, 1.0, m)
    kv_i = averaging(v_i, m, 3)
    z = grid[..., 2]
    cases: Case = [
        ("heartspline fit (lsq, cylindrical)",
         lambda: fit(stack, "cylindrical", DEGREE, N_CTRL)),
        ("heartspline fit_grid (separable solve alone)",
         lambda: fit_grid(u_axis, v_axis, values, ku, kv, DEGREE, True, prep.pole,
                          DEFAULT_SMOOTHING)),
        ("heartspline fit (interpolate, cylindrical)",
         lambda: fit(stack, "cylindrical", DEGREE, method="interpolate")),
        ("heartspline interpolate_net (solve alone)",
         lambda: interpolate_net(np.arange(n) / n, v_i, values, ku_i, kv_i, DEGREE, True)),
    ]
    try:
        from splipy import BSplineBasis
        from splipy.surface_factory import interpolate, least_square_fit
    except ImportError as exc:  # optional peer
        print(f"splipy skipped: {exc} (pip install splipy)")
    else:
        def splipy_lsq() -> Any:
            bu = BSplineBasis(4, np.arange(-3, N_CTRL[0] + 4) / N_CTRL[0], periodic=2)
            kvv = np.r_[[0.0] * 4, np.arange(1, N_CTRL[1] - 3) / (N_CTRL[1] - 3), [1.0] * 4]
            return least_square_fit(grid, [bu, BSplineBasis(4, kvv)],
                                    [np.arange(n) / n, np.linspace(0, 1, m)])

        def splipy_interp() -> Any:
            bu = BSplineBasis(4, np.arange(-3, n + 4) / n, periodic=2)
            return interpolate(grid, [bu, BSplineBasis(4, kv_i)], [np.arange(n) / n, v_i])

        cases += [("splipy least_square_fit", splipy_lsq), ("splipy interpolate", splipy_interp)]
    z0, z1 = float(z.min()), float(z.max())
    tx = np.linspace(0.0, TWO_PI, N_CTRL[0] - 2)[1:-1]
    ty = np.linspace(z0, z1, N_CTRL[1] - 2)[1:-1]

    def scipy_lsq() -> Any:
        t, zz, rr = _cyl(grid.reshape(-1, 3))
        return LSQBivariateSpline(t, zz, rr, tx, ty, bbox=[0.0, TWO_PI, z0, z1], kx=3, ky=3)

    def scipy_rect() -> Any:
        t, zz, rr = _cyl(grid)
        return RectBivariateSpline(t[:, 0], zz[0], rr, s=0)

    cases += [("scipy LSQBivariateSpline r(theta, z)", scipy_lsq),
              ("scipy RectBivariateSpline r(theta, z), s=0", scipy_rect)]
    return cases


def eval_cases() -> Case:
    """Evaluation methods on models fitted to the 25 x 40 grid."""
    d = grid_data(25, 40)
    assert d.grid is not None
    stack = ContourStack.from_grid(d.grid, FRAME)
    cyl = fit(stack, "cylindrical", DEGREE, N_CTRL)
    cart = fit(stack, "cartesian", DEGREE, N_CTRL)
    t = np.linspace(0.0, 1.0, N_EVAL)
    rng = np.random.default_rng(0)
    us, vs = rng.uniform(0, 1, N_SCATTER), rng.uniform(0, 1, N_SCATTER)
    s = cyl.surface
    assert s.lift_u is not None
    unwrapped = np.concatenate([s.control_points, s.control_points[:3] + s.lift_u])
    nd = NdBSpline((s.knots_u, s.knots_v), unwrapped, DEGREE)
    xi = np.stack([us, vs], axis=-1)
    theta, z, r = _cyl(d.points)
    z0, z1 = float(z.min()), float(z.max())
    lsq = LSQBivariateSpline(theta, z, r, np.linspace(0, TWO_PI, 14)[1:-1],
                             np.linspace(z0, z1, 10)[1:-1], bbox=[0, TWO_PI, z0, z1])
    th_e, z_e = np.linspace(0.0, TWO_PI, N_EVAL), np.linspace(z0, z1, N_EVAL)

    def scipy_grid() -> np.ndarray:
        rr = lsq(th_e, z_e)
        tt = th_e[:, None]
        return np.stack([rr * np.cos(tt), rr * np.sin(tt), np.broadcast_to(z_e, rr.shape)], -1)

    cases: Case = [
        ("heartspline cylindrical evaluate_grid 200^2", lambda: cyl.evaluate_grid(t, t)),
        ("heartspline cartesian evaluate_grid 200^2", lambda: cart.evaluate_grid(t, t)),
        ("heartspline spline values alone, grid 200^2", lambda: s.evaluate_grid(t, t)),
        ("scipy LSQBivariateSpline r(theta, z) -> xyz, grid 200^2", scipy_grid),
    ]
    try:
        from splipy.surface_factory import least_square_fit  # noqa: F401 (availability)
    except ImportError:
        pass
    else:
        from splipy import BSplineBasis
        from splipy.surface_factory import least_square_fit as lsf
        bu = BSplineBasis(4, np.arange(-3, N_CTRL[0] + 4) / N_CTRL[0], periodic=2)
        kvv = np.r_[[0.0] * 4, np.arange(1, N_CTRL[1] - 3) / (N_CTRL[1] - 3), [1.0] * 4]
        sp = lsf(d.grid, [bu, BSplineBasis(4, kvv)], [np.arange(25) / 25, np.linspace(0, 1, 40)])
        cases.append(("splipy surface(t, t), grid 200^2", lambda: sp(t, t)))
    cases += [
        ("heartspline cylindrical evaluate, 40 000 points", lambda: cyl.evaluate(us, vs)),
        ("heartspline spline values alone, 40 000 points", lambda: s.evaluate(us, vs)),
        ("scipy NdBSpline same net, values alone, 40 000 points", lambda: nd(xi)),
        ("heartspline measure (volume, areas, length)", lambda: measure(cyl)),
    ]
    return cases


def run(cases: Case, rounds: int) -> dict[str, dict[str, tuple[float, float]]]:
    """{threads: {method: (min s, median s)}}, alternating methods within each round."""
    out: dict[str, dict[str, tuple[float, float]]] = {}
    for label, limit in (("default", None), ("1 thread", 1)):
        times: dict[str, list[float]] = {name: [] for name, _ in cases}
        with threadpool_limits(limits=limit, user_api="blas"):
            for _, fn in cases:  # warm-up: caches, imports, first-call costs
                fn()
            for _ in range(rounds):
                for name, fn in cases:
                    t0 = time.perf_counter()
                    fn()
                    times[name].append(time.perf_counter() - t0)
        out[label] = {k: (min(v), statistics.median(v)) for k, v in times.items()}
    return out


def table(title: str, res: dict[str, dict[str, tuple[float, float]]], load: tuple[float, ...]
          ) -> str:
    lines = [f"### {title}", "",
             f"load average before / after: {load[0]:.2f} / {os.getloadavg()[0]:.2f}", "",
             "| method | min ms | median ms | min ms, 1 BLAS thread | median ms, 1 thread |",
             "|---|---|---|---|---|"]
    for name in res["default"]:
        a, b = res["default"][name], res["1 thread"][name]
        lines.append(f"| {name} | {a[0] * 1e3:.3f} | {a[1] * 1e3:.3f} | {b[0] * 1e3:.3f} | "
                     f"{b[1] * 1e3:.3f} |")
    return "\n".join(lines)


def summary(results: dict[str, dict[str, dict[str, tuple[float, float]]]]) -> str:
    """The issue's targets against this run's minima (default BLAS threads; 1 thread)."""
    def ms(table_: str, method: str) -> str:
        r = results[table_]
        return (f"{r['default'][method][0] * 1e3:.3g} ms ({r['1 thread'][method][0] * 1e3:.3g} "
                "ms in one thread)")

    def ratio(table_: str) -> str:
        r = results[table_]
        lsq = "heartspline fit (lsq, cylindrical)"
        itp = "heartspline fit (interpolate, cylindrical)"
        return " / ".join(f"{r[s][itp][0] / r[s][lsq][0]:.2f}" for s in ("default", "1 thread"))

    ev = "Evaluation (model fitted to the 25 x 40 grid)"
    lines = ["| target (issue 9) | this run, min |", "|---|---|"]
    for n, m, goal in ((25, 40, "0.5"), (100, 200, "1")):
        t = f"Fit, {n} x {m} grid"
        lines += [
            f"| {n} x {m} least squares <= {goal} ms: whole `fit` | "
            f"{ms(t, 'heartspline fit (lsq, cylindrical)')} |",
            f"| {n} x {m} least squares: the separable solve | "
            f"{ms(t, 'heartspline fit_grid (separable solve alone)')}; splipy "
            f"{ms(t, 'splipy least_square_fit')} |",
            f"| {n} x {m} interpolation within 1.5 x of least squares: whole `fit` | "
            f"{ms(t, 'heartspline fit (interpolate, cylindrical)')}; {ratio(t)} x least "
            "squares (default; one thread) |"]
    lines += [
        f"| 200 x 200 cylindrical grid <= 1 ms | "
        f"{ms(ev, 'heartspline cylindrical evaluate_grid 200^2')} |",
        f"| scattered evaluate, 40 000 points, <= 5 ms | "
        f"{ms(ev, 'heartspline cylindrical evaluate, 40 000 points')}; NdBSpline values "
        f"{ms(ev, 'scipy NdBSpline same net, values alone, 40 000 points')} |",
        f"| `measure` on the grid path | {ms(ev, 'heartspline measure (volume, areas, length)')} |"]
    return "\n".join(lines)


#: glibc allocator settings that change the evaluation timings (printed with the results).
MALLOC_ENV = ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=41)
    ap.add_argument("--out", type=Path, help="write the markdown report here")
    args = ap.parse_args()
    blas = ", ".join(f"{i['internal_api']} {i.get('version')} ({i['num_threads']} threads)"
                     for i in threadpool_info() if i["user_api"] == "blas")
    cpu = next((ln.split(":", 1)[1].strip() for ln in
                Path("/proc/cpuinfo").read_text().splitlines() if ln.startswith("model name")),
               platform.processor())
    env = (f"python {platform.python_version()}, numpy {np.__version__}, scipy "
           f"{scipy.__version__}, heartspline {heartspline.__version__}; {os.cpu_count()} x "
           f"{cpu}; BLAS: {blas}; OPENBLAS_NUM_THREADS="
           f"{os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}; "
           + ", ".join(f"{k}={os.environ.get(k, 'unset')}" for k in MALLOC_ENV))
    print(env, flush=True)
    parts = ["# Grid fits and evaluation (issue 9, items 4 and 5)", "",
             "Generated by `bench/grid_bench.py` (its docstring says what is timed). Wall "
             f"time over {args.rounds} alternating rounds per setting, in one process, on a "
             "shared machine: compare methods within a table, not across runs.", "", env, "",
             "The evaluations allocate arrays of 0.3-1 MB; glibc hands those out as fresh "
             "pages (mmap) until the process has freed a larger block, and each fresh page "
             "faults on first touch, which is dear on this VM. In a short benchmark process "
             "that costs the 200 x 200 grid about half its time (measured 19:31 UTC, load "
             "1.5-2.2, mins in one BLAS thread: 1.04 ms as run here, 0.56 ms with "
             "`MALLOC_MMAP_THRESHOLD_=16777216 MALLOC_TRIM_THRESHOLD_=67108864`; scattered "
             "evaluate 4.78 -> 4.46 ms, `measure` 2.97 -> 2.37 ms). The library leaves the "
             "process's allocator alone; the variables are printed above.", ""]
    results = {}
    tables = []
    for title, make in [(f"Fit, {n} x {m} grid", lambda n=n, m=m: fit_cases(n, m))
                        for n, m in ((25, 40), (100, 200))] + [
            ("Evaluation (model fitted to the 25 x 40 grid)", eval_cases)]:
        load = os.getloadavg()
        results[title] = run(make(), args.rounds)
        tables += [table(title, results[title], load), ""]
        print(tables[-2], flush=True)
    parts += ["## Targets", "", summary(results), "", "## Tables", "", *tables]
    print(summary(results))
    if args.out:
        with atomic_open(args.out) as fh:
            fh.write("\n".join(parts))


if __name__ == "__main__":
    main()
