"""Typer/click usage errors are one line ``carpus: error: ...`` with exit code 2 (issue 17).

Click's own rendering is a multi-line box (rich) or a usage block; carpus reformats
every usage error of every command family to one line that names the option or
argument and points to the command's ``--help``. The truth is click's own message
text (kept inside the line) and the absence of its box and usage block.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from carpus.cli.main import main

_BOX = ("╭", "╰", "│", "Usage:", "Try '")


@pytest.mark.parametrize(("args", "message"), [
    (["static-opt", "--bogus"], "No such option: --bogus (see 'carpus static-opt --help')"),
    (["nosuchcommand"], "No such command 'nosuchcommand'."),
    (["emg", "calibrate"], "Missing argument 'folder'. (see 'carpus emg calibrate --help')"),
    (["study", "run"], "Missing argument 'definition'."),
    (["tremor", "--duration", "many"], "Invalid value for '--duration'"),
    (["static-opt", "--rate"],
     "Option '--rate' requires an argument. (see 'carpus static-opt --help')"),
    (["static-opt", "--model", "yao2012", "--rate"], "(see 'carpus static-opt --help')"),
    (["emg", "calibrate", "f", "--max-evaluations"],
     "Option '--max-evaluations' requires an argument. (see 'carpus emg calibrate --help')"),
    (["study", "run", "x.toml", "--workers"], "(see 'carpus study run --help')"),
    (["hdemg", "synth", "--units", "3.5"], "Invalid value for '--units'"),
    (["moment-arms", "monsabert2018", "extra", "args"], "Got unexpected extra argument"),
])
def test_usage_errors_are_one_line(args, message, capsys):
    assert main(args) == 2
    cap = capsys.readouterr()
    err = cap.err
    assert err.count("\n") == 1 and err.startswith("carpus: error: "), err
    assert message in err, err
    assert not any(mark in err for mark in _BOX) and "Traceback" not in err
    assert cap.out == ""


def test_usage_error_of_the_console_script_is_one_line(tmp_path):
    """The installed entry point (``python -m carpus``), with a terminal-like wide
    COLUMNS that makes rich draw its box when it is not intercepted."""
    proc = subprocess.run([sys.executable, "-m", "carpus", "static-opt", "--rate"],
                          check=False, capture_output=True, text=True, cwd=tmp_path,
                          env={**os.environ, "COLUMNS": "120",
                               "FORCE_COLOR": "1", "TERM": "xterm-256color"})
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith(
        "carpus: error: Option '--rate' requires an argument."), proc.stderr
    assert not any(mark in proc.stderr for mark in _BOX) and proc.stdout == ""


@pytest.mark.parametrize("group", [[], ["emg"], ["hdemg"], ["study"]])
def test_a_group_without_its_sub_command_prints_help_only(group, capsys):
    """``carpus emg`` (and every group, and ``carpus`` alone): the help on stdout, exit
    code 2, and nothing on stderr (click's rich help leaves an empty message whose
    echo was a stray empty line)."""
    assert main(group) == 2
    cap = capsys.readouterr()
    assert cap.err == "", repr(cap.err)
    assert "Usage:" in cap.out and f"carpus {' '.join(group)}".strip() in cap.out


def test_a_group_without_its_sub_command_from_the_console_script(tmp_path):
    """The same through ``python -m carpus emg`` with a terminal-like environment."""
    proc = subprocess.run([sys.executable, "-m", "carpus", "emg"], check=False, capture_output=True,
                          text=True, cwd=tmp_path,
                          env={**os.environ, "COLUMNS": "120", "FORCE_COLOR": "1",
                               "TERM": "xterm-256color"})
    assert proc.returncode == 2 and proc.stderr == "", repr(proc.stderr)
    assert "calibrate" in proc.stdout
