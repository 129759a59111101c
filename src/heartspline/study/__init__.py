"""One study end to end, and many on a cluster: the orchestration layer.

Read top to bottom in the order of a run: :mod:`~heartspline.study.options` (the
parameters), :mod:`~heartspline.study.inputs` (what a path holds), :mod:`~.run` (fit and
measure), :mod:`~heartspline.study.metrics` (the numbers, their convention and warnings),
:mod:`~heartspline.study.outputs` and :mod:`~heartspline.study.present` (the folder, the
figures and the report); :mod:`~heartspline.study.compare` measures one image by every
method; :mod:`~heartspline.study.batch` maps a study over a manifest on Dask.
"""

from heartspline.study.commands import run_phantom, run_view
from heartspline.study.ef import run_ef
from heartspline.study.options import FitOptions
from heartspline.study.run import StudyResult, fit_stacks, run_demo, run_fit

__all__ = ["FitOptions", "StudyResult", "fit_stacks", "run_demo", "run_ef", "run_fit",
           "run_phantom", "run_view"]
