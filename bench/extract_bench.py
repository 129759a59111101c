"""Benchmark: a 512 x 512 x 300 contrast CT, from a NIfTI file to a ContourStack.

Not a test. The scene (written once to a temporary folder, slab by slab): air, an
elliptic body (0 HU), a spine (500 HU, brighter than blood), and an oblique left
ventricle (myocardium 40 HU, blood pool 300 HU, cut base), white noise 15 HU, 0.7 x 0.7 mm
pixels, 0.5 mm slices. The measured part runs in a fresh process: ``read_volume`` of the
file, then ``extract(volume, "endo", seed=..., n_slices=40)`` (the paper's 25 x 40 grid).
Time is wall clock of that part; memory is the peak RSS increase over the process's peak
after imports (``VmHWM``; the file is memory-mapped by nibabel, so its pages that are read
count in RSS), and, in a second run, the peak of Python/numpy allocations
(``tracemalloc``). Both file types are run: int16 (as CT is stored) and
float32, in ``--rounds`` alternating rounds with the default BLAS threads and with
``OPENBLAS_NUM_THREADS=1`` (min and median of each); the load average and the thread
settings are printed with the table.

Usage::

    .venv/bin/python bench/extract_bench.py [--rounds 5] [--out docs/benchmarks_extract.md]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from heartspline._atomic import atomic_open

SHAPE = (300, 512, 512)
SPACING = (0.5, 0.7, 0.7)             # dz, dy, dx mm
CENTRE = np.array([179.0, 170.0, 75.0])
TILT_DEG = 30.0


def _rot(tilt_deg: float) -> np.ndarray:
    a = np.radians(tilt_deg)
    return np.array([[1.0, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def _ellipsoid_fraction(p: np.ndarray, axes: tuple[float, float, float], rot: np.ndarray,
                        h: float, cut_z: float) -> np.ndarray:
    q = ((p - CENTRE) @ rot)
    u = q / np.asarray(axes)
    g = np.linalg.norm(2 * u / np.asarray(axes), axis=-1)
    sd = (np.sum(u * u, axis=-1) - 1) / np.maximum(g, 1e-9)
    frac = np.clip(0.5 - sd / h, 0, 1) * np.clip(0.5 - (q[..., 2] - cut_z) / h, 0, 1)
    return frac.astype(np.float32)


def make_ct(path: Path, dtype: str) -> None:
    """Write the scene to ``path`` (NIfTI, uncompressed), slab by slab in memory."""
    import nibabel as nib

    nz, ny, nx = SHAPE
    dz, dy, dx = SPACING
    out = np.empty(SHAPE, dtype=np.float32)
    rng = np.random.default_rng(0)
    rot = _rot(TILT_DEG)
    yy, xx = np.meshgrid(np.arange(ny) * dy, np.arange(nx) * dx, indexing="ij")
    body = ((xx - 179) / 160) ** 2 + ((yy - 179) / 120) ** 2 <= 1
    spine = (xx - 179) ** 2 + (yy - 290) ** 2 <= 15**2
    h = 0.7
    for k0 in range(0, nz, 20):
        k1 = min(nz, k0 + 20)
        zz = np.arange(k0, k1) * dz
        p = np.stack(np.broadcast_arrays(xx[None], yy[None], zz[:, None, None]), axis=-1)
        img = np.where(body, 0.0, -1000.0)[None].repeat(k1 - k0, axis=0)
        img = np.where(spine[None], 500.0, img)
        epi = _ellipsoid_fraction(p, (30.0, 27.0, 48.0), rot, h, 25.0)
        endo = _ellipsoid_fraction(p, (22.0, 19.0, 40.0), rot, h, 25.0)
        img = img + (40.0 - img) * epi
        img = img + (300.0 - img) * endo
        out[k0:k1] = img + rng.normal(0.0, 15.0, img.shape)
    data = np.rint(out).astype(np.int16) if dtype == "int16" else out
    aff = np.diag([dx, dy, dz, 1.0])
    img = nib.Nifti1Image(data.T, aff)          # (x, y, z) view of the (z, y, x) array
    img.header.set_slope_inter(1.0, 0.0)
    nib.save(img, str(path))


def _peak_rss_mib() -> float:
    """High-water RSS of this process, MiB (``VmHWM``; ``ru_maxrss`` where /proc is absent).

    ``ru_maxrss`` survives ``execve`` on Linux (a child started by a big parent inherits
    the parent's peak), so it is only the fallback.
    """
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024
    except OSError:
        pass
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def run(path: str, trace: bool) -> dict[str, float]:
    """Measured part (fresh process): read the file and extract the endocardium."""
    import tracemalloc

    from heartspline.imaging import extract
    from heartspline.imaging.readers import read_volume

    base = _peak_rss_mib()
    if trace:
        tracemalloc.start()
    t0 = time.perf_counter()
    vol = read_volume(path)
    t_read = time.perf_counter() - t0
    stack = extract(vol, "endo", seed=CENTRE.tolist(), n_slices=40)
    t_all = time.perf_counter() - t0
    peak_trace = tracemalloc.get_traced_memory()[1] / 2**20 if trace else float("nan")
    peak = _peak_rss_mib()
    assert stack.grid is not None
    return {"seconds": t_all, "read_seconds": t_read, "rss_increase_mib": peak - base,
            "tracemalloc_peak_mib": peak_trace, "grid": list(stack.grid.shape),
            "dtype": str(vol.data.dtype), "threshold": stack.meta["threshold"],
            "n_dropped_rays": stack.meta["n_dropped_rays"],
            "n_noise_removed": stack.meta["noise"]["n_removed"]}


def _child(path: Path, trace: bool, one_thread: bool) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if one_thread:
        env["OPENBLAS_NUM_THREADS"] = "1"
    cmd = [sys.executable, __file__, "--run", str(path)] + (["--trace"] * trace)
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=env)
    return dict(json.loads(out.stdout.strip().splitlines()[-1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/benchmarks_extract.md")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--run", help=argparse.SUPPRESS)
    ap.add_argument("--trace", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.run:
        print(json.dumps(run(args.run, args.trace)))
        return
    f32_mib = np.prod(SHAPE) * 4 / 2**20
    rows = []
    load0 = os.getloadavg()[0]
    from threadpoolctl import threadpool_info

    threads = ", ".join(f"{i['internal_api']} {i['num_threads']}" for i in threadpool_info())
    with tempfile.TemporaryDirectory() as tmp:
        for dtype in ("int16", "float32"):
            path = Path(tmp) / f"ct_{dtype}.nii"
            make_ct(path, dtype)
            runs: dict[bool, list[dict]] = {False: [], True: []}
            for _ in range(args.rounds):
                for one in (False, True):
                    runs[one].append(_child(path, False, one))
            traced = _child(path, True, False)
            rows.append((dtype, runs, traced))
            os.remove(path)
    load1 = os.getloadavg()[0]
    lines = [
        "# Extraction benchmark (`bench/extract_bench.py`)", "",
        f"Command: `.venv/bin/python bench/extract_bench.py --rounds {args.rounds}` on "
        f"{platform.node() or 'this'} machine ({os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}, numpy {np.__version__}); load average (1 min) "
        f"{load0:.2f} before and {load1:.2f} after; BLAS threads by default: {threads}.", "",
        f"Scene: {SHAPE[2]} x {SHAPE[1]} x {SHAPE[0]} voxels (x, y, z), spacing "
        f"{SPACING[2]} x {SPACING[1]} x {SPACING[0]} mm, oblique LV (tilt {TILT_DEG:g} deg) in "
        "a body with a brighter spine, noise 15 HU; uncompressed NIfTI. Measured: "
        "`read_volume` + `extract(vol, 'endo', seed=..., n_slices=40)` in a fresh process, "
        f"min and median of {args.rounds} alternating rounds with the default BLAS threads "
        "and with `OPENBLAS_NUM_THREADS=1`; peak RSS increase = VmHWM after minus VmHWM "
        "after imports (nibabel memory-maps the file, so only the pages touched count).",
        f"The volume as float32 is {f32_mib:.0f} MiB; the targets are <= 0.6 s (issue 9) "
        f"and a peak memory increase <= 3x the volume ({3 * f32_mib:.0f} MiB).", "",
        "| file dtype | wall s, default threads (min \\| median) | wall s, 1 thread "
        "(min \\| median) | of which read s (min) | peak RSS increase MiB "
        "| tracemalloc peak MiB | grid | threshold HU | dropped rays | noise removed |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for dtype, runs, t in rows:
        r = runs[False][0]
        walls = {one: [x["seconds"] for x in runs[one]] for one in (False, True)}
        cell = {one: f"{min(w):.2f} \\| {statistics.median(w):.2f}"
                for one, w in walls.items()}
        read = min(x["read_seconds"] for x in runs[False] + runs[True])
        rss = max(x["rss_increase_mib"] for x in runs[False] + runs[True])
        lines.append(f"| {dtype} | {cell[False]} | {cell[True]} | {read:.2f} | "
                     f"{rss:.0f} | {t['tracemalloc_peak_mib']:.0f} | "
                     f"{r['grid'][0]} x {r['grid'][1]} | {r['threshold']:.0f} | "
                     f"{r['n_dropped_rays']} | {r['n_noise_removed']} |")
    lines.append("")
    text = "\n".join(lines)
    print(text)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(args.out) as fh:
        fh.write(text)


if __name__ == "__main__":
    main()
