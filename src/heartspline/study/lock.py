"""One writer per output folder: the advisory lock that fit, ef, view and batch share.

The lock is the file ``.heartspline.lock`` in the output folder, held with ``flock`` for
the whole run and naming its holder (process id, host, command, start time). A second
writer is refused with an :class:`~heartspline.errors.OutputError` (exit code 1: the
folder is busy, nothing is wrong with the command) that names the holder.

Stale locks: the kernel drops a ``flock`` when its process dies, so a lock file left by a
killed run on this host is taken over (its process id is checked too where the file
system has no ``flock``). A lock file naming another host cannot be checked from here and
is refused with a message that says how to remove it. The file is removed when the run
ends; it is opened without following links, and one that is a link or not a regular file
is refused (:class:`~heartspline.errors.UsageError`, exit code 2).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import stat
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from heartspline.errors import OutputError, UsageError

__all__ = ["LOCK_NAME", "folder_lock"]

#: The lock file's name inside the output folder.
LOCK_NAME = ".heartspline.lock"


def _holder(fd: int) -> dict[str, Any]:
    """What a lock file says of its holder; empty when it says nothing readable."""
    try:
        raw = os.pread(fd, 4096, 0)
        found = json.loads(raw.decode("utf-8")) if raw.strip() else {}
    except (OSError, ValueError):
        return {}
    return found if isinstance(found, dict) else {}


def _alive(pid: Any) -> bool:
    """Whether a process of this host with id ``pid`` exists."""
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _busy(folder: Path, holder: dict[str, Any], command: str) -> OutputError:
    who = (f"PID {holder.get('pid', '?')} on {holder.get('host', '?')} (heartspline "
           f"{holder.get('command', '?')} since {holder.get('since', '?')})" if holder
           else "another heartspline process (it has not yet written who it is)")
    return OutputError(f"the output folder {folder} is in use by {who}: another heartspline "
                       f"{holder.get('command', 'run')} is writing into it; wait for it to "
                       f"end or choose another --out folder for this {command}")


def _open(path: Path) -> int:
    """Open (or create) the lock file without following a link; refuse what is not a file."""
    flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
    try:
        fd = os.open(path, flags, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise UsageError(f"{path} is a symbolic link (to {os.readlink(path)}); heartspline "
                             "never writes through a link in its output folder: remove the "
                             "link or choose another --out folder") from None
        raise OutputError(f"cannot create the lock file {path}: {exc.strerror}; choose a "
                          "writable --out folder") from exc
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise UsageError(f"{path} exists and is not a regular file; heartspline keeps its lock "
                         "there: remove it or choose another --out folder")
    return fd


def _same_file(fd: int, path: Path) -> bool:
    """Whether ``path`` still names the file open as ``fd`` (a releaser may have removed it)."""
    try:
        st = os.stat(path, follow_symlinks=False)
    except FileNotFoundError:
        return False
    mine = os.fstat(fd)
    return (st.st_dev, st.st_ino) == (mine.st_dev, mine.st_ino)


def _acquire(folder: Path, command: str) -> tuple[int, bool]:
    """The open, locked lock file, and whether ``flock`` works on this file system."""
    import fcntl

    path = folder / LOCK_NAME
    while True:
        fd = _open(path)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            flocked = True
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise _busy(folder, holder, command) from None
        except OSError:  # no flock on this file system: the holder's pid and host decide
            flocked = False
        if _same_file(fd, path):
            return fd, flocked
        os.close(fd)  # removed by the holder that just finished: lock the new file


@contextlib.contextmanager
def folder_lock(folder: str | os.PathLike[str], command: str) -> Iterator[None]:
    """Hold the output folder's lock for the block: one writer per folder.

    Parameters
    ----------
    folder : str or path-like
        An existing output folder.
    command : str
        The command that writes (``"fit"``, ``"batch"`` ...), named to a second writer.

    Raises
    ------
    OutputError
        Another process holds the lock: "in use by PID ... on HOST ..." (exit code 1); a
        lock file left on another host (remove it when nothing runs there); or the lock
        file cannot be created.
    UsageError
        The lock file is a symbolic link or not a regular file (exit code 2).
    """
    where = Path(folder)
    path = where / LOCK_NAME
    fd, flocked = _acquire(where, command)
    try:
        old = _holder(fd)
        host = socket.gethostname()
        if old and old.get("host") != host:
            raise OutputError(
                f"{_busy(where, old, command)}; that host cannot be checked from {host}: if "
                f"no heartspline runs there any more, remove {path} and run again")
        if old and not flocked and old.get("pid") != os.getpid() and _alive(old.get("pid")):
            raise _busy(where, old, command)
        me = {"pid": os.getpid(), "host": host, "command": command,
              "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(me) + "\n").encode("utf-8"), 0)
    except BaseException:
        os.close(fd)
        raise
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            if _same_file(fd, path):
                os.unlink(path)  # still holding the flock: a waiter re-opens the new file
        os.close(fd)
