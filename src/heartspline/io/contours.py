"""Contour readers: Sunnybrook expert contours, biv-me guide points, generic contour CSV.

All return points in world millimetres. Sunnybrook contours are pixel polygons mapped
through the DICOM geometry of the image they belong to; biv-me guide points are already
patient-frame (LPS) mm; a contour CSV is taken as world mm.
"""

from __future__ import annotations

import csv
import re
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from heartspline._typing import FloatArray, IntArray
from heartspline.errors import ReaderError
from heartspline.geometry import AxisFrame, ContourStack
from heartspline.imaging.readers import read_dicom
from heartspline.imaging.readers._common import check_coordinates
from heartspline.imaging.readers.dicom import sniff as sniff_dicom
from heartspline.imaging.volume import Volume

__all__ = [
    "GuidePointCine",
    "GuidePoints",
    "SunnybrookCase",
    "read_contour_csv",
    "read_guidepoint_cine",
    "read_guidepoints",
    "read_sunnybrook",
    "sniff_contour_csv",
    "sniff_guidepoint_cine",
    "sniff_guidepoints",
    "sniff_sunnybrook",
]

_SB_NAME = re.compile(r"^(?P<image>.+)-(?P<kind>[io])contour-manual\.txt$")
_SB_KIND = {"i": "endo", "o": "epi"}
_GP_COLUMNS = ("x", "y", "z", "contour type", "frameid", "weight", "time frame")
_MAX_SLICES = 4096        # one contour per image slice: a stack of 0.05 mm slices is 200 mm
_PLANE_TOL_MM = 2.0       # the points of one slice lie in one plane within this
_MAX_FRAME_ID = 1_000_000  # a biv-me slice id (frameID) is a small whole number


# -- shared ------------------------------------------------------------------------------
def _plane_normal(slices: list[FloatArray]) -> FloatArray:
    """Mean unit normal of the planes through each slice's points (sign-aligned)."""
    normals: list[FloatArray] = []
    for p in slices:
        if len(p) >= 3:
            q = p - p.mean(axis=0)
            n = np.linalg.svd(q, full_matrices=False)[2][-1]
            if normals and n @ normals[0] < 0:
                n = -n
            normals.append(n)
    if not normals:
        raise ReaderError("cannot find the slice planes: every slice has fewer than 3 points")
    n = np.mean(normals, axis=0)
    return np.asarray(n / np.linalg.norm(n))


def _stack(slices: list[FloatArray], axis: FloatArray, label: str, origin: FloatArray | None,
           meta: dict[str, Any]) -> ContourStack:
    """ContourStack from per-slice point arrays, renumbered apex (low along axis) first.

    The axis runs along ``axis`` through the mean of the slice centroids, so that it lies
    inside every contour it can (an axis through one end's centroid or an apex point can
    miss the small apical rings of a tilted ventricle, and a closed model cannot wind
    around an axis outside its rings); the origin is on it at the height of ``origin``
    (default the apical contour's centroid).
    """
    centres = np.asarray([s.mean(axis=0) for s in slices])
    order = np.argsort(centres @ axis, kind="stable")
    pts = np.concatenate([slices[i] for i in order])
    idx = np.repeat(np.arange(len(order)), [len(slices[i]) for i in order])
    through = centres.mean(axis=0)
    end = centres[order[0]] if origin is None else np.asarray(origin, dtype=float)
    o = through + float((end - through) @ axis) * axis
    return ContourStack(points=pts, slice_index=idx, frame=AxisFrame(origin=o, axis=axis),
                        label=label, meta={**meta, "input_order": order.tolist()})


def _polygon_area(p2: FloatArray) -> float:
    x, y = p2[:, 0], p2[:, 1]
    return float(0.5 * abs(x @ np.roll(y, -1) - y @ np.roll(x, -1)))


