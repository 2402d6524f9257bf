"""``carpus curves``, ``moment-arms`` and ``view`` write their pair of files (CSV or HTML,
and a PNG) as one set (issue 17, :func:`carpus.io.atomic.output_files`).

The truth is the previous run's bytes: a failure while the second file is being
written (injected after it has written part of its file) leaves the previous pair
byte for byte, or nothing when there was none, and no temporary behind; the next
run replaces both.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

import carpus.io
import carpus.plot.viewer
from carpus.cli.main import main


def _half_written():
    """A writer of the second file that writes part of it, then fails as a full disk."""

    def failing(_fig_or_model, path, *args, **kwargs):
        with open(path, "wb") as f:
            f.write(b"\x89PNG half")
        raise carpus.errors.CarpusError(f"cannot write {path}: disk full")

    return failing


def _files(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


CASES = {
    "curves": (["curves", "thelen2003"], "curves.csv", "curves.png", carpus.io, "save_figure"),
    "moment-arms": (["moment-arms", "monsabert2018", "--range", "-10:10:10"], "ma.csv", "ma.png",
                    carpus.io, "save_figure"),
    "view": (["view", "monsabert2018", "--steps", "3"], "m.html", "m.png", carpus.plot.viewer,
             "model_png"),
}


def _argv(name, folder, first, second):
    args, *_ = CASES[name]
    if name == "view":
        return [*args, "-o", str(folder / first), "--png", str(folder / second)]
    return [*args, "-o", str(folder / first)]


@pytest.mark.parametrize("name", list(CASES))
def test_a_failure_in_the_second_file_leaves_the_previous_pair(name, tmp_path, capsys,
                                                              monkeypatch):
    _, first, second, module, writer = CASES[name]
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "notes.txt").write_text("the user's")
    # no previous pair: the failure leaves nothing
    real = getattr(module, writer)
    monkeypatch.setattr(module, writer, _half_written())
    assert main(_argv(name, folder, first, second)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "disk full" in err, err
    assert _files(folder) == {"notes.txt": b"the user's"}
    # a complete pair, then a failing rerun: the previous pair byte for byte
    monkeypatch.setattr(module, writer, real)
    assert main(_argv(name, folder, first, second)) == 0
    before = _files(folder)
    assert set(before) == {"notes.txt", first, second} and len(before[second]) > 10_000
    monkeypatch.setattr(module, writer, _half_written())
    assert main(_argv(name, folder, first, second)) == 2
    assert "disk full" in capsys.readouterr().err
    assert _files(folder) == before
    assert not [p for p in tmp_path.rglob(".*")]


def test_stale_staging_of_a_killed_run_is_removed(tmp_path):
    """A staging folder named after a process that is gone (a killed run) is removed by
    the next run; one of a live process is left alone."""
    proc = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], check=True,
                          capture_output=True, text=True)
    dead = int(proc.stdout)
    stale = tmp_path / f".ma.png.carpus-new-{dead}-0123456789ab.tmp"
    live = tmp_path / f".ma.csv.carpus-new-{os.getpid()}-0123456789ab.tmp"
    for folder in (stale, live):
        folder.mkdir()
        (folder / folder.name.split(".carpus")[0][1:]).write_bytes(b"half")
    assert main(["moment-arms", "monsabert2018", "--range", "-10:10:10", "-o",
                 str(tmp_path / "ma.csv")]) == 0
    assert not stale.exists() and live.is_dir()
    assert (tmp_path / "ma.csv").is_file() and (tmp_path / "ma.png").is_file()


_KILLED = """
import sys, time
import carpus.io
real = carpus.io.save_figure
def slow(fig, path, *args, **kwargs):
    out = real(fig, path, *args, **kwargs)
    print("png written", flush=True)
    time.sleep(60)
    return out
carpus.io.save_figure = slow
from carpus.cli.main import main
sys.exit(main(["moment-arms", "monsabert2018", "--range", "-20:20:10", "-o", sys.argv[1]]))
"""


def test_sigkill_after_both_files_are_written_leaves_the_previous_pair(tmp_path):
    """``carpus moment-arms`` SIGKILLed after it has written both files of a rerun (CSV
    and PNG, not yet moved into place): the previous pair, byte for byte; the next run
    removes the staging folders and writes the new pair."""
    import signal

    csv = tmp_path / "ma.csv"
    assert main(["moment-arms", "monsabert2018", "--range", "-10:10:10", "-o", str(csv)]) == 0
    before = _files(tmp_path)
    proc = subprocess.Popen([sys.executable, "-c", _KILLED, str(csv)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.strip() == "png written", proc.stderr.read()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate()
    stale = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("."))
    assert [s.split(".carpus-new-")[0] for s in stale] == [".ma.csv", ".ma.png"], stale
    assert {k: v for k, v in _files(tmp_path).items() if not k.startswith(".")} == before
    assert main(["moment-arms", "monsabert2018", "--range", "-20:20:10", "-o", str(csv)]) == 0
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert len(csv.read_text().splitlines()) > len(before["ma.csv"].decode().splitlines())
