"""``carpus hdemg`` synth → decompose → score through a fresh Typer app."""

from __future__ import annotations

import json

import numpy as np
import pytest
import typer

from carpus.cli.hdemg import register
from carpus.emg.neural import read_discharges
from carpus.errors import CarpusError
from carpus.io import read_table


def _app():
    app = typer.Typer()

    @app.callback()
    def main() -> None:  # keeps "hdemg" a sub-command
        """test app"""

    register(app)
    return app


#: docs/hdemg.md's quick run, exactly as the page writes it (tests/docs/test_docs_run.py
#: checks that the page still says this and leaves the block to this test).
DOCS_QUICK_RUN = [["hdemg", "synth", "-o", "syn", "--duration", "5", "--units", "20"],
                  ["hdemg", "decompose", "syn/hdemg.npy", "-o", "dec", "--iterations", "30"],
                  ["hdemg", "score", "dec", "--truth", "syn"]]


def test_synth_decompose_score(tmp_path, capsys, monkeypatch):
    """docs/hdemg.md's quick run (5 s, 20 units, 30 candidates per grid, R = 16)."""
    monkeypatch.chdir(tmp_path)
    app = _app()
    synth, decompose, score = DOCS_QUICK_RUN
    app(args=synth, standalone_mode=False)
    d = tmp_path / "syn"
    assert (d / "hdemg.npy").exists() and (d / "hdemg.json").exists()
    assert (d / "truth_discharges.csv").exists()
    out = tmp_path / "dec"
    app(args=decompose, standalone_mode=False)
    info = json.loads((out / "decomposition.json").read_text())
    assert info["grids"] == ["CST_FLE", "CST_EXT"] and info["settings"]["iterations"] == 30
    assert info["settings"]["extension"] == 16
    dis = read_discharges(out / "discharges.csv")
    assert sum(dis.n_units(g) for g in dis.groups) >= 4
    cst = read_table(out / "cst.sto")
    assert cst.labels == ("time", "CST_FLE", "CST_EXT") and cst.data.shape[0] == 5 * 2048
    assert (out / "quality.csv").read_text().startswith("grid,unit,n_discharges,sil,pnr_db")
    assert (out / "raster.png").exists() and list(out.glob("muap_*.png"))
    capsys.readouterr()
    app(args=score, standalone_mode=False)
    text = capsys.readouterr().out
    assert "rate of agreement" in text
    rows = (out / "score.csv").read_text().splitlines()
    assert rows[0] == "grid,unit,true_unit,roa,sensitivity,precision,lag_ms"
    roa = np.array([float(r.split(",")[3]) for r in rows[1:]])
    assert roa.size >= 4 and np.all(roa >= 0.9)


def test_empty_result_is_valid(tmp_path, capsys):
    from carpus.emg.hdemg import as_recording, write_hdemg

    noise = np.random.default_rng(0).standard_normal((6144, 64)) * 1e-6
    write_hdemg(as_recording(noise, 2048.0, grids=("CST_FLE",)), tmp_path / "n.npy")
    out = tmp_path / "dec"
    app = _app()
    app(args=["hdemg", "decompose", str(tmp_path / "n.npy"), "-o", str(out), "--iterations",
              "16", "--extension", "4"], standalone_mode=False)  # noise: no unit at any R
    captured = capsys.readouterr()
    assert "no motor unit found" in captured.out and "warning" in captured.err
    assert (out / "discharges.csv").read_text().strip() == "group,unit,time_s"
    assert read_table(out / "cst.sto").data[:, 1].sum() == 0
    assert json.loads((out / "decomposition.json").read_text())["n_units"] == {"CST_FLE": 0}


def test_user_errors(tmp_path):
    app = _app()
    with pytest.raises(CarpusError, match="no such file"):
        app(args=["hdemg", "decompose", str(tmp_path / "x.npy"), "-o", str(tmp_path / "o")],
            standalone_mode=False)
    with pytest.raises(CarpusError, match="not a decomposition folder"):
        app(args=["hdemg", "score", str(tmp_path), "--truth", str(tmp_path)],
            standalone_mode=False)
    with pytest.raises(CarpusError, match="duration"):
        app(args=["hdemg", "synth", "-o", str(tmp_path / "s"), "--duration", "0"],
            standalone_mode=False)
    assert not (tmp_path / "o").exists()


