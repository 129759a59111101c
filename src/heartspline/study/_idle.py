"""How many cores stood idle since heartspline was loaded (``/proc/stat``, Linux).

The 1-minute load average that :func:`heartspline.study.present._workers` falls back
on lags by a minute: right after another job (or the previous study of a script) it
still counts cores that are idle now, and the figures are drawn one after the other
on a machine with a core to spare. The idle time of all cores between the import of
this module (the command's start) and the moment of asking says what the other jobs
left free while this process worked: a measurement of the last second or so, at the
cost of reading one line of ``/proc/stat`` twice.
"""

from __future__ import annotations

import os
import time

__all__ = ["idle_cores"]


def _sample() -> tuple[float, int] | None:
    """(monotonic seconds, idle + iowait clock ticks of all cores), or None off Linux."""
    try:
        with open("/proc/stat", "rb") as fh:
            fields = fh.readline().split()
        return time.monotonic(), int(fields[4]) + int(fields[5])
    except (OSError, IndexError, ValueError):
        return None


_START = _sample()


def idle_cores(min_window_s: float = 0.2) -> float | None:
    """Mean number of idle cores since this module was imported; None if unknown.

    None off Linux, or when less than ``min_window_s`` has passed (too few clock ticks
    to count on).
    """
    now = _sample()
    if _START is None or now is None or now[0] - _START[0] < min_window_s:
        return None
    return (now[1] - _START[1]) / os.sysconf("SC_CLK_TCK") / (now[0] - _START[0])
