"""The small commands beside a study: write a phantom, write the viewer of a model file.

They sit in the study layer so that the command line talks to one layer only.
"""

from __future__ import annotations

from pathlib import Path

from heartspline.errors import UsageError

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


def run_view(model_path: str | Path, out_dir: str | Path | None = None) -> Path:
    """Write the interactive viewer of a ``model.json`` as ``<stem>_viewer.html``.

    Beside the model file, or in ``out_dir``; never over a viewer that a fit wrote.
    """
    from heartspline.io.model_json import load_models
    from heartspline.viz.viewer import write_viewer

    src = Path(model_path)
    models = load_models(src)
    folder = Path(out_dir) if out_dir is not None else src.parent
    return write_viewer(folder / f"{src.stem}_viewer.html", models,
                        title=f"heartspline: {src.name}")
