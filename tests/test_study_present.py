"""The study's drawings in parallel processes: the files and warnings of the serial order."""

from __future__ import annotations

import multiprocessing
from pathlib import Path

import pytest

from heartspline.study import present


def _drawings(tmp_path: Path) -> list[present._Drawing]:
    def write(name: str) -> list[Path]:
        path = tmp_path / name
        path.write_text(name)
        return [path]

    def fail() -> list[Path]:
        raise ValueError("no such slice")

    return [present._Drawing("figure A", lambda: write("a.png"), 0.1),
            present._Drawing("figure B", fail, 5.0),
            present._Drawing("figure C", lambda: write("c.png") + write("c.svg"), 9.0)]


@pytest.mark.parametrize("parallel", [True, False])
def test_files_and_warnings_keep_the_order_of_the_drawings(tmp_path, monkeypatch, parallel):
    if parallel and "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork here: the drawings always run in this process")
    monkeypatch.setattr(present, "_workers", lambda n: 2 if parallel else 0)
    warnings = ["earlier"]
    figs = present._draw_all(_drawings(tmp_path), warnings)
    assert figs == [tmp_path / "a.png", tmp_path / "c.png", tmp_path / "c.svg"]
    assert [p.read_text() for p in figs] == ["a.png", "c.png", "c.svg"]
    assert warnings[0] == "earlier" and len(warnings) == 2
    assert warnings[1].startswith("figure B failed and was skipped (no such slice)")
    assert present._PENDING == []


def test_a_busy_machine_draws_in_this_process(monkeypatch):
    monkeypatch.setattr(present.os, "getloadavg", lambda: (40.0, 40.0, 40.0))
    assert present._workers(8) == 0
    monkeypatch.setattr(present.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    cores = len(present.os.sched_getaffinity(0))
    assert present._workers(8) == (min(8, cores) if cores >= 2 else 0)
    assert present._workers(1) == 0
