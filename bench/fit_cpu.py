"""CPU time of a scattered fit, split into its steps (issue 9). Not a test.

The fit of ``bench/fit_bench.py`` (``fit_points`` on the benchmark spheroid, noise
0.5 mm, frame given) as its three steps: ``prepare`` (frame, parametrisation, channels),
``check_graph`` and ``fit_prepared`` (the least squares). CPU seconds
(``time.process_time``, min of 3 after a warm-up) are far less disturbed by other jobs
on a shared machine than wall time; wall time is printed beside them, with the load.

Usage::

    PYTHONPATH=src .venv/bin/python bench/fit_cpu.py [N] [NU NV]
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
from _shapes import FRAME, scattered_data

from heartspline.fitting import fit_points
from heartspline.fitting.prepare import check_graph, fit_prepared, knots_for, prepare


def main() -> None:
    n = int(float(sys.argv[1])) if len(sys.argv) > 1 else 10**6
    net = (int(sys.argv[2]), int(sys.argv[3])) if len(sys.argv) > 3 else (16, 12)
    d = scattered_data(n)
    ku, kv = knots_for(net, (3, 3), True)
    fit_points(d.points, "cylindrical", (3, 3), net, frame=FRAME)  # warm-up
    rows = []
    for _ in range(3):
        c = [time.process_time()]
        w0 = time.perf_counter()
        prep = prepare(d.points, "cylindrical", frame=FRAME)
        c.append(time.process_time())
        check_graph(prep, d.points)
        c.append(time.process_time())
        fit_prepared(prep, ku, kv, (3, 3), 1e-6)
        c.append(time.process_time())
        rows.append([*np.diff(c), c[-1] - c[0], time.perf_counter() - w0])
    r = np.min(rows, axis=0)
    print(f"N={n:.0e} net={net[0]}x{net[1]} CPU s: prepare {r[0]:.3f} graph {r[1]:.3f} fit "
          f"{r[2]:.3f} total {r[3]:.3f} | wall {r[4]:.3f} s | load {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
