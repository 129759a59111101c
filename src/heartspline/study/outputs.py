"""The output folder of one study: made safe, then filled with its files.

:func:`prepare_out` creates the folder and refuses one that would overwrite an input
(:func:`refuse_overlap`, stricter, for a batch's folder); :func:`write_surfaces` writes the
models, one mesh and one IGES surface per structure, and the label map on the input grid;
:func:`optional_step` turns the failure of a step that adds to a result (AHA segments,
figures, IGES, the label map) into a warning, so that everything else is still written.
Every file is written under a temporary name and renamed into place
(:mod:`heartspline._atomic`), into the private stage folder of the run
(:mod:`~heartspline.study.folder`), which moves them into place when all are written.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from heartspline.errors import HeartsplineError, OutputError, UsageError
from heartspline.imaging import Volume
from heartspline.models import ModelBase
from heartspline.study.progress import Progress

__all__ = ["OUTPUT_NAMES", "optional_step", "prepare_out", "refuse_overlap",
           "write_labelmap_like", "write_surfaces"]

#: Names a study writes at the top of its folder (per-surface files add ``_<name>``).
OUTPUT_NAMES = ("model.json", "metrics.json", "surface.stl", "surface.vtp", "surface.igs",
                "labelmap.nii.gz", "viewer.html", "report.html", "figures", "run.json")

#: Folders of their own that ``ef`` writes beside them (one study per phase).
PHASE_FOLDERS = ("ed", "es")

def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def refuse_overlap(out: str | Path, item: str | Path, what: str) -> None:
    """Refuse an output folder that is ``item``, lies inside it or holds it.

    Compared as written and with every symlink resolved. For the batch, whose folder
    (``studies/<id>`` replaced whole, the tables rewritten) must hold no input at all.

    Raises
    ------
    UsageError
        Naming both paths (exit code 2).
    """
    for o, i in ((Path(os.path.abspath(out)), Path(os.path.abspath(item))),
                 (Path(os.path.realpath(out)), Path(os.path.realpath(item)))):
        if _inside(o, i) or _inside(i, o):
            where = "is or lies inside" if _inside(o, i) else "holds"
            raise UsageError(f"--out {out} {where} {what} {item} ({o} and {i}); inputs are "
                             "never modified: choose an output folder outside every input "
                             "and the manifest")


def prepare_out(out_dir: str | Path, inputs: Iterable[str | Path] = ()) -> Path:
    """Create the output folder; refuse it where writing could touch an input.

    Parameters
    ----------
    out_dir : str or Path
        The folder (created with its parents).
    inputs : iterable of path
        The study's inputs. The folder may not be an input, lie inside an input folder,
        or hold an input under a name the study writes (``labelmap.nii.gz`` of a previous
        run given as the input, or the ``ed/`` and ``es/`` that ``ef`` writes). Paths are
        compared as written and after resolving symlinks.

    Raises
    ------
    UsageError
        The folder would overwrite or write into an input (exit code 2).
    OutputError
        The folder cannot be created or written.
    """
    out = Path(out_dir)
    for item in inputs:
        # as written and with every symlink resolved: a folder reached through a link
        # into the input is inside it either way
        for o, i in ((Path(os.path.abspath(out)), Path(os.path.abspath(item))),
                     (Path(os.path.realpath(out)), Path(os.path.realpath(item)))):
            top = i.relative_to(o).parts[0] if _inside(i, o) and i != o else None
            if _inside(o, i) or (top is not None and (
                    top in OUTPUT_NAMES or top in PHASE_FOLDERS or top.startswith("surface_"))):
                raise UsageError(f"--out {out} would write over or into the input {item} "
                                 f"({o} and {i}); inputs are never modified: choose an "
                                 "output folder outside the input")
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = tempfile.NamedTemporaryFile(dir=out, prefix=".probe.", delete=True)
        probe.close()
    except OSError as exc:
        raise OutputError(f"cannot write into the output folder {out}: {exc.strerror}; "
                          "choose a writable --out folder") from exc
    return out


@contextlib.contextmanager
def optional_step(what: str, warnings: list[str]) -> Iterator[None]:
    """Run a step whose failure must not take the study down: record it as a warning.

    Parameters
    ----------
    what : str
        The step, for the message (``"the AHA 17-segment analysis"``).
    warnings : list of str
        Appended to when the step fails.
    """
    try:
        yield
    except (HeartsplineError, ValueError, ArithmeticError, OSError, ImportError) as exc:
        if isinstance(exc, OutputError):
            raise
        warnings.append(f"{what} failed and was skipped ({' '.join(str(exc).split())}); "
                        "every other output was written")


def write_surfaces(models: Mapping[str, ModelBase], headline: str, out: Path,
                   mesh_res: tuple[int, int], warnings: list[str],
                   metrics: dict[str, Any], progress: Progress) -> dict[str, Path]:
    """``model.json``, the meshes (STL, VTP) and the exact IGES surface of each structure.

    ``surface.stl`` / ``surface.vtp`` / ``surface.igs`` are the headline surface (the one
    ``metrics.json``'s top-level numbers describe); with several structures each also has
    ``surface_<name>.*``. IGES is an optional step. The IGES deviation from the model is
    stored in ``metrics["surfaces"][name]["iges_max_deviation_mm"]``.
    """
    from heartspline.io.iges import write_iges
    from heartspline.io.mesh import write_mesh
    from heartspline.io.model_json import save_models

    files = {"model": save_models(dict(models), out / "model.json")}
    stems = [(headline, "surface")] + ([(n, f"surface_{n}") for n in models]
                                       if len(models) > 1 else [])
    progress("writing meshes (STL, VTP) and the CAD surfaces (IGES)")
    for name, stem in stems:
        for ext in ("stl", "vtp"):
            files[f"{stem}.{ext}"] = write_mesh(models[name], out / f"{stem}.{ext}",
                                                res=mesh_res)
    for name in models:
        stem = "surface" if name == headline and len(models) == 1 else f"surface_{name}"
        with optional_step(f"the IGES export of the {name} surface", warnings):
            export = write_iges(models[name], out / f"{stem}.igs")
            files[f"{stem}.igs"] = export.path
            metrics["surfaces"][name]["iges_max_deviation_mm"] = export.max_deviation_mm
    return files


def write_labelmap_like(models: Mapping[str, ModelBase], like: Volume, path: Path) -> Path:
    """The fitted surfaces rasterised on the input grid (NIfTI, for 3D Slicer, ITK-SNAP).

    Values follow the input's own numbering when it is a label map (its ``endo`` and
    ``myo`` values); otherwise the ACDC convention, 2 myocardium and 3 LV cavity; a
    single outer surface is 1 (or the input's value for it).
    """
    from heartspline.io.rasterize import write_labelmap

    names = dict(like.labels or {})
    grid = Volume(np.zeros(like.shape[-3:], np.uint8), like.affine, meta=dict(like.meta))
    if "endo" in models or "epi" in models:
        myo, cavity = names.get("myo", 2), names.get("endo", 3)
        order = {myo: models["epi"]} if "epi" in models else {}
        if "endo" in models:
            order[cavity] = models["endo"]
        return write_labelmap(order, grid, path, names={myo: "myo", cavity: "endo"})
    value = names.get("outer", 1)
    return write_labelmap({value: next(iter(models.values()))}, grid, path,
                          names={value: "outer"})
