"""Where a batch runs: a Dask client on a scheduler or a local cluster, and the folder lock.

:func:`client` connects to ``--scheduler`` or starts a :class:`distributed.LocalCluster`
(one thread per worker, a study may take its worker down :data:`ALLOWED_FAILURES` times);
:func:`check_workers_see` fails early without a shared file system; :func:`batch_lock`
keeps two batches out of one output folder.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from heartspline.errors import DependencyError, HeartsplineError, InputError, OutputError

__all__ = ["ALLOWED_FAILURES", "batch_lock", "check_workers_see", "client"]

#: Times a study may take its worker down with it before it is recorded as failed
#: (``distributed.scheduler.allowed-failures`` of the local cluster).
ALLOWED_FAILURES = 2


@contextlib.contextmanager
def batch_lock(out: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``out`` so two batches never write the same folder."""
    import fcntl

    with open(out / ".heartspline-batch.lock", "w") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise OutputError(f"another heartspline batch is writing into {out}; wait for it "
                              "to end or choose another --out folder") from None
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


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
