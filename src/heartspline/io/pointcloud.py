"""Point clouds (CSV, whitespace XYZ, PLY, NPY) -> (N, 3) float arrays in mm."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from heartspline._typing import FloatArray
from heartspline.errors import DependencyError, ReaderError
from heartspline.imaging.budget import check_budget
from heartspline.imaging.readers._common import check_coordinates, head_bytes

__all__ = ["POINTCLOUD_SUFFIXES", "check_ply_budget", "read_pointcloud", "sniff_pointcloud"]

POINTCLOUD_SUFFIXES = (".csv", ".xyz", ".txt", ".pts", ".ply", ".npy")
_CHUNK_LINES = 65536  # text lines parsed at once; the budget is checked after each chunk
_SNIFF_LINES = 64


def sniff_pointcloud(path: str | Path) -> bool:
    """Tell whether ``path`` is PLY or NPY (by magic) or a CSV/XYZ/TXT file of numbers."""
    p = Path(path)
    if not p.is_file():
        return False
    head = head_bytes(p, 6)
    if head.startswith(b"ply") or head == b"\x93NUMPY":
        return True
    if p.suffix.lower() not in (".csv", ".xyz", ".txt", ".pts"):
        return False
    try:
        _read_text(p, max_lines=_SNIFF_LINES)
    except ReaderError:
        return False
    return True


def _parse(lines: list[str], delim: str | None, p: Path) -> FloatArray:
    try:
        rows = [[float(c) for c in (ln.split(",") if delim else ln.split())] for ln in lines]
    except ValueError as exc:
        raise ReaderError(f"{p}: every line after the header must hold numbers ({exc})") from None
    if len({len(r) for r in rows}) > 1:
        raise ReaderError(f"{p}: lines have different numbers of values; expected x, y, z on "
                          "every line")
    return np.asarray(rows, dtype=float)


def _read_text(p: Path, max_lines: int | None = None) -> FloatArray:
    """(N, k) numbers from CSV or whitespace text, choosing x, y, z by header names.

    The file is parsed as it streams, :data:`_CHUNK_LINES` lines at a time, and the
    points read so far (float64, and their concatenated copy) are checked against the
    memory budget after each chunk, so a huge file is refused before it fills memory.
    ``max_lines``: stop after that many lines (sniffing).
    """
    chunks: list[FloatArray] = []
    n_rows = 0
    header: list[str] | None = None
    delim: str | None = None
    with open(p, encoding="utf-8-sig", errors="replace") as fh:
        lines = (ln for ln in fh if ln.strip() and not ln.lstrip().startswith("#"))
        first = next(lines, None)
        if first is None:
            raise ReaderError(f"{p}: the point cloud is empty; expected one 'x y z' point per "
                              "line")
        delim = "," if "," in first else None
        cells = [c.strip() for c in (next(csv.reader([first])) if delim else first.split())]
        try:
            [float(c) for c in cells]
            pending = [first]
        except ValueError:
            header = [c.lower() for c in cells]
            pending = []
        for k, ln in enumerate(lines, start=2):
            pending.append(ln)
            if max_lines is not None and k >= max_lines:
                break
            if len(pending) == _CHUNK_LINES:
                chunks.append(_parse(pending, delim, p))
                pending = []
                n_rows += len(chunks[-1])
                if chunks[-1].shape[1] != chunks[0].shape[1]:
                    raise ReaderError(f"{p}: lines have different numbers of values; expected "
                                      "x, y, z on every line")
                check_budget((n_rows, chunks[0].shape[1]), np.float64,
                             f"{p}: text point cloud", copies=2,
                             found="the file holds at least")
        if pending:
            chunks.append(_parse(pending, delim, p))
    if not chunks or not sum(len(c) for c in chunks):
        raise ReaderError(f"{p}: the point cloud is empty (a header but no points)")
    if len({c.shape[1] for c in chunks}) != 1:
        raise ReaderError(f"{p}: lines have different numbers of values; expected x, y, z on "
                          "every line")
    arr = np.concatenate(chunks) if len(chunks) > 1 else chunks[0]
    if header is not None:
        if {"x", "y", "z"} <= set(header):
            return arr[:, [header.index("x"), header.index("y"), header.index("z")]]
        raise ReaderError(f"{p}: header {header} has no x, y, z columns; expected columns "
                          "named x, y, z (mm)")
    return arr


def _npy_shape(p: Path) -> tuple[int, ...]:
    """Shape an .npy header declares, read without loading the data."""
    fmt = np.lib.format
    try:
        with open(p, "rb") as fh:
            version = fmt.read_magic(fh)
            read_header = (fmt.read_array_header_1_0 if version == (1, 0)
                           else fmt.read_array_header_2_0)
            shape = read_header(fh)[0]
    except (ValueError, TypeError, OSError, EOFError, SyntaxError) as exc:
        raise ReaderError(f"{p}: not a readable .npy file: its header is damaged ({exc}); "
                          "expected an (N, 3) float array saved with numpy.save") from None
    return tuple(int(s) for s in shape)


def _ply_elements(p: Path) -> dict[str, int]:
    """The element counts a PLY header declares (``{"vertex": n, "face": m}``; unreadable: {})."""
    counts: dict[str, int] = {}
    with open(p, "rb") as fh:
        for _ in range(256):  # a PLY header is a few lines; stop at end_header
            raw = fh.readline(1024)
            line = raw.split()
            if not raw or line[:1] == [b"end_header"]:
                break
            if line[:1] == [b"element"] and len(line) == 3 and line[2].isdigit():
                counts[line[1].decode("ascii", "replace")] = int(line[2])
    return counts


def check_ply_budget(path: str | Path) -> None:
    """Refuse a PLY whose header declares more vertices or faces than the memory budget holds.

    Vertices: 3 float64 copies of (n, 3) (trimesh's array, ours, a sorted copy); faces:
    2 int64 copies of (m, 3). Read from the header only, before the file is parsed.

    Raises
    ------
    InputError
        The declared vertices or faces need more than the budget.
    """
    p = Path(path)
    counts = _ply_elements(p)
    check_budget((counts.get("vertex", 0), 3), np.float64, f"{p}: PLY vertices", copies=3)
    check_budget((counts.get("face", 0), 3), np.int64, f"{p}: PLY faces", copies=2)


def read_pointcloud(path: str | Path) -> FloatArray:
    """Read surface points.

    Parameters
    ----------
    path : str or Path
        ``.csv`` (optional header; columns x, y, z picked by name, else exactly three
        columns), ``.xyz`` / ``.txt`` / ``.pts`` (whitespace; the first three of >= 3
        columns, so normals after x y z are ignored), ``.ply`` (ASCII or binary, via
        trimesh; the vertices), ``.npy`` (an (N, 3) array).

    Returns
    -------
    ndarray, shape (N, 3)
        World mm, float64.

    Raises
    ------
    ReaderError
        Unknown suffix, wrong shape, NaN/inf, a coordinate beyond 10 m, or no points.
    InputError
        More points than the memory budget holds (text files: counted as they stream;
        ``.npy`` and PLY: from the header, PLY faces too).
    """
    p = Path(path)
    if not p.is_file():
        raise ReaderError(f"{p}: no such file; expected a point-cloud file")
    suffix = p.suffix.lower()
    head = head_bytes(p, 6)
    if head.startswith(b"ply") or suffix == ".ply":
        try:
            import trimesh
        except ImportError as exc:  # pragma: no cover - trimesh is a core dependency
            raise DependencyError("reading PLY needs trimesh: pip install trimesh") from exc
        check_ply_budget(p)
        try:
            geom = trimesh.load(str(p), file_type="ply", process=False)
        except Exception as exc:  # trimesh raises many types for a damaged file
            raise ReaderError(f"{p}: not a readable PLY file ({exc})") from exc
        pts = np.asarray(getattr(geom, "vertices", np.empty((0, 3))), dtype=float)
    elif head == b"\x93NUMPY" or suffix == ".npy":
        check_budget(_npy_shape(p), np.float64, f"{p}: .npy point array", copies=2)
        try:
            pts = np.asarray(np.load(p, allow_pickle=False), dtype=float)
        except (ValueError, TypeError, OSError, EOFError) as exc:
            raise ReaderError(f"{p}: not a readable .npy array of numbers ({exc}); expected "
                              "an (N, 3) float array saved with numpy.save") from None
    elif suffix in (".csv", ".xyz", ".txt", ".pts"):
        pts = _read_text(p)
        if suffix == ".csv" and pts.shape[1] != 3:
            raise ReaderError(f"{p}: a headerless point CSV needs exactly 3 columns (x, y, z); "
                              f"found {pts.shape[1]}; add a header naming x, y, z")
        if pts.shape[1] > 3:
            pts = pts[:, :3]
    else:
        raise ReaderError(f"{p}: unknown point-cloud type {suffix!r}; expected one of "
                          f"{', '.join(POINTCLOUD_SUFFIXES)}")
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ReaderError(f"{p}: points must have shape (N, 3); got {pts.shape}")
    if len(pts) == 0:
        raise ReaderError(f"{p}: the point cloud is empty; expected at least one point")
    check_coordinates(pts, str(p))
    return np.ascontiguousarray(pts)