def _otb_export(path, rec, truth, group):
    """``rec`` (one 64-channel grid) written in the OTBioLab+ .mat layout, with the true
    discharges as OTB's binary "Decomposition of" columns (one sample late: the shift
    that reference_shift removes is 8, so the trains are written 8 samples late)."""
    from scipy.io import savemat

    n = rec.n_samples
    pre = "Test muscle - MULTIPLE IN 1 (Channel 1->64) - GR08MM1305"
    cols = [rec.data * 1e6]
    desc = [f"{pre} ({k})[uV]" for k in range(1, 65)]
    for j, t in enumerate(truth.units[group]):
        b = np.zeros((n, 1))
        k = np.round(t * rec.sample_rate).astype(int) + 8
        b[k[k < n], 0] = 1
        cols.append(b)
        desc.append(f"Decomposition of {pre} ({j + 1})[a.u]")
    cols.append(np.linspace(0, 10, n)[:, None])
    desc.append("acquired data[ %(MVC)]")
    data = np.empty((1, 1), dtype=object)
    data[0, 0] = np.concatenate(cols, axis=1).astype(np.float32)
    d = np.empty((len(desc), 1), dtype=object)
    for i, s in enumerate(desc):
        d[i, 0] = s
    savemat(path, {"Data": data, "Description": d,
                   "SamplingFrequency": np.array([[int(rec.sample_rate)]])})


def test_otb_export_decompose_and_score_against_its_reference(tmp_path, capsys):
    from carpus.emg.hdemg import GeneratorSettings, generate

    syn = generate(GeneratorSettings(duration=5.0, groups=("CST_FLE",), n_units=25, seed=1))
    mat = tmp_path / "otb.mat"
    _otb_export(mat, syn.recording, syn.discharges, "CST_FLE")
    out = tmp_path / "dec"
    app = _app()
    app(args=["hdemg", "decompose", str(mat), "-o", str(out), "--iterations", "48",
              "--extension", "8", "--sil-method", "squared", "--accept", "either", "--pnr", "25",
              "--restart", "activity", "--patience", "32", "--notch", "none",
              "--keep-all-channels", "--seed", "3", "--openhdemg"], standalone_mode=False)
    info = json.loads((out / "decomposition.json").read_text())
    assert info["grids"] == ["Test muscle"]
    s = info["settings"]
    assert (s["sil_method"], s["accept"], s["pnr_threshold"], s["notch"], s["bad_channels"],
            s["patience"], s["seed"]) == ("squared", "either", 25.0, None, False, 32, 3)
    assert info["mains_hz"] == {"Test muscle": None}
    assert info["bad_channels"] == {"Test muscle": []}
    assert "Negro" in info["definitions"]["sil"] and info["stop_reason"]["Test muscle"]
    from carpus.emg.hdemg.openhdemg_json import read_openhdemg

    oh = read_openhdemg(out / "openhdemg_Test_muscle.json", grid="Test muscle")
    ours = read_discharges(out / "discharges.csv")
    assert oh.discharges.n_units("Test muscle") == ours.n_units("Test muscle") >= 3
    for a, b in zip(oh.discharges.units["Test muscle"], ours.units["Test muscle"], strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)
    np.testing.assert_allclose(oh.recording.data, syn.recording.data, rtol=1e-6)
    capsys.readouterr()
    # score against OTB's reference decomposition in the .mat itself
    app(args=["hdemg", "score", str(out), "--truth", str(mat)], standalone_mode=False)
    rows = (out / "score.csv").read_text().splitlines()[1:]
    matched = [r for r in rows if int(r.split(",")[2]) >= 0]
    assert len(matched) >= 3
    assert all(float(r.split(",")[3]) >= 0.9 for r in matched)


def test_bad_decomposition_options(tmp_path):
    from carpus.emg.hdemg import as_recording, write_hdemg

    x = np.random.default_rng(0).standard_normal((6144, 64)) * 1e-6
    write_hdemg(as_recording(x, 2048.0, grids=("g",)), tmp_path / "n.npy")
    app = _app()
    for opt, val, msg in (("--sil-method", "cubic", "sil_method"), ("--accept", "all", "accept"),
                          ("--notch", "fifty", "notch"), ("--restart", "x", "restart")):
        with pytest.raises(CarpusError, match=msg):
            app(args=["hdemg", "decompose", str(tmp_path / "n.npy"), "-o", str(tmp_path / "o"),
                      opt, val], standalone_mode=False)
    assert not (tmp_path / "o").exists()


