"""Inputs are sacred, one writer per folder, a folder holds one run: the output folder's rules.

Each test works on copies under ``tmp_path``; every refusal is checked by its exit code,
the words of its message and the sha256 of the user's files before and after.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from heartspline.cli import main
from heartspline.study.batch import run_batch
from heartspline.study.folder import JOURNAL, RUN_MANIFEST, verify_run
from heartspline.study.lock import LOCK_NAME

FAST = ["--no-figures", "-q", "--n-angles", "24", "--n-ctrl", "12,8", "--mesh-res", "32,16"]
_CELLS = 'false,24,"12,8","32,16"'


@pytest.fixture(scope="module")
def phantom(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The 3 mm artificial heart as NIfTI, DICOM and bitmaps with an index (read only)."""
    from heartspline.phantom import artificial_heart, write_phantom

    root = tmp_path_factory.mktemp("phantom") / "heart"
    write_phantom(artificial_heart(1, spacing=(3.0, 3.0, 3.0), supersample=1), root,
                  formats=("nifti", "dicom", "bitmap"))
    return root


def digest(root: Path) -> dict[str, str]:
    """sha256 of every file under ``root`` (links are recorded by their target's name)."""
    found: dict[str, str] = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        if p.is_symlink():
            found[rel] = "link to " + os.readlink(p)
        elif p.is_file():
            found[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return found


def _copy(phantom: Path, name: str, dst: Path) -> Path:
    dst.parent.mkdir(parents=True, exist_ok=True)
    if (phantom / name).is_dir():
        shutil.copytree(phantom / name, dst)
    else:
        shutil.copy2(phantom / name, dst)
    return dst


def _manifest(path: Path, rows: dict[str, str]) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["id,input,figures,n_angles,n_ctrl,mesh_res"]
    lines += [f"{sid},{inp},{_CELLS}" for sid, inp in rows.items()]
    path.write_text("\n".join(lines) + "\n")
    return path


def _error(capsys: pytest.CaptureFixture[str]) -> str:
    return " ".join(capsys.readouterr().err.split())


# -- item 1: inputs are sacred ------------------------------------------------------------
@pytest.mark.parametrize("layout", ["input-under-out-studies", "manifest-named-results-csv",
                                    "out-holds-the-inputs", "out-inside-an-input"])
def test_batch_refuses_an_out_that_touches_an_input_or_the_manifest(
        layout: str, phantom: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    cohort = tmp_path / "cohort"
    if layout == "input-under-out-studies":   # the issue: _commit rmtree'd 153 DICOM files
        _copy(phantom, "dicom", cohort / "studies" / "p01" / "dicom")
        manifest = _manifest(tmp_path / "m" / "manifest.csv",
                             {"p01": str(cohort / "studies" / "p01" / "dicom")})
        out, named = cohort, cohort / "studies" / "p01" / "dicom"
    elif layout == "manifest-named-results-csv":
        _copy(phantom, "image.nii.gz", tmp_path / "scans" / "p01.nii.gz")
        manifest = _manifest(cohort / "results.csv", {"p01": str(tmp_path / "scans/p01.nii.gz")})
        out, named = cohort, manifest
    elif layout == "out-holds-the-inputs":
        _copy(phantom, "image.nii.gz", cohort / "studies" / "p01" / "ct.nii.gz")
        manifest = _manifest(tmp_path / "m" / "manifest.csv",
                             {"p01": str(cohort / "studies" / "p01" / "ct.nii.gz")})
        out, named = cohort / "studies", cohort / "studies" / "p01" / "ct.nii.gz"
    else:
        _copy(phantom, "dicom", cohort / "p01")
        manifest = _manifest(tmp_path / "m" / "manifest.csv", {"p01": str(cohort / "p01")})
        out, named = cohort / "p01" / "results", cohort / "p01"
    before = digest(tmp_path)
    code = main(["batch", str(manifest), "--out", str(out), "--workers", "1", "--quiet"])
    err = _error(capsys)
    assert code == 2, err
    assert f"--out {out}" in err and str(named) in err and "inputs are never modified" in err
    assert digest(tmp_path) == before


def test_fit_never_writes_through_a_link_in_its_folder(phantom: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    src = _copy(phantom, "image.nii.gz", tmp_path / "in" / "ct.nii.gz")
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "fig05_point_cloud.png").write_bytes(b"the user's picture")
    out = tmp_path / "out"
    out.mkdir()
    (out / "figures").symlink_to(mine)
    before = digest(tmp_path)
    assert main(["fit", str(src), "--out", str(out), "-q", "--n-angles", "24",
                 "--n-ctrl", "12,8", "--mesh-res", "32,16"]) == 2
    err = _error(capsys)
    assert f"{out / 'figures'} is a symbolic link (to {mine})" in err
    assert "never writes through links" in err
    assert digest(tmp_path) == before


def test_a_lock_file_that_is_a_link_is_refused(phantom: Path, tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    src = _copy(phantom, "image.nii.gz", tmp_path / "in" / "ct.nii.gz")
    precious = tmp_path / "precious.txt"
    precious.write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).symlink_to(precious)
    manifest = _manifest(tmp_path / "m" / "m.csv", {"p": str(src)})
    before = digest(tmp_path)
    for argv in (["fit", str(src), "--out", str(out), *FAST],
                 ["batch", str(manifest), "--out", str(out), "--workers", "1", "-q"]):
        assert main(argv) == 2
        err = _error(capsys)
        assert f"{out / LOCK_NAME} is a symbolic link (to {precious})" in err, err
    assert digest(tmp_path) == before


def test_fit_never_replaces_a_file_no_run_recorded(phantom: Path, tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    src = _copy(phantom, "image.nii.gz", tmp_path / "in" / "ct.nii.gz")
    out = tmp_path / "out"
    out.mkdir()
    (out / "model.json").write_text("the user's notes")
    before = digest(tmp_path)
    assert main(["fit", str(src), "--out", str(out), *FAST]) == 2
    err = _error(capsys)
    assert f"{out / 'model.json'} exists and was not written by a heartspline run" in err
    assert digest(tmp_path) == before


def test_view_replaces_only_its_own_viewer(phantom: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    src = _copy(phantom, "image.nii.gz", tmp_path / "in" / "ct.nii.gz")
    out = tmp_path / "out"
    assert main(["fit", str(src), "--out", str(out), "-q", "--n-angles", "24",
                 "--n-ctrl", "12,8", "--mesh-res", "32,16"]) == 0
    fit_viewer = digest(out)["viewer.html"]
    assert main(["view", str(out / "model.json"), "--no-open"]) == 0
    first = (out / "model_viewer.html").read_bytes()
    assert main(["view", str(out / "model.json"), "--no-open"]) == 0   # its own: replaced
    assert (out / "model_viewer.html").read_bytes() == first
    assert digest(out)["viewer.html"] == fit_viewer                    # the fit's: untouched
    (out / "model_viewer.html").write_text("<html>the user's own page</html>")
    before = digest(tmp_path)
    capsys.readouterr()
    assert main(["view", str(out / "model.json"), "--no-open"]) == 2
    err = _error(capsys)
    assert "model_viewer.html exists and was not written by 'heartspline view model.json'" in err
    assert digest(tmp_path) == before


# -- item 2: one writer per output folder ---------------------------------------------------
_HOLD = ("import sys, time; from heartspline.study.lock import folder_lock\n"
         "with folder_lock(sys.argv[1], sys.argv[2]):\n"
         "    print('held', flush=True); time.sleep(60)\n")


@pytest.mark.parametrize("command", ["fit", "ef", "view", "batch"])
def test_a_second_writer_is_told_who_holds_the_folder(command: str, phantom: Path,
                                                      tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    src = _copy(phantom, "image.nii.gz", tmp_path / "in" / "ct.nii.gz")
    out = tmp_path / "out"
    out.mkdir()
    model = tmp_path / "in" / "model.json"
    if command == "view":
        assert main(["fit", str(src), "--out", str(tmp_path / "fitted"), *FAST]) == 0
        shutil.copy(tmp_path / "fitted" / "model.json", model)
    argv = {"fit": ["fit", str(src), "--out", str(out), *FAST],
            "ef": ["ef", str(src), str(src), "--out", str(out), *FAST],
            "view": ["view", str(model), "--out", str(out), "--no-open"],
            "batch": ["batch", str(_manifest(tmp_path / "m" / "m.csv", {"p": str(src)})),
                      "--out", str(out), "--workers", "1", "-q"]}[command]
    holder = subprocess.Popen([sys.executable, "-c", _HOLD, str(out), "batch"],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        before = digest(tmp_path)
        capsys.readouterr()
        assert main(argv) == 1
        err = _error(capsys)
        assert (f"the output folder {out} is in use by PID {holder.pid} on "
                f"{socket.gethostname()} (heartspline batch since") in err, err
        assert digest(tmp_path) == before
    finally:
        holder.kill()
        holder.wait()
    assert main(argv) == 0  # the kernel released the dead holder's lock: the folder is free


def test_a_stale_lock_of_this_host_is_taken_over_one_of_another_host_is_not(
        phantom: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = _copy(phantom, "image.nii.gz", tmp_path / "in" / "ct.nii.gz")
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    lock = out / LOCK_NAME
    lock.write_text(json.dumps({"pid": int(dead.stdout), "host": "elsewhere.example",
                                "command": "fit", "since": "2024-01-01T00:00:00"}))
    assert main(["fit", str(src), "--out", str(out), *FAST]) == 1
    err = _error(capsys)
    assert f"in use by PID {int(dead.stdout)} on elsewhere.example" in err
    assert f"remove {lock} and run again" in err and not (out / "model.json").exists()
    lock.write_text(json.dumps({"pid": int(dead.stdout), "host": socket.gethostname(),
                                "command": "fit", "since": "2024-01-01T00:00:00"}))
    assert main(["fit", str(src), "--out", str(out), *FAST]) == 0
    assert verify_run(out) is not None and not lock.exists()


# -- item 3: whole or absent ----------------------------------------------------------------
def test_a_rerun_leaves_the_files_of_one_run_only(phantom: Path, tmp_path: Path) -> None:
    src = _copy(phantom, "image.nii.gz", tmp_path / "in" / "ct.nii.gz")
    slow = ["-q", "--n-angles", "24", "--n-ctrl", "12,8", "--mesh-res", "32,16"]
    clean = tmp_path / "clean"
    assert main(["fit", str(src), "--out", str(clean), *FAST]) == 0
    out = tmp_path / "out"
    assert main(["fit", str(src), "--out", str(out), *slow]) == 0        # with figures
    assert (out / "figures").is_dir() and verify_run(out) is not None
    (out / "notes.txt").write_text("the user's")
    assert main(["fit", str(src), "--out", str(out), *FAST]) == 0        # without
    names = {k for k in digest(out) if k != "notes.txt"}
    assert names == set(digest(clean)) and not (out / "figures").exists()
    assert (out / "notes.txt").read_text() == "the user's"
    assert sorted(json.loads((out / RUN_MANIFEST).read_text())["files"]) == sorted(
        n for n in names if n != RUN_MANIFEST)


def test_an_interrupted_commit_marks_the_folder_and_a_rerun_repairs_it(phantom: Path,
                                                                       tmp_path: Path) -> None:
    src = _copy(phantom, "image.nii.gz", tmp_path / "in" / "ct.nii.gz")
    out = tmp_path / "out"
    assert main(["fit", str(src), "--out", str(out), *FAST]) == 0
    files = json.loads((out / RUN_MANIFEST).read_text())["files"]
    # as a kill between moving model.json and metrics.json leaves it
    (out / JOURNAL).write_text(json.dumps({"schema": 1, "old": sorted(files),
                                           "new": sorted(files)}))
    (out / RUN_MANIFEST).unlink()
    (out / "model.json").write_text("{}")
    assert verify_run(out) is None
    assert main(["fit", str(src), "--out", str(out), *FAST]) == 0
    assert verify_run(out) is not None and not (out / JOURNAL).exists()
    assert json.loads((out / RUN_MANIFEST).read_text())["files"]["model.json"] == \
        files["model.json"]


# -- item 4: reuse only when nothing changed -------------------------------------------------
def test_batch_reuse_sees_the_slices_an_index_names(phantom: Path, tmp_path: Path) -> None:
    bitmaps = _copy(phantom, "bitmaps", tmp_path / "cohort" / "bitmaps")
    manifest = _manifest(tmp_path / "cohort" / "manifest.csv",
                         {"p01": str(bitmaps / "index.csv")})
    out = tmp_path / "results"
    first = run_batch(manifest, out, workers=1, quiet=True)
    assert (first["ok"], first["reused"]) == (1, 0)
    result = json.loads((out / "studies" / "p01" / "result.json").read_text())
    assert str((bitmaps / "slice_0010.png").resolve()) in result["reads"]
    assert run_batch(manifest, out, workers=1, quiet=True)["reused"] == 1
    volume = json.loads((out / "studies" / "p01" / "metrics.json").read_text())["volume_ml"]
    for p in sorted(bitmaps.glob("slice_*.png"))[5:20]:   # the issue: 15 slices blanked
        iio.imwrite(p, np.zeros_like(iio.imread(p)))
    third = run_batch(manifest, out, workers=1, quiet=True)
    assert (third["run"], third["reused"]) == (1, 0)
    after = json.loads((out / "studies" / "p01" / "metrics.json").read_text()).get("volume_ml")
    assert after != volume


def test_batch_does_not_reuse_a_study_whose_run_manifest_fails(phantom: Path,
                                                               tmp_path: Path) -> None:
    src = _copy(phantom, "image.nii.gz", tmp_path / "cohort" / "ct.nii.gz")
    manifest = _manifest(tmp_path / "cohort" / "manifest.csv", {"p01": str(src)})
    out = tmp_path / "results"
    assert run_batch(manifest, out, workers=1, quiet=True)["ok"] == 1
    (out / "studies" / "p01" / JOURNAL).write_text("{}")  # as an interrupted commit leaves it
    again = run_batch(manifest, out, workers=1, quiet=True)
    assert (again["run"], again["reused"]) == (1, 0)
    assert verify_run(out / "studies" / "p01") is not None
