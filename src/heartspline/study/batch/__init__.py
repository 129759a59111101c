"""Many studies on a Dask cluster: the manifest, the reuse of finished work, the runner."""

from heartspline.study.batch.manifest import StudySpec, read_manifest
from heartspline.study.batch.reuse import study_checksum
from heartspline.study.batch.runner import (
    ALLOWED_FAILURES,
    LEAD_COLUMNS,
    flatten_metrics,
    run_batch,
    run_study,
)

__all__ = ["ALLOWED_FAILURES", "LEAD_COLUMNS", "StudySpec", "flatten_metrics", "read_manifest",
           "run_batch", "run_study", "study_checksum"]
