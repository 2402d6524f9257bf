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


def _one_line(capsys, argv, match):
    from carpus.cli.main import main

    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("carpus: error: ") and match in err, err
    return err


def test_memory_guard_refuses_before_any_file(tmp_path, capsys):
    """10^9 samples, an enormous tremor duration or a tiny --max-memory: refused with the
    estimate in one line; no folder is created."""
    big = tmp_path / "big.toml"
    big.write_text(TOML.replace("samples = 6", "samples = 1000000000"))
    err = _one_line(capsys, ["study", "run", str(big), "-o", str(tmp_path / "o"), "--workers", "1"],
                    "for the design of 1,000,000,000 runs x 2 parameters")
    # design 6 copies x 8 B x 1e9 runs x (2 parameters + id) = 1.44e11 B = 134.1 GiB
    assert "(134.1 GiB for the design" in err and "half the RAM" in err
    small = tmp_path / "s.toml"
    small.write_text(TOML)
    _one_line(capsys, ["study", "run", str(small), "-o", str(tmp_path / "o"), "--workers", "1",
                       "--max-memory", "1k"], "above the limit of 1.0 KiB (--max-memory)")
    _one_line(capsys, ["study", "run", str(small), "-o", str(tmp_path / "o"), "--max-memory", "lots"],
              "--max-memory")
    _one_line(capsys, ["study", "run", str(small), "-o", str(tmp_path / "o"), "--timeout", "-1"],
              "--timeout must be a positive number")
    tr = tmp_path / "tr.toml"
    tr.write_text('[study]\nworkflow = "tremor"\nsamples = 2\n[settings]\nduration = 1e12\n'
                  '[parameters]\n"tremor.B_FE" = { dist = "uniform", low = 0.05, high = 0.2 }\n')
    _one_line(capsys, ["study", "run", str(tr), "-o", str(tmp_path / "o"), "--workers", "1"],
              "per chunk of 2 samples")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.toml", "s.toml", "tr.toml"]


def test_report_set_is_atomic(tmp_path, capsys, monkeypatch):
    """A report that fails half-way leaves the previous report whole and no staging
    folder; a staging folder left by a killed report is removed by the next."""
    import carpus.io
    from carpus.cli.main import main

    toml = tmp_path / "s.toml"
    toml.write_text(TOML)
    out = tmp_path / "out"
    assert main(["study", "run", str(toml), "-o", str(out), "--workers", "1"]) == 0
    assert main(["study", "report", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in (out / "report").iterdir()}
    stale = out / ".report-staging-0123456789ab"
    stale.mkdir()
    (stale / "report.json").write_text("{")
    calls = []
    real = carpus.io.save_figure

    def failing(fig, path):
        calls.append(path)
        if len(calls) == 3:
            raise carpus.errors.CarpusError(f"cannot write {path}: disk full")
        return real(fig, path)

    monkeypatch.setattr(carpus.io, "save_figure", failing)
    _one_line(capsys, ["study", "report", str(out)], "disk full")
    assert {p.name: p.read_bytes() for p in (out / "report").iterdir()} == before
    assert sorted(p.name for p in out.iterdir()) == ["chunks", "manifest.json", "report",
                                                     "samples.parquet", "study.toml"]
    monkeypatch.setattr(carpus.io, "save_figure", real)
    assert main(["study", "report", str(out)]) == 0
    assert sorted(p.name for p in (out / "report").iterdir()) == sorted(before)


def test_status_of_a_folder_killed_before_its_manifest(tmp_path, capsys):
    (tmp_path / "s" / "chunks").mkdir(parents=True)
    _one_line(capsys, ["study", "status", str(tmp_path / "s")], "holds no manifest.json yet")
