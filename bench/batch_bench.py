"""Benchmark: one cohort of phantom studies on 1 and on 2 local Dask workers.

Not a test. Eight artificial-heart phantoms (levels 1-3, upright and tilted by 20 deg,
3 and 4 mm voxels: :data:`STUDIES`) are written once as NIfTI; then ``run_batch`` runs
the whole cohort into a fresh output folder (nothing reused) with ``workers=1`` and ``workers=2``,
alternating, ``--repeats`` times each. Reported per worker count: the median wall time
of ``run_batch`` (cluster start and shutdown included, as a user sees it), the median sum
of the studies' own durations (``duration_s``), and the speed-up of the medians. The load
average before and after each run is recorded: other jobs on a shared machine slow the
runs down and distort the speed-up.

Usage::

    .venv/bin/python bench/batch_bench.py [--studies 8] [--repeats 3] [--voxel-mm MM]
                                          [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import pandas as pd

from heartspline.phantom import artificial_heart, write_phantom
from heartspline.study.batch import run_batch

OPTIONS = "n_angles,figures\n"
#: (level, tilt deg, voxel mm) of the studies. Tilted phantoms on 4 mm voxels are left
#: out: their extraction fails (15 % of the rays find no edge).
STUDIES = [(1, 0.0, 4.0), (2, 0.0, 3.0), (3, 0.0, 4.0), (1, 20.0, 3.0), (2, 20.0, 3.0),
           (3, 20.0, 3.0), (2, 0.0, 4.0), (3, 0.0, 3.0), (1, 0.0, 3.0)]


def make_cohort(folder: Path, n: int, voxel_mm: float | None = None) -> Path:
    """Write ``n`` phantom studies and their manifest into ``folder``; the manifest.

    ``voxel_mm`` replaces the voxel size of every study (finer voxels: longer studies).
    """
    rows = []
    if not 1 <= n <= len(STUDIES):
        raise SystemExit(f"--studies must be 1 to {len(STUDIES)}")
    for i, (level, tilt, mm) in enumerate(STUDIES[:n]):
        mm = voxel_mm or mm
        ph = artificial_heart(level, spacing=(mm, mm, mm), tilt_deg=tilt)
        write_phantom(ph, folder / f"s{i:02d}", formats=("nifti",))
        rows.append(f"s{i:02d},s{i:02d}/image.nii.gz,48,false\n")
    manifest = folder / "manifest.csv"
    manifest.write_text("id,input," + OPTIONS + "".join(rows))
    return manifest


def one_run(manifest: Path, workers: int, out: Path) -> dict[str, Any]:
    """Run the cohort once into the new folder ``out``; timings and load averages."""
    load_before = os.getloadavg()
    start = time.perf_counter()
    summary = run_batch(manifest, out, workers=workers, quiet=True)
    wall = time.perf_counter() - start
    table = pd.read_csv(out / "results.csv")
    if summary["ok"] != len(table) or summary["reused"]:
        bad = table.loc[table["status"] != "ok", ["id", "error_class", "error_message"]]
        raise RuntimeError(f"the benchmark cohort did not run cleanly: {summary}\n{bad}")
    return {"workers": workers, "wall_s": wall, "study_sum_s": float(table["duration_s"].sum()),
            "load_before": load_before, "load_after": os.getloadavg(),
            "volumes_ml": table["volume_ml"].round(6).tolist()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--studies", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--voxel-mm", type=float, default=None,
                        help="one voxel size for every study, mm [3 or 4 by study]")
    parser.add_argument("--json", type=Path, default=None, help="also write the runs here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="batch-bench-") as tmp:
        root = Path(tmp)
        manifest = make_cohort(root / "data", args.studies, args.voxel_mm)
        runs = [one_run(manifest, w, root / f"out-{rep}-{w}")
                for rep in range(args.repeats) for w in (1, 2)]
    if len({json.dumps(r["volumes_ml"]) for r in runs}) != 1:
        raise RuntimeError("the runs gave different volumes; results must be deterministic")
    med = {w: {k: statistics.median(r[k] for r in runs if r["workers"] == w)
               for k in ("wall_s", "study_sum_s")} for w in (1, 2)}
    print(f"machine: {platform.node()}, {os.cpu_count()} CPUs, Python "
          f"{platform.python_version()}; {args.studies} studies, {args.repeats} repeats, "
          f"voxels {args.voxel_mm or '3/4'} mm")
    print("| workers | run | wall s | sum of study durations s | load avg before (1/5/15 min) "
          "| load avg after |")
    print("|---|---|---|---|---|---|")
    for i, r in enumerate(runs):
        print(f"| {r['workers']} | {i // 2 + 1} | {r['wall_s']:.1f} | {r['study_sum_s']:.1f} | "
              + " / ".join(f"{v:.2f}" for v in r["load_before"]) + " | "
              + " / ".join(f"{v:.2f}" for v in r["load_after"]) + " |")
    for w in (1, 2):
        print(f"median, {w} worker(s): wall {med[w]['wall_s']:.1f} s, studies "
              f"{med[w]['study_sum_s']:.1f} s")
    print(f"speed-up of the median wall time, 2 vs 1 workers: "
          f"{med[1]['wall_s'] / med[2]['wall_s']:.2f}x")
    if args.json is not None:
        args.json.write_text(json.dumps({"runs": runs, "median": med}, indent=2))


if __name__ == "__main__":
    main()
