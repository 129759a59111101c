"""Kill ``fit``, ``ef`` and ``batch`` at random moments: every folder is whole or absent.

A run goes in a subprocess (its own process group, so a batch's Dask workers die with it)
and gets ``SIGKILL`` after a seeded random delay between 5 % and 105 % of a clean run's
time. Then the folder must be absent (no file under a final name), marked incomplete
(the commit journal), or identical to a clean run's (file names and sha256; the IGES
timestamp line, logs and the batch's timing columns aside). A rerun must then give the
clean run's files. ``fit`` and ``ef`` alternate two option sets into one folder, so kills
also land while a run replaces the previous one's files. The fast suite tries a few kill
points; ``-m stress`` (``make test-stress``) tries 50.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from heartspline.study.folder import JOURNAL, verify_run

FAST = ["--no-figures", "-q", "--n-angles", "24", "--n-ctrl", "12,8", "--mesh-res", "32,16"]
OTHER = ["--no-figures", "-q", "--n-angles", "24", "--n-ctrl", "10,8", "--mesh-res", "24,12"]
_COMMAND = "import sys; from heartspline.cli import main; sys.exit(main(sys.argv[1:]))"
_PRESENCE_ONLY = ("log.txt", "result.json", "results.csv", "results.parquet")


@dataclass(frozen=True)
class Inputs:
    """The phantoms every kill starts from, and a folder for the clean runs."""

    ct: Path
    ed: Path
    es: Path
    manifest: Path
    root: Path


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> Inputs:
    from heartspline.phantom import artificial_heart, lv_phantom, write_phantom

    root = tmp_path_factory.mktemp("kill")
    write_phantom(artificial_heart(1, spacing=(3.0, 3.0, 3.0), supersample=1), root / "heart",
                  formats=("nifti",))
    for phase in ("ed", "es"):
        write_phantom(lv_phantom(phase, spacing=(3.0, 2.0, 2.0), supersample=1),
                      root / phase, formats=("nifti",))
    manifest = root / "manifest.csv"
    manifest.write_text("id,input,figures,n_angles,n_ctrl,mesh_res\n"
                        + "".join(f's{i},heart/image.nii.gz,false,24,"12,8","32,16"\n'
                                  for i in (1, 2)))
    return Inputs(root / "heart" / "image.nii.gz", root / "ed" / "labels.nii.gz",
                  root / "es" / "labels.nii.gz", manifest, root)


def _normal(path: Path) -> bytes:
    """A file's bytes with what changes from run to run taken out."""
    if path.name in _PRESENCE_ONLY:
        return b""
    data = path.read_bytes()
    if path.suffix == ".igs":  # the Global section holds the date of writing
        return b"\n".join(line for line in data.splitlines() if line[72:73] != b"G")
    if path.name == "run.json":  # the sha256 of the IGES file changes with that date
        return json.dumps(sorted(json.loads(data)["files"])).encode()
    return data


def outputs(root: Path) -> dict[str, str]:
    """Every file under a final name (no hidden part) -> sha256 of its normal bytes."""
    if not root.is_dir():
        return {}
    return {p.relative_to(root).as_posix(): hashlib.sha256(_normal(p)).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()
            and not any(part.startswith(".") for part in p.relative_to(root).parts)}


def _inputs_digest(inp: Inputs) -> dict[str, str]:
    return {p.name + str(i): hashlib.sha256(p.read_bytes()).hexdigest()
            for i, p in enumerate(sorted(inp.root.rglob("*.nii.gz")))}


def _run(argv: list[str], kill_after: float | None = None,
         kill_when: Callable[[], bool] | None = None) -> tuple[int, float]:
    """Run the command in its own process group; SIGKILL the group after ``kill_after`` s.

    With ``kill_when``, the group is killed as soon as it returns True (polled every
    0.2 ms), or after ``kill_after`` s if it never does.
    """
    start = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-c", _COMMAND, *argv], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    limit = start + (kill_after if kill_after is not None else 300)
    while proc.poll() is None and time.perf_counter() < limit:
        if kill_when is not None and kill_when():
            break
        time.sleep(0.0002 if kill_when is not None else 0.005)
    if proc.poll() is None:
        if kill_after is None and kill_when is None:
            raise AssertionError(f"{argv} ran for more than 300 s")
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    with_group_gone(proc.pid)
    assert proc.returncode in (0, -signal.SIGKILL), (argv, proc.returncode)
    return proc.returncode, time.perf_counter() - start


def with_group_gone(pgid: int) -> None:
    """Wait until every process of the group (a batch's workers) has exited."""
    for _ in range(200):
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.05)
    raise AssertionError(f"processes of group {pgid} outlived SIGKILL")


def single_state(out: Path, cleans: list[dict[str, str]]) -> str:
    """Absent, incomplete (journal) or whole (one clean run's files) for fit/ef."""
    found = outputs(out)
    if (out / JOURNAL).exists():
        assert verify_run(out) is None
        return "incomplete"
    if not found:
        return "absent"
    assert verify_run(out) is not None, sorted(found)
    assert found in cleans, sorted(found)
    return "whole"


