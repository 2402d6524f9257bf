"""Every command module registers its commands; a module that fails to import is an error."""

from __future__ import annotations

import importlib
import sys

import pytest
import typer

cli_main = importlib.import_module("carpus.cli.main")


def test_every_command_module_registers_commands():
    names = {c.name for c in cli_main.app.registered_commands}
    names |= {g.name for g in cli_main.app.registered_groups}
    for expected in ("static-opt", "tremor", "simulate", "emg", "hdemg", "study", "view",
                     "report", "convert"):
        assert expected in names, expected
    for module in cli_main.COMMAND_MODULES:
        assert callable(importlib.import_module(f"carpus.cli.{module}").register)


def test_a_broken_command_module_is_not_dropped_silently(monkeypatch):
    monkeypatch.setattr(cli_main, "app", typer.Typer())  # a scratch app, not the real one
    monkeypatch.setitem(sys.modules, "carpus.cli.view", None)  # import fails
    with pytest.raises(ImportError):
        cli_main._register_workflows()


def test_version_names_carpus_and_its_numerical_dependencies(capsys):
    from importlib import metadata

    assert cli_main.main(["--version"]) == 0
    out = capsys.readouterr().out.splitlines()
    import carpus

    assert out[0] == f"carpus {carpus.__version__}"
    assert f"  numpy {metadata.version('numpy')}" in out
    assert any(line.startswith("  scipy ") for line in out)


def test_a_broken_command_module_makes_carpus_help_fail_loudly():
    """``carpus --help`` in a fresh interpreter where one command module cannot be
    imported: a non-zero exit and a message naming the module, not a shorter help."""
    import subprocess

    code = ("import sys; sys.modules['carpus.cli.view'] = None; sys.argv = ['carpus', '--help']; "
            "from carpus.cli.main import run; run()")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode != 0
    assert "the command module carpus.cli.view failed to import" in out.stderr
    assert "Usage" not in out.stdout


def test_the_commands_are_listed_in_the_order_of_the_table():
    names = [c.name for c in cli_main.app.registered_commands]
    assert names[:5] == ["models", "inspect", "curves", "moment-arms", "demo"]
