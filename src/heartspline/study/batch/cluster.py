"""Where a batch runs: a Dask client on a scheduler or a local cluster; its output folder.

:func:`client` connects to ``--scheduler`` or starts a :class:`distributed.LocalCluster`
(one thread per worker, a study may take its worker down :data:`ALLOWED_FAILURES` times);
:func:`check_workers_see` fails early without a shared file system; :func:`check_out`
refuses an output folder that holds an input, the manifest, a link or a user's file where
the batch writes; :func:`batch_lock` keeps every other writer (a batch, ``fit``, ``ef``,
``view``) out of the output folder while the batch runs.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from heartspline.errors import (
    DependencyError,
    HeartsplineError,
    InputError,
    OutputError,
    UsageError,
)
from heartspline.study.batch.manifest import StudySpec
from heartspline.study.lock import folder_lock
from heartspline.study.outputs import refuse_overlap

__all__ = ["ALLOWED_FAILURES", "TABLES", "batch_lock", "check_out", "check_workers_see",
           "client", "is_study_folder"]

#: The results tables a batch writes at the top of its folder.
TABLES = ("results.csv", "results.parquet")

#: Times a study may take its worker down with it before it is recorded as failed
#: (``distributed.scheduler.allowed-failures`` of the local cluster).
ALLOWED_FAILURES = 2


def is_study_folder(folder: Path) -> bool:
    """Whether ``folder`` is a study folder a batch committed: no link, has result.json."""
    return not folder.is_symlink() and folder.is_dir() and (folder / "result.json").is_file()


def check_out(out: Path, manifest: str | Path, specs: Iterable[StudySpec]) -> None:
    """Refuse an output folder where the batch would touch a user's file; before any work.

    The folder may not be, lie inside or hold the manifest or any study's input (a study's
    folder ``studies/<id>`` is replaced whole, the tables are rewritten). ``studies`` may
    not be a link or a file, an existing ``studies/<id>`` must be a study folder a batch
    wrote, and an existing ``results.csv`` a batch's table.

    Raises
    ------
    UsageError
        Naming the paths (exit code 2).
    """
    refuse_overlap(out, manifest, "the manifest")
    specs = list(specs)
    for spec in specs:
        for role, path in spec.inputs.items():
            refuse_overlap(out, path, f"the {role} of study {spec.id}")
    studies = out / "studies"
    found: list[str] = []
    if studies.is_symlink() or (studies.exists() and not studies.is_dir()):
        found.append(f"{studies} is a link or a file")
    else:
        found += [str(studies / s.id) for s in specs
                  if os.path.lexists(studies / s.id) and not is_study_folder(studies / s.id)]
    for name in TABLES:
        table = out / name
        if table.is_symlink() or (table.exists() and not table.is_file()):
            found.append(f"{table} is a link or a folder")
    csv = out / TABLES[0]
    if csv.is_file() and not csv.is_symlink():
        with open(csv, encoding="utf-8", errors="replace") as fh:
            if not fh.readline().startswith("id,command,status,"):
                found.append(f"{csv} is not a batch's results table")
    if found:
        raise UsageError(f"the batch would replace what it did not write in {out}: "
                         f"{'; '.join(found)}; heartspline never replaces a user's file or "
                         "writes through a link: move them away or choose another --out folder")


@contextlib.contextmanager
def batch_lock(out: Path) -> Iterator[None]:
    """Hold the output folder's lock (:func:`~heartspline.study.lock.folder_lock`)."""
    with folder_lock(out, "batch"):
        yield


@contextlib.contextmanager
def client(scheduler: str | None, workers: int | None) -> Iterator[Any]:
    """A distributed Client: on the scheduler at ``scheduler``, or on a new LocalCluster."""
    try:
        import dask
        from distributed import Client, LocalCluster
    except ImportError as exc:
        raise DependencyError("the batch runner needs dask.distributed, pandas and pyarrow; "
                              "install them with pip install 'heartspline[batch]'") from exc
    if scheduler:
        try:
            connection = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"cannot reach the Dask scheduler at {scheduler}: {exc}; start one "
                             "with 'dask scheduler' or check the address") from exc
        try:
            yield connection
        finally:
            connection.close()
        return
    n = (os.cpu_count() or 1) if workers is None else workers
    if n < 1:
        raise InputError(f"workers must be at least 1; got {workers}")
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES}):
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
    except RuntimeError as exc:
        raise HeartsplineError(
            f"the {n} local Dask workers failed to start ({exc}); a script that calls "
            "run_batch must do so under 'if __name__ == \"__main__\":' (the workers are "
            "new processes that import it), and the machine needs free memory") from exc
    try:
        connection = Client(cluster)
        try:
            yield connection
        finally:
            connection.close()
    finally:
        cluster.close()


def check_workers_see(connection: Any, out: Path) -> None:
    """Fail early when a worker does not see the output folder (no shared file system)."""
    blind = [w for w, ok in connection.run(os.path.isdir, str(out)).items() if not ok]
    if blind:
        raise OutputError(f"workers {blind} do not see the output folder {out}; the inputs and "
                          "--out must be on a file system shared by the client and every "
                          "worker, at the same path")
