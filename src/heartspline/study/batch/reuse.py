"""Reuse a finished study only when nothing it depends on changed.

:func:`study_checksum` hashes the heartspline version, the command, every option and the
bytes of every file a study reads; a study folder holds that checksum and the sha256 of
each of its files in ``result.json`` (:func:`write_result`), and :func:`finished_row`
accepts the folder only when both still match.
"""

from __future__ import annotations

import hashlib
import json
import socket
from dataclasses import asdict
from pathlib import Path
from typing import Any

from heartspline.errors import InputError
from heartspline.study.batch.manifest import StudySpec

__all__ = ["RESULT_SCHEMA", "finished_row", "sha256_file", "study_checksum", "write_result"]

RESULT_SCHEMA = 1
_CHUNK = 1 << 20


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


def sha256_file(path: Path) -> str:
    """sha256 of a file's bytes, 64 hexadecimal digits."""
    return str(_hash_into(hashlib.sha256(), path).hexdigest())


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
    """The stored row of a complete, valid, ok study folder for ``checksum``, else None."""
    try:
        stored = json.loads((folder / "result.json").read_text())
        row, files = stored["row"], stored["files"]
        if stored["schema"] != RESULT_SCHEMA or row["status"] != "ok" \
                or row["checksum"] != checksum:
            return None
        if any(sha256_file(folder / rel) != digest for rel, digest in files.items()):
            return None
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return dict(row)


def write_result(folder: Path, row: dict[str, Any]) -> None:
    """Write ``result.json``: the row and the sha256 of every file of ``folder``."""
    files = {p.relative_to(folder).as_posix(): sha256_file(p)
             for p in sorted(folder.rglob("*")) if p.is_file()}
    stored = {"schema": RESULT_SCHEMA, "row": row, "files": files}
    (folder / "result.json").write_text(json.dumps(stored, indent=2, default=str) + "\n")
