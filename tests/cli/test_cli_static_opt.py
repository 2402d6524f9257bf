"""carpus static-opt and compare-datasets write what they say; bad input exits 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from carpus.cli import main
from carpus.io import read_table, table_from_arrays, write_table


def test_static_opt_writes_forces_jrf_summary_and_figure(tmp_path):
    out = tmp_path / "so"
    assert main(["static-opt", "--posture", "palm-down", "-o", str(out)]) == 0
    forces = read_table(out / "forces.sto")
    assert forces.labels[0] == "time" and "FCU" in forces.labels and forces.data.shape[0] == 101
    jrf = read_table(out / "jrf.sto")
    assert {"alpha_deg", "beta_deg", "status"} <= set(jrf.labels)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["infeasible_frames"] == 0
    assert summary["muscles"]["FCU"]["peak_time_s"] == pytest.approx(0.75)
    assert (out / "forces.png").stat().st_size > 10_000


def test_static_opt_no_jrf_and_a_motion_file(tmp_path, monsabert):
    t = np.linspace(0, 1, 51)
    table = table_from_arrays(t, {"flexion": 40 * np.sin(2 * np.pi * t), "deviation": 0 * t}, in_degrees=True)
    mot = write_table(table, tmp_path / "task.mot")
    out = tmp_path / "so"
    assert main(["static-opt", "--motion", str(mot), "--no-jrf", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] == 51 and summary["infeasible_frames"] == 0
    # At 40 deg, palm-down, gravity and inertia are held by the extensors alone.
    assert summary["muscles"]["ECU"]["peak_force_N"] > 5 and summary["muscles"]["FCU"]["peak_force_N"] < 1e-6


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["static-opt", "--posture", "sideways"], "unknown posture 'sideways'"),
        (["static-opt", "--rate", "0"], "sampling rate must be > 0"),
        (["static-opt", "--solver", "cplex"], "unknown QP solver 'cplex'"),
        (["static-opt", "--model", "yao2012", "--objective", "stress"], "needs a PCSA for every muscle"),
        (["compare-datasets", "--variant", "pcsa=literature"], "Chao et al. 1989"),
        (["compare-datasets", "--variant", "bones=1"], "kind must be pcsa or moment-arms"),
    ],
)
def test_bad_input(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main([*args, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_motion_file_missing_a_coordinate(tmp_path, capsys):
    t = np.linspace(0, 1, 11)
    mot = write_table(table_from_arrays(t, {"flexion": 0 * t}, in_degrees=True), tmp_path / "m.mot")
    assert main(["static-opt", "--motion", str(mot), "-o", str(tmp_path / "o")]) == 2
    assert "missing coordinate columns: deviation" in capsys.readouterr().err


def test_compare_datasets_with_a_pcsa_file(tmp_path):
    pcsa = tmp_path / "pcsa.csv"
    pcsa.write_text("muscle,pcsa_cm2\nECU,3.7\n")
    out = tmp_path / "cmp"
    assert main(["compare-datasets", "--variant", f"pcsa={pcsa}", "-o", str(out)]) == 0
    report = json.loads((out / "comparison.json").read_text())
    (label, variant), = report["variants"].items()
    assert label == "pcsa=pcsa.csv"
    rows = {r["muscle"]: r for r in variant["muscles"]}
    assert abs(variant["largest_difference"]["N"]) > 1.0
    assert (out / "variant1_comparison.png").exists() and (out / "variant1_comparison.csv").exists()


def test_static_opt_on_an_opensim_model_with_its_own_joint_reaction_frame(tmp_path, opensim_dir):
    """arm26: no PCSAs (OpenSim's activation objective), the elbow task, JRF on the forearm."""
    import carpus
    from carpus.dynamics.motion import sine_motion
    from carpus.optimization import JointReactionLimits, StaticOptimizationProblem, static_optimization

    path = opensim_dir / "arm26.osim"
    out = tmp_path / "so"
    assert main(["static-opt", "--model", str(path), "-c", "r_elbow_flex", "--sine", "30",
                 "--jrf-segment", "r_ulna_radius_hand", "--jrf-frame", "r_humerus",
                 "--jrf-alpha", "-80,80", "--jrf-beta", "-80,80", "-o", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["objective"] == "activation" and summary["balance"] == "generalized"
    assert summary["jrf_limits"]["alpha_deg"] == pytest.approx([-80, 80])
    assert summary["max_equality_residual_Nm"] < 1e-6
    # the CLI's forces are the library's for the same problem
    model = carpus.load_model(str(path))
    motion = sine_motion(model, "r_elbow_flex", amplitude=np.deg2rad(30.0))
    limits = JointReactionLimits(segment="r_ulna_radius_hand", frame_segment="r_humerus",
                                 axes=((1, 0, 0), (0, 1, 0), (0, 0, 1)),
                                 alpha=tuple(np.deg2rad([-80, 80])), beta=tuple(np.deg2rad([-80, 80])))
    res = static_optimization(StaticOptimizationProblem(model=model, motion=motion, objective="activation",
                                                        jrf=limits))
    forces = read_table(out / "forces.sto")
    got = forces.data[:, [forces.labels.index(n) for n in model.muscle_names]]
    np.testing.assert_allclose(got, res.forces, rtol=0, atol=1e-6)  # NaN where infeasible, in both


@pytest.mark.parametrize(("args", "message"), [
    (["--jrf"], "need --jrf-segment and --jrf-frame"),
    (["--jrf-alpha", "-80,80"], "need --jrf-segment and --jrf-frame"),
    (["--no-jrf", "--jrf-segment", "r_humerus"], "would be unused"),
    (["--jrf-segment", "r_humerus"], "give both --jrf-segment"),
    (["--jrf-segment", "r_humerus", "--jrf-frame", "nosuch"], "nosuch"),
    (["--objective", "fast"], "--objective must be"),
    (["-c", "wrist"], "wrist"),
])
def test_static_opt_on_an_opensim_model_bad_options(tmp_path, opensim_dir, capsys, args, message):
    code = main(["static-opt", "--model", str(opensim_dir / "arm26.osim"), *args, "-o", str(tmp_path / "so")])
    assert code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "so").exists()


# ----------------------------------------------------------------------------- issue 17


def test_memory_guard_refuses_before_allocating(tmp_path, capsys):
    out = tmp_path / "so"
    assert main(["static-opt", "--rate", "1e9", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    # 1e9 frames: 641 GiB by the estimate (8 B x 86 values kept + 36 KB work per frame)
    assert "static-opt: 1000000001 frames needs about 641.4 GiB, above the limit of" in err
    assert "lower --rate" in err and not out.exists()
    assert main(["static-opt", "--rate", "200", "--max-memory", "1M", "-o", str(out)]) == 2
    assert "above the limit of 1.0 MiB (--max-memory)" in capsys.readouterr().err


def test_chunks_give_the_one_batch_result(tmp_path, monkeypatch, monsabert):
    """Frames are independent QPs: 7-frame chunks equal one batch (to the QP tolerance)."""
    import carpus.cli.static_opt as so
    from carpus.cli.static_opt import _motion, _problem
    from carpus.optimization import static_optimization

    motion = _motion(monsabert, None, 70.0, 40.0)
    problem = _problem(monsabert, motion, "palm-down", True)
    whole = static_optimization(problem)
    monkeypatch.setattr(so, "CHUNK_FRAMES", 7)
    chunked = so._solve(problem, None)
    assert chunked.forces.shape == whole.forces.shape == (41, 7)
    np.testing.assert_array_equal(chunked.status, whole.status)
    np.testing.assert_allclose(chunked.forces, whole.forces, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(chunked.t, motion.t)


def test_yao2012_refused_with_the_reason_then_solved_on_its_two_coordinates(tmp_path, capsys):
    import carpus

    out = tmp_path / "so"
    assert main(["static-opt", "--model", "yao2012", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "60/101 frames infeasible: every muscle's moment arm about 'pro_sup' is >= 0" in err
    assert "--coordinates flexion,deviation" in err and not out.exists()
    assert main(["static-opt", "--model", "yao2012", "--coordinates", "flexion,deviation",
                 "-o", str(out)]) == 0
    forces = read_table(out / "forces.sto")
    assert np.all(np.isfinite(forces.data))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["infeasible_frames"] == 0
    # independent check of the balance: sum of r f equals the inverse-dynamics moment
    # minus the passive one, which the QP's equality rows state; measured 1e-10 N m
    assert summary["max_equality_residual_Nm"] < 1e-6
    model = carpus.load_model("yao2012")
    f = forces.data[:, 1:]
    assert f.min() >= -1e-9 and np.all(f <= model.max_isometric_force * 1.0000001)


def test_motion_unit_must_be_stated(tmp_path, capsys):
    t = np.linspace(0, 1, 11)
    mot = write_table(table_from_arrays(t, {"flexion": 30 * t, "deviation": 0 * t}), tmp_path / "m.mot")
    out = tmp_path / "so"
    assert main(["static-opt", "--motion", str(mot), "--no-jrf", "-o", str(out)]) == 2
    assert "the angle unit is not stated" in capsys.readouterr().err and not out.exists()
    assert main(["static-opt", "--motion", str(mot), "--no-jrf", "--degrees", "-o", str(out)]) == 0
    rad = main(["static-opt", "--motion", str(mot), "--no-jrf", "--radians", "-o", str(tmp_path / "r")])
    assert rad == 2 and "row 2: 3 rad is beyond the coordinate's range [-90, 90] deg" in capsys.readouterr().err


@pytest.mark.parametrize(("args", "message"), [
    (["--sine", "1e6"], "--sine 1e+06: coordinate 'flexion': 1e+06 deg is beyond"),
    (["--rate", "0.5"], "fewer than 2 frames"),
    (["--reserves", "-1"], "--reserves must be a positive weight"),
    (["--coordinates", "flexion,flexion"], "give distinct names"),
    (["--coordinates", "wrist"], "unknown coordinate 'wrist'"),
    (["--radians"], "apply to a --motion file"),
])
def test_bad_options_issue17(tmp_path, capsys, args, message):
    out = tmp_path / "out"
    assert main(["static-opt", *args, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and not out.exists()


def test_output_set_is_atomic_and_folders_refused(tmp_path, capsys, monkeypatch):
    """An existing -o folder is replaced whole (its other files kept); a failure while
    writing leaves the previous set byte for byte; a folder holding sub-folders is not
    an output folder and is refused before the run (one line, exit 2)."""
    import carpus.io

    out = tmp_path / "so"
    assert main(["static-opt", "--rate", "20", "-o", str(out)]) == 0
    (out / "task.mot").write_text("the user's")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real = carpus.io.save_figure

    def failing(fig, path):
        raise carpus.errors.CarpusError(f"cannot write {path}: disk full")

    monkeypatch.setattr(carpus.io, "save_figure", failing)
    assert main(["static-opt", "--rate", "30", "-o", str(out)]) == 2
    assert "disk full" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    monkeypatch.setattr(carpus.io, "save_figure", real)
    assert main(["static-opt", "--rate", "30", "-o", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(before)
    assert read_table(out / "forces.sto").n_rows == 31 and (out / "task.mot").read_text() == "the user's"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    (out / "sub").mkdir()
    capsys.readouterr()
    assert main(["static-opt", "--rate", "20", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "holds folders carpus does not write there (sub)" in err


def test_motion_angles_outside_the_range_warn_or_fail_with_strict(tmp_path, capsys):
    """flexion reaching 100 deg (range -90..90): one warning line, results written;
    with --strict one error line and nothing written (cli.parsing.check_angles_in_range)."""
    t = np.linspace(0, 1, 11)
    table = table_from_arrays(t, {"flexion": 100 * t, "deviation": 0 * t}, in_degrees=True)
    mot = write_table(table, tmp_path / "m.mot")
    out = tmp_path / "so"
    assert main(["static-opt", "--motion", str(mot), "--no-jrf", "--reserves", "1", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if "outside its range" in ln]
    assert lines == [(f"carpus: warning: {mot}: flexion 0..100 deg (1 of 11 values) is outside "
                      "its range -90..90 deg (--strict makes this an error)")], err
    assert (out / "forces.sto").is_file()
    strict_out = tmp_path / "strict"
    assert main(["static-opt", "--motion", str(mot), "--no-jrf", "--strict", "-o", str(strict_out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("carpus: error: ") and err.endswith("(--strict)") and "\n" not in err
    assert not strict_out.exists()
    # within the range: silent
    assert main(["static-opt", "--sine", "60", "--strict", "--rate", "20", "-o", str(tmp_path / "ok")]) == 0
    assert "outside its range" not in capsys.readouterr().err
