"""``carpus.cli.demo.run_demo``: its progress callback and its output set, written whole.

The workflows are replaced by stubs, and the figure writers (matplotlib PNGs, the
plotly model page: most of the demo's own time) by stand-ins that write a file; the
full demo's figures are checked in ``tests/cli/test_cli.py``.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import carpus.cli.demo as demo


@pytest.fixture(autouse=True)
def _cheap_figures(monkeypatch):
    import matplotlib.pyplot as plt

    import carpus.plot.viewer as viewer

    def save_figure(fig, path, dpi=120):
        plt.close(fig)
        Path(path).write_bytes(b"\x89PNG stand-in " + Path(path).name.encode())
        return Path(path)

    def write_model_html(model, path, q=None, **kwargs):
        Path(path).write_text("<html>stand-in</html>")
        return Path(path)

    def model_png(model, path=None, q=None, **kwargs):
        Path(path).write_bytes(b"\x89PNG stand-in")

    monkeypatch.setattr(demo, "save_figure", save_figure)
    monkeypatch.setattr(viewer, "write_model_html", write_model_html)
    monkeypatch.setattr(viewer, "model_png", model_png)


def test_run_demo_reports_each_part(tmp_path, monkeypatch):
    def stub(name):
        def part(output):
            (output / name).mkdir()
            yield f"{name}: done"
        return part

    monkeypatch.setattr(demo, "_workflow_parts", lambda: [("one", stub("one")), ("two", stub("two"))])
    calls = []
    lines = list(demo.run_demo(tmp_path / "d", progress=lambda d, t, info: calls.append((d, t, info["part"]))))
    assert calls == [(0, 5, "geometry"), (1, 5, "geometry"), (2, 5, "model view"), (3, 5, "one"),
                     (4, 5, "two"), (5, 5, "report")]
    assert "one: done" in lines and lines[-1].endswith("index.html")
    assert (tmp_path / "d" / "index.html").is_file()
    # without a callback the lines are the same
    assert [ln.replace("/d2", "/d") for ln in demo.run_demo(tmp_path / "d2")] == lines


def _tree(folder):
    """Every file under ``folder`` (relative path -> bytes): the truth is the file system."""
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _leftovers(parent):
    return sorted(p.name for p in parent.rglob("*") if ".carpus-" in p.name or p.name.endswith(".tmp"))


def test_demo_output_set_is_written_whole(tmp_path, monkeypatch):
    """``carpus demo`` writes through one staging folder: a failure in a later part,
    after an earlier part's sub-folder and the geometry files were written, leaves the
    previous demo folder byte for byte and no staging folder; a rerun replaces the set
    and keeps a user's own file; the printed lines and ``index.html`` name the final
    folder, never the staging one."""
    from carpus.errors import CarpusError

    tag = {"run": "first"}

    def one(output):
        (output / "one").mkdir()
        (output / "one" / "summary.json").write_text(json.dumps(
            {"run": tag["run"], "input": str(output / "one" / "data.npy")}))  # as hdemg does
        yield f"wrote {output / 'one' / 'summary.json'}"

    def two(output):
        (output / "two").mkdir()
        (output / "two" / "result.txt").write_text(tag["run"])
        if tag["run"] == "broken":
            raise CarpusError("disk full (injected)")
        yield f"wrote {output / 'two' / 'result.txt'}"

    monkeypatch.setattr(demo, "_workflow_parts", lambda: [("one", one), ("two", two)])
    out = tmp_path / "d"
    lines = list(demo.run_demo(out))
    assert not [ln for ln in lines if ".carpus-" in ln]
    assert f"wrote {out / 'one' / 'summary.json'}" in lines and lines[-1] == f"wrote {out / 'index.html'}"
    page = (out / "index.html").read_text()
    assert "d/ (this folder)" in page and ".carpus-" not in page
    # a path a part recorded into the staging folder is recorded where the set now is
    assert json.loads((out / "one" / "summary.json").read_text())["input"] == str(out / "one" / "data.npy")
    assert json.loads((out / "summary.json").read_text())["workflows"]["one"]["input"] == \
        str(out / "one" / "data.npy")
    (out / "notes.txt").write_text("mine")
    before = _tree(out)
    assert {"summary.json", "index.html", "model.html", "model.png", "one/summary.json",
            "two/result.txt", "monsabert2018_flexion.csv", "notes.txt"} <= set(before)

    tag["run"] = "broken"
    calls = []
    with pytest.raises(CarpusError, match="injected"):
        for _ in demo.run_demo(out, progress=lambda d, t, info: calls.append(info["part"])):
            pass
    assert calls[-1] == "one"  # it failed in part two, after part one
    assert _tree(out) == before
    assert _leftovers(tmp_path) == []

    tag["run"] = "second"
    list(demo.run_demo(out))
    after = _tree(out)
    assert set(after) == set(before)
    assert after["notes.txt"] == b"mine" and after["two/result.txt"] == b"second"
    assert _leftovers(tmp_path) == []


def test_demo_refuses_a_folder_it_does_not_own(tmp_path, monkeypatch):
    """An existing folder with a sub-folder no part writes is not a demo folder: refused
    at once, one message naming it, nothing touched."""
    from carpus.errors import CarpusError

    monkeypatch.setattr(demo, "_workflow_parts", lambda: [])
    out = tmp_path / "d"
    (out / "thesis").mkdir(parents=True)
    (out / "thesis" / "ch1.tex").write_text("x")
    with pytest.raises(CarpusError, match=r"holds folders carpus does not write there \(thesis\)"):
        list(demo.run_demo(out))
    assert _tree(out) == {"thesis/ch1.tex": b"x"} and _leftovers(tmp_path) == []


def test_osim_demo_part_is_one_output_set(tmp_path, monkeypatch):
    """``osim.demo_part`` writes ``osim/`` through a staging folder: a failure after the
    .osim file was written leaves the previous folder byte for byte; a rerun keeps a
    user's file. The .osim file read back is the model (the export's own check)."""
    import json

    import carpus.cli.osim as osim
    import carpus.io
    from carpus.errors import CarpusError

    real = osim.export_check
    monkeypatch.setattr(osim, "export_check", lambda path: real(path, with_opensim=False))
    lines = list(osim.demo_part(tmp_path))
    folder = tmp_path / "osim"
    assert lines == [f"osim: wrote {folder / 'monsabert2018.osim'}",
                     f"osim: wrote {folder / 'summary.json'}"]
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["file_vs_wrap_rule_opensim"]["length_m"] <= 1e-12
    (folder / "notes.txt").write_text("mine")
    before = _tree(folder)

    def broken(data, path):
        raise CarpusError("disk full (injected)")

    monkeypatch.setattr(carpus.io, "write_json", broken)
    with pytest.raises(CarpusError, match="injected"):
        list(osim.demo_part(tmp_path))
    assert _tree(folder) == before and _leftovers(tmp_path) == []
    monkeypatch.undo()
    monkeypatch.setattr(osim, "export_check", lambda path: real(path, with_opensim=False))
    list(osim.demo_part(tmp_path))
    assert _tree(folder).keys() == before.keys() and (folder / "notes.txt").read_text() == "mine"
    assert _leftovers(tmp_path) == []


def test_demo_summary_holds_the_hdemg_torque_and_the_dataset_comparison(demo_run):
    """Issue 16: the top-level summary shows the HD-EMG → torque R/RMSE (collected from
    the HD-EMG part's own summary, recomputed here from its ``torque.sto``) and the
    dataset comparison (from the file the static-optimisation part wrote)."""
    import json

    from carpus.emg.evaluation import pearson_r, rmse
    from carpus.io import read_table

    out, _ = demo_run
    summary = json.loads((out / "summary.json").read_text(), parse_constant=_no_constant)
    part = json.loads((out / "hdemg" / "summary.json").read_text(), parse_constant=_no_constant)
    assert summary["workflows"]["hdemg"] == part
    t = read_table(out / "hdemg" / "torque.sto")
    dec = t.data[:, t.labels.index("torque_decomposed")]
    true = t.data[:, t.labels.index("torque_true")]
    torque = summary["workflows"]["hdemg"]["torque"]
    assert torque["r"] == pearson_r(dec, true)  # .sto floats are repr: read back exactly
    assert torque["rmse_nm"] == rmse(dec, true)
    assert torque["r"] > 0.8
    assert "hdemg_torque" not in summary  # one place for it: the part's summary
    comparison = json.loads((out / "static_opt" / "compare_datasets" / "comparison.json")
                            .read_text())
    assert {k: v for k, v in summary["dataset_comparison"].items() if k != "file"} == comparison


def _no_constant(name: str) -> None:
    raise ValueError(f"non-strict JSON constant {name}")
