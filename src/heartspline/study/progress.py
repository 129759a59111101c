"""Progress callbacks of a study: the type every stage takes, and the one that says nothing."""

from __future__ import annotations

from collections.abc import Callable

__all__ = ["Progress", "quiet"]

#: Called with one line per stage ("fitting the endo surface ...").
Progress = Callable[[str], None]


def quiet(_: str) -> None:
    """A progress callback that says nothing."""