# -- Sunnybrook --------------------------------------------------------------------------
@dataclass(frozen=True)
class SunnybrookCase:
    """One Sunnybrook cine study with its expert contours.

    Attributes
    ----------
    volume : Volume
        The cine MRI, (t, z, y, x), patient LPS mm.
    contours : dict
        ``(phase, kind) -> [(slice_index, polygon), ...]`` with ``kind`` ``"endo"`` or
        ``"epi"``, 0-based phase and slice indices of :attr:`volume`, and each polygon
        (n, 3) world mm, closed implicitly (last vertex joins the first), sorted by slice.
    images : dict
        Image number NNNN (from the file name) -> (phase, slice), from the DICOM headers.
    """

    volume: Volume
    contours: dict[tuple[int, str], list[tuple[int, FloatArray]]]
    images: dict[int, tuple[int, int]] = field(default_factory=dict)

    def phases(self, kind: str) -> list[int]:
        """Phases that have contours of ``kind``, ascending."""
        return sorted(p for p, k in self.contours if k == kind)

    def stack(self, phase: int, kind: str) -> ContourStack:
        """Return the contours of one phase and kind as a ContourStack.

        Slices are renumbered 0 .. m-1 from apex to base. The long axis is the slice
        normal; its sense (apex -> base) is taken from the contour areas, which grow
        towards the base (``meta["axis_from"]`` says so), and the frame origin is the
        centroid of the apical contour. ``meta["volume_slices"]`` gives the volume slice
        of each stack slice.
        """
        key = (phase, kind)
        if key not in self.contours:
            have = sorted(self.contours)
            raise ReaderError(f"no {kind} contours at phase {phase}; this case has {have}")
        entries = self.contours[key]
        axis = self.volume.slice_normal
        if len(entries) > 1:
            areas = [_polygon_area(_in_plane(self.volume, p)) for _, p in entries]
            pos = [float(p.mean(axis=0) @ axis) for _, p in entries]
            if np.polyfit(pos, areas, 1)[0] < 0:
                axis = -axis
        st = _stack([p for _, p in entries], axis, kind, None, {
            "source": self.volume.meta.get("source"), "phase": phase, "kind": kind,
            "axis_from": "slice normal, sensed by contour area growing towards the base"})
        order = st.meta["input_order"]
        return ContourStack(st.points, st.slice_index, st.frame, None, kind,
                            {**st.meta, "volume_slices": [entries[i][0] for i in order]})


def _in_plane(volume: Volume, polygon: FloatArray) -> FloatArray:
    """Polygon in in-plane mm (x along rows, y along columns) for area computations."""
    a = volume.affine[:3, :2]
    basis = a / np.linalg.norm(a, axis=0)
    return np.asarray((polygon - polygon[0]) @ basis)


def sniff_sunnybrook(path: str | Path) -> bool:
    """Tell whether ``path`` is a folder with ``*-icontour-manual.txt`` / ``-ocontour-`` files."""
    p = Path(path)
    return p.is_dir() and next(_sunnybrook_files(p), None) is not None


def _sunnybrook_files(root: Path) -> Iterator[Path]:
    return (f for f in root.rglob("*contour-manual.txt")
            if _SB_NAME.match(f.name) and f.is_file())  # never a FIFO: it blocks


def _check_one_case(files: list[Path], root: Path) -> None:
    """Refuse a folder holding several cases: one contour file name in several folders."""
    folders: dict[str, list[Path]] = {}
    for f in files:
        folders.setdefault(f.name, []).append(f.parent)
    repeated = {name: dirs for name, dirs in folders.items() if len(dirs) > 1}
    if repeated:
        cases = sorted({d.relative_to(root).as_posix() for dirs in repeated.values()
                        for d in dirs})
        raise ReaderError(f"{root}: holds the contours of several cases (e.g. "
                          f"{next(iter(repeated))} in {len(cases)} folders: {cases[:10]}); "
                          "expected one study: give each case's folder on its own (or list "
                          "them in a batch manifest)")


_SB_IMAGE = re.compile(r"^IM-(?P<series>\d+)-(?P<number>\d+)$", re.IGNORECASE)


def _contour_image(path: Path) -> str:
    """The image a Sunnybrook contour file belongs to: ``IM-0001-NNNN``."""
    m = _SB_NAME.match(path.name)
    assert m is not None  # only files _sunnybrook_files matched come here
    return m["image"]


def _image_number(stem: str) -> int | None:
    """The image number NNNN of a Sunnybrook name ``IM-SSSS-NNNN``, else None."""
    m = _SB_IMAGE.match(stem)
    return None if m is None else int(m["number"])


