"""Many studies on a Dask cluster: a manifest in, one results table and a folder per study out.

A batch never loses finished work:

- The manifest is validated up front (:mod:`~heartspline.study.batch.manifest`).
- Each study runs on a worker (:func:`run_study`) into a temporary folder under
  ``DIR/studies/`` that is renamed to ``DIR/studies/<id>/`` when the study ends, ok or
  failed: the folder holds the study's outputs, ``log.txt`` (progress, printed output,
  warnings, the traceback of a failure) and ``result.json`` (its results row, the
  checksum of its inputs and options, and the sha256 of every output file).
- A failed study is recorded and the others go on. A worker that dies (killed, out of
  memory) loses only the study it was running: Dask reschedules it on another worker, up
  to :data:`ALLOWED_FAILURES` times.
- ``DIR/results.csv`` and ``DIR/results.parquet`` are rewritten atomically after every
  finished study, one row per manifest row (``status`` ok, failed or pending).
- Rerunning a batch reuses every study whose folder is complete and valid for the same
  checksum (:mod:`~heartspline.study.batch.reuse`) and redoes the rest.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import socket
import sys
import time
import traceback
import uuid
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import Any

from heartspline.errors import OutputError
from heartspline.study.batch.cluster import (
    batch_lock,
    check_out,
    check_workers_see,
    client,
    is_study_folder,
)
from heartspline.study.batch.manifest import StudySpec, read_manifest
from heartspline.study.batch.reuse import (
    finished_row,
    outside_reads,
    recording_reads,
    study_checksum,
    write_result,
)
from heartspline.study.batch.tables import LEAD_COLUMNS, flatten_metrics, write_tables
from heartspline.study.options import FitOptions
from heartspline.study.progress import Progress

__all__ = ["run_batch", "run_study"]


# -- one study, on a worker -------------------------------------------------------------
def _new_tmp(studies: Path, study_id: str) -> Path:
    """A new private folder for one attempt at a study (permissions from the umask)."""
    tmp = studies / f".{study_id}.tmp-{uuid.uuid4().hex[:12]}"
    tmp.mkdir()
    return tmp


def _commit(tmp: Path, final: Path, row: dict[str, Any], reads: dict[str, str]) -> None:
    """Write ``result.json`` into ``tmp`` and move the folder to ``final`` (replacing it).

    Only a study folder a batch wrote is replaced; anything else at ``final`` (a link, a
    user's folder) is left alone and the attempt dropped with an :class:`OutputError`.
    """
    if os.path.lexists(final) and not is_study_folder(final):
        shutil.rmtree(tmp, ignore_errors=True)
        raise OutputError(f"{final} is not a study folder that a batch wrote (a link, or no "
                          "result.json); it was left alone and this study not saved: move it "
                          "away and run the batch again")
    write_result(tmp, row, reads)
    if final.exists():
        old = final.with_name(f".{final.name}.old-{uuid.uuid4().hex[:8]}")
        os.replace(final, old)
        os.replace(tmp, final)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, final)


def _base_row(spec: StudySpec, batch: str | None) -> dict[str, Any]:
    row: dict[str, Any] = dict.fromkeys(LEAD_COLUMNS)
    row.update(id=spec.id, command=spec.command, status="pending", reused=False, batch=batch,
               **spec.inputs)
    return row


def _execute(spec: StudySpec, out: Path, progress: Progress) -> tuple[dict[str, Any], list[str]]:
    """Run the study's command into ``out``; its metrics and warnings."""
    from heartspline.study import run_ef, run_fit

    if spec.command == "fit":
        result = run_fit(spec.inputs["input"], out, spec.options, progress)
        return result.metrics, result.warnings
    ed = spec.inputs.get("ed_input", spec.inputs.get("input"))
    return run_ef(str(ed), spec.inputs.get("es_input"), out, spec.options, progress), []


def run_study(spec: StudySpec, studies_dir: str | Path, batch: str = "") -> dict[str, Any]:
    """Run one study into ``studies_dir/<id>/``, or reuse its finished folder; its row.

    The unit of work of :func:`run_batch` (it runs on a worker). Exceptions of the study
    are caught and recorded (``status="failed"``, ``error_class``, ``error_message``, the
    traceback in ``log.txt``); only the death of the process loses the attempt, and then
    nothing is written under the final name.

    Parameters
    ----------
    spec : StudySpec
    studies_dir : str or Path
        The batch's ``studies`` folder (on a file system every worker sees).
    batch : str
        Id of the batch run, stored in the row (``batch``) of a study computed now.

    Returns
    -------
    dict
        The results row: :data:`LEAD_COLUMNS` and the study's scalar metrics
        (:func:`flatten_metrics`). A complete, valid folder with the same checksum is
        reused without running anything; ``reused`` is then True unless that folder was
        written by this same ``batch`` (a result lost with a dead worker and recomputed).
    """
    studies = Path(studies_dir)
    final = studies / spec.id
    start = time.perf_counter()
    row = _base_row(spec, batch)
    reused: dict[str, Any] | None = None
    notes: list[str] = []
    opened: set[str] = set()
    tmp = _new_tmp(studies, spec.id)
    with open(tmp / "log.txt", "w", encoding="utf-8") as log:

        def progress(stage: str) -> None:
            log.write(f"[{time.perf_counter() - start:8.2f} s] {stage}\n")
            log.flush()

        log.write(f"study {spec.id} ({spec.command}, manifest line {spec.line}) on "
                  f"{socket.gethostname()} pid {os.getpid()}\n")
        log.write(f"inputs: {json.dumps(dict(spec.inputs))}\n")
        log.write(f"options: {json.dumps(asdict(spec.options), default=str)}\n")
        try:
            row["checksum"] = study_checksum(spec)
            reused = finished_row(final, row["checksum"])
            if reused is None:
                progress(f"checksum {row['checksum']}")
                with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log), \
                        warnings.catch_warnings(record=True) as caught, \
                        recording_reads() as opened:
                    warnings.simplefilter("always")
                    metrics, notes = _execute(spec, tmp, progress)
                row.update({**flatten_metrics(metrics), **row, "status": "ok"})
                notes += [str(w.message) for w in caught]
        except Exception as exc:
            log.write(traceback.format_exc())
            row.update(status="failed", error_class=type(exc).__name__,
                       error_message=str(exc) or repr(exc))
        row["duration_s"] = time.perf_counter() - start
        log.writelines(f"warning: {n}\n" for n in notes)
        log.write(f"status: {row['status']} after {row['duration_s']:.2f} s\n")
    if reused is not None:
        shutil.rmtree(tmp, ignore_errors=True)
        return {**reused, "reused": reused.get("batch") != batch}
    _commit(tmp, final, row, outside_reads(opened, spec, tmp) if row["status"] == "ok" else {})
    return row


