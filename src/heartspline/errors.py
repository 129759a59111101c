"""The error hierarchy of heartspline.

Every error the library raises on purpose is a :class:`HeartsplineError`. Errors whose
cause is a bad value are also :class:`ValueError`, so generic callers can catch them the
usual way. Messages say what was expected, what was found and what to do.

The command line maps the classes to exit codes: :class:`UsageError` -> 2,
:class:`InputError` -> 3, :class:`FitError` -> 4, anything else -> 1.
"""

from __future__ import annotations

__all__ = [
    "DependencyError",
    "FitError",
    "HeartsplineError",
    "InputError",
    "OutputError",
    "ReaderError",
    "UsageError",
]


class HeartsplineError(Exception):
    """Base class of every error heartspline raises on purpose."""


class InputError(HeartsplineError, ValueError):
    """An argument or an input file holds a value heartspline cannot use."""


class UsageError(HeartsplineError, ValueError):
    """The command or its options ask for something that must not be done.

    An output folder that would overwrite an input, an option out of range.
    """


class ReaderError(InputError):
    """A file or folder cannot be read as the format it was taken for."""


class FitError(HeartsplineError, ValueError):
    """A model cannot be fitted to the data given (too few points, singular system...)."""


class OutputError(HeartsplineError, OSError):
    """An output cannot be written (read-only folder, full disk, ...)."""


class DependencyError(HeartsplineError, ImportError):
    """An optional dependency needed by the function called is not installed."""
