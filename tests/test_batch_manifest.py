"""Batch manifest validation, option cells, checksums and the results table (no cluster)."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from heartspline.cli import main
from heartspline.errors import InputError, OutputError
from heartspline.study.batch import (
    LEAD_COLUMNS,
    StudySpec,
    flatten_metrics,
    read_manifest,
    run_batch,
    study_checksum,
)
from heartspline.study.batch.cluster import batch_lock
from heartspline.study.batch.runner import _lost_row
from heartspline.study.batch.tables import table
from heartspline.study.options import FitOptions


def _write(folder: Path, text: str) -> Path:
    (folder / "a.nii.gz").write_bytes(b"not really an image")
    (folder / "b.nii.gz").write_bytes(b"another")
    path = folder / "manifest.csv"
    path.write_text(text)
    return path


def test_every_problem_is_listed_and_nothing_runs(tmp_path: Path) -> None:
    manifest = _write(tmp_path, (
        "id,input,ed_input,es_input,command,n_ctl,n_ctrl,figures\n"
        "s1,a.nii.gz,,,,,16x12,false\n"
        "s1,b.nii.gz,,,,,,\n"            # repeated id
        ",a.nii.gz,,,,,,\n"              # empty id
        "s/3,a.nii.gz,,,,,,\n"           # id that is not a folder name
        "s4,missing.nii.gz,,,,,,\n"      # input that does not exist
        "s5,a.nii.gz,,,,,16;x,\n"        # option that does not parse
        "s6,a.nii.gz,,,,,,maybe\n"       # bool that does not parse
        "s7,,a.nii.gz,,,,,\n"            # ef without es_input
        "s8,a.nii.gz,,,segment,,,\n"))   # unknown command
    out = tmp_path / "out"
    with pytest.raises(InputError, match=r"has 9 problem\(s\); nothing was run") as info:
        run_batch(manifest, out, workers=1, quiet=True)
    text = str(info.value)
    for expected in ("unknown column 'n_ctl' (did you mean 'n_ctrl'?)",
                     "id 's1' appears on lines 2, 3",
                     "line 4: the id is empty",
                     "line 5 (s/3): id 's/3' may hold only",
                     f"line 6 (s4): input {tmp_path / 'missing.nii.gz'} does not exist",
                     "line 7 (s5): n_ctrl='16;x' is not 2 integers like 16,12",
                     "line 8 (s6): figures='maybe' is not true or false",
                     "line 9 (s7): an ef study needs ed_input and es_input",
                     "line 10 (s8): command 'segment' is not one of ['fit', 'ef']"):
        assert expected in text
    assert not out.exists()


def test_option_cells_override_the_defaults(tmp_path: Path) -> None:
    manifest = _write(tmp_path, (
        "id,input,ed_input,es_input,n_ctrl,mesh_res,figures,compare,seed_point,threshold,model\n"
        "p,a.nii.gz,,,16x12,\"48,24\",no,\"cartesian,radial\",\"1.5, -2, 30\",-200,\n"
        "q,,a.nii.gz,b.nii.gz,20 14,,,,,,radial\n"
        "\n"))
    base = FitOptions(figures=True, n_angles=30)
    p, q = read_manifest(manifest, base)
    assert (p.id, p.command, q.command) == ("p", "fit", "ef")
    assert p.inputs == {"input": str(tmp_path / "a.nii.gz")}
    assert q.inputs == {"ed_input": str(tmp_path / "a.nii.gz"),
                        "es_input": str(tmp_path / "b.nii.gz")}
    assert p.options == FitOptions(n_ctrl=(16, 12), mesh_res=(48, 24), figures=False,
                                   compare=("cartesian", "radial"), n_angles=30,
                                   seed_point=(1.5, -2.0, 30.0), threshold=-200.0)
    assert q.options == FitOptions(n_ctrl=(20, 14), model="radial", n_angles=30)


def test_bad_model_and_target_values_are_caught_up_front(tmp_path: Path) -> None:
    manifest = _write(tmp_path, "id,input,model,target\nx,a.nii.gz,bspline,lv\n")
    with pytest.raises(InputError, match=r"2 problem\(s\)") as info:
        read_manifest(manifest)
    assert "model='bspline' is not a model" in str(info.value)
    assert "target='lv' is not one of" in str(info.value)


def test_cli_reports_a_bad_manifest_with_exit_code_3(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    manifest = _write(tmp_path, "id,inpt\nx,a.nii.gz\n")
    code = main(["batch", str(manifest), "--out", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 3
    assert "unknown column 'inpt' (did you mean 'input'?)" in err
    assert not (tmp_path / "out").exists()


def test_a_second_batch_cannot_write_into_the_same_folder(tmp_path: Path) -> None:
    manifest = _write(tmp_path, "id,input\nx,a.nii.gz\n")
    out = tmp_path / "out"
    out.mkdir()
    with batch_lock(out), pytest.raises(OutputError, match="another heartspline batch is "
                                                              "writing into"):
        run_batch(manifest, out, workers=1, quiet=True)
    assert not (out / "results.csv").exists()


def _spec(inputs: dict[str, Path], options: FitOptions | None = None) -> StudySpec:
    return StudySpec("s", "fit", {k: str(v) for k, v in inputs.items()},
                     options or FitOptions(), 2)


def test_checksum_covers_bytes_names_and_options_not_paths(tmp_path: Path) -> None:
    one, two = tmp_path / "one" / "scan", tmp_path / "two" / "scan"
    one.mkdir(parents=True)
    for name in ("b.dcm", "a.dcm", "sub/c.dcm"):
        (one / name).parent.mkdir(exist_ok=True)
        (one / name).write_bytes(name.encode() * 100)
    (one.parent / "truth.json").write_text('{"volume_ml": 1}')
    shutil.copytree(one.parent, two.parent, dirs_exist_ok=True)
    ref = study_checksum(_spec({"input": one}))
    assert len(ref) == 64
    assert study_checksum(_spec({"input": two})) == ref               # moved cohort
    assert study_checksum(_spec({"input": one}, FitOptions(n_ctrl=(16, 12)))) == ref
    assert study_checksum(_spec({"input": one}, FitOptions(n_ctrl=(16, 10)))) != ref
    assert study_checksum(_spec({"ed_input": one})) != ref            # role is hashed
    (two / "sub" / "c.dcm").write_bytes(b"sub/c.dcm" * 99 + b"sub/c.dcX")
    assert study_checksum(_spec({"input": two})) != ref               # one byte
    shutil.copytree(one.parent, tmp_path / "three", dirs_exist_ok=True)
    (tmp_path / "three" / "truth.json").write_text('{"volume_ml": 2}')
    assert study_checksum(_spec({"input": tmp_path / "three" / "scan"})) != ref
    shutil.copytree(one.parent, tmp_path / "four", dirs_exist_ok=True)
    (tmp_path / "four" / "scan" / "a.dcm").rename(tmp_path / "four" / "scan" / "z.dcm")
    assert study_checksum(_spec({"input": tmp_path / "four" / "scan"})) != ref


def test_checksum_of_a_file_is_the_documented_sha256(tmp_path: Path) -> None:
    f = tmp_path / "image.nii.gz"
    f.write_bytes(bytes(range(256)) * 5000)
    spec = _spec({"input": f})
    from heartspline import __version__

    h = hashlib.sha256()
    opts = {k: list(v) if isinstance(v, tuple) else v
            for k, v in FitOptions().__dict__.items()}
    h.update(json.dumps({"heartspline": __version__, "command": "fit", "options": opts,
                         "roles": ["input"]}, sort_keys=True).encode())
    h.update(f"\0input\0image.nii.gz\0{f.stat().st_size}\0".encode() + f.read_bytes())
    assert study_checksum(spec) == h.hexdigest()


def test_checksum_of_a_missing_input_says_where(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"gone does not exist on .*; inputs must lie on a "
                                         r"file system that the client and every worker"):
        study_checksum(_spec({"input": tmp_path / "gone"}))


def test_flatten_metrics_keeps_scalars_with_dotted_names() -> None:
    metrics = {"volume_ml": 12.5, "n_points": np.int64(7), "model": "radial", "ok": True,
               "none": None, "degree": [3, 3],
               "surfaces": {"outer": {"volume_ml": 12.5, "grid": np.zeros(3)}}}
    assert flatten_metrics(metrics) == {"volume_ml": 12.5, "n_points": 7, "model": "radial",
                                        "ok": True, "none": None,
                                        "surfaces.outer.volume_ml": 12.5}
    assert type(flatten_metrics(metrics)["n_points"]) is int


def test_table_types_survive_parquet(tmp_path: Path) -> None:
    rows = [{**dict.fromkeys(LEAD_COLUMNS), "id": "a", "status": "ok", "reused": False,
             "volume_ml": 1.5, "n_points": 10, "model": "cylindrical", "mixed": 1},
            {**dict.fromkeys(LEAD_COLUMNS), "id": "b", "status": "failed", "reused": True,
             "error_class": "FitError", "error_message": "too few", "mixed": "x"}]
    frame = table(rows)
    assert list(frame.columns[:len(LEAD_COLUMNS)]) == list(LEAD_COLUMNS)
    assert list(frame.columns[len(LEAD_COLUMNS):]) == ["mixed", "model", "n_points",
                                                       "volume_ml"]
    frame.to_parquet(tmp_path / "t.parquet", index=False)
    back = pd.read_parquet(tmp_path / "t.parquet")
    assert back["n_points"].tolist()[0] == 10 and pd.isna(back["n_points"][1])
    assert str(back["n_points"].dtype) == "Int64"
    assert back["mixed"].tolist() == ["1", "x"]
    assert back["reused"].tolist() == [False, True]
    assert np.isnan(back["volume_ml"][1]) and back["volume_ml"][0] == 1.5


def test_a_lost_study_gets_a_failed_row_and_a_folder(tmp_path: Path) -> None:
    from distributed import KilledWorker

    (tmp_path / "in.nii.gz").write_bytes(b"x")
    spec = _spec({"input": tmp_path / "in.nii.gz"})
    died = KilledWorker("heartspline-s-1", SimpleNamespace(address="tcp://w:1"), 2)
    row = _lost_row(spec, died, tmp_path, "b1")
    assert (row["status"], row["error_class"], row["batch"]) == ("failed", "KilledWorker", "b1")
    assert row["error_message"].startswith("the worker running this study died 3 times")
    stored = json.loads((tmp_path / "s" / "result.json").read_text())
    assert stored["row"] == row and set(stored["files"]) == {"log.txt"}
    assert "no attempt finished" in (tmp_path / "s" / "log.txt").read_text()


def test_batch_exit_code_is_1_when_a_study_failed(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture) -> None:
    from heartspline.phantom import artificial_heart, write_phantom

    good = write_phantom(artificial_heart(1, spacing=(3.0, 3.0, 3.0)), tmp_path / "good",
                         formats=("nifti",))["nifti"]
    broken = tmp_path / "broken.nii"
    broken.write_bytes(good.read_bytes()[:400])
    manifest = tmp_path / "m.csv"
    manifest.write_text(f"id,input\nok,{good}\nbad,{broken}\n")
    code = main(["batch", str(manifest), "--out", str(tmp_path / "out"), "--quiet",
                 "--workers", "1", "--no-figures"])
    assert code == 1
    assert "1 of 2 studies failed" in capsys.readouterr().err
