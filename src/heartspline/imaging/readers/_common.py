"""Helpers shared by the readers: file magic, natural order, even spacing, field checks.

Every value a reader takes from a file is checked where it is read, for type, shape,
finiteness and a physical range, and refused with a :class:`ReaderError` that names the
file, the field, the value found and what was expected: :func:`field_numbers` for a
number or a vector of numbers, :func:`check_spacing` for voxel sizes and
:func:`check_coordinates` for points.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from heartspline._typing import FloatArray
from heartspline.errors import ReaderError

__all__ = [
    "MAX_COORDINATE_MM",
    "MAX_SPACING_MM",
    "MIN_SPACING_MM",
    "check_coordinates",
    "check_even_steps",
    "check_spacing",
    "field_numbers",
    "head_bytes",
    "natural_key",
    "plain_files",
]

#: Voxel sizes outside this range (mm) are not a heart scan: a damaged or mis-scaled header.
MIN_SPACING_MM = 0.05
MAX_SPACING_MM = 50.0
#: Points further than this from the origin (mm, 10 m) are not in a patient frame.
MAX_COORDINATE_MM = 1e4

_DIGITS = re.compile(r"(\d+)")


def natural_key(name: str) -> tuple[tuple[int, int | str], ...]:
    """Sort key that orders embedded numbers by value ("img2" before "img10")."""
    parts = _DIGITS.split(name)
    return tuple((0, int(p)) if p.isdigit() else (1, p.lower()) for p in parts if p)


def head_bytes(path: Path, n: int) -> bytes:
    """Return the first ``n`` bytes of a file (fewer if it is shorter); ``b""`` if unreadable."""
    try:
        with open(path, "rb") as fh:
            return fh.read(n)
    except OSError:
        return b""


def plain_files(folder: Path, recursive: bool = False) -> list[Path]:
    """Regular, non-hidden files of a folder in natural order (recursively if asked)."""
    it = folder.rglob("*") if recursive else folder.iterdir()
    files = [p for p in it if p.is_file()
             and not any(part.startswith(".") for part in p.relative_to(folder).parts)]
    return sorted(files, key=lambda p: natural_key(str(p.relative_to(folder))))


def check_even_steps(positions: ArrayLike, what: str, rtol: float = 1e-3,
                     atol_mm: float = 0.0) -> float:
    """Signed common step of strictly monotonic, evenly spaced positions (mm).

    Parameters
    ----------
    positions : array_like, shape (m,), m >= 2
        Slice positions in mm, in stack order.
    what : str
        What the positions are, for the error message (``"z_mm in index.csv"``).
    rtol, atol_mm : float
        Every step must be within ``rtol * |median step| + atol_mm`` of the median step.

    Returns
    -------
    float
        The mean step, mm (negative for decreasing positions).

    Raises
    ------
    ReaderError
        Duplicate positions, a zero step, positions that go back and forth, or uneven
        spacing (the message names the first offending pair).
    """
    p = np.asarray(positions, dtype=float)
    steps: FloatArray = np.diff(p)
    zero = np.flatnonzero(np.abs(steps) <= atol_mm)
    if zero.size:
        i = int(zero[0])
        raise ReaderError(
            f"{what}: slices {i} and {i + 1} are at the same position ({p[i]:.4g} mm); "
            "expected one slice per position with a non-zero spacing; remove the duplicate "
            "or fix the positions")
    if not (np.all(steps > 0) or np.all(steps < 0)):
        i = int(np.flatnonzero(np.sign(steps) != np.sign(steps[0]))[0])
        raise ReaderError(
            f"{what}: positions are not monotonic (slice {i + 1} at {p[i + 1]:.4g} mm after "
            f"slice {i} at {p[i]:.4g} mm, against the direction of the others); list the "
            "slices in the order of their positions")
    med = float(np.median(steps))
    bad = np.flatnonzero(np.abs(steps - med) > rtol * abs(med) + atol_mm)
    if bad.size:
        i = int(bad[0])
        raise ReaderError(
            f"{what}: slices are not evenly spaced: the step is {med:.4g} mm for most slices "
            f"but {steps[i]:.4g} mm between slices {i} and {i + 1} (tolerance "
            f"{rtol:g} relative); a slice may be missing, or the stack is irregular and must "
            "be resampled first")
    return float((p[-1] - p[0]) / (len(p) - 1))


def field_numbers(value: Any, where: str, field: str, count: int | Sequence[int] | None = None,
                  lo: float = -math.inf, hi: float = math.inf, integer: bool = False,
                  ) -> list[float]:
    """The numbers of one field read from a file, checked; else a ReaderError.

    Parameters
    ----------
    value : object
        What the file holds: a number, or a sequence of numbers when ``count`` is given
        (numeric strings are accepted, as DICOM stores them).
    where : str
        The file, for the message.
    field : str
        The field's name (``"PixelSpacing"``, ``"window_hu"``).
    count : int or sequence of int, optional
        How many values are expected (one of them); ``None``: one scalar.
    lo, hi : float
        The closed range every value must lie in.
    integer : bool
        The values must be whole numbers.

    Returns
    -------
    list of float
        ``count`` finite values (one for a scalar).

    Raises
    ------
    ReaderError
        A value that is not a number (text, null, a list where a number belongs, a
        boolean), a wrong count, a NaN or infinite value, or one outside ``[lo, hi]``.
    """
    shown = repr(value) if len(repr(value)) <= 80 else repr(value)[:77] + "..."
    counts = (count,) if isinstance(count, int) else tuple(count or ())
    if counts:
        what = " or ".join(str(c) for c in counts) + " numbers"
        items = list(value) if isinstance(value, list | tuple) or (
            hasattr(value, "__len__") and hasattr(value, "__getitem__")
            and not isinstance(value, str | bytes | dict)) else None
        if items is None or len(items) not in counts:
            raise ReaderError(f"{where}: {field} is {shown}; expected {what}")
    else:
        what, items = "a number", [value]
    out = []
    for v in items:
        ok = not isinstance(v, bool | type(None) | list | tuple | dict)
        try:
            x = float(v) if ok else math.nan
        except (TypeError, ValueError):
            ok, x = False, math.nan
        if not ok or not math.isfinite(x):
            finite = what.replace("numbers", "finite numbers") if counts else "a finite number"
            raise ReaderError(f"{where}: {field} is {shown}; expected {finite}")
        if integer and x != round(x):
            raise ReaderError(f"{where}: {field} is {shown}; expected whole numbers")
        if not lo <= x <= hi:
            raise ReaderError(f"{where}: {field} is {shown}; expected values in "
                              f"{lo:g} .. {hi:g}")
        out.append(x)
    return out


def check_spacing(spacing: Sequence[float], where: str, field: str) -> None:
    """Refuse voxel sizes outside :data:`MIN_SPACING_MM` .. :data:`MAX_SPACING_MM`.

    A PixelSpacing of 1e-3 mm or a pixdim of 1000 mm is a damaged or mis-scaled header;
    taken at its word it sizes smoothing kernels and sample steps absurdly (a volume of
    6e-5 ml, or a minute-long filter), so it is refused where it is read.

    Raises
    ------
    ReaderError
        Names the file, the field and the values, and the range expected.
    """
    vals = [float(s) for s in spacing]
    if not all(math.isfinite(v) and MIN_SPACING_MM <= v <= MAX_SPACING_MM for v in vals):
        raise ReaderError(
            f"{where}: {field} gives a voxel size of {[float(f'{v:.6g}') for v in vals]} mm; "
            f"expected {MIN_SPACING_MM:g} to {MAX_SPACING_MM:g} mm per axis (a heart scan); "
            "the header is damaged or in other units: fix it with the true spacing")


def check_coordinates(points: FloatArray, where: str, what: str = "point") -> None:
    """Refuse points that are not finite or lie more than 10 m from the origin.

    Parameters
    ----------
    points : ndarray, shape (N, 3)
        World mm.
    where, what : str
        The file and what one point is (singular), for the message.

    Raises
    ------
    ReaderError
        Names the first offending row and its value.
    """
    pts = np.asarray(points, dtype=float)
    finite = np.isfinite(pts).all(axis=1)
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        raise ReaderError(f"{where}: {int((~finite).sum())} {what}(s) contain NaN or inf "
                          f"(first at row {i}); remove them")
    far = np.abs(pts).max(axis=1) > MAX_COORDINATE_MM if len(pts) else np.zeros(0, bool)
    if far.any():
        i = int(np.flatnonzero(far)[0])
        raise ReaderError(f"{where}: {int(far.sum())} {what}(s) lie beyond "
                          f"{MAX_COORDINATE_MM:g} mm (10 m) from the origin (first at row {i}: "
                          f"{pts[i].tolist()}); expected coordinates in mm of a patient "
                          "frame; the file is damaged or in other units")
