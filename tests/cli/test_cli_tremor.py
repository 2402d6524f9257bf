"""``carpus tremor``: files written, values consistent, user errors are one-line CarpusErrors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from carpus.cli.tremor import register
from carpus.errors import CarpusError
from carpus.io import read_table


@pytest.fixture(scope="module")
def app() -> typer.Typer:
    a = typer.Typer(pretty_exceptions_enable=False)
    register(a)

    @a.command("noop")
    def _noop() -> None:  # a second command keeps "tremor" a sub-command
        pass

    return a


def _run(app, args):
    return app(args=["tremor", *args], standalone_mode=False)


def test_tremor_writes_files(app, tmp_path):
    out = tmp_path / "run"
    _run(app, ["--duration", "2", "--set", "B_FE=0.1", "-o", str(out)])
    names = sorted(p.name for p in out.iterdir())
    assert names == ["acceleration.png", "angles.png", "summary.json", "tremor.sto"]
    s = json.loads((out / "summary.json").read_text())
    for c in ("flexion", "deviation", "pro_sup"):
        assert set(s[c]) >= {"dominant_frequency_hz", "rms_deg", "peak_to_peak_deg", "rms_acc_deg_s2"}
    assert abs(s["flexion"]["dominant_frequency_hz"] - 5.0) < 0.3
    assert s["settings"]["overrides"] == {"B_FE": 0.1}
    assert (s["settings"]["integrator"], s["settings"]["method"]) == ("explicit", "dopri5")
    t = read_table(out / "tremor.sto")
    assert t.in_degrees and t.labels[:4] == ("time", "flexion", "deviation", "pro_sup")
    assert "ECRB_force" in t.labels and t.data.shape[0] == 2001
    fe = t.data[:, 1]
    assert fe.min() < -10 and np.all(np.isfinite(t.data))
    pw = t.data[:, t.labels.index("FCU_pulse_width_us")]
    assert set(np.unique(pw)) == {0.0, 400.0}
    assert (out / "angles.png").stat().st_size > 10_000


def test_runner_and_pw_file(app, tmp_path):
    f = tmp_path / "pw.csv"
    f.write_text("time,FCR\n0,0\n0.1,250\n0.3,0\n")
    res = CliRunner().invoke(app, ["tremor", "--duration", "0.5", "--pw", "ECU=200",
                                   "--pw-file", str(f), "-o", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    t = read_table(tmp_path / "o" / "tremor.sto")
    assert t.data[:, t.labels.index("FCR_pulse_width_us")].max() == 250.0


@pytest.mark.parametrize("args, message", [
    (["--pw", "XYZ=300"], "unknown muscle 'XYZ'; available: ECRB, ECU, FCR, FCU"),
    (["--duration", "-1"], "--duration must be a positive number"),
    (["--pw", "ECRB=1200"], r"pulse width must be in \[0, 1000\] us"),
    (["--set", "nonsense=3"], "unknown parameter 'nonsense'; valid names: J_FE, J_RUD"),
    (["--model", "monsabert2018"], "has no force curves"),
    (["--set", "Fmax_ECRB=1e6", "--set", "k1_FE=-700", "--set", "k3_FE=-700",
      "--set", "eps_FL=100", "--pw", "ECRB=500"], r"diverged .* at t = "),
])
def test_user_errors_write_nothing(app, tmp_path, args, message):
    out = tmp_path / "never"
    with pytest.raises(CarpusError, match=message):
        _run(app, [*args, "-o", str(out)])
    assert not out.exists()


def test_demo_part(demo_run):
    out, lines = demo_run  # the whole demo, run once per session, holds this part
    assert len([ln for ln in lines if ln.startswith("tremor: wrote")]) == 4
    assert (out / "tremor" / "summary.json").is_file()


def test_tremor_on_an_opensim_model_through_the_core(tmp_path, opensim_dir):
    """Yao's protocol on wrist_hand_wrist6.osim with its own Schutte muscles: 5-Hz tremor."""
    import json

    from carpus.cli.main import main

    out = tmp_path / "t"
    assert main(["tremor", "--model", str(opensim_dir / "wrist_hand_wrist6.osim"),
                 "--pw", "ECRB=300,FCU=400", "--duration", "2", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["flexion"]["dominant_frequency_hz"] == pytest.approx(5.0, abs=0.1)
    assert summary["settings"]["fatigue"] is False
    # the same convention as Yao's model: the option name and the method it runs
    assert (summary["settings"]["integrator"], summary["settings"]["method"]) == ("explicit", "dopri5")
    assert (out / "tremor.sto").is_file() and (out / "angles.png").is_file()


@pytest.mark.parametrize(("kw", "message"), [
    # 5 s x 1e9 Hz bursts x 4 muscles x 2 switches x 128 B: 4.7 TiB
    ({"burst_frequency": 1e9}, r"tremor: 5 s with 1e\+09-Hz bursts needs about 4.7 TiB, above the limit"),
    ({"burst_frequency": 2000.0}, r"--burst-frequency 2000 Hz is above 1000 Hz"),
    ({"rtol": 1e-300}, r"--rtol 1e-300: below machine precision; use at least 1e-13"),
    ({"atol": -1.0}, r"--atol -1: must be a number in \[1e-15, 1\)"),
    ({"atol": 1e-300}, r"--atol 1e-300: must be a number in \[1e-15, 1\)"),
    ({"duration": 3600.0, "burst_frequency": 900.0, "max_memory": "1M"},
     r"needs about 5.2 GiB, above the limit of 1.0 MiB \(--max-memory\)"),
])
def test_options_checked_before_allocating(tmp_path, kw, message):
    from carpus.cli.tremor import run_tremor

    out = tmp_path / "never"
    with pytest.raises(CarpusError, match=message):
        list(run_tremor(out, **kw))
    assert not out.exists()


def _files(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _temporaries(parent):
    return sorted(p.name for p in parent.rglob("*") if ".carpus-" in p.name or p.suffix == ".tmp")


def test_rerun_is_atomic_old_set_kept_on_failure(app, tmp_path, monkeypatch):
    """A rerun into a finished folder that fails after its first files leaves the old
    set byte for byte (issue 17: a new tremor.sto beside an old summary.json)."""
    import carpus.io

    out = tmp_path / "run"
    _run(app, ["--duration", "0.4", "-o", str(out)])
    (out / "notes.txt").write_text("mine")  # a user's file in the folder is kept
    before = _files(out)
    real = carpus.io.save_figure
    calls = []

    def failing(fig, path):
        calls.append(path)
        if len(calls) == 2:  # tremor.sto, summary.json, angles.png written: then fail
            raise CarpusError(f"cannot write {path}: disk full")
        return real(fig, path)

    monkeypatch.setattr(carpus.io, "save_figure", failing)
    with pytest.raises(CarpusError, match="disk full"):
        _run(app, ["--duration", "0.2", "-o", str(out)])
    assert _files(out) == before and _temporaries(tmp_path) == []
    monkeypatch.setattr(carpus.io, "save_figure", real)
    _run(app, ["--duration", "0.2", "-o", str(out)])
    after = _files(out)
    assert sorted(after) == sorted(before) and after["notes.txt"] == b"mine"
    assert json.loads(after["summary.json"])["settings"]["duration_s"] == 0.2
    assert read_table(out / "tremor.sto").data.shape[0] == 201
    assert _temporaries(tmp_path) == []


_KILLED = """
import sys, time
import carpus.io
real = carpus.io.write_json
def slow(obj, path):
    out = real(obj, path)
    print("summary written", flush=True)
    time.sleep(60)
    return out
carpus.io.write_json = slow
from carpus.cli.main import main
sys.exit(main(["tremor", "--duration", "0.2", "-o", sys.argv[1]]))
"""


def test_sigkill_mid_write_leaves_the_old_complete_set(app, tmp_path):
    """``carpus tremor`` SIGKILLed after it has written tremor.sto and summary.json of
    a rerun: the folder is still the previous run's, whole; the next run removes the
    stale staging folder."""
    import signal
    import subprocess
    import sys

    out = tmp_path / "run"
    _run(app, ["--duration", "0.4", "-o", str(out)])
    before = _files(out)
    proc = subprocess.Popen([sys.executable, "-c", _KILLED, str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline()
        assert line.strip() == "summary written", proc.stderr.read()
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.communicate()
    assert _files(out) == before
    stale = _temporaries(tmp_path)
    assert len(stale) == 1 and stale[0].startswith(".run.carpus-new-"), stale
    _run(app, ["--duration", "0.2", "-o", str(out)])
    assert _temporaries(tmp_path) == []
    assert json.loads((out / "summary.json").read_text())["settings"]["duration_s"] == 0.2


def test_timing_excludes_the_warm_up(app, tmp_path, monkeypatch, capsys):
    """real_time_factor times the simulation call alone: the warm-up run before it
    loads (or compiles) the kernels; a warm-up over COMPILE_NOTICE_S says so on
    stderr, once."""
    import carpus.cli.progress as P

    out = tmp_path / "run"
    monkeypatch.setattr(P, "COMPILE_NOTICE_S", 0.0)
    _run(app, ["--duration", "0.5", "-o", str(out)])
    import time

    time.sleep(0.1)  # the notice's timer thread
    err = capsys.readouterr().err
    assert err.count("carpus: compiling the numba kernels") == 1, err
    run = json.loads((out / "summary.json").read_text())["run"]
    assert run["warmup_s"] > 0 and run["wall_time_s"] > 0
    assert run["real_time_factor"] == pytest.approx(0.5 / run["wall_time_s"])
    assert "after a 0.01-s warm-up run" in run["timing"]


def test_large_damping_runs_with_the_implicit_integrator(app, tmp_path):
    """`--set B_*=3` makes Yao's rotors stiff: the explicit run stops naming the implicit
    integrator; `--integrator implicit` runs it (docs/tremor.md)."""
    damp = ["--set", "B_FE=3", "--set", "B_RUD=3", "--set", "B_PS=3", "--duration", "0.6"]
    with pytest.raises(CarpusError, match="stiff"):
        _run(app, [*damp, "-o", str(tmp_path / "explicit")])
    assert not (tmp_path / "explicit").exists()
    out = tmp_path / "implicit"
    _run(app, [*damp, "--integrator", "implicit", "-o", str(out)])
    s = json.loads((out / "summary.json").read_text())
    assert (s["settings"]["integrator"], s["settings"]["method"]) == ("implicit", "radau5")
    assert abs(s["flexion"]["dominant_frequency_hz"] - 5.0) < 0.5
    with pytest.raises(CarpusError, match="--integrator 'radau'"):
        _run(app, [*damp, "--integrator", "radau", "-o", str(tmp_path / "x")])
