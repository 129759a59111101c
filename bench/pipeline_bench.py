"""Benchmark: a whole study on the demo phantom, the API path, the import, the extraction.

Not a test. Every measurement runs in a fresh interpreter (wall clock seen from outside,
interpreter start included, as a user typing the command sees it), in alternating rounds
with the default BLAS threads and with ``OPENBLAS_NUM_THREADS=1`` (issue 9 item 7: as
fast with the default threads on a busy machine as with one); with ``--compare SRC`` the
same commands also run on another source tree (e.g. a ``git archive`` of main) in the
same rounds, so that the two are measured under the same load. Min and median per row;
the load average before and after each table and the thread settings are printed. Python
runs with its bytecode caches, as an installed package has them: ``PYTHONDONTWRITEBYTECODE``
is removed from the commands' environment and an untimed ``fit`` per tree writes the
caches first (without them every command compiles heartspline's modules again, 0.1 s).

Rows:

* ``heartspline fit`` of the demo phantom (the level-1 artificial heart as CT bitmaps,
  ``heartspline phantom heart``), every figure, the viewer and the report; and with
  ``--no-figures``;
* the API path ``read -> extract -> fit -> measure`` in one process after
  ``import heartspline``: its first call (lazy imports included) and the best and
  median of the repeats;
* ``import heartspline`` (in the process, ``perf_counter`` around the import);
* the 512 x 512 x 300 extraction of ``bench/extract_bench.py`` (read + extract, int16).

Usage::

    .venv/bin/python bench/pipeline_bench.py [--rounds 5] [--compare SRC]
                                             [--out docs/benchmarks_pipeline.md]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from heartspline._atomic import atomic_open

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"

_CLI = "import sys; from heartspline.cli import main; sys.exit(main())"
_IMPORT = ("import time; t = time.perf_counter(); import heartspline; "
           "print(time.perf_counter() - t)")
_API = """
import json, sys, time
import heartspline as hs
rounds, out = int(sys.argv[2]), []
for _ in range(rounds):
    t = [time.perf_counter()]
    vol = hs.read(sys.argv[1]); t.append(time.perf_counter())
    stack = hs.extract(vol, target="outer"); t.append(time.perf_counter())
    model = hs.fit(stack, model="cylindrical"); t.append(time.perf_counter())
    hs.measure(model); t.append(time.perf_counter())
    out.append([b - a for a, b in zip(t, t[1:])])
