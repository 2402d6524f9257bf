"""``carpus hdemg`` synth → decompose → score through a fresh Typer app."""

from __future__ import annotations

import json

import numpy as np
import pytest
import typer

from carpus.cli.hdemg import register
from carpus.emg.neural import read_discharges
from carpus.errors import CarpusError
from carpus.io import read_table


def _app():
    app = typer.Typer()

    @app.callback()
    def main() -> None:  # keeps "hdemg" a sub-command
        """test app"""

    register(app)
    return app


def test_synth_decompose_score(tmp_path, capsys):
    app = _app()
    d = tmp_path / "syn"
    app(args=["hdemg", "synth", "-o", str(d), "--duration", "5", "--snr", "20", "--units", "25"],
        standalone_mode=False)
    assert (d / "hdemg.npy").exists() and (d / "hdemg.json").exists()
    assert (d / "truth_discharges.csv").exists()
    out = tmp_path / "dec"
    app(args=["hdemg", "decompose", str(d / "hdemg.npy"), "-o", str(out), "--iterations", "32"],
        standalone_mode=False)
    info = json.loads((out / "decomposition.json").read_text())
    assert info["grids"] == ["CST_FLE", "CST_EXT"] and info["settings"]["iterations"] == 32
    dis = read_discharges(out / "discharges.csv")
    assert sum(dis.n_units(g) for g in dis.groups) >= 4
    cst = read_table(out / "cst.sto")
    assert cst.labels == ("time", "CST_FLE", "CST_EXT") and cst.data.shape[0] == 5 * 2048
    assert (out / "quality.csv").read_text().startswith("grid,unit,n_discharges,sil,pnr_db")
    assert (out / "raster.png").exists() and list(out.glob("muap_*.png"))
    capsys.readouterr()
    app(args=["hdemg", "score", str(out), "--truth", str(d)], standalone_mode=False)
    text = capsys.readouterr().out
    assert "rate of agreement" in text
    rows = (out / "score.csv").read_text().splitlines()
    assert rows[0] == "grid,unit,true_unit,roa,sensitivity,precision,lag_ms"
    roa = np.array([float(r.split(",")[3]) for r in rows[1:]])
    assert roa.size >= 4 and np.all(roa >= 0.9)


def test_empty_result_is_valid(tmp_path, capsys):
    from carpus.emg.hdemg import as_recording, write_hdemg

    noise = np.random.default_rng(0).standard_normal((6144, 64)) * 1e-6
    write_hdemg(as_recording(noise, 2048.0, grids=("CST_FLE",)), tmp_path / "n.npy")
    out = tmp_path / "dec"
    app = _app()
    app(args=["hdemg", "decompose", str(tmp_path / "n.npy"), "-o", str(out), "--iterations",
              "16"], standalone_mode=False)
    captured = capsys.readouterr()
    assert "no motor unit found" in captured.out and "warning" in captured.err
    assert (out / "discharges.csv").read_text().strip() == "group,unit,time_s"
    assert read_table(out / "cst.sto").data[:, 1].sum() == 0
    assert json.loads((out / "decomposition.json").read_text())["n_units"] == {"CST_FLE": 0}


def test_user_errors(tmp_path):
    app = _app()
    with pytest.raises(CarpusError, match="no such file"):
        app(args=["hdemg", "decompose", str(tmp_path / "x.npy"), "-o", str(tmp_path / "o")],
            standalone_mode=False)
    with pytest.raises(CarpusError, match="not a decomposition folder"):
        app(args=["hdemg", "score", str(tmp_path), "--truth", str(tmp_path)],
            standalone_mode=False)
    with pytest.raises(CarpusError, match="duration"):
        app(args=["hdemg", "synth", "-o", str(tmp_path / "s"), "--duration", "0"],
            standalone_mode=False)
    assert not (tmp_path / "o").exists()