def test_decompose_progress_is_plain_lines_on_piped_stderr(tmp_path, capsys, monkeypatch):
    """stderr not a terminal (captured): plain ``carpus: hdemg decompose: ...`` lines, never
    "None", a total and the accepted count; stdout only has the result line."""
    import carpus.cli.progress as progress

    monkeypatch.setattr(progress, "QUIET_S", 0.0)
    monkeypatch.setattr(progress, "INTERVAL_S", 0.0)
    app = _app()
    d = tmp_path / "syn"
    app(args=["hdemg", "synth", "-o", str(d), "--duration", "3", "--units", "15"], standalone_mode=False)
    capsys.readouterr()
    app(args=["hdemg", "decompose", str(d / "hdemg.npy"), "-o", str(tmp_path / "dec"), "--iterations", "8",
              "--seed", "0", "--extension", "4"], standalone_mode=False)  # R 4: a short run
    out, err = capsys.readouterr()
    lines = [ln for ln in err.splitlines() if ln.startswith("carpus: hdemg decompose:")]
    assert lines and "None" not in err
    assert "/16 candidates" in lines[0] and "accepted" in lines[0]
    assert lines[-1].startswith("carpus: hdemg decompose:") and "done in" in lines[-1]
    n_units = int(out.split()[0])
    last_count = [ln for ln in lines if "accepted" in ln][-1]
    assert f"accepted {n_units}" in last_count
    assert "carpus:" not in out


def test_output_sets_are_written_whole(tmp_path, monkeypatch):
    """``hdemg synth`` and ``decompose`` write through a staging folder: a rerun replaces
    the set (a user's own file is kept), and a failure mid-write leaves the previous set
    byte for byte and no staging folder."""
    import carpus.cli.hdemg as H

    app = _app()
    d = tmp_path / "syn"
    app(args=["hdemg", "synth", "-o", str(d), "--duration", "2", "--units", "10"],
        standalone_mode=False)
    (d / "notes.txt").write_text("mine")
    before = {p.name: p.read_bytes() for p in d.iterdir()}
    app(args=["hdemg", "synth", "-o", str(d), "--duration", "2", "--units", "10"],
        standalone_mode=False)
    assert sorted(p.name for p in d.iterdir()) == sorted(before)
    assert (d / "notes.txt").read_text() == "mine"

    real = H._write_synth

    def broken(output, *args):
        real(output, *args)
        raise CarpusError("disk full (injected)")

    monkeypatch.setattr(H, "_write_synth", broken)
    with pytest.raises(CarpusError, match="injected"):
        H.synth(d, duration=2.0, n_units=10, seed=7)
    assert {p.name: p.read_bytes() for p in d.iterdir()} == before
    assert not [p for p in tmp_path.iterdir() if ".carpus-new" in p.name]

    dec = tmp_path / "dec"
    # extension factor 4 (default 16): what is checked is the writing, not the units
    app(args=["hdemg", "decompose", str(d / "hdemg.npy"), "-o", str(dec), "--iterations", "4",
              "--seed", "0", "--extension", "4"], standalone_mode=False)
    first = {p.name: p.read_bytes() for p in dec.iterdir()}
    real_dec = H._write_decomposition

    def broken_dec(output, *args):
        real_dec(output, *args)
        raise CarpusError("disk full (injected)")

    monkeypatch.setattr(H, "_write_decomposition", broken_dec)
    with pytest.raises(CarpusError, match="injected"):
        H.decompose_file(d / "hdemg.npy", dec, iterations=4, extension=4, figures=False)
    assert {p.name: p.read_bytes() for p in dec.iterdir()} == first
    assert not [p for p in tmp_path.iterdir() if ".carpus-new" in p.name]