def _contoured_series(images: Path, numbers: set[int]) -> str | None:
    """The SeriesInstanceUID of the ``IM-SSSS-*`` files that hold every contoured number.

    Sunnybrook's contours name their image ``IM-0001-NNNN`` whatever the series prefix
    ``SSSS`` of the cine's files (``IM-0004-NNNN.dcm`` in most challenge cases, beside
    other series); the series is the one whose files (in one folder) hold every number,
    and two that do are refused, never guessed. None (read as any DICOM folder) where
    the files have one prefix or none holds every number.
    """
    import pydicom

    by_prefix: dict[tuple[Path, str], dict[int, Path]] = {}   # (folder, prefix) -> files
    for f in images.rglob("*"):
        m = _SB_IMAGE.match(f.stem) if f.suffix.lower() == ".dcm" else None
        if m and f.is_file():
            by_prefix.setdefault((f.parent, m["series"]), {})[int(m["number"])] = f
    held = sorted((key, f) for key, f in by_prefix.items() if numbers <= f.keys())
    if len(by_prefix) < 2 or not held:
        return None
    if len(held) > 1:
        names = ", ".join(f"{(k[0] / f'IM-{k[1]}-*').relative_to(images)}" for k, _ in held)
        raise ReaderError(f"{images}: {len(held)} series hold every contoured image number "
                          f"({names}); expected one cine series the contours belong to: give "
                          "the case's cine files alone beside its contours")
    files = held[0][1]
    try:
        with warnings.catch_warnings():  # anonymised UIDs break pydicom's VR rule
            warnings.simplefilter("ignore")
            ds = pydicom.dcmread(next(iter(files.values())), stop_before_pixels=True)
            return str(ds.SeriesInstanceUID)
    except (pydicom.errors.InvalidDicomError, AttributeError, OSError):
        return None


def read_sunnybrook(root: str | Path) -> SunnybrookCase:
    """Read a Sunnybrook case: the cine DICOM folder and its expert contour files.

    Parameters
    ----------
    root : str or Path
        Folder holding the images (in ``images/`` or anywhere below) and the contour
        files ``IM-0001-NNNN-icontour-manual.txt`` (endocardium) and
        ``...-ocontour-manual.txt`` (epicardium): one "x y" pair per line in pixel
        coordinates (x = column, y = row) of image number NNNN. The challenge's cases
        name their cine files ``IM-SSSS-NNNN.dcm`` with a series prefix of their own,
        beside other series: the cine read is the series whose files hold every
        contoured number (:func:`_contoured_series`).

    Returns
    -------
    SunnybrookCase
        The phase and slice of each contour come from the DICOM headers of its image
        (position along the slice normal, trigger time), not from its number.

    Raises
    ------
    ReaderError
        No contour files; a contour whose image is absent; a malformed contour file.
    """
    root = Path(root)
    files = sorted(_sunnybrook_files(root)) if root.is_dir() else []
    if not files:
        raise ReaderError(f"{root}: no Sunnybrook contour files (*-icontour-manual.txt, "
                          "*-ocontour-manual.txt) found")
    _check_one_case(files, root)
    images_dir = root / "images" if (root / "images").is_dir() else root
    numbers = {n for f in files if (n := _image_number(_contour_image(f))) is not None}
    try:
        volume = read_dicom(images_dir, series=_contoured_series(images_dir, numbers))
    except ReaderError as exc:
        if not sniff_dicom(images_dir):  # contours only: no DICOM file at all
            raise ReaderError(f"{root}: holds {len(files)} Sunnybrook contour file(s) but no "
                              "DICOM image; the contours are in pixel coordinates of their "
                              "cine images: give the case folder that holds both (images/ "
                              "and contours/)") from exc
        raise
    if volume.data.ndim == 3:
        volume = Volume(volume.data[None], volume.affine, meta=volume.meta)
    where: dict[str, tuple[int, int]] = {}
    for t, row in enumerate(volume.meta["files"]):
        for z, name in enumerate(row):
            number = _image_number(Path(name).stem)
            where[Path(name).stem if number is None else str(number)] = (t, z)
    images: dict[int, tuple[int, int]] = {}
    contours: dict[tuple[int, str], list[tuple[int, FloatArray]]] = {}
    for f in files:
        m = _SB_NAME.match(f.name)
        assert m is not None  # _sunnybrook_files matched it
        image = _contour_image(f)
        number = _image_number(image)
        key = image if number is None else str(number)
        if key not in where:
            raise ReaderError(f"{f}: its image {image}.dcm (number {key}) is not in the cine "
                              f"series read from {images_dir}; the contour cannot be placed; "
                              "give the case's cine images beside its contours")
        t, z = where[key]
        num = re.search(r"(\d+)$", image)
        if num:
            images[int(num.group(1))] = (t, z)
        try:
            xy = np.loadtxt(f, dtype=float, ndmin=2)
        except ValueError as exc:
            raise ReaderError(f"{f}: expected one 'x y' pair per line ({exc})") from None
        if xy.shape[1] != 2 or len(xy) < 3 or not np.all(np.isfinite(xy)):
            raise ReaderError(f"{f}: expected at least 3 finite 'x y' pairs; got shape "
                              f"{xy.shape}")
        idx = np.column_stack([np.full(len(xy), z, dtype=float), xy[:, 1], xy[:, 0]])
        world = volume.index_to_world(idx)
        check_coordinates(world, str(f), "contour point")
        contours.setdefault((t, _SB_KIND[m["kind"]]), []).append((z, world))
    for v in contours.values():
        v.sort(key=lambda e: e[0])
    return SunnybrookCase(volume=volume, contours=contours, images=images)


