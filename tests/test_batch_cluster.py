"""A cohort on a real LocalCluster: failures recorded, a killed worker, reruns that skip.

One batch of six phantom studies (two broken; the worker running one of the good ones is
killed the first time) is run once for the module; the rerun works on a copy of its output.
Volumes are checked against the phantoms' exact truth.json.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

from heartspline.phantom import artificial_heart, ed_es_pair, write_phantom
from heartspline.study.batch import ALLOWED_FAILURES, LEAD_COLUMNS, run_batch

pytestmark = pytest.mark.slow
distributed = pytest.importorskip("distributed", reason="the batch tests need dask.distributed "
                                  "(pip install 'heartspline[batch]')")

# Measured errors (4 mm heart, 3x2x2 mm LV label maps, 12x10 control points): heart volumes
# -0.1 to -0.5 %, EDV +1.5 %, ESV +2.3 %, EF -0.3 points. Bounds leave room for noise in
# future extraction changes, not for a wrong study being matched to a row.
HEART_VOLUME_PCT = 1.5
LV_VOLUME_PCT = 4.0
EF_POINTS = 1.5
OPTIONS = "32,12x10,48x24,false"
HEADER = "id,command,input,ed_input,es_input,n_angles,n_ctrl,mesh_res,figures\n"


class KillOnce(distributed.WorkerPlugin):  # type: ignore[misc]
    """Fault injection from the test: the worker that starts study ``study_id`` dies once.

    A Dask worker plugin (registered on the scheduler, so workers restarted by their
    nanny get it too); a marker file beside the studies remembers that it fired.
    """

    def __init__(self, study_id: str, studies: str) -> None:
        self.study_id, self.studies = study_id, studies

    def setup(self, worker: Any) -> None:
        self.worker = worker

    def transition(self, key: Any, start: str, finish: str, **kwargs: Any) -> None:
        if finish != "executing" or f"heartspline-{self.study_id}-" not in str(key):
            return
        Path(self.studies).mkdir(parents=True, exist_ok=True)
        try:
            fd = os.open(Path(self.studies) / f".{self.study_id}.crashed",
                         os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return
        os.close(fd)
        os.kill(os.getpid(), signal.SIGKILL)


def _heart(level: int, folder: Path) -> dict[str, Path]:
    return write_phantom(artificial_heart(level, spacing=(4.0, 4.0, 4.0)), folder,
                         formats=("nifti",))


@pytest.fixture(scope="module")
def cohort(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("cohort")
    data = root / "data"
    h1 = _heart(1, data / "heart1")
    shutil.copytree(data / "heart1", data / "heart1_copy")
    h3 = _heart(3, data / "heart3")
    pair = ed_es_pair(spacing=(3.0, 2.0, 2.0))
    ed = write_phantom(pair.ed, data / "lv_ed", formats=("nifti",))
    es = write_phantom(pair.es, data / "lv_es", formats=("nifti",))
    (data / "broken").mkdir()
    raw = h1["nifti"].read_bytes()
    (data / "broken" / "truncated.nii.gz").write_bytes(raw[: len(raw) // 2])
    import nibabel as nib

    img = nib.load(h1["nifti"])
    nib.save(nib.Nifti1Image(np.zeros(img.shape, np.float32), img.affine),
             data / "broken" / "empty.nii.gz")
    manifest = root / "manifest.csv"
    manifest.write_text(HEADER + "".join(f"{row},{OPTIONS}\n" for row in (
        "heart1,,data/heart1/image.nii.gz,,",
        "heart1_copy,fit,data/heart1_copy/image.nii.gz,,",
        "heart3,,data/heart3/image.nii.gz,,",
        "lv_ef,ef,,data/lv_ed/labels.nii.gz,data/lv_es/labels.nii.gz",
        "truncated,,data/broken/truncated.nii.gz,,",
        "empty,,data/broken/empty.nii.gz,,")))
    lines: list[str] = []
    import dask
    from distributed import Client, LocalCluster

    with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}), \
            LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster:
        with Client(cluster) as client:  # the plugin stays on the scheduler for every worker
            client.register_plugin(KillOnce("heart3", str(root / "out" / "studies")))
        summary = run_batch(manifest, root / "out", scheduler=cluster.scheduler_address,
                            progress=lines.append)
        address = cluster.scheduler_address
    return {"address": address, "root": root, "out": root / "out", "manifest": manifest,
            "summary": summary,
            "lines": lines, "truth": {"heart1": json.loads(h1["truth"].read_text()),
                                      "heart3": json.loads(h3["truth"].read_text()),
                                      "lv": pair.truth},
            "ed": ed, "es": es}


def _results(out: Path) -> pd.DataFrame:
    return pd.read_csv(out / "results.csv").set_index("id")


def test_ok_studies_match_the_truth_and_failures_are_recorded(cohort: dict[str, Any]) -> None:
    res = _results(cohort["out"])
    assert cohort["summary"] | {"wall_s": 0} == {
        "studies": 6, "ok": 4, "failed": 2, "reused": 0, "run": 6, "wall_s": 0,
        "results_csv": str(cohort["out"] / "results.csv"),
        "results_parquet": str(cohort["out"] / "results.parquet"),
        "cluster": cohort["address"]}
    assert list(res.index) == ["heart1", "heart1_copy", "heart3", "lv_ef", "truncated", "empty"]
    assert res["status"].tolist() == ["ok"] * 4 + ["failed"] * 2
    truth = cohort["truth"]
    for sid, level in (("heart1", "heart1"), ("heart1_copy", "heart1"), ("heart3", "heart3")):
        exact = truth[level]["surfaces"]["outer"]["volume_ml"]
        assert abs(res.loc[sid, "volume_ml"] / exact - 1) * 100 < HEART_VOLUME_PCT
    lv = truth["lv"]
    assert abs(res.loc["lv_ef", "edv_ml"] / lv["edv_ml"] - 1) * 100 < LV_VOLUME_PCT
    assert abs(res.loc["lv_ef", "esv_ml"] / lv["esv_ml"] - 1) * 100 < LV_VOLUME_PCT
    assert abs(res.loc["lv_ef", "ef_percent"] - lv["ef_percent"]) < EF_POINTS
    assert res.loc["truncated", "error_class"] == "ReaderError"
    assert "the file is truncated or damaged" in res.loc["truncated", "error_message"]
    assert res.loc["empty", "error_class"] == "InputError"
    assert "the image is constant" in res.loc["empty", "error_message"]
    assert res.loc[["heart1", "lv_ef"], "error_class"].isna().all()
    assert (res["duration_s"] > 0).all() and res["checksum"].str.len().eq(64).all()
    assert res["batch"].nunique() == 1 and not res["reused"].any()
    assert len(cohort["lines"]) == 6 and cohort["lines"][-1].startswith("study 6/6 ")


def test_each_study_has_its_folder_log_and_outputs(cohort: dict[str, Any]) -> None:
    studies = cohort["out"] / "studies"
    assert sorted(p.name for p in studies.iterdir() if not p.name.startswith(".")) == sorted(
        ["heart1", "heart1_copy", "heart3", "lv_ef", "truncated", "empty"])
    ok = studies / "heart1"
    assert {"log.txt", "result.json", "metrics.json", "model.json", "surface.stl",
            "surface.vtp"} <= {p.name for p in ok.iterdir()}
    assert json.loads((ok / "metrics.json").read_text())["volume_ml"] == pytest.approx(
        _results(cohort["out"]).loc["heart1", "volume_ml"], rel=1e-15)
    log = (ok / "log.txt").read_text()
    assert "fitting the outer surface" in log and "status: ok" in log
    assert {"ed", "es", "metrics.json"} <= {p.name for p in (studies / "lv_ef").iterdir()}
    failed = (studies / "truncated" / "log.txt").read_text()
    assert "Traceback (most recent call last)" in failed and "ReaderError" in failed
    assert "status: failed" in failed
    stored = json.loads((studies / "empty" / "result.json").read_text())
    assert stored["row"]["error_class"] == "InputError"


def test_a_killed_worker_loses_nothing(cohort: dict[str, Any]) -> None:
    studies = cohort["out"] / "studies"
    assert (studies / ".heart3.crashed").is_file()         # the worker did die once
    res = _results(cohort["out"])
    assert res.loc["heart3", "status"] == "ok" and len(res) == 6
    assert not (res["status"] == "pending").any()
    left = [p.name for p in studies.iterdir() if ".tmp-" in p.name or ".old-" in p.name]
    assert left == [] and not list(cohort["out"].glob(".results.tmp-*"))


def test_same_inputs_give_identical_metrics(cohort: dict[str, Any]) -> None:
    res = _results(cohort["out"])
    metrics = [c for c in res.columns if c not in LEAD_COLUMNS and c != "input.path"]
    assert len(metrics) > 20
    pd.testing.assert_series_equal(res.loc["heart1", metrics], res.loc["heart1_copy", metrics],
                                   check_exact=True, check_names=False)
    assert res.loc["heart1", "checksum"] == res.loc["heart1_copy", "checksum"]
    assert res.loc["heart1", "checksum"] != res.loc["heart3", "checksum"]


def test_csv_and_parquet_hold_the_same_rows(cohort: dict[str, Any]) -> None:
    csv = pd.read_csv(cohort["out"] / "results.csv")
    parquet = pd.read_parquet(cohort["out"] / "results.parquet")
    assert list(csv.columns) == list(parquet.columns)
    assert list(csv.columns[: len(LEAD_COLUMNS)]) == list(LEAD_COLUMNS)
    for col in ("volume_ml", "duration_s", "edv_ml"):
        np.testing.assert_array_equal(csv[col].to_numpy(float), parquet[col].to_numpy(float))
    assert csv["status"].tolist() == parquet["status"].tolist()
    assert str(parquet["n_points"].dtype) == "Int64"


def _mtimes(folder: Path) -> dict[str, int]:
    return {p.relative_to(folder).as_posix(): p.stat().st_mtime_ns
            for p in folder.rglob("*") if p.is_file()}


def test_rerun_skips_finished_studies_and_redoes_the_rest(
        cohort: dict[str, Any], tmp_path: Path) -> None:
    """The rerun goes to an existing scheduler (the --scheduler path)."""
    root = tmp_path / "cohort"
    shutil.copytree(cohort["root"], root)                  # keeps mtimes (copy2)
    out = root / "out"
    before = {sid: _mtimes(out / "studies" / sid) for sid in ("heart1_copy", "lv_ef", "heart3")}
    shutil.rmtree(root / "data" / "heart3")                # heart3's image changes: level 2
    level2 = _heart(2, root / "data" / "heart3")
    (out / "studies" / "heart1" / "surface.stl").write_bytes(b"damaged")   # invalid output
    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster:
        summary = run_batch(root / "manifest.csv", out, scheduler=cluster.scheduler_address,
                            quiet=True)
    assert (summary["reused"], summary["run"], summary["ok"], summary["failed"]) == (2, 4, 4, 2)
    assert summary["cluster"] == cluster.scheduler_address
    res = _results(out)
    assert res["reused"].tolist() == [False, True, False, True, False, False]
    first_batch = _results(cohort["out"])["batch"].iloc[0]
    assert (res["batch"] == first_batch).tolist() == res["reused"].tolist()
    for sid in ("heart1_copy", "lv_ef"):
        assert _mtimes(out / "studies" / sid) == before[sid]
    assert _mtimes(out / "studies" / "heart3") != before["heart3"]
    exact = json.loads(level2["truth"].read_text())["surfaces"]["outer"]["volume_ml"]
    assert abs(res.loc["heart3", "volume_ml"] / exact - 1) * 100 < HEART_VOLUME_PCT
    first = _results(cohort["out"])
    assert res.loc["heart3", "checksum"] != first.loc["heart3", "checksum"]
    assert res.loc["heart3", "volume_ml"] != first.loc["heart3", "volume_ml"]
    assert res.loc["heart1", "volume_ml"] == first.loc["heart1", "volume_ml"]   # redone, same
    assert (out / "studies" / "heart1" / "surface.stl").stat().st_size > 1000
