"""``carpus convert`` and ``carpus scale`` on a fresh Typer app."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import typer

import carpus
from carpus.cli.osim import parse_factors, register
from carpus.errors import CarpusError
from carpus.io.osim import OsimWarning, read_osim
from carpus.models import model_spec
from carpus.models.scaling import scale


@pytest.fixture
def app() -> typer.Typer:
    a = typer.Typer()
    register(a)
    return a


def read(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", OsimWarning)
        return carpus.compile(read_osim(path))


def test_convert_writes_what_it_says(app, tmp_path, capsys):
    out = tmp_path / "monsabert.osim"
    app(args=["convert", "monsabert2018", "-o", str(out)], standalone_mode=False)
    captured = capsys.readouterr()
    assert f"wrote {out}" in captured.out
    assert "carpus: warning:" in captured.err and "WrapCylinder" in captured.err
    model = read(out)
    assert model.muscle_names == carpus.load_model("monsabert2018").muscle_names


def test_scale_matches_the_library(app, tmp_path, capsys):
    out = tmp_path / "scaled.osim"
    app(args=["scale", "monsabert2018", "--factor", "hand=0.95", "--factor", "forearm=1,1.02,1",
              "-o", str(out)], standalone_mode=False)
    assert f"wrote {out}" in capsys.readouterr().out
    got = read(out)
    want = carpus.compile(scale(model_spec("monsabert2018"), {"hand": 0.95, "forearm": (1, 1.02, 1)}))
    np.testing.assert_allclose(got.optimal_fiber_length, want.optimal_fiber_length, rtol=1e-14)
    np.testing.assert_allclose(got.tendon_slack_length, want.tendon_slack_length, rtol=1e-14)


def test_scale_an_osim_path(app, opensim_dir, tmp_path):
    out = tmp_path / "wrist_scaled.osim"
    app(args=["scale", str(opensim_dir / "wrist.osim"), "-f", "radius=1.03", "-o", str(out)],
        standalone_mode=False)
    assert read(out).n_muscles == 25


@pytest.mark.parametrize(("args", "message"), [
    (["scale", "monsabert2018", "--factor", "femur=1.1", "-o", "x.osim"], "unknown segment 'femur'"),
    (["scale", "monsabert2018", "--factor", "hand=-1", "-o", "x.osim"], "segment 'hand' must be finite and > 0"),
    (["scale", "monsabert2018", "--factor", "hand", "-o", "x.osim"], "expected SEGMENT=FACTOR"),
    (["scale", "monsabert2018", "--factor", "hand=1,2", "-o", "x.osim"], "one factor or three"),
    (["scale", "monsabert2018", "--factor", "hand=a", "-o", "x.osim"], "factors must be numbers"),
    (["scale", "monsabert2018", "-f", "hand=1", "-f", "hand=1.1", "-o", "x.osim"], "given twice"),
    (["convert", "monsabert2018", "-o", "x.txt"], "expected an .osim file name"),
    (["convert", "no_such_model", "-o", "x.osim"], "unknown model 'no_such_model'"),
    (["convert", "monsabert2018", "-o", "missing/x.osim"], "does not exist"),
])
def test_user_errors_are_carpus_errors(app, tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(CarpusError, match=message):
        app(args=args, standalone_mode=False)
    assert not list(tmp_path.iterdir())


def test_parse_factors():
    assert parse_factors(["hand=0.95", "radius=1,1.02,1"]) == {"hand": 0.95, "radius": (1.0, 1.02, 1.0)}


def test_the_main_cli_exits_2_on_a_user_error(tmp_path, capsys):
    from carpus.cli.main import main

    assert main(["scale", "monsabert2018", "-f", "femur=2", "-o", str(tmp_path / "x.osim")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("carpus: error:") and len(err.strip().splitlines()) == 1
