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
    # 10 iterations per start (the default runs to convergence): the objective falls and
    # the held-out R passes 0.95 all the same (measured: objective 0.126 -> 0.005, R 0.9999)
    app(args=["emg", "calibrate", str(d), "--trials", "2,3", "-o", str(params),
              "--max-evaluations", "10"], standalone_mode=False)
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


def _strict(path):
    def fail(token):
        raise AssertionError(f"{path}: non-strict JSON token {token}")

    return json.loads(path.read_text(), parse_constant=fail)


def test_issue_nan_reproduction_gives_exclusions_and_strict_json(tmp_path, capsys):
    """The issue's sequence (synth 5 trials of 2 cycles, calibrate on 4,5, predict): trials
    with no complete cycle are excluded with a reason and no cycle figure; the average
    holds only held-out trials; every JSON written parses strictly. (--max-evaluations 5
    keeps the calibration at ~2 s; the outcome does not depend on the fit.)"""
    from carpus.cli.main import main

    s, p, o = tmp_path / "S", tmp_path / "p.json", tmp_path / "O"
    assert main(["emg", "synth", "-o", str(s), "--n-trials", "5", "--cycles", "2"]) == 0
    assert main(["emg", "calibrate", str(s), "--trials", "4,5", "-o", str(p),
                 "--max-evaluations", "5"]) == 0
    assert main(["emg", "predict", str(s), "--params", str(p), "-o", str(o)]) == 0
    err = capsys.readouterr().err
    files = sorted(tmp_path.rglob("*.json"))
    assert len(files) >= 3
    docs = {f.relative_to(tmp_path).as_posix(): _strict(f) for f in files}
    assert docs["p.json"]["calibration"]["trials"] == ["trial4", "trial5"]
    summary = docs["O/summary.json"]
    by = {t["trial"]: t for t in summary["trials"]}
    excluded = [n for n, t in by.items() if t["status"] == "excluded"]
    assert excluded, "the 2-cycle trials should include some without a complete cycle"
    for n in excluded:
        t = by[n]
        assert t["n_cycles"] == 0 and t["r"] is None and "no complete cycle" in t["r_status"]
        assert not (o / f"{n}_cycles.png").exists()  # no empty "R nan" figure
        assert f"trial {n} excluded" in err and summary["excluded"][n] == t["reason"]
    avg = summary["participant_average"]
    assert set(avg["trials"]).isdisjoint({"trial4", "trial5"})
    assert avg["left_out"]["trial5"].startswith("calibration trial")
    assert by["trial5"]["role"] == "calibration" and by["trial1"]["role"] == "held-out"
    assert main(["emg", "predict", str(s), "--params", str(p), "-o", str(o),
                 "--include-calibration"]) == 0
    avg = _strict(o / "summary.json")["participant_average"]
    assert "trial5" in avg["trials"] and avg["include_calibration"] is True


@pytest.mark.parametrize("value", ["0", "-3"])
def test_max_evaluations_must_be_positive(tmp_path, capsys, value):
    from carpus.cli.main import main

    code = main(["emg", "calibrate", str(tmp_path / "nowhere"), "--trials", "1",
                 f"--max-evaluations={value}", "-o", str(tmp_path / "p.json")])
    assert code == 2 and "--max-evaluations must be in 1..1e8" in capsys.readouterr().err
    assert not (tmp_path / "p.json").exists()


def test_c3d_subject_synth_calibrate_predict(tmp_path):
    """A bipolar participant in C3D files through the same commands. Measured held-out
    R 0.995 (trial1) with 10 iterations (3 trials of 3 cycles, MVC normalisation)."""
    from carpus.cli.main import main

    s, p, o = tmp_path / "S", tmp_path / "p.json", tmp_path / "O"
    assert main(["emg", "synth", "-o", str(s), "--n-trials", "3", "--cycles", "3", "--c3d",
                 "--mvc"]) == 0
    info = json.loads((s / "subject.json").read_text())
    assert info["c3d"]["normalisation"] == "mvc" and (s / "trial1.c3d").exists()
    assert not (s / "trial1_torque.sto").exists()
    assert main(["emg", "calibrate", str(s), "--trials", "2,3", "-o", str(p),
                 "--max-evaluations", "10"]) == 0
    assert main(["emg", "predict", str(s), "--params", str(p), "-o", str(o)]) == 0
    summary = json.loads((o / "summary.json").read_text())
    assert summary["participant_average"]["r_mean"] > 0.95
    assert main(["emg", "synth", "-o", str(tmp_path / "T"), "--mvc"]) == 2


