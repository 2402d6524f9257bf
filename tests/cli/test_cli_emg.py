"""``carpus emg`` synth → calibrate → predict through a fresh Typer app."""

from __future__ import annotations

import json

import pytest
import typer

from carpus.cli.emg import register
from carpus.errors import CarpusError


def _app():
    app = typer.Typer()

    @app.callback()
    def main() -> None:  # keeps "emg" a sub-command
        """test app"""

    register(app)
    return app


def test_synth_calibrate_predict(tmp_path):
    app = _app()
    d = tmp_path / "subj"
    app(args=["emg", "synth", "-o", str(d), "--n-trials", "3", "--cycles", "3"],
        standalone_mode=False)
    assert (d / "subject.json").exists() and (d / "trial1_discharges.csv").exists()
    params = tmp_path / "p.json"
    app(args=["emg", "calibrate", str(d), "--trials", "2,3", "-o", str(params)],
        standalone_mode=False)
    info = json.loads(params.read_text())
    assert info["calibration"]["objective"] < info["calibration"]["initial_objective"]
    out = tmp_path / "pred"
    app(args=["emg", "predict", str(d), "--params", str(params), "-o", str(out)],
        standalone_mode=False)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["participant_average"]["r_mean"] > 0.95
    assert (out / "trial1_estimation.sto").exists() and (out / "trial1_cycles.png").exists()


def test_user_errors(tmp_path):
    app = _app()
    with pytest.raises(CarpusError, match="no subject.json"):
        app(args=["emg", "calibrate", str(tmp_path), "--trials", "1,2", "-o",
                  str(tmp_path / "p.json")], standalone_mode=False)
    d = tmp_path / "s"
    app(args=["emg", "synth", "-o", str(d), "--n-trials", "2", "--cycles", "2"],
        standalone_mode=False)
    with pytest.raises(CarpusError, match="unknown trial '9'"):
        app(args=["emg", "calibrate", str(d), "--trials", "9", "-o", str(tmp_path / "p.json")],
            standalone_mode=False)
    with pytest.raises(CarpusError, match="--optimizer"):
        app(args=["emg", "calibrate", str(d), "--trials", "1", "--optimizer", "x", "-o",
                  str(tmp_path / "p.json")], standalone_mode=False)
    assert not (tmp_path / "p.json").exists()


def test_demo_part(demo_run):
    out, lines = demo_run  # the whole demo, run once per session, holds this part
    assert any("emg" in line and "summary.json" in line for line in lines)
    assert (out / "emg" / "params.json").exists()
