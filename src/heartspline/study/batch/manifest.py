"""A batch manifest: one CSV row per study, validated up front into :class:`StudySpec` s.

Columns: ``id`` (names the folder: letters, digits, ``.``, ``_``, ``-``), ``input`` (a fit
study, or a cine series for ``ef``), or ``ed_input`` and ``es_input`` (an ``ef`` study),
optional ``command`` (``fit`` or ``ef``; ``ef`` when ``ed_input`` is given), and any
:class:`~heartspline.study.options.FitOptions` field as a column (``model``, ``n_ctrl`` as
``"16,12"``, ``16x12`` or ``16 12``, ``figures`` as true/false, ...). An empty cell keeps
the default. Relative paths are taken from the manifest's folder. Every problem is listed
in one :class:`~heartspline.errors.InputError` and nothing runs.
"""

from __future__ import annotations

import csv
import difflib
import io
import os
import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from heartspline.errors import InputError
from heartspline.study.options import (
    FitOptions,
    check_options,
    describe_type,
    option_types,
    parse_option,
)

__all__ = ["COMMANDS", "ROLES", "StudySpec", "read_manifest"]

ROLES = ("input", "ed_input", "es_input")
COMMANDS = ("fit", "ef")
_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}\Z")


@dataclass(frozen=True)
class StudySpec:
    """One validated manifest row.

    Attributes
    ----------
    id : str
        Study id, the name of its folder ``studies/<id>``.
    command : {"fit", "ef"}
        :func:`~heartspline.study.run_fit` or :func:`~heartspline.study.run_ef`.
    inputs : mapping of str to str
        ``{"input": path}`` or ``{"ed_input": ..., "es_input": ...}``; absolute paths.
    options : FitOptions
        The defaults given to :func:`read_manifest` with the row's option cells applied.
    line : int
        Line of the manifest the row came from (for messages).
    """

    id: str
    command: str
    inputs: Mapping[str, str]
    options: FitOptions
    line: int


def _row_spec(cells: dict[str, str], line: int, base_dir: Path, base: FitOptions,
              hints: dict[str, Any], problems: list[str]) -> StudySpec | None:
    """Validate one manifest row; append its problems and return None if there are any."""
    n_before = len(problems)
    sid = cells.get("id", "")
    where = f"line {line}" + (f" ({sid})" if sid else "")
    if not sid:
        problems.append(f"line {line}: the id is empty; give every study an id")
    elif not _ID.match(sid):
        problems.append(f"{where}: id {sid!r} may hold only letters, digits, '.', '_' and "
                        "'-', must not start with '.' and may be at most 100 characters long "
                        "(it names the folder studies/<id>)")
    roles = {r: cells[r] for r in ROLES if cells.get(r)}
    command = cells.get("command") or ("ef" if "ed_input" in roles else "fit")
    if command not in COMMANDS:
        problems.append(f"{where}: command {command!r} is not one of {list(COMMANDS)}")
    elif command == "fit" and set(roles) != {"input"}:
        problems.append(f"{where}: a fit study needs an input and no ed_input/es_input; found "
                        f"{sorted(roles) or 'no input'}")
    elif command == "ef" and set(roles) not in ({"ed_input", "es_input"}, {"input"}):
        problems.append(f"{where}: an ef study needs ed_input and es_input, or one cine "
                        f"input; found {sorted(roles) or 'no input'}")
    inputs: dict[str, str] = {}
    for role, text in roles.items():
        path = Path(os.path.abspath(base_dir / Path(text).expanduser()))
        if not path.exists():
            problems.append(f"{where}: {role} {path} does not exist; check the path (relative "
                            "paths are taken from the manifest's folder)")
        inputs[role] = str(path)
    changes: dict[str, Any] = {}
    for name, hint in hints.items():
        if cells.get(name):
            try:
                changes[name] = parse_option(cells[name], hint)
            except ValueError:
                problems.append(f"{where}: {name}={cells[name]!r} is not {describe_type(hint)}")
    if len(problems) > n_before:
        return None
    options = replace(base, **changes)
    problems.extend(f"{where}: {p}" for p in check_options(options))
    if len(problems) > n_before:
        return None
    return StudySpec(sid, command, inputs, options, line)


def read_manifest(manifest: str | Path, options: FitOptions | None = None) -> list[StudySpec]:
    """Read and validate a batch manifest; every problem is reported at once.

    Parameters
    ----------
    manifest : str or Path
        CSV file with a header row (UTF-8, an Excel BOM is fine). Columns: ``id``,
        ``input`` or ``ed_input`` + ``es_input``, optional ``command``, and any
        :class:`~heartspline.study.options.FitOptions` field. Empty cells keep the default;
        blank rows are skipped; relative paths are taken from the manifest's folder.
    options : FitOptions, optional
        Defaults of every study (``FitOptions()`` if None); the row's cells override them.

    Returns
    -------
    list of StudySpec
        In manifest order.

    Raises
    ------
    InputError
        The manifest cannot be read, or has unknown or repeated columns, no ``id`` column,
        empty, malformed or repeated ids, unknown commands, missing or non-existent
        inputs, or option cells that do not parse. The message lists every problem with
        its line.
    """
    path = Path(manifest)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"the manifest {path} does not exist; give a CSV file with one row "
                         "per study (columns id, input, ...)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read the manifest {path} as UTF-8 text: {exc}") from None
    hints = option_types()
    known = [*ROLES, "id", "command", *hints]
    reader = csv.reader(io.StringIO(text))
    header = [h.strip() for h in next(reader, [])]
    problems: list[str] = []
    for h in sorted(set(header) - set(known)):
        near = difflib.get_close_matches(h, known, n=1)
        problems.append(f"unknown column {h!r}" + (f" (did you mean {near[0]!r}?)" if near
                                                    else f"; known columns: {known}"))
    problems += [f"column {h!r} appears {header.count(h)} times"
                 for h in sorted({h for h in header if header.count(h) > 1})]
    if "id" not in header:
        problems.append("the manifest has no 'id' column")
    base = options or FitOptions()
    specs: list[StudySpec] = []
    lines_of: dict[str, list[int]] = {}
    for cells_list in reader:
        line = reader.line_num
        if not any(c.strip() for c in cells_list):
            continue
        if len(cells_list) > len(header):
            problems.append(f"line {line}: {len(cells_list)} cells but the header has "
                            f"{len(header)} columns (quote cells holding commas: \"16,12\")")
            continue
        cells = {h: c.strip() for h, c in zip(header, cells_list, strict=False)}
        if cells.get("id"):
            lines_of.setdefault(cells["id"], []).append(line)
        spec = _row_spec(cells, line, path.parent, base, hints, problems)
        if spec is not None:
            specs.append(spec)
    problems += [f"id {sid!r} appears on lines {', '.join(map(str, lines))}; ids name the "
                 "output folders and must be unique" for sid, lines in lines_of.items()
                 if len(lines) > 1]
    if not lines_of and not problems:
        problems.append("the manifest holds no studies")
    if problems:
        listing = "\n  - ".join(problems)
        raise InputError(f"the manifest {path} has {len(problems)} problem(s); nothing was "
                         f"run:\n  - {listing}")
    return specs
