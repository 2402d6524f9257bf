"""``carpus simulate``: files, units, and clean failures (exit 2, nothing written)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import carpus
from carpus.cli.main import main
from carpus.dynamics.controls import ConstantControls
from carpus.io import read_table, table_from_arrays, write_table

#: measured largest difference of any states.sto column between DP5 and DOP853 at rtol 1e-9
#: (deg, deg/s, activations; the columns reach 207)
MEASURED_EXPLICIT8 = 7.3e-5
BASE = ["simulate", "monsabert2018", "--curves", "thelen2003", "--duration", "0.2"]


def test_writes_states_forces_summary_and_plot(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(BASE + ["-e", "ECRB=0.2,FCU=0.2", "--default-excitation", "0.01",
                        "-o", str(out)]) == 0
    for name in ("states.sto", "forces.sto", "summary.json", "angles.png"):
        assert (out / name).is_file()
    states = read_table(out / "states.sto")
    assert states.labels[:3] == ("time", "flexion", "deviation")
    assert states.labels[3:5] == ("flexion_speed", "deviation_speed")
    assert "ECRB_activation" in states.labels and "ECRB_fiber_length" in states.labels
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "ok" and summary["steps"] > 0
    # the files hold what the library computes, in degrees
    model = carpus.load_model("monsabert2018")
    ref = carpus.simulate(model, ConstantControls(values={"ECRB": 0.2, "FCU": 0.2}, default=0.01),
                          (0.0, 0.2), curves="thelen2003")
    flex = states.data[:, states.labels.index("flexion")]
    np.testing.assert_allclose(flex, np.rad2deg(ref.q[0, :, 0]), rtol=0, atol=1e-9)
    assert summary["final_deg"]["flexion"] == pytest.approx(flex[-1], abs=1e-12)
    forces = read_table(out / "forces.sto")
    np.testing.assert_allclose(forces.data[:, forces.labels.index("FCU")],
                               ref.tendon_force[0, :, model.muscle("FCU")], rtol=1e-12)


def test_controls_table(tmp_path):
    path = tmp_path / "controls.sto"
    t = np.linspace(0.0, 0.2, 5)
    write_table(table_from_arrays(t, {"/forceset/ECRB": 0.1 + t, "FCU": 0.2 + 0 * t},
                                  name="controls"), path)
    out = tmp_path / "run"
    assert main(BASE + ["--controls", str(path), "-o", str(out)]) == 0
    forces = read_table(out / "forces.sto")
    np.testing.assert_allclose(forces.data[-1, forces.labels.index("ECRB_excitation")], 0.3)


def test_explicit8_runs_dop853_and_agrees_with_dp5(tmp_path):
    runs = {}
    for name in ("explicit", "explicit8"):
        out = tmp_path / name
        assert main(BASE + ["-e", "ECRB=0.2", "--integrator", name, "--rtol", "1e-9",
                            "-o", str(out)]) == 0
        runs[name] = (json.loads((out / "summary.json").read_text()),
                      read_table(out / "states.sto"))
    # the option as given, and the method it ran (as carpus tremor records them)
    assert (runs["explicit8"][0]["integrator"], runs["explicit8"][0]["method"]) == ("explicit8", "dop853")
    assert (runs["explicit"][0]["integrator"], runs["explicit"][0]["method"]) == ("explicit", "dopri5")
    d = np.abs(runs["explicit8"][1].data - runs["explicit"][1].data).max()
    assert d < MEASURED_EXPLICIT8 * 10


@pytest.mark.parametrize(("extra", "message"), [
    (["-e", "XYZ=0.1"], "unknown muscle 'XYZ'"),
    (["-e", "ECRB"], "expected MUSCLE=VALUE"),
    (["--integrator", "euler"], "explicit, explicit8, implicit"),
    (["--tendon", "springy"], "tendon must be one of"),
    (["--rtol", "-1"], "rtol"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "run"
    assert main(BASE + extra + ["-o", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert not out.exists()


def test_uncovered_controls_table_and_massless_model(tmp_path, capsys, opensim_dir):
    path = tmp_path / "short.sto"
    write_table(table_from_arrays([0.0, 0.1], {"ECRB": [0.1, 0.1]}, name="controls"), path)
    assert main(BASE + ["--controls", str(path), "-o", str(tmp_path / "a")]) == 2
    assert "covers t = 0..0.1 s" in capsys.readouterr().err
    assert main(["simulate", str(opensim_dir / "wrist.osim"), "-o", str(tmp_path / "b")]) == 2
    assert "massless" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_emg_driven_run_from_a_participant_folder(tmp_path, capsys):
    """``--emg SUBJECT --trial NAME``: the trial's excitations drive the model's muscles."""
    from carpus.emg.synthetic import SyntheticSettings, synthetic_subject, write_subject

    subject = synthetic_subject(SyntheticSettings(n_trials=1, n_cycles=1))
    folder = tmp_path / "P1"
    write_subject(subject, folder)
    out = tmp_path / "run"
    code = main(["simulate", "monsabert2018", "--emg", str(folder), "--trial", "trial1",
                 "--duration", "0.5", "--curves", "thelen2003", "--tendon", "rigid",
                 "--report-interval", "0.01", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    forces = read_table(out / "forces.sto")
    trial = subject.trials[0]
    ext = np.interp(forces.time, trial.time, trial.excitation[:, trial.groups.index("CST_EXT")])
    np.testing.assert_allclose(forces.column("ECRB_excitation"), ext, rtol=0, atol=1e-9)
    fle = np.interp(forces.time, trial.time, trial.excitation[:, trial.groups.index("CST_FLE")])
    np.testing.assert_allclose(forces.column("PL_excitation"), fle, rtol=0, atol=1e-9)  # FDSR
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"]["emg"] == {"subject": str(folder), "trial": "trial1"}
    bad = main(["simulate", "monsabert2018", "--emg", str(folder), "-e", "FCU=0.1",
                "--trial", "trial1", "-o", str(tmp_path / "x")])
    assert bad == 2 and "give one of" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_summary_timing_and_atomic_rerun(tmp_path):
    """summary.json says what its times include; a rerun replaces the whole set."""
    out = tmp_path / "run"
    assert main(BASE + ["-e", "ECRB=0.2", "-o", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["warmup_s"] > 0 and 0 < s["integration_time_s"] <= s["wall_time_s"]
    assert s["real_time_factor"] == pytest.approx(0.2 / s["integration_time_s"])
    assert "after a warm-up run (warmup_s)" in s["timing"]
    assert main(["simulate", "monsabert2018", "--curves", "thelen2003", "--duration", "0.1",
                 "-e", "ECRB=0.2", "-o", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["angles.png", "forces.sto", "states.sto",
                                                     "summary.json"]
    assert read_table(out / "states.sto").n_rows == 101
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_initial_pose_outside_the_range_warns_or_fails_with_strict(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["simulate", "monsabert2018", "--curves", "thelen2003", "--duration", "0.05",
            "--initial", "flexion=95"]
    assert main([*args, "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert ("carpus: warning: --initial: flexion 95 deg is outside its range -90..90 deg "
            "(--strict makes this an error)") in err
    strict_out = tmp_path / "strict"
    assert main([*args, "--strict", "-o", str(strict_out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("carpus: error: --initial: flexion 95 deg is outside its range -90..90 deg "
                   "(--strict)") and not strict_out.exists()
    assert main([*args[:-1], "flexion=30", "--strict", "-o", str(tmp_path / "ok")]) == 0
