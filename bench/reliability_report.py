"""Write docs/reliability.md: the bad-input catalogue, the fuzzing and the memory budget.

Runs ``tests/test_reliability_catalogue.py`` and ``tests/test_fuzz_readers.py`` under
pytest with a small plugin that collects what each test recorded (category, exit code,
files checked, fuzz examples), then measures the memory-budget refusals of a NIfTI header
that claims 10^9 voxels and of a binary STL of 10^8 triangles, and writes the figures and
one row per catalogue case into ``docs/reliability.md``.

    .venv/bin/python bench/reliability_report.py
"""

from __future__ import annotations

import collections
import resource
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
TESTS = ["tests/test_reliability_catalogue.py", "tests/test_fuzz_readers.py"]


class Recorder:
    """pytest plugin: outcome and recorded properties of every test's call phase."""

    def __init__(self) -> None:
        self.rows: list[dict[str, Any]] = []

    def pytest_runtest_logreport(self, report: pytest.TestReport) -> None:
        if report.when == "call" or (report.when == "setup" and not report.passed):
            outcome = "xfailed" if hasattr(report, "wasxfail") else report.outcome
            self.rows.append({"id": report.nodeid, "outcome": outcome,
                              "seconds": report.duration, **dict(report.user_properties)})


def _vmhwm_kib() -> int:
    """Peak resident memory of this process, KiB (VmHWM; ru_maxrss as a fallback)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return int(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)


def _refusal(path: Path, tmp: str, **read_opts: Any) -> dict[str, Any]:
    """Read ``path`` expecting a refusal: its message, time and peak-memory growth."""
    from heartspline.errors import InputError
    from heartspline.io import read

    before = _vmhwm_kib()
    t0 = time.perf_counter()
    try:
        read(path, **read_opts)
        message = "(not refused)"
    except InputError as exc:
        message = str(exc).replace(tmp, "<tmp>")
    seconds = time.perf_counter() - t0
    return {"message": message, "ms": 1000 * seconds,
            "peak_growth_mib": (_vmhwm_kib() - before) / 1024,
            "file_bytes": path.stat().st_size}


def budget_probe() -> dict[str, Any]:
    """Refusal of a 416-byte NIfTI whose header claims 1000^3 float32 voxels."""
    import nibabel as nib

    from heartspline.imaging.budget import budget_bytes, format_bytes

    hdr = nib.Nifti1Header()
    hdr.set_data_dtype(np.float32)
    hdr.set_data_shape((1000, 1000, 1000))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "huge.nii"
        path.write_bytes(hdr.binaryblock + b"\x00" * 68)
        return {**_refusal(path, tmp), "budget": format_bytes(budget_bytes())}


def mesh_probe() -> dict[str, Any]:
    """Refusal of a binary STL whose header gives 10^8 triangles (a 5 GB sparse file)."""
    import struct

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "huge.stl"
        with open(path, "wb") as fh:  # holes: no disk used
            fh.write(b"\0" * 80 + struct.pack("<I", 10**8))
            fh.truncate(84 + 50 * 10**8)
        return _refusal(path, tmp, format="mesh")


def _table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return "\n".join(lines)


def _case_rows(cat: list[dict[str, Any]]) -> list[list[Any]]:
    """One row per catalogue case, by category, in the catalogue's order within each."""
    order = {c: k for k, c in enumerate(sorted({r.get("category", "?") for r in cat}))}
    rows = []
    for r in sorted(cat, key=lambda r: order[r.get("category", "?")]):
        case = r["id"].split("[", 1)[-1].rstrip("]")
        if r["outcome"] == "passed":
            outcome = f"as expected (exit {r.get('exit_code', '?')})"
        elif r["outcome"] == "xfailed":
            outcome = f"**known defect**: {r.get('known_defect', '')}"
        else:
            outcome = f"**{r['outcome'].upper()}**"
        rows.append([r.get("category", "?"), f"`{case}`", r.get("expected_exit_code", "?"),
                     outcome])
    return rows


