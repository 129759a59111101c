"""Reader speed where tests only check behaviour: refusals from headers, linear grouping.

    .venv/bin/python bench/readers_bench.py

Prints min and median of 5 runs (default BLAS threads) for: a binary STL whose header
declares 10^8 triangles refused by the memory budget; GuidePoints.stack over 1,000,
4,000 and 16,000 slice ids (one mask per id took 13 s at 16,000).
"""

from __future__ import annotations

import os
import statistics
import struct
import tempfile
import time
from pathlib import Path

import numpy as np

from heartspline.errors import InputError
from heartspline.imaging.budget import memory_budget
from heartspline.io.contours import GuidePoints
from heartspline.io.mesh import read_mesh


def _times(fn, n: int = 5) -> tuple[float, float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out), statistics.median(out)


def _stl_refusal(path: Path) -> None:
    try:
        with memory_budget("64M"):
            read_mesh(path)
    except InputError:
        return
    raise AssertionError("the huge STL header was not refused")


def _rings(n_ids: int, per: int = 20) -> GuidePoints:
    rng = np.random.default_rng(1)
    sid = rng.permutation(np.repeat(np.arange(n_ids) * 3 + 7, per))
    ang = rng.uniform(0, 2 * np.pi, len(sid))
    pts = np.column_stack([20 * np.cos(ang), 20 * np.sin(ang), 0.5 * sid])
    return GuidePoints(pts, np.array(["SAX_LV_ENDOCARDIAL"] * len(sid)), sid.astype(np.intp),
                       np.ones(len(sid)))


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.2f}; default BLAS threads")
    with tempfile.TemporaryDirectory() as tmp:
        stl = Path(tmp) / "huge.stl"
        with open(stl, "wb") as fh:
            fh.write(b"\0" * 80 + struct.pack("<I", 10**8))
        lo, med = _times(lambda: _stl_refusal(stl))
        print(f"binary STL declaring 1e8 triangles refused: min {1e3 * lo:.2f} ms, "
              f"median {1e3 * med:.2f} ms")
    for n in (1_000, 4_000, 16_000):
        gp = _rings(n)
        lo, med = _times(gp.stack, 3)
        print(f"GuidePoints.stack, {n} slice ids: min {lo:.3f} s, median {med:.3f} s")


if __name__ == "__main__":
    main()
