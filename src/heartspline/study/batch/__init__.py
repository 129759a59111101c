"""Many studies on a Dask cluster: the manifest, the reuse of finished work, the runner.

:mod:`~.manifest` (rows validated up front), :mod:`~.reuse` (checksums: reuse only when
nothing changed), :mod:`~.cluster` (where it runs, the folder lock), :mod:`~.runner`
(one study per worker, nothing finished ever lost), :mod:`~.tables` (the results).
"""

from heartspline.study.batch.cluster import ALLOWED_FAILURES
from heartspline.study.batch.manifest import StudySpec, read_manifest
from heartspline.study.batch.reuse import study_checksum
from heartspline.study.batch.runner import run_batch, run_study
from heartspline.study.batch.tables import LEAD_COLUMNS, flatten_metrics

__all__ = ["ALLOWED_FAILURES", "LEAD_COLUMNS", "StudySpec", "flatten_metrics", "read_manifest",
           "run_batch", "run_study", "study_checksum"]
