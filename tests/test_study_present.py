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
    import heartspline.study._idle

    cores = len(present.os.sched_getaffinity(0))
    monkeypatch.setattr(heartspline.study._idle, "idle_cores", lambda: None)  # the load average
    monkeypatch.setattr(present.os, "getloadavg", lambda: (40.0, 40.0, 40.0))
    assert present._workers(8) == 0
    monkeypatch.setattr(present.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    assert present._workers(8) == (min(8, cores) if cores >= 2 else 0)
    assert present._workers(1) == 0
    # what stood idle since the start counts, whatever the load average says
    monkeypatch.setattr(present.os, "getloadavg", lambda: (40.0, 40.0, 40.0))
    monkeypatch.setattr(heartspline.study._idle, "idle_cores", lambda: 64.0)
    assert present._workers(8) == (min(8, cores) if cores >= 2 else 0)
    monkeypatch.setattr(present.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    monkeypatch.setattr(heartspline.study._idle, "idle_cores", lambda: 0.2)  # others use the rest
    assert present._workers(8) == 0


def test_idle_cores_counts_the_idle_time_since_the_start():
    import time

    import heartspline.study._idle as idle

    if idle._START is None:
        pytest.skip("no /proc/stat here")
    time.sleep(0.25)
    lately = idle.idle_cores()
    assert lately is not None and 0.0 <= lately <= (present.os.cpu_count() or 1) + 0.5
    assert idle.idle_cores(min_window_s=1e9) is None


_KILLED_STUDY = """
import sys, time
from pathlib import Path
from heartspline.study import present

present._workers = lambda n: 2
def report_and_wait():
    import os
    Path(sys.argv[1], f"{os.getpid()}.pid").write_text("")
    time.sleep(60)
    return []
present._draw_all([present._Drawing(f"figure {k}", report_and_wait) for k in "AB"], [])
"""


def test_drawing_workers_end_with_a_killed_study(tmp_path):
    """A killed study's workers do not linger (they would hold its folder's lock)."""
    import os
    import signal
    import subprocess
    import sys
    import time

    if "fork" not in multiprocessing.get_all_start_methods():
        pytest.skip("no fork here: the drawings always run in this process")
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_STUDY, str(tmp_path)])
    deadline = time.monotonic() + 60
    while len(list(tmp_path.glob("*.pid"))) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    workers = [int(p.stem) for p in tmp_path.glob("*.pid")]
    assert len(workers) == 2
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)

    def alive(pid: int) -> bool:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        # a zombie until init reaps it counts as gone
        stat = Path(f"/proc/{pid}/stat")
        return not (stat.exists() and stat.read_text().split(") ")[-1].startswith("Z"))

    while any(alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(alive(w) for w in workers)


@pytest.mark.parametrize("enabled", [True, False])
def test_a_drawing_runs_without_collector_passes_and_leaves_the_collector_as_it_was(enabled):
    import gc

    seen = []
    was = gc.isenabled()
    (gc.enable if enabled else gc.disable)()
    try:
        present._draw_one(present._Drawing("figure", lambda: seen.append(gc.isenabled()) or []))
        assert seen == [False] and gc.isenabled() is enabled
    finally:
        (gc.enable if was else gc.disable)()
