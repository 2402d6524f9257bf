"""carpus.cli.progress: the one progress helper of the CLI (stderr only; plain lines
when stderr is not a terminal; never wrapping a piped stdout)."""

from __future__ import annotations

import io
import os
import pty
import subprocess
import sys
import textwrap

import pytest

from carpus.cli import progress as P


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture
def clock(monkeypatch):
    c = _Clock()
    monkeypatch.setattr(P.time, "perf_counter", c)
    return c


def test_plain_lines_every_interval_or_ten_percent(clock):
    err = io.StringIO()
    with P.progress_reporter("study s", unit="chunks", stream=err) as bar:
        assert not bar.live  # a StringIO is not a terminal
        for k in range(1, 101):
            clock.t = 0.1 * k  # 10 s for 100 chunks
            bar(k, 100, {"samples": 4 * k})
    lines = err.getvalue().splitlines()
    # quiet for the first 5 s (50 chunks), then one line per 10 % step: 60..100 %, then "done"
    assert lines[0] == "carpus: study s: 50/100 chunks (50 %), samples 200, 5.0 s"
    assert [ln.split(": ")[2].split(" ")[0] for ln in lines[:-1]] == \
        ["50/100", "60/100", "70/100", "80/100", "90/100", "100/100"]
    assert lines[-1] == "carpus: study s: 100/100 chunks (100 %) done in 10.0 s"
    assert all(ln.startswith("carpus: ") for ln in lines)


def test_plain_lines_at_most_one_per_interval_between_steps(clock):
    err = io.StringIO()
    with P.progress_reporter("run", stream=err, quiet_s=0.0, interval_s=5.0) as bar:
        for k in range(1, 1001):  # 0.1 % per second: the 10 % steps are 100 s apart
            clock.t = float(k)
            bar(k, 100_000, {})
    lines = err.getvalue().splitlines()
    assert len(lines) == 200 + 1  # one every 5 s over 1000 s, and the last line


def test_quick_run_prints_nothing(clock):
    err = io.StringIO()
    with P.progress_reporter("quick", stream=err) as bar:
        for k in range(10):
            clock.t = 0.01 * k
            bar(k + 1, 10, {"t": 0.1})
    assert err.getvalue() == ""


def test_disabled_reporter_never_draws(clock):
    err = io.StringIO()
    with P.progress_reporter("off", stream=err, enabled=False) as bar:
        clock.t = 1e6
        bar(1, 2, {})
    assert err.getvalue() == ""


def test_format_info():
    assert P.format_info({"found": 12, "t": 0.41234, "best": float("nan"), "x": 1}) == \
        "found 12, t 0.412, best nan"


def test_note(capsys):
    P.note("compiling the numba kernels")
    c = capsys.readouterr()
    assert c.out == "" and c.err == "carpus: compiling the numba kernels\n"


_SCRIPT = textwrap.dedent("""
    import sys, time
    from carpus.cli.progress import progress_reporter
    before = sys.stdout
    with progress_reporter("demo", unit="items") as bar:
        assert bar.live, "stderr is a terminal"
        assert sys.stdout is before, "a piped stdout must not be wrapped"
        for k in range(5):
            bar(k + 1, 5, {"k": k})
            print("row", k)
            time.sleep(0.02)
        bar.print("a note above the bar")
    print("end")
""")


def test_terminal_bar_on_stderr_piped_stdout_untouched():
    """stderr a pseudo-terminal, stdout a pipe: the bar draws on the terminal only;
    stdout carries exactly what the program printed."""
    master, slave = pty.openpty()
    try:
        proc = subprocess.run([sys.executable, "-c", _SCRIPT], stdout=subprocess.PIPE,
                              stderr=slave, timeout=60, env={**os.environ, "TERM": "xterm"},
                              check=False)
        os.close(slave)
        slave = -1
        chunks = []
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:
                break
            if not data:
                break
            chunks.append(data)
    finally:
        if slave >= 0:
            os.close(slave)
        os.close(master)
    terminal = b"".join(chunks).decode("utf-8", "replace")
    assert proc.returncode == 0, terminal
    assert proc.stdout.decode() == "".join(f"row {k}\n" for k in range(5)) + "end\n"
    assert "carpus: a note above the bar" in terminal
    assert "demo" in terminal  # the bar was drawn on the terminal


def test_compile_notice_only_for_a_slow_block(capsys):
    import time

    with P.compile_notice(after_s=0.05):
        pass
    time.sleep(0.1)
    assert capsys.readouterr().err == ""
    with P.compile_notice(after_s=0.05):
        time.sleep(0.3)
    assert capsys.readouterr().err == \
        "carpus: compiling the numba kernels (first run only; cached afterwards)\n"