def test_score_refuses_a_discharges_csv_that_is_not_the_decomposition_s(tmp_path):
    """decompose records the SHA-256 of its discharges.csv in decomposition.json (the
    truth: hashlib over the file's bytes); score refuses a discharges.csv that the user
    copied in afterwards (one line naming the file, nothing scored), and still scores
    a folder written before the field existed."""
    import hashlib

    import carpus.cli.hdemg as H

    d, out = tmp_path / "syn", tmp_path / "dec"
    H.synth(d, duration=2.0, n_units=10, seed=0)
    # extension factor 4 (default 16): what is checked is the file's hash, not the units
    H.decompose_file(d / "hdemg.npy", out, iterations=4, extension=4, figures=False)
    info = json.loads((out / "decomposition.json").read_text())
    dis = out / "discharges.csv"
    assert info["discharges_sha256"] == hashlib.sha256(dis.read_bytes()).hexdigest()
    H.score(out, d)
    (out / "score.csv").unlink()
    # a new discharges.csv (here the truth's) next to the old decomposition.json
    dis.write_bytes((d / "truth_discharges.csv").read_bytes())
    with pytest.raises(CarpusError) as err:
        H.score(out, d)
    msg = str(err.value)
    assert msg.startswith(f"{dis}: not the discharges.csv that ") and "\n" not in msg
    assert "decomposition.json" in msg and not (out / "score.csv").exists()
    # an older folder (no discharges_sha256): scored as before
    del info["discharges_sha256"]
    (out / "decomposition.json").write_text(json.dumps(info))
    rows, path = H.score(out, d)
    assert path.is_file() and rows


def test_demo_part_summary_holds_the_torque_agreement(demo_run):
    """The HD-EMG demo part's own ``summary.json`` holds R and RMSE of the torque from the
    decomposed discharges against the torque from the true ones; recomputed here from
    its ``torque.sto`` (repr floats: read back exactly), and its matched count from
    ``score.csv``."""
    from carpus.emg.evaluation import pearson_r, rmse

    out, lines = demo_run  # the whole demo, run once per session, holds this part
    root = out / "hdemg"
    summary = json.loads((root / "summary.json").read_text(), parse_constant=_no_constant)
    assert f"wrote {root / 'summary.json'}" in lines
    t = read_table(root / summary["torque"]["file"])
    dec = t.data[:, t.labels.index("torque_decomposed")]
    true = t.data[:, t.labels.index("torque_true")]
    assert summary["torque"]["r"] == pearson_r(dec, true) > 0.8
    assert summary["torque"]["rmse_nm"] == rmse(dec, true)
    rows = (root / summary["score_file"]).read_text().splitlines()[1:]
    assert summary["n_matched"] == sum(int(r.split(",")[2]) >= 0 for r in rows) >= 2
    assert summary["n_units"] == json.loads((root / "decomposition" / "decomposition.json")
                                            .read_text())["n_units"]


def test_demo_part_without_units_on_a_grid_says_why(tmp_path, monkeypatch):
    """A grid with no decomposed unit: no torque.sto, and the summary's ``torque`` is a
    status with the reason (strict JSON, no NaN). The workflow is stubbed: what is
    checked is the summary, not the decomposition."""
    import types

    import carpus.cli.hdemg as H

    dec = types.SimpleNamespace(grids=("CST_FLE", "CST_EXT"),
                                grid_units=lambda g: [object()] if g == "CST_FLE" else [])
    monkeypatch.setattr(H, "synth", lambda folder, **kw: [])
    monkeypatch.setattr(H, "decompose_file", lambda path, folder, **kw: (dec, [], []))
    monkeypatch.setattr(H, "score", lambda folder, truth: ([{"true_unit": 3}], folder / "s.csv"))
    (tmp_path / "hdemg").mkdir()
    lines = list(H.demo_part(tmp_path))
    summary = json.loads((tmp_path / "hdemg" / "summary.json").read_text(),
                         parse_constant=_no_constant)
    assert lines[-1] == f"wrote {tmp_path / 'hdemg' / 'summary.json'}"
    assert summary["n_units"] == {"CST_FLE": 1, "CST_EXT": 0} and summary["n_matched"] == 1
    assert summary["torque"]["status"] == "not computed" and "no decomposed unit" in \
        summary["torque"]["reason"]
    assert not (tmp_path / "hdemg" / "torque.sto").exists()


def _no_constant(name: str) -> None:
    raise ValueError(f"non-strict JSON constant {name}")
