"""``carpus study run|status|report``: files written, resume, one-line user errors."""

from __future__ import annotations

import json

import pytest
import typer

from carpus.cli.study import register
from carpus.errors import CarpusError

TOML = """
[study]
name = "cli-tiny"
workflow = "static-opt"
samples = 6
seed = 5
chunk_size = 3

[settings]
rate = 5.0

[parameters]
"pcsa.FCU" = { dist = "uniform", low = 5e-4, high = 9e-4 }
"moment_arm_scale.ECU" = { dist = "uniform", low = 0.9, high = 1.1 }
"""


@pytest.fixture(scope="module")
def app() -> typer.Typer:
    a = typer.Typer(pretty_exceptions_enable=False)
    register(a)

    @a.command("noop")
    def _noop() -> None:  # a second command keeps "study" a sub-command
        pass

    return a


def _run(app, *args):
    return app(args=["study", *args], standalone_mode=False)


def test_run_status_report(app, tmp_path, capsys):
    toml = tmp_path / "s.toml"
    toml.write_text(TOML)
    out = tmp_path / "out"
    _run(app, "run", str(toml), "-o", str(out), "--workers", "1")
    assert sorted(p.name for p in (out / "chunks").iterdir()) == ["chunk-000000.parquet",
                                                                  "chunk-000001.parquet"]
    assert (out / "study.toml").read_text() == TOML
    _run(app, "run", str(toml), "-o", str(out), "--workers", "1")
    assert "already complete" in capsys.readouterr().out
    _run(app, "status", str(out))
    assert "complete" in capsys.readouterr().out
    _run(app, "report", str(out))
    rep = json.loads((out / "report" / "report.json").read_text())
    assert rep["n_samples"] == 6 and rep["sensitivity_method"] == "prcc"
    assert set(rep["sensitivity"]["peak_force_N.FCU"]["prcc"]) == {"pcsa.FCU", "moment_arm_scale.ECU"}
    assert (out / "report" / "histograms.png").stat().st_size > 0
    assert (out / "report" / "tornado_peak_force_N.FCU.png").exists()


def test_user_errors(app, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(TOML.replace("pcsa.FCU", "pcsa.NOPE"))
    with pytest.raises(CarpusError, match="unknown parameter path"):
        _run(app, "run", str(bad), "-o", str(tmp_path / "o"))
    with pytest.raises(CarpusError, match="not a study folder"):
        _run(app, "status", str(tmp_path))
    with pytest.raises(CarpusError, match="not both"):
        good = tmp_path / "good.toml"
        good.write_text(TOML)
        _run(app, "run", str(good), "-o", str(tmp_path / "o2"), "--scheduler", "tcp://127.0.0.1:9",
             "--dask-local")


def test_main_cli_exit_code(tmp_path, capsys):
    from carpus.cli.main import main

    assert main(["study", "status", str(tmp_path)]) == 2
    assert "not a study folder" in capsys.readouterr().err
