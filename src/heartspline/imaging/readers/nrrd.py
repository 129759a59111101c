"""NRRD images and label maps (.nrrd, .nhdr) -> Volume: 3D Slicer's own formats.

3D Slicer saves volumes as ``.nrrd`` and segmentations as ``.seg.nrrd``: an integer
volume with one ``Segment<i>_*`` key group per segment (``_Name``, ``_LabelValue``,
``_Layer``), 3-D, or 4-D with a leading ``list`` axis of layers where segments overlap.
Layers are merged into one label map; the segment names are kept in ``meta``. The
geometry is the header's ``space directions`` (one world vector per spatial axis) and
``space origin``, in its ``space`` (LPS or RAS).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from heartspline._typing import FloatArray
from heartspline.errors import DependencyError, ReaderError
from heartspline.imaging.budget import check_budget
from heartspline.imaging.readers._common import check_spacing, head_bytes
from heartspline.imaging.volume import Volume

__all__ = ["is_integer_nrrd", "n_phases", "read_nrrd", "sniff"]

_SPACES = {"left-posterior-superior": "LPS", "lps": "LPS",
           "right-anterior-superior": "RAS", "ras": "RAS"}
_SEGMENT_KEY = re.compile(r"Segment(\d+)_(Name|LabelValue|Layer)$")
#: Kinds of a fourth axis that are phases (a cine) or a segmentation's layers.
_PHASE_KINDS = {"list", "time", "none", "???", "domain", "space"}


def sniff(path: str | Path) -> bool:
    """Tell whether ``path`` is an NRRD file: the magic ``NRRD000`` and a version digit."""
    p = Path(path)
    return p.is_file() and re.fullmatch(rb"NRRD000\d", head_bytes(p, 8)) is not None


def _pynrrd() -> Any:
    try:
        import nrrd as pynrrd
    except ImportError as exc:  # pragma: no cover - pynrrd is a core dependency
        raise DependencyError("reading NRRD needs pynrrd: pip install pynrrd") from exc
    return pynrrd


def _header(p: Path) -> dict[str, Any]:
    pynrrd = _pynrrd()
    if not p.is_file():
        raise ReaderError(f"{p}: no such file; expected a .nrrd or .nhdr file")
    try:
        header = dict(pynrrd.read_header(str(p)))
    except (pynrrd.NRRDError, ValueError, OSError, UnicodeDecodeError) as exc:
        raise ReaderError(f"{p}: cannot be read as NRRD ({exc}); expected a header of "
                          "'field: value' lines after the NRRD000n magic") from exc
    missing = [k for k in ("type", "dimension", "sizes") if k not in header]
    if missing:
        raise ReaderError(f"{p}: the NRRD header lacks {', '.join(missing)}; expected the "
                          "required fields type, dimension and sizes (the file is damaged)")
    return header


#: NRRD ``type`` names (teem's table) and their numpy dtypes.
_TYPES = {
    **dict.fromkeys(("signed char", "int8", "int8_t"), "i1"),
    **dict.fromkeys(("uchar", "unsigned char", "uint8", "uint8_t"), "u1"),
    **dict.fromkeys(("short", "short int", "signed short", "signed short int", "int16",
                     "int16_t"), "i2"),
    **dict.fromkeys(("ushort", "unsigned short", "unsigned short int", "uint16",
                     "uint16_t"), "u2"),
    **dict.fromkeys(("int", "signed int", "int32", "int32_t"), "i4"),
    **dict.fromkeys(("uint", "unsigned int", "uint32", "uint32_t"), "u4"),
    **dict.fromkeys(("longlong", "long long", "long long int", "signed long long",
                     "signed long long int", "int64", "int64_t"), "i8"),
    **dict.fromkeys(("ulonglong", "unsigned long long", "unsigned long long int", "uint64",
                     "uint64_t"), "u8"),
    "float": "f4", "double": "f8",
}


def _dtype(p: Path, header: dict[str, Any]) -> np.dtype:
    kind = _TYPES.get(str(header.get("type", "")).strip().lower())
    if kind is None:
        raise ReaderError(f"{p}: NRRD type {header.get('type')!r} is not a numeric voxel "
                          "type; expected an integer (int8 ... uint64) or float/double type")
    return np.dtype(kind)


def is_integer_nrrd(path: str | Path) -> bool:
    """Tell whether ``path`` is an NRRD file of integer voxels (a label map candidate)."""
    p = Path(path)
    if not sniff(p):
        return False
    try:
        return bool(np.issubdtype(_dtype(p, _header(p)), np.integer))
    except ReaderError:
        return False


def _axes(p: Path, header: dict[str, Any]) -> tuple[list[int], FloatArray]:
    """The non-spatial NRRD axis (file order; none or one) and each spatial axis's world step.

    The spatial axes' vectors are rows, in file order: (3, 3) mm.
    """
    n = int(header["dimension"])
    dirs = header.get("space directions")
    if dirs is None:
        spacings = header.get("spacings")
        if spacings is None:
            raise ReaderError(f"{p}: the NRRD header gives neither 'space directions' nor "
                              "'spacings'; expected the voxel size in mm (save the volume "
                              "from 3D Slicer or ITK, which write its geometry)")
        spacings = np.asarray(spacings, dtype=float)
        spatial = [i for i in range(n) if np.isfinite(spacings[i])]
        vectors = np.diag(spacings[spatial]) if len(spatial) == 3 else np.zeros((0, 3))
    else:
        rows = [None if r is None else np.asarray(r, dtype=float) for r in dirs]
        spatial = [i for i, r in enumerate(rows) if r is not None and np.all(np.isfinite(r))]
        vectors = np.asarray([rows[i] for i in spatial]) if spatial else np.zeros((0, 3))
    others = [i for i in range(n) if i not in spatial]
    if len(spatial) != 3 or vectors.shape != (3, 3) or len(others) > 1:
        raise ReaderError(f"{p}: NRRD image of sizes {np.asarray(header['sizes']).tolist()} "
                          f"with {len(spatial)} spatial axes; expected 3 spatial axes (and at "
                          "most one more: phases or segmentation layers)")
    kinds = list(header.get("kinds") or [])
    kind = str(kinds[others[0]]).lower() if others and len(kinds) == n else "list"
    if kind not in _PHASE_KINDS:
        raise ReaderError(f"{p}: the NRRD's fourth axis is of kind '{kind}' (values per voxel, "
                          f"such as colour or vector components); expected phases or layers "
                          f"(kind {', '.join(sorted(_PHASE_KINDS))}): save one component as "
                          "a 3-D volume")
    return others, vectors


def n_phases(path: str | Path) -> int:
    """The phases of an NRRD file (its fourth axis, or 1), from its header alone.

    Raises
    ------
    ReaderError
        Not NRRD, or a header that :func:`read_nrrd` refuses.
    """
    p = Path(path)
    header = _header(p)
    others, _ = _axes(p, header)
    return int(np.asarray(header["sizes"])[others[0]]) if others else 1


def _segments(header: dict[str, Any]) -> dict[int, dict[str, str]]:
    """The ``Segment<i>_*`` fields of a 3D Slicer segmentation, by segment index."""
    out: dict[int, dict[str, str]] = {}
    for key, value in header.items():
        m = _SEGMENT_KEY.match(str(key))
        if m:
            out.setdefault(int(m.group(1)), {})[m.group(2)] = str(value).strip()
    return out


def _merge_layers(p: Path, layers: np.ndarray, segments: dict[int, dict[str, str]]
                  ) -> tuple[np.ndarray, dict[int, str]]:
    """One label map from a segmentation's layers (L, z, y, x).

    Values are kept unless two layers reuse one (then segments are numbered 1, 2... in
    their order). Where segments overlap (Slicer keeps overlapping segments in separate
    layers: a filled epicardium around the cavity), the smaller one is painted last, so
    a structure drawn inside another survives.
    """
    items = []
    for i, seg in sorted(segments.items()):
        try:
            items.append((int(seg.get("Layer", "0")), int(seg["LabelValue"]), seg.get("Name", "")))
        except (KeyError, ValueError) as exc:
            raise ReaderError(f"{p}: segment {i} has no integer LabelValue or Layer ({exc}); "
                              "expected 3D Slicer's Segment<i>_LabelValue and _Layer fields; "
                              "resave the segmentation from 3D Slicer") from exc
    for layer, _, name in items:
        if not 0 <= layer < len(layers):
            raise ReaderError(f"{p}: segment '{name}' lies in layer {layer}, but the file "
                              f"holds {len(layers)} layer(s); expected a layer index below "
                              "that; resave the segmentation from 3D Slicer")
    values = [v for _, v, _ in items]
    renumber = len(set(values)) != len(values)
    masks = [layers[layer] == value for layer, value, _ in items]
    out = np.zeros(layers.shape[1:], dtype=np.int16 if renumber or max(values) > 255
                   else np.uint8)
    names: dict[int, str] = {}
    covered = np.zeros(out.shape, dtype=bool)
    overlap = 0
    for k in sorted(range(len(items)), key=lambda k: -int(np.count_nonzero(masks[k]))):
        value = k + 1 if renumber else items[k][1]
        overlap += int(np.count_nonzero(masks[k] & covered))
        covered |= masks[k]
        out[masks[k]] = value
        names[value] = items[k][2]
    if overlap:
        warnings.warn(f"{p}: segments overlap in {overlap} voxels; each such voxel is given "
                      "to the smaller segment (a structure drawn inside another)", stacklevel=3)
    return out, dict(sorted(names.items()))


def read_nrrd(path: str | Path) -> Volume:
    """Read a 3-D or 4-D NRRD image, or a 3D Slicer segmentation (``.seg.nrrd``).

    Parameters
    ----------
    path : str or Path
        A ``.nrrd`` file (or a ``.nhdr`` header beside its data file).

    Returns
    -------
    Volume
        ``data`` (z, y, x) or (t, z, y, x): the NRRD's (x, y, z[, t]) axes reversed, with a
        fourth, non-spatial axis (phases) first. Integer voxels keep their dtype (label
        maps), others become float32. ``affine`` maps (column, row, slice) to the header's
        space in mm (``meta["world_frame"]`` ``"LPS"`` or ``"RAS"``; ``"image"`` where
        the header names no space). A segmentation's layers are merged into one label
        map (values renumbered 1, 2... only where layers reuse a value; the smaller of
        two overlapping segments painted last) and ``meta["segments"]`` names each value.

    Raises
    ------
    ReaderError
        Not NRRD; no voxel size; not 3 spatial axes (plus at most one); a space other
        than LPS or RAS; truncated data; NaN/inf voxels.
    InputError
        The header's size exceeds the memory budget (:mod:`heartspline.imaging.budget`).
    """
    p = Path(path)
    header = _header(p)
    others, vectors = _axes(p, header)
    space = str(header.get("space", "")).lower()
    if space and space not in _SPACES:
        raise ReaderError(f"{p}: NRRD space {header.get('space')!r}; expected "
                          "left-posterior-superior or right-anterior-superior (a patient "
                          "frame); resave the volume from 3D Slicer")
    check_spacing(np.linalg.norm(vectors, axis=1).tolist(), str(p), "space directions")
    dtype = _dtype(p, header)
    integer = np.issubdtype(dtype, np.integer)
    check_budget(tuple(int(s) for s in header["sizes"])[::-1], dtype if integer
                 else np.float32, f"{p}: NRRD image", copies=2)
    try:
        raw, _ = _pynrrd().read(str(p), index_order="C")  # axes reversed: (.., z, y, x)
    except Exception as exc:  # pynrrd raises bare errors for truncated or bad data
        raise ReaderError(f"{p}: NRRD data cannot be read ({exc}); the file may be "
                          "truncated or its data file missing") from exc
    n = raw.ndim
    data = np.asarray(raw)
    if others:
        data = np.moveaxis(data, n - 1 - others[0], 0)       # (t, z, y, x)
    if not integer:
        data = data.astype(np.float32)
        if not np.all(np.isfinite(data)):
            raise ReaderError(f"{p}: NRRD image holds NaN or infinite voxels; expected "
                              "finite values")
    affine = np.eye(4)
    affine[:3, :3] = vectors.T                               # column i: axis i's world step
    affine[:3, 3] = np.asarray(header.get("space origin", np.zeros(3)), dtype=float)
    meta: dict[str, Any] = {"source": str(p), "reader": "nrrd",
                            "world_frame": _SPACES.get(space, "image")}
    segments = _segments(header)
    if segments and integer:
        layers = data if data.ndim == 4 else data[None]
        data, meta["segments"] = _merge_layers(p, layers, segments)
    return Volume(data=np.ascontiguousarray(data), affine=affine, meta=meta)
