"""Label maps: integer volumes whose values name structures (LV cavity, myocardium, RV)."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from heartspline.errors import InputError, ReaderError
from heartspline.imaging.labels import (
    MAX_LABEL_VALUES,
    PRESETS,
    check_labels,
    identify_labels,
)
from heartspline.imaging.readers.bitmap import read_bitmap
from heartspline.imaging.readers.bitmap import sniff as sniff_bitmap
from heartspline.imaging.readers.dicom import read_dicom
from heartspline.imaging.readers.dicom import sniff as sniff_dicom
from heartspline.imaging.readers.nifti import (
    is_float_3d_nifti,
    is_integer_nifti,
    middle_plane,
    read_nifti,
)
from heartspline.imaging.readers.nifti import sniff as sniff_nifti
from heartspline.imaging.readers.nrrd import is_integer_nrrd, read_nrrd
from heartspline.imaging.readers.nrrd import sniff as sniff_nrrd
from heartspline.imaging.volume import Volume

__all__ = ["PRESETS", "few_values", "parse_labels", "read_labelmap", "sniff"]

#: The volume formats a label map can come in, in the order of ``readers.READERS``.
_INNER: tuple[tuple[Callable[[str | Path], bool], Callable[..., Volume]], ...] = (
    (sniff_dicom, read_dicom), (sniff_nifti, read_nifti), (sniff_nrrd, read_nrrd),
    (sniff_bitmap, read_bitmap))



def few_values(data: np.ndarray, limit: int = MAX_LABEL_VALUES) -> bool:
    """Tell whether non-negative integer ``data`` holds at most ``limit`` distinct values.

    A strided sample is checked first, so an intensity image is rejected without a
    full pass; 0 counts as one of the values.
    """
    arr = np.asarray(data)
    if arr.size == 0 or not np.issubdtype(arr.dtype, np.integer):
        return False
    flat = arr.reshape(-1)
    for sample in (flat[::97], flat):
        if sample.min() < 0 or len(np.unique(sample)) > limit:
            return False
    return True


#: The largest value of a label map saved as float: the datasets number their structures
#: 0-4 (ACDC, M&Ms, UK Biobank); a noise-free phantom's grey levels (100, 300...) exceed it.
_MAX_FLOAT_LABEL = 2 * MAX_LABEL_VALUES


def _few_whole_values(data: np.ndarray) -> bool:
    """:func:`few_values` for floats that are small whole numbers (a label map saved as float).

    A background of 0 and at least one label up to :data:`_MAX_FLOAT_LABEL` are needed
    too: a constant float image is an (empty) image, a piecewise-constant phantom of
    grey levels an image, not a label map.
    """
    flat = np.asarray(data).reshape(-1)
    return (_small_whole(flat) and flat.min() == 0 and flat.max() > 0
            and few_values(flat.astype(np.int64)))


def _small_whole(values: np.ndarray) -> bool:
    """Every value a whole number in 0 .. :data:`_MAX_FLOAT_LABEL` (none for no values)."""
    return bool(values.size and np.array_equal(values, np.rint(values))
                and values.min() >= 0 and values.max() <= _MAX_FLOAT_LABEL)


def sniff(path: str | Path) -> bool:
    """Tell whether ``path`` is a label map: an integer NIfTI or NRRD of few values.

    Few: at most :data:`~heartspline.imaging.labels.MAX_LABEL_VALUES` distinct values,
    0 included, none negative (an integer CT in HU has hundreds). A 3-D float NIfTI
    whose values are all such small whole numbers is a label map saved as float (some
    ACDC exports); an intensity image fails on its middle plane. A file that cannot be
    read is not a label map here; its reader then says what is wrong with it, and what
    the reader warns of it says when it reads the file.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            if is_integer_nifti(path):
                return few_values(read_nifti(path).data)
            if is_integer_nrrd(path):
                return few_values(read_nrrd(path).data)
            if is_float_3d_nifti(path):  # a middle plane first: an image fails there
                if not _small_whole(middle_plane(path)):
                    return False
                return _few_whole_values(read_nifti(path).data)
            return False
        except Exception:  # a damaged file: its reader reports it
            return False


