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