def _lost_row(spec: StudySpec, exc: BaseException, studies: Path,
              batch: str) -> dict[str, Any]:
    """Record a study whose task itself failed (its workers died): folder and row."""
    from distributed import KilledWorker

    row = _base_row(spec, batch)
    message = str(exc) or repr(exc)
    if isinstance(exc, KilledWorker):
        message = (f"the worker running this study died {exc.allowed_failures + 1} times "
                   "(killed, or out of memory); check the study alone with 'heartspline fit', "
                   f"or give the workers more memory ({message})")
    row.update(status="failed", error_class=type(exc).__name__, error_message=message)
    tmp = _new_tmp(studies, spec.id)
    (tmp / "log.txt").write_text(f"study {spec.id}: no attempt finished\n{message}\n"
                                 + "".join(traceback.format_exception(exc)))
    _commit(tmp, studies / spec.id, row, {})
    return row


# -- the batch, on the client -----------------------------------------------------------
def _clean_stale(out: Path, studies: Path) -> None:
    """Remove what dead attempts left behind: temporary study folders and tables."""
    for p in [*studies.glob(".*.tmp-*"), *studies.glob(".*.old-*"), *out.glob(".results.tmp-*")]:
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)


class _Report:
    """Progress over studies: the caller's callback, or a tqdm bar, or nothing."""

    def __init__(self, progress: Progress | None, quiet: bool, total: int) -> None:
        self.progress, self.total, self.done = progress, total, 0
        self.bar: Any = None
        if progress is None and not quiet:
            from tqdm import tqdm

            self.bar = tqdm(total=total, unit="study", file=sys.stderr, dynamic_ncols=True)

    def __call__(self, row: dict[str, Any]) -> None:
        self.done += 1
        what = "reused" if row["reused"] else row["status"]
        if row["status"] == "failed":
            what += f" ({row['error_class']}: {row['error_message']})"
        if self.progress is not None:
            self.progress(f"study {self.done}/{self.total} {row['id']}: {what}")
        elif self.bar is not None:
            self.bar.set_postfix_str(f"{row['id']}: {what}"[:60])
            self.bar.update(1)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run_batch(manifest: str | Path, out_dir: str | Path, *, scheduler: str | None = None,
              workers: int | None = None, progress: Progress | None = None,
              options: FitOptions | None = None, quiet: bool = False) -> dict[str, Any]:
    """Run every study of a manifest on a Dask cluster; nothing finished is ever lost.

    Parameters
    ----------
    manifest : str or Path
        CSV, one row per study (see :func:`read_manifest`); validated before anything runs.
    out_dir : str or Path
        Output folder: ``results.csv``, ``results.parquet`` and ``studies/<id>/``. Must be
        on a file system that every worker sees at the same path.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); ``workers`` is then
        ignored. By default a :class:`distributed.LocalCluster` is started.
    workers : int, optional
        Local worker processes (one thread each); default the number of CPUs.
    progress : callable, optional
        Called with one line per finished study (``"study 3/8 s07: ok"``). Without it a
        tqdm bar over studies is drawn on stderr, unless ``quiet``.
    options : FitOptions, optional
        Defaults of every study; the manifest's cells override them.
    quiet : bool
        No progress bar (when ``progress`` is None).

    Returns
    -------
    dict
        ``studies``, ``ok``, ``failed``, ``reused`` (finished folders found valid), ``run``
        (studies computed now), ``wall_s``, ``results_csv``, ``results_parquet``,
        ``cluster``.

    Raises
    ------
    InputError
        The manifest has problems (all listed; nothing run), or the scheduler cannot be
        reached.
    UsageError
        The output folder is, holds or lies inside an input or the manifest, or holds a
        link or a user's file where the batch writes (:func:`check_out`); nothing run.
    OutputError
        The output folder cannot be written, another writer holds its lock ("in use by
        PID ... on HOST"), or a worker does not see it.
    """
    start = time.perf_counter()
    specs = read_manifest(manifest, options)
    out = Path(os.path.abspath(out_dir))
    check_out(out, manifest, specs)
    studies = out / "studies"
    try:
        studies.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create {studies}: {exc.strerror}; choose a writable --out "
                          "folder") from exc
    batch = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()) + f"-{uuid.uuid4().hex[:6]}"
    rows = {s.id: _base_row(s, None) for s in specs}
    report = _Report(progress, quiet, len(specs))
    try:
        with batch_lock(out), client(scheduler, workers) as connection:
            _clean_stale(out, studies)
            if scheduler:
                check_workers_see(connection, out)
            n = len(connection.scheduler_info()["workers"])
            cluster = scheduler or f"local, {n} worker{'s' * (n != 1)}"
            from distributed import as_completed

            futures = {connection.submit(run_study, s, str(studies), batch, pure=False,
                                     key=f"heartspline-{s.id}-{uuid.uuid4().hex[:8]}"): s
                       for s in specs}
            for future in as_completed(list(futures)):
                spec = futures.pop(future)     # released: a dead worker cannot lose it
                try:
                    row = future.result()
                except Exception as exc:
                    row = _lost_row(spec, exc, studies, batch)
                del future
                rows[spec.id] = row
                write_tables(out, rows.values())
                report(row)
            _clean_stale(out, studies)
    finally:
        report.close()
    done = list(rows.values())
    return {"studies": len(done), "ok": sum(r["status"] == "ok" for r in done),
            "failed": sum(r["status"] == "failed" for r in done),
            "reused": sum(bool(r["reused"]) for r in done),
            "run": sum(not r["reused"] for r in done), "wall_s": time.perf_counter() - start,
            "results_csv": str(out / "results.csv"),
            "results_parquet": str(out / "results.parquet"), "cluster": cluster}
