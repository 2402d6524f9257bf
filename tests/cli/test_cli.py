"""The CLI returns 0 and writes what it says; user errors give one line and exit code 2."""

from __future__ import annotations

import csv
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest

import carpus
from carpus.cli import main


def test_models_lists_the_built_in_models(capsys):
    assert main(["models"]) == 0
    assert "monsabert2018" in capsys.readouterr().out


def test_moment_arms_range_outside_the_coordinate_warns_or_fails_with_strict(tmp_path, capsys):
    base = ["moment-arms", "monsabert2018", "-c", "flexion", "--range", "-170:170:10"]
    assert main(base + ["-o", str(tmp_path / "a.csv")]) == 0
    err = capsys.readouterr().err
    assert "--range: flexion" in err and "outside its range" in err and len(err.splitlines()) == 1
    assert main(base + ["--strict", "-o", str(tmp_path / "b.csv")]) == 2
    assert "outside its range" in capsys.readouterr().err
    assert not (tmp_path / "b.csv").exists()


def test_moment_arms_writes_csv_and_png(tmp_path, monsabert):
    out = tmp_path / "sub" / "out.csv"
    code = main(["moment-arms", "monsabert2018", "--coordinate", "flexion", "--range", "-70:70:5",
                 "--set", "deviation=10", "-o", str(out)])
    assert code == 0
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["muscle", "flexion_deg", "deviation_deg", "length_m",
                             "moment_arm_flexion_m", "moment_arm_deviation_m"]
    assert len(rows) == 7 * 29
    assert out.with_suffix(".png").stat().st_size > 10_000
    # Values agree with the library at the same pose (degrees only at the edge).
    row = next(r for r in rows if r["muscle"] == "ECU" and float(r["flexion_deg"]) == 35.0)
    q = np.deg2rad([35.0, 10.0])
    i = monsabert.muscle("ECU")
    assert float(row["length_m"]) == carpus.length(monsabert, q)[i]
    assert float(row["moment_arm_deviation_m"]) == carpus.moment_arms(monsabert, q)[i, 1]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["moment-arms", "nosuchmodel"], "unknown model 'nosuchmodel'; available: monsabert2018"),
        (["moment-arms", "monsabert2018", "--range", "-70:70"], "invalid --range '-70:70'"),
        (["moment-arms", "monsabert2018", "--range", "10:-10:5"], "invalid --range '10:-10:5'"),
        (["moment-arms", "monsabert2018", "--range", "0:10:0"], "invalid --range '0:10:0'"),
        (["moment-arms", "monsabert2018", "--coordinate", "pro_sup"], "unknown coordinate 'pro_sup'"),
        (["moment-arms", "monsabert2018", "--set", "twist=3"], "unknown coordinate 'twist'"),
        (["moment-arms", "monsabert2018", "--set", "deviation=abc"], "'abc' is not a number of degrees"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(args, message, tmp_path, capsys):
    out = tmp_path / "out.csv"
    assert main([*args, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # no partial file


def test_unwritable_output_folder(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["moment-arms", "monsabert2018", "-o", str(blocker / "out.csv")]) == 2
    err = capsys.readouterr().err
    assert "cannot write to folder" in err and str(blocker) in err and "Traceback" not in err


def test_demo_writes_figures_and_summary(demo_run):
    out, _ = demo_run
    summary = json.loads((out / "summary.json").read_text())
    for name in summary["files"].values():
        assert (out / name).stat().st_size > 0
    fe = summary["geometry_vs_paper"]["fe_excursion_min"]
    assert fe["carpus_muscle"] == fe["paper_muscle"] == "ECU"
    assert summary["workflows"]["osim"]["file_vs_wrap_rule_opensim"]["length_m"] <= 1e-12
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def test_demo_figures_are_the_readmes(demo_run):
    """The README quotes these demo figures; they must be what the demo computes."""
    out, _ = demo_run
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    w = json.loads((out / "summary.json").read_text())["workflows"]
    palm = w["static_opt/palm-down"]["muscles"]
    thumb = w["static_opt/thumb-up"]["muscles"]
    for text, value in (("FCU co-contracts at 0.75 s", palm["FCU"]["peak_time_s"] == 0.75),
                        (f"({palm['FCU']['peak_force_N']:.1f} N; paper 62.6 N)", True),
                        (f"ECRL peaks at {palm['ECRL']['peak_force_N']:.1f} N", True),
                        (f"thumb-up: FCU {thumb['FCU']['peak_force_N']:.1f} N", True),
                        (f"dominant frequency {w['tremor']['flexion']['dominant_frequency_hz']:.2f} Hz",
                         True)):
        assert value and text in readme, text
    assert w["simulate"]["status"] == "ok"


def test_console_script_runs_as_a_process(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "carpus", "moment-arms", "nosuchmodel"],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.startswith("carpus: error: unknown model 'nosuchmodel'; available: monsabert2018")
    assert len(proc.stderr.strip().splitlines()) == 1


def test_curves_writes_samples_and_figure(tmp_path):
    from carpus.muscles import curve_set

    out = tmp_path / "curves.csv"
    assert main(["curves", "thelen2003", "millard2012", "-o", str(out)]) == 0
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    assert {r["family"] for r in rows} == {"thelen2003", "millard2012"}
    row = [r for r in rows if r["family"] == "thelen2003"][100]
    x = float(row["normalized_fiber_length"])
    assert float(row["active_force_length"]) == curve_set("thelen2003").active_force_length.value(x)
    assert out.with_suffix(".png").stat().st_size > 10_000


def test_curves_unknown_family(tmp_path, capsys):
    assert main(["curves", "hill1938", "-o", str(tmp_path / "c.csv")]) == 2
    assert "unknown curve family 'hill1938'" in capsys.readouterr().err
