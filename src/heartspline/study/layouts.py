"""Dataset folders that say which of their label maps are ED and ES (ACDC, UK Biobank, M&Ms).

A folder of several NIfTI or NRRD files is no one input, but the public cardiac datasets
lay out one patient's folder so that its ED and ES label maps can be named. The rules,
tried in order (a folder none applies to stays an error that lists what it holds):

1. **ACDC** (``patientNNN/``): ``Info.cfg`` gives the ``ED`` and ``ES`` frame numbers and
   the maps are ``*_frameEE_gt.nii.gz`` and ``*_frameSS_gt.nii.gz``.
2. **Named ED and ES** (UK Biobank's ``seg_sa_ED.nii.gz`` / ``seg_sa_ES.nii.gz``, and
   most exports): one label map whose name holds the token ``ED`` and one with ``ES``
   (tokens are separated by ``_``, ``-`` or ``.``); where several do (UK Biobank's
   long-axis maps beside the short-axis ones), those with the token ``sa``.
3. **One cine label map** (M&Ms' ``*_sa_gt.nii.gz``, UK Biobank's ``seg_sa.nii.gz``): the
   folder's only 4-D label map; its labelled phases are its cine.

Intensity images beside the maps (``*_4d.nii.gz``, ``sa.nii.gz``) are left out: the
experts' (or the dataset's) labels are what such a folder is measured by.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

__all__ = ["DatasetLayout", "find_layout"]

_LOOKED_AT = 200
_TOKEN = re.compile(r"[_\-.]+")


@dataclass(frozen=True)
class DatasetLayout:
    """The label maps of a dataset folder to measure, and the rule that named them.

    Attributes
    ----------
    maps : list of Path
        ``[ED, ES]``, or ``[cine map]``.
    rule : str
        How they were chosen, for the run's notes.
    """

    maps: list[Path]
    rule: str


def _tokens(path: Path) -> set[str]:
    name = path.name
    for suffix in (".nii.gz", ".seg.nrrd", ".nii", ".nrrd", ".nhdr"):
        if name.lower().endswith(suffix):
            name = name[: -len(suffix)]
            break
    return {t.lower() for t in _TOKEN.split(name) if t}


def _label_maps(folder: Path) -> list[Path]:
    from heartspline.io.read import sniff

    out = []
    for entry in sorted(folder.iterdir())[:_LOOKED_AT]:
        try:
            if entry.is_file() and sniff(entry) == "labelmap":
                out.append(entry)
        except OSError:
            continue
    return out


def _acdc(folder: Path) -> DatasetLayout | None:
    info = folder / "Info.cfg"
    if not info.is_file():
        return None
    try:
        fields = dict(line.split(":", 1) for line in info.read_text().splitlines() if ":" in line)
        ed, es = int(fields["ED"]), int(fields["ES"])
    except (KeyError, ValueError, OSError, UnicodeDecodeError):
        return None
    found = [sorted(folder.glob(f"*_frame{frame:02d}_gt.nii*")) for frame in (ed, es)]
    if not all(len(f) == 1 for f in found):
        return None
    return DatasetLayout([found[0][0], found[1][0]],
                         f"ACDC layout: Info.cfg gives ED frame {ed} and ES frame {es}")


def _named(maps: list[Path]) -> DatasetLayout | None:
    picks = []
    for phase in ("ed", "es"):
        hits = [m for m in maps if phase in _tokens(m)]
        if len(hits) > 1:
            hits = [m for m in hits if "sa" in _tokens(m)]
        if len(hits) != 1:
            return None
        picks.append(hits[0])
    return DatasetLayout(picks, "the label maps named ED and ES")


def _n_phases(path: Path) -> int:
    from heartspline.imaging.readers import nifti, nrrd

    read = nrrd.read_nrrd if nrrd.sniff(path) else nifti.read_nifti
    return read(path).n_phases


def _cine_map(maps: list[Path]) -> DatasetLayout | None:
    cines = []
    for m in maps:
        try:
            if _n_phases(m) > 1:
                cines.append(m)
        except Exception:  # a map that cannot be read is not this folder's cine
            continue
    if len(cines) != 1:
        return None
    return DatasetLayout(cines, "the folder's only cine (4-D) label map")


def find_layout(folder: str | Path) -> DatasetLayout | None:
    """The ED/ES label maps of a dataset folder (module docstring), or None.

    Parameters
    ----------
    folder : str or Path
        A folder of NIfTI or NRRD files.

    Returns
    -------
    DatasetLayout or None
        None for a file, or a folder no rule applies to.
    """
    p = Path(folder)
    if not p.is_dir():
        return None
    acdc = _acdc(p)
    if acdc is not None:
        return acdc
    maps = _label_maps(p)
    return _named(maps) or _cine_map(maps)