def test_calibrate_initial_and_bounds(tmp_path, capsys):
    """--initial starts from a parameters file, --bounds reads a TOML bounds file; both
    validated (one line naming file, field and value; exit 2; nothing written)."""
    from carpus.cli.main import main
    from carpus.emg import EMGDrivenModel, default_parameters, load_parameters, load_subject
    from carpus.emg.forward import save_parameters

    s, p = tmp_path / "S", tmp_path / "p.json"
    assert main(["emg", "synth", "-o", str(s), "--n-trials", "3", "--cycles", "3"]) == 0
    p0 = save_parameters(default_parameters(shape=-1.0).replace(strength=0.8),
                         tmp_path / "p0.json")
    b = tmp_path / "b.toml"
    b.write_text("strength = [0.7, 0.9]\nshape = [-1.2, -0.8]\n")
    assert main(["emg", "calibrate", str(s), "--trials", "2,3", "-o", str(p), "--initial",
                 str(p0), "--bounds", str(b), "--strength-scale", "initial",
                 "--max-evaluations", "3"]) == 0
    info = json.loads(p.read_text())
    cal = info["calibration"]
    assert cal["initial"] == str(p0) and cal["bounds"] == str(b)
    assert cal["strength_scale"] == "initial" and cal["strength_gain"] == 1.0
    sub = load_subject(s)
    trials = [sub.trial("2"), sub.trial("3")]
    # the recorded start is the objective of the --initial parameters, computed afresh
    start = EMGDrivenModel(parameters=load_parameters(p0)).objective(trials)
    assert cal["initial_objective"] == pytest.approx(start, rel=1e-12)
    for m in info["muscles"]:
        assert 0.7 <= m["strength"] <= 0.9 and -1.2 <= m["shape"] <= -0.8
    capsys.readouterr()
    q = tmp_path / "q.json"
    b.write_text("strength = [0.9, 0.7]\n")
    assert main(["emg", "calibrate", str(s), "--trials", "2", "-o", str(q), "--bounds",
                 str(b)]) == 2
    assert "b.toml: field strength: must be [low, high] with low < high; got [0.9, 0.7]" in \
        capsys.readouterr().err
    bad = json.loads(p0.read_text())
    bad["muscles"][0]["c1"] = 1.5
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    assert main(["emg", "calibrate", str(s), "--trials", "2", "-o", str(q), "--initial",
                 str(tmp_path / "bad.json")]) == 2
    assert "bad.json: field muscles[0].c1" in capsys.readouterr().err
    assert not q.exists()


def test_annealing_budget_warning_on_the_cli(tmp_path, capsys):
    """--optimizer annealing with a budget too small says that it did not converge, and
    the parameters file records it."""
    from carpus.cli.main import main

    s, p = tmp_path / "S", tmp_path / "p.json"
    assert main(["emg", "synth", "-o", str(s), "--n-trials", "2", "--cycles", "2"]) == 0
    capsys.readouterr()
    assert main(["emg", "calibrate", str(s), "--trials", "2", "-o", str(p), "--optimizer",
                 "annealing", "--max-evaluations", "20"]) == 0
    err = capsys.readouterr().err
    assert "warning: simulated annealing did not converge: it stopped at its budget of 20" in err
    assert json.loads(p.read_text())["calibration"]["converged"] is False


def test_calibrate_progress_is_the_shared_reporter(tmp_path, capsys, monkeypatch):
    """issue 14: ``emg calibrate`` reports through carpus.cli.progress (the library's
    ``progress(done, total, info)``): on a piped stderr, plain lines with the starts done
    and the best objective; stdout keeps only the result line."""
    from carpus.cli import progress

    monkeypatch.setattr(progress, "QUIET_S", 0.0)
    monkeypatch.setattr(progress, "INTERVAL_S", 0.0)
    app = _app()
    d = tmp_path / "subj"
    app(args=["emg", "synth", "-o", str(d), "--n-trials", "2", "--cycles", "2"],
        standalone_mode=False)
    capsys.readouterr()
    app(args=["emg", "calibrate", str(d), "--trials", "2", "--max-evaluations", "3", "-o",
              str(tmp_path / "p.json")], standalone_mode=False)
    out, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if ln.startswith("carpus: emg calibrate (fast):")]
    assert lines and "2/2 starts" in lines[-2] and "best " in lines[-2]
    assert "done in" in lines[-1] and out.startswith("wrote ") and "carpus:" not in out