def parse_labels(labels: str | Mapping[str, int]) -> dict[str, int]:
    """Label mapping from a preset name, a ``"endo=3,myo=2"`` string or a dict.

    Parameters
    ----------
    labels : str or mapping
        ``"acdc"``, ``"ukbb"``, ``"name=value,..."`` or ``{name: value}``.

    Returns
    -------
    dict of str to int
    """
    items: list[tuple[str, object]]
    if isinstance(labels, Mapping):
        items = list(labels.items())
    else:
        text = labels.strip()
        if text.lower() in PRESETS:
            return dict(PRESETS[text.lower()])
        items = []
        for part in filter(None, (s.strip() for s in text.split(","))):
            key, sep, text_value = part.partition("=")
            if not sep or not key.strip():
                raise InputError(f"label mapping {labels!r}: {part!r} is not name=value; "
                                 f"expected e.g. 'endo=3,myo=2' or a preset {sorted(PRESETS)}")
            items.append((key.strip(), text_value.strip()))
    out: dict[str, int] = {}
    for name, value in items:
        try:
            v = int(str(value))
        except (TypeError, ValueError):
            raise InputError(f"label {name!r} has value {value!r}; expected an integer") from None
        if str(value).strip() != str(v):
            raise InputError(f"label {name!r} has value {value!r}; expected an integer")
        out[str(name)] = v
    if not out:
        raise InputError(f"label mapping {labels!r} is empty; expected e.g. 'endo=3,myo=2' "
                         f"or a preset {sorted(PRESETS)}")
    if len(set(out.values())) != len(out):
        raise InputError(f"label mapping {out} gives one value to two structures")
    return out


def read_labelmap(source: str | Path | Volume,
                  labels: str | Mapping[str, int] | None = None, **opts: Any) -> Volume:
    """Read a label map and attach its label mapping, found from the anatomy or checked.

    Parameters
    ----------
    source : str, Path or Volume
        A file or folder any volume reader accepts (NIfTI, NRRD, DICOM, bitmaps), or a Volume.
    labels : str or mapping, optional
        Preset (``"acdc"``: rv=1, myo=2, endo=3; ``"ukbb"``: endo=1, myo=2, rv=3), a string
        ``"endo=3,myo=2"`` or a dict. ``None``: identified from the anatomy
        (:func:`~heartspline.imaging.labels.identify_labels`; one structure ->
        ``{"outer": v}``). A mapping that the anatomy contradicts is refused
        (:func:`~heartspline.imaging.labels.check_labels`).
    **opts
        Passed to the volume reader chosen for ``source``.

    Returns
    -------
    Volume
        Integer ``data`` (int16 or wider) with ``labels`` set;
        ``meta["label_identification"]``: the mapping, where it came from
        (``"anatomy"`` or ``"given"``) and the anatomy's evidence.

    Raises
    ------
    ReaderError
        Non-integer voxel values, or a label value that no voxel has (a preset keeps
        the structures present, as long as one is).
    InputError
        No mapping given and the anatomy cannot tell the labels apart; or a mapping that
        the anatomy contradicts (the message names the preset that matches).
    """
    mapping = None if labels is None else parse_labels(labels)
    if isinstance(source, Volume):
        vol = source
    else:
        reader = next((read for sniffer, read in _INNER if sniffer(source)), None)
        if reader is None:
            raise ReaderError(f"{source}: not a volume format heartspline knows; a label map "
                              "must be a NIfTI, NRRD, DICOM or bitmap volume")
        vol = reader(source, **opts)
    data = np.asarray(vol.data)
    name = vol.meta.get("source", "volume")
    if not np.issubdtype(data.dtype, np.integer):
        if not np.all(np.isfinite(data)) or not np.array_equal(data, np.round(data)):
            frac = int(np.count_nonzero(data != np.round(data)))
            raise ReaderError(f"{name}: a label map needs integer "
                              f"values; {frac} voxel(s) are not integers (this looks like an "
                              "intensity image; read it with the image reader instead)")
        data = data.astype(np.int32)
    as_int = Volume(data=data, affine=vol.affine, trigger_times_ms=vol.trigger_times_ms,
                    meta=vol.meta)
    if mapping is None:
        try:
            found = identify_labels(as_int)
        except InputError as exc:
            raise InputError(f"{name}: {exc}") from None
        mapping = found.mapping
        ident: dict[str, Any] = {"mapping": dict(mapping), "from": "anatomy", **found.report}
    else:
        present = np.unique(data)
        absent = {k: v for k, v in mapping.items() if v not in present}
        preset = isinstance(labels, str) and labels.strip().lower() in PRESETS
        if preset and len(absent) < len(mapping):
            # A preset names every structure of its convention; an LV-only map in the ACDC
            # convention simply has no RV. Keep the structures that are there.
            mapping = {k: v for k, v in mapping.items() if k not in absent}
            absent = {}
        if absent:
            raise ReaderError(f"{name}: label(s) {absent} do not occur "
                              f"in the data, which holds the values {present.tolist()[:20]}; "
                              "check the mapping or the preset")
        given = (f"the preset {labels.strip().lower()!r}" if preset and isinstance(labels, str)
                 else f"the mapping {mapping}")
        try:
            report = check_labels(as_int, mapping, given)
        except InputError as exc:
            raise InputError(f"{name}: {exc}") from None
        ident = {"mapping": dict(mapping), "from": "given", **report}
    meta = {**vol.meta, "label_map": True, "label_identification": ident}
    return Volume(data=data, affine=vol.affine, labels=mapping,
                  trigger_times_ms=vol.trigger_times_ms, meta=meta)
