"""``carpus view``: built-in models and the OpenSim test files to offline HTML (+ PNG),
playback of a motion file, force colours from an output folder, one-line user errors."""

from __future__ import annotations

import re

import numpy as np
import pytest

import carpus
from carpus.cli.main import main
from carpus.io import table_from_arrays, write_table


def _offline(path):
    html = path.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]+src=[\"']https?:", html)
    assert html.count("Plotly") > 10
    return html


def test_builtin_models_with_pose_and_png(tmp_path, capsys):
    out, png = tmp_path / "m.html", tmp_path / "m.png"
    assert main(["view", "monsabert2018", "--pose", "flexion=30,deviation=-5", "--steps", "5",
                 "--png", str(png), "-o", str(out)]) == 0
    html = _offline(out)
    assert '"flexion (deg) = "' in html and "var state = [" in html
    assert png.stat().st_size > 10_000
    assert main(["view", "yao2012", "--steps", "3", "-o", str(tmp_path / "y.html")]) == 0
    _offline(tmp_path / "y.html")
    # outside the range: one warning line, still drawn
    assert main(["view", "monsabert2018", "--pose", "flexion=130", "--steps", "3", "-o",
                 str(tmp_path / "w.html")]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "flexion 130 deg is outside its range -90..90 deg" in err
    # --strict: the same is a one-line error (exit 2), nothing written
    assert main(["view", "monsabert2018", "--pose", "flexion=130", "--strict", "--steps", "3", "-o",
                 str(tmp_path / "s.html")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "carpus: error: --pose: flexion 130 deg" in err
    assert not (tmp_path / "s.html").exists()


@pytest.mark.parametrize("name", ["wrist.osim", "wrist_hand_wrist6.osim", "arm26.osim"])
def test_opensim_files(opensim_dir, tmp_path, name):
    out = tmp_path / "v.html"
    assert main(["view", str(opensim_dir / name), "--steps", "3", "--color-by", "moment-arm",
                 "-o", str(out), "--png", str(tmp_path / "v.png")]) == 0
    _offline(out)
    assert (tmp_path / "v.png").exists()


def test_motion_playback_and_force_colours(tmp_path):
    m = carpus.load_model("monsabert2018")
    t = np.linspace(0, 1, 11)
    mot = tmp_path / "sweep.mot"
    write_table(table_from_arrays(t, {"flexion": np.linspace(-40, 40, 11), "deviation": 0 * t},
                                  name="sweep", in_degrees=True), mot)
    assert main(["view", "monsabert2018", "--motion", str(mot), "-o", str(tmp_path / "p.html")]) == 0
    html = _offline(tmp_path / "p.html")
    assert '"label":"play"' in html.replace(" ", "")
    # a simulate-like folder: forces.sto and states.sto -> playback coloured by force
    run = tmp_path / "run"
    run.mkdir()
    forces = {n: 10.0 * (i + 1) * (1 + t) for i, n in enumerate(m.muscle_names)}
    write_table(table_from_arrays(t, forces, name="forces", in_degrees=False), run / "forces.sto")
    write_table(table_from_arrays(t, {"flexion": 20 * t, "deviation": 0 * t}, name="states",
                                  in_degrees=True), run / "states.sto")
    assert main(["view", "monsabert2018", "--results", str(run), "--png", str(tmp_path / "f.png"),
                 "-o", str(tmp_path / "f.html")]) == 0
    html = _offline(tmp_path / "f.html")
    assert "force at the motion" in html and "force (N)" in html
    # a static-opt-like folder (forces only): the peak force colours the slider view
    (run / "states.sto").unlink()
    assert main(["view", "monsabert2018", "--results", str(run), "--steps", "3", "-o",
                 str(tmp_path / "s.html")]) == 0
    assert "peak force over the run" in (tmp_path / "s.html").read_text(encoding="utf-8")


def test_user_errors_are_one_line(tmp_path, capsys):
    cases = [
        (["view", "monsabert2018", "-o", str(tmp_path / "x.txt")], "expected an .html file name"),
        (["view", "monsabert2018", "--color-by", "force", "-o", str(tmp_path / "a.html")],
         "--color-by force needs --results"),
        (["view", "monsabert2018", "--results", str(tmp_path / "none"), "-o",
          str(tmp_path / "a.html")], "no such file or folder"),
        (["view", "monsabert2018", "--pose", "flexion", "-o", str(tmp_path / "a.html")],
         "expected NAME=DEGREES"),
        (["view", "monsabert2018", "--pose", "twist=3", "-o", str(tmp_path / "a.html")], "twist"),
        (["view", "monsabert2018", "--color-by", "speed", "-o", str(tmp_path / "a.html")],
         "invalid --color-by"),
    ]
    for argv, msg in cases:
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert msg in err and err.count("\n") == 1, (argv, err)
    assert not (tmp_path / "a.html").exists()