print(json.dumps({"rounds": out}))
"""
_EXTRACT = """
import json, sys, time
sys.path.insert(0, sys.argv[2])
from extract_bench import run
print(json.dumps(run(sys.argv[1], False)))
"""


def _env(src: Path, one_thread: bool) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items()
           if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
                        "PYTHONDONTWRITEBYTECODE")}
    env["PYTHONPATH"] = str(src)
    if one_thread:
        env["OPENBLAS_NUM_THREADS"] = "1"
    return env


#: CPU seconds (user + system) of the last command and its children.
_LAST_CPU = [0.0]


def _run(args: list[str], env: dict[str, str]) -> tuple[float, str]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, *args], env=env, check=True, capture_output=True,
                         text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    _LAST_CPU[0] = (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime)
    return wall, out.stdout


def _settings(src: Path, one_thread: bool) -> str:
    code = ("from threadpoolctl import threadpool_info; import numpy, scipy; "
            "print(', '.join(f\"{i['internal_api']} {i['num_threads']}\" "
            "for i in threadpool_info()))")
    return _run(["-c", code], _env(src, one_thread))[1].strip()


def _row(times: list[float]) -> str:
    return f"{min(times):.3f} \\| {statistics.median(times):.3f}"


def measure(trees: dict[str, Path], rounds: int, work: Path) -> dict[str, dict[str, list]]:
    """Every measurement for every (tree, threads) in alternating rounds."""
    phantom = work / "phantom"
    _run(["-c", _CLI, "phantom", "heart", "--out", str(phantom), "--formats", "bitmap"],
         _env(next(iter(trees.values())), False))
    ct = work / "ct_int16.nii"
    sys.path.insert(0, str(HERE))
    from extract_bench import make_ct

    make_ct(ct, "int16")
    for i, src in enumerate(trees.values()):  # untimed: writes each tree's bytecode caches
        _run(["-c", _CLI, "fit", str(phantom / "bitmaps"), "--out", str(work / f"warm_{i}"),
              "-q"], _env(src, False))
    cases: dict[str, Callable[[dict[str, str], Path], float | list]] = {
        "fit": lambda env, out: _run(["-c", _CLI, "fit", str(phantom / "bitmaps"), "--out",
                                      str(out), "-q"], env)[0],
        "fit --no-figures": lambda env, out: _run(
            ["-c", _CLI, "fit", str(phantom / "bitmaps"), "--out", str(out), "-q",
             "--no-figures"], env)[0],
        "api": lambda env, out: json.loads(_run(["-c", _API, str(phantom / "bitmaps"), "4"],
                                                env)[1])["rounds"],
        "import": lambda env, out: float(_run(["-c", _IMPORT], env)[1]),
        "extract 512x512x300": lambda env, out: json.loads(
            _run(["-c", _EXTRACT, str(ct), str(HERE)], env)[1].strip().splitlines()[-1]
        )["seconds"],
    }
    res: dict[str, dict[str, list]] = {}
    for r in range(rounds):
        for name, src in trees.items():
            for one in (False, True):
                key = f"{name}, {'1 thread' if one else 'default threads'}"
                for case, fn in cases.items():
                    out = work / f"out_{r}_{len(res)}_{case.split()[0]}"
                    res.setdefault(key, {}).setdefault(case, []).append(
                        fn(_env(src, one), out))
                    res[key].setdefault(f"{case} cpu", []).append(_LAST_CPU[0])
                    print(f"round {r + 1}/{rounds} {key}: {case} done", file=sys.stderr)
    return res


def render(res: dict[str, dict[str, list]], settings: dict[str, str], loads: list[float],
           rounds: int, compare: Path | None = None) -> str:
    also = f" --compare {compare}" if compare is not None else ""
    lines = [
        "# Pipeline benchmark (`bench/pipeline_bench.py`)", "",
        f"Command: `.venv/bin/python bench/pipeline_bench.py --rounds {rounds}{also}` on "
        f"{platform.node() or 'this'} machine ({os.cpu_count()} CPUs, Python "
        f"{platform.python_version()}). Each number is the wall clock of a fresh process "
        "seen from outside (interpreter start included, bytecode caches written by an untimed "
        "first run, as an installed package has them), min and median over "
        f"{rounds} alternating rounds; load average (1 min) {loads[0]:.2f} before and "
        f"{loads[1]:.2f} after. Targets (issue 9 item 6): fit <= 2.5 s, --no-figures "
        "<= 1 s, API path <= 0.4 s, import <= 0.3 s, extraction <= 0.6 s.", "",
        "Thread settings (threadpoolctl in a fresh process): "
        + "; ".join(f"{k}: {v}" for k, v in settings.items()) + ".", "",
        "| tree, BLAS threads | fit, s (min \\| median) [CPU s] | "
        "fit --no-figures, s [CPU s] | "
        "API read+extract+fit+measure, s (first \\| best \\| median) | "
        "read / extract / fit / measure, best s | import heartspline, s | "
        "extract 512x512x300 (read + extract), s |",
        "|---|---|---|---|---|---|---|",
    ]
    for key, cases in res.items():
        api = cases["api"]
        firsts = [sum(rnds[0]) for rnds in api]
        repeats = [sum(x) for rnds in api for x in rnds[1:]]
        stages = [min(x[i] for rnds in api for x in rnds[1:]) for i in range(4)]
        lines.append(
            f"| {key} | {_row(cases['fit'])} [{min(cases['fit cpu']):.2f}] | "
            f"{_row(cases['fit --no-figures'])} [{min(cases['fit --no-figures cpu']):.2f}] | "
            f"{statistics.median(firsts):.3f} \\| {min(repeats):.3f} \\| "
            f"{statistics.median(repeats):.3f} | "
            + " / ".join(f"{s:.3f}" for s in stages)
            + f" | {_row(cases['import'])} | {_row(cases['extract 512x512x300'])} |")
    lines += ["", "[CPU s]: the least user + system CPU time of the command and its "
              "children over the rounds; on a machine shared with other jobs it moves less "
              "than the wall clock.", "",
              "`fit` includes the figures, the viewer, the report, the meshes, IGES and the "
              "label map (the figures are drawn in forked processes only where cores are "
              "idle). The API's first "
              "call imports the stages' modules (the lazy exports of `import heartspline`).",
              ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--compare", type=Path, default=None,
                    help="another source tree (its src/ folder) measured in the same rounds")
    ap.add_argument("--out", default="docs/benchmarks_pipeline.md")
    args = ap.parse_args()
    trees = {"this tree": SRC}
    if args.compare is not None:
        trees[f"{args.compare}"] = args.compare.resolve()
    settings = {f"{n}, {'1 thread' if one else 'default'}": _settings(src, one)
                for n, src in trees.items() for one in (False, True)}
    loads = [os.getloadavg()[0]]
    with tempfile.TemporaryDirectory() as tmp:
        res = measure(trees, args.rounds, Path(tmp))
    loads.append(os.getloadavg()[0])
    text = render(res, settings, loads, args.rounds, args.compare)
    print(text)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with atomic_open(args.out) as fh:
        fh.write(text)


if __name__ == "__main__":
    main()
