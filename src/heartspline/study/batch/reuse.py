"""Reuse a finished study only when nothing it depends on changed.

:func:`study_checksum` hashes the heartspline version, the command, every option and the
bytes of the study's inputs (a file, or every file of a folder). What a reader follows
from there (the slices an ``index.csv`` names, the other files of a DICOM series, images
that a contour file points to) is recorded while the study runs (:func:`recording_reads`,
every file opened for reading), and :func:`outside_reads` keeps those the checksum does
not cover, with their sha256. A study folder holds the checksum, those reads and the
sha256 of each of its files in ``result.json`` (:func:`write_result`); :func:`finished_row`
accepts the folder only when all of them still match and its ``run.json`` verifies
(:func:`~heartspline.study.folder.verify_run`).
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import hashlib
import json
import os
import socket
import stat
import sys
from collections.abc import Iterable, Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any

from heartspline.errors import InputError
from heartspline.study.batch.manifest import StudySpec
from heartspline.study.folder import sha256_file, verify_run

__all__ = ["RESULT_SCHEMA", "finished_row", "outside_reads", "recording_reads",
           "study_checksum", "write_result"]

RESULT_SCHEMA = 2
_CHUNK = 1 << 20
_READS: contextvars.ContextVar[set[str] | None] = contextvars.ContextVar(
    "heartspline_reads", default=None)


def _files_read(path: Path) -> list[tuple[str, Path]]:
    """The files a study reads for one input, with the names they are hashed under.

    The file, or every file of the folder sorted by relative path; and a ``truth.json``
    beside it (the pipeline reports errors against it).
    """
    if path.is_dir():
        found = sorted((p.relative_to(path).as_posix(), p) for p in path.rglob("*")
                       if p.is_file())
    elif path.is_file():
        found = [(path.name, path)]
    else:
        raise InputError(f"{path} does not exist on {socket.gethostname()}; inputs must lie "
                         "on a file system that the client and every worker see at the same "
                         "path")
    truth = path.parent / "truth.json"
    if truth.is_file() and truth != path:
        found.append(("../truth.json", truth))
    return found


def _hash_into(h: Any, path: Path) -> Any:
    """Feed the bytes of ``path`` into the hash object ``h``; return ``h``."""
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(_CHUNK), b""):
            h.update(block)
    return h


def _on_open(event: str, args: tuple[Any, ...]) -> None:
    """Audit hook: note a file opened for reading while :func:`recording_reads` is active."""
    if event != "open":
        return
    found = _READS.get()
    if found is None or isinstance(args[0], int):
        return
    mode, flags = args[1], args[2]
    writes = (flags & (os.O_WRONLY | os.O_RDWR) if mode is None
              else any(c in mode for c in "wax+"))
    if not writes:
        found.add(os.path.abspath(os.fsdecode(args[0])))


@functools.cache
def _install_hook() -> None:
    """Install :func:`_on_open` once per process (audit hooks cannot be removed)."""
    sys.addaudithook(_on_open)


@contextlib.contextmanager
def recording_reads() -> Iterator[set[str]]:
    """Record the absolute path of every file opened for reading in this context.

    Yields
    ------
    set of str
        Filled while the block runs (this thread or task only); see :func:`outside_reads`.
    """
    _install_hook()
    found: set[str] = set()
    token = _READS.set(found)
    try:
        yield found
    finally:
        _READS.reset(token)


def _ignored_roots() -> list[Path]:
    """Where the files a study opens are not its data: Python, libraries, caches, kernel."""
    home = Path.home()
    roots = {sys.prefix, sys.base_prefix, sys.exec_prefix, "/proc", "/sys", "/dev",
             str(Path(__file__).resolve().parents[2]), str(home / ".cache"),
             str(home / ".config"), *(os.environ.get(k, "") for k in
                                      ("MPLCONFIGDIR", "XDG_CACHE_HOME", "XDG_CONFIG_HOME"))}
    return [Path(os.path.realpath(r)) for r in roots if r]


def outside_reads(found: Iterable[str], spec: StudySpec, out: Path) -> dict[str, str]:
    """The files a study read that its checksum does not cover, with their sha256.

    Parameters
    ----------
    found : iterable of str
        What :func:`recording_reads` recorded.
    spec : StudySpec
        The study (its inputs are covered by :func:`study_checksum`).
    out : Path
        The study's output folder (its own files are not inputs).

    Returns
    -------
    dict of str to str
        Resolved absolute path -> sha256, sorted; regular files only, leaving out
        Python's and the libraries' files, caches and ``/proc``.
    """
    covered = {os.path.realpath(p) for role in spec.inputs
               for _, p in _files_read(Path(spec.inputs[role]))}
    skip = [*_ignored_roots(), Path(os.path.realpath(out))]
    reads: dict[str, str] = {}
    for name in sorted({os.path.realpath(f) for f in found} - covered):
        path = Path(name)
        if any(path == r or r in path.parents for r in skip) or path.suffix in (".py", ".pyc"):
            continue
        with contextlib.suppress(OSError):
            if stat.S_ISREG(path.stat().st_mode):
                reads[name] = sha256_file(path)
    return reads


def study_checksum(spec: StudySpec) -> str:
    """sha256 of everything that decides a study's results.

    Hashes the heartspline version, the command, the options (every
    :class:`~heartspline.study.options.FitOptions` field, defaults included, so a cell that
    repeats a default changes nothing) and, per input role, the relative name, size and
    bytes of each file read (a folder: every file, sorted by relative path; plus a
    ``truth.json`` beside the input). Paths themselves are not hashed: a moved or copied
    cohort is still recognised.

    Returns
    -------
    str
        64 hexadecimal digits.
    """
    from heartspline._version import __version__

    h = hashlib.sha256()
    opts = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(spec.options).items()}
    h.update(json.dumps({"heartspline": __version__, "command": spec.command,
                         "options": opts, "roles": sorted(spec.inputs)},
                        sort_keys=True).encode())
    for role in sorted(spec.inputs):
        for rel, path in _files_read(Path(spec.inputs[role])):
            h.update(f"\0{role}\0{rel}\0{path.stat().st_size}\0".encode())
            _hash_into(h, path)
    return h.hexdigest()


def finished_row(folder: Path, checksum: str) -> dict[str, Any] | None:
    """The stored row of a complete, valid, ok study folder for ``checksum``, else None.

    Complete and valid: ``result.json`` says ok for ``checksum``, every file it lists and
    every file the study read outside its inputs still has its recorded sha256, and the
    run manifest verifies (:func:`~heartspline.study.folder.verify_run`).
    """
    try:
        stored = json.loads((folder / "result.json").read_text())
        row, files, reads = stored["row"], stored["files"], stored["reads"]
        if stored["schema"] != RESULT_SCHEMA or row["status"] != "ok" \
                or row["checksum"] != checksum or verify_run(folder) is None:
            return None
        if any(sha256_file(folder / rel) != digest for rel, digest in files.items()):
            return None
        if any(sha256_file(Path(path)) != digest for path, digest in reads.items()):
            return None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    return dict(row)


def write_result(folder: Path, row: dict[str, Any], reads: dict[str, str]) -> None:
    """Write ``result.json``: the row, the sha256 of every file of ``folder`` and ``reads``."""
    files = {p.relative_to(folder).as_posix(): sha256_file(p)
             for p in sorted(folder.rglob("*")) if p.is_file()}
    stored = {"schema": RESULT_SCHEMA, "row": row, "files": files, "reads": reads}
    (folder / "result.json").write_text(json.dumps(stored, indent=2, default=str) + "\n")
