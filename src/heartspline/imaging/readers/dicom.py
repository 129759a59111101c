"""DICOM series: a folder of images -> one 3-D or 4-D (cine) Volume.

Classic single-frame images and enhanced multi-frame ones (Enhanced MR / CT, as recent
scanners export: one file holding every slice and phase, each frame described by its
functional groups) are read alike: every frame becomes one image of its series.

Slices are ordered by ImagePositionPatient projected on the slice normal (the cross
product of the two ImageOrientationPatient rows), never by SliceLocation, which some
scanners (and the Sunnybrook data) write inconsistently. World coordinates are patient
LPS mm. Several images at one position are cine phases, ordered by TriggerTime (then
InstanceNumber).
"""

from __future__ import annotations

import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from heartspline._typing import FloatArray
from heartspline.errors import DependencyError, ReaderError
from heartspline.imaging.budget import check_budget
from heartspline.imaging.readers._common import (
    MAX_COORDINATE_MM,
    check_even_steps,
    check_spacing,
    field_numbers,
    head_bytes,
    plain_files,
)
from heartspline.imaging.volume import Volume

__all__ = ["SeriesInfo", "list_series", "read_dicom", "sniff"]

_POSITION_TOL_MM = 0.01  # images closer than this along the normal share a position
_ORIENT_TOL = 1e-4
_MAX_SNIFF_FILES = 16
_UNIT_TOL = 1e-2  # ImageOrientationPatient rows: unit length and orthogonal within this


class _MissingTags(ReaderError):
    """An image without the tags a volume needs (the file is skipped with this reason)."""

    def __str__(self) -> str:
        return f"lacks {self.args[0]}"


class _FieldError(ReaderError):
    """A DICOM image whose tag holds a value that cannot be used: the study is refused.

    (A file that is not a DICOM image, or lacks a tag, is skipped with a warning instead.)
    """


@dataclass(frozen=True)
class SeriesInfo:
    """Summary of one DICOM series in a folder, for listing and choosing.

    Attributes
    ----------
    uid : str
        SeriesInstanceUID.
    number : int or None
        SeriesNumber.
    description : str
        SeriesDescription ('' when absent).
    n_files : int
        Images in the series (each frame of a multi-frame file counts as one).
    rows, cols : int
        Image size in pixels.
    n_positions : int
        Distinct slice positions along the normal.
    modality : str
        Modality ('CT', 'MR', ...).
    """

    uid: str
    number: int | None
    description: str
    n_files: int
    rows: int
    cols: int
    n_positions: int
    modality: str

    def __str__(self) -> str:
        return (f"series {self.number} '{self.description}': {self.n_files} images, "
                f"{self.rows}x{self.cols}, {self.n_positions} positions, {self.modality} "
                f"(uid {self.uid})")


@dataclass(frozen=True)
class _Header:
    path: Path
    uid: str
    number: int | None
    description: str
    modality: str
    rows: int
    cols: int
    ipp: FloatArray
    iop: FloatArray
    pixel_spacing: tuple[float, float]
    thickness: float | None
    trigger_time: float | None
    instance: int
    patient: str
    rescale: tuple[float, float] = (1.0, 0.0)   # slope, intercept
    frame: int | None = None                   # index in an enhanced multi-frame file
    temporal: int | None = None                # its TemporalPositionIndex (phase order)
    sop: str = ""                              # SOPInstanceUID: one image, however copied


def sniff(path: str | Path) -> bool:
    """Tell whether ``path`` is a DICOM file (``DICM`` at byte 128) or a folder with one."""
    p = Path(path)
    if p.is_file():
        return head_bytes(p, 132)[128:132] == b"DICM"
    if p.is_dir():
        return any(head_bytes(f, 132)[128:132] == b"DICM"
                   for f in plain_files(p, recursive=True)[:_MAX_SNIFF_FILES])
    return False


def _pydicom() -> Any:
    try:
        import pydicom
    except ImportError as exc:  # pragma: no cover - pydicom is a core dependency
        raise DependencyError("reading DICOM needs pydicom: pip install pydicom") from exc
    return pydicom


