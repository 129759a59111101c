"""The folder of one run: locked, filled in a private stage, committed whole, verifiable.

:func:`output_run` checks the folder (:func:`~heartspline.study.outputs.prepare_out`),
holds its lock (:mod:`~heartspline.study.lock`: one writer per folder) and gives the run a
private stage folder inside it; when every file is written there, it moves them into
place, removes the files of the previous run that this one did not write, and writes
``run.json`` (every file with its sha256) last. :func:`verify_run` is how a reader (the
batch's reuse among them) knows that a folder holds the files of one finished run.

The commit: a journal (``.heartspline-commit.json``: the old and the new file lists) is
written first and ``run.json`` removed; then the files are moved (``metrics.json`` last),
the old run's leftovers removed, ``run.json`` written and the journal removed. A run
killed before the commit leaves the previous result whole (and a stage folder that the
next run removes); one killed during the commit leaves the journal, which marks the
folder as incomplete and tells the next run which files are heartspline's, so a rerun
gives the same files as one clean run. A file at an output name that no run recorded, a
symbolic link, or a non-folder where a folder is written is refused before anything is
written: a user's file is never replaced, and nothing is written through a link.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from heartspline._atomic import write_json
from heartspline.errors import OutputError, UsageError
from heartspline.study.lock import folder_lock
from heartspline.study.outputs import OUTPUT_NAMES, prepare_out

__all__ = ["JOURNAL", "RUN_MANIFEST", "output_run", "sha256_file", "verify_run"]

#: The run manifest: every file of the run with its sha256, written last.
RUN_MANIFEST = "run.json"
#: Present while (or because) a commit did not finish: the folder is incomplete.
JOURNAL = ".heartspline-commit.json"
_STAGE = ".heartspline-stage-"
_FOLDERS = ("figures", "ed", "es", "ed/figures", "es/figures")
_SCHEMA = 1
_CHUNK = 1 << 20


def sha256_file(path: Path) -> str:
    """sha256 of a file's bytes, 64 hexadecimal digits."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(_CHUNK), b""):
            h.update(block)
    return h.hexdigest()


def _load(path: Path) -> dict[str, Any]:
    try:
        found = json.loads(path.read_text(encoding="utf-8")) if path.is_file() else {}
    except (OSError, ValueError):
        return {}
    return found if isinstance(found, dict) else {}


def _recorded(out: Path) -> set[str]:
    """The files heartspline runs recorded in ``out``: ``run.json`` and an unfinished journal."""
    run, journal = _load(out / RUN_MANIFEST), _load(out / JOURNAL)
    names = [*dict(run.get("files") or {}), *(journal.get("old") or []),
             *(journal.get("new") or [])] + ([RUN_MANIFEST] if run or journal else [])
    return {n for n in names if isinstance(n, str)}


def _refuse_folder(folder: Path) -> None:
    """Refuse a link, or a file that is not a folder, where a run writes a folder."""
    if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
        kind = (f"a symbolic link (to {os.readlink(folder)})" if folder.is_symlink()
                else "not a folder")
        raise UsageError(f"{folder} is {kind}, where heartspline writes a folder of its "
                         "outputs; it never writes through links or over a user's file: "
                         "remove it or choose another --out folder")


def _check_target(out: Path, rel: str, ours: set[str]) -> None:
    """Refuse writing ``out/rel`` through a link, over a folder or over a user's file."""
    parts = rel.split("/")
    for k in range(1, len(parts)):
        _refuse_folder(out.joinpath(*parts[:k]))
    final = out / rel
    if final.is_symlink():
        raise UsageError(f"{final} is a symbolic link (to {os.readlink(final)}); heartspline "
                         "never writes through a link in its output folder: remove the link "
                         "or choose another --out folder")
    if final.exists() and (final.is_dir() or rel not in ours):
        raise UsageError(f"{final} exists and was not written by a heartspline run recorded "
                         f"in {out / RUN_MANIFEST}; heartspline never replaces a user's file: "
                         "move it away or choose another --out folder")


def _check_folder(out: Path, ours: set[str]) -> None:
    """Before any work: the names a run may write hold no link and no user's file."""
    for folder in _FOLDERS:
        _refuse_folder(out / folder)
    for prefix in ("", "ed/", "es/"):
        for name in OUTPUT_NAMES:
            if name != "figures" and os.path.lexists(out / prefix / name):
                _check_target(out, prefix + name, ours)


def _order(files: Iterable[str]) -> list[str]:
    """Commit order: every file, then the ``metrics.json`` files, the top one last."""
    return sorted(files, key=lambda r: (r.endswith("metrics.json"), r == "metrics.json", r))