# -- biv-me guide points -------------------------------------------------------------------
@dataclass(frozen=True)
class GuidePoints:
    """biv-me guide points of one time frame.

    Attributes
    ----------
    points : ndarray, shape (N, 3)
        Patient-frame mm.
    contour_type : ndarray of str, shape (N,)
        ``SAX_LV_ENDOCARDIAL``, ``MITRAL_VALVE``, ``APEX_POINT``...
    slice_id : ndarray of int, shape (N,)
        The ``frameID`` column: the image slice each point was drawn on (the ``sliceID``
        of biv-me's SliceInfoFile).
    weight : ndarray, shape (N,)
    time_frame : int or None
        Cine frame, from the file name ``GPFile_NNN.txt``.
    meta : dict
    """

    points: FloatArray
    contour_type: npt.NDArray[np.str_]
    slice_id: IntArray
    weight: FloatArray
    time_frame: int | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def types(self) -> list[str]:
        """Contour types present, sorted."""
        return sorted({str(t) for t in self.contour_type})

    def of_type(self, contour_type: str) -> FloatArray:
        """Points of one contour type, shape (n, 3) mm."""
        sel = self.contour_type == contour_type
        if not sel.any():
            raise ReaderError(f"no {contour_type} points; this file has {self.types}")
        return self.points[sel]

    @property
    def apex(self) -> FloatArray:
        """The APEX_POINT, shape (3,) mm (the mean if there are several)."""
        return np.asarray(self.of_type("APEX_POINT").mean(axis=0))

    @property
    def mitral_valve(self) -> FloatArray:
        """MITRAL_VALVE points, shape (k, 3) mm."""
        return self.of_type("MITRAL_VALVE")

    def long_axis(self) -> AxisFrame:
        """Frame from the APEX_POINT towards the centroid of the MITRAL_VALVE points.

        Returns
        -------
        AxisFrame
            Origin at the apex point (world mm), axis apex -> mitral valve. Fitting in
            it (``fit_points(points, frame=gp.long_axis())``) puts the model's axis on
            the anatomical long axis; the height of the valve plane along it is
            ``(gp.mitral_valve - frame.origin) @ frame.axis`` (mm).

        Raises
        ------
        ReaderError
            The file has no APEX_POINT or no MITRAL_VALVE points.
        """
        return AxisFrame.from_apex_base(self.apex, self.mitral_valve.mean(axis=0))

    def lv_points(self, surface: str = "endo", views: tuple[str, ...] = ("SAX",)
                  ) -> FloatArray:
        """The points of one LV surface, shape (n, 3) world mm.

        ``"endo"``: ``{view}_LV_ENDOCARDIAL``. ``"epi"``: ``{view}_LV_EPICARDIAL`` together
        with ``{view}_RV_SEPTUM``: biv-me draws the LV epicardium only on the free wall
        (its SAX contours leave the septum open, a gap of 75-140 degrees) and the septum
        as the RV's, which is the LV epicardium there.

        Parameters
        ----------
        surface : {"endo", "epi"}
        views : tuple of str
            Contour views to include: ``"SAX"``, ``"LAX"``.

        Raises
        ------
        ReaderError
            An unknown surface, or none of the types present.
        """
        names = {"endo": ("LV_ENDOCARDIAL",), "epi": ("LV_EPICARDIAL", "RV_SEPTUM")}
        if surface not in names:
            raise ReaderError(f"unknown LV surface {surface!r}; expected 'endo' or 'epi'")
        wanted = {f"{view}_{name}" for view in views for name in names[surface]}
        sel = np.isin(self.contour_type, sorted(wanted))
        if not sel.any():
            raise ReaderError(f"no {' / '.join(sorted(wanted))} points; this file has "
                              f"{self.types}")
        return np.asarray(self.points[sel])

    def stack(self, contour_type: str | tuple[str, ...] = "SAX_LV_ENDOCARDIAL",
              label: str | None = None) -> ContourStack:
        """Points of one or more contour types as a ContourStack, one slice per ``slice_id``.

        The axis is the mean normal of the slice planes, pointing from the apex towards
        the mitral valve when both are present; slices are renumbered 0 .. m-1 along it
        and the frame origin is the apex point (else the apical slice centroid).
        ``meta["slice_ids"]`` gives the biv-me slice id of each stack slice, and
        ``meta["mitral_valve_height_mm"]`` the height of the valve points' centroid along
        the axis when the file has them. Several types (``("SAX_LV_EPICARDIAL",
        "SAX_RV_SEPTUM")``: biv-me's LV epicardium, see :meth:`lv_points`) share slices.
        """
        types = (contour_type,) if isinstance(contour_type, str) else tuple(contour_type)
        sel = np.isin(self.contour_type, types)
        if not sel.any():
            raise ReaderError(f"no {' or '.join(types)} points; this file has {self.types}")
        contour_type = types[0]
        # one stable sort groups the points by slice id, each slice in file order (the
        # same slices as one mask per id, linear in the points after the sort)
        sid = self.slice_id[sel]
        order = np.argsort(sid, kind="stable")
        ordered = sid[order]
        starts = np.flatnonzero(np.r_[True, ordered[1:] != ordered[:-1]])
        ids = ordered[starts]
        slices = np.split(self.points[sel][order], starts[1:])
        axis = _plane_normal(slices)
        origin = None
        has = set(self.types)
        if {"APEX_POINT", "MITRAL_VALVE"} <= has:
            origin = self.apex
            if (self.mitral_valve.mean(axis=0) - origin) @ axis < 0:
                axis = -axis
        lab = label or ("endo" if "ENDO" in contour_type else
                        "epi" if "EPI" in contour_type else contour_type.lower())
        st = _stack(slices, axis, lab, origin, {
            "source": self.meta.get("source"), "contour_type": "+".join(types),
            "time_frame": self.time_frame})
        meta = {**st.meta, "slice_ids": [int(ids[i]) for i in st.meta["input_order"]]}
        if "MITRAL_VALVE" in has:
            meta["mitral_valve_height_mm"] = float(
                st.frame.to_local(self.mitral_valve.mean(axis=0)[None])[0, 2])
        return ContourStack(st.points, st.slice_index, st.frame, None, lab, meta)


