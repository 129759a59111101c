"""A memory budget: refuse an input whose arrays would not fit, before allocating them.

Readers know the size of what they are about to build from header information alone
(NIfTI ``dim``, DICOM Rows x Columns x files, a bitmap's width x height x slices, an
``.npy`` header), so a header that claims 10^9 voxels is refused at once, with the
numbers, instead of exhausting the machine's memory or failing deep inside numpy.

The budget is, in this order: the value set by :func:`memory_budget` (a context
manager; the command line's ``--memory-budget``), the environment variable
``HEARTSPLINE_MEMORY_BUDGET`` (bytes, or a size such as ``"512M"``, ``"16GiB"``), or
:data:`DEFAULT_BUDGET_BYTES` (4 GiB).

Examples
--------
>>> import numpy as np
>>> with memory_budget("1M"):
...     check_budget((16, 64, 64), np.float32, "a test volume")
262144
>>> parse_size("1.5G")
1610612736
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from contextvars import ContextVar

import numpy as np
from numpy.typing import DTypeLike

from heartspline.errors import InputError

__all__ = [
    "DEFAULT_BUDGET_BYTES",
    "ENV_VAR",
    "budget_bytes",
    "check_budget",
    "format_bytes",
    "memory_budget",
    "parse_size",
]

#: The budget when neither :func:`memory_budget` nor the environment sets one: 4 GiB.
DEFAULT_BUDGET_BYTES = 4 * 1024**3
#: The environment variable read by :func:`budget_bytes`.
ENV_VAR = "HEARTSPLINE_MEMORY_BUDGET"

_UNITS = {"": 1, "b": 1, "k": 1024, "m": 1024**2, "g": 1024**3, "t": 1024**4}
_SIZE = re.compile(r"^\s*([0-9]*\.?[0-9]+(?:e[+-]?[0-9]+)?)\s*([kmgt]?)(?:i?b)?\s*$", re.I)
_OVERRIDE: ContextVar[int | None] = ContextVar("heartspline_memory_budget", default=None)


def parse_size(text: str | int | float) -> int:
    """Return a size in bytes from a number or a string such as ``"512M"`` or ``"4GiB"``.

    Units are binary (k = 1024); ``"B"``, ``"iB"`` suffixes are optional and case does
    not matter.

    Raises
    ------
    InputError
        Not a positive size.
    """
    if isinstance(text, int | float) and not isinstance(text, bool):
        value = float(text)
    else:
        m = _SIZE.match(str(text))
        if m is None:
            raise InputError(f"memory budget {text!r} is not a size; expected bytes or a number "
                             "with a unit, e.g. 512M, 4G, 16GiB")
        value = float(m.group(1)) * _UNITS[m.group(2).lower()]
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"memory budget {text!r} must be a positive size, e.g. 4G")
    return int(value)


def format_bytes(n: int | float) -> str:
    """Return ``n`` bytes as a short binary size (``"3.7 GiB"``)."""
    value = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if abs(value) < 1024 or unit == "TiB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{value:.3g} {unit}"
        value /= 1024
    raise AssertionError("unreachable")  # pragma: no cover


def budget_bytes() -> int:
    """Return the memory budget in force, bytes (see the module docstring for the order)."""
    override = _OVERRIDE.get()
    if override is not None:
        return override
    env = os.environ.get(ENV_VAR, "").strip()
    if env:
        try:
            return parse_size(env)
        except InputError as exc:
            raise InputError(f"{ENV_VAR}={env!r}: {exc}") from None
    return DEFAULT_BUDGET_BYTES


@contextmanager
def memory_budget(size: str | int | float | None) -> Iterator[int]:
    """Set the memory budget for the code inside the ``with`` block (``None``: leave it).

    Yields
    ------
    int
        The budget in force inside the block, bytes.
    """
    token = _OVERRIDE.set(parse_size(size) if size is not None else _OVERRIDE.get())
    try:
        yield budget_bytes()
    finally:
        _OVERRIDE.reset(token)


def check_budget(shape: Sequence[int], dtype: DTypeLike, what: str, copies: float = 1.0,
                 found: str = "the header gives") -> int:
    """Refuse to build an array that would exceed the memory budget.

    Call it with the size read from a header, before reading any data.

    Parameters
    ----------
    shape : sequence of int
        Shape of the array about to be allocated (any order).
    dtype : dtype-like
        Its element type.
    what : str
        What the array is, for the message (``"scan.nii: NIfTI image"``).
    copies : float
        How many arrays of that size the step holds at its peak (e.g. 2 for a decode
        followed by a transpose copy).
    found : str
        Where the shape comes from, for the message (``"the file holds at least"`` for a
        text file counted as it streams; ``"the options ask for"``).

    Returns
    -------
    int
        The bytes needed (``prod(shape) * itemsize * copies``).

    Raises
    ------
    InputError
        A negative dimension, or more bytes than the budget; the message gives both
        numbers and what to do.
    """
    dims = [int(s) for s in shape]
    if any(d < 0 for d in dims):
        raise InputError(f"{what}: the header gives the shape {tuple(dims)}; expected "
                         "non-negative sizes; the file is damaged")
    voxels = math.prod(dims)
    needed = math.ceil(voxels * np.dtype(dtype).itemsize * copies)
    budget = budget_bytes()
    if needed > budget:
        raise InputError(
            f"{what}: {found} {' x '.join(map(str, dims))} = {voxels:,} values, which "
            f"need {format_bytes(needed)} ({np.dtype(dtype).name}"
            + (f", {copies:g} copies" if copies != 1 else "")
            + f") but the memory budget is {format_bytes(budget)}; crop or downsample the "
            f"input, or raise the budget with --memory-budget or {ENV_VAR} (e.g. 16G) if the "
            "machine has the memory")
    return needed
