"""CPU time of a scattered fit, split into its stages (issue 9). Not a test.

The fit of ``bench/fit_bench.py`` (``fit_points`` on the benchmark spheroid, noise
0.5 mm, frame given) as its steps: ``prepare`` (the frame transform and cylindrical
coordinates, the meridian parametrisation, the channel split), ``check_graph`` and
``fit_prepared``, whose least squares splits into the per-cell moments (spans, local
coordinates and the sums), the Gram assembly from them, and the banded solve. Each
stage is timed by wrapping the function that does it; CPU seconds
(``time.process_time``) are far less disturbed by other jobs on a shared machine than
wall time, which is printed beside them with the load. Rounds alternate between the
default BLAS threads and one thread (``threadpoolctl``); min and median of each.

Usage::

    PYTHONPATH=src .venv/bin/python bench/fit_cpu.py [N] [NU NV] [--rounds R]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from contextlib import nullcontext
from functools import wraps
from typing import Any

from _shapes import FRAME, scattered_data
from threadpoolctl import threadpool_limits

from heartspline.fitting import lsq
from heartspline.fitting import prepare as prep_mod
from heartspline.fitting.prepare import check_graph, fit_prepared, knots_for, prepare
from heartspline.geometry.frames import AxisFrame

STAGES = ("to_local", "cylindrical", "meridian_parametrization", "data_channels",
          "_moments", "_normal_equations", "_band_order", "_reduced_solve")
_SPENT: dict[str, float] = {}


def _timed(owner: Any, name: str) -> None:
    """Replace ``owner.name`` by a wrapper that adds its CPU time to ``_SPENT[name]``."""
    func: Callable[..., Any] = getattr(owner, name)

    @wraps(func)
    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = time.process_time()
        try:
            return func(*args, **kwargs)
        finally:
            _SPENT[name] = _SPENT.get(name, 0.0) + time.process_time() - t0

    setattr(owner, name, timed)


def _one_round(points: Any, knots: tuple[Any, Any]) -> dict[str, float]:
    _SPENT.clear()
    w0 = time.perf_counter()
    c0 = time.process_time()
    prep = prepare(points, "cylindrical", frame=FRAME)
    c1 = time.process_time()
    in_prepare = {k: _SPENT.get(k, 0.0) for k in STAGES[:4]}
    check_graph(prep, points)  # (its subset's transforms are not prepare's stages)
    _SPENT.update(in_prepare)
    c2 = time.process_time()
    fit_prepared(prep, *knots, (3, 3), 1e-6)
    c3 = time.process_time()
    out = {"prepare": c1 - c0, "graph": c2 - c1, "fit": c3 - c2, "total": c3 - c0,
           "wall": time.perf_counter() - w0, **_SPENT}
    out["_normal_equations"] -= out["_moments"]  # the assembly alone
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n", nargs="?", type=float, default=1e6)
    ap.add_argument("net", nargs="*", type=int, default=[16, 12])
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    n, net = int(args.n), (args.net[0], args.net[1])
    d = scattered_data(n)
    knots = knots_for(net, (3, 3), True)
    _timed(AxisFrame, "to_local")
    for name in ("cylindrical", "meridian_parametrization", "data_channels"):
        _timed(prep_mod, name)
    for name in ("_moments", "_normal_equations", "_band_order", "_reduced_solve"):
        _timed(lsq, name)
    _one_round(d.points, knots)  # warm-up
    rounds: dict[str, list[dict[str, float]]] = {"default": [], "one": []}
    for _ in range(args.rounds):
        for mode, rows in rounds.items():
            ctx = threadpool_limits(limits=1, user_api="blas") if mode == "one" else nullcontext()
            with ctx:
                rows.append(_one_round(d.points, knots))
    print(f"N={n:.0e} net={net[0]}x{net[1]}, {args.rounds} alternating rounds, load "
          f"{os.getloadavg()[0]:.2f}; CPU ms min / median (stages inside prepare and fit "
          "indented)")
    keys = ["prepare", *STAGES[:4], "graph", "fit", *STAGES[4:], "total", "wall"]
    for mode, rows in rounds.items():
        print(f"  BLAS threads: {mode}")
        for k in keys:
            vals = [r.get(k, 0.0) * 1e3 for r in rows]
            pad = "      " if k in STAGES else "    "
            print(f"{pad}{k:26s} {min(vals):8.1f} / {statistics.median(vals):8.1f}")


if __name__ == "__main__":
    main()