def _gp_header(path: Path) -> list[str]:
    """The header cells of a guide-point file: its first line, at most 4096 characters.

    Bounded because every input is sniffed here: a binary file without a newline (a
    5 GB STL) was read whole as its "first line".
    """
    try:
        with open(path, encoding="utf-8") as fh:
            return [c.strip().lower() for c in fh.readline(4096).split("\t")]
    except (OSError, UnicodeDecodeError):
        return []


def sniff_guidepoints(path: str | Path) -> bool:
    """Tell whether ``path`` is a tab-separated file whose header starts ``x y z contour type``."""
    p = Path(path)
    return p.is_file() and tuple(_gp_header(p)[:4]) == _GP_COLUMNS[:4]


def read_guidepoints(path: str | Path) -> GuidePoints:
    """Read a biv-me ``GPFile_NNN.txt`` guide-point file.

    Parameters
    ----------
    path : str or Path
        Tab-separated, header ``x y z contour type frameID weight time frame``.

    Returns
    -------
    GuidePoints
    """
    p = Path(path)
    header = _gp_header(p)
    if tuple(header[:4]) != _GP_COLUMNS[:4] or "frameid" not in header:
        raise ReaderError(f"{p}: expected a biv-me guide-point file with the header "
                          f"'{chr(9).join(_GP_COLUMNS)}'; found {header[:7]}")
    col = {name: header.index(name) for name in header}
    with open(p, newline="", encoding="utf-8") as fh:
        rows = [r for r in csv.reader(fh, delimiter="\t")][1:]
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise ReaderError(f"{p}: the guide-point file has a header but no points")
    try:
        pts = np.array([[float(r[0]), float(r[1]), float(r[2])] for r in rows])
        frame_id = np.array([float(r[col["frameid"]]) for r in rows])
        w = np.array([float(r[col["weight"]]) if "weight" in col else 1.0 for r in rows])
    except (ValueError, IndexError) as exc:
        raise ReaderError(f"{p}: a row is malformed ({exc}); expected "
                          f"{len(header)} tab-separated values per row") from None
    if not np.all(np.isfinite(pts)):
        raise ReaderError(f"{p}: guide points contain NaN or inf")
    bad = np.flatnonzero(~np.isfinite(frame_id) | (frame_id != np.round(frame_id))
                         | (np.abs(frame_id) > _MAX_FRAME_ID))
    if bad.size:
        k = int(bad[0])
        raise ReaderError(f"{p}: frameID of row {k + 2} is {rows[k][col['frameid']].strip()!r}; "
                          f"expected a whole slice number within +-{_MAX_FRAME_ID:,} "
                          f"({bad.size} row(s) have none)")
    sid = frame_id.astype(np.intp)
    bad = np.flatnonzero(~np.isfinite(w))
    if bad.size:
        raise ReaderError(f"{p}: weight of row {int(bad[0]) + 2} is "
                          f"{rows[int(bad[0])][col['weight']].strip()!r}; expected a finite "
                          "number")
    check_coordinates(pts, str(p), "guide point")
    types = np.array([r[3].strip() for r in rows])
    num = re.search(r"(\d+)\D*$", p.stem)
    return GuidePoints(points=pts, contour_type=types, slice_id=sid, weight=w,
                       time_frame=int(num.group(1)) if num else None,
                       meta={"source": str(p), "reader": "guidepoints"})