@contextmanager
def _quiet_vr() -> Iterator[None]:
    """Silence pydicom's VR-rule warnings: anonymised data often has UIDs that break them."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Invalid value for VR", category=UserWarning)
        yield


def _tag(path: Path, ds: Any, tag: str, count: int | None = None, lo: float = -np.inf,
         hi: float = np.inf, integer: bool = False) -> list[float]:
    """The numbers of one tag, checked (:func:`field_numbers`); a bad value is fatal."""
    try:
        value = ds.get(tag)
    except (ValueError, TypeError, OverflowError) as exc:  # pydicom refuses to convert it
        raise _FieldError(f"{path}: {tag} cannot be read as numbers ({exc})") from None
    try:
        return field_numbers(value, str(path), tag, count, lo, hi, integer)
    except ReaderError as exc:
        raise _FieldError(str(exc)) from None


def _optional(path: Path, ds: Any, tag: str, lo: float = -np.inf) -> float | None:
    """An optional single number: ``None`` when absent or empty, else checked."""
    try:
        value = ds.get(tag)
    except (ValueError, TypeError, OverflowError):
        value = "?"
    if value in (None, ""):
        return None
    return _tag(path, ds, tag, lo=lo)[0]


def _header(path: Path, ds: Any, frame: int | None = None) -> _Header:
    missing = [t for t in ("SeriesInstanceUID", "ImagePositionPatient",
                           "ImageOrientationPatient", "PixelSpacing", "Rows", "Columns")
               if t not in ds]
    if missing:
        raise _MissingTags(", ".join(missing))
    ipp = _tag(path, ds, "ImagePositionPatient", 3, -MAX_COORDINATE_MM, MAX_COORDINATE_MM)
    iop = np.asarray(_tag(path, ds, "ImageOrientationPatient", 6, -1.0 - _UNIT_TOL,
                          1.0 + _UNIT_TOL))
    norms = np.linalg.norm(iop.reshape(2, 3), axis=1)
    if np.any(np.abs(norms - 1) > _UNIT_TOL) or abs(float(iop[:3] @ iop[3:])) > _UNIT_TOL:
        raise _FieldError(f"{path}: ImageOrientationPatient is {iop.tolist()}; expected two "
                          "orthogonal unit vectors (row and column directions)")
    spacing = _tag(path, ds, "PixelSpacing", 2)
    if not all(v > 0 for v in spacing):
        raise _FieldError(f"{path}: PixelSpacing is {spacing}; expected 2 positive sizes in mm")
    try:
        check_spacing(spacing, str(path), "PixelSpacing")
    except ReaderError as exc:
        raise _FieldError(str(exc)) from None
    rows, cols = (int(_tag(path, ds, t, lo=1, integer=True)[0]) for t in ("Rows", "Columns"))
    num = ds.get("SeriesNumber")
    return _Header(
        path=path, uid=str(ds.SeriesInstanceUID),
        number=None if num in (None, "") else int(num),
        description=str(ds.get("SeriesDescription", "")), modality=str(ds.get("Modality", "")),
        rows=rows, cols=cols, ipp=np.asarray(ipp), iop=iop,
        pixel_spacing=(spacing[0], spacing[1]),
        thickness=_optional(path, ds, "SliceThickness", lo=0.0),
        trigger_time=_optional(path, ds, "TriggerTime"),
        instance=int(ds.get("InstanceNumber") or 0),
        patient=str(ds.get("PatientID", "") or ds.get("PatientName", "") or ""),
        rescale=_rescale(path, ds), frame=frame,
        temporal=None if frame is None or ds.get("TemporalPositionIndex") in (None, "")
        else int(ds.TemporalPositionIndex),
        sop=str(ds.get("SOPInstanceUID", "") or ""))


def _rescale(path: Path, ds: Any) -> tuple[float, float]:
    """RescaleSlope and RescaleIntercept (0 or absent slope: the stored values are the values)."""
    slope = _optional(path, ds, "RescaleSlope")
    intercept = _optional(path, ds, "RescaleIntercept")
    return (1.0 if not slope else slope), (intercept or 0.0)


#: SOP classes that hold no image to read, with what to give instead.
_NOT_IMAGES = {
    "SEG": "a DICOM SEG segmentation: give it as a label map instead (3D Slicer saves it "
           "as .seg.nrrd, or exports a NIfTI label map)",
    "RTSTRUCT": "an RT structure set (contours): give them as a label map instead (3D "
                "Slicer's .seg.nrrd, or a NIfTI label map)",
}


def _frames(ds: Any) -> list[Any]:
    """One flat dataset per frame of an enhanced multi-frame image (PS3.3 C.7.6.16).

    Each frame's attributes are the file's top level with the shared, then the frame's
    own, functional groups lifted out of their macros (PlanePosition, PlaneOrientation,
    PixelMeasures, PixelValueTransformation...); the frame's NominalCardiacTriggerDelayTime
    is its TriggerTime and its frame number its InstanceNumber (its FrameContent's
    TemporalPositionIndex orders the phases where no trigger time is given).
    """
    from pydicom.dataset import Dataset

    skip = {"PerFrameFunctionalGroupsSequence", "SharedFunctionalGroupsSequence", "PixelData"}
    top = Dataset()
    for elem in ds:
        if elem.keyword not in skip and elem.VR != "SQ":
            top.add(elem)
    shared = ds.get("SharedFunctionalGroupsSequence") or [Dataset()]
    out = []
    for k, frame in enumerate(ds.PerFrameFunctionalGroupsSequence):
        flat = Dataset()
        flat.update(top)
        for group in (shared[0], frame):
            for macro in group:
                if macro.VR == "SQ" and len(macro.value):
                    for elem in macro.value[0]:
                        if elem.VR != "SQ":
                            flat[elem.tag] = elem
        if "NominalCardiacTriggerDelayTime" in flat:
            flat.TriggerTime = flat.NominalCardiacTriggerDelayTime
        flat.InstanceNumber = k + 1
        out.append(flat)
    return out


def _file_headers(path: Path, ds: Any) -> list[_Header]:
    """The images of one file: itself, or each frame of an enhanced multi-frame image.

    A file with the classic plane attributes at its top level is one image, whatever
    else it holds (Sunnybrook's classic MR images carry a one-item per-frame group).
    """
    kind = str(ds.get("Modality", ""))
    if kind in _NOT_IMAGES:
        raise ReaderError(_NOT_IMAGES[kind])
    classic = all(t in ds for t in ("ImagePositionPatient", "ImageOrientationPatient",
                                    "PixelSpacing"))
    if classic or "PerFrameFunctionalGroupsSequence" not in ds:  # classic files may hold
        return [_header(path, ds)]                                # a stray one-item group
    n_items = len(ds.PerFrameFunctionalGroupsSequence)
    n_frames = int(ds.get("NumberOfFrames") or n_items)
    if n_frames != n_items:
        raise ReaderError(f"an enhanced multi-frame image of {n_frames} frames (NumberOfFrames) "
                          f"describes {n_items} in its PerFrameFunctionalGroupsSequence; "
                          "expected one item per frame: the file is damaged or truncated")
    try:
        return [_header(path, flat, k) for k, flat in enumerate(_frames(ds))]
    except _MissingTags as exc:
        raise ReaderError(f"its frames lack {exc.args[0]} (expected in the shared or per-frame "
                          "functional groups: PlanePositionSequence, PlaneOrientationSequence, "
                          "PixelMeasuresSequence)") from None


def _scan(root: Path) -> dict[str, list[_Header]]:
    """Headers of every readable image under ``root``, grouped by SeriesInstanceUID."""
    pydicom = _pydicom()
    files = [root] if root.is_file() else plain_files(root, recursive=True)
    groups: dict[str, list[_Header]] = {}
    skipped: list[str] = []
    for f in files:
        if f.name.upper() == "DICOMDIR":
            continue
        try:
            with _quiet_vr():
                hs = _file_headers(f, pydicom.dcmread(str(f), stop_before_pixels=True))
        except _FieldError:
            raise  # an image of the series with a value that cannot be used
        except (pydicom.errors.InvalidDicomError, ReaderError, ValueError, KeyError,
                OSError, EOFError, TypeError) as exc:
            skipped.append(f"{f.name} ({exc})")
            continue
        for h in hs:
            groups.setdefault(h.uid, []).append(h)
    if not groups:
        raise ReaderError(
            f"{root}: no readable DICOM image found among {len(files)} file(s) "
            f"(expected files with ImagePositionPatient, ImageOrientationPatient and "
            f"PixelSpacing); first problems: {'; '.join(skipped[:3]) or 'folder is empty'}")
    if skipped:
        warnings.warn(f"{root}: skipped {len(skipped)} file(s) that are not readable DICOM "
                      f"images: {'; '.join(skipped[:5])}", stacklevel=3)
    _check_one_patient(groups, root)
    return _without_copies(groups, root)


def _without_copies(groups: dict[str, list[_Header]], root: Path
                    ) -> dict[str, list[_Header]]:
    """Each image once: a file copied within the folder would read as extra cine phases.

    A copy has the SOPInstanceUID, frame, position and trigger time of another image (a
    faulty anonymiser that gives every file one UID leaves the positions and times apart).
    """
    copies: list[Path] = []
    out: dict[str, list[_Header]] = {}
    for uid, hs in groups.items():
        seen: set[tuple[Any, ...]] = set()
        kept = []
        for h in sorted(hs, key=lambda h: (len(h.path.parts), str(h.path))):  # shallow first
            key = (h.sop, h.frame, *np.round(h.ipp, 4).tolist(), h.trigger_time)
            if h.sop and key in seen:
                copies.append(h.path)
                continue
            seen.add(key)
            kept.append(h)
        out[uid] = kept
    if copies:
        names = sorted({str(p.relative_to(root)) if root.is_dir() else p.name for p in copies})
        warnings.warn(f"{root}: {len(copies)} image(s) are copies of others (the same "
                      f"SOPInstanceUID) and are read once: {', '.join(names[:5])}"
                      f"{'...' if len(names) > 5 else ''}", stacklevel=3)
    return out


def _check_one_patient(groups: dict[str, list[_Header]], root: Path) -> None:
    """Refuse a folder whose images belong to several patients (never merge studies)."""
    folders: dict[str, set[str]] = {}
    for hs in groups.values():
        for h in hs:
            if h.patient:
                folders.setdefault(h.patient, set()).add(
                    h.path.parent.relative_to(root).as_posix() if root.is_dir() else ".")
    if len(folders) > 1:
        listing = "; ".join(f"{pid} in {', '.join(sorted(f))[:120]}"
                            for pid, f in sorted(folders.items())[:10])
        raise ReaderError(f"{root}: holds the images of {len(folders)} patients ({listing}); "
                          "expected one study: give each patient's folder on its own (or "
                          "list them in a batch manifest)")


def _series_info(hs: list[_Header]) -> SeriesInfo:
    h = hs[0]
    return SeriesInfo(uid=h.uid, number=h.number, description=h.description, n_files=len(hs),
                      rows=h.rows, cols=h.cols, n_positions=len(_images_per_position(hs)),
                      modality=h.modality)


def _images_per_position(hs: list[_Header]) -> list[int]:
    """How many images lie at each position along the first image's normal, in order."""
    pos = np.sort(_positions_of(hs, hs[0]))
    breaks = np.flatnonzero(np.diff(pos) > _POSITION_TOL_MM) + 1
    return np.diff(np.r_[0, breaks, len(pos)]).tolist()


def list_series(path: str | Path) -> list[SeriesInfo]:
    """Summaries of every DICOM series under ``path`` (recursive), by SeriesNumber.

    Parameters
    ----------
    path : str or Path
        A DICOM file or a folder searched recursively.

    Returns
    -------
    list of SeriesInfo
    """
    groups = _scan(Path(path))
    infos = [_series_info(hs) for hs in groups.values()]
    return sorted(infos, key=lambda i: (i.number is None, i.number or 0, i.uid))


def _choose(groups: dict[str, list[_Header]], series: str | int | None,
            stack_series: bool | None, root: Path) -> tuple[list[_Header], list[str]]:
    infos = {uid: _series_info(hs) for uid, hs in groups.items()}
    listing = "; ".join(str(i) for i in sorted(infos.values(), key=lambda i: i.number or 0))
    if series is not None:
        key = str(series).strip()
        hits = [uid for uid, i in infos.items()
                if key == uid or key == str(i.number) or key.lower() == i.description.lower()]
        if len(hits) != 1:
            found = "no series" if not hits else f"{len(hits)} series"
            raise ReaderError(f"{root}: series={series!r} matches {found}; pass a "
                              f"SeriesInstanceUID, SeriesNumber or a unique description. "
                              f"Series present: {listing}")
        return groups[hits[0]], hits
    if len(groups) == 1:
        return next(iter(groups.values())), list(groups)
    stacks = [s for s in _single_position_stacks(groups, infos) if len(s.uids) >= 2]
    if stack_series and not stacks:
        raise ReaderError(
            f"{root}: stack_series=True needs at least two series of one slice position each "
            f"with the same orientation, image size and number of images; found: {listing}")
    candidates = [] if stack_series is False else stacks
    if not stack_series:
        candidates = candidates + [
            _Stack([uid], [], i.n_positions, i.n_files // i.n_positions,
                   i.n_positions > 1 and i.n_files > i.n_positions and _one_cine(groups[uid]))
            for uid, i in sorted(infos.items(), key=lambda kv: kv[1].number or 0)]
    best = max(candidates, key=lambda s: (s.cine, s.n_positions, s.n_phases))
    read = set(best.uids) | set(best.repeated)
    if read != set(groups):
        left = sorted(set(groups) - read, key=lambda u: infos[u].number or 0)
        slices = _missing_slices(best, left, stacks, groups, infos)
        missing = (f" Series {', '.join(str(infos[u].number) for u in slices)} lie in the "
                   "stack's planes, within its extent and not at one of its slices, but hold "
                   f"another number of images than its {best.n_phases}: the volumes leave "
                   "them out; give a stack whose slices have one number of phases."
                   if slices else "")
        warnings.warn(f"{root}: {len(groups)} series found; reading the "
                      f"{'cine' if best.cine else 'largest'} stack, "
                      f"{_describe(best, infos)}; left out: "
                      f"{'; '.join(_brief(infos[u]) for u in left)}.{missing} Pass series= to "
                      "read one series alone", stacklevel=3)
    if best.repeated:
        warnings.warn(f"{root}: series {', '.join(str(infos[u].number) for u in best.repeated)} "
                      "lie at the slice position of a later series of the stack (within a "
                      "quarter of the slice thickness) and are left out (a repeated "
                      "acquisition); pass series= to read one alone",
                      stacklevel=3)
    ordered = sorted(best.uids, key=lambda u: _along(groups[u][0], groups[best.uids[0]][0]))
    return [h for u in ordered for h in groups[u]], ordered


@dataclass(frozen=True)
class _Stack:
    """Series read together.

    ``uids`` one per slice position (or one multi-position series); ``repeated`` those
    left out for a later series at their position; ``cine`` several slices of several
    phases each (a short-axis cine), chosen before any single-phase stack.
    """

    uids: list[str]
    repeated: list[str]
    n_positions: int
    n_phases: int
    cine: bool


def _one_cine(hs: list[_Header]) -> bool:
    """A multi-position series of parallel images, as many at every position.

    Not a three-plane localiser, whose images at one "position" lie in other planes.
    """
    if not all(np.allclose(h.iop, hs[0].iop, atol=_ORIENT_TOL) for h in hs):
        return False
    return len(set(_images_per_position(hs))) == 1


def _positions_of(hs: list[_Header], ref: _Header) -> FloatArray:
    """Every image's position along the slice normal of ``ref`` (mm)."""
    return np.asarray([_along(h, ref) for h in hs])


def _missing_slices(best: _Stack, left: list[str], stacks: list[_Stack],
                    groups: dict[str, list[_Header]], infos: dict[str, SeriesInfo]
                    ) -> list[str]:
    """Single-position cine series left out that would be slices of the stack read.

    Parallel to it, of several images, part of no stack of their own, within its extent
    (one step beyond either end included) and at none of its positions: a slice acquired
    with another number of phases.
    """
    ref = groups[best.uids[0]][0]
    have = np.unique(np.concatenate([_positions_of(groups[u], ref) for u in best.uids]))
    if len(have) < 2:
        return []
    step = float(np.median(np.diff(have)))
    stacked = {u for s in stacks for u in s.uids}
    out = []
    for u in left:
        h = groups[u][0]
        if (infos[u].n_positions != 1 or infos[u].n_files < 2 or u in stacked
                or not np.allclose(h.iop, ref.iop, atol=_ORIENT_TOL)):
            continue
        pos = _along(h, ref)
        if (have[0] - 1.5 * step <= pos <= have[-1] + 1.5 * step
                and np.min(np.abs(have - pos)) > 0.25 * step):
            out.append(u)
    return out


def _along(h: _Header, ref: _Header) -> float:
    """Position of ``h`` along the slice normal of ``ref`` (mm)."""
    return float(h.ipp @ np.cross(ref.iop[:3], ref.iop[3:]))


def _single_position_stacks(groups: dict[str, list[_Header]],
                            infos: dict[str, SeriesInfo]) -> list[_Stack]:
    """Single-position series that stack: parallel, with one image size and image count.

    Series are taken in SeriesNumber order; where two lie at one position (within a
    quarter of the slice thickness, 1 mm without one: a repeat may be replanned a little)
    the later one is kept, as a repeat replaces a failed acquisition.
    """
    sets: list[list[str]] = []
    for uid in sorted(groups, key=lambda u: (infos[u].number is None, infos[u].number or 0, u)):
        i, h = infos[uid], groups[uid][0]
        if i.n_positions != 1:
            continue
        for s in sets:
            r, ref = infos[s[0]], groups[s[0]][0]
            if ((r.n_files, r.rows, r.cols) == (i.n_files, i.rows, i.cols)
                    and np.allclose(h.iop, ref.iop, atol=_ORIENT_TOL)):
                s.append(uid)
                break
        else:
            sets.append([uid])
    stacks = []
    for s in sets:
        ref = groups[s[0]][0]
        tol = max(_POSITION_TOL_MM, 0.25 * ref.thickness if ref.thickness else 1.0)
        kept: dict[float, str] = {}
        repeated: list[str] = []
        for uid in s:
            pos = _along(groups[uid][0], ref)
            same = [p for p in kept if abs(p - pos) <= tol]
            for p in same:
                repeated.append(kept.pop(p))
            kept[pos] = uid
        n = infos[s[0]].n_files
        stacks.append(_Stack(list(kept.values()), repeated, len(kept), n,
                             len(kept) > 1 and n > 1))
    return stacks


def _brief(info: SeriesInfo) -> str:
    return (f"series {info.number} '{info.description}' ({info.n_files} images at "
            f"{info.n_positions} position(s))")


def _describe(stack: _Stack, infos: dict[str, SeriesInfo]) -> str:
    """The stack read, for the warning that names what was left out."""
    if len(stack.uids) == 1:
        return str(infos[stack.uids[0]])
    first = infos[stack.uids[0]]
    numbers = sorted(n for u in stack.uids if (n := infos[u].number) is not None)
    return (f"{len(stack.uids)} single-position series {', '.join(map(str, numbers))} "
            f"'{first.description}' ({stack.n_positions} positions x {stack.n_phases} "
            f"images, {first.rows}x{first.cols})")


#: Slices assembled from separate series (one per position) may sit off an even grid by
#: this share of the step, or a quarter of the slice thickness where that is more (as far
#: as a repeat may be replanned); they are placed on the grid, with a warning beyond
#: :data:`_OFF_GRID_WARN_MM`.
_STACKED_STEP_RTOL = 0.1
_OFF_GRID_WARN_MM = 0.05


def _grid(hs: list[_Header], root: Path, stacked: bool = False
          ) -> tuple[list[list[_Header]], FloatArray]:
    """Arrange headers as [phase][slice]; return them and the affine.

    ``stacked``: the slices come from separate single-position series, and may lie off
    an even grid by :data:`_STACKED_STEP_RTOL` of the step or a quarter of the slice
    thickness (with a warning).
    """
    ref = hs[0]
    for h in hs:
        if (h.rows, h.cols) != (ref.rows, ref.cols):
            raise ReaderError(f"{root}: image {h.path.name} is {h.rows}x{h.cols} but "
                              f"{ref.path.name} is {ref.rows}x{ref.cols}; one series must have "
                              "one image size; pass series= to pick a consistent series")
        if not np.allclose(h.iop, ref.iop, atol=_ORIENT_TOL):
            raise ReaderError(f"{root}: image {h.path.name} has orientation {h.iop.tolist()} "
                              f"but {ref.path.name} has {ref.iop.tolist()}; a volume needs "
                              "parallel slices")
        if not np.allclose(h.pixel_spacing, ref.pixel_spacing, rtol=1e-4):
            raise ReaderError(f"{root}: image {h.path.name} has PixelSpacing "
                              f"{h.pixel_spacing} but {ref.path.name} has {ref.pixel_spacing}")
    row_dir, col_dir = ref.iop[:3], ref.iop[3:]
    normal = np.cross(row_dir, col_dir)
    s = np.asarray([h.ipp @ normal for h in hs])
    order = np.argsort(s, kind="stable")
    breaks = np.flatnonzero(np.diff(s[order]) > _POSITION_TOL_MM) + 1
    positions = [[hs[i] for i in grp] for grp in np.split(order, breaks)]
    inst = [np.mean([h.instance for h in p]) for p in positions]
    if len(positions) > 1 and np.all(np.diff(inst) < 0):
        positions.reverse()  # keep the scanner's order: instance numbers grow with slice index
    counts = [len(p) for p in positions]
    n_t = max(set(counts), key=counts.count)
    if any(c != n_t for c in counts):
        k = next(i for i, c in enumerate(counts) if c != n_t)
        raise ReaderError(
            f"{root}: slice position {k} ({float(positions[k][0].ipp @ normal):.2f} mm along the "
            f"normal) has {counts[k]} image(s) but the others have {n_t}; every position "
            "needs one image per cine phase (a file is missing or duplicated)")
    for p in positions:
        if all(h.trigger_time is not None for h in p) and \
                len({h.trigger_time for h in p}) == len(p):
            p.sort(key=lambda h: (h.trigger_time, h.instance))
        else:  # an enhanced file's frames by their temporal index, if it gives one
            p.sort(key=lambda h: (h.temporal or 0, h.instance))
    centres = np.asarray([np.mean([h.ipp for h in p], axis=0) for p in positions])
    m = len(positions)
    dy, dx = ref.pixel_spacing  # DICOM: (row spacing, column spacing)
    if m > 1:
        rtol = 1e-3
        if stacked:  # as far off as a repeat may be replanned (a quarter of the thickness)
            median = float(np.median(np.abs(np.diff(centres @ normal))))
            rtol = max(_STACKED_STEP_RTOL, 0.25 * (ref.thickness or 0.0) / max(median, 1e-9))
        check_even_steps(centres @ normal, f"{root}: ImagePositionPatient along the slice "
                         "normal", rtol=rtol, atol_mm=_POSITION_TOL_MM)
        step = (centres[-1] - centres[0]) / (m - 1)
        off = np.linalg.norm(centres - (centres[0] + np.outer(np.arange(m), step)), axis=1)
        if stacked and off.max() > _OFF_GRID_WARN_MM:
            warnings.warn(f"{root}: the slices of the stacked series lie off an even grid by "
                          f"up to {off.max():.2f} mm (slice {int(off.argmax())}); they are "
                          "placed on the grid of the first and last slice", stacklevel=3)
        if off.max() > max(0.5, rtol * float(np.linalg.norm(step))):
            raise ReaderError(f"{root}: slice positions do not lie on a line (slice "
                              f"{int(off.argmax())} is {off.max():.2f} mm off); cannot build "
                              "one affine for this stack")
        check_spacing([float(np.linalg.norm(step))], str(root),
                      "the slice step (ImagePositionPatient along the normal)")
    else:
        step = normal * (ref.thickness or 1.0)
    affine = np.eye(4)
    affine[:3, 0] = row_dir * dx
    affine[:3, 1] = col_dir * dy
    affine[:3, 2] = step
    affine[:3, 3] = centres[0]
    return [[p[t] for p in positions] for t in range(n_t)], affine


def _pixels(h: _Header, cache: dict[Path, np.ndarray]) -> np.ndarray:
    """The image of ``h`` in its unit; a multi-frame file is decoded once, into ``cache``."""
    raw = cache.get(h.path)
    if raw is None:
        with _quiet_vr():
            ds = _pydicom().dcmread(str(h.path))
        try:
            raw = ds.pixel_array
        except (NotImplementedError, RuntimeError) as exc:
            raise DependencyError(
                f"{h.path.name}: cannot decode its pixel data (transfer syntax "
                f"{ds.file_meta.get('TransferSyntaxUID', '?')}): {exc}; install the decoder "
                "pydicom names (pylibjpeg, gdcm)") from exc
        if h.frame is not None:
            cache[h.path] = raw                 # its other frames follow
    if h.frame is not None and raw.ndim == 3:
        if h.frame >= len(raw):
            raise ReaderError(f"pixel data holds {len(raw)} frames, expected frame {h.frame + 1}")
        raw = raw[h.frame]
    if raw.shape != (h.rows, h.cols):
        raise ReaderError(f"pixel data has shape {raw.shape}, expected ({h.rows}, {h.cols})")
    slope, intercept = h.rescale
    return (raw.astype(np.float32) * np.float32(slope) + np.float32(intercept))


def read_dicom(path: str | Path, *, series: str | int | None = None,
               stack_series: bool | None = None) -> Volume:
    """Read a DICOM series (or a set of single-slice series) as one Volume.

    Parameters
    ----------
    path : str or Path
        A folder searched recursively, or one DICOM file.
    series : str or int, optional
        Which series to read when there are several: its SeriesInstanceUID, SeriesNumber
        or SeriesDescription. By default the largest stack, with a warning that lists the
        series left out: of the series, or sets of single-position series
        (``stack_series``), a cine of several slices first, then the most slice
        positions, then the most images per position. In a whole cardiac MR study
        (localisers, long-axis cines, single-phase stacks such as LGE or an axial HASTE,
        the short-axis cine) that is the short-axis cine.
    stack_series : bool, optional
        Assemble single-position series (one short-axis slice each, e.g. biv-me and
        Kaggle exports) into one stack: parallel series with the same image size and
        number of images, one per position (of two at one position the later SeriesNumber,
        a repeated acquisition, with a warning). ``None`` (default) does so when they form
        the largest stack; ``True`` always (the largest such set); ``False`` never.

    Returns
    -------
    Volume
        ``data`` float32 (z, y, x), or (t, z, y, x) for cine, after RescaleSlope/Intercept
        (HU for CT). ``affine`` maps (column, row, slice) to patient LPS mm and may be
        oblique. ``trigger_times_ms`` (t,) for cine: the mean TriggerTime of each phase over
        the slices. ``meta`` holds the source, series UIDs and descriptions, modality, the
        world frame ("LPS") and ``files``: the file of each (phase, slice), relative to
        ``path``.

    Raises
    ------
    ReaderError
        No readable image; mixed sizes or orientations; a missing or irregular slice.
    InputError
        The series would exceed the memory budget (:mod:`heartspline.imaging.budget`);
        refused from the headers before any pixel data is read.
    """
    root = Path(path)
    if not root.exists():
        raise ReaderError(f"{root}: no such file or folder; expected a DICOM folder or file")
    groups = _scan(root)
    hs, uids = _choose(groups, series, stack_series, root)
    while True:
        grid, affine = _grid(hs, root, stacked=len(uids) > 1)
        # the slices and their stacked copy, from the headers, before any pixel is read
        check_budget((len(grid), len(grid[0]), hs[0].rows, hs[0].cols), np.float32,
                     f"{root}: DICOM series ({len(grid)} phase(s) x {len(grid[0])} "
                     "slice(s) x Rows x Columns)", copies=2)
        bad: list[tuple[_Header, str]] = []
        slices: list[list[np.ndarray]] = []
        frames: dict[Path, np.ndarray] = {}
        for row in grid:
            out = []
            for h in row:
                try:
                    out.append(_pixels(h, frames))
                except _FieldError:
                    raise
                except (ReaderError, ValueError, AttributeError, EOFError, OSError) as exc:
                    bad.append((h, str(exc)))
            slices.append(out)
        if not bad:
            break
        warnings.warn(f"{root}: skipped {len(bad)} file(s) whose pixel data cannot be read: "
                      + "; ".join(f"{h.path.name} ({why})" for h, why in bad[:5]),
                      stacklevel=2)
        hs = [h for h in hs if all(h is not b for b, _ in bad)]
        if not hs:
            raise ReaderError(f"{root}: no DICOM image with readable pixel data")
    data = np.stack([np.stack(row) for row in slices])  # (t, z, y, x)
    times = None
    if data.shape[0] > 1:
        tt = [[h.trigger_time for h in row] for row in grid]
        if all(v is not None for r in tt for v in r):
            times = np.mean(np.asarray(tt, dtype=float), axis=1)
    else:
        data = data[0]
    base = root if root.is_dir() else root.parent
    first = grid[0][0]
    meta: dict[str, Any] = {
        "source": str(root), "reader": "dicom", "world_frame": "LPS",
        "series_uids": list(uids), "series_description": first.description,
        "series_numbers": sorted({h.number for h in hs if h.number is not None}),
        "modality": first.modality,
        "files": [[str(h.path.relative_to(base)) for h in row] for row in grid],
    }
    return Volume(data=data, affine=affine, trigger_times_ms=times, meta=meta)