def _commit(stage: Path, out: Path, ours: set[str], command: str) -> None:
    """Move every file of ``stage`` into ``out``, drop the old run's leftovers, ``run.json``."""
    from heartspline._version import __version__

    new = {p.relative_to(stage).as_posix(): sha256_file(p) for p in sorted(stage.rglob("*"))
           if p.is_file() and not p.is_symlink()}
    for rel in new:
        _check_target(out, rel, ours)
    write_json(out / JOURNAL, {"schema": _SCHEMA, "command": command, "old": sorted(ours),
                               "new": sorted(new)})
    try:
        (out / RUN_MANIFEST).unlink(missing_ok=True)
        for rel in _order(new):
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            os.replace(stage / rel, out / rel)
        for rel in sorted(ours - set(new) - {RUN_MANIFEST}):
            old = out / rel
            if old.is_symlink() or old.is_file():
                old.unlink()
            for folder in old.parents:  # folders the old run made, once empty
                if folder == out or not folder.is_dir() or any(folder.iterdir()):
                    break
                folder.rmdir()
    except OSError as exc:
        raise OutputError(f"cannot move the outputs into {out}: {exc}; the folder is marked "
                          f"incomplete ({JOURNAL}); free space or fix its permissions and run "
                          "again") from exc
    write_json(out / RUN_MANIFEST, {"schema": _SCHEMA, "heartspline": __version__,
                                    "command": command, "files": new})
    (out / JOURNAL).unlink()


@contextlib.contextmanager
def output_run(out_dir: str | Path, inputs: Iterable[str | Path] = (),
               command: str = "fit") -> Iterator[Path]:
    """Lock the output folder, yield a private stage folder, commit it when the block ends.

    Parameters
    ----------
    out_dir : str or Path
        The output folder (checked by :func:`prepare_out` against ``inputs``).
    inputs : iterable of path
        The run's inputs.
    command : str
        The writer, named in the lock and ``run.json``.

    Yields
    ------
    Path
        The stage folder: write every output there under its final relative name. When the
        block ends normally its files replace the previous run's; when it raises nothing in
        ``out_dir`` changes and the stage is removed (and ``out_dir`` with the parents this
        run created, where they are empty).

    Raises
    ------
    UsageError
        The folder would touch an input, or holds a link or a user's file where the run
        writes (exit code 2).
    OutputError
        The folder is in use by another writer ("in use by PID ... on HOST"), or cannot
        be written.
    """
    made = _missing_folders(Path(out_dir))
    try:
        with _locked_stage(prepare_out(out_dir, inputs), command) as stage:
            yield stage
    except BaseException:
        for folder in made:  # a failed first run leaves no empty folders behind
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise


def _missing_folders(path: Path) -> list[Path]:
    """``path`` and those of its parents that do not exist yet, deepest first."""
    missing = []
    while not os.path.lexists(path) and path != path.parent:
        missing.append(path)
        path = path.parent
    return missing


@contextlib.contextmanager
def _locked_stage(out: Path, command: str) -> Iterator[Path]:
    """:func:`output_run` in a folder that exists: lock, stage, commit."""
    with folder_lock(out, command):
        ours = _recorded(out)
        _check_folder(out, ours)
        for old in out.glob(f"{_STAGE}*"):  # left by a killed run: nobody else holds the lock
            shutil.rmtree(old, ignore_errors=True)
        try:
            stage = Path(tempfile.mkdtemp(prefix=_STAGE, dir=out))
        except OSError as exc:
            raise OutputError(f"cannot write into the output folder {out}: {exc.strerror}; "
                              "choose a writable --out folder") from exc
        try:
            yield stage
            _commit(stage, out, ours, command)
        finally:
            shutil.rmtree(stage, ignore_errors=True)


def verify_run(folder: str | Path) -> dict[str, Any] | None:
    """The run manifest of a folder holding the whole of one finished run, else None.

    None when ``run.json`` is missing or unreadable, the commit journal is there (a run was
    interrupted while moving its files), or a listed file is missing, a link, or has
    another sha256 than the one recorded.
    """
    where = Path(folder)
    run = _load(where / RUN_MANIFEST)
    files = run.get("files")
    if run.get("schema") != _SCHEMA or not isinstance(files, dict) \
            or os.path.lexists(where / JOURNAL):
        return None
    for rel, digest in files.items():
        path = where / rel
        try:
            if path.is_symlink() or sha256_file(path) != digest:
                return None
        except OSError:
            return None
    return run