def write_report(rows: list[dict[str, Any]], probe: dict[str, Any], mesh: dict[str, Any],
                 path: Path) -> None:
    """Write the markdown report from the recorded rows and the budget probes."""
    cat = [r for r in rows if "::test_catalogue[" in r["id"]]
    kills = [r for r in rows if "test_sigkill" in r["id"]]
    fuzz = [r for r in rows if "test_fuzz_" in r["id"]]
    per_cat: dict[str, list[dict[str, Any]]] = collections.defaultdict(list)
    for r in cat:
        per_cat[r.get("category", "?")].append(r)
    cat_rows = [[c, len(rs), sum(r["outcome"] == "passed" for r in rs),
                 sum(r["outcome"] == "xfailed" for r in rs),
                 ", ".join(str(k) for k in sorted({r.get("expected_exit_code", "?")
                                                   for r in rs}))]
                for c, rs in sorted(per_cat.items())]
    failed = [r["id"] for r in rows if r["outcome"] not in ("passed", "xfailed")]
    known = [r for r in cat if r["outcome"] == "xfailed"]
    lost = ("SEE FAILURES" if failed else "zero" + (" in the cases that pass" if known else ""))
    known_text = "".join(f"\n  - `{r['id'].split('[', 1)[-1].rstrip(']')}`: "
                         f"{r.get('known_defect', '')}" for r in known)
    n_inputs = sum(int(r.get("inputs", 0)) for r in cat)
    n_outputs = sum(int(r.get("outputs_checked", 0)) for r in cat)
    fuzz_rows = [[r.get("reader", r["id"]), r.get("examples", "?"), r["outcome"]] for r in fuzz]
    kill_rows = [[r["id"].split("[")[-1].rstrip("]"), r.get("final_files_checked", "?"),
                  r.get("stale_temp_files", "?"), r["outcome"]] for r in kills]
    text = f"""# Reliability: bad inputs, faults, fuzzing, memory

Generated by `bench/reliability_report.py`; regenerate with

    .venv/bin/python bench/reliability_report.py

which runs `{TESTS[0]}` and `{TESTS[1]}` and measures the memory-budget refusal below.

## Summary

- **Inputs tried:** {len(cat)} catalogued bad inputs and faults through the `heartspline`
  command, {len(kills)} killed processes, {sum(int(r.get('examples', 0)) for r in fuzz)}
  fuzzed files over {len(fuzz)} reader targets.
- **Faults survived:** {sum(r['outcome'] == 'passed' for r in cat + kills)} of
  {len(cat) + len(kills)}: each gave the expected exit code and a one-line message that
  says what was expected, what was found and what to do (or, for the paths that must
  work, the right answer).
- **Known defects:** {len(known)} cases do not yet give their expected answer; they run as
  strict xfails (a fix makes them fail until the mark is removed):{known_text or " none."}
- **Data lost: {lost}.** How this was checked: the
  sha256 of every input file ({n_inputs} files over all cases) is the same before and
  after each run, and a refused command (exit 1 or 2) leaves every file of the case as it
  was, the user's files in the output folder and links (compared as links) included; no
  temporary file is left in any output folder; every file left under
  a final name ({n_outputs} files) was loaded in full by its kind (JSON, STL, VTP, IGES, HTML,
  PNG, SVG, NIfTI, DICOM). After a `SIGKILL` in the middle of writing, every file under
  a final name still loads and a rerun into the same folder completes.
{"" if not failed else chr(10) + "Failures: " + ", ".join(failed) + chr(10)}
## The catalogue by category

{_table(["category", "cases", "as expected", "known defects", "exit codes"], cat_rows)}

Exit codes: 0 ok, 1 output fault (read-only folder, full disk), 2 usage, 3 bad input,
4 fit failure. Read-only folders and full disks are simulated (tests run as root, where
`chmod` does not stop writes): an output path under a regular file, `os.replace`
raising `PermissionError`, a write that stores half its data then raises `ENOSPC`, and
`fsync` raising `ENOSPC`. In each case the temporary file is removed, files already in
place are whole, and `metrics.json` (written last) is absent, which marks the run as
incomplete.

## Every case

Each case states its exit code and the first words of its one-line message (in
`tests/test_reliability_catalogue.py`, `CASES`); the outcome is this run's.

{_table(["category", "case", "expected exit code", "outcome"], _case_rows(cat))}

## Killed process

{_table(["killed while", "final files checked", "temporary files left", "outcome"], kill_rows)}

`heartspline fit --verbose` runs in a subprocess and gets `SIGKILL` as soon as it
announces the stage. Every output is written to a hidden temporary name in the same
folder and renamed into place (`os.replace`, atomic on one file system), so a killed
process cannot leave a half-written file under a final name; it can leave a hidden
`.name.*.tmp` file, which nothing reads and the next run does not reuse.

## Output folders: whole or absent, one writer, inputs never touched

- **Inputs are sacred.** `fit`, `ef`, `view` and `batch` refuse (exit 2, both paths named)
  an `--out` that is an input, holds one, or lies inside one — as written and with every
  symlink resolved — and a batch whose `--out` holds its manifest or a study's input. A
  link inside the output folder (`figures/`, the lock file) is refused, never written
  through; a file at an output name that no earlier run recorded is refused, never
  replaced; `view` writes `MODEL_viewer.html` and replaces only a viewer it wrote.
- **One writer per folder.** Every writer takes `.heartspline.lock` (flock, holding PID,
  host, command and start time); a second writer gets exit 1, "the output folder … is in
  use by PID … on HOST"; a stale lock of this host is taken over, one naming another host
  is refused with the file to remove.
- **Whole or absent.** A run writes into `.heartspline-stage-*` inside the folder, then
  journals, moves its files into place (`metrics.json` last), removes the previous run's
  files it did not rewrite and writes `run.json` (every file and its sha256). A folder
  with a journal left is incomplete and is repaired by the next run; batch reuse accepts
  a study only when its `run.json` and `result.json` verify.
- **Measured** (`tests/test_faults_kill.py`, `make test-stress` for the 50 points; the
  default suite tries 6): `SIGKILL` of the whole process group at seeded random moments
  or as the commit starts — `fit` 24 kill points, `ef` 14, `batch` 12 — left every
  folder as the previous run, incomplete (journal) or absent, never mixed, and every
  rerun gave the files of one clean run (IGES date lines, logs and timing columns
  aside). Two concurrent fits into one folder: one finishes, the other waits its turn or
  is told who holds the folder.

## Fuzzing

{_table(["reader", "examples", "outcome"], fuzz_rows)}

Hypothesis, derandomized (the same examples every run), no deadline. Each example is
random bytes or a valid file with bytes flipped, inserted, deleted or cut off. Only a
`HeartsplineError` may escape; a value that is returned must be well formed (finite
affine, (N, 3) finite points). Bugs found and fixed: undecodable (non-UTF-8) and ragged
rows in `index.csv` and contour CSVs raised `UnicodeDecodeError` / `AttributeError`.

## Memory budget

`heartspline.imaging.budget.check_budget(shape, dtype, what, copies)` refuses an array
before it is allocated, from header information: NIfTI `dim` (x2: decoded array and its
(z, y, x) copy), DICOM phases x slices x Rows x Columns (x2: slices and their stack),
bitmap slices x the first image's header size (x2), `.npy` header shape (float64, x2),
meshes before they are parsed (float64 vertices, x3: the library's array, ours and the
sorted copy that drops repeated vertices): a binary STL by its header's triangle count (a
file shorter than that count is refused as truncated), a VTP by `NumberOfPoints`, a legacy
VTK by `POINTS` or `DIMENSIONS`, a PLY by its vertex and face counts, a text STL or an OBJ
by its size (a vertex line is at least 13 or 8 bytes).
The budget is `--memory-budget SIZE`, else `HEARTSPLINE_MEMORY_BUDGET`, else 4 GiB
(in force for this run: {probe["budget"]}).

A {probe["file_bytes"]}-byte NIfTI whose header claims 1000 x 1000 x 1000 float32 voxels
is refused in {probe["ms"]:.1f} ms with the peak resident memory growing by
{probe["peak_growth_mib"]:.1f} MiB:

> {probe["message"]}

A binary STL whose header gives 10^8 triangles ({mesh["file_bytes"]:,} bytes, a sparse
file) is refused in {mesh["ms"]:.1f} ms with the peak resident memory growing by
{mesh["peak_growth_mib"]:.1f} MiB:

> {mesh["message"]}

Streaming: the DICOM and bitmap readers already read one slice file at a time (headers
first, pixel data per file), so their peak is the volume itself plus one stacked copy;
the budget bounds that. Edge extraction works on the cropped region of interest;
fitting and measuring depend on the number of edge points, not on the image size.
"""
    path.write_text(text, encoding="utf-8")


def main() -> int:
    """Run the tests, probe the budget, write docs/reliability.md; return pytest's code."""
    rec = Recorder()
    code = pytest.main(["-q", "-p", "no:cacheprovider", *[str(ROOT / t) for t in TESTS]],
                       plugins=[rec])
    probe = budget_probe()
    mesh = mesh_probe()
    out = ROOT / "docs" / "reliability.md"
    write_report(rec.rows, probe, mesh, out)
    print(f"wrote {out}")
    return int(code)


if __name__ == "__main__":
    raise SystemExit(main())