# -- generic contour CSV -------------------------------------------------------------------
_HEADER_CHARS = 4096  # a CSV header is a short line; sniffing reads no more of any file


def _csv_columns(path: Path) -> list[str]:
    """The lower-cased header cells of a CSV, from at most its first 4096 characters."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            head = fh.read(_HEADER_CHARS)
    except (OSError, UnicodeDecodeError):
        return []
    line = head.splitlines()[0] if head else ""
    try:
        return [c.strip().lower() for c in next(csv.reader([line]), [])]
    except csv.Error:
        return []


def sniff_contour_csv(path: str | Path) -> bool:
    """Tell whether ``path`` is a CSV with columns x, y, z and a ``slice`` or ``label`` column."""
    p = Path(path)
    cols = set(_csv_columns(p)) if p.is_file() else set()
    return {"x", "y", "z"} <= cols and bool({"slice", "label"} & cols)


def read_contour_csv(path: str | Path, label: str | None = None) -> ContourStack:
    """Read contours from a CSV with columns x, y, z (mm) and optional slice and label.

    Parameters
    ----------
    path : str or Path
        CSV with a header row. Without a ``slice`` column the points are grouped into
        slices by equal ``z``.
    label : str, optional
        Keep only rows with this ``label``; needed when the file holds several labels.

    Returns
    -------
    ContourStack
        Slices renumbered 0 .. m-1 in increasing ``slice`` (or ``z``); the axis runs from
        the first slice's centroid to the last's (so slice values should grow apex ->
        base), or +z for a single slice.

    Raises
    ------
    ReaderError
        Missing columns, a cell that is not a number, NaN/inf or a coordinate beyond
        10 m, a missing or NaN slice number, more than 4096 slices, a slice whose points
        are not in one plane (within 2 mm), or a slice that is not star-shaped about
        the long axis.
    """
    p = Path(path)
    cols = _csv_columns(p)
    if not {"x", "y", "z"} <= set(cols):
        raise ReaderError(f"{p}: a contour CSV needs columns x, y, z (mm); found {cols}")
    try:
        with open(p, newline="", encoding="utf-8-sig") as fh:
            rows = [{k.strip().lower(): (v or "").strip() for k, v in r.items()
                     if k is not None} for r in csv.DictReader(fh)]  # None: extra cells
    except (UnicodeDecodeError, csv.Error) as exc:
        raise ReaderError(f"{p}: not a readable UTF-8 CSV ({exc}); expected a text file with "
                          "a header x, y, z[, slice][, label] and one point per row") from None
    if "label" in cols:
        labels = sorted({r["label"] for r in rows})
        if label is None and len(labels) > 1:
            raise ReaderError(f"{p}: the file holds several labels {labels}; pass label= to "
                              "choose one")
        label = label or (labels[0] if labels else None)
        rows = [r for r in rows if r["label"] == label]
    if not rows:
        raise ReaderError(f"{p}: no contour points" + (f" with label {label!r}" if label else ""))
    try:
        pts = np.array([[float(r["x"]), float(r["y"]), float(r["z"])] for r in rows])
        key = (np.array([float(r["slice"]) for r in rows]) if "slice" in cols
               else pts[:, 2].round(6))
    except ValueError as exc:
        raise ReaderError(f"{p}: x, y, z and slice must be numbers ({exc})") from None
    check_coordinates(pts, str(p), "contour point")
    bad = np.flatnonzero(~np.isfinite(key))
    if bad.size:
        raise ReaderError(f"{p}: slice of row {int(bad[0]) + 2} is {rows[int(bad[0])]['slice']!r}; "
                          f"expected a finite slice number ({bad.size} row(s) have none)")
    values, idx = np.unique(key, return_inverse=True)
    if len(values) > _MAX_SLICES:
        raise ReaderError(f"{p}: {len(values):,} distinct slices; expected at most "
                          f"{_MAX_SLICES} (one contour per image slice); check the slice column "
                          "(or, without one, that points of a slice share one z)")
    groups = _groups(idx, len(values))
    counts = np.bincount(idx, minlength=len(values))[:, None]
    centres = np.column_stack([np.bincount(idx, weights=pts[:, c], minlength=len(values))
                               for c in range(3)]) / counts
    axis = centres[-1] - centres[0] if len(values) > 1 else np.array([0.0, 0.0, 1.0])
    if np.linalg.norm(axis) == 0:
        axis = np.array([0.0, 0.0, 1.0])
    _check_planar(pts, groups, values, p)
    frame = AxisFrame(origin=centres[0], axis=axis)
    _check_star_shaped(frame.to_local(pts), groups, values, p)
    return ContourStack(points=pts, slice_index=idx.astype(np.intp), frame=frame,
                        label=label or "outer", meta={"source": str(p), "reader": "contour_csv"})


def _groups(idx: IntArray, m: int) -> list[IntArray]:
    """Row numbers of each slice, in file order: one sort, linear in the rows after it."""
    order = np.argsort(idx, kind="stable")
    bounds = np.searchsorted(idx[order], np.arange(m + 1))
    return [order[bounds[j]:bounds[j + 1]] for j in range(m)]


def _check_planar(pts: FloatArray, groups: list[IntArray], values: FloatArray, p: Path) -> None:
    """Refuse a slice whose points do not lie in one plane (within 2 mm).

    One slice id given to points spread along the axis (a whole surface under one
    number) is not a contour; fitted as one it gives a meaningless model.
    """
    for j, rows in enumerate(groups):
        if len(rows) < 3:
            continue
        q = pts[rows] - pts[rows].mean(axis=0)
        normal = np.linalg.svd(q, full_matrices=False)[2][-1]
        off = float(np.abs(q @ normal).max())
        if off > _PLANE_TOL_MM:
            raise ReaderError(
                f"{p}: the {len(rows)} points of slice {values[j]:g} do not lie in one plane: "
                f"they are up to {off:.3g} mm off their best plane (z from "
                f"{pts[rows, 2].min():.4g} to {pts[rows, 2].max():.4g} mm); expected one "
                f"planar contour per slice (within {_PLANE_TOL_MM:g} mm); give each image "
                "slice its own slice number")


def _check_star_shaped(local: FloatArray, groups: list[IntArray], values: FloatArray,
                       p: Path) -> None:
    """Refuse slices whose polygon is not star-shaped about the long axis.

    The cylindrical models need one radius per angle about the axis. A slice whose
    points, taken in file order, form a polygon (its perimeter is not much longer than
    that of the same points in angle order) must wind once around the axis, and in
    angle order must not zigzag (a C-shape or two blobs give several radii per angle).
    Points in no particular order are not judged.
    """
    for value, rows in zip(values, groups, strict=True):
        q = local[rows, :2]
        if len(q) < 3:
            continue
        centre = q.mean(axis=0)
        axis_theta = np.arctan2(q[:, 1], q[:, 0])
        in_file = float(np.linalg.norm(q - np.roll(q, 1, axis=0), axis=1).sum())
        by_angle = q[np.argsort(axis_theta)]
        in_angle = float(np.linalg.norm(by_angle - np.roll(by_angle, 1, axis=0), axis=1).sum())
        if in_file > 2.0 * in_angle:  # not a polygon in file order: nothing to judge
            continue
        steps = np.diff(np.unwrap(np.append(axis_theta, axis_theta[0])))
        winding = abs(float(steps.sum())) / (2 * np.pi)
        zigzag = in_angle > 1.5 * in_file
        if winding < 0.5 or zigzag:
            found = ("does not go around the axis (winding number 0: a C-shape, or blobs "
                     "beside the axis)" if winding < 0.5 else
                     f"meets some angles about the axis more than once (in angle order its "
                     f"outline is {in_angle / in_file:.1f} times longer: a C-shape or "
                     "several blobs)")
            raise ReaderError(
                f"{p}: the contour of slice {value:g} {found}; expected one closed contour "
                "per slice, star-shaped about the long axis (every ray from the axis "
                f"crosses it once; {len(q)} points, centre {np.round(centre, 2).tolist()} mm "
                "off the axis); split the structure or give one closed contour per slice")


@dataclass(frozen=True)
class GuidePointCine:
    """biv-me guide points of every frame of a cine: a folder of ``GPFile_NNN.txt``.

    Attributes
    ----------
    frames : dict of int to GuidePoints
        Each file's points by its cine frame (the number in its name).
    meta : dict
    """

    frames: dict[int, GuidePoints]
    meta: dict[str, Any] = field(default_factory=dict)

    def phases(self) -> list[int]:
        """The cine frames that have a file, in order."""
        return sorted(self.frames)


def _guidepoint_files(folder: Path, stop: int | None = None) -> list[Path]:
    """The guide-point files directly in ``folder`` (not below), sorted by name.

    ``stop``: return once that many are found (a sniff of a large folder).
    """
    found = []
    for f in sorted(folder.iterdir()):
        if f.suffix.lower() == ".txt" and f.is_file() and sniff_guidepoints(f):
            found.append(f)
            if stop is not None and len(found) >= stop:
                break
    return found


def sniff_guidepoint_cine(path: str | Path) -> bool:
    """Tell whether ``path`` is a folder holding two or more guide-point files."""
    p = Path(path)
    return p.is_dir() and len(_guidepoint_files(p, stop=2)) >= 2


def read_guidepoint_cine(path: str | Path) -> GuidePointCine:
    """Read a folder of biv-me guide-point files, one per cine frame.

    Parameters
    ----------
    path : str or Path
        A folder such as biv-me's ``guidepoints/``: ``GPFile_NNN.txt`` for frames NNN
        (other files, ``SliceInfoFile.txt`` say, are left alone).

    Returns
    -------
    GuidePointCine

    Raises
    ------
    ReaderError
        Fewer than two guide-point files, a file name without its frame number, two
        files of one frame, or a file :func:`read_guidepoints` refuses.
    """
    p = Path(path)
    files = _guidepoint_files(p) if p.is_dir() else []
    if len(files) < 2:
        raise ReaderError(f"{p}: expected a folder of biv-me guide-point files "
                          f"(GPFile_NNN.txt, one per cine frame); found {len(files)}")
    frames: dict[int, GuidePoints] = {}
    for f in files:
        gp = read_guidepoints(f)
        if gp.time_frame is None:
            raise ReaderError(f"{f}: its name holds no frame number; expected "
                              "GPFile_NNN.txt for cine frame NNN in a folder of a cine's "
                              "guide points; or give the ED and the ES file to ef one by one")
        if gp.time_frame in frames:
            raise ReaderError(f"{f}: frame {gp.time_frame} has a second file "
                              f"({frames[gp.time_frame].meta['source']}); expected one file "
                              "per frame")
        frames[gp.time_frame] = gp
    return GuidePointCine(frames, {"source": str(p), "reader": "guidepoint_cine",
                                   "n_files": len(files)})
