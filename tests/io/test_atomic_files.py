"""carpus.io.atomic file writes: a killed writer's temporary file is cleaned up.

The truth is the file system after a real SIGKILL: a forked child is killed inside
:func:`~carpus.io.atomic.atomic_path`, mid-write; the destination keeps its previous
bytes, and the next write of the same destination removes the dead writer's
temporary file, but not a live writer's nor another destination's."""

from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

from carpus.io.atomic import atomic_path, atomic_write_text, output_folder, stale_temporaries

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="forks a writer")


def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def _killed_mid_write(target) -> int:
    """Fork a writer, SIGKILL it while it writes ``target``; its PID."""
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: no pytest, no cleanup, just the write
        try:
            os.close(r)
            with atomic_path(target) as tmp:
                tmp.write_bytes(b"half a new fi")
                os.write(w, b"x")
                time.sleep(60)
        finally:
            os._exit(1)
    os.close(w)
    assert os.read(r, 1) == b"x"
    os.close(r)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    return pid


def test_killed_writer_leaves_the_old_file_and_its_temporary_is_removed_next_time(tmp_path):
    target = tmp_path / "out.csv"
    target.write_text("old")
    pid = _killed_mid_write(target)
    left = [p.name for p in tmp_path.iterdir() if p.name != "out.csv"]
    assert len(left) == 1 and left[0].startswith(f".out.csv.{pid}.") and left[0].endswith(".tmp")
    assert target.read_text() == "old"
    assert stale_temporaries(target) == [tmp_path / left[0]]

    live = tmp_path / f".out.csv.{os.getppid()}.0123456789ab.tmp"  # a live writer's
    other = tmp_path / f".other.csv.{_dead_pid()}.0123456789ab.tmp"  # another file's
    old_style = tmp_path / ".out.csv.0123456789ab.tmp"  # no PID: cannot be judged
    for p in (live, other, old_style):
        p.write_text("x")
    atomic_write_text(target, "new")
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["out.csv", live.name, other.name, old_style.name])


def test_output_folder_drops_dead_writers_temporaries_of_the_old_set(tmp_path):
    """A temporary file in an existing output folder (an older carpus wrote in place)
    is carpus's, not the user's: it is not carried over into the new set."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / f".a.txt.{_dead_pid()}.0123456789ab.tmp").write_text("half")
    with output_folder(out, ("a.txt",)) as stage:
        (stage / "a.txt").write_text("a")
    assert sorted(p.name for p in out.iterdir()) == ["a.txt", "notes.txt"]
