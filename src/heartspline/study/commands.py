"""The small commands beside a study: write a phantom, write the viewer of a model file.

They sit in the study layer so that the command line talks to one layer only.
"""

from __future__ import annotations

import html
import os
from pathlib import Path

from heartspline.errors import UsageError
from heartspline.study.lock import folder_lock
from heartspline.study.outputs import prepare_out

__all__ = ["run_phantom", "run_view"]


def run_phantom(kind: str, out_dir: str | Path, *, level: int = 1, noise_hu: float = 0.0,
                oblique: bool = False, formats: tuple[str, ...] = ("bitmap", "dicom", "nifti")
                ) -> dict[str, Path]:
    """Write a phantom with exact truth: ``"heart"`` (levels 1-3), ``"lv-ed"`` or ``"lv-es"``.

    Returns
    -------
    dict of str to Path
        What was written (the image in each format and ``truth.json``).
    """
    from heartspline.phantom import artificial_heart, lv_phantom, write_phantom

    if kind == "heart":
        ph = artificial_heart(level, noise_hu=noise_hu, tilt_deg=20.0 if oblique else 0.0)
    elif kind in ("lv-ed", "lv-es"):
        ph = lv_phantom(kind[3:], noise_hu=noise_hu, oblique=oblique)
    else:
        raise UsageError(f"phantom kind {kind!r} is not one of heart, lv-ed, lv-es")
    return write_phantom(ph, out_dir, formats=formats)


def _ours(path: Path, title: str) -> bool:
    """Whether ``path`` is a viewer that ``view`` wrote for the same model file."""
    from heartspline.viz.viewer import DIV_ID

    if path.is_symlink() or not path.is_file():
        return False
    text = path.read_text(encoding="utf-8", errors="replace")
    return f'id="{DIV_ID}"' in text and f"<title>{html.escape(title)}</title>" in text


def run_view(model_path: str | Path, out_dir: str | Path | None = None) -> Path:
    """Write the interactive viewer of a ``model.json`` as ``<stem>_viewer.html``.

    Beside the model file, or in ``out_dir`` (created), with the folder's lock held
    (:func:`~heartspline.study.lock.folder_lock`). The file replaces only a viewer that
    ``view`` wrote for the same model file, never a viewer a fit wrote or a user's file.

    Raises
    ------
    UsageError
        ``<stem>_viewer.html`` exists and is not such a viewer, or is a link (exit code 2).
    OutputError
        The folder is in use by another writer, or cannot be written.
    """
    from heartspline.io.model_json import load_models
    from heartspline.viz.viewer import write_viewer

    src = Path(model_path)
    models = load_models(src)
    folder = prepare_out(out_dir if out_dir is not None else src.parent)
    target, title = folder / f"{src.stem}_viewer.html", f"heartspline: {src.name}"
    with folder_lock(folder, "view"):
        if os.path.lexists(target) and not _ours(target, title):
            raise UsageError(f"{target} exists and was not written by 'heartspline view "
                             f"{src.name}' (it is a link, another viewer or a user's file); "
                             "view never replaces it: move it away or give --out another "
                             "folder")
        return write_viewer(target, models, title=title)