def batch_state(out: Path, clean: dict[str, dict[str, str]]) -> str:
    """Each study folder is absent or whole; an ok row in the table has a whole folder."""
    studies = out / "studies"
    whole = 0
    for sid, files in clean.items():
        folder = studies / sid
        if folder.exists():
            assert verify_run(folder) is not None and outputs(folder) == files, sid
            whole += 1
    if (out / "results.csv").exists():
        import pandas as pd

        rows = pd.read_csv(out / "results.csv")
        for sid in rows.loc[rows["status"] == "ok", "id"]:
            assert verify_run(studies / sid) is not None, sid
    return {0: "absent", len(clean): "whole"}.get(whole, "partial (studies whole or absent)")


@dataclass
class Command:
    """One command to kill: its two option sets and the clean run of each."""

    argv: Callable[[Path, list[str]], list[str]]
    cleans: list[dict[str, str]]
    seconds: float


@functools.cache
def _command(kind: str, inp: Inputs) -> Command:
    """The command and its clean runs (once per module's inputs)."""
    def argv(out: Path, opts: list[str]) -> list[str]:
        if kind == "fit":
            return ["fit", str(inp.ct), "--out", str(out), *opts]
        if kind == "ef":
            return ["ef", str(inp.ed), str(inp.es), "--out", str(out), *opts]
        return ["batch", str(inp.manifest), "--out", str(out), "--workers", "1", "-q"]

    cleans, seconds = [], 0.0
    for k, opts in enumerate((FAST, OTHER) if kind != "batch" else (FAST,)):
        out = inp.root / f"clean-{kind}-{k}"
        code, seconds = _run(argv(out, opts))
        assert code == 0
        cleans.append(outputs(out))
    return Command(argv, cleans, seconds)


def _committing(kind: str, out: Path) -> Callable[[], bool]:
    """True once a commit is under way: the journal (fit, ef), the first table (batch)."""
    if kind == "batch":
        return (out / "results.csv").exists
    return (out / JOURNAL).exists


def _kill_and_rerun(kind: str, n: int, inp: Inputs, tmp: Path, seed: int) -> Counter[str]:
    """``n`` kills: two in three after a random delay, one in three as the commit starts."""
    rng = np.random.default_rng(seed)
    cmd = _command(kind, inp)
    before = _inputs_digest(inp)
    seen: Counter[str] = Counter()
    for i in range(n):
        k = i % len(cmd.cleans)
        opts = (FAST, OTHER)[k]
        out = tmp / (f"out-{i}" if kind == "batch" else "out")  # fit/ef: one folder, reused
        delay = float(rng.uniform(0.05, 1.05)) * cmd.seconds
        at_commit = i % 3 == 2
        code, _ = _run(cmd.argv(out, opts), kill_after=2 * cmd.seconds if at_commit else delay,
                       kill_when=_committing(kind, out) if at_commit else None)
        if kind == "batch":
            state = batch_state(out, _study_cleans(inp))
        else:
            state = single_state(out, cmd.cleans)
            if state == "whole":
                state += " (this run)" if outputs(out) == cmd.cleans[k] else " (previous run)"
        seen[f"{state}, finished" if code == 0 else state] += 1
        assert _run(cmd.argv(out, opts))[0] == 0     # the rerun: the clean run's files
        if kind == "batch":
            assert batch_state(out, _study_cleans(inp)) == "whole"
        else:
            assert outputs(out) == cmd.cleans[k]
            assert verify_run(out) is not None
        assert _inputs_digest(inp) == before
    return seen


def _study_cleans(inp: Inputs) -> dict[str, dict[str, str]]:
    clean = inp.root / "clean-batch-0" / "studies"
    return {p.name: outputs(p) for p in sorted(clean.iterdir()) if not p.name.startswith(".")}


@pytest.mark.parametrize(("kind", "n"), [("fit", 3), ("ef", 2), ("batch", 1)])
def test_a_killed_run_leaves_a_folder_whole_or_absent(kind: str, n: int, inputs: Inputs,
                                                      tmp_path: Path,
                                                      record_property: Callable[..., None]
                                                      ) -> None:
    seen = _kill_and_rerun(kind, n, inputs, tmp_path, seed=13)
    assert sum(seen.values()) == n
    record_property("kill_points", n)
    record_property("outcomes", dict(seen))


@pytest.mark.stress
@pytest.mark.parametrize(("kind", "n"), [("fit", 24), ("ef", 14), ("batch", 12)])
def test_fifty_kill_points_leave_every_folder_whole_or_absent(
        kind: str, n: int, inputs: Inputs, tmp_path: Path,
        record_property: Callable[..., None]) -> None:
    seen = _kill_and_rerun(kind, n, inputs, tmp_path, seed=1013)
    assert sum(seen.values()) == n
    print(f"{kind}: {n} kill points: {dict(seen)}")
    record_property("kill_points", n)
    record_property("outcomes", dict(seen))


def test_two_concurrent_fits_on_one_folder_leave_one_run(inputs: Inputs,
                                                         tmp_path: Path) -> None:
    cleans = _command("fit", inputs).cleans
    out = tmp_path / "out"
    for _ in range(3):
        procs = [subprocess.Popen([sys.executable, "-c", _COMMAND, "fit", str(inputs.ct),
                                   "--out", str(out), *opts], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, text=True) for opts in (FAST, OTHER)]
        results = [(p.wait(timeout=300), p.communicate()[1]) for p in procs]
        assert any(code == 0 for code, _ in results), results
        for code, err in results:
            # the holder is named once it has written its record; in the instant between
            # taking the lock and writing it, the refusal says so instead
            assert code == 0 or (code == 1 and "is in use by" in err), err
        assert single_state(out, cleans) == "whole"
