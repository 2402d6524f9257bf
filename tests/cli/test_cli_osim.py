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


def test_convert_keeps_opensim_wraps_and_reads_back_to_the_opensim_rule_model(app, tmp_path):
    """The exported cylinders, read back, are the built-in model with wrap_rule=opensim."""
    out = tmp_path / "monsabert.osim"
    app(args=["convert", "monsabert2018", "--option", "wrap_rule=opensim", "-o", str(out)],
        standalone_mode=False)
    back = read(out)
    want = carpus.load_model("monsabert2018", wrap_rule="opensim")
    q = np.deg2rad([[-60.0, -15.0], [0.0, 0.0], [45.0, 10.0], [70.0, 20.0]])
    got_g, want_g = carpus.path_geometry(back, q), carpus.path_geometry(want, q)
    np.testing.assert_allclose(got_g.length, want_g.length, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_g.moment_arms, want_g.moment_arms, rtol=0, atol=1e-12)


def test_model_options_reach_the_builder_and_bad_ones_name_the_valid_ones(tmp_path):
    from carpus.cli.main import main

    assert main(["inspect", "monsabert2018", "--option", "sigma_max=4e5", "--json"]) == 0
    assert main(["inspect", "monsabert2018", "--option", "wrap_rul=opensim"]) == 2
    assert main(["inspect", "monsabert2018", "--option", "novalue"]) == 2


def test_parse_model_options_types():
    from carpus.cli.parsing import parse_model_options

    got = parse_model_options(["a=1", "b=2.5", "c=true", "d=x", "e=1,2,3", "f=flexion,deviation"])
    assert got == {"a": 1, "b": 2.5, "c": True, "d": "x", "e": (1, 2, 3), "f": ("flexion", "deviation")}
    with pytest.raises(CarpusError, match="given twice"):
        parse_model_options(["a=1", "a=2"])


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


def test_export_check_measures_the_file_against_both_wrap_rules(tmp_path):
    from carpus.cli.osim import export_check

    got = export_check(tmp_path / "m.osim", with_opensim=False)
    assert got["file_vs_wrap_rule_opensim"]["length_m"] <= 1e-12
    assert got["file_vs_wrap_rule_opensim"]["moment_arm_m"] <= 1e-12
    assert got["file_vs_paper_wrap_rule"]["length_m"] > 1e-3  # OpenSim's rules are not the paper's
    assert got["opensim_vs_carpus"] is None


def test_export_check_in_opensim(tmp_path, monkeypatch):
    pytest.importorskip("opensim")
    from carpus.cli.osim import export_check

    monkeypatch.chdir(tmp_path)
    got = export_check(tmp_path / "m.osim")
    assert got["opensim_vs_carpus"]["length_m"] <= 1e-9
    assert got["opensim_vs_carpus"]["moment_arm_m"] <= 1e-9
    assert not (tmp_path / "opensim.log").exists()


def test_convert_to_mjcf(app, tmp_path, capsys):
    """--mjcf writes what MuJoCo loads; what MJCF cannot say is a one-line error (exit 2)."""
    from carpus.cli.main import main
    from carpus.io.mjcf_write import mujoco_path_geometry

    assert main(["convert", "monsabert2018", "--mjcf", "--cylinders", "_nope", "-o", str(tmp_path / "m.xml")]) == 2
    assert "'_nope' matches 0 of the candidates" in capsys.readouterr().err
    assert not (tmp_path / "m.xml").exists()
    from carpus.io.osim_write import write_osim
    from carpus.models.variants import with_cylinders

    bare = with_cylinders(model_spec("monsabert2018"), None)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        write_osim(bare, tmp_path / "bare.osim")
    out = tmp_path / "bare.xml"
    app(args=["convert", str(tmp_path / "bare.osim"), "--mjcf", "-o", str(out)], standalone_mode=False)
    pytest.importorskip("mujoco")
    model = read(tmp_path / "bare.osim")
    q = np.deg2rad([[30.0, 10.0], [-50.0, -15.0]])
    lengths, arms = mujoco_path_geometry(out.read_bytes(), model, q)
    np.testing.assert_allclose(lengths, carpus.length(model, q), rtol=0, atol=1e-12)


def test_convert_monsabert_to_mjcf_keeps_one_cylinder_per_piece(tmp_path, capsys):
    """Default --cylinders first (C_flex): MuJoCo's lengths are carpus's C_flex model's (1e-12 m)."""
    from carpus.cli.main import main
    from carpus.io.mjcf_write import mujoco_path_geometry
    from carpus.models.variants import with_cylinders

    for choice, suffix in (("first", "_flex"), ("_ext", "_ext")):
        out = tmp_path / f"m{suffix}.xml"
        assert main(["convert", "monsabert2018", "--mjcf", "--cylinders", choice, "-o", str(out)]) == 0
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "7 muscles (FCU, FCR, PL, ECU, ECRL, ECRB, APL)" in err
        pytest.importorskip("mujoco")
        model = carpus.compile(with_cylinders(model_spec("monsabert2018"), suffix))
        q = np.deg2rad([[30.0, 10.0], [-50.0, -15.0], [60.0, 0.0]])
        lengths, _ = mujoco_path_geometry(out.read_bytes(), model, q)
        np.testing.assert_allclose(lengths, carpus.length(model, q), rtol=0, atol=1e-12)


def test_convert_osim_files_to_mjcf(tmp_path, capsys, opensim_dir):
    """arm26.osim (no couplers) is written with its wrap cylinders approximated; wrist.osim's
    couplers are a one-line error naming them (exit 2), nothing written."""
    from carpus.cli.main import main

    out = tmp_path / "arm26.xml"
    assert main(["convert", str(opensim_dir / "arm26.osim"), "--mjcf", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert "approximation" in err and "WrapEllipsoid TRIlonghh" in err
    mujoco = pytest.importorskip("mujoco")
    mm = mujoco.MjModel.from_xml_path(str(out))
    assert mm.ntendon == 6 and mm.njnt == 2
    assert main(["convert", str(opensim_dir / "arm26.osim"), "--mjcf", "--osim-wraps", "error",
                 "-o", str(tmp_path / "no.xml")]) == 2
    assert "TRIlongglen" in capsys.readouterr().err
    assert main(["convert", str(opensim_dir / "wrist.osim"), "--mjcf", "-o", str(tmp_path / "w.xml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "couplers (rotaxis_auxprfem_r3" in err
    assert not (tmp_path / "w.xml").exists() and not (tmp_path / "no.xml").exists()
