"""Dataset folders whose layout says what to measure (ACDC, UK Biobank, M&Ms).

A folder of several NIfTI or NRRD files is no one input, but the public cardiac datasets
lay out one patient's folder so that its ED and ES label maps (or, without them, its
short-axis cine) can be named. The rules,
tried in order (a folder none applies to stays an error that lists what it holds):

1. **ACDC** (``patientNNN/``): ``Info.cfg`` gives the ``ED`` and ``ES`` frame numbers and
   the maps are ``*_frameEE_gt.nii.gz`` and ``*_frameSS_gt.nii.gz``.
2. **Named ED and ES** (UK Biobank's ``seg_sa_ED.nii.gz`` / ``seg_sa_ES.nii.gz``, and
   most exports): two label maps whose names differ only in the token ``ED`` against
   ``ES`` (tokens are separated by ``_``, ``-``, ``.`` or spaces), never long-axis ones
   (token ``la``: one slice each); of several such pairs the one with the token ``sa``,
   and none when a short-axis map has no partner.
3. **One cine label map** (M&Ms' ``*_sa_gt.nii.gz``, UK Biobank's ``seg_sa.nii.gz``): the
   folder's only 4-D label map; its labelled phases are its cine.
4. **One short-axis cine image**, where the folder holds no short-axis label map (UK
   Biobank's ``sa.nii.gz`` beside its 4-D long-axis ``la_2ch`` / ``la_4ch``, ACDC's test
   cases' ``*_4d.nii.gz``): the folder's only 4-D image named with the token ``sa`` or
   ``4d`` (a perfusion series or a long-axis cine is none); it is segmented from the
   images alone.

Intensity images beside label maps (``*_4d.nii.gz``, ``sa.nii.gz``) are left out: the
experts' (or the dataset's) labels are what such a folder is measured by.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from heartspline.errors import HeartsplineError

__all__ = ["DatasetLayout", "find_layout"]

_LOOKED_AT = 200
_TOKEN = re.compile(r"[_\-.\s]+")
_SPLIT = re.compile(r"([_\-.\s]+)")


@dataclass(frozen=True)
class DatasetLayout:
    """What to measure in a dataset folder (label maps, or one cine image), and why.

    Attributes
    ----------
    maps : list of Path
        ``[ED, ES]`` label maps, ``[cine map]``, or ``[cine image]`` (``image``).
    rule : str
        How they were chosen, for the run's notes.
    labels : str or None
        The dataset's label preset (``"acdc"``), checked against the anatomy; None: the
        labels are identified from the anatomy.
    image : bool
        ``maps`` is one cine image to segment, not label maps.
    """

    maps: list[Path]
    rule: str
    labels: str | None = None
    image: bool = False


def _stem(path: Path) -> str:
    name = path.name
    for suffix in (".nii.gz", ".seg.nrrd", ".nii", ".nrrd", ".nhdr"):
        if name.lower().endswith(suffix):
            return name[: -len(suffix)]
    return name


def _tokens(path: Path) -> set[str]:
    return {t.lower() for t in _TOKEN.split(_stem(path)) if t}


def _partner_key(path: Path, phase: str) -> str | None:
    """The name with its one ``phase`` token (``ed`` or ``es``) blanked, else None."""
    parts = _SPLIT.split(_stem(path))
    hits = [i for i, t in enumerate(parts) if t.lower() == phase]
    if len(hits) != 1:
        return None
    parts[hits[0]] = "\0"
    return "".join(parts).lower()


def _sniffed(folder: Path) -> dict[Path, str]:
    """Every file of the folder that a volume reader takes, with its format."""
    from heartspline.io.read import sniff

    entries = sorted(folder.iterdir())
    if len(entries) > _LOOKED_AT:  # a listing cut short could make a pick look unique
        return {}
    out = {}
    for entry in entries:
        try:
            fmt = sniff(entry) if entry.is_file() else None
        except OSError:
            continue
        if fmt in ("labelmap", "nifti", "nrrd"):
            out[entry] = fmt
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
                         f"ACDC layout: Info.cfg gives ED frame {ed} and ES frame {es}", "acdc")


def _named(maps: list[Path]) -> DatasetLayout | None:
    ed = {k: m for m in maps if (k := _partner_key(m, "ed")) is not None}
    es = {k: m for m in maps if (k := _partner_key(m, "es")) is not None}
    pairs = [(ed[k], es[k]) for k in sorted(ed.keys() & es.keys())
             if "la" not in _tokens(ed[k])]          # a long-axis map holds one slice
    short_axis = [m for m in maps if "sa" in _tokens(m)]
    if short_axis:  # never a long-axis pair while a short-axis map is there
        pairs = [p for p in pairs if "sa" in _tokens(p[0])]
    if len(pairs) != 1:
        return None
    return DatasetLayout(list(pairs[0]), "the label maps named ED and ES")


def _n_phases(path: Path) -> int:
    """Phases of a NIfTI or NRRD volume, from its header alone."""
    from heartspline.imaging.readers import nifti, nrrd

    if nrrd.sniff(path):
        return nrrd.n_phases(path)
    shape = nifti.header_shape(path)
    return shape[3] if len(shape) >= 4 else 1


def _cines(paths: list[Path]) -> list[Path]:
    out = []
    for m in paths:
        try:
            if _n_phases(m) > 1:
                out.append(m)
        except (HeartsplineError, OSError, ValueError):  # unreadable: not this folder's cine
            continue
    return out


def _cine_map(maps: list[Path]) -> DatasetLayout | None:
    cines = _cines(maps)
    if len(cines) != 1:
        return None
    return DatasetLayout(cines, "the folder's only cine (4-D) label map")


def _cine_image(images: list[Path]) -> DatasetLayout | None:
    cines = [c for c in _cines(images) if _tokens(c) & {"sa", "4d"}]  # not a perfusion or LA
    if len(cines) != 1:
        return None
    return DatasetLayout(cines, "the folder's short-axis cine image, no label map beside it",
                         image=True)


def find_layout(folder: str | Path) -> DatasetLayout | None:
    """The ED/ES label maps (or the cine image) of a dataset folder, or None.

    The rules are those of the module docstring.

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
    found = _sniffed(p)
    maps = [f for f, fmt in found.items() if fmt == "labelmap"]
    by_maps = (_named(maps) or _cine_map(maps)) if maps else None
    if by_maps is not None or any("sa" in _tokens(m) for m in maps):
        return by_maps
    return _cine_image([f for f, fmt in found.items() if fmt != "labelmap"])
